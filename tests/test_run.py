"""End-to-end scenario runs: railvib run (CLI) and railvib.run.run_scenario."""

import json

import numpy as np
import pytest

from railvib import cli, run, scenario

from small_scenario import SMALL  # noqa: E402 (tests/ is on the path)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "small"
    result = run.run_scenario(scenario.load_scenario(SMALL), out, progress=False, workers=1)
    return result, out


def test_run_writes_every_output(small_run):
    result, out = small_run
    for name in ("receiver_levels.csv", "receiver_psd.csv", "criteria.csv", "results.npz",
                 "summary.json", "scenario.toml", "report.html",
                 "receiver_levels.png", "ground_mobility.png", "sleeper_forces.png",
                 "sleeper_force_bands.png"):
        assert (out / name).is_file(), name
    # The whole pass-by only with [outputs] time_histories = true (tests/test_lean_outputs.py).
    assert not (out / "passby.npz").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["generator"] == "railvib report"
    assert [rec["name"] for rec in summary["receivers"]] == list(result.built.receiver_names)
    near, far = summary["receivers"]
    # Levels fall with distance; the criteria margins are reported per receiver.
    assert near["overall_level_db"] > far["overall_level_db"]
    assert "margin_db" in near["criteria"]["iso2631_1989"]
    assert near["criteria"]["fta"]["limit"] == 72.0
    # The self-describing data file carries the inputs and reproduces the scenario.
    with np.load(out / "results.npz") as data:
        assert scenario.load_scenario(str(data["scenario_toml"])) == result.scenario
        np.testing.assert_allclose(data["band_levels"], result.response.band_levels)
    html = (out / "report.html").read_text()
    assert "receiver_levels.png" in html and "[train]" in html and "Wm-weighted" in html


def test_run_levels_are_consistent(small_run):
    result, _ = small_run
    r = result.response
    # Parseval through the chain: PSD integral = mean square of the band-limited history.
    df = r.frequency[1] - r.frequency[0]
    ms_psd = np.sum(r.psd, axis=1) * df
    ms_time = np.sum(r.velocity**2, axis=1) * (r.time[1] - r.time[0]) / r.duration
    np.testing.assert_allclose(ms_psd, ms_time, rtol=1e-3)
    # The passage-time levels differ from the T levels by 10 log10(T / t_v).
    t_v = result.built.train.length / result.built.speed
    np.testing.assert_allclose(r.band_levels_passage - r.band_levels, 10 * np.log10(r.duration / t_v))


def test_criteria_margins_against_the_standards_formulas(small_run):
    # Recomputed here from the published formulas, not from railvib.criteria:
    # ISO 2631-2:1989 z-axis base curve (r.m.s. acceleration 1e-2 f^-0.5 m/s^2
    # at 1-4 Hz, 5e-3 at 4-8 Hz, 6.25e-4 f at 8-80 Hz) as velocity a / (2 pi f);
    # FTA level 20 log10(v / 2.54e-8 m/s) against 72 VdB (category 2, frequent).
    result, out = small_run
    r = result.response
    levels = r.band_levels_passage
    f = r.bands.centre
    a = np.where(f < 4, 1e-2 / np.sqrt(f), np.where(f < 8, 5e-3, 6.25e-4 * f))
    curve = 20 * np.log10(a / (2 * np.pi * f) / 1e-9)
    inside = (r.bands.nominal >= 1) & (r.bands.nominal <= 80)
    iso = np.max(levels[:, inside] - curve[inside], axis=1)
    v_rms = 1e-9 * np.sqrt(np.sum(10 ** (levels / 10), axis=1))
    fta = 20 * np.log10(v_rms / 2.54e-8) - 72.0
    summary = json.loads((out / "summary.json").read_text())
    for i, rec in enumerate(summary["receivers"]):
        assert rec["criteria"]["iso2631_1989"]["margin_db"] == pytest.approx(iso[i], abs=0.01)
        assert rec["criteria"]["fta"]["margin_db"] == pytest.approx(fta[i], abs=0.01)
    assert iso[0] > iso[1] and fta[0] > fta[1]
    # Wm on the same basis as the judged levels (normalised to t_v); the
    # overall weighted levels below the unweighted ones.
    from railvib import criteria

    t_v = result.built.train.length / result.built.speed
    aw = criteria.weighted_rms_from_psd(r.frequency, r.psd, "wm") * np.sqrt(r.duration / t_v)
    for i, rec in enumerate(summary["receivers"]):
        assert rec["criteria"]["iso2631_wm"]["value"] == pytest.approx(aw[i], rel=1e-9)
        weighted = rec["overall_weighted_level_db"]
        assert weighted["wm"] < rec["overall_level_db"] and weighted["kb"] < rec["overall_level_db"]
        assert rec["overall_level_db"] == pytest.approx(
            r.weighted_overall_levels("none", passage=True)[i], abs=1e-9)
    header = (out / "receiver_levels.csv").read_text().splitlines()
    assert any("acceleration_passage" in line for line in header[:3])


