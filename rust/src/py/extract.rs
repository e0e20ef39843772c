//! Dictionaries from the Python side as `#[derive(FromPyObject)]` structs
//! (`#[pyo3(from_item_all)]`: one field per key, of the type the key must
//! have), with every failure a ValueError that names the key path:
//! `{path}{key} is missing` or `{path}{key} = {value}: {what is wrong}`.
//!
//! Integers arrive as Python ints (`i64` fields, range-checked by [`count`]):
//! a float where an integer is expected is an error, never a cast.

use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The prefix of pyo3's error for a field of a derived struct (pyo3 0.27,
/// `impl_::frompyobject::failed_to_extract_struct_field`); the failure of
/// the value itself is its cause.
const FIELD_FAILED: &str = "failed to extract field ";

/// The dict `d` as the struct `T`; `path` is the key path of `d` ending in
/// "." (or a phrase such as "track parameter ") for the messages.
pub(crate) fn from_dict<'a, 'py, T>(d: &'a Bound<'py, PyDict>, path: &str) -> PyResult<T>
where
    T: FromPyObject<'a, 'py, Error = PyErr>,
{
    d.as_any().extract::<T>().map_err(|e| naming_the_key(d, path, e))
}

/// `e` (an error of [`from_dict`]) as a ValueError naming the key.
fn naming_the_key(d: &Bound<'_, PyDict>, path: &str, e: PyErr) -> PyErr {
    let py = d.py();
    if e.is_instance_of::<PyKeyError>(py) {
        let key = e.value(py).getattr("args").and_then(|a| a.get_item(0)).map(|k| k.to_string()).unwrap_or_default();
        return PyValueError::new_err(format!("{path}{key} is missing"));
    }
    let message = e.value(py).to_string();
    let Some((_, key)) = message.strip_prefix(FIELD_FAILED).and_then(|s| s.rsplit_once('.')) else {
        return e;
    };
    let value = d.get_item(key).ok().flatten().map_or_else(String::new, |v| short(&v.to_string()));
    let why = e.cause(py).map_or(message.clone(), |c| c.value(py).to_string());
    PyValueError::new_err(format!("{path}{key} = {value}: {why}"))
}

/// `s`, cut to 60 characters (an array's text can be long).
fn short(s: &str) -> String {
    match s.char_indices().nth(60) {
        Some((i, _)) => format!("{}...", &s[..i]),
        None => s.to_string(),
    }
}

/// A count `value` of key `path key`, checked to lie in `[lo, hi]`.
pub(crate) fn count(path: &str, key: &str, value: i64, lo: usize, hi: usize) -> PyResult<usize> {
    match usize::try_from(value) {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(PyValueError::new_err(format!("{path}{key} = {value}: must be an integer in [{lo}, {hi}]"))),
    }
}

/// An index from Python checked against `0..n`: `name = value` and the valid
/// range in the message (Python ints arrive as i64, so a negative index is
/// this ValueError rather than an OverflowError).
pub(crate) fn index(name: &str, value: i64, n: usize, what: &str) -> PyResult<usize> {
    match usize::try_from(value) {
        Ok(i) if i < n => Ok(i),
        _ if n == 0 => Err(PyValueError::new_err(format!("{name} = {value}: there is no {what} (0 of them)"))),
        _ => Err(PyValueError::new_err(format!("{name} = {value}: must be a {what} index in [0, {}]", n - 1))),
    }
}
