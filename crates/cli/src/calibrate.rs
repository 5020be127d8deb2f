//! `boresight calibrate`: calibrate a telemetry file and write the calibration, a report and
//! residual plots.
//!
//! The work is `boresight_telemetry::calibrate::calibrate`; this command reads the files,
//! optionally identifies the stars of frames without a camera solution (`--frames`), and writes
//! `DIR/calibration.ron`, the same content as `DIR/calibration.json`, `DIR/report.md` and the
//! plots `residuals_time`, `residuals_outer`, `residuals_inner` and `residuals_histogram` (SVG
//! and PNG), every file atomically. `DIR` is `--out`, or `./boresight-out/calibrate/<stem>/`
//! (`crate::output`).
//!
//! With `--frames FRAMES.json`, rows whose camera columns are empty and whose `frame_id` is a
//! frame of the file are identified with the predicted camera attitude as the prior cone: the
//! prediction of a first calibration on the rows that have a camera solution, or of the nominal
//! chain (no misalignment) when there are too few of them. Solved frames take QUEST's attitude
//! and sigmas; the final calibration runs on all rows.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_calib::CalibratedModel;
use boresight_detector::frames_file::FramesFile;
use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::ChainErrors;
use boresight_starid::{Prior, Solver, SolverParams};
use boresight_telemetry::calibrate::{CalibrateParams, CalibrationRun, FrameFit, calibrate};
use boresight_telemetry::calibration::{ModelKind, ObservableVerdict};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{Telemetry, read_telemetry};

use crate::plots::{
    AXIS_DESC_SIZE, BLUE_C, CAPTION_SIZE, DrawResult, Figure, GREEN_C, LABEL_SIZE, ORANGE_C, Plots,
    RED_C, TITLE_SIZE, decimals, draw_legend, stride, text, write_figure,
};
use crate::{atomic, output};

/// Flags of `boresight calibrate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  boresight calibrate --system system.ron --telemetry train.csv
  boresight calibrate --system system.ron --telemetry train.csv --model two-angle --out cal/
  boresight calibrate --system system.ron --telemetry partial.csv --frames frames.json")]
pub struct Args {
    /// The system file (RON): mounts, encoder ranges, default sigmas.
    #[arg(long)]
    system: PathBuf,
    /// The telemetry CSV.
    #[arg(long)]
    telemetry: PathBuf,
    /// The model: full (the physical chain, 7 parameters), two-angle (constant T with roll),
    /// paper (the paper's estimator as published).
    #[arg(long, default_value = "full", value_parser = parse_model)]
    model: ModelKind,
    /// Output folder. Default: ./boresight-out/calibrate/<telemetry file stem>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write over an output folder that is not empty.
    #[arg(long)]
    force: bool,
    /// Skip malformed rows (each is listed in the report and counted) instead of stopping.
    #[arg(long)]
    skip_bad_rows: bool,
    /// Centroids (FRAMES.json) for rows without a camera solution: identify their stars with
    /// the predicted attitude as the prior cone.
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Prior cone radius for `--frames`, degrees. Default: 1 around a first calibration's
    /// prediction, 3 around the nominal chain's.
    #[arg(long)]
    prior_deg: Option<f64>,
    /// One-axis centroid noise of the FRAMES.json centroids, pixels.
    #[arg(long, default_value_t = 0.1)]
    sigma_px: f64,
    /// Faintest catalogue V magnitude for the identification database.
    #[arg(long, default_value_t = 6.5)]
    mag_limit: f64,
}

pub(crate) fn parse_model(s: &str) -> Result<ModelKind, String> {
    ModelKind::from_cli_name(s)
        .ok_or_else(|| format!("expected full, two-angle or paper, found {s:?}"))
}

/// Reads and checks a system file.
pub(crate) fn read_system(path: &Path) -> anyhow::Result<System> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {name}"))?;
    Ok(System::parse(&text, &name)?)
}

/// Reads a telemetry file.
pub(crate) fn read_rows(path: &Path, system: &System, skip: bool) -> anyhow::Result<Telemetry> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).with_context(|| format!("opening {name}"))?;
    Ok(read_telemetry(
        std::io::BufReader::new(file),
        &name,
        system,
        skip,
    )?)
}

