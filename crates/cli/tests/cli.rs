//! Command-line errors as a user sees them: the built `boresight` binary (`CARGO_BIN_EXE_boresight`,
//! which Cargo builds for this package's integration tests) run on bad input. Every error is a
//! few lines on stderr naming the file (and, for text formats, the line and field) and what
//! was expected; the exit code is non-zero; no panic message or backtrace reaches the user,
//! even with `RUST_BACKTRACE=1`.

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A scratch folder for this test's files (under the target dir, removed first).
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs boresight with `args`; returns stderr after checking the exit code and the hygiene.
#[track_caller]
fn fails(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_boresight"))
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    println!("boresight {}:\n{stderr}", args.join(" "));
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!stderr.contains("panicked at"), "{stderr}");
    assert!(!stderr.contains("stack backtrace"), "{stderr}");
    assert!(!stderr.contains("RUST_BACKTRACE"), "{stderr}");
    // One or a few lines (clap's usage errors are the longest: 5).
    let lines = stderr.lines().filter(|l| !l.trim().is_empty()).count();
    assert!((1..=6).contains(&lines), "{lines} lines:\n{stderr}");
    stderr
}

#[test]
fn campaign_with_a_bad_scenario_file_names_file_line_and_field() {
    let dir = scratch("cli-campaign");
    let file = dir.join("bad.ron");
    let preset = include_str!("../../sim/presets/paper-3.1.1.ron");
    // The first numeric value made a word.
    let bad = preset.replacen("frames: ", "frames: many", 1);
    assert_ne!(bad, preset, "the preset has a frames field");
    std::fs::write(&file, &bad).unwrap();
    let line = bad
        .lines()
        .position(|l| l.contains("frames: many"))
        .unwrap()
        + 1;
    let out = dir.join("out");
    let e = fails(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(e.contains("bad.ron") && e.contains("field `frames`"), "{e}");
    assert!(
        e.contains(&format!(":{line}:")) || e.contains(&format!("line {line}")),
        "{e}"
    );
}

#[test]
fn centroids_on_a_non_image_names_the_file() {
    let dir = scratch("cli-centroids");
    let file = dir.join("notes.tiff");
    std::fs::write(&file, "this is not an image\n").unwrap();
    let e = fails(&["centroids", file.to_str().unwrap()]);
    assert!(e.contains("notes.tiff") && e.contains("PNG or TIFF"), "{e}");
    let e = fails(&["centroids", dir.join("missing.png").to_str().unwrap()]);
    assert!(e.contains("missing.png"), "{e}");
}

#[test]
fn identify_on_a_bad_frames_file_names_file_line_and_field() {
    let dir = scratch("cli-identify");
    let file = dir.join("frames.json");
    std::fs::write(
        &file,
        "{\n  \"fov_deg\": 11.4,\n  \"width_px\": \"wide\",\n  \"height_px\": 768,\n  \"frames\": []\n}\n",
    )
    .unwrap();
    let e = fails(&["identify", "--frames", file.to_str().unwrap()]);
    assert!(
        e.contains("frames.json:3:") && e.contains("width_px"),
        "{e}"
    );
    // A value out of range, named by its field.
    std::fs::write(
        &file,
        "{\"fov_deg\": -3, \"width_px\": 1024, \"height_px\": 768, \"frames\": []}",
    )
    .unwrap();
    let e = fails(&["identify", "--frames", file.to_str().unwrap()]);
    assert!(e.contains("frames.json") && e.contains("fov_deg"), "{e}");
}

#[test]
fn solve_image_on_garbage_and_bad_flags() {
    let dir = scratch("cli-solve-image");
    let file = dir.join("garbage.png");
    // A PNG signature followed by garbage.
    let mut bytes = b"\x89PNG\r\n\x1a\n".to_vec();
    bytes.extend((0..500u32).map(|i| (i * 7919 % 251) as u8));
    std::fs::write(&file, &bytes).unwrap();
    let e = fails(&["solve-image", file.to_str().unwrap()]);
    assert!(e.contains("garbage.png") && e.contains("decode"), "{e}");
    let e = fails(&["solve-image", file.to_str().unwrap(), "--fov-deg", "abc"]);
    assert!(e.contains("--fov-deg"), "{e}");
    let e = fails(&["solve-image", file.to_str().unwrap(), "--fov-deg", "-5"]);
    assert!(e.contains("--fov-deg -5") && e.contains("expected"), "{e}");
    let e = fails(&["no-such-command"]);
    assert!(e.contains("no-such-command"), "{e}");
}
