//! Attitude from vector observations: QUEST, the q-method, and the attitude covariance.
//!
//! # The problem (Wahba's)
//!
//! An [`Observation`] pairs the catalogue direction `r_i` of a star ([`UnitVector<Icrs>`])
//! with its measured direction `b_i` in the camera frame ([`UnitVector<Camera>`]) and the
//! one-axis angular noise `sigma_i` of that measurement. The attitude `A`, a
//! [`Rotation<Icrs, Camera>`] with `b = A r`, minimises Wahba's loss
//!
//! ```text
//! L(A) = 1/2 sum_i |b_i - A r_i|^2 / sigma_i^2 .
//! ```
//!
//! With the weights `a_i = sigma_i^-2` normalised to sum 1, the attitude profile matrix
//! `B = sum a_i b_i r_i^T`, `S = B + B^T`, `s = tr B` and `z = sum a_i r_i x b_i`, Davenport's
//! matrix for the Hamilton quaternion `q = (w, x, y, z)` (scalar first, `A = R(q)`, the
//! convention of [`boresight_frames::Rotation`]) is
//!
//! ```text
//! K = [[ s,  z^T     ],
//!      [ z,  S - s I ]] ,      q^T K q = tr(A B^T) = 1 - L(A) / sum_i sigma_i^-2 ,
//! ```
//!
//! so the optimal quaternion is the eigenvector of the largest eigenvalue `lambda_max` of `K`.
//! (Shuster's papers use the passive, vector-first quaternion, whose `K` has `-z`; the two
//! quaternions are conjugates and the attitude matrix is the same.)
//!
//! # The two solvers
//!
//! - [`q_method`]: Davenport's q-method, a symmetric eigen-decomposition of `K` (nalgebra
//!   [`SymmetricEigen`]). It is the test oracle of [`quest`], and QUEST's own fallback when
//!   the characteristic polynomial is too ill-conditioned (see *Refinement*).
//! - [`quest`]: QUEST (Shuster & Oh 1981), the hot path. `lambda_max` is the largest root of the
//!   characteristic polynomial of `K` (Shuster's coefficients `a, b, c, d`), found by
//!   Newton-Raphson from `lambda = 1` (for normalised weights, `lambda_max <= 1` and Newton
//!   from above converges monotonically). The eigenvector is then the first column of
//!   `adj(lambda I - K)`, which is `(gamma, X) = (det(rho I - S), adj(rho I - S) z)` with
//!   `rho = lambda + s`: `gamma` is the denominator of the Rodrigues (Gibbs) vector
//!   `X / gamma`. No allocation: the inputs are a slice, every intermediate is a fixed-size
//!   nalgebra matrix, the output a small `Copy` struct.
//!
//! ## Sequential rotations (rotations near 180 degrees)
//!
//! At the true `lambda_max`, `adj(lambda I - K) = p'(lambda) q q^T`, so `gamma = p'(lambda) w^2`:
//! the Gibbs denominator vanishes as the rotation angle goes to 180 degrees (`w -> 0`) and the
//! whole column `(gamma, X) = p' w q` sinks into rounding noise. QUEST detects this by
//! `gamma < p'(lambda) / 4` (that is `w^2 < 1/4`, a rotation angle above 120 degrees) and
//! re-solves in a reference frame turned by 180 degrees about x, y or z (`r' = R_k r`, so
//! `B' = B R_k`), choosing the axis whose `gamma_k = p' w_k^2` is largest. The four `w_k^2`
//! sum to 1, so the chosen frame has `w_k^2 > 1/4`. The answer is rotated back with
//! `q = q' (0, e_k)`. The characteristic polynomial is the same in every frame, so Newton is
//! not repeated. [`AttitudeSolution::rotated_about`] says which frame was used.
//!
//! ## Refinement
//!
//! The root of the characteristic polynomial is only as accurate as its evaluation allows:
//! rounding of about `1e-16` in `p` moves the root by `1e-16 / p'(lambda)`, and `p'` is small
//! when the stars span a small field (`p' ~ 8 c` with `c` the weakest-axis information below,
//! about `4e-4` for stars in a 5 degree field). An error `delta` in `lambda` turns the
//! eigenvector by about `delta / gap` (`gap`, the distance to the next eigenvalue, `~ 2 c`).
//! QUEST therefore replaces `lambda` by the Rayleigh quotient `q^T K q` of its own eigenvector
//! and recomputes the column, up to three times (each pass squares the relative error), which
//! brings it to the accuracy of the q-method (`~1e-16 / gap`).
//!
//! That needs the root error (`~1e-15 / p'`) to be well below the gap, which is at least
//! `p' / 4` (all eigenvalues lie in `[-1, 1]`). When `p'(lambda)` is below 1e-6 (the ratio is
//! then at most 4e-3; for two stars `p' = 2 sin^2(separation)`, a pair closer than 7e-4 rad,
//! which the default spread threshold already refuses) or Newton does not converge, QUEST
//! hands the problem to the q-method, whose accuracy does not depend on the root, and says so
//! in [`AttitudeSolution::method`]. Without this, such a pair can converge on the wrong
//! eigenvector: the half turn about the pair's bisector, which fits two close stars almost as
//! well (the tests show it at 1e-4 rad).
//!
//! # Covariance (Shuster's QUEST measurement model)
//!
//! Each measured direction is `b_i = A r_i + v_i` with `v_i` perpendicular to `b_i` and
//! `E[v_i v_i^T] = sigma_i^2 (I - b_i b_i^T)`. To first order the error rotation `dtheta`,
//! defined by `A_estimated = R(dtheta) A_true` (a rotation of the camera frame onto itself;
//! `dtheta` has camera-frame components, radians), has zero mean and covariance
//!
//! ```text
//! P = ( sum_i sigma_i^-2 (I - b_i b_i^T) )^-1     [rad^2, camera frame].
//! ```
//!
//! Both solvers return it in [`AttitudeSolution::covariance`], with the loss (so that
//! `2 L` is a chi-square with `2 n - 3` degrees of freedom under this model) and the per-star
//! residuals ([`AttitudeSolution::residuals_arcsec`]) for verification downstream.
//!
//! # Degenerate geometry
//!
//! With normalised weights, the information matrix `G = sum a_i (I - b_i b_i^T)` has
//! eigenvalues in `[0, 1]`; its smallest, `c`, is the information about the weakest rotation
//! axis, zero when all directions are parallel (or antiparallel). The solvers report it as the
//! *spread* `2 asin(sqrt(c))`: for two equally weighted stars it is exactly their separation.
//! Below [`AttitudeParams::min_spread_rad`] (default 1e-3 rad, 3.4 arcmin) both solvers return
//! [`AttitudeError::Degenerate`] with the measured spread. Above it, QUEST's f64 error is below
//! about `1e-16 / c`, 4e-10 rad at the threshold; the physical roll uncertainty of such a
//! pair, `sigma / spread`, is then already over a degree for 5 arcsec stars.

