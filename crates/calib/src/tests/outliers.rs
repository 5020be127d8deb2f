//! Gross errors: the robust estimators keep their accuracy and report what they rejected.

use super::noise::{MonteCarlo, monte_carlo};
use super::*;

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
    let mc_clean = monte_carlo(runs, &clean, 40_000, false, NoiseModel::Components);
    let mc_dirty = monte_carlo(runs, &dirty, 40_000, false, NoiseModel::Components);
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

#[test]
fn the_full_fits_figures_are_those_of_its_residuals() {
    // Oracle: each frame's residual recomputed from the fitted model's own prediction,
    // `log(A4 A4_pred^-1)` in camera components (to 1e-6 arcsec: two routes through the
    // chain, rounding at 1e-15 rad), and the fit's summary recomputed from its per-frame
    // list: frames used (weight above 0), down-weighted (below 1) and which, the variance
    // factor `sum(w d^2) / (3 used - rank)` and the RMS residual per axis over the used
    // frames (to 1e-12 relative); and the covariance's own figures. 10 % of the frames carry errors of 3 to 40 arcsec, so that
    // some are Huber-weighted and some rejected.
    let s = Scenario {
        outliers: 0.1,
        outlier_angle: (3.0 * ARCSEC, 40.0 * ARCSEC),
        no_solution: 0.05,
        ..Scenario::issue(chain_truth())
    };
    let (frames, _) = simulate(&s, 78);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let with_camera: Vec<usize> = (0..frames.len())
        .filter(|&i| frames[i].camera.is_some())
        .collect();
    assert_eq!(
        fit.residuals.iter().map(|r| r.index).collect::<Vec<_>>(),
        with_camera
    );
    let (mut chi2, mut used, mut sum_sq) = (0.0, 0usize, [0.0; 3]);
    let mut down = Vec::new();
    for r in &fit.residuals {
        let f = &frames[r.index];
        assert_eq!(r.frame_id, f.frame_id);
        assert_eq!(r.time_s, f.time_s);
        let predicted = fit.model.predict_at(&f.tracker, &f.angles);
        let camera = f.camera.as_ref().unwrap().attitude;
        let want =
            (camera.quaternion() * predicted.quaternion().inverse()).scaled_axis() * ARCSEC_PER_RAD;
        for k in 0..3 {
            assert!(
                (r.residual_arcsec[k] - want[k]).abs() < 1e-6,
                "frame {}: {:?} against {want}",
                r.index,
                r.residual_arcsec
            );
        }
        if r.weight > 0.0 {
            used += 1;
            chi2 += r.weight * r.mahalanobis * r.mahalanobis;
            for (sum, x) in sum_sq.iter_mut().zip(r.residual_arcsec) {
                *sum += x * x;
            }
        }
        if r.weight < 1.0 {
            down.push(r.index);
        }
    }
    let huber = fit
        .residuals
        .iter()
        .filter(|r| r.weight > 0.0 && r.weight < 1.0)
        .count();
    assert!(
        huber >= 5 && used + 5 < fit.residuals.len(),
        "{huber} Huber, {used} used"
    );
    assert_eq!(fit.frames_used, used);
    // The noise components settled, in a few rounds.
    assert!(
        fit.noise.converged && fit.noise.iterations < 10,
        "{:?}",
        fit.noise
    );
    assert_eq!(fit.frames_down_weighted, down.len());
    assert_reasons(&fit);
    assert_eq!(
        fit.down_weighted
            .iter()
            .map(|d| d.index)
            .collect::<Vec<_>>(),
        down
    );
    let dof = (3 * used - fit.observability.rank) as f64;
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-12;
    assert!(
        close(fit.variance_factor, chi2 / dof),
        "{} {}",
        fit.variance_factor,
        chi2 / dof
    );
    // The covariance's figures: sigmas, correlations, the singular values relative to the
    // largest and the condition number, each from its definition (1e-12).
    let cov = fit.covariance.as_ref().unwrap();
    let corr = fit.correlations.as_ref().unwrap();
    let n = cov.len();
    for i in 0..n {
        assert!(close(fit.sigmas[i].unwrap(), cov[i][i].sqrt()));
        for j in 0..n {
            let want = cov[i][j] / (cov[i][i] * cov[j][j]).sqrt();
            assert!((corr[i][j] - want).abs() < 1e-12, "({i}, {j})");
        }
    }
    assert!(corr[1][5].abs() > 0.1, "{corr:?}");
    let o = &fit.observability;
    let sv = &o.singular_values;
    assert_eq!(o.rank, n);
    for (r, s) in o.relative_singular_values.iter().zip(sv) {
        assert!((r - s / sv[0]).abs() < 1e-15);
    }
    assert!(close(o.condition_number, sv[0] / sv[n - 1]) && o.condition_number > 10.0);
    for (got, sum) in fit.rms_residual_arcsec.iter().zip(sum_sq) {
        let rms = (sum / used as f64).sqrt();
        assert!(close(*got, rms), "{:?} {rms}", fit.rms_residual_arcsec);
    }
}

#[test]
fn a_fit_started_far_off_ends_where_one_started_at_zero_does() {
    // Oracle: the fit from the default start (zero errors). Started with the chain 25 to 40
    // degrees off, the same solution to 1e-9 rad and the same frames used. (Even from there
    // every full Gauss-Newton step lowers the cost: the step halving is not needed.)
    let s = Scenario::issue(chain_truth());
    let (frames, _) = simulate(&s, 79);
    let near = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let far = FullModelParams {
        initial: ChainErrors {
            base: Vector3::new(25.0, -30.0, 35.0) * DEG,
            nonorthogonality: 30.0 * DEG,
            mounting: Vector3::new(-40.0, 25.0, 30.0) * DEG,
        },
        ..FullModelParams::default()
    };
    let fit = fit_full_model(&s.mounts, &frames, &far).unwrap();
    let (a, b) = (near.chain().to_parameters(), fit.chain().to_parameters());
    for i in 0..7 {
        assert!(
            (a[i] - b[i]).abs() < 1e-9,
            "parameter {i}: {} against {}",
            b[i],
            a[i]
        );
    }
    assert_eq!(fit.frames_used, near.frames_used);
}

