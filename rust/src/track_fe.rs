//! The finite-element track: an Euler-Bernoulli rail on discrete sleepers.
//!
//! Rail beam elements of length `element_length`; a sleeper every
//! `sleeper_spacing / element_length` nodes (must be a whole number), each a
//! lumped mass joined to its rail node by the pad spring and to rigid ground by
//! the support spring.  A rigid pad (infinite stiffness) lumps the sleeper mass
//! on the rail node.  One rail is modelled (vertical plane).
//!
//! Coordinates: x along the track from the first rail node, m.  Node `i` has
//! dofs `2 i` (displacement, downward positive) and `2 i + 1` (rotation);
//! sleeper dofs follow the rail dofs.

use crate::error::{require_non_negative, require_positive, RailvibError, Result};
use crate::fe::{hermite_shape, Beam, Spring, Structure};
use crate::memory;

/// Track parameters, per rail seat for pad, sleeper and support.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackParams {
    /// Rail bending stiffness E I, N m^2.
    pub rail_bending_stiffness: f64,
    /// Rail mass per unit length, kg/m.
    pub rail_mass_per_length: f64,
    pub rail_loss_factor: f64,
    /// Pad stiffness, N/m (`f64::INFINITY` for a rigid fastening).
    pub pad_stiffness: f64,
    pub pad_loss_factor: f64,
    /// Pad dashpot, N s/m.
    pub pad_dashpot: f64,
    /// Sleeper mass per rail seat, kg.
    pub sleeper_mass: f64,
    /// Support stiffness, N/m.
    pub support_stiffness: f64,
    pub support_loss_factor: f64,
    /// Support dashpot, N s/m.
    pub support_dashpot: f64,
    /// Distance between sleepers, m.
    pub sleeper_spacing: f64,
    /// Rail element length, m.
    pub element_length: f64,
    /// Total rail length, m (a whole number of sleeper spacings).
    pub length: f64,
    /// Flexible support under the sleepers (tunnel invert); `None`: the
    /// support springs go to rigid ground.
    pub invert: Option<InvertParams>,
}

/// A flexible support under the track (a tunnel invert, thesis 3.1): an
/// Euler-Bernoulli beam per rail under the rail (same nodes, same x), on a
/// distributed foundation to rigid ground (lumped at the invert nodes,
/// `foundation_stiffness * tributary length`).  Each sleeper's support spring
/// joins the sleeper to the invert node under it.
#[derive(Clone, Debug, PartialEq)]
pub struct InvertParams {
    /// Bending stiffness E I of the invert per rail, N m^2.
    pub bending_stiffness: f64,
    /// Mass per unit length of the invert per rail, kg/m.
    pub mass_per_length: f64,
    /// Foundation stiffness per unit length (invert to rigid ground), N/m^2.
    pub foundation_stiffness: f64,
    /// Loss factor of the invert beam.
    pub loss_factor: f64,
    /// Loss factor of the foundation springs.
    pub foundation_loss_factor: f64,
}

/// An assembled FE track with the bookkeeping the solvers need.
#[derive(Clone, Debug)]
pub struct FeTrack {
    pub params: TrackParams,
    pub structure: Structure,
    pub n_nodes: usize,
    /// x of each rail node, m.
    pub node_x: Vec<f64>,
    /// Rail node index of each sleeper.
    pub sleeper_node: Vec<usize>,
    /// Dof carrying each sleeper's displacement (its own dof, or the rail node's
    /// displacement dof when the pad is rigid).
    pub sleeper_dof: Vec<usize>,
    /// Global dofs `[w_a, theta_a, w_b, theta_b]` of each rail element (the
    /// element right of a rail joint starts on the joint's second node).
    pub element_dofs: Vec<[usize; 4]>,
    /// The rail joint, when there is one.
    pub joint: Option<JointLayout>,
    /// Displacement dof of the invert node under each sleeper (the other end
    /// of its support spring); `None` for rigid ground.
    pub support_base_dof: Vec<Option<usize>>,
}

