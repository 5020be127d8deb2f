//! The calibrated gimbal range: the encoder angles the calibration's used frames covered, and
//! how far a pose lies beyond them.
//!
//! Each axis is an arc of the circle, `(from, to)` degrees with `from <= to`, the angles read
//! going up from `from` to `to`: the smallest arc that holds every used frame's reading (the
//! circle less its largest empty gap). When the readings do not cross the seam of their own
//! representation (`-180/180` for readings in `(-180, 180]`) this is the plain minimum and
//! maximum of the readings as given; an axis that turned through the seam, say from 170 to
//! -170 degrees through 180, has `(170, 190)`: `to` is then past 180 (a plain minimum and
//! maximum, `(-170, 170)`, would hold every angle but the 20 degrees actually covered). A pose
//! is compared on the circle: -175 degrees is inside `(170, 190)`. An arc of 360 degrees or
//! more holds every angle.

use serde::{Deserialize, Serialize};

/// A pose within this many degrees beyond the calibrated range on both axes still counts as
/// inside: the used frames sample a range the gimbal swept continuously, and the chain's
/// extrapolation error grows with the distance from the last frame (0.5 degree is a few
/// frames' spacing of a slow scan and well under any encoder term's period).
pub const RANGE_MARGIN_DEG: f64 = 0.5;

/// Distances below this are written as 0: the rounding of the degree-radian conversions that
/// the frames' angles go through (about 1e-14 degree).
const ROUNDING_DEG: f64 = 1e-9;

/// The encoder angles of the frames used in the fit (weight > 0), per axis, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GimbalRange {
    /// The outer angle's arc `(from, to)`, degrees, `from <= to` (see the module's doc).
    pub outer_deg: (f64, f64),
    /// The inner angle's arc `(from, to)`, degrees, `from <= to`.
    pub inner_deg: (f64, f64),
}

impl GimbalRange {
    /// The range of `(outer_deg, inner_deg)` readings; `None` when there are none or one is
    /// not finite.
    pub fn from_angles(angles: impl IntoIterator<Item = (f64, f64)>) -> Option<Self> {
        let (outer, inner): (Vec<f64>, Vec<f64>) = angles.into_iter().unzip();
        Some(Self {
            outer_deg: arc(&outer)?,
            inner_deg: arc(&inner)?,
        })
    }

    /// How far a pose lies beyond the range, degrees: the larger of the two axes' distances
    /// on the circle from their arcs (0 within both).
    pub fn outside_deg(&self, outer_deg: f64, inner_deg: f64) -> f64 {
        let d = beyond(self.outer_deg, outer_deg).max(beyond(self.inner_deg, inner_deg));
        if d < ROUNDING_DEG { 0.0 } else { d }
    }

    /// Whether a distance from [`GimbalRange::outside_deg`] counts as outside: more than
    /// [`RANGE_MARGIN_DEG`].
    pub fn is_outside(distance_deg: f64) -> bool {
        distance_deg > RANGE_MARGIN_DEG
    }

    /// The problem with a range read from a file: each end finite, `from <= to`.
    pub fn check(&self) -> Result<(), String> {
        for (axis, (from, to)) in [("outer_deg", self.outer_deg), ("inner_deg", self.inner_deg)] {
            if !(from.is_finite() && to.is_finite() && from <= to) {
                return Err(format!(
                    "{axis}: expected finite (from, to) degrees with from <= to, found \
                     ({from}, {to})"
                ));
            }
        }
        Ok(())
    }
}

/// [`GimbalRange::from_angles`] of readings given one at a time, in memory that does not grow
/// with them: the readings are held up to [`ArcBuilder::HELD`] per axis (the range is then
/// exactly `from_angles`'), beyond in 65,536 bins of the circle (each bin's extremes). The
/// widest gap between readings is then found between bins, which is exact whenever it is
/// wider than a bin (0.0055 deg); readings that leave no such gap give the plain minimum and
/// maximum.
#[derive(Debug, Default)]
pub struct RangeBuilder {
    outer: ArcBuilder,
    inner: ArcBuilder,
}

