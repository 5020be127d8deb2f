//! Calibrating telemetry end to end: a campaign exported as telemetry (the formats a user
//! brings), calibrated and predicted with the library calls `boresight calibrate` and
//! `boresight predict` make, and compared with the truth.
//!
//! The prediction error of a held-out row is measured against the truth chain at the row's own
//! measured tracker attitude and encoder readings (`camera_ideal` of `truth.ron`): that is what
//! a perfect calibration predicts. Against the true camera the error also holds the tracker's
//! own noise (15 arcsec in roll here, which lands on the camera's cross axes), which no
//! calibration can remove; both are printed.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_frames::{ARCSEC_PER_RAD, Body, Camera, Icrs, Rotation, StarTracker, UnitVector};
use boresight_sim::export::{Export, TruthFrame, export};
use boresight_sim::pipeline::Campaign;
use boresight_sim::record::FrameRecord;
use boresight_sim::scenario::{FrameCount, Scenario};
use boresight_sim::sky::Sky;
use boresight_telemetry::calibrate::{CalibrateParams, CalibrationRun, calibrate};
use boresight_telemetry::calibration::{Calibration, ModelKind, ObservableVerdict};
use boresight_telemetry::evaluate::{TruthAttitude, TruthKind, evaluate};
use boresight_telemetry::predict::{Prediction, predict, read_predictions, write_predictions};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{
    Telemetry, TelemetryError, TelemetryRow, read_telemetry, write_telemetry,
};

/// Rows used for the calibration; the rest of a campaign is held out for prediction.
const TRAIN: usize = 1000;
const HELD_OUT: usize = 200;

/// Runs `frames` frames of a scenario (building the sky when it identifies stars).
fn run_campaign(mut scenario: Scenario, frames: u64) -> (Campaign, Vec<FrameRecord>) {
    scenario.frames = FrameCount::new(frames).unwrap();
    let sky = Campaign::needs_sky(&scenario).then(|| {
        let catalog = boresight_catalog::Catalog::bundled().unwrap();
        Arc::new(Sky::build(&catalog, Campaign::sky_key(&scenario)).unwrap())
    });
    let campaign = Campaign::new(scenario, sky).unwrap();
    let mut scratch = campaign.scratch().unwrap();
    let records = (0..frames)
        .map(|i| campaign.run_frame(i, &mut scratch))
        .collect();
    (campaign, records)
}

fn scenario(text: &str) -> Scenario {
    Scenario::parse(text, "test.ron").unwrap()
}

fn preset(name: &str) -> Scenario {
    let (file, text) = boresight_sim::PRESETS
        .iter()
        .find(|(f, _)| *f == name)
        .unwrap();
    Scenario::parse(text, file).unwrap()
}

/// Replaces the camera attitude of `fraction` of the rows that have one by a gross error: a
/// rotation of 1 to 10 degrees about a random axis (a wrong identification). Returns their ids.
fn inject_gross_outliers(rows: &mut [TelemetryRow], fraction: f64, seed: u64) -> Vec<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = (fraction * rows.len() as f64).round() as usize;
    let mut ids = Vec::new();
    while ids.len() < n {
        let i = rng.random_range(0..rows.len());
        let row = &mut rows[i];
        let Some(camera) = row.camera else { continue };
        if ids.contains(&row.frame_id) {
            continue;
        }
        let axis = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0f64),
        ];
        let angle = rng.random_range(1.0..10.0f64).to_radians();
        let error = Rotation::<Camera, Camera>::from_axis_angle(axis, angle).unwrap();
        row.camera = Some(error * camera);
        ids.push(row.frame_id);
    }
    ids
}

/// The rows and system as a user would have them: written to text and read back.
fn through_files(system: &System, rows: &[TelemetryRow]) -> (System, Telemetry) {
    let system = System::parse(&system.to_ron(), "system.ron").unwrap();
    let text = write_telemetry(rows, "exported by the test");
    let telemetry = read_telemetry(text.as_bytes(), "telemetry.csv", &system, false).unwrap();
    (system, telemetry)
}

fn wxyz(q: (f64, f64, f64, f64)) -> Rotation<Icrs, Camera> {
    Rotation::from_wxyz([q.0, q.1, q.2, q.3]).unwrap()
}

