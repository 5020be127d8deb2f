//! The residuals' noise model, estimated from the residuals themselves: variance components by
//! sensor and gimbal axis, and a sandwich covariance that checks them.
//!
//! # Model
//!
//! A frame's residual (camera components, radians) has the covariance
//!
//! ```text
//! C_i = k_c C_cam,i + k_t C_trk,i + s_a^2 u_i u_i^T + s_b^2 v_i v_i^T
//! ```
//!
//! - `C_cam,i` is the camera covariance the frame states (QUEST's), `C_trk,i` the tracker's
//!   mapped into camera components; `k_c`, `k_t` scale them (1 when the sensors state their
//!   noise right);
//! - `s_a`, `s_b` are the gimbal's jitter on the outer and inner axis that the encoders do not
//!   see (the paper's `d_alpha_RMS`, `d_beta_RMS`): a jitter `da` on the outer angle turns the
//!   camera about the outer axis seen in the camera frame, `u_i = M C4(beta_i) N e_y`, and `db`
//!   on the inner angle about `v_i = M e_x` (for the two-angle model `u_i = T C4(beta_i) e_y`,
//!   `v_i = T e_x`).
//!
//! # Estimate
//!
//! The components `theta = (k_c, k_t, s_a^2, s_b^2)` are estimated by Helmert's variance
//! component estimation (iterated MINQUE, which converges to REML): with `W_i = C_i^-1` at the
//! current components and the residuals `e_i` at the current fit,
//!
//! ```text
//! sum_l F_kl theta_l = q_k,   F_kl = sum_i tr(W_i V_k,i W_i V_l,i),   q_k = sum_i e_i^T W_i V_k,i W_i e_i
//! ```
//!
//! (the expected value of `q_k` is `sum_l F_kl theta_l` when the model holds), with `q` scaled by
//! `3n / (3n - p)` for the `p` fitted parameters. A component whose design is zero (a noise-free
//! tracker) or whose estimate would be negative is held at zero (the sensor factors at
//! [`FACTOR_FLOOR`], so that the covariance stays positive definite) and the others re-solved.
//! The fit and the components are iterated to a fixed point (at most
//! [`MAX_COMPONENT_ITERATIONS`]).
//!
//! # Check
//!
//! The sandwich covariance `H^-1 (sum_i g_i g_i^T) H^-1`, with `g_i` frame `i`'s weighted
//! gradient, holds whatever the noise (for independent frames). Its ratio to the model
//! covariance's sigmas is reported; where a sigma ratio is further from 1 than
//! [`sandwich_tolerance`] (4 of the sandwich's own relative standard errors, `sqrt(2 / n)`,
//! and at least 10 %) on at least [`SANDWICH_MIN_FRAMES`] frames, the noise model does not
//! describe the data and the sandwich covariance is the one reported
//! ([`CovarianceMethod::Sandwich`]). That happens, for example, when the residuals carry
//! second-order terms of a large jitter (products of the two axes' jitter, which the
//! components take as independent noise across the optical axis although they are not).

use nalgebra::{DMatrix, Matrix3, Matrix4, Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// The smallest sensor factor: 1e-4 (a sensor a hundred times better than it states).
pub const FACTOR_FLOOR: f64 = 1e-4;
/// Outer iterations of fit and components.
pub const MAX_COMPONENT_ITERATIONS: usize = 30;
/// Relative change of every component's standard deviation below which the components have
/// converged.
pub const COMPONENT_TOLERANCE: f64 = 1e-4;
/// The sandwich's sigmas scatter by about `sqrt(2 / n)` (relative) over `n` frames: a ratio
/// further than this many of those from 1 (and at least [`SANDWICH_MIN_TOLERANCE`]) is a
/// disagreement.
pub const SANDWICH_AGREEMENT_SIGMAS: f64 = 4.0;
/// The smallest relative disagreement that overrules the model, however many frames.
pub const SANDWICH_MIN_TOLERANCE: f64 = 0.1;
/// Frames needed before the sandwich may overrule the model.
pub const SANDWICH_MIN_FRAMES: usize = 200;

/// The relative tolerance of the sandwich check over `frames` frames.
pub fn sandwich_tolerance(frames: usize) -> f64 {
    (SANDWICH_AGREEMENT_SIGMAS * (2.0 / frames.max(1) as f64).sqrt()).max(SANDWICH_MIN_TOLERANCE)
}

/// How the residuals' noise is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum NoiseModel {
    /// The stated covariances, scaled by one variance factor when the residuals are larger
    /// (`max(1, variance_factor)`): the behaviour before variance components.
    Stated,
    /// Variance components by sensor and gimbal axis, estimated with the fit (the default).
    #[default]
    Components,
}

