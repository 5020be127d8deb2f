//! Properties of the identification that the frame tests in `tests.rs` leave open (found by
//! mutation testing, docs/testing.md): the input checks and their star index, the parameters
//! and counters reported, and the noise levels searched.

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
