//! Lost-in-space and prior-cone identification of one frame.
//!
//! For each triangle of measured stars (brightest first: `(0,1,2), (0,1,3), (0,2,3), (1,2,3),
//! (0,1,4), ...`):
//!
//! 1. its three sides and their covariance from the centroid noise (plus a focal-scale term);
//! 2. a box query in the triangle tree (the chi-square ellipsoid's bounding box);
//! 3. for every candidate and every vertex correspondence, a chi-square gate on the three
//!    sides, the handedness (sign of the triple product), magnitude consistency, and the prior
//!    cone when one is given;
//! 4. the hypothesis's attitude from its three pairs;
//! 5. with more than three stars, verification: the catalogue stars the hypothesis puts in the
//!    field are matched to the other centroids, and the hypothesis is accepted when the
//!    probability that a wrong attitude matches as many (binomial tail, times the number of
//!    hypotheses tried) is below [`SolverParams::false_match_probability`].
//!
//! With exactly three stars nothing is left to verify with: the frame is solved only when one
//! interpretation survives the gates, and is [`Outcome::Ambiguous`] otherwise.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use boresight_frames::{Camera, Icrs, Rotation, UnitVector};

use crate::StarIdError;
use crate::attitude::Observation;
use crate::database::{Database, TriangleScratch, separation};
use crate::solve::solve;

/// One measured star of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredStar {
    /// Direction in the camera frame.
    pub direction: UnitVector<Camera>,
    /// One-axis standard deviation of the direction, radians (centroid sigma / focal length).
    pub sigma_rad: f64,
    /// Instrumental magnitude (any zero point: only differences are used), if measured.
    pub magnitude: Option<f64>,
}

/// A prior attitude and the radius of the cone it is trusted to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prior {
    /// Predicted ICRS -> camera attitude.
    pub attitude: Rotation<Icrs, Camera>,
    /// The true attitude is within this rotation angle of the prediction, radians.
    pub radius_rad: f64,
}

/// Tuning of the identification. The defaults are the values measured in `docs/starid.md`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverParams {
    /// Triangles are formed from this many brightest stars at most.
    pub max_triangle_stars: usize,
    /// Chi-square gate on the three sides of a triangle (3 degrees of freedom). Default 21.1:
    /// the true triangle fails it with probability 1e-4.
    pub triangle_gate_chi2: f64,
    /// Chi-square gate for matching a predicted star to a centroid (2 degrees of freedom).
    /// Default 18.4: probability 1e-4 of missing a true match.
    pub match_gate_chi2: f64,
    /// Relative uncertainty of the measured angular scale (focal length), one sigma. It adds a
    /// fully correlated term to the side covariance. Default 2e-5.
    pub scale_sigma: f64,
    /// Largest accepted difference between measured and catalogue pairwise magnitude
    /// differences; `None` disables the magnitude check. Default 1.0 mag.
    pub magnitude_tolerance: Option<f64>,
    /// Largest accepted probability that a wrong hypothesis verifies as well as the accepted
    /// one. Default 1e-3.
    pub false_match_probability: f64,
    /// Handedness is checked only when the triple product exceeds this many of its sigmas.
    pub handedness_sigmas: f64,
    /// Two hypotheses closer than this (rotation angle, rad) are one interpretation.
    pub same_attitude_rad: f64,
    /// Upper bound on the gated hypotheses examined in one frame (bounds the time per frame).
    pub max_hypotheses: usize,
    /// Only the first (brightest) this many stars of a frame are used, for triangles and for
    /// verification; the rest are ignored. Verification is linear in it, so with
    /// `max_hypotheses` it bounds the time per frame. Default 200.
    pub max_stars: usize,
    /// With more than three stars and no verified hypothesis, accept a single surviving
    /// triangle interpretation (the extra centroids are then unexplained). Default false.
    pub accept_unverified_unique: bool,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            max_triangle_stars: 8,
            triangle_gate_chi2: 21.1,
            match_gate_chi2: 18.4,
            scale_sigma: 2e-5,
            magnitude_tolerance: Some(1.0),
            false_match_probability: 1e-3,
            handedness_sigmas: 5.0,
            same_attitude_rad: 1e-3,
            max_hypotheses: 200,
            max_stars: 200,
            accept_unverified_unique: false,
        }
    }
}

/// A measured star matched to a catalogue star.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Match {
    /// Index of the measured star in the frame's list.
    pub measured: usize,
    /// Database index of the catalogue star.
    pub catalog: usize,
    /// Its HIP number.
    pub hip: u32,
}

