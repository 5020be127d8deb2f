//! `boresight monte-carlo` as a user runs it: the outputs, their agreement with the sigmas'
//! honesty on the paper's 3.2 (whose numbers are known in closed form), resuming, and the
//! refusals.

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn boresight(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_boresight"))
        // Never the user's cache folder (crates/cli/src/database.rs).
        .env(
            "BORESIGHT_CACHE_DIR",
            concat!(env!("CARGO_TARGET_TMPDIR"), "/db-cache"),
        )
        .args(args)
        .output()
        .unwrap()
}

fn stats(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("monte_carlo.json")).unwrap()).unwrap()
}

fn parameter<'a>(v: &'a serde_json::Value, estimator: &str, name: &str) -> &'a serde_json::Value {
    v["estimators"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["estimator"] == estimator)
        .unwrap()["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .unwrap()
}

/// The paper's 3.2 on 500 frames: the jitter is 0.1 deg x U(0, 1) per axis, so the mean of
/// `n` frames scatters by 0.1 deg / sqrt(12 n) = 8.05 arcsec; 60 runs measure a scatter to 9 %
/// (1 standard error). The outputs exist, the scatter is the closed form's, the two-angle
/// sigmas are honest, and resuming an interrupted run gives the same statistics.
#[test]
fn paper_3_2_sigmas_are_honest_and_a_resumed_run_is_the_same() {
    let dir = scratch("mc-3.2");
    let out = dir.join("full");
    let run = |out: &Path, runs: &str, extra: &[&str]| {
        let mut args = vec![
            "monte-carlo",
            "paper-3.2",
            "--runs",
            runs,
            "--frames",
            "500",
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = boresight(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let console = run(&out, "60", &[]);
    assert!(console.contains("two-angle"), "{console}");
    for f in [
        "monte_carlo.json",
        "report.md",
        "draws.jsonl",
        "sigma_check.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let v = stats(&out);
    let closed_form = 0.1 * 3600.0 / (12.0f64 * 500.0).sqrt();
    for name in ["d_alpha", "d_beta"] {
        let p = parameter(&v, "two-angle", name);
        let scatter = p["scatter_arcsec"].as_f64().unwrap();
        // 3 standard errors of a 60-run sample std.
        assert!(
            (scatter / closed_form - 1.0).abs() < 0.28,
            "{name}: scatter {scatter} vs {closed_form}"
        );
        let ratio = p["ratio"].as_f64().unwrap();
        assert!((ratio - 1.0).abs() < 0.28, "{name}: ratio {ratio}");
        // The reference carries the noise's 0.05 degree mean: no bias against it (4 SE).
        let mean = p["mean_error_arcsec"].as_f64().unwrap();
        let se = p["mean_error_se_arcsec"].as_f64().unwrap();
        assert!(mean.abs() < 4.0 * se, "{name}: mean error {mean} +- {se}");
    }
    // An interrupted run (the first 25 runs), resumed to 60, gives the same statistics.
    let part = dir.join("part");
    run(&part, "60", &[]);
    std::fs::remove_file(part.join("monte_carlo.json")).unwrap();
    let draws = std::fs::read_to_string(part.join("draws.jsonl")).unwrap();
    let kept: String = draws
        .lines()
        .filter(|l| {
            let d: serde_json::Value = serde_json::from_str(l).unwrap();
            d["run"].as_u64().unwrap() < 25
        })
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(part.join("draws.jsonl"), kept).unwrap();
    let done: Vec<u64> = (0..25).collect();
    std::fs::write(
        part.join("runs_done.json"),
        serde_json::to_string(&done).unwrap(),
    )
    .unwrap();
    run(&part, "60", &["--resume"]);
    assert_eq!(stats(&part)["estimators"], v["estimators"]);
    // A different number of runs is refused on --resume; a non-empty folder without a flag.
    let o = boresight(&[
        "monte-carlo",
        "paper-3.2",
        "--runs",
        "61",
        "--frames",
        "500",
        "--out",
        part.to_str().unwrap(),
        "--resume",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = boresight(&["monte-carlo", "paper-3.2", "--out", part.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
}

#[test]
fn a_sweep_is_refused_with_a_reason() {
    let dir = scratch("mc-sweep");
    let o = boresight(&[
        "monte-carlo",
        "paper-3.1.3",
        "--runs",
        "2",
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(e.contains("changes from frame to frame"), "{e}");
}
