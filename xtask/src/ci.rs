//! `cargo xtask ci`: the same steps as `.ci/run`, in the same order.

use std::process::Command;

use anyhow::{Context, bail};

/// Flags of `cargo xtask ci`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {}

/// The steps CI runs, as argument lists for `cargo`.
pub(crate) const STEPS: &[&[&str]] = &[
    &["fmt", "--all", "--check"],
    &[
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ],
    &["test", "--workspace"],
];

pub(crate) fn run(_args: &Args) -> anyhow::Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    for step in STEPS {
        eprintln!("==> cargo {}", step.join(" "));
        let status = Command::new(&cargo)
            .args(*step)
            .status()
            .with_context(|| format!("could not start cargo {}", step.join(" ")))?;
        if !status.success() {
            bail!("cargo {} failed ({status})", step.join(" "));
        }
    }
    Ok(())
}
