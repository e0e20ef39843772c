//! 2.5D solid elements of a cross-section in (y, z): the element matrices
//! K0, K1, K2 and M of the waveguide finite element (thesis eqs. 2.10-2.11,
//! app. D.2).
//!
//! The displacement of the section varies along the track as `exp(-i k x)`
//! (time `exp(+i omega t)`), so `d/dx -> -i k` and the engineering strain
//! vector `eps = [e_xx, e_yy, e_zz, g_yz, g_xz, g_xy]` of the nodal
//! amplitudes `q` is
//!
//!   eps = (B0 - i k B1) q,
//!
//! with `B0` holding the in-section derivatives `d/dy`, `d/dz` and `B1` the
//! shape functions that multiply `d/dx`.  The strain energy
//! `int eps^H D eps` gives, per unit length of track,
//!
//!   K(k) = K0 + i k K1 + k^2 K2,
//!   K0 = int B0^T D B0,  K2 = int B1^T D B1,  K1 = int (B1^T D B0 - B0^T D B1),
//!
//! K0, K2 symmetric, K1 antisymmetric, so that `K(-k) = K(k)^T` and, for real
//! moduli and real k, `K(k)` is Hermitian.  The kinetic energy gives the
//! consistent mass `M = int rho N^T N`.  Hysteretic damping multiplies both
//! Lame constants by `(1 + i eta)`, hence the whole stiffness of an element:
//! the matrices here are real and the loss factor is applied at assembly.
//!
//! Elements (node numbering as gmsh): 8-node serendipity quadrilateral
//! (corners 0-3, then mid-sides 0-1, 1-2, 2-3, 3-0), 3 x 3 Gauss rule; 6-node
//! triangle (corners 0-2, then mid-sides 0-1, 1-2, 2-0), 6-point degree-4
//! rule (exact for the mass and K2 of straight-sided elements).  Corners go
//! round the element in the positive sense of the (y, z) plane (from +y
//! towards +z), so that the Jacobian is positive; a negative Jacobian
//! (reversed node order) or a vanishing one (collapsed or badly distorted
//! element) is rejected with an error that names the element.

use crate::error::{RailvibError, Result};

/// Element topology.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Quad8,
    Tri6,
}

impl Shape {
    pub fn n_nodes(self) -> usize {
        match self {
            Shape::Quad8 => 8,
            Shape::Tri6 => 6,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Shape::Quad8 => "8-node quadrilateral",
            Shape::Tri6 => "6-node triangle",
        }
    }
    /// Natural coordinates of the nodes (for the corner Jacobian check).
    fn node_coordinates(self) -> &'static [[f64; 2]] {
        match self {
            Shape::Quad8 => &[
                [-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0],
                [0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0],
            ],
            Shape::Tri6 => &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5]],
        }
    }
}

/// Isotropic elastic material with hysteretic loss factor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidMaterial {
    /// Young's modulus, Pa
    pub young: f64,
    /// Poisson's ratio
    pub poisson: f64,
    /// density, kg/m^3
    pub density: f64,
    /// loss factor (stiffness x (1 + i eta))
    pub loss_factor: f64,
}

impl SolidMaterial {
    /// Check the values; `what` names the material in the error.
    pub fn validate(&self, what: &str) -> Result<()> {
        let bad = |p: &str, v: f64, r: &str| Err(RailvibError::invalid(&format!("{what}.{p}"), v, r));
        if !(self.young.is_finite() && self.young > 0.0) {
            return bad("young", self.young, "must be finite and > 0 Pa");
        }
        if !(self.poisson.is_finite() && self.poisson > -1.0 && self.poisson < 0.5) {
            return bad("poisson", self.poisson, "must be in (-1, 0.5)");
        }
        if !(self.density.is_finite() && self.density > 0.0) {
            return bad("density", self.density, "must be finite and > 0 kg/m^3");
        }
        if !(self.loss_factor.is_finite() && self.loss_factor >= 0.0) {
            return bad("loss_factor", self.loss_factor, "must be finite and >= 0");
        }
        Ok(())
    }
    /// Lame constants (lambda, mu), Pa (real parts).
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.young, self.poisson);
        (nu * e / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)))
    }
    /// The 6 x 6 isotropic elasticity matrix for [xx, yy, zz, yz, xz, xy].
    fn elasticity(&self) -> [[f64; 6]; 6] {
        let (l, m) = self.lame();
        let mut d = [[0.0; 6]; 6];
        for i in 0..3 {
            for j in 0..3 {
                d[i][j] = l;
            }
            d[i][i] = l + 2.0 * m;
            d[i + 3][i + 3] = m;
        }
        d
    }
}

/// Real element matrices (size 3 n_nodes, DOF order node-major: x, y, z).
#[derive(Clone, Debug)]
pub struct ElementMatrices {
    pub n: usize,
    pub k0: Vec<f64>,
    pub k1: Vec<f64>,
    pub k2: Vec<f64>,
    pub m: Vec<f64>,
}

