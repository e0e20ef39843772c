//! 2.5D finite elements coupled to the 2.5D boundary elements (thesis eqs.
//! 2.16-2.21): a structure (tunnel lining, slab, a block of soil) meshed with
//! the solid elements of [`crate::fe25d`] in contact with the BE ground of
//! [`crate::bem`].
//!
//! Conventions: those of both parts (time `exp(+i omega t)`, field
//! `exp(-i k x)`, z downward, SI units).  The FE nodes on the interface are
//! the BE nodes there (pairs `(fe node, be node)` at the same point).
//!
//! Coupling.  On the interface the BE traction `t^(d)` of sub-domain d is
//! the traction on d with d's OUTWARD normal, i.e. the force per area the
//! structure applies to the soil; the soil applies `-t^(d)` to the
//! structure, whose consistent nodal forces are (thesis eq. 2.19)
//!
//!   F_I = -sum_d T^(d) t^(d),   T_ab = int N_a N_b J ds   (per component),
//!
//! over the interface elements of d.  The unknowns are the displacements of
//! every BE node (shared with the FE at the interface), the unknown BE
//! tractions (one triple per sub-domain at an interface node: several BE
//! sub-domains may touch the structure; one triple shared with the sign of
//! each side at a BE-BE interface node; at the other nodes the boundary
//! conditions `ca u + cb t = cc` of the BE model give t or u), and the FE
//! displacements off the interface.  The equations are the BE equations of
//! every sub-domain and the FE equations
//!
//!   S_II u_I + S_IR u_R + sum_d T^(d) t^(d) = F_I,   S_RI u_I + S_RR u_R = F_R,
//!
//! the system of eq. 2.21 written with the BE equations `H u = G t` rather
//! than `G^-1 H u = t` (no inverse of G).
//!
//! Solver: the FE DOFs off the interface (R) are condensed first with the
//! sparse LU of S_RR (symbolic analysis once per model):
//! `S_c = S_II - S_IR S_RR^-1 S_RI`, `F_c = F_I - S_IR S_RR^-1 F_R`, so that
//! the dense system has only the BE unknowns (the interface displacements
//! and tractions and the BE nodes' unknowns); a lining meshed several
//! elements thick, or a slab and a track on it, would otherwise enlarge the
//! dense LU, whose cost grows with the cube of its size, while the sparse
//! condensation costs about one sparse solve per interface DOF.  The FE
//! displacements at R outputs are recovered as
//! `u_R = S_RR^-1 F_R - S_RR^-1 S_RI u_I`.

use crate::bem::solver::blocks::{shape_functions, DomainBlocks};
use crate::bem::solver::{lu_solve, solve_grid_pairs, Model as BeModel, Problem, Timing};
use crate::error::{RailvibError, Result};
use mirror::{Mirror, SignedMap, SIGN};
use crate::fe25d::model::FeModel;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{Argsort, Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Conj, Mat};
use num_complex::Complex64 as C64;
use std::collections::HashMap;
use std::time::Instant;

mod mirror;
#[cfg(test)]
mod tests;

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

/// A unit point force (1 N at x = 0, flat in k) at a node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Load {
    /// at an FE node (component 0 x, 1 y, 2 z)
    Fe { node: usize, component: usize },
    /// at a BE node off the interface with a traction boundary condition
    /// (applied as the traction `N_node / w`, `w = int N_node J`, as the BE model does)
    Be { node: usize, component: usize },
}

/// A receiver: the displacement (x, y, z) at an FE node or at a point of a BE element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Output {
    Fe { node: usize },
    Be { element: usize, xi: f64 },
    /// a point (y, z) inside BE sub-domain `domain` (by the boundary integral
    /// representation; the sub-domain must have no truncated ends)
    Interior { domain: usize, y: f64, z: f64 },
}

/// How the traction component of a (sub-domain, node) enters.
#[derive(Clone, Copy, Debug)]
enum Traction {
    /// `t = sign x[col]`
    Unknown(usize, f64),
    /// from the boundary condition `ca u + cb t = cc`: `t = (cc - ca u) / cb`
    Bc(C64, C64),
}

/// The sparse FE condensation plan (see the module doc).
struct Condensation {
    /// number of interface DOFs (3 per interface pair) and of the others
    n_i: usize,
    n_r: usize,
    /// entries of S by block: (row, col, index into the pattern)
    ii: Vec<(usize, usize, usize)>,
    ir: Vec<(usize, usize, usize)>,
    ri: Vec<(usize, usize, usize)>,
    /// S_RR: pattern indices in the order of its symbolic matrix
    rr: Vec<usize>,
    rr_symbolic: Option<(SymbolicSparseColMat<usize>, Argsort<usize>, SymbolicLu<usize>)>,
    /// per FE equation: Ok(interface position) or Err(R position)
    place: Vec<std::result::Result<usize, usize>>,
}

