//! The scenario file: everything a campaign needs, in RON.
//!
//! Every field is documented here and in `docs/campaigns.md`. Unknown fields are errors, and
//! so are bad values: each value type checks itself as it is read, so the error carries the
//! line and column of the value (see [`ScenarioError`]).
//!
//! ```
//! # use boresight_sim::scenario::Scenario;
//! let text = r#"(
//!     name: "example",
//!     frames: 100,
//!     seed: 7,
//!     attitude: Random,
//!     gimbal: Fixed(outer_deg: 0.0, inner_deg: 0.0),
//!     truth: Paper(d_alpha_deg: 0.75, d_beta_deg: 1.0),
//!     camera_attitude: Known(noise_arcsec: (0.0, 0.0, 0.0)),
//! )"#;
//! let scenario = Scenario::parse(text, "example.ron").unwrap();
//! assert_eq!(scenario.frames.get(), 100);
//! ```

use serde::{Deserialize, Serialize};

mod ranges;
pub mod time;

pub use time::TimeSpec;

/// A campaign: the schedules, the noise, the camera, the injected truth, how the camera
/// attitude is obtained, the estimators, the number of frames and the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name; also the output folder's name. Letters, digits, `-`, `_`, `.`.
    pub name: Name,
    /// One line for people.
    #[serde(default)]
    pub description: String,
    /// The paper section this reproduces (`"3.1.1"` ...), if any; the report then puts the
    /// paper's figures beside ours.
    #[serde(default)]
    pub paper_section: Option<String>,
    /// Number of frames (at least 1).
    pub frames: FrameCount,
    /// Campaign seed. Frame `i` draws all its randomness from a stream derived from
    /// `(seed, i)`.
    pub seed: u64,
    /// Time between frames, seconds (default 1).
    #[serde(default = "default_frame_interval")]
    pub frame_interval_s: NonNegative,
    /// The satellite (star-tracker) attitude schedule.
    pub attitude: AttitudeSchedule,
    /// The gimbal schedule: the encoder readings.
    pub gimbal: GimbalSchedule,
    /// High-frequency gimbal motion the encoders do not see (default none).
    #[serde(default)]
    pub gimbal_noise: GimbalNoise,
    /// The star tracker's attitude error, 1 sigma per axis (default 0).
    #[serde(default)]
    pub tracker_noise: AxisSigmas,
    /// The known mounts `C1`, `C2` as `(w, x, y, z)` quaternions (default identity).
    #[serde(default)]
    pub mounts: MountsSpec,
    /// The tracking camera (default: the paper's camera).
    #[serde(default)]
    pub camera: CameraSpec,
    /// The injected misalignment.
    pub truth: TruthSpec,
    /// How the camera attitude is obtained each frame.
    pub camera_attitude: CameraAttitudeSource,
    /// The estimators to run (default: all three).
    #[serde(default = "default_estimators")]
    pub estimators: Vec<EstimatorKind>,
    /// Epoch of the star positions, decimal Julian year (default 2025.0).
    #[serde(default = "default_epoch")]
    pub epoch_year: f64,
    /// Sensors on their own clocks, an orbit, breathing (default none: frames without time).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<TimeSpec>,
}

fn default_frame_interval() -> NonNegative {
    NonNegative(1.0)
}
fn default_estimators() -> Vec<EstimatorKind> {
    vec![
        EstimatorKind::Paper,
        EstimatorKind::TwoAngle,
        EstimatorKind::Full,
    ]
}
fn default_epoch() -> f64 {
    2025.0
}

/// The identifier before the last `:` that precedes the 1-based `column` of `line`, if any
/// (`frames` in `    frames: many,`).
fn key_on_line(text: &str, line: usize, column: usize) -> Option<String> {
    let row = text.lines().nth(line.checked_sub(1)?)?;
    let end: usize = row.chars().take(column).map(char::len_utf8).sum();
    let before = row.get(..end)?;
    let colon = before.rfind(':')?;
    let key = before.get(..colon)?.trim_end();
    let start = key
        .rfind(|c: char| !(c.is_alphanumeric() || c == '_'))
        .map_or(0, |i| i + 1);
    let key = key.get(start..)?;
    (!key.is_empty()).then(|| key.to_owned())
}

