//! The pooled noise against simulated truth: the estimate, its trimming, its threshold, and
//! the covariance of a batch identified with it.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::super::tests::{SIGMA, database, observe_noisy, random_attitude, sky};
use super::*;
use crate::identify::Solver;
use boresight_frames::{Camera, Icrs, Rotation, UnitVector};

/// A chi-square draw with `dof` degrees of freedom, times `s2`.
fn chi2_draw(rng: &mut ChaCha8Rng, dof: usize, s2: f64) -> f64 {
    (0..dof)
        .map(|_| {
            let z: f64 = StandardNormal.sample(rng);
            z * z
        })
        .sum::<f64>()
        * s2
}

#[test]
fn the_pooled_noise_is_the_simulated_one_and_outlying_frames_are_left_out() {
    // Oracle: the noise put in (s2 = 2.25, a noise 1.5 times the given sigma) over 400
    // frames of 4 to 12 stars; 13 frames of 100 times the noise (wrong matches) added. The
    // estimate is within 3 % of 1.5 (its standard error is about 0.6 %), the 13 are the
    // frames left out, and the estimate equals the pool of the clean frames alone.
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let mut clean = NoisePool::new();
    let mut mixed = NoisePool::new();
    for k in 0..400 {
        let dof = 2 * (4 + k % 9) - 3;
        let f = (chi2_draw(&mut rng, dof, 2.25), dof as f64);
        clean.frames.push(f);
        mixed.frames.push(f);
        if k % 33 == 0 {
            mixed
                .frames
                .push((chi2_draw(&mut rng, dof, 225.0), dof as f64));
        }
    }
    assert_eq!(mixed.len(), 413);
    let a = clean.estimate().unwrap();
    let b = mixed.estimate().unwrap();
    assert!((a.estimate - 1.5).abs() < 0.045, "estimate {}", a.estimate);
    // The 13 and at most 2 clean ones (the 99.9 % quantile), so nearly the clean pool.
    assert!((13..=15).contains(&b.trimmed), "{b:?}");
    assert_eq!(b.frames + b.trimmed, 413);
    assert!((b.estimate - a.estimate).abs() < 0.01, "{a:?} {b:?}");
    // The bound applied is above the estimate by the 95 % factor of its degrees of freedom.
    assert!(b.scale > b.estimate && b.scale < b.estimate * 1.03, "{b:?}");
    // The trimming keeps the clean frames: at most 1 in 1,000 is beyond its 99.9 % quantile.
    assert!(a.trimmed <= 2, "{a:?}");
}

#[test]
fn too_few_degrees_of_freedom_give_no_estimate() {
    // 19 frames of 5 degrees of freedom: 95, under the 100 needed; a 20th reaches it.
    let mut pool = NoisePool::new();
    for _ in 0..19 {
        pool.frames.push((5.0, 5.0));
    }
    assert_eq!(pool.estimate(), None);
    pool.frames.push((5.0, 5.0));
    let p = pool.estimate().unwrap();
    assert_eq!((p.frames, p.dof), (20, 100.0));
    assert!((p.estimate - 1.0).abs() < 1e-12);
}

#[test]
fn a_fifth_of_the_frames_at_twenty_times_the_variance_are_left_out_from_the_robust_start() {
    // Oracle: the noise put in (s2 = 2.25) over 400 frames of 4 to 12 stars, and 100 frames
    // at 20 times its variance (wrong matches not far off). The robust start (the median of
    // chi2 over its distribution's median) sits among the clean frames, so the first trim
    // leaves out the 100 (their chi-square is about 20 dof, the clean frames' 99.9 % quantile
    // about 3 dof; a few outlying frames of 5 dof fall under it): the estimate within 3 % of
    // 1.5 (1.496 here), 95 to 104 frames left out (98 here). From a start tens of times too
    // high, the first trim would keep them and the second only part of them.
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let mut pool = NoisePool::new();
    for k in 0..500 {
        let dof = 2 * (4 + k % 9) - 3;
        let s2 = if k % 5 == 0 { 45.0 } else { 2.25 };
        pool.frames.push((chi2_draw(&mut rng, dof, s2), dof as f64));
    }
    let p = pool.estimate().unwrap();
    assert!((p.estimate - 1.5).abs() < 0.045, "{p:?}");
    assert!((95..=104).contains(&p.trimmed), "{p:?}");
}

