//! Lost-in-space and prior-cone identification of one frame.
//!
//! For each triangle of measured stars (brightest first: `(0,1,2), (0,1,3), (0,2,3), (1,2,3),
//! (0,1,4), ...`):
//!
//! 1. its three sides and their covariance from the centroid noise (plus a focal-scale term);
//! 2. a box query in the triangle tree (the chi-square ellipsoid's bounding box);
//! 3. for every candidate and every vertex correspondence, a chi-square gate on the three
//!    sides, the handedness (sign of the triple product), magnitude consistency, and the prior
//!    cone when one is given;
//! 4. the hypothesis's attitude from its three pairs;
//! 5. with more than three stars, verification: the catalogue stars the hypothesis puts in the
//!    field are matched to the other centroids, and the hypothesis is accepted when the
//!    probability that a wrong attitude matches as many (binomial tail, times the number of
//!    hypotheses tried) is below [`SolverParams::false_match_probability`].
//!
//! With exactly three stars nothing is left to verify with: the frame is solved only when one
//! interpretation survives the gates, and is [`Outcome::Ambiguous`] otherwise.

mod pool;
mod probability;
mod solver;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_properties;
mod triangle;

pub use pool::{
    BatchError, BatchFrame, BatchResult, MIN_POOL_DOF, NoisePool, PooledNoise, identify_batch,
    scale_sigmas,
};
pub use solver::Solver;

use nalgebra::Matrix3;

use boresight_frames::{Camera, Icrs, Rotation, UnitVector};

/// One measured star of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredStar {
    /// Direction in the camera frame.
    pub direction: UnitVector<Camera>,
    /// One-axis standard deviation of the direction, radians (centroid sigma / focal length).
    pub sigma_rad: f64,
    /// Instrumental magnitude (any zero point: only differences are used), if measured.
    pub magnitude: Option<f64>,
}

/// A prior attitude and the radius of the cone it is trusted to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prior {
    /// Predicted ICRS -> camera attitude.
    pub attitude: Rotation<Icrs, Camera>,
    /// The true attitude is within this rotation angle of the prediction, radians.
    pub radius_rad: f64,
}

