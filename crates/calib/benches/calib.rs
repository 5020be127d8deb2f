//! Criterion benches: the full model and the two-angle estimator on 10,000 frames.
#![allow(clippy::unwrap_used, missing_docs)]

use boresight_calib::{
    CameraSolution, FullModelParams, Observation, TwoAngleParams, covariance_from_sigmas,
    fit_full_model, two_angle_estimate,
};
use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::{ChainErrors, EncoderOffsets, TruthChain};
use boresight_frames::{ARCSEC_PER_RAD, Rotation};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// 10,000 frames of the noisy scenario (camera 1, 1, 30 arcsec; tracker 2, 2, 15).
fn frames(n: usize) -> (Mounts, Vec<Observation>) {
    let a = 1.0 / ARCSEC_PER_RAD;
    let mounts = Mounts {
        tracker_to_body: Rotation::from_axis_angle([1.0, 0.2, 0.0], 1.2).unwrap(),
        body_to_gimbal_base: Rotation::from_axis_angle([0.0, 0.0, 1.0], 0.5).unwrap(),
    };
    let truth = TruthChain {
        chain: ChainErrors {
            base: Vector3::new(20.0, -30.0, 15.0) * a,
            nonorthogonality: 12.0 * a,
            mounting: Vector3::new(1800.0, -1080.0, 2880.0) * a,
        },
        encoder: EncoderOffsets {
            outer: 40.0 * a,
            inner: -25.0 * a,
        },
    };
    let (cam, trk) = ([a, a, 30.0 * a], [2.0 * a, 2.0 * a, 15.0 * a]);
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let mut normal3 =
        |s: [f64; 3]| Vector3::from_fn(|i, _| s[i] * rng.sample::<f64, _>(StandardNormal));
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let q = normal3([1.0; 3]);
        let tracker_true = Rotation::from_quaternion_unchecked(UnitQuaternion::new_normalize(
            Quaternion::new(0.3, q.x, q.y, q.z),
        ));
        let phase = i as f64 * 0.618;
        let angles =
            GimbalAngles::new(1.5 * phase.sin(), 0.26 + 0.78 * (1.7 * phase).cos()).unwrap();
        let camera_true = truth.camera_attitude(&mounts, &tracker_true, &angles);
        let tracker = Rotation::from_quaternion_unchecked(
            UnitQuaternion::from_scaled_axis(normal3(trk)) * tracker_true.quaternion(),
        );
        let camera = Rotation::from_quaternion_unchecked(
            UnitQuaternion::from_scaled_axis(normal3(cam)) * camera_true.quaternion(),
        );
        out.push(Observation {
            motion: None,
            time_s: i as f64,
            frame_id: i as u64,
            tracker,
            tracker_cov: covariance_from_sigmas(trk),
            angles,
            camera: Some(CameraSolution {
                attitude: camera,
                cov: covariance_from_sigmas(cam),
            }),
        });
    }
    (mounts, out)
}

fn benches(c: &mut Criterion) {
    let (mounts, obs) = frames(10_000);
    let full = FullModelParams::default();
    let two = TwoAngleParams::default();
    let fit = fit_full_model(&mounts, &obs, &full).unwrap();
    let est = two_angle_estimate(&mounts, &obs, &two).unwrap();
    eprintln!(
        "full model: {} iterations, {} noise rounds (converged {}); two-angle: {} iterations, \
         {} noise rounds (converged {})",
        fit.iterations,
        fit.noise.iterations,
        fit.noise.converged,
        est.iterations,
        est.noise.iterations,
        est.noise.converged
    );
    c.bench_function("full_model_10000_frames", |b| {
        b.iter(|| fit_full_model(&mounts, &obs, &full).unwrap())
    });
    c.bench_function("two_angle_10000_frames", |b| {
        b.iter(|| two_angle_estimate(&mounts, &obs, &two).unwrap())
    });
    // The stated noise (one fit, the variance factor only): what the estimators cost before
    // the variance components became the default.
    let full_stated = FullModelParams {
        noise: boresight_calib::NoiseModel::Stated,
        ..FullModelParams::default()
    };
    let two_stated = TwoAngleParams {
        noise: boresight_calib::NoiseModel::Stated,
        ..TwoAngleParams::default()
    };
    c.bench_function("full_model_10000_frames_stated_noise", |b| {
        b.iter(|| fit_full_model(&mounts, &obs, &full_stated).unwrap())
    });
    c.bench_function("two_angle_10000_frames_stated_noise", |b| {
        b.iter(|| two_angle_estimate(&mounts, &obs, &two_stated).unwrap())
    });
    // The same frames with a distinct camera covariance on every frame (as QUEST gives):
    // validation cannot reuse the previous frame's check.
    let distinct: Vec<Observation> = obs
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let mut o = *o;
            if let Some(c) = &mut o.camera {
                c.cov *= 1.0 + 1e-6 * i as f64;
            }
            o
        })
        .collect();
    c.bench_function("two_angle_10000_frames_distinct_camera_cov", |b| {
        b.iter(|| two_angle_estimate(&mounts, &distinct, &two).unwrap())
    });
    // The share of input validation in both (every estimator validates first).
    c.bench_function("validate_10000_frames", |b| {
        b.iter(|| boresight_calib::validate(&obs).unwrap())
    });
}

criterion_group!(calib, benches);
criterion_main!(calib);
