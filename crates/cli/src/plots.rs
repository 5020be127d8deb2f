//! A campaign's plots, as SVG and PNG (plotters): the per-frame estimates of each angle against
//! frame number (the paper's figures 2, 3, 5, 6, 7), K against the injected offset (figure 4),
//! a sky map of the pointings coloured by identification outcome, and identification success
//! against the number of stars in view.
//!
//! Text needs a font. plotters' `ttf` feature (font-kit, freetype) is not used; instead the first
//! TrueType file found in [`FONT_PATHS`] is registered with plotters' `ab_glyph` backend as
//! `sans-serif`, once per process. Without one, no plot is written and each plot gives a
//! warning line (plotters lays out every label with the font, even for SVG); nothing panics.
//!
//! Each figure is drawn once per backend into memory, then written atomically.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::prelude::*;

use boresight_sim::record::{
    CameraStatus, FALSE_BORESIGHT_ARCSEC, FALSE_ROTATION_ARCSEC, FrameRecord,
};
use boresight_sim::scenario::{Scenario, TruthSpec};
use boresight_sim::summary::Summary;

use crate::atomic;

/// System fonts tried in order; the first that exists and parses is used.
pub(crate) const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// The most points one series draws; longer campaigns are thinned evenly (and the caption says
/// so), which keeps a 10^6-frame campaign's SVG small.
const MAX_POINTS: usize = 4000;

/// Frames further than this from the median of a per-frame series are not drawn (the paper's
/// first filter uses the same 3 degree threshold); the caption counts them.
const OUTLIER_DEG: f64 = 3.0;

pub(crate) const FONT: &str = "sans-serif";
pub(crate) const TITLE_SIZE: u32 = 26;
pub(crate) const CAPTION_SIZE: u32 = 21;
pub(crate) const LABEL_SIZE: u32 = 17;
pub(crate) const AXIS_DESC_SIZE: u32 = 19;

pub(crate) const BLUE_C: RGBColor = RGBColor(31, 119, 180);
pub(crate) const ORANGE_C: RGBColor = RGBColor(255, 127, 14);
pub(crate) const GREEN_C: RGBColor = RGBColor(44, 160, 44);
pub(crate) const RED_C: RGBColor = RGBColor(214, 39, 40);
pub(crate) const PURPLE_C: RGBColor = RGBColor(148, 103, 189);
pub(crate) const GREY_C: RGBColor = RGBColor(127, 127, 127);

/// The font registered for plotting, if any: the path it came from.
pub(crate) fn font() -> Option<&'static Path> {
    static FONT_PATH: OnceLock<Option<PathBuf>> = OnceLock::new();
    FONT_PATH
        .get_or_init(|| {
            FONT_PATHS.iter().map(Path::new).find_map(|path| {
                let bytes = std::fs::read(path).ok()?;
                // plotters keeps fonts for the life of the process: leak the bytes once.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font(FONT, FontStyle::Normal, bytes).ok()?;
                Some(path.to_path_buf())
            })
        })
        .as_deref()
}

/// One plot of a campaign, as written (or not) by [`write_plots`].
#[derive(Debug, Clone)]
pub(crate) struct PlotFile {
    /// File stem: `<stem>.svg`, `<stem>.png`.
    pub(crate) stem: &'static str,
    /// What it shows.
    pub(crate) title: &'static str,
    /// How to read it, one or two sentences.
    pub(crate) how_to_read: &'static str,
    /// Whether the SVG and the PNG were written.
    pub(crate) svg: bool,
    pub(crate) png: bool,
}

/// The plots written for a campaign and the warnings met.
#[derive(Debug, Clone, Default)]
pub(crate) struct Plots {
    pub(crate) files: Vec<PlotFile>,
    pub(crate) warnings: Vec<String>,
}

