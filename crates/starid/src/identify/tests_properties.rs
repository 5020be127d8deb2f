//! Properties of the identification that the frame tests in `tests.rs` left open (found by
//! mutation testing, docs/testing.md): the input checks and their star index, the parameters
//! and counters reported, the noise levels and triangles searched, the query and frame
//! budgets, the prior cone, handedness and magnitude gates, the false-match and unseen-star
//! rules, the interpretations, and the residuals, each against the simulated truth, a brute
//! force count or the documented definition.

use nalgebra::Vector3;
use rand::SeedableRng;

use super::tests::{SIGMA, database, sky};
use super::*;
use crate::{ReferenceStar, StarIdError};

/// Five stars in a 2 degree patch about the boresight (the field is 8 degrees).
fn patch() -> Vec<MeasuredStar> {
    [
        [0.0, 0.0],
        [0.01, 0.004],
        [-0.008, 0.012],
        [0.015, -0.011],
        [-0.013, -0.009],
    ]
    .iter()
    .map(|p| MeasuredStar {
        direction: UnitVector::from_unit_unchecked(Vector3::new(p[0], p[1], 1.0).normalize()),
        sigma_rad: SIGMA,
        magnitude: None,
    })
    .collect()
}

#[test]
fn the_solver_reports_the_parameters_it_was_given() {
    let db = database(&sky(200, 3));
    let params = SolverParams {
        max_triangle_stars: 5,
        match_gate_chi2: 9.0,
        max_stars: 17,
        ..SolverParams::default()
    };
    let solver = Solver::new(&db, params).unwrap();
    assert_eq!(*solver.params(), params);
    assert_ne!(params, SolverParams::default());
}

/// A change that spoils one star.
type Spoil<'a> = &'a dyn Fn(&mut MeasuredStar);

#[test]
fn each_bad_measurement_is_refused_with_its_index() {
    // Oracle: the documented input contract of `Solver::identify`: a direction that is not a
    // finite unit vector (to 1e-9), a sigma that is not finite and positive, a non-finite
    // magnitude, a prior radius that is not finite and non-negative are errors naming the
    // star (or the field); anything else is an outcome.
    let db = database(&sky(200, 3));
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let good = patch();
    assert!(solver.identify(&good, None).is_ok());
    let with = |index: usize, f: Spoil| {
        let mut stars = good.clone();
        f(&mut stars[index]);
        stars
    };
    let z = Vector3::z();
    let bad: [(usize, Spoil, &str); 8] = [
        (
            2,
            &|s| s.direction = UnitVector::from_unit_unchecked(z * 2.0),
            "direction",
        ),
        (
            3,
            &|s| s.direction = UnitVector::from_unit_unchecked(z * (1.0 - 1e-6)),
            "direction",
        ),
        (
            1,
            &|s| s.direction = UnitVector::from_unit_unchecked(z * f64::NAN),
            "direction",
        ),
        (4, &|s| s.sigma_rad = 0.0, "sigma_rad"),
        (0, &|s| s.sigma_rad = f64::INFINITY, "sigma_rad"),
        (2, &|s| s.sigma_rad = f64::NAN, "sigma_rad"),
        (3, &|s| s.magnitude = Some(f64::INFINITY), "magnitude"),
        (1, &|s| s.magnitude = Some(f64::NAN), "magnitude"),
    ];
    for (index, f, what) in bad {
        match solver.identify(&with(index, f), None) {
            Err(StarIdError::BadMeasurement { index: i, reason }) => {
                assert_eq!(i, index, "{what}");
                assert!(reason.starts_with(what), "{what}: {reason}");
            }
            other => panic!("{what} at {index}: {other:?}"),
        }
    }
    // Within the 1e-9 tolerance of a unit vector: accepted.
    let near = with(2, &|s| {
        s.direction = UnitVector::from_unit_unchecked(s.direction.as_vector() * (1.0 + 1e-12))
    });
    assert!(solver.identify(&near, None).is_ok());
    let attitude = Rotation::from_quaternion_unchecked(nalgebra::UnitQuaternion::identity());
    for radius_rad in [-1e-3, f64::INFINITY, f64::NAN] {
        let prior = Prior {
            attitude,
            radius_rad,
        };
        assert!(
            matches!(
                solver.identify(&good, Some(&prior)),
                Err(StarIdError::InvalidParameter {
                    name: "prior.radius_rad",
                    ..
                })
            ),
            "radius {radius_rad}"
        );
    }
    for radius_rad in [0.0, 0.1] {
        let prior = Prior {
            attitude,
            radius_rad,
        };
        assert!(solver.identify(&good, Some(&prior)).is_ok());
    }
}

