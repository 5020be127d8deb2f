//! The crate's error type for bad camera parameters, bad images and bad simulation settings.

use thiserror::Error;

/// What went wrong building a camera, reading an image or configuring a simulation.
///
/// Every variant names the offending field or source and says what was expected.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DetectorError {
    /// A camera (or simulation) parameter is out of its valid range.
    #[error("bad camera parameter `{field}` = {value}: expected {expected}")]
    BadParameter {
        /// The parameter's name, as in [`crate::CameraParams`].
        field: &'static str,
        /// The value given.
        value: f64,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// The principal point lies outside the image.
    #[error(
        "principal point ({cx}, {cy}) px lies outside the {width} x {height} px image: expected 0 <= cx <= width and 0 <= cy <= height"
    )]
    PrincipalPointOutside {
        /// Principal point x, pixels.
        cx: f64,
        /// Principal point y, pixels.
        cy: f64,
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
    },
    /// The radial distortion folds over (stops being monotonic) inside the image, so pixel
    /// positions there would not map back to one direction.
    #[error(
        "radial distortion k1 = {k1}, k2 = {k2} is not monotonic out to the image corner (normalised radius {corner_radius}): expected 1 + 3 k1 r^2 + 5 k2 r^4 > 0 there"
    )]
    DistortionFolds {
        /// Brown k1.
        k1: f64,
        /// Brown k2.
        k2: f64,
        /// The corner's radius in normalised (distorted) image coordinates.
        corner_radius: f64,
    },
    /// An image could not be decoded or is not usable.
    #[error("image `{source_name}`: {reason}")]
    BadImage {
        /// Where the bytes came from (a file name).
        source_name: String,
        /// What is wrong, and what was expected.
        reason: String,
    },
    /// A FITS image's header or data is not usable: the keyword (or `data unit`) at fault.
    #[error("FITS image `{source_name}`, {keyword}: {reason}")]
    BadFits {
        /// Where the bytes came from (a file name).
        source_name: String,
        /// The header keyword at fault (`NAXIS1`, `BITPIX`, ...), or `header` / `data unit`.
        keyword: String,
        /// What is wrong, and what was expected.
        reason: String,
    },
}

/// One range check of a parameter: its name, its value, whether it is valid, and what a valid
/// value looks like.
pub(crate) type FieldCheck = (&'static str, f64, bool, &'static str);

/// The first failing check as a [`DetectorError::BadParameter`]; a non-finite value fails.
pub(crate) fn check_fields(checks: &[FieldCheck]) -> Result<(), DetectorError> {
    for &(field, value, ok, expected) in checks {
        if !(ok && value.is_finite()) {
            return Err(DetectorError::BadParameter {
                field,
                value,
                expected,
            });
        }
    }
    Ok(())
}
