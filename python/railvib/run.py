"""Run a scenario end to end: time domain -> ground -> receivers -> criteria -> report.

:func:`run_scenario` is what ``railvib run SCENARIO.toml --out DIR`` and
``railvib run --preset NAME --out DIR`` do:

1. build the physical objects of the scenario (:func:`railvib.scenario.build`);
2. simulate the pass-by (:func:`railvib.timedomain.simulate`);
3. couple the sleeper forces with the ground mobilities at each receiver
   (:func:`railvib.hybrid.receiver_response`);
4. evaluate the criteria the scenario asks for (:func:`evaluate_criteria`);
5. write the report folder atomically (:func:`write_run_report`).

Files written to DIR:

- ``receiver_levels.csv``: third-octave r.m.s. velocity levels per receiver
  (dB re the scenario's reference) and acceleration levels (dB re 1e-6
  m/s^2), over the averaging time T and, if normalised, over the passage
  time t_v (thesis ch. 5; a standing train, speed 0, has no t_v: its levels
  are over T only, here and in results.npz and summary.json);
- ``receiver_psd.csv``: narrow-band velocity PSD per receiver, (m/s)^2/Hz,
  on the grid ``[outputs] spectra`` asks for (``"ground"``, the default: the
  frequencies the ground was evaluated at; ``"full"``: the fine grid of the
  force spectra; ``"bands"``: not written);
- ``criteria.csv``: the criterion curves in the same bands;
- ``receivers.csv``: one row per receiver: name, x, y, the overall levels of
  ``summary.json`` (unweighted, Wm- and KB-weighted, acceleration), the band
  of maximum and per criterion its value, limit, margin and worst band;
- ``bands_long.csv``: the band levels in long form, one row per receiver,
  band and basis (``over_T``, ``passage``), velocity and acceleration level;
- ``results.npz`` (compressed): one self-describing data file: every array
  above, the transfer mobility from the sleeper nearest each receiver (an
  index into ``loaded_sleeper_positions``, the sleepers that load the ground:
  with force copies more than were simulated) on the same grid as the PSD,
  the simulated sleeper positions, the scenario as TOML text, and the railvib
  version (``numpy.load``); with ``[outputs] time_histories = true`` also the
  receiver velocity histories (``time``, ``velocity``) and the sleeper forces
  (``sleeper_time``, ``sleeper_force``);
- ``passby.npz``: only with ``time_histories = true``: the pass-by,
  losslessly (:meth:`railvib.timedomain.PassBy.load`);
- ``summary.json``: per receiver the overall levels (unweighted, Wm- and
  KB-weighted velocity, acceleration), the band of maximum and the criteria
  margins (positive = the criterion is exceeded by that many dB);
- PNG figures: ``sleeper_forces.png`` (time history and third-octave spectrum
  of the sleeper forces), ``ground_mobility.png`` (transfer mobility from the
  sleeper nearest each receiver), ``receiver_levels.png`` (third-octave levels
  against the criterion curve, as thesis figs. 5.1-5.10);
- ``report.html``: the figures, the summary table and the inputs in one page.
"""

from __future__ import annotations

import html
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from railvib import criteria as crit
from railvib._progress import ProgressLine
from railvib import hybrid, spectra
from railvib.io import REPORT_GENERATOR, _check_target, _out_path, atomic_folder, write_csv, write_json
from railvib.io import remove_stale_temp_folders

__all__ = ["ScenarioRun", "run_scenario", "evaluate_criteria", "write_run_report"]


@dataclass(frozen=True)
class ScenarioRun:
    """Everything a scenario run produced (and what produced it)."""

    scenario: object
    built: object
    passby: object
    response: hybrid.ReceiverResponse
    criteria: dict
    stage_seconds: dict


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
                aw = aw * np.sqrt(r.duration / r.passage_time)
            out[name] = {"description": f"ISO 2631-2:2003 Wm-weighted r.m.s. acceleration {basis}, m/s^2",
                         "values": aw}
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