use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, UnitVector};
use nalgebra::{Matrix3, Matrix4, Quaternion, SymmetricEigen, UnitQuaternion, Vector3, Vector4};

#[cfg(test)]
mod tests;

/// One vector observation: a catalogue star and its measured direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The star's direction in ICRS (from the catalogue, at the epoch of observation).
    pub reference: UnitVector<Icrs>,
    /// The measured direction of the same star in the camera frame.
    pub observed: UnitVector<Camera>,
    /// One-axis angular noise of `observed` (radians, > 0): the standard deviation of each of
    /// its two components perpendicular to the line of sight. The weight is `sigma^-2`.
    pub sigma_rad: f64,
}

impl Observation {
    /// An observation with its angular noise `sigma_rad` (radians).
    pub fn new(reference: UnitVector<Icrs>, observed: UnitVector<Camera>, sigma_rad: f64) -> Self {
        Self {
            reference,
            observed,
            sigma_rad,
        }
    }

    /// An observation with a Wahba weight (`weight = sigma^-2`, rad^-2). A weight that is not
    /// positive and finite gives a sigma that the solvers refuse.
    pub fn with_weight(
        reference: UnitVector<Icrs>,
        observed: UnitVector<Camera>,
        weight: f64,
    ) -> Self {
        Self::new(reference, observed, 1.0 / weight.sqrt())
    }

