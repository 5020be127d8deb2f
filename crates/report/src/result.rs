//! One estimator's outcome, whichever path produced it: [`EstimatorResult`].
//!
//! A campaign's [`Summary`] holds the estimators' results against the injected truth
//! ([`PaperSummary`], [`TwoAngleSummary`], [`FullSummary`]; the paper's in degrees, the others'
//! in arcsec), a calibration's [`CalibrationRun`] holds the parameters of the one model it fitted
//! (arcsec, no truth). Both convert into an [`EstimatorResult`]: parameters in arcsec with their
//! 1-sigma and, where a truth is known, the injected value and the z-score. The report section
//! ([`crate::parameters_table`]) and the figure ([`crate::figures::ParametersFigure`]) that show
//! an estimator's outcome take this one type, so a campaign and a calibration show it the same
//! way.

use boresight_sim::summary::{FullSummary, PaperSummary, Summary, TwoAngleSummary};
use boresight_telemetry::calibration::Calibration;
use boresight_telemetry::calibration::ModelKind;

/// Arcseconds in a degree (the summaries' angles in degrees to the view's arcsec).
const ARCSEC_PER_DEG: f64 = 3600.0;

/// Which estimator produced a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// The paper's estimator as published (arccos/arcsin per frame, two filters, mean).
    Paper,
    /// The two-angle estimator (atan2, weighted, robust, with roll).
    TwoAngle,
    /// The full physical chain model (7 parameters).
    Full,
}

impl Estimator {
    /// Its name on the command line and in tables: `paper`, `two-angle`, `full`.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Paper => "paper",
            Estimator::TwoAngle => "two-angle",
            Estimator::Full => "full",
        }
    }

    /// Its name in a report's prose.
    pub fn title(self) -> &'static str {
        match self {
            Estimator::Paper => "the paper's estimator",
            Estimator::TwoAngle => "the two-angle estimator",
            Estimator::Full => "the full chain model",
        }
    }
}

impl From<ModelKind> for Estimator {
    fn from(m: ModelKind) -> Self {
        match m {
            ModelKind::Paper => Estimator::Paper,
            ModelKind::TwoAngle => Estimator::TwoAngle,
            ModelKind::Full => Estimator::Full,
        }
    }
}

/// One estimated parameter, arcsec.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterEstimate {
    /// Its name (`d_alpha`, `base_x`, ...).
    pub name: String,
    /// The estimate, arcsec.
    pub estimate_arcsec: f64,
    /// Its 1-sigma, arcsec (for the paper's estimator the standard error of the mean); `None`
    /// where it is not estimable.
    pub sigma_arcsec: Option<f64>,
    /// The injected truth, arcsec, when known (campaigns).
    pub truth_arcsec: Option<f64>,
}

impl ParameterEstimate {
    /// `(estimate - truth) / sigma`, when the truth is known and the sigma finite and positive.
    pub fn z_score(&self) -> Option<f64> {
        let truth = self.truth_arcsec?;
        let sigma = self.sigma_arcsec.filter(|s| s.is_finite() && *s > 0.0)?;
        Some((self.estimate_arcsec - truth) / sigma)
    }
}

/// An estimator's outcome: its parameters and how many frames it used.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorResult {
    /// The estimator.
    pub estimator: Estimator,
    /// Its parameters, in its order.
    pub parameters: Vec<ParameterEstimate>,
    /// Frames it used (for the paper's estimator, kept by both filters).
    pub frames_used: u64,
    /// Frames given a weight below 1 (down-weighted by the robust loss, or dropped by the
    /// paper's filters).
    pub down_weighted: u64,
}

impl EstimatorResult {
    /// The largest `|z|` over the parameters that have one.
    pub fn max_abs_z(&self) -> Option<f64> {
        self.parameters
            .iter()
            .filter_map(ParameterEstimate::z_score)
            .map(f64::abs)
            .reduce(f64::max)
    }

    /// Whether any parameter has a known truth.
    pub fn has_truth(&self) -> bool {
        self.parameters.iter().any(|p| p.truth_arcsec.is_some())
    }

    /// Every estimator that ran to completion in a campaign, in the order paper, two-angle,
    /// full.
    pub fn from_summary(s: &Summary) -> Vec<Self> {
        let mut out = Vec::new();
        out.extend(s.paper.as_ref().map(|p| Self::paper(p, s.injected_deg)));
        out.extend(
            s.two_angle
                .as_ref()
                .map(|t| Self::two_angle(t, s.injected_deg)),
        );
        out.extend(s.full.as_ref().map(Self::from));
        out
    }

