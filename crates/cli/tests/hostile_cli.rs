//! Hostile input through the built `boresight` binary (issue 15): endless and oversized inputs
//! under a memory limit, flag values outside their documented ranges, scenario values outside
//! theirs. Each case must end with a short error (exit 1, or 2 for a flag) naming what was
//! wrong: never a panic, an abort, or an allocation beyond the readers' bounds.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const SYSTEM: &str = "(\n    tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n    body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),\n)\n";

/// The address-space limit of the memory-bounded runs, KiB: 1.5 GiB. The largest reader bound
/// is 512 MiB (`FRAMES.json`, truth files); the binary and its thread stacks need a few
/// hundred MiB of address space. An unbounded reader on `/dev/zero` exceeds it within a second
/// and aborts ("memory allocation failed"), which these tests would see.
const ADDRESS_SPACE_KIB: u64 = 1536 * 1024;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("hostile-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs boresight with `args` under `ulimit -v` (through `sh`), in `cwd`.
fn limited(cwd: &Path, args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {ADDRESS_SPACE_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(env!("CARGO_BIN_EXE_boresight"))
        // Never the user's cache folder (crates/cli/src/database.rs).
        .env(
            "BORESIGHT_CACHE_DIR",
            concat!(env!("CARGO_TARGET_TMPDIR"), "/db-cache"),
        )
        .args(args)
        .current_dir(cwd)
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// Checks a failed run: the exit code, a short message containing every `needle`, no panic.
#[track_caller]
fn refused(out: &Output, code: i32, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    assert!(!err.contains("memory allocation"), "{err}");
    let lines = err.lines().filter(|l| !l.trim().is_empty()).count();
    assert!((1..=6).contains(&lines), "{lines} lines:\n{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in:\n{err}");
    }
    err
}

#[test]
fn endless_inputs_are_refused_within_the_memory_bound() {
    let dir = scratch("endless");
    fs::write(dir.join("system.ron"), SYSTEM).unwrap();
    let zero = "/dev/zero";
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "calibrate",
                "--system",
                zero,
                "--telemetry",
                zero,
                "--out",
                "c",
            ],
            "system file",
        ),
        (
            vec![
                "calibrate",
                "--system",
                "system.ron",
                "--telemetry",
                zero,
                "--out",
                "c",
            ],
            "longer than",
        ),
        (
            vec![
                "predict",
                "--calibration",
                zero,
                "--system",
                "system.ron",
                "--telemetry",
                zero,
                "--out",
                "p.csv",
            ],
            "calibration file",
        ),
        (vec!["identify", "--frames", zero], "FRAMES.json file"),
        (vec!["campaign", zero, "--out", "camp"], "scenario file"),
        (vec!["centroids", zero], "image"),
        (vec!["solve-image", zero], "image"),
        (
            vec!["split", "--telemetry", zero, "--seed", "1", "--out", "s"],
            "longer than",
        ),
        (
            vec![
                "evaluate",
                "--predictions",
                zero,
                "--truth",
                zero,
                "--out",
                "e",
            ],
            "longer than",
        ),
    ];
    for (args, needle) in cases {
        let out = limited(&dir, &args);
        refused(&out, 1, &[zero, needle]);
    }
}

#[test]
fn a_long_telemetry_line_is_refused_naming_it() {
    let dir = scratch("long-line");
    fs::write(dir.join("system.ron"), SYSTEM).unwrap();
    // 8 MB of a cell without a newline: refused at the 64 KiB line bound.
    let mut text = String::from(
        "time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,\
         camera_qw,camera_qx,camera_qy,camera_qz\n",
    );
    text.push_str(&"9".repeat(8 << 20));
    fs::write(dir.join("t.csv"), text).unwrap();
    let out = limited(
        &dir,
        &[
            "calibrate",
            "--system",
            "system.ron",
            "--telemetry",
            "t.csv",
            "--skip-bad-rows",
            "--out",
            "c",
        ],
    );
    refused(&out, 1, &["t.csv", "line 2", "longer than 65536 bytes"]);
}

