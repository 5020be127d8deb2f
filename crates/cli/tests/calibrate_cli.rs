//! The telemetry commands as a user runs them: `campaign --export-telemetry`, `calibrate`,
//! `predict`, on the built `boresight` binary (`CARGO_BIN_EXE_boresight`), and their error output.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use nalgebra::{Quaternion, UnitQuaternion};

/// A fast scenario: the full chain, the camera attitude known with a star camera's noise.
const SCENARIO: &str = r#"(
    name: "cli-telemetry",
    frames: 400,
    seed: 21,
    attitude: Random,
    gimbal: Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0)),
    tracker_noise: (2.0, 2.0, 15.0),
    truth: Chain(base_arcsec: (120.0, -80.0, 200.0), nonorthogonality_arcsec: 45.0,
                 mounting_arcsec: (-300.0, 150.0, 600.0), encoder_offsets_arcsec: (1800.0, -900.0)),
    camera_attitude: Known(noise_arcsec: (2.0, 2.0, 30.0)),
)"#;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "boresight-calibrate-cli-{name}-{}",
        std::process::id()
    ));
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
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = boresight(args);
    assert!(
        out.status.success(),
        "boresight {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs a command that must fail; returns its stderr after checking it is a short message.
fn fails(args: &[&str]) -> String {
    let out = boresight(args);
    assert!(!out.status.success(), "boresight {args:?} succeeded");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        err.lines().count() <= 4,
        "more than a few lines for {args:?}:\n{err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The arguments of `predict --calibration C --system S --telemetry T --out O`.
fn predict_args<'a>(
    calibration: &'a Path,
    system: &'a Path,
    telemetry: &'a Path,
    out: &'a Path,
) -> [&'a str; 9] {
    [
        "predict",
        "--calibration",
        s(calibration),
        "--system",
        s(system),
        "--telemetry",
        s(telemetry),
        "--out",
        s(out),
    ]
}

/// Per row of the predictions file `pred`, the rotation vector (camera frame, arcsec) of the
/// predicted camera times the inverse of the truth file's ideal camera of the same frame.
fn prediction_errors_arcsec(pred: &Path, truth: &Path) -> Vec<nalgebra::Vector3<f64>> {
    let truth = boresight_sim::export::TruthFile::parse(
        &fs::read_to_string(truth).unwrap(),
        &truth.display().to_string(),
    )
    .unwrap();
    let q = |w: f64, x: f64, y: f64, z: f64| {
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
    };
    fs::read_to_string(pred)
        .unwrap()
        .lines()
        .skip(1)
        .map(|line| {
            let c: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
            let t = truth
                .frames
                .iter()
                .find(|f| f.frame_id == c[0] as u64)
                .unwrap();
            let (w, x, y, z) = t.camera_ideal;
            (q(c[1], c[2], c[3], c[4]) * q(w, x, y, z).inverse()).scaled_axis()
                * (180.0 * 3600.0 / std::f64::consts::PI)
        })
        .collect()
}

/// Runs the scenario with `--export-telemetry`; returns the export folder.
fn export_campaign(dir: &Path) -> PathBuf {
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
    export
}

/// `--frames`: the camera cells of the first 40 rows are emptied, and a FRAMES.json holds
/// their centroids, simulated at the true camera attitude (truth.ron) on the real sky. The
/// command identifies them with the predicted attitude as the prior cone and uses them.
#[test]
fn frames_fill_in_rows_without_a_camera_solution() {
    use boresight_detector::frames_file::{FrameEntry, FramesFile};
    use boresight_detector::{CentroidSimParams, CentroidSimulator, Photometry, SkyView};
    use boresight_frames::Rotation;
    use rand::SeedableRng;

    let dir = scratch("frames");
    let export = export_campaign(&dir);
    let truth = boresight_sim::export::TruthFile::parse(
        &fs::read_to_string(export.join("truth.ron")).unwrap(),
        "truth.ron",
    )
    .unwrap();
    let catalog = boresight_catalog::Catalog::bundled().unwrap();
    let key = boresight_sim::sky::SkyKey::new(&Default::default(), 2025.0);
    let sky = boresight_sim::sky::Sky::build(&catalog, key).unwrap();
    let view = SkyView::new(sky.camera, Photometry::paper()).unwrap();
    let mut sim = CentroidSimulator::new(view, &sky.index, CentroidSimParams::paper()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let text = fs::read_to_string(export.join("telemetry.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let header = lines.iter().position(|l| l.starts_with("time_s")).unwrap();
    let names: Vec<String> = lines[header].split(',').map(str::to_owned).collect();
    let camera_cells: Vec<usize> = (0..names.len())
        .filter(|&i| names[i].starts_with("camera_"))
        .collect();
    let mut frames = Vec::new();
    for (k, t) in truth.frames.iter().take(40).enumerate() {
        let line = &mut lines[header + 1 + k];
        let mut cells: Vec<String> = line.split(',').map(str::to_owned).collect();
        assert_eq!(cells[1], t.frame_id.to_string());
        for &i in &camera_cells {
            cells[i].clear();
        }
        *line = cells.join(",");
        let q = t.camera_true;
        let camera = Rotation::from_wxyz([q.0, q.1, q.2, q.3]).unwrap();
        let frame = sim.simulate(&camera, &mut rng);
        frames.push(FrameEntry {
            id: t.frame_id,
            centroids: frame.centroids.iter().map(|c| c.pixel).collect(),
            flux: Some(
                frame
                    .centroids
                    .iter()
                    .map(|c| 10f64.powf(-0.4 * c.mag))
                    .collect(),
            ),
            prior_q: None,
            truth: None,
            time: None,
            exposure_s: None,
        });
    }
    let telemetry = dir.join("partial.csv");
    fs::write(&telemetry, lines.join("\n")).unwrap();
    let frames_file = FramesFile {
        fov_deg: 5.0,
        width_px: 1024,
        height_px: 1024,
        epoch_year: Some(2025.0),
        frames,
    };
    let frames_path = dir.join("frames.json");
    fs::write(&frames_path, frames_file.to_json_string()).unwrap();
    let system = export.join("system.ron");
    let calibrate = |out: &Path, flags: &[&str]| {
        let mut args = vec![
            "calibrate",
            "--system",
            s(&system),
            "--telemetry",
            s(&telemetry),
            "--frames",
            s(&frames_path),
            "--out",
            s(out),
        ];
        args.extend_from_slice(flags);
        boresight(&args)
    };
    let out = dir.join("cal");
    let run = calibrate(&out, &[]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    // About 70 % of 5 degree fields hold 3 or more stars to V 6.5 (docs/sky.md): at least 20 of
    // the 40 are identified.
    let solved: usize = stderr
        .lines()
        .find_map(|l| l.strip_prefix("identified "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(solved >= 20, "{stderr}");
    eprintln!("--frames: {solved} of 40 rows identified");
    let report = fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains(&format!("{solved} of 40 frames solved")),
        "{report}"
    );
    // The noise, pooled by default: stderr and the report say what was pooled or why not (40
    // frames of 5 degrees may give fewer than the 100 degrees of freedom a pool needs).
    let noise = stderr
        .lines()
        .find(|l| l.starts_with("centroid noise"))
        .unwrap_or_else(|| panic!("no noise line: {stderr}"));
    assert!(
        noise.starts_with("centroid noise pooled over")
            || noise.starts_with("centroid noise not pooled: fewer than 100"),
        "{noise}"
    );
    assert!(report.contains(&format!("Noise: {noise}.")), "{report}");
    // `--no-pool-noise`: each frame alone at --sigma-px, and said so.
    let alone = dir.join("cal-alone");
    let run = calibrate(&alone, &["--no-pool-noise"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let said = "centroid noise not pooled (--no-pool-noise): every frame at the given 0.1 px";
    assert!(stderr.contains(said), "{stderr}");
    let report = fs::read_to_string(alone.join("report.md")).unwrap();
    assert!(report.contains(said), "{report}");
    // The identified frames are used: rows with a camera solution = 360 + solved.
    let summary = String::from_utf8_lossy(&run.stdout);
    assert!(
        summary.contains(&format!("{} with a camera", 360 + solved)),
        "{summary}"
    );
    let _ = fs::remove_dir_all(&dir);
}

// A 400-frame campaign with a known camera, calibrate and predict: under a second.
#[test]
fn export_calibrate_predict_and_errors() {
    let dir = scratch("main");
    let export = export_campaign(&dir);
    let (system, telemetry) = (export.join("system.ron"), export.join("telemetry.csv"));
    assert!(export.join("truth.ron").exists());
    let out = dir.join("cal");
    let summary = ok(&[
        "calibrate",
        "--system",
        s(&system),
        "--telemetry",
        s(&telemetry),
        "--out",
        s(&out),
    ]);
    assert!(summary.contains("observability: full"), "{summary}");
    for file in [
        "calibration.ron",
        "report.md",
        "residuals_time.svg",
        "residuals_histogram.png",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    let pred = dir.join("pred.csv");
    ok(&predict_args(
        &out.join("calibration.ron"),
        &system,
        &telemetry,
        &pred,
    ));
    // A header and one line per row.
    let rows = fs::read_to_string(&telemetry)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .count();
    assert_eq!(fs::read_to_string(&pred).unwrap().lines().count(), rows);
    // And the predictions are the truth: against each row's ideal camera (the injected chain
    // at the row's own tracker and encoders, `truth.ron`), the boresight error is within 1.5
    // arcsec RMS (400 frames with 2 arcsec tracker and camera noise calibrate the chain to
    // about 0.4 arcsec) and no row is off by more than 3 arcsec.
    let errors = prediction_errors_arcsec(&pred, &export.join("truth.ron"));
    assert_eq!(errors.len(), rows - 1);
    let boresight: Vec<f64> = errors.iter().map(|v| v.x.hypot(v.y)).collect();
    let rms = (boresight.iter().map(|b| b * b).sum::<f64>() / boresight.len() as f64).sqrt();
    let worst = boresight.iter().copied().fold(0.0, f64::max);
    println!("predict against the truth: boresight RMS {rms:.3} arcsec, worst {worst:.3}");
    assert!(rms < 1.5 && worst < 3.0, "RMS {rms} arcsec, worst {worst}");

    // A bad row: the error names file, line, column and value, in a few lines.
    let text = fs::read_to_string(&telemetry).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let header = lines.iter().position(|l| l.starts_with("time_s")).unwrap();
    let outer = lines[header]
        .split(',')
        .position(|c| c == "outer_deg")
        .unwrap();
    let mut cells: Vec<String> = lines[header + 5].split(',').map(str::to_owned).collect();
    cells[outer] = "north".into();
    lines[header + 5] = cells.join(",");
    let bad = dir.join("bad.csv");
    fs::write(&bad, lines.join("\n")).unwrap();
    let bad_out = dir.join("bad");
    let args = [
        "calibrate",
        "--system",
        s(&system),
        "--telemetry",
        s(&bad),
        "--out",
        s(&bad_out),
    ];
    let err = fails(&args);
    let want = format!(
        "{}:{}: column `outer_deg`: value `north`: expected a number",
        s(&bad),
        header + 6
    );
    assert!(err.contains(&want), "{err}");
    // With --skip-bad-rows it runs, and counts the row.
    let mut skip = args.to_vec();
    skip.push("--skip-bad-rows");
    let summary = ok(&skip);
    assert!(summary.contains("1 bad rows skipped"), "{summary}");
    // A missing file and a bad model name are short errors too.
    fails(&[
        "calibrate",
        "--system",
        "nowhere.ron",
        "--telemetry",
        s(&telemetry),
    ]);
    fails(&[
        "calibrate",
        "--system",
        s(&system),
        "--telemetry",
        s(&telemetry),
        "--model",
        "best",
    ]);
    let _ = fs::remove_dir_all(&dir);
}

fn boresight_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_boresight"))
        // Never the user's cache folder (crates/cli/src/database.rs).
        .env(
            "BORESIGHT_CACHE_DIR",
            concat!(env!("CARGO_TARGET_TMPDIR"), "/db-cache"),
        )
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// Data rows of a telemetry file: the lines after the header that are not comments.
fn data_rows(text: &str) -> Vec<&str> {
    let mut lines = text.lines().skip_while(|l| !l.starts_with("time_s"));
    lines.next();
    lines
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .collect()
}

/// The output policy on calibrate and predict, and JSON beside RON: calibration.json gives
/// byte-identical predictions, truth.json holds the truth of truth.ron.
#[test]
fn output_folders_force_inputs_and_json_beside_ron() {
    let dir = scratch("policy");
    let export = export_campaign(&dir);
    let (system, telemetry) = (export.join("system.ron"), export.join("telemetry.csv"));
    // truth.json: the same truth as truth.ron.
    let ron = boresight_sim::export::TruthFile::parse(
        &fs::read_to_string(export.join("truth.ron")).unwrap(),
        "truth.ron",
    )
    .unwrap();
    let json = boresight_sim::export::TruthFile::parse_json(
        &fs::read_to_string(export.join("truth.json")).unwrap(),
        "truth.json",
    )
    .unwrap();
    assert_eq!(ron, json);
    assert_eq!(json.frames.len(), 400);
    // Default output: under the current folder, named by the telemetry's stem.
    let args = [
        "calibrate",
        "--system",
        s(&system),
        "--telemetry",
        s(&telemetry),
    ];
    let run = boresight_in(&dir, &args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let cal = dir.join("boresight-out/calibrate/telemetry");
    for file in ["calibration.ron", "calibration.json", "report.md"] {
        assert!(cal.join(file).exists(), "{file}");
    }
    // Again: refused (exit code 1, the folder named), and --force writes over it.
    let again = boresight_in(&dir, &args);
    assert_eq!(again.status.code(), Some(1));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains("boresight-out/calibrate/telemetry") && err.contains("--force"),
        "{err}"
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    let run = boresight_in(&dir, &forced);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // The JSON calibration is the RON one.
    let from_ron = boresight_telemetry::calibration::Calibration::parse(
        &fs::read_to_string(cal.join("calibration.ron")).unwrap(),
        "calibration.ron",
    )
    .unwrap();
    let from_json = boresight_telemetry::calibration::Calibration::parse_json(
        &fs::read_to_string(cal.join("calibration.json")).unwrap(),
        "calibration.json",
    )
    .unwrap();
    assert_eq!(from_ron, from_json);
    // predict reads either, and gives the same bytes; its default file is under the cwd.
    let predict = |calibration: &Path, out: Option<&Path>| {
        let mut a = vec![
            "predict",
            "--calibration",
            s(calibration),
            "--system",
            s(&system),
            "--telemetry",
            s(&telemetry),
        ];
        if let Some(out) = out {
            a.extend(["--out", s(out)]);
        }
        boresight_in(&dir, &a)
    };
    assert!(predict(&cal.join("calibration.ron"), None).status.success());
    let by_default = dir.join("boresight-out/predict/telemetry/predictions.csv");
    let with_ron = fs::read(&by_default).unwrap();
    // A calibration without an extension it knows: sniffed.
    let sniffed = dir.join("calibration-copy");
    fs::copy(cal.join("calibration.json"), &sniffed).unwrap();
    for (k, calibration) in [cal.join("calibration.json"), sniffed].iter().enumerate() {
        let out = dir.join(format!("pred-{k}.csv"));
        let run = predict(calibration, Some(&out));
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert!(
            fs::read(&out).unwrap() == with_ron,
            "{}",
            calibration.display()
        );
    }
    // An existing predictions file is refused without --force.
    let run = predict(&cal.join("calibration.ron"), None);
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("exists"));
    // --out onto an input: refused whatever the flags, naming both; the input unchanged.
    let before = fs::read(&telemetry).unwrap();
    for out in [telemetry.clone(), export.join(".").join("telemetry.csv")] {
        let run = boresight_in(
            &dir,
            &[
                "predict",
                "--calibration",
                s(&cal.join("calibration.ron")),
                "--system",
                s(&system),
                "--telemetry",
                s(&telemetry),
                "--out",
                s(&out),
                "--force",
            ],
        );
        assert_eq!(run.status.code(), Some(1));
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(
            err.contains("is the input") && err.contains("--telemetry"),
            "{err}"
        );
    }
    let run = boresight_in(
        &dir,
        &[
            "split",
            "--telemetry",
            s(&telemetry),
            "--seed",
            "1",
            "--out",
            s(&telemetry),
            "--force",
        ],
    );
    assert_eq!(run.status.code(), Some(1));
    assert!(
        fs::read(&telemetry).unwrap() == before,
        "an input was changed"
    );
    let _ = fs::remove_dir_all(&dir);
}

/// split, calibrate on the training rows, predict the held-out rows, evaluate against the
/// truth: the split partitions the rows, and evaluate's RMS is that of a direct computation.
#[test]
fn split_calibrate_predict_evaluate() {
    let dir = scratch("split");
    let export = export_campaign(&dir);
    let (system, telemetry) = (export.join("system.ron"), export.join("telemetry.csv"));
    let text = fs::read_to_string(&telemetry).unwrap();
    let split = |seed: &str, out: &Path| {
        ok(&[
            "split",
            "--telemetry",
            s(&telemetry),
            "--holdout-fraction",
            "0.2",
            "--seed",
            seed,
            "--out",
            s(out),
        ])
    };
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    split("5", &a);
    split("5", &b);
    split("6", &c);
    let read = |d: &Path, f: &str| fs::read_to_string(d.join(f)).unwrap();
    // Deterministic by seed, different for another seed.
    assert_eq!(read(&a, "holdout.csv"), read(&b, "holdout.csv"));
    assert_eq!(read(&a, "train.csv"), read(&b, "train.csv"));
    assert_ne!(read(&a, "holdout.csv"), read(&c, "holdout.csv"));
    let (train, hold) = (read(&a, "train.csv"), read(&a, "holdout.csv"));
    let (train_rows, hold_rows) = (data_rows(&train), data_rows(&hold));
    // Every row in exactly one file, each file in the original order.
    let all = data_rows(&text);
    assert_eq!(train_rows.len() + hold_rows.len(), all.len());
    let mut merged: Vec<&str> = Vec::new();
    let (mut i, mut j) = (0, 0);
    for row in &all {
        if train_rows.get(i) == Some(row) {
            i += 1;
        } else {
            assert_eq!(hold_rows.get(j), Some(row), "row out of order or missing");
            j += 1;
        }
        merged.push(row);
    }
    assert_eq!((i, j), (train_rows.len(), hold_rows.len()));
    // Same header and comment lines.
    let head = |t: &str| t.lines().take_while(|l| !l.starts_with("time_s")).count() + 1;
    assert_eq!(
        train.lines().take(head(&text)).collect::<Vec<_>>(),
        text.lines().take(head(&text)).collect::<Vec<_>>()
    );
    assert_eq!(
        hold.lines().take(head(&text)).collect::<Vec<_>>(),
        text.lines().take(head(&text)).collect::<Vec<_>>()
    );
    // Binomial(400, 0.2): mean 80, sd 8; within 4 sd (48..=112), which a fair draw misses with
    // probability 6e-5 (and this seed is fixed).
    assert!((48..=112).contains(&hold_rows.len()), "{}", hold_rows.len());

    ok(&[
        "calibrate",
        "--system",
        s(&system),
        "--telemetry",
        s(&a.join("train.csv")),
        "--out",
        s(&dir.join("cal")),
    ]);
    let pred = dir.join("pred.csv");
    ok(&predict_args(
        &dir.join("cal/calibration.json"),
        &system,
        &a.join("holdout.csv"),
        &pred,
    ));
    let eval = dir.join("eval");
    let summary = ok(&[
        "evaluate",
        "--predictions",
        s(&pred),
        "--truth",
        s(&export.join("truth.json")),
        "--out",
        s(&eval),
    ]);
    assert!(summary.contains("boresight error RMS"), "{summary}");
    let ev: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(eval.join("evaluation.json")).unwrap()).unwrap();
    // Direct computation: join by frame_id, rotation vector of predicted * ideal^-1.
    let (mut sx, mut sy, mut sz, mut n) = (0.0, 0.0, 0.0, 0.0);
    for v in prediction_errors_arcsec(&pred, &export.join("truth.ron")) {
        sx += v.x * v.x;
        sy += v.y * v.y;
        sz += v.z * v.z;
        n += 1.0;
    }
    assert_eq!(n as usize, hold_rows.len());
    let got = |k: &str| ev[k].as_f64().unwrap();
    // 1e-9 relative: the same rotation vectors through different roundings.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-3);
    assert!(
        close(got("boresight_rms_arcsec"), ((sx + sy) / n).sqrt()),
        "{ev}"
    );
    assert!(close(got("roll_rms_arcsec"), (sz / n).sqrt()), "{ev}");
    assert!(
        close(ev["rms_arcsec"][0].as_f64().unwrap(), (sx / n).sqrt()),
        "{ev}"
    );
    assert!(
        close(ev["rms_arcsec"][1].as_f64().unwrap(), (sy / n).sqrt()),
        "{ev}"
    );
    // Every truth row is accounted for: scored, or never predicted (the training rows).
    assert_eq!(ev["scored"].as_u64().unwrap() as usize, hold_rows.len());
    assert_eq!(
        ev["never_predicted"].as_array().unwrap().len(),
        train_rows.len()
    );
    assert_eq!(ev["without_truth"].as_array().unwrap().len(), 0);
    assert_eq!(ev["worst"].as_array().unwrap().len(), 10);
    // A sensible calibration: 400 frames with a 2 arcsec tracker, boresight error within 10.
    assert!(got("boresight_rms_arcsec") < 10.0, "{ev}");
    // The same truth as RON gives the same evaluation.json but for the file name.
    let eval_ron = dir.join("eval-ron");
    ok(&[
        "evaluate",
        "--predictions",
        s(&pred),
        "--truth",
        s(&export.join("truth.ron")),
        "--out",
        s(&eval_ron),
    ]);
    let ev_ron: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(eval_ron.join("evaluation.json")).unwrap())
            .unwrap();
    assert_eq!(ev["rms_arcsec"], ev_ron["rms_arcsec"]);
    assert_eq!(ev["worst"], ev_ron["worst"]);
    let _ = fs::remove_dir_all(&dir);
}

/// Issue 15: calibrate on the rows with outer angle up to 30 degrees, predict every row: the
/// calibration file holds the used frames' range, `outside_range_deg` is each row's distance
/// beyond it (the rows past 30 degrees outer), and stderr counts those beyond the 0.5 degree
/// margin; every row is predicted and the exit code is 0. A calibration file without the
/// range (as written before it was recorded) predicts too, with the column empty and a
/// warning.
#[test]
fn predict_marks_rows_outside_the_calibrated_gimbal_range() {
    let dir = scratch("range");
    let export = export_campaign(&dir);
    let (system, telemetry) = (export.join("system.ron"), export.join("telemetry.csv"));
    let text = fs::read_to_string(&telemetry).unwrap();
    let header = text.lines().find(|l| l.starts_with("time_s")).unwrap();
    let column = |name: &str| header.split(',').position(|c| c == name).unwrap();
    let (outer, inner) = (column("outer_deg"), column("inner_deg"));
    let angles = |row: &str| {
        let c: Vec<&str> = row.split(',').collect();
        (
            c[outer].parse::<f64>().unwrap(),
            c[inner].parse::<f64>().unwrap(),
        )
    };
    let rows = data_rows(&text);
    // The training file: the comment lines, the header, the rows with outer <= 30 degrees.
    let mut train: String = text
        .lines()
        .take_while(|l| !l.starts_with("time_s"))
        .map(|l| format!("{l}\n"))
        .collect();
    train.push_str(header);
    train.push('\n');
    for row in rows.iter().filter(|r| angles(r).0 <= 30.0) {
        train.push_str(row);
        train.push('\n');
    }
    let train_path = dir.join("train.csv");
    fs::write(&train_path, &train).unwrap();
    let cal = dir.join("cal");
    ok(&[
        "calibrate",
        "--system",
        s(&system),
        "--telemetry",
        s(&train_path),
        "--out",
        s(&cal),
    ]);
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(cal.join("calibration.json")).unwrap()).unwrap();
    let pair = |v: &serde_json::Value| (v[0].as_f64().unwrap(), v[1].as_f64().unwrap());
    let range = &json["gimbal_range"];
    let (o, i) = (pair(&range["outer_deg"]), pair(&range["inner_deg"]));
    // The used frames' extremes: those of the training rows not rejected (1e-12 degree: the
    // angles went through radians).
    let rejected: Vec<u64> = json["frames"]["rejected"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["frame_id"].as_u64().unwrap())
        .collect();
    let id = column("frame_id");
    let used: Vec<(f64, f64)> = data_rows(&train)
        .iter()
        .filter(|r| !rejected.contains(&r.split(',').nth(id).unwrap().parse().unwrap()))
        .map(|r| angles(r))
        .collect();
    let lo_hi = |v: Vec<f64>| {
        (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let (want_o, want_i) = (
        lo_hi(used.iter().map(|a| a.0).collect()),
        lo_hi(used.iter().map(|a| a.1).collect()),
    );
    let close =
        |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
    assert!(
        close(o, want_o) && close(i, want_i),
        "{range} vs {want_o:?} {want_i:?}"
    );
    assert!(o.1 <= 30.0, "{range}");

    let predict = |calibration: &Path, out: &Path| {
        let run = boresight(&predict_args(calibration, &system, &telemetry, out));
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        (
            fs::read_to_string(out).unwrap(),
            String::from_utf8_lossy(&run.stderr).into_owned(),
        )
    };
    let (pred, stderr) = predict(&cal.join("calibration.json"), &dir.join("pred.csv"));
    let lines: Vec<&str> = pred.lines().collect();
    assert!(lines[0].ends_with(",outside_range_deg"), "{}", lines[0]);
    assert_eq!(lines.len(), rows.len() + 1, "every row predicted");
    let beyond = |(lo, hi): (f64, f64), v: f64| (lo - v).max(v - hi).max(0.0);
    let mut outside = 0;
    for (line, row) in lines[1..].iter().zip(&rows) {
        let (a, b) = angles(row);
        let want = beyond(o, a).max(beyond(i, b));
        let got: f64 = line.rsplit(',').next().unwrap().parse().unwrap();
        // 1e-9 degree: the rows' angles through radians and back.
        assert!((got - want).abs() < 1e-9, "{row}: {got} vs {want}");
        outside += usize::from(want > 0.5);
    }
    // The scenario's outer angles are uniform in (-90, 90): about a third of the rows are past
    // 30.5 degrees (binomial, 400 rows; this seed is fixed).
    println!(
        "{outside} of {} rows more than 0.5 degree outside the calibrated range",
        rows.len()
    );
    assert!((80..=190).contains(&outside), "{outside}");
    let expected = format!(
        "warning: {outside} of {} rows outside the calibrated gimbal range outer [{:.3}, {:.3}] \
         deg, inner [{:.3}, {:.3}] deg (by more than 0.5 deg): extrapolated",
        rows.len(),
        o.0,
        o.1,
        i.0,
        i.1
    );
    assert!(stderr.contains(&expected), "{stderr}\nexpected: {expected}");

    // The same calibration without the range: every row predicted, the column empty, a
    // warning.
    let mut old = json.clone();
    old.as_object_mut().unwrap().remove("gimbal_range");
    let old_path = dir.join("old.json");
    fs::write(&old_path, serde_json::to_string_pretty(&old).unwrap()).unwrap();
    let (pred, stderr) = predict(&old_path, &dir.join("pred-old.csv"));
    assert_eq!(pred.lines().count(), rows.len() + 1);
    assert!(pred.lines().skip(1).all(|l| l.ends_with(',')), "{pred}");
    assert!(
        stderr.contains("has no calibrated gimbal range") && stderr.lines().count() == 1,
        "{stderr}"
    );
    let _ = fs::remove_dir_all(&dir);
}

/// The stream commands as a user runs them, on half an orbit of `beyond-time` (1,350 camera
/// frames, lost-in-space identification on the real sky): `campaign --export-telemetry`,
/// `calibrate --tracker --encoders --camera --velocity` with the default stream terms (camera
/// offset and, from a quarter of an orbit on, breathing), `predict --times`, `evaluate`
/// against the truth. The issue's targets hold: latency within 0.2 ms of the truth's 25 ms,
/// held-out boresight under 1.5 arcsec, roll under 10; the sigmas honest within 30 %; every
/// query predicted in order, inside the calibrated gimbal range.
#[test]
fn streams_calibrate_predict_at_times_and_evaluate() {
    let dir = scratch("streams");
    let export = dir.join("export");
    ok(&[
        "campaign",
        "beyond-time",
        "--frames",
        "1350",
        "--out",
        s(&dir.join("campaign")),
        "--export-telemetry",
        s(&export),
    ]);
    let file = |name: &str| export.join(name);
    let cal = dir.join("cal");
    let (system, tracker, encoders, velocity) = (
        file("system.ron"),
        file("tracker.csv"),
        file("encoders.csv"),
        file("velocity.csv"),
    );
    let streams = [
        "--system",
        s(&system),
        "--tracker",
        s(&tracker),
        "--encoders",
        s(&encoders),
        "--velocity",
        s(&velocity),
    ];
    let camera = file("camera.csv");
    let summary = ok(&[
        &["calibrate"][..],
        &streams,
        &["--camera", s(&camera), "--out", s(&cal)],
    ]
    .concat());
    assert!(summary.contains("breathing on"), "{summary}");
    assert!(summary.contains("camera-offset on"), "{summary}");
    // The camera time offset of a calibration folder, ms, and its sigma.
    let camera_offset = |cal: &Path| {
        let calibration: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(cal.join("calibration.json")).unwrap())
                .unwrap();
        let offset = calibration["terms"]["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == "camera_time_offset")
            .unwrap_or_else(|| panic!("{}", calibration["terms"]))
            .clone();
        (
            offset["value"].as_f64().unwrap(),
            offset["sigma"].as_f64().unwrap(),
        )
    };
    let (dt_ms, sigma_ms) = camera_offset(&cal);
    assert!((dt_ms + 25.0).abs() < 0.2, "{dt_ms} +- {sigma_ms} ms");
    let pred = dir.join("pred.csv");
    let (calibration_ron, queries_csv) = (cal.join("calibration.ron"), file("queries.csv"));
    ok(&[
        &["predict", "--calibration", s(&calibration_ron)][..],
        &streams,
        &["--times", s(&queries_csv), "--out", s(&pred)],
    ]
    .concat());
    // One row per query, in the queries' order, with the documented columns.
    let queries = fs::read_to_string(file("queries.csv")).unwrap();
    let query_ids: Vec<&str> = queries
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|r| r.split(',').nth(1).unwrap())
        .collect();
    let text = fs::read_to_string(&pred).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "time",
            "frame_id",
            "camera_qw",
            "camera_qx",
            "camera_qy",
            "camera_qz",
            "boresight_sigma_arcsec",
            "roll_sigma_arcsec",
            "model_boresight_sigma_arcsec",
            "model_roll_sigma_arcsec",
            "outside_range_deg"
        ]
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let ids: Vec<&str> = rows.iter().map(|r| r[1]).collect();
    assert_eq!(ids, query_ids);
    // The queries lie between the camera frames: at most a scan's turn beyond the frames'
    // extreme angles (5e-5 deg measured), far inside predict's 0.5 deg margin.
    let beyond = rows
        .iter()
        .map(|r| r[10].parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert!(beyond < 0.01, "a query {beyond} deg outside the range");
    // Predictions evaluated against the truth: every query scored, and the held-out
    // boresight and roll RMS (arcsec) with the report.
    let evaluate = |pred: &Path, out: &Path| {
        let report = ok(&[
            "evaluate",
            "--predictions",
            s(pred),
            "--truth",
            s(&file("truth.json")),
            "--out",
            s(out),
        ]);
        let e: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(out.join("evaluation.json")).unwrap())
                .unwrap();
        let number = |k: &str| e[k].as_f64().unwrap_or_else(|| panic!("{k}: {e}"));
        assert_eq!(number("scored") as usize, query_ids.len(), "{report}");
        let (bore, roll) = (number("boresight_rms_arcsec"), number("roll_rms_arcsec"));
        assert!(bore < 1.5 && roll < 10.0, "{report}");
        (bore, roll, report)
    };
    let (bore, roll, report) = evaluate(&pred, &dir.join("evaluation"));
    // "RMS error / RMS sigma (1 when the sigmas are honest): boresight R (N rows), roll R ..."
    let honesty = report
        .lines()
        .find(|l| l.contains("RMS error / RMS sigma"))
        .unwrap_or_else(|| panic!("{report}"));
    let ratio = |what: &str| {
        honesty
            .split(&format!(" {what} "))
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|v| v.parse::<f64>().ok())
    };
    let (rb, rr) = (ratio("boresight").unwrap(), ratio("roll").unwrap());
    assert!(
        (0.7..1.3).contains(&rb) && (0.7..1.3).contains(&rr),
        "{report}"
    );
    eprintln!(
        "camera offset {dt_ms:.3} +- {sigma_ms:.3} ms; held-out boresight {bore:.3}, roll \
         {roll:.3} arcsec; RMS error / sigma {rb:.2}, {rr:.2}"
    );

    // The camera as centroids identified here (`--frames frames.json`: the campaign's own
    // simulated centroids with the camera's stamps, written by the export): identified in
    // the nominal chain's cone, refitted against the aberrated catalogue, the same targets.
    let frames = file("frames.json");
    let cal_frames = dir.join("cal-frames");
    let summary = ok(&[
        &["calibrate"][..],
        &streams,
        &["--frames", s(&frames), "--out", s(&cal_frames)],
    ]
    .concat());
    // "identified N of M frames from ... (K refitted against aberrated catalogue directions, ..."
    let counts: Vec<usize> = summary
        .lines()
        .find(|l| l.starts_with("identified "))
        .unwrap_or_else(|| panic!("{summary}"))
        .split_whitespace()
        .filter_map(|w| w.trim_start_matches('(').parse().ok())
        .collect();
    let (solved, total, refits) = (counts[0], counts[1], counts[2]);
    assert_eq!(total, 1350, "{summary}");
    assert!(solved * 4 > total * 3 && refits == solved, "{summary}");
    let (frames_dt_ms, _) = camera_offset(&cal_frames);
    assert!((frames_dt_ms + 25.0).abs() < 0.2, "{frames_dt_ms} ms");
    let pred_frames = dir.join("pred-frames.csv");
    ok(&[
        &[
            "predict",
            "--calibration",
            s(&cal_frames.join("calibration.ron")),
        ][..],
        &streams,
        &["--times", s(&queries_csv), "--out", s(&pred_frames)],
    ]
    .concat());
    let (bore, roll, _) = evaluate(&pred_frames, &dir.join("evaluation-frames"));
    eprintln!(
        "--frames: {solved} of {total} identified; camera offset {frames_dt_ms:.3} ms; held-out \
         boresight {bore:.3}, roll {roll:.3} arcsec"
    );
    fs::remove_dir_all(&dir).unwrap();
}

/// The exported rows repeated `copies` times (copy `k`: `frame_id + k * N`, `time_s + k * T`,
/// so ids stay unique and times increase), every 5th row's camera cells emptied: a file of
/// any length from a small export.
fn repeated_telemetry(export: &Path, copies: usize, out: &Path) -> usize {
    use std::io::Write as _;
    let text = fs::read_to_string(export.join("telemetry.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header = lines.next().unwrap();
    let names: Vec<&str> = header.split(',').collect();
    let col = |name: &str| names.iter().position(|n| *n == name).unwrap();
    let (t, id) = (col("time_s"), col("frame_id"));
    let camera: Vec<usize> = names
        .iter()
        .enumerate()
        .filter(|(_, n)| n.starts_with("camera_"))
        .map(|(i, _)| i)
        .collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let time = |r: &[&str]| r[t].parse::<f64>().unwrap();
    let span = time(&rows[rows.len() - 1]) + (time(&rows[1]) - time(&rows[0]));
    let n = rows
        .iter()
        .map(|r| r[id].parse::<u64>().unwrap())
        .max()
        .unwrap()
        + 1;
    let mut w = std::io::BufWriter::new(fs::File::create(out).unwrap());
    writeln!(w, "{header}").unwrap();
    let mut written = 0;
    for k in 0..copies {
        for r in &rows {
            let mut cells: Vec<String> = r.iter().map(|c| (*c).to_owned()).collect();
            cells[t] = format!("{:?}", time(r) + k as f64 * span);
            cells[id] = (r[id].parse::<u64>().unwrap() + k as u64 * n).to_string();
            if written % 5 == 0 {
                for &c in &camera {
                    cells[c].clear();
                }
            }
            writeln!(w, "{}", cells.join(",")).unwrap();
            written += 1;
        }
    }
    w.flush().unwrap();
    written
}

/// `calibrate` streams its input: 160,000 rows calibrated under an address-space limit
/// (`ulimit -v`) of 160 MiB, with the stores' budget set to 1 MiB (`BORESIGHT_STORE_BYTES`)
/// so that they spill at this size. The code that held every row (about 920 bytes a row,
/// 147 MB here, beside the binary's own 30 to 60 MiB) aborts with "memory allocation failed"
/// under that limit; the streamed run needs 30 MB whatever the rows. The frame account's
/// lists stop at 10,000 entries and count the rest.
#[test]
fn calibrate_streams_its_rows_in_bounded_memory() {
    let dir = scratch("bounded");
    let export = export_campaign(&dir);
    let telemetry = dir.join("long.csv");
    let rows = repeated_telemetry(&export, 400, &telemetry);
    assert_eq!(rows, 160_000);
    for model in ["full", "two-angle"] {
        let out_dir = dir.join(format!("cal-{model}"));
        let out = Command::new("sh")
            .arg("-c")
            .arg("ulimit -v 163840 && exec \"$0\" \"$@\"")
            .arg(env!("CARGO_BIN_EXE_boresight"))
            .env("BORESIGHT_STORE_BYTES", "1048576")
            .env("TMPDIR", &dir)
            .args([
                "calibrate",
                "--system",
                s(&export.join("system.ron")),
                "--telemetry",
                s(&telemetry),
                "--model",
                model,
                "--out",
                s(&out_dir),
            ])
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{model}: {:?}\n{err}", out.status);
        let cal = boresight_telemetry::calibration::Calibration::parse(
            &fs::read_to_string(out_dir.join("calibration.ron")).unwrap(),
            "calibration.ron",
        )
        .unwrap();
        let a = &cal.file.frames;
        assert_eq!((a.rows, a.with_camera), (160_000, 128_000), "{model}");
        // 32,000 rows without a camera: 10,000 listed, the rest counted.
        assert_eq!(a.without_camera.len(), 10_000, "{model}");
        assert_eq!(a.unlisted.without_camera, 22_000, "{model}");
        let report = fs::read_to_string(out_dir.join("report.md")).unwrap();
        assert!(
            report.contains("32000 frames (counted, not used)")
                && report.contains("(22000 more frame ids counted, not listed)"),
            "{model}: {report}"
        );
    }
    fs::remove_dir_all(&dir).unwrap();
}
