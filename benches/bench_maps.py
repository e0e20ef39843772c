"""Benchmark of a vibration map: soft_regular on a 40 x 40 receiver grid (1600 receivers).

The built-in ``soft_regular`` scenario (3-car train at 13.9 m/s, 160 m of the
CONVURT track, soft half-space, 2-250 Hz, T = 22.5 s) with the receivers on
x = 50..110 m along the track (40 points) times y = +-4..60 m across it (20
points each side, geometric).  Timed per stage, wall and CPU (this process
plus its ground worker processes; the machine is shared with other jobs, so
the wall time depends on the load and the CPU time is the steadier figure):
the time-domain pass-by, the ground (on distance grids,
``hybrid.coarse_ground_receptances``) and the coupling (the interpolating
rank-1 kernel ``railvib._core.interpolated_rank1_sum`` and its blocks).
Peak RSS from ``resource.getrusage`` (this process; the ground workers'
largest too).  The kernel's GFLOP/s and GB/s are set against the machine's
figures measured in the same run: a STREAM-like copy of 256 MB arrays and
a BLAS zgemm (numpy matmul) of 1500 x 1500 complex matrices.

Accuracy of the distance grid: at 12 frequencies over the band, the pair
receptances interpolated from the grid against the direct evaluation at every
pair distance of 20 receivers of the map (relative to each receiver's largest
pair receptance, and in dB for the pairs within 20 dB of it) (the band levels
at the four built-in receivers against the plain run: tests/test_maps.py).

Run: python3 benches/bench_maps.py [--nx 40] [--ny 40] [--workers 2]
Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import time

import numpy as np

from railvib import _core, hybrid, maps, run, scenario, timedomain


class KernelTimer:
    """Wraps ``_core.interpolated_rank1_sum``: wall time and the work of its calls."""

    def __init__(self):
        self.seconds = 0.0
        self.fine = 0  # (receiver, sleeper, fine frequency) products
        self.coarse = 0  # (receiver, sleeper, coarse interval) exponentials
        self.bytes = 0
        self.calls = 0
        self.inner = _core.interpolated_rank1_sum

    def __call__(self, alpha, interval, fraction, forces):
        t0 = time.perf_counter()
        out = self.inner(alpha, interval, fraction, forces)
        self.seconds += time.perf_counter() - t0
        n_g, n_r, n_s = alpha.shape
        n_f = interval.size
        self.calls += 1
        self.fine += n_r * n_s * n_f
        self.coarse += n_r * n_s * np.unique(interval).size
        # receptances once, the forces once per block of 8 receivers, the sums written
        self.bytes += alpha.nbytes + forces.nbytes * -(-n_r // 8) + out.nbytes
        return out


def machine_figures() -> dict:
    a = np.ones(32 * 1024**2)  # 256 MB
    b = np.empty_like(a)
    copy = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        np.copyto(b, a)
        copy = min(copy, time.perf_counter() - t0)
    n = 1500
    rng = np.random.default_rng(0)
    x = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    gemm = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        x @ x
        gemm = min(gemm, time.perf_counter() - t0)
    return {"stream_copy_gb_per_s": round(2 * a.nbytes / copy / 1e9, 2),
            "zgemm_gflop_per_s": round(8 * n**3 / gemm / 1e9, 2)}


def cpu_seconds(who=resource.RUSAGE_SELF) -> float:
    """CPU time (user + system), s, of this process (``RUSAGE_SELF``, all its
    threads) or of its finished child processes (``RUSAGE_CHILDREN``)."""
    use = resource.getrusage(who)
    return use.ru_utime + use.ru_stime


def distance_grid_error(ground, source, grid_f, receivers_idx, n_freq=12) -> dict:
    """Interpolated vs direct pair receptances at ``n_freq`` grid frequencies.

    The error of each pair relative to the largest pair receptance of its
    receiver at that frequency (the scale of the receiver's response: the
    convention of ``hybrid.ground_frequency_grid``), and the error in dB of
    the pairs within 20 dB of that largest one (far pairs at high frequencies
    are damped by 100 dB and more: their own relative error is meaningless),
    over the receivers within 80 dB of the largest response at that frequency
    (further ones are at the layered model's numerical floor, about 1e-15 of
    the near field, in the direct evaluation as much as on the grid).
    """
    picks = np.unique(np.linspace(0, grid_f.size - 1, n_freq).round().astype(int))
    d = source.distance[receivers_idx]
    rel, db = [], []
    for k in picks:
        a = source.block(receivers_idx, slice(k, k + 1))[0]
        direct = ground.surface_receptance([grid_f[k]], d.ravel())[0].reshape(d.shape)
        scale = np.max(np.abs(direct), axis=1, keepdims=True)
        # receivers whose response lies 80 dB and more below the largest one are
        # at the ground model's numerical floor (direct and grid values alike)
        ok = (scale >= 1e-4 * np.max(scale))[:, 0]
        rel.append(float(np.max(np.abs(a - direct)[ok] / scale[ok])))
        near = (np.abs(direct) >= 0.1 * scale) & ok[:, None]
        db.append(float(np.max(np.abs(20 * np.log10(np.abs(a[near] / direct[near]))))))
    return {"frequencies_hz": [round(float(grid_f[k]), 2) for k in picks],
            "max_error_relative_to_receivers_largest": [float(f"{x:.3g}") for x in rel],
            "max_abs_error_db_pairs_within_20_db": [round(x, 5) for x in db],
            "max_error_relative_overall": float(f"{max(rel):.3g}"),
            "max_abs_error_db_overall": round(max(db), 5),
            "receivers_checked": int(len(receivers_idx))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--nx", type=int, default=40)
    ap.add_argument("--ny", type=int, default=40, help="even: half on each side")
    ap.add_argument("--workers", type=int, default=2, help="ground worker processes")
    args = ap.parse_args()
    machine = machine_figures()
    sc = scenario.builtin_scenario("soft_regular")
    built = scenario.build(sc)
    a = sc.analysis
    stages = {}

    w0, c0 = time.perf_counter(), cpu_seconds()
    passby = timedomain.simulate(**built.simulate_kwargs(), progress=False, max_frequency=a.fmax)
    stages["time_domain"] = {"wall_s": time.perf_counter() - w0, "cpu_s": cpu_seconds() - c0}

    half = np.geomspace(4.0, 60.0, args.ny // 2)
    grid = maps.receiver_grid(np.linspace(50.0, 110.0, args.nx), np.concatenate([-half[::-1], half]))
    duration = a.record_duration
    if duration is not None and duration < hybrid.copied_record_duration(passby, built.speed):
        duration = None
    timer = KernelTimer()
    _core.interpolated_rank1_sum = timer
    ground_done = {}

    def progress(done, total):
        if done == total:
            ground_done.update(wall=time.perf_counter(), cpu=cpu_seconds())

    cache = hybrid.GroundCache()
    w0, c0, k0 = time.perf_counter(), cpu_seconds(), cpu_seconds(resource.RUSAGE_CHILDREN)
    with run._ground_executor(args.workers) as pool:
        vmap = maps.map_response(passby, built.ground, grid, fmin=a.fmin, fmax=a.fmax,
                                 reference=a.reference_velocity, train_length=built.train.length,
                                 speed=built.speed, duration=duration, executor=pool, progress=progress,
                                 cache=cache)
    # the workers' CPU time is known once they have exited (the end of the with block)
    w1, c1, k1 = time.perf_counter(), cpu_seconds(), cpu_seconds(resource.RUSAGE_CHILDREN)
    _core.interpolated_rank1_sum = timer.inner
    stages["ground"] = {"wall_s": ground_done["wall"] - w0,
                        "cpu_s": ground_done["cpu"] - c0 + k1 - k0}
    stages["coupling_and_levels"] = {"wall_s": w1 - ground_done["wall"], "cpu_s": c1 - ground_done["cpu"]}
    stages["map_total"] = {"wall_s": w1 - w0, "cpu_s": c1 - c0 + k1 - k0}
    r = vmap.response
    table = maps.map_table(vmap, a.criteria, passage=a.passage_normalisation, iso2631_axis=a.iso2631_axis,
                           iso2631_multiplying_factor=a.iso2631_multiplying_factor)
    peak_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2  # GB (ru_maxrss in kB)
    peak_kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024**2

    # accuracy of the distance grid (direct evaluation at the pair distances of 20 receivers)
    f = r.frequency
    gf, source = hybrid.coarse_ground_receptances(built.ground, f, r.sleeper_positions, r.receivers,
                                                  cache=cache)
    pick = np.linspace(0, r.receivers.shape[0] - 1, 20).round().astype(int)
    accuracy = (distance_grid_error(built.ground, source, gf, pick) if source.exact_index is None
                else {"note": "exact distances (no grid)"})
    out = {
        "benchmark": "vibration map of soft_regular",
        "grid": {"nx": args.nx, "ny": args.ny, "receivers": int(r.receivers.shape[0]),
                 "x_m": [50.0, 110.0], "abs_y_m": [4.0, 60.0], "both_sides": True},
        "n_sleepers": int(r.sleeper_positions.size), "n_analysis_frequencies": int(f.size),
        "n_ground_frequencies": int(r.mobility_frequency.size),
        "distance_nodes_per_chunk": [int(n.size) for _, n in source.chunks][::8],
        "stages": {k: {q: round(x, 2) for q, x in s.items()} for k, s in stages.items()},
        "note": "shared 2-core machine: wall times depend on the load of other jobs; CPU time "
                "(this process + the ground workers) is the steadier figure",
        "target": "map_total wall <= 60 s on 2 cores, peak RSS < 2 GB",
        "peak_rss_gb": {"main_process": round(peak_self, 3), "largest_ground_worker": round(peak_kids, 3)},
        "kernel": {
            "calls": timer.calls, "wall_s": round(timer.seconds, 3),
            "fine_products": timer.fine, "coarse_exponentials": 2 * timer.coarse,
            "gflop_per_s_rank1_sum": round(8 * timer.fine / timer.seconds / 1e9, 2),
            "gflop_per_s_with_interpolation": round(14 * timer.fine / timer.seconds / 1e9, 2),
            "gb_per_s": round(timer.bytes / timer.seconds / 1e9, 2),
            "flop_count": "8 per (receiver, sleeper, frequency) for sum Y F, 6 more for the "
                          "interpolation step; plus a complex log and two exponentials per "
                          "(receiver, sleeper, ground interval), not counted",
        },
        "machine": machine,
        "table_rows": len(table[0][2]),
        "table_columns": [c[0] for c in table],
        "overall_level_db_range": [round(float(np.min(r.overall_levels)), 1), round(float(np.max(r.overall_levels)), 1)],
        "distance_grid_accuracy": accuracy,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
