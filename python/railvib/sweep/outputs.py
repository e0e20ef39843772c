"""The outputs of a study: tidy tables, a netCDF file and one HTML page.

Files written to the output folder (:func:`write_study`):

- ``cases.csv``: a row per case x receiver: the case index, every varied parameter
  (a column named by its key path, with the key's unit), the receiver and the columns
  of ``railvib run``'s ``receivers.csv`` (overall, Wm- and KB-weighted and
  acceleration levels, band of maximum, per criterion value, limit, margin, worst band);
- ``bands.csv``: a row per case x receiver x third-octave band: the varied parameters,
  the receiver, the band and the velocity levels (the judged basis, over T, normalised
  to t_v) and the acceleration level;
- ``cases.parquet``, ``bands.parquet`` (and ``realisations.parquet``): the same tables
  (the same column names without the unit, which each field's metadata holds as
  ``unit``; counts as int64, labels as strings), only when ``pyarrow`` is installed
  (``pip install 'railvib[parquet]'``); without it ``study.json``'s ``notes`` and the
  command say so;
- ``study.nc``: netCDF-3 (CF-style, readable by ``xarray.open_dataset``): dimensions
  ``case``, ``receiver``, ``band``; the varied parameters as variables of ``case``
  (``parameter_<k>``, ``long_name`` the key path) with their units, or text labels;
  the levels, overall levels and criteria margins; and ``velocity_level_grid`` on the
  study's own dimensions: one per grid key path, named by it, with its values as the
  dimension's coordinate (numbers with their unit, or text labels such as ground
  preset names: strings in xarray), ``cases`` for the zipped lists (each zipped key
  path a coordinate along it) and ``roughness.seed`` for the realisations; then
  receiver and band;
- ``study.html`` with ``level_vs_<parameter>.png``: the overall level of each receiver
  against each numeric varied parameter, and a table of the worst cases;
- ``realisations.csv`` (a study with ``realisations``): a row per case x receiver with
  the realisations averaged, the averaged cross-spectral-matrix path
  (:func:`realisation_means`): overall level, its spread over the seeds, band levels;
- ``study.json``: the study (its text), the task counts, the evaluations computed,
  the failed cases with their parameters and errors, the wall time;
- ``cases/``: one record per finished case (what a re-run resumes from).
"""

from __future__ import annotations

import html
import importlib.util
import os
import tempfile
from pathlib import Path

import numpy as np

from railvib import spectra
from railvib.io import write_csv, write_json
from railvib.scenario import schema

__all__ = ["write_study", "case_columns", "band_columns", "realisation_means", "realisation_columns"]

#: Worst cases listed in study.html.
WORST_CASES = 10


def _unit(path: str) -> str:
    from railvib.sweep.study import resolve_key

    try:
        return resolve_key(path)[0].unit
    except ValueError:
        return ""


