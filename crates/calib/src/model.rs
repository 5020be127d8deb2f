//! A calibrated model: the known mounts plus estimated chain errors, which predicts the camera
//! attitude for any tracker attitude and encoder angles.

use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{Camera, Icrs, Rotation, StarTracker};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::{CalibError, ModelTerms, Motion, TermValues};

/// The mounts `C1`, `C2`, the chain errors and the optional terms:
/// `A4 = M C4(beta) N C3(alpha) B C2 C1 A0` (with the terms of [`crate::terms`]).
///
/// Every estimator of this crate produces one: the paper's and the two-angle estimators as a
/// constant `T` in the camera frame (`B = I`, `gamma = 0`, `M = T`), the full model with all
/// seven parameters and the terms it was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibratedModel {
    /// The known mounting rotations.
    pub mounts: Mounts,
    /// The estimated chain errors (the orbit average when the model breathes).
    pub chain: ChainErrors,
    /// Which optional terms the model has (none for the paper's and two-angle models).
    #[serde(default)]
    pub terms: ModelTerms,
    /// Their values (zero where a term is not in the model).
    #[serde(default)]
    pub values: TermValues,
}

impl CalibratedModel {
    /// A model of the chain alone (no optional terms).
    pub fn chain_only(mounts: Mounts, chain: ChainErrors) -> Self {
        Self {
            mounts,
            chain,
            terms: ModelTerms::default(),
            values: TermValues::default(),
        }
    }

    /// The predicted camera attitude for a tracker attitude and the encoder angles `alpha`
    /// (outer) and `beta` (inner), radians. Refuses non-finite angles.
    pub fn predict(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        alpha: f64,
        beta: f64,
    ) -> Result<Rotation<Icrs, Camera>, CalibError> {
        let angles = GimbalAngles::new(alpha, beta).map_err(|_| CalibError::NotFinite {
            what: "gimbal angle",
        })?;
        Ok(self.predict_at(tracker, &angles))
    }

    /// As [`CalibratedModel::predict`], for angles already checked. The encoder terms are
    /// applied; a breathing chain is taken at its orbit average (use
    /// [`CalibratedModel::predict_true`] with the time).
    pub fn predict_at(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
    ) -> Rotation<Icrs, Camera> {
        self.chain
            .camera_attitude(&self.mounts, tracker, &self.corrected(angles))
    }

    /// The camera's true attitude at instant `time_s` (frame time, the encoders' clock), from
    /// the encoders read at that instant and the tracker read at that stamp, with their
    /// `motion`: the encoder terms applied, the chain at its orbit phase, and the tracker
    /// moved back by its time offset (to first order; without motion it is not moved). The
    /// camera's own time offset does not enter: this is where the camera points, not what it
    /// would report.
    pub fn predict_true(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
        time_s: f64,
        motion: Option<&Motion>,
    ) -> Rotation<Icrs, Camera> {
        let s_t = -self.values.tracker_time_offset_s;
        self.predict_shifted(tracker, angles, time_s, motion, 0.0, s_t)
    }

    /// What the camera reports for a frame it stamps `time_s`, from the tracker and encoders
    /// read at that stamp and their `motion`: as [`CalibratedModel::predict_true`], with the
    /// inputs moved by the camera's time offset too (the model of the fit).
    pub fn predict_stamped(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
        time_s: f64,
        motion: Option<&Motion>,
    ) -> Rotation<Icrs, Camera> {
        let (s_c, s_t) = self.values.shifts();
        self.predict_shifted(tracker, angles, time_s, motion, s_c, s_t)
    }

    /// The orbit phase of `time_s` when the model breathes, cycles in `[0, 1)`.
    pub fn orbit_phase(&self, time_s: f64) -> Option<f64> {
        self.terms
            .breathing
            .map(|b| ((time_s - b.phase_epoch_s) / b.period_s).rem_euclid(1.0))
    }

