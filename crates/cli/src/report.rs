//! A campaign's outputs besides `frames.csv`: `summary.json`, `summary.ron`, the plots,
//! `report.md`, the line of the summary table printed at the end of a run, and
//! `docs/reproduction.md` (the paper's figures beside ours over all the paper presets).
//!
//! The paper's reported figures are kept once, in [`PAPER`], cited to
//! `shared/paper/METHOD.md` ("The paper's simulations and results").

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;

use boresight_calib::Storage;
use boresight_sim::record::{FALSE_BORESIGHT_ARCSEC, FALSE_ROTATION_ARCSEC, FrameRecord};
use boresight_sim::scenario::{
    AttitudeSchedule, CameraAttitudeSource, EstimatorKind, GimbalNoise, GimbalSchedule, Scenario,
    TruthSpec,
};
use boresight_sim::summary::{Summary, SummaryBuilder};

use crate::atomic;
use crate::plots::{self, PLOT_GUIDE, PlotRows, Plots};

/// The header of the summary table.
pub(crate) fn summary_header() -> String {
    format!(
        "{:<14} {:>8} {:>9} {:>6} {:>24} {:>24} {:>22}",
        "campaign",
        "frames",
        "attitude",
        "false",
        "paper d_alpha/d_beta",
        "two-angle d_a/d_b",
        "paper K1 / K2"
    )
}

fn fmt_pair(v: Option<(f64, f64)>) -> String {
    v.map(|(a, b)| format!("{a:.5} / {b:.5} deg"))
        .unwrap_or_else(|| "-".to_owned())
}

/// What a campaign's outputs need of its rows, gathered one row at a time (in frame order):
/// the summary's running counts and calibration observations ([`SummaryBuilder`]) and the
/// plots' bounded sample ([`PlotRows`]). The rows themselves are not kept.
pub(crate) struct Outputs {
    summary: SummaryBuilder,
    plots: PlotRows,
}

impl Outputs {
    /// For `scenario`'s rows, the estimators' prepared frames in `storage`.
    pub(crate) fn new(scenario: &Scenario, storage: &Storage) -> anyhow::Result<Self> {
        let mounts = boresight_sim::truth::mounts(&scenario.mounts)
            .map_err(|(field, e)| anyhow::anyhow!("{field}: {e}"))?;
        Ok(Self {
            summary: SummaryBuilder::new(scenario, &mounts, storage),
            plots: PlotRows::new(scenario.frames.get()),
        })
    }

    /// Adds the next row.
    pub(crate) fn push(&mut self, r: &FrameRecord) {
        self.summary.push(r);
        self.plots.push(r);
    }

    /// Rows pushed so far.
    pub(crate) fn frames(&self) -> u64 {
        self.summary.frames()
    }

    /// Writes `summary.json`, `summary.ron`, the plots and `report.md` into `dir` and returns
    /// the campaign's line of the summary table.
    pub(crate) fn write(self, dir: &Path, scenario: &Scenario) -> anyhow::Result<String> {
        let summary = self.summary.finish(scenario);
        write_summary_files(dir, scenario, &summary, &self.plots)
    }
}

/// Writes `summary.json`, `summary.ron`, the plots and `report.md` for rows held in memory,
/// and returns its line of the summary table (a finished campaign streams its rows through
/// [`Outputs`] instead; the files are the same).
#[cfg(test)]
pub(crate) fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    records: &[FrameRecord],
) -> anyhow::Result<String> {
    let mut outputs = Outputs::new(scenario, &Storage::memory())?;
    for r in records {
        outputs.push(r);
    }
    outputs.write(dir, scenario)
}

fn write_summary_files(
    dir: &Path,
    scenario: &Scenario,
    summary: &Summary,
    rows: &PlotRows,
) -> anyhow::Result<String> {
    let json = serde_json::to_string_pretty(&summary).context("summary to JSON")?;
    atomic::write(&dir.join("summary.json"), format!("{json}\n").as_bytes())?;
    let ron = ron::ser::to_string_pretty(&summary, ron::ser::PrettyConfig::default())
        .context("summary to RON")?;
    atomic::write(&dir.join("summary.ron"), format!("{ron}\n").as_bytes())?;
    let plots = plots::write_plots(dir, scenario, summary, rows)?;
    for w in &plots.warnings {
        eprintln!("{}: {w}", summary.name);
    }
    if summary.rows_not_observations > 0 {
        eprintln!(
            "{}: warning: {} rows are not calibration observations (first: {}); the estimators ran without them",
            summary.name,
            summary.rows_not_observations,
            summary.first_row_not_observation.as_deref().unwrap_or("-")
        );
    }
    let report = campaign_report(scenario, summary, &plots);
    atomic::write(&dir.join("report.md"), report.as_bytes())?;
    let k = summary
        .paper
        .map(|p| {
            format!(
                "{} / {}",
                p.k1_signed.map_or("-".into(), |k| format!("{k:+.2e}")),
                p.k2_signed.map_or("-".into(), |k| format!("{k:+.2e}"))
            )
        })
        .unwrap_or_else(|| "-".to_owned());
    Ok(format!(
        "{:<14} {:>8} {:>9} {:>6} {:>24} {:>24} {:>22}",
        summary.name,
        summary.frames,
        summary.with_attitude,
        summary.false_solutions,
        fmt_pair(summary.paper.map(|p| (p.d_alpha_deg, p.d_beta_deg))),
        fmt_pair(summary.two_angle.map(|p| (p.d_alpha_deg, p.d_beta_deg))),
        k
    ))
}

/// How long a campaign took: `OUT/<name>/timing.json`, the one output that is not
/// deterministic (it differs from run to run, between `--threads`, shards and resumes, which is
/// why it is not in `summary.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct Timing {
    /// Campaign name.
    pub(crate) campaign: String,
    /// Worker threads of the frames (1 for `merge`, which runs none).
    pub(crate) threads: usize,
    /// Building the sky (catalogue index and identification database), seconds: 0 when an
    /// earlier campaign of the same run built it, absent when none is needed.
    pub(crate) sky_build_s: Option<f64>,
    /// Frames run by this invocation (fewer than the campaign's with `--resume` or `--shard`;
    /// absent for `merge`).
    pub(crate) frames_run: Option<u64>,
    /// Running those frames (writing their blocks included), seconds.
    pub(crate) frames_s: Option<f64>,
    /// `frames_run / frames_s`.
    pub(crate) frames_per_s: Option<f64>,
    /// Concatenating the blocks into `frames.csv`, streaming it through the summary, the
    /// estimators and the plots and writing them, seconds (absent for a shard).
    pub(crate) finalize_s: Option<f64>,
}

