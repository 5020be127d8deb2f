//! Star identification on the real sky: the bundled catalogue to V 6.5, the paper's 5 degree
//! 1024 x 1024 px pinhole camera, 0.1 px centroid noise, random attitudes (seeded).
//!
//! The truth is simulated here independently of the solver: catalogue directions rotated by
//! a uniformly random attitude, projected through the pinhole, kept when on the image, with
//! Gaussian pixel noise, sorted by V.

use boresight_catalog::{Catalog, StarIndex};
use boresight_frames::{ARCSEC_PER_RAD, UnitVector};
use boresight_starid::{
    Basis, Database, DatabaseParams, FieldOfView, MeasuredStar, Prior, ReferenceStar, Solver,
    SolverParams,
};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const WIDTH: f64 = 1024.0;
const FOV_DEG: f64 = 5.0;
const NOISE_PX: f64 = 0.1;

struct Frame {
    truth: UnitQuaternion<f64>,
    stars: Vec<MeasuredStar>,
    hips: Vec<u32>,
}

fn focal_px() -> f64 {
    (WIDTH / 2.0) / (FOV_DEG.to_radians() / 2.0).tan()
}

fn simulate(index: &StarIndex, rng: &mut ChaCha8Rng) -> Frame {
    let mut normal = || rng.sample::<f64, _>(StandardNormal);
    let truth =
        UnitQuaternion::new_normalize(Quaternion::new(normal(), normal(), normal(), normal()));
    let f = focal_px();
    let axis = UnitVector::from_unit_unchecked(truth.inverse() * Vector3::z());
    let mut seen: Vec<(f64, MeasuredStar, u32)> = Vec::new();
    for i in index.cone(&axis, 4f64.to_radians()) {
        let star = &index.stars()[i];
        let v = truth * star.direction.as_vector();
        if v.z <= 0.0 {
            continue;
        }
        // Pixel position (x right, y down, origin at the top-left corner), then noise.
        let x = f * v.x / v.z + WIDTH / 2.0 + NOISE_PX * rng.sample::<f64, _>(StandardNormal);
        let y = f * v.y / v.z + WIDTH / 2.0 + NOISE_PX * rng.sample::<f64, _>(StandardNormal);
        if !(0.0..WIDTH).contains(&x) || !(0.0..WIDTH).contains(&y) {
            continue;
        }
        let direction = Vector3::new((x - WIDTH / 2.0) / f, (y - WIDTH / 2.0) / f, 1.0).normalize();
        let measured = MeasuredStar {
            direction: UnitVector::from_unit_unchecked(direction),
            sigma_rad: NOISE_PX / f,
            magnitude: Some(star.v_mag),
        };
        seen.push((star.v_mag, measured, star.hip));
    }
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    Frame {
        truth,
        stars: seen.iter().map(|s| s.1).collect(),
        hips: seen.iter().map(|s| s.2).collect(),
    }
}

/// The bundled catalogue to V 6.5 at 2025.0 and its database for the 5 degree camera.
fn real_sky() -> (StarIndex, Database) {
    let catalog = Catalog::bundled()
        .expect("the bundled catalogue")
        .filter_magnitude(6.5)
        .propagate_to(2025.0);
    let index = StarIndex::new(&catalog, 6.5);
    let stars: Vec<ReferenceStar> = index.stars().iter().map(ReferenceStar::from).collect();
    let field = FieldOfView::pinhole(WIDTH, WIDTH, FOV_DEG).expect("the field");
    let db = Database::build(&stars, DatabaseParams::new(field, 6.5)).expect("the database");
    (index, db)
}

