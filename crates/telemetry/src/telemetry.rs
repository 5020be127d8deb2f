//! The telemetry CSV: one row per frame.
//!
//! A header names the columns (order free, names fixed); lines starting with `#` are comments.
//! Required: `time_s, frame_id, tracker_qw, tracker_qx, tracker_qy, tracker_qz, outer_deg,
//! inner_deg, camera_qw, camera_qx, camera_qy, camera_qz`. Optional, all six together:
//! `tracker_sigma_x_arcsec, tracker_sigma_y_arcsec, tracker_sigma_roll_arcsec,
//! camera_sigma_x_arcsec, camera_sigma_y_arcsec, camera_sigma_roll_arcsec`. Optional, all six
//! together: the camera's full covariance `camera_cov_xx_arcsec2, camera_cov_xy_arcsec2,
//! camera_cov_xz_arcsec2, camera_cov_yy_arcsec2, camera_cov_yz_arcsec2, camera_cov_zz_arcsec2`
//! (camera axes, roll about the boresight last; what star identification's QUEST gives, with
//! the cross-axis correlations that the three sigmas lose). A row gives the camera's sigmas or
//! its covariance, not both; its covariance must be positive definite. `tracker_q` maps
//! ICRS to the star tracker, `camera_q` ICRS to the camera, both scalar first; the four camera
//! columns are all empty for a frame without a camera solution.
//!
//! A row is refused, naming the file, line, column and value, for: a missing or extra field, a
//! non-number, a quaternion whose norm is off by more than 1e-3 (within that it is
//! renormalised), an angle outside the system's encoder range, a repeated `frame_id`, or a time
//! earlier than the row before. With `skip_bad_rows` such rows are listed in
//! [`Telemetry::skipped`] instead; no row is dropped without a trace.

use std::collections::BTreeMap;
use std::fmt::{self, Write as _};
use std::io::{self, Read, Write};

use nalgebra::{Matrix3, Quaternion, UnitQuaternion};

use boresight_calib::{CameraSolution, Observation, covariance_from_sigmas};
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, StarTracker};

use crate::limits::{LineLimited, RecordLines, echo, record_line};
use crate::system::System;

/// Largest accepted `| |q| - 1 |` of a telemetry quaternion.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

const REQUIRED: [&str; 12] = [
    "time_s",
    "frame_id",
    "tracker_qw",
    "tracker_qx",
    "tracker_qy",
    "tracker_qz",
    "outer_deg",
    "inner_deg",
    "camera_qw",
    "camera_qx",
    "camera_qy",
    "camera_qz",
];
const SIGMAS: [&str; 6] = [
    "tracker_sigma_x_arcsec",
    "tracker_sigma_y_arcsec",
    "tracker_sigma_roll_arcsec",
    "camera_sigma_x_arcsec",
    "camera_sigma_y_arcsec",
    "camera_sigma_roll_arcsec",
];
/// The camera covariance columns (the names of the camera stream's, `streams.rs`).
const CAMERA_COV: [&str; 6] = [
    "camera_cov_xx_arcsec2",
    "camera_cov_xy_arcsec2",
    "camera_cov_xz_arcsec2",
    "camera_cov_yy_arcsec2",
    "camera_cov_yz_arcsec2",
    "camera_cov_zz_arcsec2",
];

/// One frame of telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TelemetryRow {
    /// 1-based line in the file.
    pub line: u64,
    /// Time, seconds.
    pub time_s: f64,
    /// Frame identifier.
    pub frame_id: u64,
    /// Tracker attitude.
    pub tracker: Rotation<Icrs, StarTracker>,
    /// Outer encoder angle, degrees.
    pub outer_deg: f64,
    /// Inner encoder angle, degrees.
    pub inner_deg: f64,
    /// The camera's own attitude, when it solved.
    pub camera: Option<Rotation<Icrs, Camera>>,
    /// Tracker sigmas `(x, y, roll)`, arcsec, when the file has them.
    pub tracker_sigma_arcsec: Option<[f64; 3]>,
    /// Camera sigmas `(x, y, roll)`, arcsec, when the file has them.
    pub camera_sigma_arcsec: Option<[f64; 3]>,
    /// The camera's full covariance `(xx, xy, xz, yy, yz, zz)`, arcsec^2, camera axes, when the
    /// row has it; it then takes the place of `camera_sigma_arcsec` (which is `None`).
    pub camera_cov_arcsec2: Option<[f64; 6]>,
}

impl TelemetryRow {
    /// The camera's covariance, rad^2: the row's full covariance, else its sigmas, else
    /// `default_sigma_arcsec`.
    pub fn camera_covariance(&self, default_sigma_arcsec: [f64; 3]) -> Matrix3<f64> {
        let rad2 = 1.0 / (ARCSEC_PER_RAD * ARCSEC_PER_RAD);
        match self.camera_cov_arcsec2 {
            Some(c) => Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]) * rad2,
            None => covariance_from_sigmas(
                self.camera_sigma_arcsec
                    .unwrap_or(default_sigma_arcsec)
                    .map(|v| v / ARCSEC_PER_RAD),
            ),
        }
    }
}

