//! The camera model: pinhole with optional Brown radial distortion, and its pixel convention.
//!
//! # Conventions (also in `docs/detector.md`)
//!
//! - Pixel coordinates: x to the right, y down, origin at the top-left *corner* of the image,
//!   so pixel column `i` covers `[i, i + 1)` and is centred at `x = i + 0.5`; the centre of a
//!   `W x H` image is `(W/2, H/2)`.
//! - Camera frame ([`Camera`]): +z along the optical axis (out of the camera, towards the
//!   scene), +x towards image right, +y towards image down (right handed).
//! - Projection of a direction `v = (X, Y, Z)`, `Z > 0`: normalised coordinates
//!   `(xu, yu) = (X/Z, Y/Z)`, radial distortion `(xd, yd) = (xu, yu) (1 + k1 r^2 + k2 r^4)` with
//!   `r^2 = xu^2 + yu^2`, then pixels `x = cx + s f xd`, `y = cy + f yd`, where `s = +1` for
//!   [`Parity::Direct`] and `-1` for [`Parity::Mirrored`].
//! - Focal length from the horizontal field of view (the pinhole case): `f = (W/2) / tan(FOV/2)`.

use boresight_frames::{Camera, UnitVector};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::DetectorError;

/// Horizontal field of view of the paper's tracking camera, degrees.
pub const PAPER_FOV_DEG: f64 = 5.0;
/// Limiting visual magnitude of the paper's tracking camera.
pub const PAPER_LIMITING_MAG: f64 = 6.5;
/// Width and height in pixels chosen for the paper's camera (the paper gives none).
pub const PAPER_SIZE_PX: u32 = 1024;
/// Pixel pitch chosen for the paper's camera, micrometres (a common CMOS star-tracker pitch).
pub const PAPER_PIXEL_PITCH_UM: f64 = 5.5;

/// Whether the image is a direct or a mirrored view of the camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parity {
    /// Pixel x grows towards camera +x (the usual case, and the convention of every file).
    #[default]
    Direct,
    /// The image is flipped left-right (an odd number of mirrors, or a flipped read-out):
    /// pixel x grows towards camera -x.
    Mirrored,
}

impl Parity {
    fn sign(self) -> f64 {
        match self {
            Parity::Direct => 1.0,
            Parity::Mirrored => -1.0,
        }
    }
}

/// The raw numbers of a camera, before validation. Build a [`CameraModel`] with
/// [`CameraModel::new`]; it checks every field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraParams {
    /// Image width, pixels (> 0).
    pub width_px: u32,
    /// Image height, pixels (> 0).
    pub height_px: u32,
    /// Focal length, pixels (finite, > 0).
    pub focal_px: f64,
    /// Principal point x, pixels, in `[0, width_px]`.
    pub cx: f64,
    /// Principal point y, pixels, in `[0, height_px]`.
    pub cy: f64,
    /// Brown radial distortion coefficient of `r^2` (normalised coordinates).
    #[serde(default)]
    pub k1: f64,
    /// Brown radial distortion coefficient of `r^4` (normalised coordinates).
    #[serde(default)]
    pub k2: f64,
    /// Pixel pitch, micrometres (finite, > 0); gives the focal length in millimetres.
    pub pixel_pitch_um: f64,
    /// Direct or mirrored image.
    #[serde(default)]
    pub parity: Parity,
}

/// A validated camera: pinhole with optional radial distortion. See the module docs for the
/// conventions.
///
/// [`CameraModel::project`] and [`CameraModel::unproject`] are exact inverses (to rounding)
/// for every direction in front of the camera whose undistorted radius lies inside the region
/// where the distortion is monotonic, which covers the whole image (checked on construction).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CameraParams", into = "CameraParams")]
pub struct CameraModel {
    params: CameraParams,
    /// Undistorted normalised radius where the distortion stops being monotonic
    /// (`f64::INFINITY` when it never does).
    fold_radius: f64,
}

impl TryFrom<CameraParams> for CameraModel {
    type Error = DetectorError;
    fn try_from(params: CameraParams) -> Result<Self, DetectorError> {
        Self::new(params)
    }
}

impl From<CameraModel> for CameraParams {
    fn from(camera: CameraModel) -> Self {
        camera.params
    }
}