/// The coupled model (FE section borrowed, BE model owned).
pub struct Coupled<'a> {
    fe: &'a FeModel,
    be: BeModel,
    /// (fe node, be node)
    interface: Vec<(usize, usize)>,
    /// per BE node and component: the column of u (None: u = 0)
    u_col: Vec<[Option<usize>; 3]>,
    /// per sub-domain, per local node, per component
    traction: Vec<Vec<[Traction; 3]>>,
    /// first row of each sub-domain's BE equations; then the FE rows
    be_row0: Vec<usize>,
    fe_row0: usize,
    n: usize,
    /// per sub-domain: its interface elements (element index)
    interface_elements: Vec<Vec<usize>>,
    /// per sub-domain: (element, node) of the elements off the interface that
    /// touch it at an end node (their traction there is from the node's
    /// boundary condition)
    side: Vec<Vec<(usize, usize)>>,
    cond: Condensation,
    loads: Vec<Load>,
    /// BE loads: (load, sub-domain, local node, component, 1 / w)
    be_loads: Vec<(usize, usize, usize, usize, f64)>,
    outputs: Vec<Output>,
    /// the unknown tractions are solved for as `t / traction_scale` and the
    /// FE equations divided by it (a shear modulus of the ground, Pa), so
    /// that the dense system's columns and rows are of one order (the
    /// stiffness is ~mu where the influence coefficients G are ~1 / mu)
    traction_scale: f64,
    /// the mirror symmetry y -> -y when the whole model has it (see [`mirror`])
    mirror: Option<Mirror>,
    /// solve by the mirror symmetry when there is one (else the full system)
    use_mirror: bool,
}

