//! The per-frame estimates of each angle against frame number (the paper's figures 2, 3, 5, 6,
//! 7), with the estimates of the estimators that ran: [`Estimates`].

use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_sim::record::FrameRecord;
use boresight_sim::summary::Summary;

use crate::figure::{
    AXIS_DESC_SIZE, BLUE_C, CAPTION_SIZE, DrawResult, Figure, GREEN_C, LABEL_SIZE, ORANGE_C, RED_C,
    TITLE_SIZE, decimals, draw_legend, text,
};
use crate::rows::{Angle, Extent, PlotRows};

/// Frames further than this from the median of a per-frame series are not drawn (the paper's
/// first filter uses the same 3 degree threshold); the caption counts them.
const OUTLIER_DEG: f64 = 3.0;

fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    (!values.is_empty()).then(|| values[values.len() / 2])
}

/// A y range holding `values` (outliers already removed) and `lines`, padded, with headroom
/// at the top for the legend.
fn padded_range(values: impl Iterator<Item = f64>, lines: &[f64], headroom: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values
        .chain(lines.iter().copied())
        .filter(|v| v.is_finite())
    {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // Noise-free series are flat to 1e-12: show them against a band of +-0.01 deg.
    let span = (hi - lo).max(0.02);
    let mid = 0.5 * (hi + lo);
    let (lo, hi) = (mid - 0.55 * span, mid + 0.55 * span);
    (lo, hi + headroom * (hi - lo))
}

/// The per-frame estimates of each angle against frame number, top `d_alpha`, bottom `d_beta`.
/// The per-frame values of the paper's extraction and its estimate are drawn only when the
/// paper's estimator ran, the exact (atan2) ones and the two-angle estimate only when the
/// two-angle estimator ran; a campaign that runs no estimator (per-frame extraction only, as
/// the paper's offset sweep) shows both extractions.
#[derive(Debug)]
pub struct Estimates<'a> {
    name: &'a str,
    rows: &'a PlotRows,
    show_paper: bool,
    show_exact: bool,
    paper_estimate: Option<(f64, f64)>,
    two_angle_estimate: Option<(f64, f64)>,
}

impl<'a> Estimates<'a> {
    /// The figure of campaign `name` with `summary`, over `rows`; `runs_estimators` is whether
    /// the scenario runs any estimator.
    pub fn new(
        name: &'a str,
        summary: &Summary,
        runs_estimators: bool,
        rows: &'a PlotRows,
    ) -> Self {
        let paper_estimate = summary.paper.map(|p| (p.d_alpha_deg, p.d_beta_deg));
        let two_angle_estimate = summary
            .two_angle
            .as_ref()
            .map(|p| (p.d_alpha_deg, p.d_beta_deg));
        Self {
            name,
            rows,
            show_paper: paper_estimate.is_some() || !runs_estimators,
            show_exact: two_angle_estimate.is_some() || !runs_estimators,
            paper_estimate,
            two_angle_estimate,
        }
    }

    /// Whether it shows anything: an extraction or an estimate.
    pub fn shows_anything(&self) -> bool {
        self.show_paper || self.show_exact
    }

    /// The shown per-frame values of one row.
    fn values(&self, angle: Angle, r: &FrameRecord) -> [Option<f64>; 2] {
        [
            angle.paper(r).filter(|_| self.show_paper),
            angle.exact(r).filter(|_| self.show_exact),
        ]
    }
}

impl Figure for Estimates<'_> {
    fn stem(&self) -> &'static str {
        "estimates"
    }
    fn size(&self) -> (u32, u32) {
        (1200, 1000)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let step = self.rows.step;
        let title = if step > 1 {
            format!(
                "{}: per-frame misalignment estimates (1 frame in {step} shown)",
                self.name
            )
        } else {
            format!("{}: per-frame misalignment estimates", self.name)
        };
        let root = root.titled(&title, text(TITLE_SIZE))?;
        let panels = root.split_evenly((2, 1));
        for (panel, angle) in panels.iter().zip([Angle::Alpha, Angle::Beta]) {
            self.draw_panel(panel, angle, step)?;
        }
        Ok(())
    }
}