impl ElementMatrices {
    fn zeros(n: usize) -> Self {
        ElementMatrices { n, k0: vec![0.0; n * n], k1: vec![0.0; n * n], k2: vec![0.0; n * n], m: vec![0.0; n * n] }
    }
}

/// Shape functions and their derivatives in natural coordinates at (r, s).
pub fn shape_functions(shape: Shape, r: f64, s: f64) -> (Vec<f64>, Vec<[f64; 2]>) {
    match shape {
        Shape::Quad8 => {
            let corners = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
            let mut n = vec![0.0; 8];
            let mut d = vec![[0.0; 2]; 8];
            for (i, c) in corners.iter().enumerate() {
                let (ri, si) = (c[0], c[1]);
                n[i] = 0.25 * (1.0 + ri * r) * (1.0 + si * s) * (ri * r + si * s - 1.0);
                d[i][0] = 0.25 * ri * (1.0 + si * s) * (2.0 * ri * r + si * s);
                d[i][1] = 0.25 * si * (1.0 + ri * r) * (ri * r + 2.0 * si * s);
            }
            // mid-sides 4 (s = -1), 6 (s = +1): r_i = 0; 5 (r = +1), 7 (r = -1): s_i = 0
            for (i, si) in [(4usize, -1.0), (6, 1.0)] {
                n[i] = 0.5 * (1.0 - r * r) * (1.0 + si * s);
                d[i][0] = -r * (1.0 + si * s);
                d[i][1] = 0.5 * si * (1.0 - r * r);
            }
            for (i, ri) in [(5usize, 1.0), (7, -1.0)] {
                n[i] = 0.5 * (1.0 + ri * r) * (1.0 - s * s);
                d[i][0] = 0.5 * ri * (1.0 - s * s);
                d[i][1] = -s * (1.0 + ri * r);
            }
            (n, d)
        }
        Shape::Tri6 => {
            let l = [1.0 - r - s, r, s];
            // dL/dr, dL/ds
            let dl = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
            let mut n = vec![0.0; 6];
            let mut d = vec![[0.0; 2]; 6];
            for i in 0..3 {
                n[i] = l[i] * (2.0 * l[i] - 1.0);
                for a in 0..2 {
                    d[i][a] = (4.0 * l[i] - 1.0) * dl[i][a];
                }
            }
            for (m, (i, j)) in [(0usize, 1usize), (1, 2), (2, 0)].into_iter().enumerate() {
                n[3 + m] = 4.0 * l[i] * l[j];
                for a in 0..2 {
                    d[3 + m][a] = 4.0 * (dl[i][a] * l[j] + l[i] * dl[j][a]);
                }
            }
            (n, d)
        }
    }
}

/// Quadrature rule (r, s, weight) of the element.
pub fn quadrature(shape: Shape) -> Vec<(f64, f64, f64)> {
    match shape {
        Shape::Quad8 => {
            let g = (0.6f64).sqrt();
            let pts = [(-g, 5.0 / 9.0), (0.0, 8.0 / 9.0), (g, 5.0 / 9.0)];
            let mut q = Vec::with_capacity(9);
            for &(r, wr) in &pts {
                for &(s, ws) in &pts {
                    q.push((r, s, wr * ws));
                }
            }
            q
        }
        Shape::Tri6 => {
            // Dunavant degree 4 (weights normalised to the reference area 1/2)
            let (a1, w1) = (0.445_948_490_915_965, 0.223_381_589_678_011);
            let (a2, w2) = (0.091_576_213_509_771, 0.109_951_743_655_322);
            let mut q = Vec::with_capacity(6);
            for &(a, w) in &[(a1, w1), (a2, w2)] {
                let b = 1.0 - 2.0 * a;
                for &(r, s) in &[(a, a), (b, a), (a, b)] {
                    q.push((r, s, 0.5 * w));
                }
            }
            q
        }
    }
}

/// Jacobian determinant and inverse-transposed derivatives at (r, s).
fn jacobian(coords: &[[f64; 2]], dn: &[[f64; 2]]) -> (f64, [[f64; 2]; 2]) {
    // J = [[dy/dr, dz/dr], [dy/ds, dz/ds]]
    let mut j = [[0.0; 2]; 2];
    for (c, d) in coords.iter().zip(dn) {
        for a in 0..2 {
            for b in 0..2 {
                j[a][b] += d[a] * c[b];
            }
        }
    }
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let inv = [[j[1][1] / det, -j[0][1] / det], [-j[1][0] / det, j[0][0] / det]];
    (det, inv)
}