/// What `--frames` did.
struct Identified {
    file: String,
    /// Rows without a camera solution that the frames file has.
    tried: usize,
    solved: usize,
    /// Rows without a camera solution that the frames file lacks.
    absent: usize,
    prior: String,
}

/// The files `boresight calibrate` writes into its folder (the plots are checked by name too).
const WRITES: &[&str] = &[
    "calibration.ron",
    "calibration.json",
    "report.md",
    "residuals_time.svg",
    "residuals_time.png",
    "residuals_outer.svg",
    "residuals_outer.png",
    "residuals_inner.svg",
    "residuals_inner.png",
    "residuals_histogram.svg",
    "residuals_histogram.png",
];

pub fn run(args: &Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let inputs = output::Inputs::new()
        .with("--system", &args.system)
        .with("--telemetry", &args.telemetry)
        .with_opt("--frames", args.frames.as_deref());
    let out = output::dir(
        args.out.as_deref(),
        || output::default_dir("calibrate", &output::stem_of(&args.telemetry, "telemetry")),
        &inputs,
        args.force,
        WRITES,
    )?;
    let system = read_system(&args.system)?;
    let mut telemetry = read_rows(&args.telemetry, &system, args.skip_bad_rows)?;
    let name = args.telemetry.display().to_string();
    let params = CalibrateParams::new(args.model);
    let identified = match &args.frames {
        Some(path) => Some(identify_missing(
            args,
            path,
            &system,
            &mut telemetry,
            &params,
        )?),
        None => None,
    };
    let run = calibrate(&system, &telemetry, &name, &params)?;
    let elapsed = started.elapsed().as_secs_f64();
    let ron_path = out.join("calibration.ron");
    atomic::write(&ron_path, run.calibration.to_ron().as_bytes())?;
    let json_path = out.join("calibration.json");
    atomic::write(&json_path, run.calibration.to_json().as_bytes())?;
    let plots = write_residual_plots(&out, &run, args.model)?;
    let report = report(args, &run, &plots, identified.as_ref());
    atomic::write(&out.join("report.md"), report.as_bytes())?;
    for w in &plots.warnings {
        eprintln!("{w}");
    }
    print!("{}", summary(&run, elapsed));
    let written = plots.files.iter().filter(|f| f.svg && f.png).count();
    println!(
        "wrote {}, {}, {}, {written} plots (SVG and PNG)",
        ron_path.display(),
        json_path.display(),
        out.join("report.md").display()
    );
    Ok(())
}

