//! The report section of one estimator's outcome, shared by a campaign's report, its console
//! line and a calibration's report: [`parameters_table`], [`estimator_line`].

use std::fmt::Write as _;

use crate::result::EstimatorResult;
use crate::text::fmt_sigma;

/// Appends the table of `result`'s parameters to `o`: with the injected truth and the z-score
/// when a truth is known (`| parameter | estimate (arcsec) | 1-sigma (arcsec) | injected
/// (arcsec) | z |`), else `| parameter | value (arcsec) | 1-sigma (arcsec) |`.
pub fn parameters_table(o: &mut String, result: &EstimatorResult) {
    if result.has_truth() {
        let _ = writeln!(
            o,
            "| parameter | estimate (arcsec) | 1-sigma (arcsec) | injected (arcsec) | z |\n|---|---|---|---|---|"
        );
        for p in &result.parameters {
            let _ = writeln!(
                o,
                "| {} | {:.4} | {} | {} | {} |",
                p.name,
                p.estimate_arcsec,
                fmt_sigma(p.sigma_arcsec),
                p.truth_arcsec.map_or("-".into(), |t| format!("{t:.4}")),
                p.z_score().map_or("-".into(), |z| format!("{z:+.2}"))
            );
        }
    } else {
        let _ = writeln!(
            o,
            "| parameter | value (arcsec) | 1-sigma (arcsec) |\n|---|---|---|"
        );
        for p in &result.parameters {
            let _ = writeln!(
                o,
                "| {} | {:.4} | {} |",
                p.name,
                p.estimate_arcsec,
                fmt_sigma(p.sigma_arcsec)
            );
        }
    }
}

/// One console line of `result`: each parameter's estimate, 1-sigma, injected value and
/// z-score, arcsec.
pub fn estimator_line(result: &EstimatorResult) -> String {
    let parts: Vec<String> = result
        .parameters
        .iter()
        .map(|p| {
            let sigma = p.sigma_arcsec.map_or("?".into(), |s| format!("{s:.3}"));
            match (p.truth_arcsec, p.z_score()) {
                (Some(t), Some(z)) => format!(
                    "{} {:.3} ± {sigma} (injected {t:.3}, z {z:+.2})",
                    p.name, p.estimate_arcsec
                ),
                (Some(t), None) => {
                    format!(
                        "{} {:.3} ± {sigma} (injected {t:.3})",
                        p.name, p.estimate_arcsec
                    )
                }
                _ => format!("{} {:.3} ± {sigma}", p.name, p.estimate_arcsec),
            }
        })
        .collect();
    format!(
        "  {:<10} arcsec: {}",
        result.estimator.name(),
        parts.join("; ")
    )
}