/// Why a solution was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Basis {
    /// Verified by stars beyond the triangle.
    Verified,
    /// The only interpretation of the frame that survived the gates (three-star rule).
    UniqueTriangle,
}

/// An identified frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// ICRS -> camera attitude, solved from every matched star.
    pub attitude: Rotation<Icrs, Camera>,
    /// Covariance of the attitude error as a small rotation vector in the camera frame, rad^2.
    pub covariance: Matrix3<f64>,
    /// The matched stars.
    pub matched: Vec<Match>,
    /// Why it was accepted.
    pub basis: Basis,
    /// For [`Basis::Verified`], the probability that a wrong hypothesis verified as well.
    pub false_match_probability: Option<f64>,
    /// RMS angle between the matched measured and catalogue directions, radians.
    pub residual_rms_rad: f64,
}

/// One interpretation of an ambiguous frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The attitude this interpretation implies.
    pub attitude: Rotation<Icrs, Camera>,
    /// Its triangle's three matches.
    pub matched: [Match; 3],
    /// Chi-square of the triangle's sides.
    pub chi2: f64,
}

/// What the identification concluded.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Identified.
    Solved(Solution),
    /// Fewer than three stars.
    TooFewStars {
        /// Stars in the frame.
        stars: usize,
    },
    /// No interpretation survived the gates (or none verified).
    NoMatch,
    /// More than one interpretation survived; none was chosen.
    Ambiguous {
        /// The surviving interpretations (at most [`MAX_REPORTED_CANDIDATES`]).
        candidates: Vec<Candidate>,
    },
}

/// The most interpretations an [`Outcome::Ambiguous`] lists.
pub const MAX_REPORTED_CANDIDATES: usize = 8;

/// Counters of the work done on one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Diagnostics {
    /// Measured triangles looked up.
    pub triangles: u32,
    /// Catalogue triangles returned by the range queries.
    pub tree_candidates: u32,
    /// Vertex correspondences that passed every gate.
    pub hypotheses: u32,
    /// Hypotheses verified against the other stars.
    pub verifications: u32,
    /// Distinct interpretations among the gated hypotheses.
    pub interpretations: u32,
}

/// The result of identifying one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// The conclusion.
    pub outcome: Outcome,
    /// The work done.
    pub diagnostics: Diagnostics,
}

impl Identification {
    /// The solution, when solved.
    pub fn solution(&self) -> Option<&Solution> {
        match &self.outcome {
            Outcome::Solved(solution) => Some(solution),
            _ => None,
        }
    }
}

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
                    self.db.visit_triangles_near(
                        tri.sorted,
                        tri.half_width,
                        &mut self.tree,
                        |id| candidates.push(id),
                    );
                    diagnostics.tree_candidates += self.candidates.len() as u32;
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

/// A measured triangle: sides, their inverse covariance, the query box, and handedness.
struct MeasuredTriangle {
    verts: [usize; 3],
    /// Side opposite measured vertex a.
    sides: [f64; 3],
    sorted: [f64; 3],
    information: Matrix3<f64>,
    half_width: f64,
    triple: f64,
    triple_sigma: f64,
}

