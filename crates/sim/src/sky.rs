//! The sky a campaign's camera sees: the catalogue index, the identification database and the
//! camera model, built once and shared by every frame (and by campaigns with the same camera).
//! The database comes from the workspace's one builder, [`IdentificationSky`].

use boresight_catalog::{Catalog, StarIndex};
use boresight_detector::{CameraModel, DetectorError};
use boresight_starid::{Database, FieldOfView, IdentificationSky, StarIdError};

use crate::scenario::CameraSpec;

/// Why the sky could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SkyError {
    /// The camera in the scenario was refused.
    #[error("camera: {0}")]
    Camera(#[from] DetectorError),
    /// The identification database could not be built.
    #[error("star identification database: {0}")]
    Database(#[from] StarIdError),
}

/// What identifies a sky: campaigns with equal keys can share one [`Sky`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkyKey {
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
    /// Width, pixels.
    pub width_px: u64,
    /// Height, pixels.
    pub height_px: u64,
    /// Limiting magnitude.
    pub mag_limit: f64,
    /// Epoch of the star positions, decimal year.
    pub epoch_year: f64,
}

impl SkyKey {
    /// The key of a scenario's camera and epoch.
    pub fn new(camera: &CameraSpec, epoch_year: f64) -> Self {
        Self {
            fov_deg: camera.fov_deg.get(),
            width_px: camera.width_px.get(),
            height_px: camera.height_px.get(),
            mag_limit: camera.mag_limit,
            epoch_year,
        }
    }
}

/// The catalogue index, the triangle database and the camera model of one camera and epoch.
#[derive(Debug)]
pub struct Sky {
    /// What it was built for.
    pub key: SkyKey,
    /// Stars to the limiting magnitude plus a margin (for the centroid simulator).
    pub index: StarIndex,
    /// The identification database, to the limiting magnitude.
    pub database: Database,
    /// The camera.
    pub camera: CameraModel,
}

/// Stars this much fainter than the limit stay in the index, for magnitude noise and
/// detection roll-off.
pub const INDEX_MARGIN_MAG: f64 = 1.0;

impl Sky {
    /// Builds the sky from a catalogue (any epoch: it is propagated to the key's).
    pub fn build(catalog: &Catalog, key: SkyKey) -> Result<Self, SkyError> {
        let to_u32 = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
        let camera =
            CameraModel::pinhole(to_u32(key.width_px), to_u32(key.height_px), key.fov_deg)?;
        let catalog = catalog.propagate_to(key.epoch_year);
        let index = StarIndex::new(&catalog, key.mag_limit + INDEX_MARGIN_MAG);
        let field = FieldOfView::pinhole(key.width_px as f64, key.height_px as f64, key.fov_deg)?;
        // The catalogue is at the key's epoch already: the builder uses it as it is.
        let database = IdentificationSky::build(&catalog, key.epoch_year, key.mag_limit, field)?
            .into_database();
        Ok(Self {
            key,
            index,
            database,
            camera,
        })
    }
}