    /// The Wahba weight `sigma^-2` (rad^-2).
    pub fn weight(&self) -> f64 {
        1.0 / (self.sigma_rad * self.sigma_rad)
    }
}

/// A coordinate axis of the reference frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// The x axis.
    X,
    /// The y axis.
    Y,
    /// The z axis.
    Z,
}

impl Axis {
    const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

    /// The signs of the diagonal of the rotation by 180 degrees about this axis.
    fn half_turn_diagonal(self) -> Vector3<f64> {
        match self {
            Axis::X => Vector3::new(1.0, -1.0, -1.0),
            Axis::Y => Vector3::new(-1.0, 1.0, -1.0),
            Axis::Z => Vector3::new(-1.0, -1.0, 1.0),
        }
    }

    /// The quaternion of the rotation by 180 degrees about this axis, `(0, e_k)`.
    fn half_turn(self) -> UnitQuaternion<f64> {
        let (x, y, z) = match self {
            Axis::X => (1.0, 0.0, 0.0),
            Axis::Y => (0.0, 1.0, 0.0),
            Axis::Z => (0.0, 0.0, 1.0),
        };
        UnitQuaternion::new_unchecked(Quaternion::new(0.0, x, y, z))
    }
}

/// Which solver produced an [`AttitudeSolution`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// QUEST: characteristic polynomial, Gibbs vector, sequential rotations.
    Quest,
    /// The q-method: eigen-decomposition of `K` (called directly, or as QUEST's fallback).
    QMethod,
}

/// Tuning of both solvers. The defaults suit star identification in a few-degree field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeParams {
    /// Below this spread (radians; see the module docs) the geometry is refused as
    /// degenerate. Default 1e-3 rad. Lower values trade accuracy for coverage: the f64 error
    /// grows as `~1e-16 / spread^2`; a spread of exactly zero is always refused.
    pub min_spread_rad: f64,
    /// Newton-Raphson iterations allowed before QUEST falls back to the q-method. Default 50
    /// (one to three are typical).
    pub max_iterations: u32,
}

impl Default for AttitudeParams {
    fn default() -> Self {
        Self {
            min_spread_rad: 1e-3,
            max_iterations: 50,
        }
    }
}

/// The optimal attitude with its covariance and the information needed to verify it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSolution {
    /// The attitude: `b = attitude * r` for every observation, in the least-squares sense.
    pub attitude: Rotation<Icrs, Camera>,
    /// Covariance of the error rotation `dtheta` (`attitude = R(dtheta) A_true`), camera-frame
    /// components, rad^2 (Shuster's QUEST measurement model; see the module docs).
    pub covariance: Matrix3<f64>,
    /// Wahba's loss `1/2 sum_i |b_i - A r_i|^2 / sigma_i^2` at the solution (dimensionless),
    /// computed from the residuals, not as a difference of eigenvalues.
    pub loss: f64,
    /// The largest eigenvalue of `K` built with the weights normalised to sum 1 (so
    /// `1 - lambda_max` is the normalised loss; 1 for perfect data).
    pub lambda_max: f64,
    /// The spread of the observed directions (radians; see the module docs).
    pub spread_rad: f64,
    /// The solver that produced this solution ([`Method::QMethod`] also when QUEST fell back).
    pub method: Method,
    /// Newton-Raphson iterations taken (QUEST); 0 for the q-method.
    pub iterations: u32,
    /// The axis about which QUEST turned the reference frame by 180 degrees (method of
    /// sequential rotations), or `None` when it solved in ICRS itself (always `None` for the
    /// q-method).
    pub rotated_about: Option<Axis>,
    /// The number of observations used.
    pub observations: usize,
}

impl AttitudeSolution {
    /// The chi-square statistic `2 L = sum_i |b_i - A r_i|^2 / sigma_i^2`.
    pub fn chi_square(&self) -> f64 {
        2.0 * self.loss
    }

    /// Degrees of freedom of [`AttitudeSolution::chi_square`]: two per star, less the three of
    /// the attitude.
    pub fn degrees_of_freedom(&self) -> usize {
        (2 * self.observations).saturating_sub(3)
    }

