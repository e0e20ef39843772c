"""Vibration maps from a scenario: the ``[receivers.grid]`` key, its checks, the run through
``railvib run`` (map.csv, the contour maps, the report section) and the map's values at the
plain receivers against the plain run."""

import csv
import json

import numpy as np
import pytest

from railvib import cli, maps, run, scenario
from railvib.report import mapsection
from railvib.scenario import schema

from small_scenario import edit  # noqa: E402 (tests/ is on the path)

#: SMALL (receivers at 4 and 10 m, x = 40 m) with a grid through them on both sides, cheapened
#: (bands to 31.5 Hz, a coarser time step): the whole run with its report in some seconds.
GRID = "[receivers.grid]\nx = [30.0, 40.0, 50.0]\ny = [-10.0, -4.0, 4.0, 10.0]\n"
GRID_SCENARIO = edit(("x = 40.0\n", "x = 40.0\n" + GRID), ("fmax = 63.0", "fmax = 31.5"),
                     ("dt = 2e-4", "dt = 4e-4"))


def _load(text):
    return scenario.load_scenario(text)


def test_grid_key_reads_and_writes_back():
    s = _load(GRID_SCENARIO)
    assert s.receiver_grid == schema.ReceiverGridSpec(x=(30.0, 40.0, 50.0), y=(-10.0, -4.0, 4.0, 10.0))
    assert [r.name for r in s.receivers] == ["y=4 m", "y=10 m"]  # the plain receivers are kept
    text = s.to_toml()
    assert "[receivers.grid]" in text and "points = [" in text
    assert _load(text) == s
    # without a grid the written form is the list of points, as before
    plain = _load(edit())
    assert plain.receiver_grid is None and "\nreceivers = [" in plain.to_toml()


def test_points_form_with_a_grid():
    text = edit(("distances = [4.0, 10.0]\nx = 40.0\n",
                 "[[receivers.points]]\nx = 40.0\ny = 4.0\nname = 'near'\n"
                 "[[receivers.points]]\nx = 35.0\ny = -8.0\n[receivers.grid]\nx = [35.0, 45.0]\ny = [3.0, 9.0]\n"))
    s = _load(text)
    assert [(r.name, r.x, r.y) for r in s.receivers] == [("near", 40.0, 4.0), ("R2", 35.0, -8.0)]
    assert s.receiver_grid.band is None


@pytest.mark.parametrize("change, path, value, words", [
    (("x = [30.0, 40.0, 50.0]", "x = []"), "receivers.grid.x", "[]", ["not empty"]),
    (("x = [30.0, 40.0, 50.0]", "x = [30.0, nan]"), "receivers.grid.x[1]", "nan", ["NaN"]),
    (("y = [-10.0, -4.0, 4.0, 10.0]", "y = [-10.0, inf]"), "receivers.grid.y[1]", "inf", ["finite"]),
    (("x = [30.0, 40.0, 50.0]", "x = [50.0, 40.0]"), "receivers.grid.x", "[50.0, 40.0]",
     ["strictly increasing"]),
    (("y = [-10.0, -4.0, 4.0, 10.0]", "y = [-10.0, 0.0, 4.0]"), "receivers.grid.y", "[-10, 0, 4]",
     ["[0]", "within 1.5 m of the track centre line", "|y| >= 1.5 m"]),
    (("y = [-10.0, -4.0, 4.0, 10.0]", "y = [-1.0, 4.0]"), "receivers.grid.y", "[-1, 4]", ["[-1]"]),
    (("x = [30.0, 40.0, 50.0]", "x = [30.0, 95.0]"), "receivers.grid.x", "[30, 95]",
     ["[95]", "beyond the sleepers", "analysis.track_length"]),
    (("x = [30.0, 40.0, 50.0]", "x = [" + ", ".join(f"{20 + 0.01 * i:.2f}" for i in range(2600)) + "]"),
     "receivers.grid", None, ["2600 x 4 = 10400 points", f"at most {schema.MAX_GRID_RECEIVERS}"]),
    (("y = [-10.0, -4.0, 4.0, 10.0]\n", "y = [-10.0, -4.0, 4.0, 10.0]\nband = 17.0\n"),
     "receivers.grid.band", "17", ["nominal centre", "31.5 Hz"]),
    (("y = [-10.0, -4.0, 4.0, 10.0]\n", "y = [-10.0, -4.0, 4.0, 10.0]\nband = -2.0\n"),
     "receivers.grid.band", "-2", ["> 0"]),
    (("y = [-10.0, -4.0, 4.0, 10.0]\n", ""), "receivers.grid.y", None, ["missing"]),
    (("y = [-10.0, -4.0, 4.0, 10.0]\n", "y = [4.0]\nbnad = 16.0\n"), "receivers.grid.bnad", None,
     ["did you mean 'band'"]),
    (("distances = [4.0, 10.0]\nx = 40.0\n", ""), "receivers", None,
     ["comes with plain receivers", "receivers.distances or [[receivers.points]]"]),
    (('preset = "soft"', 'preset = "soft"\nmodel = "bem25d"'), "receivers.grid", None,
     ["axisymmetric ground model"]),
])
def test_bad_grids_are_named(change, path, value, words):
    text = GRID_SCENARIO.replace(*change) if change[0] in GRID_SCENARIO else None
    assert text is not None, change
    with pytest.raises(scenario.ScenarioError) as info:
        _load(text)
    messages = [m for m in info.value.errors if m.startswith(path + (" = " if value is not None else ":"))]
    assert messages, info.value.errors
    msg = messages[0]
    if value is not None:
        assert msg.startswith(f"{path} = {value}:"), msg
    for w in words:
        assert w in msg, (w, msg)


