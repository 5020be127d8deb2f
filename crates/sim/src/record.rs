//! One row of `frames.csv`: the truth, the measurements, the identification outcome and the
//! per-frame estimates of one frame.
//!
//! The row holds everything the estimators need, so a campaign's summary can be computed again
//! from `frames.csv` alone (that is how shards merge into exactly the output of a single run).
//! Angles in degrees, small errors in arcseconds, quaternions scalar first with `w >= 0`.

use serde::{Deserialize, Serialize};

use boresight_starid::{SolutionCheck, SolutionErrors};

/// The outcome of obtaining the camera attitude for one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraStatus {
    /// Assumed known (the paper's 3.1-3.2).
    #[default]
    Known,
    /// Identified and solved.
    Solved,
    /// Fewer than 3 stars in the frame.
    TooFewStars,
    /// No catalogue triangle matched.
    NoMatch,
    /// More than one candidate survived: not guessed.
    Ambiguous,
}

impl CameraStatus {
    /// Whether the frame has a camera attitude.
    pub fn has_attitude(self) -> bool {
        matches!(self, Self::Known | Self::Solved)
    }
}

/// A solution whose boresight is further than this from the truth is false, arcsec: the
/// workspace's one rule, [`SolutionCheck::CAMPAIGN`].
pub const FALSE_BORESIGHT_ARCSEC: f64 = SolutionCheck::CAMPAIGN.boresight_arcsec;
/// A solution whose rotation is further than this from the truth is false, arcsec (0.1 deg):
/// [`SolutionCheck::CAMPAIGN`].
pub const FALSE_ROTATION_ARCSEC: f64 = SolutionCheck::CAMPAIGN.rotation_arcsec;

/// One frame of a campaign, as written to `frames.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Frame index.
    pub frame: u64,
    /// Time, seconds.
    pub time_s: f64,
    /// Measured tracker attitude (ICRS to tracker), `w`.
    pub tracker_qw: f64,
    /// Measured tracker attitude, `x`.
    pub tracker_qx: f64,
    /// Measured tracker attitude, `y`.
    pub tracker_qy: f64,
    /// Measured tracker attitude, `z`.
    pub tracker_qz: f64,
    /// Outer encoder reading, degrees.
    pub outer_deg: f64,
    /// Inner encoder reading, degrees.
    pub inner_deg: f64,
    /// True outer angle (reading plus unseen motion), degrees.
    pub true_outer_deg: f64,
    /// True inner angle, degrees.
    pub true_inner_deg: f64,
    /// True camera boresight right ascension, degrees.
    pub true_ra_deg: f64,
    /// True camera boresight declination, degrees.
    pub true_dec_deg: f64,
    /// How the camera attitude was obtained.
    pub status: CameraStatus,
    /// Catalogue stars in the field (to the limiting magnitude).
    pub stars_in_view: u32,
    /// Centroids handed to the identification (after drops, with false stars).
    pub centroids: u32,
    /// Stars matched by the identification.
    pub matched: u32,
    /// Measured camera attitude (ICRS to camera), `w`; empty without a solution.
    pub camera_qw: Option<f64>,
    /// Measured camera attitude, `x`.
    pub camera_qx: Option<f64>,
    /// Measured camera attitude, `y`.
    pub camera_qy: Option<f64>,
    /// Measured camera attitude, `z`.
    pub camera_qz: Option<f64>,
    /// 1-sigma of the camera attitude about camera x, arcsec.
    pub camera_sigma_x_arcsec: Option<f64>,
    /// 1-sigma about camera y, arcsec.
    pub camera_sigma_y_arcsec: Option<f64>,
    /// 1-sigma about camera z (roll), arcsec.
    pub camera_sigma_roll_arcsec: Option<f64>,
    /// Covariance of the camera attitude between camera x and y, arcsec^2: with the three
    /// sigmas, the full 3x3 covariance of the solution (QUEST's, with its correlations; zero
    /// for a known camera). Absent in files written before it existed.
    #[serde(default)]
    pub camera_cov_xy_arcsec2: Option<f64>,
    /// Covariance between camera x and roll, arcsec^2.
    #[serde(default)]
    pub camera_cov_xz_arcsec2: Option<f64>,
    /// Covariance between camera y and roll, arcsec^2.
    #[serde(default)]
    pub camera_cov_yz_arcsec2: Option<f64>,
    /// Error of the measured camera attitude against the truth (rotation angle), arcsec.
    pub camera_error_arcsec: Option<f64>,
    /// Angle between the measured and the true boresight, arcsec.
    pub camera_boresight_error_arcsec: Option<f64>,
    /// The injected `d_alpha` of this frame (paper truths only), degrees.
    pub injected_d_alpha_deg: Option<f64>,
    /// The injected `d_beta` of this frame (paper truths only), degrees.
    pub injected_d_beta_deg: Option<f64>,
    /// The paper's per-frame `d_alpha' = arccos T(1,1)`, degrees.
    pub paper_d_alpha_deg: Option<f64>,
    /// The paper's per-frame `d_beta' = arcsin T(3,2)`, degrees.
    pub paper_d_beta_deg: Option<f64>,
    /// Exact per-frame `d_alpha = atan2(T(1,3), T(1,1))`, degrees.
    pub exact_d_alpha_deg: Option<f64>,
    /// Exact per-frame `d_beta = atan2(T(3,2), T(2,2))`, degrees.
    pub exact_d_beta_deg: Option<f64>,
    /// Per-frame roll of `T` (z of its rotation vector), arcsec.
    pub roll_arcsec: Option<f64>,
}

