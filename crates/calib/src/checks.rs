//! The issue's checks, on frames simulated from the truth models of the frames crate.

use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::{ChainErrors, EncoderOffsets, PaperMisalignment, TruthChain};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, StarTracker};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::sim::{ARCSEC, DEG, Scenario, random_rotation, simulate};
use crate::*;

/// A realistic truth: encoder offsets, base misalignment and non-orthogonality of tens of
/// arcseconds, a camera mounting of a fraction of a degree.
fn chain_truth() -> TruthChain {
    TruthChain {
        chain: ChainErrors {
            base: Vector3::new(20.0, -30.0, 15.0) * ARCSEC,
            nonorthogonality: 12.0 * ARCSEC,
            mounting: Vector3::new(0.5, -0.3, 0.8) * DEG,
        },
        encoder: EncoderOffsets {
            outer: 40.0 * ARCSEC,
            inner: -25.0 * ARCSEC,
        },
    }
}

/// The paper's constant `T` extended by a roll, as a truth chain (`M = T`).
fn constant_t_truth(d_alpha: f64, d_beta: f64, roll: f64) -> TruthChain {
    TruthChain {
        chain: ChainErrors {
            base: Vector3::zeros(),
            nonorthogonality: 0.0,
            mounting: t_from_angles(d_alpha, d_beta, roll).rotation_vector(),
        },
        encoder: EncoderOffsets::default(),
    }
}

fn noise_free(truth: TruthChain, frames: usize) -> Scenario {
    Scenario {
        noise: false,
        frames,
        ..Scenario::issue(truth)
    }
}

