//! The calibration file (RON): what `boresight calibrate` writes and `boresight predict`
//! reads back.
//!
//! ```text
//! (
//!     format_version: 1,
//!     model: Full,                       // Full, TwoAngle or Paper
//!     telemetry: "train.csv",            // where the frames came from
//!     tracker_to_body: (w, x, y, z),     // the system's mounts the model was fitted with
//!     body_to_gimbal_base: (w, x, y, z),
//!     chain: (                           // the model that predicts, A4 = M C4 N C3 B C2 C1 A0
//!         base_arcsec: (x, y, z),
//!         nonorthogonality_arcsec: g,
//!         mounting_arcsec: (x, y, z),
//!     ),
//!     parameters: [(name: "base_x", value_arcsec: 12.3, sigma_arcsec: Some(0.4)), ...],
//!     correlations: Some([[1.0, ...], ...]),   // in the order of `parameters`
//!     observability: (verdict: Full, rank: 7, condition_number: Some(41.0),
//!                     unobservable: [], diagnosis: "..."),
//!     residuals: (rms_arcsec: (x, y, roll), ...),
//!     frames: (rows: 1000, with_camera: 720, used: 700, without_camera: [..],
//!              rejected: [(frame_id: 17, line: 19, reason: "...")], down_weighted: [..]),
//!     skipped_rows: [(line: 40, column: "outer_deg", value: "abc", reason: "...")],
//! )
//! ```
//!
//! The model is always written as the seven chain parameters of
//! `boresight_frames::misalignment::ChainErrors` (the two-angle and paper models as `B = I`,
//! `gamma = 0`, `M = T`), so that one predictor serves all three; `parameters` are the
//! estimated quantities of the model kind, with their 1-sigma (`None`: not estimable from the
//! poses, see `observability.unobservable`). Angles in arcseconds, quaternions scalar first,
//! `v_to = R(q) v_from`.
//!
//! [`Calibration::parse`] checks everything it reads: RON syntax and unknown fields (error at
//! the line and column of the text), then values (finite numbers, unit quaternions within
//! 1e-6, correlations square, matching the parameters and within [-1, 1], counts consistent),
//! each error naming the file, line, column and field.
//!
//! The same content is also written as JSON ([`Calibration::to_json`]: the fields above by the
//! same names, tuples as arrays, `None` as `null`, the enums as strings such as `"Full"`), for
//! Python and MATLAB. [`Calibration::parse_json`] checks it exactly as the RON reader does, and
//! [`Calibration::parse_any`] reads either, by the file's extension or, without one it knows,
//! by the first character that is not white space (`{` for JSON).

use serde::{Deserialize, Serialize};

use boresight_calib::CalibratedModel;
use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{ARCSEC_PER_RAD, Body, GimbalBase, Rotation, StarTracker};

use crate::system::line_of;

/// The format version this crate writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Slack on the bounds of a correlation coefficient (rounding of `c_ij / sqrt(c_ii c_jj)`).
const CORRELATION_SLACK: f64 = 1e-9;

/// Which model a calibration estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// The full physical chain: base misalignment (3), non-orthogonality (1), mounting (3).
    Full,
    /// The paper's constant `T` done right: `d_alpha`, `d_beta` and the roll, weighted, robust.
    TwoAngle,
    /// The paper's estimator as published: `d_alpha`, `d_beta` by arccos / arcsin and means.
    Paper,
}

impl ModelKind {
    /// The name used on the command line (`full`, `two-angle`, `paper`).
    pub fn cli_name(self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::TwoAngle => "two-angle",
            Self::Paper => "paper",
        }
    }

    /// The model of a command-line name.
    pub fn from_cli_name(name: &str) -> Option<Self> {
        [Self::Full, Self::TwoAngle, Self::Paper]
            .into_iter()
            .find(|k| k.cli_name() == name)
    }
}

