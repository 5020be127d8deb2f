//! A measured triangle of three stars of a frame: its sides, their inverse covariance from the
//! centroid noise, the box queried in the triangle tree, and its handedness.

use nalgebra::{Matrix3, Vector3};

use super::{MeasuredStar, SolverParams};
use crate::database::separation;

/// A measured triangle: sides, their inverse covariance, the query box, and handedness.
pub(super) struct MeasuredTriangle {
    pub(super) verts: [usize; 3],
    /// Side opposite measured vertex a.
    pub(super) sides: [f64; 3],
    pub(super) sorted: [f64; 3],
    pub(super) information: Matrix3<f64>,
    pub(super) half_width: f64,
    pub(super) triple: f64,
    pub(super) triple_sigma: f64,
}

impl MeasuredTriangle {
    pub(super) fn new(
        stars: &[MeasuredStar],
        verts: [usize; 3],
        params: &SolverParams,
    ) -> Option<Self> {
        let u = verts.map(|v| *stars[v].direction.as_vector());
        let s2 = verts.map(|v| stars[v].sigma_rad * stars[v].sigma_rad);
        let sides = [
            separation(&u[1], &u[2]),
            separation(&u[0], &u[2]),
            separation(&u[0], &u[1]),
        ];
        // Cosine of the angle at vertex c between the directions to the other two.
        let cos_at = |c: usize, a: usize, b: usize| {
            let ta = u[a] - u[c] * u[c].dot(&u[a]);
            let tb = u[b] - u[c] * u[c].dot(&u[b]);
            let n = ta.norm() * tb.norm();
            if n > 0.0 { ta.dot(&tb) / n } else { 1.0 }
        };
        // Side a (opposite vertex a) joins the other two vertices: its variance is the sum of
        // theirs; sides a and b share vertex c, and covary by sigma_c^2 cos(angle at c).
        let mut cov = Matrix3::new(
            s2[1] + s2[2],
            s2[2] * cos_at(2, 0, 1),
            s2[1] * cos_at(1, 0, 2),
            0.0,
            s2[0] + s2[2],
            s2[0] * cos_at(0, 1, 2),
            0.0,
            0.0,
            s2[0] + s2[1],
        );
        cov[(1, 0)] = cov[(0, 1)];
        cov[(2, 0)] = cov[(0, 2)];
        cov[(2, 1)] = cov[(1, 2)];
        let s = Vector3::from(sides);
        cov += s * s.transpose() * (params.scale_sigma * params.scale_sigma);
        let information = cov.try_inverse()?;
        let half_width = (params.triangle_gate_chi2 * cov.diagonal().max()).sqrt();
        let mut sorted = sides;
        sorted.sort_by(f64::total_cmp);
        let triple = u[0].dot(&u[1].cross(&u[2]));
        let triple_sigma =
            (s2[0] * sides[0].powi(2) + s2[1] * sides[1].powi(2) + s2[2] * sides[2].powi(2)).sqrt();
        Some(Self {
            verts,
            sides,
            sorted,
            information,
            half_width,
            triple,
            triple_sigma,
        })
    }
}
