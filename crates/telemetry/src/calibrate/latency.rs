//! Calibrating from sensor streams: the frames made at the camera instants, the default terms,
//! and the latency loop.
//!
//! The fit's time offsets are first order in the offset (`boresight_calib::terms`): the rates
//! at the sampled instant carry the model to the true one. [`calibrate_streams`] therefore
//! re-samples the streams at the offsets found (camera frames at `stamp + dt_c`, the tracker at
//! that instant minus `dt_t`) and fits again, until both corrections are below
//! [`LatencyLoop::tolerance_s`] or [`LatencyLoop::max_fits`] fits were made; each fit's sampled
//! offsets and corrections are in the calibration file (`streams.offsets`). The linearisation
//! is then only about the last correction, under the tolerance: a 250 ms latency at 1 deg/s is
//! recovered as exactly as a small one (`crate::streams` tests).

use boresight_calib::ModelTerms;

use super::{CalibrateError, CalibrateParams, CalibrationRun, calibrate_observations};
use crate::calibration::{
    AberrationFound, Calibration, FrameNote, ModelKind, OffsetLoop, OffsetStep, SkipCounts,
    StreamsFound,
};
use crate::streams::{AberrationApplied, CameraStream, StreamObservations, Streams, TimeOffsets};
use crate::system::System;
use crate::telemetry::BadRow;

/// The latency loop's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyLoop {
    /// The loop stops when both offsets' corrections are below this, seconds (default 1 us).
    pub tolerance_s: f64,
    /// At most this many fits (default 8).
    pub max_fits: usize,
}

impl Default for LatencyLoop {
    fn default() -> Self {
        Self {
            tolerance_s: 1e-6,
            max_fits: 8,
        }
    }
}

/// How a stream calibration chooses its terms and runs its latency loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StreamFit {
    /// With the full model, replace the parameters' terms by [`default_stream_terms`] (what
    /// `calibrate` does without `--terms`).
    pub default_terms: bool,
    /// The latency loop.
    pub latency: LatencyLoop,
}

/// The RMS rate (tracker body rate and both encoder rates together, rad/s) above which the
/// frames are said to move, so that the camera's time offset is on by default: 1e-4 rad/s
/// (0.0057 deg/s, at which 1 ms of offset is 0.02 arcsec).
pub const MOTION_RAD_S: f64 = 1e-4;

/// A stream calibration and the frames it was made of (at the final offsets).
#[derive(Debug, Clone, PartialEq)]
pub struct StreamRun {
    /// The calibration; its file has the `streams` section.
    pub run: CalibrationRun,
    /// The observations of the last fit.
    pub observations: StreamObservations,
}

/// The shortest span of frames, in orbits, over which the streams' default terms include the
/// first harmonic of breathing. Measured on `beyond-time` exports (10 arcsec of breathing,
/// docs/calibration.md): held-out boresight RMS with / without the breathing terms 0.44 / 10.0
/// arcsec at 0.9996 of an orbit, 0.64 / 7.6 at 0.5, 1.0 / 4.3 at 0.25, but 5.8 / 2.5 at 0.11,
/// where the 14 harmonic parameters are no longer separable from the constant chain.
pub const BREATHING_MIN_ORBITS: f64 = 0.25;

