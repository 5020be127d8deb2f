//! `cargo xtask <command>`: the developer tasks of boresight (matklad's xtask pattern).
//!
//! The user commands are the `boresight` binary (`crates/cli`); `cargo xtask campaign` is the
//! README's main job and calls the same operation, `boresight_cli::campaign::run`, with the same
//! defaults (outputs under `./boresight-out/campaign/`); `cargo xtask reproduce` alone rewrites
//! `docs/reproduction.md`.

#![allow(clippy::print_stdout, clippy::print_stderr)]

mod bench_identify;
mod catalog;
mod ci;
mod mutants;
mod reproduce;

use clap::{Parser, Subcommand};

/// Developer tasks of boresight: CI, tests, benchmarks, the catalogue build, the main job.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The README's main job: `boresight campaign` (every bundled preset, or the scenarios given).
    Campaign(boresight_cli::campaign::Args),
    /// Run every preset and regenerate docs/reproduction.md (the only command that writes it).
    Reproduce(reproduce::Args),
    /// Star-identification figures over seeded random frames (success, false, time).
    BenchIdentify(bench_identify::Args),
    /// Build the bundled star catalogue from its raw sources.
    Catalog(catalog::Args),
    /// Run exactly what CI runs: fmt check, clippy, then `cargo xtask test`.
    Ci(ci::Args),
    /// Run the whole test suite: the fast tests, then the slow step.
    Test(ci::Args),
    /// Mutation testing (cargo-mutants) of frames, calib and starid; slow, not in CI.
    Mutants(mutants::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Campaign(args) => boresight_cli::campaign::run(&args),
        Command::Reproduce(args) => reproduce::run(&args),
        Command::BenchIdentify(args) => bench_identify::run(&args),
        Command::Catalog(args) => catalog::run(&args),
        Command::Ci(args) => ci::ci(&args),
        Command::Test(args) => ci::test(&args),
        Command::Mutants(args) => mutants::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
