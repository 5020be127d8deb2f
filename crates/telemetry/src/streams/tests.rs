//! The streams: interpolation error on analytic motion, rates against finite differences,
//! a synthetic data set calibrated back to its truth, and every bad-input rule.

use std::fmt::Write as _;

use hifitime::{Duration, Epoch, TimeScale};
use nalgebra::{UnitQuaternion, Vector3};

use boresight_frames::aberration::{SPEED_OF_LIGHT_KM_S, aberrate, unaberrate};
use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::{ChainErrors, EncoderOffsets, TruthChain};
use boresight_frames::{
    ARCSEC_PER_RAD, Body, Camera, GimbalBase, Icrs, RAD_PER_ARCSEC, Rotation, StarTracker,
};

use super::*;
use crate::calibrate::{CalibrateParams, calibrate_observations};
use crate::calibration::ModelKind;
use crate::time::parse_time_tag;

/// A smooth scan: the tracker turning about a wandering axis at up to about 1 deg/s.
fn truth_tracker(t: f64) -> UnitQuaternion<f64> {
    let w = 0.06;
    let phi = Vector3::new(
        0.3 * (w * t).sin() + 0.002 * t,
        0.2 * (0.7 * w * t + 0.4).sin(),
        0.1 * (1.3 * w * t).cos() + 0.001 * t,
    );
    UnitQuaternion::from_scaled_axis(phi) * UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0)
}

/// Gimbal scans at up to about 1 deg/s.
fn truth_angles(t: f64) -> (f64, f64) {
    let tau = std::f64::consts::TAU;
    (
        60f64.to_radians() * (tau * t / 400.0).sin(),
        40f64.to_radians() * (tau * t / 250.0 + 1.0).sin(),
    )
}

/// The body rate of the analytic truth by a central difference (step 1e-4 s; its error,
/// ~ rate''' h^2 / 6, is below 1e-12 rad/s here).
fn truth_rate(t: f64) -> Vector3<f64> {
    let h = 1e-4;
    -(truth_tracker(t + h) * truth_tracker(t - h).inverse()).scaled_axis() / (2.0 * h)
}

