//! Time-domain train/track interaction (thesis ch. 2.1 and 3.2).
//!
//! A vertical-plane train ([`crate::vehicle`]) runs at constant speed over the
//! FE track ([`crate::track_fe`]); each wheel touches the rail through a
//! nonlinear Hertz spring with penetration-dependent (Hunt-Crossley) damping
//!
//! ```text
//!   F = C_H' delta^1.5 (1 + alpha d delta/dt)   for delta > 0 (and the bracket > 0),
//!   F = 0                                       otherwise (loss of contact),
//! ```
//!
//! `C_H' = C_H cos(gamma)^2.5` the vertical Hertz constant for a contact angle
//! gamma.  The approach (penetration) of wheel i is
//!
//! ```text
//!   delta_i = z_i - w_rail(x_i) - r_rail(x_i) - r_wheel_i(s_i)
//! ```
//!
//! with z_i the wheel's downward displacement (z = 0: the wheel touches the
//! undeformed, smooth rail), w_rail the rail displacement at the wheel
//! (Hermite shape functions of the element under the wheel), r_rail the rail
//! profile (roughness plus joint dip) and r_wheel the wheel profile at the
//! rolled arc length s_i = (x_i - x_i(0)) R_roll / R_roll (one turn per
//! circumference), both positive downwards (a dip of the running surface, as in
//! `railvib.roughness`): a dip lowers the approach.
//!
//! Integration: Newmark (default average acceleration beta = 1/4, gamma = 1/2)
//! for the track and the vehicle.  The effective track matrix
//! `K + M/(beta dt^2) + gamma C/(beta dt)` is constant: it is factorised once
//! with faer's sparse Cholesky and, once, solved for unit loads on every rail
//! dof (the columns of its inverse, `Z`, kept only where they are not
//! negligible: the inverse of this mass-dominated matrix decays within a few
//! metres).  The same matrix is also assembled as a band matrix under a
//! reverse Cuthill-McKee ordering ([`Banded`]) and factorised two-sidedly
//! ([`crate::twisted::TwistedStep`]), which is what a step uses: faer's general
//! sparse solve has a setup cost per call several times the arithmetic of these
//! small banded systems.  A step then costs one banded product (M and C on the
//! Newmark history), one banded solve for the "free" track response (no
//! contact force this step), a
//! small dense product for the vehicle, and the contact solution:
//! `u = u_free + Z N(x) F`, `z = z_free - V^-1 B^T lambda`, so the unknown
//! forces (contacts and bump stops) satisfy a small nonlinear system solved by
//! Newton's method with the exact Jacobian `I + diag(f') (W + H)`, with
//! `H_ij = N_i^T Z N_j` the contact-point flexibilities of the effective track
//! and `W` those of the effective vehicle.  The displacements are then updated
//! with the stored columns.  The solution is thus the exact Newmark solution of
//! the coupled nonlinear system (to the Newton tolerance).
//!
//! The start is static equilibrium under gravity (solved exactly: the wheel
//! loads of independent two-bogie cars are statically determinate), with zero
//! velocities and accelerations.  The rail's own weight is not applied (the
//! displacements are relative to the unloaded track).

use faer::linalg::solvers::Solve;
#[cfg(test)]
use faer::sparse::SparseColMat;
use faer::{Mat, Side};
use nalgebra::{DMatrix, DVector};

use crate::error::{require_non_negative, require_positive, RailvibError, Result};
use crate::fe::{hermite_shape, to_sparse, DampingModel, Triplets};
use crate::memory;
use crate::track_fe::FeTrack;
use crate::twisted::TwistedStep;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use crate::vehicle::VehicleModel;

/// Contact parameters against lateral wheel/rail offset and (optionally)
/// position along the track, looked up bilinearly (clamped at the table ends).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactTable {
    /// Lateral offsets, m, increasing (>= 1 value).
    pub offsets: Vec<f64>,
    /// Positions along the track, m, increasing (>= 1 value).
    pub positions: Vec<f64>,
    /// Hertz constant C_H, N/m^1.5, `[i_position * n_offsets + i_offset]`.
    pub c_h: Vec<f64>,
    /// Rolling radius, m, same layout.
    pub rolling_radius: Vec<f64>,
    /// Contact angle, rad, same layout.
    pub contact_angle: Vec<f64>,
}

/// Result of a contact table lookup.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactParams {
    pub c_h: f64,
    pub rolling_radius: f64,
    pub contact_angle: f64,
}

fn bracket(grid: &[f64], x: f64) -> (usize, f64) {
    let n = grid.len();
    if n == 1 || x <= grid[0] {
        return (0, 0.0);
    }
    if x >= grid[n - 1] {
        return (n - 2, 1.0);
    }
    // Binary search: grid[i] <= x < grid[i + 1].
    let (mut lo, mut hi) = (0usize, n - 1);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if grid[mid] <= x {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo, (x - grid[lo]) / (grid[lo + 1] - grid[lo]))
}

impl ContactTable {
    pub fn validate(&self) -> Result<()> {
        let (ny, nx) = (self.offsets.len(), self.positions.len());
        if ny == 0 || nx == 0 {
            return Err(RailvibError::invalid("contact_table", "empty", "needs >= 1 offset and >= 1 position"));
        }
        for (name, g) in [("contact_table.offsets", &self.offsets), ("contact_table.positions", &self.positions)] {
            if g.iter().any(|v| !v.is_finite()) || g.windows(2).any(|w| w[1] <= w[0]) {
                return Err(RailvibError::invalid(name, format!("{g:?}"), "must be finite and strictly increasing"));
            }
        }
        for (name, v) in [
            ("contact_table.c_h", &self.c_h),
            ("contact_table.rolling_radius", &self.rolling_radius),
            ("contact_table.contact_angle", &self.contact_angle),
        ] {
            if v.len() != nx * ny {
                return Err(RailvibError::invalid(name, v.len(), &format!("must have n_positions * n_offsets = {} values", nx * ny)));
            }
        }
        for &c in &self.c_h {
            require_positive("contact_table.c_h", c)?;
        }
        for &r in &self.rolling_radius {
            require_positive("contact_table.rolling_radius", r)?;
        }
        for &a in &self.contact_angle {
            if !(a.is_finite() && a.abs() < 1.4) {
                return Err(RailvibError::invalid("contact_table.contact_angle", a, "must be finite, |angle| < 1.4 rad"));
            }
        }
        Ok(())
    }

    /// Bilinear lookup at lateral offset `y` and position `x` (allocation-free).
    pub fn lookup(&self, x: f64, y: f64) -> ContactParams {
        let ny = self.offsets.len();
        let (ix, tx) = bracket(&self.positions, x);
        let (iy, ty) = bracket(&self.offsets, y);
        let ix1 = (ix + 1).min(self.positions.len() - 1);
        let iy1 = (iy + 1).min(ny - 1);
        let interp = |v: &[f64]| {
            let a = v[ix * ny + iy] * (1.0 - ty) + v[ix * ny + iy1] * ty;
            let b = v[ix1 * ny + iy] * (1.0 - ty) + v[ix1 * ny + iy1] * ty;
            a * (1.0 - tx) + b * tx
        };
        ContactParams {
            c_h: interp(&self.c_h),
            rolling_radius: interp(&self.rolling_radius),
            contact_angle: interp(&self.contact_angle),
        }
    }
}

/// A profile sampled on a uniform grid, linearly interpolated; zero outside.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct UniformProfile {
    pub start: f64,
    pub spacing: f64,
    pub values: Vec<f64>,
}

impl UniformProfile {
    pub fn value(&self, x: f64) -> f64 {
        if self.values.len() < 2 {
            return 0.0;
        }
        let u = (x - self.start) / self.spacing;
        if !(u >= 0.0) || u > (self.values.len() - 1) as f64 {
            return 0.0;
        }
        let i = (u.floor() as usize).min(self.values.len() - 2);
        let t = u - i as f64;
        self.values[i] * (1.0 - t) + self.values[i + 1] * t
    }

