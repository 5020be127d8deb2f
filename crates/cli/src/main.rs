//! `boresight`: parses the command line and calls the operation of `boresight_cli`.

#![allow(clippy::print_stderr)]

use boresight_cli::{calibrate, campaign, catalog, centroids, identify, predict, solve_image};
use clap::{Parser, Subcommand};

/// boresight: on-orbit calibration of a gimballed camera's optical axis from the stars.
#[derive(Debug, Parser)]
#[command(name = "boresight", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run campaigns: every bundled preset, or the scenario files given.
    Campaign(campaign::Args),
    /// Merge the shard folders of one campaign into the output of a single run.
    Merge(campaign::MergeArgs),
    /// Calibrate a telemetry file: calibration.ron, report.md and residual plots.
    Calibrate(calibrate::Args),
    /// Predict the camera attitude of telemetry rows from a calibration.
    Predict(predict::Args),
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
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::Identify(args) => identify::run(&args),
        Command::Centroids(args) => centroids::run(&args),
        Command::SolveImage(args) => solve_image::run(&args),
        Command::Catalog(args) => catalog::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
