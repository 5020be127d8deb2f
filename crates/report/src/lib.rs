//! Reports and figures of boresight campaigns and calibrations, returned as text and bytes.
//!
//! Presentation is a library: this crate formats, the `boresight` command writes. Nothing here
//! opens a file; the font the figures need is bundled ([`BUNDLED_FONT`]).
//!
//! - **Campaigns.** [`CampaignOutputs`] is fed a campaign's rows one at a time (it wraps the
//!   summary builder of `boresight-sim` and keeps a bounded sample for the figures);
//!   [`CampaignOutputs::finish`] returns a [`CampaignReport`]: `summary.json`, `summary.ron`,
//!   the figures as SVG and PNG, `report.md`, and the campaign's lines of the console table
//!   ([`summary_header`]).
//! - **The paper.** [`PAPER`] holds the paper's reported figures; [`comparison_row`] is the
//!   rule that says whether ours agrees; [`reproduction_text`] is `docs/reproduction.md`.
//! - **Calibrations.** [`calibration_outputs`] returns a calibration's `report.md` and its
//!   figures, [`calibration_summary`] its console summary.
//! - **Figures.** Every figure is a [`Figure`] (a stem, a size and a `draw` on any plotters
//!   backend), rendered with [`render_svg`] / [`render_png`] (or both, [`render`]); they are
//!   in [`figures`].
//!
//! ## One result type
//!
//! An estimator's outcome reaches the reports by two paths: a campaign's
//! `boresight_sim::summary::Summary` (its `PaperSummary`, `TwoAngleSummary`, `FullSummary`,
//! computed against the injected truth and serialised as `summary.json`) and a calibration's
//! `boresight_telemetry::calibrate::CalibrationRun` (whose file is the calibration file). Both
//! convert into one report-side view, [`EstimatorResult`] (parameters in arcsec, 1-sigma,
//! injected truth when known, z-score), with `From` / [`EstimatorResult::from_summary`]. The
//! view lives here rather than in `boresight-calib` because it is what the reports need, not
//! what the estimators compute: the two producers keep their own types, whose serialised
//! forms (`summary.json`, `calibration.ron`) are file formats that must not change with the
//! presentation, and neither producer needs to depend on the other. One report section
//! ([`parameters_table`], [`estimator_line`]) and one figure ([`figures::ParametersFigure`])
//! take the view, so a campaign and a calibration show an estimator's outcome the same way.

#![deny(missing_docs)]

mod calibration;
mod campaign;
mod campaign_report;
mod figure;
pub mod figures;
mod monte_carlo;
mod paper;
mod reproduction;
mod result;
mod rows;
mod section;
mod text;

pub use calibration::{
    CalibrationReport, CalibrationReportError, calibration_outputs, calibration_summary,
};
pub use campaign::{
    CampaignError, CampaignOutputs, CampaignReport, OutputFile, summary_header, summary_line,
};
pub use campaign_report::{PlotFile, campaign_report};
pub use figure::{
    AXIS_DESC_SIZE, BLUE_C, BUNDLED_FONT, CAPTION_SIZE, DrawResult, FONT, Figure, GREEN_C, GREY_C,
    LABEL_SIZE, MAX_POINTS, ORANGE_C, PURPLE_C, RED_C, RenderError, Rendered, TITLE_SIZE, decimals,
    draw_legend, register_bundled_font, render, render_png, render_svg, stride, text,
};
pub use monte_carlo::{HONEST_COVERAGE, monte_carlo_report, sigma_verdict};
pub use paper::{Metric, PAPER, PaperFigure, PaperSection, paper_section};
pub use reproduction::{COMPARISON_HEADER, comparison_row, reproduction_text};
pub use result::{Estimator, EstimatorResult, ParameterEstimate};
pub use rows::PlotRows;
pub use section::{estimator_line, parameters_table};
