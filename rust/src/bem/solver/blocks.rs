//! The raw influence matrices of each sub-domain for one (omega, k_x), for a
//! caller that applies its own boundary conditions (the FE-BE coupling of
//! [`crate::febe`]).
//!
//! Per sub-domain d with the nodes `domain_nodes(d)` (sorted global indices,
//! local index ii), the collocated boundary integral equation reads
//!
//!   sum_kk H[3 ii + j, 3 kk + c] u_c(kk) = sum_kk G[3 ii + j, 3 kk + c] t^(d)_c(kk),
//!
//! j the row (load) component, c the response component, `H` including the
//! free term (c = I/2 at smooth nodes, the corner term at corners) and the
//! edge elements of the
//! domain's truncated ends (they carry the end node's u and t to infinity, so
//! their integrals add to the end node's columns), `t^(d)` the traction with
//! the OUTWARD normal of d.  The integrals are those of the BE solve (the same
//! distinct-geometry integrals scattered by the same element lists).

use super::{geom, shape, Model};
use crate::bem::green::Kernel;
use crate::error::{RailvibError, Result};
use crate::bem::quad::gauss_legendre;
use faer::Mat;
use num_complex::Complex64 as C64;

/// H and G of one sub-domain over its nodes (3 per node, node-major).
pub struct DomainBlocks {
    pub h: Mat<C64>,
    pub g: Mat<C64>,
    /// the G columns kept apart (see [`Model::domain_matrices_split`])
    pub side: Vec<Mat<C64>>,
}

impl Model {
    /// The sub-domains' nodes (sorted global node indices).
    pub fn domain_node_lists(&self) -> &[Vec<usize>] {
        &self.domain_nodes
    }

    /// Per node: whether its rows are among those of the mirror-reduced
    /// systems (y >= 0; every node without the mirror symmetry).
    pub fn mirror_half_rows(&self) -> &[bool] {
        &self.row_half
    }

    /// The sub-domains each node belongs to.
    pub fn node_domain_lists(&self) -> &[Vec<usize>] {
        &self.node_domains
    }

    /// H (with the free term) and G of every sub-domain at (omega, k_x);
    /// `k_edge` the edge-element wavenumber (None: plain truncation).
    pub fn domain_matrices(&self, omega: f64, kx: f64, k_edge: Option<C64>) -> Vec<DomainBlocks> {
        let none: Vec<Vec<(usize, usize)>> = vec![Vec::new(); self.problem.domains.len()];
        self.domain_matrices_split(omega, kx, k_edge, &none)
    }

    /// As [`Model::domain_matrices`], with the G columns of some (element,
    /// node) incidences kept apart: `split[d]` lists (element, node) pairs of
    /// sub-domain d (the node one of the element's ends); the integrals of
    /// that element against that node's traction go to `side[i]` (3 n_d x 3,
    /// the i-th pair) instead of `g`.  For a traction that differs on the two
    /// sides of a corner node: e.g. the free surface meeting an FE-BE
    /// interface, where the surface element's traction is that of its
    /// boundary condition and the interface element's is the unknown one.
    pub fn domain_matrices_split(&self, omega: f64, kx: f64, k_edge: Option<C64>, split: &[Vec<(usize, usize)>]) -> Vec<DomainBlocks> {
        self.domain_matrices_split_rows(omega, kx, k_edge, split, false)
    }

    /// As [`Model::domain_matrices_split`]; with `half` (and the mirror
    /// symmetry y -> -y) only the rows of the nodes at y >= 0 are
    /// integrated and filled (see [`Model::mirror_half_rows`]), the others
    /// left zero: what a mirror-reduced system keeping those rows reads.
    pub fn domain_matrices_split_rows(&self, omega: f64, kx: f64, k_edge: Option<C64>, split: &[Vec<(usize, usize)>], half: bool) -> Vec<DomainBlocks> {
        let half = half && self.mirror.is_some();
        let ints = self.integrals(omega, kx, k_edge, half);
        let mut out = Vec::with_capacity(self.problem.domains.len());
        for (d, dom) in self.problem.domains.iter().enumerate() {
            let nd = self.domain_nodes[d].len();
            let ne_d = dom.elements.len();
            let mut h = Mat::<C64>::zeros(3 * nd, 3 * nd);
            let mut g = Mat::<C64>::zeros(3 * nd, 3 * nd);
            let pairs = split.get(d).map_or(&[][..], |v| &v[..]);
            let mut side: Vec<Mat<C64>> = pairs.iter().map(|_| Mat::<C64>::zeros(3 * nd, 3)).collect();
            // per element position: (node position in the element, side index)
            let mut apart: Vec<Vec<(usize, usize)>> = vec![Vec::new(); ne_d];
            for (i, &(e, n)) in pairs.iter().enumerate() {
                for (ep, &(ee, _)) in dom.elements.iter().enumerate() {
                    if ee == e {
                        if let Some(k) = self.problem.elements[e].iter().position(|&m| m == n) {
                            apart[ep].push((k, i));
                        }
                    }
                }
            }
            let fill = &self.fill[d];
            for ii in 0..nd {
                if half && !self.row_half[self.domain_nodes[d][ii]] {
                    continue;
                }
                let cm = self.free_term(d, self.domain_nodes[d][ii]);
                for j in 0..3 {
                    for c in 0..3 {
                        h[(3 * ii + j, 3 * ii + c)] += C64::new(cm[j][c], 0.0);
                    }
                }
                let ids = &self.uid[d][ii * ne_d..(ii + 1) * ne_d];
                for (ep, (&id, nodes)) in ids.iter().zip(&fill.elem_nodes).enumerate() {
                    let it = &ints.elements[d][id as usize];
                    for (k, &kk) in nodes.iter().enumerate() {
                        let to_side = apart[ep].iter().find(|&&(ka, _)| ka == k).map(|&(_, i)| i);
                        for j in 0..3 {
                            for c in 0..3 {
                                h[(3 * ii + j, 3 * kk + c)] += it[1][k][j][c];
                                match to_side {
                                    Some(i) => side[i][(3 * ii + j, c)] += it[0][k][j][c],
                                    None => g[(3 * ii + j, 3 * kk + c)] += it[0][k][j][c],
                                }
                            }
                        }
                    }
                }
            }
            out.push(DomainBlocks { h, g, side });
        }
        // edge elements: (domain, local index of the edge node, first row of
        // the collocation node in the solver's numbering, U, T)
        for &(d, local, row0, u, t) in &ints.edges {
            let first = self.row_of[d][&self.domain_nodes[d][0]];
            let ii = (row0 - first) / 3;
            let b = &mut out[d];
            for j in 0..3 {
                for c in 0..3 {
                    b.h[(3 * ii + j, 3 * local + c)] += t[j][c];
                    b.g[(3 * ii + j, 3 * local + c)] += u[j][c];
                }
            }
        }
        out
    }

