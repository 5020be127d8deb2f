//! `boresight.Solver`: star identification of centroid lists (`boresight_starid::Solver`
//! against the bundled catalogue's `IdentificationSky`), one frame or many on every core.
//!
//! Many frames are one camera's: `identify_many` identifies them in two passes as
//! `boresight_starid::identify_batch` does (the second at the centroid noise pooled from the
//! first's frames of four or more stars, `NoisePool`), each pass over the frames in parallel.

use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyList;
use rayon::prelude::*;

use boresight_catalog::Catalog;
use boresight_detector::{CameraModel, flux_magnitude, measured_stars};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, RAD_PER_DEG};
use boresight_starid::{
    FieldOfView, Identification, IdentificationSky, MeasuredStar, NoisePool, Outcome, PooledNoise,
    Prior, SolverParams, VerifiedTriangle, scale_sigmas,
};

use crate::convert::{Floats1, array1, array2, rotation, rows_of, values_of, vector};
use crate::error::{bad, py_err};

/// One frame's input, extracted from Python before the GIL is released.
struct Frame {
    centroids: Vec<[f64; 2]>,
    flux: Option<Vec<f64>>,
    prior: Option<Prior>,
}

/// Star identification for one camera: a pinhole (optionally with radial distortion) of
/// `width_px x height_px` pixels and horizontal field `fov_deg`, against the bundled
/// catalogue to `mag_limit` at `epoch_year`.
#[pyclass(frozen, module = "boresight")]
#[derive(Debug)]
pub(crate) struct Solver {
    sky: IdentificationSky,
    camera: CameraModel,
    params: SolverParams,
    sigma_px: f64,
}

/// The result of identifying one frame.
#[pyclass(frozen, module = "boresight", name = "Identification")]
#[derive(Debug)]
pub(crate) struct PyIdentification {
    /// `solved`, `too_few_stars`, `no_match` or `ambiguous` (the command line's words).
    #[pyo3(get)]
    status: &'static str,
    /// Why the frame was not solved (`None` when solved).
    #[pyo3(get)]
    reason: Option<String>,
    quaternion: Option<[f64; 4]>,
    covariance: Option<[[f64; 3]; 3]>,
    matched: Vec<[i64; 2]>,
    /// RMS angle between the matched measured and catalogue directions, arcsec.
    #[pyo3(get)]
    residual_rms_arcsec: Option<f64>,
    /// For a verified solution, the probability that a wrong attitude verified as well.
    #[pyo3(get)]
    false_match_probability: Option<f64>,
    /// `verified` or `unique_triangle` for a solution, else `None`.
    #[pyo3(get)]
    basis: Option<&'static str>,
    /// Surviving interpretations of an ambiguous frame.
    #[pyo3(get)]
    candidates: usize,
    /// Wall time of the identification itself (`Solver::identify`, as `boresight identify`
    /// reports its `time_us`), microseconds: the array conversions and result objects are
    /// outside it. From `identify_many` with the noise pooled: both passes.
    #[pyo3(get)]
    time_us: f64,
    /// The one-axis centroid noise the stars were identified with, pixels: the solver's
    /// `sigma_px`, times the pooled bound when `identify_many` pooled the noise.
    #[pyo3(get)]
    sigma_px: f64,
    pooled: Option<PooledNoise>,
    /// The solver's `sigma_px` (to give the pooled noise in pixels).
    given_sigma_px: f64,
    /// The triangle of a verified answer, for the second pass of `identify_many` to try
    /// first (`Solver::identify_from`).
    verified: Option<VerifiedTriangle>,
}

/// The centroid noise `Solver.identify_many` pooled over its frames (`boresight_starid::
/// PooledNoise`), as a factor on the solver's `sigma_px` and in pixels.
#[pyclass(frozen, module = "boresight", name = "PooledNoise")]
#[derive(Debug, Clone, Copy)]
pub(crate) struct PyPooledNoise {
    pooled: PooledNoise,
    given_sigma_px: f64,
}

