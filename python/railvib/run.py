"""Run a scenario end to end: time domain -> ground -> receivers -> criteria -> report.

:func:`run_scenario` is what ``railvib run SCENARIO.toml --out DIR`` and
``railvib run --preset NAME --out DIR`` do:

1. build the physical objects of the scenario (:func:`railvib.scenario.build`);
2. simulate the pass-by (:func:`railvib.timedomain.simulate`);
3. couple the sleeper forces with the ground mobilities at each receiver
   (:func:`railvib.hybrid.receiver_response`);
4. evaluate the criteria the scenario asks for (:func:`evaluate_criteria`);
5. write the report folder atomically (:func:`railvib.report.write_run_report`:
   the files it writes are listed there).

The warnings the run raises (a record shorter than the train's passage, an
under-resolved boundary-element mesh, ...) are kept in
:attr:`ScenarioRun.warnings` (and still shown as usual), the caveats of the
method (a ground evaluated on a coarser grid and interpolated) in
:attr:`ScenarioRun.caveats`, and what the ground cache had in
:attr:`ScenarioRun.ground_cache`: the report shows all three at its top.
"""

from __future__ import annotations

import contextlib
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from railvib import criteria as crit
from railvib._progress import ProgressLine
from railvib import hybrid, spectra
from railvib.io import _check_target, _out_path
from railvib.io import remove_stale_temp_folders

if TYPE_CHECKING:
    from railvib.scenario import BuiltScenario, Scenario
    from railvib.sweep.cache import StudyCache
    from railvib.timedomain import PassBy

__all__ = ["ScenarioRun", "run_scenario", "evaluate_criteria", "write_run_report"]


@dataclass(frozen=True)
class ScenarioRun:
    """Everything a scenario run produced (and what produced it)."""

    scenario: Scenario
    built: BuiltScenario
    passby: PassBy
    response: hybrid.ReceiverResponse
    criteria: dict
    stage_seconds: dict
    #: The warnings railvib raised during the run, one text each, in order.
    warnings: tuple = ()
    #: Caveats of the method in this run (e.g. the ground interpolated between
    #: the frequencies it was evaluated at), one text each.
    caveats: tuple = ()
    #: What the ground cache had: ``{"used": bool, "hit": bool, "directory": str or
    #: None, "entries": [paths]}`` (``used`` False: the run had no cache), and with a
    #: cache that keeps pass-bys (:class:`railvib.sweep.StudyCache`) ``"passby": {"hit":
    #: bool, "entry": path or None}``.
    ground_cache: dict = field(default_factory=lambda: {"used": False})
    #: The vibration map of ``[receivers.grid]`` (:class:`railvib.maps.VibrationMap`), or None.
    vibration_map: Any = None


def _stage(progress, message: str) -> None:
    if progress:
        print(f"railvib: {message}", file=sys.stderr, flush=True)


