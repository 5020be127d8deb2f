//! `boresight.Catalog`: the bundled Hipparcos catalogue (`boresight_catalog::Catalog`) and
//! its cone search (`StarIndex::cone`).

use std::sync::{Arc, OnceLock};

use pyo3::prelude::*;
use pyo3::types::PyDict;

use boresight_catalog::{Star, StarIndex};
use boresight_frames::{Icrs, RAD_PER_DEG, UnitVector};

use crate::convert::array1;
use crate::error::{bad, py_err};

/// A star catalogue at one epoch: the bundled Hipparcos catalogue (to V 7.5), optionally
/// filtered by magnitude or propagated to another epoch.
#[pyclass(frozen, module = "boresight")]
#[derive(Debug)]
pub(crate) struct Catalog {
    inner: Arc<boresight_catalog::Catalog>,
    index: OnceLock<StarIndex>,
}

impl Catalog {
    fn wrap(inner: boresight_catalog::Catalog) -> Self {
        Self {
            inner: Arc::new(inner),
            index: OnceLock::new(),
        }
    }

    /// The k-d tree of every star, built on the first search.
    fn index(&self) -> &StarIndex {
        self.index
            .get_or_init(|| StarIndex::new(&self.inner, f64::INFINITY))
    }
}

/// Columns of stars as NumPy arrays: `hip`, `ra_deg`, `dec_deg`, `v_mag`.
fn columns<'py, 'a>(
    py: Python<'py>,
    stars: impl Iterator<Item = &'a Star>,
) -> PyResult<Bound<'py, PyDict>> {
    let (mut hip, mut ra, mut dec, mut v) = (vec![], vec![], vec![], vec![]);
    for s in stars {
        let (r, d) = s.ra_dec_deg();
        hip.push(i64::from(s.hip));
        ra.push(r);
        dec.push(d);
        v.push(s.v_mag);
    }
    let out = PyDict::new(py);
    out.set_item("hip", array1(py, hip))?;
    out.set_item("ra_deg", array1(py, ra))?;
    out.set_item("dec_deg", array1(py, dec))?;
    out.set_item("v_mag", array1(py, v))?;
    Ok(out)
}

#[pymethods]
impl Catalog {
    /// The bundled Hipparcos catalogue (epoch J1991.25, to V 7.5).
    #[staticmethod]
    fn bundled() -> PyResult<Self> {
        Ok(Self::wrap(
            boresight_catalog::Catalog::bundled().map_err(py_err)?,
        ))
    }

    /// Number of stars.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Catalog({} stars, epoch J{})",
            self.inner.len(),
            self.inner.epoch_year()
        )
    }

    /// Epoch of the positions, Julian year.
    #[getter]
    fn epoch_year(&self) -> f64 {
        self.inner.epoch_year()
    }

    /// The stars with V magnitude at most `max_v`.
    fn filter_magnitude(&self, max_v: f64) -> Self {
        Self::wrap(self.inner.filter_magnitude(max_v))
    }

    /// The catalogue propagated to `epoch_year` (Julian year) by its proper motions.
    fn propagate_to(&self, epoch_year: f64) -> PyResult<Self> {
        if !epoch_year.is_finite() {
            return Err(bad(format!(
                "epoch_year {epoch_year}: expected a finite year"
            )));
        }
        Ok(Self::wrap(self.inner.propagate_to(epoch_year)))
    }

    /// Every star, as a dict of NumPy arrays `hip`, `ra_deg`, `dec_deg`, `v_mag`.
    fn stars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        columns(py, self.inner.stars().iter())
    }

    /// The stars within `radius_deg` of (`ra_deg`, `dec_deg`) with V at most `max_v`,
    /// brightest first, as a dict of NumPy arrays `hip`, `ra_deg`, `dec_deg`, `v_mag`.
    #[pyo3(signature = (ra_deg, dec_deg, radius_deg, max_v = f64::INFINITY))]
    fn cone<'py>(
        &self,
        py: Python<'py>,
        ra_deg: f64,
        dec_deg: f64,
        radius_deg: f64,
        max_v: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !(ra_deg.is_finite() && dec_deg.is_finite() && (-90.0..=90.0).contains(&dec_deg)) {
            return Err(bad(format!(
                "centre ({ra_deg}, {dec_deg}) deg: expected a finite RA and a declination in \
                 [-90, 90]"
            )));
        }
        if !(radius_deg.is_finite() && (0.0..=180.0).contains(&radius_deg)) {
            return Err(bad(format!(
                "radius_deg {radius_deg}: expected 0 to 180 degrees"
            )));
        }
        let centre = UnitVector::<Icrs>::from_lon_lat(ra_deg * RAD_PER_DEG, dec_deg * RAD_PER_DEG);
        let index = py.detach(|| self.index());
        let found = index.cone(&centre, radius_deg * RAD_PER_DEG);
        columns(
            py,
            found
                .iter()
                .map(|&i| &index.stars()[i])
                .filter(|s| s.v_mag <= max_v),
        )
    }
}
