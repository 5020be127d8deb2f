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

use std::io::{self, Write};

use ron::ser::PrettyConfig;
use serde::{Deserialize, Serialize};

use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::{FrameError, Rotation};
use boresight_telemetry::calibration::{ChainArcsec, Wxyz, mounts_wxyz};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::TelemetryRow;

use crate::pipeline::Campaign;
use crate::record::FrameRecord;
use crate::scenario::{CameraAttitudeSource, TruthSpec};
use crate::truth::{frame_rng, frame_truth};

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

/// The injected chain, arcsec, before folding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InjectedChainArcsec {
    /// Rotation vector of `B`, arcsec.
    pub base_arcsec: (f64, f64, f64),
    /// Non-orthogonality `gamma`, arcsec.
    pub nonorthogonality_arcsec: f64,
    /// Rotation vector of `M`, arcsec.
    pub mounting_arcsec: (f64, f64, f64),
    /// Encoder offsets `(outer, inner)`, arcsec.
    pub encoder_offsets_arcsec: (f64, f64),
}

/// The paper's two angles, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperTruth {
    /// `d_alpha`, degrees.
    pub d_alpha_deg: f64,
    /// `d_beta`, degrees.
    pub d_beta_deg: f64,
}

/// The truth of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthFrame {
    /// The row's `frame_id` (the frame index).
    pub frame_id: u64,
    /// The true camera attitude, ICRS to camera, `(w, x, y, z)`.
    pub camera_true: Wxyz,
    /// The truth chain at the row's measured tracker attitude and encoder readings.
    pub camera_ideal: Wxyz,
}

/// `truth.ron`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthFile {
    /// The scenario's name.
    pub scenario: String,
    /// The campaign seed.
    pub seed: u64,
    /// `C1`, `(w, x, y, z)`.
    pub tracker_to_body: Wxyz,
    /// `C2`, `(w, x, y, z)`.
    pub body_to_gimbal_base: Wxyz,
    /// Whether the injected misalignment changes from frame to frame (a paper sweep); the
    /// chain and paper fields are then those of frame 0.
    pub varies_per_frame: bool,
    /// The injected chain.
    pub chain: InjectedChainArcsec,
    /// The identifiable chain (encoder offsets folded into `B` and `M`): what the full model
    /// estimates.
    pub folded_chain: ChainArcsec,
    /// The paper's angles when the scenario injects the paper's model.
    pub paper: Option<PaperTruth>,
    /// One entry per exported row.
    pub frames: Vec<TruthFrame>,
}

/// Why a truth file could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}:{line}:{column}: {message}")]
pub struct TruthFileError {
    /// The file.
    pub source_name: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was wrong (the field, and what was expected).
    pub message: String,
}

impl TruthFile {
    /// Parses a truth file (RON); errors name the source, line and column.
    pub fn parse(text: &str, source_name: &str) -> Result<Self, String> {
        Self::parse_ron(text, source_name).map_err(|e| e.to_string())
    }

    /// Parses a truth file written as RON ([`TruthFile::to_ron`]).
    pub fn parse_ron(text: &str, source_name: &str) -> Result<Self, TruthFileError> {
        ron::Options::default()
            .from_str(text)
            .map_err(|e| TruthFileError {
                source_name: source_name.to_owned(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })
    }

    /// Parses a truth file written as JSON ([`TruthFile::to_json`]); errors name the source,
    /// line, column and field (serde's message names the field).
    pub fn parse_json(text: &str, source_name: &str) -> Result<Self, TruthFileError> {
        serde_json::from_str(text).map_err(|e| TruthFileError {
            source_name: source_name.to_owned(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })
    }

    /// Parses a truth file in either format: by the extension (`.json`, `.ron`), else JSON
    /// when the text starts with `{`.
    pub fn parse_any(text: &str, source_name: &str) -> Result<Self, TruthFileError> {
        if boresight_telemetry::calibration::is_json(text, source_name) {
            Self::parse_json(text, source_name)
        } else {
            Self::parse_ron(text, source_name)
        }
    }

    /// The file as JSON ([`TruthJsonWriter`] writes the same text frame by frame).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self)
            .map(|t| t + "\n")
            .unwrap_or_else(|e| format!("{{\"error\": \"could not write the truth: {e}\"}}\n"))
    }

    /// The file's text ([`TruthWriter`] writes the same text frame by frame).
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* could not write the truth: {e} */"))
    }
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
        let scenario = campaign.scenario();
        let t = scenario.tracker_noise;
        let camera_sigma = match scenario.camera_attitude {
            CameraAttitudeSource::Known { noise_arcsec: n } => floor3([n.x, n.y, n.z]),
            _ => CAMERA_SIGMA_ARCSEC,
        };
        Self {
            campaign,
            mounts: *campaign.mounts(),
            tracker_sigma: floor3([t.x, t.y, t.z]),
            camera_sigma,
            outer: (-180.0, 180.0),
            inner: (-180.0, 180.0),
            rows: 0,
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
        let camera_sigma_arcsec = camera.map(|_| {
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
        };
        let injected = self.campaign.truth(r.frame);
        let truth = frame_truth(
            scenario,
            &injected,
            &mounts,
            r.frame,
            &mut frame_rng(scenario.seed, r.frame),
        );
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
        }
    }