def test_a_grid_after_a_list_of_points_says_which_form_to_use():
    text = edit(("[receivers]\ndistances = [4.0, 10.0]\nx = 40.0\n",
                 "[[receivers]]\nx = 40.0\ny = 4.0\n[receivers.grid]\nx = [30.0]\ny = [5.0]\n"))
    with pytest.raises(scenario.ScenarioError, match=r"receivers\[0\]\.grid: a receiver grid needs the "
                                                     r"table form of receivers"):
        _load(text)


def test_distances_and_points_together_are_refused():
    text = edit(("x = 40.0\n", "x = 40.0\n[[receivers.points]]\ny = 5.0\n"))
    with pytest.raises(scenario.ScenarioError, match="receivers.points: give either receivers.distances"):
        _load(text)


def test_builtin_map_scenario_has_a_grid_on_both_sides():
    s = scenario.builtin_scenario("soft_regular_map")
    g = s.receiver_grid
    assert min(g.y) < 0 < max(g.y) and len(g.x) * len(g.y) >= 100
    # the plain receivers lie on the grid (their map values are checked against them)
    for r in s.receivers:
        assert r.x in g.x
    assert 10.0 in g.y
    from railvib import inspect_inputs

    lines = inspect_inputs.resolved_inputs(s)  # what railvib check prints
    assert "  grid (a vibration map): 9 x 12 = 108 receivers, x = 40 .. 80 m (9 values), y = -20 .. 20 m " \
           "(12 values)" in lines


# ---------------------------------------------------------------- the run through the CLI


def _rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    names = [h.split(" [")[0] for h in rows[0]]
    return [dict(zip(names, row)) for row in rows[1:]]


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("grid_run")
    path = folder / "grid.toml"
    path.write_text(GRID_SCENARIO, encoding="utf-8")
    out = folder / "out"
    with pytest.warns(UserWarning, match="passby.time: the forces cover"):  # 80 m of track
        assert cli.main(["run", str(path), "--out", str(out), "--workers", "1"]) == 0
    return out


