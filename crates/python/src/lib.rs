//! The `boresight` Python module's native part (`boresight._boresight`): the library's
//! catalogue, identification, plate solving, calibration and campaigns with NumPy arrays in
//! and out. A binding layer only: every computation is a library crate's (or, for the
//! campaign, the command's own `boresight_cli::campaign::run`); this crate converts arrays,
//! releases the GIL around the work and turns errors into `BoresightError`.
//! `python/boresight/__init__.py` re-exports it and adds the pandas conversions;
//! `python/boresight/__init__.pyi` holds the type stubs.

use pyo3::prelude::*;

mod calibration;
mod campaign;
mod catalog;
mod convert;
mod error;
mod plate;
mod solver;

#[pymodule]
fn _boresight(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("BoresightError", m.py().get_type::<error::BoresightError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<catalog::Catalog>()?;
    m.add_class::<solver::Solver>()?;
    m.add_class::<solver::PyIdentification>()?;
    m.add_class::<solver::PyPooledNoise>()?;
    m.add_class::<plate::PlateResult>()?;
    m.add_function(wrap_pyfunction!(plate::solve_image, m)?)?;
    m.add_class::<calibration::Calibration>()?;
    m.add_function(wrap_pyfunction!(campaign::run_campaign, m)?)?;
    Ok(())
}
