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

    /// Parses a truth file written as RON ([`TruthFile::to_ron`]), and checks its values
    /// ([`TruthFile::check`]).
    pub fn parse_ron(text: &str, source_name: &str) -> Result<Self, TruthFileError> {
        let file: Self = ron::Options::default()
            .from_str(text)
            .map_err(|e| TruthFileError {
                source_name: source_name.to_owned(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })?;
        file.check(text, source_name)?;
        Ok(file)
    }

    /// Parses a truth file written as JSON ([`TruthFile::to_json`]), and checks its values
    /// ([`TruthFile::check`]); errors name the source, line, column and field (serde's
    /// message names the field).
    pub fn parse_json(text: &str, source_name: &str) -> Result<Self, TruthFileError> {
        let file: Self = serde_json::from_str(text).map_err(|e| TruthFileError {
            source_name: source_name.to_owned(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        file.check(text, source_name)?;
        Ok(file)
    }

    /// Checks the values serde read (`text` locates the field at fault): every quaternion
    /// finite and of norm within 1e-6 of 1 (`tracker_to_body`, `body_to_gimbal_base`, each
    /// frame's `camera_true` and `camera_ideal`); the injected chain's angles finite and
    /// within +-648,000 arcsec (half a turn, the scenario's bound), the folded chain's within
    /// twice that (an angle plus an encoder offset); the paper's angles within +-180 degrees;
    /// the frames' `frame_id`s distinct; for a stream export, latencies within +-10 s with the
    /// time offsets their negatives, an exposure finite and >= 0, an orbit period > 0 and a
    /// speed >= 0 (finite), breathing harmonics 1 or 2 with amplitudes within +-3,600 arcsec,
    /// and `queries` equal to the number of frames. The error names the field (and the
    /// frame, by index and `frame_id`) at its line.
    pub fn check(&self, text: &str, source_name: &str) -> Result<(), TruthFileError> {
        let Some((place, message)) = self.problem() else {
            return Ok(());
        };
        let at = match place {
            Place::Header(path) => crate::locate::locate_path(text, path),
            Place::Frame(k, key) => frame_key(text, k, key),
        };
        let (line, column) = at.unwrap_or((1, 1));
        Err(TruthFileError {
            source_name: source_name.to_owned(),
            line,
            column,
            message,
        })
    }

    /// The first value that breaks a rule of [`TruthFile::check`]: where, and what is wrong.
    fn problem(&self) -> Option<(Place, String)> {
        let header =
            |path: &'static [&'static str], what: String| Some((Place::Header(path), what));
        let field = |path: &[&str]| path.join(".");
        // The scenario's name follows the scenario file's rule (it is copied into
        // evaluation.json and messages): a short name, never a 100 MB string.
        if let Err(m) = crate::scenario::Name::try_from(self.scenario.clone()) {
            return header(&["scenario"], format!("scenario: {m}"));
        }
        if let Some(m) = unit_problem(self.tracker_to_body) {
            return header(&["tracker_to_body"], format!("tracker_to_body: {m}"));
        }
        if let Some(m) = unit_problem(self.body_to_gimbal_base) {
            return header(
                &["body_to_gimbal_base"],
                format!("body_to_gimbal_base: {m}"),
            );
        }
        let c = &self.chain.chain;
        let (b, m, e) = (
            c.base_arcsec,
            c.mounting_arcsec,
            self.chain.encoder_offsets_arcsec,
        );
        let injected: [(&'static [&'static str], Vec<f64>); 4] = [
            (&["chain", "base_arcsec"], vec![b.0, b.1, b.2]),
            (
                &["chain", "nonorthogonality_arcsec"],
                vec![c.nonorthogonality_arcsec],
            ),
            (&["chain", "mounting_arcsec"], vec![m.0, m.1, m.2]),
            (&["chain", "encoder_offsets_arcsec"], vec![e.0, e.1]),
        ];
        let f = &self.folded_chain;
        let (fb, fm) = (f.base_arcsec, f.mounting_arcsec);
        let folded: [(&'static [&'static str], Vec<f64>); 3] = [
            (&["folded_chain", "base_arcsec"], vec![fb.0, fb.1, fb.2]),
            (
                &["folded_chain", "nonorthogonality_arcsec"],
                vec![f.nonorthogonality_arcsec],
            ),
            (&["folded_chain", "mounting_arcsec"], vec![fm.0, fm.1, fm.2]),
        ];
        let bounded = |path: &'static [&'static str], v: &[f64], bound: f64, unit: &str| {
            (!v.iter().all(|x| x.is_finite() && x.abs() <= bound)).then(|| {
                (
                    Place::Header(path),
                    format!(
                        "{}: expected finite angles within +-{bound} {unit}, found {v:?}",
                        field(path)
                    ),
                )
            })
        };
        for (path, v) in injected {
            if let Some(p) = bounded(path, &v, HALF_TURN_ARCSEC, "arcsec") {
                return Some(p);
            }
        }
        for (path, v) in folded {
            if let Some(p) = bounded(path, &v, 2.0 * HALF_TURN_ARCSEC, "arcsec") {
                return Some(p);
            }
        }
        if let Some(p) = &self.paper {
            if let Some(x) = bounded(
                &["paper", "d_alpha_deg"],
                &[p.d_alpha_deg],
                180.0,
                "degrees",
            ) {
                return Some(x);
            }
            if let Some(x) = bounded(&["paper", "d_beta_deg"], &[p.d_beta_deg], 180.0, "degrees") {
                return Some(x);
            }
        }
        if let Some(s) = &self.streams
            && let Some(p) = s.problem(self.frames.len())
        {
            return Some(p);
        }
        let mut first: std::collections::HashMap<u64, usize> =
            std::collections::HashMap::with_capacity(self.frames.len());
        for (k, fr) in self.frames.iter().enumerate() {
            let id = fr.frame_id;
            for (key, q) in [
                ("camera_true", fr.camera_true),
                ("camera_ideal", fr.camera_ideal),
            ] {
                if let Some(m) = unit_problem(q) {
                    return Some((
                        Place::Frame(k, key),
                        format!("frames[{k}] (frame_id {id}): {key}: {m}"),
                    ));
                }
            }
            if let Some(j) = first.insert(id, k) {
                return Some((
                    Place::Frame(k, "frame_id"),
                    format!(
                        "frames[{k}]: frame_id {id} appears twice (first as frames[{j}]); one truth row per frame is expected"
                    ),
                ));
            }
        }
        None
    }
}