fn max_abs_diff(a: &[f64; 7], b: &[f64; 7]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Angle between the predicted and true boresights (camera +z) over a grid of poses.
fn boresight_rms(model: &CalibratedModel, truth: &TruthChain, rng: &mut ChaCha8Rng) -> f64 {
    let mut sum = 0.0;
    let mut n = 0;
    for outer in (-90..=90).step_by(15) {
        for inner in (-30..=60).step_by(10) {
            let tracker: Rotation<Icrs, StarTracker> = random_rotation(rng);
            let angles = GimbalAngles::new(
                outer as f64 * DEG + 0.37 * DEG,
                inner as f64 * DEG + 0.21 * DEG,
            )
            .unwrap();
            let predicted: Rotation<Icrs, Camera> = model.predict_at(&tracker, &angles);
            let actual = truth.camera_attitude(&model.mounts, &tracker, &angles);
            let z = Vector3::z();
            let a = predicted.quaternion().inverse() * z;
            let b = actual.quaternion().inverse() * z;
            let angle = a.cross(&b).norm().atan2(a.dot(&b));
            sum += angle * angle;
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

// ---------------------------------------------------------------- noise-free

#[test]
fn paper_estimator_recovers_its_own_model_with_the_gimbal_scanning() {
    // Section 3.1.1: satellite attitude fixed, gimbal scanning, T = (pi/240, pi/180).
    let (a, b) = (std::f64::consts::PI / 240.0, std::f64::consts::PI / 180.0);
    let s = Scenario {
        scan_sky: false,
        ..noise_free(constant_t_truth(a, b, 0.0), 300)
    };
    let (frames, _) = simulate(&s, 1);
    let est = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    // Exact data, f64 chain products and arccos at 0.75 deg (cond. 1/sin(a) = 76): 1e-9 rad.
    assert!(
        (est.misalignment.d_alpha - a).abs() < 1e-9,
        "{:?}",
        est.misalignment
    );
    assert!(
        (est.misalignment.d_beta - b).abs() < 1e-9,
        "{:?}",
        est.misalignment
    );
    let k = est.figures_of_merit(&PaperMisalignment {
        d_alpha: a,
        d_beta: b,
    });
    // The paper's result: K1 = K2 = 0, sigma = 0 (to the same 1e-9 rad).
    assert!(
        k.k1.unwrap() < 1e-9 / a && k.k2.unwrap() < 1e-9 / b,
        "{k:?}"
    );
    assert!(k.sigma1 < 1e-9 && k.sigma2 < 1e-9, "{k:?}");
    assert_eq!(est.kept, 300);
}

#[test]
fn paper_estimator_recovers_the_paper_t_at_gimbal_zero_from_encoder_offsets() {
    // Section 3.1.2: gimbal at zero, satellite scanning; the error is an encoder offset,
    // which at gimbal zero is exactly the paper's T.
    let (a, b) = (std::f64::consts::PI / 270.0, std::f64::consts::PI / 540.0);
    let truth = TruthChain {
        chain: ChainErrors::default(),
        encoder: EncoderOffsets { outer: a, inner: b },
    };
    let s = Scenario {
        outer: (0.0, 0.0),
        inner: (0.0, 0.0),
        ..noise_free(truth, 200)
    };
    let (frames, _) = simulate(&s, 2);
    let est = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    // As above: 1e-9 rad.
    assert!((est.misalignment.d_alpha - a).abs() < 1e-9);
    assert!((est.misalignment.d_beta - b).abs() < 1e-9);
}

#[test]
fn paper_estimator_loses_the_sign_of_d_alpha() {
    // A documented flaw, kept: arccos returns |d_alpha|.
    let s = noise_free(constant_t_truth(-0.75 * DEG, -1.0 * DEG, 0.0), 50);
    let (frames, _) = simulate(&s, 3);
    let est = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    // 1e-9 rad as above; the sign of d_alpha is gone, that of d_beta (arcsin) kept.
    assert!((est.misalignment.d_alpha - 0.75 * DEG).abs() < 1e-9);
    assert!((est.misalignment.d_beta + 1.0 * DEG).abs() < 1e-9);
    // The two-angle estimator keeps both signs (1e-9 rad).
    let two = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    assert!((two.d_alpha + 0.75 * DEG).abs() < 1e-9);
}

#[test]
fn two_angle_estimator_recovers_its_own_model_with_roll() {
    let (a, b, r) = (-0.6 * DEG, 1.3 * DEG, 0.4 * DEG);
    let s = noise_free(constant_t_truth(a, b, r), 100);
    let (frames, _) = simulate(&s, 4);
    let est = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    // Exact angle extraction from exact data: 1e-9 rad (seen ~1e-15).
    assert!((est.d_alpha - a).abs() < 1e-9, "{est:?}");
    assert!((est.d_beta - b).abs() < 1e-9);
    assert!((est.roll - r).abs() < 1e-9);
    assert!(est.down_weighted.is_empty());
}

#[test]
fn angle_extraction_round_trips() {
    for (a, b, r) in [
        (0.1, -0.2, 0.3),
        (-1.2, 0.5, -2.9),
        (0.0, 0.0, 0.0),
        (1e-7, -3e-7, 2e-7),
    ] {
        let back = angles_from_t(&t_from_angles(a, b, r));
        // atan2 of exact products: 1e-14 rad.
        assert!(
            (back[0] - a).abs() < 1e-14
                && (back[1] - b).abs() < 1e-14
                && (back[2] - r).abs() < 1e-14
        );
    }
}

#[test]
fn full_model_recovers_the_folded_chain_and_the_paper_t_cannot() {
    let truth = chain_truth();
    let s = noise_free(truth, 120);
    let (frames, _) = simulate(&s, 5);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let error = max_abs_diff(&fit.chain().to_parameters(), &truth.fold().to_parameters());
    // Exact data: Gauss-Newton converges to the folded truth within 1e-9 rad (seen ~1e-15).
    assert!(error < 1e-9, "error {error:e} rad, fit {:?}", fit.chain());
    assert_eq!(fit.observability.verdict, Verdict::Full);
    assert!(fit.rms_residual_arcsec.iter().all(|r| *r < 1e-6));

    // The paper's constant T on the same data: its model cannot follow the encoder offsets
    // and base misalignment as the gimbal moves.
    let paper = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    let model = paper.model(&s.mounts);
    let mut sum = 0.0;
    for o in &frames {
        let predicted = model.predict_at(&o.tracker, &o.angles);
        let r = predicted.angle_to(&o.camera.unwrap().attitude) * ARCSEC_PER_RAD;
        sum += r * r;
    }
    let rms = (sum / frames.len() as f64).sqrt();
    println!("paper constant-T residual on chain data: {rms:.1} arcsec RMS");
    // Measured 54 arcsec RMS: tens of arcseconds, as expected from errors of 12-40 arcsec
    // seen through a gimbal that turns by up to 90 degrees. Bounds 20..100.
    assert!((20.0..100.0).contains(&rms), "{rms}");
}

#[test]
fn full_model_predicts_the_camera_attitude() {
    let truth = chain_truth();
    let s = noise_free(truth, 60);
    let (frames, _) = simulate(&s, 6);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(60);
    for _ in 0..20 {
        let tracker = random_rotation(&mut rng);
        let (alpha, beta) = (1.1, -0.4);
        let predicted = fit.model.predict(&tracker, alpha, beta).unwrap();
        let actual = truth.camera_attitude(
            &s.mounts,
            &tracker,
            &GimbalAngles::new(alpha, beta).unwrap(),
        );
        // Parameters within 1e-9 rad: the prediction within a few 1e-9 rad.
        assert!(predicted.angle_to(&actual) < 1e-8);
    }
    assert!(matches!(
        fit.model.predict(&random_rotation(&mut rng), f64::NAN, 0.0),
        Err(CalibError::NotFinite { .. })
    ));
}
