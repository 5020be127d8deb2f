//! The calibration Monte Carlo: a campaign's calibration rerun over independent seeds, and
//! whether the sigmas it reports describe the scatter it shows.
//!
//! Seed `k` of a campaign with seed `s` runs the scenario with seed [`seed_of`]`(s, k)`
//! (a ChaCha8 stream keyed by `s`, distinct from the frames' streams), all frames in order,
//! into an in-memory [`Summary`] ([`run_seed`]). Each estimator's outcome becomes a
//! [`Draw`]: per parameter its estimate, reported sigma and the reference it should
//! estimate ([`estimand`]). [`statistics`] then gives, per estimator and parameter, the mean
//! error, the scatter, the mean reported sigma and their ratio, 1- and 2-sigma coverage, and
//! per estimator the normalised estimation error squared (NEES, with the full covariance where
//! the summary has one).
//!
//! # The reference
//!
//! An estimator returns what its model can see, which is not always the injected value: the
//! paper's 3.2 gimbal noise `0.1 deg x U(0, 1)` has a mean of 0.05 degree that no average
//! removes, and with a misalignment present the noise also leaks into the roll. With a fixed
//! gimbal the reference is exact: the estimator's own per-frame extraction of
//! `T_i = (true base-to-camera) (nominal base-to-camera)^-1`, averaged over the noise's
//! distribution on a 64 x 64 quadrature grid (sensor noise does not move it). Otherwise the
//! noise's mean is folded in as an encoder offset, to first order ([`Estimand::exact`] is then
//! false unless the gimbal noise is zero).

use std::sync::Arc;

use boresight_calib::{CovarianceMethod, NoiseReport, Storage, angles_from_t};
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::{ChainErrors, EncoderOffsets, PaperMisalignment, TruthChain};
use boresight_frames::{ARCSEC_PER_RAD, Camera, NominalCamera, RAD_PER_DEG, Rotation};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::pipeline::{Campaign, SetupError};
use crate::scenario::{GimbalNoise, GimbalSchedule, Scenario, TruthSpec};
use crate::sky::Sky;
use crate::summary::{Summary, SummaryBuilder};
use crate::truth::InjectedTruth;

/// Keys the seeds' stream apart from the frames' ([`crate::truth::frame_rng`]).
const SEED_KEY: u64 = 0x4d43_5345_4544_5321;

/// The seed of run `k` of a Monte Carlo over a campaign with seed `campaign_seed`.
pub fn seed_of(campaign_seed: u64, k: u64) -> u64 {
    let mut rng = ChaCha8Rng::seed_from_u64(campaign_seed ^ SEED_KEY);
    rng.set_stream(k);
    rng.next_u64()
}

/// The scenario of run `k`: the same, with seed [`seed_of`]`(scenario.seed, k)`.
pub fn scenario_for_run(scenario: &Scenario, k: u64) -> Scenario {
    let mut s = scenario.clone();
    s.seed = seed_of(scenario.seed, k);
    s
}

/// Runs every frame of `scenario` in order on this thread and summarises them in memory.
/// `sky` as for [`Campaign::new`].
pub fn run_seed(scenario: &Scenario, sky: Option<Arc<Sky>>) -> Result<Summary, SetupError> {
    let campaign = Campaign::new(scenario.clone(), sky)?;
    let mut scratch = campaign.scratch()?;
    let mut builder = SummaryBuilder::new(scenario, campaign.mounts(), &Storage::memory());
    for i in 0..scenario.frames.get() {
        builder.push(&campaign.run_frame(i, &mut scratch));
    }
    Ok(builder.finish(scenario))
}

/// What each estimator should return, arcsec (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimand {
    /// The paper's estimator: `(d_alpha, d_beta)`.
    pub paper: Option<[f64; 2]>,
    /// The two-angle estimator: `(d_alpha, d_beta, roll)`.
    pub two_angle: Option<[f64; 3]>,
    /// The full model: the seven identifiable parameters.
    pub full: [f64; 7],
    /// Whether the reference is exact (a fixed gimbal, or no gimbal noise), not first order.
    pub exact: bool,
}

/// Points of the quadrature grid per axis.
const GRID: usize = 64;

