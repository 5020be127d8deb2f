//! The paper's estimator, as published (eqs 13-21), flaws included, for reproduction.
//!
//! Per frame with a camera solution: `T = A4 A3^-1`, `d_alpha' = arccos T(1,1)`,
//! `d_beta' = arcsin T(3,2)` ([`PaperMisalignment::extract_paper`]). Then:
//!
//! 1. **First filter** (the paper's): drop every frame with `|d_alpha'|` or `|d_beta'|` above
//!    3 degrees.
//! 2. **Second filter** (the paper gives no rule; ours): one pass of a leave-one-out
//!    3-sigma test. A frame is dropped when, for either angle, its value is further than
//!    `second_filter_k` (3) sample standard deviations of the *other* surviving frames from
//!    their mean (deviations below `second_filter_floor`, 1e-9 rad, never count, so that
//!    rounding noise is not judged when the spread is zero). Leaving the frame out keeps a single gross error from inflating the spread
//!    it is judged by. Applied only when at least 3 frames survive the first filter.
//! 3. The estimate is the plain mean of each angle over the survivors; `sigma` is their sample
//!    standard deviation (the paper's eqs 20-21, read as such), and the standard error of the
//!    mean `sigma / sqrt(n)` is given too.
//!
//! The flaws, kept on purpose (see `docs/calibration.md`): `arccos` loses the sign of
//! `d_alpha` and amplifies noise near zero; `T(1,1)` also shrinks with any roll error, which
//! it reads as `d_alpha`; roll is not estimated; frames are not weighted by their
//! covariances; a constant `T` cannot represent encoder offsets once the gimbal moves; and the
//! mean does not remove a biased (e.g. uniform `U(0,1)`) noise.

use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::{ChainErrors, PaperMisalignment};
use serde::{Deserialize, Serialize};

use crate::{CalibError, CalibratedModel, Observation, observation::validate};

const ESTIMATOR: &str = "paper estimator";

/// The paper's filter settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperParams {
    /// First filter threshold on `|d_alpha'|` and `|d_beta'|`, radians. Default 3 degrees.
    pub first_filter: f64,
    /// Second filter: leave-one-out threshold in sample standard deviations. Default 3.
    pub second_filter_k: f64,
    /// Second filter: deviations below this are never outliers, radians. Default 1e-9 rad
    /// (0.2 milliarcsecond): a guard against judging rounding noise when the spread is zero
    /// (noise-free data), far below any real spread.
    pub second_filter_floor: f64,
}

impl Default for PaperParams {
    fn default() -> Self {
        Self {
            first_filter: 3.0_f64.to_radians(),
            second_filter_k: 3.0,
            second_filter_floor: 1e-9,
        }
    }
}

/// What the filters did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PaperVerdict {
    /// Used in the mean.
    Kept,
    /// Dropped by the 3 degree threshold.
    FirstFilter,
    /// Dropped by the leave-one-out test.
    SecondFilter,
}

/// One frame's values and fate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperFrame {
    /// Position in the input slice.
    pub index: usize,
    /// The frame's identifier.
    pub frame_id: u64,
    /// `arccos T(1,1)`, radians.
    pub d_alpha: f64,
    /// `arcsin T(3,2)`, radians.
    pub d_beta: f64,
    /// What the filters did.
    pub verdict: PaperVerdict,
}

/// The paper's estimate and its bookkeeping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperEstimate {
    /// The means of the surviving per-frame values.
    pub misalignment: PaperMisalignment,
    /// Sample standard deviation of the surviving `d_alpha'`, radians (the paper's sigma1).
    pub sigma_alpha: f64,
    /// Sample standard deviation of the surviving `d_beta'`, radians (sigma2).
    pub sigma_beta: f64,
    /// Standard error of the mean of `d_alpha'`, radians.
    pub standard_error_alpha: f64,
    /// Standard error of the mean of `d_beta'`, radians.
    pub standard_error_beta: f64,
    /// All frames given.
    pub frames_total: usize,
    /// Frames without a camera solution (kept in the count, not used).
    pub frames_without_camera: usize,
    /// Frames dropped by the first filter.
    pub dropped_first: usize,
    /// Frames dropped by the second filter.
    pub dropped_second: usize,
    /// Frames in the mean.
    pub kept: usize,
    /// Every frame with a camera solution, in input order.
    pub per_frame: Vec<PaperFrame>,
}

/// The paper's figures of merit against a known truth (eqs 18-21).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperFigures {
    /// `(d_alpha' - d_alpha) / d_alpha` (signed, as the paper's section 3.3.2 reports it);
    /// `None` when the true `d_alpha` is zero.
    pub k1_signed: Option<f64>,
    /// `(d_beta' - d_beta) / d_beta`, signed; `None` when the true `d_beta` is zero.
    pub k2_signed: Option<f64>,
    /// `|K1|` (eq 18).
    pub k1: Option<f64>,
    /// `|K2|` (eq 19).
    pub k2: Option<f64>,
    /// Sample standard deviation of `d_alpha'`, radians (eq 20).
    pub sigma1: f64,
    /// Sample standard deviation of `d_beta'`, radians (eq 21).
    pub sigma2: f64,
    /// Standard error of the mean of `d_alpha'`, radians.
    pub standard_error1: f64,
    /// Standard error of the mean of `d_beta'`, radians.
    pub standard_error2: f64,
}

impl PaperEstimate {
    /// The figures of merit against the injected truth.
    pub fn figures_of_merit(&self, truth: &PaperMisalignment) -> PaperFigures {
        let relative = |est: f64, t: f64| (t != 0.0).then(|| (est - t) / t);
        let k1 = relative(self.misalignment.d_alpha, truth.d_alpha);
        let k2 = relative(self.misalignment.d_beta, truth.d_beta);
        PaperFigures {
            k1_signed: k1,
            k2_signed: k2,
            k1: k1.map(f64::abs),
            k2: k2.map(f64::abs),
            sigma1: self.sigma_alpha,
            sigma2: self.sigma_beta,
            standard_error1: self.standard_error_alpha,
            standard_error2: self.standard_error_beta,
        }
    }

