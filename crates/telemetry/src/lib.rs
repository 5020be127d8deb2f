//! File formats and the calibration of real telemetry.
//!
//! # Primer
//!
//! - [`system::System`]: the system file (RON) with the known mounts `C1`, `C2`, the encoder
//!   ranges and default sigmas.
//! - [`telemetry::read_telemetry`]: the telemetry CSV, one row per frame, into
//!   [`telemetry::TelemetryRow`]s; bad rows are errors naming file, line, column and value, or
//!   are skipped and listed. [`telemetry::observations`] turns rows into
//!   `boresight_calib::Observation`s.
//! - [`telemetry::write_telemetry`] and [`telemetry::TelemetryWriter`] (row by row): the same
//!   format out, for exporting synthetic telemetry.
//! - [`time`]: time tags with their scale (`2026-03-01T12:00:00.125 UTC`) and the one
//!   internal time, [`time::Seconds`] since a [`time::Timeline`]'s epoch.
//! - [`streams`]: the sensor streams (tracker, encoders, camera, velocity, query times), each
//!   on its own clock, interpolated to the camera's instants with their rates and corrected for
//!   aberration into `boresight_calib::Observation`s ([`streams::Streams::observations`]).
//! - [`calibrate::calibrate`]: one of the three models fitted on the rows, with every frame
//!   accounted for (used, down-weighted, rejected with the reason, without a camera solution)
//!   and the per-frame residuals.
//! - [`identify::identify_missing`]: the identify-then-calibrate step's identification of the
//!   rows without a camera solution from their centroids, in the cone of a first calibration's
//!   prediction.
//! - [`calibration::Calibration`]: the calibration file (RON), written and read back with
//!   errors that name file, line, column and field.
//! - [`predict::predict`]: the camera attitude of any row from a calibration, and the
//!   predictions CSV.
//! - [`split::split_telemetry`]: a telemetry file into training and held-out rows (seeded, or
//!   by time), both in the file's own format.
//! - [`evaluate::evaluate`]: predictions scored against true attitudes, joined by `frame_id`:
//!   boresight and roll error RMS, per axis, the worst rows, and the rows that did not join.
//! - [`plausibility`]: is a fit believable, and if not, which convention mistake explains it.
//! - [`limits`]: the longest line any reader accepts and the longest value echoed back.
//!
//! Nothing here opens a file: readers take `impl Read` or text and a source name for messages.

#![deny(missing_docs)]

pub mod calibrate;
pub mod calibration;
pub mod ephemeris;
pub mod evaluate;
pub mod identify;
pub mod limits;
pub mod plausibility;
pub mod predict;
pub mod split;
pub mod streams;
pub mod system;
pub mod telemetry;
pub mod time;