/// Each down-weighted frame's reason: its Mahalanobis distance over the robust scale (1e-12),
/// its weight, the rejection threshold.
fn assert_reasons(fit: &FullModelFit) {
    assert!(!fit.down_weighted.is_empty());
    for d in &fit.down_weighted {
        let r = fit.residuals.iter().find(|r| r.index == d.index).unwrap();
        let u = r.mahalanobis / fit.robust_scale;
        let (scaled, rejected) = match d.reason {
            DownWeightReason::Huber {
                scaled_distance,
                weight,
            } => {
                assert_eq!(weight, r.weight);
                (scaled_distance, false)
            }
            DownWeightReason::Rejected {
                scaled_distance,
                threshold,
            } => {
                assert_eq!(threshold, RobustParams::default().reject);
                (scaled_distance, true)
            }
        };
        assert!(
            (scaled / u - 1.0).abs() < 1e-12,
            "frame {}: {scaled} against {u}",
            d.index
        );
        assert_eq!(rejected, r.weight == 0.0);
    }
}

#[test]
fn under_a_robust_scale_above_one_the_reasons_give_the_scaled_distance() {
    // The stated model on frames whose noise is twice what they state: the robust scale is
    // about 2 (the distances' median over the chi-3 median), and each reason reports the
    // distance divided by it.
    let s = Scenario {
        outliers: 0.05,
        ..Scenario::issue(chain_truth())
    };
    let (mut frames, _) = simulate(&s, 80);
    frames.iter_mut().for_each(|f| sim::understate(f, 2.0));
    let params = FullModelParams {
        noise: NoiseModel::Stated,
        ..FullModelParams::default()
    };
    let fit = fit_full_model(&s.mounts, &frames, &params).unwrap();
    assert!(
        (1.7..2.3).contains(&fit.robust_scale),
        "{}",
        fit.robust_scale
    );
    assert_reasons(&fit);
}

#[test]
fn the_sandwich_is_the_brute_force_one_over_huber_weighted_frames() {
    // Oracle: the sandwich built by hand from each used frame's residual
    // r = log(A4 A4_pred^-1), its central-difference Jacobian J (h = 1e-7 rad), stated
    // covariance C and reported weight w: A = sum w J^T C^-1 J, scores g = w J^T C^-1 r,
    // S = A^-1 (sum g g^T) A^-1, and the ratio sqrt(S_kk / A^-1_kk) of each parameter
    // against the fit's `sandwich_ratio` (measured within 7e-10 relative; asserted 1e-7).
    // 10 % of the frames carry 3 to 40 arcsec errors, so that many (29 here) are
    // Huber-weighted (0 < w < 1), where the score's weight matters: w and 1/w part by 1/w^2.
    let s = Scenario {
        frames: 800,
        outliers: 0.1,
        outlier_angle: (3.0 * ARCSEC, 40.0 * ARCSEC),
        ..Scenario::issue(chain_truth())
    };
    let (frames, _) = simulate(&s, 91);
    let params = FullModelParams {
        noise: NoiseModel::Stated,
        ..FullModelParams::default()
    };
    let fit = fit_full_model(&s.mounts, &frames, &params).unwrap();
    let p = fit.chain().to_parameters();
    let at = |p: &[f64; 7], f: &Observation| {
        let mut model = fit.model;
        model.chain = ChainErrors::from_parameters(p);
        model.predict_at(&f.tracker, &f.angles)
    };
    let residual = |p: &[f64; 7], f: &Observation| {
        let camera = f.camera.as_ref().unwrap().attitude;
        (camera.quaternion() * at(p, f).quaternion().inverse()).scaled_axis()
    };
    let (mut a, mut meat) = (
        nalgebra::SMatrix::<f64, 7, 7>::zeros(),
        nalgebra::SMatrix::<f64, 7, 7>::zeros(),
    );
    let mut huber = 0;
    for r in fit.residuals.iter().filter(|r| r.weight > 0.0) {
        let f = &frames[r.index];
        huber += usize::from(r.weight < 1.0);
        let h = 1e-7;
        let j = nalgebra::SMatrix::<f64, 3, 7>::from_fn(|row, k| {
            let (mut up, mut down) = (p, p);
            up[k] += h;
            down[k] -= h;
            (residual(&up, f)[row] - residual(&down, f)[row]) / (2.0 * h)
        });
        let predicted = at(&p, f);
        let res = residual(&p, f);
        let c_inv = sim::stated_camera_covariance(f, &predicted)
            .try_inverse()
            .unwrap();
        a += j.transpose() * c_inv * j * r.weight;
        let g = j.transpose() * c_inv * res * r.weight;
        meat += g * g.transpose();
    }
    assert!(huber >= 20, "{huber} Huber-weighted frames");
    let a_inv = a.try_inverse().unwrap();
    let sandwich = a_inv * meat * a_inv;
    for k in 0..7 {
        let want = (sandwich[(k, k)] / a_inv[(k, k)]).sqrt();
        let got = fit.noise.sandwich_ratio[k].expect("a chain parameter is estimable");
        assert!(
            (got / want - 1.0).abs() < 1e-7,
            "{}: sandwich ratio {got} against {want}",
            fit.names[k]
        );
    }
}
