//! The full model's optional terms beyond the seven chain parameters: encoder scale factors,
//! once-per-revolution encoder errors, time offsets of the camera and the tracker against the
//! encoders' clock, and harmonics of the chain in orbit phase (a mounting that breathes with
//! the thermal cycle).
//!
//! # The model with every term
//!
//! For a frame stamped `t` (on the encoders' clock) with encoder readings `alpha`, `beta`, the
//! tracker attitude `A0` read at that stamp, and the rates of [`crate::Motion`]:
//!
//! ```text
//! alpha' = alpha + outer_rate dt_c + k_o alpha + a_o cos(alpha) + b_o sin(alpha)
//! beta'  = beta  + inner_rate dt_c + k_i beta  + a_i cos(beta)  + b_i sin(beta)
//! A0'    = exp(-[omega (dt_c - dt_t)]) A0
//! p(t)   = p + sum_h ( c_h cos(h phi) + s_h sin(h phi) ),  phi = 2 pi (t - t_0) / period
//! A4     = M(p(t)) C4(beta') N(p(t)) C3(alpha') B(p(t)) C2 C1 A0'
//! ```
//!
//! `dt_c` is the camera's time offset (its true mid-exposure is its stamp plus `dt_c`), `dt_t`
//! the tracker's (a tracker attitude stamped `s` is the attitude at `s + dt_t`); both are
//! first order in the offset, which is how the rates enter (the stream reader re-samples at
//! the estimate and fits again, so the linearisation is only about the last correction). The
//! encoder errors are functions of the reading, so a constant encoder offset stays folded in
//! the chain (see the frames crate) and the once-per-revolution terms are what it leaves. The
//! harmonics' mean over an orbit is zero: `p` is the orbit-average chain.
//!
//! Each term is a column of the fit's Jacobian (exact for the encoder and harmonic terms, the
//! model being linear in them through the angles and the chain; first order for the offsets);
//! the observability report names what the poses, rates and times do not determine.

use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::misalignment::ChainErrors;
use serde::{Deserialize, Serialize};

use crate::CalibError;
use crate::Motion;

/// Which optional terms the full model estimates (default: none, the seven chain
/// parameters).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelTerms {
    /// Encoder scale factors `k_o`, `k_i` (dimensionless): `alpha' = (1 + k_o) alpha`.
    #[serde(default)]
    pub encoder_scale: bool,
    /// Once-per-revolution encoder errors `a cos(angle) + b sin(angle)` on each axis, radians.
    #[serde(default)]
    pub encoder_once_per_rev: bool,
    /// The camera's time offset against the encoders' clock, seconds (needs motion).
    #[serde(default)]
    pub camera_time_offset: bool,
    /// The tracker's time offset against the encoders' clock, seconds (needs the tracker to
    /// turn otherwise than the gimbal).
    #[serde(default)]
    pub tracker_time_offset: bool,
    /// Harmonics of the seven chain parameters in orbit phase.
    #[serde(default)]
    pub breathing: Option<Breathing>,
}

/// The orbit phase the chain breathes with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Breathing {
    /// The orbit period, seconds.
    pub period_s: f64,
    /// The frame time (`Observation::time_s`) at which the phase is zero, seconds.
    pub phase_epoch_s: f64,
    /// Harmonics estimated: 1 (cos and sin of the phase) or 2 (and of twice the phase).
    pub harmonics: usize,
}

/// Largest number of harmonics of [`Breathing`].
pub const MAX_HARMONICS: usize = 2;

/// The estimated values of the optional terms; zero where a term is not in the model.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TermValues {
    /// `[k_o, k_i]`.
    pub encoder_scale: [f64; 2],
    /// `[a_o, b_o, a_i, b_i]`, radians.
    pub once_per_rev: [f64; 4],
    /// `dt_c`, seconds.
    pub camera_time_offset_s: f64,
    /// `dt_t`, seconds.
    pub tracker_time_offset_s: f64,
    /// Chain harmonics, rows `cos(phi), sin(phi), cos(2 phi), sin(2 phi)`, each over the seven
    /// chain parameters, radians.
    pub breathing: [[f64; 7]; 2 * MAX_HARMONICS],
}

/// The unit of a parameter, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ParameterUnit {
    /// An angle, radians (reported in arcseconds).
    Radian,
    /// A time, seconds (reported in milliseconds).
    Second,
    /// A ratio (reported in parts per million).
    Ratio,
}

impl ParameterUnit {
    /// The factor from the parameter's unit to the reported one, and the reported unit's name.
    pub fn report(self) -> (f64, &'static str) {
        match self {
            ParameterUnit::Radian => (ARCSEC_PER_RAD, "arcsec"),
            ParameterUnit::Second => (1e3, "ms"),
            ParameterUnit::Ratio => (1e6, "ppm"),
        }
    }
}

const HARMONIC_ROWS: [&str; 4] = ["cos1", "sin1", "cos2", "sin2"];

