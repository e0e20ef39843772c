//! The rank-1 coupling of sleeper forces and ground receptances with the
//! receptances interpolated in frequency on the fly (thesis eq. 2.24).
//!
//! The ground is evaluated on a coarse frequency grid g_0 < g_1 < ...; at a
//! fine force frequency f_k in the interval [g_i, g_{i+1}] with fraction
//! t_k = (f_k - g_i) / (g_{i+1} - g_i) the receptance is interpolated linearly
//! in log-magnitude and unwrapped phase,
//!
//! ```text
//! a(f_k) = exp((1 - t) ln a_i + t ln a_{i+1}) = a_i * exp(t * d_i),
//! d_i = Ln(a_{i+1} / a_i)     (principal branch: the unwrapped phase step),
//! ```
//!
//! and the receiver spectrum is the sum over the sleepers s
//!
//! ```text
//! V_r(f_k) = sum_s a_rs(f_k) F_s(f_k).
//! ```
//!
//! On a uniform fine grid t_k grows by the same step delta within an interval,
//! so a(f_{k+1}) = a(f_k) * exp(delta * d_i): two complex exponentials per
//! (receiver, sleeper, interval) and one complex product per fine frequency,
//! instead of an exponential per fine frequency.  Nothing of size
//! receivers x sleepers x fine frequencies is ever stored.
//!
//! The logarithm, arctangent and exponentials of an interval are evaluated
//! for all the sleepers at once by the branch-free functions of
//! [`crate::elementary`], so that they vectorise (they cost more than the
//! products when an interval holds a few fine frequencies, as in a map); on
//! a CPU with AVX2 the loops run in a build for it, with the same results.

use num_complex::Complex64;
use rayon::prelude::*;

use crate::elementary;
use crate::error::{RailvibError, Result};

/// Receivers summed by one task (the forces of an interval stay in cache
/// while they are reused for each of them).
const RECEIVER_BLOCK: usize = 8;
/// Relative deviation of a fraction step from the interval's first step above
/// which the interpolation weight is evaluated afresh (a non-uniform fine grid).
const STEP_TOLERANCE: f64 = 1e-12;

/// Sizes of the coarse receptance array `alpha` (n_g x n_r x n_s, row-major).
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    pub n_grid: usize,
    pub n_receivers: usize,
    pub n_sleepers: usize,
}

/// `V[r, k] = sum_s a_rs(f_k) F[k, s]` (module doc), returned row-major (n_r x n_f).
///
/// `alpha`: coarse receptances (n_g x n_r x n_s); `interval[k]`: the i of fine
/// frequency k (non-decreasing); `fraction[k]`: its t in [0, 1] (t = 0 uses
/// a_i itself, so `fraction = 0` and `interval = k` is the plain sum on the
/// coarse grid); `forces`: fine force spectra (n_f x n_s, frequency-major).
pub fn interpolated_rank1(
    alpha: &[Complex64],
    shape: Shape,
    interval: &[usize],
    fraction: &[f64],
    forces: &[Complex64],
) -> Result<Vec<Complex64>> {
    let Shape { n_receivers, .. } = shape;
    let n_f = interval.len();
    check_inputs(alpha, shape, interval, fraction, forces)?;
    let mut out = vec![Complex64::new(0.0, 0.0); n_receivers * n_f];
    if n_f == 0 || n_receivers == 0 {
        return Ok(out);
    }
    let (f_re, f_im): (Vec<f64>, Vec<f64>) = forces.iter().map(|c| (c.re, c.im)).unzip();
    let sums = Sums { alpha, shape, runs: interval_runs(interval), fraction, f_re: &f_re, f_im: &f_im };
    let wide = has_avx2();
    crate::parallel::install(|| {
        out.par_chunks_mut(RECEIVER_BLOCK * n_f).enumerate().for_each(|(block, rows)| {
            if wide {
                // SAFETY: the CPU has AVX2 (`has_avx2`, checked at run time).
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    sums.block_avx2(block, rows)
                }
            } else {
                sums.block(block, rows)
            }
        });
    })?;
    Ok(out)
}