/// Identifies the stars of the rows without a camera solution that `path` has frames for.
fn identify_missing(
    args: &Args,
    path: &Path,
    system: &System,
    telemetry: &mut Telemetry,
    params: &CalibrateParams,
) -> anyhow::Result<Identified> {
    let file_name = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {file_name}"))?;
    let frames = FramesFile::from_json_str(&text, &file_name)?;
    let camera = frames
        .camera()
        .with_context(|| format!("{file_name}: camera"))?;
    // A first calibration on the rows that have a camera solution gives the prior; without
    // one, the nominal chain does (a misalignment of a degree or two: a wider cone).
    let first = calibrate(
        system,
        telemetry,
        &args.telemetry.display().to_string(),
        params,
    );
    let (model, radius_deg, prior) = match &first {
        Ok(run) => (
            run.calibration.model,
            args.prior_deg.unwrap_or(1.0),
            format!(
                "the {} calibration of the rows with a camera solution",
                args.model.cli_name()
            ),
        ),
        Err(_) => (
            CalibratedModel {
                mounts: system.mounts,
                chain: ChainErrors::default(),
            },
            args.prior_deg.unwrap_or(3.0),
            "the nominal chain (too few rows with a camera solution to calibrate first)".into(),
        ),
    };
    let by_id: HashMap<u64, usize> = frames
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| (f.id, i))
        .collect();
    let missing: Vec<usize> = (0..telemetry.rows.len())
        .filter(|&i| telemetry.rows[i].camera.is_none())
        .collect();
    let todo: Vec<(usize, usize)> = missing
        .iter()
        .filter_map(|&i| by_id.get(&telemetry.rows[i].frame_id).map(|&k| (i, k)))
        .collect();
    let mut identified = Identified {
        file: file_name.clone(),
        tried: todo.len(),
        solved: 0,
        absent: missing.len() - todo.len(),
        prior: format!("{prior}, cone radius {radius_deg} deg"),
    };
    if todo.is_empty() {
        return Ok(identified);
    }
    let epoch = frames.epoch_year.unwrap_or(2025.0);
    let stars = crate::identify::reference_stars(args.mag_limit, epoch)?;
    let (db, _) = crate::identify::build_database(&stars, &camera, args.mag_limit)?;
    let mut solver = Solver::new(&db, SolverParams::default())?;
    let mut measured = Vec::new();
    for (row_index, frame_index) in todo {
        let (Some(row), Some(frame)) = (
            telemetry.rows.get_mut(row_index),
            frames.frames.get(frame_index),
        ) else {
            continue;
        };
        let from_flux: Option<Vec<f64>> = frame
            .flux
            .as_ref()
            .map(|f| f.iter().map(|&x| -2.5 * x.max(1e-30).log10()).collect());
        crate::identify::measured_stars(
            &camera,
            &frame.centroids,
            from_flux.as_deref(),
            args.sigma_px,
            &mut measured,
        );
        let angles = GimbalAngles::new(row.outer_deg.to_radians(), row.inner_deg.to_radians())
            .unwrap_or(GimbalAngles::zero());
        let prior = Prior {
            attitude: model.predict_at(&row.tracker, &angles),
            radius_rad: radius_deg.to_radians(),
        };
        let id = solver
            .identify(&measured, Some(&prior))
            .with_context(|| format!("{file_name}: frame id {}", frame.id))?;
        if let Some(solution) = id.solution() {
            identified.solved += 1;
            row.camera = Some(solution.attitude);
            row.camera_sigma_arcsec =
                Some([0, 1, 2].map(|k| solution.covariance[(k, k)].sqrt() * ARCSEC_PER_RAD));
        }
    }
    eprintln!(
        "identified {} of {} frames from {file_name} ({} rows without a camera solution have no frame there)",
        identified.solved, identified.tried, identified.absent
    );
    Ok(identified)
}

fn fmt_sigma(s: Option<f64>) -> String {
    s.map_or("not estimable".into(), |s| format!("{s:.3}"))
}

/// The short summary printed on stdout.
fn summary(run: &CalibrationRun, elapsed: f64) -> String {
    let f = &run.calibration.file;
    let a = &f.frames;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "calibrated the {} model on {}: {} rows read, {} bad rows skipped, {} with a camera \
         solution, {} used, {} rejected, {} down-weighted ({elapsed:.2} s)",
        f.model.cli_name(),
        f.telemetry,
        a.rows,
        f.skipped_rows.len(),
        a.with_camera,
        a.used,
        a.rejected.len(),
        a.down_weighted.len()
    );
    for p in &f.parameters {
        let _ = writeln!(
            o,
            "  {:<18} {:>12.3} arcsec  1-sigma {}",
            p.name,
            p.value_arcsec,
            fmt_sigma(p.sigma_arcsec)
        );
    }
    let obs = &f.observability;
    let _ = writeln!(
        o,
        "  observability: {} (rank {} of {}){}",
        match obs.verdict {
            ObservableVerdict::Full => "full",
            ObservableVerdict::Deficient => "DEFICIENT",
        },
        obs.rank,
        f.parameters.len(),
        if obs.unobservable.is_empty() {
            String::new()
        } else {
            format!(
                "; unobservable: {}",
                obs.unobservable
                    .iter()
                    .map(|u| u.description.as_str())
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        }
    );
    let r = &f.residuals;
    let _ = writeln!(
        o,
        "  residual RMS (x, y, roll): {:.3}, {:.3}, {:.3} arcsec; boresight RMS {:.3} arcsec",
        r.rms_arcsec.0, r.rms_arcsec.1, r.rms_arcsec.2, r.boresight_rms_arcsec
    );
    o
}