#[test]
fn cubic_attitude_error_on_a_smooth_scan() {
    // 10 Hz samples of the scan; 2,000 instants between them. Cubic (four samples in the
    // chart of the left one) against slerp (two).
    let times: Vec<f64> = (0..2_000).map(|k| k as f64 * 0.1).collect();
    let qs: Vec<_> = times.iter().map(|&t| truth_tracker(t)).collect();
    let (mut cubic, mut slerp, mut rate_err, mut rate_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for k in 0..2_000 {
        let t = 1.0 + k as f64 * 0.0987;
        let (q, w) = interp::attitude(&times, &qs, t, 0.3).unwrap();
        cubic = cubic.max(q.angle_to(&truth_tracker(t)));
        let i = (t / 0.1).floor() as usize;
        let s = qs[i].slerp(&qs[i + 1], (t - times[i]) / 0.1);
        slerp = slerp.max(s.angle_to(&truth_tracker(t)));
        rate_err = rate_err.max((w - truth_rate(t)).norm());
        rate_max = rate_max.max(truth_rate(t).norm());
    }
    let (c, s) = (cubic * ARCSEC_PER_RAD, slerp * ARCSEC_PER_RAD);
    println!(
        "10 Hz attitude, peak rate {:.3} deg/s: cubic max error {c:.2e} arcsec, slerp {s:.2e} \
         arcsec; rate error {rate_err:.2e} rad/s",
        rate_max.to_degrees()
    );
    // Measured: cubic 2.6e-6 arcsec, slerp 0.32 arcsec (peak rate 1.2 deg/s).
    assert!(c < 1e-3, "cubic {c}");
    assert!(
        s > 100.0 * c,
        "slerp {s} should be far worse than cubic {c}"
    );
    // The rate: against the truth's central difference, to 1e-8 rad/s (2 mas/s).
    assert!(rate_err < 1e-8, "{rate_err}");
}

#[test]
fn rates_are_the_derivatives_of_the_interpolants() {
    // Whatever the samples, the rate returned is the derivative of the attitude returned: a
    // central difference of the interpolant (step 1e-5 s, inside one interval) agrees to
    // 1e-9 rad/s. Likewise the encoder angles.
    let times: Vec<f64> = (0..50)
        .map(|k| k as f64 * 0.1 + 0.01 * (k as f64).sin())
        .collect();
    let qs: Vec<_> = times.iter().map(|&t| truth_tracker(3.0 * t)).collect();
    let angles: Vec<f64> = times.iter().map(|&t| truth_angles(40.0 * t).0).collect();
    for k in 0..200 {
        let t = 0.05 + k as f64 * 0.0231;
        let h = 1e-5;
        let (q, w) = interp::attitude(&times, &qs, t, 1.0).unwrap();
        let (qp, _) = interp::attitude(&times, &qs, t + h, 1.0).unwrap();
        let (qm, _) = interp::attitude(&times, &qs, t - h, 1.0).unwrap();
        let fd = -(qp * qm.inverse()).scaled_axis() / (2.0 * h);
        // An interval boundary between t - h and t + h changes the polynomial: skip those.
        let crosses = times.iter().any(|&x| (x - t).abs() < 2.0 * h);
        if !crosses {
            assert!((fd - w).norm() < 1e-8, "t {t}: {fd} vs {w}");
        }
        let _ = q;
        let (_, r) = interp::angle(&times, &angles, t, 1.0).unwrap();
        let (ap, _) = interp::angle(&times, &angles, t + h, 1.0).unwrap();
        let (am, _) = interp::angle(&times, &angles, t - h, 1.0).unwrap();
        if !crosses {
            assert!(((ap - am) / (2.0 * h) - r).abs() < 1e-7, "t {t}");
        }
    }
}

#[test]
fn encoder_error_on_a_scan_and_the_wrap() {
    // 100 Hz encoder samples of the 1 deg/s scans: cubic error and linear error.
    let times: Vec<f64> = (0..20_000).map(|k| k as f64 * 0.01).collect();
    let outer: Vec<f64> = times.iter().map(|&t| truth_angles(t).0).collect();
    let (mut cubic, mut linear) = (0.0f64, 0.0f64);
    for k in 0..5_000 {
        let t = 1.0 + k as f64 * 0.0371;
        let (a, _) = interp::angle(&times, &outer, t, 0.03).unwrap();
        cubic = cubic.max((a - truth_angles(t).0).abs());
        let i = (t / 0.01).floor() as usize;
        let f = (t - times[i]) / 0.01;
        linear = linear.max((outer[i] * (1.0 - f) + outer[i + 1] * f - truth_angles(t).0).abs());
    }
    let (c, l) = (cubic * ARCSEC_PER_RAD, linear * ARCSEC_PER_RAD);
    println!("100 Hz encoders: cubic max error {c:.2e} arcsec, linear {l:.2e} arcsec");
    assert!(c < 1e-5 && l < 2e-3, "cubic {c}, linear {l}");
    // Across +-180 degrees: 179.9, -179.9 at 0 and 1 s; the middle is 180.
    let wrap = [179.9f64.to_radians(), (-179.9f64).to_radians()];
    let (a, r) = interp::angle(&[0.0, 1.0], &wrap, 0.5, 2.0).unwrap();
    assert!(
        (a.abs() - std::f64::consts::PI).abs() < 1e-12,
        "{}",
        a.to_degrees()
    );
    assert!((r - 0.2f64.to_radians()).abs() < 1e-12);
}

// ---- a synthetic data set ------------------------------------------------------------------

const EPOCH: &str = "2026-03-01T00:00:00 UTC";

fn tag(e: Epoch, scale: TimeScale) -> String {
    let (y, mo, d, h, mi, s, ns) = e.to_gregorian(scale);
    let name = match scale {
        TimeScale::UTC => "UTC",
        TimeScale::TAI => "TAI",
        TimeScale::TT => "TT",
        _ => "GPST",
    };
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{ns:09} {name}")
}

fn at(t: f64) -> Epoch {
    parse_time_tag(EPOCH).unwrap().to_time_scale(TimeScale::TAI) + Duration::from_seconds(t)
}

fn mounts() -> Mounts {
    Mounts {
        tracker_to_body: Rotation::<StarTracker, Body>::from_axis_angle([0.2, 1.0, 0.1], 0.7)
            .unwrap(),
        body_to_gimbal_base: Rotation::<Body, GimbalBase>::from_axis_angle([1.0, -0.3, 0.2], 1.9)
            .unwrap(),
    }
}

fn chain() -> TruthChain {
    TruthChain {
        chain: ChainErrors {
            base: Vector3::new(40.0, -25.0, 60.0) * RAD_PER_ARCSEC,
            nonorthogonality: 15.0 * RAD_PER_ARCSEC,
            mounting: Vector3::new(-30.0, 50.0, 80.0) * RAD_PER_ARCSEC,
        },
        encoder: EncoderOffsets {
            outer: 0.0,
            inner: 0.0,
        },
    }
}

fn system(extra: &str) -> System {
    let q = |r: [f64; 4]| format!("({}, {}, {}, {})", r[0], r[1], r[2], r[3]);
    let m = mounts();
    System::parse(
        &format!(
            "(tracker_to_body: {}, body_to_gimbal_base: {}, epoch: Some(\"{EPOCH}\"), {extra})",
            q(m.tracker_to_body.to_wxyz()),
            q(m.body_to_gimbal_base.to_wxyz())
        ),
        "system.ron",
    )
    .unwrap()
}

/// The files of a data set: tracker at 10 Hz in GPST tags, encoders at 100 Hz in seconds since
/// the epoch, camera at 0.5 Hz with 30 ms exposure in UTC tags, stamped `latency_s` early
/// (true mid-exposure = stamp + latency), the camera the truth chain at the true instant.
struct DataSet {
    tracker: String,
    encoders: String,
    camera: String,
}

fn data_set(
    seconds: f64,
    latency_s: f64,
    tracker_of: impl Fn(f64) -> UnitQuaternion<f64>,
) -> DataSet {
    let (mounts, chain) = (mounts(), chain());
    let mut tracker = String::from("# tracker\ntime,qw,qx,qy,qz\n");
    let mut t = -5.0;
    while t <= seconds + 5.0 {
        let q = tracker_of(t);
        let _ = writeln!(
            tracker,
            "{},{},{},{},{}",
            tag(at(t), TimeScale::GPST),
            q.w,
            q.i,
            q.j,
            q.k
        );
        t += 0.1;
    }
    let mut encoders = String::from("inner_deg,time,outer_deg\n");
    for k in -500..=((seconds + 5.0) * 100.0) as i64 {
        let t = k as f64 * 0.01;
        let (a, b) = truth_angles(t);
        let _ = writeln!(encoders, "{},{t},{}", b.to_degrees(), a.to_degrees());
    }
    let mut camera = String::from("time,exposure_s,qw,qx,qy,qz\n");
    let mut k = 0;
    loop {
        let stamp = k as f64 * 2.0 + 0.013;
        if stamp > seconds {
            break;
        }
        let true_t = stamp + latency_s;
        let a0: Rotation<Icrs, StarTracker> =
            Rotation::from_quaternion_unchecked(truth_tracker(true_t));
        let (a, b) = truth_angles(true_t);
        let cam = chain.camera_attitude(&mounts, &a0, &GimbalAngles::new(a, b).unwrap());
        let q = cam.to_wxyz();
        let _ = writeln!(
            camera,
            "{},0.03,{},{},{},{}",
            tag(at(stamp), TimeScale::UTC),
            q[0],
            q[1],
            q[2],
            q[3]
        );
        k += 1;
    }
    DataSet {
        tracker,
        encoders,
        camera,
    }
}

fn read(data: &DataSet, system: &System) -> (Streams, CameraStream) {
    let mut timeline = Timeline::at(system.streams.epoch.unwrap());
    let camera = read_camera(
        data.camera.as_bytes(),
        "C.csv",
        system,
        &mut timeline,
        false,
    )
    .unwrap();
    let streams = read_kept(data, system, &Keep::All);
    streams.check_overlap(&camera.times).unwrap();
    (streams, camera)
}

#[test]
fn streams_calibrate_back_to_the_truth_and_see_the_latency() {
    let system = system("");
    let latency = 0.025;
    let data = data_set(1_000.0, latency, truth_tracker);
    let (streams, camera) = read(&data, &system);
    assert_eq!(camera.times.times.len(), 500);
    // Times in three scales and forms meet on one timeline: the camera's first stamp.
    assert!(
        (camera.times.times[0] - 0.013).abs() < 1e-6,
        "{}",
        camera.times.times[0]
    );
    assert!((streams.tracker.times.times[0] + 5.0).abs() < 1e-6);
    assert!((streams.tracker.times.median_interval_s - 0.1).abs() < 1e-6);
    let params = CalibrateParams::new(ModelKind::Full);
    let fit = |offset: f64| {
        let o = streams.observations(&system, &camera, offset);
        assert!(o.skipped.is_empty(), "{:?}", o.skipped.first());
        assert_eq!(o.aberration, AberrationApplied::Off);
        let run = calibrate_observations(&system, &o.observations, &o.lines, &[], "C.csv", &params)
            .unwrap();
        (o, run)
    };
    let (o, run) = fit(latency);
    // The rates at a frame: the truth's.
    let first = &o.observations[0];
    let m = first.motion.unwrap();
    assert!((m.tracker_rate - truth_rate(first.time_s)).norm() < 1e-8);
    let truth_outer_rate =
        (truth_angles(first.time_s + 1e-5).0 - truth_angles(first.time_s - 1e-5).0) / 2e-5;
    assert!((m.outer_rate - truth_outer_rate).abs() < 1e-8);
    // The chain: recovered to 1e-3 arcsec (interpolation error is 1e-5 arcsec).
    let truth = chain().fold().to_parameters();
    let got = run.calibration.model.chain.to_parameters();
    for (t, g) in truth.iter().zip(got) {
        assert!(
            (t - g).abs() * ARCSEC_PER_RAD < 1e-3,
            "{:?} vs {:?}",
            truth,
            got
        );
    }
    assert!(run.calibration.file.residuals.boresight_rms_arcsec < 1e-3);
    // With the latency ignored, the 1 deg/s motion over 25 ms leaves tens of arcsec.
    let (_, wrong) = fit(0.0);
    let rms = wrong.calibration.file.residuals.boresight_rms_arcsec;
    assert!(rms > 5.0, "{rms}");
}

#[test]
fn frames_in_gaps_and_outside_are_skipped_with_their_reason() {
    let system = system("");
    let mut data = data_set(100.0, 0.0, truth_tracker);
    // Remove 2 s of tracker rows around t = 50 (the frame stamped 50.013).
    let lines: Vec<&str> = data.tracker.lines().collect();
    let kept: Vec<&str> = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !(2 + 540..2 + 560).contains(i))
        .map(|(_, l)| *l)
        .collect();
    data.tracker = kept.join("\n");
    // And a camera frame after the encoders end.
    let extra = format!("{},0.03,1,0,0,0\n", tag(at(140.0), TimeScale::UTC));
    data.camera.push_str(&extra);
    let (streams, camera) = read(&data, &system);
    let o = streams.observations(&system, &camera, 0.0);
    let reasons: Vec<String> = o.skipped.iter().map(|s| s.reason.to_string()).collect();
    assert_eq!(o.skipped.len(), 2, "{reasons:?}");
    assert!(
        reasons[0].contains("gap of the tracker stream"),
        "{reasons:?}"
    );
    assert!(
        reasons[1].contains("outside the tracker stream"),
        "{reasons:?}"
    );
    assert_eq!(o.skip_counts()[0], (1, 1));
    assert_eq!(o.observations.len() + 2, camera.times.times.len());
}

