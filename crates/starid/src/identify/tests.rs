//! Identification of synthetic frames: lost in space, mirrored, three-star uniqueness, bad
//! input, and the binomial tail against direct sums.

use nalgebra::{UnitQuaternion, Vector3};

use super::probability::binomial_tail;
use super::*;
use crate::{Database, StarIdError};
use crate::{DatabaseParams, FieldOfView, ReferenceStar};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub(super) const SIGMA: f64 = 5e-6; // 1 arcsec: about 0.1 px of a 5 degree, 1024 px camera

pub(super) fn field() -> FieldOfView {
    FieldOfView::pinhole(1024.0, 1024.0, 8.0).unwrap()
}

/// A synthetic sky: `n` uniformly random stars, magnitudes uniform in [1, 6.5].
pub(super) fn sky(n: usize, seed: u64) -> Vec<ReferenceStar> {
    crate::database::tests::random_sky(n, seed)
}

pub(super) fn database(stars: &[ReferenceStar]) -> Database {
    Database::build(stars, DatabaseParams::new(field(), 6.5)).unwrap()
}

pub(super) fn random_attitude(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    *Rotation::<Icrs, Camera>::uniform(rng).quaternion()
}

/// The stars `truth` puts in the field, brightest first, with noise: (measured, hip).
pub(super) fn observe(
    stars: &[ReferenceStar],
    truth: &UnitQuaternion<f64>,
    rng: &mut ChaCha8Rng,
    mirror: bool,
) -> (Vec<MeasuredStar>, Vec<u32>) {
    let mut seen: Vec<(f64, MeasuredStar, u32)> = Vec::new();
    for s in stars {
        let mut v = truth * s.direction.as_vector();
        if !field().contains(&v) {
            continue;
        }
        if mirror {
            v.x = -v.x;
        }
        let nx: f64 = StandardNormal.sample(rng);
        let ny: f64 = StandardNormal.sample(rng);
        let noisy = Vector3::new(v.x / v.z + SIGMA * nx, v.y / v.z + SIGMA * ny, 1.0).normalize();
        seen.push((
            s.v_mag,
            MeasuredStar {
                direction: UnitVector::from_unit_unchecked(noisy),
                sigma_rad: SIGMA,
                magnitude: Some(s.v_mag),
            },
            s.hip,
        ));
    }
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    (
        seen.iter().map(|s| s.1).collect(),
        seen.iter().map(|s| s.2).collect(),
    )
}

/// The `k` faintest of a frame's stars (brightest first) and how many of the others are a
/// magnitude or more brighter than all of them, when at least 6 are: a field whose bright
/// stars go unseen.
pub(super) fn faint_with_bright_unseen(
    measured: &[MeasuredStar],
    k: usize,
) -> Option<(&[MeasuredStar], usize)> {
    let n = measured.len();
    let faint = &measured[n.checked_sub(k)?..];
    let limit = faint
        .iter()
        .map(|m| m.magnitude.unwrap())
        .fold(f64::NEG_INFINITY, f64::max)
        - 1.0;
    let bright = measured[..n - k]
        .iter()
        .filter(|m| m.magnitude.unwrap() < limit)
        .count();
    (bright >= 6).then_some((faint, bright))
}

#[test]
fn lost_in_space_frames_are_identified_with_the_right_stars() {
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut solved = 0;
    let mut tried = 0;
    for _ in 0..300 {
        let truth = random_attitude(&mut rng);
        let (measured, hips) = observe(&stars, &truth, &mut rng, false);
        if measured.len() < 4 {
            continue;
        }
        tried += 1;
        let id = solver.identify(&measured, None).unwrap();
        let Some(sol) = id.solution() else { continue };
        solved += 1;
        for m in &sol.matched {
            assert_eq!(hips[m.measured], m.hip, "wrong star matched");
        }
        // 1 arcsec stars over a field of several degrees: the attitude is good to a few
        // arcsec across and better than 0.05 deg in roll; 1e-3 rad bounds both.
        assert!(sol.attitude.quaternion().angle_to(&truth) < 1e-3);
        // The covariance is consistent with the error: within 6 sigma on the worst axis.
        let err = (sol.attitude.quaternion() * truth.inverse()).scaled_axis();
        let chi2 = err.dot(&(sol.covariance.try_inverse().unwrap() * err));
        assert!(
            chi2 < 36.0,
            "attitude error {chi2} sigma^2 off its covariance"
        );
    }
    assert!(
        tried > 100,
        "the synthetic sky must give enough frames ({tried})"
    );
    // Noise-free geometry apart from 1 arcsec noise: every frame with 4 or more stars
    // is identified (the chi-square gates miss a true triangle with probability 1e-4).
    assert!(solved * 100 >= tried * 99, "{solved} of {tried} identified");
}

