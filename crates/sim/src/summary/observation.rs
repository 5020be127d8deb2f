//! A `frames.csv` row as a calibration [`Observation`]: tracker attitude, encoder angles and
//! the camera's solution with its sigmas.

use boresight_calib::{CameraSolution, Observation, covariance_from_sigmas};
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{ARCSEC_PER_RAD, DEG_PER_RAD, Rotation};
use nalgebra::Matrix3;

use crate::record::FrameRecord;
use crate::scenario::Scenario;

/// The smallest camera sigma used as a weight, arcsec: noise-free campaigns report zero, and a
/// covariance must be positive definite.
pub const CAMERA_SIGMA_FLOOR_ARCSEC: f64 = 1e-3;

fn sigma_rad(arcsec: Option<f64>) -> f64 {
    arcsec.unwrap_or(0.0).max(CAMERA_SIGMA_FLOOR_ARCSEC) / ARCSEC_PER_RAD
}

/// Why a row is not a calibration observation: its frame and the field whose numbers are not
/// an attitude or an angle (cannot happen for rows the pipeline wrote; a row edited by hand or
/// damaged can).
#[derive(Debug, Clone, PartialEq)]
pub struct RowRejected {
    /// The row's frame index.
    pub frame: u64,
    /// The offending field(s), as named in `frames.csv`.
    pub field: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl std::fmt::Display for RowRejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "frame {}: {}: {}", self.frame, self.field, self.problem)
    }
}

/// The calibration observation of one row: tracker attitude, encoder angles and, when the
/// camera has an attitude, its solution. `tracker_cov` is the scenario's tracker covariance
/// (see [`tracker_covariance`]).
pub fn observation(
    r: &FrameRecord,
    tracker_cov: &Matrix3<f64>,
) -> Result<Observation, RowRejected> {
    let reject = |field: &'static str, e: &dyn std::fmt::Display| RowRejected {
        frame: r.frame,
        field,
        problem: e.to_string(),
    };
    let tracker = Rotation::from_wxyz([r.tracker_qw, r.tracker_qx, r.tracker_qy, r.tracker_qz])
        .map_err(|e| reject("tracker_qw..tracker_qz", &e))?;
    let angles = GimbalAngles::new(r.outer_deg / DEG_PER_RAD, r.inner_deg / DEG_PER_RAD)
        .map_err(|e| reject("outer_deg, inner_deg", &e))?;
    let camera = match (r.camera_qw, r.camera_qx, r.camera_qy, r.camera_qz) {
        (Some(w), Some(x), Some(y), Some(z)) if r.status.has_attitude() => {
            let attitude = Rotation::from_wxyz([w, x, y, z])
                .map_err(|e| reject("camera_qw..camera_qz", &e))?;
            let cov = match r.camera_covariance_arcsec2(CAMERA_SIGMA_FLOOR_ARCSEC) {
                Some(c) => {
                    let m = Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5])
                        / (ARCSEC_PER_RAD * ARCSEC_PER_RAD);
                    if m.cholesky().is_none() {
                        return Err(reject(
                            "camera_sigma_*_arcsec, camera_cov_*_arcsec2",
                            &"not a positive definite covariance",
                        ));
                    }
                    m
                }
                None => covariance_from_sigmas([
                    sigma_rad(r.camera_sigma_x_arcsec),
                    sigma_rad(r.camera_sigma_y_arcsec),
                    sigma_rad(r.camera_sigma_roll_arcsec),
                ]),
            };
            Some(CameraSolution { attitude, cov })
        }
        _ => None,
    };
    Ok(Observation {
        motion: None,
        time_s: r.time_s,
        frame_id: r.frame,
        tracker,
        tracker_cov: *tracker_cov,
        angles,
        camera,
    })
}

/// The tracker covariance of a scenario's observations (rad^2), from its tracker noise.
pub fn tracker_covariance(scenario: &Scenario) -> Matrix3<f64> {
    let t = scenario.tracker_noise;
    covariance_from_sigmas([t.x, t.y, t.z].map(|s| s / ARCSEC_PER_RAD))
}

/// The calibration observations of a campaign's rows, and the rows left out because their
/// numbers are not an attitude (cannot happen for rows the pipeline wrote).
pub fn observations(
    scenario: &Scenario,
    records: &[FrameRecord],
) -> (Vec<Observation>, Vec<RowRejected>) {
    let tracker_cov = tracker_covariance(scenario);
    let mut kept = Vec::with_capacity(records.len());
    let mut rejected = Vec::new();
    for r in records {
        match observation(r, &tracker_cov) {
            Ok(o) => kept.push(o),
            Err(e) => rejected.push(e),
        }
    }
    (kept, rejected)
}
