//! Criterion benches of the detector: a centroid-level frame for the paper's camera, render
//! plus extract of a 1024 x 1024 frame with ten stars, and extraction from a real 1024 x 768
//! image (skipped with a message when ../shared/real-sky is absent).
//!
//! Each case runs twice: `wall/...` is criterion's wall clock; `cpu/...` times the same loop
//! by the thread's own CPU time (user + system time of `/proc/thread-self/stat`, in 10 ms
//! ticks, so these cases use 10 samples of about a second each), which on a shared, loaded
//! machine is the better estimate of the time on one free core. Where that file is absent the
//! `cpu/` cases are skipped.

#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use boresight_catalog::{Catalog, StarIndex};
use boresight_detector::{
    CameraModel, CentroidNoise, CentroidSimParams, CentroidSimulator, ExtractParams, Extractor,
    GreyImage, Photometry, RenderStar, Renderer, Sensor, SkyView,
};
use boresight_frames::{Camera, Icrs, Rotation};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// This thread's CPU time so far (user + system), ns, or `None` where the kernel does not
/// expose it. Resolution: one clock tick (10 ms at the usual USER_HZ of 100).
fn thread_cpu_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the command name (which may hold spaces) closed by ')': state is field 3,
    // utime field 14, stime field 15.
    let rest = &text[text.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) * 10_000_000)
}

/// Benches `routine` as `wall/<name>` and `cpu/<name>`.
fn both(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    mut routine: impl FnMut(),
) {
    group.sample_size(100);
    group.measurement_time(std::time::Duration::from_secs(3));
    group.bench_function(format!("wall/{name}"), |b| b.iter(&mut routine));
    if thread_cpu_ns().is_some() {
        group.sample_size(10);
        group.measurement_time(std::time::Duration::from_secs(10));
        group.bench_function(format!("cpu/{name}"), |b| {
            b.iter_custom(|iters| {
                let start = thread_cpu_ns().unwrap_or(0);
                for _ in 0..iters {
                    routine();
                }
                std::time::Duration::from_nanos(thread_cpu_ns().unwrap_or(0).saturating_sub(start))
            })
        });
    }
}

fn centroid_level(c: &mut Criterion) {
    let catalog = Catalog::bundled().unwrap();
    let index = StarIndex::new(&catalog, 7.0);
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let attitudes: Vec<_> = (0..1024)
        .map(|_| Rotation::<Icrs, Camera>::uniform(&mut rng))
        .collect();
    let mut group = c.benchmark_group("centroid_level");
    for (name, params) in [
        ("paper_fixed_0.1px", CentroidSimParams::paper()),
        (
            "snr_noise_rolloff_drops_false_magnoise",
            CentroidSimParams {
                noise: CentroidNoise::FromSensor {
                    sensor: Sensor::paper(),
                    window_sigma_px: Sensor::paper().profile_variance_px2().sqrt(),
                },
                rolloff_mag: 0.1,
                drop_probability: 0.1,
                false_stars_per_frame: 1.0,
                mag_sigma: 0.3,
                ..CentroidSimParams::paper()
            },
        ),
    ] {
        let mut sim = CentroidSimulator::new(view, &index, params).unwrap();
        let mut k = 0;
        both(&mut group, name, || {
            k = (k + 1) % attitudes.len();
            black_box(sim.simulate(&attitudes[k], &mut rng).centroids.len());
        });
    }
    group.finish();
}

fn render_extract(c: &mut Criterion) {
    let sensor = Sensor::paper();
    let photometry = Photometry::paper();
    let mut renderer = Renderer::new(sensor, 1024, 1024).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let stars: Vec<RenderStar> = (0..10)
        .map(|k| RenderStar {
            pixel: [
                20.0 + 984.0 * rng.random::<f64>(),
                20.0 + 984.0 * rng.random::<f64>(),
            ],
            electrons: photometry.electrons(2.0 + 0.45 * f64::from(k)),
        })
        .collect();
    let mut img = GreyImage::filled(1024, 1024, 16, 0).unwrap();
    let mut extractor = Extractor::new(ExtractParams {
        window_sigma_px: Some(sensor.profile_variance_px2().sqrt()),
        ..ExtractParams::default()
    });
    let mut group = c.benchmark_group("image_level_1024x1024_10_stars");
    both(&mut group, "render", || {
        renderer.render(black_box(&stars), &mut rng, &mut img)
    });
    renderer.render(&stars, &mut rng, &mut img);
    both(&mut group, "extract", || {
        black_box(extractor.extract(&img).len());
    });
    both(&mut group, "render_and_extract", || {
        renderer.render(black_box(&stars), &mut rng, &mut img);
        black_box(extractor.extract(&img).len());
    });
    group.finish();
}

fn real_image(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/real-sky");
    let name = "2019-07-29T204726_Alt40_Azi-135_Try1.tiff";
    let Ok(bytes) = std::fs::read(dir.join(name)) else {
        eprintln!("skipped real_image: {} not found", dir.join(name).display());
        return;
    };
    let image = GreyImage::decode(&bytes, name).unwrap();
    let mut extractor = Extractor::new(ExtractParams::default());
    let mut group = c.benchmark_group("real_image_1024x768");
    both(&mut group, "extract", || {
        black_box(extractor.extract(&image).len());
    });
    both(&mut group, "decode_tiff", || {
        black_box(GreyImage::decode(&bytes, name).unwrap().width());
    });
    group.finish();
}

criterion_group!(benches, centroid_level, render_extract, real_image);
criterion_main!(benches);
