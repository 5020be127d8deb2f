//! Every estimator's parameters with their 1-sigma, one panel per estimator that ran:
//! [`ParametersFigure`]. The one figure of an estimator's outcome that a campaign and a
//! calibration both draw, from [`EstimatorResult`]s.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::{
    AXIS_DESC_SIZE, BLUE_C, CAPTION_SIZE, DrawResult, Figure, GREEN_C, LABEL_SIZE, PURPLE_C,
    TITLE_SIZE, decimals, draw_legend, text,
};
use crate::result::{Estimator, EstimatorResult};

/// Each estimator's parameters, arcsec, with a 1-sigma bar: against the injected truth
/// (`estimate - injected`, so that the truth is the zero line) when it is known, else the
/// estimates themselves. Only the estimators given are drawn, each in its panel.
#[derive(Debug)]
pub struct ParametersFigure<'a> {
    title: String,
    results: &'a [EstimatorResult],
}

impl<'a> ParametersFigure<'a> {
    /// The figure titled `title` of `results`, one panel each.
    pub fn new(title: &str, results: &'a [EstimatorResult]) -> Self {
        Self {
            title: title.to_owned(),
            results,
        }
    }
}

fn color(e: Estimator) -> RGBColor {
    match e {
        Estimator::Paper => BLUE_C,
        Estimator::TwoAngle => GREEN_C,
        Estimator::Full => PURPLE_C,
    }
}

impl Figure for ParametersFigure<'_> {
    fn stem(&self) -> &'static str {
        "parameters"
    }
    fn size(&self) -> (u32, u32) {
        let panels = u32::try_from(self.results.len()).unwrap_or(1).clamp(1, 3);
        (1200, 80 + 360 * panels)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let root = root.titled(&self.title, text(TITLE_SIZE))?;
        let panels = root.split_evenly((self.results.len().clamp(1, 3), 1));
        for (area, result) in panels.iter().zip(self.results) {
            draw_panel(area, result)?;
        }
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    result: &EstimatorResult,
) -> DrawResult<DB> {
    let against_truth = result.has_truth();
    // (index, value, sigma) of each parameter.
    let points: Vec<(f64, f64, f64)> = result
        .parameters
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let v = p.estimate_arcsec - p.truth_arcsec.unwrap_or(0.0);
            (i as f64, v, p.sigma_arcsec.unwrap_or(0.0))
        })
        .filter(|(_, v, s)| v.is_finite() && s.is_finite())
        .collect();
    let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
    for &(_, v, s) in &points {
        lo = lo.min(v - s);
        hi = hi.max(v + s);
    }
    let span = (hi - lo).max(1e-3);
    let (lo, hi) = (lo - 0.1 * span, hi + 0.5 * span);
    let n = result.parameters.len().max(1);
    let names: Vec<String> = result.parameters.iter().map(|p| p.name.clone()).collect();
    let caption = format!(
        "{}: {} (arcsec), ±1σ; {} frames used",
        result.estimator.title(),
        if against_truth {
            "estimate − injected"
        } else {
            "estimate"
        },
        result.frames_used
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, text(CAPTION_SIZE))
        .margin(12)
        .margin_right(30)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, lo..hi)?;
    let dec = decimals(hi - lo);
    chart
        .configure_mesh()
        .x_labels(n)
        .y_desc("arcsec")
        .axis_desc_style(text(AXIS_DESC_SIZE))
        .label_style(text(LABEL_SIZE))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| format!("{y:.dec$}"))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()?;
    if against_truth {
        chart
            .draw_series(LineSeries::new(
                [(-0.5, 0.0), (n as f64 - 0.5, 0.0)],
                BLACK.stroke_width(2),
            ))?
            .label("injected")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    let c = color(result.estimator);
    chart.draw_series(
        points
            .iter()
            .map(|&(x, v, s)| PathElement::new([(x, v - s), (x, v + s)], c.stroke_width(3))),
    )?;
    chart
        .draw_series(
            points
                .iter()
                .map(|&(x, v, _)| Circle::new((x, v), 6, c.filled())),
        )?
        .label(format!("{} estimate ± 1σ", result.estimator.name()))
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}
