//! Synthetic telemetry from a campaign, in the formats of `boresight-telemetry`: the system
//! file, one telemetry row per frame, and the truth.
//!
//! A row carries what a real system would record: the measured tracker attitude, the encoder
//! readings, the camera's own attitude when it solved, and the sigmas (the scenario's tracker
//! noise; the camera's QUEST sigmas or its known noise). Sigmas of zero (noise-free scenarios)
//! are written as [`MIN_SIGMA_ARCSEC`], since a telemetry sigma must be positive.
//!
//! The truth ([`TruthFile`], `truth.ron`) holds the injected chain (before folding the encoder
//! offsets), its identifiable equivalent, the paper's two angles when the scenario injects
//! them, and per frame two camera attitudes:
//!
//! - `camera_true`: the true camera `A4` (the truth chain at the true tracker attitude and the
//!   true gimbal angles);
//! - `camera_ideal`: the truth chain at the row's *measured* tracker attitude and encoder
//!   readings, i.e. what a perfect calibration predicts from the row. A calibration's
//!   prediction error is measured against this one; against `camera_true` it also contains
//!   the tracker's and the gimbal's own noise, which no calibration can remove.
//!
//! The frame truth is drawn again from the frame's seeded stream ([`crate::truth::frame_rng`]),
//! so it is exactly the truth the campaign ran with.
//!
//! [`export`] converts records held in memory. For a campaign of any length, [`Exporter`]
//! converts one record at a time and [`TruthWriter`] (with
//! [`boresight_telemetry::telemetry::TelemetryWriter`]) writes the files as the rows come, in
//! the same bytes, holding no row.
//!
//! The truth is also written as JSON (`truth.json`, [`TruthFile::to_json`]: the same fields,
//! tuples as arrays, `null` for no paper angles), streamed by [`TruthJsonWriter`] in the bytes of
//! [`TruthFile::to_json`]; [`TruthFile::parse_any`] reads either format.

pub mod streams;
#[cfg(test)]
mod tests;
mod truth_file;
mod truth_writer;

pub use streams::StreamExporter;
pub use truth_file::{
    InjectedChainArcsec, PaperTruth, StreamTruth, TruthFile, TruthFileError, TruthFrame,
};
pub use truth_writer::{TruthJsonWriter, TruthWriter};

use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::{FrameError, Rotation};
use boresight_telemetry::calibration::{ChainArcsec, mounts_wxyz};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{TelemetryRow, WrittenColumns};

use crate::pipeline::Campaign;
use crate::record::FrameRecord;
use crate::scenario::{CameraAttitudeSource, TruthSpec};
use crate::truth::frame_rng;

/// The smallest sigma written to a telemetry file, arcsec (a sigma must be positive).
pub const MIN_SIGMA_ARCSEC: f64 = 1e-3;

/// The system file's default camera sigmas when the scenario identifies stars, arcsec
/// (QUEST's own sigmas are in every solved row).
const CAMERA_SIGMA_ARCSEC: [f64; 3] = [2.0, 2.0, 30.0];

/// Why a campaign's frames could not be exported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("frame {frame}: {field}: {source}")]
pub struct ExportError {
    /// The frame index.
    pub frame: u64,
    /// The record field.
    pub field: &'static str,
    /// Why.
    pub source: FrameError,
}

/// A campaign's frames as telemetry.
#[derive(Debug, Clone, PartialEq)]
pub struct Export {
    /// The system file.
    pub system: System,
    /// One row per frame record, in order (camera empty where the camera did not solve).
    pub rows: Vec<TelemetryRow>,
    /// The truth.
    pub truth: TruthFile,
}

fn floor3(s: [f64; 3]) -> [f64; 3] {
    s.map(|v| {
        if v.is_finite() {
            v.max(MIN_SIGMA_ARCSEC)
        } else {
            MIN_SIGMA_ARCSEC
        }
    })
}

/// The system file's default sigmas `(tracker, camera)`, arcsec: the scenario's tracker
/// noise; the camera's known noise, or [`CAMERA_SIGMA_ARCSEC`] when it identifies stars.
fn sigma_defaults(scenario: &crate::scenario::Scenario) -> ([f64; 3], [f64; 3]) {
    let t = scenario.tracker_noise;
    let camera = match scenario.camera_attitude {
        CameraAttitudeSource::Known { noise_arcsec: n } => floor3([n.x, n.y, n.z]),
        _ => CAMERA_SIGMA_ARCSEC,
    };
    (floor3([t.x, t.y, t.z]), camera)
}

/// The truth file's header of `campaign` with these frames: its name, seed, mounts and
/// injected truth (the chain of frame 0), no stream truth.
fn truth_file(campaign: &Campaign, mounts: &Mounts, frames: Vec<TruthFrame>) -> TruthFile {
    let scenario = campaign.scenario();
    let injected = campaign.truth(0);
    let c = injected.chain;
    let (tracker_to_body, body_to_gimbal_base) = mounts_wxyz(mounts);
    TruthFile {
        scenario: scenario.name.as_str().to_owned(),
        seed: scenario.seed,
        tracker_to_body,
        body_to_gimbal_base,
        varies_per_frame: matches!(scenario.truth, TruthSpec::PaperSweep { .. }),
        chain: InjectedChainArcsec::from_truth(&c),
        folded_chain: ChainArcsec::from_chain(&c.fold()),
        paper: injected.paper.map(|p| PaperTruth {
            d_alpha_deg: p.d_alpha.to_degrees(),
            d_beta_deg: p.d_beta.to_degrees(),
        }),
        streams: None,
        frames,
    }
}

