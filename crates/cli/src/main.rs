//! `boresight`: parses the command line and calls the operation of `boresight_cli`.

#![allow(clippy::print_stderr)]

use boresight_cli::{
    calibrate, campaign, catalog, centroids, evaluate, identify, monte_carlo, predict, solve_image,
    split,
};
use clap::{Parser, Subcommand};

/// The top-level help after the command list: outputs, exit codes, examples.
const AFTER_HELP: &str = "\
Outputs go where --out says, or under the current folder in ./boresight-out/<command>/<name>/
(<name>: the input's file stem; campaigns: the scenario's name). An output folder that is not
empty, or an output file that exists, is refused unless --force (campaigns: or --resume); an
output that is one of the inputs is always refused. identify, centroids and solve-image write to
standard output without --out.

Exit codes: 0 success; 1 error (the message is on standard error); 2 usage error (a bad flag or
value, reported by the argument parser); 3 implausible fit or calibration (calibrate, predict:
the diagnosis names the likely convention mistake; --accept-poor-fit to accept it).

Examples:
  boresight campaign --list
  boresight campaign paper-3.3.1
  boresight campaign beyond --frames 2000 --export-telemetry export/
  boresight split --telemetry export/telemetry.csv --holdout-fraction 0.2 --seed 1 --out parts/
  boresight calibrate --system export/system.ron --telemetry parts/train.csv --out cal/
  boresight predict --calibration cal/calibration.json --system export/system.ron \\
                    --telemetry parts/holdout.csv --out pred.csv
  boresight evaluate --predictions pred.csv --truth export/truth.json

See docs/cli.md for every command, flag and output.";

/// boresight: on-orbit calibration of a gimballed camera's optical axis from the stars.
#[derive(Debug, Parser)]
#[command(name = "boresight", version, about, after_help = AFTER_HELP)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run campaigns: every bundled preset, or the scenario files or preset names given.
    Campaign(campaign::Args),
    /// Merge the shard folders of one campaign into the output of a single run.
    Merge(campaign::MergeArgs),
    /// Rerun a campaign's calibration over independent seeds: are the reported sigmas honest?
    MonteCarlo(monte_carlo::Args),
    /// Calibrate a telemetry file: calibration.ron and .json, report.md and residual plots.
    Calibrate(calibrate::Args),
    /// Predict the camera attitude of telemetry rows from a calibration.
    Predict(predict::Args),
    /// Split a telemetry file into training and held-out rows (train.csv, holdout.csv).
    Split(split::Args),
    /// Score predictions against a truth file: boresight and roll error, worst rows, a plot.
    Evaluate(evaluate::Args),
    /// Identify the stars of every frame of a FRAMES.json file (one JSON line per frame).
    Identify(identify::Args),
    /// Extract star centroids from greyscale PNG/TIFF images into a FRAMES.json file.
    Centroids(centroids::Args),
    /// Plate-solve one star image: attitude, image centre, fitted field of view, matched stars.
    SolveImage(solve_image::Args),
    /// The bundled star catalogue: sky counts.
    Catalog(catalog::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Campaign(args) => campaign::run(&args),
        Command::Merge(args) => campaign::merge(&args),
        Command::MonteCarlo(args) => monte_carlo::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::Split(args) => split::run(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Identify(args) => identify::run(&args),
        Command::Centroids(args) => centroids::run(&args),
        Command::SolveImage(args) => solve_image::run(&args),
        Command::Catalog(args) => catalog::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            if error
                .downcast_ref::<boresight_cli::gate::PoorFit>()
                .is_some()
            {
                std::process::ExitCode::from(boresight_cli::gate::POOR_FIT_EXIT_CODE)
            } else {
                std::process::ExitCode::FAILURE
            }
        }
    }
}
