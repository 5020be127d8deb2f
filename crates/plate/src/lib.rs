//! Plate solving of one star image: centroid extraction, lost-in-space identification over a
//! range of image scales, and a least-squares fit of the focal length and attitude on every
//! matched catalogue star.
//!
//! # Primer
//!
//! - [`PlateParams`]: the image size, the range of horizontal fields of view to search
//!   ([`FovSearch`]), the magnitude limits of the identification database and of the final
//!   matching, the centroid noise and the matching radius.
//! - [`PlateSky`]: built once from a [`Catalog`] propagated to the epoch of observation: the
//!   triangle [`Database`] for the widest field searched, a [`StarIndex`] to the (fainter)
//!   matching limit, and the trial focal lengths. Immutable and `Sync`.
//! - [`PlateSolver`]: one per thread (extractor and identification scratch).
//!   [`PlateSolver::solve_image`] takes a [`GreyImage`], [`PlateSolver::solve_centroids`] a
//!   centroid list, and both return a [`PlateSolution`]: a [`PlateStatus`], and when solved a
//!   [`PlateFit`] (attitude `Rotation<Icrs, Camera>`, image centre RA/Dec, fitted focal
//!   length and field of view, matched stars, residual RMS) with [`StageTimes`].
//!
//! The camera model is an ideal pinhole with the principal point at the image centre
//! (`docs/conventions.md`, pixels); lens distortion of a few arcseconds shows in the residual.
//!
//! # Scale search
//!
//! A triangle's sides scale with `1/f`, so an unknown focal length is searched: trial focal
//! lengths spaced by the factor `1 + step` from the nominal outwards (nominal, one step
//! longer, one shorter, ...) across the range, each identified with the scale uncertainty
//! `scale_sigma` that covers half a step. The first trial that solves wins; the focal length is
//! then fitted on the matched stars, and every catalogue star to the matching limit that the
//! fitted camera puts on the image is matched to the nearest centroid within the radius and
//! the fit repeated.

#![deny(missing_docs)]

use std::collections::HashMap;
use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};

use boresight_catalog::{Catalog, StarIndex};
use boresight_detector::{Detection, ExtractParams, Extractor, GreyImage};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, UnitVector};
use boresight_starid::attitude::{Observation, q_method, quest};
use boresight_starid::{
    Database, DatabaseParams, FieldOfView, MeasuredStar, Outcome, ReferenceStar, Solver,
    SolverParams, StarIdError,
};

/// What can go wrong setting up or running a plate solve. A plate that does not solve is
/// not an error: it is a [`PlateSolution`] with a [`PlateStatus`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlateError {
    /// A parameter is outside its domain.
    #[error("parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// What was expected.
        expected: &'static str,
        /// The value given.
        value: f64,
    },
    /// The image is not the size the sky was built for.
    #[error(
        "{source_name}: image is {width} x {height} px; the solver was set up for {expected_width} x {expected_height} px"
    )]
    WrongImageSize {
        /// The image's name.
        source_name: String,
        /// Its width, pixels.
        width: u32,
        /// Its height, pixels.
        height: u32,
        /// The width set up, pixels.
        expected_width: u32,
        /// The height set up, pixels.
        expected_height: u32,
    },
    /// The star identification refused its input or parameters.
    #[error("star identification: {0}")]
    StarId(#[from] StarIdError),
}

/// The horizontal fields of view to search, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FovSearch {
    /// The first guess (the trials start here and move outwards).
    pub nominal_deg: f64,
    /// Narrowest field searched.
    pub min_deg: f64,
    /// Widest field searched.
    pub max_deg: f64,
}

impl FovSearch {
    /// `nominal` within a relative `tolerance`: from `nominal / (1 + tolerance)` to
    /// `nominal * (1 + tolerance)`.
    pub fn around(nominal_deg: f64, tolerance: f64) -> Self {
        Self {
            nominal_deg,
            min_deg: nominal_deg / (1.0 + tolerance),
            max_deg: nominal_deg * (1.0 + tolerance),
        }
    }

