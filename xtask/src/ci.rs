//! `cargo xtask ci` and `cargo xtask test`: the same steps as `.ci/run`, in the same order.
//!
//! The tests run in the `release` profile, the profile of the main job (`cargo xtask campaign`,
//! `cargo run --release -p xtask`), so that on a fresh clone the test command reuses every
//! dependency the main job built instead of compiling the whole tree a second time. That holds
//! only while each dependency of the main job is built with the same features in both builds:
//! `cargo xtask ci` checks it first ([`feature_drift`]); the pins that keep it so are in
//! `xtask/Cargo.toml`.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use anyhow::{Context, bail};

/// Flags of `cargo xtask ci` and `cargo xtask test`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {}

/// The checks before the tests, as argument lists for `cargo`.
const CHECKS: &[&[&str]] = &[
    &["fmt", "--all", "--check"],
    // In the release profile, the tests' and the main job's: the build scripts and proc
    // macros the release build of xtask (`cargo xtask` itself) already compiled are reused,
    // instead of a second, dev-profile set (compiled at opt-level 2 by the workspace's
    // `profile.dev.package."*"`). The lints are the same.
    &[
        "clippy",
        "--workspace",
        "--all-targets",
        "--release",
        "--",
        "-D",
        "warnings",
    ],
];

/// The two test steps: the fast suite, then the slow step (tests marked
/// `#[ignore = "slow: ..."]`, see `docs/testing.md`), both in the main job's profile.
const TESTS: &[&[&str]] = &[
    &["test", "--workspace", "--release"],
    &["test", "--workspace", "--release", "--", "--ignored"],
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
    let (passed, failed) = rust_tests()?;
    println!("boresight: {passed} passed, {failed} failed");
    Ok(())
}

/// The fast suite and the slow step; their (passed, failed) counts.
fn rust_tests() -> anyhow::Result<(u64, u64)> {
    real_sky_notice();
    let (mut passed, mut failed) = (0, 0);
    for args in TESTS {
        let (p, f) = step(args)?;
        passed += p;
        failed += f;
    }
    Ok((passed, failed))
}

/// Says once, where it is seen, that the real-sky tests will skip: their images are neither in
/// `BORESIGHT_REAL_SKY` nor in `../shared/real-sky` (the policy is in the detector crate's
/// `src/tests/real_sky_dir.rs`; where the images are expected the tests fail instead).
fn real_sky_notice() {
    let default = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/real-sky");
    let dir = std::env::var_os("BORESIGHT_REAL_SKY").map_or(default, std::path::PathBuf::from);
    if !dir.join("reference.json").is_file() {
        eprintln!(
            "==> note: the real-sky tests are SKIPPED: {} has no reference.json (set \
             BORESIGHT_REAL_SKY to the images' folder)",
            dir.display()
        );
    }
}

/// `cargo xtask ci`: exactly what `.ci/run` runs: the checks, README's test command, then the
/// Python bindings' tests; the closing line counts both suites.
pub(crate) fn ci(_args: &Args) -> anyhow::Result<()> {
    for check in CHECKS {
        step(check)?;
    }
    feature_drift()?;
    let (rust_passed, rust_failed) = rust_tests()?;
    println!("rust: {rust_passed} passed, {rust_failed} failed");
    let (py_passed, py_failed) = python()?;
    println!(
        "boresight: {} passed, {} failed",
        rust_passed + py_passed,
        rust_failed + py_failed
    );
    Ok(())
}

/// What the Python step installs from PyPI, and nothing else (the wheel's build backend is
/// maturin from this list, not an isolated environment of its own).
const PYTHON_PACKAGES: &[&str] = &["numpy==2.4.6", "pytest==9.2.0", "maturin==1.16.0"];