    /// Periodic lookup (wheel): the samples cover one period `spacing * len`.
    pub fn periodic_value(&self, s: f64) -> f64 {
        let n = self.values.len();
        if n == 0 {
            return 0.0;
        }
        let period = self.spacing * n as f64;
        let u = (s.rem_euclid(period)) / self.spacing;
        let i = (u.floor() as usize).min(n - 1);
        let t = u - i as f64;
        self.values[i] * (1.0 - t) + self.values[(i + 1) % n] * t
    }
}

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

/// Map every page of a fresh (untouched) buffer now, so that the stepping
/// loop does not take a page fault per 4 KiB of records (the thesis pass-by
/// records 130 MB: 32 000 faults, 0.04 s in this kind of virtual machine,
/// 0.03 s this way).  On Linux >= 5.14 one
/// `madvise(MADV_POPULATE_WRITE)` call maps them in the kernel; otherwise one
/// write per page does it.
fn prefault(buf: &mut [f64]) {
    #[cfg(target_os = "linux")]
    {
        const PAGE: usize = 4096;
        let start = (buf.as_ptr() as usize).next_multiple_of(PAGE);
        let end = (buf.as_ptr() as usize + std::mem::size_of_val(buf)) & !(PAGE - 1);
        if end > start {
            // SAFETY: whole pages inside `buf`'s own allocation; populating
            // them for writing does not change their contents (zeros).
            let rc = unsafe { libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_POPULATE_WRITE) };
            if rc == 0 {
                return;
            }
        }
    }
    // black_box keeps the store of a zero from being optimised away.
    for x in buf.iter_mut().step_by(512) {
        *x = std::hint::black_box(0.0);
    }
}

/// Time histories of `n_channels` quantities stored channel-major
/// (`[channel][record]`): each channel's history is contiguous, so the
/// result reaches numpy as a `(n_channels, n_records)` array with no
/// transpose or copy.  Records arrive as row-major blocks of all channels
/// ([`Records::append_block`]; one strided write per record and channel would
/// touch a cache line per channel every step).  Room for the records is
/// reserved up front ([`History::reserve`]); a record beyond it re-lays the
/// buffer out with the capacity doubled (amortised, never per step).
#[derive(Clone, Debug, Default)]
pub struct History {
    pub n_channels: usize,
    capacity: usize,
    /// Records stored.
    pub len: usize,
    data: Vec<f64>,
}

impl History {
    pub fn new(n_channels: usize) -> Self {
        History { n_channels, ..Default::default() }
    }

    /// Make room for at least `additional` more records; `touch`: map the
    /// new memory now (see [`prefault`]) rather than on first write.  A
    /// buffer too large to allocate is an error (nothing changes).
    pub fn reserve(&mut self, additional: usize, touch: bool) -> Result<()> {
        let needed = self.len.checked_add(additional).ok_or_else(|| RailvibError::OutOfMemory {
            quantity: format!("time history of {} channels", self.n_channels),
            bytes: None,
        })?;
        if needed <= self.capacity || self.n_channels == 0 {
            self.capacity = self.capacity.max(needed);
            return Ok(());
        }
        let grown = needed.max(self.capacity.saturating_mul(2));
        let (capacity, mut data) = match self.zeroed(grown) {
            Ok(data) => (grown, data),
            Err(_) if grown > needed => (needed, self.zeroed(needed)?),
            Err(e) => return Err(e),
        };
        if touch {
            prefault(&mut data);
        }
        for ch in 0..self.n_channels {
            data[ch * capacity..ch * capacity + self.len].copy_from_slice(&self.data[ch * self.capacity..ch * self.capacity + self.len]);
        }
        self.data = data;
        self.capacity = capacity;
        Ok(())
    }

    /// A zeroed buffer for `capacity` records of every channel.
    fn zeroed(&self, capacity: usize) -> Result<Vec<f64>> {
        let what = format!("time history of {} channels x {capacity} records", self.n_channels);
        memory::zeroed_vec::<f64>(&what, memory::count_of(&what, &[self.n_channels, capacity])?)
    }

    /// Records that fit without growing.
    pub fn capacity_left(&self) -> usize {
        self.capacity - self.len
    }

    /// Append `n_rows` records from row-major `rows` (row r, channel ch at
    /// `r * width + first + ch`).
    pub fn append_rows(&mut self, rows: &[f64], width: usize, first: usize, n_rows: usize) {
        let nc = self.n_channels;
        if nc == 0 || n_rows == 0 {
            return;
        }
        if self.len + n_rows > self.capacity {
            // Not reached: `Simulation::new` and `Simulation::advance`
            // reserve the records (fallibly) before they are made.
            if let Err(e) = self.reserve(self.capacity.max(n_rows).max(16), false) {
                panic!("records appended beyond the reserved room: {e}");
            }
        }
        let (cap, len) = (self.capacity, self.len);
        for ch in 0..nc {
            let dst = &mut self.data[ch * cap + len..ch * cap + len + n_rows];
            for (r, d) in dst.iter_mut().enumerate() {
                *d = rows[r * width + first + ch];
            }
        }
        self.len += n_rows;
    }

    /// History of one channel.
    pub fn channel(&self, ch: usize) -> &[f64] {
        &self.data[ch * self.capacity..ch * self.capacity + self.len]
    }

    /// Take the data as one contiguous `(n_channels, len)` buffer (row-major),
    /// leaving the history empty.
    pub fn take(&mut self) -> Vec<f64> {
        let (cap, len) = (self.capacity, self.len);
        let mut data = std::mem::take(&mut self.data);
        if cap != len {
            for ch in 1..self.n_channels {
                data.copy_within(ch * cap..ch * cap + len, ch * len);
            }
        }
        data.truncate(self.n_channels * len);
        self.capacity = 0;
        self.len = 0;
        data
    }
}

/// Recorded time histories, one [`History`] per quantity.  A record is one
/// row of [`Records::width`] values: time, Newton iterations, then the
/// channels of each history in the order of [`Records::histories_mut`].
#[derive(Clone, Debug, Default)]
pub struct Records {
    pub time: Vec<f64>,
    pub contact_force: History,
    pub penetration: History,
    pub sleeper_force: History,
    pub rail_displacement: History,
    pub rail_velocity: History,
    pub vehicle_acceleration: History,
    pub vehicle_displacement: History,
    pub bump_stop_force: History,
    pub newton_iterations: Vec<u32>,
    pub n_records: usize,
}

impl Records {
    /// Records staged row-wise before they are moved to the channels.
    pub const BLOCK: usize = 32;

    /// Every multi-channel history, in record-row order.
    fn histories_mut(&mut self) -> [&mut History; 8] {
        [
            &mut self.contact_force,
            &mut self.penetration,
            &mut self.bump_stop_force,
            &mut self.sleeper_force,
            &mut self.rail_displacement,
            &mut self.rail_velocity,
            &mut self.vehicle_acceleration,
            &mut self.vehicle_displacement,
        ]
    }

    /// Values per record row.
    pub fn width(&mut self) -> usize {
        2 + self.histories_mut().iter().map(|h| h.n_channels).sum::<usize>()
    }

    /// Make room for `n` more records (`touch`: map the memory now).
    fn reserve(&mut self, n: usize, touch: bool) -> Result<()> {
        memory::try_reserve(&mut self.time, "record times", n)?;
        memory::try_reserve(&mut self.newton_iterations, "record Newton iteration counts", n)?;
        for h in self.histories_mut() {
            h.reserve(n, touch)?;
        }
        Ok(())
    }

