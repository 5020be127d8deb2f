//! A campaign's summary, computed from its `frames.csv` rows alone: identification statistics
//! and the estimators' results against the injected truth.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use boresight_calib::{
    CalibError, CameraSolution, FullModelInput, FullModelParams, Observation, ObservationSink,
    PaperInput, PaperParams, PerFrame, Storage, TwoAngleInput, TwoAngleParams,
    covariance_from_sigmas,
};
use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::{ARCSEC_PER_RAD, DEG_PER_RAD, Rotation};
use nalgebra::Matrix3;

use crate::record::{CameraStatus, FrameRecord};

/// The boresight part of the false-solution rule, arcsec (see
/// [`FrameRecord::is_false_solution`], which also bounds the rotation by 0.1 degree).
pub const FALSE_SOLUTION_ARCSEC: f64 = crate::record::FALSE_BORESIGHT_ARCSEC;
use crate::scenario::{EstimatorKind, Scenario, TruthSpec};
use crate::truth::InjectedTruth;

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

fn sigma_rad(arcsec: Option<f64>) -> f64 {
    arcsec.unwrap_or(0.0).max(CAMERA_SIGMA_FLOOR_ARCSEC) / ARCSEC_PER_RAD
}

/// Why a row is not a calibration observation: its frame and the field whose numbers are not
/// an attitude or an angle (cannot happen for rows the pipeline wrote; a row edited by hand or
/// damaged can).
#[derive(Debug, Clone, PartialEq)]
pub struct RowRejected {
    /// The row's frame index.
    pub frame: u64,
    /// The offending field(s), as named in `frames.csv`.
    pub field: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl std::fmt::Display for RowRejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "frame {}: {}: {}", self.frame, self.field, self.problem)
    }
}

/// The calibration observation of one row: tracker attitude, encoder angles and, when the
/// camera has an attitude, its solution. `tracker_cov` is the scenario's tracker covariance
/// (see [`tracker_covariance`]).
pub fn observation(
    r: &FrameRecord,
    tracker_cov: &Matrix3<f64>,
) -> Result<Observation, RowRejected> {
    let reject = |field: &'static str, e: &dyn std::fmt::Display| RowRejected {
        frame: r.frame,
        field,
        problem: e.to_string(),
    };
    let tracker = Rotation::from_wxyz([r.tracker_qw, r.tracker_qx, r.tracker_qy, r.tracker_qz])
        .map_err(|e| reject("tracker_qw..tracker_qz", &e))?;
    let angles = GimbalAngles::new(r.outer_deg / DEG_PER_RAD, r.inner_deg / DEG_PER_RAD)
        .map_err(|e| reject("outer_deg, inner_deg", &e))?;
    let camera = match (r.camera_qw, r.camera_qx, r.camera_qy, r.camera_qz) {
        (Some(w), Some(x), Some(y), Some(z)) if r.status.has_attitude() => {
            let attitude = Rotation::from_wxyz([w, x, y, z])
                .map_err(|e| reject("camera_qw..camera_qz", &e))?;
            let cov = covariance_from_sigmas([
                sigma_rad(r.camera_sigma_x_arcsec),
                sigma_rad(r.camera_sigma_y_arcsec),
                sigma_rad(r.camera_sigma_roll_arcsec),
            ]);
            Some(CameraSolution { attitude, cov })
        }
        _ => None,
    };
    Ok(Observation {
        time_s: r.time_s,
        frame_id: r.frame,
        tracker,
        tracker_cov: *tracker_cov,
        angles,
        camera,
    })
}

/// The tracker covariance of a scenario's observations (rad^2), from its tracker noise.
pub fn tracker_covariance(scenario: &Scenario) -> Matrix3<f64> {
    let t = scenario.tracker_noise;
    covariance_from_sigmas([t.x, t.y, t.z].map(|s| s / ARCSEC_PER_RAD))
}

/// The calibration observations of a campaign's rows, and the rows left out because their
/// numbers are not an attitude (cannot happen for rows the pipeline wrote).
pub fn observations(
    scenario: &Scenario,
    records: &[FrameRecord],
) -> (Vec<Observation>, Vec<RowRejected>) {
    let tracker_cov = tracker_covariance(scenario);
    let mut kept = Vec::with_capacity(records.len());
    let mut rejected = Vec::new();
    for r in records {
        match observation(r, &tracker_cov) {
            Ok(o) => kept.push(o),
            Err(e) => rejected.push(e),
        }
    }
    (kept, rejected)
}