/// A bolted rail joint (thesis 3.1.4): the rail is cut at a rail node (the two
/// rail ends get separate dofs), and a clamp beam (the pair of fishplates)
/// under the rail spans `clamp_length`, joined to the rail by vertical bolt
/// springs at its two ends and at the joint (one to each rail end), four
/// springs as in the thesis model.  The gap itself (3 mm by default) is far
/// shorter than an element: the rail ends coincide in the model and the gap
/// is carried for the record only; the geometric dip is rail roughness.
#[derive(Clone, Debug, PartialEq)]
pub struct RailJointParams {
    /// x of the joint, m; must be a rail node that is not above a sleeper.
    pub position: f64,
    /// Gap between the rail ends, m (recorded, see above).
    pub gap: f64,
    /// Clamp bending stiffness E I (both fishplates), N m^2.
    pub clamp_bending_stiffness: f64,
    /// Clamp mass per unit length (both fishplates), kg/m.
    pub clamp_mass_per_length: f64,
    /// Clamp length, m (rounded to a whole number of elements each side, >= 1).
    pub clamp_length: f64,
    /// Stiffness of each bolt spring, N/m.
    pub bolt_stiffness: f64,
}

/// Where the joint ended up in the FE model.
#[derive(Clone, Debug, PartialEq)]
pub struct JointLayout {
    pub params: RailJointParams,
    /// Rail node of the joint (its dofs are the left rail end).
    pub node: usize,
    /// Displacement dof of the right rail end.
    pub right_dof: usize,
    /// Clamp elements on each side of the joint.
    pub clamp_elements_per_side: usize,
}

fn whole_ratio(name: &str, numerator: f64, denominator: f64) -> Result<usize> {
    let ratio = numerator / denominator;
    let n = ratio.round();
    if n < 1.0 || (ratio - n).abs() > 1e-6 * ratio.max(1.0) {
        return Err(RailvibError::invalid(
            name,
            numerator,
            &format!("must be a whole multiple (>= 1) of {denominator}"),
        ));
    }
    Ok(n as usize)
}

impl FeTrack {
    pub fn new(params: TrackParams) -> Result<Self> {
        Self::with_joint(params, None)
    }

