//! The set-up of a [`Model`], in the order [`Model::new`] runs it: the
//! problem checked, the sub-domain boundaries traced (their open ends become
//! edge elements), the unknowns and equations numbered, the unit point loads
//! weighted, and the plan of the per-(omega, k_x) assembly resolved (the
//! distinct element integrals and where they land in the system).

use super::{geom, quant, shape, DomainFill, Edge, EdgeGroup, NodeTargets, Problem, TKind, TTarget, UKind, ZERO};
use super::super::quad::gauss_legendre;
use crate::error::{RailvibError, Result};
use std::collections::HashMap;

/// Per sub-domain: node -> the (element, local index 0..3 in the element,
/// flipped normal) of the domain's elements that contain it.
pub(super) type Incidence = Vec<HashMap<usize, Vec<(usize, usize, bool)>>>;

/// The distance between two points, m.
fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// The three node coordinates of element `e`.
fn element_coords(p: &Problem, e: usize) -> [[f64; 2]; 3] {
    p.elements[e].map(|n| p.nodes[n])
}

/// Checks the nodes, the boundary-condition count and the elements; returns
/// the geometric tolerance (1e-9 of the shortest element), m.
pub(super) fn check_mesh(problem: &Problem) -> Result<f64> {
    let nn = problem.nodes.len();
    let ne = problem.elements.len();
    if nn == 0 || ne == 0 {
        return Err(RailvibError::invalid("mesh", format!("{nn} nodes, {ne} elements"), "needs at least one element"));
    }
    for (i, p) in problem.nodes.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(RailvibError::invalid(&format!("nodes[{i}]"), format!("{p:?}"), "must be finite"));
        }
    }
    if problem.bc.len() != nn {
        return Err(RailvibError::invalid("boundary_conditions", problem.bc.len(), &format!("need one per node ({nn})")));
    }
    let mut lmin = f64::INFINITY;
    for (e, el) in problem.elements.iter().enumerate() {
        for &n in el {
            if n >= nn {
                return Err(RailvibError::invalid(&format!("elements[{e}]"), format!("{el:?}"), &format!("node indices must be < {nn}")));
            }
        }
        if el[0] == el[1] || el[1] == el[2] || el[0] == el[2] {
            return Err(RailvibError::invalid(&format!("elements[{e}]"), format!("{el:?}"), "the three nodes must differ"));
        }
        let x = element_coords(problem, e);
        let len = dist(x[0], x[2]);
        let h1 = dist(x[0], x[1]);
        let h2 = dist(x[1], x[2]);
        if !(len > 0.0) || !(h1 > 0.0) || !(h2 > 0.0) {
            return Err(RailvibError::invalid(&format!("elements[{e}]"), format!("{el:?}"), "zero-length element (coincident nodes)"));
        }
        if (h1 - h2).abs() > 0.1 * len {
            return Err(RailvibError::invalid(&format!("elements[{e}]"), format!("{el:?}"), "the mid node must lie near the middle of the element"));
        }
        lmin = lmin.min(len);
    }
    Ok(1e-9 * lmin)
}