#[test]
fn noise_free_frames_or_too_few_left_after_trimming_give_no_estimate() {
    // Frames of zero chi-square (a noise-free simulation): no estimate of zero noise.
    let mut pool = NoisePool::new();
    for _ in 0..30 {
        pool.frames.push((0.0, 5.0));
    }
    assert_eq!(pool.estimate(), None);
    // 150 degrees of freedom in all, but a third of them in frames so far off that the
    // trim leaves 100 - 5 = 95, under the 100 needed.
    let mut pool = NoisePool::new();
    for _ in 0..19 {
        pool.frames.push((5.0, 5.0));
    }
    for _ in 0..11 {
        pool.frames.push((5e6, 5.0));
    }
    assert_eq!(pool.estimate(), None);
}

/// 1,000 frames of 3 or more stars of `stars`, centroids at 3 times the sigma they are given
/// (`SIGMA`): the frames, their true attitudes and each frame's HIP numbers.
fn noisy_batch(
    stars: &[crate::ReferenceStar],
    seed: u64,
) -> (
    Vec<BatchFrame>,
    Vec<nalgebra::UnitQuaternion<f64>>,
    Vec<Vec<u32>>,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut frames, mut truths, mut hips) = (Vec::new(), Vec::new(), Vec::new());
    while frames.len() < 1000 {
        let truth = random_attitude(&mut rng);
        let (measured, h) = observe_noisy(stars, &truth, &mut rng, 3.0 * SIGMA, SIGMA);
        if measured.len() < 3 {
            continue;
        }
        frames.push(BatchFrame {
            stars: measured,
            prior: None,
        });
        truths.push(truth);
        hips.push(h);
    }
    (frames, truths, hips)
}

#[test]
fn a_batch_identified_at_the_pooled_noise_has_an_honest_covariance() {
    // Oracle: the simulated truth and the noise put in. The stars are given 1 arcsec, the
    // centroids carry 3 arcsec, 1,000 frames of 3 or more stars. Identified frame by frame,
    // a frame of few stars cannot see its noise: 1 % of the identified frames have a
    // boresight error beyond 3 sigma. Pooled over the batch, the noise is found within 5 %,
    // more frames are identified and fewer than 1 % are beyond (a Rayleigh variable exceeds
    // 3 sigma of the root-sum-square in 0.01 %).
    let stars = sky(4000, 1);
    let db = database(&stars);
    let (frames, truths, _) = noisy_batch(&stars, 12);
    let beyond = |result: &BatchResult| {
        let z = UnitVector::<Camera>::from_unit_unchecked(Vector3::z());
        let (mut identified, mut beyond) = (0usize, 0usize);
        for (id, truth) in result.identifications.iter().zip(&truths) {
            let Some(sol) = id.identified() else { continue };
            identified += 1;
            let q = Rotation::<Icrs, Camera>::from_quaternion_unchecked(*truth);
            let err = sol
                .attitude
                .inverse()
                .apply(&z)
                .angle_to(&q.inverse().apply(&z));
            if err > 3.0 * sol.boresight_sigma_rad() {
                beyond += 1;
            }
        }
        (identified, beyond)
    };
    let params = SolverParams::default();
    let alone = identify_batch(&db, params, &frames, false).unwrap();
    assert_eq!(alone.pooled, None);
    let pooled = identify_batch(&db, params, &frames, true).unwrap();
    let p = pooled.pooled.unwrap();
    assert!((p.estimate - 3.0).abs() < 0.15, "{p:?}");
    assert_eq!(pooled.seconds.len(), 1000);
    let (n_alone, b_alone) = beyond(&alone);
    let (n_pooled, b_pooled) = beyond(&pooled);
    assert!(n_pooled >= 900, "{n_pooled} of 1000 identified");
    assert!(
        b_pooled * 100 < n_pooled,
        "pooled: {b_pooled} of {n_pooled} beyond 3 sigma"
    );
    // The case the pool is for (measured: 10 of 952 alone, 0 of 982 pooled).
    assert!(
        b_alone >= 5 && n_pooled > n_alone,
        "alone: {b_alone} of {n_alone} beyond 3 sigma, pooled {n_pooled} identified"
    );
}

