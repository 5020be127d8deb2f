//! A campaign's outputs besides `frames.csv`, as bytes: `summary.json`, `summary.ron`, the
//! figures, `report.md`, and its lines of the console summary table. [`CampaignOutputs`] is fed
//! the rows one at a time and [`CampaignOutputs::finish`] returns a [`CampaignReport`]; the
//! caller writes its files.

use boresight_calib::Storage;
use boresight_sim::record::FrameRecord;
use boresight_sim::scenario::{Scenario, TruthSpec};
use boresight_sim::summary::{Summary, SummaryBuilder};

use crate::campaign_report::{PlotFile, campaign_report};
use crate::figure::{Rendered, render};
use crate::figures::{Estimates, Identification, ParametersFigure, SkyMap, SweepK, guide};
use crate::result::EstimatorResult;
use crate::rows::PlotRows;
use crate::section::estimator_line;

/// Why a campaign's outputs could not be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CampaignError {
    /// The scenario's mounts are not rotations.
    #[error("{field}: {message}")]
    Mounts {
        /// The scenario field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The summary could not be serialised.
    #[error("summary to {format}: {message}")]
    Serialize {
        /// `JSON` or `RON`.
        format: &'static str,
        /// What the serialiser said.
        message: String,
    },
}

/// What a campaign's outputs need of its rows, gathered one row at a time (in frame order):
/// the summary's running counts and calibration observations ([`SummaryBuilder`]) and the
/// figures' bounded sample ([`PlotRows`]). The rows themselves are not kept.
#[derive(Debug)]
pub struct CampaignOutputs {
    summary: SummaryBuilder,
    plots: PlotRows,
}

/// A file to write: its name in the campaign folder and its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputFile {
    /// File name, e.g. `report.md`.
    pub name: String,
    /// Its content.
    pub bytes: Vec<u8>,
}

/// A finished campaign's outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignReport {
    /// The summary.
    pub summary: Summary,
    /// `summary.json`, `summary.ron`, the figures (SVG, PNG) and `report.md`, in that order.
    pub files: Vec<OutputFile>,
    /// Warnings for the console (figures not rendered, rows that are not observations).
    pub warnings: Vec<String>,
    /// The campaign's line of the summary table ([`summary_header`]).
    pub line: String,
    /// One line per estimator that ran: estimate, 1-sigma, injected value, z-score.
    pub estimator_lines: Vec<String>,
}

impl CampaignReport {
    /// The file named `name`, if made.
    pub fn file(&self, name: &str) -> Option<&[u8]> {
        self.files
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.bytes.as_slice())
    }
}

impl CampaignOutputs {
    /// For `scenario`'s rows, the estimators' prepared frames in `storage`.
    pub fn new(scenario: &Scenario, storage: &Storage) -> Result<Self, CampaignError> {
        let mounts = boresight_sim::truth::mounts(&scenario.mounts).map_err(|(field, e)| {
            CampaignError::Mounts {
                field: field.to_string(),
                message: e.to_string(),
            }
        })?;
        Ok(Self {
            summary: SummaryBuilder::new(scenario, &mounts, storage),
            plots: PlotRows::new(scenario.frames.get()),
        })
    }

    /// The outputs of rows held in memory (a campaign streams its rows instead; the outputs
    /// are the same).
    pub fn of_rows(
        scenario: &Scenario,
        records: &[FrameRecord],
    ) -> Result<CampaignReport, CampaignError> {
        let mut outputs = Self::new(scenario, &Storage::memory())?;
        for r in records {
            outputs.push(r);
        }
        outputs.finish(scenario)
    }

    /// Adds the next row.
    pub fn push(&mut self, r: &FrameRecord) {
        self.summary.push(r);
        self.plots.push(r);
    }

    /// Rows pushed so far.
    pub fn frames(&self) -> u64 {
        self.summary.frames()
    }

