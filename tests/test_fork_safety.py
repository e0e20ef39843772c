"""The Rust core keeps working in a process forked after it ran in parallel
(multiprocessing's "fork" start method, the Linux default before Python 3.14):
rayon's global pool cannot be used in such a child, so the core must not use it."""

import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from railvib import presets, track
from railvib.ground import bem25d, ground

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="fork start method")

F = np.array([10.0, 20.0])


def _parallel_work():
    """A 2.5D BE solve (rayon over (f, k)) and an FE track receptance (rayon over f)."""
    model = bem25d.halfspace(ground("soft"), 1.0, 30.0)
    be = model.transfer_receptance(F, [0.0, 3.0], [4.0, 6.0])
    fe = track.fe_receptance(presets.convurt_track(), F)
    return be, fe


def test_core_runs_in_a_child_forked_after_parallel_work():
    parent = _parallel_work()  # starts whatever threads the core uses, in this process
    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
    try:
        child = pool.submit(_parallel_work).result(timeout=60)  # a hang fails here (the child answers in about 1 s)
    finally:
        for process in list(getattr(pool, "_processes", {}).values()):
            process.kill()
        pool.shutdown(wait=False, cancel_futures=True)
    for a, b in zip(parent, child):
        np.testing.assert_allclose(np.asarray(b.receptance if hasattr(b, "receptance") else b),
                                   np.asarray(a.receptance if hasattr(a, "receptance") else a), rtol=1e-12)
