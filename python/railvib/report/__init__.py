"""The report of a scenario run: everything :func:`write_run_report` writes into ``--out``.

The folder is written atomically (:func:`railvib.io.atomic_folder`): built in a
hidden temporary sibling and renamed into place when complete.  An existing
folder is replaced only if railvib wrote it (or it is empty), unless ``force``.

Files written to DIR:

- ``report.html``: the report a consultant hands on: warnings and caveats of
  the run and what the ground cache said at the top, the overall levels per
  receiver, per receiver and criterion the value in the criterion's own metric
  and unit with its limit, margin and verdict (each metric defined in one
  sentence), the figures with captions, and the inputs as tables
  (:mod:`railvib.report.html`); ``report.pdf``: the same printed by headless
  Chromium, or without Chromium a simple matplotlib layout of the same content
  (:mod:`railvib.report.pdf`);
- PNG figures (:mod:`railvib.report.figures`): ``receiver_levels.png`` (bands
  against every chosen criterion's curve, the FTA limit as a line),
  ``level_vs_distance.png``, ``receiver_velocity.png`` (histories with the
  running r.m.s.), ``sleeper_forces.png`` and ``sleeper_force_bands.png``
  (time and bands, basis stated), ``ground_mobility.png`` (magnitude),
  ``ground_section.png`` (the layers); for an FE-BE ground (a tunnel) instead
  ``tunnel_section.png`` (the mesh by material, the BE boundary, load point and
  receivers) and ``tunnel_deformed.png`` (the deformed section at ``[ground]
  section_frequency`` and ``section_wavenumber``);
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
  (``sleeper_time``, ``sleeper_force``); ``[outputs] data = "netcdf"`` writes
  ``results.nc`` instead (:func:`railvib.report.data.write_netcdf`);
- ``passby.npz``: only with ``time_histories = true``: the pass-by,
  losslessly (:meth:`railvib.timedomain.PassBy.load`);
- ``summary.json``: per receiver the overall levels (unweighted, Wm- and
  KB-weighted velocity, acceleration), the band of maximum and the criteria
  values and margins (positive = the criterion is exceeded by that many dB),
  ``"warnings"`` and ``"caveats"`` of the run, ``"ground_cache"`` (whether the
  ground came from the cache, and where) and ``"report"`` (how the PDF was made);
- ``scenario.toml``: the scenario as run;
- with ``[receivers.grid]`` (a vibration map, :mod:`railvib.report.mapsection`):
  ``map.csv`` (one row per grid point, the columns of ``receivers.csv`` for the
  criteria a map can judge), ``map_overall.png``, ``map_wm.png``,
  ``map_margin.png`` and ``map_band.png`` (contour maps with the track drawn),
  their section in the report, ``"map"`` in ``summary.json`` and the map's band
  levels in ``results.npz`` (``map_x``, ``map_y``, ``map_receivers``,
  ``map_band_levels``, ``map_band_levels_passage``; in results.nc ``map_velocity_level``).
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from railvib import spectra
from railvib.io import _out_path, atomic_folder, write_csv, write_json
from railvib.report import content, mapsection, pdf, render
from railvib.report.data import (CRITERION_VALUE_UNITS, WEIGHTED_OVERALL, _bands_long, _judged_levels,
                                 _narrow_band, _nearest_sleepers, _receiver_table, _summary,
                                 ground_grid_indices, write_netcdf)
from railvib.report.figures import FIGURE_DPI, figure_jobs
from railvib.run import ScenarioRun

__all__ = ["write_run_report", "write_report_pages", "report_text", "CRITERION_VALUE_UNITS",
           "WEIGHTED_OVERALL", "ground_grid_indices", "write_netcdf"]


def report_text(run: ScenarioRun, summary: dict, rows: list, definitions: dict, sections: list) -> list[str]:
    """The report as lines of plain text (the PDF's layout without Chromium)."""
    lv = summary["levels"]
    lines = [f"railvib {summary['railvib_version']}, {summary['created_utc']}",
             f"Levels: {lv['quantity']}, {lv['basis']}, dB re {lv['reference_m_per_s']:g} m/s, "
             f"bands {summary['band_range']}", "", "WARNINGS AND CAVEATS"]
    lines += [f"  warning: {w}" for w in summary["warnings"]] or ["  no warnings were raised during the run"]
    lines += [f"  caveat: {c}" for c in summary["caveats"]]
    lines += [f"  ground cache: {content.cache_sentence(summary['ground_cache'])}", "", "RECEIVERS"]
    for rec in summary["receivers"]:
        w = rec["overall_weighted_level_db"]
        lines.append(f"  {rec['name']} (x = {rec['x_m']:.2f} m, y = {rec['y_m']:.2f} m): overall "
                     f"{rec['overall_level_db']:.1f} dB, Wm-weighted {w['wm']:.1f} dB, KB-weighted "
                     f"{w['kb']:.1f} dB, maximum {rec['maximum_band_level_db']:.1f} dB at "
                     f"{rec['band_of_maximum_hz']:g} Hz")
    lines += ["", "CRITERIA (receiver | criterion | metric | value | limit | margin | verdict)"]
    for row in rows:
        lines.append(f"  {row.receiver} | {content.criterion_title(row.criterion)} | {row.metric} | "
                     f"{row.value} | limit {row.limit} | {row.margin or '-'} | {row.verdict}"
                     + (f" | {row.note}" if row.note else ""))
    lines += [""] + [f"{content.criterion_title(k)}: {d}" for k, d in definitions.items()]
    lines += ["", "INPUTS (as railvib check lists them)"]
    for sec in sections:
        lines += ["", sec.title]
        lines += [f"{'  ' * max(depth, 1)}{key}{' = ' if key and value else ''}{value}"
                  for depth, key, value in sec.rows]
    return lines


def write_report_pages(run: ScenarioRun, summary: dict, folder: Path, figures: list, basis: str,
                       *, pdf_engine: str | None = None, map_figures: list | None = None,
                       printer: pdf.ChromiumPrinter | None = None) -> dict:
    """Write ``report.html`` and ``report.pdf`` into ``folder``; return how the PDF was made.
    ``map_figures``: the vibration map's ``(file name, caption)`` (its own section);
    ``printer``: a Chromium started ahead (:func:`railvib.report.pdf.start_chromium`)."""
    from railvib.report import html

    rows = content.criteria_rows(run)
    definitions = content.criteria_definitions(run, basis)
    sections = content.parameter_sections(run.scenario, run.built)
    page = html.page(summary, criteria_rows=rows, definitions=definitions, sections=sections,
                     figures=figures, scenario_toml=run.scenario.to_toml(),
                     description=run.scenario.description or "",
                     map_section=mapsection.html_section(summary.get("map"), list(map_figures or [])))
    (folder / "report.html").write_text(page, encoding="utf-8")
    return pdf.write_pdf(folder / "report.html", folder / "report.pdf",
                         text=report_text(run, summary, rows, definitions, sections)
                         + mapsection.text_lines(summary.get("map")),
                         title=f"Ground-borne vibration: scenario {run.scenario.name}",
                         figures=list(figures) + list(map_figures or []), engine=pdf_engine,
                         printer=printer)


def _map_arrays(run: ScenarioRun) -> dict:
    """The vibration map's arrays of results.npz (none without a grid): the grid's axes and
    points, m, and its band levels (receiver, band), dB re the reference."""
    vmap = getattr(run, "vibration_map", None)
    if vmap is None:
        return {}
    r = vmap.response
    out = {"map_x": vmap.grid.x, "map_y": vmap.grid.y, "map_receivers": r.receivers,
           "map_band_levels": r.band_levels}
    if r.band_levels_passage is not None:
        out["map_band_levels_passage"] = r.band_levels_passage
    return out


@contextlib.contextmanager
def _chromium_ahead():
    """A Chromium started now for the PDF (None without one), closed on leaving."""
    printer = pdf.start_chromium()
    try:
        yield printer
    finally:
        if printer is not None:
            printer.close()


def write_run_report(run: ScenarioRun, out_dir, *, force: bool = False, workers: int | None = 1) -> Path:
    """Write the report folder of a scenario run atomically (see the module doc); returns its path.

    ``force``: replace an existing non-empty ``out_dir`` that railvib did not write.
    ``workers``: processes drawing the figures while the data files are written
    (:func:`railvib.report.render.rendering`; 1, the default: this process; None: one
    per core).  On a 2-core machine shared with other work, forked workers drew the
    figures of ``soft_regular`` slower than this process alone (each worker starts with
    cold caches and two busy processes share the cores' throughput); measure with
    ``benches/bench_report.py --workers N`` before choosing more.
    """
    if not isinstance(run, ScenarioRun):
        raise ValueError(f"run = {run!r}: must be a ScenarioRun")
    out = _out_path(out_dir)
    r = run.response
    names = run.built.receiver_names
    levels, basis, passage = _judged_levels(run)
    ref_label = f"dB re {r.reference:g} m/s"
    outputs = run.scenario.outputs
    nearest = _nearest_sleepers(run)
    narrow = _narrow_band(run, nearest, outputs.spectra)
    summary = _summary(run)
    map_info = mapsection.map_summary(run)
    if map_info is not None:
        summary["map"] = map_info
    jobs = figure_jobs(run, levels, basis, passage) if outputs.figures else []
    map_jobs = mapsection.figure_jobs(run, map_info) if map_info is not None and outputs.figures else []
    with atomic_folder(out, force=force) as tmp, contextlib.ExitStack() as pages, \
            contextlib.ExitStack() as drawing:
        # Chromium starts (it takes a second or two) and the figures are drawn (in worker
        # processes) while the data files are written.
        printer = pages.enter_context(_chromium_ahead()) if outputs.report else None
        drawing.enter_context(render.rendering(jobs + map_jobs, tmp, dpi=FIGURE_DPI, workers=workers))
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
            arrays: dict[str, Any] = {}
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
                **({} if r.band_levels_passage is None else {"band_levels_passage": r.band_levels_passage}),  # type: ignore[arg-type]
                # The full (receiver, sleeper, frequency) mobility array is large (a
                # GroundCache keeps it); the file holds the nearest sleeper's per receiver.
                **_map_arrays(run),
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
        if map_info is not None and outputs.csv:
            mapsection.write_map_table(run, tmp, map_info)
        (tmp / "scenario.toml").write_text(run.scenario.to_toml(), encoding="utf-8")
        drawing.close()  # every figure written (or a figure's error raised): the pages show them
        figure_list = [(job.name, job.caption) for job in jobs]
        map_figures = [(job.name, job.caption) for job in map_jobs]
        if outputs.report:
            summary["report"] = write_report_pages(run, summary, tmp, figure_list, basis,
                                                   map_figures=map_figures, printer=printer)
        write_json(tmp / "summary.json", summary)
    return out


