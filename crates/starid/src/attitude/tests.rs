//! Tests of QUEST against the q-method, simulated truth and a Monte Carlo covariance.

mod oracle;

use super::*;
use boresight_frames::Rotation;
use nalgebra::Vector4;
use oracle::{normalised_k_eigenvalues, q_method_oracle, svd_attitude};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::f64::consts::PI;

const ARCSEC: f64 = boresight_frames::RAD_PER_ARCSEC;
/// Radius of a 5 degree field, radians.
const NARROW_RADIUS: f64 = 2.5 * PI / 180.0;
/// Radius of a wide field (stars over a large part of the sky), radians.
const WIDE_RADIUS: f64 = 60.0 * PI / 180.0;

fn random_rotation(rng: &mut ChaCha8Rng) -> Rotation<Icrs, Camera> {
    Rotation::uniform(rng)
}

fn random_axis(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
    .normalize()
}

/// A direction uniformly distributed in the cone of `radius` about the camera's +z.
fn in_field(rng: &mut ChaCha8Rng, radius: f64) -> UnitVector<Camera> {
    // Uniform in solid angle: cos(rho) uniform in [cos(radius), 1].
    let cos_rho = 1.0 - rng.random::<f64>() * (1.0 - radius.cos());
    let sin_rho = (1.0 - cos_rho * cos_rho).sqrt();
    let phi = 2.0 * PI * rng.random::<f64>();
    UnitVector::from_unit_unchecked(Vector3::new(
        sin_rho * phi.cos(),
        sin_rho * phi.sin(),
        cos_rho,
    ))
}

/// `b` moved by Gaussian noise of `sigma` (radians) per axis in its tangent plane.
fn perturb(rng: &mut ChaCha8Rng, b: &UnitVector<Camera>, sigma: f64) -> UnitVector<Camera> {
    let v = b.as_vector();
    let helper = if v.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = v.cross(&helper).normalize();
    let e2 = v.cross(&e1);
    let n1: f64 = rng.sample(StandardNormal);
    let n2: f64 = rng.sample(StandardNormal);
    UnitVector::try_from_vector(v + (e1 * n1 + e2 * n2) * sigma).unwrap()
}

/// Observations of stars at `truth_in_camera` (true camera directions), with noise `sigmas`
/// (radians; 0 for none) and the weights of those sigmas (or of `weight_sigma` when noise is 0).
fn observe(
    rng: &mut ChaCha8Rng,
    truth: &Rotation<Icrs, Camera>,
    truth_in_camera: &[UnitVector<Camera>],
    noise: &[f64],
    sigmas: &[f64],
) -> Vec<Observation> {
    truth_in_camera
        .iter()
        .zip(noise.iter().zip(sigmas))
        .map(|(b, (&n, &s))| {
            let reference = truth.inverse().apply(b);
            let observed = if n > 0.0 { perturb(rng, b, n) } else { *b };
            Observation::new(reference, observed, s)
        })
        .collect()
}

/// A random scene: attitude, `n` stars in a field of `radius`, per-star sigma in 1..10 arcsec,
/// noise of that sigma when `noisy`.
fn scene(
    rng: &mut ChaCha8Rng,
    truth: &Rotation<Icrs, Camera>,
    n: usize,
    radius: f64,
    noisy: bool,
) -> Vec<Observation> {
    let stars: Vec<_> = (0..n).map(|_| in_field(rng, radius)).collect();
    let sigmas: Vec<f64> = (0..n)
        .map(|_| (1.0 + 9.0 * rng.random::<f64>()) * ARCSEC)
        .collect();
    let noise: Vec<f64> = if noisy { sigmas.clone() } else { vec![0.0; n] };
    observe(rng, truth, &stars, &noise, &sigmas)
}

