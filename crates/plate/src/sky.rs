//! [`PlateSky`]: what every plate solve runs against, built once: the identification sky for
//! the widest field searched, the catalogue index of the final matching, the trial focal
//! lengths.

use std::collections::HashMap;

use boresight_catalog::{Catalog, Star, StarIndex};
use boresight_detector::CameraModel;
use boresight_starid::{Database, FieldOfView, IdentificationSky};

use crate::{PlateError, PlateParams};

/// The most trial focal lengths a search may hold (bounds the time of an unsolvable image).
pub const MAX_TRIALS: usize = 400;

/// What a plate solve is built on: the identification database for the widest field, the
/// catalogue index for the final matching, and the trial focal lengths. Build once, share
/// between threads.
#[derive(Debug)]
pub struct PlateSky {
    pub(crate) params: PlateParams,
    /// The pinhole at the nominal field; the trial and fitted cameras are it at other focal
    /// lengths ([`PlateSky::camera`]).
    nominal: CameraModel,
    sky: IdentificationSky,
    index: StarIndex,
    by_hip: HashMap<u32, usize>,
    trials: Vec<f64>,
    pub(crate) scale_sigma: f64,
}

impl PlateSky {
    /// Builds the identification sky ([`IdentificationSky::build`]: the stars of `catalog` to
    /// `params.id_mag_limit`, the database for the widest field searched,
    /// [`PlateSky::identification_field`]) and the index (to `params.match_mag_limit`).
    /// `catalog` must already be at the epoch of observation ([`Catalog::propagate_to`]); it
    /// is used at its own epoch.
    pub fn new(catalog: &Catalog, params: PlateParams) -> Result<Self, PlateError> {
        let field = Self::identification_field(&params)?;
        let sky =
            IdentificationSky::build(catalog, catalog.epoch_year(), params.id_mag_limit, field)?;
        Self::with_sky(catalog, params, sky)
    }

    /// The field the identification database of `params` is built for: the widest trial
    /// field (the shortest trial focal length).
    pub fn identification_field(params: &PlateParams) -> Result<FieldOfView, PlateError> {
        params.validate()?;
        let f_min = trials(params)?
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        Ok(FieldOfView::from_focal_px(
            f64::from(params.width_px),
            f64::from(params.height_px),
            f_min,
        )?)
    }

    /// As [`PlateSky::new`], with an identification sky made by the caller (a database read
    /// from a file: [`IdentificationSky::plan`]). `sky` must be the stars of `catalog` to
    /// `params.id_mag_limit` for [`PlateSky::identification_field`]; a sky of another field or
    /// limit is refused.
    pub fn with_sky(
        catalog: &Catalog,
        params: PlateParams,
        sky: IdentificationSky,
    ) -> Result<Self, PlateError> {
        let field = Self::identification_field(&params)?;
        let db = sky.database().params();
        if db.field != field {
            return Err(PlateError::InvalidParameter {
                name: "sky",
                expected: "the identification sky of PlateSky::identification_field",
                value: db.field.tan_half_x(),
            });
        }
        // Exact: the limit the sky was made with is these bits.
        #[allow(clippy::float_cmp)]
        if db.mag_limit != params.id_mag_limit {
            return Err(PlateError::InvalidParameter {
                name: "sky",
                expected: "the identification sky to params.id_mag_limit",
                value: db.mag_limit,
            });
        }
        let nominal = params.camera(params.fov.nominal_deg)?;
        let trials = trials(&params)?;
        let index = StarIndex::new(catalog, params.match_mag_limit.max(params.id_mag_limit));
        let by_hip = index
            .stars()
            .iter()
            .enumerate()
            .map(|(i, s)| (s.hip, i))
            .collect();
        Ok(Self {
            params,
            nominal,
            sky,
            index,
            by_hip,
            trials,
            // Half a step is the largest scale error of the nearest trial: one sigma of it
            // (with a single trial, the step still sets the tolerance).
            scale_sigma: (0.5 * params.fov_step).max(2e-5),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &PlateParams {
        &self.params
    }

    /// The identification database.
    pub fn database(&self) -> &Database {
        self.sky.database()
    }

    /// The trial focal lengths, pixels, in the order tried.
    pub fn trials(&self) -> &[f64] {
        &self.trials
    }

    /// The image's pinhole camera at focal length `focal_px` pixels.
    pub(crate) fn camera(&self, focal_px: f64) -> Result<CameraModel, PlateError> {
        Ok(self.nominal.with_focal_px(focal_px)?)
    }

    /// The stars of the final matching (index order).
    pub(crate) fn index(&self) -> &StarIndex {
        &self.index
    }

    /// The index of star `hip` in [`PlateSky::index`].
    pub(crate) fn index_of(&self, hip: u32) -> Option<usize> {
        self.by_hip.get(&hip).copied()
    }

    /// The index star `s`.
    pub(crate) fn star(&self, s: usize) -> Option<&Star> {
        self.index.stars().get(s)
    }
}

/// The trial focal lengths of `params`, pixels, in the order tried: the nominal, then longer
/// and shorter by `1 + fov_step` in turn, to the ends of the field range (half a step of
/// slack), at most [`MAX_TRIALS`].
fn trials(params: &PlateParams) -> Result<Vec<f64>, PlateError> {
    let f_nominal = params.camera(params.fov.nominal_deg)?.focal_px();
    let f_short = params.camera(params.fov.max_deg)?.focal_px();
    let f_long = params.camera(params.fov.min_deg)?.focal_px();
    let ratio = 1.0 + params.fov_step;
    let mut trials = vec![f_nominal];
    for k in 1.. {
        let longer = f_nominal * ratio.powi(k);
        let shorter = f_nominal / ratio.powi(k);
        // Half a step of slack so the range ends are covered by the scale sigma.
        let slack = 1.0 + 0.5 * params.fov_step;
        let mut added = false;
        if longer <= f_long * slack {
            trials.push(longer);
            added = true;
        }
        if shorter >= f_short / slack {
            trials.push(shorter);
            added = true;
        }
        if !added || trials.len() >= MAX_TRIALS {
            break;
        }
    }
    trials.truncate(MAX_TRIALS);
    Ok(trials)
}