/// Check the element's geometry: the Jacobian at the nodes and at the
/// quadrature points must be positive and not vanishing.  `label` names the
/// element in the error (e.g. "elements[12]").
pub fn check_geometry(shape: Shape, coords: &[[f64; 2]], label: &str) -> Result<()> {
    if coords.len() != shape.n_nodes() || coords.iter().flatten().any(|v| !v.is_finite()) {
        return Err(RailvibError::invalid(label, format!("{} node coordinates", coords.len()),
            &format!("a {} needs {} finite node coordinates", shape.name(), shape.n_nodes())));
    }
    let ncorner = if shape == Shape::Quad8 { 4 } else { 3 };
    let mut size2 = 0.0f64;
    for a in 0..ncorner {
        for b in 0..ncorner {
            let d = [coords[a][0] - coords[b][0], coords[a][1] - coords[b][1]];
            size2 = size2.max(d[0] * d[0] + d[1] * d[1]);
        }
    }
    let points: Vec<[f64; 2]> = shape
        .node_coordinates()
        .iter()
        .copied()
        .chain(quadrature(shape).into_iter().map(|(r, s, _)| [r, s]))
        .collect();
    let dets: Vec<f64> = points
        .iter()
        .map(|p| jacobian(coords, &shape_functions(shape, p[0], p[1]).1).0)
        .collect();
    let tol = 1e-9 * size2;
    let (min, max) = dets.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &d| (a.min(d), b.max(d)));
    let nodes = format!("{coords:?}");
    if size2 <= 0.0 || (min.abs() <= tol && max.abs() <= tol) {
        return Err(RailvibError::invalid(label, nodes,
            &format!("degenerate {} (its corner nodes coincide or are collinear)", shape.name())));
    }
    if max < 0.0 {
        return Err(RailvibError::invalid(label, nodes,
            &format!("inverted {} (negative Jacobian): list the corners in the positive sense, from +y towards +z", shape.name())));
    }
    if min <= tol {
        return Err(RailvibError::invalid(label, nodes,
            &format!("degenerate or distorted {} (the Jacobian vanishes or changes sign inside it: check the mid-side nodes and the corner angles)", shape.name())));
    }
    Ok(())
}

/// Element matrices of a solid element (real moduli; the loss factor is
/// applied at assembly).  The geometry must have passed [`check_geometry`].
pub fn solid_matrices(shape: Shape, coords: &[[f64; 2]], mat: &SolidMaterial) -> ElementMatrices {
    let nn = shape.n_nodes();
    let n = 3 * nn;
    let d = mat.elasticity();
    let mut em = ElementMatrices::zeros(n);
    for (r, s, w) in quadrature(shape) {
        let (sf, dn) = shape_functions(shape, r, s);
        let (det, inv) = jacobian(coords, &dn);
        let wd = w * det;
        // physical derivatives: [dN/dy, dN/dz] = inv * [dN/dr, dN/ds]
        let dphys: Vec<[f64; 2]> = dn
            .iter()
            .map(|g| [inv[0][0] * g[0] + inv[0][1] * g[1], inv[1][0] * g[0] + inv[1][1] * g[1]])
            .collect();
        // B0 and B1 as 6 x n
        let mut b0 = vec![[0.0; 6]; n];
        let mut b1 = vec![[0.0; 6]; n];
        for a in 0..nn {
            let (ny, nz, nv) = (dphys[a][0], dphys[a][1], sf[a]);
            let (u, v, wz) = (3 * a, 3 * a + 1, 3 * a + 2);
            // rows: xx, yy, zz, yz, xz, xy
            b0[v][1] = ny;
            b0[wz][2] = nz;
            b0[v][3] = nz;
            b0[wz][3] = ny;
            b0[u][4] = nz;
            b0[u][5] = ny;
            b1[u][0] = nv;
            b1[wz][4] = nv;
            b1[v][5] = nv;
        }
        let db0: Vec<[f64; 6]> = b0.iter().map(|c| mul6(&d, c)).collect();
        let db1: Vec<[f64; 6]> = b1.iter().map(|c| mul6(&d, c)).collect();
        for i in 0..n {
            for j in 0..n {
                let idx = i * n + j;
                em.k0[idx] += wd * dot6(&b0[i], &db0[j]);
                em.k2[idx] += wd * dot6(&b1[i], &db1[j]);
                em.k1[idx] += wd * (dot6(&b1[i], &db0[j]) - dot6(&b0[i], &db1[j]));
            }
        }
        for a in 0..nn {
            for b in 0..nn {
                let mab = wd * mat.density * sf[a] * sf[b];
                for c in 0..3 {
                    em.m[(3 * a + c) * n + 3 * b + c] += mab;
                }
            }
        }
    }
    em
}

fn mul6(d: &[[f64; 6]; 6], c: &[f64; 6]) -> [f64; 6] {
    let mut o = [0.0; 6];
    for i in 0..6 {
        o[i] = (0..6).map(|j| d[i][j] * c[j]).sum();
    }
    o
}
fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    (0..6).map(|i| a[i] * b[i]).sum()
}
