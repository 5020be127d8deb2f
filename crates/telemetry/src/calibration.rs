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
//!     gimbal_range: Some((outer_deg: (-90.0, 89.8), inner_deg: (-30.0, 60.0))), // used frames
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
//! 1e-6, correlations square, matching the parameters and within [-1, 1], counts consistent,
//! the noise found finite and >= 0), each error naming the file, line, column and field.
//!
//! The same content is also written as JSON ([`Calibration::to_json`]: the fields above by the
//! same names, tuples as arrays, `None` as `null`, the enums as strings such as `"Full"`), for
//! Python and MATLAB. [`Calibration::parse_json`] checks it exactly as the RON reader does, and
//! [`Calibration::parse_any`] reads either, by the file's extension or, without one it knows,
//! by the first character that is not white space (`{` for JSON).

mod check;
mod example;
mod file;
mod range;
#[cfg(test)]
mod tests;

pub use file::{
    AberrationFound, CalibrationFile, ChainArcsec, FORMAT_VERSION, FrameAccount, FrameNote,
    ModelKind, NoiseFound, Observability, Observable, ObservableVerdict, OffsetLoop, OffsetStep,
    Parameter, ResidualStats, SkipCounts, SkippedRow, StreamsFound, TermParameter, TermsFound,
    Unlisted, Unobservable, Wxyz, mounts_wxyz,
};
pub use range::{GimbalRange, RANGE_MARGIN_DEG, RangeBuilder};

use boresight_calib::{
    CalibratedModel, NoiseComponents, ParameterCovariance, PredictionUncertainty,
};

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

impl Calibration {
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

impl Calibration {
    /// What the calibration knows of its own uncertainty, for the predictions' sigmas: the
    /// parameters' covariance (from their sigmas and correlations) and the noise it found
    /// (the stated covariances and no jitter for a file without `noise`). `None` when some
    /// parameter has no sigma (a deficient calibration: its predictions' uncertainty is not
    /// known).
    pub fn uncertainty(&self) -> Option<PredictionUncertainty> {
        let f = &self.file;
        let sigmas: Vec<f64> = f
            .parameters
            .iter()
            .map(|p| p.sigma_arcsec.map(|s| s / boresight_frames::ARCSEC_PER_RAD))
            .collect::<Option<_>>()?;
        let corr = |i: usize, j: usize| {
            if i == j {
                1.0
            } else {
                f.correlations
                    .as_ref()
                    .and_then(|c| c.get(i)?.get(j).copied())
                    .unwrap_or(0.0)
            }
        };
        let cov = |i: usize, j: usize| sigmas[i] * sigmas[j] * corr(i, j);
        if let Some(t) = &f.terms {
            // Chain and terms: each sigma back in its parameter's unit.
            let mut all = sigmas.clone();
            for (p, unit) in t.parameters.iter().zip(&t.model.units()[7..]) {
                all.push(p.sigma? / unit.report().0);
            }
            let c = t.correlations.as_ref()?;
            let n = all.len();
            let covariance = (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| {
                            let r = c.get(i).and_then(|row| row.get(j)).copied();
                            all[i] * all[j] * r.unwrap_or(0.0)
                        })
                        .collect()
                })
                .collect();
            let noise = f
                .noise
                .as_ref()
                .map_or(NoiseComponents::STATED, NoiseFound::components);
            return Some(PredictionUncertainty {
                parameters: ParameterCovariance::ChainAndTerms(covariance),
                noise,
            });
        }
        let parameters = match (f.model, sigmas.len()) {
            (ModelKind::Full, 7) => ParameterCovariance::Chain(Box::new(
                [0, 1, 2, 3, 4, 5, 6].map(|i| [0, 1, 2, 3, 4, 5, 6].map(|j| cov(i, j))),
            )),
            (ModelKind::TwoAngle, 3) => ParameterCovariance::Angles {
                covariance: [0, 1, 2].map(|i| [0, 1, 2].map(|j| cov(i, j))),
                roll_known: true,
            },
            (ModelKind::Paper, 2) => ParameterCovariance::Angles {
                covariance: [
                    [cov(0, 0), cov(0, 1), 0.0],
                    [cov(1, 0), cov(1, 1), 0.0],
                    [0.0, 0.0, 0.0],
                ],
                roll_known: false,
            },
            _ => return None,
        };
        let noise = f
            .noise
            .as_ref()
            .map_or(NoiseComponents::STATED, NoiseFound::components);
        Some(PredictionUncertainty { parameters, noise })
    }
}
