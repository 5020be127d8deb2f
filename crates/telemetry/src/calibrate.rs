//! Calibrating a telemetry file: the estimators of `boresight-calib` on the rows, and the
//! calibration file with its per-frame residuals.
//!
//! [`calibrate`] is what `boresight calibrate` runs (the command adds only file IO, the
//! report and the plots). It turns the rows into `boresight_calib::Observation`s (rows without
//! sigma columns take the system file's), runs the chosen estimator, and writes every frame
//! into the account: used, down-weighted (with its weight), rejected (with the reason), or
//! without a camera solution. The residual of a frame is the same for every model: the
//! rotation vector of `A4 (model A4)^-1`, in camera components (x, y cross-axis; z roll),
//! arcseconds.

mod latency;

pub use latency::{
    BREATHING_MIN_ORBITS, LatencyLoop, MOTION_RAD_S, StreamFit, StreamRun, calibrate_streams,
    default_stream_terms,
};

use boresight_calib::{
    Breathing, CalibError, CalibratedModel, DownWeightReason, DownWeighted, FullModelParams,
    ModelTerms, Observation, PaperParams, PaperVerdict, TwoAngleParams, Verdict, fit_full_model,
    paper_estimate, two_angle_estimate,
};
use boresight_frames::ARCSEC_PER_RAD;

use crate::calibration::{
    Calibration, CalibrationFile, ChainArcsec, FORMAT_VERSION, FrameAccount, FrameNote,
    GimbalRange, ModelKind, NoiseFound, Observability, Observable, ObservableVerdict, Parameter,
    ResidualStats, SkippedRow, TermsFound, Unobservable, mounts_wxyz,
};
use crate::system::System;
use crate::telemetry::{BadRow, Telemetry, observations};

/// Which model to fit, and the estimators' tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrateParams {
    /// The model (default [`ModelKind::Full`]).
    pub model: ModelKind,
    /// Tuning of the full model.
    pub full: FullModelParams,
    /// Tuning of the two-angle estimator.
    pub two_angle: TwoAngleParams,
    /// The paper's filters.
    pub paper: PaperParams,
}

impl CalibrateParams {
    /// The defaults for a model.
    pub fn new(model: ModelKind) -> Self {
        Self {
            model,
            full: FullModelParams::default(),
            two_angle: TwoAngleParams::default(),
            paper: PaperParams::default(),
        }
    }
}

impl Default for CalibrateParams {
    fn default() -> Self {
        Self::new(ModelKind::Full)
    }
}

/// The command-line names of the full model's optional terms (`--terms`), in the order of
/// the model's parameters: encoder scale factors, once-per-revolution encoder errors, the
/// camera's and the tracker's time offsets, and the chain's first (`breathing`) or first and
/// second (`breathing2`) harmonics in orbit phase.
pub const TERM_NAMES: [&str; 6] = [
    "encoder-scale",
    "once-per-rev",
    "camera-offset",
    "tracker-offset",
    "breathing",
    "breathing2",
];

/// The optional terms of the names `names` (see [`TERM_NAMES`]; `none` adds nothing, for an
/// explicit choice of no terms). The breathing terms take
/// their period from the system file's `orbit_period_s` and their phase zero from its
/// `orbit_phase_epoch` (default: the epoch of the frames' times); the error names what is
/// missing or unknown.
pub fn model_terms(names: &[String], system: &System) -> Result<ModelTerms, String> {
    let mut terms = ModelTerms::default();
    for name in names {
        match name.as_str() {
            "encoder-scale" => terms.encoder_scale = true,
            "once-per-rev" => terms.encoder_once_per_rev = true,
            "none" => {}
            "camera-offset" => terms.camera_time_offset = true,
            "tracker-offset" => terms.tracker_time_offset = true,
            "breathing" | "breathing2" => {
                let settings = &system.streams;
                let period_s = settings.orbit_period_s.ok_or_else(|| {
                    format!("the {name} terms need `orbit_period_s` in the system file")
                })?;
                let phase_epoch_s = match (settings.orbit_phase_epoch, settings.epoch) {
                    (Some(zero), Some(epoch)) => crate::time::elapsed_s(epoch, zero),
                    (Some(_), None) => {
                        return Err(format!(
                            "the {name} terms: `orbit_phase_epoch` needs the system file's \
                             `epoch`, the zero of the frames' times"
                        ));
                    }
                    (None, _) => 0.0,
                };
                let harmonics = if name == "breathing2" { 2 } else { 1 };
                let harmonics = terms
                    .breathing
                    .map_or(harmonics, |b| b.harmonics.max(harmonics));
                terms.breathing = Some(Breathing {
                    period_s,
                    phase_epoch_s,
                    harmonics,
                });
            }
            other => {
                return Err(format!(
                    "unknown term `{}`: expected one of {}",
                    crate::limits::echo(other),
                    TERM_NAMES.join(", ")
                ));
            }
        }
    }
    terms.check().map_err(|e| e.to_string())?;
    Ok(terms)
}