#[pymethods]
impl PyPooledNoise {
    /// The point estimate of the noise over the solver's `sigma_px` (the root of the kept
    /// frames' chi-square over their degrees of freedom).
    #[getter]
    fn factor(&self) -> f64 {
        self.pooled.estimate
    }

    /// Its upper 95 % bound: the factor the second pass applied to every star's sigma.
    #[getter]
    fn factor_bound(&self) -> f64 {
        self.pooled.scale
    }

    /// The pooled one-axis centroid noise, pixels (`factor` times the solver's `sigma_px`).
    #[getter]
    fn sigma_px(&self) -> f64 {
        self.pooled.estimate * self.given_sigma_px
    }

    /// The noise the second pass gave the stars, pixels (`factor_bound` times `sigma_px`).
    #[getter]
    fn sigma_px_bound(&self) -> f64 {
        self.pooled.scale * self.given_sigma_px
    }

    /// Degrees of freedom of the kept frames.
    #[getter]
    fn dof(&self) -> f64 {
        self.pooled.dof
    }

    /// Frames kept (identified from four or more verified stars).
    #[getter]
    fn frames(&self) -> usize {
        self.pooled.frames
    }

    /// Frames left out by the trimming (chi-square above its 99.9 % quantile).
    #[getter]
    fn trimmed(&self) -> usize {
        self.pooled.trimmed
    }

    fn __repr__(&self) -> String {
        format!(
            "PooledNoise(factor {:.4} (bound {:.4}): {:.4} px over {} frames, {:.0} degrees of \
             freedom, {} left out)",
            self.pooled.estimate,
            self.pooled.scale,
            self.sigma_px(),
            self.pooled.frames,
            self.pooled.dof,
            self.pooled.trimmed
        )
    }
}

/// One pass of `identify_many`: the solver's parameters, the factor on every star's sigma and
/// the pool it used (none in the first pass).
#[derive(Debug, Clone, Copy)]
struct Pass {
    params: SolverParams,
    factor: f64,
    pooled: Option<PooledNoise>,
}

impl PyIdentification {
    fn new(id: &Identification, time_us: f64, given_sigma_px: f64, pass: &Pass) -> Self {
        let mut out = Self {
            time_us,
            sigma_px: given_sigma_px * pass.factor,
            pooled: pass.pooled,
            given_sigma_px,
            status: boresight_cli::identify::status(&id.outcome),
            reason: None,
            quaternion: None,
            covariance: None,
            matched: Vec::new(),
            residual_rms_arcsec: None,
            false_match_probability: None,
            basis: None,
            candidates: 0,
            verified: id.diagnostics.verified,
        };
        match &id.outcome {
            // An undetermined answer keeps its attitude and covariance (the stars are right;
            // the attitude is as good as its covariance says) and says why in `reason`.
            Outcome::Solved(s) | Outcome::Undetermined(s) => {
                if matches!(id.outcome, Outcome::Undetermined(_)) {
                    out.reason = Some(format!(
                        "the stars are identified but the attitude misses the stated accuracy: \
                         boresight sigma {:.1} arcsec, roll sigma {:.1} arcsec",
                        s.boresight_sigma_rad() * ARCSEC_PER_RAD,
                        s.roll_sigma_rad() * ARCSEC_PER_RAD
                    ));
                }
                out.quaternion = Some(s.attitude.to_wxyz());
                out.covariance = Some(std::array::from_fn(|i| {
                    std::array::from_fn(|j| s.covariance[(i, j)])
                }));
                out.matched = s
                    .matched
                    .iter()
                    .map(|m| [m.measured as i64, i64::from(m.hip)])
                    .collect();
                out.residual_rms_arcsec = Some(s.residual_rms_rad * ARCSEC_PER_RAD);
                out.false_match_probability = s.false_match_probability;
                out.basis = Some(match s.basis {
                    boresight_starid::Basis::Verified => "verified",
                    boresight_starid::Basis::UniqueTriangle => "unique_triangle",
                });
            }
            Outcome::TooFewStars { stars } => {
                out.reason = Some(format!("{stars} stars: at least 3 are needed"));
            }
            Outcome::NoMatch => {
                out.reason = Some(
                    "no interpretation of the stars survived the gates and verification".to_owned(),
                );
            }
            Outcome::Ambiguous { candidates } => {
                out.candidates = candidates.len();
                out.reason = Some(format!(
                    "{} interpretations survived; none was chosen",
                    candidates.len()
                ));
            }
        }
        out
    }
}