    /// Runs the estimators and makes every output.
    pub fn finish(self, scenario: &Scenario) -> Result<CampaignReport, CampaignError> {
        let summary = self.summary.finish(scenario);
        let ser = |format: &'static str| {
            move |e: &dyn std::fmt::Display| CampaignError::Serialize {
                format,
                message: e.to_string(),
            }
        };
        let json = serde_json::to_string_pretty(&summary).map_err(|e| ser("JSON")(&e))?;
        let ron = ron::ser::to_string_pretty(&summary, ron::ser::PrettyConfig::default())
            .map_err(|e| ser("RON")(&e))?;
        let mut files = vec![
            OutputFile {
                name: "summary.json".into(),
                bytes: format!("{json}\n").into_bytes(),
            },
            OutputFile {
                name: "summary.ron".into(),
                bytes: format!("{ron}\n").into_bytes(),
            },
        ];
        let mut warnings = Vec::new();
        let mut plots = Vec::new();
        let results = EstimatorResult::from_summary(&summary);
        {
            let mut add = |r: Rendered| {
                let (title, how_to_read) = guide(r.stem);
                plots.push(PlotFile {
                    stem: r.stem,
                    title,
                    how_to_read,
                    svg: r.svg.is_some(),
                    png: r.png.is_some(),
                });
                warnings.extend(r.warnings.iter().cloned());
                files.extend(
                    r.files()
                        .into_iter()
                        .map(|(name, bytes)| OutputFile { name, bytes }),
                );
            };
            let name = scenario.name.as_str();
            let estimates =
                Estimates::new(name, &summary, !scenario.estimators.is_empty(), &self.plots);
            if estimates.shows_anything() {
                add(render(&estimates));
            }
            if matches!(scenario.truth, TruthSpec::PaperSweep { .. }) {
                add(render(&SweepK::new(name, &self.plots)));
            }
            add(render(&SkyMap::new(name, &self.plots)));
            if self.plots.any_not_known {
                add(render(&Identification::new(name, &summary)));
            }
            if !results.is_empty() {
                let title = format!("{name}: every estimator against the injected truth");
                let figure = ParametersFigure::new(&title, &results);
                add(render(&figure));
            }
        }
        let report = campaign_report(scenario, &summary, &plots, &warnings);
        if summary.rows_not_observations > 0 {
            warnings.push(format!(
                "warning: {} rows are not calibration observations (first: {}); the estimators ran without them",
                summary.rows_not_observations,
                summary.first_row_not_observation.as_deref().unwrap_or("-")
            ));
        }
        files.push(OutputFile {
            name: "report.md".into(),
            bytes: report.into_bytes(),
        });
        let mut estimator_lines: Vec<String> = results.iter().map(estimator_line).collect();
        if let Some(note) = time_model_note(scenario).filter(|_| !results.is_empty()) {
            estimator_lines.push(format!("  ({note})"));
        }
        Ok(CampaignReport {
            line: summary_line(&summary),
            estimator_lines,
            summary,
            files,
            warnings,
        })
    }
}

/// For a scenario with sensors on their own clocks (a `time` section), what the campaign's
/// estimators leave out: they take each frame's tracker, encoders and camera at one instant,
/// so latency, aberration and breathing are not in their models and their z-scores measure
/// those effects. `None` for a scenario without time.
pub(crate) fn time_model_note(scenario: &Scenario) -> Option<&'static str> {
    scenario.time.as_ref().map(|_| {
        "these fits take each frame at one instant, with no latency, aberration or breathing \
         terms, which this scenario simulates: their z-scores measure those effects, not the \
         estimators; calibrate the exported streams (`--export-telemetry DIR`, then `boresight \
         calibrate --tracker ... --camera ...`) for the time model"
    })
}

/// The header of the summary table.
pub fn summary_header() -> String {
    format!(
        "{:<14} {:>8} {:>9} {:>6} {:>24} {:>24} {:>22}",
        "campaign",
        "frames",
        "attitude",
        "false",
        "paper d_alpha/d_beta",
        "two-angle d_a/d_b",
        "paper K1 / K2"
    )
}

fn fmt_pair(v: Option<(f64, f64)>) -> String {
    v.map(|(a, b)| format!("{a:.5} / {b:.5} deg"))
        .unwrap_or_else(|| "-".to_owned())
}

