//! `boresight.Solver`: star identification of centroid lists (`boresight_starid::Solver`
//! against the bundled catalogue's `IdentificationSky`), one frame or many on every core.

use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyList;
use rayon::prelude::*;

use boresight_catalog::Catalog;
use boresight_detector::{CameraModel, flux_magnitude, measured_stars};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, RAD_PER_DEG};
use boresight_starid::{
    FieldOfView, Identification, IdentificationSky, MeasuredStar, Outcome, Prior, SolverParams,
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
    /// outside it.
    #[pyo3(get)]
    time_us: f64,
}

impl PyIdentification {
    fn new(id: &Identification, time_us: f64) -> Self {
        let mut out = Self {
            time_us,
            status: boresight_cli::identify::status(&id.outcome),
            reason: None,
            quaternion: None,
            covariance: None,
            matched: Vec::new(),
            residual_rms_arcsec: None,
            false_match_probability: None,
            basis: None,
            candidates: 0,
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

    /// Identifies one frame with a solver and a scratch list.
    fn run(
        &self,
        solver: &mut boresight_starid::Solver<'_>,
        measured: &mut Vec<MeasuredStar>,
        frame: &Frame,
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
        let start = std::time::Instant::now();
        let id = solver.identify(measured, frame.prior.as_ref())?;
        let time_us = start.elapsed().as_secs_f64() * 1e6;
        Ok(PyIdentification::new(&id, time_us))
    }

    fn solver(&self) -> PyResult<boresight_starid::Solver<'_>> {
        boresight_starid::Solver::new(self.sky.database(), self.params).map_err(py_err)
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
            self.run(&mut solver, &mut Vec::new(), &frame)
                .map_err(py_err)
        })
    }

    /// Identifies many frames on every core (or `threads`), the GIL released. `frames`: a
    /// list of (n_i, 2) centroid arrays; `fluxes` and `priors`, when given, lists of the same
    /// length (an entry may be `None`). Returns a list of `Identification`s in order.
    #[pyo3(signature = (frames, fluxes = None, priors = None, threads = None))]
    fn identify_many(
        &self,
        py: Python<'_>,
        frames: Vec<Bound<'_, PyAny>>,
        fluxes: Option<Vec<Option<Bound<'_, PyAny>>>>,
        priors: Option<Vec<Option<(Floats1<'_>, f64)>>>,
        threads: Option<usize>,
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
            // dropped), so that 10,000 frames do not hold 10,000 `Identification`s.
            let chunk_results = |c: usize, part: &[Frame], chunk: usize| {
                let mut solver = self
                    .solver()
                    .map_err(|_| "the solver's parameters".to_owned())?;
                let mut measured = Vec::new();
                part.iter()
                    .enumerate()
                    .map(|(k, frame)| {
                        self.run(&mut solver, &mut measured, frame)
                            .map_err(|e| format!("frame {}: {e}", c * chunk + k))
                    })
                    .collect::<Result<Vec<_>, String>>()
            };
            let work = || -> Result<Vec<PyIdentification>, String> {
                let chunk = n.div_ceil(4 * rayon::current_num_threads()).max(1);
                let parts: Vec<Vec<PyIdentification>> = input
                    .par_chunks(chunk)
                    .enumerate()
                    .map(|(c, part)| chunk_results(c, part, chunk))
                    .collect::<Result<_, String>>()?;
                Ok(parts.into_iter().flatten().collect())
            };
            match threads {
                None => work(),
                // One thread is this one: no pool to build, no thread to start.
                Some(0 | 1) => chunk_results(0, &input, n.max(1)),
                Some(t) => rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .map_err(|e| format!("starting {t} threads: {e}"))?
                    .install(work),
            }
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