impl<'a> Coupled<'a> {
    /// Validate and set up.  `be_problem`'s own loads and outputs must be
    /// empty (the coupled model's are `loads` and `outputs`); its boundary
    /// conditions at interface nodes are ignored.
    pub fn new(fe: &'a FeModel, mut be_problem: Problem, interface: &[(usize, usize)], loads: &[Load], outputs: &[Output]) -> Result<Coupled<'a>> {
        be_problem.loads.clear();
        be_problem.outputs.clear();
        let n_be = be_problem.nodes.len();
        if interface.is_empty() {
            return Err(RailvibError::invalid("interface", "no node pairs", "the FE section and the BE mesh must share at least one element edge"));
        }
        let mut fe_of_be: Vec<Option<usize>> = vec![None; n_be];
        let mut be_of_fe: Vec<Option<usize>> = vec![None; fe.n_nodes()];
        for (p, &(nf, nb)) in interface.iter().enumerate() {
            let label = format!("interface[{p}]");
            if nf >= fe.n_nodes() {
                return Err(RailvibError::invalid(&label, format!("({nf}, {nb})"), &format!("FE node must be in [0, {}]", fe.n_nodes() - 1)));
            }
            if nb >= n_be {
                return Err(RailvibError::invalid(&label, format!("({nf}, {nb})"), &format!("BE node must be in [0, {}]", n_be.saturating_sub(1))));
            }
            if fe_of_be[nb].is_some() || be_of_fe[nf].is_some() {
                return Err(RailvibError::invalid(&label, format!("({nf}, {nb})"), "each FE and BE node may appear in one interface pair only"));
            }
            for c in 0..3 {
                if fe.dof_of(nf, c).is_none() {
                    return Err(RailvibError::invalid(&label, format!("({nf}, {nb})"), &format!("FE node {nf} on the interface has a fixed component {c}: interface nodes must be free")));
                }
            }
            fe_of_be[nb] = Some(nf);
            be_of_fe[nf] = Some(nb);
        }
        let be = BeModel::new(be_problem)?;
        let pr = &be.problem;
        let dn = be.domain_node_lists();
        let nd_of = be.node_domain_lists();
        // interface elements: all three nodes on the interface (a BE element
        // with only some of them would carry a traction the FE does not see);
        // an element off the interface may touch it at an end node, a corner
        // where e.g. the free surface meets the interface: its traction there
        // is that of its own boundary condition, not the interface traction
        // (`side`: its G columns are kept apart, see `domain_matrices_split`)
        let mut interface_elements = vec![Vec::new(); pr.domains.len()];
        let mut side: Vec<Vec<(usize, usize)>> = vec![Vec::new(); pr.domains.len()];
        for (d, dom) in pr.domains.iter().enumerate() {
            for &(e, _) in &dom.elements {
                let el = pr.elements[e];
                let on = el.iter().filter(|&&n| fe_of_be[n].is_some()).count();
                if on == 3 {
                    interface_elements[d].push(e);
                } else if on > 0 && (fe_of_be[el[1]].is_some() || on > 1) {
                    return Err(RailvibError::invalid(
                        &format!("BE elements[{e}]"),
                        format!("{el:?}"),
                        &format!("has {on} of its 3 nodes on the FE-BE interface: an element is either wholly on the interface or touches it at one end node only"),
                    ));
                } else if on == 1 {
                    let n = if fe_of_be[el[0]].is_some() { el[0] } else { el[2] };
                    for c in 0..3 {
                        if pr.bc[n][c].cb == ZERO {
                            return Err(RailvibError::invalid(
                                &format!("bc[{n}][{c}]"),
                                format!("{:?}", pr.bc[n][c]),
                                &format!("BE element {e} meets the FE-BE interface at node {n}: its traction there comes from the boundary condition, which must give it (cb != 0)"),
                            ));
                        }
                    }
                    side[d].push((e, n));
                }
            }
        }
        // unknowns
        let mut n = 0usize;
        let mut next = || {
            n += 1;
            n - 1
        };
        let mut u_col = vec![[None; 3]; n_be];
        let mut traction: Vec<Vec<[Traction; 3]>> = dn.iter().map(|nodes| vec![[Traction::Bc(ZERO, ZERO); 3]; nodes.len()]).collect();
        let local = |d: usize, node: usize| dn[d].binary_search(&node).ok();
        for node in 0..n_be {
            let ds = &nd_of[node];
            if fe_of_be[node].is_some() {
                u_col[node] = [Some(next()), Some(next()), Some(next())];
                for &d in ds {
                    let ii = local(d, node).ok_or_else(|| RailvibError::System(format!("BE node {node} missing in sub-domain {d}")))?;
                    traction[d][ii] = [0, 1, 2].map(|_| Traction::Unknown(next(), 1.0));
                }
            } else if ds.len() == 2 {
                u_col[node] = [Some(next()), Some(next()), Some(next())];
                let cols = [next(), next(), next()];
                for (&d, s) in ds.iter().zip([1.0, -1.0]) {
                    let ii = local(d, node).ok_or_else(|| RailvibError::System(format!("BE node {node} missing in sub-domain {d}")))?;
                    traction[d][ii] = cols.map(|c| Traction::Unknown(c, s));
                }
            } else if let Some(&d) = ds.first() {
                let ii = local(d, node).ok_or_else(|| RailvibError::System(format!("BE node {node} missing in sub-domain {d}")))?;
                for c in 0..3 {
                    let bc = pr.bc[node][c];
                    if bc.cb != ZERO {
                        u_col[node][c] = Some(next());
                        traction[d][ii][c] = Traction::Bc(bc.ca, bc.cb);
                    } else {
                        traction[d][ii][c] = Traction::Unknown(next(), 1.0);
                    }
                }
            }
        }
        let mut be_row0 = Vec::new();
        let mut rows = 0;
        for nodes in dn {
            be_row0.push(rows);
            rows += 3 * nodes.len();
        }
        let fe_row0 = rows;
        rows += 3 * interface.len();
        if rows != n {
            return Err(RailvibError::System(format!("FE-BE layout: {rows} equations for {n} unknowns")));
        }
        let cond = Condensation::new(fe, interface)?;
        let traction_scale = pr.domains.iter().map(|d| d.material.rho * d.material.cs * d.material.cs).fold(0.0, f64::max);
        // loads
        let mut be_loads = Vec::new();
        for (l, &ld) in loads.iter().enumerate() {
            let label = format!("loads[{l}]");
            match ld {
                Load::Fe { node, component } => {
                    if component > 2 || node >= fe.n_nodes() {
                        return Err(RailvibError::invalid(&label, format!("FE node {node}, component {component}"), &format!("node in [0, {}], component 0, 1 or 2", fe.n_nodes() - 1)));
                    }
                    if fe.dof_of(node, component).is_none() {
                        return Err(RailvibError::invalid(&label, format!("FE node {node}, component {component}"), "the loaded DOF is fixed"));
                    }
                }
                Load::Be { node, component } => {
                    if component > 2 || node >= n_be {
                        return Err(RailvibError::invalid(&label, format!("BE node {node}, component {component}"), &format!("node in [0, {}], component 0, 1 or 2", n_be - 1)));
                    }
                    if fe_of_be[node].is_some() {
                        return Err(RailvibError::invalid(&label, format!("BE node {node}"), "is on the FE-BE interface: load the FE node there instead"));
                    }
                    if nd_of[node].len() != 1 {
                        return Err(RailvibError::invalid(&label, format!("BE node {node}"), "point loads must be at a node of one sub-domain (not an interface)"));
                    }
                    let bc = pr.bc[node][component];
                    if bc.ca != ZERO || bc.cb == ZERO {
                        return Err(RailvibError::invalid(&label, format!("BE node {node}, component {component}"), "the loaded node component must have a traction boundary condition (ca = 0, cb != 0)"));
                    }
                    let d = nd_of[node][0];
                    let ii = local(d, node).ok_or_else(|| RailvibError::System(format!("BE node {node} missing in sub-domain {d}")))?;
                    let mut w = 0.0;
                    for &(e, _) in &pr.domains[d].elements {
                        if let Some(a) = pr.elements[e].iter().position(|&m| m == node) {
                            w += be.element_traction_matrix(e)[a].iter().sum::<f64>();
                        }
                    }
                    be_loads.push((l, d, ii, component, 1.0 / w));
                }
            }
        }
        for (o, &out) in outputs.iter().enumerate() {
            let label = format!("outputs[{o}]");
            match out {
                Output::Fe { node } if node >= fe.n_nodes() => {
                    return Err(RailvibError::invalid(&label, format!("FE node {node}"), &format!("must be in [0, {}]", fe.n_nodes() - 1)));
                }
                Output::Be { element, xi } if element >= pr.elements.len() || !(-1.0..=1.0).contains(&xi) => {
                    return Err(RailvibError::invalid(&label, format!("BE element {element}, xi {xi}"), &format!("element in [0, {}], xi in [-1, 1]", pr.elements.len() - 1)));
                }
                Output::Interior { domain, .. } if side.get(domain).is_some_and(|s| !s.is_empty()) => {
                    return Err(RailvibError::invalid(&label, format!("inside sub-domain {domain}"), "receivers inside a sub-domain whose boundary meets the FE-BE interface at a corner are not supported: put the receiver on the boundary"));
                }
                Output::Interior { domain, y, z } => {
                    // checks the point and the sub-domain once
                    be.interior_point_rows(1.0, 0.0, domain, [y, z]).map_err(|e| RailvibError::invalid(&label, format!("({y}, {z}) in sub-domain {domain}"), &e.to_string()))?;
                }
                _ => {}
            }
        }
        Ok(Coupled {
            fe,
            be,
            interface: interface.to_vec(),
            u_col,
            traction,
            be_row0,
            fe_row0,
            n,
            interface_elements,
            side,
            cond,
            loads: loads.to_vec(),
            be_loads,
            outputs: outputs.to_vec(),
            traction_scale,
            mirror: None,
            use_mirror: true,
        }
        .with_mirror())
    }

    /// Look for the mirror symmetry y -> -y of the whole model (see
    /// [`mirror`]): the BE model's, the FE nodes', the interface pairs', the
    /// FE matrices' and the assembled system's at one (omega, k) pair.
    fn with_mirror(mut self) -> Coupled<'a> {
        let cs = self.be.problem.domains.iter().map(|d| d.material.cs).fold(f64::INFINITY, f64::min);
        // two generic pairs (propagating shear waves, k-odd terms non-zero)
        let checks = [(2.0 * std::f64::consts::PI * 13.7, 0.37 * 2.0 * std::f64::consts::PI * 13.7 / cs), (2.0 * std::f64::consts::PI * 41.3, 1.3 * 2.0 * std::f64::consts::PI * 41.3 / cs)];
        let Some((rows, cols, load_parities)) = self.mirror_maps(&checks) else { return self };
        // the BE rows of the nodes at y >= 0 are kept: only those are
        // integrated when there are no BE loads (whose right-hand sides need
        // the rows of both sides)
        let mut prefer = vec![true; self.n];
        let half_rows = self.be.mirror_half_rows();
        for (d, nodes) in self.be.domain_node_lists().iter().enumerate() {
            for (kk, &node) in nodes.iter().enumerate() {
                for c in 0..3 {
                    prefer[self.be_row0[d] + 3 * kk + c] = half_rows[node];
                }
            }
        }
        let Some(mir) = Mirror::new(rows.clone(), &cols, &load_parities, &prefer) else { return self };
        let symmetric = self.system(checks[0].0, checks[0].1, None).is_ok_and(|(a, _)| mirror::dense_is_symmetric(&a, &rows, &cols));
        if symmetric {
            self.mirror = Some(mir);
        }
        self
    }

