//! The one place where core errors become Python exceptions. The exception
//! classes live in `memmae/errors.py` (`MemmaeError` and subclasses that are
//! also `ValueError` / `ArithmeticError`).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyType;

use crate::Error;

/// Raises `memmae.errors.<class>` with `msg` (falls back to `ValueError` if the
/// Python package is not importable, for example `_core` used on its own).
pub fn raise(class: &str, msg: String) -> PyErr {
    Python::attach(|py| {
        let cls = py
            .import("memmae.errors")
            .and_then(|m| m.getattr(class))
            .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
        match cls {
            Ok(cls) => PyErr::from_type(cls, msg),
            Err(_) => PyValueError::new_err(msg),
        }
    })
}

/// Bad input from the caller (shape, range, non-finite, time order).
pub fn input_error(msg: impl Into<String>) -> PyErr {
    raise("InputError", msg.into())
}

/// A bad configuration value or option.
pub fn config_error(msg: impl Into<String>) -> PyErr {
    raise("ConfigError", msg.into())
}

/// A batch error naming the row (counted from `first_row`) and its time; the exception class is the one
/// the same failure raises from `step()`.
pub fn row_error(py: Python<'_>, t: &[f64], first_row: usize, (k, e): (usize, Error)) -> PyErr {
    let err: PyErr = e.into();
    let time = t.get(k).copied().unwrap_or(f64::NAN);
    let msg = format!("row {} (t = {time} s): {}", k + first_row, err.value(py));
    PyErr::from_type(err.get_type(py), msg)
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        let class = match e {
            Error::InvalidParameter { .. } => "ConfigError",
            Error::NonFinite { .. }
            | Error::NonIncreasingTime { .. }
            | Error::WrongLength { .. } => "InputError",
            Error::NotPositiveDefinite { .. } => "NumericalError",
        };
        raise(class, e.to_string())
    }
}
