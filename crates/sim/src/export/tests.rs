//! Export against the telemetry reader, and the streaming writers against the in-memory
//! ones.

use super::*;
use crate::scenario::Scenario;
use boresight_frames::ARCSEC_PER_RAD;
use boresight_telemetry::telemetry::{TelemetryWriter, read_telemetry, write_telemetry};

#[test]
fn exported_rows_read_back_and_the_ideal_camera_is_the_truth_chain() {
    let s = Scenario::parse(
        r#"(name: "t", frames: 50, seed: 4, attitude: Random,
            gimbal: Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0)),
            tracker_noise: (2.0, 2.0, 15.0),
            truth: Chain(base_arcsec: (120.0, -80.0, 200.0), nonorthogonality_arcsec: 45.0,
                         mounting_arcsec: (-300.0, 150.0, 600.0),
                         encoder_offsets_arcsec: (1800.0, -900.0)),
            camera_attitude: Known(noise_arcsec: (0.0, 0.0, 0.0)))"#,
        "t.ron",
    )
    .unwrap();
    let c = Campaign::new(s, None).unwrap();
    let mut scratch = c.scratch().unwrap();
    let records: Vec<FrameRecord> = (0..50).map(|i| c.run_frame(i, &mut scratch)).collect();
    let e = export(&c, &records).unwrap();
    let text = write_telemetry(&e.rows, "");
    let system = System::parse(&e.system.to_ron(), "system.ron").unwrap();
    let back = read_telemetry(text.as_bytes(), "t.csv", &system, false).unwrap();
    assert_eq!(back.rows.len(), e.rows.len());
    for (a, b) in back.rows.iter().zip(&e.rows) {
        // Shortest round-trip formatting: numbers come back exactly; quaternions are
        // written with w >= 0 and renormalised when read (1e-15 rad).
        assert_eq!(
            (a.line, a.frame_id, a.time_s),
            (b.line, b.frame_id, b.time_s)
        );
        assert_eq!((a.outer_deg, a.inner_deg), (b.outer_deg, b.inner_deg));
        assert_eq!(a.tracker_sigma_arcsec, b.tracker_sigma_arcsec);
        assert_eq!(a.camera_sigma_arcsec, b.camera_sigma_arcsec);
        assert!(a.tracker.angle_to(&b.tracker) < 1e-15);
        assert!(a.camera.unwrap().angle_to(&b.camera.unwrap()) < 1e-15);
    }
    let truth = TruthFile::parse(&e.truth.to_ron(), "truth.ron").unwrap();
    assert_eq!(truth, e.truth);
    for (row, t) in e.rows.iter().zip(&truth.frames) {
        // Noise-free camera: the measured camera is the true one (to rounding, 1e-9 rad).
        let camera = row.camera.unwrap();
        let q = t.camera_true;
        let true_camera = Rotation::from_wxyz([q.0, q.1, q.2, q.3]).unwrap();
        assert!(camera.angle_to(&true_camera) < 1e-9);
        // The ideal camera is the injected chain at the row's measured tracker attitude and
        // encoder readings, recomputed here from the truth file's numbers with explicit
        // matrices: agreement to 1e-12 rad (products of a dozen rotations, ~1e-15 each).
        let q = t.camera_ideal;
        let ideal = Rotation::from_wxyz([q.0, q.1, q.2, q.3]).unwrap();
        let expected = Rotation::from_matrix(&ideal_camera_matrix(&truth, row)).unwrap();
        let d = ideal.angle_to(&expected);
        assert!(d < 1e-12, "frame {}: {d:e} rad", t.frame_id);
        // And it is not the true camera: they differ by the tracker noise (2, 2, 15 arcsec).
        let d = ideal.angle_to(&true_camera) * ARCSEC_PER_RAD;
        assert!(d > 0.1 && d < 100.0, "{d}");
    }
}