fn positive_finite(field: &'static str, value: f64) -> Result<(), DetectorError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(DetectorError::BadParameter {
            field,
            value,
            expected: "a finite number > 0",
        })
    }
}

/// The smallest positive undistorted radius where `d/dr [r (1 + k1 r^2 + k2 r^4)]` vanishes,
/// or infinity. With `s = r^2` the derivative is `1 + 3 k1 s + 5 k2 s^2`.
fn fold_radius(k1: f64, k2: f64) -> f64 {
    let (a, b, c) = (5.0 * k2, 3.0 * k1, 1.0);
    let mut best = f64::INFINITY;
    if a == 0.0 {
        if b < 0.0 {
            best = -c / b;
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            // Numerically stable roots of a s^2 + b s + c.
            let q = -0.5 * (b + b.signum() * sq);
            for s in [q / a, if q != 0.0 { c / q } else { f64::INFINITY }] {
                if s > 0.0 && s < best {
                    best = s;
                }
            }
        }
    }
    best.sqrt()
}

impl CameraModel {
    /// Validates `params`: positive sizes, focal length and pitch, finite distortion, the
    /// principal point inside the image, and a distortion that stays monotonic out to the
    /// farthest image corner.
    pub fn new(params: CameraParams) -> Result<Self, DetectorError> {
        if params.width_px == 0 {
            return Err(DetectorError::BadParameter {
                field: "width_px",
                value: 0.0,
                expected: "at least 1 pixel",
            });
        }
        if params.height_px == 0 {
            return Err(DetectorError::BadParameter {
                field: "height_px",
                value: 0.0,
                expected: "at least 1 pixel",
            });
        }
        positive_finite("focal_px", params.focal_px)?;
        positive_finite("pixel_pitch_um", params.pixel_pitch_um)?;
        for (field, value) in [("k1", params.k1), ("k2", params.k2)] {
            if !value.is_finite() {
                return Err(DetectorError::BadParameter {
                    field,
                    value,
                    expected: "a finite number",
                });
            }
        }
        let (w, h) = (f64::from(params.width_px), f64::from(params.height_px));
        let inside = |v: f64, hi: f64| v.is_finite() && (0.0..=hi).contains(&v);
        if !inside(params.cx, w) || !inside(params.cy, h) {
            return Err(DetectorError::PrincipalPointOutside {
                cx: params.cx,
                cy: params.cy,
                width: params.width_px,
                height: params.height_px,
            });
        }
        let fold = fold_radius(params.k1, params.k2);
        // The farthest corner, in distorted normalised radius.
        let corner = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
            .iter()
            .map(|&(x, y)| ((x - params.cx).hypot(y - params.cy)) / params.focal_px)
            .fold(0.0, f64::max);
        if fold.is_finite() {
            let max_distorted = fold * (1.0 + params.k1 * fold * fold + params.k2 * fold.powi(4));
            // Keep a 1 % margin so Newton's method stays well conditioned at the corners.
            if max_distorted.is_nan() || max_distorted <= 1.01 * corner {
                return Err(DetectorError::DistortionFolds {
                    k1: params.k1,
                    k2: params.k2,
                    corner_radius: corner,
                });
            }
        }
        Ok(Self {
            params,
            fold_radius: fold,
        })
    }

    /// An ideal pinhole camera: principal point at the image centre, no distortion, direct
    /// parity, focal length from the horizontal field of view `f = (W/2) / tan(FOV/2)`, pixel
    /// pitch [`PAPER_PIXEL_PITCH_UM`]. The field of view must lie in `(0, 180)` degrees.
    pub fn pinhole(width_px: u32, height_px: u32, fov_deg: f64) -> Result<Self, DetectorError> {
        if !(fov_deg.is_finite() && fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(DetectorError::BadParameter {
                field: "fov_deg",
                value: fov_deg,
                expected: "a horizontal field of view in (0, 180) degrees",
            });
        }
        let w = f64::from(width_px);
        let focal_px = (w / 2.0) / (fov_deg.to_radians() / 2.0).tan();
        Self::new(CameraParams {
            width_px,
            height_px,
            focal_px,
            cx: w / 2.0,
            cy: f64::from(height_px) / 2.0,
            k1: 0.0,
            k2: 0.0,
            pixel_pitch_um: PAPER_PIXEL_PITCH_UM,
            parity: Parity::Direct,
        })
    }

