//! Tests of the FE-BE coupling in Rust: a ring of FE soil around a cavity
//! against the BE-only cavity (the interface carries the field unchanged),
//! and the reciprocity of the coupled solve.

use super::{Coupled, Load, Output, Timing};
use crate::bem::green::Material;
use crate::bem::solver::{Bc, DomainSpec, Model as BeModel, Problem};
use crate::fe25d::element::{Shape, SolidMaterial};
use crate::fe25d::model::{FeModel, Section, SolidElement};
use num_complex::Complex64 as C64;
use std::f64::consts::PI;

/// A stiff clay: cp 400, cs 200 m/s, 1900 kg/m^3, loss factor 0.05.
const SOIL: Material = Material { cp: 400.0, cs: 200.0, rho: 1900.0, loss_factor: 0.05 };

/// The FE material with the BE soil's moduli (the hysteretic loss factor of
/// both is a complex factor 1 + i eta on the moduli).
fn soil_as_solid(m: &Material) -> SolidMaterial {
    let mu = m.rho * m.cs * m.cs;
    let lam = m.rho * (m.cp * m.cp - 2.0 * m.cs * m.cs);
    SolidMaterial { young: mu * (3.0 * lam + 2.0 * mu) / (lam + mu), poisson: lam / (2.0 * (lam + mu)), density: m.rho, loss_factor: m.loss_factor }
}

/// The point at radius r, node angle index i of `2 n` around (from the lowest
/// point, y = -r sin theta, z = r cos theta, z downward).
fn ring_point(r: f64, i: usize, n: usize) -> [f64; 2] {
    let th = PI * i as f64 / n as f64;
    [-r * th.sin(), r * th.cos()]
}

/// The closed BE circle of radius r (2 n nodes, n quadratic elements) with the
/// soil outside: the normal (out of the soil) points towards the centre.
fn circle_problem(r: f64, n: usize, loads: Vec<(usize, usize)>, outputs: Vec<(usize, f64)>) -> Problem {
    let nodes: Vec<[f64; 2]> = (0..2 * n).map(|i| ring_point(r, i, n)).collect();
    let elements: Vec<[usize; 3]> = (0..n).map(|e| [2 * e, 2 * e + 1, (2 * e + 2) % (2 * n)]).collect();
    // counter-clockwise in (y, z) as theta grows: the unflipped normal
    // (tau_z, -tau_y) is radial outward, so the soil outside flips it
    let dom = DomainSpec { material: SOIL, elements: (0..n).map(|e| (e, true)).collect() };
    Problem { nodes, elements, domains: vec![dom], bc: vec![[Bc::FREE; 3]; 2 * n], truncated_ends: vec![], loads, outputs }
}

/// An FE annulus of soil a < r < b (one ring of 8-node quadrilaterals, n
/// around) and the BE circle at b.  Returns the section, the BE problem, the
/// interface pairs and the FE node of (ring 0 = a, angle index i).
struct Ring {
    section: Section,
    be: Problem,
    interface: Vec<(usize, usize)>,
    inner: Vec<usize>,
    outer: Vec<usize>,
}

/// Elements around the lined cavity of the coupled tests.
const CAVITY_N: usize = 24;
/// Its lining (FE, 1.8-2.0 m; BE soil outside).
const CAVITY_LINING: SolidMaterial = SolidMaterial { young: 3.0e10, poisson: 0.2, density: 2400.0, loss_factor: 0.02 };

/// The lined cavity of the coupled tests: [`fe_ring`] 1.8-2.0 m, `CAVITY_N` around, of `CAVITY_LINING`.
fn lined_cavity() -> Ring {
    let mut ring = fe_ring(1.8, 2.0, CAVITY_N);
    ring.section.materials = vec![CAVITY_LINING];
    ring
}

fn fe_ring(a: f64, b: f64, n: usize) -> Ring {
    let radii = [a, 0.5 * (a + b), b];
    let mut nodes = Vec::new();
    let mut idx = std::collections::HashMap::new();
    for (j, &r) in radii.iter().enumerate() {
        for i in 0..2 * n {
            if j == 1 && i % 2 == 1 {
                continue;
            }
            idx.insert((j, i), nodes.len());
            nodes.push(ring_point(r, i, n));
        }
    }
    let mut elements = Vec::new();
    for i in (0..2 * n).step_by(2) {
        let i2 = (i + 2) % (2 * n);
        let c = [idx[&(0, i)], idx[&(0, i2)], idx[&(2, i2)], idx[&(2, i)]];
        let m = [idx[&(0, i + 1)], idx[&(1, i2)], idx[&(2, i + 1)], idx[&(1, i)]];
        let (p0, p1, p2) = (nodes[c[0]], nodes[c[1]], nodes[c[2]]);
        let cross: f64 = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0]);
        let el = if cross > 0.0 { vec![c[0], c[1], c[2], c[3], m[0], m[1], m[2], m[3]] } else { vec![c[0], c[3], c[2], c[1], m[3], m[2], m[1], m[0]] };
        elements.push(SolidElement { shape: Shape::Quad8, nodes: el, material: 0 });
    }
    let section = Section { nodes, materials: vec![soil_as_solid(&SOIL)], elements, ..Default::default() };
    let be = circle_problem(b, n, vec![], vec![]);
    let interface = (0..2 * n).map(|i| (idx[&(2, i)], i)).collect();
    let inner = (0..2 * n).map(|i| idx[&(0, i)]).collect();
    let outer = (0..2 * n).map(|i| idx[&(2, i)]).collect();
    Ring { section, be, interface, inner, outer }
}

