"""Benchmark of the time-domain engine (issue 4): the thesis pass-by case.

3-car test train (motor, trailer, motor) at 13.9 m/s over the CONVURT track
with 153 sleepers at 1.016 m, i.e. 152 spacings = 154.43 m of rail (the issue's
"160 m track of 153 sleepers at 1.016 m" is inconsistent: 160 m would be 158
spacings; the sleeper count and spacing are kept), rail elements 0.508 m,
ORE "low" rail roughness (4 cm - 10 m) and the same spectrum on every wheel,
dt = 1e-4 s, every step recorded.  The duration is the default: the whole
train runs from 10 m after the rail start until its leading wheel is 10 m from
the rail end (6.48 s, 64 800 steps).

The NumPy/SciPy reference (railvib.testing.timedomain_reference, same model, LU
factorised once, n_wheels + 1 solves and a NumPy Newton per step) runs a short
piece of the same case (``--reference-duration``, default 0.1 s) with an
explicit rail profile, and the engine runs that same short case too: the ratio
is of the time per step (each timing the best of --repeat runs: the machine is
shared).  The engine runs with its default threads (the look-ahead thread on a
machine with two cores) and once more with threads=1.  Prints JSON.

Run: python3 benches/bench_timedomain.py [--reference-duration 0.1]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time

import numpy as np

from railvib import __version__, presets, roughness, timedomain as td
from railvib.testing.timedomain_reference import reference_simulate

N_SLEEPERS = 153
SPEED = 13.9
DT = 1e-4


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference-duration", type=float, default=0.1)
    ap.add_argument("--repeat", type=int, default=3,
                    help="best of N runs for each timing (the machine is shared)")
    args = ap.parse_args()
    train = presets.test_train_3car()
    track = presets.convurt_track()
    length = (N_SLEEPERS - 1) * track.sleeper_spacing
    rough = roughness.ore_spectrum("low", min_wavelength=0.04, max_wavelength=10.0)

    wall = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        p = td.simulate(train, track, SPEED, roughness=rough, wheel_roughness=rough, dt=DT,
                        track_length=length, seed=2024, progress=False)
        wall = min(wall, time.perf_counter() - t0)
    wall_1 = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        td.simulate(train, track, SPEED, roughness=rough, wheel_roughness=rough, dt=DT,
                    track_length=length, seed=2024, progress=False, threads=1)
        wall_1 = min(wall_1, time.perf_counter() - t0)
    n_steps = p.metadata["n_steps"]

    # Same short case for the engine and the NumPy reference (explicit rail profile).
    x = np.arange(0.0, length + 0.01, 0.005)
    _, prof = rough.synthesise(x[-1] + 0.005, 0.005, 2024)
    kw = dict(duration=args.reference_duration, dt=DT, roughness=(x, prof[:x.size]), track_length=length)
    t_engine_short = t_ref = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        short = td.simulate(train, track, SPEED, progress=False, **kw)
        t_engine_short = min(t_engine_short, time.perf_counter() - t0)
        t0 = time.perf_counter()
        ref = reference_simulate(train, track, SPEED, **kw)
        t_ref = min(t_ref, time.perf_counter() - t0)
    n_short = ref["n_steps"]
    agreement = float(np.max(np.abs(short.contact_force - ref["contact_force"])) / short.static_wheel_loads.max())

    out = {
        "benchmark": "timedomain pass-by, thesis case",
        "railvib_version": __version__,
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count()},
        "case": {"train": "test_train_3car (12 wheels)", "sleepers": int(p.sleeper_positions.size),
                 "rail_length_m": length, "element_length_m": 0.508, "speed_m_s": SPEED, "dt_s": DT,
                 "duration_s": p.metadata["duration"], "n_steps": n_steps,
                 "track_dofs": p.metadata["n_track_dofs"], "roughness": "ORE low 4 cm-10 m, rail + wheels"},
        "timing": f"best of {args.repeat} runs each",
        "engine": {"wall_time_s": wall, "time_per_step_us": 1e6 * wall / n_steps,
                   "threads": "default (2 on this machine: look-ahead thread)",
                   "single_thread_wall_time_s": wall_1,
                   "single_thread_time_per_step_us": 1e6 * wall_1 / n_steps,
                   "max_newton_iterations": int(p.newton_iterations.max()),
                   "contact_force_range_N": [float(p.contact_force.min()), float(p.contact_force.max())]},
        "reference_numpy": {"duration_s": args.reference_duration, "n_steps": n_short,
                            "wall_time_s": t_ref, "time_per_step_us": 1e6 * t_ref / n_short,
                            "engine_same_case_wall_s": t_engine_short,
                            "engine_same_case_per_step_us": 1e6 * t_engine_short / n_short,
                            "max_contact_force_difference_rel": agreement},
        "speedup_per_step_vs_numpy": (t_ref / n_short) / (wall / n_steps),
        "speedup_per_step_vs_numpy_single_thread": (t_ref / n_short) / (wall_1 / n_steps),
        "targets": {"wall_time_s_lt": 10.0, "speedup_ge": 50.0},
    }
    out["targets"]["met"] = bool(wall < 10.0 and out["speedup_per_step_vs_numpy"] >= 50.0)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
