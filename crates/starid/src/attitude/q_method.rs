//! The q-method (Davenport): the eigenvector of `K` by a symmetric eigensolver, QUEST's fallback.

use nalgebra::{Matrix3, Matrix4, SymmetricEigen, Vector3, Vector4};

use super::quest::unit_quaternion;
use super::*;

/// The q-method on a validated profile.
pub(super) fn q_method_from(
    profile: &Profile,
    observations: &[Observation],
) -> Result<AttitudeSolution, AttitudeError> {
    /// Sweeps allowed to nalgebra's implicit QR; a 4x4 needs a handful.
    const MAX_SWEEPS: usize = 1000;
    let b = &profile.b;
    // Written out from the definition, independently of `Terms` (this is QUEST's oracle).
    let sigma = b.trace();
    let z = Vector3::new(
        b[(2, 1)] - b[(1, 2)],
        b[(0, 2)] - b[(2, 0)],
        b[(1, 0)] - b[(0, 1)],
    );
    let lower = b + b.transpose() - Matrix3::identity() * sigma;
    let mut k = Matrix4::zeros();
    k[(0, 0)] = sigma;
    for i in 0..3 {
        k[(0, i + 1)] = z[i];
        k[(i + 1, 0)] = z[i];
        for j in 0..3 {
            k[(i + 1, j + 1)] = lower[(i, j)];
        }
    }
    let eigen = SymmetricEigen::try_new(k, f64::EPSILON, MAX_SWEEPS).ok_or(
        AttitudeError::NoConvergence {
            iterations: MAX_SWEEPS as u32,
        },
    )?;
    let mut best = 0;
    for i in 1..4 {
        if eigen.eigenvalues[i] > eigen.eigenvalues[best] {
            best = i;
        }
    }
    let v = eigen.eigenvectors.column(best);
    let q = unit_quaternion(&Vector4::new(v[0], v[1], v[2], v[3]))
        .ok_or(AttitudeError::NoConvergence { iterations: 0 })?;
    profile.finish(
        observations,
        q,
        eigen.eigenvalues[best],
        Method::QMethod,
        0,
        None,
    )
}
