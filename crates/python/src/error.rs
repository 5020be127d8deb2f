//! Errors as Python exceptions: every library error becomes a [`BoresightError`] (a
//! `ValueError`) whose message is the one the command line prints after `error: `, file, line
//! and field included.

use std::fmt::Display;

use pyo3::PyErr;

pyo3::create_exception!(
    boresight,
    BoresightError,
    pyo3::exceptions::PyValueError,
    "A boresight library error: bad input (naming the file, line and field, as the command \
     line does) or a computation that could not be done. A ValueError."
);

/// The exception of an error, with the command line's message (`{:#}`: an `anyhow` error's
/// whole chain, `outer: inner`).
pub(crate) fn py_err(e: impl Display) -> PyErr {
    BoresightError::new_err(format!("{e:#}"))
}

/// A `BoresightError` with `message`.
pub(crate) fn bad(message: impl Into<String>) -> PyErr {
    BoresightError::new_err(message.into())
}
