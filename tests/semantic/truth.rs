//! The truth file (`truth.ron`, `truth.json`: what `campaign --export-telemetry` writes and
//! `evaluate` reads, `sim/src/export/truth_file.rs`): every number of a stream export's truth
//! against `TruthFile::check`'s documented rules. Beside the harness' checks, every value error
//! must be at the line of the field it names (RON: also the line of the frame it names, by
//! `frame_id`).

use boresight_sim::export::TruthFile;

use super::{Slot, Spec, Syntax, finite, key_slot, run, u64_ok, unit_within};

const TRUTH: &str = r#"(
    scenario: "semantic",
    seed: 5,
    tracker_to_body: (1.0, 0.0, 0.0, 0.0),
    body_to_gimbal_base: (0.0, 1.0, 0.0, 0.0),
    varies_per_frame: false,
    chain: (
        base_arcsec: (120.0, -80.0, 200.0),
        nonorthogonality_arcsec: 45.0,
        mounting_arcsec: (-300.0, 150.0, 600.0),
        encoder_offsets_arcsec: (1800.0, -900.0),
    ),
    folded_chain: (
        base_arcsec: (1920.0, -80.0, 200.0),
        nonorthogonality_arcsec: 45.0,
        mounting_arcsec: (-300.0, 150.0, -300.0),
    ),
    paper: Some((d_alpha_deg: 0.05, d_beta_deg: -0.02)),
    streams: Some((
        epoch: "2026-03-01T00:00:00 TT",
        camera_latency_s: 0.02,
        camera_time_offset_s: -0.02,
        tracker_latency_s: -0.005,
        tracker_time_offset_s: 0.005,
        exposure_s: 0.05,
        orbit_period_s: Some(5400.0),
        orbit_speed_km_s: Some(7.5),
        breathing: [(harmonic: 1, cos_arcsec: (1.0, 2.0, 3.0), sin_arcsec: (-1.0, 0.5, 0.0))],
        camera_frames: 10,
        queries: 2,
    )),
    frames: [
        (frame_id: 0, camera_true: (0.5, 0.5, 0.5, 0.5), camera_ideal: (0.5, -0.5, 0.5, 0.5)),
        (frame_id: 7, camera_true: (0.0, 0.6, 0.0, 0.8), camera_ideal: (0.0, 0.8, 0.0, 0.6)),
    ],
)
"#;

/// The slots, in file order (the same keys in RON and JSON).
fn slots(t: &str) -> Vec<Slot> {
    let half = 648_000.0;
    let mut s = vec![
        key_slot(t, "seed", 1, 0)
            .int()
            .edges(&[18_446_744_073_709_551_615.0]), // 0
        key_slot(t, "tracker_to_body", 4, 0).edges(&[1.000_000_9, 1.000_001_1]), // 1
        key_slot(t, "body_to_gimbal_base", 4, 0).edges(&[0.999_999_1, 0.999_998_9]), // 2
        key_slot(t, "base_arcsec", 3, 0).edges(&[half, half + 0.001, -half, 1e10]), // 3
        key_slot(t, "nonorthogonality_arcsec", 1, 0).edges(&[half, -half - 0.001]), // 4
        key_slot(t, "mounting_arcsec", 3, 0).edges(&[half, -half, half * 1.000_001]), // 5
        key_slot(t, "encoder_offsets_arcsec", 2, 0).edges(&[-half, half + 1.0]), // 6
        key_slot(t, "base_arcsec", 3, 1).edges(&[2.0 * half, 2.0 * half + 0.01, -2.0 * half]), // 7
        key_slot(t, "nonorthogonality_arcsec", 1, 1).edges(&[2.0 * half, 2.0 * half + 1.0]), // 8
        key_slot(t, "mounting_arcsec", 3, 1).edges(&[-2.0 * half, -2.0 * half - 1.0]), // 9
        key_slot(t, "d_alpha_deg", 1, 0).edges(&[180.0, 180.000_001, -180.0]),   // 10
        key_slot(t, "d_beta_deg", 1, 0).edges(&[-180.0, -180.000_001, 1.0e-300]), // 11
        key_slot(t, "camera_latency_s", 1, 0).edges(&[10.0, 10.000_001, -10.0, -0.02]), // 12
        key_slot(t, "camera_time_offset_s", 1, 0).edges(&[-0.02, 0.02, -0.020_000_000_000_000_004]), // 13
        key_slot(t, "tracker_latency_s", 1, 0).edges(&[-10.0, -10.000_001, 0.005]), // 14
        key_slot(t, "tracker_time_offset_s", 1, 0).edges(&[0.005, -0.005]),         // 15
        key_slot(t, "exposure_s", 1, 0).edges(&[0.0, -5e-324, 1e300]),              // 16
        key_slot(t, "orbit_period_s", 1, 0).edges(&[5e-324, 0.0, -0.0]),            // 17
        key_slot(t, "orbit_speed_km_s", 1, 0).edges(&[0.0, -5e-324, -0.0]),         // 18
        key_slot(t, "harmonic", 1, 0)
            .int()
            .or_named("breathing")
            .edges(&[1.0, 2.0, 0.0, 3.0]), // 19
        key_slot(t, "cos_arcsec", 3, 0)
            .or_named("breathing")
            .edges(&[3600.0, 3600.001, -3600.0]), // 20
        key_slot(t, "sin_arcsec", 3, 0)
            .or_named("breathing")
            .edges(&[-3600.0, -3600.001]), // 21
        key_slot(t, "camera_frames", 1, 0).int().edges(&[0.0, 1.0]),                // 22
        key_slot(t, "queries", 1, 0)
            .int()
            .edges(&[2.0, 1.0, 3.0, 0.0]), // 23
    ];
    for k in 0..2 {
        s.push(key_slot(t, "frame_id", 1, k).int().edges(&[0.0, 7.0, 1.0])); // 24, 27
        s.push(key_slot(t, "camera_true", 4, k).edges(&[1.000_000_9, 1.000_001_1])); // 25, 28
        s.push(key_slot(t, "camera_ideal", 4, k).edges(&[0.999_999_1, 0.999_998_9])); // 26, 29
    }
    s
}

