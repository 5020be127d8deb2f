//! The sensor-stream CSV readers (`calibrate --tracker/--encoders/--camera/--velocity`,
//! `predict --times`), strict: each row's values against the rules of `streams.rs`'s module
//! documentation, times strictly increasing from row to row.

use std::ops::Range;

use boresight_telemetry::streams::{
    Keep, read_camera, read_encoders, read_query_times, read_tracker, read_velocity,
};
use boresight_telemetry::system::System;
use boresight_telemetry::time::Timeline;

use super::{Slot, Spec, Syntax, csv_slot, finite, run, u64_ok, unit_within};

const SYSTEM: &str = "(
  tracker_to_body: (1.0, 0.0, 0.0, 0.0),
  body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),
  outer_range_deg: (-170.0, 170.0),
  inner_range_deg: (-90.0, 90.0),
  epoch: Some(\"2026-03-01T00:00:00 UTC\"),
)";

fn system() -> System {
    System::parse(SYSTEM, "sys.ron").unwrap()
}

fn timeline(system: &System) -> Timeline {
    Timeline::at(system.streams.epoch.unwrap())
}

/// The stream files' tolerance on a quaternion's norm (`telemetry::QUATERNION_NORM_TOLERANCE`).
const NORM: f64 = 1e-3;

/// A column group of each data row: its cells and the names an error may use.
type Group = (Range<usize>, &'static [&'static str]);

/// The slots of every data row of `text` (rows from line `first`), group by group: slot
/// `row * groups.len() + g`.
fn table(text: &str, first: usize, rows: usize, groups: &[Group]) -> Vec<Slot> {
    let mut out = Vec::new();
    for r in 0..rows {
        for (cells, names) in groups {
            out.push(csv_slot(text, first + r, cells.clone(), names));
        }
    }
    out
}

/// A row's first bad slot: by the rules in row order, times checked as they come.
fn rows_rule(
    v: &[Vec<f64>],
    groups: usize,
    rows: usize,
    ok: impl Fn(usize, usize, &[f64], f64) -> bool,
) -> Option<usize> {
    let mut last = f64::NEG_INFINITY;
    for r in 0..rows {
        let t = v[r * groups][0];
        if !(t.is_finite() && t > last) {
            return Some(r * groups);
        }
        for g in 1..groups {
            if !ok(r, g, &v[r * groups + g], last) {
                return Some(r * groups + g);
            }
        }
        last = t;
    }
    None
}

const TIME: &[&str] = &["time"];
const Q: &[&str] = &["qw..qz", "qw", "qx", "qy", "qz"];

const TRACKER: &str =
    "time,qw,qx,qy,qz,tracker_sigma_x_arcsec,tracker_sigma_y_arcsec,tracker_sigma_roll_arcsec
0.0,1.0,0.0,0.0,0.0,2.0,2.0,20.0
0.1,0.9999999,0.0001,0.0,0.0,2.0,2.5,20.0
0.2,0.9999996,0.0002,0.0001,0.0,2.0,2.0,20.0
0.3,0.9999991,0.0003,0.0001,0.0001,2.0,2.0,15.0
";

