//! Semantic fuzzing through the built `boresight` binary (issue 15, deliverable 7): well-formed
//! files with one value wrong in meaning (NaN, a swapped range, radians where degrees are meant,
//! a scalar-last or non-unit quaternion, a negative sigma, a repeated frame), given to each
//! command that reads them. Each run must end with exit code 1 (an error) or 3 (an implausible
//! fit, `crates/cli/src/gate.rs`), a message of a few lines that names the file and the field,
//! and no panic. The library readers' own case-by-case tests are in `tests/semantic/`.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A small export: the full chain, the camera attitude known.
const SCENARIO: &str = r#"(
    name: "semantic",
    frames: 120,
    seed: 5,
    attitude: Random,
    gimbal: Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0)),
    tracker_noise: (2.0, 2.0, 15.0),
    truth: Chain(base_arcsec: (120.0, -80.0, 200.0), nonorthogonality_arcsec: 45.0,
                 mounting_arcsec: (-300.0, 150.0, 600.0), encoder_offsets_arcsec: (1800.0, -900.0)),
    camera_attitude: Known(noise_arcsec: (2.0, 2.0, 30.0)),
)"#;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("semantic-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn boresight(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_boresight"))
        // Never the user's cache folder (crates/cli/src/database.rs).
        .env(
            "BORESIGHT_CACHE_DIR",
            concat!(env!("CARGO_TARGET_TMPDIR"), "/db-cache"),
        )
        .env("RUST_BACKTRACE", "1")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[track_caller]
fn ok(args: &[&str]) {
    let out = boresight(args);
    assert!(
        out.status.success(),
        "boresight {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Checks a refused run: exit `code`, at most 6 lines and 1,500 bytes on stderr, no panic,
/// every needle in the message.
#[track_caller]
fn refused(what: &str, args: &[&str], code: i32, needles: &[&str]) {
    let out = boresight(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{what}: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{what}: {err}"
    );
    let lines = err.lines().filter(|l| !l.trim().is_empty()).count();
    assert!(
        (1..=6).contains(&lines) && err.len() <= 1500,
        "{what}: {lines} lines, {} bytes:\n{err}",
        err.len()
    );
    for n in needles {
        assert!(err.contains(n), "{what}: {n:?} not in:\n{err}");
    }
}

/// `text` with the first `from` replaced by `to` (which must be there).
#[track_caller]
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from:?} not in the file");
    text.replacen(from, to, 1)
}

/// The export and a calibration of it: (system, telemetry, truth, calibration, predictions).
fn setup(dir: &Path) -> [PathBuf; 5] {
    let scenario = dir.join("scenario.ron");
    fs::write(&scenario, SCENARIO).unwrap();
    let export = dir.join("export");
    ok(&[
        "campaign",
        s(&scenario),
        "--out",
        s(&dir.join("campaign")),
        "--export-telemetry",
        s(&export),
    ]);
    let cal = dir.join("cal");
    let (system, telemetry) = (export.join("system.ron"), export.join("telemetry.csv"));
    ok(&[
        "calibrate",
        "--system",
        s(&system),
        "--telemetry",
        s(&telemetry),
        "--out",
        s(&cal),
    ]);
    let pred = dir.join("pred.csv");
    ok(&[
        "predict",
        "--calibration",
        s(&cal.join("calibration.ron")),
        "--system",
        s(&system),
        "--telemetry",
        s(&telemetry),
        "--out",
        s(&pred),
    ]);
    [
        system,
        telemetry,
        export.join("truth.ron"),
        cal.join("calibration.ron"),
        pred,
    ]
}

/// `calibrate` on a system file with one value of wrong meaning, `predict` on a calibration
/// file, `evaluate` on predictions and truth, `identify` on FRAMES.json, `campaign` on a
/// scenario: a short error naming file and field (exit 1), or exit 3 for a fit that the wrong
/// value makes implausible.
#[test]
fn each_command_refuses_files_of_wrong_meaning_naming_file_and_field() {
    let dir = scratch("commands");
    let [system, telemetry, truth, calibration, pred] = setup(&dir);
    let bad = |name: &str, text: &str| {
        let p = dir.join(name);
        fs::write(&p, text).unwrap();
        p
    };
    let out = |name: &str| dir.join("out").join(name);

    // calibrate: the system file.
    let sys = fs::read_to_string(&system).unwrap();
    let calibrate = |what: &str, sys_text: &str, code: i32, needles: &[&str]| {
        let p = bad("system.ron", sys_text);
        refused(
            what,
            &[
                "calibrate",
                "--system",
                s(&p),
                "--telemetry",
                s(&telemetry),
                "--out",
                s(&out(what)),
            ],
            code,
            needles,
        );
    };
    let q0 = sys
        .lines()
        .find(|l| l.trim_start().starts_with("tracker_to_body"))
        .unwrap()
        .to_owned();
    calibrate(
        "non-unit tracker_to_body",
        &edit(&sys, &q0, "    tracker_to_body: (1.1, 0.0, 0.0, 0.0),"),
        1,
        &["system.ron", "tracker_to_body", "norm"],
    );
    calibrate(
        "NaN tracker_to_body",
        &edit(&sys, &q0, "    tracker_to_body: (NaN, 0.0, 0.0, 0.0),"),
        1,
        &["system.ron", "tracker_to_body"],
    );
    let outer = sys
        .lines()
        .find(|l| l.trim_start().starts_with("outer_range_deg"))
        .unwrap()
        .to_owned();
    calibrate(
        "swapped outer range",
        &edit(&sys, &outer, "    outer_range_deg: (180.0, -180.0),"),
        1,
        &["system.ron", "outer_range_deg", "min < max"],
    );
    calibrate(
        "outer range in radians",
        &edit(
            &sys,
            &outer,
            "    outer_range_deg: (-3.141592653589793, 3.141592653589793),",
        ),
        1,
        &["telemetry.csv", "outer_deg", "range"],
    );
    calibrate(
        "huge gap factor",
        &edit(&sys, "stream_gap_factor: 3.0", "stream_gap_factor: 1e300"),
        1,
        &["system.ron", "stream_gap_factor"],
    );

    // predict: the calibration file.
    let cal = fs::read_to_string(&calibration).unwrap();
    let predict = |what: &str, cal_text: &str, code: i32, needles: &[&str]| {
        let p = bad("calibration.ron", cal_text);
        refused(
            what,
            &[
                "predict",
                "--calibration",
                s(&p),
                "--system",
                s(&system),
                "--telemetry",
                s(&telemetry),
                "--out",
                s(&out(&format!("{what}.csv"))),
            ],
            code,
            needles,
        );
    };
    let line_of = |text: &str, key: &str| {
        text.lines()
            .find(|l| l.trim_start().starts_with(key))
            .unwrap_or_else(|| panic!("no {key}"))
            .to_owned()
    };
    let l = line_of(&cal, "camera_factor");
    predict(
        "NaN camera factor",
        &edit(&cal, &l, "        camera_factor: NaN,"),
        1,
        &["calibration.ron", "camera_factor"],
    );
    predict(
        "negative tracker factor",
        &edit(
            &cal,
            &line_of(&cal, "tracker_factor"),
            "        tracker_factor: -1.0,",
        ),
        1,
        &["calibration.ron", "tracker_factor"],
    );
    let l = line_of(&cal, "tracker_to_body");
    predict(
        "scalar-last non-unit mount",
        &edit(&cal, &l, "    tracker_to_body: (0.0, 0.0, 0.0, 1.5),"),
        1,
        &["calibration.ron", "tracker_to_body"],
    );
    let l = line_of(&cal, "variance_factor");
    predict(
        "implausible variance factor",
        &edit(&cal, &l, "        variance_factor: Some(1e6),"),
        3,
        &["calibration.ron", "variance factor"],
    );

    // evaluate: predictions and truth.
    let p = fs::read_to_string(&pred).unwrap();
    let evaluate = |what: &str, pred_path: &Path, truth_path: &Path, needles: &[&str]| {
        refused(
            what,
            &[
                "evaluate",
                "--predictions",
                s(pred_path),
                "--truth",
                s(truth_path),
                "--out",
                s(&out(what)),
            ],
            1,
            needles,
        );
    };
    let row = p.lines().nth(2).unwrap();
    let mut cells: Vec<String> = row.split(',').map(str::to_owned).collect();
    let w = cells[1].clone();
    cells[1] = format!("{}", w.parse::<f64>().unwrap() * 1.01);
    let bad_pred = bad("pred_norm.csv", &edit(&p, row, &cells.join(",")));
    evaluate(
        "a predicted quaternion of norm 1.01",
        &bad_pred,
        &truth,
        &["pred_norm.csv", ":3", "camera_q"],
    );
    cells[1] = w;
    cells[5] = "-1".into();
    let bad_pred = bad("pred_sigma.csv", &edit(&p, row, &cells.join(",")));
    evaluate(
        "a negative sigma",
        &bad_pred,
        &truth,
        &["pred_sigma.csv", ":3", "boresight_sigma_arcsec"],
    );
    let t = fs::read_to_string(&truth).unwrap();
    let l = line_of(&t, "camera_ideal");
    let bad_truth = bad(
        "truth_nan.ron",
        &edit(&t, &l, "            camera_ideal: (NaN, 0.0, 0.0, 0.0),"),
    );
    evaluate(
        "a NaN truth attitude",
        &pred,
        &bad_truth,
        &["truth_nan.ron", "frame_id 0", "camera_ideal"],
    );
    let l = line_of(&t, "frame_id: 1,");
    let bad_truth = bad("truth_twice.ron", &edit(&t, &l, "            frame_id: 0,"));
    evaluate(
        "a truth frame given twice",
        &pred,
        &bad_truth,
        &["truth_twice.ron", "frame_id 0", "twice"],
    );

    // The truth's reader checks every value (issue 15): a true attitude that `--against
    // ideal` does not use, and a mount that evaluate never uses, were read.
    let l = line_of(&t, "camera_true");
    let bad_truth = bad(
        "truth_true.ron",
        &edit(&t, &l, "            camera_true: (2.0, 0.0, 0.0, 0.0),"),
    );
    evaluate(
        "a non-unit true attitude, scored against the ideal one",
        &pred,
        &bad_truth,
        &["truth_true.ron", "frame_id 0", "camera_true", "norm"],
    );
    let l = line_of(&t, "tracker_to_body");
    let bad_truth = bad(
        "truth_mount.ron",
        &edit(&t, &l, "    tracker_to_body: (0.0, 0.0, 0.0, 1.5),"),
    );
    evaluate(
        "a non-unit mount in the truth",
        &pred,
        &bad_truth,
        &["truth_mount.ron", "tracker_to_body"],
    );

    // identify: FRAMES.json.
    let frames = r#"{"fov_deg": 5.0, "width_px": 1024, "height_px": 1024,
  "frames": [{"id": 1, "centroids": [[512.0, 512.0], [100.0, 200.0]]}]}"#;
    let identify = |what: &str, text: &str, needles: &[&str]| {
        let p = bad("FRAMES.json", text);
        refused(
            what,
            &[
                "identify",
                "--frames",
                s(&p),
                "--out",
                s(&out(&format!("{what}.jsonl"))),
            ],
            1,
            needles,
        );
    };
    identify(
        "fov in radians where degrees",
        &frames.replace("\"fov_deg\": 5.0", "\"fov_deg\": 0.0"),
        &["FRAMES.json", "fov_deg"],
    );
    identify(
        "fov beyond the widest",
        &frames.replace("\"fov_deg\": 5.0", "\"fov_deg\": 286.5"),
        &["FRAMES.json", "fov_deg", "120"],
    );
    identify(
        "no width",
        &frames.replace("\"width_px\": 1024", "\"width_px\": 0"),
        &["FRAMES.json", "width_px"],
    );
    identify(
        "a negative height",
        &frames.replace("\"height_px\": 1024", "\"height_px\": -1024"),
        &["FRAMES.json", "height_px"],
    );

    // campaign: the scenario.
    let campaign = |what: &str, text: &str, needles: &[&str]| {
        let p = bad("scenario.ron", text);
        refused(
            what,
            &["campaign", s(&p), "--out", s(&out(what))],
            1,
            needles,
        );
    };
    campaign(
        "an image side beyond the limit",
        &SCENARIO.replace(
            "seed: 5,",
            "seed: 5,\n    camera: (fov_deg: 5.0, width_px: 16385, height_px: 16, mag_limit: 6.5, centroid_sigma_px: 0.1, mag_sigma: 0.2, drop_fraction: 0.0, false_stars_per_frame: 0.0),",
        ),
        &["scenario.ron", "width_px", "16384"],
    );
    campaign(
        "a swapped gimbal range",
        &SCENARIO.replace("outer_deg: (-90.0, 90.0)", "outer_deg: (90.0, -90.0)"),
        &["scenario.ron", "outer_deg"],
    );
    campaign(
        "a NaN misalignment",
        &SCENARIO.replace(
            "nonorthogonality_arcsec: 45.0",
            "nonorthogonality_arcsec: NaN",
        ),
        &["scenario.ron", "nonorthogonality_arcsec"],
    );
    let _ = fs::remove_dir_all(&dir);
}