    /// The signed mirror maps of the dense system's rows and unknowns and
    /// the parities each load excites, None where the model is not symmetric.
    fn mirror_maps(&self, checks: &[(f64, f64)]) -> Option<(SignedMap, SignedMap, Vec<[bool; 2]>)> {
        let mb = self.be.mirror_map()?;
        let coords = self.fe.node_coordinates();
        let extent = coords.iter().flat_map(|p| [p[0].abs(), p[1].abs()]).fold(0.0, f64::max).max(1e-3);
        let mf = mirror::point_mirror(coords, 1e-8 * extent)?;
        mirror::fe_equation_mirror(self.fe, &mf, checks)?;
        let pos: HashMap<usize, usize> = self.interface.iter().enumerate().map(|(p, &(_, nb))| (nb, p)).collect();
        let mut pair_image = Vec::with_capacity(self.interface.len());
        for &(nf, nb) in &self.interface {
            let q = *pos.get(&mb[nb])?;
            if self.interface[q].0 != mf[nf] {
                return None;
            }
            pair_image.push(q);
        }
        let mut cols: SignedMap = vec![(usize::MAX, 1.0); self.n];
        let mut rows: SignedMap = vec![(usize::MAX, 1.0); self.n];
        let dn = self.be.domain_node_lists();
        for (node, &image) in mb.iter().enumerate() {
            for (c, &s) in SIGN.iter().enumerate() {
                match (self.u_col[node][c], self.u_col[image][c]) {
                    (Some(i), Some(j)) => cols[i] = (j, s),
                    (None, None) => {}
                    _ => return None,
                }
            }
        }
        for (d, nodes) in dn.iter().enumerate() {
            for (kk, &node) in nodes.iter().enumerate() {
                let km = nodes.binary_search(&mb[node]).ok()?;
                for (c, &s) in SIGN.iter().enumerate() {
                    rows[self.be_row0[d] + 3 * kk + c] = (self.be_row0[d] + 3 * km + c, s);
                    match (self.traction[d][kk][c], self.traction[d][km][c]) {
                        (Traction::Unknown(i, si), Traction::Unknown(j, sj)) if si == sj => cols[i] = (j, s),
                        (Traction::Bc(ca, cb), Traction::Bc(cam, cbm)) if (ca, cb) == (cam, cbm) => {}
                        _ => return None,
                    }
                }
            }
        }
        for (p, &q) in pair_image.iter().enumerate() {
            for (c, &s) in SIGN.iter().enumerate() {
                rows[self.fe_row0 + 3 * p + c] = (self.fe_row0 + 3 * q + c, s);
            }
        }
        let involution = |m: &SignedMap| m.iter().enumerate().all(|(i, &(j, s))| j < m.len() && m[j] == (i, s));
        if !involution(&rows) || !involution(&cols) {
            return None;
        }
        let load_parities = (self.loads.iter())
            .map(|&ld| {
                let (on_axis, c) = match ld {
                    Load::Fe { node, component } => (mf[node] == node, component),
                    Load::Be { node, component } => (mb[node] == node, component),
                };
                if on_axis { [SIGN[c] > 0.0, SIGN[c] < 0.0] } else { [true, true] }
            })
            .collect();
        Some((rows, cols, load_parities))
    }