/// An estimator's input while the rows come: open, or refused at a row (the first invalid
/// observation stops it; the error is reported when the summary is finished).
#[derive(Debug)]
enum Input<T> {
    Open(T),
    Refused(CalibError),
}

impl<T: ObservationSink> Input<T> {
    /// An open input made by `make`, with room for `frames`, when the scenario runs it.
    fn open(runs: bool, frames: usize, make: impl FnOnce() -> T) -> Option<Self> {
        runs.then(|| {
            let mut input = make();
            input.reserve(frames);
            Input::Open(input)
        })
    }

    /// The estimate of an input the scenario runs (`None` when it does not run it): the
    /// result of `estimate` on an open one, the refusal of a refused one.
    fn finish<R>(
        slot: Option<Self>,
        estimate: impl FnOnce(T) -> Result<R, CalibError>,
    ) -> Option<Result<R, CalibError>> {
        slot.map(|input| match input {
            Input::Open(i) => estimate(i),
            Input::Refused(e) => Err(e),
        })
    }

    fn push(slot: &mut Option<Self>, o: &Observation) {
        if let Some(Input::Open(input)) = slot
            && let Err(e) = input.push(o)
        {
            *slot = Some(Input::Refused(e));
        }
    }
}

/// Builds a campaign's [`Summary`] from its rows, one at a time, in frame order: counts,
/// the stars-in-view table, the camera error and the sweep's K are running sums and maxima;
/// the rows themselves are not kept. Each row's calibration [`Observation`] goes straight
/// into the inputs of the scenario's estimators ([`PaperInput`], [`TwoAngleInput`],
/// [`FullModelInput`]), which keep it prepared in their [`Storage`]: in memory, or beyond a
/// byte budget in temporary files, so that the builder's memory is bounded whatever the
/// number of rows.
#[derive(Debug)]
pub struct SummaryBuilder {
    tracker_cov: Matrix3<f64>,
    sweep: bool,
    frames: u64,
    status: BTreeMap<&'static str, u64>,
    by_stars: BTreeMap<u32, StarsInViewRow>,
    with_attitude: u64,
    false_solutions: u64,
    err_sq: f64,
    err_n: u64,
    sweep_k: SweepK,
    paper: Option<Input<PaperInput>>,
    two_angle: Option<Input<TwoAngleInput>>,
    full: Option<Input<FullModelInput>>,
    rejected: u64,
    first_rejected: Option<RowRejected>,
}

impl SummaryBuilder {
    /// A builder for `scenario`'s rows on a gimbal with `mounts`, whose estimators keep their
    /// prepared frames in `storage` ([`Storage::memory`] reserves room for the scenario's
    /// number of frames).
    pub fn new(scenario: &Scenario, mounts: &Mounts, storage: &Storage) -> Self {
        let frames = usize::try_from(scenario.frames.get()).unwrap_or(usize::MAX);
        let runs = |kind: EstimatorKind| scenario.estimators.contains(&kind);
        let paper = Input::open(runs(EstimatorKind::Paper), frames, || {
            PaperInput::new(mounts, storage)
        });
        let two_angle = Input::open(runs(EstimatorKind::TwoAngle), frames, || {
            TwoAngleInput::new(mounts, storage)
        });
        let full = Input::open(runs(EstimatorKind::Full), frames, || {
            FullModelInput::new(mounts, storage)
        });
        Self {
            tracker_cov: tracker_covariance(scenario),
            sweep: matches!(scenario.truth, TruthSpec::PaperSweep { .. }),
            frames: 0,
            status: BTreeMap::new(),
            by_stars: BTreeMap::new(),
            with_attitude: 0,
            false_solutions: 0,
            err_sq: 0.0,
            err_n: 0,
            sweep_k: SweepK {
                paper: (0.0, 0.0),
                exact: (0.0, 0.0),
            },
            paper,
            two_angle,
            full,
            rejected: 0,
            first_rejected: None,
        }
    }

