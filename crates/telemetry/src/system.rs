//! The system file (RON): the known mounts and the defaults a telemetry file leans on.
//!
//! ```text
//! (
//!     tracker_to_body: (w, x, y, z),
//!     body_to_gimbal_base: (w, x, y, z),
//!     // optional, with these defaults:
//!     outer_range_deg: (-180.0, 180.0),
//!     inner_range_deg: (-180.0, 180.0),
//!     tracker_sigma_arcsec: (5.0, 5.0, 40.0),
//!     camera_sigma_arcsec: (2.0, 2.0, 30.0),
//!     // optional, for the sensor streams (`crate::streams`), with these defaults:
//!     epoch: None,                          // Some("2026-03-01T00:00:00 UTC")
//!     tracker_aberration: Corrected,        // or Uncorrected
//!     camera_aberration: Corrected,
//!     tracker_boresight: (0.0, 0.0, 1.0),   // the sensor's boresight axis, its own components
//!     camera_boresight: (0.0, 0.0, 1.0),
//!     stream_gap_factor: 3.0,               // longest interpolated gap / median interval
//!     max_time_offset_s: 0.2,               // largest camera + tracker time offset sampled
//!     velocity_reference: Barycentric,      // or Geocentric: Earth's velocity is added
//!     orbit_period_s: None,                 // Some(5400.0): for harmonic terms in orbit phase
//!     orbit_phase_epoch: None,              // Some("2026-03-01T00:10:00 UTC"): phase 0
//! )
//! ```
//!
//! Quaternions are scalar first, `v_to = R(q) v_from`, norm within 1e-6 of 1. The encoder
//! ranges bound the angles a telemetry row may carry. The sigmas (1 sigma per axis, roll last)
//! weight the frames of a telemetry file that has no sigma columns.
//!
//! `epoch` (a time tag, `crate::time`) is the zero of the streams' plain-number times and of
//! every internal time; without it the first time tag read is. `*_aberration` says whether a
//! sensor's attitude output already removes stellar aberration (`Corrected`: its attitude is
//! geometric) or not (`Uncorrected`: corrected here from the velocity stream, about the
//! sensor's `*_boresight`, `boresight_frames::aberration`). `stream_gap_factor` (1.5 to 100)
//! times a stream's median sampling interval is the longest gap interpolated over.
//! `max_time_offset_s` (0.001 to 60 s) bounds the camera's and the tracker's time offsets
//! together: the tracker, encoder and velocity streams are kept in memory only within that
//! much of a camera (or query) instant (`crate::streams::Keep`), and a latency estimate that
//! goes beyond it ends the calibration with an error naming the field.
//! `orbit_period_s` (60 s to 1e8 s) and `orbit_phase_epoch` (phase 0; default the epoch) give
//! the orbit phase of harmonic terms.

use serde::{Deserialize, Serialize};

use boresight_frames::gimbal::Mounts;
use boresight_frames::{Body, FrameError, GimbalBase, Rotation, StarTracker};
use hifitime::Epoch;
use nalgebra::Vector3;

use crate::time::{elapsed_s, parse_time_tag};

/// Why a system file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}:{line}:{column}: {message}")]
pub struct SystemError {
    /// The file.
    pub source_name: String,
    /// 1-based line (0 when the problem is not at one place in the text).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was wrong and what was expected.
    pub message: String,
}

