//! The full model's optional terms (encoder scale and once-per-revolution errors, time
//! offsets, breathing) on frames simulated from an exact truth written here, independently of
//! the model's code: the truth moves the tracker by its exact rotation, evaluates the encoder
//! errors and the chain's harmonics at the true instants, and composes the camera with the
//! frames crate.

use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{Icrs, Rotation, StarTracker};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::sim::{ARCSEC, DEG, random_rotation, tilted_mounts};
use crate::{
    Breathing, CameraSolution, FullModelParams, ModelTerms, Motion, NoiseModel, Observation,
    TermValues, covariance_from_sigmas, fit_full_model,
};

const PERIOD_S: f64 = 5400.0;

/// The truth: chain (orbit average), terms, and the motion of the scan.
#[derive(Clone, Copy)]
struct Truth {
    mounts: Mounts,
    chain: [f64; 7],
    values: TermValues,
    /// Tracker body rate, rad/s, tracker axes (constant).
    omega: Vector3<f64>,
}

fn truth() -> Truth {
    let a = ARCSEC;
    let mut values = TermValues {
        encoder_scale: [80e-6, -50e-6],
        once_per_rev: [5.0 * a, -4.0 * a, 3.0 * a, 6.0 * a],
        camera_time_offset_s: 0.025,
        tracker_time_offset_s: 0.0,
        ..TermValues::default()
    };
    values.breathing[0] = [3.0, -2.0, 4.0, 1.5, -3.0, 2.5, 5.0].map(|x| x * a);
    values.breathing[1] = [-1.0, 2.0, -3.0, 0.5, 2.0, -1.5, 4.0].map(|x| x * a);
    Truth {
        mounts: tilted_mounts(),
        chain: [20.0, -15.0, 30.0, 10.0, -25.0, 12.0, 40.0].map(|x| x * a),
        values,
        omega: Vector3::new(0.02, -0.01, 0.05) * DEG,
    }
}

fn all_terms() -> ModelTerms {
    ModelTerms {
        encoder_scale: true,
        encoder_once_per_rev: true,
        camera_time_offset: true,
        tracker_time_offset: false,
        breathing: Some(Breathing {
            period_s: PERIOD_S,
            phase_epoch_s: 0.0,
            harmonics: 1,
        }),
    }
}

/// Encoder readings and rates of the scan at `t`: the outer axis sweeps +-100 deg in 600 s
/// (up to 1.05 deg/s), the inner +-40 deg about 10 deg in 370 s.
fn readings(t: f64) -> (f64, f64, f64, f64) {
    let (wo, wi) = (std::f64::consts::TAU / 600.0, std::f64::consts::TAU / 370.0);
    let (ao, ai) = (100.0 * DEG, 40.0 * DEG);
    (
        ao * (wo * t + 0.3).sin(),
        10.0 * DEG + ai * (wi * t).sin(),
        ao * wo * (wo * t + 0.3).cos(),
        ai * wi * (wi * t).cos(),
    )
}

/// The chain at time `t`, written out (harmonic rows cos, sin of the orbit phase).
fn chain_at(tr: &Truth, t: f64) -> ChainErrors {
    let phi = std::f64::consts::TAU * t / PERIOD_S;
    let p: [f64; 7] = std::array::from_fn(|k| {
        tr.chain[k] + tr.values.breathing[0][k] * phi.cos() + tr.values.breathing[1][k] * phi.sin()
    });
    ChainErrors::from_parameters(&p)
}

/// The true angle of an axis whose encoder reads `r` (`scale`, `cos`, `sin` coefficients).
fn true_angle(r: f64, scale: f64, c: f64, s: f64) -> f64 {
    r + scale * r + c * r.cos() + s * r.sin()
}

/// The tracker's true attitude at `t`.
fn tracker_at(
    tr: &Truth,
    start: &Rotation<Icrs, StarTracker>,
    t: f64,
) -> Rotation<Icrs, StarTracker> {
    Rotation::<StarTracker, StarTracker>::from_rotation_vector(-tr.omega * t).unwrap() * *start
}

