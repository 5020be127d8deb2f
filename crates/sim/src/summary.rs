//! A campaign's summary, computed from its `frames.csv` rows alone: identification statistics
//! and the estimators' results against the injected truth.

mod builder;
mod observation;
#[cfg(test)]
mod tests;

pub use builder::SummaryBuilder;
pub use observation::{
    CAMERA_SIGMA_FLOOR_ARCSEC, RowRejected, observation, observations, tracker_covariance,
};

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use boresight_calib::{NoiseReport, Storage};
use boresight_frames::gimbal::Mounts;

use crate::record::FrameRecord;
use crate::scenario::Scenario;

/// The boresight part of the false-solution rule, arcsec (see
/// [`FrameRecord::is_false_solution`], which also bounds the rotation by 0.1 degree).
pub const FALSE_SOLUTION_ARCSEC: f64 = crate::record::FALSE_BORESIGHT_ARCSEC;

/// Frames by number of catalogue stars in view, with how many of them got an attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StarsInViewRow {
    /// Stars in view.
    pub stars: u32,
    /// Frames with that many.
    pub frames: u64,
    /// Of those, frames with a camera attitude.
    pub solved: u64,
    /// Of those, false solutions.
    pub false_solutions: u64,
}

/// The paper's estimator against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperSummary {
    /// Estimated `d_alpha`, degrees.
    pub d_alpha_deg: f64,
    /// Estimated `d_beta`, degrees.
    pub d_beta_deg: f64,
    /// `(est - truth) / truth` for `d_alpha` (the paper's K1, signed).
    pub k1_signed: Option<f64>,
    /// Same for `d_beta` (K2, signed).
    pub k2_signed: Option<f64>,
    /// Sample standard deviation of the kept per-frame `d_alpha'`, degrees (sigma1).
    pub sigma1_deg: f64,
    /// Sample standard deviation of the kept per-frame `d_beta'`, degrees (sigma2).
    pub sigma2_deg: f64,
    /// Standard error of the mean `d_alpha`, degrees.
    pub standard_error1_deg: f64,
    /// Standard error of the mean `d_beta`, degrees.
    pub standard_error2_deg: f64,
    /// Frames kept after both filters.
    pub kept: u64,
    /// Frames dropped by the 3 degree filter.
    pub dropped_first: u64,
    /// Frames dropped by the second filter.
    pub dropped_second: u64,
}

/// The two-angle estimator (with roll) against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TwoAngleSummary {
    /// Estimated `d_alpha`, degrees.
    pub d_alpha_deg: f64,
    /// Estimated `d_beta`, degrees.
    pub d_beta_deg: f64,
    /// Estimated roll about the optical axis, arcsec.
    pub roll_arcsec: f64,
    /// 1-sigma of `(d_alpha, d_beta, roll)`, arcsec.
    pub sigma_arcsec: [f64; 3],
    /// Covariance of `(d_alpha, d_beta, roll)`, arcsec^2 (absent from older summaries).
    #[serde(default)]
    pub covariance_arcsec2: Option<[[f64; 3]; 3]>,
    /// The noise model found: sensor factors, gimbal jitter, the covariance used (absent
    /// from older summaries).
    #[serde(default)]
    pub noise: Option<NoiseReport>,
    /// Signed K of `d_alpha` against the paper truth.
    pub k1_signed: Option<f64>,
    /// Signed K of `d_beta` against the paper truth.
    pub k2_signed: Option<f64>,
    /// Frames with non-zero weight.
    pub frames_used: u64,
    /// Frames down-weighted by the robust loss.
    pub down_weighted: u64,
}

/// The full chain model against the truth (encoder offsets folded into base and mounting).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FullSummary {
    /// Parameter names, in order.
    pub names: Vec<String>,
    /// Estimates, arcsec.
    pub estimate_arcsec: [f64; 7],
    /// 1-sigma, arcsec; `None` where the parameter is not observable.
    pub sigma_arcsec: [Option<f64>; 7],
    /// Covariance, arcsec^2, when all parameters are observable (absent from older
    /// summaries).
    #[serde(default)]
    pub covariance_arcsec2: Option<[[f64; 7]; 7]>,
    /// The noise model found (absent from older summaries).
    #[serde(default)]
    pub noise: Option<NoiseReport>,
    /// The injected (folded) truth, arcsec, for a chain truth.
    pub truth_arcsec: Option<[f64; 7]>,
    /// Observability verdict and rank.
    pub rank: usize,
    /// RMS residual per camera axis (x, y, roll), arcsec.
    pub rms_residual_arcsec: [f64; 3],
    /// Frames with non-zero weight.
    pub frames_used: u64,
    /// Frames down-weighted by the robust loss.
    pub down_weighted: u64,
}

/// A campaign's summary. Deterministic: no timing (that is in `timing.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Campaign name.
    pub name: String,
    /// The paper section it reproduces.
    pub paper_section: Option<String>,
    /// Frames run.
    pub frames: u64,
    /// Frames by camera status.
    pub status: BTreeMap<String, u64>,
    /// Frames with a camera attitude.
    pub with_attitude: u64,
    /// Frames whose camera attitude is false ([`FrameRecord::is_false_solution`]).
    pub false_solutions: u64,
    /// RMS boresight error of the camera attitudes that are not false solutions, arcsec.
    pub camera_error_rms_arcsec: Option<f64>,
    /// Frames by stars in view.
    pub stars_in_view: Vec<StarsInViewRow>,
    /// The injected paper angles `(d_alpha, d_beta)`, degrees, for a constant paper truth.
    pub injected_deg: Option<(f64, f64)>,
    /// The paper's estimator, when run and successful.
    pub paper: Option<PaperSummary>,
    /// The two-angle estimator, when run and successful.
    pub two_angle: Option<TwoAngleSummary>,
    /// The full chain model, when run and successful.
    pub full: Option<FullSummary>,
    /// For an offset sweep: the largest per-frame `|K|` of the paper's and the exact extraction.
    pub sweep_max_abs_k: Option<SweepK>,
    /// Estimators that could not give an answer, and why.
    pub estimator_errors: Vec<String>,
    /// Rows left out of the estimators because their numbers are not an attitude or an angle
    /// (never for rows the pipeline wrote; absent from the files when zero).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rows_not_observations: u64,
    /// The first such row and why (absent when there is none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_row_not_observation: Option<String>,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// The largest per-frame `|K1|`, `|K2|` over an offset sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepK {
    /// The paper's arccos/arcsin extraction: `(max |K1|, max |K2|)`.
    pub paper: (f64, f64),
    /// The exact atan2 extraction: `(max |K1|, max |K2|)`.
    pub exact: (f64, f64),
}

impl Summary {
    /// Computes the summary of a campaign from rows held in memory (with a
    /// [`SummaryBuilder`]; a campaign's own outputs stream its rows instead).
    pub fn compute(scenario: &Scenario, mounts: &Mounts, records: &[FrameRecord]) -> Self {
        let mut builder = SummaryBuilder::new(scenario, mounts, &Storage::memory());
        for r in records {
            builder.push(r);
        }
        builder.finish(scenario)
    }
}
