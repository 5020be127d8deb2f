//! `boresight.Calibration`: calibrate (`boresight_telemetry::calibrate`), predict
//! (`boresight_telemetry::predict`) and the calibration file (`Calibration::to_json`,
//! `parse_any`) from Python.
//!
//! Arrays are written as the telemetry CSV they stand for and read by the telemetry reader
//! (`read_telemetry`), so that they get the command line's checks (quaternion norms, encoder
//! ranges, duplicate frames, ...) and its messages: an error names `<arrays>` and the line
//! `row + 2` (the header is line 1). Rust's float formatting round-trips, so nothing is lost.

use std::fmt::Write as _;
use std::path::PathBuf;

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use boresight_telemetry::calibrate::{CalibrateParams, FrameFit, calibrate, model_terms};
use boresight_telemetry::calibration::{Calibration as CalibrationFile, ModelKind};
use boresight_telemetry::predict::predict;
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{Telemetry, read_telemetry};

use crate::convert::{Floats1, Floats2, array1, array2, rows};
use crate::error::{bad, py_err};

/// The source name of telemetry given as arrays.
const ARRAYS: &str = "<arrays>";

/// A system file read from `path`, with its name.
pub(crate) fn read_system(path: &PathBuf) -> PyResult<(System, String)> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("reading {name}: {e}")))?;
    Ok((System::parse(&text, &name).map_err(py_err)?, name))
}

/// Per-row tracker and camera sigmas (x, y, roll), arcsec.
type RowSigmas<'a> = (&'a [[f64; 3]], &'a [[f64; 3]]);

/// The telemetry CSV of arrays: `tracker` (n, 4) and `camera` (n, 4) scalar-first
/// quaternions (a camera row of NaN: no camera solution), `encoders` (n, 2) degrees (outer,
/// inner), `time_s` and `frame_id` (default: the row index).
fn telemetry_csv(
    tracker: &[[f64; 4]],
    encoders: &[[f64; 2]],
    camera: Option<&[[f64; 4]]>,
    time_s: Option<&[f64]>,
    frame_id: Option<&[i64]>,
    sigmas: Option<RowSigmas<'_>>,
) -> PyResult<String> {
    let n = tracker.len();
    let lengths = [
        ("encoders", Some(encoders.len())),
        ("camera", camera.map(<[_]>::len)),
        ("time_s", time_s.map(<[_]>::len)),
        ("frame_id", frame_id.map(<[_]>::len)),
        ("tracker_sigma_arcsec", sigmas.map(|s| s.0.len())),
        ("camera_sigma_arcsec", sigmas.map(|s| s.1.len())),
    ];
    for (name, len) in lengths {
        if let Some(len) = len.filter(|&l| l != n) {
            return Err(bad(format!("{name}: {len} rows for {n} tracker rows")));
        }
    }
    let mut text = String::with_capacity(n * 200 + 200);
    text.push_str(
        "time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,\
         camera_qw,camera_qx,camera_qy,camera_qz",
    );
    if sigmas.is_some() {
        text.push_str(
            ",tracker_sigma_x_arcsec,tracker_sigma_y_arcsec,tracker_sigma_roll_arcsec,\
             camera_sigma_x_arcsec,camera_sigma_y_arcsec,camera_sigma_roll_arcsec",
        );
    }
    text.push('\n');
    for i in 0..n {
        let t = time_s.map_or(i as f64, |t| t[i]);
        let id = frame_id.map_or(i as i64, |f| f[i]);
        let q = tracker[i];
        let e = encoders[i];
        let _ = write!(
            text,
            "{t:?},{id},{:?},{:?},{:?},{:?},{:?},{:?}",
            q[0], q[1], q[2], q[3], e[0], e[1]
        );
        match camera
            .map(|c| c[i])
            .filter(|c| !c.iter().all(|v| v.is_nan()))
        {
            Some(c) => {
                let _ = write!(text, ",{:?},{:?},{:?},{:?}", c[0], c[1], c[2], c[3]);
            }
            None => text.push_str(",,,,"),
        }
        if let Some((tracker_sigma, camera_sigma)) = sigmas {
            for v in tracker_sigma[i].iter().chain(&camera_sigma[i]) {
                let _ = write!(text, ",{v:?}");
            }
        }
        text.push('\n');
    }
    Ok(text)
}

