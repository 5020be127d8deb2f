//! FRAMES.json: the interchange format of measured centroids, frame by frame.
//!
//! ```json
//! {"fov_deg": 5.0, "width_px": 1024, "height_px": 1024, "epoch_year": 2025.0,
//!  "frames": [{"id": 17, "centroids": [[512.3, 100.25], [80.0, 900.5]],
//!              "flux": [5400.0, 1200.0], "prior_q": [1.0, 0.0, 0.0, 0.0],
//!              "truth": {"anything": "kept, not interpreted"}}]}
//! ```
//!
//! - Centroids are brightest first, in the pixel convention of [`crate::camera`] (x right,
//!   y down, origin at the top-left corner; pixel column `i` centred at `x = i + 0.5`).
//! - The camera is the pinhole of [`CameraModel::pinhole`]: `f = (W/2) / tan(fov/2)`,
//!   principal point at the image centre.
//! - `epoch_year`, `flux`, `prior_q` (ICRS -> camera, scalar first `[w, x, y, z]`),
//!   `truth`, and for a calibration from sensor streams `time` (a time tag with its scale,
//!   or seconds since the system file's epoch) and `exposure_s`, are optional. Unknown top-level or per-frame keys (for example the metadata that
//!   `make_frames.py` writes) are ignored.
//!
//! [`FramesFile::from_json_str`] parses and validates; errors name the source, and the line
//! and column (syntax, types) or the frame and field (values) that are wrong.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::{CameraModel, DetectorError};

/// A whole FRAMES.json file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramesFile {
    /// Horizontal field of view, degrees, in `(0, 120)` (checked by [`FramesFile::parse`]).
    pub fov_deg: f64,
    /// Image width, pixels (> 0).
    pub width_px: u32,
    /// Image height, pixels (> 0).
    pub height_px: u32,
    /// Epoch of the observations (Julian year), for proper motion; optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epoch_year: Option<f64>,
    /// The frames, in order.
    pub frames: Vec<FrameEntry>,
}

/// One frame of a FRAMES.json file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameEntry {
    /// The caller's identifier of the frame, echoed in results.
    pub id: u64,
    /// Centroids `[x, y]`, pixels, brightest first.
    pub centroids: Vec<[f64; 2]>,
    /// Integrated flux of each centroid (any linear unit), same length as `centroids`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flux: Option<Vec<f64>>,
    /// Prior attitude ICRS -> camera, unit quaternion `[w, x, y, z]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_q: Option<[f64; 4]>,
    /// Whatever the generator knew (kept verbatim, never interpreted here).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<serde_json::Value>,
    /// The frame's time as the camera stamps it, for a calibration from sensor streams
    /// (`boresight calibrate --tracker ... --frames`): a time tag with its scale
    /// (`"2026-03-01T12:00:00.125 UTC"`) or seconds since the system file's epoch; read by
    /// the telemetry crate's timeline, not here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<FrameTime>,
    /// The exposure, seconds (with `time`; absent: 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure_s: Option<f64>,
}

/// A frame's `time`: a time tag with its scale, or seconds since an epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FrameTime {
    /// Seconds since the system file's epoch.
    Seconds(f64),
    /// A time tag, ISO 8601 and a time scale (`2026-03-01T12:00:00.125 UTC`).
    Tag(String),
}

impl FrameTime {
    /// As the text of a telemetry time cell (seconds in the shortest form that reads back
    /// to the same `f64`).
    pub fn cell_text(&self) -> String {
        match self {
            Self::Seconds(s) => s.to_string(),
            Self::Tag(t) => t.clone(),
        }
    }
}

impl FrameEntry {
    /// The instrumental magnitude of centroid `i` from its flux ([`crate::flux_magnitude`]):
    /// `None` when the frame has no fluxes, no flux at `i`, or one that is not finite and
    /// positive.
    pub fn flux_magnitude(&self, i: usize) -> Option<f64> {
        self.flux
            .as_ref()
            .and_then(|f| f.get(i).copied())
            .and_then(crate::flux_magnitude)
    }
}

