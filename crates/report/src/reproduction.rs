//! The paper's figures beside ours: the rule that says whether a figure of ours agrees with
//! the paper's ([`comparison_row`]), and the text of `docs/reproduction.md`
//! ([`reproduction_text`]) over the summaries of the paper presets.

use std::fmt::Write as _;

use boresight_sim::summary::Summary;

use crate::figures::PLOT_GUIDE;
use crate::paper::{Metric, PAPER, PaperFigure, PaperSection, paper_section};
use crate::text::{fmt_k, squash};

/// The paper's section a summary reproduces, if it names one that [`PAPER`] has.
fn section_of(s: &Summary) -> Option<&'static PaperSection> {
    s.paper_section.as_deref().and_then(paper_section)
}

/// What K is taken against, degrees: the paper's inputs where it states them as means
/// (static offset plus the gimbal noise's mean, [`crate::paper::PaperInputs::as_means`]),
/// otherwise the injected static offsets.
fn reference_deg(s: &Summary) -> Option<(f64, f64)> {
    match section_of(s).and_then(|p| p.inputs) {
        Some(i) if i.as_means => Some((i.d_alpha_deg, i.d_beta_deg)),
        _ => s.injected_deg,
    }
}

/// The paper's inputs are means and the summary's K is against the static offset.
fn against_means(s: &Summary) -> bool {
    section_of(s)
        .and_then(|p| p.inputs)
        .is_some_and(|i| i.as_means)
}

/// Signed K of an estimate against a reference, both degrees.
fn k_against(estimate: f64, reference: f64) -> Option<f64> {
    (reference != 0.0).then(|| (estimate - reference) / reference)
}

/// Ours for a metric: (the campaign's or paper estimator's value, the two-angle / exact one).
fn ours(metric: Metric, s: &Summary) -> (Option<f64>, Option<f64>) {
    let p = s.paper.as_ref();
    let t = s.two_angle.as_ref();
    let reference = reference_deg(s);
    let means = against_means(s);
    let k = |est: Option<f64>, i: usize, summary_k: Option<f64>| {
        if means {
            let r = reference?;
            k_against(est?, if i == 0 { r.0 } else { r.1 })
        } else {
            summary_k
        }
    };
    match metric {
        Metric::K1 => (
            k(p.map(|p| p.d_alpha_deg), 0, p.and_then(|p| p.k1_signed)),
            k(t.map(|t| t.d_alpha_deg), 0, t.and_then(|t| t.k1_signed)),
        ),
        Metric::K2 => (
            k(p.map(|p| p.d_beta_deg), 1, p.and_then(|p| p.k2_signed)),
            k(t.map(|t| t.d_beta_deg), 1, t.and_then(|t| t.k2_signed)),
        ),
        Metric::Sigma1 => (p.map(|p| p.sigma1_deg), None),
        Metric::Sigma2 => (p.map(|p| p.sigma2_deg), None),
        Metric::MeanAlpha => (p.map(|p| p.d_alpha_deg), t.map(|t| t.d_alpha_deg)),
        Metric::MeanBeta => (p.map(|p| p.d_beta_deg), t.map(|t| t.d_beta_deg)),
        Metric::Pointings => (Some(s.frames as f64), None),
        Metric::ThreePlus => (Some(three_plus(s) as f64), None),
        Metric::Solved => (Some(s.with_attitude as f64), None),
        Metric::SweepMaxK => (
            s.sweep_max_abs_k.map(|k| k.paper.0.max(k.paper.1)),
            s.sweep_max_abs_k.map(|k| k.exact.0.max(k.exact.1)),
        ),
        Metric::NotComparable => (None, None),
    }
}

/// The tolerance a figure is judged with, and how it was set when it is statistical.
struct Tolerance {
    value: f64,
    /// Set when the statistical tolerance is the larger: what it is.
    statistical: Option<String>,
}