/// `frames` frames stamped every `step_s` seconds, with camera noise (1, 1, 10 arcsec) and
/// tracker noise (1, 1, 5 arcsec) drawn from `seed` (none when `noisy` is false); `motion`
/// says whether the frames carry their rates.
fn frames(
    tr: &Truth,
    seed: u64,
    n: usize,
    step_s: f64,
    noisy: bool,
    motion: bool,
) -> Vec<Observation> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let start: Rotation<Icrs, StarTracker> = random_rotation(&mut rng);
    let cam_sigma = [1.0, 1.0, 10.0].map(|x| x * ARCSEC);
    let trk_sigma = [1.0, 1.0, 5.0].map(|x| x * ARCSEC);
    let mut noise = |sigma: [f64; 3]| {
        Vector3::from_fn(|i, _| {
            let z: f64 = StandardNormal.sample(&mut rng);
            if noisy { sigma[i] * z } else { 0.0 }
        })
    };
    let v = &tr.values;
    (0..n)
        .map(|i| {
            let t = i as f64 * step_s;
            let (alpha, beta, alpha_rate, beta_rate) = readings(t);
            // The camera saw the instant t + dt_c; the tracker stamped t saw t + dt_t.
            let seen = t + v.camera_time_offset_s;
            let (ra, rb, _, _) = readings(seen);
            let angles_true = GimbalAngles::new(
                true_angle(ra, v.encoder_scale[0], v.once_per_rev[0], v.once_per_rev[1]),
                true_angle(rb, v.encoder_scale[1], v.once_per_rev[2], v.once_per_rev[3]),
            )
            .unwrap();
            let camera_true = chain_at(tr, seen).camera_attitude(
                &tr.mounts,
                &tracker_at(tr, &start, seen),
                &angles_true,
            );
            let tracker_read = tracker_at(tr, &start, t + v.tracker_time_offset_s);
            let camera = Rotation::from_rotation_vector(noise(cam_sigma)).unwrap() * camera_true;
            let tracker = Rotation::from_rotation_vector(noise(trk_sigma)).unwrap() * tracker_read;
            Observation {
                time_s: t,
                frame_id: i as u64,
                tracker,
                tracker_cov: covariance_from_sigmas(trk_sigma),
                angles: GimbalAngles::new(alpha, beta).unwrap(),
                camera: Some(CameraSolution {
                    attitude: camera,
                    cov: covariance_from_sigmas(cam_sigma),
                }),
                motion: motion.then_some(Motion {
                    tracker_rate: tr.omega,
                    outer_rate: alpha_rate,
                    inner_rate: beta_rate,
                }),
            }
        })
        .collect()
}

fn params(terms: ModelTerms) -> FullModelParams {
    FullModelParams {
        terms,
        noise: NoiseModel::Stated,
        ..FullModelParams::default()
    }
}

/// The true parameter vector in the order of `ModelTerms::names` for [`all_terms`].
fn truth_vector(tr: &Truth) -> Vec<f64> {
    let v = &tr.values;
    let mut p = tr.chain.to_vec();
    p.extend(v.encoder_scale);
    p.extend(v.once_per_rev);
    p.push(v.camera_time_offset_s);
    p.extend(v.breathing[0]);
    p.extend(v.breathing[1]);
    p
}

fn estimate_vector(fit: &crate::FullModelFit) -> Vec<f64> {
    let m = &fit.model;
    let mut p = m.chain.to_parameters().to_vec();
    p.extend(m.values.encoder_scale);
    p.extend(m.values.once_per_rev);
    p.push(m.values.camera_time_offset_s);
    p.extend(m.values.breathing[0]);
    p.extend(m.values.breathing[1]);
    p
}

/// Without noise, the fit with every term returns the truth: the first-order time shift is
/// the only approximation (25 ms at up to 1 deg/s, a residual far below the tolerances:
/// 0.01 arcsec on angles, 10 us on the offset, 0.1 ppm on the scales).
#[test]
fn noise_free_frames_give_back_every_term() {
    let tr = truth();
    let obs = frames(&tr, 1, 1500, 5.4, false, true);
    let fit = fit_full_model(&tr.mounts, &obs, &params(all_terms())).unwrap();
    assert_eq!(fit.names, all_terms().names());
    assert_eq!(
        fit.observability.rank,
        fit.names.len(),
        "{}",
        fit.observability.diagnosis
    );
    for ((name, (e, t)), unit) in fit
        .names
        .iter()
        .zip(estimate_vector(&fit).iter().zip(truth_vector(&tr)))
        .zip(&fit.units)
    {
        let tolerance = match unit {
            crate::ParameterUnit::Radian => 0.01 * ARCSEC,
            crate::ParameterUnit::Second => 1e-5,
            crate::ParameterUnit::Ratio => 1e-7,
        };
        assert!((e - t).abs() < tolerance, "{name}: {e:e} vs {t:e}");
    }
    // Every parameter observable: the chain's covariance block is the first 7 x 7 of the
    // whole (of 36 parameters here), and its diagonal the chain's variances.
    let full = fit.covariance.as_ref().expect("every parameter observable");
    let chain = fit.chain_covariance().expect("every parameter observable");
    for i in 0..7 {
        for j in 0..7 {
            assert_eq!(chain[i][j], full[i][j]);
        }
        assert_eq!(chain[i][i].sqrt(), fit.chain_sigmas()[i].unwrap());
    }
    assert!(full.len() > 7 && full[0][0] > 0.0);
}

