//! `boresight calibrate`: calibrate a telemetry file and write the calibration, a report and
//! residual plots.
//!
//! The work is `boresight_telemetry::calibrate::calibrate`; this command reads the files,
//! optionally identifies the stars of frames without a camera solution (`--frames`), and writes
//! `DIR/calibration.ron`, `DIR/report.md` and the plots `residuals_time`, `residuals_outer`,
//! `residuals_inner` and `residuals_histogram` (SVG and PNG), every file atomically.
//!
//! With `--frames FRAMES.json`, rows whose camera columns are empty and whose `frame_id` is a
//! frame of the file are identified with the predicted camera attitude as the prior cone: the
//! prediction of a first calibration on the rows that have a camera solution, or of the nominal
//! chain (no misalignment) when there are too few of them. Solved frames take QUEST's attitude
//! and sigmas; the final calibration runs on all rows.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;

use boresight_calib::CalibratedModel;
use boresight_detector::frames_file::FramesFile;
use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::ChainErrors;
use boresight_report::{IdentifiedFrames, calibration_outputs, calibration_summary};
use boresight_starid::{Prior, Solver, SolverParams};
use boresight_telemetry::calibrate::{CalibrateParams, calibrate};
use boresight_telemetry::calibration::ModelKind;
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{Telemetry, read_telemetry};

use crate::atomic;

/// Flags of `boresight calibrate`.
#[derive(Debug, clap::Args)]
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
    /// Output folder. Default: target/calibrate/<telemetry file stem>.
    #[arg(long)]
    out: Option<PathBuf>,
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

pub fn run(args: &Args) -> anyhow::Result<()> {
    let started = Instant::now();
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
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .telemetry
            .file_stem()
            .map_or("telemetry".into(), |s| s.to_string_lossy().into_owned());
        crate::campaign::workspace_root()
            .join("target")
            .join("calibrate")
            .join(stem)
    });
    let ron_path = out.join("calibration.ron");
    atomic::write(&ron_path, run.calibration.to_ron().as_bytes())?;
    let outputs = calibration_outputs(
        &run,
        &args.system.display().to_string(),
        identified.as_ref(),
    )?;
    for f in &outputs.files {
        atomic::write(&out.join(&f.name), &f.bytes)?;
    }
    for w in &outputs.warnings {
        eprintln!("{w}");
    }
    print!("{}", calibration_summary(&run, elapsed));
    let written = outputs.plots_written;
    println!(
        "wrote {}, {}, {written} plots (SVG and PNG)",
        ron_path.display(),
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
) -> anyhow::Result<IdentifiedFrames> {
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
    let mut identified = IdentifiedFrames {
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
