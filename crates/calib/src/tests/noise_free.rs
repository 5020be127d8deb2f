//! Noise-free frames: each estimator recovers its own model exactly, the paper's flaws show,
//! and a constant `T` cannot follow a physical chain.

use super::*;
use rand::RngExt;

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
    let s = noise_free(constant_t_truth(-0.75 * DEG, -DEG, 0.0), 50);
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
fn the_mean_returns_static_offset_plus_noise_mean_as_the_papers_3_2_inputs_state() {
    // Section 3.2 read as written: inputs 0.80, 1.05 degrees "(mean)", gimbal noise
    // 0.1 deg x U(0,1) on each angle (mean 0.05 degree), gimbal at zero. So static offsets of
    // 0.75, 1.00 degrees, and the mean estimate returns static + noise mean = 0.80, 1.05: the
    // paper's figures. The estimator cannot tell the noise's mean from the static offset.
    let truth = TruthChain {
        chain: ChainErrors::default(),
        encoder: EncoderOffsets {
            outer: 0.75 * DEG,
            inner: 1.00 * DEG,
        },
    };
    let s = Scenario {
        outer: (0.0, 0.0),
        inner: (0.0, 0.0),
        angle_noise_uniform: 0.1 * DEG,
        ..noise_free(truth, 2000)
    };
    let (frames, _) = simulate(&s, 21);
    let est = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    let (alpha, beta) = (
        est.misalignment.d_alpha / DEG,
        est.misalignment.d_beta / DEG,
    );
    println!(
        "paper 3.2: static 0.75, 1.00 deg; estimates {alpha:.5}, {beta:.5} deg (static + noise \
         mean {:+.5}, {:+.5}); standard errors {:.5}, {:.5} deg",
        alpha - 0.75,
        beta - 1.00,
        est.standard_error_alpha / DEG,
        est.standard_error_beta / DEG
    );
    // The paper's inputs, 0.80 and 1.05, within 5 standard errors of the mean, the standard
    // error computed here from the noise, not taken from the estimator: the mean of 2000
    // U(0, 0.1 deg) draws has 0.1 deg / sqrt(12 * 2000) = 6.45e-4 deg (5 of them: 3.2e-3 deg).
    let standard_error = 0.1 / (12.0 * 2000.0f64).sqrt();
    assert!((alpha - 0.80).abs() < 5.0 * standard_error, "{alpha}");
    assert!((beta - 1.05).abs() < 5.0 * standard_error, "{beta}");
    // The estimator's own standard errors agree with that figure (20 %: the few frames the
    // filters drop and the sample sigma's own 1.6 % uncertainty).
    for reported in [est.standard_error_alpha, est.standard_error_beta] {
        assert!(
            (reported / DEG / standard_error - 1.0).abs() < 0.2,
            "{reported}"
        );
    }
    // And not the static offsets: 0.05 degree is 77 standard errors.
    assert!((alpha - 0.75).abs() > 0.04 && (beta - 1.00).abs() > 0.04);
    // The sample sigma of U(0, 0.1 deg) is 0.1 / sqrt(12) = 0.0289 deg (10 % tolerance for the
    // 2000-sample estimate and the few frames the filters drop).
    assert!(
        (est.sigma_alpha / DEG - 0.0289).abs() < 0.003,
        "{}",
        est.sigma_alpha / DEG
    );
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
    assert!(
        est.down_weighted.is_empty(),
        "{:?} {:?}",
        est.noise,
        est.down_weighted
    );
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
fn full_model_recovers_the_folded_chain_and_a_constant_t_cannot() {
    let truth = chain_truth();
    let s = noise_free(truth, 120);
    let (frames, _) = simulate(&s, 5);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let error = max_abs_diff(&fit.chain().to_parameters(), &truth.fold().to_parameters());
    // Exact data: Gauss-Newton converges to the folded truth within 1e-9 rad (seen ~1e-15).
    assert!(error < 1e-9, "error {error:e} rad, fit {:?}", fit.chain());
    assert_eq!(fit.observability.verdict, Verdict::Full);
    assert!(fit.rms_residual_arcsec.iter().all(|r| *r < 1e-6));
}

/// RMS over the frames of the angle between a model's prediction and the measured camera.
fn prediction_rms_arcsec(model: &CalibratedModel, frames: &[Observation]) -> f64 {
    let sum: f64 = frames
        .iter()
        .map(|o| {
            let r = model
                .predict_at(&o.tracker, &o.angles)
                .angle_to(&o.camera.unwrap().attitude);
            r * r
        })
        .sum();
    (sum / frames.len() as f64).sqrt() * ARCSEC_PER_RAD
}

#[test]
fn a_constant_t_leaves_tens_of_arcseconds_on_chain_data() {
    // A mounting of the paper's form (no roll, so that the paper's T can represent it) plus
    // the chain errors of tens of arcseconds.
    let paper_t = PaperMisalignment {
        d_alpha: 0.75 * DEG,
        d_beta: 1.0 * DEG,
    };
    let truth = TruthChain {
        chain: ChainErrors {
            mounting: paper_t.rotation().rotation_vector(),
            ..chain_truth().chain
        },
        ..chain_truth()
    };
    let s = noise_free(truth, 200);
    let (frames, _) = simulate(&s, 5);
    let paper = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    let two = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    let full = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let (p, t, f) = (
        prediction_rms_arcsec(&paper.model(&s.mounts), &frames),
        prediction_rms_arcsec(&two.model(&s.mounts), &frames),
        prediction_rms_arcsec(&full.model, &frames),
    );
    println!(
        "noise-free chain data, prediction RMS: paper {p:.2}, two-angle {t:.2}, full {f:.2e} arcsec"
    );
    // Measured: paper 30.8, two-angle 31.4 arcsec RMS. A constant T cannot follow encoder
    // offsets, base misalignment and non-orthogonality of 12-40 arcsec once the gimbal moves:
    // tens of arcseconds, bounds 20..100. The full model follows them exactly (< 1e-6 arcsec).
    assert!((20.0..100.0).contains(&p), "{p}");
    assert!((20.0..100.0).contains(&t), "{t}");
    assert!(f < 1e-6, "{f}");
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
        // Every iteration a new pose over the scenario's range and beyond it (the chain
        // model holds at every angle): with the gimbal fixed, the tracker attitude cancels
        // out and the 20 checks would be one.
        let (alpha, beta) = (rng.random_range(-2.5..2.5), rng.random_range(-1.2..1.2));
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
