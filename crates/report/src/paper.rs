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

/// The misalignment a section of the paper states as its input, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperInputs {
    /// `d_alpha`, degrees.
    pub d_alpha_deg: f64,
    /// `d_beta`, degrees.
    pub d_beta_deg: f64,
    /// The paper labels them "(mean)" (3.2, 3.3.2): static offset plus the gimbal noise's
    /// mean. Our preset then injects the static offsets that, with its noise's mean, make
    /// them, and ours is judged against these values; otherwise they are the static offsets.
    pub as_means: bool,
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
    /// Its stated input misalignment, if it states one (3.1.3 sweeps it).
    pub inputs: Option<PaperInputs>,
    /// The number of frames its statistics come from, where the paper says: a K of a noisy
    /// campaign is judged with the standard error this sample size gives (ours scaled by
    /// `sqrt(our frames / paper frames)`). 3.3.1: 144 solved of about 2000 pointings; 3.3.2 is
    /// "as 3.3.1". `None`: not stated (3.2 reports means only, judged at the printed precision).
    pub paper_frames: Option<u64>,
    /// What it reports.
    pub figures: &'static [PaperFigure],
    /// Always worth saying about the section.
    pub note: &'static str,
}

const fn inputs(d_alpha_deg: f64, d_beta_deg: f64, as_means: bool) -> Option<PaperInputs> {
    Some(PaperInputs {
        d_alpha_deg,
        d_beta_deg,
        as_means,
    })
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

const WHY_REAL_SKY: &str = "The real sky: at a 5 deg field and V <= 6.5 the bundled catalogue \
puts 3 or more stars in far more pointings than the paper's 144 of about 2000.";

const WHY_SOLVED: &str = "We solve (nearly) every frame that has 3+ stars; the paper's \
identification often failed with exactly 3 stars, and it had far fewer such frames (see the row \
above).";

const WHY_RANDOM_K: &str = "With gimbal noise, K is one random draw: its 1-sigma is the \
standard error of the mean over the paper's input, at the paper's sample size; another seed \
gives another K. Our figure agrees when within 2 of those sigmas of the paper's.";

const WHY_ROLL: &str = "Noise-free, our pipeline recovers the offset to rounding. The paper's \
0.002 is what its arccos T(1,1) makes of a camera roll error r: T(1,1) = cos(d_alpha) cos(r) \
(exact for T = Rx(d_beta) Ry(d_alpha) Rz(r); a measurement roll on the left adds a zero-mean \
term -sin(r) sin(d_alpha) sin(d_beta)), so each frame reads about sqrt(d_alpha^2 + r^2) and the \
mean is high by E[r^2] / (2 d_alpha): K1 = E[r^2] / (2 d_alpha^2), 0.002 at d_alpha = 1.5 deg \
for an RMS camera roll error of 1.5 x sqrt(0.004) = 0.095 deg. Measured on 2,000 frames with a \
Gaussian 0.095 deg roll (test \
paper_reading::a_camera_roll_error_of_0_095_deg_rms_gives_the_papers_3_3_1_k1): K1 = 0.0019 on \
the plain mean, 0.0017 after our second filter (the paper gives no rule), which trims r^2's \
tail; 0.105 deg gives 0.0020 after it. A roll on the left leaves T(3,2) unchanged, so K2 stays \
0. Our 3.3.1 camera has no centroid noise and so no roll error; the paper's evidently had one.";

const WHY_SIGMA2: &str = "Unexplained. The reading that fits the inputs' means and sigma1, \
0.25 deg x U(0,1) on the inner angle, gives 0.25 / sqrt(12) = 0.072 deg; 0.25 x U(-1,1) would \
give 0.144 (and 0.289 for sigma1). At the paper's 144 frames a sample sigma of 0.072 scatters \
by 0.072 x sqrt(0.8 / (4 x 144)) = 0.0027 deg (uniform kurtosis 1.8), so 0.0962 is 9 of those \
away: not sampling. No reading of 'rand' we know gives it.";

/// The paper's reported results (METHOD.md, "The paper's simulations and results"), by
/// section.
pub const PAPER: &[PaperSection] = &[
    PaperSection {
        section: "3.1.1",
        campaign: "paper-3.1.1",
        scenario: "gimbal scans the full sky, satellite attitude fixed, camera attitude known, no noise; injected 0.75, 1.0 deg",
        figure: "figure 2",
        inputs: inputs(0.75, 1.0, false),
        paper_frames: None,
        figures: &[
            fig("K1", "0", 0.0, Metric::K1, ZERO_TOL, ""),
            fig("K2", "0", 0.0, Metric::K2, ZERO_TOL, ""),
            fig("sigma1 (deg)", "0", 0.0, Metric::Sigma1, ZERO_TOL, ""),
            fig("sigma2 (deg)", "0", 0.0, Metric::Sigma2, ZERO_TOL, ""),
        ],
        note: "The paper's T is constant in the camera frame, so a moving gimbal does not \
               disturb it, and both extractions are exact on it (arccos up to the sign of \
               d_alpha). An encoder zero offset (the physical error) is another matter. An \
               inner offset is a constant T at every pose. An outer offset da is one only while \
               the inner angle b is zero: with b moving, T's first row is (cos da, \
               -sin da sin b, sin da cos b), so arccos T(1,1) = abs(da) exactly at every pose \
               while atan2(T(1,3), T(1,1)) = atan(tan da cos b), about da cos b, biased toward \
               zero (test paper_reading::an_outer_encoder_offset_is_exact_under_arccos_and_follows_cos_b_under_atan2). \
               Where arccos is biased instead: by a roll, T(1,1) = cos(d_alpha) cos(roll) \
               (see 3.3.1), and near zero, where it is ill-conditioned.",
    },
    PaperSection {
        section: "3.1.2",
        campaign: "paper-3.1.2",
        scenario: "satellite attitude scans the full sky, gimbal at zero, camera attitude known, no noise; injected 0.667, 0.333 deg",
        figure: "figure 3",
        inputs: inputs(0.667, 0.333, false),
        paper_frames: None,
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
        inputs: None,
        paper_frames: None,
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
        scenario: "as 3.1.2 with high-frequency noise 0.1 deg x U(0,1) on each gimbal angle; inputs 0.80, 1.05 deg, labelled \"(mean)\"",
        figure: "figure 5",
        inputs: inputs(0.80, 1.05, true),
        paper_frames: None,
        figures: &[
            fig(
                "mean d_alpha (deg)",
                "0.80",
                0.80,
                Metric::MeanAlpha,
                0.005,
                "",
            ),
            fig(
                "mean d_beta (deg)",
                "1.05",
                1.05,
                Metric::MeanBeta,
                0.005,
                "",
            ),
        ],
        note: "The paper gives no frame count for 3.2; its means are judged at the precision it \
               prints (0.005 deg), which is more than 2 standard errors of a mean of \
               0.1 x U(0,1) noise (0.0289 deg per frame) from 134 frames on.",
    },
    PaperSection {
        section: "3.3.1",
        campaign: "paper-3.3.1",
        scenario: "star images and lost-in-space identification over a full-sky scan, 5 deg field, V <= 6.5, no noise; injected 1.5, 1.0 deg",
        figure: "figure 6",
        inputs: inputs(1.5, 1.0, false),
        paper_frames: Some(144),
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
                WHY_ROLL,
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
        scenario: "as 3.3.1 plus gimbal noise 0.5 deg x rand (outer, \"plus and minus error\"), 0.25 deg x rand (inner); inputs 1.750, 1.125 deg, labelled \"(mean)\"",
        figure: "figure 7",
        inputs: inputs(1.750, 1.125, true),
        paper_frames: Some(144),
        figures: &[
            fig(
                "K1 (signed, against the input mean)",
                "-0.0089",
                -0.0089,
                Metric::K1,
                0.0,
                WHY_RANDOM_K,
            ),
            fig(
                "K2 (signed, against the input mean)",
                "0.0068",
                0.0068,
                Metric::K2,
                0.0,
                WHY_RANDOM_K,
            ),
            fig("sigma1 (deg)", "0.1475", 0.1475, Metric::Sigma1, 0.005, ""),
            fig(
                "sigma2 (deg)",
                "0.0962",
                0.0962,
                Metric::Sigma2,
                0.005,
                WHY_SIGMA2,
            ),
        ],
        note: "The preset reads 'a x rand' as a x U(0,1), as section 3.2 defines rand: the \
               inputs' means (3.3.1's 1.5, 1.0 plus 0.25, 0.125) and sigma1 both fit it. The \
               spreads of the readings: a x U(0,1) gives a / sqrt(12), 0.144 deg outer and \
               0.072 deg inner; a x U(-1,1) (the 'plus and minus' label read literally, zero \
               mean, which would need static 1.750, 1.125) gives a / sqrt(3), 0.289 and \
               0.144 deg. sigma1 = 0.1475 fits the first (0.6 of its sampling spread at 144 \
               frames, 0.0054 deg); sigma2 = 0.0962 fits neither and stays unexplained.",
    },
    PaperSection {
        section: "abstract",
        campaign: "beyond",
        scenario: "the two-tracker method overall",
        figure: "",
        inputs: None,
        paper_frames: None,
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

    use boresight_sim::scenario::{GimbalNoise, Scenario, TruthSpec};

    /// The mean of a preset's unseen gimbal noise, degrees `(outer, inner)`.
    fn noise_mean_deg(n: &GimbalNoise) -> (f64, f64) {
        match *n {
            GimbalNoise::Uniform {
                outer_deg,
                inner_deg,
            } => (0.5 * outer_deg.get(), 0.5 * inner_deg.get()),
            GimbalNoise::None | GimbalNoise::Symmetric { .. } | GimbalNoise::Gaussian { .. } => {
                (0.0, 0.0)
            }
        }
    }

    /// Every preset of a section with stated inputs makes them: static offset plus the gimbal
    /// noise's mean where the paper labels them "(mean)" (exact but for rounding: 1e-12 deg),
    /// the static offset alone otherwise (within the paper's printed precision, 5e-4 deg:
    /// 3.1.2's pi/270 rad prints as 0.667).
    #[test]
    fn each_preset_injects_the_papers_inputs_as_the_paper_states_them() {
        for (file, text) in boresight_sim::PRESETS {
            let s = Scenario::parse(text, file).unwrap();
            let Some(p) = s.paper_section.as_deref().and_then(paper_section) else {
                continue;
            };
            let Some(i) = p.inputs else { continue };
            let TruthSpec::Paper {
                d_alpha_deg,
                d_beta_deg,
            } = s.truth
            else {
                panic!(
                    "{file}: section {} states inputs but the truth is not Paper",
                    p.section
                );
            };
            let (na, nb) = noise_mean_deg(&s.gimbal_noise);
            let (a, b, tol) = if i.as_means {
                (d_alpha_deg.get() + na, d_beta_deg.get() + nb, 1e-12)
            } else {
                assert_eq!(
                    (na, nb),
                    (0.0, 0.0),
                    "{file}: noise mean but inputs not means"
                );
                (d_alpha_deg.get(), d_beta_deg.get(), 5e-4)
            };
            assert!(
                (a - i.d_alpha_deg).abs() < tol && (b - i.d_beta_deg).abs() < tol,
                "{file}: ({a}, {b}) against the paper's ({}, {})",
                i.d_alpha_deg,
                i.d_beta_deg
            );
        }
    }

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
