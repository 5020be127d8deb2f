//! Identification success against the number of stars in view: [`Identification`].

use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_sim::record::{FALSE_BORESIGHT_ARCSEC, FALSE_ROTATION_ARCSEC};
use boresight_sim::summary::Summary;

use crate::figure::{
    AXIS_DESC_SIZE, DrawResult, Figure, GREEN_C, GREY_C, LABEL_SIZE, RED_C, TITLE_SIZE,
    draw_legend, text,
};

/// Frames by stars in view (bars) and the fractions solved and solved wrongly (lines).
#[derive(Debug)]
pub struct Identification<'a> {
    name: &'a str,
    /// `(stars in view, frames, solved, false solutions)`.
    rows: Vec<(u32, u64, u64, u64)>,
}

impl<'a> Identification<'a> {
    /// The figure of campaign `name` from its summary's stars-in-view table.
    pub fn new(name: &'a str, summary: &Summary) -> Self {
        Self {
            name,
            rows: summary
                .stars_in_view
                .iter()
                .map(|r| (r.stars, r.frames, r.solved, r.false_solutions))
                .collect(),
        }
    }
}

impl Figure for Identification<'_> {
    fn stem(&self) -> &'static str {
        "identification"
    }
    fn size(&self) -> (u32, u32) {
        (1200, 700)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let max_stars = self.rows.iter().map(|r| r.0).max().unwrap_or(0).max(3) as f64;
        let max_frames = self.rows.iter().map(|r| r.1).max().unwrap_or(1).max(1) as f64;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{}: identification success against stars in view",
                    self.name
                ),
                text(TITLE_SIZE),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .right_y_label_area_size(90)
            .build_cartesian_2d(-0.6..max_stars + 0.6, 0.0..1.3)?
            .set_secondary_coord(-0.6..max_stars + 0.6, 0.0..max_frames * 1.3);
        chart
            .configure_mesh()
            .x_desc("catalogue stars in the field of view")
            .y_desc("fraction of frames")
            .axis_desc_style(text(AXIS_DESC_SIZE))
            .label_style(text(LABEL_SIZE))
            .x_label_formatter(&|x| format!("{x:.0}"))
            // The range above 1 is room for the legend: no ticks there.
            .y_label_formatter(&|y| {
                if *y <= 1.0 + 1e-9 {
                    format!("{y:.1}")
                } else {
                    String::new()
                }
            })
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.08))
            .draw()?;
        chart
            .configure_secondary_axes()
            .y_desc("frames (bars)")
            .axis_desc_style(text(AXIS_DESC_SIZE))
            .label_style(text(LABEL_SIZE))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()?;
        let bar_w = 0.4;
        chart
            .draw_secondary_series(self.rows.iter().map(|&(s, n, _, _)| {
                let s = f64::from(s);
                Rectangle::new(
                    [(s - bar_w, 0.0), (s + bar_w, n as f64)],
                    GREY_C.mix(0.3).filled(),
                )
            }))?
            .label("frames with that many stars (right axis)")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 20, y + 6)], GREY_C.mix(0.3).filled())
            });
        let frac = |pick: fn(&(u32, u64, u64, u64)) -> u64| {
            self.rows
                .iter()
                .filter(|r| r.1 > 0)
                .map(move |r| (f64::from(r.0), pick(r) as f64 / r.1 as f64))
                .collect::<Vec<_>>()
        };
        let solved = frac(|r| r.2 - r.3);
        let wrong = frac(|r| r.3);
        chart
            .draw_series(LineSeries::new(solved.clone(), GREEN_C.stroke_width(2)))?
            .label("solved correctly")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GREEN_C.stroke_width(2)));
        chart.draw_series(solved.iter().map(|&p| Circle::new(p, 4, GREEN_C.filled())))?;
        chart
            .draw_series(LineSeries::new(wrong.clone(), RED_C.stroke_width(2)))?
            .label(format!(
                "false solution (boresight > {FALSE_BORESIGHT_ARCSEC}″ or rotation > {FALSE_ROTATION_ARCSEC}″ off)"
            ))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED_C.stroke_width(2)));
        chart.draw_series(wrong.iter().map(|&p| Circle::new(p, 4, RED_C.filled())))?;
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}
