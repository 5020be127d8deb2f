//! `cargo xtask ci` and `cargo xtask test`: the same steps as `.ci/run`, in the same order.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use anyhow::{Context, bail};

/// Flags of `cargo xtask ci` and `cargo xtask test`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {}

/// The checks before the tests, as argument lists for `cargo`.
const CHECKS: &[&[&str]] = &[
    &["fmt", "--all", "--check"],
    &[
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ],
];

/// The two test steps: the fast suite, then the slow step (tests marked
/// `#[ignore = "slow: ..."]`, see `docs/testing.md`).
const TESTS: &[&[&str]] = &[
    &["test", "--workspace"],
    &["test", "--workspace", "--", "--ignored"],
];

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned())
}

/// Runs one cargo step, echoing its output, and returns the (passed, failed) counts of the
/// `test result:` lines it printed.
fn step(args: &[&str]) -> anyhow::Result<(u64, u64)> {
    eprintln!("==> cargo {}", args.join(" "));
    let mut child = Command::new(cargo())
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| format!("could not start cargo {}", args.join(" ")))?;
    let (mut passed, mut failed) = (0, 0);
    if let Some(out) = child.stdout.take() {
        for line in BufReader::new(out).lines() {
            let line = line.context("reading cargo output")?;
            println!("{line}");
            if let Some(rest) = line.strip_prefix("test result: ") {
                let words: Vec<&str> = rest.split_whitespace().collect();
                for pair in words.windows(2) {
                    let n = pair[0].parse::<u64>().unwrap_or(0);
                    match pair[1].trim_end_matches([';', ',']) {
                        "passed" => passed += n,
                        "failed" => failed += n,
                        _ => {}
                    }
                }
            }
        }
    }
    let status = child.wait().context("waiting for cargo")?;
    if !status.success() {
        bail!("cargo {} failed ({status})", args.join(" "));
    }
    Ok((passed, failed))
}

/// `cargo xtask test`: README's test command, the fast suite and the slow step.
pub(crate) fn test(_args: &Args) -> anyhow::Result<()> {
    let (mut passed, mut failed) = (0, 0);
    for args in TESTS {
        let (p, f) = step(args)?;
        passed += p;
        failed += f;
    }
    println!("boresight: {passed} passed, {failed} failed");
    Ok(())
}

/// `cargo xtask ci`: exactly what `.ci/run` runs.
pub(crate) fn ci(args: &Args) -> anyhow::Result<()> {
    for check in CHECKS {
        step(check)?;
    }
    test(args)
}