#[test]
fn with_the_noise_known_chance_residuals_keep_the_known_covariance() {
    // Oracle: frames simulated at exactly the given sigma. A frame whose residuals are above
    // their mean by chance (chi-square per degree of freedom in (1, 2], well within the 99 %
    // quantile for 5 or more degrees of freedom) keeps the given sigmas' covariance
    // (noise_scale exactly 1) when the noise is known, and is inflated when it is not; the
    // known-noise covariance still holds the errors (fewer than 1 % beyond 3 sigma).
    let stars = sky(4000, 1);
    let db = database(&stars);
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let known = SolverParams {
        noise_known: true,
        ..SolverParams::default()
    };
    let mut with = Solver::new(&db, known).unwrap();
    let mut without = Solver::new(&db, SolverParams::default()).unwrap();
    let z = UnitVector::<Camera>::from_unit_unchecked(Vector3::z());
    let (mut chance, mut identified, mut beyond) = (0usize, 0usize, 0usize);
    for _ in 0..600 {
        let truth = random_attitude(&mut rng);
        let (measured, _) = observe_noisy(&stars, &truth, &mut rng, SIGMA, SIGMA);
        if measured.len() < 4 {
            continue;
        }
        let a = with.identify(&measured, None).unwrap();
        let b = without.identify(&measured, None).unwrap();
        let (Some(sa), Some(sb)) = (a.identified(), b.identified()) else {
            continue;
        };
        identified += 1;
        let q = Rotation::<Icrs, Camera>::from_quaternion_unchecked(truth);
        let err = sa
            .attitude
            .inverse()
            .apply(&z)
            .angle_to(&q.inverse().apply(&z));
        if err > 3.0 * sa.boresight_sigma_rad() {
            beyond += 1;
        }
        let dof = (2 * sa.matched.len() - 3) as f64;
        let per_dof = sa.residual_chi2 / dof;
        if dof >= 5.0 && per_dof > 1.0 && per_dof <= 2.0 && sa.matched == sb.matched {
            chance += 1;
            assert_eq!(sa.noise_scale, 1.0, "known: chi2/dof {per_dof}");
            assert!(sb.noise_scale > 1.0, "unknown: chi2/dof {per_dof}");
        }
    }
    assert!(chance >= 20, "{chance} frames with chance residuals");
    assert!(
        beyond * 100 < identified,
        "{beyond} of {identified} beyond 3 sigma"
    );
}

#[test]
fn the_second_pass_from_the_first_passs_triangles_matches_a_full_second_pass() {
    // Oracle: the second pass done in full, every frame searched from scratch at the pooled
    // sigmas (`Solver::identify` with `PooledNoise::second_pass`'s parameters). Starting
    // from the first pass's verified triangles must give every frame the same status and,
    // where identified, the same stars, all of them right (1,000 frames of centroids at 3
    // times the sigma given, as in the test above).
    let stars = sky(4000, 1);
    let db = database(&stars);
    let (frames, _, hips) = noisy_batch(&stars, 41);
    let params = SolverParams::default();
    let batch = identify_batch(&db, params, &frames, true).unwrap();
    let pooled = batch.pooled.unwrap();
    let mut full = Solver::new(&db, pooled.second_pass(params)).unwrap();
    let mut scaled = Vec::new();
    let (mut identified, mut same_stars, mut hinted) = (0usize, 0usize, 0usize);
    for (i, (f, fast)) in frames.iter().zip(&batch.identifications).enumerate() {
        scale_sigmas(&f.stars, pooled.scale, &mut scaled);
        let slow = full.identify(&scaled, None).unwrap();
        assert_eq!(
            std::mem::discriminant(&fast.outcome),
            std::mem::discriminant(&slow.outcome),
            "frame {i}: {:?} against {:?}",
            fast.outcome,
            slow.outcome
        );
        let (Some(a), Some(b)) = (fast.identified(), slow.identified()) else {
            continue;
        };
        // Solved from the first pass's triangle: no catalogue triangle walked.
        hinted += usize::from(fast.diagnostics.tree_candidates == 0);
        identified += 1;
        for m in a.matched.iter().chain(&b.matched) {
            assert_eq!(hips[i][m.measured], m.hip, "frame {i}: a wrong star");
        }
        let stars_of = |s: &crate::Solution| {
            let mut v: Vec<usize> = s.matched.iter().map(|m| m.measured).collect();
            v.sort_unstable();
            v
        };
        same_stars += usize::from(stars_of(a) == stars_of(b));
    }
    eprintln!("{identified} identified, {same_stars} with the same stars, {hinted} from the hint");
    assert!(
        identified >= 900 && hinted >= 800,
        "{identified} identified, {hinted} hinted"
    );
    assert!(
        same_stars * 100 >= identified * 99,
        "{same_stars} of {identified}"
    );
}

