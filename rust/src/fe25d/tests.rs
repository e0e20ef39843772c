//! Tests of the 2.5D finite elements: element matrices (symmetry, rigid-body
//! modes, uniform strain, mass), the sign of the K1 term, waveguide
//! dispersion of a slender bar against beam theory, triangles vs quads,
//! beams / springs against closed forms, input errors.

use super::element::{check_geometry, shape_functions, solid_matrices, Shape, SolidMaterial};
use super::model::{Beam, FeModel, NodeMass, Section, SolidElement, Spring};
use num_complex::Complex64 as C64;

const STEEL: SolidMaterial = SolidMaterial { young: 2.1e11, poisson: 0.3, density: 7850.0, loss_factor: 0.0 };

fn quad8_coords() -> Vec<[f64; 2]> {
    // a distorted, curved-edged quadrilateral (corners counter-clockwise in (y, z))
    let c = [[0.0, 0.0], [1.2, 0.1], [1.0, 0.9], [-0.1, 1.1]];
    let mid = |a: [f64; 2], b: [f64; 2], d: f64| [0.5 * (a[0] + b[0]) + d, 0.5 * (a[1] + b[1]) - d];
    vec![c[0], c[1], c[2], c[3], mid(c[0], c[1], 0.03), mid(c[1], c[2], 0.02), mid(c[2], c[3], -0.02), mid(c[3], c[0], 0.0)]
}
fn tri6_coords() -> Vec<[f64; 2]> {
    let c = [[0.0, 0.0], [1.0, 0.2], [0.3, 0.8]];
    let mid = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    vec![c[0], c[1], c[2], mid(c[0], c[1]), mid(c[1], c[2]), mid(c[2], c[0])]
}

fn matvec(m: &[f64], n: usize, q: &[f64]) -> Vec<f64> {
    (0..n).map(|i| (0..n).map(|j| m[i * n + j] * q[j]).sum()).collect()
}

#[test]
fn shape_functions_are_a_partition_of_unity_and_interpolate_the_nodes() {
    for shape in [Shape::Quad8, Shape::Tri6] {
        let (n, d) = shape_functions(shape, 0.23, 0.31);
        assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        assert!(d.iter().map(|g| g[0]).sum::<f64>().abs() < 1e-14);
        assert!(d.iter().map(|g| g[1]).sum::<f64>().abs() < 1e-14);
    }
    let nodes = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
    for (i, p) in nodes.iter().enumerate() {
        let (n, _) = shape_functions(Shape::Quad8, p[0], p[1]);
        for (j, v) in n.iter().enumerate() {
            assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14, "quad N{j} at node {i}");
        }
    }
    let tnodes = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5]];
    for (i, p) in tnodes.iter().enumerate() {
        let (n, _) = shape_functions(Shape::Tri6, p[0], p[1]);
        for (j, v) in n.iter().enumerate() {
            assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14, "tri N{j} at node {i}");
        }
    }
}

