//! What a campaign's figures need of its rows, gathered one row at a time: [`PlotRows`].

use plotters::style::RGBColor;

use boresight_sim::record::{CameraStatus, FrameRecord};

use crate::figure::{BLUE_C, GREEN_C, GREY_C, MAX_POINTS, ORANGE_C, PURPLE_C, RED_C, stride};

/// Running minimum and maximum of the finite values seen, and whether any was not finite.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Extent {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) non_finite: bool,
}

impl Default for Extent {
    fn default() -> Self {
        Self {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            non_finite: false,
        }
    }
}

impl Extent {
    pub(crate) fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        } else {
            self.non_finite = true;
        }
    }
    /// Adds what `other` has seen.
    pub(crate) fn merge(&mut self, other: &Extent) {
        self.lo = self.lo.min(other.lo);
        self.hi = self.hi.max(other.hi);
        self.non_finite |= other.non_finite;
    }
    /// The extremes seen, as a list (empty when none).
    pub(crate) fn ends(&self) -> Vec<f64> {
        if self.lo <= self.hi {
            vec![self.lo, self.hi]
        } else {
            Vec::new()
        }
    }
}

/// What the plots need of a campaign's rows, gathered one row at a time: a deterministic
/// decimated sample (row `i` is kept when `i % step == 0`, `step` = [`stride`] of the
/// scenario's frame count, so at most [`MAX_POINTS`] rows plus the last), the outcome counts of
/// the sky map, and the running extremes of the per-frame and injected angles. Bounded in
/// memory whatever the number of frames; for campaigns of at most [`MAX_POINTS`] frames the
/// sample is every row and the plots are those of the rows in memory.
#[derive(Debug, Clone)]
pub struct PlotRows {
    pub(crate) step: u64,
    pub(crate) seen: u64,
    pub(crate) sample: Vec<FrameRecord>,
    /// The last row when it is not in the sample (the injected line ends there).
    pub(crate) last: Option<FrameRecord>,
    pub(crate) outcomes: [u64; OUTCOMES.len()],
    pub(crate) any_not_known: bool,
    /// Per angle (alpha, beta): the per-frame values of the paper's extraction.
    pub(crate) paper: [Extent; 2],
    /// Per angle: the per-frame values of the exact extraction.
    pub(crate) exact: [Extent; 2],
    /// Per angle: the injected values.
    pub(crate) injected: [Extent; 2],
}

impl PlotRows {
    /// For a campaign of `frames` rows.
    pub fn new(frames: u64) -> Self {
        let step = stride(usize::try_from(frames).unwrap_or(usize::MAX)) as u64;
        Self {
            step,
            seen: 0,
            sample: Vec::with_capacity(frames.div_ceil(step).min(MAX_POINTS as u64 + 1) as usize),
            last: None,
            outcomes: [0; OUTCOMES.len()],
            any_not_known: false,
            paper: [Extent::default(); 2],
            exact: [Extent::default(); 2],
            injected: [Extent::default(); 2],
        }
    }

    /// Adds the next row.
    pub fn push(&mut self, r: &FrameRecord) {
        if let Some(count) = self.outcomes.get_mut(outcome(r)) {
            *count += 1;
        }
        self.any_not_known |= r.status != CameraStatus::Known;
        for (k, angle) in [Angle::Alpha, Angle::Beta].into_iter().enumerate() {
            if let Some(v) = angle.paper(r) {
                self.paper[k].add(v);
            }
            if let Some(v) = angle.exact(r) {
                self.exact[k].add(v);
            }
            if let Some(v) = angle.injected(r) {
                self.injected[k].add(v);
            }
        }
        if self.seen.is_multiple_of(self.step) {
            self.sample.push(*r);
            self.last = None;
        } else {
            self.last = Some(*r);
        }
        self.seen += 1;
    }

    /// Rows seen.
    pub fn frames(&self) -> u64 {
        self.seen
    }

    /// Rows in the sample.
    pub fn sample_len(&self) -> usize {
        self.sample.len()
    }

    /// Frame numbers of the sampled rows.
    pub fn sample_frames(&self) -> impl Iterator<Item = u64> + '_ {
        self.sample.iter().map(|r| r.frame)
    }
}

/// Which angle a panel shows.
#[derive(Clone, Copy)]
pub(crate) enum Angle {
    Alpha,
    Beta,
}

impl Angle {
    /// 0 for alpha, 1 for beta.
    pub(crate) fn index(self) -> usize {
        match self {
            Angle::Alpha => 0,
            Angle::Beta => 1,
        }
    }
    pub(crate) fn pick(self, pair: (f64, f64)) -> f64 {
        match self {
            Angle::Alpha => pair.0,
            Angle::Beta => pair.1,
        }
    }
    pub(crate) fn paper(self, r: &FrameRecord) -> Option<f64> {
        match self {
            Angle::Alpha => r.paper_d_alpha_deg,
            Angle::Beta => r.paper_d_beta_deg,
        }
    }
    pub(crate) fn exact(self, r: &FrameRecord) -> Option<f64> {
        match self {
            Angle::Alpha => r.exact_d_alpha_deg,
            Angle::Beta => r.exact_d_beta_deg,
        }
    }
    pub(crate) fn injected(self, r: &FrameRecord) -> Option<f64> {
        match self {
            Angle::Alpha => r.injected_d_alpha_deg,
            Angle::Beta => r.injected_d_beta_deg,
        }
    }
    pub(crate) fn symbol(self) -> &'static str {
        match self {
            Angle::Alpha => "Δα",
            Angle::Beta => "Δβ",
        }
    }
    /// The paper's extraction of this angle.
    pub(crate) fn paper_method(self) -> &'static str {
        match self {
            Angle::Alpha => "arccos T(1,1)",
            Angle::Beta => "arcsin T(3,2)",
        }
    }
    pub(crate) fn caption(self) -> &'static str {
        match self {
            Angle::Alpha => "Δα, about the outer (y) axis: paper arccos T(1,1) vs exact atan2",
            Angle::Beta => "Δβ, about the inner (x) axis: paper arcsin T(3,2) vs exact atan2",
        }
    }
}

/// Identification outcome classes of the sky map, in legend order.
pub(crate) const OUTCOMES: &[(&str, RGBColor)] = &[
    ("known (assumed)", BLUE_C),
    ("solved", GREEN_C),
    ("false solution", RED_C),
    ("too few stars", GREY_C),
    ("no match", ORANGE_C),
    ("ambiguous", PURPLE_C),
];

pub(crate) fn outcome(r: &FrameRecord) -> usize {
    match r.status {
        CameraStatus::Known => 0,
        CameraStatus::Solved => {
            if r.is_false_solution() {
                2
            } else {
                1
            }
        }
        CameraStatus::TooFewStars => 3,
        CameraStatus::NoMatch => 4,
        CameraStatus::Ambiguous => 5,
    }
}