    /// Exactly `fov_deg` (a single trial).
    pub fn exact(fov_deg: f64) -> Self {
        Self::around(fov_deg, 0.0)
    }
}

/// Tuning of a plate solve. `PlateParams::new` gives the defaults measured on the real-sky
/// images (`docs/starid.md`, plate solving).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateParams {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Fields of view searched.
    pub fov: FovSearch,
    /// Relative spacing of the trial focal lengths. Default 0.01.
    pub fov_step: f64,
    /// Faintest V magnitude in the identification database. Default 6.5.
    pub id_mag_limit: f64,
    /// Faintest V magnitude matched in the final fit. Default 7.5 (the bundled catalogue's).
    pub match_mag_limit: f64,
    /// One-axis centroid noise, pixels. Default 0.15 (6 arcsec at 40 arcsec per pixel).
    pub sigma_px: f64,
    /// Largest distance between a predicted star and its centroid in the final matching,
    /// pixels. Default 2.0.
    pub match_radius_px: f64,
    /// Most centroids used (the brightest) in the final matching. Default 100.
    pub max_stars: usize,
    /// Most centroids given to the identification (the brightest); bounds the time of each
    /// trial scale (verification is linear in it). Default 30.
    pub id_stars: usize,
    /// Use instrumental magnitudes from the fluxes in the identification. Default true.
    pub use_flux: bool,
    /// Centroid extraction.
    pub extract: ExtractParams,
}

impl PlateParams {
    /// Defaults for a `width_px x height_px` image and the fields `fov`.
    pub fn new(width_px: u32, height_px: u32, fov: FovSearch) -> Self {
        Self {
            width_px,
            height_px,
            fov,
            fov_step: 0.005,
            id_mag_limit: 6.5,
            match_mag_limit: 7.5,
            sigma_px: 0.15,
            match_radius_px: 2.0,
            max_stars: 100,
            id_stars: 30,
            use_flux: true,
            extract: ExtractParams::default(),
        }
    }

    fn validate(&self) -> Result<(), PlateError> {
        let check = |name: &'static str, value: f64, ok: bool, expected: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(PlateError::InvalidParameter {
                    name,
                    expected,
                    value,
                })
            }
        };
        let fov_ok = |v: f64| v.is_finite() && v > 0.0 && v < 120.0;
        check(
            "width_px",
            f64::from(self.width_px),
            self.width_px > 0,
            "at least 1",
        )?;
        check(
            "height_px",
            f64::from(self.height_px),
            self.height_px > 0,
            "at least 1",
        )?;
        for (name, v) in [
            ("fov.nominal_deg", self.fov.nominal_deg),
            ("fov.min_deg", self.fov.min_deg),
            ("fov.max_deg", self.fov.max_deg),
        ] {
            check(name, v, fov_ok(v), "a field of view in (0, 120) degrees")?;
        }
        check(
            "fov.nominal_deg",
            self.fov.nominal_deg,
            self.fov.min_deg <= self.fov.nominal_deg * (1.0 + 1e-12)
                && self.fov.nominal_deg <= self.fov.max_deg * (1.0 + 1e-12),
            "between fov.min_deg and fov.max_deg",
        )?;
        check(
            "fov_step",
            self.fov_step,
            self.fov_step.is_finite() && self.fov_step >= 1e-4 && self.fov_step <= 0.2,
            "in [1e-4, 0.2]",
        )?;
        for (name, v) in [
            ("id_mag_limit", self.id_mag_limit),
            ("match_mag_limit", self.match_mag_limit),
        ] {
            check(name, v, v.is_finite(), "a finite magnitude")?;
        }
        for (name, v) in [
            ("sigma_px", self.sigma_px),
            ("match_radius_px", self.match_radius_px),
        ] {
            check(name, v, v.is_finite() && v > 0.0, "finite and positive")?;
        }
        check(
            "max_stars",
            self.max_stars as f64,
            (3..=10_000).contains(&self.max_stars),
            "3 to 10000",
        )?;
        check(
            "id_stars",
            self.id_stars as f64,
            (3..=10_000).contains(&self.id_stars),
            "3 to 10000",
        )?;
        Ok(())
    }

    fn focal_of(&self, fov_deg: f64) -> f64 {
        f64::from(self.width_px) / 2.0 / (fov_deg.to_radians() / 2.0).tan()
    }
}

