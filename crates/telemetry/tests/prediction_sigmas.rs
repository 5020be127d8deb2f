//! `predict`'s per-row sigmas against an independent simulator with gimbal jitter the system
//! file does not state.
//!
//! The telemetry here is written by a generator of its own, apart from the project's simulator
//! and model: the physical chain `A4 = M C4(beta + e_in) N C3(alpha + e_out) B C2 C1 A0` of
//! `docs/conventions.md` as explicit matrices (nalgebra only, no `frames` or `calib` code), the
//! true gimbal angles the encoder readings plus an anisotropic jitter (outer and inner axis
//! different, neither in the system file), star tracker and camera noise as stated in the
//! system file, and the files as text. The calibration (full model) is made on one part of
//! each seed's rows and `predict` runs on held-out rows; its sigmas against the true camera must
//! be the scatter of its errors: RMS(error) / RMS(sigma) within 0.8 to 1.25 across the optical
//! axis and in roll (issue 16's target), pooled over seeds.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::f64::consts::FRAC_1_SQRT_2;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_frames::ARCSEC_PER_RAD;
use boresight_telemetry::calibrate::{CalibrateParams, calibrate};
use boresight_telemetry::calibration::{Calibration, ModelKind};
use boresight_telemetry::predict::predict;
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::read_telemetry;

const TRAIN: usize = 500;
const HELD_OUT: usize = 200;
const SEEDS: u64 = 12;
/// Stated in the system file: tracker (x, y, roll) and camera (x, y, roll), arcsec.
const TRACKER_SIGMA: [f64; 3] = [3.0, 3.0, 20.0];
const CAMERA_SIGMA: [f64; 3] = [1.5, 1.5, 25.0];
/// Not stated anywhere: the gimbal's jitter that the encoders do not see, arcsec.
const OUTER_JITTER: f64 = 18.0;
const INNER_JITTER: f64 = 5.0;

fn rad(arcsec: f64) -> f64 {
    arcsec / ARCSEC_PER_RAD
}

fn about_y(a: f64) -> Matrix3<f64> {
    Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
}

fn about_x(a: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos())
}

fn about_z(a: f64) -> Matrix3<f64> {
    Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0)
}

fn exp(v: Vector3<f64>) -> Matrix3<f64> {
    Rotation3::new(v).into_inner()
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller.
    let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn small(rng: &mut ChaCha8Rng, sigma_arcsec: [f64; 3]) -> Matrix3<f64> {
    exp(Vector3::new(
        rad(sigma_arcsec[0]) * gaussian(rng),
        rad(sigma_arcsec[1]) * gaussian(rng),
        rad(sigma_arcsec[2]) * gaussian(rng),
    ))
}

fn wxyz(m: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m));
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

fn matrix(q: [f64; 4]) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner()
}

/// A uniformly random rotation (a normalised Gaussian quaternion).
fn uniform(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    let q = [gaussian(rng), gaussian(rng), gaussian(rng), gaussian(rng)];
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    matrix(q.map(|v| v / n))
}

/// The rows of one seed as telemetry text, and the true camera of each row.
fn generate(seed: u64, rows: usize) -> (String, Vec<Matrix3<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5167_0000 + seed);
    let c1 = matrix([0.9238795325112867, 0.0, 0.3826834323650898, 0.0]);
    let c2 = matrix([FRAC_1_SQRT_2, 0.0, 0.0, FRAC_1_SQRT_2]);
    // The chain's errors, arcsec: base, non-orthogonality, mounting, encoder offsets.
    let b = exp(Vector3::new(rad(60.0), rad(-40.0), rad(90.0)));
    let n = about_z(rad(30.0));
    let m = exp(Vector3::new(rad(-100.0), rad(50.0), rad(200.0)));
    let (e_out, e_in) = (rad(300.0), rad(-200.0));
    let mut text = String::from(
        "time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,\
         camera_qw,camera_qx,camera_qy,camera_qz\n",
    );
    let mut truth = Vec::with_capacity(rows);
    for i in 0..rows {
        let a0 = uniform(&mut rng);
        let outer_deg: f64 = rng.random_range(-170.0..170.0);
        let inner_deg: f64 = rng.random_range(-60.0..80.0);
        let alpha = outer_deg.to_radians() + rad(OUTER_JITTER) * gaussian(&mut rng);
        let beta = inner_deg.to_radians() + rad(INNER_JITTER) * gaussian(&mut rng);
        let a4 = m * about_x(beta + e_in) * n * about_y(alpha + e_out) * b * c2 * c1 * a0;
        let tracker = small(&mut rng, TRACKER_SIGMA) * a0;
        let camera = small(&mut rng, CAMERA_SIGMA) * a4;
        let (t, c) = (wxyz(&tracker), wxyz(&camera));
        text.push_str(&format!(
            "{i},{i},{},{},{},{},{outer_deg},{inner_deg},{},{},{},{}\n",
            t[0], t[1], t[2], t[3], c[0], c[1], c[2], c[3]
        ));
        truth.push(a4);
    }
    (text, truth)
}