/// Checks the sub-domains' materials and element lists; returns per node
/// its sub-domains, per sub-domain its nodes (ascending), and the incidence.
pub(super) fn sub_domains(problem: &Problem) -> Result<(Vec<Vec<usize>>, Vec<Vec<usize>>, Incidence)> {
    if problem.domains.is_empty() {
        return Err(RailvibError::invalid("domains", 0, "need at least one sub-domain"));
    }
    let ne = problem.elements.len();
    let mut node_domains: Vec<Vec<usize>> = vec![Vec::new(); problem.nodes.len()];
    let mut domain_nodes = Vec::new();
    let mut incidence = Vec::new();
    for (d, dom) in problem.domains.iter().enumerate() {
        let m = dom.material;
        if !(m.cp.is_finite() && m.cs > 0.0 && m.rho > 0.0 && m.cp > 2.0 / 3f64.sqrt() * m.cs && m.loss_factor >= 0.0) {
            return Err(RailvibError::invalid(&format!("domains[{d}].material"), format!("{m:?}"), "cs > 0, cp > 2/sqrt(3) cs, rho > 0, loss_factor >= 0"));
        }
        let mut a: HashMap<usize, Vec<(usize, usize, bool)>> = HashMap::new();
        for &(e, flip) in &dom.elements {
            if e >= ne {
                return Err(RailvibError::invalid(&format!("domains[{d}].elements"), e, &format!("must be < {ne}")));
            }
            for (k, &n) in problem.elements[e].iter().enumerate() {
                a.entry(n).or_default().push((e, k, flip));
            }
        }
        let mut nodes: Vec<usize> = a.keys().copied().collect();
        nodes.sort();
        for &n in &nodes {
            node_domains[n].push(d);
        }
        domain_nodes.push(nodes);
        incidence.push(a);
    }
    Ok((node_domains, domain_nodes, incidence))
}

/// An open end of a sub-domain's boundary: an end node (not a mid node) of
/// exactly one of its elements.
fn is_open_end(list: &[(usize, usize, bool)]) -> bool {
    list.len() == 1 && list[0].1 != 1
}

/// Checks that each truncated end is an open end of its sub-domain's boundary.
pub(super) fn check_truncated_ends(problem: &Problem, incidence: &Incidence) -> Result<()> {
    let nn = problem.nodes.len();
    for (t, &(d, n)) in problem.truncated_ends.iter().enumerate() {
        let entry = format!("truncated_ends[{t}]");
        let value = format!("(domain {d}, node {n})");
        if d >= problem.domains.len() {
            return Err(RailvibError::invalid(&entry, value, &format!("domain must be in [0, {}]", problem.domains.len() - 1)));
        }
        if n >= nn {
            return Err(RailvibError::invalid(&entry, value, &format!("node must be in [0, {}]", nn - 1)));
        }
        if !incidence[d].get(&n).is_some_and(|list| is_open_end(list)) {
            let mut ends: Vec<usize> = (incidence[d].iter()).filter(|(_, list)| is_open_end(list)).map(|(&node, _)| node).collect();
            ends.sort_unstable();
            return Err(RailvibError::invalid(
                &entry,
                value,
                &format!("node {n} is not an open end of the boundary of sub-domain {d} (its open ends are nodes {ends:?})"),
            ));
        }
    }
    Ok(())
}

/// Checks that every node belongs to one sub-domain or is the interface of two.
pub(super) fn check_node_sharing(problem: &Problem, node_domains: &[Vec<usize>]) -> Result<()> {
    for (n, ds) in node_domains.iter().enumerate() {
        if ds.is_empty() {
            return Err(RailvibError::invalid(&format!("nodes[{n}]"), format!("{:?}", problem.nodes[n]), "belongs to no sub-domain"));
        }
        if ds.len() > 2 {
            return Err(RailvibError::invalid(&format!("nodes[{n}]"), format!("{:?}", problem.nodes[n]), "shared by more than two sub-domains (not supported)"));
        }
    }
    Ok(())
}