#[test]
fn stars_past_max_stars_are_neither_checked_nor_used() {
    let db = database(&sky(200, 3));
    let params = SolverParams {
        max_stars: 4,
        ..SolverParams::default()
    };
    let mut solver = Solver::new(&db, params).unwrap();
    let mut stars = patch();
    stars[4].sigma_rad = -1.0;
    let id = solver.identify(&stars, None).unwrap();
    assert_eq!(id.diagnostics.stars_used, 4);
    let id = solver.identify(&stars[..3], None).unwrap();
    assert_eq!(id.diagnostics.stars_used, 3);
    let id = solver.identify(&stars[..2], None).unwrap();
    assert_eq!(id.diagnostics.stars_used, 2);
    assert_eq!(id.outcome, Outcome::TooFewStars { stars: 2 });
}

#[test]
fn an_unmatched_frame_searches_every_noise_level() {
    // Oracle: the documented search, scale 1, s, s^2, ... capped at `max_noise_scale`:
    // `1 + ceil(ln(max) / ln(s))` levels when nothing solves and the hypothesis budget is
    // not spent. The frame is a patch of a sky of 20 stars, whose catalogue triangles are too
    // few for its triangles (sides under 2 degrees) to meet one: no hypothesis, so every
    // level is searched; three stars are searched at the given sigmas only.
    let stars = sky(20, 11);
    let db = database(&stars);
    let frame = patch();
    for (step, max) in [(2.5, 10.0), (2.0, 10.0), (3.0, 9.0), (2.5, 1.0)] {
        let params = SolverParams {
            noise_step: step,
            max_noise_scale: max,
            ..SolverParams::default()
        };
        let mut solver = Solver::new(&db, params).unwrap();
        let expected = 1 + (f64::ln(max) / f64::ln(step) - 1e-9).ceil() as u32;
        let id = solver.identify(&frame, None).unwrap();
        assert_eq!(id.outcome, Outcome::NoMatch);
        assert_eq!(id.diagnostics.hypotheses, 0);
        assert_eq!(
            id.diagnostics.noise_levels, expected,
            "step {step}, max {max}"
        );
        // Every level looks up all C(5, 3) = 10 triangles of the frame.
        assert_eq!(id.diagnostics.triangles, 10 * expected);
        assert_eq!(id.diagnostics.best, None);
        let id = solver.identify(&frame[..3], None).unwrap();
        assert_eq!(id.diagnostics.noise_levels, 1, "three stars");
    }
}

/// `twin_sky`'s frame of the base copy (three stars, with magnitudes unless `mags` is false)
/// and a false detection between them, where the sky has no star.
fn twin_frame_with_a_false_star(mags: bool) -> (Vec<MeasuredStar>, Vec<u32>, Vec<ReferenceStar>) {
    let (stars, base, _) = super::tests::twin_sky();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let (mut measured, hips) = super::tests::observe(&stars, &base, &mut rng, false);
    assert_eq!(measured.len(), 3);
    measured.push(MeasuredStar {
        direction: UnitVector::from_unit_unchecked(Vector3::new(0.02, -0.015, 1.0).normalize()),
        sigma_rad: SIGMA,
        magnitude: Some(4.5),
    });
    if !mags {
        for m in &mut measured {
            m.magnitude = None;
        }
    }
    (measured, hips, stars)
}