    /// The angle (radians) between the observed direction and the predicted one,
    /// `attitude * reference`.
    pub fn residual_rad(&self, observation: &Observation) -> f64 {
        let predicted = self.attitude.apply(&observation.reference);
        observation.observed.angle_to(&predicted)
    }

    /// The residual of each observation, in arcseconds, in order.
    pub fn residuals_arcsec<'a>(
        &'a self,
        observations: &'a [Observation],
    ) -> impl Iterator<Item = f64> + 'a {
        observations
            .iter()
            .map(|o| self.residual_rad(o) * ARCSEC_PER_RAD)
    }
}

/// Why no attitude was computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AttitudeError {
    /// Fewer than two observations: the attitude has three degrees of freedom.
    #[error("an attitude needs at least 2 vector observations, got {got}")]
    TooFewVectors {
        /// How many observations were given.
        got: usize,
    },
    /// A component of a direction was NaN or infinite.
    #[error("observation {index}: the {what} direction is not finite (NaN or infinity)")]
    NotFinite {
        /// Index of the observation in the input slice.
        index: usize,
        /// `"reference"` or `"observed"`.
        what: &'static str,
    },
    /// A sigma that is not a positive finite number (or whose square underflows).
    #[error("observation {index}: sigma {sigma_rad:e} rad is not a positive finite number")]
    InvalidSigma {
        /// Index of the observation in the input slice.
        index: usize,
        /// The sigma that was given.
        sigma_rad: f64,
    },
    /// The observed directions are (nearly) parallel: the rotation about them is not
    /// determined.
    #[error(
        "degenerate geometry: the observed directions are (nearly) parallel, \
         spread {spread_rad:e} rad (at least {min_spread_rad:e} rad needed)"
    )]
    Degenerate {
        /// The measured spread (radians; see the module docs).
        spread_rad: f64,
        /// The threshold that was applied ([`AttitudeParams::min_spread_rad`]).
        min_spread_rad: f64,
    },
    /// The eigen-solver did not converge, or the eigenvector was not a finite quaternion.
    #[error("attitude solution did not converge after {iterations} iterations")]
    NoConvergence {
        /// Iterations taken.
        iterations: u32,
    },
}

/// QUEST with the default [`AttitudeParams`]; see [`quest_with`].
pub fn quest(observations: &[Observation]) -> Result<AttitudeSolution, AttitudeError> {
    quest_with(observations, &AttitudeParams::default())
}

/// QUEST (Shuster & Oh 1981) with sequential rotations and Rayleigh-quotient refinement (see
/// the module docs): the attitude minimising Wahba's loss, its covariance and its residual
/// information. Allocation-free; two to thirty observations are typical, any number works.
pub fn quest_with(
    observations: &[Observation],
    params: &AttitudeParams,
) -> Result<AttitudeSolution, AttitudeError> {
    quest_impl(observations, params, Policy::PUBLIC)
}

/// The q-method with the default [`AttitudeParams`]; see [`q_method_with`].
pub fn q_method(observations: &[Observation]) -> Result<AttitudeSolution, AttitudeError> {
    q_method_with(observations, &AttitudeParams::default())
}

/// Davenport's q-method: the eigenvector of the largest eigenvalue of `K` from a symmetric
/// eigen-decomposition (nalgebra [`SymmetricEigen`], stack-allocated). Slower than QUEST and
/// independent of its characteristic polynomial, Gibbs vector and frame rotations: the oracle
/// of its tests, and a fallback. Same validation, covariance and residual information as
/// [`quest_with`]; `iterations` is 0 and `rotated_about` is `None`.
pub fn q_method_with(
    observations: &[Observation],
    params: &AttitudeParams,
) -> Result<AttitudeSolution, AttitudeError> {
    let profile = Profile::new(observations, params)?;
    q_method_from(&profile, observations)
}