def evaluate_criteria(response: hybrid.ReceiverResponse, names, *, passage: bool = True,
                      iso2631_axis: str = "z", iso2631_multiplying_factor=1.0,
                      fta_category: str = "category_2", fta_events: str = "frequent") -> dict:
    """Criteria values and margins for every receiver of ``response``.

    Parameters
    ----------
    response : railvib.hybrid.ReceiverResponse
    names : sequence of str
        Criteria (see :data:`railvib.scenario.CRITERIA`): ``"iso2631_1989"``
        (third-octave velocity against the ISO 2631-2:1989 base curve times the
        multiplying factor; margin = max over the 1-80 Hz bands of level minus
        curve, dB), ``"fta"`` (overall velocity level in VdB re 1 micro-inch/s
        against the FTA limit of the category and event class; margin in dB),
        ``"iso2631_wm"`` (Wm-weighted r.m.s. acceleration, m/s^2, no limit),
        ``"din4150"`` (KB_Fmax from the velocity history, no limit applied here)
        and ``"vdv"`` (vibration dose value with Wb, m/s^1.75, over the record).
    passage : bool
        Judge the levels normalised to the passage time t_v (thesis ch. 5; the
        default, when the response has t_v) or averaged over T.  The band
        levels, the FTA level and the Wm-weighted value are all on that basis.

    Returns
    -------
    dict: criterion name -> {"curve" or "limit", "values" per receiver,
    "margins_db" per receiver where a limit exists, "description"}.
    """
    r = response
    passage = passage and r.band_levels_passage is not None
    levels = r.band_levels_passage if passage else r.band_levels
    assert levels is not None  # passage only when the response has passage levels
    basis = "normalised to t_v" if passage else "over T"
    out = {}
    bands = r.bands
    for name in names:
        if name == "iso2631_1989":
            in_range = (bands.nominal >= 1.0) & (bands.nominal <= 80.0)
            # +inf outside 1-80 Hz: the curve sets no limit there.
            curve_db = np.full(bands.centre.size, np.inf)
            curve_db[in_range] = spectra.db_amplitude(crit.iso2631_base_curve(
                bands.centre[in_range], axis=iso2631_axis, quantity="velocity",
                multiplying_factor=iso2631_multiplying_factor), r.reference)
            diff = levels - curve_db[None, :]
            margins = np.max(diff, axis=1)
            worst = bands.nominal[np.argmax(diff, axis=1)]
            out[name] = {
                "description": (f"ISO 2631-2:1989 base curve ({iso2631_axis} axis) x "
                                f"{iso2631_multiplying_factor}, third-octave r.m.s. velocity, "
                                f"dB re {r.reference:g} m/s, 1-80 Hz"),
                "curve_db": curve_db, "margins_db": margins, "worst_band_hz": worst,
            }
        elif name == "fta":
            rms = np.sqrt(np.sum(spectra.from_db_power(levels, r.reference), axis=1))
            vdb = crit.velocity_to_vdb(rms)
            limit = crit.fta_criteria().limit(fta_category, fta_events, "vibration")
            out[name] = {
                "description": (f"FTA ground-borne vibration, {fta_category}, {fta_events} events: "
                                f"overall velocity level, VdB re 1 micro-inch/s, limit {limit} VdB"),
                "values": vdb, "limit": limit,
                "margins_db": vdb - limit if limit is not None else None,
            }
        elif name == "iso2631_wm":
            aw = crit.weighted_rms_from_psd(r.frequency, r.psd, "wm", quantity="velocity")
            if passage:
                assert r.passage_time is not None
                aw = aw * np.sqrt(r.duration / r.passage_time)
            out[name] = {"description": f"ISO 2631-2:2003 Wm-weighted r.m.s. acceleration {basis}, m/s^2",
                         "values": aw}
        elif name in ("din4150", "vdv") and (r.velocity_receivers is not None
                                             and r.velocity_receivers.size != r.receivers.shape[0]):
            raise ValueError(f"criteria: {name!r} is judged on the velocity histories, but the response "
                             f"keeps them for {r.velocity_receivers.size} of its {r.receivers.shape[0]} "
                             "receivers; pass velocity_receivers with every receiver to receiver_response")
        elif name == "din4150":
            kb = np.array([float(np.max(crit.kb_fmax(r.time, vel))) for vel in r.velocity])
            out[name] = {"description": "DIN 4150-2 KB_Fmax (tau = 0.125 s) of the velocity history, m/s",
                         "values": kb}
        elif name == "vdv":
            dt = r.time[1] - r.time[0]
            values = np.array([float(crit.vdv(r.time, np.gradient(vel, dt), "wb")) for vel in r.velocity])
            out[name] = {"description": "vibration dose value (Wb weighting) over the record, m/s^1.75",
                         "values": values}
        else:
            raise ValueError(f"criteria: unknown criterion {name!r}")
    return out


def _ground_progress():
    """``progress(done, total)`` for the ground evaluation, as one progress line."""
    line = ProgressLine("railvib: ground")
    return lambda done, total: line(done / total, f"{done} of {total} frequencies")


def _ground_executor(workers: int | None):
    """A process pool for the ground evaluation (``workers`` processes), or none.

    Leaving the ``with`` block normally waits for the workers; leaving it by an
    exception (an error, Ctrl-C, SIGTERM turned into
    :class:`railvib._lifecycle.Interrupted`) cancels the pending blocks and
    kills the workers at once.  Workers ignore SIGINT (this process decides)
    and die with this process, even when it is killed
    (:func:`railvib._lifecycle.worker_initializer`).  On Linux they are forked:
    by far the cheapest start ("spawn" and "forkserver" workers import numpy,
    scipy and railvib again: 35-40 s to the first result on a loaded 2-core
    machine where forked workers took 0.9 s), and safe because the compiled
    core runs in a forked child (tests/test_fork_safety.py).
    """
    import contextlib
    import multiprocessing
    import os

    n = os.cpu_count() or 1 if workers is None else workers
    if n <= 1:
        return contextlib.nullcontext(None)
    return _stoppable_pool(n, multiprocessing.get_context(
        "fork" if sys.platform.startswith("linux") else None))


