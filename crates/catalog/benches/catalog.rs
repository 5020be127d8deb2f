//! Criterion benchmarks of the catalogue: loading the bundled CSV, building the index, and a
//! 3.5 degree cone search at V <= 6.5 around seeded random directions. Results and the
//! command are in `docs/performance.md`.

#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;

use boresight_catalog::{Catalog, StarIndex, random_direction};
use criterion::{Criterion, criterion_group, criterion_main};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

fn load(c: &mut Criterion) {
    // The parse itself (Catalog::bundled() caches it after the first call).
    let text = Catalog::bundled_csv_text();
    c.bench_function("catalog/load_bundled", |b| {
        b.iter(|| black_box(Catalog::parse_bundled_csv(black_box(text), "bundled").unwrap()))
    });
    c.bench_function("catalog/bundled_cached_copy", |b| {
        b.iter(|| black_box(Catalog::bundled().unwrap()))
    });
}

fn index_build(c: &mut Criterion) {
    let catalog = Catalog::bundled().unwrap();
    c.bench_function("catalog/index_build_v7.5", |b| {
        b.iter(|| black_box(StarIndex::new(black_box(&catalog), 7.5)))
    });
    c.bench_function("catalog/index_build_v6.5", |b| {
        b.iter(|| black_box(StarIndex::new(black_box(&catalog), 6.5)))
    });
}

fn cone(c: &mut Criterion) {
    let catalog = Catalog::bundled().unwrap();
    let index = StarIndex::new(&catalog, 6.5);
    let mut rng = ChaCha8Rng::seed_from_u64(35);
    let centres: Vec<_> = (0..4096).map(|_| random_direction(&mut rng)).collect();
    let radius = 3.5f64.to_radians();
    let mut out = Vec::with_capacity(256);
    let mut k = 0usize;
    c.bench_function("catalog/cone_3.5deg_v6.5", |b| {
        b.iter(|| {
            k = (k + 1) % centres.len();
            index.cone_into(black_box(&centres[k]), radius, &mut out);
            black_box(out.len())
        })
    });
}

criterion_group!(benches, load, index_build, cone);
criterion_main!(benches);
