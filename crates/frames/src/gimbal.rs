//! The paper's chain of transforms (eqs 1-5, 12): tracker attitude, mounts, encoder angles,
//! predicted camera attitude.
//!
//! ```text
//! A1 = C1 A0               body attitude            Rotation<Icrs, Body>
//! A2 = C2 C1 A0            gimbal-base attitude     Rotation<Icrs, GimbalBase>
//! A3 = C4 C3 C2 C1 A0      predicted camera         Rotation<Icrs, NominalCamera>
//! ```
//!
//! `C3(alpha)` turns the gimbal base into the outer frame about their common y axis, and
//! `C4(beta)` the outer frame into the inner frame about their common x axis, with the paper's
//! matrices (eqs 4-5) read as maps of components:
//!
//! ```text
//! C3(t) = [[cos t, 0, sin t], [0, 1, 0], [-sin t, 0, cos t]]
//! C4(t) = [[1, 0, 0], [0, cos t, -sin t], [0, sin t, cos t]]
//! ```
//!
//! The paper's text names the outer axis y in one place and x in another; its matrices are
//! the consistent reading and are used here.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::{
    Body, FrameError, GimbalBase, Icrs, InnerFrame, NominalCamera, OuterFrame, Rotation,
    StarTracker,
};

/// The two encoder readings, radians. Construct with [`GimbalAngles::new`], which refuses NaN
/// and infinity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GimbalAngles {
    outer: f64,
    inner: f64,
}

impl GimbalAngles {
    /// Outer angle `alpha` and inner angle `beta`, radians.
    pub fn new(outer: f64, inner: f64) -> Result<Self, FrameError> {
        if !outer.is_finite() || !inner.is_finite() {
            return Err(FrameError::NotFinite {
                what: "gimbal angle",
            });
        }
        Ok(Self { outer, inner })
    }

    /// The gimbal at zero: `C3 = C4 = I`.
    pub fn zero() -> Self {
        Self {
            outer: 0.0,
            inner: 0.0,
        }
    }

    /// The outer angle `alpha`, radians.
    pub fn outer(&self) -> f64 {
        self.outer
    }

    /// The inner angle `beta`, radians.
    pub fn inner(&self) -> f64 {
        self.inner
    }

    /// `C3(alpha)`: the outer-frame rotation about y (eq 4).
    pub fn outer_rotation(&self) -> Rotation<GimbalBase, OuterFrame> {
        Rotation::tagged(about_y(self.outer))
    }

    /// `C4(beta)`: the inner-frame rotation about x (eq 5).
    pub fn inner_rotation(&self) -> Rotation<OuterFrame, InnerFrame> {
        Rotation::tagged(about_x(self.inner))
    }

    /// `C4 C3`: the gimbal base to the inner frame.
    pub fn base_to_inner(&self) -> Rotation<GimbalBase, InnerFrame> {
        self.inner_rotation() * self.outer_rotation()
    }
}

/// The rotation about y by `t` (the shape of `C3` and of the paper's `R_out`).
pub(crate) fn about_y(t: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), t)
}

/// The rotation about x by `t` (the shape of `C4` and of the paper's `R_in`).
pub(crate) fn about_x(t: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), t)
}

/// The rotation about z by `t`.
pub(crate) fn about_z(t: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t)
}

/// The known mounting rotations: `C1` (star tracker to body) and `C2` (body to gimbal base).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mounts {
    /// `C1`: star-tracker components to body components.
    pub tracker_to_body: Rotation<StarTracker, Body>,
    /// `C2`: body components to gimbal-base components.
    pub body_to_gimbal_base: Rotation<Body, GimbalBase>,
}

impl Mounts {
    /// Both mounts the identity (the paper's simulations).
    pub fn identity() -> Self {
        Self {
            tracker_to_body: Rotation::tagged(UnitQuaternion::identity()),
            body_to_gimbal_base: Rotation::tagged(UnitQuaternion::identity()),
        }
    }