/// The chain errors of the model that predicts, arcseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainArcsec {
    /// Rotation vector of the base misalignment `B`, arcsec.
    pub base_arcsec: (f64, f64, f64),
    /// Non-orthogonality `gamma`, arcsec.
    pub nonorthogonality_arcsec: f64,
    /// Rotation vector of the camera mounting `M`, arcsec.
    pub mounting_arcsec: (f64, f64, f64),
}

impl ChainArcsec {
    /// From chain errors in radians.
    pub fn from_chain(chain: &ChainErrors) -> Self {
        let p = chain.to_parameters().map(|v| v * ARCSEC_PER_RAD);
        Self {
            base_arcsec: (p[0], p[1], p[2]),
            nonorthogonality_arcsec: p[3],
            mounting_arcsec: (p[4], p[5], p[6]),
        }
    }

    /// `[b_x, b_y, b_z, gamma, m_x, m_y, m_z]`, arcsec.
    pub fn to_array(&self) -> [f64; 7] {
        let (b, m) = (self.base_arcsec, self.mounting_arcsec);
        [b.0, b.1, b.2, self.nonorthogonality_arcsec, m.0, m.1, m.2]
    }

    /// The chain errors in radians.
    pub fn to_chain(&self) -> ChainErrors {
        ChainErrors::from_parameters(&self.to_array().map(|v| v / ARCSEC_PER_RAD))
    }
}

/// One estimated parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    /// Its name (`base_x` ... for the full model, `d_alpha`, `d_beta`, `roll` otherwise).
    pub name: String,
    /// Estimate, arcsec.
    pub value_arcsec: f64,
    /// 1-sigma, arcsec; `None` when the poses do not determine it.
    pub sigma_arcsec: Option<f64>,
}

/// Whether the poses determine the model's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ObservableVerdict {
    /// Every parameter is observable.
    Full,
    /// Some combinations are not; they are named in `unobservable`.
    Deficient,
}

/// A parameter combination the poses cannot see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Unobservable {
    /// The combination written out, e.g. `base_x - mounting_x`.
    pub description: String,
    /// Coefficients over the parameters, in their order.
    pub coefficients: Vec<f64>,
}

/// A parameter combination the poses do determine, for a `Deficient` verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Observable {
    /// The combination written out, e.g. `base_x + 1.0000 mounting_x`.
    pub description: String,
    /// Coefficients over the parameters, in their order.
    pub coefficients: Vec<f64>,
    /// Its 1-sigma, arcsec.
    pub sigma_arcsec: f64,
}

/// The observability of the calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Observability {
    /// The verdict.
    pub verdict: ObservableVerdict,
    /// Rank of the weighted Jacobian (the number of parameters for the constant-`T` models).
    pub rank: usize,
    /// Largest over smallest kept singular value (full model only).
    pub condition_number: Option<f64>,
    /// The unobservable combinations (empty for a `Full` verdict).
    pub unobservable: Vec<Unobservable>,
    /// For a `Deficient` verdict, the combinations the poses do determine, with their sigmas
    /// (absent from the file when empty, and for a `Full` verdict: the parameters themselves
    /// are).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub observable: Vec<Observable>,
    /// A plain statement of the situation.
    pub diagnosis: String,
}

/// Residual statistics over the frames used, arcsec.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResidualStats {
    /// RMS of `log(A4 (model A4)^-1)` per camera axis `(x, y, roll)` over the used frames.
    pub rms_arcsec: (f64, f64, f64),
    /// RMS of the cross-axis (boresight) residual `sqrt(x^2 + y^2)` over the used frames.
    pub boresight_rms_arcsec: f64,
    /// Largest boresight residual over the used frames.
    pub boresight_max_arcsec: f64,
    /// `sum(w d^2) / dof`: about 1 when the telemetry's sigmas describe the spread (`None`
    /// for the paper's estimator, which uses no sigmas).
    pub variance_factor: Option<f64>,
}

