"""Running a study on dask.distributed: the shared work split out, content-hashed task keys.

The task graph of a study (every key a content hash, so identical work is one task):

- ``passby-<sha>``: the time-domain pass-by of a train, track, roughness (seed) and
  speed (:func:`railvib.timedomain.simulate`), one per distinct
  :func:`railvib.sweep.cache.passby_key`;
- ``frequencies-<sha>``: per case, which frequencies and relative positions the
  coupling will ask of the ground (the pass-by's force-spectrum lines in the analysis
  bands, or the coarser grid of :func:`railvib.hybrid.ground_frequency_grid`; found by
  running :func:`railvib.hybrid.receiver_response` up to its ground evaluation);
- ``ground-<sha>``: per ground (model, layers, component and options), the transfer
  receptances at the union of the frequencies its cases ask for, per geometry: a grid
  over speeds or pads on one ground computes that ground once; its frequency blocks
  run as ``groundpart-<sha>`` tasks spread over the workers (:func:`_evaluate_spread`);
- ``coupling-<sha>``: per case, :func:`railvib.hybrid.receiver_response` on the
  tabulated receptances (the same numbers the ground model gives at those frequencies,
  so a case equals ``railvib run`` of its scenario), the criteria
  (:func:`railvib.run.evaluate_criteria`) and the summary of ``railvib run``.

Cores: a default :class:`distributed.LocalCluster` has one single-threaded worker
process per core (``workers`` to choose fewer); each task then gets
``cores // workers`` cores (environment variable ``RAILVIB_TASK_CORES`` of the
workers): the time-domain engine runs with that many threads (at most 2), BLAS/OpenMP
with that many (``OMP_NUM_THREADS`` and friends, set before the worker starts), and
the compiled core's own thread pools, which size themselves by the cores a thread may
run on, see only the task's cores (a ground that evaluates in parallel, the 2.5D BE
solver, runs on a thread pinned to them).  On a
cluster of your own, set ``RAILVIB_TASK_CORES`` in the workers' environment the same
way (cores of the machine / worker threads on it).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from railvib import hybrid
from railvib.ground.base import GroundModel
from railvib.timedomain import PassBy
from railvib.sweep.cache import StudyCache, passby_inputs, passby_key
from railvib.sweep.study import Case, Study

__all__ = ["run", "StudyResult", "CaseResult", "CaseFailure", "local_cluster"]

#: Environment variables the default cluster's workers start with (per task core count).
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS")


# ---------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CaseResult:
    """What a study keeps of a case: its receivers' summary (as ``railvib run``'s
    ``summary.json``) and the band levels, dB re ``reference`` m/s
    (``band_levels`` over T, ``band_levels_passage`` normalised to t_v or None,
    acceleration levels dB re 1e-6 m/s^2), ``(n_receivers, n_bands)``."""

    index: int
    key: str
    parameters: dict
    receivers: list
    receiver_xy: list
    band_nominal: list
    band_levels: list
    band_levels_passage: list | None
    band_acceleration_levels: list
    reference: float
    basis: str
    criteria: dict
    stats: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {name: getattr(self, name) for name in self.__dataclass_fields__}

    @classmethod
    def from_json(cls, data: dict) -> "CaseResult":
        return cls(**data)


@dataclass(frozen=True)
class CaseFailure:
    """A case that failed: its parameters, the stage and the error."""

    index: int
    key: str
    parameters: dict
    error: str

    def message(self, case_label: str) -> str:
        return f"case {self.index} ({case_label}) failed: {self.error}"


@dataclass
class StudyResult:
    """The outcome of :func:`run`: the results in case order, the failures, and the work done.

    ``tasks``: the unique tasks of the graph by kind (passby, frequencies, ground,
    coupling); ``computed``: how many ground and pass-by evaluations actually ran
    (not served from the cache); ``resumed``: cases taken from a previous run's
    records in the output folder; ``cached``: cases whose results the cache held;
    ``corrupted``: cache entries found bad (each once).
    """

    study: Study
    cases: list
    failures: list
    tasks: dict
    computed: dict
    resumed: int
    corrupted: list
    seconds: float
    dashboard: str | None = None
    cached: int = 0

    def write(self, out_dir) -> Path:
        """Write the tables, the netCDF file and the page (:mod:`railvib.sweep.outputs`)."""
        from railvib.sweep.outputs import write_study

        return write_study(self, out_dir)


# ---------------------------------------------------------------------------
# Tasks (module functions: they run in the workers)
# ---------------------------------------------------------------------------


def _task_cores(pin: bool = False) -> int:
    """The cores a task may use (``RAILVIB_TASK_CORES``, else the process's).

    ``pin``: also pin the calling thread to that many cores, for the compiled core's
    thread pools, which size themselves by the cores a thread may run on (a ground that
    ``evaluates_in_parallel``, the 2.5D BE solver).  Other tasks are not pinned: they
    use the threads they are given, and the operating system moves them off a busy core.
    """
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
    text = os.environ.get("RAILVIB_TASK_CORES")
    if not text:
        return len(allowed)
    try:
        k = max(1, int(text))
    except ValueError:
        return len(allowed)
    if pin and k < len(allowed) and hasattr(os, "sched_setaffinity"):
        try:
            from distributed import get_worker

            name = get_worker().name
            slot = int(name) if isinstance(name, int) or str(name).isdigit() else abs(hash(name))
        except Exception:
            slot = os.getpid()
        start = (slot * k) % len(allowed)
        cores = {allowed[(start + i) % len(allowed)] for i in range(k)}
        try:
            os.sched_setaffinity(0, cores)
        except OSError:
            pass
    return min(k, len(allowed))


@dataclass(frozen=True)
class _PassByResult:
    passby: PassBy
    computed: bool
    seconds: float
    corrupted: tuple


class StageFailed(RuntimeError):
    """A case's pass-by or frequency plan failed (the message names the stage and the error)."""


@dataclass(frozen=True)
class _Failed:
    """The error of a shared stage, passed on as a value so that a ground shared with
    other cases is still computed for them; the case's coupling raises it."""

    message: str

    @classmethod
    def of(cls, stage: str, exc: BaseException) -> "_Failed":
        return cls(f"{stage}: {type(exc).__name__}: {exc}")


def passby_task(scenario, key: str, cache: StudyCache | None):
    """The pass-by of a scenario (from the cache, or simulated and stored); a :class:`_Failed`
    if it cannot be computed."""
    try:
        return _passby(scenario, key, cache)
    except Exception as exc:
        return _Failed.of("pass-by", exc)


def _passby(scenario, key: str, cache: StudyCache | None) -> _PassByResult:
    from railvib import scenario as sc
    from railvib import timedomain

    t0 = time.perf_counter()
    cores = _task_cores()
    if cache is not None:
        passby = cache.get_passby(key)
        if passby is not None:
            return _PassByResult(passby, False, time.perf_counter() - t0, tuple(cache.corrupted))
    built = sc.build(scenario)
    passby = timedomain.simulate(**built.simulate_kwargs(), progress=False,
                                 max_frequency=scenario.analysis.fmax, threads=min(2, cores))
    if cache is not None:
        cache.put_passby(key, passby, passby_inputs(scenario))
    return _PassByResult(passby, True, time.perf_counter() - t0,
                         tuple(cache.corrupted) if cache is not None else ())


class _Planned(Exception):
    """Raised by :class:`_RecordingExecutor` once it has seen the ground request."""


class _RecordingExecutor:
    """An executor that records what :func:`railvib.hybrid.ground_mobilities` would
    evaluate (the frequency blocks and the block callable's geometry) and stops there."""

    def __init__(self):
        self.request = None

    def map(self, call, blocks):
        blocks = list(blocks)
        f = np.concatenate(blocks) if blocks else np.zeros(0)
        self.request = _GroundRequest(f=f, x=np.asarray(call.x), y=np.asarray(call.y),
                                      component=call.component, options=dict(call.options))
        raise _Planned


@dataclass(frozen=True)
class _GroundRequest:
    f: np.ndarray
    x: np.ndarray
    y: np.ndarray
    component: str
    options: dict

    @property
    def geometry(self) -> str:
        return _geometry_key(self.x, self.y, self.component, self.options)


def _geometry_key(x, y, component, options) -> str:
    h = hashlib.sha256()
    for a in (x, y):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(component.encode())
    h.update(repr(sorted(options.items())).encode())
    return h.hexdigest()


def frequencies_task(pb, scenario):
    """What the coupling of this case will ask of the ground (a :class:`_Failed` if the
    pass-by failed or the coupling cannot start)."""
    from railvib import run as rrun
    from railvib import scenario as sc

    if isinstance(pb, _Failed):
        return pb
    rec = _RecordingExecutor()
    try:
        built = sc.build(_without_roughness(scenario))
        with warnings.catch_warnings():  # the coupling task warns, once
            warnings.simplefilter("ignore")
            hybrid.receiver_response(pb.passby, _PairGround(built.ground), built.receiver_xy, executor=rec,
                                     **rrun.coupling_options(scenario, built, pb.passby))
    except _Planned:
        return rec.request
    except Exception as exc:
        return _Failed.of("coupling", exc)
    return _Failed("coupling: the coupling did not ask the ground for any frequency")


def _without_roughness(scenario):
    """The scenario with a smooth rail: what a frequency plan builds (the plan asks the
    pass-by already computed, the train, the receivers and the ground, never the roughness
    spectrum, whose construction is the bulk of building a scenario)."""
    import dataclasses

    return dataclasses.replace(scenario, roughness=dataclasses.replace(scenario.roughness, preset="none"))


@dataclass(frozen=True)
class _GroundTable:
    """Receptances of one ground at the union of the frequencies its cases ask for, per geometry."""

    ground_repr: str
    slowest_wave_speed: float | None
    tables: dict  # geometry key -> (f, alpha (n_f, n_pairs))
    computed: int
    seconds: float
    corrupted: tuple


def ground_task(scenario, requests: list, cache: StudyCache | None) -> _GroundTable:
    """The ground of ``scenario`` at every frequency ``requests`` ask for (per geometry)."""
    from railvib import scenario as sc

    t0 = time.perf_counter()
    ground = sc.build(scenario, train=False).ground
    _task_cores(pin=ground.evaluates_in_parallel)
    by_geometry: dict = {}
    for req in requests:
        if isinstance(req, _Failed):  # that case fails in its coupling; the others go on
            continue
        by_geometry.setdefault(req.geometry, []).append(req)
    tables, computed = {}, 0
    for geo, reqs in sorted(by_geometry.items()):
        r0 = reqs[0]
        f = np.unique(np.concatenate([r.f for r in reqs]))
        key = cache.key(ground, f, r0.x, r0.y, r0.component, r0.options) if cache is not None else ""
        alpha = cache.get(key, shape=(f.size, r0.x.size)) if cache is not None else None
        if alpha is None:
            alpha = _evaluate_spread(scenario, ground, f, r0)
            computed += 1
            if cache is not None:
                cache.put(key, alpha, cache.key_inputs(ground, f, r0.x, r0.y, r0.component, r0.options))
        tables[geo] = (f, alpha)
    return _GroundTable(repr(ground), getattr(ground, "slowest_wave_speed", None), tables, computed,
                        time.perf_counter() - t0, tuple(cache.corrupted) if cache is not None else ())


#: Frequency blocks of a ground handed to one task when a ground is spread over the workers.
GROUND_PART_BLOCKS = 4


def _evaluate_spread(scenario, ground, f, req):
    """The receptances at ``f``, the blocks of frequencies spread over the cluster's workers.

    The parts are runs of whole blocks of :data:`railvib.hybrid.GROUND_CHUNK` frequencies
    from the start of ``f``, so each block holds the same frequencies whatever the number
    of parts or workers (the ground models' integration depends, in the last digits, on
    the frequencies evaluated together): the result is the same bit for bit.  Outside a
    Dask worker, or with one part, it is evaluated here.
    """
    step = hybrid.GROUND_CHUNK * GROUND_PART_BLOCKS
    starts = list(range(0, f.size, step))
    try:
        from distributed import get_worker, worker_client

        get_worker()
    except (ImportError, ValueError):
        return hybrid._evaluate_ground(ground, f, req.x, req.y, req.component, req.options, None, None)
    if len(starts) <= 1:
        return hybrid._evaluate_ground(ground, f, req.x, req.y, req.component, req.options, None, None)
    with worker_client() as client:  # this task leaves its thread to the parts meanwhile
        futures = [client.submit(ground_part_task, scenario, f[k:k + step], req.x, req.y, req.component,
                                 req.options, key=f"groundpart-{_sha(repr(ground), f[k:k + step].tolist(), req.geometry)}",
                                 pure=False)
                   for k in starts]
        parts = client.gather(futures)
    return np.concatenate(parts, axis=0)


def ground_part_task(scenario, f, x, y, component, options) -> np.ndarray:
    """Receptances of a scenario's ground at a run of frequency blocks (a part of a ground)."""
    from railvib import scenario as sc

    ground = sc.build(scenario, train=False).ground
    _task_cores(pin=ground.evaluates_in_parallel)
    return hybrid._evaluate_ground(ground, f, x, y, component, options, None, None)


def run_tables():
    """``(summary, receiver_table)``: the functions behind ``railvib run``'s ``summary.json``
    and ``receivers.csv``, so that a study's cases report exactly what a run does (they
    live in ``railvib.report.data`` where railvib has a report package, else in
    ``railvib.run``)."""
    import importlib

    try:
        data = importlib.import_module("railvib.report.data")
    except ImportError:
        data = importlib.import_module("railvib.run")
    return data._summary, data._receiver_table


class _PairGround(GroundModel):
    """A ground seen through its sleeper-receiver pairs only: the coupling then asks
    for ``transfer_receptance(f, x, y)`` at the pairs, the one form the study's tables
    hold (an axisymmetric ground's ``surface_receptance(f, r)`` by distance is hidden)."""

    def __init__(self, ground):
        self._ground = ground

    def __repr__(self) -> str:
        return repr(self._ground)

    def transfer_receptance(self, f, x, y, component: str = "zz", **options):
        return self._ground.transfer_receptance(f, x, y, component, **options)

    @property
    def evaluates_in_parallel(self) -> bool:
        return bool(getattr(self._ground, "evaluates_in_parallel", False))

    @property
    def slowest_wave_speed(self) -> float | None:
        return getattr(self._ground, "slowest_wave_speed", None)


class TabulatedGround(GroundModel):
    """A ground model that returns receptances computed before (a :class:`_GroundTable`),
    exactly, at the frequencies and positions they were computed for; anything else is
    an error (the study planned the wrong frequencies)."""

    def __init__(self, table: _GroundTable):
        self._table = table

    @property
    def slowest_wave_speed(self) -> float | None:
        """The slowest wave speed of the ground the table was computed from, m/s."""
        return self._table.slowest_wave_speed

    def __repr__(self) -> str:
        return self._table.ground_repr

    def transfer_receptance(self, f, x, y, component: str = "zz", **options):
        geo = _geometry_key(x, y, component, options)
        if geo not in self._table.tables:
            raise RuntimeError("sweep: the coupling asked the tabulated ground for positions it was "
                               "not computed at")
        f_table, alpha = self._table.tables[geo]
        f = np.asarray(f, dtype=float)
        rows = np.clip(np.searchsorted(f_table, f), 0, f_table.size - 1)
        if not np.array_equal(f_table[rows], f):
            raise RuntimeError("sweep: the coupling asked the tabulated ground for frequencies it was "
                               "not computed at")
        return alpha[rows]


def coupling_task(pb: _PassByResult, table: _GroundTable, scenario, case_index: int, case_key: str,
                  parameters: dict) -> CaseResult:
    """One case: the receiver response on the tabulated ground, criteria and summary."""
    from railvib import run as rrun
    from railvib import scenario as sc

    t0 = time.perf_counter()
    if isinstance(pb, _Failed):
        raise StageFailed(pb.message)
    _task_cores()
    built = sc.build(scenario)
    a = scenario.analysis
    response = hybrid.receiver_response(pb.passby, TabulatedGround(table), built.receiver_xy,
                                        **rrun.coupling_options(scenario, built, pb.passby))
    criteria = rrun.evaluate_criteria(response, a.criteria, passage=a.passage_normalisation,
                                      iso2631_axis=a.iso2631_axis,
                                      iso2631_multiplying_factor=a.iso2631_multiplying_factor,
                                      fta_category=a.fta_category, fta_events=a.fta_events)
    run = rrun.ScenarioRun(scenario=scenario, built=built, passby=pb.passby, response=response,
                           criteria=criteria, stage_seconds={})
    summary = run_tables()[0](run)
    from railvib.io import jsonable

    receivers = jsonable(summary["receivers"])
    passage = response.band_levels_passage
    return CaseResult(
        index=case_index, key=case_key, parameters=jsonable(parameters), receivers=receivers,
        receiver_xy=response.receivers.tolist(), band_nominal=response.bands.nominal.tolist(),
        band_levels=response.band_levels.tolist(),
        band_levels_passage=None if passage is None else passage.tolist(),
        band_acceleration_levels=response.band_acceleration_levels(
            passage=passage is not None and a.passage_normalisation).tolist(),
        reference=float(response.reference), basis=summary["levels"]["basis"],
        criteria={k: c["description"] for k, c in criteria.items()},
        stats={"coupling_seconds": time.perf_counter() - t0, "passby_seconds": pb.seconds,
               "passby_computed": pb.computed, "ground_seconds": table.seconds,
               "ground_computed": table.computed,
               "corrupted": sorted(set(pb.corrupted) | set(table.corrupted))})


# ---------------------------------------------------------------------------
# The graph and the driver
# ---------------------------------------------------------------------------


def _sha(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=repr).encode())
        h.update(b"\0")
    return h.hexdigest()[:32]