impl StreamTruth {
    /// The first value that breaks a rule of [`TruthFile::check`], given the file's frames.
    fn problem(&self, frames: usize) -> Option<(Place, String)> {
        let at = |key: &'static str, what: String| {
            let path: &'static [&'static str] = match key {
                "camera_latency_s" => &["streams", "camera_latency_s"],
                "camera_time_offset_s" => &["streams", "camera_time_offset_s"],
                "tracker_latency_s" => &["streams", "tracker_latency_s"],
                "tracker_time_offset_s" => &["streams", "tracker_time_offset_s"],
                "exposure_s" => &["streams", "exposure_s"],
                "orbit_period_s" => &["streams", "orbit_period_s"],
                "orbit_speed_km_s" => &["streams", "orbit_speed_km_s"],
                "breathing" => &["streams", "breathing"],
                _ => &["streams", "queries"],
            };
            Some((Place::Header(path), format!("streams.{key}: {what}")))
        };
        for (key, latency, offset_key, offset) in [
            (
                "camera_latency_s",
                self.camera_latency_s,
                "camera_time_offset_s",
                self.camera_time_offset_s,
            ),
            (
                "tracker_latency_s",
                self.tracker_latency_s,
                "tracker_time_offset_s",
                self.tracker_time_offset_s,
            ),
        ] {
            if !(latency.is_finite() && latency.abs() <= MAX_LATENCY_S) {
                return at(
                    key,
                    format!("expected seconds within +-{MAX_LATENCY_S}, found {latency}"),
                );
            }
            if offset != -latency {
                return at(
                    offset_key,
                    format!("expected -{key} ({}), found {offset}", -latency),
                );
            }
        }
        if !(self.exposure_s.is_finite() && self.exposure_s >= 0.0) {
            return at(
                "exposure_s",
                format!("expected finite seconds >= 0, found {}", self.exposure_s),
            );
        }
        if let Some(p) = self.orbit_period_s
            && !(p.is_finite() && p > 0.0)
        {
            return at(
                "orbit_period_s",
                format!("expected finite seconds > 0, found {p}"),
            );
        }
        if let Some(v) = self.orbit_speed_km_s
            && !(v.is_finite() && v >= 0.0)
        {
            return at(
                "orbit_speed_km_s",
                format!("expected a finite speed >= 0, found {v}"),
            );
        }
        for (k, h) in self.breathing.iter().enumerate() {
            let (c, s) = (h.cos_arcsec, h.sin_arcsec);
            let amplitudes = [c.0, c.1, c.2, s.0, s.1, s.2];
            if !matches!(h.harmonic, 1 | 2)
                || !amplitudes
                    .iter()
                    .all(|a| a.is_finite() && a.abs() <= MAX_BREATHING_ARCSEC)
            {
                return at(
                    "breathing",
                    format!(
                        "harmonic {k}: expected harmonic 1 or 2 and amplitudes within +-{MAX_BREATHING_ARCSEC} arcsec, found {} and {amplitudes:?}",
                        h.harmonic
                    ),
                );
            }
        }
        if self.queries != frames as u64 {
            return at(
                "queries",
                format!(
                    "expected the number of frames ({frames}), found {}",
                    self.queries
                ),
            );
        }
        None
    }
}

