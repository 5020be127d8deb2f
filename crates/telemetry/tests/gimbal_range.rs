//! The calibrated gimbal range (issue 15): recorded from the frames the fit used and from
//! none other, and `predict`'s `outside_range_deg` for rows inside, on the edge, within the
//! margin and beyond; a calibration file written before the range was recorded still reads
//! and predicts, with the column empty.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::fmt::Write as _;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{ARCSEC_PER_RAD, Camera, Rotation};
use boresight_telemetry::calibrate::{CalibrateParams, calibrate};
use boresight_telemetry::calibration::{Calibration, GimbalRange, ModelKind, RANGE_MARGIN_DEG};
use boresight_telemetry::predict::{
    Prediction, RangeCount, predict, read_predictions, write_predictions,
};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::read_telemetry;

const HEADER: &str = "time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,\
                      inner_deg,camera_qw,camera_qx,camera_qy,camera_qz";

/// What a row's camera cells hold.
#[derive(Clone, Copy, PartialEq)]
enum CameraCells {
    /// The truth chain's camera with 1 arcsec of noise per axis.
    Good,
    /// The truth's camera turned by 5 degrees: a wrong identification, rejected by the fit.
    Gross,
    /// No camera solution.
    Empty,
}

/// A telemetry CSV of the rows `(outer_deg, inner_deg, camera)`, random tracker attitudes,
/// the cameras from a fixed chain.
fn telemetry_csv(system: &System, rows: &[(f64, f64, CameraCells)], seed: u64) -> String {
    let a = 1.0 / ARCSEC_PER_RAD;
    let chain =
        ChainErrors::from_parameters(&[60.0, -40.0, 25.0, 30.0, -90.0, 45.0, 120.0].map(|x| x * a));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut text = format!("{HEADER}\n");
    for (k, &(outer, inner, cells)) in rows.iter().enumerate() {
        let tracker = Rotation::uniform(&mut rng);
        let angles = GimbalAngles::new(outer.to_radians(), inner.to_radians()).unwrap();
        let truth = chain.camera_attitude(&system.mounts, &tracker, &angles);
        let axis = [0, 1, 2].map(|_| rng.random_range(-1.0..1.0f64));
        let noise = [0, 1, 2].map(|_| rng.random_range(-1.0..1.0f64) * a);
        let error = match cells {
            CameraCells::Gross => {
                Rotation::<Camera, Camera>::from_axis_angle(axis, 5f64.to_radians())
            }
            _ => Rotation::<Camera, Camera>::from_rotation_vector(nalgebra::Vector3::from(noise)),
        }
        .unwrap();
        let t = tracker.to_wxyz();
        let _ = write!(
            text,
            "{k},{k},{},{},{},{},{outer},{inner},",
            t[0], t[1], t[2], t[3]
        );
        if cells == CameraCells::Empty {
            text.push_str(",,,\n");
        } else {
            let c = (error * truth).to_wxyz();
            let _ = writeln!(text, "{},{},{},{}", c[0], c[1], c[2], c[3]);
        }
    }
    text
}

fn system() -> System {
    System::parse(
        "(tracker_to_body: (1, 0, 0, 0), \
          body_to_gimbal_base: (0.9659258262890683, 0, 0, 0.25881904510252074), \
          tracker_sigma_arcsec: (1.0, 1.0, 10.0), camera_sigma_arcsec: (1.0, 1.0, 10.0))",
        "system.ron",
    )
    .unwrap()
}

