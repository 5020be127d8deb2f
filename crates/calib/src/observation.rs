//! One frame of calibration data, and its validation.
//!
//! # Error conventions
//!
//! Both covariances describe a small rotation error applied on the left, in the frame the
//! attitude maps into: a measured tracker attitude is `exp(d_t) A0` with `d_t` in tracker
//! components, a measured camera attitude `exp(d_c) A4` with `d_c` in camera components (the
//! QUEST covariance of the camera's own solution is of this kind). Units are rad^2; the third
//! axis of each frame is its boresight (roll).

use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{Camera, Icrs, Rotation, StarTracker};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::CalibError;

/// Largest accepted `| |q| - 1 |` of a stored quaternion (the frames crate's own tolerance).
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;
/// Largest accepted asymmetry of a covariance, relative to its largest element.
const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// The camera's own attitude solution for a frame, from its star identification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraSolution {
    /// The measured camera attitude `A4`.
    pub attitude: Rotation<Icrs, Camera>,
    /// Covariance of its error (camera components, rad^2), e.g. QUEST's.
    pub cov: Matrix3<f64>,
}

/// One frame: tracker attitude, encoder angles and, when the camera solved, its attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Time of the frame, seconds (any epoch; carried through to the residuals).
    pub time_s: f64,
    /// The frame's identifier, carried through to residuals and down-weighting reports.
    pub frame_id: u64,
    /// The measured tracker attitude `A0`.
    pub tracker: Rotation<Icrs, StarTracker>,
    /// Covariance of the tracker's error (tracker components, rad^2).
    pub tracker_cov: Matrix3<f64>,
    /// The encoder readings `alpha`, `beta`.
    pub angles: GimbalAngles,
    /// The camera's solution, or `None` when it did not solve (the frame is counted).
    pub camera: Option<CameraSolution>,
    /// How the tracker and the gimbal were moving at `time_s`, when known (from the sensor
    /// streams): what lets a model with a camera time offset see that offset. `None` for a
    /// frame of the one-row-per-frame file, which carries no rates.
    #[serde(default)]
    pub motion: Option<Motion>,
}

/// The rates of a frame's inputs at its time, so that an estimator can move the frame by a
/// small time offset `dt` to first order.
///
/// With `omega` the tracker's body angular velocity (tracker axes) the tracker attitude
/// moves as `A0(t + dt) = exp(-[omega dt]) A0(t)` (the ICRS-to-tracker rotation turns the
/// other way to the body), and the encoder angles as `alpha(t + dt) = alpha(t) + outer_rate
/// dt`, `beta(t + dt) = beta(t) + inner_rate dt`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    /// The tracker's body angular velocity, rad/s, in tracker components.
    pub tracker_rate: Vector3<f64>,
    /// The outer encoder's rate, rad/s.
    pub outer_rate: f64,
    /// The inner encoder's rate, rad/s.
    pub inner_rate: f64,
}

/// An estimator's input, fed one observation at a time ([`PaperInput`](crate::PaperInput),
/// [`TwoAngleInput`](crate::TwoAngleInput), [`FullModelInput`](crate::FullModelInput)): each
/// observation is validated and prepared as it comes, and the estimate is made from the
/// prepared records (see [`Storage`](crate::Storage)).
pub trait ObservationSink {
    /// Validates and adds the next observation (its index is the number given before it).
    /// An invalid one is refused as [`validate`] would, naming its index, frame id and field;
    /// the input is unchanged and can take the next.
    fn push(&mut self, o: &Observation) -> Result<(), CalibError>;

    /// Observations given so far.
    fn len(&self) -> usize;

    /// Whether no observation was given.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Room for `n` more observations (within the storage's memory limit).
    fn reserve(&mut self, n: usize);

    /// Pushes every observation of `observations`, stopping at the first invalid one.
    fn extend_from_slice(&mut self, observations: &[Observation]) -> Result<(), CalibError> {
        self.reserve(observations.len());
        observations.iter().try_for_each(|o| self.push(o))
    }
}

/// A diagonal covariance (rad^2) from per-axis standard deviations (radians, roll last).
pub fn covariance_from_sigmas(sigmas: [f64; 3]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(
        sigmas[0] * sigmas[0],
        sigmas[1] * sigmas[1],
        sigmas[2] * sigmas[2],
    ))
}