/// The gimbal noise's distribution as quadrature nodes `(outer, inner, weight)`, radians.
fn noise_nodes(noise: &GimbalNoise) -> Vec<(f64, f64, f64)> {
    let axis = |lo: f64, hi: f64| -> Vec<(f64, f64)> {
        (0..GRID)
            .map(|i| {
                let x = lo + (hi - lo) * (i as f64 + 0.5) / GRID as f64;
                (x, 1.0 / GRID as f64)
            })
            .collect()
    };
    let gauss = |sigma: f64| -> Vec<(f64, f64)> {
        if sigma == 0.0 {
            return vec![(0.0, 1.0)];
        }
        let nodes = axis(-6.0 * sigma, 6.0 * sigma);
        let w: Vec<f64> = nodes
            .iter()
            .map(|(x, _)| (-0.5 * (x / sigma).powi(2)).exp())
            .collect();
        let total: f64 = w.iter().sum();
        nodes
            .iter()
            .zip(w)
            .map(|((x, _), w)| (*x, w / total))
            .collect()
    };
    let (outer, inner) = match *noise {
        GimbalNoise::None => (vec![(0.0, 1.0)], vec![(0.0, 1.0)]),
        GimbalNoise::Uniform {
            outer_deg,
            inner_deg,
        } => (
            axis(0.0, outer_deg.get() * RAD_PER_DEG),
            axis(0.0, inner_deg.get() * RAD_PER_DEG),
        ),
        GimbalNoise::Symmetric {
            outer_deg,
            inner_deg,
        } => {
            let (a, b) = (outer_deg.get() * RAD_PER_DEG, inner_deg.get() * RAD_PER_DEG);
            (axis(-a, a), axis(-b, b))
        }
        GimbalNoise::Gaussian {
            outer_arcsec,
            inner_arcsec,
        } => (
            gauss(outer_arcsec.get() / ARCSEC_PER_RAD),
            gauss(inner_arcsec.get() / ARCSEC_PER_RAD),
        ),
    };
    let mut nodes = Vec::with_capacity(outer.len() * inner.len());
    for &(a, wa) in &outer {
        for &(b, wb) in &inner {
            nodes.push((a, b, wa * wb));
        }
    }
    nodes
}

/// The reference each estimator should return for `scenario`; `None` for a truth that changes
/// from frame to frame (an offset sweep).
pub fn estimand(scenario: &Scenario) -> Option<Estimand> {
    if matches!(scenario.truth, TruthSpec::PaperSweep { .. }) {
        return None;
    }
    let truth = InjectedTruth::for_frame(&scenario.truth, 0, scenario.frames.get());
    let nodes = noise_nodes(&scenario.gimbal_noise);
    let mean = nodes
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y, w)| (a + w * x, b + w * y));
    let arcsec = |v: f64| v * ARCSEC_PER_RAD;
    let shifted = TruthChain {
        chain: truth.chain.chain,
        encoder: EncoderOffsets {
            outer: truth.chain.encoder.outer + mean.0,
            inner: truth.chain.encoder.inner + mean.1,
        },
    };
    let full = shifted.fold().to_parameters().map(arcsec);
    let no_noise = matches!(scenario.gimbal_noise, GimbalNoise::None);
    match scenario.gimbal {
        GimbalSchedule::Fixed {
            outer_deg,
            inner_deg,
        } => {
            let encoders =
                GimbalAngles::new(outer_deg.get() * RAD_PER_DEG, inner_deg.get() * RAD_PER_DEG)
                    .ok()?;
            let nominal = ChainErrors::default().base_to_camera(&encoders);
            let (mut paper, mut two) = ([0.0; 2], [0.0; 3]);
            for &(da, db, w) in &nodes {
                let actual =
                    GimbalAngles::new(encoders.outer() + da, encoders.inner() + db).ok()?;
                let q = truth.chain.base_to_camera(&actual).quaternion()
                    * nominal.quaternion().inverse();
                let t = Rotation::<NominalCamera, Camera>::from_quaternion_unchecked(q);
                let p = PaperMisalignment::extract_paper(&t);
                paper[0] += w * p.d_alpha;
                paper[1] += w * p.d_beta;
                for (sum, x) in two.iter_mut().zip(angles_from_t(&t)) {
                    *sum += w * x;
                }
            }
            Some(Estimand {
                paper: truth.paper.map(|_| paper.map(arcsec)),
                two_angle: Some(two.map(arcsec)),
                full,
                exact: true,
            })
        }
        _ => {
            let two_angle = truth
                .paper
                .map(|p| [arcsec(p.d_alpha + mean.0), arcsec(p.d_beta + mean.1), 0.0]);
            Some(Estimand {
                paper: two_angle.map(|t| [t[0], t[1]]),
                two_angle,
                full,
                exact: no_noise,
            })
        }
    }
}