#[test]
fn an_uncorrected_tracker_is_corrected_from_the_velocity_stream() {
    // The tracker reports the apparent attitude: its boresight direction is the natural
    // direction of the star seen there. With the velocity stream and `Uncorrected`, the
    // observation's tracker is the geometric one again (to 1e-6 arcsec).
    let system = system("tracker_aberration: Uncorrected");
    let v = Vector3::new(-12.0, 25.0, 9.5);
    let beta = v / SPEED_OF_LIGHT_KM_S;
    let apparent = |t: f64| {
        let a = truth_tracker(t);
        let b = a.inverse() * Vector3::z();
        let n = unaberrate(&b, &beta);
        assert!((aberrate(&n, &beta) - b).norm() < 1e-15);
        a * UnitQuaternion::rotation_between(&n, &b).unwrap()
    };
    let data = data_set(100.0, 0.0, apparent);
    let mut timeline = Timeline::at(system.streams.epoch.unwrap());
    let camera = read_camera(
        data.camera.as_bytes(),
        "C.csv",
        &system,
        &mut timeline,
        false,
    )
    .unwrap();
    let tracker = read_tracker(
        data.tracker.as_bytes(),
        "T.csv",
        &system,
        &mut timeline,
        false,
        &Keep::All,
    )
    .unwrap();
    let encoders = read_encoders(
        data.encoders.as_bytes(),
        "E.csv",
        &system,
        &mut timeline,
        false,
        &Keep::All,
    )
    .unwrap();
    let velocity_text = format!(
        "time,vx_km_s,vy_km_s,vz_km_s\n-10,{0},{1},{2}\n50,{0},{1},{2}\n200,{0},{1},{2}\n",
        v.x, v.y, v.z
    );
    let velocity = read_velocity(
        velocity_text.as_bytes(),
        "V.csv",
        &system,
        &mut timeline,
        false,
        &Keep::All,
    )
    .unwrap();
    let streams = Streams::new(tracker, encoders, Some(velocity)).unwrap();
    let o = streams.observations(&system, &camera, 0.0);
    assert_eq!(
        o.aberration,
        AberrationApplied::On {
            tracker_corrected: true,
            camera_corrected: false
        }
    );
    for ob in &o.observations {
        let truth = truth_tracker(ob.time_s);
        let err = ob.tracker.quaternion().angle_to(&truth) * ARCSEC_PER_RAD;
        assert!(err < 1e-4, "{err}");
        let raw = apparent(ob.time_s).angle_to(&truth) * ARCSEC_PER_RAD;
        assert!(raw > 1.0, "{raw}");
    }
}

#[test]
fn a_geocentric_velocity_gets_earth_s_added() {
    let bary = system("");
    let geo = system("velocity_reference: Geocentric");
    let text = "time,vx_km_s,vy_km_s,vz_km_s\n0,1,2,3\n86400,1,2,3\n";
    let read = |s: &System| {
        read_velocity(
            text.as_bytes(),
            "V.csv",
            s,
            &mut Timeline::at(s.streams.epoch.unwrap()),
            false,
            &Keep::All,
        )
        .unwrap()
    };
    let (b, g) = (read(&bary), read(&geo));
    let earth = crate::ephemeris::earth_barycentric_velocity_km_s(at(86_400.0));
    for k in 0..3 {
        assert_eq!(b.velocity_km_s[k][1], [1.0, 2.0, 3.0][k]);
        assert!((g.velocity_km_s[k][1] - b.velocity_km_s[k][1] - earth[k]).abs() < 1e-12);
    }
}

// ---- bad input -----------------------------------------------------------------------------

#[track_caller]
fn bad_row(result: Result<impl std::fmt::Debug, StreamError>) -> BadRow {
    match result {
        Err(StreamError::Read(TelemetryError::Row(b))) => b,
        other => panic!("expected a bad row, got {other:?}"),
    }
}

#[track_caller]
fn check(b: &BadRow, file: &str, line: u64, column: &str, reason: &str) {
    assert_eq!(
        (b.source_name.as_str(), b.line, b.column.as_str()),
        (file, line, column),
        "{b}"
    );
    assert!(b.reason.contains(reason), "{b}");
    assert!(
        b.to_string()
            .starts_with(&format!("{file}:{line}: column `{column}`")),
        "{b}"
    );
}