/// The q-method on a validated profile.
fn q_method_from(
    profile: &Profile,
    observations: &[Observation],
) -> Result<AttitudeSolution, AttitudeError> {
    /// Sweeps allowed to nalgebra's implicit QR; a 4x4 needs a handful.
    const MAX_SWEEPS: usize = 1000;
    let b = &profile.b;
    // Written out from the definition, independently of `Terms` (this is QUEST's oracle).
    let sigma = b.trace();
    let z = Vector3::new(
        b[(2, 1)] - b[(1, 2)],
        b[(0, 2)] - b[(2, 0)],
        b[(1, 0)] - b[(0, 1)],
    );
    let lower = b + b.transpose() - Matrix3::identity() * sigma;
    let mut k = Matrix4::zeros();
    k[(0, 0)] = sigma;
    for i in 0..3 {
        k[(0, i + 1)] = z[i];
        k[(i + 1, 0)] = z[i];
        for j in 0..3 {
            k[(i + 1, j + 1)] = lower[(i, j)];
        }
    }
    let eigen = SymmetricEigen::try_new(k, f64::EPSILON, MAX_SWEEPS).ok_or(
        AttitudeError::NoConvergence {
            iterations: MAX_SWEEPS as u32,
        },
    )?;
    let mut best = 0;
    for i in 1..4 {
        if eigen.eigenvalues[i] > eigen.eigenvalues[best] {
            best = i;
        }
    }
    let v = eigen.eigenvectors.column(best);
    let q = unit_quaternion(&Vector4::new(v[0], v[1], v[2], v[3]))
        .ok_or(AttitudeError::NoConvergence { iterations: 0 })?;
    profile.finish(
        observations,
        q,
        eigen.eigenvalues[best],
        Method::QMethod,
        0,
        None,
    )
}

/// What QUEST may do beyond the plain algorithm. The public entry points use
/// [`Policy::PUBLIC`]; the tests switch parts off to show what they buy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Policy {
    /// The method of sequential rotations (else ICRS only, however close to 180 degrees).
    rotate_frames: bool,
    /// The q-method when the characteristic polynomial is ill-conditioned (else QUEST goes on).
    fall_back: bool,
}

impl Policy {
    const PUBLIC: Policy = Policy {
        rotate_frames: true,
        fall_back: true,
    };
}

/// Newton-Raphson stops when the step is below this (`lambda` is of order 1); the
/// Rayleigh-quotient refinement takes it the rest of the way.
const NEWTON_TOLERANCE: f64 = 1e-13;
/// The refinement stops when the Rayleigh quotient moves `lambda` by no more than this
/// (a few ulp of 1).
const REFINEMENT_TOLERANCE: f64 = 1e-15;
/// At most this many Rayleigh-quotient passes (each squares the relative error).
const MAX_REFINEMENTS: u32 = 3;
/// Below this `p'(lambda_max)` the root's rounding error (`~1e-15 / p'`) is no longer small
/// against the eigenvalue gap (`>= p' / 4`): QUEST falls back to the q-method. At the
/// threshold the ratio is at most 4e-3, which two refinement passes square away; QUEST alone
/// was measured still right at a ratio of about 0.1 (a pair 3e-4 rad apart) and wrong at 2.5
/// (1e-4 rad apart).
const MIN_DERIVATIVE: f64 = 1e-6;