/// One estimator's outcome in one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Draw {
    /// The run.
    pub run: u64,
    /// Its seed.
    pub seed: u64,
    /// `paper`, `two-angle` or `full`.
    pub estimator: String,
    /// Parameter names, in order.
    pub names: Vec<String>,
    /// Estimates, arcsec.
    pub estimate_arcsec: Vec<f64>,
    /// Reported 1-sigma, arcsec (`None` where not estimable).
    pub sigma_arcsec: Vec<Option<f64>>,
    /// The reference, arcsec.
    pub reference_arcsec: Vec<f64>,
    /// The reported covariance, arcsec^2, when the summary has it.
    pub covariance_arcsec2: Option<Vec<Vec<f64>>>,
    /// The noise model the estimator found (two-angle and full model).
    #[serde(default)]
    pub noise: Option<NoiseReport>,
}

/// The draws of one run's summary: one per estimator that ran and has a reference.
pub fn draws(run: u64, seed: u64, summary: &Summary, reference: &Estimand) -> Vec<Draw> {
    let mut out = Vec::new();
    let names = |n: &[&str]| n.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
    let deg = |v: f64| v * 3600.0;
    if let (Some(p), Some(r)) = (&summary.paper, reference.paper) {
        out.push(Draw {
            run,
            seed,
            estimator: "paper".into(),
            names: names(&["d_alpha", "d_beta"]),
            estimate_arcsec: vec![deg(p.d_alpha_deg), deg(p.d_beta_deg)],
            sigma_arcsec: vec![
                Some(deg(p.standard_error1_deg)),
                Some(deg(p.standard_error2_deg)),
            ],
            reference_arcsec: r.to_vec(),
            covariance_arcsec2: None,
            noise: None,
        });
    }
    if let (Some(t), Some(r)) = (&summary.two_angle, reference.two_angle) {
        out.push(Draw {
            run,
            seed,
            estimator: "two-angle".into(),
            names: names(&["d_alpha", "d_beta", "roll"]),
            estimate_arcsec: vec![deg(t.d_alpha_deg), deg(t.d_beta_deg), t.roll_arcsec],
            sigma_arcsec: t.sigma_arcsec.iter().map(|&s| Some(s)).collect(),
            reference_arcsec: r.to_vec(),
            covariance_arcsec2: t
                .covariance_arcsec2
                .map(|c| c.iter().map(|row| row.to_vec()).collect()),
            noise: t.noise.clone(),
        });
    }
    if let Some(f) = &summary.full {
        out.push(Draw {
            run,
            seed,
            estimator: "full".into(),
            names: f.names.clone(),
            estimate_arcsec: f.estimate_arcsec.to_vec(),
            sigma_arcsec: f.sigma_arcsec.to_vec(),
            reference_arcsec: reference.full.to_vec(),
            covariance_arcsec2: f
                .covariance_arcsec2
                .map(|c| c.iter().map(|row| row.to_vec()).collect()),
            noise: f.noise.clone(),
        });
    }
    out
}

/// A parameter whose scatter and sigma are both below this, arcsec, is noise-free: its ratio
/// and coverage are not defined.
pub const NOISE_FREE_ARCSEC: f64 = 1e-6;