def test_cli_run_writes_the_map_table_and_figures(grid_run):
    out = grid_run
    for name in ("map.csv", "map_overall.png", "map_wm.png", "map_margin.png", "map_band.png"):
        assert (out / name).is_file(), name
        if name.endswith(".png"):
            assert (out / name).stat().st_size > 10_000
    rows = _rows(out / "map.csv")
    assert len(rows) == 12  # 3 x 4: a row per receiver
    assert {(float(r["x"]), float(r["y"])) for r in rows} == {(x, y) for x in (30, 40, 50) for y in (-10, -4, 4, 10)}
    # the criteria a map can judge; din4150 and vdv need histories: said, not in the table
    header = rows[0].keys()
    for name in ("overall_level", "overall_wm_weighted_level", "iso2631_1989_margin", "fta_value",
                 "fta_margin", "iso2631_wm_value"):
        assert name in header, name
    assert not any(h.startswith(("din4150", "vdv")) for h in header)
    summary = json.loads((out / "summary.json").read_text())
    m = summary["map"]
    assert m["receivers"] == 12 and m["not_judged"] == ["din4150", "vdv"]
    assert m["margin_criterion"] == "iso2631_1989" and m["band_chosen"].startswith("the band of the highest")
    data = np.load(out / "results.npz")
    assert data["map_band_levels_passage"].shape == (12, data["band_centre"].size)
    # the HTML's map section references every map
    page = (out / "report.html").read_text(encoding="utf-8")
    assert '<h2 id="map">Vibration map</h2>' in page
    for name in ("map_overall.png", "map_wm.png", "map_margin.png", "map_band.png"):
        assert f'<img src="{name}"' in page, name
    assert "Not judged on the map: din4150, vdv" in page
    assert (out / "report.pdf").stat().st_size > 10_000


def test_map_table_at_the_plain_receivers_equals_the_plain_run(grid_run):
    # The grid's points (40, 4) and (40, 10) are the plain receivers: their rows of map.csv
    # equal receivers.csv (the same pass-by through the bounded coupling; dB).
    plain = {r["receiver"]: r for r in _rows(grid_run / "receivers.csv")}
    grid = {(float(r["x"]), float(r["y"])): r for r in _rows(grid_run / "map.csv")}
    columns = ("overall_level", "overall_wm_weighted_level", "overall_kb_weighted_level",
               "maximum_band_level", "iso2631_1989_margin", "fta_value", "fta_margin")
    for name, at in (("y=4 m", (40.0, 4.0)), ("y=10 m", (40.0, 10.0))):
        for col in columns:
            assert float(grid[at][col]) == pytest.approx(float(plain[name][col]), abs=0.05), (name, col)
        assert float(grid[at]["iso2631_wm_value"]) == pytest.approx(float(plain[name]["iso2631_wm_value"]),
                                                                    rel=0.006)  # 0.05 dB
    # both sides of a symmetric track over an axisymmetric ground: mirror images within 0.05 dB
    for x in (30.0, 40.0, 50.0):
        for y in (4.0, 10.0):
            assert float(grid[(x, y)]["overall_level"]) == pytest.approx(float(grid[(x, -y)]["overall_level"]),
                                                                         abs=0.05)


def test_map_section_without_a_limit_criterion_has_no_margin_map(tmp_path):
    text = GRID_SCENARIO.replace('criteria = ["iso2631_1989", "fta", "din4150", "vdv", "iso2631_wm"]',
                                 'criteria = ["iso2631_wm"]')
    assert text != GRID_SCENARIO
    with pytest.warns(UserWarning, match="passby.time"):
        result = run.run_scenario(_load(text), None, progress=False, workers=1)
    summary = mapsection.map_summary(result)
    assert summary["margin_criterion"] is None and "margin_db" not in summary
    names = [c[0] for c in mapsection._captions(result, summary)]
    assert names == ["map_overall.png", "map_wm.png", "map_band.png"]
    assert "no margin map" in mapsection.html_section(summary, [])
    # the band of the band map is that of the highest level anywhere on the grid
    r = result.vibration_map.response
    k = np.unravel_index(np.argmax(r.band_levels_passage), r.band_levels_passage.shape)
    assert summary["band_hz"] == r.bands.nominal[k[1]] == maps.band_of_maximum(result.vibration_map)
    # the PDF drawn without Chromium has a page per map and the map's text
    from railvib import report
    from railvib.report import data as report_data
    from railvib.report.pdf import pdf_page_count

    pages = {}
    for with_map in (False, True):
        folder = tmp_path / str(with_map)
        folder.mkdir()
        info = report_data._summary(result)
        figures = []
        if with_map:
            info["map"] = summary
            figures = mapsection.write_map_files(result, folder, summary, csv=False, figures=True)
            assert [name for name, _ in figures] == names
        report.write_report_pages(result, info, folder, [], "basis", pdf_engine="matplotlib",
                                  map_figures=figures)
        pages[with_map] = pdf_page_count(folder / "report.pdf")
    assert pages[True] == pages[False] + 3
    assert "Vibration map" in (tmp_path / "True" / "report.html").read_text(encoding="utf-8")