#[test]
fn a_mirrored_frame_is_never_solved() {
    let stars = sky(4000, 1);
    let db = database(&stars);
    let params = SolverParams {
        magnitude_tolerance: None,
        ..SolverParams::default()
    };
    let mut solver = Solver::new(&db, params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut frames = 0;
    for _ in 0..200 {
        let truth = random_attitude(&mut rng);
        let (measured, _) = observe(&stars, &truth, &mut rng, true);
        if measured.len() < 3 {
            continue;
        }
        frames += 1;
        let id = solver.identify(&measured, None).unwrap();
        // A mirror image matches no real sky (the handedness check rejects the true
        // triangles): a solution would be a false one.
        assert!(
            id.solution().is_none(),
            "mirrored frame solved: {:?}",
            id.diagnostics
        );
    }
    assert!(frames > 100);
}

/// A sky with one triangle copied (rotated) elsewhere: its 3-star frame is ambiguous.
pub(super) fn twin_sky() -> (Vec<ReferenceStar>, UnitQuaternion<f64>, UnitQuaternion<f64>) {
    let base = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -1.1, 0.4));
    // Turning the sky (right factor) puts the copy 1.5 rad away.
    let twin = base * UnitQuaternion::from_scaled_axis(Vector3::new(1.5, 0.0, 0.0));
    let local = [[0.0, 0.0], [0.03, 0.01], [-0.01, 0.025]];
    let mut stars = Vec::new();
    for (k, q) in [base, twin].iter().enumerate() {
        for (i, p) in local.iter().enumerate() {
            let cam = Vector3::new(p[0], p[1], 1.0).normalize();
            stars.push(ReferenceStar {
                hip: (10 * k + i + 1) as u32,
                direction: UnitVector::from_unit_unchecked(q.inverse() * cam),
                v_mag: if k == 0 {
                    3.0 + i as f64
                } else {
                    [5.0, 3.0, 4.0][i]
                },
            });
        }
    }
    (stars, base, twin)
}

#[test]
fn three_star_frames_are_solved_only_when_unique() {
    let (stars, base, twin) = twin_sky();
    let db = database(&stars);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut measured, hips) = observe(&stars, &base, &mut rng, false);
    assert_eq!(measured.len(), 3);
    // Without magnitudes the two copies are indistinguishable: ambiguous, never a guess.
    for m in &mut measured {
        m.magnitude = None;
    }
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let id = solver.identify(&measured, None).unwrap();
    let Outcome::Ambiguous { candidates } = &id.outcome else {
        panic!("expected ambiguous, got {:?}", id.outcome);
    };
    assert_eq!(candidates.len(), 2);
    // The copy's pairwise magnitude differences are off by 3 mag: the check leaves one.
    let (with_mags, _) = observe(&stars, &base, &mut rng, false);
    let id = solver.identify(&with_mags, None).unwrap();
    let sol = id.solution().expect("unique with magnitudes");
    assert_eq!(sol.basis, Basis::UniqueTriangle);
    for m in &sol.matched {
        assert_eq!(hips[m.measured], m.hip);
    }
    // A prior cone around the true attitude (the copy is 1.5 rad away) also decides.
    let prior = Prior {
        attitude: Rotation::from_quaternion_unchecked(
            UnitQuaternion::from_scaled_axis(Vector3::new(0.02, 0.0, 0.0)) * base,
        ),
        radius_rad: 3f64.to_radians(),
    };
    let id = solver.identify(&measured, Some(&prior)).unwrap();
    let sol = id.solution().expect("unique within the prior cone");
    assert!(sol.attitude.quaternion().angle_to(&base) < 1e-3);
    let far = Prior {
        attitude: Rotation::from_quaternion_unchecked(twin),
        radius_rad: 1f64.to_radians(),
    };
    let id = solver.identify(&measured, Some(&far)).unwrap();
    let sol = id.solution().expect("the copy, inside its own cone");
    assert!(sol.attitude.quaternion().angle_to(&twin) < 1e-3);
}

