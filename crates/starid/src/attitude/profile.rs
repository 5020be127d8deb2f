//! The validated, weighted sums both solvers start from, with the spread and the weakest
//! direction of the information matrix.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use boresight_frames::{Camera, Icrs, Rotation};

use super::*;

/// The validated, weighted sums shared by both solvers.
#[derive(Debug, Clone, Copy)]
pub(super) struct Profile {
    /// Attitude profile matrix `sum a_i b_i r_i^T`, weights normalised to sum 1.
    pub(super) b: Matrix3<f64>,
    /// Information matrix `sum a_i (I - b_i b_i^T)`, weights normalised to sum 1.
    pub(super) information: Matrix3<f64>,
    /// The smallest sigma; weights are computed relative to it so that none overflows.
    pub(super) sigma_min: f64,
    /// `sum_i (sigma_min / sigma_i)^2`, so that `sum_i sigma_i^-2 = relative_sum / sigma_min^2`.
    pub(super) relative_sum: f64,
    /// Spread of the observed directions, radians.
    pub(super) spread_rad: f64,
}

impl Profile {
    pub(super) fn new(
        observations: &[Observation],
        params: &AttitudeParams,
    ) -> Result<Self, AttitudeError> {
        if observations.len() < 2 {
            return Err(AttitudeError::TooFewVectors {
                got: observations.len(),
            });
        }
        let mut sigma_min = f64::INFINITY;
        for (index, o) in observations.iter().enumerate() {
            if !o.reference.as_vector().iter().all(|c| c.is_finite()) {
                return Err(AttitudeError::NotFinite {
                    index,
                    what: "reference",
                });
            }
            if !o.observed.as_vector().iter().all(|c| c.is_finite()) {
                return Err(AttitudeError::NotFinite {
                    index,
                    what: "observed",
                });
            }
            let s = o.sigma_rad;
            if !(s.is_finite() && s > 0.0 && s * s >= f64::MIN_POSITIVE) {
                return Err(AttitudeError::InvalidSigma {
                    index,
                    sigma_rad: s,
                });
            }
            sigma_min = sigma_min.min(s);
        }
        let mut relative_sum = 0.0;
        for o in observations {
            let ratio = sigma_min / o.sigma_rad;
            relative_sum += ratio * ratio;
        }
        let mut b = Matrix3::zeros();
        let mut outer = Matrix3::zeros();
        for o in observations {
            let ratio = sigma_min / o.sigma_rad;
            let a = ratio * ratio / relative_sum;
            let obs = o.observed.as_vector();
            b += (obs * a) * o.reference.as_vector().transpose();
            outer += (obs * a) * obs.transpose();
        }
        let information = Matrix3::identity() - outer;
        let weakest = smallest_symmetric_eigenvalue(&information).clamp(0.0, 1.0);
        let spread_rad = 2.0 * weakest.sqrt().asin();
        if !(spread_rad > 0.0 && spread_rad >= params.min_spread_rad) {
            return Err(AttitudeError::Degenerate {
                spread_rad,
                min_spread_rad: params.min_spread_rad,
            });
        }
        Ok(Self {
            b,
            information,
            sigma_min,
            relative_sum,
            spread_rad,
        })
    }

    /// The solution from the optimal quaternion: covariance, loss and diagnostics.
    pub(super) fn finish(
        &self,
        observations: &[Observation],
        q: UnitQuaternion<f64>,
        lambda_max: f64,
        method: Method,
        iterations: u32,
        rotated_about: Option<Axis>,
    ) -> Result<AttitudeSolution, AttitudeError> {
        let degenerate = AttitudeError::Degenerate {
            spread_rad: self.spread_rad,
            min_spread_rad: 0.0,
        };
        // Cholesky, not a plain inverse: an information matrix that rounding has left
        // indefinite (spreads below ~1e-8 rad) would give a covariance with negative
        // variances, which no error can be checked against.
        let inverse = self.information.cholesky().ok_or(degenerate)?.inverse();
        let scaled = inverse * (self.sigma_min * self.sigma_min / self.relative_sum);
        let covariance = (scaled + scaled.transpose()) * 0.5;
        if !covariance.iter().all(|c| c.is_finite()) {
            return Err(degenerate);
        }
        let attitude = Rotation::<Icrs, Camera>::from_quaternion_unchecked(q);
        let mut weighted_chord_sq = 0.0;
        for o in observations {
            let predicted = attitude.apply(&o.reference);
            let ratio = self.sigma_min / o.sigma_rad;
            weighted_chord_sq +=
                ratio * ratio * (o.observed.as_vector() - predicted.as_vector()).norm_squared();
        }
        let loss = 0.5 * weighted_chord_sq / (self.sigma_min * self.sigma_min);
        Ok(AttitudeSolution {
            attitude,
            covariance,
            loss,
            lambda_max,
            spread_rad: self.spread_rad,
            method,
            iterations,
            rotated_about,
            observations: observations.len(),
        })
    }
}

/// The smallest eigenvalue of a symmetric 3x3 matrix, in closed form (the trigonometric
/// solution of the characteristic cubic; Smith 1961). Its absolute error is a few ulp of the
/// matrix norm, and it stays accurate when the two larger eigenvalues coincide.
pub(super) fn smallest_symmetric_eigenvalue(m: &Matrix3<f64>) -> f64 {
    let off = m[(0, 1)] * m[(0, 1)] + m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)];
    let mean = m.trace() / 3.0;
    let d = Vector3::new(m[(0, 0)] - mean, m[(1, 1)] - mean, m[(2, 2)] - mean);
    let p2 = d.norm_squared() + 2.0 * off;
    if p2.is_nan() || p2 <= 0.0 {
        // A multiple of the identity.
        return mean;
    }
    let p = (p2 / 6.0).sqrt();
    let shifted = symmetric_from_upper(m) - Matrix3::identity() * mean;
    let r = (shifted.determinant() / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    mean + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

/// The symmetric matrix with the upper triangle of `m`.
fn symmetric_from_upper(m: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::new(
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(0, 1)],
        m[(1, 1)],
        m[(1, 2)],
        m[(0, 2)],
        m[(1, 2)],
        m[(2, 2)],
    )
}