/// One frame with a camera solution, at the solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameFit {
    /// The frame's `frame_id`.
    pub frame_id: u64,
    /// Its line in the telemetry file.
    pub line: u64,
    /// Time, seconds.
    pub time_s: f64,
    /// Outer encoder angle, degrees.
    pub outer_deg: f64,
    /// Inner encoder angle, degrees.
    pub inner_deg: f64,
    /// `log(A4 (model A4)^-1)`, camera components `(x, y, roll)`, arcsec.
    pub residual_arcsec: [f64; 3],
    /// The weight the frame got: 1, less (down-weighted), or 0 (rejected).
    pub weight: f64,
    /// With a breathing model: the frame's orbit phase and the breathing part of its
    /// prediction.
    pub breathing: Option<FrameBreathing>,
}

/// A frame's place in the orbit and what the breathing terms did to its prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameBreathing {
    /// Orbit phase, degrees in `[0, 360)` (`boresight_calib::CalibratedModel::orbit_phase`).
    pub orbit_phase_deg: f64,
    /// `log(P(t) P_avg^-1)` in camera axes `(x, y, roll)`, arcsec: the residual without the
    /// breathing terms is `residual_arcsec + prediction_arcsec`
    /// (`boresight_calib::CalibratedModel::breathing_part`).
    pub prediction_arcsec: [f64; 3],
}

/// A calibration and its per-frame residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRun {
    /// The calibration (what `calibration.ron` holds).
    pub calibration: Calibration,
    /// Every frame with a camera solution, in file order.
    pub frames: Vec<FrameFit>,
}

/// Why a calibration could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: {model} calibration: {message}")]
pub struct CalibrateError {
    /// The telemetry file.
    pub source_name: String,
    /// The model (`full`, `two-angle`, `paper`).
    pub model: &'static str,
    /// What went wrong, naming the line of the row when one row is at fault.
    pub message: String,
}

/// What one estimator found, before the common bookkeeping.
struct Estimate {
    model: CalibratedModel,
    parameters: Vec<Parameter>,
    correlations: Option<Vec<Vec<f64>>>,
    observability: Observability,
    variance_factor: Option<f64>,
    /// `(observation index, weight, reason)` of every frame with weight < 1.
    notes: Vec<(usize, f64, String)>,
    /// Per-frame residuals when the estimator gives them (the full model), by observation
    /// index; others are computed from the model.
    residuals: Option<Vec<(usize, [f64; 3])>>,
    /// The noise found.
    noise: NoiseFound,
    /// The full model's optional terms, when it had any.
    terms: Option<TermsFound>,
}

/// Calibrates the model of `params` on the telemetry rows; `source_name` names the file in
/// the calibration and in errors.
pub fn calibrate(
    system: &System,
    telemetry: &Telemetry,
    source_name: &str,
    params: &CalibrateParams,
) -> Result<CalibrationRun, CalibrateError> {
    let obs = observations(&telemetry.rows, system);
    let lines: Vec<u64> = telemetry.rows.iter().map(|r| r.line).collect();
    calibrate_observations(
        system,
        &obs,
        &lines,
        &telemetry.skipped,
        source_name,
        params,
    )
}

