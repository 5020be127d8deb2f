//! Numerics at the edges and adversarial centroid lists.
//!
//! - QUEST near a 180 degree rotation and with two nearly parallel vectors;
//! - the gimbal chain at inner angle +-90 degrees;
//! - the full calibration model on nearly degenerate pose sets (a verdict, not a wrong answer);
//! - star identification and plate solving of empty, tiny, duplicated, collinear, non-finite,
//!   off-image and 10,000-point centroid lists (the documented status, never a panic, the
//!   documented bounds on the work).

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_calib::{
    CameraSolution, FullModelParams, Observation as CalibObservation, Verdict,
    covariance_from_sigmas, fit_full_model,
};
use boresight_catalog::Catalog;
use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{Camera, Icrs, Rotation, StarTracker, UnitVector};
use boresight_plate::{
    Centroid, FovSearch, MAX_TRIALS, PlateParams, PlateSky, PlateSolver, PlateStatus,
};
use boresight_starid::attitude::{AttitudeError, AttitudeParams, Observation, quest, quest_with};
use boresight_starid::{
    Database, DatabaseParams, FieldOfView, MeasuredStar, Outcome, ReferenceStar, Solver,
    SolverParams, StarIdError,
};

fn unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.norm() > 0.1 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

/// `truth` as the rotation it stands for.
fn truth_rotation(truth: &UnitQuaternion<f64>) -> Rotation<Icrs, Camera> {
    Rotation::from_quaternion_unchecked(*truth)
}

fn observation(r: Vector3<f64>, truth: &UnitQuaternion<f64>) -> Observation {
    Observation::new(
        UnitVector::<Icrs>::from_unit_unchecked(r),
        UnitVector::<Camera>::from_unit_unchecked(truth * r),
        1e-5,
    )
}

#[test]
fn quest_is_exact_at_and_near_180_degrees() {
    let mut rng = ChaCha8Rng::seed_from_u64(180);
    for case in 0..200 {
        let axis = unit(&mut rng);
        // Exactly pi, and within 1e-12 .. 1e-3 rad of it.
        let angle = std::f64::consts::PI - [0.0, 1e-12, 1e-9, 1e-6, 1e-3][case % 5];
        let truth = UnitQuaternion::from_scaled_axis(axis * angle);
        let n = 2 + case % 6;
        let obs: Vec<Observation> = (0..n)
            .map(|_| observation(unit(&mut rng), &truth))
            .collect();
        let s = quest(&obs).unwrap();
        // Noise-free vectors: rounding only. 1e-9 rad is far above QUEST's f64 rounding for
        // spread vectors (the sequential rotations avoid the singularity at pi).
        let err = s.attitude.quaternion().angle_to(&truth);
        assert!(err < 1e-9, "case {case}: angle {angle}, error {err:e} rad");
    }
}