/// The displacement component c of output o under load l in a flat
/// [output][component][load] vector of `nl` loads.
fn at(u: &[C64], nl: usize, o: usize, c: usize, l: usize) -> C64 {
    u[(o * 3 + c) * nl + l]
}

#[test]
fn febe_soil_ring_reproduces_the_be_cavity() {
    // A cylindrical cavity of radius 1 m in a full space, loaded on its wall
    // at the lowest point by a unit vertical force, at 40 Hz (shear wavelength
    // 5 m) and k = 0.6 rad/m.  BE only: the circle of radius 1 m.  FE-BE: the
    // soil between 1 and 1.5 m as finite elements, the BE circle at 1.5 m.
    // The BE model applies the point force as the traction N_0 / w over the
    // two elements at the node; the FE model gets the consistent nodal
    // forces of that traction (F_b = sum_e T_0b / w), so that both solve the
    // same problem and differ only by the discretisation of the ring.
    let (a, b, n) = (1.0, 1.5, 24);
    let omega = 2.0 * PI * 40.0;
    let kx = 0.6;
    let probes = [0usize, n / 2, n, 3 * n / 2]; // angle indices: 0, 90, 180, 270 degrees
    let outputs: Vec<(usize, f64)> = probes.iter().map(|&i| (i / 2, -1.0)).collect();
    let cavity = BeModel::new(circle_problem(a, n, vec![(0, 2)], outputs)).unwrap();
    let u_be = cavity.solve_pair(omega, kx, None, &mut Default::default()).unwrap();
    // the consistent nodal forces of the traction N_0 / w (elements n - 1 and 0)
    let (t_last, t_first) = (cavity.element_traction_matrix(n - 1), cavity.element_traction_matrix(0));
    let w = t_last[2].iter().sum::<f64>() + t_first[0].iter().sum::<f64>();
    let forces: Vec<(usize, f64)> = vec![
        (2 * n - 2, t_last[2][0] / w),
        (2 * n - 1, t_last[2][1] / w),
        (0, (t_last[2][2] + t_first[0][0]) / w),
        (1, t_first[0][1] / w),
        (2, t_first[0][2] / w),
    ];
    assert!((forces.iter().map(|f| f.1).sum::<f64>() - 1.0).abs() < 1e-12);
    let ring = fe_ring(a, b, n);
    let fe = FeModel::new(&ring.section).unwrap();
    let loads: Vec<Load> = forces.iter().map(|&(i, _)| Load::Fe { node: ring.inner[i], component: 2 }).collect();
    let outs: Vec<Output> = probes.iter().map(|&i| Output::Fe { node: ring.inner[i] }).collect();
    let model = Coupled::new(&fe, ring.be.clone(), &ring.interface, &loads, &outs).unwrap();
    let mut timing = Timing::default();
    let u_fb = model.solve_pair(omega, kx, None, &mut timing).unwrap();
    let nl = loads.len();
    // the error relative to the largest displacement component at the probe;
    // at the loaded point itself the near field of the load, within one
    // element, is resolved differently by the FE ring (one element through
    // 0.5 m) and the BE circle: 11.5 % there, 0.4-5.6 % elsewhere
    let mut worst = [0.0f64; 2]; // [away from the load, at the load]
    for (o, &i) in probes.iter().enumerate() {
        let scale = (0..3).map(|cc| at(&u_be, 1, o, cc, 0).norm()).fold(0.0, f64::max);
        for c in 0..3 {
            let fb: C64 = forces.iter().enumerate().map(|(l, &(_, f))| at(&u_fb, nl, o, c, l) * f).sum();
            let be = at(&u_be, 1, o, c, 0);
            let err = (fb - be).norm() / scale;
            println!("angle {:5.1} deg, component {c}: BE {be:.4e}, FE-BE {fb:.4e}, error {:.2} % of the probe's largest", 180.0 * i as f64 / n as f64, 100.0 * err);
            let w = &mut worst[usize::from(i == 0)];
            *w = w.max(err);
        }
    }
    assert!(worst[0] < 0.08 && worst[1] < 0.15, "FE soil ring vs BE cavity: worst error {:.2} % away from the load, {:.2} % at it", 100.0 * worst[0], 100.0 * worst[1]);
}

