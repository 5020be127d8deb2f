//! The uncertainty of a predicted camera attitude: [`PredictionUncertainty`] and
//! [`CalibratedModel::prediction_covariance`].
//!
//! A prediction `A4 = M C4 N C3 B C2 C1 A0` at a pose is wrong by a small rotation (camera
//! components, applied on the left) with three independent parts:
//!
//! - the parameters' error: `J Sigma_p J^T`, with `J` the derivative of the predicted attitude
//!   (for the full model `[P J_l(b) | M C4 e_z | J_l(m)]`, `P = M C4 N C3`; for a constant `T`
//!   the Jacobian `K` of its angles, [`crate::two_angle_jacobian`]);
//! - the tracker's error on this row, `k_t G C_trk G^T` (`G` the tracker-to-camera rotation,
//!   `k_t` the tracker factor the calibration found);
//! - the gimbal jitter at this instant, `s_a^2 u u^T + s_b^2 v v^T` on the jitter axes of
//!   [`crate::noise`].
//!
//! The prediction is of the camera's true attitude, so the camera's own measurement noise is
//! not in it.

use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{Camera, NominalCamera, Rotation};
use nalgebra::{Matrix3, SMatrix, UnitQuaternion, Vector3};

use crate::noise::{FrameNoise, NoiseComponents};
use crate::so3::{about_x, about_y, about_z, left_jacobian};
use crate::two_angle::two_angle_jacobian;
use crate::{CalibratedModel, angles_from_t};

/// The covariance of a calibration's parameters, in its model's parameterisation, radians^2.
#[derive(Debug, Clone, PartialEq)]
pub enum ParameterCovariance {
    /// The full model's seven chain parameters.
    Chain(Box<[[f64; 7]; 7]>),
    /// A constant `T`'s `(d_alpha, d_beta, roll)`; `roll_known` is false for the paper's
    /// estimator, which does not estimate the roll (its roll variance is then unknown, not 0).
    Angles {
        /// The covariance.
        covariance: [[f64; 3]; 3],
        /// Whether the roll was estimated.
        roll_known: bool,
    },
}

/// What a calibration knows of its own uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionUncertainty {
    /// The parameters' covariance.
    pub parameters: ParameterCovariance,
    /// The noise the calibration found (sensor factors and gimbal jitter).
    pub noise: NoiseComponents,
}

/// A prediction's covariance, and whether its roll part is known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictionCovariance {
    /// Of the error against the true camera, camera components `(x, y, roll)`, radians^2:
    /// parameters, tracker and jitter.
    pub covariance: Matrix3<f64>,
    /// Of the calibration's part alone (the parameters' error): the error against what a
    /// perfect calibration would predict from the same row.
    pub model: Matrix3<f64>,
    /// False when the model did not estimate the roll (the paper's): the roll variance is then
    /// a lower bound.
    pub roll_known: bool,
}

fn boresight_of(c: &Matrix3<f64>) -> f64 {
    (c[(0, 0)] + c[(1, 1)]).max(0.0).sqrt()
}

impl PredictionCovariance {
    /// `sqrt(var_x + var_y)`: the boresight's (cross-axis) 1-sigma, radians.
    pub fn boresight_sigma(&self) -> f64 {
        boresight_of(&self.covariance)
    }

    /// The roll's 1-sigma, radians, when known.
    pub fn roll_sigma(&self) -> Option<f64> {
        self.roll_known
            .then(|| self.covariance[(2, 2)].max(0.0).sqrt())
    }

    /// The calibration's part of the boresight 1-sigma, radians.
    pub fn model_boresight_sigma(&self) -> f64 {
        boresight_of(&self.model)
    }

    /// The calibration's part of the roll 1-sigma, radians, when known.
    pub fn model_roll_sigma(&self) -> Option<f64> {
        self.roll_known.then(|| self.model[(2, 2)].max(0.0).sqrt())
    }
}