impl Timing {
    /// The figures for the end of a summary-table line.
    pub(crate) fn line(&self) -> String {
        let mut parts = Vec::new();
        if let Some(s) = self.sky_build_s.filter(|&s| s > 0.0) {
            parts.push(format!("sky {s:.1} s"));
        }
        if let (Some(n), Some(s)) = (self.frames_run, self.frames_s) {
            let rate = self
                .frames_per_s
                .map_or(String::new(), |r| format!(", {r:.0} frames/s"));
            parts.push(format!("{n} frames in {s:.1} s{rate}"));
        }
        if let Some(s) = self.finalize_s {
            parts.push(format!("finalize {s:.1} s"));
        }
        parts.push(format!("{} threads", self.threads));
        parts.join(", ")
    }
}

/// Writes `timing.json` into a campaign folder (atomically).
pub(crate) fn write_timing(dir: &Path, timing: &Timing) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(timing).context("timing to JSON")?;
    atomic::write(&dir.join("timing.json"), format!("{json}\n").as_bytes())
}

// ----- the paper's figures -----------------------------------------------------------------

/// A number of ours that is put beside one of the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Metric {
    /// Signed K1 of the estimate of `d_alpha`.
    K1,
    /// Signed K2 of the estimate of `d_beta`.
    K2,
    /// Spread of the kept per-frame `d_alpha'`, degrees.
    Sigma1,
    /// Spread of the kept per-frame `d_beta'`, degrees.
    Sigma2,
    /// The estimate of `d_alpha`, degrees.
    MeanAlpha,
    /// The estimate of `d_beta`, degrees.
    MeanBeta,
    /// Frames (pointings) run.
    Pointings,
    /// Frames with 3 or more catalogue stars in view.
    ThreePlus,
    /// Frames with a camera attitude.
    Solved,
    /// Largest per-frame `|K|` over both angles of an offset sweep.
    SweepMaxK,
    /// Nothing of ours compares directly.
    NotComparable,
}

/// One figure the paper reports.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PaperFigure {
    /// What it is, in words.
    pub(crate) quantity: &'static str,
    /// As printed in the paper.
    pub(crate) printed: &'static str,
    /// Its value.
    pub(crate) value: f64,
    /// The number of ours it is compared with.
    pub(crate) metric: Metric,
    /// Ours agrees when within this of `value` (about the precision the paper prints, or the
    /// statistical spread of a noisy campaign where that is larger).
    pub(crate) tolerance: f64,
    /// Why ours differs, when it does (empty: no difference is expected).
    pub(crate) differs_because: &'static str,
}

/// One section of the paper's simulations.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PaperSection {
    /// The section number (`Scenario::paper_section`), or `"abstract"`.
    pub(crate) section: &'static str,
    /// Our preset that reproduces it.
    pub(crate) campaign: &'static str,
    /// The paper's scenario, in words.
    pub(crate) scenario: &'static str,
    /// The paper's figure of per-frame estimates, if any.
    pub(crate) figure: &'static str,
    /// What it reports.
    pub(crate) figures: &'static [PaperFigure],
    /// Always worth saying about the section.
    pub(crate) note: &'static str,
}

const fn fig(
    quantity: &'static str,
    printed: &'static str,
    value: f64,
    metric: Metric,
    tolerance: f64,
    differs_because: &'static str,
) -> PaperFigure {
    PaperFigure {
        quantity,
        printed,
        value,
        metric,
        tolerance,
        differs_because,
    }
}

/// A claim of "K = 0" or "sigma = 0" agrees within this: the paper prints no digits, and a
/// noise-free campaign is exact to rounding.
const ZERO_TOL: f64 = 1e-4;

const WHY_NOISE_MEAN: &str = "The paper's noise 0.1 deg x U(0,1) has mean 0.05 deg and the \
encoders do not see it, so every frame carries +0.05 deg on average and no average removes it: \
we expect injected + 0.05. The paper's figure is what a zero-mean noise would give.";

const WHY_REAL_SKY: &str = "The real sky: at a 5 deg field and V <= 6.5 the bundled catalogue \
puts 3 or more stars in far more pointings than the paper's 144 of about 2000.";

const WHY_SOLVED: &str = "We solve (nearly) every frame that has 3+ stars; the paper's \
identification often failed with exactly 3 stars, and it had far fewer such frames (see the row \
above).";

const WHY_RANDOM_K: &str = "With gimbal noise, K is one random draw: its 1-sigma is the \
standard error of the mean over the injected value (see the estimates table); another seed \
gives another K. Our figure agrees when it is within 2 of those sigmas of the paper's.";

const WHY_SIGMA: &str = "For a noise a x U(-1,1) the per-frame spread is a/sqrt(3): 0.289 deg \
for the outer 0.5 deg and 0.144 deg for the inner 0.25 deg. The paper's 0.1475 and 0.0962 fit \
neither that nor a x (U - 1/2) (0.144, 0.072): its 'rand' form is not stated exactly.";