/// Half a turn, arcsec: the largest injected angle a scenario may give.
const HALF_TURN_ARCSEC: f64 = 648_000.0;
/// The largest latency a scenario may give, seconds.
const MAX_LATENCY_S: f64 = 10.0;
/// The largest breathing amplitude a scenario may give, arcsec.
const MAX_BREATHING_ARCSEC: f64 = 3_600.0;

/// Where a value of a truth file is.
enum Place {
    /// A header field, by its path of keys.
    Header(&'static [&'static str]),
    /// A field of the frame of this index.
    Frame(usize, &'static str),
}

/// Why `q` is not a unit quaternion, if it is not.
fn unit_problem(q: Wxyz) -> Option<String> {
    boresight_frames::Rotation::<boresight_frames::Icrs, boresight_frames::Camera>::from_wxyz([
        q.0, q.1, q.2, q.3,
    ])
    .err()
    .map(|e| format!("expected a unit quaternion (w, x, y, z), found {q:?}: {e}"))
}

/// The line and column of `key` in the `k`-th frame (0-based): the frame is the one holding
/// the `k`-th `frame_id` after `frames`, from its opening bracket (its fields in any order).
fn frame_key(text: &str, k: usize, key: &str) -> Option<(usize, usize)> {
    use crate::locate::{find_key, line_column};
    let mut at = find_key(text, 0, "frames")?;
    for _ in 0..=k {
        at = find_key(text, at + 1, "frame_id")?;
    }
    // The frame's bracket: the last one before `frame_id` that opens an element of the list
    // (after `[` or `,`), not a tuple value such as a quaternion.
    let mut end = at;
    let start = loop {
        let Some(i) = text[..end].rfind(['(', '{']) else {
            break at;
        };
        if matches!(text[..i].trim_end().chars().next_back(), Some('[' | ',')) {
            break i;
        }
        end = i;
    };
    let found = find_key(text, start, key).unwrap_or(at);
    Some(line_column(text, found))
}

impl TruthFile {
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