    /// Whether the model has the mirror symmetry y -> -y (then
    /// [`Self::solve_pair`] solves the half-size systems of its parities).
    pub fn mirror_symmetric(&self) -> bool {
        self.mirror.is_some()
    }

    /// Solve by the mirror symmetry when the model has it (`on`, the
    /// default) or always the full system (`on = false`: comparisons).
    pub fn set_mirror_symmetry(&mut self, on: bool) {
        self.use_mirror = on;
    }

    /// The sizes of the dense systems each pair solves: the parities'
    /// reduced systems with the symmetry, else the full one.
    pub fn solved_sizes(&self) -> Vec<usize> {
        match (&self.mirror, self.use_mirror) {
            (Some(m), true) => m.sizes(),
            _ => vec![self.n],
        }
    }

    /// Size of the dense system.
    pub fn system_size(&self) -> usize {
        self.n
    }
    /// FE DOFs condensed by the sparse LU (off the interface).
    pub fn condensed_dofs(&self) -> usize {
        self.cond.n_r
    }

    /// The u column of interface DOF p (pair p / 3, component p % 3).
    fn interface_u(&self, p: usize) -> Option<usize> {
        self.u_col[self.interface[p / 3].1][p % 3]
    }

    /// The FE loads as (load index, FE equation).
    fn fe_loads(&self) -> Vec<(usize, usize)> {
        (self.loads.iter().enumerate())
            .filter_map(|(l, ld)| match *ld {
                Load::Fe { node, component } => self.fe.dof_of(node, component).map(|eq| (l, eq)),
                Load::Be { .. } => None,
            })
            .collect()
    }

    /// The dense system `A x = B` of one (omega, k) pair, as [`Self::solve_pair`]
    /// factorises it (benchmarks of the dense solvers on the real matrix).
    pub fn system(&self, omega: f64, kx: f64, k_edge: Option<C64>) -> Result<(Mat<C64>, Mat<C64>)> {
        let blocks = self.be.domain_matrices(omega, kx, k_edge);
        let (s_c, f_c, _) = self.cond.condense(self.fe, omega, kx, &self.fe_loads(), self.loads.len())?;
        Ok(self.fill(&blocks, &s_c, &f_c))
    }

    /// The reduced system of parity `p` (+1 symmetric, -1 antisymmetric) of
    /// one pair (see [`mirror`]) and the load cases it carries; an error
    /// without the mirror symmetry or if no load excites that parity.
    pub fn system_parity(&self, omega: f64, kx: f64, k_edge: Option<C64>, p: f64) -> Result<(Mat<C64>, Mat<C64>, Vec<usize>)> {
        let mir = self.mirror.as_ref().ok_or_else(|| RailvibError::invalid("parity", p, "the model has no mirror symmetry about y = 0: only the full system (parity 0)"))?;
        let (a, b) = self.system(omega, kx, k_edge)?;
        let (a_p, b_p, cases) = mir.reduced(&a, &b, p).ok_or_else(|| RailvibError::invalid("parity", p, "no load excites this parity (a z or x load on y = 0 is symmetric, +1; a y load there antisymmetric, -1)"))?;
        Ok((a_p, b_p, cases.to_vec()))
    }

