//! The steps of [`super::Simulation::new`]: the inputs checked, the wheels
//! placed, the static equilibrium solved, the time step checked, the
//! effective track and vehicle matrices formed and factorised, and the
//! columns of the inverse effective track matrix that the contact solution
//! uses solved.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::Side;
use nalgebra::{DMatrix, DVector};

use super::contact_table::ContactTable;
use super::profile::UniformProfile;
use super::simulation::SimOptions;
use crate::error::{require_non_negative, require_positive, RailvibError, Result};
use crate::fe::{to_sparse, DampingModel, Triplets};
use crate::linalg::banded::{rcm_order, Banded};
use crate::linalg::twisted::TwistedStep;
use crate::memory;
use crate::track_fe::FeTrack;
use crate::vehicle::VehicleModel;

/// Columns of the inverse effective track matrix solved at a time (bounds
/// that dense block to n_t x 256 values).
const INVERSE_BLOCK: usize = 256;

/// The Newmark constants `[a0 .. a5]`: the effective matrix is
/// `K + a0 M + a1 C`, the history terms `a0 u + a2 v + a3 a` (mass) and
/// `a1 u + a4 v + a5 a` (damping).
pub(super) fn newmark_constants(dt: f64, beta: f64, gamma: f64) -> [f64; 6] {
    [
        1.0 / (beta * dt * dt),
        gamma / (beta * dt),
        1.0 / (beta * dt),
        1.0 / (2.0 * beta) - 1.0,
        gamma / beta - 1.0,
        0.5 * dt * (gamma / beta - 2.0),
    ]
}

/// Checks the options, the contact table and the profiles against the
/// number of wheels `n_w`.
pub(super) fn check_inputs(o: &SimOptions, table: &ContactTable, n_w: usize, rail_profile: &UniformProfile, wheel_profiles: &[UniformProfile]) -> Result<()> {
    require_non_negative("speed", o.speed)?;
    require_positive("dt", o.dt)?;
    require_positive("damping_reference_frequency", o.damping_reference_frequency)?;
    require_positive("max_frequency", o.max_frequency)?;
    require_positive("newton_tolerance", o.newton_tolerance)?;
    if !(o.beta > 0.0 && o.beta <= 0.5 && o.gamma >= 0.5 && o.gamma <= 1.0 && o.beta >= 0.25 * (0.5 + o.gamma).powi(2) - 1e-12) {
        return Err(RailvibError::invalid(
            "beta, gamma",
            format!("{}, {}", o.beta, o.gamma),
            "must give an unconditionally stable Newmark scheme: gamma in [0.5, 1], (0.5 + gamma)^2 / 4 <= beta <= 0.5",
        ));
    }
    if o.output_every == 0 {
        return Err(RailvibError::invalid("output_every", 0, "must be >= 1"));
    }
    if o.max_newton_iterations == 0 {
        return Err(RailvibError::invalid("max_newton_iterations", 0, "must be >= 1"));
    }
    if o.threads > 2 {
        return Err(RailvibError::invalid("threads", o.threads, "must be 0 (automatic), 1 or 2"));
    }
    if !o.front_position.is_finite() || !o.lateral_offset.is_finite() {
        return Err(RailvibError::invalid("front_position", o.front_position, "must be finite"));
    }
    table.validate()?;
    if o.contact_damping.len() != n_w {
        return Err(RailvibError::invalid("contact_damping", o.contact_damping.len(), &format!("must have one value per wheel ({n_w})")));
    }
    for &c in &o.contact_damping {
        require_non_negative("contact_damping", c)?;
    }
    if !(wheel_profiles.is_empty() || wheel_profiles.len() == n_w) {
        return Err(RailvibError::invalid("wheel_profiles", wheel_profiles.len(), &format!("must be empty or one per wheel ({n_w})")));
    }
    for p in wheel_profiles.iter().chain(std::iter::once(rail_profile)) {
        if !p.values.is_empty() {
            require_positive("profile spacing", p.spacing)?;
            if p.values.iter().any(|v| !v.is_finite()) {
                return Err(RailvibError::invalid("roughness profile", "non-finite", "values must be finite"));
            }
        }
    }
    Ok(())
}

