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

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;

use boresight_calib::{Observation, Storage};
use boresight_catalog::Catalog;
use boresight_detector::frames_file::FramesFile;
use boresight_report::{calibration_outputs, calibration_summary};
use boresight_telemetry::calibrate::{
    CalibrateParams, CalibrationIntake, FrameFit, Frames, LISTED, LatencyLoop, StoredRun,
    StreamFit, calibrate, calibrate_streams, model_terms,
};
use boresight_telemetry::calibration::{Calibration, ModelKind};
use boresight_telemetry::identify::{Identified, IdentifyParams};
use boresight_telemetry::streams::frame_times;
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{Telemetry, for_each_row, observation, read_telemetry};

use crate::streams::{StreamArgs, camera, read, timeline};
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
    /// The telemetry CSV (one row per frame); or the sensor streams --tracker, --encoders,
    /// --camera (and --velocity).
    #[arg(long, required_unless_present = "tracker")]
    telemetry: Option<PathBuf>,
    /// Camera stream CSV (`time, exposure_s, qw, qx, qy, qz`, optional frame_id, covariance or
    /// sigma columns), with --tracker and --encoders, instead of --telemetry.
    #[arg(long, requires = "tracker", conflicts_with_all = ["telemetry", "frames"])]
    camera: Option<PathBuf>,
    #[command(flatten)]
    streams: StreamArgs,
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
    /// With --skip-bad-rows: the largest share of rows that may be skipped (default 0.1).
    #[arg(long, default_value_t = 0.1, value_parser = crate::flags::Range::closed(0.0, 1.0).parser())]
    max_skipped_fraction: f64,
    /// Write the calibration and exit 0 even when the fit is implausible (exit code 3 otherwise).
    #[arg(long)]
    accept_poor_fit: bool,
    /// Centroids (FRAMES.json) for rows without a camera solution: identify their stars with
    /// the predicted attitude as the prior cone. With --tracker and --encoders instead of
    /// --camera: the camera stream itself, each frame with its `time` (and `exposure_s`),
    /// identified here at that instant.
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Prior cone radius for `--frames`, degrees. Default: 1 around a first calibration's
    /// prediction, 3 around the nominal chain's.
    #[arg(long, value_parser = crate::flags::PRIOR_DEG.parser())]
    prior_deg: Option<f64>,
    /// One-axis centroid noise of the FRAMES.json centroids, pixels.
    #[arg(long, default_value_t = 0.1, value_parser = crate::flags::SIGMA_PX.parser())]
    sigma_px: f64,
    /// Identify each `--frames` frame with --sigma-px alone. By default the frames, one
    /// camera's, pool their residuals into the camera's centroid noise and are identified again
    /// with it (when they give at least 100 degrees of freedom; docs/starid.md, "Noise").
    #[arg(long, requires = "frames")]
    no_pool_noise: bool,
    /// Faintest catalogue V magnitude for the identification database.
    #[arg(long, default_value_t = 6.5, value_parser = crate::flags::MAG_LIMIT.parser())]
    mag_limit: f64,
    /// Optional terms of the full model, comma-separated: encoder-scale, once-per-rev,
    /// camera-offset, tracker-offset (these two need the sensor streams' rates), breathing or
    /// breathing2 (harmonics in orbit phase; need `orbit_period_s` in the system file), or
    /// none. Default with the streams: camera-offset when the frames move, breathing when they
    /// span a quarter of an orbit (report.md says which and why); with --telemetry, none.
    #[arg(long, value_delimiter = ',')]
    terms: Vec<String>,
}

pub(crate) fn parse_model(s: &str) -> Result<ModelKind, String> {
    ModelKind::from_cli_name(s)
        .ok_or_else(|| format!("expected full, two-angle or paper, found {s:?}"))
}

/// Reads and checks a system file.
pub(crate) fn read_system(path: &Path) -> anyhow::Result<System> {
    let name = path.display().to_string();
    let text = crate::input::read_text(path, crate::input::SYSTEM)?;
    Ok(System::parse(&text, &name)?)
}

/// Reads a telemetry file.
pub(crate) fn read_rows(path: &Path, system: &System, skip: bool) -> anyhow::Result<Telemetry> {
    let name = path.display().to_string();
    let file = crate::input::open(path)?;
    Ok(read_telemetry(
        std::io::BufReader::new(file),
        &name,
        system,
        skip,
    )?)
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
    "parameters.svg",
    "parameters.png",
];