impl Estimates<'_> {
    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        angle: Angle,
        step: u64,
    ) -> DrawResult<DB> {
        let sample = &self.rows.sample;
        let index = angle.index();
        let mut extent = Extent::default();
        if self.show_paper {
            extent.merge(&self.rows.paper[index]);
        }
        if self.show_exact {
            extent.merge(&self.rows.exact[index]);
        }
        // The centre is the median of the sample (of every row up to MAX_POINTS frames).
        let mut all: Vec<f64> = sample
            .iter()
            .filter_map(|r| {
                let [paper, exact] = self.values(angle, r);
                paper.or(exact)
            })
            .collect();
        let center = median(&mut all).unwrap_or(0.0);
        let keep = |v: &f64| (v - center).abs() <= OUTLIER_DEG;
        let sampled = sample.iter().flat_map(|r| self.values(angle, r)).flatten();
        // When every value of the campaign is within the threshold of the centre (the running
        // extremes say so), nothing is hidden and the range is the campaign's; otherwise the
        // hidden values are counted, and the range taken, over the sample.
        let every_value_kept = !extent.non_finite && keep(&extent.lo) && keep(&extent.hi);
        let (outliers, shown) = if every_value_kept {
            (0, extent.ends())
        } else {
            (
                sampled.clone().filter(|v| !keep(v)).count(),
                sampled.filter(keep).collect(),
            )
        };
        let mut lines = self
            .rows
            .injected
            .get(index)
            .map(Extent::ends)
            .unwrap_or_default();
        lines.extend(self.paper_estimate.map(|p| angle.pick(p)));
        lines.extend(self.two_angle_estimate.map(|p| angle.pick(p)));
        let (lo, hi) = padded_range(shown.into_iter(), &lines, 0.45);
        let n = self.rows.frames().max(2) as f64;
        let caption = match (self.show_paper, self.show_exact) {
            (true, true) => angle.caption().to_owned(),
            (true, false) => format!("{}: paper {}", angle.symbol(), angle.paper_method()),
            _ => format!("{}: exact atan2", angle.symbol()),
        };
        let caption = if outliers > 0 {
            format!(
                "{caption} ({outliers} {}values beyond {OUTLIER_DEG} deg of the median not shown)",
                if step > 1 { "sampled " } else { "" }
            )
        } else {
            caption
        };
        let mut chart = ChartBuilder::on(area)
            .caption(caption, text(CAPTION_SIZE))
            .margin(12)
            .margin_right(40)
            .x_label_area_size(48)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..n, lo..hi)?;
        let dec = decimals(hi - lo);
        chart
            .configure_mesh()
            .x_desc("frame number")
            .y_desc(format!("{} (deg)", angle.symbol()))
            .axis_desc_style(text(AXIS_DESC_SIZE))
            .label_style(text(LABEL_SIZE))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.dec$}"))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.08))
            .draw()?;
        let frames = sample.iter();
        let pts = |f: fn(Angle, &FrameRecord) -> Option<f64>| {
            frames
                .clone()
                .filter_map(move |r| f(angle, r).map(|v| (r.frame as f64, v)))
                .filter(|(_, v)| keep(v))
        };
        if self.show_paper {
            chart
                .draw_series(
                    pts(Angle::paper).map(|p| Circle::new(p, 3, BLUE_C.mix(0.7).filled())),
                )?
                .label(format!("paper per-frame {}′", angle.symbol()))
                .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE_C.filled()));
        }
        if self.show_exact {
            chart
                .draw_series(pts(Angle::exact).map(|p| Cross::new(p, 3, ORANGE_C.mix(0.8))))?
                .label(format!("exact per-frame {} (atan2)", angle.symbol()))
                .legend(|(x, y)| Cross::new((x + 10, y), 4, ORANGE_C));
        }
        // Through the sampled rows and the last row.
        let injected: Vec<(f64, f64)> = sample
            .iter()
            .chain(self.rows.last.as_ref())
            .filter_map(|r| angle.injected(r).map(|v| (r.frame as f64, v)))
            .collect();
        if !injected.is_empty() {
            chart
                .draw_series(LineSeries::new(injected, BLACK.stroke_width(2)))?
                .label(format!("injected {}", angle.symbol()))
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        }
        // The paper's line is drawn wider, so that it shows around the two-angle line when
        // the two agree.
        for (estimate, color, width, label) in [
            (
                self.paper_estimate,
                RED_C,
                5,
                "paper estimate (mean after filters)",
            ),
            (self.two_angle_estimate, GREEN_C, 2, "two-angle estimate"),
        ] {
            if let Some(e) = estimate {
                let v = angle.pick(e);
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, v), (n, v)],
                        10,
                        6,
                        color.stroke_width(width),
                    ))?
                    .label(format!("{label}: {v:.5} deg"))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], color.stroke_width(width))
                    });
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}