/// The tolerance a figure is judged with: for a signed K of a noisy campaign, twice the
/// standard error of the mean over the reference (the paper's input), at the paper's sample
/// size where it states one (our standard error scaled by `sqrt(our kept frames / paper
/// frames)`), at ours otherwise.
fn tolerance(f: &PaperFigure, s: &Summary) -> Tolerance {
    let paper_frames = section_of(s).and_then(|p| p.paper_frames);
    let statistical = |i: usize| {
        let p = s.paper.as_ref()?;
        let reference = reference_deg(s)?;
        let (se, r) = match i {
            0 => (p.standard_error1_deg, reference.0),
            _ => (p.standard_error2_deg, reference.1),
        };
        if r == 0.0 || p.kept == 0 {
            return None;
        }
        let (se, at) = match paper_frames {
            Some(n) if n > 0 => (
                se * (p.kept as f64 / n as f64).sqrt(),
                format!(
                    "2 standard errors at the paper's {n} frames: ours, {se:.1e} deg from {} kept, x sqrt({} / {n})",
                    p.kept, p.kept
                ),
            ),
            _ => (
                se,
                format!("2 standard errors at our {} kept frames", p.kept),
            ),
        };
        Some((2.0 * se / r.abs(), at))
    };
    let stat = match f.metric {
        Metric::K1 => statistical(0),
        Metric::K2 => statistical(1),
        _ => None,
    };
    match stat {
        Some((v, how)) if v > f.tolerance => Tolerance {
            value: v,
            statistical: Some(how),
        },
        _ => Tolerance {
            value: f.tolerance,
            statistical: None,
        },
    }
}

pub(crate) fn three_plus(s: &Summary) -> u64 {
    s.stars_in_view
        .iter()
        .filter(|r| r.stars >= 3)
        .map(|r| r.frames)
        .sum()
}

fn fmt_metric(metric: Metric, v: Option<f64>) -> String {
    match v {
        None => "-".to_owned(),
        Some(v) => match metric {
            Metric::Pointings | Metric::ThreePlus | Metric::Solved => format!("{v:.0}"),
            Metric::K1 | Metric::K2 => fmt_k(v),
            Metric::SweepMaxK => format!("{v:.1e}"),
            _ => format!("{v:.5}"),
        },
    }
}

fn fmt_tol(tol: f64) -> String {
    if tol >= 1.0 {
        format!("{tol:.0}")
    } else {
        format!("{tol:.1e}")
    }
}

/// One row of a comparison table for figure `f` of a campaign with summary `s`; ours agrees
/// when within the figure's tolerance (for a signed K of a noisy campaign, at least twice its
/// standard error over the reference, at the paper's sample size where it states one). K is
/// taken against the paper's inputs where it states them as means (3.2, 3.3.2: static offset
/// plus the gimbal noise's mean), against the injected offsets otherwise.
///
/// Columns: `| quantity | paper | ours | ours two-angle | agrees | why |`.
pub fn comparison_row(f: &PaperFigure, s: &Summary) -> String {
    let (a, b) = ours(f.metric, s);
    let tol = tolerance(f, s);
    let how = tol
        .statistical
        .as_deref()
        .map_or_else(String::new, |h| format!(": {h}"));
    let (agrees, why) = match (f.metric, a) {
        (Metric::NotComparable, _) => ("-".to_owned(), f.differs_because.to_owned()),
        (_, None) => ("not run".to_owned(), String::new()),
        (_, Some(v)) if (v - f.value).abs() <= tol.value => (
            format!("yes (within {}{how})", fmt_tol(tol.value)),
            String::new(),
        ),
        (_, Some(_)) => (
            format!("no (tolerance {}{how})", fmt_tol(tol.value)),
            if f.differs_because.is_empty() {
                "Unexpected: no difference was expected here; investigate.".to_owned()
            } else {
                f.differs_because.to_owned()
            },
        ),
    };
    format!(
        "| {} | {} | {} | {} | {} | {} |",
        f.quantity,
        f.printed,
        fmt_metric(f.metric, a),
        fmt_metric(f.metric, b),
        agrees,
        why
    )
}

/// For a section whose inputs the paper states as means: the static offsets the campaign
/// injected, the gimbal noise's mean that makes up the difference, and what both estimators
/// returned. `None` for the other sections.
pub(crate) fn inputs_note(p: &PaperSection, s: &Summary) -> Option<String> {
    let i = p.inputs.filter(|i| i.as_means)?;
    let (a, b) = s.injected_deg?;
    let mut o = format!(
        "The paper's inputs {:.3} and {:.3} deg are labelled \"(mean)\": static offset plus the \
         gimbal noise's mean. The campaign injects static offsets {a:.3} and {b:.3} deg; the \
         noise's mean adds {:.3} and {:.3} deg.",
        i.d_alpha_deg,
        i.d_beta_deg,
        i.d_alpha_deg - a,
        i.d_beta_deg - b
    );
    let est = |d_alpha: f64, d_beta: f64| format!("{d_alpha:.5}, {d_beta:.5}");
    let mut returned = Vec::new();
    if let Some(q) = &s.paper {
        returned.push(format!("the paper's {}", est(q.d_alpha_deg, q.d_beta_deg)));
    }
    if let Some(t) = &s.two_angle {
        returned.push(format!(
            "the two-angle {}",
            est(t.d_alpha_deg, t.d_beta_deg)
        ));
    }
    if !returned.is_empty() {
        let _ = write!(o, " The estimators return ({} deg)", returned.join("; "));
    } else {
        o.push_str(" An estimator returns");
    }
    o.push_str(
        " static offset plus noise mean: a noise the encoders do not see, with a non-zero mean, \
         is a static offset to every frame, so no estimator can separate the two. K and the \
         means are judged against the paper's inputs.",
    );
    Some(o)
}

