//! Tests and timings of the per-(omega, k_x) assembly (the element and edge
//! integrals and the fill).

use super::*;
use std::f64::consts::PI;

/// The half-space of `benches/bench_bem25d.py`: 80 elements of 0.6 m over
/// 48 m of free surface, soft soil, truncated ends, a z load at y = 0.
fn halfspace_161() -> Problem {
    // outputs at the first nodes of elements 40, 50 and 60
    super::tests::wide_line(24.0, 0.6, &[0.0, 6.1, 12.1])
}

/// The Rayleigh wavenumber of the soft soil (c_R = 0.9325 c_s for nu = 1/3).
fn k_rayleigh(omega: f64) -> C64 {
    omega / (0.9325 * 120.0 * C64::new(1.0, 0.1).sqrt())
}

/// The (omega, k_x) pairs of the bench subset: every 8th of 97 log-spaced
/// frequencies 1-250 Hz, every 8th of the 256 wavenumbers in [0, 10) rad/m.
fn bench_subset() -> Vec<(f64, f64)> {
    let mut pairs = Vec::new();
    for i in (0..97).step_by(8) {
        let f = 250f64.powf(i as f64 / 96.0);
        for j in (0..256).step_by(8) {
            pairs.push((2.0 * PI * f, 10.0 * j as f64 / 256.0));
        }
    }
    pairs
}

/// CPU time of the calling thread, s (the machine is shared: wall time
/// would count the other processes).
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}

/// The model with the reference integration: every element and edge
/// integral computed (none dropped as negligible) and the edge tails on
/// panels of half a period, as before the fast assembly.
fn reference(problem: Problem) -> Model {
    let mut m = Model::new(problem).unwrap();
    m.rules.drop_negligible = false;
    m.rules.tail_panel_periods = 0.5;
    m
}

/// Relative Frobenius difference ||X - Y|| / ||Y||.
fn rel_frobenius(x: &Mat<C64>, y: &Mat<C64>) -> f64 {
    let (mut d, mut n) = (0.0, 0.0);
    for c in 0..y.ncols() {
        for r in 0..y.nrows() {
            d += (x[(r, c)] - y[(r, c)]).norm_sqr();
            n += y[(r, c)].norm_sqr();
        }
    }
    (d / n).sqrt()
}

/// A two-layer ground (surface and an interface at 3 m, 0.6 m elements over
/// 48 m, the interface nodes shared): the layered case of the bench.
fn two_layer() -> Problem {
    let soils = [Material { cp: 240.0, cs: 120.0, rho: 1800.0, loss_factor: 0.1 }, Material { cp: 400.0, cs: 200.0, rho: 1900.0, loss_factor: 0.05 }];
    let (ne, h) = (80usize, 0.6);
    let nline = 2 * ne + 1;
    let mut nodes = Vec::new();
    let mut elements = Vec::new();
    for l in 0..2 {
        nodes.extend((0..nline).map(|i| [-24.0 + 0.5 * h * i as f64, 3.0 * l as f64]));
        elements.extend((0..ne).map(|e| [l * nline + 2 * e, l * nline + 2 * e + 1, l * nline + 2 * e + 2]));
    }
    let top: Vec<(usize, bool)> = (0..ne).map(|e| (e, false)).chain((0..ne).map(|e| (ne + e, true))).collect();
    let bottom: Vec<(usize, bool)> = (0..ne).map(|e| (ne + e, false)).collect();
    let ends = vec![(0, 0), (0, nline - 1), (0, nline), (0, 2 * nline - 1), (1, nline), (1, 2 * nline - 1)];
    let nn = nodes.len();
    Problem {
        nodes,
        elements,
        domains: vec![DomainSpec { material: soils[0], elements: top }, DomainSpec { material: soils[1], elements: bottom }],
        bc: vec![[Bc::FREE; 3]; nn],
        truncated_ends: ends,
        loads: vec![(ne, 2)],
        outputs: vec![(40, -1.0), (50, -1.0)],
    }
}

#[test]
fn bem_fast_assembly_matches_the_reference_integration() {
    // The assembled systems (A and B of every parity) with the negligible
    // integrals dropped and the coarser edge tails, against the reference
    // integration, on pairs from propagating (k_x below k_s) to strongly
    // evanescent, for the half-space and the two-layer ground.
    for (name, problem) in [("half-space", halfspace_161()), ("two-layer", two_layer())] {
        let fast = Model::new(problem.clone()).unwrap();
        let slow = reference(problem);
        let mut worst: f64 = 0.0;
        for &(f, kx) in &[(1.0, 0.0), (1.0, 9.0), (5.0, 2.5), (20.0, 0.5), (20.0, 6.0), (80.0, 3.0), (200.0, 9.8), (250.0, 0.0)] {
            let omega = 2.0 * PI * f;
            let ke = Some(k_rayleigh(omega));
            let (i_fast, i_slow) = (fast.integrals(omega, kx, ke, true), slow.integrals(omega, kx, ke, true));
            for par in &fast.parities {
                let (a1, b1) = fast.fill(&i_fast, &par.layout);
                let (a0, b0) = slow.fill(&i_slow, &par.layout);
                let (ea, eb) = (rel_frobenius(&a1, &a0), rel_frobenius(&b1, &b0));
                println!("{name} f {f:5.1} Hz k {kx:4.1} rad/m: relative Frobenius difference A {ea:.1e}, B {eb:.1e}");
                worst = worst.max(ea).max(eb);
            }
        }
        assert!(worst < 5e-9, "{name}: fast vs reference assembly differ by {worst:.2e}");
    }
}

#[test]
#[ignore]
fn bem_assembly_timing_profile() {
    // cargo test --release bem_assembly_timing -- --ignored --nocapture
    // CPU times of one thread per (f, k) pair over the bench subset, the
    // fast and the reference integration.
    let pairs = bench_subset();
    for (name, model) in [("fast", Model::new(halfspace_161()).unwrap()), ("reference", reference(halfspace_161()))] {
        let (mut t_int, mut t_fill, mut t_lu) = (0.0, 0.0, 0.0);
        for &(omega, kx) in &pairs {
            let ke = Some(k_rayleigh(omega));
            let t0 = thread_cpu_seconds();
            let ints = model.integrals(omega, kx, ke, true);
            let t1 = thread_cpu_seconds();
            let (a, mut b) = model.fill(&ints, &model.parities[0].layout);
            let t2 = thread_cpu_seconds();
            lu_solve(a, b.as_mut()).unwrap();
            let t3 = thread_cpu_seconds();
            t_int += t1 - t0;
            t_fill += t2 - t1;
            t_lu += t3 - t2;
        }
        let np = pairs.len() as f64;
        println!(
            "{name}: CPU per pair over {} pairs (ms): integrals {:.3}, fill {:.3}, LU {:.3} (n = {})",
            pairs.len(),
            1e3 * t_int / np,
            1e3 * t_fill / np,
            1e3 * t_lu / np,
            model.parities[0].layout.n
        );
    }
}