fn quest_impl(
    observations: &[Observation],
    params: &AttitudeParams,
    policy: Policy,
) -> Result<AttitudeSolution, AttitudeError> {
    let profile = Profile::new(observations, params)?;
    let icrs = Terms::new(&profile.b);
    let poly = CharacteristicPolynomial::new(&icrs);

    // Newton-Raphson from lambda = 1 >= lambda_max: monotone from above in exact arithmetic.
    let mut lambda = 1.0;
    let mut iterations = 0u32;
    loop {
        let (p, dp) = poly.value_and_derivative(lambda);
        let step = p / dp;
        if !(dp > 0.0 && step.is_finite()) {
            // A (numerically) double root: the refinement below takes over.
            break;
        }
        if step <= NEWTON_TOLERANCE {
            // Converged; a negative step is the rounding floor just below the root.
            if step >= -NEWTON_TOLERANCE {
                lambda -= step;
                iterations += 1;
            }
            break;
        }
        if iterations >= params.max_iterations {
            if policy.fall_back {
                return q_method_from(&profile, observations);
            }
            return Err(AttitudeError::NoConvergence { iterations });
        }
        lambda -= step;
        iterations += 1;
    }

    // Sequential rotations: gamma = p'(lambda) w^2 in each frame; keep ICRS unless w^2 < 1/4.
    let (_, dp) = poly.value_and_derivative(lambda);
    if policy.fall_back && (dp.is_nan() || dp < MIN_DERIVATIVE) {
        return q_method_from(&profile, observations);
    }
    let mut frame = (None, icrs);
    let gamma_icrs = icrs.column(lambda)[0];
    let needs_rotation = gamma_icrs.is_nan() || dp.is_nan() || gamma_icrs < 0.25 * dp;
    if policy.rotate_frames && needs_rotation {
        let mut best_gamma = gamma_icrs;
        for axis in Axis::ALL {
            let b_rotated = profile.b * Matrix3::from_diagonal(&axis.half_turn_diagonal());
            let terms = Terms::new(&b_rotated);
            let gamma = terms.column(lambda)[0];
            if gamma > best_gamma || !best_gamma.is_finite() {
                best_gamma = gamma;
                frame = (Some(axis), terms);
            }
        }
    }
    let (rotated_about, terms) = frame;

    // Rayleigh-quotient refinement of lambda, then the eigenvector in the chosen frame.
    let mut column = terms.column(lambda);
    for _ in 0..MAX_REFINEMENTS {
        let q = column.normalize();
        let rayleigh = terms.rayleigh_quotient(&q);
        if !rayleigh.is_finite() {
            break;
        }
        let moved = (rayleigh - lambda).abs();
        lambda = rayleigh;
        column = terms.column(lambda);
        if moved <= REFINEMENT_TOLERANCE {
            break;
        }
    }
    let Some(q_frame) = unit_quaternion(&column) else {
        if policy.fall_back {
            return q_method_from(&profile, observations);
        }
        return Err(AttitudeError::NoConvergence { iterations });
    };
    // Back to ICRS: A = A' R_k, so q = q' (0, e_k).
    let q = match rotated_about {
        Some(axis) => q_frame * axis.half_turn(),
        None => q_frame,
    };
    profile.finish(
        observations,
        q,
        lambda,
        Method::Quest,
        iterations,
        rotated_about,
    )
}

/// The normalised quaternion `(w, x, y, z)`, or `None` if it is zero or not finite.
fn unit_quaternion(wxyz: &Vector4<f64>) -> Option<UnitQuaternion<f64>> {
    let norm = wxyz.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return None;
    }
    let v = wxyz / norm;
    Some(UnitQuaternion::new_unchecked(Quaternion::new(
        v[0], v[1], v[2], v[3],
    )))
}

/// The validated, weighted sums shared by both solvers.
#[derive(Debug, Clone, Copy)]
struct Profile {
    /// Attitude profile matrix `sum a_i b_i r_i^T`, weights normalised to sum 1.
    b: Matrix3<f64>,
    /// Information matrix `sum a_i (I - b_i b_i^T)`, weights normalised to sum 1.
    information: Matrix3<f64>,
    /// The smallest sigma; weights are computed relative to it so that none overflows.
    sigma_min: f64,
    /// `sum_i (sigma_min / sigma_i)^2`, so that `sum_i sigma_i^-2 = relative_sum / sigma_min^2`.
    relative_sum: f64,
    /// Spread of the observed directions, radians.
    spread_rad: f64,
}

