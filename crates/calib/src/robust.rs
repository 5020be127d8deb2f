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

/// The robust scale `max(1, median(d) / MEDIAN_CHI3)` of distances whose median is `median`.
pub(crate) fn scale_of_median(median: f64) -> f64 {
    (median / MEDIAN_CHI3).max(1.0)
}

/// [`scale_of_median`] of distances whose squares have the median `median_sq`: the median
/// commutes with the square root.
pub(crate) fn scale_of_squared_median(median_sq: f64) -> f64 {
    (median_sq.sqrt() / MEDIAN_CHI3).max(1.0)
}

/// The sign bit: `key as u64 ^ SIGN` orders as the signed key does.
const SIGN: u64 = 1 << 63;

/// Where one pass of [`median_by_passes`] puts the keys it is given: the keys whose leading
/// `bits` bits (in unsigned order) are `prefix` are either collected or counted by their next
/// 16-bit digit; the others are skipped.
#[derive(Debug)]
pub(crate) struct KeySink<'a> {
    prefix: u64,
    bits: u32,
    mode: SinkMode<'a>,
}

#[derive(Debug)]
enum SinkMode<'a> {
    Collect(&'a mut Vec<i64>),
    Count(&'a mut [u64]),
}

impl KeySink<'_> {
    /// Takes several keys; the same as [`KeySink::add`] on each, faster when every key is
    /// collected (a single pass within the limit).
    #[inline]
    pub(crate) fn extend(&mut self, keys: impl Iterator<Item = i64>) {
        match &mut self.mode {
            SinkMode::Collect(collected) if self.bits == 0 => collected.extend(keys),
            _ => keys.for_each(|k| self.add(k)),
        }
    }

    /// Takes one key ([`total_order_key`] of a value).
    #[inline]
    pub(crate) fn add(&mut self, key: i64) {
        let u = key as u64 ^ SIGN;
        if self.bits != 0 && u >> (64 - self.bits) != self.prefix {
            return;
        }
        match &mut self.mode {
            SinkMode::Collect(keys) => keys.push(key),
            SinkMode::Count(histogram) => {
                let digit = ((u >> (48 - self.bits)) & 0xFFFF) as usize;
                if let Some(c) = histogram.get_mut(digit) {
                    *c += 1;
                }
            }
        }
    }
}

/// The median (the upper middle element in `f64::total_cmp` order, `v[n / 2]` of the sorted
/// values) of the `n` values that each call of `pass` hands to its argument, exact, with
/// memory for at most `limit` values: one pass when `n <= limit`, else at most five (counts
/// of 16-bit digits, then the bin of the median). NaN when `n` is 0 (or when the passes do
/// not give the same values).
pub fn median_in_passes(n: usize, limit: usize, mut pass: impl FnMut(&mut dyn FnMut(f64))) -> f64 {
    let mut scratch = Vec::new();
    median_by_passes(n, limit.max(1), &mut scratch, |sink| {
        pass(&mut |x| sink.add(total_order_key(x)));
        Ok(())
    })
    .unwrap_or(f64::NAN)
}

/// [`median_by_passes`] of the values in `store`.
pub(crate) fn median_of_store(
    store: &mut crate::store::Store<f64>,
    limit: usize,
    scratch: &mut Vec<i64>,
) -> Result<f64, crate::CalibError> {
    median_by_passes(store.len(), limit, scratch, |sink| {
        store.for_each_chunk(|chunk| {
            sink.extend(chunk.iter().map(|&x| total_order_key(x)));
            Ok(())
        })
    })
}

