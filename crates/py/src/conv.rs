//! Every conversion between numpy arrays and the engine's row-major `f64` buffers.
//!
//! Inputs may be float64 or float32 (or anything numpy turns into numbers), C- or F-ordered;
//! a C-contiguous float64 array is read in place, anything else is converted once. Shape and
//! finiteness are checked here so the engine only sees clean data: a wrong `ndim` or width is
//! a `ValueError` naming the expected shape, NaN/inf a `ValueError` naming the entry, and
//! non-numeric input (strings, booleans, complex numbers, dates) a `TypeError` naming the
//! argument and its dtype: numpy's own cast would drop a complex array's imaginary part.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A 2-D float64 array viewed as a row-major slice, borrowed from numpy when possible.
pub struct Matrix<'py> {
    array: numpy::PyReadonlyArrayDyn<'py, f64>,
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
}

impl Matrix<'_> {
    /// The values, row-major.
    pub fn values(&self) -> PyResult<&[f64]> {
        self.array
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("array is not contiguous: {e}")))
    }
}

/// Reads `obj` as an `n × cols` matrix (`cols = None`: any width), `n ≥ 1`, all finite.
pub fn matrix<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    cols: Option<usize>,
) -> PyResult<Matrix<'py>> {
    let py = obj.py();
    let array = float64_array(py, obj, name)?;
    let shape = array.shape().to_vec();
    let expected = match cols {
        Some(c) => format!("(n, {c})"),
        None => "(n, d)".to_string(),
    };
    if shape.len() != 2 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a 2-D array of shape {expected}, got shape {}",
            py_shape(&shape)
        )));
    }
    let (rows, width) = (shape[0], shape[1]);
    if rows == 0 || width == 0 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a non-empty array of shape {expected}, got shape {}",
            py_shape(&shape)
        )));
    }
    if let Some(c) = cols
        && width != c
    {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape (n, {c}), got shape ({rows}, {width})"
        )));
    }
    let m = Matrix {
        array: array.readonly(),
        rows,
        cols: width,
    };
    if let Some(i) = m.values()?.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: entry [{}, {}] is {}; every value must be finite",
            i / width,
            i % width,
            m.values()?[i]
        )));
    }
    Ok(m)
}

/// Reads `obj` as a `rows × cols` matrix, all finite: values paired row by row with another
/// argument's (`paired_with`, named in the error), such as true transitions of given points.
pub fn matrix_paired<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    rows: usize,
    cols: usize,
    paired_with: &str,
) -> PyResult<Matrix<'py>> {
    let m = matrix(obj, name, Some(cols))?;
    if m.rows != rows {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({rows}, {cols}), one row per row of {paired_with}, got \
             shape ({}, {cols})",
            m.rows
        )));
    }
    Ok(m)
}

/// Reads `obj` as a 1-D float64 vector of length `len`, all finite.
pub fn vector(obj: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    let array = float64_array(obj.py(), obj, name)?;
    let shape = array.shape().to_vec();
    if shape.iter().product::<usize>() != len
        || shape.len() > 1 && shape[..shape.len() - 1].iter().any(|&s| s != 1)
    {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({len},), got shape {}",
            py_shape(&shape)
        )));
    }
    let values = array
        .readonly()
        .as_slice()
        .map(<[f64]>::to_vec)
        .map_err(|e| PyValueError::new_err(format!("{name}: array is not contiguous: {e}")))?;
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: entry {i} is {}; every value must be finite",
            values[i]
        )));
    }
    Ok(values)
}

/// `obj` as a C-contiguous float64 array: itself when it already is one, else a converted copy.
fn float64_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>()
        && a.is_c_contiguous()
    {
        return Ok(a.clone());
    }
    let numpy = py.import("numpy")?;
    // Real numbers only: the cast below would keep a complex array's real part (with a mere
    // warning) and turn booleans into 0 and 1. Object arrays (lists of mixed numbers) are
    // left to the cast, which refuses what is not a number.
    if let Ok(array) = numpy.call_method1("asarray", (obj,)) {
        let dtype = array.getattr("dtype")?;
        let kind: String = dtype.getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "f" | "i" | "u" | "O") {
            return Err(PyTypeError::new_err(format!(
                "{name}: expected a real numeric array (float64 or float32), got {} of dtype {}",
                type_name(obj),
                dtype.str()?
            )));
        }
    }
    let float64 = numpy.getattr("float64")?;
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", float64)?;
    let converted = numpy
        .call_method("ascontiguousarray", (obj,), Some(&kwargs))
        .map_err(|e| {
            PyTypeError::new_err(format!(
                "{name}: expected a numeric array (float64 or float32), got {}: {e}",
                type_name(obj)
            ))
        })?;
    converted.cast_into::<PyArrayDyn<f64>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected a numeric array, got {}",
            type_name(obj)
        ))
    })
}

/// A shape as Python prints it: `(5,)`, `(5, 4)`.
fn py_shape(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an unknown type".to_string())
}

/// A row-major buffer as a new `rows × cols` float64 array.
pub fn to_array<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, values)
        .reshape([rows, cols])?
        .into_any())
}

/// A vector as a new 1-D float64 array.
pub fn to_vector<'py>(py: Python<'py>, values: Vec<f64>) -> Bound<'py, PyAny> {
    PyArray1::from_vec(py, values).into_any()
}

/// Seeds `first_seed … first_seed + seeds − 1`; a range past `u64::MAX` is an error.
pub fn seed_range(first_seed: u64, seeds: u64) -> PyResult<std::ops::Range<u64>> {
    let end = first_seed.checked_add(seeds).ok_or_else(|| {
        crate::errors::config(
            "seeds",
            format!("first_seed {first_seed} + seeds {seeds} overflows"),
        )
    })?;
    Ok(first_seed..end)
}