/// A refused row: where, which column, what value, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadRow {
    /// The file.
    pub source_name: String,
    /// 1-based line.
    pub line: u64,
    /// The column (empty when the row as a whole is wrong).
    pub column: String,
    /// The offending value as written.
    pub value: String,
    /// What was wrong and what was expected.
    pub reason: String,
}

impl fmt::Display for BadRow {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: ", self.source_name, self.line)?;
        if !self.column.is_empty() {
            write!(f, "column `{}`: ", self.column)?;
        }
        if !self.value.is_empty() {
            write!(f, "value `{}`: ", self.value)?;
        }
        write!(f, "{}", self.reason)
    }
}

/// Why a telemetry file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TelemetryError {
    /// The header is missing, has an unknown or repeated column, or lacks a required one.
    #[error("{source_name}:{line}: header: {message}")]
    Header {
        /// The file.
        source_name: String,
        /// 1-based line of the header.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A bad row (without `skip_bad_rows`).
    #[error("{0}")]
    Row(BadRow),
    /// The file could not be read as CSV at all.
    #[error("{source_name}: {message}")]
    Unreadable {
        /// The file.
        source_name: String,
        /// What the reader said.
        message: String,
    },
}

/// A telemetry file: its good rows and, with `skip_bad_rows`, the rows it skipped.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Telemetry {
    /// The rows, in file order.
    pub rows: Vec<TelemetryRow>,
    /// Rows skipped, with their reasons.
    pub skipped: Vec<BadRow>,
    /// Whether the file carried the sigma columns.
    pub has_sigmas: bool,
}

/// Reads a telemetry CSV. `system` gives the encoder ranges. Holds every row: see
/// [`for_each_row`] for a file of any length.
pub fn read_telemetry(
    reader: impl Read,
    source_name: &str,
    system: &System,
    skip_bad_rows: bool,
) -> Result<Telemetry, TelemetryError> {
    let mut rows = Vec::new();
    let read = for_each_row(
        reader,
        source_name,
        system,
        skip_bad_rows,
        usize::MAX,
        |row| {
            rows.push(row);
        },
    )?;
    Ok(Telemetry {
        rows,
        skipped: read.skipped,
        has_sigmas: read.has_sigmas,
    })
}

/// What [`for_each_row`] read besides the rows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RowsRead {
    /// Good rows handed out.
    pub rows: usize,
    /// The first skipped rows (at most the `listed` asked for), with their reasons.
    pub skipped: Vec<BadRow>,
    /// Rows skipped in all (listed or not).
    pub skipped_count: usize,
    /// Whether the file carried the sigma columns.
    pub has_sigmas: bool,
}

/// Reads a telemetry CSV row by row, handing each good row to `each` in file order (what
/// [`read_telemetry`] collects), in memory that does not grow with the rows: the rows are not
/// held, the skipped rows are listed up to `listed` and counted beyond, and the `frame_id`s
/// seen are held as runs of consecutive ids (one run for ids that count up by one, as
/// exported telemetry's do; one per id only for ids in no order).
pub fn for_each_row(
    reader: impl Read,
    source_name: &str,
    system: &System,
    skip_bad_rows: bool,
    listed: usize,
    mut each: impl FnMut(TelemetryRow),
) -> Result<RowsRead, TelemetryError> {
    let mut csv = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .flexible(true)
        .trim(csv::Trim::All)
        .has_headers(false)
        .from_reader(RecordLines::new(LineLimited::new(reader)));
    let unreadable = |e: csv::Error| TelemetryError::Unreadable {
        source_name: source_name.to_owned(),
        message: e.to_string(),
    };
    let mut header = csv::StringRecord::new();
    let read = csv.read_record(&mut header).map_err(unreadable)?;
    let header_line = header_line(&mut csv, read.then(|| header.position()), source_name)?;
    let columns = Columns::from_header(&header).map_err(|message| TelemetryError::Header {
        source_name: source_name.to_owned(),
        line: header_line,
        message,
    })?;
    let mut out = RowsRead {
        has_sigmas: columns.sigmas.is_some(),
        ..RowsRead::default()
    };
    let skip = |out: &mut RowsRead, bad: BadRow| {
        out.skipped_count += 1;
        if out.skipped.len() < listed {
            out.skipped.push(bad);
        }
    };
    let mut seen = IdRuns::default();
    let mut last_time = f64::NEG_INFINITY;
    let mut record = csv::StringRecord::new();
    loop {
        match csv.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) if e.is_io_error() => return Err(unreadable(e)), // read errors end the file
            Err(e) => {
                let line = record_line(&mut csv, e.position())
                    .unwrap_or_else(|| e.position().map_or(0, csv::Position::line));
                let bad = BadRow {
                    source_name: source_name.to_owned(),
                    line,
                    column: String::new(),
                    value: String::new(),
                    reason: format!("unreadable row: {e}"),
                };
                if skip_bad_rows {
                    skip(&mut out, bad);
                    continue;
                }
                return Err(TelemetryError::Row(bad));
            }
        }
        let Some(line) = record_line(&mut csv, record.position()) else {
            continue;
        };
        match columns.row(&record, line, source_name, system, &seen, last_time) {
            Ok(row) => {
                seen.insert(row.frame_id);
                last_time = row.time_s;
                out.rows += 1;
                each(row);
            }
            Err(bad) if skip_bad_rows => skip(&mut out, bad),
            Err(bad) => return Err(TelemetryError::Row(bad)),
        }
    }
    Ok(out)
}