#[test]
fn quest_with_two_nearly_parallel_vectors_is_exact_or_refuses() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let defaults = AttitudeParams::default();
    let permissive = AttitudeParams {
        min_spread_rad: 1e-12,
        ..AttitudeParams::default()
    };
    for separation in [
        1e-1f64, 1e-2, 2e-3, 1e-3, 5e-4, 1e-4, 1e-6, 1e-8, 1e-10, 1e-13, 0.0,
    ] {
        let mut worst = 0.0f64;
        for _ in 0..50 {
            let truth = UnitQuaternion::from_scaled_axis(unit(&mut rng) * 2.5);
            let a = unit(&mut rng);
            let perpendicular = a.cross(&unit(&mut rng)).normalize();
            let b = (a + perpendicular * separation.tan()).normalize();
            let obs = [observation(a, &truth), observation(b, &truth)];
            for params in [&defaults, &permissive] {
                match quest_with(&obs, params) {
                    Ok(s) => {
                        let err = s.attitude.quaternion().angle_to(&truth);
                        worst = worst.max(err * separation * separation);
                        // Whatever the separation, an answer is honest: its covariance is
                        // positive definite and its error lies within it (Mahalanobis distance
                        // under 5: a chi-square of 3 degrees of freedom at 25 has p = 1.6e-5;
                        // noise-free data, so the error is the solver's own). Below 1e-7 rad
                        // the answer may be off by radians, but only about the roll the pair
                        // cannot fix, whose sigma is then above pi.
                        let smallest = s.covariance.symmetric_eigenvalues().min();
                        assert!(
                            smallest > 0.0,
                            "sep {separation:e}: covariance {smallest:e}"
                        );
                        let error =
                            (s.attitude * truth_rotation(&truth).inverse()).rotation_vector();
                        let m2 = s
                            .covariance
                            .try_inverse()
                            .map_or(f64::INFINITY, |info| error.dot(&(info * error)));
                        assert!(
                            m2 < 25.0,
                            "sep {separation:e}: error {err:e} rad outside its covariance \
                             (Mahalanobis^2 {m2:e})"
                        );
                        // Where the separation is resolved (above 1e-7 rad, see below): the
                        // documented f64 error ~1e-16 / spread^2 (attitude module docs), a
                        // factor 100 of margin, and the covariance says how poorly the roll
                        // is known: its largest sigma is at least sigma / separation
                        // (1e-5 / separation, within 2).
                        if separation > 1e-7 {
                            let bound = 1e-14 / (separation * separation) + 1e-12;
                            assert!(err < bound, "sep {separation:e}: error {err:e} > {bound:e}");
                            let max_var = s.covariance.symmetric_eigenvalues().max();
                            assert!(
                                max_var.sqrt() > 0.5 * 1e-5 / separation,
                                "sep {separation:e}"
                            );
                        }
                    }
                    Err(AttitudeError::Degenerate { spread_rad, .. }) => {
                        // Refused exactly below the threshold (spread = separation for two
                        // equal weights), and a zero spread always.
                        assert!(
                            spread_rad < params.min_spread_rad || spread_rad == 0.0,
                            "refused at sep {separation:e}, spread {spread_rad:e}"
                        );
                        // The spread is measured from 1 - cos-like sums, so it is resolved
                        // only above sqrt(eps) ~ 1.5e-8 rad: below 1e-7 a refusal is allowed
                        // whatever the threshold.
                        assert!(separation < 1.01 * params.min_spread_rad || separation <= 1e-7);
                    }
                    Err(e) => panic!("sep {separation:e}: unexpected {e}"),
                }
            }
        }
        println!("separation {separation:e}: worst error x separation^2 {worst:.2e} rad^3");
    }
}

/// The paper's C3 (about y) and C4 (about x), eqs 4-5.
fn c3(a: f64) -> Matrix3<f64> {
    Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
}
fn c4(b: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, b.cos(), -b.sin(), 0.0, b.sin(), b.cos())
}

#[test]
fn gimbal_chain_at_inner_plus_minus_90_degrees() {
    let half_pi = std::f64::consts::FRAC_PI_2;
    let chain = ChainErrors {
        base: Vector3::new(2e-4, -1e-4, 3e-4),
        nonorthogonality: 1e-4,
        mounting: Vector3::new(-2e-4, 1.5e-4, 5e-5),
    };
    for inner in [half_pi, -half_pi, half_pi - 1e-12, -half_pi + 1e-12] {
        for outer in [-3.0, -half_pi, 0.0, 0.7, half_pi, 3.1] {
            let angles = GimbalAngles::new(outer, inner).unwrap();
            let m = angles.base_to_inner().matrix();
            // The chain is C4(beta) C3(alpha) to rounding (1e-15 per element).
            assert!((m - c4(inner) * c3(outer)).abs().max() < 1e-15);
            // Orthonormal with determinant 1 at gimbal lock too (a few ulps).
            assert!((m * m.transpose() - Matrix3::identity()).abs().max() < 1e-15);
            assert!((m.determinant() - 1.0).abs() < 1e-14);
            // The physical chain M C4 N C3 B matches its matrices.
            let full = chain.base_to_camera(&angles).matrix();
            let n = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), chain.nonorthogonality)
                .to_rotation_matrix();
            let expect = UnitQuaternion::from_scaled_axis(chain.mounting).to_rotation_matrix()
                * c4(inner)
                * n.matrix()
                * c3(outer)
                * UnitQuaternion::from_scaled_axis(chain.base).to_rotation_matrix();
            assert!((full - expect).abs().max() < 1e-15);
        }
    }
    // At inner +-90 degrees the outer axis (y of the base) is the camera's -+z: turning the
    // outer gimbal rolls the camera about its own boresight.
    for inner in [half_pi, -half_pi] {
        let a = GimbalAngles::new(0.0, inner)
            .unwrap()
            .base_to_inner()
            .matrix();
        let y_in_camera = a * Vector3::y();
        assert!((y_in_camera - Vector3::z() * inner.signum()).norm() < 1e-15);
    }
}

