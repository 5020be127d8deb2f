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
//! `d_alpha` and amplifies noise near zero; `T(1,1)` also shrinks with any roll error
//! (`T(1,1) = cos(d_alpha) cos(roll)` exactly for a roll applied first), which it reads as
//! `d_alpha`; roll is not estimated; frames are not weighted by their covariances; a constant
//! `T` cannot represent an outer encoder offset once the inner angle moves (an inner offset it
//! always can; and there `arccos T(1,1)` stays exact where `atan2` follows `d_alpha cos beta`);
//! and the mean returns static offset plus the mean of the gimbal noise (e.g. uniform
//! `U(0,1)`), unable to separate the two: the paper's 3.2 and 3.3.2 inputs are stated as such
//! means.

use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::{ChainErrors, PaperMisalignment};
use serde::{Deserialize, Serialize};

use bytemuck::{Pod, Zeroable};

use crate::store::{Intake, PerFrame, Storage};
use crate::{CalibError, CalibratedModel, Observation, ObservationSink};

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
    /// Every frame with a camera solution, in input order (empty when the estimate was asked
    /// for counts only, [`PerFrame::CountOnly`]).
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
        CalibratedModel::chain_only(*mounts, ChainErrors::from_paper(&self.misalignment))
    }
}

/// A frame's paper angles, prepared.
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct Angles {
    index: u64,
    frame_id: u64,
    d_alpha: f64,
    d_beta: f64,
}

/// The leave-one-out test of one angle: mean and centred sum of squares of the survivors of
/// the first filter.
#[derive(Debug, Clone, Copy)]
struct LeaveOneOut {
    mean: f64,
    q: f64,
    n: f64,
    k: f64,
    floor: f64,
}

impl LeaveOneOut {
    /// The mean and sample standard deviation of the other values, `x` left out.
    fn without(&self, x: f64) -> (f64, f64) {
        let c = x - self.mean;
        // Without x: mean_-i - mean = -c/(n-1), and the centred sum of squares of the others
        // is Q - c^2 - c^2/(n-1) = Q - c^2 n/(n-1).
        let mean_rest = self.mean - c / (self.n - 1.0);
        let ss_rest = (self.q - c * c * self.n / (self.n - 1.0)).max(0.0);
        (mean_rest, (ss_rest / (self.n - 2.0)).sqrt())
    }

    /// Whether `x` fails the test.
    fn outlier(&self, x: f64) -> bool {
        let (mean_rest, std_rest) = self.without(x);
        (x - mean_rest).abs() > (self.k * std_rest).max(self.floor)
    }
}

/// The paper estimator's input, given one observation at a time: each is validated and
/// reduced to its two angles (32 bytes) in a [`Storage`]; the estimate then makes its passes
/// over those. [`paper_estimate`] is this on a slice, in memory.
#[derive(Debug)]
pub struct PaperInput {
    mounts: Mounts,
    intake: Intake<Angles>,
}

impl PaperInput {
    /// An empty input for a gimbal with `mounts`.
    pub fn new(mounts: &Mounts, storage: &Storage) -> Self {
        Self {
            mounts: *mounts,
            intake: Intake::new(storage, "paper-estimator frames"),
        }
    }

    /// The paper's estimate over the observations given. Needs at least 2 with a camera
    /// solution (for a sample standard deviation), and at least 2 surviving the filters.
    /// With [`PerFrame::CountOnly`] the frames' values and verdicts are not listed.
    pub fn estimate(
        self,
        params: &PaperParams,
        per_frame: PerFrame,
    ) -> Result<PaperEstimate, CalibError> {
        let mut listed = Vec::new();
        let keep = per_frame == PerFrame::Keep;
        let mut e = self.estimate_each(params, &mut |f| {
            if keep {
                listed.push(f);
            }
        })?;
        e.per_frame = listed;
        Ok(e)
    }

