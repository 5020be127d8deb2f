//! [`Solver`]: the identification of one frame, triangle by triangle: the gates, the
//! hypotheses, their verification against the other stars, and the accepted solution.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use boresight_frames::{Rotation, UnitVector};

use super::probability::binomial_tail;
use super::triangle::MeasuredTriangle;
use super::*;
use crate::StarIdError;
use crate::attitude::Observation;
use crate::database::{Database, TriangleScratch, separation};
use crate::solve::solve;

/// The most catalogue triangles one measured triangle's query may return before it is skipped:
/// a query this unselective (a tolerance widened by a huge centroid sigma or focal-length
/// uncertainty) cannot identify anything, and gating its candidates would cost seconds.
pub(crate) const MAX_CANDIDATES_PER_QUERY: usize = 4096;

/// The most catalogue triangles gated per frame, over all its queries: the frame's work
/// budget (about 6 correspondences and a few microseconds each).
pub(crate) const MAX_CANDIDATES_PER_FRAME: u32 = 32_768;

#[derive(Debug, Clone, Copy)]
struct Hypothesis {
    attitude: UnitQuaternion<f64>,
    covariance: Matrix3<f64>,
    measured: [usize; 3],
    catalog: [usize; 3],
    chi2: f64,
}

/// Identifies frames against one [`Database`], reusing its scratch space from frame to frame
/// (so that a frame allocates only its result). One solver per thread; the database is shared.
#[derive(Debug)]
pub struct Solver<'db> {
    db: &'db Database,
    params: SolverParams,
    tree: TriangleScratch,
    candidates: Vec<u32>,
    interpretations: Vec<Hypothesis>,
    used: Vec<bool>,
    matches: Vec<(usize, usize)>,
    previous: Vec<(usize, usize)>,
    observations: Vec<Observation>,
}

/// The six vertex correspondences: measured vertex `a` -> canonical rank `PERMS[p][a]`.
const PERMS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [0, 2, 1],
    [1, 0, 2],
    [1, 2, 0],
    [2, 0, 1],
    [2, 1, 0],
];