/// A frame that counted for less than a full weight, or not at all.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameNote {
    /// The frame's `frame_id`.
    pub frame_id: u64,
    /// Its line in the telemetry file.
    pub line: u64,
    /// Why.
    pub reason: String,
}

/// What happened to the telemetry's frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameAccount {
    /// Good rows read (skipped rows are in `skipped_rows`).
    pub rows: usize,
    /// Rows with a camera solution.
    pub with_camera: usize,
    /// Frames that counted in the estimate (with a weight > 0).
    pub used: usize,
    /// `frame_id`s of the rows without a camera solution (counted, not used).
    pub without_camera: Vec<u64>,
    /// Frames rejected (weight 0), with the reason.
    pub rejected: Vec<FrameNote>,
    /// Frames used with less than a full weight, with the reason.
    pub down_weighted: Vec<FrameNote>,
}

/// A telemetry row skipped by `--skip-bad-rows`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkippedRow {
    /// Line in the telemetry file.
    pub line: u64,
    /// The column (empty when the row as a whole was wrong).
    pub column: String,
    /// The value as written.
    pub value: String,
    /// Why.
    pub reason: String,
}

/// The calibration file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The model estimated.
    pub model: ModelKind,
    /// The telemetry file's name.
    pub telemetry: String,
    /// `C1` of the system file, `(w, x, y, z)`.
    pub tracker_to_body: (f64, f64, f64, f64),
    /// `C2` of the system file, `(w, x, y, z)`.
    pub body_to_gimbal_base: (f64, f64, f64, f64),
    /// The chain the prediction uses.
    pub chain: ChainArcsec,
    /// The estimated parameters of the model kind.
    pub parameters: Vec<Parameter>,
    /// Correlation coefficients in the order of `parameters` (`None` when some parameter is
    /// not estimable).
    pub correlations: Option<Vec<Vec<f64>>>,
    /// Observability.
    pub observability: Observability,
    /// Residual statistics.
    pub residuals: ResidualStats,
    /// The frames: used, rejected, down-weighted, without a camera solution.
    pub frames: FrameAccount,
    /// Rows skipped as bad, with their reasons.
    pub skipped_rows: Vec<SkippedRow>,
}

/// Why a calibration file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}:{line}:{column}: {message}")]
pub struct CalibrationError {
    /// The file.
    pub source_name: String,
    /// 1-based line (0 when the problem is not at one place in the text).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was wrong and what was expected.
    pub message: String,
}

/// A checked calibration: the file and the model it describes.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The file's content.
    pub file: CalibrationFile,
    /// The model (mounts and chain) that predicts.
    pub model: CalibratedModel,
}

fn q4((w, x, y, z): (f64, f64, f64, f64)) -> [f64; 4] {
    [w, x, y, z]
}

fn tuple4(q: [f64; 4]) -> (f64, f64, f64, f64) {
    (q[0], q[1], q[2], q[3])
}

/// A quaternion as a file writes it, `(w, x, y, z)`.
pub type Wxyz = (f64, f64, f64, f64);

/// `(tracker_to_body, body_to_gimbal_base)` of the mounts, as the calibration file writes them.
pub fn mounts_wxyz(mounts: &Mounts) -> (Wxyz, Wxyz) {
    (
        tuple4(mounts.tracker_to_body.to_wxyz()),
        tuple4(mounts.body_to_gimbal_base.to_wxyz()),
    )
}

