//! `cargo xtask <command>`: every command a boresight user runs.
//!
//! xtask stays thin: it parses flags, fans work out with rayon, shows progress and writes
//! files. Everything a user could reuse lives in a library crate.

#![allow(clippy::print_stdout, clippy::print_stderr)]

mod atomic;
mod bench_identify;
mod calibrate;
mod campaign;
mod catalog;
mod centroids;
mod ci;
mod export;
mod identify;
mod plots;
mod predict;
mod progress;
mod report;
mod solve_image;

use clap::{Parser, Subcommand};

/// boresight: on-orbit calibration of a gimballed camera's optical axis from the stars.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", version, about)]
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
    /// Star-identification figures over seeded random frames (success, false, time).
    BenchIdentify(bench_identify::Args),
    /// Build the bundled star catalogue, or print its sky counts.
    Catalog(catalog::Args),
    /// Extract star centroids from greyscale PNG/TIFF images into a FRAMES.json file.
    Centroids(centroids::Args),
    /// Identify the stars of every frame of a FRAMES.json file (one JSON line per frame).
    Identify(identify::Args),
    /// Plate-solve one star image: attitude, image centre, fitted field of view, matched stars.
    SolveImage(solve_image::Args),
    /// Calibrate a telemetry file: calibration.ron, report.md and residual plots.
    Calibrate(calibrate::Args),
    /// Predict the camera attitude of telemetry rows from a calibration.
    Predict(predict::Args),
    /// Run exactly what CI runs: fmt check, clippy, then `cargo xtask test`.
    Ci(ci::Args),
    /// Run the whole test suite: the fast tests, then the slow step.
    Test(ci::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Campaign(args) => campaign::run(&args),
        Command::Merge(args) => campaign::merge(&args),
        Command::Catalog(args) => catalog::run(&args),
        Command::Centroids(args) => centroids::run(&args),
        Command::Identify(args) => identify::run(&args),
        Command::BenchIdentify(args) => bench_identify::run(&args),
        Command::SolveImage(args) => solve_image::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::Ci(args) => ci::ci(&args),
        Command::Test(args) => ci::test(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