/// The position of each wheel at t = 0, m: on the rail `[0, length]`.
pub(super) fn place_wheels(vehicle: &VehicleModel, front_position: f64, length: f64) -> Result<Vec<f64>> {
    let wheel_start: Vec<f64> = vehicle.wheel_offset.iter().map(|off| front_position + off).collect();
    for (i, &x) in wheel_start.iter().enumerate() {
        if !(0.0..=length).contains(&x) {
            return Err(RailvibError::invalid("wheel position", x, &format!("wheel {i} is not on the rail at t = 0 (rail from 0 to {length} m)")));
        }
    }
    Ok(wheel_start)
}

/// The rail output points as (global dof, shape function value) lists.
pub(super) fn rail_output_points(track: &FeTrack, rail_output_x: &[f64]) -> Result<Vec<Vec<(usize, f64)>>> {
    let length = track.length();
    rail_output_x
        .iter()
        .map(|&x| track.rail_point(x))
        .collect::<Result<Vec<Vec<(usize, f64)>>>>()
        .map_err(|_| RailvibError::invalid("rail_output_x", format!("{rail_output_x:?}"), &format!("must lie on the rail, in [0, {length}] m")))
}

/// The static wheel loads of the train on a rigid rail, N (each > 0).
pub(super) fn static_wheel_loads(vehicle: &VehicleModel) -> Result<Vec<f64>> {
    let (_, loads) = vehicle.static_state(&vec![0.0; vehicle.n_wheels()])?;
    for (i, &f) in loads.iter().enumerate() {
        if !(f > 0.0) {
            return Err(RailvibError::invalid("static wheel load", f, &format!("wheel {i}: must be > 0")));
        }
    }
    Ok(loads)
}

/// The static track displacement `K u = sum_i N(x_i) F_i` under the wheel
/// loads (the wheel loads of independent two-bogie cars are statically
/// determinate, so they do not depend on it).
pub(super) fn static_track_displacement(track: &FeTrack, k_trip: &Triplets<f64>, wheel_start: &[f64], loads: &[f64]) -> Result<Vec<f64>> {
    let n_t = track.structure.n_dofs;
    let k_t = to_sparse(n_t, k_trip)?;
    let k_llt = k_t.sp_cholesky(Side::Lower).map_err(|e| RailvibError::Singular(format!("static track stiffness: {e:?}")))?;
    let mut u0 = faer::Mat::<f64>::zeros(n_t, 1);
    for (i, &x) in wheel_start.iter().enumerate() {
        for (d, nv) in track.rail_point(x)? {
            u0[(d, 0)] += nv * loads[i];
        }
    }
    k_llt.solve_in_place(u0.as_mut());
    Ok((0..n_t).map(|i| u0[(i, 0)]).collect())
}

/// The static vehicle state on the displaced rail.
pub(super) struct StaticVehicle {
    /// Vehicle displacements, m.
    pub z: DVector<f64>,
    /// Static Hertz approach of each wheel `(F / C_H')^(2/3)`, m.
    pub delta: Vec<f64>,
    /// Static compression of each bump stop, m.
    pub bump_compression: Vec<f64>,
}

