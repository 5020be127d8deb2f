//! The rendering machinery every figure shares: the [`Figure`] trait (a figure drawn on any
//! plotters backend), rendering to SVG text ([`render_svg`]) and PNG bytes ([`render_png`]),
//! the bundled font, and the house style (text sizes, colours, legend box, tick decimals).
//!
//! Text needs a font, and plotters lays out every label with it, even for SVG. The font is
//! bundled: a subset of DejaVu Sans (`fonts/DejaVuSans-subset.ttf`, Bitstream Vera licence
//! beside it), registered with plotters' `ab_glyph` backend as `sans-serif` once per process.
//! Plots therefore render the same on any machine, with no system font installed.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

/// The bundled font: DejaVu Sans cut to Latin, Greek, arrows and mathematical operators.
pub const BUNDLED_FONT: &[u8] = include_bytes!("../fonts/DejaVuSans-subset.ttf");

/// The family name figures draw their text with.
pub const FONT: &str = "sans-serif";
/// Text size of a figure's title.
pub const TITLE_SIZE: u32 = 26;
/// Text size of a panel's caption.
pub const CAPTION_SIZE: u32 = 21;
/// Text size of tick labels and legends.
pub const LABEL_SIZE: u32 = 17;
/// Text size of axis descriptions.
pub const AXIS_DESC_SIZE: u32 = 19;

/// Blue (matplotlib's tab10).
pub const BLUE_C: RGBColor = RGBColor(31, 119, 180);
/// Orange.
pub const ORANGE_C: RGBColor = RGBColor(255, 127, 14);
/// Green.
pub const GREEN_C: RGBColor = RGBColor(44, 160, 44);
/// Red.
pub const RED_C: RGBColor = RGBColor(214, 39, 40);
/// Purple.
pub const PURPLE_C: RGBColor = RGBColor(148, 103, 189);
/// Grey.
pub const GREY_C: RGBColor = RGBColor(127, 127, 127);

/// The most points one series draws; longer series are thinned evenly (and the caption says
/// so), which keeps a 10^6-frame campaign's SVG small.
pub const MAX_POINTS: usize = 4000;

/// What drawing on backend `DB` returns.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// File stem: the figure is written as `<stem>.svg` and `<stem>.png`.
    fn stem(&self) -> &'static str;
    /// Width and height, pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the figure on `root`, which has [`Figure::size`].
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Why a figure could not be rendered.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RenderError {
    /// The font could not be registered.
    #[error("the bundled font could not be registered: {0}")]
    Font(String),
    /// Drawing failed.
    #[error("drawing {stem}: {message}")]
    Draw {
        /// The figure.
        stem: &'static str,
        /// What plotters said.
        message: String,
    },
    /// The plotting library panicked (caught: a figure never takes its caller down).
    #[error("drawing {stem}: the plotting library panicked")]
    Panicked {
        /// The figure.
        stem: &'static str,
    },
    /// The PNG encoder failed.
    #[error("encoding {stem}.png: {message}")]
    Png {
        /// The figure.
        stem: &'static str,
        /// What the encoder said.
        message: String,
    },
}

/// Registers the bundled font as [`FONT`] (once per process; later calls return the first
/// outcome).
pub fn register_bundled_font() -> Result<(), RenderError> {
    static REGISTERED: OnceLock<Result<(), RenderError>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, BUNDLED_FONT)
                .map_err(|_| RenderError::Font("not a TrueType font ab_glyph can read".into()))
        })
        .clone()
}

/// Runs a drawing, turning a panic inside plotters into an error.
fn guarded<T>(
    stem: &'static str,
    f: impl FnOnce() -> Result<T, RenderError>,
) -> Result<T, RenderError> {
    register_bundled_font()?;
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or(Err(RenderError::Panicked { stem }))
}

fn draw_error(stem: &'static str) -> impl Fn(&dyn std::fmt::Display) -> RenderError {
    move |e| RenderError::Draw {
        stem,
        message: e.to_string(),
    }
}

/// The figure as SVG text.
pub fn render_svg(figure: &impl Figure) -> Result<String, RenderError> {
    let stem = figure.stem();
    guarded(stem, || {
        let fail = draw_error(stem);
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, figure.size()).into_drawing_area();
            figure.draw(&root).map_err(|e| fail(&e))?;
            root.present().map_err(|e| fail(&e))?;
        }
        Ok(svg)
    })
}