/// `(boresight RMS, roll RMS)` of predictions against the truth's cameras, arcsec.
fn errors(
    predictions: &[Prediction],
    truth: &[TruthFrame],
    pick: fn(&TruthFrame) -> (f64, f64, f64, f64),
) -> (f64, f64) {
    let z = UnitVector::<Camera>::from_unit_unchecked(Vector3::z());
    let (mut bore, mut roll) = (0.0, 0.0);
    for p in predictions {
        let t = truth.iter().find(|t| t.frame_id == p.frame_id).unwrap();
        let want = wxyz(pick(t));
        let b = p
            .camera
            .inverse()
            .apply(&z)
            .angle_to(&want.inverse().apply(&z))
            * ARCSEC_PER_RAD;
        let r = (want * p.camera.inverse()).rotation_vector().z * ARCSEC_PER_RAD;
        bore += b * b;
        roll += r * r;
    }
    let n = predictions.len() as f64;
    ((bore / n).sqrt(), (roll / n).sqrt())
}

/// Calibrates the first [`TRAIN`] rows (3 % gross outliers injected), predicts the next
/// [`HELD_OUT`], and returns the run, the predictions and the ids of the injected outliers.
fn calibrate_and_predict(
    e: &Export,
    model: ModelKind,
) -> (CalibrationRun, Vec<Prediction>, Vec<u64>) {
    let mut train: Vec<TelemetryRow> = e.rows[..TRAIN].to_vec();
    let outliers = inject_gross_outliers(&mut train, 0.03, 99);
    let (system, telemetry) = through_files(&e.system, &train);
    let run = calibrate(
        &system,
        &telemetry,
        "telemetry.csv",
        &CalibrateParams::new(model),
    )
    .unwrap();
    // The calibration file round-trips, and predict loads it.
    let calibration = Calibration::parse(&run.calibration.to_ron(), "calibration.ron").unwrap();
    assert_eq!(calibration, run.calibration);
    let (_, held_out) = through_files(&e.system, &e.rows[TRAIN..TRAIN + HELD_OUT]);
    let predictions = predict(
        &calibration,
        "calibration.ron",
        &system,
        "system.ron",
        &held_out.rows,
    )
    .unwrap();
    // The predictions file round-trips: shortest round-trip float formatting, then the
    // reader renormalises (1e-14 rad).
    let back = read_predictions(write_predictions(&predictions).as_bytes(), "pred.csv").unwrap();
    assert_eq!(back.len(), predictions.len());
    for (a, b) in back.iter().zip(&predictions) {
        assert_eq!(a.frame_id, b.frame_id);
        assert!(a.camera.angle_to(&b.camera) < 1e-14);
    }
    // `predict --times` puts the query's time first: read past, the same predictions.
    let text = write_predictions(&predictions);
    let timed: String = text
        .lines()
        .enumerate()
        .map(|(k, l)| match k {
            0 => format!("time,{l}\n"),
            _ => format!("2026-03-01T00:00:{:02}.5 UTC,{l}\n", k % 60),
        })
        .collect();
    let back_timed = read_predictions(timed.as_bytes(), "timed.csv").unwrap();
    assert_eq!(back_timed, back);
    // Blank lines are not rows, and an error names the row's own line: line 5 of header,
    // row, blank, blank, bad row (the csv crate's position would give line 3).
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let row = lines.next().unwrap();
    let (id, rest) = row.split_once(',').unwrap();
    let (_, rest) = rest.split_once(',').unwrap();
    let bad = format!("{header}\n{row}\n\n\n{id},north,{rest}\n");
    let e = read_predictions(bad.as_bytes(), "blank.csv")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("blank.csv:5:"), "{e}");
    let blank = format!("{header}\n\n{row}\n\n");
    assert_eq!(
        read_predictions(blank.as_bytes(), "blank.csv")
            .unwrap()
            .len(),
        1
    );
    (run, predictions, outliers)
}

fn report(label: &str, run: &CalibrationRun, predictions: &[Prediction], e: &Export) -> (f64, f64) {
    let (bore, roll) = errors(predictions, &e.truth.frames, |t| t.camera_ideal);
    let (bore_true, roll_true) = errors(predictions, &e.truth.frames, |t| t.camera_true);
    let a = &run.calibration.file.frames;
    eprintln!(
        "{label}: {} rows, {} with camera, {} used, {} rejected; {HELD_OUT} held-out poses: \
         boresight RMS {bore:.3} arcsec, roll RMS {roll:.3} arcsec against the ideal \
         prediction ({bore_true:.3}, {roll_true:.3} against the true camera)",
        a.rows,
        a.with_camera,
        a.used,
        a.rejected.len()
    );
    for p in &run.calibration.file.parameters {
        eprintln!(
            "  {} = {:.3} +- {:?}",
            p.name, p.value_arcsec, p.sigma_arcsec
        );
    }
    (bore, roll)
}

