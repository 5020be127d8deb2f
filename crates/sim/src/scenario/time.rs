//! The scenario's optional time section: sensors on their own clocks and rates, exposure and
//! latency, an orbit, Earth's velocity, a mounting that breathes (`docs/simulation.md`).
//!
//! With a time section, frame `i` is the camera exposure whose true middle is
//! `margin_s + i frame_interval_s` seconds after `epoch`, and the tracker, encoder and velocity
//! streams sample the same continuous truth at their own rates
//! ([`crate::timed::TimedModel`]).

use serde::{Deserialize, Serialize};

pub use boresight_telemetry::system::AberrationOutput;

use super::{Degrees, NonNegative, Positive};

/// A time scale of a stream's time tags (`docs/telemetry.md`, Time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[allow(clippy::upper_case_acronyms)]
pub enum Scale {
    /// Coordinated Universal Time (leap seconds).
    UTC,
    /// International Atomic Time.
    TAI,
    /// Terrestrial Time (TAI + 32.184 s).
    TT,
    /// GPS time (TAI - 19 s).
    GPST,
}

impl Scale {
    /// The scale word of a time tag.
    pub fn word(self) -> &'static str {
        match self {
            Scale::UTC => "UTC",
            Scale::TAI => "TAI",
            Scale::TT => "TT",
            Scale::GPST => "GPST",
        }
    }

    /// hifitime's scale.
    pub fn hifitime(self) -> hifitime::TimeScale {
        match self {
            Scale::UTC => hifitime::TimeScale::UTC,
            Scale::TAI => hifitime::TimeScale::TAI,
            Scale::TT => hifitime::TimeScale::TT,
            Scale::GPST => hifitime::TimeScale::GPST,
        }
    }
}

/// An absolute time tag as a time file writes it, `2026-03-01T00:00:00 UTC`, checked on
/// reading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct TimeTag(String);

impl TimeTag {
    /// The instant.
    pub fn epoch(&self) -> hifitime::Epoch {
        // Checked when the tag was made.
        boresight_telemetry::time::parse_time_tag(&self.0)
            .unwrap_or_else(|_| hifitime::Epoch::from_gregorian_utc_at_midnight(2026, 1, 1))
    }
    /// The text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for TimeTag {
    type Error = String;
    fn try_from(v: String) -> Result<Self, String> {
        boresight_telemetry::time::parse_time_tag(&v)
            .map(|_| Self(v.clone()))
            .map_err(|e| format!("`{v}`: {e}"))
    }
}

impl From<TimeTag> for String {
    fn from(v: TimeTag) -> String {
        v.0
    }
}

/// The star tracker's clock and output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerClock {
    /// Samples per second.
    pub rate_hz: Positive,
    /// The scale of its time tags.
    pub scale: Scale,
    /// How late its stamps are: a sample stamped `s` is the attitude at `s - latency_s`
    /// (default 0).
    #[serde(default)]
    pub latency_s: f64,
    /// Whether its attitude removes stellar aberration (default `Corrected`).
    #[serde(default)]
    pub aberration: AberrationOutput,
    /// Full width of its field, degrees, over which an `Uncorrected` tracker matches the
    /// apparent directions of its stars (default 20).
    #[serde(default = "default_tracker_fov")]
    pub fov_deg: Positive,
}

fn default_tracker_fov() -> Positive {
    Positive(20.0)
}

/// A stream's clock: its rate and scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreamClock {
    /// Samples per second.
    pub rate_hz: Positive,
    /// The scale of its time tags.
    pub scale: Scale,
}

/// The camera's clock: one exposure per frame, `frame_interval_s` apart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraClock {
    /// The scale of its time tags.
    pub scale: Scale,
    /// Exposure, seconds (shorter than `frame_interval_s`).
    pub exposure_s: NonNegative,
    /// How late its stamps are against the true mid-exposure: stamp = mid-exposure +
    /// `latency_s` (default 0). The calibration's camera time offset is `-latency_s`.
    #[serde(default)]
    pub latency_s: f64,
    /// Whether its attitude removes stellar aberration (default `Corrected`).
    #[serde(default)]
    pub aberration: AberrationOutput,
}

/// A circular orbit about the Earth; its period is `2 pi sqrt(a^3 / mu)` with
/// `a = 6378.137 km + altitude`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrbitSpec {
    /// Altitude above the equatorial radius, km.
    pub altitude_km: Positive,
    /// Inclination to the ICRS equator, degrees.
    pub inclination_deg: Degrees,
    /// Right ascension of the ascending node, degrees (default 0).
    #[serde(default)]
    pub raan_deg: Degrees,
    /// Argument of latitude at the epoch, degrees (default 0).
    #[serde(default)]
    pub latitude_argument_deg: Degrees,
}

/// One harmonic of the mounting's thermal breathing: the camera turns by the rotation vector
/// `cos_arcsec cos(h phi) + sin_arcsec sin(h phi)` (camera axes) after the mounting, with `phi`
/// the orbit phase, `2 pi (t - epoch) / period`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BreathingHarmonic {
    /// `h`: 1 or 2.
    pub harmonic: u8,
    /// The cosine amplitude, arcsec, camera axes.
    pub cos_arcsec: (f64, f64, f64),
    /// The sine amplitude, arcsec, camera axes.
    pub sin_arcsec: (f64, f64, f64),
}

/// The time section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Time zero of the campaign: the system file's epoch.
    pub epoch: TimeTag,
    /// Seconds of the streams before the first exposure and after the last (default 10).
    #[serde(default = "default_margin")]
    pub margin_s: Positive,
    /// The star tracker.
    pub tracker: TrackerClock,
    /// The gimbal encoders.
    pub encoders: StreamClock,
    /// The camera.
    pub camera: CameraClock,
    /// The observer's velocity stream; without it the observer is at rest (no aberration).
    #[serde(default)]
    pub velocity: Option<StreamClock>,
    /// The orbit (orbital velocity and the thermal phase); none: no orbital motion.
    #[serde(default)]
    pub orbit: Option<OrbitSpec>,
    /// Whether the observer moves with the Earth about the barycentre (annual aberration;
    /// default true).
    #[serde(default = "default_true")]
    pub earth_velocity: bool,
    /// The mounting's thermal breathing (needs an orbit; default none).
    #[serde(default)]
    pub breathing: Vec<BreathingHarmonic>,
}

fn default_margin() -> Positive {
    Positive(10.0)
}
fn default_true() -> bool {
    true
}
