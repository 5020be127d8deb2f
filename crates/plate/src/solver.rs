//! [`PlateSolver`]: one plate solve after another against a [`PlateSky`], reusing its buffers:
//! extraction, identification over the trial focal lengths, then the fit (`fit.rs`).

use std::time::Instant;

use boresight_detector::{ExtractParams, Extractor, GreyImage, flux_magnitude, measured_stars};
use boresight_starid::{MeasuredStar, Outcome, Solver, SolverParams};

use crate::fit::{fit, pair_stars, rematch, report};
use crate::lens::choose;
use crate::{Centroid, PlateError, PlateSky, PlateSolution, PlateStatus, StageTimes};

/// Solves plates against one [`PlateSky`], reusing its buffers. One per thread.
#[derive(Debug)]
pub struct PlateSolver<'a> {
    sky: &'a PlateSky,
    extractor: Extractor,
    solver: Solver<'a>,
    centroids: Vec<Centroid>,
    measured: Vec<MeasuredStar>,
    cone: Vec<usize>,
}

impl<'a> PlateSolver<'a> {
    /// A solver for `sky`.
    pub fn new(sky: &'a PlateSky) -> Result<Self, PlateError> {
        let params = SolverParams {
            scale_sigma: sky.scale_sigma,
            // The trial focal lengths are the search here; one noise level per trial.
            max_noise_scale: 1.0,
            ..SolverParams::default()
        };
        let extract = ExtractParams {
            max_detections: sky.params.max_stars,
            ..sky.params.extract
        };
        Ok(Self {
            sky,
            extractor: Extractor::new(extract),
            solver: Solver::new(sky.database(), params)?,
            centroids: Vec::new(),
            measured: Vec::new(),
            cone: Vec::new(),
        })
    }

    /// Extracts the centroids of `image` and solves them. `source_name` names the image in
    /// errors.
    pub fn solve_image(
        &mut self,
        image: &GreyImage,
        source_name: &str,
    ) -> Result<PlateSolution, PlateError> {
        let p = &self.sky.params;
        if (image.width(), image.height()) != (p.width_px, p.height_px) {
            return Err(PlateError::WrongImageSize {
                source_name: source_name.to_owned(),
                width: image.width(),
                height: image.height(),
                expected_width: p.width_px,
                expected_height: p.height_px,
            });
        }
        let start = Instant::now();
        let detections = self.extractor.extract(image);
        let mut centroids = std::mem::take(&mut self.centroids);
        centroids.clear();
        centroids.extend(detections.iter().map(Centroid::from));
        let extract_s = start.elapsed().as_secs_f64();
        let result = self.solve_centroids(&centroids);
        self.centroids = centroids;
        let mut solution = result?;
        solution.times.extract_s = extract_s;
        Ok(solution)
    }

    /// Solves a centroid list (brightest first). Centroids with a non-finite coordinate or
    /// flux are dropped; at most `max_stars` are used. Never panics; the time is bounded by
    /// the number of trials times the identification's own bound (`docs/starid.md`).
    pub fn solve_centroids(&mut self, centroids: &[Centroid]) -> Result<PlateSolution, PlateError> {
        let p = self.sky.params;
        let start = Instant::now();
        // The usable centroids, with their index in the input.
        let usable: Vec<usize> = centroids
            .iter()
            .enumerate()
            .filter(|(_, c)| {
                c.x.is_finite() && c.y.is_finite() && c.flux.is_none_or(f64::is_finite)
            })
            .map(|(i, _)| i)
            .take(p.max_stars)
            .collect();
        let mut solution = PlateSolution {
            status: PlateStatus::TooFewStars,
            fit: None,
            centroids: centroids.len(),
            used: usable.len(),
            trials_tried: 0,
            times: StageTimes::default(),
        };
        if usable.len() < 3 {
            solution.times.identify_s = start.elapsed().as_secs_f64();
            return Ok(solution);
        }
        let mut status = PlateStatus::NoMatch;
        let mut fit_s = 0.0;
        for &f in self.sky.trials() {
            solution.trials_tried += 1;
            let camera = self.sky.camera(f)?;
            let stars = usable.iter().take(p.id_stars).filter_map(|&i| {
                let c = centroids.get(i)?;
                let magnitude = c.flux.filter(|_| p.use_flux).and_then(flux_magnitude);
                Some(([c.x, c.y], magnitude))
            });
            measured_stars(&camera, stars, p.sigma_px, &mut self.measured);
            let id = self.solver.identify(&self.measured, None)?;
            let id_solution = match id.outcome {
                Outcome::Solved(s) | Outcome::Undetermined(s) => s,
                Outcome::Ambiguous { .. } => {
                    status = PlateStatus::Ambiguous;
                    continue;
                }
                Outcome::TooFewStars { .. } | Outcome::NoMatch => continue,
            };
            let fit_start = Instant::now();
            let fitted = self.fit_identified(centroids, &usable, f, &id_solution)?;
            fit_s += fit_start.elapsed().as_secs_f64();
            // A fit whose focal length left the range searched was a false identification:
            // the search goes on with the next trial.
            if let Some(fit) = fitted {
                solution.fit = Some(fit);
                status = PlateStatus::Solved;
                break;
            }
        }
        solution.status = status;
        solution.times.fit_s = fit_s;
        solution.times.identify_s = start.elapsed().as_secs_f64() - fit_s;
        Ok(solution)
    }

