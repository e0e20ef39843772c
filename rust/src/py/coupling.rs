//! Bindings of the interpolating rank-1 coupling kernel (`railvib.hybrid`).

use numpy::ndarray::Array2;
use numpy::{Complex64, IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::coupling::{interpolated_rank1, lagrange_rows, Shape};
use crate::error::RailvibError as CoreError;

/// `V[r, k] = sum_s a_rs(f_k) forces[k, s]` with the receptances `alpha`
/// (n_grid, n_receivers, n_sleepers) interpolated in log-magnitude and phase
/// to fine frequency k of coarse interval `interval[k]` at fraction
/// `fraction[k]` (see `railvib_core::coupling`).  Returns (n_receivers, n_f).
#[pyfunction]
#[rustfmt::skip]
fn interpolated_rank1_sum<'py>(py: Python<'py>, alpha: PyReadonlyArray3<'py, Complex64>, interval: PyReadonlyArray1<'py, i64>,
                               fraction: PyReadonlyArray1<'py, f64>, forces: PyReadonlyArray2<'py, Complex64>) -> PyResult<Bound<'py, PyArray2<Complex64>>> {
    super::guarded("interpolated_rank1_sum", || {
        let dims = alpha.shape();
        let shape = Shape { n_grid: dims[0], n_receivers: dims[1], n_sleepers: dims[2] };
        if forces.shape()[1] != shape.n_sleepers {
            return Err(CoreError::invalid("forces", format!("{:?}", forces.shape()),
                                          "must be (n_f, n_sleepers) with the sleepers of alpha").into());
        }
        let interval = nonnegative_indices("interval", &interval)?;
        let alpha = alpha.as_slice()?;
        let fraction = fraction.as_slice()?;
        let forces = forces.as_slice()?;
        let dims = (shape.n_receivers, interval.len());
        detached_matrix(py, dims, || interpolated_rank1(alpha, shape, &interval, fraction, forces))
    })
}

/// Values at pair distances from a table on distance nodes (n_rows, n_nodes):
/// `out[p, m] = sum_q weights[m, q] table[p, stencil[m] + q]`, (n_rows, n_pairs).
#[pyfunction]
#[rustfmt::skip]
fn lagrange_interpolate_rows<'py>(py: Python<'py>, table: PyReadonlyArray2<'py, Complex64>, stencil: PyReadonlyArray1<'py, i64>,
                                  weights: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray2<Complex64>>> {
    super::guarded("lagrange_interpolate_rows", || {
        let (n_rows, n_nodes) = (table.shape()[0], table.shape()[1]);
        let stencil = nonnegative_indices("stencil", &stencil)?;
        let (table, weights) = (table.as_slice()?, weights.as_slice()?);
        detached_matrix(py, (n_rows, stencil.len()), || lagrange_rows(table, n_nodes, &stencil, weights))
    })
}

/// The indices of a 1-D integer array, each checked `>= 0` (named `name`).
fn nonnegative_indices(name: &str, values: &PyReadonlyArray1<'_, i64>) -> PyResult<Vec<usize>> {
    let values = values.as_slice()?;
    let indices = values.iter().map(|&i| usize::try_from(i).map_err(|_| CoreError::invalid(name, i, "must be >= 0")));
    Ok(indices.collect::<Result<_, _>>()?)
}

/// The row-major values computed by `kernel` with the GIL released, as a
/// numpy array of shape `dims` = (rows, cols).
fn detached_matrix<'py>(
    py: Python<'py>,
    dims: (usize, usize),
    kernel: impl FnOnce() -> Result<Vec<Complex64>, CoreError> + Send,
) -> PyResult<Bound<'py, PyArray2<Complex64>>> {
    let v = py.detach(kernel)?;
    let v = Array2::from_shape_vec(dims, v).map_err(|e| CoreError::System(format!("output shape: {e}")))?;
    Ok(v.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(interpolated_rank1_sum, m)?)?;
    m.add_function(wrap_pyfunction!(lagrange_interpolate_rows, m)?)?;
    Ok(())
}