impl Calibration {
    /// A small calibration that fills every field of the file (a deficient verdict, a
    /// rejected and a down-weighted frame, a skipped row): for documentation and for tests of
    /// the reader.
    pub fn example() -> Result<Self, CalibrationError> {
        let file = CalibrationFile {
            format_version: FORMAT_VERSION,
            model: ModelKind::Full,
            telemetry: "train.csv".into(),
            tracker_to_body: (1.0, 0.0, 0.0, 0.0),
            body_to_gimbal_base: (0.5, 0.5, 0.5, 0.5),
            chain: ChainArcsec {
                base_arcsec: (120.5, -80.25, 200.0),
                nonorthogonality_arcsec: 45.0,
                mounting_arcsec: (-300.0, 150.0, 600.125),
            },
            parameters: ChainErrors::PARAMETER_NAMES
                .iter()
                .enumerate()
                .map(|(i, name)| Parameter {
                    name: (*name).into(),
                    value_arcsec: i as f64 * 10.5 - 20.0,
                    sigma_arcsec: (i != 3).then_some(0.25 + i as f64),
                })
                .collect(),
            correlations: Some(
                (0..7)
                    .map(|i| (0..7).map(|j| if i == j { 1.0 } else { -0.3 }).collect())
                    .collect(),
            ),
            observability: Observability {
                verdict: ObservableVerdict::Deficient,
                rank: 6,
                condition_number: Some(42.5),
                unobservable: vec![Unobservable {
                    description: "nonorthogonality - mounting_z".into(),
                    coefficients: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0],
                }],
                observable: vec![Observable {
                    description: "nonorthogonality + mounting_z".into(),
                    coefficients: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
                    sigma_arcsec: 2.5,
                }],
                diagnosis: "the inner angle did not vary".into(),
            },
            residuals: ResidualStats {
                rms_arcsec: (1.5, 1.25, 20.0),
                boresight_rms_arcsec: 1.9,
                boresight_max_arcsec: 7.5,
                variance_factor: Some(1.05),
            },
            frames: FrameAccount {
                rows: 6,
                with_camera: 5,
                used: 3,
                without_camera: vec![4],
                rejected: vec![FrameNote {
                    frame_id: 2,
                    line: 4,
                    reason: "rejected: scaled distance 40 > 6".into(),
                }],
                down_weighted: vec![FrameNote {
                    frame_id: 3,
                    line: 5,
                    reason: "Huber weight 0.8".into(),
                }],
            },
            skipped_rows: vec![SkippedRow {
                line: 9,
                column: "outer_deg".into(),
                value: "abc".into(),
                reason: "expected a number".into(),
            }],
        };
        Calibration::new(file, "example.ron", "")
    }

    /// Checks a calibration file's content and builds its model.
    pub fn new(
        file: CalibrationFile,
        source_name: &str,
        text: &str,
    ) -> Result<Self, CalibrationError> {
        let fail = |field: &str, message: String| CalibrationError {
            source_name: source_name.to_owned(),
            line: line_of(text, field),
            column: 1,
            message: format!("{field}: {message}"),
        };
        if file.format_version != FORMAT_VERSION {
            return Err(fail(
                "format_version",
                format!(
                    "expected {FORMAT_VERSION}, found {} (written by another version)",
                    file.format_version
                ),
            ));
        }
        let tracker_to_body = Rotation::<StarTracker, Body>::from_wxyz(q4(file.tracker_to_body))
            .map_err(|e| fail("tracker_to_body", e.to_string()))?;
        let body_to_gimbal_base =
            Rotation::<Body, GimbalBase>::from_wxyz(q4(file.body_to_gimbal_base))
                .map_err(|e| fail("body_to_gimbal_base", e.to_string()))?;
        let chain = file.chain.to_array();
        if !chain.iter().all(|v| v.is_finite()) {
            return Err(fail(
                "chain",
                format!("expected finite angles in arcsec, found {chain:?}"),
            ));
        }
        let n = file.parameters.len();
        if n == 0 || n > 7 {
            return Err(fail(
                "parameters",
                format!("expected 1 to 7 parameters, found {n}"),
            ));
        }
        for p in &file.parameters {
            let sigma_ok = p.sigma_arcsec.is_none_or(|s| s.is_finite() && s >= 0.0);
            if !p.value_arcsec.is_finite() || !sigma_ok || p.name.is_empty() {
                return Err(fail(
                    "parameters",
                    format!(
                        "parameter `{}`: expected a name, a finite value and a finite sigma >= 0, found {} +- {:?}",
                        p.name, p.value_arcsec, p.sigma_arcsec
                    ),
                ));
            }
        }
        if let Some(c) = &file.correlations {
            let square = c.len() == n && c.iter().all(|row| row.len() == n);
            if !square {
                return Err(fail(
                    "correlations",
                    format!("expected a {n} x {n} matrix (one row and column per parameter)"),
                ));
            }
            let bound = 1.0 + CORRELATION_SLACK;
            if let Some(v) = c
                .iter()
                .flatten()
                .find(|v| !(v.is_finite() && v.abs() <= bound))
            {
                return Err(fail(
                    "correlations",
                    format!("expected coefficients within [-1, 1], found {v}"),
                ));
            }
        }
        let o = &file.observability;
        if o.rank > n {
            return Err(fail(
                "observability",
                format!("rank {} exceeds the {n} parameters", o.rank),
            ));
        }
        if let Some(c) = o.condition_number
            && !(c.is_finite() && c >= 1.0)
        {
            return Err(fail(
                "condition_number",
                format!("expected a finite number >= 1, found {c}"),
            ));
        }
        if let Some(u) = o
            .unobservable
            .iter()
            .find(|u| u.coefficients.len() != n || !u.coefficients.iter().all(|v| v.is_finite()))
        {
            return Err(fail(
                "unobservable",
                format!(
                    "`{}`: expected {n} finite coefficients, found {:?}",
                    u.description, u.coefficients
                ),
            ));
        }
        if let Some(c) = o.observable.iter().find(|c| {
            c.coefficients.len() != n
                || !c.coefficients.iter().all(|v| v.is_finite())
                || !(c.sigma_arcsec.is_finite() && c.sigma_arcsec >= 0.0)
        }) {
            return Err(fail(
                "observable",
                format!(
                    "`{}`: expected {n} finite coefficients and a finite sigma >= 0, found {:?}                      and {}",
                    c.description, c.coefficients, c.sigma_arcsec
                ),
            ));
        }
        let r = &file.residuals;
        let stats = [
            r.rms_arcsec.0,
            r.rms_arcsec.1,
            r.rms_arcsec.2,
            r.boresight_rms_arcsec,
            r.boresight_max_arcsec,
            r.variance_factor.unwrap_or(0.0),
        ];
        if !stats.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(fail(
                "residuals",
                format!("expected finite statistics >= 0, found {stats:?}"),
            ));
        }
        let f = &file.frames;
        if f.with_camera > f.rows || f.used > f.with_camera {
            return Err(fail(
                "frames",
                format!(
                    "expected used ({}) <= with_camera ({}) <= rows ({})",
                    f.used, f.with_camera, f.rows
                ),
            ));
        }
        if f.without_camera.len() != f.rows - f.with_camera {
            return Err(fail(
                "without_camera",
                format!(
                    "{} frame ids listed, expected rows - with_camera = {}",
                    f.without_camera.len(),
                    f.rows - f.with_camera
                ),
            ));
        }
        if f.rejected.len() > f.with_camera - f.used {
            return Err(fail(
                "rejected",
                format!(
                    "{} frames listed, at most with_camera - used = {}",
                    f.rejected.len(),
                    f.with_camera - f.used
                ),
            ));
        }
        let model = CalibratedModel {
            mounts: Mounts {
                tracker_to_body,
                body_to_gimbal_base,
            },
            chain: file.chain.to_chain(),
        };
        Ok(Self { file, model })
    }

    /// Parses and checks a calibration file.
    pub fn parse(text: &str, source_name: &str) -> Result<Self, CalibrationError> {
        let file: CalibrationFile =
            ron::Options::default()
                .from_str(text)
                .map_err(|e| CalibrationError {
                    source_name: source_name.to_owned(),
                    line: e.span.start.line,
                    column: e.span.start.col,
                    message: e.code.to_string(),
                })?;
        Self::new(file, source_name, text)
    }

    /// Parses and checks a calibration file written as JSON ([`Calibration::to_json`]), with
    /// the checks of [`Calibration::parse`]; errors name the file, line, column and field.
    pub fn parse_json(text: &str, source_name: &str) -> Result<Self, CalibrationError> {
        let file: CalibrationFile = serde_json::from_str(text).map_err(|e| CalibrationError {
            source_name: source_name.to_owned(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let json_text = json_keys_as_ron(text);
        Self::new(file, source_name, &json_text)
    }

    /// Parses a calibration file in either format: JSON when `source_name` ends in `.json`,
    /// RON when it ends in `.ron`, otherwise JSON when the text starts with `{`.
    pub fn parse_any(text: &str, source_name: &str) -> Result<Self, CalibrationError> {
        if is_json(text, source_name) {
            Self::parse_json(text, source_name)
        } else {
            Self::parse(text, source_name)
        }
    }

    /// The calibration as JSON text (the content of [`Calibration::to_ron`]), which
    /// [`Calibration::parse_json`] reads back to the same value.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.file)
            .map(|t| t + "\n")
            .unwrap_or_else(|e| {
                format!("{{\"error\": \"could not write the calibration: {e}\"}}\n")
            })
    }

    /// The calibration as a file's text, which [`Calibration::parse`] reads back to the same
    /// value.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(&self.file, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* could not write the calibration: {e} */"))
    }
}

