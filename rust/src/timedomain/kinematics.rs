//! The time-only part of a step: what depends on the wheel positions, not
//! on the state.

use super::contact_table::ContactTable;
use super::profile::UniformProfile;
use super::setup::InverseColumns;
use super::simulation::SimOptions;
use crate::error::RailvibError;
use crate::fe::hermite_shape;
use crate::track_fe::FeTrack;

/// What a time step needs that depends on time only (the wheel positions),
/// not on the state: the element and shape functions under each wheel, the
/// contact parameters from the contact table, the roughness under each wheel,
/// the contact flexibility `A = W + H` and the track's displacement per unit
/// wheel force `g_j = Z N_j`.  Shared (read-only) with the look-ahead thread.
#[derive(Debug)]
pub(super) struct Kinematics {
    n_w: usize,
    n_l: usize,
    speed: f64,
    dt: f64,
    lateral_offset: f64,
    length: f64,
    element_length: f64,
    n_nodes: usize,
    element_dofs: Vec<[usize; 4]>,
    /// Position of each wheel at t = 0, m.
    pub(super) wheel_start: Vec<f64>,
    table: ContactTable,
    rail_profile: UniformProfile,
    wheel_profiles: Vec<UniformProfile>,
    /// Banded index of each global track dof.
    pub(super) iperm: Vec<usize>,
    /// Column index in `z_cols` of each global track dof (usize::MAX: none).
    col_of_dof: Vec<usize>,
    /// Each column of the inverse effective track matrix is stored, in the
    /// banded row ordering, only over the row range where it is not negligible
    /// (|Z| > 1e-17 max|Z| of the column): the inverse of the mass-dominated
    /// effective matrix decays within a few metres.  Column c: rows z_lo[c]..
    /// at z_off[c]..z_off[c+1] of z_cols.
    z_lo: Vec<usize>,
    z_off: Vec<usize>,
    pub(super) z_cols: Vec<f64>,
    /// Widest union of the stored ranges of one element's four columns.
    pub(super) g_width: usize,
    /// W = O Vinv O^T: vehicle compliance at the contacts and bump stops,
    /// row-major n_l x n_l.
    w: Vec<f64>,
}

/// The time-only data of one step (see [`Kinematics`]).
#[derive(Debug, Default)]
pub(super) struct StepKinematics {
    pub(super) wheel_dofs: Vec<[usize; 4]>,
    pub(super) wheel_n: Vec<[f64; 4]>,
    /// C_H cos^2.5 of the contact angle per wheel.
    pub(super) wheel_ch: Vec<f64>,
    /// Rail plus wheel roughness under each wheel, m.
    pub(super) roughness: Vec<f64>,
    /// A = W + H, row-major n_l x n_l.
    pub(super) amat: Vec<f64>,
    /// g_j per wheel (banded ordering): rows g_lo[j].. (g_len[j] of them) at
    /// j * g_width.
    pub(super) g: Vec<f64>,
    pub(super) g_lo: Vec<usize>,
    pub(super) g_len: Vec<usize>,
    /// Set if a wheel is off the rail at this step.
    pub(super) error: Option<RailvibError>,
}

impl StepKinematics {
    pub(super) fn new(kin: &Kinematics) -> Self {
        let (n_w, n_l) = (kin.n_w, kin.n_l);
        StepKinematics {
            wheel_dofs: vec![[0; 4]; n_w],
            wheel_n: vec![[0.0; 4]; n_w],
            wheel_ch: vec![0.0; n_w],
            roughness: vec![0.0; n_w],
            amat: vec![0.0; n_l * n_l],
            g: vec![0.0; n_w * kin.g_width],
            g_lo: vec![0; n_w],
            g_len: vec![0; n_w],
            error: None,
        }
    }
}