/// Calibrates the model of `params` on observations (from any source: the telemetry rows, or
/// the sensor streams, `crate::streams`); `lines[i]` is the file line of `obs[i]` (for the
/// frame account), `skipped` the rows the reader skipped.
pub fn calibrate_observations(
    system: &System,
    obs: &[Observation],
    lines: &[u64],
    skipped: &[BadRow],
    source_name: &str,
    params: &CalibrateParams,
) -> Result<CalibrationRun, CalibrateError> {
    let fail = |message: String| CalibrateError {
        source_name: source_name.to_owned(),
        model: params.model.cli_name(),
        message,
    };
    let calib_error = |e: CalibError| -> CalibrateError {
        match &e {
            CalibError::InvalidObservation {
                index,
                frame_id,
                field,
                problem,
            } => fail(format!(
                "line {} (frame_id {frame_id}): {field}: {problem}",
                lines.get(*index).copied().unwrap_or(0)
            )),
            _ => fail(e.to_string()),
        }
    };
    let mounts = &system.mounts;
    let estimate = match params.model {
        ModelKind::Full => full(
            &fit_full_model(mounts, obs, &params.full).map_err(calib_error)?,
            &params.full,
        ),
        ModelKind::TwoAngle => {
            let e = two_angle_estimate(mounts, obs, &params.two_angle).map_err(calib_error)?;
            let sigmas = e.sigmas();
            let values = [e.d_alpha, e.d_beta, e.roll];
            let cov = [0, 1, 2].map(|i| [0, 1, 2].map(|j| e.covariance[(i, j)]));
            Estimate {
                model: e.model(mounts),
                parameters: constant_t_parameters(&values, &sigmas),
                correlations: correlations(&cov),
                observability: constant_t_observability(3),
                variance_factor: Some(e.variance_factor),
                notes: robust_notes(&e.down_weighted, params.two_angle.robust.huber_k),
                residuals: None,
                noise: NoiseFound::from_report(&e.noise),
                terms: None,
            }
        }
        ModelKind::Paper => {
            let e = paper_estimate(mounts, obs, &params.paper).map_err(calib_error)?;
            let kept: Vec<(f64, f64)> = e
                .per_frame
                .iter()
                .filter(|f| f.verdict == PaperVerdict::Kept)
                .map(|f| (f.d_alpha, f.d_beta))
                .collect();
            let threshold = params.paper.first_filter.to_degrees();
            let k = params.paper.second_filter_k;
            let notes = e
                .per_frame
                .iter()
                .filter_map(|f| {
                    let (a, b) = (f.d_alpha.to_degrees(), f.d_beta.to_degrees());
                    let reason = match f.verdict {
                        PaperVerdict::Kept => return None,
                        PaperVerdict::FirstFilter => format!(
                            "paper first filter: d_alpha' = {a:.4} deg or d_beta' = {b:.4} deg \
                             beyond {threshold} deg"
                        ),
                        PaperVerdict::SecondFilter => format!(
                            "paper second filter: d_alpha' = {a:.4} deg or d_beta' = {b:.4} deg \
                             more than {k} sample sigmas from the mean of the other frames"
                        ),
                    };
                    Some((f.index, 0.0, reason))
                })
                .collect();
            Estimate {
                model: e.model(mounts),
                parameters: constant_t_parameters(
                    &[e.misalignment.d_alpha, e.misalignment.d_beta],
                    &[e.standard_error_alpha, e.standard_error_beta],
                ),
                correlations: sample_correlation(&kept),
                observability: constant_t_observability(2),
                variance_factor: None,
                notes,
                residuals: None,
                // The paper's estimator weighs nothing: its per-frame angles' sample sigmas
                // are the scatter of one frame, taken as the jitter (tracker included).
                noise: NoiseFound {
                    covariance: "per-frame scatter".into(),
                    camera_factor: 0.0,
                    tracker_factor: 0.0,
                    outer_jitter_arcsec: e.sigma_alpha * ARCSEC_PER_RAD,
                    inner_jitter_arcsec: e.sigma_beta * ARCSEC_PER_RAD,
                    jitter_se_arcsec: (None, None),
                    held: Vec::new(),
                    sandwich_ratio: Vec::new(),
                },
                terms: None,
            }
        }
    };
    finish(
        system,
        obs,
        lines,
        skipped,
        source_name,
        params.model,
        estimate,
    )
    .map_err(fail)
}