def run_scenario(scenario, out_dir=None, *, progress: bool = True,
                 workers: int | None = None, cache: hybrid.GroundCache | None = None) -> ScenarioRun:
    """Run a scenario (a :class:`railvib.scenario.Scenario`) and write its report to ``out_dir``.

    ``out_dir=None`` runs without writing.  The output folder is checked before
    the (long) computation so that a bad path fails at once.  ``workers``:
    processes for the ground evaluation (default: one per core; 1 = serial).
    ``cache``: a :class:`railvib.hybrid.GroundCache` shared between runs (the
    regular and joint cases of one ground reuse the same transfer functions).
    """
    from railvib import scenario as sc
    from railvib import timedomain

    if not isinstance(scenario, sc.Scenario):
        raise ValueError(f"scenario = {scenario!r}: must be a railvib.scenario.Scenario")
    if out_dir is not None:
        _check_target(_out_path(out_dir))
        remove_stale_temp_folders(out_dir)
    stages = {}
    t0 = time.perf_counter()
    built = sc.build(scenario)
    a = scenario.analysis
    _stage(progress, f"scenario '{scenario.name}': {built.train.length:.1f} m train at "
                     f"{built.speed:g} m/s, {len(built.receiver_xy)} receivers")
    _stage(progress, "time-domain pass-by ...")
    t1 = time.perf_counter()
    passby = timedomain.simulate(**built.simulate_kwargs(), progress=progress, max_frequency=a.fmax)
    stages["time_domain"] = time.perf_counter() - t1
    _stage(progress, f"pass-by done in {stages['time_domain']:.1f} s; ground transfer functions "
                     f"and coupling ...")
    t1 = time.perf_counter()
    ground_options = {"load_radius": a.disc_radius} if a.disc_radius else None
    duration = a.record_duration
    if duration is not None and duration < hybrid.copied_record_duration(
            passby, built.speed, a.force_copies_before, a.force_copies_after):
        duration = None  # the simulated record (with its copies) is already longer than asked
    # A ground that uses every core itself (the 2.5D BE solver) runs in this process.
    with _ground_executor(1 if built.ground.evaluates_in_parallel else workers) as pool:
        response = hybrid.receiver_response(
            passby, built.ground, built.receiver_xy, fmin=a.fmin, fmax=a.fmax,
            reference=a.reference_velocity, train_length=built.train.length, speed=built.speed,
            duration=duration, ground_options=ground_options, executor=pool,
            progress=_ground_progress() if progress else None, cache=cache,
            force_copies_before=a.force_copies_before, force_copies_after=a.force_copies_after)
    stages["ground_and_coupling"] = time.perf_counter() - t1
    criteria = evaluate_criteria(response, a.criteria, passage=a.passage_normalisation,
                                 iso2631_axis=a.iso2631_axis,
                                 iso2631_multiplying_factor=a.iso2631_multiplying_factor,
                                 fta_category=a.fta_category, fta_events=a.fta_events)
    run = ScenarioRun(scenario=scenario, built=built, passby=passby, response=response,
                      criteria=criteria, stage_seconds=stages)
    if out_dir is not None:
        _stage(progress, f"writing {out_dir} ...")
        t1 = time.perf_counter()
        write_run_report(run, out_dir)
        stages["report"] = time.perf_counter() - t1
    stages["total"] = time.perf_counter() - t0
    _stage(progress, f"done in {stages['total']:.1f} s")
    return run


def _judged_levels(run: ScenarioRun) -> tuple[np.ndarray, str, bool]:
    """The band levels the criteria judge, their basis in words, and whether it is t_v."""
    r = run.response
    if run.scenario.analysis.passage_normalisation and r.band_levels_passage is not None:
        return r.band_levels_passage, "normalised to the passage time t_v", True
    if r.passage_time is None:  # a standing train: no passage-time levels at all
        return r.band_levels, "averaged over T (a standing train has no passage time t_v)", False
    return r.band_levels, "averaged over T", False


