"""The railvib command line and the built-in example report (railvib.cli, railvib.foundation_example).

The report's numbers are checked against references independent of the code
that wrote them: closed forms (rigid-mass wheel mobility 1/(omega M), contact
spring omega/K_H, force per unit roughness -> omega^2 M_w at low frequency),
the Fourier integral of a static Timoshenko beam on a Winkler bed (quadrature)
for the quasi-static receptance, the ISO 3095 limit levels and IEC 61260-1
nominal bands typed from the standards, the appendix-A masses of the thesis for
the wheel load, and the pinned-pinned window 370-420 Hz of the issue (380 Hz
measured).
"""

import contextlib
import csv
import io
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

import railvib
import railvib.presets
import railvib.roughness
import railvib.track
from railvib import cli, foundation_example as report
from railvib.io import OUTPUT_MARKER

EXPECTED_FILES = {
    "receptance.png", "receptance.csv", "mobility.png", "mobility.csv",
    "contact_force.png", "contact_force.csv", "contact_force_bands.csv",
    "roughness.png", "roughness.csv", "summary.json",
}
NOMINAL_1_TO_250 = [1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8, 10, 12.5, 16, 20, 25, 31.5, 40,
                    50, 63, 80, 100, 125, 160, 200, 250]
# ISO 3095:2013 rail roughness limit, 40 cm ... 4 cm, dB re 1 um.
ISO3095_40CM_TO_4CM = [17.1, 15.0, 13.0, 11.0, 9.0, 7.0, 4.9, 2.9, 0.9, -1.1, -3.2]