impl FrameRecord {
    /// The camera's covariance `(xx, xy, xz, yy, yz, zz)`, arcsec^2, with each sigma raised to
    /// at least `floor_arcsec` (noise-free campaigns record zero; a weight needs a positive
    /// definite covariance): the recorded correlations on the floored sigmas, so that a
    /// positive definite record stays so. Without the covariance columns (older files) the
    /// correlations are zero. `None` without the three sigmas.
    pub fn camera_covariance_arcsec2(&self, floor_arcsec: f64) -> Option<[f64; 6]> {
        let raw = [
            self.camera_sigma_x_arcsec?,
            self.camera_sigma_y_arcsec?,
            self.camera_sigma_roll_arcsec?,
        ];
        let s = raw.map(|v| {
            if v.is_finite() {
                v.max(floor_arcsec)
            } else {
                floor_arcsec
            }
        });
        let corr = |c: Option<f64>, i: usize, j: usize| match c {
            Some(c) if raw[i] > 0.0 && raw[j] > 0.0 => c / (raw[i] * raw[j]),
            _ => 0.0,
        };
        let (rxy, rxz, ryz) = (
            corr(self.camera_cov_xy_arcsec2, 0, 1),
            corr(self.camera_cov_xz_arcsec2, 0, 2),
            corr(self.camera_cov_yz_arcsec2, 1, 2),
        );
        Some([
            s[0] * s[0],
            rxy * s[0] * s[1],
            rxz * s[0] * s[2],
            s[1] * s[1],
            ryz * s[1] * s[2],
            s[2] * s[2],
        ])
    }

    /// Whether the frame has a camera attitude that is wrong by the workspace's rule,
    /// [`SolutionCheck::CAMPAIGN`]: boresight more than 36 arcsec or rotation more than 0.1
    /// degree from the truth. A row without the errors (no truth) is not judged false.
    pub fn is_false_solution(&self) -> bool {
        self.status.has_attitude()
            && SolutionCheck::CAMPAIGN
                .judge_errors(&SolutionErrors {
                    boresight_arcsec: self.camera_boresight_error_arcsec.unwrap_or(0.0),
                    rotation_arcsec: self.camera_error_arcsec.unwrap_or(0.0),
                })
                .is_false()
    }
}
