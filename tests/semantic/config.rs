//! The RON configuration readers: the system file, the scenario file, the calibration file
//! (RON and JSON).

use boresight_sim::scenario::Scenario;
use boresight_telemetry::system::System;

use super::{Spec, Syntax, finite, first_bad, key_slot, run, unit_within};

const SYSTEM: &str = "(
  tracker_to_body: (1.0, 0.0, 0.0, 0.0),
  body_to_gimbal_base: (0.5, 0.5, 0.5, 0.5),
  outer_range_deg: (-170.0, 170.0),
  inner_range_deg: (-90.0, 90.0),
  tracker_sigma_arcsec: (5.0, 5.0, 40.0),
  camera_sigma_arcsec: (2.0, 2.0, 30.0),
  epoch: Some(\"2026-03-01T00:00:00 UTC\"),
  tracker_boresight: (0.0, 0.0, 1.0),
  camera_boresight: (0.0, 0.6, 0.8),
  stream_gap_factor: 3.0,
  max_time_offset_s: 0.2,
  orbit_period_s: Some(5400.0),
)
";

/// Edges of a quaternion component of norm 1: within and beyond the 1e-6 tolerance.
const QUATERNION_EDGES: &[f64] = &[
    1.000_000_9,
    1.000_001_1,
    0.999_999_1,
    0.999_998_9,
    -1.0,
    0.5,
];

/// Each value of the system file against the rules of `docs/telemetry.md` (`system.rs`):
/// unit quaternions within 1e-6, ranges finite with min < max, sigmas finite and > 0,
/// boresight axes of norm within 1e-3 of 1, `stream_gap_factor` in [1.5, 100],
/// `max_time_offset_s` in [0.001, 60], `orbit_period_s` in [60, 1e8].
#[test]
fn system_values_of_wrong_meaning_are_refused_by_field_or_read_exactly() {
    let t = SYSTEM;
    let slots = vec![
        key_slot(t, "tracker_to_body", 4, 0)
            .edges(QUATERNION_EDGES)
            .unit(),
        key_slot(t, "body_to_gimbal_base", 4, 0)
            .edges(&[0.500_001, 0.500_000_9, std::f64::consts::FRAC_1_SQRT_2])
            .unit(),
        key_slot(t, "outer_range_deg", 2, 0).edges(&[
            -180.0,
            180.0,
            360.0,
            360.000_000_1,
            -360.0,
            -360.5,
            190.0,
            -std::f64::consts::PI,
            std::f64::consts::PI,
        ]),
        key_slot(t, "inner_range_deg", 2, 0).edges(&[-90.0, 90.0, std::f64::consts::FRAC_PI_2]),
        key_slot(t, "tracker_sigma_arcsec", 3, 0).edges(&[0.0, 5e-324, -5e-324, 1e-300]),
        key_slot(t, "camera_sigma_arcsec", 3, 0).edges(&[0.0, 5e-324, -5e-324]),
        key_slot(t, "tracker_boresight", 3, 0)
            .edges(&[1.001, 1.0011, 0.999, 0.9989])
            .unit(),
        key_slot(t, "camera_boresight", 3, 0)
            .edges(&[0.8008, 0.801, 0.7992])
            .unit(),
        key_slot(t, "stream_gap_factor", 1, 0).edges(&[
            1.5,
            1.4999999999999998,
            100.0,
            100.00000000000001,
        ]),
        key_slot(t, "max_time_offset_s", 1, 0).edges(&[1e-3, 0.000_999_999, 60.0, 60.000_001]),
        key_slot(t, "orbit_period_s", 1, 0).edges(&[60.0, 59.999_999, 1e8, 100_000_000.1]),
    ];
    let rule = |v: &[Vec<f64>]| {
        first_bad(v, |i, x| match i {
            0 | 1 => unit_within(x, 1e-6),
            2 | 3 => {
                finite(x) && x[0] < x[1] && x[0] >= -360.0 && x[1] <= 360.0 && x[1] - x[0] <= 360.0
            }
            4 | 5 => x.iter().all(|s| s.is_finite() && *s > 0.0),
            6 | 7 => unit_within(x, 1e-3),
            8 => (1.5..=100.0).contains(&x[0]),
            9 => (1e-3..=60.0).contains(&x[0]),
            _ => (60.0..=1e8).contains(&x[0]),
        })
    };
    let back = |s: &System, i: usize| {
        let st = &s.streams;
        let v3 = |v: nalgebra::Vector3<f64>| vec![v.x, v.y, v.z];
        Some(match i {
            0 => s.mounts.tracker_to_body.to_wxyz().to_vec(),
            1 => s.mounts.body_to_gimbal_base.to_wxyz().to_vec(),
            2 => vec![s.outer_range_deg.0, s.outer_range_deg.1],
            3 => vec![s.inner_range_deg.0, s.inner_range_deg.1],
            4 => s.tracker_sigma_arcsec.to_vec(),
            5 => s.camera_sigma_arcsec.to_vec(),
            6 => v3(st.tracker_boresight),
            7 => v3(st.camera_boresight),
            8 => vec![st.gap_factor],
            9 => vec![st.max_time_offset_s],
            _ => vec![st.orbit_period_s?],
        })
    };
    let read = |text: &str| System::parse(text, "sys.ron").map_err(|e| e.to_string());
    let spec = Spec {
        source: "sys.ron",
        syntax: Syntax::Ron,
        base: SYSTEM.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("system RON", &spec, 1500, 7001);
}

fn scenario_text() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../crates/sim/presets/beyond-time.ron"
    );
    std::fs::read_to_string(path).unwrap()
}