#[test]
fn accept_unverified_unique_solves_a_lone_triangle_beside_a_false_star() {
    // Oracle: the simulated truth. Three true stars and one false detection: nothing verifies
    // the triangle (no catalogue star to predict), so by default the frame is refused as
    // `Unverified`; with `accept_unverified_unique` its one interpretation is the solution
    // (basis `UniqueTriangle`, the three true stars, the false one unmatched). Without
    // magnitudes the two copies of the triangle are two interpretations: never a solution.
    let (measured, hips, stars) = twin_frame_with_a_false_star(true);
    let (_, base, _) = super::tests::twin_sky();
    let db = database(&stars);
    let mut strict = Solver::new(&db, SolverParams::default()).unwrap();
    let id = strict.identify(&measured, None).unwrap();
    assert!(id.identified().is_none(), "{:?}", id.outcome);
    assert_eq!(
        id.diagnostics.best.map(|b| b.rejection),
        Some(Rejection::Unverified)
    );
    let params = SolverParams {
        accept_unverified_unique: true,
        ..SolverParams::default()
    };
    let mut lenient = Solver::new(&db, params).unwrap();
    let id = lenient.identify(&measured, None).unwrap();
    let sol = id
        .identified()
        .unwrap_or_else(|| panic!("{:?}", id.outcome));
    assert_eq!(sol.basis, Basis::UniqueTriangle);
    assert_eq!(sol.false_match_probability, None);
    assert_eq!(sol.matched.len(), 3);
    for m in &sol.matched {
        assert!(m.measured < 3, "the false star matched: {m:?}");
        assert_eq!(hips[m.measured], m.hip);
    }
    // Three stars 2 degrees apart with 1 arcsec noise: within 1e-3 rad (the roll).
    assert!(sol.attitude.quaternion().angle_to(&base) < 1e-3);
    assert_eq!(id.diagnostics.interpretations, 1);

    let (measured, _, _) = twin_frame_with_a_false_star(false);
    for solver in [&mut strict, &mut lenient] {
        let id = solver.identify(&measured, None).unwrap();
        let Outcome::Ambiguous { candidates } = &id.outcome else {
            panic!("expected ambiguous, got {:?}", id.outcome);
        };
        assert_eq!(candidates.len(), 2);
        assert_eq!(id.diagnostics.interpretations, 2);
    }
    // The three stars alone: the refusal is `NotUnique`, on the first interpretation.
    let id = strict.identify(&measured[..3], None).unwrap();
    let Outcome::Ambiguous { candidates } = &id.outcome else {
        panic!("expected ambiguous, got {:?}", id.outcome);
    };
    let best = id.diagnostics.best.expect("a refused candidate");
    assert_eq!(best.rejection, Rejection::NotUnique);
    assert_eq!(best.hips, candidates[0].matched.map(|m| m.hip));
}

#[test]
fn rejection_names_are_the_snake_case_of_the_variants() {
    // Oracle: the variant's own name (its Debug text) in snake_case, and no two alike.
    let all = [
        Rejection::NoVerifyingStar,
        Rejection::FalseMatchProbability,
        Rejection::UnseenStars,
        Rejection::NotUnique,
        Rejection::Unverified,
    ];
    let mut names: Vec<&str> = Vec::new();
    for r in all {
        let mut snake = String::new();
        for (i, c) in format!("{r:?}").chars().enumerate() {
            if c.is_ascii_uppercase() && i > 0 {
                snake.push('_');
            }
            snake.push(c.to_ascii_lowercase());
        }
        assert_eq!(r.as_str(), snake);
        assert!(!names.contains(&r.as_str()));
        names.push(r.as_str());
    }
}

#[test]
fn the_sigmas_of_a_solution_are_those_of_its_covariance() {
    // Oracle: the definitions, on a covariance whose axes differ (rad^2): the boresight sigma
    // is the root sum square of the x and y tilts, the roll sigma that of z; 1e-15 relative.
    let covariance = nalgebra::Matrix3::new(
        4e-10, 1e-11, 2e-11, //
        1e-11, 9e-10, 3e-11, //
        2e-11, 3e-11, 2.5e-9,
    );
    let solution = Solution {
        attitude: Rotation::from_quaternion_unchecked(nalgebra::UnitQuaternion::identity()),
        covariance,
        matched: Vec::new(),
        basis: Basis::Verified,
        false_match_probability: None,
        residual_rms_rad: 0.0,
        residual_chi2: 0.0,
        noise_scale: 1.0,
        predicted_bright: 0,
        unseen_bright: 0,
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b;
    assert!(close(solution.boresight_sigma_rad(), 13e-10f64.sqrt()));
    assert!(close(solution.roll_sigma_rad(), 5e-5));
    let id = Identification {
        outcome: Outcome::Undetermined(solution.clone()),
        diagnostics: Diagnostics::default(),
    };
    assert_eq!(id.identified(), Some(&solution));
    assert_eq!(id.solution(), None);
}

#[test]
fn a_triangle_as_long_as_the_database_holds_is_looked_up() {
    // Oracle: the geometry put in. A sky of three stars whose longest side is 1e-6 rad
    // under the database's longest (7.07 degrees for the 8 degree field), observed without
    // noise: the triangle is in the database and its query must be made (the skip is for
    // sides beyond the longest plus the query's half width, about 3e-5 rad here), so the
    // frame is solved as its unique triangle.
    let db0 = database(&sky(20, 11));
    let long = db0.max_triangle_side_rad() - 1e-6;
    let camera = [
        Vector3::new((-long / 2.0).sin(), 0.0, (-long / 2.0).cos()),
        Vector3::new((long / 2.0).sin(), 0.0, (long / 2.0).cos()),
        Vector3::new(0.0, 0.035, 1.0).normalize(),
    ];
    let truth = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(0.4, 0.9, -0.2));
    let stars: Vec<ReferenceStar> = camera
        .iter()
        .enumerate()
        .map(|(i, c)| ReferenceStar {
            hip: 100 + i as u32,
            direction: UnitVector::from_unit_unchecked(truth.inverse() * c),
            v_mag: 3.0 + i as f64,
        })
        .collect();
    let db = database(&stars);
    assert!((crate::database::separation(&camera[0], &camera[1]) - long).abs() < 1e-12);
    let frame: Vec<MeasuredStar> = camera
        .iter()
        .zip(&stars)
        .map(|(c, s)| MeasuredStar {
            direction: UnitVector::from_unit_unchecked(*c),
            sigma_rad: SIGMA,
            magnitude: Some(s.v_mag),
        })
        .collect();
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let id = solver.identify(&frame, None).unwrap();
    let sol = id
        .identified()
        .unwrap_or_else(|| panic!("{:?}", id.diagnostics));
    assert_eq!(sol.basis, Basis::UniqueTriangle);
    for m in &sol.matched {
        assert_eq!(m.hip, 100 + m.measured as u32);
    }
    assert!(sol.attitude.quaternion().angle_to(&truth) < 1e-6);
}

