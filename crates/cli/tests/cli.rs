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
        // Never the user's cache folder (crates/cli/src/database.rs).
        .env(
            "BORESIGHT_CACHE_DIR",
            concat!(env!("CARGO_TARGET_TMPDIR"), "/db-cache"),
        )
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
    assert!(
        e.contains("--fov-deg") && e.contains("expected a finite number in (0, 120)"),
        "{e}"
    );
    let e = fails(&["no-such-command"]);
    assert!(e.contains("no-such-command"), "{e}");
}

// ----- the output policy, presets, version -------------------------------------------------

/// The workspace root (this package is `crates/cli`).
fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs boresight in `cwd` with `args`.
fn run_in(cwd: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_boresight"))
        // Never the user's cache folder (crates/cli/src/database.rs).
        .env(
            "BORESIGHT_CACHE_DIR",
            concat!(env!("CARGO_TARGET_TMPDIR"), "/db-cache"),
        )
        .args(args)
        .current_dir(cwd)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap()
}

#[track_caller]
fn ok_in(cwd: &Path, args: &[&str]) -> String {
    let out = run_in(cwd, args);
    assert!(
        out.status.success(),
        "boresight {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs a command in `cwd` that must fail with exit code 1; returns its stderr.
#[track_caller]
fn fails_in(cwd: &Path, args: &[&str]) -> String {
    let out = run_in(cwd, args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{args:?}:\n{stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    stderr
}

/// The modification time of `path`, if it exists.
fn modified(path: &Path) -> Option<std::time::SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

#[test]
fn version_prints_the_workspace_version() {
    let dir = scratch("cli-version");
    let out = ok_in(&dir, &["--version"]);
    assert_eq!(out, "boresight 0.1.0\n");
    assert_eq!(env!("CARGO_PKG_VERSION"), "0.1.0");
    // The help documents the exit codes and the output policy.
    let help = ok_in(&dir, &["--help"]);
    for want in [
        "Exit codes: 0 success; 1 error",
        "2 usage error",
        "./boresight-out/",
    ] {
        assert!(help.contains(want), "{want}:\n{help}");
    }
    // A usage error is clap's exit code 2; an error of ours is 1.
    assert_eq!(
        run_in(&dir, &["campaign", "--frames", "x"]).status.code(),
        Some(2)
    );
    fails_in(&dir, &["campaign", "no-such-preset"]);
}

#[test]
fn presets_by_name_and_list() {
    let dir = scratch("cli-presets");
    let list = ok_in(&dir, &["campaign", "--list"]);
    let names: Vec<&str> = list
        .lines()
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "paper-3.1.1",
            "paper-3.1.2",
            "paper-3.1.3",
            "paper-3.2",
            "paper-3.3.1",
            "paper-3.3.2",
            "beyond",
            "beyond-time"
        ]
    );
    assert!(
        list.lines().all(|l| l.split_whitespace().count() > 3),
        "{list}"
    );
    // A bare preset name, with and without `.ron`, in a folder where no such file exists.
    ok_in(
        &dir,
        &["campaign", "paper-3.1.1", "--frames", "30", "--out", "a"],
    );
    assert!(dir.join("a/paper-3.1.1/summary.json").exists());
    ok_in(
        &dir,
        &["campaign", "paper-3.2.ron", "--frames", "30", "--out", "b"],
    );
    assert!(dir.join("b/paper-3.2/summary.json").exists());
    // A path that exists wins over the preset of the same name.
    let mine = include_str!("../../sim/presets/paper-3.1.1.ron").replacen(
        "name: \"paper-3.1.1\"",
        "name: \"mine\"",
        1,
    );
    assert!(mine.contains("\"mine\""));
    std::fs::write(dir.join("paper-3.1.1.ron"), mine).unwrap();
    ok_in(
        &dir,
        &[
            "campaign",
            "paper-3.1.1.ron",
            "--frames",
            "30",
            "--out",
            "c",
        ],
    );
    assert!(dir.join("c/mine/summary.json").exists());
    assert!(!dir.join("c/paper-3.1.1").exists());
    // An unknown name lists the presets.
    let e = fails_in(&dir, &["campaign", "paper-9"]);
    assert!(
        e.contains("paper-9") && e.contains("paper-3.3.1") && e.contains("beyond"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn default_outputs_go_under_the_current_folder_and_the_build_tree_is_untouched() {
    let dir = scratch("cli-default-out");
    let old_default = workspace().join("target/campaign");
    let reproduction = workspace().join("docs/reproduction.md");
    let before = (
        modified(&old_default),
        std::fs::read(&reproduction).unwrap(),
        modified(&reproduction),
    );
    // No scenario: every preset (20 frames each), which once rewrote docs/reproduction.md.
    let out = ok_in(&dir, &["campaign", "--frames", "20"]);
    assert!(out.contains("outputs: boresight-out/campaign"), "{out}");
    for name in ["paper-3.1.1", "paper-3.3.2", "beyond"] {
        let frames = dir
            .join("boresight-out/campaign")
            .join(name)
            .join("frames.csv");
        // A header and 20 rows.
        assert_eq!(
            std::fs::read_to_string(&frames).unwrap().lines().count(),
            21,
            "{name}"
        );
    }
    let after = (
        modified(&old_default),
        std::fs::read(&reproduction).unwrap(),
        modified(&reproduction),
    );
    assert!(
        before == after,
        "the build tree or docs/reproduction.md changed"
    );
    // Again: refused, the folder is not empty; --force and --resume write over it.
    let e = fails_in(&dir, &["campaign", "paper-3.1.1", "--frames", "20"]);
    assert!(e.contains("not empty") && e.contains("--force"), "{e}");
    assert!(e.contains("boresight-out/campaign/paper-3.1.1"), "{e}");
    ok_in(
        &dir,
        &["campaign", "paper-3.1.1", "--frames", "20", "--force"],
    );
    ok_in(
        &dir,
        &["campaign", "paper-3.1.1", "--frames", "20", "--resume"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_output_that_is_an_input_is_refused_and_the_input_kept() {
    let dir = scratch("cli-out-is-input");
    let scenario = dir.join("s.ron");
    let text = include_str!("../../sim/presets/paper-3.1.1.ron");
    std::fs::write(&scenario, text).unwrap();
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    // campaign's export folder, and solve-image's --out, onto an input.
    let e = fails_in(
        &dir,
        &[
            "campaign",
            "s.ron",
            "--frames",
            "20",
            "--export-telemetry",
            "./s.ron",
            "--force",
        ],
    );
    assert!(e.contains("is the input") && e.contains("s.ron"), "{e}");
    let e = fails_in(
        &dir,
        &["solve-image", "s.ron", "--out", "./sub/../s.ron", "--force"],
    );
    assert!(e.contains("is the input") && e.contains("s.ron"), "{e}");
    assert_eq!(std::fs::read_to_string(&scenario).unwrap(), text);
    let _ = std::fs::remove_dir_all(&dir);
}
