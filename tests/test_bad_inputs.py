"""A corpus of bad scenarios: each is refused at load time, before any work, by an
exception of the right type whose message names the scenario key (or the file)
and the bad value.  A representative subset goes through the command line too
(exit status 2, one clear message on stderr).

Every case is an edit of SMALL, the small valid scenario of tests/test_run.py
(3-car train at 13.9 m/s on 80 m of the CONVURT track over the soft half-space,
4-63 Hz).  The memory cases assume a machine with less than a few hundred GB
free; the memory check itself is tested against a patched available memory.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest

from railvib import cli, scenario as sc

from small_scenario import SMALL, edit  # noqa: E402 (tests/ is on the path)


def layers(table: str) -> str:
    return edit(('[ground]\npreset = "soft"', "[ground]\nlayers = [" + table + "]"))


LAYER = "cp = 240.0, cs = 120.0, rho = 1800.0, loss_factor = 0.1"
POINTS = ('[receivers]\ndistances = [4.0, 10.0]\nx = 40.0',
          '[[receivers]]\nname = "near"\nx = 40.0\ny = 4.0\n[[receivers]]\nname = "far"\nx = -50.0\ny = 10.0')

# (id, TOML text, the key path, the value as printed, other words the message must hold)
CASES = [
    # Huge inputs: refused from the memory estimate (the key that drives it, the estimate, the memory).
    ("standing_train_1e5_s", edit(("speed = 13.9", "speed = 0.0"), add="duration = 1e5\n"),
     "analysis.duration", "100000", ["GB of memory", "available"]),
    ("no_track_length_1e4_s", edit(("track_length = 80.0\n", ""), add="duration = 1e4\n"),
     "analysis.duration", "10000", ["GB of memory", "139", "km long"]),
    ("sleeper_spacing_1mm", edit(('[track]\npreset = "convurt"', '[track]\npreset = "convurt"\nsleeper_spacing = 0.001')),
     "track.sleeper_spacing", "0.001", ["GB of memory"]),
    ("record_duration_1e5_s", edit(add="record_duration = 1e5\n"),
     "analysis.record_duration", "100000", ["GB of memory"]),
    ("dt_1e-8", edit(("fmax = 63.0", "fmax = 63.0\nduration = 1.0"), ("dt = 2e-4", "dt = 1e-8")),
     "analysis.dt", "1e-08", ["GB of memory"]),
    # Bands without an FFT bin, and the speed regime.
    ("fmin_0.1_Hz", edit(("fmin = 4.0", "fmin = 0.1")),
     "analysis.fmin", "0.1", ["0.1 Hz", "no frequency bin", "Hz apart", "record_duration >="]),
    ("short_record_at_200_m_per_s", edit(('preset = "soft"', 'preset = "stiff"'), ("speed = 13.9", "speed = 200.0"),
                                         ("track_length = 80.0", "track_length = 81.0")),
     "analysis.fmin", "4", ["no frequency bin", "raise analysis.fmin to"]),
    ("speed_above_rayleigh", edit(("speed = 13.9", "speed = 200.0")),
     "train.speed", "200", ["Rayleigh", "111.9 m/s"]),
    ("speed_above_rayleigh_of_a_layer", layers("{thickness = 3.0, " + LAYER + "}, "
                                               "{cp = 700.0, cs = 350.0, rho = 2000.0, loss_factor = 0.1}").replace(
        "speed = 13.9", "speed = 120.0"), "train.speed", "120", ["Rayleigh", "layer 0"]),
    # Late or unclear errors made early and clear.
    ("layer_loss_factor_0", layers("{" + LAYER.replace("0.1", "0.0") + "}"),
     "ground.layers[0].loss_factor", "0", ["(0, 2]"]),
    ("layer_loss_factor_3", layers("{" + LAYER.replace("0.1", "3.0") + "}"),
     "ground.layers[0].loss_factor", "3", ["(0, 2]"]),
    ("receiver_beyond_track", edit(("x = 40.0", "x = 1000.0")),
     "receivers.x", "1000", ["beyond the sleepers", "80"]),
    ("receiver_point_before_track", edit(POINTS),
     "receivers[1].x", "-50", ["'far'", "beyond the sleepers"]),
    ("force_copies_without_valid_sleepers", edit(add="force_copies_after = 2\n"),
     "analysis.force_copies_after", "2", ["no valid sleepers", "analysis.track_length"]),
    ("huge_track_length", edit(("track_length = 80.0", "track_length = 1e9")),
     "analysis.track_length", "1e+09", ["GB of memory"]),
    ("crawling_train", edit(("speed = 13.9", "speed = 1e-6")), "train.speed", "1e-06", ["GB of memory"]),
    ("duration_runs_off_the_track", edit(add="duration = 10.0\n"),
     "analysis.duration", "10", ["run off", "analysis.track_length"]),
    ("track_shorter_than_train", edit(("track_length = 80.0", "track_length = 30.0"), ("x = 40.0", "x = 15.0")),
     "analysis.track_length", "30", ["axle span"]),
    ("joint_beyond_track", edit(('preset = "convurt"', 'preset = "convurt"\n[track.joint]\nposition = 500.0')),
     "track.joint.position", "500", ["on the rail"]),
    ("dt_coarser_than_the_contact_resonance", edit(("dt = 2e-4", "dt = 1e-3")),
     "analysis.dt", "0.001", ["198.4 Hz", "wheel/contact resonance"]),
    ("top_band_above_nyquist", edit(("dt = 2e-4", "dt = 0.0075")),
     "analysis.dt", "0.0075", ["Nyquist", "70.7"]),
    ("no_band_in_range", edit(("fmin = 4.0", "fmin = 4.1"), ("fmax = 63.0", "fmax = 4.5")),
     "analysis.fmin", "4.1", ["no third-octave band"]),
    # Wrong types, signs and choices.
    ("speed_string", edit(("speed = 13.9", 'speed = "fast"')), "train.speed", "'fast'", ["a string"]),
    ("speed_negative", edit(("speed = 13.9", "speed = -3.0")), "train.speed", "-3", [">= 0"]),
    ("speed_nan", edit(("speed = 13.9", "speed = nan")), "train.speed", "nan", ["NaN"]),
    ("duration_inf", edit(add="duration = inf\n"), "analysis.duration", "inf", ["finite"]),
    ("track_length_negative", edit(("track_length = 80.0", "track_length = -80.0")),
     "analysis.track_length", "-80", ["> 0"]),
    ("dt_boolean", edit(("dt = 2e-4", "dt = true")), "analysis.dt", "true", ["boolean"]),
    ("fmax_below_fmin", edit(("fmax = 63.0", "fmax = 2.0")), "analysis.fmax", "2", ["analysis.fmin"]),
    ("dt_too_coarse", edit(("dt = 2e-4", "dt = 0.01")), "analysis.dt", "0.01", ["1 / (2 fmax)"]),
    ("reference_velocity", edit(add="reference_velocity = 1e-6\n"), "analysis.reference_velocity", "1e-06", ["5e-08"]),
    ("criteria_unknown", edit(('criteria = ["iso2631_1989",', 'criteria = ["iso2631",')),
     "analysis.criteria[0]", "'iso2631'", ["'iso2631_1989'"]),
    ("criteria_twice", edit(('"iso2631_wm"]', '"iso2631_wm", "fta"]')), "analysis.criteria", "['iso2631_1989', 'fta',",
     ["'fta' twice"]),
    ("criteria_not_a_list", edit(('criteria = ["iso2631_1989", "fta", "din4150", "vdv", "iso2631_wm"]',
                                  'criteria = "fta"')), "analysis.criteria", "'fta'", ["a list"]),
    ("multiplying_factor_below_1", edit(add="iso2631_multiplying_factor = 0.5\n"),
     "analysis.iso2631_multiplying_factor", "0.5", [">= 1"]),
    ("fta_category_unknown", edit(add='fta_category = "category_9"\n'), "analysis.fta_category", "'category_9'", []),
    ("force_copies_negative", edit(add="force_copies_before = -1\n"), "analysis.force_copies_before", "-1", ["[0, 100]"]),
    ("force_copies_too_many", edit(add="force_copies_after = 1000\n"), "analysis.force_copies_after", "1000", ["[0, 100]"]),
    ("disc_radius_zero", edit(add="disc_radius = 0.0\n"), "analysis.disc_radius", "0", ["> 0"]),
    ("distances_empty", edit(("distances = [4.0, 10.0]", "distances = []")), "receivers.distances", "[]", ["not empty"]),
    ("distance_string", edit(("distances = [4.0, 10.0]", 'distances = [4.0, "ten"]')),
     "receivers.distances[1]", "'ten'", ["a string"]),
    ("receiver_on_centre_line", edit(("distances = [4.0, 10.0]", "distances = [0.0, 10.0]")),
     "receivers[0].y", "0", ["analysis.disc_radius"]),
    ("receivers_not_a_table", edit(('[receivers]\ndistances = [4.0, 10.0]\nx = 40.0\n', ""))
     .replace('name = "small"', 'name = "small"\nreceivers = 4'), "receivers", "4", ["an integer"]),
    ("layers_empty", edit(('[ground]\npreset = "soft"', "[ground]\nlayers = []")), "ground.layers", "[]", ["non-empty"]),
    ("layer_cs_negative", layers("{" + LAYER.replace("cs = 120.0", "cs = -120.0") + "}"),
     "ground.layers[0].cs", "-120", ["> 0"]),
    ("layer_cs_above_cp", layers("{" + LAYER.replace("cs = 120.0", "cs = 300.0") + "}"),
     "ground.layers[0].cs", "300", []),
    ("last_layer_thickness", layers("{thickness = 5.0, " + LAYER + "}"),
     "ground.layers[0].thickness", "5", ["half-space"]),
    ("ground_preset_typo", edit(('preset = "soft"', 'preset = "sfot"')), "ground.preset", "'sfot'", ["did you mean 'soft'"]),
    ("element_length_on_layered", edit(('preset = "soft"', 'preset = "soft"\nelement_length = 0.5')),
     "ground.element_length", "0.5", ["bem25d"]),
    ("bem_width_too_small", edit(('preset = "soft"', 'preset = "soft"\nmodel = "bem25d"\nwidth = 8.0')),
     "ground.width", "8", ["receiver"]),
    ("rails_3", edit(('[track]\npreset = "convurt"', '[track]\npreset = "convurt"\nrails = 3')), "track.rails", "3", []),
    ("pad_stiffness_negative", edit(('preset = "convurt"', 'preset = "convurt"\n[track.pad]\nstiffness = -1e8')),
     "track.pad.stiffness", "-1e+08", ["> 0"]),
    ("joint_dip_length_zero", edit(('preset = "convurt"', 'preset = "convurt"\n[track.joint]\ndip_length = 0.0')),
     "track.joint.dip_length", "0", ["> 0"]),
    ("roughness_preset_typo", edit(('preset = "ore_low"', 'preset = "ore_lwo"')),
     "roughness.preset", "'ore_lwo'", ["did you mean 'ore_low'"]),
    ("roughness_seed_negative", edit(("seed = 3", "seed = -3")), "roughness.seed", "-3", [">= 0"]),
    ("roughness_table_mismatch", edit(('preset = "ore_low"\nseed = 3', "wavelength = [0.1, 0.05]\nlevel = [1.0]")),
     "roughness.level", "[1]", ["as many values"]),
    ("train_preset_typo", edit(('preset = "test_3car"', 'preset = "test_3cars"')),
     "train.preset", "'test_3cars'", ["did you mean 'test_3car'"]),
    ("train_cars_empty", edit(('preset = "test_3car"\n', "cars = []\n")), "train.cars", "[]", ["non-empty"]),
    ("outputs_data_format", edit(add='[outputs]\ndata = "hdf5"\n'), "outputs.data", "'hdf5'", ["'npz'"]),
    ("outputs_csv_string", edit(add='[outputs]\ncsv = "yes"\n'), "outputs.csv", "'yes'", ["true or false"]),
    ("unknown_top_key", "colour = 'red'\n" + SMALL, "colour", None, ["unknown key"]),
]


_REAL_AVAILABLE_MEMORY = sc.available_memory


@pytest.fixture(autouse=True)
def _modest_machine(monkeypatch):
    """The memory check against a machine with 16 GB free (the cases do not depend on the host)."""
    monkeypatch.setattr(sc, "available_memory", lambda: (16e9, "test machine"))


def test_the_base_scenario_is_valid():
    s = sc.load_scenario(SMALL)
    assert s.name == "small" and len(s.receivers) == 2


def test_the_corpus_is_big_enough():
    assert len(CASES) >= 40
    assert len({c[0] for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_is_refused_naming_key_and_value(case):
    _, text, key, value, words = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(sc.ScenarioError) as info:
            sc.load_scenario(text)
    assert isinstance(info.value, ValueError)
    errors = info.value.errors
    assert len(errors) == 1, errors  # one problem, one message: no follow-up errors
    head = f"{key} = {value}" if value is not None else f"{key}:"
    assert errors[0].startswith(head), errors[0]
    for word in words:
        assert word in errors[0], (word, errors[0])


# ---------------------------------------------------------------------------
# Misspelt sections and keys: one message with "did you mean", no follow-ups
# ---------------------------------------------------------------------------

NO_X = edit(("x = 40.0\n", ""))


@pytest.mark.parametrize("text, head, hint", [
    (NO_X.replace("[analysis]", "[analysys]"), "analysys: unknown key", "did you mean 'analysis'?"),
    (NO_X.replace("track_length = 80.0", "track_lenght = 80.0"), "analysis.track_lenght: unknown key",
     "did you mean 'track_length'?"),
    (SMALL.replace("[ground]", "[grund]"), "grund: unknown key", "did you mean 'ground'?"),
    (SMALL.replace("[receivers]", "[receiver]"), "receiver: unknown key", "did you mean 'receivers'?"),
    (SMALL.replace("[train]", "[trian]"), "trian: unknown key", "did you mean 'train'?"),
    (NO_X.replace("[analysis]", "[analysys]").replace("distances = [4.0, 10.0]", "distances = [0.0]")
     + "disc_radius = 0.3\n", "analysys: unknown key", "did you mean 'analysis'?"),
])
def test_misspelt_section_is_one_message(text, head, hint):
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(text)
    assert len(info.value.errors) == 1, info.value.errors
    assert info.value.errors[0].startswith(head) and hint in info.value.errors[0]


# ---------------------------------------------------------------------------
# Files: errors name the path
# ---------------------------------------------------------------------------


def test_missing_file_names_the_path(tmp_path):
    path = tmp_path / "nothing.toml"
    with pytest.raises(FileNotFoundError) as info:
        sc.load_scenario(path)
    assert str(path) in str(info.value) and "not found" in str(info.value)


def test_directory_names_the_path(tmp_path):
    with pytest.raises(IsADirectoryError) as info:
        sc.load_scenario(tmp_path)
    assert str(tmp_path) in str(info.value) and "folder" in str(info.value)


def test_file_not_utf8_names_the_path_and_place(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(SMALL.replace('name = "small"', 'name = "caf\xe9"').encode("latin-1"))
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(path)
    msg = str(info.value)
    assert str(path) in msg and "not UTF-8" in msg and "0xe9" in msg and "line 2" in msg


def test_invalid_toml_in_a_file_names_the_path(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(SMALL + "\n[analysis\n", encoding="utf-8")
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(path)
    assert str(path) in str(info.value) and "not valid TOML" in str(info.value)


# ---------------------------------------------------------------------------
# The memory check and its estimate
# ---------------------------------------------------------------------------


def test_memory_message_names_estimate_and_available(monkeypatch):
    monkeypatch.setattr(sc, "available_memory", lambda: (2e9, "test machine"))
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(edit(add="record_duration = 2000.0\n"))
    msg = info.value.errors[0]
    assert msg.startswith("analysis.record_duration = 2000:")
    assert "2 GB available (test machine)" in msg and "coupling:" in msg and "ground:" in msg
    # The same scenario loads where the memory suffices, and without a known memory.
    monkeypatch.setattr(sc, "available_memory", lambda: (1e12, "big machine"))
    sc.load_scenario(edit(add="record_duration = 2000.0\n"))
    monkeypatch.setattr(sc, "available_memory", lambda: (None, "unknown"))
    sc.load_scenario(edit(add="record_duration = 2000.0\n"))


def test_available_memory_reads_the_system():
    found, source = _REAL_AVAILABLE_MEMORY()
    assert found is None or found > 1e7
    assert source


def test_run_size_is_that_of_the_simulation():
    # The sizes behind the estimate reproduce the defaults of timedomain.simulate:
    # the same steps, sleepers, channels and track dofs as a real (moving-load) run.
    from railvib import timedomain

    s = sc.load_scenario(edit(("track_length = 80.0\n", "")))  # the default track length too
    built = sc.build(s)
    size = sc._run_size(s, built.train, built.track)
    passby = timedomain.simulate(**built.simulate_kwargs(), progress=False, max_frequency=63.0,
                                 constant_loads=True)
    assert passby.time.size == size.n_steps + 1
    assert passby.sleeper_positions.size == size.n_sleepers
    assert passby.metadata["track_length"] == pytest.approx(size.track_length)
    assert passby.metadata["n_track_dofs"] == size.n_track_dofs
    channels = sum(getattr(passby, name).shape[0] for name in (
        "contact_force", "penetration", "bump_stop_force", "sleeper_force", "rail_displacement",
        "rail_velocity", "vehicle_acceleration", "vehicle_displacement")) + 1
    assert channels == size.n_channels
    total, stages = sc.memory_estimate(size)
    assert [st.name for st in stages] == ["time domain", "coupling", "ground"]
    # the pass-by arrays as estimated, to 1 %
    held = sum(getattr(passby, name).nbytes for name in vars(passby)
               if hasattr(getattr(passby, name), "nbytes") and getattr(passby, name).ndim == 2)
    assert stages[0].held == pytest.approx(held + passby.time.nbytes + passby.newton_iterations.nbytes, rel=0.01)


# ---------------------------------------------------------------------------
# Warnings: close to the Rayleigh speed; a standing train's basis
# ---------------------------------------------------------------------------


def test_speed_close_to_rayleigh_warns():
    with pytest.warns(UserWarning, match=r"train.speed = 90 m/s is 80% of the ground's Rayleigh"):
        sc.load_scenario(edit(("speed = 13.9", "speed = 90.0"), ("track_length = 80.0", "track_length = 160.0")))


def test_standing_train_warns_about_the_basis():
    with pytest.warns(UserWarning, match="averaged over the record T"):
        sc.load_scenario(edit(("speed = 13.9", "speed = 0.0")))


# ---------------------------------------------------------------------------
# The command line: exit status 2 and the key and value on stderr
# ---------------------------------------------------------------------------

CLI_CASES = [c for c in CASES if c[0] in (
    "standing_train_1e5_s", "sleeper_spacing_1mm", "fmin_0.1_Hz", "speed_above_rayleigh",
    "layer_loss_factor_0", "receiver_beyond_track", "duration_runs_off_the_track",
    "criteria_unknown", "speed_string", "distances_empty")]


@pytest.mark.parametrize("case", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_refuses_bad_scenario(case, tmp_path, capsys):
    _, text, key, value, words = case
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.startswith("railvib run: error: scenario 'small': ")
    assert f"{key} = {value}:" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("what", ["missing", "folder", "latin1"])
def test_cli_file_errors_name_the_path(what, tmp_path, capsys):
    path = {"missing": tmp_path / "nothing.toml", "folder": tmp_path, "latin1": tmp_path / "l.toml"}[what]
    if what == "latin1":
        path.write_bytes(b"name = 'caf\xe9'\n")
    status = cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and str(path) in err, err
    assert len(err.strip().splitlines()) == 1


def test_console_script_refuses_a_huge_run_at_once(tmp_path):
    # In a fresh process (the real available memory): a 139 km track is refused at
    # load time, with the key, instead of a PanicException after the allocation.
    path = tmp_path / "huge.toml"
    path.write_text(edit(("track_length = 80.0\n", ""), add="duration = 1e4\n"), encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "railvib.cli", "run", str(path), "--out",
                           str(tmp_path / "o"), "--quiet"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "analysis.duration = 10000:" in done.stderr and "GB of memory" in done.stderr


# ---------------------------------------------------------------------------
# A standing train: what does not apply is left out, and the basis is said
# ---------------------------------------------------------------------------


def test_standing_train_outputs_have_no_passage_placeholder(tmp_path):
    import json

    import numpy as np

    from railvib import run

    with pytest.warns(UserWarning, match="averaged over the record T"):
        s = sc.load_scenario(edit(("speed = 13.9", "speed = 0.0"), ("dt = 2e-4", "dt = 4e-4"),
                                  ('criteria = ["iso2631_1989", "fta", "din4150", "vdv", "iso2631_wm"]',
                                   'criteria = ["iso2631_1989"]')))
    result = run.run_scenario(s, tmp_path / "out", progress=False, workers=1)
    assert result.response.band_levels_passage is None
    with np.load(tmp_path / "out" / "results.npz") as data:
        assert "band_levels_passage" not in data.files
        for name in data.files:
            if data[name].dtype.kind in "fc":
                assert np.all(np.isfinite(data[name])), name
        meta = json.loads(str(data["metadata"]))
    assert "standing train" in meta["levels_basis"]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert "passage_time_s" not in summary["levels"]
    assert "averaged over T" in summary["levels"]["basis"] and "standing" in summary["levels"]["basis"]
    header = (tmp_path / "out" / "receiver_levels.csv").read_text().splitlines()[:3]
    assert not any("passage" in line for line in header)