impl CalibratedModel {
    /// The covariance of [`CalibratedModel::predict_at`] at `angles`, for a tracker attitude
    /// with covariance `tracker_cov` (tracker components, rad^2), under `u`.
    pub fn prediction_covariance(
        &self,
        u: &PredictionUncertainty,
        tracker_cov: &Matrix3<f64>,
        angles: &GimbalAngles,
    ) -> PredictionCovariance {
        let p = self.chain.to_parameters();
        let bv = Vector3::new(p[0], p[1], p[2]);
        let mv = Vector3::new(p[4], p[5], p[6]);
        let (b, n, m) = (
            UnitQuaternion::from_scaled_axis(bv),
            about_z(p[3]),
            UnitQuaternion::from_scaled_axis(mv),
        );
        let (c3, c4) = (about_y(angles.outer()), about_x(angles.inner()));
        let mc4 = m * c4;
        let pm = (mc4 * n * c3).to_rotation_matrix().into_inner();
        let c21 =
            self.mounts.body_to_gimbal_base.quaternion() * self.mounts.tracker_to_body.quaternion();
        let g = (mc4 * n * c3 * b * c21).to_rotation_matrix().into_inner();
        let (parameters, roll_known) = match &u.parameters {
            ParameterCovariance::Chain(c) => {
                let mut j = SMatrix::<f64, 3, 7>::zeros();
                j.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(pm * left_jacobian(&bv)));
                j.fixed_view_mut::<3, 1>(0, 3)
                    .copy_from(&(mc4 * Vector3::z()));
                j.fixed_view_mut::<3, 3>(0, 4)
                    .copy_from(&left_jacobian(&mv));
                let s = SMatrix::<f64, 7, 7>::from_fn(|r, s| c[r][s]);
                (j * s * j.transpose(), true)
            }
            &ParameterCovariance::Angles {
                covariance,
                roll_known,
            } => {
                // The constant-T models put all of T in the mounting: B = I, gamma = 0.
                let t = Rotation::<NominalCamera, Camera>::from_quaternion_unchecked(m);
                let [a, bb, _] = angles_from_t(&t);
                let k = two_angle_jacobian(a, bb);
                let mut s = Matrix3::from_fn(|r, c| covariance[r][c]);
                if !roll_known {
                    for i in 0..3 {
                        s[(2, i)] = 0.0;
                        s[(i, 2)] = 0.0;
                    }
                }
                (k * s * k.transpose(), roll_known)
            }
        };
        let noise = FrameNoise {
            camera: Matrix3::zeros(),
            tracker: g * tracker_cov * g.transpose(),
            outer: (mc4 * n) * Vector3::y(),
            inner: m * Vector3::x(),
        };
        PredictionCovariance {
            covariance: parameters + u.noise.covariance(&noise),
            model: parameters,
            roll_known,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_frames::gimbal::Mounts;
    use boresight_frames::misalignment::ChainErrors;
    use boresight_frames::{ARCSEC_PER_RAD, Icrs, StarTracker};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    const AS: f64 = 1.0 / ARCSEC_PER_RAD;

    fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        StandardNormal.sample(rng)
    }