impl Profile {
    fn new(observations: &[Observation], params: &AttitudeParams) -> Result<Self, AttitudeError> {
        if observations.len() < 2 {
            return Err(AttitudeError::TooFewVectors {
                got: observations.len(),
            });
        }
        let mut sigma_min = f64::INFINITY;
        for (index, o) in observations.iter().enumerate() {
            if !o.reference.as_vector().iter().all(|c| c.is_finite()) {
                return Err(AttitudeError::NotFinite {
                    index,
                    what: "reference",
                });
            }
            if !o.observed.as_vector().iter().all(|c| c.is_finite()) {
                return Err(AttitudeError::NotFinite {
                    index,
                    what: "observed",
                });
            }
            let s = o.sigma_rad;
            if !(s.is_finite() && s > 0.0 && s * s >= f64::MIN_POSITIVE) {
                return Err(AttitudeError::InvalidSigma {
                    index,
                    sigma_rad: s,
                });
            }
            sigma_min = sigma_min.min(s);
        }
        let mut relative_sum = 0.0;
        for o in observations {
            let ratio = sigma_min / o.sigma_rad;
            relative_sum += ratio * ratio;
        }
        let mut b = Matrix3::zeros();
        let mut outer = Matrix3::zeros();
        for o in observations {
            let ratio = sigma_min / o.sigma_rad;
            let a = ratio * ratio / relative_sum;
            let obs = o.observed.as_vector();
            b += (obs * a) * o.reference.as_vector().transpose();
            outer += (obs * a) * obs.transpose();
        }
        let information = Matrix3::identity() - outer;
        let weakest = smallest_symmetric_eigenvalue(&information).clamp(0.0, 1.0);
        let spread_rad = 2.0 * weakest.sqrt().asin();
        if !(spread_rad > 0.0 && spread_rad >= params.min_spread_rad) {
            return Err(AttitudeError::Degenerate {
                spread_rad,
                min_spread_rad: params.min_spread_rad,
            });
        }
        Ok(Self {
            b,
            information,
            sigma_min,
            relative_sum,
            spread_rad,
        })
    }

    /// The solution from the optimal quaternion: covariance, loss and diagnostics.
    fn finish(
        &self,
        observations: &[Observation],
        q: UnitQuaternion<f64>,
        lambda_max: f64,
        method: Method,
        iterations: u32,
        rotated_about: Option<Axis>,
    ) -> Result<AttitudeSolution, AttitudeError> {
        let degenerate = AttitudeError::Degenerate {
            spread_rad: self.spread_rad,
            min_spread_rad: 0.0,
        };
        let inverse = self.information.try_inverse().ok_or(degenerate)?;
        let scaled = inverse * (self.sigma_min * self.sigma_min / self.relative_sum);
        let covariance = (scaled + scaled.transpose()) * 0.5;
        if !covariance.iter().all(|c| c.is_finite()) {
            return Err(degenerate);
        }
        let attitude = Rotation::<Icrs, Camera>::from_quaternion_unchecked(q);
        let mut weighted_chord_sq = 0.0;
        for o in observations {
            let predicted = attitude.apply(&o.reference);
            let ratio = self.sigma_min / o.sigma_rad;
            weighted_chord_sq +=
                ratio * ratio * (o.observed.as_vector() - predicted.as_vector()).norm_squared();
        }
        let loss = 0.5 * weighted_chord_sq / (self.sigma_min * self.sigma_min);
        Ok(AttitudeSolution {
            attitude,
            covariance,
            loss,
            lambda_max,
            spread_rad: self.spread_rad,
            method,
            iterations,
            rotated_about,
            observations: observations.len(),
        })
    }
}

/// `S = B + B^T`, `s = tr B` and `z` of one reference frame.
#[derive(Debug, Clone, Copy)]
struct Terms {
    s: Matrix3<f64>,
    sigma: f64,
    z: Vector3<f64>,
}

impl Terms {
    fn new(b: &Matrix3<f64>) -> Self {
        // z = sum a_i r_i x b_i, read off the antisymmetric part of B = sum a_i b_i r_i^T.
        Self {
            s: b + b.transpose(),
            sigma: b.trace(),
            z: Vector3::new(
                b[(2, 1)] - b[(1, 2)],
                b[(0, 2)] - b[(2, 0)],
                b[(1, 0)] - b[(0, 1)],
            ),
        }
    }

    /// The first column of `adj(lambda I - K)`: `(gamma, X) = (det M, adj(M) z)` with
    /// `M = (lambda + s) I - S`, proportional to the eigenvector `(w, x, y, z)` at
    /// `lambda_max`.
    fn column(&self, lambda: f64) -> Vector4<f64> {
        let m = Matrix3::identity() * (lambda + self.sigma) - self.s;
        let adj = symmetric_adjugate(&m);
        let gamma = m[(0, 0)] * adj[(0, 0)] + m[(0, 1)] * adj[(1, 0)] + m[(0, 2)] * adj[(2, 0)];
        let x = adj * self.z;
        Vector4::new(gamma, x[0], x[1], x[2])
    }

