//! The full physical model by weighted, robust Gauss-Newton, with covariance and an
//! observability report.
//!
//! # Model and residual
//!
//! `A4 = M C4(beta) N C3(alpha) B C2 C1 A0` with the seven parameters
//! `p = [b_x, b_y, b_z, gamma, m_x, m_y, m_z]` of [`ChainErrors`] (encoder offsets are folded
//! into `B` and `M`, see the frames crate). The residual of frame `i` is the rotation vector,
//! in camera components, of the measured camera attitude against the model's:
//!
//! ```text
//! r_i(p) = log( A4_i (G(p) A0_i)^-1 ),   G(p) = M C4 N C3 B C2 C1  (tracker to camera)
//! ```
//!
//! With the measured `A4 = exp(d_c) A4_true` and `A0 = exp(d_t) A0_true` (see
//! [`crate::Observation`]), `r_i = d_c - G d_t` to first order, so its covariance is
//!
//! ```text
//! C_i = C_cam + G C_trk G^T
//! ```
//!
//! The tracker's roll error (its largest) lands on the camera's cross axes wherever the
//! tracker's boresight is not the camera's, which is why fixed per-axis camera weights are too
//! optimistic. Each frame is whitened by the Cholesky factor of `C_i`.
//!
//! # Jacobian
//!
//! With `P = M C4 N C3`, a parameter change `dp` moves `G` to `exp(w) G` with
//! `w = P J_l(b) db + (M C4 e_z) dgamma + J_l(m) dm`, and then `r` to
//! `r - J_r^-1(r) w` to first order, so `dr/dp = -J_r^-1(r) [P J_l(b) | M C4 e_z | J_l(m)]`.
//!
//! # Iteration
//!
//! Each iteration computes the residuals, the robust weights ([`crate::RobustParams`]), and
//! the normal matrix `H = A^T A` and gradient of the whitened, weighted Jacobian `A`
//! (3N x 7). The Gauss-Newton step is `-H^+ g` from `faer`'s eigendecomposition of `H`,
//! truncated at `rank_tolerance^2` times the largest eigenvalue (a minimum-norm step:
//! unobservable combinations are left at their starting values). At the solution, `A` itself
//! is stacked in a `faer` matrix and decomposed by SVD for the covariance and the
//! observability report (no squaring of its condition number there). A step that raises the cost (at fixed
//! weights) is halved. It stops when the largest parameter change is below `tolerance`. The
//! weights are frozen after `reweight_iterations` (20) so that a frame sitting on a threshold
//! cannot make the iteration cycle.
//!
//! # Uncertainty
//!
//! Each frame's covariance `C_i` also carries the gimbal jitter that the encoders do not see,
//! and the sensors' stated covariances are scaled: the variance components of
//! [`crate::noise`] are estimated from the residuals, alternating with the fit to a fixed
//! point. The covariance is then `V S^-2 V^T` from the SVD of `A` at the solution, checked
//! against the sandwich covariance (which replaces it when they disagree, see
//! [`crate::noise`]); with [`NoiseModel::Stated`](crate::NoiseModel::Stated) it is instead
//! the stated covariances' times `max(1, variance_factor)`. It is returned
//! only when all seven parameters are observable; otherwise the observable parameters get a
//! standard deviation and the others `None`, and [`ObservabilityReport::unobservable`] names
//! the combinations that the data cannot see.

mod covariance;
mod gauss_newton;
mod input;
mod observability;
mod params;
mod qr;
mod residual;
mod results;
mod solver;

use nalgebra::{DMatrix, DVector, Matrix3xX};

pub use input::{FullModelInput, fit_full_model};
pub use params::FullModelParams;
pub use results::{
    FrameResidual, FullModelFit, ObservabilityReport, ObservableCombination,
    UnobservableCombination, Verdict,
};

const ESTIMATOR: &str = "full model";
/// Number of chain parameters (the optional terms of [`crate::ModelTerms`] follow them).
const CHAIN: usize = 7;
/// A parameter belongs to the null space when its component there exceeds this.
const NULL_COMPONENT_TOLERANCE: f64 = 1e-6;

/// A frame's (whitened) Jacobian, 3 x parameters.
type Jac = Matrix3xX<f64>;
/// A parameter vector.
type Params = DVector<f64>;
/// A parameters x parameters matrix.
type Square = DMatrix<f64>;