/// Why a scenario file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}:{line}:{column}: {message}")]
pub struct ScenarioError {
    /// The file (or other source) the text came from.
    pub source_name: String,
    /// 1-based line of the offending value.
    pub line: usize,
    /// 1-based column of the offending value.
    pub column: usize,
    /// What was wrong and what was expected.
    pub message: String,
}

impl Scenario {
    /// Parses a scenario from RON text; `source_name` names the file in errors.
    pub fn parse(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        ron::Options::default()
            .from_str::<Scenario>(text)
            .map_err(|e| {
                let (line, column) = (e.span.start.line, e.span.start.col);
                let mut message = e.code.to_string();
                // ron names missing and unknown fields, not the field of a bad value: name
                // the key written before the value on its line.
                if !message.contains("field")
                    && let Some(key) = key_on_line(text, line, column)
                {
                    message = format!("field `{key}`: {message}");
                }
                ScenarioError {
                    source_name: source_name.to_owned(),
                    line,
                    column,
                    message,
                }
            })
            .and_then(|s| s.check_ranges(text, source_name).map(|()| s))
    }

    /// The scenario as RON text that [`Scenario::parse`] reads back to the same value.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* could not write scenario: {e} */"))
    }
}

macro_rules! checked_number {
    ($(#[$doc:meta])* $name:ident($inner:ty, $inner_name:literal), $check:expr, $expected:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
        #[serde(try_from = $inner_name, into = $inner_name)]
        pub struct $name($inner);

        impl $name {
            /// The value.
            pub fn get(self) -> $inner {
                self.0
            }
            /// Checks a value as the file reader does.
            pub fn new(v: $inner) -> Result<Self, String> {
                Self::try_from(v)
            }
        }

        impl TryFrom<$inner> for $name {
            type Error = String;
            fn try_from(v: $inner) -> Result<Self, String> {
                #[allow(clippy::redundant_closure_call)]
                if ($check)(v) {
                    Ok(Self(v))
                } else {
                    Err(format!(concat!("expected ", $expected, ", found {}"), v))
                }
            }
        }

        impl From<$name> for $inner {
            fn from(v: $name) -> $inner {
                v.0
            }
        }
    };
}

checked_number!(
    /// A number of frames: at least 1, at most 10^10.
    FrameCount(u64, "u64"), |v: u64| (1..=10_000_000_000).contains(&v), "a frame count from 1 to 10^10"
);
checked_number!(
    /// A finite number >= 0.
    NonNegative(f64, "f64"), |v: f64| v.is_finite() && v >= 0.0, "a finite number >= 0"
);
impl Default for NonNegative {
    fn default() -> Self {
        Self(0.0)
    }
}

checked_number!(
    /// A finite number > 0.
    Positive(f64, "f64"), |v: f64| v.is_finite() && v > 0.0, "a finite number > 0"
);
checked_number!(
    /// A finite angle in degrees, within [-360, 360].
    Degrees(f64, "f64"), |v: f64| v.is_finite() && v.abs() <= 360.0, "a finite angle in degrees within [-360, 360]"
);
impl Default for Degrees {
    fn default() -> Self {
        Self(0.0)
    }
}

/// A campaign name: 1 to 64 of letters, digits, `-`, `_`, `.`, not starting with `.`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Name(String);

impl Name {
    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for Name {
    type Error = String;
    fn try_from(v: String) -> Result<Self, String> {
        let ok = !v.is_empty()
            && v.len() <= 64
            && !v.starts_with('.')
            && v.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
        if ok {
            Ok(Self(v))
        } else {
            // The value quoted cut to 40 characters: a name may be a 100 MB line.
            let shown: String = v.chars().take(40).collect();
            let cut = if shown.len() < v.len() { "..." } else { "" };
            Err(format!(
                "expected a name of 1 to 64 letters, digits, '-', '_' or '.', found {shown:?}{cut} \
                 ({} bytes)",
                v.len()
            ))
        }
    }
}

impl From<Name> for String {
    fn from(v: Name) -> String {
        v.0
    }
}

/// A closed range `(min, max)` in degrees, with `min <= max`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "(f64, f64)", into = "(f64, f64)")]
pub struct DegRange {
    /// Lower end, degrees.
    pub min: f64,
    /// Upper end, degrees.
    pub max: f64,
}

impl TryFrom<(f64, f64)> for DegRange {
    type Error = String;
    fn try_from((min, max): (f64, f64)) -> Result<Self, String> {
        if min.is_finite() && max.is_finite() && min <= max && min >= -360.0 && max <= 360.0 {
            Ok(Self { min, max })
        } else {
            Err(format!(
                "expected a range (min, max) in degrees with -360 <= min <= max <= 360, found ({min}, {max})"
            ))
        }
    }
}

impl From<DegRange> for (f64, f64) {
    fn from(r: DegRange) -> (f64, f64) {
        (r.min, r.max)
    }
}

/// Per-axis 1-sigma errors `(x, y, z)` in arcseconds; for a camera or tracker, z is roll
/// about the boresight.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "(f64, f64, f64)", into = "(f64, f64, f64)")]
pub struct AxisSigmas {
    /// About x, arcsec.
    pub x: f64,
    /// About y, arcsec.
    pub y: f64,
    /// About z (roll), arcsec.
    pub z: f64,
}

impl TryFrom<(f64, f64, f64)> for AxisSigmas {
    type Error = String;
    fn try_from((x, y, z): (f64, f64, f64)) -> Result<Self, String> {
        if [x, y, z].iter().all(|v| v.is_finite() && *v >= 0.0) {
            Ok(Self { x, y, z })
        } else {
            Err(format!(
                "expected three finite sigmas >= 0 in arcsec (x, y, roll), found ({x}, {y}, {z})"
            ))
        }
    }
}

impl From<AxisSigmas> for (f64, f64, f64) {
    fn from(s: AxisSigmas) -> (f64, f64, f64) {
        (s.x, s.y, s.z)
    }
}

/// The satellite attitude schedule: the true star-tracker attitude of each frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum AttitudeSchedule {
    /// One attitude for every frame, as the paper's Euler angles of the tracker frame:
    /// `A0 = Rz(roll) Ry(pitch) Rx(yaw)` (the paper's axes: x yaw, y pitch, z roll).
    Fixed {
        /// Rotation about x, degrees.
        yaw_deg: Degrees,
        /// Rotation about y, degrees.
        pitch_deg: Degrees,
        /// Rotation about z, degrees.
        roll_deg: Degrees,
    },
    /// A full-sky scan: the tracker boresight visits the points of a Fibonacci sphere lattice
    /// (one point per frame, equal area, in order of declination from north to south), with
    /// the given roll about the boresight.
    SkyScan {
        /// Roll about the boresight, degrees.
        roll_deg: Degrees,
    },
    /// Uniformly random attitudes (Haar measure), one per frame.
    Random,
    /// A steady turn: the `Fixed` attitude at time 0, then a constant body rate (tracker
    /// axes), `A0(t) = exp(-[w t]) A0(0)`; continuous, so it serves a time section.
    Spin {
        /// Rotation about x at time 0, degrees.
        yaw_deg: Degrees,
        /// Rotation about y at time 0, degrees.
        pitch_deg: Degrees,
        /// Rotation about z at time 0, degrees.
        roll_deg: Degrees,
        /// The body rate `w`, tracker axes, degrees per second.
        rate_deg_s: (f64, f64, f64),
    },
}

/// The gimbal schedule: the encoder readings of each frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum GimbalSchedule {
    /// The same angles every frame.
    Fixed {
        /// Outer angle alpha, degrees.
        outer_deg: Degrees,
        /// Inner angle beta, degrees.
        inner_deg: Degrees,
    },
    /// A raster: frame `i` takes outer step `i / inner_steps mod outer_steps` and inner step
    /// `i mod inner_steps`, each spread evenly over its range, ends included.
    Raster {
        /// Outer range, degrees.
        outer_deg: DegRange,
        /// Number of outer steps (at least 1).
        outer_steps: FrameCount,
        /// Inner range, degrees.
        inner_deg: DegRange,
        /// Number of inner steps (at least 1).
        inner_steps: FrameCount,
    },
    /// The camera boresight scans the full sky around the gimbal base: a Fibonacci sphere
    /// lattice of directions (one per frame), each turned into the encoder angles that point
    /// the camera there (`inner` in [-90, 90], `outer` in (-180, 180]).
    SkyScan,
    /// Uniform random angles in the ranges, per frame.
    Random {
        /// Outer range, degrees.
        outer_deg: DegRange,
        /// Inner range, degrees.
        inner_deg: DegRange,
    },
    /// Continuous scans over the ranges, in time: `outer(t) = c + A sin(r t / A)` at peak rate
    /// `r`, `inner(t) = c + A sin(r t / (g A) + pi / 3)` at peak rate `r / g`, with `c`, `A` the
    /// middle and half-width of each range and `g` the golden ratio (so that the two never
    /// repeat together). Time is the frame's time (`frame_interval_s` apart, or the time
    /// section's).
    Scan {
        /// Outer range, degrees.
        outer_deg: DegRange,
        /// Inner range, degrees.
        inner_deg: DegRange,
        /// The outer axis's peak rate, degrees per second.
        max_rate_deg_s: Positive,
    },
}

