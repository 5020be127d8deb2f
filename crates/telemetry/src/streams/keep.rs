//! Which rows of a long stream are held in memory: the ones a run interpolates from.
//!
//! A calibration samples the tracker, encoder and velocity streams only near its camera
//! instants (or a prediction near its query instants), at most `max_time_offset_s` (system
//! file) away from them. [`Keep::near`] names those instants; a reader then holds the rows
//! within the half-width of an instant, and [`CONTEXT_ROWS`] rows on each side of every such
//! interval (the interpolation stencil reaches one sample beyond the bracketing pair, and
//! the bracketing pair of an instant at an interval's edge lies beyond it). Every other row is
//! still read, checked and counted (time order, values, the median interval), but not held.
//! So an instant within the half-width of a kept instant is interpolated from exactly the rows
//! the whole stream would give it (test `streams::tests::kept_rows_interpolate_as_the_whole_stream`).

use std::collections::VecDeque;

/// Rows held on each side of an interval of kept instants.
pub const CONTEXT_ROWS: usize = 2;

/// The rows a stream reader holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Keep {
    /// Every row.
    All,
    /// The rows within `half_width_s` of one of `instants`, and [`CONTEXT_ROWS`] more on each
    /// side of every interval they form.
    Near {
        /// Disjoint intervals `[start, end]`, seconds since the epoch, increasing.
        intervals: Vec<(f64, f64)>,
        /// The half-width, seconds.
        half_width_s: f64,
    },
}

impl Keep {
    /// The rows near `instants` (any order; non-finite ones are ignored), within
    /// `half_width_s` (at least 0).
    pub fn near(instants: impl IntoIterator<Item = f64>, half_width_s: f64) -> Self {
        let w = if half_width_s > 0.0 {
            half_width_s
        } else {
            0.0
        };
        let mut t: Vec<f64> = instants.into_iter().filter(|t| t.is_finite()).collect();
        t.sort_by(f64::total_cmp);
        let mut intervals: Vec<(f64, f64)> = Vec::new();
        for x in t {
            match intervals.last_mut() {
                Some(last) if x - w <= last.1 => last.1 = x + w,
                _ => intervals.push((x - w, x + w)),
            }
        }
        Self::Near {
            intervals,
            half_width_s: w,
        }
    }

    /// The half-width, `None` when every row is kept.
    pub fn half_width_s(&self) -> Option<f64> {
        match self {
            Self::All => None,
            Self::Near { half_width_s, .. } => Some(*half_width_s),
        }
    }

    /// Whether the rows around `t` were kept: `t` lies in an interval (always with `All`).
    pub fn covers(&self, t: f64) -> bool {
        match self {
            Self::All => true,
            Self::Near { intervals, .. } => {
                let i = intervals.partition_point(|iv| iv.1 < t);
                i < intervals.len() && intervals[i].0 <= t
            }
        }
    }
}

/// Where kept rows go.
pub(crate) trait Columns<T> {
    /// Appends a kept row.
    fn push_row(&mut self, t: f64, value: T);
}

/// Decides, row by row in time order, which rows to hold.
pub(crate) struct Thinner<'k, T> {
    intervals: Option<&'k [(f64, f64)]>,
    /// The first interval that had not ended at the previous row.
    next: usize,
    previous: f64,
    /// Rows still to hold after an interval.
    after: usize,
    /// The last rows not held, held back in case an interval starts after them.
    pending: VecDeque<(f64, T)>,
}

impl<'k, T> Thinner<'k, T> {
    pub(crate) fn new(keep: &'k Keep) -> Self {
        Self {
            intervals: match keep {
                Keep::All => None,
                Keep::Near { intervals, .. } => Some(intervals),
            },
            next: 0,
            previous: f64::NEG_INFINITY,
            after: 0,
            pending: VecDeque::with_capacity(CONTEXT_ROWS + 1),
        }
    }

    /// Offers the next row (times strictly increasing).
    pub(crate) fn offer(&mut self, t: f64, value: T, out: &mut impl Columns<T>) {
        let Some(iv) = self.intervals else {
            out.push_row(t, value);
            return;
        };
        let (mut started, mut left) = (false, false);
        while let Some(&(start, end)) = iv.get(self.next) {
            if start > t {
                break;
            }
            // An interval starting since the previous row: the rows before it are context.
            started |= start > self.previous;
            if end < t {
                // It ended since the previous row (the invariant on `next`): this row is the
                // first after it.
                left = true;
                self.next += 1;
                continue;
            }
            break;
        }
        let inside = iv
            .get(self.next)
            .is_some_and(|&(start, end)| start <= t && t <= end);
        self.previous = t;
        if started {
            self.flush(out);
        }
        if inside {
            self.after = CONTEXT_ROWS;
        } else if left {
            self.after = CONTEXT_ROWS - 1;
        } else if self.after > 0 {
            self.after -= 1;
        } else {
            self.pending.push_back((t, value));
            if self.pending.len() > CONTEXT_ROWS {
                self.pending.pop_front();
            }
            return;
        }
        out.push_row(t, value);
    }

    /// After the last row: the rows held back are kept when an interval starts after them
    /// (so an instant beyond the stream's end finds its last rows).
    pub(crate) fn finish(mut self, out: &mut impl Columns<T>) {
        if let Some(iv) = self.intervals
            && iv.get(self.next).is_some_and(|iv| iv.0 > self.previous)
        {
            self.flush(out);
        }
    }