/// The `frame_id`s seen, as runs of consecutive ids `start -> end` (inclusive), merged as
/// they touch: a set whose size is the number of runs, not of ids.
#[derive(Debug, Default)]
struct IdRuns(BTreeMap<u64, u64>);

impl IdRuns {
    fn contains(&self, id: u64) -> bool {
        self.0
            .range(..=id)
            .next_back()
            .is_some_and(|(_, &end)| id <= end)
    }

    /// Adds `id` (not yet in the set).
    fn insert(&mut self, id: u64) {
        let before = self
            .0
            .range(..id)
            .next_back()
            .filter(|(_, end)| end.checked_add(1) == Some(id))
            .map(|(&start, _)| start);
        let after = id
            .checked_add(1)
            .and_then(|next| self.0.get(&next).copied().map(|end| (next, end)));
        match (before, after) {
            (Some(start), Some((next, end))) => {
                self.0.remove(&next);
                self.0.insert(start, end);
            }
            (Some(start), None) => {
                self.0.insert(start, id);
            }
            (None, Some((next, end))) => {
                self.0.remove(&next);
                self.0.insert(id, end);
            }
            (None, None) => {
                self.0.insert(id, id);
            }
        }
    }
}

/// The observation of one row (see [`observations`]).
pub fn observation(r: &TelemetryRow, system: &System) -> Observation {
    let rad = |s: [f64; 3]| s.map(|v| v / ARCSEC_PER_RAD);
    let tracker_cov = covariance_from_sigmas(rad(r
        .tracker_sigma_arcsec
        .unwrap_or(system.tracker_sigma_arcsec)));
    let camera = r.camera.map(|attitude| CameraSolution {
        attitude,
        cov: r.camera_covariance(system.camera_sigma_arcsec),
    });
    Observation {
        motion: None,
        time_s: r.time_s,
        frame_id: r.frame_id,
        tracker: r.tracker,
        tracker_cov,
        // Finite: checked when read.
        angles: GimbalAngles::new(r.outer_deg.to_radians(), r.inner_deg.to_radians())
            .unwrap_or(GimbalAngles::zero()),
        camera,
    }
}

/// The line of a file's header record (`read`: the position of the first record, if any),
/// the line of the first record ([`record_line`]: the csv crate's position is where the
/// previous record ended, before any comment or blank lines); a file without one (empty, or
/// only comments and blank lines) is a header error at line 1.
pub(crate) fn header_line<R: Read>(
    csv: &mut csv::Reader<RecordLines<R>>,
    read: Option<Option<&csv::Position>>,
    source_name: &str,
) -> Result<u64, TelemetryError> {
    match read.and_then(|position| record_line(csv, position)) {
        Some(line) => Ok(line.max(1)),
        None => Err(TelemetryError::Header {
            source_name: source_name.to_owned(),
            line: 1,
            message: "the file is empty: expected a header line".into(),
        }),
    }
}

/// Where each column is.
struct Columns {
    required: [usize; 12],
    sigmas: Option<[usize; 6]>,
    cov: Option<[usize; 6]>,
    count: usize,
}

impl Columns {
    fn from_header(header: &csv::StringRecord) -> Result<Self, String> {
        let names: Vec<&str> = header.iter().collect();
        for (i, name) in names.iter().enumerate() {
            if !REQUIRED.contains(name) && !SIGMAS.contains(name) && !CAMERA_COV.contains(name) {
                return Err(format!(
                    "unknown column `{}` (column {}); expected the columns {} and optionally {} \
                     and {}",
                    echo(name),
                    i + 1,
                    REQUIRED.join(", "),
                    SIGMAS.join(", "),
                    CAMERA_COV.join(", ")
                ));
            }
            if names[..i].contains(name) {
                return Err(format!("column `{}` appears twice", echo(name)));
            }
        }
        let find = |name: &str| names.iter().position(|n| *n == name);
        let mut required = [0; 12];
        for (slot, name) in required.iter_mut().zip(REQUIRED) {
            *slot = find(name).ok_or_else(|| format!("missing required column `{name}`"))?;
        }
        let group = |names: &[&str; 6], what: &str| -> Result<Option<[usize; 6]>, String> {
            let present: Vec<Option<usize>> = names.iter().map(|n| find(n)).collect();
            if present.iter().all(Option::is_none) {
                return Ok(None);
            }
            let mut s = [0; 6];
            for ((slot, found), name) in s.iter_mut().zip(&present).zip(names) {
                *slot = found.ok_or_else(|| {
                    format!("{what} columns come all six together: missing `{name}`")
                })?;
            }
            Ok(Some(s))
        };
        Ok(Self {
            required,
            sigmas: group(&SIGMAS, "sigma")?,
            cov: group(&CAMERA_COV, "camera covariance")?,
            count: names.len(),
        })
    }