    /// [`PaperInput::estimate`] with [`PerFrame::CountOnly`], handing each frame with a
    /// camera solution (its values and verdict) to `each` instead, in the order of the
    /// observations, once the filters are known (before the last pass; an error after it is
    /// still an error).
    pub fn estimate_each(
        mut self,
        params: &PaperParams,
        each: &mut dyn FnMut(PaperFrame),
    ) -> Result<PaperEstimate, CalibError> {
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
        let total = self.intake.total();
        let frames = &mut self.intake.frames;
        let usable = frames.len();
        if usable < 2 {
            return Err(CalibError::TooFewFrames {
                estimator: ESTIMATOR,
                usable,
                needed: 2,
            });
        }
        let first = |f: &Angles| {
            f.d_alpha.abs() > params.first_filter || f.d_beta.abs() > params.first_filter
        };
        // The survivors of the first filter: their means, then their centred sums of squares.
        let (mut survivors, mut sum_a, mut sum_b) = (0usize, 0.0, 0.0);
        frames.for_each(|f| {
            if !first(f) {
                survivors += 1;
                sum_a += f.d_alpha;
                sum_b += f.d_beta;
            }
            Ok(())
        })?;
        let dropped_first = usable - survivors;
        let second = if survivors >= 3 {
            let n = survivors as f64;
            let (mean_a, mean_b) = (sum_a / n, sum_b / n);
            let (mut qa, mut qb) = (0.0, 0.0);
            frames.for_each(|f| {
                if !first(f) {
                    qa += (f.d_alpha - mean_a) * (f.d_alpha - mean_a);
                    qb += (f.d_beta - mean_b) * (f.d_beta - mean_b);
                }
                Ok(())
            })?;
            let test = |mean, q| LeaveOneOut {
                mean,
                q,
                n,
                k: params.second_filter_k,
                floor: params.second_filter_floor,
            };
            Some((test(mean_a, qa), test(mean_b, qb)))
        } else {
            None
        };
        let verdict = |f: &Angles| {
            if first(f) {
                PaperVerdict::FirstFilter
            } else if second.is_some_and(|(a, b)| a.outlier(f.d_alpha) || b.outlier(f.d_beta)) {
                PaperVerdict::SecondFilter
            } else {
                PaperVerdict::Kept
            }
        };
        // The kept frames: mean, then sample standard deviation (a shifted two-pass sum).
        let (mut sum_a, mut sum_b, mut kept) = (0.0, 0.0, 0usize);
        frames.for_each(|f| {
            let v = verdict(f);
            if v == PaperVerdict::Kept {
                kept += 1;
                sum_a += f.d_alpha;
                sum_b += f.d_beta;
            }
            each(PaperFrame {
                index: f.index as usize,
                frame_id: f.frame_id,
                d_alpha: f.d_alpha,
                d_beta: f.d_beta,
                verdict: v,
            });
            Ok(())
        })?;
        if kept < 2 {
            return Err(CalibError::TooFewAfterFiltering {
                estimator: ESTIMATOR,
                usable,
                kept,
                needed: 2,
            });
        }
        let n = kept as f64;
        let (mean_a, mean_b) = (sum_a / n, sum_b / n);
        let (mut ss_a, mut ss_b) = (0.0, 0.0);
        frames.for_each(|f| {
            if verdict(f) == PaperVerdict::Kept {
                ss_a += (f.d_alpha - mean_a) * (f.d_alpha - mean_a);
                ss_b += (f.d_beta - mean_b) * (f.d_beta - mean_b);
            }
            Ok(())
        })?;
        let (std_a, std_b) = ((ss_a / (n - 1.0)).sqrt(), (ss_b / (n - 1.0)).sqrt());
        let root_n = n.sqrt();
        Ok(PaperEstimate {
            misalignment: PaperMisalignment {
                d_alpha: mean_a,
                d_beta: mean_b,
            },
            sigma_alpha: std_a,
            sigma_beta: std_b,
            standard_error_alpha: std_a / root_n,
            standard_error_beta: std_b / root_n,
            frames_total: total,
            frames_without_camera: total - usable,
            dropped_first,
            dropped_second: usable - dropped_first - kept,
            kept,
            per_frame: Vec::new(),
        })
    }
}

impl ObservationSink for PaperInput {
    fn push(&mut self, o: &Observation) -> Result<(), CalibError> {
        let mounts = &self.mounts;
        self.intake.push(o, |index| {
            Ok(o.camera.as_ref().map(|camera| {
                let a3 = mounts.predicted_camera(&o.tracker, &o.angles);
                let angles = PaperMisalignment::extract_paper(&(camera.attitude * a3.inverse()));
                Angles {
                    index: index as u64,
                    frame_id: o.frame_id,
                    d_alpha: angles.d_alpha,
                    d_beta: angles.d_beta,
                }
            }))
        })
    }