#[test]
fn the_pool_takes_exactly_the_verified_frames_of_four_or_more_stars() {
    // Oracle: the rule as documented, frame by frame, on 300 first-pass identifications (3 or
    // more stars, centroids at 3 times their sigma) and on altered copies of a 4-star one:
    // added when identified from a verified hypothesis of at least 4 matched stars with a
    // finite chi-square, as `(chi2, 2 n - 3)`. Two half pools merged are the whole pool (in the
    // other order, to rounding).
    let stars = sky(4000, 1);
    let db = database(&stars);
    let (frames, _, _) = noisy_batch(&stars, 43);
    let batch = identify_batch(&db, SolverParams::default(), &frames[..300], false).unwrap();
    assert!(batch.pooled.is_none());
    let mut pool = NoisePool::new();
    assert!(pool.is_empty());
    assert_eq!(pool.len(), 0);
    let mut expected = Vec::new();
    let mut four = None;
    for id in &batch.identifications {
        let want = id.identified().filter(|s| {
            s.basis == Basis::Verified && s.matched.len() >= 4 && s.residual_chi2.is_finite()
        });
        assert_eq!(pool.add(id), want.is_some());
        if let Some(s) = want {
            expected.push((s.residual_chi2, (2 * s.matched.len() - 3) as f64));
            if s.matched.len() == 4 {
                four = Some(id.clone());
            }
        }
    }
    assert_eq!(pool.frames, expected);
    assert_eq!(pool.len(), expected.len());
    assert!(
        !pool.is_empty() && expected.len() > 100,
        "{}",
        expected.len()
    );
    let rejected = batch.identifications.len() - expected.len();
    assert!(rejected > 10, "{rejected} frames not pooled");
    // A 4-star frame is taken; with 3 stars, a triangle-only basis or a non-finite
    // chi-square it is not.
    let four = four.expect("a frame of exactly 4 matched stars");
    let altered = |change: &dyn Fn(&mut crate::Solution)| {
        let mut id = four.clone();
        match &mut id.outcome {
            crate::Outcome::Solved(s) | crate::Outcome::Undetermined(s) => change(s),
            _ => unreachable!(),
        }
        NoisePool::new().add(&id)
    };
    assert!(altered(&|_| ()));
    assert!(!altered(&|s| {
        s.matched.pop();
    }));
    assert!(!altered(&|s| s.basis = Basis::UniqueTriangle));
    assert!(!altered(&|s| s.residual_chi2 = f64::NAN));
    assert!(!altered(&|s| s.residual_chi2 = f64::INFINITY));
    // Merged halves.
    let (mut a, mut b) = (NoisePool::new(), NoisePool::new());
    let (first, second) = batch.identifications.split_at(150);
    first.iter().for_each(|id| {
        a.add(id);
    });
    second.iter().for_each(|id| {
        b.add(id);
    });
    let mut ab = a.clone();
    ab.merge(&b);
    assert_eq!(ab, pool);
    let mut ba = b.clone();
    ba.merge(&a);
    // The other order sums in another order: the same to rounding.
    let (x, y) = (ba.estimate().unwrap(), pool.estimate().unwrap());
    assert_eq!((ba.len(), x.frames, x.dof), (pool.len(), y.frames, y.dof));
    assert!((x.estimate - y.estimate).abs() < 1e-12 && (x.scale - y.scale).abs() < 1e-12);
}

#[test]
fn the_second_pass_knows_the_noise_and_searches_to_the_same_largest_noise() {
    // Oracle: the definition, on exact binary values. The levels searched reach the same
    // absolute noise (max_noise_scale / scale) and never fall below the given sigma (1); the
    // noise is known; nothing else changes. The stars' sigmas are multiplied, nothing else
    // touched, and the output is cleared first.
    let params = SolverParams {
        max_noise_scale: 8.0,
        ..SolverParams::default()
    };
    let pooled = |scale| PooledNoise {
        estimate: scale,
        scale,
        dof: 500.0,
        frames: 100,
        trimmed: 0,
    };
    for (scale, levels) in [(2.0, 4.0), (0.5, 16.0), (8.0, 1.0), (32.0, 1.0)] {
        let second = pooled(scale).second_pass(params);
        let want = SolverParams {
            max_noise_scale: levels,
            noise_known: true,
            ..params
        };
        assert_eq!(second, want, "scale {scale}");
    }
    let stars = sky(4000, 1);
    let (frames, _, _) = noisy_batch(&stars, 44);
    let given = &frames[0].stars;
    let mut out = frames[1].stars.clone();
    scale_sigmas(given, 2.5, &mut out);
    assert_eq!(out.len(), given.len());
    for (s, g) in out.iter().zip(given) {
        assert_eq!(s.sigma_rad, g.sigma_rad * 2.5);
        assert_eq!(
            MeasuredStar {
                sigma_rad: g.sigma_rad,
                ..*s
            },
            *g
        );
    }
}