    /// The truth file with these frames (for [`TruthWriter`]: none).
    pub fn truth(&self, frames: Vec<TruthFrame>) -> TruthFile {
        let scenario = self.campaign.scenario();
        let injected = self.campaign.truth(0);
        let c = injected.chain;
        let arc = |v: f64| v * ARCSEC_PER_RAD;
        let (tracker_to_body, body_to_gimbal_base) = mounts_wxyz(&self.mounts);
        TruthFile {
            scenario: scenario.name.as_str().to_owned(),
            seed: scenario.seed,
            tracker_to_body,
            body_to_gimbal_base,
            varies_per_frame: matches!(scenario.truth, TruthSpec::PaperSweep { .. }),
            chain: InjectedChainArcsec {
                base_arcsec: (
                    arc(c.chain.base.x),
                    arc(c.chain.base.y),
                    arc(c.chain.base.z),
                ),
                nonorthogonality_arcsec: arc(c.chain.nonorthogonality),
                mounting_arcsec: (
                    arc(c.chain.mounting.x),
                    arc(c.chain.mounting.y),
                    arc(c.chain.mounting.z),
                ),
                encoder_offsets_arcsec: (arc(c.encoder.outer), arc(c.encoder.inner)),
            },
            folded_chain: ChainArcsec::from_chain(&c.fold()),
            paper: injected.paper.map(|p| PaperTruth {
                d_alpha_deg: p.d_alpha.to_degrees(),
                d_beta_deg: p.d_beta.to_degrees(),
            }),
            frames,
        }
    }
}

/// Writes `truth.ron` one frame at a time, in exactly the text of [`TruthFile::to_ron`] for
/// the same header and frames, holding no frame.
///
/// The text around the frames (everything before the first and after the last) is what
/// `ron`'s pretty serializer writes for the header with one placeholder frame, split at that
/// frame; each frame is `ron`'s pretty text of the frame alone, indented to the list's depth
/// (two levels) and followed by `,` and a new line, which is how the serializer writes every
/// element of a list of structs. [`TruthWriter::new`] checks this against the serializer
/// (the header with one and with two placeholder frames) and refuses to start if `ron` lays
/// the list out otherwise.
#[derive(Debug)]
pub struct TruthWriter<W: Write> {
    out: W,
    /// The header, for the text of a file without frames.
    header: TruthFile,
    before: String,
    after: String,
    config: PrettyConfig,
    frames: u64,
    text: String,
}

/// The frame the streaming writers lay a file out with.
const PLACEHOLDER: TruthFrame = TruthFrame {
    frame_id: 0,
    camera_true: (1.0, 0.0, 0.0, 0.0),
    camera_ideal: (1.0, 0.0, 0.0, 0.0),
};

/// The text before and after the frames, as `serialize` writes `header` (whose frames are
/// left empty): the file with one [`PLACEHOLDER`] frame is `before + element + after`, checked
/// against the file with two, `before + element + separator + element + after`.
fn around_frames(
    header: &mut TruthFile,
    element: &str,
    separator: &str,
    format: &str,
    serialize: impl Fn(&TruthFile) -> io::Result<String>,
) -> io::Result<(String, String)> {
    header.frames = vec![PLACEHOLDER];
    let one = serialize(header)?;
    header.frames = vec![PLACEHOLDER; 2];
    let two = serialize(header)?;
    header.frames = Vec::new();
    let at = one
        .find(element)
        .filter(|&at| {
            let (before, after) = (&one[..at], &one[at + element.len()..]);
            two == format!("{before}{element}{separator}{element}{after}")
        })
        .ok_or_else(|| {
            io::Error::other(format!(
                "{format} lays out the list of truth frames differently than expected; \
                 the truth cannot be streamed"
            ))
        })?;
    Ok((one[..at].to_owned(), one[at + element.len()..].to_owned()))
}

