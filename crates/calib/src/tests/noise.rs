//! Noise, by Monte Carlo: the full model is unbiased and its sigmas honest, and only with the
//! tracker's covariance in the weights.

use super::*;
use rand::RngExt;

/// Full-model errors over `runs` seeded runs of the issue's scenario.
pub(super) struct MonteCarlo {
    /// Estimate minus folded truth, per run.
    errors: Vec<[f64; 7]>,
    /// Predicted standard deviations, per run.
    sigmas: Vec<[f64; 7]>,
    /// Boresight RMS over the held-out grid, per run, radians.
    boresight: Vec<f64>,
    /// The fits' variance factors.
    variance_factors: Vec<f64>,
    /// The fits' noise reports.
    noise: Vec<crate::NoiseReport>,
}

pub(super) fn monte_carlo(
    runs: u64,
    scenario: &Scenario,
    seed: u64,
    zero_tracker_cov: bool,
    noise: NoiseModel,
) -> MonteCarlo {
    monte_carlo_stating(runs, scenario, seed, noise, &|f| {
        if zero_tracker_cov {
            f.tracker_cov = nalgebra::Matrix3::zeros();
        }
    })
}

/// [`monte_carlo`] with each frame's stated covariances changed by `state` before the fit.
fn monte_carlo_stating(
    runs: u64,
    scenario: &Scenario,
    seed: u64,
    noise: NoiseModel,
    state: &dyn Fn(&mut Observation),
) -> MonteCarlo {
    let truth = scenario.truth.fold().to_parameters();
    let mut mc = MonteCarlo {
        errors: Vec::new(),
        sigmas: Vec::new(),
        boresight: Vec::new(),
        variance_factors: Vec::new(),
        noise: Vec::new(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    for run in 0..runs {
        let (mut frames, _) = simulate(scenario, seed + run);
        frames.iter_mut().for_each(state);
        let params = FullModelParams {
            noise,
            ..FullModelParams::default()
        };
        let fit = fit_full_model(&scenario.mounts, &frames, &params).unwrap();
        mc.noise.push(fit.noise.clone());
        let p = fit.chain().to_parameters();
        mc.errors
            .push([0, 1, 2, 3, 4, 5, 6].map(|i| p[i] - truth[i]));
        mc.sigmas.push(fit.chain_sigmas().map(|s| s.unwrap()));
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
    pub(super) fn rms(&self, i: usize) -> f64 {
        (self.errors.iter().map(|e| e[i] * e[i]).sum::<f64>() / self.errors.len() as f64).sqrt()
    }
    /// RMS predicted sigma (the sigmas vary a little between runs with the poses).
    fn predicted(&self, i: usize) -> f64 {
        (self.sigmas.iter().map(|s| s[i] * s[i]).sum::<f64>() / self.sigmas.len() as f64).sqrt()
    }
    /// Empirical spread over predicted sigma, per parameter.
    fn ratios(&self) -> Vec<f64> {
        (0..7).map(|i| self.std(i) / self.predicted(i)).collect()
    }
    /// Runs whose covariance the sandwich overruled.
    fn sandwich_runs(&self) -> usize {
        self.noise
            .iter()
            .filter(|n| n.method == CovarianceMethod::Sandwich)
            .count()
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

fn check_monte_carlo(mc: &MonteCarlo, spread_tolerance: f64, boresight_arcsec: f64) {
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
    // Held-out boresight prediction RMS under the bound.
    assert!(
        mc.boresight_rms() * ARCSEC_PER_RAD < boresight_arcsec,
        "{}",
        mc.boresight_rms() * ARCSEC_PER_RAD
    );
}

#[test]
fn full_model_with_noise_is_unbiased_and_honest_200_runs() {
    // The issue's check; about 1 s at the test profile's opt-level 2, so not marked slow.
    // 200 runs: relative standard error of a sample std is 1/sqrt(398) = 5 %; the issue's
    // 15 % is 3 standard errors.
    let mc = monte_carlo(
        200,
        &Scenario::issue(chain_truth()),
        20_000,
        false,
        NoiseModel::Components,
    );
    mc.report("full model, 200 runs");
    // Held-out boresight under 1 arcsec RMS (the issue's target).
    check_monte_carlo(&mc, 0.15, 1.0);
    // The sensors state their noise right: factors near 1, no jitter found, the model's
    // covariance kept (the sandwich agrees).
    let mean = |f: fn(&crate::NoiseReport) -> f64| {
        mc.noise.iter().map(f).sum::<f64>() / mc.noise.len() as f64
    };
    let camera = mean(|n| n.components.camera_factor);
    let tracker = mean(|n| n.components.tracker_factor);
    println!("mean factors: camera {camera:.3}, tracker {tracker:.3}");
    assert!((camera - 1.0).abs() < 0.05 && (tracker - 1.0).abs() < 0.05);
    let sandwich = mc.sandwich_runs();
    assert!(
        sandwich <= 10,
        "{sandwich} of 200 runs overruled by the sandwich"
    );
}

#[test]
fn ignoring_the_tracker_covariance_is_too_optimistic() {
    // The same data, but the frames claim a perfect tracker: the weights are then the camera's
    // alone and the predicted sigmas are several times too small.
    let mc = monte_carlo(
        30,
        &Scenario::issue(chain_truth()),
        30_000,
        true,
        NoiseModel::Stated,
    );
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
    let ratios = mc.ratios();
    println!("empirical/predicted with the tracker ignored: {ratios:.2?}");
    assert!(ratios.iter().any(|r| (r - 1.0).abs() > 0.3), "{ratios:?}");
}

#[test]
fn with_the_tracker_ignored_the_noise_components_restore_honest_sigmas() {
    // The same mis-stated data as above, with the default noise model: the camera factor and
    // the jitter components, whose axes span the camera's, take the tracker's error and the
    // sigmas are honest again (the sandwich agrees, so it is not needed). 100 runs: a sample
    // std's relative standard error is 7 %; 0.25 is 3.5 of them.
    let mc = monte_carlo(
        100,
        &Scenario::issue(chain_truth()),
        30_000,
        true,
        NoiseModel::Components,
    );
    mc.report("full model, tracker covariance ignored, variance components");
    let sandwich = mc.sandwich_runs();
    println!("sandwich used in {sandwich} of 100 runs");
    let ratios = mc.ratios();
    println!("empirical/predicted: {ratios:.3?}");
    assert!(ratios.iter().all(|r| (r - 1.0).abs() < 0.25), "{ratios:?}");
}

/// The issue's scenario with Gaussian gimbal jitter that the encoders do not see, outer 20,
/// inner 6 arcsec.
fn jittery() -> Scenario {
    Scenario {
        angle_jitter: (20.0 * ARCSEC, 6.0 * ARCSEC),
        ..Scenario::issue(chain_truth())
    }
}

#[test]
fn gimbal_jitter_is_estimated_per_axis_and_the_sigmas_stay_honest() {
    // 200 runs of 500 frames: the sigmas within 15 % of the scatter (3 standard errors), the
    // jitter found within 4 standard errors of the truth on average.
    let mc = monte_carlo(200, &jittery(), 40_000, false, NoiseModel::Components);
    mc.report("full model, anisotropic gimbal jitter, variance components");
    // The jitter's parameter errors are larger than the sensors': about 1.4 arcsec RMS on
    // the held-out grid.
    check_monte_carlo(&mc, 0.15, 3.0);
    let n = mc.noise.len() as f64;
    for (axis, truth) in [(0, 20.0), (1, 6.0)] {
        let found: Vec<f64> = mc
            .noise
            .iter()
            .map(|r| {
                let c = r.components;
                [c.outer_jitter, c.inner_jitter][axis] * ARCSEC_PER_RAD
            })
            .collect();
        let mean = found.iter().sum::<f64>() / n;
        let sd = (found.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        println!("jitter axis {axis}: found {mean:.3} +- {sd:.3} arcsec (truth {truth})");
        assert!(
            (mean - truth).abs() < 4.0 * sd / n.sqrt() + 0.02 * truth,
            "{mean} vs {truth}"
        );
        // The reported standard error describes the run-to-run scatter (within 30 %).
        let se = mc
            .noise
            .iter()
            .filter_map(|r| r.jitter_standard_error[axis])
            .sum::<f64>()
            / n
            * ARCSEC_PER_RAD;
        assert!(
            (se / sd - 1.0).abs() < 0.3,
            "axis {axis}: se {se} vs scatter {sd}"
        );
    }
}

#[test]
fn under_the_stated_model_noise_above_the_stated_is_inflated_to_honest_sigmas() {
    // Oracle: the Monte Carlo scatter. The issue's frames with every stated covariance a
    // quarter of the truth (camera and tracker noise twice what they claim, in the same
    // shape): the variance factor is about 4, and the stated covariance scaled by it gives
    // sigmas within 25 % of the scatter of 100 runs (a sample std's relative standard error
    // is 7 %), where unscaled they would be half the scatter.
    let mc = monte_carlo_stating(
        100,
        &Scenario::issue(chain_truth()),
        41_000,
        NoiseModel::Stated,
        &|f| sim::understate(f, 2.0),
    );
    mc.report("full model, noise twice the stated, stated model");
    let vf = mc.mean_variance_factor();
    assert!((3.5..4.5).contains(&vf), "mean variance factor {vf}");
    for i in 0..7 {
        let ratio = mc.std(i) / mc.predicted(i);
        assert!(
            (ratio - 1.0).abs() < 0.25,
            "parameter {i}: scatter/sigma {ratio}"
        );
    }
}

#[test]
fn noise_the_components_cannot_model_is_left_to_the_sandwich() {
    // Oracle: the Monte Carlo scatter. The camera's noise is three times its stated sigma on
    // the frames with the outer angle beyond 60 degrees (a third of the frames, with much of
    // the leverage on some parameters), as stated elsewhere: one camera factor cannot
    // describe it. The sandwich check must see it in a good share of the runs (measured: 32
    // of 100, 1,000 frames each; asserted at least 20) and the sigmas reported stay within
    // 25 % of the scatter (measured 0.92 to 1.17; the components alone, 0.91 to 1.19).
    let mc = monte_carlo_stating(
        100,
        &Scenario {
            frames: 1000,
            ..Scenario::issue(chain_truth())
        },
        42_000,
        NoiseModel::Components,
        &|f| {
            if f.angles.outer().abs() > 60.0 * DEG {
                let mut rng = ChaCha8Rng::seed_from_u64(f.tracker.quaternion().w.to_bits());
                if let Some(c) = f.camera.as_mut() {
                    let extra = Vector3::new(1.0, 1.0, 30.0).map(|s| {
                        8.0f64.sqrt()
                            * s
                            * ARCSEC
                            * rng.sample::<f64, _>(rand_distr::StandardNormal)
                    });
                    c.attitude = Rotation::from_quaternion_unchecked(
                        nalgebra::UnitQuaternion::from_scaled_axis(extra) * c.attitude.quaternion(),
                    );
                }
            }
        },
    );
    mc.report("full model, camera noise 3x beyond 60 degrees of outer angle, components model");
    let sandwich = mc.sandwich_runs();
    println!("sandwich used in {sandwich} of 100 runs");
    let ratios = mc.ratios();
    println!("empirical/predicted: {ratios:.3?}");
    assert!(
        sandwich >= 20,
        "{sandwich} of 100 runs overruled by the sandwich"
    );
    assert!(ratios.iter().all(|r| (r - 1.0).abs() < 0.25), "{ratios:?}");
}

#[test]
fn gimbal_jitter_under_the_stated_model_is_dishonest() {
    // The same data with the stated covariances and one variance factor: the anisotropic
    // jitter is spread evenly over the axes and some sigma is more than 15 % off.
    let mc = monte_carlo(200, &jittery(), 40_000, false, NoiseModel::Stated);
    mc.report("full model, anisotropic gimbal jitter, stated covariances");
    let ratios = mc.ratios();
    println!("empirical/predicted under the stated model: {ratios:.3?}");
    assert!(ratios.iter().any(|r| (r - 1.0).abs() > 0.15), "{ratios:?}");
}

#[test]
fn two_angle_covariance_matches_the_monte_carlo_scatter_200_runs() {
    // The two-angle estimator on its own model (a constant T with roll) under the issue's
    // noise: over 200 seeded runs the scatter of (d_alpha, d_beta, roll) matches the
    // covariance the estimator reports (and a calibration file carries). A sample std of 200
    // has a relative standard error of 1/sqrt(398) = 5 %: 15 % is 3 of them; the mean error
    // within 3 standard errors of zero (unbiased).
    let (a, b, r) = (0.6 * DEG, -0.9 * DEG, 0.3 * DEG);
    let s = Scenario {
        frames: 300,
        ..Scenario::issue(constant_t_truth(a, b, r))
    };
    let runs = 200;
    let (mut errors, mut variances) = (Vec::new(), [0.0; 3]);
    for run in 0..runs {
        let (frames, _) = simulate(&s, 90_000 + run);
        let est = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
        errors.push([est.d_alpha - a, est.d_beta - b, est.roll - r]);
        for (k, v) in variances.iter_mut().enumerate() {
            *v += est.covariance[(k, k)] / runs as f64;
        }
    }
    let n = runs as f64;
    for (k, name) in ["d_alpha", "d_beta", "roll"].iter().enumerate() {
        let mean = errors.iter().map(|e| e[k]).sum::<f64>() / n;
        let std = (errors.iter().map(|e| (e[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let predicted = variances[k].sqrt();
        println!(
            "two-angle {name}: mean {:+.4} arcsec, scatter {:.4}, reported sigma {:.4}",
            mean * ARCSEC_PER_RAD,
            std * ARCSEC_PER_RAD,
            predicted * ARCSEC_PER_RAD
        );
        assert!(
            (std / predicted - 1.0).abs() < 0.15,
            "{name}: {std:e} vs {predicted:e}"
        );
        assert!(mean.abs() < 3.0 * std / n.sqrt(), "{name}: mean {mean:e}");
    }
}