    /// Adds the next row.
    pub fn push(&mut self, r: &FrameRecord) {
        self.frames += 1;
        *self.status.entry(status_name(r.status)).or_insert(0) += 1;
        let row = self
            .by_stars
            .entry(r.stars_in_view)
            .or_insert(StarsInViewRow {
                stars: r.stars_in_view,
                frames: 0,
                solved: 0,
                false_solutions: 0,
            });
        row.frames += 1;
        if r.status.has_attitude() {
            self.with_attitude += 1;
            row.solved += 1;
            if r.is_false_solution() {
                self.false_solutions += 1;
                row.false_solutions += 1;
            } else if let Some(e) = r.camera_boresight_error_arcsec {
                self.err_sq += e * e;
                self.err_n += 1;
            }
        }
        if self.sweep {
            sweep_k_row(&mut self.sweep_k, r);
        }
        match observation(r, &self.tracker_cov) {
            Ok(o) => {
                Input::push(&mut self.paper, &o);
                Input::push(&mut self.two_angle, &o);
                Input::push(&mut self.full, &o);
            }
            Err(e) => {
                self.rejected += 1;
                if self.first_rejected.is_none() {
                    self.first_rejected = Some(e);
                }
            }
        }
    }

    /// Rows pushed so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Runs the estimators on the kept observations and returns the summary.
    pub fn finish(self, scenario: &Scenario) -> Summary {
        let injected = InjectedTruth::for_frame(&scenario.truth, 0, 1);
        let injected_deg = match scenario.truth {
            TruthSpec::Paper { .. } => injected
                .paper
                .map(|p| (p.d_alpha * DEG_PER_RAD, p.d_beta * DEG_PER_RAD)),
            _ => None,
        };
        let k =
            |est: f64, truth: Option<f64>| truth.and_then(|t| (t != 0.0).then(|| (est - t) / t));
        let (mut paper_input, mut two_input, mut full_input) =
            (self.paper, self.two_angle, self.full);
        let mut estimator_errors = Vec::new();
        let mut paper = None;
        let mut two_angle = None;
        let mut full = None;
        for kind in &scenario.estimators {
            match kind {
                EstimatorKind::Paper => {
                    let Some(result) = Input::finish(paper_input.take(), |i| {
                        i.estimate(&PaperParams::default(), PerFrame::CountOnly)
                    }) else {
                        continue;
                    };
                    match result {
                        Ok(e) => {
                            paper = Some(PaperSummary {
                                d_alpha_deg: e.misalignment.d_alpha * DEG_PER_RAD,
                                d_beta_deg: e.misalignment.d_beta * DEG_PER_RAD,
                                k1_signed: k(
                                    e.misalignment.d_alpha * DEG_PER_RAD,
                                    injected_deg.map(|i| i.0),
                                ),
                                k2_signed: k(
                                    e.misalignment.d_beta * DEG_PER_RAD,
                                    injected_deg.map(|i| i.1),
                                ),
                                sigma1_deg: e.sigma_alpha * DEG_PER_RAD,
                                sigma2_deg: e.sigma_beta * DEG_PER_RAD,
                                standard_error1_deg: e.standard_error_alpha * DEG_PER_RAD,
                                standard_error2_deg: e.standard_error_beta * DEG_PER_RAD,
                                kept: e.kept as u64,
                                dropped_first: e.dropped_first as u64,
                                dropped_second: e.dropped_second as u64,
                            })
                        }
                        Err(e) => estimator_errors.push(format!("paper: {e}")),
                    }
                }
                EstimatorKind::TwoAngle => {
                    let Some(result) = Input::finish(two_input.take(), |i| {
                        i.estimate(&TwoAngleParams::default(), PerFrame::CountOnly)
                    }) else {
                        continue;
                    };
                    match result {
                        Ok(e) => {
                            let s = e.sigmas();
                            two_angle = Some(TwoAngleSummary {
                                d_alpha_deg: e.d_alpha * DEG_PER_RAD,
                                d_beta_deg: e.d_beta * DEG_PER_RAD,
                                roll_arcsec: e.roll * ARCSEC_PER_RAD,
                                sigma_arcsec: s.map(|v| v * ARCSEC_PER_RAD),
                                k1_signed: k(e.d_alpha * DEG_PER_RAD, injected_deg.map(|i| i.0)),
                                k2_signed: k(e.d_beta * DEG_PER_RAD, injected_deg.map(|i| i.1)),
                                frames_used: e.frames_used as u64,
                                down_weighted: e.frames_down_weighted as u64,
                            })
                        }
                        Err(e) => estimator_errors.push(format!("two-angle: {e}")),
                    }
                }
                EstimatorKind::Full => {
                    let Some(result) = Input::finish(full_input.take(), |i| {
                        i.fit(&FullModelParams::default(), PerFrame::CountOnly)
                    }) else {
                        continue;
                    };
                    match result {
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
                                down_weighted: f.frames_down_weighted as u64,
                            })
                        }
                        Err(e) => estimator_errors.push(format!("full: {e}")),
                    }
                }
            }
        }
        Summary {
            name: scenario.name.as_str().to_owned(),
            paper_section: scenario.paper_section.clone(),
            frames: self.frames,
            status: self
                .status
                .into_iter()
                .map(|(name, n)| (name.to_owned(), n))
                .collect(),
            with_attitude: self.with_attitude,
            false_solutions: self.false_solutions,
            camera_error_rms_arcsec: (self.err_n > 0)
                .then(|| (self.err_sq / self.err_n as f64).sqrt()),
            stars_in_view: self.by_stars.into_values().collect(),
            injected_deg,
            paper,
            two_angle,
            full,
            sweep_max_abs_k: self.sweep.then_some(self.sweep_k),
            estimator_errors,
            rows_not_observations: self.rejected,
            first_row_not_observation: self.first_rejected.map(|e| e.to_string()),
        }
    }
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