    /// The breathing part of [`CalibratedModel::predict_stamped`] for a frame: the rotation
    /// from the prediction with the chain at its orbit average to the prediction with the
    /// chain at `time_s`, as a rotation vector in camera axes, radians (`log(P(t) P_avg^-1)`,
    /// the residual convention). A frame's residual without the breathing terms is its
    /// residual plus this. `None` when the model does not breathe.
    pub fn breathing_part(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
        time_s: f64,
        motion: Option<&Motion>,
    ) -> Option<Vector3<f64>> {
        self.terms.breathing?;
        let (s_c, s_t) = self.values.shifts();
        let with = self.predict_shifted(tracker, angles, time_s, motion, s_c, s_t);
        let average = self.predict_shifted_with(tracker, angles, None, motion, s_c, s_t);
        Some((with * average.inverse()).rotation_vector())
    }

    /// The model with the encoders moved by `s_c` and the tracker by `s_t` seconds, to first
    /// order in the rates of `motion`.
    fn predict_shifted(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
        time_s: f64,
        motion: Option<&Motion>,
        s_c: f64,
        s_t: f64,
    ) -> Rotation<Icrs, Camera> {
        self.predict_shifted_with(tracker, angles, Some(time_s), motion, s_c, s_t)
    }

    /// As [`CalibratedModel::predict_shifted`], the chain at `time_s`, or at its orbit average
    /// for `None`.
    fn predict_shifted_with(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
        time_s: Option<f64>,
        motion: Option<&Motion>,
        s_c: f64,
        s_t: f64,
    ) -> Rotation<Icrs, Camera> {
        let (angles, tracker) = match motion {
            Some(m) => {
                let (alpha, beta) =
                    crate::terms::shifted_angles(angles.outer(), angles.inner(), m, s_c);
                let turn = Rotation::<StarTracker, StarTracker>::from_rotation_vector(
                    -m.tracker_rate * s_t,
                );
                match (GimbalAngles::new(alpha, beta), turn) {
                    (Ok(a), Ok(turn)) => (a, turn * *tracker),
                    _ => (*angles, *tracker),
                }
            }
            None => (*angles, *tracker),
        };
        let chain = match time_s {
            Some(t) => self.values.chain_at(&self.chain, &self.terms, t),
            None => self.chain,
        };
        chain.camera_attitude(&self.mounts, &tracker, &self.corrected(&angles))
    }

