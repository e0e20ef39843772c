//! The look-ahead ring between the stepping loop and the thread that
//! computes the time-only part of the steps ahead (and moves the records).

use super::kinematics::{Kinematics, StepKinematics};
use super::records::Records;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// Slots of the look-ahead ring (steps computed ahead of the stepping loop).
pub(super) const LOOK_AHEAD: usize = 8;

/// Record blocks staged by the stepping loop for the look-ahead thread.
pub(super) const RECORD_BLOCKS: usize = 4;

/// Ring of [`StepKinematics`] filled by the look-ahead thread: step k (0-based
/// within one `advance` call) lives in slot k % LOOK_AHEAD; `produced` and
/// `consumed` count the steps filled and used.  In the other direction, a ring
/// of record blocks ([`Records::BLOCK`] rows each) filled by the stepping loop
/// and moved to the histories by the look-ahead thread: block b in
/// `record_blocks[b % RECORD_BLOCKS]`; `rows_filled` counts the rows
/// published (a whole block at a time, and the partial last block when the
/// loop ends), `blocks_drained` the blocks moved.
pub(super) struct LookAhead {
    pub(super) slots: Vec<Mutex<StepKinematics>>,
    pub(super) produced: AtomicUsize,
    pub(super) consumed: AtomicUsize,
    pub(super) record_blocks: Vec<Mutex<Vec<f64>>>,
    pub(super) rows_filled: AtomicUsize,
    pub(super) blocks_drained: AtomicUsize,
    /// Set by the stepping loop when it stops (done or failed); every block
    /// filled by then is drained.
    pub(super) stop: AtomicBool,
    /// Set by the producer if it ends before filling every step.
    pub(super) failed: AtomicBool,
}

impl LookAhead {
    pub(super) fn new(kin: &Kinematics, block_len: usize) -> Self {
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
    pub(super) fn blocks_filled(&self) -> usize {
        self.rows_filled.load(Ordering::Acquire).div_ceil(Records::BLOCK)
    }

    /// Move the published record blocks to `records`; returns whether there were any.
    pub(super) fn drain(&self, records: &mut Records) -> bool {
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
    pub(super) fn produce(&self, kin: &Kinematics, first: usize, n_steps: usize, records: &mut Records) {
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
pub(super) fn wait_until(ready: impl Fn() -> bool) {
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
