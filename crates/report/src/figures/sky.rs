//! A sky map of the camera pointings coloured by identification outcome: [`SkyMap`].

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::{
    AXIS_DESC_SIZE, DrawResult, Figure, LABEL_SIZE, TITLE_SIZE, draw_legend, text,
};
use crate::rows::{OUTCOMES, PlotRows, outcome};

/// A linear axis with ticks every 30 degrees: plotters picks steps of 1, 2 or 5 x 10^k, and
/// its `with_key_points` cannot be combined with f64 label formatting.
struct TickedAxis {
    lo: f64,
    hi: f64,
}

impl TickedAxis {
    fn every_30(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }
}

impl Ranged for TickedAxis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let t = (v - self.lo) / (self.hi - self.lo);
        limit.0 + (t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            return Vec::new();
        }
        let first = (self.lo / 30.0).ceil() as i32;
        let last = (self.hi / 30.0).floor() as i32;
        (first..=last).map(|k| f64::from(k) * 30.0).collect()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// Each frame's true boresight on the sky (plate carrée, RA to the left), coloured by outcome.
#[derive(Debug)]
pub struct SkyMap<'a> {
    name: &'a str,
    rows: &'a PlotRows,
}

impl<'a> SkyMap<'a> {
    /// The figure of campaign `name` over its `rows`.
    pub fn new(name: &'a str, rows: &'a PlotRows) -> Self {
        Self { name, rows }
    }
}

impl Figure for SkyMap<'_> {
    fn stem(&self) -> &'static str {
        "sky"
    }
    fn size(&self) -> (u32, u32) {
        (1300, 760)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let step = self.rows.step;
        let title = if step > 1 {
            format!(
                "{}: camera pointings by outcome (1 frame in {step} shown)",
                self.name
            )
        } else {
            format!("{}: camera pointings by identification outcome", self.name)
        };
        // x is 360 - RA, so that RA increases to the left as on the sky.
        let mut chart = ChartBuilder::on(root)
            .caption(title, text(TITLE_SIZE))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(
                TickedAxis::every_30(0.0, 360.0),
                TickedAxis::every_30(-90.0, 90.0),
            )?;
        chart
            .configure_mesh()
            .x_desc("right ascension (deg, increasing to the left)")
            .y_desc("declination (deg)")
            .axis_desc_style(text(AXIS_DESC_SIZE))
            .label_style(text(LABEL_SIZE))
            .x_label_formatter(&|x| format!("{:.0}", 360.0 - x))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.12))
            .draw()?;
        let counts = &self.rows.outcomes;
        for (k, &(label, color)) in OUTCOMES.iter().enumerate() {
            if counts[k] == 0 {
                continue;
            }
            let pts = self
                .rows
                .sample
                .iter()
                .filter(|r| outcome(r) == k)
                .map(|r| {
                    let x = (360.0 - r.true_ra_deg.rem_euclid(360.0)).clamp(0.0, 360.0);
                    Circle::new((x, r.true_dec_deg), 3, color.mix(0.8).filled())
                });
            chart
                .draw_series(pts)?
                .label(format!("{label}: {}", counts[k]))
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}