    fn len(&self) -> usize {
        self.intake.total()
    }

    fn reserve(&mut self, n: usize) {
        self.intake.frames.reserve(n);
    }
}

/// The paper's estimator (a [`PaperInput`] in memory; use one directly for data that do not
/// fit). Needs at least 2 frames with a camera solution (for a sample standard deviation),
/// and at least 2 surviving the filters.
pub fn paper_estimate(
    mounts: &Mounts,
    observations: &[Observation],
    params: &PaperParams,
) -> Result<PaperEstimate, CalibError> {
    let mut input = PaperInput::new(mounts, &Storage::memory());
    input.extend_from_slice(observations)?;
    input.estimate(params, PerFrame::Keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::sim::{DEG, Scenario, simulate};
    use boresight_frames::misalignment::{EncoderOffsets, TruthChain};
    use nalgebra::Vector3;
    use rand::{RngExt, SeedableRng};

    /// The paper's estimate done by brute force from the per-frame values: the first filter,
    /// the leave-one-out test with each survivor's mean and deviation recomputed without it
    /// (only with 3 or more survivors), then the mean, sample deviation and standard error
    /// of the kept frames. Returns the verdicts and the estimate's numbers.
    fn brute_force(frames: &[PaperFrame], p: &PaperParams) -> (Vec<PaperVerdict>, [f64; 6]) {
        let first =
            |f: &PaperFrame| f.d_alpha.abs() > p.first_filter || f.d_beta.abs() > p.first_filter;
        let survivors: Vec<&PaperFrame> = frames.iter().filter(|f| !first(f)).collect();
        let out = |f: &PaperFrame, value: fn(&PaperFrame) -> f64| {
            let rest: Vec<f64> = survivors
                .iter()
                .filter(|g| g.index != f.index)
                .map(|g| value(g))
                .collect();
            let m = rest.iter().sum::<f64>() / rest.len() as f64;
            let sd = (rest.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (rest.len() - 1) as f64)
                .sqrt();
            let threshold = (p.second_filter_k * sd).max(p.second_filter_floor);
            let distance = (value(f) - m).abs();
            assert!(
                (distance - threshold).abs() > 1e-9 * threshold,
                "frame {} sits on its threshold: the verdict would be rounding's",
                f.index
            );
            distance > threshold
        };
        let verdicts: Vec<PaperVerdict> = frames
            .iter()
            .map(|f| {
                if first(f) {
                    PaperVerdict::FirstFilter
                } else if survivors.len() >= 3 && (out(f, |g| g.d_alpha) || out(f, |g| g.d_beta)) {
                    PaperVerdict::SecondFilter
                } else {
                    PaperVerdict::Kept
                }
            })
            .collect();
        let kept: Vec<&PaperFrame> = frames
            .iter()
            .zip(&verdicts)
            .filter(|(_, v)| **v == PaperVerdict::Kept)
            .map(|(f, _)| f)
            .collect();
        let n = kept.len() as f64;
        let stats = |value: fn(&PaperFrame) -> f64| {
            let m = kept.iter().map(|f| value(f)).sum::<f64>() / n;
            let sd = (kept.iter().map(|f| (value(f) - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            (m, sd)
        };
        let (ma, sa) = stats(|f| f.d_alpha);
        let (mb, sb) = stats(|f| f.d_beta);
        (verdicts, [ma, mb, sa, sb, sa / n.sqrt(), sb / n.sqrt()])
    }

    #[test]
    fn the_paper_estimate_is_the_brute_force_one() {
        // Oracle: `brute_force` on the frames' listed values, for the frames up to the 10th,
        // the 60th and the last with a camera solution of a noisy set of 400 with 15 % gross errors of
        // 0.5 to 6 degrees (some beyond the first filter by one angle only, some inside it)
        // and 10 % unsolved frames; for two good frames (the fewest the estimator takes); and
        // for a 3-frame set of two good frames and one gross
        // error inside the first filter, which only the second filter drops. Same verdicts,
        // same counts, numbers to 1e-12 of their size; the count-only pass hands over the same
        // frames and gives the same estimate. And all 400 again with the first filter's
        // threshold set to a kept frame's own d_alpha, then to another's d_beta (the mounting
        // makes the two about equal, so either may be a frame's larger): that frame stays.
        let truth = TruthChain {
            chain: ChainErrors {
                base: Vector3::zeros(),
                nonorthogonality: 0.0,
                mounting: Vector3::new(0.5, 0.3, -0.4) * DEG,
            },
            encoder: EncoderOffsets::default(),
        };
        let s = Scenario {
            frames: 400,
            outliers: 0.15,
            outlier_angle: (0.5 * DEG, 6.0 * DEG),
            no_solution: 0.1,
            ..Scenario::issue(truth)
        };
        let (all, gross) = simulate(&s, 31);
        let solved: Vec<usize> = (0..all.len())
            .filter(|&i| all[i].camera.is_some())
            .collect();
        let p = PaperParams::default();
        let listed = paper_estimate(&s.mounts, &all, &p).unwrap().per_frame;
        let inside_gross = *gross
            .iter()
            .find(|&&i| {
                listed
                    .iter()
                    .find(|f| f.index == i)
                    .is_some_and(|f| f.d_alpha.abs().max(f.d_beta.abs()) < 2.0 * DEG)
            })
            .unwrap();
        let good: Vec<usize> = solved
            .iter()
            .copied()
            .filter(|i| !gross.contains(i))
            .take(2)
            .collect();
        let mut sets: Vec<Vec<Observation>> = [10, 60, solved.len()]
            .iter()
            .map(|&k| all[..=solved[k - 1]].to_vec())
            .collect();
        sets.push(vec![all[good[0]], all[good[1]]]);
        sets.push(vec![all[good[0]], all[good[1]], all[inside_gross]]);
        let three = sets.len() - 1;
        let mut cases: Vec<(&[Observation], PaperParams)> =
            sets.iter().map(|set| (set.as_slice(), p)).collect();
        // A threshold equal to a kept frame's larger value, d_alpha's for one frame and
        // d_beta's for another: "above" it is strict, the frame stays.
        let kept_frames = || listed.iter().filter(|f| f.verdict == PaperVerdict::Kept);
        let largest = |value: fn(&PaperFrame) -> f64, other: fn(&PaperFrame) -> f64| {
            kept_frames()
                .filter(|f| value(f).abs() >= other(f).abs())
                .max_by(|f, g| value(f).abs().total_cmp(&value(g).abs()))
                .map(|f| (f.index, value(f).abs()))
                .unwrap()
        };
        let on_threshold = [
            largest(|f| f.d_alpha, |f| f.d_beta),
            largest(|f| f.d_beta, |f| f.d_alpha),
        ];
        for (_, value) in on_threshold {
            let p = PaperParams {
                first_filter: value,
                ..p
            };
            cases.push((&sets[2], p));
        }
        let mut seen = [0usize; 5]; // alpha only beyond, beta only beyond, second, kept, 3-set drop
        for (set_index, &(set, p)) in cases.iter().enumerate() {
            let est = paper_estimate(&s.mounts, set, &p).unwrap();
            if set_index > three {
                let index = on_threshold[set_index - three - 1].0;
                let f = est.per_frame.iter().find(|f| f.index == index);
                assert_ne!(f.unwrap().verdict, PaperVerdict::FirstFilter);
            }
            let with_camera: Vec<usize> = (0..set.len())
                .filter(|&i| set[i].camera.is_some())
                .collect();
            assert_eq!(
                est.per_frame.iter().map(|f| f.index).collect::<Vec<_>>(),
                with_camera
            );
            for f in &est.per_frame {
                assert_eq!(f.frame_id, set[f.index].frame_id);
            }
            let (verdicts, numbers) = brute_force(&est.per_frame, &p);
            assert_eq!(
                est.per_frame.iter().map(|f| f.verdict).collect::<Vec<_>>(),
                verdicts,
                "set {set_index}"
            );
            let count = |v| verdicts.iter().filter(|&&w| w == v).count();
            assert_eq!(
                (
                    est.frames_total,
                    est.frames_without_camera,
                    est.dropped_first,
                    est.dropped_second,
                    est.kept
                ),
                (
                    set.len(),
                    set.len() - with_camera.len(),
                    count(PaperVerdict::FirstFilter),
                    count(PaperVerdict::SecondFilter),
                    count(PaperVerdict::Kept)
                ),
                "set {set_index}"
            );
            let got = [
                est.misalignment.d_alpha,
                est.misalignment.d_beta,
                est.sigma_alpha,
                est.sigma_beta,
                est.standard_error_alpha,
                est.standard_error_beta,
            ];
            for (g, w) in got.iter().zip(&numbers) {
                assert!(
                    (g - w).abs() <= 1e-12 * w.abs(),
                    "set {set_index}: {got:?} {numbers:?}"
                );
            }
            for f in &est.per_frame {
                let beyond = |x: f64| x.abs() > p.first_filter;
                seen[0] += usize::from(beyond(f.d_alpha) && !beyond(f.d_beta));
                seen[1] += usize::from(beyond(f.d_beta) && !beyond(f.d_alpha));
                seen[2] += usize::from(f.verdict == PaperVerdict::SecondFilter);
                seen[3] += usize::from(f.verdict == PaperVerdict::Kept);
            }
            if set_index == three {
                seen[4] = est.dropped_second;
            }
            // The count-only pass: the same frames handed over, the same estimate.
            let mut input = PaperInput::new(&s.mounts, &Storage::memory());
            input.extend_from_slice(set).unwrap();
            assert_eq!(input.len(), set.len());
            let mut handed = Vec::new();
            let counted = input.estimate_each(&p, &mut |f| handed.push(f)).unwrap();
            assert_eq!(handed, est.per_frame);
            assert_eq!(
                counted,
                PaperEstimate {
                    per_frame: Vec::new(),
                    ..est
                }
            );
        }
        assert!(
            seen[0] > 0 && seen[1] > 0 && seen[2] > 0 && seen[3] > 300,
            "{seen:?}"
        );
        assert_eq!(
            seen[4], 1,
            "the 3-frame set's gross error is dropped by the second filter"
        );
    }

    #[test]
    fn the_leave_one_out_test_is_the_brute_force_one() {
        // Oracle: the test done by brute force, each sample's mean and standard deviation
        // (n - 2 in the denominator) recomputed without it, against the update formulas: the
        // two numbers, then the verdict.
        // Samples of 5 to 60 values, a few of them far out, k from 2 to 4 and a floor that
        // decides some cases: the same verdict for every value (none within 1e-9 of its
        // threshold, so rounding cannot split them).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let (mut outliers, mut kept, mut compared) = (0usize, 0usize, 0usize);
        for _ in 0..400 {
            let n = rng.random_range(5..60);
            let xs: Vec<f64> = (0..n)
                .map(|i| {
                    let x: f64 = rng.random_range(-1.0..1.0);
                    if i % 9 == 4 { 20.0 * x } else { x }
                })
                .collect();
            let mean = xs.iter().sum::<f64>() / n as f64;
            let q = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
            let test = LeaveOneOut {
                mean,
                q,
                n: n as f64,
                k: rng.random_range(2.0..4.0),
                floor: rng.random_range(0.0..1.5),
            };
            for (i, &x) in xs.iter().enumerate() {
                let rest: Vec<f64> = xs
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .map(|(_, &v)| v)
                    .collect();
                let m = rest.iter().sum::<f64>() / rest.len() as f64;
                let sd = (rest.iter().map(|v| (v - m).powi(2)).sum::<f64>()
                    / (rest.len() - 1) as f64)
                    .sqrt();
                // The numbers themselves: the mean to 1e-13 of the spread of values, the
                // deviation to 1e-9 relative (Q - c^2 n / (n - 1) cancels for a far value).
                let (m_fast, sd_fast) = test.without(x);
                assert!((m_fast - m).abs() < 1e-13 && (sd_fast / sd - 1.0).abs() < 1e-9);
                let threshold = (test.k * sd).max(test.floor);
                if ((x - m).abs() - threshold).abs() < 1e-9 {
                    continue;
                }
                compared += 1;
                let want = (x - m).abs() > threshold;
                assert_eq!(test.outlier(x), want, "x {x} of {xs:?}, {test:?}");
                if want { outliers += 1 } else { kept += 1 }
            }
        }
        assert!(
            outliers > 500 && kept > 2000 && compared > 9000,
            "{outliers} {kept} {compared}"
        );
    }
}
