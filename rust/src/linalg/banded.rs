//! Symmetric banded matrices: a bandwidth-reducing (reverse Cuthill-McKee)
//! ordering of a sparse pattern, the band storage in that ordering, and the
//! band Cholesky factorisation `A = L L^T`.

use crate::error::{RailvibError, Result};
use crate::fe::Triplets;

/// A symmetric banded matrix under a bandwidth-reducing (reverse Cuthill-McKee)
/// ordering: the band storage from which [`super::twisted::TwistedStep`]
/// builds the per-step solve.  The one-sided product, Cholesky and solve below
/// exist for the tests, as the reference the twisted kernels are checked
/// against (and are themselves checked against faer).
#[derive(Clone, Debug)]
pub struct Banded {
    pub n: usize,
    pub bw: usize,
    /// Original index of each new index.
    pub perm: Vec<usize>,
    /// New index of each original index.
    pub iperm: Vec<usize>,
    /// Lower band, row-major: entry (i, i - k) at `i * (bw + 1) + k`.
    pub band: Vec<f64>,
}

/// Reverse Cuthill-McKee ordering of the symmetric pattern of `triplets`.
pub fn rcm_order(n: usize, triplets: &Triplets<f64>) -> Vec<usize> {
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j, _) in triplets {
        if i != j {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    for a in adj.iter_mut() {
        a.sort_unstable();
        a.dedup();
    }
    let degree: Vec<usize> = adj.iter().map(|a| a.len()).collect();
    let mut visited = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&i| (degree[i], i));
    for &start in &by_degree {
        if visited[start] {
            continue;
        }
        visited[start] = true;
        let mut head = order.len();
        order.push(start);
        while head < order.len() {
            let node = order[head];
            head += 1;
            let mut next: Vec<usize> = adj[node].iter().cloned().filter(|&j| !visited[j]).collect();
            next.sort_by_key(|&j| (degree[j], j));
            for j in next {
                visited[j] = true;
                order.push(j);
            }
        }
    }
    order.reverse();
    order
}

impl Banded {
    /// Assemble `triplets` (duplicates summed) in the ordering `perm`.
    pub fn assemble(n: usize, triplets: &Triplets<f64>, perm: &[usize]) -> Self {
        Self::assemble_with_bandwidth(n, triplets, perm, 0)
    }

    /// As [`Banded::assemble`] with at least `min_bw` stored sub-diagonals.
    pub fn assemble_with_bandwidth(n: usize, triplets: &Triplets<f64>, perm: &[usize], min_bw: usize) -> Self {
        let mut iperm = vec![0; n];
        for (new, &old) in perm.iter().enumerate() {
            iperm[old] = new;
        }
        let bw = triplets
            .iter()
            .map(|&(i, j, _)| iperm[i].abs_diff(iperm[j]))
            .max()
            .unwrap_or(0)
            .max(min_bw);
        let mut band = vec![0.0; n * (bw + 1)];
        for &(i, j, v) in triplets {
            let (a, b) = (iperm[i], iperm[j]);
            if a >= b {
                band[a * (bw + 1) + (a - b)] += v;
            }
        }
        Banded { n, bw, perm: perm.to_vec(), iperm, band }
    }
}

/// Reference products and solve for the tests.
#[cfg(test)]
impl Banded {
    /// y += A x, both in the new ordering.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        let w = self.bw + 1;
        for i in 0..self.n {
            let row = &self.band[i * w..(i + 1) * w];
            let mut acc = row[0] * x[i];
            let xi = x[i];
            for k in 1..w.min(i + 1) {
                let j = i - k;
                acc += row[k] * x[j];
                y[j] += row[k] * xi;
            }
            y[i] += acc;
        }
    }

    /// y += A xa + B xb for two matrices of the same ordering and bandwidth.
    pub fn mul_add2(a: &Banded, xa: &[f64], b: &Banded, xb: &[f64], y: &mut [f64]) {
        assert!(a.bw == b.bw && a.n == b.n);
        let w = a.bw + 1;
        for i in 0..a.n {
            let ra = &a.band[i * w..(i + 1) * w];
            let rb = &b.band[i * w..(i + 1) * w];
            let (xai, xbi) = (xa[i], xb[i]);
            let mut acc = ra[0] * xai + rb[0] * xbi;
            for k in 1..w.min(i + 1) {
                let j = i - k;
                acc += ra[k] * xa[j] + rb[k] * xb[j];
                y[j] += ra[k] * xai + rb[k] * xbi;
            }
            y[i] += acc;
        }
    }

    /// Cholesky factorisation in place (A = L L^T).
    pub fn factorise(&mut self) -> Result<()> {
        band_cholesky(self.n, self.bw, &mut self.band, "effective track matrix")
    }

    /// Solve L L^T x = b in place (new ordering), after [`Banded::factorise`].
    pub fn solve(&self, b: &mut [f64]) {
        let w = self.bw + 1;
        for i in 0..self.n {
            let row = &self.band[i * w..(i + 1) * w];
            let mut s = b[i];
            for k in (1..w.min(i + 1)).rev() {
                s -= row[k] * b[i - k];
            }
            b[i] = s / self.band[i * w];
        }
        for i in (0..self.n).rev() {
            let mut s = b[i];
            for k in (1..w.min(self.n - i)).rev() {
                s -= self.band[(i + k) * w + k] * b[i + k];
            }
            b[i] = s / self.band[i * w];
        }
    }
}

/// Lower band of a symmetric matrix, row-major: entry (i, i - k) at `i * (b + 1) + k`.
pub(crate) fn band_cholesky(n: usize, b: usize, band: &mut [f64], what: &str) -> Result<()> {
    let w = b + 1;
    for i in 0..n {
        let j0 = i.saturating_sub(b);
        for j in j0..=i {
            let mut s = band[i * w + (i - j)];
            for k in j0.max(j.saturating_sub(b))..j {
                s -= band[i * w + (i - k)] * band[j * w + (j - k)];
            }
            if i == j {
                if !(s > 0.0) {
                    return Err(RailvibError::Singular(format!("{what} is not positive definite (pivot {i})")));
                }
                band[i * w] = s.sqrt();
            } else {
                band[i * w + (i - j)] = s / band[j * w];
            }
        }
    }
    Ok(())
}