#[test]
fn every_bad_input_rule_names_file_line_and_column() {
    let system = system("");
    let tl = || Timeline::at(system.streams.epoch.unwrap());
    let tracker = |text: &str| {
        read_tracker(
            text.as_bytes(),
            "T.csv",
            &system,
            &mut tl(),
            false,
            &Keep::All,
        )
    };
    let head = "time,qw,qx,qy,qz\n";
    // Backwards and repeated.
    let b = bad_row(tracker(&format!(
        "{head}1,1,0,0,0\n2,1,0,0,0\n1.5,1,0,0,0\n"
    )));
    check(&b, "T.csv", 4, "time", "time goes backwards");
    let b = bad_row(tracker(&format!("{head}# c\n1,1,0,0,0\n1,1,0,0,0\n")));
    check(&b, "T.csv", 4, "time", "repeated time");
    // Unknown and missing scale.
    let b = bad_row(tracker(&format!("{head}2026-03-01T00:00:01 UT1,1,0,0,0\n")));
    check(&b, "T.csv", 2, "time", "unknown time scale `UT1`");
    let b = bad_row(tracker(&format!("{head}2026-03-01T00:00:01,1,0,0,0\n")));
    check(&b, "T.csv", 2, "time", "missing time scale");
    // Velocity above 100 km/s.
    let v = read_velocity(
        "time,vx_km_s,vy_km_s,vz_km_s\n0,30,0,0\n1,0,150,0\n".as_bytes(),
        "V.csv",
        &system,
        &mut tl(),
        false,
        &Keep::All,
    );
    check(
        &bad_row(v),
        "V.csv",
        3,
        "vx_km_s..vz_km_s",
        "above 100 km/s",
    );
    // Exposure negative, and longer than the gap between frames.
    let camera = |text: &str| read_camera(text.as_bytes(), "C.csv", &system, &mut tl(), false);
    let head = "time,exposure_s,qw,qx,qy,qz\n";
    let b = bad_row(camera(&format!("{head}0,-0.01,1,0,0,0\n")));
    check(&b, "C.csv", 2, "exposure_s", "exposure >= 0");
    let b = bad_row(camera(&format!("{head}0,0.03,1,0,0,0\n2,2.5,1,0,0,0\n")));
    check(
        &b,
        "C.csv",
        3,
        "exposure_s",
        "longer than the 2 s since the previous frame",
    );
    // Encoders outside the range; a non-number.
    let b = bad_row(read_encoders(
        "time,outer_deg,inner_deg\n0,0,0\n1,0,200\n".as_bytes(),
        "E.csv",
        &system,
        &mut tl(),
        false,
        &Keep::All,
    ));
    check(&b, "E.csv", 3, "inner_deg", "outside the encoder range");
    // Seconds since the epoch without an epoch.
    let no_epoch = System::parse(
        "(tracker_to_body: (1.0, 0.0, 0.0, 0.0), body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0))",
        "s.ron",
    )
    .unwrap();
    let b = bad_row(read_tracker(
        "time,qw,qx,qy,qz\n1.5,1,0,0,0\n".as_bytes(),
        "T.csv",
        &no_epoch,
        &mut Timeline::from_first_tag(),
        false,
        &Keep::All,
    ));
    check(&b, "T.csv", 2, "time", "need an `epoch`");
    // Streams that do not overlap.
    let t = read_tracker(
        "time,qw,qx,qy,qz\n0,1,0,0,0\n10,1,0,0,0\n".as_bytes(),
        "T.csv",
        &system,
        &mut tl(),
        false,
        &Keep::All,
    )
    .unwrap();
    let e = read_encoders(
        "time,outer_deg,inner_deg\n20,0,0\n30,0,0\n".as_bytes(),
        "E.csv",
        &system,
        &mut tl(),
        false,
        &Keep::All,
    )
    .unwrap();
    let err = Streams::new(t, e, None).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("T.csv (lines (2, 3)")
            && text.contains("E.csv (lines (2, 3)")
            && text.contains("do not overlap"),
        "{text}"
    );
    // Header rules: sigma or covariance columns, not both; groups complete.
    let e = camera("time,exposure_s,qw,qx,qy,qz,camera_sigma_x_arcsec\n").unwrap_err();
    assert!(
        e.to_string().contains("C.csv:1: header: the columns"),
        "{e}"
    );
    // Skipping: the bad rows are listed, the good ones kept.
    let s = read_tracker(
        "time,qw,qx,qy,qz\n1,1,0,0,0\n0.5,1,0,0,0\n2,1,0,0\n3,1,0,0,0\n".as_bytes(),
        "T.csv",
        &system,
        &mut tl(),
        true,
        &Keep::All,
    )
    .unwrap();
    assert_eq!(s.times.times, vec![1.0, 3.0]);
    let lines: Vec<u64> = s.times.skipped.iter().map(|b| b.line).collect();
    assert_eq!(lines, vec![3, 4]);
}

#[test]
fn a_line_longer_than_the_bound_is_refused_without_reading_it_whole() {
    let system = system("");
    let text = format!(
        "time,qw,qx,qy,qz\n0,1,0,0,0\n1,{}\n",
        "1".repeat(MAX_LINE_BYTES + 10)
    );
    let mut timeline = Timeline::at(system.streams.epoch.unwrap());
    let e = read_tracker(
        text.as_bytes(),
        "T.csv",
        &system,
        &mut timeline,
        false,
        &Keep::All,
    )
    .unwrap_err();
    assert!(e.to_string().contains("longer than"), "{e}");
}

#[test]
fn camera_covariance_columns_are_read_in_camera_axes() {
    let system = system("");
    let text = "time,exposure_s,qw,qx,qy,qz,camera_cov_xx_arcsec2,camera_cov_xy_arcsec2,camera_cov_xz_arcsec2,camera_cov_yy_arcsec2,camera_cov_yz_arcsec2,camera_cov_zz_arcsec2,frame_id\n\
0,0.03,1,0,0,0,4,1,0,9,0,900,17\n\
2,0.03,,,,,,,,,,,18\n\
4,0.03,1,0,0,0,4,5,0,4,0,900,19\n";
    let b = bad_row(read_camera(
        text.as_bytes(),
        "C.csv",
        &system,
        &mut Timeline::at(system.streams.epoch.unwrap()),
        false,
    ));
    assert_eq!(b.line, 4, "{b}");
    assert!(b.reason.contains("positive definite"), "{b}");
    let c = read_camera(
        text.as_bytes(),
        "C.csv",
        &system,
        &mut Timeline::at(system.streams.epoch.unwrap()),
        true,
    )
    .unwrap();
    assert_eq!(c.frame_ids, vec![17, 18]);
    let (_, cov) = c.solutions[0].unwrap();
    let cov = cov.unwrap() * ARCSEC_PER_RAD * ARCSEC_PER_RAD;
    assert!((cov[(0, 1)] - 1.0).abs() < 1e-9 && (cov[(1, 0)] - 1.0).abs() < 1e-9);
    assert!((cov[(2, 2)] - 900.0).abs() < 1e-9);
    assert!(c.solutions[1].is_none());
    let _: Rotation<Icrs, Camera> = Rotation::from_quaternion_unchecked(c.solutions[0].unwrap().0);
}

// ---- the latency loop ----------------------------------------------------------------------

/// Calibrates the streams with the latency loop and the given terms.
fn loop_fit(
    system: &System,
    streams: &Streams,
    camera: &CameraStream,
    terms: &[&str],
) -> crate::calibrate::StreamRun {
    let mut params = CalibrateParams::new(ModelKind::Full);
    let names: Vec<String> = terms.iter().map(|s| (*s).to_owned()).collect();
    params.full.terms = crate::calibrate::model_terms(&names, system).unwrap();
    crate::calibrate::calibrate_streams(
        system,
        streams,
        camera,
        &[],
        "C.csv",
        &params,
        &crate::calibrate::StreamFit::default(),
    )
    .unwrap()
}

fn term(run: &crate::calibrate::StreamRun, name: &str) -> f64 {
    let t = run.run.calibration.file.terms.as_ref().unwrap();
    t.parameters.iter().find(|p| p.name == name).unwrap().value
}