/// Whether the receiver blocks can run the AVX2 build of the loops.
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The inputs of the sum, shared by the receiver blocks.
struct Sums<'a> {
    alpha: &'a [Complex64],
    shape: Shape,
    runs: Vec<(usize, usize, usize)>,
    fraction: &'a [f64],
    f_re: &'a [f64],
    f_im: &'a [f64],
}

impl Sums<'_> {
    /// The rows of receivers `block * RECEIVER_BLOCK ..` (n_f values each).
    #[inline(always)]
    fn block(&self, block: usize, rows: &mut [Complex64]) {
        let Shape { n_grid, n_receivers, n_sleepers } = self.shape;
        let n_f = self.fraction.len();
        let r0 = block * RECEIVER_BLOCK;
        let mut work = Work::new(n_sleepers);
        for &(i, k0, k1) in &self.runs {
            for (dr, row) in rows.chunks_mut(n_f).enumerate() {
                let r = r0 + dr;
                let a0 = &self.alpha[(i * n_receivers + r) * n_sleepers..][..n_sleepers];
                let a1 = (i + 1 < n_grid)
                    .then(|| &self.alpha[((i + 1) * n_receivers + r) * n_sleepers..][..n_sleepers]);
                work.interval(a0, a1, &self.fraction[k0..k1], &self.f_re[k0 * n_sleepers..k1 * n_sleepers],
                              &self.f_im[k0 * n_sleepers..k1 * n_sleepers], &mut row[k0..k1]);
            }
        }
    }

    /// [`Sums::block`] compiled for AVX2: four lanes instead of SSE2's two.
    /// No FMA is enabled, so no product and sum are fused and the results
    /// are bit-identical to the baseline build's.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn block_avx2(&self, block: usize, rows: &mut [Complex64]) {
        self.block(block, rows)
    }
}

fn check_inputs(alpha: &[Complex64], shape: Shape, interval: &[usize], fraction: &[f64],
                forces: &[Complex64]) -> Result<()> {
    let Shape { n_grid, n_receivers, n_sleepers } = shape;
    let n_f = interval.len();
    if alpha.len() != n_grid * n_receivers * n_sleepers {
        return Err(RailvibError::invalid("alpha", alpha.len(), "must hold n_grid x n_receivers x n_sleepers values"));
    }
    if fraction.len() != n_f || forces.len() != n_f * n_sleepers {
        return Err(RailvibError::invalid("fraction, forces", format!("{} and {} values", fraction.len(), forces.len()),
                                         &format!("must hold n_f = {n_f} and n_f x n_sleepers values")));
    }
    for (k, (&i, &t)) in interval.iter().zip(fraction).enumerate() {
        if i >= n_grid || (t != 0.0 && i + 1 >= n_grid) || !(0.0..=1.0).contains(&t) {
            return Err(RailvibError::invalid(&format!("interval[{k}], fraction[{k}]"), format!("{i}, {t}"),
                                             &format!("need 0 <= t <= 1 and an interval below {n_grid} (its upper end on the grid)")));
        }
        if k > 0 && i < interval[k - 1] {
            return Err(RailvibError::invalid("interval", k, "must be non-decreasing"));
        }
    }
    Ok(())
}

/// (i, k0, k1): the fine frequencies k0..k1 lie in coarse interval i.
fn interval_runs(interval: &[usize]) -> Vec<(usize, usize, usize)> {
    let mut runs = Vec::new();
    let mut k0 = 0;
    for k in 1..=interval.len() {
        if k == interval.len() || interval[k] != interval[k0] {
            runs.push((interval[k0], k0, k));
            k0 = k;
        }
    }
    runs
}

/// Per-task buffers, one value per sleeper, split into real and imaginary
/// parts so that the loops over the sleepers vectorise: the interpolated
/// receptances of one receiver at the current fine frequency (e), their step
/// factors (rho) and the log-ratios d.
struct Work {
    e_re: Vec<f64>,
    e_im: Vec<f64>,
    rho_re: Vec<f64>,
    rho_im: Vec<f64>,
    d_re: Vec<f64>,
    d_im: Vec<f64>,
}

