//! File formats for calibrating real telemetry.
//!
//! # Primer
//!
//! - [`system::System`]: the system file (RON) with the known mounts `C1`, `C2`, the encoder
//!   ranges and default sigmas.
//! - [`telemetry::read_telemetry`]: the telemetry CSV, one row per frame, into
//!   [`telemetry::TelemetryRow`]s; bad rows are errors naming file, line, column and value, or
//!   are skipped and listed. [`telemetry::observations`] turns rows into
//!   `boresight_calib::Observation`s.
//! - [`telemetry::write_telemetry`]: the same format out, for exporting synthetic telemetry.
//!
//! Nothing here opens a file: readers take `impl Read` and a source name for messages.

#![deny(missing_docs)]

pub mod system;
pub mod telemetry;