def _ground_id(scenario) -> str:
    """What a ground task's receptances depend on beyond the frequencies: the ground
    section (and, for the 2.5D BE mesh built from them, the receivers and fmax)."""
    from railvib import __version__

    d = scenario.to_dict()
    extra = {}
    if scenario.ground.model == "bem25d":
        extra = {"receivers": d.get("receivers"), "fmax": scenario.analysis.fmax}
    return _sha(__version__, d["ground"], extra)


#: Dask settings of the default local cluster: its background work, which costs CPU
#: time in proportion to the wall time (a study on a busy machine pays it longest), cut
#: from about 0.17 to 0.04 core-seconds per second: no statistical profiler of the
#: tasks (the dashboard's profile page stays empty), the event loop's watchdog, the
#: system monitor and the nannies' memory checks less often.  A cluster of your own
#: keeps its own settings.
QUIET_CLUSTER = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "200ms",
                 "distributed.admin.system-monitor.interval": "2s",
                 "distributed.worker.memory.monitor-interval": "1s"}


def local_cluster(workers: int | None = None):
    """A :class:`distributed.LocalCluster` sized for the compiled core (see the module doc):
    ``workers`` single-threaded worker processes (default one per core), each task on
    ``cores // workers`` cores, with the background work of :data:`QUIET_CLUSTER`."""
    from distributed import LocalCluster

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    n = cores if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"workers = {workers!r}: must be a positive integer (worker processes)")
    per_task = max(1, cores // n)
    env = {name: str(per_task) for name in _THREAD_VARIABLES}
    env["RAILVIB_TASK_CORES"] = str(per_task)
    # The workers import this railvib (a source tree on the path included).
    import railvib

    here = str(Path(railvib.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([here] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                                  if p and p != here])
    import dask

    with dask.config.set(QUIET_CLUSTER):  # read as the scheduler, nannies and workers start
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=env,
                            dashboard_address=":0", scheduler_port=0, silence_logs=40)


def _record_path(out_dir: Path, case: Case) -> Path:
    return out_dir / "cases" / f"{case.key}.json"


def _write_record(path: Path, result: CaseResult) -> None:
    import tempfile

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        json.dump(result.to_json(), fh)
    os.replace(tmp, path)


def _read_record(path: Path, case: Case) -> CaseResult | None:
    try:
        data = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError):
        return None
    return _record_from(data, case)


