"""Scenario files: schema validation, built-in thesis cases, TOML round trip, build."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pytest

from railvib import presets, scenario as sc
from railvib.ground import LayeredHalfspace
from railvib.roughness import RailJoint, RoughnessSpectrum
from railvib.track import Track

BASE = """
[train]
preset = "test_3car"
speed = 13.9

[ground]
preset = "soft"

[receivers]
distances = [4, 6, 8, 10]
x = 80.0
"""


def errors_of(text: str) -> list[str]:
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(text)
    assert isinstance(info.value, ValueError)
    return info.value.errors


def one_error(text: str) -> str:
    errs = errors_of(text)
    assert len(errs) == 1, errs
    return errs[0]


# ---------------------------------------------------------------------------
# Malformed scenarios: one clear message each
# ---------------------------------------------------------------------------


def test_minimal_scenario_loads_with_defaults():
    s = sc.load_scenario(BASE)
    assert s.train == sc.TrainSpec(speed=13.9, preset="test_3car")
    assert s.track.preset == "convurt" and s.track.joint is None
    assert s.roughness.preset == "none"
    assert [r.y for r in s.receivers] == [4.0, 6.0, 8.0, 10.0]
    assert all(r.x == 80.0 for r in s.receivers)
    assert s.analysis.reference_velocity == 1e-9
    assert s.name == "scenario"


def test_unknown_key_with_suggestion():
    msg = one_error(BASE.replace("speed = 13.9", "sped = 13.9"))
    assert msg.startswith("train.sped: unknown key")
    assert "did you mean 'speed'?" in msg
    assert "preset, speed, cars" in msg


def test_unknown_section_with_suggestion():
    msg = one_error(BASE + "\n[analysys]\nfmax = 100.0\n")
    assert msg.startswith("analysys: unknown key") and "did you mean 'analysis'?" in msg


def test_unknown_key_far_from_any_gets_no_suggestion():
    msg = one_error(BASE + "\n[outputs]\nzzqq = true\n")
    assert msg.startswith("outputs.zzqq: unknown key;") and "did you mean" not in msg


def test_wrong_type():
    msg = one_error(BASE.replace("speed = 13.9", 'speed = "fast"'))
    assert msg == "train.speed = 'fast': must be a number >= 0 in m/s, not a string"


def test_bool_is_not_a_number():
    msg = one_error(BASE.replace("speed = 13.9", "speed = true"))
    assert msg.startswith("train.speed = true: must be a number") and "boolean" in msg


def test_missing_train():
    text = BASE.split("[ground]")[1]
    msg = one_error("[ground]" + text)
    assert msg.startswith("train: missing section") and "speed" in msg


def test_negative_speed():
    msg = one_error(BASE.replace("13.9", "-3.5"))
    assert msg == "train.speed = -3.5: must be >= 0 m/s"


def test_zero_speed_is_allowed():
    # a standing train needs the track length: the default track is only the train plus margins
    text = BASE.replace("13.9", "0.0") + "\n[analysis]\ntrack_length = 160.0\n"
    with pytest.warns(UserWarning, match="averaged over the record T"):
        assert sc.load_scenario(text).train.speed == 0.0


def test_receiver_on_centre_line_needs_disc_radius():
    text = BASE.replace("[4, 6, 8, 10]", "[0, 6]")
    msg = one_error(text)
    assert msg.startswith("receivers[0].y = 0: ")
    assert "centre line" in msg and "analysis.disc_radius" in msg
    # with a loaded-disc radius the same receiver is fine
    s = sc.load_scenario(text + "\n[analysis]\ndisc_radius = 0.25\n")
    assert s.receivers[0].y == 0.0 and s.analysis.disc_radius == 0.25


def test_receiver_points_on_centre_line():
    text = BASE.split("[receivers]")[0] + (
        "[[receivers]]\nx = 10.0\ny = 5.0\n\n[[receivers]]\nname = \"on track\"\nx = 10.0\ny = 0.0\n")
    msg = one_error(text)
    assert msg.startswith("receivers[1].y = 0:") and "'on track'" in msg


def test_layer_with_cs_above_cp_via_ground_validation():
    layers = ('layers = [{thickness = 3.0, cp = 240.0, cs = 300.0, rho = 1800.0, loss_factor = 0.1},'
              ' {cp = 700.0, cs = 350.0, rho = 2000.0, loss_factor = 0.1}]')
    msg = one_error(BASE.replace('preset = "soft"', layers))
    assert msg.startswith("ground.layers[0].cs = 300.0: must be < cp * sqrt(3)/2")
    assert "Poisson" in msg


def test_layer_with_poisson_ratio_below_minus_one():
    # cp / cs = 1.05 < 2 / sqrt(3): nu < -1, not an elastic solid
    layers = 'layers = [{cp = 210.0, cs = 200.0, rho = 1800.0, loss_factor = 0.1}]'
    msg = one_error(BASE.replace('preset = "soft"', layers))
    assert msg.startswith("ground.layers[0].cs = 200.0:") and "(-1, 0.5)" in msg


def test_last_layer_has_no_thickness():
    layers = 'layers = [{thickness = 2.0, cp = 700.0, cs = 350.0, rho = 2000.0, loss_factor = 0.1}]'
    msg = one_error(BASE.replace('preset = "soft"', layers))
    assert msg.startswith("ground.layers[0].thickness = 2:") and "half-space" in msg


def test_ground_preset_typo_suggests():
    msg = one_error(BASE.replace('"soft"', '"sotf"'))
    assert msg.startswith("ground.preset = 'sotf': must be one of") and "did you mean 'soft'?" in msg


def test_all_problems_collected():
    text = (BASE.replace("13.9", "-1").replace('"soft"', '"rock"')
            + "\n[outputs]\ncsv = 'yes'\n\n[analysis]\nfmin = 300.0\nfmax = 250.0\n")
    errs = errors_of(text)
    assert len(errs) == 4
    paths = [e.split(" ")[0] for e in errs]
    assert set(paths) == {"analysis.fmax", "train.speed", "ground.preset", "outputs.csv"}
    with pytest.raises(ValueError, match="4 problems"):
        sc.load_scenario(text)


def test_dt_too_coarse_for_fmax():
    msg = one_error(BASE + "\n[analysis]\ndt = 0.01\n")
    assert msg == "analysis.dt = 0.01: must be <= 1 / (2 fmax) = 0.002 s for fmax = 250 Hz"


def test_reference_velocity_choices():
    msg = one_error(BASE + "\n[analysis]\nreference_velocity = 1e-6\n")
    assert msg.startswith("analysis.reference_velocity = 1e-06: must be one of 1e-09, 5e-08")
    assert sc.load_scenario(BASE + "\n[analysis]\nreference_velocity = 5e-8\n"
                            ).analysis.reference_velocity == 5e-8


def test_invalid_toml_is_one_error():
    msg = one_error(BASE + "\n[train\n")
    assert msg.startswith("not valid TOML")


def test_joint_true_needs_position_or_track_length():
    msg = one_error(BASE + "\n[track]\njoint = true\n")
    assert msg.startswith("track.joint.position: missing")
    s = sc.load_scenario(BASE + "\n[track]\njoint = true\n\n[analysis]\ntrack_length = 160.0\n")
    assert s.track.joint == sc.JointSpec(position=80.0)
    joint = sc.build(s, train=False).joint
    assert isinstance(joint, RailJoint) and joint.position == 80.0 and joint.dip_depth == 0.002


def test_track_definition_missing_parts_is_one_message():
    msg = one_error(BASE + "\n[track]\nsleeper_spacing = 0.6\n[track.sleeper]\nmass = 150.0\n")
    assert msg.startswith("track: without track.preset") and "[track.rail]" in msg


def test_bem25d_ground_is_built_on_the_same_layers():
    from railvib.ground import bem25d

    s = sc.load_scenario(BASE.replace('preset = "soft"', 'preset = "soft"\nmodel = "bem25d"')
                         + "\n[analysis]\nfmax = 40.0\n")
    g = sc.build(s, train=False).ground
    assert isinstance(g, bem25d.Model) and g.materials[0].cs == 120.0
    # Mesh rule at the top of the 40 Hz band (44.67 Hz): 120 m/s / 44.67 Hz / 7 = 0.384 m
    # (14 nodes per wavelength), rounded down to 80 elements over the width of 2 (10 m + 5 m).
    y = g.mesh.nodes[:, 0]
    assert (y.min(), y.max()) == (-15.0, 15.0)
    assert 2 * np.diff(np.unique(y)).max() == pytest.approx(30.0 / 80)
    two = sc.load_scenario(BASE.replace('preset = "soft"', 'preset = "two_layer"\nmodel = "bem25d"\n'
                                        'element_length = 0.5\nwidth = 40.0') + "\n[analysis]\nfmax = 40.0\n")
    g2 = sc.build(two, train=False).ground
    assert len(g2.materials) == 2 and g2.mesh.nodes[:, 0].max() == 20.0


def test_bem25d_mesh_is_checked():
    bem = BASE.replace('preset = "soft"', 'preset = "soft"\nmodel = "bem25d"\nwidth = 18.0\nelement_length = 1.0')
    errs = errors_of(bem + "\n[analysis]\nfmax = 80.0\n")
    assert len(errs) == 2
    assert errs[0].startswith("ground.width = 18: the meshed surface") and "> 20 m" in errs[0]
    assert errs[1].startswith("ground.element_length = 1: must be <= 0.4488 m: 6 nodes per shortest shear "
                              "wavelength (1.346 m, thesis eq. 4.1) at 89.13 Hz, the top of the 80 Hz band")
    msg = one_error(BASE.replace('preset = "soft"', 'preset = "soft"\nwidth = 30.0'))
    assert msg == "ground.width = 30: only for ground.model = 'bem25d' or 'febe25d' (here 'layered')"


def test_iso_multiplying_factor_by_name_or_number():
    s = sc.load_scenario(BASE + "\n[analysis]\niso2631_multiplying_factor = 'residential_night'\n")
    assert s.analysis.iso2631_multiplying_factor == "residential_night"
    msg = one_error(BASE + "\n[analysis]\niso2631_multiplying_factor = 0.5\n")
    assert msg.startswith("analysis.iso2631_multiplying_factor = 0.5: must be >= 1")


# ---------------------------------------------------------------------------
# No code execution
# ---------------------------------------------------------------------------


def test_python_looking_strings_stay_strings(tmp_path):
    marker = tmp_path / "pwned"
    code = f"__import__('os').system('touch {marker}')"
    text = BASE.replace("[train]", f'description = "{code}"\nname = "{{__class__}}"\n[train]')
    s = sc.load_scenario(text)
    assert s.description == code and s.name == "{__class__}"
    sc.build(s, train=False)
    assert sc.load_scenario(sc.to_toml(s)).description == code
    # in a place that selects a library object it is just an unknown name
    msg = one_error(BASE.replace('preset = "soft"', f'preset = "{code.replace(chr(34), "")}"'))
    assert msg.startswith("ground.preset = ") and "must be one of" in msg
    assert not marker.exists()


def test_module_has_no_dynamic_code_paths():
    tree = ast.parse(inspect.getsource(sc))
    called = {node.func.id for node in ast.walk(tree)
              if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}
    attrs = {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
    assert not called & {"eval", "exec", "compile", "__import__"}
    assert "import_module" not in attrs


# ---------------------------------------------------------------------------
# Built-in scenarios (thesis chapter 5)
# ---------------------------------------------------------------------------

THESIS_CASES = {f"{g}_{c}" for g in ("soft", "stiff", "horstwalde", "two_layer")
                for c in ("regular", "joint")}
#: The thesis cases and a vibration map of one of them (tests/test_map_scenario.py).
EXPECTED_BUILTINS = THESIS_CASES | {"soft_regular_map"}


def test_builtin_names():
    assert set(sc.builtin_scenario_names()) == EXPECTED_BUILTINS
    with pytest.raises(ValueError, match="did you mean 'soft_joint'"):
        sc.builtin_scenario("soft_jiont")


@pytest.mark.parametrize("name", sorted(THESIS_CASES))
def test_builtin_scenarios_are_the_thesis_cases(name):
    s = sc.builtin_scenario(name)
    ground_name, case = name.rsplit("_", 1)
    assert s.name == name
    assert s.train == sc.TrainSpec(speed=13.9, preset="test_3car")
    assert s.track.preset == "convurt"
    assert (s.track.joint is not None) == (case == "joint")
    assert s.ground == sc.GroundSpec(model="layered", preset=ground_name)
    assert [(r.x, r.y) for r in s.receivers] == [(80.0, 4.0), (80.0, 6.0), (80.0, 8.0), (80.0, 10.0)]
    assert s.analysis.track_length == 160.0 and s.analysis.fmax == 250.0
    assert s.analysis.record_duration == 22.5
    assert s.roughness.preset == "ore_low" and s.roughness.min_wavelength == 0.04
    assert s.roughness.seed == 1  # same seed in every case: joint vs regular differ by the joint only
    built = sc.build(s, train=False)
    assert isinstance(built.track, Track) and built.track.sleeper_spacing == pytest.approx(1.016)
    assert isinstance(built.ground, LayeredHalfspace)
    assert built.ground == presets.ground(ground_name)
    assert isinstance(built.roughness, RoughnessSpectrum)
    assert built.roughness.nominal_wavelength.min() == pytest.approx(0.04)
    if case == "joint":
        assert built.joint.position == 80.0  # at the receiver section
    else:
        assert built.joint is None
    kw = built.simulate_kwargs()
    assert kw["speed"] == 13.9 and kw["track_length"] == 160.0 and kw["seed"] == 1
    assert kw["dt"] == 1e-4


def test_builtin_regular_and_joint_differ_only_by_joint():
    for g in ("soft", "stiff", "horstwalde", "two_layer"):
        a, b = sc.builtin_scenario(f"{g}_regular"), sc.builtin_scenario(f"{g}_joint")
        assert dataclasses.replace(b, name=a.name, description=a.description,
                                   track=dataclasses.replace(b.track, joint=None)) == a


def test_every_train_preset_builds_its_train():
    from railvib.vehicle import Train

    for name, func in sc.TRAIN_PRESETS.items():
        s = sc.load_scenario(BASE.replace('preset = "test_3car"', f'preset = "{name}"'))
        train = sc.build(s).train
        assert isinstance(train, Train) and train == getattr(presets, func)(), name
    # The thesis trains: 2 motor cars + 1 trailer (28710 + 18940 + 28710 kg) and the
    # 7-car CONVURT train (4 motor cars, 3 trailers).
    assert sc.build(sc.builtin_scenario("soft_regular")).train.total_mass == 76360.0
    assert sc.build(sc.load_scenario(BASE.replace("test_3car", "convurt"))).train.total_mass == (
        4 * 28710.0 + 3 * 18940.0)


def test_list_presets():
    p = sc.list_presets()
    assert set(p) >= {"trains", "tracks", "grounds", "roughness", "scenarios"}
    assert "test_3car" in p["trains"] and "convurt" in p["tracks"]
    assert {"soft", "stiff", "two_layer", "horstwalde"} <= set(p["grounds"])
    assert {"iso3095", "ore_low", "ore_high"} <= set(p["roughness"])
    assert set(p["scenarios"]) == EXPECTED_BUILTINS


# ---------------------------------------------------------------------------
# Round trip to TOML
# ---------------------------------------------------------------------------

FULL = '''
name = "full \\"quoted\\" – ünïcode\\ttab"
description = """Two
lines"""

[train]
speed = 20.0

[[train.cars]]
length = 16.09
bogie_spacing = 10.34
axle_spacing = 1.91
body_mass = 20000.0
bogie_frame_mass = 2000.0
wheelset_mass = 1200
wheel_radius = 0.35
primary_stiffness = 1.2e6

[[train.cars]]
length = 15.98
bogie_spacing = 10.34
axle_spacing = 1.91
body_mass = 18000.0
bogie_frame_mass = 2000.0
wheelset_mass = 1200
wheel_radius = 0.35

[track]
sleeper_spacing = 0.6
rails = 2

[track.rail]
youngs_modulus = 2.1e11
second_moment_of_area = 3.05e-5
area = 7.69e-3
density = 7850.0

[track.pad]
stiffness = inf

[track.sleeper]
mass = 150.0

[track.support]
stiffness = 5e7
loss_factor = 1.0
kind = "ballast"

[track.joint]
position = 33.3
shape = "angled"

[roughness]
wavelength = [0.1, 0.08, 0.063, 0.05]
level = [5.0, 3.0, 1.0, -1.5]
name = "measured"
seed = 42

[ground]
layers = [{thickness = 2.5, cp = 300, cs = 150, rho = 1800, loss_factor = 0.06},
          {cp = 800, cs = 400, rho = 2000, loss_factor = 0.04}]

[[receivers]]
name = "house"
x = 30.0
y = 12.5

[[receivers]]
x = 30.0
y = 0.0

[analysis]
fmin = 4
fmax = 200
dt = 2e-4
track_length = 80.0
disc_radius = 0.3
criteria = ["iso2631_1989", "fta", "din4150"]
iso2631_multiplying_factor = "office"
fta_category = "category_3"
passage_normalisation = false

[outputs]
figures = false
data = "none"
'''


def test_full_scenario_round_trip():
    s = sc.load_scenario(FULL)
    assert s.track.pad.stiffness == math.inf and s.track.preset is None
    assert len(s.train.cars) == 2 and s.train.cars[0].wheelset_mass == 1200.0
    assert s.receivers[1].name == "R2"
    assert s.analysis.criteria == ("iso2631_1989", "fta", "din4150")
    text = sc.to_toml(s)
    assert sc.load_scenario(text) == s
    # the dict form is plain data, and TOML of it parses to the same dict
    d = s.to_dict()
    assert tomllib.loads(text) == d
    built = sc.build(s)
    assert [c.wheelset.mass for c in built.train.cars] == [1200.0, 1200.0]
    assert built.train.cars[0].primary.stiffness == 1.2e6
    assert built.track.pad.rigid and built.track.support.stiffness == 5e7
    assert built.joint.shape == "angled" and built.ground.layers[0].thickness == 2.5
    assert built.roughness.name == "measured" and built.roughness.level.size == 4


@pytest.mark.parametrize("name", sorted(EXPECTED_BUILTINS))
def test_builtin_round_trip(name):
    s = sc.builtin_scenario(name)
    assert sc.load_scenario(sc.to_toml(s)) == s
    assert sc.load_scenario(s.to_toml()) == s


def test_load_from_path_names_after_stem(tmp_path):
    path = tmp_path / "my_case.toml"
    path.write_text(BASE, encoding="utf-8")
    s = sc.load_scenario(path)
    assert s.name == "my_case"
    assert sc.load_scenario(str(path)).name == "my_case"
    with pytest.raises(FileNotFoundError):
        sc.load_scenario(tmp_path / "nothing.toml")


def test_track_preset_override():
    s = sc.load_scenario(BASE + "\n[track]\npreset = 'convurt'\nsleeper_spacing = 0.95\n"
                         "[track.support]\nstiffness = 1e8\n")
    t = sc.build(s, train=False).track
    ref = presets.convurt_track()
    assert t.sleeper_spacing == 0.95 and t.support.stiffness == 1e8
    assert t.support.loss_factor == ref.support.loss_factor and t.rail == ref.rail


def test_roughness_presets_build():
    iso = sc.build(sc.load_scenario(BASE + "\n[roughness]\npreset = 'iso3095'\nmin_wavelength = 0.01\n"),
                   train=False).roughness
    assert iso.nominal_wavelength.min() == pytest.approx(0.01)
    assert iso.level.max() == pytest.approx(17.1)  # 40 cm band of ISO 3095
    high = sc.build(sc.load_scenario(BASE + "\n[roughness]\npreset = 'ore_high'\n"), train=False)
    low = sc.build(sc.load_scenario(BASE + "\n[roughness]\npreset = 'ore_low'\n"), train=False)
    # A_high / A_low = 1.080e-6 / 4.032e-7: 4.28 dB in every band
    assert high.roughness.level - low.roughness.level == pytest.approx(4.279, abs=0.01)


def test_toml_writer_values():
    data = {"a": 1, "b": -2.5e-9, "c": math.inf, "d": "x\"y\\z\n\u007f", "e": [1.0, 2.0],
            "f": True, "g": {"h": [{"i": 1}, {"i": 2}]}, "odd key": "v"}
    assert tomllib.loads(sc.dict_to_toml(data)) == data


def test_force_copies_keys():
    # (on a track long enough for valid sleepers: the default track of BASE has none)
    s = sc.load_scenario(BASE + "\n[analysis]\ntrack_length = 160.0\nforce_copies_before = 1\n"
                         "force_copies_after = 2\n")
    assert (s.analysis.force_copies_before, s.analysis.force_copies_after) == (1, 2)
    assert "force_copies_after = -1: must be in [0, 100]" in one_error(BASE + "\n[analysis]\nforce_copies_after = -1\n")
    assert "an integer" in one_error(BASE + "\n[analysis]\nforce_copies_before = 1.5\n")
    still = BASE.replace("speed = 13.9", "speed = 0.0") + "\n[analysis]\nforce_copies_after = 1\n"
    message = one_error(still)
    assert message.startswith("analysis.force_copies_after = 1:") and "train.speed > 0" in message


def test_bad_name_does_not_garble_the_header():
    for line in ('nme = "x"\n', "name = 5\n"):
        with pytest.raises(sc.ScenarioError) as info:
            sc.load_scenario(line + BASE, name="my_case")
        assert str(info.value).startswith("scenario 'my_case':"), str(info.value)


def test_a_list_key_given_one_string_says_a_list_is_wanted():
    msg = one_error(BASE + "\n[analysis]\ncriteria = 'fta'\n")
    assert msg.startswith("analysis.criteria = 'fta': must be a list of values from 'iso2631_1989'")