#[test]
fn the_candidates_counted_are_the_database_triangles_in_the_query_box() {
    // Oracle: brute force over every database triangle. For a three-star frame (one level,
    // one query) `tree_candidates` is the number of catalogue triangles whose sorted sides
    // are each within the measured triangle's half width of its sorted sides; the tree
    // stores sides as f32, so triangles within 1e-7 rad of the box's edge may go either way.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
    let params = SolverParams::default();
    let mut frames = 0;
    let mut counted = 0;
    while frames < 10 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 3 {
            continue;
        }
        let frame = &measured[..3];
        let Some(tri) = super::triangle::MeasuredTriangle::new(frame, [0, 1, 2], &params) else {
            continue;
        };
        if tri.sorted[2] >= db.max_triangle_side_rad() {
            continue;
        }
        frames += 1;
        let (mut inside, mut near) = (0u32, 0u32);
        for id in 0..db.stats().triangles as u32 {
            let t = db.triangle(id).unwrap();
            let d = |k: usize| *db.direction(t[k]).unwrap().as_vector();
            let mut sides = [
                crate::database::separation(&d(1), &d(2)),
                crate::database::separation(&d(0), &d(2)),
                crate::database::separation(&d(0), &d(1)),
            ];
            sides.sort_by(f64::total_cmp);
            let off = (0..3)
                .map(|k| (sides[k] - tri.sorted[k]).abs())
                .fold(0.0, f64::max);
            if off <= tri.half_width - 1e-7 {
                inside += 1;
            } else if off <= tri.half_width + 1e-7 {
                near += 1;
            }
        }
        let id = solver.identify(frame, None).unwrap();
        let got = id.diagnostics.tree_candidates;
        assert!(
            (inside..=inside + near).contains(&got),
            "{got} candidates, brute force {inside} (+{near} on the edge)"
        );
        assert_eq!(id.diagnostics.triangles, 1);
        counted += got;
    }
    assert!(counted >= 10, "{counted} candidates in 10 frames");
}