def _stoppable_pool(n: int, context):
    import contextlib
    import os
    from concurrent.futures import ProcessPoolExecutor

    from railvib import _lifecycle

    @contextlib.contextmanager
    def pool_block():
        pool = ProcessPoolExecutor(max_workers=n, mp_context=context,
                                   initializer=_lifecycle.worker_initializer,
                                   initargs=(os.getpid(),))
        with _lifecycle.pool_in_use(pool):
            try:
                yield pool
            except BaseException:
                _lifecycle.stop_pool(pool)
                raise
            pool.shutdown(wait=True)

    return pool_block()


class _CacheLookups:
    """A :class:`railvib.hybrid.GroundCache` seen through: every ``get`` of the run
    is recorded (key, found) so that the report can say what the cache had."""

    def __init__(self, cache: hybrid.GroundCache):
        self._cache = cache
        self.lookups: list[tuple[str, bool]] = []

    def __getattr__(self, name):
        return getattr(self._cache, name)

    def get(self, key: str, shape: tuple | None = None):
        value = self._cache.get(key, shape=shape)
        self.lookups.append((key, value is not None))
        return value

    def said(self) -> dict:
        """``ScenarioRun.ground_cache``: whether every ground lookup was found, and where."""
        directory = self._cache.directory
        paths = [str(self._cache.path(k)) for k, _ in self.lookups] if directory is not None else []
        said: dict[str, Any] = {
            "used": True, "hit": bool(self.lookups) and all(found for _, found in self.lookups),
            "lookups": len(self.lookups), "found": sum(found for _, found in self.lookups),
            "directory": None if directory is None else str(directory), "entries": paths}
        if self.passby is not None:
            said["passby"] = self.passby
        return said

    #: The pass-by lookup, ``{"hit": bool, "entry": path or None}`` (None: none was made).
    passby: dict | None = None

    @property
    def keeps_passbys(self) -> bool:
        """Whether the cache stores pass-bys too (a :class:`railvib.sweep.StudyCache`)."""
        return hasattr(self._cache, "get_passby")

    def get_passby(self, key: str):
        study = cast("StudyCache", self._cache)
        passby = study.get_passby(key)
        paths = study.passby_paths(key)
        self.passby = {"hit": passby is not None, "entry": None if paths is None else str(paths[0])}
        return passby

    def put_passby(self, key: str, passby, inputs: dict) -> None:
        cast("StudyCache", self._cache).put_passby(key, passby, inputs)


def _passby(scenario, built, cache: _CacheLookups | None, progress: bool):
    """The scenario's time-domain pass-by: from ``cache`` when it keeps pass-bys (a
    :class:`railvib.sweep.StudyCache`, keyed by :func:`railvib.sweep.cache.passby_key`:
    train, track, roughness and its seed, time step, lengths, top frequency, railvib
    version; each entry checked against its record, a damaged one recomputed), else
    simulated (and stored there)."""
    from railvib import timedomain

    key = None
    if cache is not None and cache.keeps_passbys:
        from railvib.sweep.cache import passby_key

        key = passby_key(scenario)
        passby = cache.get_passby(key)
        if passby is not None:
            _stage(progress, "time-domain pass-by: from the cache")
            return passby
    _stage(progress, "time-domain pass-by ...")
    passby = timedomain.simulate(**built.simulate_kwargs(), progress=progress,
                                 max_frequency=scenario.analysis.fmax)
    if cache is not None and key is not None:
        from railvib.sweep.cache import passby_inputs

        cache.put_passby(key, passby, passby_inputs(scenario))
    return passby


@contextlib.contextmanager
def _recorded_warnings():
    """Collect the warnings railvib raises inside the block (a list of texts,
    yielded) and pass every warning on to the filters outside as usual."""
    import railvib

    package = str(Path(railvib.__file__).resolve().parent)
    texts: list[str] = []
    caught: list = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield texts
    finally:
        for w in caught:
            from_railvib = str(Path(w.filename).resolve()).startswith(package)
            # numpy's floating-point notes ("divide by zero encountered in ...") say
            # nothing to the reader of a report: the results are checked finite.
            if from_railvib and not issubclass(w.category, DeprecationWarning) \
                    and "encountered in" not in str(w.message):
                text = " ".join(str(w.message).split())
                if text not in texts:
                    texts.append(text)
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)