/// `M C4(beta + e_in) N C3(alpha + e_out) B C2 C1 A0` from the truth file's chain (arcsec) and
/// mounts, with `A0` and the encoder angles of `row`: the paper's eqs 4-5 and
/// `docs/conventions.md`, written out as matrices, independently of `frames`.
fn ideal_camera_matrix(truth: &TruthFile, row: &TelemetryRow) -> nalgebra::Matrix3<f64> {
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
    let rad = |v: f64| v / ARCSEC_PER_RAD;
    let c = &truth.chain;
    let exp = |v: (f64, f64, f64)| {
        Rotation3::new(Vector3::new(rad(v.0), rad(v.1), rad(v.2))).into_inner()
    };
    let about_y =
        |a: f64| Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos());
    let about_x =
        |a: f64| Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos());
    let about_z =
        |a: f64| Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0);
    let of = |q: (f64, f64, f64, f64)| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.0, q.1, q.2, q.3))
            .to_rotation_matrix()
            .into_inner()
    };
    let alpha = row.outer_deg.to_radians() + rad(c.encoder_offsets_arcsec.0);
    let beta = row.inner_deg.to_radians() + rad(c.encoder_offsets_arcsec.1);
    exp(c.chain.mounting_arcsec)
        * about_x(beta)
        * about_z(rad(c.chain.nonorthogonality_arcsec))
        * about_y(alpha)
        * exp(c.chain.base_arcsec)
        * of(truth.body_to_gimbal_base)
        * of(truth.tracker_to_body)
        * row.tracker.matrix()
}

fn preset_campaign(file: &str, frames: u64) -> (Campaign, Vec<FrameRecord>) {
    let text = crate::PRESETS
        .iter()
        .find(|(name, _)| *name == file)
        .unwrap()
        .1;
    let mut s = Scenario::parse(text, file).unwrap();
    s.frames = crate::scenario::FrameCount::new(frames).unwrap();
    let c = Campaign::new(s, None).unwrap();
    let mut scratch = c.scratch().unwrap();
    let records = (0..frames).map(|i| c.run_frame(i, &mut scratch)).collect();
    (c, records)
}

fn streamed_truth(header: &TruthFile, frames: &[TruthFrame]) -> String {
    let mut w = TruthWriter::new(Vec::new(), header.clone()).unwrap();
    for f in frames {
        w.push(f).unwrap();
    }
    assert_eq!(w.frames(), frames.len() as u64);
    String::from_utf8(w.finish().unwrap()).unwrap()
}

#[test]
fn streaming_writes_the_bytes_of_the_in_memory_export() {
    // Camera attitude known (no sky): paper-3.2, a fixed-gimbal sweep with gimbal noise,
    // and paper-3.1.1, a gimbal sky scan; 300 frames each.
    for preset in ["paper-3.2.ron", "paper-3.1.1.ron"] {
        let (c, records) = preset_campaign(preset, 300);
        let e = export(&c, &records).unwrap();
        let mut exporter = Exporter::new(&c);
        let mut telemetry = TelemetryWriter::new(Vec::new(), "a\ncomment", true).unwrap();
        let mut truth = TruthWriter::new(Vec::new(), exporter.truth(Vec::new())).unwrap();
        for r in &records {
            let (row, frame) = exporter.push(r).unwrap();
            telemetry.write_row(&row).unwrap();
            truth.push(&frame).unwrap();
        }
        assert_eq!(exporter.rows(), 300);
        let telemetry = String::from_utf8(telemetry.finish().unwrap()).unwrap();
        let truth = String::from_utf8(truth.finish().unwrap()).unwrap();
        assert_eq!(
            telemetry,
            write_telemetry(&e.rows, "a\ncomment"),
            "{preset}"
        );
        assert_eq!(truth, e.truth.to_ron(), "{preset}");
        assert_eq!(exporter.system().to_ron(), e.system.to_ron(), "{preset}");
        assert_eq!(TruthFile::parse(&truth, "truth.ron").unwrap(), e.truth);
        // The header is more than the frames: the paper angles are in it.
        assert!(e.truth.paper.is_some() && truth.contains("d_alpha_deg"));
    }
}