#[pymethods]
impl PyIdentification {
    /// Whether the frame was identified and its attitude meets the stated accuracy (`status ==
    /// "solved"`); an `undetermined` frame has a quaternion and covariance but is not solved.
    #[getter]
    fn solved(&self) -> bool {
        self.status == "solved"
    }

    /// ICRS -> camera attitude, scalar first (`w >= 0`), shape (4,); `None` when not solved.
    #[getter]
    fn quaternion<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.quaternion.map(|q| array1(py, q.to_vec()))
    }

    /// Covariance of the attitude error as a small rotation in the camera frame, rad^2,
    /// shape (3, 3); `None` when not solved.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.covariance.map(|c| array2(py, &c)).transpose()
    }

    /// The centroid noise `identify_many` pooled over its frames and identified this frame
    /// again with (a `PooledNoise`, the same for every frame of the call); `None` from
    /// `identify`, with `pool_noise=False`, or when the frames identified from four or more
    /// stars gave fewer than 100 degrees of freedom.
    #[getter]
    fn pooled_noise(&self) -> Option<PyPooledNoise> {
        self.pooled.map(|pooled| PyPooledNoise {
            pooled,
            given_sigma_px: self.given_sigma_px,
        })
    }

    /// The matched stars, shape (k, 2), int64: `[centroid index, HIP number]` per row.
    #[getter]
    fn matched<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let flat: Vec<i64> = self.matched.iter().flatten().copied().collect();
        Ok(
            numpy::ndarray::Array2::from_shape_vec((self.matched.len(), 2), flat)
                .map_err(py_err)?
                .into_pyarray(py),
        )
    }

    fn __repr__(&self) -> String {
        match (&self.quaternion, &self.reason) {
            (Some(q), _) => format!(
                "Identification(solved, {} stars, q = [{:.9}, {:.9}, {:.9}, {:.9}])",
                self.matched.len(),
                q[0],
                q[1],
                q[2],
                q[3]
            ),
            (None, reason) => format!(
                "Identification({}: {})",
                self.status,
                reason.as_deref().unwrap_or("")
            ),
        }
    }
}