def _ground_grid_caveat(built, response: hybrid.ReceiverResponse) -> str | None:
    """The caveat of a ground evaluated on a coarser grid than the force spectra
    (:func:`railvib.hybrid.ground_frequency_grid`), or None when it was evaluated
    at every analysis frequency."""
    r = response
    f = r.frequency
    dist = np.hypot(r.receivers[:, None, 0] - r.sleeper_positions[None, :], r.receivers[:, None, 1])
    slowest = getattr(built.ground, "slowest_wave_speed", None)
    grid = hybrid.ground_frequency_grid(f, float(np.max(dist)), slowest, r.inputs.get("ground_frequency_step"))
    if grid is None:
        return None
    step = grid[1] - grid[0]
    text = (f"the ground was evaluated at {grid.size} frequencies (step {step:.3g} Hz) and interpolated in "
            f"log-magnitude and unwrapped phase to the {f.size} lines of the force spectra "
            f"(step {f[1] - f[0]:.3g} Hz)")
    if built.scenario.ground.model == "febe25d" and built.scenario.ground.frequency_step is None:
        return text + ("; the default step of an FE-BE tunnel: the phase of the slowest wave "
                       f"({slowest:.4g} m/s) changes by 0.4 pi between evaluated frequencies over the farthest "
                       "path from the load point to a receiver (ground.frequency_step sets another)")
    if r.inputs.get("ground_frequency_step") is not None:
        return text + "; the step was set by the caller"
    return text + (f"; the step keeps the phase change of the slowest wave ({slowest:.4g} m/s) over the "
                   f"farthest sleeper ({float(np.max(dist)):.3g} m) below 0.4 pi between evaluated "
                   "frequencies (measured on the two-layer ground: 0.25 Hz steps keep the interpolation "
                   "error below 0.2 % of the largest sleeper mobility)")


def _ground_frequency_step(scenario, built, passby) -> float | None:
    """The scenario's ground frequency step (railvib.scenario.ground_frequency_step: the
    given one, or an FE-BE tunnel's default over the farthest sleeper of the pass-by from
    the receivers and the map's grid corners)."""
    from railvib import scenario as sc

    spec = scenario.ground
    if spec.frequency_step is not None or spec.model != "febe25d" or passby is None:
        return spec.frequency_step
    pts = np.array(built.receiver_xy, dtype=float).reshape(-1, 2)
    g = scenario.receiver_grid
    if g is not None:
        pts = np.vstack([pts, [(x, y) for x in (min(g.x), max(g.x)) for y in (min(g.y), max(g.y))]])
    xs = np.asarray(passby.sleeper_positions, dtype=float)
    far = float(np.max(np.hypot(pts[:, None, 0] - xs[None, [0, -1]], pts[:, None, 1])))
    return sc.ground_frequency_step(spec, built.ground, far)


def coupling_options(scenario, built, passby) -> dict:
    """The keyword arguments of :func:`railvib.hybrid.receiver_response` for a scenario's
    pass-by (analysis range, dB reference, passage time, record length, loaded disc,
    force copies, the receivers whose velocity histories are kept: all): what
    :func:`run_scenario` couples with, for the stages run alone."""
    a = scenario.analysis
    duration = a.record_duration
    if duration is not None and duration < hybrid.copied_record_duration(
            passby, built.speed, a.force_copies_before, a.force_copies_after):
        duration = None  # the simulated record (with its copies) is already longer than asked
    return {"fmin": a.fmin, "fmax": a.fmax, "reference": a.reference_velocity,
            "train_length": built.train.length, "speed": built.speed, "duration": duration,
            "ground_options": {"load_radius": a.disc_radius} if a.disc_radius else None,
            "force_copies_before": a.force_copies_before, "force_copies_after": a.force_copies_after,
            "ground_frequency_step": _ground_frequency_step(scenario, built, passby),
            # every receiver of a scenario keeps its velocity history (the report and the
            # history criteria use them; a scenario lists its receivers one by one)
            "velocity_receivers": np.arange(len(built.receiver_xy))}


def _grid_map(scenario, built, passby, pool, progress: bool, cache):
    """The vibration map of the scenario's ``[receivers.grid]`` (:func:`railvib.maps.map_response`:
    the coupling in bounded memory, no velocity histories), with the plain receivers' options."""
    from railvib import maps

    g = scenario.receiver_grid
    grid = maps.receiver_grid(g.x, g.y)
    _stage(progress, f"vibration map: {len(g.x)} x {len(g.y)} = {grid.points.shape[0]} receivers ...")
    options = coupling_options(scenario, built, passby)
    del options["velocity_receivers"]
    return maps.map_response(passby, built.ground, grid, executor=pool, cache=cache,
                             progress=_ground_progress() if progress else None, **options)