    /// The paper's tracking camera as chosen here: 5 degree horizontal field, 1024 x 1024
    /// pixels of 5.5 um, ideal pinhole (focal length 11 726.9 px = 64.50 mm). Its photometry
    /// is [`crate::Photometry::paper`].
    pub fn paper() -> Self {
        let w = f64::from(PAPER_SIZE_PX);
        let focal_px = (w / 2.0) / (PAPER_FOV_DEG.to_radians() / 2.0).tan();
        Self {
            params: CameraParams {
                width_px: PAPER_SIZE_PX,
                height_px: PAPER_SIZE_PX,
                focal_px,
                cx: w / 2.0,
                cy: w / 2.0,
                k1: 0.0,
                k2: 0.0,
                pixel_pitch_um: PAPER_PIXEL_PITCH_UM,
                parity: Parity::Direct,
            },
            fold_radius: f64::INFINITY,
        }
    }

    /// The same camera with radial distortion `k1`, `k2` (validated again).
    pub fn with_distortion(&self, k1: f64, k2: f64) -> Result<Self, DetectorError> {
        Self::new(CameraParams {
            k1,
            k2,
            ..self.params
        })
    }

    /// The same camera with principal point `(cx, cy)` pixels (validated again).
    pub fn with_principal_point(&self, cx: f64, cy: f64) -> Result<Self, DetectorError> {
        Self::new(CameraParams {
            cx,
            cy,
            ..self.params
        })
    }

    /// The same camera with parity `parity`.
    pub fn with_parity(&self, parity: Parity) -> Self {
        Self {
            params: CameraParams {
                parity,
                ..self.params
            },
            ..*self
        }
    }

    /// The same camera with focal length `focal_px` pixels (validated again): for studying a
    /// focal-length error.
    pub fn with_focal_px(&self, focal_px: f64) -> Result<Self, DetectorError> {
        Self::new(CameraParams {
            focal_px,
            ..self.params
        })
    }

    /// The validated parameters.
    pub fn params(&self) -> &CameraParams {
        &self.params
    }

    /// Image width, pixels.
    pub fn width_px(&self) -> u32 {
        self.params.width_px
    }

    /// Image height, pixels.
    pub fn height_px(&self) -> u32 {
        self.params.height_px
    }

    /// Focal length, pixels.
    pub fn focal_px(&self) -> f64 {
        self.params.focal_px
    }

    /// Focal length, millimetres (focal length in pixels times the pixel pitch).
    pub fn focal_mm(&self) -> f64 {
        self.params.focal_px * self.params.pixel_pitch_um * 1e-3
    }

    /// Principal point `[cx, cy]`, pixels.
    pub fn principal_point(&self) -> [f64; 2] {
        [self.params.cx, self.params.cy]
    }

    /// The optical axis, camera +z.
    pub fn boresight(&self) -> UnitVector<Camera> {
        UnitVector::from_unit_unchecked(Vector3::z())
    }

    /// The horizontal field of view, radians: the angle between the directions of the
    /// left and right image edges at the principal point's row.
    pub fn horizontal_fov_rad(&self) -> f64 {
        let w = f64::from(self.params.width_px);
        let left = self.unproject([0.0, self.params.cy]);
        let right = self.unproject([w, self.params.cy]);
        left.angle_to(&right)
    }

    /// The largest angle between the optical axis and an image corner, radians: the radius
    /// of a cone about the boresight that holds the whole image.
    pub fn corner_radius_rad(&self) -> f64 {
        let (w, h) = (
            f64::from(self.params.width_px),
            f64::from(self.params.height_px),
        );
        let axis = self.boresight();
        [[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]]
            .iter()
            .map(|&p| self.unproject(p).angle_to(&axis))
            .fold(0.0, f64::max)
    }

    /// Whether a pixel position lies on the image: `0 <= x < W` and `0 <= y < H`.
    pub fn in_image(&self, p: [f64; 2]) -> bool {
        p[0] >= 0.0
            && p[0] < f64::from(self.params.width_px)
            && p[1] >= 0.0
            && p[1] < f64::from(self.params.height_px)
    }

