//! The per-step free track response of the time-domain engine with a
//! "twisted" (two-sided) factorisation of the banded effective matrix.
//!
//! The effective matrix `A = K + a0 M + a1 C` (symmetric positive definite,
//! banded with half-bandwidth `b` in the RCM ordering) is split into a top
//! block `T = [0, m)`, a separator `s = [m, m + b)` and a bottom block
//! `B = [m + b, n)`, the bottom taken in reverse order.  In the ordering
//! `[T, B reversed, s]` the Cholesky factor is
//!
//! ```text
//!     | L_T    0      0   |        L_T L_T^T = A_TT,  L_T E_T = A_Ts,
//! L = | 0      L_B    0   |        L_B L_B^T = A_BB,  L_B E_B = A_Bs,
//!     | E_T^T  E_B^T  L_S |        L_S L_S^T = A_ss - E_T^T E_T - E_B^T E_B,
//! ```
//!
//! with `E_T`, `E_B` non-zero only in their last `b` rows (the band).  A solve
//! is then two independent forward sweeps (top down and bottom up), a `b x b`
//! separator solve, and two independent back sweeps: the two chains of
//! dependent multiply-adds are interleaved in one loop, which halves the
//! latency that bounds a banded triangular solve.  The product
//! `M h_m + C h_c` (Newmark history) is computed first, for all rows at once
//! by diagonals: its rows are independent, so it runs in vector registers,
//! where fused into the serial sweeps it was scalar and bound by its loads
//! (3.6 -> 2.8 us per step for the thesis track with AVX2).
//!
//! With `FMA = true` the sweeps use fused multiply-adds (`f64::mul_add`); the
//! caller compiles that variant only for CPUs that have them (see
//! `crate::timedomain::Simulation::advance`).

use super::banded::band_cholesky;
use crate::error::{RailvibError, Result};

/// `c - a b`, fused or not.
#[inline(always)]
pub(crate) fn fnma<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { (-a).mul_add(b, c) } else { c - a * b }
}

/// `a b + c`, fused or not.
#[inline(always)]
pub(crate) fn fma<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// One side (top, or bottom reversed) of the twisted factorisation, in the
/// layout the sweeps read: row `p` of the chain at `p * b`.
#[derive(Clone, Debug)]
struct Side {
    /// Physical row of chain position p.
    rows: Vec<usize>,
    /// L(p, p - b + q) / L(p, p) at `p * b + q` (zeros before the start).
    lower: Vec<f64>,
    /// L(p + 1 + q, p) / L(p, p) at `p * b + q` (zeros past the end).
    upper: Vec<f64>,
    rdiag: Vec<f64>,
    /// E (last b rows of the chain) x separator: E[r][c] at `r * b + c`,
    /// row r = chain position len - b + r.
    e: Vec<f64>,
}

impl Side {
    /// Factorise the block of `rows` (chain order) of the full band `full`
    /// (lower band, bandwidth b, of the whole matrix) and its coupling to the
    /// separator rows `sep`.
    fn new(full: &[f64], b: usize, rows: Vec<usize>, sep: &[usize]) -> Result<Self> {
        let w = b + 1;
        let len = rows.len();
        let entry = |i: usize, j: usize| -> f64 {
            let (hi, lo) = if i >= j { (i, j) } else { (j, i) };
            if hi - lo > b { 0.0 } else { full[hi * w + (hi - lo)] }
        };
        let mut band = vec![0.0; len * w];
        for p in 0..len {
            for k in 0..=b.min(p) {
                band[p * w + k] = entry(rows[p], rows[p - k]);
            }
        }
        band_cholesky(len, b, &mut band, "effective track matrix")?;
        let rdiag: Vec<f64> = (0..len).map(|p| 1.0 / band[p * w]).collect();
        let mut lower = vec![0.0; len * b];
        let mut upper = vec![0.0; len * b];
        for p in 0..len {
            for k in 1..=b.min(p) {
                let l = band[p * w + k]; // L(p, p - k)
                lower[p * b + b - k] = l * rdiag[p];
                upper[(p - k) * b + k - 1] = l * rdiag[p - k];
            }
        }
        // E = L^-1 A_(side, sep): forward substitution, column by column; the
        // coupling (and so E) lives in the last b chain positions.
        let mut e = vec![0.0; b * b];
        for (c, &sc) in sep.iter().enumerate() {
            let mut col = vec![0.0; len];
            for p in 0..len {
                let mut s = entry(rows[p], sc);
                for k in 1..=b.min(p) {
                    s -= band[p * w + k] * col[p - k];
                }
                col[p] = s * rdiag[p];
            }
            for (p, &v) in col.iter().enumerate() {
                if p + b < len && v != 0.0 {
                    return Err(RailvibError::Singular("twisted factorisation: coupling outside the band".into()));
                }
            }
            for r in 0..b {
                e[r * b + c] = col[len - b + r];
            }
        }
        Ok(Side { rows, lower, upper, rdiag, e })
    }
}

