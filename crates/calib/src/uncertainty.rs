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
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{Camera, Icrs, NominalCamera, Rotation, StarTracker};
use nalgebra::{Matrix3, SMatrix, UnitQuaternion, Vector3};

use crate::noise::{FrameNoise, NoiseComponents};
use crate::so3::{about_x, about_y, about_z, left_jacobian};
use crate::two_angle::two_angle_jacobian;
use crate::{CalibratedModel, ParameterUnit, angles_from_t};

/// The covariance of a calibration's parameters, in its model's parameterisation, radians^2.
#[derive(Debug, Clone, PartialEq)]
pub enum ParameterCovariance {
    /// The full model's seven chain parameters.
    Chain(Box<[[f64; 7]; 7]>),
    /// The full model's chain parameters and optional terms, in the order of the model's
    /// `terms.names()` and in the parameters' units (radians, seconds, ratios).
    ChainAndTerms(Vec<Vec<f64>>),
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
    /// The covariance of [`CalibratedModel::predict_true`] at `angles` and frame time
    /// `time_s` (without motion), for a tracker attitude with covariance `tracker_cov`
    /// (tracker components, rad^2), under `u`.
    pub fn prediction_covariance(
        &self,
        u: &PredictionUncertainty,
        tracker_cov: &Matrix3<f64>,
        angles: &GimbalAngles,
        time_s: f64,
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
        let mut j = SMatrix::<f64, 3, 7>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(pm * left_jacobian(&bv)));
        j.fixed_view_mut::<3, 1>(0, 3)
            .copy_from(&(mc4 * Vector3::z()));
        j.fixed_view_mut::<3, 3>(0, 4)
            .copy_from(&left_jacobian(&mv));
        let (parameters, roll_known) = match &u.parameters {
            ParameterCovariance::Chain(c) => {
                let s = SMatrix::<f64, 7, 7>::from_fn(|r, s| c[r][s]);
                (j * s * j.transpose(), true)
            }
            ParameterCovariance::ChainAndTerms(c) => {
                let full = self.with_term_columns(&j, angles, time_s);
                let n = full.ncols();
                let s = nalgebra::DMatrix::from_fn(n, n, |r, k| {
                    c.get(r).and_then(|row| row.get(k)).copied().unwrap_or(0.0)
                });
                (
                    Matrix3::from_iterator((&full * s * full.transpose()).iter().copied()),
                    true,
                )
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

    /// The chain's Jacobian `j` (camera perturbation per parameter) extended by the terms'
    /// columns, by central differences of [`CalibratedModel::predict_true`] itself (the
    /// perturbation of the camera does not depend on the tracker attitude, taken as the
    /// identity): for a time offset without motion the column is zero, the true camera at an
    /// instant not depending on the clocks.
    fn with_term_columns(
        &self,
        j: &SMatrix<f64, 3, 7>,
        angles: &GimbalAngles,
        time_s: f64,
    ) -> nalgebra::Matrix3xX<f64> {
        let layout = self.terms.layout();
        let units = self.terms.units();
        let p = layout.pack(&self.chain.to_parameters(), &self.values);
        let mut full = nalgebra::Matrix3xX::zeros(layout.n);
        full.fixed_view_mut::<3, 7>(0, 0).copy_from(j);
        let tracker =
            Rotation::<Icrs, StarTracker>::from_quaternion_unchecked(UnitQuaternion::identity());
        let at = |q: &[f64]| {
            let mut chain = [0.0; 7];
            chain.copy_from_slice(&q[..7]);
            let model = CalibratedModel {
                chain: ChainErrors::from_parameters(&chain),
                values: layout.values(q),
                ..*self
            };
            model.predict_true(&tracker, angles, time_s, None)
        };
        for k in 7..layout.n {
            let h = match units[k] {
                ParameterUnit::Radian | ParameterUnit::Ratio => 1e-6,
                ParameterUnit::Second => 1e-3,
            };
            let (mut up, mut down) = (p.clone(), p.clone());
            up[k] += h;
            down[k] -= h;
            let w = (at(&up) * at(&down).inverse()).rotation_vector() / (2.0 * h);
            full.fixed_view_mut::<3, 1>(0, k).copy_from(&w);
        }
        full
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
    /// camera (and, for the calibration's part alone, with the perfect calibration's
    /// prediction from the same row). 40,000 draws: a variance to 0.7 % (1 standard error);
    /// the tolerance is 4 %, and 2 % on the sigmas reported.
    fn prediction_covariance_against_brute_force(truth: [f64; 7], seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mounts = Mounts {
            tracker_to_body: Rotation::from_axis_angle([1.0, 0.2, 0.0], 1.2).unwrap(),
            body_to_gimbal_base: Rotation::from_axis_angle([0.0, 0.0, 1.0], 0.5).unwrap(),
        };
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
        let predicted_covariance = model.prediction_covariance(&u, &tracker_cov, &angles, 0.0);
        let analytic = predicted_covariance.covariance;
        let tracker_true =
            Rotation::<Icrs, StarTracker>::from_axis_angle([0.3, -1.0, 0.5], 2.0).unwrap();
        let camera_true = model.predict_at(&tracker_true, &angles);
        let n = 40_000;
        let mut empirical = Matrix3::zeros();
        // The calibration's part alone: against the perfect calibration's prediction from the
        // same (noisy) row.
        let mut empirical_model = Matrix3::zeros();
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
            let perfect = model.predict_at(&measured, &read);
            let err = (predicted.quaternion() * perfect.quaternion().inverse()).scaled_axis();
            empirical_model += err * err.transpose() / n as f64;
        }
        // The sigmas reported: from the same covariances, to the same 4 % (2 % on a sigma).
        let c = &predicted_covariance;
        let within = |got: f64, want: f64| (got / want - 1.0).abs() < 0.02;
        let boresight = |m: &Matrix3<f64>| (m[(0, 0)] + m[(1, 1)]).sqrt();
        assert!(within(c.boresight_sigma(), boresight(&empirical)), "{c:?}");
        assert!(
            within(c.roll_sigma().unwrap(), empirical[(2, 2)].sqrt()),
            "{c:?}"
        );
        assert!(
            within(c.model_boresight_sigma(), boresight(&empirical_model)),
            "{c:?}"
        );
        assert!(
            within(
                c.model_roll_sigma().unwrap(),
                empirical_model[(2, 2)].sqrt()
            ),
            "{c:?}"
        );
        // The noise is a good share of the whole: the two are told apart.
        assert!(
            c.model_boresight_sigma() < 0.8 * c.boresight_sigma(),
            "{c:?}"
        );
        for i in 0..3 {
            let (a, e) = (c.model[(i, i)], empirical_model[(i, i)]);
            assert!(
                (a / e - 1.0).abs() < 0.04,
                "axis {i}: the model's part {a:e}, brute force {e:e}"
            );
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

    #[test]
    fn prediction_covariance_matches_brute_force() {
        // Errors of arcseconds to minutes, as calibrations find them.
        let truth = [100.0, -80.0, 200.0, 45.0, -300.0, 150.0, 600.0].map(|v| v * AS);
        prediction_covariance_against_brute_force(truth, 11);
    }

    #[test]
    fn prediction_covariance_matches_brute_force_for_errors_of_degrees() {
        // Base, non-orthogonality and mounting of 5 to 20 degrees: the Jacobian's rotations
        // (N, B, M C4) are far from the identity, so a product taken in the wrong order or
        // inverted shows (at arcsecond errors it moves the covariance by 1e-4 of itself).
        let truth = [5.0, -8.0, 12.0, 15.0, -20.0, 10.0, 6.0].map(f64::to_radians);
        prediction_covariance_against_brute_force(truth, 13);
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
        let c = model.prediction_covariance(&paper, &Matrix3::zeros(), &GimbalAngles::zero(), 0.0);
        assert_eq!((c.roll_sigma(), c.model_roll_sigma()), (None, None));
        // No tracker, no jitter: the whole is the calibration's part.
        assert_eq!(c.model_boresight_sigma(), c.boresight_sigma());
        // Unknown, the roll variance is dropped, whatever it is (the roll reaches the
        // boresight through the angles' cross terms, 1 % here); known, it passes through K
        // (its roll row is 1 to 1e-4).
        let with_roll = |variance: f64, roll_known: bool| {
            let mut covariance = cov;
            covariance[2][2] = variance;
            let u = PredictionUncertainty {
                parameters: ParameterCovariance::Angles {
                    covariance,
                    roll_known,
                },
                noise: paper.noise,
            };
            model.prediction_covariance(&u, &Matrix3::zeros(), &GimbalAngles::zero(), 0.0)
        };
        let big = (10.0 * s).powi(2);
        assert_eq!(with_roll(big, false), c);
        let known = with_roll(big, true);
        assert!(
            (known.roll_sigma().unwrap() / (10.0 * s) - 1.0).abs() < 1e-3,
            "{known:?}"
        );
        assert_eq!(known.model_roll_sigma(), known.roll_sigma());
        // Both angles move the boresight at first order: sqrt(2) s, to the cosines.
        assert!((c.boresight_sigma() / (2.0f64.sqrt() * s) - 1.0).abs() < 1e-3);
    }

    /// With optional terms, the parameters' part of the prediction covariance against a
    /// brute-force one: chain and terms (encoder scales, once-per-revolution, first harmonics)
    /// drawn jointly from a correlated covariance, each prediction of `predict_true` compared
    /// with that of the mean; 20,000 draws (a variance to 1 %), tolerance 5 % on each axis.
    #[test]
    fn prediction_covariance_with_terms_matches_brute_force() {
        use crate::{Breathing, ModelTerms, TermValues};
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let terms = ModelTerms {
            encoder_scale: true,
            encoder_once_per_rev: true,
            breathing: Some(Breathing {
                period_s: 5400.0,
                phase_epoch_s: 0.0,
                harmonics: 1,
            }),
            ..ModelTerms::default()
        };
        let layout = terms.layout();
        let n = layout.n;
        let units = terms.units();
        // Standard deviations of a few arcsec, 30 ppm for the scales, correlated through L.
        let unit_sigma = |i: usize| match units[i] {
            ParameterUnit::Ratio => 30e-6,
            _ => (2.0 + (i % 5) as f64) * AS,
        };
        let l = nalgebra::DMatrix::from_fn(n, n, |r, c| match r.cmp(&c) {
            std::cmp::Ordering::Equal => unit_sigma(r),
            std::cmp::Ordering::Greater if r < c + 3 => 0.5 * unit_sigma(r),
            _ => 0.0,
        });
        let sigma_p = &l * l.transpose();
        let chain = [100.0, -80.0, 200.0, 45.0, -300.0, 150.0, 600.0].map(|v| v * AS);
        let mut values = TermValues {
            encoder_scale: [50e-6, -20e-6],
            ..TermValues::default()
        };
        values.breathing[0][6] = 5.0 * AS;
        let model = CalibratedModel {
            mounts: Mounts::identity(),
            chain: ChainErrors::from_parameters(&chain),
            terms,
            values,
        };
        let u = PredictionUncertainty {
            parameters: ParameterCovariance::ChainAndTerms(
                (0..n)
                    .map(|r| (0..n).map(|c| sigma_p[(r, c)]).collect())
                    .collect(),
            ),
            noise: NoiseComponents::STATED,
        };
        let angles = GimbalAngles::new(1.9, -0.6).unwrap();
        let time_s = 1234.0;
        let analytic = model
            .prediction_covariance(&u, &Matrix3::zeros(), &angles, time_s)
            .model;
        let tracker =
            Rotation::<Icrs, StarTracker>::from_axis_angle([0.3, -1.0, 0.5], 2.0).unwrap();
        let mean = model.predict_true(&tracker, &angles, time_s, None);
        let p0 = layout.pack(&chain, &values);
        let draws = 20_000;
        let mut empirical = Matrix3::zeros();
        for _ in 0..draws {
            let z = nalgebra::DVector::from_fn(n, |_, _| gauss(&mut rng));
            let e = &l * z;
            let p: Vec<f64> = (0..n).map(|i| p0[i] + e[i]).collect();
            let mut c = [0.0; 7];
            c.copy_from_slice(&p[..7]);
            let drawn = CalibratedModel {
                chain: ChainErrors::from_parameters(&c),
                values: layout.values(&p),
                ..model
            };
            let d = (drawn.predict_true(&tracker, &angles, time_s, None) * mean.inverse())
                .rotation_vector();
            empirical += d * d.transpose() / draws as f64;
        }
        for k in 0..3 {
            let (a, b) = (analytic[(k, k)], empirical[(k, k)]);
            assert!(
                (a - b).abs() <= 0.05 * b,
                "axis {k}: analytic {a:e}, brute force {b:e}"
            );
        }
        // The terms matter here: without them the same draws' chain part alone is smaller.
        let chain_only = PredictionUncertainty {
            parameters: ParameterCovariance::Chain(Box::new(std::array::from_fn(|r| {
                std::array::from_fn(|c| sigma_p[(r, c)])
            }))),
            noise: NoiseComponents::STATED,
        };
        let partial = model
            .prediction_covariance(&chain_only, &Matrix3::zeros(), &angles, time_s)
            .model;
        assert!(partial.trace() < 0.9 * empirical.trace());
    }
}
