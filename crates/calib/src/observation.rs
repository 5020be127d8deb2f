//! One frame of calibration data, and its validation.
//!
//! # Error conventions
//!
//! Both covariances describe a small rotation error applied on the left, in the frame the
//! attitude maps into: a measured tracker attitude is `exp(d_t) A0` with `d_t` in tracker
//! components, a measured camera attitude `exp(d_c) A4` with `d_c` in camera components (the
//! QUEST covariance of the camera's own solution is of this kind). Units are rad^2; the third
//! axis of each frame is its boresight (roll).

use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{Camera, Icrs, Rotation, StarTracker};
use nalgebra::{Matrix3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::CalibError;

/// Largest accepted `| |q| - 1 |` of a stored quaternion (the frames crate's own tolerance).
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;
/// Largest accepted asymmetry of a covariance, relative to its largest element.
const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// The camera's own attitude solution for a frame, from its star identification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraSolution {
    /// The measured camera attitude `A4`.
    pub attitude: Rotation<Icrs, Camera>,
    /// Covariance of its error (camera components, rad^2), e.g. QUEST's.
    pub cov: Matrix3<f64>,
}

/// One frame: tracker attitude, encoder angles and, when the camera solved, its attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Time of the frame, seconds (any epoch; carried through to the residuals).
    pub time_s: f64,
    /// The frame's identifier, carried through to residuals and down-weighting reports.
    pub frame_id: u64,
    /// The measured tracker attitude `A0`.
    pub tracker: Rotation<Icrs, StarTracker>,
    /// Covariance of the tracker's error (tracker components, rad^2).
    pub tracker_cov: Matrix3<f64>,
    /// The encoder readings `alpha`, `beta`.
    pub angles: GimbalAngles,
    /// The camera's solution, or `None` when it did not solve (the frame is counted).
    pub camera: Option<CameraSolution>,
}

/// A diagonal covariance (rad^2) from per-axis standard deviations (radians, roll last).
pub fn covariance_from_sigmas(sigmas: [f64; 3]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(
        sigmas[0] * sigmas[0],
        sigmas[1] * sigmas[1],
        sigmas[2] * sigmas[2],
    ))
}

impl Observation {
    /// Checks every field; see [`validate`].
    fn check(&self, index: usize) -> Result<(), CalibError> {
        let fail = |field: &'static str, problem: String| CalibError::InvalidObservation {
            index,
            frame_id: self.frame_id,
            field,
            problem,
        };
        if !self.time_s.is_finite() {
            return Err(fail("time_s", format!("{} is not finite", self.time_s)));
        }
        check_quaternion(self.tracker.quaternion()).map_err(|p| fail("tracker", p))?;
        check_covariance(&self.tracker_cov, false).map_err(|p| fail("tracker_cov", p))?;
        // The angles' constructor refuses NaN, but deserialisation does not pass through it.
        if !self.angles.outer().is_finite() || !self.angles.inner().is_finite() {
            return Err(fail(
                "angles",
                format!(
                    "({}, {}) is not finite",
                    self.angles.outer(),
                    self.angles.inner()
                ),
            ));
        }
        if let Some(camera) = &self.camera {
            check_quaternion(camera.attitude.quaternion())
                .map_err(|p| fail("camera.attitude", p))?;
            check_covariance(&camera.cov, true).map_err(|p| fail("camera.cov", p))?;
        }
        Ok(())
    }
}

/// Checks all observations: finite time, unit finite quaternions, finite angles, symmetric
/// covariances (the tracker's positive semi-definite, the camera's positive definite).
/// The first failure is returned, naming its index, frame id and field.
pub fn validate(observations: &[Observation]) -> Result<(), CalibError> {
    observations
        .iter()
        .enumerate()
        .try_for_each(|(i, o)| o.check(i))
}

fn check_quaternion(q: &UnitQuaternion<f64>) -> Result<(), String> {
    let q = q.quaternion();
    if !q.coords.iter().all(|c| c.is_finite()) {
        return Err(format!(
            "quaternion ({}, {}, {}, {}) is not finite",
            q.w, q.i, q.j, q.k
        ));
    }
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!(
            "quaternion norm {norm} differs from 1 by more than {QUATERNION_NORM_TOLERANCE:e}"
        ));
    }
    Ok(())
}

fn check_covariance(c: &Matrix3<f64>, definite: bool) -> Result<(), String> {
    if !c.iter().all(|x| x.is_finite()) {
        return Err("covariance has a non-finite element".to_owned());
    }
    let scale = c.abs().max();
    let asymmetry = (c - c.transpose()).abs().max();
    if asymmetry > SYMMETRY_TOLERANCE * scale {
        return Err(format!(
            "covariance is not symmetric (max |C - C^T| = {asymmetry:e})"
        ));
    }
    if definite {
        if c.cholesky().is_none() {
            return Err("covariance is not positive definite".to_owned());
        }
    } else {
        // Semi-definite: a perfect tracker (zero covariance) is allowed. A symmetric matrix
        // is positive semi-definite exactly when all its principal minors are non-negative;
        // each is compared with the same power of the scale (cheaper than an eigensolver,
        // which matters at 10,000 frames).
        let tol = SYMMETRY_TOLERANCE;
        let m2 = |i: usize, j: usize| c[(i, i)] * c[(j, j)] - c[(i, j)] * c[(j, i)];
        let minors = [
            (c[(0, 0)], scale),
            (c[(1, 1)], scale),
            (c[(2, 2)], scale),
            (m2(0, 1), scale * scale),
            (m2(0, 2), scale * scale),
            (m2(1, 2), scale * scale),
            (c.determinant(), scale * scale * scale),
        ];
        if minors.iter().any(|&(m, s)| m < -tol * s) {
            return Err("covariance is not positive semi-definite".to_owned());
        }
    }
    Ok(())
}
