//! `boresight.solve_image`: plate solving of one image (`boresight_plate`), with the FITS WCS
//! header of the fitted plate (`boresight_plate::WcsHeader`, the command line's `--wcs` file).

use std::io::Read;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use numpy::{PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use boresight_catalog::Catalog;
use boresight_detector::{GreyImage, MAX_DECODE_BYTES};
use boresight_plate::{
    FovSearch, PlateFit, PlateParams, PlateSky, PlateSolution, PlateSolver, WcsHeader, WcsValue,
};

use crate::convert::array1;
use crate::error::{bad, py_err};

/// The last sky built, kept for the next solve with the same parameters and epoch (building
/// one takes a second or more).
static SKY: Mutex<Option<(PlateParams, f64, Arc<PlateSky>)>> = Mutex::new(None);

fn sky(params: PlateParams, epoch_year: f64) -> anyhow::Result<Arc<PlateSky>> {
    let mut cached = SKY
        .lock()
        .map_err(|_| anyhow::anyhow!("the sky cache was poisoned"))?;
    if let Some((p, e, sky)) = cached.as_ref() {
        #[allow(clippy::float_cmp)]
        if *p == params && *e == epoch_year {
            return Ok(Arc::clone(sky));
        }
    }
    let catalog = Catalog::bundled()?.propagate_to(epoch_year);
    let sky = Arc::new(PlateSky::new(&catalog, params)?);
    *cached = Some((params, epoch_year, Arc::clone(&sky)));
    Ok(sky)
}

/// The image of a path (PNG or TIFF, read to the decoder's bound) or of a 2-D integer array.
fn image(source: &Bound<'_, PyAny>) -> PyResult<(GreyImage, String)> {
    if let Ok(path) = source.extract::<PathBuf>() {
        let name = path.display().to_string();
        let file = std::fs::File::open(&path).map_err(|e| bad(format!("opening {name}: {e}")))?;
        let limit = MAX_DECODE_BYTES + (16 << 20);
        let mut bytes = Vec::new();
        file.take(limit + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| bad(format!("reading {name}: {e}")))?;
        if bytes.len() as u64 > limit {
            return Err(bad(format!(
                "{name}: image larger than {} MiB: refused",
                limit >> 20
            )));
        }
        let image = GreyImage::decode(&bytes, &name).map_err(py_err)?;
        return Ok((image, name));
    }
    let array = source
        .cast::<PyArray2<u16>>()
        .ok()
        .map(|a| (a.clone(), 16))
        .or_else(|| {
            source
                .cast::<PyArray2<u8>>()
                .ok()
                .and_then(|a| a.cast_array::<u16>(false).ok().map(|a| (a, 8)))
        });
    let Some((array, bit_depth)) = array else {
        return Err(bad(
            "image: expected a path or a 2-D uint8 or uint16 array (rows top to bottom)",
        ));
    };
    let shape = array.shape().to_vec();
    let pixels: Vec<u16> = array.readonly().as_array().iter().copied().collect();
    let (height, width) = (shape[0], shape[1]);
    let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(bad(format!("image: shape {shape:?} too large")));
    };
    let image = GreyImage::from_pixels(w, h, bit_depth, pixels).map_err(py_err)?;
    Ok((image, "<array>".to_owned()))
}

/// The result of a plate solve.
#[pyclass(frozen, module = "boresight")]
#[derive(Debug)]
pub(crate) struct PlateResult {
    solution: PlateSolution,
    width_px: u32,
    height_px: u32,
    /// The image's name (its path, or `<array>`).
    #[pyo3(get)]
    image: String,
}

impl PlateResult {
    fn fit(&self) -> Option<&PlateFit> {
        self.solution.fit.as_ref()
    }
}

