//! The sensor-stream export of a scenario with a time section, read back by
//! `boresight_telemetry::streams` and calibrated with the full model: the latency, the
//! breathing and the camera's attitude at held-out instants are those of the truth.
//!
//! The scenario is `beyond-time` at test size: the same chain, noise, clocks, scales, orbit,
//! aberration and breathing over the same three orbits, with fewer samples (camera every 40 s,
//! tracker 5 Hz, encoders 20 Hz) and the camera attitude known with noise instead of identified.

#![allow(clippy::unwrap_used)]

use std::fs::{self, File};
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use nalgebra::UnitQuaternion;

use boresight_calib::FullModelParams;
use boresight_frames::ARCSEC_PER_RAD;
use boresight_sim::export::{StreamExporter, TruthFrame};
use boresight_sim::pipeline::Campaign;
use boresight_sim::record::FrameRecord;
use boresight_sim::scenario::Scenario;
use boresight_telemetry::calibrate::{
    CalibrateParams, CalibrationRun, calibrate_observations, model_terms,
};
use boresight_telemetry::calibration::Calibration;
use boresight_telemetry::predict::predict_at_times;
use boresight_telemetry::streams::{
    CameraStream, Keep, QueryTimes, Streams, read_camera, read_encoders, read_query_times,
    read_tracker, read_velocity,
};
use boresight_telemetry::system::System;
use boresight_telemetry::time::Timeline;

/// `beyond-time` at test size.
fn scenario_text() -> String {
    let preset = boresight_sim::preset("beyond-time").expect("the preset");
    preset
        .replace("frames: 8100", "frames: 405")
        .replace("frame_interval_s: 2.0", "frame_interval_s: 40.0")
        .replace("rate_hz: 10.0, scale: GPST", "rate_hz: 5.0, scale: GPST")
        .replace("rate_hz: 100.0, scale: TAI", "rate_hz: 20.0, scale: TAI")
        .replace(
            "camera_attitude: LostInSpace",
            "camera_attitude: Known(noise_arcsec: (1.5, 1.5, 20.0))",
        )
}

struct Exported {
    dir: PathBuf,
    campaign: Campaign,
    truth: Vec<TruthFrame>,
}

fn write(dir: &Path, name: &str, f: impl FnOnce(&mut BufWriter<File>)) {
    let mut out = BufWriter::new(File::create(dir.join(name)).unwrap());
    f(&mut out);
    out.flush().unwrap();
}