/// Telemetry given as arrays, read by the telemetry reader.
fn arrays_telemetry(
    system: &System,
    tracker: &Floats2<'_>,
    encoders: &Floats2<'_>,
    camera: Option<&Floats2<'_>>,
    time_s: Option<&Floats1<'_>>,
    frame_id: Option<Vec<i64>>,
    sigmas: Option<(&Floats2<'_>, &Floats2<'_>)>,
) -> PyResult<Telemetry> {
    let camera = camera.map(|c| rows::<4>(c, "camera")).transpose()?;
    let sigmas = sigmas
        .map(|(t, c)| -> PyResult<_> {
            Ok((
                rows::<3>(t, "tracker_sigma_arcsec")?,
                rows::<3>(c, "camera_sigma_arcsec")?,
            ))
        })
        .transpose()?;
    let time_s = time_s.map(|t| t.as_array().to_vec());
    let text = telemetry_csv(
        &rows::<4>(tracker, "tracker")?,
        &rows::<2>(encoders, "encoders")?,
        camera.as_deref(),
        time_s.as_deref(),
        frame_id.as_deref(),
        sigmas.as_ref().map(|(t, c)| (&t[..], &c[..])),
    )?;
    read_telemetry(text.as_bytes(), ARRAYS, system, false).map_err(py_err)
}

/// A calibration: the model's parameters with their covariance, the frames' residuals, and
/// the calibration file the command line writes (`calibration.json`, `calibration.ron`).
#[pyclass(frozen, module = "boresight")]
#[derive(Debug)]
pub(crate) struct Calibration {
    calibration: CalibrationFile,
    /// The system file, when known (`fit`, or given to `from_json`): `predict` needs it.
    system: Option<(System, String)>,
    /// The frames' residuals, for a calibration fitted here.
    frames: Vec<FrameFit>,
}

impl Calibration {
    fn fit_telemetry(
        py: Python<'_>,
        system: (System, String),
        telemetry: &Telemetry,
        name: &str,
        model: &str,
        terms: Vec<String>,
    ) -> PyResult<Self> {
        let kind = ModelKind::from_cli_name(model).ok_or_else(|| {
            bad(format!(
                "model {model:?}: expected full, two-angle or paper"
            ))
        })?;
        let mut params = CalibrateParams::new(kind);
        if !terms.is_empty() {
            if kind != ModelKind::Full {
                return Err(bad(format!(
                    "terms: only the full model has optional terms (model {model})"
                )));
            }
            params.full.terms =
                model_terms(&terms, &system.0).map_err(|e| bad(format!("terms: {e}")))?;
        }
        let run = py
            .detach(|| calibrate(&system.0, telemetry, name, &params))
            .map_err(py_err)?;
        Ok(Self {
            calibration: run.calibration,
            system: Some(system),
            frames: run.frames,
        })
    }
}

