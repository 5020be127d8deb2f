//! K against the injected offset (the paper's figure 4), for an offset sweep: [`SweepK`].

use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_sim::record::FrameRecord;

use crate::figure::{
    AXIS_DESC_SIZE, BLUE_C, CAPTION_SIZE, DrawResult, Figure, LABEL_SIZE, ORANGE_C, TITLE_SIZE,
    draw_legend, text,
};
use crate::rows::{Angle, PlotRows};

/// The floor at which |K| = 0 is drawn on the log axis.
const K_FLOOR: f64 = 1e-17;

/// |K| per frame against the injected offset, paper extraction and exact, one panel per angle.
#[derive(Debug)]
pub struct SweepK<'a> {
    name: &'a str,
    rows: &'a PlotRows,
}

impl<'a> SweepK<'a> {
    /// The figure of campaign `name` over its `rows`.
    pub fn new(name: &'a str, rows: &'a PlotRows) -> Self {
        Self { name, rows }
    }
    fn points(&self, angle: Angle, f: fn(Angle, &FrameRecord) -> Option<f64>) -> Vec<(f64, f64)> {
        self.rows
            .sample
            .iter()
            .filter_map(|r| {
                let t = angle.injected(r)?;
                let v = f(angle, r)?;
                (t != 0.0).then(|| (t, ((v - t) / t).abs().max(K_FLOOR)))
            })
            .collect()
    }
}

impl Figure for SweepK<'_> {
    fn stem(&self) -> &'static str {
        "sweep_k"
    }
    fn size(&self) -> (u32, u32) {
        (1400, 650)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!("{}: K against the injected offset", self.name),
            text(TITLE_SIZE),
        )?;
        let panels = root.split_evenly((1, 2));
        for (area, angle) in panels.iter().zip([Angle::Alpha, Angle::Beta]) {
            let paper = self.points(angle, Angle::paper);
            let exact = self.points(angle, Angle::exact);
            let (mut xlo, mut xhi, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY, 1e-15_f64);
            for &(x, y) in paper.iter().chain(&exact) {
                xlo = xlo.min(x);
                xhi = xhi.max(x);
                ymax = ymax.max(y);
            }
            if !xlo.is_finite() {
                (xlo, xhi) = (0.0, 1.0);
            }
            let pad = 0.03 * (xhi - xlo).max(1e-3);
            let (k, method) = match angle {
                Angle::Alpha => ("K1", "arccos T(1,1)"),
                Angle::Beta => ("K2", "arcsin T(3,2)"),
            };
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{k} for {}: paper {method} vs exact atan2", angle.symbol()),
                    text(CAPTION_SIZE),
                )
                .margin(14)
                .x_label_area_size(48)
                .y_label_area_size(80)
                .build_cartesian_2d(
                    (xlo - pad)..(xhi + pad),
                    (K_FLOOR / 3.0..ymax * 1e4)
                        .log_scale()
                        .with_key_points(decades(K_FLOOR, ymax * 1e4)),
                )?;
            chart
                .configure_mesh()
                .x_desc(format!("injected {} (deg)", angle.symbol()))
                .y_desc(format!("|{k}| (log; 0 drawn at 1e-17)"))
                .axis_desc_style(text(AXIS_DESC_SIZE))
                .label_style(text(LABEL_SIZE))
                .x_label_formatter(&|x| format!("{x:.1}"))
                .y_label_formatter(&|y| format!("{y:.0e}"))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.08))
                .draw()?;
            chart
                .draw_series(paper.iter().map(|&p| Circle::new(p, 3, BLUE_C.filled())))?
                .label(format!("paper {method}"))
                .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE_C.filled()));
            chart
                .draw_series(exact.iter().map(|&p| Cross::new(p, 4, ORANGE_C)))?
                .label("exact atan2")
                .legend(|(x, y)| Cross::new((x + 10, y), 4, ORANGE_C));
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// The powers of ten from `lo` to `hi`, every second one when there are many.
fn decades(lo: f64, hi: f64) -> Vec<f64> {
    let (a, b) = (lo.log10().ceil() as i32, hi.log10().floor() as i32);
    let step = if b - a > 12 { 2 } else { 1 };
    (a..=b).step_by(step).map(|e| 10f64.powi(e)).collect()
}
