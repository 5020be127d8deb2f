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

mod frames;
mod latency;
#[cfg(test)]
mod tests;

pub use frames::{Frames, FramesIter};

pub use latency::{
    BREATHING_MIN_ORBITS, LatencyLoop, MOTION_RAD_S, StreamFit, StreamRun, calibrate_streams,
    default_stream_terms,
};

use boresight_calib::{
    Breathing, CalibError, CalibratedModel, DownWeightReason, DownWeighted, FullModelInput,
    FullModelParams, ModelTerms, Observation, ObservationSink, PaperInput, PaperParams,
    PaperVerdict, Records, Storage, TwoAngleInput, TwoAngleParams, Verdict,
};
use boresight_frames::ARCSEC_PER_RAD;

use crate::calibration::{
    Calibration, CalibrationFile, ChainArcsec, FORMAT_VERSION, FrameAccount, FrameNote, ModelKind,
    NoiseFound, Observability, Observable, ObservableVerdict, Parameter, RangeBuilder,
    ResidualStats, SkippedRow, TermsFound, Unlisted, Unobservable, mounts_wxyz,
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

/// A calibration and its per-frame residuals in a [`Storage`]: what [`CalibrationIntake`]
/// gives, in memory that does not grow with the frames when the storage spills.
#[derive(Debug)]
pub struct StoredRun {
    /// The calibration (what `calibration.ron` holds).
    pub calibration: Calibration,
    /// Every frame with a camera solution, in file order.
    pub frames: Frames,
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

/// Frames listed one by one in a calibration's account (without a camera solution, rejected,
/// down-weighted), and skipped rows listed: the first `LISTED` of each; the others are
/// counted (`FrameAccount::unlisted`, `CalibrationFile::skipped_rows_unlisted`), so that the
/// calibration file and the report do not grow with the rows.
pub const LISTED: usize = 10_000;

/// What one estimator found, before the common bookkeeping.
struct Estimate {
    model: CalibratedModel,
    parameters: Vec<Parameter>,
    correlations: Option<Vec<Vec<f64>>>,
    observability: Observability,
    variance_factor: Option<f64>,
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
/// frame account), `skipped` the rows the reader skipped. Everything in memory: this is
/// [`CalibrationIntake`] with `Storage::memory()`.
pub fn calibrate_observations(
    system: &System,
    obs: &[Observation],
    lines: &[u64],
    skipped: &[BadRow],
    source_name: &str,
    params: &CalibrateParams,
) -> Result<CalibrationRun, CalibrateError> {
    let mut intake = CalibrationIntake::new(system, params, source_name, &Storage::memory());
    let line = |i: usize| lines.get(i).copied().unwrap_or(0);
    for (i, o) in obs.iter().enumerate() {
        intake.push(o, line(i));
    }
    let run = intake.calibrate(
        &mut |each: &mut dyn FnMut(&Observation, u64)| {
            for (i, o) in obs.iter().enumerate() {
                each(o, line(i));
            }
            Ok(())
        },
        skipped,
        0,
    )?;
    let frames = run.frames.to_vec().map_err(|e| CalibrateError {
        source_name: source_name.to_owned(),
        model: params.model.cli_name(),
        message: e.to_string(),
    })?;
    Ok(CalibrationRun {
        calibration: run.calibration,
        frames,
    })
}

/// Hands every observation of a calibration, with its file line, to `each`, in the order
/// they were pushed into the [`CalibrationIntake`]: the second pass over the data, after the
/// fit (e.g. the telemetry file read again). An error is a message naming the source.
pub type SecondPass<'a> = dyn FnMut(&mut dyn FnMut(&Observation, u64)) -> Result<(), String> + 'a;

/// The estimator's input.
#[derive(Debug)]
enum Input {
    Full(Box<FullModelInput>),
    TwoAngle(TwoAngleInput),
    Paper(PaperInput),
}

/// A calibration given its observations one at a time ([`CalibrationIntake::push`]), then
/// computed with a second pass over them ([`CalibrationIntake::calibrate`]). The estimator's
/// prepared records, the per-frame outcomes and the per-frame results ([`Frames`]) live in
/// `storage`; with `Storage::spill_above` nothing held grows with the number of observations
/// beyond that budget (the lists of the frame account stop at [`LISTED`]).
#[derive(Debug)]
pub struct CalibrationIntake<'a> {
    system: &'a System,
    params: CalibrateParams,
    source_name: String,
    storage: Storage,
    input: Input,
    /// The first observation refused (its error, naming its line).
    refused: Option<CalibrateError>,
}

/// A per-frame outcome of an estimator, as stored: the observation's index (its bits), the
/// kind (`KIND_*`), two values of the kind, whether a residual follows, the residual.
type Outcome = [f64; 8];
const KIND_HUBER: f64 = 1.0;
const KIND_REJECTED: f64 = 2.0;
const KIND_PAPER_KEPT: f64 = 3.0;
const KIND_PAPER_FIRST: f64 = 4.0;
const KIND_PAPER_SECOND: f64 = 5.0;

fn down_outcome(d: &DownWeighted, residual: Option<[f64; 3]>) -> Outcome {
    let (kind, a, b) = match d.reason {
        DownWeightReason::Huber {
            scaled_distance,
            weight,
        } => (KIND_HUBER, scaled_distance, weight),
        DownWeightReason::Rejected {
            scaled_distance,
            threshold,
        } => (KIND_REJECTED, scaled_distance, threshold),
    };
    outcome(d.index, kind, a, b, residual)
}

fn outcome(index: usize, kind: f64, a: f64, b: f64, residual: Option<[f64; 3]>) -> Outcome {
    let r = residual.unwrap_or([0.0; 3]);
    let has = if residual.is_some() { 1.0 } else { 0.0 };
    [
        f64::from_bits(index as u64),
        kind,
        a,
        b,
        has,
        r[0],
        r[1],
        r[2],
    ]
}

impl<'a> CalibrationIntake<'a> {
    /// An empty intake for the model of `params`; `source_name` names the data in the
    /// calibration and in errors.
    pub fn new(
        system: &'a System,
        params: &CalibrateParams,
        source_name: &str,
        storage: &Storage,
    ) -> Self {
        let mounts = &system.mounts;
        let input = match params.model {
            ModelKind::Full => Input::Full(Box::new(FullModelInput::new(mounts, storage))),
            ModelKind::TwoAngle => Input::TwoAngle(TwoAngleInput::new(mounts, storage)),
            ModelKind::Paper => Input::Paper(PaperInput::new(mounts, storage)),
        };
        Self {
            system,
            params: *params,
            source_name: source_name.to_owned(),
            storage: storage.clone(),
            input,
            refused: None,
        }
    }

    fn fail(&self, message: String) -> CalibrateError {
        CalibrateError {
            source_name: self.source_name.clone(),
            model: self.params.model.cli_name(),
            message,
        }
    }

    /// Gives the next observation, from file line `line`. The first one the estimator
    /// refuses (a non-finite or non-unit value, a covariance that is not one) is remembered
    /// and returned by [`CalibrationIntake::calibrate`]; the others are then not looked at.
    pub fn push(&mut self, o: &Observation, line: u64) {
        if self.refused.is_some() {
            return;
        }
        let pushed = match &mut self.input {
            Input::Full(i) => i.push(o),
            Input::TwoAngle(i) => i.push(o),
            Input::Paper(i) => i.push(o),
        };
        if let Err(e) = pushed {
            self.refused = Some(match &e {
                CalibError::InvalidObservation {
                    frame_id,
                    field,
                    problem,
                    ..
                } => self.fail(format!(
                    "line {line} (frame_id {frame_id}): {field}: {problem}"
                )),
                _ => self.fail(e.to_string()),
            });
        }
    }

    /// Observations given so far.
    pub fn len(&self) -> usize {
        match &self.input {
            Input::Full(i) => i.len(),
            Input::TwoAngle(i) => i.len(),
            Input::Paper(i) => i.len(),
        }
    }

    /// Whether none was given.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Runs the estimator, then the bookkeeping: a second pass over the observations
    /// (`second_pass`, which must give the same observations in the same order) for the
    /// residuals, the frame account and the per-frame results. `skipped` are the rows the
    /// reader skipped that the file lists, `skipped_unlisted` those it only counts.
    pub fn calibrate(
        self,
        second_pass: &mut SecondPass<'_>,
        skipped: &[BadRow],
        skipped_unlisted: usize,
    ) -> Result<StoredRun, CalibrateError> {
        let total = self.len();
        let Self {
            system,
            params,
            source_name,
            storage,
            input,
            refused,
        } = self;
        if let Some(e) = refused {
            return Err(e);
        }
        let fail = |message: String| CalibrateError {
            source_name: source_name.clone(),
            model: params.model.cli_name(),
            message,
        };
        let calib_error = |e: CalibError| fail(e.to_string());
        let params = &params;
        let mounts = &system.mounts;
        let mut outcomes = storage.records::<Outcome>("calibration frame outcomes");
        let mut stored: Result<(), CalibError> = Ok(());
        let mut put = |o: Outcome| {
            if stored.is_ok() {
                stored = outcomes.push(o);
            }
        };
        let estimate = match input {
            Input::Full(input) => {
                let fit = (*input)
                    .fit_each(&params.full, &mut |r, d| {
                        let o = match d {
                            Some(d) => down_outcome(&d, Some(r.residual_arcsec)),
                            None => outcome(r.index, 0.0, 0.0, 0.0, Some(r.residual_arcsec)),
                        };
                        put(o);
                    })
                    .map_err(calib_error)?;
                full(&fit)
            }
            Input::TwoAngle(input) => {
                let e = input
                    .estimate_each(&params.two_angle, &mut |d| put(down_outcome(&d, None)))
                    .map_err(calib_error)?;
                let sigmas = e.sigmas();
                let values = [e.d_alpha, e.d_beta, e.roll];
                let cov = [0, 1, 2].map(|i| [0, 1, 2].map(|j| e.covariance[(i, j)]));
                Estimate {
                    model: e.model(mounts),
                    parameters: constant_t_parameters(&values, &sigmas),
                    correlations: correlations(&cov),
                    observability: constant_t_observability(3),
                    variance_factor: Some(e.variance_factor),
                    noise: NoiseFound::from_report(&e.noise),
                    terms: None,
                }
            }
            Input::Paper(input) => {
                let e = input
                    .estimate_each(&params.paper, &mut |f| {
                        let kind = match f.verdict {
                            PaperVerdict::Kept => KIND_PAPER_KEPT,
                            PaperVerdict::FirstFilter => KIND_PAPER_FIRST,
                            PaperVerdict::SecondFilter => KIND_PAPER_SECOND,
                        };
                        put(outcome(f.index, kind, f.d_alpha, f.d_beta, None));
                    })
                    .map_err(calib_error)?;
                stored.clone().map_err(calib_error)?;
                Estimate {
                    model: e.model(mounts),
                    parameters: constant_t_parameters(
                        &[e.misalignment.d_alpha, e.misalignment.d_beta],
                        &[e.standard_error_alpha, e.standard_error_beta],
                    ),
                    correlations: kept_correlation(&mut outcomes).map_err(calib_error)?,
                    observability: constant_t_observability(2),
                    variance_factor: None,
                    // The paper's estimator weighs nothing: its per-frame angles' sample
                    // sigmas are the scatter of one frame, taken as the jitter (tracker
                    // included).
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
        stored.map_err(calib_error)?;
        let book = Bookkeeping {
            system,
            params,
            storage: &storage,
            source_name: &source_name,
            expected: total,
        };
        book.finish(
            second_pass,
            &mut outcomes,
            skipped,
            skipped_unlisted,
            estimate,
        )
        .map_err(fail)
    }
}

/// The sample correlation of the paper's kept frames' angles, as a 2 x 2 matrix (two passes
/// over the outcomes: the means, then the sums).
fn kept_correlation(outcomes: &mut Records<Outcome>) -> Result<Option<Vec<Vec<f64>>>, CalibError> {
    let mut n = 0usize;
    outcomes.for_each(|o| {
        n += usize::from(o[1] == KIND_PAPER_KEPT);
        Ok(())
    })?;
    let n = n as f64;
    let (mut ma, mut mb) = (0.0, 0.0);
    outcomes.for_each(|o| {
        if o[1] == KIND_PAPER_KEPT {
            (ma, mb) = (ma + o[2] / n, mb + o[3] / n);
        }
        Ok(())
    })?;
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    outcomes.for_each(|o| {
        if o[1] == KIND_PAPER_KEPT {
            let (a, b) = (o[2], o[3]);
            saa += (a - ma) * (a - ma);
            sbb += (b - mb) * (b - mb);
            sab += (a - ma) * (b - mb);
        }
        Ok(())
    })?;
    Ok(correlations(&[[saa, sab], [sab, sbb]]))
}

fn full(fit: &boresight_calib::FullModelFit) -> Estimate {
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

/// The reason written for a frame of outcome `o` that counted for less than a full weight,
/// with its weight; `None` for a frame with its full weight.
fn note_of(o: &Outcome, params: &CalibrateParams) -> Option<(f64, String)> {
    let (a, b) = (o[2], o[3]);
    let huber_k = match params.model {
        ModelKind::Full => params.full.robust.huber_k,
        _ => params.two_angle.robust.huber_k,
    };
    let (da, db) = (a.to_degrees(), b.to_degrees());
    Some(match o[1] {
        KIND_HUBER => (
            b,
            format!("Huber weight {b:.3}: scaled Mahalanobis distance {a:.2} beyond {huber_k}"),
        ),
        KIND_REJECTED => (
            0.0,
            format!("rejected: scaled Mahalanobis distance {a:.2} beyond {b}"),
        ),
        KIND_PAPER_FIRST => (
            0.0,
            format!(
                "paper first filter: d_alpha' = {da:.4} deg or d_beta' = {db:.4} deg beyond {} \
                 deg",
                params.paper.first_filter.to_degrees()
            ),
        ),
        KIND_PAPER_SECOND => (
            0.0,
            format!(
                "paper second filter: d_alpha' = {da:.4} deg or d_beta' = {db:.4} deg more \
                 than {} sample sigmas from the mean of the other frames",
                params.paper.second_filter_k
            ),
        ),
        _ => return None,
    })
}

/// What the bookkeeping pass needs besides the data.
struct Bookkeeping<'a> {
    system: &'a System,
    params: &'a CalibrateParams,
    storage: &'a Storage,
    source_name: &'a str,
    /// Observations given to the estimator: the second pass must give as many.
    expected: usize,
}

/// Reads a store of outcomes in order, one at a time.
struct Cursor<'a> {
    outcomes: &'a mut Records<Outcome>,
    chunk: Vec<Outcome>,
    next: usize,
    at: usize,
}

impl Cursor<'_> {
    /// The next outcome if it is of observation `index` (the outcomes come in the order of
    /// the observations).
    fn take(&mut self, index: usize) -> Result<Option<Outcome>, CalibError> {
        if self.at == self.chunk.len() {
            self.outcomes.read_chunk(self.next, &mut self.chunk)?;
            self.next += self.chunk.len();
            self.at = 0;
        }
        match self.chunk.get(self.at) {
            Some(o) if o[0].to_bits() == index as u64 => {
                self.at += 1;
                Ok(Some(*o))
            }
            _ => Ok(None),
        }
    }

    /// Whether every outcome was taken.
    fn done(&mut self) -> Result<bool, CalibError> {
        Ok(self.take(usize::MAX)?.is_none() && self.at == self.chunk.len())
    }
}

impl Bookkeeping<'_> {
    /// The common bookkeeping, in one pass over the observations: residuals, the frame
    /// account, the file.
    fn finish(
        &self,
        second_pass: &mut SecondPass<'_>,
        outcomes: &mut Records<Outcome>,
        skipped: &[BadRow],
        skipped_unlisted: usize,
        e: Estimate,
    ) -> Result<StoredRun, String> {
        let mut frames = Frames::new(self.storage);
        let mut cursor = Cursor {
            outcomes,
            chunk: Vec::new(),
            next: 0,
            at: 0,
        };
        let mut account = FrameAccount {
            rows: 0,
            with_camera: 0,
            used: 0,
            without_camera: Vec::new(),
            rejected: Vec::new(),
            down_weighted: Vec::new(),
            unlisted: Unlisted::default(),
        };
        // Sums as `Iterator::sum` starts them (-0.0), in frame order.
        let mut sum_sq = [-0.0f64; 3];
        let mut boresight_max = 0.0f64;
        let mut range = RangeBuilder::default();
        let mut error: Option<String> = None;
        let mut index = 0usize;
        second_pass(&mut |row: &Observation, line: u64| {
            if error.is_some() {
                return;
            }
            let i = index;
            index += 1;
            account.rows += 1;
            let Some(camera) = row.camera.map(|c| c.attitude) else {
                if account.without_camera.len() < LISTED {
                    account.without_camera.push(row.frame_id);
                } else {
                    account.unlisted.without_camera += 1;
                }
                return;
            };
            let o = match cursor.take(i) {
                Ok(o) => o,
                Err(err) => {
                    error = Some(err.to_string());
                    return;
                }
            };
            let note = o.as_ref().and_then(|o| note_of(o, self.params));
            let weight = note.as_ref().map_or(1.0, |n| n.0);
            let given = o.filter(|o| o[4] != 0.0).map(|o| [o[5], o[6], o[7]]);
            let residual_arcsec = given.unwrap_or_else(|| {
                let predicted = e.model.predict_at(&row.tracker, &row.angles);
                let v = (camera * predicted.inverse()).rotation_vector() * ARCSEC_PER_RAD;
                [v.x, v.y, v.z]
            });
            let breathing = e
                .model
                .orbit_phase(row.time_s)
                .zip(e.model.breathing_part(
                    &row.tracker,
                    &row.angles,
                    row.time_s,
                    row.motion.as_ref(),
                ))
                .map(|(phase, v)| FrameBreathing {
                    orbit_phase_deg: 360.0 * phase,
                    prediction_arcsec: [v.x, v.y, v.z].map(|c| c * ARCSEC_PER_RAD),
                });
            let fit = FrameFit {
                frame_id: row.frame_id,
                line,
                time_s: row.time_s,
                outer_deg: row.angles.outer().to_degrees(),
                inner_deg: row.angles.inner().to_degrees(),
                residual_arcsec,
                weight,
                breathing,
            };
            if let Err(err) = frames.push(&fit) {
                error = Some(err.to_string());
                return;
            }
            account.with_camera += 1;
            if weight > 0.0 {
                account.used += 1;
                for (s, r) in sum_sq.iter_mut().zip(residual_arcsec) {
                    *s += r.powi(2);
                }
                boresight_max = boresight_max.max(residual_arcsec[0].hypot(residual_arcsec[1]));
                range.push(fit.outer_deg, fit.inner_deg);
            }
            if let Some((w, reason)) = note {
                let (list, unlisted) = if w <= 0.0 {
                    (&mut account.rejected, &mut account.unlisted.rejected)
                } else {
                    (
                        &mut account.down_weighted,
                        &mut account.unlisted.down_weighted,
                    )
                };
                if list.len() < LISTED {
                    list.push(FrameNote {
                        frame_id: row.frame_id,
                        line,
                        reason,
                    });
                } else {
                    *unlisted += 1;
                }
            }
        })?;
        if let Some(err) = error {
            return Err(err);
        }
        if index != self.expected || !cursor.done().map_err(|e| e.to_string())? {
            return Err(format!(
                "the second pass over the data gave {index} observations, not the {} of the \
                 first (did the file change?)",
                self.expected
            ));
        }
        let n = account.used.max(1) as f64;
        let mean_sq = |k: usize| sum_sq[k] / n;
        let residuals = ResidualStats {
            rms_arcsec: (mean_sq(0).sqrt(), mean_sq(1).sqrt(), mean_sq(2).sqrt()),
            boresight_rms_arcsec: (mean_sq(0) + mean_sq(1)).sqrt(),
            boresight_max_arcsec: boresight_max,
            variance_factor: e.variance_factor,
        };
        let (tracker_to_body, body_to_gimbal_base) = mounts_wxyz(&self.system.mounts);
        let file = CalibrationFile {
            format_version: FORMAT_VERSION,
            model: self.params.model,
            telemetry: self.source_name.to_owned(),
            tracker_to_body,
            body_to_gimbal_base,
            chain: ChainArcsec::from_chain(&e.model.chain),
            parameters: e.parameters,
            correlations: e.correlations,
            observability: e.observability,
            residuals,
            frames: account,
            gimbal_range: range.finish(),
            skipped_rows: skipped
                .iter()
                .map(|b| SkippedRow {
                    line: b.line,
                    column: b.column.clone(),
                    value: b.value.clone(),
                    reason: b.reason.clone(),
                })
                .collect(),
            skipped_rows_unlisted: skipped_unlisted,
            noise: Some(e.noise),
            terms: e.terms,
            streams: None,
        };
        let calibration = Calibration::new(file, self.source_name, "")
            .map_err(|e| format!("the estimate is not a valid calibration: {}", e.message))?;
        Ok(StoredRun {
            calibration,
            frames,
        })
    }
}