/// Checks that each sub-domain's boundary is consistently oriented and
/// closed but for its truncated ends; returns the edge elements of those ends (their line
/// groups still empty, see [`edge_groups`]).
pub(super) fn truncation_edges(problem: &Problem, incidence: &Incidence) -> Result<Vec<Edge>> {
    let mut edges = Vec::new();
    for (d, a) in incidence.iter().enumerate() {
        for (&n, list) in a.iter() {
            match list.len() {
                1 => {
                    let (e, k, flip) = list[0];
                    if k == 1 {
                        continue;
                    }
                    if !problem.truncated_ends.contains(&(d, n)) {
                        return Err(RailvibError::invalid(
                            &format!("domains[{d}] boundary"),
                            format!("open end at node {n} {:?}", problem.nodes[n]),
                            "the boundary must be closed, or the end declared a truncation (truncated_ends)",
                        ));
                    }
                    let x = element_coords(problem, e);
                    let xi = if k == 0 { -1.0 } else { 1.0 };
                    let (_, _, tau, nrm) = geom(&x, xi);
                    let s = if flip { -1.0 } else { 1.0 };
                    let dir = if k == 0 { [-tau[0], -tau[1]] } else { tau };
                    let len = dist(x[0], x[2]);
                    edges.push(Edge { domain: d, node: n, dir, normal: [s * nrm[0], s * nrm[1]], typical_length: len, groups: Vec::new(), local: 0, mirror: None });
                }
                2 => {
                    // one element ends at the node and the other starts there,
                    // both with the same normal flip: the boundary is traversed
                    // one way with the domain on one side (a corner is allowed:
                    // its free term is that of its interior angle, see
                    // [`free_terms`])
                    let (_, k0, f0) = list[0];
                    let (_, k1, f1) = list[1];
                    let consistent = ((k0 == 2 && k1 == 0) || (k0 == 0 && k1 == 2)) && f0 == f1;
                    if !consistent {
                        return Err(RailvibError::invalid(
                            &format!("domains[{d}] boundary"),
                            format!("node {n} {:?}", problem.nodes[n]),
                            "must have a consistent orientation at shared nodes (one element ends where the next starts, both with the same normal flip)",
                        ));
                    }
                }
                _ => {
                    return Err(RailvibError::invalid(&format!("domains[{d}] boundary"), format!("node {n}"), "a node may join at most two elements of a sub-domain"));
                }
            }
        }
    }
    Ok(edges)
}

/// The unknowns: at an interface node u and t (t^(2) = -t^(1)); elsewhere
/// per component u where the traction is given through `ca u + cb t = load`
/// (cb != 0), else t.  Returns (their number, the displacement kind per
/// node, the traction kind per sub-domain and node).
pub(super) fn number_unknowns(problem: &Problem, node_domains: &[Vec<usize>]) -> Result<(usize, Vec<[UKind; 3]>, Vec<HashMap<usize, [TKind; 3]>>)> {
    let nn = problem.nodes.len();
    let mut n_dof = 0usize;
    let mut ukind = vec![[UKind::Zero; 3]; nn];
    let mut tkind: Vec<HashMap<usize, [TKind; 3]>> = vec![HashMap::new(); problem.domains.len()];
    for n in 0..nn {
        let ds = &node_domains[n];
        if ds.len() == 2 {
            let mut tk = [TKind::Dof(0); 3];
            for c in 0..3 {
                ukind[n][c] = UKind::Dof(n_dof);
                n_dof += 1;
            }
            for c in 0..3 {
                tk[c] = TKind::Shared(n_dof, 1.0);
                n_dof += 1;
            }
            tkind[ds[0]].insert(n, tk);
            let tk2 = tk.map(|t| if let TKind::Shared(i, _) = t { TKind::Shared(i, -1.0) } else { t });
            tkind[ds[1]].insert(n, tk2);
        } else {
            let mut tk = [TKind::Dof(0); 3];
            for c in 0..3 {
                let bc = problem.bc[n][c];
                if !(bc.ca.re.is_finite() && bc.ca.im.is_finite() && bc.cb.re.is_finite() && bc.cb.im.is_finite()) {
                    return Err(RailvibError::invalid(&format!("bc[{n}][{c}]"), format!("{bc:?}"), "must be finite"));
                }
                if bc.cb != ZERO {
                    ukind[n][c] = UKind::Dof(n_dof);
                    n_dof += 1;
                    tk[c] = TKind::Bc(bc.ca, bc.cb);
                } else if bc.ca != ZERO {
                    tk[c] = TKind::Dof(n_dof);
                    n_dof += 1;
                } else {
                    return Err(RailvibError::invalid(&format!("bc[{n}][{c}]"), "ca = cb = 0", "ca and cb must not both be zero"));
                }
            }
            tkind[ds[0]].insert(n, tk);
        }
    }
    Ok((n_dof, ukind, tkind))
}

