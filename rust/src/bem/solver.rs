//! The 2.5D boundary-element model: geometry, sub-domains, boundary
//! conditions, assembly of H and G per (omega, k_x), and the solve.
//!
//! Boundary integral equation per sub-domain d (collocation at the nodes):
//!
//!   c u(P) + CPV int T*(P, X) u(X) dGamma = int U*(P, X) t(X) dGamma,
//!
//! with the 2.5D full-space kernels of [`super::green`] at transform
//! wavenumber -k_x (the adjoint state of the reciprocal theorem, thesis eq.
//! 2.13), `t` the traction on the boundary with the OUTWARD normal of the
//! sub-domain and c the free term: I/2 at the smooth nodes, at a corner that
//! of its interior angle (the static plane-strain and anti-plane corner
//! term, [`setup::corner_free_term`]).
//!
//! Elements: 3-node quadratic line elements (end, mid, end) in (y, z).  The
//! element normal is `(tau_z, -tau_y)` (tau = dX/dxi), reversed for a
//! sub-domain that lists the element as flipped: a surface traversed in +y
//! with z downward has the normal -z (out of the ground below it).
//!
//! Singular integrals (the collocation node on the element): the element is
//! split at the node and integrated with a cubically graded Gauss rule after
//! subtracting the static singularities, which are integrated in closed
//! form: `A ln r` of U* (plane-strain Kelvin + anti-plane) and the
//! `1/r` Cauchy kernel of T*, whose principal value is taken in physical
//! distance (the `ln eps` parts of the two elements meeting at a node cancel).
//!
//! Truncation of open boundaries: an optional "edge element" continues the
//! boundary straight to infinity from its end node, carrying the end node's
//! displacement and traction with the decay `exp(-i kappa s)`, kappa =
//! sqrt(k_e^2 - k_x^2) (Im < 0), k_e the wavenumber of the dominant surface
//! wave (Rayleigh wave) given per frequency.  Its integrals for all the
//! collocation nodes on a common line are accumulated backward along the
//! line, so the cost is one pass.  The running integral is carried relative
//! to the current node, `A_i = int_{D_i}^inf K(s) exp(-i kappa (s - D_i)) ds`
//! (D_i the node's distance behind the end), by
//! `A_i = exp(-i kappa (D_{i+1} - D_i)) A_{i+1} + int_{D_i}^{D_{i+1}} ...`:
//! every factor is at most 1 in modulus, so the integrals stay finite for
//! any distance (above the edge wavenumber, k_x > Re k_e, the edge wave
//! decays like exp(-|kappa| s); the unscaled product
//! `exp(+i kappa D) int exp(-i kappa s) ...` is inf x 0 beyond ~700 / |kappa|).
//!
//! Boundary conditions per node and component (thesis eq. 2.15)
//! `c_a u + c_b t = cc`, with cc the point-force density of the load cases:
//! a unit point force at a node is applied as the traction `1 / w` times the
//! node's shape function, `w = sum int N_node J dxi` over its elements, so
//! that the resultant is exactly 1 N for any element size (thesis app. E).
//! Nodes shared by two sub-domains are interface nodes: continuity of u and
//! `t^(1) = -t^(2)`.
//!
//! Assembly per (omega, k_x): the element integrals depend only on the
//! relative position of collocation point and element, so they are computed
//! once per distinct relative geometry (a uniform straight line -- block
//! Toeplitz H and G -- has ~4 x elements of them instead of nodes x
//! elements), then scattered through a fill plan resolved at set-up.  With
//! the mirror symmetry y -> -y of the whole problem, the systems of the two
//! parities are filled directly in reduced form (the equations and unknowns
//! at y >= 0), from the integrals of those rows only; of each pair of
//! mirror-image edge elements one is integrated and the other reflected.
//!
//! Every kernel term carries `exp(-Re(nu) r)`, `nu = sqrt(k_x^2 - k_{p,s}^2)`;
//! the element integrals and edge segments beyond `Re(nu) r = 50` (below
//! ~1e-17 of the near field) are dropped, which removes most of the work
//! where k_x exceeds the soil's wavenumbers (most of a wavenumber grid at low
//! frequencies), and the fill skips them.  The assembled matrices agree with
//! the full integration to ~1e-9 (relative Frobenius norm; test
//! `bem_fast_assembly_matches_the_reference_integration`).

use super::green::{Kernel, Material, M3, Z3};
use super::quad::gauss_legendre;
use crate::error::{RailvibError, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor, solve};
use faer::{Mat, Par};
use num_complex::Complex64 as C64;
use rayon::prelude::*;
use std::collections::HashMap;
use std::time::Instant;

/// The raw per-domain H and G blocks (for the FE-BE coupling).
pub mod blocks;
mod setup;
#[cfg(test)]
mod assembly_tests;
pub use setup::corner_free_term;

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };
/// |y| below which a node lies on the mirror axis y = 0, m
const AXIS_TOL: f64 = 1e-9;
/// The decay exponent beyond which an integral is dropped: every kernel term
/// carries exp(-Re(nu) r) (K_n(nu r), Re nu > 0 for both waves), so beyond
/// `Re(nu) r = 50` it is below exp(-50) ~ 2e-22 of its near-field size (the
/// polynomial factors in nu r and k_x / k_s stay below ~1e5 there): zero in
/// double precision.  This removes most of the work where k_x exceeds the
/// wavenumbers of the soil (evanescent fields, most of a wavenumber grid at
/// low frequencies).
const NEGLIGIBLE_DECAY: f64 = 50.0;

/// The distance beyond which the kernel `ker` is negligible (see
/// [`NEGLIGIBLE_DECAY`]), m; infinite without decay.
fn negligible_distance(ker: &Kernel) -> f64 {
    let decay = ker.nu_s.re.min(ker.nu_p.re);
    if decay > 0.0 {
        NEGLIGIBLE_DECAY / decay
    } else {
        f64::INFINITY
    }
}

/// Boundary condition of one node component: `ca u + cb t = load`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bc {
    pub ca: C64,
    pub cb: C64,
}

impl Bc {
    pub const FREE: Bc = Bc { ca: ZERO, cb: C64 { re: 1.0, im: 0.0 } };
    pub const FIXED: Bc = Bc { ca: C64 { re: 1.0, im: 0.0 }, cb: ZERO };
}

#[derive(Clone, Debug)]
pub struct DomainSpec {
    pub material: Material,
    /// (element index, flipped normal)
    pub elements: Vec<(usize, bool)>,
}

/// The user's problem description.
#[derive(Clone, Debug)]
pub struct Problem {
    /// (y, z) of each node, m (z downward)
    pub nodes: Vec<[f64; 2]>,
    /// (end, mid, end) node indices
    pub elements: Vec<[usize; 3]>,
    pub domains: Vec<DomainSpec>,
    /// per node and component (x, y, z); ignored at interface nodes
    pub bc: Vec<[Bc; 3]>,
    /// (domain, node): open ends of a domain's boundary that are truncations
    /// (continued by an edge element when an edge wavenumber is given)
    pub truncated_ends: Vec<(usize, usize)>,
    /// unit point loads (node, component 0=x 1=y 2=z)
    pub loads: Vec<(usize, usize)>,
    /// output points (element, xi in [-1, 1])
    pub outputs: Vec<(usize, f64)>,
}

fn shape(xi: f64) -> [f64; 3] {
    [0.5 * xi * (xi - 1.0), 1.0 - xi * xi, 0.5 * xi * (xi + 1.0)]
}
fn dshape(xi: f64) -> [f64; 3] {
    [xi - 0.5, -2.0 * xi, xi + 0.5]
}