/// The most trial focal lengths a search may hold (bounds the time of an unsolvable image).
pub const MAX_TRIALS: usize = 400;

/// What a plate solve is built on: the identification database for the widest field, the
/// catalogue index for the final matching, and the trial focal lengths. Build once, share
/// between threads.
#[derive(Debug)]
pub struct PlateSky {
    params: PlateParams,
    db: Database,
    index: StarIndex,
    by_hip: HashMap<u32, usize>,
    trials: Vec<f64>,
    scale_sigma: f64,
}

impl PlateSky {
    /// Builds the database (stars of `catalog` to `params.id_mag_limit`) and the index (to
    /// `params.match_mag_limit`). `catalog` must already be at the epoch of observation
    /// ([`Catalog::propagate_to`]).
    pub fn new(catalog: &Catalog, params: PlateParams) -> Result<Self, PlateError> {
        params.validate()?;
        let (w, h) = (f64::from(params.width_px), f64::from(params.height_px));
        let f_nominal = params.focal_of(params.fov.nominal_deg);
        let f_short = params.focal_of(params.fov.max_deg);
        let f_long = params.focal_of(params.fov.min_deg);
        let ratio = 1.0 + params.fov_step;
        let mut trials = vec![f_nominal];
        for k in 1.. {
            let longer = f_nominal * ratio.powi(k);
            let shorter = f_nominal / ratio.powi(k);
            // Half a step of slack so the range ends are covered by the scale sigma.
            let slack = 1.0 + 0.5 * params.fov_step;
            let mut added = false;
            if longer <= f_long * slack {
                trials.push(longer);
                added = true;
            }
            if shorter >= f_short / slack {
                trials.push(shorter);
                added = true;
            }
            if !added || trials.len() >= MAX_TRIALS {
                break;
            }
        }
        trials.truncate(MAX_TRIALS);
        let f_min = trials.iter().copied().fold(f64::INFINITY, f64::min);
        let field = FieldOfView::from_tan_half(w / 2.0 / f_min, h / 2.0 / f_min)?;
        let reference: Vec<ReferenceStar> = catalog
            .stars()
            .iter()
            .filter(|s| s.v_mag <= params.id_mag_limit)
            .map(ReferenceStar::from)
            .collect();
        let db = Database::build(&reference, DatabaseParams::new(field, params.id_mag_limit))?;
        let index = StarIndex::new(catalog, params.match_mag_limit.max(params.id_mag_limit));
        let by_hip = index
            .stars()
            .iter()
            .enumerate()
            .map(|(i, s)| (s.hip, i))
            .collect();
        Ok(Self {
            params,
            db,
            index,
            by_hip,
            trials,
            // Half a step is the largest scale error of the nearest trial: one sigma of it
            // (with a single trial, the step still sets the tolerance).
            scale_sigma: (0.5 * params.fov_step).max(2e-5),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &PlateParams {
        &self.params
    }

    /// The identification database.
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// The trial focal lengths, pixels, in the order tried.
    pub fn trials(&self) -> &[f64] {
        &self.trials
    }
}

/// One centroid given to [`PlateSolver::solve_centroids`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Centroid {
    /// Pixels, x right from the image's left edge.
    pub x: f64,
    /// Pixels, y down from the image's top edge.
    pub y: f64,
    /// Background-subtracted flux (any unit), if measured.
    pub flux: Option<f64>,
}

impl From<&Detection> for Centroid {
    fn from(d: &Detection) -> Self {
        Self {
            x: d.x,
            y: d.y,
            flux: Some(d.flux),
        }
    }
}

/// How a plate solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlateStatus {
    /// Identified and fitted.
    Solved,
    /// Fewer than three usable centroids.
    TooFewStars,
    /// No trial scale gave an identification.
    NoMatch,
    /// Some trial scale gave more than one interpretation and none gave one.
    Ambiguous,
}

impl PlateStatus {
    /// The status word written in files (`solved`, `too_few_stars`, `no_match`, `ambiguous`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::TooFewStars => "too_few_stars",
            Self::NoMatch => "no_match",
            Self::Ambiguous => "ambiguous",
        }
    }
}