/// Gimbal motion that the encoders do not see (the paper's high-frequency noise), added to the
/// true angles.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum GimbalNoise {
    /// No noise.
    #[default]
    None,
    /// The paper's 3.2 form: `amplitude x U(0, 1)` on each axis. Its mean is half the
    /// amplitude: averaging cannot remove it.
    Uniform {
        /// Outer amplitude, degrees.
        outer_deg: NonNegative,
        /// Inner amplitude, degrees.
        inner_deg: NonNegative,
    },
    /// `amplitude x U(-1, 1)` (zero mean). Not the paper's 3.3.2 form: read as written (its
    /// inputs are means), 3.3.2 is `Uniform` on 3.3.1's offsets (see `docs/reproduction.md`).
    Symmetric {
        /// Outer amplitude, degrees.
        outer_deg: NonNegative,
        /// Inner amplitude, degrees.
        inner_deg: NonNegative,
    },
    /// Zero-mean Gaussian, 1 sigma.
    Gaussian {
        /// Outer sigma, arcsec.
        outer_arcsec: NonNegative,
        /// Inner sigma, arcsec.
        inner_arcsec: NonNegative,
    },
}

/// The known mounting rotations, scalar-first quaternions with `v_to = R(q) v_from`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountsSpec {
    /// `C1`, star tracker to body.
    pub tracker_to_body: (f64, f64, f64, f64),
    /// `C2`, body to gimbal base.
    pub body_to_gimbal_base: (f64, f64, f64, f64),
}