/// Why a FRAMES.json text was refused.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FramesFileError {
    /// The text is not JSON of the expected shape (syntax, a missing field, a wrong type).
    #[error("{source_name}:{line}:{column}: {message}")]
    Json {
        /// Where the text came from (a file name).
        source_name: String,
        /// Line reported by serde_json (1-based).
        line: usize,
        /// Column reported by serde_json (1-based).
        column: usize,
        /// serde_json's description, which names the field and what it expected.
        message: String,
    },
    /// A header field has an invalid value.
    #[error("{source_name}: field `{field}` = {value}: expected {expected}")]
    BadHeader {
        /// Where the text came from.
        source_name: String,
        /// The field's name.
        field: &'static str,
        /// The value found.
        value: f64,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// A frame has an invalid value.
    #[error(
        "{source_name}: frame {index} (id {id}), field `{field}`: {found}; expected {expected}"
    )]
    BadFrame {
        /// Where the text came from.
        source_name: String,
        /// Position of the frame in `frames` (0-based).
        index: usize,
        /// The frame's `id`.
        id: u64,
        /// The field's name.
        field: &'static str,
        /// What was found.
        found: String,
        /// What a valid value looks like.
        expected: &'static str,
    },
}

/// The JSON object key whose value contains the 1-based `line`, `column` position (the
/// last `"key":` before it), if any.
fn key_before(text: &str, line: usize, column: usize) -> Option<String> {
    let line_start: usize = text
        .split_inclusive('\n')
        .take(line.checked_sub(1)?)
        .map(str::len)
        .sum();
    let rest = text.get(line_start..)?;
    let in_line: usize = rest.chars().take(column).map(char::len_utf8).sum();
    let prefix = text.get(..line_start + in_line)?;
    // Walk back to a ':' whose previous non-blank is the closing quote of a key.
    for (i, c) in prefix.char_indices().rev() {
        if c != ':' {
            continue;
        }
        let before = prefix.get(..i)?.trim_end();
        let Some(inner) = before.strip_suffix('"') else {
            continue;
        };
        let open = inner.rfind('"')?;
        let key = inner.get(open + 1..)?;
        if !key.is_empty() && key.len() <= 64 && !key.contains(['{', '}', ',']) {
            return Some(key.to_owned());
        }
    }
    None
}

/// How far outside the image a centroid may lie and still be used, pixels.
pub const CENTROID_MARGIN_PX: f64 = 2.0;

/// Tolerance on `|q| - 1` for a prior quaternion: files carry a limited number of digits.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

impl FramesFile {
    /// Parses and validates FRAMES.json text; `source_name` (a file name) is used in errors.
    ///
    /// Checks the header ([`FramesFile::parse`]) and every frame ([`FramesFile::check_frame`]):
    /// the first bad frame refuses the file. Readers that answer frame by frame
    /// (`boresight identify`) use [`FramesFile::parse`] and refuse the bad frames alone.
    pub fn from_json_str(text: &str, source_name: &str) -> Result<Self, FramesFileError> {
        let file = Self::parse(text, source_name)?;
        file.validate(source_name)?;
        Ok(file)
    }

    /// Parses FRAMES.json text and checks its header only: `fov_deg` in `(0, 120)`,
    /// `width_px` and `height_px` > 0, `epoch_year` in `[1000, 3000]`. The frames are checked
    /// one by one with [`FramesFile::check_frame`].
    pub fn parse(text: &str, source_name: &str) -> Result<Self, FramesFileError> {
        let file: FramesFile = serde_json::from_str(text).map_err(|e| {
            // serde_json's message ends with " at line L column C"; the position is
            // already in the error's own fields.
            let full = e.to_string();
            let suffix = format!(" at line {} column {}", e.line(), e.column());
            let mut message = full.strip_suffix(&suffix).unwrap_or(&full).to_owned();
            // serde_json names a missing or unknown field but not the field of a bad value:
            // name the key the value belongs to.
            // Text after the end of the document belongs to no field.
            if message.starts_with("trailing") {
                message = format!("{message} after the end of the JSON document");
            } else if !message.contains("field")
                && let Some(key) = key_before(text, e.line(), e.column())
            {
                message = format!("field `{key}`: {message}");
            }
            FramesFileError::Json {
                source_name: source_name.to_owned(),
                line: e.line(),
                column: e.column(),
                message,
            }
        })?;
        file.validate_header(source_name)?;
        Ok(file)
    }

