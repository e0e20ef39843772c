//! The simulation state and the stepping loop: Newmark steps of the track
//! and the vehicle coupled through the nonlinear contact forces, solved by
//! Newton's method (see the module documentation of [`super`]).

use nalgebra::{DMatrix, DVector};
use std::sync::atomic::Ordering;
use std::sync::Arc;

use super::contact_table::ContactTable;
use super::kinematics::{Kinematics, StepKinematics};
use super::lookahead::{wait_until, LookAhead, LOOK_AHEAD, RECORD_BLOCKS};
use super::profile::UniformProfile;
use super::records::{History, Records};
use super::setup::{self, newmark_constants};
use crate::error::{RailvibError, Result};
use crate::linalg::dense::{lu_solve, DiagSpdFactor};
use crate::linalg::twisted::TwistedStep;
use crate::track_fe::FeTrack;
use crate::vehicle::VehicleModel;

/// Options of the simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// Train speed, m/s (>= 0).
    pub speed: f64,
    /// Time step, m/s.
    pub dt: f64,
    pub beta: f64,
    pub gamma: f64,
    /// Reference frequency of the viscous equivalent of the loss factors, Hz.
    pub damping_reference_frequency: f64,
    /// x of the train front at t = 0, m (the wheels are at front + offset).
    pub front_position: f64,
    /// Hunt-Crossley damping coefficient alpha per wheel, s/m (>= 0).
    pub contact_damping: Vec<f64>,
    /// Lateral wheel/rail offset of every wheel, m (0 on straight track).
    pub lateral_offset: f64,
    /// Newton tolerance on the forces, relative to the largest static wheel load.
    pub newton_tolerance: f64,
    pub max_newton_iterations: usize,
    /// Record every `output_every`-th step (>= 1).
    pub output_every: usize,
    /// Rail points whose displacement and velocity are recorded, m.
    pub rail_output_x: Vec<f64>,
    /// Highest frequency of interest, Hz (for the dt check).
    pub max_frequency: f64,
    /// Minimum time steps per period of the highest frequency checked.
    pub min_steps_per_period: f64,
    /// Moving-load model: the wheels are replaced by constant forces equal to
    /// their static loads (no vehicle dynamics, no contact); for validation.
    pub constant_loads: bool,
    /// Threads for the stepping loop: 1 (all on the caller's thread), 2 (the
    /// time-only work of the contacts, see [`Kinematics`], runs ahead on a
    /// second thread), 0 = 2 when the machine has two or more cores.
    pub threads: usize,
}

/// The time-domain simulation: set up (static equilibrium) with [`Simulation::new`],
/// advance with [`Simulation::advance`].
pub struct Simulation {
    pub track: FeTrack,
    pub vehicle: VehicleModel,
    pub options: SimOptions,
    /// The per-step track solve (effective matrix in the banded ordering).
    pub(super) free_step: TwistedStep,
    /// The time-only part of a step (shared with the look-ahead thread).
    pub(super) kin: Arc<Kinematics>,
    /// Its output for the single-threaded path.
    serial_step: StepKinematics,
    /// Vehicle: inverse effective matrix, Q = Vinv O^T.
    v_inv: DMatrix<f64>,
    q: DMatrix<f64>,
    m_v: DVector<f64>,
    c_v: DMatrix<f64>,
    n_lambda: usize,
    pub static_wheel_loads: Vec<f64>,
    pub static_bump_compression: Vec<f64>,
    /// Newton tolerance on the contact laws, N (relative tolerance times the
    /// largest static wheel load).
    newton_force_tolerance: f64,
    support: Vec<(usize, usize, f64, f64)>,
    rail_out: Vec<Vec<(usize, f64)>>,
    // State.
    pub step: usize,
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    z: DVector<f64>,
    zd: DVector<f64>,
    zdd: DVector<f64>,
    lambda: Vec<f64>,
    delta_prev: Vec<f64>,
    delta: Vec<f64>,
    last_iterations: u32,
    // Work buffers.
    u_new: Vec<f64>,
    jac: Vec<f64>,
    contact_factor: DiagSpdFactor,
    res: Vec<f64>,
    base: Vec<f64>,
    deriv: Vec<f64>,
    /// Vehicle work vectors: history terms and the free response.
    vh_m: DVector<f64>,
    vh_c: DVector<f64>,
    z_free: DVector<f64>,
    pub records: Records,
    /// Record rows not yet moved to `records` (`Records::BLOCK` rows of
    /// `Records::width` values; `staged` of them filled).
    staging: Vec<f64>,
    staged: usize,
}

