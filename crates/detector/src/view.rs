//! The stars in view: from an attitude, the catalogue index and a limiting magnitude to
//! pixel positions and expected photo-electrons.

use boresight_catalog::StarIndex;
use boresight_frames::{Camera, Icrs, Rotation, UnitVector};
use nalgebra::{Quaternion, UnitQuaternion};
use rand::{Rng, RngExt};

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

/// A uniformly distributed random attitude (Shoemake's method: a uniform unit quaternion from
/// three uniform numbers), from the caller's generator.
pub fn random_attitude(rng: &mut impl Rng) -> Rotation<Icrs, Camera> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = Quaternion::new(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    );
    // Unit by construction: a^2 + b^2 = 1; normalising removes the rounding.
    Rotation::from_unit_quaternion(UnitQuaternion::from_quaternion(q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn random_attitudes_are_uniform() {
        // For uniform rotations the boresight is uniform on the sphere: each component has
        // mean 0 and mean square 1/3. 20 000 draws: standard errors 0.004 and 0.002; 5 sigma.
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let n = 20_000;
        let (mut mean, mut sq) = ([0.0; 3], [0.0; 3]);
        let z = UnitVector::<Camera>::from_unit_unchecked(nalgebra::Vector3::z());
        for _ in 0..n {
            let att = random_attitude(&mut rng);
            let b = att.inverse().apply(&z).to_array();
            for k in 0..3 {
                mean[k] += b[k] / f64::from(n);
                sq[k] += b[k] * b[k] / f64::from(n);
            }
            // A unit quaternion to rounding.
            assert!((att.quaternion().norm() - 1.0).abs() < 1e-12);
        }
        for k in 0..3 {
            assert!(mean[k].abs() < 0.02, "{mean:?}");
            assert!((sq[k] - 1.0 / 3.0).abs() < 0.01, "{sq:?}");
        }
    }
}