/// Both solvers succeed and agree with the independent oracle ([`oracle`]: its own weights,
/// `K`, eigensolver and covariance) within `tolerance` rad, or both refuse the geometry the
/// same way. Returns the QUEST solution when there is one.
#[track_caller]
fn check_agreement(obs: &[Observation], tolerance: f64) -> Option<AttitudeSolution> {
    let by_quest = quest(obs);
    let by_q_method = q_method(obs);
    match (by_quest, by_q_method) {
        (Ok(a), Ok(b)) => {
            let truth = q_method_oracle(obs).expect("accepted geometry, oracle refuses");
            for (name, s) in [("QUEST", &a), ("q-method", &b)] {
                let angle = s.attitude.angle_to(&truth.attitude);
                assert!(
                    angle < tolerance,
                    "{name} and the oracle differ by {angle:e} rad (tolerance {tolerance:e}); \
                     {name} {s:?}, oracle {truth:?}"
                );
                // The covariance summed and inverted here: the same matrix to rounding, which
                // the inverse amplifies by the condition number `cond` (up to ~1e4 for stars
                // spread over a 5 degree field, ~1e6 for two stars 1.4e-3 rad apart): 1e-15
                // cond (4.5 ulp of 1, times cond), at least 1e-10, of its largest element.
                // Measured: 2.6e-10 at cond 2.1e6 (proptest seed 11499903808970829738, n 2),
                // 1.1e-10 at cond 8.8e5, which a flat 1e-10 refused.
                let scale = truth.covariance.abs().max();
                let eigenvalues = truth.covariance.symmetric_eigenvalues();
                let cond = eigenvalues.max() / eigenvalues.min();
                let tolerance = (1e-15 * cond).max(1e-10) * scale;
                assert!(
                    (s.covariance - truth.covariance).abs().max() <= tolerance,
                    "{name} covariance {} vs oracle {}",
                    s.covariance,
                    truth.covariance
                );
                assert!((s.lambda_max - truth.lambda_max).abs() < 1e-12);
            }
            Some(a)
        }
        (Err(AttitudeError::Degenerate { .. }), Err(AttitudeError::Degenerate { .. })) => None,
        (a, b) => panic!("QUEST {a:?} but q-method {b:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Random attitudes, 2 to 30 stars in a 5 degree or a 120 degree field, 1-10 arcsec noise.
    #[test]
    fn quest_matches_q_method(seed in any::<u64>(), n in 2usize..=30, wide in any::<bool>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let truth = random_rotation(&mut rng);
        let radius = if wide { WIDE_RADIUS } else { NARROW_RADIUS };
        let obs = scene(&mut rng, &truth, n, radius, true);
        // Both solvers reach ~1e-16 / gap with gap >= 5e-7 above the default spread threshold,
        // so 1e-9 rad holds everywhere the geometry is accepted.
        if let Some(solution) = check_agreement(&obs, 1e-9) {
            prop_assert!(solution.rotated_about.is_none() || truth.angle() > 2.0 * PI / 3.0 - 0.1);
        }
    }

    /// Rotations within 1e-6 rad of 180 degrees, about random axes, with and without noise.
    #[test]
    fn quest_near_half_turn(seed in any::<u64>(), n in 2usize..=30, offset in 0.0..1e-6f64,
                            wide in any::<bool>(), noisy in any::<bool>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let axis = random_axis(&mut rng);
        let truth = Rotation::<Icrs, Camera>::from_rotation_vector(axis * (PI - offset)).unwrap();
        let radius = if wide { WIDE_RADIUS } else { NARROW_RADIUS };
        let obs = scene(&mut rng, &truth, n, radius, noisy);
        if let Some(solution) = check_agreement(&obs, 1e-9) {
            // This close to 180 degrees QUEST must have turned the reference frame.
            prop_assert!(solution.rotated_about.is_some());
            if !noisy {
                // Noise-free data: the truth itself, to the same 1e-9 rad.
                prop_assert!(solution.attitude.angle_to(&truth) < 1e-9);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The oracle's `K` (and its sign of `z`) against Markley's SVD method, which needs no `K`:
    /// noisy scenes of 2 to 30 stars, the same attitude to 1e-7 rad, or 1e-11 times the
    /// covariance's condition number when that is more (a wrong `K` is off by the attitude's
    /// own size; the SVD's rounding grows with the conditioning: 2e-9 rad seen for two close
    /// stars, 1.1e-7 rad for two stars 1.1e-2 rad apart, condition number 3.2e4, proptest
    /// seed 17012193970936940968).
    #[test]
    fn the_oracle_agrees_with_the_svd_method(seed in any::<u64>(), n in 2usize..=30, wide in any::<bool>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let truth = random_rotation(&mut rng);
        let radius = if wide { WIDE_RADIUS } else { NARROW_RADIUS };
        let obs = scene(&mut rng, &truth, n, radius, true);
        if let Some(o) = q_method_oracle(&obs)
            && o.covariance.symmetric_eigenvalues().max() < 1e-6
        {
            let angle = o.attitude.angle_to(&svd_attitude(&obs));
            let eigenvalues = o.covariance.symmetric_eigenvalues();
            let tolerance = (1e-11 * eigenvalues.max() / eigenvalues.min()).max(1e-7);
            prop_assert!(angle < tolerance, "{angle:e} (tolerance {tolerance:e})");
        }
    }

    /// Wrong hypotheses (star identification solves them too): references and observations
    /// that do not belong together, so lambda_max is far below 1 and the eigen-gap can be
    /// anything. QUEST must still find the optimum: its lambda_max (the Rayleigh quotient of its
    /// own quaternion) equals the q-method's to rounding (1e-12; a wrong eigenvector would miss
    /// by the gap), and where the gap is not tiny the attitudes agree too.
    #[test]
    fn quest_finds_the_optimum_of_mismatched_pairs(seed in any::<u64>(), n in 2usize..=12) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let obs = mismatched(&mut rng, n);
        match (quest(&obs), q_method(&obs)) {
            (Ok(a), Ok(b)) => {
                prop_assert!((a.lambda_max - b.lambda_max).abs() < 1e-12,
                             "lambda {} vs {}", a.lambda_max, b.lambda_max);
                // And the independent oracle's (its own K and eigensolver).
                if let Some(o) = q_method_oracle(&obs) {
                    prop_assert!((a.lambda_max - o.lambda_max).abs() < 1e-12,
                                 "lambda {} vs oracle {}", a.lambda_max, o.lambda_max);
                }
                // The loss from residuals agrees to the same relative precision.
                prop_assert!((a.loss - b.loss).abs() <= 1e-9 * b.loss);
            }
            (Err(AttitudeError::Degenerate { .. }), Err(AttitudeError::Degenerate { .. })) => {}
            (a, b) => prop_assert!(false, "QUEST {a:?} but q-method {b:?}"),
        }
    }
}

#[test]
fn two_three_and_thirty_vectors() {
    for (case, &n) in [2usize, 3, 30].iter().enumerate() {
        for trial in 0..200u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(1000 * case as u64 + trial);
            let truth = random_rotation(&mut rng);
            // A 5 degree field, but keep the first two stars at least 0.5 degree apart so that
            // n = 2 is never refused: this test is about the count, not the geometry.
            let mut stars: Vec<_> = (0..n).map(|_| in_field(&mut rng, NARROW_RADIUS)).collect();
            while stars[0].angle_to(&stars[1]) < 0.5 * PI / 180.0 {
                stars[1] = in_field(&mut rng, NARROW_RADIUS);
            }
            let sigmas = vec![5.0 * ARCSEC; n];
            let clean = observe(&mut rng, &truth, &stars, &vec![0.0; n], &sigmas);
            let noisy = observe(&mut rng, &truth, &stars, &sigmas, &sigmas);

            // Noise-free: the truth, to 1e-16 / gap with gap >= 2 sin^2(0.25 deg) = 4e-5.
            let solution = check_agreement(&clean, 1e-9).unwrap();
            assert!(
                solution.attitude.angle_to(&truth) < 1e-10,
                "n {n} trial {trial}"
            );
            // Residuals: the 1e-10 rad attitude error above, 2e-5 arcsec.
            assert!(solution.residuals_arcsec(&clean).all(|r| r < 2e-5));
            // Well spread (>= 0.5 degree): QUEST itself, no fallback.
            assert_eq!(solution.method, Method::Quest);
            assert_eq!(solution.observations, n);

            let solution = check_agreement(&noisy, 1e-9).unwrap();
            // With noise: within 6 sigma of the truth along the covariance (Mahalanobis).
            let error = (solution.attitude * truth.inverse()).rotation_vector();
            let m2 = error.dot(&(solution.covariance.try_inverse().unwrap() * error));
            assert!(m2 < 36.0, "n {n} trial {trial}: Mahalanobis^2 {m2}");
            assert!(solution.iterations <= 5);
        }
    }
}

#[test]
fn sequential_rotation_is_what_makes_half_turns_accurate() {
    // Exactly 180 degrees and 1e-7 rad short of it, noise-free, 5 degree field: QUEST solved in
    // ICRS only loses the attitude (the Gibbs denominator and the whole adjugate column are
    // rounding noise), with the rotations it recovers the truth. Shows the test above can fail.
    let mut worst_unrotated = 0.0f64;
    for trial in 0..20u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(77 + trial);
        let axis = random_axis(&mut rng);
        let offset = if trial % 2 == 0 { 0.0 } else { 1e-7 };
        let truth = Rotation::<Icrs, Camera>::from_rotation_vector(axis * (PI - offset)).unwrap();
        let obs = scene(&mut rng, &truth, 4, NARROW_RADIUS, false);
        let params = AttitudeParams::default();
        let good = quest_impl(&obs, &params, Policy::PUBLIC).unwrap();
        assert!(good.attitude.angle_to(&truth) < 1e-9);
        let unrotated = Policy {
            rotate_frames: false,
            ..Policy::PUBLIC
        };
        let unrotated_error = match quest_impl(&obs, &params, unrotated) {
            Ok(s) => s.attitude.angle_to(&truth),
            Err(_) => PI,
        };
        worst_unrotated = worst_unrotated.max(unrotated_error);
    }
    // Without the rotations the error is far above the 1e-9 rad the rotations achieve.
    assert!(
        worst_unrotated > 1e-6,
        "worst unrotated error {worst_unrotated:e}"
    );
}

#[test]
fn half_turns_about_the_axes_are_solved_in_that_axis_frame() {
    // A half turn about x, y or z has w = 0 and one non-zero vector component, |w_k| = 1: the
    // frame turned about that axis is the only one whose Gibbs denominator `p' w_k^2` is not
    // rounding noise. QUEST must choose it and recover the truth (noise-free, 5 degree field)
    // to 1e-9 rad, as in the tests above.
    for (axis, v) in [
        (Axis::X, [1.0, 0.0, 0.0]),
        (Axis::Y, [0.0, 1.0, 0.0]),
        (Axis::Z, [0.0, 0.0, 1.0]),
    ] {
        let truth = Rotation::<Icrs, Camera>::from_axis_angle(v, PI).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let obs = scene(&mut rng, &truth, 5, NARROW_RADIUS, false);
        let s = quest(&obs).unwrap();
        assert_eq!(s.rotated_about, Some(axis));
        let error = s.attitude.angle_to(&truth);
        assert!(error < 1e-9, "{axis:?}: {error:e}");
    }
}

#[test]
fn a_close_pair_near_a_half_turn_needs_every_refinement_pass() {
    // Two noisy stars 1.4e-3 rad apart, turned 4.6e-7 rad short of 180 degrees (a case
    // proptest found for quest_near_half_turn: seed 11499903808970829738): p' is small
    // (2 sin^2(1.4e-3) = 3.9e-6), so the Newton root is off by up to ~1e-15 / p' against an
    // eigen-gap of ~1e-6. Stopping the Rayleigh refinement after its first pass leaves
    // 3.5e-9 rad between QUEST and the oracle; the passes until lambda stops moving agree
    // to 1e-9 rad, as in quest_near_half_turn.
    let mut rng = ChaCha8Rng::seed_from_u64(11499903808970829738);
    let axis = random_axis(&mut rng);
    let truth =
        Rotation::<Icrs, Camera>::from_rotation_vector(axis * (PI - 4.614171639397388e-7)).unwrap();
    let obs = scene(&mut rng, &truth, 2, NARROW_RADIUS, true);
    let s = quest(&obs).unwrap();
    assert_eq!(s.method, Method::Quest);
    assert!(s.rotated_about.is_some());
    let oracle = q_method_oracle(&obs).unwrap();
    let error = s.attitude.angle_to(&oracle.attitude);
    assert!(error < 1e-9, "{error:e}");
}

/// The error of QUEST without its q-method fallback (pi when it gives no answer).
fn quest_alone_error(
    obs: &[Observation],
    params: &AttitudeParams,
    truth: &Rotation<Icrs, Camera>,
) -> f64 {
    let alone = Policy {
        fall_back: false,
        ..Policy::PUBLIC
    };
    match quest_impl(obs, params, alone) {
        Ok(s) => s.attitude.angle_to(truth),
        Err(_) => PI,
    }
}

#[test]
fn nearly_parallel_pairs() {
    let truth = Rotation::<Icrs, Camera>::from_axis_angle([0.3, -0.2, 0.9], 1.1).unwrap();
    let pair = |separation: f64| {
        let a = UnitVector::<Camera>::from_lon_lat(0.2, 1.4);
        let b = UnitVector::<Camera>::from_lon_lat(0.2, 1.4 + separation);
        [a, b].map(|b| Observation::new(truth.inverse().apply(&b), b, 5.0 * ARCSEC))
    };

    // 1e-4 rad apart: refused, and the diagnostic measures the separation (spread = separation
    // for two equally weighted stars; 1 % covers the closed-form eigenvalue's rounding).
    for solver in [quest, q_method] {
        match solver(&pair(1e-4)) {
            Err(AttitudeError::Degenerate {
                spread_rad,
                min_spread_rad,
            }) => {
                assert!(
                    (spread_rad / 1e-4 - 1.0).abs() < 0.01,
                    "spread {spread_rad:e}"
                );
                assert!((min_spread_rad - 1e-3).abs() < 1e-18);
            }
            other => panic!("expected Degenerate, got {other:?}"),
        }
    }

    // With the check lowered below 1e-4 rad, QUEST's characteristic polynomial cannot separate
    // the optimum from the half turn about the pair's bisector (p' = 2 sin^2(1e-4) = 2e-8): it
    // hands over to the q-method, which is right to ~1e-16 / gap with gap = 1 - cos(1e-4) =
    // 5e-9, about 4e-8 rad; 1e-6 rad leaves a margin.
    let permissive = AttitudeParams {
        min_spread_rad: 1e-5,
        ..AttitudeParams::default()
    };
    let s = quest_with(&pair(1e-4), &permissive).unwrap();
    assert_eq!(s.method, Method::QMethod);
    assert!(
        s.attitude.angle_to(&truth) < 1e-6,
        "{:e}",
        s.attitude.angle_to(&truth)
    );
    // The same pair solved in ICRS by QUEST alone goes wrong, which is why it hands over.
    let alone = quest_alone_error(&pair(1e-4), &permissive, &truth);
    assert!(alone > 1e-6, "QUEST alone {alone:e}");

    // Just above the default threshold (2e-3 rad): solved, the truth to 1e-16 / gap = 5e-11.
    let s = check_agreement(&pair(2e-3), 1e-9).unwrap();
    assert_eq!(s.method, Method::Quest);
    assert!(s.attitude.angle_to(&truth) < 1e-9);
    assert!((s.spread_rad / 2e-3 - 1.0).abs() < 1e-3);

    // Exactly parallel and antiparallel: always refused, even with the check switched off.
    let off = AttitudeParams {
        min_spread_rad: 0.0,
        ..AttitudeParams::default()
    };
    let b = UnitVector::<Camera>::from_lon_lat(0.2, 0.4);
    let minus_b = UnitVector::<Camera>::try_from_vector(-b.as_vector()).unwrap();
    for second in [b, minus_b] {
        let obs = [b, second].map(|v| Observation::new(truth.inverse().apply(&v), v, ARCSEC));
        for solver in [quest_with, q_method_with] {
            match solver(&obs, &off) {
                Err(AttitudeError::Degenerate { spread_rad, .. }) => {
                    // Rounding of I - b b^T leaves at most ~1e-8 rad of apparent spread.
                    assert!(spread_rad < 1e-7);
                }
                Ok(s) => panic!("parallel pair solved: {s:?}"),
                Err(e) => panic!("expected Degenerate, got {e}"),
            }
        }
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let v = UnitVector::<Camera>::from_lon_lat(0.1, 0.2);
    let w = UnitVector::<Camera>::from_lon_lat(0.3, 0.25);
    let good = |b: UnitVector<Camera>| {
        Observation::new(UnitVector::from_unit_unchecked(*b.as_vector()), b, ARCSEC)
    };
    assert_eq!(quest(&[]), Err(AttitudeError::TooFewVectors { got: 0 }));
    assert_eq!(
        q_method(&[good(v)]),
        Err(AttitudeError::TooFewVectors { got: 1 })
    );

    let nan = UnitVector::<Camera>::from_unit_unchecked(Vector3::new(f64::NAN, 0.0, 1.0));
    let inf = UnitVector::<Icrs>::from_unit_unchecked(Vector3::new(0.0, f64::INFINITY, 1.0));
    let mut obs = [good(v), good(w), good(v)];
    obs[2].observed = nan;
    assert_eq!(
        quest(&obs),
        Err(AttitudeError::NotFinite {
            index: 2,
            what: "observed"
        })
    );
    obs[2] = good(v);
    obs[1].reference = inf;
    assert_eq!(
        q_method(&obs),
        Err(AttitudeError::NotFinite {
            index: 1,
            what: "reference"
        })
    );
    for sigma in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-170] {
        let mut obs = [good(v), good(w)];
        obs[0].sigma_rad = sigma;
        assert!(matches!(
            quest(&obs),
            Err(AttitudeError::InvalidSigma { index: 0, .. })
        ));
    }
    assert!(matches!(
        quest(&[
            good(v),
            Observation::with_weight(good(w).reference, w, -1.0)
        ]),
        Err(AttitudeError::InvalidSigma { index: 1, .. })
    ));
    // The messages name the observation.
    let message = AttitudeError::NotFinite {
        index: 4,
        what: "observed",
    }
    .to_string();
    assert!(message.contains("observation 4") && message.contains("observed"));
}

#[test]
fn with_weight_is_sigma_to_the_minus_two() {
    // The weight sigma^-2 read back as a sigma: 4 rad^-2 is 0.5 rad exactly (sqrt(4) = 2 is
    // exact), 1e12 rad^-2 is 1e-6 rad to an ulp; and `weight` inverts it to an ulp.
    let b = UnitVector::<Camera>::from_lon_lat(0.1, 0.2);
    let r = UnitVector::<Icrs>::from_unit_unchecked(*b.as_vector());
    assert_eq!(Observation::with_weight(r, b, 4.0).sigma_rad, 0.5);
    let o = Observation::with_weight(r, b, 1e12);
    assert!((o.sigma_rad / 1e-6 - 1.0).abs() < 1e-15, "{}", o.sigma_rad);
    assert!((o.weight() / 1e12 - 1.0).abs() < 1e-15, "{}", o.weight());
}

/// Observations that do not belong together (references anywhere on the sky, observations in
/// a 5 degree field): `lambda_max` far below 1, as for the wrong hypotheses of star
/// identification.
fn mismatched(rng: &mut ChaCha8Rng, n: usize) -> Vec<Observation> {
    (0..n)
        .map(|_| {
            let observed = in_field(rng, NARROW_RADIUS);
            let reference = UnitVector::<Icrs>::from_unit_unchecked(*in_field(rng, PI).as_vector());
            Observation::new(
                reference,
                observed,
                (1.0 + 9.0 * rng.random::<f64>()) * ARCSEC,
            )
        })
        .collect()
}

/// Newton-Raphson from 1 on `p(l) = prod (l - r_i)`, counted as QUEST counts: every step
/// taken, the last one (at most 1e-13) included.
fn newton_steps_on_roots(roots: &Vector4<f64>) -> u32 {
    let mut l = 1.0;
    for steps in 1..=1000 {
        let p: f64 = roots.iter().map(|r| l - r).product();
        let dp: f64 = (0..4)
            .map(|j| {
                (0..4)
                    .filter(|&i| i != j)
                    .map(|i| l - roots[i])
                    .product::<f64>()
            })
            .sum();
        let step = p / dp;
        l -= step;
        if step <= 1e-13 {
            return steps;
        }
    }
    panic!("Newton on the roots did not converge");
}

#[test]
fn iterations_count_newton_steps_and_max_iterations_bounds_them() {
    // `iterations` counts QUEST's Newton steps from lambda = 1, the last one (below the 1e-13
    // tolerance) included, and `max_iterations` bounds the steps before that last one. So a
    // solution that took n steps is found again, the same, with max_iterations = n - 1; with
    // n - 2 QUEST hands over to the q-method, or without its fallback reports NoConvergence
    // after n - 2. A noisy 5 degree scene (1 - lambda_max ~ 1e-9: one full step, then the
    // last) and a mismatched one (lambda_max far below 1: several full steps).
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let truth = random_rotation(&mut rng);
    let noisy = scene(&mut rng, &truth, 10, NARROW_RADIUS, true);
    let wrong = mismatched(&mut rng, 6);
    let limit = |max_iterations| AttitudeParams {
        max_iterations,
        ..AttitudeParams::default()
    };
    let no_fallback = Policy {
        fall_back: false,
        ..Policy::PUBLIC
    };
    for (name, obs, at_least) in [("noisy", noisy, 2), ("mismatched", wrong, 3)] {
        let s = quest(&obs).unwrap();
        assert_eq!(s.method, Method::Quest, "{name}");
        assert!(s.iterations >= at_least, "{name}: {} steps", s.iterations);
        let n = s.iterations;
        // The count is Newton's on the characteristic polynomial written as the product of
        // its roots, the oracle's eigenvalues of K (independent of Shuster's coefficients
        // and their derivative), with QUEST's stopping rule; one step either way for the
        // rounding of the last one (13 steps for the mismatched scene: a derivative that is
        // wrong by a term still finds the root, but more slowly).
        let expected = newton_steps_on_roots(&normalised_k_eigenvalues(&obs));
        assert!(
            n.abs_diff(expected) <= 1,
            "{name}: {n} steps, Newton on the roots {expected}"
        );
        let enough = quest_with(&obs, &limit(n - 1)).unwrap();
        assert_eq!(
            (enough.method, enough.iterations),
            (Method::Quest, n),
            "{name}"
        );
        assert_eq!(enough.attitude, s.attitude, "{name}");
        let short = quest_with(&obs, &limit(n - 2)).unwrap();
        assert_eq!(short.method, Method::QMethod, "{name}");
        assert_eq!(
            quest_impl(&obs, &limit(n - 2), no_fallback),
            Err(AttitudeError::NoConvergence { iterations: n - 2 }),
            "{name}"
        );
    }
}

#[test]
fn unit_quaternion_refuses_zero_and_non_finite_columns() {
    // The adjugate column is normalised when its norm is positive and finite, else refused
    // (QUEST then falls back): (2, 0, 0, 0) is the identity, (1, 1, 1, 1) the quaternion with
    // every component 1/2 (exact in binary).
    assert_eq!(
        quest::unit_quaternion(&Vector4::new(2.0, 0.0, 0.0, 0.0)),
        Some(UnitQuaternion::identity())
    );
    let half = quest::unit_quaternion(&Vector4::new(1.0, 1.0, 1.0, 1.0)).unwrap();
    assert_eq!(half.coords, Vector4::new(0.5, 0.5, 0.5, 0.5));
    for bad in [0.0, f64::NAN, f64::INFINITY] {
        let column = Vector4::new(bad, 0.0, 0.0, 0.0);
        assert_eq!(quest::unit_quaternion(&column), None, "{bad}");
    }
}

#[test]
fn weights_and_residuals() {
    // Two stars, one with a deliberate 20 arcsec error and a weight 10^4 times smaller than
    // the other two: the solution follows the heavy stars, and the residuals show it.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let truth = random_rotation(&mut rng);
    let stars: Vec<_> = (0..3).map(|_| in_field(&mut rng, NARROW_RADIUS)).collect();
    let mut obs = observe(
        &mut rng,
        &truth,
        &stars,
        &[0.0; 3],
        &[ARCSEC, ARCSEC, 100.0 * ARCSEC],
    );
    // A direction in the tangent plane of the star.
    let direction = stars[2].as_vector().cross(&Vector3::x()).normalize();
    obs[2].observed =
        UnitVector::try_from_vector(stars[2].as_vector() + direction * 20.0 * ARCSEC).unwrap();
    let s = check_agreement(&obs, 1e-9).unwrap();
    let residuals: Vec<f64> = s.residuals_arcsec(&obs).collect();
    // The light star pulls the attitude by ~20 * 1e-4 arcsec: the heavy residuals stay below
    // 0.05 arcsec, the light one keeps its 20 arcsec within 0.1 arcsec.
    assert!(residuals[0] < 0.05 && residuals[1] < 0.05, "{residuals:?}");
    assert!((residuals[2] - 20.0).abs() < 0.1, "{residuals:?}");
    // Loss from the residuals: 1/2 (20 / 100)^2 = 0.02, within 1 % (the heavy stars' share).
    assert!((s.loss / 0.02 - 1.0).abs() < 0.01, "loss {}", s.loss);
    assert!((s.chi_square() - 2.0 * s.loss).abs() < 1e-15);
    assert_eq!(s.degrees_of_freedom(), 3);
    // 1 - lambda_max is the normalised loss: L / sum(sigma^-2), to the rounding of lambda (~1e-16).
    let weight_sum: f64 = obs.iter().map(Observation::weight).sum();
    let normalised = s.loss / weight_sum;
    assert!(((1.0 - s.lambda_max) - normalised).abs() < 1e-14);
}

#[test]
fn smallest_eigenvalue_closed_form() {
    // Against nalgebra's iterative solver on random symmetric matrices, including ones with a
    // repeated largest eigenvalue: a few ulp of the norm (1e-14 for entries of order 1).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for trial in 0..500 {
        let m = if trial % 5 == 0 {
            let u = random_rotation(&mut rng).matrix();
            let small = rng.random::<f64>() * 1e-6;
            u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, small)) * u.transpose()
        } else {
            let a = Matrix3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
            a + a.transpose()
        };
        let expected = m.symmetric_eigen().eigenvalues.min();
        let got = smallest_symmetric_eigenvalue(&m);
        assert!(
            (got - expected).abs() < 1e-14 * (1.0 + m.norm()),
            "{got} vs {expected}"
        );
    }
    assert!((smallest_symmetric_eigenvalue(&(Matrix3::identity() * 2.5)) - 2.5).abs() < 1e-15);
}

