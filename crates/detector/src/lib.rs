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
//! - [`frames_file`] reads and writes FRAMES.json, the interchange format of measured
//!   centroids used by star identification.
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
mod error;
pub mod frames_file;

pub use camera::{CameraModel, CameraParams, Parity};
pub use error::DetectorError;
