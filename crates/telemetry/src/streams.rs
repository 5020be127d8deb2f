//! Sensor streams on their own clocks: tracker, encoders, camera and velocity files, read into
//! compact columns and interpolated to each camera instant.
//!
//! # Files (CSV, the conventions of the telemetry CSV)
//!
//! - tracker: `time, qw, qx, qy, qz` (ICRS to tracker), optional all three
//!   `tracker_sigma_x_arcsec, tracker_sigma_y_arcsec, tracker_sigma_roll_arcsec`;
//! - encoders: `time, outer_deg, inner_deg`;
//! - camera: `time, exposure_s, qw, qx, qy, qz` (ICRS to camera; the four empty for a frame
//!   without a solution), optional `frame_id` (default: the row's index among the data rows,
//!   from 0), optional either the six `camera_cov_xx_arcsec2, camera_cov_xy_arcsec2,
//!   camera_cov_xz_arcsec2, camera_cov_yy_arcsec2, camera_cov_yz_arcsec2,
//!   camera_cov_zz_arcsec2` (camera axes, roll about the boresight last) or the three
//!   `camera_sigma_x_arcsec, camera_sigma_y_arcsec, camera_sigma_roll_arcsec`;
//! - velocity: `time, vx_km_s, vy_km_s, vz_km_s`, the observer's velocity relative to the
//!   solar-system barycentre, ICRS components (or to the Earth's centre with
//!   `velocity_reference: Geocentric`: Earth's barycentric velocity, [`crate::ephemeris`], is
//!   added at each row's time);
//! - query times (`predict --times`): `time`, optional `frame_id`.
//!
//! A time is a time tag or seconds since the system file's epoch ([`crate::time`]). Within a
//! stream times increase strictly. A row is refused, naming file, line, column and value, for
//! what the telemetry CSV refuses and for: a time that goes backwards or repeats, an unknown or
//! missing time scale, a negative exposure or one longer than the gap since the previous frame,
//! a velocity above [`MAX_SPEED_KM_S`]; with `skip_bad_rows` it is listed instead. Streams
//! whose time spans do not overlap the camera's (or the queries') are an error naming both.
//!
//! # Inside
//!
//! Each stream is a struct of arrays of `f64` (times as [`Seconds`] since the timeline's epoch),
//! read record by record into one reused buffer: 24 bytes an encoder row. A reader holds the
//! rows [`Keep`] says: every row, or only those near the instants a run samples (the camera
//! stamps, within `max_time_offset_s` of the system file), so that memory follows the camera
//! frames and not the length of the streams. The camera
//! instant of a frame is its stamp (mid-exposure as the camera stamps it) plus the camera
//! offset the caller gives. Tracker attitudes and encoder angles are interpolated there
//! ([`interp`]); a bracketing gap longer than `stream_gap_factor` (system file, default 3)
//! times the stream's median interval, or an instant outside a stream, skips the frame with
//! its [`SkipReason`]. With a velocity stream, a sensor whose output is `Uncorrected` is
//! corrected for aberration (`boresight_frames::aberration::correct_attitude`), so every
//! attitude given to the estimators is geometric.

pub mod interp;
mod keep;
mod table;
#[cfg(test)]
mod tests;

use std::fmt;
use std::io::Read;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use boresight_calib::{CameraSolution, Motion, Observation, covariance_from_sigmas};
use boresight_frames::aberration::{SPEED_OF_LIGHT_KM_S, correct_attitude};
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{
    ARCSEC_PER_RAD, Camera, Icrs, RAD_PER_DEG, Rotation, StarTracker, UnitVector,
};

use boresight_detector::frames_file::FramesFile;

use crate::ephemeris::earth_barycentric_velocity_km_s;
use crate::system::{AberrationOutput, System, VelocityReference};
use crate::telemetry::{BadRow, QUATERNION_NORM_TOLERANCE, TelemetryError};
use crate::time::{Seconds, Timeline};
use interp::Miss;
use keep::{Columns, EvenSample, Thinner};
use table::{Row, Schema, read_table};

pub use keep::{CONTEXT_ROWS, Keep};

pub use table::MAX_LINE_BYTES;

/// The fastest accepted observer velocity, km/s (Earth's orbit is 30, a low orbit adds 8).
pub const MAX_SPEED_KM_S: f64 = 100.0;

/// Why stream files were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StreamError {
    /// A file's header or row (see [`TelemetryError`]).
    #[error(transparent)]
    Read(#[from] TelemetryError),
    /// A stream has fewer than two good rows.
    #[error("{source_name}: {rows} good rows: a stream needs at least two to interpolate")]
    TooShort {
        /// The file.
        source_name: String,
        /// Its good rows.
        rows: usize,
    },
    /// A frame of a FRAMES.json file given as the camera stream.
    #[error("{source_name}: frame {index} (id {id}), field `{field}`: {found}: {reason}")]
    BadFrame {
        /// The file.
        source_name: String,
        /// Position of the frame in `frames` (0-based).
        index: usize,
        /// Its `id`.
        id: u64,
        /// The field.
        field: &'static str,
        /// The value found (shortened).
        found: String,
        /// What was wrong and what was expected.
        reason: String,
    },
    /// Two streams' time spans do not overlap.
    #[error(
        "{a} (lines {a_lines:?}, {a_span:?} s) and {b} (lines {b_lines:?}, {b_span:?} s): \
         column `time`: the streams do not overlap"
    )]
    NoOverlap {
        /// The camera (or query) file.
        a: String,
        /// Its first and last data line.
        a_lines: (u64, u64),
        /// Its time span, seconds since the epoch.
        a_span: (f64, f64),
        /// The other file.
        b: String,
        /// Its first and last data line.
        b_lines: (u64, u64),
        /// Its time span.
        b_span: (f64, f64),
    },
}