#[test]
fn element_matrices_are_symmetric_k1_antisymmetric_and_mass_sums_to_rho_area() {
    for (shape, coords, area) in [
        (Shape::Quad8, quad8_coords(), None),
        (Shape::Tri6, tri6_coords(), Some(0.5 * (1.0 * 0.8 - 0.2 * 0.3))),
    ] {
        check_geometry(shape, &coords, "e").expect("valid element");
        let em = solid_matrices(shape, &coords, &STEEL);
        let n = em.n;
        let scale = em.k0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..n {
            for j in 0..n {
                assert!((em.k0[i * n + j] - em.k0[j * n + i]).abs() < 1e-12 * scale);
                assert!((em.k2[i * n + j] - em.k2[j * n + i]).abs() < 1e-12 * scale);
                assert!((em.k1[i * n + j] + em.k1[j * n + i]).abs() < 1e-12 * scale);
                assert!((em.m[i * n + j] - em.m[j * n + i]).abs() < 1e-12 * STEEL.density);
            }
        }
        // total mass per unit length of one component: rho * area
        let total: f64 = (0..n).filter(|i| i % 3 == 2).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| em.m[i * n + j]).sum();
        let area = area.unwrap_or_else(|| {
            // the quadrilateral's area by the quadrature itself is what is tested against the shoelace
            // of the polygon through all 8 nodes plus the parabolic edge corrections:
            // straight-edge polygon + 2/3 of each edge's bulge triangle
            let c = &coords;
            let poly = [0usize, 1, 2, 3];
            let mut a = 0.0;
            for i in 0..4 {
                let (p, q) = (c[poly[i]], c[poly[(i + 1) % 4]]);
                a += 0.5 * (p[0] * q[1] - q[0] * p[1]);
            }
            for (e, (i, j)) in [(4usize, (0usize, 1usize)), (5, (1, 2)), (6, (2, 3)), (7, (3, 0))] {
                let (p, q, m) = (c[i], c[j], c[e]);
                // signed area of the triangle (p, m, q), positive when m bulges outward
                let t = 0.5 * ((m[0] - p[0]) * (q[1] - p[1]) - (q[0] - p[0]) * (m[1] - p[1]));
                a += 4.0 / 3.0 * t;
            }
            a
        });
        assert!((total / (STEEL.density * area) - 1.0).abs() < 1e-12, "{shape:?}: {total} vs {}", STEEL.density * area);
        // x, y, z blocks carry the same mass
        let comp = |c: usize| -> f64 { (0..n).filter(|i| i % 3 == c).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| em.m[i * n + j]).sum() };
        assert!((comp(0) - comp(2)).abs() < 1e-12 * total && (comp(1) - comp(2)).abs() < 1e-12 * total);
    }
}

#[test]
fn rigid_body_modes_give_zero_k0_forces() {
    for (shape, coords) in [(Shape::Quad8, quad8_coords()), (Shape::Tri6, tri6_coords())] {
        let em = solid_matrices(shape, &coords, &STEEL);
        let n = em.n;
        let scale = em.k0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // translations x, y, z and the in-section rotation about x: (v, w) = (-z, y)
        let modes: Vec<Vec<f64>> = vec![
            coords.iter().flat_map(|_| [1.0, 0.0, 0.0]).collect(),
            coords.iter().flat_map(|_| [0.0, 1.0, 0.0]).collect(),
            coords.iter().flat_map(|_| [0.0, 0.0, 1.0]).collect(),
            coords.iter().flat_map(|p| [0.0, -p[1], p[0]]).collect(),
        ];
        for (mi, q) in modes.iter().enumerate() {
            let f = matvec(&em.k0, n, q);
            let fmax = f.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(fmax < 1e-11 * scale, "{shape:?} mode {mi}: max force {fmax} vs scale {scale}");
        }
        // K0 has exactly these 4 zero-energy modes: the strain energy of a
        // non-rigid field (pure shear in y-z) is positive
        let shear: Vec<f64> = coords.iter().flat_map(|p| [0.0, p[1], p[0]]).collect();
        let e: f64 = shear.iter().zip(matvec(&em.k0, n, &shear)).map(|(a, b)| a * b).sum();
        assert!(e > 0.0);
    }
}

