//! A calibration's outputs besides the calibration file, as text and bytes: the console
//! summary ([`calibration_summary`]), `report.md` and the figures ([`calibration_outputs`]):
//! the residuals against time and each encoder angle, their histograms, and the parameters
//! figure a campaign draws too.

use std::fmt::Write as _;

use boresight_telemetry::calibrate::Frames;
use boresight_telemetry::calibration::{
    AberrationFound, Calibration, FrameNote, ModelKind, ObservableVerdict, StreamsFound,
};
use boresight_telemetry::identify::Identified;

use crate::campaign::OutputFile;
use crate::figure::{Rendered, render};
use crate::figures::{Against, Histogram, OrbitPhase, ParametersFigure, RESIDUAL_PLOTS};
use crate::result::EstimatorResult;
use crate::section::parameters_table;
use crate::text::fmt_sigma;

/// Why a calibration's outputs could not be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CalibrationReportError {
    /// No frame had a camera solution.
    #[error("no frame with a camera solution: nothing to plot")]
    NothingToPlot,
    /// The frames could not be read back (from their temporary file).
    #[error("reading the calibration's frames back: {0}")]
    Frames(String),
}

/// A calibration's `report.md` and figures.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationReport {
    /// The figures (SVG, PNG) and `report.md`, in that order.
    pub files: Vec<OutputFile>,
    /// Figures not rendered, one line each.
    pub warnings: Vec<String>,
    /// Figures rendered both as SVG and as PNG.
    pub plots_written: usize,
}

/// `report.md` and the figures of `run`, the calibration of the system file `system_name`.
pub fn calibration_outputs(
    calibration: &Calibration,
    frames: &Frames,
    system_name: &str,
    identified: Option<&Identified>,
) -> Result<CalibrationReport, CalibrationReportError> {
    if frames.is_empty() {
        return Err(CalibrationReportError::NothingToPlot);
    }
    let title = format!("{} model", calibration.file.model.cli_name());
    let results = [EstimatorResult::from(calibration)];
    let parameters_title = format!("{title}: parameters");
    let mut rendered = vec![
        render(&Against::time(&title, frames)),
        render(&Against::outer(&title, frames)),
        render(&Against::inner(&title, frames)),
        render(&Histogram::new(&title, frames)),
        render(&ParametersFigure::new(&parameters_title, &results)),
    ];
    if let Some(orbit) = OrbitPhase::new(&title, frames) {
        rendered.push(render(&orbit));
    }
    if let Some(e) = frames.error() {
        return Err(CalibrationReportError::Frames(e.to_string()));
    }
    let report = report(calibration, system_name, &rendered, identified, &results[0]);
    let mut files: Vec<OutputFile> = rendered
        .iter()
        .flat_map(Rendered::files)
        .map(|(name, bytes)| OutputFile { name, bytes })
        .collect();
    files.push(OutputFile {
        name: "report.md".into(),
        bytes: report.into_bytes(),
    });
    Ok(CalibrationReport {
        files,
        warnings: rendered.iter().flat_map(|r| r.warnings.clone()).collect(),
        plots_written: rendered
            .iter()
            .filter(|r| r.svg.is_some() && r.png.is_some())
            .count(),
    })
}

/// The title of a calibration figure.
fn plot_title(stem: &str) -> &'static str {
    RESIDUAL_PLOTS
        .iter()
        .find(|(s, _)| *s == stem)
        .map_or("", |(_, t)| *t)
}

/// The short summary printed on stdout; `elapsed` is the calibration's time, seconds.
pub fn calibration_summary(calibration: &Calibration, elapsed: f64) -> String {
    let f = &calibration.file;
    let a = &f.frames;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "calibrated the {} model on {}: {} rows read, {} bad rows skipped, {} with a camera \
         solution, {} used, {} rejected, {} down-weighted ({elapsed:.2} s)",
        f.model.cli_name(),
        f.telemetry,
        a.rows,
        f.skipped_rows.len() + f.skipped_rows_unlisted,
        a.with_camera,
        a.used,
        a.rejected_count(),
        a.down_weighted_count()
    );
    for p in &f.parameters {
        let _ = writeln!(
            o,
            "  {:<18} {:>12.3} arcsec  1-sigma {}",
            p.name,
            p.value_arcsec,
            fmt_sigma(p.sigma_arcsec)
        );
    }
    for p in f.terms.iter().flat_map(|t| &t.parameters) {
        let _ = writeln!(
            o,
            "  {:<18} {:>12.3} {:<6} 1-sigma {}",
            p.name,
            p.value,
            p.unit,
            fmt_sigma(p.sigma)
        );
    }
    let obs = &f.observability;
    let _ = writeln!(
        o,
        "  observability: {} (rank {} of {}){}",
        match obs.verdict {
            ObservableVerdict::Full => "full",
            ObservableVerdict::Deficient => "DEFICIENT",
        },
        obs.rank,
        f.parameters.len() + f.terms.as_ref().map_or(0, |t| t.parameters.len()),
        if obs.unobservable.is_empty() {
            String::new()
        } else {
            format!(
                "; unobservable: {}",
                obs.unobservable
                    .iter()
                    .map(|u| u.description.as_str())
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        }
    );
    let r = &f.residuals;
    let _ = writeln!(
        o,
        "  residual RMS (x, y, roll): {:.3}, {:.3}, {:.3} arcsec; boresight RMS {:.3} arcsec",
        r.rms_arcsec.0, r.rms_arcsec.1, r.rms_arcsec.2, r.boresight_rms_arcsec
    );
    o
}

