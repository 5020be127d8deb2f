//! The system file (RON): the known mounts and the defaults a telemetry file leans on.
//!
//! ```text
//! (
//!     tracker_to_body: (w, x, y, z),
//!     body_to_gimbal_base: (w, x, y, z),
//!     // optional, with these defaults:
//!     outer_range_deg: (-180.0, 180.0),
//!     inner_range_deg: (-180.0, 180.0),
//!     tracker_sigma_arcsec: (5.0, 5.0, 40.0),
//!     camera_sigma_arcsec: (2.0, 2.0, 30.0),
//! )
//! ```
//!
//! Quaternions are scalar first, `v_to = R(q) v_from`, norm within 1e-6 of 1. The encoder
//! ranges bound the angles a telemetry row may carry. The sigmas (1 sigma per axis, roll last)
//! weight the frames of a telemetry file that has no sigma columns.

use serde::{Deserialize, Serialize};

use boresight_frames::gimbal::Mounts;
use boresight_frames::{Body, FrameError, GimbalBase, Rotation, StarTracker};

/// Why a system file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}:{line}:{column}: {message}")]
pub struct SystemError {
    /// The file.
    pub source_name: String,
    /// 1-based line (0 when the problem is not at one place in the text).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was wrong and what was expected.
    pub message: String,
}

/// The system file as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    /// `C1`: star tracker to body, `(w, x, y, z)`.
    pub tracker_to_body: (f64, f64, f64, f64),
    /// `C2`: body to gimbal base, `(w, x, y, z)`.
    pub body_to_gimbal_base: (f64, f64, f64, f64),
    /// Valid outer encoder angles `(min, max)`, degrees.
    #[serde(default = "default_range")]
    pub outer_range_deg: (f64, f64),
    /// Valid inner encoder angles `(min, max)`, degrees.
    #[serde(default = "default_range")]
    pub inner_range_deg: (f64, f64),
    /// Tracker 1-sigma `(x, y, roll)`, arcsec, for rows without sigma columns.
    #[serde(default = "default_tracker_sigma")]
    pub tracker_sigma_arcsec: (f64, f64, f64),
    /// Camera 1-sigma `(x, y, roll)`, arcsec, for rows without sigma columns.
    #[serde(default = "default_camera_sigma")]
    pub camera_sigma_arcsec: (f64, f64, f64),
}

fn default_range() -> (f64, f64) {
    (-180.0, 180.0)
}
fn default_tracker_sigma() -> (f64, f64, f64) {
    (5.0, 5.0, 40.0)
}
fn default_camera_sigma() -> (f64, f64, f64) {
    (2.0, 2.0, 30.0)
}

/// The system, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct System {
    /// The known mounts.
    pub mounts: Mounts,
    /// Valid outer angles, degrees.
    pub outer_range_deg: (f64, f64),
    /// Valid inner angles, degrees.
    pub inner_range_deg: (f64, f64),
    /// Default tracker sigmas, arcsec.
    pub tracker_sigma_arcsec: [f64; 3],
    /// Default camera sigmas, arcsec.
    pub camera_sigma_arcsec: [f64; 3],
}

fn wxyz(q: (f64, f64, f64, f64)) -> [f64; 4] {
    [q.0, q.1, q.2, q.3]
}

impl System {
    /// Parses and checks a system file.
    pub fn parse(text: &str, source_name: &str) -> Result<Self, SystemError> {
        let file: SystemFile = ron::Options::default()
            .from_str(text)
            .map_err(|e| SystemError {
                source_name: source_name.to_owned(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })?;
        let fail = |field: &str, message: String| SystemError {
            source_name: source_name.to_owned(),
            line: line_of(text, field),
            column: 1,
            message: format!("{field}: {message}"),
        };
        let quaternion = |field: &str, e: FrameError| fail(field, e.to_string());
        let tracker_to_body = Rotation::<StarTracker, Body>::from_wxyz(wxyz(file.tracker_to_body))
            .map_err(|e| quaternion("tracker_to_body", e))?;
        let body_to_gimbal_base =
            Rotation::<Body, GimbalBase>::from_wxyz(wxyz(file.body_to_gimbal_base))
                .map_err(|e| quaternion("body_to_gimbal_base", e))?;
        for (field, (min, max)) in [
            ("outer_range_deg", file.outer_range_deg),
            ("inner_range_deg", file.inner_range_deg),
        ] {
            if !(min.is_finite() && max.is_finite() && min < max) {
                return Err(fail(
                    field,
                    format!("expected (min, max) degrees with min < max, found ({min}, {max})"),
                ));
            }
        }
        let sigmas = |field: &str, (x, y, z): (f64, f64, f64)| {
            if [x, y, z].iter().all(|v| v.is_finite() && *v > 0.0) {
                Ok([x, y, z])
            } else {
                Err(fail(
                    field,
                    format!("expected three finite sigmas > 0 arcsec, found ({x}, {y}, {z})"),
                ))
            }
        };
        Ok(Self {
            mounts: Mounts {
                tracker_to_body,
                body_to_gimbal_base,
            },
            outer_range_deg: file.outer_range_deg,
            inner_range_deg: file.inner_range_deg,
            tracker_sigma_arcsec: sigmas("tracker_sigma_arcsec", file.tracker_sigma_arcsec)?,
            camera_sigma_arcsec: sigmas("camera_sigma_arcsec", file.camera_sigma_arcsec)?,
        })
    }

    /// The system as a system file's text (all fields written).
    pub fn to_ron(&self) -> String {
        let q = |r: [f64; 4]| (r[0], r[1], r[2], r[3]);
        let t = self.tracker_sigma_arcsec;
        let c = self.camera_sigma_arcsec;
        let file = SystemFile {
            tracker_to_body: q(self.mounts.tracker_to_body.to_wxyz()),
            body_to_gimbal_base: q(self.mounts.body_to_gimbal_base.to_wxyz()),
            outer_range_deg: self.outer_range_deg,
            inner_range_deg: self.inner_range_deg,
            tracker_sigma_arcsec: (t[0], t[1], t[2]),
            camera_sigma_arcsec: (c[0], c[1], c[2]),
        };
        ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* could not write the system file: {e} */"))
    }
}

/// The 1-based line where `field` first appears, or 0.
pub(crate) fn line_of(text: &str, field: &str) -> usize {
    text.lines()
        .position(|l| l.trim_start().starts_with(field))
        .map_or(0, |i| i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_file_parses_with_defaults_and_round_trips() {
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (0.0, 1.0, 0.0, 0.0),\n)";
        let s = System::parse(text, "s.ron").unwrap();
        assert_eq!(s.outer_range_deg, (-180.0, 180.0));
        let again = System::parse(&s.to_ron(), "again.ron").unwrap();
        assert_eq!(s, again);
    }

    #[test]
    fn errors_name_the_line_and_field() {
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (0.9, 0.0, 0.0, 0.0),\n)";
        let e = System::parse(text, "s.ron").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        assert!(
            e.message.contains("body_to_gimbal_base") && e.message.contains("norm"),
            "{e}"
        );
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n)";
        let e = System::parse(text, "s.ron").unwrap_err();
        assert!(e.message.contains("body_to_gimbal_base"), "{e}");
        let text = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),\n  colour: 3,\n)";
        let e = System::parse(text, "s.ron").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
    }
}