#[test]
fn the_latency_loop_recovers_a_large_latency_exactly() {
    // 250 ms of latency on the 1 deg/s scans (truth written in `data_set`, apart from the
    // model): one first-order fit at offset 0 is off by the neglected second-order motion;
    // re-sampled at its estimate and fitted again, the offset settles within the loop's 1 us
    // tolerance on the truth, the chain within 1e-3 arcsec.
    let system = system("");
    let latency = 0.25;
    let data = data_set(1_000.0, latency, truth_tracker);
    let (streams, camera) = read(&data, &system);
    let run = loop_fit(&system, &streams, &camera, &["camera-offset"]);
    let st = run.run.calibration.file.streams.as_ref().unwrap();
    let steps = &st.offsets.steps;
    let first = steps[0].camera_correction_ms;
    let got = term(&run, "camera_time_offset");
    println!(
        "latency 250 ms: first-order fit {first:.6} ms, loop {got:.9} ms after {} fits: {steps:?}",
        steps.len()
    );
    assert!(st.offsets.converged, "{:?}", st.offsets);
    assert!((2..=8).contains(&steps.len()), "{steps:?}");
    // Measured: the loop 1.2e-7 ms from the truth after 3 fits, the first fit 0.0131 ms.
    assert!(
        (got - latency * 1e3).abs() < 1e-4,
        "loop {got} ms vs truth {} ms",
        latency * 1e3
    );
    // The one-shot first-order estimate is measurably off (the loop is needed).
    assert!(
        (first - latency * 1e3).abs() > 5e-3,
        "first-order {first} ms"
    );
    let truth = chain().fold().to_parameters();
    let fit = run.run.calibration.model.chain.to_parameters();
    for (t, g) in truth.iter().zip(fit) {
        assert!(
            (t - g).abs() * ARCSEC_PER_RAD < 1e-3,
            "{truth:?} vs {fit:?}"
        );
    }
    assert!(run.run.calibration.file.residuals.boresight_rms_arcsec < 1e-3);
    // The model predicts with the total offset.
    let v = run.run.calibration.model.values.camera_time_offset_s;
    assert!((v * 1e3 - got).abs() < 1e-12);
    assert_eq!(st.camera_frames, camera.times.times.len());
    assert_eq!(
        st.aberration,
        crate::calibration::AberrationFound::NoVelocity
    );
}

#[test]
fn the_latency_loop_recovers_camera_and_tracker_offsets_together() {
    // The tracker's stamps 40 ms late (an attitude stamped s is the truth at s + 0.04), the
    // camera's 25 ms: the tracker turns otherwise than the gimbal, so both are observable.
    let system = system("");
    let data = data_set(1_000.0, 0.025, |s| truth_tracker(s + 0.04));
    let (streams, camera) = read(&data, &system);
    let run = loop_fit(
        &system,
        &streams,
        &camera,
        &["camera-offset", "tracker-offset"],
    );
    let st = run.run.calibration.file.streams.as_ref().unwrap();
    let (c, t) = (
        term(&run, "camera_time_offset"),
        term(&run, "tracker_time_offset"),
    );
    println!("camera {c:.9} ms, tracker {t:.9} ms: {:?}", st.offsets);
    assert!(st.offsets.converged);
    // Measured: 3.7e-8 and 3.6e-7 ms from the truth after 2 fits.
    assert!(
        (c - 25.0).abs() < 1e-4 && (t - 40.0).abs() < 1e-4,
        "{c} {t}"
    );
    assert!(run.run.calibration.file.residuals.boresight_rms_arcsec < 1e-3);
}

#[test]
fn the_stream_section_survives_the_file_and_is_checked_on_reading() {
    use crate::calibration::Calibration;
    let system = system("");
    let mut data = data_set(200.0, 0.025, truth_tracker);
    // A camera frame after the encoders end: skipped, counted, listed.
    data.camera.push_str(&format!(
        "{},0.03,1,0,0,0\n",
        tag(at(240.0), TimeScale::UTC)
    ));
    let (streams, camera) = read(&data, &system);
    let run = loop_fit(&system, &streams, &camera, &["camera-offset"]);
    let c = &run.run.calibration;
    let st = c.file.streams.as_ref().unwrap();
    assert_eq!(st.skipped_frames.len(), 1);
    assert_eq!(st.skip_counts.tracker_outside, 1);
    assert!(
        st.skipped_frames[0]
            .reason
            .contains("outside the tracker stream")
    );
    for text in [c.to_ron(), c.to_json()] {
        let back = Calibration::parse_any(&text, "cal").unwrap();
        assert_eq!(&back.file, &c.file);
        assert_eq!(back.model, c.model);
    }
    // Counts that do not add up, a converged loop whose correction exceeds its tolerance, and
    // a term that is not the last offset plus its correction: each named.
    let ron = c.to_ron();
    let edit = |from: &str, to: &str| {
        assert!(ron.contains(from), "{from}");
        let e = Calibration::parse(&ron.replacen(from, to, 1), "cal.ron").unwrap_err();
        e.to_string()
    };
    let e = edit("tracker_outside: 1", "tracker_outside: 2");
    assert!(
        e.contains("skip_counts") && e.starts_with("cal.ron:"),
        "{e}"
    );
    let line = ron.lines().position(|l| l.contains("skip_counts")).unwrap() + 1;
    assert!(e.starts_with(&format!("cal.ron:{line}:")), "{e}");
    let last = st.offsets.steps.last().unwrap();
    let e = edit(
        &format!("camera_correction_ms: {:?}", last.camera_correction_ms),
        "camera_correction_ms: 0.5",
    );
    assert!(e.contains("converged"), "{e}");
    let e = edit(
        &format!("camera_sampled_ms: {:?}", last.camera_sampled_ms),
        "camera_sampled_ms: 30.0",
    );
    assert!(e.contains("offsets"), "{e}");
    // A file without the section (earlier versions) still reads.
    let mut old = c.file.clone();
    old.streams = None;
    let text = Calibration::new(old, "old.ron", "").unwrap().to_ron();
    assert!(!text.contains("streams"));
    assert!(
        Calibration::parse(&text, "old.ron")
            .unwrap()
            .file
            .streams
            .is_none()
    );
}

#[test]
fn default_terms_turn_the_camera_offset_on_when_the_frames_move() {
    let system = system("orbit_period_s: Some(5400.0)");
    let data = data_set(300.0, 0.025, truth_tracker);
    let (streams, camera) = read(&data, &system);
    let o = streams.observations(&system, &camera, 0.0);
    let (terms, why) = crate::calibrate::default_stream_terms(&system, &o).unwrap();
    assert!(
        terms.camera_time_offset && !terms.tracker_time_offset,
        "{why:?}"
    );
    // 300 s of frames: 0.06 of an orbit, no breathing.
    assert!(terms.breathing.is_none(), "{why:?}");
    assert!(why[0].starts_with("camera-offset on"), "{why:?}");
    assert!(why[1].starts_with("breathing off"), "{why:?}");
    // The same frames against shorter orbits: breathing from a quarter of an orbit on (the
    // span is that of the frames with a camera solution, a little under 300 s).
    let first = o.observations.first().unwrap().time_s;
    let span = o.observations.last().unwrap().time_s - first;
    for (orbits, on) in [(0.2, false), (0.249, false), (0.251, true), (0.5, true)] {
        let shorter = self::system(&format!("orbit_period_s: Some({})", span / orbits));
        let (terms, why) = crate::calibrate::default_stream_terms(&shorter, &o).unwrap();
        assert_eq!(terms.breathing.is_some(), on, "{orbits} orbit: {why:?}");
        assert_eq!(why[1].starts_with("breathing on"), on, "{why:?}");
    }
    // A still gimbal and tracker: off, with the reason.
    let still = data_set(300.0, 0.0, |_| truth_tracker(7.0));
    let mut lines: Vec<String> = still.encoders.lines().map(str::to_owned).collect();
    for l in lines.iter_mut().skip(1) {
        let cells: Vec<&str> = l.split(',').collect();
        *l = format!("10,{},20", cells[1]);
    }
    let still = DataSet {
        encoders: lines.join("\n"),
        ..still
    };
    let (streams, camera) = read(&still, &system);
    let o = streams.observations(&system, &camera, 0.0);
    let (terms, why) = crate::calibrate::default_stream_terms(&system, &o).unwrap();
    assert!(!terms.camera_time_offset, "{why:?}");
    assert!(why[0].starts_with("camera-offset off"), "{why:?}");
}