impl Default for MountsSpec {
    fn default() -> Self {
        Self {
            tracker_to_body: (1.0, 0.0, 0.0, 0.0),
            body_to_gimbal_base: (1.0, 0.0, 0.0, 0.0),
        }
    }
}

/// The tracking camera and its star images.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Horizontal field of view, degrees (the paper: 5).
    pub fov_deg: Positive,
    /// Image width, pixels.
    pub width_px: FrameCount,
    /// Image height, pixels.
    pub height_px: FrameCount,
    /// Limiting visual magnitude (the paper: 6.5).
    pub mag_limit: f64,
    /// 1-sigma centroid noise, pixels (the paper's simple case: a fixed sigma).
    pub centroid_sigma_px: NonNegative,
    /// 1-sigma magnitude noise, which can reorder the brightness ranking.
    #[serde(default)]
    pub mag_sigma: NonNegative,
    /// Fraction of stars dropped at random.
    #[serde(default)]
    pub drop_fraction: NonNegative,
    /// Mean number of false stars (hot pixels, debris) per frame.
    #[serde(default)]
    pub false_stars_per_frame: NonNegative,
}

impl Default for CameraSpec {
    /// The paper's camera: 5 degree field, 1024 x 1024 pixels, stars to V 6.5, 0.1 px noise.
    fn default() -> Self {
        Self {
            fov_deg: Positive(5.0),
            width_px: FrameCount(1024),
            height_px: FrameCount(1024),
            mag_limit: 6.5,
            centroid_sigma_px: NonNegative(0.1),
            mag_sigma: NonNegative(0.0),
            drop_fraction: NonNegative(0.0),
            false_stars_per_frame: NonNegative(0.0),
        }
    }
}

