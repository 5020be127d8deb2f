//! Criterion benches of QUEST and the q-method on 3, 6 and 30 stars in a 5 degree field.
//!
//! `cargo bench -p boresight-starid --bench quest`. Each scene is seeded: a random attitude,
//! stars uniform in a cone of 2.5 degree radius about the optical axis, 5 arcsec of noise.

#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;
use std::hint::black_box;

use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, UnitVector};
use boresight_starid::attitude::{Observation, q_method, quest};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn scene(seed: u64, n: usize) -> Vec<Observation> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || rng.sample::<f64, _>(StandardNormal);
    let q = Quaternion::new(normal(), normal(), normal(), normal());
    let truth =
        Rotation::<Icrs, Camera>::from_quaternion_unchecked(UnitQuaternion::new_normalize(q));
    let sigma = 5.0 / ARCSEC_PER_RAD;
    let radius = 2.5 * PI / 180.0;
    (0..n)
        .map(|_| {
            let cos_rho = 1.0 - rng.random::<f64>() * (1.0 - radius.cos());
            let sin_rho = (1.0 - cos_rho * cos_rho).sqrt();
            let phi = 2.0 * PI * rng.random::<f64>();
            let b = Vector3::new(sin_rho * phi.cos(), sin_rho * phi.sin(), cos_rho);
            let reference = truth.inverse().apply(&UnitVector::from_unit_unchecked(b));
            let e1 = b.cross(&Vector3::x()).normalize();
            let e2 = b.cross(&e1);
            let noise = e1 * rng.sample::<f64, _>(StandardNormal)
                + e2 * rng.sample::<f64, _>(StandardNormal);
            let observed = UnitVector::try_from_vector(b + noise * sigma).unwrap();
            Observation::new(reference, observed, sigma)
        })
        .collect()
}

fn attitude(c: &mut Criterion) {
    let mut group = c.benchmark_group("attitude");
    for n in [3usize, 6, 30] {
        let obs = scene(42 + n as u64, n);
        // The benches measure the solver, not a refusal: check the scene is solvable.
        quest(&obs).unwrap();
        group.bench_with_input(BenchmarkId::new("quest", n), &obs, |b, obs| {
            b.iter(|| quest(black_box(obs)).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("q_method", n), &obs, |b, obs| {
            b.iter(|| q_method(black_box(obs)).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, attitude);
criterion_main!(benches);