/// A structured mesh of a rectangle [0, b] x [0, h] (y, z) with nx x nz cells:
/// returns the 9-node grid of each cell as quads (8 nodes) or two triangles.
fn rectangle(b: f64, h: f64, nx: usize, nz: usize, tri: bool, mat: SolidMaterial) -> Section {
    let (ny_nodes, nz_nodes) = (2 * nx + 1, 2 * nz + 1);
    let id = |i: usize, j: usize| j * ny_nodes + i;
    let mut nodes = Vec::new();
    for j in 0..nz_nodes {
        for i in 0..ny_nodes {
            nodes.push([b * i as f64 / (2 * nx) as f64, h * j as f64 / (2 * nz) as f64]);
        }
    }
    let mut elements = Vec::new();
    for cj in 0..nz {
        for ci in 0..nx {
            let (i0, j0) = (2 * ci, 2 * cj);
            let g = |a: usize, c: usize| id(i0 + a, j0 + c);
            if tri {
                elements.push(SolidElement { shape: Shape::Tri6, nodes: vec![g(0, 0), g(2, 0), g(2, 2), g(1, 0), g(2, 1), g(1, 1)], material: 0 });
                elements.push(SolidElement { shape: Shape::Tri6, nodes: vec![g(0, 0), g(2, 2), g(0, 2), g(1, 1), g(1, 2), g(0, 1)], material: 0 });
            } else {
                elements.push(SolidElement {
                    shape: Shape::Quad8,
                    nodes: vec![g(0, 0), g(2, 0), g(2, 2), g(0, 2), g(1, 0), g(2, 1), g(1, 2), g(0, 1)],
                    material: 0,
                });
            }
        }
    }
    // the quads do not use the cell centres: drop unused nodes by renumbering
    let mut used = vec![false; nodes.len()];
    for e in &elements {
        for &n in &e.nodes {
            used[n] = true;
        }
    }
    let mut map = vec![usize::MAX; nodes.len()];
    let mut kept = Vec::new();
    for (i, p) in nodes.iter().enumerate() {
        if used[i] {
            map[i] = kept.len();
            kept.push(*p);
        }
    }
    for e in &mut elements {
        for n in &mut e.nodes {
            *n = map[*n];
        }
    }
    Section { nodes: kept, materials: vec![mat], elements, ..Default::default() }
}

fn nearest_node(s: &Section, p: [f64; 2]) -> usize {
    (0..s.nodes.len())
        .min_by(|&a, &b| {
            let d = |n: usize| (s.nodes[n][0] - p[0]).powi(2) + (s.nodes[n][1] - p[1]).powi(2);
            d(a).total_cmp(&d(b))
        })
        .expect("nodes")
}

#[test]
fn uniform_strain_state_is_reproduced_exactly() {
    // a 2 x 2 patch with its interior node moved: a linear displacement field
    // must give zero force at the interior nodes and the exact strain energy
    for tri in [false, true] {
        let mut s = rectangle(2.0, 1.5, 2, 2, tri, STEEL);
        let centre = nearest_node(&s, [1.0, 0.75]);
        s.nodes[centre] = [1.13, 0.69];
        // keep mid-side nodes at the middle of the edges through the moved node
        let remid = |s: &mut Section| {
            for e in s.elements.clone() {
                let pairs: Vec<(usize, usize, usize)> = match e.shape {
                    Shape::Quad8 => vec![(4, 0, 1), (5, 1, 2), (6, 2, 3), (7, 3, 0)],
                    Shape::Tri6 => vec![(3, 0, 1), (4, 1, 2), (5, 2, 0)],
                };
                for (m, a, b) in pairs {
                    let (pa, pb) = (s.nodes[e.nodes[a]], s.nodes[e.nodes[b]]);
                    s.nodes[e.nodes[m]] = [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])];
                }
            }
        };
        remid(&mut s);
        let model = FeModel::new(&s).expect("model");
        let k = model.dense_dynamic_stiffness(0.0, 0.0);
        // u = 1e-3 (0.3 y + 0.2 z), v = 1e-3 (1.0 y - 0.4 z), w = 1e-3 (0.5 y + 0.7 z)
        let q: Vec<C64> = s.nodes.iter().flat_map(|p| {
            let (y, z) = (p[0], p[1]);
            [1e-3 * (0.3 * y + 0.2 * z), 1e-3 * (1.0 * y - 0.4 * z), 1e-3 * (0.5 * y + 0.7 * z)].map(C64::from)
        }).collect();
        let n = q.len();
        let f: Vec<C64> = (0..n).map(|i| (0..n).map(|j| k[(i, j)] * q[j]).sum()).collect();
        let fscale = f.iter().fold(0.0f64, |a, v| a.max(v.norm()));
        for (node, p) in s.nodes.iter().enumerate() {
            let interior = p[0] > 1e-9 && p[0] < 2.0 - 1e-9 && p[1] > 1e-9 && p[1] < 1.5 - 1e-9;
            if interior {
                for c in 0..3 {
                    assert!(f[3 * node + c].norm() < 1e-9 * fscale, "tri={tri} node {node} comp {c}: {}", f[3 * node + c]);
                }
            }
        }
        // strain energy 1/2 q^T K q = 1/2 eps^T D eps * area
        let (l, m) = STEEL.lame();
        let (eyy, ezz, gyz, gxz, gxy): (f64, f64, f64, f64, f64) = (1.0e-3, 0.7e-3, (-0.4 + 0.5) * 1e-3, 0.2e-3, 0.3e-3);
        let energy = 0.5 * (l * (eyy + ezz).powi(2) + 2.0 * m * (eyy * eyy + ezz * ezz) + m * (gyz * gyz + gxz * gxz + gxy * gxy)) * 3.0;
        let fe: f64 = 0.5 * q.iter().zip(&f).map(|(a, b)| (a.conj() * b).re).sum::<f64>();
        assert!((fe / energy - 1.0).abs() < 1e-10, "tri={tri}: {fe} vs {energy}");
    }
}

