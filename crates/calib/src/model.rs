//! A calibrated model: the known mounts plus estimated chain errors, which predicts the camera
//! attitude for any tracker attitude and encoder angles.

use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{Camera, Icrs, Rotation, StarTracker};
use serde::{Deserialize, Serialize};

use crate::CalibError;

/// The mounts `C1`, `C2` and the chain errors: `A4 = M C4(beta) N C3(alpha) B C2 C1 A0`.
///
/// Every estimator of this crate produces one: the paper's and the two-angle estimators as a
/// constant `T` in the camera frame (`B = I`, `gamma = 0`, `M = T`), the full model with all
/// seven parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibratedModel {
    /// The known mounting rotations.
    pub mounts: Mounts,
    /// The estimated chain errors.
    pub chain: ChainErrors,
}

impl CalibratedModel {
    /// The predicted camera attitude for a tracker attitude and the encoder angles `alpha`
    /// (outer) and `beta` (inner), radians. Refuses non-finite angles.
    pub fn predict(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        alpha: f64,
        beta: f64,
    ) -> Result<Rotation<Icrs, Camera>, CalibError> {
        let angles = GimbalAngles::new(alpha, beta).map_err(|_| CalibError::NotFinite {
            what: "gimbal angle",
        })?;
        Ok(self.predict_at(tracker, &angles))
    }

    /// As [`CalibratedModel::predict`], for angles already checked.
    pub fn predict_at(
        &self,
        tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
    ) -> Rotation<Icrs, Camera> {
        self.chain.camera_attitude(&self.mounts, tracker, angles)
    }
}