#[test]
#[ignore = "slow: 1,200 lost-in-space frames of the beyond preset, full-model calibration"]
fn full_model_predicts_held_out_poses_to_the_issue_targets() {
    let (campaign, records) = run_campaign(preset("beyond.ron"), (TRAIN + HELD_OUT) as u64);
    let e = export(&campaign, &records).unwrap();
    let started = std::time::Instant::now();
    let (run, predictions, outliers) = calibrate_and_predict(&e, ModelKind::Full);
    eprintln!(
        "calibrate + predict: {:.2} s",
        started.elapsed().as_secs_f64()
    );
    let (bore, roll) = report("full model, chain truth", &run, &predictions, &e);
    // The issue's targets.
    assert!(bore < 1.5, "boresight RMS {bore} arcsec");
    assert!(roll < 10.0, "roll RMS {roll} arcsec");
    // The per-row sigmas describe the errors against the true camera (there the tracker's
    // own noise dominates, independently per row): RMS error / RMS sigma within 0.8 to 1.25
    // (the uncertainty issue's band; 200 rows measure it to about 5 %; measured 1.09, 1.07).
    let truth: Vec<TruthAttitude> = e
        .truth
        .frames
        .iter()
        .map(|t| TruthAttitude {
            frame_id: t.frame_id,
            camera: wxyz(t.camera_true),
        })
        .collect();
    let ev = evaluate(&predictions, &truth, TruthKind::TrueCamera, 0).unwrap();
    let c = ev.sigma_calibration;
    eprintln!("against the true camera, RMS error / RMS sigma: {c:?}");
    assert_eq!(c.boresight_rows, predictions.len());
    for ratio in [c.boresight_ratio.unwrap(), c.roll_ratio.unwrap()] {
        assert!((0.8..=1.25).contains(&ratio), "{c:?}");
    }
    // Every injected gross error (1 to 10 degrees, thousands of sigmas) is rejected.
    let rejected: Vec<u64> = run
        .calibration
        .file
        .frames
        .rejected
        .iter()
        .map(|n| n.frame_id)
        .collect();
    assert!(outliers.iter().all(|id| rejected.contains(id)));
    assert_eq!(
        run.calibration.file.observability.verdict,
        ObservableVerdict::Full
    );
    // The estimate is within 5 sigma of the folded truth, parameter by parameter (5 sigma:
    // seven parameters, no false alarm at 6e-7 each).
    let truth = e.truth.folded_chain.to_array();
    for (p, t) in run.calibration.file.parameters.iter().zip(truth) {
        let s = p.sigma_arcsec.unwrap();
        assert!(
            (p.value_arcsec - t).abs() < 5.0 * s,
            "{}: {} vs {t} (sigma {s})",
            p.name,
            p.value_arcsec
        );
    }
}

#[test]
#[ignore = "slow: 1,200 lost-in-space frames with the paper's constant T, paper estimator"]
fn paper_model_predicts_held_out_poses_of_a_paper_truth() {
    let s = scenario(
        r#"(name: "paper-truth", frames: 1, seed: 331, attitude: Random,
            gimbal: Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0)),
            tracker_noise: (2.0, 2.0, 15.0),
            camera: (fov_deg: 5.0, width_px: 1024, height_px: 1024, mag_limit: 6.5,
                     centroid_sigma_px: 0.1, mag_sigma: 0.2, drop_fraction: 0.02,
                     false_stars_per_frame: 0.2),
            truth: Paper(d_alpha_deg: 1.5, d_beta_deg: 1.0),
            camera_attitude: LostInSpace)"#,
    );
    let (campaign, records) = run_campaign(s, (TRAIN + HELD_OUT) as u64);
    let e = export(&campaign, &records).unwrap();
    for model in [ModelKind::Paper, ModelKind::TwoAngle, ModelKind::Full] {
        let (run, predictions, _) = calibrate_and_predict(&e, model);
        let (bore, roll) = report(
            &format!("{} model, paper truth", model.cli_name()),
            &run,
            &predictions,
            &e,
        );
        // The issue's targets, for every model: a constant T is a special case of each.
        assert!(bore < 1.5, "{model:?}: boresight RMS {bore} arcsec");
        assert!(roll < 10.0, "{model:?}: roll RMS {roll} arcsec");
    }
}

