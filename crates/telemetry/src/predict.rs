//! Predicting camera attitudes from a calibration: what `boresight predict` runs.
//!
//! For each telemetry row (tracker attitude and encoder angles; the camera columns are
//! ignored) the calibrated model gives `A4 = M C4(beta) N C3(alpha) B C2 C1 A0`. The output
//! CSV has the columns `frame_id, camera_qw, camera_qx, camera_qy, camera_qz,
//! boresight_sigma_arcsec, roll_sigma_arcsec, model_boresight_sigma_arcsec,
//! model_roll_sigma_arcsec`: the predicted ICRS to camera attitude, scalar first with
//! `w >= 0`, `v_camera = R(q) v_icrs`; the 1-sigma of its error against the true camera
//! across the optical axis (`sqrt(var_x + var_y)`) and about it, from the calibration's
//! parameter covariance, the row's tracker covariance and the gimbal jitter the calibration
//! found ([`boresight_calib::PredictionUncertainty`]); and the calibration's part of those
//! alone (the error against what a perfect calibration predicts from the same row). A sigma
//! is empty when it is not known (a deficient calibration; the roll of the paper's model,
//! which does not estimate it).
//!
//! A last column, `outside_range_deg`, says how far the row's gimbal angles lie beyond those
//! the calibration's used frames covered (`CalibrationFile::gimbal_range`: the larger of the
//! outer and inner axes' distances on the circle, degrees, 0 within the range): a prediction
//! there extrapolates the fitted model. It is empty when the calibration file has no range
//! (written before it was recorded). [`RangeCount`] counts the rows beyond
//! [`crate::calibration::RANGE_MARGIN_DEG`] and says so in one line; the rows are marked,
//! never dropped.

use std::io::Read;

use boresight_calib::covariance_from_sigmas;
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation};

use nalgebra::Matrix3;

use crate::calibration::{Calibration, GimbalRange, RANGE_MARGIN_DEG};
use crate::streams::{QueryTimes, SkipReason, Streams, TimeOffsets};
use crate::system::System;
use crate::telemetry::TelemetryRow;

/// The mounts of the system file and of the calibration may differ by this much (rotation
/// angle, radians): both are read from text, so they agree to rounding when they are the same.
pub const MOUNT_TOLERANCE_RAD: f64 = 1e-8;

/// The header of a predictions file.
pub const PREDICTION_COLUMNS: [&str; 10] = [
    "frame_id",
    "camera_qw",
    "camera_qx",
    "camera_qy",
    "camera_qz",
    "boresight_sigma_arcsec",
    "roll_sigma_arcsec",
    "model_boresight_sigma_arcsec",
    "model_roll_sigma_arcsec",
    "outside_range_deg",
];

/// The columns of a predictions file without sigmas (as written before they were added).
const ATTITUDE_COLUMNS: usize = 5;

/// The columns of a predictions file with sigmas but without `outside_range_deg` (as written
/// before it was added).
const SIGMA_COLUMNS: usize = 9;

/// One predicted camera attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// The row's `frame_id`.
    pub frame_id: u64,
    /// The predicted camera attitude.
    pub camera: Rotation<Icrs, Camera>,
    /// 1-sigma of its error across the optical axis, arcsec, when known.
    pub boresight_sigma_arcsec: Option<f64>,
    /// 1-sigma of its roll error, arcsec, when known.
    pub roll_sigma_arcsec: Option<f64>,
    /// The calibration's part of the boresight 1-sigma, arcsec, when known.
    pub model_boresight_sigma_arcsec: Option<f64>,
    /// The calibration's part of the roll 1-sigma, arcsec, when known.
    pub model_roll_sigma_arcsec: Option<f64>,
    /// How far the row's gimbal angles lie beyond the calibrated range, degrees (0 within
    /// it; [`GimbalRange::outside_deg`]); `None` when the calibration has no range.
    pub outside_range_deg: Option<f64>,
}

impl Prediction {
    /// Whether the row counts as outside the calibrated range (more than
    /// [`RANGE_MARGIN_DEG`] beyond it); `None` when the calibration has no range.
    pub fn extrapolated(&self) -> Option<bool> {
        self.outside_range_deg.map(GimbalRange::is_outside)
    }
}

/// How many predictions lie outside the calibrated gimbal range (more than
/// [`RANGE_MARGIN_DEG`] beyond it), for the one line `predict` prints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeCount {
    /// The calibration's range; `None` for a file written before it was recorded.
    pub range: Option<GimbalRange>,
    /// Predictions outside it.
    pub outside: usize,
    /// Predictions counted.
    pub predicted: usize,
}