/// The vehicle in static equilibrium on the rail displaced by `u` (global
/// ordering): each wheel at the rail plus the roughness plus its static
/// Hertz approach; the wheel modes take their static modal displacement
/// `q = -phi F / k_n` (the contact force pushes the wheel up) and the
/// wheelset bounce the rest of the contact-point displacement.
pub(super) fn static_vehicle(
    track: &FeTrack,
    vehicle: &VehicleModel,
    table: &ContactTable,
    rail_profile: &UniformProfile,
    wheel_profiles: &[UniformProfile],
    o: &SimOptions,
    wheel_start: &[f64],
    loads: &[f64],
    u: &[f64],
) -> Result<StaticVehicle> {
    let n_w = wheel_start.len();
    let mut z_wheel = vec![0.0; n_w];
    let mut delta = vec![0.0; n_w];
    for i in 0..n_w {
        let x = wheel_start[i];
        let cp = table.lookup(x, o.lateral_offset);
        let c = cp.c_h * cp.contact_angle.cos().powf(2.5);
        let w_r: f64 = track.rail_point(x)?.iter().map(|&(d, nv)| nv * u[d]).sum();
        let r = rail_profile.value(x) + wheel_profiles.get(i).map_or(0.0, |p| p.periodic_value(0.0));
        delta[i] = (loads[i] / c).powf(2.0 / 3.0);
        z_wheel[i] = w_r + r + delta[i];
    }
    let mut z_modal: Vec<(usize, f64)> = Vec::new();
    for i in 0..n_w {
        for &(d, phi) in &vehicle.wheel_contact[i][1..] {
            let q = -phi * loads[i] / vehicle.stiffness[(d, d)];
            z_modal.push((d, q));
            z_wheel[i] -= phi * q;
        }
    }
    let (mut z, _) = vehicle.static_state(&z_wheel)?;
    for &(d, q) in &z_modal {
        z[d] = q;
    }
    let bump_compression = vehicle.bump_stops.iter().map(|b| crate::vehicle::compression(&b.coeffs, z.as_slice())).collect();
    Ok(StaticVehicle { z, delta, bump_compression })
}

/// Checks that `dt` resolves `min_steps_per_period` steps per period of the
/// larger of `max_frequency` and the highest wheel/contact resonance (the
/// wheel mass on the linearised Hertz spring at the static approach
/// `delta`, and the wheel modes).
pub(super) fn check_time_step(o: &SimOptions, table: &ContactTable, vehicle: &VehicleModel, wheel_start: &[f64], delta: &[f64]) -> Result<()> {
    let mut f_check = o.max_frequency;
    for i in 0..wheel_start.len() {
        let cp = table.lookup(wheel_start[i], o.lateral_offset);
        let c = cp.c_h * cp.contact_angle.cos().powf(2.5);
        let k_h = 1.5 * c * delta[i].sqrt();
        let f_c = (k_h / vehicle.mass[vehicle.wheel_dof[i]]).sqrt() / (2.0 * std::f64::consts::PI);
        f_check = f_check.max(f_c);
        for &(d, _) in &vehicle.wheel_contact[i][1..] {
            f_check = f_check.max((vehicle.stiffness[(d, d)] / vehicle.mass[d]).sqrt() / (2.0 * std::f64::consts::PI));
        }
    }
    let dt_max = 1.0 / (o.min_steps_per_period * f_check);
    if o.dt > dt_max * (1.0 + 1e-12) {
        return Err(RailvibError::invalid(
            "dt",
            o.dt,
            &format!(
                "too coarse: must be <= {dt_max:.4e} s ({} steps per period of {f_check:.1} Hz, the larger of max_frequency and the wheel/contact resonance)",
                o.min_steps_per_period
            ),
        ));
    }
    Ok(())
}

/// The effective track matrix `A = K + a0 M + a1 C` (C the viscous
/// equivalent of the loss factors at the reference frequency), factorised
/// twice: by faer's sparse Cholesky (for the columns of its inverse) and
/// two-sidedly in the banded RCM ordering (for the per-step solve).
pub(super) struct EffectiveTrack {
    pub llt: Llt<usize, f64>,
    /// The band of `A` in the RCM ordering (`perm`, `iperm`).
    pub banded: Banded,
    pub free_step: TwistedStep,
}