#[test]
fn too_few_stars_and_bad_input() {
    let stars = sky(500, 3);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let star = MeasuredStar {
        direction: UnitVector::from_unit_unchecked(Vector3::z()),
        sigma_rad: SIGMA,
        magnitude: None,
    };
    let id = solver.identify(&[star, star], None).unwrap();
    assert_eq!(id.outcome, Outcome::TooFewStars { stars: 2 });
    let bad = MeasuredStar {
        sigma_rad: -1.0,
        ..star
    };
    assert!(matches!(
        solver.identify(&[star, bad, star], None),
        Err(StarIdError::BadMeasurement { index: 1, .. })
    ));
    let nan = MeasuredStar {
        magnitude: Some(f64::NAN),
        ..star
    };
    assert!(solver.identify(&[nan, star, star], None).is_err());
    let params = SolverParams {
        triangle_gate_chi2: 0.0,
        ..SolverParams::default()
    };
    assert!(Solver::new(&db, params).is_err());
}

#[test]
fn binomial_tail_matches_direct_sums() {
    // Direct sums of C(n,i) p^i q^(n-i); tolerance 1e-12 relative (rounding of ~20 terms).
    let choose = |n: u64, k: u64| (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64);
    for &(n, k, p) in &[
        (5usize, 1usize, 0.1f64),
        (10, 3, 0.02),
        (20, 20, 0.5),
        (7, 0, 0.3),
        (12, 4, 1e-6),
    ] {
        let direct: f64 = (k..=n)
            .map(|i| choose(n as u64, i as u64) * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32))
            .sum();
        let tail = binomial_tail(n, k, p);
        assert!(
            (tail - direct).abs() <= 1e-12 * direct.max(1e-300),
            "{n} {k} {p}: {tail} vs {direct}"
        );
    }
    assert_eq!(binomial_tail(3, 4, 0.5), 0.0);
}

/// The per-frame work budget (issue 15): a centroid sigma so large that every triangle query
/// returns much of the database (`--sigma-px 1e300` took 50 s a frame, `--scale-sigma 0.1`
/// 16 s; 0.24 s a frame on average and 1.8 s at most on the issue 18 bench's 0.5 px frames
/// while a skipped query's walk was neither stopped nor counted) walks at most
/// `MAX_CANDIDATES_PER_FRAME` catalogue triangles over all its levels (plus the last query's),
/// skipped queries included, and holds at most `MAX_CANDIDATES_PER_QUERY` of them at a time;
/// the frame still gets a status.
#[test]
fn an_unselective_tolerance_stays_within_the_frame_budget() {
    use super::solver::{MAX_CANDIDATES_PER_FRAME, MAX_CANDIDATES_PER_QUERY};
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let truth = random_attitude(&mut rng);
    let (mut measured, _) = observe(&stars, &truth, &mut rng, false);
    assert!(measured.len() >= 4, "{}", measured.len());
    for scale_sigma in [SolverParams::default().scale_sigma, 0.1] {
        let params = SolverParams {
            scale_sigma,
            ..SolverParams::default()
        };
        let mut solver = Solver::new(&db, params).unwrap();
        for sigma in [SIGMA, 1e-3, 1e-2, 1.0, 1e300] {
            for m in &mut measured {
                m.sigma_rad = sigma;
            }
            let id = solver.identify(&measured, None).unwrap();
            let budget = MAX_CANDIDATES_PER_FRAME as usize + MAX_CANDIDATES_PER_QUERY;
            assert!(
                (id.diagnostics.tree_candidates as usize) <= budget,
                "sigma {sigma}, scale {scale_sigma}: {:?}",
                id.diagnostics
            );
            // The walks' own cost, counted by the tree: the triangles returned and the keys
            // of the leaves they share (at most 32 a leaf) beside them, the walk into each
            // of 480 queries' first leaf, never the database (92,180 triangles here).
            let walked = 4 * (budget as u64 + 480 * 32);
            assert!(
                id.diagnostics.tree_keys_examined <= walked,
                "sigma {sigma}, scale {scale_sigma}: {} keys examined, {} triangles in the \
                 database: {:?}",
                id.diagnostics.tree_keys_examined,
                db.stats().triangles,
                id.diagnostics
            );
        }
    }
}