/// The rules of `TruthFile::check` (its doc comment), written apart from it.
fn rule(v: &[Vec<f64>]) -> Option<usize> {
    let half = 648_000.0;
    let within = |x: &[f64], b: f64| finite(x) && x.iter().all(|a| a.abs() <= b);
    // The reader checks the header, then the frames; each frame's quaternions before its
    // frame_id's repetition.
    super::first_bad(v, |i, x| match i {
        0 | 22 => u64_ok(x[0]),
        1 | 2 | 25 | 26 | 28 | 29 => unit_within(x, 1e-6),
        3..=6 => within(x, half),
        7..=9 => within(x, 2.0 * half),
        10 | 11 => within(x, 180.0),
        12 | 14 => within(x, 10.0),
        13 => x[0] == -v[12][0],
        15 => x[0] == -v[14][0],
        16 => finite(x) && x[0] >= 0.0,
        17 => finite(x) && x[0] > 0.0,
        18 => finite(x) && x[0] >= 0.0,
        19 => x[0] == 1.0 || x[0] == 2.0,
        20 | 21 => within(x, 3600.0),
        23 => x[0] == 2.0,
        24 => u64_ok(x[0]),
        _ => u64_ok(x[0]) && x[0] != v[24][0],
    })
}

fn back(f: &TruthFile, i: usize) -> Option<Vec<f64>> {
    let q = |q: (f64, f64, f64, f64)| vec![q.0, q.1, q.2, q.3];
    let v3 = |v: (f64, f64, f64)| vec![v.0, v.1, v.2];
    let s = f.streams.as_ref()?;
    let c = &f.chain.chain;
    let fc = &f.folded_chain;
    let h = &s.breathing[0];
    let fr = |k: usize| &f.frames[k];
    Some(match i {
        0 => vec![f.seed as f64],
        1 => q(f.tracker_to_body),
        2 => q(f.body_to_gimbal_base),
        3 => v3(c.base_arcsec),
        4 => vec![c.nonorthogonality_arcsec],
        5 => v3(c.mounting_arcsec),
        6 => vec![
            f.chain.encoder_offsets_arcsec.0,
            f.chain.encoder_offsets_arcsec.1,
        ],
        7 => v3(fc.base_arcsec),
        8 => vec![fc.nonorthogonality_arcsec],
        9 => v3(fc.mounting_arcsec),
        10 => vec![f.paper?.d_alpha_deg],
        11 => vec![f.paper?.d_beta_deg],
        12 => vec![s.camera_latency_s],
        13 => vec![s.camera_time_offset_s],
        14 => vec![s.tracker_latency_s],
        15 => vec![s.tracker_time_offset_s],
        16 => vec![s.exposure_s],
        17 => vec![s.orbit_period_s?],
        18 => vec![s.orbit_speed_km_s?],
        19 => vec![f64::from(h.harmonic)],
        20 => v3(h.cos_arcsec),
        21 => v3(h.sin_arcsec),
        22 => vec![s.camera_frames as f64],
        23 => vec![s.queries as f64],
        24 | 27 => vec![fr((i - 24) / 3).frame_id as f64],
        25 | 28 => q(fr((i - 24) / 3).camera_true),
        _ => q(fr((i - 24) / 3).camera_ideal),
    })
}