pub(super) fn effective_track(track: &FeTrack, k_trip: &Triplets<f64>, o: &SimOptions, a0: f64, a1: f64) -> Result<EffectiveTrack> {
    let n_t = track.structure.n_dofs;
    let model = DampingModel::Viscous { reference_angular_frequency: 2.0 * std::f64::consts::PI * o.damping_reference_frequency };
    let m_trip = track.structure.mass_triplets();
    let c_trip = track.structure.damping_triplets(model);
    let mut eff: Triplets<f64> = k_trip.clone();
    eff.extend(m_trip.iter().map(|&(i, j, m)| (i, j, a0 * m)));
    eff.extend(c_trip.iter().map(|&(i, j, c)| (i, j, a1 * c)));
    let eff_sparse = to_sparse(n_t, &eff)?;
    let llt = eff_sparse.sp_cholesky(Side::Lower).map_err(|e| RailvibError::Singular(format!("effective track matrix: {e:?}")))?;
    let perm = rcm_order(n_t, &eff);
    let banded = Banded::assemble(n_t, &eff, &perm);
    let mass_b = Banded::assemble_with_bandwidth(n_t, &m_trip, &perm, banded.bw);
    let damp_b = Banded::assemble_with_bandwidth(n_t, &c_trip, &perm, banded.bw);
    let free_step = TwistedStep::new(n_t, banded.bw, &mass_b.band, &damp_b.band, &banded.band)?;
    Ok(EffectiveTrack { llt, banded, free_step })
}

/// The columns `Z e_d` of the inverse effective track matrix for every dof
/// `d` a wheel can load, in the banded row ordering, each kept only over the
/// row range where it is not negligible (|Z| > 1e-17 max|Z| of the column).
pub(super) struct InverseColumns {
    /// Column index of each global track dof (usize::MAX: none).
    pub col_of_dof: Vec<usize>,
    /// Column c: rows `lo[c]..` at `off[c]..off[c + 1]` of `values`.
    pub lo: Vec<usize>,
    pub off: Vec<usize>,
    pub values: Vec<f64>,
    /// Widest union of the stored ranges of one element's four columns.
    pub g_width: usize,
}

/// Solves the columns [`INVERSE_BLOCK`] at a time (the whole n_t x n_cols
/// inverse would grow as the square of the track length).
pub(super) fn inverse_columns(track: &FeTrack, eff: &EffectiveTrack) -> Result<InverseColumns> {
    let n_t = track.structure.n_dofs;
    let perm = &eff.banded.perm;
    let mut col_of_dof = vec![usize::MAX; n_t];
    let mut dof_of_col = Vec::new();
    for dofs in &track.element_dofs {
        for &d in dofs {
            if col_of_dof[d] == usize::MAX {
                col_of_dof[d] = dof_of_col.len();
                dof_of_col.push(d);
            }
        }
    }
    let n_cols = dof_of_col.len();
    let block = n_cols.clamp(1, INVERSE_BLOCK);
    let mut zm = memory::zeros_mat("inverse columns of the effective track matrix", n_t, block)?;
    let mut z_cols = Vec::new();
    let mut z_lo = Vec::with_capacity(n_cols);
    let mut z_off = vec![0usize];
    for c0 in (0..n_cols).step_by(block) {
        let nb = block.min(n_cols - c0);
        for j in 0..nb {
            for i in 0..n_t {
                zm[(i, j)] = 0.0;
            }
            zm[(dof_of_col[c0 + j], j)] = 1.0;
        }
        eff.llt.solve_in_place(zm.as_mut().subcols_mut(0, nb));
        for j in 0..nb {
            let col: Vec<f64> = perm.iter().map(|&r| zm[(r, j)]).collect();
            let big = col.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let keep = |v: &f64| v.abs() > 1e-17 * big;
            let lo = col.iter().position(keep).unwrap_or(0);
            let hi = col.iter().rposition(keep).map_or(lo, |h| h + 1);
            memory::try_reserve(&mut z_cols, "stored columns of the inverse effective track matrix", hi - lo)?;
            z_cols.extend_from_slice(&col[lo..hi]);
            z_lo.push(lo);
            z_off.push(z_cols.len());
        }
    }
    drop(zm);
    let g_width = track
        .element_dofs
        .iter()
        .map(|dofs| {
            let cols = dofs.map(|d| col_of_dof[d]);
            let lo = cols.iter().map(|&c| z_lo[c]).min().unwrap_or(0);
            let hi = cols.iter().map(|&c| z_lo[c] + z_off[c + 1] - z_off[c]).max().unwrap_or(0);
            hi - lo
        })
        .max()
        .unwrap_or(0);
    Ok(InverseColumns { col_of_dof, lo: z_lo, off: z_off, values: z_cols, g_width })
}