impl Solver {
    fn frame(
        centroids: &Bound<'_, PyAny>,
        flux: Option<&Bound<'_, PyAny>>,
        prior: Option<(Floats1<'_>, f64)>,
    ) -> PyResult<Frame> {
        let centroids = rows_of::<2>(centroids, "centroids")?;
        let flux = match flux {
            Some(f) => {
                let f = values_of(f)?;
                if f.len() != centroids.len() {
                    return Err(bad(format!(
                        "flux: {} values for {} centroids",
                        f.len(),
                        centroids.len()
                    )));
                }
                Some(f)
            }
            None => None,
        };
        let prior = match prior {
            Some((q, radius_deg)) => {
                if !(radius_deg.is_finite() && radius_deg >= 0.0) {
                    return Err(bad(format!(
                        "prior radius {radius_deg} deg: expected finite and non-negative"
                    )));
                }
                Some(Prior {
                    attitude: rotation::<Icrs, Camera>(
                        vector::<4>(&q, "prior quaternion")?,
                        "prior quaternion",
                    )?,
                    radius_rad: radius_deg * RAD_PER_DEG,
                })
            }
            None => None,
        };
        Ok(Frame {
            centroids,
            flux,
            prior,
        })
    }

    /// Identifies one frame with a solver and scratch lists, every star's sigma times the
    /// pass's factor; a frame identified from four or more verified stars adds its residuals
    /// to `noise`.
    fn run(
        &self,
        solver: &mut boresight_starid::Solver<'_>,
        (measured, scaled): &mut (Vec<MeasuredStar>, Vec<MeasuredStar>),
        frame: &Frame,
        pass: &Pass,
        noise: &mut NoisePool,
        first: Option<&VerifiedTriangle>,
    ) -> Result<PyIdentification, boresight_starid::StarIdError> {
        let magnitude = |i: usize| frame.flux.as_ref().and_then(|f| flux_magnitude(f[i]));
        measured_stars(
            &self.camera,
            frame
                .centroids
                .iter()
                .enumerate()
                .map(|(i, &c)| (c, magnitude(i))),
            self.sigma_px,
            measured,
        );
        // (The first pass's factor is 1: the stars as measured, as `identify` gives them.)
        let stars = if pass.pooled.is_some() {
            scale_sigmas(measured, pass.factor, scaled);
            &*scaled
        } else {
            &*measured
        };
        let start = std::time::Instant::now();
        let id = solver.identify_from(stars, frame.prior.as_ref(), first)?;
        let time_us = start.elapsed().as_secs_f64() * 1e6;
        noise.add(&id);
        Ok(PyIdentification::new(&id, time_us, self.sigma_px, pass))
    }

    /// The first pass: the solver's parameters, the stars as measured.
    fn first_pass(&self) -> Pass {
        Pass {
            params: self.params,
            factor: 1.0,
            pooled: None,
        }
    }

    fn solver(&self) -> PyResult<boresight_starid::Solver<'_>> {
        self.solver_with(self.params).map_err(py_err)
    }

    fn solver_with(
        &self,
        params: SolverParams,
    ) -> Result<boresight_starid::Solver<'_>, boresight_starid::StarIdError> {
        boresight_starid::Solver::new(self.sky.database(), params)
    }
}

