//! Tests of the BE assembly and solve against independent references.

use super::green::Material;
use super::solver::{Bc, DomainSpec, Model, Problem, Timing};
use num_complex::Complex64 as C64;
use std::f64::consts::PI;

fn soft() -> Material {
    Material { cp: 240.0, cs: 120.0, rho: 1800.0, loss_factor: 0.1 }
}

/// Flat surface z = 0 from -half to +half, element length h, unit z (or other) load at y = 0.
fn flat(half: f64, h: f64, loads: Vec<(usize, usize)>, out_y: &[f64]) -> Problem {
    let ne = (2.0 * half / h).round() as usize;
    let nn = 2 * ne + 1;
    let nodes: Vec<[f64; 2]> = (0..nn).map(|i| [-half + 0.5 * h * i as f64, 0.0]).collect();
    let elements: Vec<[usize; 3]> = (0..ne).map(|e| [2 * e, 2 * e + 1, 2 * e + 2]).collect();
    let outputs = out_y
        .iter()
        .map(|&y| {
            let s = (y + half) / h;
            let e = (s.floor() as usize).min(ne - 1);
            (e, 2.0 * (s - e as f64) - 1.0)
        })
        .collect();
    let loads = loads.into_iter().map(|(_, c)| (ne, c)).collect();
    Problem {
        nodes,
        elements: elements.clone(),
        domains: vec![DomainSpec { material: soft(), elements: (0..ne).map(|e| (e, false)).collect() }],
        bc: vec![[Bc::FREE; 3]; nn],
        truncated_ends: vec![(0, 0), (0, nn - 1)],
        loads,
        outputs,
    }
}

fn rayleigh_k(mat: &Material, omega: f64) -> C64 {
    // nu = 1/3: c_R = 0.9325 cs (the cubic of layered.rayleigh_speed)
    let g: f64 = (mat.cs / mat.cp).powi(2);
    let poly = |x: f64| ((x - 8.0) * x + 24.0 - 16.0 * g) * x - 16.0 * (1.0 - g);
    let (mut a, mut b) = (0.0, 1.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if poly(a) * poly(m) <= 0.0 { b = m } else { a = m }
    }
    let cr = (0.5 * (a + b)).sqrt() * mat.cs;
    omega / (cr * C64::new(1.0, mat.loss_factor).sqrt())
}

#[test]
fn bem_halfspace_matches_layered_25d() {
    // reference: LayeredHalfspace.receptance_25d (soft ground, f = 20 Hz), y = 3, 6 m
    let refs = [
        (0.0, 0, [C64::new(-5.47272739e-10, 5.39785174e-09), C64::new(-8.36859749e-10, -3.74752489e-09)]),
        (0.4, 0, [C64::new(-1.86041022e-09, 5.48716944e-09), C64::new(8.20252629e-10, -3.62889371e-09)]),
        (1.0, 0, [C64::new(-7.96087343e-09, -2.16197320e-09), C64::new(-1.00976286e-09, 5.66211319e-09)]),
        (0.4, 1, [C64::new(1.76608859e-09, -9.24236821e-10), C64::new(-1.86339910e-09, -7.02836154e-10)]), // xz
        (0.4, 2, [C64::new(3.89780296e-09, -1.14350068e-09), C64::new(-3.74343938e-09, -6.42452268e-10)]), // yz
    ];
    let omega = 2.0 * PI * 20.0;
    let pb = flat(30.0, 0.5, vec![(0, 2)], &[3.0, 6.0]);
    let model = Model::new(pb).unwrap();
    assert!(model.symmetric());
    let ke = rayleigh_k(&soft(), omega);
    for &(kx, comp, r) in &refs {
        let mut t = Timing::default();
        let u = model.solve_pair(omega, kx, Some(ke), &mut t).unwrap();
        // [out][comp][load]; comp index: zz -> 2, xz -> 0, yz -> 1
        let c = [2, 0, 1][comp];
        for o in 0..2 {
            let v = u[o * 3 + c];
            let err_db = 20.0 * (v.norm() / r[o].norm()).log10();
            let rel = (v - r[o]).norm() / r[o].norm();
            println!("kx={kx} comp={comp} y={} BE {v:.4e} ref {:.4e}  rel {rel:.3e} ({err_db:.2} dB) size {}", [3, 6][o], r[o], t.system_size);
            assert!(rel < 0.05, "kx={kx} comp={comp} out {o}: {v} vs {}", r[o]);
        }
    }
}

