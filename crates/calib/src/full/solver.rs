//! The decompositions of the small parameter-sized problems: the truncated Gauss-Newton step
//! from the eigendecomposition of the normal matrix, the SVD of the stacked Jacobian's
//! triangular factor, and the rank.
//!
//! The optional terms are in other units than the chain's radians (seconds, ratios), so their
//! columns are first scaled to the chain columns' mean norm ([`column_scales`]): the rank
//! tolerance then means the same whatever the units, and the seven-parameter model is
//! unchanged (its scales are all 1).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
use faer::{Mat, Par};

use super::{CHAIN, ESTIMATOR, Params, Square};
use crate::CalibError;

/// Workspace for the decompositions, reused across iterations.
pub(super) struct Solver {
    n: usize,
    s: faer::diag::Diag<f64>,
    v: Mat<f64>,
    buffer: MemBuffer,
    h: Mat<f64>,
    eig_buffer: MemBuffer,
}

/// Per parameter, the factor its column is multiplied by before a decomposition: 1 for the
/// chain parameters, and for a term the ratio of the chain columns' RMS norm to its own (1
/// for a column of zeros), from the diagonal of the normal matrix `h`.
pub(super) fn column_scales(h: &Square) -> Params {
    let n = h.nrows();
    let chain = (0..CHAIN.min(n)).map(|i| h[(i, i)]).sum::<f64>() / CHAIN.min(n).max(1) as f64;
    Params::from_fn(n, |i, _| {
        let d = h[(i, i)];
        if i < CHAIN || d.is_nan() || d <= 0.0 || chain.is_nan() || chain <= 0.0 {
            1.0
        } else {
            (chain / d).sqrt()
        }
    })
}

impl Solver {
    pub(super) fn new(n: usize) -> Self {
        let req = svd_scratch::<f64>(
            n,
            n,
            ComputeSvdVectors::No,
            ComputeSvdVectors::Thin,
            Par::Seq,
            Default::default(),
        );
        let eig_req = self_adjoint_evd_scratch::<f64>(
            n,
            ComputeEigenvectors::Yes,
            Par::Seq,
            Default::default(),
        );
        Self {
            n,
            s: faer::diag::Diag::zeros(n),
            v: Mat::zeros(n, n),
            buffer: MemBuffer::new(req),
            h: Mat::zeros(n, n),
            eig_buffer: MemBuffer::new(eig_req),
        }
    }