    /// The fit of one identification at trial focal length `trial_f` (`fit.rs`, `lens.rs`), or
    /// `None` when the pinhole's fitted focal length lies more than two trial steps outside the
    /// range searched.
    fn fit_identified(
        &mut self,
        centroids: &[Centroid],
        usable: &[usize],
        trial_f: f64,
        id_solution: &boresight_starid::Solution,
    ) -> Result<Option<crate::PlateFit>, PlateError> {
        // Pairs (centroid index in `centroids`, index star) from the identification.
        let mut pairs: Vec<(usize, usize)> = id_solution
            .matched
            .iter()
            .filter_map(|m| {
                let c = *usable.get(m.measured)?;
                Some((c, self.sky.index_of(m.hip)?))
            })
            .collect();
        let identified = pairs.len();
        let mut attitude = id_solution.attitude;
        let mut f = trial_f;
        if let Some((a1, f1)) = fit(self.sky, centroids, &pairs, attitude, f) {
            (attitude, f) = (a1, f1);
        }
        for _ in 0..3 {
            let camera = self.sky.camera(f)?;
            let rematched = rematch(
                self.sky,
                centroids,
                usable,
                &attitude,
                &camera,
                &mut self.cone,
            );
            if rematched.len() < 3 {
                break;
            }
            let Some((a1, f1)) = fit(self.sky, centroids, &rematched, attitude, f) else {
                break;
            };
            let same = rematched == pairs;
            (pairs, attitude, f) = (rematched, a1, f1);
            if same {
                break;
            }
        }
        let slack = (1.0 + self.sky.params.fov_step).powi(2);
        let (lo, hi) = self
            .sky
            .trials()
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &t| {
                (lo.min(t), hi.max(t))
            });
        if !(lo / slack..=hi * slack).contains(&f) {
            return Ok(None);
        }
        // The lens refinement (lens.rs) on the pinhole's pairs; a kept model matches again
        // (its camera may reach stars the pinhole missed), and both fits are redone on the new
        // pairs so that the two RMS figures are of the same stars.
        let pinhole = self.sky.camera(f)?;
        let (mut att, mut camera, mut lens) = choose(
            &attitude,
            &pinhole,
            &pair_stars(self.sky, centroids, &pairs),
        );
        if lens.model != crate::LensModel::Pinhole {
            let rematched = rematch(self.sky, centroids, usable, &att, &camera, &mut self.cone);
            let refit = (rematched.len() >= 3 && rematched != pairs)
                .then(|| fit(self.sky, centroids, &rematched, attitude, f))
                .flatten();
            if let Some((a1, f1)) = refit {
                pairs = rematched;
                let pinhole = self.sky.camera(f1)?;
                (att, camera, lens) =
                    choose(&a1, &pinhole, &pair_stars(self.sky, centroids, &pairs));
            }
        }
        Ok(Some(report(
            self.sky, centroids, &pairs, att, camera, lens, trial_f, identified,
        )?))
    }
}