#[test]
fn the_frame_budget_holds_when_the_hypotheses_do_not_stop_the_search() {
    // Oracle: the stated budget (issue 15), as in `an_unselective_tolerance_stays_within_
    // the_frame_budget`, but with the magnitude gate so tight that almost no correspondence
    // becomes a hypothesis and `max_hypotheses` unbounded: only the count of catalogue
    // triangles can stop the frame. The unselective queries of 56 triangles hold far more
    // than the budget, so the budget is reached and not exceeded.
    use super::solver::{MAX_CANDIDATES_PER_FRAME, MAX_CANDIDATES_PER_QUERY};
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let truth = super::tests::random_attitude(&mut rng);
    let (mut measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
    assert!(measured.len() >= 8, "{}", measured.len());
    let params = SolverParams {
        magnitude_tolerance: Some(1e-9),
        max_hypotheses: usize::MAX,
        max_noise_scale: 1.0,
        ..SolverParams::default()
    };
    let mut solver = Solver::new(&db, params).unwrap();
    // Magnitudes off by a different amount for each star: no pairwise difference agrees
    // with the catalogue's to 1e-9, not even the true triangle's.
    for (k, m) in measured.iter_mut().enumerate() {
        m.sigma_rad = 1e-3;
        m.magnitude = m.magnitude.map(|v| v + 0.1 * k as f64);
    }
    let id = solver.identify(&measured, None).unwrap();
    let held = id.diagnostics.tree_candidates as usize;
    let budget = MAX_CANDIDATES_PER_FRAME as usize;
    assert!(
        (budget..=budget + MAX_CANDIDATES_PER_QUERY).contains(&held),
        "{:?}",
        id.diagnostics
    );
}

#[test]
fn the_hypotheses_are_counted_verified_and_bounded() {
    // Oracle: the simulated truth and the documented counters. Frames of 4 or more stars:
    // every hypothesis is verified, a solution comes from at least one, and its false-match
    // probability is that of a binomial tail over finitely many stars, so strictly positive
    // (and at most the 1e-3 accepted). A mirrored frame with 1e-3 rad sigmas and no
    // magnitudes gates far more correspondences than `max_hypotheses`, and exactly that many
    // are examined.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
    let mut solved = 0;
    for _ in 0..40 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 4 {
            continue;
        }
        let id = solver.identify(&measured, None).unwrap();
        let d = id.diagnostics;
        assert_eq!(d.verifications, d.hypotheses, "{d:?}");
        let Some(sol) = id.solution() else { continue };
        solved += 1;
        assert!(d.hypotheses >= 1 && d.interpretations == 1, "{d:?}");
        let p = sol.false_match_probability.expect("verified");
        assert!(p > 0.0 && p <= 1e-3, "false-match probability {p}");
        let id = solver.identify(&measured[..3], None).unwrap();
        assert_eq!(id.diagnostics.verifications, 0);
    }
    assert!(solved >= 10, "{solved} solved");
    for max_hypotheses in [3, 10] {
        let params = SolverParams {
            max_hypotheses,
            magnitude_tolerance: None,
            ..SolverParams::default()
        };
        let mut solver = Solver::new(&db, params).unwrap();
        let mut measured = Vec::new();
        while measured.len() < 6 {
            let truth = super::tests::random_attitude(&mut rng);
            measured = super::tests::observe(&stars, &truth, &mut rng, true).0;
        }
        for m in &mut measured {
            m.sigma_rad = 1e-3;
        }
        let id = solver.identify(&measured, None).unwrap();
        assert_eq!(
            id.diagnostics.hypotheses as usize, max_hypotheses,
            "{:?}",
            id.diagnostics
        );
    }
}

#[test]
fn a_prior_cone_that_excludes_the_truth_excludes_its_solution() {
    // Oracle: the simulated truth and the contract of `Prior` (the attitude is within
    // `radius_rad` of the prediction). The prediction is the truth rolled 1e-3 rad about the
    // boresight: with a radius of 2e-3 the frame is solved near the truth; with 5e-4 the
    // truth is outside the cone and no solution may be returned. (The roll moves the stars
    // at most 7e-5 rad in the 8 degree field, within every star's own cone: only the
    // attitude's angle to the prediction can refuse it.)
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
    let mut frames = 0;
    while frames < 10 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 4 {
            continue;
        }
        frames += 1;
        let predicted = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::z() * 1e-3) * truth;
        let prior = |radius_rad| Prior {
            attitude: Rotation::from_quaternion_unchecked(predicted),
            radius_rad,
        };
        let id = solver.identify(&measured, Some(&prior(2e-3))).unwrap();
        let sol = id
            .solution()
            .unwrap_or_else(|| panic!("{:?}", id.diagnostics));
        assert!(sol.attitude.quaternion().angle_to(&truth) < 1e-4);
        let id = solver.identify(&measured, Some(&prior(5e-4))).unwrap();
        assert!(
            id.identified().is_none(),
            "solved outside its cone: {:?}",
            id.outcome
        );
    }
}