/// A FRAMES.json camera stream: times as tags or seconds read onto the timeline, and every
/// bad frame refused naming the frame, its id and the field.
#[test]
fn frame_times_read_the_frames_and_refuse_bad_ones_by_name() {
    use boresight_detector::frames_file::{FrameEntry, FrameTime, FramesFile};
    let system = system("");
    let entry = |id: u64, time: Option<FrameTime>, exposure_s: Option<f64>| FrameEntry {
        id,
        centroids: vec![[10.0, 20.0]],
        flux: None,
        prior_q: None,
        truth: None,
        time,
        exposure_s,
    };
    let file = |frames: Vec<FrameEntry>| FramesFile {
        fov_deg: 5.0,
        width_px: 1024,
        height_px: 1024,
        epoch_year: None,
        frames,
    };
    let epoch = system.streams.epoch.expect("the test system has an epoch");
    let read = |f: &FramesFile| frame_times(f, "f.json", &system, &mut Timeline::at(epoch));
    // A tag 2.5 s after the epoch, in TAI (37 s ahead of UTC), and seconds.
    let tai = tag(epoch + Duration::from_seconds(2.5), TimeScale::TAI);
    let good = file(vec![
        entry(7, Some(FrameTime::Seconds(1.0)), Some(0.03)),
        entry(9, Some(FrameTime::Tag(tai)), None),
        entry(4, Some(FrameTime::Seconds(4.25)), Some(0.5)),
    ]);
    let c = read(&good).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.frame_ids, [7, 9, 4]);
    assert_eq!(c.lines, [1, 2, 3]);
    assert_eq!(c.exposure_s, [0.03, 0.0, 0.5]);
    assert_eq!(c.source, CameraSource::IdentifiedHere);
    assert!(c.solutions.iter().all(Option::is_none));
    for (t, want) in c.times.times.iter().zip([1.0, 2.5, 4.25]) {
        assert!((t - want).abs() < 1e-9, "{t} vs {want}");
    }
    // Each bad frame: (frames, index, id, field, words of the reason).
    let cases = [
        (
            vec![entry(3, None, None)],
            0,
            3,
            "time",
            "needs each frame's time",
        ),
        (
            vec![entry(
                1,
                Some(FrameTime::Tag("2026-03-01T00:00:01 XYZ".into())),
                None,
            )],
            0,
            1,
            "time",
            "scale",
        ),
        (
            vec![
                entry(1, Some(FrameTime::Seconds(2.0)), None),
                entry(2, Some(FrameTime::Seconds(1.0)), None),
            ],
            1,
            2,
            "time",
            "time goes backwards",
        ),
        (
            vec![
                entry(1, Some(FrameTime::Seconds(2.0)), None),
                entry(2, Some(FrameTime::Seconds(2.0)), None),
            ],
            1,
            2,
            "time",
            "repeated time",
        ),
        (
            vec![
                entry(1, Some(FrameTime::Seconds(2.0)), None),
                entry(2, Some(FrameTime::Seconds(3.0)), Some(1.5)),
            ],
            1,
            2,
            "exposure_s",
            "longer than the 1 s",
        ),
        (
            vec![entry(5, Some(FrameTime::Seconds(2.0)), Some(-0.1))],
            0,
            5,
            "exposure_s",
            ">= 0",
        ),
    ];
    for (frames, index, id, field, words) in cases {
        let e = read(&file(frames)).expect_err(words);
        let text = e.to_string();
        match e {
            StreamError::BadFrame {
                source_name,
                index: i,
                id: got_id,
                field: f,
                ..
            } => {
                assert_eq!(
                    (source_name.as_str(), i, got_id, f),
                    ("f.json", index, id, field),
                    "{text}"
                );
                assert!(text.contains(words), "{text}");
            }
            other => panic!("{other:?}"),
        }
    }
    assert!(matches!(
        read(&file(vec![])),
        Err(StreamError::TooShort { rows: 0, .. })
    ));
}