#[test]
fn flag_values_outside_their_ranges_are_usage_errors_naming_the_flag() {
    let dir = scratch("flags");
    let cases: &[(&[&str], &str)] = &[
        (
            &["centroids", "x.png", "--threshold-sigma", "NaN"],
            "--threshold-sigma",
        ),
        (
            &["centroids", "x.png", "--threshold-sigma=-5"],
            "--threshold-sigma",
        ),
        (
            &["centroids", "x.png", "--window-sigma-px", "1e300"],
            "--window-sigma-px",
        ),
        (&["centroids", "x.png", "--fov-deg", "150"], "--fov-deg"),
        (&["centroids", "x.png", "--max-stars", "0"], "--max-stars"),
        (
            &["identify", "--frames", "f.json", "--epoch-year", "NaN"],
            "--epoch-year",
        ),
        (
            &["identify", "--frames", "f.json", "--epoch-year", "1e9"],
            "--epoch-year",
        ),
        (
            &["identify", "--frames", "f.json", "--sigma-px", "1e300"],
            "--sigma-px",
        ),
        (
            &["identify", "--frames", "f.json", "--scale-sigma", "5"],
            "--scale-sigma",
        ),
        (
            &["identify", "--frames", "f.json", "--prior-deg=-1"],
            "--prior-deg",
        ),
        (
            &["identify", "--frames", "f.json", "--mag-limit", "inf"],
            "--mag-limit",
        ),
        (
            &["solve-image", "x.png", "--fov-tolerance", "NaN"],
            "--fov-tolerance",
        ),
        (&["solve-image", "x.png", "--repeat", "0"], "--repeat"),
        (
            &[
                "calibrate",
                "--system",
                "s",
                "--telemetry",
                "t",
                "--sigma-px",
                "0",
            ],
            "--sigma-px",
        ),
        (&["catalog", "info", "--fov-deg", "1e-300x"], "--fov-deg"),
        (&["catalog", "info", "--epoch", "NaN"], "--epoch"),
        (&["campaign", "paper-3.1.1", "--threads", "0"], "--threads"),
        (&["monte-carlo", "paper-3.1.1", "--runs", "0"], "--runs"),
    ];
    for (args, flag) in cases {
        let out = limited(&dir, args);
        refused(&out, 2, &[flag]);
    }
}

#[test]
fn scenario_values_outside_their_ranges_are_refused_before_any_work() {
    let dir = scratch("scenario");
    let preset = include_str!("../../sim/presets/paper-3.1.1.ron");
    let cases = [
        ("epoch_year", "epoch_year: NaN,"),
        ("epoch_year", "epoch_year: 1e9,"),
    ];
    for (field, line) in cases {
        // The preset's closing parenthesis: the field added before it.
        let at = preset.rfind(')').unwrap();
        let text = format!("{}    {line}\n{}", &preset[..at], &preset[at..]);
        fs::write(dir.join("s.ron"), text).unwrap();
        let out = limited(&dir, &["campaign", "s.ron", "--out", "camp"]);
        refused(&out, 1, &["s.ron", field, "[1000, 3000]"]);
        assert!(!dir.join("camp").exists(), "{field}: work started");
    }
}