/// The free track response `u_free = A^-1 (M h_m + C h_c)` with the twisted
/// factorisation (see the module documentation).
#[derive(Clone, Debug)]
pub struct TwistedStep {
    n: usize,
    b: usize,
    /// M and C by diagonals, for the row-parallel product: entry (i, i - b + m)
    /// at `m * n + i` (zero outside the matrix).
    m_diag: Vec<f64>,
    c_diag: Vec<f64>,
    /// `M h_m + C h_c` of the current step.
    y: Vec<f64>,
    top: Side,
    bottom: Side,
    /// Separator rows and the Cholesky factor of its Schur complement (dense b x b, row-major).
    sep: Vec<usize>,
    ls: Vec<f64>,
    /// Padded history vectors (value i at b + i) and the chain values.
    hm: Vec<f64>,
    hc: Vec<f64>,
    xt: Vec<f64>,
    xb: Vec<f64>,
}

/// Full-band (both triangles) row-major copy of a lower band.
fn full_band(n: usize, b: usize, band: &[f64]) -> Vec<f64> {
    let (w, w2) = (b + 1, 2 * b + 1);
    let mut f = vec![0.0; n * w2];
    for i in 0..n {
        for k in 0..=b.min(i) {
            let v = band[i * w + k];
            f[i * w2 + b - k] = v;
            f[(i - k) * w2 + b + k] = v;
        }
    }
    f
}

impl TwistedStep {
    /// Half-bandwidth of the matrix.
    pub fn bandwidth(&self) -> usize {
        self.b
    }

    /// Smallest matrix the twisted split handles (each side at least b rows).
    pub fn min_size(b: usize) -> usize {
        3 * b.max(1) + 2
    }

    /// From the lower bands (bandwidth `b`, same ordering) of M, C and the
    /// (unfactorised) effective matrix.
    pub fn new(n: usize, b: usize, mass: &[f64], damp: &[f64], eff: &[f64]) -> Result<Self> {
        let b = b.max(1);
        if n < Self::min_size(b) {
            return Err(RailvibError::invalid("track dofs", n, &format!("the twisted solver needs >= {}", Self::min_size(b))));
        }
        let m = (n - b) / 2;
        let sep: Vec<usize> = (m..m + b).collect();
        let (m_full, c_full) = (full_band(n, b, mass), full_band(n, b, damp));
        let top = Side::new(eff, b, (0..m).collect(), &sep)?;
        let mut bottom = Side::new(eff, b, (m + b..n).rev().collect(), &sep)?;
        // The bottom chain's sweep coefficients are stored negated (the sweeps
        // add where the top's subtract): the two chains then differ in their
        // instructions, which keeps the compiler from packing them into one
        // vector register (the packing puts shuffles on both dependency chains).
        bottom.lower.iter_mut().chain(bottom.upper.iter_mut()).for_each(|x| *x = -*x);
        let w = b + 1;
        // Schur complement of the separator, then its Cholesky factor.
        let mut ls = vec![0.0; b * b];
        for r in 0..b {
            for c in 0..=r {
                let (i, j) = (sep[r], sep[c]);
                let mut s = eff[i * w + (i - j)];
                for q in 0..b {
                    s -= top.e[q * b + r] * top.e[q * b + c] + bottom.e[q * b + r] * bottom.e[q * b + c];
                }
                ls[r * b + c] = s;
            }
        }
        for j in 0..b {
            let mut d = ls[j * b + j];
            for k in 0..j {
                d -= ls[j * b + k] * ls[j * b + k];
            }
            if !(d > 0.0) {
                return Err(RailvibError::Singular("effective track matrix: separator Schur complement is not positive definite".into()));
            }
            let d = d.sqrt();
            ls[j * b + j] = d;
            for i in j + 1..b {
                let mut s = ls[i * b + j];
                for k in 0..j {
                    s -= ls[i * b + k] * ls[j * b + k];
                }
                ls[i * b + j] = s / d;
            }
        }
        let w2 = 2 * b + 1;
        let by_diagonal = |full: &[f64]| -> Vec<f64> {
            let mut d = vec![0.0; w2 * n];
            for i in 0..n {
                for m in 0..w2 {
                    d[m * n + i] = full[i * w2 + m];
                }
            }
            d
        };
        let (m_diag, c_diag) = (by_diagonal(&m_full), by_diagonal(&c_full));
        Ok(TwistedStep {
            n,
            b,
            m_diag,
            c_diag,
            y: vec![0.0; n],
            xt: vec![0.0; top.rows.len()],
            xb: vec![0.0; bottom.rows.len()],
            top,
            bottom,
            sep,
            ls,
            hm: vec![0.0; n + 2 * b],
            hc: vec![0.0; n + 2 * b],
        })
    }