/// A fast scenario: the full chain, the camera attitude known with a star camera's noise.
fn known_camera(gimbal: &str) -> Scenario {
    scenario(&format!(
        r#"(name: "known", frames: 1, seed: 17, attitude: Random, gimbal: {gimbal},
            tracker_noise: (2.0, 2.0, 15.0),
            truth: Chain(base_arcsec: (120.0, -80.0, 200.0), nonorthogonality_arcsec: 45.0,
                         mounting_arcsec: (-300.0, 150.0, 600.0),
                         encoder_offsets_arcsec: (1800.0, -900.0)),
            camera_attitude: Known(noise_arcsec: (2.0, 2.0, 30.0)))"#
    ))
}

const MOVING: &str = "Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0))";

#[test]
fn calibration_does_not_depend_on_row_order() {
    let (campaign, records) = run_campaign(known_camera(MOVING), 300);
    let e = export(&campaign, &records).unwrap();
    let (system, telemetry) = through_files(&e.system, &e.rows);
    let mut shuffled = telemetry.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for i in (1..shuffled.rows.len()).rev() {
        shuffled.rows.swap(i, rng.random_range(0..=i));
    }
    for model in [ModelKind::Full, ModelKind::TwoAngle, ModelKind::Paper] {
        let params = CalibrateParams::new(model);
        let a = calibrate(&system, &telemetry, "t.csv", &params).unwrap();
        let b = calibrate(&system, &shuffled, "t.csv", &params).unwrap();
        let (pa, pb) = (
            a.calibration.file.chain.to_array(),
            b.calibration.file.chain.to_array(),
        );
        for (x, y) in pa.iter().zip(pb) {
            // Sums in another order round differently, and Gauss-Newton stops at a step of
            // 1e-12 rad (2e-7 arcsec): 1e-5 arcsec.
            assert!((x - y).abs() < 1e-5, "{model:?}: {pa:?} vs {pb:?}");
        }
        assert_eq!(
            a.calibration.file.frames.used,
            b.calibration.file.frames.used
        );
        assert_eq!(
            a.calibration.file.frames.rejected.len(),
            b.calibration.file.frames.rejected.len()
        );
    }
}

/// Predictions of the same rows under two systems, compared frame by frame (arcsec).
fn largest_difference(a: &[Prediction], b: &[Prediction]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            assert_eq!(p.frame_id, q.frame_id);
            p.camera.angle_to(&q.camera) * ARCSEC_PER_RAD
        })
        .fold(0.0, f64::max)
}