def test_cli_run_and_errors(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.replace("speed = 13.9", "speed = -1.0"))
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "train.speed = -1" in err and ">= 0" in err
    assert not (tmp_path / "o").exists()
    assert cli.main(["run", "--preset", "no_such_case", "--out", str(tmp_path / "o")]) == 2
    assert "no_such_case" in capsys.readouterr().err


def test_run_with_force_copies(tmp_path):
    # 140 m of track leaves a block of valid sleepers in the middle; one copy on
    # each side triples the loaded track and lengthens the record by two block
    # travel times.  The report refers to the loaded sleepers.
    text = (SMALL.replace("track_length = 80.0", "track_length = 140.0").replace("x = 40.0", "x = 70.0")
            + "force_copies_before = 1\nforce_copies_after = 1\n")
    result = run.run_scenario(scenario.load_scenario(text), tmp_path / "out", progress=False, workers=1)
    with np.load(tmp_path / "out" / "results.npz") as data:
        loaded = data["loaded_sleeper_positions"]
        np.testing.assert_array_equal(loaded, result.response.sleeper_positions)
        assert np.all(np.abs(loaded[data["nearest_sleeper"]] - 70.0) < 1.0)
    p, r = result.passby, result.response
    n_block = int(np.count_nonzero(p.valid_sleepers))
    assert n_block > 10
    first, last, loaded = r.inputs["loaded_sleepers"]
    assert loaded == 3 * n_block
    spacing = float(np.mean(np.diff(p.sleeper_positions)))
    block = n_block * spacing
    assert first == pytest.approx(p.sleeper_positions[p.valid_sleepers][0] - block)
    assert last == pytest.approx(p.sleeper_positions[p.valid_sleepers][-1] + block)
    record = p.time.size * (p.time[1] - p.time[0])
    assert r.duration == pytest.approx(record + 2 * block / result.built.speed, abs=3e-4)
    assert np.all(np.isfinite(r.band_levels)) and r.overall_levels[0] > r.overall_levels[1]


@pytest.mark.slow
def test_bem25d_scenario_agrees_with_the_layered_one():
    # The same scenario on the soft half-space, ground by the axisymmetric
    # layered model and by the 2.5D BE model (elements at the mesh rule for
    # fmax): band levels within 1.5 dB (the mesh rule's error grows towards
    # fmax), overall levels within 0.5 dB.
    text = SMALL.replace("fmax = 63.0", "fmax = 31.5").replace(
        'criteria = ["iso2631_1989", "fta", "din4150", "vdv", "iso2631_wm"]', 'criteria = ["iso2631_1989"]')
    layered = run.run_scenario(scenario.load_scenario(text), None, progress=False, workers=2)
    bem = run.run_scenario(scenario.load_scenario(text.replace('preset = "soft"', 'preset = "soft"\nmodel = "bem25d"')),
                           None, progress=False, workers=2)
    assert type(bem.built.ground).__name__ == "Model"
    diff = bem.response.band_levels - layered.response.band_levels
    assert np.max(np.abs(diff)) < 1.5, diff
    np.testing.assert_allclose(bem.response.overall_levels, layered.response.overall_levels, atol=0.5)