/// The per-frame work budget through the CLI (issue 15): frames of 200 centroids, uniform
/// over a 20 degree field (nothing to identify), at the widest centroid sigma the flags allow.
/// Before the match tests were budgeted, such frames took about 30 ms each in a 30 degree
/// field (docs/performance.md); now every frame ends `no_match` or `ambiguous`, its reason
/// saying that the budget stopped the search. (The time itself is measured in
/// docs/performance.md, not here.)
#[test]
fn crowded_frames_at_the_widest_sigma_end_on_the_work_budget() {
    let dir = scratch("work-budget");
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut uniform = || {
        // xorshift64*: a deterministic stream without a dependency.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    };
    let frames: Vec<String> = (0..3)
        .map(|id| {
            let centroids: Vec<String> = (0..200)
                .map(|_| format!("[{:.3}, {:.3}]", 1024.0 * uniform(), 1024.0 * uniform()))
                .collect();
            format!(r#"{{"id": {id}, "centroids": [{}]}}"#, centroids.join(", "))
        })
        .collect();
    let json = format!(
        r#"{{"fov_deg": 20.0, "width_px": 1024, "height_px": 1024, "frames": [{}]}}"#,
        frames.join(", ")
    );
    fs::write(dir.join("frames.json"), json).unwrap();
    let out = limited(
        &dir,
        &[
            "identify",
            "--frames",
            "frames.json",
            "--out",
            "r.jsonl",
            "--sigma-px",
            "10",
            "--max-sigma-px",
            "10",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let lines = fs::read_to_string(dir.join("r.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 3, "{lines}");
    for line in lines.lines() {
        assert!(
            line.contains(r#""status":"no_match""#) || line.contains(r#""status":"ambiguous""#),
            "{line}"
        );
        assert!(line.contains("work budget was spent"), "{line}");
    }
}

/// A FRAMES.json without frames: enough for `identify` to run to its output.
const EMPTY_FRAMES: &str = r#"{"fov_deg": 5.0, "width_px": 1024, "height_px": 1024, "frames": []}"#;

#[test]
fn an_output_is_never_an_input_a_device_or_a_users_tmp_file() {
    let dir = scratch("lost-files");
    fs::write(dir.join("system.ron"), SYSTEM).unwrap();
    fs::write(dir.join("t.csv"), "time_s\n").unwrap();
    fs::write(dir.join("cal.ron"), "()").unwrap();
    fs::write(dir.join("frames.json"), EMPTY_FRAMES).unwrap();
    fs::write(dir.join("image.png"), "not read").unwrap();
    // A hard link to an input is the input (same device and inode), whatever its name.
    fs::hard_link(dir.join("t.csv"), dir.join("hard.csv")).unwrap();
    let predict = |out: &str| {
        let args = [
            "predict",
            "--calibration",
            "cal.ron",
            "--system",
            "system.ron",
            "--telemetry",
            "t.csv",
            "--out",
            out,
            "--force",
        ];
        limited(&dir, &args)
    };
    for out in ["t.csv", "./t.csv", "hard.csv", "system.ron", "cal.ron"] {
        refused(&predict(out), 1, &["is the input"]);
    }
    let cases: &[(&[&str], &[&str])] = &[
        (
            &[
                "identify",
                "--frames",
                "frames.json",
                "--out",
                "frames.json",
            ],
            &["is the input", "--frames"],
        ),
        (
            &["centroids", "image.png", "--out", "image.png"],
            &["is the input"],
        ),
        (
            &["solve-image", "image.png", "--out", "./image.png"],
            &["is the input"],
        ),
        // A device is refused, not replaced (as root it was replaced by a regular file).
        (
            &["identify", "--frames", "frames.json", "--out", "/dev/null"],
            &["/dev/null", "not a regular file"],
        ),
    ];
    for (args, needles) in cases {
        let args: Vec<&str> = args.iter().copied().chain(["--force"]).collect();
        refused(&limited(&dir, &args), 1, needles);
    }
    for name in ["t.csv", "system.ron", "cal.ron", "frames.json", "image.png"] {
        assert!(
            fs::metadata(dir.join(name)).unwrap().len() > 0,
            "{name} damaged"
        );
    }
    // An output folder that cannot be made is found before the work (no "identified" line).
    let out = limited(
        &dir,
        &[
            "identify",
            "--frames",
            "frames.json",
            "--out",
            "/proc/none/y.jsonl",
        ],
    );
    let err = refused(&out, 1, &["/proc/none"]);
    assert!(!err.contains("identified"), "{err}");
    // The user's `<out>.tmp` (and `<out>.jsonl.tmp`) are never touched.
    fs::write(dir.join("ids.jsonl.tmp"), "mine").unwrap();
    fs::write(dir.join("ids.tmp"), "mine too").unwrap();
    let out = limited(
        &dir,
        &["identify", "--frames", "frames.json", "--out", "ids.jsonl"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        fs::read_to_string(dir.join("ids.jsonl.tmp")).unwrap(),
        "mine"
    );
    assert_eq!(fs::read_to_string(dir.join("ids.tmp")).unwrap(), "mine too");
    // A symbolic link as the output is written through: the link stays.
    std::os::unix::fs::symlink("real.jsonl", dir.join("link.jsonl")).unwrap();
    fs::write(dir.join("real.jsonl"), "old").unwrap();
    let out = limited(
        &dir,
        &[
            "identify",
            "--frames",
            "frames.json",
            "--out",
            "link.jsonl",
            "--force",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        fs::symlink_metadata(dir.join("link.jsonl"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(fs::read_to_string(dir.join("real.jsonl")).unwrap(), "");
    // No temporary file is left anywhere.
    let left: Vec<String> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn damaged_campaign_blocks_are_rerun_on_resume_and_refused_by_merge() {
    let dir = scratch("blocks");
    let run = |args: &[&str]| limited(&dir, args);
    let base = [
        "campaign",
        "paper-3.1.1",
        "--frames",
        "3000",
        "--threads",
        "2",
    ];
    let campaign = |extra: &[&str]| {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        limited(&dir, &args)
    };
    let out = campaign(&["--out", "whole"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let blocks = dir.join("whole/paper-3.1.1/blocks");
    let frames = fs::read(dir.join("whole/paper-3.1.1/frames.csv")).unwrap();
    let b = |k: u32, ext: &str| blocks.join(format!("{k:010}.{ext}"));
    // Truncate block 1, overwrite block 2 with block 0 (rows and checksum), leave a temporary.
    let one = fs::read(b(1, "csv")).unwrap();
    fs::write(b(1, "csv"), &one[..one.len() / 3]).unwrap();
    fs::copy(b(0, "csv"), b(2, "csv")).unwrap();
    fs::copy(b(0, "sum"), b(2, "sum")).unwrap();
    fs::write(blocks.join(".0000000002.csv.x1y2.tmp"), "half").unwrap();
    let out = campaign(&["--out", "whole", "--resume"]);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("0000000001.csv: damaged") && err.contains("running it again"),
        "{err}"
    );
    assert!(err.contains("0000000002.csv"), "{err}");
    assert!(err.contains("removed 1 temporary"), "{err}");
    assert_eq!(
        fs::read(dir.join("whole/paper-3.1.1/frames.csv")).unwrap(),
        frames
    );
    // merge: shards, one with a damaged block, is refused naming it.
    for i in ["0", "1"] {
        let (out_dir, shard) = (format!("shard{i}"), format!("{i}/2"));
        let out = campaign(&["--out", &out_dir, "--shard", &shard]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let shard_block = dir.join("shard1/paper-3.1.1/blocks/0000000001.csv");
    fs::write(&shard_block, "garbage\n").unwrap();
    let out = run(&[
        "merge",
        "shard0/paper-3.1.1",
        "shard1/paper-3.1.1",
        "--out",
        "merged",
    ]);
    refused(&out, 1, &["0000000001.csv", "damaged"]);
    assert!(!dir.join("merged/frames.csv").exists());
    // A block missing from every shard is named too.
    fs::remove_file(&shard_block).unwrap();
    let out = run(&[
        "merge",
        "shard0/paper-3.1.1",
        "shard1/paper-3.1.1",
        "--out",
        "merged2",
    ]);
    refused(&out, 1, &["0000000001.csv", "missing"]);
}
