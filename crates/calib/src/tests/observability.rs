//! Observability: poses that do not determine every parameter give a deficient verdict that
//! names what is and is not determined, with honest sigmas.

use super::*;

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
    let mut first: Option<Vec<Vec<f64>>> = None;
    // The exact observable: the chain's rotation at the pose, the fit's against the truth's
    // (encoder offsets folded in), as a small rotation in the camera frame.
    let pose = GimbalAngles::zero();
    let truth_at_pose = s.truth.base_to_camera(&pose);
    let mut pose_errors: Vec<Vector3<f64>> = Vec::new();
    for run in 0..runs {
        let (frames, _) = simulate(&s, 60_000 + run);
        let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
        let fitted = fit.chain().base_to_camera(&pose);
        pose_errors.push(boresight_frames::log_map(
            &(fitted.quaternion() * truth_at_pose.quaternion().inverse()),
        ));
        let obs = &fit.observability;
        assert_eq!(obs.rank, 3);
        assert_eq!(obs.observable.len(), 3);
        let p = fit.chain().to_parameters();
        let combos: Vec<Vec<f64>> = obs
            .observable
            .iter()
            .map(|c| c.coefficients.clone())
            .collect();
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
    // Unbiased where it is determined: per camera axis, the mean error of the rotation at the
    // pose within 4 standard errors of its mean (spread / sqrt(60)) of zero. The linear
    // combinations above are the pose's linearisation, and their mean drifts with the
    // unobservable directions the fit moves along (1.3 arcsec, 3 standard errors); the
    // rotation itself does not.
    let n = pose_errors.len() as f64;
    for axis in 0..3 {
        let e: Vec<f64> = pose_errors.iter().map(|v| v[axis]).collect();
        let mean = e.iter().sum::<f64>() / n;
        let spread = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        println!(
            "pose axis {axis}: mean error {:.4} arcsec, spread {:.4} arcsec",
            mean * ARCSEC_PER_RAD,
            spread * ARCSEC_PER_RAD
        );
        assert!(
            mean.abs() < 4.0 * spread / n.sqrt(),
            "axis {axis}: mean {} arcsec, spread {} arcsec",
            mean * ARCSEC_PER_RAD,
            spread * ARCSEC_PER_RAD
        );
    }
}

#[test]
fn estimable_parameters_are_those_the_jacobian_sees_apart() {
    // Oracle: the Jacobian of the predicted camera attitude with respect to each parameter,
    // by central differences (h = 1e-6 in the parameters' units: error 1e-12) at 100 of the
    // poses, and its ranks by nalgebra's SVD (singular values above 1e-7 of the largest). A
    // parameter is estimable exactly when dropping its column lowers the rank, and then it
    // has a sigma; the rank is the fit's. The outer angle fixed, the encoders' scales fitted
    // too: some parameters are estimable (the inner scale), most are not.
    // Four noise realisations: an estimable parameter's null-space components are zero to
    // rounding, of either sign.
    for seed in 12..16 {
        estimable_at(seed);
    }
}

fn estimable_at(seed: u64) {
    let s = Scenario {
        outer: (0.4, 0.4),
        ..Scenario::issue(chain_truth())
    };
    let (frames, _) = simulate(&s, seed);
    let params = FullModelParams {
        terms: ModelTerms {
            encoder_scale: true,
            ..ModelTerms::default()
        },
        ..FullModelParams::default()
    };
    let fit = fit_full_model(&s.mounts, &frames, &params).unwrap();
    let obs = &fit.observability;
    let n = fit.names.len();
    assert_eq!(&fit.names[7..], ["outer_scale", "inner_scale"]);
    let at = |p: &[f64], f: &Observation| {
        let mut model = fit.model;
        model.chain = ChainErrors::from_parameters(&std::array::from_fn(|i| p[i]));
        model.values.encoder_scale = [p[7], p[8]];
        model.predict_at(&f.tracker, &f.angles)
    };
    let p: Vec<f64> = fit
        .chain()
        .to_parameters()
        .into_iter()
        .chain(fit.model.values.encoder_scale)
        .collect();
    let poses: Vec<&Observation> = frames.iter().step_by(5).collect();
    let h = 1e-6;
    let jacobian = nalgebra::DMatrix::from_fn(3 * poses.len(), n, |row, k| {
        let f = poses[row / 3];
        let (mut up, mut down) = (p.clone(), p.clone());
        up[k] += h;
        down[k] -= h;
        let w = (at(&up, f).quaternion() * at(&down, f).quaternion().inverse()).scaled_axis();
        w[row % 3] / (2.0 * h)
    });
    let rank = |m: &nalgebra::DMatrix<f64>| {
        let sv = m.singular_values();
        let top = sv.max();
        sv.iter().filter(|&&x| x > 1e-7 * top).count()
    };
    let full = rank(&jacobian);
    assert_eq!(obs.rank, full);
    assert!(full < n, "rank {full}");
    for i in 0..n {
        let estimable = rank(&jacobian.clone().remove_column(i)) < full;
        assert_eq!(obs.estimable[i], estimable, "{}", fit.names[i]);
        assert_eq!(fit.sigmas[i].is_some(), estimable, "{}", fit.names[i]);
    }
    let estimable = obs.estimable.iter().filter(|e| **e).count();
    assert!(estimable > 0 && estimable < n, "{:?}", obs.estimable);
    // An estimable parameter that is an observable combination alone: the combination is
    // counted in the parameter's column scaled to the chain's (a term's column scale is
    // sqrt(mean chain diagonal / its diagonal) of the normal matrix), so its sigma is the
    // parameter's divided by that scale. The normal matrix from the central-difference
    // Jacobian whitened by each pose's stated covariance, C_cam + A C_trk A^T (the fit's
    // weights and noise factors are about 1, and 100 of the poses: measured within 5 %;
    // asserted 10 %, where a scale applied the wrong way is 2.6 times off).
    let mut normal = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (k, f) in poses.iter().enumerate() {
        let c = sim::stated_camera_covariance(f, &at(&p, f));
        let j = jacobian.rows(3 * k, 3);
        normal += j.transpose() * c.try_inverse().unwrap() * j;
    }
    let chain_mean = (0..7).map(|i| normal[(i, i)]).sum::<f64>() / 7.0;
    let alone: Vec<_> = obs
        .observable
        .iter()
        .filter(|c| c.coefficients.iter().filter(|&&x| x != 0.0).count() == 1)
        .collect();
    assert!(!alone.is_empty(), "{:?}", obs.observable);
    for c in alone {
        let i = c.coefficients.iter().position(|&x| x != 0.0).unwrap();
        let scale = if i < 7 {
            1.0
        } else {
            (chain_mean / normal[(i, i)]).sqrt()
        };
        let want = fit.sigmas[i].unwrap() / scale;
        assert!(
            (c.sigma / want - 1.0).abs() < 0.1,
            "{}: {} against {want} (column scale {scale})",
            c.description,
            c.sigma
        );
    }
}