def _param_value(value):
    """A parameter as a table cell: a number, a string as it is (a preset name), or text
    for lists."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        return value
    return schema._fmt(value)


def _param_columns(result, rows_per_case: list) -> list:
    cols = []
    for path in result.study.varied:
        vals = [_param_value(c.parameters.get(path)) for c, n in zip(result.cases, rows_per_case)
                for _ in range(n)]
        numeric = all(isinstance(v, float) for v in vals)
        cols.append((path, _unit(path) if numeric else "",
                     np.array(vals, dtype=float) if numeric else [str(v) for v in vals]))
    return cols


def case_columns(result) -> list:
    """The columns of ``cases.csv`` as (name, unit, values)."""
    from railvib.sweep.execute import run_tables

    _receiver_table = run_tables()[1]

    per_case = [_receiver_table({"receivers": c.receivers}, f"dB re {c.reference:g} m/s")
                for c in result.cases]
    if not per_case:
        return []
    n_rows = [len(c.receivers) for c in result.cases]
    cols: list = [("case", "", np.repeat([c.index for c in result.cases], n_rows).astype(float))]
    cols += _param_columns(result, n_rows)
    for j, (name, unit, _) in enumerate(per_case[0]):
        values = [v for table in per_case for v in table[j][2]]
        if all(isinstance(v, str) and v not in ("inf", "-inf") for v in values):
            cols.append((name, unit, values))
        else:
            cols.append((name, unit, np.array([float(v) for v in values])))
    return cols


def band_columns(result) -> list:
    """The columns of ``bands.csv`` as (name, unit, values)."""
    rows = []
    for c in result.cases:
        over_t = np.asarray(c.band_levels)
        passage = None if c.band_levels_passage is None else np.asarray(c.band_levels_passage)
        judged = passage if passage is not None and "t_v" in c.basis else over_t
        acc = np.asarray(c.band_acceleration_levels)
        for i, rec in enumerate(c.receivers):
            for j, band in enumerate(c.band_nominal):
                rows.append((c, rec, band, judged[i, j], over_t[i, j],
                             np.nan if passage is None else passage[i, j], acc[i, j]))
    if not rows:
        return []
    ref = f"dB re {result.cases[0].reference:g} m/s"
    n_rows = [len(c.receivers) * len(c.band_nominal) for c in result.cases]
    cols: list = [("case", "", np.array([r[0].index for r in rows], dtype=float))]
    cols += _param_columns(result, n_rows)
    cols += [("receiver", "", [r[1]["name"] for r in rows]),
             ("band_nominal", "Hz", np.array([r[2] for r in rows], dtype=float)),
             ("velocity_level", ref, np.array([r[3] for r in rows])),
             ("velocity_level_over_T", ref, np.array([r[4] for r in rows]))]
    passage = np.array([r[5] for r in rows])
    if not np.any(np.isnan(passage)):
        cols.append(("velocity_level_passage", ref, passage))
    cols.append(("acceleration_level", f"dB re {spectra.ACCELERATION_REF:g} m/s^2",
                 np.array([r[6] for r in rows])))
    return cols


def realisation_means(result) -> list:
    """The roughness realisations of each case averaged (a study with ``realisations``).

    The receiver PSD averaged over the realisations is that of the averaged cross
    spectral matrix, S_ww = Y^H <S_FF> Y (:func:`railvib.hybrid.receiver_psd` with
    ``S_FF``): the realisations share the record length T, so the band powers average
    the same way.  Returns one dict per case and receiver: ``parameters`` (without
    ``roughness.seed``), ``receiver``, ``realisations`` (how many finished),
    ``band_levels`` (dB, the judged basis), ``overall_level_db`` (from the averaged band
    powers) and the ``overall_min_db`` / ``overall_max_db`` of the single realisations.
    """
    n = result.study.realisations
    if n <= 1:
        return []
    groups: dict = {}
    for c in result.cases:
        groups.setdefault(c.index // n, []).append(c)
    rows = []
    for members in groups.values():
        params = {k: v for k, v in members[0].parameters.items() if k != "roughness.seed"}
        for i, rec in enumerate(members[0].receivers):
            levels = np.array([_judged(c)[i] for c in members])
            with np.errstate(divide="ignore"):
                mean = 10 * np.log10(np.mean(10 ** (levels / 10), axis=0))
                overall = 10 * np.log10(np.sum(10 ** (mean / 10)))
            singles = [c.receivers[i]["overall_level_db"] for c in members]
            rows.append({"parameters": params, "receiver": rec["name"], "realisations": len(members),
                         "band_nominal": members[0].band_nominal, "band_levels": mean,
                         "overall_level_db": overall, "overall_min_db": min(singles),
                         "overall_max_db": max(singles), "reference": members[0].reference})
    return rows


def _judged(c) -> np.ndarray:
    """A case's band levels on the basis its criteria judge (t_v when normalised)."""
    if c.band_levels_passage is not None and "t_v" in c.basis:
        return np.asarray(c.band_levels_passage)
    return np.asarray(c.band_levels)


