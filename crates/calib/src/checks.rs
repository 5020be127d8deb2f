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
fn the_mean_does_not_remove_the_papers_uniform_gimbal_noise() {
    // Section 3.2: offsets 0.80, 1.05 degrees, gimbal noise 0.1 deg x U(0,1) on each angle,
    // gimbal at zero. The noise has mean 0.05 degree, and the mean estimate keeps it.
    let truth = TruthChain {
        chain: ChainErrors::default(),
        encoder: EncoderOffsets {
            outer: 0.80 * DEG,
            inner: 1.05 * DEG,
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
    let bias_alpha = est.misalignment.d_alpha - 0.80 * DEG;
    let bias_beta = est.misalignment.d_beta - 1.05 * DEG;
    println!(
        "paper 3.2: biases {:.4}, {:.4} deg; standard errors {:.5}, {:.5} deg",
        bias_alpha / DEG,
        bias_beta / DEG,
        est.standard_error_alpha / DEG,
        est.standard_error_beta / DEG
    );
    // The uniform noise's mean, 0.05 degree, within 5 standard errors of the mean
    // (0.1 deg / sqrt(12 * 2000) = 6.5e-4 deg each).
    assert!((bias_alpha - 0.05 * DEG).abs() < 5.0 * est.standard_error_alpha);
    assert!((bias_beta - 0.05 * DEG).abs() < 5.0 * est.standard_error_beta);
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

// ---------------------------------------------------------------- noise, Monte Carlo

/// Full-model errors over `runs` seeded runs of the issue's scenario.
struct MonteCarlo {
    /// Estimate minus folded truth, per run.
    errors: Vec<[f64; 7]>,
    /// Predicted standard deviations, per run.
    sigmas: Vec<[f64; 7]>,
    /// Boresight RMS over the held-out grid, per run, radians.
    boresight: Vec<f64>,
    /// The fits' variance factors.
    variance_factors: Vec<f64>,
}

fn monte_carlo(runs: u64, scenario: &Scenario, seed: u64, zero_tracker_cov: bool) -> MonteCarlo {
    let truth = scenario.truth.fold().to_parameters();
    let mut mc = MonteCarlo {
        errors: Vec::new(),
        sigmas: Vec::new(),
        boresight: Vec::new(),
        variance_factors: Vec::new(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    for run in 0..runs {
        let (mut frames, _) = simulate(scenario, seed + run);
        if zero_tracker_cov {
            for f in &mut frames {
                f.tracker_cov = nalgebra::Matrix3::zeros();
            }
        }
        let fit = fit_full_model(&scenario.mounts, &frames, &FullModelParams::default()).unwrap();
        let p = fit.chain().to_parameters();
        mc.errors
            .push([0, 1, 2, 3, 4, 5, 6].map(|i| p[i] - truth[i]));
        mc.sigmas.push(fit.sigmas.map(|s| s.unwrap()));
        mc.variance_factors.push(fit.variance_factor);
        if run == 0 {
            let c = fit.correlations.unwrap();
            println!(
                "  first run: correlation base_y/mounting_y {:.3}, base_x/mounting_x {:.3}",
                c[1][5], c[0][4]
            );
        }
        mc.boresight
            .push(boresight_rms(&fit.model, &scenario.truth, &mut rng));
    }
    mc
}

impl MonteCarlo {
    fn mean(&self, i: usize) -> f64 {
        self.errors.iter().map(|e| e[i]).sum::<f64>() / self.errors.len() as f64
    }
    fn std(&self, i: usize) -> f64 {
        let m = self.mean(i);
        let n = self.errors.len() as f64;
        (self.errors.iter().map(|e| (e[i] - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    }
    fn rms(&self, i: usize) -> f64 {
        (self.errors.iter().map(|e| e[i] * e[i]).sum::<f64>() / self.errors.len() as f64).sqrt()
    }
    /// RMS predicted sigma (the sigmas vary a little between runs with the poses).
    fn predicted(&self, i: usize) -> f64 {
        (self.sigmas.iter().map(|s| s[i] * s[i]).sum::<f64>() / self.sigmas.len() as f64).sqrt()
    }
    fn mean_variance_factor(&self) -> f64 {
        self.variance_factors.iter().sum::<f64>() / self.variance_factors.len() as f64
    }
    fn boresight_rms(&self) -> f64 {
        (self.boresight.iter().map(|b| b * b).sum::<f64>() / self.boresight.len() as f64).sqrt()
    }
    fn report(&self, label: &str) {
        println!("{label}: {} runs", self.errors.len());
        for (i, name) in ChainErrors::PARAMETER_NAMES.iter().enumerate() {
            println!(
                "  {name:>16}: mean {:+.4} arcsec, empirical std {:.4}, predicted {:.4}, ratio {:.3}",
                self.mean(i) * ARCSEC_PER_RAD,
                self.std(i) * ARCSEC_PER_RAD,
                self.predicted(i) * ARCSEC_PER_RAD,
                self.std(i) / self.predicted(i)
            );
        }
        println!(
            "  boresight RMS over held-out grid: {:.4} arcsec",
            self.boresight_rms() * ARCSEC_PER_RAD
        );
    }
}

fn check_monte_carlo(mc: &MonteCarlo, spread_tolerance: f64) {
    let n = mc.errors.len() as f64;
    for (i, name) in ChainErrors::PARAMETER_NAMES.iter().enumerate() {
        let se = mc.std(i) / n.sqrt();
        // Unbiased: the mean error within 3 standard errors of zero.
        assert!(
            mc.mean(i).abs() < 3.0 * se,
            "{name}: mean {:e} vs 3 SE {:e}",
            mc.mean(i),
            3.0 * se
        );
        // Honest: the empirical spread within the tolerance of the predicted sigma.
        let ratio = mc.std(i) / mc.predicted(i);
        assert!(
            (ratio - 1.0).abs() < spread_tolerance,
            "{name}: empirical/predicted {ratio}"
        );
    }
    // Held-out boresight prediction under 1 arcsec RMS (the issue's target).
    assert!(
        mc.boresight_rms() * ARCSEC_PER_RAD < 1.0,
        "{}",
        mc.boresight_rms() * ARCSEC_PER_RAD
    );
}

#[test]
fn full_model_with_noise_is_unbiased_and_honest_200_runs() {
    // The issue's check; about 1 s at the test profile's opt-level 2, so not marked slow.
    // 200 runs: relative standard error of a sample std is 1/sqrt(398) = 5 %; the issue's
    // 15 % is 3 standard errors.
    let mc = monte_carlo(200, &Scenario::issue(chain_truth()), 20_000, false);
    mc.report("full model, 200 runs");
    check_monte_carlo(&mc, 0.15);
}

#[test]
fn ignoring_the_tracker_covariance_is_too_optimistic() {
    // The same data, but the frames claim a perfect tracker: the weights are then the camera's
    // alone and the predicted sigmas are several times too small.
    let mc = monte_carlo(30, &Scenario::issue(chain_truth()), 30_000, true);
    mc.report("full model, tracker covariance ignored");
    // The formal covariance (before the variance-factor inflation) is too optimistic overall:
    // a mean variance factor of k means sigmas sqrt(k) times too small. Measured: 45.8
    // (sigmas 6.8 times too small).
    let vf = mc.mean_variance_factor();
    println!("mean variance factor with the tracker ignored: {vf:.2}");
    assert!(vf > 4.0, "{vf}");
    // The inflation rescales it, but cannot fix its shape: the weights put the error in the
    // wrong axes. Measured ratios from 0.2 (mounting_z) to 1.5 (nonorthogonality); with the
    // tracker's covariance included all are within 15 % (test above).
    let ratios: Vec<f64> = (0..7).map(|i| mc.std(i) / mc.predicted(i)).collect();
    println!("empirical/predicted with the tracker ignored: {ratios:.2?}");
    assert!(ratios.iter().any(|r| (r - 1.0).abs() > 0.3), "{ratios:?}");
}

// ---------------------------------------------------------------- outliers

/// RMS over runs and parameters of the full model's error, and the paper's and two-angle
/// errors on constant-T data, with and without gross errors.
#[test]
fn robust_estimators_keep_their_accuracy_with_five_percent_gross_errors() {
    let runs = 30;
    let clean = Scenario::issue(chain_truth());
    let dirty = Scenario {
        outliers: 0.05,
        ..clean
    };
    let rms_all = |mc: &MonteCarlo| ((0..7).map(|i| mc.rms(i).powi(2)).sum::<f64>() / 7.0).sqrt();
    let mc_clean = monte_carlo(runs, &clean, 40_000, false);
    let mc_dirty = monte_carlo(runs, &dirty, 40_000, false);
    let (c, d) = (rms_all(&mc_clean), rms_all(&mc_dirty));
    println!(
        "full model RMS parameter error: clean {:.4} arcsec, 5 % gross {:.4} arcsec, ratio {:.3}",
        c * ARCSEC_PER_RAD,
        d * ARCSEC_PER_RAD,
        d / c
    );
    // Same seeds, same good frames: the gross frames are rejected, so the contaminated fit is
    // the clean fit on 5 % fewer frames, about 2.5 % worse. The issue allows 10 %.
    assert!(d / c < 1.10, "{}", d / c);

    // Two-angle and paper estimators on their own (constant T) model.
    // No roll in the truth: the paper's estimator cannot represent one, and its arccos would
    // read a roll as d_alpha (a bias, not an outlier effect).
    let (a, b, r) = (0.75 * DEG, 1.0 * DEG, 0.0);
    let clean_t = Scenario::issue(constant_t_truth(a, b, r));
    let dirty_t = Scenario {
        outliers: 0.05,
        ..clean_t
    };
    let (mut two_c, mut two_d, mut pap_c, mut pap_d) = (0.0, 0.0, 0.0, 0.0);
    for run in 0..runs {
        for (scenario, two, pap) in [
            (&clean_t, &mut two_c, &mut pap_c),
            (&dirty_t, &mut two_d, &mut pap_d),
        ] {
            let (frames, _) = simulate(scenario, 50_000 + run);
            let e =
                two_angle_estimate(&scenario.mounts, &frames, &TwoAngleParams::default()).unwrap();
            *two += (e.d_alpha - a).powi(2) + (e.d_beta - b).powi(2);
            let p = paper_estimate(&scenario.mounts, &frames, &PaperParams::default()).unwrap();
            *pap += (p.misalignment.d_alpha - a).powi(2) + (p.misalignment.d_beta - b).powi(2);
        }
    }
    let n = runs as f64;
    let (two_c, two_d) = ((two_c / (2.0 * n)).sqrt(), (two_d / (2.0 * n)).sqrt());
    let (pap_c, pap_d) = ((pap_c / (2.0 * n)).sqrt(), (pap_d / (2.0 * n)).sqrt());
    println!(
        "two-angle RMS error of d_alpha, d_beta: clean {:.4} arcsec, 5 % gross {:.4} arcsec, ratio {:.3}",
        two_c * ARCSEC_PER_RAD,
        two_d * ARCSEC_PER_RAD,
        two_d / two_c
    );
    println!(
        "paper RMS error of d_alpha, d_beta: clean {:.4} arcsec, 5 % gross {:.4} arcsec, ratio {:.3}",
        pap_c * ARCSEC_PER_RAD,
        pap_d * ARCSEC_PER_RAD,
        pap_d / pap_c
    );
    // As for the full model: within 10 % of the clean accuracy.
    assert!(two_d / two_c < 1.10, "{}", two_d / two_c);
    // The paper's estimator is measured, not excused: its 3 degree filter passes the gross
    // errors below 3 degrees and its 3-sigma filter, judged by a spread the outliers inflate,
    // does not catch them all. Measured: 11.7 times worse (0.35 to 4.1 arcsec); assert at
    // least 3 times, so that the finding stays visible.
    assert!(pap_d / pap_c > 3.0, "{}", pap_d / pap_c);
}

#[test]
fn gross_errors_are_reported_as_rejected() {
    let s = Scenario {
        outliers: 0.05,
        no_solution: 0.1,
        ..Scenario::issue(chain_truth())
    };
    let (frames, gross) = simulate(&s, 77);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let rejected: Vec<usize> = fit
        .down_weighted
        .iter()
        .filter(|d| matches!(d.reason, DownWeightReason::Rejected { .. }))
        .map(|d| d.index)
        .collect();
    // Every gross error (1-5 degrees, i.e. over 100 sigma) is rejected, and nothing else is
    // (a good frame beyond 6 sigma has probability 3e-7).
    assert_eq!(rejected, gross);
    let without = frames.iter().filter(|f| f.camera.is_none()).count();
    assert_eq!(fit.frames_without_camera.len(), without);
    assert!(without > 0);
    assert_eq!(fit.residuals.len(), frames.len() - without);
    assert_eq!(fit.frames_used, frames.len() - without - gross.len());
    let two = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    assert_eq!(two.frames_without_camera, without);
}

// ---------------------------------------------------------------- bad input

#[test]
fn too_few_frames_is_a_typed_error() {
    let s = noise_free(chain_truth(), 2);
    let (frames, _) = simulate(&s, 8);
    assert!(matches!(
        fit_full_model(&s.mounts, &frames, &FullModelParams::default()),
        Err(CalibError::TooFewFrames {
            usable: 2,
            needed: 7,
            ..
        })
    ));
    assert!(matches!(
        two_angle_estimate(&s.mounts, &frames[..2], &TwoAngleParams::default()),
        Err(CalibError::TooFewFrames {
            usable: 2,
            needed: 3,
            ..
        })
    ));
    assert!(matches!(
        paper_estimate(&s.mounts, &frames[..1], &PaperParams::default()),
        Err(CalibError::TooFewFrames {
            usable: 1,
            needed: 2,
            ..
        })
    ));
    // Six frames: fewer than the seven parameters.
    let (six, _) = simulate(&noise_free(chain_truth(), 6), 8);
    assert!(matches!(
        fit_full_model(&s.mounts, &six, &FullModelParams::default()),
        Err(CalibError::TooFewFrames { usable: 6, .. })
    ));
}

#[test]
fn a_fixed_gimbal_gives_rank_three_and_names_the_unobservable_combinations() {
    let s = Scenario {
        outer: (0.0, 0.0),
        inner: (0.0, 0.0),
        ..Scenario::issue(chain_truth())
    };
    let (frames, _) = simulate(&s, 9);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let obs = &fit.observability;
    println!("{obs:#?}");
    assert_eq!(obs.verdict, Verdict::Deficient);
    assert_eq!(obs.rank, 3);
    assert_eq!(obs.unobservable.len(), 4);
    // At gimbal zero the data see b + gamma e_z + m only: no parameter is estimable alone,
    // and nothing confident is returned.
    assert!(fit.sigmas.iter().all(Option::is_none));
    assert!(fit.covariance.is_none() && fit.correlations.is_none());
    // Named: the pivots are base_x, base_y, base_z, nonorthogonality, each traded against the
    // mounting (the coefficients are not exactly 1 because the 0.5-0.8 degree mounting turns
    // the axes a little).
    for (u, lead) in obs
        .unobservable
        .iter()
        .zip(["base_x", "base_y", "base_z", "nonorthogonality"])
    {
        assert!(u.description.starts_with(lead), "{}", u.description);
        assert!(u.description.contains("mounting"), "{}", u.description);
    }
    // Independent check that they are unobservable: moving the parameters along each by
    // 1e-4 rad changes the predicted camera at the pose by second order only (< 1e-7 rad,
    // against 1e-4 for a generic direction).
    let base = fit.chain().to_parameters();
    let tracker = frames[0].tracker;
    let at = |p: &[f64; 7]| {
        ChainErrors::from_parameters(p).camera_attitude(&s.mounts, &tracker, &GimbalAngles::zero())
    };
    for u in &obs.unobservable {
        let norm = u.coefficients.iter().map(|c| c * c).sum::<f64>().sqrt();
        let moved = [0, 1, 2, 3, 4, 5, 6].map(|i| base[i] + 1e-4 * u.coefficients[i] / norm);
        assert!(at(&moved).angle_to(&at(&base)) < 1e-7, "{}", u.description);
    }
    assert!(obs.diagnosis.contains("did not move"), "{}", obs.diagnosis);
    // The fit still reproduces the one pose it saw: residuals at the noise level (the camera's
    // roll sigma is 30 arcsec; 3x that bounds the RMS of any axis).
    assert!(fit.rms_residual_arcsec.iter().all(|r| *r < 90.0));
}

#[test]
fn an_inner_angle_that_never_varies_is_reported() {
    let s = Scenario {
        inner: (0.3, 0.3),
        ..Scenario::issue(chain_truth())
    };
    let (frames, _) = simulate(&s, 10);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let obs = &fit.observability;
    println!("{obs:#?}");
    assert_eq!(obs.verdict, Verdict::Deficient);
    assert!(obs.rank < 7 && !obs.unobservable.is_empty());
    assert!(fit.covariance.is_none());
    assert!(
        obs.diagnosis.contains("inner angle did not vary"),
        "{}",
        obs.diagnosis
    );
    // Every unobservable parameter lacks a sigma.
    for (i, e) in obs.estimable.iter().enumerate() {
        assert_eq!(fit.sigmas[i].is_some(), *e);
    }
}

fn with_bad_tracker(q: nalgebra::Quaternion<f64>) -> Vec<Observation> {
    let (mut frames, _) = simulate(&noise_free(chain_truth(), 20), 11);
    frames[5].tracker =
        Rotation::from_quaternion_unchecked(nalgebra::UnitQuaternion::new_unchecked(q));
    frames
}

fn assert_invalid(frames: &[Observation], field: &str) {
    let mounts = crate::sim::tilted_mounts();
    let results = [
        fit_full_model(&mounts, frames, &FullModelParams::default()).map(|_| ()),
        two_angle_estimate(&mounts, frames, &TwoAngleParams::default()).map(|_| ()),
        paper_estimate(&mounts, frames, &PaperParams::default()).map(|_| ()),
    ];
    for r in results {
        match r {
            Err(CalibError::InvalidObservation {
                index: 5,
                frame_id: 1005,
                field: f,
                ..
            }) => {
                assert_eq!(f, field)
            }
            other => panic!("expected an invalid {field}, got {other:?}"),
        }
    }
}

#[test]
fn nan_and_non_unit_inputs_are_typed_errors() {
    assert_invalid(
        &with_bad_tracker(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0)),
        "tracker",
    );
    assert_invalid(
        &with_bad_tracker(nalgebra::Quaternion::new(1.1, 0.0, 0.0, 0.0)),
        "tracker",
    );

    let (base, _) = simulate(&noise_free(chain_truth(), 20), 11);
    let mut frames = base.clone();
    frames[5].tracker_cov[(1, 1)] = f64::NAN;
    assert_invalid(&frames, "tracker_cov");

    // Positive diagonal, but eigenvalues 3e-10, -1e-10, 1e-10: not a covariance.
    let mut frames = base.clone();
    frames[5].tracker_cov =
        nalgebra::Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0) * 1e-10;
    assert_invalid(&frames, "tracker_cov");

    let mut frames = base.clone();
    frames[5].time_s = f64::INFINITY;
    assert_invalid(&frames, "time_s");

    let mut frames = base.clone();
    if let Some(c) = frames[5].camera.as_mut() {
        c.cov = nalgebra::Matrix3::zeros();
    }
    assert_invalid(&frames, "camera.cov");

    let mut frames = base.clone();
    if let Some(c) = frames[5].camera.as_mut() {
        c.attitude = Rotation::from_quaternion_unchecked(nalgebra::UnitQuaternion::new_unchecked(
            nalgebra::Quaternion::new(0.5, 0.5, 0.5, 0.6),
        ));
    }
    assert_invalid(&frames, "camera.attitude");

    // A NaN angle can only arrive by deserialisation, which bypasses GimbalAngles::new.
    let mut frames = base;
    frames[5].angles = ron::from_str("(outer: NaN, inner: 0.1)").unwrap();
    assert_invalid(&frames, "angles");
}

// ---------------------------------------------------------------- surface

#[test]
fn results_round_trip_through_ron_and_are_send_sync() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<FullModelFit>();
    send_sync::<TwoAngleEstimate>();
    send_sync::<PaperEstimate>();
    send_sync::<Observation>();
    let s = Scenario::issue(chain_truth());
    let (frames, _) = simulate(&Scenario { frames: 50, ..s }, 12);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let text = ron::ser::to_string_pretty(&fit, ron::ser::PrettyConfig::default()).unwrap();
    let back: FullModelFit = ron::from_str(&text).unwrap();
    // RON writes f64 with round-trip precision: the chain is identical.
    assert_eq!(back.model, fit.model);
    assert_eq!(back.sigmas, fit.sigmas);
    let obs_text = ron::to_string(&frames[0]).unwrap();
    let obs_back: Observation = ron::from_str(&obs_text).unwrap();
    assert_eq!(obs_back, frames[0]);
}

// ---------------------------------------------------------------- storage

/// More frames than three chunks, 5 % gross errors and 10 % without a camera, through inputs
/// that spill to files at their first chunk and take their medians by histogram passes: the
/// same estimates, bit for bit, as in memory (the same sums in the same order, the same
/// median elements).
#[test]
fn spilled_inputs_give_the_in_memory_estimates_bit_for_bit() {
    let s = Scenario {
        frames: 3 * crate::store::CHUNK + 1234,
        outliers: 0.05,
        no_solution: 0.1,
        ..Scenario::issue(chain_truth())
    };
    let (frames, gross) = simulate(&s, 2026);
    let dir = tempfile::tempdir().unwrap();
    // 1 byte: the smallest budget, one chunk of records and of median keys.
    let spill = Storage::spill_above(1, Some(dir.path().to_path_buf()));

    let mut full = FullModelInput::new(&s.mounts, &spill);
    let mut two = TwoAngleInput::new(&s.mounts, &spill);
    let mut paper = PaperInput::new(&s.mounts, &spill);
    for o in &frames {
        full.push(o).unwrap();
        two.push(o).unwrap();
        paper.push(o).unwrap();
    }
    assert_eq!(full.len(), frames.len());
    let spilled_full = full
        .fit(&FullModelParams::default(), PerFrame::Keep)
        .unwrap();
    let memory_full = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    assert_eq!(spilled_full, memory_full);
    assert!(memory_full.frames_down_weighted >= gross.len());
    let spilled_two = two
        .estimate(&TwoAngleParams::default(), PerFrame::Keep)
        .unwrap();
    let memory_two = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    assert_eq!(spilled_two, memory_two);
    let spilled_paper = paper
        .estimate(&PaperParams::default(), PerFrame::Keep)
        .unwrap();
    let memory_paper = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    assert_eq!(spilled_paper, memory_paper);
    // Nothing left behind: the spill files have no name.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// Counts only: the same numbers, the lists empty, the counts those of the lists.
#[test]
fn counts_only_give_the_same_numbers_without_the_lists() {
    let s = Scenario {
        frames: 2000,
        outliers: 0.05,
        no_solution: 0.1,
        ..Scenario::issue(chain_truth())
    };
    let (frames, _) = simulate(&s, 7);
    let storage = Storage::memory();
    let (mut full, mut two, mut paper) = (
        FullModelInput::new(&s.mounts, &storage),
        TwoAngleInput::new(&s.mounts, &storage),
        PaperInput::new(&s.mounts, &storage),
    );
    for o in &frames {
        full.push(o).unwrap();
        two.push(o).unwrap();
        paper.push(o).unwrap();
    }
    let kept = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let counted = full
        .fit(&FullModelParams::default(), PerFrame::CountOnly)
        .unwrap();
    assert!(counted.residuals.is_empty() && counted.down_weighted.is_empty());
    assert!(counted.frames_without_camera.is_empty());
    assert_eq!(counted.frames_down_weighted, kept.down_weighted.len());
    assert_eq!(
        kept.frames_total - kept.frames_with_camera,
        kept.frames_without_camera.len()
    );
    assert_eq!(counted.frames_with_camera, kept.residuals.len());
    assert_eq!(
        FullModelFit {
            residuals: kept.residuals.clone(),
            down_weighted: kept.down_weighted.clone(),
            frames_without_camera: kept.frames_without_camera.clone(),
            ..counted
        },
        kept
    );

    let kept = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    let counted = two
        .estimate(&TwoAngleParams::default(), PerFrame::CountOnly)
        .unwrap();
    assert!(counted.down_weighted.is_empty());
    assert_eq!(counted.frames_down_weighted, kept.down_weighted.len());
    assert!(kept.frames_down_weighted > 0);
    assert_eq!(
        TwoAngleEstimate {
            down_weighted: kept.down_weighted.clone(),
            ..counted
        },
        kept
    );

    let kept = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    let counted = paper
        .estimate(&PaperParams::default(), PerFrame::CountOnly)
        .unwrap();
    assert!(counted.per_frame.is_empty());
    assert_eq!(
        kept.per_frame.len(),
        kept.frames_total - kept.frames_without_camera
    );
    assert_eq!(
        PaperEstimate {
            per_frame: kept.per_frame.clone(),
            ..counted
        },
        kept
    );
}

/// An invalid observation pushed into an input is refused with its index, and the input
/// takes the next one as if the bad one had not been given.
#[test]
fn an_input_refuses_an_invalid_observation_and_stays_usable() {
    let s = Scenario::issue(chain_truth());
    let (frames, _) = simulate(&s, 3);
    let mut full = FullModelInput::new(&s.mounts, &Storage::memory());
    let mut bad = frames[0];
    bad.time_s = f64::NAN;
    for o in &frames[..10] {
        full.push(o).unwrap();
    }
    match full.push(&bad) {
        Err(CalibError::InvalidObservation { index, field, .. }) => {
            assert_eq!((index, field), (10, "time_s"));
        }
        other => panic!("expected an invalid observation, got {other:?}"),
    }
    for o in &frames[10..] {
        full.push(o).unwrap();
    }
    let fit = full
        .fit(&FullModelParams::default(), PerFrame::Keep)
        .unwrap();
    let direct = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    assert_eq!(fit, direct);
}

/// `reweight_iterations: 0` means no robust weights at all: every frame at weight 1, gross
/// errors included (and therefore a biased answer), as documented.
#[test]
fn no_reweighting_keeps_every_frame_at_full_weight() {
    let s = Scenario {
        outliers: 0.05,
        ..Scenario::issue(chain_truth())
    };
    let (frames, gross) = simulate(&s, 99);
    assert!(!gross.is_empty());
    let params = FullModelParams {
        reweight_iterations: 0,
        ..FullModelParams::default()
    };
    let fit = fit_full_model(&s.mounts, &frames, &params).unwrap();
    assert_eq!(fit.frames_down_weighted, 0);
    assert!(fit.residuals.iter().all(|r| r.weight == 1.0));
    assert_eq!(fit.frames_used, frames.len());
    // The gross errors pull the unweighted fit: its variance factor is far above 1.
    assert!(fit.variance_factor > 100.0, "{}", fit.variance_factor);
    let two = two_angle_estimate(
        &s.mounts,
        &frames,
        &TwoAngleParams {
            reweight_iterations: 0,
            ..TwoAngleParams::default()
        },
    )
    .unwrap();
    assert_eq!(two.frames_down_weighted, 0);
    assert_eq!(two.frames_used, frames.len());
    assert!(two.variance_factor > 100.0, "{}", two.variance_factor);
}

/// With the gimbal fixed, what the data do determine is named with a sigma, and the sigma is
/// honest: over 60 noise realisations the spread of each observable combination of the
/// estimate matches its reported sigma (ratio within 0.7-1.3: the sample standard deviation
/// of 60 values is itself uncertain by about 9 %).
#[test]
fn a_fixed_gimbal_names_the_observable_combinations_with_honest_sigmas() {
    let s = Scenario {
        outer: (0.0, 0.0),
        inner: (0.0, 0.0),
        ..Scenario::issue(chain_truth())
    };
    let runs = 60;
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); 3];
    let mut sigmas: Vec<Vec<f64>> = vec![Vec::new(); 3];
    let mut first: Option<Vec<[f64; 7]>> = None;
    for run in 0..runs {
        let (frames, _) = simulate(&s, 60_000 + run);
        let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
        let obs = &fit.observability;
        assert_eq!(obs.rank, 3);
        assert_eq!(obs.observable.len(), 3);
        let p = fit.chain().to_parameters();
        let combos: Vec<[f64; 7]> = obs.observable.iter().map(|c| c.coefficients).collect();
        // Nearly the same subspace every run (it depends on the pose, and through the
        // Jacobians a little on the estimate): the same basis to 1e-4, the printed decimals.
        let reference = first.get_or_insert_with(|| combos.clone());
        for (a, b) in combos.iter().zip(reference.iter()) {
            assert!(max_abs_diff(a, b) < 1e-4, "{a:?} vs {b:?}");
        }
        for (k, c) in obs.observable.iter().enumerate() {
            // Orthogonal to every unobservable combination's direction.
            for u in &obs.unobservable {
                let dot: f64 = (0..7).map(|i| c.coefficients[i] * u.coefficients[i]).sum();
                let norms = (0..7)
                    .map(|i| c.coefficients[i].powi(2))
                    .sum::<f64>()
                    .sqrt()
                    * (0..7)
                        .map(|i| u.coefficients[i].powi(2))
                        .sum::<f64>()
                        .sqrt();
                assert!(
                    dot.abs() < 1e-6 * norms,
                    "{} . {}",
                    c.description,
                    u.description
                );
            }
            values[k].push((0..7).map(|i| c.coefficients[i] * p[i]).sum());
            sigmas[k].push(c.sigma);
        }
        if run == 0 {
            println!("{:#?}", obs.observable);
        }
    }
    for k in 0..3 {
        let n = values[k].len() as f64;
        let mean = values[k].iter().sum::<f64>() / n;
        let spread = (values[k].iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let sigma = sigmas[k].iter().sum::<f64>() / n;
        let ratio = spread / sigma;
        println!(
            "observable {k}: spread {:.4} arcsec, sigma {:.4} arcsec, ratio {ratio:.3}",
            spread * ARCSEC_PER_RAD,
            sigma * ARCSEC_PER_RAD
        );
        assert!(
            (0.7..1.3).contains(&ratio),
            "combination {k}: ratio {ratio}"
        );
    }
}