    fn flush(&mut self, out: &mut impl Columns<T>) {
        for (t, v) in self.pending.drain(..) {
            out.push_row(t, v);
        }
    }
}

/// At most `2 * HALF` evenly spaced values of a sequence of unknown length: every value while
/// there are fewer, then every second, fourth, ... (deterministic, bounded).
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct EvenSample {
    values: Vec<f64>,
    stride: u64,
    seen: u64,
}

/// Half the most values an [`EvenSample`] holds.
const HALF: usize = 1 << 16;

impl EvenSample {
    pub(crate) fn add(&mut self, x: f64) {
        let stride = self.stride.max(1);
        if self.seen.is_multiple_of(stride) {
            self.values.push(x);
            if self.values.len() == 2 * HALF {
                let mut k = 0;
                self.values.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride = stride * 2;
            }
        }
        self.seen += 1;
    }

    /// The median of the values held (`None` when empty).
    pub(crate) fn median(&mut self) -> Option<f64> {
        if self.values.is_empty() {
            return None;
        }
        let mid = self.values.len() / 2;
        let (_, m, _) = self.values.select_nth_unstable_by(mid, f64::total_cmp);
        Some(*m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Held(Vec<f64>);
    impl Columns<()> for Held {
        fn push_row(&mut self, t: f64, _: ()) {
            self.0.push(t);
        }
    }

    fn thin(times: &[f64], keep: &Keep) -> Vec<f64> {
        let mut held = Held(Vec::new());
        let mut th = Thinner::new(keep);
        for &t in times {
            th.offer(t, (), &mut held);
        }
        th.finish(&mut held);
        held.0
    }

    /// The oracle: brute force over the rows, the rule stated in the module docs.
    fn brute(times: &[f64], intervals: &[(f64, f64)]) -> Vec<f64> {
        let n = times.len();
        let mut keep = vec![false; n];
        for &(a, b) in intervals {
            keep.iter_mut()
                .zip(times)
                .filter(|(_, t)| **t >= a && **t <= b)
                .for_each(|(k, _)| *k = true);
            // The CONTEXT_ROWS rows before the interval and after it.
            let before = times.partition_point(|&t| t < a);
            let after = times.partition_point(|&t| t <= b);
            keep[before.saturating_sub(CONTEXT_ROWS)..before].fill(true);
            for k in keep
                .iter_mut()
                .take((after + CONTEXT_ROWS).min(n))
                .skip(after)
            {
                *k = true;
            }
        }
        (0..n).filter(|&i| keep[i]).map(|i| times[i]).collect()
    }

    #[test]
    fn the_thinner_holds_what_the_brute_force_rule_holds() {
        // Seeded random streams and instants: dense and sparse rows, intervals with and
        // without rows, before the first row and after the last.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..400 {
            let n = 1 + (next() * 60.0) as usize;
            let mut t = next() * 5.0;
            let times: Vec<f64> = (0..n)
                .map(|_| {
                    t += 0.01 + next() * if case % 3 == 0 { 2.0 } else { 0.3 };
                    t
                })
                .collect();
            let m = (next() * 6.0) as usize;
            let instants: Vec<f64> = (0..m).map(|_| -2.0 + next() * (t + 4.0)).collect();
            let w = next() * 0.8;
            let keep = Keep::near(instants, w);
            let Keep::Near { intervals, .. } = &keep else {
                unreachable!()
            };
            assert_eq!(thin(&times, &keep), brute(&times, intervals), "case {case}");
        }
        assert_eq!(thin(&[1.0, 2.0, 3.0], &Keep::All), vec![1.0, 2.0, 3.0]);
    }

    #[test]
    fn near_merges_overlapping_windows_and_covers_exactly_them() {
        let keep = Keep::near([5.0, 1.0, 1.5, f64::NAN, 9.0], 0.5);
        let Keep::Near { intervals, .. } = &keep else {
            unreachable!()
        };
        assert_eq!(intervals, &vec![(0.5, 2.0), (4.5, 5.5), (8.5, 9.5)]);
        for (t, covered) in [
            (0.49, false),
            (0.5, true),
            (2.0, true),
            (2.01, false),
            (5.0, true),
            (9.51, false),
        ] {
            assert_eq!(keep.covers(t), covered, "{t}");
        }
        assert!(Keep::All.covers(1e300));
    }

    #[test]
    fn the_even_sample_is_exact_below_its_size_and_evenly_spaced_above() {
        let mut s = EvenSample::default();
        for i in 0..1001 {
            s.add(f64::from(1000 - i));
        }
        assert_eq!(s.median(), Some(500.0));
        let mut s = EvenSample::default();
        let n = 5 * HALF as u64 + 3;
        for i in 0..n {
            s.add(i as f64);
        }
        // Every held value is a multiple of the final stride, all of them up to n.
        let stride = s.stride;
        assert_eq!(stride, 4);
        assert_eq!(s.values.len() as u64, n.div_ceil(stride));
        assert!(
            s.values
                .iter()
                .enumerate()
                .all(|(k, v)| *v == (k as u64 * stride) as f64)
        );
    }
}