def _record_from(data, case: Case) -> CaseResult | None:
    """The CaseResult of a record, for this case (its index in this study), or None."""
    try:
        from railvib.io import jsonable

        result = CaseResult.from_json(dict(data, index=case.index, parameters=jsonable(case.parameters)))
    except (TypeError, ValueError):
        return None
    return result if result.key == case.key else None


def run(study, client=None, cache=None, *, out_dir=None, workers: int | None = None,
        progress: bool = True) -> StudyResult:
    """Run a study on dask.distributed and return its :class:`StudyResult`.

    Parameters
    ----------
    study : Study or str or path
        A :class:`railvib.sweep.Study`, or a study file / text (:func:`load_study`).
    client : distributed.Client, optional
        Your client (a notebook's, a cluster's).  Default: a :func:`local_cluster`
        with ``workers`` processes, closed at the end.
    cache : StudyCache or path, optional
        The shared cache of ground receptances and pass-bys (a folder all workers see).
    out_dir : path, optional
        Each finished case is recorded in ``out_dir/cases/`` as it arrives; a re-run
        with the same folder takes the recorded cases and runs only the missing ones.
        The tables and the page are written there at the end (:meth:`StudyResult.write`).

    A failed case (its pass-by, ground or coupling raised) is listed in
    ``failures`` with its parameters and error; the other cases go on.
    """
    from railvib.sweep.study import load_study

    t0 = time.perf_counter()
    if not isinstance(study, Study):
        study = load_study(study)
    if cache is not None and not isinstance(cache, StudyCache):
        cache = StudyCache(cache)
    out = None if out_dir is None else Path(os.path.abspath(os.fspath(out_dir)))
    done: dict[int, CaseResult] = {}
    if out is not None:
        for case in study.cases:
            path = _record_path(out, case)
            if path.is_file():
                rec = _read_record(path, case)
                if rec is not None:
                    rec.stats["resumed"] = True
                    done[case.index] = rec
    resumed = len(done)
    cached = 0
    if cache is not None:
        for case in study.cases:
            if case.index not in done:
                data = cache.get_case(case.key)
                rec = None if data is None else _record_from(data, case)
                if rec is not None:
                    rec.stats["cached"] = True
                    done[case.index] = rec
                    cached += 1
                    if out is not None:
                        _write_record(_record_path(out, case), rec)
    todo = [c for c in study.cases if c.index not in done]
    own = None
    dashboard = None
    failures: list[CaseFailure] = []
    tasks = {"passby": 0, "frequencies": 0, "ground": 0, "coupling": 0}
    try:
        if todo:
            if client is None:
                from distributed import Client

                own = local_cluster(workers)
                client = Client(own)
            dashboard = getattr(client, "dashboard_link", None)
            if progress:
                print(f"railvib sweep: {len(todo)} of {len(study.cases)} cases to run on "
                      f"{len(client.scheduler_info(n_workers=-1)['workers'])} workers; dashboard: "
                      f"{dashboard or 'not available (pip install bokeh)'}", file=sys.stderr, flush=True)
            futures, tasks, others = _submit(client, study.cases, todo, cache)
            _collect(futures, others if progress else [], todo, done, failures, out, cache, progress,
                     len(study.cases), resumed + cached)
            del others
    finally:
        if own is not None:
            client.close()
            own.close()
    cases = [done[i] for i in sorted(done)]
    computed = {"ground": 0, "passby": 0}
    seen_ground, seen_passby = set(), set()
    corrupted: list = []
    for r in cases:
        s = r.stats
        if s.get("resumed") or s.get("cached"):
            continue
        if s.get("ground_key") not in seen_ground:
            seen_ground.add(s.get("ground_key"))
            computed["ground"] += s.get("ground_computed", 0)
        if s.get("passby_key") not in seen_passby:
            seen_passby.add(s.get("passby_key"))
            computed["passby"] += int(bool(s.get("passby_computed")))
        corrupted += [c for c in s.get("corrupted", []) if c not in corrupted]
    if cache is not None:
        corrupted += [c for c in cache.corrupted if c not in corrupted]
    result = StudyResult(study=study, cases=cases, failures=sorted(failures, key=lambda f: f.index),
                         tasks=tasks, computed=computed, resumed=resumed, corrupted=corrupted,
                         seconds=time.perf_counter() - t0, dashboard=dashboard, cached=cached)
    for c in corrupted:  # the workers warned in their processes; once here for the study
        warnings.warn(f"cache entry {c}: corrupted (it did not match its record); recomputed and "
                      "replaced", RuntimeWarning, stacklevel=2)
    if out is not None:
        result.write(out)
    return result


