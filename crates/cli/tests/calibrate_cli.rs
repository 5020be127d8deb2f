//! The telemetry commands as a user runs them: `campaign --export-telemetry`, `calibrate`,
//! `predict`, on the built `boresight` binary (`CARGO_BIN_EXE_boresight`), and their error output.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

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
    let out = dir.join("cal");
    let run = boresight(&[
        "calibrate",
        "--system",
        s(&export.join("system.ron")),
        "--telemetry",
        s(&telemetry),
        "--frames",
        s(&frames_path),
        "--out",
        s(&out),
    ]);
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
    ok(&[
        "predict",
        "--calibration",
        s(&out.join("calibration.ron")),
        "--system",
        s(&system),
        "--telemetry",
        s(&telemetry),
        "--out",
        s(&pred),
    ]);
    // A header and one line per row.
    let rows = fs::read_to_string(&telemetry)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .count();
    assert_eq!(fs::read_to_string(&pred).unwrap().lines().count(), rows);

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