    /// The boundary integral rows of a point p inside sub-domain d (not on
    /// its boundary): `(H_p, G_p)`, 3 x 3 n_d, with
    /// `u(p) = G_p t^(d) - H_p u` (c = I inside), in the layout of
    /// [`Model::domain_matrices`].  Sub-domains with truncated ends are not
    /// supported (their edge elements are integrated for the boundary
    /// nodes only).
    pub fn interior_point_rows(&self, omega: f64, kx: f64, d: usize, p: [f64; 2]) -> Result<(Mat<C64>, Mat<C64>)> {
        let pr = &self.problem;
        let dom = pr.domains.get(d).ok_or_else(|| RailvibError::invalid("receiver sub-domain", d, &format!("must be < {}", pr.domains.len())))?;
        if self.edges.iter().any(|e| e.domain == d) {
            return Err(RailvibError::invalid("receiver", format!("{p:?}"), &format!("receivers inside sub-domain {d} need a closed boundary (it has truncated ends): put the receiver on the boundary")));
        }
        let nodes = &self.domain_nodes[d];
        for &(e, _) in &dom.elements {
            let el = pr.elements[e];
            let x0 = pr.nodes[el[0]];
            let x2 = pr.nodes[el[2]];
            let len = ((x2[0] - x0[0]).powi(2) + (x2[1] - x0[1]).powi(2)).sqrt();
            for &n in &el {
                let q = pr.nodes[n];
                if ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() < 1e-6 * len {
                    return Err(RailvibError::invalid("receiver", format!("{p:?}"), &format!("lies on the boundary (node {n}): use a boundary output")));
                }
            }
        }
        let ker = Kernel::new(&dom.material, omega, -kx);
        let mut h = Mat::<C64>::zeros(3, 3 * nodes.len());
        let mut g = Mat::<C64>::zeros(3, 3 * nodes.len());
        for (&(e, flip), en) in dom.elements.iter().zip(&self.fill[d].elem_nodes) {
            let it = self.element_integrals(&ker, p, e, flip);
            for (k, &kk) in en.iter().enumerate() {
                for j in 0..3 {
                    for c in 0..3 {
                        h[(j, 3 * kk + c)] += it[1][k][j][c];
                        g[(j, 3 * kk + c)] += it[0][k][j][c];
                    }
                }
            }
        }
        Ok((h, g))
    }

    /// `int N_a N_b J dxi` over element e (a, b its local nodes 0..3), m:
    /// the traction-to-force matrix of one element per component (a traction
    /// interpolated by the shape functions gives the consistent nodal forces
    /// `F_a = sum_b T_ab t_b`); its row sums are the nodes' weights `int N_a J`.
    pub fn element_traction_matrix(&self, e: usize) -> [[f64; 3]; 3] {
        let pr = &self.problem;
        let x = pr.elements[e].map(|n| pr.nodes[n]);
        let (gx, gw) = gauss_legendre(8);
        let mut m = [[0.0; 3]; 3];
        for q in 0..gx.len() {
            let (_, j, _, _) = geom(&x, gx[q]);
            let n = shape(gx[q]);
            for a in 0..3 {
                for b in 0..3 {
                    m[a][b] += gw[q] * n[a] * n[b] * j;
                }
            }
        }
        m
    }
}

/// The quadratic shape functions (end, mid, end) at xi in [-1, 1].
pub fn shape_functions(xi: f64) -> [f64; 3] {
    shape(xi)
}