#: Weightings of the overall weighted levels in summary.json
#: (:meth:`railvib.hybrid.ReceiverResponse.weighted_overall_levels`).
WEIGHTED_OVERALL = {"wm": "ISO 2631-2:2003 buildings", "kb": "DIN 4150-2 KB"}


def receiver_entries(r, criteria: dict, names, levels: np.ndarray, passage: bool) -> list:
    """Per receiver of response ``r``: name, position, overall and weighted levels,
    band of maximum and the criteria (:func:`evaluate_criteria`) with their
    values and margins: the ``receivers`` of ``summary.json`` (``levels``: the
    band levels judged, on the passage-time basis when ``passage``)."""
    weighted = {w: r.weighted_overall_levels(w, passage=passage) for w in WEIGHTED_OVERALL}
    acceleration = r.band_acceleration_levels(passage=passage)
    receivers = []
    for i, name in enumerate(names):
        with np.errstate(divide="ignore"):
            overall = 10 * np.log10(np.sum(10 ** (levels[i] / 10)))
            overall_acceleration = 10 * np.log10(np.sum(10 ** (acceleration[i] / 10)))
        entry = {
            "name": name, "x_m": r.receivers[i, 0], "y_m": r.receivers[i, 1],
            "overall_level_db": overall,
            "overall_weighted_level_db": {w: weighted[w][i] for w in WEIGHTED_OVERALL},
            "overall_acceleration_level_db": overall_acceleration,
            "band_of_maximum_hz": r.bands.nominal[int(np.argmax(levels[i]))],
            "maximum_band_level_db": float(np.max(levels[i])),
            "criteria": {},
        }
        for cname, c in criteria.items():
            item = {}
            if c.get("values") is not None:
                item["value"] = c["values"][i]
            if c.get("margins_db") is not None:
                item["margin_db"] = c["margins_db"][i]
            if c.get("worst_band_hz") is not None:
                item["worst_band_hz"] = c["worst_band_hz"][i]
            if c.get("limit") is not None:
                item["limit"] = c["limit"]
            entry["criteria"][cname] = item
        receivers.append(entry)
    return receivers


def _summary(run: ScenarioRun) -> dict:
    import railvib

    r = run.response
    levels, basis, passage = _judged_levels(run)
    receivers = receiver_entries(r, run.criteria, run.built.receiver_names, levels, passage)
    return {
        "generator": REPORT_GENERATOR,
        "scenario": run.scenario.name,
        "railvib_version": railvib.__version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "levels": {"quantity": "third-octave r.m.s. vertical velocity", "basis": basis,
                   "reference_m_per_s": r.reference, "averaging_time_s": r.duration,
                   **({"passage_time_s": r.passage_time} if r.passage_time else {}),
                   "weighted": "overall velocity level with the frequency weighting: "
                               + ", ".join(f"{w} ({WEIGHTED_OVERALL[w]})" for w in WEIGHTED_OVERALL),
                   "acceleration_reference_m_per_s2": spectra.ACCELERATION_REF},
        "criteria": {k: c["description"] for k, c in run.criteria.items()},
        "receivers": receivers,
        "stage_seconds": run.stage_seconds,
        "inputs_toml": run.scenario.to_toml(),
    }


