"""The vibration-map section of the run report: ``map.csv``, the contour maps and what they show.

A scenario with ``[receivers.grid]`` has a :class:`railvib.maps.VibrationMap` in
:attr:`railvib.run.ScenarioRun.vibration_map`.  :func:`map_summary` gives the
``"map"`` entry of ``summary.json`` (the grid, the band of the band map, the
criteria judged, the extremes of the levels and margins); :func:`write_map_files`
writes ``map.csv`` (a row per grid point, the columns of ``receivers.csv``,
:func:`write_map_table`) and the contour maps (``map_overall.png``, ``map_wm.png``,
``map_margin.png``, ``map_band.png``; :func:`figure_jobs` lists them); :func:`html_section` and :func:`text_lines` are the section of
``report.html`` and of the PDF drawn without Chromium.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from railvib import maps
from railvib.io import write_csv
from railvib.report.figures import FIGURE_DPI

__all__ = ["MAP_TABLE", "criteria_options", "map_summary", "figure_jobs", "write_map_files", "write_map_table",
           "html_section", "text_lines"]

#: The per-receiver table of a vibration map, in the output folder.
MAP_TABLE = "map.csv"
#: Criteria with a limit, whose margin a map can draw (in this order of preference).
_MARGIN_CRITERIA = ("iso2631_1989", "fta")


def criteria_options(analysis) -> dict:
    """The keyword arguments of :func:`railvib.run.evaluate_criteria` that a scenario's
    ``[analysis]`` sets (axis, multiplying factor, FTA category and events)."""
    return {"iso2631_axis": analysis.iso2631_axis,
            "iso2631_multiplying_factor": analysis.iso2631_multiplying_factor,
            "fta_category": analysis.fta_category, "fta_events": analysis.fta_events}


def _margin_criterion(criteria) -> str | None:
    return next((c for c in criteria if c in _MARGIN_CRITERIA), None)


def _basis(run) -> tuple[bool, str]:
    """Whether the map's levels are on the passage-time basis, and the basis in words."""
    r = run.vibration_map.response
    if run.scenario.analysis.passage_normalisation and r.band_levels_passage is not None:
        return True, "normalised to the passage time t_v"
    return False, "averaged over T"


def map_summary(run) -> dict | None:
    """The ``"map"`` entry of summary.json, or None without a grid: the grid's axes (m),
    the band of the band map (Hz, given or the band of the maximum), the criteria judged
    and those a map cannot judge (they need velocity histories), and the extremes of the
    overall and Wm-weighted levels and of the margin, with where they are."""
    vmap = run.vibration_map
    if vmap is None:
        return None
    a = run.scenario.analysis
    passage, basis = _basis(run)
    spec = run.scenario.receiver_grid
    band = spec.band if spec.band is not None else maps.band_of_maximum(vmap, passage)
    judged = maps.map_criteria(a.criteria)
    pts = vmap.grid.points

    def extremes(image) -> dict:
        values = np.asarray(image, dtype=float).ravel()
        k_max, k_min = int(np.nanargmax(values)), int(np.nanargmin(values))
        return {"max": float(values[k_max]), "at_max_m": [float(v) for v in pts[k_max]],
                "min": float(values[k_min]), "at_min_m": [float(v) for v in pts[k_min]]}

    margin_criterion = _margin_criterion(judged)
    out: dict = {
        "table": MAP_TABLE, "receivers": int(pts.shape[0]),
        "x_m": [float(v) for v in vmap.grid.x], "y_m": [float(v) for v in vmap.grid.y],
        "basis": basis, "band_hz": float(band),
        "band_chosen": "given ([receivers.grid] band)" if spec.band is not None else
                       "the band of the highest level over the grid",
        "criteria": list(judged),
        "not_judged": [c for c in a.criteria if c not in judged],
        "overall_level_db": extremes(maps.map_values(vmap, "overall", passage=passage)[0]),
        "wm_weighted_level_db": extremes(maps.map_values(vmap, "wm", passage=passage)[0]),
        "margin_criterion": margin_criterion,
    }
    if margin_criterion is not None:
        margin = maps.map_values(vmap, "margin", criterion=margin_criterion, passage=passage,
                                 **criteria_options(a))[0]
        out["margin_db"] = extremes(margin)
        out["points_exceeding"] = int(np.sum(margin > 0.0))
    return out