impl Work {
    fn new(n: usize) -> Self {
        Work { e_re: vec![0.0; n], e_im: vec![0.0; n], rho_re: vec![0.0; n], rho_im: vec![0.0; n],
               d_re: vec![0.0; n], d_im: vec![0.0; n] }
    }

    /// The sums of one receiver over the fine frequencies of one interval.
    #[inline(always)]
    fn interval(&mut self, a0: &[Complex64], a1: Option<&[Complex64]>, t: &[f64], f_re: &[f64], f_im: &[f64],
                out: &mut [Complex64]) {
        let n = a0.len();
        let interpolate = t.iter().any(|&x| x != 0.0);
        if let (true, Some(a1)) = (interpolate, a1) {
            self.log_ratios(a0, a1);
        }
        let step = if t.len() > 1 { t[1] - t[0] } else { 0.0 };
        let uniform = interpolate && step != 0.0;
        if uniform {
            exponentials(&self.d_re, &self.d_im, step, &mut self.rho_re, &mut self.rho_im);
        }
        let mut fresh = true;
        for (m, (&tk, o)) in t.iter().zip(out.iter_mut()).enumerate() {
            // the recurrence holds while the fractions grow by `step`
            if !uniform || (m > 0 && (tk - t[m - 1] - step).abs() > STEP_TOLERANCE * step.abs()) {
                fresh = true;
            }
            if fresh {
                self.set(a0, tk);
            }
            let (fr, fi) = (&f_re[m * n..(m + 1) * n], &f_im[m * n..(m + 1) * n]);
            // the last fine frequency of the interval needs no next value
            let advance = uniform && m + 1 < t.len();
            *o = self.dot_and_advance(fr, fi, advance);
            fresh = false;
        }
    }

    /// d = Ln(a1 / a0) per sleeper, principal branch (module doc): the
    /// vectorised logarithm and arctangent, and the library's where an
    /// argument lies outside their domain (a zero or non-finite receptance).
    #[inline(always)]
    fn log_ratios(&mut self, a0: &[Complex64], a1: &[Complex64]) {
        let mut outside = 0usize;
        for (((x0, x1), dr), di) in a0.iter().zip(a1).zip(self.d_re.iter_mut()).zip(self.d_im.iter_mut()) {
            // ln|q| = ln(|a1|^2 / |a0|^2) / 2, arg q = arg(a1 conj(a0)): no complex division
            let q = x1.norm_sqr() / x0.norm_sqr();
            let (p_re, p_im) = (x1.re * x0.re + x1.im * x0.im, x1.im * x0.re - x1.re * x0.im);
            *dr = 0.5 * elementary::ln(q);
            *di = elementary::atan2(p_im, p_re);
            outside += usize::from(!(elementary::ln_domain(q) && elementary::atan2_domain(p_im, p_re)));
        }
        if outside > 0 {
            for (s, (x0, x1)) in a0.iter().zip(a1).enumerate() {
                let q = x1.norm_sqr() / x0.norm_sqr();
                let p = x1 * x0.conj();
                if !(elementary::ln_domain(q) && elementary::atan2_domain(p.im, p.re)) {
                    let d = log_ratio(*x1, *x0);
                    (self.d_re[s], self.d_im[s]) = (d.re, d.im);
                }
            }
        }
    }

    /// e = a0 exp(t d) (a0 itself at t = 0).
    #[inline(always)]
    fn set(&mut self, a0: &[Complex64], t: f64) {
        if t == 0.0 {
            for ((a, er), ei) in a0.iter().zip(self.e_re.iter_mut()).zip(self.e_im.iter_mut()) {
                (*er, *ei) = (a.re, a.im);
            }
            return;
        }
        exponentials(&self.d_re, &self.d_im, t, &mut self.e_re, &mut self.e_im);
        for ((a, er), ei) in a0.iter().zip(self.e_re.iter_mut()).zip(self.e_im.iter_mut()) {
            let (xr, xi) = (*er, *ei);
            (*er, *ei) = (a.re * xr - a.im * xi, a.re * xi + a.im * xr);
        }
    }

