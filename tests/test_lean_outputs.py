"""Lean output folders: narrow-band spectra on the ground grid and no histories by
default; full histories and fine-grid spectra only on request ([outputs])."""

import json

import numpy as np
import pytest

from railvib import run, scenario
from railvib.hybrid import GroundCache

from small_scenario import CRITERIA_LINE, edit  # noqa: E402 (tests/ is on the path)

#: One ground evaluation shared by the runs of this module (same ground, grid and geometry).
CACHE = GroundCache()

# The shared small scenario, 4-20 Hz, the default criterion, with a long record (30 s,
# zero padded): about 570 force-spectrum lines, so that the ground is evaluated on a
# coarser grid.
SMALL = edit(('name = "small"', 'name = "small_long"'), ("fmax = 63.0", "fmax = 20.0"),
             (CRITERIA_LINE, ""), add="record_duration = 30.0\n")


def _run(tmp_path_factory, name, outputs=""):
    out = tmp_path_factory.mktemp("lean") / name
    text = SMALL + ("\n[outputs]\n" + outputs if outputs else "")
    return run.run_scenario(scenario.load_scenario(text), out, progress=False, workers=1, cache=CACHE), out


@pytest.fixture(scope="module")
def lean(tmp_path_factory):
    return _run(tmp_path_factory, "lean")


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    return _run(tmp_path_factory, "full", 'time_histories = true\nspectra = "full"\n')


def test_defaults_are_lean():
    s = scenario.load_scenario(SMALL)
    assert s.outputs.time_histories is False and s.outputs.spectra == "ground"
    for name in scenario.builtin_scenario_names():
        outputs = scenario.builtin_scenario(name).outputs
        assert outputs.time_histories is False and outputs.spectra == "ground", name


def test_default_folder_has_no_histories_nor_fine_grid(lean):
    result, out = lean
    r = result.response
    assert not (out / "passby.npz").exists()
    with np.load(out / "results.npz") as data:
        assert not {"time", "velocity", "sleeper_time", "sleeper_force"} & set(data.files)
        f, psd, mob = data["frequency"], data["psd"], data["nearest_sleeper_mobility"]
        np.testing.assert_allclose(data["band_levels"], r.band_levels)
    # Spectra on the ground's grid (0.25 Hz steps), not on the 1 / 30 s force-spectrum grid.
    assert r.frequency.size > 500
    assert f.size < r.frequency.size / 5
    np.testing.assert_allclose(np.diff(f)[:-1], 0.25, atol=np.diff(r.frequency)[0])
    assert psd.shape == (2, f.size) and mob.shape == (2, f.size)
    # The PSD is averaged over the lines of each grid cell: its integral (the
    # mean square) is that of the fine PSD to 1 %.
    ms_fine = np.sum(r.psd, axis=1) * (r.frequency[1] - r.frequency[0])
    df = r.frequency[1] - r.frequency[0]
    edges = np.concatenate(([r.frequency[0] - df / 2], (f[1:] + f[:-1]) / 2, [r.frequency[-1] + df / 2]))
    ms_grid = np.sum(psd * np.diff(edges), axis=1)
    np.testing.assert_allclose(ms_grid, ms_fine, rtol=0.01)
    # The mobility at a grid frequency is the one used there.
    k = int(np.argmin(np.abs(r.frequency - f[10])))
    nearest = result_nearest(result)
    np.testing.assert_allclose(mob[:, 10], r.sleeper_mobility(nearest)[:, k])
    rows = (out / "receiver_psd.csv").read_text().splitlines()
    assert len(rows) == 1 + f.size


def result_nearest(result):
    xs = result.response.sleeper_positions
    return np.array([int(np.argmin(np.hypot(xs - x, y))) for x, y in result.response.receivers])


def test_an_interpolated_ground_grid_is_a_caveat_of_the_report(lean):
    # 30 s of record: the ground is evaluated on a coarser grid and interpolated,
    # which the report says at its top and summary.json lists.
    result, out = lean
    summary = json.loads((out / "summary.json").read_text())
    (caveat,) = summary["caveats"]
    assert "interpolated in log-magnitude and unwrapped phase" in caveat and caveat in result.caveats
    page = (out / "report.html").read_text()
    assert page.index("interpolated in log-magnitude") < page.index("<h2>Results</h2>")


def test_histories_and_fine_grid_on_request(full):
    result, out = full
    r = result.response
    assert (out / "passby.npz").is_file()
    with np.load(out / "results.npz") as data:
        np.testing.assert_allclose(data["frequency"], r.frequency)
        np.testing.assert_allclose(data["psd"], r.psd)
        np.testing.assert_allclose(data["velocity"], r.velocity)
        np.testing.assert_allclose(data["sleeper_force"], result.passby.sleeper_force_total)
        assert json.loads(str(data["metadata"]))["spectra"] == "full"
    assert len((out / "receiver_psd.csv").read_text().splitlines()) == 1 + r.frequency.size