/// Tracker rows: times finite and increasing, quaternions of norm within 1e-3 of 1, sigmas
/// finite and > 0.
#[test]
fn tracker_rows_of_wrong_meaning_are_refused_by_column_or_read_exactly() {
    let groups: &[Group] = &[(0..1, TIME), (1..5, Q), (5..8, &["tracker_sigma"])];
    let mut slots = table(TRACKER, 2, 4, groups);
    for s in &mut slots {
        s.edges = if s.names[0] == "time" {
            vec![0.1, 0.2, 0.3, 0.30000000000000004, 1e9]
        } else if s.names[0] == "qw..qz" {
            vec![1.0009, 1.0011, 0.9989, 0.9991]
        } else {
            vec![0.0, 5e-324, -5e-324]
        };
        if s.names[0] == "qw..qz" {
            s.unit = true;
        }
    }
    let system = system();
    let read = |text: &str| {
        read_tracker(
            text.as_bytes(),
            "T.csv",
            &system,
            &mut timeline(&system),
            false,
            &Keep::All,
        )
        .map_err(|e| e.to_string())
    };
    let rule = |v: &[Vec<f64>]| {
        rows_rule(v, 3, 4, |_, g, x, _| match g {
            1 => unit_within(x, NORM),
            _ => x.iter().all(|s| s.is_finite() && *s > 0.0),
        })
    };
    let back = |s: &boresight_telemetry::streams::TrackerStream, i: usize| {
        let (r, g) = (i / 3, i % 3);
        Some(match g {
            0 => vec![s.times.times[r]],
            1 => s.attitudes[r]
                .coords
                .as_slice()
                .iter()
                .copied()
                .cycle()
                .skip(3)
                .take(4)
                .collect(),
            _ => s.sigmas_arcsec.as_ref()?[r].to_vec(),
        })
    };
    let spec = Spec {
        source: "T.csv",
        syntax: Syntax::Csv,
        base: TRACKER.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("tracker CSV", &spec, 1000, 7101);
}

const ENCODERS: &str = "time,outer_deg,inner_deg
0.00,10.0,-5.0
0.01,10.01,-5.01
# a comment
0.02,10.02,-5.02
0.03,169.99,89.99
";

/// Encoder rows: times finite and increasing, angles within the system file's ranges
/// (outer [-170, 170], inner [-90, 90] degrees), read as radians.
#[test]
fn encoder_rows_of_wrong_meaning_are_refused_by_column_or_read_exactly() {
    let mut slots = Vec::new();
    for line in [2, 3, 5, 6] {
        slots.push(csv_slot(ENCODERS, line, 0..1, TIME).edges(&[0.01, 0.02, 0.03, 1e9]));
        slots.push(
            csv_slot(ENCODERS, line, 1..2, &["outer_deg"])
                .edges(&[
                    170.0,
                    170.00000000000003,
                    -170.0,
                    180.0,
                    0.17453292519943295,
                ])
                .rel(1e-15),
        );
        slots.push(
            csv_slot(ENCODERS, line, 2..3, &["inner_deg"])
                .edges(&[90.0, 90.00000000000001, -90.0, -std::f64::consts::FRAC_PI_2])
                .rel(1e-15),
        );
    }
    let system = system();
    let read = |text: &str| {
        read_encoders(
            text.as_bytes(),
            "E.csv",
            &system,
            &mut timeline(&system),
            false,
            &Keep::All,
        )
        .map_err(|e| e.to_string())
    };
    let rule = |v: &[Vec<f64>]| {
        rows_rule(v, 3, 4, |_, g, x, _| match g {
            1 => finite(x) && (-170.0..=170.0).contains(&x[0]),
            _ => finite(x) && (-90.0..=90.0).contains(&x[0]),
        })
    };
    let back = |s: &boresight_telemetry::streams::EncoderStream, i: usize| {
        let (r, g) = (i / 3, i % 3);
        let deg = 180.0 / std::f64::consts::PI;
        Some(match g {
            0 => vec![s.times.times[r]],
            1 => vec![s.outer[r] * deg],
            _ => vec![s.inner[r] * deg],
        })
    };
    let spec = Spec {
        source: "E.csv",
        syntax: Syntax::Csv,
        base: ENCODERS.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("encoders CSV", &spec, 1000, 7102);
}

const CAMERA: &str = "time,exposure_s,qw,qx,qy,qz,frame_id,camera_cov_xx_arcsec2,camera_cov_xy_arcsec2,camera_cov_xz_arcsec2,camera_cov_yy_arcsec2,camera_cov_yz_arcsec2,camera_cov_zz_arcsec2
0.05,0.03,0.5,0.5,0.5,0.5,1,1.0,0.2,0.5,1.2,-0.4,100.0
2.05,0.03,0.5,0.5001,0.5,0.4999,2,1.0,0.2,0.5,1.2,-0.4,100.0
4.05,0.03,0.5,0.5,0.5,0.5,3,4.0,0.0,0.0,4.0,0.0,400.0
";

/// Camera rows: times finite and increasing; exposures finite, >= 0 and no longer than the
/// gap since the previous frame; quaternions of norm within 1e-3; frame ids non-negative
/// integers; covariances (arcsec^2, the upper triangle) positive definite.
#[test]
fn camera_rows_of_wrong_meaning_are_refused_by_column_or_read_exactly() {
    let cov: &[&str] = &["camera_cov"];
    let groups: &[Group] = &[
        (0..1, TIME),
        (1..2, &["exposure_s"]),
        (2..6, Q),
        (6..7, &["frame_id"]),
        (7..13, cov),
    ];
    let mut slots = table(CAMERA, 2, 3, groups);
    for (i, s) in slots.iter_mut().enumerate() {
        *s = s.clone().edges(match i % 5 {
            0 => &[0.05, 2.05, 4.05, 2.0800000000000005],
            1 => &[0.0, 2.0, 1.9999999999999998, 1.99, 5e-324],
            2 => &[1.0009, 1.0011, 0.9989],
            3 => &[
                0.0,
                18_446_744_073_709_551_615.0,
                18_446_744_073_709_551_616.0,
            ],
            _ => &[
                0.0,
                1e-300,
                0.2,
                1.0954451150103321,
                1.0954451150103324,
                1e300,
            ],
        });
        if i % 5 == 2 {
            s.unit = true;
        }
        if i % 5 == 3 {
            s.int = true;
        }
    }
    let system = system();
    let read = |text: &str| {
        read_camera(
            text.as_bytes(),
            "C.csv",
            &system,
            &mut timeline(&system),
            false,
        )
        .map_err(|e| e.to_string())
    };
    let rad2 = (std::f64::consts::PI / 180.0 / 3600.0).powi(2);
    let rule = |v: &[Vec<f64>]| {
        rows_rule(v, 5, 3, |r, g, x, last| match g {
            1 => {
                let t = v[r * 5][0];
                x[0].is_finite() && x[0] >= 0.0 && (r == 0 || x[0] <= t - last)
            }
            2 => unit_within(x, NORM),
            3 => u64_ok(x[0]),
            _ => {
                let c: Vec<f64> = x.iter().map(|v| v * rad2).collect();
                let m =
                    nalgebra::Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]);
                finite(x)
                    && m[(0, 0)] > 0.0
                    && m.fixed_view::<2, 2>(0, 0).determinant() > 0.0
                    && m.determinant() > 0.0
            }
        })
    };
    let back = |s: &boresight_telemetry::streams::CameraStream, i: usize| {
        let (r, g) = (i / 5, i % 5);
        let (q, c) = s.solutions[r]?;
        Some(match g {
            0 => vec![s.times.times[r]],
            1 => vec![s.exposure_s[r]],
            2 => q
                .coords
                .as_slice()
                .iter()
                .copied()
                .cycle()
                .skip(3)
                .take(4)
                .collect(),
            3 => vec![s.frame_ids[r] as f64],
            _ => {
                let m = c? / rad2;
                vec![
                    m[(0, 0)],
                    m[(0, 1)],
                    m[(0, 2)],
                    m[(1, 1)],
                    m[(1, 2)],
                    m[(2, 2)],
                ]
            }
        })
    };
    // The covariance is read back through the unit conversion: relative 1e-15.
    for s in &mut slots {
        if s.names[0] == "camera_cov" {
            s.rel = 1e-15;
        }
    }
    let spec = Spec {
        source: "C.csv",
        syntax: Syntax::Csv,
        base: CAMERA.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("camera CSV", &spec, 1500, 7103);
}

const VELOCITY: &str = "time,vx_km_s,vy_km_s,vz_km_s
0.0,29.1,-5.2,7.5
60.0,29.2,-5.1,7.4
120.0,29.3,-5.0,7.3
";

/// Velocity rows: times finite and increasing, components finite, a speed of at most
/// 100 km/s (`MAX_SPEED_KM_S`; a velocity in m/s is 1,000 times too fast).
#[test]
fn velocity_rows_of_wrong_meaning_are_refused_by_column_or_read_exactly() {
    let groups: &[Group] = &[
        (0..1, TIME),
        (1..4, &["vx_km_s..vz_km_s", "vx", "vy", "vz"]),
    ];
    let mut slots = table(VELOCITY, 2, 3, groups);
    for s in &mut slots {
        s.edges = if s.names[0] == "time" {
            vec![0.0, 60.0, 120.0, 1e9]
        } else {
            vec![29_100.0, 100.0, 99.99, 94.0, -95.0]
        };
    }
    let system = system();
    let read = |text: &str| {
        read_velocity(
            text.as_bytes(),
            "V.csv",
            &system,
            &mut timeline(&system),
            false,
            &Keep::All,
        )
        .map_err(|e| e.to_string())
    };
    let rule = |v: &[Vec<f64>]| {
        rows_rule(v, 2, 3, |_, _, x, _| {
            finite(x) && x.iter().map(|c| c * c).sum::<f64>().sqrt() <= 100.0
        })
    };
    let back = |s: &boresight_telemetry::streams::VelocityStream, i: usize| {
        let (r, g) = (i / 2, i % 2);
        Some(match g {
            0 => vec![s.times.times[r]],
            _ => s.velocity_km_s.iter().map(|c| c[r]).collect(),
        })
    };
    let spec = Spec {
        source: "V.csv",
        syntax: Syntax::Csv,
        base: VELOCITY.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("velocity CSV", &spec, 800, 7104);
}

const TIMES: &str = "frame_id,time
7,1.0
8,1.5
9,0.25
";

/// Query times: times finite (in any order: queries keep the file's), frame ids
/// non-negative integers (u64).
#[test]
fn query_times_of_wrong_meaning_are_refused_by_column_or_read_exactly() {
    let groups: &[Group] = &[(0..1, &["frame_id"]), (1..2, TIME)];
    let mut slots = table(TIMES, 2, 3, groups);
    for s in &mut slots {
        if s.names[0] == "frame_id" {
            s.int = true;
            s.edges = vec![
                0.0,
                18_446_744_073_709_551_615.0,
                18_446_744_073_709_551_616.0,
            ];
        } else {
            s.edges = vec![-1e9, 1.0, 0.25];
        }
    }
    let read = |text: &str| {
        read_query_times(text.as_bytes(), "Q.csv", &mut timeline(&system()), false)
            .map_err(|e| e.to_string())
    };
    let rule = |v: &[Vec<f64>]| {
        super::first_bad(v, |i, x| {
            if i % 2 == 0 {
                u64_ok(x[0])
            } else {
                x[0].is_finite()
            }
        })
    };
    let back = |q: &boresight_telemetry::streams::QueryTimes, i: usize| {
        let r = i / 2;
        Some(if i.is_multiple_of(2) {
            vec![q.frame_ids.as_ref()?[r] as f64]
        } else {
            vec![q.times[r]]
        })
    };
    let spec = Spec {
        source: "Q.csv",
        syntax: Syntax::Csv,
        base: TIMES.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("query times CSV", &spec, 600, 7105);
}