/// Observations of the true chain at `poses` (outer, inner radians), noise-free, with
/// 1 arcsec camera and 2 arcsec tracker sigmas, seeded tracker attitudes.
fn observations(truth: &ChainErrors, poses: &[(f64, f64)], seed: u64) -> Vec<CalibObservation> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mounts = Mounts::identity();
    poses
        .iter()
        .enumerate()
        .map(|(i, &(outer, inner))| {
            let tracker = Rotation::<Icrs, StarTracker>::from_quaternion_unchecked(
                UnitQuaternion::from_scaled_axis(unit(&mut rng) * rng.random_range(0.0..3.0)),
            );
            let angles = GimbalAngles::new(outer, inner).unwrap();
            let camera = truth.camera_attitude(&mounts, &tracker, &angles);
            CalibObservation {
                motion: None,
                time_s: i as f64,
                frame_id: i as u64,
                tracker,
                tracker_cov: covariance_from_sigmas([1e-5; 3]),
                angles,
                camera: Some(CameraSolution {
                    attitude: camera,
                    cov: covariance_from_sigmas([5e-6; 3]),
                }),
            }
        })
        .collect()
}

fn truth() -> ChainErrors {
    ChainErrors {
        base: Vector3::new(3e-4, -2e-4, 1e-4),
        nonorthogonality: 2e-4,
        mounting: Vector3::new(-1e-4, 2.5e-4, -3e-4),
    }
}

#[test]
fn full_model_recovers_the_chain_from_diverse_poses_including_gimbal_lock() {
    let mut poses = Vec::new();
    for outer in [-2.0, -0.5, 0.0, 1.0, 2.5] {
        for inner in [
            -std::f64::consts::FRAC_PI_2,
            -0.6,
            0.0,
            0.9,
            std::f64::consts::FRAC_PI_2,
        ] {
            poses.push((outer, inner));
        }
    }
    let obs = observations(&truth(), &poses, 11);
    let fit = fit_full_model(&Mounts::identity(), &obs, &FullModelParams::default()).unwrap();
    assert_eq!(fit.observability.verdict, Verdict::Full);
    let got = fit.chain().to_parameters();
    for (k, (g, t)) in got.iter().zip(truth().to_parameters()).enumerate() {
        // Noise-free data: the fit is exact to 1e-9 rad (0.2 milliarcsec).
        assert!((g - t).abs() < 1e-9, "parameter {k}: {g} vs {t}");
    }
}

#[test]
fn full_model_names_what_a_degenerate_pose_set_cannot_observe() {
    // Inner angle never moves: the base and mounting rotations about the inner axis (x) and
    // part of the chain fold together. A clear Deficient verdict, not a wrong answer.
    let poses: Vec<(f64, f64)> = (0..12).map(|k| (-2.0 + 0.35 * k as f64, 0.3)).collect();
    let obs = observations(&truth(), &poses, 12);
    let fit = fit_full_model(&Mounts::identity(), &obs, &FullModelParams::default()).unwrap();
    assert_eq!(fit.observability.verdict, Verdict::Deficient);
    assert!(fit.observability.rank < 7);
    assert!(!fit.observability.unobservable.is_empty());
    assert!(fit.sigmas.iter().any(Option::is_none));
    // It still fits the poses it saw: residuals at the noise-free level (1e-3 arcsec).
    assert!(
        fit.rms_residual_arcsec.iter().all(|&r| r < 1e-3),
        "{:?}",
        fit.rms_residual_arcsec
    );

    // Nearly degenerate: the inner angle moves by 1e-7 rad only. Either Deficient, or Full
    // with sigmas that cover the error (a sigma-consistent answer, 5 sigma).
    let poses: Vec<(f64, f64)> = (0..12)
        .map(|k| (-2.0 + 0.35 * k as f64, 0.3 + 1e-7 * (k % 2) as f64))
        .collect();
    let obs = observations(&truth(), &poses, 13);
    let fit = fit_full_model(&Mounts::identity(), &obs, &FullModelParams::default()).unwrap();
    match fit.observability.verdict {
        Verdict::Deficient => assert!(!fit.observability.unobservable.is_empty()),
        Verdict::Full => {
            for (k, (g, t)) in fit
                .chain()
                .to_parameters()
                .iter()
                .zip(truth().to_parameters())
                .enumerate()
            {
                let sigma = fit.sigmas[k].unwrap();
                assert!((g - t).abs() <= 5.0 * sigma + 1e-9, "parameter {k}");
            }
        }
    }
}