/// The paper's reported results (METHOD.md, "The paper's simulations and results"), by
/// section.
pub(crate) const PAPER: &[PaperSection] = &[
    PaperSection {
        section: "3.1.1",
        campaign: "paper-3.1.1",
        scenario: "gimbal scans the full sky, satellite attitude fixed, camera attitude known, no noise; injected 0.75, 1.0 deg",
        figure: "figure 2",
        figures: &[
            fig("K1", "0", 0.0, Metric::K1, ZERO_TOL, ""),
            fig("K2", "0", 0.0, Metric::K2, ZERO_TOL, ""),
            fig("sigma1 (deg)", "0", 0.0, Metric::Sigma1, ZERO_TOL, ""),
            fig("sigma2 (deg)", "0", 0.0, Metric::Sigma2, ZERO_TOL, ""),
        ],
        note: "The paper's T is constant in the camera frame, so a moving gimbal does not \
               disturb it; an encoder zero offset (the physical error) would.",
    },
    PaperSection {
        section: "3.1.2",
        campaign: "paper-3.1.2",
        scenario: "satellite attitude scans the full sky, gimbal at zero, camera attitude known, no noise; injected 0.667, 0.333 deg",
        figure: "figure 3",
        figures: &[
            fig("K1", "about 0", 0.0, Metric::K1, ZERO_TOL, ""),
            fig("K2", "about 0", 0.0, Metric::K2, ZERO_TOL, ""),
        ],
        note: "",
    },
    PaperSection {
        section: "3.1.3",
        campaign: "paper-3.1.3",
        scenario: "sweep of injected offsets at one attitude (pitch 30, yaw 30, roll 60 deg), gimbal at zero, no noise",
        figure: "figure 4",
        figures: &[fig(
            "largest per-frame abs(K) over the sweep (ours: paper's extraction; atan2)",
            "about 0",
            0.0,
            Metric::SweepMaxK,
            ZERO_TOL,
            "arccos T(1,1) is ill-conditioned near cos = 1: its rounding error grows as the offset shrinks.",
        )],
        note: "The paper does not give the sweep's range; the preset sweeps 0.1 to 3 deg on both angles.",
    },
    PaperSection {
        section: "3.2",
        campaign: "paper-3.2",
        scenario: "as 3.1.2 with high-frequency noise 0.1 deg x U(0,1) on each gimbal angle; injected 0.80, 1.05 deg",
        figure: "figure 5",
        figures: &[
            fig(
                "mean d_alpha (deg)",
                "0.80",
                0.80,
                Metric::MeanAlpha,
                0.005,
                WHY_NOISE_MEAN,
            ),
            fig(
                "mean d_beta (deg)",
                "1.05",
                1.05,
                Metric::MeanBeta,
                0.005,
                WHY_NOISE_MEAN,
            ),
        ],
        note: "",
    },
    PaperSection {
        section: "3.3.1",
        campaign: "paper-3.3.1",
        scenario: "star images and lost-in-space identification over a full-sky scan, 5 deg field, V <= 6.5, no noise; injected 1.5, 1.0 deg",
        figure: "figure 6",
        figures: &[
            fig(
                "pointings",
                "about 2000",
                2000.0,
                Metric::Pointings,
                200.0,
                "",
            ),
            fig(
                "pointings with 3+ stars",
                "144",
                144.0,
                Metric::ThreePlus,
                15.0,
                WHY_REAL_SKY,
            ),
            fig(
                "pointings solved",
                "144",
                144.0,
                Metric::Solved,
                15.0,
                WHY_SOLVED,
            ),
            fig(
                "K1 (after the two filters)",
                "0.002",
                0.002,
                Metric::K1,
                0.0005,
                "Noise-free, our pipeline recovers the offset to rounding; the paper's 0.002 is a residual it does not explain (its identification or image processing).",
            ),
            fig("K2", "0", 0.0, Metric::K2, ZERO_TOL, ""),
            fig("sigma1 (deg)", "0", 0.0, Metric::Sigma1, ZERO_TOL, ""),
            fig("sigma2 (deg)", "0", 0.0, Metric::Sigma2, ZERO_TOL, ""),
        ],
        note: "With exactly 3 stars the paper's identification often failed; its fix is the \
               3 deg threshold, not a better identification.",
    },
    PaperSection {
        section: "3.3.2",
        campaign: "paper-3.3.2",
        scenario: "as 3.3.1 plus gimbal noise +-0.5 deg x rand (outer), +-0.25 deg x rand (inner); injected 1.750, 1.125 deg",
        figure: "figure 7",
        figures: &[
            fig(
                "K1 (signed)",
                "-0.0089",
                -0.0089,
                Metric::K1,
                0.0,
                WHY_RANDOM_K,
            ),
            fig(
                "K2 (signed)",
                "0.0068",
                0.0068,
                Metric::K2,
                0.0,
                WHY_RANDOM_K,
            ),
            fig(
                "sigma1 (deg)",
                "0.1475",
                0.1475,
                Metric::Sigma1,
                0.005,
                WHY_SIGMA,
            ),
            fig(
                "sigma2 (deg)",
                "0.0962",
                0.0962,
                Metric::Sigma2,
                0.005,
                WHY_SIGMA,
            ),
        ],
        note: "The preset reads '+-a x rand' as a x U(-1,1) (zero mean).",
    },
    PaperSection {
        section: "abstract",
        campaign: "beyond",
        scenario: "the two-tracker method overall",
        figure: "",
        figures: &[fig(
            "accuracy (arcsec), K",
            "within 25 arcsec, K < 0.01",
            25.0,
            Metric::NotComparable,
            0.0,
            "The paper gives no scenario for this claim. Our `beyond` campaign (full chain model, realistic noise) is the nearest test: read its report.",
        )],
        note: "",
    },
];

/// The paper's section with this number, if it is in [`PAPER`].
pub(crate) fn paper_section(section: &str) -> Option<&'static PaperSection> {
    PAPER.iter().find(|s| s.section == section)
}

/// Ours for a metric: (the campaign's or paper estimator's value, the two-angle / exact one).
fn ours(metric: Metric, s: &Summary) -> (Option<f64>, Option<f64>) {
    let p = s.paper.as_ref();
    let t = s.two_angle.as_ref();
    match metric {
        Metric::K1 => (p.and_then(|p| p.k1_signed), t.and_then(|t| t.k1_signed)),
        Metric::K2 => (p.and_then(|p| p.k2_signed), t.and_then(|t| t.k2_signed)),
        Metric::Sigma1 => (p.map(|p| p.sigma1_deg), None),
        Metric::Sigma2 => (p.map(|p| p.sigma2_deg), None),
        Metric::MeanAlpha => (p.map(|p| p.d_alpha_deg), t.map(|t| t.d_alpha_deg)),
        Metric::MeanBeta => (p.map(|p| p.d_beta_deg), t.map(|t| t.d_beta_deg)),
        Metric::Pointings => (Some(s.frames as f64), None),
        Metric::ThreePlus => (Some(three_plus(s) as f64), None),
        Metric::Solved => (Some(s.with_attitude as f64), None),
        Metric::SweepMaxK => (
            s.sweep_max_abs_k.map(|k| k.paper.0.max(k.paper.1)),
            s.sweep_max_abs_k.map(|k| k.exact.0.max(k.exact.1)),
        ),
        Metric::NotComparable => (None, None),
    }
}

/// The tolerance a figure is judged with: for a signed K of a noisy campaign, twice its
/// standard error.
fn tolerance(f: &PaperFigure, s: &Summary) -> f64 {
    let se = |i: usize| {
        let p = s.paper.as_ref()?;
        let (se, truth) = match i {
            0 => (p.standard_error1_deg, s.injected_deg?.0),
            _ => (p.standard_error2_deg, s.injected_deg?.1),
        };
        (truth != 0.0).then(|| 2.0 * se / truth.abs())
    };
    let statistical = match f.metric {
        Metric::K1 => se(0),
        Metric::K2 => se(1),
        _ => None,
    };
    f.tolerance.max(statistical.unwrap_or(0.0))
}