def run_scenario(scenario, out_dir=None, *, progress: bool = True,
                 workers: int | None = None, cache: hybrid.GroundCache | None = None,
                 force: bool = False) -> ScenarioRun:
    """Run a scenario (a :class:`railvib.scenario.Scenario`) and write its report to ``out_dir``.

    ``out_dir=None`` runs without writing.  The output folder is checked before
    the (long) computation so that a bad path fails at once.  ``workers``:
    processes for the ground evaluation (default: one per core; 1 = serial).
    ``cache``: a :class:`railvib.hybrid.GroundCache` shared between runs (the
    regular and joint cases of one ground reuse the same transfer functions); a
    :class:`railvib.sweep.StudyCache` (what ``railvib run --cache DIR`` opens) keeps
    the time-domain pass-by too, so that a run repeated with other receivers,
    criteria or outputs simulates nothing.
    ``force``: replace an existing non-empty ``out_dir`` even if railvib did not
    write it (without, such a folder is refused; a railvib output folder is
    always replaced, atomically).
    """
    from railvib import scenario as sc

    if not isinstance(scenario, sc.Scenario):
        raise ValueError(f"scenario = {scenario!r}: must be a railvib.scenario.Scenario")
    if out_dir is not None:
        _check_target(_out_path(out_dir), force=force)
        remove_stale_temp_folders(out_dir)
    stages = {}
    t0 = time.perf_counter()
    watched = _CacheLookups(cache) if cache is not None else None
    with _recorded_warnings() as warned:
        built = sc.build(scenario)
        a = scenario.analysis
        _stage(progress, f"scenario '{scenario.name}': {built.train.length:.1f} m train at "
                         f"{built.speed:g} m/s, {len(built.receiver_xy)} receivers")
        t1 = time.perf_counter()
        passby = _passby(scenario, built, watched, progress)
        stages["time_domain"] = time.perf_counter() - t1
        _stage(progress, f"pass-by done in {stages['time_domain']:.1f} s; ground transfer functions "
                         f"and coupling ...")
        t1 = time.perf_counter()
        # A ground that uses every core itself (the 2.5D BE solver) runs in this process.
        with _ground_executor(1 if built.ground.evaluates_in_parallel else workers) as pool:
            response = hybrid.receiver_response(
                passby, built.ground, built.receiver_xy, **coupling_options(scenario, built, passby),
                executor=pool, progress=_ground_progress() if progress else None,
                cache=cast("hybrid.GroundCache | None", watched))
            stages["ground_and_coupling"] = time.perf_counter() - t1
            vibration_map = None
            if scenario.receiver_grid is not None:
                t1 = time.perf_counter()
                vibration_map = _grid_map(scenario, built, passby, pool, progress,
                                          cast("hybrid.GroundCache | None", watched))
                stages["map"] = time.perf_counter() - t1
        criteria = evaluate_criteria(response, a.criteria, passage=a.passage_normalisation,
                                     iso2631_axis=a.iso2631_axis,
                                     iso2631_multiplying_factor=a.iso2631_multiplying_factor,
                                     fta_category=a.fta_category, fta_events=a.fta_events)
    caveat = _ground_grid_caveat(built, response)
    run = ScenarioRun(scenario=scenario, built=built, passby=passby, response=response,
                      criteria=criteria, stage_seconds=stages, warnings=tuple(warned),
                      caveats=(caveat,) if caveat else (),
                      ground_cache=watched.said() if watched is not None else {"used": False},
                      vibration_map=vibration_map)
    if out_dir is not None:
        _stage(progress, f"writing {out_dir} ...")
        t1 = time.perf_counter()
        write_run_report(run, out_dir, force=force)
        stages["report"] = time.perf_counter() - t1
    stages["total"] = time.perf_counter() - t0
    _stage(progress, f"done in {stages['total']:.1f} s")
    return run


def write_run_report(run: ScenarioRun, out_dir, *, force: bool = False) -> Path:
    """Write the report folder of a scenario run atomically; returns its path
    (:func:`railvib.report.write_run_report`, where the files are listed)."""
    from railvib import report

    return report.write_run_report(run, out_dir, force=force)