fn sweep_k_row(k: &mut SweepK, r: &FrameRecord) {
    let (Some(ia), Some(ib)) = (r.injected_d_alpha_deg, r.injected_d_beta_deg) else {
        return;
    };
    let rel = |v: Option<f64>, t: f64| v.map(|v| ((v - t) / t).abs()).unwrap_or(0.0);
    k.paper.0 = k.paper.0.max(rel(r.paper_d_alpha_deg, ia));
    k.paper.1 = k.paper.1.max(rel(r.paper_d_beta_deg, ib));
    k.exact.0 = k.exact.0.max(rel(r.exact_d_alpha_deg, ia));
    k.exact.1 = k.exact.1.max(rel(r.exact_d_beta_deg, ib));
}

fn status_name(s: CameraStatus) -> &'static str {
    match s {
        CameraStatus::Known => "known",
        CameraStatus::Solved => "solved",
        CameraStatus::TooFewStars => "too_few_stars",
        CameraStatus::NoMatch => "no_match",
        CameraStatus::Ambiguous => "ambiguous",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::pipeline::Campaign;
    use crate::scenario::FrameCount;

    fn preset(name: &str, frames: u64) -> Scenario {
        let text = crate::preset(name).unwrap();
        let mut s = Scenario::parse(text, name).unwrap();
        s.frames = FrameCount::new(frames).unwrap();
        s
    }

    /// Rows of a known-attitude campaign (no sky needed), with a synthetic identification
    /// outcome: frame i has i % 7 stars, fewer than 3 are not solved, every 11th solved frame
    /// is 100 arcsec off (false); frames 5 and 17 carry a tracker quaternion of zeros and
    /// frame 23 a NaN encoder angle (not observations).
    fn rows(scenario: &Scenario) -> Vec<FrameRecord> {
        let c = Campaign::new(scenario.clone(), None).unwrap();
        let mut scratch = c.scratch().unwrap();
        (0..scenario.frames.get())
            .map(|i| {
                let mut r = c.run_frame(i, &mut scratch);
                r.stars_in_view = (i % 7) as u32;
                if r.stars_in_view < 3 {
                    r.status = CameraStatus::TooFewStars;
                    r.camera_qw = None;
                } else {
                    r.status = CameraStatus::Solved;
                    if i % 11 == 3 {
                        r.camera_boresight_error_arcsec = Some(100.0);
                    }
                }
                if i == 5 || i == 17 {
                    (r.tracker_qw, r.tracker_qx, r.tracker_qy, r.tracker_qz) = (0.0, 0.0, 0.0, 0.0);
                }
                if i == 23 {
                    r.outer_deg = f64::NAN;
                }
                r
            })
            .collect()
    }

    #[test]
    fn the_builder_counts_every_row_and_runs_the_estimators_on_the_valid_ones() {
        let scenario = preset("paper-3.1.1", 250);
        let records = rows(&scenario);
        let mounts = crate::truth::mounts(&scenario.mounts).unwrap();
        let s = Summary::compute(&scenario, &mounts, &records);
        // Counts, recomputed directly from the rows.
        assert_eq!(s.frames, 250);
        assert_eq!(s.status.values().sum::<u64>(), 250);
        let solved = records.iter().filter(|r| r.status.has_attitude()).count() as u64;
        assert_eq!(s.with_attitude, solved);
        let wrong = records.iter().filter(|r| r.is_false_solution()).count() as u64;
        assert!(wrong > 0);
        assert_eq!(s.false_solutions, wrong);
        for row in &s.stars_in_view {
            let n = records
                .iter()
                .filter(|r| r.stars_in_view == row.stars)
                .count() as u64;
            assert_eq!(row.frames, n, "{} stars", row.stars);
        }
        // The three bad rows are counted, the first named, never dropped silently.
        assert_eq!(s.rows_not_observations, 3);
        let first = s.first_row_not_observation.as_deref().unwrap();
        assert!(
            first.starts_with("frame 5: tracker_qw..tracker_qz"),
            "{first}"
        );
        // The estimator saw exactly the other rows: the same estimate as on them directly
        // (bit for bit: the same observations in the same order).
        let tracker_cov = tracker_covariance(&scenario);
        let valid: Vec<Observation> = records
            .iter()
            .filter_map(|r| observation(r, &tracker_cov).ok())
            .collect();
        assert_eq!(valid.len(), 247);
        let direct =
            boresight_calib::paper_estimate(&mounts, &valid, &PaperParams::default()).unwrap();
        let paper = s.paper.unwrap();
        assert_eq!(paper.d_alpha_deg, direct.misalignment.d_alpha * DEG_PER_RAD);
        assert_eq!(paper.d_beta_deg, direct.misalignment.d_beta * DEG_PER_RAD);
        assert_eq!(paper.kept, direct.kept as u64);
    }

    /// The campaign's way (inputs that spill to files, here at their first chunk of 4,096
    /// frames, medians by histogram passes) gives the summary of the in-memory way exactly:
    /// 10,000 rows, the three estimators, and rows that are not observations.
    #[test]
    fn a_builder_that_spills_gives_the_in_memory_summary_exactly() {
        let scenario = preset("paper-3.1.1", 10_000);
        let records = rows(&scenario);
        let mounts = crate::truth::mounts(&scenario.mounts).unwrap();
        let in_memory = Summary::compute(&scenario, &mounts, &records);
        let mut builder = SummaryBuilder::new(&scenario, &mounts, &Storage::spill_above(1, None));
        for r in &records {
            builder.push(r);
        }
        let spilled = builder.finish(&scenario);
        assert_eq!(spilled, in_memory);
        // All three ran: the comparison is not of three empty answers.
        assert!(in_memory.paper.is_some() && in_memory.two_angle.is_some());
        assert!(in_memory.full.is_some(), "{:?}", in_memory.estimator_errors);
    }

    #[test]
    fn the_sweep_k_is_the_largest_over_the_rows() {
        let scenario = preset("paper-3.1.3", 120);
        let c = Campaign::new(scenario.clone(), None).unwrap();
        let mut scratch = c.scratch().unwrap();
        let records: Vec<FrameRecord> = (0..120).map(|i| c.run_frame(i, &mut scratch)).collect();
        let mounts = crate::truth::mounts(&scenario.mounts).unwrap();
        let k = Summary::compute(&scenario, &mounts, &records)
            .sweep_max_abs_k
            .unwrap();
        // Exactly (a maximum of the same numbers): recomputed over the rows directly.
        let largest = |value: fn(&FrameRecord) -> Option<f64>,
                       truth: fn(&FrameRecord) -> Option<f64>| {
            records
                .iter()
                .filter_map(|r| {
                    let t = truth(r)?;
                    Some(((value(r)? - t) / t).abs())
                })
                .fold(0.0, f64::max)
        };
        assert_eq!(
            k.paper.0,
            largest(|r| r.paper_d_alpha_deg, |r| r.injected_d_alpha_deg)
        );
        assert_eq!(
            k.paper.1,
            largest(|r| r.paper_d_beta_deg, |r| r.injected_d_beta_deg)
        );
        assert_eq!(
            k.exact.0,
            largest(|r| r.exact_d_alpha_deg, |r| r.injected_d_alpha_deg)
        );
        assert_eq!(
            k.exact.1,
            largest(|r| r.exact_d_beta_deg, |r| r.injected_d_beta_deg)
        );
        assert!(k.paper.0 > 0.0);
    }
}