/// A small database: the bundled catalogue to V 5.5 for a 10 degree field.
fn small_database() -> Database {
    let catalog = Catalog::bundled().unwrap().filter_magnitude(5.5);
    let stars: Vec<ReferenceStar> = catalog.stars().iter().map(ReferenceStar::from).collect();
    let field = FieldOfView::pinhole(1024.0, 1024.0, 10.0).unwrap();
    Database::build(&stars, DatabaseParams::new(field, 5.5)).unwrap()
}

fn star(x: f64, y: f64, z: f64) -> MeasuredStar {
    let v = Vector3::new(x, y, z);
    MeasuredStar {
        direction: UnitVector::from_unit_unchecked(v / v.norm()),
        sigma_rad: 1e-5,
        magnitude: None,
    }
}

#[test]
fn adversarial_centroid_lists_give_the_documented_status() {
    let db = small_database();
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(10_000);
    let random: Vec<MeasuredStar> = (0..10_000).map(|_| on_image(&mut rng)).collect();
    let p = star(0.01, 0.02, 1.0);
    let cases: Vec<(&str, Vec<MeasuredStar>)> = vec![
        ("empty", vec![]),
        ("one", vec![p]),
        ("two", vec![p, star(0.03, 0.0, 1.0)]),
        ("three identical", vec![p; 3]),
        ("ten identical", vec![p; 10]),
        (
            "duplicated pairs",
            random[..6].iter().flat_map(|s| [*s, *s]).collect(),
        ),
        (
            "ten collinear",
            (0..10)
                .map(|k| star(-0.05 + 0.01 * k as f64, 0.02, 1.0))
                .collect(),
        ),
        (
            "behind the camera",
            (0..8).map(|k| star(0.01 * k as f64, 0.0, -1.0)).collect(),
        ),
        (
            "far outside the field",
            (0..8).map(|k| star(1e6 + k as f64, -1e6, 1.0)).collect(),
        ),
        ("10,000 points", random.clone()),
    ];
    for (name, stars) in &cases {
        let id = solver.identify(stars, None).unwrap();
        println!("{name}: {:?}, {:?}", status(&id.outcome), id.diagnostics);
        // docs/starid.md, "Bounds on hostile frames": fewer than three stars are
        // `TooFewStars`; duplicated, collinear, off-field and behind-the-camera stars, and
        // random points, are never identified: `NoMatch`, or `Ambiguous` when random
        // triangles meet catalogue ones at the widest noise level of the search.
        if stars.len() < 3 {
            assert_eq!(status(&id.outcome), "too few stars", "{name}");
        } else {
            assert!(
                matches!(status(&id.outcome), "no match" | "ambiguous"),
                "{name}: {}",
                status(&id.outcome)
            );
        }
        check_bounds(&id.diagnostics);
    }

    // A real field followed by 9,990 random points: solved, at the true attitude (the camera
    // is aligned with ICRS), with the real stars matched to their own catalogue entries.
    let (field, hips) = real_field();
    let mut stars = field.clone();
    stars.extend_from_slice(&random[..10_000 - field.len()]);
    let id = solver.identify(&stars, None).unwrap();
    check_bounds(&id.diagnostics);
    let Outcome::Solved(solution) = &id.outcome else {
        panic!("real field: {:?}", id.outcome)
    };
    // Noise-free directions (the database stores them to f64): the attitude is the identity
    // to well below the 1e-5 rad star sigma; 1e-8 rad (2 milliarcsec).
    let error = solution
        .attitude
        .angle_to(&Rotation::<Icrs, Camera>::from_wxyz([1.0, 0.0, 0.0, 0.0]).unwrap());
    assert!(error < 1e-8, "real field: attitude error {error:e} rad");
    // Every match is a real star with its own HIP (none of the random points), and at least
    // the triangle and one verifying star.
    assert!(solution.matched.len() >= 4, "{:?}", solution.matched);
    for m in &solution.matched {
        assert_eq!(hips.get(m.measured), Some(&m.hip), "{m:?}");
    }

    // Non-finite and non-unit directions are refused with the star's index, not a panic
    // (the solver's unit tolerance is 1e-9).
    for bad in [
        Vector3::new(f64::NAN, 0.0, 1.0),
        Vector3::new(f64::INFINITY, 0.0, 1.0),
        Vector3::new(0.0, 0.0, 2.0),
        Vector3::new(0.0, 0.0, 1.0 + 1e-6),
        Vector3::zeros(),
    ] {
        let mut stars = random[..5].to_vec();
        stars[3].direction = UnitVector::from_unit_unchecked(bad);
        match solver.identify(&stars, None) {
            Err(StarIdError::BadMeasurement { index: 3, .. }) => {}
            other => panic!("{bad:?}: {other:?}"),
        }
    }
}