/// The Python bindings' step: a virtual environment `target/python-venv` (made once, with
/// `python3` or `$BORESIGHT_PYTHON`), [`PYTHON_PACKAGES`] into it, `pip install ./crates/python`
/// (maturin, the workspace's release profile and target folder, so only the bindings and PyO3
/// compile after the main job and the tests), then pytest on `crates/python/tests` with the
/// tests' `boresight` binary. Prints pytest's summary and a `python: N passed, N failed` line.
fn python() -> anyhow::Result<(u64, u64)> {
    let started = std::time::Instant::now();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .context("the workspace folder")?
        .to_path_buf();
    let venv = root.join("target").join("python-venv");
    let bin = venv.join("bin");
    // The environment's bin first: pip's build backend runs `maturin` from the PATH.
    let path = std::env::join_paths(std::iter::once(bin.clone()).chain(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    )))
    .context("the PATH with the virtual environment")?;
    let run = |program: &std::path::Path, args: &[&str]| -> anyhow::Result<()> {
        eprintln!("==> {} {}", program.display(), args.join(" "));
        let status = Command::new(program)
            .args(args)
            .current_dir(&root)
            .env("PATH", &path)
            .env("PIP_DISABLE_PIP_VERSION_CHECK", "1")
            .status()
            .with_context(|| format!("could not start {}", program.display()))?;
        if !status.success() {
            bail!("{} {} failed ({status})", program.display(), args.join(" "));
        }
        Ok(())
    };
    if !bin.join("python").is_file() {
        let python = std::env::var_os("BORESIGHT_PYTHON").unwrap_or_else(|| "python3".into());
        let venv_arg = venv.to_string_lossy().into_owned();
        run(std::path::Path::new(&python), &["-m", "venv", &venv_arg])?;
    }
    let pip = bin.join("pip");
    let mut install = vec!["install", "--quiet"];
    install.extend(PYTHON_PACKAGES);
    run(&pip, &install)?;
    run(
        &pip,
        &[
            "install",
            "--quiet",
            "--no-build-isolation",
            "--no-deps",
            "--force-reinstall",
            "./crates/python",
        ],
    )?;
    let built_s = started.elapsed().as_secs_f64();
    eprintln!("==> pytest crates/python/tests");
    let out = Command::new(bin.join("python"))
        .args([
            "-m",
            "pytest",
            "crates/python/tests",
            "-q",
            "-p",
            "no:cacheprovider",
        ])
        .current_dir(&root)
        .env("BORESIGHT_BIN", root.join("target/release/boresight"))
        // The binary's database cache goes under target/, never the user's cache folder.
        .env("BORESIGHT_CACHE_DIR", root.join("target/db-cache"))
        .stdout(Stdio::piped())
        .spawn()
        .context("could not start pytest")?;
    let (mut passed, mut failed) = (0u64, 0u64);
    let mut child = out;
    if let Some(stdout) = child.stdout.take() {
        for line in BufReader::new(stdout).lines() {
            let line = line.context("reading pytest output")?;
            println!("{line}");
            // pytest's closing line: `35 passed, 1 skipped in 20.1s` (or `2 failed, ...`).
            if line.contains(" in ") && (line.contains("passed") || line.contains("failed")) {
                let words: Vec<&str> = line.split_whitespace().collect();
                for pair in words.windows(2) {
                    let n = pair[0].trim_start_matches('=').parse::<u64>().unwrap_or(0);
                    match pair[1].trim_end_matches(',') {
                        "passed" => passed += n,
                        "failed" | "error" | "errors" => failed += n,
                        _ => {}
                    }
                }
            }
        }
    }
    let status = child.wait().context("waiting for pytest")?;
    eprintln!(
        "==> python step: wheel built and installed in {built_s:.0} s, the step took {:.0} s",
        started.elapsed().as_secs_f64()
    );
    println!("python: {passed} passed, {failed} failed");
    if !status.success() || passed == 0 {
        bail!("the Python tests failed ({status}, {passed} passed)");
    }
    Ok((passed, failed))
}

/// The packages and features of a `cargo tree -e features` listing: one entry per
/// `name vX.Y.Z` line and per `name feature "f"` line.
fn feature_lines(args: &[&str]) -> anyhow::Result<std::collections::BTreeSet<String>> {
    let out = Command::new(cargo())
        .args(["tree", "-e", "features", "--prefix", "none"])
        .args(args)
        .output()
        .context("could not start cargo tree")?;
    if !out.status.success() {
        bail!(
            "cargo tree {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|line| {
            let mut words = line.split_whitespace();
            let name = words.next()?;
            let second = words.next()?;
            match second {
                "feature" => Some(format!("{name} feature {}", words.next()?)),
                v if v.starts_with('v') => Some(name.to_owned()),
                _ => None,
            }
        })
        .collect())
}

/// Fails when a dependency of the main job (`-p xtask`) is built with other features by the
/// tests (`--workspace`, dev-dependencies included): each such difference makes the test
/// command rebuild that dependency and everything above it (README's 8-minute target).
fn feature_drift() -> anyhow::Result<()> {
    eprintln!("==> features of the main job's dependencies equal the tests'");
    let main = feature_lines(&["-p", "xtask"])?;
    let tests = feature_lines(&["--workspace"])?;
    let drift: Vec<&String> = tests
        .iter()
        .filter(|line| {
            line.split_once(" feature ")
                .is_some_and(|(name, _)| main.contains(name) && !main.contains(*line))
        })
        .collect();
    if !drift.is_empty() {
        let shown: Vec<&str> = drift.iter().map(|s| s.as_str()).collect();
        bail!(
            "the tests enable features that the main job does not, so the test command would \
             rebuild these dependencies: {}. Pin them in xtask/Cargo.toml.",
            shown.join(", ")
        );
    }
    Ok(())
}
