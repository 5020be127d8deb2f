//! The stars in view: from an attitude, the catalogue index and a limiting magnitude to
//! pixel positions and expected photo-electrons.

use boresight_catalog::StarIndex;
use boresight_frames::{Camera, Icrs, Rotation, UnitVector};

use crate::{CameraModel, DetectorError, Photometry};

/// A catalogue star that falls on the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarInView {
    /// Index into [`StarIndex::stars`] (so index order is brightness order).
    pub index: usize,
    /// Hipparcos number.
    pub hip: u32,
    /// Catalogue V magnitude.
    pub v_mag: f64,
    /// True pixel position (the crate's convention).
    pub pixel: [f64; 2],
    /// Expected photo-electrons in one exposure ([`Photometry::electrons`]).
    pub electrons: f64,
}

/// A camera with its photometry, ready to list the stars in view of any attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkyView {
    camera: CameraModel,
    photometry: Photometry,
    cone_radius_rad: f64,
}

impl SkyView {
    /// Validates the photometry.
    pub fn new(camera: CameraModel, photometry: Photometry) -> Result<Self, DetectorError> {
        photometry.validate()?;
        // The corner radius plus a hair: a star exactly on the corner is still a candidate.
        let cone_radius_rad = camera.corner_radius_rad() + 1e-9;
        Ok(Self {
            camera,
            photometry,
            cone_radius_rad,
        })
    }

    /// The camera.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// The photometry.
    pub fn photometry(&self) -> &Photometry {
        &self.photometry
    }

    /// The stars of `index` with `v_mag <= max_v` that land on the image for attitude
    /// `icrs_to_camera`, brightest first, into `out` (cleared first). `scratch` holds the
    /// cone search; both keep their allocation between calls. Stars fainter than the index's
    /// own limit are absent from it, whatever `max_v` says.
    pub fn stars_in_view_into(
        &self,
        index: &StarIndex,
        icrs_to_camera: &Rotation<Icrs, Camera>,
        max_v: f64,
        scratch: &mut Vec<usize>,
        out: &mut Vec<StarInView>,
    ) {
        out.clear();
        let axis = icrs_to_camera.inverse().apply(&self.camera.boresight());
        index.cone_into(&axis, self.cone_radius_rad, scratch);
        let m = icrs_to_camera.matrix();
        let stars = index.stars();
        for &i in scratch.iter() {
            let star = &stars[i];
            if star.v_mag > max_v {
                // Brightest first: every later star is fainter still.
                break;
            }
            let d = UnitVector::<Camera>::from_unit_unchecked(m * star.direction.as_vector());
            if let Some(pixel) = self.camera.project_in_image(&d) {
                out.push(StarInView {
                    index: i,
                    hip: star.hip,
                    v_mag: star.v_mag,
                    pixel,
                    electrons: self.photometry.electrons(star.v_mag),
                });
            }
        }
    }

    /// [`SkyView::stars_in_view_into`], allocating.
    pub fn stars_in_view(
        &self,
        index: &StarIndex,
        icrs_to_camera: &Rotation<Icrs, Camera>,
        max_v: f64,
    ) -> Vec<StarInView> {
        let (mut scratch, mut out) = (Vec::new(), Vec::new());
        self.stars_in_view_into(index, icrs_to_camera, max_v, &mut scratch, &mut out);
        out
    }
}
