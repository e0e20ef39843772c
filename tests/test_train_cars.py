"""A train defined car by car: railvib.vehicle.car_from_table / train_from_cars and
the scenario's [[train.cars]], against the thesis presets and through `railvib run`.

References: the thesis train data (appendix A: tare 15330 / 10600 kg, bogies 6690 /
4170 kg with their wheelsets, wheelsets 1210 / 950 kg) and the car statics
(wheel load = (body/4 + frame/2 + wheelset) g / 2 on one rail), written out here
from the table numbers, not from railvib.vehicle.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest

from railvib import cli, presets, scenario as sc, timedomain as td
from railvib import vehicle as V

G = 9.80665

# The thesis cars in the terms of a car table: the thesis values only (the rest
# takes the stated defaults, which are the preset's assumptions).
MOTOR = dict(name="motor", length=16.09, bogie_spacing=10.34, axle_spacing=1.91, body_mass=15330.0,
             bogie_frame_mass=6690.0 - 2 * 1210.0, wheelset_mass=1210.0, wheel_radius=0.35)
TRAILER = dict(name="trailer", length=15.98, bogie_spacing=10.34, axle_spacing=1.91,
               body_mass=10600.0, bogie_frame_mass=4170.0 - 2 * 950.0, wheelset_mass=950.0,
               wheel_radius=0.35)


def toml_cars(*cars: dict) -> str:
    out = []
    for car in cars:
        out.append("[[train.cars]]")
        out += [f"{k} = {json.dumps(val)}" for k, val in car.items()]
        out.append("")
    return "\n".join(out)


# A short pass-by of the scenario engine: 70 m of track, 0.2 s, rough rail.
PASSBY = """
[train]
speed = 13.9
{train}
[roughness]
preset = "ore_low"
seed = 3
[ground]
preset = "soft"
[receivers]
distances = [4.0]
x = 35.0
[analysis]
fmin = 8.0
fmax = 63.0
dt = 2e-4
track_length = 70.0
duration = 0.2
"""


def passby_of(train_toml: str) -> tuple[V.Train, td.PassBy]:
    built = sc.build(sc.load_scenario(PASSBY.format(train=train_toml)))
    return built.train, td.simulate(**built.simulate_kwargs(), progress=False)


# ---------------------------------------------------------------- the thesis train


def test_thesis_train_car_by_car_gives_the_preset_pass_by_bit_for_bit():
    preset_train, preset = passby_of('preset = "test_3car"')
    cars_train, cars = passby_of(toml_cars(MOTOR, TRAILER, MOTOR))
    assert cars_train == preset_train == presets.test_train_3car()
    assert preset.contact_force.shape == (12, 1001)
    for name in td._ARRAYS:
        assert np.array_equal(getattr(cars, name), getattr(preset, name)), name
    # The pass-by is not trivial: the wheels carry the thesis static loads and the
    # roughness makes the contact forces vary.
    motor = 0.5 * G * (15330 / 4 + (6690 - 2 * 1210) / 2 + 1210)
    np.testing.assert_allclose(cars.static_wheel_loads[:4], motor, rtol=1e-12)
    assert np.ptp(cars.contact_force[0, 200:]) > 0.01 * motor


def test_car_table_defaults_are_the_thesis_assumptions():
    car = V.car_from_table(MOTOR)
    assert car == V.convurt_car("motor")
    assert V.car_from_table(TRAILER) == V.convurt_car("trailer")
    # The stated defaults, written out.
    assert car.body_pitch_inertia == 15330.0 * 16.09**2 / 12
    assert car.bogie_pitch_inertia == (6690.0 - 2420.0) * 2.6**2 / 12
    assert (car.primary.stiffness, car.primary.damping) == (2.0e6, 1.0e4)
    assert (car.secondary.stiffness, car.secondary.damping) == (1.0e6, 3.0e4)
    assert car.bump_stop is None
    assert V.car_from_table({k: val for k, val in MOTOR.items() if k != "name"}).name == ""
    # Every optional key states its default, in the API and in the scenario schema.
    assert set(V.CAR_TABLE_KEYS) == set(V.CAR_TABLE_REQUIRED) | set(V.CAR_TABLE_DEFAULTS)
    assert set(sc.CAR_FIELDS) == set(V.CAR_TABLE_KEYS)
    for key, fld in sc.CAR_FIELDS.items():
        assert fld.required == (key in V.CAR_TABLE_REQUIRED), key
        if not fld.required:
            assert V.CAR_TABLE_DEFAULTS[key] in fld.doc and "default" in fld.doc, key
            assert key in V.car_from_table.__doc__, key
    assert "2e+06 N/m" in sc.CAR_FIELDS["primary_stiffness"].doc
    assert "30000 N s/m" in sc.CAR_FIELDS["secondary_damping"].doc


def test_every_car_table_key_sets_its_car_quantity():
    values = dict(MOTOR, body_pitch_inertia=3.1e5, bogie_pitch_inertia=2.2e3,
                  primary_stiffness=3.0e6, primary_damping=2.0e4, secondary_stiffness=0.8e6,
                  secondary_damping=4.0e4, bump_stop_clearance=0.03, bump_stop_stiffness=4.0e6)
    car = V.car_from_table(values)
    # The key is the attribute path with "_" for "." (wheel_radius: wheelset.radius).
    path = {"wheelset_mass": "wheelset.mass", "wheel_radius": "wheelset.radius",
            "primary_stiffness": "primary.stiffness", "primary_damping": "primary.damping",
            "secondary_stiffness": "secondary.stiffness", "secondary_damping": "secondary.damping",
            "bump_stop_clearance": "bump_stop.clearance", "bump_stop_stiffness": "bump_stop.stiffness"}
    assert set(values) == set(V.CAR_TABLE_KEYS)
    for key, val in values.items():
        obj = car
        for part in path.get(key, key).split("."):
            obj = getattr(obj, part)
        assert obj == val, key


def test_bogie_masses_have_one_name_each():
    car = V.convurt_car("motor")
    assert car.bogie_frame_mass == 4270.0            # the frame alone (what the model moves)
    assert car.bogie_mass_with_wheelsets == 6690.0    # the thesis' bogie mass
    assert car.total_mass == 15330.0 + 2 * 6690.0
    assert not hasattr(car, "bogie_mass")
    assert "bogie_mass" not in sc.CAR_FIELDS
    assert sc.CAR_FIELDS["bogie_frame_mass"].doc == "mass of one bogie frame without its two wheelsets"
    with pytest.raises(ValueError, match="did you mean 'bogie_frame_mass'.*without its two wheelsets"):
        V.convurt_car("motor", bogie_mass=6690.0)
    with pytest.raises(ValueError, match="did you mean 'bogie_frame_mass'"):
        V.car_from_table(dict(MOTOR, bogie_mass=6690.0))
    errors = errors_of(PASSBY.format(train=toml_cars(dict(MOTOR, bogie_mass=6690.0))))
    assert errors == ["train.cars[0].bogie_mass: unknown key (did you mean 'bogie_frame_mass'? It is "
                      "the mass of one bogie frame without its two wheelsets, kg: the complete "
                      "bogie's mass minus 2 wheelset masses)"]


# ---------------------------------------------------------------- bad car tables


def errors_of(text: str) -> list[str]:
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(text)
    return info.value.errors


@pytest.mark.parametrize("change, expected", [
    (dict(axle_spacing=11.0), "train.cars[1].axle_spacing = 11.0: must be < bogie_spacing = 10.34"),
    (dict(bogie_spacing=15.0), "train.cars[1]: bogie_spacing + axle_spacing = 16.91: the wheelbase "
                               "must fit in the car length = 15.98"),
    (dict(bump_stop_stiffness=5e6), "train.cars[1].bump_stop_stiffness = 5000000.0: a bump stop needs "
                                    "bump_stop_clearance too (give both, or neither for no bump stop)"),
    (dict(body_mass=-1.0), "train.cars[1].body_mass = -1: must be > 0 kg"),
    (dict(name=3), "train.cars[1].name = 3: must be a string, not an integer"),
])
def test_bad_car_is_reported_at_load_with_its_key_path(change, expected):
    errors = errors_of(PASSBY.format(train=toml_cars(MOTOR, dict(TRAILER, **change))))
    assert errors == [expected]


def test_missing_car_keys_are_named_with_their_meaning():
    errors = errors_of(PASSBY.format(train=toml_cars({k: val for k, val in MOTOR.items()
                                                      if k != "bogie_frame_mass"})))
    assert len(errors) == 1 and errors[0].startswith("train.cars[0].bogie_frame_mass: missing")
    with pytest.raises(ValueError, match=r"^cars\[1\]: car table: missing wheel_radius "
                                         r"\(Car.wheelset.radius: wheel rolling radius"):
        V.train_from_cars([MOTOR, {k: val for k, val in TRAILER.items() if k != "wheel_radius"}])


def test_train_from_cars_checks_its_input():
    with pytest.raises(ValueError, match=r"cars\[0\].axle_spacing = 12.0: must be < bogie_spacing"):
        V.train_from_cars([dict(MOTOR, axle_spacing=12.0)])
    with pytest.raises(ValueError, match=r"cars\[0\].primary_damping = -1.0: must be >= 0"):
        V.train_from_cars([dict(MOTOR, primary_damping=-1.0)])
    with pytest.raises(ValueError, match=r"cars\[0\].lenght = 16.0: not a key of a car table "
                                         r"\(did you mean 'length'\?\)"):
        V.train_from_cars([dict(MOTOR, lenght=16.0)])
    with pytest.raises(ValueError, match="at least one car"):
        V.train_from_cars([])
    with pytest.raises(ValueError, match="sequence of car tables"):
        V.train_from_cars(MOTOR)
    with pytest.raises(ValueError, match=r"cars\[0\]: car table = 3"):
        V.train_from_cars([3])
    # Car objects pass through; None values take the defaults.
    train = V.train_from_cars([V.convurt_car("trailer"), dict(MOTOR, primary_damping=None)])
    assert train == V.Train((V.convurt_car("trailer"), V.convurt_car("motor")))


# ---------------------------------------------------------------- a custom train end to end

HEAVY = dict(name="heavy", length=18.0, bogie_spacing=12.0, axle_spacing=2.5, body_mass=30000.0,
             bogie_frame_mass=3000.0, wheelset_mass=1500.0, wheel_radius=0.42)
LIGHT = dict(name="light", length=14.0, bogie_spacing=9.0, axle_spacing=2.0, body_mass=12000.0,
             bogie_frame_mass=2000.0, wheelset_mass=1000.0, wheel_radius=0.40,
             primary_stiffness=1.5e6, secondary_damping=2.0e4, bump_stop_clearance=0.02,
             bump_stop_stiffness=5.0e6)

CUSTOM = """
name = "custom_two_car"
[train]
speed = 20.0
{cars}
[track]
preset = "convurt"
[roughness]
preset = "ore_low"
seed = 3
[ground]
preset = "soft"
[receivers]
distances = [6.0]
x = 45.0
[analysis]
fmin = 8.0
fmax = 31.5
dt = 2e-4
track_length = 90.0
[outputs]
figures = false
time_histories = true  # passby.npz, read back below
""".format(cars=toml_cars(HEAVY, LIGHT))


def test_custom_train_runs_end_to_end_through_the_cli(tmp_path, capsys):
    path = tmp_path / "custom.toml"
    path.write_text(CUSTOM)
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. a record shorter than the passage
        assert cli.main(["run", str(path), "--out", str(out)]) == 0
    assert "custom_two_car" in capsys.readouterr().out
    # The inputs written with the results load back to the same train.
    written = sc.load_scenario(out / "scenario.toml")
    assert written == sc.load_scenario(CUSTOM)
    assert sc.build(written).train == V.train_from_cars([HEAVY, LIGHT])
    passby = td.PassBy.load(out / "passby.npz")
    # Statics from the table numbers: one rail carries half of each wheelset's load.
    loads = [0.5 * G * (c["body_mass"] / 4 + c["bogie_frame_mass"] / 2 + c["wheelset_mass"])
             for c in (HEAVY, LIGHT)]
    np.testing.assert_allclose(passby.static_wheel_loads, np.repeat(loads, 4), rtol=1e-12)
    # Axles: the heavy car leads; centred bogies, axle spacings 2.5 and 2.0 m.
    gaps = -np.diff(passby.wheel_start)
    np.testing.assert_allclose(gaps, [2.5, 12.0 - 2.5, 2.5, (18.0 - 12.0 - 2.5) / 2 + (14.0 - 9.0 - 2.0) / 2,
                                      2.0, 9.0 - 2.0, 2.0], atol=1e-12)
    assert passby.bump_stop_force.shape[0] == 2  # the light car's two bogies
    # Mean contact force over the run = the static load (no net vertical acceleration).
    np.testing.assert_allclose(passby.contact_force.mean(axis=1), passby.static_wheel_loads, rtol=0.02)
    summary = json.loads((out / "summary.json").read_text())
    level = summary["receivers"][0]["overall_level_db"]
    assert math.isfinite(level) and 80.0 < level < 140.0
