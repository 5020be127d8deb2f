//! Criterion benches of star identification on the real sky (bundled catalogue, V <= 6.5,
//! 5 degree 1024 x 1024 px field, 0.1 px noise): `identify` per frame for 3, 4, 6 and 12
//! stars, the triangle range query, and the database build.
//!
//! `cargo bench -p boresight-starid --bench identify`. Frames are seeded: random attitudes
//! whose field shows at least `n` stars, cut to the `n` brightest.

#![allow(clippy::unwrap_used)]

use std::hint::black_box;

use boresight_catalog::Catalog;
use boresight_frames::UnitVector;
use boresight_starid::{
    Database, DatabaseParams, FieldOfView, MeasuredStar, ReferenceStar, Solver, SolverParams,
    TriangleScratch,
};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const FRAMES: usize = 64;

fn sky() -> Vec<ReferenceStar> {
    let catalog = Catalog::bundled()
        .unwrap()
        .filter_magnitude(6.5)
        .propagate_to(2025.0);
    catalog.stars().iter().map(ReferenceStar::from).collect()
}

fn field() -> FieldOfView {
    FieldOfView::pinhole(1024.0, 1024.0, 5.0).unwrap()
}

/// `FRAMES` frames of exactly `n` stars (the `n` brightest of fields showing at least `n`).
fn frames(stars: &[ReferenceStar], n: usize, seed: u64) -> Vec<Vec<MeasuredStar>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let f = field();
    let sigma = 0.1 * f.tan_half_x() / 512.0;
    let mut out = Vec::new();
    while out.len() < FRAMES {
        let mut normal = || rng.sample::<f64, _>(StandardNormal);
        let q =
            UnitQuaternion::new_normalize(Quaternion::new(normal(), normal(), normal(), normal()));
        let mut seen: Vec<(f64, MeasuredStar)> = stars
            .iter()
            .filter_map(|s| {
                let v = q * s.direction.as_vector();
                f.contains(&v).then_some((s.v_mag, v))
            })
            .map(|(m, v)| {
                let t = Vector3::new(
                    v.x / v.z + sigma * normal(),
                    v.y / v.z + sigma * normal(),
                    1.0,
                );
                let direction = UnitVector::from_unit_unchecked(t.normalize());
                (
                    m,
                    MeasuredStar {
                        direction,
                        sigma_rad: sigma,
                        magnitude: Some(m),
                    },
                )
            })
            .collect();
        if seen.len() < n {
            continue;
        }
        seen.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.push(seen.into_iter().take(n).map(|s| s.1).collect());
    }
    out
}

fn benches(c: &mut Criterion) {
    let stars = sky();
    let params = DatabaseParams::new(field(), 6.5);
    let db = Database::build(&stars, params).unwrap();

    let mut group = c.benchmark_group("identify");
    for n in [3usize, 4, 6, 12] {
        let frames = frames(&stars, n, 100 + n as u64);
        let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
        let mut i = 0;
        group.bench_with_input(
            BenchmarkId::new("lost_in_space_stars", n),
            &frames,
            |b, frames| {
                b.iter(|| {
                    i = (i + 1) % frames.len();
                    solver.identify(black_box(&frames[i]), None).unwrap()
                })
            },
        );
    }
    group.finish();

    // The range query of the first triangle of each 6-star frame, at the default tolerance
    // for 0.1 px (half-width of the box: sqrt(21.1 * 2) sigma).
    let frames = frames(&stars, 6, 7);
    let queries: Vec<[f64; 3]> = frames
        .iter()
        .map(|f| {
            let d = |i: usize| f[i].direction;
            let mut s = [
                d(1).angle_to(&d(2)),
                d(0).angle_to(&d(2)),
                d(0).angle_to(&d(1)),
            ];
            s.sort_by(f64::total_cmp);
            s
        })
        .collect();
    let half_width = (21.1f64 * 2.0).sqrt() * frames[0][0].sigma_rad;
    let mut scratch = TriangleScratch::default();
    let mut i = 0;
    c.bench_function("triangle_range_query", |b| {
        b.iter(|| {
            i = (i + 1) % queries.len();
            let mut hits = 0u32;
            db.visit_triangles_near(black_box(queries[i]), half_width, &mut scratch, |_| {
                hits += 1
            });
            hits
        })
    });

    let mut group = c.benchmark_group("database");
    group.sample_size(10);
    group.bench_function("build_5deg_v6.5", |b| {
        b.iter(|| Database::build(black_box(&stars), params).unwrap())
    });
    group.finish();
}

criterion_group!(identify, benches);
criterion_main!(identify);