impl MeasuredTriangle {
    fn new(stars: &[MeasuredStar], verts: [usize; 3], params: &SolverParams) -> Option<Self> {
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

/// `P(X >= k)` for `X ~ Binomial(n, p)`.
pub(crate) fn binomial_tail(n: usize, k: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    // Sum the terms from k upward, each from the previous by the ratio of binomial terms.
    let q = 1.0 - p;
    let mut log_term = ln_choose(n, k) + k as f64 * p.ln() + (n - k) as f64 * q.ln();
    let mut sum = 0.0;
    for i in k..=n {
        sum += log_term.exp();
        if i < n {
            log_term += ((n - i) as f64 / (i + 1) as f64).ln() + p.ln() - q.ln();
        }
    }
    sum.min(1.0)
}

fn ln_choose(n: usize, k: usize) -> f64 {
    (0..k).map(|i| ((n - i) as f64 / (i + 1) as f64).ln()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DatabaseParams, FieldOfView, ReferenceStar};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    const SIGMA: f64 = 5e-6; // 1 arcsec: about 0.1 px of a 5 degree, 1024 px camera

    fn field() -> FieldOfView {
        FieldOfView::pinhole(1024.0, 1024.0, 8.0).unwrap()
    }

    /// A synthetic sky: `n` uniformly random stars, magnitudes uniform in [1, 6.5].
    fn sky(n: usize, seed: u64) -> Vec<ReferenceStar> {
        crate::database::tests::random_sky(n, seed)
    }

    fn database(stars: &[ReferenceStar]) -> Database {
        Database::build(stars, DatabaseParams::new(field(), 6.5)).unwrap()
    }

    fn random_attitude(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
        *Rotation::<Icrs, Camera>::uniform(rng).quaternion()
    }

    /// The stars `truth` puts in the field, brightest first, with noise: (measured, hip).
    fn observe(
        stars: &[ReferenceStar],
        truth: &UnitQuaternion<f64>,
        rng: &mut ChaCha8Rng,
        mirror: bool,
    ) -> (Vec<MeasuredStar>, Vec<u32>) {
        let mut seen: Vec<(f64, MeasuredStar, u32)> = Vec::new();
        for s in stars {
            let mut v = truth * s.direction.as_vector();
            if !field().contains(&v) {
                continue;
            }
            if mirror {
                v.x = -v.x;
            }
            let nx: f64 = StandardNormal.sample(rng);
            let ny: f64 = StandardNormal.sample(rng);
            let noisy =
                Vector3::new(v.x / v.z + SIGMA * nx, v.y / v.z + SIGMA * ny, 1.0).normalize();
            seen.push((
                s.v_mag,
                MeasuredStar {
                    direction: UnitVector::from_unit_unchecked(noisy),
                    sigma_rad: SIGMA,
                    magnitude: Some(s.v_mag),
                },
                s.hip,
            ));
        }
        seen.sort_by(|a, b| a.0.total_cmp(&b.0));
        (
            seen.iter().map(|s| s.1).collect(),
            seen.iter().map(|s| s.2).collect(),
        )
    }

    #[test]
    fn lost_in_space_frames_are_identified_with_the_right_stars() {
        let stars = sky(4000, 1);
        let db = database(&stars);
        let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut solved = 0;
        let mut tried = 0;
        for _ in 0..300 {
            let truth = random_attitude(&mut rng);
            let (measured, hips) = observe(&stars, &truth, &mut rng, false);
            if measured.len() < 4 {
                continue;
            }
            tried += 1;
            let id = solver.identify(&measured, None).unwrap();
            let Some(sol) = id.solution() else { continue };
            solved += 1;
            for m in &sol.matched {
                assert_eq!(hips[m.measured], m.hip, "wrong star matched");
            }
            // 1 arcsec stars over a field of several degrees: the attitude is good to a few
            // arcsec across and better than 0.05 deg in roll; 1e-3 rad bounds both.
            assert!(sol.attitude.quaternion().angle_to(&truth) < 1e-3);
            // The covariance is consistent with the error: within 6 sigma on the worst axis.
            let err = (sol.attitude.quaternion() * truth.inverse()).scaled_axis();
            let chi2 = err.dot(&(sol.covariance.try_inverse().unwrap() * err));
            assert!(
                chi2 < 36.0,
                "attitude error {chi2} sigma^2 off its covariance"
            );
        }
        assert!(
            tried > 100,
            "the synthetic sky must give enough frames ({tried})"
        );
        // Noise-free geometry apart from 1 arcsec noise: every frame with 4 or more stars
        // is identified (the chi-square gates miss a true triangle with probability 1e-4).
        assert!(solved * 100 >= tried * 99, "{solved} of {tried} identified");
    }

    #[test]
    fn a_mirrored_frame_is_never_solved() {
        let stars = sky(4000, 1);
        let db = database(&stars);
        let params = SolverParams {
            magnitude_tolerance: None,
            ..SolverParams::default()
        };
        let mut solver = Solver::new(&db, params).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut frames = 0;
        for _ in 0..200 {
            let truth = random_attitude(&mut rng);
            let (measured, _) = observe(&stars, &truth, &mut rng, true);
            if measured.len() < 3 {
                continue;
            }
            frames += 1;
            let id = solver.identify(&measured, None).unwrap();
            // A mirror image matches no real sky (the handedness check rejects the true
            // triangles): a solution would be a false one.
            assert!(
                id.solution().is_none(),
                "mirrored frame solved: {:?}",
                id.diagnostics
            );
        }
        assert!(frames > 100);
    }

    /// A sky with one triangle copied (rotated) elsewhere: its 3-star frame is ambiguous.
    fn twin_sky() -> (Vec<ReferenceStar>, UnitQuaternion<f64>, UnitQuaternion<f64>) {
        let base = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -1.1, 0.4));
        // Turning the sky (right factor) puts the copy 1.5 rad away.
        let twin = base * UnitQuaternion::from_scaled_axis(Vector3::new(1.5, 0.0, 0.0));
        let local = [[0.0, 0.0], [0.03, 0.01], [-0.01, 0.025]];
        let mut stars = Vec::new();
        for (k, q) in [base, twin].iter().enumerate() {
            for (i, p) in local.iter().enumerate() {
                let cam = Vector3::new(p[0], p[1], 1.0).normalize();
                stars.push(ReferenceStar {
                    hip: (10 * k + i + 1) as u32,
                    direction: UnitVector::from_unit_unchecked(q.inverse() * cam),
                    v_mag: if k == 0 {
                        3.0 + i as f64
                    } else {
                        [5.0, 3.0, 4.0][i]
                    },
                });
            }
        }
        (stars, base, twin)
    }