#[test]
fn the_json_truth_streams_in_the_serializer_bytes_and_reads_back_as_the_ron_one() {
    let (c, records) = preset_campaign("paper-3.2.ron", 40);
    let e = export(&c, &records).unwrap();
    for n in [0, 1, 2, 40] {
        let mut w = TruthJsonWriter::new(Vec::new(), e.truth.clone()).unwrap();
        for f in &e.truth.frames[..n] {
            w.push(f).unwrap();
        }
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let mut file = e.truth.clone();
        file.frames.truncate(n);
        assert_eq!(text, file.to_json(), "{n} frames");
        // Shortest round-trip floats: the same values as the RON file's, bit for bit.
        let from_json = TruthFile::parse_any(&text, "truth.json").unwrap();
        let from_ron = TruthFile::parse_any(&file.to_ron(), "truth.ron").unwrap();
        assert_eq!(from_json, from_ron, "{n} frames");
        assert_eq!(from_json, file, "{n} frames");
        assert_eq!(TruthFile::parse_any(&text, "truth").unwrap(), file);
    }
    // Errors name the file, the line and the field.
    let text = e.truth.to_json().replacen("\"seed\": ", "\"seed\": -", 1);
    let err = TruthFile::parse_json(&text, "t.json").unwrap_err();
    let line = 1 + text.lines().position(|l| l.contains("\"seed\"")).unwrap();
    assert_eq!(err.line, line, "{err}");
    assert!(err.to_string().starts_with("t.json:"), "{err}");
    let text = e.truth.to_json().replacen("\"seed\"", "\"sead\"", 1);
    let err = TruthFile::parse_json(&text, "t.json").unwrap_err();
    assert!(err.message.contains("sead"), "{err}");
}

#[test]
fn the_truth_writer_writes_the_serializer_text_for_any_frame_count_and_value() {
    let (c, records) = preset_campaign("paper-3.2.ron", 3);
    let header = export(&c, &records).unwrap().truth;
    let odd = [
        -0.0,
        1e-300,
        f64::MAX,
        f64::MIN_POSITIVE,
        f64::NAN,
        f64::INFINITY,
        -1.5e17,
        0.1,
    ];
    let frames: Vec<TruthFrame> = (0..odd.len())
        .map(|k| TruthFrame {
            frame_id: [0, 1, u64::MAX, 7][k % 4],
            camera_true: (odd[k], odd[(k + 1) % 8], odd[(k + 2) % 8], odd[(k + 3) % 8]),
            camera_ideal: (odd[(k + 4) % 8], odd[(k + 5) % 8], odd[(k + 6) % 8], 1.0),
        })
        .collect();
    for n in 0..=frames.len() {
        let mut file = header.clone();
        file.frames = frames[..n].to_vec();
        assert_eq!(
            streamed_truth(&header, &frames[..n]),
            file.to_ron(),
            "{n} frames"
        );
    }
    // The writer ignores the header's own frames.
    assert_eq!(
        streamed_truth(&export(&c, &records).unwrap().truth, &[]),
        TruthFile {
            frames: Vec::new(),
            ..header
        }
        .to_ron()
    );
}

#[test]
fn the_injected_chain_is_written_with_its_four_fields_side_by_side() {
    let c = InjectedChainArcsec {
        chain: boresight_telemetry::calibration::ChainArcsec {
            base_arcsec: (1.0, 2.0, 3.0),
            nonorthogonality_arcsec: 4.0,
            mounting_arcsec: (5.0, 6.0, 7.0),
        },
        encoder_offsets_arcsec: (8.0, 9.0),
    };
    // The layout of truth files before the chain was a `ChainArcsec` inside: one level.
    let ron_text = ron::to_string(&c).unwrap();
    assert!(ron_text.starts_with("(base_arcsec:"), "{ron_text}");
    assert!(ron_text.contains("encoder_offsets_arcsec:"), "{ron_text}");
    assert_eq!(ron::from_str::<InjectedChainArcsec>(&ron_text).unwrap(), c);
    let json = serde_json::to_string(&c).unwrap();
    assert!(json.starts_with("{\"base_arcsec\":"), "{json}");
    assert_eq!(
        serde_json::from_str::<InjectedChainArcsec>(&json).unwrap(),
        c
    );
    // Unknown fields are refused, as before.
    let extra = json.replacen('{', "{\"colour\":3,", 1);
    assert!(serde_json::from_str::<InjectedChainArcsec>(&extra).is_err());
}