#[test]
fn dynamic_stiffness_at_minus_k_is_the_transpose_and_hermitian_without_damping() {
    let s = rectangle(0.1, 0.05, 2, 1, false, STEEL);
    let model = FeModel::new(&s).expect("model");
    let (w, k) = (2.0 * std::f64::consts::PI * 300.0, 3.7);
    let a = model.dense_dynamic_stiffness(w, k);
    let b = model.dense_dynamic_stiffness(w, -k);
    let n = a.nrows();
    let scale = (0..n).map(|i| a[(i, i)].norm()).fold(0.0, f64::max);
    let mut asym = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            assert!((a[(i, j)] - b[(j, i)]).norm() < 1e-12 * scale);
            assert!((a[(i, j)] - a[(j, i)].conj()).norm() < 1e-12 * scale);
            asym = asym.max((a[(i, j)] - a[(j, i)]).norm());
        }
    }
    // the K1 term is really there (the matrix is not symmetric for k != 0)
    assert!(asym > 1e-3 * scale);
}

/// Slender rectangular bar b (y) x h (z): (section, node at the centre, node at the top centre).
fn bar(tri: bool) -> (Section, usize, usize, f64, f64) {
    let (b, h) = (0.1, 0.05);
    let s = rectangle(b, h, 4, 2, tri, STEEL);
    let c = nearest_node(&s, [b / 2.0, h / 2.0]);
    let top = nearest_node(&s, [b / 2.0, 0.0]);
    (s, c, top, b, h)
}

#[test]
fn k1_sign_bending_wave_rotates_the_section_as_exp_minus_ikx_requires() {
    // w = W exp(-i k x) and plane sections: u_x = -(z - z0) dw/dx = i k (z - z0) W;
    // at the top fibre (z - z0 = -h/2): U_x / U_z = -i k h / 2.  The opposite sign
    // of K1 gives +i k h / 2.
    let (s, c, top, _b, h) = bar(false);
    let model = FeModel::new(&s).expect("model");
    let k = 2.0;
    let r = model.solve_pair(0.0, k, &[(c, 2)], &[(c, 2), (top, 0)]).expect("solve");
    let ratio = r[1] / r[0];
    let expected = C64::new(0.0, -k * h / 2.0);
    assert!((ratio - expected).norm() < 0.01 * expected.norm(), "{ratio} vs {expected}");
}

