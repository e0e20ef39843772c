"""The data files of a run report: summary.json's content, the CSV tables, results.npz / .nc.

Moved here from :mod:`railvib.run` unchanged in what they write; see
:mod:`railvib.report` for the list of files.
"""

from __future__ import annotations

import time

import numpy as np

from railvib import hybrid, spectra
from railvib.io import REPORT_GENERATOR
from railvib.run import ScenarioRun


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
    band of maximum and the criteria (:func:`railvib.run.evaluate_criteria`) with
    their values and margins: the ``receivers`` of ``summary.json`` (``levels``:
    the band levels judged, on the passage-time basis when ``passage``); the rows
    of a vibration map's table too (:func:`railvib.maps.map_table`)."""
    weighted = {w: r.weighted_overall_levels(w, passage=passage) for w in WEIGHTED_OVERALL}
    acceleration = r.band_acceleration_levels(passage=passage)
    receivers = []
    for i, name in enumerate(names):
        with np.errstate(divide="ignore"):
            overall = spectra.energy_sum_db(levels[i])
            overall_acceleration = spectra.energy_sum_db(acceleration[i])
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
    """The content of ``summary.json``: per receiver the overall levels and the
    criteria, the basis of the levels, the warnings and caveats of the run, what
    the ground cache said, the stage timings and the scenario as TOML."""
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
        "band_range": f"{r.bands.nominal[0]:g}-{r.bands.nominal[-1]:g} Hz "
                      f"({r.bands.nominal.size} third-octave bands)",
        "warnings": list(getattr(run, "warnings", ())),
        "caveats": list(getattr(run, "caveats", ())),
        "ground_cache": dict(getattr(run, "ground_cache", {"used": False})),
        "criteria": {k: c["description"] for k, c in run.criteria.items()},
        "receivers": receivers,
        "stage_seconds": run.stage_seconds,
        "inputs_toml": run.scenario.to_toml(),
    }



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
    with ``time_histories`` ``time``, with a vibration map ``map_x``, ``map_y`` and
    ``map_receiver`` (its ``map_velocity_level``); every variable has ``units`` and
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
        vmap = getattr(run, "vibration_map", None)
        if vmap is not None:  # [receivers.grid]: the map's points and levels on their own dimensions
            dims.update(map_x=vmap.grid.x.size, map_y=vmap.grid.y.size, map_receiver=vmap.grid.points.shape[0])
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
        over_t = r.band_acceleration_levels()
        acc = np.stack([over_t, r.band_acceleration_levels(passage=True) if r.passage_time
                        else np.full_like(over_t, np.nan)], axis=1)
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
        if vmap is not None:
            m = vmap.response
            var("map_x", vmap.grid.x, ("map_x",), "m", "vibration map: positions along the track")
            var("map_y", vmap.grid.y, ("map_y",), "m", "vibration map: distances from the track centre line")
            var("map_receiver_x", m.receivers[:, 0], ("map_receiver",), "m",
                "vibration map receiver position along the track (receiver k at map_x[k % n_x], map_y[k // n_x])")
            var("map_receiver_y", m.receivers[:, 1], ("map_receiver",), "m",
                "vibration map receiver distance from the track centre line")
            map_passage = (m.band_levels_passage if m.band_levels_passage is not None
                           else np.full_like(m.band_levels, np.nan))
            map_levels = np.stack([m.band_levels, map_passage], axis=1)
            var("map_velocity_level", np.where(np.isfinite(map_levels), map_levels, np.nan),
                ("map_receiver", "basis", "band"), ref,
                "vibration map: third-octave r.m.s. vertical velocity level", _FillValue=np.nan)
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
