//! The triangular factor of the stacked Jacobian, by Householder QR one chunk at a time.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::qr::no_pivoting::factor::{
    qr_in_place, qr_in_place_scratch, recommended_block_size,
};
use faer::{Mat, Par};

use super::Jac;
use crate::store::CHUNK;

/// The triangular factor `R` (n x n) of the stacked, whitened and weighted Jacobian `A`
/// (3N x n), accumulated chunk by chunk: `[R; A_chunk] = Q R'` (Householder QR), so that
/// `A^T A = R^T R` and `A` has the singular values and right singular vectors of `R`, with
/// the stability of a decomposition of `A` itself (no squaring of its condition number) in
/// the memory of one chunk.
pub(super) struct StackedR {
    /// Parameters.
    n: usize,
    /// `R` in its first `n` rows, then room for a chunk of rows.
    work: Mat<f64>,
    q_coeff: Mat<f64>,
    buffer: MemBuffer,
    /// Rows of the chunk filled so far.
    rows: usize,
}

impl StackedR {
    pub(super) fn new(n: usize) -> Self {
        let rows = n + 3 * CHUNK;
        let block = recommended_block_size::<f64>(rows, n);
        Self {
            n,
            work: Mat::zeros(rows, n),
            q_coeff: Mat::zeros(block, n),
            buffer: MemBuffer::new(qr_in_place_scratch::<f64>(
                rows,
                n,
                block,
                Par::Seq,
                Default::default(),
            )),
            rows: 0,
        }
    }

    /// Appends the three rows of a frame's `sqrt(w) L^-1 dr/dp`.
    pub(super) fn push(&mut self, rows: &Jac) {
        let n = self.n;
        if n + self.rows + 3 > self.work.nrows() {
            self.reduce();
        }
        for row in 0..3 {
            for col in 0..n {
                self.work[(n + self.rows + row, col)] = rows[(row, col)];
            }
        }
        self.rows += 3;
    }

    /// Folds the pending rows into `R`.
    fn reduce(&mut self) {
        if self.rows == 0 {
            return;
        }
        let stack = MemStack::new(&mut self.buffer);
        qr_in_place(
            self.work.as_mut().get_mut(..self.n + self.rows, ..),
            self.q_coeff.as_mut(),
            Par::Seq,
            stack,
            Default::default(),
        );
        // The upper triangle of the first `n` rows is the new R.
        for i in 0..self.n {
            for j in 0..i {
                self.work[(i, j)] = 0.0;
            }
        }
        self.rows = 0;
    }

    /// The final `R`.
    pub(super) fn finish(mut self) -> Mat<f64> {
        self.reduce();
        self.work.as_ref().get(..self.n, ..).to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::full::solver::Solver;
    use crate::full::{CHAIN as P, Params};
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};

    /// The chunked QR's `R` has the singular values of the whole stacked matrix, computed
    /// independently by nalgebra's SVD of the matrix itself (more rows than two chunks, and
    /// columns of very different scales as the parameters' are).
    #[test]
    fn the_chunked_triangular_factor_has_the_singular_values_of_the_stacked_matrix() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let frames = 2 * CHUNK + 321;
        let scales = [1e6, 1e6, 3e5, 2e3, 1e6, 1e6, 3e5];
        let mut whole = DMatrix::<f64>::zeros(3 * frames, P);
        let mut stacked = StackedR::new(P);
        for i in 0..frames {
            let j = Jac::from_fn(P, |_, c| scales[c] * (rng.random::<f64>() - 0.5));
            whole.view_mut((3 * i, 0), (3, P)).copy_from(&j);
            stacked.push(&j);
        }
        let r = stacked.finish();
        let (sv, _) = Solver::new(P)
            .decompose(&r, &Params::from_element(P, 1.0))
            .unwrap();
        let mut oracle: Vec<f64> = whole.singular_values().iter().copied().collect();
        oracle.sort_by(|a, b| b.total_cmp(a));
        for (k, (a, b)) in sv.iter().zip(&oracle).enumerate() {
            // Relative 1e-12: both are backward stable; the spread of scales is 500.
            assert!((a - b).abs() <= 1e-12 * b, "singular value {k}: {a} vs {b}");
        }
    }
}