    fn row(
        &self,
        record: &csv::StringRecord,
        line: u64,
        source_name: &str,
        system: &System,
        seen: &IdRuns,
        last_time: f64,
    ) -> Result<TelemetryRow, BadRow> {
        let bad = |column: &str, value: &str, reason: String| BadRow {
            source_name: source_name.to_owned(),
            line,
            column: column.to_owned(),
            value: echo(value),
            reason,
        };
        if record.len() != self.count {
            return Err(bad(
                "",
                "",
                format!(
                    "{} fields, expected {} (one per header column)",
                    record.len(),
                    self.count
                ),
            ));
        }
        let text = |i: usize| record.get(i).unwrap_or("");
        let number = |k: usize| -> Result<f64, BadRow> {
            let (name, v) = (REQUIRED[k], text(self.required[k]));
            let x: f64 = v
                .parse()
                .map_err(|_| bad(name, v, "expected a number".into()))?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(bad(name, v, "expected a finite number".into()))
            }
        };
        let time_s = number(0)?;
        let id_text = text(self.required[1]);
        let frame_id: u64 = id_text.parse().map_err(|_| {
            bad(
                "frame_id",
                id_text,
                "expected a non-negative integer".into(),
            )
        })?;
        if seen.contains(frame_id) {
            return Err(bad("frame_id", id_text, "repeated frame_id".into()));
        }
        if time_s < last_time {
            return Err(bad(
                "time_s",
                text(self.required[0]),
                format!("time goes backwards (previous row: {last_time})"),
            ));
        }
        let quaternion = |first: usize| -> Result<UnitQuaternion<f64>, BadRow> {
            let q = [
                number(first)?,
                number(first + 1)?,
                number(first + 2)?,
                number(first + 3)?,
            ];
            let norm = Quaternion::new(q[0], q[1], q[2], q[3]).norm();
            if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                let name = &REQUIRED[first][..REQUIRED[first].len() - 1];
                return Err(bad(
                    &format!("{name}w..{name}z"),
                    &format!("({}, {}, {}, {})", q[0], q[1], q[2], q[3]),
                    format!(
                        "quaternion norm {norm} differs from 1 by more than {QUATERNION_NORM_TOLERANCE}"
                    ),
                ));
            }
            Ok(UnitQuaternion::new_normalize(Quaternion::new(
                q[0], q[1], q[2], q[3],
            )))
        };
        let tracker = Rotation::from_quaternion_unchecked(quaternion(2)?);
        let angle = |k: usize, (min, max): (f64, f64)| -> Result<f64, BadRow> {
            let a = number(k)?;
            if a < min || a > max {
                return Err(bad(
                    REQUIRED[k],
                    text(self.required[k]),
                    format!("outside the encoder range [{min}, {max}] degrees of the system file"),
                ));
            }
            Ok(a)
        };
        let outer_deg = angle(6, system.outer_range_deg)?;
        let inner_deg = angle(7, system.inner_range_deg)?;
        let camera_cells: Vec<&str> = (8..12).map(|k| text(self.required[k])).collect();
        let camera = if camera_cells.iter().all(|c| c.is_empty()) {
            None
        } else if camera_cells.iter().any(|c| c.is_empty()) {
            return Err(bad(
                "camera_qw..camera_qz",
                &camera_cells.join(","),
                "the camera columns are all empty (no solution) or all numbers".into(),
            ));
        } else {
            Some(Rotation::from_quaternion_unchecked(quaternion(8)?))
        };
        let mut camera_cov_arcsec2 = None;
        if let Some(c) = self.cov {
            let cells: Vec<&str> = c.iter().map(|&i| text(i)).collect();
            let joined = || cells.join(",");
            if cells.iter().all(|c| c.is_empty()) {
                // No covariance on this row: its sigmas (or the system's) hold.
            } else if camera.is_none() {
                return Err(bad(
                    "camera_cov_xx_arcsec2..camera_cov_zz_arcsec2",
                    &joined(),
                    "a camera covariance on a row without a camera solution".into(),
                ));
            } else {
                let mut v = [0.0; 6];
                for (k, slot) in v.iter_mut().enumerate() {
                    *slot = cells[k]
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            bad(CAMERA_COV[k], cells[k], "expected a finite number".into())
                        })?;
                }
                let m = Matrix3::new(v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5]);
                let minors = (
                    m[(0, 0)],
                    m.fixed_view::<2, 2>(0, 0).determinant(),
                    m.determinant(),
                );
                if !(minors.0 > 0.0 && minors.1 > 0.0 && minors.2 > 0.0) {
                    return Err(bad(
                        "camera_cov_xx_arcsec2..camera_cov_zz_arcsec2",
                        &joined(),
                        "expected a positive definite covariance (arcsec^2, camera axes)".into(),
                    ));
                }
                camera_cov_arcsec2 = Some(v);
            }
        }
        let (mut tracker_sigma_arcsec, mut camera_sigma_arcsec) = (None, None);
        if let Some(s) = self.sigmas {
            let mut v = [0.0; 6];
            for (k, slot) in v.iter_mut().enumerate() {
                let cell = text(s[k]);
                if k >= 3 && camera_cov_arcsec2.is_some() {
                    if !cell.is_empty() {
                        return Err(bad(
                            SIGMAS[k],
                            cell,
                            "the row gives the camera's covariance: its camera sigmas must be \
                             empty (the two could disagree)"
                                .into(),
                        ));
                    }
                    continue;
                }
                if k >= 3 && cell.is_empty() && camera.is_none() {
                    continue;
                }
                let x: f64 = cell
                    .parse()
                    .map_err(|_| bad(SIGMAS[k], cell, "expected a number".into()))?;
                if !(x.is_finite() && x > 0.0) {
                    return Err(bad(
                        SIGMAS[k],
                        cell,
                        "expected a finite sigma > 0 arcsec".into(),
                    ));
                }
                *slot = x;
            }
            tracker_sigma_arcsec = Some([v[0], v[1], v[2]]);
            if camera.is_some() && camera_cov_arcsec2.is_none() {
                camera_sigma_arcsec = Some([v[3], v[4], v[5]]);
            }
        }
        Ok(TelemetryRow {
            line,
            time_s,
            frame_id,
            tracker,
            outer_deg,
            inner_deg,
            camera,
            tracker_sigma_arcsec,
            camera_sigma_arcsec,
            camera_cov_arcsec2,
        })
    }
}

