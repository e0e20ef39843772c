"""The run report as one HTML page (``report.html``), printable as the PDF.

Top to bottom: the warnings and caveats of the run and what the ground cache
said; the results per receiver (overall levels) and per receiver and
criterion (value in the criterion's metric, limit, margin, verdict) with each
metric defined; the figures with captions; the parameter tables of the
inputs; the scenario file.
"""

from __future__ import annotations

import html

from railvib.report import content

__all__ = ["page"]

_STYLE = """
body{font-family:"DejaVu Sans",Helvetica,Arial,sans-serif;max-width:62em;margin:1.5em auto;
 padding:0 1em;color:#222;font-size:14px;line-height:1.4}
h1{font-size:1.6em;margin-bottom:0.2em}h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #ccc}
h3{font-size:1.05em;margin:1em 0 0.3em}h4{margin:0.8em 0 0.2em;break-after:avoid;page-break-after:avoid}
section.criterion{break-inside:avoid;page-break-inside:avoid}
.criterion p{margin:0.1em 0 0.3em}
table{border-collapse:collapse;margin:0.4em 0 1em}td,th{border:1px solid #bbb;padding:0.2em 0.55em;
 vertical-align:top}th{background:#f0f0f0;text-align:left}td.num{text-align:right;white-space:nowrap}
td.pass{color:#0a6a0a;font-weight:bold}td.exceeded{color:#b00000;font-weight:bold}td.nolimit{color:#666}
.notices{border:1px solid #d9a400;background:#fff8e1;padding:0.5em 1em;margin:1em 0}
.notices.clean{border-color:#8bc34a;background:#f1f8e9}
figure{margin:1em 0;page-break-inside:avoid;break-inside:avoid}img{max-width:100%;height:auto}
figcaption{font-size:0.92em;color:#444}
table.params{width:100%}table.params td{border:none;border-bottom:1px solid #eee;padding:0.1em 0.6em}
table.params td.key{white-space:nowrap;width:40%}
.cols{columns:2;column-gap:2em}.cols h3{break-after:avoid;page-break-after:avoid}
table.criterion{width:100%}table.criterion td:first-child{width:14%}
pre{background:#f6f6f6;padding:0.8em;overflow:auto;font-size:0.85em;white-space:pre-wrap}
dl dt{font-weight:bold;margin-top:0.4em}dl dd{margin-left:1.5em}
@page{size:A4;margin:14mm 12mm}
@media print{h2.newpage{break-before:page}}
@media print{body{max-width:none;margin:0;font-size:11px}h2{page-break-after:avoid;break-after:avoid}
 figure img{max-height:120mm}.cols{columns:2}}
"""


def _e(text) -> str:
    return html.escape(str(text))


def _notices(summary: dict) -> str:
    warnings = summary.get("warnings", [])
    caveats = summary.get("caveats", [])
    cache = content.cache_sentence(summary.get("ground_cache", {"used": False}))
    parts = []
    if warnings:
        parts.append("<h3>Warnings</h3><ul>" + "".join(f"<li class=\"warning\">{_e(w)}</li>"
                                                       for w in warnings) + "</ul>")
    else:
        parts.append("<p>No warnings were raised during the run.</p>")
    if caveats:
        parts.append("<h3>Caveats</h3><ul>" + "".join(f"<li>{_e(c)}</li>" for c in caveats) + "</ul>")
    parts.append(f"<p><b>Ground cache:</b> {_e(cache)}</p>")
    klass = "notices" if warnings else "notices clean"
    return f'<div class="{klass}" id="warnings">' + "".join(parts) + "</div>"


def _number(x: float) -> str:
    """``1e-9``, not ``1e-09``."""
    return f"{x:g}".replace("e-0", "e-").replace("e+0", "e+")


def _receiver_table(summary: dict) -> str:
    lv = summary["levels"]
    ref = f"dB re {_number(lv['reference_m_per_s'])} m/s"
    acc = f"dB re {_number(lv['acceleration_reference_m_per_s2'])} m/s²"
    head = ("<tr><th>receiver</th><th>x (m)</th><th>y (m)</th><th>overall velocity level</th>"
            "<th>Wm-weighted</th><th>KB-weighted</th><th>overall acceleration level</th>"
            "<th>band of maximum</th><th>maximum band level</th></tr>"
            f"<tr><th></th><th></th><th></th><th>{ref}</th><th>{ref}</th><th>{ref}</th><th>{acc}</th>"
            f"<th>Hz</th><th>{ref}</th></tr>")
    rows = []
    for rec in summary["receivers"]:
        w = rec["overall_weighted_level_db"]
        rows.append(f"<tr><td>{_e(rec['name'])}</td><td class=num>{rec['x_m']:.2f}</td>"
                    f"<td class=num>{rec['y_m']:.2f}</td><td class=num>{rec['overall_level_db']:.1f}</td>"
                    f"<td class=num>{w['wm']:.1f}</td><td class=num>{w['kb']:.1f}</td>"
                    f"<td class=num>{rec['overall_acceleration_level_db']:.1f}</td>"
                    f"<td class=num>{rec['band_of_maximum_hz']:g}</td>"
                    f"<td class=num>{rec['maximum_band_level_db']:.1f}</td></tr>")
    return f'<table id="receivers">{head}{"".join(rows)}</table>'