/// The documented bound (docs/starid.md): C(10, 3) = 120 triangles per noise level, at most 4 levels with
/// the default search (sigma x 1, 2.5, 6.25, 10), 200 hypotheses in all.
#[track_caller]
fn check_bounds(d: &boresight_starid::Diagnostics) {
    let p = SolverParams::default();
    let levels = 1 + (p.max_noise_scale.ln() / p.noise_step.ln()).ceil() as u32;
    assert_eq!(levels, 4);
    assert!(
        d.noise_levels <= levels && d.triangles <= 120 * d.noise_levels && d.hypotheses <= 200,
        "{d:?}"
    );
}

#[test]
fn only_the_first_200_stars_are_looked_at() {
    let db = small_database();
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    assert_eq!(SolverParams::default().max_stars, 200);
    let mut rng = ChaCha8Rng::seed_from_u64(200);
    let random: Vec<MeasuredStar> = (0..200).map(|_| on_image(&mut rng)).collect();
    let nan = star(0.0, 0.0, 1.0);
    let nan = MeasuredStar {
        direction: UnitVector::from_unit_unchecked(Vector3::new(f64::NAN, 0.0, 1.0)),
        ..nan
    };
    // A bad star at index 199 is checked and refused; at index 200 it is past the cap and
    // ignored ("not even checked", docs/starid.md).
    let mut stars = random.clone();
    stars[199] = nan;
    assert!(matches!(
        solver.identify(&stars, None),
        Err(StarIdError::BadMeasurement { index: 199, .. })
    ));
    let mut stars = random.clone();
    stars.push(nan);
    assert!(solver.identify(&stars, None).is_ok());
    // The real field after 200 random points is never looked at: the answer and the work
    // done are those of the 200 random points alone (at the widest noise level random
    // triangles meet catalogue ones: ambiguous, never solved); the same field first is solved.
    let (field, _) = real_field();
    let alone = solver.identify(&random, None).unwrap();
    let mut stars = random.clone();
    stars.extend_from_slice(&field);
    let id = solver.identify(&stars, None).unwrap();
    assert_eq!(id, alone);
    assert_eq!(id.diagnostics.stars_used, 200);
    assert!(id.identified().is_none(), "{}", status(&id.outcome));
    let mut stars = field;
    stars.extend_from_slice(&random[..196]);
    let id = solver.identify(&stars, None).unwrap();
    assert_eq!(status(&id.outcome), "solved");
}

/// A uniformly random point of the 9 x 9 degree image, as a direction.
fn on_image(rng: &mut ChaCha8Rng) -> MeasuredStar {
    star(
        rng.random_range(-0.08..0.08),
        rng.random_range(-0.08..0.08),
        1.0,
    )
}