/// Tuning of the identification. The defaults are the values measured in `docs/starid.md`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverParams {
    /// Triangles are formed from this many brightest stars at most. Default 10 (8 until
    /// 2026-12-25: with 6 or 7 false detections among a frame's brightest, 12 of 691 frames
    /// of 4 or more real stars of the issue 18 bench found no true triangle; 1 with 10).
    pub max_triangle_stars: usize,
    /// Chi-square gate on the three sides of a triangle (3 degrees of freedom). Default 21.1:
    /// the true triangle fails it with probability 1e-4.
    pub triangle_gate_chi2: f64,
    /// Chi-square gate for matching a predicted star to a centroid (2 degrees of freedom).
    /// Default 18.4: probability 1e-4 of missing a true match.
    pub match_gate_chi2: f64,
    /// Relative uncertainty of the measured angular scale (focal length), one sigma. It adds a
    /// fully correlated term to the side covariance. Default 2e-5.
    pub scale_sigma: f64,
    /// Largest accepted difference between measured and catalogue pairwise magnitude
    /// differences; `None` disables the magnitude check. Default 1.0 mag.
    pub magnitude_tolerance: Option<f64>,
    /// Largest accepted probability that a wrong hypothesis verifies as well as the accepted
    /// one. Default 1e-3.
    pub false_match_probability: f64,
    /// Handedness is checked only when the triple product exceeds this many of its sigmas.
    pub handedness_sigmas: f64,
    /// Two hypotheses closer than this (rotation angle, rad) are one interpretation.
    pub same_attitude_rad: f64,
    /// Upper bound on the gated hypotheses examined in one frame (bounds the time per frame).
    pub max_hypotheses: usize,
    /// Only the first (brightest) this many stars of a frame are used, for triangles and for
    /// verification; the rest are ignored. Verification is linear in it, so with
    /// `max_hypotheses` it bounds the time per frame. Default 200.
    pub max_stars: usize,
    /// With more than three stars and no verified hypothesis, accept a single surviving
    /// triangle interpretation (the extra centroids are then unexplained). Default false.
    /// Risk: with 4 or more stars the unmatched centroids are not explained, so only the
    /// predicted-but-unseen test and the uniqueness of the interpretation guard it.
    pub accept_unverified_unique: bool,
    /// The given sigmas are the measured noise (the pooled second pass of
    /// [`identify_batch`]): a frame solved at them whose residuals are within their 99 %
    /// chi-square quantile keeps their covariance, not the residuals' chance estimate.
    /// Default false (the residuals' estimate scales the covariance when above 1).
    pub noise_known: bool,
    /// The centroid noise is searched: the frame is tried with the given sigmas, then with
    /// them multiplied by `noise_step`, `noise_step^2`, ... up to `max_noise_scale` (default
    /// 2.5 and 10: with the CLI's 0.1 px, the levels 0.1, 0.25, 0.625 and 1 px). The first
    /// level that solves wins; the hypotheses of every level count in the look-elsewhere
    /// factor. `max_noise_scale = 1` turns the search off. Frames of exactly three stars are
    /// tried at the given sigmas only (nothing verifies their triangle).
    pub noise_step: f64,
    /// See [`SolverParams::noise_step`].
    pub max_noise_scale: f64,
    /// Probability that a catalogue star brighter than the frame's detection limit (less
    /// [`SolverParams::unseen_margin_mag`]) and well inside the field is missing from the
    /// frame on the true attitude (dropped, blended, outside `max_stars`). Default 0.2.
    pub unseen_miss_probability: f64,
    /// A predicted star counts as "should be seen" when its V is brighter than the faintest
    /// matched star's V by more than this. Default 0.5 mag.
    pub unseen_margin_mag: f64,
    /// A candidate is refused when the probability that the true attitude leaves as many
    /// predicted bright stars unseen (binomial tail with `unseen_miss_probability`) is below
    /// this. Default 1e-3.
    pub unseen_probability: f64,
    /// The stated accuracy: a solution whose boresight sigma (the root sum square of the two
    /// tilt axes) exceeds this is [`Outcome::Undetermined`]. Default 12 arcsec (36 arcsec at
    /// 3 sigma, the false-solution rule's boresight bound).
    pub max_boresight_sigma_rad: f64,
    /// The stated accuracy about the boresight: a solution whose roll sigma exceeds this is
    /// [`Outcome::Undetermined`]. Default 120 arcsec (0.1 degree at 3 sigma).
    pub max_roll_sigma_rad: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            max_triangle_stars: 10,
            triangle_gate_chi2: 21.1,
            match_gate_chi2: 18.4,
            scale_sigma: 2e-5,
            magnitude_tolerance: Some(1.0),
            false_match_probability: 1e-3,
            handedness_sigmas: 5.0,
            same_attitude_rad: 1e-3,
            max_hypotheses: 200,
            max_stars: 200,
            accept_unverified_unique: false,
            noise_known: false,
            noise_step: 2.5,
            max_noise_scale: 10.0,
            unseen_miss_probability: 0.2,
            unseen_margin_mag: 0.5,
            unseen_probability: 1e-3,
            max_boresight_sigma_rad: 12.0 / boresight_frames::ARCSEC_PER_RAD,
            max_roll_sigma_rad: 120.0 / boresight_frames::ARCSEC_PER_RAD,
        }
    }
}

/// A measured star matched to a catalogue star.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Match {
    /// Index of the measured star in the frame's list.
    pub measured: usize,
    /// Database index of the catalogue star.
    pub catalog: usize,
    /// Its HIP number.
    pub hip: u32,
}

/// Why a solution was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Basis {
    /// Verified by stars beyond the triangle.
    Verified,
    /// The only interpretation of the frame that survived the gates (three-star rule).
    UniqueTriangle,
}

