"""What the run report says, as plain data for the HTML page and the PDF.

- :func:`parameter_sections`: the inputs a reviewer checks, from the resolved
  scenario, as ``railvib check`` lists them (:mod:`railvib.inspect_inputs`),
  one table per section;
- :func:`criteria_rows`: per receiver and criterion the value in the
  criterion's own metric and unit, its limit, the margin and the verdict, and
  :func:`criteria_definitions` one sentence per metric;
- :func:`notices`: the warnings and caveats of the run and what the ground
  cache said.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from railvib import criteria as crit

__all__ = ["Section", "parameter_sections", "CriterionRow", "criteria_rows", "criteria_definitions",
           "criterion_title", "fta_running_rms_vdb", "cache_sentence", "ISO2631_WM_BASE_VALUE"]

#: The ISO 2631-2:1989 z-axis base curve's acceleration in its flat range (4-8 Hz),
#: m/s^2: the Wm-weighted r.m.s. divided by it is the multiplying factor
#: of the weighted value.
ISO2631_WM_BASE_VALUE = 5e-3

#: FTA's averaging time of the maximum running r.m.s. velocity, s.
FTA_RUNNING_RMS_TAU = 1.0


@dataclass(frozen=True)
class Section:
    """One table of the parameter list: a title and rows ``(depth, name, value)``
    (``value`` "" for a heading row of nested items)."""

    title: str
    rows: tuple


#: Section titles of ``railvib check`` in words.
_SECTION_TITLES = {"[train]": "Train", "[track]": "Track", "[roughness]": "Roughness",
                   "[ground]": "Ground", "[receivers]": "Receivers", "[analysis]": "Analysis",
                   "[outputs]": "Outputs", "derived:": "Derived quantities"}


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _rows(lines: list[str]) -> tuple:
    """``railvib check`` lines (``  key = value unit``, ``  name: value``,
    ``  heading:``) as table rows ``(depth, name, value)``; a run of numeric
    ``number: value`` lines (a roughness spectrum's bands) is joined into the
    value of the heading above it."""
    rows: list[list] = []
    for line in lines:
        if not line.strip():
            continue
        depth = (len(line) - len(line.lstrip(" "))) // 2
        text = line.strip()
        colon = text.find(": ")
        equals = text.find(" = ")
        if text.startswith("("):  # a remark on the row above
            rows.append([depth, "", text.strip("()")])
        elif text.endswith(":"):
            rows.append([depth, text[:-1], ""])
        elif colon >= 0 and (equals < 0 or colon < equals):
            key, value = text.split(": ", 1)
            if _is_number(key) and rows and rows[-1][0] == depth - 1 and rows[-1][1]:
                rows[-1][2] += ("; " if rows[-1][2] else "") + f"{key}: {value}"
            else:
                rows.append([depth, key, value])
        elif equals >= 0:
            key, value = text.split(" = ", 1)
            rows.append([depth, key, value])
        else:
            rows.append([depth, "", text])
    return tuple(tuple(r) for r in rows)


def parameter_sections(scenario, built=None) -> list[Section]:
    """The inputs of ``scenario`` (defaults filled in, with units) and the derived
    quantities, one :class:`Section` per scenario section, as ``railvib check``
    prints them (:func:`railvib.inspect_inputs.resolved_sections`)."""
    from railvib.inspect_inputs import resolved_sections

    out = []
    for header, lines in resolved_sections(scenario, built=built):
        if header == "warnings:":  # the run's own warnings head the report
            continue
        key = header.split(" (", 1)[0]
        title = _SECTION_TITLES.get(key, header.strip("[]:"))
        detail = header[len(key):].strip()
        out.append(Section(title + (f" {detail}" if detail else ""), _rows(lines)))
    return out


# ---------------------------------------------------------------- criteria

_TITLES = {
    "iso2631_1989": "ISO 2631-2:1989 base curve",
    "fta": "FTA ground-borne vibration",
    "iso2631_wm": "ISO 2631-2:2003 Wm-weighted acceleration",
    "din4150": "DIN 4150-2 KB_Fmax",
    "vdv": "Vibration dose value (Wb)",
}


def criterion_title(name: str) -> str:
    """The criterion ``name`` of a scenario in words."""
    return _TITLES.get(name, name)


@dataclass(frozen=True)
class CriterionRow:
    """One receiver against one criterion: texts ready to print.

    ``verdict`` is ``"pass"``, ``"exceeded"`` or ``"no limit"`` (no limit set:
    the value is reported, not judged); ``passed`` True/False/None likewise.
    """

    receiver: str
    criterion: str
    metric: str
    value: str
    limit: str
    margin: str
    verdict: str
    passed: bool | None
    note: str = ""


def _factor(analysis) -> float:
    m = analysis.iso2631_multiplying_factor
    return float(crit.ISO2631_MULTIPLYING_FACTORS[m]) if isinstance(m, str) else float(m)


def fta_running_rms_vdb(time, velocity) -> np.ndarray:
    """The maximum 1 s exponential running r.m.s. of each velocity history, VdB re
    1 micro-inch/s (:func:`railvib.criteria.running_rms`, tau = 1 s)."""
    rms = crit.running_rms(time, velocity, FTA_RUNNING_RMS_TAU)
    with np.errstate(divide="ignore"):
        return crit.velocity_to_vdb(np.max(rms, axis=-1))


def _verdict(margin_db) -> tuple[str, bool | None]:
    if margin_db is None or not math.isfinite(margin_db):
        return "no limit", None
    return ("exceeded", False) if margin_db > 0 else ("pass", True)


def criteria_rows(run) -> list[CriterionRow]:
    """Every (receiver, criterion) of ``run`` (a :class:`railvib.run.ScenarioRun`)
    in the criterion's own metric, with its limit, margin (dB, + = exceeded) and
    verdict."""
    r = run.response
    a = run.scenario.analysis
    names = run.built.receiver_names
    rows = []
    running = None
    for cname, c in run.criteria.items():
        for i, name in enumerate(names):
            margin = c.get("margins_db")
            m = None if margin is None else float(margin[i])
            verdict, passed = _verdict(m)
            margin_text = "" if m is None else f"{m:+.1f} dB"
            if cname == "iso2631_1989" and m is not None:
                factor = _factor(a)
                value = factor * 10.0 ** (m / 20.0)
                rows.append(CriterionRow(name, cname, "curve factor (worst band / base curve)",
                                         f"{value:.2f} (at {c['worst_band_hz'][i]:g} Hz)",
                                         f"{factor:g}", margin_text, verdict, passed))
            elif cname == "fta":
                if running is None:
                    running = fta_running_rms_vdb(r.time, r.velocity)
                limit = c.get("limit")
                rows.append(CriterionRow(name, cname, "overall velocity level",
                                         f"{c['values'][i]:.1f} VdB",
                                         "none" if limit is None else f"{limit:g} VdB", margin_text,
                                         verdict, passed,
                                         note=f"maximum 1 s running r.m.s. {running[i]:.1f} VdB"))
            elif cname == "iso2631_wm":
                aw = float(c["values"][i])
                rows.append(CriterionRow(name, cname, "Wm-weighted r.m.s. acceleration",
                                         f"{aw * 1e3:.3g} mm/s²", "none set", "", verdict, passed,
                                         note=f"multiplying factor {aw / ISO2631_WM_BASE_VALUE:.2f}"))
            elif cname == "din4150":
                rows.append(CriterionRow(name, cname, "KB_Fmax", f"{c['values'][i] * 1e3:.3g} mm/s",
                                         "none set", "", verdict, passed))
            elif cname == "vdv":
                rows.append(CriterionRow(name, cname, "VDV", f"{c['values'][i]:.3g} m/s^1.75",
                                         "none set", "", verdict, passed))
            else:  # a criterion this report does not know: its value as it comes
                values = c.get("values")
                rows.append(CriterionRow(name, cname, cname,
                                         "" if values is None else f"{values[i]:.4g}",
                                         f"{c.get('limit', 'none')}", margin_text, verdict, passed))
    return rows


def _definition_templates() -> dict[str, str]:
    """The sentence templates of ``criteria_definitions.toml`` (beside this module)."""
    from importlib import resources

    from railvib.scenario.load import _parse
    text = resources.files("railvib.report").joinpath("criteria_definitions.toml").read_text(encoding="utf-8")
    return _parse(text, "railvib/report/criteria_definitions.toml")


def criteria_definitions(run, basis: str) -> dict[str, str]:
    """One sentence per criterion of ``run``: what is averaged over what.
    ``basis``: the basis of the band levels in words (e.g. "normalised to the
    passage time t_v").  The sentences are the templates of
    ``criteria_definitions.toml``; a criterion without one says its own
    ``description``."""
    a = run.scenario.analysis
    b = run.response.bands
    fields = {"basis": basis, "band_range": f"{b.nominal[0]:g}-{b.nominal[-1]:g} Hz",
              "axis": a.iso2631_axis, "factor": _factor(a),
              "fta_category": a.fta_category.replace("_", " "), "fta_events": a.fta_events,
              "wm_base_mm_s2": ISO2631_WM_BASE_VALUE * 1e3}
    templates = _definition_templates()
    return {cname: templates[cname].format(**fields) if cname in templates else c.get("description", "")
            for cname, c in run.criteria.items()}


# ---------------------------------------------------------------- the cache


def cache_sentence(said: dict) -> str:
    """What :attr:`railvib.run.ScenarioRun.ground_cache` says of the ground, in one
    sentence, and of the time-domain pass-by (kept in the same folder), in a second."""
    ground = _ground_cache_sentence(said)
    passby = said.get("passby")
    if not passby:
        return ground
    entry = f" (entry {passby['entry']})" if passby.get("entry") else ""
    if passby.get("hit"):
        return f"{ground} The time-domain pass-by came from the same folder{entry}."
    return f"{ground} The time-domain pass-by was simulated in this run and stored there{entry}."


def _ground_cache_sentence(said: dict) -> str:
    if not said.get("used"):
        return "No ground cache was used: the ground transfer functions were computed in this run."
    where = (f"the cache folder {said['directory']}" if said.get("directory")
             else "the in-memory cache of this process")
    entries = said.get("entries") or []
    entry = f" (entry {entries[0]})" if len(entries) == 1 else ""
    if said.get("hit"):
        return f"The ground transfer functions came from {where}{entry}."
    if said.get("found"):
        return (f"{said['found']} of {said['lookups']} ground evaluations came from {where}; the others "
                "were computed and stored there.")
    return f"The ground transfer functions were computed in this run and stored in {where}{entry}."