def write_run_report(run: ScenarioRun, out_dir) -> Path:
    """Write the report folder of a scenario run atomically (see the module doc); returns its path."""
    if not isinstance(run, ScenarioRun):
        raise ValueError(f"run = {run!r}: must be a ScenarioRun")
    out = _out_path(out_dir)
    r = run.response
    names = run.built.receiver_names
    levels, basis, _ = _judged_levels(run)
    ref_label = f"dB re {r.reference:g} m/s"
    outputs = run.scenario.outputs
    nearest = _nearest_sleepers(run)
    narrow = _narrow_band(run, nearest, outputs.spectra)
    summary = _summary(run)
    with atomic_folder(out) as tmp:
        b = r.bands
        band_cols = [("nominal_centre", "Hz", b.nominal), ("lower_edge", "Hz", b.lower),
                     ("upper_edge", "Hz", b.upper)]
        if outputs.csv:
            acc_label = f"dB re {spectra.ACCELERATION_REF:g} m/s^2"
            acceleration = [("over_T", r.band_acceleration_levels())]
            if r.passage_time:
                acceleration.append(("passage", r.band_acceleration_levels(passage=True)))
            write_csv(tmp / "receiver_levels.csv", band_cols + [
                (f"{n}_{suffix}", ref_label, lv[i])
                for suffix, lv in (("over_T", r.band_levels), ("passage", r.band_levels_passage))
                if lv is not None for i, n in enumerate(names)] + [
                (f"{n}_acceleration_{suffix}", acc_label, lv[i])
                for suffix, lv in acceleration for i, n in enumerate(names)])
            if narrow is not None:
                write_csv(tmp / "receiver_psd.csv", [("frequency", "Hz", narrow["frequency"])] + [
                    (n, "(m/s)^2/Hz", narrow["psd"][i]) for i, n in enumerate(names)])
            write_csv(tmp / "receivers.csv", _receiver_table(summary, ref_label))
            write_csv(tmp / "bands_long.csv", _bands_long(run, ref_label))
            crit_cols = [(k, ref_label, c["curve_db"]) for k, c in run.criteria.items() if "curve_db" in c]
            if crit_cols:
                write_csv(tmp / "criteria.csv", band_cols + crit_cols)
        if outputs.data == "npz":
            arrays = {}
            if narrow is not None:
                arrays.update(frequency=narrow["frequency"], psd=narrow["psd"],
                              nearest_sleeper_mobility=narrow["mobility"])
            if outputs.time_histories:
                arrays.update(time=r.time, velocity=r.velocity, sleeper_time=run.passby.time,
                              sleeper_force=run.passby.sleeper_force_total)
            np.savez_compressed(
                tmp / "results.npz", receivers=r.receivers,
                band_centre=b.centre, band_lower=b.lower, band_upper=b.upper,
                band_levels=r.band_levels,
                # Only for a moving train: a standing one has no passage time t_v.
                **({} if r.band_levels_passage is None else {"band_levels_passage": r.band_levels_passage}),
                # The full (receiver, sleeper, frequency) mobility array is large (a
                # GroundCache keeps it); the file holds the nearest sleeper's per receiver.
                nearest_sleeper=nearest, loaded_sleeper_positions=r.sleeper_positions,
                sleeper_positions=run.passby.sleeper_positions,
                receiver_names=np.array(names), scenario_toml=np.array(run.scenario.to_toml()),
                metadata=np.array(json.dumps({"reference": r.reference, "duration": r.duration,
                                              "passage_time": r.passage_time, "levels_basis": basis,
                                              "spectra": outputs.spectra,
                                              "time_histories": outputs.time_histories, **r.inputs})),
                **arrays)
            if outputs.time_histories:
                run.passby.save(tmp / "passby.npz")
        if outputs.data == "netcdf":
            write_netcdf(tmp / "results.nc", run, nearest, narrow, summary)
        if outputs.figures:
            _write_figures(run, tmp, levels, basis, ref_label)
        write_json(tmp / "summary.json", summary)
        (tmp / "scenario.toml").write_text(run.scenario.to_toml(), encoding="utf-8")
        if outputs.report:
            (tmp / "report.html").write_text(_html(summary, figures=outputs.figures), encoding="utf-8")
    return out


#: Units of the criteria values in summary.json and receivers.csv (see evaluate_criteria).
CRITERION_VALUE_UNITS = {"fta": "VdB re 1 micro-inch/s", "iso2631_wm": "m/s^2", "din4150": "m/s",
                         "vdv": "m/s^1.75"}


