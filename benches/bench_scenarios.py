"""End-to-end wall time of the built-in scenarios (issue 5), JSON on stdout.

Each scenario runs the whole chain (time-domain pass-by, ground transfer
functions, coupling, criteria, report folder) as ``railvib run --preset NAME``
does.  The ground transfer functions depend only on the ground and the
geometry, so the regular and joint cases of one ground share them through a
:class:`railvib.hybrid.GroundCache`: the second case of each ground shows the
cost without the ground (``ground_cached``).  The 4-10 m band levels
(passage-time normalised, dB re 1e-9 m/s) are printed too, for the notes.

Run: python3 benches/bench_scenarios.py [--only NAME ...] [--workers N]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from railvib import hybrid, run, scenario, spectra


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", nargs="*", default=None, help="scenario names (default: all built-ins)")
    ap.add_argument("--workers", type=int, default=None, help="ground processes (default: one per core)")
    args = ap.parse_args()
    names = args.only or list(scenario.builtin_scenario_names())
    cache = hybrid.GroundCache()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            t0 = time.perf_counter()
            hits = cache.hits
            r = run.run_scenario(scenario.builtin_scenario(name), Path(tmp) / name, progress=False,
                                 workers=args.workers, cache=cache)
            wall = time.perf_counter() - t0
            resp = r.response
            levels = resp.band_levels_passage if resp.band_levels_passage is not None else resp.band_levels
            results.append({
                "scenario": name,
                "wall_s": round(wall, 2),
                "stage_s": {k: round(v, 2) for k, v in r.stage_seconds.items()},
                "ground_cached": cache.hits > hits,
                "n_sleepers": int(r.passby.sleeper_positions.size),
                "simulated_s": float(r.passby.time[-1]),
                "n_analysis_frequencies": int(resp.frequency.size),
                "receivers_y_m": resp.receivers[:, 1].tolist(),
                "overall_db_re_1e-9": np.round(spectra.energy_sum_db(levels), 2).tolist(),
                "band_nominal_hz": resp.bands.nominal.tolist(),
                "band_levels_db_re_1e-9": np.round(levels, 1).tolist(),
            })
    print(json.dumps({"benchmark": "built-in scenarios, end to end", "machine": platform.machine(),
                      "cpus": __import__("os").cpu_count(), "results": results}, indent=1))


if __name__ == "__main__":
    main()
