"""railvib check (resolved inputs without running) and railvib presets --show."""

import pytest

from railvib import cli, scenario


def run_cli(capsys, *argv):
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def value_line(out: str, key: str) -> str:
    (line,) = [t.strip() for t in out.splitlines() if t.strip().startswith(key + " = ")]
    return line


@pytest.mark.parametrize("name", scenario.builtin_scenario_names())
def test_check_every_builtin_scenario(capsys, name):
    s = scenario.builtin_scenario(name)
    status, out, err = run_cli(capsys, "check", "--preset", name)
    assert status == 0, err
    assert err == ""
    for section in ("[train]", "[track]", "[roughness]", "[ground]", "[receivers]", "[analysis]",
                    "[outputs]", "derived:", "warnings:"):
        assert any(line.startswith(section) for line in out.splitlines()), section
    # Defaults filled in, with units.
    assert value_line(out, "fmin") == f"fmin = {s.analysis.fmin:g} Hz"
    assert value_line(out, "reference_velocity") == f"reference_velocity = {s.analysis.reference_velocity:g} m/s"
    # The derived quantities a reviewer checks.
    train_length = scenario.build(s).train.length
    assert f"train length = {train_length:.6g} m" in out
    assert "sleepers)" in out and "record length T = " in out and "third-octave bands = " in out
    assert f"ground model = {s.ground.model!r}" in out
    for r in s.receivers:
        assert f"{r.name}: x = {r.x:g} m, y = {r.y:g} m" in out


def test_check_a_file_and_the_train_length(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario.builtin_scenario("soft_regular").to_toml())
    status, out, _ = run_cli(capsys, "check", str(path))
    assert status == 0
    # 3-car test train: 16.09 + 15.98 + 16.09 m; 160 m rounded up to 158 spacings of 1.016 m.
    assert "train length = 48.16 m" in out
    assert "rail length = 160.528 m (158 sleeper spacings of 1.016 m, 159 sleepers)" in out
    assert "passage time t_v = train length / speed = 3.465 s" in out
    assert "third-octave bands = 2 .. 250 Hz (22 bands" in out
    assert "warnings:\n  (none)" in out


def test_check_warns_of_a_record_shorter_than_the_passage(tmp_path, capsys):
    text = scenario.builtin_scenario("soft_regular").to_toml().replace(
        "track_length = 160.0", "track_length = 80.0")
    path = tmp_path / "short.toml"
    path.write_text(text)
    status, out, _ = run_cli(capsys, "check", str(path))
    assert status == 0
    warnings = out.split("warnings:\n", 1)[1]
    assert "less than the train's passage time t_v = 3.46 s" in warnings


def test_check_a_bad_file_gives_the_run_errors(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(scenario.builtin_scenario("soft_regular").to_toml().replace(
        "speed = 13.9", "sped = 13.9"))
    status, out, err = run_cli(capsys, "check", str(path))
    assert status == 2 and out == ""
    status_run, _, err_run = run_cli(capsys, "run", str(path), "--out", str(tmp_path / "o"))
    assert status_run == 2
    assert err.replace("railvib check", "railvib run") == err_run
    assert "train.sped: unknown key (did you mean 'speed'?)" in err
    status, _, err = run_cli(capsys, "check", "--preset", "soft_regulr")
    assert status == 2 and "did you mean 'soft_regular'?" in err and len(err.splitlines()) == 1


def test_presets_show_track_has_the_rigid_pad(capsys):
    status, out, _ = run_cli(capsys, "presets", "--show", "convurt")
    assert status == 0
    # convurt is a track and a train: both shown.
    assert "track 'convurt':" in out and "train 'convurt':" in out
    track = out.split("train 'convurt':")[0]
    assert "youngs_modulus = 2.06e+11 Pa" in track
    assert "pad:\n    stiffness = inf N/m" in track and "rigid pad" in track
    assert "sleeper:\n    mass = 70 kg" in track
    assert "support:\n    stiffness = 7e+07 N/m" in track
    assert "sleeper_spacing = 1.016 m" in track
    train = out.split("train 'convurt':")[1]
    assert "cars = 7" in train and "body_mass = " in train and " kg" in train


@pytest.mark.parametrize("name, expected", [
    ("test_3car", ["train 'test_3car':", "cars = 3", "length = 48.16 m (over couplers)"]),
    ("soft", ["ground 'soft':", "cp = 240 m/s", "cs = 120 m/s", "rho = 1800 kg/m^3"]),
    ("two_layer", ["layer[0]:", "thickness = 3 m", "layer[1] (half-space):"]),
    ("ore_low", ["roughness 'ore_low':", "dB re 1 um", "25.12: 55.29"]),
    ("none", ["smooth rail"]),
    ("soft_regular", ["scenario 'soft_regular'", "track_length = 160.0"]),
])
def test_presets_show_each_kind(capsys, name, expected):
    status, out, err = run_cli(capsys, "presets", "--show", name)
    assert status == 0, err
    for text in expected:
        assert text in out, text


def test_presets_show_unknown_name(capsys):
    status, out, err = run_cli(capsys, "presets", "--show", "convrt")
    assert status == 2 and out == ""
    assert err.startswith("railvib presets: error: preset = 'convrt': unknown (did you mean 'convurt'?)")
    assert len(err.splitlines()) == 1


def test_presets_lists_names(capsys):
    status, out, _ = run_cli(capsys, "presets")
    assert status == 0 and "tracks: convurt" in out