impl RangeBuilder {
    /// Adds a reading `(outer_deg, inner_deg)`.
    pub fn push(&mut self, outer_deg: f64, inner_deg: f64) {
        self.outer.push(outer_deg);
        self.inner.push(inner_deg);
    }

    /// The range of the readings given (see [`GimbalRange::from_angles`]).
    pub fn finish(self) -> Option<GimbalRange> {
        Some(GimbalRange {
            outer_deg: self.outer.finish()?,
            inner_deg: self.inner.finish()?,
        })
    }
}

/// One axis of a [`RangeBuilder`].
#[derive(Debug, Default)]
struct ArcBuilder {
    held: Vec<f64>,
    /// Beyond [`ArcBuilder::HELD`] readings: per bin of the circle, the least reading on the
    /// circle (with the reading as given) and the greatest.
    bins: Option<Vec<Bin>>,
    lo: f64,
    hi: f64,
    count: usize,
    finite: bool,
}

#[derive(Debug, Clone, Copy)]
struct Bin {
    least: f64,
    least_given: f64,
    greatest: f64,
}

const BINS: usize = 1 << 16;

impl ArcBuilder {
    /// Readings held before the bins take over.
    const HELD: usize = 1 << 20;

    fn push(&mut self, v: f64) {
        if self.count == 0 {
            (self.lo, self.hi, self.finite) = (f64::INFINITY, f64::NEG_INFINITY, true);
        }
        self.count += 1;
        self.finite &= v.is_finite();
        self.lo = self.lo.min(v);
        self.hi = self.hi.max(v);
        if self.bins.is_none() {
            if self.held.len() < Self::HELD {
                self.held.push(v);
                return;
            }
            let mut bins = vec![
                Bin {
                    least: f64::INFINITY,
                    least_given: 0.0,
                    greatest: f64::NEG_INFINITY,
                };
                BINS
            ];
            for &h in &self.held {
                Self::bin(&mut bins, h);
            }
            self.held = Vec::new();
            self.bins = Some(bins);
        }
        if let Some(bins) = &mut self.bins {
            Self::bin(bins, v);
        }
    }

    fn bin(bins: &mut [Bin], v: f64) {
        if !v.is_finite() {
            return;
        }
        let c = v.rem_euclid(360.0);
        let k = ((c / 360.0 * BINS as f64) as usize).min(BINS - 1);
        let b = &mut bins[k];
        // The first of equal readings on the circle, as the sort in `arc` keeps it.
        if c < b.least {
            b.least = c;
            b.least_given = v;
        }
        b.greatest = b.greatest.max(c);
    }

    fn finish(self) -> Option<(f64, f64)> {
        let Some(bins) = self.bins else {
            return arc(&self.held);
        };
        if !self.finite {
            return None;
        }
        let (lo, hi) = (self.lo, self.hi);
        if hi - lo >= 360.0 {
            return Some((lo, hi));
        }
        let occupied: Vec<&Bin> = bins.iter().filter(|b| b.least.is_finite()).collect();
        let last = occupied.last()?.greatest;
        let (mut gap, mut after) = (f64::NEG_INFINITY, 0);
        for (k, b) in occupied.iter().enumerate() {
            let before = if k == 0 {
                last - 360.0
            } else {
                occupied[k - 1].greatest
            };
            if b.least - before > gap {
                (gap, after) = (b.least - before, k);
            }
        }
        if gap <= 360.0 - (hi - lo) + 1e-9 || gap < 360.0 / BINS as f64 {
            return Some((lo, hi));
        }
        let from = occupied[after].least_given;
        Some((from, from + (360.0 - gap)))
    }
}

