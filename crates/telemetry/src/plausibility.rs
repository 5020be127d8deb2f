//! Is a fit believable? A calibration whose residuals are far larger than the telemetry's
//! sigmas, that rejected many frames, or that used few, is most often the fit of a telemetry file
//! written in other conventions than `docs/conventions.md`: encoder angles in radians, quaternions
//! scalar-last, the camera quaternion conjugated (camera to ICRS), an encoder's sign flipped.
//! [`assess`] names what is implausible (thresholds in [`Gate`]); [`diagnose`] refits with
//! each of those mistakes undone and names the ones under which the fit becomes plausible.
//!
//! The thresholds are wide: a correct file of a working system passes them by orders of
//! magnitude (the simulated campaigns: variance factor about 1, no rejected frame, residual RMS
//! a few arcsec), a file in the wrong convention fails them by orders of magnitude (issue 15's
//! cases: variance factors of 10^4 and more, 2 of 804 frames used, RMS 192,714 arcsec).

use boresight_frames::DEG_PER_RAD;
use nalgebra::{Quaternion, UnitQuaternion};

use crate::calibrate::{CalibrateParams, calibrate};
use crate::calibration::CalibrationFile;
use crate::system::System;
use crate::telemetry::{Telemetry, TelemetryRow};

/// The bounds of a plausible fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    /// Largest variance factor `sum(w d^2) / dof` (residuals 5 times the stated sigmas).
    pub max_variance_factor: f64,
    /// Largest share of the frames with a camera solution rejected.
    pub max_rejected_fraction: f64,
    /// Largest boresight residual RMS, arcsec (0.1 degree).
    pub max_boresight_rms_arcsec: f64,
    /// Fewest frames used.
    pub min_used: usize,
    /// Largest parameter magnitude, arcsec (10 degrees: a misalignment, not a mistake; a
    /// negated encoder angle fits the full chain with a mounting near 180 degrees).
    pub max_parameter_arcsec: f64,
}

impl Default for Gate {
    fn default() -> Self {
        Self {
            max_variance_factor: 25.0,
            max_rejected_fraction: 0.2,
            max_boresight_rms_arcsec: 360.0,
            min_used: 10,
            max_parameter_arcsec: 36_000.0,
        }
    }
}

/// What is implausible about the fit in `file`, one sentence each (empty: plausible).
pub fn assess(file: &CalibrationFile, gate: &Gate) -> Vec<String> {
    let mut out = Vec::new();
    let r = &file.residuals;
    if let Some(v) = r.variance_factor
        && (v.is_nan() || v > gate.max_variance_factor)
    {
        out.push(format!(
            "variance factor {v:.3e}: the residuals are {:.0} times the telemetry's sigmas \
             (plausible: at most {})",
            v.max(0.0).sqrt(),
            gate.max_variance_factor
        ));
    }
    let with_camera = file.frames.with_camera.max(1);
    let rejected = file.frames.rejected_count() as f64 / with_camera as f64;
    if rejected > gate.max_rejected_fraction {
        out.push(format!(
            "{} of {} frames rejected ({:.0} %; plausible: at most {:.0} %)",
            file.frames.rejected_count(),
            file.frames.with_camera,
            100.0 * rejected,
            100.0 * gate.max_rejected_fraction
        ));
    }
    if file.frames.used < gate.min_used {
        out.push(format!(
            "{} frames used (plausible: at least {})",
            file.frames.used, gate.min_used
        ));
    }
    if let Some(p) = file
        .parameters
        .iter()
        .find(|p| p.value_arcsec.is_nan() || p.value_arcsec.abs() > gate.max_parameter_arcsec)
    {
        out.push(format!(
            "parameter {} = {:.0} arcsec (plausible: within +-{})",
            p.name, p.value_arcsec, gate.max_parameter_arcsec
        ));
    }
    let rms = r.boresight_rms_arcsec;
    if rms.is_nan() || rms > gate.max_boresight_rms_arcsec {
        out.push(format!(
            "boresight residual RMS {:.1} arcsec (plausible: at most {})",
            r.boresight_rms_arcsec, gate.max_boresight_rms_arcsec
        ));
    }
    out
}