/// The header of a comparison table (the columns of [`comparison_row`]).
pub const COMPARISON_HEADER: &str = "| quantity | paper | ours (paper's estimator, or the campaign) | ours (two-angle atan2 estimator, or exact extraction) | agrees | why they differ |\n|---|---|---|---|---|---|\n";

/// The text of `docs/reproduction.md`: every section of [`PAPER`], the paper's figures beside
/// ours from the summary of the campaign that reproduces it (or "not run").
pub fn reproduction_text(summaries: &[Summary]) -> String {
    let mut o = String::new();
    o.push_str(
        "# Reproducing the paper's simulations\n\n\
         Generated by `cargo xtask reproduce` (it runs every preset and rewrites this file \
         from their summaries); do not edit by hand. The paper's figures \
         are those of `shared/paper/METHOD.md` (\"The paper's simulations and results\"), kept \
         in `crates/report/src/paper.rs` (`PAPER`). Each campaign's full report, plots and per-frame \
         data are in `target/reproduce/<campaign>/` (`report.md`, `*.svg`, `*.png`, \
         `frames.csv`).\n\n\
         \"Ours\" is the paper's own estimator (arccos/arcsin per frame, 3 deg filter, second \
         filter, mean) run on our simulation, and beside it our two-angle estimator (atan2, \
         weighted, robust); for counts, the campaign's. A figure agrees when within the \
         tolerance shown (about the precision the paper prints, or, for a K of a noisy campaign, \
         two standard errors of the mean at the paper's sample size where it states one). Where \
         the paper labels its inputs \"(mean)\" (3.2, 3.3.2), the presets inject the static \
         offsets that the gimbal noise's mean makes up to them, and ours is judged against the \
         paper's inputs (see the notes).\n\n",
    );
    let _ = writeln!(
        o,
        "| section | campaign (frames) | quantity | paper | ours | ours, two-angle / exact | agrees | why they differ |\n|---|---|---|---|---|---|---|---|"
    );
    for p in PAPER {
        let s = summaries
            .iter()
            .find(|s| s.paper_section.as_deref() == Some(p.section) || s.name == p.campaign);
        for f in p.figures {
            match s {
                Some(s) => {
                    // Reuse the per-campaign row, prefixed with the section and campaign.
                    let row = comparison_row(f, s);
                    let _ = writeln!(o, "| {} | `{}` ({}) {}", p.section, s.name, s.frames, row);
                }
                None => {
                    let _ = writeln!(
                        o,
                        "| {} | `{}` (not run) | {} | {} | - | - | not run | |",
                        p.section, p.campaign, f.quantity, f.printed
                    );
                }
            }
        }
    }
    o.push_str("\n## Notes by section\n\n");
    for p in PAPER {
        let means = summaries
            .iter()
            .find(|s| s.paper_section.as_deref() == Some(p.section) || s.name == p.campaign)
            .and_then(|s| inputs_note(p, s))
            .map_or_else(String::new, |n| format!(" {n}"));
        let _ = writeln!(
            o,
            "- **{}**{}: {}.{}{means}",
            p.section,
            if p.figure.is_empty() {
                String::new()
            } else {
                format!(" ({})", p.figure)
            },
            p.scenario,
            if p.note.is_empty() {
                String::new()
            } else {
                format!(" {}", squash(p.note))
            }
        );
    }
    o.push_str("\n## How to read the plots\n\n");
    for (stem, title, how) in PLOT_GUIDE {
        let _ = writeln!(
            o,
            "- `{stem}.svg` / `{stem}.png` ({title}): {}",
            squash(how)
        );
    }
    o
}
