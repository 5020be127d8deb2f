//! A calibration's residual figures: the three axes' residuals against time and against each
//! encoder angle ([`Against`]), and their histograms ([`Histogram`]).

use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_calib::median_in_passes;
use boresight_telemetry::calibrate::{FrameFit, Frames};

use crate::figure::{
    AXIS_DESC_SIZE, BLUE_C, CAPTION_SIZE, DrawResult, Figure, GREEN_C, LABEL_SIZE, ORANGE_C, RED_C,
    TITLE_SIZE, decimals, draw_legend, stride, text,
};

/// The residual plots: `(stem, title)`.
pub(crate) const PLOTS: &[(&str, &str)] = &[
    ("parameters", "The parameters with their 1-sigma"),
    ("residuals_time", "Residuals against time"),
    (
        "residuals_outer",
        "Residuals against the outer encoder angle",
    ),
    (
        "residuals_inner",
        "Residuals against the inner encoder angle",
    ),
    ("residuals_histogram", "Histogram of the residuals"),
    (
        "residuals_orbit_phase",
        "Residuals against orbit phase, with and without the breathing terms",
    ),
];

const AXES: [&str; 3] = [
    "x (cross-axis)",
    "y (cross-axis)",
    "roll (about the optical axis)",
];

/// Frames beyond this many robust sigmas of a panel are not drawn (the caption counts them).
const CLIP_SIGMAS: f64 = 8.0;

/// Values a robust range's medians hold in memory: beyond, they are found in passes over
/// the frames (`boresight_calib::median_in_passes`), exact either way.
const MEDIAN_KEYS: usize = 1 << 20;

/// A robust range for one axis of the used frames (of all frames when none is used): median
/// +- CLIP_SIGMAS x 1.4826 MAD, at least +-1 arcsec.
fn robust_range(frames: &Frames, k: usize) -> (f64, f64) {
    let used = frames.iter().filter(|f| f.weight > 0.0).count();
    let keep = move |f: &FrameFit| used == 0 || f.weight > 0.0;
    let n = if used == 0 { frames.len() } else { used };
    robust_range_of(n, |each| {
        frames
            .iter()
            .filter(keep)
            .for_each(|f| each(f.residual_arcsec[k]));
    })
}

/// Median +- CLIP_SIGMAS x 1.4826 MAD of the `n` values each call of `pass` gives (the upper
/// middle element of the sorted values, and of their distances from it), at least +-1 arcsec.
fn robust_range_of(n: usize, pass: impl Fn(&mut dyn FnMut(f64))) -> (f64, f64) {
    let or_zero = |m: f64| if m.is_nan() && n == 0 { 0.0 } else { m };
    let median = or_zero(median_in_passes(n, MEDIAN_KEYS, |each| pass(each)));
    let mad = or_zero(median_in_passes(n, MEDIAN_KEYS, |each| {
        pass(&mut |x| each((x - median).abs()));
    }));
    let half = (CLIP_SIGMAS * 1.4826 * mad).max(1.0);
    (median - half, median + half)
}

/// Residuals of the three axes against one quantity.
#[derive(Debug)]
pub struct Against<'a> {
    stem: &'static str,
    title: String,
    x_desc: &'static str,
    x: fn(&FrameFit) -> f64,
    frames: &'a Frames,
}

impl<'a> Against<'a> {
    /// Against time (`residuals_time`).
    pub fn time(title: &str, frames: &'a Frames) -> Self {
        Self::new("residuals_time", title, "time (s)", |f| f.time_s, frames)
    }
    /// Against the outer encoder angle (`residuals_outer`).
    pub fn outer(title: &str, frames: &'a Frames) -> Self {
        Self::new(
            "residuals_outer",
            title,
            "outer encoder angle α (deg)",
            |f| f.outer_deg,
            frames,
        )
    }
    /// Against the inner encoder angle (`residuals_inner`).
    pub fn inner(title: &str, frames: &'a Frames) -> Self {
        Self::new(
            "residuals_inner",
            title,
            "inner encoder angle β (deg)",
            |f| f.inner_deg,
            frames,
        )
    }
    fn new(
        stem: &'static str,
        title: &str,
        x_desc: &'static str,
        x: fn(&FrameFit) -> f64,
        frames: &'a Frames,
    ) -> Self {
        Self {
            stem,
            title: title.to_owned(),
            x_desc,
            x,
            frames,
        }
    }
}