    /// `A1 = C1 A0`.
    pub fn body_attitude(
        &self,
        icrs_to_tracker: &Rotation<Icrs, StarTracker>,
    ) -> Rotation<Icrs, Body> {
        self.tracker_to_body * *icrs_to_tracker
    }

    /// `A2 = C2 C1 A0`.
    pub fn gimbal_base_attitude(
        &self,
        icrs_to_tracker: &Rotation<Icrs, StarTracker>,
    ) -> Rotation<Icrs, GimbalBase> {
        self.body_to_gimbal_base * self.body_attitude(icrs_to_tracker)
    }

    /// `A3 = C4 C3 C2 C1 A0` (eq 12): the camera attitude an ideal gimbal with an ideally mounted
    /// camera predicts.
    pub fn predicted_camera(
        &self,
        icrs_to_tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
    ) -> Rotation<Icrs, NominalCamera> {
        nominal_camera_mount() * angles.base_to_inner() * self.gimbal_base_attitude(icrs_to_tracker)
    }
}

/// The ideal camera mount: the nominal camera is the inner frame (the paper's chain has no
/// camera mounting matrix; its misalignment `T` stands for it).
pub fn nominal_camera_mount() -> Rotation<InnerFrame, NominalCamera> {
    Rotation::tagged(UnitQuaternion::identity())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn encoder_rotations_are_the_paper_matrices() {
        let t = 0.41f64;
        let (s, c) = t.sin_cos();
        let angles = GimbalAngles::new(t, t).unwrap();
        let c3 = Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c);
        let c4 = Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c);
        // Element-wise, from sin/cos of the same angle: 1e-15.
        assert!((angles.outer_rotation().matrix() - c3).abs().max() < 1e-15);
        assert!((angles.inner_rotation().matrix() - c4).abs().max() < 1e-15);
    }

    #[test]
    fn predicted_camera_is_the_matrix_product() {
        let a0 = Rotation::<Icrs, StarTracker>::from_axis_angle([0.3, -0.2, 0.9], 1.1).unwrap();
        let mounts = Mounts {
            tracker_to_body: Rotation::from_axis_angle([1.0, 0.0, 0.0], 0.5).unwrap(),
            body_to_gimbal_base: Rotation::from_axis_angle([0.0, 1.0, 1.0], -0.3).unwrap(),
        };
        let angles = GimbalAngles::new(0.7, -0.4).unwrap();
        let a3 = mounts.predicted_camera(&a0, &angles);
        let product = angles.inner_rotation().matrix()
            * angles.outer_rotation().matrix()
            * mounts.body_to_gimbal_base.matrix()
            * mounts.tracker_to_body.matrix()
            * a0.matrix();
        // Five 3x3 products of unit-norm matrices: below 1e-14.
        assert!((a3.matrix() - product).abs().max() < 1e-14);
    }

    #[test]
    fn chain_is_well_conditioned_at_inner_plus_minus_90() {
        for inner in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
            let angles = GimbalAngles::new(0.3, inner).unwrap();
            let m = angles.base_to_inner().matrix();
            assert!((m.transpose() * m - Matrix3::identity()).abs().max() < 1e-15);
            // The boresight (+z of the inner frame) seen in the base frame.
            let z = m.transpose() * Vector3::z();
            let expected = Vector3::new(
                -0.3f64.sin() * inner.cos(),
                inner.sin(),
                0.3f64.cos() * inner.cos(),
            );
            // The chain is a pure rotation product: no singularity at +-90 degrees (1e-15).
            assert!((z - expected).norm() < 1e-15, "{z} vs {expected}");
        }
    }

    #[test]
    fn refuses_nan_angles() {
        assert!(GimbalAngles::new(f64::NAN, 0.0).is_err());
        assert!(GimbalAngles::new(0.0, f64::INFINITY).is_err());
    }
}
