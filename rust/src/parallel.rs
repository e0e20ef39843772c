//! Thread pools that survive `fork()`.
//!
//! rayon's global pool is created once per process.  A process forked after it
//! started (Python's `multiprocessing` "fork" start method, the default on Linux
//! before Python 3.14, and so `ProcessPoolExecutor()`) inherits the pool's
//! bookkeeping but none of its threads, and its first parallel call waits
//! forever.  The loops of this crate that spread work over frequencies or
//! wavenumbers therefore run on a pool of their own, built for the call (a few
//! tens of microseconds against calls that take milliseconds to minutes), and
//! nothing uses the global pool: faer's global parallelism is set to
//! sequential when the Python module loads (each solve inside those loops is
//! sequential anyway).

use crate::error::{RailvibError, Result};

/// Run `op` on a new pool of one thread per core; rayon's parallel iterators
/// inside `op` use that pool.
pub fn install<R: Send>(op: impl FnOnce() -> R + Send) -> Result<R> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("railvib-{i}"))
        .build()
        .map_err(|e| RailvibError::System(format!("could not start {threads} worker threads: {e}")))?;
    Ok(pool.install(op))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    #[test]
    fn work_runs_on_the_calls_own_pool() {
        let names: Vec<String> = install(|| {
            (0..64)
                .into_par_iter()
                .map(|_| std::thread::current().name().unwrap_or("").to_string())
                .collect()
        })
        .expect("pool");
        assert!(names.iter().all(|n| n.starts_with("railvib-")), "{names:?}");
        let sum: u64 = install(|| (1..=1000u64).into_par_iter().sum()).expect("pool");
        assert_eq!(sum, 500_500);
    }
}