    /// Move `n_rows` record rows (row-major, [`Records::width`] values each) to the histories.
    pub fn append_block(&mut self, block: &[f64], n_rows: usize) {
        let width = self.width();
        for r in 0..n_rows {
            self.time.push(block[r * width]);
            self.newton_iterations.push(block[r * width + 1] as u32);
        }
        let mut first = 2;
        for h in self.histories_mut() {
            h.append_rows(block, width, first, n_rows);
            first += h.n_channels;
        }
        self.n_records += n_rows;
    }
}

/// CSC matrix-vector product `y += A x` (compact CSC).
#[cfg(test)]
fn spmv_add(a: &SparseColMat<usize, f64>, x: &[f64], y: &mut [f64]) {
    let sym = a.symbolic();
    let cp = sym.col_ptr();
    let ri = sym.row_idx();
    let val = a.val();
    for j in 0..x.len() {
        let xj = x[j];
        if xj == 0.0 {
            continue;
        }
        for p in cp[j]..cp[j + 1] {
            y[ri[p]] += val[p] * xj;
        }
    }
}

/// Solve `a x = b` in place (dense, partial pivoting), `a` row-major n x n.
pub(crate) fn dense_solve(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for k in 0..n {
        let mut piv = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                piv = i;
            }
        }
        if !(best > 0.0) || !best.is_finite() {
            return false;
        }
        if piv != k {
            for j in 0..n {
                a.swap(k * n + j, piv * n + j);
            }
            b.swap(k, piv);
        }
        let d = a[k * n + k];
        for i in k + 1..n {
            let f = a[i * n + k] / d;
            if f == 0.0 {
                continue;
            }
            for j in k..n {
                a[i * n + j] -= f * a[k * n + j];
            }
            b[i] -= f * b[k];
        }
    }
    for k in (0..n).rev() {
        let mut s = b[k];
        for j in k + 1..n {
            s -= a[k * n + j] * b[j];
        }
        b[k] = s / a[k * n + k];
    }
    true
}

/// Newton step of the contact problem `(I + D A) x = r`, `D = diag(deriv)
/// >= 0`, `A` (n x n, row-major) the symmetric positive definite compliance
/// of the contacts.  Rows with `D_i = 0` (no contact) give `x_i = r_i`;
/// dividing the others (set C) by `D_i` leaves the SPD system
/// `(D_C^-1 + A_CC) x_C = D_C^-1 r_C - A_CN r_N`, solved by Cholesky (no
/// pivoting: half the work of the LU).  [`ContactFactor::factorise`] once,
/// then [`ContactFactor::solve`] for one or more right-hand sides (a chord
/// iteration reuses the factor of an earlier Jacobian).
#[derive(Clone, Debug, Default)]
struct ContactFactor {
    n: usize,
    /// The contact set C and its size.
    active: Vec<usize>,
    m: usize,
    /// D at factorisation.
    deriv: Vec<f64>,
    /// Cholesky factor of D_C^-1 + A_CC (lower, row-major n x n storage) and
    /// the reciprocals of its diagonal.
    l: Vec<f64>,
    rdiag: Vec<f64>,
    /// Whether the last factorisation succeeded.
    ok: bool,
}

impl ContactFactor {
    /// Largest contact set (the right-hand side lives on the stack).
    const MAX: usize = 64;

    fn new(n: usize) -> Self {
        ContactFactor { n, active: vec![0; n], m: 0, deriv: vec![0.0; n], l: vec![0.0; n * n], rdiag: vec![0.0; n], ok: false }
    }

    /// Whether there is a factor and `deriv` has its contact set.
    fn same_set(&self, deriv: &[f64]) -> bool {
        self.ok && deriv.iter().zip(&self.deriv).all(|(a, b)| (*a > 0.0) == (*b > 0.0))
    }

    /// Factorise for `D = diag(deriv)`; false if a pivot is not positive (or
    /// the contact set exceeds [`ContactFactor::MAX`]).
    fn factorise(&mut self, a: &[f64], deriv: &[f64]) -> bool {
        self.ok = self.factorise_inner(a, deriv);
        self.ok
    }

    fn factorise_inner(&mut self, a: &[f64], deriv: &[f64]) -> bool {
        let n = self.n;
        self.deriv.copy_from_slice(deriv);
        let mut m = 0;
        for i in 0..n {
            if deriv[i] > 0.0 {
                self.active[m] = i;
                m += 1;
            }
        }
        self.m = m;
        if m > Self::MAX {
            return false;
        }
        let (active, work) = (&self.active, &mut self.l);
        // Lower triangle of S = D_C^-1 + A_CC.
        for p in 0..m {
            let i = active[p];
            for q in 0..=p {
                work[p * n + q] = a[i * n + active[q]];
            }
            work[p * n + p] += 1.0 / deriv[i];
        }
        for j in 0..m {
            let mut d = work[j * n + j];
            for k in 0..j {
                d -= work[j * n + k] * work[j * n + k];
            }
            if !(d > 0.0) || !d.is_finite() {
                return false;
            }
            let d = d.sqrt();
            work[j * n + j] = d;
            let rd = 1.0 / d;
            self.rdiag[j] = rd;
            for i in j + 1..m {
                let mut s = work[i * n + j];
                for k in 0..j {
                    s -= work[i * n + k] * work[j * n + k];
                }
                work[i * n + j] = s * rd;
            }
        }
        true
    }

    /// Solve `(I + D A) x = r` in place (`r` <- x) with the factor's D.
    fn solve(&self, a: &[f64], r: &mut [f64]) {
        let (n, m, active, l, rd) = (self.n, self.m, &self.active, &self.l, &self.rdiag);
        let deriv = &self.deriv;
        let mut rhs = [0.0f64; Self::MAX];
        for p in 0..m {
            let i = active[p];
            let mut s = r[i] / deriv[i];
            if m < n {
                for j in 0..n {
                    if !(deriv[j] > 0.0) {
                        s -= a[i * n + j] * r[j];
                    }
                }
            }
            rhs[p] = s;
        }
        for i in 0..m {
            let mut s = rhs[i];
            for k in 0..i {
                s -= l[i * n + k] * rhs[k];
            }
            rhs[i] = s * rd[i];
        }
        for i in (0..m).rev() {
            let mut s = rhs[i];
            for k in i + 1..m {
                s -= l[k * n + i] * rhs[k];
            }
            rhs[i] = s * rd[i];
        }
        for p in 0..m {
            r[active[p]] = rhs[p];
        }
    }
}

/// A symmetric banded matrix under a bandwidth-reducing (reverse Cuthill-McKee)
/// ordering: the band storage from which [`crate::twisted::TwistedStep`]
/// builds the per-step solve.  The one-sided product, Cholesky and solve below
/// exist for the tests, as the reference the twisted kernels are checked
/// against (and are themselves checked against faer).
#[derive(Clone, Debug)]
pub struct Banded {
    pub n: usize,
    pub bw: usize,
    /// Original index of each new index.
    pub perm: Vec<usize>,
    /// New index of each original index.
    pub iperm: Vec<usize>,
    /// Lower band, row-major: entry (i, i - k) at `i * (bw + 1) + k`.
    pub band: Vec<f64>,
}

/// Reverse Cuthill-McKee ordering of the symmetric pattern of `triplets`.
pub fn rcm_order(n: usize, triplets: &Triplets<f64>) -> Vec<usize> {
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j, _) in triplets {
        if i != j {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    for a in adj.iter_mut() {
        a.sort_unstable();
        a.dedup();
    }
    let degree: Vec<usize> = adj.iter().map(|a| a.len()).collect();
    let mut visited = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&i| (degree[i], i));
    for &start in &by_degree {
        if visited[start] {
            continue;
        }
        visited[start] = true;
        let mut head = order.len();
        order.push(start);
        while head < order.len() {
            let node = order[head];
            head += 1;
            let mut next: Vec<usize> = adj[node].iter().cloned().filter(|&j| !visited[j]).collect();
            next.sort_by_key(|&j| (degree[j], j));
            for j in next {
                visited[j] = true;
                order.push(j);
            }
        }
    }
    order.reverse();
    order
}