    /// `q^T K q` for a unit quaternion `q = (w, v)`:
    /// `s (w^2 - |v|^2) + 2 w z.v + v^T S v`.
    fn rayleigh_quotient(&self, q: &Vector4<f64>) -> f64 {
        let w = q[0];
        let v = Vector3::new(q[1], q[2], q[3]);
        self.sigma * (w * w - v.norm_squared()) + 2.0 * w * self.z.dot(&v) + v.dot(&(self.s * v))
    }
}

/// Shuster's characteristic polynomial of `K`,
/// `p(l) = l^4 - (a + b) l^2 - c l + (a b + c s - d)`, with `a = s^2 - kappa`,
/// `b = s^2 + z.z`, `c = det S + z^T S z`, `d = z^T S^2 z` and `kappa = tr adj S`.
#[derive(Debug, Clone, Copy)]
struct CharacteristicPolynomial {
    c2: f64,
    c1: f64,
    c0: f64,
}

impl CharacteristicPolynomial {
    fn new(t: &Terms) -> Self {
        let s = &t.s;
        let kappa = s[(1, 1)] * s[(2, 2)] - s[(1, 2)] * s[(2, 1)] + s[(0, 0)] * s[(2, 2)]
            - s[(0, 2)] * s[(2, 0)]
            + s[(0, 0)] * s[(1, 1)]
            - s[(0, 1)] * s[(1, 0)];
        let delta = s.determinant();
        let sz = s * t.z;
        let sigma2 = t.sigma * t.sigma;
        let a = sigma2 - kappa;
        let b = sigma2 + t.z.norm_squared();
        let c = delta + t.z.dot(&sz);
        let d = sz.norm_squared();
        Self {
            c2: -(a + b),
            c1: -c,
            c0: a * b + c * t.sigma - d,
        }
    }

    /// `(p(l), p'(l))`, by Horner's rule.
    fn value_and_derivative(&self, l: f64) -> (f64, f64) {
        let p = ((l * l + self.c2) * l + self.c1) * l + self.c0;
        let dp = (4.0 * l * l + 2.0 * self.c2) * l + self.c1;
        (p, dp)
    }
}

/// The adjugate of a symmetric 3x3 matrix (only the upper triangle is read).
fn symmetric_adjugate(m: &Matrix3<f64>) -> Matrix3<f64> {
    let (a, b, c) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (d, e) = (m[(1, 1)], m[(1, 2)]);
    let f = m[(2, 2)];
    let c00 = d * f - e * e;
    let c01 = c * e - b * f;
    let c02 = b * e - c * d;
    let c11 = a * f - c * c;
    let c12 = b * c - a * e;
    let c22 = a * d - b * b;
    Matrix3::new(c00, c01, c02, c01, c11, c12, c02, c12, c22)
}

/// The smallest eigenvalue of a symmetric 3x3 matrix, in closed form (the trigonometric
/// solution of the characteristic cubic; Smith 1961). Its absolute error is a few ulp of the
/// matrix norm, and it stays accurate when the two larger eigenvalues coincide.
fn smallest_symmetric_eigenvalue(m: &Matrix3<f64>) -> f64 {
    let off = m[(0, 1)] * m[(0, 1)] + m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)];
    let mean = m.trace() / 3.0;
    let d = Vector3::new(m[(0, 0)] - mean, m[(1, 1)] - mean, m[(2, 2)] - mean);
    let p2 = d.norm_squared() + 2.0 * off;
    if p2.is_nan() || p2 <= 0.0 {
        // A multiple of the identity.
        return mean;
    }
    let p = (p2 / 6.0).sqrt();
    let shifted = symmetric_from_upper(m) - Matrix3::identity() * mean;
    let r = (shifted.determinant() / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    mean + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

/// The symmetric matrix with the upper triangle of `m`.
fn symmetric_from_upper(m: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::new(
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(0, 1)],
        m[(1, 1)],
        m[(1, 2)],
        m[(0, 2)],
        m[(1, 2)],
        m[(2, 2)],
    )
}