def _submit(client, all_cases, todo, cache):
    """Submit the graph of the cases ``todo``; the coupling futures by case index and the task counts.

    A ground is evaluated at the union of the frequencies of all the study's cases on it
    (also those already finished), so that a case's result does not depend on which
    other cases are still to run (the ground models' integration depends, in the last
    digits, on the frequencies evaluated together): a resumed study gives the same
    numbers as one run at once, and finds the ground in the cache.
    """
    passby_futures: dict = {}
    plans: dict = {}
    groups: dict = {}
    todo_grounds = {_ground_id(c.scenario) for c in todo}
    for case in all_cases:
        if _ground_id(case.scenario) not in todo_grounds:
            continue
        s = case.scenario
        pk = passby_key(s)
        if pk not in passby_futures:
            passby_futures[pk] = client.submit(passby_task, s, pk, cache, key=f"passby-{pk[:32]}",
                                               pure=False)
        fk = _sha("frequencies", pk, s.to_dict()["receivers"], s.to_dict()["analysis"], _ground_id(s))
        plans[case.index] = (pk, fk, client.submit(frequencies_task, passby_futures[pk], s,
                                                   key=f"frequencies-{fk}", pure=False))
        groups.setdefault(_ground_id(s), []).append(case)
    ground_futures = {}
    ground_of = {}
    for gid, members in groups.items():
        fkeys = sorted({plans[c.index][1] for c in members})
        gk = _sha("ground", gid, fkeys)
        reqs = [plans[c.index][2] for c in members]
        ground_futures[gk] = client.submit(ground_task, members[0].scenario, reqs, cache,
                                           key=f"ground-{gk}", pure=False)
        for c in members:
            ground_of[c.index] = gk
    futures = {}
    for case in todo:
        pk = plans[case.index][0]
        gk = ground_of[case.index]
        futures[case.index] = (client.submit(
            coupling_task, passby_futures[pk], ground_futures[gk], case.scenario, case.index, case.key,
            case.parameters, key=f"coupling-{case.key}", pure=False), pk, gk)
    counts = {"passby": len(passby_futures), "frequencies": len({p[1] for p in plans.values()}),
              "ground": len(ground_futures), "coupling": len(futures)}
    others = list(passby_futures.values()) + [p[2] for p in plans.values()] + list(ground_futures.values())
    return futures, counts, others


