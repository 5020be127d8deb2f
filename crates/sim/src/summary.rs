//! A campaign's summary, computed from its `frames.csv` rows alone: identification statistics
//! and the estimators' results against the injected truth.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use boresight_calib::{
    CameraSolution, FullModelParams, Observation, PaperParams, TwoAngleParams,
    covariance_from_sigmas, fit_full_model, paper_estimate, two_angle_estimate,
};
use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::{ARCSEC_PER_RAD, Rotation};

use crate::record::{CameraStatus, FrameRecord};

/// The boresight part of the false-solution rule, arcsec (see
/// [`FrameRecord::is_false_solution`], which also bounds the rotation by 0.1 degree).
pub const FALSE_SOLUTION_ARCSEC: f64 = crate::record::FALSE_BORESIGHT_ARCSEC;
use crate::scenario::{EstimatorKind, Scenario, TruthSpec};
use crate::truth::InjectedTruth;

const DEG: f64 = 180.0 / std::f64::consts::PI;

/// The smallest camera sigma used as a weight, arcsec: noise-free campaigns report zero, and a
/// covariance must be positive definite.
pub const CAMERA_SIGMA_FLOOR_ARCSEC: f64 = 1e-3;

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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwoAngleSummary {
    /// Estimated `d_alpha`, degrees.
    pub d_alpha_deg: f64,
    /// Estimated `d_beta`, degrees.
    pub d_beta_deg: f64,
    /// Estimated roll about the optical axis, arcsec.
    pub roll_arcsec: f64,
    /// 1-sigma of `(d_alpha, d_beta, roll)`, arcsec.
    pub sigma_arcsec: [f64; 3],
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
}

/// The largest per-frame `|K1|`, `|K2|` over an offset sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepK {
    /// The paper's arccos/arcsin extraction: `(max |K1|, max |K2|)`.
    pub paper: (f64, f64),
    /// The exact atan2 extraction: `(max |K1|, max |K2|)`.
    pub exact: (f64, f64),
}

fn sigma_rad(arcsec: Option<f64>) -> f64 {
    arcsec.unwrap_or(0.0).max(CAMERA_SIGMA_FLOOR_ARCSEC) / ARCSEC_PER_RAD
}

/// The calibration observations of a campaign's rows. `None` where a row's numbers are not an
/// attitude (cannot happen for rows the pipeline wrote).
pub fn observations(scenario: &Scenario, records: &[FrameRecord]) -> Vec<Observation> {
    let t = scenario.tracker_noise;
    let tracker_cov = covariance_from_sigmas([t.x, t.y, t.z].map(|s| s / ARCSEC_PER_RAD));
    records
        .iter()
        .filter_map(|r| {
            let tracker =
                Rotation::from_wxyz([r.tracker_qw, r.tracker_qx, r.tracker_qy, r.tracker_qz])
                    .ok()?;
            let angles = GimbalAngles::new(r.outer_deg / DEG, r.inner_deg / DEG).ok()?;
            let camera = match (r.camera_qw, r.camera_qx, r.camera_qy, r.camera_qz) {
                (Some(w), Some(x), Some(y), Some(z)) if r.status.has_attitude() => {
                    let attitude = Rotation::from_wxyz([w, x, y, z]).ok()?;
                    let cov = covariance_from_sigmas([
                        sigma_rad(r.camera_sigma_x_arcsec),
                        sigma_rad(r.camera_sigma_y_arcsec),
                        sigma_rad(r.camera_sigma_roll_arcsec),
                    ]);
                    Some(CameraSolution { attitude, cov })
                }
                _ => None,
            };
            Some(Observation {
                time_s: r.time_s,
                frame_id: r.frame,
                tracker,
                tracker_cov,
                angles,
                camera,
            })
        })
        .collect()
}