/// The system file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    /// `C1`: star tracker to body, `(w, x, y, z)`.
    pub tracker_to_body: (f64, f64, f64, f64),
    /// `C2`: body to gimbal base, `(w, x, y, z)`.
    pub body_to_gimbal_base: (f64, f64, f64, f64),
    /// Valid outer encoder angles `(min, max)`, degrees.
    #[serde(default = "default_range")]
    pub outer_range_deg: (f64, f64),
    /// Valid inner encoder angles `(min, max)`, degrees.
    #[serde(default = "default_range")]
    pub inner_range_deg: (f64, f64),
    /// Tracker 1-sigma `(x, y, roll)`, arcsec, for rows without sigma columns.
    #[serde(default = "default_tracker_sigma")]
    pub tracker_sigma_arcsec: (f64, f64, f64),
    /// Camera 1-sigma `(x, y, roll)`, arcsec, for rows without sigma columns.
    #[serde(default = "default_camera_sigma")]
    pub camera_sigma_arcsec: (f64, f64, f64),
    /// The zero of internal times and of plain-number stream times (a time tag).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epoch: Option<String>,
    /// Whether the tracker's attitudes already remove stellar aberration.
    #[serde(default)]
    pub tracker_aberration: AberrationOutput,
    /// Whether the camera's attitudes already remove stellar aberration.
    #[serde(default)]
    pub camera_aberration: AberrationOutput,
    /// The tracker's boresight axis, tracker components.
    #[serde(default = "default_boresight")]
    pub tracker_boresight: (f64, f64, f64),
    /// The camera's boresight axis, camera components.
    #[serde(default = "default_boresight")]
    pub camera_boresight: (f64, f64, f64),
    /// Longest interpolated gap of a stream, in its median sampling intervals.
    #[serde(default = "default_gap_factor")]
    pub stream_gap_factor: f64,
    /// The largest camera plus tracker time offset the streams are sampled at, seconds.
    #[serde(default = "default_max_time_offset")]
    pub max_time_offset_s: f64,
    /// What the velocity stream is relative to.
    #[serde(default)]
    pub velocity_reference: VelocityReference,
    /// The orbit period, seconds, for terms harmonic in orbit phase.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orbit_period_s: Option<f64>,
    /// The instant of orbit phase 0 (a time tag); default the epoch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orbit_phase_epoch: Option<String>,
}

/// Whether a sensor's attitude output removes stellar aberration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum AberrationOutput {
    /// The attitude is geometric (aberration removed by the sensor), used as it is.
    #[default]
    Corrected,
    /// The attitude is apparent; corrected here when a velocity stream is given.
    Uncorrected,
}

/// What a velocity stream's velocities are relative to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum VelocityReference {
    /// The solar-system barycentre: used as given.
    #[default]
    Barycentric,
    /// The Earth's centre: Earth's barycentric velocity at each row's time is added
    /// (`crate::ephemeris`).
    Geocentric,
}

/// The system file's settings for the sensor streams, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamSettings {
    /// The epoch of internal times, when the file gives one.
    pub epoch: Option<Epoch>,
    /// Tracker output.
    pub tracker_aberration: AberrationOutput,
    /// Camera output.
    pub camera_aberration: AberrationOutput,
    /// The tracker's boresight, tracker components, unit.
    pub tracker_boresight: Vector3<f64>,
    /// The camera's boresight, camera components, unit.
    pub camera_boresight: Vector3<f64>,
    /// Longest interpolated gap / median interval.
    pub gap_factor: f64,
    /// The largest camera plus tracker time offset sampled, seconds: the streams are kept
    /// within this much of the camera (or query) instants.
    pub max_time_offset_s: f64,
    /// What the velocity stream is relative to.
    pub velocity_reference: VelocityReference,
    /// Orbit period, seconds.
    pub orbit_period_s: Option<f64>,
    /// Phase 0 of the orbit (default: the epoch).
    pub orbit_phase_epoch: Option<Epoch>,
}

impl Default for StreamSettings {
    fn default() -> Self {
        Self {
            epoch: None,
            tracker_aberration: AberrationOutput::Corrected,
            camera_aberration: AberrationOutput::Corrected,
            tracker_boresight: Vector3::z(),
            camera_boresight: Vector3::z(),
            gap_factor: DEFAULT_GAP_FACTOR,
            max_time_offset_s: DEFAULT_MAX_TIME_OFFSET_S,
            velocity_reference: VelocityReference::Barycentric,
            orbit_period_s: None,
            orbit_phase_epoch: None,
        }
    }
}

impl StreamSettings {
    /// The orbit phase (radians in `[0, 2 pi)`) at `t`, when the file gives a period; the
    /// phase reference defaults to `epoch` (the timeline's).
    pub fn orbit_phase(&self, t: Epoch, epoch: Epoch) -> Option<f64> {
        let period = self.orbit_period_s?;
        let zero = self.orbit_phase_epoch.unwrap_or(epoch);
        Some((elapsed_s(zero, t) / period).rem_euclid(1.0) * std::f64::consts::TAU)
    }
}

