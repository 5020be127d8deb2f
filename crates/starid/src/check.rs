//! The false-solution rule: when an identified attitude counts as correct against the truth.
//!
//! One rule for every place that scores identifications against a known truth: the campaigns'
//! `frames.csv` rows and summaries (`boresight-sim`), their reports and plots, and the
//! identification bench (`cargo xtask bench-identify`). A solution is false when its boresight
//! is more than [`SolutionCheck::CAMPAIGN`]'s 36 arcsec from the true boresight, or its whole
//! rotation more than 360 arcsec (0.1 degree) from the true attitude.

use nalgebra::Vector3;

use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, UnitVector};

/// How far an identified attitude is from the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolutionErrors {
    /// Angle between the measured and the true boresight (camera `+z`), arcsec.
    pub boresight_arcsec: f64,
    /// Angle of the rotation from the true to the measured attitude, arcsec.
    pub rotation_arcsec: f64,
}

impl SolutionErrors {
    /// The errors of `measured` against `truth`.
    pub fn between(truth: &Rotation<Icrs, Camera>, measured: &Rotation<Icrs, Camera>) -> Self {
        let z = UnitVector::<Camera>::from_unit_unchecked(Vector3::z());
        let true_boresight = truth.inverse().apply(&z);
        let measured_boresight = measured.inverse().apply(&z);
        Self {
            boresight_arcsec: measured_boresight.angle_to(&true_boresight) * ARCSEC_PER_RAD,
            rotation_arcsec: measured.angle_to(truth) * ARCSEC_PER_RAD,
        }
    }
}

/// Whether a solution is right.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Within both thresholds of the truth.
    Correct,
    /// Beyond either threshold: a false solution.
    False,
}

impl Verdict {
    /// Whether the solution is false.
    pub fn is_false(self) -> bool {
        self == Self::False
    }
}

/// The thresholds beyond which an identified attitude is a false solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolutionCheck {
    /// Largest boresight error of a correct solution, arcsec.
    pub boresight_arcsec: f64,
    /// Largest rotation error of a correct solution, arcsec.
    pub rotation_arcsec: f64,
}

impl SolutionCheck {
    /// The campaigns' and benches' rule (the star identification issue's targets): boresight
    /// within 36 arcsec and rotation within 0.1 degree (360 arcsec).
    pub const CAMPAIGN: Self = Self {
        boresight_arcsec: 36.0,
        rotation_arcsec: 360.0,
    };

    /// The verdict on `measured` against `truth`.
    pub fn judge(
        &self,
        truth: &Rotation<Icrs, Camera>,
        measured: &Rotation<Icrs, Camera>,
    ) -> Verdict {
        self.judge_errors(&SolutionErrors::between(truth, measured))
    }

    /// The verdict on errors computed earlier (a `frames.csv` row holds them). A NaN error is
    /// false.
    pub fn judge_errors(&self, errors: &SolutionErrors) -> Verdict {
        if errors.boresight_arcsec <= self.boresight_arcsec
            && errors.rotation_arcsec <= self.rotation_arcsec
        {
            Verdict::Correct
        } else {
            Verdict::False
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_frames::RAD_PER_ARCSEC;

    fn turned(
        truth: &Rotation<Icrs, Camera>,
        axis: [f64; 3],
        arcsec: f64,
    ) -> Rotation<Icrs, Camera> {
        Rotation::<Camera, Camera>::from_axis_angle(axis, arcsec * RAD_PER_ARCSEC).unwrap() * *truth
    }

    #[test]
    fn thresholds_split_boresight_and_roll_errors() {
        let truth = Rotation::<Icrs, Camera>::from_axis_angle([0.3, -0.2, 0.9], 1.1).unwrap();
        let check = SolutionCheck::CAMPAIGN;
        // A tilt of the boresight by t moves it by t and is a rotation of t.
        let e = SolutionErrors::between(&truth, &turned(&truth, [1.0, 0.0, 0.0], 30.0));
        assert!((e.boresight_arcsec - 30.0).abs() < 1e-6, "{e:?}");
        assert!((e.rotation_arcsec - 30.0).abs() < 1e-6, "{e:?}");
        assert_eq!(
            check.judge(&truth, &turned(&truth, [1.0, 0.0, 0.0], 35.0)),
            Verdict::Correct
        );
        assert_eq!(
            check.judge(&truth, &turned(&truth, [0.0, 1.0, 0.0], 37.0)),
            Verdict::False
        );
        // A roll about the boresight leaves it in place: only the rotation bound applies.
        let e = SolutionErrors::between(&truth, &turned(&truth, [0.0, 0.0, 1.0], 300.0));
        assert!(e.boresight_arcsec < 1e-6, "{e:?}");
        assert_eq!(
            check.judge(&truth, &turned(&truth, [0.0, 0.0, 1.0], 359.0)),
            Verdict::Correct
        );
        assert_eq!(
            check.judge(&truth, &turned(&truth, [0.0, 0.0, 1.0], 361.0)),
            Verdict::False
        );
        // The truth itself is correct; NaN errors are not.
        assert_eq!(check.judge(&truth, &truth), Verdict::Correct);
        let nan = SolutionErrors {
            boresight_arcsec: f64::NAN,
            rotation_arcsec: 0.0,
        };
        assert!(check.judge_errors(&nan).is_false());
    }
}