#[test]
fn bem_rigid_body_closed_circle() {
    // static limit, k_x = 0: a rigid translation of an interior domain gives t = 0,
    // so the rows of [c + H] must sum to zero for each translation direction.
    let ne = 24;
    let rad = 2.0;
    let nn = 2 * ne;
    // anticlockwise in (y, z) with normal (tau_z, -tau_y): outward for clockwise
    // traversal in a (y right, z down) picture -- check both orientations.
    for flip in [false, true] {
        let nodes: Vec<[f64; 2]> = (0..nn).map(|i| {
            let th = 2.0 * PI * i as f64 / nn as f64;
            [rad * th.cos(), rad * th.sin()]
        }).collect();
        // normal of element 0 at start: tau = (0, 1) -> n = (1, 0): outward. So no flip = interior domain.
        let model = Model::new(closed_boundary(nodes, flip)).unwrap();
        let h = model.debug_h_row_sums(2.0 * PI * 0.01, 0.0);
        let mut worst: f64 = 0.0;
        for v in &h {
            worst = worst.max(v.norm());
        }
        println!("flip={flip}: max |row sum of c + H| = {worst:.3e}");
        for r in 0..6 {
            println!("  row {r}: {:.4} {:.4} {:.4}", h[r * 3], h[r * 3 + 1], h[r * 3 + 2]);
        }
        if !flip {
            assert!(worst < 2e-3, "interior rigid-body row sums {worst}");
        } else {
            // exterior domain: c + CPV int T* = 0 no longer; rows sum to 1 (c_ext + H = I - ...)
            let mut w2: f64 = 0.0;
            for (i, v) in h.iter().enumerate() {
                let expect = if (i / 3) % 3 == i % 3 { 1.0 } else { 0.0 };
                w2 = w2.max((v - expect).norm());
            }
            assert!(w2 < 2e-3, "exterior row sums deviate by {w2}");
        }
    }
}

#[test]
fn bem_bad_input() {
    let mut pb = flat(5.0, 0.5, vec![(0, 2)], &[1.0]);
    pb.truncated_ends.clear();
    let e = Model::new(pb).err().unwrap();
    assert!(e.to_string().contains("closed"), "{e}");
    let mut pb = flat(5.0, 0.5, vec![(0, 2)], &[1.0]);
    pb.nodes[3] = pb.nodes[2];
    pb.nodes[4] = pb.nodes[2];
    let e = Model::new(pb).err().unwrap();
    assert!(e.to_string().contains("zero-length"), "{e}");
    let pb = flat(5.0, 0.5, vec![(0, 2)], &[1.0]);
    let m = Model::new(pb).unwrap();
    let e = m.solve_grid(&[0.0], &[vec![0.1]], &[None]).err().unwrap();
    assert!(e.to_string().contains("> 0 Hz"), "{e}");
}

#[test]
fn bem_kernel_near_singularity_is_static() {
    // r T* -> the antisymmetric plane-strain Kelvin term t0 (gamma_a n_b - gamma_b n_a)
    // down to r = 1e-6 at 0.01 Hz (no cancellation in the s - p differences).
    use super::green::Kernel;
    let mat = Material { loss_factor: 0.0, ..soft() };
    let ker = Kernel::new(&mat, 2.0 * PI * 0.01, 0.0);
    for &t in &[1e-2, 1e-4, 1e-6] {
        for sgn in [1.0, -1.0] {
            let (_, tr) = ker.eval(sgn * t, 0.0, 0.0, -1.0);
            // gamma = (sgn, 0), n = (0, -1): t0 (g_y n_z - g_z n_y) = -sgn t0 for [y][z]
            let e1 = (tr[1][2] * t + sgn * ker.t0).norm();
            let e2 = (tr[2][1] * t - sgn * ker.t0).norm();
            assert!(e1 < 1e-6 && e2 < 1e-6 && (tr[1][1] * t).norm() < 1e-6, "t={t}: {:?}", tr);
        }
    }
}