/// The equations: three collocation rows per node and sub-domain, per
/// sub-domain node -> first row; their number must equal `n_dof`.
pub(super) fn number_equations(domain_nodes: &[Vec<usize>], n_dof: usize) -> Result<Vec<HashMap<usize, usize>>> {
    let mut row_of = Vec::new();
    let mut n_rows = 0;
    for nodes in domain_nodes {
        let mut m = HashMap::new();
        for &n in nodes {
            m.insert(n, n_rows);
            n_rows += 3;
        }
        row_of.push(m);
    }
    if n_rows != n_dof {
        return Err(RailvibError::invalid("mesh", format!("{n_rows} equations, {n_dof} unknowns"), "inconsistent sub-domain / boundary-condition layout"));
    }
    Ok(row_of)
}

/// Checks the unit point loads; returns per load `w / cb`, with
/// `w = sum int N_node J dxi` over the loaded node's elements (the traction
/// `1 / w` times the node's shape function has the resultant 1 N).
pub(super) fn load_weights(problem: &Problem, node_domains: &[Vec<usize>], incidence: &Incidence) -> Result<Vec<f64>> {
    let nn = problem.nodes.len();
    let mut load_weight = Vec::new();
    for (l, &(n, c)) in problem.loads.iter().enumerate() {
        if n >= nn || c > 2 {
            return Err(RailvibError::invalid(&format!("loads[{l}]"), format!("({n}, {c})"), "node must exist and component be 0, 1 or 2"));
        }
        if node_domains[n].len() != 1 {
            return Err(RailvibError::invalid(&format!("loads[{l}]"), n, "point loads must be at a node of one sub-domain (not an interface)"));
        }
        let bc = problem.bc[n][c];
        if bc.cb == ZERO || bc.ca != ZERO {
            return Err(RailvibError::invalid(&format!("loads[{l}]"), n, "the loaded node component must have a traction boundary condition (ca = 0)"));
        }
        let d = node_domains[n][0];
        let (gx, gw) = gauss_legendre(8);
        let mut w = 0.0;
        for &(e, k, _) in &incidence[d][&n] {
            let x = element_coords(problem, e);
            for q in 0..8 {
                let (_, j, _, _) = geom(&x, gx[q]);
                w += gw[q] * shape(gx[q])[k] * j;
            }
        }
        load_weight.push(w / bc.cb.re.max(1e-300));
        if bc.cb.im != 0.0 {
            return Err(RailvibError::invalid(&format!("loads[{l}]"), n, "loaded nodes need a real cb"));
        }
    }
    Ok(load_weight)
}

/// Checks the output points (element, xi in [-1, 1]).
pub(super) fn check_outputs(problem: &Problem) -> Result<()> {
    let ne = problem.elements.len();
    for (o, &(e, xi)) in problem.outputs.iter().enumerate() {
        if e >= ne || !(-1.0..=1.0).contains(&xi) {
            return Err(RailvibError::invalid(&format!("outputs[{o}]"), format!("({e}, {xi})"), "element must exist and xi be in [-1, 1]"));
        }
    }
    Ok(())
}

/// Links each edge element to its mirror image under the node map `m`.
pub(super) fn pair_mirror_edges(edges: &mut [Edge], m: &[usize]) {
    let keys: Vec<(usize, usize)> = edges.iter().map(|e| (e.domain, e.node)).collect();
    for edge in edges.iter_mut() {
        edge.mirror = keys.iter().position(|&k| k == (edge.domain, m[edge.node]));
    }
}

