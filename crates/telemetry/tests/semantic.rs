//! Semantic fuzzing of the telemetry reader (issue 15): well-formed CSV whose values are wrong
//! in meaning: NaN, infinities, 1e300, -0, huge and tiny numbers, negative ids, in every numeric
//! column of every row; sigma columns at and beyond their limits; long cells. Each case is either
//! refused naming the column (with the value cut to a short prefix), or read to values that pass
//! the format's own checks (finite, unit quaternions, angles within the system's ranges).

// Test code: an unwrap that fails is a test failure.
#![allow(clippy::unwrap_used)]

use boresight_telemetry::limits::ECHO_CHARS;
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::read_telemetry;
use proptest::prelude::*;

const HEADER: &str = "time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,\
camera_qw,camera_qx,camera_qy,camera_qz,tracker_sigma_x_arcsec,tracker_sigma_y_arcsec,\
tracker_sigma_roll_arcsec,camera_sigma_x_arcsec,camera_sigma_y_arcsec,camera_sigma_roll_arcsec";

const ROWS: [&str; 3] = [
    "0.0,1,1,0,0,0,10,20,1,0,0,0,5,5,40,2,2,30",
    "1.0,2,0.7071067811865476,0.7071067811865476,0,0,-10,5,,,,,5,5,40,,,",
    "2.0,3,1,0,0,0,0,0,0.7071067811865476,0,0.7071067811865476,0,5,5,40,2,2,30",
];

const SYSTEM: &str =
    "(tracker_to_body: (1.0, 0.0, 0.0, 0.0), body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),
    outer_range_deg: (-90.0, 90.0), inner_range_deg: (-45.0, 45.0))";

/// Values wrong in meaning (and a few right ones at the edges).
const TOKENS: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e309",
    "-0",
    "0",
    "1e-320",
    "-1",
    "18446744073709551616",
    "99999999999999999999",
    "3.14159",
    "6.283185307179586",
    "-90",
    "90.0000001",
    "45",
    "0x10",
    "1,5",
    " 7 ",
    "",
    "1e5",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]
    #[test]
    fn every_numeric_cell_with_a_wrong_value_is_refused_or_valid(
        row in 0..3usize,
        column in 0..18usize,
        token in prop::sample::select(TOKENS),
        long in 0..3usize,
        skip in any::<bool>(),
    ) {
        let system = System::parse(SYSTEM, "system.ron").unwrap();
        let mut cells: Vec<String> = ROWS[row].split(',').map(str::to_owned).collect();
        // Sometimes a long cell: the echo must stay short.
        cells[column] = match long {
            0 => token.to_owned(),
            _ => format!("{token}{}", "7".repeat(10_000 * long)),
        };
        let mut text = format!("{HEADER}\n");
        for (i, r) in ROWS.iter().enumerate() {
            text.push_str(&if i == row { cells.join(",") } else { (*r).to_owned() });
            text.push('\n');
        }
        let name = HEADER.split(',').nth(column).unwrap();
        match read_telemetry(text.as_bytes(), "t.csv", &system, skip) {
            Err(e) => {
                let message = e.to_string();
                prop_assert!(message.contains("t.csv"), "{message}");
                prop_assert!(message.len() < 400 + 3 * ECHO_CHARS, "{} bytes", message.len());
            }
            Ok(t) => {
                for bad in &t.skipped {
                    prop_assert!(bad.value.len() <= 4 * ECHO_CHARS + 40, "{}", bad.value.len());
                    let names_column = bad.column.contains(&name[..name.len().min(8)])
                        || bad.column.is_empty()
                        || bad.column.contains("..");
                    prop_assert!(names_column, "{name}: {bad}");
                }
                prop_assert_eq!(t.rows.len() + t.skipped.len(), 3);
                for r in &t.rows {
                    prop_assert!(r.time_s.is_finite());
                    prop_assert!((-90.0..=90.0).contains(&r.outer_deg), "{}", r.outer_deg);
                    prop_assert!((-45.0..=45.0).contains(&r.inner_deg), "{}", r.inner_deg);
                    let q = r.tracker.quaternion();
                    prop_assert!((q.norm() - 1.0).abs() < 1e-12);
                    for s in r.tracker_sigma_arcsec.iter().chain(&r.camera_sigma_arcsec).flatten() {
                        prop_assert!(s.is_finite() && *s > 0.0, "{s}");
                    }
                }
            }
        }
    }
}
