//! Robust weights shared by the two-angle estimator and the full model.
//!
//! Each frame's misfit is its Mahalanobis distance `d = sqrt(r^T C^-1 r)` under its own
//! combined covariance `C`. The distances are first divided by a robust scale
//! `s = max(1, median(d) / median_chi3)`, where `median_chi3 = 1.5382` is the median of the
//! chi distribution with 3 degrees of freedom: `s` is 1 when the covariances describe the
//! spread, and grows when they are too optimistic (or, at the start of an iteration, when the
//! model is still far off). Then, with `u = d / s`:
//!
//! - `u <= huber_k`: weight 1;
//! - `huber_k < u <= reject`: Huber weight `huber_k / u` (down-weighted);
//! - `u > reject`: weight 0 (rejected: a gross error such as a wrong identification).
//!
//! The hard rejection matters: a Huber weight alone bounds an outlier's pull but does not
//! remove it, and 5 % of frames each pulling with `huber_k` sigma shifts the estimate by a
//! large fraction of its own standard error.

use serde::{Deserialize, Serialize};

/// Median of the chi distribution with 3 degrees of freedom (sqrt of the chi-squared median
/// 2.365974).
pub(crate) const MEDIAN_CHI3: f64 = 1.538_172;

/// Tuning of the robust weights. The defaults suit Gaussian errors with correct covariances.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobustParams {
    /// Huber threshold on the scaled Mahalanobis distance. Default 3.37, the 99 % point of
    /// the chi distribution with 3 degrees of freedom: only 1 % of good frames lose weight.
    pub huber_k: f64,
    /// Rejection threshold on the scaled Mahalanobis distance. Default 6: a good frame
    /// exceeds it with probability 3e-7.
    pub reject: f64,
}

impl Default for RobustParams {
    fn default() -> Self {
        Self {
            huber_k: 3.37,
            reject: 6.0,
        }
    }
}

/// Why a frame counted for less than a full weight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum DownWeightReason {
    /// Beyond the Huber threshold: weight `huber_k / u`.
    Huber {
        /// The scaled Mahalanobis distance `u`.
        scaled_distance: f64,
        /// The weight given.
        weight: f64,
    },
    /// Beyond the rejection threshold: weight 0.
    Rejected {
        /// The scaled Mahalanobis distance `u`.
        scaled_distance: f64,
        /// The threshold it exceeded.
        threshold: f64,
    },
}

/// A frame that counted for less than a full weight in the final solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DownWeighted {
    /// Position in the input slice.
    pub index: usize,
    /// The frame's identifier.
    pub frame_id: u64,
    /// Why.
    pub reason: DownWeightReason,
}

/// `max(1, median(d) / MEDIAN_CHI3)`; `scratch` is overwritten.
pub(crate) fn robust_scale(distances: &[f64], scratch: &mut Vec<f64>) -> f64 {
    if distances.is_empty() {
        return 1.0;
    }
    scratch.clear();
    scratch.extend_from_slice(distances);
    let mid = scratch.len() / 2;
    let (_, median, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
    (*median / MEDIAN_CHI3).max(1.0)
}

impl RobustParams {
    /// The weight for a Mahalanobis distance `d` under scale `s`.
    pub(crate) fn weight(&self, d: f64, s: f64) -> f64 {
        let u = d / s;
        if u <= self.huber_k {
            1.0
        } else if u <= self.reject {
            self.huber_k / u
        } else {
            0.0
        }
    }

    /// The reason a frame of distance `d` under scale `s` got weight `w < 1`, if it did.
    /// (The weight is passed in: once the weights are frozen it is not recomputed.)
    pub(crate) fn reason_for_weight(&self, d: f64, s: f64, w: f64) -> Option<DownWeightReason> {
        let u = d / s;
        if w >= 1.0 {
            None
        } else if w > 0.0 {
            Some(DownWeightReason::Huber {
                scaled_distance: u,
                weight: w,
            })
        } else {
            Some(DownWeightReason::Rejected {
                scaled_distance: u,
                threshold: self.reject,
            })
        }
    }

    /// Checks the thresholds are finite and ordered.
    pub(crate) fn check(&self) -> Result<(), crate::CalibError> {
        if !(self.huber_k.is_finite() && self.reject.is_finite()) {
            return Err(crate::CalibError::NotFinite {
                what: "robust thresholds",
            });
        }
        if !(self.huber_k > 0.0 && self.reject >= self.huber_k) {
            return Err(crate::CalibError::NotFinite {
                what: "robust thresholds (need 0 < huber_k <= reject)",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_follow_the_three_regimes() {
        let p = RobustParams::default();
        // Exact arithmetic on the thresholds.
        assert_eq!(p.weight(3.0, 1.0), 1.0);
        assert!((p.weight(5.0, 1.0) - 3.37 / 5.0).abs() < 1e-15);
        assert_eq!(p.weight(7.0, 1.0), 0.0);
        // A scale of 2 halves the distances: 7 becomes 3.5, a Huber weight.
        assert!((p.weight(7.0, 2.0) - 3.37 / 3.5).abs() < 1e-15);
    }

    #[test]
    fn scale_is_one_for_chi3_distances_and_grows_with_spread() {
        let mut scratch = Vec::new();
        // Distances whose median is the chi-3 median: scale exactly 1.
        let d = [0.5, 1.0, MEDIAN_CHI3, 2.0, 9.0];
        assert_eq!(robust_scale(&d, &mut scratch), 1.0);
        // Ten times the spread: scale 10 (to rounding).
        let d10: Vec<f64> = d.iter().map(|x| 10.0 * x).collect();
        assert!((robust_scale(&d10, &mut scratch) - 10.0).abs() < 1e-12);
    }
}