/// One parameter of one estimator over the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterStats {
    /// The parameter.
    pub name: String,
    /// Runs with an estimate and a sigma.
    pub runs: usize,
    /// Mean of estimate minus reference, arcsec.
    pub mean_error_arcsec: f64,
    /// Its standard error (scatter / sqrt(runs)), arcsec.
    pub mean_error_se_arcsec: f64,
    /// Sample standard deviation of the estimates, arcsec.
    pub scatter_arcsec: f64,
    /// Mean reported sigma, arcsec.
    pub mean_sigma_arcsec: f64,
    /// Mean reported sigma over the scatter (1 when the sigma is honest); `None` when the
    /// parameter is noise-free.
    pub ratio: Option<f64>,
    /// Fraction of runs with `|error| <= sigma` (68.3 % when honest and unbiased).
    pub coverage_1sigma: Option<f64>,
    /// Fraction of runs with `|error| <= 2 sigma` (95.4 %).
    pub coverage_2sigma: Option<f64>,
}

/// One estimator over the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorStats {
    /// `paper`, `two-angle` or `full`.
    pub estimator: String,
    /// Runs.
    pub runs: usize,
    /// Mean NEES divided by the number of parameters in it (1 when honest and unbiased).
    pub nees_per_parameter: Option<f64>,
    /// Whether the NEES used the full covariance (else the sigmas alone).
    pub nees_full_covariance: bool,
    /// Mean gimbal jitter found `(outer, inner)`, arcsec, over the runs that estimated it.
    pub mean_jitter_arcsec: Option<[f64; 2]>,
    /// Mean sensor factors found `(camera, tracker)`.
    pub mean_factors: Option<[f64; 2]>,
    /// Runs whose covariance was the sandwich's (the noise model did not fit).
    pub sandwich_runs: usize,
    /// Per parameter.
    pub parameters: Vec<ParameterStats>,
}

fn nees(d: &Draw) -> Option<(f64, usize, bool)> {
    let idx: Vec<usize> = (0..d.names.len())
        .filter(|&i| d.sigma_arcsec[i].is_some_and(|s| s > NOISE_FREE_ARCSEC))
        .collect();
    if idx.is_empty() {
        return None;
    }
    let e: Vec<f64> = idx
        .iter()
        .map(|&i| d.estimate_arcsec[i] - d.reference_arcsec[i])
        .collect();
    if let Some(c) = &d.covariance_arcsec2 {
        let m = DMatrix::from_fn(idx.len(), idx.len(), |r, s| c[idx[r]][idx[s]]);
        if let Some(ch) = m.cholesky() {
            let v = nalgebra::DVector::from_vec(e);
            let x = ch.solve(&v);
            return Some((v.dot(&x), idx.len(), true));
        }
    }
    let sum: f64 = idx
        .iter()
        .zip(&e)
        .map(|(&i, e)| (e / d.sigma_arcsec[i].unwrap_or(f64::NAN)).powi(2))
        .sum();
    Some((sum, idx.len(), false))
}

/// The statistics of the draws, per estimator (in the order first seen) and parameter.
pub fn statistics(draws: &[Draw]) -> Vec<EstimatorStats> {
    let mut order: Vec<&str> = Vec::new();
    for d in draws {
        if !order.contains(&d.estimator.as_str()) {
            order.push(&d.estimator);
        }
    }
    order
        .into_iter()
        .map(|name| {
            let of: Vec<&Draw> = draws.iter().filter(|d| d.estimator == name).collect();
            let names = of.first().map(|d| d.names.clone()).unwrap_or_default();
            let parameters = names
                .iter()
                .enumerate()
                .map(|(i, pname)| parameter_stats(pname, &of, i))
                .collect();
            let nees_values: Vec<(f64, usize, bool)> = of.iter().filter_map(|d| nees(d)).collect();
            let nees_per_parameter = (!nees_values.is_empty()).then(|| {
                nees_values
                    .iter()
                    .map(|(v, n, _)| v / *n as f64)
                    .sum::<f64>()
                    / nees_values.len() as f64
            });
            let noises: Vec<&NoiseReport> = of.iter().filter_map(|d| d.noise.as_ref()).collect();
            let mean_of = |f: &dyn Fn(&NoiseReport) -> f64| {
                noises.iter().map(|n| f(n)).sum::<f64>() / noises.len() as f64
            };
            let (mean_jitter_arcsec, mean_factors) = if noises.is_empty() {
                (None, None)
            } else {
                (
                    Some([
                        mean_of(&|n| n.components.outer_jitter * ARCSEC_PER_RAD),
                        mean_of(&|n| n.components.inner_jitter * ARCSEC_PER_RAD),
                    ]),
                    Some([
                        mean_of(&|n| n.components.camera_factor),
                        mean_of(&|n| n.components.tracker_factor),
                    ]),
                )
            };
            let sandwich_runs = noises
                .iter()
                .filter(|n| n.method == CovarianceMethod::Sandwich)
                .count();
            EstimatorStats {
                estimator: name.to_owned(),
                runs: of.len(),
                mean_jitter_arcsec,
                mean_factors,
                sandwich_runs,
                nees_per_parameter,
                nees_full_covariance: nees_values.iter().all(|v| v.2) && !nees_values.is_empty(),
                parameters,
            }
        })
        .collect()
}

