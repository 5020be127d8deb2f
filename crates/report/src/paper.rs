//! The paper's reported figures (Gao et al. 2019, `shared/paper/METHOD.md`, "The paper's
//! simulations and results"), kept once, in [`PAPER`], with the number of ours each is put
//! beside ([`Metric`]) and the tolerance within which ours agrees.

/// A number of ours that is put beside one of the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Signed K1 of the estimate of `d_alpha`.
    K1,
    /// Signed K2 of the estimate of `d_beta`.
    K2,
    /// Spread of the kept per-frame `d_alpha'`, degrees.
    Sigma1,
    /// Spread of the kept per-frame `d_beta'`, degrees.
    Sigma2,
    /// The estimate of `d_alpha`, degrees.
    MeanAlpha,
    /// The estimate of `d_beta`, degrees.
    MeanBeta,
    /// Frames (pointings) run.
    Pointings,
    /// Frames with 3 or more catalogue stars in view.
    ThreePlus,
    /// Frames with a camera attitude.
    Solved,
    /// Largest per-frame `|K|` over both angles of an offset sweep.
    SweepMaxK,
    /// Nothing of ours compares directly.
    NotComparable,
}

/// One figure the paper reports.
#[derive(Debug, Clone, Copy)]
pub struct PaperFigure {
    /// What it is, in words.
    pub quantity: &'static str,
    /// As printed in the paper.
    pub printed: &'static str,
    /// Its value.
    pub value: f64,
    /// The number of ours it is compared with.
    pub metric: Metric,
    /// Ours agrees when within this of `value` (about the precision the paper prints, or the
    /// statistical spread of a noisy campaign where that is larger).
    pub tolerance: f64,
    /// Why ours differs, when it does (empty: no difference is expected).
    pub differs_because: &'static str,
}

/// One section of the paper's simulations.
#[derive(Debug, Clone, Copy)]
pub struct PaperSection {
    /// The section number (`Scenario::paper_section`), or `"abstract"`.
    pub section: &'static str,
    /// Our preset that reproduces it.
    pub campaign: &'static str,
    /// The paper's scenario, in words.
    pub scenario: &'static str,
    /// The paper's figure of per-frame estimates, if any.
    pub figure: &'static str,
    /// What it reports.
    pub figures: &'static [PaperFigure],
    /// Always worth saying about the section.
    pub note: &'static str,
}

const fn fig(
    quantity: &'static str,
    printed: &'static str,
    value: f64,
    metric: Metric,
    tolerance: f64,
    differs_because: &'static str,
) -> PaperFigure {
    PaperFigure {
        quantity,
        printed,
        value,
        metric,
        tolerance,
        differs_because,
    }
}

/// A claim of "K = 0" or "sigma = 0" agrees within this: the paper prints no digits, and a
/// noise-free campaign is exact to rounding.
const ZERO_TOL: f64 = 1e-4;

const WHY_NOISE_MEAN: &str = "The paper's noise 0.1 deg x U(0,1) has mean 0.05 deg and the \
encoders do not see it, so every frame carries +0.05 deg on average and no average removes it: \
we expect injected + 0.05. The paper's figure is what a zero-mean noise would give.";

const WHY_REAL_SKY: &str = "The real sky: at a 5 deg field and V <= 6.5 the bundled catalogue \
puts 3 or more stars in far more pointings than the paper's 144 of about 2000.";

const WHY_SOLVED: &str = "We solve (nearly) every frame that has 3+ stars; the paper's \
identification often failed with exactly 3 stars, and it had far fewer such frames (see the row \
above).";

const WHY_RANDOM_K: &str = "With gimbal noise, K is one random draw: its 1-sigma is the \
standard error of the mean over the injected value (see the estimates table); another seed \
gives another K. Our figure agrees when it is within 2 of those sigmas of the paper's.";

const WHY_SIGMA: &str = "For a noise a x U(-1,1) the per-frame spread is a/sqrt(3): 0.289 deg \
for the outer 0.5 deg and 0.144 deg for the inner 0.25 deg. The paper's 0.1475 and 0.0962 fit \
neither that nor a x (U - 1/2) (0.144, 0.072): its 'rand' form is not stated exactly.";