/// `DIR/report.md`.
fn report(
    args: &Args,
    run: &CalibrationRun,
    plots: &Plots,
    identified: Option<&Identified>,
) -> String {
    let f = &run.calibration.file;
    let a = &f.frames;
    let mut o = String::new();
    let _ = writeln!(o, "# Calibration: {} model\n", f.model.cli_name());
    let _ = writeln!(
        o,
        "- System file: `{}`\n- Telemetry: `{}`\n- Rows read: {}; bad rows skipped: {}; with a \
         camera solution: {}; used: {}; rejected: {}; down-weighted: {}; without a camera \
         solution: {}\n",
        args.system.display(),
        f.telemetry,
        a.rows,
        f.skipped_rows.len(),
        a.with_camera,
        a.used,
        a.rejected.len(),
        a.down_weighted.len(),
        a.without_camera.len()
    );
    if let Some(id) = identified {
        let _ = writeln!(
            o,
            "Star identification of the rows without a camera solution (`{}`): {} of {} frames \
             solved; {} such rows have no frame in the file. Prior: {}.\n",
            id.file, id.solved, id.tried, id.absent, id.prior
        );
    }
    let _ = writeln!(
        o,
        "## Parameters\n\nArcseconds; 1-sigma from the fit's covariance (inflated by the \
         variance factor when it exceeds 1){}.\n",
        if f.model == ModelKind::Paper {
            "; for the paper's estimator, the standard error of the mean"
        } else {
            ""
        }
    );
    let _ = writeln!(
        o,
        "| parameter | value (arcsec) | 1-sigma (arcsec) |\n|---|---|---|"
    );
    for p in &f.parameters {
        let _ = writeln!(
            o,
            "| {} | {:.4} | {} |",
            p.name,
            p.value_arcsec,
            fmt_sigma(p.sigma_arcsec)
        );
    }
    let c = &f.chain;
    let _ = writeln!(
        o,
        "\nThe chain that predicts (`A4 = M C4(beta) N C3(alpha) B C2 C1 A0`): base ({:.3}, \
         {:.3}, {:.3}), non-orthogonality {:.3}, mounting ({:.3}, {:.3}, {:.3}) arcsec.\n",
        c.base_arcsec.0,
        c.base_arcsec.1,
        c.base_arcsec.2,
        c.nonorthogonality_arcsec,
        c.mounting_arcsec.0,
        c.mounting_arcsec.1,
        c.mounting_arcsec.2
    );
    let _ = writeln!(o, "## Correlations\n");
    match &f.correlations {
        Some(m) => {
            let names: Vec<&str> = f.parameters.iter().map(|p| p.name.as_str()).collect();
            let _ = writeln!(
                o,
                "| | {} |\n|---|{}",
                names.join(" | "),
                "---|".repeat(names.len())
            );
            for (name, row) in names.iter().zip(m) {
                let cells: Vec<String> = row.iter().map(|v| format!("{v:+.3}")).collect();
                let _ = writeln!(o, "| {name} | {} |", cells.join(" | "));
            }
            o.push('\n');
        }
        None => {
            let _ = writeln!(
                o,
                "Not given: some parameter is not estimable from these poses (see below).\n"
            );
        }
    }
    let obs = &f.observability;
    let _ = writeln!(
        o,
        "## Observability\n\n- Verdict: **{:?}** (rank {} of {}{})\n- {}",
        obs.verdict,
        obs.rank,
        f.parameters.len(),
        obs.condition_number
            .map_or(String::new(), |c| format!(", condition number {c:.1}")),
        obs.diagnosis
    );
    if !obs.unobservable.is_empty() {
        let _ = writeln!(
            o,
            "- Unobservable combinations (kept at their starting value, zero; the model predicts \
             well only near the poses it was fitted on):"
        );
        for u in &obs.unobservable {
            let _ = writeln!(o, "  - `{}`", u.description);
        }
    }
    if !obs.observable.is_empty() {
        let _ = writeln!(
            o,
            "- What these poses do determine (a basis of the observable combinations, with              their 1-sigma):"
        );
        for c in &obs.observable {
            let _ = writeln!(o, "  - `{}`: {:.3} arcsec", c.description, c.sigma_arcsec);
        }
    }
    let r = &f.residuals;
    let _ = writeln!(
        o,
        "\n## Residuals\n\n`log(A4 (model A4)^-1)` in camera components over the {} frames \
         used, arcsec.\n\n| | x | y | roll |\n|---|---|---|---|\n| RMS | {:.3} | {:.3} | {:.3} \
         |\n\n- Boresight (cross-axis) RMS {:.3} arcsec, largest {:.3} arcsec.\n- Variance \
         factor: {}.\n",
        a.used,
        r.rms_arcsec.0,
        r.rms_arcsec.1,
        r.rms_arcsec.2,
        r.boresight_rms_arcsec,
        r.boresight_max_arcsec,
        r.variance_factor.map_or(
            "not computed (the paper's estimator uses no sigmas)".into(),
            |v| format!("{v:.3} (about 1 when the telemetry's sigmas describe the spread)")
        )
    );
    if r.variance_factor.is_some_and(|v| v > 4.0) {
        let _ = writeln!(
            o,
            "**The variance factor is far above 1**: the residuals are larger than the \
             telemetry's sigmas allow. Either the model does not describe these poses (a \
             constant T cannot follow encoder offsets or a base misalignment once the gimbal \
             moves: try `--model full`), or the sigmas are too small; frames then get rejected \
             for the misfit, not for gross errors.\n"
        );
    }
    let _ = writeln!(o, "## Plots\n");
    for p in &plots.files {
        let title = PLOTS
            .iter()
            .find(|(s, _)| *s == p.stem)
            .map_or("", |(_, t)| *t);
        if p.svg || p.png {
            let _ = writeln!(
                o,
                "- {title}: [{0}.svg]({0}.svg), [{0}.png]({0}.png)",
                p.stem
            );
        } else {
            let _ = writeln!(o, "- {title}: not written (see the warnings)");
        }
    }
    for w in &plots.warnings {
        let _ = writeln!(o, "- {w}");
    }
    notes_section(&mut o, "Rejected frames", &a.rejected);
    notes_section(&mut o, "Down-weighted frames", &a.down_weighted);
    let _ = writeln!(
        o,
        "\n## Frames without a camera solution\n\n{} frames (counted, not used){}",
        a.without_camera.len(),
        if a.without_camera.is_empty() {
            ".".to_owned()
        } else {
            format!(
                ": frame ids {}.",
                a.without_camera
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    let _ = writeln!(o, "\n## Skipped rows\n");
    if f.skipped_rows.is_empty() {
        let _ = writeln!(o, "None.");
    } else {
        let _ = writeln!(
            o,
            "{} rows skipped (`--skip-bad-rows`):\n\n| line | column | value | reason |\n|---|---|---|---|",
            f.skipped_rows.len()
        );
        for s in &f.skipped_rows {
            let _ = writeln!(
                o,
                "| {} | {} | `{}` | {} |",
                s.line,
                s.column,
                s.value.replace('|', "\\|"),
                s.reason.replace('|', "\\|")
            );
        }
    }
    o
}

fn notes_section(
    o: &mut String,
    title: &str,
    notes: &[boresight_telemetry::calibration::FrameNote],
) {
    let _ = writeln!(o, "\n## {title}\n");
    if notes.is_empty() {
        let _ = writeln!(o, "None.");
        return;
    }
    let _ = writeln!(
        o,
        "{} frames:\n\n| frame_id | line | reason |\n|---|---|---|",
        notes.len()
    );
    for n in notes {
        let _ = writeln!(o, "| {} | {} | {} |", n.frame_id, n.line, n.reason);
    }
}

// ----- plots -------------------------------------------------------------------------------

/// The residual plots: `(stem, title)`.
const PLOTS: &[(&str, &str)] = &[
    ("residuals_time", "Residuals against time"),
    (
        "residuals_outer",
        "Residuals against the outer encoder angle",
    ),
    (
        "residuals_inner",
        "Residuals against the inner encoder angle",
    ),
    ("residuals_histogram", "Histogram of the residuals"),
];

const AXES: [&str; 3] = [
    "x (cross-axis)",
    "y (cross-axis)",
    "roll (about the optical axis)",
];

/// Frames beyond this many robust sigmas of a panel are not drawn (the caption counts them).
const CLIP_SIGMAS: f64 = 8.0;

fn write_residual_plots(
    dir: &Path,
    run: &CalibrationRun,
    model: ModelKind,
) -> anyhow::Result<Plots> {
    let mut plots = Plots::default();
    if run.frames.is_empty() {
        bail!("no frame with a camera solution: nothing to plot");
    }
    let title = format!("{} model", model.cli_name());
    let against = |stem: &'static str, x_desc: &'static str, x: fn(&FrameFit) -> f64| Against {
        stem,
        title: title.clone(),
        x_desc,
        x,
        frames: &run.frames,
    };
    // Without a font, write_figure records one warning per plot and writes nothing.
    write_figure(
        dir,
        &against("residuals_time", "time (s)", |f| f.time_s),
        &mut plots,
    )?;
    write_figure(
        dir,
        &against("residuals_outer", "outer encoder angle α (deg)", |f| {
            f.outer_deg
        }),
        &mut plots,
    )?;
    write_figure(
        dir,
        &against("residuals_inner", "inner encoder angle β (deg)", |f| {
            f.inner_deg
        }),
        &mut plots,
    )?;
    let histogram = Histogram {
        title: title.clone(),
        frames: &run.frames,
    };
    write_figure(dir, &histogram, &mut plots)?;
    Ok(plots)
}

/// A robust range for one axis of the used frames: median +- CLIP_SIGMAS x 1.4826 MAD, at
/// least +-1 arcsec.
fn robust_range(frames: &[FrameFit], k: usize) -> (f64, f64) {
    let mut v: Vec<f64> = frames
        .iter()
        .filter(|f| f.weight > 0.0)
        .map(|f| f.residual_arcsec[k])
        .collect();
    if v.is_empty() {
        v = frames.iter().map(|f| f.residual_arcsec[k]).collect();
    }
    v.sort_by(f64::total_cmp);
    let median = v.get(v.len() / 2).copied().unwrap_or(0.0);
    let mut dev: Vec<f64> = v.iter().map(|x| (x - median).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let mad = dev.get(dev.len() / 2).copied().unwrap_or(0.0);
    let half = (CLIP_SIGMAS * 1.4826 * mad).max(1.0);
    (median - half, median + half)
}

/// Residuals of the three axes against one quantity.
struct Against<'a> {
    stem: &'static str,
    title: String,
    x_desc: &'static str,
    x: fn(&FrameFit) -> f64,
    frames: &'a [FrameFit],
}

impl Figure for Against<'_> {
    fn stem(&self) -> &'static str {
        self.stem
    }
    fn size(&self) -> (u32, u32) {
        (1200, 1100)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let step = stride(self.frames.len());
        let what = PLOTS
            .iter()
            .find(|(s, _)| *s == self.stem)
            .map_or("", |(_, t)| *t);
        let thinned = if step > 1 {
            format!(" (1 frame in {step} shown)")
        } else {
            String::new()
        };
        let root = root.titled(
            &format!("{}: {what}{thinned}", self.title),
            text(TITLE_SIZE),
        )?;
        let (mut xlo, mut xhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for f in self.frames {
            let x = (self.x)(f);
            xlo = xlo.min(x);
            xhi = xhi.max(x);
        }
        if !(xlo.is_finite() && xhi > xlo) {
            (xlo, xhi) = (xlo.min(0.0) - 1.0, xhi.max(0.0) + 1.0);
        }
        let pad = 0.02 * (xhi - xlo);
        for (k, panel) in root.split_evenly((3, 1)).iter().enumerate() {
            let (lo, hi) = robust_range(self.frames, k);
            let off = self
                .frames
                .iter()
                .filter(|f| !(lo..=hi).contains(&f.residual_arcsec[k]))
                .count();
            let caption = if off > 0 {
                format!(
                    "{} ({off} frames beyond {CLIP_SIGMAS} robust sigmas not shown)",
                    AXES[k]
                )
            } else {
                AXES[k].to_owned()
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, text(CAPTION_SIZE))
                .margin(10)
                .margin_right(30)
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d((xlo - pad)..(xhi + pad), lo..hi + 0.25 * (hi - lo))?;
            let dec = decimals(hi - lo);
            chart
                .configure_mesh()
                .x_desc(self.x_desc)
                .y_desc("residual (arcsec)")
                .axis_desc_style(text(AXIS_DESC_SIZE))
                .label_style(text(LABEL_SIZE))
                .y_label_formatter(&|y| format!("{y:.dec$}"))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.08))
                .draw()?;
            let shown = |keep: fn(&FrameFit) -> bool| {
                self.frames
                    .iter()
                    .step_by(step)
                    .filter(move |f| keep(f))
                    .map(|f| ((self.x)(f), f.residual_arcsec[k]))
                    .filter(|(_, y)| (lo..=hi).contains(y))
                    .collect::<Vec<_>>()
            };
            let used = shown(|f| f.weight >= 1.0);
            let down = shown(|f| f.weight > 0.0 && f.weight < 1.0);
            let rejected = shown(|f| f.weight <= 0.0);
            chart
                .draw_series(
                    used.iter()
                        .map(|&p| Circle::new(p, 2, BLUE_C.mix(0.6).filled())),
                )?
                .label("used")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE_C.filled()));
            if !down.is_empty() {
                chart
                    .draw_series(down.iter().map(|&p| Circle::new(p, 3, ORANGE_C.filled())))?
                    .label("down-weighted (Huber)")
                    .legend(|(x, y)| Circle::new((x + 10, y), 4, ORANGE_C.filled()));
            }
            if !rejected.is_empty() {
                chart
                    .draw_series(
                        rejected
                            .iter()
                            .map(|&p| Cross::new(p, 4, RED_C.stroke_width(2))),
                    )?
                    .label("rejected")
                    .legend(|(x, y)| Cross::new((x + 10, y), 4, RED_C.stroke_width(2)));
            }
            chart.draw_series(LineSeries::new(
                [(xlo - pad, 0.0), (xhi + pad, 0.0)],
                BLACK.mix(0.5).stroke_width(1),
            ))?;
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// Histograms of the used frames' residuals, one panel per axis.
struct Histogram<'a> {
    title: String,
    frames: &'a [FrameFit],
}