def test_lean_folder_is_much_smaller(lean, full):
    size = {name: sum(p.stat().st_size for p in out.iterdir()) for name, (_, out) in
            (("lean", lean), ("full", full))}
    assert size["lean"] < size["full"] / 5


def test_bands_only(tmp_path):
    text = SMALL + '\n[outputs]\nspectra = "bands"\nfigures = false\nreport = false\n'
    out = tmp_path / "bands"
    run.run_scenario(scenario.load_scenario(text), out, progress=False, workers=1, cache=CACHE)
    assert not (out / "receiver_psd.csv").exists()
    with np.load(out / "results.npz") as data:
        assert "psd" not in data.files and "band_levels" in data.files


@pytest.mark.parametrize("entry, message", [
    ('spectra = "ful"', "outputs.spectra = 'ful': must be one of 'bands', 'ground', 'full' "
                        "(did you mean 'full'?)"),
    ("spectra = 1", "outputs.spectra = 1: must be one of 'bands', 'ground', 'full', not an integer"),
    ("time_historys = true", "outputs.time_historys: unknown key (did you mean 'time_histories'?)"),
    ('time_histories = "yes"', "outputs.time_histories = 'yes': must be true or false, not a string"),
])
def test_outputs_keys_are_checked(entry, message):
    with pytest.raises(scenario.ScenarioError) as info:
        scenario.load_scenario(SMALL + "\n[outputs]\n" + entry + "\n")
    (error,) = info.value.errors
    assert error.startswith(message), error


@pytest.mark.slow
def test_builtin_scenario_folder_at_most_20_mb(tmp_path):
    out = tmp_path / "soft_regular"
    run.run_scenario(scenario.builtin_scenario("soft_regular"), out, progress=False)
    size = sum(p.stat().st_size for p in out.iterdir())
    assert size <= 20e6, f"{size / 1e6:.1f} MB"


@pytest.mark.parametrize("histories", [False, True])
def test_netcdf_is_self_describing(tmp_path, histories):
    # Read with scipy's netCDF reader only: no railvib involved.
    from scipy.io import netcdf_file

    text = SMALL + '\n[outputs]\ndata = "netcdf"\nfigures = false\nreport = false\n'
    text += f"time_histories = {str(histories).lower()}\n"
    out = tmp_path / "nc"
    result = run.run_scenario(scenario.load_scenario(text), out, progress=False, workers=1, cache=CACHE)
    r = result.response
    assert (out / "results.nc").is_file() and not (out / "results.npz").exists()
    with netcdf_file(out / "results.nc", "r", mmap=False) as nc:
        assert nc.Conventions == b"CF-1.8"
        assert scenario.load_scenario(nc.scenario_toml.decode()) == result.scenario
        lv = nc.variables["velocity_level"]
        assert lv.dimensions == ("receiver", "basis", "band")
        assert lv.units == b"dB re 1e-09 m/s"
        np.testing.assert_allclose(lv[:, 0, :], r.band_levels)
        np.testing.assert_allclose(lv[:, 1, :], r.band_levels_passage)
        assert nc.variables["band"].units == b"Hz"
        assert nc.variables["velocity_psd"].units == b"m2 s-2 Hz-1"
        assert nc.variables["frequency"].shape[0] < r.frequency.size / 5
        names = [b"".join(row).decode() for row in nc.variables["receiver_name"][:]]
        assert names == list(result.built.receiver_names)
        if histories:
            np.testing.assert_allclose(nc.variables["velocity"][:], r.velocity)
            assert nc.variables["time"].units == b"s"
        else:
            assert "time" not in nc.dimensions


def test_netcdf_opens_with_xarray_with_named_dimensions_and_units(tmp_path):
    """The results file is an xarray Dataset without railvib: named dimensions,
    coordinates and CF units as attributes (xarray decodes the file itself)."""
    import xarray as xr
    text = SMALL + '\n[outputs]\ndata = "netcdf"\nfigures = false\nreport = false\n'
    out = tmp_path / "nc"
    result = run.run_scenario(scenario.load_scenario(text), out, progress=False, workers=1, cache=CACHE)
    r = result.response
    with xr.open_dataset(out / "results.nc", engine="scipy") as ds:
        lv = ds["velocity_level"]
        assert lv.dims == ("receiver", "basis", "band")
        assert lv.attrs["units"] == "dB re 1e-09 m/s"
        assert ds["band"].attrs["units"] == "Hz"
        assert ds["velocity_psd"].attrs["units"] == "m2 s-2 Hz-1"
        np.testing.assert_allclose(lv.isel(basis=0).values, r.band_levels)
        np.testing.assert_allclose(lv.isel(basis=1).values, r.band_levels_passage)
        assert ds.attrs["Conventions"] == "CF-1.8"
