//! `boresight predict`: the camera attitude of every telemetry row from a calibration.
//!
//! Reads `calibration.ron`, the system file (whose mounts must be those of the calibration)
//! and the telemetry rows (tracker attitude and encoder angles; the camera columns are
//! ignored), and writes `frame_id, camera_qw, camera_qx, camera_qy, camera_qz` atomically
//! (`boresight_telemetry::predict`).

use std::path::PathBuf;

use anyhow::Context;

use boresight_telemetry::calibration::Calibration;
use boresight_telemetry::predict::{predict, write_predictions};

use crate::atomic;
use crate::calibrate::{read_rows, read_system};

/// Flags of `boresight predict`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The calibration (`calibration.ron` written by `boresight calibrate`).
    #[arg(long)]
    calibration: PathBuf,
    /// The system file the calibration was made with.
    #[arg(long)]
    system: PathBuf,
    /// The rows to predict (telemetry CSV; camera columns may be empty).
    #[arg(long)]
    telemetry: PathBuf,
    /// Where to write the predictions (CSV).
    #[arg(long)]
    out: PathBuf,
    /// Skip malformed rows (each is listed on stderr and counted) instead of stopping.
    #[arg(long)]
    skip_bad_rows: bool,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let cal_name = args.calibration.display().to_string();
    let text = std::fs::read_to_string(&args.calibration)
        .with_context(|| format!("reading {cal_name}"))?;
    let calibration = Calibration::parse(&text, &cal_name)?;
    let system = read_system(&args.system)?;
    let telemetry = read_rows(&args.telemetry, &system, args.skip_bad_rows)?;
    for bad in &telemetry.skipped {
        eprintln!("skipped {bad}");
    }
    let predictions = predict(
        &calibration,
        &cal_name,
        &system,
        &args.system.display().to_string(),
        &telemetry.rows,
    )?;
    atomic::write(&args.out, write_predictions(&predictions).as_bytes())?;
    println!(
        "predicted {} camera attitudes with the {} model of {cal_name} ({} bad rows skipped): {}",
        predictions.len(),
        calibration.file.model.cli_name(),
        telemetry.skipped.len(),
        args.out.display()
    );
    Ok(())
}