/// The figure as PNG bytes (RGB, 8 bits).
pub fn render_png(figure: &impl Figure) -> Result<Vec<u8>, RenderError> {
    use image::ImageEncoder;
    let stem = figure.stem();
    guarded(stem, || {
        let fail = draw_error(stem);
        let (w, h) = figure.size();
        let mut pixels = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            figure.draw(&root).map_err(|e| fail(&e))?;
            root.present().map_err(|e| fail(&e))?;
        }
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&pixels, w, h, image::ExtendedColorType::Rgb8)
            .map_err(|e| RenderError::Png {
                stem,
                message: e.to_string(),
            })?;
        Ok(png)
    })
}

/// A figure rendered both ways; a rendering that failed is `None` with its warning.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    /// The figure's stem.
    pub stem: &'static str,
    /// `<stem>.svg`.
    pub svg: Option<String>,
    /// `<stem>.png`.
    pub png: Option<Vec<u8>>,
    /// Why a rendering failed, one line each.
    pub warnings: Vec<String>,
}

impl Rendered {
    /// The files to write: `(file name, bytes)` of each rendering that succeeded.
    pub fn files(&self) -> Vec<(String, Vec<u8>)> {
        let mut out = Vec::new();
        if let Some(svg) = &self.svg {
            out.push((format!("{}.svg", self.stem), svg.clone().into_bytes()));
        }
        if let Some(png) = &self.png {
            out.push((format!("{}.png", self.stem), png.clone()));
        }
        out
    }
}

/// Renders a figure as SVG and as PNG.
pub fn render(figure: &impl Figure) -> Rendered {
    let mut warnings = Vec::new();
    let svg = render_svg(figure)
        .map_err(|e| warnings.push(format!("warning: {}.svg not written: {e}", figure.stem())))
        .ok();
    let png = render_png(figure)
        .map_err(|e| warnings.push(format!("warning: {}.png not written: {e}", figure.stem())))
        .ok();
    Rendered {
        stem: figure.stem(),
        svg,
        png,
        warnings,
    }
}

/// The text style of the figures, at `size`.
pub fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// The legend box of every figure: label font, translucent white background, grey border.
pub fn draw_legend<'a, DB, CT>(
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

/// Every `stride`-th item, so that at most [`MAX_POINTS`] of `n` are drawn.
pub fn stride(n: usize) -> usize {
    n.div_ceil(MAX_POINTS).max(1)
}

/// Decimals for tick labels over a range of width `span`.
pub fn decimals(span: f64) -> usize {
    ((-(span / 5.0).log10()).ceil().max(0.0) as usize).min(9)
}

#[cfg(test)]
pub(crate) mod checks {
    //! What every rendered figure must be: a parsed SVG of its size with the expected texts, a
    //! PNG that decodes to its size and is not blank.

    /// The SVG parses as XML, is an `<svg>` of `size`, and its text holds `labels`; returns
    /// its texts.
    #[track_caller]
    pub(crate) fn check_svg(svg: &str, size: (u32, u32), labels: &[&str]) -> Vec<String> {
        let doc = roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("not XML: {e}"));
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg");
        assert_eq!(root.attribute("width"), Some(size.0.to_string().as_str()));
        assert_eq!(root.attribute("height"), Some(size.1.to_string().as_str()));
        let texts: Vec<String> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .map(str::to_owned)
            .collect();
        for label in labels {
            assert!(
                texts.iter().any(|t| t.contains(label)),
                "no text {label:?} among {texts:?}"
            );
        }
        texts
    }

    /// The PNG decodes to an image of `size` with more than 1,000 pixels that are not the white
    /// background (axes, text, points).
    #[track_caller]
    pub(crate) fn check_png(png: &[u8], size: (u32, u32)) {
        let img = image::load_from_memory_with_format(png, image::ImageFormat::Png)
            .unwrap_or_else(|e| panic!("PNG: {e}"))
            .to_rgb8();
        assert_eq!(img.dimensions(), size);
        let non_white = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
        assert!(non_white > 1000, "only {non_white} drawn pixels");
    }
}