fn full(fit: &boresight_calib::FullModelFit, params: &FullModelParams) -> Estimate {
    let parameters = fit
        .names
        .iter()
        .zip(fit.chain().to_parameters())
        .zip(fit.chain_sigmas())
        .map(|((name, value), sigma)| Parameter {
            name: name.clone(),
            value_arcsec: value * ARCSEC_PER_RAD,
            sigma_arcsec: sigma.map(|s| s * ARCSEC_PER_RAD).filter(|s| s.is_finite()),
        })
        .collect();
    let o = &fit.observability;
    let observability = Observability {
        verdict: match o.verdict {
            Verdict::Full => ObservableVerdict::Full,
            Verdict::Deficient => ObservableVerdict::Deficient,
        },
        rank: o.rank,
        condition_number: Some(o.condition_number).filter(|c| c.is_finite() && *c >= 1.0),
        unobservable: o
            .unobservable
            .iter()
            .map(|u| Unobservable {
                description: u.description.clone(),
                coefficients: u.coefficients.to_vec(),
            })
            .collect(),
        observable: o
            .observable
            .iter()
            .map(|c| Observable {
                description: c.description.clone(),
                coefficients: c.coefficients.to_vec(),
                sigma_arcsec: c.sigma * ARCSEC_PER_RAD,
            })
            .collect(),
        diagnosis: o.diagnosis.clone(),
    };
    Estimate {
        model: fit.model,
        parameters,
        correlations: fit
            .chain_covariance()
            .and(fit.correlations.as_ref())
            .map(|c| c.iter().map(|row| row[..7].to_vec()).take(7).collect())
            .filter(|c: &Vec<Vec<f64>>| c.iter().flatten().all(|v| v.is_finite())),
        observability,
        variance_factor: Some(fit.variance_factor),
        notes: robust_notes(&fit.down_weighted, params.robust.huber_k),
        residuals: Some(
            fit.residuals
                .iter()
                .map(|r| (r.index, r.residual_arcsec))
                .collect(),
        ),
        noise: NoiseFound::from_report(&fit.noise),
        terms: TermsFound::from_fit(fit),
    }
}

fn constant_t_parameters(values: &[f64], sigmas: &[f64]) -> Vec<Parameter> {
    ["d_alpha", "d_beta", "roll"]
        .iter()
        .zip(values.iter().zip(sigmas))
        .map(|(name, (v, s))| Parameter {
            name: (*name).to_owned(),
            value_arcsec: v * ARCSEC_PER_RAD,
            sigma_arcsec: Some(s * ARCSEC_PER_RAD).filter(|s| s.is_finite()),
        })
        .collect()
}

fn constant_t_observability(n: usize) -> Observability {
    Observability {
        verdict: ObservableVerdict::Full,
        rank: n,
        condition_number: None,
        unobservable: Vec::new(),
        observable: Vec::new(),
        diagnosis: "a constant misalignment T in the camera frame is observable from any frame \
                    with a camera solution"
            .to_owned(),
    }
}

/// Correlations of a covariance; `None` when a variance is not finite and positive.
fn correlations<const N: usize>(cov: &[[f64; N]; N]) -> Option<Vec<Vec<f64>>> {
    let c: Vec<Vec<f64>> = (0..N)
        .map(|i| {
            (0..N)
                .map(|j| cov[i][j] / (cov[i][i] * cov[j][j]).sqrt())
                .collect()
        })
        .collect();
    c.iter().flatten().all(|v| v.is_finite()).then_some(c)
}

/// The sample correlation of pairs, as a 2 x 2 matrix.
fn sample_correlation(pairs: &[(f64, f64)]) -> Option<Vec<Vec<f64>>> {
    let n = pairs.len() as f64;
    let (ma, mb) = pairs
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for &(a, b) in pairs {
        saa += (a - ma) * (a - ma);
        sbb += (b - mb) * (b - mb);
        sab += (a - ma) * (b - mb);
    }
    correlations(&[[saa, sab], [sab, sbb]])
}

fn robust_notes(down: &[DownWeighted], huber_k: f64) -> Vec<(usize, f64, String)> {
    down.iter()
        .map(|d| match d.reason {
            DownWeightReason::Huber {
                scaled_distance,
                weight,
            } => (
                d.index,
                weight,
                format!(
                    "Huber weight {weight:.3}: scaled Mahalanobis distance {scaled_distance:.2} \
                     beyond {huber_k}"
                ),
            ),
            DownWeightReason::Rejected {
                scaled_distance,
                threshold,
            } => (
                d.index,
                0.0,
                format!(
                    "rejected: scaled Mahalanobis distance {scaled_distance:.2} beyond \
                     {threshold}"
                ),
            ),
        })
        .collect()
}