/// The variance components.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseComponents {
    /// Factor on the stated camera covariance.
    pub camera_factor: f64,
    /// Factor on the stated tracker covariance.
    pub tracker_factor: f64,
    /// Outer-axis gimbal jitter unseen by the encoders, 1-sigma, radians.
    pub outer_jitter: f64,
    /// Inner-axis gimbal jitter unseen by the encoders, 1-sigma, radians.
    pub inner_jitter: f64,
}

impl NoiseComponents {
    /// The stated covariances, no jitter.
    pub const STATED: Self = Self {
        camera_factor: 1.0,
        tracker_factor: 1.0,
        outer_jitter: 0.0,
        inner_jitter: 0.0,
    };

    fn from_theta(t: &Vector4<f64>) -> Self {
        Self {
            camera_factor: t[0],
            tracker_factor: t[1],
            outer_jitter: t[2].max(0.0).sqrt(),
            inner_jitter: t[3].max(0.0).sqrt(),
        }
    }

    /// The covariance of a frame's residual under these components.
    pub(crate) fn covariance(&self, f: &FrameNoise) -> Matrix3<f64> {
        f.camera * self.camera_factor
            + f.tracker * self.tracker_factor
            + f.outer * f.outer.transpose() * (self.outer_jitter * self.outer_jitter)
            + f.inner * f.inner.transpose() * (self.inner_jitter * self.inner_jitter)
    }

    /// Largest relative change of a component's standard deviation (factors as sigmas too),
    /// jitters compared with the larger of the two and a floor of 1e-12 rad.
    fn change(&self, other: &Self) -> f64 {
        let rel = |a: f64, b: f64, floor: f64| (a - b).abs() / a.abs().max(b.abs()).max(floor);
        let jitter_floor = self
            .outer_jitter
            .max(self.inner_jitter)
            .max(other.outer_jitter.max(other.inner_jitter))
            .max(1e-12);
        [
            rel(self.camera_factor.sqrt(), other.camera_factor.sqrt(), 1e-12),
            rel(
                self.tracker_factor.sqrt(),
                other.tracker_factor.sqrt(),
                1e-12,
            ),
            rel(self.outer_jitter, other.outer_jitter, jitter_floor),
            rel(self.inner_jitter, other.inner_jitter, jitter_floor),
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }
}

/// Which covariance an estimate reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CovarianceMethod {
    /// The stated covariances times `max(1, variance_factor)` ([`NoiseModel::Stated`]).
    StatedScaled,
    /// The estimated variance components.
    Components,
    /// The sandwich covariance: the components did not describe the residuals.
    Sandwich,
}

/// What the noise estimation found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseReport {
    /// The model asked for.
    pub model: NoiseModel,
    /// The components the weights and covariance use ([`NoiseComponents::STATED`] for
    /// [`NoiseModel::Stated`]).
    pub components: NoiseComponents,
    /// Which covariance is reported.
    pub method: CovarianceMethod,
    /// Fit-and-components iterations done (1 for [`NoiseModel::Stated`]).
    pub iterations: usize,
    /// Whether the components reached their fixed point.
    pub converged: bool,
    /// Components held at zero (or the factor floor): no design (the sensor states no noise)
    /// or a negative estimate. Names: `camera`, `tracker`, `outer jitter`, `inner jitter`.
    pub held: Vec<String>,
    /// Standard errors of the outer and inner jitter, radians (`None` when held or not
    /// estimated), from the components' Fisher information (`Cov(theta) = 2 F^-1` for
    /// Gaussian residuals).
    pub jitter_standard_error: [Option<f64>; 2],
    /// Per parameter, the sandwich sigma over the model sigma (`None` where not estimable).
    pub sandwich_ratio: Vec<Option<f64>>,
}

