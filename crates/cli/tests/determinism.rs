//! Same answer every time: a campaign's outputs are byte-identical whatever the thread count,
//! when run as shards and merged, and when killed mid-run and resumed.
//!
//! These tests run the real `boresight` binary (`CARGO_BIN_EXE_boresight`) on the `beyond` preset
//! (lost-in-space identification, the full chain model, every noise source), so they cover the
//! whole per-frame pipeline and the summary, report and plots written from `frames.csv`.
//! The one output that is not compared is `timing.json` (wall-clock figures, documented as
//! the campaign's only non-deterministic file), along with temporary files of a killed writer
//! (dot-files, never read).

// Test helpers outside `#[test]` functions unwrap too: a failure here is a test failure.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The `beyond` preset, the most demanding of the bundled campaigns.
fn preset() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/presets/beyond.ron")
}

/// A fresh, empty scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "boresight-determinism-{name}-{}",
        std::process::id()
    ));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn boresight() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_boresight"));
    // Never the user's cache folder (crates/cli/src/database.rs).
    c.env(
        "BORESIGHT_CACHE_DIR",
        concat!(env!("CARGO_TARGET_TMPDIR"), "/db-cache"),
    );
    // Plain progress lines, no terminal handling.
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

/// Runs `boresight` with `args` and asserts success, printing its stderr if it failed.
fn run(args: &[&str]) {
    let out = boresight().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "boresight {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every compared output file of a campaign folder, by path relative to it.
fn outputs(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if path.is_dir() {
                walk(root, &path, out);
            } else if !name.starts_with('.') && name != "timing.json" {
                let rel = path.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Asserts two campaign folders hold the same files with the same bytes.
fn assert_same(a: &Path, b: &Path, what: &str) {
    let (fa, fb) = (outputs(a), outputs(b));
    let names = |m: &BTreeMap<PathBuf, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "{what}: different file sets");
    for (path, bytes) in &fa {
        assert!(
            fb[path] == *bytes,
            "{what}: {} differs ({} vs {} bytes)",
            path.display(),
            bytes.len(),
            fb[path].len()
        );
    }
    // The comparison must have compared something real: frames.csv, the summaries, the report.
    for must in ["frames.csv", "summary.json", "summary.ron", "report.md"] {
        assert!(fa.contains_key(Path::new(must)), "{what}: no {must}");
    }
}

#[test]
#[ignore = "slow: five runs of a 5,000-frame lost-in-space campaign through the boresight binary"]
fn outputs_are_identical_across_thread_counts_and_shard_merge() {
    let root = scratch("threads");
    let preset = preset();
    let preset = preset.to_str().unwrap();
    // 5,000 frames: four full blocks of 1,024 and a partial one, so that blocks really run in
    // parallel and the shards get uneven shares.
    let frames = "5000";
    let out = |name: &str| root.join(name).to_string_lossy().into_owned();
    run(&[
        "campaign",
        preset,
        "--frames",
        frames,
        "--threads",
        "1",
        "--out",
        &out("t1"),
    ]);
    run(&[
        "campaign",
        preset,
        "--frames",
        frames,
        "--threads",
        "2",
        "--out",
        &out("t2"),
    ]);
    for shard in ["0/2", "1/2"] {
        let dir = out(&format!("shard{}", &shard[..1]));
        run(&[
            "campaign", preset, "--frames", frames, "--shard", shard, "--out", &dir,
        ]);
    }
    run(&[
        "merge",
        &format!("{}/beyond", out("shard0")),
        &format!("{}/beyond", out("shard1")),
        "--out",
        &format!("{}/beyond", out("merged")),
    ]);
    let t1 = root.join("t1/beyond");
    // Sanity: the campaign ran all frames (header plus one row each).
    let rows = fs::read_to_string(t1.join("frames.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 5001);
    assert_same(&t1, &root.join("t2/beyond"), "--threads 1 vs --threads 2");
    assert_same(
        &t1,
        &root.join("merged/beyond"),
        "single run vs shard 0/2 + 1/2 merged",
    );
    let _ = fs::remove_dir_all(&root);
}

#[test]
#[ignore = "slow: a 102,400-frame campaign run whole, then killed mid-run and resumed"]
fn a_killed_and_resumed_campaign_equals_an_uninterrupted_one() {
    let root = scratch("resume");
    let preset = preset();
    let preset = preset.to_str().unwrap();
    // 100 blocks: long enough (seconds) that the kill lands mid-run.
    let frames = "102400";
    let whole = root.join("whole").to_string_lossy().into_owned();
    let killed = root.join("killed").to_string_lossy().into_owned();
    run(&["campaign", preset, "--frames", frames, "--out", &whole]);

    let mut child = boresight()
        .args(["campaign", preset, "--frames", frames, "--out", &killed])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let blocks = root.join("killed/beyond/blocks");
    let count = |dir: &Path| -> usize {
        fs::read_dir(dir).map_or(0, |d| {
            d.filter(|e| {
                let name = e
                    .as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .into_owned();
                !name.starts_with('.') && name.ends_with(".sum")
            })
            .count()
        })
    };
    // Wait until a few blocks are done, then kill the process without warning (SIGKILL).
    let started = Instant::now();
    while count(&blocks) < 3 {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no blocks after 120 s"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the kill"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done_before = count(&blocks);
    assert!(
        (3..100).contains(&done_before),
        "{done_before} of 100 blocks at the kill: not mid-run"
    );
    assert!(
        !root.join("killed/beyond/frames.csv").exists(),
        "a killed run must not leave frames.csv"
    );
    // Every written block is complete (atomic writes): 1,024 rows each. A block is finished
    // when its sum is written after its rows (blocks.rs); a kill between the two leaves rows
    // without a sum, which --resume may redo, so only blocks with a sum must stay untouched.
    let first = blocks.join("0000000000.csv");
    let first_bytes = fs::read(&first).ok();
    let mut kept = BTreeMap::new();
    for entry in fs::read_dir(&blocks).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with('.') && name.ends_with(".csv") {
            let text = fs::read_to_string(&path).unwrap();
            assert_eq!(
                text.lines().count(),
                1024,
                "{} is truncated",
                path.display()
            );
        }
        if !name.starts_with('.') && name.ends_with(".sum") {
            let path = path.with_extension("csv");
            assert!(path.exists(), "a sum without its rows: {}", path.display());
            kept.insert(
                path.clone(),
                fs::metadata(&path).unwrap().modified().unwrap(),
            );
        }
    }

    run(&[
        "campaign", preset, "--frames", frames, "--out", &killed, "--resume",
    ]);
    // Resume did not redo finished work: the blocks kept from the killed run are untouched.
    for (path, modified) in &kept {
        assert_eq!(
            fs::metadata(path).unwrap().modified().unwrap(),
            *modified,
            "{} was rewritten by --resume",
            path.display()
        );
    }
    if let Some(bytes) = first_bytes {
        assert_eq!(fs::read(&first).unwrap(), bytes);
    }
    assert_same(
        &root.join("whole/beyond"),
        &root.join("killed/beyond"),
        "uninterrupted vs killed and resumed",
    );
    let _ = fs::remove_dir_all(&root);
}
