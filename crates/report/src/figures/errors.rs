//! `boresight evaluate`'s `errors` figure: the boresight and roll error of every scored
//! prediction against its row in the predictions file.

use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_telemetry::evaluate::RowError;

use crate::figure::{
    AXIS_DESC_SIZE, BLUE_C, CAPTION_SIZE, DrawResult, Figure, LABEL_SIZE, ORANGE_C, TITLE_SIZE,
    decimals, stride, text,
};

/// One panel: its caption, the value it draws of a row, its colour.
type Panel = (&'static str, fn(&RowError) -> f64, RGBColor);

/// Boresight error (top) and roll error (bottom) against the row in the predictions file.
#[derive(Debug, Clone, Copy)]
pub struct PredictionErrors<'a> {
    /// The scored rows, in the predictions file's order.
    pub rows: &'a [RowError],
}

impl Figure for PredictionErrors<'_> {
    fn stem(&self) -> &'static str {
        "errors"
    }
    fn size(&self) -> (u32, u32) {
        (1200, 800)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let step = stride(self.rows.len());
        let thinned = if step > 1 {
            format!(" (1 row in {step} shown)")
        } else {
            String::new()
        };
        let root = root.titled(
            &format!("Prediction error against row{thinned}"),
            text(TITLE_SIZE),
        )?;
        let xmax = self.rows.last().map_or(1, |r| r.row + 1) as f64;
        let panels: [Panel; 2] = [
            (
                "boresight error sqrt(x² + y²)",
                |r| r.boresight_arcsec,
                BLUE_C,
            ),
            (
                "roll error (about the optical axis)",
                |r| r.error_arcsec.2,
                ORANGE_C,
            ),
        ];
        for (panel, (caption, value, colour)) in root.split_evenly((2, 1)).iter().zip(panels) {
            let (mut lo, mut hi) = (0.0f64, 0.0f64);
            for r in self.rows {
                let v = value(r);
                if v.is_finite() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
            if hi - lo <= 0.0 {
                hi = lo + 1.0;
            }
            let pad = 0.05 * (hi - lo);
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, text(CAPTION_SIZE))
                .margin(10)
                .margin_right(30)
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d(0.0..xmax, (lo - pad)..(hi + pad))?;
            let dec = decimals(hi - lo);
            chart
                .configure_mesh()
                .x_desc("row in the predictions file")
                .y_desc("error (arcsec)")
                .axis_desc_style(text(AXIS_DESC_SIZE))
                .label_style(text(LABEL_SIZE))
                .y_label_formatter(&|y| format!("{y:.dec$}"))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.08))
                .draw()?;
            chart.draw_series(
                self.rows
                    .iter()
                    .step_by(step)
                    .map(|r| (r.row as f64, value(r)))
                    .filter(|(_, y)| y.is_finite())
                    .map(|p| Circle::new(p, 2, colour.mix(0.7).filled())),
            )?;
        }
        Ok(())
    }
}
