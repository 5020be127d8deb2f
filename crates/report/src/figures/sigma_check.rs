//! Reported against actual: each parameter's mean reported sigma against the scatter its
//! estimates show over a calibration Monte Carlo ([`SigmaCheck`]).

use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_sim::monte_carlo::EstimatorStats;

use crate::figure::{
    AXIS_DESC_SIZE, BLUE_C, CAPTION_SIZE, DrawResult, Figure, GREEN_C, GREY_C, LABEL_SIZE,
    PURPLE_C, TITLE_SIZE, draw_legend, text,
};

/// The band of honest sigmas drawn around the diagonal (the 0.85 to 1.15).
pub const HONEST_BAND: (f64, f64) = (0.85, 1.15);

/// Mean reported sigma (y) against actual scatter (x), arcsec, log-log, one point per
/// estimator and parameter, with the diagonal and the [`HONEST_BAND`]: a point above the band
/// is a pessimistic sigma, below an optimistic one. Noise-free parameters are left out.
#[derive(Debug)]
pub struct SigmaCheck<'a> {
    title: String,
    stats: &'a [EstimatorStats],
}

impl<'a> SigmaCheck<'a> {
    /// The figure titled `title` of `stats`.
    pub fn new(title: &str, stats: &'a [EstimatorStats]) -> Self {
        Self {
            title: title.to_owned(),
            stats,
        }
    }
}

fn color(estimator: &str) -> RGBColor {
    match estimator {
        "paper" => BLUE_C,
        "two-angle" => GREEN_C,
        _ => PURPLE_C,
    }
}

impl Figure for SigmaCheck<'_> {
    fn stem(&self) -> &'static str {
        "sigma_check"
    }
    fn size(&self) -> (u32, u32) {
        (1000, 900)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let root = root.titled(&self.title, text(TITLE_SIZE))?;
        let points: Vec<(&str, &str, f64, f64)> = self
            .stats
            .iter()
            .flat_map(|e| {
                e.parameters.iter().filter_map(move |p| {
                    p.ratio?;
                    (p.scatter_arcsec > 0.0 && p.mean_sigma_arcsec > 0.0).then_some((
                        e.estimator.as_str(),
                        p.name.as_str(),
                        p.scatter_arcsec,
                        p.mean_sigma_arcsec,
                    ))
                })
            })
            .collect();
        let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
        for &(_, _, x, y) in &points {
            lo = lo.min(x).min(y);
            hi = hi.max(x).max(y);
        }
        if !lo.is_finite() || hi <= 0.0 {
            (lo, hi) = (0.1, 10.0);
        }
        let (lo, hi) = (lo / 2.0, hi * 2.0);
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "mean reported 1σ against the scatter of the estimates (arcsec)",
                text(CAPTION_SIZE),
            )
            .margin(16)
            .margin_right(30)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d((lo..hi).log_scale(), (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("actual scatter, arcsec")
            .y_desc("mean reported sigma, arcsec")
            .axis_desc_style(text(AXIS_DESC_SIZE))
            .label_style(text(LABEL_SIZE))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.08))
            .draw()?;
        chart
            .draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.stroke_width(2)))?
            .label("honest: sigma = scatter")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        for k in [HONEST_BAND.0, HONEST_BAND.1] {
            chart.draw_series(LineSeries::new(
                [(lo, lo * k), (hi, hi * k)],
                GREY_C.stroke_width(1),
            ))?;
        }
        for estimator in ["paper", "two-angle", "full"] {
            let c = color(estimator);
            let mine: Vec<_> = points.iter().filter(|p| p.0 == estimator).collect();
            if mine.is_empty() {
                continue;
            }
            chart
                .draw_series(mine.iter().map(|p| Circle::new((p.2, p.3), 7, c.filled())))?
                .label(estimator)
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
            chart.draw_series(mine.iter().map(|p| {
                Text::new(
                    p.1.to_owned(),
                    (p.2 * 1.06, p.3),
                    text(LABEL_SIZE - 3).color(&c),
                )
            }))?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}