    /// sum_s e_s F_s (four partial sums, so that the loop vectorises), and
    /// then (``advance``) e *= rho for the next fine frequency, in one pass.
    #[inline(always)]
    fn dot_and_advance(&mut self, f_re: &[f64], f_im: &[f64], advance: bool) -> Complex64 {
        const L: usize = 4;
        let (mut acc_re, mut acc_im) = ([0.0f64; L], [0.0f64; L]);
        let n = self.e_re.len();
        let full = n - n % L;
        let (e_re, e_im, rho_re, rho_im) = (&mut self.e_re[..n], &mut self.e_im[..n], &self.rho_re[..n], &self.rho_im[..n]);
        let (f_re, f_im) = (&f_re[..n], &f_im[..n]);
        for j in (0..full).step_by(L) {
            for l in 0..L {
                let (er, ei, fr, fi) = (e_re[j + l], e_im[j + l], f_re[j + l], f_im[j + l]);
                acc_re[l] += er * fr - ei * fi;
                acc_im[l] += er * fi + ei * fr;
                if advance {
                    let (rr, ri) = (rho_re[j + l], rho_im[j + l]);
                    e_re[j + l] = er * rr - ei * ri;
                    e_im[j + l] = er * ri + ei * rr;
                }
            }
        }
        let mut re: f64 = acc_re.iter().sum();
        let mut im: f64 = acc_im.iter().sum();
        for j in full..n {
            let (er, ei) = (e_re[j], e_im[j]);
            re += er * f_re[j] - ei * f_im[j];
            im += er * f_im[j] + ei * f_re[j];
            if advance {
                e_re[j] = er * rho_re[j] - ei * rho_im[j];
                e_im[j] = er * rho_im[j] + ei * rho_re[j];
            }
        }
        Complex64::new(re, im)
    }
}

/// out = exp(t d) per sleeper: the vectorised exponential, and the library's
/// where |t d| > 4 or is not finite.
#[inline(always)]
fn exponentials(d_re: &[f64], d_im: &[f64], t: f64, out_re: &mut [f64], out_im: &mut [f64]) {
    let mut outside = 0usize;
    for (((dr, di), or), oi) in d_re.iter().zip(d_im).zip(out_re.iter_mut()).zip(out_im.iter_mut()) {
        let (zr, zi) = (dr * t, di * t);
        (*or, *oi) = elementary::exp(zr, zi);
        outside += usize::from(!elementary::exp_domain(zr, zi));
    }
    if outside > 0 {
        for (s, (dr, di)) in d_re.iter().zip(d_im).enumerate() {
            let (zr, zi) = (dr * t, di * t);
            if !elementary::exp_domain(zr, zi) {
                let e = Complex64::new(zr, zi).exp();
                (out_re[s], out_im[s]) = (e.re, e.im);
            }
        }
    }
}

/// Ln(a1 / a0), principal branch, by the library functions: one logarithm
/// and one arctangent, no complex division.
fn log_ratio(a1: Complex64, a0: Complex64) -> Complex64 {
    let p = a1 * a0.conj();
    Complex64::new(0.5 * (a1.norm_sqr() / a0.norm_sqr()).ln(), p.im.atan2(p.re))
}

