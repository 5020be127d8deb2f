//! What a plate solve returns: its status, the fitted plate with its matched stars, and the
//! stage times; and the centroid it takes.

use boresight_detector::{CameraModel, Detection};

use crate::LensFit;
use boresight_frames::{Camera, Icrs, Rotation};

/// One centroid given to [`PlateSolver::solve_centroids`](crate::PlateSolver::solve_centroids).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Centroid {
    /// Pixels, x right from the image's left edge.
    pub x: f64,
    /// Pixels, y down from the image's top edge.
    pub y: f64,
    /// Background-subtracted flux (any unit), if measured.
    pub flux: Option<f64>,
}

impl From<&Detection> for Centroid {
    fn from(d: &Detection) -> Self {
        Self {
            x: d.x,
            y: d.y,
            flux: Some(d.flux),
        }
    }
}

/// How a plate solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlateStatus {
    /// Identified and fitted.
    Solved,
    /// Fewer than three usable centroids.
    TooFewStars,
    /// No trial scale gave an identification.
    NoMatch,
    /// Some trial scale gave more than one interpretation and none gave one.
    Ambiguous,
}

impl PlateStatus {
    /// The status word written in files (`solved`, `too_few_stars`, `no_match`, `ambiguous`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::TooFewStars => "too_few_stars",
            Self::NoMatch => "no_match",
            Self::Ambiguous => "ambiguous",
        }
    }
}

/// A catalogue star matched to a centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateMatch {
    /// Hipparcos number.
    pub hip: u32,
    /// V magnitude.
    pub v_mag: f64,
    /// Index of the centroid in the list solved.
    pub centroid: usize,
    /// The centroid, pixels.
    pub x: f64,
    /// The centroid, pixels.
    pub y: f64,
    /// Angle between the centroid's direction and the star's under the fit, arcsec.
    pub residual_arcsec: f64,
    /// The catalogue star's right ascension at the catalogue's epoch, degrees in `[0, 360)`.
    pub ra_deg: f64,
    /// The catalogue star's declination, degrees.
    pub dec_deg: f64,
}

/// The fitted plate.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateFit {
    /// ICRS -> camera attitude.
    pub attitude: Rotation<Icrs, Camera>,
    /// Right ascension of the image centre (pixel `(W/2, H/2)`; the camera's +z when the
    /// principal point is there), degrees in `[0, 360)`.
    pub centre_ra_deg: f64,
    /// Declination of the image centre, degrees.
    pub centre_dec_deg: f64,
    /// Fitted focal length, pixels.
    pub focal_px: f64,
    /// The horizontal field of view of the fitted focal length, `2 atan(W / 2f)`, degrees.
    pub fov_deg: f64,
    /// The trial focal length that identified, pixels.
    pub trial_focal_px: f64,
    /// Stars matched by the identification itself (before the final matching).
    pub identified: usize,
    /// Every matched star.
    pub matched: Vec<PlateMatch>,
    /// RMS of the match residuals under the kept camera model, arcsec.
    pub residual_rms_arcsec: f64,
    /// The fitted camera (focal length, principal point, radial distortion): the attitude's
    /// camera frame and the pixels of the matched stars are its.
    pub camera: CameraModel,
    /// The lens fit: the model kept, its parameters with sigmas, and the pinhole's RMS on
    /// the same stars (`lens.rs`).
    pub lens: LensFit,
}

/// Wall time of each stage of one solve, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Centroid extraction (0 for [`PlateSolver::solve_centroids`](crate::PlateSolver::solve_centroids)).
    pub extract_s: f64,
    /// Star identification over the trial scales.
    pub identify_s: f64,
    /// Focal-length fit and final matching.
    pub fit_s: f64,
}

impl StageTimes {
    /// Sum of the stages.
    pub fn total_s(&self) -> f64 {
        self.extract_s + self.identify_s + self.fit_s
    }
}

/// The result of one plate solve.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateSolution {
    /// How it ended.
    pub status: PlateStatus,
    /// The fit, when solved.
    pub fit: Option<PlateFit>,
    /// Centroids found (or given) and the number used (after dropping non-finite ones and
    /// capping at `max_stars`).
    pub centroids: usize,
    /// Centroids used.
    pub used: usize,
    /// Trial focal lengths tried.
    pub trials_tried: usize,
    /// Stage times.
    pub times: StageTimes,
}
