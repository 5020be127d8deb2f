//! Criterion bench of reading a saved database (`Database::read_from`: header checks, the
//! arrays into their vectors, the payload checksum and every index check) for the real sky
//! (bundled catalogue at 2025.0, V <= 6.5, square 1024 px fields of 5, 10, 20 and 30 degrees),
//! from bytes in memory and from a file in the page cache, and of saving one.
//!
//! `cargo bench -p boresight-starid --bench database`. Before each field's benches it prints
//! the median wall time and time on the CPU of 21 reads from the file (the CPU figure does not
//! count waiting for a core on a loaded machine). Figures: docs/performance.md, "Loading a
//! saved database".

#![allow(clippy::unwrap_used)]

use std::hint::black_box;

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
        on_cpu_figures(fov_deg, &path);
        group.bench_function(BenchmarkId::new("read_from_memory", fov_deg), |b| {
            b.iter(|| Database::read_from(black_box(&bytes[..]), len, "bench").unwrap())
        });
        group.bench_function(BenchmarkId::new("read_from_file", fov_deg), |b| {
            b.iter(|| {
                let file = std::fs::File::open(&path).unwrap();
                let len = file.metadata().unwrap().len();
                Database::read_from(&file, len, "bench").unwrap()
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

/// Time on the CPU of this thread, nanoseconds (`/proc/thread-self/schedstat`, Linux; user and
/// kernel time, not the time spent waiting for a core), `None` elsewhere.
fn on_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Prints the median wall time and the median time on the CPU of 21 reads of `path`: on a
/// loaded machine the wall time includes waiting for a core, the CPU time does not.
fn on_cpu_figures(fov_deg: f64, path: &std::path::Path) {
    let mut wall = Vec::new();
    let mut cpu = Vec::new();
    for _ in 0..21 {
        let (start, cpu_start) = (std::time::Instant::now(), on_cpu_ns());
        let file = std::fs::File::open(path).unwrap();
        let len = file.metadata().unwrap().len();
        black_box(Database::read_from(&file, len, "bench").unwrap());
        wall.push(start.elapsed().as_secs_f64() * 1e3);
        if let (Some(a), Some(b)) = (cpu_start, on_cpu_ns()) {
            cpu.push((b - a) as f64 / 1e6);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    eprintln!(
        "{fov_deg} deg: read from the file, median of 21: wall {:.1} ms, on the CPU {:.1} ms",
        median(&mut wall),
        median(&mut cpu)
    );
}

criterion_group!(database, benches);
criterion_main!(database);