/// The median (upper middle element, as [`median_of`]) of `n` values, whose keys each call of
/// `pass` gives to its sink in one pass over the data, in bounded memory. When `n` is at most
/// `limit` one pass collects the keys and selects (what [`median_of`] does on a slice).
/// Otherwise passes count the keys by successive 16-bit digits (a 65,536-bin histogram, the
/// most significant digit first) until the bin holding the median holds at most `limit` keys,
/// and a last pass collects that bin: exact, in at most five passes, with memory for `limit`
/// keys. `scratch` is overwritten. NaN when `n` is 0; an error of `pass` is returned as is.
pub(crate) fn median_by_passes(
    n: usize,
    limit: usize,
    scratch: &mut Vec<i64>,
    mut pass: impl FnMut(&mut KeySink<'_>) -> Result<(), crate::CalibError>,
) -> Result<f64, crate::CalibError> {
    if n == 0 {
        return Ok(f64::NAN);
    }
    let (mut prefix, mut bits, mut rank, mut count) = (0u64, 0u32, n / 2, n);
    let mut histogram = Vec::new();
    while count > limit && bits < 64 {
        histogram.clear();
        histogram.resize(1 << 16, 0u64);
        pass(&mut KeySink {
            prefix,
            bits,
            mode: SinkMode::Count(&mut histogram),
        })?;
        let mut below = 0u64;
        let mut found = None;
        for (digit, &c) in histogram.iter().enumerate() {
            if below + c > rank as u64 {
                found = Some((digit as u64, c));
                break;
            }
            below += c;
        }
        // The passes disagree with `n` only if the data changed between them.
        let Some((digit, c)) = found else {
            return Ok(f64::NAN);
        };
        prefix = (prefix << 16) | digit;
        bits += 16;
        rank -= below as usize;
        count = c as usize;
    }
    if bits == 64 {
        // Every remaining key equals the prefix.
        return Ok(from_total_order_key((prefix ^ SIGN) as i64));
    }
    scratch.clear();
    pass(&mut KeySink {
        prefix,
        bits,
        mode: SinkMode::Collect(scratch),
    })?;
    match scratch.get(rank) {
        Some(_) => Ok(from_total_order_key(*scratch.select_nth_unstable(rank).1)),
        None => Ok(f64::NAN),
    }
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
#[cfg(test)]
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
    fn thresholds_are_checked_finite_positive_and_ordered() {
        // The documented rule, 0 < huber_k <= reject, both finite: each side of each bound.
        let check = |huber_k, reject| RobustParams { huber_k, reject }.check().is_ok();
        assert!(check(3.37, 6.0) && check(2.0, 2.0) && check(1e-300, 1e-300));
        for (huber_k, reject) in [
            (0.0, 6.0),
            (-1.0, 6.0),
            (3.0, 2.9),
            (f64::NAN, 6.0),
            (3.0, f64::NAN),
            (3.0, f64::INFINITY),
            (f64::INFINITY, f64::INFINITY),
        ] {
            assert!(!check(huber_k, reject), "{huber_k} {reject}");
        }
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
            for d in [
                0.0,
                1.0,
                2.0 * s,
                3.0 * s,
                3.37 * s,
                3.4 * s,
                5.0 * s,
                6.0 * s,
                6.1 * s,
                40.0,
            ] {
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
    fn the_median_by_passes_equals_the_median_of_the_slice_whatever_the_limit() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        // Values clustered in one binade (the first digit puts most in one bin), ties, both
        // signs, zeros of both signs and infinities: every digit level is exercised.
        let mut values: Vec<f64> = (0..20_001)
            .map(|i| match i % 9 {
                0 => 1.0,
                1 => -0.0,
                2 => 0.0,
                3 => -rng.random::<f64>() * 1e-3,
                4 => f64::INFINITY,
                _ => 1.0 + rng.random::<f64>() * 1e-9,
            })
            .collect();
        for n in [1, 2, 3, 1000, 20_001] {
            let v = &values[..n];
            let mut keys: Vec<i64> = v.iter().map(|&x| total_order_key(x)).collect();
            let expected = median_of(&mut keys);
            for limit in [0, 1, 7, 100, usize::MAX] {
                let mut scratch = Vec::new();
                let mut passes = 0;
                let got = median_by_passes(n, limit, &mut scratch, |sink| {
                    passes += 1;
                    v.iter().for_each(|&x| sink.add(total_order_key(x)));
                    Ok(())
                })
                .unwrap();
                // Exact: the same element, bit for bit.
                assert_eq!(got.to_bits(), expected.to_bits(), "n {n}, limit {limit}");
                assert!(passes <= 5, "n {n}, limit {limit}: {passes} passes");
                // Within the limit, one pass collects them all.
                if n <= limit {
                    assert_eq!(passes, 1, "n {n}, limit {limit}");
                }
                // The public form, on the same values.
                let public = median_in_passes(n, limit, |each| v.iter().for_each(|&x| each(x)));
                assert_eq!(public.to_bits(), expected.to_bits(), "n {n}, limit {limit}");
                assert!(
                    scratch.len() <= limit.max(1) || limit >= n,
                    "n {n}, limit {limit}"
                );
            }
        }
        // All equal: four histogram passes pin every bit, no collection.
        values.iter_mut().for_each(|x| *x = 2.5);
        let got = median_by_passes(values.len(), 10, &mut Vec::new(), |sink| {
            values.iter().for_each(|&x| sink.add(total_order_key(x)));
            Ok(())
        })
        .unwrap();
        assert_eq!(got, 2.5);
        assert!(
            median_by_passes(0, 10, &mut Vec::new(), |_| Ok(()))
                .unwrap()
                .is_nan()
        );
        assert!(median_in_passes(0, 10, |_| ()).is_nan());
    }

    #[test]
    fn median_chi3_is_the_median_of_the_chi_distribution_with_3_degrees_of_freedom() {
        // The chi-3 density sqrt(2 / pi) r^2 exp(-r^2 / 2) integrated by Simpson's rule
        // (2,000 panels: error ~1e-13) is 1/2 at the median; bisection to 1e-12, then the
        // constant's 7 digits (5e-7).
        let cdf = |m: f64| {
            let density =
                |r: f64| (2.0 / std::f64::consts::PI).sqrt() * r * r * (-r * r / 2.0).exp();
            let panels = 2000;
            let h = m / f64::from(panels);
            let inner: f64 = (1..panels)
                .map(|i| {
                    let weight = if i % 2 == 1 { 4.0 } else { 2.0 };
                    weight * density(f64::from(i) * h)
                })
                .sum();
            (density(0.0) + inner + density(m)) * h / 3.0
        };
        let (mut lo, mut hi) = (0.0, 5.0);
        while hi - lo > 1e-12 {
            let mid = 0.5 * (lo + hi);
            if cdf(mid) < 0.5 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        assert!((MEDIAN_CHI3 - lo).abs() < 5e-7, "{MEDIAN_CHI3} vs {lo}");
    }

    #[test]
    fn scale_is_one_for_chi3_distances_and_grows_with_spread() {
        let scale = |d: &[f64]| {
            let mut keys: Vec<i64> = d.iter().map(|&x| total_order_key(x)).collect();
            scale_of_median(median_of(&mut keys))
        };
        // Distances whose median is the chi-3 median: scale exactly 1.
        let d = [0.5, 1.0, MEDIAN_CHI3, 2.0, 9.0];
        assert_eq!(scale(&d), 1.0);
        // Ten times the spread: scale 10 (to rounding).
        let d10: Vec<f64> = d.iter().map(|x| 10.0 * x).collect();
        assert!((scale(&d10) - 10.0).abs() < 1e-12);
        // The squared form agrees.
        let sq: Vec<f64> = d10.iter().map(|x| x * x).collect();
        let mut keys: Vec<i64> = sq.iter().map(|&x| total_order_key(x)).collect();
        assert!((scale_of_squared_median(median_of(&mut keys)) - 10.0).abs() < 1e-12);
    }
}