/// The paper's reported results (METHOD.md, "The paper's simulations and results"), by
/// section.
pub const PAPER: &[PaperSection] = &[
    PaperSection {
        section: "3.1.1",
        campaign: "paper-3.1.1",
        scenario: "gimbal scans the full sky, satellite attitude fixed, camera attitude known, no noise; injected 0.75, 1.0 deg",
        figure: "figure 2",
        figures: &[
            fig("K1", "0", 0.0, Metric::K1, ZERO_TOL, ""),
            fig("K2", "0", 0.0, Metric::K2, ZERO_TOL, ""),
            fig("sigma1 (deg)", "0", 0.0, Metric::Sigma1, ZERO_TOL, ""),
            fig("sigma2 (deg)", "0", 0.0, Metric::Sigma2, ZERO_TOL, ""),
        ],
        note: "The paper's T is constant in the camera frame, so a moving gimbal does not \
               disturb it; an encoder zero offset (the physical error) would.",
    },
    PaperSection {
        section: "3.1.2",
        campaign: "paper-3.1.2",
        scenario: "satellite attitude scans the full sky, gimbal at zero, camera attitude known, no noise; injected 0.667, 0.333 deg",
        figure: "figure 3",
        figures: &[
            fig("K1", "about 0", 0.0, Metric::K1, ZERO_TOL, ""),
            fig("K2", "about 0", 0.0, Metric::K2, ZERO_TOL, ""),
        ],
        note: "",
    },
    PaperSection {
        section: "3.1.3",
        campaign: "paper-3.1.3",
        scenario: "sweep of injected offsets at one attitude (pitch 30, yaw 30, roll 60 deg), gimbal at zero, no noise",
        figure: "figure 4",
        figures: &[fig(
            "largest per-frame abs(K) over the sweep (ours: paper's extraction; atan2)",
            "about 0",
            0.0,
            Metric::SweepMaxK,
            ZERO_TOL,
            "arccos T(1,1) is ill-conditioned near cos = 1: its rounding error grows as the offset shrinks.",
        )],
        note: "The paper does not give the sweep's range; the preset sweeps 0.1 to 3 deg on both angles.",
    },
    PaperSection {
        section: "3.2",
        campaign: "paper-3.2",
        scenario: "as 3.1.2 with high-frequency noise 0.1 deg x U(0,1) on each gimbal angle; injected 0.80, 1.05 deg",
        figure: "figure 5",
        figures: &[
            fig(
                "mean d_alpha (deg)",
                "0.80",
                0.80,
                Metric::MeanAlpha,
                0.005,
                WHY_NOISE_MEAN,
            ),
            fig(
                "mean d_beta (deg)",
                "1.05",
                1.05,
                Metric::MeanBeta,
                0.005,
                WHY_NOISE_MEAN,
            ),
        ],
        note: "",
    },
    PaperSection {
        section: "3.3.1",
        campaign: "paper-3.3.1",
        scenario: "star images and lost-in-space identification over a full-sky scan, 5 deg field, V <= 6.5, no noise; injected 1.5, 1.0 deg",
        figure: "figure 6",
        figures: &[
            fig(
                "pointings",
                "about 2000",
                2000.0,
                Metric::Pointings,
                200.0,
                "",
            ),
            fig(
                "pointings with 3+ stars",
                "144",
                144.0,
                Metric::ThreePlus,
                15.0,
                WHY_REAL_SKY,
            ),
            fig(
                "pointings solved",
                "144",
                144.0,
                Metric::Solved,
                15.0,
                WHY_SOLVED,
            ),
            fig(
                "K1 (after the two filters)",
                "0.002",
                0.002,
                Metric::K1,
                0.0005,
                "Noise-free, our pipeline recovers the offset to rounding; the paper's 0.002 is a residual it does not explain (its identification or image processing).",
            ),
            fig("K2", "0", 0.0, Metric::K2, ZERO_TOL, ""),
            fig("sigma1 (deg)", "0", 0.0, Metric::Sigma1, ZERO_TOL, ""),
            fig("sigma2 (deg)", "0", 0.0, Metric::Sigma2, ZERO_TOL, ""),
        ],
        note: "With exactly 3 stars the paper's identification often failed; its fix is the \
               3 deg threshold, not a better identification.",
    },
    PaperSection {
        section: "3.3.2",
        campaign: "paper-3.3.2",
        scenario: "as 3.3.1 plus gimbal noise +-0.5 deg x rand (outer), +-0.25 deg x rand (inner); injected 1.750, 1.125 deg",
        figure: "figure 7",
        figures: &[
            fig(
                "K1 (signed)",
                "-0.0089",
                -0.0089,
                Metric::K1,
                0.0,
                WHY_RANDOM_K,
            ),
            fig(
                "K2 (signed)",
                "0.0068",
                0.0068,
                Metric::K2,
                0.0,
                WHY_RANDOM_K,
            ),
            fig(
                "sigma1 (deg)",
                "0.1475",
                0.1475,
                Metric::Sigma1,
                0.005,
                WHY_SIGMA,
            ),
            fig(
                "sigma2 (deg)",
                "0.0962",
                0.0962,
                Metric::Sigma2,
                0.005,
                WHY_SIGMA,
            ),
        ],
        note: "The preset reads '+-a x rand' as a x U(-1,1) (zero mean).",
    },
    PaperSection {
        section: "abstract",
        campaign: "beyond",
        scenario: "the two-tracker method overall",
        figure: "",
        figures: &[fig(
            "accuracy (arcsec), K",
            "within 25 arcsec, K < 0.01",
            25.0,
            Metric::NotComparable,
            0.0,
            "The paper gives no scenario for this claim. Our `beyond` campaign (full chain model, realistic noise) is the nearest test: read its report.",
        )],
        note: "",
    },
];

/// The paper's section with this number, if it is in [`PAPER`].
pub fn paper_section(section: &str) -> Option<&'static PaperSection> {
    PAPER.iter().find(|s| s.section == section)
}

#[cfg(test)]
mod tests {
    use super::*;

    use boresight_sim::scenario::Scenario;

    #[test]
    fn the_paper_table_covers_every_paper_preset() {
        for (file, text) in boresight_sim::PRESETS {
            let s = Scenario::parse(text, file).unwrap();
            if let Some(sec) = &s.paper_section {
                let p = paper_section(sec)
                    .unwrap_or_else(|| panic!("{file}: section {sec} not in PAPER"));
                assert_eq!(p.campaign, s.name.as_str());
                assert!(!p.figures.is_empty());
            }
        }
    }
}