impl RangeCount {
    /// Counts `predictions` against the range of `calibration`.
    pub fn of<'a>(
        calibration: &Calibration,
        predictions: impl IntoIterator<Item = &'a Prediction>,
    ) -> Self {
        let (mut outside, mut predicted) = (0, 0);
        for p in predictions {
            predicted += 1;
            outside += usize::from(p.extrapolated() == Some(true));
        }
        Self {
            range: calibration.file.gimbal_range,
            outside,
            predicted,
        }
    }

    /// The line to tell the user, `None` when every row is inside: how many rows are outside
    /// and the range, or that the calibration `calibration_name` has no range.
    pub fn message(&self, calibration_name: &str) -> Option<String> {
        let Some(r) = &self.range else {
            return Some(format!(
                "{calibration_name} has no calibrated gimbal range (written before it \
                 was recorded): outside_range_deg is empty; calibrate again to have it"
            ));
        };
        (self.outside > 0).then(|| {
            format!(
                "{} of {} rows outside the calibrated gimbal range outer [{:.3}, {:.3}] deg, \
                 inner [{:.3}, {:.3}] deg (by more than {RANGE_MARGIN_DEG} deg): extrapolated, see \
                 outside_range_deg",
                self.outside,
                self.predicted,
                r.outer_deg.0,
                r.outer_deg.1,
                r.inner_deg.0,
                r.inner_deg.1
            )
        })
    }
}

/// Why predictions could not be made or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PredictError {
    /// The system file's mounts are not those the calibration was fitted with.
    #[error(
        "{system}: `{mount}` differs by {angle_arcsec:.3} arcsec from the one the calibration \
         {calibration} was fitted with; predict with the same system file"
    )]
    MountsDiffer {
        /// The calibration file.
        calibration: String,
        /// The system file.
        system: String,
        /// Which mount.
        mount: &'static str,
        /// The angle between the two, arcsec.
        angle_arcsec: f64,
    },
    /// The calibration's tracker time offset reaches beyond the rows the streams were read
    /// for.
    #[error(
        "{calibration}: the tracker time offset of {offset_ms:.3} ms is beyond the {held_s} s \
         around each query that the streams were read for; raise max_time_offset_s in {system}"
    )]
    OffsetBeyondStreams {
        /// The calibration file.
        calibration: String,
        /// The system file.
        system: String,
        /// The offset, ms.
        offset_ms: f64,
        /// How far around each query the streams were held, seconds.
        held_s: f64,
    },
    /// A predictions file could not be read.
    #[error("{source_name}:{line}: {message}")]
    Read {
        /// The file.
        source_name: String,
        /// 1-based line.
        line: u64,
        /// What was wrong.
        message: String,
    },
}

/// Predicts the camera attitude of every row. `calibration_name` and `system_name` name the
/// files in errors.
pub fn predict(
    calibration: &Calibration,
    calibration_name: &str,
    system: &System,
    system_name: &str,
    rows: &[TelemetryRow],
) -> Result<Vec<Prediction>, PredictError> {
    check_mounts(calibration, calibration_name, system, system_name)?;
    let uncertainty = calibration.uncertainty();
    Ok(rows
        .iter()
        .map(|r| {
            // Finite: checked when the row was read.
            let angles = GimbalAngles::new(r.outer_deg.to_radians(), r.inner_deg.to_radians())
                .unwrap_or(GimbalAngles::zero());
            let tracker_cov = covariance_from_sigmas(
                r.tracker_sigma_arcsec
                    .unwrap_or(system.tracker_sigma_arcsec)
                    .map(|s| s / ARCSEC_PER_RAD),
            );
            let camera = calibration
                .model
                .predict_true(&r.tracker, &angles, r.time_s, None);
            at_pose(
                calibration,
                uncertainty.as_ref(),
                r.frame_id,
                camera,
                &tracker_cov,
                &angles,
                r.time_s,
            )
        })
        .collect())
}

/// Refuses a system file whose mounts are not the calibration's.
fn check_mounts(
    calibration: &Calibration,
    calibration_name: &str,
    system: &System,
    system_name: &str,
) -> Result<(), PredictError> {
    let (a, b) = (&calibration.model.mounts, &system.mounts);
    for (mount, angle) in [
        (
            "tracker_to_body",
            a.tracker_to_body.angle_to(&b.tracker_to_body),
        ),
        (
            "body_to_gimbal_base",
            a.body_to_gimbal_base.angle_to(&b.body_to_gimbal_base),
        ),
    ] {
        if angle > MOUNT_TOLERANCE_RAD {
            return Err(PredictError::MountsDiffer {
                calibration: calibration_name.to_owned(),
                system: system_name.to_owned(),
                mount,
                angle_arcsec: angle * ARCSEC_PER_RAD,
            });
        }
    }
    Ok(())
}