/// How to read each plot, for the report and `docs/reproduction.md`: `(stem, title, reading)`.
pub(crate) const PLOT_GUIDE: &[(&str, &str, &str)] = &[
    (
        "estimates",
        "Per-frame estimates of each angle against frame number (paper figures 2, 3, 5, 6, 7)",
        "Top Δα, bottom Δβ. Blue dots: the paper's per-frame arccos T(1,1) / arcsin T(3,2); \
         orange: the exact atan2 extraction; black line: the injected value; dashed lines: the \
         campaign estimates. Dots on the black line mean the extraction is exact; a uniform \
         offset of the dots from it is a bias no averaging removes.",
    ),
    (
        "sweep_k",
        "K against the injected offset (paper figure 4)",
        "|K| = |estimate - injected| / injected per frame, on a log scale, for the paper's \
         extraction (blue) and the exact atan2 one (orange). Values near 1e-16 are rounding; a \
         rise toward small offsets is arccos losing precision near cos = 1.",
    ),
    (
        "sky",
        "Sky map of the camera pointings, coloured by identification outcome",
        "Plate carrée, right ascension increasing to the left, declination up. Each dot is one \
         frame's true boresight; its colour says whether the camera attitude was known, solved, \
         wrong (false solution) or not obtained, and why.",
    ),
    (
        "identification",
        "Identification success against the number of stars in view",
        "Bars (right axis): frames with that many catalogue stars in the field. Lines (left \
         axis): the fraction of those frames that were solved, and that were solved wrongly. \
         Frames with fewer than 3 stars cannot be solved lost in space.",
    ),
];

fn guide(stem: &'static str) -> (&'static str, &'static str) {
    PLOT_GUIDE
        .iter()
        .find(|(s, _, _)| *s == stem)
        .map(|(_, t, h)| (*t, *h))
        .unwrap_or(("", ""))
}

pub(crate) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that can be drawn on any plotters backend.
pub(crate) trait Figure {
    fn stem(&self) -> &'static str;
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// The legend box of every figure: label font, translucent white background, grey border.
pub(crate) fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> DrawResult<DB>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font(text(LABEL_SIZE))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK.mix(0.4))
        .draw()?;
    Ok(())
}

/// Writes the campaign's plots into `dir`. Failures to draw are warnings (the campaign's data
/// is already on disk); failures to write a file are errors.
pub(crate) fn write_plots(
    dir: &Path,
    scenario: &Scenario,
    summary: &Summary,
    rows: &PlotRows,
) -> anyhow::Result<Plots> {
    let mut plots = Plots::default();
    let name = scenario.name.as_str();
    let estimates = Estimates::new(name, summary, rows);
    write_figure(dir, &estimates, &mut plots)?;
    if matches!(scenario.truth, TruthSpec::PaperSweep { .. }) {
        write_figure(dir, &SweepK::new(name, rows), &mut plots)?;
    }
    write_figure(dir, &SkyMap::new(name, rows), &mut plots)?;
    if rows.any_not_known {
        write_figure(dir, &Identification::new(name, summary), &mut plots)?;
    }
    Ok(plots)
}

// ----- the rows the plots draw -------------------------------------------------------------