    /// The track with an optional bolted rail joint (see [`RailJointParams`]).
    pub fn with_joint(params: TrackParams, joint: Option<RailJointParams>) -> Result<Self> {
        require_positive("rail bending_stiffness", params.rail_bending_stiffness)?;
        require_positive("rail mass_per_length", params.rail_mass_per_length)?;
        require_non_negative("rail loss_factor", params.rail_loss_factor)?;
        if !(params.pad_stiffness > 0.0) {
            return Err(RailvibError::invalid("pad stiffness", params.pad_stiffness, "must be > 0 (inf for rigid)"));
        }
        require_non_negative("pad loss_factor", params.pad_loss_factor)?;
        require_non_negative("pad dashpot", params.pad_dashpot)?;
        require_positive("sleeper mass", params.sleeper_mass)?;
        require_positive("support stiffness", params.support_stiffness)?;
        require_non_negative("support loss_factor", params.support_loss_factor)?;
        require_non_negative("support dashpot", params.support_dashpot)?;
        require_positive("sleeper_spacing", params.sleeper_spacing)?;
        require_positive("element_length", params.element_length)?;
        require_positive("length", params.length)?;
        let per_spacing = whole_ratio("sleeper_spacing", params.sleeper_spacing, params.element_length)?;
        let n_spacings = whole_ratio("length", params.length, params.sleeper_spacing)?;
        let n_elements = memory::count_of("FE track elements (length / element_length)", &[per_spacing, n_spacings])?;
        // Every dof count below is a small multiple of the node count: bound
        // it so that none of them can overflow.
        if n_elements >= usize::MAX / 16 {
            return Err(RailvibError::OutOfMemory { quantity: format!("FE track of {n_elements} elements (length / element_length)"), bytes: None });
        }
        let n_nodes = n_elements + 1;
        let n_sleepers = n_spacings + 1;
        let rigid_pad = params.pad_stiffness.is_infinite();
        let n_track_dofs = 2 * n_nodes + if rigid_pad { 0 } else { n_sleepers };
        let le = params.element_length;
        // Joint: node index, clamp elements per side, extra dofs.
        let joint_node = match &joint {
            None => None,
            Some(j) => {
                if !j.position.is_finite() {
                    return Err(RailvibError::invalid("joint.position", j.position, "must be finite"));
                }
                let node_f = j.position / le;
                let node = node_f.round();
                if (node_f - node).abs() > 1e-6 || node < 1.0 || node >= n_elements as f64 {
                    return Err(RailvibError::invalid(
                        "joint.position",
                        j.position,
                        &format!("must be an interior rail node (a multiple of element_length = {le} m inside (0, {}) m)", n_elements as f64 * le),
                    ));
                }
                let node = node as usize;
                if node % per_spacing == 0 {
                    return Err(RailvibError::invalid(
                        "joint.position",
                        j.position,
                        "must not be above a sleeper (put it between sleepers, e.g. at midspan)",
                    ));
                }
                require_non_negative("joint.gap", j.gap)?;
                require_positive("joint.clamp_bending_stiffness", j.clamp_bending_stiffness)?;
                require_positive("joint.clamp_mass_per_length", j.clamp_mass_per_length)?;
                require_positive("joint.clamp_length", j.clamp_length)?;
                require_positive("joint.bolt_stiffness", j.bolt_stiffness)?;
                let per_side = ((0.5 * j.clamp_length / le).round() as usize).max(1);
                if node < per_side || node + per_side > n_elements {
                    return Err(RailvibError::invalid(
                        "joint.position",
                        j.position,
                        "the clamp must lie on the rail",
                    ));
                }
                Some((node, per_side))
            }
        };
        if let Some(inv) = &params.invert {
            require_positive("invert.bending_stiffness", inv.bending_stiffness)?;
            require_positive("invert.mass_per_length", inv.mass_per_length)?;
            require_positive("invert.foundation_stiffness", inv.foundation_stiffness)?;
            require_non_negative("invert.loss_factor", inv.loss_factor)?;
            require_non_negative("invert.foundation_loss_factor", inv.foundation_loss_factor)?;
        }
        let n_base_dofs = n_track_dofs + joint_node.map_or(0, |(_, ps)| 2 + 2 * (2 * ps + 1));
        // Invert dofs (w, theta per rail node) after all the others.
        let invert0 = n_base_dofs;
        let n_dofs = n_base_dofs + if params.invert.is_some() { 2 * n_nodes } else { 0 };
        let mut structure = Structure::new(n_dofs);
        // The model's own arrays (a few hundred bytes per node), allocated
        // fallibly: an impossible track size is an error, not an abort.
        let n_beams = n_elements * if params.invert.is_some() { 2 } else { 1 } + 2 * joint_node.map_or(0, |(_, ps)| ps);
        memory::try_reserve(&mut structure.beams, "FE track beam elements", n_beams)?;
        memory::try_reserve(&mut structure.springs, "FE track springs", 2 * n_sleepers + n_nodes + 4)?;
        memory::try_reserve(&mut structure.masses, "FE track masses", n_sleepers)?;
        if let Some(inv) = &params.invert {
            for e in 0..n_elements {
                let d = invert0 + 2 * e;
                structure.add_beam(Beam {
                    dofs: [d, d + 1, d + 2, d + 3],
                    length: le,
                    bending_stiffness: inv.bending_stiffness,
                    mass_per_length: inv.mass_per_length,
                    loss_factor: inv.loss_factor,
                })?;
            }
            for node in 0..n_nodes {
                let tributary = if node == 0 || node == n_nodes - 1 { 0.5 * le } else { le };
                structure.add_spring(Spring {
                    dof_a: invert0 + 2 * node,
                    dof_b: None,
                    stiffness: inv.foundation_stiffness * tributary,
                    loss_factor: inv.foundation_loss_factor,
                    dashpot: 0.0,
                })?;
            }
        }
        let mut element_dofs = memory::with_capacity("FE track element dofs", n_elements)?;
        for e in 0..n_elements {
            let mut dofs = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3];
            if let Some((node, _)) = joint_node {
                if e == node {
                    dofs[0] = n_track_dofs;
                    dofs[1] = n_track_dofs + 1;
                }
            }
            element_dofs.push(dofs);
            structure.add_beam(Beam {
                dofs,
                length: params.element_length,
                bending_stiffness: params.rail_bending_stiffness,
                mass_per_length: params.rail_mass_per_length,
                loss_factor: params.rail_loss_factor,
            })?;
        }
        let mut sleeper_node = memory::with_capacity("FE track sleepers", n_sleepers)?;
        let mut sleeper_dof = memory::with_capacity("FE track sleepers", n_sleepers)?;
        let mut support_base_dof = memory::with_capacity("FE track sleepers", n_sleepers)?;
        for s in 0..n_sleepers {
            let node = s * per_spacing;
            let rail_dof = 2 * node;
            let dof = if rigid_pad {
                rail_dof
            } else {
                let d = 2 * n_nodes + s;
                structure.add_spring(Spring {
                    dof_a: rail_dof,
                    dof_b: Some(d),
                    stiffness: params.pad_stiffness,
                    loss_factor: params.pad_loss_factor,
                    dashpot: params.pad_dashpot,
                })?;
                d
            };
            structure.add_mass(dof, params.sleeper_mass)?;
            let base = params.invert.as_ref().map(|_| invert0 + 2 * node);
            support_base_dof.push(base);
            structure.add_spring(Spring {
                dof_a: dof,
                dof_b: base,
                stiffness: params.support_stiffness,
                loss_factor: params.support_loss_factor,
                dashpot: params.support_dashpot,
            })?;
            sleeper_node.push(node);
            sleeper_dof.push(dof);
        }
        let joint = match (joint, joint_node) {
            (Some(j), Some((node, per_side))) => {
                let right = n_track_dofs;
                let clamp0 = n_track_dofs + 2;
                let n_clamp_nodes = 2 * per_side + 1;
                for k in 0..n_clamp_nodes - 1 {
                    structure.add_beam(Beam {
                        dofs: [clamp0 + 2 * k, clamp0 + 2 * k + 1, clamp0 + 2 * k + 2, clamp0 + 2 * k + 3],
                        length: le,
                        bending_stiffness: j.clamp_bending_stiffness,
                        mass_per_length: j.clamp_mass_per_length,
                        loss_factor: params.rail_loss_factor,
                    })?;
                }
                let bolt = |a: usize, b: usize| Spring {
                    dof_a: a,
                    dof_b: Some(b),
                    stiffness: j.bolt_stiffness,
                    loss_factor: 0.0,
                    dashpot: 0.0,
                };
                let centre = clamp0 + 2 * per_side;
                structure.add_spring(bolt(clamp0, 2 * (node - per_side)))?;
                structure.add_spring(bolt(centre, 2 * node))?;
                structure.add_spring(bolt(centre, right))?;
                structure.add_spring(bolt(clamp0 + 2 * (n_clamp_nodes - 1), 2 * (node + per_side)))?;
                Some(JointLayout { params: j, node, right_dof: right, clamp_elements_per_side: per_side })
            }
            _ => None,
        };
        let mut node_x = memory::with_capacity("FE track node positions", n_nodes)?;
        node_x.extend((0..n_nodes).map(|i| i as f64 * params.element_length));
        Ok(FeTrack { params, structure, n_nodes, node_x, sleeper_node, sleeper_dof, element_dofs, joint, support_base_dof })
    }

    /// Rail length, m.
    pub fn length(&self) -> f64 {
        self.node_x[self.n_nodes - 1]
    }

    /// Element index and local coordinate xi in [0, 1] of the point x on the rail.
    pub fn locate(&self, x: f64) -> Result<(usize, f64)> {
        let length = self.length();
        if !(x.is_finite() && (0.0..=length).contains(&x)) {
            return Err(RailvibError::invalid("x", x, &format!("must lie on the rail, in [0, {length}] m")));
        }
        let le = self.params.element_length;
        let n_el = self.n_nodes - 1;
        let e = ((x / le).floor() as usize).min(n_el - 1);
        Ok((e, (x - e as f64 * le) / le))
    }

    /// Rail displacement at x as a sparse combination of dofs (Hermite shape
    /// functions); the same vector distributes a point force at x to the dofs.
    pub fn rail_point(&self, x: f64) -> Result<Vec<(usize, f64)>> {
        let (e, xi) = self.locate(x)?;
        let n = hermite_shape(xi, self.params.element_length);
        let dofs = self.element_dofs[e];
        Ok((0..4).map(|i| (dofs[i], n[i])).collect())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::fe::DampingModel;

    /// The thesis track (rigid pads, no damping), 48 sleepers.
    pub(crate) fn params() -> TrackParams {
        TrackParams {
            rail_bending_stiffness: 2.06e11 * 1.602e-5,
            rail_mass_per_length: 7800.0 * 5490e-6,
            rail_loss_factor: 0.0,
            pad_stiffness: f64::INFINITY,
            pad_loss_factor: 0.0,
            pad_dashpot: 0.0,
            sleeper_mass: 70.0,
            support_stiffness: 7e7,
            support_loss_factor: 0.0,
            support_dashpot: 0.0,
            sleeper_spacing: 1.016,
            element_length: 0.508,
            length: 48.768,
            invert: None,
        }
    }

    #[test]
    fn layout_of_the_thesis_track() {
        let t = FeTrack::new(params()).unwrap();
        assert_eq!(t.n_nodes, 97);
        assert_eq!(t.sleeper_node.len(), 49);
        assert_eq!(t.sleeper_node[1], 2);
        assert!((t.length() - 48.768).abs() < 1e-9);
        let mut p = params();
        p.pad_stiffness = 1e9;
        let t = FeTrack::new(p).unwrap();
        assert_eq!(t.structure.n_dofs, 2 * 97 + 49);
    }

    #[test]
    fn static_load_is_carried_by_the_supports() {
        // Static equilibrium: sum of support forces = applied load.
        let t = FeTrack::new(params()).unwrap();
        let load = t.rail_point(24.384 + 0.3).unwrap();
        let resp: Vec<Vec<(usize, f64)>> = t.sleeper_dof.iter().map(|&d| vec![(d, 1.0)]).collect();
        let w = t.structure.harmonic_response(&[0.0], &load, &resp, DampingModel::Hysteretic).unwrap();
        let total: f64 = w[0].iter().map(|z| z.re * t.params.support_stiffness).sum();
        assert!((total - 1.0).abs() < 1e-9, "{total}");
    }

    #[test]
    fn invert_carries_the_support_forces_to_its_foundation() {
        // Static load on a track on a flexible invert: the support springs
        // (sleeper minus invert node) carry the load, and so do the lumped
        // foundation springs; a softer invert lowers the rail further.
        let inv = InvertParams {
            bending_stiffness: 1e8,
            mass_per_length: 2000.0,
            foundation_stiffness: 5e7,
            loss_factor: 0.0,
            foundation_loss_factor: 0.0,
        };
        let mut p = params();
        p.invert = Some(inv.clone());
        let t = FeTrack::new(p).unwrap();
        assert_eq!(t.structure.n_dofs, 4 * 97);
        let x = 24.384 + 0.3;
        let load = t.rail_point(x).unwrap();
        let mut resp: Vec<Vec<(usize, f64)>> = t
            .sleeper_dof
            .iter()
            .zip(&t.support_base_dof)
            .map(|(&d, b)| vec![(d, 1.0), (b.unwrap(), -1.0)])
            .collect();
        let invert_nodes: Vec<usize> = (0..t.n_nodes).map(|k| 2 * 97 + 2 * k).collect();
        resp.extend(invert_nodes.iter().map(|&d| vec![(d, 1.0)]));
        resp.push(load.clone());
        let w = t.structure.harmonic_response(&[0.0], &load, &resp, DampingModel::Hysteretic).unwrap();
        let ns = t.sleeper_dof.len();
        let support: f64 = w[0][..ns].iter().map(|z| z.re * t.params.support_stiffness).sum();
        assert!((support - 1.0).abs() < 1e-9, "{support}");
        let foundation: f64 = w[0][ns..ns + t.n_nodes]
            .iter()
            .enumerate()
            .map(|(k, z)| z.re * inv.foundation_stiffness * if k == 0 || k == t.n_nodes - 1 { 0.254 } else { 0.508 })
            .sum();
        assert!((foundation - 1.0).abs() < 1e-9, "{foundation}");
        let rigid = FeTrack::new(params()).unwrap();
        let w_rigid = rigid.structure.harmonic_response(&[0.0], &load, &[load.clone()], DampingModel::Hysteretic).unwrap();
        assert!(w[0][ns + t.n_nodes].re > 1.2 * w_rigid[0][0].re);
        let mut bad = params();
        bad.invert = Some(InvertParams { foundation_stiffness: -1.0, ..inv });
        assert!(FeTrack::new(bad).unwrap_err().to_string().contains("invert.foundation_stiffness"));
    }

    fn joint() -> RailJointParams {
        RailJointParams {
            position: 24.384 + 0.508,
            gap: 0.003,
            clamp_bending_stiffness: 2.06e11 * 2.252e-6,
            clamp_mass_per_length: 7800.0 * 3.848e-3,
            clamp_length: 1.0,
            bolt_stiffness: 1e9,
        }
    }

    #[test]
    fn joint_is_softer_than_the_plain_rail() {
        // Static deflection under a load on the left rail end at the joint:
        // larger than without the joint, and the two rail ends move apart
        // (the joint's bending stiffness is the clamp's, lower than the rail's).
        let plain = FeTrack::new(params()).unwrap();
        let jt = FeTrack::with_joint(params(), Some(joint())).unwrap();
        let lay = jt.joint.clone().unwrap();
        assert_eq!(lay.node, 49);
        assert_eq!(jt.structure.n_dofs, 2 * 97 + 2 + 2 * 3);
        let x = 24.384 + 0.508 - 0.1;
        let w = |t: &FeTrack, at: f64| {
            let r = t.structure.harmonic_response(&[0.0], &t.rail_point(x).unwrap(), &[t.rail_point(at).unwrap()], DampingModel::Hysteretic).unwrap();
            r[0][0].re
        };
        let w_plain = w(&plain, x);
        let w_joint = w(&jt, x);
        assert!(w_joint > 1.05 * w_plain, "{w_joint} vs {w_plain}");
        // Right of the joint the load point is on the other rail end.
        assert_eq!(jt.rail_point(24.892).unwrap()[0].0, lay.right_dof);
        let mut bad = joint();
        bad.position = 24.384; // above a sleeper
        assert!(FeTrack::with_joint(params(), Some(bad)).unwrap_err().to_string().contains("joint.position"));
    }

    #[test]
    fn invalid_geometry_is_reported() {
        let mut p = params();
        p.element_length = 0.3;
        let err = FeTrack::new(p).unwrap_err();
        assert!(err.to_string().contains("sleeper_spacing"));
        let mut p = params();
        p.length = 10.0;
        assert!(FeTrack::new(p).is_err());
        let t = FeTrack::new(params()).unwrap();
        assert!(t.rail_point(-1.0).is_err());
        assert!(t.rail_point(f64::NAN).is_err());
    }
}