    /// The analytic covariance against a brute-force one: parameters drawn from their
    /// covariance, the tracker's error, the jitter, each prediction compared with the true
    /// camera. 40,000 draws: a variance to 0.7 % (1 standard error); the tolerance is 4 %.
    #[test]
    fn prediction_covariance_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mounts = Mounts {
            tracker_to_body: Rotation::from_axis_angle([1.0, 0.2, 0.0], 1.2).unwrap(),
            body_to_gimbal_base: Rotation::from_axis_angle([0.0, 0.0, 1.0], 0.5).unwrap(),
        };
        let truth = [100.0, -80.0, 200.0, 45.0, -300.0, 150.0, 600.0].map(|v| v * AS);
        // A correlated parameter covariance: L L^T with L lower triangular, a few arcsec.
        let l = SMatrix::<f64, 7, 7>::from_fn(|r, c| match r.cmp(&c) {
            std::cmp::Ordering::Equal => (2.0 + r as f64) * AS,
            std::cmp::Ordering::Greater => 0.7 * AS,
            std::cmp::Ordering::Less => 0.0,
        });
        let sigma_p = l * l.transpose();
        let tracker_cov =
            Matrix3::from_diagonal(&Vector3::new(2.0, 2.0, 15.0).map(|s| (s * AS).powi(2)));
        let noise = NoiseComponents {
            camera_factor: 1.0,
            tracker_factor: 1.3,
            outer_jitter: 20.0 * AS,
            inner_jitter: 6.0 * AS,
        };
        let model = CalibratedModel {
            mounts,
            terms: Default::default(),
            values: Default::default(),
            chain: ChainErrors::from_parameters(&truth),
        };
        let u = PredictionUncertainty {
            parameters: ParameterCovariance::Chain(Box::new(
                [0, 1, 2, 3, 4, 5, 6].map(|r| [0, 1, 2, 3, 4, 5, 6].map(|c| sigma_p[(r, c)])),
            )),
            noise,
        };
        let angles = GimbalAngles::new(0.7, -0.3).unwrap();
        let analytic = model
            .prediction_covariance(&u, &tracker_cov, &angles)
            .covariance;
        let tracker_true =
            Rotation::<Icrs, StarTracker>::from_axis_angle([0.3, -1.0, 0.5], 2.0).unwrap();
        let camera_true = model.predict_at(&tracker_true, &angles);
        let n = 40_000;
        let mut empirical = Matrix3::zeros();
        let ts = (tracker_cov * noise.tracker_factor).map(f64::sqrt);
        for _ in 0..n {
            let z = SMatrix::<f64, 7, 1>::from_fn(|_, _| gauss(&mut rng));
            let e = l * z;
            let p: [f64; 7] = std::array::from_fn(|i| truth[i] + e[i]);
            let estimated = CalibratedModel {
                mounts,
                terms: Default::default(),
                values: Default::default(),
                chain: ChainErrors::from_parameters(&p),
            };
            let dt = Vector3::new(
                ts[(0, 0)] * gauss(&mut rng),
                ts[(1, 1)] * gauss(&mut rng),
                ts[(2, 2)] * gauss(&mut rng),
            );
            let measured = Rotation::<Icrs, StarTracker>::from_quaternion_unchecked(
                UnitQuaternion::from_scaled_axis(dt) * tracker_true.quaternion(),
            );
            // The encoders read the true angles minus the jitter.
            let read = GimbalAngles::new(
                angles.outer() - noise.outer_jitter * gauss(&mut rng),
                angles.inner() - noise.inner_jitter * gauss(&mut rng),
            )
            .unwrap();
            let predicted = estimated.predict_at(&measured, &read);
            let err = (predicted.quaternion() * camera_true.quaternion().inverse()).scaled_axis();
            empirical += err * err.transpose() / n as f64;
        }
        for i in 0..3 {
            let (a, e) = (analytic[(i, i)], empirical[(i, i)]);
            assert!(
                (a / e - 1.0).abs() < 0.04,
                "axis {i}: analytic {a:e}, brute force {e:e}"
            );
        }
        // The cross terms, relative to the diagonal.
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let scale = (empirical[(i, i)] * empirical[(j, j)]).sqrt();
            assert!(
                (analytic[(i, j)] - empirical[(i, j)]).abs() < 0.03 * scale,
                "({i}, {j}): {} vs {}",
                analytic[(i, j)],
                empirical[(i, j)]
            );
        }
    }

    /// A constant T: the angles' covariance through `K`; the paper's model (no roll) reports
    /// no roll sigma and a boresight sigma from its two angles.
    #[test]
    fn a_constant_t_maps_its_angles_and_the_paper_has_no_roll() {
        let t = crate::t_from_angles(0.8f64.to_radians(), 1.05f64.to_radians(), 0.0);
        let model = CalibratedModel {
            mounts: Mounts::identity(),
            terms: Default::default(),
            values: Default::default(),
            chain: ChainErrors {
                base: Vector3::zeros(),
                nonorthogonality: 0.0,
                mounting: t.rotation_vector(),
            },
        };
        let s = 2.0 * AS;
        let cov = [
            [s * s, 0.0, 0.0],
            [0.0, s * s, 0.0],
            [0.0, 0.0, 1e-4 * s * s],
        ];
        let paper = PredictionUncertainty {
            parameters: ParameterCovariance::Angles {
                covariance: cov,
                roll_known: false,
            },
            noise: NoiseComponents {
                tracker_factor: 0.0,
                ..NoiseComponents::STATED
            },
        };
        let c = model.prediction_covariance(&paper, &Matrix3::zeros(), &GimbalAngles::zero());
        assert_eq!(c.roll_sigma(), None);
        // Both angles move the boresight at first order: sqrt(2) s, to the cosines.
        assert!((c.boresight_sigma() / (2.0f64.sqrt() * s) - 1.0).abs() < 1e-3);
    }
}