/// Running minimum and maximum of the finite values seen, and whether any was not finite.
#[derive(Debug, Clone, Copy)]
struct Extent {
    lo: f64,
    hi: f64,
    non_finite: bool,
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
    fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        } else {
            self.non_finite = true;
        }
    }
    /// The extremes seen, as a list (empty when none).
    fn ends(&self) -> Vec<f64> {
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
pub(crate) struct PlotRows {
    step: u64,
    seen: u64,
    sample: Vec<FrameRecord>,
    /// The last row when it is not in the sample (the injected line ends there).
    last: Option<FrameRecord>,
    outcomes: [u64; OUTCOMES.len()],
    any_not_known: bool,
    /// Per angle (alpha, beta): the per-frame paper and exact values.
    values: [Extent; 2],
    /// Per angle: the injected values.
    injected: [Extent; 2],
}

impl PlotRows {
    /// For a campaign of `frames` rows.
    pub(crate) fn new(frames: u64) -> Self {
        let step = stride(usize::try_from(frames).unwrap_or(usize::MAX)) as u64;
        Self {
            step,
            seen: 0,
            sample: Vec::with_capacity(frames.div_ceil(step).min(MAX_POINTS as u64 + 1) as usize),
            last: None,
            outcomes: [0; OUTCOMES.len()],
            any_not_known: false,
            values: [Extent::default(); 2],
            injected: [Extent::default(); 2],
        }
    }

    /// Adds the next row.
    pub(crate) fn push(&mut self, r: &FrameRecord) {
        if let Some(count) = self.outcomes.get_mut(outcome(r)) {
            *count += 1;
        }
        self.any_not_known |= r.status != CameraStatus::Known;
        for (k, angle) in [Angle::Alpha, Angle::Beta].into_iter().enumerate() {
            for v in [angle.paper(r), angle.exact(r)].into_iter().flatten() {
                self.values[k].add(v);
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
    fn frames(&self) -> u64 {
        self.seen
    }

    /// Rows in the sample.
    #[cfg(test)]
    pub(crate) fn sample_len(&self) -> usize {
        self.sample.len()
    }

    /// Frame numbers of the sampled rows.
    #[cfg(test)]
    pub(crate) fn sample_frames(&self) -> impl Iterator<Item = u64> + '_ {
        self.sample.iter().map(|r| r.frame)
    }
}

pub(crate) fn write_figure(
    dir: &Path,
    figure: &impl Figure,
    plots: &mut Plots,
) -> anyhow::Result<()> {
    let stem = figure.stem();
    let (title, how_to_read) = guide(stem);
    let mut file = PlotFile {
        stem,
        title,
        how_to_read,
        svg: false,
        png: false,
    };
    if font().is_none() {
        plots.warnings.push(format!(
            "warning: {stem}: no font found (tried {}); plots skipped. Install fonts-dejavu-core.",
            FONT_PATHS.join(", ")
        ));
        plots.files.push(file);
        return Ok(());
    }
    match render_svg(figure) {
        Ok(svg) => {
            atomic::write(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
            file.svg = true;
        }
        Err(e) => plots
            .warnings
            .push(format!("warning: {stem}.svg not written: {e}")),
    }
    match render_png(figure) {
        Ok(png) => {
            atomic::write(&dir.join(format!("{stem}.png")), &png)?;
            file.png = true;
        }
        Err(e) => plots
            .warnings
            .push(format!("warning: {stem}.png not written: {e}")),
    }
    plots.files.push(file);
    Ok(())
}

/// Runs a drawing, turning a panic inside plotters into an error: a plot must never take the
/// campaign down with it.
fn guarded<T>(f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or_else(|_| Err(anyhow!("the plotting library panicked")))
}

fn render_svg(figure: &impl Figure) -> anyhow::Result<String> {
    guarded(|| {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, figure.size()).into_drawing_area();
            figure.draw(&root).map_err(|e| anyhow!("{e}"))?;
            root.present().map_err(|e| anyhow!("{e}"))?;
        }
        Ok(svg)
    })
}

fn render_png(figure: &impl Figure) -> anyhow::Result<Vec<u8>> {
    use image::ImageEncoder;
    guarded(|| {
        let (w, h) = figure.size();
        let mut pixels = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            figure.draw(&root).map_err(|e| anyhow!("{e}"))?;
            root.present().map_err(|e| anyhow!("{e}"))?;
        }
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&pixels, w, h, image::ExtendedColorType::Rgb8)
            .map_err(|e| anyhow!("encoding PNG: {e}"))?;
        Ok(png)
    })
}

pub(crate) fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Every `stride`-th item, so that at most [`MAX_POINTS`] are drawn.
pub(crate) fn stride(n: usize) -> usize {
    n.div_ceil(MAX_POINTS).max(1)
}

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

/// Decimals for tick labels over a range of width `span`.
pub(crate) fn decimals(span: f64) -> usize {
    ((-(span / 5.0).log10()).ceil().max(0.0) as usize).min(9)
}

// ----- per-frame estimates -----------------------------------------------------------------

struct Estimates<'a> {
    name: &'a str,
    rows: &'a PlotRows,
    paper_estimate: Option<(f64, f64)>,
    two_angle_estimate: Option<(f64, f64)>,
}

impl<'a> Estimates<'a> {
    fn new(name: &'a str, summary: &Summary, rows: &'a PlotRows) -> Self {
        Self {
            name,
            rows,
            paper_estimate: summary.paper.map(|p| (p.d_alpha_deg, p.d_beta_deg)),
            two_angle_estimate: summary.two_angle.map(|p| (p.d_alpha_deg, p.d_beta_deg)),
        }
    }
}

/// Which angle a panel shows.
#[derive(Clone, Copy)]
enum Angle {
    Alpha,
    Beta,
}

