//! Typed reference frames, rotations between them, and the two-axis gimbal chain.
//!
//! # Primer
//!
//! Every physical frame of the calibration problem is a zero-sized marker type
//! ([`Icrs`], [`StarTracker`], [`Body`], [`GimbalBase`], [`OuterFrame`],
//! [`InnerFrame`], [`NominalCamera`], [`Camera`]). A [`Rotation<From, To>`] maps the
//! components of a vector in `From` to its components in `To`; a [`UnitVector<F>`] is a
//! direction whose components are given in `F`. Composition only type-checks through a
//! shared middle frame:
//!
//! ```
//! use boresight_frames::{Body, Icrs, Rotation, StarTracker};
//! # fn main() -> Result<(), boresight_frames::FrameError> {
//! let icrs_to_tracker = Rotation::<Icrs, StarTracker>::from_quaternion_wxyz(1.0, 0.0, 0.0, 0.0)?;
//! let tracker_to_body = Rotation::<StarTracker, Body>::from_axis_angle([0.0, 0.0, 1.0], 0.1)?;
//! let icrs_to_body: Rotation<Icrs, Body> = tracker_to_body * icrs_to_tracker;
//! # let _ = icrs_to_body; Ok(()) }
//! ```
//!
//! while a composition that skips a frame does not compile:
//!
//! ```compile_fail
//! use boresight_frames::{Body, Icrs, Rotation, StarTracker};
//! let icrs_to_tracker = Rotation::<Icrs, StarTracker>::from_axis_angle([0.0, 0.0, 1.0], 0.1).unwrap();
//! let icrs_to_body = Rotation::<Icrs, Body>::from_axis_angle([0.0, 1.0, 0.0], 0.2).unwrap();
//! // Icrs -> StarTracker followed by Icrs -> Body: the middle frames differ.
//! let wrong = icrs_to_body * icrs_to_tracker;
//! ```
//!
//! # Conventions (also in `docs/conventions.md`)
//!
//! - Quaternions are Hamilton (`i j k = -1`) and are stored and written scalar first,
//!   `(w, x, y, z)`.
//! - A rotation `From -> To` maps components: `v_to = R(q) v_from`, where `R(q)` is the usual
//!   rotation matrix of `q` (nalgebra's `UnitQuaternion::to_rotation_matrix`). The paper's
//!   attitude matrices are of this kind: `A0 = R(tracker quaternion)` maps ICRS components to
//!   star-tracker components.
//! - `b_to_c * a_to_b` is `a_to_c`: the operand order of matrix products, right to left.
//! - Angles are radians inside the crate; degrees and arcseconds appear only at the
//!   boundaries (files, reports).
//!
//! # The chain
//!
//! [`gimbal`] holds the paper's encoder rotations `C3(alpha)` (outer, about y) and `C4(beta)`
//! (inner, about x) and the predicted camera attitude `A3 = C4 C3 C2 C1 A0` (eq 12).
//! [`misalignment`] holds the paper's constant misalignment `T` (eqs 9-11, 15) with both of
//! its extractions, and the physical model of the whole chain that the calibration estimates.

#![deny(missing_docs)]

pub mod aberration;
mod error;
mod frame;
pub mod gimbal;
pub mod misalignment;
mod rotation;
mod vector;

pub use error::FrameError;
pub use frame::{
    Body, Camera, Frame, GimbalBase, Icrs, InnerFrame, NominalCamera, OuterFrame, StarTracker,
};
pub use rotation::{Rotation, log_map};
pub use vector::UnitVector;

// The unit constants of the workspace. Each name says its direction (`X_PER_Y` turns a value
// in Y into X by multiplication); degrees and arcseconds appear only at the boundaries.

/// Arcseconds per radian: `radians * ARCSEC_PER_RAD` is arcseconds.
pub const ARCSEC_PER_RAD: f64 = 180.0 * 3600.0 / std::f64::consts::PI;
/// Radians per arcsecond: `arcsec * RAD_PER_ARCSEC` is radians.
pub const RAD_PER_ARCSEC: f64 = std::f64::consts::PI / (180.0 * 3600.0);
/// Degrees per radian: `radians * DEG_PER_RAD` is degrees (the factor of `f64::to_degrees`).
pub const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;
/// Radians per degree: `degrees * RAD_PER_DEG` is radians (the factor of `f64::to_radians`).
pub const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;
/// Arcseconds per degree.
pub const ARCSEC_PER_DEG: f64 = 3600.0;

#[cfg(test)]
mod unit_tests {
    use super::*;

    #[test]
    fn unit_constants_are_what_std_uses_and_invert_each_other() {
        // The same factors as the standard library's conversions, bit for bit.
        for x in [1.0f64, 0.75, 1e-6, 123.456] {
            assert_eq!(x * DEG_PER_RAD, x.to_degrees());
            assert_eq!(x * RAD_PER_DEG, x.to_radians());
        }
        // Inverse pairs: products are 1 within 2 ulp.
        assert!((DEG_PER_RAD * RAD_PER_DEG - 1.0).abs() < 4.5e-16);
        assert!((ARCSEC_PER_RAD * RAD_PER_ARCSEC - 1.0).abs() < 4.5e-16);
        assert!((ARCSEC_PER_RAD - ARCSEC_PER_DEG * DEG_PER_RAD).abs() < 1e-9);
        // A degree is 3600 arcsec, a radian about 57.3 degrees.
        assert!((DEG_PER_RAD - 57.295_779_513_082_32).abs() < 1e-12);
    }
}
