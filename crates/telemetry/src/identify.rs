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
use boresight_detector::frames_file::{FrameEntry, FramesFile};
use boresight_detector::{CameraModel, DetectorError, measured_stars};
use boresight_frames::aberration::aberrate;
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{ARCSEC_PER_RAD, RAD_PER_DEG, UnitVector};
use boresight_starid::attitude::{Observation as StarObservation, quest};
use boresight_starid::{
    FieldOfView, IdentificationSky, MeasuredStar, Prior, Solver, SolverParams, StarIdError,
};

use crate::calibrate::{CalibrateParams, calibrate};
use crate::streams::{CameraStream, Streams};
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
    /// The frames file was the camera stream itself ([`identify_frames`]), not a supplement
    /// to a telemetry file's rows.
    pub camera_stream: bool,
}

impl From<&FramesIdentified> for Identified {
    fn from(id: &FramesIdentified) -> Self {
        Self {
            file: id.file.clone(),
            tried: id.frames,
            solved: id.solved,
            absent: 0,
            prior: format!(
                "{}; {} frames refitted against the catalogue directions aberrated to the \
                 observer's velocity, {} without a tracker and encoder sample at their time, \
                 {} refused for their input",
                id.prior,
                id.aberration_refits,
                id.no_sample,
                id.refused.len()
            ),
            camera_stream: true,
        }
    }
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

/// The frames file's camera.
fn frames_camera(frames: &FramesFile, frames_name: &str) -> Result<CameraModel, IdentifyError> {
    frames.camera().map_err(|source| IdentifyError::Camera {
        file: frames_name.to_owned(),
        source,
    })
}

/// An identification error of `frames_name` at `context`.
fn star_id(frames_name: &str, context: String) -> impl FnOnce(StarIdError) -> IdentifyError {
    let file = frames_name.to_owned();
    move |source| IdentifyError::StarId {
        file,
        context,
        source,
    }
}

/// The identification database of the frames' camera: `catalog` to `mag_limit` at the
/// frames' epoch (default 2025.0).
fn frames_sky(
    camera: &CameraModel,
    frames: &FramesFile,
    frames_name: &str,
    catalog: &Catalog,
    params: &IdentifyParams,
) -> Result<IdentificationSky, IdentifyError> {
    let epoch = frames.epoch_year.unwrap_or(2025.0);
    let field = FieldOfView::from_focal_px(
        f64::from(camera.width_px()),
        f64::from(camera.height_px()),
        camera.focal_px(),
    )
    .map_err(star_id(frames_name, "database".into()))?;
    IdentificationSky::build(catalog, epoch, params.mag_limit, field)
        .map_err(star_id(frames_name, "database".into()))
}

/// A frame's centroids as measured stars (magnitudes from their fluxes).
fn frame_stars(
    camera: &CameraModel,
    frame: &FrameEntry,
    params: &IdentifyParams,
    out: &mut Vec<MeasuredStar>,
) {
    measured_stars(
        camera,
        frame
            .centroids
            .iter()
            .enumerate()
            .map(|(i, &c)| (c, frame.flux_magnitude(i))),
        params.sigma_px,
        out,
    );
}

/// The nominal chain (no misalignment): the prior when nothing is calibrated yet.
fn nominal_chain(system: &System) -> CalibratedModel {
    CalibratedModel {
        terms: Default::default(),
        values: Default::default(),
        mounts: system.mounts,
        chain: ChainErrors::default(),
    }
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
    let camera = frames_camera(frames, frames_name)?;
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
            nominal_chain(system),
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
        camera_stream: false,
    };
    if todo.is_empty() {
        return Ok(identified);
    }
    let sky = frames_sky(&camera, frames, frames_name, catalog, params)?;
    let mut solver = Solver::new(sky.database(), SolverParams::default())
        .map_err(star_id(frames_name, "solver".into()))?;
    let mut measured = Vec::new();
    for (row_index, frame_index) in todo {
        let (Some(row), Some(frame)) = (
            telemetry.rows.get_mut(row_index),
            frames.frames.get(frame_index),
        ) else {
            continue;
        };
        frame_stars(&camera, frame, params, &mut measured);
        let angles = GimbalAngles::new(row.outer_deg * RAD_PER_DEG, row.inner_deg * RAD_PER_DEG)
            .unwrap_or(GimbalAngles::zero());
        let prior = Prior {
            attitude: model.predict_at(&row.tracker, &angles),
            radius_rad: radius_deg * RAD_PER_DEG,
        };
        let id = solver
            .identify(&measured, Some(&prior))
            .map_err(star_id(frames_name, format!("frame id {}", frame.id)))?;
        if let Some(solution) = id.identified() {
            identified.solved += 1;
            row.camera = Some(solution.attitude);
            row.camera_sigma_arcsec =
                Some([0, 1, 2].map(|k| solution.covariance[(k, k)].sqrt() * ARCSEC_PER_RAD));
        }
    }
    Ok(identified)
}