impl Figure for Against<'_> {
    fn stem(&self) -> &'static str {
        self.stem
    }
    fn size(&self) -> (u32, u32) {
        (1200, 1100)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let step = stride(self.frames.len());
        let what = PLOTS
            .iter()
            .find(|(s, _)| *s == self.stem)
            .map_or("", |(_, t)| *t);
        let thinned = if step > 1 {
            format!(" (1 frame in {step} shown)")
        } else {
            String::new()
        };
        let root = root.titled(
            &format!("{}: {what}{thinned}", self.title),
            text(TITLE_SIZE),
        )?;
        let (mut xlo, mut xhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for f in self.frames.iter() {
            let x = (self.x)(&f);
            xlo = xlo.min(x);
            xhi = xhi.max(x);
        }
        if !(xlo.is_finite() && xhi > xlo) {
            (xlo, xhi) = (xlo.min(0.0) - 1.0, xhi.max(0.0) + 1.0);
        }
        let pad = 0.02 * (xhi - xlo);
        for (k, panel) in root.split_evenly((3, 1)).iter().enumerate() {
            let (lo, hi) = robust_range(self.frames, k);
            let off = self
                .frames
                .iter()
                .filter(|f| !(lo..=hi).contains(&f.residual_arcsec[k]))
                .count();
            let caption = if off > 0 {
                format!(
                    "{} ({off} frames beyond {CLIP_SIGMAS} robust sigmas not shown)",
                    AXES[k]
                )
            } else {
                AXES[k].to_owned()
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, text(CAPTION_SIZE))
                .margin(10)
                .margin_right(30)
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d((xlo - pad)..(xhi + pad), lo..hi + 0.25 * (hi - lo))?;
            let dec = decimals(hi - lo);
            chart
                .configure_mesh()
                .x_desc(self.x_desc)
                .y_desc("residual (arcsec)")
                .axis_desc_style(text(AXIS_DESC_SIZE))
                .label_style(text(LABEL_SIZE))
                .y_label_formatter(&|y| format!("{y:.dec$}"))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.08))
                .draw()?;
            let shown = |keep: fn(&FrameFit) -> bool| {
                self.frames
                    .iter()
                    .step_by(step)
                    .filter(keep)
                    .map(|f| ((self.x)(&f), f.residual_arcsec[k]))
                    .filter(|(_, y)| (lo..=hi).contains(y))
                    .collect::<Vec<_>>()
            };
            let used = shown(|f| f.weight >= 1.0);
            let down = shown(|f| f.weight > 0.0 && f.weight < 1.0);
            let rejected = shown(|f| f.weight <= 0.0);
            chart
                .draw_series(
                    used.iter()
                        .map(|&p| Circle::new(p, 2, BLUE_C.mix(0.6).filled())),
                )?
                .label("used")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE_C.filled()));
            if !down.is_empty() {
                chart
                    .draw_series(down.iter().map(|&p| Circle::new(p, 3, ORANGE_C.filled())))?
                    .label("down-weighted (Huber)")
                    .legend(|(x, y)| Circle::new((x + 10, y), 4, ORANGE_C.filled()));
            }
            if !rejected.is_empty() {
                chart
                    .draw_series(
                        rejected
                            .iter()
                            .map(|&p| Cross::new(p, 4, RED_C.stroke_width(2))),
                    )?
                    .label("rejected")
                    .legend(|(x, y)| Cross::new((x + 10, y), 4, RED_C.stroke_width(2)));
            }
            chart.draw_series(LineSeries::new(
                [(xlo - pad, 0.0), (xhi + pad, 0.0)],
                BLACK.mix(0.5).stroke_width(1),
            ))?;
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// The used frames' residuals against orbit phase, with the breathing terms (the fit's) and
/// without them (the residual plus the breathing part of the prediction), one panel per axis
/// (`residuals_orbit_phase`; only for a model that breathes).
#[derive(Debug)]
pub struct OrbitPhase<'a> {
    title: String,
    frames: &'a Frames,
}

impl<'a> OrbitPhase<'a> {
    /// The figure of `frames`, titled `title`; `None` when no frame has a breathing part.
    pub fn new(title: &str, frames: &'a Frames) -> Option<Self> {
        frames.iter().any(|f| f.breathing.is_some()).then(|| Self {
            title: title.to_owned(),
            frames,
        })
    }

    /// `(phase, with, without)` of the used frames with a breathing part, axis `k`.
    fn points(&self, k: usize) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        self.frames
            .iter()
            .filter(|f| f.weight > 0.0)
            .filter_map(move |f| {
                f.breathing.map(|b| {
                    let r = f.residual_arcsec[k];
                    (b.orbit_phase_deg, r, r + b.prediction_arcsec[k])
                })
            })
    }
}