/// A catalogue star matched to a centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateMatch {
    /// Hipparcos number.
    pub hip: u32,
    /// V magnitude.
    pub v_mag: f64,
    /// Index of the centroid in the list solved.
    pub centroid: usize,
    /// The centroid, pixels.
    pub x: f64,
    /// The centroid, pixels.
    pub y: f64,
    /// Angle between the centroid's direction and the star's under the fit, arcsec.
    pub residual_arcsec: f64,
}

/// The fitted plate.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateFit {
    /// ICRS -> camera attitude.
    pub attitude: Rotation<Icrs, Camera>,
    /// Right ascension of the image centre (the camera's +z), degrees in `[0, 360)`.
    pub centre_ra_deg: f64,
    /// Declination of the image centre, degrees.
    pub centre_dec_deg: f64,
    /// Fitted focal length, pixels.
    pub focal_px: f64,
    /// The horizontal field of view of the fitted focal length, `2 atan(W / 2f)`, degrees.
    pub fov_deg: f64,
    /// The trial focal length that identified, pixels.
    pub trial_focal_px: f64,
    /// Stars matched by the identification itself (before the final matching).
    pub identified: usize,
    /// Every matched star.
    pub matched: Vec<PlateMatch>,
    /// RMS of the match residuals, arcsec.
    pub residual_rms_arcsec: f64,
}

/// Wall time of each stage of one solve, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Centroid extraction (0 for [`PlateSolver::solve_centroids`]).
    pub extract_s: f64,
    /// Star identification over the trial scales.
    pub identify_s: f64,
    /// Focal-length fit and final matching.
    pub fit_s: f64,
}

impl StageTimes {
    /// Sum of the stages.
    pub fn total_s(&self) -> f64 {
        self.extract_s + self.identify_s + self.fit_s
    }
}

