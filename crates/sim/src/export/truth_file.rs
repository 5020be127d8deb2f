//! The truth file (`truth.ron`, `truth.json`): its fields as serde reads and writes them, and
//! its readers and in-memory writers.

use serde::{Deserialize, Serialize};

use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::misalignment::TruthChain;
use boresight_telemetry::calibration::{ChainArcsec, Wxyz};

/// The injected chain, arcsec, before folding: the seven chain errors of the calibration
/// file's [`ChainArcsec`] (`B`, `gamma`, `M`) and the encoder offsets, which a calibration
/// does not have (they fold into `B` and `M`, [`TruthFile::folded_chain`]).
///
/// Written with its four fields side by side (`base_arcsec`, `nonorthogonality_arcsec`,
/// `mounting_arcsec`, `encoder_offsets_arcsec`), as truth files have always been.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "InjectedChainLayout", into = "InjectedChainLayout")]
pub struct InjectedChainArcsec {
    /// The chain errors, arcsec.
    pub chain: ChainArcsec,
    /// Encoder offsets `(outer, inner)`, arcsec.
    pub encoder_offsets_arcsec: (f64, f64),
}

impl InjectedChainArcsec {
    /// The injected chain in arcseconds.
    pub fn from_truth(truth: &TruthChain) -> Self {
        Self {
            chain: ChainArcsec::from_chain(&truth.chain),
            encoder_offsets_arcsec: (
                truth.encoder.outer * ARCSEC_PER_RAD,
                truth.encoder.inner * ARCSEC_PER_RAD,
            ),
        }
    }
}

/// How a truth file lays out an [`InjectedChainArcsec`]: the chain's fields and the offsets
/// at one level.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct InjectedChainLayout {
    base_arcsec: (f64, f64, f64),
    nonorthogonality_arcsec: f64,
    mounting_arcsec: (f64, f64, f64),
    encoder_offsets_arcsec: (f64, f64),
}

impl From<InjectedChainLayout> for InjectedChainArcsec {
    fn from(l: InjectedChainLayout) -> Self {
        let chain = ChainArcsec {
            base_arcsec: l.base_arcsec,
            nonorthogonality_arcsec: l.nonorthogonality_arcsec,
            mounting_arcsec: l.mounting_arcsec,
        };
        Self {
            chain,
            encoder_offsets_arcsec: l.encoder_offsets_arcsec,
        }
    }
}

impl From<InjectedChainArcsec> for InjectedChainLayout {
    fn from(c: InjectedChainArcsec) -> Self {
        let ChainArcsec {
            base_arcsec,
            nonorthogonality_arcsec,
            mounting_arcsec,
        } = c.chain;
        Self {
            base_arcsec,
            nonorthogonality_arcsec,
            mounting_arcsec,
            encoder_offsets_arcsec: c.encoder_offsets_arcsec,
        }
    }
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
    /// The time truth of a sensor-stream export (latencies, orbit, breathing); absent for a
    /// one-row-per-frame export. Its `frames` are then the query instants' (`queries.csv`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub streams: Option<StreamTruth>,
    /// One entry per exported row (or query instant).
    pub frames: Vec<TruthFrame>,
}

/// The time truth of a sensor-stream export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreamTruth {
    /// The epoch, as the scenario gives it.
    pub epoch: String,
    /// Camera stamp minus true mid-exposure, seconds.
    pub camera_latency_s: f64,
    /// What the calibration's camera time offset should find: true mid-exposure minus stamp,
    /// seconds (`-camera_latency_s`).
    pub camera_time_offset_s: f64,
    /// Tracker stamp minus the true instant of its attitude, seconds.
    pub tracker_latency_s: f64,
    /// What the calibration's tracker time offset should find (`-tracker_latency_s`).
    pub tracker_time_offset_s: f64,
    /// The camera's exposure, seconds.
    pub exposure_s: f64,
    /// The orbit (and thermal) period, seconds, when there is an orbit.
    pub orbit_period_s: Option<f64>,
    /// The orbital speed, km/s, when there is an orbit.
    pub orbit_speed_km_s: Option<f64>,
    /// The breathing: harmonics of the rotation of the camera after its mounting, camera
    /// axes, arcsec, in the orbit phase `2 pi (t - epoch) / orbit_period_s`.
    pub breathing: Vec<crate::scenario::time::BreathingHarmonic>,
    /// Camera frames in `camera.csv`.
    pub camera_frames: u64,
    /// Query instants in `queries.csv` (the truth's frames, by `frame_id`).
    pub queries: u64,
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

    /// The file as JSON ([`TruthJsonWriter`](super::TruthJsonWriter) writes the same text frame by frame).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self)
            .map(|t| t + "\n")
            .unwrap_or_else(|e| format!("{{\"error\": \"could not write the truth: {e}\"}}\n"))
    }

    /// The file's text ([`TruthWriter`](super::TruthWriter) writes the same text frame by frame).
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* could not write the truth: {e} */"))
    }
}