def run_main(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def read_csv(path):
    """Header names (without units), units, and columns; empty fields -> -inf (no energy)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    names = [h.split(" [")[0] for h in header]
    units = [h.split(" [")[1].rstrip("]") for h in header]
    data = np.array([[float(x) if x != "" else -np.inf for x in row] for row in rows[1:]])
    return names, units, {n: data[:, i] for i, n in enumerate(names)}


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "report"
    code, stdout, stderr = run_main(["example", "--out", str(out)])
    assert code == 0, stderr
    return out, stdout, stderr


# ---------------------------------------------------------------- basic commands


def test_version(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"railvib {railvib.__version__}"


def test_help(capsys):
    assert cli.main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "usage: railvib" in text and "example" in text and "--version" in text
    assert cli.main(["example", "--help"]) == 0
    text = capsys.readouterr().out
    for option in ("--out", "--speed", "--fmin", "--fmax"):
        assert option in text


def test_help_says_what_the_tool_does_and_where_the_scenario_keys_are(capsys):
    assert cli.main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "by the hybrid method" in text and "later version" not in text
    assert cli.SCENARIO_REFERENCE == "docs/scenario-reference.md" and cli.SCENARIO_REFERENCE in text
    assert cli.main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--force" in text and "report.pdf" in text and cli.SCENARIO_REFERENCE in text
    assert "caching between runs the time-domain pass-by" in text and "ground transfer functions" in text
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert f"]({cli.SCENARIO_REFERENCE})" in readme


#: Packages `railvib run` has no use for (signal processing, statistics, the study machinery
#: and its table formats); scipy.signal alone took 1.5-2 s to import, a fifth of a cached run.
NOT_FOR_A_RUN = ("scipy.signal", "scipy.stats", "dask", "distributed", "xarray", "pyarrow",
                 "railvib.sweep.execute", "railvib.sweep.study")


def test_run_command_does_not_import_what_it_does_not_use():
    # In a fresh interpreter: what `railvib run --preset NAME` imports before it simulates
    # (the parser with every subcommand, the run, the scenario built, the time domain) and
    # what its report computes.
    code = ("import sys, railvib.cli, railvib.run, railvib.timedomain, railvib.criteria\n"
            "from railvib import scenario\n"
            "railvib.cli.build_parser()\n"
            "scenario.build(scenario.builtin_scenario('soft_regular'))\n"
            # what the report's figures compute: running r.m.s., sleeper force bands
            "import numpy as np\n"
            "t = np.arange(4000) * 1e-3\n"
            "railvib.criteria.running_rms(t, np.sin(t), 0.125)\n"
            "railvib.timedomain.third_octave_levels(np.sin(40 * t)[None, :], 1e3, 4.0, 100.0)\n"
            f"print(' '.join(m for m in {NOT_FOR_A_RUN!r} if m in sys.modules))\n")
    env = dict(os.environ, PYTHONPATH=str(Path(railvib.__file__).parents[1]))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == []


# ---------------------------------------------------------------- the example report


def test_example_writes_all_files(example):
    out, stdout, stderr = example
    assert {p.name for p in out.iterdir()} == EXPECTED_FILES | {OUTPUT_MARKER}
    assert stderr == ""
    assert "pinned-pinned" in stdout and str(out) in stdout
    for name in EXPECTED_FILES:
        assert (out / name).stat().st_size > 200
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # no temporary folders left beside the report
    assert [p.name for p in out.parent.iterdir()] == ["report"]


def test_csv_files_have_units_and_finite_values(example):
    out, _, _ = example
    for name in ("receptance.csv", "mobility.csv", "contact_force.csv"):
        names, units, cols = read_csv(out / name)
        assert names[0] == "frequency" and units[0] == "Hz"
        assert all(u for u in units)
        for col in cols.values():
            assert np.all(np.isfinite(col)), name
        assert np.all(np.diff(cols["frequency"]) > 0)
    names, units, cols = read_csv(out / "contact_force_bands.csv")
    assert units[names.index("force_iso3095_limit")] == "dB re 1 N"
    assert units[names.index("roughness_iso3095_limit")] == "dB re 1 um"
    # the ORE spectrum covers 0.55-350 Hz at 13.9 m/s: every band 1-250 Hz has a finite level
    assert np.all(np.isfinite(cols["force_ore_b176_low"]))
    assert np.all(np.isfinite(cols["roughness_ore_b176_low"]))


def test_receptance_pinned_pinned_and_static_stiffness(example):
    out, _, _ = example
    _, units, cols = read_csv(out / "receptance.csv")
    assert "m/N" in units
    f = cols["frequency"]
    assert f[0] == pytest.approx(1.0) and f[-1] == pytest.approx(1000.0)
    mid = cols["discrete_midspan_timoshenko_magnitude"]
    window = (f > 250) & (f < 600)
    f_pp = f[window][np.argmax(mid[window])]
    assert 370 < f_pp < 420
    # a real peak: higher than at 300 and 550 Hz, and above the sleeper response there
    assert mid[np.argmin(abs(f - f_pp))] > 1.3 * mid[np.argmin(abs(f - 300))]
    assert mid[np.argmin(abs(f - f_pp))] > 1.3 * mid[np.argmin(abs(f - 550))]
    sleeper = cols["discrete_sleeper_timoshenko_magnitude"]
    assert mid[np.argmin(abs(f - f_pp))] > 2 * sleeper[np.argmin(abs(f - f_pp))]
    # quasi-static continuous receptance (1 Hz: mass terms ~4e-5 of the bed stiffness) vs the
    # Fourier integral of a static Timoshenko beam on a Winkler bed, bending and shear
    # flexibilities in series: alpha = (1/pi) int_0^inf dk / (s + EI k^4 / (1 + EI k^2 / kGA)),
    # complex EI, kGA (rail loss factor 0.2) and s = K_b (1 + 1.2j) / d
    trk = railvib.presets.convurt_track()
    rail = trk.rail
    ei = rail.youngs_modulus * rail.second_moment_of_area * (1 + 0.2j)
    kga = 0.4 * rail.youngs_modulus / (2 * 1.3) * rail.area * (1 + 0.2j)
    s = 7.0e7 * (1 + 1.2j) / 1.016

    def spectral(k):
        return 1 / (s + ei * k**4 / (1 + ei * k**2 / kga))

    parts = [integrate.quad(lambda k, p=p: p(spectral(k)), 0, np.inf, epsabs=0, epsrel=1e-11,
                            limit=500)[0] for p in (np.real, np.imag)]
    alpha_static = abs(complex(*parts)) / np.pi
    assert cols["continuous_timoshenko_magnitude"][0] == pytest.approx(alpha_static, rel=2e-4)
    # below the track resonance: sleeper < continuous < midspan
    low = f < 60
    assert np.all(sleeper[low] < cols["continuous_timoshenko_magnitude"][low])
    assert np.all(cols["continuous_timoshenko_magnitude"][low] < mid[low])


def test_receptance_csv_matches_the_library(example):
    out, _, _ = example
    _, _, cols = read_csv(out / "receptance.csv")
    f = cols["frequency"]
    trk = railvib.presets.convurt_track()
    alpha = railvib.track.discrete_receptance(trk, f, "midspan", "timoshenko")
    np.testing.assert_allclose(cols["discrete_midspan_timoshenko_magnitude"], abs(alpha),
                               rtol=1e-8)
    np.testing.assert_allclose(cols["discrete_midspan_timoshenko_phase"],
                               np.degrees(np.angle(alpha)), atol=1e-6)


def test_mobilities_against_closed_forms(example):
    out, _, _ = example
    _, _, cols = read_csv(out / "mobility.csv")
    summary = json.loads((out / "summary.json").read_text())
    f = cols["frequency"]
    omega = 2 * np.pi * f
    # wheel: rigid mass of half the 1210 kg motor-car wheelset, Y = -j / (omega M)
    np.testing.assert_allclose(cols["wheel_magnitude"], 1 / (omega * 605.0), rtol=1e-8)
    np.testing.assert_allclose(cols["wheel_phase"], -90.0, atol=1e-6)
    # contact spring: Y = j omega / K_H
    k_h = summary["results"]["hertz"]["stiffness_k_h_n_per_m"]
    np.testing.assert_allclose(cols["contact_magnitude"], omega / k_h, rtol=1e-8)
    np.testing.assert_allclose(cols["contact_phase"], 90.0, atol=1e-6)
    # rail mobility = j omega x receptance: magnitude ratio omega, phase +90 deg
    _, _, rec = read_csv(out / "receptance.csv")
    np.testing.assert_allclose(cols["rail_midspan_magnitude"],
                               omega * rec["discrete_midspan_timoshenko_magnitude"], rtol=1e-8)
    phase = np.radians(cols["rail_midspan_phase"] - rec["discrete_midspan_timoshenko_phase"])
    np.testing.assert_allclose(np.angle(np.exp(1j * phase)), np.pi / 2, atol=1e-6)


def test_contact_force_low_frequency_limit_and_band_energy(example):
    out, _, _ = example
    _, _, cols = read_csv(out / "contact_force.csv")
    f = cols["frequency"]
    # far below the wheel/track resonance the wheel mass dominates: F/r = -omega^2 M_w
    low = f < 2.0
    np.testing.assert_allclose(cols["force_per_roughness_magnitude"][low],
                               (2 * np.pi * f[low]) ** 2 * 605.0, rtol=2e-3)
    np.testing.assert_allclose(abs(cols["force_per_roughness_phase"][low]), 180.0, atol=0.5)
    # PSD = |F/r|^2 x roughness PSD (ISO 3095 limit converted at 13.9 m/s)
    iso = railvib.roughness.iso3095_limit().truncate(min_wavelength=0.04)
    s_r = iso.psd_frequency(f, 13.9)
    np.testing.assert_allclose(cols["force_psd_iso3095_limit"],
                               cols["force_per_roughness_magnitude"] ** 2 * s_r,
                               rtol=1e-7, atol=1e-300)
    # third-octave levels carry the narrow-band energy: sum of bands = integral of the PSD
    names, _, bands = read_csv(out / "contact_force_bands.csv")
    assert bands["nominal_centre"].tolist() == pytest.approx(NOMINAL_1_TO_250)
    for key in ("iso3095_limit", "ore_b176_low"):
        level = bands[f"force_{key}"]
        band_power = np.sum(10 ** (level[np.isfinite(level)] / 10))
        psd = cols[f"force_psd_{key}"]
        integral = np.sum(0.5 * (psd[1:] + psd[:-1]) * np.diff(f))
        assert band_power == pytest.approx(integral, rel=1e-3)
    # the ISO spectrum starts at 40 cm, i.e. 13.9 / 0.4 * 10^(-1/20) = 31 Hz: nothing below 25 Hz
    assert np.all(np.isneginf(bands["force_iso3095_limit"][bands["nominal_centre"] <= 25]))
    assert np.all(np.isfinite(bands["force_iso3095_limit"][bands["nominal_centre"] >= 40]))


def test_roughness_csv_has_the_iso3095_levels(example):
    out, _, _ = example
    _, units, cols = read_csv(out / "roughness.csv")
    assert "dB re 1 um" in units
    iso = cols["roughness_iso3095_limit"]
    wl = cols["nominal_wavelength"]
    np.testing.assert_allclose(iso[np.isfinite(iso)], ISO3095_40CM_TO_4CM, atol=1e-9)
    np.testing.assert_allclose(wl[np.isfinite(iso)], [0.4, 0.315, 0.25, 0.2, 0.16, 0.125, 0.1,
                                                      0.08, 0.063, 0.05, 0.04], rtol=1e-9)
    np.testing.assert_allclose(cols["frequency_at_speed"], 13.9 / cols["exact_centre_wavelength"])


def test_summary_json(example):
    out, _, _ = example
    summary = json.loads((out / "summary.json").read_text())
    assert summary["generator"] == report.REPORT_GENERATOR
    assert summary["railvib_version"] == railvib.__version__
    assert summary["inputs"]["speed_m_per_s"] == 13.9
    res = summary["results"]
    assert 370 < res["pinned_pinned_frequency_discrete_midspan_hz"] < 420
    # track resonance: sleeper + rail per bay on 70 kN/mm, sqrt(K / (m_s + m' d)) / 2 pi
    m_rail = 7800 * 5490e-6 * 1.016
    assert res["track_resonance_rail_and_sleeper_hz"] == pytest.approx(
        math.sqrt(7e7 / (70 + m_rail)) / (2 * math.pi), rel=1e-9)
    assert res["track_resonance_sleeper_on_support_hz"] == pytest.approx(
        math.sqrt(7e7 / 70) / (2 * math.pi), rel=1e-9)
    # wheel load: (15330 + 2 x 6690) kg x g / 8 wheels (thesis appendix A)
    assert res["wheel_load_n"] == pytest.approx(28710 * 9.80665 / 8, rel=1e-12)
    hz = res["hertz"]
    assert hz["load_n"] == res["wheel_load_n"]
    # Hertz consistency: F0 = C_H delta0^1.5 and K_H = 1.5 F0 / delta0
    assert hz["c_h_n_per_m1.5"] * hz["approach_m"] ** 1.5 == pytest.approx(hz["load_n"], rel=1e-9)
    assert hz["stiffness_k_h_n_per_m"] == pytest.approx(1.5 * hz["load_n"] / hz["approach_m"],
                                                        rel=1e-9)
    # K_H grows as F0^(1/3): 50 kN vs 35.2 kN
    k50 = res["hertz_at_50kn"]["stiffness_k_h_n_per_m"]
    assert k50 / hz["stiffness_k_h_n_per_m"] == pytest.approx((50e3 / hz["load_n"]) ** (1 / 3),
                                                              rel=1e-9)
    assert 5e8 < k50 < 2e9
    # wheel on track resonance: 605 kg on the ~1e8 N/m rail, tens of Hz
    assert 40 < res["wheel_track_resonance_hz"] < 90
    assert set(summary["files"]) == EXPECTED_FILES


def test_rerun_replaces_a_previous_report(tmp_path):
    out = tmp_path / "report"
    assert run_main(["example", "--out", str(out), "--fmax", "300", "--speed", "20"])[0] == 0
    first = json.loads((out / "summary.json").read_text())
    assert first["inputs"]["speed_m_per_s"] == 20.0
    (out / "stale.txt").write_text("from an older run")
    code, _, err = run_main(["example", "--out", str(out), "--fmax", "300"])
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == EXPECTED_FILES | {OUTPUT_MARKER}
    assert json.loads((out / "summary.json").read_text())["inputs"]["speed_m_per_s"] == 13.9
    assert [p.name for p in tmp_path.iterdir()] == ["report"]


def test_interrupted_run_leaves_no_folder(tmp_path, monkeypatch):
    from railvib import plots

    def broken(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "mobility", broken)
    out = tmp_path / "report"
    with pytest.raises(KeyboardInterrupt):
        report.foundation_example(out, fmax=300)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize("args, words", [
    (["example", "--out", "{tmp}/r", "--speed", "-5"], ["speed", "-5"]),
    (["example", "--out", "{tmp}/r", "--speed", "0"], ["speed"]),
    (["example", "--out", "{tmp}/r", "--speed", "fast"], ["--speed", "fast"]),
    (["example", "--out", "{tmp}/r", "--speed", "nan"], ["speed"]),
    (["example", "--out", "{tmp}/r", "--fmin", "10", "--fmax", "5"], ["fmax"]),
    (["example", "--out", "{tmp}/r", "--fmin", "400"], ["fmin", "250"]),
    (["example", "--out", "{tmp}/r", "--wheel-load", "-1"], ["wheel_load"]),
    (["example"], ["--out"]),
    (["example", "--out", "{tmp}/afile/r"], ["afile", "not a folder"]),
    (["example", "--out", "{tmp}/afile"], ["afile", "not a folder"]),
    (["example", "--out", "{tmp}/userdir"], ["userdir", "not a railvib report"]),
    (["frobnicate"], ["frobnicate"]),
    ([], ["COMMAND"]),
])
def test_bad_arguments_exit_2_with_one_line(tmp_path, args, words):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "userdir").mkdir()
    (tmp_path / "userdir" / "thesis.tex").write_text("precious")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    code, out, err = run_main(argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("railvib") and "error" in lines[0]
    for word in words:
        assert word in lines[0]
    assert "Traceback" not in err
    # nothing written, nothing deleted
    assert not (tmp_path / "r").exists()
    assert (tmp_path / "userdir" / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "userdir"]


# ---------------------------------------------------------------- installed console script


def _console_script():
    path = shutil.which("railvib")
    if path is None:
        candidate = Path(sys.executable).with_name("railvib")
        path = str(candidate) if candidate.exists() else None
    if path is None:
        pytest.skip("the railvib console script is not installed (pip install .)")
    return path


def test_console_script_version_and_example(tmp_path):
    exe = _console_script()
    done = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"railvib {railvib.__version__}"
    out = tmp_path / "report"
    done = subprocess.run([exe, "example", "--out", str(out), "--speed", "13.9"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert {p.name for p in out.iterdir()} == EXPECTED_FILES | {OUTPUT_MARKER}
    _, _, cols = read_csv(out / "receptance.csv")
    f = cols["frequency"]
    window = (f > 250) & (f < 600)
    assert 370 < f[window][np.argmax(cols["discrete_midspan_timoshenko_magnitude"][window])] < 420
    done = subprocess.run([exe, "example", "--out", str(tmp_path / "x"), "--speed", "-1"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "speed" in done.stderr


def test_presets_lists_every_category(capsys):
    from railvib import cli, scenario

    assert cli.main(["presets"]) == 0
    out = capsys.readouterr().out
    for category, names in scenario.list_presets().items():
        assert out.count(f"{category}:") == 1
        for name in names:
            assert name in out
    assert "soft_regular" in out and "two_layer" in out


@pytest.mark.parametrize("error, words", [
    (NotImplementedError("ground model 'x' is not available yet"), "not available: ground model 'x'"),
    (RuntimeError("system: could not start 2 worker threads"), "error: system: could not start"),
])
def test_unfinished_models_and_runtime_errors_give_one_line(tmp_path, monkeypatch, capsys, error, words):
    from railvib import run

    def refuse(*args, **kwargs):
        raise error

    monkeypatch.setattr(run, "run_scenario", refuse)
    code = cli.main(["run", "--preset", "soft_regular", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == cli.EXIT_FAILURE
    assert err.startswith("railvib run: ") and words in err and "Traceback" not in err and err.count("\n") == 1
