//! Bindings of the 2.5D boundary-element solver (`railvib.ground.bem25d`).

use numpy::{Complex64, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::extract::{self, index};
use crate::bem::green::Material;
use crate::bem::solver::{Bc, DomainSpec, Model, Problem};

/// One BE sub-domain: (cp, cs, rho, loss_factor, element indices, flipped flags).
pub(crate) type DomainArg<'py> = (f64, f64, f64, f64, Vec<i64>, Vec<bool>);

/// The BE mesh of a binding call, a dict from `railvib.ground.bem25d.Mesh.core_args`:
/// node coordinates (n, 2), elements (ne, 3) of node indices, the sub-domains,
/// the boundary-condition coefficients (n, 3) and the truncated ends.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub(crate) struct BeMeshArg<'py> {
    nodes: PyReadonlyArray2<'py, f64>,
    elements: PyReadonlyArray2<'py, i64>,
    domains: Vec<DomainArg<'py>>,
    bc_ca: PyReadonlyArray2<'py, Complex64>,
    bc_cb: PyReadonlyArray2<'py, Complex64>,
    truncated_ends: Vec<(i64, i64)>,
}

/// Solve a 2.5D BE model over (frequency, wavenumber) pairs.
///
/// Returns (list over frequencies of complex arrays flattened as
/// [k][output][component x,y,z][load], info dict with timing and sizes).
#[pyfunction]
#[pyo3(signature = (mesh, loads, outputs, frequencies, wavenumbers, edge_wavenumbers=None))]
fn bem25d_solve<'py>(
    py: Python<'py>,
    mesh: Bound<'py, PyDict>,
    loads: Vec<(i64, i64)>,
    outputs: Vec<(i64, f64)>,
    frequencies: PyReadonlyArray1<'py, f64>,
    wavenumbers: Vec<Vec<f64>>,
    edge_wavenumbers: Option<PyReadonlyArray1<'py, Complex64>>,
) -> PyResult<(Vec<Bound<'py, PyArray1<Complex64>>>, Bound<'py, PyDict>)> {
    super::guarded("bem25d_solve", || {
        let problem = problem_from_args(extract::from_dict(&mesh, "mesh.")?, loads, outputs)?;
        let omegas: Vec<f64> = frequencies.as_slice()?.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
        let k_edge = edge_wavenumbers_per_frequency(edge_wavenumbers.as_ref(), omegas.len())?;
        let (res, timing, n_dof, sym, counts) = py.detach(move || -> Result<_, crate::error::RailvibError> {
            let model = Model::new(problem)?;
            let (r, t) = model.solve_grid(&omegas, &wavenumbers, &k_edge)?;
            Ok((r, t, model.n_dof(), model.symmetric(), model.element_integral_counts()))
        })?;
        let info = py_dict!(py,
            "assembly_seconds" => timing.assembly,
            "integral_seconds" => timing.integrals,
            "solve_seconds" => timing.solve,
            "pairs" => timing.pairs,
            "system_size" => timing.system_size,
            "n_dof" => n_dof,
            "symmetric" => sym,
            "distinct_element_integrals" => counts.0,
            "node_element_pairs" => counts.1,
        );
        let arrays = res.into_iter().map(|v| PyArray1::from_vec(py, v)).collect();
        Ok((arrays, info))
    })
}