#[test]
fn slender_bar_waveguide_matches_bar_and_euler_bernoulli_theory() {
    for tri in [false, true] {
        let (s, _, _, b, h) = bar(tri);
        let model = FeModel::new(&s).expect("model");
        let k = 0.5;
        let w2 = model.omega_squared_for_wavenumber(k).expect("eig");
        let e_rho = STEEL.young / STEEL.density;
        let wz = (e_rho * h * h / 12.0).sqrt() * k * k;
        let wy = (e_rho * b * b / 12.0).sqrt() * k * k;
        let wl = e_rho.sqrt() * k;
        let w: Vec<f64> = w2.iter().map(|v| v.re.max(0.0).sqrt()).collect();
        assert!((w[0] / wz - 1.0).abs() < 0.01, "tri={tri}: vertical flexure {} vs {wz}", w[0]);
        assert!((w[1] / wy - 1.0).abs() < 0.01, "tri={tri}: lateral flexure {} vs {wy}", w[1]);
        let best = w.iter().map(|v| (v / wl - 1.0).abs()).fold(f64::INFINITY, f64::min);
        assert!(best < 0.01, "tri={tri}: no longitudinal wave near {wl} (best rel. error {best})");
        // and the wavenumbers for that frequency contain the flexural +-k_b and +-i k_b
        let ks = model.wavenumbers_for_frequency(wz).expect("k eig");
        for target in [C64::new(k, 0.0), C64::new(-k, 0.0), C64::new(0.0, k), C64::new(0.0, -k)] {
            let d = ks.iter().map(|v| (v - target).norm()).fold(f64::INFINITY, f64::min);
            assert!(d < 0.01 * k, "tri={tri}: wavenumber {target} missing (closest at {d})");
        }
    }
}

#[test]
fn triangles_and_quads_agree_on_the_same_rectangle() {
    // within 1 % on a coarse 4 x 2 mesh of a 0.1 x 0.05 m bar, k = 20 rad/m (six lowest waves, 2 kHz response)
    let (sq, cq, tq, _, _) = bar(false);
    let (st, ct, tt, _, _) = bar(true);
    let mq = FeModel::new(&sq).expect("quads");
    let mt = FeModel::new(&st).expect("triangles");
    let k = 20.0;
    let (eq, et) = (mq.omega_squared_for_wavenumber(k).expect("q"), mt.omega_squared_for_wavenumber(k).expect("t"));
    for i in 0..6 {
        assert!((eq[i].re.sqrt() / et[i].re.sqrt() - 1.0).abs() < 0.01, "mode {i}: {} vs {}", eq[i].re.sqrt(), et[i].re.sqrt());
    }
    let w = 2.0 * std::f64::consts::PI * 2000.0;
    let rq = mq.solve_pair(w, k, &[(cq, 2)], &[(tq, 2)]).expect("q")[0];
    let rt = mt.solve_pair(w, k, &[(ct, 2)], &[(tt, 2)]).expect("t")[0];
    assert!((rq / rt - 1.0).norm() < 0.01, "{rq} vs {rt}");
}

#[test]
fn beam_spring_and_mass_at_a_node_follow_their_closed_forms() {
    let beam = Beam { node: 0, bending_stiffness_z: 6.4e6, bending_stiffness_y: 1.0e6, axial_stiffness: 1.5e9, mass_per_length: 60.0, loss_factor: 0.02 };
    let s = Section {
        nodes: vec![[0.0, 0.0], [0.0, 0.2]],
        beams: vec![beam],
        springs: vec![
            Spring { node_a: 0, node_b: Some(1), stiffness: [1e7, 2e7, 3e8], loss_factor: 0.1 },
            Spring { node_a: 1, node_b: None, stiffness: [1e7, 1e7, 1e7], loss_factor: 0.0 },
        ],
        masses: vec![NodeMass { node: 1, mass_per_length: 200.0 }],
        ..Default::default()
    };
    let model = FeModel::new(&s).expect("model");
    let (w, k) = (2.0 * std::f64::consts::PI * 40.0, 1.3);
    let r = model.solve_pair(w, k, &[(0, 2)], &[(0, 2), (1, 2)]).expect("solve");
    // 2 x 2 system in z
    let kb = C64::new(1.0, 0.02) * 6.4e6 * k.powi(4) - 60.0 * w * w;
    let kp = C64::new(1.0, 0.1) * 3e8;
    let k2 = C64::from(1e7 - 200.0 * w * w);
    let det = (kb + kp) * (kp + k2) - kp * kp;
    let (u0, u1) = ((kp + k2) / det, kp / det);
    assert!((r[0] / u0 - 1.0).norm() < 1e-10 && (r[1] / u1 - 1.0).norm() < 1e-10, "{r:?} vs {u0} {u1}");
}

