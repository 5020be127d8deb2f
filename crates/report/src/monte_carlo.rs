//! The calibration Monte Carlo's report ([`monte_carlo_report`]): per estimator and parameter,
//! whether the reported sigma describes the scatter, with the verdict rule
//! ([`sigma_verdict`]).

use std::fmt::Write as _;

use boresight_sim::monte_carlo::{Estimand, EstimatorStats, ParameterStats};

use crate::figures::HONEST_BAND;

/// The 1-sigma coverage taken as honest (68.3 % expected; the 62 to 74 %).
pub const HONEST_COVERAGE: (f64, f64) = (0.62, 0.74);

/// A parameter's verdict: `honest`, `optimistic` (sigma too small), `pessimistic`, `biased`
/// (ratio fine but the mean error beyond 3 standard errors and coverage off), or
/// `noise-free`, or `not observable` (no run gave it a sigma: the data cannot separate it, as
/// the full model's seven parameters at a fixed gimbal pose).
pub fn sigma_verdict(p: &ParameterStats) -> &'static str {
    if p.runs == 0 {
        return "not observable";
    }
    let Some(ratio) = p.ratio else {
        return "noise-free";
    };
    let coverage_ok = p
        .coverage_1sigma
        .is_some_and(|c| (HONEST_COVERAGE.0..=HONEST_COVERAGE.1).contains(&c));
    if ratio < HONEST_BAND.0 {
        "optimistic"
    } else if ratio > HONEST_BAND.1 {
        "pessimistic"
    } else if !coverage_ok && p.mean_error_arcsec.abs() > 3.0 * p.mean_error_se_arcsec {
        "biased"
    } else if !coverage_ok {
        "coverage off"
    } else {
        "honest"
    }
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or_else(|| "–".to_owned(), f)
}

/// The report of a calibration Monte Carlo of `runs` runs of `frames` frames each of the
/// scenario `name`, against the reference `estimand`.
pub fn monte_carlo_report(
    name: &str,
    runs: u64,
    frames: u64,
    estimand: &Estimand,
    stats: &[EstimatorStats],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Calibration Monte Carlo: {name}\n");
    let _ = writeln!(
        s,
        "{runs} independent runs of {frames} frames (run k has the seed derived from the \
         scenario's seed and k). Per estimator and parameter: the mean error against the \
         reference, the scatter of the estimates, the mean reported 1σ, their ratio (1 when the \
         sigma is honest; honest within {:.2} to {:.2}) and how often the error is within 1σ \
         and 2σ (68.3 % and 95.4 % when honest; 1σ honest within {:.0} to {:.0} %).\n",
        HONEST_BAND.0,
        HONEST_BAND.1,
        100.0 * HONEST_COVERAGE.0,
        100.0 * HONEST_COVERAGE.1
    );
    let _ = writeln!(
        s,
        "The reference is what the estimator's model can see: {}.\n",
        if estimand.exact {
            "exact (the injected misalignment with the gimbal noise's effect averaged over \
             its distribution, see `boresight_sim::monte_carlo`)"
        } else {
            "to first order (the gimbal noise's mean folded in as an encoder offset)"
        }
    );
    for e in stats {
        let _ = writeln!(s, "## {} ({} runs)\n", e.estimator, e.runs);
        if let Some([outer, inner]) = e.mean_jitter_arcsec {
            let [camera, tracker] = e.mean_factors.unwrap_or([f64::NAN; 2]);
            let _ = writeln!(
                s,
                "Noise found (mean over runs): gimbal jitter outer {outer:.3}, inner {inner:.3} \
                 arcsec; camera factor {camera:.3}, tracker factor {tracker:.3}; the sandwich \
                 covariance replaced the model's in {} of {} runs.\n",
                e.sandwich_runs, e.runs
            );
        }
        let _ = writeln!(
            s,
            "NEES per parameter: {} ({}).\n",
            opt(e.nees_per_parameter, |v| format!("{v:.3}")),
            if e.nees_full_covariance {
                "full covariance; 1 when honest and unbiased"
            } else {
                "sigmas only; 1 when honest and unbiased"
            }
        );
        let _ = writeln!(
            s,
            "| parameter | mean error (arcsec) | scatter | mean σ | σ / scatter | within 1σ | within 2σ | verdict |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for p in &e.parameters {
            let _ = writeln!(
                s,
                "| {} | {:+.4} ± {:.4} | {:.4} | {:.4} | {} | {} | {} | {} |",
                p.name,
                p.mean_error_arcsec,
                p.mean_error_se_arcsec,
                p.scatter_arcsec,
                p.mean_sigma_arcsec,
                opt(p.ratio, |r| format!("{r:.3}")),
                opt(p.coverage_1sigma, |c| format!("{:.1} %", 100.0 * c)),
                opt(p.coverage_2sigma, |c| format!("{:.1} %", 100.0 * c)),
                sigma_verdict(p)
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "![reported against actual](sigma_check.png)\n\nEach point is one parameter: its mean \
         reported sigma against the scatter of its estimates. On the diagonal the sigma is \
         honest; the grey lines are the {:.2} and {:.2} band; below is optimistic.",
        HONEST_BAND.0, HONEST_BAND.1
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(ratio: Option<f64>, coverage: f64, mean: f64) -> ParameterStats {
        ParameterStats {
            name: "a".into(),
            runs: 200,
            mean_error_arcsec: mean,
            mean_error_se_arcsec: 0.1,
            scatter_arcsec: 1.0,
            mean_sigma_arcsec: ratio.unwrap_or(0.0),
            ratio,
            coverage_1sigma: Some(coverage),
            coverage_2sigma: Some(0.95),
        }
    }

    #[test]
    fn verdicts_follow_the_bands() {
        assert_eq!(sigma_verdict(&p(Some(1.0), 0.68, 0.0)), "honest");
        assert_eq!(sigma_verdict(&p(Some(0.84), 0.60, 0.0)), "optimistic");
        assert_eq!(sigma_verdict(&p(Some(1.16), 0.80, 0.0)), "pessimistic");
        assert_eq!(sigma_verdict(&p(Some(1.0), 0.30, 1.0)), "biased");
        assert_eq!(sigma_verdict(&p(Some(1.0), 0.76, 0.0)), "coverage off");
        assert_eq!(sigma_verdict(&p(None, 0.0, 0.0)), "noise-free");
        let unseen = ParameterStats {
            runs: 0,
            ..p(None, 0.0, 0.0)
        };
        assert_eq!(sigma_verdict(&unseen), "not observable");
    }
}
