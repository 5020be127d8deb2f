//! The calibration file's content, field by field, as serde reads and writes it (RON and
//! JSON), and the conversions of its quaternions and chain to and from the frames' types.

use serde::{Deserialize, Serialize};

use boresight_calib::{FullModelFit, ModelTerms, TermValues};
use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::ChainErrors;

use crate::limits::echo;

use super::range::GimbalRange;

/// The format version this crate writes and reads.
pub const FORMAT_VERSION: u32 = 1;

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
    /// Frames beyond the first 10,000 of each list above: counted, not listed (absent when
    /// every frame is listed).
    #[serde(default, skip_serializing_if = "Unlisted::is_empty")]
    pub unlisted: Unlisted,
}

/// The frames of a [`FrameAccount`] counted but not listed: each list holds its first 10,000
/// (`boresight_telemetry::calibrate::LISTED`), so that a file of 10^7 rows does not make a
/// calibration file of 10^7 entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Unlisted {
    /// Rows without a camera solution beyond those in `without_camera`.
    #[serde(default)]
    pub without_camera: usize,
    /// Rejected frames beyond those in `rejected`.
    #[serde(default)]
    pub rejected: usize,
    /// Down-weighted frames beyond those in `down_weighted`.
    #[serde(default)]
    pub down_weighted: usize,
}

impl Unlisted {
    /// Whether every frame is listed.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

impl FrameAccount {
    /// Rows without a camera solution, listed or not.
    pub fn without_camera_count(&self) -> usize {
        self.without_camera.len() + self.unlisted.without_camera
    }

    /// Rejected frames, listed or not.
    pub fn rejected_count(&self) -> usize {
        self.rejected.len() + self.unlisted.rejected
    }

    /// Down-weighted frames, listed or not.
    pub fn down_weighted_count(&self) -> usize {
        self.down_weighted.len() + self.unlisted.down_weighted
    }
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
    /// The encoder angles of the used frames, outer and inner (absent from files of earlier
    /// versions: their predictions cannot say which poses are extrapolated).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gimbal_range: Option<GimbalRange>,
    /// Rows skipped as bad, with their reasons (the first 10,000).
    pub skipped_rows: Vec<SkippedRow>,
    /// Rows skipped beyond those listed in `skipped_rows` (absent when 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub skipped_rows_unlisted: usize,
    /// The noise the calibration found, which the predictions' sigmas use (absent from files
    /// of earlier versions: the predictions then have the parameters' and the tracker's part
    /// only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseFound>,
    /// The full model's optional terms, when it estimated any (absent otherwise, and from
    /// files of earlier versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terms: Option<TermsFound>,
    /// How the frames were made from sensor streams (absent for a telemetry CSV, and from
    /// files of earlier versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub streams: Option<StreamsFound>,
}

/// How a calibration's frames were made from the sensor streams: the frames skipped and why,
/// the aberration correction, the terms chosen by default, and the latency loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreamsFound {
    /// Camera frames read (the observations plus `skipped_frames`).
    pub camera_frames: usize,
    /// The frames at whose instant a stream could not be interpolated, with the reason.
    pub skipped_frames: Vec<FrameNote>,
    /// `skipped_frames` counted by reason.
    pub skip_counts: SkipCounts,
    /// Whether aberration was corrected, and why not.
    pub aberration: AberrationFound,
    /// The optional terms chosen because `--terms` was not given, each with why (empty when
    /// the terms were given).
    #[serde(default)]
    pub default_terms: Vec<String>,
    /// The latency loop: the offsets the streams were sampled at and the fits' corrections.
    pub offsets: OffsetLoop,
}

/// Skipped frames counted by stream and reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkipCounts {
    /// Outside the tracker stream (no extrapolation).
    pub tracker_outside: usize,
    /// In a gap of the tracker stream.
    pub tracker_gap: usize,
    /// Outside the encoder stream.
    pub encoders_outside: usize,
    /// In a gap of the encoder stream.
    pub encoders_gap: usize,
    /// Outside the velocity stream.
    pub velocity_outside: usize,
    /// In a gap of the velocity stream.
    pub velocity_gap: usize,
}

impl SkipCounts {
    /// From `[(outside, gap)]` of tracker, encoders, velocity.
    pub fn from_pairs(c: [(usize, usize); 3]) -> Self {
        Self {
            tracker_outside: c[0].0,
            tracker_gap: c[0].1,
            encoders_outside: c[1].0,
            encoders_gap: c[1].1,
            velocity_outside: c[2].0,
            velocity_gap: c[2].1,
        }
    }