#[test]
fn calibration_does_not_depend_on_the_choice_of_mounts() {
    let (campaign, records) = run_campaign(known_camera(MOVING), 400);
    let e = export(&campaign, &records).unwrap();
    let (train, test) = (&e.rows[..300], &e.rows[300..]);
    let fit = |system: &System, train: &[TelemetryRow], test: &[TelemetryRow]| {
        let (system, telemetry) = through_files(system, train);
        let run = calibrate(&system, &telemetry, "t.csv", &CalibrateParams::default()).unwrap();
        let (_, test) = through_files(&system, test);
        predict(&run.calibration, "c.ron", &system, "s.ron", &test.rows).unwrap()
    };
    let reference = fit(&e.system, train, test);
    // The reference is itself right: against each held-out row's ideal camera (the truth
    // chain at the row's tracker and encoders), the boresight error is within 1.5 arcsec RMS
    // and 3 arcsec at worst (300 frames of 2 arcsec noise fit the chain to ~0.5 arcsec), so
    // that the comparisons below compare good answers.
    let boresight: Vec<f64> = reference
        .iter()
        .map(|p| {
            let t = e
                .truth
                .frames
                .iter()
                .find(|f| f.frame_id == p.frame_id)
                .unwrap();
            let (w, x, y, z) = t.camera_ideal;
            let ideal = Rotation::<Icrs, Camera>::from_wxyz([w, x, y, z]).unwrap();
            let v = (p.camera * ideal.inverse()).rotation_vector() * ARCSEC_PER_RAD;
            v.x.hypot(v.y)
        })
        .collect();
    assert_eq!(boresight.len(), 100);
    let rms = (boresight.iter().map(|b| b * b).sum::<f64>() / 100.0).sqrt();
    let worst = boresight.iter().copied().fold(0.0, f64::max);
    eprintln!("reference predictions: boresight RMS {rms:.3} arcsec, worst {worst:.3}");
    assert!(rms < 1.5 && worst < 3.0, "RMS {rms} arcsec, worst {worst}");

    // (a) Another body frame: C1' = R C1, C2' = C2 R^-1 with a large R. Rows unchanged.
    let r = Rotation::<Body, Body>::from_axis_angle([0.3, -1.0, 0.6], 2.1).unwrap();
    let mut other = e.system;
    other.mounts.tracker_to_body = r * e.system.mounts.tracker_to_body;
    other.mounts.body_to_gimbal_base = e.system.mounts.body_to_gimbal_base * r.inverse();
    let d = largest_difference(&reference, &fit(&other, train, test));
    // Only C2 C1 enters the model; it is the same to rounding: 1e-6 arcsec.
    assert!(d < 1e-6, "(a) body frame: {d} arcsec");
    eprintln!("(a) body frame: {d} arcsec");

    // (b) Another tracker frame, turned by 70 degrees about its boresight: every tracker
    // quaternion becomes Rz A0 and C1' = C1 Rz^-1. The tracker sigmas (2, 2, 15) are the same
    // in the turned frame.
    let rz =
        Rotation::<StarTracker, StarTracker>::from_axis_angle([0.0, 0.0, 1.0], 70f64.to_radians())
            .unwrap();
    let turn = |rows: &[TelemetryRow]| -> Vec<TelemetryRow> {
        rows.iter()
            .map(|row| TelemetryRow {
                tracker: rz * row.tracker,
                ..*row
            })
            .collect()
    };
    let mut other = e.system;
    other.mounts.tracker_to_body = e.system.mounts.tracker_to_body * rz.inverse();
    let d = largest_difference(&reference, &fit(&other, &turn(train), &turn(test)));
    // The same products to rounding of the turned quaternions: 1e-6 arcsec.
    assert!(d < 1e-6, "(b) tracker frame: {d} arcsec");
    eprintln!("(b) tracker frame: {d} arcsec");

    // (c) A gimbal-base mount off by 100 arcsec: the truth re-expressed puts the difference
    // into the base misalignment B, which the full model estimates. Same rows.
    let error =
        Rotation::<boresight_frames::GimbalBase, boresight_frames::GimbalBase>::from_axis_angle(
            [1.0, 2.0, -0.5],
            100.0 / ARCSEC_PER_RAD,
        )
        .unwrap();
    let mut other = e.system;
    other.mounts.body_to_gimbal_base = error * e.system.mounts.body_to_gimbal_base;
    let d = largest_difference(&reference, &fit(&other, train, test));
    // The same optimum reached from another start: Gauss-Newton stops at steps of 1e-12 rad;
    // 1e-4 arcsec.
    assert!(d < 1e-4, "(c) gimbal-base mount: {d} arcsec");
    eprintln!("(c) gimbal-base mount: {d} arcsec");
}

#[test]
fn a_bad_row_stops_the_read_with_file_line_column_and_value() {
    let (campaign, records) = run_campaign(known_camera(MOVING), 20);
    let e = export(&campaign, &records).unwrap();
    let text = write_telemetry(&e.rows, "");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    // Line 8 (the header is line 1): the outer angle becomes text.
    let cells: Vec<&str> = lines[7].split(',').collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let outer = header.iter().position(|c| *c == "outer_deg").unwrap();
    let mut bad: Vec<String> = cells.iter().map(|c| (*c).to_owned()).collect();
    bad[outer] = "12.5deg".into();
    lines[7] = bad.join(",");
    let text = lines.join("\n");
    let err = read_telemetry(text.as_bytes(), "train.csv", &e.system, false).unwrap_err();
    let TelemetryError::Row(row) = &err else {
        panic!("expected a bad row, got {err}");
    };
    assert_eq!(
        (row.line, row.column.as_str(), row.value.as_str()),
        (8, "outer_deg", "12.5deg")
    );
    assert_eq!(
        err.to_string(),
        "train.csv:8: column `outer_deg`: value `12.5deg`: expected a number"
    );
}