/// Geometry of an element at xi: (X, J, tau, normal(unflipped)).
fn geom(x: &[[f64; 2]; 3], xi: f64) -> ([f64; 2], f64, [f64; 2], [f64; 2]) {
    let n = shape(xi);
    let d = dshape(xi);
    let p = [
        n[0] * x[0][0] + n[1] * x[1][0] + n[2] * x[2][0],
        n[0] * x[0][1] + n[1] * x[1][1] + n[2] * x[2][1],
    ];
    let t = [
        d[0] * x[0][0] + d[1] * x[1][0] + d[2] * x[2][0],
        d[0] * x[0][1] + d[1] * x[1][1] + d[2] * x[2][1],
    ];
    let j = (t[0] * t[0] + t[1] * t[1]).sqrt();
    let tau = [t[0] / j, t[1] / j];
    (p, j, tau, [tau[1], -tau[0]])
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum UKind {
    Dof(usize),
    Zero,
}
#[derive(Clone, Copy, Debug, PartialEq)]
enum TKind {
    /// interface: t^(d) = sign * x[dof]
    Shared(usize, f64),
    /// t = (load - ca u)/cb
    Bc(C64, C64),
    /// unknown (displacement prescribed)
    Dof(usize),
}

struct Rules {
    reg: Vec<(Vec<f64>, Vec<f64>)>, // 4, 6, 8, 16 point rules
    sing: (Vec<f64>, Vec<f64>),     // graded rule on [0,1]: (u^3 nodes, weights incl. jacobian 3u^2)
    seg: (Vec<f64>, Vec<f64>),      // 4 points on [0,1]
    tail: (Vec<f64>, Vec<f64>),     // 8 points on [0,1]
    /// the tail panels of the edge integrals, in periods of the fastest oscillation
    tail_panel_periods: f64,
    /// drop the integrals beyond the negligible distance ([`NEGLIGIBLE_DECAY`])
    drop_negligible: bool,
}

fn unit_rule(n: usize) -> (Vec<f64>, Vec<f64>) {
    let (x, w) = gauss_legendre(n);
    (x.iter().map(|x| 0.5 * (x + 1.0)).collect(), w.iter().map(|w| 0.5 * w).collect())
}

impl Rules {
    fn new() -> Rules {
        let (u, w) = unit_rule(20);
        let sing = (u.iter().map(|u| u * u * u).collect(), u.iter().zip(&w).map(|(u, w)| 3.0 * u * u * w).collect());
        Rules {
            reg: vec![gauss_legendre(4), gauss_legendre(6), gauss_legendre(8), gauss_legendre(16)],
            sing,
            seg: unit_rule(4),
            tail: unit_rule(8),
            tail_panel_periods: 1.0,
            drop_negligible: true,
        }
    }
}

/// Edge element data of one domain end: groups of collocation nodes on lines
/// parallel to the edge, sorted by the distance D behind the end.
struct EdgeGroup {
    hp: [f64; 2],
    /// (collocation node, D)
    nodes: Vec<(usize, f64)>,
    singular: bool,
}
struct Edge {
    domain: usize,
    node: usize,
    dir: [f64; 2],
    normal: [f64; 2],
    typical_length: f64,
    groups: Vec<EdgeGroup>,
    /// local index of `node` in its domain (the fill plan)
    local: usize,
    /// with the mirror symmetry: the index of the mirror-image edge
    mirror: Option<usize>,
}

/// Where the integrals against one boundary node of a sub-domain enter the
/// system, resolved once from the unknown layout and the boundary conditions
/// (the per-pair fill then needs no look-ups, see [`scatter`]).
#[derive(Clone, Debug)]
struct NodeTargets {
    /// column of the unknown u_c (the H block adds there); None if u_c = 0
    u: [Option<usize>; 3],
    t: [TTarget; 3],
}

/// How the traction component t_c of a node enters (the G block moves to the
/// left-hand side for an unknown traction, else to the right).
#[derive(Clone, Debug)]
enum TTarget {
    /// `t_c = sign x[col]`: an unknown traction (sign 1) or the interface traction
    Unknown(usize, f64),
    /// t_c = (load - ca u_c) / cb: `u` = (u_c column, ca, cb) when ca != 0;
    /// `loads` = (load case, 1 / w) of the unit point loads on this component
    Bc { u: Option<(usize, C64, C64)>, loads: Vec<(usize, f64)> },
}

/// A map of the full system's equations (rows) and unknowns (columns) onto
/// the matrices being filled: the identity, or one parity of the
/// mirror-reduced system (see [`Parity`]).
struct Layout {
    n: usize,
    /// full row -> row (None: not in this system)
    rows: Vec<Option<usize>>,
    /// full unknown -> (column, factor): an unknown and its mirror image
    /// share the column of the reduced system, with the parity sign
    cols: Vec<Option<(usize, f64)>>,
    /// load case -> right-hand-side column
    loads: Vec<Option<usize>>,
    n_loads: usize,
}

impl Layout {
    fn identity(n: usize, n_loads: usize) -> Layout {
        Layout { n, rows: (0..n).map(Some).collect(), cols: (0..n).map(|c| Some((c, 1.0))).collect(), loads: (0..n_loads).map(Some).collect(), n_loads }
    }
}

/// One parity (+1: symmetric, -1: antisymmetric in y) of the mirror
/// symmetry: the load cases of that parity (z and x loads symmetric, y loads
/// antisymmetric) are solved on the unknowns at y >= 0 with the equations
/// of the nodes at y >= 0 (on the axis: the components of that parity).
struct Parity {
    layout: Layout,
    /// per reduced unknown: the full unknown and, off the axis, its mirror
    /// image with the factor (parity x component sign)
    unknowns: Vec<(usize, Option<(usize, f64)>)>,
    cases: Vec<usize>,
}

/// The integrals of one (omega, k_x) pair, for the rows of `row_half` only
/// when `half`.
struct PairIntegrals {
    half: bool,
    /// per domain: the distinct element integrals (index: `uid`)
    elements: Vec<Vec<[[M3; 3]; 2]>>,
    /// per domain and distinct integral: dropped as negligible (zero; the
    /// fill skips it)
    dropped: Vec<Vec<bool>>,
    /// edge elements: (domain, local index of the edge node, first row of the
    /// collocation node, U, T)
    edges: Vec<(usize, usize, usize, M3, M3)>,
}

/// The fill plan of one sub-domain.
struct DomainFill {
    /// per local node (the order of `domain_nodes`): its first row and its targets
    row0: Vec<usize>,
    targets: Vec<NodeTargets>,
    /// per element position in the domain: the local indices of its 3 nodes
    elem_nodes: Vec<[usize; 3]>,
}

/// A validated, preprocessed model.
pub struct Model {
    pub problem: Problem,
    node_domains: Vec<Vec<usize>>,
    domain_nodes: Vec<Vec<usize>>,
    ukind: Vec<[UKind; 3]>,
    /// per domain, per node: traction kind
    tkind: Vec<HashMap<usize, [TKind; 3]>>,
    n_dof: usize,
    /// rows: per domain, node -> first row
    row_of: Vec<HashMap<usize, usize>>,
    /// per domain: unique integral index for (local collocation index, element position)
    uid: Vec<Vec<u32>>,
    /// per domain: representatives (collocation node, element, flip); those
    /// used by the rows of the mirror-reduced solve first
    reps: Vec<Vec<(usize, usize, bool)>>,
    /// per domain: the number of leading `reps` the mirror-reduced rows use
    reps_half: Vec<usize>,
    /// per domain: where the integrals land in the system (see [`DomainFill`])
    fill: Vec<DomainFill>,
    /// per domain: the free terms of its corner nodes (node -> c); c = I/2
    /// at the others
    corners: Vec<HashMap<usize, [[f64; 3]; 3]>>,
    /// per node: its rows enter the mirror-reduced solve (y >= 0; all nodes
    /// without the symmetry)
    row_half: Vec<bool>,
    edges: Vec<Edge>,
    /// mirror symmetry y -> -y: node map
    mirror: Option<Vec<usize>>,
    /// the full system (no symmetry; test helpers)
    full: Layout,
    /// with the symmetry: the parities with load cases
    parities: Vec<Parity>,
    rules: Rules,
}

/// Timing of one batch (seconds, summed over (f, k) pairs and threads), of
/// the BE and of the FE-BE solvers.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timing {
    /// the integrals, the FE condensation (FE-BE only) and the fill of the system
    pub assembly: f64,
    /// the part of `assembly` spent in the BE element and edge integrals
    pub integrals: f64,
    /// the part of `assembly` spent in the sparse FE condensation (FE-BE only)
    pub fe_condensation: f64,
    /// dense LU and solve
    pub solve: f64,
    pub pairs: usize,
    pub system_size: usize,
}

