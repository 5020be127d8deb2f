//! [`SummaryBuilder`]: a campaign's summary built from its rows one at a time, the rows'
//! observations streamed into the scenario's estimator inputs.

use std::collections::BTreeMap;

use boresight_calib::{
    CalibError, FullModelInput, FullModelParams, Observation, ObservationSink, PaperInput,
    PaperParams, PerFrame, Storage, TwoAngleInput, TwoAngleParams,
};
use boresight_frames::gimbal::Mounts;
use boresight_frames::{ARCSEC_PER_RAD, DEG_PER_RAD};
use nalgebra::Matrix3;

use super::observation::{RowRejected, observation, tracker_covariance};
use super::{FullSummary, PaperSummary, StarsInViewRow, Summary, SweepK, TwoAngleSummary};
use crate::record::{CameraStatus, FrameRecord};
use crate::scenario::{EstimatorKind, Scenario, TruthSpec};
use crate::truth::InjectedTruth;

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
                                covariance_arcsec2: Some([0, 1, 2].map(|i| {
                                    [0, 1, 2].map(|j| {
                                        e.covariance[(i, j)] * ARCSEC_PER_RAD * ARCSEC_PER_RAD
                                    })
                                })),
                                noise: Some(e.noise.clone()),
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
                                sigma_arcsec: f.chain_sigmas().map(|s| s.map(a)),
                                covariance_arcsec2: f
                                    .chain_covariance()
                                    .map(|c| c.map(|row| row.map(|v| v * a(1.0) * a(1.0)))),
                                noise: Some(f.noise.clone()),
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