fn parameter_stats(name: &str, draws: &[&Draw], i: usize) -> ParameterStats {
    let pairs: Vec<(f64, f64, f64)> = draws
        .iter()
        .filter_map(|d| {
            let s = d.sigma_arcsec.get(i).copied().flatten()?;
            Some((d.estimate_arcsec[i], d.reference_arcsec[i], s))
        })
        .collect();
    let n = pairs.len();
    let nf = n.max(1) as f64;
    let mean_est = pairs.iter().map(|p| p.0).sum::<f64>() / nf;
    let mean_error = pairs.iter().map(|p| p.0 - p.1).sum::<f64>() / nf;
    let scatter = if n > 1 {
        (pairs.iter().map(|p| (p.0 - mean_est).powi(2)).sum::<f64>() / (nf - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    let mean_sigma = pairs.iter().map(|p| p.2).sum::<f64>() / nf;
    let noise_free = scatter < NOISE_FREE_ARCSEC && mean_sigma < NOISE_FREE_ARCSEC * 1e3;
    let covered = |k: f64| {
        (!noise_free && n > 0).then(|| {
            pairs
                .iter()
                .filter(|p| (p.0 - p.1).abs() <= k * p.2)
                .count() as f64
                / nf
        })
    };
    ParameterStats {
        name: name.to_owned(),
        runs: n,
        mean_error_arcsec: mean_error,
        mean_error_se_arcsec: scatter / nf.sqrt(),
        scatter_arcsec: scatter,
        mean_sigma_arcsec: mean_sigma,
        ratio: (!noise_free && scatter > 0.0).then(|| mean_sigma / scatter),
        coverage_1sigma: covered(1.0),
        coverage_2sigma: covered(2.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    fn scenario(text: &str) -> Scenario {
        Scenario::parse(text, "t.ron").unwrap()
    }

    #[test]
    fn seeds_are_distinct_and_reproducible() {
        let a: Vec<u64> = (0..100).map(|k| seed_of(32, k)).collect();
        let b: Vec<u64> = (0..100).map(|k| seed_of(32, k)).collect();
        assert_eq!(a, b);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), 100);
        assert_ne!(seed_of(33, 0), seed_of(32, 0));
    }

    /// The reference of a fixed gimbal with uniform noise: to first order the injected angles
    /// plus the noise's mean (0.05 degree = 180 arcsec), the roll `-mean(db) sin(d_alpha)`
    /// (the noise turns about an axis the misalignment has tilted); checked against a
    /// brute-force Monte Carlo of the exact per-frame extraction.
    #[test]
    fn the_reference_of_uniform_noise_matches_brute_force() {
        let s = scenario(
            r#"(name: "t", frames: 100, seed: 1, attitude: SkyScan(roll_deg: 0.0),
               gimbal: Fixed(outer_deg: 0.0, inner_deg: 0.0),
               gimbal_noise: Uniform(outer_deg: 0.1, inner_deg: 0.1),
               truth: Paper(d_alpha_deg: 0.75, d_beta_deg: 1.0),
               camera_attitude: Known(noise_arcsec: (0.0, 0.0, 0.0)))"#,
        );
        let e = estimand(&s).unwrap();
        assert!(e.exact);
        let two = e.two_angle.unwrap();
        assert!((two[0] - (0.75 + 0.05) * 3600.0).abs() < 1.0, "{two:?}");
        assert!((two[1] - (1.0 + 0.05) * 3600.0).abs() < 1.0, "{two:?}");
        let roll_first_order = -0.05 * 3600.0 * (0.75 * RAD_PER_DEG).sin();
        assert!((two[2] - roll_first_order).abs() < 0.1, "{two:?}");
        // Brute force: 200,000 uniform draws of the exact extraction.
        let truth = InjectedTruth::for_frame(&s.truth, 0, 1);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let nominal = ChainErrors::default().base_to_camera(&GimbalAngles::zero());
        let mut sum = [0.0; 3];
        let n = 200_000;
        for _ in 0..n {
            let (da, db): (f64, f64) = (rng.random(), rng.random());
            let a = GimbalAngles::new(0.1 * RAD_PER_DEG * da, 0.1 * RAD_PER_DEG * db).unwrap();
            let q = truth.chain.base_to_camera(&a).quaternion() * nominal.quaternion().inverse();
            let t = Rotation::<NominalCamera, Camera>::from_quaternion_unchecked(q);
            for (s, x) in sum.iter_mut().zip(angles_from_t(&t)) {
                *s += x * ARCSEC_PER_RAD / n as f64;
            }
        }
        // The sample mean's standard error: 104 arcsec / sqrt(2e5) = 0.23 arcsec on the
        // angles, 1.4 / 450 = 0.003 on the roll.
        assert!((sum[0] - two[0]).abs() < 1.0, "{sum:?} vs {two:?}");
        assert!((sum[1] - two[1]).abs() < 1.0, "{sum:?} vs {two:?}");
        assert!((sum[2] - two[2]).abs() < 0.02, "{sum:?} vs {two:?}");
    }

    fn draw(e: f64, s: f64) -> Draw {
        Draw {
            run: 0,
            seed: 0,
            estimator: "x".into(),
            names: vec!["a".into()],
            estimate_arcsec: vec![e],
            sigma_arcsec: vec![Some(s)],
            reference_arcsec: vec![0.0],
            covariance_arcsec2: None,
            noise: None,
        }
    }

    /// Statistics of Gaussian errors with a known sigma: ratio, coverage and NEES near their
    /// honest values; a sigma half the truth shows as a ratio of 0.5 and a NEES of 4.
    #[test]
    fn statistics_of_known_gaussian_draws() {
        use rand_distr::{Distribution, Normal};
        let normal = Normal::new(0.0, 2.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let errors: Vec<f64> = (0..4000).map(|_| normal.sample(&mut rng)).collect();
        let honest: Vec<Draw> = errors.iter().map(|&e| draw(e, 2.0)).collect();
        let s = &statistics(&honest)[0];
        let p = &s.parameters[0];
        // 4000 runs: the ratio within 3 % (about 3 standard errors), coverage within 2.5 %.
        assert!((p.ratio.unwrap() - 1.0).abs() < 0.03, "{p:?}");
        assert!((p.coverage_1sigma.unwrap() - 0.6827).abs() < 0.025, "{p:?}");
        assert!((p.coverage_2sigma.unwrap() - 0.9545).abs() < 0.012, "{p:?}");
        assert!((s.nees_per_parameter.unwrap() - 1.0).abs() < 0.07, "{s:?}");
        let optimistic: Vec<Draw> = errors.iter().map(|&e| draw(e, 1.0)).collect();
        let s = &statistics(&optimistic)[0];
        assert!((s.parameters[0].ratio.unwrap() - 0.5).abs() < 0.02);
        assert!((s.nees_per_parameter.unwrap() - 4.0).abs() < 0.3);
    }

    /// A noise-free parameter has no ratio or coverage (not a perfect one).
    #[test]
    fn a_noise_free_parameter_has_no_ratio() {
        let draws: Vec<Draw> = (0..10).map(|_| draw(1e-9, 1e-6)).collect();
        let p = &statistics(&draws)[0].parameters[0];
        assert_eq!(p.ratio, None);
        assert_eq!(p.coverage_1sigma, None);
    }
}