/// The BE problem from the binding's arguments (every index checked).
pub(crate) fn problem_from_args(mesh: BeMeshArg<'_>, loads: Vec<(i64, i64)>, outputs: Vec<(i64, f64)>) -> PyResult<Problem> {
    let BeMeshArg { nodes, elements, domains, bc_ca, bc_cb, truncated_ends } = mesh;
    let nodes = nodes.as_array();
    let elements = elements.as_array();
    let ca = bc_ca.as_array();
    let cb = bc_cb.as_array();
    if nodes.ncols() != 2 || elements.ncols() != 3 || ca.dim() != (nodes.nrows(), 3) || cb.dim() != (nodes.nrows(), 3) {
        return Err(PyValueError::new_err("nodes (n, 2), elements (ne, 3), bc_ca/bc_cb (n, 3) expected"));
    }
    let (n_nodes, n_elements, n_domains) = (nodes.nrows(), elements.nrows(), domains.len());
    let mut els = Vec::with_capacity(n_elements);
    for (e, r) in elements.rows().into_iter().enumerate() {
        let mut el = [0usize; 3];
        for k in 0..3 {
            el[k] = index(&format!("elements[{e}][{k}]"), r[k], n_nodes, "node")?;
        }
        els.push(el);
    }
    let mut doms = Vec::new();
    for (i, (cp, cs, rho, eta, el, fl)) in domains.into_iter().enumerate() {
        if el.len() != fl.len() {
            return Err(PyValueError::new_err(format!(
                "domains[{i}]: {} element indices but {} flipped flags: must have the same length",
                el.len(),
                fl.len()
            )));
        }
        let el = (el.iter().enumerate())
            .map(|(k, &e)| index(&format!("domains[{i}] element {k}"), e, n_elements, "element"))
            .collect::<PyResult<Vec<usize>>>()?;
        doms.push(DomainSpec {
            material: Material { cp, cs, rho, loss_factor: eta },
            elements: el.into_iter().zip(fl).collect(),
        });
    }
    let truncated_ends = (truncated_ends.iter().enumerate())
        .map(|(t, &(d, n))| {
            Ok((
                index(&format!("truncated_ends[{t}] = ({d}, {n}): domain"), d, n_domains, "sub-domain")?,
                index(&format!("truncated_ends[{t}] = ({d}, {n}): node"), n, n_nodes, "node")?,
            ))
        })
        .collect::<PyResult<Vec<_>>>()?;
    let loads = (loads.iter().enumerate())
        .map(|(l, &(n, c))| {
            Ok((
                index(&format!("loads[{l}] = ({n}, {c}): node"), n, n_nodes, "node")?,
                index(&format!("loads[{l}] = ({n}, {c}): component"), c, 3, "component (0 x, 1 y, 2 z)")?,
            ))
        })
        .collect::<PyResult<Vec<_>>>()?;
    let outputs = (outputs.iter().enumerate())
        .map(|(o, &(e, xi))| Ok((index(&format!("outputs[{o}] = ({e}, {xi}): element"), e, n_elements, "element")?, xi)))
        .collect::<PyResult<Vec<_>>>()?;
    let bc = (0..nodes.nrows())
        .map(|n| [0, 1, 2].map(|c| Bc { ca: ca[(n, c)], cb: cb[(n, c)] }))
        .collect();
    Ok(Problem {
        nodes: nodes.rows().into_iter().map(|r| [r[0], r[1]]).collect(),
        elements: els,
        domains: doms,
        bc,
        truncated_ends,
        loads,
        outputs,
    })
}

/// The edge wavenumbers (one per frequency) or None for every frequency.
pub(crate) fn edge_wavenumbers_per_frequency(edge_wavenumbers: Option<&PyReadonlyArray1<'_, Complex64>>, n: usize) -> PyResult<Vec<Option<Complex64>>> {
    match edge_wavenumbers {
        Some(k) => {
            let s = k.as_slice()?;
            if s.len() != n {
                return Err(PyValueError::new_err("edge_wavenumbers: one per frequency"));
            }
            Ok(s.iter().map(|&v| Some(v)).collect())
        }
        None => Ok(vec![None; n]),
    }
}

/// The largest system of the LU benchmark: 2^13 unknowns (a 1.1 GB matrix).
const LU_BENCHMARK_MAX_N: i64 = 1 << 13;

/// Dense complex LU + solve of a random n x n system with faer (sequential),
/// for the LU speed benchmark: returns the seconds of factor + solve.
#[pyfunction]
fn bem25d_lu_benchmark(py: Python<'_>, n: i64, repeats: i64) -> PyResult<f64> {
    if !(1..=LU_BENCHMARK_MAX_N).contains(&n) {
        return Err(PyValueError::new_err(format!("n = {n}: must be an integer in [1, {LU_BENCHMARK_MAX_N}]")));
    }
    if !(1..=1000).contains(&repeats) {
        return Err(PyValueError::new_err(format!("repeats = {repeats}: must be an integer in [1, 1000]")));
    }
    let (n, repeats) = (n as usize, repeats as usize);
    crate::memory::bytes_of("LU benchmark matrix", &[n, n], 16)?;
    let t = super::guarded("bem25d_lu_benchmark", || Ok(py.detach(move || {
        let mut best = f64::INFINITY;
        for rep in 0..repeats.max(1) {
            let mut seed: u64 = 12345 + rep as u64;
            let mut rnd = || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
            };
            let a = faer::Mat::<Complex64>::from_fn(n, n, |_, _| Complex64::new(rnd(), rnd()));
            let mut b = faer::Mat::<Complex64>::from_fn(n, 1, |_, _| Complex64::new(rnd(), rnd()));
            let t0 = std::time::Instant::now();
            let _ = crate::bem::solver::lu_solve(a, b.as_mut());
            best = best.min(t0.elapsed().as_secs_f64());
        }
        best
    })))?;
    Ok(t)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(bem25d_solve, m)?)?;
    m.add_function(wrap_pyfunction!(bem25d_lu_benchmark, m)?)?;
    Ok(())
}