def _receiver_table(summary: dict, ref_label: str) -> list:
    """Columns of ``receivers.csv``: one row per receiver (name, position, overall
    and weighted levels, band of maximum, and per criterion its value, limit,
    margin and worst band where it has them), the values of ``summary.json``."""
    recs = summary["receivers"]
    acc_label = f"dB re {spectra.ACCELERATION_REF:g} m/s^2"
    cols = [("receiver", "", [r["name"] for r in recs]), ("x", "m", [r["x_m"] for r in recs]),
            ("y", "m", [r["y_m"] for r in recs]),
            ("overall_level", ref_label, [r["overall_level_db"] for r in recs])]
    cols += [(f"overall_{w}_weighted_level", ref_label, [r["overall_weighted_level_db"][w] for r in recs])
             for w in WEIGHTED_OVERALL]
    cols += [("overall_acceleration_level", acc_label, [r["overall_acceleration_level_db"] for r in recs]),
             ("band_of_maximum", "Hz", [r["band_of_maximum_hz"] for r in recs]),
             ("maximum_band_level", ref_label, [r["maximum_band_level_db"] for r in recs])]
    for cname, item in recs[0]["criteria"].items():
        unit = CRITERION_VALUE_UNITS.get(cname, "")
        for key, suffix, u in (("value", "value", unit), ("limit", "limit", unit),
                               ("margin_db", "margin", "dB"), ("worst_band_hz", "worst_band", "Hz")):
            if key in item:
                cols.append((f"{cname}_{suffix}", u, [r["criteria"][cname][key] for r in recs]))
    return cols


def _bands_long(run: ScenarioRun, ref_label: str) -> list:
    """Columns of ``bands_long.csv``: the third-octave levels in long form, one row
    per (receiver, band, basis), velocity and acceleration level side by side."""
    r = run.response
    b = r.bands
    bases = [("over_T", r.band_levels, r.band_acceleration_levels())]
    if r.band_levels_passage is not None:
        bases.append(("passage", r.band_levels_passage, r.band_acceleration_levels(passage=True)))
    rows = [(name, i, basis, j, vel[i, j], acc[i, j])
            for i, name in enumerate(run.built.receiver_names)
            for basis, vel, acc in bases for j in range(b.nominal.size)]
    idx = np.array([row[1] for row in rows])
    band = np.array([row[3] for row in rows])
    return [("receiver", "", [row[0] for row in rows]), ("x", "m", r.receivers[idx, 0]),
            ("y", "m", r.receivers[idx, 1]), ("band_nominal", "Hz", b.nominal[band]),
            ("band_lower", "Hz", b.lower[band]), ("band_upper", "Hz", b.upper[band]),
            ("basis", "", [row[2] for row in rows]),
            ("velocity_level", ref_label, [row[4] for row in rows]),
            ("acceleration_level", f"dB re {spectra.ACCELERATION_REF:g} m/s^2", [row[5] for row in rows])]