fn three_plus(s: &Summary) -> u64 {
    s.stars_in_view
        .iter()
        .filter(|r| r.stars >= 3)
        .map(|r| r.frames)
        .sum()
}

fn fmt_metric(metric: Metric, v: Option<f64>) -> String {
    match v {
        None => "-".to_owned(),
        Some(v) => match metric {
            Metric::Pointings | Metric::ThreePlus | Metric::Solved => format!("{v:.0}"),
            Metric::K1 | Metric::K2 => fmt_k(v),
            Metric::SweepMaxK => format!("{v:.1e}"),
            _ => format!("{v:.5}"),
        },
    }
}

fn fmt_k(v: f64) -> String {
    if v == 0.0 {
        "0".to_owned()
    } else if v.abs() >= 1e-3 {
        format!("{v:+.4}")
    } else {
        format!("{v:+.1e}")
    }
}

fn fmt_tol(tol: f64) -> String {
    if tol >= 1.0 {
        format!("{tol:.0}")
    } else {
        format!("{tol:.1e}")
    }
}

/// One row of a comparison table: `| quantity | paper | ours | ours two-angle | agrees | why |`.
fn comparison_row(f: &PaperFigure, s: &Summary) -> String {
    let (a, b) = ours(f.metric, s);
    let tol = tolerance(f, s);
    let (agrees, why) = match (f.metric, a) {
        (Metric::NotComparable, _) => ("-".to_owned(), f.differs_because.to_owned()),
        (_, None) => ("not run".to_owned(), String::new()),
        (_, Some(v)) if (v - f.value).abs() <= tol => {
            (format!("yes (within {})", fmt_tol(tol)), String::new())
        }
        (_, Some(_)) => (
            format!("no (tolerance {})", fmt_tol(tol)),
            if f.differs_because.is_empty() {
                "Unexpected: no difference was expected here; investigate.".to_owned()
            } else {
                f.differs_because.to_owned()
            },
        ),
    };
    format!(
        "| {} | {} | {} | {} | {} | {} |",
        f.quantity,
        f.printed,
        fmt_metric(f.metric, a),
        fmt_metric(f.metric, b),
        agrees,
        why
    )
}

const COMPARISON_HEADER: &str = "| quantity | paper | ours (paper's estimator, or the campaign) | ours (two-angle atan2 estimator, or exact extraction) | agrees | why they differ |\n|---|---|---|---|---|---|\n";

// ----- report.md ---------------------------------------------------------------------------

fn describe_attitude(a: &AttitudeSchedule) -> String {
    match a {
        AttitudeSchedule::Fixed {
            yaw_deg,
            pitch_deg,
            roll_deg,
        } => format!(
            "fixed: yaw {} deg, pitch {} deg, roll {} deg (A0 = Rz(roll) Ry(pitch) Rx(yaw))",
            yaw_deg.get(),
            pitch_deg.get(),
            roll_deg.get()
        ),
        AttitudeSchedule::SkyScan { roll_deg } => format!(
            "full-sky scan: the tracker boresight visits a Fibonacci lattice, one point per frame, roll {} deg",
            roll_deg.get()
        ),
        AttitudeSchedule::Random => "uniformly random attitudes, one per frame".to_owned(),
    }
}

fn describe_gimbal(g: &GimbalSchedule) -> String {
    match g {
        GimbalSchedule::Fixed {
            outer_deg,
            inner_deg,
        } => format!(
            "fixed at outer {} deg, inner {} deg",
            outer_deg.get(),
            inner_deg.get()
        ),
        GimbalSchedule::Raster {
            outer_deg,
            outer_steps,
            inner_deg,
            inner_steps,
        } => format!(
            "raster: outer {} to {} deg in {} steps, inner {} to {} deg in {} steps",
            outer_deg.min,
            outer_deg.max,
            outer_steps.get(),
            inner_deg.min,
            inner_deg.max,
            inner_steps.get()
        ),
        GimbalSchedule::SkyScan => {
            "full-sky scan: the camera boresight visits a Fibonacci lattice around the gimbal base"
                .to_owned()
        }
        GimbalSchedule::Random {
            outer_deg,
            inner_deg,
        } => format!(
            "uniformly random: outer {} to {} deg, inner {} to {} deg",
            outer_deg.min, outer_deg.max, inner_deg.min, inner_deg.max
        ),
    }
}

fn describe_noise(n: &GimbalNoise) -> String {
    match n {
        GimbalNoise::None => "none".to_owned(),
        GimbalNoise::Uniform {
            outer_deg,
            inner_deg,
        } => format!(
            "unseen by the encoders: outer {} deg x U(0,1), inner {} deg x U(0,1) (means {:.3} and {:.3} deg: not removable by averaging)",
            outer_deg.get(),
            inner_deg.get(),
            0.5 * outer_deg.get(),
            0.5 * inner_deg.get(),
        ),
        GimbalNoise::Symmetric {
            outer_deg,
            inner_deg,
        } => format!(
            "unseen by the encoders: outer {} deg x U(-1,1), inner {} deg x U(-1,1) (zero mean)",
            outer_deg.get(),
            inner_deg.get()
        ),
        GimbalNoise::Gaussian {
            outer_arcsec,
            inner_arcsec,
        } => format!(
            "unseen by the encoders: Gaussian, 1-sigma outer {} arcsec, inner {} arcsec",
            outer_arcsec.get(),
            inner_arcsec.get()
        ),
    }
}

fn describe_truth(t: &TruthSpec) -> String {
    match t {
        TruthSpec::Paper {
            d_alpha_deg,
            d_beta_deg,
        } => format!(
            "the paper's constant T = R_in(d_beta) R_out(d_alpha) in the camera frame: d_alpha = {} deg, d_beta = {} deg",
            d_alpha_deg.get(),
            d_beta_deg.get()
        ),
        TruthSpec::PaperSweep {
            d_alpha_deg,
            d_beta_deg,
        } => format!(
            "the paper's T with offsets swept evenly over the frames: d_alpha {} to {} deg, d_beta {} to {} deg",
            d_alpha_deg.min, d_alpha_deg.max, d_beta_deg.min, d_beta_deg.max
        ),
        TruthSpec::Chain {
            base_arcsec,
            nonorthogonality_arcsec,
            mounting_arcsec,
            encoder_offsets_arcsec,
        } => format!(
            "the physical chain: base misalignment {base_arcsec:?} arcsec, inner-axis non-orthogonality {nonorthogonality_arcsec} arcsec, camera mounting {mounting_arcsec:?} arcsec, encoder offsets (outer, inner) {encoder_offsets_arcsec:?} arcsec"
        ),
    }
}