    /// Every skipped frame.
    pub fn total(&self) -> usize {
        self.tracker_outside
            + self.tracker_gap
            + self.encoders_outside
            + self.encoders_gap
            + self.velocity_outside
            + self.velocity_gap
    }
}

/// The aberration correction of a stream calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AberrationFound {
    /// Off: no velocity stream (`--velocity`) was given; attitudes used as reported.
    NoVelocity,
    /// On, from the velocity stream: which sensors' attitudes were corrected here (the system
    /// file says `Uncorrected`); the others were used as reported (already corrected).
    Applied {
        /// The tracker's.
        tracker_corrected: bool,
        /// The camera's.
        camera_corrected: bool,
    },
}

/// The latency loop of a stream calibration (`boresight_telemetry::calibrate::LatencyLoop`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetLoop {
    /// The loop stops when both corrections are below this, ms.
    pub tolerance_ms: f64,
    /// Whether it did (false: it stopped at its largest number of fits, or the offsets are not
    /// estimated, see `steps`).
    pub converged: bool,
    /// Each fit: the offsets the streams were sampled at and the corrections it estimated.
    pub steps: Vec<OffsetStep>,
}

/// One fit of the latency loop, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetStep {
    /// The camera offset the streams were sampled at.
    pub camera_sampled_ms: f64,
    /// The tracker offset the tracker stream was sampled at.
    pub tracker_sampled_ms: f64,
    /// The fit's camera offset about it (0 when the term is off).
    pub camera_correction_ms: f64,
    /// The fit's tracker offset about it.
    pub tracker_correction_ms: f64,
}

/// The optional terms a full-model calibration estimated (see `boresight_calib::terms`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermsFound {
    /// Which terms, with the breathing's period and phase (seconds of the frames' times).
    pub model: ModelTerms,
    /// Each term's estimate, in the order of the model's names after the seven chain
    /// parameters.
    pub parameters: Vec<TermParameter>,
    /// Correlation coefficients over every parameter, the chain's then the terms' (`None`
    /// when some parameter is not estimable).
    #[serde(default)]
    pub correlations: Option<Vec<Vec<f64>>>,
}

/// One estimated term, in its reported unit (`arcsec`, `ms` or `ppm`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermParameter {
    /// Its name, e.g. `camera_time_offset`, `outer_scale`, `mounting_z_cos1`.
    pub name: String,
    /// The unit of `value` and `sigma`.
    pub unit: String,
    /// The estimate.
    pub value: f64,
    /// 1-sigma; `None` when the data do not determine it.
    pub sigma: Option<f64>,
}

impl TermsFound {
    /// The terms of a full-model fit, `None` when it had none.
    pub fn from_fit(fit: &FullModelFit) -> Option<Self> {
        let model = fit.model.terms;
        if model.parameters() == ChainErrors::PARAMETERS {
            return None;
        }
        let values = fit.model.values.to_vector(&model);
        let parameters = fit
            .names
            .iter()
            .zip(&fit.units)
            .zip(&fit.sigmas)
            .skip(ChainErrors::PARAMETERS)
            .zip(values)
            .map(|(((name, unit), sigma), value)| {
                let (factor, unit) = unit.report();
                TermParameter {
                    name: name.clone(),
                    unit: unit.to_owned(),
                    value: value * factor,
                    sigma: sigma.map(|s| s * factor).filter(|s| s.is_finite()),
                }
            })
            .collect();
        let correlations = fit
            .correlations
            .clone()
            .filter(|c| c.iter().flatten().all(|v| v.is_finite()));
        Some(Self {
            model,
            parameters,
            correlations,
        })
    }