/// The default of `stream_gap_factor`.
pub const DEFAULT_GAP_FACTOR: f64 = 3.0;
/// The accepted range of `stream_gap_factor`.
pub const GAP_FACTOR_RANGE: (f64, f64) = (1.5, 100.0);
/// The default of `max_time_offset_s`: camera latencies are milliseconds to tens of
/// milliseconds; 0.2 s leaves a wide margin and holds a stream's rows for 0.4 s around each
/// camera frame (a larger latency ends the calibration with an error naming the setting).
pub const DEFAULT_MAX_TIME_OFFSET_S: f64 = 0.2;
/// The accepted range of `max_time_offset_s`.
pub const MAX_TIME_OFFSET_RANGE_S: (f64, f64) = (1e-3, 60.0);
/// The accepted range of `orbit_period_s`.
pub const ORBIT_PERIOD_RANGE_S: (f64, f64) = (60.0, 1e8);

fn default_boresight() -> (f64, f64, f64) {
    (0.0, 0.0, 1.0)
}
fn default_gap_factor() -> f64 {
    DEFAULT_GAP_FACTOR
}
fn default_max_time_offset() -> f64 {
    DEFAULT_MAX_TIME_OFFSET_S
}

fn default_range() -> (f64, f64) {
    (-180.0, 180.0)
}
fn default_tracker_sigma() -> (f64, f64, f64) {
    (5.0, 5.0, 40.0)
}
fn default_camera_sigma() -> (f64, f64, f64) {
    (2.0, 2.0, 30.0)
}

/// The system, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct System {
    /// The known mounts.
    pub mounts: Mounts,
    /// Valid outer angles, degrees.
    pub outer_range_deg: (f64, f64),
    /// Valid inner angles, degrees.
    pub inner_range_deg: (f64, f64),
    /// Default tracker sigmas, arcsec.
    pub tracker_sigma_arcsec: [f64; 3],
    /// Default camera sigmas, arcsec.
    pub camera_sigma_arcsec: [f64; 3],
    /// The settings of the sensor streams (epoch, aberration, gaps, orbit).
    pub streams: StreamSettings,
}

fn wxyz(q: (f64, f64, f64, f64)) -> [f64; 4] {
    [q.0, q.1, q.2, q.3]
}

