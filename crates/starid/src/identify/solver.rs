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
/// budget (about 6 correspondences and a few hundred nanoseconds each: 32,768 let a frame
/// of false detections at `--sigma-px 3` take 12.7 ms with triangles from 10 stars).
pub(crate) const MAX_CANDIDATES_PER_FRAME: u32 = 16_384;

/// The most match tests per frame, over all its verifications: a catalogue star predicted in
/// the field, or a (prediction, centroid) pair within the gate's reach along the camera's x
/// axis, is one test (tens of nanoseconds with its share of the verification). The second half of the frame's work budget: with a
/// huge sigma every centroid is within reach of every prediction, and 200 verifications of a
/// 30 degree field's 160 predictions against 150 centroids took 35 ms a frame.
pub(crate) const MAX_MATCH_TESTS_PER_FRAME: u64 = 1 << 17;

/// The most refinement passes of an accepted hypothesis (solve, match the field again),
/// counting the wider probe passes.
const MAX_REFINEMENTS: usize = 6;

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
    /// The frame's stars with the sigmas of the noise level being searched.
    scaled: Vec<MeasuredStar>,
    /// V and matched flag of the predictions well inside the field (the unseen test).
    bright: Vec<(f64, bool)>,
    /// The closest refused candidate of the frame.
    best: Option<BestCandidate>,
    /// The frame's centroids by their camera-frame x (the direction's x component, then the
    /// index): the predictions' search window.
    by_x: Vec<(f64, usize)>,
    /// Match tests of the frame so far (see [`MAX_MATCH_TESTS_PER_FRAME`]).
    match_tests: u64,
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
        let require = |name: &'static str, value: f64, ok: bool, expected: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(StarIdError::InvalidParameter {
                    name,
                    expected,
                    value,
                })
            }
        };
        let positive = |name: &'static str, value: f64| {
            require(name, value, value > 0.0, "finite and positive")
        };
        positive("triangle_gate_chi2", params.triangle_gate_chi2)?;
        positive("match_gate_chi2", params.match_gate_chi2)?;
        positive("false_match_probability", params.false_match_probability)?;
        positive("same_attitude_rad", params.same_attitude_rad)?;
        require(
            "scale_sigma",
            params.scale_sigma,
            params.scale_sigma >= 0.0,
            "finite and non-negative",
        )?;
        require(
            "handedness_sigmas",
            params.handedness_sigmas,
            params.handedness_sigmas >= 0.0,
            "finite and non-negative",
        )?;
        if let Some(tol) = params.magnitude_tolerance {
            positive("magnitude_tolerance", tol)?;
        }
        require(
            "noise_step",
            params.noise_step,
            params.noise_step > 1.0,
            "finite and above 1",
        )?;
        require(
            "max_noise_scale",
            params.max_noise_scale,
            params.max_noise_scale >= 1.0,
            "finite and at least 1",
        )?;
        let p = params.unseen_miss_probability;
        require(
            "unseen_miss_probability",
            p,
            p > 0.0 && p < 1.0,
            "in (0, 1)",
        )?;
        require(
            "unseen_margin_mag",
            params.unseen_margin_mag,
            params.unseen_margin_mag >= 0.0,
            "finite and non-negative",
        )?;
        positive("unseen_probability", params.unseen_probability)?;
        positive("max_boresight_sigma_rad", params.max_boresight_sigma_rad)?;
        positive("max_roll_sigma_rad", params.max_roll_sigma_rad)?;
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
            scaled: Vec::with_capacity(64),
            bright: Vec::with_capacity(64),
            best: None,
            by_x: Vec::with_capacity(64),
            match_tests: 0,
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
    ///
    /// The centroid noise is searched ([`SolverParams::noise_step`]): the frame is tried at
    /// the given sigmas, then at larger ones, until a level solves.
    pub fn identify(
        &mut self,
        stars: &[MeasuredStar],
        prior: Option<&Prior>,
    ) -> Result<Identification, StarIdError> {
        self.identify_from(stars, prior, None)
    }

    /// [`Solver::identify`], trying the triangle of an earlier answer for the same frame
    /// first (`first`, from [`Diagnostics::verified`]): at the given sigmas, that triangle is
    /// gated and verified as the search would, its false-match probability counting the
    /// hypotheses the earlier search had tried; when it verifies, the frame is solved from it
    /// without the triangle search, and otherwise searched as by `identify`. The second pass
    /// of [`identify_batch`](super::identify_batch) (the pooled noise) uses it: the same
    /// frame, sigmas at least as large, so the earlier answer's triangle almost always
    /// verifies again. A `first` that does not fit the frame (an index out of range) is
    /// ignored.
    pub fn identify_from(
        &mut self,
        stars: &[MeasuredStar],
        prior: Option<&Prior>,
        first: Option<&VerifiedTriangle>,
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
        let mut diagnostics = Diagnostics {
            stars_used: stars.len() as u32,
            ..Diagnostics::default()
        };
        self.tree.reset();
        if stars.len() < 3 {
            return Ok(Identification {
                outcome: Outcome::TooFewStars { stars: stars.len() },
                diagnostics,
            });
        }
        self.best = None;
        self.match_tests = 0;
        self.by_x.clear();
        self.by_x.extend(
            stars
                .iter()
                .enumerate()
                .map(|(s, star)| (star.direction.as_vector().x, s)),
        );
        self.by_x
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut scaled = std::mem::take(&mut self.scaled);
        let mut hypotheses_tried = 0usize;
        let mut scale = 1.0f64;
        let mut ambiguous: Option<Vec<Candidate>> = None;
        // Three stars are never verified: a unique triangle is their only test, and its
        // chance of meeting a wrong catalogue triangle grows with the cube of the noise level
        // (two real stars and a false detection solved wrongly at x10: 72 of 2,065 such
        // frames of `beyond`). So a three-star frame is tried at the given sigmas only.
        let max_scale = if stars.len() == 3 {
            1.0
        } else {
            self.params.max_noise_scale
        };
        let outcome = loop {
            diagnostics.noise_levels += 1;
            scaled.clear();
            scaled.extend(stars.iter().map(|s| MeasuredStar {
                sigma_rad: s.sigma_rad * scale,
                ..*s
            }));
            if scale == 1.0
                && let Some(t) = first
                && let Some(solution) =
                    self.try_triangle(&scaled, prior, t, &mut hypotheses_tried, &mut diagnostics)
            {
                break self.judge_accuracy(solution);
            }
            match self.search(
                &scaled,
                prior,
                scale,
                &mut hypotheses_tried,
                &mut diagnostics,
            ) {
                LevelResult::Solved(solution) => break self.judge_accuracy(solution),
                LevelResult::Ambiguous(candidates) => {
                    // More noise only widens the gates: three stars stay ambiguous.
                    if stars.len() == 3 {
                        break Outcome::Ambiguous { candidates };
                    }
                    ambiguous.get_or_insert(candidates);
                }
                LevelResult::Nothing => {}
            }
            if scale >= max_scale
                || hypotheses_tried >= self.params.max_hypotheses
                || self.budget_spent(&diagnostics)
            {
                break match ambiguous.take() {
                    Some(candidates) => Outcome::Ambiguous { candidates },
                    None => Outcome::NoMatch,
                };
            }
            scale = (scale * self.params.noise_step).min(self.params.max_noise_scale);
        };
        self.scaled = scaled;
        if !matches!(outcome, Outcome::Solved(_) | Outcome::Undetermined(_)) {
            diagnostics.best = self.best;
        }
        diagnostics.tree_keys_examined = self.tree.keys_examined();
        diagnostics.match_tests = self.match_tests;
        diagnostics.budget_spent = self.budget_spent(&diagnostics);
        Ok(Identification {
            outcome,
            diagnostics,
        })
    }

    /// Whether the frame's work budget is spent: the catalogue triangles walked
    /// ([`MAX_CANDIDATES_PER_FRAME`]) or the match tests ([`MAX_MATCH_TESTS_PER_FRAME`]).
    fn budget_spent(&self, diagnostics: &Diagnostics) -> bool {
        diagnostics.tree_candidates > MAX_CANDIDATES_PER_FRAME
            || self.match_tests > MAX_MATCH_TESTS_PER_FRAME
    }

    /// `Solved` when the solution meets the stated accuracy, `Undetermined` otherwise.
    fn judge_accuracy(&self, solution: Solution) -> Outcome {
        if solution.boresight_sigma_rad() <= self.params.max_boresight_sigma_rad
            && solution.roll_sigma_rad() <= self.params.max_roll_sigma_rad
        {
            Outcome::Solved(solution)
        } else {
            Outcome::Undetermined(solution)
        }
    }

    /// One noise level: every triangle, its hypotheses and their verification.
    fn search(
        &mut self,
        stars: &[MeasuredStar],
        prior: Option<&Prior>,
        scale: f64,
        hypotheses_tried: &mut usize,
        diagnostics: &mut Diagnostics,
    ) -> LevelResult {
        self.interpretations.clear();
        let magnitude_tolerance = self.params.magnitude_tolerance.map(|t| t * scale.sqrt());
        let nt = stars.len().min(self.params.max_triangle_stars);
        'search: for k in 2..nt {
            for j in 1..k {
                for i in 0..j {
                    let verts = [i, j, k];
                    diagnostics.triangles += 1;
                    let Some(tri) = MeasuredTriangle::new(stars, verts, &self.params) else {
                        continue;
                    };
                    if tri.sorted[2] >= self.db.max_triangle_side_rad() + tri.half_width {
                        continue;
                    }
                    self.candidates.clear();
                    let candidates = &mut self.candidates;
                    // An unselective query (more than MAX_CANDIDATES_PER_QUERY) is skipped,
                    // its walk stopped at the first triangle beyond the cap.
                    // Every triangle walked counts in the frame's budget, those of a
                    // skipped query too, over every level.
                    let selective = self.db.visit_triangles_near_at_most(
                        tri.sorted,
                        tri.half_width,
                        MAX_CANDIDATES_PER_QUERY,
                        &mut self.tree,
                        |id| candidates.push(id),
                    );
                    diagnostics.tree_candidates += self.candidates.len() as u32;
                    if diagnostics.tree_candidates > MAX_CANDIDATES_PER_FRAME {
                        break 'search;
                    }
                    if !selective {
                        continue;
                    }
                    for c in 0..self.candidates.len() {
                        let id = self.candidates[c];
                        let cat = self.db.triangle_vertices(id);
                        // The side opposite each canonical vertex, once for the six
                        // correspondences (`separation` is symmetric to the bit).
                        let d = |k: usize| self.db.stored_direction(cat[k]);
                        let opposite = [
                            separation(d(1), d(2)),
                            separation(d(0), d(2)),
                            separation(d(0), d(1)),
                        ];
                        for perm in &PERMS {
                            let Some(chi2) = self.gate(
                                stars,
                                &tri,
                                (cat, &opposite),
                                perm,
                                prior,
                                magnitude_tolerance,
                            ) else {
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
                            *hypotheses_tried += 1;
                            if stars.len() > 3 {
                                diagnostics.verifications += 1;
                                match self.verify(stars, &h, *hypotheses_tried, scale) {
                                    Ok(solution) => {
                                        diagnostics.interpretations = 1;
                                        diagnostics.verified = Some(VerifiedTriangle {
                                            measured: verts,
                                            catalog,
                                            hypotheses_tried: *hypotheses_tried,
                                        });
                                        return LevelResult::Solved(solution);
                                    }
                                    Err(best) => self.offer_best(best),
                                }
                                if self.match_tests > MAX_MATCH_TESTS_PER_FRAME {
                                    break 'search;
                                }
                            }
                            self.remember(h);
                            if *hypotheses_tried >= self.params.max_hypotheses {
                                break 'search;
                            }
                        }
                    }
                }
            }
        }
        diagnostics.interpretations = diagnostics
            .interpretations
            .max(self.interpretations.len() as u32);
        match self.interpretations.len() {
            0 => LevelResult::Nothing,
            1 if stars.len() == 3 || self.params.accept_unverified_unique => {
                let h = self.interpretations[0];
                match self.accept_unique(stars, &h, scale) {
                    Ok(solution) => LevelResult::Solved(solution),
                    Err(best) => {
                        self.offer_best(best);
                        LevelResult::Nothing
                    }
                }
            }
            1 => {
                if let Some(best) = self.best.as_mut() {
                    best.rejection = Rejection::Unverified;
                }
                LevelResult::Nothing
            }
            _ => {
                let candidates: Vec<Candidate> = self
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
                    .collect();
                if stars.len() == 3 || self.params.accept_unverified_unique {
                    let h = self.interpretations[0];
                    self.offer_best(BestCandidate {
                        rejection: Rejection::NotUnique,
                        ..self.candidate_record(&h, 0, 0, (0, 0), 1.0, Rejection::NotUnique)
                    });
                }
                LevelResult::Ambiguous(candidates)
            }
        }
    }

    /// The earlier answer's triangle `t`, gated and verified at this level as the search
    /// would: the solution when it verifies (`None` when it does not fit the frame, fails a
    /// gate or is refused; the refusal is not kept as the frame's best candidate, the search
    /// that follows finds it again).
    fn try_triangle(
        &mut self,
        stars: &[MeasuredStar],
        prior: Option<&Prior>,
        t: &VerifiedTriangle,
        hypotheses_tried: &mut usize,
        diagnostics: &mut Diagnostics,
    ) -> Option<Solution> {
        let [i, j, k] = t.measured;
        let fits = stars.len() > 3
            && i < j
            && j < k
            && k < stars.len().min(self.params.max_triangle_stars)
            && t.catalog.iter().all(|&c| c < self.db.star_count());
        if !fits {
            return None;
        }
        diagnostics.triangles += 1;
        let tri = MeasuredTriangle::new(stars, t.measured, &self.params)?;
        let d = |k: usize| self.db.stored_direction(t.catalog[k]);
        let opposite = [
            separation(d(1), d(2)),
            separation(d(0), d(2)),
            separation(d(0), d(1)),
        ];
        let magnitude_tolerance = self.params.magnitude_tolerance;
        let chi2 = self.gate(
            stars,
            &tri,
            (t.catalog, &opposite),
            &[0, 1, 2],
            prior,
            magnitude_tolerance,
        )?;
        let h = self.hypothesis(stars, t.measured, t.catalog, chi2)?;
        if let Some(p) = prior
            && h.attitude.angle_to(p.attitude.quaternion()) > p.radius_rad
        {
            return None;
        }
        diagnostics.hypotheses += 1;
        diagnostics.verifications += 1;
        *hypotheses_tried += 1;
        let tried = t.hypotheses_tried.max(*hypotheses_tried);
        let solution = self.verify(stars, &h, tried, 1.0).ok()?;
        diagnostics.interpretations = 1;
        diagnostics.verified = Some(VerifiedTriangle {
            hypotheses_tried: tried,
            ..*t
        });
        Some(solution)
    }

    /// Keeps the refused candidate that came closest: most matches, then the lowest
    /// false-match probability.
    fn offer_best(&mut self, candidate: BestCandidate) {
        let better = match &self.best {
            None => true,
            Some(b) => {
                candidate.matched > b.matched
                    || (candidate.matched == b.matched
                        && candidate.false_match_probability < b.false_match_probability)
            }
        };
        if better {
            self.best = Some(candidate);
        }
    }

    fn candidate_record(
        &self,
        h: &Hypothesis,
        predicted: usize,
        extra: usize,
        (bright, unseen): (usize, usize),
        p_false: f64,
        rejection: Rejection,
    ) -> BestCandidate {
        BestCandidate {
            hips: h.catalog.map(|c| self.db.stored(c).hip),
            measured: h.measured,
            predicted: predicted as u32,
            matched: extra as u32,
            predicted_bright: bright as u32,
            unseen_bright: unseen as u32,
            false_match_probability: p_false,
            rejection,
        }
    }

    /// The chi-square of the correspondence `perm` (measured vertex `a` -> canonical vertex
    /// `perm[a]` of catalogue triangle `cat`, whose side opposite canonical vertex `k` is
    /// `opposite[k]`) if it passes every gate.
    fn gate(
        &self,
        stars: &[MeasuredStar],
        tri: &MeasuredTriangle,
        (cat, opposite): ([usize; 3], &[f64; 3]),
        perm: &[usize; 3],
        prior: Option<&Prior>,
        magnitude_tolerance: Option<f64>,
    ) -> Option<f64> {
        let d = |a: usize| self.db.stored_direction(cat[perm[a]]);
        // The side opposite measured vertex a joins the other two, whose canonical vertices
        // are the two other than perm[a].
        let cat_sides = [opposite[perm[0]], opposite[perm[1]], opposite[perm[2]]];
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
        if let Some(tol) = magnitude_tolerance {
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

    /// Matches the catalogue stars that `attitude` puts in the field to the unmatched
    /// centroids (the star sigmas multiplied by `factor`). Fills `self.matches` (what it held
    /// first) and `self.bright` (V and matched flag of each prediction well inside the field).
    fn predict_and_match(
        &mut self,
        stars: &[MeasuredStar],
        attitude: &UnitQuaternion<f64>,
        covariance: &Matrix3<f64>,
        anchor: usize,
        factor: f64,
    ) -> MatchCount {
        let field = *self.db.field();
        let sigma_max = factor * stars.iter().map(|s| s.sigma_rad).fold(0.0, f64::max);
        let margin = 3.0 * sigma_max;
        let (tx, ty) = (field.tan_half_x() + margin, field.tan_half_y() + margin);
        self.used.clear();
        self.used.resize(stars.len(), false);
        for &(m, _) in &self.matches {
            self.used[m] = true;
        }
        self.bright.clear();
        let rot = attitude.to_rotation_matrix();
        let trace = covariance.trace();
        let mut predicted = 0usize;
        let mut extra = 0usize;
        let mut r2_sum = 0.0;
        let f2 = factor * factor;
        let mean_star_var =
            f2 * stars.iter().map(|s| s.sigma_rad * s.sigma_rad).sum::<f64>() / stars.len() as f64;
        let neighbours = self.db.neighbours(anchor);
        let held = self.matches.len();
        for c in std::iter::once(anchor).chain(neighbours.iter().map(|&c| c as usize)) {
            self.match_tests += 1;
            // Only the matches held on entry can name `c`: the anchor and its neighbours are
            // distinct, so a match made here is of a star not visited again.
            if self.matches[..held].iter().any(|&(_, mc)| mc == c) {
                continue;
            }
            let v = rot * self.db.stored_direction(c);
            if !(v.z > 0.0 && v.x.abs() <= tx * v.z && v.y.abs() <= ty * v.z) {
                continue;
            }
            predicted += 1;
            // One-axis variance of the prediction: the attitude covariance, and the focal
            // scale error, which moves a star in proportion to its distance from the axis.
            // (The squared tangent of the off-axis angle, without `hypot`: a square root
            // per predicted star for nothing.)
            let off_axis2 = (v.x * v.x + v.y * v.y) / (v.z * v.z);
            let pred_var = 0.5 * (trace - v.dot(&(covariance * v))).max(0.0)
                + self.params.scale_sigma * self.params.scale_sigma * off_axis2;
            // The gate's reach: no centroid farther than this (along x alone) can pass it.
            // (The relative and absolute margins are far above the rounding of `z`.)
            let inset = (self.params.match_gate_chi2 * (sigma_max * sigma_max + pred_var)).sqrt();
            let reach = inset * (1.0 + 1e-9) + 1e-15;
            let first = self.by_x.partition_point(|&(x, _)| x < v.x - reach);
            let mut best: Option<(usize, f64)> = None;
            for &(x, s) in &self.by_x[first..] {
                if x > v.x + reach {
                    break;
                }
                self.match_tests += 1;
                if self.used[s] {
                    continue;
                }
                let star = &stars[s];
                let var = f2 * star.sigma_rad * star.sigma_rad + pred_var;
                let d2 = (star.direction.as_vector() - v).norm_squared();
                let z = d2 / var;
                // The closest, the lowest index on a tie (the order of a scan by index).
                if z <= self.params.match_gate_chi2
                    && best.is_none_or(|(bs, bz)| z < bz || (z == bz && s < bs))
                {
                    best = Some((s, z));
                }
            }
            r2_sum += self.params.match_gate_chi2 * (mean_star_var + pred_var);
            if let Some((s, _)) = best {
                self.used[s] = true;
                self.matches.push((s, c));
                extra += 1;
            }
            // "Well inside": the gate radius from every edge, so that noise cannot have put
            // the true star outside the image.
            let (ix, iy) = (field.tan_half_x() - inset, field.tan_half_y() - inset);
            if v.x.abs() <= ix * v.z && v.y.abs() <= iy * v.z {
                self.bright.push((self.db.stored(c).v_mag, best.is_some()));
            }
        }
        let mean_r2 = if predicted > 0 {
            r2_sum / predicted as f64
        } else {
            0.0
        };
        MatchCount {
            predicted,
            extra,
            mean_r2,
        }
    }

    /// The predicted-but-unseen test on `self.bright` against the faintest matched star:
    /// (bright predictions, unseen ones, whether it passes).
    fn unseen_test(&self) -> (usize, usize, bool) {
        let faintest = self
            .matches
            .iter()
            .map(|&(_, c)| self.db.stored(c).v_mag)
            .fold(f64::NEG_INFINITY, f64::max);
        let limit = faintest - self.params.unseen_margin_mag;
        let mut bright = 0usize;
        let mut unseen = 0usize;
        for &(v, matched) in &self.bright {
            if v <= limit {
                bright += 1;
                unseen += usize::from(!matched);
            }
        }
        let p = binomial_tail(bright, unseen, self.params.unseen_miss_probability);
        (
            bright,
            unseen,
            unseen == 0 || p >= self.params.unseen_probability,
        )
    }

    fn verify(
        &mut self,
        stars: &[MeasuredStar],
        h: &Hypothesis,
        hypotheses_tried: usize,
        scale: f64,
    ) -> Result<Solution, BestCandidate> {
        self.matches.clear();
        for m in 0..3 {
            self.matches.push((h.measured[m], h.catalog[m]));
        }
        let count = self.predict_and_match(stars, &h.attitude, &h.covariance, h.catalog[0], 1.0);
        let bright = self.unseen_test();
        let record = |this: &Self, p: f64, why| {
            this.candidate_record(
                h,
                count.predicted,
                count.extra,
                (bright.0, bright.1),
                p,
                why,
            )
        };
        if self.match_tests > MAX_MATCH_TESTS_PER_FRAME {
            return Err(record(self, 1.0, Rejection::WorkBudget));
        }
        if count.extra == 0 {
            return Err(record(self, 1.0, Rejection::NoVerifyingStar));
        }
        let free = stars.len() - 3;
        let p = (free as f64 * std::f64::consts::PI * count.mean_r2
            / self.db.field().solid_angle_sr())
        .min(1.0);
        let p_false =
            (hypotheses_tried as f64 * binomial_tail(count.predicted, count.extra, p)).min(1.0);
        if p_false > self.params.false_match_probability {
            return Err(record(self, p_false, Rejection::FalseMatchProbability));
        }
        if !bright.2 {
            return Err(record(self, p_false, Rejection::UnseenStars));
        }
        // Refine from every match, then match the whole field again with the refined
        // attitude (a small triangle's attitude can be too loose to reach the far stars), the
        // sigmas scaled by the residuals' estimate of the noise when it exceeds them; keep the
        // larger match set.
        //
        // The residuals are those of the stars the gate let in, so they understate a noise
        // larger than the level's: 0.5 px frames solved at the 0.1 px level matched 4 of 8
        // stars and stated a roll sigma of 45 arcsec for an error of 0.13 degree (false
        // solutions, docs/performance.md, issue 18). So when a pass adds nothing and
        // centroids are left unmatched, the field is matched once more with the gate of the
        // widest level searched (`max_noise_scale`); stars found there are solved and
        // estimated with the rest (one noise step wider was not enough: a 5 sigma frame told 1
        // sigma kept 4 of 5 stars, its error at a squared Mahalanobis distance of 47). The
        // estimate `s2` is relative to the level's sigmas: the gate is its largest value so
        // far, not a product of them.
        let widest = (self.params.max_noise_scale / scale).max(1.0);
        let mut factor = 1.0f64;
        let mut probing = false;
        for _ in 0..MAX_REFINEMENTS {
            let Some((q, cov, s2)) = self.solve_matches(stars) else {
                return Err(record(self, p_false, Rejection::NoVerifyingStar));
            };
            factor = factor.max(s2.sqrt());
            let gate = if probing { widest.max(factor) } else { factor };
            std::mem::swap(&mut self.matches, &mut self.previous);
            self.matches.clear();
            let _ = self.predict_and_match(stars, &q, &(cov * gate * gate), h.catalog[0], gate);
            if self.match_tests > MAX_MATCH_TESTS_PER_FRAME {
                return Err(record(self, p_false, Rejection::WorkBudget));
            }
            if self.matches.len() > self.previous.len() {
                probing = false;
                continue;
            }
            if self.matches.len() < self.previous.len() {
                std::mem::swap(&mut self.matches, &mut self.previous);
            }
            if probing || gate >= widest || self.matches.len() == stars.len() {
                break;
            }
            probing = true;
        }
        let (bright_final, unseen_final, _) = self.unseen_test();
        self.finish(
            stars,
            Basis::Verified,
            Some(p_false),
            scale,
            (bright_final, unseen_final),
        )
        .ok_or_else(|| record(self, p_false, Rejection::NoVerifyingStar))
    }

    /// The 3-star rule (or `accept_unverified_unique`): the one interpretation, checked
    /// against the stars it predicts.
    fn accept_unique(
        &mut self,
        stars: &[MeasuredStar],
        h: &Hypothesis,
        scale: f64,
    ) -> Result<Solution, BestCandidate> {
        self.matches.clear();
        for m in 0..3 {
            self.matches.push((h.measured[m], h.catalog[m]));
        }
        let count = self.predict_and_match(stars, &h.attitude, &h.covariance, h.catalog[0], 1.0);
        // Only the triangle counts: extra matches did not verify (or there are none).
        self.matches.truncate(3);
        let (bright, unseen, _) = self.unseen_test();
        let record = |this: &Self, why| {
            this.candidate_record(h, count.predicted, count.extra, (bright, unseen), 1.0, why)
        };
        // Nothing verifies a lone triangle, so it may not leave a single predicted bright star
        // unseen (the binomial allowance of `unseen_test` is for verified candidates): two
        // stars and a false detection were otherwise solved wrongly in 2 of 2,000 frames,
        // with 1 and 2 bright stars unseen.
        if unseen > 0 {
            return Err(record(self, Rejection::UnseenStars));
        }
        self.finish(stars, Basis::UniqueTriangle, None, scale, (bright, unseen))
            .ok_or_else(|| record(self, Rejection::NotUnique))
    }

    /// Degrees of freedom of the residuals of `self.matches` (`2 n - 3`, at least 1).
    fn dof(&self) -> f64 {
        (2 * self.matches.len()).saturating_sub(3).max(1) as f64
    }

    /// The attitude, its covariance and the chi-square per degree of freedom of the residuals
    /// (`2 n - 3` degrees of freedom) from `self.matches`.
    fn solve_matches(
        &mut self,
        stars: &[MeasuredStar],
    ) -> Option<(UnitQuaternion<f64>, Matrix3<f64>, f64)> {
        self.observations.clear();
        for &(m, c) in &self.matches {
            self.observations.push(Observation::new(
                UnitVector::from_unit_unchecked(*self.db.stored_direction(c)),
                stars[m].direction,
                stars[m].sigma_rad,
            ));
        }
        let (q, cov) = solve(&self.observations)?;
        let mut chi2 = 0.0;
        for &(m, c) in &self.matches {
            let predicted = q * self.db.stored_direction(c);
            let sigma = stars[m].sigma_rad;
            chi2 += (predicted - stars[m].direction.as_vector()).norm_squared() / (sigma * sigma);
        }
        let dof = (2 * self.matches.len()).saturating_sub(3).max(1) as f64;
        // When the residuals are inconsistent with the sigmas (chi-square above its 99 %
        // quantile), the noise estimate is the upper 95 % bound `chi2 / q_0.05(dof)`, so that
        // a few degrees of freedom do not understate it; otherwise `chi2 / dof`.
        let s2 = if chi2 > chi2_quantile(dof, 2.326) {
            chi2 / chi2_quantile(dof, -1.645)
        } else {
            chi2 / dof
        };
        Some((q, cov, s2))
    }

    fn finish(
        &mut self,
        stars: &[MeasuredStar],
        basis: Basis,
        false_match_probability: Option<f64>,
        scale: f64,
        (predicted_bright, unseen_bright): (usize, usize),
    ) -> Option<Solution> {
        let (q, covariance, s2) = self.solve_matches(stars)?;
        // With the noise known (`noise_known`, the pooled second pass) and the frame at its
        // given sigmas, residuals within their 99 % chi-square quantile are chance: the
        // covariance stays that of the known noise. Otherwise the residuals' estimate.
        let consistent = s2 <= chi2_quantile(self.dof(), 2.326) / self.dof();
        let inflation = if self.params.noise_known && scale == 1.0 && consistent {
            1.0
        } else {
            s2.max(1.0)
        };
        let mut sum = 0.0;
        let mut chi2 = 0.0;
        for &(m, c) in &self.matches {
            let predicted = q * self.db.stored_direction(c);
            let r2 = separation(&predicted, stars[m].direction.as_vector()).powi(2);
            sum += r2;
            // `stars` carry the level's sigmas (`scale` times the given ones).
            let given = stars[m].sigma_rad / scale;
            chi2 += r2 / (given * given);
        }
        let residual_rms_rad = (sum / self.matches.len() as f64).sqrt();
        Some(Solution {
            attitude: Rotation::from_quaternion_unchecked(q),
            covariance: covariance * inflation,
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
            residual_chi2: chi2,
            noise_scale: scale * inflation.sqrt(),
            predicted_bright: predicted_bright as u32,
            unseen_bright: unseen_bright as u32,
        })
    }
}

/// The quantile of the chi-square distribution with `k` degrees of freedom at the standard
/// normal quantile `z` (Wilson and Hilferty, 1931: within 2 % for k >= 3).
pub(super) fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    (k * (1.0 - a + z * a.sqrt()).powi(3)).max(1e-3)
}

/// Counts of one prediction-and-matching pass.
#[derive(Debug, Clone, Copy)]
struct MatchCount {
    predicted: usize,
    extra: usize,
    mean_r2: f64,
}

/// What one noise level concluded.
enum LevelResult {
    Solved(Solution),
    Ambiguous(Vec<Candidate>),
    Nothing,
}