    /// The pixel position of direction `v`, or `None` when it lies behind the camera
    /// (`z <= 0`) or beyond the radius where the distortion folds over. The position may be
    /// off the image; see [`CameraModel::project_in_image`].
    pub fn project(&self, v: &UnitVector<Camera>) -> Option<[f64; 2]> {
        let v = v.as_vector();
        if v.z <= 0.0 {
            return None;
        }
        let (xu, yu) = (v.x / v.z, v.y / v.z);
        let r2 = xu * xu + yu * yu;
        if r2 >= self.fold_radius * self.fold_radius {
            return None;
        }
        let scale = 1.0 + r2 * (self.params.k1 + self.params.k2 * r2);
        let f = self.params.focal_px;
        let x = self.params.cx + self.params.parity.sign() * f * xu * scale;
        let y = self.params.cy + f * yu * scale;
        (x.is_finite() && y.is_finite()).then_some([x, y])
    }

    /// [`CameraModel::project`], keeping only positions on the image
    /// ([`CameraModel::in_image`]).
    pub fn project_in_image(&self, v: &UnitVector<Camera>) -> Option<[f64; 2]> {
        self.project(v).filter(|&p| self.in_image(p))
    }

    /// The direction seen at pixel position `p` (anywhere, on or off the image). Exact
    /// inverse of [`CameraModel::project`]; for a position beyond the distortion's fold
    /// radius (only possible well outside the image) it gives the direction at the fold.
    pub fn unproject(&self, p: [f64; 2]) -> UnitVector<Camera> {
        let f = self.params.focal_px;
        let xd = self.params.parity.sign() * (p[0] - self.params.cx) / f;
        let yd = (p[1] - self.params.cy) / f;
        // The radius only where there is distortion to undo: `hypot` was 0.65 of the 1.05 us
        // a frame that unprojection cost `identify_many` (docs/performance.md).
        let rd = if self.params.k1 != 0.0 || self.params.k2 != 0.0 {
            xd.hypot(yd)
        } else {
            0.0
        };
        let ratio = if rd > 0.0 {
            self.undistort_radius(rd) / rd
        } else {
            1.0
        };
        let v = Vector3::new(xd * ratio, yd * ratio, 1.0);
        UnitVector::from_unit_unchecked(v / v.norm())
    }