/// The stream path of the calibrated gimbal range: `calibrate_streams` records the angles of
/// the frames it used (200 s of the scans: outer about 0 to 60 degrees, inner -40 to 40),
/// and `predict_at_times` gives each query its distance beyond them, 0 for the first half of
/// the scan and up to 60 degrees for the second (outer negative).
#[test]
fn stream_predictions_are_marked_outside_the_calibrated_range() {
    use crate::predict::{RangeCount, predict_at_times, write_timed_predictions};
    let system = system("");
    let latency = 0.025;
    let data = data_set(200.0, latency, truth_tracker);
    let (streams, camera) = read(&data, &system);
    let run = loop_fit(&system, &streams, &camera, &["camera-offset"]);
    let c = &run.run.calibration;
    let range = c.file.gimbal_range.expect("the range is recorded");
    // Independently: the truth's angles at the frames' true instants (the stamps plus the
    // latency); 1e-6 degree covers the interpolation (1e-10 arcsec) and the offset's
    // convergence (1 us at 1 deg/s).
    let mut outer = Vec::new();
    let mut inner = Vec::new();
    for &stamp in &camera.times.times {
        let (a, b) = truth_angles(stamp + latency);
        outer.push(a.to_degrees());
        inner.push(b.to_degrees());
    }
    let span = |v: &[f64]| {
        (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6;
    assert!(
        near(range.outer_deg, span(&outer)),
        "{range:?} vs {:?}",
        span(&outer)
    );
    assert!(
        near(range.inner_deg, span(&inner)),
        "{range:?} vs {:?}",
        span(&inner)
    );

    // Queries over the whole 400 s scan, from longer streams of the same truth.
    let longer = data_set(400.0, latency, truth_tracker);
    let (streams, _) = read(&longer, &system);
    let times: Vec<f64> = (0..40).map(|k| 5.0 + 10.0 * k as f64).collect();
    let queries = QueryTimes {
        text: times.iter().map(|t| t.to_string()).collect(),
        lines: (2..).take(times.len()).collect(),
        frame_ids: None,
        skipped: Vec::new(),
        times,
    };
    let predictions =
        predict_at_times(c, "cal", &system, "system.ron", &streams, &queries).unwrap();
    let beyond = |(lo, hi): (f64, f64), v: f64| (lo - v).max(v - hi).max(0.0);
    let mut outside = 0;
    for (p, &t) in predictions.iter().zip(&queries.times) {
        let (a, b) = truth_angles(t);
        let want =
            beyond(range.outer_deg, a.to_degrees()).max(beyond(range.inner_deg, b.to_degrees()));
        let p = p.prediction.as_ref().unwrap();
        let got = p.outside_range_deg.unwrap();
        assert!((got - want).abs() < 1e-6, "t {t}: {got} vs {want}");
        assert!((want - 0.5).abs() > 1e-3, "t {t}: a query at the margin");
        outside += usize::from(want > 0.5);
        assert_eq!(p.extrapolated(), Some(want > 0.5), "t {t}: {got}");
    }
    // The second half of the scan: t 205 to 395 s, outer negative.
    assert_eq!(outside, 20);
    let made = predictions
        .iter()
        .filter_map(|p| p.prediction.as_ref().ok());
    assert_eq!(RangeCount::of(c, made).outside, 20);
    let csv = write_timed_predictions(&predictions);
    assert!(
        csv.lines().next().unwrap().ends_with(",outside_range_deg"),
        "{csv}"
    );
    let columns = csv.lines().next().unwrap().split(',').count();
    assert!(
        csv.lines().all(|l| l.split(',').count() == columns),
        "{csv}"
    );
}

/// Reads the tracker and encoder streams of `data` holding the rows `keep` says.
fn read_kept(data: &DataSet, system: &System, keep: &Keep) -> Streams {
    let mut timeline = Timeline::at(system.streams.epoch.unwrap());
    let tracker = read_tracker(
        data.tracker.as_bytes(),
        "T.csv",
        system,
        &mut timeline,
        false,
        keep,
    )
    .unwrap();
    let encoders = read_encoders(
        data.encoders.as_bytes(),
        "E.csv",
        system,
        &mut timeline,
        false,
        keep,
    )
    .unwrap();
    Streams::new(tracker, encoders, None).unwrap()
}

#[test]
fn kept_rows_interpolate_as_the_whole_stream() {
    // The 1 deg/s scans with a 25 ms latency, a 2 s hole in the tracker at the frame stamped
    // 50.013, and a frame after the streams end. Held only near the camera stamps (and two
    // instants outside the streams), the streams must give every instant within the
    // half-width exactly what the whole streams give, misses and their reasons included.
    let system = system("");
    let mut data = data_set(100.0, 0.025, truth_tracker);
    let lines: Vec<&str> = data.tracker.lines().collect();
    data.tracker = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !(2 + 540..2 + 560).contains(i))
        .map(|(_, l)| *l)
        .collect::<Vec<_>>()
        .join("\n");
    data.camera.push_str(&format!(
        "{},0.03,1,0,0,0\n",
        tag(at(140.0), TimeScale::UTC)
    ));
    let (all, camera) = read(&data, &system);
    let mut instants = camera.times.times.clone();
    instants.push(-30.0);
    // Half-widths below the tracker's 0.1 s interval (most windows hold no tracker row), at
    // it, and the default.
    for w in [0.004, 0.1, 0.5] {
        let keep = Keep::near(instants.iter().copied(), w);
        let kept = read_kept(&data, &system, &keep);
        for (a, b) in [
            (&all.tracker.times, &kept.tracker.times),
            (&all.encoders.times, &kept.encoders.times),
        ] {
            // Held: at most the rows within w of each instant, two more on each side, and
            // one for rounding at each end.
            let per_instant = 2.0 * w / a.median_interval_s + 2.0 * CONTEXT_ROWS as f64 + 2.0;
            let bound = instants.len() as f64 * per_instant;
            assert!(
                (b.times.len() as f64) <= bound && b.times.len() < a.times.len(),
                "w {w}: {} of {} held, bound {bound}",
                b.times.len(),
                a.times.len()
            );
            assert_eq!(
                (a.rows, a.span_s, a.lines, a.median_interval_s, a.max_gap_s),
                (b.rows, b.span_s, b.lines, b.median_interval_s, b.max_gap_s),
                "w {w}"
            );
        }
        let mut compared = 0;
        let mut missed = 0;
        for &x in &instants {
            for k in -20..=20 {
                let t = x + w * f64::from(k) / 20.0;
                for tracker_offset in [0.0, -0.4 * w, 0.5 * w] {
                    if !keep.covers(t - tracker_offset) {
                        continue;
                    }
                    let (p, q) = (
                        all.sample_shifted(&system, t, tracker_offset),
                        kept.sample_shifted(&system, t, tracker_offset),
                    );
                    assert_eq!(p, q, "w {w}, t {t}, tracker offset {tracker_offset}");
                    compared += 1;
                    missed += usize::from(p.is_err());
                }
            }
        }
        // Before the streams, after them and in the hole: misses with their reasons.
        assert!(compared > 3_000 && missed > 40, "{compared} {missed}");
        // An instant whose rows were not held is refused, not interpolated.
        let far = kept.sample(&system, 31.0).unwrap_err();
        assert_eq!(far.miss, Miss::NotHeld { half_width_s: w }, "{far}");
        assert!(far.to_string().contains("max_time_offset_s"), "{far}");
    }
    // The calibration, its latency loop and its skipped frames: the same bit for bit.
    let keep = Keep::near(camera.times.times.iter().copied(), 0.5);
    let kept = read_kept(&data, &system, &keep);
    let fit = |streams: &Streams| {
        crate::calibrate::calibrate_streams(
            &system,
            streams,
            &camera,
            &[],
            "C.csv",
            &CalibrateParams::new(ModelKind::Full),
            &crate::calibrate::StreamFit {
                default_terms: true,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let (a, b) = (fit(&all), fit(&kept));
    assert_eq!(a.observations, b.observations);
    assert_eq!(a.run, b.run);
    assert!(term(&a, "camera_time_offset") > 24.0, "the loop ran");
}

#[test]
fn a_latency_beyond_the_rows_held_ends_the_calibration_naming_the_setting() {
    // 25 ms of latency, the streams held within 10 ms of each stamp: the loop's first
    // correction reaches beyond them, and the calibration says so instead of sampling rows
    // that are not the neighbours of its instants.
    let system = system("max_time_offset_s: 0.01");
    assert_eq!(system.streams.max_time_offset_s, 0.01);
    let data = data_set(200.0, 0.025, truth_tracker);
    let (_, camera) = read(&data, &system);
    let keep = Keep::near(
        camera.times.times.iter().copied(),
        system.streams.max_time_offset_s,
    );
    let streams = read_kept(&data, &system, &keep);
    let mut params = CalibrateParams::new(ModelKind::Full);
    params.full.terms =
        crate::calibrate::model_terms(&["camera-offset".to_owned()], &system).unwrap();
    let e = crate::calibrate::calibrate_streams(
        &system,
        &streams,
        &camera,
        &[],
        "C.csv",
        &params,
        &crate::calibrate::StreamFit::default(),
    )
    .unwrap_err();
    assert!(
        e.message.contains("max_time_offset_s") && e.message.contains("25."),
        "{e}"
    );
    // Out of its range, the setting is refused by name.
    for bad in ["0.0", "61.0", "NaN"] {
        let text = format!(
            "(tracker_to_body: (1.0, 0.0, 0.0, 0.0), body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),\n max_time_offset_s: {bad})"
        );
        let e = System::parse(&text, "s.ron").unwrap_err();
        assert!(
            e.message.contains("max_time_offset_s") && e.line == 2,
            "{e}"
        );
    }
}

#[test]
fn random_frame_times_are_read_or_refused_at_the_first_bad_frame() {
    // Semantic fuzzing of the FRAMES.json times (`calibrate --frames`): seeded random files
    // whose times and exposures mix good values with wrong meanings (no time, NaN, infinite,
    // repeated, going backwards, unknown scales and garbage tags; negative, NaN, infinite
    // exposures and exposures longer than the gap). The oracle applies the documented rules
    // frame by frame: a file is read exactly when every frame is good, with the oracle's
    // times, and is otherwise refused naming the first bad frame's index, id and field.
    use boresight_detector::frames_file::{FrameEntry, FrameTime, FramesFile};
    let system = system("");
    let epoch = system.streams.epoch.unwrap();
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut read_ok, mut refused) = (0, [0usize; 2]);
    for case in 0..3_000 {
        let n = (next() * 7.0) as usize;
        let mut frames = Vec::new();
        // (time, exposure) of each frame as the oracle sees it: `None` when the rule fails.
        let mut want: Vec<(Option<f64>, f64)> = Vec::new();
        // Times on a 1/8 s grid: exact in f64 and in a tag's nanoseconds, so that a tag and
        // seconds of the same instant compare equal.
        let mut t = (next() * 80.0).floor() / 8.0;
        for k in 0..n {
            let step = [1.0_f64, 0.5, 0.0, -0.5][(next() * 4.0) as usize].max(next() * 2.0 - 0.2);
            t += (step * 8.0).round() / 8.0;
            let (time, value) = match (next() * 10.0) as usize {
                0 => (None, None),
                1 => (Some(FrameTime::Seconds(f64::NAN)), None),
                2 => (Some(FrameTime::Seconds(f64::INFINITY)), None),
                3 => (Some(FrameTime::Tag(tag(at(t), TimeScale::TAI))), Some(t)),
                4 => (Some(FrameTime::Tag(tag(at(t), TimeScale::GPST))), Some(t)),
                5 => {
                    let bad = [
                        "2026-03-01T00:00:01 XYZ",
                        "yesterday",
                        "",
                        "2026-13-01T00:00:00 UTC",
                    ];
                    (
                        Some(FrameTime::Tag(bad[(next() * 4.0) as usize].into())),
                        None,
                    )
                }
                _ => (Some(FrameTime::Seconds(t)), Some(t)),
            };
            let exposure = match (next() * 8.0) as usize {
                0 => Some(-0.01),
                1 => Some(f64::NAN),
                2 => Some(f64::INFINITY),
                3 => Some(0.8 + next()),
                4 => None,
                _ => Some(next() * 0.1),
            };
            frames.push(FrameEntry {
                id: 100 + k as u64,
                centroids: vec![[1.0, 2.0]],
                flux: None,
                prior_q: None,
                truth: None,
                time,
                exposure_s: exposure,
            });
            want.push((value, exposure.unwrap_or(0.0)));
        }
        // The oracle: the first frame breaking a rule, and which field.
        let mut last: Option<f64> = None;
        let mut first_bad = None;
        for (k, &(time, exposure)) in want.iter().enumerate() {
            let Some(t) = time.filter(|t| last.is_none_or(|l| *t > l)) else {
                first_bad = Some((k, "time"));
                break;
            };
            let too_long = last.is_some_and(|l| exposure > t - l);
            if !(exposure.is_finite() && exposure >= 0.0) || too_long {
                first_bad = Some((k, "exposure_s"));
                break;
            }
            last = Some(t);
        }
        let file = FramesFile {
            fov_deg: 5.0,
            width_px: 64,
            height_px: 64,
            epoch_year: None,
            frames,
        };
        let got = frame_times(&file, "f.json", &system, &mut Timeline::at(epoch));
        match (got, first_bad) {
            (Ok(c), None) => {
                assert!(n > 0, "case {case}");
                for (got, (time, exposure)) in c.times.times.iter().zip(&want) {
                    assert!((got - time.unwrap()).abs() < 1e-6, "case {case}");
                    let _ = exposure;
                }
                let exposures: Vec<f64> = want.iter().map(|w| w.1).collect();
                assert_eq!(c.exposure_s, exposures, "case {case}");
                read_ok += 1;
            }
            (Err(StreamError::TooShort { rows: 0, .. }), None) => assert_eq!(n, 0),
            (
                Err(StreamError::BadFrame {
                    index, id, field, ..
                }),
                Some((k, f)),
            ) => {
                assert_eq!((index, id, field), (k, 100 + k as u64, f), "case {case}");
                refused[usize::from(f == "exposure_s")] += 1;
            }
            (other, oracle) => panic!("case {case}: {other:?}, oracle {oracle:?}"),
        }
    }
    // Both outcomes and both fields are exercised.
    assert!(
        read_ok > 100 && refused.iter().all(|&r| r > 300),
        "{read_ok} {refused:?}"
    );
}

#[test]
fn predictions_from_streams_held_near_the_queries_refuse_a_tracker_offset_beyond_them() {
    use crate::predict::{PredictError, predict_at_times};
    let system = system("");
    let data = data_set(200.0, 0.025, truth_tracker);
    let (streams, camera) = read(&data, &system);
    let run = loop_fit(&system, &streams, &camera, &["camera-offset"]);
    let times: Vec<f64> = (0..19).map(|k| 7.0 + 10.0 * k as f64).collect();
    let queries = QueryTimes {
        text: times.iter().map(|t| t.to_string()).collect(),
        lines: (2..).take(times.len()).collect(),
        frame_ids: None,
        skipped: Vec::new(),
        times: times.clone(),
    };
    // Held within 0.2 s of the queries: the same predictions as from the whole streams.
    let kept = read_kept(&data, &system, &Keep::near(times, 0.2));
    let mut c = run.run.calibration.clone();
    let whole = predict_at_times(&c, "cal", &system, "system.ron", &streams, &queries).unwrap();
    let near = predict_at_times(&c, "cal", &system, "system.ron", &kept, &queries).unwrap();
    assert_eq!(whole, near);
    assert!(near.iter().all(|p| p.prediction.is_ok()));
    // A tracker offset of 0.3 s reaches beyond the rows held: refused, naming the setting.
    c.model.values.tracker_time_offset_s = 0.3;
    let e = predict_at_times(&c, "cal", &system, "system.ron", &kept, &queries).unwrap_err();
    assert!(
        matches!(e, PredictError::OffsetBeyondStreams { held_s, .. } if held_s == 0.2)
            && e.to_string().contains("max_time_offset_s"),
        "{e}"
    );
    // From the whole streams it is predicted.
    assert!(predict_at_times(&c, "cal", &system, "system.ron", &streams, &queries).is_ok());
}