/// The injected misalignment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TruthSpec {
    /// The paper's constant `T = R_in(d_beta) R_out(d_alpha)` in the camera frame.
    Paper {
        /// `d_alpha`, degrees.
        d_alpha_deg: Degrees,
        /// `d_beta`, degrees.
        d_beta_deg: Degrees,
    },
    /// The paper's `T` with offsets swept evenly over the ranges, ends included: frame `i` of
    /// `n` injects `min + (max - min) i / (n - 1)` on each angle (the paper's 3.1.3, figure 4).
    PaperSweep {
        /// Range of `d_alpha`, degrees.
        d_alpha_deg: DegRange,
        /// Range of `d_beta`, degrees.
        d_beta_deg: DegRange,
    },
    /// The physical chain `A4 = M C4(beta + e_in) N C3(alpha + e_out) B A2`, in arcseconds.
    Chain {
        /// Rotation vector of the base misalignment `B`, arcsec.
        base_arcsec: (f64, f64, f64),
        /// Non-orthogonality `gamma` of the inner axis, arcsec.
        nonorthogonality_arcsec: f64,
        /// Rotation vector of the camera mounting `M`, arcsec.
        mounting_arcsec: (f64, f64, f64),
        /// Encoder zero offsets `(outer, inner)`, arcsec.
        encoder_offsets_arcsec: (f64, f64),
    },
}

/// How the camera's own attitude `A4` is obtained each frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CameraAttitudeSource {
    /// Assumed known each frame (the paper's 3.1-3.2), with optional per-axis noise.
    Known {
        /// 1-sigma error (x, y, roll), arcsec.
        noise_arcsec: AxisSigmas,
    },
    /// Star identification lost in space on a centroid-level frame (the paper's 3.3).
    LostInSpace,
    /// Star identification restricted to a cone around the predicted attitude.
    PriorCone {
        /// Cone radius, degrees.
        radius_deg: Positive,
    },
}

/// An estimator to run on the campaign's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EstimatorKind {
    /// The paper's estimator, as published (eqs 13-21).
    Paper,
    /// Two angles (and roll) done right: atan2, weights, robust location.
    TwoAngle,
    /// The full physical chain model.
    Full,
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"(
    name: "t",
    frames: 10,
    seed: 1,
    attitude: Random,
    gimbal: Fixed(outer_deg: 0.0, inner_deg: 0.0),
    truth: Paper(d_alpha_deg: 0.75, d_beta_deg: 1.0),
    camera_attitude: LostInSpace,
)"#;

    #[test]
    fn a_bad_value_is_named_by_its_field() {
        let bad = MINIMAL.replace("frames: 10", "frames: many");
        let e = Scenario::parse(&bad, "s.ron").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        assert!(e.message.contains("field `frames`"), "{e}");
        assert_eq!(key_on_line("  a: (b: x", 1, 10).as_deref(), Some("b"));
        assert_eq!(key_on_line("no colon", 1, 5), None);
        assert_eq!(key_on_line("", 0, 0), None);
    }

    #[test]
    fn minimal_scenario_parses_with_defaults() {
        let s = Scenario::parse(MINIMAL, "t.ron").unwrap();
        assert_eq!(s.camera, CameraSpec::default());
        assert_eq!(s.estimators.len(), 3);
        let again = Scenario::parse(&s.to_ron(), "again.ron").unwrap();
        assert_eq!(s, again);
    }

    #[test]
    fn unknown_field_names_field_and_line() {
        let text = MINIMAL.replace("    seed: 1,", "    seed: 1,\n    sed: 2,");
        let e = Scenario::parse(&text, "t.ron").unwrap_err();
        assert_eq!(e.line, 5, "{e}");
        assert!(e.message.contains("sed"), "{e}");
    }

    #[test]
    fn bad_value_names_line_and_expectation() {
        let text = MINIMAL.replace("frames: 10", "frames: 0");
        let e = Scenario::parse(&text, "t.ron").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        assert!(e.message.contains("frame count"), "{e}");
        let text = MINIMAL.replace("outer_deg: 0.0", "outer_deg: 900.0");
        let e = Scenario::parse(&text, "t.ron").unwrap_err();
        assert_eq!(e.line, 6, "{e}");
        assert!(e.to_string().starts_with("t.ron:6:"), "{e}");
    }
}
