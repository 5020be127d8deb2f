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

#[cfg(test)]
mod tests {
    use super::*;

    fn breathing(harmonics: usize) -> Breathing {
        Breathing {
            period_s: 5400.0,
            phase_epoch_s: 1234.5,
            harmonics,
        }
    }

    /// Every combination of the terms: 16 switches times no breathing, one or two harmonics.
    fn every_combination() -> Vec<ModelTerms> {
        let mut out = Vec::new();
        for bits in 0..16u8 {
            for h in [None, Some(1), Some(2)] {
                out.push(ModelTerms {
                    encoder_scale: bits & 1 != 0,
                    encoder_once_per_rev: bits & 2 != 0,
                    camera_time_offset: bits & 4 != 0,
                    tracker_time_offset: bits & 8 != 0,
                    breathing: h.map(breathing),
                });
            }
        }
        out
    }

    #[test]
    fn reports_are_in_arcseconds_milliseconds_and_parts_per_million() {
        // Oracle: 180 * 3600 / pi arcseconds in a radian.
        let (f, unit) = ParameterUnit::Radian.report();
        assert!((f - 180.0 * 3600.0 / std::f64::consts::PI).abs() < 1e-9);
        assert_eq!(unit, "arcsec");
        assert_eq!(ParameterUnit::Second.report(), (1e3, "ms"));
        assert_eq!(ParameterUnit::Ratio.report(), (1e6, "ppm"));
    }

