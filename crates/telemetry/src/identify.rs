//! The identify-then-calibrate step: rows of a telemetry file without a camera solution get
//! one from their centroids (a FRAMES.json file), identified in the prior cone of the predicted
//! camera attitude.
//!
//! Two passes: a first calibration on the rows that have a camera solution gives the
//! prediction (without enough of them, the nominal chain does, with a wider cone); every row
//! without a solution whose `frame_id` the frames file holds is identified around it; solved
//! rows take QUEST's attitude and sigmas. The caller then runs the final calibration
//! ([`crate::calibrate::calibrate`]) on all rows. Nothing here opens a file: the caller reads the
//! frames file and the catalogue.

use std::collections::HashMap;

use boresight_calib::CalibratedModel;
use boresight_catalog::Catalog;
use boresight_detector::frames_file::FramesFile;
use boresight_detector::{DetectorError, measured_stars};
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{ARCSEC_PER_RAD, RAD_PER_DEG};
use boresight_starid::{FieldOfView, IdentificationSky, Prior, Solver, SolverParams, StarIdError};

use crate::calibrate::{CalibrateParams, calibrate};
use crate::system::System;
use crate::telemetry::Telemetry;

/// Tuning of the identification of rows without a camera solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyParams {
    /// Prior cone radius, degrees. `None`: 1 around a first calibration's prediction, 3
    /// around the nominal chain's.
    pub prior_deg: Option<f64>,
    /// One-axis centroid noise of the frames' centroids, pixels. Default 0.1.
    pub sigma_px: f64,
    /// Faintest catalogue V magnitude in the identification database. Default 6.5.
    pub mag_limit: f64,
}

impl Default for IdentifyParams {
    fn default() -> Self {
        Self {
            prior_deg: None,
            sigma_px: 0.1,
            mag_limit: 6.5,
        }
    }
}

/// What the identification of rows without a camera solution did.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// The frames file's name.
    pub file: String,
    /// Rows without a camera solution that the frames file has.
    pub tried: usize,
    /// Of those, the ones identified.
    pub solved: usize,
    /// Rows without a camera solution that the frames file lacks.
    pub absent: usize,
    /// Where the prior came from, with its cone radius (for the report).
    pub prior: String,
}

/// Why the identification could not run (a frame that does not identify is not an error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IdentifyError {
    /// The frames file's camera was refused.
    #[error("{file}: camera: {source}")]
    Camera {
        /// The frames file.
        file: String,
        /// Why.
        source: DetectorError,
    },
    /// The database or the solver refused its parameters, or a frame's input.
    #[error("{file}: {context}: {source}")]
    StarId {
        /// The frames file.
        file: String,
        /// Where: the database, or the frame id.
        context: String,
        /// Why.
        source: StarIdError,
    },
}

/// Identifies the rows of `telemetry` without a camera solution that `frames` (named
/// `frames_name`) has centroids for, filling in their camera attitude and sigmas; see the
/// module notes. `catalog` is the star catalogue at any epoch (propagated to the frames').
pub fn identify_missing(
    system: &System,
    telemetry: &mut Telemetry,
    calibrate_params: &CalibrateParams,
    frames: &FramesFile,
    frames_name: &str,
    catalog: &Catalog,
    params: &IdentifyParams,
) -> Result<Identified, IdentifyError> {
    let camera = frames.camera().map_err(|source| IdentifyError::Camera {
        file: frames_name.to_owned(),
        source,
    })?;
    let star_id = |context: String| {
        move |source| IdentifyError::StarId {
            file: frames_name.to_owned(),
            context,
            source,
        }
    };
    // A first calibration on the rows that have a camera solution gives the prior; without
    // one, the nominal chain does (a misalignment of a degree or two: a wider cone).
    // (Its error only says that the nominal chain is used: no source name needed.)
    let first = calibrate(system, telemetry, "first pass", calibrate_params);
    let (model, radius_deg, prior) = match &first {
        Ok(run) => (
            run.calibration.model,
            params.prior_deg.unwrap_or(1.0),
            format!(
                "the {} calibration of the rows with a camera solution",
                calibrate_params.model.cli_name()
            ),
        ),
        Err(_) => (
            CalibratedModel {
                terms: Default::default(),
                values: Default::default(),
                mounts: system.mounts,
                chain: ChainErrors::default(),
            },
            params.prior_deg.unwrap_or(3.0),
            "the nominal chain (too few rows with a camera solution to calibrate first)".into(),
        ),
    };
    let by_id: HashMap<u64, usize> = frames
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| (f.id, i))
        .collect();
    let missing: Vec<usize> = (0..telemetry.rows.len())
        .filter(|&i| telemetry.rows[i].camera.is_none())
        .collect();
    let todo: Vec<(usize, usize)> = missing
        .iter()
        .filter_map(|&i| by_id.get(&telemetry.rows[i].frame_id).map(|&k| (i, k)))
        .collect();
    let mut identified = Identified {
        file: frames_name.to_owned(),
        tried: todo.len(),
        solved: 0,
        absent: missing.len() - todo.len(),
        prior: format!("{prior}, cone radius {radius_deg} deg"),
    };
    if todo.is_empty() {
        return Ok(identified);
    }
    let epoch = frames.epoch_year.unwrap_or(2025.0);
    let field = FieldOfView::from_focal_px(
        f64::from(camera.width_px()),
        f64::from(camera.height_px()),
        camera.focal_px(),
    )
    .map_err(star_id("database".into()))?;
    let sky = IdentificationSky::build(catalog, epoch, params.mag_limit, field)
        .map_err(star_id("database".into()))?;
    let mut solver =
        Solver::new(sky.database(), SolverParams::default()).map_err(star_id("solver".into()))?;
    let mut measured = Vec::new();
    for (row_index, frame_index) in todo {
        let (Some(row), Some(frame)) = (
            telemetry.rows.get_mut(row_index),
            frames.frames.get(frame_index),
        ) else {
            continue;
        };
        measured_stars(
            &camera,
            frame
                .centroids
                .iter()
                .enumerate()
                .map(|(i, &c)| (c, frame.flux_magnitude(i))),
            params.sigma_px,
            &mut measured,
        );
        let angles = GimbalAngles::new(row.outer_deg * RAD_PER_DEG, row.inner_deg * RAD_PER_DEG)
            .unwrap_or(GimbalAngles::zero());
        let prior = Prior {
            attitude: model.predict_at(&row.tracker, &angles),
            radius_rad: radius_deg * RAD_PER_DEG,
        };
        let id = solver
            .identify(&measured, Some(&prior))
            .map_err(star_id(format!("frame id {}", frame.id)))?;
        if let Some(solution) = id.identified() {
            identified.solved += 1;
            row.camera = Some(solution.attitude);
            row.camera_sigma_arcsec =
                Some([0, 1, 2].map(|k| solution.covariance[(k, k)].sqrt() * ARCSEC_PER_RAD));
        }
    }
    Ok(identified)
}
