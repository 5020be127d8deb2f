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
//!
//! The frames of one file are one camera's: both [`identify_missing`] and [`identify_frames`]
//! identify them as a batch ([`boresight_starid::identify_batch`]), so that the centroid noise
//! pooled from the frames of four or more stars replaces the given `sigma_px` in a second pass
//! (`IdentifyParams::pool_noise`, on by default; `docs/starid.md`, "The noise is pooled over a
//! file's frames").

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
    BatchError, BatchFrame, BatchResult, FieldOfView, IdentificationSky, MIN_POOL_DOF,
    MeasuredStar, PooledNoise, Prior, SolverParams, StarIdError, identify_batch, scale_sigmas,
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
    /// Pool the frames' residuals into the camera's centroid noise and identify every frame
    /// again with it ([`boresight_starid::identify_batch`]). Default true; false: each frame
    /// at `sigma_px` alone.
    pub pool_noise: bool,
}

impl Default for IdentifyParams {
    fn default() -> Self {
        Self {
            prior_deg: None,
            sigma_px: 0.1,
            mag_limit: 6.5,
            pool_noise: true,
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
    /// The centroid noise found over the frames (for the report).
    pub noise: Noise,
}

/// The centroid noise the frames were identified at: the given one, or the one pooled over
/// them ([`IdentifyParams::pool_noise`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// The given one-axis centroid noise, pixels ([`IdentifyParams::sigma_px`]).
    pub sigma_px: f64,
    /// Whether pooling was asked for.
    pub pool: bool,
    /// What was pooled (`None`: pooling off, or fewer than [`MIN_POOL_DOF`] degrees of
    /// freedom from frames identified with four or more stars).
    pub pooled: Option<PooledNoise>,
}

impl Noise {
    /// The one-axis noise the frames' stars were finally given, pixels (the given one times
    /// the pooled bound).
    pub fn used_sigma_px(&self) -> f64 {
        self.sigma_px * self.pooled.map_or(1.0, |p| p.scale)
    }

    /// One sentence for stderr and the report: what was pooled, or why nothing was.
    pub fn describe(&self) -> String {
        match (&self.pooled, self.pool) {
            (Some(p), _) => format!(
                "centroid noise pooled over {} frames ({} left out, {:.0} degrees of freedom): \
                 {:.3} px (upper 95 % bound {:.3} px, given {} px); every frame identified \
                 again at the bound",
                p.frames,
                p.trimmed,
                p.dof,
                self.sigma_px * p.estimate,
                self.used_sigma_px(),
                self.sigma_px
            ),
            (None, true) => format!(
                "centroid noise not pooled: fewer than {MIN_POOL_DOF} degrees of freedom from \
                 the frames identified with 4 or more stars; every frame at the given {} px",
                self.sigma_px
            ),
            (None, false) => format!(
                "centroid noise not pooled (--no-pool-noise): every frame at the given {} px",
                self.sigma_px
            ),
        }
    }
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
            noise: id.noise,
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
        noise: Noise {
            sigma_px: params.sigma_px,
            pool: params.pool_noise,
            pooled: None,
        },
    };
    if todo.is_empty() {
        return Ok(identified);
    }
    let sky = frames_sky(&camera, frames, frames_name, catalog, params)?;
    // The batch: (row, frame) of each entry, in the order of `todo`.
    let mut batch = Vec::with_capacity(todo.len());
    let mut entries = Vec::with_capacity(todo.len());
    for &(row_index, frame_index) in &todo {
        let (Some(row), Some(frame)) = (
            telemetry.rows.get(row_index),
            frames.frames.get(frame_index),
        ) else {
            continue;
        };
        let mut stars = Vec::new();
        frame_stars(&camera, frame, params, &mut stars);
        let angles = GimbalAngles::new(row.outer_deg * RAD_PER_DEG, row.inner_deg * RAD_PER_DEG)
            .unwrap_or(GimbalAngles::zero());
        batch.push(BatchFrame {
            stars,
            prior: Some(Prior {
                attitude: model.predict_at(&row.tracker, &angles),
                radius_rad: radius_deg * RAD_PER_DEG,
            }),
        });
        entries.push((row_index, frame.id));
    }
    let result = identify_all(sky.database(), &batch, &entries, frames_name, params)?;
    identified.noise.pooled = result.pooled;
    for (id, &(row_index, _)) in result.identifications.iter().zip(&entries) {
        let (Some(row), Some(solution)) = (telemetry.rows.get_mut(row_index), id.identified())
        else {
            continue;
        };
        identified.solved += 1;
        row.camera = Some(solution.attitude);
        row.camera_sigma_arcsec =
            Some([0, 1, 2].map(|k| solution.covariance[(k, k)].sqrt() * ARCSEC_PER_RAD));
    }
    Ok(identified)
}

/// Identifies `batch` (each entry's frame id in `entries`, the same order) with the default
/// solver parameters, pooling the noise when [`IdentifyParams::pool_noise`] asks for it; a
/// frame refused by the solver is an error naming its frame id.
fn identify_all<T>(
    db: &boresight_starid::Database,
    batch: &[BatchFrame],
    entries: &[(T, u64)],
    frames_name: &str,
    params: &IdentifyParams,
) -> Result<BatchResult, IdentifyError> {
    identify_batch(db, SolverParams::default(), batch, params.pool_noise).map_err(
        |BatchError { frame, source }| {
            let context = entries
                .get(frame)
                .map_or_else(|| "solver".to_owned(), |e| format!("frame id {}", e.1));
            star_id(frames_name, context)(source)
        },
    )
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
    /// The centroid noise the frames were identified at, pooled over them by default.
    pub noise: Noise,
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
        noise: Noise {
            sigma_px: params.sigma_px,
            pool: params.pool_noise,
            pooled: None,
        },
    };
    let sky = frames_sky(&model, frames, frames_name, catalog, params)?;
    let db = sky.database();
    // The batch: the frames with a tracker and encoder sample, each entry (its index in the
    // file, with the observer's velocity there, and its id).
    let mut batch = Vec::new();
    let mut entries = Vec::new();
    for (k, frame) in frames.frames.iter().enumerate() {
        let (Some(&stamp), Some(_)) = (camera.times.times.get(k), camera.solutions.get(k)) else {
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
        let mut stars = Vec::new();
        frame_stars(&model, frame, params, &mut stars);
        batch.push(BatchFrame {
            stars,
            prior: Some(Prior {
                attitude: nominal.predict_at(&sample.tracker, &sample.angles),
                radius_rad: radius_deg * RAD_PER_DEG,
            }),
        });
        entries.push(((k, sample.beta), frame.id));
    }
    let result = identify_all(db, &batch, &entries, frames_name, params)?;
    out.noise.pooled = result.pooled;
    // The sigmas the stars were identified with (the pooled bound's, when pooled).
    let factor = result.pooled.map_or(1.0, |p| p.scale);
    let mut measured = Vec::new();
    for ((id, frame), ((k, beta), _)) in result.identifications.iter().zip(&batch).zip(&entries) {
        let (Some(slot), Some(solution)) = (camera.solutions.get_mut(*k), id.identified()) else {
            continue;
        };
        scale_sigmas(&frame.stars, factor, &mut measured);
        out.solved += 1;
        let mut attitude = solution.attitude;
        if let Some(beta) = beta {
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