pub fn run(args: &Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let main_input = args
        .telemetry
        .as_deref()
        .or(args.camera.as_deref())
        .or(args.frames.as_deref())
        .context("give --telemetry, or --tracker, --encoders and --camera (or --frames)")?;
    let mut inputs = output::Inputs::new()
        .with("--system", &args.system)
        .with_opt("--telemetry", args.telemetry.as_deref())
        .with_opt("--camera", args.camera.as_deref())
        .with_opt("--frames", args.frames.as_deref());
    for (flag, path) in args.streams.paths() {
        inputs = inputs.with(flag, path);
    }
    let folder = output::folder(
        args.out.as_deref(),
        || output::default_dir("calibrate", &output::stem_of(main_input, "telemetry")),
        &inputs,
        args.force,
        WRITES,
    )?;
    let folder_shown = folder.shown().to_path_buf();
    let system = read_system(&args.system)?;
    let name = main_input.display().to_string();
    let mut params = CalibrateParams::new(args.model);
    if !args.terms.is_empty() {
        if args.model != ModelKind::Full {
            anyhow::bail!(
                "--terms: only the full model has optional terms (--model {})",
                args.model.cli_name()
            );
        }
        params.full.terms =
            model_terms(&args.terms, &system).map_err(|e| anyhow::anyhow!("--terms: {e}"))?;
    }
    let mut identified = None;
    // The rows, for the plausibility gate's refit (the streams have none): held from the
    // start with --frames, read again when the gate needs them otherwise.
    let mut rows: Option<Telemetry> = None;
    let (calibration, frames) = match (&args.telemetry, &args.camera) {
        (Some(path), _) if args.frames.is_none() => {
            let run = calibrate_file(args, path, &system, &name, &params)?;
            (run.calibration, run.frames)
        }
        (Some(path), _) => {
            let mut telemetry = read_rows(path, &system, args.skip_bad_rows)?;
            if let Some(frames) = &args.frames {
                identified = Some(identify_missing(
                    args,
                    frames,
                    &system,
                    &mut telemetry,
                    &params,
                )?);
            }
            crate::gate::check_skipped(
                &telemetry.skipped,
                telemetry.skipped.len(),
                telemetry.rows.len(),
                &name,
                args.max_skipped_fraction,
            )?;
            let run = match calibrate(&system, &telemetry, &name, &params) {
                Ok(run) => run,
                // A fit that fails (no convergence) on a file in the wrong convention: name it.
                Err(e) => {
                    return Err(crate::gate::failed_fit(
                        e,
                        &system,
                        Some(&telemetry),
                        &name,
                        &params,
                    ));
                }
            };
            rows = Some(telemetry);
            (run.calibration, in_memory(&run.frames)?)
        }
        (None, camera_path) => {
            // The camera first: without an epoch in the system file, its first time tag is.
            let mut timeline = timeline(&system);
            let (mut camera, frames) = match (camera_path, &args.frames) {
                (Some(path), _) => (
                    camera(path, &system, &mut timeline, args.skip_bad_rows)?,
                    None,
                ),
                (None, Some(path)) => {
                    // Each frame checked by the identification: a bad one refused alone.
                    let (file, file_name) = read_frames(path, false)?;
                    let camera = frame_times(&file, &file_name, &system, &mut timeline)?;
                    (camera, Some((file, file_name)))
                }
                (None, None) => anyhow::bail!(
                    "the sensor streams need a camera: --camera (its own solutions) or --frames \
                     (centroids with their times, identified here)"
                ),
            };
            let (streams, mut skipped) = read(
                &args.streams,
                &system,
                &mut timeline,
                args.skip_bad_rows,
                &camera.times.times,
            )?;
            streams.check_overlap(&camera.times)?;
            skipped.extend(camera.times.skipped.iter().cloned());
            if let Some((file, file_name)) = &frames {
                let catalog = Catalog::bundled().context("loading the bundled catalogue")?;
                let id = boresight_telemetry::identify::identify_frames(
                    &mut camera,
                    file,
                    file_name,
                    &system,
                    &streams,
                    &catalog,
                    &identify_params(args),
                )?;
                for (frame_id, why) in &id.refused {
                    eprintln!("{file_name}: frame id {frame_id} refused: {why}");
                }
                eprintln!("{}", id.noise.describe());
                identified = Some(boresight_telemetry::identify::Identified::from(&id));
                println!(
                    "identified {} of {} frames from {file_name} ({} refitted against aberrated \
                     catalogue directions, {} without a tracker and encoder sample, {} refused \
                     for their input); prior: {}",
                    id.solved,
                    id.frames,
                    id.aberration_refits,
                    id.no_sample,
                    id.refused.len(),
                    id.prior
                );
            }
            // Without --terms, the default terms for streams (camera offset when the frames
            // move, breathing over a quarter of an orbit); the latency loop re-samples at the
            // offsets.
            let s = calibrate_streams(
                &system,
                &streams,
                &camera,
                &skipped,
                &name,
                &params,
                &StreamFit {
                    default_terms: args.terms.is_empty(),
                    latency: LatencyLoop::default(),
                },
            )?;
            for k in &s.observations.skipped {
                eprintln!(
                    "{name}:{}: frame {} skipped: {}",
                    k.line, k.frame_id, k.reason
                );
            }
            println!(
                "{} camera frames: {} observations, {} skipped (outside or in a gap of a \
                 stream); aberration {}",
                camera.times.times.len(),
                s.observations.observations.len(),
                s.observations.skipped.len(),
                s.observations.aberration
            );
            if let Some(st) = &s.run.calibration.file.streams {
                for why in &st.default_terms {
                    println!("  default terms: {why}");
                }
                let l = &st.offsets;
                if l.steps.len() > 1 || l.converged {
                    println!(
                        "  latency loop: {} fits, {} (tolerance {} ms)",
                        l.steps.len(),
                        if l.converged {
                            "converged"
                        } else {
                            "NOT converged"
                        },
                        l.tolerance_ms
                    );
                }
            }
            (s.run.calibration, in_memory(&s.run.frames)?)
        }
    };
    let elapsed = started.elapsed().as_secs_f64();
    let out = folder.path();
    atomic::write(
        &out.join("calibration.ron"),
        calibration.to_ron().as_bytes(),
    )?;
    atomic::write(
        &out.join("calibration.json"),
        calibration.to_json().as_bytes(),
    )?;
    let outputs = calibration_outputs(
        &calibration,
        &frames,
        &args.system.display().to_string(),
        identified.as_ref(),
    )?;
    for f in &outputs.files {
        atomic::write(&out.join(&f.name), &f.bytes)?;
    }
    folder.commit()?;
    for w in &outputs.warnings {
        eprintln!("{w}");
    }
    print!("{}", calibration_summary(&calibration, elapsed));
    let written = outputs.plots_written;
    let out = folder_shown;
    println!(
        "wrote {}, {}, {}, {written} plots (SVG and PNG)",
        out.join("calibration.ron").display(),
        out.join("calibration.json").display(),
        out.join("report.md").display()
    );
    if !crate::gate::plausible(&calibration.file) && rows.is_none() {
        rows = args
            .telemetry
            .as_deref()
            .map(|path| rows_to_diagnose(path, &system, args.skip_bad_rows, &calibration))
            .transpose()?
            .flatten();
    }
    let refit = rows.as_ref().map(|t| (&system, t, name.as_str(), &params));
    crate::gate::check_fit(&calibration.file, refit, args.accept_poor_fit)?;
    Ok(())
}