/// The calibration observations of telemetry rows; rows without sigmas take the system's.
pub fn observations(rows: &[TelemetryRow], system: &System) -> Vec<Observation> {
    rows.iter().map(|r| observation(r, system)).collect()
}

/// Which optional column groups a written telemetry file has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WrittenColumns {
    /// The six sigma columns (tracker and camera).
    pub sigmas: bool,
    /// The six camera covariance columns. A row with a covariance is written with it and
    /// empty camera sigmas; without these columns its camera sigmas are the square roots of
    /// its covariance's diagonal (the correlations are then lost, never the sigmas).
    pub camera_cov: bool,
}

/// Writes rows as a telemetry CSV: with the sigma columns when every row has tracker sigmas,
/// with the camera covariance columns when a row has a covariance. The text is that of
/// [`TelemetryWriter`] with the same [`WrittenColumns`].
pub fn write_telemetry(rows: &[TelemetryRow], comment: &str) -> String {
    let columns = WrittenColumns {
        sigmas: !rows.is_empty() && rows.iter().all(|r| r.tracker_sigma_arcsec.is_some()),
        camera_cov: rows.iter().any(|r| r.camera_cov_arcsec2.is_some()),
    };
    let mut out = String::new();
    push_header(&mut out, comment, columns);
    for r in rows {
        push_row(&mut out, r, columns);
    }
    out
}

/// Writes a telemetry CSV row by row, holding one row at a time: the streaming form of
/// [`write_telemetry`], which writes the same text.
///
/// Whether the file has the sigma columns is decided up front (`write_telemetry` decides it
/// from the rows: every row has tracker sigmas, and there is at least one row). A row without
/// tracker sigmas in a file with the sigma columns is written with zero tracker sigmas, which
/// the reader refuses, as `write_telemetry` would never produce.
#[derive(Debug)]
pub struct TelemetryWriter<W: Write> {
    out: W,
    columns: WrittenColumns,
    line: String,
    rows: u64,
}

impl<W: Write> TelemetryWriter<W> {
    /// Starts a file: writes the comment (each line as `# line`) and the header, with the
    /// sigma columns when `with_sigmas` and without the camera covariance columns.
    pub fn new(out: W, comment: &str, with_sigmas: bool) -> io::Result<Self> {
        Self::with_columns(
            out,
            comment,
            WrittenColumns {
                sigmas: with_sigmas,
                camera_cov: false,
            },
        )
    }

    /// Starts a file with the optional column groups of `columns`.
    pub fn with_columns(mut out: W, comment: &str, columns: WrittenColumns) -> io::Result<Self> {
        let mut line = String::new();
        push_header(&mut line, comment, columns);
        out.write_all(line.as_bytes())?;
        Ok(Self {
            out,
            columns,
            line,
            rows: 0,
        })
    }