    /// `out = A^-1 (M h_m + C h_c)`, `h_m = k0 u + k2 v + k3 a`, `h_c = k1 u + k4 v + k5 a`.
    #[inline(always)]
    pub fn run<const FMA: bool>(&mut self, k: [f64; 6], u: &[f64], v: &[f64], a: &[f64], out: &mut [f64]) {
        match self.b {
            1 => self.run_bw::<1, FMA>(k, u, v, a, out),
            2 => self.run_bw::<2, FMA>(k, u, v, a, out),
            3 => self.run_bw3::<FMA>(k, u, v, a, out),
            4 => self.run_bw::<4, FMA>(k, u, v, a, out),
            5 => self.run_bw::<5, FMA>(k, u, v, a, out),
            6 => self.run_bw::<6, FMA>(k, u, v, a, out),
            7 => self.run_bw::<7, FMA>(k, u, v, a, out),
            8 => self.run_bw::<8, FMA>(k, u, v, a, out),
            _ => self.run_general::<FMA>(k, u, v, a, out),
        }
    }

    /// Separator solve `x_s = L_S^-T L_S^-1 (y_s - E_T^T w_T - E_B^T w_B)`, with
    /// `w` the last BW forward values of each side, then `y - E x_s` on those
    /// values (`*_tail`, the last BW entries of each chain) for the back sweeps.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn separator<const BW: usize, const FMA: bool>(
        ys: [f64; BW], top_e: &[f64], bot_e: &[f64], ls: &[f64], wt: [f64; BW], wb: [f64; BW],
        xt_tail: &mut [f64], xb_tail: &mut [f64],
    ) -> [f64; BW] {
        let mut xs = [0.0f64; BW];
        for c in 0..BW {
            let mut r = ys[c];
            for q in 0..BW {
                r = fnma::<FMA>(top_e[q * BW + c], wt[q], r);
                r = fnma::<FMA>(bot_e[q * BW + c], wb[q], r);
            }
            for j in 0..c {
                r = fnma::<FMA>(ls[c * BW + j], xs[j], r);
            }
            xs[c] = r / ls[c * BW + c];
        }
        for c in (0..BW).rev() {
            let mut r = xs[c];
            for j in c + 1..BW {
                r = fnma::<FMA>(ls[j * BW + c], xs[j], r);
            }
            xs[c] = r / ls[c * BW + c];
        }
        for q in 0..BW {
            for c in 0..BW {
                xt_tail[q] = fnma::<FMA>(top_e[q * BW + c], xs[c], xt_tail[q]);
                xb_tail[q] = fnma::<FMA>(bot_e[q * BW + c], xs[c], xb_tail[q]);
            }
        }
        xs
    }

    /// `y = M h_m + C h_c` for all rows (padded history vectors), eight rows
    /// at a time by diagonals: independent rows, so the multiply-adds run in
    /// vector registers (the sweeps that follow are serial chains).
    #[inline(always)]
    fn product<const FMA: bool>(n: usize, b: usize, md: &[f64], cd: &[f64], hm: &[f64], hc: &[f64], y: &mut [f64]) {
        const L: usize = 8;
        let w2 = 2 * b + 1;
        let (md, cd, y) = (&md[..w2 * n], &cd[..w2 * n], &mut y[..n]);
        let (hm, hc) = (&hm[..n + 2 * b], &hc[..n + 2 * b]);
        let full = n - n % L;
        for i0 in (0..full).step_by(L) {
            let mut sm = [0.0f64; L];
            let mut sc = [0.0f64; L];
            for m in 0..w2 {
                let (Some(mr), Some(cr)) = (md[m * n + i0..].first_chunk::<L>(), cd[m * n + i0..].first_chunk::<L>()) else { continue };
                let (Some(hmr), Some(hcr)) = (hm[i0 + m..].first_chunk::<L>(), hc[i0 + m..].first_chunk::<L>()) else { continue };
                for l in 0..L {
                    sm[l] = fma::<FMA>(mr[l], hmr[l], sm[l]);
                    sc[l] = fma::<FMA>(cr[l], hcr[l], sc[l]);
                }
            }
            for l in 0..L {
                y[i0 + l] = sm[l] + sc[l];
            }
        }
        for i in full..n {
            let (mut sm, mut sc) = (0.0f64, 0.0f64);
            for m in 0..w2 {
                sm = fma::<FMA>(md[m * n + i], hm[i + m], sm);
                sc = fma::<FMA>(cd[m * n + i], hc[i + m], sc);
            }
            y[i] = sm + sc;
        }
    }

    /// Bandwidth 3 (a rail on rigid pads: w, theta per node), the chain
    /// values in named locals so that they stay in registers.
    #[inline(always)]
    fn run_bw3<const FMA: bool>(&mut self, k: [f64; 6], u: &[f64], v: &[f64], a: &[f64], out: &mut [f64]) {
        const BW: usize = 3;
        let n = self.n;
        let [k0, k1, k2, k3, k4, k5] = k;
        {
            let (hm, hc) = (&mut self.hm[BW..BW + n], &mut self.hc[BW..BW + n]);
            let (u, v, a) = (&u[..n], &v[..n], &a[..n]);
            for i in 0..n {
                hm[i] = fma::<FMA>(k0, u[i], fma::<FMA>(k2, v[i], k3 * a[i]));
                hc[i] = fma::<FMA>(k1, u[i], fma::<FMA>(k4, v[i], k5 * a[i]));
            }
        }
        Self::product::<FMA>(n, BW, &self.m_diag, &self.c_diag, &self.hm, &self.hc, &mut self.y);
        let y = &self.y[..n];
        let (top, bot) = (&self.top, &self.bottom);
        let (nt, nb) = (top.rows.len(), bot.rows.len());
        let (xt, xb) = (&mut self.xt[..nt], &mut self.xb[..nb]);
        let (tl, bl) = (&top.lower[..nt * BW], &bot.lower[..nb * BW]);
        let (tr, br) = (&top.rdiag[..nt], &bot.rdiag[..nb]);
        // Forward: t_{p} needs x_{p-3}, x_{p-2}, x_{p-1} (top: a3, a2, a1; bottom: b3, b2, b1).
        let (mut a3, mut a2, mut a1) = (0.0f64, 0.0f64, 0.0f64);
        let (mut b3, mut b2, mut b1) = (0.0f64, 0.0f64, 0.0f64);
        for p in 0..nt {
            let yt = y[p];
            let yb = y[n - 1 - p];
            let (lt, lb) = (&tl[p * BW..p * BW + BW], &bl[p * BW..p * BW + BW]);
            let tt = fnma::<FMA>(lt[2], a1, fnma::<FMA>(lt[1], a2, fnma::<FMA>(lt[0], a3, yt * tr[p])));
            let tb = fma::<FMA>(lb[2], b1, fma::<FMA>(lb[1], b2, fma::<FMA>(lb[0], b3, yb * br[p])));
            (a3, a2, a1) = (a2, a1, tt);
            (b3, b2, b1) = (b2, b1, tb);
            xt[p] = tt;
            xb[p] = tb;
        }
        for p in nt..nb {
            let yb = y[n - 1 - p];
            let lb = &bl[p * BW..p * BW + BW];
            let tb = fma::<FMA>(lb[2], b1, fma::<FMA>(lb[1], b2, fma::<FMA>(lb[0], b3, yb * br[p])));
            (b3, b2, b1) = (b2, b1, tb);
            xb[p] = tb;
        }
        // Separator (last three chain values of each side: a3 a2 a1, b3 b2 b1).
        let mut ys = [0.0f64; BW];
        for c in 0..BW {
            ys[c] = y[self.sep[c]];
        }
        let (xt_tail, xb_tail) = (&mut xt[nt - BW..], &mut xb[nb - BW..]);
        let xs = Self::separator::<BW, FMA>(ys, &top.e, &bot.e, &self.ls, [a3, a2, a1], [b3, b2, b1], xt_tail, xb_tail);
        let out = &mut out[..n];
        for (c, &s) in self.sep.iter().enumerate() {
            out[s] = xs[c];
        }
        // Back: t_p needs x_{p+1}, x_{p+2}, x_{p+3} (a1 a2 a3 / b1 b2 b3).
        let (tu, bu) = (&top.upper[..nt * BW], &bot.upper[..nb * BW]);
        let (mut a1, mut a2, mut a3) = (0.0f64, 0.0f64, 0.0f64);
        let (mut b1, mut b2, mut b3) = (0.0f64, 0.0f64, 0.0f64);
        for p in (nt..nb).rev() {
            let ub = &bu[p * BW..p * BW + BW];
            let tb = fma::<FMA>(ub[0], b1, fma::<FMA>(ub[1], b2, fma::<FMA>(ub[2], b3, xb[p] * br[p])));
            (b3, b2, b1) = (b2, b1, tb);
            out[n - 1 - p] = tb;
        }
        for p in (0..nt).rev() {
            let (ut, ub) = (&tu[p * BW..p * BW + BW], &bu[p * BW..p * BW + BW]);
            let tt = fnma::<FMA>(ut[0], a1, fnma::<FMA>(ut[1], a2, fnma::<FMA>(ut[2], a3, xt[p] * tr[p])));
            let tb = fma::<FMA>(ub[0], b1, fma::<FMA>(ub[1], b2, fma::<FMA>(ub[2], b3, xb[p] * br[p])));
            (a3, a2, a1) = (a2, a1, tt);
            (b3, b2, b1) = (b2, b1, tb);
            out[p] = tt;
            out[n - 1 - p] = tb;
        }
    }

    #[inline(always)]
    fn run_bw<const BW: usize, const FMA: bool>(&mut self, k: [f64; 6], u: &[f64], v: &[f64], a: &[f64], out: &mut [f64]) {
        let n = self.n;
        let [k0, k1, k2, k3, k4, k5] = k;
        {
            let (hm, hc) = (&mut self.hm[BW..BW + n], &mut self.hc[BW..BW + n]);
            for i in 0..n {
                let (ui, vi, ai) = (u[i], v[i], a[i]);
                hm[i] = fma::<FMA>(k0, ui, fma::<FMA>(k2, vi, k3 * ai));
                hc[i] = fma::<FMA>(k1, ui, fma::<FMA>(k4, vi, k5 * ai));
            }
        }
        Self::product::<FMA>(n, BW, &self.m_diag, &self.c_diag, &self.hm, &self.hc, &mut self.y);
        let y = &self.y[..n];
        let (top, bot) = (&self.top, &self.bottom);
        let (nt, nb) = (top.rows.len(), bot.rows.len());
        let (xt, xb) = (&mut self.xt[..nt], &mut self.xb[..nb]);
        // Forward sweeps, the two chains interleaved;
        // win[q] = x_{p - BW + q} (newest last, kept in registers).
        let mut wt = [0.0f64; BW];
        let mut wb = [0.0f64; BW];
        for p in 0..nt {
            let yt = y[p];
            let yb = y[n - 1 - p];
            let (lt, lb) = (&top.lower[p * BW..p * BW + BW], &bot.lower[p * BW..p * BW + BW]);
            let mut tt = yt * top.rdiag[p];
            let mut tb = yb * bot.rdiag[p];
            for q in 0..BW {
                tt = fnma::<FMA>(lt[q], wt[q], tt);
                tb = fma::<FMA>(lb[q], wb[q], tb);
            }
            for q in 0..BW - 1 {
                wt[q] = wt[q + 1];
                wb[q] = wb[q + 1];
            }
            wt[BW - 1] = tt;
            wb[BW - 1] = tb;
            xt[p] = tt;
            xb[p] = tb;
        }
        for p in nt..nb {
            let yb = y[n - 1 - p];
            let lb = &bot.lower[p * BW..p * BW + BW];
            let mut tb = yb * bot.rdiag[p];
            for q in 0..BW {
                tb = fma::<FMA>(lb[q], wb[q], tb);
            }
            for q in 0..BW - 1 {
                wb[q] = wb[q + 1];
            }
            wb[BW - 1] = tb;
            xb[p] = tb;
        }
        // Separator.
        let mut ys = [0.0f64; BW];
        for c in 0..BW {
            ys[c] = y[self.sep[c]];
        }
        let xs = Self::separator::<BW, FMA>(ys, &top.e, &bot.e, &self.ls, wt, wb, &mut xt[nt - BW..], &mut xb[nb - BW..]);
        for (c, &s) in self.sep.iter().enumerate() {
            out[s] = xs[c];
        }
        // Back sweeps, interleaved; win[q] = x_{p + 1 + q} (newest first).
        let out = &mut out[..n];
        let mut wt = [0.0f64; BW];
        let mut wb = [0.0f64; BW];
        for p in (nt..nb).rev() {
            let ub = &bot.upper[p * BW..p * BW + BW];
            let mut tb = xb[p] * bot.rdiag[p];
            for q in (0..BW).rev() {
                tb = fma::<FMA>(ub[q], wb[q], tb);
            }
            for q in (1..BW).rev() {
                wb[q] = wb[q - 1];
            }
            wb[0] = tb;
            out[n - 1 - p] = tb;
        }
        for p in (0..nt).rev() {
            let (ut, ub) = (&top.upper[p * BW..p * BW + BW], &bot.upper[p * BW..p * BW + BW]);
            let mut tt = xt[p] * top.rdiag[p];
            let mut tb = xb[p] * bot.rdiag[p];
            for q in (0..BW).rev() {
                tt = fnma::<FMA>(ut[q], wt[q], tt);
                tb = fma::<FMA>(ub[q], wb[q], tb);
            }
            for q in (1..BW).rev() {
                wt[q] = wt[q - 1];
                wb[q] = wb[q - 1];
            }
            wt[0] = tt;
            wb[0] = tb;
            out[p] = tt;
            out[n - 1 - p] = tb;
        }
    }

    pub(crate) fn run_general<const FMA: bool>(&mut self, k: [f64; 6], u: &[f64], v: &[f64], a: &[f64], out: &mut [f64]) {
        let (n, b) = (self.n, self.b);
        let [k0, k1, k2, k3, k4, k5] = k;
        for i in 0..n {
            self.hm[b + i] = k0 * u[i] + k2 * v[i] + k3 * a[i];
            self.hc[b + i] = k1 * u[i] + k4 * v[i] + k5 * a[i];
        }
        Self::product::<FMA>(n, b, &self.m_diag, &self.c_diag, &self.hm, &self.hc, &mut self.y);
        let row = |s: &Self, i: usize| -> f64 { s.y[i] };
        let (nt, nb) = (self.top.rows.len(), self.bottom.rows.len());
        for (side_is_top, len) in [(true, nt), (false, nb)] {
            for p in 0..len {
                let side = if side_is_top { &self.top } else { &self.bottom };
                let sgn = if side_is_top { 1.0 } else { -1.0 };
                let mut t = row(self, side.rows[p]) * side.rdiag[p];
                for q in 0..b {
                    if p + q >= b {
                        let x = if side_is_top { self.xt[p + q - b] } else { self.xb[p + q - b] };
                        t -= sgn * side.lower[p * b + q] * x;
                    }
                }
                if side_is_top { self.xt[p] = t } else { self.xb[p] = t }
            }
        }
        let mut xs = vec![0.0; b];
        for c in 0..b {
            let mut r = row(self, self.sep[c]);
            for q in 0..b {
                r -= self.top.e[q * b + c] * self.xt[nt - b + q] + self.bottom.e[q * b + c] * self.xb[nb - b + q];
            }
            for j in 0..c {
                r -= self.ls[c * b + j] * xs[j];
            }
            xs[c] = r / self.ls[c * b + c];
        }
        for c in (0..b).rev() {
            let mut r = xs[c];
            for j in c + 1..b {
                r -= self.ls[j * b + c] * xs[j];
            }
            xs[c] = r / self.ls[c * b + c];
        }
        for q in 0..b {
            for c in 0..b {
                self.xt[nt - b + q] -= self.top.e[q * b + c] * xs[c];
                self.xb[nb - b + q] -= self.bottom.e[q * b + c] * xs[c];
            }
        }
        for (c, &s) in self.sep.iter().enumerate() {
            out[s] = xs[c];
        }
        for side_is_top in [true, false] {
            let side = if side_is_top { &self.top } else { &self.bottom };
            let sgn = if side_is_top { 1.0 } else { -1.0 };
            let len = side.rows.len();
            for p in (0..len).rev() {
                let x = if side_is_top { &mut self.xt } else { &mut self.xb };
                let mut t = x[p] * side.rdiag[p];
                for q in 0..b {
                    if p + 1 + q < len {
                        t -= sgn * side.upper[p * b + q] * x[p + 1 + q];
                    }
                }
                x[p] = t;
                out[side.rows[p]] = t;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random-ish SPD banded matrix (diagonally dominant) and two others.
    pub(super) fn bands(n: usize, b: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let w = b + 1;
        let mut m = vec![0.0; n * w];
        let mut c = vec![0.0; n * w];
        let mut e = vec![0.0; n * w];
        for i in 0..n {
            for k in 0..=b.min(i) {
                let s = ((i * 7 + k * 13) % 11) as f64 / 11.0 - 0.5;
                m[i * w + k] = if k == 0 { 4.0 + s } else { 0.3 * s };
                c[i * w + k] = if k == 0 { 2.0 - s } else { 0.2 * s };
                e[i * w + k] = if k == 0 { 10.0 + 2.0 * b as f64 + s } else { s - 0.4 };
            }
        }
        (m, c, e)
    }

    fn dense_reference(n: usize, b: usize, m: &[f64], c: &[f64], e: &[f64], hm: &[f64], hc: &[f64]) -> Vec<f64> {
        let w = b + 1;
        let get = |band: &[f64], i: usize, j: usize| {
            let (hi, lo) = if i >= j { (i, j) } else { (j, i) };
            if hi - lo > b { 0.0 } else { band[hi * w + hi - lo] }
        };
        let mut a = vec![0.0; n * n];
        let mut rhs = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = get(e, i, j);
                rhs[i] += get(m, i, j) * hm[j] + get(c, i, j) * hc[j];
            }
        }
        assert!(crate::linalg::dense::lu_solve(&mut a, &mut rhs, n));
        rhs
    }

    #[test]
    fn twisted_solve_matches_dense_elimination() {
        for &(n, b) in &[(11usize, 1usize), (40, 3), (41, 3), (37, 2), (64, 5), (90, 9), (30, 8)] {
            let (m, c, e) = bands(n, b);
            let u: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let v: Vec<f64> = (0..n).map(|i| (i as f64 * 1.1).cos()).collect();
            let a: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 1.0).collect();
            let k = [2.0, 0.5, -1.0, 0.25, 3.0, -0.7];
            let hm: Vec<f64> = (0..n).map(|i| k[0] * u[i] + k[2] * v[i] + k[3] * a[i]).collect();
            let hc: Vec<f64> = (0..n).map(|i| k[1] * u[i] + k[4] * v[i] + k[5] * a[i]).collect();
            let reference = dense_reference(n, b, &m, &c, &e, &hm, &hc);
            let mut ts = TwistedStep::new(n, b, &m, &c, &e).unwrap();
            for fused in [false, true] {
                let mut out = vec![f64::NAN; n];
                if fused {
                    ts.run::<true>(k, &u, &v, &a, &mut out);
                } else {
                    ts.run::<false>(k, &u, &v, &a, &mut out);
                }
                let scale = reference.iter().fold(0.0f64, |s, x| s.max(x.abs()));
                for i in 0..n {
                    assert!((out[i] - reference[i]).abs() < 1e-12 * scale, "n {n} b {b} fused {fused} row {i}: {} vs {}", out[i], reference[i]);
                }
            }
            let mut out = vec![f64::NAN; n];
            ts.run_general::<false>(k, &u, &v, &a, &mut out);
            let scale = reference.iter().fold(0.0f64, |s, x| s.max(x.abs()));
            for i in 0..n {
                assert!((out[i] - reference[i]).abs() < 1e-12 * scale, "general n {n} b {b} row {i}");
            }
        }
    }

    #[test]
    fn too_small_or_indefinite_is_an_error() {
        let (m, c, e) = bands(6, 3);
        assert!(TwistedStep::new(6, 3, &m, &c, &e).is_err());
        let (m, c, mut e) = bands(40, 2);
        e[20 * 3] = -5.0;
        assert!(TwistedStep::new(40, 2, &m, &c, &e).is_err());
    }
}