/// A square of side 2 m centred at the origin, `per_side` quadratic elements
/// per side, nodes anticlockwise in (y, z) (so the unflipped normal is
/// outward of the square): a boundary with four 90-degree corners.
fn square(per_side: usize, flip: bool) -> Problem {
    let corners = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
    let mut nodes = Vec::new();
    for s in 0..4 {
        let (a, b): ([f64; 2], [f64; 2]) = (corners[s], corners[(s + 1) % 4]);
        for i in 0..2 * per_side {
            let t = i as f64 / (2 * per_side) as f64;
            nodes.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    closed_boundary(nodes, flip)
}

/// A closed boundary through `nodes` (an even number, in order; element e is
/// nodes 2e, 2e + 1, 2e + 2, the last closing on node 0), one undamped
/// domain of the soft soil (elements flipped with `flip`), no loads.
fn closed_boundary(nodes: Vec<[f64; 2]>, flip: bool) -> Problem {
    let nn = nodes.len();
    let ne = nn / 2;
    let elements: Vec<[usize; 3]> = (0..ne).map(|e| [2 * e, 2 * e + 1, (2 * e + 2) % nn]).collect();
    Problem {
        nodes,
        elements,
        domains: vec![DomainSpec { material: Material { loss_factor: 0.0, ..soft() }, elements: (0..ne).map(|e| (e, flip)).collect() }],
        bc: vec![[Bc::FREE; 3]; nn],
        truncated_ends: vec![],
        loads: vec![],
        outputs: vec![],
    }
}

#[test]
fn bem_corner_free_term_closed_form() {
    use super::solver::corner_free_term;
    let nu: f64 = 1.0 / 3.0;
    let g = 1.0 / (4.0 * PI * (1.0 - nu));
    // the quadrant y > 0, z > 0: boundary along +y (outward normal -z) and +z
    let (smooth, c90) = corner_free_term([1.0, 0.0], [0.0, 1.0], [0.0, -1.0], nu);
    assert!(!smooth);
    let expect90 = [[0.25, 0.0, 0.0], [0.0, 0.25, g], [0.0, g, 0.25]];
    // its complement (270 degrees): the same directions, the normal reversed
    let (_, c270) = corner_free_term([1.0, 0.0], [0.0, 1.0], [0.0, 1.0], nu);
    let expect270 = [[0.75, 0.0, 0.0], [0.0, 0.75, -g], [0.0, -g, 0.75]];
    // the same corner with the two elements listed the other way round
    let (_, c90b) = corner_free_term([0.0, 1.0], [1.0, 0.0], [-1.0, 0.0], nu);
    for a in 0..3 {
        for b in 0..3 {
            assert!((c90[a][b] - expect90[a][b]).abs() < 1e-14, "{c90:?}");
            assert!((c90b[a][b] - expect90[a][b]).abs() < 1e-14, "{c90b:?}");
            assert!((c270[a][b] - expect270[a][b]).abs() < 1e-14, "{c270:?}");
            assert!((c90[a][b] + c270[a][b] - if a == b { 1.0 } else { 0.0 }).abs() < 1e-14);
        }
    }
    // a wedge of 60 degrees (from +y to 60 degrees below it) and its complement
    let th = PI / 3.0;
    let (_, c60) = corner_free_term([1.0, 0.0], [th.cos(), th.sin()], [0.0, -1.0], nu);
    let (_, c300) = corner_free_term([1.0, 0.0], [th.cos(), th.sin()], [0.0, 1.0], nu);
    let g8 = 1.0 / (8.0 * PI * (1.0 - nu));
    assert!((c60[0][0] - 1.0 / 6.0).abs() < 1e-14);
    assert!((c60[1][1] - (1.0 / 6.0 + g8 * (2.0 * th).sin())).abs() < 1e-14);
    assert!((c60[1][2] + g8 * ((2.0 * th).cos() - 1.0)).abs() < 1e-14);
    for a in 0..3 {
        for b in 0..3 {
            assert!((c60[a][b] + c300[a][b] - if a == b { 1.0 } else { 0.0 }).abs() < 1e-14);
        }
    }
    // smooth within the tolerance: exactly I/2
    let (smooth, c) = corner_free_term([1.0, 0.0], [-1.0, 1e-4], [0.0, -1.0], nu);
    assert!(smooth && c[1][1] == 0.5 && c[1][2] == 0.0);
}

#[test]
fn bem_rigid_body_square_with_corners() {
    // static limit, k_x = 0: the rows of [c + H] sum to 0 for the interior of
    // the square (a rigid translation has t = 0) and to I outside it -- at
    // the corners too, with their free term (c = I/2 there would miss by 1/4).
    for flip in [false, true] {
        let model = Model::new(square(4, flip)).unwrap();
        let h = model.debug_h_row_sums(2.0 * PI * 0.01, 0.0);
        let mut worst: f64 = 0.0;
        let mut worst_corner: f64 = 0.0;
        for (i, v) in h.iter().enumerate() {
            let (row, c) = (i / 3, i % 3);
            let expect = if flip && row % 3 == c { 1.0 } else { 0.0 };
            let node = row / 3;
            let err = (v - expect).norm();
            worst = worst.max(err);
            if node % 8 == 0 {
                worst_corner = worst_corner.max(err);
            }
        }
        println!("flip={flip}: max |row sum - expected| = {worst:.3e} (corners {worst_corner:.3e})");
        assert!(worst < 2e-3, "flip={flip}: rigid-body row sums off by {worst}");
    }
}