/// Checks observations one after the other, remembering the last covariances found valid:
/// most data sets repeat one tracker covariance (and often one camera covariance) on every
/// frame, and comparing nine numbers costs a tenth of checking them again.
#[derive(Debug, Default)]
pub(crate) struct Validator {
    tracker_cov: Option<Matrix3<f64>>,
    camera_cov: Option<Matrix3<f64>>,
}

impl Validator {
    /// Checks every field of `o`; see [`validate`].
    pub(crate) fn check(&mut self, o: &Observation, index: usize) -> Result<(), CalibError> {
        o.check(index, self)
    }
}

/// Checks `c` unless it equals `last` (element-wise IEEE equality: a NaN never equals, and
/// `-0 == 0` is harmless, both being valid or not alike); remembers it once valid.
fn check_covariance_once(
    c: &Matrix3<f64>,
    definite: bool,
    last: &mut Option<Matrix3<f64>>,
) -> Result<(), String> {
    if last.as_ref() == Some(c) {
        return Ok(());
    }
    check_covariance(c, definite)?;
    *last = Some(*c);
    Ok(())
}

impl Observation {
    /// Checks every field; see [`validate`].
    fn check(&self, index: usize, memo: &mut Validator) -> Result<(), CalibError> {
        let fail = |field: &'static str, problem: String| CalibError::InvalidObservation {
            index,
            frame_id: self.frame_id,
            field,
            problem,
        };
        if !self.time_s.is_finite() {
            return Err(fail("time_s", format!("{} is not finite", self.time_s)));
        }
        check_quaternion(self.tracker.quaternion()).map_err(|p| fail("tracker", p))?;
        check_covariance_once(&self.tracker_cov, false, &mut memo.tracker_cov)
            .map_err(|p| fail("tracker_cov", p))?;
        // The angles' constructor refuses NaN, but deserialisation does not pass through it.
        if !self.angles.outer().is_finite() || !self.angles.inner().is_finite() {
            return Err(fail(
                "angles",
                format!(
                    "({}, {}) is not finite",
                    self.angles.outer(),
                    self.angles.inner()
                ),
            ));
        }
        if let Some(m) = &self.motion {
            let finite = m.tracker_rate.iter().all(|x| x.is_finite())
                && m.outer_rate.is_finite()
                && m.inner_rate.is_finite();
            if !finite {
                return Err(fail(
                    "motion",
                    format!(
                        "rates ({}, {}, {}; {}, {}) are not finite",
                        m.tracker_rate.x,
                        m.tracker_rate.y,
                        m.tracker_rate.z,
                        m.outer_rate,
                        m.inner_rate
                    ),
                ));
            }
        }
        if let Some(camera) = &self.camera {
            check_quaternion(camera.attitude.quaternion())
                .map_err(|p| fail("camera.attitude", p))?;
            check_covariance_once(&camera.cov, true, &mut memo.camera_cov)
                .map_err(|p| fail("camera.cov", p))?;
        }
        Ok(())
    }
}

/// Checks all observations: finite time, unit finite quaternions, finite angles, symmetric
/// covariances (the tracker's positive semi-definite, the camera's positive definite).
/// The first failure is returned, naming its index, frame id and field.
pub fn validate(observations: &[Observation]) -> Result<(), CalibError> {
    let mut validator = Validator::default();
    observations
        .iter()
        .enumerate()
        .try_for_each(|(i, o)| validator.check(o, i))
}

fn check_quaternion(q: &UnitQuaternion<f64>) -> Result<(), String> {
    let q = q.quaternion();
    if !q.coords.iter().all(|c| c.is_finite()) {
        return Err(format!(
            "quaternion ({}, {}, {}, {}) is not finite",
            q.w, q.i, q.j, q.k
        ));
    }
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!(
            "quaternion norm {norm} differs from 1 by more than {QUATERNION_NORM_TOLERANCE:e}"
        ));
    }
    Ok(())
}