fn describe_source(c: &CameraAttitudeSource) -> String {
    match c {
        CameraAttitudeSource::Known { noise_arcsec: n } => format!(
            "assumed known each frame (no star identification), error 1-sigma ({}, {}, {}) arcsec",
            n.x, n.y, n.z
        ),
        CameraAttitudeSource::LostInSpace => {
            "star identification lost in space on each frame's centroids".to_owned()
        }
        CameraAttitudeSource::PriorCone { radius_deg } => format!(
            "star identification within a {} deg cone around the predicted attitude",
            radius_deg.get()
        ),
    }
}

fn estimator_name(e: &EstimatorKind) -> &'static str {
    match e {
        EstimatorKind::Paper => "the paper's (arccos/arcsin per frame, two filters, mean)",
        EstimatorKind::TwoAngle => "two-angle (atan2, weighted, robust, with roll)",
        EstimatorKind::Full => "full physical model",
    }
}

fn pct(n: u64, of: u64) -> String {
    if of == 0 {
        "-".to_owned()
    } else {
        format!("{:.1} %", 100.0 * n as f64 / of as f64)
    }
}

/// The text of `report.md`.
pub(crate) fn campaign_report(scenario: &Scenario, s: &Summary, plots: &Plots) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# Campaign `{}`\n", s.name);
    if !scenario.description.is_empty() {
        let _ = writeln!(o, "{}\n", scenario.description);
    }
    if let Some(sec) = &s.paper_section {
        let _ = writeln!(
            o,
            "Reproduces section {sec} of Gao et al. 2019 (`shared/paper/METHOD.md`).\n"
        );
    }
    let _ = writeln!(o, "## What was run\n");
    let c = &scenario.camera;
    let t = &scenario.tracker_noise;
    let lines = [
        format!(
            "Frames: {}, seed {}, one frame every {} s.",
            scenario.frames.get(),
            scenario.seed,
            scenario.frame_interval_s.get()
        ),
        format!(
            "Satellite attitude: {}.",
            describe_attitude(&scenario.attitude)
        ),
        format!("Gimbal: {}.", describe_gimbal(&scenario.gimbal)),
        format!("Gimbal noise: {}.", describe_noise(&scenario.gimbal_noise)),
        format!(
            "Star tracker error, 1-sigma (x, y, roll): ({}, {}, {}) arcsec.",
            t.x, t.y, t.z
        ),
        format!(
            "Camera: {} deg field, {} x {} px, stars to V {}, centroid noise {} px, magnitude noise {}, {} % of stars dropped, {} false stars per frame.",
            c.fov_deg.get(),
            c.width_px.get(),
            c.height_px.get(),
            c.mag_limit,
            c.centroid_sigma_px.get(),
            c.mag_sigma.get(),
            100.0 * c.drop_fraction.get(),
            c.false_stars_per_frame.get()
        ),
        format!(
            "Injected misalignment: {}.",
            describe_truth(&scenario.truth)
        ),
        format!(
            "Camera attitude: {}.",
            describe_source(&scenario.camera_attitude)
        ),
        format!(
            "Estimators: {}.",
            if scenario.estimators.is_empty() {
                "none (per-frame extraction only)".to_owned()
            } else {
                scenario
                    .estimators
                    .iter()
                    .map(estimator_name)
                    .collect::<Vec<_>>()
                    .join("; ")
            }
        ),
    ];
    for l in lines {
        let _ = writeln!(o, "- {l}");
    }

    let _ = writeln!(o, "\n## Camera attitude and identification\n");
    let _ = writeln!(o, "| outcome | frames | share |\n|---|---:|---:|");
    for (name, n) in &s.status {
        let _ = writeln!(
            o,
            "| {} | {n} | {} |",
            name.replace('_', " "),
            pct(*n, s.frames)
        );
    }
    let _ = writeln!(
        o,
        "\n- Frames with a camera attitude: {} of {} ({}).",
        s.with_attitude,
        s.frames,
        pct(s.with_attitude, s.frames)
    );
    let _ = writeln!(
        o,
        "- False solutions (boresight more than {FALSE_BORESIGHT_ARCSEC} arcsec or rotation more than {FALSE_ROTATION_ARCSEC} arcsec from the truth): {}.",
        s.false_solutions
    );
    if let Some(e) = s.camera_error_rms_arcsec {
        let _ = writeln!(
            o,
            "- RMS error of the other camera attitudes: {e:.3} arcsec."
        );
    }
    let identifies = !matches!(scenario.camera_attitude, CameraAttitudeSource::Known { .. })
        || s.status.keys().any(|k| k != "known");
    if identifies {
        let _ = writeln!(
            o,
            "- Frames with 3 or more catalogue stars in view: {} ({}).\n",
            three_plus(s),
            pct(three_plus(s), s.frames)
        );
        let _ = writeln!(
            o,
            "| stars in view | frames | solved | false | solved share |\n|---:|---:|---:|---:|---:|"
        );
        for r in &s.stars_in_view {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} |",
                r.stars,
                r.frames,
                r.solved,
                r.false_solutions,
                pct(r.solved, r.frames)
            );
        }
    }

    let _ = writeln!(o, "\n## Estimates against the injected truth\n");
    if scenario.estimators.is_empty() {
        let _ = writeln!(o, "No estimator was run: per-frame extraction only.");
    } else {
        estimates_table(&mut o, s);
    }
    if let Some(k) = &s.sweep_max_abs_k {
        let _ = writeln!(o, "\n### Offset sweep\n");
        let _ = writeln!(
            o,
            "Largest per-frame |K| over the sweep:\n\n| extraction | max abs K1 | max abs K2 |\n|---|---|---|\n| paper (arccos T(1,1), arcsin T(3,2)) | {:.2e} | {:.2e} |\n| exact (atan2) | {:.2e} | {:.2e} |",
            k.paper.0, k.paper.1, k.exact.0, k.exact.1
        );
    }

    if let Some(sec) = s.paper_section.as_deref() {
        let _ = writeln!(o, "\n## The paper's figures beside ours\n");
        match paper_section(sec) {
            Some(p) => {
                let _ = writeln!(
                    o,
                    "Section {} ({}): {}.\n",
                    p.section,
                    if p.figure.is_empty() {
                        "no figure"
                    } else {
                        p.figure
                    },
                    p.scenario
                );
                o.push_str(COMPARISON_HEADER);
                for f in p.figures {
                    let _ = writeln!(o, "{}", comparison_row(f, s));
                }
                if !p.note.is_empty() {
                    let _ = writeln!(o, "\n{}", squash(p.note));
                }
            }
            None => {
                let _ = writeln!(o, "The paper's table has no section {sec}.");
            }
        }
    }

    let _ = writeln!(o, "\n## Plots\n");
    for p in &plots.files {
        let files = [(p.svg, "svg"), (p.png, "png")]
            .iter()
            .filter(|(w, _)| *w)
            .map(|(_, ext)| format!("[{ext}]({}.{ext})", p.stem))
            .collect::<Vec<_>>();
        let files = if files.is_empty() {
            "not written".to_owned()
        } else {
            files.join(", ")
        };
        let _ = writeln!(o, "- **{}** ({files}): {}", p.title, squash(p.how_to_read));
    }
    if plots.files.iter().all(|p| p.stem != "identification") {
        let _ = writeln!(
            o,
            "- No identification plot: the camera attitude was assumed known on every frame."
        );
    }
    for w in &plots.warnings {
        let _ = writeln!(o, "- {w}");
    }
    o
}