impl Banded {
    /// Assemble `triplets` (duplicates summed) in the ordering `perm`.
    pub fn assemble(n: usize, triplets: &Triplets<f64>, perm: &[usize]) -> Self {
        Self::assemble_with_bandwidth(n, triplets, perm, 0)
    }

    /// As [`Banded::assemble`] with at least `min_bw` stored sub-diagonals.
    pub fn assemble_with_bandwidth(n: usize, triplets: &Triplets<f64>, perm: &[usize], min_bw: usize) -> Self {
        let mut iperm = vec![0; n];
        for (new, &old) in perm.iter().enumerate() {
            iperm[old] = new;
        }
        let bw = triplets
            .iter()
            .map(|&(i, j, _)| iperm[i].abs_diff(iperm[j]))
            .max()
            .unwrap_or(0)
            .max(min_bw);
        let mut band = vec![0.0; n * (bw + 1)];
        for &(i, j, v) in triplets {
            let (a, b) = (iperm[i], iperm[j]);
            if a >= b {
                band[a * (bw + 1) + (a - b)] += v;
            }
        }
        Banded { n, bw, perm: perm.to_vec(), iperm, band }
    }
}

/// Reference products and solve for the tests.
#[cfg(test)]
impl Banded {
    /// y += A x, both in the new ordering.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        let w = self.bw + 1;
        for i in 0..self.n {
            let row = &self.band[i * w..(i + 1) * w];
            let mut acc = row[0] * x[i];
            let xi = x[i];
            for k in 1..w.min(i + 1) {
                let j = i - k;
                acc += row[k] * x[j];
                y[j] += row[k] * xi;
            }
            y[i] += acc;
        }
    }

    /// y += A xa + B xb for two matrices of the same ordering and bandwidth.
    pub fn mul_add2(a: &Banded, xa: &[f64], b: &Banded, xb: &[f64], y: &mut [f64]) {
        assert!(a.bw == b.bw && a.n == b.n);
        let w = a.bw + 1;
        for i in 0..a.n {
            let ra = &a.band[i * w..(i + 1) * w];
            let rb = &b.band[i * w..(i + 1) * w];
            let (xai, xbi) = (xa[i], xb[i]);
            let mut acc = ra[0] * xai + rb[0] * xbi;
            for k in 1..w.min(i + 1) {
                let j = i - k;
                acc += ra[k] * xa[j] + rb[k] * xb[j];
                y[j] += ra[k] * xai + rb[k] * xbi;
            }
            y[i] += acc;
        }
    }

    /// Cholesky factorisation in place (A = L L^T).
    pub fn factorise(&mut self) -> Result<()> {
        crate::twisted::band_cholesky(self.n, self.bw, &mut self.band, "effective track matrix")
    }

    /// Solve L L^T x = b in place (new ordering), after [`Banded::factorise`].
    pub fn solve(&self, b: &mut [f64]) {
        let w = self.bw + 1;
        for i in 0..self.n {
            let row = &self.band[i * w..(i + 1) * w];
            let mut s = b[i];
            for k in (1..w.min(i + 1)).rev() {
                s -= row[k] * b[i - k];
            }
            b[i] = s / self.band[i * w];
        }
        for i in (0..self.n).rev() {
            let mut s = b[i];
            for k in (1..w.min(self.n - i)).rev() {
                s -= self.band[(i + k) * w + k] * b[i + k];
            }
            b[i] = s / self.band[i * w];
        }
    }
}

/// What a time step needs that depends on time only (the wheel positions),
/// not on the state: the element and shape functions under each wheel, the
/// contact parameters from the contact table, the roughness under each wheel,
/// the contact flexibility `A = W + H` and the track's displacement per unit
/// wheel force `g_j = Z N_j`.  Shared (read-only) with the look-ahead thread.
#[derive(Debug)]
struct Kinematics {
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
    wheel_start: Vec<f64>,
    table: ContactTable,
    rail_profile: UniformProfile,
    wheel_profiles: Vec<UniformProfile>,
    /// Banded index of each global track dof.
    iperm: Vec<usize>,
    /// Column index in `z_cols` of each global track dof (usize::MAX: none).
    col_of_dof: Vec<usize>,
    /// Each column of the inverse effective track matrix is stored, in the
    /// banded row ordering, only over the row range where it is not negligible
    /// (|Z| > 1e-17 max|Z| of the column): the inverse of the mass-dominated
    /// effective matrix decays within a few metres.  Column c: rows z_lo[c]..
    /// at z_off[c]..z_off[c+1] of z_cols.
    z_lo: Vec<usize>,
    z_off: Vec<usize>,
    z_cols: Vec<f64>,
    /// Widest union of the stored ranges of one element's four columns.
    g_width: usize,
    /// W = O Vinv O^T: vehicle compliance at the contacts and bump stops,
    /// row-major n_l x n_l.
    w: Vec<f64>,
}

/// The time-only data of one step (see [`Kinematics`]).
#[derive(Debug, Default)]
struct StepKinematics {
    wheel_dofs: Vec<[usize; 4]>,
    wheel_n: Vec<[f64; 4]>,
    /// C_H cos^2.5 of the contact angle per wheel.
    wheel_ch: Vec<f64>,
    /// Rail plus wheel roughness under each wheel, m.
    roughness: Vec<f64>,
    /// A = W + H, row-major n_l x n_l.
    amat: Vec<f64>,
    /// g_j per wheel (banded ordering): rows g_lo[j].. (g_len[j] of them) at
    /// j * g_width.
    g: Vec<f64>,
    g_lo: Vec<usize>,
    g_len: Vec<usize>,
    /// Set if a wheel is off the rail at this step.
    error: Option<RailvibError>,
}

