//! Bindings of the FE-BE coupled solver (`railvib.ground.febe25d.Model`).

use numpy::{Complex64, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::bem::{edge_wavenumbers_per_frequency, problem_from_args};
use super::extract::{self, index};
use super::fe25d::PyFe25dModel;
use crate::febe::{Coupled, Load, Output};

/// Solve the FE section `fe` coupled to the BE mesh `mesh` (the dict of
/// `bem25d_solve`) over (frequency, wavenumber) pairs.  `interface`: (FE node, BE node) pairs; `loads`:
/// ("fe" | "be", node, component); `outputs`: ("fe", node, 0, 0), ("be",
/// element, xi, 0) or ("interior", sub-domain, y, z).  `mirror_symmetry`: solve
/// the half-size systems of the symmetric and antisymmetric parts when the
/// whole model is symmetric about y = 0 (checked; False: always the full
/// system).  Returns (per frequency a complex array flattened as
/// [k][output][component x,y,z][load], info dict).
#[pyfunction]
#[pyo3(signature = (fe, mesh, interface, loads, outputs, frequencies, wavenumbers, edge_wavenumbers=None, mirror_symmetry=true))]
#[allow(clippy::too_many_arguments)]
fn febe25d_solve<'py>(
    py: Python<'py>,
    fe: PyRef<'py, PyFe25dModel>,
    mesh: Bound<'py, PyDict>,
    interface: Vec<(i64, i64)>,
    loads: Vec<(String, i64, i64)>,
    outputs: Vec<(String, i64, f64, f64)>,
    frequencies: PyReadonlyArray1<'py, f64>,
    wavenumbers: Vec<Vec<f64>>,
    edge_wavenumbers: Option<PyReadonlyArray1<'py, Complex64>>,
    mirror_symmetry: bool,
) -> PyResult<(Vec<Bound<'py, PyArray1<Complex64>>>, Bound<'py, PyDict>)> {
    super::guarded("febe25d_solve", || {
        let problem = problem_from_args(extract::from_dict(&mesh, "mesh.")?, Vec::new(), Vec::new())?;
        let (n_fe, n_be, n_el, n_dom) = (fe.model.n_nodes(), problem.nodes.len(), problem.elements.len(), problem.domains.len());
        let interface = interface_pairs(&interface, n_fe, n_be)?;
        let loads = (loads.iter().enumerate())
            .map(|(l, (kind, n, c))| {
                let n_nodes = if kind == "be" { n_be } else { n_fe };
                let (node, component) = (index(&format!("loads[{l}] node"), *n, n_nodes, "node")?, index(&format!("loads[{l}] component"), *c, 3, "component (0 x, 1 y, 2 z)")?);
                match kind.as_str() {
                    "fe" => Ok(Load::Fe { node, component }),
                    "be" => Ok(Load::Be { node, component }),
                    k => Err(PyValueError::new_err(format!("loads[{l}] kind = {k:?}: must be 'fe' or 'be'"))),
                }
            })
            .collect::<PyResult<Vec<_>>>()?;
        let outputs = (outputs.iter().enumerate())
            .map(|(o, (kind, i, xi, z))| {
                let (n, what) = match kind.as_str() { "fe" => (n_fe, "FE node"), "be" => (n_el, "BE element"), _ => (n_dom, "sub-domain") };
                let i_u = index(&format!("outputs[{o}] index"), *i, n, what);
                match kind.as_str() {
                    "fe" => Ok(Output::Fe { node: i_u? }),
                    "be" => Ok(Output::Be { element: i_u?, xi: *xi }),
                    "interior" => Ok(Output::Interior { domain: i_u?, y: *xi, z: *z }),
                    k => Err(PyValueError::new_err(format!("outputs[{o}] kind = {k:?}: must be 'fe', 'be' or 'interior'"))),
                }
            })
            .collect::<PyResult<Vec<_>>>()?;
        let omegas: Vec<f64> = frequencies.as_slice()?.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
        let k_edge = edge_wavenumbers_per_frequency(edge_wavenumbers.as_ref(), omegas.len())?;
        let fe_model = &fe.model;
        let (res, timing, condensed, symmetric, full_size, sizes) = py.detach(move || -> Result<_, crate::error::RailvibError> {
            let mut model = Coupled::new(fe_model, problem, &interface, &loads, &outputs)?;
            model.set_mirror_symmetry(mirror_symmetry);
            let (r, t) = model.solve_grid(&omegas, &wavenumbers, &k_edge)?;
            Ok((r, t, model.condensed_dofs(), model.mirror_symmetric(), model.system_size(), model.solved_sizes()))
        })?;
        let info = py_dict!(py,
            "assembly_seconds" => timing.assembly,
            "be_integral_seconds" => timing.integrals,
            "fe_condensation_seconds" => timing.fe_condensation,
            "solve_seconds" => timing.solve,
            "pairs" => timing.pairs,
            "system_size" => timing.system_size,
            "condensed_fe_dofs" => condensed,
            "mirror_symmetric" => symmetric,
            "full_system_size" => full_size,
            "solved_system_sizes" => sizes,
        );
        let arrays = res.into_iter().map(|v| PyArray1::from_vec(py, v)).collect();
        Ok((arrays, info))
    })
}

/// The (FE node, BE node) pairs of the FE-BE interface, each index checked.
pub(crate) fn interface_pairs(interface: &[(i64, i64)], n_fe: usize, n_be: usize) -> PyResult<Vec<(usize, usize)>> {
    (interface.iter().enumerate())
        .map(|(p, &(a, b))| Ok((index(&format!("interface[{p}] FE node"), a, n_fe, "node")?, index(&format!("interface[{p}] BE node"), b, n_be, "node")?)))
        .collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(febe25d_solve, m)?)?;
    Ok(())
}
