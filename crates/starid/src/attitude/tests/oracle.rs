//! The test oracle of both solvers, sharing none of their code: Davenport's q-method on
//! unnormalised weights with its own `K`, Shuster's covariance summed and inverted here, and
//! Markley's SVD method, which does not go through `K` at all, to check the oracle's `K`.

use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3, Vector4};

use super::*;

/// What the oracle finds for a set of observations.
#[derive(Debug, Clone, Copy)]
pub(super) struct Oracle {
    /// The optimal attitude (ICRS -> camera).
    pub(super) attitude: Rotation<Icrs, Camera>,
    /// Shuster's covariance `(sum_i sigma_i^-2 (I - b_i b_i^T))^-1`, rad^2, camera frame.
    pub(super) covariance: Matrix3<f64>,
    /// The largest eigenvalue of `K` over the weight sum (1 for perfect data).
    pub(super) lambda_max: f64,
}

/// The attitude profile matrix `sum_i sigma_i^-2 b_i r_i^T` and the weight sum.
fn profile(obs: &[Observation]) -> (Matrix3<f64>, f64) {
    let mut b = Matrix3::zeros();
    let mut total = 0.0;
    for o in obs {
        let w = 1.0 / (o.sigma_rad * o.sigma_rad);
        b += o.observed.as_vector() * o.reference.as_vector().transpose() * w;
        total += w;
    }
    (b, total)
}

/// Davenport's q-method: `K = [[tr B, z^T], [z, B + B^T - tr B I]]` with
/// `z = sum_i w_i r_i x b_i` summed from the observations (not from `B`), the eigenvector of
/// its largest eigenvalue as a scalar-first quaternion. `None` when the covariance is not
/// positive definite (a degenerate geometry).
pub(super) fn q_method_oracle(obs: &[Observation]) -> Option<Oracle> {
    let (k, total) = davenport_k(obs);
    let mut information = Matrix3::zeros();
    for o in obs {
        let w = 1.0 / (o.sigma_rad * o.sigma_rad);
        let v = o.observed.as_vector();
        information += (Matrix3::identity() - v * v.transpose()) * w;
    }
    let eigen = k.symmetric_eigen();
    let best = eigen.eigenvalues.imax();
    let v: Vector4<f64> = eigen.eigenvectors.column(best).into();
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]));
    let covariance = information.cholesky()?.inverse();
    Some(Oracle {
        attitude: Rotation::from_quaternion_unchecked(q),
        covariance,
        lambda_max: eigen.eigenvalues[best] / total,
    })
}

/// Davenport's `K` on unnormalised weights, and the weight sum.
fn davenport_k(obs: &[Observation]) -> (Matrix4<f64>, f64) {
    let (b, total) = profile(obs);
    let mut z = Vector3::zeros();
    for o in obs {
        let w = 1.0 / (o.sigma_rad * o.sigma_rad);
        z += o.reference.as_vector().cross(o.observed.as_vector()) * w;
    }
    let s = b.trace();
    let lower = b + b.transpose() - Matrix3::identity() * s;
    let k = Matrix4::from_fn(|i, j| match (i, j) {
        (0, 0) => s,
        (0, j) => z[j - 1],
        (i, 0) => z[i - 1],
        (i, j) => lower[(i - 1, j - 1)],
    });
    (k, total)
}

/// The four eigenvalues of `K` over the weight sum (the roots of QUEST's characteristic
/// polynomial), from nalgebra's symmetric eigensolver.
pub(super) fn normalised_k_eigenvalues(obs: &[Observation]) -> Vector4<f64> {
    let (k, total) = davenport_k(obs);
    k.symmetric_eigenvalues() / total
}

/// Markley's SVD method: `B = U S V^T`, `A = U diag(1, 1, det U det V) V^T`.
pub(super) fn svd_attitude(obs: &[Observation]) -> Rotation<Icrs, Camera> {
    let (b, _) = profile(obs);
    let svd = b.svd(true, true);
    let (u, v_t) = (svd.u.unwrap(), svd.v_t.unwrap());
    let d = u.determinant() * v_t.determinant();
    let a = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    Rotation::from_quaternion_unchecked(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(a),
    ))
}