/// The smallest arc holding every angle, `(from, to)` with `from` a reading as given; the
/// plain minimum and maximum unless another gap is wider than the one across their seam.
fn arc(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() || !values.iter().all(|v| v.is_finite()) {
        return None;
    }
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi - lo >= 360.0 {
        return Some((lo, hi));
    }
    let mut on_circle: Vec<(f64, f64)> = values.iter().map(|&v| (v.rem_euclid(360.0), v)).collect();
    on_circle.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = on_circle.len();
    // The gap before each angle on the circle, and the widest.
    let (gap, after) = (0..n)
        .map(|k| {
            let before = if k == 0 {
                on_circle[n - 1].0 - 360.0
            } else {
                on_circle[k - 1].0
            };
            (on_circle[k].0 - before, k)
        })
        .fold(
            (f64::NEG_INFINITY, 0),
            |best, g| if g.0 > best.0 { g } else { best },
        );
    // The plain range's own gap is 360 - (hi - lo); only a clearly wider one moves the arc
    // (the slack keeps rounding of `rem_euclid` from moving it onto an equal gap).
    if gap <= 360.0 - (hi - lo) + 1e-9 {
        return Some((lo, hi));
    }
    let from = on_circle[after].1;
    Some((from, from + (360.0 - gap)))
}

/// The distance on the circle of `angle` from the arc `(from, to)`, degrees (0 on it).
fn beyond((from, to): (f64, f64), angle: f64) -> f64 {
    if to - from >= 360.0 {
        return 0.0;
    }
    let a = from + (angle - from).rem_euclid(360.0);
    if a <= to {
        0.0
    } else {
        (a - to).min(from + 360.0 - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_binned_range_of_many_readings_is_the_held_one() {
        // More readings than are held: the bins must find the same arc as `arc` on them all,
        // for a plain range, one across 0 and one across 180 (exact: the arc's ends are
        // readings, and its widest gap is wider than a bin).
        let n = ArcBuilder::HELD + 1000;
        let cases: [fn(usize) -> f64; 3] = [
            |i| -30.0 + 90.0 * ((i * 7919) % 100_003) as f64 / 100_003.0,
            |i| (350.0 + 20.0 * ((i * 7919) % 100_003) as f64 / 100_003.0) % 360.0,
            |i| {
                let v = 170.0 + 20.0 * ((i * 7919) % 100_003) as f64 / 100_003.0;
                if v > 180.0 { v - 360.0 } else { v }
            },
        ];
        for (c, f) in cases.iter().enumerate() {
            let values: Vec<f64> = (0..n).map(f).collect();
            let mut b = ArcBuilder::default();
            values.iter().for_each(|&v| b.push(v));
            assert!(b.bins.is_some(), "case {c}: the bins must have taken over");
            assert_eq!(b.finish(), arc(&values), "case {c}");
        }
    }

    #[test]
    fn the_arc_is_the_plain_range_unless_the_readings_cross_the_seam() {
        // Readings in (-180, 180] that stay away from 180: the minimum and maximum as given.
        assert_eq!(arc(&[-30.0, 10.0, 60.0, -29.5]), Some((-30.0, 60.0)));
        // Readings in [0, 360) across 0: from 350 up through 360 to 10.
        let (from, to) = arc(&[350.0, 355.0, 2.0, 10.0]).unwrap();
        assert_eq!(from, 350.0);
        // 1e-12: the rounding of 370 - (360 - 20).
        assert!((to - 370.0).abs() < 1e-12, "{to}");
        // Readings in (-180, 180] across 180: from 170 through 180 to -170.
        let (from, to) = arc(&[170.0, 178.0, -179.0, -170.0]).unwrap();
        assert_eq!(from, 170.0);
        assert!((to - 190.0).abs() < 1e-12, "{to}");
        // Inside and outside on the circle.
        assert_eq!(beyond((170.0, 190.0), -175.0), 0.0);
        assert!((beyond((170.0, 190.0), -160.0) - 10.0).abs() < 1e-12);
        assert!((beyond((170.0, 190.0), 160.0) - 10.0).abs() < 1e-12);
        assert!((beyond((-90.0, 90.0), -100.0) - 10.0).abs() < 1e-12);
        assert!((beyond((-90.0, 90.0), 260.0) - 10.0).abs() < 1e-12);
        // The far side of the circle: 180 from -90..90 is 90 from either end.
        assert!((beyond((-90.0, 90.0), 180.0) - 90.0).abs() < 1e-12);
        assert_eq!(beyond((0.0, 400.0), 1234.0), 0.0);
        assert_eq!(arc(&[]), None);
        assert_eq!(arc(&[1.0, f64::NAN]), None);
        assert_eq!(arc(&[5.0]), Some((5.0, 5.0)));
    }
}
