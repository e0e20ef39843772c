//! The mirror symmetry y -> -y of a coupled FE-BE model: two half-size
//! systems instead of the full one.
//!
//! The mirror maps an unknown (a displacement or traction component c at a
//! node) onto the same component at the mirror node with the sign s_c
//! (s = +1 for x and z, -1 for y), and an equation (a BE collocation row or
//! an FE force row of component j) likewise.  With the unknown map P,
//! `(P x)_i = s_i x_m(i)`, and the row map R, the whole model is symmetric
//! when
//!
//! ```text
//! A P = R A,   i.e.   A[m(r), m(c)] = s_r s_c A[r, c]   for all r, c.
//! ```
//!
//! Then a load of parity p (`R b = p b`, p = +1 symmetric, -1 antisymmetric)
//! has a response of the same parity, `x_m(i) = p s_i x_i`: u_x, u_z even and
//! u_y odd in y for p = +1, the reverse for p = -1.  A general load splits
//! into `b_p = (b + p R b) / 2`, and each part is solved on the unknowns of
//! one side (one of each pair {i, m(i)}, and the unknowns on the axis y = 0
//! with `p s_i = +1`; those with `p s_i = -1` vanish) with the equations of
//! one side (likewise):
//!
//! ```text
//! A_p[r, i] = A[r, i] + p s_i A[r, m(i)],   b_p[r] = (b[r] + p s_r b[m(r)]) / 2,
//! x = sum_p expand_p(A_p^-1 b_p).
//! ```
//!
//! A vertical or an x load on the axis excites only p = +1, a y load on the
//! axis only p = -1, a load off the axis both.  Each A_p has about half the
//! unknowns of A: an eighth of the LU's work each.
//!
//! The symmetry is never assumed: the BE model's mirror map (mesh,
//! sub-domains, boundary conditions, truncated ends), the FE nodes' mirror
//! map by coordinates, the interface pairs, the FE matrices at two (omega, k)
//! pairs (materials, springs, beams, masses, fixed DOFs) and finally the
//! assembled dense system at one pair are checked; without the symmetry the
//! full system is solved.

use crate::error::{RailvibError, Result};
use crate::fe25d::model::FeModel;
use faer::Mat;
use num_complex::Complex64 as C64;
use std::collections::HashMap;

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };
/// The sign of component c (x, y, z) under y -> -y.
pub(super) const SIGN: [f64; 3] = [1.0, -1.0, 1.0];
/// Relative tolerance of the matrix checks (entries against the largest of
/// their row): the mirror-image integrals and element matrices agree to
/// rounding (~1e-14) when the model is symmetric.
const MATRIX_TOL: f64 = 1e-9;

/// A signed involution of indices: `map[i] = (m(i), s_i)`.
pub(super) type SignedMap = Vec<(usize, f64)>;

/// One parity of the reduced solve.
struct Parity {
    p: f64,
    /// the equations kept (full row indices)
    rows: Vec<usize>,
    /// the unknowns kept: (full unknown, its mirror image with the factor p s_i if off the axis)
    unknowns: Vec<(usize, Option<(usize, f64)>)>,
    /// the load cases this parity carries
    cases: Vec<usize>,
}

/// The mirror reduction of a coupled model's dense system.
pub(super) struct Mirror {
    rows: SignedMap,
    parities: Vec<Parity>,
}

/// The mirror map y -> -y of points within `tol` (m), None if a point has no image.
pub(super) fn point_mirror(points: &[[f64; 2]], tol: f64) -> Option<Vec<usize>> {
    let h = 4.0 * tol;
    let key = |p: [f64; 2]| ((p[0] / h).round() as i64, (p[1] / h).round() as i64);
    let mut buckets: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, &p) in points.iter().enumerate() {
        buckets.entry(key(p)).or_default().push(i);
    }
    let mut m = Vec::with_capacity(points.len());
    for &p in points {
        let q = [-p[0], p[1]];
        let (ky, kz) = key(q);
        let mut best: Option<(f64, usize)> = None;
        for dy in -1..=1 {
            for dz in -1..=1 {
                for &j in buckets.get(&(ky + dy, kz + dz)).map_or(&[][..], |v| &v[..]) {
                    let d = (points[j][0] - q[0]).hypot(points[j][1] - q[1]);
                    if d <= tol && best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, j));
                    }
                }
            }
        }
        m.push(best?.1);
    }
    // an involution (two nodes closer than tol would break it)
    m.iter().enumerate().all(|(i, &j)| m[j] == i).then_some(m)
}

/// The FE equations' signed mirror map from the node map, None if a fixed
/// DOF maps onto a free one or the FE matrices are not symmetric (checked at
/// two (omega, k) pairs: every coefficient of the dynamic stiffness enters).
pub(super) fn fe_equation_mirror(fe: &FeModel, node_map: &[usize], checks: &[(f64, f64)]) -> Option<SignedMap> {
    let mut map = vec![(usize::MAX, 1.0); fe.n_dof()];
    for (n, &mn) in node_map.iter().enumerate() {
        for (c, &s) in SIGN.iter().enumerate() {
            match (fe.dof_of(n, c), fe.dof_of(mn, c)) {
                (Some(i), Some(j)) => map[i] = (j, s),
                (None, None) => {}
                _ => return None,
            }
        }
    }
    if map.iter().any(|&(j, _)| j == usize::MAX) {
        return None;
    }
    for &(omega, k) in checks {
        let (pattern, vals) = fe.pattern_values(omega, k);
        let mut s: HashMap<(usize, usize), C64> = HashMap::with_capacity(vals.len());
        let mut row_max = vec![0.0f64; fe.n_dof()];
        for (pp, &v) in pattern.iter().zip(&vals) {
            *s.entry((pp.row, pp.col)).or_insert(ZERO) += v;
        }
        for (&(r, _), v) in &s {
            row_max[r] = row_max[r].max(v.norm());
        }
        for (&(r, c), &v) in &s {
            let ((mr, sr), (mc, sc)) = (map[r], map[c]);
            let w = s.get(&(mr, mc)).copied().unwrap_or(ZERO);
            if (w - v * (sr * sc)).norm() > MATRIX_TOL * row_max[r].max(row_max[mr]) {
                return None;
            }
        }
    }
    Some(map)
}