    #[test]
    fn three_star_frames_are_solved_only_when_unique() {
        let (stars, base, twin) = twin_sky();
        let db = database(&stars);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (mut measured, hips) = observe(&stars, &base, &mut rng, false);
        assert_eq!(measured.len(), 3);
        // Without magnitudes the two copies are indistinguishable: ambiguous, never a guess.
        for m in &mut measured {
            m.magnitude = None;
        }
        let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
        let id = solver.identify(&measured, None).unwrap();
        let Outcome::Ambiguous { candidates } = &id.outcome else {
            panic!("expected ambiguous, got {:?}", id.outcome);
        };
        assert_eq!(candidates.len(), 2);
        // The copy's pairwise magnitude differences are off by 3 mag: the check leaves one.
        let (with_mags, _) = observe(&stars, &base, &mut rng, false);
        let id = solver.identify(&with_mags, None).unwrap();
        let sol = id.solution().expect("unique with magnitudes");
        assert_eq!(sol.basis, Basis::UniqueTriangle);
        for m in &sol.matched {
            assert_eq!(hips[m.measured], m.hip);
        }
        // A prior cone around the true attitude (the copy is 1.5 rad away) also decides.
        let prior = Prior {
            attitude: Rotation::from_quaternion_unchecked(
                UnitQuaternion::from_scaled_axis(Vector3::new(0.02, 0.0, 0.0)) * base,
            ),
            radius_rad: 3f64.to_radians(),
        };
        let id = solver.identify(&measured, Some(&prior)).unwrap();
        let sol = id.solution().expect("unique within the prior cone");
        assert!(sol.attitude.quaternion().angle_to(&base) < 1e-3);
        let far = Prior {
            attitude: Rotation::from_quaternion_unchecked(twin),
            radius_rad: 1f64.to_radians(),
        };
        let id = solver.identify(&measured, Some(&far)).unwrap();
        let sol = id.solution().expect("the copy, inside its own cone");
        assert!(sol.attitude.quaternion().angle_to(&twin) < 1e-3);
    }

    #[test]
    fn too_few_stars_and_bad_input() {
        let stars = sky(500, 3);
        let db = database(&stars);
        let mut solver = Solver::new(&db, SolverParams::default()).unwrap();
        let star = MeasuredStar {
            direction: UnitVector::from_unit_unchecked(Vector3::z()),
            sigma_rad: SIGMA,
            magnitude: None,
        };
        let id = solver.identify(&[star, star], None).unwrap();
        assert_eq!(id.outcome, Outcome::TooFewStars { stars: 2 });
        let bad = MeasuredStar {
            sigma_rad: -1.0,
            ..star
        };
        assert!(matches!(
            solver.identify(&[star, bad, star], None),
            Err(StarIdError::BadMeasurement { index: 1, .. })
        ));
        let nan = MeasuredStar {
            magnitude: Some(f64::NAN),
            ..star
        };
        assert!(solver.identify(&[nan, star, star], None).is_err());
        let params = SolverParams {
            triangle_gate_chi2: 0.0,
            ..SolverParams::default()
        };
        assert!(Solver::new(&db, params).is_err());
    }

    #[test]
    fn binomial_tail_matches_direct_sums() {
        // Direct sums of C(n,i) p^i q^(n-i); tolerance 1e-12 relative (rounding of ~20 terms).
        let choose =
            |n: u64, k: u64| (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64);
        for &(n, k, p) in &[
            (5usize, 1usize, 0.1f64),
            (10, 3, 0.02),
            (20, 20, 0.5),
            (7, 0, 0.3),
            (12, 4, 1e-6),
        ] {
            let direct: f64 = (k..=n)
                .map(|i| {
                    choose(n as u64, i as u64) * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32)
                })
                .sum();
            let tail = binomial_tail(n, k, p);
            assert!(
                (tail - direct).abs() <= 1e-12 * direct.max(1e-300),
                "{n} {k} {p}: {tail} vs {direct}"
            );
        }
        assert_eq!(binomial_tail(3, 4, 0.5), 0.0);
    }
}
