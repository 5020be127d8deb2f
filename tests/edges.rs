//! Numerics at the edges and adversarial centroid lists.
//!
//! - QUEST near a 180 degree rotation and with two nearly parallel vectors;
//! - the gimbal chain at inner angle +-90 degrees;
//! - the full calibration model on nearly degenerate pose sets (a verdict, not a wrong answer);
//! - star identification and plate solving of empty, tiny, duplicated, collinear, non-finite,
//!   off-image and 10,000-point centroid lists (a status, never a panic, bounded time).

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::time::Instant;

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
use boresight_plate::{Centroid, FovSearch, PlateParams, PlateSky, PlateSolver, PlateStatus};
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
                        // Documented f64 error ~1e-16 / spread^2 (attitude module docs); a
                        // factor 100 of margin, capped at pi.
                        let err = s.attitude.quaternion().angle_to(&truth);
                        worst = worst.max(err * separation * separation);
                        let bound = (1e-14 / (separation * separation)).min(3.2) + 1e-12;
                        assert!(err < bound, "sep {separation:e}: error {err:e} > {bound:e}");
                        // The covariance says how poorly the roll is known: its largest sigma
                        // is at least sigma / separation (1e-5 / separation, within 2), where
                        // the separation is resolved (above 1e-7 rad, see below).
                        let max_var = s.covariance.symmetric_eigenvalues().max();
                        assert!(
                            separation <= 1e-7 || max_var.sqrt() > 0.5 * 1e-5 / separation,
                            "sep {separation:e}"
                        );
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
fn adversarial_centroid_lists_give_a_status_in_bounded_time() {
    let db = small_database();
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(10_000);
    let on_image = |rng: &mut ChaCha8Rng| {
        star(
            rng.random_range(-0.08..0.08),
            rng.random_range(-0.08..0.08),
            1.0,
        )
    };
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
        (
            "a real field then 9,990 random points",
            real_field_then(&random, &db),
        ),
    ];
    for (name, stars) in &cases {
        let start = Instant::now();
        let id = solver.identify(stars, None).unwrap();
        let ms = start.elapsed().as_secs_f64() * 1e3;
        println!(
            "{name}: {:?} in {ms:.2} ms, {:?}",
            status(&id.outcome),
            id.diagnostics
        );
        match (name, &id.outcome) {
            (&"empty" | &"one" | &"two", Outcome::TooFewStars { .. }) => {}
            (&"empty" | &"one" | &"two", other) => panic!("{name}: {other:?}"),
            // Degenerate geometry never identifies.
            (&"a real field then 9,990 random points", Outcome::Solved(_)) => {}
            (&"a real field then 9,990 random points", other) => panic!("{name}: {other:?}"),
            (_, Outcome::Solved(_)) if *name != "10,000 points" => panic!("{name} solved"),
            _ => {}
        }
        // The documented bound: 56 triangles, 200 hypotheses, 200 stars (docs/starid.md).
        assert!(id.diagnostics.triangles <= 56 && id.diagnostics.hypotheses <= 200);
    }
    // Non-finite directions are refused with the star's index, not a panic.
    for bad in [f64::NAN, f64::INFINITY] {
        let mut stars = random[..5].to_vec();
        stars[3].direction = UnitVector::from_unit_unchecked(Vector3::new(bad, 0.0, 1.0));
        match solver.identify(&stars, None) {
            Err(StarIdError::BadMeasurement { index: 3, .. }) => {}
            other => panic!("{bad}: {other:?}"),
        }
    }
}

/// The catalogue stars within 4 degrees of the pole direction (0, 0, 1) of ICRS, seen by a
/// camera aligned with ICRS (noise-free), brightest first, then `noise` up to 10,000 points.
fn real_field_then(noise: &[MeasuredStar], db: &Database) -> Vec<MeasuredStar> {
    let _ = db;
    let catalog = Catalog::bundled().unwrap().filter_magnitude(5.5);
    let mut seen: Vec<(f64, MeasuredStar)> = catalog
        .stars()
        .iter()
        .filter_map(|s| {
            let v = s.direction.as_vector();
            (v.z > 0.0 && v.x.abs() < 0.08 * v.z && v.y.abs() < 0.08 * v.z)
                .then(|| (s.v_mag, star(v.x, v.y, v.z)))
        })
        .collect();
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<MeasuredStar> = seen.into_iter().map(|s| s.1).collect();
    assert!(out.len() >= 4, "{} stars", out.len());
    let fill = 10_000 - out.len();
    out.extend_from_slice(&noise[..fill]);
    out
}

fn status(outcome: &Outcome) -> &'static str {
    match outcome {
        Outcome::Solved(_) => "solved",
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
        let start = Instant::now();
        let s = solver.solve_centroids(centroids).unwrap();
        println!(
            "{name}: {:?} after {} trials in {:.2} ms",
            s.status,
            s.trials_tried,
            start.elapsed().as_secs_f64() * 1e3
        );
        if matches!(*name, "empty" | "one" | "two" | "non-finite") {
            assert_eq!(s.status, PlateStatus::TooFewStars, "{name}");
        }
        if matches!(*name, "duplicates" | "collinear") {
            assert_ne!(s.status, PlateStatus::Solved, "{name}");
        }
        // At most max_stars (100) centroids are used.
        assert!(s.used <= 100);
    }
}