/// The times of one stream and what belongs to them all.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamTimes {
    /// The file.
    pub source_name: String,
    /// Sample times held, seconds since the epoch, strictly increasing: every row's, or with
    /// [`Keep::Near`] the rows near the instants sampled.
    pub times: Vec<f64>,
    /// First and last data line of the good rows.
    pub lines: (u64, u64),
    /// The good rows read (held or not).
    pub rows: u64,
    /// The first and last good row's time, seconds since the epoch.
    pub span_s: (f64, f64),
    /// The rows held: with [`Keep::Near`], only the instants it covers can be interpolated.
    pub kept: Keep,
    /// The median sampling interval, seconds (of every row, or at most 131,072 evenly spaced
    /// intervals of a longer stream).
    pub median_interval_s: f64,
    /// The longest gap interpolated over, seconds.
    pub max_gap_s: f64,
    /// Rows skipped with `skip_bad_rows`.
    pub skipped: Vec<BadRow>,
    intervals: EvenSample,
}

impl StreamTimes {
    fn new(source_name: &str) -> Self {
        Self {
            source_name: source_name.to_owned(),
            times: Vec::new(),
            lines: (0, 0),
            rows: 0,
            span_s: (f64::NAN, f64::NAN),
            kept: Keep::All,
            median_interval_s: 0.0,
            max_gap_s: 0.0,
            skipped: Vec::new(),
            intervals: EvenSample::default(),
        }
    }

    /// Checks that `t` follows the last row read.
    fn check(&self, row: &Row<'_>, k: usize, t: Seconds) -> Result<(), BadRow> {
        let last = self.span_s.1;
        if self.rows > 0 && t.0 <= last {
            let text = row.text(k)?.unwrap_or("");
            let what = if t.0 == last {
                "repeated time"
            } else {
                "time goes backwards"
            };
            return Err(row.bad(
                row.name(k),
                text,
                format!("{what} (previous row: {last} s since the epoch)"),
            ));
        }
        Ok(())
    }

    /// Counts a good row (held or not).
    fn observe(&mut self, line: u64, t: Seconds) {
        if self.rows == 0 {
            self.lines.0 = line;
            self.span_s.0 = t.0;
        } else {
            self.intervals.add(t.0 - self.span_s.1);
        }
        self.lines.1 = line;
        self.span_s.1 = t.0;
        self.rows += 1;
    }

    /// Counts and holds a row.
    fn push(&mut self, line: u64, t: Seconds) {
        self.observe(line, t);
        self.times.push(t.0);
    }

    /// Sets the median interval and the gap limit; refuses fewer than two rows.
    fn finish(&mut self, gap_factor: f64) -> Result<(), StreamError> {
        let median = match self.intervals.median() {
            Some(m) if self.rows >= 2 => m,
            _ => {
                return Err(StreamError::TooShort {
                    source_name: self.source_name.clone(),
                    rows: self.rows as usize,
                });
            }
        };
        self.median_interval_s = median;
        self.max_gap_s = gap_factor * median;
        Ok(())
    }

    /// The time span (of every good row, held or not).
    pub fn span(&self) -> (f64, f64) {
        self.span_s
    }

    fn overlaps(&self, other: &StreamTimes) -> Result<(), StreamError> {
        let (a, b) = (self.span(), other.span());
        if a.1 < b.0 || b.1 < a.0 {
            return Err(StreamError::NoOverlap {
                a: self.source_name.clone(),
                a_lines: self.lines,
                a_span: a,
                b: other.source_name.clone(),
                b_lines: other.lines,
                b_span: b,
            });
        }
        Ok(())
    }
}

/// The tracker stream.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerStream {
    /// Times.
    pub times: StreamTimes,
    /// ICRS to tracker, one per time.
    pub attitudes: Vec<UnitQuaternion<f64>>,
    /// Sigmas `(x, y, roll)`, arcsec, when the file has them.
    pub sigmas_arcsec: Option<Vec<[f64; 3]>>,
}

/// The encoder stream.
#[derive(Debug, Clone, PartialEq)]
pub struct EncoderStream {
    /// Times.
    pub times: StreamTimes,
    /// Outer angles, radians.
    pub outer: Vec<f64>,
    /// Inner angles, radians.
    pub inner: Vec<f64>,
}

/// The camera stream.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraStream {
    /// Stamps.
    pub times: StreamTimes,
    /// Exposures, seconds.
    pub exposure_s: Vec<f64>,
    /// Data line of each frame.
    pub lines: Vec<u64>,
    /// Frame ids.
    pub frame_ids: Vec<u64>,
    /// The camera's own solution (ICRS to camera) and its covariance (camera axes, rad^2).
    pub solutions: Vec<Option<CameraFix>>,
    /// Where the solutions come from, which says how they stand to aberration.
    pub source: CameraSource,
}