def write_netcdf(path, run: ScenarioRun, nearest: np.ndarray, narrow: dict | None, summary: dict) -> None:
    """The results as a self-describing netCDF-3 file (CF-style attributes), readable
    without railvib (``xarray.open_dataset(path)``, ``scipy.io.netcdf_file``).

    Dimensions ``receiver``, ``band``, ``basis`` (0: over T, 1: normalised to
    t_v), ``frequency`` (the grid of ``[outputs] spectra``), ``loaded_sleeper``,
    and with ``time_histories`` ``time``; every variable has ``units`` and
    ``long_name``.  netCDF-3 has no complex numbers: the mobility is stored as
    ``nearest_sleeper_mobility_real`` and ``_imag``.  Names are character
    arrays (dimension ``name_length``).  Global attributes: ``Conventions``,
    ``title``, ``source`` (railvib version), ``history``, ``scenario_toml``,
    ``levels_reference_m_per_s``, ``averaging_time_s``, ``passage_time_s``.
    """
    from scipy.io import netcdf_file

    r = run.response
    b = r.bands
    names = list(run.built.receiver_names)
    width = max(len(n.encode("utf-8")) for n in names)
    ref = f"dB re {r.reference:g} m/s"
    passage = r.band_levels_passage if r.band_levels_passage is not None else np.full_like(r.band_levels, np.nan)
    with netcdf_file(path, "w", version=2) as nc:
        nc.Conventions = "CF-1.8"
        nc.title = f"railvib scenario {run.scenario.name}: ground-borne vibration at the receivers"
        nc.source = f"railvib {summary['railvib_version']}"
        nc.history = f"{summary['created_utc']} written by railvib run"
        nc.scenario_toml = run.scenario.to_toml()
        nc.levels_reference_m_per_s = r.reference
        nc.averaging_time_s = r.duration
        nc.passage_time_s = r.passage_time if r.passage_time else np.nan
        dims = {"receiver": len(names), "name_length": width, "band": b.nominal.size, "basis": 2,
                "loaded_sleeper": r.sleeper_positions.size}
        if narrow is not None:
            dims["frequency"] = narrow["frequency"].size
        if run.scenario.outputs.time_histories:
            dims["time"] = r.time.size
        for dim, size in dims.items():
            nc.createDimension(dim, size)

        def var(name, data, dimensions, units, long_name, dtype="d", **attrs):
            v = nc.createVariable(name, dtype, dimensions)
            v[:] = data
            v.units = units
            v.long_name = long_name
            for key, value in attrs.items():
                setattr(v, key, value)

        chars = np.zeros((len(names), width), dtype="S1")
        for i, n in enumerate(names):
            raw = n.encode("utf-8")
            chars[i, :len(raw)] = np.frombuffer(raw, dtype="S1")
        var("receiver_name", chars, ("receiver", "name_length"), "1", "receiver name", dtype="c",
            cf_role="timeseries_id")
        var("x", r.receivers[:, 0], ("receiver",), "m", "receiver position along the track")
        var("y", r.receivers[:, 1], ("receiver",), "m", "receiver distance from the track centre line")
        var("band", b.nominal, ("band",), "Hz", "third-octave band, nominal centre frequency")
        var("band_centre", b.centre, ("band",), "Hz", "third-octave band, exact centre frequency")
        var("band_lower", b.lower, ("band",), "Hz", "third-octave band, lower edge")
        var("band_upper", b.upper, ("band",), "Hz", "third-octave band, upper edge")
        var("basis", np.array([0, 1]), ("basis",), "1", "averaging basis of the levels", dtype="i",
            flag_values=np.array([0, 1], dtype="i"), flag_meanings="over_T normalised_to_passage_time")
        levels = np.where(np.isfinite(np.stack([r.band_levels, passage], axis=1)),
                          np.stack([r.band_levels, passage], axis=1), np.nan)
        var("velocity_level", levels, ("receiver", "basis", "band"), ref,
            "third-octave r.m.s. vertical velocity level", _FillValue=np.nan)
        acc = [r.band_acceleration_levels()]
        acc.append(r.band_acceleration_levels(passage=True) if r.passage_time else np.full_like(acc[0], np.nan))
        acc = np.stack(acc, axis=1)
        var("acceleration_level", np.where(np.isfinite(acc), acc, np.nan), ("receiver", "basis", "band"),
            f"dB re {spectra.ACCELERATION_REF:g} m/s^2", "third-octave r.m.s. vertical acceleration level",
            _FillValue=np.nan)
        var("loaded_sleeper_position", r.sleeper_positions, ("loaded_sleeper",), "m",
            "position along the track of the sleepers that load the ground")
        var("nearest_sleeper", nearest, ("receiver",), "1",
            "index (loaded_sleeper) of the sleeper nearest the receiver", dtype="i")
        if narrow is not None:
            var("frequency", narrow["frequency"], ("frequency",), "Hz", "frequency")
            var("velocity_psd", narrow["psd"], ("receiver", "frequency"), "m2 s-2 Hz-1",
                "one-sided vertical velocity power spectral density over T")
            var("nearest_sleeper_mobility_real", narrow["mobility"].real, ("receiver", "frequency"),
                "m s-1 N-1", "transfer mobility from the nearest sleeper, real part")
            var("nearest_sleeper_mobility_imag", narrow["mobility"].imag, ("receiver", "frequency"),
                "m s-1 N-1", "transfer mobility from the nearest sleeper, imaginary part")
        if run.scenario.outputs.time_histories:
            var("time", r.time, ("time",), "s", "time")
            var("velocity", r.velocity, ("receiver", "time"), "m s-1",
                "band-limited vertical velocity at the receiver")