/// A prediction with its sigmas at a pose, and its distance beyond the calibrated range.
fn at_pose(
    calibration: &Calibration,
    uncertainty: Option<&boresight_calib::PredictionUncertainty>,
    frame_id: u64,
    camera: Rotation<Icrs, Camera>,
    tracker_cov: &Matrix3<f64>,
    angles: &GimbalAngles,
    time_s: f64,
) -> Prediction {
    // Through radians and back: an edge comes out within 1e-14 degree, which
    // `outside_deg` writes as 0.
    let outside_range_deg = calibration
        .file
        .gimbal_range
        .map(|g| g.outside_deg(angles.outer().to_degrees(), angles.inner().to_degrees()));
    let sigma = uncertainty.map(|u| {
        calibration
            .model
            .prediction_covariance(u, tracker_cov, angles, time_s)
    });
    Prediction {
        frame_id,
        camera,
        boresight_sigma_arcsec: sigma.map(|c| c.boresight_sigma() * ARCSEC_PER_RAD),
        roll_sigma_arcsec: sigma
            .and_then(|c| c.roll_sigma())
            .map(|s| s * ARCSEC_PER_RAD),
        model_boresight_sigma_arcsec: sigma.map(|c| c.model_boresight_sigma() * ARCSEC_PER_RAD),
        model_roll_sigma_arcsec: sigma
            .and_then(|c| c.model_roll_sigma())
            .map(|s| s * ARCSEC_PER_RAD),
        outside_range_deg,
    }
}

/// One query of `predict --times`: the prediction at its instant, or why there is none.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedPrediction {
    /// The query's `time` cell as written.
    pub time: String,
    /// Its `frame_id`, when the query file has the column.
    pub frame_id: Option<u64>,
    /// Its line in the query file.
    pub line: u64,
    /// The prediction (its `frame_id` is the query's, or its index from 0), or the reason the
    /// streams could not be interpolated there.
    pub prediction: Result<Prediction, SkipReason>,
}

/// Predicts the camera's true geometric attitude at each query instant from the tracker and
/// encoders interpolated there (the tracker at its stamp for the instant, the instant minus
/// the calibration's tracker time offset; aberration-corrected as the system file says, when a velocity
/// stream is given), one per query in the query file's order.
pub fn predict_at_times(
    calibration: &Calibration,
    calibration_name: &str,
    system: &System,
    system_name: &str,
    streams: &Streams,
    queries: &QueryTimes,
) -> Result<Vec<TimedPrediction>, PredictError> {
    check_mounts(calibration, calibration_name, system, system_name)?;
    let uncertainty = calibration.uncertainty();
    // The tracker read at its own stamp for the instant (not moved to first order): the
    // model then has no tracker offset left to apply.
    let tracker_offset_s = calibration.model.values.tracker_time_offset_s;
    if let Err((_, held_s)) = streams.check_offsets(&TimeOffsets {
        camera_s: 0.0,
        tracker_s: tracker_offset_s,
    }) {
        return Err(PredictError::OffsetBeyondStreams {
            calibration: calibration_name.to_owned(),
            system: system_name.to_owned(),
            offset_ms: tracker_offset_s * 1e3,
            held_s,
        });
    }
    let mut model = calibration.model;
    model.values.tracker_time_offset_s = 0.0;
    Ok(queries
        .times
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let frame_id = queries
                .frame_ids
                .as_ref()
                .and_then(|ids| ids.get(k).copied());
            let prediction = streams
                .sample_shifted(system, t, tracker_offset_s)
                .map(|s| {
                    let camera = model.predict_true(&s.tracker, &s.angles, t, Some(&s.motion));
                    at_pose(
                        calibration,
                        uncertainty.as_ref(),
                        frame_id.unwrap_or(k as u64),
                        camera,
                        &s.tracker_cov,
                        &s.angles,
                        t,
                    )
                });
            TimedPrediction {
                time: queries.text.get(k).cloned().unwrap_or_default(),
                frame_id,
                line: queries.lines.get(k).copied().unwrap_or(0),
                prediction,
            }
        })
        .collect())
}

/// The predictions at query times as CSV: `time` (as given), `frame_id` when the queries have
/// it, then the columns of [`write_predictions`] after `frame_id`; a query the streams do not
/// cover has empty cells. A `time` with a comma or quote is quoted.
pub fn write_timed_predictions(predictions: &[TimedPrediction]) -> String {
    let with_ids = predictions.iter().any(|p| p.frame_id.is_some());
    let mut out = String::from("time");
    if with_ids {
        out.push_str(",frame_id");
    }
    for c in &PREDICTION_COLUMNS[1..] {
        out.push(',');
        out.push_str(c);
    }
    out.push('\n');
    for p in predictions {
        if p.time.contains([',', '"', '\n']) {
            out.push_str(&format!("\"{}\"", p.time.replace('"', "\"\"")));
        } else {
            out.push_str(&p.time);
        }
        if with_ids {
            out.push(',');
            out.push_str(&p.frame_id.map_or(String::new(), |v| v.to_string()));
        }
        match &p.prediction {
            Ok(p) => out.push_str(&after_frame_id(p)),
            Err(_) => out.push_str(&",".repeat(PREDICTION_COLUMNS.len() - 1)),
        }
        out.push('\n');
    }
    out
}