    /// The estimate as a model: `A4 = T A3` with the mean angles (the sign of `d_alpha` as
    /// the paper's `arccos` gives it, i.e. never negative).
    pub fn model(&self, mounts: &Mounts) -> CalibratedModel {
        CalibratedModel {
            mounts: *mounts,
            chain: ChainErrors::from_paper(&self.misalignment),
        }
    }
}

/// Mean and sample standard deviation, by a shifted two-pass sum.
fn mean_std(values: impl Iterator<Item = f64> + Clone) -> (f64, f64, usize) {
    let n = values.clone().count();
    let mean = values.clone().sum::<f64>() / n as f64;
    let ss: f64 = values.map(|x| (x - mean) * (x - mean)).sum();
    let std = if n > 1 {
        (ss / (n as f64 - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    (mean, std, n)
}

/// Indices (into `values`) failing the leave-one-out `k`-sigma test.
fn leave_one_out_outliers(values: &[f64], k: f64, floor: f64) -> Vec<bool> {
    let n = values.len();
    let nf = n as f64;
    let (mean, _, _) = mean_std(values.iter().copied());
    // Centred sums: S = sum of (x - mean) is 0, Q = sum of (x - mean)^2.
    let q: f64 = values.iter().map(|x| (x - mean) * (x - mean)).sum();
    values
        .iter()
        .map(|&x| {
            let c = x - mean;
            // Without x: mean_-i - mean = -c/(n-1), and the centred sum of squares of the
            // others is Q - c^2 - c^2/(n-1) = Q - c^2 n/(n-1).
            let mean_rest = mean - c / (nf - 1.0);
            let ss_rest = (q - c * c * nf / (nf - 1.0)).max(0.0);
            let std_rest = (ss_rest / (nf - 2.0)).sqrt();
            (x - mean_rest).abs() > (k * std_rest).max(floor)
        })
        .collect()
}

/// The paper's estimator. Needs at least 2 frames with a camera solution (for a sample
/// standard deviation), and at least 2 surviving the filters.
pub fn paper_estimate(
    mounts: &Mounts,
    observations: &[Observation],
    params: &PaperParams,
) -> Result<PaperEstimate, CalibError> {
    validate(observations)?;
    if ![
        params.first_filter,
        params.second_filter_k,
        params.second_filter_floor,
    ]
    .iter()
    .all(|x| x.is_finite())
    {
        return Err(CalibError::NotFinite {
            what: "paper filter thresholds",
        });
    }
    let mut per_frame: Vec<PaperFrame> = observations
        .iter()
        .enumerate()
        .filter_map(|(index, o)| {
            let camera = o.camera.as_ref()?;
            let a3 = mounts.predicted_camera(&o.tracker, &o.angles);
            let t = camera.attitude * a3.inverse();
            let angles = PaperMisalignment::extract_paper(&t);
            Some(PaperFrame {
                index,
                frame_id: o.frame_id,
                d_alpha: angles.d_alpha,
                d_beta: angles.d_beta,
                verdict: PaperVerdict::Kept,
            })
        })
        .collect();
    let usable = per_frame.len();
    if usable < 2 {
        return Err(CalibError::TooFewFrames {
            estimator: ESTIMATOR,
            usable,
            needed: 2,
        });
    }
    for f in &mut per_frame {
        if f.d_alpha.abs() > params.first_filter || f.d_beta.abs() > params.first_filter {
            f.verdict = PaperVerdict::FirstFilter;
        }
    }
    let survivors: Vec<usize> = (0..usable)
        .filter(|&i| per_frame[i].verdict == PaperVerdict::Kept)
        .collect();
    let dropped_first = usable - survivors.len();
    if survivors.len() >= 3 {
        let alphas: Vec<f64> = survivors.iter().map(|&i| per_frame[i].d_alpha).collect();
        let betas: Vec<f64> = survivors.iter().map(|&i| per_frame[i].d_beta).collect();
        let out_a =
            leave_one_out_outliers(&alphas, params.second_filter_k, params.second_filter_floor);
        let out_b =
            leave_one_out_outliers(&betas, params.second_filter_k, params.second_filter_floor);
        for (j, &i) in survivors.iter().enumerate() {
            if out_a[j] || out_b[j] {
                per_frame[i].verdict = PaperVerdict::SecondFilter;
            }
        }
    }
    let kept_frames = || per_frame.iter().filter(|f| f.verdict == PaperVerdict::Kept);
    let kept = kept_frames().count();
    if kept < 2 {
        return Err(CalibError::TooFewAfterFiltering {
            estimator: ESTIMATOR,
            usable,
            kept,
            needed: 2,
        });
    }
    let (mean_a, std_a, n) = mean_std(kept_frames().map(|f| f.d_alpha));
    let (mean_b, std_b, _) = mean_std(kept_frames().map(|f| f.d_beta));
    let root_n = (n as f64).sqrt();
    Ok(PaperEstimate {
        misalignment: PaperMisalignment {
            d_alpha: mean_a,
            d_beta: mean_b,
        },
        sigma_alpha: std_a,
        sigma_beta: std_b,
        standard_error_alpha: std_a / root_n,
        standard_error_beta: std_b / root_n,
        frames_total: observations.len(),
        frames_without_camera: observations.len() - usable,
        dropped_first,
        dropped_second: usable - dropped_first - kept,
        kept,
        per_frame,
    })
}