def _criteria_table(rows: list, definitions: dict) -> str:
    """One table per criterion (its definition above it): per receiver the value in
    the criterion's metric, the limit, the margin and the verdict."""
    if not rows:
        return "<p>No criteria were chosen.</p>"
    out = []
    for cname in dict.fromkeys(row.criterion for row in rows):
        mine = [row for row in rows if row.criterion == cname]
        also = any(row.note for row in mine)
        body = []
        for row in mine:
            klass = {"pass": "pass", "exceeded": "exceeded"}.get(row.verdict, "nolimit")
            body.append(f"<tr><td>{_e(row.receiver)}</td><td class=num>{_e(row.value)}</td>"
                        f"<td class=num>{_e(row.limit)}</td><td class=num>{_e(row.margin)}</td>"
                        f"<td class={klass}>{_e(row.verdict)}</td>"
                        + (f"<td>{_e(row.note)}</td>" if also else "") + "</tr>")
        out.append(f'<section class="criterion" id="criterion-{_e(cname)}">'
                   f"<h4>{_e(content.criterion_title(cname))}</h4><p>{_e(definitions.get(cname, ''))}</p>"
                   f'<table class="criterion"><tr><th>receiver</th><th>{_e(mine[0].metric)}</th>'
                   "<th>limit</th><th>margin (+ = exceeded)</th><th>verdict</th>"
                   + ("<th>also</th>" if also else "") + "</tr>" + "".join(body) + "</table></section>")
    return "".join(out)


#: Parameter sections shown across the whole width (long values), after the two columns.
_WIDE_SECTIONS = ("Derived quantities",)


def _parameters(sections: list) -> str:
    narrow = [sec for sec in sections if sec.title not in _WIDE_SECTIONS]
    wide = [sec for sec in sections if sec.title in _WIDE_SECTIONS]
    return '<div class="cols">' + _sections(narrow) + "</div>" + _sections(wide)


def _sections(sections: list) -> str:
    out = []
    for sec in sections:
        rows = []
        for depth, key, value in sec.rows:
            pad = f' style="padding-left:{0.6 + 1.2 * max(depth - 1, 0):.1f}em"'
            key_html = f"<b>{_e(key)}</b>" if not value else _e(key)
            rows.append(f"<tr><td class=key{pad}>{key_html}</td><td>{_e(value)}</td></tr>")
        out.append(f"<section><h3>{_e(sec.title)}</h3><table class=params>{''.join(rows)}</table></section>")
    return "".join(out)


def page(summary: dict, *, criteria_rows: list, definitions: dict, sections: list,
         figures: list, scenario_toml: str, description: str = "", map_section: str = "") -> str:
    """The HTML text of ``report.html``.

    ``summary``: the content of summary.json; ``criteria_rows``:
    :func:`railvib.report.content.criteria_rows`; ``definitions``: one sentence per
    criterion; ``sections``: :func:`railvib.report.content.parameter_sections`;
    ``figures``: ``(file name, caption)`` pairs; ``scenario_toml``: the scenario;
    ``map_section``: the HTML of the vibration map (:func:`railvib.report.mapsection.html_section`).
    """
    lv = summary["levels"]
    t_v = f", passage time t_v = {lv['passage_time_s']:.2f} s" if lv.get("passage_time_s") else ""
    figs = "".join(f'<figure><img src="{_e(name)}" alt="{_e(caption)}"><figcaption>{_e(caption)}'
                   "</figcaption></figure>" for name, caption in figures)
    if not figs:
        figs = "<p>No figures were written ([outputs] figures = false).</p>"
    intro = f"<p>{_e(description)}</p>" if description else ""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>railvib: {_e(summary['scenario'])}</title><style>{_STYLE}</style></head><body>
<h1>Ground-borne vibration: scenario {_e(summary['scenario'])}</h1>
{intro}
<p>railvib {_e(summary['railvib_version'])}, {_e(summary['created_utc'])}. Hybrid method: time-domain
train/track simulation, ground transfer mobilities, receiver spectra. Levels: {_e(lv['quantity'])},
{_e(lv['basis'])} (averaging time T = {lv['averaging_time_s']:.2f} s{t_v}), in the bands
{_e(summary['band_range'])}.</p>
<h2>Warnings and caveats</h2>
{_notices(summary)}
<h2>Results</h2>
<h3>Overall levels per receiver</h3>
{_receiver_table(summary)}
<h3>Criteria</h3>
{_criteria_table(criteria_rows, definitions)}
<h2>Figures</h2>
{figs}
{map_section}
<h2 class="newpage">Inputs</h2>
<p>As <code>railvib check</code> lists them: defaults filled in, SI units.</p>
{_parameters(sections)}
<h3>Scenario file</h3>
<pre>{_e(scenario_toml)}</pre>
</body></html>
"""