#[test]
fn febe_coupled_solve_is_reciprocal() {
    // Reciprocity of the 2.5D elastodynamic response, exp(-i k x) fields:
    // u_j(B) for a unit force in i at A and wavenumber k equals u_i(A) for a
    // unit force in j at B and wavenumber -k.  A lined cavity (FE lining
    // 1.8-2.0 m, BE soil outside); A: the lowest point of the inner wall (z
    // force), B: a point of the outer, FE-BE interface surface at 60 degrees
    // (x force): no mirror or rotation of the mesh maps A onto B, so the
    // equality is not a symmetry of the mesh, and the x-z pair checks the
    // sign of the k-odd coupling.  The collocation BE system is not
    // symmetric: the equality holds to the discretisation error.
    let n = CAVITY_N;
    let ring = lined_cavity();
    let fe = FeModel::new(&ring.section).unwrap();
    let (na, nb) = (ring.inner[0], ring.outer[2 * n / 3]);
    let loads = [Load::Fe { node: na, component: 2 }, Load::Fe { node: nb, component: 0 }];
    let outs = [Output::Fe { node: na }, Output::Fe { node: nb }];
    let model = Coupled::new(&fe, ring.be.clone(), &ring.interface, &loads, &outs).unwrap();
    let mut worst: f64 = 0.0;
    for &(f, kx) in &[(10.0, 0.4), (60.0, 1.1)] {
        let omega = 2.0 * PI * f;
        let up = model.solve_pair(omega, kx, None, &mut Timing::default()).unwrap();
        let um = model.solve_pair(omega, -kx, None, &mut Timing::default()).unwrap();
        // u_x(B) under the z force at A (k) vs u_z(A) under the x force at B (-k)
        let ab = at(&up, 2, 1, 0, 0);
        let ba = at(&um, 2, 0, 2, 1);
        // the same pair at +k differs in sign (u_x is odd in k): a wrong sign
        // of the k-odd terms would show as ab = -ba
        let direct = at(&up, 2, 0, 2, 0).norm().max(at(&up, 2, 1, 0, 1).norm());
        let err = (ab - ba).norm() / ab.norm();
        println!("f {f} Hz, k {kx}: u_x(B; z at A, k) {ab:.4e}, u_z(A; x at B, -k) {ba:.4e}: {:.3} % (|u| / direct {:.2})", 100.0 * err, ab.norm() / direct);
        assert!(ab.norm() > 1e-3 * direct, "the transfer term must not vanish (it would make the test empty)");
        worst = worst.max(err);
    }
    assert!(worst < 0.01, "reciprocity error {:.3} %", 100.0 * worst);
}

/// The largest difference of two flat solutions relative to the largest value of `reference`.
fn rel_max_diff(u: &[C64], reference: &[C64]) -> f64 {
    let scale = reference.iter().map(|v| v.norm()).fold(0.0, f64::max);
    u.iter().zip(reference).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max) / scale
}