impl Timing {
    /// Add the timing `t` of one pair.
    fn add(&mut self, t: &Timing) {
        self.assembly += t.assembly;
        self.integrals += t.integrals;
        self.fe_condensation += t.fe_condensation;
        self.solve += t.solve;
        self.pairs += t.pairs;
        self.system_size = t.system_size;
    }
}

fn quant(v: f64, scale: f64) -> i64 {
    (v / scale).round() as i64
}

/// The node map of the mirror symmetry y -> -y if the whole problem (mesh,
/// sub-domains, boundary conditions, truncations, loads) has it.
fn find_mirror(p: &Problem, node_domains: &[Vec<usize>], tol: f64) -> Option<Vec<usize>> {
    let mut idx: HashMap<(i64, i64), usize> = HashMap::new();
    for (n, x) in p.nodes.iter().enumerate() {
        idx.insert((quant(x[0], tol * 100.0), quant(x[1], tol * 100.0)), n);
    }
    let mut m = vec![0usize; p.nodes.len()];
    for (n, x) in p.nodes.iter().enumerate() {
        m[n] = *idx.get(&(quant(-x[0], tol * 100.0), quant(x[1], tol * 100.0)))?;
    }
    for n in 0..p.nodes.len() {
        if p.bc[n] != p.bc[m[n]] || node_domains[n] != node_domains[m[n]] {
            return None;
        }
    }
    for dom in &p.domains {
        let set: std::collections::HashSet<([usize; 3], bool)> = dom.elements.iter().map(|&(e, f)| (p.elements[e], f)).collect();
        for &(e, f) in &dom.elements {
            let el = p.elements[e];
            if !set.contains(&([m[el[2]], m[el[1]], m[el[0]]], f)) {
                return None;
            }
        }
    }
    // (Model::new has checked every index; an unchecked one means no symmetry.)
    for &(d, n) in &p.truncated_ends {
        if !m.get(n).is_some_and(|&mn| p.truncated_ends.contains(&(d, mn))) {
            return None;
        }
    }
    for &(n, _) in &p.loads {
        if m.get(n) != Some(&n) {
            return None;
        }
    }
    Some(m)
}

impl Model {
    /// Checks the problem and resolves everything the per-(omega, k_x)
    /// assembly needs (the steps are in [`setup`]).
    pub fn new(problem: Problem) -> Result<Model> {
        let tol = setup::check_mesh(&problem)?;
        let (node_domains, domain_nodes, incidence) = setup::sub_domains(&problem)?;
        setup::check_truncated_ends(&problem, &incidence)?;
        setup::check_node_sharing(&problem, &node_domains)?;
        let mut edges = setup::truncation_edges(&problem, &incidence)?;
        let corners = setup::free_terms(&problem, &incidence)?;
        let (n_dof, ukind, tkind) = setup::number_unknowns(&problem, &node_domains)?;
        let row_of = setup::number_equations(&domain_nodes, n_dof)?;
        let load_weight = setup::load_weights(&problem, &node_domains, &incidence)?;
        setup::check_outputs(&problem)?;
        // The mirror symmetry y -> -y (when the whole problem has it) halves
        // the solve; its reduced system uses only the rows of the nodes at
        // y >= 0, so only those are assembled.
        let mirror = find_mirror(&problem, &node_domains, tol);
        if let Some(m) = &mirror {
            setup::pair_mirror_edges(&mut edges, m);
        }
        let row_half: Vec<bool> = problem.nodes.iter().map(|x| mirror.is_none() || x[0] >= -AXIS_TOL).collect();
        let unique = setup::unique_integrals(&problem, &domain_nodes, &row_half, tol);
        let fill = setup::fill_plans(&problem, &domain_nodes, &ukind, &tkind, &row_of, &load_weight);
        setup::edge_groups(&problem, &domain_nodes, &mut edges, tol)?;
        let n_loads = problem.loads.len();
        let mut model = Model {
            problem,
            node_domains,
            domain_nodes,
            ukind,
            tkind,
            n_dof,
            row_of,
            uid: unique.uid,
            reps: unique.reps,
            reps_half: unique.reps_half,
            fill,
            corners,
            row_half,
            edges,
            mirror,
            full: Layout::identity(n_dof, n_loads),
            parities: Vec::new(),
            rules: Rules::new(),
        };
        model.parities = model.parity_layouts()?;
        Ok(model)
    }

    pub fn n_dof(&self) -> usize {
        self.n_dof
    }
    /// The free term c of sub-domain d at node n (3 x 3 in x, y, z; row the
    /// load component): I/2 at a smooth node, the corner term at a corner.
    pub fn free_term(&self, d: usize, n: usize) -> [[f64; 3]; 3] {
        self.corners.get(d).and_then(|c| c.get(&n)).copied().unwrap_or([[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]])
    }
    pub fn symmetric(&self) -> bool {
        self.mirror.is_some()
    }
    /// The node map of the mirror symmetry y -> -y of the whole problem
    /// (None without it).
    pub fn mirror_map(&self) -> Option<&[usize]> {
        self.mirror.as_deref()
    }
    /// The element integrals per (omega, k_x) pair: (distinct ones computed,
    /// (collocation node, element) pairs of the rows assembled).
    pub fn element_integral_counts(&self) -> (usize, usize) {
        let half = self.mirror.is_some();
        let mut distinct = 0;
        let mut pairs = 0;
        for (d, nodes) in self.domain_nodes.iter().enumerate() {
            distinct += if half { self.reps_half[d] } else { self.reps[d].len() };
            pairs += nodes.iter().filter(|&&i| !half || self.row_half[i]).count() * self.problem.domains[d].elements.len();
        }
        (distinct, pairs)
    }

    /// Whether every point of element e lies farther than `r` from p: its
    /// nodes are farther than `r` plus half the element's chord (a point of
    /// the quadratic element lies within that of one of its nodes).
    fn element_beyond(&self, p: [f64; 2], e: usize, r: f64) -> bool {
        if !r.is_finite() {
            return false;
        }
        let pr = &self.problem;
        let x = pr.elements[e].map(|n| pr.nodes[n]);
        let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let dmin = d(x[0], p).min(d(x[1], p)).min(d(x[2], p));
        dmin - 0.5 * (d(x[0], x[1]) + d(x[1], x[2])) > r
    }

