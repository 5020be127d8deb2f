//! `boresight predict`: the camera attitude of every telemetry row from a calibration.
//!
//! Reads the calibration (`calibration.ron` or `calibration.json`, told apart by extension or
//! by the first character), the system file (whose mounts must be those of the calibration)
//! and the telemetry rows (tracker attitude and encoder angles; the camera columns are
//! ignored), and writes `frame_id, camera_qw, camera_qx, camera_qy, camera_qz`, the sigmas
//! and `outside_range_deg` atomically (`boresight_telemetry::predict`) to `--out`, or to
//! `./boresight-out/predict/<telemetry stem>/predictions.csv`. The rows outside the calibrated
//! gimbal range are counted on stderr (`RangeCount`), and written like the others.

use std::path::PathBuf;

use anyhow::Context;

use boresight_telemetry::calibration::Calibration;
use boresight_telemetry::predict::{
    RangeCount, predict, predict_at_times, write_predictions, write_timed_predictions,
};

use crate::calibrate::{read_rows, read_system};
use crate::output;
use crate::streams::{StreamArgs, queries, read, timeline};

/// Flags of `boresight predict`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  boresight predict --calibration cal/calibration.ron --system system.ron --telemetry holdout.csv
  boresight predict --calibration cal/calibration.json --system system.ron \\
                    --telemetry rows.csv --out pred.csv")]
pub struct Args {
    /// The calibration written by `boresight calibrate`: calibration.ron or calibration.json.
    #[arg(long)]
    calibration: PathBuf,
    /// The system file the calibration was made with.
    #[arg(long)]
    system: PathBuf,
    /// The rows to predict (telemetry CSV; camera columns may be empty); or --times with the
    /// sensor streams --tracker, --encoders (and --velocity).
    #[arg(long, required_unless_present = "times")]
    telemetry: Option<PathBuf>,
    /// Query instants CSV (`time`, optional `frame_id`): one prediction per query, in order,
    /// the camera's true attitude there from the streams interpolated at that instant.
    #[arg(long, requires = "tracker", conflicts_with = "telemetry")]
    times: Option<PathBuf>,
    #[command(flatten)]
    streams: StreamArgs,
    /// Where to write the predictions (a CSV file). Default:
    /// ./boresight-out/predict/<telemetry file stem>/predictions.csv.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write over an existing predictions file.
    #[arg(long)]
    force: bool,
    /// Skip malformed rows (each is listed on stderr and counted) instead of stopping.
    #[arg(long)]
    skip_bad_rows: bool,
    /// With --skip-bad-rows: the largest share of rows that may be skipped (default 0.1).
    #[arg(long, default_value_t = 0.1, value_parser = crate::flags::Range::closed(0.0, 1.0).parser())]
    max_skipped_fraction: f64,
    /// Predict even from an implausible or rank-deficient calibration (exit code 3 otherwise).
    #[arg(long)]
    accept_poor_fit: bool,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let main_input = args
        .telemetry
        .as_deref()
        .or(args.times.as_deref())
        .context("give --telemetry, or --times with --tracker and --encoders")?;
    let mut inputs = output::Inputs::new()
        .with("--calibration", &args.calibration)
        .with("--system", &args.system)
        .with_opt("--telemetry", args.telemetry.as_deref())
        .with_opt("--times", args.times.as_deref());
    for (flag, path) in args.streams.paths() {
        inputs = inputs.with(flag, path);
    }
    let out = args.out.clone().unwrap_or_else(|| {
        output::default_dir("predict", &output::stem_of(main_input, "telemetry"))
            .join("predictions.csv")
    });
    let mut pending = output::file(&out, &inputs, args.force)?;
    let cal_name = args.calibration.display().to_string();
    let text = crate::input::read_text(&args.calibration, crate::input::CALIBRATION)?;
    let calibration = Calibration::parse_any(&text, &cal_name)?;
    crate::gate::check_calibration(&calibration.file, &cal_name, args.accept_poor_fit)?;
    let system = read_system(&args.system)?;
    let system_name = args.system.display().to_string();
    if let Some(times) = &args.times {
        let mut timeline = timeline(&system);
        let queries = queries(times, &mut timeline, args.skip_bad_rows)?;
        let (streams, mut skipped) = read(
            &args.streams,
            &system,
            &mut timeline,
            args.skip_bad_rows,
            &queries.times,
        )?;
        skipped.extend(queries.skipped.iter().cloned());
        for bad in &skipped {
            eprintln!("skipped {bad}");
        }
        let predictions = predict_at_times(
            &calibration,
            &cal_name,
            &system,
            &system_name,
            &streams,
            &queries,
        )?;
        let mut missed = 0;
        for p in &predictions {
            if let Err(reason) = &p.prediction {
                missed += 1;
                eprintln!("{}:{}: no prediction: {reason}", times.display(), p.line);
            }
        }
        std::io::Write::write_all(
            pending.file(),
            write_timed_predictions(&predictions).as_bytes(),
        )?;
        pending.commit()?;
        let made = predictions
            .iter()
            .filter_map(|p| p.prediction.as_ref().ok());
        if let Some(line) = RangeCount::of(&calibration, made).message(&cal_name) {
            eprintln!("warning: {line}");
        }
        println!(
            "predicted {} of {} query instants with the {} model of {cal_name} ({missed} outside \
             or in a gap of a stream, {} bad rows skipped; aberration {}): {}",
            predictions.len() - missed,
            predictions.len(),
            calibration.file.model.cli_name(),
            skipped.len(),
            streams.aberration(&system),
            out.display()
        );
        return Ok(());
    }
    let telemetry = read_rows(main_input, &system, args.skip_bad_rows)?;
    let name = main_input.display().to_string();
    crate::gate::check_skipped(
        &telemetry.skipped,
        telemetry.skipped.len(),
        telemetry.rows.len(),
        &name,
        args.max_skipped_fraction,
    )?;
    let predictions = predict(
        &calibration,
        &cal_name,
        &system,
        &system_name,
        &telemetry.rows,
    )?;
    std::io::Write::write_all(pending.file(), write_predictions(&predictions).as_bytes())?;
    pending.commit()?;
    if let Some(line) = RangeCount::of(&calibration, &predictions).message(&cal_name) {
        eprintln!("warning: {line}");
    }
    println!(
        "predicted {} camera attitudes with the {} model of {cal_name} ({} bad rows skipped): {}",
        predictions.len(),
        calibration.file.model.cli_name(),
        telemetry.skipped.len(),
        out.display()
    );
    Ok(())
}