fn export(text: &str, name: &str) -> Exported {
    let scenario = Scenario::parse(text, "test.ron").unwrap_or_else(|e| panic!("{e}"));
    let campaign = Campaign::new(scenario, None).unwrap();
    let mut scratch = campaign.scratch().unwrap();
    let n = campaign.scenario().frames.get();
    let records: Vec<FrameRecord> = (0..n)
        .map(|i| campaign.run_frame(i, &mut scratch))
        .collect();
    let dir = std::env::temp_dir().join(format!("boresight-streams-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    let mut e = StreamExporter::new(&campaign).expect("a time section");
    write(&dir, "tracker.csv", |o| {
        e.write_tracker(o, "tracker").unwrap();
    });
    write(&dir, "encoders.csv", |o| {
        e.write_encoders(o, "encoders").unwrap();
    });
    write(&dir, "velocity.csv", |o| {
        e.write_velocity(o, "velocity").unwrap();
    });
    write(&dir, "queries.csv", |o| {
        e.write_queries(o, "queries").unwrap();
    });
    write(&dir, "camera.csv", |o| {
        e.write_camera_header(o, "camera").unwrap();
        for r in &records {
            e.push_camera(r, o).unwrap();
        }
    });
    fs::write(dir.join("system.ron"), e.system().to_ron()).unwrap();
    let truth = (0..e.queries()).map(|j| e.query_truth(j)).collect();
    Exported {
        dir,
        campaign,
        truth,
    }
}

struct ReadBack {
    system: System,
    camera: CameraStream,
    streams: Streams,
    queries: QueryTimes,
}

fn read_back(dir: &Path, with_velocity: bool) -> ReadBack {
    let open = |name: &str| BufReader::new(File::open(dir.join(name)).unwrap());
    let text = fs::read_to_string(dir.join("system.ron")).unwrap();
    let system = System::parse(&text, "system.ron").unwrap_or_else(|e| panic!("{e}"));
    let mut timeline = Timeline::at(system.streams.epoch.expect("an epoch"));
    let camera = read_camera(
        open("camera.csv"),
        "camera.csv",
        &system,
        &mut timeline,
        false,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let tracker = read_tracker(
        open("tracker.csv"),
        "tracker.csv",
        &system,
        &mut timeline,
        false,
        &Keep::All,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let encoders = read_encoders(
        open("encoders.csv"),
        "encoders.csv",
        &system,
        &mut timeline,
        false,
        &Keep::All,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let velocity = with_velocity.then(|| {
        read_velocity(
            open("velocity.csv"),
            "velocity.csv",
            &system,
            &mut timeline,
            false,
            &Keep::All,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    });
    let queries = read_query_times(open("queries.csv"), "queries.csv", &mut timeline, false)
        .unwrap_or_else(|e| panic!("{e}"));
    let streams = Streams::new(tracker, encoders, velocity).unwrap_or_else(|e| panic!("{e}"));
    streams.check_overlap(&camera.times).unwrap();
    ReadBack {
        system,
        camera,
        streams,
        queries,
    }
}

fn calibrate(r: &ReadBack, terms: &[&str]) -> Calibration {
    calibrate_run(r, terms).calibration
}

fn calibrate_run(r: &ReadBack, terms: &[&str]) -> CalibrationRun {
    let names: Vec<String> = terms.iter().map(|s| (*s).to_owned()).collect();
    let mut params = CalibrateParams::default();
    params.full = FullModelParams {
        terms: model_terms(&names, &r.system).unwrap(),
        ..params.full
    };
    let o = r.streams.observations(&r.system, &r.camera, 0.0);
    assert!(o.skipped.is_empty(), "{:?}", o.skipped.first());
    calibrate_observations(
        &r.system,
        &o.observations,
        &o.lines,
        &[],
        "camera.csv",
        &params,
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// `(boresight, roll)` RMS of the predictions at the queries against `camera_ideal`, arcsec.
fn held_out_rms(r: &ReadBack, cal: &Calibration, truth: &[TruthFrame]) -> (f64, f64) {
    let p = predict_at_times(cal, "cal", &r.system, "system.ron", &r.streams, &r.queries)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.len(), truth.len());
    let (mut b, mut roll) = (0.0, 0.0);
    for (p, t) in p.iter().zip(truth) {
        let p = p.prediction.as_ref().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.frame_id, t.frame_id);
        let (w, x, y, z) = t.camera_ideal;
        let ideal = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let d = (p.camera.quaternion() * ideal.inverse()).scaled_axis() * ARCSEC_PER_RAD;
        b += d.x * d.x + d.y * d.y;
        roll += d.z * d.z;
    }
    let n = truth.len() as f64;
    ((b / n).sqrt(), (roll / n).sqrt())
}

fn term(cal: &Calibration, name: &str) -> (f64, f64) {
    let t = cal.file.terms.as_ref().expect("terms");
    let p = t
        .parameters
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no term {name}: {:?}", t.parameters));
    (p.value, p.sigma.unwrap_or(f64::NAN))
}

#[test]
fn the_stream_export_calibrates_to_the_truth() {
    let e = export(&scenario_text(), "recover");
    let r = read_back(&e.dir, true);
    let model = e.campaign.timed().unwrap();
    // Every camera stamp is read back at its true mid-exposure plus the latency (ns tags,
    // three time scales: 1e-9 s).
    for (i, &t) in r.camera.times.times.iter().enumerate() {
        let want = boresight_sim::timed::seconds(model.camera_stamp_ns(i as u64));
        assert!((t - want).abs() < 1e-9, "frame {i}: {t} vs {want}");
    }
    assert_eq!(
        r.streams.tracker.attitudes.len() as u64,
        model.tracker.count
    );

    let run = calibrate_run(&r, &["camera-offset", "breathing"]);
    // The residuals against orbit phase (report.md's figure): without the breathing terms
    // they hold the truth's first harmonic (mounting cos (8, -6, 4), sin (-6, -8, 2) arcsec,
    // camera axes: amplitudes 10, 10, 4.5), with them none is left. Amplitudes by least
    // squares on cos and sin of the phase, over the used frames.
    let harmonic = |k: usize, without: bool| {
        let (mut cc, mut ss, mut cs, mut cy, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for f in run.frames.iter().filter(|f| f.weight > 0.0) {
            let b = f.breathing.expect("a breathing part on every frame");
            let y = f.residual_arcsec[k] + if without { b.prediction_arcsec[k] } else { 0.0 };
            let (s, c) = b.orbit_phase_deg.to_radians().sin_cos();
            (cc, ss, cs, cy, sy) = (cc + c * c, ss + s * s, cs + c * s, cy + c * y, sy + s * y);
        }
        let det = cc * ss - cs * cs;
        let (a, b) = ((ss * cy - cs * sy) / det, (cc * sy - cs * cy) / det);
        (a, b)
    };
    for (k, truth) in [(0, (8.0, -6.0)), (1, (-6.0, -8.0)), (2, (4.0, 2.0))] {
        let (a, b) = harmonic(k, true);
        let (a_fit, b_fit) = harmonic(k, false);
        // Within 4 standard errors of a harmonic coefficient (RMS residual x sqrt(2 / n):
        // 0.15 to 0.2 arcsec across the axis, 1.4 in roll, whose camera noise is 20 arcsec)
        // and at least 0.5 arcsec; what the fit leaves is within the same bound of zero.
        let used: Vec<f64> = run
            .frames
            .iter()
            .filter(|f| f.weight > 0.0)
            .map(|f| f.residual_arcsec[k])
            .collect();
        let rms = (used.iter().map(|r| r * r).sum::<f64>() / used.len() as f64).sqrt();
        let bound = (4.0 * rms * (2.0 / used.len() as f64).sqrt()).max(0.5);
        assert!(
            (a - truth.0).abs() < bound && (b - truth.1).abs() < bound,
            "axis {k}: ({a}, {b}) vs {truth:?}, bound {bound}"
        );
        assert!(
            a_fit.abs() < bound && b_fit.abs() < bound,
            "axis {k}: ({a_fit}, {b_fit}) left, bound {bound}"
        );
        eprintln!(
            "axis {k}: harmonic without the terms ({a:.2}, {b:.2}) arcsec (truth {truth:?}), \
             with them ({a_fit:.2}, {b_fit:.2}); bound {bound:.2}"
        );
    }
    let full = run.calibration;
    let (dt_ms, dt_sigma_ms) = term(&full, "camera_time_offset");
    let (bore, roll) = held_out_rms(&r, &full, &e.truth);
    eprintln!(
        "camera offset {dt_ms:.4} +- {dt_sigma_ms:.4} ms (truth -25); held-out boresight \
         {bore:.3} arcsec, roll {roll:.3} arcsec RMS over {} instants",
        e.truth.len()
    );
    // The targets: latency within 0.2 ms, boresight 1.5 arcsec, roll 10 arcsec.
    assert!((dt_ms + 25.0).abs() < 0.2, "{dt_ms} ms");
    assert!(bore < 1.5, "{bore}");
    assert!(roll < 10.0, "{roll}");
    // The breathing of the mounting, first harmonic, camera axes: within 4 sigma and 0.5 arcsec
    // (the model's harmonics of the rotation vector and the truth's rotation after the
    // mounting differ at second order, 0.01 arcsec).
    let truth = [
        ("mounting_x_cos1", 8.0),
        ("mounting_y_cos1", -6.0),
        ("mounting_x_sin1", -6.0),
        ("mounting_y_sin1", -8.0),
    ];
    for (name, want) in truth {
        let (v, s) = term(&full, name);
        eprintln!("{name}: {v:.3} +- {s:.3} arcsec (truth {want})");
        assert!(
            (v - want).abs() < (4.0 * s).max(0.5),
            "{name}: {v} +- {s} vs {want}"
        );
    }

    // What each term is worth: without the camera offset, or without the breathing, or
    // without the velocity (no aberration correction), the held-out error grows past the
    // target.
    let no_offset = held_out_rms(&r, &calibrate(&r, &["breathing"]), &e.truth);
    let no_breathing = held_out_rms(&r, &calibrate(&r, &["camera-offset"]), &e.truth);
    let r_still = read_back(&e.dir, false);
    let no_velocity = held_out_rms(
        &r_still,
        &calibrate(&r_still, &["camera-offset", "breathing"]),
        &e.truth,
    );
    eprintln!(
        "boresight, roll RMS without the offset {no_offset:.3?}, without the breathing \
         {no_breathing:.3?}, without aberration {no_velocity:.3?} arcsec"
    );
    for (what, (b, _)) in [
        ("offset", no_offset),
        ("breathing", no_breathing),
        ("aberration", no_velocity),
    ] {
        assert!(
            b > 1.5 * bore && b > 1.5,
            "without {what}: {b} against {bore}"
        );
    }
    fs::remove_dir_all(&e.dir).unwrap();
}

/// The camera stream as centroids to identify here (`calibrate --frames`): each camera frame
/// of the export rendered from the catalogue at its true mid-exposure (the true camera
/// attitude of the campaign's own frame truth), every star at its apparent direction
/// (aberrated to the observer's velocity there), 0.1 px of noise, brightest first, with the
/// camera's stamp as `time`. Identified in the nominal chain's cone and refitted against the
/// aberrated catalogue directions, the frames calibrate to the targets, as the
/// camera's own solutions do; without the velocity (no refit, aberration off) they do not.
#[test]
fn frames_identified_here_calibrate_to_the_truth() {
    use boresight_detector::CameraModel;
    use boresight_detector::frames_file::{FrameEntry, FrameTime, FramesFile};
    use boresight_frames::aberration::aberrate;
    use boresight_frames::{Icrs, UnitVector};
    use boresight_telemetry::identify::{IdentifyParams, identify_frames};
    use boresight_telemetry::streams::frame_times;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    let e = export(&scenario_text(), "frames");
    let r = read_back(&e.dir, true);
    let scenario = e.campaign.scenario();
    let spec = &scenario.camera;
    let (fov_deg, width, height) = (
        spec.fov_deg.get(),
        spec.width_px.get() as u32,
        spec.height_px.get() as u32,
    );
    let camera_model = CameraModel::pinhole(width, height, fov_deg).unwrap();
    let catalog = boresight_catalog::Catalog::bundled().unwrap();
    let epoch_year = 2026.16;
    let stars = boresight_starid::reference_stars(&catalog, epoch_year, 6.5);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, 0.1).unwrap();
    let mut truths = Vec::new();
    let mut frames = Vec::new();
    for (i, &stamp) in r.camera.times.times.iter().enumerate() {
        let k = i as u64;
        let truth = e
            .campaign
            .frame_truth(k, &mut boresight_sim::truth::frame_rng(scenario.seed, k));
        let beta = r
            .streams
            .sample(&r.system, truth.time_s)
            .unwrap()
            .beta
            .unwrap();
        let mut seen: Vec<([f64; 2], f64)> = stars
            .iter()
            .filter_map(|s| {
                let apparent = aberrate(s.direction.as_vector(), &beta);
                let v = truth
                    .camera_true
                    .apply(&UnitVector::<Icrs>::from_unit_unchecked(apparent));
                let p = camera_model.project(&v)?;
                let inside = (0.0..f64::from(width)).contains(&p[0])
                    && (0.0..f64::from(height)).contains(&p[1]);
                inside.then(|| {
                    let n = [noise.sample(&mut rng), noise.sample(&mut rng)];
                    ([p[0] + n[0], p[1] + n[1]], s.v_mag)
                })
            })
            .collect();
        seen.sort_by(|a, b| a.1.total_cmp(&b.1));
        frames.push(FrameEntry {
            id: r.camera.frame_ids[i],
            centroids: seen.iter().map(|s| s.0).collect(),
            flux: Some(seen.iter().map(|s| 10f64.powf(-0.4 * s.1)).collect()),
            prior_q: None,
            truth: None,
            time: Some(FrameTime::Seconds(stamp)),
            exposure_s: Some(r.camera.exposure_s[i]),
        });
        truths.push((truth.camera_true, seen.len()));
    }
    let file = FramesFile {
        fov_deg,
        width_px: width,
        height_px: height,
        epoch_year: Some(epoch_year),
        frames,
    };
    // The same file through its JSON text, as the command line reads it.
    let file = FramesFile::from_json_str(&file.to_json_string(), "frames.json").unwrap();
    let identify = |r: &ReadBack| {
        let mut timeline = Timeline::at(r.system.streams.epoch.unwrap());
        let mut camera = frame_times(&file, "frames.json", &r.system, &mut timeline).unwrap();
        // The stamps read back bit for bit.
        assert_eq!(camera.times.times, r.camera.times.times);
        let id = identify_frames(
            &mut camera,
            &file,
            "frames.json",
            &r.system,
            &r.streams,
            &catalog,
            &IdentifyParams::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        (camera, id)
    };
    let (camera, id) = identify(&r);
    // Every frame of 4 or more stars is identified (3-star frames when their geometry allows),
    // each refitted against the aberrated catalogue directions, and every solution is the true
    // attitude within 5 of its sigmas on each camera axis (the identification's covariance;
    // 0.1 px is 1.8 arcsec a star, a roll from 3 close stars is known to 100 arcsec or so).
    let four = truths.iter().filter(|t| t.1 >= 4).count();
    let solved_four = camera
        .solutions
        .iter()
        .zip(&truths)
        .filter(|(s, t)| s.is_some() && t.1 >= 4)
        .count();
    eprintln!(
        "{} of {} frames identified ({solved_four} of the {four} with 4 or more stars), {} \
         refitted for aberration",
        id.solved, id.frames, id.aberration_refits
    );
    assert_eq!(solved_four, four);
    assert_eq!(id.aberration_refits, id.solved);
    // The noise pooled over the frames (the default) is the 0.1 px put in, within 10 % (a
    // standard error of a few per cent over the hundreds of frames of 4 or more stars).
    let pooled = id.noise.pooled.expect("the frames pool their noise");
    assert!((pooled.estimate - 1.0).abs() < 0.1, "{pooled:?}");
    assert!(pooled.frames >= four / 2, "{pooled:?}");
    assert!(id.refused.is_empty() && id.no_sample == 0, "{id:?}");
    let mut across = 0.0;
    for (s, (truth, _)) in camera.solutions.iter().zip(&truths) {
        let Some((q, cov)) = s else { continue };
        let cov = cov.expect("the identification's covariance");
        // The error rotation in camera axes (x, y across the boresight, z roll).
        let d = (q * truth.quaternion().inverse()).scaled_axis();
        for k in 0..3 {
            let sigma = cov[(k, k)].sqrt();
            assert!(
                d[k].abs() < 5.0 * sigma,
                "axis {k}: {} arcsec, sigma {} arcsec",
                d[k] * ARCSEC_PER_RAD,
                sigma * ARCSEC_PER_RAD
            );
        }
        across += (d.x * d.x + d.y * d.y) * ARCSEC_PER_RAD * ARCSEC_PER_RAD;
    }
    let across = (across / id.solved as f64).sqrt();
    eprintln!("identified attitudes against the truth: {across:.3} arcsec RMS across the axis");

    let with_frames = ReadBack {
        system: r.system,
        camera,
        streams: r.streams.clone(),
        queries: r.queries.clone(),
    };
    let run = calibrate_run(&with_frames, &["camera-offset", "breathing"]);
    let (dt_ms, dt_sigma_ms) = term(&run.calibration, "camera_time_offset");
    let (bore, roll) = held_out_rms(&with_frames, &run.calibration, &e.truth);
    eprintln!(
        "from the frames: camera offset {dt_ms:.4} +- {dt_sigma_ms:.4} ms (truth -25); \
         held-out boresight {bore:.3} arcsec, roll {roll:.3} arcsec RMS"
    );
    assert!((dt_ms + 25.0).abs() < 0.2, "{dt_ms} ms");
    assert!(bore < 1.5, "{bore}");
    assert!(roll < 10.0, "{roll}");

    // Without the velocity stream: no refit, aberration off, and the held-out error is past
    // the target (the frames' attitudes are apparent, off by up to 25 arcsec).
    let still = read_back(&e.dir, false);
    let (camera, id) = identify(&still);
    assert_eq!(id.aberration_refits, 0);
    let without = ReadBack { camera, ..still };
    let (bore_off, _) = held_out_rms(
        &without,
        &calibrate(&without, &["camera-offset", "breathing"]),
        &e.truth,
    );
    eprintln!("without the velocity: held-out boresight {bore_off:.3} arcsec RMS");
    assert!(
        bore_off > 1.5 * bore && bore_off > 1.5,
        "{bore_off} against {bore}"
    );
    fs::remove_dir_all(&e.dir).unwrap();
}