/// Where a camera stream's solutions come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraSource {
    /// The camera's own (a camera CSV): aberration as the system file's `camera_aberration`
    /// says.
    Reported,
    /// Identified here from a FRAMES.json file's centroids ([`crate::identify::identify_frames`]):
    /// with a velocity stream, fitted against the catalogue directions aberrated to the
    /// observer's velocity, so geometric already.
    IdentifiedHere,
}

impl CameraStream {
    /// Refuses an empty stream and sets the interval statistics (a single frame has none).
    fn finish(mut self, system: &System) -> Result<Self, StreamError> {
        if self.times.times.is_empty() {
            return Err(StreamError::TooShort {
                source_name: self.times.source_name.clone(),
                rows: 0,
            });
        }
        if self.times.times.len() >= 2 {
            self.times.finish(system.streams.gap_factor)?;
        }
        Ok(self)
    }
}

/// A camera frame's own solution: ICRS to camera, and its covariance (camera axes, rad^2)
/// when the file gives one.
pub type CameraFix = (UnitQuaternion<f64>, Option<Matrix3<f64>>);

/// The velocity stream.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityStream {
    /// Times.
    pub times: StreamTimes,
    /// Velocity components `x, y, z`, km/s, ICRS.
    pub velocity_km_s: [Vec<f64>; 3],
}

/// Query instants (`predict --times`).
#[derive(Debug, Clone, PartialEq)]
pub struct QueryTimes {
    /// Times (strictly increasing is not required of queries; they keep the file's order).
    pub times: Vec<f64>,
    /// The `time` cell as written.
    pub text: Vec<String>,
    /// The frame ids, when the file has the column.
    pub frame_ids: Option<Vec<u64>>,
    /// Data line of each query.
    pub lines: Vec<u64>,
    /// Rows skipped with `skip_bad_rows`.
    pub skipped: Vec<BadRow>,
}

/// A quaternion from four schema columns from `first`, renormalised within the tolerance.
fn quaternion(row: &Row<'_>, first: usize) -> Result<UnitQuaternion<f64>, BadRow> {
    let q = [
        row.number(first)?,
        row.number(first + 1)?,
        row.number(first + 2)?,
        row.number(first + 3)?,
    ];
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    let norm = raw.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(row.bad(
            "qw..qz",
            &format!("({}, {}, {}, {})", q[0], q[1], q[2], q[3]),
            format!(
                "quaternion norm {norm} differs from 1 by more than {QUATERNION_NORM_TOLERANCE}"
            ),
        ));
    }
    Ok(UnitQuaternion::new_normalize(raw))
}

/// Positive sigmas from three schema columns from `first`.
fn sigmas(row: &Row<'_>, first: usize) -> Result<[f64; 3], BadRow> {
    let mut s = [0.0; 3];
    for (k, slot) in s.iter_mut().enumerate() {
        let x = row.number(first + k)?;
        if x <= 0.0 {
            let v = row.text(first + k)?.unwrap_or("");
            return Err(row.bad(row.name(first + k), v, "expected a sigma > 0 arcsec"));
        }
        *slot = x;
    }
    Ok(s)
}

const TRACKER: Schema = Schema {
    required: &["time", "qw", "qx", "qy", "qz"],
    optional: &[
        "tracker_sigma_x_arcsec",
        "tracker_sigma_y_arcsec",
        "tracker_sigma_roll_arcsec",
    ],
    groups: &[&[
        "tracker_sigma_x_arcsec",
        "tracker_sigma_y_arcsec",
        "tracker_sigma_roll_arcsec",
    ]],
    exclusive: &[],
};

/// Reads a tracker stream, holding the rows `keep` says.
pub fn read_tracker(
    reader: impl Read,
    source_name: &str,
    system: &System,
    timeline: &mut Timeline,
    skip_bad_rows: bool,
    keep: &Keep,
) -> Result<TrackerStream, StreamError> {
    let mut s = TrackerStream {
        times: StreamTimes::new(source_name),
        attitudes: Vec::new(),
        sigmas_arcsec: None,
    };
    s.times.kept = keep.clone();
    let mut thin = Thinner::new(keep);
    let mut with_sigmas = false;
    let skipped = read_table(reader, source_name, &TRACKER, skip_bad_rows, |row| {
        let t = row.time(0, timeline)?;
        s.times.check(row, 0, t)?;
        let q = quaternion(row, 1)?;
        with_sigmas = row.has(5);
        let sig = if with_sigmas {
            Some(sigmas(row, 5)?)
        } else {
            None
        };
        s.times.observe(row.line, t);
        thin.offer(t.0, (q, sig), &mut s);
        Ok(())
    })?;
    thin.finish(&mut s);
    s.times.skipped = skipped;
    s.times.finish(system.streams.gap_factor)?;
    if with_sigmas && s.sigmas_arcsec.is_none() {
        s.sigmas_arcsec = Some(Vec::new());
    }
    Ok(s)
}

impl Columns<(UnitQuaternion<f64>, Option<[f64; 3]>)> for TrackerStream {
    fn push_row(&mut self, t: f64, (q, sig): (UnitQuaternion<f64>, Option<[f64; 3]>)) {
        self.times.times.push(t);
        self.attitudes.push(q);
        if let Some(sig) = sig {
            self.sigmas_arcsec.get_or_insert_with(Vec::new).push(sig);
        }
    }
}

