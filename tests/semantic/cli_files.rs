//! The files one command writes and another reads: the calibration file (`calibrate` writes,
//! `predict` reads; RON and JSON) and the predictions CSV (`predict` writes, `evaluate` reads).

use boresight_telemetry::calibration::{Calibration, FORMAT_VERSION};
use boresight_telemetry::predict::{Prediction, read_predictions};

use super::{Slot, Spec, Syntax, csv_slot, finite, key_slot, run, u64_ok, unit_within};

/// The slots of the example calibration, in file order (the same keys in RON and JSON).
fn calibration_slots(t: &str) -> Vec<Slot> {
    let correlation = {
        // [0][1] of the matrix (the first row's second coefficient).
        let mut s = key_slot(t, "correlations", 2, 0);
        s.spans.remove(0);
        s.base.remove(0);
        s.edges(&[-0.3, -0.300_000_000_5, -0.300_000_002, 1.0, -1.000_000_002])
    };
    vec![
        key_slot(t, "format_version", 1, 0).int().edges(&[0.0, 2.0]), // 0
        key_slot(t, "tracker_to_body", 4, 0).edges(&[1.000_000_9, 1.000_001_1]), // 1
        key_slot(t, "body_to_gimbal_base", 4, 0).edges(&[0.500_000_4, 0.500_000_6]), // 2
        key_slot(t, "base_arcsec", 3, 0)
            .edges(&[120.500_000_1, 120.500_2, -80.25])
            .or_named("chain"), // 3
        key_slot(t, "nonorthogonality_arcsec", 1, 0)
            .edges(&[45.000_000_01, 45.001])
            .or_named("chain"), // 4
        key_slot(t, "value_arcsec", 1, 0)
            .edges(&[120.500_000_1, 120.500_2])
            .or_named("chain")
            .or_named("parameters"), // 5
        key_slot(t, "sigma_arcsec", 1, 0)
            .edges(&[0.0, -5e-324])
            .or_named("parameters"), // 6
        correlation,                                                  // 7
        key_slot(t, "rank", 1, 0)
            .int()
            .edges(&[7.0, 8.0, 0.0])
            .or_named("observability"), // 8
        key_slot(t, "condition_number", 1, 0).edges(&[1.0, 0.999_999_999, 1e300]), // 9
        key_slot(t, "rms_arcsec", 3, 0)
            .edges(&[0.0, -5e-324])
            .or_named("residuals"), // 10
        key_slot(t, "boresight_max_arcsec", 1, 0)
            .edges(&[0.0])
            .or_named("residuals"), // 11
        key_slot(t, "variance_factor", 1, 0)
            .edges(&[0.0, -0.0])
            .or_named("residuals"), // 12
        key_slot(t, "rows", 1, 0)
            .int()
            .edges(&[5.0, 6.0, 7.0])
            .or_named("frames")
            .or_named("without_camera"), // 13
        key_slot(t, "with_camera", 1, 0)
            .int()
            .edges(&[4.0, 6.0, 3.0])
            .or_named("frames")
            .or_named("without_camera")
            .or_named("rejected"), // 14
        key_slot(t, "used", 1, 0)
            .int()
            .edges(&[4.0, 5.0, 2.0])
            .or_named("frames")
            .or_named("rejected"), // 15
        key_slot(t, "outer_deg", 2, 0)
            .edges(&[89.75, -90.0])
            .or_named("gimbal_range"), // 16
        key_slot(t, "inner_deg", 2, 0)
            .edges(&[-30.0, 60.0])
            .or_named("gimbal_range"), // 17
        key_slot(t, "camera_factor", 1, 0)
            .edges(&[0.0, -5e-324])
            .or_named("noise"), // 18
        key_slot(t, "tracker_factor", 1, 0)
            .edges(&[0.0])
            .or_named("noise"), // 19
        key_slot(t, "outer_jitter_arcsec", 1, 0)
            .edges(&[0.0])
            .or_named("noise"), // 20
        key_slot(t, "jitter_se_arcsec", 1, 0)
            .edges(&[0.0])
            .or_named("noise"), // 21
        key_slot(t, "sandwich_ratio", 1, 0)
            .edges(&[0.0])
            .or_named("noise"), // 22
    ]
}