/// The common bookkeeping: residuals, the frame account, the file.
fn finish(
    system: &System,
    rows: &[Observation],
    lines: &[u64],
    skipped: &[BadRow],
    source_name: &str,
    kind: ModelKind,
    e: Estimate,
) -> Result<CalibrationRun, String> {
    let line = |i: usize| lines.get(i).copied().unwrap_or(0);
    let mut weights = vec![1.0; rows.len()];
    for n in &e.notes {
        if let Some(w) = weights.get_mut(n.0) {
            *w = n.1;
        }
    }
    let mut given = vec![None; rows.len()];
    for (i, r) in e.residuals.iter().flatten() {
        if let Some(slot) = given.get_mut(*i) {
            *slot = Some(*r);
        }
    }
    let mut frames = Vec::new();
    for (index, (row, given)) in rows.iter().zip(given).enumerate() {
        let Some(camera) = row.camera.map(|c| c.attitude) else {
            continue;
        };
        let residual_arcsec = given.unwrap_or_else(|| {
            let predicted = e.model.predict_at(&row.tracker, &row.angles);
            let v = (camera * predicted.inverse()).rotation_vector() * ARCSEC_PER_RAD;
            [v.x, v.y, v.z]
        });
        let breathing = e
            .model
            .orbit_phase(row.time_s)
            .zip(
                e.model
                    .breathing_part(&row.tracker, &row.angles, row.time_s, row.motion.as_ref()),
            )
            .map(|(phase, v)| FrameBreathing {
                orbit_phase_deg: 360.0 * phase,
                prediction_arcsec: [v.x, v.y, v.z].map(|c| c * ARCSEC_PER_RAD),
            });
        frames.push(FrameFit {
            frame_id: row.frame_id,
            line: line(index),
            time_s: row.time_s,
            outer_deg: row.angles.outer().to_degrees(),
            inner_deg: row.angles.inner().to_degrees(),
            residual_arcsec,
            weight: weights.get(index).copied().unwrap_or(1.0),
            breathing,
        });
    }
    let used: Vec<&FrameFit> = frames.iter().filter(|f| f.weight > 0.0).collect();
    let n = used.len().max(1) as f64;
    let mean_sq = |k: usize| {
        used.iter()
            .map(|f| f.residual_arcsec[k].powi(2))
            .sum::<f64>()
            / n
    };
    let bore = |f: &FrameFit| f.residual_arcsec[0].hypot(f.residual_arcsec[1]);
    let residuals = ResidualStats {
        rms_arcsec: (mean_sq(0).sqrt(), mean_sq(1).sqrt(), mean_sq(2).sqrt()),
        boresight_rms_arcsec: (mean_sq(0) + mean_sq(1)).sqrt(),
        boresight_max_arcsec: used.iter().map(|f| bore(f)).fold(0.0, f64::max),
        variance_factor: e.variance_factor,
    };
    let note = |index: usize, reason: &str| FrameNote {
        frame_id: rows.get(index).map_or(0, |r| r.frame_id),
        line: line(index),
        reason: reason.to_owned(),
    };
    let mut notes = e.notes.clone();
    notes.sort_by_key(|n| n.0);
    let account = FrameAccount {
        rows: rows.len(),
        with_camera: frames.len(),
        used: used.len(),
        without_camera: rows
            .iter()
            .filter(|r| r.camera.is_none())
            .map(|r| r.frame_id)
            .collect(),
        rejected: notes
            .iter()
            .filter(|n| n.1 <= 0.0)
            .map(|n| note(n.0, &n.2))
            .collect(),
        down_weighted: notes
            .iter()
            .filter(|n| n.1 > 0.0)
            .map(|n| note(n.0, &n.2))
            .collect(),
    };
    let (tracker_to_body, body_to_gimbal_base) = mounts_wxyz(&system.mounts);
    let file = CalibrationFile {
        format_version: FORMAT_VERSION,
        model: kind,
        telemetry: source_name.to_owned(),
        tracker_to_body,
        body_to_gimbal_base,
        chain: ChainArcsec::from_chain(&e.model.chain),
        parameters: e.parameters,
        correlations: e.correlations,
        observability: e.observability,
        residuals,
        frames: account,
        gimbal_range: GimbalRange::from_angles(used.iter().map(|f| (f.outer_deg, f.inner_deg))),
        skipped_rows: skipped
            .iter()
            .map(|b| SkippedRow {
                line: b.line,
                column: b.column.clone(),
                value: b.value.clone(),
                reason: b.reason.clone(),
            })
            .collect(),
        noise: Some(e.noise),
        terms: e.terms,
        streams: None,
    };
    let calibration = Calibration::new(file, source_name, "")
        .map_err(|e| format!("the estimate is not a valid calibration: {}", e.message))?;
    Ok(CalibrationRun {
        calibration,
        frames,
    })
}
