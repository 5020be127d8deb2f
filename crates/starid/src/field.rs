//! The camera's field of view as the identification sees it: a rectangle in the tangent plane
//! of the camera frame (`+z` boresight, `+x` image right, `+y` image down).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::StarIdError;

/// A rectangular field of view, centred on the boresight, given by the tangents of its
/// half-angles along the camera's `x` and `y` axes.
///
/// A pinhole camera of `W x H` pixels with focal length `f` pixels has
/// `tan_half_x = (W/2)/f` and `tan_half_y = (H/2)/f`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldOfView {
    tan_half_x: f64,
    tan_half_y: f64,
}

impl FieldOfView {
    /// The field of a pinhole camera of `width_px x height_px` pixels whose horizontal field
    /// of view is `fov_x_deg` degrees (`f = (W/2)/tan(fov/2)`).
    pub fn pinhole(width_px: f64, height_px: f64, fov_x_deg: f64) -> Result<Self, StarIdError> {
        let valid = |v: f64| v.is_finite() && v > 0.0;
        if !valid(width_px) || !valid(height_px) {
            return Err(StarIdError::InvalidParameter {
                name: "width_px/height_px",
                expected: "finite and positive",
                value: if valid(width_px) { height_px } else { width_px },
            });
        }
        if !valid(fov_x_deg) || fov_x_deg >= 120.0 {
            return Err(StarIdError::InvalidParameter {
                name: "fov_x_deg",
                expected: "in (0, 120) degrees",
                value: fov_x_deg,
            });
        }
        let tan_half_x = (fov_x_deg.to_radians() / 2.0).tan();
        Self::from_tan_half(tan_half_x, tan_half_x * height_px / width_px)
    }

    /// The field of a pinhole camera of `width_px x height_px` pixels with focal length
    /// `focal_px` pixels: `tan_half = (W/2)/f, (H/2)/f`. The adapter where a camera model
    /// (`boresight_detector::CameraModel`) or a fitted focal length is known.
    pub fn from_focal_px(
        width_px: f64,
        height_px: f64,
        focal_px: f64,
    ) -> Result<Self, StarIdError> {
        Self::from_tan_half(width_px / 2.0 / focal_px, height_px / 2.0 / focal_px)
    }

    /// The field from the tangents of its half-angles (both finite, positive, below tan 60 deg).
    pub fn from_tan_half(tan_half_x: f64, tan_half_y: f64) -> Result<Self, StarIdError> {
        for (name, value) in [("tan_half_x", tan_half_x), ("tan_half_y", tan_half_y)] {
            if !(value.is_finite() && value > 0.0 && value < 3f64.sqrt()) {
                return Err(StarIdError::InvalidParameter {
                    name,
                    expected: "finite, positive and below tan(60 deg)",
                    value,
                });
            }
        }
        Ok(Self {
            tan_half_x,
            tan_half_y,
        })
    }

    /// Tangent of the half-angle along `x`.
    pub fn tan_half_x(&self) -> f64 {
        self.tan_half_x
    }

    /// Tangent of the half-angle along `y`.
    pub fn tan_half_y(&self) -> f64 {
        self.tan_half_y
    }

    /// The full angle across the diagonal, radians: no two stars in one field are further
    /// apart than this.
    pub fn diagonal_rad(&self) -> f64 {
        2.0 * self.tan_half_x.hypot(self.tan_half_y).atan()
    }

    /// The solid angle of the field, steradians (`4 asin(sin a sin b)` for half-angles a, b).
    pub fn solid_angle_sr(&self) -> f64 {
        let a = self.tan_half_x.atan();
        let b = self.tan_half_y.atan();
        4.0 * (a.sin() * b.sin()).asin()
    }

    /// Whether the camera-frame direction `v` falls inside the field.
    pub fn contains(&self, v: &Vector3<f64>) -> bool {
        v.z > 0.0 && v.x.abs() <= self.tan_half_x * v.z && v.y.abs() <= self.tan_half_y * v.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinhole_field_matches_its_definition() {
        let field = FieldOfView::pinhole(1024.0, 1024.0, 5.0).unwrap();
        // Square field: both half-angles are 2.5 deg; the diagonal is 2 atan(sqrt 2 tan 2.5 deg)
        // (7.068 deg). Tolerance: a few ulps of the trigonometry.
        assert!((field.tan_half_x() - 2.5f64.to_radians().tan()).abs() < 1e-15);
        assert!((field.tan_half_y() - field.tan_half_x()).abs() < 1e-15);
        let diag = 2.0 * (2f64.sqrt() * 2.5f64.to_radians().tan()).atan();
        assert!((field.diagonal_rad() - diag).abs() < 1e-14);
        // A small field's solid angle tends to the flat rectangle's area (5 deg x 5 deg); the
        // spherical excess at 5 deg is below 0.1 %.
        let flat = 5f64.to_radians().powi(2);
        assert!((field.solid_angle_sr() / flat - 1.0).abs() < 1e-3);
        assert!(field.contains(&Vector3::new(0.04, -0.04, 1.0)));
        assert!(!field.contains(&Vector3::new(0.05, 0.0, 1.0)));
        assert!(!field.contains(&Vector3::new(0.0, 0.0, -1.0)));
    }

    #[test]
    fn bad_fields_are_typed_errors() {
        assert!(FieldOfView::pinhole(0.0, 10.0, 5.0).is_err());
        assert!(FieldOfView::pinhole(10.0, 10.0, -5.0).is_err());
        assert!(FieldOfView::pinhole(10.0, 10.0, f64::NAN).is_err());
        assert!(FieldOfView::from_tan_half(0.1, 2.0).is_err());
    }
}
