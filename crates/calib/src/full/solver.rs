//! The 7x7 decompositions: the truncated Gauss-Newton step from the eigendecomposition of the
//! normal matrix, the SVD of the stacked Jacobian's triangular factor, and the rank.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
use faer::{Mat, Par};
use nalgebra::SMatrix;

use super::{ESTIMATOR, P, Vec7};
use crate::CalibError;

/// Workspace for the 7x7 decompositions, reused across iterations.
pub(super) struct Solver {
    s: faer::diag::Diag<f64>,
    v: Mat<f64>,
    buffer: MemBuffer,
    h: Mat<f64>,
    eig_buffer: MemBuffer,
}

impl Solver {
    pub(super) fn new() -> Self {
        let req = svd_scratch::<f64>(
            P,
            P,
            ComputeSvdVectors::No,
            ComputeSvdVectors::Thin,
            Par::Seq,
            Default::default(),
        );
        let eig_req = self_adjoint_evd_scratch::<f64>(
            P,
            ComputeEigenvectors::Yes,
            Par::Seq,
            Default::default(),
        );
        Self {
            s: faer::diag::Diag::zeros(P),
            v: Mat::zeros(P, P),
            buffer: MemBuffer::new(req),
            h: Mat::zeros(P, P),
            eig_buffer: MemBuffer::new(eig_req),
        }
    }
    /// The truncated Gauss-Newton step `-H^+ g` from the eigendecomposition of the 7x7
    /// normal matrix `H = A^T A`, dropping eigenvalues below `tolerance^2` of the largest
    /// (the same directions as singular values of `A` below `tolerance`).
    pub(super) fn step(
        &mut self,
        h: &SMatrix<f64, 7, 7>,
        g: &Vec7,
        tolerance: f64,
    ) -> Result<Vec7, CalibError> {
        for i in 0..P {
            for j in 0..P {
                self.h[(i, j)] = h[(i, j)];
            }
        }
        let stack = MemStack::new(&mut self.eig_buffer);
        self_adjoint_evd(
            self.h.as_ref(),
            self.s.as_mut(),
            Some(self.v.as_mut()),
            Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|_| CalibError::Decomposition {
            estimator: ESTIMATOR,
        })?;
        let eig = self.s.column_vector();
        // Ascending order: the largest is last.
        let top = eig[P - 1];
        let mut step = Vec7::zeros();
        if top.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Ok(step);
        }
        for k in 0..P {
            let lambda = eig[k];
            if lambda > tolerance * tolerance * top {
                let vk = Vec7::from_fn(|i, _| self.v[(i, k)]);
                step -= vk * (vk.dot(g) / lambda);
            }
        }
        Ok(step)
    }

    /// Singular values (descending) and right singular vectors (columns) of `r`: those of
    /// the stacked Jacobian whose triangular factor it is.
    pub(super) fn decompose(
        &mut self,
        r: &Mat<f64>,
    ) -> Result<([f64; 7], SMatrix<f64, 7, 7>), CalibError> {
        let stack = MemStack::new(&mut self.buffer);
        svd(
            r.as_ref(),
            self.s.as_mut(),
            None,
            Some(self.v.as_mut()),
            Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|_| CalibError::Decomposition {
            estimator: ESTIMATOR,
        })?;
        let mut sv = [0.0; 7];
        let col = self.s.column_vector();
        for (k, x) in sv.iter_mut().enumerate() {
            *x = col[k];
        }
        let v = SMatrix::<f64, 7, 7>::from_fn(|i, j| self.v[(i, j)]);
        Ok((sv, v))
    }
}

pub(super) fn rank_of(sv: &[f64; 7], tolerance: f64) -> usize {
    let top = sv[0];
    if top.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0;
    }
    sv.iter().take_while(|&&s| s > tolerance * top).count()
}