/// The calibration file's documented rules (`calibration.rs`, `calibration/check.rs`) for the
/// slots of [`calibration_slots`]: the format version; unit quaternions within 1e-6; the full
/// model's chain equal to its parameters within 1e-6 (1 + |value|) arcsec; sigmas finite and
/// at least 0; correlations within [-1, 1] (1e-9 slack) and symmetric within 1e-9; the rank at most the
/// 7 parameters; a condition number finite and >= 1; residual statistics finite and >= 0;
/// `used <= with_camera <= rows`, as many frames without a camera listed as `rows -
/// with_camera` (1), at most `with_camera - used` rejected (1); gimbal ranges finite with
/// `from <= to`; the noise found (factors, jitters, their standard errors, sandwich ratios)
/// finite and at least 0.
fn calibration_rule(v: &[Vec<f64>]) -> Option<usize> {
    let typed = super::first_bad(v, |i, x| match i {
        0 | 8 | 13 | 14 | 15 => u64_ok(x[0]),
        // RON and JSON both read NaN as a number in RON only; JSON refuses it as syntax.
        _ => true,
    });
    if typed.is_some() {
        return typed;
    }
    let one = |i: usize| v[i][0];
    let nonneg = |x: &[f64]| x.iter().all(|s| s.is_finite() && *s >= 0.0);
    let agree = |p: f64, c: f64| (p - c).abs() <= 1e-6 * (1.0 + c.abs());
    if one(0) != f64::from(FORMAT_VERSION) {
        return Some(0);
    }
    for i in [1, 2] {
        if !unit_within(&v[i], 1e-6) {
            return Some(i);
        }
    }
    if !finite(&v[3]) || !finite(&v[4]) {
        return Some(if finite(&v[3]) { 4 } else { 3 });
    }
    if !one(5).is_finite() || !nonneg(&v[6]) {
        return Some(if one(5).is_finite() { 6 } else { 5 });
    }
    let c = one(7);
    if !(c.is_finite() && c.abs() <= 1.0 + 1e-9) {
        return Some(7);
    }
    if one(8) > 7.0 {
        return Some(8);
    }
    if !(one(9).is_finite() && one(9) >= 1.0) {
        return Some(9);
    }
    for i in [10, 11, 12] {
        if !nonneg(&v[i]) {
            return Some(i);
        }
    }
    let (rows, with, used) = (one(13), one(14), one(15));
    if with > rows || used > with {
        return Some(if with > rows { 13 } else { 15 });
    }
    if rows - with != 1.0 {
        return Some(13);
    }
    if with - used < 1.0 {
        return Some(15);
    }
    for i in [16, 17] {
        if !(finite(&v[i]) && v[i][0] <= v[i][1]) {
            return Some(i);
        }
    }
    // Across fields: the chain is the parameters (base_x, gamma), the matrix symmetric.
    if !agree(one(5), v[3][0]) {
        return Some(5);
    }
    let parameters = [120.5, -80.25, 200.0];
    if let Some(k) = (0..3).find(|&k| !agree(parameters[k], v[3][k])) {
        let _ = k;
        return Some(3);
    }
    if !agree(45.0, one(4)) {
        return Some(4);
    }
    if (c + 0.3).abs() > 1e-9 {
        return Some(7);
    }
    (18..=22).find(|&i| !nonneg(&v[i]))
}

fn calibration_back(c: &Calibration, i: usize) -> Option<Vec<f64>> {
    let f = &c.file;
    let t4 = |q: (f64, f64, f64, f64)| vec![q.0, q.1, q.2, q.3];
    let t3 = |q: (f64, f64, f64)| vec![q.0, q.1, q.2];
    let noise = f.noise.as_ref()?;
    Some(match i {
        0 => vec![f64::from(f.format_version)],
        1 => t4(f.tracker_to_body),
        2 => t4(f.body_to_gimbal_base),
        3 => t3(f.chain.base_arcsec),
        4 => vec![f.chain.nonorthogonality_arcsec],
        5 => vec![f.parameters[0].value_arcsec],
        6 => vec![f.parameters[0].sigma_arcsec?],
        7 => vec![f.correlations.as_ref()?[0][1]],
        8 => vec![f.observability.rank as f64],
        9 => vec![f.observability.condition_number?],
        10 => t3(f.residuals.rms_arcsec),
        11 => vec![f.residuals.boresight_max_arcsec],
        12 => vec![f.residuals.variance_factor?],
        13 => vec![f.frames.rows as f64],
        14 => vec![f.frames.with_camera as f64],
        15 => vec![f.frames.used as f64],
        16 => {
            let r = f.gimbal_range.as_ref()?.outer_deg;
            vec![r.0, r.1]
        }
        17 => {
            let r = f.gimbal_range.as_ref()?.inner_deg;
            vec![r.0, r.1]
        }
        18 => vec![noise.camera_factor],
        19 => vec![noise.tracker_factor],
        20 => vec![noise.outer_jitter_arcsec],
        21 => vec![noise.jitter_se_arcsec.0?],
        _ => vec![noise.sandwich_ratio[0]?],
    })
}

