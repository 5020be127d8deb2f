//! Every figure, one module each. Each is a [`crate::Figure`]: rendered to SVG text or PNG bytes
//! with [`crate::render_svg`] / [`crate::render_png`], never written here.

mod errors;
mod estimates;
mod identification;
mod parameters;
mod residuals;
mod sigma_check;
mod sky;
mod sweep_k;

pub use errors::PredictionErrors;
pub use estimates::Estimates;
pub use identification::Identification;
pub use parameters::ParametersFigure;
pub use residuals::{Against, Histogram, OrbitPhase};
pub use sigma_check::{HONEST_BAND, SigmaCheck};
pub use sky::SkyMap;
pub use sweep_k::SweepK;

pub(crate) use residuals::PLOTS as RESIDUAL_PLOTS;

/// How to read each plot, for the report and `docs/reproduction.md`: `(stem, title, reading)`.
pub const PLOT_GUIDE: &[(&str, &str, &str)] = &[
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
    (
        "parameters",
        "Every estimator's parameters against the injected truth",
        "One panel per estimator that ran: each parameter's estimate minus the injected value \
         (arcsec; the estimate itself where no truth is known) with a 1-sigma bar. A bar that \
         misses the zero line by more than about twice its length is a bias, not noise.",
    ),
];

pub(crate) fn guide(stem: &'static str) -> (&'static str, &'static str) {
    PLOT_GUIDE
        .iter()
        .find(|(s, _, _)| *s == stem)
        .map(|(_, t, h)| (*t, *h))
        .unwrap_or(("", ""))
}