const BINS: usize = 40;

impl Figure for Histogram<'_> {
    fn stem(&self) -> &'static str {
        "residuals_histogram"
    }
    fn size(&self) -> (u32, u32) {
        (1500, 600)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "{}: histogram of the residuals of the used frames",
                self.title
            ),
            text(TITLE_SIZE),
        )?;
        for (k, panel) in root.split_evenly((1, 3)).iter().enumerate() {
            let (lo, hi) = robust_range(self.frames, k);
            let width = (hi - lo) / BINS as f64;
            let mut counts = [0u64; BINS];
            let (mut n, mut sum, mut sum_sq, mut off) = (0.0, 0.0, 0.0, 0);
            for f in self.frames.iter().filter(|f| f.weight > 0.0) {
                let v = f.residual_arcsec[k];
                n += 1.0;
                sum += v;
                sum_sq += v * v;
                let bin = ((v - lo) / width).floor();
                if bin >= 0.0 && (bin as usize) < BINS {
                    counts[bin as usize] += 1;
                } else {
                    off += 1;
                }
            }
            let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
            let rms = if n > 0.0 { (sum_sq / n).sqrt() } else { 0.0 };
            let mean = if n > 0.0 { sum / n } else { 0.0 };
            let caption = if off > 0 {
                format!("{} ({off} beyond the range)", AXES[k])
            } else {
                AXES[k].to_owned()
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, text(CAPTION_SIZE))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d(lo..hi, 0.0..top * 1.3)?;
            let dec = decimals(hi - lo);
            chart
                .configure_mesh()
                .x_desc("residual (arcsec)")
                .y_desc("frames")
                .axis_desc_style(text(AXIS_DESC_SIZE))
                .label_style(text(LABEL_SIZE))
                .x_label_formatter(&|x| format!("{x:.dec$}"))
                .y_label_formatter(&|y| format!("{y:.0}"))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.08))
                .draw()?;
            chart
                .draw_series(counts.iter().enumerate().map(|(b, &c)| {
                    let x0 = lo + b as f64 * width;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + width, c as f64)],
                        GREEN_C.mix(0.6).filled(),
                    )
                }))?
                .label(format!("mean {mean:.3}, RMS {rms:.3} arcsec"))
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], GREEN_C.mix(0.6).filled())
                });
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}