const COMPONENT_NAMES: [&str; 4] = ["camera", "tracker", "outer jitter", "inner jitter"];

/// One frame's noise design: its stated covariances and jitter axes, in camera components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrameNoise {
    pub(crate) camera: Matrix3<f64>,
    pub(crate) tracker: Matrix3<f64>,
    pub(crate) outer: Vector3<f64>,
    pub(crate) inner: Vector3<f64>,
}

/// The sums of Helmert's equations over the frames.
#[derive(Debug, Clone)]
pub(crate) struct ComponentSums {
    f: Matrix4<f64>,
    q: Vector4<f64>,
    frames: usize,
}

impl ComponentSums {
    pub(crate) fn new() -> Self {
        Self {
            f: Matrix4::zeros(),
            q: Vector4::zeros(),
            frames: 0,
        }
    }

    /// Adds frame `f` with raw residual `e` under the components `c`; `None` when its
    /// covariance is singular.
    pub(crate) fn add(
        &mut self,
        f: &FrameNoise,
        c: &NoiseComponents,
        e: &Vector3<f64>,
    ) -> Option<()> {
        let w = c.covariance(f).try_inverse()?;
        let a = w * e;
        let v = [
            f.camera,
            f.tracker,
            f.outer * f.outer.transpose(),
            f.inner * f.inner.transpose(),
        ];
        let b = v.map(|vk| w * vk);
        for k in 0..4 {
            self.q[k] += (a.transpose() * v[k] * a)[0];
            for l in k..4 {
                let t = (b[k] * b[l]).trace();
                self.f[(k, l)] += t;
                if l != k {
                    self.f[(l, k)] += t;
                }
            }
        }
        self.frames += 1;
        Some(())
    }

    /// The next components, for a fit of `parameters` parameters; the names of those held.
    pub(crate) fn solve(&self, parameters: usize) -> (NoiseComponents, Vec<String>) {
        let n = 3 * self.frames;
        let dof_scale = if n > parameters {
            n as f64 / (n - parameters) as f64
        } else {
            1.0
        };
        let q = self.q * dof_scale;
        // Components with no design are never active.
        let mut active = [0, 1, 2, 3].map(|k| self.f[(k, k)] > 0.0);
        let mut theta;
        loop {
            let idx: Vec<usize> = (0..4).filter(|&k| active[k]).collect();
            theta = Vector4::zeros();
            if !idx.is_empty() {
                let m = idx.len();
                let mut fa = nalgebra::DMatrix::<f64>::zeros(m, m);
                let mut qa = nalgebra::DVector::<f64>::zeros(m);
                for (r, &k) in idx.iter().enumerate() {
                    qa[r] = q[k];
                    for (s, &l) in idx.iter().enumerate() {
                        fa[(r, s)] = self.f[(k, l)];
                    }
                }
                match fa.clone().cholesky() {
                    Some(ch) => {
                        let x = ch.solve(&qa);
                        for (r, &k) in idx.iter().enumerate() {
                            theta[k] = x[r];
                        }
                    }
                    None => {
                        // Collinear designs (e.g. camera and tracker covariances of the same
                        // shape on every frame): drop the weakest and try again.
                        let weakest = idx
                            .iter()
                            .copied()
                            .min_by(|&a, &b| self.f[(a, a)].total_cmp(&self.f[(b, b)]))
                            .unwrap_or(0);
                        active[weakest] = false;
                        continue;
                    }
                }
            }
            // The most negative active component is held, and the rest re-solved.
            let worst = (0..4)
                .filter(|&k| active[k] && theta[k] <= 0.0)
                .min_by(|&a, &b| theta[a].total_cmp(&theta[b]));
            match worst {
                Some(k) => active[k] = false,
                None => break,
            }
        }
        let mut held = Vec::new();
        for k in 0..4 {
            if !active[k] {
                held.push(COMPONENT_NAMES[k].to_owned());
                theta[k] = 0.0;
            }
        }
        // The sensor factors stay above the floor, so that the covariance stays positive
        // definite (and noise-free data do not drive it to zero).
        theta[0] = theta[0].max(FACTOR_FLOOR);
        theta[1] = theta[1].max(FACTOR_FLOOR);
        (NoiseComponents::from_theta(&theta), held)
    }

