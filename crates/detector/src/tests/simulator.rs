//! The centroid-level simulator on the bundled catalogue.

use boresight_catalog::{Catalog, StarIndex};
use boresight_frames::{Camera, Icrs, Rotation, UnitVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{
    CameraModel, CentroidNoise, CentroidSimParams, CentroidSimulator, Photometry, Sensor, SkyView,
};

fn index() -> StarIndex {
    let catalog = Catalog::bundled().unwrap();
    StarIndex::new(&catalog, 7.5)
}

#[test]
fn stars_in_view_match_brute_force() {
    let index = index();
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    let camera = CameraModel::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut total = 0;
    for _ in 0..300 {
        let att = Rotation::<Icrs, Camera>::uniform(&mut rng);
        let seen = view.stars_in_view(&index, &att, 6.5);
        // Oracle: project every catalogue star.
        let brute: Vec<u32> = index
            .stars()
            .iter()
            .filter(|s| s.v_mag <= 6.5)
            .filter(|s| {
                let d: UnitVector<Camera> = att.apply(&s.direction);
                camera.project_in_image(&d).is_some()
            })
            .map(|s| s.hip)
            .collect();
        let got: Vec<u32> = seen.iter().map(|s| s.hip).collect();
        assert_eq!(got, brute, "brightest-first lists differ");
        for s in &seen {
            // The reported pixel is the camera's projection, and the signal the photometry's.
            let d = att.apply(&index.stars()[s.index].direction);
            let p = camera.project(&d).unwrap();
            // Quaternion vs matrix rotation: rounding, ~1e-12 px at f = 11 727 px.
            assert!((p[0] - s.pixel[0]).abs() < 1e-9 && (p[1] - s.pixel[1]).abs() < 1e-9);
            assert_eq!(s.electrons, Photometry::paper().electrons(s.v_mag));
        }
        total += seen.len();
    }
    // 5 x 5 deg to V 6.5 holds about 5.5 stars on average (the sky's 8 900 such stars over
    // 41 253 deg^2 is 0.216 per deg^2, times 25); 300 fields: a wide band for clustering.
    let mean = total as f64 / 300.0;
    assert!((3.5..8.0).contains(&mean), "{mean}");
}

#[test]
fn fixed_noise_statistics_and_ordering() {
    let index = index();
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    let mut sim = CentroidSimulator::new(view, &index, CentroidSimParams::paper()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut sum2, mut n) = (0.0, 0usize);
    for _ in 0..2000 {
        let att = Rotation::<Icrs, Camera>::uniform(&mut rng);
        let frame = sim.simulate(&att, &mut rng);
        // Only noise pushing a star off the image can lose one here.
        assert!(frame.centroids.len() <= frame.in_view);
        for w in frame.centroids.windows(2) {
            assert!(w[0].mag <= w[1].mag, "brightest first");
        }
        for c in &frame.centroids {
            assert!(c.hip.is_some());
            sum2 += (c.pixel[0] - c.true_pixel[0]).powi(2) + (c.pixel[1] - c.true_pixel[1]).powi(2);
            n += 2;
        }
    }
    let rms = (sum2 / n as f64).sqrt();
    // ~20 000 axis samples: the RMS's standard error is 0.1 / sqrt(2 n) < 0.5 %; 3 %.
    assert!((rms - 0.1).abs() < 0.003, "{rms} from {n}");
}

#[test]
fn roll_off_drops_false_stars_and_mag_noise() {
    let index = index();
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    let params = CentroidSimParams {
        noise: CentroidNoise::FromSensor {
            sensor: Sensor::paper(),
            window_sigma_px: Sensor::paper().profile_variance_px2().sqrt(),
        },
        rolloff_mag: 0.2,
        drop_probability: 0.1,
        false_stars_per_frame: 1.0,
        mag_sigma: 0.3,
        ..CentroidSimParams::paper()
    };
    let mag_of: std::collections::HashMap<u32, f64> =
        index.stars().iter().map(|s| (s.hip, s.v_mag)).collect();
    let mut sim = CentroidSimulator::new(view, &index, params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let frames = 4000;
    let (mut false_seen, mut false_added, mut real) = (0, 0, 0);
    let (mut bright_in, mut bright_kept) = (0usize, 0usize);
    let mut reordered = 0;
    for _ in 0..frames {
        let att = Rotation::<Icrs, Camera>::uniform(&mut rng);
        // Bright stars (V < 5.5, detection probability 1 - 3e-7) in view, for the drop rate.
        bright_in += view_bright(&sim, &index, &att);
        let frame = sim.simulate(&att, &mut rng);
        false_added += frame.false_stars;
        false_seen += frame.centroids.iter().filter(|c| c.hip.is_none()).count();
        real += frame.centroids.iter().filter(|c| c.hip.is_some()).count();
        bright_kept += frame
            .centroids
            .iter()
            .filter(|c| c.hip.is_some_and(|h| mag_of[&h] < 5.5))
            .count();
        let mags: Vec<f64> = frame
            .centroids
            .iter()
            .filter_map(|c| c.hip.map(|h| mag_of[&h]))
            .collect();
        if mags.windows(2).any(|w| w[0] > w[1]) {
            reordered += 1;
        }
    }
    // False stars: Poisson mean 1 per frame, all kept: 4000 +- 63 (4 sigma = 250).
    assert_eq!(false_seen, false_added);
    assert!((false_added as i64 - 4000).abs() < 250, "{false_added}");
    // Drops: 10 % of bright stars (binomial; a few thousand stars: 4 sigma < 2 %), less the
    // few pushed off the image by noise.
    let kept = bright_kept as f64 / bright_in as f64;
    assert!((kept - 0.9).abs() < 0.02, "{kept} of {bright_in}");
    // Magnitude noise of 0.3 mag reorders the true ranking in a good share of frames.
    assert!(reordered > frames / 10, "{reordered}");
    assert!(real > 0);
}

fn view_bright(
    sim: &CentroidSimulator<'_>,
    index: &StarIndex,
    att: &Rotation<Icrs, Camera>,
) -> usize {
    sim.view().stars_in_view(index, att, 5.5).len()
}

#[test]
fn detection_probability_follows_the_roll_off() {
    let index = index();
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    // 6.5 + 4 x 0.2 = 7.3: inside the bundled catalogue's V 7.5.
    let params = CentroidSimParams {
        rolloff_mag: 0.2,
        ..CentroidSimParams::paper()
    };
    let mut sim = CentroidSimulator::new(view, &index, params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    // Stars in view between 6.4 and 6.6 vs those detected: the probability at 6.5 is 0.5 and
    // the band's average about 0.5 too (the roll-off is odd about the limit, the magnitude
    // distribution nearly flat across 0.2 mag).
    let (mut seen, mut detected) = (0usize, 0usize);
    for _ in 0..6000 {
        let att = Rotation::<Icrs, Camera>::uniform(&mut rng);
        let band: Vec<u32> = view
            .stars_in_view(&index, &att, 6.6)
            .iter()
            .filter(|s| s.v_mag > 6.4)
            .map(|s| s.hip)
            .collect();
        seen += band.len();
        let frame = sim.simulate(&att, &mut rng);
        detected += frame
            .centroids
            .iter()
            .filter(|c| c.hip.is_some_and(|h| band.contains(&h)))
            .count();
    }
    let p = detected as f64 / seen as f64;
    // Binomial on ~3000 stars: sd 0.009; the magnitude distribution's slope adds ~0.01.
    assert!((p - 0.5).abs() < 0.05, "{p} of {seen}");
}

#[test]
fn refuses_a_shallow_index_and_bad_params() {
    let catalog = Catalog::bundled().unwrap();
    let shallow = StarIndex::new(&catalog, 6.0);
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    let e = CentroidSimulator::new(view, &shallow, CentroidSimParams::paper()).unwrap_err();
    assert!(e.to_string().contains("index.max_v"), "{e}");
    let deep = StarIndex::new(&catalog, 7.0);
    let bad = CentroidSimParams {
        drop_probability: 1.5,
        ..CentroidSimParams::paper()
    };
    let e = CentroidSimulator::new(view, &deep, bad).unwrap_err();
    assert!(e.to_string().contains("drop_probability"), "{e}");
}

#[test]
fn same_seed_same_frames() {
    let index = index();
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    let params = CentroidSimParams {
        false_stars_per_frame: 0.5,
        mag_sigma: 0.2,
        ..CentroidSimParams::paper()
    };
    let run = |seed| {
        let mut sim = CentroidSimulator::new(view, &index, params).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..50)
            .map(|_| {
                let att = Rotation::<Icrs, Camera>::uniform(&mut rng);
                sim.simulate(&att, &mut rng).clone()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(4), run(4));
    assert_ne!(run(4), run(5));
}

#[test]
fn frames_file_round_trip() {
    let index = index();
    let view = SkyView::new(CameraModel::paper(), Photometry::paper()).unwrap();
    let params = CentroidSimParams {
        false_stars_per_frame: 1.0,
        ..CentroidSimParams::paper()
    };
    let mut sim = CentroidSimulator::new(view, &index, params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let frames: Vec<_> = (0..20)
        .map(|id| {
            let att = Rotation::<Icrs, Camera>::uniform(&mut rng);
            sim.simulate(&att, &mut rng)
                .to_frame_entry(id, Some(att.to_wxyz()))
        })
        .collect();
    let file = crate::frames_file::FramesFile {
        fov_deg: 5.0,
        width_px: 1024,
        height_px: 1024,
        epoch_year: Some(2000.0),
        frames,
    };
    let back =
        crate::frames_file::FramesFile::from_json_str(&file.to_json_string(), "sim.json").unwrap();
    // serde_json's default float parser can be 1 ulp off the shortest representation it
    // wrote: compare numbers to 1e-9 (pixels, e-), the rest exactly.
    assert_eq!(back.frames.len(), file.frames.len());
    for (a, b) in back.frames.iter().zip(&file.frames) {
        assert_eq!(
            (a.id, &a.truth, a.centroids.len()),
            (b.id, &b.truth, b.centroids.len())
        );
        for (p, q) in a.centroids.iter().zip(&b.centroids) {
            assert!((p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9);
        }
        let (fa, fb) = (a.flux.as_ref().unwrap(), b.flux.as_ref().unwrap());
        assert!(fa.iter().zip(fb).all(|(x, y)| (x - y).abs() < 1e-9));
    }
    assert_eq!(back.camera().unwrap(), CameraModel::paper());
}