const ENCODERS: Schema = Schema {
    required: &["time", "outer_deg", "inner_deg"],
    optional: &[],
    groups: &[],
    exclusive: &[],
};

/// Reads an encoder stream (angles within the system file's encoder ranges), holding the
/// rows `keep` says.
pub fn read_encoders(
    reader: impl Read,
    source_name: &str,
    system: &System,
    timeline: &mut Timeline,
    skip_bad_rows: bool,
    keep: &Keep,
) -> Result<EncoderStream, StreamError> {
    let mut s = EncoderStream {
        times: StreamTimes::new(source_name),
        outer: Vec::new(),
        inner: Vec::new(),
    };
    s.times.kept = keep.clone();
    let mut thin = Thinner::new(keep);
    let skipped = read_table(reader, source_name, &ENCODERS, skip_bad_rows, |row| {
        let t = row.time(0, timeline)?;
        s.times.check(row, 0, t)?;
        let angle = |k: usize, (min, max): (f64, f64)| -> Result<f64, BadRow> {
            let a = row.number(k)?;
            if a < min || a > max {
                let v = row.text(k)?.unwrap_or("");
                return Err(row.bad(
                    row.name(k),
                    v,
                    format!("outside the encoder range [{min}, {max}] degrees of the system file"),
                ));
            }
            Ok(a * RAD_PER_DEG)
        };
        let outer = angle(1, system.outer_range_deg)?;
        let inner = angle(2, system.inner_range_deg)?;
        s.times.observe(row.line, t);
        thin.offer(t.0, (outer, inner), &mut s);
        Ok(())
    })?;
    thin.finish(&mut s);
    s.times.skipped = skipped;
    s.times.finish(system.streams.gap_factor)?;
    Ok(s)
}

impl Columns<(f64, f64)> for EncoderStream {
    fn push_row(&mut self, t: f64, (outer, inner): (f64, f64)) {
        self.times.times.push(t);
        self.outer.push(outer);
        self.inner.push(inner);
    }
}

const COV: [&str; 6] = [
    "camera_cov_xx_arcsec2",
    "camera_cov_xy_arcsec2",
    "camera_cov_xz_arcsec2",
    "camera_cov_yy_arcsec2",
    "camera_cov_yz_arcsec2",
    "camera_cov_zz_arcsec2",
];
const CAMERA_SIGMAS: [&str; 3] = [
    "camera_sigma_x_arcsec",
    "camera_sigma_y_arcsec",
    "camera_sigma_roll_arcsec",
];
const CAMERA: Schema = Schema {
    required: &["time", "exposure_s", "qw", "qx", "qy", "qz"],
    optional: &[
        "frame_id",
        "camera_cov_xx_arcsec2",
        "camera_cov_xy_arcsec2",
        "camera_cov_xz_arcsec2",
        "camera_cov_yy_arcsec2",
        "camera_cov_yz_arcsec2",
        "camera_cov_zz_arcsec2",
        "camera_sigma_x_arcsec",
        "camera_sigma_y_arcsec",
        "camera_sigma_roll_arcsec",
    ],
    groups: &[&COV, &CAMERA_SIGMAS],
    exclusive: &[(0, 1)],
};

/// Reads a camera stream.
pub fn read_camera(
    reader: impl Read,
    source_name: &str,
    system: &System,
    timeline: &mut Timeline,
    skip_bad_rows: bool,
) -> Result<CameraStream, StreamError> {
    let mut s = CameraStream {
        times: StreamTimes::new(source_name),
        exposure_s: Vec::new(),
        lines: Vec::new(),
        frame_ids: Vec::new(),
        solutions: Vec::new(),
        source: CameraSource::Reported,
    };
    let mut index = 0u64;
    let rad2 = 1.0 / (ARCSEC_PER_RAD * ARCSEC_PER_RAD);
    let skipped = read_table(reader, source_name, &CAMERA, skip_bad_rows, |row| {
        let ordinal = index;
        index += 1;
        let t = row.time(0, timeline)?;
        s.times.check(row, 0, t)?;
        let exposure = row.number(1)?;
        if let Some(why) = exposure_problem(exposure, t.0, s.times.times.last().copied()) {
            let v = row.text(1)?.unwrap_or("");
            return Err(row.bad("exposure_s", v, why));
        }
        let frame_id = match row.text(6)? {
            Some(text) => text
                .parse::<u64>()
                .map_err(|_| row.bad("frame_id", text, "expected a non-negative integer"))?,
            None => ordinal,
        };
        let cells: Vec<&str> = (2..6)
            .map(|k| row.text(k).map(|c| c.unwrap_or("")))
            .collect::<Result<_, _>>()?;
        let solution = if cells.iter().all(|c| c.is_empty()) {
            None
        } else if cells.iter().any(|c| c.is_empty()) {
            return Err(row.bad(
                "qw..qz",
                &cells.join(","),
                "the camera columns are all empty (no solution) or all numbers",
            ));
        } else {
            let q = quaternion(row, 2)?;
            let cov = if row.has(7) {
                let c: Vec<f64> = (7..13).map(|k| row.number(k)).collect::<Result<_, _>>()?;
                let m = Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]) * rad2;
                let minors = (
                    m[(0, 0)],
                    m.fixed_view::<2, 2>(0, 0).determinant(),
                    m.determinant(),
                );
                if !(minors.0 > 0.0 && minors.1 > 0.0 && minors.2 > 0.0) {
                    return Err(row.bad(
                        "camera_cov_xx_arcsec2..camera_cov_zz_arcsec2",
                        &format!("{c:?}"),
                        "expected a positive definite covariance",
                    ));
                }
                Some(m)
            } else if row.has(13) {
                let sg = sigmas(row, 13)?;
                Some(covariance_from_sigmas(sg.map(|v| v / ARCSEC_PER_RAD)))
            } else {
                None
            };
            Some((q, cov))
        };
        s.times.push(row.line, t);
        s.exposure_s.push(exposure);
        s.lines.push(row.line);
        s.frame_ids.push(frame_id);
        s.solutions.push(solution);
        Ok(())
    })?;
    s.times.skipped = skipped;
    s.finish(system)
}

