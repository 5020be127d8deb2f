//! `boresight evaluate`: predictions scored against a campaign's truth.
//!
//! Reads the predictions (`boresight predict`) and the truth (`truth.json` or `truth.ron` of
//! `boresight campaign --export-telemetry`), joins them by `frame_id` and scores them
//! (`boresight_telemetry::evaluate`): boresight and roll error RMS, RMS per camera axis, the
//! worst rows, and the rows that did not join (counted and listed, never dropped). Prints a
//! summary and writes `evaluation.json` and the plot `errors` (SVG and PNG) into `--out`, or
//! `./boresight-out/evaluate/<predictions stem>/`.
//!
//! The truth attitude is `camera_ideal` (the truth chain at the row's measured tracker attitude
//! and encoders: what a perfect calibration predicts) unless `--against true` asks for
//! `camera_true` (which adds the tracker's and gimbal's own noise).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use boresight_frames::Rotation;
use boresight_sim::export::TruthFile;
use boresight_telemetry::evaluate::{Evaluation, TruthAttitude, TruthKind, evaluate};
use boresight_telemetry::predict::read_predictions;

use crate::{atomic, output};
use boresight_report::figures::PredictionErrors;

/// Flags of `boresight evaluate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  boresight evaluate --predictions pred.csv --truth export/truth.json
  boresight evaluate --predictions pred.csv --truth export/truth.ron --against true --worst 20")]
pub struct Args {
    /// The predictions CSV (`boresight predict`).
    #[arg(long)]
    predictions: PathBuf,
    /// The truth: truth.json or truth.ron (`boresight campaign --export-telemetry`).
    #[arg(long)]
    truth: PathBuf,
    /// Which true attitude: `ideal` (what a perfect calibration predicts from the row) or
    /// `true` (the true camera, with the tracker's and gimbal's noise).
    #[arg(long, default_value = "ideal", value_parser = ["ideal", "true"])]
    against: String,
    /// How many of the worst rows (largest boresight error) to list.
    #[arg(long, default_value_t = 10)]
    worst: usize,
    /// Output folder for evaluation.json and the plot. Default:
    /// ./boresight-out/evaluate/<predictions file stem>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write over an output folder that is not empty.
    #[arg(long)]
    force: bool,
}

/// `evaluation.json`: the inputs, then the scores.
#[derive(Debug, Serialize)]
struct EvaluationFile<'a> {
    predictions_file: String,
    truth_file: String,
    scenario: &'a str,
    against: &'a str,
    #[serde(flatten)]
    evaluation: &'a Evaluation,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let inputs = output::Inputs::new()
        .with("--predictions", &args.predictions)
        .with("--truth", &args.truth);
    let folder = output::folder(
        args.out.as_deref(),
        || {
            output::default_dir(
                "evaluate",
                &output::stem_of(&args.predictions, "predictions"),
            )
        },
        &inputs,
        args.force,
        &["evaluation.json", "errors.svg", "errors.png"],
    )?;
    let pred_name = args.predictions.display().to_string();
    let file = crate::input::open(&args.predictions)?;
    let predictions = read_predictions(std::io::BufReader::new(file), &pred_name)?;
    let truth_name = args.truth.display().to_string();
    let text = crate::input::read_text(&args.truth, crate::input::TRUTH)?;
    let truth = TruthFile::parse_any(&text, &truth_name)?;
    let ideal = args.against == "ideal";
    let attitudes = truth
        .frames
        .iter()
        .map(|f| {
            let (w, x, y, z) = if ideal { f.camera_ideal } else { f.camera_true };
            Ok(TruthAttitude {
                frame_id: f.frame_id,
                camera: Rotation::from_wxyz([w, x, y, z]).with_context(|| {
                    format!(
                        "{truth_name}: frame_id {}: camera_{}",
                        f.frame_id, args.against
                    )
                })?,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let kind = if ideal {
        TruthKind::PerfectCalibration
    } else {
        TruthKind::TrueCamera
    };
    let ev = evaluate(&predictions, &attitudes, kind, args.worst)
        .with_context(|| format!("{pred_name} against {truth_name}"))?;
    let json = serde_json::to_string_pretty(&EvaluationFile {
        predictions_file: pred_name.clone(),
        truth_file: truth_name.clone(),
        scenario: &truth.scenario,
        against: &args.against,
        evaluation: &ev,
    })? + "\n";
    let out = folder.path();
    atomic::write(&out.join("evaluation.json"), json.as_bytes())?;
    let figure = boresight_report::render(&PredictionErrors { rows: &ev.rows });
    if let Some(svg) = &figure.svg {
        atomic::write(&out.join(format!("{}.svg", figure.stem)), svg.as_bytes())?;
    }
    if let Some(png) = &figure.png {
        atomic::write(&out.join(format!("{}.png", figure.stem)), png)?;
    }
    let shown = folder.shown().to_path_buf();
    folder.commit()?;
    for w in &figure.warnings {
        eprintln!("{w}");
    }
    print!("{}", summary(&ev, &pred_name, &truth_name, &args.against));
    println!("wrote {}", shown.join("evaluation.json").display());
    Ok(())
}

/// The text summary printed on stdout.
fn summary(ev: &Evaluation, predictions: &str, truth: &str, against: &str) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "evaluated {predictions} against {truth} (camera_{against}): {} of {} predictions \
         scored; {} without a truth row; {} of {} truth rows never predicted",
        ev.scored,
        ev.predictions,
        ev.without_truth.len(),
        ev.never_predicted.len(),
        ev.truth_rows
    );
    let r = ev.rms_arcsec;
    let _ = writeln!(
        o,
        "  boresight error RMS {:.3} arcsec (max {:.3}); roll error RMS {:.3} arcsec (max {:.3})",
        ev.boresight_rms_arcsec, ev.boresight_max_arcsec, ev.roll_rms_arcsec, ev.roll_max_arcsec
    );
    let _ = writeln!(
        o,
        "  RMS per camera axis (x, y, roll): {:.3}, {:.3}, {:.3} arcsec",
        r.0, r.1, r.2
    );
    let c = ev.sigma_calibration;
    let ratio = |v: Option<f64>| v.map_or("no sigmas".to_owned(), |v| format!("{v:.3}"));
    let _ = writeln!(
        o,
        "  RMS error / RMS sigma (1 when the sigmas are honest): boresight {} ({} rows), \
         roll {} ({} rows)",
        ratio(c.boresight_ratio),
        c.boresight_rows,
        ratio(c.roll_ratio),
        c.roll_rows
    );
    if !ev.worst.is_empty() {
        let _ = writeln!(o, "  worst rows (frame_id: boresight, roll arcsec):");
        for w in &ev.worst {
            let _ = writeln!(
                o,
                "    {}: {:.3}, {:.3}",
                w.frame_id, w.boresight_arcsec, w.error_arcsec.2
            );
        }
    }
    if !ev.without_truth.is_empty() {
        let shown: Vec<String> = ev
            .without_truth
            .iter()
            .take(10)
            .map(u64::to_string)
            .collect();
        let _ = writeln!(
            o,
            "  predictions without a truth row (frame_id): {}{}",
            shown.join(", "),
            if ev.without_truth.len() > 10 {
                ", ... (all in evaluation.json)"
            } else {
                ""
            }
        );
    }
    o
}

// ----- the plot: self-contained, so that it can move to the report crate -----------------------