fn ron_error(e: ron::Error) -> io::Error {
    io::Error::other(format!("writing the truth as RON: {e}"))
}

/// The pretty text of one frame as an element of `TruthFile::frames`.
fn frame_text(frame: &TruthFrame, config: &PrettyConfig, out: &mut String) -> io::Result<()> {
    let alone = ron::ser::to_string_pretty(frame, config.clone()).map_err(ron_error)?;
    let indent = config.indentor.repeat(2);
    for (k, line) in alone.split(config.new_line.as_ref()).enumerate() {
        if k > 0 {
            out.push_str(&config.new_line);
        }
        out.push_str(&indent);
        out.push_str(line);
    }
    out.push(',');
    out.push_str(&config.new_line);
    Ok(())
}

impl<W: Write> TruthWriter<W> {
    /// Starts a truth file with `header` (its frames are ignored). Nothing is written before
    /// the first frame.
    pub fn new(out: W, mut header: TruthFile) -> io::Result<Self> {
        let config = PrettyConfig::default();
        let mut element = String::new();
        frame_text(&PLACEHOLDER, &config, &mut element)?;
        let (before, after) = around_frames(&mut header, &element, "", "ron", |h| {
            ron::ser::to_string_pretty(h, config.clone()).map_err(ron_error)
        })?;
        Ok(Self {
            out,
            before,
            after,
            header,
            config,
            frames: 0,
            text: String::new(),
        })
    }

    /// Writes one frame.
    pub fn push(&mut self, frame: &TruthFrame) -> io::Result<()> {
        self.text.clear();
        if self.frames == 0 {
            self.text.push_str(&self.before);
        }
        frame_text(frame, &self.config, &mut self.text)?;
        self.out.write_all(self.text.as_bytes())?;
        self.frames += 1;
        Ok(())
    }