#[test]
fn a_frame_showing_every_star_to_its_limit_leaves_no_bright_star_unseen() {
    // Oracle: the simulated truth. The frames show every catalogue star in the field brighter
    // than V 5 (a detection limit) and none fainter: a star brighter than the faintest
    // matched less the 0.5 mag margin is one the frame shows, so no solution may count one
    // unseen, while the fainter stars the frame does not show must not count as bright.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(47);
    let (mut solved, mut bright) = (0, 0);
    for _ in 0..60 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        let shown: Vec<MeasuredStar> = measured
            .into_iter()
            .filter(|m| m.magnitude.is_some_and(|v| v < 5.0))
            .collect();
        if shown.len() < 4 {
            continue;
        }
        let id = solver.identify(&shown, None).unwrap();
        let Some(sol) = id.identified() else { continue };
        solved += 1;
        assert_eq!(sol.unseen_bright, 0, "{sol:?}");
        bright += sol.predicted_bright;
    }
    assert!(solved >= 20, "{solved} solved");
    assert!(bright >= 20, "{bright} bright stars predicted");
}

#[test]
fn one_bright_star_missing_from_a_rich_frame_is_allowed() {
    // Oracle: the simulated truth and the documented allowance: a predicted bright star is
    // missing with probability `unseen_miss_probability` (0.2), and a verified candidate is
    // refused only when as many unseen would happen with probability below 1e-3; one unseen
    // star among n bright has probability 1 - 0.8^n, far above. Frames of 8 or more stars
    // without their fourth brightest (the brightest three stay for the first triangle) are
    // all identified, and those whose missing star is predicted bright count it unseen.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(53);
    let (mut tried, mut solved, mut one_unseen) = (0, 0, 0);
    for _ in 0..150 {
        let truth = super::tests::random_attitude(&mut rng);
        let (mut measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 8 {
            continue;
        }
        measured.remove(3);
        tried += 1;
        let id = solver.identify(&measured, None).unwrap();
        let Some(sol) = id.identified() else { continue };
        solved += 1;
        assert!(sol.unseen_bright <= 1, "{sol:?}");
        one_unseen += sol.unseen_bright;
    }
    assert!(tried >= 20, "{tried} frames");
    assert!(solved * 100 >= tried * 99, "{solved} of {tried} identified");
    assert!(
        one_unseen >= 10,
        "{one_unseen} frames counted their missing star"
    );
}

#[test]
fn frames_of_random_centroids_are_never_solved() {
    // Oracle: the simulated truth (no frame shows the sky) and the false-match rule (a
    // verified hypothesis is accepted only when a wrong one would verify as well with
    // probability below 1e-3). Forty centroids uniform in the field with a 1e-3 rad sigma:
    // the gates are wide (about a tenth of the field's area for the 37 free centroids), so
    // wrong hypotheses match stars by chance, and the rule must refuse them: no solution in
    // 20 frames (expected at most 0.02).
    use rand::RngExt;
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(61);
    let half = db.field().tan_half_x().min(db.field().tan_half_y());
    let mut matched_by_chance = 0;
    for _ in 0..20 {
        let frame: Vec<MeasuredStar> = (0..40)
            .map(|_| {
                let (x, y): (f64, f64) =
                    (rng.random_range(-half..half), rng.random_range(-half..half));
                MeasuredStar {
                    direction: UnitVector::from_unit_unchecked(Vector3::new(x, y, 1.0).normalize()),
                    sigma_rad: 1e-3,
                    magnitude: None,
                }
            })
            .collect();
        let id = solver.identify(&frame, None).unwrap();
        assert!(
            id.identified().is_none(),
            "random frame solved: {:?}",
            id.diagnostics
        );
        if id.diagnostics.best.is_some_and(|b| b.matched > 0) {
            matched_by_chance += 1;
        }
    }
    // The test has teeth only if wrong hypotheses did match stars by chance.
    assert!(
        matched_by_chance >= 10,
        "{matched_by_chance} frames matched by chance"
    );
}

#[test]
fn a_verified_frame_missing_its_bright_stars_is_refused() {
    // Oracle: the simulated truth, as `a_frame_missing_the_bright_stars_it_predicts_is_refused`
    // but with four stars shown, so that the candidate is verified (by the fourth) and the
    // binomial rule decides. The true attitude predicts at least six stars brighter by more
    // than a magnitude, none observed; told that a bright star is missing with probability
    // 0.05, four or more unseen of six or more have probability under 1e-4, below the 1e-3
    // accepted. (Some of the six may fall outside the inset field, or the brightest shown
    // star count as bright, so the rule is asserted on most frames, not all.)
    let stars = sky(4000, 1);
    let db = database(&stars);
    let params = SolverParams {
        unseen_miss_probability: 0.05,
        ..SolverParams::default()
    };
    let mut solver = Solver::new(&db, params).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(67);
    let (mut tried, mut identified) = (0, 0);
    for _ in 0..800 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 10 {
            continue;
        }
        let Some((faint, _)) = super::tests::faint_with_bright_unseen(&measured, 4) else {
            continue;
        };
        tried += 1;
        let id = solver.identify(faint, None).unwrap();
        if id.identified().is_some() {
            identified += 1;
        }
    }
    assert!(tried >= 5, "{tried} frames");
    assert!(
        identified * 5 <= tried,
        "{identified} of {tried} identified"
    );
}

