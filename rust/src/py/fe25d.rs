//! Bindings of the 2.5D finite-element section (`railvib.ground.febe25d`).

use numpy::{Complex64, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::extract::index;
use crate::fe25d::element::{Shape, SolidMaterial};
use crate::fe25d::model::{Beam, FeModel, NodeMass, Section, SolidElement, Spring};

/// (young, poisson, density, loss_factor)
type MaterialArg = (f64, f64, f64, f64);
/// (node, EI_z, EI_y, EA, mass per length, loss factor)
type BeamArg = (i64, f64, f64, f64, f64, f64);
/// (node_a, node_b or -1 for the ground, k_x, k_y, k_z, loss factor)
type SpringArg = (i64, i64, f64, f64, f64, f64);

/// The (node, component) pairs `pairs` of argument `name`, each index checked
/// (nodes against `n_nodes`, components 0 x, 1 y, 2 z).
pub(crate) fn node_components(name: &str, pairs: &[(i64, i64)], n_nodes: usize) -> PyResult<Vec<(usize, usize)>> {
    (pairs.iter().enumerate())
        .map(|(i, &(n, c))| Ok((index(&format!("{name}[{i}] node"), n, n_nodes, "node")?, index(&format!("{name}[{i}] component"), c, 3, "component (0 x, 1 y, 2 z)")?)))
        .collect()
}

/// An assembled 2.5D FE section (matrices and symbolic LU kept between calls).
#[pyclass(name = "Fe25dModel", module = "railvib._core", frozen)]
pub struct PyFe25dModel {
    pub(crate) model: FeModel,
}

#[pymethods]
impl PyFe25dModel {
    /// Validate and assemble.  `elements[i]` lists 8 (quadrilateral) or 6
    /// (triangle) node indices; `element_materials[i]` indexes `materials`.
    #[new]
    #[pyo3(signature = (nodes, elements, element_materials, materials, beams, springs, masses, fixed))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        nodes: PyReadonlyArray2<'_, f64>,
        elements: Vec<Vec<i64>>,
        element_materials: Vec<i64>,
        materials: Vec<MaterialArg>,
        beams: Vec<BeamArg>,
        springs: Vec<SpringArg>,
        masses: Vec<(i64, f64)>,
        fixed: Vec<(i64, i64)>,
    ) -> PyResult<Self> {
        let nodes = nodes.as_array();
        if nodes.ncols() != 2 {
            return Err(PyValueError::new_err(format!("nodes: shape ({}, {}), must be (n, 2): (y, z)", nodes.nrows(), nodes.ncols())));
        }
        let n_nodes = nodes.nrows();
        if element_materials.len() != elements.len() {
            return Err(PyValueError::new_err("element_materials: one material index per element"));
        }
        let mut els = Vec::with_capacity(elements.len());
        for (i, (e, &m)) in elements.iter().zip(&element_materials).enumerate() {
            let shape = match e.len() {
                8 => Shape::Quad8,
                6 => Shape::Tri6,
                n => return Err(PyValueError::new_err(format!("elements[{i}] = {e:?}: {n} nodes, must be 8 (quadrilateral) or 6 (triangle)"))),
            };
            let idx = (e.iter().enumerate())
                .map(|(k, &n)| index(&format!("elements[{i}][{k}]"), n, n_nodes, "node"))
                .collect::<PyResult<Vec<usize>>>()?;
            let material = index(&format!("element_materials[{i}]"), m, materials.len(), "material")?;
            els.push(SolidElement { shape, nodes: idx, material });
        }
        let node = |name: String, n: i64| index(&name, n, n_nodes, "node");
        let beams = (beams.into_iter().enumerate())
            .map(|(i, (n, ez, ey, ea, m, eta))| Ok(Beam {
                node: node(format!("beams[{i}] node"), n)?, bending_stiffness_z: ez, bending_stiffness_y: ey, axial_stiffness: ea, mass_per_length: m, loss_factor: eta,
            }))
            .collect::<PyResult<Vec<_>>>()?;
        let springs = (springs.into_iter().enumerate())
            .map(|(i, (a, b, kx, ky, kz, eta))| Ok(Spring {
                node_a: node(format!("springs[{i}] node_a"), a)?,
                node_b: if b == -1 { None } else { Some(node(format!("springs[{i}] node_b (-1: the ground)"), b)?) },
                stiffness: [kx, ky, kz],
                loss_factor: eta,
            }))
            .collect::<PyResult<Vec<_>>>()?;
        let masses = (masses.into_iter().enumerate())
            .map(|(i, (n, m))| Ok(NodeMass { node: node(format!("masses[{i}] node"), n)?, mass_per_length: m }))
            .collect::<PyResult<Vec<_>>>()?;
        let fixed = node_components("fixed", &fixed, n_nodes)?;
        let section = Section {
            nodes: nodes.rows().into_iter().map(|r| [r[0], r[1]]).collect(),
            materials: materials.into_iter().map(|(young, poisson, density, loss_factor)| SolidMaterial { young, poisson, density, loss_factor }).collect(),
            elements: els,
            beams,
            springs,
            masses,
            fixed,
        };
        let model = py.detach(move || FeModel::new(&section))?;
        Ok(PyFe25dModel { model })
    }

    /// Number of free degrees of freedom.
    #[getter]
    fn n_dof(&self) -> usize {
        self.model.n_dof()
    }

    /// Forced response to unit line forces (N/m) at `loads` (node, component
    /// 0=x 1=y 2=z): per frequency a complex array flattened [k][output][load]
    /// (m per N/m), and an info dict.
    fn solve<'py>(
        &self,
        py: Python<'py>,
        frequencies: PyReadonlyArray1<'py, f64>,
        wavenumbers: Vec<Vec<f64>>,
        loads: Vec<(i64, i64)>,
        outputs: Vec<(i64, i64)>,
    ) -> PyResult<(Vec<Bound<'py, PyArray1<Complex64>>>, Bound<'py, PyDict>)> {
        let loads = node_components("loads", &loads, self.model.n_nodes())?;
        let outputs = node_components("outputs", &outputs, self.model.n_nodes())?;
        let omegas: Vec<f64> = frequencies.as_slice()?.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
        let model = &self.model;
        let (res, seconds) = py.detach(move || {
            let t0 = std::time::Instant::now();
            model.solve_grid(&omegas, &wavenumbers, &loads, &outputs).map(|r| (r, t0.elapsed().as_secs_f64()))
        })?;
        let info = py_dict!(py,
            "seconds" => seconds,
            "pairs" => res.iter().map(|v| v.len()).sum::<usize>(),
            "n_dof" => self.model.n_dof(),
            "n_nonzeros" => self.model.n_nonzeros(),
        );
        Ok((res.into_iter().map(|v| PyArray1::from_vec(py, v)).collect(), info))
    }

    /// omega^2 (rad^2/s^2) of the free waves at each real wavenumber (rad/m),
    /// sorted by real part.
    fn omega_squared<'py>(&self, py: Python<'py>, wavenumbers: Vec<f64>) -> PyResult<Vec<Bound<'py, PyArray1<Complex64>>>> {
        let model = &self.model;
        let res = py.detach(move || wavenumbers.iter().map(|&k| model.omega_squared_for_wavenumber(k)).collect::<Result<Vec<_>, _>>())?;
        Ok(res.into_iter().map(|v| PyArray1::from_vec(py, v)).collect())
    }

    /// Complex wavenumbers (rad/m) of the free waves at each frequency (Hz).
    fn wavenumbers<'py>(&self, py: Python<'py>, frequencies: Vec<f64>) -> PyResult<Vec<Bound<'py, PyArray1<Complex64>>>> {
        let model = &self.model;
        let res = py.detach(move || {
            frequencies.iter().map(|&f| model.wavenumbers_for_frequency(2.0 * std::f64::consts::PI * f)).collect::<Result<Vec<_>, _>>()
        })?;
        Ok(res.into_iter().map(|v| PyArray1::from_vec(py, v)).collect())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFe25dModel>()?;
    Ok(())
}