/// A campaign's line of the summary table.
pub fn summary_line(summary: &Summary) -> String {
    let k = summary
        .paper
        .map(|p| {
            format!(
                "{} / {}",
                p.k1_signed.map_or("-".into(), |k| format!("{k:+.2e}")),
                p.k2_signed.map_or("-".into(), |k| format!("{k:+.2e}"))
            )
        })
        .unwrap_or_else(|| "-".to_owned());
    format!(
        "{:<14} {:>8} {:>9} {:>6} {:>24} {:>24} {:>22}",
        summary.name,
        summary.frames,
        summary.with_attitude,
        summary.false_solutions,
        fmt_pair(summary.paper.map(|p| (p.d_alpha_deg, p.d_beta_deg))),
        fmt_pair(
            summary
                .two_angle
                .as_ref()
                .map(|p| (p.d_alpha_deg, p.d_beta_deg))
        ),
        k
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    use boresight_sim::pipeline::Campaign;
    use boresight_sim::record::CameraStatus;
    use boresight_sim::scenario::FrameCount;

    use crate::figure::checks::{check_png, check_svg};
    use crate::paper::PAPER;
    use crate::reproduction::reproduction_text;

    fn preset(name: &str, frames: u64) -> Scenario {
        let text = boresight_sim::preset(name).unwrap();
        let mut s = Scenario::parse(text, name).unwrap();
        s.frames = FrameCount::new(frames).unwrap();
        s
    }

    /// `beyond` (the full chain truth, random attitudes and gimbal angles) with the camera
    /// attitude known to 1 arcsec instead of identified, so that no sky is needed, running
    /// only `estimators`.
    fn beyond_known(frames: u64, estimators: &str) -> Scenario {
        let (_, text) = boresight_sim::PRESETS
            .iter()
            .find(|(file, _)| *file == "beyond.ron")
            .unwrap();
        let text = text
            .replace(
                "camera_attitude: LostInSpace",
                "camera_attitude: Known(noise_arcsec: (1.0, 1.0, 1.0))",
            )
            .replace("estimators: [Paper, TwoAngle, Full]", estimators);
        assert!(text.contains(estimators), "the preset changed");
        let mut s = Scenario::parse(&text, "beyond-known").unwrap();
        s.frames = FrameCount::new(frames).unwrap();
        s
    }

    fn run(scenario: &Scenario) -> Vec<FrameRecord> {
        // Known camera attitudes: no sky needed.
        let c = Campaign::new(scenario.clone(), None).unwrap();
        let mut scratch = c.scratch().unwrap();
        (0..scenario.frames.get())
            .map(|i| c.run_frame(i, &mut scratch))
            .collect()
    }

    fn text(report: &CampaignReport, name: &str) -> String {
        let bytes = report
            .file(name)
            .unwrap_or_else(|| panic!("no {name} among {:?}", names(report)));
        String::from_utf8(bytes.to_vec()).unwrap()
    }

    fn names(report: &CampaignReport) -> Vec<&str> {
        report.files.iter().map(|f| f.name.as_str()).collect()
    }

    /// On `beyond-time` (a time section: latency, aberration, breathing) the console's
    /// estimator lines and report.md say that the campaign's fits have no time terms; on
    /// `beyond` (no time section) neither does.
    #[test]
    fn a_time_scenario_labels_its_fits_as_without_time_terms() {
        let (_, text) = boresight_sim::PRESETS
            .iter()
            .find(|(file, _)| *file == "beyond-time.ron")
            .unwrap();
        let text = text.replace(
            "camera_attitude: LostInSpace",
            "camera_attitude: Known(noise_arcsec: (1.0, 1.0, 1.0))",
        );
        let mut timed = Scenario::parse(&text, "beyond-time").unwrap();
        timed.frames = FrameCount::new(400).unwrap();
        let plain = beyond_known(400, "estimators: [Full]");
        for (scenario, labelled) in [(&timed, true), (&plain, false)] {
            let out = CampaignOutputs::of_rows(scenario, &run(scenario)).unwrap();
            let last = out.estimator_lines.last().cloned().unwrap_or_default();
            let says = |t: &str| t.contains("no latency, aberration or breathing terms");
            assert_eq!(says(&last), labelled, "{:?}", out.estimator_lines);
            assert_eq!(says(&text_of(&out, "report.md")), labelled);
            // The estimator lines are still there, the note after them.
            assert!(out.estimator_lines.len() > usize::from(labelled));
        }
    }

    fn text_of(report: &CampaignReport, name: &str) -> String {
        text(report, name).replace('\n', " ")
    }

    #[test]
    fn noise_free_campaign_writes_report_and_plots() {
        let scenario = preset("paper-3.1.1", 300);
        let out = CampaignOutputs::of_rows(&scenario, &run(&scenario)).unwrap();
        assert!(out.line.starts_with("paper-3.1.1"), "{}", out.line);
        let summary: Summary = serde_json::from_str(&text(&out, "summary.json")).unwrap();
        assert_eq!(summary.frames, 300);
        let report = text(&out, "report.md");
        assert!(report.contains("Reproduces section 3.1.1"), "{report}");
        assert!(report.contains("gimbal scans the full sky"), "{report}");
        // The paper's K1 = 0 beside ours, and ours agrees: noise-free, the paper's estimator is
        // exact to rounding (ZERO_TOL = 1e-4 is far above it).
        let k1 = report
            .lines()
            .find(|l| l.starts_with("| K1 | 0 |"))
            .unwrap_or_else(|| panic!("no K1 row in\n{report}"));
        assert!(k1.contains("| yes"), "{k1}");
        assert!(
            report.contains("| injected | 0.750000 | 1.000000 |"),
            "{report}"
        );
        // The bundled font: every figure is rendered, whatever fonts the machine has.
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
        check_svg(
            &text(&out, "estimates.svg"),
            (1200, 1000),
            &["frame number", "Δα (deg)", "Δβ (deg)", "injected Δα"],
        );
        check_png(out.file("estimates.png").unwrap(), (1200, 1000));
        check_svg(
            &text(&out, "sky.svg"),
            (1300, 760),
            &[
                "declination (deg)",
                "right ascension",
                "known (assumed): 300",
            ],
        );
        check_png(out.file("sky.png").unwrap(), (1300, 760));
        assert!(
            report.contains("[svg](estimates.svg), [png](estimates.png)"),
            "{report}"
        );
        // Known camera attitudes: no identification plot, and the report says why.
        assert!(out.file("identification.svg").is_none());
        assert!(report.contains("No identification plot"), "{report}");
        // 3.1.1 runs the full model too: its section is there, each parameter with its truth.
        assert!(report.contains("**the full chain model**"), "{report}");
        assert!(report.contains("| base_x |"), "{report}");
    }

    /// The fix of issue 14: a campaign that runs only the full model reports it (estimate,
    /// sigma, injected truth, z) in `report.md` and the console, and draws no estimator that
    /// did not run.
    #[test]
    fn a_full_model_only_campaign_reports_the_full_model() {
        let scenario = beyond_known(400, "estimators: [Full]");
        let out = CampaignOutputs::of_rows(&scenario, &run(&scenario)).unwrap();
        let full = out
            .summary
            .full
            .as_ref()
            .unwrap_or_else(|| panic!("{:?}", out.summary.estimator_errors));
        let truth = full.truth_arcsec.unwrap();
        let report = text(&out, "report.md");
        assert!(!report.contains("No estimator ran"), "{report}");
        assert!(report.contains("**the full chain model**"), "{report}");
        // Every parameter's row: estimate, sigma, the injected (folded) truth, z. With 400
        // frames at 1-2 arcsec noise each estimate is within 5 of its sigmas of the truth (a
        // correct fit and covariance; 5 sigma leaves room for 7 parameters' chance).
        for (k, name) in full.names.iter().enumerate() {
            let row = report
                .lines()
                .find(|l| l.starts_with(&format!("| {name} |")))
                .unwrap_or_else(|| panic!("no {name} row in\n{report}"));
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            assert_eq!(cells[4], format!("{:.4}", truth[k]), "{row}");
            let z: f64 = cells[5].parse().unwrap_or_else(|_| panic!("{row}"));
            let sigma = full.sigma_arcsec[k].unwrap();
            let expected = (full.estimate_arcsec[k] - truth[k]) / sigma;
            // The z printed to 2 decimals.
            assert!((z - expected).abs() <= 0.005 + 1e-12, "{row}: {expected}");
            assert!(z.abs() < 5.0, "{row}");
        }
        // The console: one line for the full model naming its z-scores.
        assert_eq!(out.estimator_lines.len(), 1, "{:?}", out.estimator_lines);
        let line = &out.estimator_lines[0];
        assert!(line.trim_start().starts_with("full"), "{line}");
        assert!(line.contains("base_x") && line.contains("z "), "{line}");
        // No estimator with the paper's angles ran: no estimates figure; the parameters
        // figure's legend names the full model only.
        assert!(out.file("estimates.svg").is_none(), "{:?}", names(&out));
        let texts = check_svg(
            &text(&out, "parameters.svg"),
            (1200, 440),
            &["full estimate ± 1σ", "injected", "base_x"],
        );
        assert!(
            !texts
                .iter()
                .any(|t| t.contains("paper") || t.contains("two-angle")),
            "{texts:?}"
        );
        check_png(out.file("parameters.png").unwrap(), (1200, 440));
    }

    /// The estimates figure draws the paper's extraction and estimate only when the paper's
    /// estimator ran.
    #[test]
    fn the_estimates_figure_shows_only_the_estimators_that_ran() {
        let mut scenario = preset("paper-3.1.1", 200);
        scenario.estimators = vec![
            boresight_sim::scenario::EstimatorKind::TwoAngle,
            boresight_sim::scenario::EstimatorKind::Full,
        ];
        let out = CampaignOutputs::of_rows(&scenario, &run(&scenario)).unwrap();
        let texts = check_svg(
            &text(&out, "estimates.svg"),
            (1200, 1000),
            &[
                "exact per-frame Δα (atan2)",
                "two-angle estimate",
                "injected Δβ",
            ],
        );
        // (The campaign's name, in the title, is `paper-3.1.1`: the legend's entries are
        // what counts.)
        assert!(
            !texts
                .iter()
                .any(|t| t.contains("paper per-frame") || t.contains("paper estimate")),
            "{texts:?}"
        );
        // Both of the estimators that ran are in the parameters figure, and only they.
        let texts = check_svg(
            &text(&out, "parameters.svg"),
            (1200, 800),
            &["two-angle estimate ± 1σ", "full estimate ± 1σ"],
        );
        // (The campaign's name, in the title, is `paper-3.1.1`: the legend's entries are
        // what counts.)
        assert!(
            !texts
                .iter()
                .any(|t| t.contains("paper per-frame") || t.contains("paper estimate")),
            "{texts:?}"
        );
        // And the console has a line for each.
        assert_eq!(out.estimator_lines.len(), 2, "{:?}", out.estimator_lines);
    }

    #[test]
    fn identification_outcomes_are_plotted_and_tabled() {
        let scenario = preset("paper-3.1.1", 300);
        // A synthetic identification outcome on real frames: frame i has i % 9 stars, fewer
        // than 3 cannot be solved, and every 10th frame's boresight is 100 arcsec off (false).
        let records: Vec<FrameRecord> = run(&scenario)
            .into_iter()
            .map(|mut r| {
                r.stars_in_view = (r.frame % 9) as u32;
                if r.stars_in_view < 3 {
                    r.status = CameraStatus::TooFewStars;
                    r.camera_qw = None;
                } else {
                    r.status = CameraStatus::Solved;
                    if r.frame % 10 == 3 {
                        r.camera_boresight_error_arcsec = Some(100.0);
                    }
                }
                r
            })
            .collect();
        let out = CampaignOutputs::of_rows(&scenario, &records).unwrap();
        let report = text(&out, "report.md");
        // 300 frames, stars = i % 9: 0, 1 and 2 stars on 34 frames each (300 = 33 x 9 + 3).
        assert!(report.contains("| too few stars | 102 |"), "{report}");
        assert!(
            report.contains("3 or more catalogue stars in view: 198"),
            "{report}"
        );
        check_svg(
            &text(&out, "identification.svg"),
            (1200, 700),
            &[
                "catalogue stars in the field of view",
                "fraction of frames",
                "solved correctly",
            ],
        );
        check_png(out.file("identification.png").unwrap(), (1200, 700));
        check_svg(
            &text(&out, "sky.svg"),
            (1300, 760),
            &["too few stars: 102", "false solution"],
        );
    }

    #[test]
    fn offset_sweep_plots_k_against_the_offset() {
        let scenario = preset("paper-3.1.3", 60);
        let out = CampaignOutputs::of_rows(&scenario, &run(&scenario)).unwrap();
        let report = text(&out, "report.md");
        assert!(report.contains("### Offset sweep"), "{report}");
        assert!(
            report.contains("largest per-frame abs(K) over the sweep"),
            "{report}"
        );
        check_svg(
            &text(&out, "sweep_k.svg"),
            (1400, 650),
            &["injected Δα (deg)", "injected Δβ (deg)", "exact atan2"],
        );
        check_png(out.file("sweep_k.png").unwrap(), (1400, 650));
        // No estimator runs: per-frame extraction only, both extractions drawn.
        check_svg(
            &text(&out, "estimates.svg"),
            (1200, 1000),
            &["paper per-frame Δα′", "exact per-frame Δα (atan2)"],
        );
        assert!(out.file("parameters.svg").is_none());
    }

    #[test]
    fn reproduction_lists_every_section_and_what_was_not_run() {
        let scenario = preset("paper-3.2", 200);
        let records = run(&scenario);
        let mounts = boresight_sim::truth::mounts(&scenario.mounts).unwrap();
        let summary = Summary::compute(&scenario, &mounts, &records);
        let doc = reproduction_text(&[summary]);
        for p in PAPER {
            assert!(
                doc.contains(&format!("| {} | `{}`", p.section, p.campaign)),
                "{}\n{doc}",
                p.section
            );
        }
        // 3.2 ran: the preset injects static 0.75 deg and the noise's mean adds 0.05, so the
        // paper's estimator returns the paper's input 0.80 "(mean)": over 200 frames its
        // standard error is 0.0289 / sqrt(200) = 0.002 deg, inside the 0.005 tolerance.
        let row = doc
            .lines()
            .find(|l| l.starts_with("| 3.2 | `paper-3.2` (200) | mean d_alpha"))
            .unwrap_or_else(|| panic!("{doc}"));
        assert!(row.contains("| yes (within 5.0e-3) |"), "{row}");
        // The notes show the static offsets and the noise's mean that make the inputs.
        assert!(
            doc.contains("The campaign injects static offsets 0.750 and 1.000 deg; the noise's mean adds 0.050 and 0.050 deg."),
            "{doc}"
        );
        assert!(
            doc.contains("| 3.3.1 | `paper-3.3.1` (not run) | pointings with 3+ stars | 144 |"),
            "{doc}"
        );
    }

    #[test]
    fn the_plot_sample_is_bounded_and_keeps_every_row_of_small_campaigns() {
        let scenario = preset("paper-3.1.1", 300);
        let records = run(&scenario);
        let mut small = PlotRows::new(300);
        for r in &records {
            small.push(r);
        }
        // Up to MAX_POINTS (4,000) frames every row is drawn.
        assert_eq!(small.sample_len(), 300);
        // 10^6 frames: stride 250, rows 0, 250, ... kept (4,000 of them), whatever the rows.
        let mut large = PlotRows::new(1_000_000);
        for i in 0..1_000_000u64 {
            let mut r = records[(i % 300) as usize];
            r.frame = i;
            large.push(&r);
        }
        assert_eq!(large.sample_len(), 4000);
        assert_eq!(large.sample_frames().nth(1), Some(250));
    }
}