fn system() -> System {
    let text = format!(
        "(tracker_to_body: (0.9238795325112867, 0.0, 0.3826834323650898, 0.0), \
         body_to_gimbal_base: (0.7071067811865476, 0.0, 0.0, 0.7071067811865476), \
         outer_range_deg: (-180.0, 180.0), inner_range_deg: (-90.0, 90.0), \
         tracker_sigma_arcsec: ({}, {}, {}), camera_sigma_arcsec: ({}, {}, {}))",
        TRACKER_SIGMA[0],
        TRACKER_SIGMA[1],
        TRACKER_SIGMA[2],
        CAMERA_SIGMA[0],
        CAMERA_SIGMA[1],
        CAMERA_SIGMA[2]
    );
    System::parse(&text, "system.ron").unwrap()
}

/// Splits the text of `generate` after the header and `TRAIN` rows.
fn split(text: &str) -> (String, String) {
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.collect();
    let join = |part: &[&str]| format!("{header}\n{}\n", part.join("\n"));
    (join(&rows[..TRAIN]), join(&rows[TRAIN..]))
}

#[test]
fn predicted_sigmas_match_the_errors_under_unstated_anisotropic_jitter() {
    let system = system();
    let (mut err2, mut sig2) = ([0.0; 2], [0.0; 2]);
    let mut rows = 0usize;
    let (mut outer_found, mut inner_found) = (Vec::new(), Vec::new());
    for seed in 0..SEEDS {
        let (text, truth) = generate(seed, TRAIN + HELD_OUT);
        let (train, held_out) = split(&text);
        let telemetry = read_telemetry(train.as_bytes(), "train.csv", &system, false).unwrap();
        let run = calibrate(
            &system,
            &telemetry,
            "train.csv",
            &CalibrateParams::new(ModelKind::Full),
        )
        .unwrap();
        let calibration = Calibration::parse(&run.calibration.to_ron(), "c.ron").unwrap();
        if let Some(j) = &calibration.file.noise {
            outer_found.push(j.outer_jitter_arcsec);
            inner_found.push(j.inner_jitter_arcsec);
        }
        let held = read_telemetry(held_out.as_bytes(), "held.csv", &system, false).unwrap();
        let predictions =
            predict(&calibration, "c.ron", &system, "system.ron", &held.rows).unwrap();
        assert_eq!(predictions.len(), HELD_OUT);
        for p in &predictions {
            let want = truth[usize::try_from(p.frame_id).unwrap()];
            // The prediction's error as a small rotation in camera axes.
            let e = Rotation3::from_matrix_unchecked(p.camera.matrix() * want.transpose())
                .scaled_axis()
                * ARCSEC_PER_RAD;
            err2[0] += e.x * e.x + e.y * e.y;
            err2[1] += e.z * e.z;
            let (b, r) = (
                p.boresight_sigma_arcsec.unwrap(),
                p.roll_sigma_arcsec.unwrap(),
            );
            sig2[0] += b * b;
            sig2[1] += r * r;
            rows += 1;
        }
    }
    let ratio = |k: usize| (err2[k] / sig2[k]).sqrt();
    let n = rows as f64;
    eprintln!(
        "{rows} held-out rows over {SEEDS} seeds: boresight RMS error {:.3} arcsec, RMS sigma \
         {:.3} (ratio {:.3}); roll RMS error {:.3}, RMS sigma {:.3} (ratio {:.3}); jitter found \
         outer {outer_found:.2?}, inner {inner_found:.2?} arcsec (true {OUTER_JITTER}, \
         {INNER_JITTER})",
        (err2[0] / n).sqrt(),
        (sig2[0] / n).sqrt(),
        ratio(0),
        (err2[1] / n).sqrt(),
        (sig2[1] / n).sqrt(),
        ratio(1)
    );
    // The jitter is found per axis (the variance components of the calibration): the mean
    // over seeds within 10 % of the truth (each seed's estimate scatters by about 5 %).
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert_eq!(outer_found.len(), SEEDS as usize);
    assert!(
        (mean(&outer_found) / OUTER_JITTER - 1.0).abs() < 0.1,
        "{outer_found:?}"
    );
    assert!(
        (mean(&inner_found) / INNER_JITTER - 1.0).abs() < 0.1,
        "{inner_found:?}"
    );
    // 2,400 rows: the RMS of 2,400 (correlated within a seed) errors is known to a few
    // percent; the target band is 0.8 to 1.25.
    for (k, name) in [(0, "boresight"), (1, "roll")] {
        assert!(
            (0.8..=1.25).contains(&ratio(k)),
            "{name}: RMS error / RMS sigma = {}",
            ratio(k)
        );
    }
}
