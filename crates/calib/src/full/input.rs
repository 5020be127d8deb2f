//! The full model's streamed input ([`FullModelInput`]) and the slice function on it
//! ([`fit_full_model`]).

use boresight_frames::gimbal::Mounts;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use super::residual::Frame;
use super::{FullModelFit, FullModelParams};
use crate::so3::{about_x, about_y};
use crate::store::{Intake, PerFrame, Storage, Store};
use crate::{CalibError, Observation, ObservationSink};

/// The full model's input, given one observation at a time: each is validated and prepared
/// (352 bytes a frame with a camera solution, 8 for the id of one without) in a [`Storage`];
/// the fit then makes its passes over those. [`fit_full_model`] is this on a slice, in memory.
#[derive(Debug)]
pub struct FullModelInput {
    pub(super) mounts: Mounts,
    c21: UnitQuaternion<f64>,
    c21m: Matrix3<f64>,
    pub(super) intake: Intake<Frame>,
    pub(super) without_camera: Store<u64>,
    pub(super) storage: Storage,
}

impl FullModelInput {
    /// An empty input for a gimbal with `mounts`.
    pub fn new(mounts: &Mounts, storage: &Storage) -> Self {
        let c21 = mounts.body_to_gimbal_base.quaternion() * mounts.tracker_to_body.quaternion();
        Self {
            mounts: *mounts,
            c21,
            c21m: c21.to_rotation_matrix().into_inner(),
            intake: Intake::new(storage, "full-model frames"),
            without_camera: storage.store("full-model frames without a camera"),
            storage: storage.clone(),
        }
    }
}

impl ObservationSink for FullModelInput {
    fn push(&mut self, o: &Observation) -> Result<(), CalibError> {
        let (c21, c21m, without_camera) = (self.c21, self.c21m, &mut self.without_camera);
        self.intake.push(o, |index| {
            let Some(camera) = &o.camera else {
                without_camera.push(o.frame_id)?;
                return Ok(None);
            };
            Ok(Some(Frame {
                index: index as u64,
                frame_id: o.frame_id,
                time_s: o.time_s,
                a2: c21 * o.tracker.quaternion(),
                alpha: o.angles.outer(),
                beta: o.angles.inner(),
                c3: about_y(o.angles.outer()),
                c4: about_x(o.angles.inner()),
                a4: *camera.attitude.quaternion(),
                cov_camera: camera.cov,
                cov_tracker_base: c21m * o.tracker_cov * c21m.transpose(),
                omega_base: o
                    .motion
                    .map_or_else(Vector3::zeros, |m| c21m * m.tracker_rate),
                alpha_rate: o.motion.map_or(0.0, |m| m.outer_rate),
                beta_rate: o.motion.map_or(0.0, |m| m.inner_rate),
            }))
        })
    }

    fn len(&self) -> usize {
        self.intake.total()
    }

    fn reserve(&mut self, n: usize) {
        self.intake.frames.reserve(n);
    }
}
/// Fits the full model (a [`FullModelInput`] in memory; use one directly for data that do
/// not fit). Needs at least 7 frames with a camera solution (as many as parameters, so that
/// every parameter has redundancy and the robust weights mean something); fewer poses than
/// that in diversity give a `Deficient` verdict, not an error.
pub fn fit_full_model(
    mounts: &Mounts,
    observations: &[Observation],
    params: &FullModelParams,
) -> Result<FullModelFit, CalibError> {
    let mut input = FullModelInput::new(mounts, &Storage::memory());
    input.extend_from_slice(observations)?;
    input.fit(params, PerFrame::Keep)
}