impl Simulation {
    /// The simulation in static equilibrium at t = 0 (zero velocities and
    /// accelerations), checked and ready to [`Simulation::advance`].
    pub fn new(
        track: FeTrack,
        vehicle: VehicleModel,
        table: ContactTable,
        rail_profile: UniformProfile,
        wheel_profiles: Vec<UniformProfile>,
        mut options: SimOptions,
    ) -> Result<Self> {
        let o = &options;
        let n_w = vehicle.n_wheels();
        setup::check_inputs(o, &table, n_w, &rail_profile, &wheel_profiles)?;
        let wheel_start = setup::place_wheels(&vehicle, o.front_position, track.length())?;
        let rail_out = setup::rail_output_points(&track, &o.rail_output_x)?;

        let loads = setup::static_wheel_loads(&vehicle)?;
        let k_trip = track.structure.stiffness_triplets();
        let u_static = setup::static_track_displacement(&track, &k_trip, &wheel_start, &loads)?;
        let at_rest = setup::static_vehicle(&track, &vehicle, &table, &rail_profile, &wheel_profiles, o, &wheel_start, &loads, &u_static)?;
        setup::check_time_step(o, &table, &vehicle, &wheel_start, &at_rest.delta)?;

        let [a0, a1, ..] = newmark_constants(o.dt, o.beta, o.gamma);
        let eff = setup::effective_track(&track, &k_trip, o, a0, a1)?;
        // From here on the track dofs of the state are in the banded ordering.
        let iperm = &eff.banded.iperm;
        let u: Vec<f64> = eff.banded.perm.iter().map(|&i| u_static[i]).collect();
        let rail_out: Vec<Vec<(usize, f64)>> = rail_out.into_iter().map(|pt| pt.into_iter().map(|(d, nv)| (iperm[d], nv)).collect()).collect();
        let inverse = setup::inverse_columns(&track, &eff)?;
        let veh = setup::effective_vehicle(&vehicle, a0, a1)?;
        let support = setup::support_springs(&track, iperm, o.damping_reference_frequency);

        let kin = Kinematics::new(&track, o, wheel_start, table, rail_profile, wheel_profiles, iperm.clone(), inverse, veh.n_lambda, veh.w);
        let newton_force_tolerance = o.newton_tolerance * loads.iter().cloned().fold(0.0, f64::max);
        options.threads = setup::resolve_threads(options.threads);
        let mut lambda = loads.clone();
        lambda.resize(veh.n_lambda, 0.0);
        let (n_t, n_v, n_lambda) = (track.structure.n_dofs, vehicle.n_dofs, veh.n_lambda);
        let mut sim = Simulation {
            free_step: eff.free_step,
            serial_step: StepKinematics::new(&kin),
            kin: Arc::new(kin),
            v_inv: veh.v_inv,
            q: veh.q,
            m_v: veh.m_v,
            c_v: veh.c_v,
            n_lambda,
            static_wheel_loads: loads,
            static_bump_compression: at_rest.bump_compression,
            newton_force_tolerance,
            support,
            rail_out,
            step: 0,
            u,
            v: vec![0.0; n_t],
            a: vec![0.0; n_t],
            z: at_rest.z,
            zd: DVector::zeros(n_v),
            zdd: DVector::zeros(n_v),
            lambda,
            delta_prev: at_rest.delta.clone(),
            delta: at_rest.delta,
            last_iterations: 0,
            u_new: vec![0.0; n_t],
            jac: vec![0.0; n_lambda * n_lambda],
            contact_factor: DiagSpdFactor::new(n_lambda),
            res: vec![0.0; n_lambda],
            base: vec![0.0; n_lambda],
            deriv: vec![0.0; n_lambda],
            vh_m: DVector::zeros(n_v),
            vh_c: DVector::zeros(n_v),
            z_free: DVector::zeros(n_v),
            records: Records::default(),
            staging: Vec::new(),
            staged: 0,
            track,
            vehicle,
            options,
        };
        sim.start_records()?;
        Ok(sim)
    }