    /// Standard errors of the variance components `theta` over the components not held
    /// (`Cov(theta) = 2 F^-1` over them), `None` for the held ones.
    pub(crate) fn standard_errors(&self, held: &[String]) -> [Option<f64>; 4] {
        let idx: Vec<usize> = (0..4)
            .filter(|&k| !held.iter().any(|h| h == COMPONENT_NAMES[k]) && self.f[(k, k)] > 0.0)
            .collect();
        let mut out = [None; 4];
        let m = idx.len();
        let mut fa = nalgebra::DMatrix::<f64>::zeros(m, m);
        for (r, &k) in idx.iter().enumerate() {
            for (s, &l) in idx.iter().enumerate() {
                fa[(r, s)] = self.f[(k, l)];
            }
        }
        if let Some(inv) = fa.try_inverse() {
            for (r, &k) in idx.iter().enumerate() {
                out[k] = Some((2.0 * inv[(r, r)]).max(0.0).sqrt());
            }
        }
        out
    }

    /// Standard errors of the two jitters (radians) at the components `c`, from those of
    /// their variances: `se(s) = se(s^2) / (2 s)`.
    pub(crate) fn jitter_standard_errors(&self, c: &NoiseComponents) -> [Option<f64>; 2] {
        let held: Vec<String> = [(2, c.outer_jitter), (3, c.inner_jitter)]
            .iter()
            .filter(|(_, s)| *s <= 0.0)
            .map(|(k, _)| COMPONENT_NAMES[*k].to_owned())
            .collect();
        let se = self.standard_errors(&held);
        [
            se[2].map(|v| v / (2.0 * c.outer_jitter)),
            se[3].map(|v| v / (2.0 * c.inner_jitter)),
        ]
    }

    /// Whether the components moved by less than [`COMPONENT_TOLERANCE`].
    pub(crate) fn converged(a: &NoiseComponents, b: &NoiseComponents) -> bool {
        a.change(b) < COMPONENT_TOLERANCE
    }
}

/// The sandwich "meat", `sum_i g_i g_i^T`, over the parameters.
#[derive(Debug, Clone)]
pub(crate) struct Sandwich {
    meat: DMatrix<f64>,
}

impl Sandwich {
    pub(crate) fn new(parameters: usize) -> Self {
        Self {
            meat: DMatrix::zeros(parameters, parameters),
        }
    }

    /// Adds a frame's weighted gradient `g_i`.
    pub(crate) fn add(&mut self, g: &[f64]) {
        let n = g.len();
        for j in 0..n {
            for i in 0..n {
                self.meat[(i, j)] += g[i] * g[j];
            }
        }
    }

    /// `H^-1 meat H^-1` for the (pseudo-)inverse normal matrix `h_inv`.
    pub(crate) fn covariance(&self, h_inv: &DMatrix<f64>) -> DMatrix<f64> {
        h_inv * &self.meat * h_inv
    }
}