impl StepKinematics {
    fn new(kin: &Kinematics) -> Self {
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
    /// Fill `sk` for the state after step `step` (time `step * dt`).  Not
    /// inlined: the one copy of this code serves both threads, so the results
    /// do not depend on which thread computed them.
    #[inline(never)]
    fn compute(&self, step: usize, sk: &mut StepKinematics) {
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

/// Slots of the look-ahead ring (steps computed ahead of the stepping loop).
const LOOK_AHEAD: usize = 8;

/// Columns of the inverse effective track matrix solved at a time in
/// [`Simulation::new`] (bounds that dense block to n_t x 256 values).
const INVERSE_BLOCK: usize = 256;

/// Record blocks staged by the stepping loop for the look-ahead thread.
const RECORD_BLOCKS: usize = 4;

/// Ring of [`StepKinematics`] filled by the look-ahead thread: step k (0-based
/// within one `advance` call) lives in slot k % LOOK_AHEAD; `produced` and
/// `consumed` count the steps filled and used.  In the other direction, a ring
/// of record blocks ([`Records::BLOCK`] rows each) filled by the stepping loop
/// and moved to the histories by the look-ahead thread: block b in
/// `record_blocks[b % RECORD_BLOCKS]`; `rows_filled` counts the rows
/// published (a whole block at a time, and the partial last block when the
/// loop ends), `blocks_drained` the blocks moved.
struct LookAhead {
    slots: Vec<Mutex<StepKinematics>>,
    produced: AtomicUsize,
    consumed: AtomicUsize,
    record_blocks: Vec<Mutex<Vec<f64>>>,
    rows_filled: AtomicUsize,
    blocks_drained: AtomicUsize,
    /// Set by the stepping loop when it stops (done or failed); every block
    /// filled by then is drained.
    stop: AtomicBool,
    /// Set by the producer if it ends before filling every step.
    failed: AtomicBool,
}

impl LookAhead {
    fn new(kin: &Kinematics, block_len: usize) -> Self {
        LookAhead {
            slots: (0..LOOK_AHEAD).map(|_| Mutex::new(StepKinematics::new(kin))).collect(),
            produced: AtomicUsize::new(0),
            consumed: AtomicUsize::new(0),
            record_blocks: (0..RECORD_BLOCKS).map(|_| Mutex::new(vec![0.0; block_len])).collect(),
            rows_filled: AtomicUsize::new(0),
            blocks_drained: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            failed: AtomicBool::new(false),
        }
    }

    /// Blocks published so far (the last one possibly partial).
    fn blocks_filled(&self) -> usize {
        self.rows_filled.load(Ordering::Acquire).div_ceil(Records::BLOCK)
    }

    /// Move the published record blocks to `records`; returns whether there were any.
    fn drain(&self, records: &mut Records) -> bool {
        let drained = self.blocks_drained.load(Ordering::Relaxed);
        let rows_filled = self.rows_filled.load(Ordering::Acquire);
        let filled = rows_filled.div_ceil(Records::BLOCK);
        for b in drained..filled {
            let rows = (rows_filled - b * Records::BLOCK).min(Records::BLOCK);
            let block = self.record_blocks[b % RECORD_BLOCKS].lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            records.append_block(&block, rows);
            drop(block);
            self.blocks_drained.store(b + 1, Ordering::Release);
        }
        filled > drained
    }

    /// Fill steps `first .. first + n_steps` (absolute step numbers), moving
    /// record blocks to `records` while waiting; when the stepping loop stops,
    /// move the rest.
    fn produce(&self, kin: &Kinematics, first: usize, n_steps: usize, records: &mut Records) {
        struct FailFlag<'a>(&'a AtomicBool);
        impl Drop for FailFlag<'_> {
            fn drop(&mut self) {
                if std::thread::panicking() {
                    self.0.store(true, Ordering::Release);
                }
            }
        }
        let _guard = FailFlag(&self.failed);
        let mut k = 0;
        while !self.stop.load(Ordering::Acquire) {
            let drained = self.drain(records);
            if k < n_steps && k < self.consumed.load(Ordering::Acquire) + LOOK_AHEAD {
                {
                    let mut slot = self.slots[k % LOOK_AHEAD].lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    kin.compute(first + k, &mut slot);
                }
                k += 1;
                self.produced.store(k, Ordering::Release);
            } else if !drained {
                wait_until(|| {
                    self.stop.load(Ordering::Acquire)
                        || self.blocks_filled() > self.blocks_drained.load(Ordering::Relaxed)
                        || (k < n_steps && k < self.consumed.load(Ordering::Acquire) + LOOK_AHEAD)
                });
            }
        }
        self.drain(records);
    }
}

/// Spin briefly, then yield, until `ready()`.
#[inline]
fn wait_until(ready: impl Fn() -> bool) {
    let mut spins = 0u32;
    while !ready() {
        if spins < 1 << 10 {
            std::hint::spin_loop();
            spins += 1;
        } else {
            std::thread::yield_now();
        }
    }
}

/// The time-domain simulation: set up (static equilibrium) with [`Simulation::new`],
/// advance with [`Simulation::advance`].
pub struct Simulation {
    pub track: FeTrack,
    pub vehicle: VehicleModel,
    pub options: SimOptions,
    /// The per-step track solve (effective matrix in the banded ordering).
    free_step: TwistedStep,
    /// The time-only part of a step (shared with the look-ahead thread).
    kin: Arc<Kinematics>,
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
    contact_factor: ContactFactor,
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

fn newmark_constants(dt: f64, beta: f64, gamma: f64) -> [f64; 6] {
    [
        1.0 / (beta * dt * dt),
        gamma / (beta * dt),
        1.0 / (beta * dt),
        1.0 / (2.0 * beta) - 1.0,
        gamma / beta - 1.0,
        0.5 * dt * (gamma / beta - 2.0),
    ]
}

impl Simulation {
    pub fn new(
        track: FeTrack,
        vehicle: VehicleModel,
        table: ContactTable,
        rail_profile: UniformProfile,
        wheel_profiles: Vec<UniformProfile>,
        options: SimOptions,
    ) -> Result<Self> {
        let o = &options;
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
        let n_w = vehicle.n_wheels();
        if o.contact_damping.len() != n_w {
            return Err(RailvibError::invalid("contact_damping", o.contact_damping.len(), &format!("must have one value per wheel ({n_w})")));
        }
        for &c in &o.contact_damping {
            require_non_negative("contact_damping", c)?;
        }
        if !(wheel_profiles.is_empty() || wheel_profiles.len() == n_w) {
            return Err(RailvibError::invalid("wheel_profiles", wheel_profiles.len(), &format!("must be empty or one per wheel ({n_w})")));
        }
        for p in wheel_profiles.iter().chain(std::iter::once(&rail_profile)) {
            if !p.values.is_empty() {
                require_positive("profile spacing", p.spacing)?;
                if p.values.iter().any(|v| !v.is_finite()) {
                    return Err(RailvibError::invalid("roughness profile", "non-finite", "values must be finite"));
                }
            }
        }
        // Wheels on the rail at the start.
        let length = track.length();
        let wheel_start: Vec<f64> = vehicle.wheel_offset.iter().map(|off| o.front_position + off).collect();
        for (i, &x) in wheel_start.iter().enumerate() {
            if !(0.0..=length).contains(&x) {
                return Err(RailvibError::invalid(
                    "wheel position",
                    x,
                    &format!("wheel {i} is not on the rail at t = 0 (rail from 0 to {length} m)"),
                ));
            }
        }
        let rail_out = o
            .rail_output_x
            .iter()
            .map(|&x| track.rail_point(x))
            .collect::<Result<Vec<Vec<(usize, f64)>>>>()
            .map_err(|_| RailvibError::invalid("rail_output_x", format!("{:?}", o.rail_output_x), &format!("must lie on the rail, in [0, {length}] m")))?;

        // --- Static equilibrium ------------------------------------------------
        let n_t = track.structure.n_dofs;
        let (_, loads) = vehicle.static_state(&vec![0.0; n_w])?;
        for (i, &f) in loads.iter().enumerate() {
            if !(f > 0.0) {
                return Err(RailvibError::invalid("static wheel load", f, &format!("wheel {i}: must be > 0")));
            }
        }
        let k_trip = track.structure.stiffness_triplets();
        let k_t = to_sparse(n_t, &k_trip)?;
        let k_llt = k_t
            .sp_cholesky(Side::Lower)
            .map_err(|e| RailvibError::Singular(format!("static track stiffness: {e:?}")))?;
        let mut u0 = Mat::<f64>::zeros(n_t, 1);
        for (i, &x) in wheel_start.iter().enumerate() {
            for (d, nv) in track.rail_point(x)? {
                u0[(d, 0)] += nv * loads[i];
            }
        }
        k_llt.solve_in_place(u0.as_mut());
        let u: Vec<f64> = (0..n_t).map(|i| u0[(i, 0)]).collect();
        let mut z_wheel = vec![0.0; n_w];
        let mut delta0 = vec![0.0; n_w];
        for i in 0..n_w {
            let x = wheel_start[i];
            let cp = table.lookup(x, o.lateral_offset);
            let c = cp.c_h * cp.contact_angle.cos().powf(2.5);
            let w_r: f64 = track.rail_point(x)?.iter().map(|&(d, nv)| nv * u[d]).sum();
            let r = rail_profile.value(x) + wheel_profiles.get(i).map_or(0.0, |p| p.periodic_value(0.0));
            delta0[i] = (loads[i] / c).powf(2.0 / 3.0);
            z_wheel[i] = w_r + r + delta0[i];
        }
        // Wheel modes: static modal displacement q = -phi F / k_n (the contact
        // force pushes the wheel up); the wheelset bounce takes the rest of the
        // contact-point displacement.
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
        let static_bump_compression: Vec<f64> =
            vehicle.bump_stops.iter().map(|b| crate::vehicle::compression(&b.coeffs, z.as_slice())).collect();

        // --- dt check ------------------------------------------------------------
        let mut f_check = o.max_frequency;
        for i in 0..n_w {
            let cp = table.lookup(wheel_start[i], o.lateral_offset);
            let c = cp.c_h * cp.contact_angle.cos().powf(2.5);
            let k_h = 1.5 * c * delta0[i].sqrt();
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

        // --- Effective matrices ----------------------------------------------------
        let [a0, a1, ..] = newmark_constants(o.dt, o.beta, o.gamma);
        let model = DampingModel::Viscous { reference_angular_frequency: 2.0 * std::f64::consts::PI * o.damping_reference_frequency };
        let m_trip = track.structure.mass_triplets();
        let c_trip = track.structure.damping_triplets(model);
        let mut eff: Triplets<f64> = k_trip.clone();
        eff.extend(m_trip.iter().map(|&(i, j, m)| (i, j, a0 * m)));
        eff.extend(c_trip.iter().map(|&(i, j, c)| (i, j, a1 * c)));
        let eff_sparse = to_sparse(n_t, &eff)?;
        let llt = eff_sparse
            .sp_cholesky(Side::Lower)
            .map_err(|e| RailvibError::Singular(format!("effective track matrix: {e:?}")))?;
        let perm = rcm_order(n_t, &eff);
        let eff_b = Banded::assemble(n_t, &eff, &perm);
        let mass_b = Banded::assemble_with_bandwidth(n_t, &m_trip, &perm, eff_b.bw);
        // From here on track dofs of the state are in the banded ordering.
        let u: Vec<f64> = eff_b.perm.iter().map(|&i| u[i]).collect();
        let rail_out: Vec<Vec<(usize, f64)>> = rail_out
            .into_iter()
            .map(|pt| pt.into_iter().map(|(d, nv)| (eff_b.iperm[d], nv)).collect())
            .collect();
        let damp_b = Banded::assemble_with_bandwidth(n_t, &c_trip, &perm, eff_b.bw);
        let free_step = TwistedStep::new(n_t, eff_b.bw, &mass_b.band, &damp_b.band, &eff_b.band)?;
        // Columns of the inverse for every dof a wheel can load.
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
        // Solved INVERSE_BLOCK columns at a time (the whole n_t x n_cols
        // inverse would grow as the square of the track length) and kept
        // only where they are not negligible.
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
            llt.solve_in_place(zm.as_mut().subcols_mut(0, nb));
            for j in 0..nb {
                let col: Vec<f64> = eff_b.perm.iter().map(|&r| zm[(r, j)]).collect();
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
        // Widest union of the stored ranges of one element's four columns (g_j).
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

        let n_v = vehicle.n_dofs;
        let m_v = vehicle.mass.clone();
        let c_v = vehicle.damping.clone();
        let mut k_v_eff = vehicle.stiffness.clone() + &c_v * a1;
        for i in 0..n_v {
            k_v_eff[(i, i)] += a0 * m_v[i];
        }
        let v_inv = k_v_eff
            .try_inverse()
            .ok_or_else(|| RailvibError::Singular("effective vehicle matrix".into()))?;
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

        // Support springs: sleeper dof, base dof (invert node, usize::MAX for
        // rigid ground), stiffness, dashpot (the viscous model of the engine).
        let support: Vec<(usize, usize, f64, f64)> = track
            .sleeper_dof
            .iter()
            .zip(&track.support_base_dof)
            .map(|(&d, base)| {
                let p = &track.params;
                let c = p.support_dashpot + p.support_loss_factor * p.support_stiffness / (2.0 * std::f64::consts::PI * o.damping_reference_frequency);
                (eff_b.iperm[d], base.map_or(usize::MAX, |b| eff_b.iperm[b]), p.support_stiffness, c)
            })
            .collect();

        let mut lambda = loads.clone();
        lambda.extend(std::iter::repeat(0.0).take(n_b));
        let kin = Kinematics {
            n_w,
            n_l: n_lambda,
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
            iperm: eff_b.iperm.clone(),
            col_of_dof,
            z_lo,
            z_off,
            z_cols,
            g_width,
            w: (0..n_lambda * n_lambda).map(|k| w[(k / n_lambda, k % n_lambda)]).collect(),
        };
        let serial_step = StepKinematics::new(&kin);
        let newton_force_tolerance = options.newton_tolerance * loads.iter().cloned().fold(0.0, f64::max);
        let mut options = options;
        if options.threads == 0 {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            options.threads = if cores >= 2 { 2 } else { 1 };
        }
        let mut sim = Simulation {
            free_step,
            kin: Arc::new(kin),
            serial_step,
            v_inv,
            q,
            m_v,
            c_v,
            n_lambda,
            static_wheel_loads: loads,
            static_bump_compression,
            newton_force_tolerance,
            support,
            rail_out,
            step: 0,
            u,
            v: vec![0.0; n_t],
            a: vec![0.0; n_t],
            z,
            zd: DVector::zeros(n_v),
            zdd: DVector::zeros(n_v),
            lambda,
            delta_prev: delta0.clone(),
            delta: delta0,
            last_iterations: 0,
            u_new: vec![0.0; n_t],
            jac: vec![0.0; n_lambda * n_lambda],
            contact_factor: ContactFactor::new(n_lambda),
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
        let (n_w, n_v) = (sim.vehicle.n_wheels(), sim.vehicle.n_dofs);
        sim.records = Records {
            contact_force: History::new(n_w),
            penetration: History::new(n_w),
            bump_stop_force: History::new(sim.n_lambda - n_w),
            sleeper_force: History::new(sim.support.len()),
            rail_displacement: History::new(sim.rail_out.len()),
            rail_velocity: History::new(sim.rail_out.len()),
            vehicle_acceleration: History::new(n_v),
            vehicle_displacement: History::new(n_v),
            ..Records::default()
        };
        sim.staging = vec![0.0; Records::BLOCK * sim.records.width()];
        sim.reserve_records(1)?;
        sim.record();
        sim.flush_records();
        Ok(sim)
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
                if !dense_solve(&mut self.jac, &mut self.res, n_l) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track_fe::TrackParams;
    use crate::vehicle::CarParams;

    fn track(length: f64) -> FeTrack {
        FeTrack::new(TrackParams {
            rail_bending_stiffness: 2.06e11 * 1.602e-5,
            rail_mass_per_length: 7800.0 * 5490e-6,
            rail_loss_factor: 0.2,
            pad_stiffness: f64::INFINITY,
            pad_loss_factor: 0.0,
            pad_dashpot: 0.0,
            sleeper_mass: 70.0,
            support_stiffness: 7e7,
            support_loss_factor: 1.2,
            support_dashpot: 0.0,
            sleeper_spacing: 1.016,
            element_length: 0.508,
            length,
            invert: None,
        })
        .unwrap()
    }

    pub(super) fn car_params() -> CarParams {
        car()
    }

    pub(super) fn options_for(speed: f64) -> SimOptions {
        options(speed)
    }

    fn car() -> CarParams {
        crate::vehicle::tests::car(-8.0)
    }

    fn table() -> ContactTable {
        ContactTable {
            offsets: vec![0.0],
            positions: vec![0.0],
            c_h: vec![1.0e11],
            rolling_radius: vec![0.35],
            contact_angle: vec![0.0],
        }
    }

    fn options(speed: f64) -> SimOptions {
        SimOptions {
            speed,
            dt: 2e-4,
            beta: 0.25,
            gamma: 0.5,
            damping_reference_frequency: 63.0,
            front_position: 20.0,
            contact_damping: vec![0.0; 4],
            lateral_offset: 0.0,
            newton_tolerance: 1e-10,
            max_newton_iterations: 50,
            output_every: 1,
            rail_output_x: vec![15.0],
            max_frequency: 250.0,
            min_steps_per_period: 10.0,
            constant_loads: false,
            threads: 1,
        }
    }

    #[test]
    fn contact_table_lookup_is_bilinear() {
        let t = ContactTable {
            offsets: vec![-0.01, 0.01],
            positions: vec![0.0, 10.0],
            c_h: vec![1.0, 2.0, 3.0, 4.0],
            rolling_radius: vec![0.35; 4],
            contact_angle: vec![0.0; 4],
        };
        t.validate().unwrap();
        let c = t.lookup(5.0, 0.0).c_h;
        assert!((c - 2.5).abs() < 1e-12, "{c}");
        assert!((t.lookup(-3.0, -1.0).c_h - 1.0).abs() < 1e-12);
        assert!((t.lookup(10.0, 0.005).c_h - 3.75).abs() < 1e-12);
    }

    #[test]
    fn resting_train_stays_in_static_equilibrium() {
        let v = VehicleModel::new(&[car()]).unwrap();
        let mut sim = Simulation::new(track(30.48), v, table(), UniformProfile::default(), vec![], options(0.0)).unwrap();
        sim.advance(200).unwrap();
        let n_w = 4;
        let cf = &sim.records.contact_force;
        let last: Vec<f64> = (0..n_w).map(|w| cf.channel(w)[cf.len - 1]).collect();
        for (f, f0) in last.iter().zip(&sim.static_wheel_loads) {
            assert!((f - f0).abs() < 1e-6 * f0, "{f} vs {f0}");
        }
        let n_s = sim.track.sleeper_dof.len();
        let sf = &sim.records.sleeper_force;
        let total: f64 = (0..n_s).map(|s| sf.channel(s)[sf.len - 1]).sum();
        let weight = sim.vehicle.total_mass * crate::vehicle::GRAVITY;
        assert!((total - weight).abs() < 1e-6 * weight, "{total} vs {weight}");
    }

    #[test]
    fn coarse_dt_and_wheel_off_the_rail_are_rejected() {
        let v = VehicleModel::new(&[car()]).unwrap();
        let mut o = options(10.0);
        o.dt = 1e-2;
        let err = Simulation::new(track(30.48), v.clone(), table(), UniformProfile::default(), vec![], o).err().unwrap();
        assert!(err.to_string().starts_with("dt = "), "{err}");
        let mut o = options(10.0);
        o.front_position = 5.0;
        let err = Simulation::new(track(30.48), v, table(), UniformProfile::default(), vec![], o).err().unwrap();
        assert!(err.to_string().contains("wheel position"), "{err}");
    }

    #[test]
    fn moving_train_on_smooth_track_keeps_its_mean_load() {
        let v = VehicleModel::new(&[car()]).unwrap();
        let mut sim = Simulation::new(track(40.64), v, table(), UniformProfile::default(), vec![], options(10.0)).unwrap();
        sim.advance(4000).unwrap();
        let n = sim.records.n_records;
        let f0 = sim.static_wheel_loads[0];
        let mean: f64 = sim.records.contact_force.channel(0)[n / 2..n].iter().sum::<f64>() / (n - n / 2) as f64;
        assert!((mean - f0).abs() < 0.01 * f0, "{mean} vs {f0}");
    }
}

#[cfg(test)]
mod timing {
    use super::*;
    use crate::track_fe::TrackParams;

    #[test]
    #[ignore]
    fn time_components() {
        let track = FeTrack::new(TrackParams {
            rail_bending_stiffness: 2.06e11 * 1.602e-5, rail_mass_per_length: 42.8, rail_loss_factor: 0.2,
            pad_stiffness: f64::INFINITY, pad_loss_factor: 0.0, pad_dashpot: 0.0, sleeper_mass: 70.0,
            support_stiffness: 7e7, support_loss_factor: 1.2, support_dashpot: 0.0,
            sleeper_spacing: 1.016, element_length: 0.508, length: 152.0 * 1.016, invert: None,
        }).unwrap();
        let n = track.structure.n_dofs;
        let k = track.structure.stiffness_triplets();
        let m = track.structure.mass_triplets();
        let mut eff = k.clone();
        eff.extend(m.iter().map(|&(i, j, v)| (i, j, 1e8 * v)));
        let llt = to_sparse(n, &eff).unwrap().sp_cholesky(Side::Lower).unwrap();
        let ms = to_sparse(n, &m).unwrap();
        let mut rhs = Mat::<f64>::zeros(n, 1);
        let x = vec![1.0; n];
        let t = std::time::Instant::now();
        for _ in 0..10000 {
            for i in 0..n { rhs[(i, 0)] = 1.0; }
            llt.solve_in_place(rhs.as_mut());
        }
        eprintln!("solve: {:.2} us", t.elapsed().as_secs_f64() * 100.0);
        let mut y = vec![0.0; n];
        let t = std::time::Instant::now();
        for _ in 0..10000 {
            y.iter_mut().for_each(|v| *v = 0.0);
            spmv_add(&ms, &x, &mut y);
        }
        eprintln!("spmv: {:.2} us", t.elapsed().as_secs_f64() * 100.0);
        let perm = rcm_order(n, &eff);
        let mut b = Banded::assemble(n, &eff, &perm);
        b.factorise().unwrap();
        let mut w = vec![1.0; n];
        let t = std::time::Instant::now();
        for _ in 0..10000 {
            w.iter_mut().for_each(|v| *v = 1.0);
            b.solve(&mut w);
        }
        eprintln!("banded solve: {:.2} us (bw {})", t.elapsed().as_secs_f64() * 100.0, b.bw);
        let mb = Banded::assemble(n, &m, &perm);
        let t = std::time::Instant::now();
        for _ in 0..10000 {
            y.iter_mut().for_each(|v| *v = 0.0);
            mb.mul_add(&x, &mut y);
        }
        eprintln!("banded mul: {:.2} us", t.elapsed().as_secs_f64() * 100.0);
    }

    /// Per-step time of the thesis-size case (3 cars, 153 sleepers, rough rail):
    /// `cargo test --release -- --ignored steps_per_second --nocapture`.
    #[test]
    #[ignore]
    fn steps_per_second() {
        let track = FeTrack::new(TrackParams {
            rail_bending_stiffness: 2.06e11 * 1.602e-5, rail_mass_per_length: 42.8, rail_loss_factor: 0.2,
            pad_stiffness: f64::INFINITY, pad_loss_factor: 0.0, pad_dashpot: 0.0, sleeper_mass: 70.0,
            support_stiffness: 7e7, support_loss_factor: 1.2, support_dashpot: 0.0,
            sleeper_spacing: 1.016, element_length: 0.508, length: 152.0 * 1.016, invert: None,
        }).unwrap();
        let cars: Vec<crate::vehicle::CarParams> = (0..3).map(|c| {
            let mut p = super::tests::car_params();
            p.centre_offset = -8.0 - 16.0 * c as f64;
            p
        }).collect();
        let v = VehicleModel::new(&cars).unwrap();
        let n_w = v.n_wheels();
        let values: Vec<f64> = (0..40000).map(|i| 1e-5 * ((i as f64 * 0.37).sin() + 0.3 * (i as f64 * 2.1).sin())).collect();
        let profile = UniformProfile { start: 0.0, spacing: 0.005, values };
        let mut o = super::tests::options_for(13.9);
        o.dt = 1e-4;
        o.front_position = 58.0;
        o.contact_damping = vec![0.0; n_w];
        o.newton_tolerance = 1e-8;
        if let Ok(e) = std::env::var("RAILVIB_OUTPUT_EVERY") { o.output_every = e.parse().unwrap(); }
        if let Ok(e) = std::env::var("RAILVIB_THREADS") { o.threads = e.parse().unwrap(); }
        let table = ContactTable { offsets: vec![0.0], positions: vec![0.0], c_h: vec![1.0e11], rolling_radius: vec![0.35], contact_angle: vec![0.0] };
        let mut sim = Simulation::new(track, v, table, profile, vec![], o).unwrap();
        let n = 30000;
        let t = std::time::Instant::now();
        sim.advance(n).unwrap();
        eprintln!("{:.2} us per step (n {}, bw {}, z entries {})", t.elapsed().as_secs_f64() * 1e6 / n as f64, sim.track.structure.n_dofs, sim.free_step.bandwidth(), sim.kin.z_cols.len());
    }

    #[test]
    fn contact_factor_solves_the_newton_system() {
        // (I + D A) x = r with a wheel out of contact (D = 0) and an SPD A.
        let n = 4;
        let a: Vec<f64> = (0..n * n).map(|k| { let (i, j) = (k / n, k % n); if i == j { 2.0e-9 } else { 0.4e-9 / (1.0 + (i as f64 - j as f64).abs()) } }).collect();
        let deriv = [3.0e9, 0.0, 1.5e9, 2.5e9];
        let r0 = [100.0, -20.0, 35.0, -5.0];
        let mut f = ContactFactor::new(n);
        assert!(f.factorise(&a, &deriv));
        let mut x = r0;
        f.solve(&a, &mut x);
        for i in 0..n {
            let lhs: f64 = x[i] + deriv[i] * (0..n).map(|j| a[i * n + j] * x[j]).sum::<f64>();
            assert!((lhs - r0[i]).abs() <= 1e-12 * r0[i].abs().max(1.0), "row {i}: {lhs} vs {}", r0[i]);
        }
        assert!(f.same_set(&[1.0, 0.0, 2.0, 3.0]) && !f.same_set(&[1.0, 1.0, 2.0, 3.0]));
        // Not positive definite: refused, and no chord reuse afterwards.
        let bad: Vec<f64> = a.iter().map(|v| -v).collect();
        assert!(!f.factorise(&bad, &[1.0e9; 4]));
        assert!(!f.same_set(&[1.0e9; 4]));
    }

    #[test]
    fn banded_solve_and_product_agree_with_faer() {
        // A track with pad springs and a joint (dofs appended at the end, so the
        // natural ordering is not banded): RCM + band Cholesky = faer's sparse solve.
        let track = FeTrack::with_joint(TrackParams {
            rail_bending_stiffness: 3.3e6, rail_mass_per_length: 42.8, rail_loss_factor: 0.2,
            pad_stiffness: 3e8, pad_loss_factor: 0.1, pad_dashpot: 0.0, sleeper_mass: 70.0,
            support_stiffness: 7e7, support_loss_factor: 1.2, support_dashpot: 0.0,
            sleeper_spacing: 1.016, element_length: 0.254, length: 20.32, invert: None,
        }, Some(crate::track_fe::RailJointParams {
            position: 10.414, gap: 0.003, clamp_bending_stiffness: 4.6e5, clamp_mass_per_length: 30.0,
            clamp_length: 0.6, bolt_stiffness: 1e9,
        })).unwrap();
        let n = track.structure.n_dofs;
        let mut eff = track.structure.stiffness_triplets();
        eff.extend(track.structure.mass_triplets().iter().map(|&(i, j, v)| (i, j, 4e8 * v)));
        let perm = rcm_order(n, &eff);
        let mut b = Banded::assemble(n, &eff, &perm);
        assert!(b.bw < 12, "bandwidth {}", b.bw);
        let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        // Product.
        let a = to_sparse(n, &eff).unwrap();
        let mut y_ref = vec![0.0; n];
        spmv_add(&a, &x, &mut y_ref);
        let xp: Vec<f64> = perm.iter().map(|&i| x[i]).collect();
        let mut yp = vec![0.0; n];
        b.mul_add(&xp, &mut yp);
        for (k, &i) in perm.iter().enumerate() {
            assert!((yp[k] - y_ref[i]).abs() <= 1e-9 * y_ref.iter().fold(0.0f64, |m, v| m.max(v.abs())));
        }
        // The fused per-step kernel (product + both sweeps) = mul_add2 + solve,
        // for this bandwidth, for bandwidth 3 (rigid pads) and for the general path.
        let check_fused = |eff: &Triplets<f64>, m: &Triplets<f64>, c: &Triplets<f64>, n: usize, force_general: bool| {
            let perm = rcm_order(n, eff);
            let mut e = Banded::assemble(n, eff, &perm);
            let mb = Banded::assemble_with_bandwidth(n, m, &perm, e.bw);
            let cb = Banded::assemble_with_bandwidth(n, c, &perm, e.bw);
            let mut fs = TwistedStep::new(n, e.bw, &mb.band, &cb.band, &e.band).unwrap();
            e.factorise().unwrap();
            let k = [4e8, 2e4, 4e4, 1.0, 1.0, 0.0];
            let u: Vec<f64> = (0..n).map(|i| 1e-4 * (((i * 31) % 17) as f64 - 8.0)).collect();
            let v: Vec<f64> = (0..n).map(|i| 1e-2 * (((i * 7) % 5) as f64 - 2.0)).collect();
            let a: Vec<f64> = (0..n).map(|i| ((i * 3) % 11) as f64 - 5.0).collect();
            let h1: Vec<f64> = (0..n).map(|i| k[0] * u[i] + k[2] * v[i] + k[3] * a[i]).collect();
            let h2: Vec<f64> = (0..n).map(|i| k[1] * u[i] + k[4] * v[i] + k[5] * a[i]).collect();
            let mut r = vec![0.0; n];
            Banded::mul_add2(&mb, &h1, &cb, &h2, &mut r);
            e.solve(&mut r);
            for fused in [false, true] {
                let mut out = vec![0.0; n];
                match (force_general, fused) {
                    (true, _) => fs.run_general::<false>(k, &u, &v, &a, &mut out),
                    (false, false) => fs.run::<false>(k, &u, &v, &a, &mut out),
                    (false, true) => fs.run::<true>(k, &u, &v, &a, &mut out),
                }
                let scale = r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for (x, y) in out.iter().zip(&r) {
                    assert!((x - y).abs() <= 1e-12 * scale, "bw {}: {x} vs {y}", e.bw);
                }
            }
            e.bw
        };
        let m_trip = track.structure.mass_triplets();
        let c_trip = track.structure.damping_triplets(crate::fe::DampingModel::Viscous { reference_angular_frequency: 400.0 });
        check_fused(&eff, &m_trip, &c_trip, n, false);
        check_fused(&eff, &m_trip, &c_trip, n, true);
        let plain = FeTrack::new(TrackParams {
            rail_bending_stiffness: 3.3e6, rail_mass_per_length: 42.8, rail_loss_factor: 0.2,
            pad_stiffness: f64::INFINITY, pad_loss_factor: 0.0, pad_dashpot: 0.0, sleeper_mass: 70.0,
            support_stiffness: 7e7, support_loss_factor: 1.2, support_dashpot: 0.0,
            sleeper_spacing: 1.016, element_length: 0.254, length: 20.32, invert: None,
        }).unwrap();
        let np_ = plain.structure.n_dofs;
        let mut eff_p = plain.structure.stiffness_triplets();
        let m_p = plain.structure.mass_triplets();
        eff_p.extend(m_p.iter().map(|&(i, j, v)| (i, j, 4e8 * v)));
        let c_p = plain.structure.damping_triplets(crate::fe::DampingModel::Viscous { reference_angular_frequency: 400.0 });
        assert_eq!(check_fused(&eff_p, &m_p, &c_p, np_, false), 3);
        // Solve.
        b.factorise().unwrap();
        let llt = a.sp_cholesky(Side::Lower).unwrap();
        let mut r = Mat::<f64>::zeros(n, 1);
        for i in 0..n { r[(i, 0)] = x[i]; }
        llt.solve_in_place(r.as_mut());
        let mut sp = xp.clone();
        b.solve(&mut sp);
        let scale = (0..n).fold(0.0f64, |m, i| m.max(r[(i, 0)].abs()));
        for (k, &i) in perm.iter().enumerate() {
            assert!((sp[k] - r[(i, 0)]).abs() <= 1e-10 * scale, "{} vs {}", sp[k], r[(i, 0)]);
        }
    }
}