/// The field a value error names (the key before the first `: `), if the message is one of
/// `TruthFile::check`'s: `chain.base_arcsec: ...`, `frames[1] (frame_id 7): camera_true: ...`,
/// `frames[1]: frame_id 0 appears twice ...`.
fn named_key(message: &str) -> Option<(&str, Option<&str>)> {
    let mut parts = message.split(": ");
    let head = parts.next()?;
    if let Some(rest) = head.strip_prefix("frames[") {
        let id = rest
            .split_once("(frame_id ")
            .and_then(|(_, r)| r.strip_suffix(')'));
        return Some(match id {
            Some(id) => (parts.next()?, Some(id)),
            None => (
                "frame_id",
                message.split("frame_id ").nth(1)?.split(' ').next(),
            ),
        });
    }
    let known = [
        "tracker_to_body",
        "body_to_gimbal_base",
        "chain.",
        "folded_chain.",
        "paper.",
        "streams.",
    ];
    known
        .iter()
        .any(|k| head.starts_with(k))
        .then(|| (head.rsplit('.').next().unwrap_or(head), None))
}

/// Reads `text`, and checks a value error's line: it holds the key named (and, in RON, the
/// frame named by its `frame_id`).
fn read_checked(text: &str, source: &str, ron: bool) -> Result<TruthFile, String> {
    TruthFile::parse_any(text, source).map_err(|e| {
        if let Some((key, frame_id)) = named_key(&e.message) {
            let line = text.lines().nth(e.line.wrapping_sub(1)).unwrap_or("");
            assert!(
                line.contains(key),
                "{e}: line {} is {line:?}, not the field `{key}`\n{text}",
                e.line
            );
            if let (true, Some(id)) = (ron, frame_id) {
                assert!(
                    line.contains(&format!("frame_id: {id},")),
                    "{e}: line {} is {line:?}, not the frame of frame_id {id}\n{text}",
                    e.line
                );
            }
        }
        e.to_string()
    })
}

/// `truth.ron`: quaternions of norm within 1e-6 of 1; the injected chain within +-648,000
/// arcsec, the folded one within +-1,296,000; the paper's angles within +-180 degrees;
/// latencies within +-10 s, each time offset exactly its latency negated; exposure >= 0, orbit
/// period > 0, speed >= 0, harmonics 1 or 2 with amplitudes within +-3,600 arcsec, `queries`
/// the number of frames; `frame_id`s distinct; all finite, integers u64 (the harmonic u8).
#[test]
fn truth_values_of_wrong_meaning_are_refused_at_their_line_and_field_or_read_exactly() {
    let read = |text: &str| read_checked(text, "truth.ron", true);
    let spec = Spec {
        source: "truth.ron",
        syntax: Syntax::Ron,
        base: TRUTH.to_owned(),
        slots: slots(TRUTH),
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("truth RON", &spec, 1500, 7601);
}

/// The same rules on `truth.json` (the JSON the exporter writes, from the RON above).
#[test]
fn truth_json_values_of_wrong_meaning_are_refused_at_their_line_and_field_or_read_exactly() {
    let json = TruthFile::parse(TRUTH, "truth.ron").unwrap().to_json();
    let read = |text: &str| read_checked(text, "truth.json", false);
    let spec = Spec {
        source: "truth.json",
        syntax: Syntax::Json,
        base: json.clone(),
        slots: slots(&json),
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("truth JSON", &spec, 800, 7602);
}

/// The scenario's name follows the scenario file's rule (1 to 64 letters, digits, '-', '_'
/// or '.'), and a refused name is quoted cut to 40 characters: a 100,000-character name was
/// read and copied whole into `evaluation.json` (and would be into the message).
#[test]
fn a_truth_files_scenario_name_is_a_short_name_and_its_echo_is_cut() {
    let long = "x".repeat(100_000);
    for (name, ok) in [
        ("semantic", true),
        ("a".repeat(64).as_str(), true),
        ("a".repeat(65).as_str(), false),
        ("", false),
        ("two words", false),
        (long.as_str(), false),
    ] {
        let text = TRUTH.replace(r#""semantic""#, &format!("{name:?}"));
        match TruthFile::parse_any(&text, "truth.ron") {
            Ok(t) => assert!(ok && t.scenario == name, "{} accepted", name.len()),
            Err(e) => {
                assert!(!ok, "{name:?}: {e}");
                let message = e.to_string();
                assert!(message.contains("scenario"), "{message}");
                assert!(
                    message.len() < 300,
                    "{} bytes: {:.300}",
                    message.len(),
                    message
                );
                assert_eq!(e.line, 2, "{message}");
            }
        }
    }
}