#[pymethods]
impl Calibration {
    /// Calibrates `model` (`full`, `two-angle` or `paper`) on telemetry given as arrays:
    /// `tracker` (n, 4) ICRS -> star-tracker quaternions, scalar first; `encoders` (n, 2)
    /// outer and inner angles, degrees; `camera` (n, 4) ICRS -> camera quaternions (a row of
    /// NaN: no camera solution); `time_s`, `frame_id` (default the row index). `system` is
    /// the system file's path. `terms`: the full model's optional terms (`encoder-scale`,
    /// `once-per-rev`, `breathing`, ...). `tracker_sigma_arcsec`, `camera_sigma_arcsec`:
    /// (n, 3) per-row sigmas (x, y, roll), arcsec, both or neither (default: the system
    /// file's). Errors name `<arrays>` and the line `row + 2`.
    #[staticmethod]
    #[pyo3(signature = (system, tracker, encoders, camera, model = "full", *, time_s = None,
                        frame_id = None, terms = Vec::new(), tracker_sigma_arcsec = None,
                        camera_sigma_arcsec = None))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        py: Python<'_>,
        system: PathBuf,
        tracker: Floats2<'_>,
        encoders: Floats2<'_>,
        camera: Floats2<'_>,
        model: &str,
        time_s: Option<Floats1<'_>>,
        frame_id: Option<Vec<i64>>,
        terms: Vec<String>,
        tracker_sigma_arcsec: Option<Floats2<'_>>,
        camera_sigma_arcsec: Option<Floats2<'_>>,
    ) -> PyResult<Self> {
        let system = read_system(&system)?;
        let sigmas = match (&tracker_sigma_arcsec, &camera_sigma_arcsec) {
            (Some(t), Some(c)) => Some((t, c)),
            (None, None) => None,
            _ => {
                return Err(bad(
                    "tracker_sigma_arcsec and camera_sigma_arcsec: give both or neither",
                ));
            }
        };
        let telemetry = arrays_telemetry(
            &system.0,
            &tracker,
            &encoders,
            Some(&camera),
            time_s.as_ref(),
            frame_id,
            sigmas,
        )?;
        Self::fit_telemetry(py, system, &telemetry, ARRAYS, model, terms)
    }

    /// Calibrates `model` on a telemetry CSV file (the command line's `--telemetry`).
    #[staticmethod]
    #[pyo3(signature = (system, telemetry, model = "full", *, terms = Vec::new()))]
    fn fit_file(
        py: Python<'_>,
        system: PathBuf,
        telemetry: PathBuf,
        model: &str,
        terms: Vec<String>,
    ) -> PyResult<Self> {
        let system = read_system(&system)?;
        let name = telemetry.display().to_string();
        let file =
            std::fs::File::open(&telemetry).map_err(|e| bad(format!("opening {name}: {e}")))?;
        let rows = read_telemetry(std::io::BufReader::new(file), &name, &system.0, false)
            .map_err(py_err)?;
        Self::fit_telemetry(py, system, &rows, &name, model, terms)
    }

    /// Calibrates `model` on telemetry CSV text (what `fit` does with a pandas DataFrame:
    /// `DataFrame.to_csv(index=False)`); `source_name` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (system, text, model = "full", *, source_name = "<dataframe>",
                        terms = Vec::new()))]
    fn fit_csv_text(
        py: Python<'_>,
        system: PathBuf,
        text: &str,
        model: &str,
        source_name: &str,
        terms: Vec<String>,
    ) -> PyResult<Self> {
        let system = read_system(&system)?;
        let rows =
            read_telemetry(text.as_bytes(), source_name, &system.0, false).map_err(py_err)?;
        Self::fit_telemetry(py, system, &rows, source_name, model, terms)
    }

    /// A calibration file's text (JSON or RON, as the command line writes them), checked as
    /// `boresight predict` checks it; `system` (a path) is needed for `predict`.
    #[staticmethod]
    #[pyo3(signature = (text, system = None, *, source_name = "<json>"))]
    fn from_json(text: &str, system: Option<PathBuf>, source_name: &str) -> PyResult<Self> {
        let calibration = CalibrationFile::parse_any(text, source_name).map_err(py_err)?;
        Ok(Self {
            calibration,
            system: system.as_ref().map(read_system).transpose()?,
            frames: Vec::new(),
        })
    }

    /// A calibration file (`calibration.json` or `calibration.ron`) read from `path`.
    #[staticmethod]
    #[pyo3(signature = (path, system = None))]
    fn from_file(path: PathBuf, system: Option<PathBuf>) -> PyResult<Self> {
        let name = path.display().to_string();
        let text =
            std::fs::read_to_string(&path).map_err(|e| bad(format!("reading {name}: {e}")))?;
        Self::from_json(&text, system, &name)
    }

    /// The calibration file as JSON, byte for byte what `boresight calibrate` writes in
    /// `calibration.json`.
    fn to_json(&self) -> String {
        self.calibration.to_json()
    }

    /// The calibration file as RON (`calibration.ron`).
    fn to_ron(&self) -> String {
        self.calibration.to_ron()
    }

    /// The model: `full`, `two-angle` or `paper`.
    #[getter]
    fn model(&self) -> &'static str {
        self.calibration.file.model.cli_name()
    }

    /// The estimated parameters, arcsec, by name (in the file's order).
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for p in &self.calibration.file.parameters {
            out.set_item(&p.name, p.value_arcsec)?;
        }
        Ok(out)
    }

    /// The parameters' 1-sigma, arcsec, by name (`None` for one the poses do not determine).
    #[getter]
    fn sigmas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for p in &self.calibration.file.parameters {
            out.set_item(&p.name, p.sigma_arcsec)?;
        }
        Ok(out)
    }

    /// The parameters' covariance, arcsec^2, in the order of `parameters`, from their sigmas
    /// and correlations; `None` when some parameter is not determined.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let f = &self.calibration.file;
        let sigmas: Option<Vec<f64>> = f.parameters.iter().map(|p| p.sigma_arcsec).collect();
        let (Some(sigmas), Some(corr)) = (sigmas, f.correlations.as_ref()) else {
            return Ok(None);
        };
        let n = sigmas.len();
        let mut flat = Vec::with_capacity(n * n);
        for (i, row) in corr.iter().enumerate() {
            for (j, r) in row.iter().enumerate() {
                flat.push(r * sigmas[i] * sigmas[j]);
            }
        }
        let array = numpy::ndarray::Array2::from_shape_vec((n, n), flat).map_err(py_err)?;
        Ok(Some(numpy::IntoPyArray::into_pyarray(array, py)))
    }

    /// Residual statistics: `rms_arcsec` (x, y, roll), `boresight_rms_arcsec`,
    /// `boresight_max_arcsec`, `variance_factor`, and the frame counts `rows`,
    /// `with_camera`, `used`, `rejected`.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = &self.calibration.file;
        let out = PyDict::new(py);
        let r = &f.residuals;
        out.set_item("rms_arcsec", r.rms_arcsec)?;
        out.set_item("boresight_rms_arcsec", r.boresight_rms_arcsec)?;
        out.set_item("boresight_max_arcsec", r.boresight_max_arcsec)?;
        out.set_item("variance_factor", r.variance_factor)?;
        out.set_item("rows", f.frames.rows)?;
        out.set_item("with_camera", f.frames.with_camera)?;
        out.set_item("used", f.frames.used)?;
        out.set_item("rejected", f.frames.rejected_count())?;
        out.set_item(
            "observable",
            format!("{:?}", f.observability.verdict).to_lowercase(),
        )?;
        Ok(out)
    }

    /// The frames' residuals of a calibration fitted here (empty for one read from a file),
    /// as a dict of NumPy arrays: `frame_id`, `time_s`, `outer_deg`, `inner_deg`,
    /// `residual_arcsec` (n, 3: camera x, y, roll), `weight`.
    #[getter]
    fn residuals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = &self.frames;
        let out = PyDict::new(py);
        out.set_item(
            "frame_id",
            array1(py, f.iter().map(|r| r.frame_id as i64).collect()),
        )?;
        out.set_item("time_s", array1(py, f.iter().map(|r| r.time_s).collect()))?;
        out.set_item(
            "outer_deg",
            array1(py, f.iter().map(|r| r.outer_deg).collect()),
        )?;
        out.set_item(
            "inner_deg",
            array1(py, f.iter().map(|r| r.inner_deg).collect()),
        )?;
        let res: Vec<[f64; 3]> = f.iter().map(|r| r.residual_arcsec).collect();
        out.set_item("residual_arcsec", array2(py, &res)?)?;
        out.set_item("weight", array1(py, f.iter().map(|r| r.weight).collect()))?;
        Ok(out)
    }

    /// Predicts the camera attitude at poses: `tracker` (n, 4) scalar-first quaternions,
    /// `encoders` (n, 2) degrees, `time_s` (n,) for a model with time terms. Returns a dict:
    /// `quaternion` (n, 4) ICRS -> camera, scalar first; `boresight_sigma_arcsec` and
    /// `roll_sigma_arcsec` (n,), NaN where unknown; `outside_range_deg` (n,), how far each
    /// pose lies beyond the calibrated gimbal range (0 inside, NaN when the calibration has
    /// no range: an older file). Needs the system file (`fit`, or
    /// `system=` when reading a file; `boresight predict` checks the mounts the same way).
    #[pyo3(signature = (tracker, encoders, time_s = None))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        tracker: Floats2<'py>,
        encoders: Floats2<'py>,
        time_s: Option<Floats1<'py>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let Some((system, system_name)) = &self.system else {
            return Err(bad(
                "predict needs the system file: read the calibration with system=PATH",
            ));
        };
        let telemetry = arrays_telemetry(
            system,
            &tracker,
            &encoders,
            None,
            time_s.as_ref(),
            None,
            None,
        )?;
        let predictions = py
            .detach(|| {
                predict(
                    &self.calibration,
                    "<calibration>",
                    system,
                    system_name,
                    &telemetry.rows,
                )
            })
            .map_err(py_err)?;
        let q: Vec<[f64; 4]> = predictions.iter().map(|p| p.camera.to_wxyz()).collect();
        let out = PyDict::new(py);
        out.set_item("quaternion", array2(py, &q)?)?;
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        out.set_item(
            "boresight_sigma_arcsec",
            array1(
                py,
                predictions
                    .iter()
                    .map(|p| nan(p.boresight_sigma_arcsec))
                    .collect(),
            ),
        )?;
        out.set_item(
            "roll_sigma_arcsec",
            array1(
                py,
                predictions
                    .iter()
                    .map(|p| nan(p.roll_sigma_arcsec))
                    .collect(),
            ),
        )?;
        out.set_item(
            "outside_range_deg",
            array1(
                py,
                predictions
                    .iter()
                    .map(|p| nan(p.outside_range_deg))
                    .collect(),
            ),
        )?;
        Ok(out)
    }

    /// The gimbal angles the calibration saw (its used frames), degrees, as
    /// `{"outer_deg": (from, to), "inner_deg": (from, to)}`; `None` for a file written before
    /// it was recorded. `predict` gives each pose's distance beyond it (`outside_range_deg`).
    #[getter]
    fn gimbal_range<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(r) = &self.calibration.file.gimbal_range else {
            return Ok(None);
        };
        let out = PyDict::new(py);
        out.set_item("outer_deg", r.outer_deg)?;
        out.set_item("inner_deg", r.inner_deg)?;
        Ok(Some(out))
    }

    fn __repr__(&self) -> String {
        let f = &self.calibration.file;
        let params: Vec<String> = f
            .parameters
            .iter()
            .map(|p| format!("{} {:.3}", p.name, p.value_arcsec))
            .collect();
        format!(
            "Calibration({}, {} frames used, boresight RMS {:.3} arcsec; arcsec: {})",
            f.model.cli_name(),
            f.frames.used,
            f.residuals.boresight_rms_arcsec,
            params.join(", ")
        )
    }
}