/// With noise, over independent seeds, every term's error against the truth is within its
/// reported sigma's promise: no error beyond 4.5 sigma, and the RMS of the normalised errors
/// over all parameters and seeds within 0.75 to 1.3 (its standard error is about 0.05 here).
#[test]
fn every_term_is_estimated_with_an_honest_sigma() {
    let tr = truth();
    let truth_p = truth_vector(&tr);
    let mut z2 = Vec::new();
    for seed in 0..10 {
        let obs = frames(&tr, 100 + seed, 1500, 5.4, true, true);
        let fit = fit_full_model(&tr.mounts, &obs, &params(all_terms())).unwrap();
        for ((name, (e, t)), s) in fit
            .names
            .iter()
            .zip(estimate_vector(&fit).iter().zip(&truth_p))
            .zip(&fit.sigmas)
        {
            let s = s.expect("every parameter is estimable");
            let z = (e - t) / s;
            assert!(
                z.abs() < 4.5,
                "seed {seed}, {name}: error {:e}, sigma {s:e}",
                e - t
            );
            z2.push(z * z);
        }
    }
    let rms = (z2.iter().sum::<f64>() / z2.len() as f64).sqrt();
    assert!((0.75..=1.3).contains(&rms), "RMS normalised error {rms}");
}

/// A camera time offset asked of frames that carry no rates cannot be seen: the fit says so
/// (deficient, the offset not estimable and named in the unobservable combinations) and the
/// chain parameters stay estimable.
#[test]
fn a_time_offset_without_motion_is_named_unobservable() {
    let mut tr = truth();
    tr.values = TermValues::default();
    let obs = frames(&tr, 3, 800, 10.0, true, false);
    let terms = ModelTerms {
        camera_time_offset: true,
        ..ModelTerms::default()
    };
    let fit = fit_full_model(&tr.mounts, &obs, &params(terms)).unwrap();
    let o = &fit.observability;
    assert_eq!(o.rank, 7, "{}", o.diagnosis);
    assert!(!o.estimable[7]);
    assert!(o.estimable[..7].iter().all(|&e| e));
    assert!(fit.sigmas[7].is_none());
    assert!(
        o.unobservable
            .iter()
            .any(|u| u.description.contains("camera_time_offset")),
        "{:?}",
        o.unobservable
    );
    assert!(o.diagnosis.contains("optional terms"), "{}", o.diagnosis);
}

/// The model's predictions with the true terms reproduce the noise-free frames: a frame as
/// the camera stamps it within 0.05 arcsec ([`crate::CalibratedModel::predict_stamped`]; the
/// time shift is first order, and this scan's largest second-order term, `0.5 alpha'' dt^2`,
/// is 0.012 arcsec), and the true camera at the stamp
/// ([`crate::CalibratedModel::predict_true`]) against the truth evaluated at that instant
/// within 0.01 arcsec (no shift there).
#[test]
fn predictions_with_the_terms_follow_the_truth() {
    let tr = truth();
    let model = crate::CalibratedModel {
        mounts: tr.mounts,
        chain: ChainErrors::from_parameters(&tr.chain),
        terms: all_terms(),
        values: tr.values,
    };
    let without_terms = crate::CalibratedModel::chain_only(tr.mounts, model.chain);
    let obs = frames(&tr, 5, 400, 13.0, false, true);
    let mut worst = 0.0f64;
    let mut worst_plain = 0.0f64;
    for o in &obs {
        let camera = o.camera.unwrap().attitude;
        let p = model.predict_stamped(&o.tracker, &o.angles, o.time_s, o.motion.as_ref());
        worst = worst.max(p.angle_to(&camera));
        let q = without_terms.predict_at(&o.tracker, &o.angles);
        worst_plain = worst_plain.max(q.angle_to(&camera));
    }
    assert!(
        worst < 0.05 * ARCSEC,
        "stamped prediction {} arcsec",
        worst / ARCSEC
    );
    // The terms are worth far more than that: without them the same frames are off by tens
    // of arcseconds (25 ms at 1 deg/s alone is 90 arcsec).
    assert!(worst_plain > 30.0 * ARCSEC, "{}", worst_plain / ARCSEC);

    // The true camera at a stamp: the frame of a camera without a time offset.
    let mut no_offset = tr;
    no_offset.values.camera_time_offset_s = 0.0;
    let at_stamp = frames(&no_offset, 5, 400, 13.0, false, true);
    for (o, t) in obs.iter().zip(&at_stamp) {
        let p = model.predict_true(&o.tracker, &o.angles, o.time_s, o.motion.as_ref());
        let err = p.angle_to(&t.camera.unwrap().attitude);
        assert!(
            err < 0.01 * ARCSEC,
            "true prediction {} arcsec",
            err / ARCSEC
        );
    }
}
