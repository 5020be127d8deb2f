//! Plate solving of one star image: centroid extraction, lost-in-space identification over a
//! range of image scales, and a least-squares fit of the focal length and attitude on every
//! matched catalogue star.
//!
//! # Primer
//!
//! - [`PlateParams`] (`params.rs`): the image size, the range of horizontal fields of view to
//!   search ([`FovSearch`]), the magnitude limits of the identification database and of the
//!   final matching, the centroid noise and the matching radius.
//! - [`PlateSky`] (`sky.rs`): built once from a [`Catalog`](boresight_catalog::Catalog)
//!   propagated to the epoch of observation: the identification sky
//!   ([`IdentificationSky`](boresight_starid::IdentificationSky), the workspace's one builder)
//!   for the widest field searched, a [`StarIndex`](boresight_catalog::StarIndex) to the
//!   (fainter) matching limit, and the trial focal lengths. Immutable and `Sync`.
//! - [`PlateSolver`] (`solver.rs`): one per thread (extractor and identification scratch).
//!   [`PlateSolver::solve_image`] takes a [`GreyImage`](boresight_detector::GreyImage),
//!   [`PlateSolver::solve_centroids`] a centroid list, and both return a [`PlateSolution`]
//!   (`solution.rs`): a [`PlateStatus`], and when solved a [`PlateFit`] (attitude
//!   `Rotation<Icrs, Camera>`, image centre RA/Dec, fitted focal length and field of view,
//!   matched stars, residual RMS) with [`StageTimes`]. `fit.rs` holds the focal-length and
//!   attitude fit and the final matching.
//!
//! The camera is `boresight_detector::CameraModel::pinhole` (ideal pinhole, principal point at
//! the image centre, `docs/conventions.md`, pixels) at each trial or fitted focal length: its
//! `unproject` and `project` are the plate's, and `boresight_detector::measured_stars` and
//! `flux_magnitude` turn centroids into the identification's input. After the pinhole fit,
//! `lens.rs` refines the camera ([`LensFit`]: radial `k1`, and the principal point when the
//! stars determine it to a pixel) through the same `CameraModel`, and [`WcsHeader`] (`wcs.rs`)
//! writes the fitted plate as a FITS TAN or TAN-SIP header.
//!
//! # Scale search
//!
//! A triangle's sides scale with `1/f`, so an unknown focal length is searched: trial focal
//! lengths spaced by the factor `1 + step` from the nominal outwards (nominal, one step
//! longer, one shorter, ...) across the range, each identified with the scale uncertainty
//! `scale_sigma` that covers half a step. The first trial that solves wins; the focal length is
//! then fitted on the matched stars, and every catalogue star to the matching limit that the
//! fitted camera puts on the image is matched to the nearest centroid within the radius and
//! the fit repeated.

#![deny(missing_docs)]

mod fit;
mod lens;
mod params;
mod sky;
mod solution;
mod solver;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_lens;
mod wcs;

pub use lens::{
    CENTRE_SIGMA_PX, Fitted, K1_CORNER_SIGMA_PX, LensFit, LensModel, MIN_STARS_CENTRE, MIN_STARS_K1,
};
pub use params::{FovSearch, PlateParams};
pub use sky::{MAX_TRIALS, PlateSky};
pub use solution::{Centroid, PlateFit, PlateMatch, PlateSolution, PlateStatus, StageTimes};
pub use solver::PlateSolver;
pub use wcs::{SIP_ORDER, WcsHeader, WcsValue};

use boresight_detector::DetectorError;
use boresight_starid::StarIdError;

/// What can go wrong setting up or running a plate solve. A plate that does not solve is
/// not an error: it is a [`PlateSolution`] with a [`PlateStatus`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlateError {
    /// A parameter is outside its domain.
    #[error("parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// What was expected.
        expected: &'static str,
        /// The value given.
        value: f64,
    },
    /// The image is not the size the sky was built for.
    #[error(
        "{source_name}: image is {width} x {height} px; the solver was set up for {expected_width} x {expected_height} px"
    )]
    WrongImageSize {
        /// The image's name.
        source_name: String,
        /// Its width, pixels.
        width: u32,
        /// Its height, pixels.
        height: u32,
        /// The width set up, pixels.
        expected_width: u32,
        /// The height set up, pixels.
        expected_height: u32,
    },
    /// The star identification refused its input or parameters. (The message holds the
    /// inner error; it is not also a `source`, so an error chain prints it once.)
    #[error("star identification: {0}")]
    StarId(StarIdError),
    /// The camera model of a trial focal length was refused (cannot happen for parameters
    /// that [`PlateParams`] accepts; kept so that no input panics).
    #[error("camera model: {0}")]
    Camera(DetectorError),
}

impl From<StarIdError> for PlateError {
    fn from(e: StarIdError) -> Self {
        Self::StarId(e)
    }
}

impl From<DetectorError> for PlateError {
    fn from(e: DetectorError) -> Self {
        Self::Camera(e)
    }
}