    /// Writes the file as JSON (one line).
    pub fn to_json_string(&self) -> String {
        // Serialising plain numbers, strings and a `serde_json::Value` cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Checks the values that the JSON types do not: the header and every frame (see
    /// [`FramesFile::parse`] and [`FramesFile::check_frame`]).
    pub fn validate(&self, source_name: &str) -> Result<(), FramesFileError> {
        self.validate_header(source_name)?;
        for index in 0..self.frames.len() {
            self.check_frame(index, source_name)?;
        }
        Ok(())
    }

    fn validate_header(&self, source_name: &str) -> Result<(), FramesFileError> {
        let header = |field, value, expected| FramesFileError::BadHeader {
            source_name: source_name.to_owned(),
            field,
            value,
            expected,
        };
        // Identification builds its database for fields narrower than 120 degrees
        // (`boresight_starid::FieldOfView`): a wider one is refused here, by its name.
        if !(self.fov_deg.is_finite() && self.fov_deg > 0.0 && self.fov_deg < 120.0) {
            return Err(header(
                "fov_deg",
                self.fov_deg,
                "a horizontal field of view in (0, 120) degrees",
            ));
        }
        if self.width_px == 0 {
            return Err(header("width_px", 0.0, "at least 1 pixel"));
        }
        if self.height_px == 0 {
            return Err(header("height_px", 0.0, "at least 1 pixel"));
        }
        if let Some(epoch) = self.epoch_year
            && !(1000.0..=3000.0).contains(&epoch)
        {
            return Err(header(
                "epoch_year",
                epoch,
                "a Julian year between 1000 and 3000",
            ));
        }
        Ok(())
    }

    /// Checks frame `index`: every centroid on the image or at most
    /// [`CENTROID_MARGIN_PX`] outside it (`-m <= x <= W + m`, `-m <= y <= H + m`: noise puts
    /// an edge star's centroid a fraction of a pixel outside, as on a real detector), `flux`
    /// (if given) of the same length as `centroids` and finite, `prior_q` (if given) of unit
    /// norm within 1e-6. An index past the end is not an error.
    pub fn check_frame(&self, index: usize, source_name: &str) -> Result<(), FramesFileError> {
        let (w, h) = (f64::from(self.width_px), f64::from(self.height_px));
        let m = CENTROID_MARGIN_PX;
        let Some(frame) = self.frames.get(index) else {
            return Ok(());
        };
        let bad = |field, found: String, expected| FramesFileError::BadFrame {
            source_name: source_name.to_owned(),
            index,
            id: frame.id,
            field,
            found,
            expected,
        };
        for (k, c) in frame.centroids.iter().enumerate() {
            let on_image = (-m..=w + m).contains(&c[0]) && (-m..=h + m).contains(&c[1]);
            if !on_image {
                return Err(bad(
                    "centroids",
                    format!("centroid {k} = [{}, {}]", c[0], c[1]),
                    "a position on the image or at most 2 px outside it, -2 <= x <= width_px + 2 and -2 <= y <= height_px + 2",
                ));
            }
        }
        if let Some(flux) = &frame.flux {
            if flux.len() != frame.centroids.len() {
                return Err(bad(
                    "flux",
                    format!(
                        "{} values for {} centroids",
                        flux.len(),
                        frame.centroids.len()
                    ),
                    "one flux per centroid",
                ));
            }
            if let Some((k, v)) = flux.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(bad("flux", format!("flux {k} = {v}"), "a finite number"));
            }
        }
        if let Some(e) = frame.exposure_s
            && !(e.is_finite() && e >= 0.0)
        {
            return Err(bad("exposure_s", e.to_string(), "an exposure >= 0 seconds"));
        }
        if let Some(FrameTime::Seconds(t)) = frame.time
            && !t.is_finite()
        {
            return Err(bad("time", t.to_string(), "a finite number of seconds"));
        }
        if let Some(q) = frame.prior_q {
            let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            if norm.is_nan() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                return Err(bad(
                    "prior_q",
                    format!("{q:?} of norm {norm}"),
                    "a unit quaternion [w, x, y, z] (norm 1 within 1e-6)",
                ));
            }
        }

