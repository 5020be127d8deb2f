//! The calibration with spilling stores against the one in memory.

use boresight_calib::{CameraSolution, Observation, Storage, covariance_from_sigmas};
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{ARCSEC_PER_RAD, Camera, Rotation};
use rand::SeedableRng;

use super::*;

/// 9,000 simulated frames (more than two chunks of 4,096 records): every 7th without a camera
/// solution, every 40th with a camera attitude 60 arcsec off (down-weighted or rejected).
fn frames(system: &System) -> Vec<Observation> {
    use rand::RngExt;
    let a = 1.0 / ARCSEC_PER_RAD;
    let chain =
        ChainErrors::from_parameters(&[20.0, -10.0, 5.0, 8.0, -12.0, 30.0, 15.0].map(|x| x * a));
    let sigma = covariance_from_sigmas([2.0 * a, 2.0 * a, 20.0 * a]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
    (0..9000u64)
        .map(|i| {
            let tracker = Rotation::uniform(&mut rng);
            let angles = GimbalAngles::new(
                (rng.random::<f64>() * 2.0 - 1.0) * 1.5,
                (rng.random::<f64>() * 2.0 - 1.0) * 0.5,
            )
            .unwrap();
            let mut attitude = chain.camera_attitude(&system.mounts, &tracker, &angles);
            if i % 40 == 0 {
                let off = Rotation::<Camera, Camera>::from_axis_angle([1.0, 0.0, 0.0], 60.0 * a);
                attitude = attitude.then(&off.unwrap());
            }
            Observation {
                time_s: i as f64,
                frame_id: i,
                tracker,
                tracker_cov: sigma,
                angles,
                camera: (i % 7 != 3).then_some(CameraSolution {
                    attitude,
                    cov: sigma,
                }),
                motion: None,
            }
        })
        .collect()
}

/// The intake with stores that spill at their first chunk gives the calibration and the
/// per-frame results of the one in memory, exactly, for the three models.
#[test]
fn a_spilled_calibration_is_the_one_in_memory_exactly() {
    let system = System::parse(
        "(tracker_to_body: (1, 0, 0, 0), body_to_gimbal_base: (0.9659258, 0, 0, 0.2588190))",
        "system.ron",
    )
    .unwrap();
    let obs = frames(&system);
    let lines: Vec<u64> = (2..).take(obs.len()).collect();
    for model in [ModelKind::Full, ModelKind::TwoAngle, ModelKind::Paper] {
        let params = CalibrateParams::new(model);
        let memory = calibrate_observations(&system, &obs, &lines, &[], "sim", &params).unwrap();
        let a = &memory.calibration.file.frames;
        assert_eq!((a.rows, a.without_camera.len()), (9000, 1286), "{model:?}");
        assert!(
            !a.rejected.is_empty() || !a.down_weighted.is_empty(),
            "{model:?}: the offset frames must be noted"
        );
        let storage = Storage::spill_above(1, None);
        let mut intake = CalibrationIntake::new(&system, &params, "sim", &storage);
        for (o, &line) in obs.iter().zip(&lines) {
            intake.push(o, line);
        }
        let spilled = intake
            .calibrate(
                &mut |each: &mut dyn FnMut(&Observation, u64)| {
                    obs.iter().zip(&lines).for_each(|(o, &l)| each(o, l));
                    Ok(())
                },
                &[],
                0,
            )
            .unwrap();
        // Exact: the same calibration file, and every frame's values bit for bit.
        assert_eq!(spilled.calibration, memory.calibration, "{model:?}");
        assert_eq!(spilled.frames.to_vec().unwrap(), memory.frames, "{model:?}");
    }
}

/// A second pass that gives other observations than the first is an error, not a
/// calibration of mixed data.
#[test]
fn a_second_pass_that_differs_is_an_error() {
    let system = System::parse(
        "(tracker_to_body: (1, 0, 0, 0), body_to_gimbal_base: (1, 0, 0, 0))",
        "system.ron",
    )
    .unwrap();
    let obs = frames(&system);
    let params = CalibrateParams::new(ModelKind::TwoAngle);
    let mut intake = CalibrationIntake::new(&system, &params, "sim", &Storage::memory());
    for (i, o) in obs.iter().enumerate() {
        intake.push(o, i as u64 + 2);
    }
    let e = intake
        .calibrate(
            &mut |each: &mut dyn FnMut(&Observation, u64)| {
                obs[..100].iter().for_each(|o| each(o, 0));
                Ok(())
            },
            &[],
            0,
        )
        .unwrap_err();
    assert!(
        e.message.contains("gave 100 observations, not the 9000"),
        "{e}"
    );
}