    /// Solve one (omega, k): displacements [output][component][load].
    pub fn solve_pair(&self, omega: f64, kx: f64, k_edge: Option<C64>, timing: &mut Timing) -> Result<Vec<C64>> {
        let t0 = Instant::now();
        let mirrored = self.use_mirror && self.mirror.is_some();
        let half = mirrored && self.be_loads.is_empty();
        let blocks = self.be.domain_matrices_split_rows(omega, kx, k_edge, &self.side, half);
        let t1 = Instant::now();
        let nl = self.loads.len();
        let (s_c, f_c, x_r) = self.cond.condense(self.fe, omega, kx, &self.fe_loads(), nl)?;
        let t2 = Instant::now();
        let (a, mut rhs) = self.fill(&blocks, &s_c, &f_c);
        let t3 = Instant::now();
        let singular = |e| match e {
            RailvibError::Singular(m) => RailvibError::Singular(format!("FE-BE system at f = {} Hz, k = {kx} rad/m: {m}", omega / (2.0 * std::f64::consts::PI))),
            e => e,
        };
        // the solve time is that of the LUs; the mirror reduction and
        // expansion are assembly
        let mut lu_seconds = 0.0;
        let x = match (&self.mirror, self.use_mirror) {
            (Some(mir), true) => mir
                .solve(&a, &rhs, |a_p, b_p| {
                    let t = Instant::now();
                    let r = lu_solve(a_p, b_p.as_mut());
                    lu_seconds += t.elapsed().as_secs_f64();
                    r
                })
                .map_err(singular)?,
            _ => {
                lu_solve(a, rhs.as_mut()).map_err(singular)?;
                lu_seconds = t3.elapsed().as_secs_f64();
                rhs
            }
        };
        let t4 = Instant::now();
        let n_i = self.cond.n_i;
        // interior receivers: u(p) = G_p t - H_p u
        let mut interior = Vec::new();
        for &op in &self.outputs {
            if let Output::Interior { domain, y, z } = op {
                let (hp, gp) = self.be.interior_point_rows(omega, kx, domain, [y, z])?;
                let nodes = &self.be.domain_node_lists()[domain];
                let mut u = vec![[ZERO; 3]; nl];
                for (kk, &node) in nodes.iter().enumerate() {
                    for c in 0..3 {
                        for l in 0..nl {
                            let uc = self.u_col[node][c].map_or(ZERO, |col| x[(col, l)]);
                            let mut t = match self.traction[domain][kk][c] {
                                Traction::Unknown(col, s) => x[(col, l)] * (s * self.traction_scale),
                                Traction::Bc(ca, cb) => -(ca * uc) / cb,
                            };
                            for &(bl, bd, bk, bc, tval) in &self.be_loads {
                                if (bl, bd, bk, bc) == (l, domain, kk, c) {
                                    t += tval;
                                }
                            }
                            for j in 0..3 {
                                u[l][j] += gp[(j, 3 * kk + c)] * t - hp[(j, 3 * kk + c)] * uc;
                            }
                        }
                    }
                }
                interior.push(u);
            }
        }
        let mut next_interior = 0;
        let mut out = vec![ZERO; self.outputs.len() * 3 * nl];
        let u_of = |col: Option<usize>, l: usize| col.map_or(ZERO, |c| x[(c, l)]);
        for (o, &op) in self.outputs.iter().enumerate() {
            if let Output::Interior { .. } = op {
                for c in 0..3 {
                    for l in 0..nl {
                        out[(o * 3 + c) * nl + l] = interior[next_interior][l][c];
                    }
                }
                next_interior += 1;
                continue;
            }
            for c in 0..3 {
                for l in 0..nl {
                    let v = match op {
                        Output::Interior { .. } => ZERO,
                        Output::Be { element, xi } => {
                            let nsh = shape_functions(xi);
                            let el = self.be.problem.elements[element];
                            (0..3).map(|k| u_of(self.u_col[el[k]][c], l) * nsh[k]).sum()
                        }
                        Output::Fe { node } => match self.fe.dof_of(node, c).map(|eq| self.cond.place[eq]) {
                            None => ZERO,
                            Some(Ok(p)) => u_of(self.interface_u(p), l),
                            Some(Err(r)) => {
                                let xr = x_r.as_ref().ok_or_else(|| RailvibError::System("FE recovery missing".into()))?;
                                let mut v = xr[(r, n_i + l)];
                                for p in 0..n_i {
                                    v -= xr[(r, p)] * u_of(self.interface_u(p), l);
                                }
                                v
                            }
                        },
                    };
                    out[(o * 3 + c) * nl + l] = v;
                }
            }
        }
        if out.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(RailvibError::Singular(format!("non-finite FE-BE solution at omega = {omega}, k_x = {kx}")));
        }
        timing.assembly += (t4 - t0).as_secs_f64() - lu_seconds;
        timing.integrals += (t1 - t0).as_secs_f64();
        timing.fe_condensation += (t2 - t1).as_secs_f64();
        timing.solve += lu_seconds;
        timing.pairs += 1;
        timing.system_size = self.solved_sizes().into_iter().max().unwrap_or(self.n);
        Ok(out)
    }

    /// The dense system: BE equations of every sub-domain, then the
    /// condensed FE equations with the interface forces.
    fn fill(&self, blocks: &[DomainBlocks], s_c: &Mat<C64>, f_c: &Mat<C64>) -> (Mat<C64>, Mat<C64>) {
        let nl = self.loads.len();
        let mut a = Mat::<C64>::zeros(self.n, self.n);
        let mut rhs = Mat::<C64>::zeros(self.n, nl);
        let pr = &self.be.problem;
        let dn = self.be.domain_node_lists();
        for (d, b) in blocks.iter().enumerate() {
            let nodes = &dn[d];
            let r0 = self.be_row0[d];
            for (kk, &node) in nodes.iter().enumerate() {
                for c in 0..3 {
                    let col = 3 * kk + c;
                    let ucol = self.u_col[node][c];
                    match self.traction[d][kk][c] {
                        Traction::Unknown(tc, s) => {
                            let f = s * self.traction_scale;
                            for r in 0..3 * nodes.len() {
                                a[(r0 + r, tc)] -= b.g[(r, col)] * f;
                            }
                        }
                        Traction::Bc(ca, cb) => {
                            if let (Some(uc), true) = (ucol, ca != ZERO) {
                                let f = ca / cb;
                                for r in 0..3 * nodes.len() {
                                    a[(r0 + r, uc)] += b.g[(r, col)] * f;
                                }
                            }
                        }
                    }
                    if let Some(uc) = ucol {
                        for r in 0..3 * nodes.len() {
                            a[(r0 + r, uc)] += b.h[(r, col)];
                        }
                    }
                }
            }
            // the elements touching the interface at a corner node: there
            // t = -(ca / cb) u (no load: loads at interface nodes are refused)
            for (&(_, node), gs) in self.side[d].iter().zip(&b.side) {
                for c in 0..3 {
                    let bc = pr.bc[node][c];
                    if let (Some(uc), true) = (self.u_col[node][c], bc.ca != ZERO) {
                        let f = bc.ca / bc.cb;
                        for r in 0..3 * nodes.len() {
                            a[(r0 + r, uc)] += gs[(r, c)] * f;
                        }
                    }
                }
            }
            for &(l, dl, kk, c, tval) in &self.be_loads {
                if dl == d {
                    for r in 0..3 * nodes.len() {
                        rhs[(r0 + r, l)] += b.g[(r, 3 * kk + c)] * tval;
                    }
                }
            }
        }
        // FE rows: S_c u_I + sum_d T^(d) t^(d) = F_c, divided by the traction scale
        let n_i = self.cond.n_i;
        let inv = 1.0 / self.traction_scale;
        for p in 0..n_i {
            let row = self.fe_row0 + p;
            for q in 0..n_i {
                if let Some(uc) = self.interface_u(q) {
                    a[(row, uc)] += s_c[(p, q)] * inv;
                }
            }
            for l in 0..nl {
                rhs[(row, l)] += f_c[(p, l)] * inv;
            }
        }
        let pos: std::collections::HashMap<usize, usize> = self.interface.iter().enumerate().map(|(p, &(_, nb))| (nb, p)).collect();
        for (d, els) in self.interface_elements.iter().enumerate() {
            for &e in els {
                let t = self.be.element_traction_matrix(e);
                let el = pr.elements[e];
                for (ka, na) in el.iter().enumerate() {
                    let pa = pos[na];
                    let Ok(kb_a) = dn[d].binary_search(na) else { continue };
                    let _ = kb_a;
                    for (kb, nb) in el.iter().enumerate() {
                        let Ok(lb) = dn[d].binary_search(nb) else { continue };
                        for c in 0..3 {
                            if let Traction::Unknown(tc, s) = self.traction[d][lb][c] {
                                a[(self.fe_row0 + 3 * pa + c, tc)] += C64::new(t[ka][kb] * s, 0.0);
                            }
                        }
                    }
                }
            }
        }
        (a, rhs)
    }

    /// Solve all pairs (omega_i, k_ij) in parallel; per frequency a flat vector
    /// [k][output][component][load], and the summed timing.
    pub fn solve_grid(&self, omegas: &[f64], ks: &[Vec<f64>], k_edge: &[Option<C64>]) -> Result<(Vec<Vec<C64>>, Timing)> {
        let per = self.outputs.len() * 3 * self.loads.len();
        solve_grid_pairs(&self.be.problem.domains, omegas, ks, k_edge, per, |w, k, ke, t| self.solve_pair(w, k, ke, t))
    }
}