        Ok(())
    }

    /// The file's camera: the pinhole of [`CameraModel::pinhole`] with this field of view
    /// and size.
    pub fn camera(&self) -> Result<CameraModel, DetectorError> {
        CameraModel::pinhole(self.width_px, self.height_px, self.fov_deg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_value_is_named_by_its_field_and_line() {
        let text = "{\n  \"fov_deg\": 11.4,\n  \"width_px\": \"wide\",\n  \"height_px\": 768,\n  \"frames\": []\n}\n";
        let e = FramesFile::from_json_str(text, "f.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("f.json:3:") && e.contains("field `width_px`"),
            "{e}"
        );
        assert!(e.contains("expected u32"), "{e}");
        assert_eq!(key_before("{\"a\": [1, 2", 1, 10).as_deref(), Some("a"));
        assert_eq!(key_before("[1, 2", 1, 4), None);
        assert_eq!(key_before("", 0, 0), None);
    }

    const GOOD: &str = r#"{"fov_deg": 5.0, "width_px": 1024, "height_px": 1024,
        "epoch_year": 2025.0, "noise_px": 0.1,
        "frames": [
          {"id": 17, "centroids": [[512.3, 100.25], [80.0, 900.5]], "flux": [5400.0, 1200.0],
           "prior_q": [1.0, 0.0, 0.0, 0.0], "truth": {"hip": [1, 2]}, "mags": [1.0, 2.0]},
          {"id": 18, "centroids": []}
        ]}"#;

    #[test]
    fn parses_and_round_trips() {
        let f = FramesFile::from_json_str(GOOD, "good.json").unwrap();
        assert_eq!(f.frames.len(), 2);
        assert_eq!(f.frames[0].centroids[1], [80.0, 900.5]);
        assert_eq!(f.frames[0].truth.as_ref().unwrap()["hip"][1], 2);
        assert!(f.frames[1].flux.is_none() && f.frames[1].prior_q.is_none());
        let back = FramesFile::from_json_str(&f.to_json_string(), "back.json").unwrap();
        assert_eq!(back, f);
        assert_eq!(f.camera().unwrap(), CameraModel::paper());
    }

    #[test]
    fn syntax_errors_name_line_and_column() {
        let text =
            "{\"fov_deg\": 5.0,\n \"width_px\": 1024,\n \"height_px\": \"big\", \"frames\": []}";
        let e = FramesFile::from_json_str(text, "f.json").unwrap_err();
        match &e {
            FramesFileError::Json { line, .. } => assert_eq!(*line, 3),
            other => panic!("wrong error {other:?}"),
        }
        let s = e.to_string();
        assert!(s.starts_with("f.json:3:"), "{s}");
        let missing = FramesFile::from_json_str(
            r#"{"fov_deg": 5.0, "width_px": 1, "height_px": 1}"#,
            "m.json",
        )
        .unwrap_err();
        assert!(missing.to_string().contains("frames"), "{missing}");
    }

    /// Text after the document is blamed on itself, not on the last field written.
    #[test]
    fn trailing_garbage_is_named_as_such() {
        let e = FramesFile::from_json_str(&format!("{GOOD} x"), "t.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("after the end of the JSON document"), "{e}");
        assert!(!e.contains("field `"), "{e}");
    }

    #[test]
    fn bad_values_are_named() {
        let cases = [
            (
                GOOD.replace("\"fov_deg\": 5.0", "\"fov_deg\": 0.0"),
                "fov_deg",
            ),
            (
                GOOD.replace("\"fov_deg\": 5.0", "\"fov_deg\": -2"),
                "fov_deg",
            ),
            (
                GOOD.replace("\"width_px\": 1024", "\"width_px\": 0"),
                "width_px",
            ),
            (GOOD.replace("[5400.0, 1200.0]", "[5400.0]"), "flux"),
            (
                GOOD.replace("[1.0, 0.0, 0.0, 0.0]", "[1.0, 0.1, 0.0, 0.0]"),
                "prior_q",
            ),
            (GOOD.replace("[80.0, 900.5]", "[80.0, 1900.5]"), "centroids"),
            (GOOD.replace("2025.0", "20250.0"), "epoch_year"),
            // 120 to 180 degrees: refused up front by name (it failed late, naming an
            // internal parameter of the identification).
            (
                GOOD.replace("\"fov_deg\": 5.0", "\"fov_deg\": 150.0"),
                "fov_deg",
            ),
        ];
        for (text, field) in cases {
            let e = FramesFile::from_json_str(&text, "bad.json").unwrap_err();
            let s = e.to_string();
            assert!(s.contains(field) && s.contains("bad.json"), "{field}: {s}");
        }
        // A prior of the wrong length is a type error with a position.
        let e = FramesFile::from_json_str(
            &GOOD.replace("[1.0, 0.0, 0.0, 0.0]", "[1.0, 0.0]"),
            "q.json",
        )
        .unwrap_err();
        assert!(matches!(e, FramesFileError::Json { line: 5, .. }), "{e}");
        // A centroid with three numbers likewise.
        let e = FramesFile::from_json_str(
            &GOOD.replace("[80.0, 900.5]", "[80.0, 900.5, 1.0]"),
            "c.json",
        )
        .unwrap_err();
        assert!(matches!(e, FramesFileError::Json { line: 4, .. }), "{e}");
        assert!(
            !e.to_string().contains(" at line "),
            "position given twice: {e}"
        );
    }
}
