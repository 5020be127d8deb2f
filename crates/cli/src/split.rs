//! `boresight split`: a telemetry file into `train.csv` and `holdout.csv`.
//!
//! The split is `boresight_telemetry::split::split_telemetry`: the header and every comment
//! line go to both files, each row to exactly one, in the original order; held-out rows are
//! drawn from the seed (`--seed`), or are the latest in time (`--by-time`). The files go to
//! `--out`, or to `./boresight-out/split/<telemetry stem>/`, atomically.

use std::path::PathBuf;

use boresight_telemetry::split::{SplitRule, split_telemetry};

use crate::{atomic, output};

/// Flags of `boresight split`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  boresight split --telemetry telemetry.csv --holdout-fraction 0.2 --seed 1
  boresight split --telemetry telemetry.csv --holdout-fraction 0.25 --by-time --out parts/")]
pub struct Args {
    /// The telemetry CSV to split.
    #[arg(long)]
    telemetry: PathBuf,
    /// Fraction of the rows held out, from 0 to 1 (random: the probability of each row; by
    /// time: the share of the rows, rounded).
    #[arg(long, default_value_t = 0.2)]
    holdout_fraction: f64,
    /// Seed of the random split (ChaCha8): the same seed, the same split.
    #[arg(long, required_unless_present = "by_time", conflicts_with = "by_time")]
    seed: Option<u64>,
    /// Hold out the latest rows in time (`time_s` at or after the quantile) instead.
    #[arg(long)]
    by_time: bool,
    /// Output folder for train.csv and holdout.csv. Default:
    /// ./boresight-out/split/<telemetry file stem>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write over an output folder that is not empty.
    #[arg(long)]
    force: bool,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let inputs = output::Inputs::new().with("--telemetry", &args.telemetry);
    let folder = output::folder(
        args.out.as_deref(),
        || output::default_dir("split", &output::stem_of(&args.telemetry, "telemetry")),
        &inputs,
        args.force,
        &["train.csv", "holdout.csv"],
    )?;
    let name = args.telemetry.display().to_string();
    let text = crate::input::read_lines_text(&args.telemetry, crate::input::TELEMETRY_TEXT)?;
    let rule = match args.seed {
        Some(seed) if !args.by_time => SplitRule::Random {
            holdout_fraction: args.holdout_fraction,
            seed,
        },
        _ => SplitRule::ByTime {
            holdout_fraction: args.holdout_fraction,
        },
    };
    let split = split_telemetry(&text, &name, rule)?;
    let out = folder.path();
    atomic::write(&out.join("train.csv"), split.train.as_bytes())?;
    atomic::write(&out.join("holdout.csv"), split.holdout.as_bytes())?;
    let shown = folder.shown().to_path_buf();
    folder.commit()?;
    let (train, holdout) = (shown.join("train.csv"), shown.join("holdout.csv"));
    let how = match (rule, split.split_time_s) {
        (SplitRule::Random { seed, .. }, _) => format!("seed {seed}"),
        (SplitRule::ByTime { .. }, Some(t)) => format!("by time, held out: time_s >= {t}"),
        (SplitRule::ByTime { .. }, None) => "by time, nothing held out".to_owned(),
    };
    println!(
        "split {name}: {} rows to {}, {} rows to {} ({how})",
        split.train_rows,
        train.display(),
        split.holdout_rows,
        holdout.display()
    );
    Ok(())
}