/// What is wrong with a frame's exposure `exposure` at time `t` after a frame at `last`:
/// negative (or not a number), or longer than the gap since that frame.
fn exposure_problem(exposure: f64, t: f64, last: Option<f64>) -> Option<String> {
    if !(exposure.is_finite() && exposure >= 0.0) {
        return Some("expected a finite exposure >= 0 seconds".into());
    }
    match last {
        Some(last) if exposure > t - last => Some(format!(
            "the exposure is longer than the {} s since the previous frame",
            t - last
        )),
        _ => None,
    }
}

/// The camera stream of a FRAMES.json file's frames, before their identification
/// ([`crate::identify::identify_frames`] fills in the solutions): each frame's `time` on
/// `timeline` (a time tag with its scale, or seconds since the epoch), its `exposure_s`
/// (absent: 0), its `id`; `lines` hold each frame's position in `frames`, from 1. A frame
/// without a time, a time that does not read, goes backwards or repeats, or an exposure
/// longer than the gap since the previous frame is an error naming the frame.
pub fn frame_times(
    frames: &FramesFile,
    source_name: &str,
    system: &System,
    timeline: &mut Timeline,
) -> Result<CameraStream, StreamError> {
    let mut s = CameraStream {
        times: StreamTimes::new(source_name),
        exposure_s: Vec::with_capacity(frames.frames.len()),
        lines: Vec::with_capacity(frames.frames.len()),
        frame_ids: Vec::with_capacity(frames.frames.len()),
        solutions: Vec::with_capacity(frames.frames.len()),
        source: CameraSource::IdentifiedHere,
    };
    for (index, frame) in frames.frames.iter().enumerate() {
        let bad = |field: &'static str, found: String, reason: String| StreamError::BadFrame {
            source_name: source_name.to_owned(),
            index,
            id: frame.id,
            field,
            found: crate::limits::echo(&found),
            reason,
        };
        let Some(time) = &frame.time else {
            return Err(bad(
                "time",
                "nothing".into(),
                "a calibration from sensor streams needs each frame's time (a time tag with its \
                 scale, or seconds since the system file's epoch)"
                    .into(),
            ));
        };
        let text = time.cell_text();
        let t = timeline
            .parse_cell(&text)
            .map_err(|e| bad("time", text.clone(), e))?;
        if let Some(&last) = s.times.times.last()
            && t.0 <= last
        {
            let what = if t.0 == last {
                "repeated time"
            } else {
                "time goes backwards"
            };
            return Err(bad(
                "time",
                text,
                format!("{what} (previous frame: {last} s since the epoch)"),
            ));
        }
        let exposure = frame.exposure_s.unwrap_or(0.0);
        if let Some(why) = exposure_problem(exposure, t.0, s.times.times.last().copied()) {
            return Err(bad("exposure_s", exposure.to_string(), why));
        }
        let line = index as u64 + 1;
        s.times.push(line, t);
        s.exposure_s.push(exposure);
        s.lines.push(line);
        s.frame_ids.push(frame.id);
        s.solutions.push(None);
    }
    s.finish(system)
}

const VELOCITY: Schema = Schema {
    required: &["time", "vx_km_s", "vy_km_s", "vz_km_s"],
    optional: &[],
    groups: &[],
    exclusive: &[],
};

/// Reads a velocity stream, holding the rows `keep` says.
pub fn read_velocity(
    reader: impl Read,
    source_name: &str,
    system: &System,
    timeline: &mut Timeline,
    skip_bad_rows: bool,
    keep: &Keep,
) -> Result<VelocityStream, StreamError> {
    let mut s = VelocityStream {
        times: StreamTimes::new(source_name),
        velocity_km_s: [Vec::new(), Vec::new(), Vec::new()],
    };
    s.times.kept = keep.clone();
    let mut thin = Thinner::new(keep);
    let skipped = read_table(reader, source_name, &VELOCITY, skip_bad_rows, |row| {
        let t = row.time(0, timeline)?;
        s.times.check(row, 0, t)?;
        let given = Vector3::new(row.number(1)?, row.number(2)?, row.number(3)?);
        let v = given;
        if v.norm() > MAX_SPEED_KM_S {
            return Err(row.bad(
                "vx_km_s..vz_km_s",
                &format!("({}, {}, {})", v.x, v.y, v.z),
                format!(
                    "a speed of {} km/s is above {MAX_SPEED_KM_S} km/s: expected the velocity \
                     relative to the solar-system barycentre in km/s",
                    v.norm()
                ),
            ));
        }
        let v = match (system.streams.velocity_reference, timeline.epoch_at(t)) {
            (VelocityReference::Geocentric, Some(epoch)) => {
                given + earth_barycentric_velocity_km_s(epoch)
            }
            _ => given,
        };
        s.times.observe(row.line, t);
        thin.offer(t.0, [v.x, v.y, v.z], &mut s);
        Ok(())
    })?;
    thin.finish(&mut s);
    s.times.skipped = skipped;
    s.times.finish(system.streams.gap_factor)?;
    Ok(s)
}