/// Timing of the step kernels (`cargo test --release --features timing -- --ignored twisted_timing --nocapture`).
#[cfg(all(test, feature = "timing"))]
mod timing {
    use super::*;

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_fma(ts: &mut TwistedStep, k: [f64; 6], u: &[f64], v: &[f64], a: &[f64], out: &mut [f64], reps: usize) {
        for _ in 0..reps {
            ts.run::<true>(k, u, v, a, out);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_nofma_avx(ts: &mut TwistedStep, k: [f64; 6], u: &[f64], v: &[f64], a: &[f64], out: &mut [f64], reps: usize) {
        for _ in 0..reps {
            ts.run::<false>(k, u, v, a, out);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn product_fma(ts: &mut TwistedStep, reps: usize) {
        for _ in 0..reps {
            TwistedStep::product::<true>(ts.n, 3, &ts.m_diag, &ts.c_diag, &ts.hm, &ts.hc, &mut ts.y);
            std::hint::black_box(&ts.y);
        }
    }

    #[test]
    #[ignore]
    fn twisted_timing() {
        let (n, b) = (610, 3);
        let (m, c, e) = super::tests::bands(n, b);
        let mut ts = TwistedStep::new(n, b, &m, &c, &e).unwrap();
        let u = vec![1.0; n];
        let mut out = vec![0.0; n];
        let k = [1.0, 0.5, 0.2, 0.1, 0.3, 0.4];
        let reps = 20000;
        let t = std::time::Instant::now();
        for _ in 0..reps {
            ts.run::<false>(k, &u, &u, &u, &mut out);
        }
        eprintln!("baseline: {:.2} us", t.elapsed().as_secs_f64() * 1e6 / reps as f64);
        let t = std::time::Instant::now();
        unsafe { run_fma(&mut ts, k, &u, &u, &u, &mut out, reps) };
        eprintln!("avx2+fma: {:.2} us", t.elapsed().as_secs_f64() * 1e6 / reps as f64);
        let t = std::time::Instant::now();
        unsafe { run_nofma_avx(&mut ts, k, &u, &u, &u, &mut out, reps) };
        eprintln!("avx2 no fma: {:.2} us", t.elapsed().as_secs_f64() * 1e6 / reps as f64);
        let t = std::time::Instant::now();
        unsafe { product_fma(&mut ts, reps) };
        eprintln!("product alone (avx2+fma): {:.2} us", t.elapsed().as_secs_f64() * 1e6 / reps as f64);
    }
}