def ground_grid_indices(run: ScenarioRun) -> np.ndarray:
    """Indices into ``run.response.frequency`` of the lines nearest the frequencies
    the ground was evaluated at (:func:`railvib.hybrid.ground_frequency_grid`;
    every line when the ground was evaluated at every analysis frequency)."""
    r = run.response
    f = r.frequency
    dist = np.hypot(r.receivers[:, None, 0] - r.sleeper_positions[None, :], r.receivers[:, None, 1])
    grid = hybrid.ground_frequency_grid(f, float(np.max(dist)),
                                        getattr(run.built.ground, "slowest_wave_speed", None),
                                        r.inputs.get("ground_frequency_step"))
    if grid is None:
        return np.arange(f.size)
    return np.unique(np.clip(np.searchsorted(f, grid - 0.5 * (f[1] - f[0])), 0, f.size - 1))


def _narrow_band(run: ScenarioRun, nearest: np.ndarray, spectra_grid: str) -> dict | None:
    """The narrow-band spectra written for ``[outputs] spectra``: None for
    ``"bands"``; on the fine force-spectrum grid for ``"full"``; for ``"ground"``
    at the lines of :func:`ground_grid_indices`, the PSD as the mean over the
    lines nearest each of them (so that its integral, the mean square, is kept)
    and the mobility at the line itself.  Keys: frequency (Hz), psd ((m/s)^2/Hz),
    mobility (nearest sleeper -> receiver, m/s/N)."""
    r = run.response
    if spectra_grid == "bands":
        return None
    mobility = r.sleeper_mobility(nearest)
    if spectra_grid == "full":
        return {"frequency": r.frequency, "psd": r.psd, "mobility": mobility}
    idx = ground_grid_indices(run)
    f = r.frequency
    edges = np.concatenate(([-np.inf], 0.5 * (f[idx[1:]] + f[idx[:-1]]), [np.inf]))
    cell = np.searchsorted(edges, f, side="right") - 1
    counts = np.bincount(cell, minlength=idx.size)
    psd = np.stack([np.bincount(cell, weights=p, minlength=idx.size) / counts for p in r.psd])
    return {"frequency": f[idx], "psd": psd, "mobility": mobility[:, idx]}


def _nearest_sleepers(run: ScenarioRun) -> np.ndarray:
    """Index (in the response's mobility array) of the loaded sleeper nearest each receiver."""
    xs = run.response.sleeper_positions
    return np.array([int(np.argmin(np.hypot(xs - x, y))) for x, y in run.response.receivers])


#: Resolution of the report's PNG figures, dots per inch.
FIGURE_DPI = 110