#[test]
fn bad_input_names_the_element_or_node() {
    let base = rectangle(0.1, 0.05, 2, 1, false, STEEL);
    let msg = |s: &Section| FeModel::new(s).err().map(|e| e.to_string()).unwrap_or_default();
    // inverted: reverse the corner order
    let mut s = base.clone();
    let e = &mut s.elements[1];
    e.nodes = vec![e.nodes[0], e.nodes[3], e.nodes[2], e.nodes[1], e.nodes[7], e.nodes[6], e.nodes[5], e.nodes[4]];
    let m = msg(&s);
    assert!(m.contains("elements[1]") && m.contains("inverted"), "{m}");
    // degenerate: collapse corner 2 onto corner 1
    let mut s = base.clone();
    let (a, b) = (s.elements[0].nodes[1], s.elements[0].nodes[2]);
    s.nodes[b] = s.nodes[a];
    let m = msg(&s);
    assert!(m.contains("elements[0]") && (m.contains("degenerate") || m.contains("distorted")), "{m}");
    // a node listed twice
    let mut s = base.clone();
    s.elements[1].nodes[2] = s.elements[1].nodes[0];
    let m = msg(&s);
    assert!(m.contains("elements[1]") && m.contains("twice"), "{m}");
    // out-of-range node
    let mut s = base.clone();
    s.elements[0].nodes[5] = 999;
    let m = msg(&s);
    assert!(m.contains("elements[0]") && m.contains("999"), "{m}");
    // negative material values
    let mut s = base.clone();
    s.materials[0].young = -1.0;
    let m = msg(&s);
    assert!(m.contains("materials[0].young"), "{m}");
    let mut s = base.clone();
    s.materials[0].density = -1.0;
    assert!(msg(&s).contains("materials[0].density"));
    // an unconnected node
    let mut s = base.clone();
    s.nodes.push([5.0, 5.0]);
    let m = msg(&s);
    assert!(m.contains(&format!("nodes[{}]", s.nodes.len() - 1)) && m.contains("not connected"), "{m}");
    // a load on a node that does not exist
    let model = FeModel::new(&base).expect("model");
    let m = model.solve_pair(1.0, 1.0, &[(500, 2)], &[(0, 2)]).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(m.contains("loads[0]") && m.contains("500"), "{m}");
    // a free body at k = 0, omega = 0 is singular: an error, not NaN
    assert!(model.solve_pair(0.0, 0.0, &[(0, 2)], &[(0, 2)]).is_err());
}

#[test]
fn grid_solve_in_parallel_equals_pair_solves() {
    let (s, c, top, _, _) = bar(false);
    let model = FeModel::new(&s).expect("model");
    let omegas = [100.0, 2000.0];
    let ks = vec![vec![0.5, 1.0, 3.0], vec![-2.0, 7.0]];
    let grid = model.solve_grid(&omegas, &ks, &[(c, 2), (c, 1)], &[(top, 0), (top, 2), (c, 2)]).expect("grid");
    for (i, kk) in ks.iter().enumerate() {
        for (j, &k) in kk.iter().enumerate() {
            let r = model.solve_pair(omegas[i], k, &[(c, 2), (c, 1)], &[(top, 0), (top, 2), (c, 2)]).expect("pair");
            for (a, b) in r.iter().zip(&grid[i][j * 6..(j + 1) * 6]) {
                assert_eq!(a, b);
            }
        }
    }
}