/// `observe` with the centroids' true noise `true_sigma` and the sigma given to the solver
/// `given_sigma` (the solver searches the noise from it).
pub(super) fn observe_noisy(
    stars: &[ReferenceStar],
    truth: &UnitQuaternion<f64>,
    rng: &mut ChaCha8Rng,
    true_sigma: f64,
    given_sigma: f64,
) -> (Vec<MeasuredStar>, Vec<u32>) {
    let (mut measured, hips) = observe(stars, truth, rng, false);
    for m in &mut measured {
        let v = m.direction.as_vector();
        let nx: f64 = StandardNormal.sample(rng);
        let ny: f64 = StandardNormal.sample(rng);
        // `observe` added SIGMA; add the rest in quadrature.
        let extra = (true_sigma * true_sigma - SIGMA * SIGMA).max(0.0).sqrt();
        let noisy = Vector3::new(v.x / v.z + extra * nx, v.y / v.z + extra * ny, 1.0).normalize();
        m.direction = UnitVector::from_unit_unchecked(noisy);
        m.sigma_rad = given_sigma;
    }
    (measured, hips)
}

#[test]
fn a_frame_missing_the_bright_stars_it_predicts_is_refused() {
    // Oracle: the simulated truth. Show only the 3 faintest stars of fields that hold at
    // least 4 stars brighter than them by more than the margin: the true attitude predicts
    // those bright stars, none is observed, so the frame is refused as `UnseenStars`; the
    // same frame with its bright stars is solved.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut refused = 0;
    let mut tried = 0;
    for _ in 0..300 {
        let truth = random_attitude(&mut rng);
        let (measured, _) = observe(&stars, &truth, &mut rng, false);
        if measured.len() < 8 {
            continue;
        }
        let Some((faint, bright)) = faint_with_bright_unseen(&measured, 3) else {
            continue;
        };
        tried += 1;
        let id = solver.identify(faint, None).unwrap();
        assert!(
            id.identified().is_none(),
            "a frame missing {bright} bright stars was solved: {:?}",
            id.outcome
        );
        if let Some(best) = id.diagnostics.best
            && best.rejection == Rejection::UnseenStars
        {
            assert!(best.unseen_bright >= 4, "{best:?}");
            refused += 1;
        }
    }
    assert!(tried >= 20, "{tried} frames");
    // The faint triangle usually has a unique interpretation (the true one), refused for
    // its unseen stars; the rest are not unique or find nothing.
    assert!(
        refused * 2 >= tried,
        "{refused} of {tried} refused as unseen"
    );
}

#[test]
fn centroid_noise_five_times_the_given_sigma_is_found() {
    // Oracle: the simulated truth and the noise put in. The solver is told 1 arcsec, the
    // centroids carry 5 arcsec: the noise search solves frames of 4 or more stars, its
    // estimate (noise_scale) is near 5, and the covariance is scaled to it (boresight
    // error below 3 sigma in at least 95 % of the frames: measured 96 %, short of the 99 %
    // target of a calibrated covariance, see docs/starid.md; a Rayleigh variable exceeds
    // 3 sigma of the root-sum-square in 0.01 %). Without the search (max_noise_scale = 1)
    // a fifth fewer are solved.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut fixed = Solver::new(
        &db,
        SolverParams {
            max_noise_scale: 1.0,
            ..SolverParams::default()
        },
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (mut tried, mut solved, mut solved_fixed, mut within) = (0, 0, 0, 0);
    let mut scales = Vec::new();
    for _ in 0..200 {
        let truth = random_attitude(&mut rng);
        let (measured, hips) = observe_noisy(&stars, &truth, &mut rng, 5.0 * SIGMA, SIGMA);
        if measured.len() < 6 {
            continue;
        }
        tried += 1;
        if fixed
            .identify(&measured, None)
            .unwrap()
            .identified()
            .is_some()
        {
            solved_fixed += 1;
        }
        let id = solver.identify(&measured, None).unwrap();
        let Some(sol) = id.identified() else { continue };
        solved += 1;
        for m in &sol.matched {
            assert_eq!(hips[m.measured], m.hip, "wrong star matched");
        }
        scales.push(sol.noise_scale);
        let z = UnitVector::<Camera>::from_unit_unchecked(Vector3::z());
        let q = Rotation::<Icrs, Camera>::from_quaternion_unchecked(truth);
        let err = sol
            .attitude
            .inverse()
            .apply(&z)
            .angle_to(&q.inverse().apply(&z));
        if err <= 3.0 * sol.boresight_sigma_rad() {
            within += 1;
        }
    }
    assert!(tried >= 50, "{tried} frames");
    assert!(solved * 100 >= tried * 98, "{solved} of {tried} solved");
    assert!(
        solved >= solved_fixed + tried / 5,
        "{solved} solved with the search, {solved_fixed} without, of {tried}"
    );
    scales.sort_by(f64::total_cmp);
    let median = scales[scales.len() / 2];
    assert!(
        (3.0..=8.0).contains(&median),
        "median noise estimate {median} (5 put in)"
    );
    assert!(
        within * 100 >= solved * 95,
        "{within} of {solved} within 3 sigma"
    );
}