impl ModelTerms {
    /// Checks the breathing settings: a finite positive period, a finite epoch, 1 or 2
    /// harmonics.
    pub fn check(&self) -> Result<(), CalibError> {
        if let Some(b) = &self.breathing {
            let bad = |problem: String| CalibError::InvalidParameter {
                what: "breathing",
                problem,
            };
            if !(b.period_s.is_finite() && b.period_s > 0.0) {
                return Err(bad(format!(
                    "period_s {} is not a positive number of seconds",
                    b.period_s
                )));
            }
            if !b.phase_epoch_s.is_finite() {
                return Err(bad(format!(
                    "phase_epoch_s {} is not finite",
                    b.phase_epoch_s
                )));
            }
            if !(1..=MAX_HARMONICS).contains(&b.harmonics) {
                return Err(bad(format!(
                    "harmonics {} is not 1 or {MAX_HARMONICS}",
                    b.harmonics
                )));
            }
        }
        Ok(())
    }

    /// Whether any term needs the frames' rates.
    pub fn needs_motion(&self) -> bool {
        self.camera_time_offset || self.tracker_time_offset
    }

    /// The parameters' layout, in the order of the fit's parameter vector.
    pub(crate) fn layout(&self) -> Layout {
        let mut n = ChainErrors::PARAMETERS;
        let mut take = |on: bool, k: usize| {
            on.then(|| {
                n += k;
                n - k
            })
        };
        let scale = take(self.encoder_scale, 2);
        let once_per_rev = take(self.encoder_once_per_rev, 4);
        let camera_dt = take(self.camera_time_offset, 1);
        let tracker_dt = take(self.tracker_time_offset, 1);
        let breathing = self.breathing.map(|b| {
            let start = take(true, 14 * b.harmonics).unwrap_or(0);
            (start, b)
        });
        Layout {
            n,
            scale,
            once_per_rev,
            camera_dt,
            tracker_dt,
            breathing,
        }
    }

    /// Number of parameters (seven and the terms').
    pub fn parameters(&self) -> usize {
        self.layout().n
    }

    /// The parameters' names, in order.
    pub fn names(&self) -> Vec<String> {
        self.describe().into_iter().map(|(n, _)| n).collect()
    }

    /// The parameters' units, in order.
    pub fn units(&self) -> Vec<ParameterUnit> {
        self.describe().into_iter().map(|(_, u)| u).collect()
    }

    fn describe(&self) -> Vec<(String, ParameterUnit)> {
        let mut out: Vec<(String, ParameterUnit)> = ChainErrors::PARAMETER_NAMES
            .iter()
            .map(|s| ((*s).to_owned(), ParameterUnit::Radian))
            .collect();
        let mut push = |name: &str, unit| out.push((name.to_owned(), unit));
        if self.encoder_scale {
            push("outer_scale", ParameterUnit::Ratio);
            push("inner_scale", ParameterUnit::Ratio);
        }
        if self.encoder_once_per_rev {
            for name in ["outer_cos", "outer_sin", "inner_cos", "inner_sin"] {
                push(name, ParameterUnit::Radian);
            }
        }
        if self.camera_time_offset {
            push("camera_time_offset", ParameterUnit::Second);
        }
        if self.tracker_time_offset {
            push("tracker_time_offset", ParameterUnit::Second);
        }
        if let Some(b) = &self.breathing {
            for row in HARMONIC_ROWS.iter().take(2 * b.harmonics) {
                for name in ChainErrors::PARAMETER_NAMES {
                    push(&format!("{name}_{row}"), ParameterUnit::Radian);
                }
            }
        }
        out
    }
}

/// Where each term sits in the parameter vector.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub(crate) n: usize,
    pub(crate) scale: Option<usize>,
    pub(crate) once_per_rev: Option<usize>,
    pub(crate) camera_dt: Option<usize>,
    pub(crate) tracker_dt: Option<usize>,
    pub(crate) breathing: Option<(usize, Breathing)>,
}

/// The harmonic factors `cos(phi), sin(phi), cos(2 phi), sin(2 phi)` at `time_s` (zero
/// beyond the harmonics estimated).
pub(crate) fn harmonic_factors(b: &Breathing, time_s: f64) -> [f64; 2 * MAX_HARMONICS] {
    // The phase's argument is reduced first so that a large time keeps its precision.
    let cycles = ((time_s - b.phase_epoch_s) / b.period_s).rem_euclid(1.0);
    let phi = std::f64::consts::TAU * cycles;
    let mut f = [0.0; 2 * MAX_HARMONICS];
    for h in 0..b.harmonics {
        let (s, c) = ((h + 1) as f64 * phi).sin_cos();
        f[2 * h] = c;
        f[2 * h + 1] = s;
    }
    f
}

impl Layout {
    /// The chain parameters at `time_s` (the harmonics added to the orbit average).
    pub(crate) fn chain_at(&self, p: &[f64], time_s: f64) -> [f64; 7] {
        let mut c = [0.0; 7];
        c.copy_from_slice(&p[..7]);
        if let Some((start, b)) = &self.breathing {
            let f = harmonic_factors(b, time_s);
            for (row, fr) in f.iter().enumerate().take(2 * b.harmonics) {
                for (k, ck) in c.iter_mut().enumerate() {
                    *ck += fr * p[start + 7 * row + k];
                }
            }
        }
        c
    }

