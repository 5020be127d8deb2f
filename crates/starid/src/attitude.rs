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
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

mod profile;
mod q_method;
mod quest;
#[cfg(test)]
mod tests;

use profile::Profile;
#[cfg(test)]
use profile::smallest_symmetric_eigenvalue;
use q_method::q_method_from;
use quest::{Policy, quest_impl};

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
