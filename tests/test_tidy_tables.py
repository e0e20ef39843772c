"""receivers.csv (one row per receiver) and bands_long.csv (band levels in long form)."""

import csv
import json

import numpy as np
import pytest

from railvib import run, scenario

from small_scenario import edit  # noqa: E402 (tests/ is on the path)

# The shared small scenario, 4-31.5 Hz, four criteria, no figures or report.
SMALL = edit(('name = "small"', 'name = "tidy"'), ("fmax = 63.0", "fmax = 31.5"),
             ('"din4150", "vdv", "iso2631_wm"]', '"iso2631_wm", "vdv"]'),
             add="[outputs]\nfigures = false\nreport = false\n")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("tidy") / "out"
    result = run.run_scenario(scenario.load_scenario(SMALL), out, progress=False, workers=1)
    return result, out


def read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_receivers_csv_one_row_per_receiver(folder):
    result, out = folder
    header, rows = read(out / "receivers.csv")
    assert header == [
        "receiver", "x [m]", "y [m]", "overall_level [dB re 1e-09 m/s]",
        "overall_wm_weighted_level [dB re 1e-09 m/s]", "overall_kb_weighted_level [dB re 1e-09 m/s]",
        "overall_acceleration_level [dB re 1e-06 m/s^2]", "band_of_maximum [Hz]",
        "maximum_band_level [dB re 1e-09 m/s]",
        "iso2631_1989_margin [dB]", "iso2631_1989_worst_band [Hz]",
        "fta_value [VdB re 1 micro-inch/s]", "fta_limit [VdB re 1 micro-inch/s]", "fta_margin [dB]",
        "iso2631_wm_value [m/s^2]", "vdv_value [m/s^1.75]"]
    summary = json.loads((out / "summary.json").read_text())
    assert [row[0] for row in rows] == list(result.built.receiver_names)
    for row, rec in zip(rows, summary["receivers"]):
        assert float(row[2]) == rec["y_m"]
        assert float(row[3]) == pytest.approx(rec["overall_level_db"], abs=1e-6)
        assert float(row[5]) == pytest.approx(rec["overall_weighted_level_db"]["kb"], abs=1e-6)
        assert float(row[13]) == pytest.approx(rec["criteria"]["fta"]["margin_db"], abs=1e-6)
        assert float(row[12]) == 72.0


def test_bands_long_csv(folder):
    result, out = folder
    r = result.response
    header, rows = read(out / "bands_long.csv")
    assert header == ["receiver", "x [m]", "y [m]", "band_nominal [Hz]", "band_lower [Hz]",
                      "band_upper [Hz]", "basis", "velocity_level [dB re 1e-09 m/s]",
                      "acceleration_level [dB re 1e-06 m/s^2]"]
    n_bands = r.bands.nominal.size
    assert len(rows) == 2 * 2 * n_bands  # receivers x bases x bands
    assert {row[6] for row in rows} == {"over_T", "passage"}
    # The 10 m receiver's passage-time level in the 16 Hz band.
    j = int(np.argmin(np.abs(r.bands.nominal - 16.0)))
    (row,) = [row for row in rows if row[0] == "y=10 m" and row[6] == "passage"
              and float(row[3]) == 16.0]
    assert float(row[7]) == pytest.approx(r.band_levels_passage[1, j], abs=1e-6)
    # Summed over the bands: the overall level of summary.json.
    summary = json.loads((out / "summary.json").read_text())
    levels = np.array([float(row[7]) for row in rows if row[0] == "y=4 m" and row[6] == "passage"])
    assert 10 * np.log10(np.sum(10 ** (levels / 10))) == pytest.approx(
        summary["receivers"][0]["overall_level_db"], abs=1e-6)