/// Sandwich over model sigma per parameter, from the two covariances' diagonals; `None` where
/// the model variance is not positive.
pub(crate) fn sigma_ratios(
    model: &DMatrix<f64>,
    sandwich: &DMatrix<f64>,
    estimable: &[bool],
) -> Vec<Option<f64>> {
    (0..model.nrows())
        .map(|i| {
            (estimable[i] && model[(i, i)] > 0.0)
                .then(|| (sandwich[(i, i)].max(0.0) / model[(i, i)]).sqrt())
        })
        .collect()
}

/// Whether the sandwich overrules the model: enough frames and some ratio out of agreement.
pub(crate) fn sandwich_overrules(ratios: &[Option<f64>], frames: usize) -> bool {
    let tolerance = sandwich_tolerance(frames);
    frames >= SANDWICH_MIN_FRAMES
        && ratios
            .iter()
            .flatten()
            .any(|&r| (r - 1.0).abs() > tolerance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Frames of random residuals drawn from known components: Helmert's estimate recovers
    /// them within a few standard errors (the relative standard error of a variance from
    /// `n` frames is about `sqrt(2 / n)`).
    #[test]
    fn helmert_recovers_known_components() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let truth = NoiseComponents {
            camera_factor: 2.0,
            tracker_factor: 0.5,
            outer_jitter: 30e-6,
            inner_jitter: 10e-6,
        };
        let normal = Normal::new(0.0, 1.0).unwrap();
        let frames: Vec<FrameNoise> = (0..4000)
            .map(|i| {
                let b = 0.001 * i as f64;
                FrameNoise {
                    camera: Matrix3::from_diagonal(&Vector3::new(25e-12, 25e-12, 400e-12)),
                    tracker: {
                        let r = nalgebra::Rotation3::from_euler_angles(b, 2.0 * b, 0.3);
                        let d = Matrix3::from_diagonal(&Vector3::new(100e-12, 100e-12, 5000e-12));
                        r.matrix() * d * r.matrix().transpose()
                    },
                    outer: Vector3::new(0.0, b.cos(), b.sin()),
                    inner: Vector3::x(),
                }
            })
            .collect();
        let residuals: Vec<Vector3<f64>> = frames
            .iter()
            .map(|f| {
                let c = truth.covariance(f);
                let l = c.cholesky().unwrap().l();
                l * Vector3::from_fn(|_, _| normal.sample(&mut rng))
            })
            .collect();
        let mut c = NoiseComponents::STATED;
        let mut sums = ComponentSums::new();
        for _ in 0..MAX_COMPONENT_ITERATIONS {
            sums = ComponentSums::new();
            for (f, e) in frames.iter().zip(&residuals) {
                sums.add(f, &c, e).unwrap();
            }
            let (next, held) = sums.solve(0);
            assert!(held.is_empty(), "{held:?}");
            let done = ComponentSums::converged(&c, &next);
            c = next;
            if done {
                break;
            }
        }
        // Each component within 4 of its standard errors (from the Fisher information), and
        // those as small as 4000 frames allow: within 5 times the `sqrt(2 / n)` of a
        // variance measured alone (the components share the x axis, which widens them).
        let se = sums.standard_errors(&[]);
        let theta_truth = [
            truth.camera_factor,
            truth.tracker_factor,
            truth.outer_jitter.powi(2),
            truth.inner_jitter.powi(2),
        ];
        let theta = [
            c.camera_factor,
            c.tracker_factor,
            c.outer_jitter.powi(2),
            c.inner_jitter.powi(2),
        ];
        for k in 0..4 {
            let se = se[k].unwrap();
            let alone = theta_truth[k] * (2.0f64 / 4000.0).sqrt();
            assert!(se > 0.5 * alone && se < 5.0 * alone, "{k}: {se} vs {alone}");
            assert!(
                (theta[k] - theta_truth[k]).abs() < 4.0 * se,
                "{k}: {} vs {} (se {se}); {c:?}",
                theta[k],
                theta_truth[k]
            );
        }
        let js = sums.jitter_standard_errors(&c);
        assert!(js[0].unwrap() > 0.0 && js[1].unwrap() > 0.0);
    }

    /// A frame whose camera states 1e-10 rad^2 on each axis, with jitter axes y (outer) and x
    /// (inner), and a tracker that states no noise.
    fn frame_without_tracker() -> FrameNoise {
        FrameNoise {
            camera: Matrix3::identity() * 1e-10,
            tracker: Matrix3::zeros(),
            outer: Vector3::y(),
            inner: Vector3::x(),
        }
    }

    /// A component with no design (a tracker that states no noise) is held, not estimated.
    #[test]
    fn a_component_without_design_is_held() {
        let f = frame_without_tracker();
        let mut sums = ComponentSums::new();
        for i in 0..100 {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            sums.add(
                &f,
                &NoiseComponents::STATED,
                &Vector3::new(s * 1e-5, s * 2e-5, s * 1e-5),
            )
            .unwrap();
        }
        let (c, held) = sums.solve(0);
        assert!(held.contains(&"tracker".to_owned()), "{held:?}");
        assert_eq!(c.tracker_factor, FACTOR_FLOOR);
        // x and z residuals of 1e-5 are the camera's 1e-10 rad^2: factor 1; y's 4e-10 leaves
        // 3e-10 to the outer jitter (axis y), none to the inner (axis x).
        assert!((c.camera_factor - 1.0).abs() < 1e-9, "{c:?}");
        assert!((c.outer_jitter - 3e-10f64.sqrt()).abs() < 1e-12, "{c:?}");
        assert!(c.inner_jitter < 1e-12, "{c:?}");
    }

    /// Helmert's sums of 100 frames whose camera and two jitter axes have a design and whose
    /// tracker has none, with residuals that leave each of the three a positive component.
    fn sums_without_a_tracker() -> ComponentSums {
        let f = frame_without_tracker();
        let mut sums = ComponentSums::new();
        for i in 0..100 {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            let e = Vector3::new(s * 1.5e-5, s * 2e-5, s * (1e-5 + 1e-6 * (i % 7) as f64));
            sums.add(&f, &NoiseComponents::STATED, &e).unwrap();
        }
        sums
    }

    #[test]
    fn the_fitted_parameters_scale_the_components_by_the_degrees_of_freedom() {
        // Oracle: the definition, q scaled by 3n / (3n - p): over 100 frames (300 residual
        // components) a fit of 150 parameters doubles every unclamped component, and one of
        // 300 or more parameters leaves them as a fit of none (no degree of freedom left to
        // scale by).
        let sums = sums_without_a_tracker();
        let (free, held) = sums.solve(0);
        assert_eq!(held, ["tracker"]);
        assert!(
            free.camera_factor > 0.5 && free.outer_jitter > 1e-6,
            "{free:?}"
        );
        let (half, _) = sums.solve(150);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert!(
            close(half.camera_factor, 2.0 * free.camera_factor),
            "{half:?}"
        );
        assert!(close(
            half.outer_jitter.powi(2),
            2.0 * free.outer_jitter.powi(2)
        ));
        assert!(close(
            half.inner_jitter.powi(2),
            2.0 * free.inner_jitter.powi(2)
        ));
        for p in [300, 301] {
            assert_eq!(sums.solve(p), (free, held.clone()), "{p} parameters");
        }
    }

    #[test]
    fn standard_errors_are_given_for_the_designed_components_not_held() {
        // Oracle: which components the Fisher information covers. The tracker has no design
        // (its diagonal is zero): no standard error, and the others have one; a component
        // named as held has none either, and the others keep theirs.
        let sums = sums_without_a_tracker();
        let all = sums.standard_errors(&[]);
        assert!(all[1].is_none(), "{all:?}");
        for k in [0, 2, 3] {
            assert!(all[k].is_some_and(|s| s > 0.0), "{k}: {all:?}");
        }
        let held = sums.standard_errors(&["outer jitter".to_owned()]);
        assert!(held[1].is_none() && held[2].is_none(), "{held:?}");
        assert!(held[0].is_some_and(|s| s > 0.0) && held[3].is_some_and(|s| s > 0.0));
    }

    #[test]
    fn the_sandwich_tolerance_is_four_relative_standard_errors_and_at_least_ten_percent() {
        // Oracle: 4 sqrt(2 / n), floored at 0.1: 0.4 at 200 frames, 4 at 2, 4 sqrt(2) at 1
        // (and at 0, taken as 1), 0.1 from 3,200 frames on.
        for (n, want) in [
            (200, 0.4),
            (2, 4.0),
            (1, 4.0 * 2f64.sqrt()),
            (0, 4.0 * 2f64.sqrt()),
            (3200, 0.1),
            (20_000, 0.1),
            (800, 0.2),
        ] {
            let got = sandwich_tolerance(n);
            assert!((got - want).abs() < 1e-12, "{n} frames: {got}, not {want}");
        }
    }

    #[test]
    fn a_components_change_is_the_largest_relative_change_of_a_sigma() {
        // Oracle: the definition by hand. Factors 1 -> 4 are sigmas 1 -> 2: a change of 1/2;
        // a jitter 1 -> 3 urad changes by 2/3 of the larger; the largest is the change, and
        // the components converge only below 1e-4 of it.
        let a = NoiseComponents {
            outer_jitter: 1e-6,
            ..NoiseComponents::STATED
        };
        let factor = NoiseComponents {
            camera_factor: 4.0,
            ..a
        };
        assert!((a.change(&factor) - 0.5).abs() < 1e-15);
        assert!((factor.change(&a) - 0.5).abs() < 1e-15);
        let jitter = NoiseComponents {
            outer_jitter: 3e-6,
            ..a
        };
        assert!((a.change(&jitter) - 2.0 / 3.0).abs() < 1e-12);
        let tracker = NoiseComponents {
            tracker_factor: 1.0 / 0.81,
            ..a
        };
        // sigma 1 -> 1/0.9: (1/0.9 - 1) / (1/0.9) = 0.1.
        assert!((a.change(&tracker) - 0.1).abs() < 1e-12);
        assert_eq!(a.change(&a), 0.0);
        assert!(ComponentSums::converged(&a, &a));
        let near = |d: f64| NoiseComponents {
            camera_factor: (1.0 + d).powi(2),
            ..a
        };
        assert!(ComponentSums::converged(&a, &near(0.5e-4)));
        assert!(!ComponentSums::converged(&a, &near(2e-4)));
    }

    #[test]
    fn sigma_ratios_and_the_sandwich_rule_follow_their_definitions() {
        // Oracle: the definitions by hand. Ratios are sqrt(sandwich / model) on the
        // diagonal, None where the parameter is not estimable or its model variance is not
        // positive (0 or negative), and a negative sandwich variance counts as 0. The sandwich
        // overrules from 200 frames on when a ratio is further from 1 than the tolerance
        // (0.4 at 200 frames: 1.5 and 0.5 overrule, 1.39 and 0.61 do not), never before.
        let model =
            DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![4.0, 1.0, 0.0, -1.0, 9.0]));
        let sandwich =
            DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![9.0, -1.0, 5.0, 5.0, 9.0]));
        let r = sigma_ratios(&model, &sandwich, &[true, true, true, true, false]);
        assert_eq!(r, vec![Some(1.5), Some(0.0), None, None, None]);
        for (ratio, frames, overrules) in [
            (1.5, 200, true),
            (0.5, 200, true),
            (1.39, 200, false),
            (0.61, 200, false),
            (1.5, 199, false),
            (3.0, 10, false),
            (1.11, 20_000, true),
            (1.09, 20_000, false),
        ] {
            assert_eq!(
                sandwich_overrules(&[None, Some(1.0), Some(ratio)], frames),
                overrules,
                "ratio {ratio} over {frames} frames"
            );
        }
        assert!(!sandwich_overrules(&[None, None], 10_000));
    }
}