/// The distinct element integrals of each sub-domain.
pub(super) struct UniqueIntegrals {
    /// per domain: unique integral index for (local collocation index, element position)
    pub uid: Vec<Vec<u32>>,
    /// per domain: representatives (collocation node, element, flip)
    pub reps: Vec<Vec<(usize, usize, bool)>>,
    /// per domain: the number of leading `reps` the rows of `row_half` use
    pub reps_half: Vec<usize>,
}

/// Unique integrals: the integrals of an element for a collocation node
/// depend only on their relative position (and the normal's flip), so any
/// translation-invariant part of the mesh -- e.g. a uniform straight line,
/// whose influence matrices are block-Toeplitz -- needs one integral per
/// distinct offset instead of one per (node, element).  Keys: the element's
/// node coordinates relative to the collocation point, quantised at `tol`.
/// The rows of `row_half` are visited first, so that their integrals are the
/// leading `reps_half` ones.
pub(super) fn unique_integrals(problem: &Problem, domain_nodes: &[Vec<usize>], row_half: &[bool], tol: f64) -> UniqueIntegrals {
    let mut out = UniqueIntegrals { uid: Vec::new(), reps: Vec::new(), reps_half: Vec::new() };
    for (d, dom) in problem.domains.iter().enumerate() {
        let ne_d = dom.elements.len();
        let mut map: HashMap<(bool, [i64; 6]), u32> = HashMap::new();
        let mut rep = Vec::new();
        let mut ids = vec![0u32; domain_nodes[d].len() * ne_d];
        let mut n_half = 0;
        for half in [true, false] {
            for (ii, &i) in domain_nodes[d].iter().enumerate() {
                if row_half[i] != half {
                    continue;
                }
                let p = problem.nodes[i];
                for (ep, &(e, flip)) in dom.elements.iter().enumerate() {
                    let el = problem.elements[e];
                    let mut key = [0i64; 6];
                    for k in 0..3 {
                        key[2 * k] = quant(problem.nodes[el[k]][0] - p[0], tol);
                        key[2 * k + 1] = quant(problem.nodes[el[k]][1] - p[1], tol);
                    }
                    let next = rep.len() as u32;
                    ids[ii * ne_d + ep] = *map.entry((flip, key)).or_insert_with(|| {
                        rep.push((i, e, flip));
                        next
                    });
                }
            }
            if half {
                n_half = rep.len();
            }
        }
        out.uid.push(ids);
        out.reps.push(rep);
        out.reps_half.push(n_half);
    }
    out
}

/// The fill plan of each sub-domain: where the integrals against each of its
/// nodes enter the system (the columns of the unknowns, the boundary
/// conditions and the loads moved to the right-hand side).
pub(super) fn fill_plans(
    problem: &Problem,
    domain_nodes: &[Vec<usize>],
    ukind: &[[UKind; 3]],
    tkind: &[HashMap<usize, [TKind; 3]>],
    row_of: &[HashMap<usize, usize>],
    load_weight: &[f64],
) -> Vec<DomainFill> {
    let mut fill = Vec::new();
    for (d, nodes) in domain_nodes.iter().enumerate() {
        let local: HashMap<usize, usize> = nodes.iter().enumerate().map(|(ii, &n)| (n, ii)).collect();
        let targets = nodes
            .iter()
            .map(|&n| {
                let tk = tkind[d][&n];
                let t = std::array::from_fn(|c| match tk[c] {
                    TKind::Shared(col, s) => TTarget::Unknown(col, s),
                    TKind::Dof(col) => TTarget::Unknown(col, 1.0),
                    TKind::Bc(ca, cb) => {
                        let u = match ukind[n][c] {
                            UKind::Dof(col) if ca != ZERO => Some((col, ca, cb)),
                            _ => None,
                        };
                        let loads = (problem.loads.iter().enumerate())
                            .filter(|&(_, &ld)| ld == (n, c))
                            .map(|(l, _)| (l, 1.0 / load_weight[l]))
                            .collect();
                        TTarget::Bc { u, loads }
                    }
                });
                let u = ukind[n].map(|k| if let UKind::Dof(col) = k { Some(col) } else { None });
                NodeTargets { u, t }
            })
            .collect();
        let elem_nodes = problem.domains[d].elements.iter().map(|&(e, _)| problem.elements[e].map(|n| local[&n])).collect();
        fill.push(DomainFill { row0: nodes.iter().map(|n| row_of[d][n]).collect(), targets, elem_nodes });
    }
    fill
}

