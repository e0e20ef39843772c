//! The recorded time histories of a simulation, stored channel-major.

use crate::error::{RailvibError, Result};
use crate::memory;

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
    pub(super) fn reserve(&mut self, n: usize, touch: bool) -> Result<()> {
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