/// (a) The range is the minimum and maximum of the used frames' angles: two gross outliers
/// at extreme angles (outer 150 and -170 degrees, inner -80 and 85) are rejected by every
/// model and do not widen it, nor does a row without a camera solution (outer 170).
#[test]
fn the_range_is_that_of_the_used_frames_only() {
    let system = system();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut rows: Vec<(f64, f64, CameraCells)> = (0..300)
        .map(|_| {
            (
                rng.random_range(-60.0..40.0),
                rng.random_range(-20.0..30.0),
                CameraCells::Good,
            )
        })
        .collect();
    rows[50] = (150.0, -80.0, CameraCells::Gross);
    rows[120] = (-170.0, 85.0, CameraCells::Gross);
    rows[200] = (170.0, 70.0, CameraCells::Empty);
    let text = telemetry_csv(&system, &rows, 12);
    let telemetry = read_telemetry(text.as_bytes(), "t.csv", &system, false).unwrap();
    for model in [ModelKind::Full, ModelKind::TwoAngle, ModelKind::Paper] {
        let run = calibrate(&system, &telemetry, "t.csv", &CalibrateParams::new(model)).unwrap();
        let file = &run.calibration.file;
        let rejected: Vec<u64> = file.frames.rejected.iter().map(|n| n.frame_id).collect();
        assert!(
            rejected.contains(&50) && rejected.contains(&120),
            "{model:?}: rejected {rejected:?}"
        );
        assert_eq!(file.frames.without_camera, [200]);
        let range = file
            .gimbal_range
            .expect("a new calibration records its range");
        // Exactly the minimum and maximum over the frames with weight > 0 (the run's angles,
        // which went through radians).
        let used: Vec<_> = run.frames.iter().filter(|f| f.weight > 0.0).collect();
        assert_eq!(used.len(), file.frames.used);
        let min = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::INFINITY, f64::min);
        let max = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(
            range.outer_deg,
            (
                min(&mut used.iter().map(|f| f.outer_deg)),
                max(&mut used.iter().map(|f| f.outer_deg))
            ),
            "{model:?}"
        );
        assert_eq!(
            range.inner_deg,
            (
                min(&mut used.iter().map(|f| f.inner_deg)),
                max(&mut used.iter().map(|f| f.inner_deg))
            ),
            "{model:?}"
        );
        // And, independently, those of the rows as written that are neither rejected nor
        // without a camera (1e-12 degree: the rounding of degrees to radians and back).
        let kept = |i: usize| !rejected.contains(&(i as u64)) && rows[i].2 != CameraCells::Empty;
        let written = |axis: fn(&(f64, f64, CameraCells)) -> f64| {
            let values: Vec<f64> = (0..rows.len())
                .filter(|&i| kept(i))
                .map(|i| axis(&rows[i]))
                .collect();
            (
                min(&mut values.iter().copied()),
                max(&mut values.iter().copied()),
            )
        };
        let close =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
        assert!(
            close(range.outer_deg, written(|r| r.0)),
            "{model:?}: {range:?}"
        );
        assert!(
            close(range.inner_deg, written(|r| r.1)),
            "{model:?}: {range:?}"
        );
        assert!(
            range.outer_deg.0 >= -60.0 && range.outer_deg.1 < 40.0,
            "{model:?}: {range:?}"
        );
        assert!(
            range.inner_deg.0 >= -20.0 && range.inner_deg.1 < 30.0,
            "{model:?}: {range:?}"
        );
        // It survives both file formats.
        for text in [run.calibration.to_ron(), run.calibration.to_json()] {
            let back = Calibration::parse_any(&text, "cal").unwrap();
            assert_eq!(back.file.gimbal_range, Some(range));
        }
    }
}

/// The example calibration with the range `outer [-90, 89.75]`, `inner [-30, 60]` (or none),
/// and the system file of its mounts.
fn example_with(range: Option<GimbalRange>) -> (Calibration, System) {
    let mut file = Calibration::example().unwrap().file;
    file.gimbal_range = range;
    let calibration = Calibration::new(file, "example.ron", "").unwrap();
    let system = System::parse(
        "(tracker_to_body: (1, 0, 0, 0), body_to_gimbal_base: (0.5, 0.5, 0.5, 0.5))",
        "system.ron",
    )
    .unwrap();
    (calibration, system)
}

const RANGE: GimbalRange = GimbalRange {
    outer_deg: (-90.0, 89.75),
    inner_deg: (-30.0, 60.0),
};

/// Query rows `(outer_deg, inner_deg, expected outside_range_deg)`: inside, on the edges,
/// within the margin, beyond on one axis and on both, and across the far side of the circle
/// (-179 degrees is 89 below -90, 180 is 90 from -90).
const QUERIES: [(f64, f64, f64); 9] = [
    (0.0, 0.0, 0.0),
    (89.75, 60.0, 0.0),
    (-90.0, -30.0, 0.0),
    (90.05, 10.0, 0.3),
    (92.0, 0.0, 2.25),
    (10.0, -31.0, 1.0),
    (95.0, 65.0, 5.25),
    (-179.0, 0.0, 89.0),
    (180.0, 0.0, 90.0),
];

fn predict_queries(calibration: &Calibration, system: &System) -> Vec<Prediction> {
    let rows: Vec<(f64, f64, CameraCells)> = QUERIES
        .iter()
        .map(|q| (q.0, q.1, CameraCells::Empty))
        .collect();
    let text = telemetry_csv(system, &rows, 3);
    let telemetry = read_telemetry(text.as_bytes(), "q.csv", system, false).unwrap();
    predict(
        calibration,
        "cal.ron",
        system,
        "system.ron",
        &telemetry.rows,
    )
    .unwrap()
}