/// An identified frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// ICRS -> camera attitude, solved from every matched star.
    pub attitude: Rotation<Icrs, Camera>,
    /// Covariance of the attitude error as a small rotation vector in the camera frame
    /// (about camera x, y, and z = roll about the boresight), rad^2. From the sigmas of the
    /// level that solved, scaled up by the residuals' chi-square per degree of freedom when
    /// that exceeds 1 (the noise estimated from the frame).
    pub covariance: Matrix3<f64>,
    /// The matched stars.
    pub matched: Vec<Match>,
    /// Why it was accepted.
    pub basis: Basis,
    /// For [`Basis::Verified`], the probability that a wrong hypothesis verified as well.
    pub false_match_probability: Option<f64>,
    /// RMS angle between the matched measured and catalogue directions, radians.
    pub residual_rms_rad: f64,
    /// Chi-square of the matched stars' residuals against the sigmas the stars were given
    /// (their `sigma_rad` as passed to [`Solver::identify`], not the searched level's): the
    /// sum of each residual angle squared over its star's sigma squared, with `2 n - 3`
    /// degrees of freedom for `n` matched stars. `residual_chi2 / (2 n - 3)` estimates
    /// `(noise / given sigma)^2`; [`NoisePool`] pools it over the frames of one camera.
    pub residual_chi2: f64,
    /// The factor by which the given star sigmas were multiplied: the noise level that solved
    /// times the residuals' estimate (`sqrt(chi2 / dof)`, when above 1).
    pub noise_scale: f64,
    /// Catalogue stars predicted well inside the field brighter than the frame's limit (the
    /// faintest matched star's V less the margin), beyond the triangle.
    pub predicted_bright: u32,
    /// Of those, the ones no centroid matched.
    pub unseen_bright: u32,
}

impl Solution {
    /// One-sigma error of the boresight (camera +z) direction, radians: the root sum square of
    /// the tilts about camera x and y (`sqrt(C_xx + C_yy)`).
    pub fn boresight_sigma_rad(&self) -> f64 {
        (self.covariance[(0, 0)] + self.covariance[(1, 1)])
            .max(0.0)
            .sqrt()
    }

    /// One-sigma error of the roll about the boresight, radians (`sqrt(C_zz)`).
    pub fn roll_sigma_rad(&self) -> f64 {
        self.covariance[(2, 2)].max(0.0).sqrt()
    }
}

/// One interpretation of an ambiguous frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The attitude this interpretation implies.
    pub attitude: Rotation<Icrs, Camera>,
    /// Its triangle's three matches.
    pub matched: [Match; 3],
    /// Chi-square of the triangle's sides.
    pub chi2: f64,
}

/// What the identification concluded.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Identified, and the attitude meets the stated accuracy
    /// ([`SolverParams::max_boresight_sigma_rad`], [`SolverParams::max_roll_sigma_rad`]).
    Solved(Solution),
    /// Identified (every test passed), but the attitude's sigma exceeds the stated accuracy
    /// (typically the roll of three or four close stars): the stars are right, the attitude
    /// is only as good as its covariance says.
    Undetermined(Solution),
    /// Fewer than three stars.
    TooFewStars {
        /// Stars in the frame.
        stars: usize,
    },
    /// No interpretation survived the gates (or none verified).
    NoMatch,
    /// More than one interpretation survived; none was chosen.
    Ambiguous {
        /// The surviving interpretations (at most [`MAX_REPORTED_CANDIDATES`]).
        candidates: Vec<Candidate>,
    },
}

/// The most interpretations an [`Outcome::Ambiguous`] lists.
pub const MAX_REPORTED_CANDIDATES: usize = 8;

/// Why the best candidate of an unsolved frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// No catalogue star predicted in the field matched another centroid.
    NoVerifyingStar,
    /// The extra matches are too few: a wrong attitude would match as many with a
    /// probability above [`SolverParams::false_match_probability`].
    FalseMatchProbability,
    /// Too many catalogue stars brighter than the frame's limit are predicted in the field
    /// but not observed.
    UnseenStars,
    /// More than one interpretation survived the gates.
    NotUnique,
    /// The frame has more than three stars and no candidate verified
    /// ([`SolverParams::accept_unverified_unique`] is off).
    Unverified,
    /// The frame's work budget was spent during its verification (a tolerance so wide that
    /// every centroid is within reach of every predicted star).
    WorkBudget,
}