/// The estimates table of `report.md`.
fn estimates_table(o: &mut String, s: &Summary) {
    let _ = writeln!(
        o,
        "Uncertainties are 1-sigma: for the paper's estimator the standard error of the mean, for the two-angle estimator its formal sigma.\n"
    );
    let _ = writeln!(
        o,
        "| | d_alpha (deg) | d_beta (deg) | roll (arcsec) | K1 (signed) | K2 (signed) | frames used |\n|---|---|---|---|---|---|---|"
    );
    if let Some((a, b)) = s.injected_deg {
        let _ = writeln!(o, "| injected | {a:.6} | {b:.6} | - | | | |");
    }
    if let Some(p) = &s.paper {
        let _ = writeln!(
            o,
            "| paper's estimator | {:.6} ± {:.1e} | {:.6} ± {:.1e} | - | {} | {} | {} kept ({} dropped by the 3 deg filter, {} by the second) |",
            p.d_alpha_deg,
            p.standard_error1_deg,
            p.d_beta_deg,
            p.standard_error2_deg,
            p.k1_signed.map_or("-".into(), fmt_k),
            p.k2_signed.map_or("-".into(), fmt_k),
            p.kept,
            p.dropped_first,
            p.dropped_second
        );
    }
    if let Some(t) = &s.two_angle {
        let _ = writeln!(
            o,
            "| two-angle estimator | {:.6} ± {:.1e} | {:.6} ± {:.1e} | {:.2} ± {:.2} | {} | {} | {} ({} down-weighted) |",
            t.d_alpha_deg,
            t.sigma_arcsec[0] / 3600.0,
            t.d_beta_deg,
            t.sigma_arcsec[1] / 3600.0,
            t.roll_arcsec,
            t.sigma_arcsec[2],
            t.k1_signed.map_or("-".into(), fmt_k),
            t.k2_signed.map_or("-".into(), fmt_k),
            t.frames_used,
            t.down_weighted
        );
    }
    if let Some(p) = &s.paper {
        let _ = writeln!(
            o,
            "\nSpread of the kept per-frame values (the paper's sigma1, sigma2): {:.6} deg, {:.6} deg.",
            p.sigma1_deg, p.sigma2_deg
        );
    }
    if s.paper.is_none() && s.two_angle.is_none() {
        let _ = writeln!(o, "\nNo estimator ran to completion.");
    }
    for e in &s.estimator_errors {
        let _ = writeln!(o, "\n- Estimator failed: {e}");
    }
    if s.rows_not_observations > 0 {
        let _ = writeln!(
            o,
            "\n- {} rows of `frames.csv` are not calibration observations (their numbers are \
             not an attitude or an angle) and the estimators ran without them; first: {}.",
            s.rows_not_observations,
            s.first_row_not_observation.as_deref().unwrap_or("-")
        );
    }
}