/// The effective vehicle: `V = K_v + a0 M_v + a1 C_v` inverted, with the
/// coupling `O` (n_lambda x n_v: the wheel contact points, then the bump
/// stops): `Q = V^-1 O^T` and the compliance `W = O V^-1 O^T`.
pub(super) struct EffectiveVehicle {
    pub m_v: DVector<f64>,
    pub c_v: DMatrix<f64>,
    pub v_inv: DMatrix<f64>,
    pub q: DMatrix<f64>,
    /// `W`, row-major n_lambda x n_lambda.
    pub w: Vec<f64>,
    /// Unknown forces: the wheels, then the bump stops.
    pub n_lambda: usize,
}

pub(super) fn effective_vehicle(vehicle: &VehicleModel, a0: f64, a1: f64) -> Result<EffectiveVehicle> {
    let n_v = vehicle.n_dofs;
    let n_w = vehicle.n_wheels();
    let m_v = vehicle.mass.clone();
    let c_v = vehicle.damping.clone();
    let mut k_v_eff = vehicle.stiffness.clone() + &c_v * a1;
    for i in 0..n_v {
        k_v_eff[(i, i)] += a0 * m_v[i];
    }
    let v_inv = k_v_eff.try_inverse().ok_or_else(|| RailvibError::Singular("effective vehicle matrix".into()))?;
    let n_b = vehicle.bump_stops.len();
    let n_lambda = n_w + n_b;
    let mut o_t = DMatrix::zeros(n_v, n_lambda);
    for (i, contact) in vehicle.wheel_contact.iter().enumerate() {
        for &(d, c) in contact {
            o_t[(d, i)] += c;
        }
    }
    for (b, bs) in vehicle.bump_stops.iter().enumerate() {
        for &(d, c) in &bs.coeffs {
            o_t[(d, n_w + b)] += c;
        }
    }
    let q = &v_inv * &o_t;
    let w = o_t.transpose() * &q;
    let w = (0..n_lambda * n_lambda).map(|k| w[(k / n_lambda, k % n_lambda)]).collect();
    Ok(EffectiveVehicle { m_v, c_v, v_inv, q, w, n_lambda })
}

/// The support springs as (sleeper dof, base dof (the invert node,
/// usize::MAX for rigid ground), stiffness, dashpot), dofs in the banded
/// ordering `iperm`; the dashpot is the viscous model of the engine (the
/// loss factor at the reference frequency plus the dashpot).
pub(super) fn support_springs(track: &FeTrack, iperm: &[usize], damping_reference_frequency: f64) -> Vec<(usize, usize, f64, f64)> {
    track
        .sleeper_dof
        .iter()
        .zip(&track.support_base_dof)
        .map(|(&d, base)| {
            let p = &track.params;
            let c = p.support_dashpot + p.support_loss_factor * p.support_stiffness / (2.0 * std::f64::consts::PI * damping_reference_frequency);
            (iperm[d], base.map_or(usize::MAX, |b| iperm[b]), p.support_stiffness, c)
        })
        .collect()
}

/// Threads of the stepping loop: `threads`, or for 0 two when the machine
/// has two or more cores.
pub(super) fn resolve_threads(threads: usize) -> usize {
    if threads == 0 {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if cores >= 2 { 2 } else { 1 }
    } else {
        threads
    }
}