/// What the identification of a FRAMES.json camera stream did ([`identify_frames`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FramesIdentified {
    /// The frames file's name.
    pub file: String,
    /// Its frames.
    pub frames: usize,
    /// Frames identified.
    pub solved: usize,
    /// Of those, the ones refitted against aberrated catalogue directions (a velocity sample
    /// at the frame's time).
    pub aberration_refits: usize,
    /// Frames with no tracker or encoder sample at their time (left to the streams' skip
    /// reasons: no prior to identify in).
    pub no_sample: usize,
    /// Frames refused for their input (frame id, why), e.g. a centroid off the image.
    pub refused: Vec<(u64, String)>,
    /// The prior (for the report).
    pub prior: String,
}

/// Identifies the frames of a FRAMES.json camera stream (`camera`, from
/// [`crate::streams::frame_times`] on the same `frames`), filling in its solutions.
///
/// Each frame is identified in the cone (`prior_deg`, default 3 degrees) around the nominal
/// chain's camera attitude at its stamped time (the tracker and encoders interpolated there).
/// With a velocity stream, an identified frame's attitude is refitted (QUEST, the same
/// matched stars and weights) against the catalogue directions aberrated to the observer's
/// velocity at that time: the camera sees apparent directions, so this is its geometric
/// attitude and nothing corrects it afterwards ([`crate::streams::CameraSource`]). The
/// covariance is the identification's.
#[allow(clippy::too_many_arguments)]
pub fn identify_frames(
    camera: &mut CameraStream,
    frames: &FramesFile,
    frames_name: &str,
    system: &System,
    streams: &Streams,
    catalog: &Catalog,
    params: &IdentifyParams,
) -> Result<FramesIdentified, IdentifyError> {
    let model = frames_camera(frames, frames_name)?;
    let radius_deg = params.prior_deg.unwrap_or(3.0);
    let nominal = nominal_chain(system);
    let mut out = FramesIdentified {
        file: frames_name.to_owned(),
        frames: frames.frames.len(),
        solved: 0,
        aberration_refits: 0,
        no_sample: 0,
        refused: Vec::new(),
        prior: format!("the nominal chain at each frame's time, cone radius {radius_deg} deg"),
    };
    let sky = frames_sky(&model, frames, frames_name, catalog, params)?;
    let db = sky.database();
    let mut solver =
        Solver::new(db, SolverParams::default()).map_err(star_id(frames_name, "solver".into()))?;
    let mut measured = Vec::new();
    for (k, frame) in frames.frames.iter().enumerate() {
        let (Some(&stamp), Some(slot)) = (camera.times.times.get(k), camera.solutions.get_mut(k))
        else {
            break;
        };
        if let Err(e) = frames.check_frame(k, frames_name) {
            out.refused.push((frame.id, e.to_string()));
            continue;
        }
        let Ok(sample) = streams.sample(system, stamp) else {
            out.no_sample += 1;
            continue;
        };
        frame_stars(&model, frame, params, &mut measured);
        let prior = Prior {
            attitude: nominal.predict_at(&sample.tracker, &sample.angles),
            radius_rad: radius_deg * RAD_PER_DEG,
        };
        let id = solver
            .identify(&measured, Some(&prior))
            .map_err(star_id(frames_name, format!("frame id {}", frame.id)))?;
        let Some(solution) = id.identified() else {
            continue;
        };
        out.solved += 1;
        let mut attitude = solution.attitude;
        if let Some(beta) = &sample.beta {
            let observations: Vec<StarObservation> = solution
                .matched
                .iter()
                .filter_map(|m| {
                    let natural = db.direction(m.catalog)?;
                    let star = measured.get(m.measured)?;
                    Some(StarObservation::new(
                        UnitVector::from_unit_unchecked(aberrate(natural.as_vector(), beta)),
                        star.direction,
                        star.sigma_rad,
                    ))
                })
                .collect();
            if let Ok(refit) = quest(&observations) {
                attitude = refit.attitude;
                out.aberration_refits += 1;
            }
        }
        *slot = Some((*attitude.quaternion(), Some(solution.covariance)));
    }
    Ok(out)
}