def _captions(run, summary: dict) -> list[tuple[str, str, dict, str]]:
    """(file name, quantity, plot options, caption) of each contour map."""
    r = run.vibration_map.response
    ref = f"dB re {maps._number(r.reference)} m/s"
    g = run.vibration_map.grid
    where = (f"over the grid of {g.x.size} x {g.y.size} receivers (x {g.x[0]:g} to {g.x[-1]:g} m along the "
             f"track, y {g.y[0]:g} to {g.y[-1]:g} m across it); the rails and the centre line are drawn "
             "over the loaded sleepers, the dots are the receivers")
    basis = summary["basis"]
    out: list[tuple[str, str, dict, str]] = [("map_overall.png", "overall", {},
            f"Overall velocity level (the third-octave bands summed, {basis}, {ref}) {where}."),
           ("map_wm.png", "wm", {},
            f"ISO 2631-2:2003 Wm-weighted overall velocity level ({basis}, {ref}) {where}.")]
    crit = summary["margin_criterion"]
    if crit is not None:
        from railvib.report import content

        out.append(("map_margin.png", "margin", {"criterion": crit},
                    f"Margin of {content.criterion_title(crit)} (level minus limit, dB; above 0 the "
                    f"criterion is exceeded, the black line is the 0 dB contour) {where}."))
    out.append(("map_band.png", "band", {"band": summary["band_hz"]},
                f"Velocity level in the {summary['band_hz']:g} Hz third-octave band "
                f"({summary['band_chosen']}; {basis}, {ref}) {where}."))
    return out


def figure_jobs(run, summary: dict) -> list:
    """The contour maps as :class:`railvib.report.render.FigureJob` (made when drawn);
    none for a line of receivers (``map.csv`` has its values)."""
    from railvib.report.render import FigureJob

    vmap = run.vibration_map
    passage, _ = _basis(run)
    options = criteria_options(run.scenario.analysis)
    g = vmap.grid
    if g.x.size < 2 or g.y.size < 2:
        return []

    def contour_map(quantity: str, extra: dict):
        return lambda: maps.plot_map(vmap, quantity, passage=passage, **extra, **options)

    return [FigureJob(name, caption, contour_map(quantity, extra))
            for name, quantity, extra, caption in _captions(run, summary)]


def write_map_files(run, folder: Path, summary: dict, *, csv: bool, figures: bool,
                    workers: int | None = 1) -> list[tuple[str, str]]:
    """Write ``map.csv`` (when ``csv``) and the contour maps (when ``figures``; ``workers``
    processes, :func:`railvib.report.render.rendering`) into ``folder``; return the maps'
    ``(file name, caption)`` pairs."""
    from railvib.report import render

    if csv:
        write_map_table(run, folder, summary)
    jobs = figure_jobs(run, summary) if figures else []
    with render.rendering(jobs, folder, dpi=FIGURE_DPI, workers=workers):
        pass
    return [(job.name, job.caption) for job in jobs]


def write_map_table(run, folder: Path, summary: dict) -> None:
    """Write ``map.csv``: a row per grid point, the columns of ``receivers.csv``."""
    passage, _ = _basis(run)
    write_csv(folder / MAP_TABLE, maps.map_table(run.vibration_map, summary["criteria"], passage=passage,
                                                 **criteria_options(run.scenario.analysis)))


def _e(text) -> str:
    import html

    return html.escape(str(text))


def _sentences(summary: dict) -> list[str]:
    """What the map shows, in sentences (the HTML and the text report)."""
    n = summary["receivers"]
    o, w = summary["overall_level_db"], summary["wm_weighted_level_db"]
    out = [f"{n} receivers on a grid of {len(summary['x_m'])} x {len(summary['y_m'])} points (x "
           f"{summary['x_m'][0]:g} to {summary['x_m'][-1]:g} m, y {summary['y_m'][0]:g} to "
           f"{summary['y_m'][-1]:g} m), levels {summary['basis']}; one row per receiver in "
           f"{summary['table']}.",
           f"Overall level {o['min']:.1f} to {o['max']:.1f} dB (highest at x = {o['at_max_m'][0]:g} m, "
           f"y = {o['at_max_m'][1]:g} m); Wm-weighted {w['min']:.1f} to {w['max']:.1f} dB."]
    if summary["margin_criterion"] is not None:
        m = summary["margin_db"]
        from railvib.report import content

        out.append(f"Margin of {content.criterion_title(summary['margin_criterion'])}: {m['min']:.1f} to "
                   f"{m['max']:.1f} dB; "
                   f"{summary['points_exceeding']} of {n} receivers exceed it.")
    else:
        out.append("No criterion with a limit that a map can judge was chosen (iso2631_1989 or fta): "
                   "no margin map.")
    if summary["not_judged"]:
        out.append(f"Not judged on the map: {', '.join(summary['not_judged'])} (they need the velocity "
                   "history of every receiver, which a map does not keep).")
    return out


def html_section(summary: dict | None, figures: list) -> str:
    """The ``Vibration map`` section of report.html ('' without a map)."""
    if summary is None:
        return ""
    text = "".join(f"<p>{_e(s)}</p>" for s in _sentences(summary))
    figs = "".join(f'<figure><img src="{_e(name)}" alt="{_e(caption)}"><figcaption>{_e(caption)}'
                   "</figcaption></figure>" for name, caption in figures)
    return f'<h2 id="map">Vibration map</h2>{text}{figs}'


def text_lines(summary: dict | None) -> list[str]:
    """The map section as lines of plain text (the PDF without Chromium)."""
    if summary is None:
        return []
    return ["", "VIBRATION MAP"] + [f"  {s}" for s in _sentences(summary)]
