"""Benchmark of a parameter study on dask.distributed: scheduling overhead and the cache.

The study: 3 speeds x 3 soils x 2 pad stiffnesses x 2 roughness seeds = 36 cases on the
small scenario of the end-to-end tests (3-car train, 70 m of track, two receivers,
4-40 Hz).  Its unique work is 3 grounds, 12 pass-bys (speed, pad and seed change the
pass-by; the soil does not) and 36 couplings.

Measured:

- ``serial_unique_work_s``: that unique work run serially in this process (the study's
  task functions called directly: pass-bys, frequency plans, grounds, couplings);
- ``dask_wall_s``: ``railvib.sweep.run`` on a LocalCluster of one single-threaded
  worker per core, already started (``cluster_start_s`` separately), no cache;
- ``ratio``: dask_wall_s / serial_unique_work_s (the target: <= 1.3 on 2 cores, i.e.
  the scheduling overhead stays small against the work; below 1 the cores help);
  ``ratio_without_plans``: the same against the pass-bys, grounds and couplings alone
  (the frequency plans are bookkeeping the serial run needs too, but not "work");
- independent of the machine's load (it is shared): ``cpu``: the CPU seconds
  (``time.process_time``) of the serial work and of the dask run (the worker
  processes' and this process's, which holds the scheduler and the client), and their
  ratio ``cpu_ratio``; ``task_seconds``: the sum of the dask tasks' compute times
  from the task stream, by kind (a ground spread over the workers counted by its parts),
  and ``task_ratio`` against the serial sum;
  ``load_average``: ``os.getloadavg()`` before and after;
- ``cached_wall_s``: the same study again with the cache (the case results read), and
  ``cache_speedup`` against the cold run with the cache; ``recoupled_wall_s``: again
  with only the grounds and pass-bys in the cache (the couplings and frequency plans
  recomputed).

Output: JSON on stdout (and to the path given as argv[1]).

Run: PYTHONPATH=python:tests python benches/bench_sweep.py [out.json]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _common import emit  # noqa: E402  (benches/_common.py)
from sweep_study import BASE  # noqa: E402

from railvib import sweep  # noqa: E402
from railvib.sweep import execute as ex  # noqa: E402
from railvib.sweep.cache import passby_key  # noqa: E402

GRID = """
realisations = 2
[grid]
"train.speed" = [10.0, 13.9, 20.0]
"ground.preset" = ["soft", "stiff", "two_layer"]
"track.pad.stiffness" = [1.0e8, 2.0e8]
"""


def serial(study) -> dict:
    """The unique work of the study, serially, in this process (seconds per stage; ``cpu``:
    CPU seconds of this process, all its threads)."""
    t = {"passby": 0.0, "frequencies": 0.0, "ground": 0.0, "coupling": 0.0}
    passbys, groups = {}, {}
    c0 = time.process_time()
    for case in study.cases:
        k = passby_key(case.scenario)
        if k not in passbys:
            t0 = time.perf_counter()
            passbys[k] = ex.passby_task(case.scenario, k, None)
            t["passby"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        req = ex.frequencies_task(passbys[k], case.scenario)
        t["frequencies"] += time.perf_counter() - t0
        groups.setdefault(ex._ground_id(case.scenario), []).append((case, k, req))
    for members in groups.values():
        t0 = time.perf_counter()
        table = ex.ground_task(members[0][0].scenario, [m[2] for m in members], None)
        t["ground"] += time.perf_counter() - t0
        for case, k, _ in members:
            t0 = time.perf_counter()
            ex.coupling_task(passbys[k], table, case.scenario, case.index, case.key, case.parameters)
            t["coupling"] += time.perf_counter() - t0
    cpu = time.process_time() - c0
    t["total"] = sum(t.values())
    t["total_without_plans"] = t["total"] - t["frequencies"]
    t["cpu"] = cpu
    t["unique"] = {"passby": len(passbys), "ground": len(groups), "coupling": len(study.cases)}
    return t


def _worker_cpu(client) -> float:
    """CPU seconds so far of all the cluster's worker processes."""
    return sum(client.run(time.process_time).values())


def _task_seconds(stream) -> dict:
    """Compute seconds of the tasks in a task stream, by kind (the key's prefix)."""
    out: dict = {}
    for task in stream:
        kind = str(task["key"]).split("-", 1)[0]
        busy = sum(s["stop"] - s["start"] for s in task["startstops"] if s["action"] == "compute")
        out[kind] = out.get(kind, 0.0) + busy
    # A ground spread over the workers waits for its parts (seceded) and its span holds
    # theirs: the work is the parts'.
    out["total"] = sum(v for k, v in out.items() if not (k == "ground" and "groundpart" in out))
    return out


def main() -> dict:
    import distributed

    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "base.toml").write_text(BASE)
        study = sweep.load_study(f'base = "{tmp / "base.toml"}"\nname = "bench36"\n' + GRID)
        assert len(study.cases) == 36
        work = serial(study)
        t0 = time.perf_counter()
        cluster = sweep.local_cluster()
        try:
            client = distributed.Client(cluster)
            start = time.perf_counter() - t0
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
            client.run(lambda: __import__("railvib.sweep.execute"))  # imports, as the serial run had
            load_before = os.getloadavg()
            w0, m0 = _worker_cpu(client), time.process_time()
            with distributed.get_task_stream(client) as stream:
                t0 = time.perf_counter()
                plain = sweep.run(study, client=client, progress=False)
                wall = time.perf_counter() - t0
            cpu = {"workers": _worker_cpu(client) - w0, "scheduler_and_client": time.process_time() - m0}
            load_after = os.getloadavg()
            tasks = _task_seconds(stream.data)
            t0 = time.perf_counter()
            cold = sweep.run(study, client=client, cache=tmp / "cache", progress=False)
            cold_wall = time.perf_counter() - t0
            t0 = time.perf_counter()
            warm = sweep.run(study, client=client, cache=tmp / "cache", progress=False)
            warm_wall = time.perf_counter() - t0
            for p in (tmp / "cache").glob("case-*.json"):
                p.unlink()
            t0 = time.perf_counter()
            recoupled = sweep.run(study, client=client, cache=tmp / "cache", progress=False)
            recoupled_wall = time.perf_counter() - t0
            client.close()
        finally:
            cluster.close()
    assert not plain.failures and not cold.failures and not warm.failures
    return {
        "cases": len(study.cases), "cores": os.cpu_count(), "workers": n_workers,
        "tasks": plain.tasks, "computed_cold": cold.computed, "computed_warm": warm.computed,
        "serial_unique_work_s": work, "cluster_start_s": start, "dask_wall_s": wall,
        "ratio": wall / work["total"], "ratio_without_plans": wall / work["total_without_plans"],
        "load_average": {"before": load_before, "after": load_after},
        "cpu": {"serial": work["cpu"], "dask": cpu, "dask_total": sum(cpu.values())},
        "cpu_ratio": sum(cpu.values()) / work["cpu"],
        "task_seconds": tasks, "task_ratio": tasks["total"] / work["total"],
        "cold_cache_wall_s": cold_wall, "cached_wall_s": warm_wall,
        "cache_speedup": cold_wall / warm_wall, "recoupled_wall_s": recoupled_wall,
        "computed_recoupled": recoupled.computed,
        "identical_results": [c.band_levels for c in plain.cases] == [c.band_levels for c in warm.cases],
    }


if __name__ == "__main__":
    emit(main())