/// The predictions as CSV text, with a header.
pub fn write_predictions(predictions: &[Prediction]) -> String {
    let mut out = PREDICTION_COLUMNS.join(",");
    out.push('\n');
    for p in predictions {
        out.push_str(&format!("{}{}\n", p.frame_id, after_frame_id(p)));
    }
    out
}

/// The cells of a prediction after its `frame_id`, each after a comma (an unknown value empty).
fn after_frame_id(p: &Prediction) -> String {
    let q = p.camera.to_wxyz();
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    format!(
        ",{},{},{},{},{},{},{},{},{}",
        q[0],
        q[1],
        q[2],
        q[3],
        opt(p.boresight_sigma_arcsec),
        opt(p.roll_sigma_arcsec),
        opt(p.model_boresight_sigma_arcsec),
        opt(p.model_roll_sigma_arcsec),
        opt(p.outside_range_deg)
    )
}

/// Reads a predictions file (as written by [`write_predictions`]).
pub fn read_predictions(
    reader: impl Read,
    source_name: &str,
) -> Result<Vec<Prediction>, PredictError> {
    let fail = |line: u64, message: String| PredictError::Read {
        source_name: source_name.to_owned(),
        line,
        message,
    };
    let mut csv = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(
        crate::limits::RecordLines::new(crate::limits::LineLimited::new(reader)),
    );
    let header = csv.headers().map_err(|e| fail(1, e.to_string()))?.clone();
    // `predict --times` writes the query's `time` first; it is read past (the frame id is
    // what the truth is matched on).
    let skip = usize::from(header.get(0) == Some("time"));
    // The columns of the file: all, or those of a file written before the later ones.
    let Some(columns) = [PREDICTION_COLUMNS.len(), SIGMA_COLUMNS, ATTITUDE_COLUMNS]
        .into_iter()
        .find(|&n| {
            header
                .iter()
                .skip(skip)
                .eq(PREDICTION_COLUMNS[..n].iter().copied())
        })
    else {
        return Err(fail(
            1,
            format!(
                "expected the header {} (outside_range_deg, or it and the four sigma columns, \
                 may be absent; `time` may come first, as `predict --times` writes it when the \
                 queries have a frame_id)",
                PREDICTION_COLUMNS.join(",")
            ),
        ));
    };
    let mut out = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        // Each record named by its own first line (the csv crate's position is where the
        // previous record ended: a blank line before a row would be named instead).
        match csv.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                let line = crate::limits::record_line(&mut csv, e.position()).unwrap_or(0);
                return Err(fail(line, e.to_string()));
            }
        }
        let Some(line) = crate::limits::record_line(&mut csv, record.position()) else {
            continue;
        };
        let cell = |i: usize| record.get(i + skip).unwrap_or("");
        let echo = |i: usize| crate::limits::echo(cell(i));
        let frame_id: u64 = cell(0)
            .parse()
            .map_err(|_| fail(line, format!("frame_id `{}`: expected an integer", echo(0))))?;
        let mut q = [0.0; 4];
        for (k, slot) in q.iter_mut().enumerate() {
            *slot = cell(k + 1).parse().map_err(|_| {
                fail(
                    line,
                    format!(
                        "{} `{}`: expected a number",
                        PREDICTION_COLUMNS[k + 1],
                        echo(k + 1)
                    ),
                )
            })?;
        }
        let camera =
            Rotation::from_wxyz(q).map_err(|e| fail(line, format!("camera_qw..camera_qz: {e}")))?;
        // A sigma or a distance: a non-negative number or nothing.
        let sigma = |k: usize| -> Result<Option<f64>, PredictError> {
            let v = cell(k);
            if k >= columns || v.is_empty() {
                return Ok(None);
            }
            match v.parse::<f64>() {
                Ok(s) if s.is_finite() && s >= 0.0 => Ok(Some(s)),
                _ => Err(fail(
                    line,
                    format!(
                        "{} `{}`: expected a non-negative number or nothing",
                        PREDICTION_COLUMNS[k],
                        echo(k)
                    ),
                )),
            }
        };
        out.push(Prediction {
            frame_id,
            camera,
            boresight_sigma_arcsec: sigma(5)?,
            roll_sigma_arcsec: sigma(6)?,
            model_boresight_sigma_arcsec: sigma(7)?,
            model_roll_sigma_arcsec: sigma(8)?,
            outside_range_deg: sigma(9)?,
        });
    }
    Ok(out)
}