#[test]
fn the_magnitude_gate_holds_at_its_tolerance() {
    // Oracle: the definition of `magnitude_tolerance` (1 mag: the largest accepted difference
    // between measured and catalogue pairwise magnitude differences) on `twin_sky`'s
    // three-star frame, searched at the given sigmas only. One star 0.5 mag off: the true
    // triangle passes (its copy, off by 2.5, does not), solved; 1.5 mag off: both fail.
    let (stars, base, _) = super::tests::twin_sky();
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(71);
    let (measured, hips) = super::tests::observe(&stars, &base, &mut rng, false);
    for (offset, solves) in [(0.5, true), (1.5, false)] {
        let mut frame = measured.clone();
        frame[0].magnitude = frame[0].magnitude.map(|m| m + offset);
        let id = solver.identify(&frame, None).unwrap();
        match id.identified() {
            Some(sol) if solves => {
                for m in &sol.matched {
                    assert_eq!(hips[m.measured], m.hip);
                }
            }
            None if !solves => assert_eq!(id.outcome, Outcome::NoMatch),
            other => panic!("offset {offset}: {other:?}"),
        }
    }
}

#[test]
fn a_mirrored_three_star_frame_is_refused_by_its_handedness() {
    // Oracle: the geometry put in. A sky of one triangle (sides 1.1, 1.7 and 2.3 degrees):
    // its mirror image has the same sides, so for three stars, where nothing else verifies,
    // the sign of the triple product is the only test, and the mirrored frame must not be
    // solved while the true one is.
    let camera = [
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(0.03, 0.01, 1.0),
        Vector3::new(-0.01, 0.025, 1.0),
    ]
    .map(|v| v.normalize());
    let truth = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(-0.7, 0.2, 1.3));
    let stars: Vec<ReferenceStar> = camera
        .iter()
        .enumerate()
        .map(|(i, c)| ReferenceStar {
            hip: 200 + i as u32,
            direction: UnitVector::from_unit_unchecked(truth.inverse() * c),
            v_mag: 4.0,
        })
        .collect();
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let frame = |mirror: f64| -> Vec<MeasuredStar> {
        camera
            .iter()
            .map(|c| MeasuredStar {
                direction: UnitVector::from_unit_unchecked(Vector3::new(mirror * c.x, c.y, c.z)),
                sigma_rad: SIGMA,
                magnitude: Some(4.0),
            })
            .collect()
    };
    let id = solver.identify(&frame(1.0), None).unwrap();
    let sol = id
        .identified()
        .unwrap_or_else(|| panic!("{:?}", id.outcome));
    assert!(sol.attitude.quaternion().angle_to(&truth) < 1e-6);
    let id = solver.identify(&frame(-1.0), None).unwrap();
    assert_eq!(id.outcome, Outcome::NoMatch);
}

#[test]
fn a_prior_cone_that_just_holds_the_truth_still_solves() {
    // Oracle: the simulated truth. The prediction is the truth tilted 1e-3 rad about camera
    // x, the radius 1e-3 + 1.5e-5: the truth is inside the cone. Each star's own cone is the
    // radius plus 5 sigma (2.5e-5), and a tilt moves the stars of the 8 degree field by
    // 0.9976e-3 to 1e-3: inside. The frames (8 stars or more: an attitude good to a few
    // microradians about x) are solved near the truth.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(73);
    let (mut tried, mut solved) = (0, 0);
    while tried < 10 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 8 {
            continue;
        }
        tried += 1;
        let predicted = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::x() * 1e-3) * truth;
        let prior = Prior {
            attitude: Rotation::from_quaternion_unchecked(predicted),
            radius_rad: 1e-3 + 1.5e-5,
        };
        let id = solver.identify(&measured, Some(&prior)).unwrap();
        if let Some(sol) = id.solution() {
            assert!(sol.attitude.quaternion().angle_to(&truth) < 1e-4);
            solved += 1;
        }
    }
    assert!(solved >= 9, "{solved} of {tried} solved inside the cone");
}