impl<'db> Solver<'db> {
    /// A solver for `db` with `params`.
    pub fn new(db: &'db Database, params: SolverParams) -> Result<Self, StarIdError> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(StarIdError::InvalidParameter {
                    name,
                    expected: "finite and positive",
                    value,
                })
            }
        };
        positive("triangle_gate_chi2", params.triangle_gate_chi2)?;
        positive("match_gate_chi2", params.match_gate_chi2)?;
        positive("false_match_probability", params.false_match_probability)?;
        positive("same_attitude_rad", params.same_attitude_rad)?;
        if !(params.scale_sigma.is_finite() && params.scale_sigma >= 0.0) {
            return Err(StarIdError::InvalidParameter {
                name: "scale_sigma",
                expected: "finite and non-negative",
                value: params.scale_sigma,
            });
        }
        if !(params.handedness_sigmas.is_finite() && params.handedness_sigmas >= 0.0) {
            return Err(StarIdError::InvalidParameter {
                name: "handedness_sigmas",
                expected: "finite and non-negative",
                value: params.handedness_sigmas,
            });
        }
        if let Some(tol) = params.magnitude_tolerance {
            positive("magnitude_tolerance", tol)?;
        }
        if params.max_stars < 3 {
            return Err(StarIdError::InvalidParameter {
                name: "max_stars",
                expected: "at least 3",
                value: params.max_stars as f64,
            });
        }
        if params.max_triangle_stars < 3 {
            return Err(StarIdError::InvalidParameter {
                name: "max_triangle_stars",
                expected: "at least 3",
                value: params.max_triangle_stars as f64,
            });
        }
        Ok(Self {
            db,
            params,
            tree: TriangleScratch::default(),
            candidates: Vec::with_capacity(64),
            interpretations: Vec::with_capacity(16),
            used: Vec::with_capacity(64),
            matches: Vec::with_capacity(64),
            previous: Vec::with_capacity(64),
            observations: Vec::with_capacity(64),
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &SolverParams {
        &self.params
    }

    /// Identifies one frame: `stars` brightest first, `prior` restricting the attitude to a
    /// cone when given. Errors only on invalid input (a direction that is not a finite unit
    /// vector, a non-positive sigma, a non-finite magnitude, a negative prior radius); an
    /// unidentified frame is an [`Outcome`]. Stars past [`SolverParams::max_stars`] are
    /// ignored (and not checked).
    pub fn identify(
        &mut self,
        stars: &[MeasuredStar],
        prior: Option<&Prior>,
    ) -> Result<Identification, StarIdError> {
        let stars = stars.get(..self.params.max_stars).unwrap_or(stars);
        for (index, star) in stars.iter().enumerate() {
            let norm = star.direction.as_vector().norm();
            // NaN fails the comparison too.
            if norm.is_nan() || (norm - 1.0).abs() > 1e-9 {
                return Err(StarIdError::BadMeasurement {
                    index,
                    reason: "direction must be a finite unit vector",
                });
            }
            if !(star.sigma_rad.is_finite() && star.sigma_rad > 0.0) {
                return Err(StarIdError::BadMeasurement {
                    index,
                    reason: "sigma_rad must be finite and positive",
                });
            }
            if star.magnitude.is_some_and(|m| !m.is_finite()) {
                return Err(StarIdError::BadMeasurement {
                    index,
                    reason: "magnitude must be finite",
                });
            }
        }
        if let Some(p) = prior
            && !(p.radius_rad.is_finite() && p.radius_rad >= 0.0)
        {
            return Err(StarIdError::InvalidParameter {
                name: "prior.radius_rad",
                expected: "finite and non-negative",
                value: p.radius_rad,
            });
        }
        let mut diagnostics = Diagnostics::default();
        if stars.len() < 3 {
            return Ok(Identification {
                outcome: Outcome::TooFewStars { stars: stars.len() },
                diagnostics,
            });
        }
        self.interpretations.clear();
        let nt = stars.len().min(self.params.max_triangle_stars);
        let mut hypotheses_tried = 0usize;
        'search: for k in 2..nt {
            for j in 1..k {
                for i in 0..j {
                    let verts = [i, j, k];
                    diagnostics.triangles += 1;
                    let Some(tri) = MeasuredTriangle::new(stars, verts, &self.params) else {
                        continue;
                    };
                    if tri.sorted[2] >= self.db.params().max_triangle_side_rad + tri.half_width {
                        continue;
                    }
                    self.candidates.clear();
                    let candidates = &mut self.candidates;
                    let mut overflow = false;
                    self.db.visit_triangles_near(
                        tri.sorted,
                        tri.half_width,
                        &mut self.tree,
                        |id| {
                            if candidates.len() < MAX_CANDIDATES_PER_QUERY {
                                candidates.push(id);
                            } else {
                                overflow = true;
                            }
                        },
                    );
                    if overflow {
                        continue;
                    }
                    diagnostics.tree_candidates += self.candidates.len() as u32;
                    if diagnostics.tree_candidates > MAX_CANDIDATES_PER_FRAME {
                        break 'search;
                    }
                    for c in 0..self.candidates.len() {
                        let id = self.candidates[c];
                        let cat = self.db.triangle_vertices(id);
                        for perm in &PERMS {
                            let Some(chi2) = self.gate(stars, &tri, cat, perm, prior) else {
                                continue;
                            };
                            let catalog = [cat[perm[0]], cat[perm[1]], cat[perm[2]]];
                            let Some(h) = self.hypothesis(stars, verts, catalog, chi2) else {
                                continue;
                            };
                            if let Some(p) = prior {
                                let q_prior = p.attitude.quaternion();
                                if h.attitude.angle_to(q_prior) > p.radius_rad {
                                    continue;
                                }
                            }
                            diagnostics.hypotheses += 1;
                            hypotheses_tried += 1;
                            if stars.len() > 3 {
                                diagnostics.verifications += 1;
                                if let Some(solution) = self.verify(stars, &h, hypotheses_tried) {
                                    diagnostics.interpretations = 1;
                                    return Ok(Identification {
                                        outcome: Outcome::Solved(solution),
                                        diagnostics,
                                    });
                                }
                            }
                            self.remember(h);
                            if hypotheses_tried >= self.params.max_hypotheses {
                                break 'search;
                            }
                        }
                    }
                }
            }
        }
        diagnostics.interpretations = self.interpretations.len() as u32;
        let outcome = match self.interpretations.len() {
            0 => Outcome::NoMatch,
            1 if stars.len() == 3 || self.params.accept_unverified_unique => {
                let h = self.interpretations[0];
                self.matches.clear();
                for m in 0..3 {
                    self.matches.push((h.measured[m], h.catalog[m]));
                }
                match self.finish(stars, Basis::UniqueTriangle, None) {
                    Some(solution) => Outcome::Solved(solution),
                    None => Outcome::NoMatch,
                }
            }
            1 => Outcome::NoMatch,
            _ => Outcome::Ambiguous {
                candidates: self
                    .interpretations
                    .iter()
                    .take(MAX_REPORTED_CANDIDATES)
                    .map(|h| Candidate {
                        attitude: Rotation::from_quaternion_unchecked(h.attitude),
                        matched: std::array::from_fn(|m| Match {
                            measured: h.measured[m],
                            catalog: h.catalog[m],
                            hip: self.db.stored(h.catalog[m]).hip,
                        }),
                        chi2: h.chi2,
                    })
                    .collect(),
            },
        };
        Ok(Identification {
            outcome,
            diagnostics,
        })
    }

    /// The chi-square of the correspondence `perm` (measured vertex `a` -> canonical vertex
    /// `perm[a]` of catalogue triangle `cat`) if it passes every gate.
    fn gate(
        &self,
        stars: &[MeasuredStar],
        tri: &MeasuredTriangle,
        cat: [usize; 3],
        perm: &[usize; 3],
        prior: Option<&Prior>,
    ) -> Option<f64> {
        let d = |a: usize| self.db.stored_direction(cat[perm[a]]);
        // Side opposite measured vertex a joins the other two.
        let cat_sides = [
            separation(d(1), d(2)),
            separation(d(0), d(2)),
            separation(d(0), d(1)),
        ];
        let r = Vector3::new(
            tri.sides[0] - cat_sides[0],
            tri.sides[1] - cat_sides[1],
            tri.sides[2] - cat_sides[2],
        );
        let chi2 = r.dot(&(tri.information * r));
        // NaN fails the gate too.
        if chi2.is_nan() || chi2 > self.params.triangle_gate_chi2 {
            return None;
        }
        if tri.triple.abs() > self.params.handedness_sigmas * tri.triple_sigma {
            let cat_triple = d(0).dot(&d(1).cross(d(2)));
            if cat_triple.signum() != tri.triple.signum() {
                return None;
            }
        }
        if let Some(tol) = self.params.magnitude_tolerance {
            let m = |a: usize| stars[tri.verts[a]].magnitude;
            if let (Some(m0), Some(m1), Some(m2)) = (m(0), m(1), m(2)) {
                let v = |a: usize| self.db.stored(cat[perm[a]]).v_mag;
                let measured = [m0, m1, m2];
                for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                    let diff = (measured[a] - measured[b]) - (v(a) - v(b));
                    if diff.abs() > tol {
                        return None;
                    }
                }
            }
        }
        if let Some(p) = prior {
            let to_icrs = p.attitude.quaternion().inverse();
            for a in 0..3 {
                let star = &stars[tri.verts[a]];
                let predicted = to_icrs * star.direction.as_vector();
                let limit = p.radius_rad + 5.0 * star.sigma_rad;
                if separation(&predicted, d(a)) > limit {
                    return None;
                }
            }
        }
        Some(chi2)
    }

    fn hypothesis(
        &mut self,
        stars: &[MeasuredStar],
        measured: [usize; 3],
        catalog: [usize; 3],
        chi2: f64,
    ) -> Option<Hypothesis> {
        let observations: [Observation; 3] = std::array::from_fn(|a| {
            Observation::new(
                UnitVector::from_unit_unchecked(*self.db.stored_direction(catalog[a])),
                stars[measured[a]].direction,
                stars[measured[a]].sigma_rad,
            )
        });
        let (attitude, covariance) = solve(&observations)?;
        Some(Hypothesis {
            attitude,
            covariance,
            measured,
            catalog,
            chi2,
        })
    }

    fn remember(&mut self, h: Hypothesis) {
        let same = self
            .interpretations
            .iter()
            .any(|o| o.attitude.angle_to(&h.attitude) < self.params.same_attitude_rad);
        if !same {
            self.interpretations.push(h);
        }
    }

    /// Matches the catalogue stars that `h` puts in the field to the unmatched centroids.
    /// Fills `self.matches` (triangle first) and returns (predicted, extra matches, mean
    /// squared gate radius).
    fn predict_and_match(
        &mut self,
        stars: &[MeasuredStar],
        attitude: &UnitQuaternion<f64>,
        covariance: &Matrix3<f64>,
        anchor: usize,
    ) -> (usize, usize, f64) {
        let field = *self.db.field();
        let margin = 3.0 * stars.iter().map(|s| s.sigma_rad).fold(0.0, f64::max);
        let (tx, ty) = (field.tan_half_x() + margin, field.tan_half_y() + margin);
        self.used.clear();
        self.used.resize(stars.len(), false);
        for &(m, _) in &self.matches {
            self.used[m] = true;
        }
        let rot = attitude.to_rotation_matrix();
        let trace = covariance.trace();
        let mut predicted = 0usize;
        let mut extra = 0usize;
        let mut r2_sum = 0.0;
        let neighbours = self.db.neighbours(anchor);
        for c in std::iter::once(anchor).chain(neighbours.iter().map(|&c| c as usize)) {
            if self.matches.iter().any(|&(_, mc)| mc == c) {
                continue;
            }
            let v = rot * self.db.stored_direction(c);
            if !(v.z > 0.0 && v.x.abs() <= tx * v.z && v.y.abs() <= ty * v.z) {
                continue;
            }
            predicted += 1;
            // One-axis variance of the prediction: the attitude covariance, and the focal
            // scale error, which moves a star in proportion to its distance from the axis.
            let off_axis = v.x.hypot(v.y) / v.z;
            let pred_var = 0.5 * (trace - v.dot(&(covariance * v))).max(0.0)
                + (self.params.scale_sigma * off_axis).powi(2);
            let mut best: Option<(usize, f64)> = None;
            for (s, star) in stars.iter().enumerate() {
                if self.used[s] {
                    continue;
                }
                let var = star.sigma_rad * star.sigma_rad + pred_var;
                let d2 = (star.direction.as_vector() - v).norm_squared();
                let z = d2 / var;
                if z <= self.params.match_gate_chi2 && best.is_none_or(|(_, bz)| z < bz) {
                    best = Some((s, z));
                }
            }
            let mean_var = stars.iter().map(|s| s.sigma_rad * s.sigma_rad).sum::<f64>()
                / stars.len() as f64
                + pred_var;
            r2_sum += self.params.match_gate_chi2 * mean_var;
            if let Some((s, _)) = best {
                self.used[s] = true;
                self.matches.push((s, c));
                extra += 1;
            }
        }
        let mean_r2 = if predicted > 0 {
            r2_sum / predicted as f64
        } else {
            0.0
        };
        (predicted, extra, mean_r2)
    }

    fn verify(
        &mut self,
        stars: &[MeasuredStar],
        h: &Hypothesis,
        hypotheses_tried: usize,
    ) -> Option<Solution> {
        self.matches.clear();
        for m in 0..3 {
            self.matches.push((h.measured[m], h.catalog[m]));
        }
        let (predicted, extra, mean_r2) =
            self.predict_and_match(stars, &h.attitude, &h.covariance, h.catalog[0]);
        if extra == 0 {
            return None;
        }
        let free = stars.len() - 3;
        let p = (free as f64 * std::f64::consts::PI * mean_r2 / self.db.field().solid_angle_sr())
            .min(1.0);
        let p_false = (hypotheses_tried as f64 * binomial_tail(predicted, extra, p)).min(1.0);
        if p_false > self.params.false_match_probability {
            return None;
        }
        // Refine from every match, then match the whole field again with the refined
        // attitude (a small triangle's attitude can be too loose to reach the far stars);
        // keep the larger match set.
        for _ in 0..2 {
            let (q, cov) = self.solve_matches(stars)?;
            std::mem::swap(&mut self.matches, &mut self.previous);
            self.matches.clear();
            let _ = self.predict_and_match(stars, &q, &cov, h.catalog[0]);
            if self.matches.len() <= self.previous.len() {
                if self.matches.len() < self.previous.len() {
                    std::mem::swap(&mut self.matches, &mut self.previous);
                }
                break;
            }
        }
        self.finish(stars, Basis::Verified, Some(p_false))
    }

    fn solve_matches(
        &mut self,
        stars: &[MeasuredStar],
    ) -> Option<(UnitQuaternion<f64>, Matrix3<f64>)> {
        self.observations.clear();
        for &(m, c) in &self.matches {
            self.observations.push(Observation::new(
                UnitVector::from_unit_unchecked(*self.db.stored_direction(c)),
                stars[m].direction,
                stars[m].sigma_rad,
            ));
        }
        solve(&self.observations)
    }

    fn finish(
        &mut self,
        stars: &[MeasuredStar],
        basis: Basis,
        false_match_probability: Option<f64>,
    ) -> Option<Solution> {
        let (q, covariance) = self.solve_matches(stars)?;
        let mut sum = 0.0;
        for &(m, c) in &self.matches {
            let predicted = q * self.db.stored_direction(c);
            sum += separation(&predicted, stars[m].direction.as_vector()).powi(2);
        }
        let residual_rms_rad = (sum / self.matches.len() as f64).sqrt();
        Some(Solution {
            attitude: Rotation::from_quaternion_unchecked(q),
            covariance,
            matched: self
                .matches
                .iter()
                .map(|&(m, c)| Match {
                    measured: m,
                    catalog: c,
                    hip: self.db.stored(c).hip,
                })
                .collect(),
            basis,
            false_match_probability,
            residual_rms_rad,
        })
    }
}