    /// The values of the terms in `p`.
    pub(crate) fn values(&self, p: &[f64]) -> TermValues {
        let mut v = TermValues::default();
        if let Some(i) = self.scale {
            v.encoder_scale = [p[i], p[i + 1]];
        }
        if let Some(i) = self.once_per_rev {
            v.once_per_rev = [p[i], p[i + 1], p[i + 2], p[i + 3]];
        }
        if let Some(i) = self.camera_dt {
            v.camera_time_offset_s = p[i];
        }
        if let Some(i) = self.tracker_dt {
            v.tracker_time_offset_s = p[i];
        }
        if let Some((start, b)) = &self.breathing {
            for row in 0..2 * b.harmonics {
                for k in 0..7 {
                    v.breathing[row][k] = p[start + 7 * row + k];
                }
            }
        }
        v
    }

    /// The parameter vector of `chain` and `values`.
    pub(crate) fn pack(&self, chain: &[f64; 7], values: &TermValues) -> Vec<f64> {
        let mut p = vec![0.0; self.n];
        p[..7].copy_from_slice(chain);
        if let Some(i) = self.scale {
            p[i..i + 2].copy_from_slice(&values.encoder_scale);
        }
        if let Some(i) = self.once_per_rev {
            p[i..i + 4].copy_from_slice(&values.once_per_rev);
        }
        if let Some(i) = self.camera_dt {
            p[i] = values.camera_time_offset_s;
        }
        if let Some(i) = self.tracker_dt {
            p[i] = values.tracker_time_offset_s;
        }
        if let Some((start, b)) = &self.breathing {
            for row in 0..2 * b.harmonics {
                p[start + 7 * row..start + 7 * row + 7].copy_from_slice(&values.breathing[row]);
            }
        }
        p
    }
}

/// The encoder error of one axis at reading `angle`: `k angle + a cos(angle) + b sin(angle)`.
pub(crate) fn encoder_error(scale: f64, a: f64, b: f64, angle: f64) -> f64 {
    let (s, c) = angle.sin_cos();
    scale * angle + a * c + b * s
}

impl TermValues {
    /// The encoder readings corrected by the scale and once-per-revolution terms, radians.
    pub fn corrected_angles(&self, alpha: f64, beta: f64) -> (f64, f64) {
        let [ko, ki] = self.encoder_scale;
        let [ao, bo, ai, bi] = self.once_per_rev;
        (
            alpha + encoder_error(ko, ao, bo, alpha),
            beta + encoder_error(ki, ai, bi, beta),
        )
    }

    /// The chain at `time_s` under `terms` (the orbit average `chain` when the model does not
    /// breathe).
    pub fn chain_at(&self, chain: &ChainErrors, terms: &ModelTerms, time_s: f64) -> ChainErrors {
        let layout = terms.layout();
        let p = layout.pack(&chain.to_parameters(), self);
        ChainErrors::from_parameters(&layout.chain_at(&p, time_s))
    }

    /// The time shifts a frame's inputs get, seconds: the encoders' (`dt_c`) and the
    /// tracker's (`dt_c - dt_t`).
    pub(crate) fn shifts(&self) -> (f64, f64) {
        (
            self.camera_time_offset_s,
            self.camera_time_offset_s - self.tracker_time_offset_s,
        )
    }

    /// The values of the terms of `terms`, in the order of their names after the seven chain
    /// parameters (what a file lists).
    pub fn to_vector(&self, terms: &ModelTerms) -> Vec<f64> {
        terms
            .layout()
            .pack(&[0.0; 7], self)
            .split_off(ChainErrors::PARAMETERS)
    }

    /// The inverse of [`TermValues::to_vector`] (missing values are zero, extra ones ignored).
    pub fn from_vector(terms: &ModelTerms, values: &[f64]) -> Self {
        let layout = terms.layout();
        let mut p = vec![0.0; layout.n];
        for (slot, v) in p[ChainErrors::PARAMETERS..].iter_mut().zip(values) {
            *slot = *v;
        }
        layout.values(&p)
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.encoder_scale
            .iter()
            .chain(&self.once_per_rev)
            .chain([&self.camera_time_offset_s, &self.tracker_time_offset_s])
            .chain(self.breathing.iter().flatten())
            .all(|x| x.is_finite())
    }
}

/// The inputs of a frame moved by the shifts of [`TermValues::shifts`], to first order in
/// the shift (what the fit's Jacobian assumes): tracker `exp(-[omega s_t]) A0`, angles plus
/// rate times `s_c`.
pub(crate) fn shifted_angles(alpha: f64, beta: f64, motion: &Motion, s_c: f64) -> (f64, f64) {
    (
        alpha + motion.outer_rate * s_c,
        beta + motion.inner_rate * s_c,
    )
}
