"""Benchmark of the analytical layered ground (issue 3); prints JSON.

Two-layer thesis ground (3 m soft over stiff), 97 log-spaced frequencies
1-250 Hz, receivers at 4, 6, 8, 10 and 24 m, default (converged) accuracy.
Reports the wall time, the number of (frequency, wavenumber) stiffness solves
and their cost, the accuracy (change when wavenumber resolution and range are
doubled) and the speed ratio against a plain per-(f, k) Python loop that
assembles and solves the same matrices one at a time with numpy.

A second part ("per_frequency") times the Hankel transform of the built-in
soft_regular geometry (159 sleepers 1.016 m apart, receivers 4, 6, 8, 10 m
from the track: 636 sleeper-receiver distances) on blocks of 64 ground
frequencies 0.25 Hz apart (as hybrid.coarse_ground_receptances evaluates
them), the direct reference form (one grid per frequency, the integrand and
the Bessel functions at every (node, distance); timed on 8 of the 64) against
the fast path (one grid per group, the integrand on merged panels, Bessel
moments once per group), with the CPU time per frequency split into its parts
and the stiffness evaluations per frequency.

A third part ("ground_stage") times the whole soft_regular ground stage in
this process: 1122 frequencies x 636 distances in calls of 64 frequencies,
serial, CPU per frequency.  With --end-to-end, "end_to_end" runs
``railvib run --preset soft_regular`` (report written to a temporary folder)
with a fresh ground cache and again with the cache filled: wall and CPU
seconds (this process and its ground workers), the stage times and the load
average before each run (the machine may be shared).

Run: python3 benches/bench_layered.py [--per-frequency-only | --end-to-end-only] [--end-to-end]
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from railvib.ground import _stiffness as st
from railvib.ground import ground
from railvib.ground import layered


def loop_flexibility(k, omega, sublayers, halfspace):
    """Reference: per-(f, k) plain loop, full 4x4 layer solve and global solve."""
    out = np.empty((k.size, 2, 2), dtype=complex)
    for i in range(k.size):
        kk = k[i:i + 1]
        om = omega[i:i + 1]
        m = len(sublayers)
        kg = np.zeros((2 * m + 2, 2 * m + 2), dtype=complex)
        for j, (h, cp, cs, rho) in enumerate(sublayers):
            kg[2 * j:2 * j + 4, 2 * j:2 * j + 4] += st.psv_layer_stiffness_solve(kk, om, cp, cs, rho, h)[0]
        cp, cs, rho = halfspace
        kg[2 * m:, 2 * m:] += st.psv_halfspace_stiffness(kk, om, cp, cs, rho)[0]
        rhs = np.zeros((2 * m + 2, 2), dtype=complex)
        rhs[0, 0] = rhs[1, 1] = 1.0
        out[i] = np.linalg.solve(kg, rhs)[:2]
    return out


def soft_regular_distances() -> np.ndarray:
    """The 636 sleeper-receiver distances of the built-in soft_regular scenario, m."""
    sleeper_x = -80.528 + 1.016 * np.arange(159)
    return np.hypot(sleeper_x[None, :], np.array([4.0, 6.0, 8.0, 10.0])[:, None]).ravel()


class _Timer:
    """CPU time (process_time, all threads) spent in wrapped functions, by part."""

    def __init__(self):
        self.parts: dict[str, float] = {}
        self._saved = []

    def wrap(self, owner, name, part):
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            t0 = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                self.parts[part] = self.parts.get(part, 0.0) + time.process_time() - t0

        self._saved.append((owner, name, original))
        setattr(owner, name, timed)

    def restore(self):
        for owner, name, original in reversed(self._saved):
            setattr(owner, name, original)


def _count_stiffness(counter):
    """st.flexibility wrapped to add the number of (f, k) points it solves to counter["n"]."""
    original = st.flexibility

    def counting(k, omega, *args, **kwargs):
        counter["n"] += np.size(k)
        return original(k, omega, *args, **kwargs)

    return original, counting


def per_frequency(model_name: str = "soft") -> dict:
    model = ground(model_name)
    r = soft_regular_distances()
    eta = model._check_damping()
    out = {}
    for f0 in (2.0, 50.0, 142.0, 249.0):
        f = f0 + 0.25 * np.arange(64)
        subset = np.arange(0, 64, 9)
        entry = {}
        for label, method, ff in (("direct", model._hankel_direct, f[subset]), ("fast", model._hankel, f)):
            timer = _Timer()
            timer.wrap(layered, "_bessel", "bessel_real_axis")
            timer.wrap(layered, "_hankel_fn", "hankel_tails")
            timer.wrap(layered.LayeredHalfspace, "_grid_edges", "grid")
            counter = {"n": 0}
            original, counting = _count_stiffness(counter)
            st.flexibility = counting
            timer.wrap(st, "flexibility", "flexibility")
            try:
                t0, c0 = time.perf_counter(), time.process_time()
                res = method(ff, r, ("zz",), 0.0, 0.0, 0.0, 1.0, 1.0, eta)["zz"]
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            finally:
                timer.restore()
                st.flexibility = original
            parts = {k: round(1e3 * v / ff.size, 3) for k, v in timer.parts.items()}
            parts["sums_and_rest"] = round(1e3 * (cpu - sum(timer.parts.values())) / ff.size, 3)
            entry[label] = {"cpu_ms_per_frequency": round(1e3 * cpu / ff.size, 3),
                            "wall_ms_per_frequency": round(1e3 * wall / ff.size, 3),
                            "stiffness_points_per_frequency": round(counter["n"] / ff.size, 1),
                            "parts_cpu_ms_per_frequency": parts}
            entry.setdefault("values", {})[label] = res if label == "direct" else res[subset]
        direct, fast = entry.pop("values").values()
        scale = np.abs(direct).max(axis=1, keepdims=True)
        entry["max_difference_over_largest_response"] = float(np.max(np.abs(fast - direct) / scale))
        entry["speed_ratio_cpu"] = round(entry["direct"]["cpu_ms_per_frequency"]
                                         / entry["fast"]["cpu_ms_per_frequency"], 2)
        out[f"{f0:g}-{f[-1]:g} Hz"] = entry
    return {"benchmark": f"Hankel transform per ground frequency, {model_name} ground, "
                         f"{r.size} distances 4-81 m (soft_regular), blocks of 64 frequencies "
                         "(direct: timed on 8 of them)",
            "blocks": out}


def ground_stage() -> dict:
    """The soft_regular ground stage in this process, serial: 1122 frequencies (1.778-282 Hz,
    0.25 Hz apart) x 636 distances, in calls of 64 frequencies as the hybrid method makes them."""
    from railvib import hybrid

    model = ground("soft")
    r = np.unique(soft_regular_distances())
    f = 1.7783 + 0.25 * np.arange(1122)
    chunk = hybrid.DISTANCE_CHUNK
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(0, f.size, chunk):
        model.surface_receptance(f[i:i + chunk], r)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"frequencies": int(f.size), "distances": int(r.size), "frequencies_per_call": chunk,
            "cpu_s": round(cpu, 2), "wall_s": round(wall, 2),
            "cpu_ms_per_frequency": round(1e3 * cpu / f.size, 3), "load_average": os.getloadavg()}


def end_to_end() -> dict:
    """``railvib run --preset soft_regular --cache DIR`` as the command runs it (report written
    to a temporary folder), with a fresh ground cache and again with the cache filled."""
    import resource
    import tempfile

    from railvib import hybrid, run, scenario

    def cpu_s():
        own = resource.getrusage(resource.RUSAGE_SELF)
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label in ("ground_computed", "ground_cached"):
            load = os.getloadavg()
            t0, c0 = time.perf_counter(), cpu_s()
            r = run.run_scenario(scenario.builtin_scenario("soft_regular"), Path(tmp) / label,
                                 progress=False, cache=hybrid.GroundCache(Path(tmp) / "cache"))
            wall, cpu = time.perf_counter() - t0, cpu_s() - c0
            out[label] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                          "stage_s": {k: round(v, 2) for k, v in r.stage_seconds.items()},
                          "load_average_before": load}
    out["target_s"] = {"ground_computed": 10.0, "ground_cached": 3.0}
    return out


def main() -> None:
    if "--per-frequency-only" in sys.argv:
        print(json.dumps(per_frequency(), indent=2))
        return
    if "--end-to-end-only" in sys.argv:
        print(json.dumps({"ground_stage": ground_stage(), "end_to_end": end_to_end()}, indent=2))
        return
    model = ground("two_layer")
    f = np.geomspace(1.0, 250.0, 97)
    r = np.array([4.0, 6.0, 8.0, 10.0, 24.0])

    # count the stiffness solves and time them separately
    counted = {"n": 0, "time": 0.0}
    original = st.flexibility

    def counting(k, omega, *args, **kwargs):
        t0 = time.perf_counter()
        out = original(k, omega, *args, **kwargs)
        counted["time"] += time.perf_counter() - t0
        counted["n"] += np.size(k)
        counted["last"] = (np.array(k), np.array(omega))
        return out

    st.flexibility = counting
    try:
        model.surface_receptance(f, r)  # warm-up, and the node count
        n_solves = counted["n"]
        flex_time = counted["time"]
        k_nodes, om_nodes = counted["last"]
    finally:
        st.flexibility = original

    walls = []
    for _ in range(5):
        t0 = time.perf_counter()
        u = model.surface_receptance(f, r)
        walls.append(time.perf_counter() - t0)
    wall = min(walls)

    u2 = model.surface_receptance(f, r, k_resolution=2.0, k_range=2.0)
    change_db = np.abs(20 * np.log10(np.abs(u2 / u)))

    # vectorised vs plain loop on the same (real-axis) nodes: a subset for the loop
    sub, hs, _ = model._discretise((0.0, 0.0))
    real = np.isreal(k_nodes)
    sel = np.flatnonzero(real)[:: max(1, real.sum() // 3000)]
    ks, oms = k_nodes[sel].real, om_nodes[sel]
    t0 = time.perf_counter()
    g_vec, _ = st.flexibility(ks, oms, sub, hs)
    vec_time = time.perf_counter() - t0
    t0 = time.perf_counter()
    g_loop = loop_flexibility(ks, oms, sub, hs)
    loop_time = time.perf_counter() - t0
    agree = float(np.max(np.abs(g_vec - g_loop)) / np.max(np.abs(g_loop)))

    print(json.dumps({
        "benchmark": "layered ground, two-layer (3 m soft over stiff), 97 f 1-250 Hz, r = 4,6,8,10,24 m",
        "wall_time_s": round(wall, 4),
        "wall_times_s": [round(w, 4) for w in walls],
        "target_s": 0.5,
        "stiffness_solves": int(n_solves),
        "stiffness_time_s": round(flex_time, 4),
        "cost_per_solve_us": round(1e6 * flex_time / n_solves, 3),
        "total_cost_per_solve_us": round(1e6 * wall / n_solves, 3),
        "accuracy_max_change_db_when_doubling_resolution_and_range": {
            f"{d:g} m": float(change_db[:, j].max()) for j, d in enumerate(r)},
        "loop_reference": {
            "solves": int(ks.size),
            "loop_cost_per_solve_us": round(1e6 * loop_time / ks.size, 2),
            "vectorised_cost_per_solve_us": round(1e6 * vec_time / ks.size, 3),
            "speed_ratio": round(loop_time / vec_time, 1),
            "max_relative_difference": agree,
        },
        "per_frequency": per_frequency(),
        "ground_stage": ground_stage(),
        **({"end_to_end": end_to_end()} if "--end-to-end" in sys.argv else {}),
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "cpus": os.cpu_count()},
    }, indent=2))


if __name__ == "__main__":
    main()
