//! The calibration file's reader and writers: round trips and errors.

use super::*;

fn sample() -> Calibration {
    Calibration::example().unwrap()
}

#[test]
fn round_trips_exactly() {
    let c = sample();
    let again = Calibration::parse(&c.to_ron(), "again.ron").unwrap();
    // Shortest round-trip float formatting: the values come back bit for bit.
    assert_eq!(c, again);
}

#[test]
fn json_round_trips_to_the_same_calibration_as_ron() {
    let c = sample();
    let from_ron = Calibration::parse(&c.to_ron(), "c.ron").unwrap();
    let json = from_ron.to_json();
    let from_json = Calibration::parse_json(&json, "c.json").unwrap();
    // Shortest round-trip float formatting in both: bit for bit.
    assert_eq!(from_json, c);
    assert_eq!(Calibration::parse_any(&json, "c.json").unwrap(), c);
    assert_eq!(Calibration::parse_any(&json, "calibration").unwrap(), c);
    assert_eq!(
        Calibration::parse_any(&c.to_ron(), "calibration").unwrap(),
        c
    );
    // The same content: every field of the file is in the JSON, by the same name.
    for field in [
        "format_version",
        "observable",
        "skipped_rows",
        "down_weighted",
    ] {
        assert!(json.contains(&format!("\"{field}\"")), "{field}");
    }
}

#[test]
fn json_errors_name_line_and_field() {
    let text = sample().to_json();
    // A syntax error: serde_json's line and column.
    let bad = text.replacen("\"format_version\": 1", "\"format_version\": one", 1);
    let e = Calibration::parse_json(&bad, "c.json").unwrap_err();
    assert_eq!(e.line, 2, "{e}");
    assert!(e.to_string().starts_with("c.json:2:"), "{e}");
    // A value error: the line of the field, as in RON.
    let bad = text.replacen(
        "\"body_to_gimbal_base\": [\n    0.5,",
        "\"body_to_gimbal_base\": [\n    0.9,",
        1,
    );
    assert_ne!(bad, text, "{text}");
    let e = Calibration::parse_json(&bad, "c.json").unwrap_err();
    let line = 1 + text
        .lines()
        .position(|l| l.contains("\"body_to_gimbal_base\""))
        .unwrap();
    assert_eq!(e.line, line, "{e}");
    assert!(
        e.message.contains("body_to_gimbal_base") && e.message.contains("norm"),
        "{e}"
    );
    // An unknown field.
    let bad = text.replacen("  \"telemetry\":", "  \"colour\": 3,\n  \"telemetry\":", 1);
    let e = Calibration::parse_json(&bad, "c.json").unwrap_err();
    assert!(e.message.contains("colour"), "{e}");
    // A RON file named .json is a JSON error, not a silent misread.
    assert!(Calibration::parse_any(&sample().to_ron(), "c.json").is_err());
}

#[test]
fn errors_name_line_column_and_field() {
    let text = sample().to_ron();
    // A syntax error: the column of the bad token.
    let bad = text.replacen("format_version: 1", "format_version: one", 1);
    let e = Calibration::parse(&bad, "c.ron").unwrap_err();
    // `    format_version: one`: the value starts at column 21; ron's span starts at the
    // blank before it (column 20).
    assert_eq!(e.line, 2, "{e}");
    assert!((20..=21).contains(&e.column), "{e}");
    assert!(e.to_string().starts_with("c.ron:2:"), "{e}");
    // A value error: the line of the field.
    let bad = text.replacen(
        "body_to_gimbal_base: (0.5,",
        "body_to_gimbal_base: (0.9,",
        1,
    );
    let e = Calibration::parse(&bad, "c.ron").unwrap_err();
    let line = 1 + text
        .lines()
        .position(|l| l.contains("body_to_gimbal_base"))
        .unwrap();
    assert_eq!(e.line, line, "{e}");
    assert!(e.message.contains("norm"), "{e}");
    // An unknown field.
    let bad = text.replacen("    telemetry:", "    colour: 3,\n    telemetry:", 1);
    let e = Calibration::parse(&bad, "c.ron").unwrap_err();
    assert!(e.message.contains("colour"), "{e}");
    // A correlation out of range.
    let bad = text.replacen("-0.3", "-1.3", 1);
    let e = Calibration::parse(&bad, "c.ron").unwrap_err();
    assert!(e.message.contains("correlations"), "{e}");
    // An observable combination with a negative sigma.
    assert!(text.contains("sigma_arcsec: 2.5"), "{text}");
    let bad = text.replacen("sigma_arcsec: 2.5", "sigma_arcsec: -2.5", 1);
    let e = Calibration::parse(&bad, "c.ron").unwrap_err();
    assert!(e.message.contains("observable"), "{e}");
    // A file without the list (as written for a `Full` verdict, and before it existed)
    // reads with none.
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.trim_start() == "observable: [")
        .unwrap();
    let indent = lines[start].len() - lines[start].trim_start().len();
    let end = start
        + lines[start..]
            .iter()
            .position(|l| l.len() - l.trim_start().len() == indent && l.trim() == "],")
            .unwrap();
    let without = [&lines[..start], &lines[end + 1..]].concat().join("\n");
    let c = Calibration::parse(&without, "c.ron").unwrap();
    assert!(c.file.observability.observable.is_empty());
}
