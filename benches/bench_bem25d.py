"""Benchmark of the 2.5D BE ground solver (issue 6): the thesis workloads.

Workloads (thesis 4.2): half-space 161 nodes / 80 elements (0.6 m elements,
48 m surface) and two-layer 483 nodes / 240 elements (here: surface +
interface lines of 161 nodes each, the interface nodes shared by both
sub-domains); 97 log-spaced frequencies 1-250 Hz; 512 wavenumbers over
+-10 rad/m (solved for k >= 0 only: 257 values, the +-k symmetry).

Measured on a subset (every n-th frequency and wavenumber, stated in the JSON)
and extrapolated linearly in the number of (f, k) pairs.  The LU speed of faer
(sequential) is compared with numpy's LAPACK zgesv on a matrix of the same size
in the same run, with LAPACK's default threads and with one thread (best of 5).  Output: JSON on stdout (and to the path given as argv[1]).

The machine may be shared: each case also reports the process CPU time of
its subset (all threads) and the load average (`os.getloadavg`) before and
after, and the extrapolation from the CPU time to 2 cores
(`extrapolated_full_cpu_s_on_2_cores`, the wall time an unloaded 2-core
machine would take).

Run: PYTHONPATH=... python3 benches/bench_bem25d.py [out.json] [halfspace]
("halfspace": the half-space case only)
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from _common import emit, lu_flops  # noqa: E402  (benches/_common.py)

from railvib import _core
from railvib.ground import ground
from railvib.ground import bem25d


def lapack_time(n, repeats=3):
    rng = np.random.default_rng(1)
    a = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    b = rng.standard_normal((n, 1)) + 1j * rng.standard_normal((n, 1))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.linalg.solve(a, b)
        best = min(best, time.perf_counter() - t0)
    return best


def lapack_time_single_thread(n, repeats=5):
    """zgesv with LAPACK/BLAS limited to one thread (a fresh interpreter: the
    thread count is fixed when numpy loads its BLAS), the fair comparison for
    faer's sequential LU (the solver runs one (f, k) pair per core)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    code = ("import sys, time, numpy as np\n"
            f"n, r = {n}, {repeats}\n"
            "g = np.random.default_rng(1)\n"
            "a = g.standard_normal((n, n)) + 1j * g.standard_normal((n, n))\n"
            "b = g.standard_normal((n, 1)) + 1j * g.standard_normal((n, 1))\n"
            "best = 1e300\n"
            "for _ in range(r):\n"
            "    t0 = time.perf_counter(); np.linalg.solve(a, b); best = min(best, time.perf_counter() - t0)\n"
            "print(best)\n")
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(res.stdout.strip())



def run_case(name, model, f_all, k_all, f_step, k_step):
    f_sub = f_all[::f_step]
    k_pos = k_all[k_all >= 0]
    k_sub = k_pos[::k_step]
    load_before = os.getloadavg()
    c0 = time.process_time()
    t0 = time.perf_counter()
    _, info = model._solve(f_sub, [k_sub] * f_sub.size, model.mesh.locate([0.0, 6.0, 12.0, 24.0]), 2)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    load_after = os.getloadavg()
    pairs = f_sub.size * k_sub.size
    pairs_full = f_all.size * np.unique(np.abs(k_all)).size
    n = info["system_size"]
    t_lu_faer = _core.bem25d_lu_benchmark(n, 5)
    t_lu_lapack = lapack_time(n, 5)
    t_lu_lapack_1 = lapack_time_single_thread(n)
    return {
        "case": name,
        "nodes": int(model.mesh.nodes.shape[0]),
        "elements": int(model.mesh.elements.shape[0]),
        "n_dof": info["n_dof"],
        "mirror_symmetry_used": info["symmetric"],
        "solved_system_size": n,
        "subset": f"every {f_step}th of {f_all.size} frequencies, every {k_step}th of the "
                  f"{k_pos.size} wavenumbers k >= 0: {f_sub.size} x {k_sub.size} = {pairs} pairs",
        "subset_wall_s": wall,
        "subset_cpu_s": cpu,
        "load_average_1min_before_after": [load_before[0], load_after[0]],
        "per_pair_assembly_s": info["assembly_seconds"] / info["pairs"],
        # the assembly split: the element and edge integrals, and the fill of
        # the matrices from them
        "per_pair_integrals_s": info["integral_seconds"] / info["pairs"],
        "per_pair_fill_s": (info["assembly_seconds"] - info["integral_seconds"]) / info["pairs"],
        "per_pair_solve_s": info["solve_seconds"] / info["pairs"],
        # distinct element integrals computed per pair (translation invariance
        # of the flat uniform lines; rows of the mirror half only) vs. the
        # (collocation node, element) pairs they fill
        "distinct_element_integrals": info["distinct_element_integrals"],
        "node_element_pairs": info["node_element_pairs"],
        "full_pairs": int(pairs_full),
        "extrapolated_full_wall_s": wall / pairs * pairs_full,
        "extrapolated_full_cpu_s_on_2_cores": cpu / pairs * pairs_full / 2.0,
        "threads": os.cpu_count(),
        "lu_faer_s": t_lu_faer,
        "lu_lapack_zgesv_s": t_lu_lapack,
        "lu_faer_gflops": lu_flops(n) / t_lu_faer / 1e9,
        "lu_lapack_gflops": lu_flops(n) / t_lu_lapack / 1e9,
        "lu_faer_vs_lapack": t_lu_lapack / t_lu_faer,
        "lu_lapack_single_thread_s": t_lu_lapack_1,
        "lu_lapack_single_thread_gflops": lu_flops(n) / t_lu_lapack_1 / 1e9,
        "lu_faer_vs_lapack_single_thread": t_lu_lapack_1 / t_lu_faer,
    }


def main():
    f_all = np.geomspace(1.0, 250.0, 97)
    k_all = np.linspace(-10.0, 10.0, 512, endpoint=False)
    soft = ground("soft")
    two = ground("two_layer")
    hs = bem25d.halfspace(soft.layers[0], element_length=0.6, width=48.0)
    tl = bem25d.layered(two, element_length=0.6, width=48.0)
    cases = [run_case("halfspace_161_nodes", hs, f_all, k_all, 8, 8)]
    if "halfspace" not in sys.argv[2:]:
        cases.append(run_case("two_layer_322_nodes_shared_interface", tl, f_all, k_all, 8, 8))
    out = {
        "numpy_threads_note": "lu_lapack_*: numpy's LAPACK with its default threads; "
                              "lu_lapack_single_thread_*: one thread, as faer's LU (sequential, one pair per core)",
        "cases": cases,
    }
    emit(out)


if __name__ == "__main__":
    main()
