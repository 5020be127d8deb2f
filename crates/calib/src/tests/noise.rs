//! Noise, by Monte Carlo: the full model is unbiased and its sigmas honest, and only with the
//! tracker's covariance in the weights.

use super::*;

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
}

pub(super) fn monte_carlo(
    runs: u64,
    scenario: &Scenario,
    seed: u64,
    zero_tracker_cov: bool,
) -> MonteCarlo {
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
    pub(super) fn rms(&self, i: usize) -> f64 {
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