#[test]
fn real_sky_frames_are_identified_with_no_false_solution() {
    let (index, db) = real_sky();
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2025);
    let (mut shown3, mut correct3, mut shown, mut correct, mut prior_correct) = (0, 0, 0, 0, 0);
    let (mut undetermined, mut undetermined3, mut prior_undetermined) = (0, 0, 0);
    for _ in 0..1000 {
        let frame = simulate(&index, &mut rng);
        let n = frame.stars.len();
        let truth_prior = Prior {
            attitude: boresight_frames::Rotation::from_quaternion_unchecked(
                UnitQuaternion::from_scaled_axis(Vector3::new(0.02, -0.03, 0.01)) * frame.truth,
            ),
            radius_rad: 3f64.to_radians(),
        };
        for (prior, counter) in [
            (None, &mut correct),
            (Some(&truth_prior), &mut prior_correct),
        ] {
            let id = solver.identify(&frame.stars, prior).unwrap();
            // Solved, or identified with an attitude looser than the stated accuracy.
            let Some(sol) = id.identified() else { continue };
            // Never a wrong star, whatever the frame: a false solution fails the test.
            for m in &sol.matched {
                assert_eq!(frame.hips[m.measured], m.hip, "false identification");
            }
            let e = (sol.attitude.quaternion() * frame.truth.inverse()).scaled_axis();
            // The definition of correct: boresight within 36 arcsec, rotation about
            // it within 0.1 degree.
            let is_correct =
                e.x.hypot(e.y) * ARCSEC_PER_RAD <= 36.0 && e.z.abs().to_degrees() <= 0.1;
            assert!(n >= 3 && (n > 3 || sol.basis == Basis::UniqueTriangle));
            if id.solution().is_none() {
                // Undetermined: its sigma is past the stated accuracy (120 arcsec of roll or
                // 12 of boresight), and the error it flags stays within 4 of its sigmas.
                let roll_sigma = sol.roll_sigma_rad();
                assert!(
                    roll_sigma > SolverParams::default().max_roll_sigma_rad
                        || sol.boresight_sigma_rad()
                            > SolverParams::default().max_boresight_sigma_rad
                );
                assert!(
                    e.z.abs() <= 4.0 * roll_sigma,
                    "undetermined roll error {:.1} arcsec, sigma {:.1}",
                    e.z.abs() * ARCSEC_PER_RAD,
                    roll_sigma * ARCSEC_PER_RAD
                );
                if prior.is_none() {
                    undetermined += 1;
                    undetermined3 += usize::from(n == 3);
                } else {
                    prior_undetermined += 1;
                }
                continue;
            }
            if is_correct {
                *counter += 1;
                if n == 3 && prior.is_none() {
                    correct3 += 1;
                }
            }
        }
        shown += usize::from(n >= 3);
        shown3 += usize::from(n == 3);
    }
    // About 85 % of frames show 3 or more stars and 14 % exactly 3 (measured: 857 and 132
    // of 1,000 with another seed). The targets: 99.5 % of frames with 3 or more stars and
    // 99 % of those with exactly 3, in both modes, counting the frames identified with a
    // flagged (undetermined) attitude, whose stars are right; at most 1 % so flagged.
    // Measured with this seed: 848 of 854 solved and correct, 6 undetermined (3 or 4 close
    // stars, roll sigma 157 to 316 arcsec; 5 of them 3-star frames), the same with the prior.
    eprintln!(
        "{correct} of {shown} solved and correct, {undetermined} undetermined; 3 stars: \
         {correct3} of {shown3} and {undetermined3}; prior: {prior_correct} and \
         {prior_undetermined}"
    );
    assert!(
        shown > 800 && shown3 > 100,
        "{shown} frames with >= 3 stars, {shown3} with 3"
    );
    assert!(
        (correct + undetermined) as f64 >= 0.995 * shown as f64,
        "{correct} of {shown} correct, {undetermined} undetermined"
    );
    assert!(
        (prior_correct + prior_undetermined) as f64 >= 0.995 * shown as f64,
        "prior: {prior_correct} of {shown}"
    );
    assert!(
        undetermined as f64 <= 0.01 * shown as f64,
        "{undetermined} of {shown} undetermined"
    );
    assert!(
        (correct3 + undetermined3) as f64 >= 0.99 * shown3 as f64,
        "3 stars: {correct3} of {shown3}, {undetermined3} undetermined"
    );
}

/// Two real stars and one false detection are never solved: three centroids have no star to
/// verify a triangle, so a unique triangle is their only test, and at a widened noise level it
/// meets a wrong catalogue triangle often enough to matter (the noise search at x10 solved 72
/// of 2,065 such frames of the `beyond` campaign, every one wrong). Any solution here is
/// wrong: the frame holds only two stars.
#[test]
fn two_stars_and_a_false_detection_are_never_solved() {
    let (index, db) = real_sky();
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let f = focal_px();
    let (mut tried, mut solved) = (0, 0);
    while tried < 2000 {
        let frame = simulate(&index, &mut rng);
        if frame.stars.len() < 2 {
            continue;
        }
        let mut stars = frame.stars[..2].to_vec();
        // The false detection: anywhere on the image, as bright as the two real stars or
        // fainter, put between them or after them in brightness order.
        let (x, y) = (rng.random_range(0.0..WIDTH), rng.random_range(0.0..WIDTH));
        let direction = Vector3::new((x - WIDTH / 2.0) / f, (y - WIDTH / 2.0) / f, 1.0).normalize();
        let faintest = stars[1].magnitude.unwrap_or(6.5);
        let false_star = MeasuredStar {
            direction: UnitVector::from_unit_unchecked(direction),
            sigma_rad: NOISE_PX / f,
            magnitude: Some(faintest + rng.random_range(-0.5..1.0)),
        };
        stars.push(false_star);
        stars.sort_by(|a, b| {
            a.magnitude
                .unwrap_or(0.0)
                .total_cmp(&b.magnitude.unwrap_or(0.0))
        });
        tried += 1;
        let id = solver.identify(&stars, None).unwrap();
        solved += usize::from(id.identified().is_some());
    }
    assert_eq!(
        solved, 0,
        "{solved} of {tried} two-star frames solved (wrongly)"
    );
}