/// The terms of the full model for stream input when `--terms` is not given, and why each
/// is on or off: the camera's time offset when the frames move (RMS rate above
/// [`MOTION_RAD_S`]), the first harmonic of breathing when the system file has
/// `orbit_period_s` and the frames span at least [`BREATHING_MIN_ORBITS`] of a period; not
/// the tracker's offset (it needs the tracker to turn otherwise than the gimbal: ask for it).
pub fn default_stream_terms(
    system: &System,
    obs: &StreamObservations,
) -> Result<(ModelTerms, Vec<String>), String> {
    let with_camera: Vec<_> = obs
        .observations
        .iter()
        .filter(|o| o.camera.is_some())
        .collect();
    let n = with_camera.len().max(1) as f64;
    let rms = (with_camera
        .iter()
        .filter_map(|o| o.motion)
        .map(|m| m.tracker_rate.norm_squared() + m.outer_rate.powi(2) + m.inner_rate.powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let mut names = Vec::new();
    let mut why = Vec::new();
    let deg = rms.to_degrees();
    if rms > MOTION_RAD_S {
        names.push("camera-offset".to_owned());
        why.push(format!(
            "camera-offset on: the frames move (RMS rate {deg:.4} deg/s, above {:.4})",
            MOTION_RAD_S.to_degrees()
        ));
    } else {
        why.push(format!(
            "camera-offset off: the frames hardly move (RMS rate {deg:.2e} deg/s, at most {:.4}), \
             so the latency is not observable",
            MOTION_RAD_S.to_degrees()
        ));
    }
    let span = match (with_camera.first(), with_camera.last()) {
        (Some(a), Some(b)) => b.time_s - a.time_s,
        _ => 0.0,
    };
    match system.streams.orbit_period_s {
        Some(period) if span >= BREATHING_MIN_ORBITS * period => {
            names.push("breathing".to_owned());
            why.push(format!(
                "breathing on (first harmonic): the frames span {span:.0} s, {:.2} of an orbit \
                 of {period} s (at least {BREATHING_MIN_ORBITS})",
                span / period
            ));
        }
        Some(period) => why.push(format!(
            "breathing off: the frames span {span:.0} s, {:.2} of an orbit of {period} s (less \
             than {BREATHING_MIN_ORBITS}); give --terms ...,breathing to fit it anyway",
            span / period
        )),
        None => why.push("breathing off: no `orbit_period_s` in the system file".to_owned()),
    }
    why.push(
        "tracker-offset off: give --terms tracker-offset when the tracker turns otherwise than \
         the gimbal"
            .to_owned(),
    );
    let terms = super::model_terms(&names, system)?;
    Ok((terms, why))
}

/// Calibrates from the streams: the frames at the camera's instants, the terms of `params`
/// (or, with `fit.default_terms` and the full model, [`default_stream_terms`]), and the
/// latency loop when the model has a time offset. `skipped` are the rows the readers skipped.
pub fn calibrate_streams(
    system: &System,
    streams: &Streams,
    camera: &CameraStream,
    skipped: &[BadRow],
    source_name: &str,
    params: &CalibrateParams,
    fit: &StreamFit,
) -> Result<StreamRun, CalibrateError> {
    let latency = &fit.latency;
    let mut params = *params;
    let mut offsets = TimeOffsets::default();
    let mut o = streams.observations_at(system, camera, &offsets);
    let mut chosen = Vec::new();
    if fit.default_terms && params.model == ModelKind::Full {
        let (terms, why) = default_stream_terms(system, &o).map_err(|message| CalibrateError {
            source_name: source_name.to_owned(),
            model: params.model.cli_name(),
            message,
        })?;
        params.full.terms = terms;
        chosen = why;
    }
    let terms = params.full.terms;
    let iterate = params.model == ModelKind::Full && terms.needs_motion();
    let mut steps = Vec::new();
    let (mut run, converged) = loop {
        let run = calibrate_observations(
            system,
            &o.observations,
            &o.lines,
            skipped,
            source_name,
            &params,
        )?;
        let values = run.calibration.model.values;
        let (dc, dt) = (values.camera_time_offset_s, values.tracker_time_offset_s);
        steps.push(OffsetStep {
            camera_sampled_ms: offsets.camera_s * 1e3,
            tracker_sampled_ms: offsets.tracker_s * 1e3,
            camera_correction_ms: dc * 1e3,
            tracker_correction_ms: dt * 1e3,
        });
        let settled = dc.abs() < latency.tolerance_s && dt.abs() < latency.tolerance_s;
        // An offset the data do not determine is not iterated on.
        let determined = offset_sigmas(&run).iter().all(|s| s.is_some());
        if !iterate || settled || !determined || steps.len() >= latency.max_fits {
            break (run, iterate && settled);
        }
        offsets.camera_s += dc;
        offsets.tracker_s += dt;
        if let Err((reach, w)) = streams.check_offsets(&offsets) {
            return Err(CalibrateError {
                source_name: source_name.to_owned(),
                model: params.model.cli_name(),
                message: format!(
                    "the latency loop reached a time offset of {:.1} ms (camera {:.3} ms, \
                     tracker {:.3} ms), beyond the {w} s around each camera frame that the \
                     streams were read for; if the latency is real, raise max_time_offset_s in \
                     the system file",
                    reach * 1e3,
                    offsets.camera_s * 1e3,
                    offsets.tracker_s * 1e3
                ),
            });
        }
        o = streams.observations_at(system, camera, &offsets);
    };
    let mut file = run.calibration.file.clone();
    if let Some(t) = &mut file.terms {
        for p in &mut t.parameters {
            match p.name.as_str() {
                "camera_time_offset" => p.value += offsets.camera_s * 1e3,
                "tracker_time_offset" => p.value += offsets.tracker_s * 1e3,
                _ => {}
            }
        }
    }
    file.streams = Some(StreamsFound {
        camera_frames: camera.times.times.len(),
        skipped_frames: o
            .skipped
            .iter()
            .map(|s| FrameNote {
                frame_id: s.frame_id,
                line: s.line,
                reason: s.reason.to_string(),
            })
            .collect(),
        skip_counts: SkipCounts::from_pairs(o.skip_counts()),
        aberration: match o.aberration {
            AberrationApplied::Off => AberrationFound::NoVelocity,
            AberrationApplied::On {
                tracker_corrected,
                camera_corrected,
            } => AberrationFound::Applied {
                tracker_corrected,
                camera_corrected,
            },
        },
        default_terms: chosen,
        offsets: OffsetLoop {
            tolerance_ms: latency.tolerance_s * 1e3,
            converged,
            steps,
        },
    });
    run.calibration = Calibration::new(file, source_name, "").map_err(|e| CalibrateError {
        source_name: source_name.to_owned(),
        model: params.model.cli_name(),
        message: format!("the estimate is not a valid calibration: {}", e.message),
    })?;
    Ok(StreamRun {
        run,
        observations: o,
    })
}

/// The sigmas of the time offsets the model has (`Some` when determined).
fn offset_sigmas(run: &CalibrationRun) -> Vec<Option<f64>> {
    run.calibration
        .file
        .terms
        .iter()
        .flat_map(|t| &t.parameters)
        .filter(|p| p.name == "camera_time_offset" || p.name == "tracker_time_offset")
        .map(|p| p.sigma)
        .collect()
}
