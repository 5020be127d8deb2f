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

/// A full-model calibration with optional terms: the terms found on simulated frames (an
/// outer encoder scale of 200 ppm and a once-per-revolution error on the inner axis, the
/// truth applied to the encoder readings here, apart from the model's code), written to RON
/// and JSON, read back bit for bit, and predicting with the terms: the held-out poses' error
/// is far below what the same chain without the terms gives.
#[test]
fn a_calibration_with_terms_round_trips_and_predicts_with_them() {
    use crate::calibrate::{CalibrateParams, calibrate_observations, model_terms};
    use boresight_calib::{CameraSolution, Observation, covariance_from_sigmas};
    use boresight_frames::gimbal::GimbalAngles;
    use boresight_frames::misalignment::ChainErrors;
    use boresight_frames::{ARCSEC_PER_RAD, Icrs, Rotation, StarTracker};
    use rand::SeedableRng;

    let system = crate::system::System::parse(
        "(tracker_to_body: (1, 0, 0, 0), body_to_gimbal_base: (0.9659258, 0, 0, 0.2588190))",
        "system.ron",
    )
    .unwrap();
    let a = 1.0 / ARCSEC_PER_RAD;
    let chain =
        ChainErrors::from_parameters(&[20.0, -10.0, 5.0, 8.0, -12.0, 30.0, 15.0].map(|x| x * a));
    let true_angles = |outer: f64, inner: f64| {
        GimbalAngles::new(
            outer * (1.0 + 200e-6),
            inner + 6.0 * a * inner.cos() - 4.0 * a * inner.sin(),
        )
        .unwrap()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let sigma = covariance_from_sigmas([0.5 * a, 0.5 * a, 5.0 * a]);
    let poses = |rng: &mut rand_chacha::ChaCha8Rng,
                 n: usize|
     -> Vec<(Rotation<Icrs, StarTracker>, GimbalAngles)> {
        use rand::RngExt;
        (0..n)
            .map(|_| {
                let outer = (rng.random::<f64>() * 2.0 - 1.0) * 3.0;
                let inner = (rng.random::<f64>() * 2.0 - 1.0) * 1.4;
                (
                    Rotation::uniform(rng),
                    GimbalAngles::new(outer, inner).unwrap(),
                )
            })
            .collect()
    };
    let obs: Vec<Observation> = poses(&mut rng, 600)
        .into_iter()
        .enumerate()
        .map(|(i, (tracker, angles))| Observation {
            time_s: i as f64,
            frame_id: i as u64,
            tracker,
            tracker_cov: sigma,
            angles,
            camera: Some(CameraSolution {
                attitude: chain.camera_attitude(
                    &system.mounts,
                    &tracker,
                    &true_angles(angles.outer(), angles.inner()),
                ),
                cov: sigma,
            }),
            motion: None,
        })
        .collect();
    let lines: Vec<u64> = (2..).take(obs.len()).collect();
    let mut params = CalibrateParams::default();
    params.full.terms =
        model_terms(&["encoder-scale".into(), "once-per-rev".into()], &system).unwrap();
    let run = calibrate_observations(&system, &obs, &lines, &[], "sim", &params).unwrap();
    let c = run.calibration;
    let terms = c.file.terms.as_ref().expect("the terms are in the file");
    let by_name = |n: &str| terms.parameters.iter().find(|p| p.name == n).unwrap();
    assert_eq!(by_name("outer_scale").unit, "ppm");
    assert!(
        (by_name("outer_scale").value - 200.0).abs() < 0.01,
        "{:?}",
        by_name("outer_scale")
    );
    assert!((by_name("inner_cos").value - 6.0).abs() < 0.01);
    assert!((by_name("inner_sin").value + 4.0).abs() < 0.01);
    assert!(by_name("inner_scale").value.abs() < 0.01);

    let from_ron = Calibration::parse(&c.to_ron(), "c.ron").unwrap();
    assert_eq!(from_ron, c);
    assert_eq!(Calibration::parse_json(&c.to_json(), "c.json").unwrap(), c);

    // Held-out poses: the model with its terms against the truth, and without them.
    let plain = boresight_calib::CalibratedModel::chain_only(c.model.mounts, c.model.chain);
    let (mut worst, mut worst_plain) = (0.0f64, 0.0f64);
    for (tracker, angles) in poses(&mut rng, 200) {
        let truth = chain.camera_attitude(
            &system.mounts,
            &tracker,
            &true_angles(angles.outer(), angles.inner()),
        );
        worst = worst.max(
            from_ron
                .model
                .predict_true(&tracker, &angles, 0.0, None)
                .angle_to(&truth),
        );
        worst_plain = worst_plain.max(plain.predict_at(&tracker, &angles).angle_to(&truth));
    }
    assert!(
        worst < 0.01 * a,
        "with the terms: {} arcsec",
        worst * ARCSEC_PER_RAD
    );
    assert!(
        worst_plain > 10.0 * a,
        "without: {} arcsec",
        worst_plain * ARCSEC_PER_RAD
    );

    // A hand-edited term is refused, naming the field and its line.
    let edited = c.to_ron().replacen("\"outer_scale\"", "\"outer_scal\"", 1);
    let e = Calibration::parse(&edited, "edited.ron").unwrap_err();
    assert!(
        e.message.contains("terms") && e.message.contains("outer_scale"),
        "{e}"
    );
    assert!(e.line > 1, "{e}");
    // So is a breathing term without its period.
    assert!(
        model_terms(&["breathing".into()], &system)
            .unwrap_err()
            .contains("orbit_period_s")
    );
    assert!(
        model_terms(&["wobble".into()], &system)
            .unwrap_err()
            .contains("unknown term")
    );
}

/// Hand edits that leave every field valid but the file inconsistent (issue 15): a chain that
/// disagrees with the parameters, model `Paper` with a base misalignment, an asymmetric
/// correlation matrix. Each is refused naming the field.
#[test]
fn an_internally_inconsistent_file_is_refused() {
    let check = |c: &Calibration, field: &str| {
        let e = Calibration::parse(&c.to_ron(), "c.ron").unwrap_err();
        assert!(e.message.starts_with(field), "{field}: {e}");
    };
    let good = sample();
    assert_eq!(good.file.model, ModelKind::Full);
    let mut c = good.clone();
    c.file.chain.base_arcsec.0 += 10.0;
    check(&c, "chain");
    let mut c = good.clone();
    c.file.model = ModelKind::Paper;
    check(&c, "chain");
    let mut c = good.clone();
    let corr = c.file.correlations.as_mut().unwrap();
    corr[0][1] = 0.25;
    corr[1][0] = -0.25;
    check(&c, "correlations");
}