/// Groups the collocation nodes of each edge element's sub-domain by their
/// line parallel to the edge, each group sorted by the distance D behind the
/// end (the backward accumulation of the edge integrals runs along it).
pub(super) fn edge_groups(problem: &Problem, domain_nodes: &[Vec<usize>], edges: &mut [Edge], tol: f64) -> Result<()> {
    for edge in edges.iter_mut() {
        let xe = problem.nodes[edge.node];
        let mut groups: Vec<EdgeGroup> = Vec::new();
        for &i in &domain_nodes[edge.domain] {
            let p = problem.nodes[i];
            let r0 = [xe[0] - p[0], xe[1] - p[1]];
            let dd = r0[0] * edge.dir[0] + r0[1] * edge.dir[1];
            let hp = [r0[0] - dd * edge.dir[0], r0[1] - dd * edge.dir[1]];
            let singular = hp[0].abs() < tol && hp[1].abs() < tol;
            if singular && dd < -tol {
                return Err(RailvibError::invalid("truncated_ends", edge.node, "the continuation of a truncated end runs back over its own boundary"));
            }
            match groups.iter_mut().find(|g| (g.hp[0] - hp[0]).abs() < 1e3 * tol && (g.hp[1] - hp[1]).abs() < 1e3 * tol) {
                Some(g) => g.nodes.push((i, dd)),
                None => groups.push(EdgeGroup { hp: if singular { [0.0, 0.0] } else { hp }, nodes: vec![(i, dd)], singular }),
            }
        }
        for g in groups.iter_mut() {
            g.nodes.sort_by(|a, b| a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal));
        }
        edge.groups = groups;
        edge.local = domain_nodes[edge.domain].partition_point(|&n| n < edge.node);
    }
    Ok(())
}