    /// The terms' values, checked against the model's names and units; the error says which
    /// parameter is wrong.
    pub fn values(&self) -> Result<TermValues, String> {
        self.model.check().map_err(|e| e.to_string())?;
        let names = self.model.names();
        let units = self.model.units();
        let expected = &names[ChainErrors::PARAMETERS..];
        if self.parameters.len() != expected.len() {
            return Err(format!(
                "expected {} term parameters ({}), found {}",
                expected.len(),
                expected.join(", "),
                self.parameters.len()
            ));
        }
        if let Some(c) = &self.correlations {
            let n = names.len();
            let square = c.len() == n && c.iter().all(|row| row.len() == n);
            if !square
                || !c
                    .iter()
                    .flatten()
                    .all(|v| v.is_finite() && v.abs() <= 1.0 + 1e-9)
            {
                return Err(format!(
                    "correlations: expected a {n} x {n} matrix of coefficients within [-1, 1]"
                ));
            }
            if (0..n).any(|i| (0..i).any(|j| (c[i][j] - c[j][i]).abs() > 1e-9)) {
                return Err("correlations: the matrix is not symmetric".to_owned());
            }
        }
        let mut raw = Vec::with_capacity(expected.len());
        for ((p, name), unit) in self
            .parameters
            .iter()
            .zip(expected)
            .zip(&units[ChainErrors::PARAMETERS..])
        {
            let (factor, unit) = unit.report();
            if &p.name != name || p.unit != unit {
                return Err(format!(
                    "expected `{name}` in {unit}, found `{}` in {}",
                    echo(&p.name),
                    echo(&p.unit)
                ));
            }
            let sigma_ok = p.sigma.is_none_or(|s| s.is_finite() && s >= 0.0);
            if !p.value.is_finite() || !sigma_ok {
                return Err(format!(
                    "`{name}`: value {} and sigma {:?} must be finite (sigma not negative)",
                    p.value, p.sigma
                ));
            }
            raw.push(p.value / factor);
        }
        Ok(TermValues::from_vector(&self.model, &raw))
    }
}

/// The noise a calibration found (see `boresight_calib::noise`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseFound {
    /// Which covariance the parameters' sigmas are: `components` (the estimated noise model),
    /// `sandwich` (the noise model did not describe the residuals), `stated-scaled` (the
    /// stated covariances times `max(1, variance_factor)`), or `per-frame scatter` (the
    /// paper's estimator: the sample sigmas of its per-frame angles).
    pub covariance: String,
    /// Factor on the stated camera covariance.
    pub camera_factor: f64,
    /// Factor on the stated tracker covariance.
    pub tracker_factor: f64,
    /// Outer-axis gimbal jitter unseen by the encoders, 1-sigma, arcsec.
    pub outer_jitter_arcsec: f64,
    /// Inner-axis gimbal jitter, 1-sigma, arcsec.
    pub inner_jitter_arcsec: f64,
    /// Standard errors of the two jitters, arcsec, when estimated.
    pub jitter_se_arcsec: (Option<f64>, Option<f64>),
    /// Components held at zero (no design or a negative estimate).
    pub held: Vec<String>,
    /// Per parameter, the sandwich sigma over the noise model's.
    pub sandwich_ratio: Vec<Option<f64>>,
}

impl NoiseFound {
    /// The file's form of an estimator's noise report.
    pub fn from_report(n: &boresight_calib::NoiseReport) -> Self {
        use boresight_calib::CovarianceMethod;
        let a = |v: f64| v * boresight_frames::ARCSEC_PER_RAD;
        Self {
            covariance: match n.method {
                CovarianceMethod::Components => "components",
                CovarianceMethod::Sandwich => "sandwich",
                CovarianceMethod::StatedScaled => "stated-scaled",
            }
            .to_owned(),
            camera_factor: n.components.camera_factor,
            tracker_factor: n.components.tracker_factor,
            outer_jitter_arcsec: a(n.components.outer_jitter),
            inner_jitter_arcsec: a(n.components.inner_jitter),
            jitter_se_arcsec: (
                n.jitter_standard_error[0].map(a),
                n.jitter_standard_error[1].map(a),
            ),
            held: n.held.clone(),
            sandwich_ratio: n.sandwich_ratio.clone(),
        }
    }

    /// The components, radians.
    pub fn components(&self) -> boresight_calib::NoiseComponents {
        let r = |v: f64| v / boresight_frames::ARCSEC_PER_RAD;
        boresight_calib::NoiseComponents {
            camera_factor: self.camera_factor,
            tracker_factor: self.tracker_factor,
            outer_jitter: r(self.outer_jitter_arcsec),
            inner_jitter: r(self.inner_jitter_arcsec),
        }
    }
}

pub(super) fn q4((w, x, y, z): (f64, f64, f64, f64)) -> [f64; 4] {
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

fn is_zero(n: &usize) -> bool {
    *n == 0
}