#[test]
fn an_attitude_looser_than_the_stated_accuracy_is_undetermined() {
    // The same frames with a stated roll accuracy tighter than any frame can meet are
    // `Undetermined` (stars identified, attitude flagged), never `Solved`.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let params = SolverParams {
        max_roll_sigma_rad: 1e-9,
        ..SolverParams::default()
    };
    let mut solver = Solver::new(&db, params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut undetermined = 0;
    for _ in 0..50 {
        let truth = random_attitude(&mut rng);
        let (measured, _) = observe(&stars, &truth, &mut rng, false);
        if measured.len() < 4 {
            continue;
        }
        let id = solver.identify(&measured, None).unwrap();
        assert!(id.solution().is_none(), "{:?}", id.outcome);
        if let Outcome::Undetermined(sol) = &id.outcome {
            assert!(sol.roll_sigma_rad() > 1e-9);
            undetermined += 1;
        }
    }
    assert!(undetermined >= 10, "{undetermined}");
}

#[test]
fn a_noise_above_the_verifying_level_is_estimated_from_every_star() {
    // Oracle: the simulated truth. The centroids carry 5 arcsec, the solver is told 1: a
    // frame can verify at the first level on the few stars that fell inside its gate, whose
    // residuals then understate the noise (issue 18's 0.5 px frames: 4 of 8 stars matched,
    // a roll sigma of 45 arcsec for an error of 0.13 degree). The field is matched a noise
    // step wider when a pass adds nothing, so every solution's covariance follows the noise:
    // the attitude error's squared Mahalanobis distance (3 degrees of freedom) is at most 25
    // on every identified frame (2e-5 a frame for a known covariance; here the noise is
    // estimated from 2n - 3 degrees of freedom, so the tail is heavier). Measured on these
    // 343 frames: at most 18.9; without the wider pass 215 (14 frames above 25), and with a
    // pass only one noise step wider 47.4 (4 of 5 stars matched).
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let (mut identified, mut worst) = (0, 0.0f64);
    for _ in 0..400 {
        let truth = random_attitude(&mut rng);
        let (measured, hips) = observe_noisy(&stars, &truth, &mut rng, 5.0 * SIGMA, SIGMA);
        if measured.len() < 4 {
            continue;
        }
        let id = solver.identify(&measured, None).unwrap();
        let Some(sol) = id.identified() else { continue };
        identified += 1;
        for m in &sol.matched {
            assert_eq!(hips[m.measured], m.hip, "wrong star matched");
        }
        // The error as a small rotation in the camera frame, as the covariance is.
        let error = (sol.attitude.quaternion() * truth.inverse()).scaled_axis();
        let d2 = error.dot(&(sol.covariance.try_inverse().unwrap() * error));
        worst = worst.max(d2);
    }
    assert!(identified >= 100, "{identified} frames identified");
    assert!(worst <= 25.0, "squared Mahalanobis distance {worst:.1}");
}