/// Values at the pair distances of fields tabulated on distance nodes, by
/// 4-point Lagrange interpolation: `out[p, m] = sum_q w[m, q] table[p, j[m] + q]`
/// for each row p of `table` (n_rows x n_nodes) and each pair m; returned
/// row-major (n_rows x n_pairs).
pub fn lagrange_rows(table: &[Complex64], n_nodes: usize, stencil: &[usize], weights: &[f64]) -> Result<Vec<Complex64>> {
    let n_pairs = stencil.len();
    if n_nodes < 4 || table.len() % n_nodes != 0 {
        return Err(RailvibError::invalid("table", table.len(), &format!("must hold whole rows of n_nodes = {n_nodes} >= 4 values")));
    }
    if weights.len() != 4 * n_pairs {
        return Err(RailvibError::invalid("weights", weights.len(), "must hold 4 weights per pair"));
    }
    if let Some((m, &j)) = stencil.iter().enumerate().find(|(_, &j)| j + 4 > n_nodes) {
        return Err(RailvibError::invalid(&format!("stencil[{m}]"), j, &format!("must be at most n_nodes - 4 = {}", n_nodes - 4)));
    }
    let n_rows = table.len() / n_nodes;
    let mut out = vec![Complex64::new(0.0, 0.0); n_rows * n_pairs];
    if n_pairs == 0 {
        return Ok(out);
    }
    crate::parallel::install(|| {
        out.par_chunks_mut(n_pairs).zip(table.par_chunks(n_nodes)).for_each(|(row, t)| {
            for ((o, &j), w) in row.iter_mut().zip(stencil).zip(weights.chunks_exact(4)) {
                *o = t[j] * w[0] + t[j + 1] * w[1] + t[j + 2] * w[2] + t[j + 3] * w[3];
            }
        });
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    /// The recurrence equals the direct log-polar interpolation a_i exp(t d_i).
    #[test]
    fn recurrence_matches_direct_interpolation() {
        let (n_g, n_r, n_s) = (4, 3, 5);
        let alpha: Vec<Complex64> = (0..n_g * n_r * n_s)
            .map(|j| c(1.0 + 0.3 * (j as f64 * 0.7).sin(), 0.8 * (j as f64 * 1.3).cos()))
            .collect();
        let fine: Vec<f64> = (0..27).map(|k| 0.11 * k as f64).collect(); // grid 0, 1, 2, 3
        let interval: Vec<usize> = fine.iter().map(|&f| (f.floor() as usize).min(n_g - 2)).collect();
        let fraction: Vec<f64> = fine.iter().zip(&interval).map(|(&f, &i)| f - i as f64).collect();
        let forces: Vec<Complex64> = (0..fine.len() * n_s).map(|j| c((j as f64).cos(), (j as f64 * 0.5).sin())).collect();
        let shape = Shape { n_grid: n_g, n_receivers: n_r, n_sleepers: n_s };
        let v = interpolated_rank1(&alpha, shape, &interval, &fraction, &forces).unwrap();
        for r in 0..n_r {
            for k in 0..fine.len() {
                let (i, t) = (interval[k], fraction[k]);
                let want: Complex64 = (0..n_s)
                    .map(|s| {
                        let a0 = alpha[(i * n_r + r) * n_s + s];
                        let a1 = alpha[((i + 1) * n_r + r) * n_s + s];
                        a0 * ((a1 / a0).ln() * t).exp() * forces[k * n_s + s]
                    })
                    .sum();
                assert!((v[r * fine.len() + k] - want).norm() < 1e-13 * want.norm().max(1.0), "r {r} k {k}");
            }
        }
    }

    /// Receptances that exercise every branch of the fast functions: phase
    /// steps near +-pi, a magnitude jump of e^12 between grid points (the
    /// library exponential beyond |t d| = 4), a non-uniform fine grid.
    fn awkward_case() -> (Vec<Complex64>, Shape, Vec<usize>, Vec<f64>, Vec<Complex64>) {
        let (n_g, n_r, n_s) = (5, 9, 7);
        let alpha: Vec<Complex64> = (0..n_g * n_r * n_s)
            .map(|j| {
                let g = j / (n_r * n_s);
                let phase = 3.1 * (j as f64 * 0.37).sin() * g as f64;
                let magnitude = if j % 11 == 0 && g == 2 { 12f64.exp() } else { 1.0 + 0.5 * (j as f64).cos() };
                Complex64::from_polar(magnitude, phase)
            })
            .collect();
        let mut fine: Vec<f64> = (0..30).map(|k| 0.13 * k as f64).collect();
        fine.extend([3.91, 3.95, 3.999]);
        let interval: Vec<usize> = fine.iter().map(|&f| (f.floor() as usize).min(n_g - 2)).collect();
        let fraction: Vec<f64> = fine.iter().zip(&interval).map(|(&f, &i)| f - i as f64).collect();
        let forces: Vec<Complex64> = (0..fine.len() * n_s).map(|j| c((j as f64 * 0.3).cos(), (j as f64 * 0.7).sin())).collect();
        (alpha, Shape { n_grid: n_g, n_receivers: n_r, n_sleepers: n_s }, interval, fraction, forces)
    }

    /// The vectorised kernel against the log-polar interpolation of every
    /// term by the library functions, on the awkward receptances.
    #[test]
    fn fast_elementary_functions_keep_the_interpolation() {
        let (alpha, shape, interval, fraction, forces) = awkward_case();
        let Shape { n_receivers: n_r, n_sleepers: n_s, .. } = shape;
        let v = interpolated_rank1(&alpha, shape, &interval, &fraction, &forces).unwrap();
        let n_f = interval.len();
        for r in 0..n_r {
            for k in 0..n_f {
                let (i, t) = (interval[k], fraction[k]);
                let want: Complex64 = (0..n_s)
                    .map(|s| {
                        let a0 = alpha[(i * n_r + r) * n_s + s];
                        let a1 = alpha[((i + 1) * n_r + r) * n_s + s];
                        a0 * (log_ratio(a1, a0) * t).exp() * forces[k * n_s + s]
                    })
                    .sum();
                let scale: f64 = (0..n_s).map(|s| (alpha[(i * n_r + r) * n_s + s] * forces[k * n_s + s]).norm()).sum::<f64>();
                assert!((v[r * n_f + k] - want).norm() < 1e-13 * scale.max(want.norm()), "r {r} k {k}");
            }
        }
        let (a1, a0) = (c(-0.3, -2.0), c(0.5, 0.1));
        assert!((log_ratio(a1, a0) - (a1 / a0).ln()).norm() < 1e-15);
    }

    /// The AVX2 build of the loops gives the baseline build's bits.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_build_is_bit_identical_to_the_baseline() {
        if !has_avx2() {
            return;
        }
        let (alpha, shape, interval, fraction, forces) = awkward_case();
        let (f_re, f_im): (Vec<f64>, Vec<f64>) = forces.iter().map(|c| (c.re, c.im)).unzip();
        let sums = Sums { alpha: &alpha, shape, runs: interval_runs(&interval), fraction: &fraction, f_re: &f_re, f_im: &f_im };
        let n_f = interval.len();
        let mut base = vec![Complex64::new(0.0, 0.0); RECEIVER_BLOCK * n_f];
        let mut wide = base.clone();
        sums.block(0, &mut base);
        // SAFETY: has_avx2() holds.
        unsafe { sums.block_avx2(0, &mut wide) };
        assert!(base.iter().zip(&wide).all(|(a, b)| a.re.to_bits() == b.re.to_bits() && a.im.to_bits() == b.im.to_bits()));
    }

    #[test]
    fn lagrange_rows_reproduce_a_cubic() {
        let nodes: Vec<f64> = (0..6).map(|j| 1.0 + 0.5 * j as f64 + 0.01 * (j * j) as f64).collect();
        let cubic = |x: f64| c(x * x * x - 2.0 * x, 0.5 * x * x);
        let table: Vec<Complex64> = nodes.iter().map(|&x| cubic(x)).chain(nodes.iter().map(|&x| cubic(x) * 2.0)).collect();
        let x = 2.1;
        let j = 1;
        let w: Vec<f64> = (0..4)
            .map(|q| (0..4).filter(|&p| p != q).map(|p| (x - nodes[j + p]) / (nodes[j + q] - nodes[j + p])).product())
            .collect();
        let out = lagrange_rows(&table, nodes.len(), &[j], &w).unwrap();
        assert!((out[0] - cubic(x)).norm() < 1e-12 && (out[1] - cubic(x) * 2.0).norm() < 1e-12);
        assert!(lagrange_rows(&table, nodes.len(), &[3], &w).is_err());
    }

    #[test]
    fn bad_fraction_is_an_input_error() {
        let shape = Shape { n_grid: 2, n_receivers: 1, n_sleepers: 1 };
        let alpha = vec![c(1.0, 0.0); 2];
        let err = interpolated_rank1(&alpha, shape, &[1], &[0.5], &[c(1.0, 0.0)]).unwrap_err();
        assert!(err.to_string().contains("fraction"), "{err}");
    }
}