/// Converts a campaign's frame records (as `Campaign::run_frame` made them) to telemetry and
/// truth. Line numbers of the rows are those of [`boresight_telemetry::telemetry::write_telemetry`]
/// with no comment: the header is line 1.
///
/// Holds every row; [`Exporter`] converts one record at a time (and is what this calls).
pub fn export(campaign: &Campaign, records: &[FrameRecord]) -> Result<Export, ExportError> {
    let mut exporter = Exporter::new(campaign);
    let mut rows = Vec::with_capacity(records.len());
    let mut frames = Vec::with_capacity(records.len());
    for r in records {
        let (row, frame) = exporter.push(r)?;
        rows.push(row);
        frames.push(frame);
    }
    Ok(Export {
        system: exporter.system(),
        rows,
        truth: exporter.truth(frames),
    })
}

/// Converts frame records to telemetry one at a time, holding nothing per frame: the
/// streaming form of [`export`]. Push the records in order; the system file (whose encoder
/// ranges cover every row pushed) is known once the last one is in.
#[derive(Debug)]
pub struct Exporter<'a> {
    campaign: &'a Campaign,
    mounts: Mounts,
    tracker_sigma: [f64; 3],
    camera_sigma: [f64; 3],
    outer: (f64, f64),
    inner: (f64, f64),
    rows: u64,
}

impl<'a> Exporter<'a> {
    /// An exporter of `campaign`'s records, none pushed yet.
    pub fn new(campaign: &'a Campaign) -> Self {
        let (tracker_sigma, camera_sigma) = sigma_defaults(campaign.scenario());
        Self {
            campaign,
            mounts: *campaign.mounts(),
            tracker_sigma,
            camera_sigma,
            outer: (-180.0, 180.0),
            inner: (-180.0, 180.0),
            rows: 0,
        }
    }

    /// The optional columns of the telemetry file: the sigmas always; the camera covariance
    /// when the scenario identifies stars (QUEST's covariance, correlations included). What
    /// `write_telemetry` decides from the rows whenever a frame solved.
    pub fn columns(&self) -> WrittenColumns {
        WrittenColumns {
            sigmas: true,
            camera_cov: !matches!(
                self.campaign.scenario().camera_attitude,
                CameraAttitudeSource::Known { .. }
            ),
        }
    }

    /// The records pushed so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Converts the next record: its telemetry row (line `rows + 2`) and its truth.
    pub fn push(&mut self, r: &FrameRecord) -> Result<(TelemetryRow, TruthFrame), ExportError> {
        let scenario = self.campaign.scenario();
        let mounts = self.mounts;
        let fail = |field, source| ExportError {
            frame: r.frame,
            field,
            source,
        };
        self.outer = (
            self.outer.0.min(r.outer_deg.floor()),
            self.outer.1.max(r.outer_deg.ceil()),
        );
        self.inner = (
            self.inner.0.min(r.inner_deg.floor()),
            self.inner.1.max(r.inner_deg.ceil()),
        );
        let tracker = Rotation::from_wxyz([r.tracker_qw, r.tracker_qx, r.tracker_qy, r.tracker_qz])
            .map_err(|e| fail("tracker_q", e))?;
        let camera = match (r.camera_qw, r.camera_qx, r.camera_qy, r.camera_qz) {
            (Some(w), Some(x), Some(y), Some(z)) => {
                Some(Rotation::from_wxyz([w, x, y, z]).map_err(|e| fail("camera_q", e))?)
            }
            _ => None,
        };
        // An identified camera's full covariance (QUEST's correlations) goes into the
        // covariance columns; a known camera's, diagonal, into the sigma columns.
        let camera_cov_arcsec2 = camera
            .filter(|_| self.columns().camera_cov)
            .and_then(|_| r.camera_covariance_arcsec2(MIN_SIGMA_ARCSEC));
        let camera_sigma_arcsec = camera.filter(|_| camera_cov_arcsec2.is_none()).map(|_| {
            match (
                r.camera_sigma_x_arcsec,
                r.camera_sigma_y_arcsec,
                r.camera_sigma_roll_arcsec,
            ) {
                (Some(x), Some(y), Some(z)) => floor3([x, y, z]),
                _ => self.camera_sigma,
            }
        });
        let row = TelemetryRow {
            line: self.rows + 2,
            time_s: r.time_s,
            frame_id: r.frame,
            tracker,
            outer_deg: r.outer_deg,
            inner_deg: r.inner_deg,
            camera,
            tracker_sigma_arcsec: Some(self.tracker_sigma),
            camera_sigma_arcsec,
            camera_cov_arcsec2,
        };
        let injected = self.campaign.truth(r.frame);
        let truth = self
            .campaign
            .frame_truth(r.frame, &mut frame_rng(scenario.seed, r.frame));
        let encoders = GimbalAngles::new(r.outer_deg.to_radians(), r.inner_deg.to_radians())
            .unwrap_or(truth.encoders);
        let ideal = injected.chain.camera_attitude(&mounts, &tracker, &encoders);
        let w = |q: [f64; 4]| (q[0], q[1], q[2], q[3]);
        let frame = TruthFrame {
            frame_id: r.frame,
            camera_true: w(truth.camera_true.to_wxyz()),
            camera_ideal: w(ideal.to_wxyz()),
        };
        self.rows += 1;
        Ok((row, frame))
    }

    /// The system file: the encoder ranges cover the rows pushed so far.
    pub fn system(&self) -> System {
        System {
            mounts: self.mounts,
            outer_range_deg: self.outer,
            inner_range_deg: self.inner,
            tracker_sigma_arcsec: self.tracker_sigma,
            camera_sigma_arcsec: self.camera_sigma,
            streams: Default::default(),
        }
    }

    /// The truth file with these frames (for [`TruthWriter`]: none).
    pub fn truth(&self, frames: Vec<TruthFrame>) -> TruthFile {
        truth_file(self.campaign, &self.mounts, frames)
    }
}