impl Figure for OrbitPhase<'_> {
    fn stem(&self) -> &'static str {
        "residuals_orbit_phase"
    }
    fn size(&self) -> (u32, u32) {
        (1200, 1100)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let step = stride(self.frames.len());
        let thinned = if step > 1 {
            format!(" (1 frame in {step} shown)")
        } else {
            String::new()
        };
        let root = root.titled(
            &format!("{}: residuals against orbit phase{thinned}", self.title),
            text(TITLE_SIZE),
        )?;
        for (k, panel) in root.split_evenly((3, 1)).iter().enumerate() {
            // A robust range over both series.
            let n = 2 * self.points(k).count();
            let (lo, hi) = robust_range_of(n, |each| {
                self.points(k).for_each(|(_, a, b)| {
                    each(a);
                    each(b);
                });
            });
            let mut chart = ChartBuilder::on(panel)
                .caption(AXES[k], text(CAPTION_SIZE))
                .margin(10)
                .margin_right(30)
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d(0.0..360.0, lo..hi + 0.25 * (hi - lo))?;
            let dec = decimals(hi - lo);
            chart
                .configure_mesh()
                .x_desc("orbit phase (deg)")
                .y_desc("residual (arcsec)")
                .axis_desc_style(text(AXIS_DESC_SIZE))
                .label_style(text(LABEL_SIZE))
                .y_label_formatter(&|y| format!("{y:.dec$}"))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.08))
                .draw()?;
            let inside = |y: f64| (lo..=hi).contains(&y);
            let without: Vec<(f64, f64)> = self
                .points(k)
                .step_by(step)
                .map(|(x, _, b)| (x, b))
                .filter(|p| inside(p.1))
                .collect();
            let with: Vec<(f64, f64)> = self
                .points(k)
                .step_by(step)
                .map(|(x, a, _)| (x, a))
                .filter(|p| inside(p.1))
                .collect();
            chart
                .draw_series(
                    without
                        .iter()
                        .map(|&p| Circle::new(p, 2, ORANGE_C.mix(0.6).filled())),
                )?
                .label("without the breathing terms")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, ORANGE_C.filled()));
            chart
                .draw_series(
                    with.iter()
                        .map(|&p| Circle::new(p, 2, BLUE_C.mix(0.6).filled())),
                )?
                .label("with them (the fit)")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE_C.filled()));
            chart.draw_series(LineSeries::new(
                [(0.0, 0.0), (360.0, 0.0)],
                BLACK.mix(0.5).stroke_width(1),
            ))?;
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// Histograms of the used frames' residuals, one panel per axis (`residuals_histogram`).
#[derive(Debug)]
pub struct Histogram<'a> {
    title: String,
    frames: &'a Frames,
}

impl<'a> Histogram<'a> {
    /// The histograms of `frames`, titled `title`.
    pub fn new(title: &str, frames: &'a Frames) -> Self {
        Self {
            title: title.to_owned(),
            frames,
        }
    }
}

const BINS: usize = 40;

impl Figure for Histogram<'_> {
    fn stem(&self) -> &'static str {
        "residuals_histogram"
    }
    fn size(&self) -> (u32, u32) {
        (1500, 600)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "{}: histogram of the residuals of the used frames",
                self.title
            ),
            text(TITLE_SIZE),
        )?;
        for (k, panel) in root.split_evenly((1, 3)).iter().enumerate() {
            let (lo, hi) = robust_range(self.frames, k);
            let width = (hi - lo) / BINS as f64;
            let mut counts = [0u64; BINS];
            let (mut n, mut sum, mut sum_sq, mut off) = (0.0, 0.0, 0.0, 0);
            for f in self.frames.iter().filter(|f| f.weight > 0.0) {
                let v = f.residual_arcsec[k];
                n += 1.0;
                sum += v;
                sum_sq += v * v;
                let bin = ((v - lo) / width).floor();
                if bin >= 0.0 && (bin as usize) < BINS {
                    counts[bin as usize] += 1;
                } else {
                    off += 1;
                }
            }
            let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
            let rms = if n > 0.0 { (sum_sq / n).sqrt() } else { 0.0 };
            let mean = if n > 0.0 { sum / n } else { 0.0 };
            let caption = if off > 0 {
                format!("{} ({off} beyond the range)", AXES[k])
            } else {
                AXES[k].to_owned()
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, text(CAPTION_SIZE))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d(lo..hi, 0.0..top * 1.3)?;
            let dec = decimals(hi - lo);
            chart
                .configure_mesh()
                .x_desc("residual (arcsec)")
                .y_desc("frames")
                .axis_desc_style(text(AXIS_DESC_SIZE))
                .label_style(text(LABEL_SIZE))
                .x_label_formatter(&|x| format!("{x:.dec$}"))
                .y_label_formatter(&|y| format!("{y:.0}"))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.08))
                .draw()?;
            chart
                .draw_series(counts.iter().enumerate().map(|(b, &c)| {
                    let x0 = lo + b as f64 * width;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + width, c as f64)],
                        GREEN_C.mix(0.6).filled(),
                    )
                }))?
                .label(format!("mean {mean:.3}, RMS {rms:.3} arcsec"))
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], GREEN_C.mix(0.6).filled())
                });
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}