def _collect(futures, others, todo, done, failures, out, cache, progress, n_total, resumed) -> None:
    """Take the coupling results as they finish (recorded at once), failures with their parameters;
    the progress line counts the cases and all the tasks (``others``: the shared ones)."""
    from distributed import as_completed

    from railvib._progress import ProgressLine

    line = ProgressLine("railvib sweep") if progress else None
    by_future = {fut.key: (idx, pk, gk) for idx, (fut, pk, gk) in futures.items()}
    cases = {c.index: c for c in todo}
    n_done = 0
    for fut in as_completed([f for f, _, _ in futures.values()]):
        idx, pk, gk = by_future[fut.key]
        case = cases[idx]
        if fut.status == "error":
            exc = fut.exception()
            text = str(exc) if isinstance(exc, StageFailed) else f"{type(exc).__name__}: {exc}"
            failures.append(CaseFailure(idx, case.key, dict(case.parameters), text))
            if progress:
                print(f"railvib sweep: case {idx} ({case.label()}) failed: {text}", file=sys.stderr,
                      flush=True)
        elif fut.status == "cancelled":
            failures.append(CaseFailure(idx, case.key, dict(case.parameters), "cancelled"))
        else:
            result = fut.result()
            result.stats.update(passby_key=pk, ground_key=gk)
            done[idx] = result
            if out is not None:
                _write_record(_record_path(out, case), result)
            if cache is not None:
                cache.put_case(case.key, result.to_json())
        fut.release()
        n_done += 1
        if line is not None:
            shared = sum(f.done() for f in others)
            line((resumed + n_done) / n_total,
                 f"{resumed + n_done} of {n_total} cases, {len(failures)} failed, "
                 f"{shared + n_done} of {len(others) + len(futures)} tasks")