impl Kinematics {
    /// From the track, the options, the wheels' start positions, the running
    /// surfaces, the banded ordering `iperm`, the stored inverse columns and
    /// the vehicle compliance `w` (row-major n_l x n_l).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        track: &FeTrack,
        o: &SimOptions,
        wheel_start: Vec<f64>,
        table: ContactTable,
        rail_profile: UniformProfile,
        wheel_profiles: Vec<UniformProfile>,
        iperm: Vec<usize>,
        inverse: InverseColumns,
        n_l: usize,
        w: Vec<f64>,
    ) -> Self {
        Kinematics {
            n_w: wheel_start.len(),
            n_l,
            speed: o.speed,
            dt: o.dt,
            lateral_offset: o.lateral_offset,
            length: track.length(),
            element_length: track.params.element_length,
            n_nodes: track.n_nodes,
            element_dofs: track.element_dofs.clone(),
            wheel_start,
            table,
            rail_profile,
            wheel_profiles,
            iperm,
            col_of_dof: inverse.col_of_dof,
            z_lo: inverse.lo,
            z_off: inverse.off,
            z_cols: inverse.values,
            g_width: inverse.g_width,
            w,
        }
    }

    /// Fill `sk` for the state after step `step` (time `step * dt`).  Not
    /// inlined: the one copy of this code serves both threads, so the results
    /// do not depend on which thread computed them.
    #[inline(never)]
    pub(super) fn compute(&self, step: usize, sk: &mut StepKinematics) {
        let (n_w, n_l) = (self.n_w, self.n_l);
        let t = step as f64 * self.dt;
        let le = self.element_length;
        sk.error = None;
        for i in 0..n_w {
            let x = self.wheel_start[i] + self.speed * t;
            if !(0.0..=self.length).contains(&x) {
                sk.error = Some(RailvibError::invalid(
                    "duration",
                    t,
                    &format!(
                        "wheel {i} leaves the rail (x = {x:.3} m outside [0, {}] m) at t = {t:.5} s: shorten the duration or lengthen the track",
                        self.length
                    ),
                ));
                return;
            }
            let e = ((x / le).floor() as usize).min(self.n_nodes - 2);
            let xi = (x - e as f64 * le) / le;
            sk.wheel_dofs[i] = self.element_dofs[e];
            sk.wheel_n[i] = hermite_shape(xi, le);
            let cp = self.table.lookup(x, self.lateral_offset);
            let cos = cp.contact_angle.cos();
            sk.wheel_ch[i] = cp.c_h * (cos * cos * cos.sqrt()); // C_H cos^2.5
            // Rotation angle = distance / rolling radius; the wheel profile is
            // sampled on its nominal circumference (spacing * n samples).
            let r_wheel = match self.wheel_profiles.get(i) {
                Some(p) if !p.values.is_empty() => {
                    let nominal_radius = p.spacing * p.values.len() as f64 / (2.0 * std::f64::consts::PI);
                    p.periodic_value((x - self.wheel_start[i]) * nominal_radius / cp.rolling_radius)
                }
                _ => 0.0,
            };
            sk.roughness[i] = self.rail_profile.value(x) + r_wheel;
        }
        sk.amat.copy_from_slice(&self.w);
        // g_j = Z N_j: the track's displacement (banded ordering) per unit
        // force on wheel j, over the union of the stored ranges of its four
        // columns; then H_ij = N_i . g_j at wheel i's dofs (zero outside the
        // stored range, like the entries dropped from Z).
        let gw = self.g_width;
        for j in 0..n_w {
            let cols = sk.wheel_dofs[j].map(|d| self.col_of_dof[d]);
            let lo = cols.iter().map(|&c| self.z_lo[c]).min().unwrap_or(0);
            let hi = cols.iter().map(|&c| self.z_lo[c] + self.z_off[c + 1] - self.z_off[c]).max().unwrap_or(lo);
            let g = &mut sk.g[j * gw..j * gw + (hi - lo)];
            g.fill(0.0);
            for (k, &c) in cols.iter().enumerate() {
                let s = sk.wheel_n[j][k];
                let (start, col) = (self.z_lo[c] - lo, &self.z_cols[self.z_off[c]..self.z_off[c + 1]]);
                for (gv, zc) in g[start..start + col.len()].iter_mut().zip(col) {
                    *gv += s * zc;
                }
            }
            sk.g_lo[j] = lo;
            sk.g_len[j] = hi - lo;
        }
        for i in 0..n_w {
            let rows: [usize; 4] = std::array::from_fn(|k| self.iperm[sk.wheel_dofs[i][k]]);
            for j in 0..n_w {
                let (lo, len) = (sk.g_lo[j], sk.g_len[j]);
                let g = &sk.g[j * gw..j * gw + len];
                let mut h = 0.0;
                for k in 0..4 {
                    let r = rows[k].wrapping_sub(lo);
                    if r < len {
                        h += sk.wheel_n[i][k] * g[r];
                    }
                }
                sk.amat[i * n_l + j] += h;
            }
        }
    }
}