/// The catalogue stars within 4 degrees of the pole direction (0, 0, 1) of ICRS, seen by a
/// camera aligned with ICRS (noise-free), brightest first, with their HIP numbers.
fn real_field() -> (Vec<MeasuredStar>, Vec<u32>) {
    let catalog = Catalog::bundled().unwrap().filter_magnitude(5.5);
    let mut seen: Vec<(f64, u32, MeasuredStar)> = catalog
        .stars()
        .iter()
        .filter_map(|s| {
            let v = s.direction.as_vector();
            (v.z > 0.0 && v.x.abs() < 0.08 * v.z && v.y.abs() < 0.08 * v.z)
                .then(|| (s.v_mag, s.hip, star(v.x, v.y, v.z)))
        })
        .collect();
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(seen.len() >= 4, "{} stars", seen.len());
    seen.into_iter().map(|s| (s.2, s.1)).unzip()
}

fn status(outcome: &Outcome) -> &'static str {
    match outcome {
        Outcome::Solved(_) => "solved",
        Outcome::Undetermined(_) => "undetermined",
        Outcome::TooFewStars { .. } => "too few stars",
        Outcome::NoMatch => "no match",
        Outcome::Ambiguous { .. } => "ambiguous",
    }
}

#[test]
fn plate_solver_gives_a_status_on_adversarial_centroids() {
    let catalog = Catalog::bundled().unwrap().filter_magnitude(5.5);
    let mut params = PlateParams::new(1024, 768, FovSearch::around(11.42, 0.02));
    params.id_mag_limit = 5.0;
    params.match_mag_limit = 5.5;
    let sky = PlateSky::new(&catalog, params).unwrap();
    let mut solver = PlateSolver::new(&sky).unwrap();
    let c = |x: f64, y: f64| Centroid {
        x,
        y,
        flux: Some(100.0),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let many: Vec<Centroid> = (0..10_000)
        .map(|_| c(rng.random_range(0.0..1024.0), rng.random_range(0.0..768.0)))
        .collect();
    let cases: Vec<(&str, Vec<Centroid>)> = vec![
        ("empty", vec![]),
        ("one", vec![c(10.0, 10.0)]),
        ("two", vec![c(10.0, 10.0), c(500.0, 300.0)]),
        ("duplicates", vec![c(10.0, 10.0); 20]),
        (
            "collinear",
            (0..20).map(|k| c(50.0 * k as f64, 100.0)).collect(),
        ),
        (
            "non-finite",
            vec![
                c(f64::NAN, 1.0),
                c(1.0, f64::INFINITY),
                c(f64::NEG_INFINITY, 3.0),
            ],
        ),
        (
            "outside the image",
            (0..20).map(|k| c(-1e7 * k as f64, 1e9)).collect(),
        ),
        ("10,000 points", many),
    ];
    for (name, centroids) in &cases {
        let s = solver.solve_centroids(centroids).unwrap();
        println!("{name}: {:?} after {} trials", s.status, s.trials_tried);
        if matches!(*name, "empty" | "one" | "two" | "non-finite") {
            assert_eq!(s.status, PlateStatus::TooFewStars, "{name}");
        }
        if matches!(*name, "duplicates" | "collinear") {
            assert_ne!(s.status, PlateStatus::Solved, "{name}");
        }
        // At most max_stars (100) centroids are used, and no more trials than the sky holds.
        assert!(s.used <= 100);
        assert!(s.trials_tried <= sky.trials().len());
    }

    // A search whose steps would need ~3,650 trial scales (+-10 % in steps of 1e-4) holds
    // MAX_TRIALS (400), all distinct and inside the searched range, and an unsolvable list
    // tries no more than those.
    assert_eq!(MAX_TRIALS, 400);
    let mut params = PlateParams::new(1024, 768, FovSearch::around(11.42, 0.1));
    params.fov_step = 1e-4;
    params.id_mag_limit = 4.0;
    params.match_mag_limit = 4.0;
    let sky = PlateSky::new(&catalog, params).unwrap();
    let trials = sky.trials();
    assert_eq!(trials.len(), MAX_TRIALS);
    let mut sorted = trials.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup();
    assert_eq!(sorted.len(), MAX_TRIALS);
    let mut solver = PlateSolver::new(&sky).unwrap();
    let s = solver.solve_centroids(&cases[cases.len() - 1].1).unwrap();
    assert!(s.trials_tried <= MAX_TRIALS, "{}", s.trials_tried);
}