fn check_covariance(c: &Matrix3<f64>, definite: bool) -> Result<(), String> {
    // Written out on the nine named elements (column-major storage): validation runs on
    // every frame of every estimator call, and the generic matrix helpers cost several times
    // more here.
    let [[c00, c10, c20], [c01, c11, c21], [c02, c12, c22]] = c.data.0;
    let elements = [c00, c10, c20, c01, c11, c21, c02, c12, c22];
    let mut scale = 0.0_f64;
    for x in elements {
        let a = x.abs();
        if !a.is_finite() {
            return Err("covariance has a non-finite element".to_owned());
        }
        scale = if a > scale { a } else { scale };
    }
    let asymmetry = (c01 - c10)
        .abs()
        .max((c02 - c20).abs())
        .max((c12 - c21).abs());
    if asymmetry > SYMMETRY_TOLERANCE * scale {
        return Err(format!(
            "covariance is not symmetric (max |C - C^T| = {asymmetry:e})"
        ));
    }
    let (m01, m02, m12) = (
        c00 * c11 - c01 * c10,
        c00 * c22 - c02 * c20,
        c11 * c22 - c12 * c21,
    );
    let det = c00 * m12 - c01 * (c10 * c22 - c12 * c20) + c02 * (c10 * c21 - c11 * c20);
    if definite {
        // Sylvester's criterion: a symmetric matrix is positive definite exactly when its
        // leading principal minors are positive (the test a Cholesky factorisation makes, at
        // a fraction of its cost). No relative tolerance: a camera whose roll sigma is 1,000
        // times its cross-axis sigma is legitimate.
        if !(c00 > 0.0 && m01 > 0.0 && det > 0.0) {
            return Err("covariance is not positive definite".to_owned());
        }
    } else {
        // Semi-definite: a perfect tracker (zero covariance) is allowed. A symmetric matrix
        // is positive semi-definite exactly when all its principal minors are non-negative;
        // each is compared with the same power of the scale.
        let (t1, t2, t3) = (
            -SYMMETRY_TOLERANCE * scale,
            -SYMMETRY_TOLERANCE * scale * scale,
            -SYMMETRY_TOLERANCE * scale * scale * scale,
        );
        let ok =
            c00 >= t1 && c11 >= t1 && c22 >= t1 && m01 >= t2 && m02 >= t2 && m12 >= t2 && det >= t3;
        if !ok {
            return Err("covariance is not positive semi-definite".to_owned());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::sim::{Scenario, simulate};
    use crate::{PaperInput, Storage};
    use boresight_frames::misalignment::TruthChain;
    use nalgebra::{Rotation3, Vector3};
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_covariance_check_agrees_with_the_eigenvalues() {
        // Oracle: the eigenvalues of `R D R^T`, chosen (D) and rotated by random R. A
        // definite check passes exactly when all three are positive, a semi-definite one when
        // none is negative (zeros included: a perfect tracker axis). Eigenvalues are 1e-12 to
        // 5e-10 rad^2 in magnitude, far from the 1e-9 relative tolerance, or exactly 0.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let levels = [-5e-10, -1e-12, 0.0, 1e-12, 3e-11, 5e-10];
        let (mut passed, mut refused) = (0usize, 0usize);
        for _ in 0..3000 {
            let d: [f64; 3] = std::array::from_fn(|_| levels[rng.random_range(0..levels.len())]);
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let r = Rotation3::from_scaled_axis(axis * rng.random_range(0.0..3.0));
            let c = r.matrix() * Matrix3::from_diagonal(&Vector3::from(d)) * r.matrix().transpose();
            // Symmetric to the bit, as a stated covariance is.
            let c = (c + c.transpose()) * 0.5;
            let semi = d.iter().all(|&l| l >= 0.0);
            assert_eq!(
                check_covariance(&c, false).is_ok(),
                semi,
                "semi-definite {d:?}"
            );
            if d.contains(&0.0) {
                continue; // singular: its determinant is rounding, either sign
            }
            let definite = d.iter().all(|&l| l > 0.0);
            assert_eq!(
                check_covariance(&c, true).is_ok(),
                definite,
                "definite {d:?}"
            );
            if definite { passed += 1 } else { refused += 1 }
        }
        assert!(
            passed > 300 && refused > 300,
            "{passed} definite, {refused} not"
        );
        // Exact zeros, unrotated: one or two perfect axes (a tracker that reports no error on
        // an axis). Each 2 x 2 block of two axes holds a rotated 2-eigenvalue matrix and the
        // other axis is zero (or positive), so only that block's minor can see a negative
        // eigenvalue; and a singular diagonal is never definite.
        for (i, k) in [(0, 1), (0, 2), (1, 2)] {
            for (l1, l2) in [(4e-10, -1e-10), (4e-10, 1e-11), (2e-10, 0.0)] {
                for other in [0.0, 3e-10] {
                    let t: f64 = 0.7;
                    let (co, si) = (t.cos(), t.sin());
                    let mut c = Matrix3::zeros();
                    c[(i, i)] = co * co * l1 + si * si * l2;
                    c[(k, k)] = si * si * l1 + co * co * l2;
                    c[(i, k)] = co * si * (l1 - l2);
                    c[(k, i)] = c[(i, k)];
                    c[(3 - i - k, 3 - i - k)] = other;
                    let semi = l2 >= 0.0;
                    assert_eq!(check_covariance(&c, false).is_ok(), semi, "{c}");
                    if l2 != 0.0 && other == 0.0 {
                        assert!(check_covariance(&c, true).is_err(), "{c}");
                    }
                }
            }
            let mut d = Vector3::new(3e-10, 3e-10, 3e-10);
            d[i] = 0.0;
            let c = Matrix3::from_diagonal(&d);
            assert!(check_covariance(&c, false).is_ok() && check_covariance(&c, true).is_err());
            d[k] = 0.0;
            let c = Matrix3::from_diagonal(&d);
            assert!(check_covariance(&c, false).is_ok() && check_covariance(&c, true).is_err());
        }
        assert!(check_covariance(&Matrix3::zeros(), false).is_ok());
        // Asymmetry: 1e-6 of the scale is refused in both checks, 1e-12 accepted.
        let c = Matrix3::from_diagonal(&Vector3::new(4e-10, 2e-10, 1e-10));
        for (off, ok) in [(4e-16, false), (4e-22, true)] {
            let mut a = c;
            a[(0, 1)] += off;
            assert_eq!(check_covariance(&a, true).is_ok(), ok, "{off}");
            assert_eq!(check_covariance(&a, false).is_ok(), ok, "{off}");
        }
    }

    #[test]
    fn a_bad_observation_is_refused_by_validate_and_a_sink_counts_what_it_took() {
        // Oracle: the observations as simulated are valid; one whose motion has a rate that
        // is not finite (each of the three in turn) is refused, naming its index and field.
        // An input is empty until it takes an observation.
        let s = Scenario {
            frames: 5,
            ..Scenario::issue(TruthChain::default())
        };
        let (mut frames, _) = simulate(&s, 1);
        assert!(validate(&frames).is_ok());
        let mut input = PaperInput::new(&s.mounts, &Storage::memory());
        assert!(input.is_empty());
        input.push(&frames[0]).unwrap();
        assert!(!input.is_empty() && input.len() == 1);
        let mut rate = frames[3];
        rate.motion = Some(Motion {
            tracker_rate: Vector3::new(0.0, f64::NAN, 0.0),
            outer_rate: 0.0,
            inner_rate: 0.0,
        });
        frames[3] = rate;
        let err = validate(&frames).unwrap_err().to_string();
        assert!(err.contains('3') && err.contains("motion"), "{err}");
        for finite in [
            Motion {
                tracker_rate: Vector3::new(f64::INFINITY, 0.0, 0.0),
                outer_rate: 0.0,
                inner_rate: 0.0,
            },
            Motion {
                tracker_rate: Vector3::zeros(),
                outer_rate: f64::NAN,
                inner_rate: 0.0,
            },
            Motion {
                tracker_rate: Vector3::zeros(),
                outer_rate: 0.0,
                inner_rate: f64::NAN,
            },
        ] {
            frames[3].motion = Some(finite);
            assert!(validate(&frames).is_err(), "{finite:?}");
        }
        frames[3].motion = Some(Motion {
            tracker_rate: Vector3::zeros(),
            outer_rate: 0.0,
            inner_rate: 0.0,
        });
        assert!(validate(&frames).is_ok());
    }
}
