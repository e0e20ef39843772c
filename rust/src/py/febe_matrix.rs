//! The assembled dense FE-BE system of one (frequency, wavenumber) pair, for
//! the benchmark of the dense solvers (`benches/bench_febe25d.py`: faer's LU
//! against LAPACK on the same matrix).

use numpy::ndarray::Array2;
use numpy::{Complex64, IntoPyArray, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::bem::problem_from_args;
use super::extract;
use super::fe25d::{node_components, PyFe25dModel};
use super::febe::interface_pairs;
use crate::febe::{Coupled, Load};

/// The dense system `A x = B` of the FE section `fe` coupled to the BE mesh
/// `mesh` (the dict of `bem25d_solve`) at one frequency (Hz) and wavenumber (rad/m), with unit loads at FE nodes
/// `loads` = [(node, component)] (`edge_wavenumber`: (re, im) of the edge
/// elements' wavenumber, rad/m, or None), and the time of faer's LU with partial
/// pivoting and solve of it as the solver runs it (sequential), best of
/// `repeats`: `(A, B, wall seconds, CPU seconds of the thread)` (the CPU
/// time leaves out the time the thread waited on a shared machine).
/// `parity`: 0 the full system; +1 or -1 the symmetric or antisymmetric
/// half-size system the solver solves when the model is symmetric about
/// y = 0 (its right-hand side: the loads' part of that parity).
#[pyfunction]
#[pyo3(signature = (fe, mesh, interface, loads, frequency, wavenumber, edge_wavenumber=None, repeats=3, parity=0))]
#[allow(clippy::too_many_arguments)]
#[rustfmt::skip]
fn febe25d_system_matrix<'py>(py: Python<'py>, fe: PyRef<'py, PyFe25dModel>, mesh: Bound<'py, PyDict>, interface: Vec<(i64, i64)>,
                              loads: Vec<(i64, i64)>, frequency: f64, wavenumber: f64, edge_wavenumber: Option<(f64, f64)>, repeats: i64,
                              parity: i64,
) -> PyResult<(Bound<'py, PyArray2<Complex64>>, Bound<'py, PyArray2<Complex64>>, f64, f64)> {
    super::guarded("febe25d_system_matrix", || {
        if !(frequency.is_finite() && frequency > 0.0) {
            return Err(PyValueError::new_err(format!("frequency = {frequency}: must be finite and > 0 Hz")));
        }
        if !wavenumber.is_finite() {
            return Err(PyValueError::new_err(format!("wavenumber = {wavenumber}: must be finite (rad/m)")));
        }
        if !(1..=100).contains(&repeats) {
            return Err(PyValueError::new_err(format!("repeats = {repeats}: must be an integer in [1, 100]")));
        }
        if ![-1, 0, 1].contains(&parity) {
            return Err(PyValueError::new_err(format!("parity = {parity}: must be 0 (full system), 1 (symmetric) or -1 (antisymmetric)")));
        }
        let problem = problem_from_args(extract::from_dict(&mesh, "mesh.")?, Vec::new(), Vec::new())?;
        let interface = interface_pairs(&interface, fe.model.n_nodes(), problem.nodes.len())?;
        let loads = node_components("loads", &loads, fe.model.n_nodes())?;
        let loads: Vec<Load> = loads.into_iter().map(|(node, component)| Load::Fe { node, component }).collect();
        let omega = 2.0 * std::f64::consts::PI * frequency;
        let fe_model = &fe.model;
        let (a, b, wall, cpu) = py.detach(move || -> Result<_, crate::error::RailvibError> {
            let model = Coupled::new(fe_model, problem, &interface, &loads, &[])?;
            let k_edge = edge_wavenumber.map(|(re, im)| Complex64::new(re, im));
            let (a, b) = match parity {
                0 => model.system(omega, wavenumber, k_edge)?,
                p => {
                    let (a, b, _) = model.system_parity(omega, wavenumber, k_edge, p as f64)?;
                    (a, b)
                }
            };
            let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
            for _ in 0..repeats {
                let (a1, mut x) = (a.clone(), b.clone());
                let (t0, c0) = (std::time::Instant::now(), thread_cpu_seconds());
                crate::bem::solver::lu_solve(a1, x.as_mut())?;
                cpu = cpu.min(thread_cpu_seconds() - c0);
                wall = wall.min(t0.elapsed().as_secs_f64());
            }
            Ok((a, b, wall, cpu))
        })?;
        let to_numpy = |m: &faer::Mat<Complex64>| Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py);
        Ok((to_numpy(&a), to_numpy(&b), wall, cpu))
    })
}

/// CPU time of the calling thread, s.
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime only writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(febe25d_system_matrix, m)?)?;
    Ok(())
}