/// Second moments of the QUEST error over `trials` noisy draws of one scene, compared with
/// Shuster's covariance in its own eigenbasis.
fn monte_carlo(seed: u64, sigmas_arcsec: &[f64], trials: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let truth = random_rotation(&mut rng);
    let n = sigmas_arcsec.len();
    let stars: Vec<_> = (0..n).map(|_| in_field(&mut rng, NARROW_RADIUS)).collect();
    let sigmas: Vec<f64> = sigmas_arcsec.iter().map(|s| s * ARCSEC).collect();
    let clean = observe(&mut rng, &truth, &stars, &vec![0.0; n], &sigmas);
    let predicted = quest(&clean).unwrap().covariance;

    let mut second_moment = Matrix3::zeros();
    let mut chi_square_sum = 0.0;
    for _ in 0..trials {
        let obs = observe(&mut rng, &truth, &stars, &sigmas, &sigmas);
        let s = quest(&obs).unwrap();
        let error = (s.attitude * truth.inverse()).rotation_vector();
        second_moment += error * error.transpose();
        chi_square_sum += s.chi_square();
    }
    let sample = second_moment / trials as f64;

    // A variance estimated from N = 2000 Gaussian draws has a relative standard error of
    // sqrt(2 / N) = 3.2 %: 10 % is three standard errors. The same bound holds along each
    // principal axis of P (roll about the line of sight is ~100 times the cross-axis variance
    // in a 5 degree field, so the camera axes alone would hide the small ones).
    let eigen = predicted.symmetric_eigen();
    for i in 0..3 {
        let u = eigen.eigenvectors.column(i);
        let ratio = (u.transpose() * sample * u)[0] / eigen.eigenvalues[i];
        assert!(
            (ratio - 1.0).abs() < 0.1,
            "seed {seed}: axis {i} variance ratio {ratio}"
        );
        for j in 0..i {
            // Correlations between principal axes: standard error 1/sqrt(N) = 0.022; 0.1 is 4.5 of it.
            let v = eigen.eigenvectors.column(j);
            let correlation = (u.transpose() * sample * v)[0]
                / (eigen.eigenvalues[i] * eigen.eigenvalues[j]).sqrt();
            assert!(
                correlation.abs() < 0.1,
                "seed {seed}: correlation {i}{j} {correlation}"
            );
        }
    }
    let trace_ratio = sample.trace() / predicted.trace();
    assert!(
        (trace_ratio - 1.0).abs() < 0.1,
        "seed {seed}: trace ratio {trace_ratio}"
    );
    // The mean chi-square is the 2n - 3 degrees of freedom: standard error
    // sqrt(2 dof / N) / dof <= 2 % for dof >= 3; 10 %.
    let dof = (2 * n - 3) as f64;
    let mean_chi_square = chi_square_sum / trials as f64;
    assert!(
        (mean_chi_square / dof - 1.0).abs() < 0.1,
        "seed {seed}: mean chi-square {mean_chi_square}, dof {dof}"
    );
}

#[test]
fn covariance_matches_monte_carlo() {
    // 2,000 trials each, 5 arcsec on 3, 4 and 6 stars, and mixed sigmas on 5 stars.
    monte_carlo(11, &[5.0; 3], 2000);
    monte_carlo(12, &[5.0; 4], 2000);
    monte_carlo(13, &[5.0; 6], 2000);
    monte_carlo(14, &[2.0, 5.0, 10.0, 5.0, 3.0], 2000);
}