    /// The undistorted radius `r` with `r (1 + k1 r^2 + k2 r^4) = rd`: safeguarded Newton
    /// inside a bracket on which the map is monotonic.
    fn undistort_radius(&self, rd: f64) -> f64 {
        let (k1, k2) = (self.params.k1, self.params.k2);
        let g = |r: f64| r * (1.0 + r * r * (k1 + k2 * r * r)) - rd;
        let dg = |r: f64| 1.0 + r * r * (3.0 * k1 + 5.0 * k2 * r * r);
        let mut lo = 0.0;
        let mut hi = if self.fold_radius.is_finite() {
            if g(self.fold_radius) <= 0.0 {
                return self.fold_radius;
            }
            self.fold_radius
        } else {
            // g is increasing everywhere: grow until it brackets the root.
            let mut hi = rd.max(1e-12);
            while g(hi) < 0.0 {
                hi *= 2.0;
            }
            hi
        };
        let mut r = rd.clamp(lo, hi);
        for _ in 0..100 {
            let gr = g(r);
            if gr == 0.0 {
                return r;
            }
            if gr < 0.0 {
                lo = r;
            } else {
                hi = r;
            }
            let d = dg(r);
            let mut next = r - gr / d;
            if !(next > lo && next < hi && next.is_finite()) {
                next = 0.5 * (lo + hi);
            }
            if (next - r).abs() <= 1e-16 * r.max(1e-300) {
                return next;
            }
            r = next;
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn distorted() -> CameraModel {
        // A lens with a few pixels of barrel distortion at the corners of a 10 degree field.
        CameraModel::pinhole(1024, 768, 10.0)
            .and_then(|c| c.with_principal_point(500.3, 390.7))
            .and_then(|c| c.with_distortion(-0.3, 2.0))
            .unwrap()
    }

    #[test]
    fn pinhole_focal_length_from_fov() {
        let c = CameraModel::pinhole(1024, 1024, 5.0).unwrap();
        // f = 512 / tan(2.5 deg) = 11726.88... px; closed form, rounding only.
        assert!((c.focal_px() - 512.0 / 2.5f64.to_radians().tan()).abs() < 1e-9);
        assert!((c.horizontal_fov_rad().to_degrees() - 5.0).abs() < 1e-12);
        assert_eq!(c, CameraModel::paper());
        // 11726.9 px of 5.5 um.
        assert!((CameraModel::paper().focal_mm() - 64.498).abs() < 1e-3);
    }

    #[test]
    fn pixel_convention() {
        let c = CameraModel::pinhole(1024, 768, 11.4).unwrap();
        // The optical axis lands on the image centre, the corner between the four middle
        // pixels.
        let p = c.project(&c.boresight()).unwrap();
        assert_eq!(p, [512.0, 384.0]);
        // A direction towards camera +x and +y lands right of and below the centre.
        let v = UnitVector::<Camera>::try_new([0.01, 0.02, 1.0]).unwrap();
        let p = c.project(&v).unwrap();
        assert!(p[0] > 512.0 && p[1] > 384.0);
        let m = c.with_parity(Parity::Mirrored).project(&v).unwrap();
        // Mirrored: x reflected about cx, y unchanged (exact arithmetic of the same terms).
        assert!((m[0] - (1024.0 - p[0])).abs() < 1e-9 && m[1] == p[1]);
        // Behind the camera: nothing.
        let back = UnitVector::<Camera>::try_new([0.0, 0.0, -1.0]).unwrap();
        assert!(c.project(&back).is_none());
        assert!(c.in_image([0.0, 0.0]) && !c.in_image([1024.0, 10.0]));
    }

    #[test]
    fn bad_parameters_are_refused() {
        for fov in [0.0, -5.0, 180.0, f64::NAN] {
            let e = CameraModel::pinhole(1024, 1024, fov).unwrap_err();
            assert!(matches!(
                e,
                DetectorError::BadParameter {
                    field: "fov_deg",
                    ..
                }
            ));
            assert!(e.to_string().contains("fov_deg"));
        }
        let c = CameraModel::paper();
        let e = c.with_principal_point(-1.0, 512.0).unwrap_err();
        assert!(matches!(e, DetectorError::PrincipalPointOutside { .. }));
        assert!(e.to_string().contains("outside"));
        assert!(c.with_principal_point(512.0, 1025.0).is_err());
        assert!(c.with_focal_px(0.0).is_err());
        assert!(CameraModel::pinhole(0, 10, 5.0).is_err());
        // Strong barrel distortion that folds over before the corner of a 60 degree field.
        let wide = CameraModel::pinhole(1000, 1000, 60.0).unwrap();
        let e = wide.with_distortion(-1.0, 0.0).unwrap_err();
        assert!(matches!(e, DetectorError::DistortionFolds { .. }));
    }

    #[test]
    fn serde_validates() {
        let c = distorted();
        let text = serde_json::to_string(&c).unwrap();
        let back: CameraModel = serde_json::from_str(&text).unwrap();
        assert_eq!(back, c);
        let bad = text.replace("\"cx\":500.3", "\"cx\":-3.0");
        assert!(serde_json::from_str::<CameraModel>(&bad).is_err());
    }

    proptest! {
        // Round trip inside the field: pixel -> direction -> pixel to 1e-9 px, for the
        // distorted camera with an off-centre principal point and both parities (f64
        // rounding is ~1e-12 px here, so 1e-9 leaves room for the Newton tolerance).
        #[test]
        fn round_trip_pixels(x in 0.0f64..1024.0, y in 0.0f64..768.0, mirrored in any::<bool>()) {
            let mut c = distorted();
            if mirrored {
                c = c.with_parity(Parity::Mirrored);
            }
            let v = c.unproject([x, y]);
            let p = c.project(&v).unwrap();
            prop_assert!((p[0] - x).abs() < 1e-9 && (p[1] - y).abs() < 1e-9, "{:?} vs {:?}", p, (x, y));
        }

        // Direction -> pixel -> direction to 1e-12 rad (1e-9 px at f ~ 5800 px is ~2e-13 rad).
        #[test]
        fn round_trip_directions(a in -0.08f64..0.08, b in -0.06f64..0.06) {
            let c = distorted();
            let v = UnitVector::<Camera>::try_new([a, b, 1.0]).unwrap();
            let p = c.project(&v).unwrap();
            let back = c.unproject(p);
            prop_assert!(back.angle_to(&v) < 1e-12);
        }
    }
}