/// The free term of one sub-domain at a node: `(smooth, c)`, 3 x 3 in
/// (x, y, z), from the directions `d_a`, `d_b` of the boundary leaving the
/// node along its two elements and the outward normal `n_a` of the element
/// along `d_a`; `poisson` the sub-domain's Poisson's ratio.
///
/// The free term is that of the static singular part of the 2.5D kernel,
/// the plane-strain Kelvin solution in (y, z) and the anti-plane one in x:
/// `c = lim int_{A_eps} T* dGamma` over the arc A_eps of the small circle
/// round the node inside the domain, with the normal `-r` (towards the
/// node), the limit in which the code takes the principal values (physical
/// distance).  With the arc from phi_1 to phi_2 = phi_1 + theta (phi the
/// angle from +y towards +z, theta the interior angle):
///
/// ```text
/// c_xx = theta / (2 pi)
/// c_yy = theta / (2 pi) + (sin 2 phi_2 - sin 2 phi_1) / (8 pi (1 - nu))
/// c_zz = theta / (2 pi) - (sin 2 phi_2 - sin 2 phi_1) / (8 pi (1 - nu))
/// c_yz = c_zy = -(cos 2 phi_2 - cos 2 phi_1) / (8 pi (1 - nu))
/// ```
///
/// (Hartmann 1980; on a smooth boundary theta = pi, phi_2 = phi_1 + pi and
/// c = I/2; the complementary domain's arc gives I - c.)  A node whose two
/// directions are opposite within `SMOOTH_TOL` (rad) is smooth: c = I/2
/// exactly, so that smooth meshes keep the free term they always had.
pub fn corner_free_term(d_a: [f64; 2], d_b: [f64; 2], n_a: [f64; 2], poisson: f64) -> (bool, [[f64; 3]; 3]) {
    use std::f64::consts::PI;
    let half = [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]];
    let cross = |a: [f64; 2], b: [f64; 2]| a[0] * b[1] - a[1] * b[0];
    let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
    // the angle between d_b and -d_a (0 on a smooth boundary)
    let kink = cross([-d_a[0], -d_a[1]], d_b).atan2(dot([-d_a[0], -d_a[1]], d_b));
    if kink.abs() < SMOOTH_TOL {
        return (true, half);
    }
    // the domain lies on the side of d_a towards -n_a: the interior angle is
    // swept from d_a in that sense of rotation
    let sense = cross(d_a, [-n_a[0], -n_a[1]]).signum();
    let phi_a = d_a[1].atan2(d_a[0]);
    let phi_b = d_b[1].atan2(d_b[0]);
    let theta = (sense * (phi_b - phi_a)).rem_euclid(2.0 * PI);
    let (phi1, phi2) = if sense > 0.0 { (phi_a, phi_a + theta) } else { (phi_a - theta, phi_a) };
    let g = 1.0 / (8.0 * PI * (1.0 - poisson));
    let ds = (2.0 * phi2).sin() - (2.0 * phi1).sin();
    let dc = (2.0 * phi2).cos() - (2.0 * phi1).cos();
    let t = theta / (2.0 * PI);
    (false, [[t, 0.0, 0.0], [0.0, t + g * ds, -g * dc], [0.0, -g * dc, t - g * ds]])
}

/// Angle (rad) between the boundary directions at a node below which the
/// node is smooth (c = I/2): 1.4e-3 rad, the tolerance the BE always had.
pub const SMOOTH_TOL: f64 = 1.4e-3;

/// The free terms of the corner nodes: per sub-domain, node -> c (3 x 3);
/// the other nodes have c = I/2.  Refuses cusps (an interior angle within
/// 1e-3 rad of 0 or 2 pi), where the boundary folds back on itself.
pub(super) fn free_terms(problem: &Problem, incidence: &Incidence) -> Result<Vec<HashMap<usize, [[f64; 3]; 3]>>> {
    let mut out = Vec::with_capacity(incidence.len());
    for (d, a) in incidence.iter().enumerate() {
        let nu = problem.domains[d].material.poisson();
        let mut corners = HashMap::new();
        for (&n, list) in a.iter() {
            if list.len() != 2 {
                continue;
            }
            // the directions leaving the node along each element, and the
            // outward normal of the first
            let leave = |&(e, k, flip): &(usize, usize, bool)| {
                let (_, _, tau, nrm) = geom(&element_coords(problem, e), [-1.0, 0.0, 1.0][k]);
                let s = if flip { -1.0 } else { 1.0 };
                let d = if k == 0 { tau } else { [-tau[0], -tau[1]] };
                (d, [s * nrm[0], s * nrm[1]])
            };
            let (d_a, n_a) = leave(&list[0]);
            let (d_b, _) = leave(&list[1]);
            let (smooth, c) = corner_free_term(d_a, d_b, n_a, nu);
            if smooth {
                continue;
            }
            let theta = 2.0 * std::f64::consts::PI * c[0][0];
            if !(theta > 1e-3 && theta < 2.0 * std::f64::consts::PI - 1e-3) {
                return Err(RailvibError::invalid(
                    &format!("domains[{d}] boundary"),
                    format!("node {n} {:?}", problem.nodes[n]),
                    &format!("has an interior angle of {:.4} degrees: the boundary folds back on itself (a cusp); angles must be in (0, 360) degrees", theta.to_degrees()),
                ));
            }
            corners.insert(n, c);
        }
        out.push(corners);
    }
    Ok(out)
}