#[test]
fn skipped_bad_rows_are_listed_and_counted_in_the_calibration() {
    let (campaign, records) = run_campaign(known_camera(MOVING), 60);
    let e = export(&campaign, &records).unwrap();
    let text = write_telemetry(&e.rows, "");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let data_lines = lines.len() - 1;
    // Three bad rows of three kinds: a missing field, a non-unit tracker quaternion, a
    // repeated frame_id (a copy of the row before, with a later time).
    lines[10] = lines[10].rsplit_once(',').unwrap().0.to_owned();
    let mut cells: Vec<String> = lines[20].split(',').map(str::to_owned).collect();
    cells[2] = "1.5".into();
    lines[20] = cells.join(",");
    let mut cells: Vec<String> = lines[30].split(',').map(str::to_owned).collect();
    let previous: Vec<&str> = lines[29].split(',').collect();
    cells[1] = previous[1].to_owned();
    lines[30] = cells.join(",");
    let text = lines.join("\n");
    let telemetry = read_telemetry(text.as_bytes(), "train.csv", &e.system, true).unwrap();
    let run = calibrate(
        &e.system,
        &telemetry,
        "train.csv",
        &CalibrateParams::default(),
    )
    .unwrap();
    let file = &run.calibration.file;
    let skipped: Vec<u64> = file.skipped_rows.iter().map(|s| s.line).collect();
    assert_eq!(skipped, [11, 21, 31]);
    assert!(file.skipped_rows[0].reason.contains("fields"));
    assert!(file.skipped_rows[1].reason.contains("norm"));
    assert!(file.skipped_rows[2].reason.contains("repeated"));
    // No row is dropped without a trace.
    assert_eq!(file.frames.rows + file.skipped_rows.len(), data_lines);
    // The list survives the file.
    let back = Calibration::parse(&run.calibration.to_ron(), "c.ron").unwrap();
    assert_eq!(back.file.skipped_rows, file.skipped_rows);
}

#[test]
fn unobservable_poses_give_a_calibration_of_the_observable_part() {
    // The inner angle never moves (at zero): to first order gamma mixes with the mounting's z
    // and the base's y with the mounting's y. At the misalignment's operating point (hundreds
    // of arcsec) the null directions also touch the other parameters at the 1e-3 level (the
    // rotations do not commute), so the fit names every parameter not estimable on its own:
    // only the five observable combinations are determined, and they are reported.
    let fixed_inner = "Random(outer_deg: (-90.0, 90.0), inner_deg: (0.0, 0.0))";
    let (campaign, records) = run_campaign(known_camera(fixed_inner), 400);
    let e = export(&campaign, &records).unwrap();
    let (system, telemetry) = through_files(&e.system, &e.rows[..300]);
    let run = calibrate(&system, &telemetry, "t.csv", &CalibrateParams::default()).unwrap();
    let file = &run.calibration.file;
    let o = &file.observability;
    assert_eq!(o.verdict, ObservableVerdict::Deficient);
    assert!(o.rank < 7 && !o.unobservable.is_empty(), "{o:?}");
    assert!(o.diagnosis.contains("inner"), "{}", o.diagnosis);
    eprintln!(
        "fixed inner angle: rank {}, unobservable: {:?}",
        o.rank,
        o.unobservable
            .iter()
            .map(|u| &u.description)
            .collect::<Vec<_>>()
    );
    // A parameter with a component in an unobservable combination has no sigma.
    for (k, p) in file.parameters.iter().enumerate() {
        let in_null = o.unobservable.iter().any(|u| u.coefficients[k] != 0.0);
        assert!(!in_null || p.sigma_arcsec.is_none(), "{}", p.name);
    }
    assert!(file.correlations.is_none());
    // What the poses do determine is named, with sigmas: one combination per rank, each
    // orthogonal to every unobservable one (to rounding), at arcsecond level (300 frames,
    // camera sigma of the export).
    assert_eq!(o.observable.len(), o.rank, "{:?}", o.observable);
    for c in &o.observable {
        assert!(c.sigma_arcsec > 0.0 && c.sigma_arcsec < 10.0, "{c:?}");
        for u in &o.unobservable {
            let dot: f64 = c
                .coefficients
                .iter()
                .zip(&u.coefficients)
                .map(|(a, b)| a * b)
                .sum();
            assert!(dot.abs() < 1e-6, "{} . {}", c.description, u.description);
        }
    }
    // The calibration is written and read back, the observable part with it.
    let calibration = Calibration::parse(&run.calibration.to_ron(), "c.ron").unwrap();
    assert_eq!(calibration.file.observability.observable, o.observable);
    // It predicts poses like those it saw (same inner angle) to the issue's targets.
    let (_, held_out) = through_files(&e.system, &e.rows[300..]);
    let predictions = predict(&calibration, "c.ron", &system, "s.ron", &held_out.rows).unwrap();
    let (bore, roll) = errors(&predictions, &e.truth.frames, |t| t.camera_ideal);
    eprintln!(
        "fixed inner angle, held out at the same angle: boresight {bore:.3}, roll {roll:.3} arcsec"
    );
    assert!(bore < 1.5 && roll < 10.0, "{bore} {roll}");
}