impl Columns<[f64; 3]> for VelocityStream {
    fn push_row(&mut self, t: f64, v: [f64; 3]) {
        self.times.times.push(t);
        for (c, x) in self.velocity_km_s.iter_mut().zip(v) {
            c.push(x);
        }
    }
}

const QUERIES: Schema = Schema {
    required: &["time"],
    optional: &["frame_id"],
    groups: &[],
    exclusive: &[],
};

/// Reads query times (`predict --times`).
pub fn read_query_times(
    reader: impl Read,
    source_name: &str,
    timeline: &mut Timeline,
    skip_bad_rows: bool,
) -> Result<QueryTimes, StreamError> {
    let mut q = QueryTimes {
        times: Vec::new(),
        text: Vec::new(),
        frame_ids: None,
        lines: Vec::new(),
        skipped: Vec::new(),
    };
    let mut ids = Vec::new();
    let mut with_ids = false;
    let skipped = read_table(reader, source_name, &QUERIES, skip_bad_rows, |row| {
        let t = row.time(0, timeline)?;
        with_ids = row.has(1);
        if let Some(text) = row.text(1)? {
            ids.push(
                text.parse::<u64>()
                    .map_err(|_| row.bad("frame_id", text, "expected a non-negative integer"))?,
            );
        }
        q.times.push(t.0);
        q.text.push(row.text(0)?.unwrap_or("").to_owned());
        q.lines.push(row.line);
        Ok(())
    })?;
    q.skipped = skipped;
    q.frame_ids = with_ids.then_some(ids);
    Ok(q)
}

/// Which stream an instant missed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamKind {
    /// The tracker.
    Tracker,
    /// The encoders.
    Encoders,
    /// The velocity.
    Velocity,
}

impl fmt::Display for StreamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Tracker => "tracker",
            Self::Encoders => "encoder",
            Self::Velocity => "velocity",
        })
    }
}

/// Why a frame was skipped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkipReason {
    /// The stream that could not be interpolated.
    pub stream: StreamKind,
    /// How it missed.
    pub miss: Miss,
}

impl fmt::Display for SkipReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.miss {
            Miss::Outside { first_s, last_s } => write!(
                f,
                "outside the {} stream ({first_s} s to {last_s} s): no extrapolation",
                self.stream
            ),
            Miss::Gap { gap_s, limit_s } => write!(
                f,
                "in a {gap_s} s gap of the {} stream (limit {limit_s} s)",
                self.stream
            ),
            Miss::NotHeld { half_width_s } => write!(
                f,
                "more than {half_width_s} s from every instant the {} stream was read for \
                 (system file max_time_offset_s)",
                self.stream
            ),
        }
    }
}

/// A skipped frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameSkip {
    /// The frame id (or query index).
    pub frame_id: u64,
    /// Its line in the camera (or query) file.
    pub line: u64,
    /// Why.
    pub reason: SkipReason,
}

/// Whether aberration was applied, for the calibration and report to say.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AberrationApplied {
    /// No velocity stream: attitudes used as reported, no aberration correction.
    Off,
    /// A velocity stream: the sensors whose output is `Uncorrected` were corrected.
    On {
        /// The tracker's attitudes were corrected here.
        tracker_corrected: bool,
        /// The camera's attitudes were corrected here.
        camera_corrected: bool,
    },
}

impl fmt::Display for AberrationApplied {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Off => f.write_str("off (no velocity stream): attitudes used as reported"),
            Self::On {
                tracker_corrected,
                camera_corrected,
            } => {
                let say = |c: bool| {
                    if c {
                        "corrected here"
                    } else {
                        "as reported (already corrected)"
                    }
                };
                write!(
                    f,
                    "on: tracker {}, camera {}",
                    say(*tracker_corrected),
                    say(*camera_corrected)
                )
            }
        }
    }
}

/// The time offsets the streams are sampled at, seconds: a camera frame stamped `s` is the
/// instant `s + camera_s` of the encoders' clock; a tracker attitude stamped `s` is the
/// attitude at `s + tracker_s`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimeOffsets {
    /// The camera's.
    pub camera_s: f64,
    /// The tracker's.
    pub tracker_s: f64,
}

impl TimeOffsets {
    /// A camera offset alone.
    pub fn camera(camera_s: f64) -> Self {
        Self {
            camera_s,
            tracker_s: 0.0,
        }
    }
}

/// The tracker and gimbal at one instant, interpolated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The tracker's geometric attitude (aberration corrected when it was `Uncorrected` and a
    /// velocity stream is given).
    pub tracker: Rotation<Icrs, StarTracker>,
    /// Its covariance (tracker axes, rad^2): the nearest earlier sample's sigmas, or the
    /// system's.
    pub tracker_cov: Matrix3<f64>,
    /// The encoder angles.
    pub angles: GimbalAngles,
    /// The rates.
    pub motion: Motion,
    /// The observer velocity over c, ICRS, when a velocity stream is given.
    pub beta: Option<Vector3<f64>>,
}