    /// The truncated Gauss-Newton step `-H^+ g` from the eigendecomposition of the normal
    /// matrix `H = A^T A` (columns scaled by [`column_scales`]), dropping eigenvalues below
    /// `tolerance^2` of the largest (the same directions as singular values of `A` below
    /// `tolerance`).
    pub(super) fn step(
        &mut self,
        h: &Square,
        g: &Params,
        tolerance: f64,
    ) -> Result<Params, CalibError> {
        let n = self.n;
        let d = column_scales(h);
        for i in 0..n {
            for j in 0..n {
                self.h[(i, j)] = h[(i, j)] * d[i] * d[j];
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
        let top = eig[n - 1];
        let mut step = Params::zeros(n);
        if top.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Ok(step);
        }
        let gd = g.component_mul(&d);
        for k in 0..n {
            let lambda = eig[k];
            if lambda > tolerance * tolerance * top {
                let vk = Params::from_fn(n, |i, _| self.v[(i, k)]);
                step -= &vk * (vk.dot(&gd) / lambda);
            }
        }
        Ok(step.component_mul(&d))
    }

    /// Singular values (descending) and right singular vectors (columns) of `r` with its
    /// columns multiplied by `d`: those of the stacked, scaled Jacobian whose triangular
    /// factor `r` is.
    pub(super) fn decompose(
        &mut self,
        r: &Mat<f64>,
        d: &Params,
    ) -> Result<(Vec<f64>, Square), CalibError> {
        let n = self.n;
        let scaled = Mat::from_fn(r.nrows(), n, |i, j| r[(i, j)] * d[j]);
        let stack = MemStack::new(&mut self.buffer);
        svd(
            scaled.as_ref(),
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
        let col = self.s.column_vector();
        let sv = (0..n).map(|k| col[k]).collect();
        let v = Square::from_fn(n, n, |i, j| self.v[(i, j)]);
        Ok((sv, v))
    }
}

pub(super) fn rank_of(sv: &[f64], tolerance: f64) -> usize {
    let Some(&top) = sv.first() else {
        return 0;
    };
    if top.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0;
    }
    sv.iter().take_while(|&&s| s > tolerance * top).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_terms_column_scale_is_the_chain_columns_rms_over_its_own() {
        // Oracle: sqrt(mean chain diagonal / the term's diagonal) written out; 1 for the chain,
        // for a term whose diagonal is zero, negative or NaN, and for every term when the
        // chain's mean is not positive or NaN.
        let diag = |d: &[f64]| Square::from_diagonal(&Params::from_column_slice(d));
        let chain = [1.0, 7.0, 4.0, 4.0, 2.0, 6.0, 4.0]; // mean 4
        let terms = [1.0, 16.0, 0.0, -1.0, f64::NAN, 4.0];
        let h = diag(&[&chain[..], &terms[..]].concat());
        let got = column_scales(&h);
        let want = [
            1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 0.5, 1.0, 1.0, 1.0, 1.0,
        ];
        assert_eq!(got.as_slice(), &want);
        for bad in [0.0, -4.0, f64::NAN] {
            let h = diag(&[&[bad; 7][..], &terms[..]].concat());
            assert!(
                column_scales(&h).iter().all(|&s| s == 1.0),
                "chain mean {bad}"
            );
        }
        // Fewer parameters than the chain's seven: all 1.
        assert_eq!(column_scales(&diag(&[3.0, 5.0])).as_slice(), &[1.0, 1.0]);
    }

    #[test]
    fn the_rank_counts_the_singular_values_above_the_tolerance_of_the_largest() {
        assert_eq!(rank_of(&[], 1e-9), 0);
        assert_eq!(rank_of(&[0.0, 0.0], 1e-9), 0);
        assert_eq!(rank_of(&[f64::NAN, 1.0], 1e-9), 0);
        // Strictly above tolerance x largest: 1e-8 is not above 1e-9 x 10.
        assert_eq!(rank_of(&[10.0, 1.0, 1e-8, 1e-9, 0.0], 1e-9), 2);
        assert_eq!(rank_of(&[10.0, 1.0, 1e-8, 1e-9, 0.0], 1e-10), 3);
        assert_eq!(rank_of(&[10.0, 1.0, 1e-8, 1e-9, 0.0], 0.0), 4);
    }

    #[test]
    fn the_step_is_the_pseudo_inverse_newton_step_over_eigenvalues_above_tolerance_squared() {
        // Oracle: for a diagonal normal matrix the step is -g_i / h_i along each direction
        // whose eigenvalue is above tolerance^2 x the largest, 0 along the others. With a
        // tolerance of 1e-6 the cut is 4e-12 of the largest's 4: 1e-10 is kept (a weak but
        // determined direction), 1e-13 dropped; a rotated copy gives the rotated step.
        let mut solver = Solver::new(3);
        let h = Square::from_diagonal(&Params::from_column_slice(&[4.0, 1e-10, 1e-13]));
        let g = Params::from_column_slice(&[2.0, 3.0, 5.0]);
        let step = solver.step(&h, &g, 1e-6).unwrap();
        let want = [-0.5, -3e10, 0.0];
        for k in 0..3 {
            assert!(
                (step[k] - want[k]).abs() <= 1e-9 * want[k].abs().max(1.0),
                "{step:?}"
            );
        }
        let (c, s) = (0.6, 0.8);
        let r = Square::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
        let h = &r
            * Square::from_diagonal(&Params::from_column_slice(&[4.0, 1.0, 1e-13]))
            * r.transpose();
        let step = solver.step(&h, &(&r * &g), 1e-6).unwrap();
        let want = &r * Params::from_column_slice(&[-0.5, -3.0, 0.0]);
        assert!((&step - &want).amax() < 1e-12, "{step:?} against {want:?}");
        // A normal matrix without a positive eigenvalue gives no step.
        let zero = solver.step(&Square::zeros(3, 3), &g, 1e-6).unwrap();
        assert_eq!(zero.amax(), 0.0);
    }
}