/// The calibration file as `predict` reads it (RON): each slot against
/// [`calibration_rule`].
#[test]
fn calibration_values_of_wrong_meaning_are_refused_by_field_or_read_exactly() {
    let base = Calibration::example().unwrap().to_ron();
    let read = |text: &str| Calibration::parse(text, "cal.ron").map_err(|e| e.to_string());
    let spec = Spec {
        source: "cal.ron",
        syntax: Syntax::Ron,
        slots: calibration_slots(&base),
        base,
        read: &read,
        rule: &calibration_rule,
        back: &calibration_back,
    };
    run("calibration RON", &spec, 2000, 7301);
}

/// The same rules for the JSON form (`calibration.json`), where NaN and infinity are syntax
/// errors at their line.
#[test]
fn calibration_json_values_of_wrong_meaning_are_refused_by_field_or_read_exactly() {
    let base = Calibration::example().unwrap().to_json();
    let read = |text: &str| Calibration::parse_json(text, "cal.json").map_err(|e| e.to_string());
    let spec = Spec {
        source: "cal.json",
        syntax: Syntax::Json,
        slots: calibration_slots(&base),
        base,
        read: &read,
        rule: &calibration_rule,
        back: &calibration_back,
    };
    run("calibration JSON", &spec, 1000, 7302);
}

const PREDICTIONS: &str = "frame_id,camera_qw,camera_qx,camera_qy,camera_qz,boresight_sigma_arcsec,roll_sigma_arcsec,model_boresight_sigma_arcsec,model_roll_sigma_arcsec,outside_range_deg
0,1,0,0,0,1.5,20,0.5,3,0
1,0.5,0.5,0.5,0.5,1.25,18,0.25,2.5,0.75
7,0.7071067811865476,0,0.7071067811865476,0,2,22,1,4,12.5
";

/// The predictions CSV as `evaluate` reads it: frame ids u64, quaternions of norm within 1e-6
/// (read normalised), sigmas and the distance beyond the calibrated range finite and >= 0.
#[test]
fn prediction_rows_of_wrong_meaning_are_refused_by_column_or_read_exactly() {
    let q: &[&str] = &["camera_qw..camera_qz"];
    let mut slots = Vec::new();
    for line in 2..=4 {
        slots.push(
            csv_slot(PREDICTIONS, line, 0..1, &["frame_id"])
                .int()
                .edges(&[
                    0.0,
                    18_446_744_073_709_549_568.0,
                    18_446_744_073_709_551_616.0,
                ]),
        );
        slots.push(csv_slot(PREDICTIONS, line, 1..5, q).unit().edges(&[
            1.000_000_9,
            1.000_001_1,
            0.500_000_6,
        ]));
        for (k, name) in [
            (5, "boresight_sigma_arcsec"),
            (6, "roll_sigma_arcsec"),
            (7, "model_boresight_sigma_arcsec"),
            (8, "model_roll_sigma_arcsec"),
            (9, "outside_range_deg"),
        ] {
            let names: &'static [&'static str] = Box::leak(Box::new([name]));
            slots.push(csv_slot(PREDICTIONS, line, k..k + 1, names).edges(&[0.0, -5e-324, 180.0]));
        }
    }
    let rule = |v: &[Vec<f64>]| {
        super::first_bad(v, |i, x| match i % 7 {
            0 => u64_ok(x[0]),
            1 => unit_within(x, 1e-6),
            _ => x[0].is_finite() && x[0] >= 0.0,
        })
    };
    let back = |p: &Vec<Prediction>, i: usize| {
        let r = &p[i / 7];
        Some(match i % 7 {
            0 => vec![r.frame_id as f64],
            1 => r.camera.to_wxyz().to_vec(),
            2 => vec![r.boresight_sigma_arcsec?],
            3 => vec![r.roll_sigma_arcsec?],
            4 => vec![r.model_boresight_sigma_arcsec?],
            5 => vec![r.model_roll_sigma_arcsec?],
            _ => vec![r.outside_range_deg?],
        })
    };
    let read = |text: &str| read_predictions(text.as_bytes(), "P.csv").map_err(|e| e.to_string());
    let spec = Spec {
        source: "P.csv",
        syntax: Syntax::Csv,
        base: PREDICTIONS.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("predictions CSV", &spec, 1000, 7303);
}
