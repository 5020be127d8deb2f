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
pub(crate) fn robust_scale(distances: &[f64], scratch: &mut Vec<i64>) -> f64 {
    if distances.is_empty() {
        return 1.0;
    }
    scratch.clear();
    scratch.extend(distances.iter().map(|&d| total_order_key(d)));
    scale_of_keys(scratch)
}

/// [`robust_scale`] of the distances whose [`total_order_key`]s are `keys` (reordered; not
/// empty).
pub(crate) fn scale_of_keys(keys: &mut [i64]) -> f64 {
    (median_of(keys) / MEDIAN_CHI3).max(1.0)
}

/// [`robust_scale`] of the distances whose squares have the [`total_order_key`]s `keys`
/// (reordered; not empty): the median commutes with the square root.
pub(crate) fn scale_of_squared_keys(keys: &mut [i64]) -> f64 {
    (median_of(keys).sqrt() / MEDIAN_CHI3).max(1.0)
}

/// [`RobustParams::weight`] for one scale, on squared distances: a square root only beyond
/// the Huber threshold.
pub(crate) struct SquaredWeigher {
    huber_sq: f64,
    reject_sq: f64,
    huber_times_scale: f64,
}

impl SquaredWeigher {
    /// The weight of a frame whose squared distance is `q`; equal to
    /// `RobustParams::weight(q.sqrt(), s)`.
    pub(crate) fn weight(&self, q: f64) -> f64 {
        if q <= self.huber_sq {
            1.0
        } else if q <= self.reject_sq {
            self.huber_times_scale / q.sqrt()
        } else {
            0.0
        }
    }
}

/// An integer key that orders floats as `f64::total_cmp` does: `b ^ ((b >> 63) >>> 1)` of the
/// bits `b` (negative floats have their magnitude bits flipped). Selecting on plain `i64`
/// costs about half as much as selecting through a comparison closure, and the medians are a
/// tenth of the two-angle estimator's work.
pub(crate) fn total_order_key(x: f64) -> i64 {
    let bits = x.to_bits() as i64;
    bits ^ ((((bits >> 63) as u64) >> 1) as i64)
}

/// The inverse of [`total_order_key`] (the map is its own inverse on the bits).
fn from_total_order_key(key: i64) -> f64 {
    f64::from_bits((key ^ ((((key >> 63) as u64) >> 1) as i64)) as u64)
}

/// The median (upper middle element) of the floats whose keys are in `keys` (reordered).
/// `keys` must not be empty.
pub(crate) fn median_of(keys: &mut [i64]) -> f64 {
    let mid = keys.len() / 2;
    match keys.get(mid) {
        Some(_) => from_total_order_key(*keys.select_nth_unstable(mid).1),
        None => f64::NAN,
    }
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

    /// The weights under scale `s`, for squared distances.
    pub(crate) fn squared_weigher(&self, s: f64) -> SquaredWeigher {
        let (k, r) = (self.huber_k * s, self.reject * s);
        SquaredWeigher {
            huber_sq: k * k,
            reject_sq: r * r,
            huber_times_scale: k,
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
    fn total_order_keys_sort_like_total_cmp_and_invert() {
        let mut values = vec![
            -f64::INFINITY,
            -1e300,
            -2.5,
            -f64::MIN_POSITIVE,
            -0.0,
            0.0,
            5e-324,
            1.0,
            1.5,
            f64::INFINITY,
        ];
        let keys: Vec<i64> = values.iter().map(|&x| total_order_key(x)).collect();
        // Exact: the keys are strictly increasing exactly as the values are in total order.
        assert!(keys.windows(2).all(|w| w[0] < w[1]));
        for (&k, &x) in keys.iter().zip(&values) {
            assert_eq!(from_total_order_key(k).to_bits(), x.to_bits());
        }
        values.reverse();
        let mut keys: Vec<i64> = values.iter().map(|&x| total_order_key(x)).collect();
        // Ten values: the upper middle element is the sixth smallest, 0.0.
        assert_eq!(median_of(&mut keys).to_bits(), 0.0_f64.to_bits());
        assert!(median_of(&mut []).is_nan());
    }

    #[test]
    fn squared_weights_equal_the_weights_of_the_distances() {
        let p = RobustParams::default();
        for s in [1.0, 2.5] {
            let weigh = p.squared_weigher(s);
            for d in [0.0, 1.0, 3.37 * s, 3.4 * s, 5.0 * s, 6.0 * s, 6.1 * s, 40.0] {
                // Same regimes; within the Huber band the two differ by the rounding of
                // sqrt(d^2) and of k s: a few ulps.
                let (a, b) = (weigh.weight(d * d), p.weight(d, s));
                assert!(
                    (a - b).abs() <= 4.0 * f64::EPSILON,
                    "d {d}, s {s}: {a} vs {b}"
                );
            }
        }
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