/// Whether a file is JSON: by its extension (`.json`, `.ron`), else by its first character
/// that is not white space (`{`).
pub fn is_json(text: &str, source_name: &str) -> bool {
    let lower = source_name.to_ascii_lowercase();
    if lower.ends_with(".json") {
        true
    } else if lower.ends_with(".ron") {
        false
    } else {
        text.trim_start().starts_with('{')
    }
}

/// JSON text with each line's leading `"key"` unquoted, so that the field finder of the RON
/// reader (a line starting with the field's name) finds the same lines in JSON.
fn json_keys_as_ron(text: &str) -> String {
    text.lines()
        .map(|l| {
            let t = l.trim_start();
            match t.strip_prefix('"').and_then(|r| r.split_once('"')) {
                Some((key, rest)) => format!("{key}{rest}"),
                None => t.to_owned(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Calibration {
        Calibration::example().unwrap()
    }

    #[test]
    fn round_trips_exactly() {
        let c = sample();
        let again = Calibration::parse(&c.to_ron(), "again.ron").unwrap();
        // Shortest round-trip float formatting: the values come back bit for bit.
        assert_eq!(c, again);
    }

    #[test]
    fn json_round_trips_to_the_same_calibration_as_ron() {
        let c = sample();
        let from_ron = Calibration::parse(&c.to_ron(), "c.ron").unwrap();
        let json = from_ron.to_json();
        let from_json = Calibration::parse_json(&json, "c.json").unwrap();
        // Shortest round-trip float formatting in both: bit for bit.
        assert_eq!(from_json, c);
        assert_eq!(Calibration::parse_any(&json, "c.json").unwrap(), c);
        assert_eq!(Calibration::parse_any(&json, "calibration").unwrap(), c);
        assert_eq!(
            Calibration::parse_any(&c.to_ron(), "calibration").unwrap(),
            c
        );
        // The same content: every field of the file is in the JSON, by the same name.
        for field in [
            "format_version",
            "observable",
            "skipped_rows",
            "down_weighted",
        ] {
            assert!(json.contains(&format!("\"{field}\"")), "{field}");
        }
    }

    #[test]
    fn json_errors_name_line_and_field() {
        let text = sample().to_json();
        // A syntax error: serde_json's line and column.
        let bad = text.replacen("\"format_version\": 1", "\"format_version\": one", 1);
        let e = Calibration::parse_json(&bad, "c.json").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        assert!(e.to_string().starts_with("c.json:2:"), "{e}");
        // A value error: the line of the field, as in RON.
        let bad = text.replacen(
            "\"body_to_gimbal_base\": [\n    0.5,",
            "\"body_to_gimbal_base\": [\n    0.9,",
            1,
        );
        assert_ne!(bad, text, "{text}");
        let e = Calibration::parse_json(&bad, "c.json").unwrap_err();
        let line = 1 + text
            .lines()
            .position(|l| l.contains("\"body_to_gimbal_base\""))
            .unwrap();
        assert_eq!(e.line, line, "{e}");
        assert!(
            e.message.contains("body_to_gimbal_base") && e.message.contains("norm"),
            "{e}"
        );
        // An unknown field.
        let bad = text.replacen("  \"telemetry\":", "  \"colour\": 3,\n  \"telemetry\":", 1);
        let e = Calibration::parse_json(&bad, "c.json").unwrap_err();
        assert!(e.message.contains("colour"), "{e}");
        // A RON file named .json is a JSON error, not a silent misread.
        assert!(Calibration::parse_any(&sample().to_ron(), "c.json").is_err());
    }

    #[test]
    fn errors_name_line_column_and_field() {
        let text = sample().to_ron();
        // A syntax error: the column of the bad token.
        let bad = text.replacen("format_version: 1", "format_version: one", 1);
        let e = Calibration::parse(&bad, "c.ron").unwrap_err();
        // `    format_version: one`: the value starts at column 21; ron's span starts at the
        // blank before it (column 20).
        assert_eq!(e.line, 2, "{e}");
        assert!((20..=21).contains(&e.column), "{e}");
        assert!(e.to_string().starts_with("c.ron:2:"), "{e}");
        // A value error: the line of the field.
        let bad = text.replacen(
            "body_to_gimbal_base: (0.5,",
            "body_to_gimbal_base: (0.9,",
            1,
        );
        let e = Calibration::parse(&bad, "c.ron").unwrap_err();
        let line = 1 + text
            .lines()
            .position(|l| l.contains("body_to_gimbal_base"))
            .unwrap();
        assert_eq!(e.line, line, "{e}");
        assert!(e.message.contains("norm"), "{e}");
        // An unknown field.
        let bad = text.replacen("    telemetry:", "    colour: 3,\n    telemetry:", 1);
        let e = Calibration::parse(&bad, "c.ron").unwrap_err();
        assert!(e.message.contains("colour"), "{e}");
        // A correlation out of range.
        let bad = text.replacen("-0.3", "-1.3", 1);
        let e = Calibration::parse(&bad, "c.ron").unwrap_err();
        assert!(e.message.contains("correlations"), "{e}");
        // An observable combination with a negative sigma.
        assert!(text.contains("sigma_arcsec: 2.5"), "{text}");
        let bad = text.replacen("sigma_arcsec: 2.5", "sigma_arcsec: -2.5", 1);
        let e = Calibration::parse(&bad, "c.ron").unwrap_err();
        assert!(e.message.contains("observable"), "{e}");
        // A file without the list (as written for a `Full` verdict, and before it existed)
        // reads with none.
        let lines: Vec<&str> = text.lines().collect();
        let start = lines
            .iter()
            .position(|l| l.trim_start() == "observable: [")
            .unwrap();
        let indent = lines[start].len() - lines[start].trim_start().len();
        let end = start
            + lines[start..]
                .iter()
                .position(|l| l.len() - l.trim_start().len() == indent && l.trim() == "],")
                .unwrap();
        let without = [&lines[..start], &lines[end + 1..]].concat().join("\n");
        let c = Calibration::parse(&without, "c.ron").unwrap();
        assert!(c.file.observability.observable.is_empty());
    }
}