@pytest.mark.slow
def test_builtin_map_scenario_runs_and_agrees_with_its_receivers():
    result = run.run_scenario(scenario.builtin_scenario("soft_regular_map"), None, progress=False)
    assert result.warnings == ()
    vmap = result.vibration_map
    pts = vmap.response.receivers
    r = result.response
    for i, (x, y) in enumerate(r.receivers):
        hit = np.flatnonzero((pts[:, 0] == x) & (pts[:, 1] == y))
        if hit.size:
            np.testing.assert_allclose(vmap.response.band_levels_passage[hit[0]], r.band_levels_passage[i],
                                       atol=0.05, rtol=0)


def test_a_map_too_big_for_the_memory_is_refused_by_its_key(monkeypatch):
    # 100 x 100 receivers: the map's PSD and its coupling blocks (bounded by the coupling's
    # memory budget) count in the run's memory estimate, and the grid is named as the cause.
    xs = ", ".join(f"{20 + 0.4 * i:g}" for i in range(100))
    ys = ", ".join(f"{v:g}" for v in np.r_[-np.geomspace(30, 2, 50), np.geomspace(2, 30, 50)])
    text = GRID_SCENARIO.replace("x = [30.0, 40.0, 50.0]", f"x = [{xs}]").replace(
        "y = [-10.0, -4.0, 4.0, 10.0]", f"y = [{ys}]")
    monkeypatch.setattr(scenario, "available_memory", lambda: (1e9, "a test"))
    with pytest.raises(scenario.ScenarioError) as info:
        _load(text)
    msg = info.value.errors[0]
    assert msg.startswith("receivers.grid: the run would need about"), msg
    assert "map: vibration map of 10000 receivers" in msg and "fewer grid points (here 10000)" in msg
    # the same grid fits in more memory, and the plain run alone in this one
    monkeypatch.setattr(scenario, "available_memory", lambda: (8e9, "a test"))
    assert _load(text).receiver_grid is not None
    monkeypatch.setattr(scenario, "available_memory", lambda: (1e9, "a test"))
    assert _load(GRID_SCENARIO).receiver_grid is not None


def test_netcdf_output_holds_the_map(tmp_path):
    from scipy.io import netcdf_file

    text = GRID_SCENARIO.replace("[analysis]", '[outputs]\ndata = "netcdf"\nreport = false\nfigures = false\n'
                                 "[analysis]", 1)
    assert text != GRID_SCENARIO
    with pytest.warns(UserWarning, match="passby.time"):
        result = run.run_scenario(_load(text), tmp_path / "out", progress=False, workers=1)
    with netcdf_file(tmp_path / "out" / "results.nc", "r", mmap=False) as nc:
        levels = nc.variables["map_velocity_level"][:].copy()
        x, y = nc.variables["map_receiver_x"][:].copy(), nc.variables["map_receiver_y"][:].copy()
        assert nc.variables["map_velocity_level"].units.decode() == "dB re 1e-09 m/s"
    m = result.vibration_map.response
    np.testing.assert_array_equal(levels[:, 1], m.band_levels_passage)
    np.testing.assert_array_equal(np.column_stack([x, y]), m.receivers)
    assert (tmp_path / "out" / "map.csv").is_file() and not (tmp_path / "out" / "map_overall.png").exists()