/// The observations of a camera stream.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamObservations {
    /// One per frame not skipped, in file order.
    pub observations: Vec<Observation>,
    /// The camera file line of each.
    pub lines: Vec<u64>,
    /// The frames skipped, with their reasons.
    pub skipped: Vec<FrameSkip>,
    /// Whether aberration was applied.
    pub aberration: AberrationApplied,
}

impl StreamObservations {
    /// The skipped frames counted by reason: `(stream, gap?)` -> count, as
    /// `[(tracker outside, tracker gap), (encoders ...), (velocity ...)]`.
    pub fn skip_counts(&self) -> [(usize, usize); 3] {
        let mut c = [(0, 0); 3];
        for s in &self.skipped {
            let k = match s.reason.stream {
                StreamKind::Tracker => 0,
                StreamKind::Encoders => 1,
                StreamKind::Velocity => 2,
            };
            match s.reason.miss {
                Miss::Outside { .. } | Miss::NotHeld { .. } => c[k].0 += 1,
                Miss::Gap { .. } => c[k].1 += 1,
            }
        }
        c
    }
}

/// The tracker, encoder and optional velocity streams, ready to interpolate.
#[derive(Debug, Clone, PartialEq)]
pub struct Streams {
    /// The tracker.
    pub tracker: TrackerStream,
    /// The encoders.
    pub encoders: EncoderStream,
    /// The velocity, when given.
    pub velocity: Option<VelocityStream>,
}

impl Streams {
    /// Checks that tracker and encoders overlap each other (and the velocity, when given).
    pub fn new(
        tracker: TrackerStream,
        encoders: EncoderStream,
        velocity: Option<VelocityStream>,
    ) -> Result<Self, StreamError> {
        tracker.times.overlaps(&encoders.times)?;
        if let Some(v) = &velocity {
            tracker.times.overlaps(&v.times)?;
        }
        Ok(Self {
            tracker,
            encoders,
            velocity,
        })
    }

    /// Whether aberration is applied with this system.
    pub fn aberration(&self, system: &System) -> AberrationApplied {
        if self.velocity.is_none() {
            return AberrationApplied::Off;
        }
        AberrationApplied::On {
            tracker_corrected: system.streams.tracker_aberration == AberrationOutput::Uncorrected,
            camera_corrected: system.streams.camera_aberration == AberrationOutput::Uncorrected,
        }
    }

    /// Checks that a camera (or query) span overlaps every stream.
    pub fn check_overlap(&self, other: &StreamTimes) -> Result<(), StreamError> {
        other.overlaps(&self.tracker.times)?;
        other.overlaps(&self.encoders.times)?;
        if let Some(v) = &self.velocity {
            other.overlaps(&v.times)?;
        }
        Ok(())
    }

    /// How far from the instants they were read for the streams were held, seconds (`None`
    /// when every row was).
    pub fn held_within_s(&self) -> Option<f64> {
        [
            Some(&self.tracker.times),
            Some(&self.encoders.times),
            self.velocity.as_ref().map(|v| &v.times),
        ]
        .into_iter()
        .flatten()
        .filter_map(|t| t.kept.half_width_s())
        .min_by(f64::total_cmp)
    }

    /// Whether frames stamped at the instants the streams were read for can be sampled at
    /// these offsets: `Err` with the offset that reaches beyond the rows held (seconds) and
    /// the half-width.
    pub fn check_offsets(&self, offsets: &TimeOffsets) -> Result<(), (f64, f64)> {
        let Some(w) = self.held_within_s() else {
            return Ok(());
        };
        let reach = offsets
            .camera_s
            .abs()
            .max((offsets.camera_s - offsets.tracker_s).abs());
        if reach > w { Err((reach, w)) } else { Ok(()) }
    }

    /// The tracker and gimbal at `t` (seconds since the epoch).
    pub fn sample(&self, system: &System, t: f64) -> Result<Sample, SkipReason> {
        self.sample_shifted(system, t, 0.0)
    }