    /// The encoder readings with the scale and once-per-revolution terms applied.
    fn corrected(&self, angles: &GimbalAngles) -> GimbalAngles {
        if self.values.encoder_scale == [0.0; 2] && self.values.once_per_rev == [0.0; 4] {
            return *angles;
        }
        let (a, b) = self.values.corrected_angles(angles.outer(), angles.inner());
        GimbalAngles::new(a, b).unwrap_or(*angles)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terms::Breathing;
    use crate::tests::sim::tilted_mounts;

    fn breathing(period_s: f64, phase_epoch_s: f64) -> CalibratedModel {
        CalibratedModel {
            terms: ModelTerms {
                breathing: Some(Breathing {
                    period_s,
                    phase_epoch_s,
                    harmonics: 1,
                }),
                ..ModelTerms::default()
            },
            ..CalibratedModel::chain_only(tilted_mounts(), ChainErrors::default())
        }
    }

    #[test]
    fn the_orbit_phase_is_the_time_since_the_epoch_in_periods_wrapped_to_one() {
        // Oracle: the definition, at quarter periods (exact in binary): 1,350 s after the
        // epoch of a 5,400 s orbit is 0.25, 1,350 s before it 0.75, three and a half orbits
        // after 0.5; a model that does not breathe has no phase.
        let m = breathing(5400.0, 100.0);
        for (t, phase) in [
            (100.0, 0.0),
            (1450.0, 0.25),
            (-1250.0, 0.75),
            (100.0 + 3.5 * 5400.0, 0.5),
        ] {
            assert_eq!(m.orbit_phase(t), Some(phase), "t = {t}");
        }
        let still = CalibratedModel::chain_only(tilted_mounts(), ChainErrors::default());
        assert_eq!(still.orbit_phase(1450.0), None);
        let tracker = Rotation::from_axis_angle([0.3, -0.2, 1.0], 0.7).unwrap();
        let angles = GimbalAngles::new(0.4, -0.2).unwrap();
        assert_eq!(still.breathing_part(&tracker, &angles, 1450.0, None), None);
        // No breathing amplitude: the chain at any phase is its average, a zero rotation.
        let part = m.breathing_part(&tracker, &angles, 1450.0, None).unwrap();
        assert!(part.norm() < 1e-15, "{part}");
    }

    #[test]
    fn the_encoder_terms_correct_the_angles_the_model_predicts_from() {
        // Oracle: `TermValues::corrected_angles`, and the chain's own prediction from the
        // corrected angles. With no encoder term the readings are used as they are.
        let mut m = CalibratedModel::chain_only(tilted_mounts(), ChainErrors::default());
        let angles = GimbalAngles::new(0.4, -0.2).unwrap();
        assert_eq!(m.corrected(&angles), angles);
        m.values.encoder_scale = [1e-3, -2e-3];
        m.values.once_per_rev = [1e-5, 0.0, 0.0, -3e-5];
        let (a, b) = m.values.corrected_angles(0.4, -0.2);
        assert!((a - 0.4).abs() > 1e-4 && (b + 0.2).abs() > 1e-4, "{a} {b}");
        let corrected = m.corrected(&angles);
        assert_eq!((corrected.outer(), corrected.inner()), (a, b));
        let tracker = Rotation::from_axis_angle([0.3, -0.2, 1.0], 0.7).unwrap();
        let want = m.chain.camera_attitude(&m.mounts, &tracker, &corrected);
        assert_eq!(m.predict_at(&tracker, &angles), want);
        // Either term alone corrects the angles too.
        for (scale, once) in [([1e-3, 0.0], [0.0; 4]), ([0.0; 2], [1e-5, 0.0, 0.0, -3e-5])] {
            m.values.encoder_scale = scale;
            m.values.once_per_rev = once;
            let (a, b) = m.values.corrected_angles(0.4, -0.2);
            assert!((a - 0.4).abs() + (b + 0.2).abs() > 1e-6, "{a} {b}");
            let corrected = m.corrected(&angles);
            assert_eq!(
                (corrected.outer(), corrected.inner()),
                (a, b),
                "{scale:?} {once:?}"
            );
        }
    }

    #[test]
    fn the_true_attitude_moves_the_tracker_by_its_time_offset_as_the_stamped_one_does() {
        // Oracles: with no camera time offset, the shifts of `predict_stamped` (the model the
        // fit uses, checked against simulated offsets by the telemetry tests) are those of
        // `predict_true`, so the two agree to rounding; and a tracker turning at 1 mrad/s read
        // 0.2 s off moves the prediction by 0.2 mrad (first order; the gimbal still). Without
        // motion nothing moves.
        let mut m = CalibratedModel::chain_only(tilted_mounts(), ChainErrors::default());
        m.values.tracker_time_offset_s = 0.2;
        let tracker = Rotation::from_axis_angle([0.3, -0.2, 1.0], 0.7).unwrap();
        let angles = GimbalAngles::new(0.4, -0.2).unwrap();
        let motion = Motion {
            tracker_rate: Vector3::new(0.0, 1e-3, 0.0),
            outer_rate: 0.0,
            inner_rate: 0.0,
        };
        let still = m.predict_at(&tracker, &angles);
        assert_eq!(m.predict_true(&tracker, &angles, 10.0, None), still);
        let moved = m.predict_true(&tracker, &angles, 10.0, Some(&motion));
        let angle = (moved * still.inverse()).rotation_vector().norm();
        assert!((angle - 2e-4).abs() < 1e-12, "{angle}");
        let stamped = m.predict_stamped(&tracker, &angles, 10.0, Some(&motion));
        let d = (stamped * moved.inverse()).rotation_vector().norm();
        assert!(d < 1e-15, "{d}");
    }
}