impl Summary {
    /// Computes the summary of a campaign from its rows.
    pub fn compute(scenario: &Scenario, mounts: &Mounts, records: &[FrameRecord]) -> Self {
        let mut status = BTreeMap::new();
        let mut by_stars: BTreeMap<u32, StarsInViewRow> = BTreeMap::new();
        let (mut with_attitude, mut false_solutions) = (0, 0);
        let (mut err_sq, mut err_n) = (0.0, 0u64);
        for r in records {
            let name = serde_plain_status(r.status);
            *status.entry(name).or_insert(0) += 1;
            let row = by_stars.entry(r.stars_in_view).or_insert(StarsInViewRow {
                stars: r.stars_in_view,
                frames: 0,
                solved: 0,
                false_solutions: 0,
            });
            row.frames += 1;
            if r.status.has_attitude() {
                with_attitude += 1;
                row.solved += 1;
                if r.is_false_solution() {
                    false_solutions += 1;
                    row.false_solutions += 1;
                } else if let Some(e) = r.camera_boresight_error_arcsec {
                    err_sq += e * e;
                    err_n += 1;
                }
            }
        }
        let injected = InjectedTruth::for_frame(&scenario.truth, 0, 1);
        let injected_deg = match scenario.truth {
            TruthSpec::Paper { .. } => injected.paper.map(|p| (p.d_alpha * DEG, p.d_beta * DEG)),
            _ => None,
        };
        let k =
            |est: f64, truth: Option<f64>| truth.and_then(|t| (t != 0.0).then(|| (est - t) / t));
        let obs = observations(scenario, records);
        let mut estimator_errors = Vec::new();
        let mut paper = None;
        let mut two_angle = None;
        let mut full = None;
        for kind in &scenario.estimators {
            match kind {
                EstimatorKind::Paper => {
                    match paper_estimate(mounts, &obs, &PaperParams::default()) {
                        Ok(e) => {
                            paper = Some(PaperSummary {
                                d_alpha_deg: e.misalignment.d_alpha * DEG,
                                d_beta_deg: e.misalignment.d_beta * DEG,
                                k1_signed: k(
                                    e.misalignment.d_alpha * DEG,
                                    injected_deg.map(|i| i.0),
                                ),
                                k2_signed: k(
                                    e.misalignment.d_beta * DEG,
                                    injected_deg.map(|i| i.1),
                                ),
                                sigma1_deg: e.sigma_alpha * DEG,
                                sigma2_deg: e.sigma_beta * DEG,
                                standard_error1_deg: e.standard_error_alpha * DEG,
                                standard_error2_deg: e.standard_error_beta * DEG,
                                kept: e.kept as u64,
                                dropped_first: e.dropped_first as u64,
                                dropped_second: e.dropped_second as u64,
                            })
                        }
                        Err(e) => estimator_errors.push(format!("paper: {e}")),
                    }
                }
                EstimatorKind::TwoAngle => {
                    match two_angle_estimate(mounts, &obs, &TwoAngleParams::default()) {
                        Ok(e) => {
                            let s = e.sigmas();
                            two_angle = Some(TwoAngleSummary {
                                d_alpha_deg: e.d_alpha * DEG,
                                d_beta_deg: e.d_beta * DEG,
                                roll_arcsec: e.roll * ARCSEC_PER_RAD,
                                sigma_arcsec: s.map(|v| v * ARCSEC_PER_RAD),
                                k1_signed: k(e.d_alpha * DEG, injected_deg.map(|i| i.0)),
                                k2_signed: k(e.d_beta * DEG, injected_deg.map(|i| i.1)),
                                frames_used: e.frames_used as u64,
                                down_weighted: e.down_weighted.len() as u64,
                            })
                        }
                        Err(e) => estimator_errors.push(format!("two-angle: {e}")),
                    }
                }
                EstimatorKind::Full => {
                    match fit_full_model(mounts, &obs, &FullModelParams::default()) {
                        Ok(f) => {
                            let a = |v: f64| v * ARCSEC_PER_RAD;
                            let truth_arcsec = matches!(scenario.truth, TruthSpec::Chain { .. })
                                .then(|| injected.chain.fold().to_parameters().map(a));
                            full = Some(FullSummary {
                                names: f.names.clone(),
                                estimate_arcsec: f.chain().to_parameters().map(a),
                                sigma_arcsec: f.sigmas.map(|s| s.map(a)),
                                truth_arcsec,
                                rank: f.observability.rank,
                                rms_residual_arcsec: f.rms_residual_arcsec,
                                frames_used: f.frames_used as u64,
                                down_weighted: f.down_weighted.len() as u64,
                            })
                        }
                        Err(e) => estimator_errors.push(format!("full: {e}")),
                    }
                }
            }
        }
        let sweep_max_abs_k =
            matches!(scenario.truth, TruthSpec::PaperSweep { .. }).then(|| sweep_k(records));
        Summary {
            name: scenario.name.as_str().to_owned(),
            paper_section: scenario.paper_section.clone(),
            frames: records.len() as u64,
            status,
            with_attitude,
            false_solutions,
            camera_error_rms_arcsec: (err_n > 0).then(|| (err_sq / err_n as f64).sqrt()),
            stars_in_view: by_stars.into_values().collect(),
            injected_deg,
            paper,
            two_angle,
            full,
            sweep_max_abs_k,
            estimator_errors,
        }
    }
}

fn sweep_k(records: &[FrameRecord]) -> SweepK {
    let mut paper: (f64, f64) = (0.0, 0.0);
    let mut exact: (f64, f64) = (0.0, 0.0);
    for r in records {
        let (Some(ia), Some(ib)) = (r.injected_d_alpha_deg, r.injected_d_beta_deg) else {
            continue;
        };
        let rel = |v: Option<f64>, t: f64| v.map(|v| ((v - t) / t).abs()).unwrap_or(0.0);
        paper.0 = paper.0.max(rel(r.paper_d_alpha_deg, ia));
        paper.1 = paper.1.max(rel(r.paper_d_beta_deg, ib));
        exact.0 = exact.0.max(rel(r.exact_d_alpha_deg, ia));
        exact.1 = exact.1.max(rel(r.exact_d_beta_deg, ib));
    }
    SweepK { paper, exact }
}

fn serde_plain_status(s: CameraStatus) -> String {
    match s {
        CameraStatus::Known => "known",
        CameraStatus::Solved => "solved",
        CameraStatus::TooFewStars => "too_few_stars",
        CameraStatus::NoMatch => "no_match",
        CameraStatus::Ambiguous => "ambiguous",
    }
    .to_owned()
}