def _write_figures(run: ScenarioRun, tmp: Path, levels, basis: str, ref_label: str) -> None:
    """The report's PNG figures, made and saved without pyplot (:mod:`railvib.plots`)."""
    from railvib import plots, timedomain

    r = run.response
    b = r.bands
    names = run.built.receiver_names
    centre = int(np.argmin(np.abs(run.passby.sleeper_positions - r.receivers[0, 0])))
    plots.save_figure(timedomain.plot_time_histories(run.passby, which="sleeper", index=[centre]),
                      tmp / "sleeper_forces.png", dpi=FIGURE_DPI)
    plots.save_figure(timedomain.plot_third_octave(run.passby, which="sleeper", index=[centre]),
                      tmp / "sleeper_force_bands.png", dpi=FIGURE_DPI)
    nearest = _nearest_sleepers(run)
    fig = plots.mobility(r.mobility_frequency, {f"{n}: from sleeper at x = "
                                       f"{r.sleeper_positions[k]:.2f} m": r.mobility[i, k]
                                       for i, (n, k) in enumerate(zip(names, nearest))},
                         title="Ground transfer mobility (vertical)")
    plots.save_figure(fig, tmp / "ground_mobility.png", dpi=FIGURE_DPI)
    curves = {n: levels[i] for i, n in enumerate(names)}
    for k, c in run.criteria.items():
        if "curve_db" in c:
            curves[f"criterion: {k}"] = np.where(np.isfinite(c["curve_db"]), c["curve_db"], np.nan)
    curves = {k: np.where(np.isfinite(lv), lv, np.nan) for k, lv in curves.items()}
    fig = plots.band_levels(b, curves, ylabel=f"velocity level, {ref_label}",
                            title=f"{run.scenario.name}: receiver levels ({basis})")
    plots.save_figure(fig, tmp / "receiver_levels.png", dpi=FIGURE_DPI)


def _html(summary: dict, figures: bool = True) -> str:
    rows = []
    for rec in summary["receivers"]:
        margins = "; ".join(f"{k}: {c['margin_db']:+.1f} dB" for k, c in rec["criteria"].items()
                            if c.get("margin_db") is not None)
        rows.append(f"<tr><td>{html.escape(rec['name'])}</td><td>{rec['x_m']:.2f}</td>"
                    f"<td>{rec['y_m']:.2f}</td><td>{rec['overall_level_db']:.1f}</td>"
                    + "".join(f"<td>{rec['overall_weighted_level_db'][w]:.1f}</td>" for w in WEIGHTED_OVERALL)
                    + f"<td>{rec['band_of_maximum_hz']:g}</td><td>{html.escape(margins)}</td></tr>")
    lv = summary["levels"]
    figures = "".join(f'<figure><img src="{name}" alt="{name}"><figcaption>{cap}</figcaption></figure>'
                      for name, cap in (("receiver_levels.png", "Receiver third-octave levels and criteria"),
                                        ("ground_mobility.png", "Ground transfer mobilities"),
                                        ("sleeper_forces.png", "Sleeper force time history"),
                                        ("sleeper_force_bands.png", "Sleeper force third-octave spectrum"))
                      ) if figures else ""
    crit_list = "".join(f"<li><b>{html.escape(k)}</b>: {html.escape(d)}</li>"
                        for k, d in summary["criteria"].items())
    weighted_heads = "".join(f"<th>{w.upper()}-weighted (dB)</th>" for w in WEIGHTED_OVERALL)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>railvib: {html.escape(summary['scenario'])}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}table{{border-collapse:collapse}}
td,th{{border:1px solid #aaa;padding:0.2em 0.6em;text-align:right}}img{{max-width:100%}}
pre{{background:#f4f4f4;padding:1em;overflow:auto}}</style></head><body>
<h1>Scenario {html.escape(summary['scenario'])}</h1>
<p>railvib {html.escape(summary['railvib_version'])}, {html.escape(summary['created_utc'])}.
Levels: {html.escape(lv['quantity'])}, dB re {lv['reference_m_per_s']:g} m/s, {html.escape(lv['basis'])}
(T = {lv['averaging_time_s']:.2f} s{', t_v = %.2f s' % lv['passage_time_s'] if lv.get('passage_time_s') else ''}).</p>
<table><tr><th>receiver</th><th>x (m)</th><th>y (m)</th><th>overall (dB)</th>{weighted_heads}<th>max band (Hz)</th>
<th>criteria margins (+ = exceeded)</th></tr>{''.join(rows)}</table>
<ul>{crit_list}</ul>
{figures}
<h2>Inputs</h2><pre>{html.escape(summary['inputs_toml'])}</pre>
</body></html>
"""