    /// The record histories of every channel, with the first record (t = 0).
    fn start_records(&mut self) -> Result<()> {
        let (n_w, n_v) = (self.vehicle.n_wheels(), self.vehicle.n_dofs);
        self.records = Records {
            contact_force: History::new(n_w),
            penetration: History::new(n_w),
            bump_stop_force: History::new(self.n_lambda - n_w),
            sleeper_force: History::new(self.support.len()),
            rail_displacement: History::new(self.rail_out.len()),
            rail_velocity: History::new(self.rail_out.len()),
            vehicle_acceleration: History::new(n_v),
            vehicle_displacement: History::new(n_v),
            ..Records::default()
        };
        self.staging = vec![0.0; Records::BLOCK * self.records.width()];
        self.reserve_records(1)?;
        self.record();
        self.flush_records();
        Ok(())
    }

    pub fn n_wheels(&self) -> usize {
        self.vehicle.n_wheels()
    }

    pub fn time(&self) -> f64 {
        self.step as f64 * self.options.dt
    }

    pub fn wheel_position(&self, i: usize, t: f64) -> f64 {
        self.kin.wheel_start[i] + self.options.speed * t
    }

    /// Reserve room for `n` more records (no reallocation, and no copy of the
    /// long histories, while stepping).
    pub fn reserve_records(&mut self, n: usize) -> Result<()> {
        // With the look-ahead thread the histories are written (and their
        // pages first touched) on that thread; on one thread, map them now
        // rather than in the stepping loop.
        let touch = self.threads() < 2;
        self.records.reserve(n, touch)
    }