impl System {
    /// Parses and checks a system file.
    pub fn parse(text: &str, source_name: &str) -> Result<Self, SystemError> {
        let file: SystemFile = ron::Options::default()
            .from_str(text)
            .map_err(|e| SystemError {
                source_name: source_name.to_owned(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })?;
        let fail = |field: &str, message: String| SystemError {
            source_name: source_name.to_owned(),
            line: line_of(text, field),
            column: 1,
            message: format!("{field}: {message}"),
        };
        let quaternion = |field: &str, e: FrameError| fail(field, e.to_string());
        let tracker_to_body = Rotation::<StarTracker, Body>::from_wxyz(wxyz(file.tracker_to_body))
            .map_err(|e| quaternion("tracker_to_body", e))?;
        let body_to_gimbal_base =
            Rotation::<Body, GimbalBase>::from_wxyz(wxyz(file.body_to_gimbal_base))
                .map_err(|e| quaternion("body_to_gimbal_base", e))?;
        for (field, (min, max)) in [
            ("outer_range_deg", file.outer_range_deg),
            ("inner_range_deg", file.inner_range_deg),
        ] {
            // Encoder angles: a range within one turn either way, at most one turn wide.
            if !(min.is_finite()
                && max.is_finite()
                && min < max
                && min >= -360.0
                && max <= 360.0
                && max - min <= 360.0)
            {
                return Err(fail(
                    field,
                    format!(
                        "expected (min, max) degrees with -360 <= min < max <= 360 and max - min \
                         <= 360, found ({min}, {max})"
                    ),
                ));
            }
        }
        let sigmas = |field: &str, (x, y, z): (f64, f64, f64)| {
            if [x, y, z].iter().all(|v| v.is_finite() && *v > 0.0) {
                Ok([x, y, z])
            } else {
                Err(fail(
                    field,
                    format!("expected three finite sigmas > 0 arcsec, found ({x}, {y}, {z})"),
                ))
            }
        };
        let streams = stream_settings(&file, &fail)?;
        Ok(Self {
            streams,
            mounts: Mounts {
                tracker_to_body,
                body_to_gimbal_base,
            },
            outer_range_deg: file.outer_range_deg,
            inner_range_deg: file.inner_range_deg,
            tracker_sigma_arcsec: sigmas("tracker_sigma_arcsec", file.tracker_sigma_arcsec)?,
            camera_sigma_arcsec: sigmas("camera_sigma_arcsec", file.camera_sigma_arcsec)?,
        })
    }

    /// The system as a system file's text (all fields written).
    pub fn to_ron(&self) -> String {
        let q = |r: [f64; 4]| (r[0], r[1], r[2], r[3]);
        let t = self.tracker_sigma_arcsec;
        let c = self.camera_sigma_arcsec;
        let st = &self.streams;
        let v = |v: Vector3<f64>| (v.x, v.y, v.z);
        let tag = |e: Option<Epoch>| e.map(|e| format!("{} TAI", tai_iso(e)));
        let file = SystemFile {
            epoch: tag(st.epoch),
            tracker_aberration: st.tracker_aberration,
            camera_aberration: st.camera_aberration,
            tracker_boresight: v(st.tracker_boresight),
            camera_boresight: v(st.camera_boresight),
            stream_gap_factor: st.gap_factor,
            max_time_offset_s: st.max_time_offset_s,
            velocity_reference: st.velocity_reference,
            orbit_period_s: st.orbit_period_s,
            orbit_phase_epoch: tag(st.orbit_phase_epoch),
            tracker_to_body: q(self.mounts.tracker_to_body.to_wxyz()),
            body_to_gimbal_base: q(self.mounts.body_to_gimbal_base.to_wxyz()),
            outer_range_deg: self.outer_range_deg,
            inner_range_deg: self.inner_range_deg,
            tracker_sigma_arcsec: (t[0], t[1], t[2]),
            camera_sigma_arcsec: (c[0], c[1], c[2]),
        };
        ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* could not write the system file: {e} */"))
    }
}

/// An epoch in TAI as `YYYY-MM-DDTHH:MM:SS.fffffffff` (nanoseconds: what a time tag holds).
fn tai_iso(e: Epoch) -> String {
    let (y, mo, d, h, mi, s, ns) = e.to_gregorian(hifitime::TimeScale::TAI);
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{ns:09}")
}

/// The stream settings of a parsed file, checked.
fn stream_settings(
    file: &SystemFile,
    fail: &dyn Fn(&str, String) -> SystemError,
) -> Result<StreamSettings, SystemError> {
    let tag = |field: &str, t: &Option<String>| -> Result<Option<Epoch>, SystemError> {
        t.as_deref()
            .map(|t| parse_time_tag(t).map_err(|e| fail(field, format!("`{t}`: {e}"))))
            .transpose()
    };
    let axis = |field: &str, (x, y, z): (f64, f64, f64)| -> Result<Vector3<f64>, SystemError> {
        let v = Vector3::new(x, y, z);
        let n = v.norm();
        if n.is_finite() && (n - 1.0).abs() <= 1e-3 {
            Ok(v / n)
        } else {
            Err(fail(
                field,
                format!("expected a unit axis (norm within 1e-3 of 1), found ({x}, {y}, {z})"),
            ))
        }
    };
    let (lo, hi) = GAP_FACTOR_RANGE;
    if !(file.stream_gap_factor >= lo && file.stream_gap_factor <= hi) {
        return Err(fail(
            "stream_gap_factor",
            format!("expected {lo} to {hi}, found {}", file.stream_gap_factor),
        ));
    }
    let (lo, hi) = MAX_TIME_OFFSET_RANGE_S;
    if !(file.max_time_offset_s >= lo && file.max_time_offset_s <= hi) {
        return Err(fail(
            "max_time_offset_s",
            format!(
                "expected {lo} to {hi} seconds, found {}",
                file.max_time_offset_s
            ),
        ));
    }
    if let Some(p) = file.orbit_period_s {
        let (lo, hi) = ORBIT_PERIOD_RANGE_S;
        if !(p >= lo && p <= hi) {
            return Err(fail(
                "orbit_period_s",
                format!("expected {lo} to {hi} seconds, found {p}"),
            ));
        }
    }
    let epoch = tag("epoch", &file.epoch)?;
    let orbit_phase_epoch = tag("orbit_phase_epoch", &file.orbit_phase_epoch)?;
    if orbit_phase_epoch.is_some() && file.orbit_period_s.is_none() {
        return Err(fail(
            "orbit_phase_epoch",
            "given without orbit_period_s".to_owned(),
        ));
    }
    Ok(StreamSettings {
        epoch,
        tracker_aberration: file.tracker_aberration,
        camera_aberration: file.camera_aberration,
        tracker_boresight: axis("tracker_boresight", file.tracker_boresight)?,
        camera_boresight: axis("camera_boresight", file.camera_boresight)?,
        gap_factor: file.stream_gap_factor,
        max_time_offset_s: file.max_time_offset_s,
        velocity_reference: file.velocity_reference,
        orbit_period_s: file.orbit_period_s,
        orbit_phase_epoch,
    })
}

/// The 1-based line where `field` first appears, or 0.
pub(crate) fn line_of(text: &str, field: &str) -> usize {
    text.lines()
        .position(|l| l.trim_start().starts_with(field))
        .map_or(0, |i| i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_file_parses_with_defaults_and_round_trips() {
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (0.0, 1.0, 0.0, 0.0),\n)";
        let s = System::parse(text, "s.ron").unwrap();
        assert_eq!(s.outer_range_deg, (-180.0, 180.0));
        let again = System::parse(&s.to_ron(), "again.ron").unwrap();
        assert_eq!(s, again);
    }

    #[test]
    fn errors_name_the_line_and_field() {
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (0.9, 0.0, 0.0, 0.0),\n)";
        let e = System::parse(text, "s.ron").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        assert!(
            e.message.contains("body_to_gimbal_base") && e.message.contains("norm"),
            "{e}"
        );
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n)";
        let e = System::parse(text, "s.ron").unwrap_err();
        assert!(e.message.contains("body_to_gimbal_base"), "{e}");
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),\n  colour: 3,\n)";
        let e = System::parse(text, "s.ron").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
    }

    const MOUNTS: &str = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),\n";

    #[test]
    fn stream_settings_parse_check_and_round_trip() {
        let text = format!(
            "{MOUNTS}  epoch: Some(\"2026-03-01T00:00:00 UTC\"),\n  tracker_aberration: Uncorrected,\n  \
             camera_boresight: (0.0, 1.0, 0.0),\n  velocity_reference: Geocentric,\n  orbit_period_s: Some(5400.0),\n  \
             orbit_phase_epoch: Some(\"2026-03-01T00:22:30 UTC\"),\n)"
        );
        let s = System::parse(&text, "s.ron").unwrap();
        let st = &s.streams;
        assert_eq!(st.tracker_aberration, AberrationOutput::Uncorrected);
        assert_eq!(st.camera_aberration, AberrationOutput::Corrected);
        assert_eq!(st.camera_boresight, Vector3::y());
        assert_eq!(st.velocity_reference, VelocityReference::Geocentric);
        let epoch = st.epoch.unwrap();
        // A quarter period before phase 0's reference: phase 3 pi / 2.
        let phase = st.orbit_phase(epoch, epoch).unwrap();
        assert!(
            (phase - 1.5 * std::f64::consts::PI).abs() < 1e-12,
            "{phase}"
        );
        let again = System::parse(&s.to_ron(), "again.ron").unwrap();
        assert_eq!(s, again);
        // Old files: the defaults.
        let old = System::parse(&format!("{MOUNTS})"), "old.ron").unwrap();
        assert_eq!(old.streams, StreamSettings::default());
    }

    #[test]
    fn stream_settings_out_of_range_name_line_and_field() {
        for (line, needle) in [
            (
                "  epoch: Some(\"2026-03-01T00:00:00\"),",
                "missing time scale",
            ),
            (
                "  epoch: Some(\"2026-03-01T00:00:00 UT1\"),",
                "unknown time scale",
            ),
            ("  stream_gap_factor: 0.5,", "stream_gap_factor"),
            ("  orbit_period_s: Some(-1.0),", "orbit_period_s"),
            ("  tracker_boresight: (0.0, 0.0, 2.0),", "unit axis"),
            (
                "  orbit_phase_epoch: Some(\"2026-03-01T00:00:00 TAI\"),",
                "without orbit_period_s",
            ),
        ] {
            let e = System::parse(&format!("{MOUNTS}{line}\n)"), "s.ron").unwrap_err();
            assert_eq!(e.line, 4, "{e}");
            assert!(e.message.contains(needle), "{e}");
        }
        let e =
            System::parse(&format!("{MOUNTS}  camera_aberration: Maybe,\n)"), "s.ron").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
    }
}