/// The result of one plate solve.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateSolution {
    /// How it ended.
    pub status: PlateStatus,
    /// The fit, when solved.
    pub fit: Option<PlateFit>,
    /// Centroids found (or given) and the number used (after dropping non-finite ones and
    /// capping at `max_stars`).
    pub centroids: usize,
    /// Centroids used.
    pub used: usize,
    /// Trial focal lengths tried.
    pub trials_tried: usize,
    /// Stage times.
    pub times: StageTimes,
}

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
            ..SolverParams::default()
        };
        let extract = ExtractParams {
            max_detections: sky.params.max_stars,
            ..sky.params.extract
        };
        Ok(Self {
            sky,
            extractor: Extractor::new(extract),
            solver: Solver::new(&sky.db, params)?,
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
        let (cx, cy) = (f64::from(p.width_px) / 2.0, f64::from(p.height_px) / 2.0);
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
        let mut found = None;
        for &f in &self.sky.trials {
            solution.trials_tried += 1;
            self.measured.clear();
            for &i in usable.iter().take(p.id_stars) {
                let Some(c) = centroids.get(i) else { continue };
                let magnitude = match c.flux {
                    Some(flux) if p.use_flux && flux > 0.0 => Some(-2.5 * flux.log10()),
                    _ => None,
                };
                self.measured.push(MeasuredStar {
                    direction: pixel_direction(c.x, c.y, cx, cy, f),
                    sigma_rad: p.sigma_px / f,
                    magnitude,
                });
            }
            let id = self.solver.identify(&self.measured, None)?;
            match id.outcome {
                Outcome::Solved(s) => {
                    found = Some((f, s));
                    break;
                }
                Outcome::Ambiguous { .. } => status = PlateStatus::Ambiguous,
                Outcome::TooFewStars { .. } | Outcome::NoMatch => {}
            }
        }
        solution.times.identify_s = start.elapsed().as_secs_f64();
        let Some((trial_f, id_solution)) = found else {
            solution.status = status;
            return Ok(solution);
        };
        let start = Instant::now();
        // Pairs (centroid index in `centroids`, index star) from the identification.
        let mut pairs: Vec<(usize, usize)> = id_solution
            .matched
            .iter()
            .filter_map(|m| {
                let c = *usable.get(m.measured)?;
                Some((c, *self.sky.by_hip.get(&m.hip)?))
            })
            .collect();
        let identified = pairs.len();
        let mut q = *id_solution.attitude.quaternion();
        let mut f = trial_f;
        if let Some((q1, f1)) = self.fit(centroids, &pairs, q, f) {
            (q, f) = (q1, f1);
        }
        for _ in 0..3 {
            let rematched = self.rematch(centroids, &usable, &q, f);
            if rematched.len() < 3 {
                break;
            }
            let Some((q1, f1)) = self.fit(centroids, &rematched, q, f) else {
                break;
            };
            let same = rematched == pairs;
            (pairs, q, f) = (rematched, q1, f1);
            if same {
                break;
            }
        }
        solution.fit = Some(self.report(centroids, &pairs, q, f, trial_f, identified));
        solution.status = PlateStatus::Solved;
        solution.times.fit_s = start.elapsed().as_secs_f64();
        Ok(solution)
    }

    /// Alternating least squares of the attitude (QUEST on the unprojected centroids) and the
    /// focal length (linear in `f` given the attitude), from `(q, f)`.
    fn fit(
        &self,
        centroids: &[Centroid],
        pairs: &[(usize, usize)],
        mut q: UnitQuaternion<f64>,
        mut f: f64,
    ) -> Option<(UnitQuaternion<f64>, f64)> {
        let p = &self.sky.params;
        let (cx, cy) = (f64::from(p.width_px) / 2.0, f64::from(p.height_px) / 2.0);
        let stars = self.sky.index.stars();
        let mut observations = Vec::with_capacity(pairs.len());
        for _ in 0..20 {
            observations.clear();
            for &(c, s) in pairs {
                let (centroid, star) = (centroids.get(c)?, stars.get(s)?);
                observations.push(Observation::new(
                    star.direction,
                    pixel_direction(centroid.x, centroid.y, cx, cy, f),
                    p.sigma_px / f,
                ));
            }
            let solution = quest(&observations)
                .or_else(|_| q_method(&observations))
                .ok()?;
            q = *solution.attitude.quaternion();
            // f minimising sum |(x, y) - c - f (X, Y)|^2 with (X, Y) the predicted tangent
            // coordinates.
            let (mut num, mut den) = (0.0, 0.0);
            for &(c, s) in pairs {
                let (centroid, star) = (centroids.get(c)?, stars.get(s)?);
                let v = q * star.direction.as_vector();
                if v.z <= 0.0 {
                    return None;
                }
                let (tx, ty) = (v.x / v.z, v.y / v.z);
                num += (centroid.x - cx) * tx + (centroid.y - cy) * ty;
                den += tx * tx + ty * ty;
            }
            // All stars at the centre: the scale is not observable; keep the trial's.
            if den.is_nan() || den <= 0.0 {
                return Some((q, f));
            }
            let f_new = num / den;
            if !(f_new.is_finite() && f_new > 0.0) {
                return None;
            }
            let converged = ((f_new - f) / f).abs() < 1e-10;
            f = f_new;
            if converged {
                break;
            }
        }
        Some((q, f))
    }

    /// Every index star that `(q, f)` puts on the image, matched to the nearest usable
    /// centroid within the match radius, closest pairs first, each centroid and star once.
    fn rematch(
        &mut self,
        centroids: &[Centroid],
        usable: &[usize],
        q: &UnitQuaternion<f64>,
        f: f64,
    ) -> Vec<(usize, usize)> {
        let p = &self.sky.params;
        let (w, h) = (f64::from(p.width_px), f64::from(p.height_px));
        let (cx, cy) = (w / 2.0, h / 2.0);
        let axis = UnitVector::<Icrs>::from_unit_unchecked(q.inverse() * Vector3::z());
        let radius = (cx.hypot(cy) / f).atan() * 1.02;
        let mut cone = std::mem::take(&mut self.cone);
        self.sky.index.cone_into(&axis, radius, &mut cone);
        let r2 = p.match_radius_px * p.match_radius_px;
        let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
        let stars = self.sky.index.stars();
        for &s in &cone {
            let Some(star) = stars.get(s) else { continue };
            let v = q * star.direction.as_vector();
            if v.z <= 0.0 {
                continue;
            }
            let (x, y) = (cx + f * v.x / v.z, cy + f * v.y / v.z);
            let margin = p.match_radius_px;
            if !(-margin..=w + margin).contains(&x) || !(-margin..=h + margin).contains(&y) {
                continue;
            }
            for &c in usable {
                let Some(centroid) = centroids.get(c) else {
                    continue;
                };
                let d2 = (centroid.x - x).powi(2) + (centroid.y - y).powi(2);
                if d2 <= r2 {
                    candidates.push((d2, c, s));
                }
            }
        }
        self.cone = cone;
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut used_c = std::collections::HashSet::new();
        let mut used_s = std::collections::HashSet::new();
        let mut pairs = Vec::new();
        for (_, c, s) in candidates {
            if used_c.contains(&c) || used_s.contains(&s) {
                continue;
            }
            used_c.insert(c);
            used_s.insert(s);
            pairs.push((c, s));
        }
        pairs.sort_unstable();
        pairs
    }

    fn report(
        &self,
        centroids: &[Centroid],
        pairs: &[(usize, usize)],
        q: UnitQuaternion<f64>,
        f: f64,
        trial_f: f64,
        identified: usize,
    ) -> PlateFit {
        let p = &self.sky.params;
        let (cx, cy) = (f64::from(p.width_px) / 2.0, f64::from(p.height_px) / 2.0);
        let stars = self.sky.index.stars();
        let mut matched = Vec::with_capacity(pairs.len());
        let mut sum = 0.0;
        for &(c, s) in pairs {
            let (Some(centroid), Some(star)) = (centroids.get(c), stars.get(s)) else {
                continue;
            };
            let measured = pixel_direction(centroid.x, centroid.y, cx, cy, f);
            let predicted = q * star.direction.as_vector();
            let residual = measured.as_vector().angle(&predicted) * ARCSEC_PER_RAD;
            sum += residual * residual;
            matched.push(PlateMatch {
                hip: star.hip,
                v_mag: star.v_mag,
                centroid: c,
                x: centroid.x,
                y: centroid.y,
                residual_arcsec: residual,
            });
        }
        let centre = UnitVector::<Icrs>::from_unit_unchecked(q.inverse() * Vector3::z());
        let (ra, dec) = centre.to_lon_lat();
        let ra_deg = ra.to_degrees().rem_euclid(360.0);
        PlateFit {
            attitude: Rotation::from_quaternion_unchecked(q),
            centre_ra_deg: ra_deg,
            centre_dec_deg: dec.to_degrees(),
            focal_px: f,
            fov_deg: 2.0 * (cx / f).atan().to_degrees(),
            trial_focal_px: trial_f,
            identified,
            residual_rms_arcsec: if matched.is_empty() {
                0.0
            } else {
                (sum / matched.len() as f64).sqrt()
            },
            matched,
        }
    }
}

/// The camera-frame direction of pixel `(x, y)` for an ideal pinhole of focal length `f`
/// with the principal point at `(cx, cy)`.
fn pixel_direction(x: f64, y: f64, cx: f64, cy: f64, f: f64) -> UnitVector<Camera> {
    let v = Vector3::new((x - cx) / f, (y - cy) / f, 1.0);
    UnitVector::from_unit_unchecked(v / v.norm())
}

#[cfg(test)]
mod tests;