    /// The tracker and gimbal at instant `t` of the encoders' clock, the tracker read at its
    /// stamp `t - tracker_offset_s` (a tracker attitude stamped `s` is the attitude at
    /// `s + tracker_offset_s`).
    pub fn sample_shifted(
        &self,
        system: &System,
        t: f64,
        tracker_offset_s: f64,
    ) -> Result<Sample, SkipReason> {
        let tr = &self.tracker;
        // A miss names the whole stream's span, and an instant whose rows were not held is
        // refused before interpolation (the rows held there are not its neighbours).
        let miss = |stream, times: &StreamTimes| {
            let (first_s, last_s) = times.span_s;
            move |miss| SkipReason {
                stream,
                miss: match miss {
                    Miss::Outside { .. } => Miss::Outside { first_s, last_s },
                    m => m,
                },
            }
        };
        let held = |stream, times: &StreamTimes, t: f64| match &times.kept {
            Keep::Near { half_width_s, .. } if !times.kept.covers(t) => Err(SkipReason {
                stream,
                miss: Miss::NotHeld {
                    half_width_s: *half_width_s,
                },
            }),
            _ => Ok(()),
        };
        let t_tracker = t - tracker_offset_s;
        held(StreamKind::Tracker, &tr.times, t_tracker)?;
        let (q, rate) = interp::attitude(
            &tr.times.times,
            &tr.attitudes,
            t_tracker,
            tr.times.max_gap_s,
        )
        .map_err(miss(StreamKind::Tracker, &tr.times))?;
        let en = &self.encoders;
        held(StreamKind::Encoders, &en.times, t)?;
        let (outer, outer_rate) = interp::angle(&en.times.times, &en.outer, t, en.times.max_gap_s)
            .map_err(miss(StreamKind::Encoders, &en.times))?;
        let (inner, inner_rate) = interp::angle(&en.times.times, &en.inner, t, en.times.max_gap_s)
            .map_err(miss(StreamKind::Encoders, &en.times))?;
        let beta = match &self.velocity {
            None => None,
            Some(v) => {
                held(StreamKind::Velocity, &v.times, t)?;
                let limit = v.times.max_gap_s;
                let mut b = Vector3::zeros();
                for k in 0..3 {
                    b[k] = interp::scalar(&v.times.times, &v.velocity_km_s[k], t, limit)
                        .map_err(miss(StreamKind::Velocity, &v.times))?
                        .0;
                }
                Some(b / SPEED_OF_LIGHT_KM_S)
            }
        };
        let mut tracker = Rotation::from_quaternion_unchecked(q);
        if let Some(b) = &beta
            && system.streams.tracker_aberration == AberrationOutput::Uncorrected
        {
            let axis = UnitVector::from_unit_unchecked(system.streams.tracker_boresight);
            tracker = correct_attitude(&tracker, &axis, b);
        }
        let i = tr
            .times
            .times
            .partition_point(|&x| x <= t_tracker)
            .saturating_sub(1);
        let sig = tr
            .sigmas_arcsec
            .as_ref()
            .and_then(|s| s.get(i).copied())
            .unwrap_or(system.tracker_sigma_arcsec);
        Ok(Sample {
            tracker,
            tracker_cov: covariance_from_sigmas(sig.map(|v| v / ARCSEC_PER_RAD)),
            // Interpolated from finite angles: finite.
            angles: GimbalAngles::new(outer, inner).unwrap_or(GimbalAngles::zero()),
            motion: Motion {
                tracker_rate: rate,
                outer_rate,
                inner_rate,
            },
            beta,
        })
    }

    /// One observation per camera frame at its stamp plus `camera_offset_s` (true
    /// mid-exposure = stamp + offset), with the frames that could not be interpolated skipped
    /// and listed.
    pub fn observations(
        &self,
        system: &System,
        camera: &CameraStream,
        camera_offset_s: f64,
    ) -> StreamObservations {
        self.observations_at(system, camera, &TimeOffsets::camera(camera_offset_s))
    }

    /// One observation per camera frame at its stamp plus the camera offset, the tracker read
    /// at that instant minus the tracker offset ([`Streams::sample_shifted`]), with the frames
    /// that could not be interpolated skipped and listed.
    pub fn observations_at(
        &self,
        system: &System,
        camera: &CameraStream,
        offsets: &TimeOffsets,
    ) -> StreamObservations {
        let camera_offset_s = offsets.camera_s;
        let mut out = StreamObservations {
            observations: Vec::with_capacity(camera.times.times.len()),
            lines: Vec::with_capacity(camera.times.times.len()),
            skipped: Vec::new(),
            aberration: match (self.aberration(system), camera.source) {
                (
                    AberrationApplied::On {
                        tracker_corrected, ..
                    },
                    CameraSource::IdentifiedHere,
                ) => AberrationApplied::On {
                    tracker_corrected,
                    camera_corrected: true,
                },
                (a, _) => a,
            },
        };
        let correct_camera = camera.source == CameraSource::Reported
            && system.streams.camera_aberration == AberrationOutput::Uncorrected;
        let camera_axis = UnitVector::from_unit_unchecked(system.streams.camera_boresight);
        for (k, &stamp) in camera.times.times.iter().enumerate() {
            let t = stamp + camera_offset_s;
            let sample = match self.sample_shifted(system, t, offsets.tracker_s) {
                Ok(s) => s,
                Err(reason) => {
                    out.skipped.push(FrameSkip {
                        frame_id: camera.frame_ids[k],
                        line: camera.lines[k],
                        reason,
                    });
                    continue;
                }
            };
            let camera_solution = camera.solutions[k].map(|(q, cov)| {
                let mut attitude: Rotation<Icrs, Camera> = Rotation::from_quaternion_unchecked(q);
                if let Some(b) = &sample.beta
                    && correct_camera
                {
                    attitude = correct_attitude(&attitude, &camera_axis, b);
                }
                CameraSolution {
                    attitude,
                    cov: cov.unwrap_or_else(|| {
                        covariance_from_sigmas(
                            system.camera_sigma_arcsec.map(|v| v / ARCSEC_PER_RAD),
                        )
                    }),
                }
            });
            out.observations.push(Observation {
                time_s: t,
                frame_id: camera.frame_ids[k],
                tracker: sample.tracker,
                tracker_cov: sample.tracker_cov,
                angles: sample.angles,
                camera: camera_solution,
                motion: Some(sample.motion),
            });
            out.lines.push(camera.lines[k]);
        }
        out
    }
}