impl Angle {
    fn pick(self, pair: (f64, f64)) -> f64 {
        match self {
            Angle::Alpha => pair.0,
            Angle::Beta => pair.1,
        }
    }
    fn paper(self, r: &FrameRecord) -> Option<f64> {
        match self {
            Angle::Alpha => r.paper_d_alpha_deg,
            Angle::Beta => r.paper_d_beta_deg,
        }
    }
    fn exact(self, r: &FrameRecord) -> Option<f64> {
        match self {
            Angle::Alpha => r.exact_d_alpha_deg,
            Angle::Beta => r.exact_d_beta_deg,
        }
    }
    fn injected(self, r: &FrameRecord) -> Option<f64> {
        match self {
            Angle::Alpha => r.injected_d_alpha_deg,
            Angle::Beta => r.injected_d_beta_deg,
        }
    }
    fn symbol(self) -> &'static str {
        match self {
            Angle::Alpha => "Δα",
            Angle::Beta => "Δβ",
        }
    }
    fn caption(self) -> &'static str {
        match self {
            Angle::Alpha => "Δα, about the outer (y) axis: paper arccos T(1,1) vs exact atan2",
            Angle::Beta => "Δβ, about the inner (x) axis: paper arcsin T(3,2) vs exact atan2",
        }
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
        let index = match angle {
            Angle::Alpha => 0,
            Angle::Beta => 1,
        };
        let extent = self.rows.values.get(index).copied().unwrap_or_default();
        // The centre is the median of the sample (of every row up to MAX_POINTS frames).
        let mut all: Vec<f64> = sample
            .iter()
            .filter_map(|r| angle.paper(r).or(angle.exact(r)))
            .collect();
        let center = median(&mut all).unwrap_or(0.0);
        let keep = |v: &f64| (v - center).abs() <= OUTLIER_DEG;
        let sampled = sample
            .iter()
            .flat_map(|r| [angle.paper(r), angle.exact(r)])
            .flatten();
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
        let caption = if outliers > 0 {
            format!(
                "{} ({outliers} {}values beyond {OUTLIER_DEG} deg of the median not shown)",
                angle.caption(),
                if step > 1 { "sampled " } else { "" }
            )
        } else {
            angle.caption().to_owned()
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
        chart
            .draw_series(pts(Angle::paper).map(|p| Circle::new(p, 3, BLUE_C.mix(0.7).filled())))?
            .label(format!("paper per-frame {}′", angle.symbol()))
            .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE_C.filled()));
        chart
            .draw_series(pts(Angle::exact).map(|p| Cross::new(p, 3, ORANGE_C.mix(0.8))))?
            .label(format!("exact per-frame {} (atan2)", angle.symbol()))
            .legend(|(x, y)| Cross::new((x + 10, y), 4, ORANGE_C));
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

// ----- K against the injected offset (figure 4) --------------------------------------------

/// The floor at which |K| = 0 is drawn on the log axis.
const K_FLOOR: f64 = 1e-17;

struct SweepK<'a> {
    name: &'a str,
    rows: &'a PlotRows,
}

impl<'a> SweepK<'a> {
    fn new(name: &'a str, rows: &'a PlotRows) -> Self {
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

// ----- sky map -----------------------------------------------------------------------------

/// Identification outcome classes of the sky map, in legend order.
const OUTCOMES: &[(&str, RGBColor)] = &[
    ("known (assumed)", BLUE_C),
    ("solved", GREEN_C),
    ("false solution", RED_C),
    ("too few stars", GREY_C),
    ("no match", ORANGE_C),
    ("ambiguous", PURPLE_C),
];

fn outcome(r: &FrameRecord) -> usize {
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

struct SkyMap<'a> {
    name: &'a str,
    rows: &'a PlotRows,
}

impl<'a> SkyMap<'a> {
    fn new(name: &'a str, rows: &'a PlotRows) -> Self {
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

// ----- identification against stars in view -----------------------------------------------

struct Identification<'a> {
    name: &'a str,
    /// `(stars in view, frames, solved, false solutions)`.
    rows: Vec<(u32, u64, u64, u64)>,
}

impl<'a> Identification<'a> {
    fn new(name: &'a str, summary: &Summary) -> Self {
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