    /// Threads the stepping loop uses (see [`SimOptions::threads`]).
    fn threads(&self) -> usize {
        match self.options.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()).min(2),
            t => t,
        }
    }

    /// Move the staged record rows to the histories.
    fn flush_records(&mut self) {
        let r = &mut self.records;
        r.append_block(&self.staging, self.staged);
        self.staged = 0;
    }

    /// Record the state at the current step into the staging block (moved to
    /// the histories every [`Records::BLOCK`] records).
    #[inline(always)]
    fn record(&mut self) {
        let width = self.staging.len() / Records::BLOCK;
        let mut row = std::mem::take(&mut self.staging);
        self.record_row(&mut row[self.staged * width..(self.staged + 1) * width]);
        self.staging = row;
        self.staged += 1;
        if self.staged == Records::BLOCK {
            self.flush_records();
        }
    }

    /// One record row (layout of [`Records`]) of the current state.
    #[inline(always)]
    fn record_row(&self, row: &mut [f64]) {
        let n_w = self.vehicle.n_wheels();
        let (u, v) = (&self.u, &self.v);
        let (head, rest) = row.split_at_mut(2);
        head[0] = self.step as f64 * self.options.dt;
        head[1] = self.last_iterations as f64;
        let mut rest = rest.iter_mut();
        let mut put = |x: f64| {
            if let Some(slot) = rest.next() {
                *slot = x;
            }
        };
        self.lambda[..n_w].iter().for_each(|&x| put(x));
        self.delta.iter().for_each(|&x| put(x));
        self.lambda[n_w..self.n_lambda].iter().for_each(|&x| put(x));
        for &(d, b, k, c) in &self.support {
            let (ub, vb) = if b == usize::MAX { (0.0, 0.0) } else { (u[b], v[b]) };
            put(k * (u[d] - ub) + c * (v[d] - vb));
        }
        for p in &self.rail_out {
            put(p.iter().map(|&(d, nv)| nv * u[d]).sum());
        }
        for p in &self.rail_out {
            put(p.iter().map(|&(d, nv)| nv * v[d]).sum());
        }
        self.zdd.iter().for_each(|&x| put(x));
        self.z.iter().for_each(|&x| put(x));
    }

    /// Advance `n_steps` time steps.  The stepping loop is compiled twice:
    /// for the baseline x86-64 instruction set and with AVX2 + FMA (fused
    /// multiply-adds on the dependency chains of the track solve), chosen at
    /// run time; results are bit-reproducible on a given machine.
    pub fn advance(&mut self, n_steps: usize) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { self.advance_avx2_fma(n_steps) };
        }
        self.advance_impl::<false>(n_steps)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn advance_avx2_fma(&mut self, n_steps: usize) -> Result<()> {
        self.advance_impl::<true>(n_steps)
    }

    #[inline(always)]
    fn advance_impl<const FMA: bool>(&mut self, n_steps: usize) -> Result<()> {
        let last = self.step.checked_add(n_steps).ok_or_else(|| RailvibError::invalid("n_steps", n_steps, "too many steps"))?;
        let records_ahead = last / self.options.output_every - self.step / self.options.output_every;
        let room = self.records.sleeper_force.capacity_left();
        if room < records_ahead {
            self.reserve_records(records_ahead)?;
        }
        let result = if self.threads() >= 2 && n_steps >= 4 * LOOK_AHEAD {
            self.advance_look_ahead::<FMA>(n_steps)
        } else {
            let mut sk = std::mem::take(&mut self.serial_step);
            let mut result = Ok(());
            for _ in 0..n_steps {
                self.kin.compute(self.step + 1, &mut sk);
                if let Err(e) = self.one_step::<FMA>(&mut sk) {
                    result = Err(e);
                    break;
                }
                if self.step % self.options.output_every == 0 {
                    self.record();
                }
            }
            self.serial_step = sk;
            result
        };
        self.flush_records();
        result
    }

    /// The stepping loop with the time-only work ([`Kinematics::compute`])
    /// done ahead, by a second thread, into a ring of [`LOOK_AHEAD`] slots:
    /// that thread runs up to the ring's length ahead of this one, which only
    /// waits if it catches up.  The same thread moves the record rows, staged
    /// here in a ring of [`RECORD_BLOCKS`] blocks, to the channel-major
    /// histories (and so takes their page faults).  Same arithmetic as the
    /// single-threaded loop (bit-identical results).
    #[inline(always)]
    fn advance_look_ahead<const FMA: bool>(&mut self, n_steps: usize) -> Result<()> {
        self.flush_records();
        let ring = Arc::new(LookAhead::new(&self.kin, self.staging.len()));
        let producer = {
            let (kin, ring) = (Arc::clone(&self.kin), Arc::clone(&ring));
            let mut records = std::mem::take(&mut self.records);
            let first = self.step + 1;
            std::thread::Builder::new()
                .name("railvib-kinematics".into())
                .spawn(move || {
                    ring.produce(&kin, first, n_steps, &mut records);
                    records
                })
                .map_err(|e| RailvibError::System(format!("could not start the look-ahead thread (threads = 2; threads = 1 runs without it): {e}")))?
        };
        let width = self.staging.len() / Records::BLOCK;
        let mut block_index = 0usize;
        let mut block = None;
        let mut result = Ok(());
        for k in 0..n_steps {
            wait_until(|| k < ring.produced.load(Ordering::Acquire) || ring.failed.load(Ordering::Acquire));
            if k >= ring.produced.load(Ordering::Acquire) {
                result = Err(RailvibError::System(format!("the look-ahead thread stopped before step {} of this advance", k + 1)));
                break;
            }
            let mut slot = ring.slots[k % LOOK_AHEAD].lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            let step_result = self.one_step::<FMA>(&mut slot);
            drop(slot);
            ring.consumed.store(k + 1, Ordering::Release);
            if let Err(e) = step_result {
                result = Err(e);
                break;
            }
            if self.step % self.options.output_every == 0 {
                let rows = block.get_or_insert_with(|| {
                    wait_until(|| {
                        block_index < ring.blocks_drained.load(Ordering::Acquire) + RECORD_BLOCKS
                            || ring.failed.load(Ordering::Acquire)
                    });
                    ring.record_blocks[block_index % RECORD_BLOCKS].lock().unwrap_or_else(std::sync::PoisonError::into_inner)
                });
                self.record_row(&mut rows[self.staged * width..(self.staged + 1) * width]);
                self.staged += 1;
                if self.staged == Records::BLOCK {
                    block = None;
                    self.staged = 0;
                    block_index += 1;
                    ring.rows_filled.store(block_index * Records::BLOCK, Ordering::Release);
                }
            }
        }
        // The last, partly filled block.
        drop(block);
        if self.staged > 0 {
            ring.rows_filled.store(block_index * Records::BLOCK + self.staged, Ordering::Release);
            self.staged = 0;
        }
        ring.stop.store(true, Ordering::Release);
        match producer.join() {
            Ok(records) => self.records = records,
            Err(_) => {
                if result.is_ok() {
                    result = Err(RailvibError::System("the look-ahead thread panicked (its message is on stderr)".into()));
                }
            }
        }
        result
    }

    #[inline(always)]
    fn one_step<const FMA: bool>(&mut self, sk: &mut StepKinematics) -> Result<()> {
        if let Some(e) = sk.error.take() {
            return Err(e);
        }
        let o = &self.options;
        let dt = o.dt;
        let [a0, a1, a2, a3, a4, a5] = newmark_constants(dt, o.beta, o.gamma);
        let n_w = self.vehicle.n_wheels();
        let n_l = self.n_lambda;
        let t_new = (self.step + 1) as f64 * dt;

        // Free track response (the track state u, v, a is kept in the banded ordering).
        self.free_step.run::<FMA>([a0, a1, a2, a3, a4, a5], &self.u, &self.v, &self.a, &mut self.u_new);
        // Free vehicle response z_free = Vinv (g + M_v h_m + C_v h_c), in the work buffers.
        for d in 0..self.z.len() {
            let (z, zd, zdd) = (self.z[d], self.zd[d], self.zdd[d]);
            self.vh_c[d] = a1 * z + a4 * zd + a5 * zdd;
            self.vh_m[d] = self.vehicle.gravity[d] + self.m_v[d] * (a0 * z + a2 * zd + a3 * zdd);
        }
        self.vh_m.gemv(1.0, &self.c_v, &self.vh_c, 1.0);
        self.z_free.gemv(1.0, &self.v_inv, &self.vh_m, 0.0);
        let z_free = &self.z_free;

        // Contacts: free approach of each wheel (kinematics from `sk`).
        let u_free = &self.u_new;
        let ipm = &self.kin.iperm;
        for i in 0..n_w {
            let (dofs, shape) = (&sk.wheel_dofs[i], &sk.wheel_n[i]);
            let w_free: f64 = (0..4).map(|k| shape[k] * u_free[ipm[dofs[k]]]).sum();
            let z_contact: f64 = self.vehicle.wheel_contact[i].iter().map(|&(d, c)| c * z_free[d]).sum();
            self.base[i] = z_contact - w_free - sk.roughness[i];
        }
        for (b, bs) in self.vehicle.bump_stops.iter().enumerate() {
            self.base[n_w + b] =
                crate::vehicle::compression(&bs.coeffs, z_free.as_slice()) - self.static_bump_compression[b] - bs.clearance;
        }
        if o.constant_loads {
            return self.finish_step(sk);
        }
        // Newton on lambda, from the previous step's forces; converged when
        // the contact laws hold to the tolerance at the updated forces (the
        // residual evaluated after each update serves the next iteration).
        let tol = self.newton_force_tolerance;
        let mut max_res = self.contact_residual(sk);
        let mut iterations = 0u32;
        let mut max_step = 0.0f64;
        while !(max_res <= tol) {
            if iterations as usize >= self.options.max_newton_iterations || !max_res.is_finite() {
                let worst = (0..n_w)
                    .max_by(|&a, &b| self.res[a].abs().partial_cmp(&self.res[b].abs()).unwrap_or(std::cmp::Ordering::Equal))
                    .unwrap_or(0);
                return Err(RailvibError::NoConvergence(format!(
                    "Newton iteration on the contact forces did not converge in {} iterations at t = {t_new:.6} s (worst wheel {worst}, x = {:.3} m, residual {:.3e} N, last correction {:.3e} N); reduce dt",
                    self.options.max_newton_iterations,
                    self.kin.wheel_start[worst] + self.options.speed * t_new,
                    self.res[worst],
                    max_step
                )));
            }
            iterations += 1;
            // The second iteration reuses the first one's factor when the
            // contact set is the same (a chord step: the Jacobian has hardly
            // changed, and the residual test below still decides); the others
            // factorise their own Jacobian.
            let chord = iterations == 2 && self.contact_factor.same_set(&self.deriv);
            if chord || self.contact_factor.factorise(&sk.amat, &self.deriv) {
                self.contact_factor.solve(&sk.amat, &mut self.res);
            } else {
                // Not positive definite (should not happen for a compliance
                // matrix): the general LU path on J = I + D A.
                for i in 0..n_l {
                    for j in 0..n_l {
                        self.jac[i * n_l + j] = self.deriv[i] * sk.amat[i * n_l + j] + if i == j { 1.0 } else { 0.0 };
                    }
                }
                if !lu_solve(&mut self.jac, &mut self.res, n_l) {
                    return Err(RailvibError::NoConvergence(format!("singular contact Jacobian at t = {t_new:.6} s")));
                }
            }
            max_step = 0.0;
            for i in 0..n_l {
                self.lambda[i] += self.res[i];
                max_step = max_step.max(self.res[i].abs());
            }
            max_res = self.contact_residual(sk);
        }
        self.last_iterations = iterations;
        self.finish_step(sk)
    }

    /// Residual of the contact laws at the current forces: `res = f(gap) -
    /// lambda` (the Newton right-hand side), `deriv = df/dgap`, the
    /// penetrations `delta`; returns max |res|.
    #[inline(always)]
    fn contact_residual(&mut self, sk: &StepKinematics) -> f64 {
        let (n_w, n_l) = (self.vehicle.n_wheels(), self.n_lambda);
        let dt = self.options.dt;
        let mut max_res = 0.0f64;
        for i in 0..n_l {
            let row = &sk.amat[i * n_l..(i + 1) * n_l];
            let mut gap = self.base[i];
            for (a, l) in row.iter().zip(&self.lambda[..n_l]) {
                gap -= a * l;
            }
            let (f, df) = if i < n_w {
                self.delta[i] = gap;
                if gap > 0.0 {
                    let c = sk.wheel_ch[i];
                    let alpha = self.options.contact_damping[i];
                    let root = gap.sqrt();
                    let s = c * gap * root; // C delta^1.5
                    let damp = 1.0 + alpha * (gap - self.delta_prev[i]) / dt;
                    if damp > 0.0 { (s * damp, 1.5 * c * root * damp + s * alpha / dt) } else { (0.0, 0.0) }
                } else {
                    (0.0, 0.0)
                }
            } else {
                let k = self.vehicle.bump_stops[i - n_w].stiffness;
                if gap > 0.0 { (k * gap, k) } else { (0.0, 0.0) }
            };
            self.res[i] = f - self.lambda[i];
            self.deriv[i] = df;
            // NaN propagates (f64::max would drop it).
            let r = self.res[i].abs();
            max_res = if r > max_res || r.is_nan() { r } else { max_res };
        }
        max_res
    }

    /// Displacement and Newmark updates once the forces `lambda` are known.
    #[inline(always)]
    fn finish_step(&mut self, sk: &StepKinematics) -> Result<()> {
        let o = &self.options;
        let dt = o.dt;
        let [a0, _, a2, a3, ..] = newmark_constants(dt, o.beta, o.gamma);
        let n_w = self.vehicle.n_wheels();
        // Update displacements: u = u_free + sum_j F_j g_j (g_j = Z N_j, see one_step).
        {
            let work = &mut self.u_new; // u_free in the banded ordering
            for j in 0..n_w {
                let f = self.lambda[j];
                if f == 0.0 {
                    continue;
                }
                let (lo, len) = (sk.g_lo[j], sk.g_len[j]);
                let g = &sk.g[j * self.kin.g_width..j * self.kin.g_width + len];
                for (un, gv) in work[lo..lo + len].iter_mut().zip(g) {
                    *un += f * gv;
                }
            }
        }
        let u_new = &self.u_new;
        // z_new = z_free - Q lambda (in place in the z_free buffer).
        if !o.constant_loads {
            let n_l = self.n_lambda;
            let lam = nalgebra::DVectorView::from_slice(&self.lambda, n_l);
            self.z_free.gemv(-1.0, &self.q, &lam, 1.0);
        } else {
            self.z_free.copy_from(&self.z);
        }
        // Newmark updates.
        let g = self.options.gamma;
        for (((&un, u), v), a) in u_new.iter().zip(self.u.iter_mut()).zip(self.v.iter_mut()).zip(self.a.iter_mut()) {
            let a_new = a0 * (un - *u) - a2 * *v - a3 * *a;
            *v += dt * ((1.0 - g) * *a + g * a_new);
            *a = a_new;
            *u = un;
        }
        for d in 0..self.z.len() {
            let zn = self.z_free[d];
            let zdd_new = a0 * (zn - self.z[d]) - a2 * self.zd[d] - a3 * self.zdd[d];
            self.zd[d] += dt * ((1.0 - g) * self.zdd[d] + g * zdd_new);
            self.zdd[d] = zdd_new;
            self.z[d] = zn;
        }
        self.delta_prev.copy_from_slice(&self.delta);
        self.step += 1;
        Ok(())
    }
}
