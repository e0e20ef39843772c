//! Small dense systems (row-major n x n): Gaussian elimination with partial
//! pivoting, and the factor of `I + D A` (D >= 0 diagonal, A symmetric
//! positive definite) that a Newton iteration on a complementarity-like
//! contact law solves each iteration.

/// Solve `a x = b` in place (dense, partial pivoting), `a` row-major n x n.
pub fn lu_solve(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for k in 0..n {
        let mut piv = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                piv = i;
            }
        }
        if !(best > 0.0) || !best.is_finite() {
            return false;
        }
        if piv != k {
            for j in 0..n {
                a.swap(k * n + j, piv * n + j);
            }
            b.swap(k, piv);
        }
        let d = a[k * n + k];
        for i in k + 1..n {
            let f = a[i * n + k] / d;
            if f == 0.0 {
                continue;
            }
            for j in k..n {
                a[i * n + j] -= f * a[k * n + j];
            }
            b[i] -= f * b[k];
        }
    }
    for k in (0..n).rev() {
        let mut s = b[k];
        for j in k + 1..n {
            s -= a[k * n + j] * b[j];
        }
        b[k] = s / a[k * n + k];
    }
    true
}

/// The system `(I + D A) x = r`, `D = diag(d) >= 0`, `A` (n x n, row-major)
/// symmetric positive definite.  Rows with `d_i = 0` give `x_i = r_i`;
/// dividing the others (the active set C) by `d_i` leaves the SPD system
/// `(D_C^-1 + A_CC) x_C = D_C^-1 r_C - A_CN r_N`, solved by Cholesky (no
/// pivoting: half the work of the LU).  [`DiagSpdFactor::factorise`] once,
/// then [`DiagSpdFactor::solve`] for one or more right-hand sides (a chord
/// iteration reuses the factor of an earlier matrix).
#[derive(Clone, Debug, Default)]
pub struct DiagSpdFactor {
    n: usize,
    /// The active set C (`d_i > 0`) and its size.
    active: Vec<usize>,
    m: usize,
    /// D at factorisation.
    deriv: Vec<f64>,
    /// Cholesky factor of D_C^-1 + A_CC (lower, row-major n x n storage) and
    /// the reciprocals of its diagonal.
    l: Vec<f64>,
    rdiag: Vec<f64>,
    /// Whether the last factorisation succeeded.
    ok: bool,
}

impl DiagSpdFactor {
    /// Largest active set (the right-hand side lives on the stack).
    pub const MAX: usize = 64;

    pub fn new(n: usize) -> Self {
        DiagSpdFactor { n, active: vec![0; n], m: 0, deriv: vec![0.0; n], l: vec![0.0; n * n], rdiag: vec![0.0; n], ok: false }
    }

    /// Whether there is a factor and `deriv` has its active set.
    pub fn same_set(&self, deriv: &[f64]) -> bool {
        self.ok && deriv.iter().zip(&self.deriv).all(|(a, b)| (*a > 0.0) == (*b > 0.0))
    }

    /// Factorise for `D = diag(deriv)`; false if a pivot is not positive (or
    /// the active set exceeds [`DiagSpdFactor::MAX`]).
    pub fn factorise(&mut self, a: &[f64], deriv: &[f64]) -> bool {
        self.ok = self.factorise_inner(a, deriv);
        self.ok
    }

    fn factorise_inner(&mut self, a: &[f64], deriv: &[f64]) -> bool {
        let n = self.n;
        self.deriv.copy_from_slice(deriv);
        let mut m = 0;
        for i in 0..n {
            if deriv[i] > 0.0 {
                self.active[m] = i;
                m += 1;
            }
        }
        self.m = m;
        if m > Self::MAX {
            return false;
        }
        let (active, work) = (&self.active, &mut self.l);
        // Lower triangle of S = D_C^-1 + A_CC.
        for p in 0..m {
            let i = active[p];
            for q in 0..=p {
                work[p * n + q] = a[i * n + active[q]];
            }
            work[p * n + p] += 1.0 / deriv[i];
        }
        for j in 0..m {
            let mut d = work[j * n + j];
            for k in 0..j {
                d -= work[j * n + k] * work[j * n + k];
            }
            if !(d > 0.0) || !d.is_finite() {
                return false;
            }
            let d = d.sqrt();
            work[j * n + j] = d;
            let rd = 1.0 / d;
            self.rdiag[j] = rd;
            for i in j + 1..m {
                let mut s = work[i * n + j];
                for k in 0..j {
                    s -= work[i * n + k] * work[j * n + k];
                }
                work[i * n + j] = s * rd;
            }
        }
        true
    }

    /// Solve `(I + D A) x = r` in place (`r` <- x) with the factor's D.
    pub fn solve(&self, a: &[f64], r: &mut [f64]) {
        let (n, m, active, l, rd) = (self.n, self.m, &self.active, &self.l, &self.rdiag);
        let deriv = &self.deriv;
        let mut rhs = [0.0f64; Self::MAX];
        for p in 0..m {
            let i = active[p];
            let mut s = r[i] / deriv[i];
            if m < n {
                for j in 0..n {
                    if !(deriv[j] > 0.0) {
                        s -= a[i * n + j] * r[j];
                    }
                }
            }
            rhs[p] = s;
        }
        for i in 0..m {
            let mut s = rhs[i];
            for k in 0..i {
                s -= l[i * n + k] * rhs[k];
            }
            rhs[i] = s * rd[i];
        }
        for i in (0..m).rev() {
            let mut s = rhs[i];
            for k in i + 1..m {
                s -= l[k * n + i] * rhs[k];
            }
            rhs[i] = s * rd[i];
        }
        for p in 0..m {
            r[active[p]] = rhs[p];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diag_spd_factor_solves_i_plus_d_a() {
        // (I + D A) x = r with one row inactive (d = 0) and an SPD A.
        let n = 4;
        let a: Vec<f64> = (0..n * n).map(|k| { let (i, j) = (k / n, k % n); if i == j { 2.0e-9 } else { 0.4e-9 / (1.0 + (i as f64 - j as f64).abs()) } }).collect();
        let deriv = [3.0e9, 0.0, 1.5e9, 2.5e9];
        let r0 = [100.0, -20.0, 35.0, -5.0];
        let mut f = DiagSpdFactor::new(n);
        assert!(f.factorise(&a, &deriv));
        let mut x = r0;
        f.solve(&a, &mut x);
        for i in 0..n {
            let lhs: f64 = x[i] + deriv[i] * (0..n).map(|j| a[i * n + j] * x[j]).sum::<f64>();
            assert!((lhs - r0[i]).abs() <= 1e-12 * r0[i].abs().max(1.0), "row {i}: {lhs} vs {}", r0[i]);
        }
        assert!(f.same_set(&[1.0, 0.0, 2.0, 3.0]) && !f.same_set(&[1.0, 1.0, 2.0, 3.0]));
        // Not positive definite: refused, and no chord reuse afterwards.
        let bad: Vec<f64> = a.iter().map(|v| -v).collect();
        assert!(!f.factorise(&bad, &[1.0e9; 4]));
        assert!(!f.same_set(&[1.0e9; 4]));
    }
}