    /// Writes one row.
    pub fn write_row(&mut self, row: &TelemetryRow) -> io::Result<()> {
        self.line.clear();
        push_row(&mut self.line, row, self.columns);
        self.out.write_all(self.line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// The rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the output and hands it back.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// The comment lines and the header line.
fn push_header(out: &mut String, comment: &str, columns: WrittenColumns) {
    for line in comment.lines() {
        out.push_str("# ");
        out.push_str(line);
        out.push('\n');
    }
    out.push_str(&REQUIRED.join(","));
    if columns.sigmas {
        out.push(',');
        out.push_str(&SIGMAS.join(","));
    }
    if columns.camera_cov {
        out.push(',');
        out.push_str(&CAMERA_COV.join(","));
    }
    out.push('\n');
}

/// One row's line: numbers in Rust's shortest round-trip formatting (`{}`), empty cells for
/// a missing camera solution or camera sigmas.
fn push_row(out: &mut String, r: &TelemetryRow, columns: WrittenColumns) {
    // Writing into a String cannot fail.
    let t = r.tracker.to_wxyz();
    let _ = write!(
        out,
        "{},{},{},{},{},{},{},{}",
        r.time_s, r.frame_id, t[0], t[1], t[2], t[3], r.outer_deg, r.inner_deg
    );
    match r.camera {
        Some(c) => {
            let q = c.to_wxyz();
            let _ = write!(out, ",{},{},{},{}", q[0], q[1], q[2], q[3]);
        }
        None => out.push_str(",,,,"),
    }
    let cov = r.camera.and(r.camera_cov_arcsec2);
    if columns.sigmas {
        let s = r.tracker_sigma_arcsec.unwrap_or([0.0; 3]);
        let _ = write!(out, ",{},{},{}", s[0], s[1], s[2]);
        let camera_sigma = match cov {
            Some(_) if columns.camera_cov => None,
            Some(c) => Some([c[0], c[3], c[5]].map(f64::sqrt)),
            None => r.camera.and(r.camera_sigma_arcsec),
        };
        match camera_sigma {
            Some(s) => {
                let _ = write!(out, ",{},{},{}", s[0], s[1], s[2]);
            }
            None => out.push_str(",,,"),
        }
    }
    if columns.camera_cov {
        match cov {
            Some(c) => {
                let _ = write!(
                    out,
                    ",{},{},{},{},{},{}",
                    c[0], c[1], c[2], c[3], c[4], c[5]
                );
            }
            None => out.push_str(",,,,,,"),
        }
    }
    out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn system() -> System {
        System::parse(
            "(tracker_to_body: (1.0, 0.0, 0.0, 0.0), body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0), inner_range_deg: (-90.0, 90.0))",
            "s.ron",
        )
        .unwrap()
    }

    const GOOD: &str = "# a comment\n\
time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,camera_qw,camera_qx,camera_qy,camera_qz\n\
0.0,1,1,0,0,0,10,20,1,0,0,0\n\
1.0,2,0.7071067811865476,0.7071067811865476,0,0,-10,5,,,,\n\
2.0,3,1,0,0,0.0001,0,0,0.7071067811865476,0,0.7071067811865476,0\n";

    #[test]
    fn reads_good_rows_and_empty_camera() {
        let t = read_telemetry(GOOD.as_bytes(), "t.csv", &system(), false).unwrap();
        assert_eq!(t.rows.len(), 3);
        assert!(t.rows[1].camera.is_none());
        assert_eq!(t.rows[0].line, 3);
        // The third tracker quaternion has norm 1 + 5e-9 and is renormalised.
        assert!((t.rows[2].tracker.quaternion().norm() - 1.0).abs() < 1e-15);
        let again = read_telemetry(
            write_telemetry(&t.rows, "x").as_bytes(),
            "w.csv",
            &system(),
            false,
        )
        .unwrap();
        for (a, b) in t.rows.iter().zip(&again.rows) {
            // Shortest round-trip float formatting: exact.
            assert_eq!(a.tracker, b.tracker);
            assert_eq!(a.camera, b.camera);
            assert_eq!((a.outer_deg, a.inner_deg), (b.outer_deg, b.inner_deg));
        }
    }

    #[test]
    fn the_streaming_writer_writes_the_text_of_write_telemetry() {
        let mut rows = read_telemetry(GOOD.as_bytes(), "t.csv", &system(), false)
            .unwrap()
            .rows;
        let mut first_lines = Vec::new();
        for with_sigmas in [false, true] {
            if with_sigmas {
                for r in &mut rows {
                    r.tracker_sigma_arcsec = Some([2.0, 2.5, 15.0]);
                    r.camera_sigma_arcsec = r.camera.map(|_| [1.0, 1e-3, 30.0]);
                }
            }
            let text = write_telemetry(&rows, "two\nlines");
            let mut w = TelemetryWriter::new(Vec::new(), "two\nlines", with_sigmas).unwrap();
            for r in &rows {
                w.write_row(r).unwrap();
            }
            assert_eq!(w.rows(), 3);
            assert_eq!(String::from_utf8(w.finish().unwrap()).unwrap(), text);
            let lines: Vec<&str> = text.lines().collect();
            assert_eq!(lines.len(), 6);
            first_lines.push((
                lines[1].to_owned(),
                lines[2].to_owned(),
                lines[3].to_owned(),
            ));
        }
        // The format itself: shortest round-trip numbers, empty camera cells without a solution.
        assert_eq!(
            first_lines[0],
            (
                "# lines".to_owned(),
                "time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,camera_qw,camera_qx,camera_qy,camera_qz".to_owned(),
                "0,1,1,0,0,0,10,20,1,0,0,0".to_owned()
            )
        );
        assert!(first_lines[1].1.ends_with(",camera_sigma_roll_arcsec"));
        assert_eq!(
            first_lines[1].2,
            "0,1,1,0,0,0,10,20,1,0,0,0,2,2.5,15,1,0.001,30"
        );
        let again = write_telemetry(&rows, "");
        assert_eq!(
            again.lines().nth(2),
            Some("1,2,0.7071067811865476,0.7071067811865476,0,0,-10,5,,,,,2,2.5,15,,,")
        );
    }

    /// A row's camera covariance (arcsec^2, camera axes, correlations included) travels
    /// through the file exactly and becomes the observation's covariance (rad^2); rows
    /// without it keep their sigmas; a file without the covariance columns keeps the sigmas
    /// (square roots of the diagonal), never the system's default.
    #[test]
    fn the_camera_covariance_columns_round_trip_into_the_observations() {
        let mut rows = read_telemetry(GOOD.as_bytes(), "t.csv", &system(), false)
            .unwrap()
            .rows;
        // Strongly correlated x-roll, as QUEST gives for a few close stars.
        let cov = [4.0, -0.5, 20.0, 2.25, 3.0, 900.0];
        for r in &mut rows {
            r.tracker_sigma_arcsec = Some([2.0, 2.5, 15.0]);
            r.camera_sigma_arcsec = r.camera.map(|_| [1.0, 1.5, 30.0]);
        }
        rows[0].camera_sigma_arcsec = None;
        rows[0].camera_cov_arcsec2 = Some(cov);
        let text = write_telemetry(&rows, "");
        assert!(
            text.lines()
                .next()
                .unwrap()
                .ends_with(",camera_cov_zz_arcsec2")
        );
        let back = read_telemetry(text.as_bytes(), "w.csv", &system(), false).unwrap();
        assert_eq!(back.rows[0].camera_cov_arcsec2, Some(cov));
        assert_eq!(back.rows[0].camera_sigma_arcsec, None);
        assert_eq!(back.rows[2].camera_cov_arcsec2, None);
        assert_eq!(back.rows[2].camera_sigma_arcsec, Some([1.0, 1.5, 30.0]));
        let obs = observations(&back.rows, &system());
        let rad2 = ARCSEC_PER_RAD * ARCSEC_PER_RAD;
        let m = obs[0].camera.unwrap().cov * rad2;
        let expected = Matrix3::new(4.0, -0.5, 20.0, -0.5, 2.25, 3.0, 20.0, 3.0, 900.0);
        assert!((m - expected).norm() < 1e-9, "{m}");
        let m2 = obs[2].camera.unwrap().cov * rad2;
        assert!(
            (m2 - Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 2.25, 900.0))).norm() < 1e-9
        );
        // Without the covariance columns (a writer that does not have them): the sigmas.
        let mut w = TelemetryWriter::new(Vec::new(), "", true).unwrap();
        for r in &rows {
            w.write_row(r).unwrap();
        }
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let back = read_telemetry(text.as_bytes(), "n.csv", &system(), false).unwrap();
        assert_eq!(back.rows[0].camera_sigma_arcsec, Some([2.0, 1.5, 30.0]));
    }

    #[test]
    fn a_bad_camera_covariance_is_refused_naming_its_columns() {
        let header = "time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,camera_qw,camera_qx,camera_qy,camera_qz,tracker_sigma_x_arcsec,tracker_sigma_y_arcsec,tracker_sigma_roll_arcsec,camera_sigma_x_arcsec,camera_sigma_y_arcsec,camera_sigma_roll_arcsec,camera_cov_xx_arcsec2,camera_cov_xy_arcsec2,camera_cov_xz_arcsec2,camera_cov_yy_arcsec2,camera_cov_yz_arcsec2,camera_cov_zz_arcsec2";
        let read = |row: &str| {
            read_telemetry(
                format!("{header}\n{row}\n").as_bytes(),
                "c.csv",
                &system(),
                false,
            )
        };
        let good = "0,1,1,0,0,0,10,20,1,0,0,0,2,2,15,,,,4,1,0,4,0,900";
        assert!(read(good).is_ok());
        let refused = |row: &str, column: &str, words: &str| match read(row) {
            Err(TelemetryError::Row(b)) => {
                assert_eq!((b.line, b.column.as_str()), (2, column), "{b}");
                assert!(b.reason.contains(words), "{b}");
            }
            other => panic!("{row}: {other:?}"),
        };
        // |xy| > sqrt(xx yy): not positive definite.
        refused(
            "0,1,1,0,0,0,10,20,1,0,0,0,2,2,15,,,,4,5,0,4,0,900",
            "camera_cov_xx_arcsec2..camera_cov_zz_arcsec2",
            "positive definite",
        );
        refused(
            "0,1,1,0,0,0,10,20,1,0,0,0,2,2,15,,,,4,1,0,4,0,-900",
            "camera_cov_xx_arcsec2..camera_cov_zz_arcsec2",
            "positive definite",
        );
        refused(
            "0,1,1,0,0,0,10,20,1,0,0,0,2,2,15,,,,4,1,x,4,0,900",
            "camera_cov_xz_arcsec2",
            "finite number",
        );
        // Sigmas and covariance on one row could disagree.
        refused(
            "0,1,1,0,0,0,10,20,1,0,0,0,2,2,15,1,1,1,4,1,0,4,0,900",
            "camera_sigma_x_arcsec",
            "must be empty",
        );
        // A covariance without a camera solution.
        refused(
            "0,1,1,0,0,0,10,20,,,,,2,2,15,,,,4,1,0,4,0,900",
            "camera_cov_xx_arcsec2..camera_cov_zz_arcsec2",
            "without a camera solution",
        );
        // The six come together.
        let partial = header.replace(",camera_cov_zz_arcsec2", "");
        match read_telemetry(format!("{partial}\n").as_bytes(), "p.csv", &system(), false) {
            Err(TelemetryError::Header { message, .. }) => {
                assert!(message.contains("camera_cov_zz_arcsec2"), "{message}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn column_order_is_free() {
        let reordered = "frame_id,time_s,inner_deg,outer_deg,camera_qw,camera_qx,camera_qy,camera_qz,tracker_qw,tracker_qx,tracker_qy,tracker_qz\n\
1,0.0,20,10,1,0,0,0,1,0,0,0\n";
        let t = read_telemetry(reordered.as_bytes(), "t.csv", &system(), false).unwrap();
        assert_eq!((t.rows[0].outer_deg, t.rows[0].inner_deg), (10.0, 20.0));
    }

    fn bad(row: &str) -> BadRow {
        let text = GOOD.replace(
            "2.0,3,1,0,0,0.0001,0,0,0.7071067811865476,0,0.7071067811865476,0",
            row,
        );
        match read_telemetry(text.as_bytes(), "t.csv", &system(), false) {
            Err(TelemetryError::Row(b)) => b,
            other => panic!("expected a bad row for {row:?}, got {other:?}"),
        }
    }

    #[test]
    fn bad_rows_name_line_column_and_value() {
        let b = bad("2.0,3,1,0,0,0,0,0,1,0,0");
        assert_eq!(b.line, 5);
        assert!(b.reason.contains("fields"), "{b}");
        let b = bad("2.0,3,1,0,0,0,abc,0,1,0,0,0");
        assert_eq!((b.column.as_str(), b.value.as_str()), ("outer_deg", "abc"));
        let b = bad("2.0,3,1.01,0,0,0,0,0,1,0,0,0");
        assert!(b.reason.contains("norm"), "{b}");
        let b = bad("2.0,3,1,0,0,0,0,95,1,0,0,0");
        assert_eq!(b.column, "inner_deg");
        let b = bad("2.0,2,1,0,0,0,0,0,1,0,0,0");
        assert!(b.reason.contains("repeated"), "{b}");
        let b = bad("0.5,3,1,0,0,0,0,0,1,0,0,0");
        assert!(b.reason.contains("backwards"), "{b}");
        let b = bad("2.0,3,1,0,0,0,0,0,1,,0,0");
        assert!(b.column.starts_with("camera"), "{b}");
        let b = bad("2.0,3,1,0,0,0,NaN,0,1,0,0,0");
        assert!(b.reason.contains("finite"), "{b}");
        assert!(
            b.to_string()
                .starts_with("t.csv:5: column `outer_deg`: value `NaN`"),
            "{b}"
        );
    }

    #[test]
    fn skip_bad_rows_lists_every_skipped_row() {
        let text = format!("{GOOD}3.0,4,1,0,0,0,x,0,,,,\n4.0,5,1,0,0,0,0,0,,,,\n5.0,6,1,0\n");
        let t = read_telemetry(text.as_bytes(), "t.csv", &system(), true).unwrap();
        assert_eq!(t.rows.len(), 4);
        assert_eq!(t.skipped.len(), 2);
        assert_eq!(t.skipped[0].line, 6);
        assert_eq!(t.skipped[1].line, 8);
    }

    #[test]
    fn a_row_after_comment_or_blank_lines_names_its_own_line() {
        // The csv crate positions a record where the previous one ended: before the fix the
        // header (after the comment on line 1) was named line 1 and the bad row line 5 (the
        // comment before it).
        let text = GOOD.replace("inner_deg,", "inner_dg,");
        match read_telemetry(text.as_bytes(), "t.csv", &system(), false) {
            Err(TelemetryError::Header { line, .. }) => assert_eq!(line, 2),
            other => panic!("{other:?}"),
        }
        let text = format!("{GOOD}# a comment\n\n\r\n# another\n3.0,4,1,0,0,0,x,0,,,,\n");
        match read_telemetry(text.as_bytes(), "t.csv", &system(), false) {
            Err(TelemetryError::Row(b)) => assert_eq!((b.line, b.value.as_str()), (10, "x")),
            other => panic!("{other:?}"),
        }
        let t = read_telemetry(text.as_bytes(), "t.csv", &system(), true).unwrap();
        assert_eq!(t.skipped[0].line, 10);
        assert_eq!(t.rows.iter().map(|r| r.line).collect::<Vec<_>>(), [3, 4, 5]);
        // A last comment line without a line end is no row (the csv crate makes an empty
        // record of it: before the fix "1 fields, expected 12").
        let t = read_telemetry(format!("{GOOD}# end").as_bytes(), "t.csv", &system(), false);
        assert_eq!(t.unwrap().rows.len(), 3);
    }

    #[test]
    fn header_errors() {
        let e = read_telemetry("".as_bytes(), "t.csv", &system(), false).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let text = GOOD.replace("inner_deg,", "inner_dg,");
        let e = read_telemetry(text.as_bytes(), "t.csv", &system(), false).unwrap_err();
        assert!(e.to_string().contains("inner_dg"), "{e}");
    }
}
