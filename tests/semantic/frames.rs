//! FRAMES.json (`identify`, `calibrate --frames`, what `centroids` writes): the header and
//! each frame's centroids, fluxes, prior, time and exposure against the rules of
//! `detector/src/frames_file.rs`.

use boresight_detector::frames_file::{FrameTime, FramesFile};

use super::{Spec, Syntax, finite, key_slot, run, u64_ok, unit_within};

const FRAMES: &str = r#"{
  "fov_deg": 5.0,
  "width_px": 1024,
  "height_px": 768,
  "epoch_year": 2025.0,
  "frames": [
    {"id": 17,
     "centroids": [[512.3, 100.25], [80.0, 700.5]],
     "flux": [5400.0, 1200.0],
     "prior_q": [0.5, 0.5, 0.5, 0.5],
     "time": 1.5,
     "exposure_s": 0.03},
    {"id": 18,
     "centroids": [[1025.5, 769.75]],
     "flux": [10.0]}
  ]
}
"#;

/// The header: `fov_deg` in (0, 120), `width_px` and `height_px` integers from 1 to 2^32 - 1,
/// `epoch_year` in [1000, 3000]; each frame: `id` a u64, every centroid on the image or at
/// most 2 px outside it (of the header's size), fluxes finite, `prior_q` of norm within 1e-6
/// of 1 (read as written), `time` finite, `exposure_s` finite and >= 0.
#[test]
fn frames_json_values_of_wrong_meaning_are_refused_by_frame_and_field_or_read_exactly() {
    let t = FRAMES;
    let slots = vec![
        key_slot(t, "fov_deg", 1, 0).edges(&[120.0, 119.999_999, 5e-324, 57.29577951308232]), // 0
        key_slot(t, "width_px", 1, 0).int().edges(&[
            1.0,
            0.0,
            4_294_967_295.0,
            4_294_967_296.0,
            16385.0,
        ]), // 1
        key_slot(t, "height_px", 1, 0)
            .int()
            .edges(&[1.0, 767.0, 766.0, 4_294_967_295.0]), // 2
        key_slot(t, "epoch_year", 1, 0).edges(&[1000.0, 999.999, 3000.0, 3000.001]),          // 3
        key_slot(t, "id", 1, 0).int().edges(&[
            0.0,
            18_446_744_073_709_549_568.0,
            18_446_744_073_709_551_616.0,
        ]), // 4
        key_slot(t, "centroids", 2, 0).edges(&[-2.0, -2.000_001, 1026.0, 1_026.000_001, 770.0]), // 5
        {
            // The second centroid of frame 17.
            let mut s = key_slot(t, "centroids", 4, 0);
            s.spans.drain(..2);
            s.base.drain(..2);
            s.edges(&[770.0, 770.000_1, -2.0])
        }, // 6
        key_slot(t, "flux", 2, 0).edges(&[0.0, -1.0, 1e300]), // 7
        key_slot(t, "prior_q", 4, 0).edges(&[
            0.500_000_9,
            0.500_002,
            std::f64::consts::FRAC_1_SQRT_2,
        ]), // 8
        key_slot(t, "time", 1, 0).edges(&[0.0, -1e9]),        // 9
        key_slot(t, "exposure_s", 1, 0).edges(&[0.0, 5e-324, -5e-324]), // 10
        key_slot(t, "id", 1, 1).int().edges(&[17.0, 0.0]),    // 11
        key_slot(t, "centroids", 2, 1).edges(&[1026.0, 1_026.000_001, 770.0, 770.000_001]), // 12
        key_slot(t, "flux", 1, 1).edges(&[0.0]),              // 13
    ];
    let rule = |v: &[Vec<f64>]| -> Option<usize> {
        // JSON types first (serde), in file order.
        let u32_ok = |x: f64| u64_ok(x) && x <= 4_294_967_295.0;
        let typed = super::first_bad(v, |i, x| match i {
            1 | 2 => u32_ok(x[0]),
            4 | 11 => u64_ok(x[0]),
            _ => finite(x),
        });
        if typed.is_some() {
            return typed;
        }
        let one = |i: usize| v[i][0];
        if !(one(0) > 0.0 && one(0) < 120.0) {
            return Some(0);
        }
        if one(1) == 0.0 {
            return Some(1);
        }
        if one(2) == 0.0 {
            return Some(2);
        }
        if !(1000.0..=3000.0).contains(&one(3)) {
            return Some(3);
        }
        let (w, h) = (one(1), one(2));
        let on = |c: &[f64]| (-2.0..=w + 2.0).contains(&c[0]) && (-2.0..=h + 2.0).contains(&c[1]);
        // Frame 17: centroids, flux, exposure, time, prior; then frame 18.
        for i in [5, 6] {
            if !on(&v[i]) {
                return Some(i);
            }
        }
        if one(10) < 0.0 {
            return Some(10);
        }
        if !unit_within(&v[8], 1e-6) {
            return Some(8);
        }
        if !on(&v[12]) {
            return Some(12);
        }
        None
    };
    let back = |f: &FramesFile, i: usize| {
        let f0 = &f.frames[0];
        let f1 = &f.frames[1];
        Some(match i {
            0 => vec![f.fov_deg],
            1 => vec![f64::from(f.width_px)],
            2 => vec![f64::from(f.height_px)],
            3 => vec![f.epoch_year?],
            4 => vec![f0.id as f64],
            5 => f0.centroids[0].to_vec(),
            6 => f0.centroids[1].to_vec(),
            7 => f0.flux.clone()?,
            8 => f0.prior_q?.to_vec(),
            9 => match f0.time {
                Some(FrameTime::Seconds(t)) => vec![t],
                _ => return None,
            },
            10 => vec![f0.exposure_s?],
            11 => vec![f1.id as f64],
            12 => f1.centroids[0].to_vec(),
            _ => f1.flux.clone()?,
        })
    };
    let read = |text: &str| FramesFile::from_json_str(text, "F.json").map_err(|e| e.to_string());
    let spec = Spec {
        source: "F.json",
        syntax: Syntax::Json,
        base: FRAMES.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("FRAMES.json", &spec, 1500, 7201);
}