#[pymethods]
impl Solver {
    /// A solver for a pinhole camera of `width_px x height_px` pixels whose horizontal
    /// field of view is `fov_deg`, with radial distortion `k1`, `k2` (Brown), the centroid
    /// noise `sigma_px` (one axis, pixels), the relative focal-length uncertainty
    /// `scale_sigma`, and a database of the bundled catalogue to `mag_limit` at
    /// `epoch_year`. Building the database takes about a second.
    #[new]
    #[pyo3(signature = (fov_deg, width_px, height_px, *, mag_limit = 6.5, epoch_year = 2025.0,
                        sigma_px = 0.1, scale_sigma = SolverParams::default().scale_sigma,
                        k1 = 0.0, k2 = 0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        fov_deg: f64,
        width_px: u32,
        height_px: u32,
        mag_limit: f64,
        epoch_year: f64,
        sigma_px: f64,
        scale_sigma: f64,
        k1: f64,
        k2: f64,
    ) -> PyResult<Self> {
        if !(sigma_px.is_finite() && sigma_px > 0.0) {
            return Err(bad(format!(
                "sigma_px {sigma_px}: expected finite and positive"
            )));
        }
        if !(mag_limit.is_finite() && epoch_year.is_finite()) {
            return Err(bad("mag_limit and epoch_year: expected finite numbers"));
        }
        let mut camera = CameraModel::pinhole(width_px, height_px, fov_deg).map_err(py_err)?;
        if k1 != 0.0 || k2 != 0.0 {
            camera = camera.with_distortion(k1, k2).map_err(py_err)?;
        }
        let params = SolverParams {
            scale_sigma,
            ..SolverParams::default()
        };
        let field = FieldOfView::from_focal_px(
            f64::from(camera.width_px()),
            f64::from(camera.height_px()),
            camera.focal_px(),
        )
        .map_err(py_err)?;
        let sky = py
            .detach(|| -> anyhow::Result<IdentificationSky> {
                let catalog = Catalog::bundled()?;
                Ok(IdentificationSky::build(
                    &catalog, epoch_year, mag_limit, field,
                )?)
            })
            .map_err(py_err)?;
        let solver = Self {
            sky,
            camera,
            params,
            sigma_px,
        };
        // The parameters are checked once, here.
        solver.solver()?;
        Ok(solver)
    }

    /// Identifies one frame. `centroids`: shape (n, 2), pixels (x right, y down from the
    /// top-left pixel's corner), brightest first. `flux`: shape (n,), background-subtracted
    /// (any unit), for the magnitude check. `prior`: `(quaternion, radius_deg)`, an ICRS ->
    /// camera attitude (scalar first) trusted to that cone. Returns an `Identification`.
    #[pyo3(signature = (centroids, flux = None, prior = None))]
    fn identify(
        &self,
        py: Python<'_>,
        centroids: Bound<'_, PyAny>,
        flux: Option<Bound<'_, PyAny>>,
        prior: Option<(Floats1<'_>, f64)>,
    ) -> PyResult<PyIdentification> {
        let frame = Self::frame(&centroids, flux.as_ref(), prior)?;
        py.detach(|| {
            let mut solver = self.solver()?;
            self.run(
                &mut solver,
                &mut Default::default(),
                &frame,
                &self.first_pass(),
                &mut NoisePool::new(),
                None,
            )
            .map_err(py_err)
        })
    }

    /// Identifies many frames on every core (or `threads`), the GIL released. `frames`: a
    /// list of (n_i, 2) centroid arrays; `fluxes` and `priors`, when given, lists of the same
    /// length (an entry may be `None`). Returns a list of `Identification`s in order.
    ///
    /// The frames are taken to be one camera's: with `pool_noise` (the default), the residuals
    /// of the frames identified from four or more stars are pooled into the camera's centroid
    /// noise and, when they give at least 100 degrees of freedom, every frame is identified
    /// again with its stars' sigmas times the pool's upper 95 % bound (each result's
    /// `pooled_noise` and `sigma_px` say so; `time_us` counts both passes), as `boresight
    /// identify` does. `pool_noise=False`: each frame at `sigma_px` alone, as `identify`.
    #[pyo3(signature = (frames, fluxes = None, priors = None, threads = None, pool_noise = true))]
    fn identify_many(
        &self,
        py: Python<'_>,
        frames: Vec<Bound<'_, PyAny>>,
        fluxes: Option<Vec<Option<Bound<'_, PyAny>>>>,
        priors: Option<Vec<Option<(Floats1<'_>, f64)>>>,
        threads: Option<usize>,
        pool_noise: bool,
    ) -> PyResult<Py<PyList>> {
        let n = frames.len();
        for (name, len) in [
            ("fluxes", fluxes.as_ref().map(Vec::len)),
            ("priors", priors.as_ref().map(Vec::len)),
        ] {
            if let Some(len) = len.filter(|&l| l != n) {
                return Err(bad(format!("{name}: {len} entries for {n} frames")));
            }
        }
        let mut fluxes = fluxes.map(Vec::into_iter);
        let mut priors = priors.map(Vec::into_iter);
        let mut input = Vec::with_capacity(n);
        for (i, centroids) in frames.iter().enumerate() {
            let flux = fluxes.as_mut().and_then(Iterator::next).flatten();
            let prior = priors.as_mut().and_then(Iterator::next).flatten();
            input.push(
                Self::frame(centroids, flux.as_ref(), prior)
                    .map_err(|e| bad(format!("frame {i}: {}", e.value(py))))?,
            );
        }
        self.solver()?;
        let results = py.detach(|| -> Result<Vec<PyIdentification>, String> {
            // Contiguous chunks, a few per thread, each with one solver and its scratch
            // (`map_init` built a solver per rayon split: with one thread, 1.55x the Rust
            // time per frame against 1.10x for a Python loop of `identify`).
            // Each answer is turned into its result at once (the identification's diagnostics
            // dropped), so that 10,000 frames do not hold 10,000 `Identification`s; its
            // residuals go into the chunk's noise pool first.
            // `first`: the first pass's verified triangles, by frame (empty in the first pass).
            let chunk_results =
                |c: usize,
                 part: &[Frame],
                 chunk: usize,
                 pass: &Pass,
                 first: &[Option<VerifiedTriangle>]| {
                    let mut solver = self
                        .solver_with(pass.params)
                        .map_err(|e| format!("the solver's parameters: {e}"))?;
                    let mut scratch = Default::default();
                    let mut noise = NoisePool::new();
                    let ids = part
                        .iter()
                        .enumerate()
                        .map(|(k, frame)| {
                            let hint = first.get(c * chunk + k).and_then(Option::as_ref);
                            self.run(&mut solver, &mut scratch, frame, pass, &mut noise, hint)
                                .map_err(|e| format!("frame {}: {e}", c * chunk + k))
                        })
                        .collect::<Result<Vec<_>, String>>()?;
                    Ok::<_, String>((ids, noise))
                };
            let parallel = |pass: &Pass,
                            first: &[Option<VerifiedTriangle>]|
             -> Result<(Vec<PyIdentification>, NoisePool), String> {
                let chunk = n.div_ceil(4 * rayon::current_num_threads()).max(1);
                let parts: Vec<(Vec<PyIdentification>, NoisePool)> = input
                    .par_chunks(chunk)
                    .enumerate()
                    .map(|(c, part)| chunk_results(c, part, chunk, pass, first))
                    .collect::<Result<_, String>>()?;
                let mut noise = NoisePool::new();
                let mut ids = Vec::with_capacity(n);
                for (part, pool) in parts {
                    ids.extend(part);
                    noise.merge(&pool);
                }
                Ok((ids, noise))
            };
            let threads_pool = match threads {
                Some(t) if t > 1 => Some(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(t)
                        .build()
                        .map_err(|e| format!("starting {t} threads: {e}"))?,
                ),
                _ => None,
            };
            let run_pass =
                |pass: &Pass, first: &[Option<VerifiedTriangle>]| match (threads, &threads_pool) {
                    (_, Some(workers)) => workers.install(|| parallel(pass, first)),
                    // One thread is this one: no pool to build, no thread to start.
                    (Some(0 | 1), _) => chunk_results(0, &input, n.max(1), pass, first),
                    _ => parallel(pass, first),
                };
            let (first, noise) = run_pass(&self.first_pass(), &[])?;
            let Some(pooled) = pool_noise.then(|| noise.estimate()).flatten() else {
                return Ok(first);
            };
            let triangles: Vec<Option<VerifiedTriangle>> =
                first.iter().map(|id| id.verified).collect();
            let (mut second, _) = run_pass(
                &Pass {
                    params: pooled.second_pass(self.params),
                    factor: pooled.scale,
                    pooled: Some(pooled),
                },
                &triangles,
            )?;
            for (again, once) in second.iter_mut().zip(&first) {
                again.time_us += once.time_us;
            }
            Ok(second)
        });
        let results = results.map_err(bad)?;
        let list = PyList::empty(py);
        for id in results {
            list.append(id)?;
        }
        Ok(list.unbind())
    }

    /// Focal length, pixels.
    #[getter]
    fn focal_px(&self) -> f64 {
        self.camera.focal_px()
    }

    /// The database: stars, pairs, triangles, heap bytes and build time (s).
    fn database_stats(&self) -> (usize, usize, usize, usize, f64) {
        let s = self.sky.database().stats();
        (
            s.stars,
            s.pairs,
            s.triangles,
            s.heap_bytes,
            self.sky.build_seconds(),
        )
    }
}
