//! What the tracking camera sees: the camera model, the stars in view, simulated centroids
//! and images, and the extraction of centroids from real images.
//!
//! # Primer
//!
//! - [`CameraModel`] maps directions in the [`boresight_frames::Camera`] frame to pixel
//!   positions and back (pinhole, optional Brown radial distortion). Pixel convention: x to
//!   the right, y down, origin at the top-left corner of the image, pixel column `i` centred
//!   at `x = i + 0.5`; camera +z is the optical axis, +x image right, +y image down.
//!   [`CameraModel::paper`] is the paper's camera (5 degrees, 1024 x 1024 px).
//! - [`Photometry`] turns a V magnitude into photo-electrons (stated zero point);
//!   [`Sensor`] holds the PSF, background, dark, read noise and ADC, and the theoretical
//!   centroid error that follows from them.
//! - [`SkyView`] lists the catalogue stars on the image for an attitude
//!   `Rotation<Icrs, Camera>`, with pixel positions and expected signals.
//! - Two fidelities: [`CentroidSimulator`] makes noisy centroids directly (microseconds per
//!   frame); [`Renderer`] draws an image and [`Extractor`] finds the stars in it (or in a real
//!   image decoded by [`GreyImage::decode`]: PNG, TIFF or FITS).
//! - [`frames_file`] reads and writes FRAMES.json, the interchange format of measured
//!   centroids used by star identification.
//!
//! All randomness comes from a generator the caller passes in (`&mut impl rand::Rng`).
//!
//! ```
//! use boresight_detector::CameraModel;
//! let camera = CameraModel::pinhole(1024, 1024, 5.0)?;
//! let v = camera.unproject([100.5, 200.5]);
//! let p = camera.project(&v).unwrap_or_default();
//! assert!((p[0] - 100.5).abs() < 1e-9 && (p[1] - 200.5).abs() < 1e-9);
//! # Ok::<(), boresight_detector::DetectorError>(())
//! ```

#![deny(missing_docs)]

pub mod camera;
pub mod centroid_sim;
mod error;
pub mod extract;
mod fits;
pub mod frames_file;
pub mod measured;
pub mod photometry;
mod raster;
pub mod render;
pub mod sensor;
pub mod view;

pub use camera::{CameraModel, CameraParams, Parity};
pub use centroid_sim::{
    CentroidNoise, CentroidSimParams, CentroidSimulator, SimCentroid, SimFrame,
};
pub use error::DetectorError;
pub use extract::{Detection, ExtractParams, ExtractStats, Extractor};
pub use measured::{flux_magnitude, measured_stars};
pub use photometry::Photometry;
pub use raster::{GreyImage, MAX_DECODE_BYTES, MAX_IMAGE_SIDE_PX};
pub use render::{RenderStar, Renderer};
pub use sensor::Sensor;
pub use view::{SkyView, StarInView};

#[cfg(test)]
mod tests;