/// The second half of the frame's work budget (issue 15): the verifications' match tests.
/// A frame of 200 centroids (its real stars and uniform false detections) at a sigma wide
/// enough that the gate reaches many of them, every gated correspondence a hypothesis
/// (`max_hypotheses` unbounded): the search stops once the match tests exceed
/// `MAX_MATCH_TESTS_PER_FRAME`, overshooting by at most one verification (7 passes over the
/// anchor's neighbours, each tested against every centroid), and says so.
#[test]
fn a_crowded_frame_stays_within_the_match_test_budget() {
    use super::solver::MAX_MATCH_TESTS_PER_FRAME;
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let truth = random_attitude(&mut rng);
    let (mut measured, _) = observe(&stars, &truth, &mut rng, false);
    let half = field().tan_half_x();
    while measured.len() < 200 {
        let x: f64 = rand::RngExt::random_range(&mut rng, -half..half);
        let y: f64 = rand::RngExt::random_range(&mut rng, -half..half);
        measured.push(MeasuredStar {
            direction: UnitVector::from_unit_unchecked(Vector3::new(x, y, 1.0).normalize()),
            sigma_rad: SIGMA,
            magnitude: None,
        });
    }
    let most_neighbours = (0..db.stats().stars)
        .map(|s| db.neighbours(s).len() + 1)
        .max()
        .unwrap() as u64;
    let one_verification = 7 * most_neighbours * (1 + measured.len() as u64);
    let mut spent = 0;
    for sigma in [1e-4, 3e-4, 1e-3] {
        for m in &mut measured {
            m.sigma_rad = sigma;
        }
        let params = SolverParams {
            max_hypotheses: usize::MAX,
            max_noise_scale: 1.0,
            ..SolverParams::default()
        };
        let mut solver = Solver::new(&db, params).unwrap();
        let id = solver.identify(&measured, None).unwrap();
        let d = id.diagnostics;
        assert!(
            d.match_tests <= MAX_MATCH_TESTS_PER_FRAME + one_verification,
            "sigma {sigma}: {} match tests (one verification at most {one_verification}): {d:?}",
            d.match_tests
        );
        if d.match_tests > MAX_MATCH_TESTS_PER_FRAME {
            assert!(d.budget_spent, "sigma {sigma}: {d:?}");
            spent += 1;
        }
    }
    // The budget is what stopped at least one of them (not the triangles' budget or the end).
    assert!(spent >= 1, "no sigma reached the match-test budget");
}

#[test]
fn a_frame_identified_from_its_own_verified_triangle_gets_the_same_answer() {
    // Oracle: `identify` itself. At the same sigmas the search meets the same triangle first
    // and verifies it with the same look-elsewhere count, so `identify_from` with the
    // triangle of an earlier answer must give the identical solution, from one hypothesis
    // (no search); a triangle that does not fit the frame (out of range, or catalogue stars
    // of another frame) falls back to the search and its answer.
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let (mut verified, mut previous) = (0usize, None::<VerifiedTriangle>);
    let mut searched = 0usize;
    let tan = field().tan_half_x();
    for f in 0..300 {
        let truth = random_attitude(&mut rng);
        // Every other frame: 10 times the noise (given) and two false detections as the
        // brightest centroids, so that wrong triangles are tried before the verifying one
        // and its look-elsewhere count is above 1.
        let (mut measured, _) = if f % 2 == 0 {
            observe(&stars, &truth, &mut rng, false)
        } else {
            observe_noisy(&stars, &truth, &mut rng, 10.0 * SIGMA, 10.0 * SIGMA)
        };
        if f % 2 == 1 {
            for _ in 0..2 {
                let x: f64 = rand::RngExt::random_range(&mut rng, -tan..tan);
                let y: f64 = rand::RngExt::random_range(&mut rng, -tan..tan);
                measured.insert(
                    0,
                    MeasuredStar {
                        direction: UnitVector::from_unit_unchecked(
                            Vector3::new(x, y, 1.0).normalize(),
                        ),
                        sigma_rad: 10.0 * SIGMA,
                        magnitude: None,
                    },
                );
            }
        }
        if measured.len() < 4 {
            continue;
        }
        let id = solver.identify(&measured, None).unwrap();
        let Some(t) = id.diagnostics.verified else {
            assert!(
                id.identified().is_none_or(|s| s.basis != Basis::Verified),
                "a verified answer names its triangle"
            );
            continue;
        };
        verified += 1;
        searched += usize::from(t.hypotheses_tried > 1);
        let again = solver.identify_from(&measured, None, Some(&t)).unwrap();
        assert_eq!(again.outcome, id.outcome, "same triangle, same sigmas");
        assert_eq!(
            (again.diagnostics.hypotheses, again.diagnostics.triangles),
            (1, 1),
            "the triangle verified without a search"
        );
        assert_eq!(again.diagnostics.verified, Some(t));
        let out_of_range = VerifiedTriangle {
            measured: [0, 1, measured.len()],
            ..t
        };
        for hint in [Some(out_of_range), previous] {
            let fallback = solver
                .identify_from(&measured, None, hint.as_ref())
                .unwrap();
            assert_eq!(fallback.outcome, id.outcome, "a hint that does not fit");
            assert_eq!(fallback.diagnostics.hypotheses, id.diagnostics.hypotheses);
        }
        previous = Some(t);
    }
    assert!(
        verified > 150 && searched > 10,
        "{verified} verified frames, {searched} after more than one hypothesis"
    );
}