def realisation_columns(result) -> list:
    """The columns of ``realisations.csv`` (one row per case x receiver, seeds averaged)."""
    rows = realisation_means(result)
    if not rows:
        return []
    ref = f"dB re {rows[0]['reference']:g} m/s"
    cols = []
    for path in result.study.varied:
        if path == "roughness.seed":
            continue
        vals = [_param_value(r["parameters"].get(path)) for r in rows]
        numeric = all(isinstance(v, float) for v in vals)
        cols.append((path, _unit(path) if numeric else "",
                     np.array(vals, dtype=float) if numeric else [str(v) for v in vals]))
    cols += [("receiver", "", [r["receiver"] for r in rows]),
             ("realisations", "", np.array([r["realisations"] for r in rows], dtype=float)),
             ("overall_level", ref, np.array([r["overall_level_db"] for r in rows])),
             ("overall_level_min", ref, np.array([r["overall_min_db"] for r in rows])),
             ("overall_level_max", ref, np.array([r["overall_max_db"] for r in rows]))]
    for j, band in enumerate(rows[0]["band_nominal"]):
        cols.append((f"level_{band:g}Hz", ref, np.array([r["band_levels"][j] for r in rows])))
    return cols


def _replace_atomically(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


#: Columns of the tables that count things (written as integers to Parquet).
_COUNT_COLUMNS = ("case", "realisations")


def _is_integer_key(path: str) -> bool:
    from railvib.sweep.study import resolve_key

    try:
        return resolve_key(path)[0].kind == "int"
    except ValueError:
        return False


def parquet_available() -> bool:
    """Whether ``pyarrow`` is importable (the Parquet tables are written only then)."""
    return importlib.util.find_spec("pyarrow") is not None


#: Said in study.json and on the terminal when pyarrow is missing.
NO_PARQUET = ("the Parquet tables (cases.parquet, bands.parquet, realisations.parquet) were not written: "
              "pyarrow is not installed (pip install 'railvib[parquet]'); the CSV tables hold the same data")


def _parquet(path: Path, cols: list) -> None:
    """The columns of a CSV table as a Parquet file: the same names without the unit, the unit
    in each field's metadata (``unit``), labels as strings, counts (case index, realisations,
    an integer key such as ``roughness.seed``) as int64, the rest float64 (a level of -inf dB,
    an empty CSV field, stays -inf)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields, arrays = [], []
    for name, unit, values in cols:
        if isinstance(values, list) and all(isinstance(v, str) for v in values):
            array = pa.array(values, type=pa.string())
        else:
            numbers = np.asarray(values, dtype=float)
            integral = bool(np.all(np.isfinite(numbers)) and np.all(numbers == np.round(numbers)))
            if integral and (name in _COUNT_COLUMNS or _is_integer_key(name)):
                array = pa.array(numbers.astype(np.int64), type=pa.int64())
            else:
                array = pa.array(numbers, type=pa.float64())
        fields.append(pa.field(name, array.type, metadata={"unit": unit}))
        arrays.append(array)
    pq.write_table(pa.Table.from_arrays(arrays, schema=pa.schema(fields)), path)


def write_study(result, out_dir) -> Path:
    """Write the outputs of a :class:`railvib.sweep.StudyResult` to ``out_dir`` (see the module doc)."""
    out = Path(os.path.abspath(os.fspath(out_dir)))
    out.mkdir(parents=True, exist_ok=True)
    cases, bands = case_columns(result), band_columns(result)
    if cases:
        means = realisation_columns(result)
        tables = {"cases": cases, "bands": bands, **({"realisations": means} if means else {})}
        for stem, cols in tables.items():
            _replace_atomically(out / f"{stem}.csv", lambda p, cols=cols: write_csv(p, cols))
            if parquet_available():
                _replace_atomically(out / f"{stem}.parquet", lambda p, cols=cols: _parquet(p, cols))
        _replace_atomically(out / "study.nc", lambda p: write_netcdf(p, result))
    figures = _write_figures(result, out) if cases else []
    _replace_atomically(out / "study.html", lambda p: p.write_text(_html(result, figures), encoding="utf-8"))
    _replace_atomically(out / "study.json", lambda p: write_json(p, _summary(result)))
    return out


def _summary(result) -> dict:
    import railvib

    labels = {c.index: c.label() for c in result.study.cases}
    return {"study": result.study.name, "railvib_version": railvib.__version__,
            "cases": len(result.study.cases), "finished": len(result.cases),
            "resumed": result.resumed, "cached": result.cached, "tasks": result.tasks, "computed": result.computed,
            "failures": [{"case": f.index, "parameters": f.parameters, "label": labels.get(f.index, ""),
                          "error": f.error} for f in result.failures],
            "corrupted_cache_entries": result.corrupted, "seconds": result.seconds,
            "notes": [] if parquet_available() else [NO_PARQUET],
            "study_toml": result.study.text}


def write_netcdf(path, result) -> None:
    """The study as netCDF-3 (dimensions case, receiver, band; CF-style units and names)."""
    from scipy.io import netcdf_file

    cs = result.cases
    n_r = max(len(c.receivers) for c in cs)
    n_b = len(cs[0].band_nominal)
    ref = f"dB re {cs[0].reference:g} m/s"
    with netcdf_file(path, "w", version=2) as nc:
        nc.Conventions = "CF-1.8"
        nc.title = f"railvib study {result.study.name}: ground-borne vibration per case and receiver"
        import railvib

        nc.source = f"railvib {railvib.__version__}"
        nc.study_toml = result.study.text
        for dim, size in (("case", len(cs)), ("receiver", n_r), ("band", n_b)):
            nc.createDimension(dim, size)

        def var(name, data, dims, units, long_name):
            v = nc.createVariable(name, "d", dims)
            v[:] = data
            v.units = units
            v.long_name = long_name
            v._FillValue = np.nan

        var("case", [c.index for c in cs], ("case",), "1", "case index in the study")
        for k, path_ in enumerate(result.study.varied):
            vals = [_param_value(c.parameters.get(path_)) for c in cs]
            if all(isinstance(v, float) for v in vals):
                v = nc.createVariable(f"parameter_{k}", "d", ("case",))
                v[:] = vals
                v.units = _unit(path_) or "1"
            else:
                v = _text_variable(nc, f"parameter_{k}", "case", vals)
            v.long_name = path_
        var("band", cs[0].band_nominal, ("band",), "Hz", "third-octave band, nominal centre frequency")

        def stack(get):
            a = np.full((len(cs), n_r, n_b), np.nan)
            for i, c in enumerate(cs):
                val = get(c)
                if val is not None:
                    val = np.asarray(val, dtype=float)
                    a[i, :val.shape[0]] = val
            return a

        var("velocity_level", stack(lambda c: c.band_levels), ("case", "receiver", "band"), ref,
            "third-octave r.m.s. vertical velocity level over T")
        _grid_variables(nc, result, stack, n_r, n_b, ref)
        var("velocity_level_passage", stack(lambda c: c.band_levels_passage), ("case", "receiver", "band"),
            ref, "third-octave r.m.s. vertical velocity level normalised to the passage time")
        overall = np.full((len(cs), n_r), np.nan)
        y = np.full((len(cs), n_r), np.nan)
        for i, c in enumerate(cs):
            for j, rec in enumerate(c.receivers):
                overall[i, j] = rec["overall_level_db"]
                y[i, j] = rec["y_m"]
        var("overall_level", overall, ("case", "receiver"), ref, "overall velocity level (judged basis)")
        var("receiver_y", y, ("case", "receiver"), "m", "receiver distance from the track centre line")
        for cname in cs[0].receivers[0]["criteria"]:
            if "margin_db" in cs[0].receivers[0]["criteria"][cname]:
                m = np.full((len(cs), n_r), np.nan)
                for i, c in enumerate(cs):
                    for j, rec in enumerate(c.receivers):
                        val = rec["criteria"][cname].get("margin_db")
                        m[i, j] = float(val) if val is not None else np.nan
                var(f"{cname}_margin", m, ("case", "receiver"), "dB",
                    f"{cname} margin (positive: the criterion is exceeded)")


def _grid_variables(nc, result, stack, n_r: int, n_b: int, ref: str) -> None:
    """The levels on the study's own dimensions: one per axis (a grid key, ``cases``,
    ``roughness.seed``), named by the key path with its values as coordinate, then
    receiver and band (NaN for a case that did not finish)."""
    axes = result.study.axes
    if not axes:
        return
    shape = tuple(len(values) for _, values in axes)
    if int(np.prod(shape)) != len(result.study.cases):
        return
    for name, values in axes:
        nc.createDimension(name, len(values))
        labels = [_param_value(x) for x in values]
        if all(isinstance(x, float) for x in labels):
            v = nc.createVariable(name, "d", (name,))
            v[:] = np.array(labels, dtype=float)
            v.units = (_unit(name) or "1") if name != "cases" else "1"
            v.long_name = name if name != "cases" else "index into the zipped lists of [cases]"
        else:  # labels: the dimension's coordinate (xarray reads it as strings)
            _text_variable(nc, name, name, labels).long_name = name
    zipped = _zipped_coordinates(nc, result, axes, shape)
    dims = tuple(name for name, _ in axes) + ("receiver", "band")
    full = np.full((len(result.study.cases), n_r, n_b), np.nan)
    for k, case_levels in zip([c.index for c in result.cases], stack(lambda c: _judged(c))):
        full[k] = case_levels
    v = nc.createVariable("velocity_level_grid", "d", dims)
    v[:] = full.reshape(shape + (n_r, n_b))
    v.units = ref
    v.long_name = "third-octave r.m.s. vertical velocity level (judged basis) on the study's dimensions"
    v._FillValue = np.nan
    if zipped:
        v.coordinates = " ".join(zipped)


def _text_variable(nc, name: str, dim: str, labels: list):
    """A variable of text labels along ``dim``: characters (netCDF-3 has no strings) with a
    ``<name>_length`` dimension and ``_Encoding = "utf-8"``, which xarray and other CF readers
    decode into strings (a variable named as its dimension: that dimension's coordinate)."""
    texts = [str(x).encode("utf-8") for x in labels]
    width = max(1, max(len(t) for t in texts))
    nc.createDimension(f"{name}_length", width)
    chars = np.zeros((len(texts), width), dtype="S1")
    for i, t in enumerate(texts):
        chars[i, :len(t)] = np.frombuffer(t, dtype="S1")
    v = nc.createVariable(name, "c", (dim, f"{name}_length"))
    v[:] = chars
    v._Encoding = "utf-8"
    return v


def _zipped_coordinates(nc, result, axes, shape) -> list:
    """The zipped key paths of ``[cases]`` as coordinates along the ``cases`` dimension
    (their values per position in the lists), named by the key path; returns the names."""
    names = [name for name, _ in axes]
    if "cases" not in names:
        return []
    position = names.index("cases")
    n_zip = shape[position]
    seeds = result.study.realisations > 1
    keys = [k for k in result.study.varied if k not in names and not (seeds and k == "roughness.seed")]
    values: dict = {k: [None] * n_zip for k in keys}
    for case in result.study.cases:
        j = int(np.unravel_index(case.index, shape)[position])
        for k in keys:
            values[k][j] = _param_value(case.parameters.get(k))
    for k in keys:
        if all(isinstance(x, float) for x in values[k]):
            v = nc.createVariable(k, "d", ("cases",))
            v[:] = np.array(values[k], dtype=float)
            v.units = _unit(k) or "1"
        else:
            v = _text_variable(nc, k, "cases", values[k])
        v.long_name = f"{k} (a zipped list of [cases])"
    return keys


def _numeric_parameters(result) -> list:
    out = []
    for path in result.study.varied:
        vals = [c.parameters.get(path) for c in result.cases]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            out.append(path)
    return out


def _write_figures(result, out: Path) -> list:
    from railvib import plots

    figures = []
    for k, path in enumerate(_numeric_parameters(result)):
        fig = plots.new_figure()
        ax = fig.add_subplot()
        names = [rec["name"] for rec in result.cases[0].receivers]
        for j, name in enumerate(names):
            xs = [c.parameters[path] for c in result.cases if j < len(c.receivers)]
            ys = [c.receivers[j]["overall_level_db"] for c in result.cases if j < len(c.receivers)]
            ax.plot(xs, ys, "o", label=name)
        unit = _unit(path)
        ax.set_xlabel(f"{path}" + (f" ({unit})" if unit else ""))
        ax.set_ylabel(f"overall level, dB re {result.cases[0].reference:g} m/s")
        ax.set_title(f"overall level against {path}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        name = f"level_vs_{k}.png"
        _replace_atomically(out / name, lambda p: plots.save_figure(fig, p))
        figures.append((name, path))
    return figures


def _worst(result) -> list:
    rows = []
    for c in result.cases:
        for rec in c.receivers:
            margins = [float(v["margin_db"]) for v in rec["criteria"].values()
                       if isinstance(v.get("margin_db"), (int, float))]
            rows.append((max(margins) if margins else None, rec["overall_level_db"], c, rec))
    return sorted(rows, key=lambda r: (-(r[0] if r[0] is not None else -np.inf), -r[1]))[:WORST_CASES]


def _html(result, figures) -> str:
    esc = html.escape
    labels = {c.index: c.label() for c in result.study.cases}
    worst = "".join(
        f"<tr><td>{c.index}</td><td>{esc(labels.get(c.index, ''))}</td><td>{esc(rec['name'])}</td>"
        f"<td>{rec['overall_level_db']:.1f}</td><td>{'' if m is None else f'{m:+.1f}'}</td></tr>"
        for m, _, c, rec in _worst(result))
    failed = "".join(f"<li>case {f.index} ({esc(labels.get(f.index, ''))}): {esc(f.error)}</li>"
                     for f in result.failures)
    figs = "".join(f'<figure><img src="{n}" alt="{esc(p)}"><figcaption>overall level against '
                   f'{esc(p)}</figcaption></figure>' for n, p in figures)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>railvib study: {esc(result.study.name)}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}table{{border-collapse:collapse}}
td,th{{border:1px solid #aaa;padding:0.2em 0.6em}}img{{max-width:100%}}
pre{{background:#f4f4f4;padding:1em;overflow:auto}}</style></head><body>
<h1>Study {esc(result.study.name)}</h1>
<p>{len(result.cases)} of {len(result.study.cases)} cases finished, {len(result.failures)} failed;
varied: {esc(', '.join(result.study.varied)) or 'nothing'}. Tasks: {esc(str(result.tasks))};
computed: {esc(str(result.computed))}; {result.seconds:.1f} s.</p>
<h2>Worst cases</h2>
<table><tr><th>case</th><th>parameters</th><th>receiver</th><th>overall (dB)</th>
<th>largest criterion margin (dB, + = exceeded)</th></tr>{worst}</table>
{'<h2>Failed cases</h2><ul>' + failed + '</ul>' if failed else ''}
{figs}
<h2>Study file</h2><pre>{esc(result.study.text)}</pre>
</body></html>
"""