/// Collapses the runs of spaces a `\`-continued string literal leaves.
fn squash(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

// ----- docs/reproduction.md ----------------------------------------------------------------

/// Rewrites `doc` (docs/reproduction.md) from the `summary.json` in each campaign folder:
/// every section of [`PAPER`], the paper's figures beside ours.
pub(crate) fn write_reproduction(doc: &Path, campaign_dirs: &[PathBuf]) -> anyhow::Result<()> {
    let mut summaries = Vec::new();
    for dir in campaign_dirs {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let s: Summary =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        summaries.push(s);
    }
    atomic::write(doc, reproduction_text(&summaries).as_bytes())
}

/// The text of `docs/reproduction.md`.
pub(crate) fn reproduction_text(summaries: &[Summary]) -> String {
    let mut o = String::new();
    o.push_str(
        "# Reproducing the paper's simulations\n\n\
         Generated by `boresight campaign` (run with no arguments, it runs every preset and \
         rewrites this file from their summaries); do not edit by hand. The paper's figures \
         are those of `shared/paper/METHOD.md` (\"The paper's simulations and results\"), kept \
         in `crates/cli/src/report.rs` (`PAPER`). Each campaign's full report, plots and per-frame \
         data are in `target/campaign/<campaign>/` (`report.md`, `*.svg`, `*.png`, \
         `frames.csv`).\n\n\
         \"Ours\" is the paper's own estimator (arccos/arcsin per frame, 3 deg filter, second \
         filter, mean) run on our simulation, and beside it our two-angle estimator (atan2, \
         weighted, robust); for counts, the campaign's. A figure agrees when within the \
         tolerance shown (about the precision the paper prints, or two standard errors for a \
         noisy campaign).\n\n",
    );
    let _ = writeln!(
        o,
        "| section | campaign (frames) | quantity | paper | ours | ours, two-angle / exact | agrees | why they differ |\n|---|---|---|---|---|---|---|---|"
    );
    for p in PAPER {
        let s = summaries
            .iter()
            .find(|s| s.paper_section.as_deref() == Some(p.section) || s.name == p.campaign);
        for f in p.figures {
            match s {
                Some(s) => {
                    // Reuse the per-campaign row, prefixed with the section and campaign.
                    let row = comparison_row(f, s);
                    let _ = writeln!(o, "| {} | `{}` ({}) {}", p.section, s.name, s.frames, row);
                }
                None => {
                    let _ = writeln!(
                        o,
                        "| {} | `{}` (not run) | {} | {} | - | - | not run | |",
                        p.section, p.campaign, f.quantity, f.printed
                    );
                }
            }
        }
    }
    o.push_str("\n## Notes by section\n\n");
    for p in PAPER {
        let _ = writeln!(
            o,
            "- **{}**{}: {}.{}",
            p.section,
            if p.figure.is_empty() {
                String::new()
            } else {
                format!(" ({})", p.figure)
            },
            p.scenario,
            if p.note.is_empty() {
                String::new()
            } else {
                format!(" {}", squash(p.note))
            }
        );
    }
    o.push_str("\n## How to read the plots\n\n");
    for (stem, title, how) in PLOT_GUIDE {
        let _ = writeln!(
            o,
            "- `{stem}.svg` / `{stem}.png` ({title}): {}",
            squash(how)
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    use boresight_sim::pipeline::Campaign;
    use boresight_sim::record::CameraStatus;

    use boresight_sim::scenario::FrameCount;

    fn preset(name: &str, frames: u64) -> Scenario {
        let (_, text) = boresight_sim::PRESETS
            .iter()
            .find(|(file, _)| *file == format!("{name}.ron"))
            .unwrap();
        let mut s = Scenario::parse(text, name).unwrap();
        s.frames = FrameCount::new(frames).unwrap();
        s
    }

    fn run(scenario: &Scenario) -> Vec<FrameRecord> {
        // Known camera attitudes: no sky needed.
        let c = Campaign::new(scenario.clone(), None).unwrap();
        let mut scratch = c.scratch().unwrap();
        (0..scenario.frames.get())
            .map(|i| c.run_frame(i, &mut scratch))
            .collect()
    }

    fn temp_dir(tag: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("boresight-report-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// The SVG parses as XML, is an `<svg>` of the expected size, and its text holds `labels`.
    #[track_caller]
    fn check_svg(path: &Path, size: (u32, u32), labels: &[&str]) {
        let text = std::fs::read_to_string(path).unwrap();
        let doc = roxmltree::Document::parse(&text)
            .unwrap_or_else(|e| panic!("{}: not XML: {e}", path.display()));
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg", "{}", path.display());
        assert_eq!(root.attribute("width"), Some(size.0.to_string().as_str()));
        assert_eq!(root.attribute("height"), Some(size.1.to_string().as_str()));
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .collect();
        for label in labels {
            assert!(
                texts.iter().any(|t| t.contains(label)),
                "{}: no text {label:?} among {texts:?}",
                path.display()
            );
        }
    }

    /// The PNG decodes to an image of the expected size that is not one flat colour.
    #[track_caller]
    fn check_png(path: &Path, size: (u32, u32)) {
        let img = image::open(path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .to_rgb8();
        assert_eq!(img.dimensions(), size, "{}", path.display());
        // Drawn: more than the white background (axes, text, points).
        let non_white = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
        assert!(
            non_white > 1000,
            "{}: only {non_white} drawn pixels",
            path.display()
        );
    }

    #[test]
    fn noise_free_campaign_writes_report_and_plots() {
        let scenario = preset("paper-3.1.1", 300);
        let records = run(&scenario);
        let dir = temp_dir("311");
        let line = write_outputs(&dir, &scenario, &records).unwrap();
        assert!(line.starts_with("paper-3.1.1"), "{line}");
        let summary: Summary =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary.frames, 300);
        let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(report.contains("Reproduces section 3.1.1"), "{report}");
        assert!(report.contains("gimbal scans the full sky"), "{report}");
        // The paper's K1 = 0 beside ours, and ours agrees: noise-free, the paper's estimator is
        // exact to rounding (ZERO_TOL = 1e-4 is far above it).
        let k1 = report
            .lines()
            .find(|l| l.starts_with("| K1 | 0 |"))
            .unwrap_or_else(|| panic!("no K1 row in\n{report}"));
        assert!(k1.contains("| yes"), "{k1}");
        assert!(
            report.contains("| injected | 0.750000 | 1.000000 |"),
            "{report}"
        );
        if plots::font().is_some() {
            check_svg(
                &dir.join("estimates.svg"),
                (1200, 1000),
                &["frame number", "Δα (deg)", "Δβ (deg)", "injected Δα"],
            );
            check_png(&dir.join("estimates.png"), (1200, 1000));
            check_svg(
                &dir.join("sky.svg"),
                (1300, 760),
                &[
                    "declination (deg)",
                    "right ascension",
                    "known (assumed): 300",
                ],
            );
            check_png(&dir.join("sky.png"), (1300, 760));
            assert!(
                report.contains("[svg](estimates.svg), [png](estimates.png)"),
                "{report}"
            );
            // Known camera attitudes: no identification plot, and the report says why.
            assert!(!dir.join("identification.svg").exists());
            assert!(report.contains("No identification plot"), "{report}");
        } else {
            assert!(report.contains("no font found"), "{report}");
        }
        // Atomic writes leave no temporary files behind.
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.starts_with('.'), "left over: {name}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn identification_outcomes_are_plotted_and_tabled() {
        let scenario = preset("paper-3.1.1", 300);
        // A synthetic identification outcome on real frames: frame i has i % 9 stars, fewer
        // than 3 cannot be solved, and every 10th frame's boresight is 100 arcsec off (false).
        let records: Vec<FrameRecord> = run(&scenario)
            .into_iter()
            .map(|mut r| {
                r.stars_in_view = (r.frame % 9) as u32;
                if r.stars_in_view < 3 {
                    r.status = CameraStatus::TooFewStars;
                    r.camera_qw = None;
                } else {
                    r.status = CameraStatus::Solved;
                    if r.frame % 10 == 3 {
                        r.camera_boresight_error_arcsec = Some(100.0);
                    }
                }
                r
            })
            .collect();
        let dir = temp_dir("id");
        write_outputs(&dir, &scenario, &records).unwrap();
        let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
        // 300 frames, stars = i % 9: 0, 1 and 2 stars on 34 frames each (300 = 33 x 9 + 3).
        assert!(report.contains("| too few stars | 102 |"), "{report}");
        assert!(
            report.contains("3 or more catalogue stars in view: 198"),
            "{report}"
        );
        if plots::font().is_some() {
            check_svg(
                &dir.join("identification.svg"),
                (1200, 700),
                &[
                    "catalogue stars in the field of view",
                    "fraction of frames",
                    "solved correctly",
                ],
            );
            check_png(&dir.join("identification.png"), (1200, 700));
            check_svg(
                &dir.join("sky.svg"),
                (1300, 760),
                &["too few stars: 102", "false solution"],
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn offset_sweep_plots_k_against_the_offset() {
        let scenario = preset("paper-3.1.3", 60);
        let records = run(&scenario);
        let dir = temp_dir("313");
        write_outputs(&dir, &scenario, &records).unwrap();
        let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(report.contains("### Offset sweep"), "{report}");
        assert!(
            report.contains("largest per-frame abs(K) over the sweep"),
            "{report}"
        );
        if plots::font().is_some() {
            check_svg(
                &dir.join("sweep_k.svg"),
                (1400, 650),
                &["injected Δα (deg)", "injected Δβ (deg)", "exact atan2"],
            );
            check_png(&dir.join("sweep_k.png"), (1400, 650));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn reproduction_lists_every_section_and_what_was_not_run() {
        let scenario = preset("paper-3.2", 200);
        let records = run(&scenario);
        let mounts = boresight_sim::truth::mounts(&scenario.mounts).unwrap();
        let summary = Summary::compute(&scenario, &mounts, &records);
        let doc = reproduction_text(&[summary]);
        for p in PAPER {
            assert!(
                doc.contains(&format!("| {} | `{}`", p.section, p.campaign)),
                "{}\n{doc}",
                p.section
            );
        }
        // 3.2 ran: its mean rows carry our numbers and, the noise having mean 0.05 deg, the
        // paper's estimate misses the paper's 0.80 by about 0.05 (> tolerance 0.005).
        let row = doc
            .lines()
            .find(|l| l.starts_with("| 3.2 | `paper-3.2` (200) | mean d_alpha"))
            .unwrap_or_else(|| panic!("{doc}"));
        assert!(row.contains("| no (tolerance"), "{row}");
        assert!(row.contains("mean 0.05 deg"), "{row}");
        assert!(
            doc.contains("| 3.3.1 | `paper-3.3.1` (not run) | pointings with 3+ stars | 144 |"),
            "{doc}"
        );
    }

    #[test]
    fn streaming_frames_csv_gives_the_outputs_of_the_rows_in_memory() {
        // 2,500 frames: three blocks, the last one partial. Rows with identification outcomes
        // and one that is not an observation (a zero tracker quaternion).
        let scenario = preset("paper-3.1.1", 2500);
        let records: Vec<FrameRecord> = run(&scenario)
            .into_iter()
            .map(|mut r| {
                r.stars_in_view = (r.frame % 6) as u32;
                if r.stars_in_view < 3 {
                    r.status = CameraStatus::TooFewStars;
                    r.camera_qw = None;
                } else {
                    r.status = CameraStatus::Solved;
                }
                if r.frame == 1234 {
                    r.tracker_qw = 0.0;
                    r.tracker_qx = 0.0;
                    r.tracker_qy = 0.0;
                    r.tracker_qz = 0.0;
                }
                r
            })
            .collect();
        let disk = temp_dir("stream-disk");
        for (k, block) in records.chunks(crate::campaign::BLOCK as usize).enumerate() {
            let mut w = csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(Vec::new());
            for r in block {
                w.serialize(r).unwrap();
            }
            atomic::write(
                &crate::campaign::block_path(&disk, k as u64),
                &w.into_inner().unwrap(),
            )
            .unwrap();
        }
        let line = crate::campaign::finalize(&disk, &scenario).unwrap();
        // The summary of the rows held in memory, serialised as the campaign does.
        let mounts = boresight_sim::truth::mounts(&scenario.mounts).unwrap();
        let in_memory = Summary::compute(&scenario, &mounts, &records);
        assert_eq!(in_memory.rows_not_observations, 1);
        let json = format!("{}\n", serde_json::to_string_pretty(&in_memory).unwrap());
        let streamed = std::fs::read_to_string(disk.join("summary.json")).unwrap();
        assert_eq!(
            streamed, json,
            "summary.json differs from the in-memory summary"
        );
        // Every other output too: byte for byte the files written from the rows in memory
        // (the CSV round trip of every f64 is exact).
        let memory = temp_dir("stream-memory");
        assert_eq!(write_outputs(&memory, &scenario, &records).unwrap(), line);
        for file in [
            "summary.ron",
            "report.md",
            "estimates.svg",
            "sky.svg",
            "identification.svg",
        ] {
            let a = std::fs::read(disk.join(file));
            let b = std::fs::read(memory.join(file));
            assert_eq!(a.is_ok(), b.is_ok(), "{file}");
            if let (Ok(a), Ok(b)) = (a, b) {
                assert!(a == b, "{file} differs");
            }
        }
        let report = std::fs::read_to_string(disk.join("report.md")).unwrap();
        assert!(
            report.contains("1 rows of `frames.csv` are not calibration observations"),
            "{report}"
        );
        let _ = std::fs::remove_dir_all(&disk);
        let _ = std::fs::remove_dir_all(&memory);
    }

    #[test]
    fn the_plot_sample_is_bounded_and_keeps_every_row_of_small_campaigns() {
        let scenario = preset("paper-3.1.1", 300);
        let records = run(&scenario);
        let mut small = PlotRows::new(300);
        for r in &records {
            small.push(r);
        }
        // Up to MAX_POINTS (4,000) frames every row is drawn.
        assert_eq!(small.sample_len(), 300);
        // 10^6 frames: stride 250, rows 0, 250, ... kept (4,000 of them), whatever the rows.
        let mut large = PlotRows::new(1_000_000);
        for i in 0..1_000_000u64 {
            let mut r = records[(i % 300) as usize];
            r.frame = i;
            large.push(&r);
        }
        assert_eq!(large.sample_len(), 4000);
        assert_eq!(large.sample_frames().nth(1), Some(250));
    }

    #[test]
    fn the_paper_table_covers_every_paper_preset() {
        for (file, text) in boresight_sim::PRESETS {
            let s = Scenario::parse(text, file).unwrap();
            if let Some(sec) = &s.paper_section {
                let p = paper_section(sec)
                    .unwrap_or_else(|| panic!("{file}: section {sec} not in PAPER"));
                assert_eq!(p.campaign, s.name.as_str());
                assert!(!p.figures.is_empty());
            }
        }
    }
}