    /// The paper's estimator of a campaign with injected paper angles `injected_deg`.
    pub fn paper(p: &PaperSummary, injected_deg: Option<(f64, f64)>) -> Self {
        let d = |v: f64| v * ARCSEC_PER_DEG;
        let param = |name: &str, est: f64, se: f64, truth: Option<f64>| ParameterEstimate {
            name: name.to_owned(),
            estimate_arcsec: d(est),
            sigma_arcsec: Some(d(se)).filter(|s| s.is_finite()),
            truth_arcsec: truth.map(d),
        };
        Self {
            estimator: Estimator::Paper,
            parameters: vec![
                param(
                    "d_alpha",
                    p.d_alpha_deg,
                    p.standard_error1_deg,
                    injected_deg.map(|i| i.0),
                ),
                param(
                    "d_beta",
                    p.d_beta_deg,
                    p.standard_error2_deg,
                    injected_deg.map(|i| i.1),
                ),
            ],
            frames_used: p.kept,
            down_weighted: p.dropped_first + p.dropped_second,
        }
    }

    /// The two-angle estimator of a campaign with injected paper angles `injected_deg` (the
    /// paper's T has no roll: the injected roll is zero when the angles are known).
    pub fn two_angle(t: &TwoAngleSummary, injected_deg: Option<(f64, f64)>) -> Self {
        let d = |v: f64| v * ARCSEC_PER_DEG;
        let truths = [
            injected_deg.map(|i| d(i.0)),
            injected_deg.map(|i| d(i.1)),
            injected_deg.map(|_| 0.0),
        ];
        let values = [d(t.d_alpha_deg), d(t.d_beta_deg), t.roll_arcsec];
        Self {
            estimator: Estimator::TwoAngle,
            parameters: ["d_alpha", "d_beta", "roll"]
                .iter()
                .zip(values.iter().zip(t.sigma_arcsec.iter().zip(truths)))
                .map(|(name, (&v, (&s, truth)))| ParameterEstimate {
                    name: (*name).to_owned(),
                    estimate_arcsec: v,
                    sigma_arcsec: Some(s).filter(|s| s.is_finite()),
                    truth_arcsec: truth,
                })
                .collect(),
            frames_used: t.frames_used,
            down_weighted: t.down_weighted,
        }
    }
}

impl From<&FullSummary> for EstimatorResult {
    fn from(f: &FullSummary) -> Self {
        Self {
            estimator: Estimator::Full,
            parameters: (0..f.estimate_arcsec.len())
                .map(|k| ParameterEstimate {
                    name: f.names.get(k).cloned().unwrap_or_else(|| format!("p{k}")),
                    estimate_arcsec: f.estimate_arcsec[k],
                    sigma_arcsec: f.sigma_arcsec[k],
                    truth_arcsec: f.truth_arcsec.map(|t| t[k]),
                })
                .collect(),
            frames_used: f.frames_used,
            down_weighted: f.down_weighted,
        }
    }
}

impl From<&Calibration> for EstimatorResult {
    fn from(calibration: &Calibration) -> Self {
        let f = &calibration.file;
        Self {
            estimator: f.model.into(),
            parameters: f
                .parameters
                .iter()
                .map(|p| ParameterEstimate {
                    name: p.name.clone(),
                    estimate_arcsec: p.value_arcsec,
                    sigma_arcsec: p.sigma_arcsec,
                    truth_arcsec: None,
                })
                .collect(),
            frames_used: f.frames.used as u64,
            down_weighted: f.frames.down_weighted_count() as u64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_z_score_needs_a_truth_and_a_positive_sigma() {
        let p = |sigma: Option<f64>, truth: Option<f64>| ParameterEstimate {
            name: "x".into(),
            estimate_arcsec: 12.0,
            sigma_arcsec: sigma,
            truth_arcsec: truth,
        };
        // (12 - 10) / 0.5 = 4, exact in binary.
        assert_eq!(p(Some(0.5), Some(10.0)).z_score(), Some(4.0));
        assert_eq!(p(None, Some(10.0)).z_score(), None);
        assert_eq!(p(Some(0.0), Some(10.0)).z_score(), None);
        assert_eq!(p(Some(0.5), None).z_score(), None);
    }
}