/// Each number of a scenario with a time section (`beyond-time.ron`) against the table of
/// `crates/sim/src/scenario/ranges.rs` (ranges first, in that table's order, then the rules of a
/// time section: frame interval above 0 and above the exposure, at least 4 samples of each
/// stream in the margin, at most 10^9 samples a stream) and the types' own ranges (frame count
/// 1 to 10^10, angles within +-360 degrees, a range with min <= max).
#[test]
fn scenario_values_of_wrong_meaning_are_refused_by_field_or_read_exactly() {
    let t = scenario_text();
    let t = t.as_str();
    let half = 648_000.0;
    // In file order.
    let slots = vec![
        key_slot(t, "frames", 1, 0)
            .int()
            .edges(&[1.0, 0.0, 1e10, 1e10 + 1.0]), // 0
        key_slot(t, "seed", 1, 0)
            .int()
            .edges(&[18_446_744_073_709_551_615.0]), // 1
        key_slot(t, "frame_interval_s", 1, 0).edges(&[0.0, 0.03, 0.030_000_1, 1e6, 1e6 + 1.0]), // 2
        key_slot(t, "yaw_deg", 1, 0).edges(&[360.0, 360.000_001, -360.0]),                      // 3
        key_slot(t, "rate_deg_s", 3, 0).edges(&[10.0, 10.000_001, -10.0]),                      // 4
        key_slot(t, "outer_deg", 2, 0).edges(&[-360.0, 360.0, 360.1, 90.0]),                    // 5
        key_slot(t, "inner_deg", 2, 0).edges(&[-360.1, 60.0, -30.0]),                           // 6
        key_slot(t, "max_rate_deg_s", 1, 0).edges(&[60.0, 60.000_001, 5e-324]),                 // 7
        key_slot(t, "tracker_noise", 3, 0).edges(&[half, half + 0.001, 0.0]),                   // 8
        key_slot(t, "fov_deg", 1, 0).edges(&[0.1, 0.099_999, 120.0, 119.999_999]),              // 9
        key_slot(t, "width_px", 1, 0)
            .int()
            .edges(&[1.0, 0.0, 16384.0, 16385.0]), // 10
        key_slot(t, "height_px", 1, 0)
            .int()
            .edges(&[16384.0, 16385.0, 65536.0]), // 11
        key_slot(t, "mag_limit", 1, 0).edges(&[-2.0, -2.000_001, 20.0, 20.000_001]), // 12
        key_slot(t, "centroid_sigma_px", 1, 0).edges(&[0.0, 100.0, 100.000_001]),    // 13
        key_slot(t, "mag_sigma", 1, 0).edges(&[0.0, 10.0, 10.000_001]),              // 14
        key_slot(t, "drop_fraction", 1, 0).edges(&[0.0, 1.0, 1.000_000_1]),          // 15
        key_slot(t, "false_stars_per_frame", 1, 0).edges(&[1e4, 10_000.001]),        // 16
        key_slot(t, "base_arcsec", 3, 0).edges(&[half, half + 0.001, -half]),        // 17
        key_slot(t, "nonorthogonality_arcsec", 1, 0).edges(&[-half, -half - 0.001]), // 18
        key_slot(t, "mounting_arcsec", 3, 0).edges(&[half, 648_000.000_1]),          // 19
        key_slot(t, "encoder_offsets_arcsec", 2, 0).edges(&[half, half + 1.0]),      // 20
        key_slot(t, "margin_s", 1, 0).edges(&[0.4, 0.399_999, 0.04]),                // 21
        key_slot(t, "rate_hz", 1, 0)
            .edges(&[1e4, 10_000.001, 0.4, 0.399_999])
            .or_named("tracker")
            .or_named("margin_s"), // 22
        key_slot(t, "fov_deg", 1, 1).edges(&[1.0, 0.999_999, 120.0, 119.999]),       // 23
        key_slot(t, "rate_hz", 1, 1)
            .edges(&[1e4, 10_000.1, 0.4, 0.399_999])
            .or_named("encoders"), // 24
        key_slot(t, "exposure_s", 1, 0).edges(&[0.0, 1.999_999, 2.0]),               // 25
        key_slot(t, "latency_s", 1, 0).edges(&[10.0, 10.000_001, -10.0, -10.1]),     // 26
        key_slot(t, "rate_hz", 1, 2)
            .edges(&[1e4, 10_000.1, 0.4, 0.399_999])
            .or_named("velocity"), // 27
        key_slot(t, "altitude_km", 1, 0).edges(&[100.0, 99.999, 1e6, 1_000_000.1]),  // 28
        key_slot(t, "inclination_deg", 1, 0).edges(&[360.0, 360.000_001, -360.0]),   // 29
        key_slot(t, "raan_deg", 1, 0).edges(&[-360.0, -360.000_001]),                // 30
        key_slot(t, "harmonic", 1, 0)
            .int()
            .edges(&[1.0, 2.0, 3.0, 0.0, 255.0, 256.0]), // 31
        key_slot(t, "cos_arcsec", 3, 0)
            .edges(&[3600.0, 3600.001, -3600.0])
            .or_named("time.breathing"), // 32
        key_slot(t, "sin_arcsec", 3, 0)
            .edges(&[-3600.0, -3600.001])
            .or_named("time.breathing"), // 33
    ];
    let rule = |v: &[Vec<f64>]| -> Option<usize> {
        let within =
            |x: &[f64], lo: f64, hi: f64| x.iter().all(|x| x.is_finite() && *x >= lo && *x <= hi);
        let int_within =
            |x: f64, lo: f64, hi: f64| x.is_finite() && x.fract() == 0.0 && x >= lo && x <= hi;
        let one = |i: usize| v[i][0];
        // The types (serde): checked as the file is read, so first.
        let typed = first_bad(v, |i, x| match i {
            0 => int_within(x[0], 1.0, 1e10),
            1 => super::u64_ok(x[0]),
            10 | 11 => int_within(x[0], 1.0, 1e10),
            31 => int_within(x[0], 0.0, 255.0),
            2 | 13 | 14 | 15 | 16 | 25 => x[0].is_finite() && x[0] >= 0.0,
            3 | 29 | 30 => x[0].is_finite() && x[0].abs() <= 360.0,
            5 | 6 => finite(x) && x[0] <= x[1] && x[0] >= -360.0 && x[1] <= 360.0,
            7 | 9 | 21 | 22 | 23 | 24 | 27 | 28 => x[0].is_finite() && x[0] > 0.0,
            8 => x.iter().all(|s| s.is_finite() && *s >= 0.0),
            _ => true,
        });
        if typed.is_some() {
            return typed;
        }
        // The ranges, in the order of `ranges.rs`'s table.
        let order: &[(usize, f64, f64)] = &[
            (2, 0.0, 1e6),
            (8, 0.0, half),
            (9, 0.1, 120.0),
            (10, 1.0, 16384.0),
            (11, 1.0, 16384.0),
            (12, -2.0, 20.0),
            (13, 0.0, 100.0),
            (14, 0.0, 10.0),
            (15, 0.0, 1.0),
            (16, 0.0, 1e4),
            (17, -half, half),
            (18, -half, half),
            (19, -half, half),
            (20, -half, half),
            (4, -10.0, 10.0),
            (7, 0.0, 60.0),
            (22, 0.0, 1e4),
            (24, 0.0, 1e4),
            (27, 0.0, 1e4),
            (26, -10.0, 10.0),
            (23, 1.0, 120.0),
            (28, 100.0, 1e6),
            (32, -3600.0, 3600.0),
            (33, -3600.0, 3600.0),
        ];
        for &(i, lo, hi) in order {
            let open_max = matches!(i, 9 | 23);
            if !within(&v[i], lo, hi) || (open_max && v[i][0] >= hi) {
                return Some(i);
            }
        }
        // The time section's rules.
        let interval = one(2);
        if interval <= 0.0 {
            return Some(2);
        }
        if one(25) >= interval {
            return Some(25);
        }
        let margin = one(21);
        let span = 2.0 * margin + interval * (one(0) - 1.0);
        for rate in [22, 24, 27] {
            if margin * one(rate) < 4.0 {
                return Some(21);
            }
            if span * one(rate) > 1e9 {
                return Some(rate);
            }
        }
        if !(1.0..=2.0).contains(&one(31)) {
            return Some(31);
        }
        None
    };
    let back = |s: &Scenario, i: usize| {
        use boresight_sim::scenario::{AttitudeSchedule, GimbalSchedule, TruthSpec};
        let time = s.time.as_ref()?;
        let c = &s.camera;
        let t3 = |t: (f64, f64, f64)| vec![t.0, t.1, t.2];
        Some(match i {
            0 => vec![s.frames.get() as f64],
            2 => vec![s.frame_interval_s.get()],
            3 | 4 => match s.attitude {
                AttitudeSchedule::Spin { yaw_deg, .. } if i == 3 => vec![yaw_deg.get()],
                AttitudeSchedule::Spin { rate_deg_s, .. } => t3(rate_deg_s),
                _ => return None,
            },
            5..=7 => match s.gimbal {
                GimbalSchedule::Scan { outer_deg: r, .. } if i == 5 => vec![r.min, r.max],
                GimbalSchedule::Scan { inner_deg: r, .. } if i == 6 => vec![r.min, r.max],
                GimbalSchedule::Scan { max_rate_deg_s, .. } => vec![max_rate_deg_s.get()],
                _ => return None,
            },
            8 => vec![s.tracker_noise.x, s.tracker_noise.y, s.tracker_noise.z],
            9 => vec![c.fov_deg.get()],
            10 => vec![c.width_px.get() as f64],
            11 => vec![c.height_px.get() as f64],
            12 => vec![c.mag_limit],
            13 => vec![c.centroid_sigma_px.get()],
            14 => vec![c.mag_sigma.get()],
            15 => vec![c.drop_fraction.get()],
            16 => vec![c.false_stars_per_frame.get()],
            17..=20 => match s.truth {
                TruthSpec::Chain {
                    base_arcsec,
                    nonorthogonality_arcsec,
                    mounting_arcsec,
                    encoder_offsets_arcsec: e,
                } => match i {
                    17 => t3(base_arcsec),
                    18 => vec![nonorthogonality_arcsec],
                    19 => t3(mounting_arcsec),
                    _ => vec![e.0, e.1],
                },
                _ => return None,
            },
            21 => vec![time.margin_s.get()],
            22 => vec![time.tracker.rate_hz.get()],
            23 => vec![time.tracker.fov_deg.get()],
            24 => vec![time.encoders.rate_hz.get()],
            25 => vec![time.camera.exposure_s.get()],
            26 => vec![time.camera.latency_s],
            27 => vec![time.velocity.as_ref()?.rate_hz.get()],
            28 => vec![time.orbit.as_ref()?.altitude_km.get()],
            29 => vec![time.orbit.as_ref()?.inclination_deg.get()],
            30 => vec![time.orbit.as_ref()?.raan_deg.get()],
            31 => vec![f64::from(time.breathing.first()?.harmonic)],
            32 => t3(time.breathing.first()?.cos_arcsec),
            33 => t3(time.breathing.first()?.sin_arcsec),
            _ => return None,
        })
    };
    let read = |text: &str| Scenario::parse(text, "sc.ron").map_err(|e| e.to_string());
    let spec = Spec {
        source: "sc.ron",
        syntax: Syntax::Ron,
        base: t.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("scenario RON", &spec, 2000, 7002);
}