/// Bytes each of the calibration's stores keeps in memory before moving to an unnamed
/// temporary file in `$TMPDIR` (the estimator's prepared frames, their outcomes, the
/// per-frame results): the same budget as a campaign's (`ESTIMATOR_STORE_BYTES`), so that
/// `calibrate`'s memory is bounded by a few of them whatever the rows
/// (docs/performance.md, "Calibrating 10^7 telemetry rows"). `BORESIGHT_STORE_BYTES`
/// overrides it (the tests set a small budget to see the bound at a small size).
const STORE_BYTES: usize = 32 << 20;

fn store_bytes() -> usize {
    std::env::var("BORESIGHT_STORE_BYTES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(STORE_BYTES)
}

/// The most rows read again, whole, to name the convention mistake behind an implausible
/// fit (`crate::gate`): beyond, the message names the likely causes without the refits.
const DIAGNOSED_ROWS: usize = 1_000_000;

/// The rows of `path` in memory for the plausibility gate's refits, when there are at most
/// [`DIAGNOSED_ROWS`] of them.
fn rows_to_diagnose(
    path: &Path,
    system: &System,
    skip: bool,
    calibration: &Calibration,
) -> anyhow::Result<Option<Telemetry>> {
    if calibration.file.frames.rows > DIAGNOSED_ROWS {
        return Ok(None);
    }
    read_rows(path, system, skip).map(Some)
}

/// `frames` in a [`Frames`] (in memory).
fn in_memory(frames: &[FrameFit]) -> anyhow::Result<Frames> {
    Ok(Frames::from_vec(frames)?)
}

/// Calibrates a telemetry file in bounded memory: the rows stream from the file into the
/// estimator's stores (`STORE_BYTES` each, beyond in `$TMPDIR`), and the file is read a
/// second time for the residuals and the frame account (`CalibrationIntake`).
fn calibrate_file(
    args: &Args,
    path: &Path,
    system: &System,
    name: &str,
    params: &CalibrateParams,
) -> anyhow::Result<StoredRun> {
    let storage = Storage::spill_above(store_bytes(), None);
    let mut intake = CalibrationIntake::new(system, params, name, &storage);
    let read = for_each_row(
        std::io::BufReader::new(crate::input::open(path)?),
        name,
        system,
        args.skip_bad_rows,
        LISTED,
        |row| intake.push(&observation(&row, system), row.line),
    )?;
    crate::gate::check_skipped(
        &read.skipped,
        read.skipped_count,
        read.rows,
        name,
        args.max_skipped_fraction,
    )?;
    let mut again = |each: &mut dyn FnMut(&Observation, u64)| -> Result<(), String> {
        let file = crate::input::open(path).map_err(|e| format!("{e:#}"))?;
        for_each_row(
            std::io::BufReader::new(file),
            name,
            system,
            args.skip_bad_rows,
            0,
            |row| each(&observation(&row, system), row.line),
        )
        .map(|_| ())
        .map_err(|e| e.to_string())
    };
    let unlisted = read.skipped_count - read.skipped.len();
    match intake.calibrate(&mut again, &read.skipped, unlisted) {
        Ok(run) => Ok(run),
        // A fit that fails (no convergence) on a file in the wrong convention: name it.
        Err(e) => {
            let telemetry = if read.rows <= DIAGNOSED_ROWS {
                Some(read_rows(path, system, args.skip_bad_rows)?)
            } else {
                None
            };
            Err(crate::gate::failed_fit(
                e,
                system,
                telemetry.as_ref(),
                name,
                params,
            ))
        }
    }
}

/// Identifies the stars of the rows without a camera solution that `path` has frames for
/// (`boresight_telemetry::identify::identify_missing`; this reads the files).
/// Reads a FRAMES.json file, with its name: every frame checked (`whole`), or the header
/// only (the frames are then checked one by one, and a bad one refused alone).
fn read_frames(path: &Path, whole: bool) -> anyhow::Result<(FramesFile, String)> {
    let file_name = path.display().to_string();
    let text = crate::input::read_text(path, crate::input::FRAMES)?;
    let frames = if whole {
        FramesFile::from_json_str(&text, &file_name)?
    } else {
        FramesFile::parse(&text, &file_name)?
    };
    Ok((frames, file_name))
}

/// The identification flags.
fn identify_params(args: &Args) -> IdentifyParams {
    IdentifyParams {
        prior_deg: args.prior_deg,
        sigma_px: args.sigma_px,
        mag_limit: args.mag_limit,
        pool_noise: !args.no_pool_noise,
    }
}

fn identify_missing(
    args: &Args,
    path: &Path,
    system: &System,
    telemetry: &mut Telemetry,
    params: &CalibrateParams,
) -> anyhow::Result<Identified> {
    let (frames, file_name) = read_frames(path, true)?;
    let catalog = Catalog::bundled().context("loading the bundled catalogue")?;
    let identified = boresight_telemetry::identify::identify_missing(
        system,
        telemetry,
        params,
        &frames,
        &file_name,
        &catalog,
        &identify_params(args),
    )?;
    if identified.tried > 0 {
        eprintln!("{}", identified.noise.describe());
    }
    eprintln!(
        "identified {} of {} frames from {file_name} ({} rows without a camera solution have no frame there)",
        identified.solved, identified.tried, identified.absent
    );
    Ok(identified)
}
