//! Criterion bench of reading a saved database (`Database::read_from`: header checks, the
//! arrays into their vectors, the payload checksum and every index check) for the real sky
//! (bundled catalogue at 2025.0, V <= 6.5, square 1024 px fields of 5, 10, 20 and 30 degrees),
//! from bytes in memory and from a file in the page cache, and of saving one.
//!
//! `cargo bench -p boresight-starid --bench database`. Figures: docs/performance.md, "Loading
//! a saved database".

#![allow(clippy::unwrap_used)]

use std::hint::black_box;
use std::io::BufReader;

use boresight_catalog::Catalog;
use boresight_starid::{Database, FieldOfView, IdentificationSky};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

fn benches(c: &mut Criterion) {
    let catalog = Catalog::bundled().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("database");
    group.sample_size(20);
    for fov_deg in [5.0, 10.0, 20.0, 30.0] {
        let field = FieldOfView::pinhole(1024.0, 1024.0, fov_deg).unwrap();
        let db = IdentificationSky::build(&catalog, 2025.0, 6.5, field)
            .unwrap()
            .into_database();
        let mut bytes = Vec::new();
        db.write_to(&mut bytes).unwrap();
        let path = dir.path().join(format!("fov{fov_deg}.db"));
        std::fs::write(&path, &bytes).unwrap();
        eprintln!(
            "{fov_deg} deg: {} triangles, file {:.1} MB",
            db.stats().triangles,
            bytes.len() as f64 / 1e6
        );
        let len = bytes.len() as u64;
        group.bench_function(BenchmarkId::new("read_from_memory", fov_deg), |b| {
            b.iter(|| Database::read_from(black_box(&bytes[..]), len, "bench").unwrap())
        });
        group.bench_function(BenchmarkId::new("read_from_file", fov_deg), |b| {
            b.iter(|| {
                let file = std::fs::File::open(&path).unwrap();
                let len = file.metadata().unwrap().len();
                Database::read_from(BufReader::new(file), len, "bench").unwrap()
            })
        });
        group.bench_function(BenchmarkId::new("write_to_memory", fov_deg), |b| {
            b.iter(|| {
                let mut out = Vec::with_capacity(bytes.len());
                db.write_to(&mut out).unwrap();
                out
            })
        });
    }
    group.finish();
}

criterion_group!(database, benches);
criterion_main!(database);
