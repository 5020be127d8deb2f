//! The image pipeline against truth and theory: centroid RMS over SNR 5..500, the S-curve
//! bias, and the centroid-level sigma against the image-level RMS.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_catalog::{Catalog, Source, Star, StarIndex};
use boresight_frames::{Camera, Icrs, Rotation, UnitVector};

use crate::{
    CameraModel, CentroidNoise, CentroidSimParams, CentroidSimulator, ExtractParams, Extractor,
    GreyImage, Photometry, RenderStar, Renderer, Sensor, SkyView,
};

const SIZE: u32 = 40;

/// Renders one star at a random sub-pixel position near the centre of a small frame, many
/// times, and returns the per-axis RMS error of the extractor's nearest detection, and the
/// fraction of frames where a detection lay within 2 px of the truth.
fn rms_error(
    sensor: Sensor,
    electrons: f64,
    window: f64,
    threshold: f64,
    trials: usize,
    seed: u64,
) -> (f64, f64) {
    let mut renderer = Renderer::new(sensor, SIZE, SIZE).unwrap();
    let mut extractor = Extractor::new(ExtractParams {
        threshold_sigma: threshold,
        min_pixels: 1,
        window_sigma_px: Some(window),
        cell_px: SIZE,
        ..ExtractParams::default()
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut img = GreyImage::filled(1, 1, 16, 0).unwrap();
    let (mut sum2, mut found) = (0.0, 0usize);
    for _ in 0..trials {
        let c = f64::from(SIZE) / 2.0;
        let truth = [c + rng.random::<f64>() - 0.5, c + rng.random::<f64>() - 0.5];
        renderer.render(
            &[RenderStar {
                pixel: truth,
                electrons,
            }],
            &mut rng,
            &mut img,
        );
        let best = extractor
            .extract(&img)
            .iter()
            .map(|d| (d.x - truth[0], d.y - truth[1]))
            .min_by(|a, b| a.0.hypot(a.1).total_cmp(&b.0.hypot(b.1)));
        if let Some((dx, dy)) = best
            && dx.hypot(dy) < 2.0
        {
            sum2 += dx * dx + dy * dy;
            found += 1;
        }
    }
    (
        (sum2 / (2.0 * found.max(1) as f64)).sqrt(),
        found as f64 / trials as f64,
    )
}

/// The paper's sensor with a 16-bit ADC and a deep well, so that even SNR 500 (250 000 e-,
/// 37 000 e- in the peak pixel) does not saturate: the paper's own 10 000 e- well saturates
/// above SNR ~270 (V ~ 0.3), which is a different error.
fn unsaturated() -> Sensor {
    Sensor {
        adc_bits: 16,
        full_well_e: 1.5e5,
        ..Sensor::paper()
    }
}

#[test]
fn centroid_rms_matches_theory_over_snr_5_to_500() {
    let sensor = unsaturated();
    let w = sensor.profile_variance_px2().sqrt();
    println!("snr  electrons  found  rms_px  theory_px  ratio  cramer_rao_px");
    for (k, snr) in [5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0]
        .into_iter()
        .enumerate()
    {
        let n = sensor.electrons_for_snr(snr);
        // A 3-sigma threshold so that SNR-5 stars are found; the nearest detection within
        // 2 px is the star's (false groups in a 40 x 40 frame at 3 sigma: ~2 per frame, but
        // they are rarely that close).
        let (rms, found) = rms_error(sensor, n, w, 3.0, 1500, 100 + k as u64);
        let theory = sensor.centroid_sigma_px(n, w);
        let ratio = rms / theory;
        println!(
            "{snr:5.0} {n:9.1} {found:6.3} {rms:7.4} {theory:9.4} {ratio:6.3} {:9.4}",
            sensor.cramer_rao_sigma_px(n)
        );
        // The target: within 25 % of theory. 3000 axis samples give the RMS to 1.3 %.
        assert!(
            (ratio - 1.0).abs() < 0.25,
            "SNR {snr}: rms {rms} vs theory {theory}"
        );
        // Completeness: a single-pixel 3-sigma threshold finds ~83 % of SNR-5 stars (the
        // peak pixel is then only ~3 sigma), all of the brighter ones.
        let need = if snr < 10.0 { 0.75 } else { 0.99 };
        assert!(found > need, "SNR {snr}: found {found}");
    }
}

/// The extractor's error on a noise-free image of a star at `truth`.
fn noiseless_error(sensor: Sensor, truth: [f64; 2], window: f64) -> [f64; 2] {
    let renderer = Renderer::new(sensor, SIZE, SIZE).unwrap();
    let star = RenderStar {
        pixel: truth,
        electrons: 3.0e5,
    };
    let pixels: Vec<u16> = (0..SIZE * SIZE)
        .map(|i| {
            let e = renderer.expected_star_signal(&[star], i % SIZE, i / SIZE);
            (e + 100.0).round() as u16
        })
        .collect();
    let img = GreyImage::from_pixels(SIZE, SIZE, 16, pixels).unwrap();
    let mut extractor = Extractor::new(ExtractParams {
        window_sigma_px: Some(window),
        cell_px: SIZE,
        ..ExtractParams::default()
    });
    let det = extractor.extract(&img);
    assert_eq!(det.len(), 1);
    [det[0].x - truth[0], det[0].y - truth[1]]
}

/// Largest S-curve bias (px) over sub-pixel phases 0..1 in steps of 0.05.
fn s_curve(psf_sigma: f64) -> f64 {
    let sensor = Sensor {
        psf_sigma_px: psf_sigma,
        ..Sensor::paper()
    };
    let w = sensor.profile_variance_px2().sqrt();
    (0..20)
        .map(|k| {
            let phase = f64::from(k) * 0.05;
            let e = noiseless_error(sensor, [20.0 + phase, 20.3], w);
            e[0].abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn s_curve_bias_is_below_a_fiftieth_of_a_pixel() {
    // The paper's camera (PSF sigma 1 px): the windowed centroid's systematic error is far
    // below the 0.02 px at which the issue asks for a correction. Narrower PSFs, for the
    // record in docs/detector.md.
    for s in [0.4, 0.5, 0.7, 1.0, 1.5] {
        println!("psf sigma {s} px: max |S-curve bias| {:.5} px", s_curve(s));
    }
    let bias = s_curve(1.0);
    // Rounding the image to integer ADU moves a 3e5 e- centroid by ~1e-5 px: the bound is the
    // estimator's, not the test's.
    assert!(bias < 0.02, "{bias}");
}

/// The centroid-level simulator's measured per-axis RMS error for one star of `electrons` at
/// the image centre, over `trials` frames (the simulator's own output, not its formula).
fn simulated_rms(noise: CentroidNoise, electrons: f64, trials: usize, seed: u64) -> f64 {
    let photometry = Photometry::paper();
    let star = Star {
        hip: 1,
        direction: UnitVector::<Icrs>::from_lon_lat(0.0, std::f64::consts::FRAC_PI_2),
        v_mag: photometry.magnitude(electrons),
        b_v: None,
        motion: None,
        source: Source::Hip2,
    };
    let catalog = Catalog::from_stars(vec![star], 2000.0).unwrap();
    let index = StarIndex::new(&catalog, 30.0);
    let view = SkyView::new(CameraModel::paper(), photometry).unwrap();
    let params = CentroidSimParams {
        noise,
        limiting_mag: 25.0,
        ..CentroidSimParams::paper()
    };
    let mut sim = CentroidSimulator::new(view, &index, params).unwrap();
    // Camera +z on the star (ICRS +z): the identity attitude.
    let attitude = Rotation::<Icrs, Camera>::from_wxyz([1.0, 0.0, 0.0, 0.0]).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sum2 = 0.0;
    for _ in 0..trials {
        let frame = sim.simulate(&attitude, &mut rng);
        assert_eq!(frame.centroids.len(), 1);
        let c = &frame.centroids[0];
        // The simulator was given the signal asked for (magnitude round trip, 1e-9).
        assert!((c.electrons / electrons - 1.0).abs() < 1e-9);
        sum2 += (c.pixel[0] - c.true_pixel[0]).powi(2) + (c.pixel[1] - c.true_pixel[1]).powi(2);
    }
    (sum2 / (2.0 * trials as f64)).sqrt()
}

#[test]
fn centroid_level_sigma_matches_image_level_rms() {
    // Same camera, same star: the centroid-level simulator's measured error (FromSensor)
    // against the image-level RMS error, at four signals (SNR 8, 20, 80, 300).
    let sensor = unsaturated();
    let w = sensor.profile_variance_px2().sqrt();
    let model = CentroidNoise::FromSensor {
        sensor,
        window_sigma_px: w,
    };
    for (k, snr) in [8.0, 20.0, 80.0, 300.0].into_iter().enumerate() {
        let n = sensor.electrons_for_snr(snr);
        let (rms, _) = rms_error(sensor, n, w, 3.0, 1200, 300 + k as u64);
        let simulated = simulated_rms(model, n, 2000, 400 + k as u64);
        println!("SNR {snr}: centroid-level RMS {simulated:.4} px, image-level RMS {rms:.4} px");
        // The target: within 20 %. 2400 and 4000 axis samples: 1.4 % and 1.1 %
        // statistical error.
        assert!(
            (simulated / rms - 1.0).abs() < 0.2,
            "SNR {snr}: {simulated} vs {rms}"
        );
    }
}
