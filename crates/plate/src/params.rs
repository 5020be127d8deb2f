//! The tuning of a plate solve: image size, the fields of view searched, magnitude limits,
//! noise and matching radius, checked before a sky is built.

use boresight_detector::{CameraModel, ExtractParams};

use crate::PlateError;

/// The horizontal fields of view to search, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FovSearch {
    /// The first guess (the trials start here and move outwards).
    pub nominal_deg: f64,
    /// Narrowest field searched.
    pub min_deg: f64,
    /// Widest field searched.
    pub max_deg: f64,
}

impl FovSearch {
    /// `nominal` within a relative `tolerance`: from `nominal / (1 + tolerance)` to
    /// `nominal * (1 + tolerance)`.
    pub fn around(nominal_deg: f64, tolerance: f64) -> Self {
        Self {
            nominal_deg,
            min_deg: nominal_deg / (1.0 + tolerance),
            max_deg: nominal_deg * (1.0 + tolerance),
        }
    }

    /// Exactly `fov_deg` (a single trial).
    pub fn exact(fov_deg: f64) -> Self {
        Self::around(fov_deg, 0.0)
    }
}

/// Tuning of a plate solve. `PlateParams::new` gives the defaults measured on the real-sky
/// images (`docs/starid.md`, plate solving).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateParams {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Fields of view searched.
    pub fov: FovSearch,
    /// Relative spacing of the trial focal lengths. Default 0.01.
    pub fov_step: f64,
    /// Faintest V magnitude in the identification database. Default 6.5.
    pub id_mag_limit: f64,
    /// Faintest V magnitude matched in the final fit. Default 7.5 (the bundled catalogue's).
    pub match_mag_limit: f64,
    /// One-axis centroid noise, pixels. Default 0.15 (6 arcsec at 40 arcsec per pixel).
    pub sigma_px: f64,
    /// Largest distance between a predicted star and its centroid in the final matching,
    /// pixels. Default 2.0.
    pub match_radius_px: f64,
    /// Most centroids used (the brightest) in the final matching. Default 100.
    pub max_stars: usize,
    /// Most centroids given to the identification (the brightest); bounds the time of each
    /// trial scale (verification is linear in it). Default 30.
    pub id_stars: usize,
    /// Use instrumental magnitudes from the fluxes in the identification. Default true.
    pub use_flux: bool,
    /// Centroid extraction.
    pub extract: ExtractParams,
}

impl PlateParams {
    /// Defaults for a `width_px x height_px` image and the fields `fov`.
    pub fn new(width_px: u32, height_px: u32, fov: FovSearch) -> Self {
        Self {
            width_px,
            height_px,
            fov,
            fov_step: 0.005,
            id_mag_limit: 6.5,
            match_mag_limit: 7.5,
            sigma_px: 0.15,
            match_radius_px: 2.0,
            max_stars: 100,
            id_stars: 30,
            use_flux: true,
            extract: ExtractParams::default(),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), PlateError> {
        let check = |name: &'static str, value: f64, ok: bool, expected: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(PlateError::InvalidParameter {
                    name,
                    expected,
                    value,
                })
            }
        };
        let fov_ok = |v: f64| v.is_finite() && v > 0.0 && v < 120.0;
        check(
            "width_px",
            f64::from(self.width_px),
            self.width_px > 0,
            "at least 1",
        )?;
        check(
            "height_px",
            f64::from(self.height_px),
            self.height_px > 0,
            "at least 1",
        )?;
        for (name, v) in [
            ("fov.nominal_deg", self.fov.nominal_deg),
            ("fov.min_deg", self.fov.min_deg),
            ("fov.max_deg", self.fov.max_deg),
        ] {
            check(name, v, fov_ok(v), "a field of view in (0, 120) degrees")?;
        }
        check(
            "fov.nominal_deg",
            self.fov.nominal_deg,
            self.fov.min_deg <= self.fov.nominal_deg * (1.0 + 1e-12)
                && self.fov.nominal_deg <= self.fov.max_deg * (1.0 + 1e-12),
            "between fov.min_deg and fov.max_deg",
        )?;
        check(
            "fov_step",
            self.fov_step,
            self.fov_step.is_finite() && self.fov_step >= 1e-4 && self.fov_step <= 0.2,
            "in [1e-4, 0.2]",
        )?;
        for (name, v) in [
            ("id_mag_limit", self.id_mag_limit),
            ("match_mag_limit", self.match_mag_limit),
        ] {
            check(name, v, v.is_finite(), "a finite magnitude")?;
        }
        for (name, v) in [
            ("sigma_px", self.sigma_px),
            ("match_radius_px", self.match_radius_px),
        ] {
            check(name, v, v.is_finite() && v > 0.0, "finite and positive")?;
        }
        check(
            "max_stars",
            self.max_stars as f64,
            (3..=10_000).contains(&self.max_stars),
            "3 to 10000",
        )?;
        check(
            "id_stars",
            self.id_stars as f64,
            (3..=10_000).contains(&self.id_stars),
            "3 to 10000",
        )?;
        Ok(())
    }

    /// The ideal pinhole of this image size with horizontal field `fov_deg`
    /// ([`CameraModel::pinhole`]: principal point at the centre, no distortion).
    pub(crate) fn camera(&self, fov_deg: f64) -> Result<CameraModel, PlateError> {
        Ok(CameraModel::pinhole(
            self.width_px,
            self.height_px,
            fov_deg,
        )?)
    }
}
