//! The assembled 2.5D finite-element section: solid elements, beams along
//! the track at nodes, springs and masses per unit length, fixed DOFs; the
//! forced response per (omega, k) and the waveguide dispersion.
//!
//! Global dynamic stiffness per unit length of track (time `exp(+i omega t)`,
//! field `exp(-i k x)`):
//!
//!   S(omega, k) = K0 + i k K1 + k^2 K2 + k^4 K4 - omega^2 M,
//!
//! K4 only from the beams (Euler-Bernoulli bending `EI k^4`).  Loss factors
//! enter as complex stiffness: each element's or beam's or spring's
//! stiffness is multiplied by `(1 + i eta)`.
//!
//! Solver: the matrices are stored once as one list of sparse entries
//! (row, col, K0, K1, K2, K4, M); the sparsity pattern and faer's symbolic
//! sparse LU (COLAMD ordering) are computed once per model and reused for
//! every (omega, k) pair, which only fills the values and factorises
//! numerically.  A 2D mesh gives a matrix with a few tens of entries per
//! row, so the sparse LU costs far less than a dense one already at a few
//! hundred DOFs and keeps memory linear in the mesh; the pairs are spread
//! over the cores with the per-call pool of [`crate::parallel`].
//!
//! Dispersion (dense, for sections of up to a few hundred DOFs):
//! - frequencies for a real wavenumber: `(K(k)) q = omega^2 M q`, reduced by
//!   the Cholesky factor of M to a standard problem, Hermitian when the
//!   stiffness is real (no damping);
//! - wavenumbers for a frequency: the polynomial eigenproblem in k,
//!   linearised to a generalised problem of twice (four times with beams)
//!   the size, solved by QZ.

use super::element::{check_geometry, solid_matrices, Shape, SolidMaterial};
use crate::error::{RailvibError, Result};
use faer::linalg::solvers::SolveCore;
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Conj, Mat, Side};
use num_complex::Complex64 as C64;
use rayon::prelude::*;
use std::collections::HashMap;

/// A solid element of the mesh.
#[derive(Clone, Debug)]
pub struct SolidElement {
    pub shape: Shape,
    pub nodes: Vec<usize>,
    pub material: usize,
}

/// An Euler-Bernoulli beam along x at a node (rail, stiffener), per unit length.
#[derive(Clone, Copy, Debug)]
pub struct Beam {
    pub node: usize,
    /// bending stiffness for vertical (z) deflection, N m^2
    pub bending_stiffness_z: f64,
    /// bending stiffness for lateral (y) deflection, N m^2
    pub bending_stiffness_y: f64,
    /// axial stiffness EA, N
    pub axial_stiffness: f64,
    /// mass per unit length, kg/m
    pub mass_per_length: f64,
    pub loss_factor: f64,
}

/// Springs per unit length between two nodes (or a node and the fixed
/// ground when `node_b` is None), in x, y, z, N/m per m.
#[derive(Clone, Copy, Debug)]
pub struct Spring {
    pub node_a: usize,
    pub node_b: Option<usize>,
    pub stiffness: [f64; 3],
    pub loss_factor: f64,
}

/// A mass per unit length at a node, kg/m (acts in x, y, z).
#[derive(Clone, Copy, Debug)]
pub struct NodeMass {
    pub node: usize,
    pub mass_per_length: f64,
}

/// The user's section description.
#[derive(Clone, Debug, Default)]
pub struct Section {
    /// (y, z) of the nodes, m (z downward)
    pub nodes: Vec<[f64; 2]>,
    pub materials: Vec<SolidMaterial>,
    pub elements: Vec<SolidElement>,
    pub beams: Vec<Beam>,
    pub springs: Vec<Spring>,
    pub masses: Vec<NodeMass>,
    /// fixed DOFs (node, component 0 = x, 1 = y, 2 = z)
    pub fixed: Vec<(usize, usize)>,
}

/// One entry of the global matrices.
#[derive(Clone, Copy, Debug, Default)]
struct Entry {
    k0: C64,
    k1: C64,
    k2: C64,
    k4: C64,
    m: f64,
}

/// The assembled model.
pub struct FeModel {
    n_nodes: usize,
    /// equation number of each (node, component), None if fixed
    dof: Vec<Option<usize>>,
    n_eq: usize,
    pattern: Vec<Pair<usize, usize>>,
    entries: Vec<Entry>,
    symbolic: SymbolicSparseColMat<usize>,
    argsort: faer::sparse::Argsort<usize>,
    lu_symbolic: faer::sparse::linalg::solvers::SymbolicLu<usize>,
    has_beams: bool,
    /// node coordinates (y, z), m (the FE-BE coupling looks for the mirror symmetry y -> -y)
    nodes: Vec<[f64; 2]>,
}