/// Whether `a` satisfies `A[m(r), m(c)] = s_r s_c A[r, c]` (see the module doc).
pub(super) fn dense_is_symmetric(a: &Mat<C64>, rows: &[(usize, f64)], cols: &[(usize, f64)]) -> bool {
    let n = a.nrows();
    let mut row_max = vec![0.0f64; n];
    for c in 0..a.ncols() {
        for (r, rm) in row_max.iter_mut().enumerate() {
            *rm = rm.max(a[(r, c)].norm());
        }
    }
    for (c, &(mc, sc)) in cols.iter().enumerate() {
        for (r, &(mr, sr)) in rows.iter().enumerate() {
            if (a[(mr, mc)] - a[(r, c)] * (sr * sc)).norm() > MATRIX_TOL * row_max[r].max(row_max[mr]) {
                return false;
            }
        }
    }
    true
}

/// The kept indices of parity p of a signed involution: one of each pair
/// (the one `prefer`red, else the smaller index) and the fixed points with
/// `p s = +1`; with the image and its factor `p s` for the pairs.
fn kept(map: &[(usize, f64)], p: f64, prefer: &[bool]) -> Vec<(usize, Option<(usize, f64)>)> {
    (map.iter().enumerate())
        .filter_map(|(i, &(m, s))| {
            let first = if prefer[i] != prefer[m] { prefer[i] } else { i < m };
            if m == i {
                (p * s > 0.0).then_some((i, None))
            } else {
                first.then_some((i, Some((m, p * s))))
            }
        })
        .collect()
}

impl Mirror {
    /// The reduction for the signed row and unknown maps and the parities
    /// each load case excites (`load_parities[l] = [p = +1, p = -1]`); None
    /// if a parity's rows and unknowns do not pair up (then the full system
    /// is solved).
    /// `prefer_rows`: of a pair of mirror-image rows the one to keep where
    /// one of them is preferred (the rows assembled when only half are).
    pub(super) fn new(rows: SignedMap, cols: &[(usize, f64)], load_parities: &[[bool; 2]], prefer_rows: &[bool]) -> Option<Mirror> {
        let mut parities = Vec::new();
        for (ip, p) in [1.0, -1.0].into_iter().enumerate() {
            let cases: Vec<usize> = (0..load_parities.len()).filter(|&l| load_parities[l][ip]).collect();
            if cases.is_empty() {
                continue;
            }
            let kept_rows: Vec<usize> = kept(&rows, p, prefer_rows).into_iter().map(|(r, _)| r).collect();
            let unknowns = kept(cols, p, &vec![false; cols.len()]);
            if kept_rows.len() != unknowns.len() {
                return None;
            }
            parities.push(Parity { p, rows: kept_rows, unknowns, cases });
        }
        Some(Mirror { rows, parities })
    }

    /// The sizes of the reduced systems solved (one per parity with loads).
    pub(super) fn sizes(&self) -> Vec<usize> {
        self.parities.iter().map(|par| par.rows.len()).collect()
    }

    /// The reduced system `(A_p, b_p)` of parity `p` (+1 or -1), with the
    /// load cases it carries (see the module doc).
    pub(super) fn reduced(&self, a: &Mat<C64>, b: &Mat<C64>, p: f64) -> Option<(Mat<C64>, Mat<C64>, &[usize])> {
        let par = self.parities.iter().find(|par| par.p == p)?;
        let n = par.rows.len();
        let a_p = Mat::<C64>::from_fn(n, n, |ri, cj| {
            let r = par.rows[ri];
            let (c, image) = par.unknowns[cj];
            a[(r, c)] + image.map_or(ZERO, |(mc, f)| a[(r, mc)] * f)
        });
        let b_p = Mat::<C64>::from_fn(n, par.cases.len(), |ri, lj| {
            let (r, l) = (par.rows[ri], par.cases[lj]);
            let (mr, sr) = self.rows[r];
            (b[(r, l)] + b[(mr, l)] * (p * sr)) * 0.5
        });
        Some((a_p, b_p, &par.cases))
    }

    /// Solve `A x = b` by the parities: `solve(A_p, B_p)` solves one reduced
    /// system in place; returns the full x.
    pub(super) fn solve(&self, a: &Mat<C64>, b: &Mat<C64>, mut solve: impl FnMut(Mat<C64>, &mut Mat<C64>) -> Result<()>) -> Result<Mat<C64>> {
        let mut x = Mat::<C64>::zeros(a.ncols(), b.ncols());
        for par in &self.parities {
            let (a_p, mut b_p, cases) = self.reduced(a, b, par.p).ok_or_else(|| RailvibError::System("mirror reduction: parity missing".into()))?;
            solve(a_p, &mut b_p)?;
            for (lj, &l) in cases.iter().enumerate() {
                for (cj, &(c, image)) in par.unknowns.iter().enumerate() {
                    let v = b_p[(cj, lj)];
                    x[(c, l)] += v;
                    if let Some((mc, f)) = image {
                        x[(mc, l)] += v * f;
                    }
                }
            }
        }
        Ok(x)
    }
}
