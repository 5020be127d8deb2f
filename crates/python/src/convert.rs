//! NumPy arrays to the library's types and back: quaternions (scalar first), pixel pairs,
//! shapes checked with the argument's name in the message.

use numpy::ndarray::{Array1, Array2};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use boresight_frames::{Frame, Rotation};

use crate::error::{bad, py_err};

/// Array-likes of floats, converted by NumPy (lists, tuples, integer arrays).
pub(crate) type Floats2<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;
/// One-dimensional array-likes of floats.
pub(crate) type Floats1<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

/// The rows of an `(n, N)` array, refusing another column count.
pub(crate) fn rows<const N: usize>(array: &Floats2<'_>, name: &str) -> PyResult<Vec<[f64; N]>> {
    let view = array.as_array();
    if view.ncols() != N {
        return Err(bad(format!(
            "{name}: expected an array of shape (n, {N}), found shape {:?}",
            view.shape()
        )));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| std::array::from_fn(|i| r[i]))
        .collect())
}

/// The rows of an `(n, N)` array-like, as [`rows`]; a row-major float64 NumPy array is copied directly,
/// without taking a NumPy borrow (the per-frame cost of `identify_many`'s inputs), anything
/// else goes through NumPy's conversion.
pub(crate) fn rows_of<const N: usize>(
    object: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<Vec<[f64; N]>> {
    if let Ok(array) = object.cast::<PyArray2<f64>>() {
        let columns = array.shape()[1];
        if columns != N {
            return Err(bad(format!(
                "{name}: expected an array of shape (n, {N}), found shape {:?}",
                array.shape()
            )));
        }
        // Row-major only: `to_vec` also accepts a Fortran-ordered array, whose memory holds
        // the columns one after the other.
        if array.is_c_contiguous()
            && let Ok(flat) = array.to_vec()
        {
            return Ok(flat
                .chunks_exact(N)
                .map(|r| std::array::from_fn(|i| r[i]))
                .collect());
        }
    }
    rows::<N>(&object.extract::<Floats2<'_>>()?, name)
}

/// The values of a one-dimensional array-like, a float64 NumPy array copied directly (as
/// [`rows_of`]).
pub(crate) fn values_of(object: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if let Ok(array) = object.cast::<PyArray1<f64>>()
        && let Ok(v) = array.to_vec()
    {
        return Ok(v);
    }
    Ok(object.extract::<Floats1<'_>>()?.as_array().to_vec())
}

/// A length-`N` vector.
pub(crate) fn vector<const N: usize>(array: &Floats1<'_>, name: &str) -> PyResult<[f64; N]> {
    let view = array.as_array();
    if view.len() != N {
        return Err(bad(format!(
            "{name}: expected {N} values, found {}",
            view.len()
        )));
    }
    Ok(std::array::from_fn(|i| view[i]))
}

/// A rotation from a scalar-first quaternion (normalised; refused when its norm is far from
/// 1 or not finite, by `Rotation::from_wxyz`).
pub(crate) fn rotation<F: Frame, T: Frame>(q: [f64; 4], name: &str) -> PyResult<Rotation<F, T>> {
    Rotation::from_wxyz(q).map_err(|e| bad(format!("{name}: {e}")))
}

/// `(n, N)` rows as a NumPy array.
pub(crate) fn array2<'py, const N: usize>(
    py: Python<'py>,
    rows: &[[f64; N]],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Ok(Array2::from_shape_vec((rows.len(), N), flat)
        .map_err(py_err)?
        .into_pyarray(py))
}

/// A vector as a NumPy array.
pub(crate) fn array1<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
) -> Bound<'py, PyArray1<T>> {
    Array1::from_vec(v).into_pyarray(py)
}