fn check_node(node: usize, n: usize, label: &str) -> Result<()> {
    if node < n {
        Ok(())
    } else {
        Err(RailvibError::invalid(label, node, &format!("node index must be in [0, {}]", n.saturating_sub(1))))
    }
}
fn check_component(c: usize, label: &str) -> Result<()> {
    if c < 3 {
        Ok(())
    } else {
        Err(RailvibError::invalid(label, c, "component must be 0 (x), 1 (y) or 2 (z)"))
    }
}
fn finite_non_negative(v: f64, label: &str, unit: &str) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(RailvibError::invalid(label, v, &format!("must be finite and >= 0 {unit}")))
    }
}

impl FeModel {
    /// Validate the section and assemble its matrices.
    pub fn new(section: &Section) -> Result<FeModel> {
        let nn = section.nodes.len();
        if nn == 0 {
            return Err(RailvibError::invalid("nodes", 0, "the section needs at least one node"));
        }
        for (i, p) in section.nodes.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(RailvibError::invalid(&format!("nodes[{i}]"), format!("{p:?}"), "coordinates must be finite"));
            }
        }
        for (i, m) in section.materials.iter().enumerate() {
            m.validate(&format!("materials[{i}]"))?;
        }
        let mut acc: HashMap<(usize, usize), Entry> = HashMap::new();
        let mut add = |i: usize, j: usize, e: Entry| {
            let t = acc.entry((i, j)).or_default();
            t.k0 += e.k0;
            t.k1 += e.k1;
            t.k2 += e.k2;
            t.k4 += e.k4;
            t.m += e.m;
        };
        let gdof = |node: usize, c: usize| 3 * node + c;
        for (e, el) in section.elements.iter().enumerate() {
            let label = format!("elements[{e}]");
            if el.nodes.len() != el.shape.n_nodes() {
                return Err(RailvibError::invalid(&label, format!("{} nodes", el.nodes.len()),
                    &format!("a {} has {} nodes", el.shape.name(), el.shape.n_nodes())));
            }
            for &n in &el.nodes {
                check_node(n, nn, &label)?;
            }
            for a in 0..el.nodes.len() {
                for b in 0..a {
                    if el.nodes[a] == el.nodes[b] {
                        return Err(RailvibError::invalid(&label, format!("{:?}", el.nodes),
                            &format!("degenerate {}: node {} appears twice", el.shape.name(), el.nodes[a])));
                    }
                }
            }
            let mat = section.materials.get(el.material).ok_or_else(|| {
                RailvibError::invalid(&format!("{label}.material"), el.material,
                    &format!("must be in [0, {}]", section.materials.len().saturating_sub(1)))
            })?;
            let coords: Vec<[f64; 2]> = el.nodes.iter().map(|&n| section.nodes[n]).collect();
            check_geometry(el.shape, &coords, &label)?;
            let em = solid_matrices(el.shape, &coords, mat);
            let c = C64::new(1.0, mat.loss_factor);
            let n = em.n;
            for a in 0..n {
                let ga = gdof(el.nodes[a / 3], a % 3);
                for b in 0..n {
                    let gb = gdof(el.nodes[b / 3], b % 3);
                    let idx = a * n + b;
                    add(ga, gb, Entry { k0: c * em.k0[idx], k1: c * em.k1[idx], k2: c * em.k2[idx], k4: C64::default(), m: em.m[idx] });
                }
            }
        }
        for (i, b) in section.beams.iter().enumerate() {
            let label = format!("beams[{i}]");
            check_node(b.node, nn, &format!("{label}.node"))?;
            finite_non_negative(b.bending_stiffness_z, &format!("{label}.bending_stiffness_z"), "N m^2")?;
            finite_non_negative(b.bending_stiffness_y, &format!("{label}.bending_stiffness_y"), "N m^2")?;
            finite_non_negative(b.axial_stiffness, &format!("{label}.axial_stiffness"), "N")?;
            finite_non_negative(b.mass_per_length, &format!("{label}.mass_per_length"), "kg/m")?;
            finite_non_negative(b.loss_factor, &format!("{label}.loss_factor"), "")?;
            let c = C64::new(1.0, b.loss_factor);
            let (x, y, z) = (gdof(b.node, 0), gdof(b.node, 1), gdof(b.node, 2));
            add(x, x, Entry { k2: c * b.axial_stiffness, m: b.mass_per_length, ..Default::default() });
            add(y, y, Entry { k4: c * b.bending_stiffness_y, m: b.mass_per_length, ..Default::default() });
            add(z, z, Entry { k4: c * b.bending_stiffness_z, m: b.mass_per_length, ..Default::default() });
        }
        for (i, s) in section.springs.iter().enumerate() {
            let label = format!("springs[{i}]");
            check_node(s.node_a, nn, &format!("{label}.node_a"))?;
            if let Some(nb) = s.node_b {
                check_node(nb, nn, &format!("{label}.node_b"))?;
                if nb == s.node_a {
                    return Err(RailvibError::invalid(&format!("{label}.node_b"), nb, "must differ from node_a"));
                }
            }
            for (c, &k) in s.stiffness.iter().enumerate() {
                finite_non_negative(k, &format!("{label}.stiffness[{c}]"), "N/m per m")?;
            }
            finite_non_negative(s.loss_factor, &format!("{label}.loss_factor"), "")?;
            let f = C64::new(1.0, s.loss_factor);
            for c in 0..3 {
                let k = f * s.stiffness[c];
                let a = gdof(s.node_a, c);
                add(a, a, Entry { k0: k, ..Default::default() });
                if let Some(nb) = s.node_b {
                    let b = gdof(nb, c);
                    add(b, b, Entry { k0: k, ..Default::default() });
                    add(a, b, Entry { k0: -k, ..Default::default() });
                    add(b, a, Entry { k0: -k, ..Default::default() });
                }
            }
        }
        for (i, m) in section.masses.iter().enumerate() {
            let label = format!("masses[{i}]");
            check_node(m.node, nn, &format!("{label}.node"))?;
            finite_non_negative(m.mass_per_length, &format!("{label}.mass_per_length"), "kg/m")?;
            for c in 0..3 {
                let a = gdof(m.node, c);
                add(a, a, Entry { m: m.mass_per_length, ..Default::default() });
            }
        }
        let mut fixed = vec![false; 3 * nn];
        for (i, &(n, c)) in section.fixed.iter().enumerate() {
            check_node(n, nn, &format!("fixed[{i}]"))?;
            check_component(c, &format!("fixed[{i}]"))?;
            fixed[gdof(n, c)] = true;
        }
        // a DOF is free if something acts on it and it is not fixed
        let mut used = vec![false; 3 * nn];
        for &(i, _) in acc.keys() {
            used[i] = true;
        }
        let mut dof = vec![None; 3 * nn];
        let mut n_eq = 0;
        for g in 0..3 * nn {
            if used[g] && !fixed[g] {
                dof[g] = Some(n_eq);
                n_eq += 1;
            }
        }
        for (g, d) in dof.iter().enumerate() {
            if !used[g] && !fixed[g] {
                return Err(RailvibError::invalid(&format!("nodes[{}]", g / 3), format!("{:?}", section.nodes[g / 3]),
                    "is not connected to any element, beam, spring or mass (remove it or fix it)"));
            }
            let _ = d;
        }
        let mut list: Vec<(usize, usize, Entry)> = acc
            .into_iter()
            .filter_map(|((i, j), e)| Some((dof[i]?, dof[j]?, e)))
            .collect();
        list.sort_by_key(|&(i, j, _)| (j, i));
        let pattern: Vec<Pair<usize, usize>> = list.iter().map(|&(i, j, _)| Pair::new(i, j)).collect();
        let entries: Vec<Entry> = list.iter().map(|&(_, _, e)| e).collect();
        let (symbolic, argsort) = SymbolicSparseColMat::try_new_from_indices(n_eq, n_eq, &pattern)
            .map_err(|e| RailvibError::System(format!("sparse pattern: {e:?}")))?;
        let lu_symbolic = faer::sparse::linalg::solvers::SymbolicLu::try_new(symbolic.as_ref())
            .map_err(|e| RailvibError::System(format!("symbolic LU: {e:?}")))?;
        let has_beams = entries.iter().any(|e| e.k4 != C64::default());
        Ok(FeModel { n_nodes: nn, dof, n_eq, pattern, entries, symbolic, argsort, lu_symbolic, has_beams, nodes: section.nodes.clone() })
    }

    pub fn n_dof(&self) -> usize {
        self.n_eq
    }

    /// The node coordinates (y, z), m.
    pub fn node_coordinates(&self) -> &[[f64; 2]] {
        &self.nodes
    }
    /// Number of nodes of the section.
    pub fn n_nodes(&self) -> usize {
        self.n_nodes
    }

    /// Equation number of (node, component): None if fixed (or out of range).
    pub fn dof_of(&self, node: usize, c: usize) -> Option<usize> {
        if node < self.n_nodes && c < 3 {
            self.dof[3 * node + c]
        } else {
            None
        }
    }

    /// The sparsity pattern (equation pairs) of S and its values at (omega, k).
    pub fn pattern_values(&self, omega: f64, k: f64) -> (&[Pair<usize, usize>], Vec<C64>) {
        (&self.pattern, self.entries.iter().map(|e| Self::value(e, omega, k)).collect())
    }
    pub fn n_nonzeros(&self) -> usize {
        self.entries.len()
    }

    /// Equation number of a (node, component), or an error naming it.
    fn equation(&self, node: usize, c: usize, label: &str) -> Result<Option<usize>> {
        check_node(node, self.n_nodes, label)?;
        check_component(c, label)?;
        Ok(self.dof[3 * node + c])
    }

    fn value(e: &Entry, omega: f64, k: f64) -> C64 {
        let ik = C64::new(0.0, k);
        e.k0 + ik * e.k1 + e.k2 * (k * k) + e.k4 * (k * k * k * k) - C64::from(omega * omega * e.m)
    }

    /// Dense matrices over the free DOFs: (A(k) = K0 + i k K1 + k^2 K2 + k^4 K4, M).
    fn dense_parts(&self) -> [Mat<C64>; 5] {
        let n = self.n_eq;
        let mut out = [Mat::zeros(n, n), Mat::zeros(n, n), Mat::zeros(n, n), Mat::zeros(n, n), Mat::zeros(n, n)];
        for (p, e) in self.pattern.iter().zip(&self.entries) {
            out[0][(p.row, p.col)] = e.k0;
            out[1][(p.row, p.col)] = e.k1;
            out[2][(p.row, p.col)] = e.k2;
            out[3][(p.row, p.col)] = e.k4;
            out[4][(p.row, p.col)] = C64::from(e.m);
        }
        out
    }

    /// Dense dynamic stiffness S(omega, k) over the free DOFs (for tests).
    pub fn dense_dynamic_stiffness(&self, omega: f64, k: f64) -> Mat<C64> {
        let mut a = Mat::zeros(self.n_eq, self.n_eq);
        for (p, e) in self.pattern.iter().zip(&self.entries) {
            a[(p.row, p.col)] = Self::value(e, omega, k);
        }
        a
    }

    /// Resolve loads and outputs to equation numbers.
    fn resolve(&self, loads: &[(usize, usize)], outputs: &[(usize, usize)]) -> Result<(Vec<Option<usize>>, Vec<Option<usize>>)> {
        let l = loads.iter().enumerate().map(|(i, &(n, c))| self.equation(n, c, &format!("loads[{i}]"))).collect::<Result<_>>()?;
        let o = outputs.iter().enumerate().map(|(i, &(n, c))| self.equation(n, c, &format!("outputs[{i}]"))).collect::<Result<_>>()?;
        Ok((l, o))
    }

    /// Response at one (omega, k) to unit forces per unit length (N/m) at
    /// the load DOFs: [output][load], m per (N/m).  Loads on fixed DOFs
    /// give zero, outputs on fixed DOFs are zero.
    fn solve_resolved(&self, omega: f64, k: f64, loads: &[Option<usize>], outputs: &[Option<usize>]) -> Result<Vec<C64>> {
        let vals: Vec<C64> = self.entries.iter().map(|e| Self::value(e, omega, k)).collect();
        let a = SparseColMat::new_from_argsort(self.symbolic.clone(), &self.argsort, &vals)
            .map_err(|e| RailvibError::System(format!("sparse matrix: {e:?}")))?;
        let lu = faer::sparse::linalg::solvers::Lu::try_new_with_symbolic(self.lu_symbolic.clone(), a.as_ref())
            .map_err(|e| RailvibError::Singular(format!(
                "2.5D FE dynamic stiffness at f = {} Hz, k = {k} rad/m ({e:?}): is the section free to move as a rigid body?",
                omega / (2.0 * std::f64::consts::PI))))?;
        let mut rhs = Mat::<C64>::zeros(self.n_eq, loads.len());
        for (j, l) in loads.iter().enumerate() {
            if let Some(r) = l {
                rhs[(*r, j)] = C64::new(1.0, 0.0);
            }
        }
        lu.solve_in_place_with_conj(Conj::No, rhs.as_mut());
        // a singular matrix (a free rigid-body motion, an undamped resonance
        // hit exactly) factorises on round-off pivots: its solution is of the
        // order 1 / (eps |S|); flag it by |S|_diag |x| against 1e12 |b|
        let diag = self.pattern.iter().zip(&vals).filter(|(p, _)| p.row == p.col).map(|(_, v)| v.norm()).fold(0.0, f64::max);
        let xmax = (0..self.n_eq).flat_map(|i| (0..loads.len()).map(move |j| (i, j))).map(|(i, j)| rhs[(i, j)].norm()).fold(0.0, f64::max);
        if !(diag * xmax <= 1e12) {
            return Err(RailvibError::Singular(format!(
                "2.5D FE dynamic stiffness at f = {} Hz, k = {k} rad/m is singular or nearly so (a free rigid-body motion, or an undamped resonance at exactly this pair)",
                omega / (2.0 * std::f64::consts::PI))));
        }
        let mut out = Vec::with_capacity(outputs.len() * loads.len());
        for o in outputs {
            for j in 0..loads.len() {
                out.push(match o {
                    Some(r) => rhs[(*r, j)],
                    None => C64::default(),
                });
            }
        }
        if out.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(RailvibError::Singular(format!(
                "2.5D FE dynamic stiffness at f = {} Hz, k = {k} rad/m is singular (a free rigid-body motion or an undamped resonance at exactly this pair)",
                omega / (2.0 * std::f64::consts::PI))));
        }
        Ok(out)
    }

    /// Response at one (omega, k): [output][load], m per (N/m).
    pub fn solve_pair(&self, omega: f64, k: f64, loads: &[(usize, usize)], outputs: &[(usize, usize)]) -> Result<Vec<C64>> {
        let (l, o) = self.resolve(loads, outputs)?;
        self.solve_resolved(omega, k, &l, &o)
    }

    /// Forced response over a grid: `ks[i]` are the wavenumbers of
    /// `omegas[i]`; result per frequency flattened as [k][output][load].
    /// The pairs run in parallel on the call's own pool.
    pub fn solve_grid(&self, omegas: &[f64], ks: &[Vec<f64>], loads: &[(usize, usize)], outputs: &[(usize, usize)]) -> Result<Vec<Vec<C64>>> {
        if ks.len() != omegas.len() {
            return Err(RailvibError::invalid("wavenumbers", ks.len(), &format!("one list per frequency ({})", omegas.len())));
        }
        for (i, &w) in omegas.iter().enumerate() {
            if !(w.is_finite() && w >= 0.0) {
                return Err(RailvibError::invalid(&format!("frequencies[{i}]"), w / (2.0 * std::f64::consts::PI), "must be finite and >= 0 Hz"));
            }
            if let Some(k) = ks[i].iter().find(|k| !k.is_finite()) {
                return Err(RailvibError::invalid(&format!("wavenumbers[{i}]"), k, "must be finite"));
            }
        }
        let (l, o) = self.resolve(loads, outputs)?;
        let pairs: Vec<(usize, usize)> = ks.iter().enumerate().flat_map(|(i, kk)| (0..kk.len()).map(move |j| (i, j))).collect();
        let res: Vec<Result<Vec<C64>>> = crate::parallel::install(|| {
            pairs.par_iter().map(|&(i, j)| self.solve_resolved(omegas[i], ks[i][j], &l, &o)).collect()
        })?;
        let mut out: Vec<Vec<C64>> = ks.iter().map(|kk| Vec::with_capacity(kk.len() * o.len() * l.len())).collect();
        for (&(i, _), r) in pairs.iter().zip(res) {
            out[i].extend(r?);
        }
        Ok(out)
    }

    /// Squared angular frequencies omega^2 (rad^2/s^2) of the free waves of
    /// real wavenumber k: eigenvalues of (K(k), M), sorted by real part.
    pub fn omega_squared_for_wavenumber(&self, k: f64) -> Result<Vec<C64>> {
        if !k.is_finite() {
            return Err(RailvibError::invalid("wavenumber", k, "must be finite"));
        }
        let n = self.n_eq;
        let [k0, k1, k2, k4, m] = self.dense_parts();
        let ik = C64::new(0.0, k);
        let a = Mat::<C64>::from_fn(n, n, |i, j| k0[(i, j)] + ik * k1[(i, j)] + k2[(i, j)] * (k * k) + k4[(i, j)] * k.powi(4));
        let llt = m.llt(Side::Lower).map_err(|_| RailvibError::Singular(
            "the mass matrix is not positive definite (a free DOF without mass)".into()))?;
        let l = llt.L().to_owned();
        // C = L^-1 A L^-H
        let mut x = a.clone();
        l.solve_lower_triangular_in_place(x.as_mut());
        let mut c = x.adjoint().to_owned();
        l.solve_lower_triangular_in_place(c.as_mut());
        let c = c.adjoint().to_owned();
        let scale = (0..n).map(|i| c[(i, i)].norm()).fold(0.0, f64::max).max(1e-300);
        let hermitian = (0..n).all(|i| (0..=i).all(|j| (c[(i, j)] - c[(j, i)].conj()).norm() <= 1e-10 * scale));
        let mut ev: Vec<C64> = if hermitian {
            let h = Mat::<C64>::from_fn(n, n, |i, j| 0.5 * (c[(i, j)] + c[(j, i)].conj()));
            h.self_adjoint_eigenvalues(Side::Lower)
                .map_err(|e| RailvibError::NoConvergence(format!("eigenvalues at k = {k}: {e:?}")))?
                .into_iter()
                .map(C64::from)
                .collect()
        } else {
            c.eigenvalues().map_err(|e| RailvibError::NoConvergence(format!("eigenvalues at k = {k}: {e:?}")))?
        };
        ev.sort_by(|a, b| a.re.total_cmp(&b.re));
        Ok(ev)
    }

    /// Wavenumbers k (rad/m) of the free waves at angular frequency omega:
    /// the finite eigenvalues of the polynomial problem
    /// `(K0 - omega^2 M + k i K1 + k^2 K2 + k^4 K4) q = 0`, all of them (both
    /// directions, propagating and evanescent), unsorted.
    pub fn wavenumbers_for_frequency(&self, omega: f64) -> Result<Vec<C64>> {
        if !(omega.is_finite() && omega >= 0.0) {
            return Err(RailvibError::invalid("omega", omega, "must be finite and >= 0 rad/s"));
        }
        let n = self.n_eq;
        let [k0, k1, k2, k4, m] = self.dense_parts();
        let i1 = C64::new(0.0, 1.0);
        let a0 = Mat::<C64>::from_fn(n, n, |i, j| k0[(i, j)] - m[(i, j)] * (omega * omega));
        let a1 = Mat::<C64>::from_fn(n, n, |i, j| i1 * k1[(i, j)]);
        // companion form of sum_p k^p A_p: z = [q, k q, ..., k^(d-1) q],
        // L0 z = k L1 z with L0 = [0 I ..; ..; -A0 -A1 ... -A_{d-1}],
        // L1 = diag(I, ..., I, A_d)
        let coeffs: Vec<Mat<C64>> = if self.has_beams {
            vec![a0, a1, k2.clone(), Mat::zeros(n, n), k4.clone()]
        } else {
            vec![a0, a1, k2.clone()]
        };
        let d = coeffs.len() - 1;
        let size = d * n;
        let mut l0 = Mat::<C64>::zeros(size, size);
        let mut l1 = Mat::<C64>::zeros(size, size);
        for b in 0..d - 1 {
            for i in 0..n {
                l0[(b * n + i, (b + 1) * n + i)] = C64::new(1.0, 0.0);
                l1[(b * n + i, b * n + i)] = C64::new(1.0, 0.0);
            }
        }
        for p in 0..d {
            for i in 0..n {
                for j in 0..n {
                    l0[((d - 1) * n + i, p * n + j)] = -coeffs[p][(i, j)];
                }
            }
        }
        for i in 0..n {
            for j in 0..n {
                l1[((d - 1) * n + i, (d - 1) * n + j)] = coeffs[d][(i, j)];
            }
        }
        let ge = l0.generalized_eigen(l1.as_ref())
            .map_err(|e| RailvibError::NoConvergence(format!("wavenumber eigenvalues at omega = {omega}: {e:?}")))?;
        let (sa, sb) = (ge.S_a(), ge.S_b());
        let mut ks = Vec::new();
        for i in 0..size {
            let (a, b) = (sa[i], sb[i]);
            if b.norm() > 1e-12 * a.norm() && b.norm() > 0.0 {
                let k = a / b;
                if k.re.is_finite() && k.im.is_finite() {
                    ks.push(k);
                }
            }
        }
        Ok(ks)
    }
}
