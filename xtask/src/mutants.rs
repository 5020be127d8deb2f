//! `cargo xtask mutants`: mutation testing with cargo-mutants on the crates whose tests
//! `docs/testing.md` records (frames, calib, starid's `attitude` and `identify`). Slow (tens
//! of minutes per crate on 2 cores), so not part of `cargo xtask ci`.
//!
//! It runs `cargo mutants` in its default copy mode (never `--in-place`: the tree being edited
//! is not touched), one package at a time, with the scope and limits given here, and leaves
//! the report in `target/mutants/<crate>/mutants.out/` (`caught.txt`, `missed.txt`,
//! `unviable.txt`, `timeout.txt`). Needs `cargo install cargo-mutants --locked`.

use std::process::Command;

use anyhow::{Context, bail};

/// Flags of `cargo xtask mutants`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The crates to mutate (the recorded set when none is given).
    #[arg(long = "crate", value_parser = ["frames", "calib", "starid"])]
    crates: Vec<String>,
    /// Restrict to the source files matching these globs (cargo-mutants `--file`), in place
    /// of the crate's recorded scope.
    #[arg(long)]
    file: Vec<String>,
    /// Parallel builds (cargo-mutants `-j`): 1 on a shared 2-core machine.
    #[arg(long, default_value_t = 1)]
    jobs: u32,
    /// Seconds a mutant's tests may run before it counts as a timeout.
    #[arg(long, default_value_t = 300)]
    timeout: u32,
    /// Leave out the source files matching these globs (cargo-mutants `--exclude`): with
    /// `--file`, how a crate is split between two runs side by side.
    #[arg(long)]
    exclude: Vec<String>,
    /// Only the mutants whose name matches one of these regexes (cargo-mutants `--re`;
    /// names are `file:line:column: replace ...`, so a line range resumes a stopped run).
    #[arg(long)]
    re: Vec<String>,
    /// Leave out the mutants whose name matches one of these regexes (`--exclude-re`).
    #[arg(long)]
    exclude_re: Vec<String>,
    /// Resume a stopped run (cargo-mutants `--iterate`): the mutants that an earlier run
    /// into the same output folder caught or found unviable are skipped, the rest tested
    /// again, and the folder's lists keep the earlier ones.
    #[arg(long)]
    iterate: bool,
    /// Arguments after `--` go to `cargo test` for each mutant (for example
    /// `-- --lib -- identify::`: only those unit tests; docs/testing.md says which runs did).
    #[arg(last = true)]
    test_args: Vec<String>,
}

/// The recorded scope: each crate with the files mutated (none: the whole crate).
const SCOPE: &[(&str, &[&str])] = &[
    ("frames", &[]),
    ("calib", &[]),
    (
        "starid",
        &[
            "crates/starid/src/attitude.rs",
            "crates/starid/src/attitude/*.rs",
            "crates/starid/src/identify.rs",
            "crates/starid/src/identify/*.rs",
        ],
    ),
];

/// `cargo xtask mutants`: one cargo-mutants run per crate.
pub(crate) fn run(args: &Args) -> anyhow::Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let chosen: Vec<&(&str, &[&str])> = SCOPE
        .iter()
        .filter(|(name, _)| args.crates.is_empty() || args.crates.iter().any(|c| c == name))
        .collect();
    for (name, files) in chosen {
        let mut command = Command::new(&cargo);
        command.args(["mutants", "--package", &format!("boresight-{name}")]);
        command.args(["--jobs", &args.jobs.to_string()]);
        command.args(["--timeout", &args.timeout.to_string()]);
        command.args(["--test-tool", "cargo", "--no-shuffle"]);
        // Inside cargo-mutants' copy, proptest would save a failing case and replay it for
        // every later mutant (counting them all caught); a fixed seed makes runs comparable.
        command.env("PROPTEST_DISABLE_FAILURE_PERSISTENCE", "1");
        command.env("PROPTEST_RNG_SEED", "20261224");
        // No debug info: a mutant's incremental build and link take 3 s instead of 5.6 s
        // (calib, 2 cores); a failing test's backtrace still names the function.
        command.env("CARGO_PROFILE_TEST_DEBUG", "false");
        command.env("CARGO_PROFILE_DEV_DEBUG", "false");
        // cargo-mutants creates the output folder but not its parents (a fresh clone has no
        // `target/`).
        let output = format!("target/mutants/{name}");
        std::fs::create_dir_all(&output).with_context(|| format!("creating {output}"))?;
        command.args(["--output", &output]);
        if args.iterate {
            command.arg("--iterate");
        }
        let files: Vec<&str> = if args.file.is_empty() {
            files.to_vec()
        } else {
            args.file.iter().map(String::as_str).collect()
        };
        for f in files {
            command.args(["--file", f]);
        }
        for f in &args.exclude {
            command.args(["--exclude", f]);
        }
        for re in &args.re {
            command.args(["--re", re]);
        }
        for re in &args.exclude_re {
            command.args(["--exclude-re", re]);
        }
        if !args.test_args.is_empty() {
            command.arg("--");
            command.args(&args.test_args);
        }
        eprintln!("==> {command:?}");
        let status = command
            .status()
            .context("could not start cargo mutants (cargo install cargo-mutants --locked)")?;
        // cargo-mutants exits 2 when mutants were missed, 3 on timeouts: the report says
        // which; anything else is a failure to run.
        match status.code() {
            Some(0 | 2 | 3) => {}
            _ => bail!("cargo mutants on {name} failed ({status})"),
        }
    }
    Ok(())
}
