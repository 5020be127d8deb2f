//! What the full-model fit returns: the fit, its per-frame residuals and the observability
//! report.

use boresight_frames::misalignment::ChainErrors;
use serde::{Deserialize, Serialize};

use crate::{CalibratedModel, DownWeighted, ParameterUnit};

/// One frame's residual at the solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameResidual {
    /// Position in the input slice.
    pub index: usize,
    /// The frame's identifier.
    pub frame_id: u64,
    /// The frame's time, seconds.
    pub time_s: f64,
    /// `log(A4 (model A3)^-1)` in camera components (x, y, roll), arcseconds.
    pub residual_arcsec: [f64; 3],
    /// Mahalanobis distance under the frame's combined covariance (unscaled).
    pub mahalanobis: f64,
    /// The robust weight it got (1, a Huber weight, or 0 when rejected).
    pub weight: f64,
}

/// A parameter combination the data cannot see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnobservableCombination {
    /// Coefficients over the parameters (`[b_x, b_y, b_z, gamma, m_x, m_y, m_z]` and the
    /// terms', in [`FullModelFit::names`] order), with a leading 1 on the combination's pivot
    /// parameter (reduced row echelon form of the null-space basis). A term in other units
    /// than radians is counted in the unit of its column scaled to the chain's (see the
    /// observability report).
    pub coefficients: Vec<f64>,
    /// The combination written out, e.g. `base_x - mounting_x`.
    pub description: String,
}

/// A parameter combination the data determine, when not every parameter is observable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservableCombination {
    /// Coefficients over the parameters, as [`UnobservableCombination::coefficients`] (reduced
    /// row echelon form of the observable subspace).
    pub coefficients: Vec<f64>,
    /// The combination written out, e.g. `base_x + 0.9998 mounting_x`.
    pub description: String,
    /// Its standard deviation, radians (the combination of the estimate is determined whatever
    /// the unobservable part).
    pub sigma: f64,
}

/// Whether the data determine every parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// Every parameter is observable.
    Full,
    /// Some combinations are unobservable; see the report.
    Deficient,
}

/// Singular values of the weighted Jacobian and what they mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservabilityReport {
    /// The verdict.
    pub verdict: Verdict,
    /// Singular values of the whitened, weighted Jacobian, largest first (1/rad; the columns
    /// of terms in other units are first scaled to the chain columns' RMS norm).
    pub singular_values: Vec<f64>,
    /// The same, divided by the largest.
    pub relative_singular_values: Vec<f64>,
    /// The relative threshold applied.
    pub rank_tolerance: f64,
    /// Number of singular values above the threshold.
    pub rank: usize,
    /// Ratio of the largest to the smallest kept singular value.
    pub condition_number: f64,
    /// Range of the outer angle over the used frames, radians.
    pub outer_span: f64,
    /// Range of the inner angle over the used frames, radians.
    pub inner_span: f64,
    /// A basis of the unobservable combinations (empty when the verdict is `Full`).
    pub unobservable: Vec<UnobservableCombination>,
    /// For a `Deficient` verdict, a basis of the combinations the data do determine, with
    /// their sigmas (empty when the verdict is `Full`: the parameters themselves are).
    pub observable: Vec<ObservableCombination>,
    /// Which parameters are estimable on their own (no component in the null space).
    pub estimable: Vec<bool>,
    /// A plain statement of the situation.
    pub diagnosis: String,
}

/// The result of the full-model fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FullModelFit {
    /// The calibrated model (mounts, estimated chain and terms). For a deficient verdict the
    /// unobservable combinations keep their starting values (minimum-norm solution); the model
    /// then predicts well only near the poses it was fitted on.
    pub model: CalibratedModel,
    /// Parameter names, in order: the seven chain parameters, then the terms'.
    pub names: Vec<String>,
    /// Each parameter's unit.
    pub units: Vec<ParameterUnit>,
    /// Standard deviations in the parameters' units; `None` for a parameter that is not
    /// estimable.
    pub sigmas: Vec<Option<f64>>,
    /// Covariance (row-major, in the parameters' units), only when all parameters are
    /// observable.
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Correlation coefficients, only when all parameters are observable.
    pub correlations: Option<Vec<Vec<f64>>>,
    /// `sum(w d^2) / (3 n - rank)` over the weighted frames: about 1 when the covariances
    /// describe the spread (by construction, near 1 with the estimated components; for
    /// [`NoiseModel::Stated`](crate::NoiseModel::Stated), above 1 it inflates the covariance).
    pub variance_factor: f64,
    /// The noise model: components found, covariance used, the sandwich check.
    pub noise: crate::NoiseReport,
    /// The robust scale at the solution.
    pub robust_scale: f64,
    /// RMS residual per camera axis over the frames with a non-zero weight, arcseconds.
    pub rms_residual_arcsec: [f64; 3],
    /// Every frame with a camera solution, in input order (empty when the fit was asked for
    /// counts only, [`PerFrame::CountOnly`](crate::PerFrame::CountOnly)).
    pub residuals: Vec<FrameResidual>,
    /// Frames with less than full weight, and why (empty for
    /// [`PerFrame::CountOnly`](crate::PerFrame::CountOnly)).
    pub down_weighted: Vec<DownWeighted>,
    /// All frames given.
    pub frames_total: usize,
    /// Frames with a camera solution (the others are counted, not used).
    pub frames_with_camera: usize,
    /// Frame ids of the frames without a camera solution (empty for
    /// [`PerFrame::CountOnly`](crate::PerFrame::CountOnly): their number is
    /// `frames_total - frames_with_camera`).
    pub frames_without_camera: Vec<u64>,
    /// Frames with a non-zero weight.
    pub frames_used: usize,
    /// Frames with less than full weight.
    pub frames_down_weighted: usize,
    /// The observability report.
    pub observability: ObservabilityReport,
    /// Gauss-Newton iterations done.
    pub iterations: usize,
}

impl FullModelFit {
    /// The estimated chain errors.
    pub fn chain(&self) -> &ChainErrors {
        &self.model.chain
    }

    /// The seven chain parameters' standard deviations, radians.
    pub fn chain_sigmas(&self) -> [Option<f64>; 7] {
        std::array::from_fn(|i| self.sigmas.get(i).copied().flatten())
    }

    /// The chain parameters' covariance block (rad^2), when every parameter is observable.
    pub fn chain_covariance(&self) -> Option<[[f64; 7]; 7]> {
        let c = self.covariance.as_ref()?;
        Some(std::array::from_fn(|i| std::array::from_fn(|j| c[i][j])))
    }
}