/// A convention mistake that [`diagnose`] tries undoing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mistake {
    /// `outer_deg` and `inner_deg` written in radians.
    Radians,
    /// Quaternions written scalar-last `(x, y, z, w)` in the `*_qw..*_qz` columns.
    ScalarLast,
    /// The camera quaternion conjugated (camera to ICRS instead of ICRS to camera).
    CameraConjugated,
    /// The tracker quaternion conjugated (tracker to ICRS).
    TrackerConjugated,
    /// The inner encoder angle's sign flipped.
    InnerSign,
    /// The outer encoder angle's sign flipped.
    OuterSign,
}

impl Mistake {
    /// Every mistake tried, in order.
    pub const ALL: [Self; 6] = [
        Self::Radians,
        Self::ScalarLast,
        Self::CameraConjugated,
        Self::TrackerConjugated,
        Self::InnerSign,
        Self::OuterSign,
    ];

    /// What the mistake is, for a diagnosis.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Radians => "outer_deg and inner_deg are in radians, not degrees",
            Self::ScalarLast => {
                "the quaternions are scalar-last (x, y, z, w), not scalar-first (w, x, y, z)"
            }
            Self::CameraConjugated => {
                "the camera quaternion is camera-to-ICRS (conjugated), not ICRS-to-camera"
            }
            Self::TrackerConjugated => {
                "the tracker quaternion is tracker-to-ICRS (conjugated), not ICRS-to-tracker"
            }
            Self::InnerSign => "the inner encoder angle has the opposite sign",
            Self::OuterSign => "the outer encoder angle has the opposite sign",
        }
    }

    /// `row` with the mistake undone.
    fn undo(self, row: &TelemetryRow) -> TelemetryRow {
        let mut r = *row;
        let scalar_last = |q: &UnitQuaternion<f64>| {
            // Columns (w, x, y, z) held (x, y, z, w).
            let c = q.quaternion().coords; // nalgebra stores (i, j, k, w)
            let (qw, qx, qy, qz) = (c[3], c[0], c[1], c[2]);
            UnitQuaternion::new_normalize(Quaternion::new(qz, qw, qx, qy))
        };
        match self {
            Self::Radians => {
                r.outer_deg *= DEG_PER_RAD;
                r.inner_deg *= DEG_PER_RAD;
            }
            Self::ScalarLast => {
                r.tracker = boresight_frames::Rotation::from_quaternion_unchecked(scalar_last(
                    r.tracker.quaternion(),
                ));
                r.camera = r.camera.map(|c| {
                    boresight_frames::Rotation::from_quaternion_unchecked(scalar_last(
                        c.quaternion(),
                    ))
                });
            }
            Self::CameraConjugated => {
                r.camera = r.camera.map(|c| {
                    boresight_frames::Rotation::from_quaternion_unchecked(c.quaternion().inverse())
                });
            }
            Self::TrackerConjugated => {
                r.tracker = boresight_frames::Rotation::from_quaternion_unchecked(
                    r.tracker.quaternion().inverse(),
                );
            }
            Self::InnerSign => r.inner_deg = -r.inner_deg,
            Self::OuterSign => r.outer_deg = -r.outer_deg,
        }
        r
    }
}

/// The most rows refitted per hypothesis (evenly spaced through the file), so that a diagnosis
/// costs a bounded time whatever the file's size.
const DIAGNOSIS_ROWS: usize = 2000;

/// The mistakes under which the fit of `telemetry` becomes plausible (each refitted on at most
/// 2,000 rows spread through the file, with the encoder ranges of the system widened so that
/// converted angles are accepted).
pub fn diagnose(
    system: &System,
    telemetry: &Telemetry,
    source_name: &str,
    params: &CalibrateParams,
    gate: &Gate,
) -> Vec<Mistake> {
    let n = telemetry.rows.len();
    let step = n.div_ceil(DIAGNOSIS_ROWS).max(1);
    let sample: Vec<&TelemetryRow> = telemetry.rows.iter().step_by(step).collect();
    let wide = System {
        outer_range_deg: (f64::NEG_INFINITY, f64::INFINITY),
        inner_range_deg: (f64::NEG_INFINITY, f64::INFINITY),
        ..*system
    };
    Mistake::ALL
        .into_iter()
        .filter(|m| {
            let fixed = Telemetry {
                rows: sample.iter().map(|r| m.undo(r)).collect(),
                skipped: Vec::new(),
                has_sigmas: telemetry.has_sigmas,
            };
            calibrate(&wide, &fixed, source_name, params)
                .is_ok_and(|run| assess(&run.calibration.file, gate).is_empty())
        })
        .collect()
}
