//! Plausibility gates (issue 15): a simulated campaign's exported telemetry, transformed into
//! each of the convention mistakes a user makes (encoder angles in radians, quaternions
//! scalar-last, the camera quaternion conjugated, the inner angle negated, random camera
//! quaternions), is calibrated by every model. Each must end with exit code 3 and, for the full
//! model, a diagnosis naming the mistake; the untransformed file passes with every model; `--accept-poor-fit`
//! exits 0; `predict` refuses the calibration of an implausible or rank-deficient fit.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The paper's misalignment (which every model can represent), the gimbal over wide ranges, the
/// tracker and camera with a star camera's noise, 400 frames.
const SCENARIO: &str = r#"(
    name: "plausibility",
    frames: 400,
    seed: 15,
    attitude: Random,
    gimbal: Random(outer_deg: (-120.0, 120.0), inner_deg: (-45.0, 45.0)),
    tracker_noise: (3.0, 3.0, 20.0),
    truth: Paper(d_alpha_deg: 0.75, d_beta_deg: 1.0),
    camera_attitude: Known(noise_arcsec: (2.0, 2.0, 30.0)),
)"#;

fn run(cwd: &Path, args: &[&str]) -> Output {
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

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn export(dir: &Path) -> PathBuf {
    fs::write(dir.join("scenario.ron"), SCENARIO).unwrap();
    let out = run(
        dir,
        &[
            "campaign",
            "scenario.ron",
            "--out",
            "campaign",
            "--export-telemetry",
            "export",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    dir.join("export")
}

/// An edit of one data row: its cells, the column index of a name, the row's index.
type EditFn = dyn Fn(&mut Vec<String>, &dyn Fn(&str) -> usize, u64);

/// `text` (a telemetry CSV) with `edit` applied to the cells of every data row, by column name.
fn transform(text: &str, edit: &EditFn) -> String {
    let mut out = String::new();
    let mut header: Option<Vec<String>> = None;
    let mut row = 0u64;
    for line in text.lines() {
        if line.starts_with('#') || line.trim().is_empty() {
            out.push_str(line);
        } else if header.is_none() {
            header = Some(line.split(',').map(|c| c.trim().to_owned()).collect());
            out.push_str(line);
        } else {
            let names = header.as_ref().unwrap();
            let col = |name: &str| names.iter().position(|n| n == name).unwrap();
            let mut cells: Vec<String> = line.split(',').map(|c| c.trim().to_owned()).collect();
            edit(&mut cells, &col, row);
            row += 1;
            out.push_str(&cells.join(","));
        }
        out.push('\n');
    }
    out
}

fn num(s: &str) -> f64 {
    s.parse().unwrap()
}

#[test]
fn convention_mistakes_are_caught_and_named() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plausibility");
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    let export = export(&dir);
    let good = fs::read_to_string(export.join("telemetry.csv")).unwrap();
    let quaternion = |cells: &mut Vec<String>,
                      col: &dyn Fn(&str) -> usize,
                      prefix: &str,
                      f: &dyn Fn([f64; 4]) -> [f64; 4]| {
        let names = ["w", "x", "y", "z"].map(|a| col(&format!("{prefix}_q{a}")));
        if cells[names[0]].is_empty() {
            return;
        }
        let q = f(names.map(|i| num(&cells[i])));
        for (i, v) in names.iter().zip(q) {
            cells[*i] = format!("{v}");
        }
    };
    type Edit = Box<EditFn>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "radians",
            Box::new(|c, col, _| {
                for name in ["outer_deg", "inner_deg"] {
                    c[col(name)] = format!("{}", num(&c[col(name)]).to_radians());
                }
            }),
            "in radians",
        ),
        (
            "scalar-last",
            Box::new(move |c, col, _| {
                for p in ["tracker", "camera"] {
                    quaternion(c, col, p, &|[w, x, y, z]| [x, y, z, w]);
                }
            }),
            "scalar-last",
        ),
        (
            "conjugated",
            Box::new(move |c, col, _| {
                quaternion(c, col, "camera", &|[w, x, y, z]| [w, -x, -y, -z])
            }),
            "camera-to-ICRS",
        ),
        (
            "negated-inner",
            Box::new(|c, col, _| c[col("inner_deg")] = format!("{}", -num(&c[col("inner_deg")]))),
            "inner encoder angle has the opposite sign",
        ),
        (
            "random-camera",
            Box::new(move |c, col, row| {
                // A fixed pseudo-random unit quaternion per row.
                let t = row as f64 * 2.399_963;
                let q = [
                    t.cos() * 0.6,
                    t.sin() * 0.6,
                    (0.7 * t).cos() * 0.8,
                    (0.7 * t).sin() * 0.8,
                ];
                quaternion(c, col, "camera", &|_| q);
            }),
            "Likely causes",
        ),
    ];
    let system = export.join("system.ron");
    for model in ["full", "two-angle", "paper"] {
        let args = [
            "calibrate",
            "--system",
            system.to_str().unwrap(),
            "--telemetry",
        ];
        let telemetry = export.join("telemetry.csv");
        let out_dir = format!("good-{model}");
        let tail = [
            telemetry.to_str().unwrap(),
            "--model",
            model,
            "--out",
            &out_dir,
        ];
        let args: Vec<&str> = args.iter().chain(&tail).copied().collect();
        let ok = run(&dir, &args);
        assert!(
            ok.status.success(),
            "the correct file, {model}: {}",
            stderr(&ok)
        );
    }
    for (name, edit, named) in &cases {
        let file = dir.join(format!("{name}.csv"));
        fs::write(&file, transform(&good, edit.as_ref())).unwrap();
        let calibrate = |out_dir: &str, extra: &[&str]| {
            let (system, file) = (system.to_str().unwrap(), file.to_str().unwrap());
            let head = [
                "calibrate",
                "--system",
                system,
                "--telemetry",
                file,
                "--out",
                out_dir,
            ];
            let args: Vec<&str> = head.iter().chain(extra).copied().collect();
            run(&dir, &args)
        };
        for model in ["full", "two-angle", "paper"] {
            let out = calibrate(&format!("cal-{name}-{model}"), &["--model", model]);
            let err = stderr(&out);
            println!("{name} {model}: {err}");
            assert_eq!(out.status.code(), Some(3), "{name} {model}: {err}");
            assert!(
                err.contains("implausible") && !err.contains("panicked"),
                "{err}"
            );
            if *model == *"full" {
                assert!(err.contains(named), "{name}: {named:?} not named:\n{err}");
            }
        }
        // Accepted on request (the two-angle model: a full fit on radians does not converge,
        // so there is no fit to accept); predict then refuses the calibration unless told.
        let out_dir = format!("cal-{name}-accepted");
        let out = calibrate(&out_dir, &["--accept-poor-fit", "--model", "two-angle"]);
        assert!(out.status.success(), "{name}: {}", stderr(&out));
        let cal = format!("{out_dir}/calibration.ron");
        let predict = [
            "predict",
            "--calibration",
            &cal,
            "--system",
            system.to_str().unwrap(),
            "--telemetry",
            file.to_str().unwrap(),
            "--out",
            "p.csv",
            "--force",
        ];
        let out = run(&dir, &predict);
        assert_eq!(out.status.code(), Some(3), "{name}: {}", stderr(&out));
    }
}