impl Rejection {
    /// A short snake_case name (for JSON).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::NoVerifyingStar => "no_verifying_star",
            Self::FalseMatchProbability => "false_match_probability",
            Self::UnseenStars => "unseen_stars",
            Self::NotUnique => "not_unique",
            Self::Unverified => "unverified",
            Self::WorkBudget => "work_budget",
        }
    }
}

/// The candidate of an unsolved frame that came closest, and why it failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BestCandidate {
    /// HIP numbers of its triangle.
    pub hips: [u32; 3],
    /// Its triangle's measured stars.
    pub measured: [usize; 3],
    /// Catalogue stars it predicts in the field beyond the triangle.
    pub predicted: u32,
    /// Of those, the ones matched to a centroid.
    pub matched: u32,
    /// Predicted bright stars (see [`Solution::predicted_bright`]) and how many were unseen.
    pub predicted_bright: u32,
    /// See [`BestCandidate::predicted_bright`].
    pub unseen_bright: u32,
    /// The false-match probability of its verification (1 when nothing matched).
    pub false_match_probability: f64,
    /// Why it was refused.
    pub rejection: Rejection,
}

/// Counters of the work done on one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Diagnostics {
    /// Stars of the frame looked at (at most [`SolverParams::max_stars`]).
    pub stars_used: u32,
    /// Noise levels searched.
    pub noise_levels: u32,
    /// The best refused candidate (unsolved frames), if any hypothesis was formed.
    pub best: Option<BestCandidate>,
    /// Measured triangles looked up.
    pub triangles: u32,
    /// Catalogue triangles walked by the range queries, over every level, those of a query
    /// skipped as unselective (more than 4,096) included: the frame's work budget stops the
    /// search once it exceeds 16,384.
    pub tree_candidates: u32,
    /// Tree keys compared against the query boxes: the cost of the walks (a leaf's keys are
    /// tested one by one), whatever they returned.
    pub tree_keys_examined: u64,
    /// Vertex correspondences that passed every gate.
    pub hypotheses: u32,
    /// Hypotheses verified against the other stars.
    pub verifications: u32,
    /// Distinct interpretations among the gated hypotheses.
    pub interpretations: u32,
    /// Match tests of the verifications: each catalogue star a hypothesis predicts near the
    /// field, and each centroid within the gate's reach of one along the camera's x axis. The
    /// search stops once they exceed 2^17 (131,072), plus at most one verification's.
    pub match_tests: u64,
    /// The search stopped because the frame's work budget (catalogue triangles walked or match
    /// tests) was spent: a wider search might have found more.
    pub budget_spent: bool,
    /// The triangle whose hypothesis verified (a [`Basis::Verified`] answer), for a second
    /// pass over the same frame to try first ([`Solver::identify_from`]).
    pub verified: Option<VerifiedTriangle>,
}

/// The triangle of a verified answer: its measured stars (brightest-first indices,
/// increasing), the catalogue star matched to each, and the hypotheses tried up to and with
/// it (the look-elsewhere factor of its false-match probability).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VerifiedTriangle {
    /// Indices of its three measured stars.
    pub measured: [usize; 3],
    /// The database star matched to each (same order).
    pub catalog: [usize; 3],
    /// Hypotheses tried in the frame when it verified.
    pub hypotheses_tried: usize,
}

/// The result of identifying one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// The conclusion.
    pub outcome: Outcome,
    /// The work done.
    pub diagnostics: Diagnostics,
}

impl Identification {
    /// The solution, when solved (to the stated accuracy).
    pub fn solution(&self) -> Option<&Solution> {
        match &self.outcome {
            Outcome::Solved(solution) => Some(solution),
            _ => None,
        }
    }

    /// The solution, when the stars are identified, whether or not the attitude meets the
    /// stated accuracy ([`Outcome::Solved`] or [`Outcome::Undetermined`]).
    pub fn identified(&self) -> Option<&Solution> {
        match &self.outcome {
            Outcome::Solved(solution) | Outcome::Undetermined(solution) => Some(solution),
            _ => None,
        }
    }
}