#[test]
fn hypotheses_of_one_attitude_are_one_interpretation() {
    // Oracle: the simulated truth. With a false-match bound no verification can meet
    // (1e-300), every triangle of a frame's true stars is a hypothesis of the same attitude
    // (within 1e-3 rad: 1 arcsec noise); they are one interpretation, so with
    // `accept_unverified_unique` the frame is solved as a unique triangle of true stars.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let params = SolverParams {
        false_match_probability: 1e-300,
        accept_unverified_unique: true,
        ..SolverParams::default()
    };
    let mut solver = Solver::new(&db, params).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(79);
    let (mut tried, mut solved) = (0, 0);
    while tried < 10 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, hips) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 5 {
            continue;
        }
        tried += 1;
        let id = solver.identify(&measured, None).unwrap();
        let d = id.diagnostics;
        let Some(sol) = id.identified() else { continue };
        solved += 1;
        assert!(d.hypotheses >= 2 && d.interpretations == 1, "{d:?}");
        assert_eq!(sol.basis, Basis::UniqueTriangle);
        for m in &sol.matched {
            assert_eq!(hips[m.measured], m.hip);
        }
    }
    assert!(solved >= 8, "{solved} of {tried} solved");
}

#[test]
fn the_residual_rms_is_that_of_the_noise_put_in() {
    // Oracle: the simulated truth. Centroids with 1 arcsec (SIGMA) noise on each of two axes:
    // the angle between a matched measured and catalogue direction has a mean square of
    // 2 sigma^2 less the attitude's share (3 of the 2n degrees of freedom), so the RMS of
    // a frame is near 1.2 to 1.4 sigma; the median over 30 solved frames is asserted in
    // [0.8, 2] sigma, and no frame's RMS may be non-finite or zero.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(83);
    let (mut rms, mut scales) = (Vec::new(), Vec::new());
    while rms.len() < 30 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, _) = super::tests::observe(&stars, &truth, &mut rng, false);
        if measured.len() < 6 {
            continue;
        }
        let id = solver.identify(&measured, None).unwrap();
        let Some(sol) = id.solution() else { continue };
        assert!(sol.residual_rms_rad.is_finite() && sol.residual_rms_rad > 0.0);
        rms.push(sol.residual_rms_rad / SIGMA);
        scales.push(sol.noise_scale);
    }
    rms.sort_by(f64::total_cmp);
    let median = rms[rms.len() / 2];
    assert!((0.8..=2.0).contains(&median), "median RMS {median} sigma");
    // The noise is the sigma given: the estimate (the level, 1, times the residuals' excess
    // when above 1) is at least 1 and its median at most 1.3.
    scales.sort_by(f64::total_cmp);
    assert!(scales[0] >= 1.0, "noise scale {}", scales[0]);
    let median = scales[scales.len() / 2];
    assert!(median <= 1.3, "median noise scale {median}");
}

#[test]
fn a_refused_true_candidate_predicts_the_catalogue_stars_in_the_field() {
    // Oracle: brute force over the sky. Rich frames shown as their three faintest stars are
    // refused (bright stars unseen); when the refused candidate is the true triangle, the
    // stars it predicts beyond its three are the catalogue stars the true attitude puts in
    // the field: counted directly, those 1e-4 rad inside the edges at least and those 1e-4
    // rad outside at most (the prediction's margin is 3 sigma, 1.5e-5 rad).
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(89);
    let (tx, ty) = (db.field().tan_half_x(), db.field().tan_half_y());
    let mut checked = 0;
    for _ in 0..400 {
        let truth = super::tests::random_attitude(&mut rng);
        let (measured, hips) = super::tests::observe(&stars, &truth, &mut rng, false);
        let n = measured.len();
        if n < 8 {
            continue;
        }
        let id = solver.identify(&measured[n - 3..], None).unwrap();
        let Some(best) = id.diagnostics.best else {
            continue;
        };
        let true_hips = &hips[n - 3..];
        if !best.hips.iter().all(|h| true_hips.contains(h)) {
            continue;
        }
        let count = |pad: f64| {
            stars
                .iter()
                .filter(|s| {
                    let v = truth * s.direction.as_vector();
                    v.z > 0.0 && v.x.abs() <= (tx + pad) * v.z && v.y.abs() <= (ty + pad) * v.z
                })
                .count()
        };
        let (inner, outer) = (count(-1e-4) - 3, count(1e-4) - 3);
        let predicted = best.predicted as usize;
        assert!(
            (inner..=outer).contains(&predicted),
            "{predicted} predicted, {inner}..={outer} in the field: {best:?}"
        );
        checked += 1;
    }
    assert!(checked >= 10, "{checked} true candidates refused");
}