    #[test]
    fn breathing_settings_out_of_range_are_refused_by_name() {
        let refused = |b: Breathing| {
            let terms = ModelTerms {
                breathing: Some(b),
                ..ModelTerms::default()
            };
            match terms.check() {
                Err(CalibError::InvalidParameter { what, problem }) => {
                    assert_eq!(what, "breathing");
                    problem
                }
                other => panic!("{b:?}: expected a refusal, got {other:?}"),
            }
        };
        let b = breathing(1);
        for period_s in [0.0, -0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let problem = refused(Breathing { period_s, ..b });
            assert!(problem.starts_with("period_s"), "{problem}");
        }
        for phase_epoch_s in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let problem = refused(Breathing { phase_epoch_s, ..b });
            assert!(problem.starts_with("phase_epoch_s"), "{problem}");
        }
        for harmonics in [0, 3, 100] {
            let problem = refused(Breathing { harmonics, ..b });
            assert!(problem.starts_with("harmonics"), "{problem}");
        }
        // In range: the smallest positive period, any finite epoch, 1 and 2 harmonics, none.
        for ok in [
            Breathing {
                period_s: f64::MIN_POSITIVE,
                ..b
            },
            Breathing {
                phase_epoch_s: -1e12,
                harmonics: 2,
                ..b
            },
        ] {
            let terms = ModelTerms {
                breathing: Some(ok),
                ..ModelTerms::default()
            };
            assert!(terms.check().is_ok(), "{ok:?}");
        }
        assert!(ModelTerms::default().check().is_ok());
    }

    #[test]
    fn the_parameters_names_and_units_follow_the_terms() {
        // Oracle: 7 chain parameters, then 2 scales (ratios), 4 once-per-revolution
        // (radians), a camera and a tracker offset (seconds), 14 harmonics per harmonic
        // (radians), counted here from the switches; motion is needed exactly for an offset.
        for terms in every_combination() {
            let want = 7
                + 2 * usize::from(terms.encoder_scale)
                + 4 * usize::from(terms.encoder_once_per_rev)
                + usize::from(terms.camera_time_offset)
                + usize::from(terms.tracker_time_offset)
                + terms.breathing.map_or(0, |b| 14 * b.harmonics);
            assert_eq!(terms.parameters(), want, "{terms:?}");
            let (names, units) = (terms.names(), terms.units());
            assert_eq!((names.len(), units.len()), (want, want), "{terms:?}");
            let count = |u| units.iter().filter(|&&x| x == u).count();
            assert_eq!(
                count(ParameterUnit::Ratio),
                2 * usize::from(terms.encoder_scale)
            );
            assert_eq!(
                count(ParameterUnit::Second),
                usize::from(terms.camera_time_offset) + usize::from(terms.tracker_time_offset)
            );
            let mut unique = names.clone();
            unique.sort();
            unique.dedup();
            assert_eq!(unique.len(), want, "{names:?}");
            assert_eq!(names[..7], ChainErrors::PARAMETER_NAMES);
            assert_eq!(
                terms.needs_motion(),
                terms.camera_time_offset || terms.tracker_time_offset,
                "{terms:?}"
            );
        }
    }

    #[test]
    fn the_harmonic_factors_are_those_of_the_orbit_phase() {
        // Oracle: phi = 2 pi (t - t_0) / period written out, and cos(h phi), sin(h phi) for
        // h up to the harmonics, zero beyond (1e-12). A time of 1e9 s keeps its phase to the
        // rounding of the time itself (1e-7 s: 1e-10 rad), asserted 1e-8.
        for h in [1, 2] {
            let b = breathing(h);
            for t in [0.0, 1234.5, 1300.0, 4000.0, -2e4, 1e5 + 0.3] {
                let phi = std::f64::consts::TAU * (t - b.phase_epoch_s) / b.period_s;
                let want = [phi.cos(), phi.sin(), (2.0 * phi).cos(), (2.0 * phi).sin()];
                let got = harmonic_factors(&b, t);
                for k in 0..4 {
                    let w = if k < 2 * h { want[k] } else { 0.0 };
                    assert!((got[k] - w).abs() < 1e-12, "t {t}, {h}: {got:?}");
                }
            }
            // A quarter of an orbit after a whole number of orbits, at about 1e9 s.
            let t = b.phase_epoch_s + (185_185.0 + 0.25) * b.period_s;
            let got = harmonic_factors(&b, t);
            let want = [0.0, 1.0, -1.0, 0.0];
            for k in 0..2 * h {
                assert!((got[k] - want[k]).abs() < 1e-8, "{got:?}");
            }
        }
    }

    #[test]
    fn parameter_vectors_term_values_and_the_breathing_chain_agree() {
        // Oracle: the layout written out. Packing the values read from a vector gives the
        // vector back; the values are the vector's slots in the names' order; the chain at
        // `t` is the orbit average plus each harmonic row times its factor.
        for terms in every_combination() {
            let layout = terms.layout();
            let n = terms.parameters();
            assert_eq!(layout.n, n);
            let p: Vec<f64> = (0..n).map(|i| 1e-3 * (i as f64 + 1.0)).collect();
            let v = layout.values(&p);
            assert_eq!(layout.pack(p[..7].try_into().unwrap(), &v), p, "{terms:?}");
            assert_eq!(v.to_vector(&terms), p[7..], "{terms:?}");
            assert_eq!(TermValues::from_vector(&terms, &p[7..]), v);
            let names = terms.names();
            let at = |name: &str| names.iter().position(|x| x == name).map(|i| p[i]);
            let or0 = |name: &str| at(name).unwrap_or(0.0);
            assert_eq!(v.encoder_scale, [or0("outer_scale"), or0("inner_scale")]);
            assert_eq!(
                v.once_per_rev,
                ["outer_cos", "outer_sin", "inner_cos", "inner_sin"].map(or0)
            );
            assert_eq!(v.camera_time_offset_s, or0("camera_time_offset"));
            assert_eq!(v.tracker_time_offset_s, or0("tracker_time_offset"));
            for (row, r) in HARMONIC_ROWS.iter().enumerate() {
                for (k, c) in ChainErrors::PARAMETER_NAMES.iter().enumerate() {
                    assert_eq!(v.breathing[row][k], or0(&format!("{c}_{r}")), "{terms:?}");
                }
            }
            let t = 4321.0;
            let chain = layout.chain_at(&p, t);
            for k in 0..7 {
                let mut want = p[k];
                if let Some(b) = &terms.breathing {
                    let f = harmonic_factors(b, t);
                    for (fr, row) in f.iter().zip(&v.breathing).take(2 * b.harmonics) {
                        want += fr * row[k];
                    }
                }
                assert!((chain[k] - want).abs() < 1e-15, "{terms:?}");
            }
            // Missing values are zero, extra ones ignored.
            let short = TermValues::from_vector(&terms, &p[7..n.max(8) - 1]);
            let long = TermValues::from_vector(&terms, &[&p[7..], &[9.0, 9.0]].concat());
            assert_eq!(long, v);
            let mut shortened = p[7..].to_vec();
            if let Some(last) = shortened.last_mut() {
                *last = 0.0;
            }
            assert_eq!(short.to_vector(&terms), shortened);
        }
    }

    #[test]
    fn the_encoder_errors_time_shifts_and_finiteness_follow_their_formulas() {
        // Oracle: k angle + a cos(angle) + b sin(angle) written out; shifts (dt_c, dt_c - dt_t).
        let v = TermValues {
            encoder_scale: [2e-4, -3e-4],
            once_per_rev: [1e-5, -2e-5, 3e-5, 4e-5],
            camera_time_offset_s: 0.02,
            tracker_time_offset_s: -0.005,
            ..TermValues::default()
        };
        let (alpha, beta) = (0.7, -1.2);
        let (a, b) = v.corrected_angles(alpha, beta);
        let want_a = alpha + 2e-4 * alpha + 1e-5 * alpha.cos() - 2e-5 * alpha.sin();
        let want_b = beta - 3e-4 * beta + 3e-5 * beta.cos() + 4e-5 * beta.sin();
        assert!((a - want_a).abs() < 1e-15 && (b - want_b).abs() < 1e-15);
        assert_eq!(v.shifts(), (0.02, 0.025));
        let motion = Motion {
            outer_rate: 0.1,
            inner_rate: -0.2,
            tracker_rate: nalgebra::Vector3::zeros(),
        };
        assert_eq!(
            shifted_angles(alpha, beta, &motion, 0.5),
            (alpha + 0.05, beta - 0.1)
        );
        assert!(v.is_finite());
        for k in 0..36 {
            let mut bad = v;
            let slot = match k {
                0..2 => &mut bad.encoder_scale[k],
                2..6 => &mut bad.once_per_rev[k - 2],
                6 => &mut bad.camera_time_offset_s,
                7 => &mut bad.tracker_time_offset_s,
                _ => &mut bad.breathing[(k - 8) / 7][(k - 8) % 7],
            };
            *slot = if k % 2 == 0 { f64::NAN } else { f64::INFINITY };
            assert!(!bad.is_finite(), "slot {k}");
        }
    }
}