    /// The frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Writes the end of the file, flushes the output and hands it back.
    pub fn finish(mut self) -> io::Result<W> {
        if self.frames == 0 {
            let text =
                ron::ser::to_string_pretty(&self.header, self.config.clone()).map_err(ron_error)?;
            self.out.write_all(text.as_bytes())?;
        } else {
            self.out.write_all(self.after.as_bytes())?;
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Writes `truth.json` one frame at a time, in exactly the text of [`TruthFile::to_json`] for
/// the same header and frames, holding no frame.
///
/// As [`TruthWriter`]: the text around the frames is serde_json's pretty text of the header with
/// one placeholder frame, split at that frame; each frame is its pretty text alone indented two
/// levels, preceded by a new line (and by `,` after the first). [`TruthJsonWriter::new`] checks
/// this against the serializer with one and two placeholder frames.
#[derive(Debug)]
pub struct TruthJsonWriter<W: Write> {
    out: W,
    header: TruthFile,
    before: String,
    after: String,
    frames: u64,
    text: String,
}

/// The JSON pretty text of one frame as an element of `frames`: a new line, then the frame's
/// lines indented by two levels (four spaces).
fn frame_json(frame: &TruthFrame, out: &mut String) -> io::Result<()> {
    let alone = serde_json::to_string_pretty(frame).map_err(io::Error::other)?;
    for line in alone.split('\n') {
        out.push('\n');
        out.push_str("    ");
        out.push_str(line);
    }
    Ok(())
}

impl<W: Write> TruthJsonWriter<W> {
    /// Starts a truth file with `header` (its frames are ignored). Nothing is written before
    /// the first frame.
    pub fn new(out: W, mut header: TruthFile) -> io::Result<Self> {
        let mut element = String::new();
        frame_json(&PLACEHOLDER, &mut element)?;
        let (before, after) = around_frames(&mut header, &element, ",", "serde_json", |h| {
            serde_json::to_string_pretty(h)
                .map(|t| t + "\n")
                .map_err(io::Error::other)
        })?;
        Ok(Self {
            out,
            before,
            after,
            header,
            frames: 0,
            text: String::new(),
        })
    }

    /// Writes one frame.
    pub fn push(&mut self, frame: &TruthFrame) -> io::Result<()> {
        self.text.clear();
        if self.frames == 0 {
            self.text.push_str(&self.before);
        } else {
            self.text.push(',');
        }
        frame_json(frame, &mut self.text)?;
        self.out.write_all(self.text.as_bytes())?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the end of the file, flushes the output and hands it back.
    pub fn finish(mut self) -> io::Result<W> {
        if self.frames == 0 {
            self.out.write_all(self.header.to_json().as_bytes())?;
        } else {
            self.out.write_all(self.after.as_bytes())?;
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use boresight_telemetry::telemetry::{TelemetryWriter, read_telemetry, write_telemetry};

    #[test]
    fn exported_rows_read_back_and_the_ideal_camera_is_the_truth_chain() {
        let s = Scenario::parse(
            r#"(name: "t", frames: 50, seed: 4, attitude: Random,
                gimbal: Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0)),
                tracker_noise: (2.0, 2.0, 15.0),
                truth: Chain(base_arcsec: (120.0, -80.0, 200.0), nonorthogonality_arcsec: 45.0,
                             mounting_arcsec: (-300.0, 150.0, 600.0),
                             encoder_offsets_arcsec: (1800.0, -900.0)),
                camera_attitude: Known(noise_arcsec: (0.0, 0.0, 0.0)))"#,
            "t.ron",
        )
        .unwrap();
        let c = Campaign::new(s, None).unwrap();
        let mut scratch = c.scratch().unwrap();
        let records: Vec<FrameRecord> = (0..50).map(|i| c.run_frame(i, &mut scratch)).collect();
        let e = export(&c, &records).unwrap();
        let text = write_telemetry(&e.rows, "");
        let system = System::parse(&e.system.to_ron(), "system.ron").unwrap();
        let back = read_telemetry(text.as_bytes(), "t.csv", &system, false).unwrap();
        assert_eq!(back.rows.len(), e.rows.len());
        for (a, b) in back.rows.iter().zip(&e.rows) {
            // Shortest round-trip formatting: numbers come back exactly; quaternions are
            // written with w >= 0 and renormalised when read (1e-15 rad).
            assert_eq!(
                (a.line, a.frame_id, a.time_s),
                (b.line, b.frame_id, b.time_s)
            );
            assert_eq!((a.outer_deg, a.inner_deg), (b.outer_deg, b.inner_deg));
            assert_eq!(a.tracker_sigma_arcsec, b.tracker_sigma_arcsec);
            assert_eq!(a.camera_sigma_arcsec, b.camera_sigma_arcsec);
            assert!(a.tracker.angle_to(&b.tracker) < 1e-15);
            assert!(a.camera.unwrap().angle_to(&b.camera.unwrap()) < 1e-15);
        }
        let truth = TruthFile::parse(&e.truth.to_ron(), "truth.ron").unwrap();
        assert_eq!(truth, e.truth);
        for (row, t) in e.rows.iter().zip(&truth.frames) {
            // Noise-free camera: the measured camera is the true one (to rounding, 1e-9 rad).
            let camera = row.camera.unwrap();
            let q = t.camera_true;
            let true_camera = Rotation::from_wxyz([q.0, q.1, q.2, q.3]).unwrap();
            assert!(camera.angle_to(&true_camera) < 1e-9);
            // The ideal camera differs from the true one by the tracker noise (2, 2, 15
            // arcsec): within 100 arcsec, and not equal.
            let q = t.camera_ideal;
            let ideal = Rotation::from_wxyz([q.0, q.1, q.2, q.3]).unwrap();
            let d = ideal.angle_to(&true_camera) * ARCSEC_PER_RAD;
            assert!(d > 0.0 && d < 100.0, "{d}");
        }
    }

    fn preset_campaign(file: &str, frames: u64) -> (Campaign, Vec<FrameRecord>) {
        let text = crate::PRESETS
            .iter()
            .find(|(name, _)| *name == file)
            .unwrap()
            .1;
        let mut s = Scenario::parse(text, file).unwrap();
        s.frames = crate::scenario::FrameCount::new(frames).unwrap();
        let c = Campaign::new(s, None).unwrap();
        let mut scratch = c.scratch().unwrap();
        let records = (0..frames).map(|i| c.run_frame(i, &mut scratch)).collect();
        (c, records)
    }

    fn streamed_truth(header: &TruthFile, frames: &[TruthFrame]) -> String {
        let mut w = TruthWriter::new(Vec::new(), header.clone()).unwrap();
        for f in frames {
            w.push(f).unwrap();
        }
        assert_eq!(w.frames(), frames.len() as u64);
        String::from_utf8(w.finish().unwrap()).unwrap()
    }

    #[test]
    fn streaming_writes_the_bytes_of_the_in_memory_export() {
        // Camera attitude known (no sky): paper-3.2, a fixed-gimbal sweep with gimbal noise,
        // and paper-3.1.1, a gimbal sky scan; 300 frames each.
        for preset in ["paper-3.2.ron", "paper-3.1.1.ron"] {
            let (c, records) = preset_campaign(preset, 300);
            let e = export(&c, &records).unwrap();
            let mut exporter = Exporter::new(&c);
            let mut telemetry = TelemetryWriter::new(Vec::new(), "a\ncomment", true).unwrap();
            let mut truth = TruthWriter::new(Vec::new(), exporter.truth(Vec::new())).unwrap();
            for r in &records {
                let (row, frame) = exporter.push(r).unwrap();
                telemetry.write_row(&row).unwrap();
                truth.push(&frame).unwrap();
            }
            assert_eq!(exporter.rows(), 300);
            let telemetry = String::from_utf8(telemetry.finish().unwrap()).unwrap();
            let truth = String::from_utf8(truth.finish().unwrap()).unwrap();
            assert_eq!(
                telemetry,
                write_telemetry(&e.rows, "a\ncomment"),
                "{preset}"
            );
            assert_eq!(truth, e.truth.to_ron(), "{preset}");
            assert_eq!(exporter.system().to_ron(), e.system.to_ron(), "{preset}");
            assert_eq!(TruthFile::parse(&truth, "truth.ron").unwrap(), e.truth);
            // The header is more than the frames: the paper angles are in it.
            assert!(e.truth.paper.is_some() && truth.contains("d_alpha_deg"));
        }
    }

    #[test]
    fn the_json_truth_streams_in_the_serializer_bytes_and_reads_back_as_the_ron_one() {
        let (c, records) = preset_campaign("paper-3.2.ron", 40);
        let e = export(&c, &records).unwrap();
        for n in [0, 1, 2, 40] {
            let mut w = TruthJsonWriter::new(Vec::new(), e.truth.clone()).unwrap();
            for f in &e.truth.frames[..n] {
                w.push(f).unwrap();
            }
            let text = String::from_utf8(w.finish().unwrap()).unwrap();
            let mut file = e.truth.clone();
            file.frames.truncate(n);
            assert_eq!(text, file.to_json(), "{n} frames");
            // Shortest round-trip floats: the same values as the RON file's, bit for bit.
            let from_json = TruthFile::parse_any(&text, "truth.json").unwrap();
            let from_ron = TruthFile::parse_any(&file.to_ron(), "truth.ron").unwrap();
            assert_eq!(from_json, from_ron, "{n} frames");
            assert_eq!(from_json, file, "{n} frames");
            assert_eq!(TruthFile::parse_any(&text, "truth").unwrap(), file);
        }
        // Errors name the file, the line and the field.
        let text = e.truth.to_json().replacen("\"seed\": ", "\"seed\": -", 1);
        let err = TruthFile::parse_json(&text, "t.json").unwrap_err();
        let line = 1 + text.lines().position(|l| l.contains("\"seed\"")).unwrap();
        assert_eq!(err.line, line, "{err}");
        assert!(err.to_string().starts_with("t.json:"), "{err}");
        let text = e.truth.to_json().replacen("\"seed\"", "\"sead\"", 1);
        let err = TruthFile::parse_json(&text, "t.json").unwrap_err();
        assert!(err.message.contains("sead"), "{err}");
    }

    #[test]
    fn the_truth_writer_writes_the_serializer_text_for_any_frame_count_and_value() {
        let (c, records) = preset_campaign("paper-3.2.ron", 3);
        let header = export(&c, &records).unwrap().truth;
        let odd = [
            -0.0,
            1e-300,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
            -1.5e17,
            0.1,
        ];
        let frames: Vec<TruthFrame> = (0..odd.len())
            .map(|k| TruthFrame {
                frame_id: [0, 1, u64::MAX, 7][k % 4],
                camera_true: (odd[k], odd[(k + 1) % 8], odd[(k + 2) % 8], odd[(k + 3) % 8]),
                camera_ideal: (odd[(k + 4) % 8], odd[(k + 5) % 8], odd[(k + 6) % 8], 1.0),
            })
            .collect();
        for n in 0..=frames.len() {
            let mut file = header.clone();
            file.frames = frames[..n].to_vec();
            assert_eq!(
                streamed_truth(&header, &frames[..n]),
                file.to_ron(),
                "{n} frames"
            );
        }
        // The writer ignores the header's own frames.
        assert_eq!(
            streamed_truth(&export(&c, &records).unwrap().truth, &[]),
            TruthFile {
                frames: Vec::new(),
                ..header
            }
            .to_ron()
        );
    }
}