/// (b) Exactly the rows beyond the margin are marked, with their distance.
#[test]
fn predict_marks_exactly_the_rows_outside_the_range() {
    let (calibration, system) = example_with(Some(RANGE));
    let predictions = predict_queries(&calibration, &system);
    assert_eq!(RANGE_MARGIN_DEG, 0.5);
    for (p, &(outer, inner, want)) in predictions.iter().zip(&QUERIES) {
        let got = p.outside_range_deg.unwrap();
        // 1e-9 degree: the rows' angles go through radians (rounding 1e-14 degree).
        assert!(
            (got - want).abs() < 1e-9,
            "({outer}, {inner}): {got}, expected {want}"
        );
        assert_eq!(
            p.extrapolated(),
            Some(want > RANGE_MARGIN_DEG),
            "({outer}, {inner}): {got}"
        );
    }
    // The edges and the inside are exactly 0, not a rounding above it.
    assert!(
        predictions[..3]
            .iter()
            .all(|p| p.outside_range_deg == Some(0.0))
    );
    let count = RangeCount::of(&calibration, &predictions);
    assert_eq!((count.outside, count.predicted), (5, 9));
    let line = count.message("cal.ron").unwrap();
    assert!(
        line.starts_with(
            "5 of 9 rows outside the calibrated gimbal range outer [-90.000, 89.750] deg, inner [-30.000, 60.000] deg"
        ),
        "{line}"
    );
    // All inside: nothing to say.
    let inside = RangeCount::of(&calibration, &predictions[..4]);
    assert_eq!(inside.message("cal.ron"), None);
    // The file's last column, read back to the same values.
    let csv = write_predictions(&predictions);
    assert!(
        csv.lines().next().unwrap().ends_with(",outside_range_deg"),
        "{csv}"
    );
    let back = read_predictions(csv.as_bytes(), "pred.csv").unwrap();
    for (a, b) in back.iter().zip(&predictions) {
        assert_eq!(a.outside_range_deg, b.outside_range_deg);
    }
}

/// (c) A calibration file written before the range was recorded reads, predicts every row,
/// and leaves the column empty, with one warning line.
#[test]
fn a_file_without_the_range_reads_and_gives_empty_cells() {
    let (with, _) = example_with(Some(RANGE));
    let text = with.to_ron();
    // The file as written before: the range's lines taken out.
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.trim_start().starts_with("gimbal_range:"))
        .unwrap();
    let indent = lines[start].len() - lines[start].trim_start().len();
    let end = start
        + lines[start..]
            .iter()
            .position(|l| l.len() - l.trim_start().len() == indent && l.trim() == ")),")
            .unwrap();
    let old = [&lines[..start], &lines[end + 1..]].concat().join("\n");
    assert!(
        !old.contains("gimbal_range") && !old.contains("outer_deg: ("),
        "{old}"
    );
    let calibration = Calibration::parse(&old, "old.ron").unwrap();
    let (without, system) = example_with(None);
    assert_eq!(calibration, without);
    assert!(!without.to_ron().contains("gimbal_range"));
    assert!(!without.to_json().contains("gimbal_range"));

    let predictions = predict_queries(&calibration, &system);
    assert_eq!(predictions.len(), QUERIES.len());
    assert!(
        predictions
            .iter()
            .all(|p| p.outside_range_deg.is_none() && p.extrapolated().is_none())
    );
    let csv = write_predictions(&predictions);
    assert!(csv.lines().skip(1).all(|l| l.ends_with(',')), "{csv}");
    let back = read_predictions(csv.as_bytes(), "pred.csv").unwrap();
    assert!(back.iter().all(|p| p.outside_range_deg.is_none()));
    let count = RangeCount::of(&calibration, &predictions);
    let line = count.message("old.ron").unwrap();
    assert!(
        line.contains("old.ron has no calibrated gimbal range"),
        "{line}"
    );
    // A predictions file written before the column: still read, with no distance.
    let nine: String = csv
        .lines()
        .map(|l| format!("{}\n", l.rsplit_once(',').unwrap().0))
        .collect();
    let back = read_predictions(nine.as_bytes(), "old-pred.csv").unwrap();
    assert_eq!(back.len(), predictions.len());
    // A hand-edited range with its ends the wrong way round is refused, naming the field.
    let bad = text.replacen("outer_deg: (-90.0, 89.75)", "outer_deg: (89.75, -90.0)", 1);
    assert_ne!(bad, text, "{text}");
    let e = Calibration::parse(&bad, "bad.ron").unwrap_err();
    assert!(e.message.starts_with("gimbal_range: outer_deg"), "{e}");
}