#[pymethods]
impl PlateResult {
    /// `solved`, `too_few_stars`, `no_match` or `ambiguous`.
    #[getter]
    fn status(&self) -> &'static str {
        self.solution.status.as_str()
    }

    /// Whether the image was solved.
    #[getter]
    fn solved(&self) -> bool {
        self.fit().is_some()
    }

    /// ICRS -> camera attitude, scalar first, shape (4,); `None` when not solved.
    #[getter]
    fn quaternion<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.fit()
            .map(|f| array1(py, f.attitude.to_wxyz().to_vec()))
    }

    /// RA and Dec of the image centre, degrees; `None` when not solved.
    #[getter]
    fn centre_deg(&self) -> Option<(f64, f64)> {
        self.fit().map(|f| (f.centre_ra_deg, f.centre_dec_deg))
    }

    /// The fitted horizontal field of view, degrees.
    #[getter]
    fn fov_deg(&self) -> Option<f64> {
        self.fit().map(|f| f.fov_deg)
    }

    /// The fitted focal length, pixels.
    #[getter]
    fn focal_px(&self) -> Option<f64> {
        self.fit().map(|f| f.focal_px)
    }

    /// RMS of the match residuals, arcsec.
    #[getter]
    fn residual_rms_arcsec(&self) -> Option<f64> {
        self.fit().map(|f| f.residual_rms_arcsec)
    }

    /// Centroids found in the image.
    #[getter]
    fn centroids(&self) -> usize {
        self.solution.centroids
    }

    /// Image width and height, pixels.
    #[getter]
    fn shape_px(&self) -> (u32, u32) {
        (self.width_px, self.height_px)
    }

    /// The matched stars as a dict of NumPy arrays: `hip`, `v_mag`, `x`, `y` (pixels),
    /// `residual_arcsec`; empty arrays when not solved.
    #[getter]
    fn matched<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.fit().map_or(&[][..], |f| &f.matched[..]);
        let out = PyDict::new(py);
        out.set_item(
            "hip",
            array1(py, m.iter().map(|s| i64::from(s.hip)).collect()),
        )?;
        out.set_item("v_mag", array1(py, m.iter().map(|s| s.v_mag).collect()))?;
        out.set_item("x", array1(py, m.iter().map(|s| s.x).collect()))?;
        out.set_item("y", array1(py, m.iter().map(|s| s.y).collect()))?;
        out.set_item(
            "residual_arcsec",
            array1(py, m.iter().map(|s| s.residual_arcsec).collect()),
        )?;
        Ok(out)
    }

    /// The FITS WCS header of the solution as a dict (`None` when not solved): the header
    /// `boresight solve-image --wcs` writes (`boresight_plate::WcsHeader`: gnomonic, with SIP
    /// distortion terms when the fitted lens has radial distortion; `CRPIX` the fitted
    /// principal point in FITS pixels, i.e. our pixel coordinate + 0.5 with rows from the top
    /// as stored), less that file's own structure keywords (`SIMPLE`, `BITPIX`, `EXTEND`),
    /// with `NAXIS = 2` and the image size as `NAXIS1`, `NAXIS2`.
    /// `astropy.wcs.WCS(result.wcs)` reads it.
    #[getter]
    fn wcs<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(fit) = self.fit() else {
            return Ok(None);
        };
        let out = PyDict::new(py);
        let header = WcsHeader::new(&fit.attitude, &fit.camera);
        for (key, value) in header.keywords() {
            match (key.as_str(), value) {
                ("SIMPLE" | "BITPIX" | "EXTEND", _) => {}
                ("NAXIS", _) => {
                    out.set_item("NAXIS", 2)?;
                    out.set_item("NAXIS1", self.width_px)?;
                    out.set_item("NAXIS2", self.height_px)?;
                }
                (_, WcsValue::Logical(v)) => out.set_item(key, *v)?,
                (_, WcsValue::Int(v)) => out.set_item(key, *v)?,
                (_, WcsValue::Real(v)) => out.set_item(key, *v)?,
                (_, WcsValue::Text(v)) => out.set_item(key, v)?,
            }
        }
        Ok(Some(out))
    }

    /// Where the WCS comes from: `plate-fit` (the fitted attitude and lens, as the command
    /// line's `--wcs` file).
    #[getter]
    fn wcs_source(&self) -> &'static str {
        "plate-fit"
    }

    fn __repr__(&self) -> String {
        match self.fit() {
            Some(f) => format!(
                "PlateResult(solved, centre ({:.5}, {:.5}) deg, fov {:.4} deg, {} stars, {:.2} arcsec RMS)",
                f.centre_ra_deg,
                f.centre_dec_deg,
                f.fov_deg,
                f.matched.len(),
                f.residual_rms_arcsec
            ),
            None => format!("PlateResult({})", self.status()),
        }
    }
}

/// Plate-solves one image: `image` a path to an 8- or 16-bit greyscale PNG or TIFF, or a 2-D
/// uint8/uint16 array (rows from the top). With `fov_deg` (horizontal field, degrees) the
/// fields within `fov_tolerance` of it are searched, else `fov_min_deg` to `fov_max_deg`.
/// Returns a `PlateResult`; its `wcs` is the FITS header as a dict.
#[pyfunction]
#[pyo3(signature = (image, fov_deg = None, *, fov_tolerance = 0.1, fov_min_deg = 5.0,
                    fov_max_deg = 20.0, epoch_year = 2025.0, mag_limit = 6.5,
                    match_mag_limit = 7.5, sigma_px = 0.15))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_image(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    fov_deg: Option<f64>,
    fov_tolerance: f64,
    fov_min_deg: f64,
    fov_max_deg: f64,
    epoch_year: f64,
    mag_limit: f64,
    match_mag_limit: f64,
    sigma_px: f64,
) -> PyResult<PlateResult> {
    let (image, name) = self::image(image)?;
    let fov = match fov_deg {
        Some(f) => {
            if !(fov_tolerance.is_finite() && (0.0..=1.0).contains(&fov_tolerance)) {
                return Err(bad(format!(
                    "fov_tolerance {fov_tolerance}: expected a relative tolerance from 0 to 1"
                )));
            }
            FovSearch::around(f, fov_tolerance)
        }
        None => FovSearch {
            nominal_deg: (fov_min_deg * fov_max_deg).sqrt(),
            min_deg: fov_min_deg,
            max_deg: fov_max_deg,
        },
    };
    if !epoch_year.is_finite() {
        return Err(bad(format!(
            "epoch_year {epoch_year}: expected a finite year"
        )));
    }
    let mut params = PlateParams::new(image.width(), image.height(), fov);
    params.id_mag_limit = mag_limit;
    params.match_mag_limit = match_mag_limit;
    params.sigma_px = sigma_px;
    let solution = py
        .detach(|| -> anyhow::Result<PlateSolution> {
            let sky = sky(params, epoch_year)?;
            let mut solver = PlateSolver::new(&sky)?;
            Ok(solver.solve_image(&image, &name)?)
        })
        .map_err(py_err)?;
    Ok(PlateResult {
        solution,
        width_px: image.width(),
        height_px: image.height(),
        image: name,
    })
}