    /// Integrals over element e (nodes x, flip) for collocation point p:
    /// [U int N_k J, T int N_k J] for k = 0..3.
    ///
    /// The element is integrated in coordinates relative to p: the offsets
    /// X(xi) - p = sum N_k (x_k - p) are then accurate relative to the element
    /// size rather than to |p| (the graded rule of the singular case samples r
    /// down to ~1e-8 of the element length, where the subtracted T - T0/t
    /// would lose ~|p|/r of the digits), and the integrals are a function of
    /// the relative geometry only -- what the unique-integral keys assume.
    fn element_integrals(&self, ker: &Kernel, p: [f64; 2], e: usize, flip: bool) -> [[M3; 3]; 2] {
        let pr = &self.problem;
        let x = pr.elements[e].map(|n| [pr.nodes[n][0] - p[0], pr.nodes[n][1] - p[1]]);
        let s = if flip { -1.0 } else { 1.0 };
        let mut out = [[Z3; 3]; 2];
        let len = ((x[2][0] - x[0][0]).powi(2) + (x[2][1] - x[0][1]).powi(2)).sqrt();
        let mut dmin = f64::INFINITY;
        let mut sing = None;
        for (k, xk) in x.iter().enumerate() {
            let d = (xk[0] * xk[0] + xk[1] * xk[1]).sqrt();
            if d < 1e-9 * len {
                sing = Some(k);
            }
            dmin = dmin.min(d);
        }
        let add = |out: &mut [[M3; 3]; 2], u: &M3, t: &M3, w: [f64; 3]| {
            for k in 0..3 {
                for a in 0..3 {
                    for b in 0..3 {
                        out[0][k][a][b] += u[a][b] * w[k];
                        out[1][k][a][b] += t[a][b] * w[k];
                    }
                }
            }
        };
        match sing {
            None => {
                // the rule by the distance in element lengths; the margin
                // resolves exact ties (a uniform mesh puts nodes at multiples
                // of the element length) to the finer rule for every element,
                // not by the rounding of the coordinates
                let rho = dmin / len * (1.0 - 1e-6);
                let r = if rho > 6.0 { 0 } else if rho > 3.0 { 1 } else if rho > 1.0 { 2 } else { 3 };
                let (gx, gw) = &self.rules.reg[r];
                for q in 0..gx.len() {
                    let (xq, j, _, nrm) = geom(&x, gx[q]);
                    let (u, t) = ker.eval(xq[0], xq[1], s * nrm[0], s * nrm[1]);
                    let n = shape(gx[q]);
                    let wj = gw[q] * j;
                    add(&mut out, &u, &t, [n[0] * wj, n[1] * wj, n[2] * wj]);
                }
            }
            Some(k0) => {
                let xi0 = [-1.0, 0.0, 1.0][k0];
                let (_, j0, tau0, n0u) = geom(&x, xi0);
                let n0 = [s * n0u[0], s * n0u[1]];
                // static singular parts
                let loga = [ker.log_antiplane, ker.log_inplane, ker.log_inplane];
                let mut t0m = Z3;
                let tt = [0.0, tau0[0], tau0[1]];
                let nn = [0.0, n0[0], n0[1]];
                for a in 1..3 {
                    for b in 1..3 {
                        t0m[a][b] = C64::new(ker.t0 * (tt[a] * nn[b] - tt[b] * nn[a]), 0.0);
                    }
                }
                let (gu, gwt) = &self.rules.sing;
                for side in [1.0f64, -1.0] {
                    let blen = if side > 0.0 { 1.0 - xi0 } else { xi0 + 1.0 };
                    if blen <= 0.0 {
                        continue;
                    }
                    for q in 0..gu.len() {
                        let t = side * blen * gu[q];
                        let xi = xi0 + t;
                        let w = blen * gwt[q];
                        let (xq, j, _, nrm) = geom(&x, xi);
                        let (mut u, mut tr) = ker.eval(xq[0], xq[1], s * nrm[0], s * nrm[1]);
                        let n = shape(xi);
                        let lt = t.abs().ln();
                        // U N J - A ln|t| N J0 ; T N J - T0m N / t  (per k, so do it on the fly)
                        for k in 0..3 {
                            let wk = w * n[k];
                            for a in 0..3 {
                                for b in 0..3 {
                                    let mut uu = u[a][b] * j;
                                    if a == b {
                                        uu -= loga[a] * lt * j0;
                                    }
                                    out[0][k][a][b] += uu * wk;
                                    out[1][k][a][b] += (tr[a][b] * j - t0m[a][b] / t) * wk;
                                }
                            }
                        }
                        let _ = (&mut u, &mut tr);
                    }
                    // closed forms
                    for k in 0..3 {
                        let (c0, c1, c2) = match k {
                            0 => (0.5 * xi0 * (xi0 - 1.0), 0.5 * (2.0 * xi0 - 1.0), 0.5),
                            1 => (1.0 - xi0 * xi0, -2.0 * xi0, -1.0),
                            _ => (0.5 * xi0 * (xi0 + 1.0), 0.5 * (2.0 * xi0 + 1.0), 0.5),
                        };
                        let lb = blen.ln();
                        let lm = |m: i32| blen.powi(m + 1) / (m as f64 + 1.0) * (lb - 1.0 / (m as f64 + 1.0));
                        let sgn = |m: i32| if side > 0.0 { 1.0 } else { (-1.0f64).powi(m) };
                        let logint = c0 * lm(0) * sgn(0) + c1 * lm(1) * sgn(1) + c2 * lm(2) * sgn(2);
                        let fp = if side > 0.0 {
                            c0 * (lb + j0.ln()) + c1 * blen + c2 * blen * blen * 0.5
                        } else {
                            c0 * (-lb - j0.ln()) + c1 * blen - c2 * blen * blen * 0.5
                        };
                        for a in 0..3 {
                            out[0][k][a][a] += loga[a] * j0 * logint;
                            for b in 0..3 {
                                out[1][k][a][b] += t0m[a][b] * fp;
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// Edge-element integrals of one edge: per collocation node (U, T), i.e.
    /// `int_0^inf K(D + s) exp(-i kappa s) ds` with D the node's distance
    /// behind the end (accumulated backward, scaled as in the module doc).
    fn edge_integrals(&self, ker: &Kernel, edge: &Edge, kappa: C64) -> Vec<(usize, M3, M3)> {
        let i1 = C64::new(0.0, 1.0);
        let mut res = Vec::new();
        let (dir, nrm) = (edge.dir, edge.normal);
        let ev = |sig: f64, hp: [f64; 2]| ker.eval(sig * dir[0] + hp[0], sig * dir[1] + hp[1], nrm[0], nrm[1]);
        let loga = [ker.log_antiplane, ker.log_inplane, ker.log_inplane];
        let mut t0e = Z3;
        let dd = [0.0, dir[0], dir[1]];
        let nn = [0.0, nrm[0], nrm[1]];
        for a in 1..3 {
            for b in 1..3 {
                t0e[a][b] = C64::new(ker.t0 * (dd[a] * nn[b] - dd[b] * nn[a]), 0.0);
            }
        }
        let decay = ker.nu_s.re.min(ker.nu_p.re) + (-kappa.im);
        let osc = kappa.norm() + ker.nu_s.norm().max(ker.nu_p.norm());
        let r_cut = if self.rules.drop_negligible { negligible_distance(ker) } else { f64::INFINITY };
        // the least distance from the collocation node to the edge points
        // sigma in [a, b] (the group's line is at the perpendicular offset hp)
        let beyond = |a: f64, b: f64, hp: [f64; 2]| {
            let along = if a <= 0.0 && b >= 0.0 { 0.0 } else { a.abs().min(b.abs()) };
            (along * along + hp[0] * hp[0] + hp[1] * hp[1]).sqrt() > r_cut
        };
        for g in &edge.groups {
            let m = g.nodes.len();
            let mut acc_u = Z3;
            let mut acc_t = Z3;
            // tail start
            let d_last = g.nodes[m - 1].1;
            let tail0 = if g.singular && m == 1 { edge.typical_length } else { d_last };
            // tail
            // the tail integrand varies on the scales 1/osc (oscillation) and 1/decay
            let span = if decay > 0.0 { 16.0 / decay } else { 1e4 * edge.typical_length };
            // 8 Gauss points per period of the fastest oscillation (osc bounds
            // the sum of the kernel's and the edge wave's wavenumbers): ~1e-10
            // relative per panel, below the truncation exp(-16) of the span
            let panel = (self.rules.tail_panel_periods * 2.0 * std::f64::consts::PI / osc).min(span / 8.0).max(1e-3 * edge.typical_length);
            let npan = if beyond(tail0, f64::INFINITY, g.hp) { 0 } else { ((span / panel).ceil() as usize).clamp(1, 40000) };
            let (tu, tw) = &self.rules.tail;
            for pnl in 0..npan {
                let a0 = tail0 + pnl as f64 * panel;
                for q in 0..tu.len() {
                    let sig = a0 + panel * tu[q];
                    let (u, t) = ev(sig, g.hp);
                    let w = (-i1 * kappa * (sig - d_last)).exp() * (panel * tw[q]);
                    for a in 0..3 {
                        for b in 0..3 {
                            acc_u[a][b] += u[a][b] * w;
                            acc_t[a][b] += t[a][b] * w;
                        }
                    }
                }
            }
            if g.singular && m == 1 {
                // segment [0, tail0] singular
                self.singular_edge_segment(&ev, kappa, tail0, &loga, &t0e, &mut acc_u, &mut acc_t);
                res.push((g.nodes[0].0, acc_u, acc_t));
                continue;
            }
            let mut out_rev = Vec::with_capacity(m);
            out_rev.push((g.nodes[m - 1].0, g.nodes[m - 1].1));
            let mut store = vec![(Z3, Z3); m];
            store[m - 1] = (acc_u, acc_t);
            for idx in (0..m - 1).rev() {
                let (da, db) = (g.nodes[idx].1, g.nodes[idx + 1].1);
                let l = db - da;
                // A_idx = exp(-i kappa l) A_{idx+1} + int_da^db K e^{-i kappa (sig - da)}
                let carry = (-i1 * kappa * l.max(0.0)).exp();
                for a in 0..3 {
                    for b in 0..3 {
                        acc_u[a][b] *= carry;
                        acc_t[a][b] *= carry;
                    }
                }
                if g.singular && idx == 0 && da.abs() < 1e-9 * edge.typical_length {
                    self.singular_edge_segment(&ev, kappa, l, &loga, &t0e, &mut acc_u, &mut acc_t);
                } else if l > 0.0 && !beyond(da, db, g.hp) {
                    let (su, sw) = &self.rules.seg;
                    for q in 0..su.len() {
                        let sig = da + l * su[q];
                        let (u, t) = ev(sig, g.hp);
                        let w = (-i1 * kappa * (sig - da)).exp() * (l * sw[q]);
                        for a in 0..3 {
                            for b in 0..3 {
                                acc_u[a][b] += u[a][b] * w;
                                acc_t[a][b] += t[a][b] * w;
                            }
                        }
                    }
                }
                store[idx] = (acc_u, acc_t);
            }
            for (idx, &(node, _)) in g.nodes.iter().enumerate() {
                let (u, t) = store[idx];
                res.push((node, u, t));
            }
        }
        res
    }

    #[allow(clippy::too_many_arguments)]
    fn singular_edge_segment<F: Fn(f64, [f64; 2]) -> (M3, M3)>(
        &self,
        ev: &F,
        kappa: C64,
        l: f64,
        loga: &[C64; 3],
        t0e: &M3,
        acc_u: &mut M3,
        acc_t: &mut M3,
    ) {
        let i1 = C64::new(0.0, 1.0);
        let (gu, gw) = &self.rules.sing;
        for q in 0..gu.len() {
            let sig = l * gu[q];
            let w = l * gw[q];
            let (u, t) = ev(sig, [0.0, 0.0]);
            let e = (-i1 * kappa * sig).exp();
            let ls = sig.ln();
            for a in 0..3 {
                for b in 0..3 {
                    let mut uu = u[a][b] * e;
                    if a == b {
                        uu -= loga[a] * ls;
                    }
                    acc_u[a][b] += uu * w;
                    acc_t[a][b] += (t[a][b] * e - t0e[a][b] / sig) * w;
                }
            }
        }
        for a in 0..3 {
            acc_u[a][a] += loga[a] * (l * l.ln() - l);
            for b in 0..3 {
                acc_t[a][b] += t0e[a][b] * l.ln();
            }
        }
    }

    /// The element and edge integrals for (omega, kx); k_edge: wavenumber of
    /// the edge wave.  `half`: only those the rows of `row_half` use (all the
    /// mirror-reduced systems read).
    fn integrals(&self, omega: f64, kx: f64, k_edge: Option<C64>, half: bool) -> PairIntegrals {
        let pr = &self.problem;
        let mut elements = Vec::with_capacity(pr.domains.len());
        let mut dropped = Vec::with_capacity(pr.domains.len());
        let mut edges = Vec::new();
        for (d, dom) in pr.domains.iter().enumerate() {
            let ker = Kernel::new(&dom.material, omega, -kx);
            let n_int = if half { self.reps_half[d] } else { self.reps[d].len() };
            let r_cut = if self.rules.drop_negligible { negligible_distance(&ker) } else { f64::INFINITY };
            let drop: Vec<bool> = self.reps[d][..n_int].iter().map(|&(i, e, _)| self.element_beyond(pr.nodes[i], e, r_cut)).collect();
            elements.push(
                (self.reps[d][..n_int].iter().zip(&drop))
                    .map(|(&(i, e, flip), &skip)| if skip { [[Z3; 3]; 2] } else { self.element_integrals(&ker, pr.nodes[i], e, flip) })
                    .collect(),
            );
            dropped.push(drop);
            if let Some(ke) = k_edge {
                let kappa = -C64::new(0.0, 1.0) * (C64::new(kx * kx, 0.0) - ke * ke).sqrt();
                for (ie, edge) in self.edges.iter().enumerate().filter(|(_, e)| e.domain == d) {
                    // With the mirror symmetry, the integrals of the mirror-image
                    // edge at node i are those of this edge at the mirror node,
                    // reflected: S M S, S = diag(1, -1, 1) (U and T are tensors
                    // of the load and response directions; the normal and the
                    // direction of the edge reflect with it).  One edge of
                    // each pair is integrated.
                    let image = match (&self.mirror, edge.mirror) {
                        (Some(m), Some(me)) if half => {
                            if me < ie {
                                continue;
                            }
                            (me != ie).then_some((m, &self.edges[me]))
                        }
                        _ => None,
                    };
                    for (i, u, t) in self.edge_integrals(&ker, edge, kappa) {
                        if !half || self.row_half[i] {
                            edges.push((d, edge.local, self.row_of[d][&i], u, t));
                        }
                        if let Some((m, me)) = image {
                            if self.row_half[m[i]] {
                                edges.push((d, me.local, self.row_of[d][&m[i]], reflect(&u), reflect(&t)));
                            }
                        }
                    }
                }
            }
        }
        PairIntegrals { half, elements, dropped, edges }
    }

    /// Fill A x = B in `lay` from the integrals: per collocation node the free
    /// term c (I/2 at smooth nodes) and, per element, the H and G blocks of its three nodes.
    fn fill(&self, ints: &PairIntegrals, lay: &Layout) -> (Mat<C64>, Mat<C64>) {
        let mut a = Mat::<C64>::zeros(lay.n, lay.n);
        let mut bm = Mat::<C64>::zeros(lay.n, lay.n_loads);
        let rows_of = |row0: usize| [lay.rows[row0], lay.rows[row0 + 1], lay.rows[row0 + 2]];
        for (d, dom) in self.problem.domains.iter().enumerate() {
            let ne_d = dom.elements.len();
            let fill = &self.fill[d];
            for (ii, &i) in self.domain_nodes[d].iter().enumerate() {
                let rows = rows_of(fill.row0[ii]);
                if (ints.half && !self.row_half[i]) || rows.iter().all(Option::is_none) {
                    continue;
                }
                let cm = self.free_term(d, i);
                for (j, r) in rows.iter().enumerate() {
                    for (c, &uk) in self.ukind[i].iter().enumerate() {
                        if let (Some(r), UKind::Dof(col), true) = (*r, uk, cm[j][c] != 0.0) {
                            if let Some((cc, f)) = lay.cols[col] {
                                a[(r, cc)] += C64::new(cm[j][c] * f, 0.0);
                            }
                        }
                    }
                }
                let ids = &self.uid[d][ii * ne_d..(ii + 1) * ne_d];
                for (&id, nodes) in ids.iter().zip(&fill.elem_nodes) {
                    if ints.dropped[d][id as usize] {
                        continue;
                    }
                    let it = &ints.elements[d][id as usize];
                    for k in 0..3 {
                        scatter(&mut a, &mut bm, lay, &rows, &fill.targets[nodes[k]], &it[1][k], &it[0][k]);
                    }
                }
            }
        }
        for &(d, local, row0, u, t) in &ints.edges {
            scatter(&mut a, &mut bm, lay, &rows_of(row0), &self.fill[d].targets[local], &t, &u);
        }
        (a, bm)
    }

    /// Test helper: for each row r and translation direction c, sum_n A[r, u(n, c)]
    /// (index r * 3 + c), i.e. the rigid-body row sums of c + H.
    #[doc(hidden)]
    pub fn debug_h_row_sums(&self, omega: f64, kx: f64) -> Vec<C64> {
        let (a, _) = self.fill(&self.integrals(omega, kx, None, false), &self.full);
        let mut out = vec![ZERO; self.n_dof * 3];
        for r in 0..self.n_dof {
            for node in 0..self.problem.nodes.len() {
                for c in 0..3 {
                    if let UKind::Dof(col) = self.ukind[node][c] {
                        out[r * 3 + c] += a[(r, col)];
                    }
                }
            }
        }
        out
    }

    /// The layouts of the mirror-reduced systems (empty without the symmetry).
    ///
    /// The mirror maps the unknown of (node, component c) to that of the
    /// mirror node with the sign of c (-1 for y), and likewise the rows; a
    /// field of parity p has `x[mirror(i)] = p sign x[i]`, so the unknowns and
    /// the equations at y < 0 follow from those at y >= 0, and on the axis
    /// the components with p sign = -1 vanish.
    fn parity_layouts(&self) -> Result<Vec<Parity>> {
        let Some(m) = &self.mirror else { return Ok(Vec::new()) };
        let n = self.n_dof;
        let sgn = [1.0, -1.0, 1.0];
        let mut dm = vec![(0usize, 1.0); n];
        let mut ypos = vec![0.0; n];
        for node in 0..self.problem.nodes.len() {
            let mn = m[node];
            for c in 0..3 {
                if let (UKind::Dof(i), UKind::Dof(j)) = (self.ukind[node][c], self.ukind[mn][c]) {
                    dm[i] = (j, sgn[c]);
                    ypos[i] = self.problem.nodes[node][0];
                }
            }
            let d0 = self.node_domains[node][0];
            let (tk, tkm) = (&self.tkind[d0][&node], &self.tkind[d0][&mn]);
            for c in 0..3 {
                let gi = match tk[c] {
                    TKind::Shared(i, s) if s > 0.0 => Some(i),
                    TKind::Dof(i) => Some(i),
                    _ => None,
                };
                let gj = match tkm[c] {
                    TKind::Shared(i, s) if s > 0.0 => Some(i),
                    TKind::Dof(i) => Some(i),
                    _ => None,
                };
                if let (Some(i), Some(j)) = (gi, gj) {
                    dm[i] = (j, sgn[c]);
                    ypos[i] = self.problem.nodes[node][0];
                }
            }
        }
        let mut rm = vec![(0usize, 1.0); n];
        let mut rpos = vec![0.0; n];
        for (d, nodes) in self.domain_nodes.iter().enumerate() {
            for &node in nodes {
                let r = self.row_of[d][&node];
                let rmir = self.row_of[d][&m[node]];
                for c in 0..3 {
                    rm[r + c] = (rmir + c, sgn[c]);
                    rpos[r + c] = self.problem.nodes[node][0];
                }
            }
        }
        let tol = AXIS_TOL;
        let nl = self.problem.loads.len();
        let mut parities = Vec::new();
        for parity in [1.0f64, -1.0] {
            let cases: Vec<usize> = (0..nl).filter(|&l| (self.problem.loads[l].1 == 1) == (parity < 0.0)).collect();
            if cases.is_empty() {
                continue;
            }
            let unknowns: Vec<(usize, Option<(usize, f64)>)> = (0..n)
                .filter(|&i| ypos[i] > tol || (ypos[i].abs() <= tol && parity * dm[i].1 > 0.0))
                .map(|i| (i, if ypos[i] > tol { Some((dm[i].0, parity * dm[i].1)) } else { None }))
                .collect();
            let rows: Vec<usize> = (0..n).filter(|&i| rpos[i] > tol || (rpos[i].abs() <= tol && parity * rm[i].1 > 0.0)).collect();
            if unknowns.len() != rows.len() {
                return Err(RailvibError::Singular(format!("symmetry reduction: {} rows vs {} unknowns", rows.len(), unknowns.len())));
            }
            let mut layout = Layout { n: rows.len(), rows: vec![None; n], cols: vec![None; n], loads: vec![None; nl], n_loads: cases.len() };
            for (ri, &r) in rows.iter().enumerate() {
                layout.rows[r] = Some(ri);
            }
            for (cj, &(c, mirror)) in unknowns.iter().enumerate() {
                layout.cols[c] = Some((cj, 1.0));
                if let Some((mc, f)) = mirror {
                    layout.cols[mc] = Some((cj, f));
                }
            }
            for (lj, &l) in cases.iter().enumerate() {
                layout.loads[l] = Some(lj);
            }
            parities.push(Parity { layout, unknowns, cases });
        }
        Ok(parities)
    }

    /// Solve for one (omega, kx): displacements at the outputs, [out][comp][load].
    pub fn solve_pair(&self, omega: f64, kx: f64, k_edge: Option<C64>, timing: &mut Timing) -> Result<Vec<C64>> {
        let t0 = Instant::now();
        let ints = self.integrals(omega, kx, k_edge, self.mirror.is_some());
        let ti = Instant::now();
        let nl = self.problem.loads.len();
        let n = self.n_dof;
        let mut x = Mat::<C64>::zeros(n, nl);
        let mut size = n;
        // assembly = integrals + fill; solve = LU + the mirror expansion
        let (mut t_asm, mut t_solve) = (ti - t0, std::time::Duration::ZERO);
        if self.mirror.is_none() {
            let (a, mut b) = self.fill(&ints, &self.full);
            let t1 = Instant::now();
            lu_solve(a, b.as_mut())?;
            x = b;
            t_asm += t1 - ti;
            t_solve += t1.elapsed();
        }
        for par in &self.parities {
            let t1 = Instant::now();
            let (ar, mut br) = self.fill(&ints, &par.layout);
            let t2 = Instant::now();
            size = par.layout.n;
            lu_solve(ar, br.as_mut())?;
            for (lj, &l) in par.cases.iter().enumerate() {
                for (cj, &(c, mirror)) in par.unknowns.iter().enumerate() {
                    let v = br[(cj, lj)];
                    x[(c, l)] = v;
                    if let Some((mc, f)) = mirror {
                        x[(mc, l)] = v * f;
                    }
                }
            }
            t_asm += t2 - t1;
            t_solve += t2.elapsed();
        }
        // outputs
        let pr = &self.problem;
        let mut out = vec![ZERO; pr.outputs.len() * 3 * nl];
        for (o, &(e, xi)) in pr.outputs.iter().enumerate() {
            let nsh = shape(xi);
            let el = pr.elements[e];
            for k in 0..3 {
                for c in 0..3 {
                    if let UKind::Dof(i) = self.ukind[el[k]][c] {
                        for l in 0..nl {
                            out[(o * 3 + c) * nl + l] += x[(i, l)] * nsh[k];
                        }
                    }
                }
            }
        }
        for v in &out {
            if !(v.re.is_finite() && v.im.is_finite()) {
                return Err(RailvibError::Singular(format!("non-finite BE solution at omega = {omega}, k_x = {kx}")));
            }
        }
        timing.assembly += t_asm.as_secs_f64();
        timing.integrals += (ti - t0).as_secs_f64();
        timing.solve += t_solve.as_secs_f64();
        timing.pairs += 1;
        timing.system_size = size;
        Ok(out)
    }

    /// Solve all pairs (omega_i, k_ij) in parallel: `ks[i]` are the wavenumbers
    /// of frequency i, `k_edge[i]` its edge wavenumber.  Returns per frequency
    /// a flat vector [k][out][comp][load] and the summed timing.
    pub fn solve_grid(&self, omegas: &[f64], ks: &[Vec<f64>], k_edge: &[Option<C64>]) -> Result<(Vec<Vec<C64>>, Timing)> {
        let per = self.problem.outputs.len() * 3 * self.problem.loads.len();
        solve_grid_pairs(&self.problem.domains, omegas, ks, k_edge, per, |w, k, ke, t| self.solve_pair(w, k, ke, t))
    }
}

/// The (f, k) grid of a model over the BE sub-domains `domains`: the input
/// checks, then `solve_pair(omega, k_x, k_edge, timing)` (a flat vector of
/// `per` values) for every pair (omega_i, k_ij) in parallel.  Returns per
/// frequency a flat vector [k][per] and the timing summed over the pairs.
pub fn solve_grid_pairs(
    domains: &[DomainSpec],
    omegas: &[f64],
    ks: &[Vec<f64>],
    k_edge: &[Option<C64>],
    per: usize,
    solve_pair: impl Fn(f64, f64, Option<C64>, &mut Timing) -> Result<Vec<C64>> + Sync,
) -> Result<(Vec<Vec<C64>>, Timing)> {
    if ks.len() != omegas.len() || k_edge.len() != omegas.len() {
        return Err(RailvibError::invalid("wavenumbers", ks.len(), "one wavenumber list (and edge wavenumber) per frequency"));
    }
    for (i, &w) in omegas.iter().enumerate() {
        if !(w.is_finite() && w > 0.0) {
            return Err(RailvibError::invalid(&format!("frequencies[{i}]"), w / (2.0 * std::f64::consts::PI), "must be finite and > 0 Hz"));
        }
        if let Some(k) = ks[i].iter().find(|k| !k.is_finite()) {
            return Err(RailvibError::invalid(&format!("wavenumbers[{i}]"), k, "must be finite"));
        }
    }
    for (i, dom) in domains.iter().enumerate() {
        if !(dom.material.loss_factor > 0.0) && k_edge.iter().any(|k| k.is_some()) {
            return Err(RailvibError::invalid(&format!("domains[{i}].material.loss_factor"), dom.material.loss_factor, "must be > 0 with edge elements"));
        }
    }
    let pairs: Vec<(usize, usize)> = (0..omegas.len()).flat_map(|i| (0..ks[i].len()).map(move |j| (i, j))).collect();
    let results: Vec<Result<(Vec<C64>, Timing)>> = crate::parallel::install(|| {
        pairs
            .par_iter()
            .map(|&(i, j)| {
                let mut t = Timing::default();
                let r = solve_pair(omegas[i], ks[i][j], k_edge[i], &mut t)?;
                Ok((r, t))
            })
            .collect()
    })?;
    let mut out: Vec<Vec<C64>> = ks.iter().map(|k| vec![ZERO; k.len() * per]).collect();
    let mut timing = Timing::default();
    for (&(i, j), r) in pairs.iter().zip(results) {
        let (v, t) = r?;
        out[i][j * per..(j + 1) * per].copy_from_slice(&v);
        timing.add(&t);
    }
    Ok((out, timing))
}

/// Add the H block h (against u of a node) and the G block g (against its
/// traction t^d) to the equations `rows` (the rows of the collocation node's
/// three components in `lay`); M3 index [load j = row component][response c].
#[inline]
fn scatter(a: &mut Mat<C64>, bm: &mut Mat<C64>, lay: &Layout, rows: &[Option<usize>; 3], tg: &NodeTargets, h: &M3, g: &M3) {
    for c in 0..3 {
        if let Some(col) = tg.u[c] {
            add_col(a, lay, rows, col, |j| h[j][c]);
        }
        match &tg.t[c] {
            &TTarget::Unknown(col, s) => add_col(a, lay, rows, col, |j| -(g[j][c] * s)),
            TTarget::Bc { u, loads } => {
                if let &Some((col, ca, cb)) = u {
                    add_col(a, lay, rows, col, |j| g[j][c] * ca / cb);
                }
                for &(l, tval) in loads {
                    if let Some(lc) = lay.loads[l] {
                        for (j, r) in rows.iter().enumerate() {
                            if let Some(r) = *r {
                                bm[(r, lc)] += g[j][c] * tval;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The mirror image y -> -y of a 3x3 tensor block: S M S, S = diag(1, -1, 1).
fn reflect(m: &M3) -> M3 {
    let s = [1.0, -1.0, 1.0];
    std::array::from_fn(|a| std::array::from_fn(|b| m[a][b] * (s[a] * s[b])))
}

/// Add v(j) to the equations `rows` of the full unknown `col` in `lay`.
#[inline]
fn add_col(a: &mut Mat<C64>, lay: &Layout, rows: &[Option<usize>; 3], col: usize, v: impl Fn(usize) -> C64) {
    if let Some((cc, f)) = lay.cols[col] {
        for (j, r) in rows.iter().enumerate() {
            if let Some(r) = *r {
                a[(r, cc)] += v(j) * f;
            }
        }
    }
}

/// Dense LU (partial pivoting, faer, sequential) and solve in place.
pub fn lu_solve(mut a: Mat<C64>, mut rhs: faer::MatMut<'_, C64>) -> Result<()> {
    let n = a.nrows();
    let mut perm = vec![0usize; n];
    let mut perm_inv = vec![0usize; n];
    let par = Par::Seq;
    let mut buf = MemBuffer::new(factor::lu_in_place_scratch::<usize, C64>(n, n, par, Default::default()));
    let (_, p) = factor::lu_in_place(a.as_mut(), &mut perm, &mut perm_inv, par, MemStack::new(&mut buf), Default::default());
    let mut dmax: f64 = 0.0;
    let mut dmin = f64::INFINITY;
    for i in 0..n {
        let d = a[(i, i)].norm();
        dmax = dmax.max(d);
        dmin = dmin.min(d);
    }
    if !(dmin > 1e-14 * dmax) {
        return Err(RailvibError::Singular(format!("BE system of size {n} is singular (pivot ratio {:.2e})", dmin / dmax)));
    }
    let mut buf2 = MemBuffer::new(solve::solve_in_place_scratch::<usize, C64>(n, rhs.ncols(), par));
    solve::solve_in_place(a.as_ref(), a.as_ref(), p, rhs.as_mut(), par, MemStack::new(&mut buf2));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The thesis meshes: flat lines of 80 elements of 0.6 m from y = -24 to
    /// 24 m, the surface and (two layers) an interface at 3 m; free surface,
    /// truncated line ends, a vertical load at y = 0.
    fn lines(layers: usize) -> Problem {
        let soils = [
            Material { cp: 240.0, cs: 120.0, rho: 1800.0, loss_factor: 0.1 },
            Material { cp: 400.0, cs: 200.0, rho: 1900.0, loss_factor: 0.05 },
        ];
        let (ne, h) = (80usize, 0.6);
        let nline = 2 * ne + 1;
        let mut nodes = Vec::new();
        let mut elements = Vec::new();
        for l in 0..layers {
            nodes.extend((0..nline).map(|i| [-24.0 + 0.5 * h * i as f64, 3.0 * l as f64]));
            let o = l * nline;
            elements.extend((0..ne).map(|e| [o + 2 * e, o + 2 * e + 1, o + 2 * e + 2]));
        }
        let mut domains = Vec::new();
        let mut ends = Vec::new();
        for (l, &material) in soils.iter().enumerate().take(layers) {
            // layer l: line l above (normal up), line l+1 below (flipped)
            let mut els: Vec<(usize, bool)> = (0..ne).map(|e| (l * ne + e, false)).collect();
            ends.extend([(l, l * nline), (l, l * nline + nline - 1)]);
            if l + 1 < layers {
                els.extend((0..ne).map(|e| ((l + 1) * ne + e, true)));
                ends.extend([(l, (l + 1) * nline), (l, (l + 1) * nline + nline - 1)]);
            }
            domains.push(DomainSpec { material, elements: els });
        }
        let nn = nodes.len();
        Problem { nodes, elements, domains, bc: vec![[Bc::FREE; 3]; nn], truncated_ends: ends, loads: vec![(ne, 2)], outputs: vec![(40, 0.0), (50, 0.0)] }
    }

    /// The weight of a unit point load at an end node joining two straight
    /// quadratic elements of length h: 2 int N_end J dxi = 2 h / 6.
    const LOAD_WEIGHT: f64 = 0.6 / 3.0;

    /// Reference assembly: every (collocation node, element) integral computed
    /// directly, scattered through the unknown layout (`ukind`, `tkind`).
    fn assemble_direct(m: &Model, omega: f64, kx: f64, k_edge: Option<C64>) -> (Mat<C64>, Mat<C64>) {
        let pr = &m.problem;
        let mut a = Mat::<C64>::zeros(m.n_dof, m.n_dof);
        let mut bm = Mat::<C64>::zeros(m.n_dof, pr.loads.len());
        let add = |a: &mut Mat<C64>, bm: &mut Mat<C64>, d: usize, i: usize, node: usize, h: &M3, g: &M3| {
            let row0 = m.row_of[d][&i];
            for c in 0..3 {
                if let UKind::Dof(col) = m.ukind[node][c] {
                    for j in 0..3 {
                        a[(row0 + j, col)] += h[j][c];
                    }
                }
                match m.tkind[d][&node][c] {
                    TKind::Shared(col, s) => (0..3).for_each(|j| a[(row0 + j, col)] -= g[j][c] * s),
                    TKind::Dof(col) => (0..3).for_each(|j| a[(row0 + j, col)] -= g[j][c]),
                    TKind::Bc(ca, cb) => {
                        if let UKind::Dof(col) = m.ukind[node][c] {
                            (0..3).for_each(|j| a[(row0 + j, col)] += g[j][c] * ca / cb);
                        }
                        for (l, &(ln, lc)) in pr.loads.iter().enumerate() {
                            if (ln, lc) == (node, c) {
                                (0..3).for_each(|j| bm[(row0 + j, l)] += g[j][c] / LOAD_WEIGHT);
                            }
                        }
                    }
                }
            }
        };
        for (d, dom) in pr.domains.iter().enumerate() {
            let ker = Kernel::new(&dom.material, omega, -kx);
            for &i in &m.domain_nodes[d] {
                let cm = m.free_term(d, i);
                for j in 0..3 {
                    for c in 0..3 {
                        if let UKind::Dof(col) = m.ukind[i][c] {
                            a[(m.row_of[d][&i] + j, col)] += cm[j][c];
                        }
                    }
                }
                for &(e, flip) in &dom.elements {
                    let it = m.element_integrals(&ker, pr.nodes[i], e, flip);
                    for (k, &node) in pr.elements[e].iter().enumerate() {
                        add(&mut a, &mut bm, d, i, node, &it[1][k], &it[0][k]);
                    }
                }
            }
            if let Some(ke) = k_edge {
                let kappa = -C64::new(0.0, 1.0) * (C64::new(kx * kx, 0.0) - ke * ke).sqrt();
                for edge in m.edges.iter().filter(|e| e.domain == d) {
                    for (i, u, t) in m.edge_integrals(&ker, edge, kappa) {
                        add(&mut a, &mut bm, d, i, edge.node, &t, &u);
                    }
                }
            }
        }
        (a, bm)
    }

    /// max |x - y| over the rows kept, relative to max |y|
    fn rel_diff(x: &Mat<C64>, y: &Mat<C64>, rows: &[usize]) -> f64 {
        let (mut dmax, mut ymax) = (0.0f64, 0.0f64);
        for c in 0..y.ncols() {
            for &r in rows {
                dmax = dmax.max((x[(r, c)] - y[(r, c)]).norm());
                ymax = ymax.max(y[(r, c)].norm());
            }
        }
        dmax / ymax
    }

    /// A flat free surface from -half to half (element length h), one
    /// domain of the soft soil, truncated ends, a z load at y = 0.
    pub(super) fn wide_line(half: f64, h: f64, out_y: &[f64]) -> Problem {
        let ne = (2.0 * half / h).round() as usize;
        let nn = 2 * ne + 1;
        let nodes: Vec<[f64; 2]> = (0..nn).map(|i| [-half + 0.5 * h * i as f64, 0.0]).collect();
        let elements: Vec<[usize; 3]> = (0..ne).map(|e| [2 * e, 2 * e + 1, 2 * e + 2]).collect();
        let outputs = out_y.iter().map(|&y| (((y + half) / h).floor() as usize, -1.0)).collect();
        let material = Material { cp: 240.0, cs: 120.0, rho: 1800.0, loss_factor: 0.1 };
        Problem {
            nodes,
            elements,
            domains: vec![DomainSpec { material, elements: (0..ne).map(|e| (e, false)).collect() }],
            bc: vec![[Bc::FREE; 3]; nn],
            truncated_ends: vec![(0, 0), (0, nn - 1)],
            loads: vec![(ne, 2)],
            outputs,
        }
    }

    #[test]
    fn bem_edge_integrals_finite_over_long_distances() {
        // 150 Hz, k_x = 13.1 rad/m above the Rayleigh wavenumber (8.4 rad/m):
        // the edge wave decays as exp(-10 s) along the line, so over the 72 m
        // from the far end exp(-i kappa s) underflows where exp(+i kappa D)
        // overflows.  Every edge integral must stay finite and the solve too.
        let omega = 2.0 * std::f64::consts::PI * 150.0;
        let kx = 13.106;
        let ke = omega / (0.9325 * 120.0 * C64::new(1.0, 0.1).sqrt());
        let model = Model::new(wide_line(36.0, 0.25, &[6.0, 10.0])).unwrap();
        let ker = Kernel::new(&model.problem.domains[0].material, omega, -kx);
        let kappa = -C64::new(0.0, 1.0) * (C64::new(kx * kx, 0.0) - ke * ke).sqrt();
        for edge in &model.edges {
            for (i, u, t) in model.edge_integrals(&ker, edge, kappa) {
                let bad = u.iter().chain(t.iter()).flatten().any(|v| !(v.re.is_finite() && v.im.is_finite()));
                let dist = (model.problem.nodes[i][0] - model.problem.nodes[edge.node][0]).abs();
                assert!(!bad, "edge at node {}: non-finite integral for collocation node {i} ({dist} m from the end)", edge.node);
            }
        }
        let mut t = Timing::default();
        let u = model.solve_pair(omega, kx, Some(ke), &mut t).unwrap();
        assert!(u.iter().all(|v| v.re.is_finite() && v.im.is_finite()));
    }

    #[test]
    fn bem_unique_integral_fill_matches_direct_assembly() {
        for layers in [1usize, 2] {
            let model = Model::new(lines(layers)).unwrap();
            assert!(model.symmetric());
            // flat uniform lines: one integral per distinct offset 2 e - i of an
            // element's first node from the collocation node (4 x 80 - 1 per
            // pair of lines), not one per (node, element)
            let per_line = 4 * 80 - 1;
            let expect = if layers == 1 { vec![per_line] } else { vec![4 * per_line, per_line] };
            assert_eq!(model.reps.iter().map(|r| r.len()).collect::<Vec<_>>(), expect);
            let all: Vec<usize> = (0..model.n_dof).collect();
            assert_eq!(model.parities.len(), 1); // the z load: symmetric only
            let par = &model.parities[0];
            let lay = &par.layout;
            assert!(2 * lay.n < model.n_dof + 30);
            let mut rows = vec![0; lay.n];
            for (r, ri) in lay.rows.iter().enumerate() {
                if let Some(ri) = *ri {
                    rows[ri] = r;
                }
            }
            for &(f, kx) in &[(5.0f64, 0.3f64), (60.0, 2.0), (200.0, 8.0)] {
                let omega = 2.0 * std::f64::consts::PI * f;
                let ke = Some(omega / (0.93 * 120.0 * C64::new(1.0, 0.1).sqrt()));
                let (a0, b0) = assemble_direct(&model, omega, kx, ke);
                let (a1, b1) = model.fill(&model.integrals(omega, kx, ke, false), &model.full);
                // the mirror-reduced system of the direct assembly
                let mut ar0 = Mat::<C64>::zeros(lay.n, lay.n);
                let mut br0 = Mat::<C64>::zeros(lay.n, par.cases.len());
                for (ri, &r) in rows.iter().enumerate() {
                    for (cj, &(c, mirror)) in par.unknowns.iter().enumerate() {
                        ar0[(ri, cj)] = a0[(r, c)] + mirror.map_or(ZERO, |(mc, s)| a0[(r, mc)] * s);
                    }
                    for (lj, &l) in par.cases.iter().enumerate() {
                        br0[(ri, lj)] = b0[(r, l)];
                    }
                }
                let (ar, br) = model.fill(&model.integrals(omega, kx, ke, true), lay);
                let reduced: Vec<usize> = (0..lay.n).collect();
                let errs = [rel_diff(&a1, &a0, &all), rel_diff(&b1, &b0, &all), rel_diff(&ar, &ar0, &reduced), rel_diff(&br, &br0, &reduced)];
                println!("layers {layers} f {f} kx {kx}: A, B full {:.1e} {:.1e}; reduced {:.1e} {:.1e}", errs[0], errs[1], errs[2], errs[3]);
                assert!(errs.iter().all(|&e| e < 1e-12), "{errs:?}");
            }
        }
    }
}