impl Condensation {
    fn new(fe: &FeModel, interface: &[(usize, usize)]) -> Result<Condensation> {
        let n_eq = fe.n_dof();
        let mut place: Vec<std::result::Result<usize, usize>> = vec![Err(usize::MAX); n_eq];
        let mut is_i = vec![false; n_eq];
        for (p, &(nf, _)) in interface.iter().enumerate() {
            for c in 0..3 {
                let eq = fe.dof_of(nf, c).ok_or_else(|| RailvibError::System(format!("interface FE node {nf} has a fixed DOF")))?;
                place[eq] = Ok(3 * p + c);
                is_i[eq] = true;
            }
        }
        let mut n_r = 0;
        for eq in 0..n_eq {
            if !is_i[eq] {
                place[eq] = Err(n_r);
                n_r += 1;
            }
        }
        let (pattern, _) = fe.pattern_values(0.0, 0.0);
        let (mut ii, mut ir, mut ri, mut rr, mut rr_pairs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (idx, pp) in pattern.iter().enumerate() {
            match (place[pp.row], place[pp.col]) {
                (Ok(a), Ok(b)) => ii.push((a, b, idx)),
                (Ok(a), Err(b)) => ir.push((a, b, idx)),
                (Err(a), Ok(b)) => ri.push((a, b, idx)),
                (Err(a), Err(b)) => {
                    rr.push(idx);
                    rr_pairs.push(Pair::new(a, b));
                }
            }
        }
        let rr_symbolic = if n_r > 0 {
            let (sym, argsort) = SymbolicSparseColMat::try_new_from_indices(n_r, n_r, &rr_pairs)
                .map_err(|e| RailvibError::System(format!("sparse pattern of the condensed FE DOFs: {e:?}")))?;
            let lu = SymbolicLu::try_new(sym.as_ref()).map_err(|e| RailvibError::System(format!("symbolic LU: {e:?}")))?;
            Some((sym, argsort, lu))
        } else {
            None
        };
        Ok(Condensation { n_i: 3 * interface.len(), n_r, ii, ir, ri, rr, rr_symbolic, place })
    }

    /// (S_c, F_c, X = S_RR^-1 [S_RI | F_R]) at (omega, k); `loads` the FE
    /// loads (load index, equation) of `nl` load cases.
    fn condense(&self, fe: &FeModel, omega: f64, k: f64, loads: &[(usize, usize)], nl: usize) -> Result<(Mat<C64>, Mat<C64>, Option<Mat<C64>>)> {
        let (_, vals) = fe.pattern_values(omega, k);
        let n_i = self.n_i;
        let mut s_c = Mat::<C64>::zeros(n_i, n_i);
        for &(a, b, idx) in &self.ii {
            s_c[(a, b)] += vals[idx];
        }
        let mut f_c = Mat::<C64>::zeros(n_i, nl);
        let mut x_r = None;
        if let Some((sym, argsort, lu_sym)) = &self.rr_symbolic {
            let rr_vals: Vec<C64> = self.rr.iter().map(|&i| vals[i]).collect();
            let a = SparseColMat::new_from_argsort(sym.clone(), argsort, &rr_vals).map_err(|e| RailvibError::System(format!("sparse matrix: {e:?}")))?;
            let f = omega / (2.0 * std::f64::consts::PI);
            let lu = Lu::try_new_with_symbolic(lu_sym.clone(), a.as_ref())
                .map_err(|e| RailvibError::Singular(format!("FE part of the FE-BE model off the interface at f = {f} Hz, k = {k} rad/m ({e:?}): is a part of the section free to move?")))?;
            let mut b = Mat::<C64>::zeros(self.n_r, n_i + nl);
            for &(r, p, idx) in &self.ri {
                b[(r, p)] += vals[idx];
            }
            for &(l, eq) in loads {
                if let Err(r) = self.place[eq] {
                    b[(r, n_i + l)] += C64::new(1.0, 0.0);
                }
            }
            lu.solve_in_place_with_conj(Conj::No, b.as_mut());
            for &(p, r, idx) in &self.ir {
                let v = vals[idx];
                for q in 0..n_i {
                    s_c[(p, q)] -= v * b[(r, q)];
                }
                for l in 0..nl {
                    f_c[(p, l)] -= v * b[(r, n_i + l)];
                }
            }
            x_r = Some(b);
        }
        for &(l, eq) in loads {
            if let Ok(p) = self.place[eq] {
                f_c[(p, l)] += C64::new(1.0, 0.0);
            }
        }
        Ok((s_c, f_c, x_r))
    }
}

