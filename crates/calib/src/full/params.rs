//! The tuning of the full-model fit.

use serde::{Deserialize, Serialize};

use crate::noise::NoiseModel;
use crate::{ModelTerms, RobustParams};
use boresight_frames::misalignment::ChainErrors;

/// Tuning of the full-model fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FullModelParams {
    /// Robust weights.
    pub robust: RobustParams,
    /// Iteration limit.
    pub max_iterations: usize,
    /// The robust weights are recomputed in the first this many iterations, then frozen so
    /// that the Gauss-Newton iteration converges (a frame near a threshold could otherwise
    /// flip between two weights forever). Default 20; 0: no robust weights, every frame at
    /// weight 1.
    pub reweight_iterations: usize,
    /// Convergence: largest parameter change in an iteration, radians. Default 1e-12.
    pub tolerance: f64,
    /// Singular values below this fraction of the largest count as zero. Default 1e-6: at
    /// the noise levels of a star camera, a direction that weak has a standard deviation of
    /// the order of a radian and is not an estimate.
    pub rank_tolerance: f64,
    /// The starting point (default: no misalignment).
    pub initial: ChainErrors,
    /// The residuals' noise model (default: variance components estimated with the fit,
    /// see [`crate::noise`]).
    #[serde(default)]
    pub noise: NoiseModel,
    /// The optional terms estimated with the chain (default: none; they start at zero).
    #[serde(default)]
    pub terms: ModelTerms,
}

impl Default for FullModelParams {
    fn default() -> Self {
        Self {
            robust: RobustParams::default(),
            max_iterations: 100,
            reweight_iterations: 20,
            tolerance: 1e-12,
            rank_tolerance: 1e-6,
            initial: ChainErrors::default(),
            noise: NoiseModel::default(),
            terms: ModelTerms::default(),
        }
    }
}
