//! Bad input: too few frames, NaN and non-unit values are typed errors naming the frame and
//! field.

use super::*;

#[test]
fn too_few_frames_is_a_typed_error() {
    let s = noise_free(chain_truth(), 2);
    let (frames, _) = simulate(&s, 8);
    assert!(matches!(
        fit_full_model(&s.mounts, &frames, &FullModelParams::default()),
        Err(CalibError::TooFewFrames {
            usable: 2,
            needed: 7,
            ..
        })
    ));
    assert!(matches!(
        two_angle_estimate(&s.mounts, &frames[..2], &TwoAngleParams::default()),
        Err(CalibError::TooFewFrames {
            usable: 2,
            needed: 3,
            ..
        })
    ));
    assert!(matches!(
        paper_estimate(&s.mounts, &frames[..1], &PaperParams::default()),
        Err(CalibError::TooFewFrames {
            usable: 1,
            needed: 2,
            ..
        })
    ));
    // Six frames: fewer than the seven parameters. Seven, as many as the parameters, are
    // taken (the poses of a scanning gimbal determine them, noise-free).
    let (seven, _) = simulate(&noise_free(chain_truth(), 7), 8);
    assert!(matches!(
        fit_full_model(&s.mounts, &seven[..6], &FullModelParams::default()),
        Err(CalibError::TooFewFrames { usable: 6, .. })
    ));
    let fit = fit_full_model(&s.mounts, &seven, &FullModelParams::default()).unwrap();
    assert_eq!(fit.frames_used, 7);
}

#[test]
fn each_non_finite_full_model_setting_is_refused_alone() {
    // The tolerance, the rank tolerance and each initial chain parameter, NaN or infinite one
    // at a time, the others as by default: NotFinite, not a fit.
    let s = Scenario::issue(chain_truth());
    let (frames, _) = simulate(&s, 6);
    let d = FullModelParams::default();
    let mut bad = Vec::new();
    for x in [f64::NAN, f64::INFINITY] {
        bad.push(FullModelParams { tolerance: x, ..d });
        bad.push(FullModelParams {
            rank_tolerance: x,
            ..d
        });
        for i in 0..7 {
            let mut p = d.initial.to_parameters();
            p[i] = x;
            bad.push(FullModelParams {
                initial: ChainErrors::from_parameters(&p),
                ..d
            });
        }
    }
    for params in &bad {
        let err = fit_full_model(&s.mounts, &frames, params).unwrap_err();
        assert!(
            matches!(err, CalibError::NotFinite { .. }),
            "{params:?}: {err:?}"
        );
    }
    assert!(fit_full_model(&s.mounts, &frames, &d).is_ok());
}

fn with_bad_tracker(q: nalgebra::Quaternion<f64>) -> Vec<Observation> {
    let (mut frames, _) = simulate(&noise_free(chain_truth(), 20), 11);
    frames[5].tracker =
        Rotation::from_quaternion_unchecked(nalgebra::UnitQuaternion::new_unchecked(q));
    frames
}

fn assert_invalid(frames: &[Observation], field: &str) {
    let mounts = sim::tilted_mounts();
    let results = [
        fit_full_model(&mounts, frames, &FullModelParams::default()).map(|_| ()),
        two_angle_estimate(&mounts, frames, &TwoAngleParams::default()).map(|_| ()),
        paper_estimate(&mounts, frames, &PaperParams::default()).map(|_| ()),
    ];
    for r in results {
        match r {
            Err(CalibError::InvalidObservation {
                index: 5,
                frame_id: 1005,
                field: f,
                ..
            }) => {
                assert_eq!(f, field)
            }
            other => panic!("expected an invalid {field}, got {other:?}"),
        }
    }
}

#[test]
fn nan_and_non_unit_inputs_are_typed_errors() {
    assert_invalid(
        &with_bad_tracker(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0)),
        "tracker",
    );
    assert_invalid(
        &with_bad_tracker(nalgebra::Quaternion::new(1.1, 0.0, 0.0, 0.0)),
        "tracker",
    );

    let (base, _) = simulate(&noise_free(chain_truth(), 20), 11);
    let mut frames = base.clone();
    frames[5].tracker_cov[(1, 1)] = f64::NAN;
    assert_invalid(&frames, "tracker_cov");

    // Positive diagonal, but eigenvalues 3e-10, -1e-10, 1e-10: not a covariance.
    let mut frames = base.clone();
    frames[5].tracker_cov =
        nalgebra::Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0) * 1e-10;
    assert_invalid(&frames, "tracker_cov");

    let mut frames = base.clone();
    frames[5].time_s = f64::INFINITY;
    assert_invalid(&frames, "time_s");

    let mut frames = base.clone();
    if let Some(c) = frames[5].camera.as_mut() {
        c.cov = nalgebra::Matrix3::zeros();
    }
    assert_invalid(&frames, "camera.cov");

    let mut frames = base.clone();
    if let Some(c) = frames[5].camera.as_mut() {
        c.attitude = Rotation::from_quaternion_unchecked(nalgebra::UnitQuaternion::new_unchecked(
            nalgebra::Quaternion::new(0.5, 0.5, 0.5, 0.6),
        ));
    }
    assert_invalid(&frames, "camera.attitude");

    // A NaN angle can only arrive by deserialisation, which bypasses GimbalAngles::new.
    let mut frames = base;
    frames[5].angles = ron::from_str("(outer: NaN, inner: 0.1)").unwrap();
    assert_invalid(&frames, "angles");
}

#[test]
fn thresholds_that_reject_every_frame_are_a_typed_error_not_a_fit() {
    // Huber and rejection thresholds of 1e-6 sigma: every frame's scaled distance is beyond
    // them, every weight 0. The full model must say so (no frame kept) rather than solve a
    // zero normal matrix; with the default thresholds the same frames fit.
    let s = Scenario::issue(chain_truth());
    let (frames, _) = simulate(&s, 5);
    let params = FullModelParams {
        robust: RobustParams {
            huber_k: 1e-6,
            reject: 1e-6,
        },
        ..FullModelParams::default()
    };
    let err = fit_full_model(&s.mounts, &frames, &params).unwrap_err();
    assert!(
        matches!(err, CalibError::TooFewAfterFiltering { kept: 0, .. }),
        "{err:?}"
    );
    assert!(fit_full_model(&s.mounts, &frames, &FullModelParams::default()).is_ok());
}