#[test]
fn febe_mirror_symmetric_solve_equals_the_full_solve() {
    // A lined cavity (FE lining 1.8-2.0 m, BE soil outside), symmetric about
    // y = 0.  Loads: z and y at the lowest point of the inner wall (on the
    // axis: symmetric and antisymmetric only) and x, z at a point of the
    // inner wall at 60 degrees (off the axis: both parities).  The halves
    // solved by parity must give the full solve's displacements to rounding.
    let n = CAVITY_N;
    let ring = lined_cavity();
    let fe = FeModel::new(&ring.section).unwrap();
    let (bottom, side) = (ring.inner[0], ring.inner[2 * n / 3]);
    let loads = [Load::Fe { node: bottom, component: 2 }, Load::Fe { node: bottom, component: 1 }, Load::Fe { node: side, component: 0 }, Load::Fe { node: side, component: 2 }];
    let outs: Vec<Output> = [0, n / 3, n / 2, n, 3 * n / 2].iter().map(|&i| Output::Fe { node: ring.inner[i] }).chain([Output::Fe { node: ring.outer[n / 4] }, Output::Be { element: n / 2 + 1, xi: 0.3 }]).collect();
    let mut model = Coupled::new(&fe, ring.be.clone(), &ring.interface, &loads, &outs).unwrap();
    assert!(model.mirror_symmetric());
    let sizes = model.solved_sizes();
    let full = model.system_size();
    println!("full system {full}, parities {sizes:?}");
    assert_eq!(sizes.len(), 2);
    assert!(sizes.iter().all(|&m| 2 * m <= full + 12), "the reduced systems {sizes:?} must be about half of {full}");
    for &(f, kx) in &[(10.0, 0.4), (60.0, 1.1), (60.0, -2.5)] {
        let omega = 2.0 * PI * f;
        model.set_mirror_symmetry(true);
        let u_sym = model.solve_pair(omega, kx, None, &mut Timing::default()).unwrap();
        model.set_mirror_symmetry(false);
        let u_full = model.solve_pair(omega, kx, None, &mut Timing::default()).unwrap();
        let err = rel_max_diff(&u_sym, &u_full);
        println!("f {f} Hz, k {kx}: max difference {err:.2e} of the largest displacement");
        assert!(err < 1e-9, "mirror-reduced vs full solve: {err:.2e}");
        // the parities: the z load on the axis gives u_y = 0 at the axis
        // nodes, the y load gives u_x = u_z = 0 there (a check that each
        // load went to its parity; the full solve gives them to rounding)
        let nl = loads.len();
        let big = (0..3).map(|c| at(&u_full, nl, 0, c, 0).norm()).fold(0.0, f64::max);
        assert!(at(&u_sym, nl, 0, 1, 0).norm() < 1e-12 * big && at(&u_sym, nl, 0, 2, 1).norm() < 1e-12 * big);
        assert!(at(&u_sym, nl, 0, 2, 0).norm() > 1e-3 * big && at(&u_sym, nl, 0, 1, 1).norm() > 1e-3 * big);
    }
    // only the symmetric parity when every load is a z load on the axis
    let z_only = Coupled::new(&fe, ring.be.clone(), &ring.interface, &loads[..1], &outs).unwrap();
    assert_eq!(z_only.solved_sizes().len(), 1);
}

#[test]
fn febe_mirror_symmetry_is_detected_not_assumed() {
    // The same lined cavity made asymmetric in three ways, each must fall
    // back to the full solve: an FE node moved off its mirror position, the
    // lining's material changed on one side only, a spring at one side.
    let (n, lining) = (CAVITY_N, CAVITY_LINING);
    let base = lined_cavity();
    let loads = [Load::Fe { node: base.inner[0], component: 2 }];
    let symmetric = FeModel::new(&base.section).unwrap();
    assert!(Coupled::new(&symmetric, base.be.clone(), &base.interface, &loads, &[]).unwrap().mirror_symmetric());
    // a mid-thickness node at 90 degrees moved by 1 mm
    let mut moved = base.section.clone();
    let mid = (0..moved.nodes.len()).find(|&i| !base.inner.contains(&i) && !base.outer.contains(&i) && moved.nodes[i][0] < -1.0).unwrap();
    moved.nodes[mid][1] += 1e-3;
    // the lining 10 % stiffer in the first element (at y < 0)
    let mut stiffer = base.section.clone();
    stiffer.materials.push(SolidMaterial { young: 3.3e10, ..lining });
    stiffer.elements[0].material = 1;
    // a grounded spring at one node off the axis
    let mut sprung = base.section.clone();
    sprung.springs.push(crate::fe25d::model::Spring { node_a: base.inner[n / 2], node_b: None, stiffness: [0.0, 0.0, 1e8], loss_factor: 0.0 });
    for (what, section) in [("moved node", &moved), ("one-sided material", &stiffer), ("one-sided spring", &sprung)] {
        let fe = FeModel::new(section).unwrap();
        let mut model = Coupled::new(&fe, base.be.clone(), &base.interface, &loads, &[Output::Fe { node: base.inner[0] }]).unwrap();
        assert!(!model.mirror_symmetric(), "{what}: not symmetric");
        assert_eq!(model.solved_sizes(), vec![model.system_size()], "{what}: the full system");
        // and it solves (the full system) as with the symmetry switched off
        let u = model.solve_pair(2.0 * PI * 30.0, 0.5, None, &mut Timing::default()).unwrap();
        model.set_mirror_symmetry(false);
        let u_off = model.solve_pair(2.0 * PI * 30.0, 0.5, None, &mut Timing::default()).unwrap();
        assert_eq!(u, u_off, "{what}");
    }
    // a BE mesh that is not symmetric (one BE node of the circle moved
    // along it) with the FE interface node moved with it
    let mut be = base.be.clone();
    let mut sec = base.section.clone();
    let i = 5; // an interface node off the axis (mid node of element 2)
    let (fe_node, _) = base.interface[i];
    be.nodes[i][1] += 1e-3;
    sec.nodes[fe_node][1] += 1e-3;
    let fe = FeModel::new(&sec).unwrap();
    assert!(!Coupled::new(&fe, be, &base.interface, &loads, &[]).unwrap().mirror_symmetric(), "asymmetric BE mesh");
}