/// `DIR/report.md`.
fn report(
    calibration: &Calibration,
    system_name: &str,
    plots: &[Rendered],
    identified: Option<&Identified>,
    result: &EstimatorResult,
) -> String {
    let f = &calibration.file;
    let a = &f.frames;
    let mut o = String::new();
    let _ = writeln!(o, "# Calibration: {} model\n", f.model.cli_name());
    let _ = writeln!(
        o,
        "- System file: `{}`\n- Telemetry: `{}`\n- Rows read: {}; bad rows skipped: {}; with a \
         camera solution: {}; used: {}; rejected: {}; down-weighted: {}; without a camera \
         solution: {}\n",
        system_name,
        f.telemetry,
        a.rows,
        f.skipped_rows.len() + f.skipped_rows_unlisted,
        a.with_camera,
        a.used,
        a.rejected_count(),
        a.down_weighted_count(),
        a.without_camera_count()
    );
    if let Some(id) = identified.filter(|id| id.camera_stream) {
        let _ = writeln!(
            o,
            "Star identification of the camera stream (`{}`, each frame at its time): {} of {} \
             frames solved. Prior: {}. Noise: {}.\n",
            id.file,
            id.solved,
            id.tried,
            id.prior,
            id.noise.describe()
        );
    } else if let Some(id) = identified {
        let _ = writeln!(
            o,
            "Star identification of the rows without a camera solution (`{}`): {} of {} frames \
             solved; {} such rows have no frame in the file. Prior: {}. Noise: {}.\n",
            id.file,
            id.solved,
            id.tried,
            id.absent,
            id.prior,
            id.noise.describe()
        );
    }
    if let Some(st) = &f.streams {
        streams_section(&mut o, st);
    }
    let _ = writeln!(
        o,
        "## Parameters\n\nArcseconds; 1-sigma from the fit's covariance (inflated by the \
         variance factor when it exceeds 1){}.\n",
        if f.model == ModelKind::Paper {
            "; for the paper's estimator, the standard error of the mean"
        } else {
            ""
        }
    );
    parameters_table(&mut o, result);
    if let Some(t) = &f.terms {
        let _ = writeln!(
            o,
            "\nThe optional terms estimated with the chain (`docs/calibration.md`, \"Optional \
             terms\"):\n\n| term | estimate | 1-sigma | unit |\n|---|---:|---:|---|"
        );
        for p in &t.parameters {
            let _ = writeln!(
                o,
                "| {} | {:.4} | {} | {} |",
                p.name,
                p.value,
                p.sigma
                    .map_or("not determined".to_owned(), |s| format!("{s:.4}")),
                p.unit
            );
        }
    }
    let c = &f.chain;
    let _ = writeln!(
        o,
        "\nThe chain that predicts (`A4 = M C4(beta) N C3(alpha) B C2 C1 A0`): base ({:.3}, \
         {:.3}, {:.3}), non-orthogonality {:.3}, mounting ({:.3}, {:.3}, {:.3}) arcsec.\n",
        c.base_arcsec.0,
        c.base_arcsec.1,
        c.base_arcsec.2,
        c.nonorthogonality_arcsec,
        c.mounting_arcsec.0,
        c.mounting_arcsec.1,
        c.mounting_arcsec.2
    );
    let _ = writeln!(o, "## Correlations\n");
    match &f.correlations {
        Some(m) => {
            let names: Vec<&str> = f.parameters.iter().map(|p| p.name.as_str()).collect();
            let _ = writeln!(
                o,
                "| | {} |\n|---|{}",
                names.join(" | "),
                "---|".repeat(names.len())
            );
            for (name, row) in names.iter().zip(m) {
                let cells: Vec<String> = row.iter().map(|v| format!("{v:+.3}")).collect();
                let _ = writeln!(o, "| {name} | {} |", cells.join(" | "));
            }
            o.push('\n');
        }
        None => {
            let _ = writeln!(
                o,
                "Not given: some parameter is not estimable from these poses (see below).\n"
            );
        }
    }
    let obs = &f.observability;
    let _ = writeln!(
        o,
        "## Observability\n\n- Verdict: **{:?}** (rank {} of {}{})\n- {}",
        obs.verdict,
        obs.rank,
        f.parameters.len(),
        obs.condition_number
            .map_or(String::new(), |c| format!(", condition number {c:.1}")),
        obs.diagnosis
    );
    if !obs.unobservable.is_empty() {
        let _ = writeln!(
            o,
            "- Unobservable combinations (kept at their starting value, zero; the model predicts \
             well only near the poses it was fitted on):"
        );
        for u in &obs.unobservable {
            let _ = writeln!(o, "  - `{}`", u.description);
        }
    }
    if !obs.observable.is_empty() {
        let _ = writeln!(
            o,
            "- What these poses do determine (a basis of the observable combinations, with              their 1-sigma):"
        );
        for c in &obs.observable {
            let _ = writeln!(o, "  - `{}`: {:.3} arcsec", c.description, c.sigma_arcsec);
        }
    }
    let r = &f.residuals;
    let _ = writeln!(
        o,
        "\n## Residuals\n\n`log(A4 (model A4)^-1)` in camera components over the {} frames \
         used, arcsec.\n\n| | x | y | roll |\n|---|---|---|---|\n| RMS | {:.3} | {:.3} | {:.3} \
         |\n\n- Boresight (cross-axis) RMS {:.3} arcsec, largest {:.3} arcsec.\n- Variance \
         factor: {}.\n",
        a.used,
        r.rms_arcsec.0,
        r.rms_arcsec.1,
        r.rms_arcsec.2,
        r.boresight_rms_arcsec,
        r.boresight_max_arcsec,
        r.variance_factor.map_or(
            "not computed (the paper's estimator uses no sigmas)".into(),
            |v| format!("{v:.3} (about 1 when the telemetry's sigmas describe the spread)")
        )
    );
    if r.variance_factor.is_some_and(|v| v > 4.0) {
        let _ = writeln!(
            o,
            "**The variance factor is far above 1**: the residuals are larger than the \
             telemetry's sigmas allow. Either the model does not describe these poses (a \
             constant T cannot follow encoder offsets or a base misalignment once the gimbal \
             moves: try `--model full`), or the sigmas are too small; frames then get rejected \
             for the misfit, not for gross errors.\n"
        );
    }
    let _ = writeln!(o, "## Plots\n");
    for p in plots {
        let title = plot_title(p.stem);
        if p.svg.is_some() || p.png.is_some() {
            let _ = writeln!(
                o,
                "- {title}: [{0}.svg]({0}.svg), [{0}.png]({0}.png)",
                p.stem
            );
        } else {
            let _ = writeln!(o, "- {title}: not written (see the warnings)");
        }
    }
    for w in plots.iter().flat_map(|p| &p.warnings) {
        let _ = writeln!(o, "- {w}");
    }
    notes_section(&mut o, "Rejected frames", &a.rejected, a.unlisted.rejected);
    notes_section(
        &mut o,
        "Down-weighted frames",
        &a.down_weighted,
        a.unlisted.down_weighted,
    );
    let _ = writeln!(
        o,
        "\n## Frames without a camera solution\n\n{} frames (counted, not used){}{}",
        a.without_camera_count(),
        if a.without_camera.is_empty() {
            ".".to_owned()
        } else {
            format!(
                ": frame ids {}.",
                a.without_camera
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        },
        unlisted_note(a.unlisted.without_camera, "frame ids")
    );
    let _ = writeln!(o, "\n## Skipped rows\n");
    if f.skipped_rows.is_empty() {
        let _ = writeln!(o, "None.");
    } else {
        let _ = writeln!(
            o,
            "{} rows skipped (`--skip-bad-rows`){}:\n\n| line | column | value | reason |\n|---|---|---|---|",
            f.skipped_rows.len() + f.skipped_rows_unlisted,
            if f.skipped_rows_unlisted > 0 {
                format!("; the first {} listed", f.skipped_rows.len())
            } else {
                String::new()
            }
        );
        for s in &f.skipped_rows {
            let _ = writeln!(
                o,
                "| {} | {} | `{}` | {} |",
                s.line,
                s.column,
                s.value.replace('|', "\\|"),
                s.reason.replace('|', "\\|")
            );
        }
    }
    o
}

/// The sensor streams' part of `report.md`: aberration, the default terms, the latency loop,
/// the skipped frames by reason.
fn streams_section(o: &mut String, st: &StreamsFound) {
    let _ = writeln!(o, "## Sensor streams\n");
    let aberration = match st.aberration {
        AberrationFound::NoVelocity => {
            "**off**: no velocity stream (`--velocity`) was given, so the attitudes are used as \
             reported (annual aberration is up to 20.5 arcsec)"
                .to_owned()
        }
        AberrationFound::Applied {
            tracker_corrected,
            camera_corrected,
        } => {
            let say = |c: bool| {
                if c {
                    "corrected here (`Uncorrected` in the system file)"
                } else {
                    "used as reported (already corrected)"
                }
            };
            format!(
                "**on** (velocity stream): tracker {}, camera {}",
                say(tracker_corrected),
                say(camera_corrected)
            )
        }
    };
    let _ = writeln!(o, "- Aberration: {aberration}.");
    if st.default_terms.is_empty() {
        let _ = writeln!(o, "- Optional terms: as given by `--terms`.");
    } else {
        let _ = writeln!(o, "- Optional terms by default (no `--terms`):");
        for why in &st.default_terms {
            let _ = writeln!(o, "  - {why}");
        }
    }
    let l = &st.offsets;
    let last = l.steps.last();
    let _ = writeln!(
        o,
        "- Latency loop: {} fit(s), {} (tolerance {} ms); the streams re-sampled at each \
         estimate, so the time offsets are not first-order only.",
        l.steps.len(),
        if l.converged {
            "converged"
        } else if l.steps.len() > 1 {
            "**not converged**"
        } else {
            "no time offset iterated"
        },
        l.tolerance_ms
    );
    if let Some(last) = last.filter(|_| l.steps.len() > 1 || l.converged) {
        let _ = writeln!(
            o,
            "\n| fit | camera sampled, ms | correction, ms | tracker sampled, ms | correction, ms |\n|---:|---:|---:|---:|---:|"
        );
        for (k, s) in l.steps.iter().enumerate() {
            let _ = writeln!(
                o,
                "| {} | {:.6} | {:.6} | {:.6} | {:.6} |",
                k + 1,
                s.camera_sampled_ms,
                s.camera_correction_ms,
                s.tracker_sampled_ms,
                s.tracker_correction_ms
            );
        }
        let _ = writeln!(
            o,
            "\nFinal offsets: camera {:.6} ms, tracker {:.6} ms.",
            last.camera_sampled_ms + last.camera_correction_ms,
            last.tracker_sampled_ms + last.tracker_correction_ms
        );
    }
    let c = &st.skip_counts;
    let _ = writeln!(
        o,
        "- Camera frames read: {}; skipped (a stream could not be interpolated at the frame's \
         instant): {} (tracker: {} outside, {} in a gap; encoders: {} outside, {} in a gap; \
         velocity: {} outside, {} in a gap).",
        st.camera_frames,
        st.skipped_frames.len(),
        c.tracker_outside,
        c.tracker_gap,
        c.encoders_outside,
        c.encoders_gap,
        c.velocity_outside,
        c.velocity_gap
    );
    notes_section(o, "Skipped frames", &st.skipped_frames, 0);
    o.push('\n');
}

/// The sentence after a list cut at its first entries: empty when none is left out.
fn unlisted_note(unlisted: usize, what: &str) -> String {
    if unlisted == 0 {
        String::new()
    } else {
        format!(" ({unlisted} more {what} counted, not listed)")
    }
}

fn notes_section(o: &mut String, title: &str, notes: &[FrameNote], unlisted: usize) {
    let _ = writeln!(o, "\n## {title}\n");
    if notes.is_empty() {
        let _ = writeln!(o, "None.");
        return;
    }
    let _ = writeln!(
        o,
        "{} frames{}:\n\n| frame_id | line | reason |\n|---|---|---|",
        notes.len() + unlisted,
        if unlisted > 0 {
            format!("; the first {} listed", notes.len())
        } else {
            String::new()
        }
    );
    for n in notes {
        let _ = writeln!(o, "| {} | {} | {} |", n.frame_id, n.line, n.reason);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use boresight_telemetry::calibrate::{CalibrationRun, FrameFit};

    use crate::figure::checks::{check_png, check_svg};

    /// The example calibration file with 300 frames whose residuals are a deterministic
    /// spread of +-3 arcsec; every 50th frame rejected, every 7th down-weighted.
    fn example_run() -> CalibrationRun {
        let frames = (0..300u64)
            .map(|i| {
                let t = i as f64;
                FrameFit {
                    frame_id: i,
                    line: i + 2,
                    time_s: t,
                    outer_deg: (t * 0.37).sin() * 80.0,
                    inner_deg: (t * 0.11).cos() * 40.0,
                    residual_arcsec: [(t * 1.3).sin() * 3.0, (t * 0.7).cos() * 2.0, t % 5.0],
                    weight: if i % 50 == 0 {
                        0.0
                    } else if i % 7 == 0 {
                        0.5
                    } else {
                        1.0
                    },
                    breathing: None,
                }
            })
            .collect();
        CalibrationRun {
            calibration: Calibration::example().unwrap(),
            frames,
        }
    }

    #[test]
    fn a_calibration_gives_its_report_and_every_figure() {
        let run = example_run();
        let frames = Frames::from_vec(&run.frames).unwrap();
        let out = calibration_outputs(&run.calibration, &frames, "system.ron", None).unwrap();
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
        assert_eq!(out.plots_written, 5);
        let file = |name: &str| {
            out.files
                .iter()
                .find(|f| f.name == name)
                .map(|f| f.bytes.clone())
                .unwrap_or_else(|| panic!("no {name}"))
        };
        let report = String::from_utf8(file("report.md")).unwrap();
        assert!(report.contains("- System file: `system.ron`"), "{report}");
        // No truth in a calibration: the parameters table has no injected or z column, and
        // the one parameter without a sigma says so.
        assert!(
            report.contains("| parameter | value (arcsec) | 1-sigma (arcsec) |\n|---|---|---|\n| base_x | 120.5000 | 0.250 |"),
            "{report}"
        );
        assert!(
            report.contains("| nonorthogonality | 45.0000 | not estimable |"),
            "{report}"
        );
        assert!(
            report.contains("[residuals_time.svg](residuals_time.svg)"),
            "{report}"
        );
        for (stem, size, label) in [
            ("residuals_time", (1200, 1100), "time (s)"),
            (
                "residuals_outer",
                (1200, 1100),
                "outer encoder angle α (deg)",
            ),
            (
                "residuals_inner",
                (1200, 1100),
                "inner encoder angle β (deg)",
            ),
            ("residuals_histogram", (1500, 600), "residual (arcsec)"),
            ("parameters", (1200, 440), "full estimate ± 1σ"),
        ] {
            let svg = String::from_utf8(file(&format!("{stem}.svg"))).unwrap();
            check_svg(&svg, size, &[label]);
            check_png(&file(&format!("{stem}.png")), size);
        }
        let summary = calibration_summary(&run.calibration, 0.5);
        assert!(
            summary.contains("calibrated the full model on train.csv"),
            "{summary}"
        );
    }

    #[test]
    fn a_breathing_model_adds_the_orbit_phase_figure() {
        use boresight_telemetry::calibrate::FrameBreathing;
        let mut run = example_run();
        for f in &mut run.frames {
            let phase = (f.time_s * 7.3) % 360.0;
            let (s, c) = phase.to_radians().sin_cos();
            f.breathing = Some(FrameBreathing {
                orbit_phase_deg: phase,
                prediction_arcsec: [8.0 * c - 6.0 * s, -6.0 * c - 8.0 * s, 4.0 * c + 2.0 * s],
            });
        }
        let frames = Frames::from_vec(&run.frames).unwrap();
        let out = calibration_outputs(&run.calibration, &frames, "system.ron", None).unwrap();
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
        assert_eq!(out.plots_written, 6);
        let file = |name: &str| {
            out.files
                .iter()
                .find(|f| f.name == name)
                .map(|f| f.bytes.clone())
                .unwrap_or_else(|| panic!("no {name}"))
        };
        let report = String::from_utf8(file("report.md")).unwrap();
        assert!(
            report.contains("[residuals_orbit_phase.svg](residuals_orbit_phase.svg)"),
            "{report}"
        );
        let svg = String::from_utf8(file("residuals_orbit_phase.svg")).unwrap();
        check_svg(
            &svg,
            (1200, 1100),
            &["orbit phase (deg)", "without the breathing terms"],
        );
        check_png(&file("residuals_orbit_phase.png"), (1200, 1100));
    }

    #[test]
    fn a_calibration_without_frames_has_nothing_to_plot() {
        let mut run = example_run();
        run.frames.clear();
        assert_eq!(
            calibration_outputs(
                &run.calibration,
                &Frames::from_vec(&run.frames).unwrap(),
                "system.ron",
                None
            ),
            Err(CalibrationReportError::NothingToPlot)
        );
    }
}
