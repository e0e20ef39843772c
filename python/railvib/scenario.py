"""Scenario files: one TOML file describing a whole railvib calculation.

A scenario says which train runs at which speed over which track with which
roughness, on which ground, and where the receivers are; plus the analysis
options and what to write.  It is plain data: a scenario never executes code
(values are only ever numbers, booleans, strings and lists/tables of them;
names select library presets from fixed tables).

Use
---
>>> from railvib import scenario
>>> s = scenario.builtin_scenario("soft_regular")       # or load_scenario("my.toml")
>>> text = scenario.to_toml(s)                           # store the inputs with the results
>>> built = scenario.build(s)                            # Track, roughness, ground, ...
>>> built.simulate_kwargs()                              # for railvib.timedomain.simulate

Schema (units SI; ``*`` = required)
-----------------------------------
Top level: ``name`` (str), ``description`` (str) and the sections below; no
other keys.

``[train]`` *
    ``speed`` * (m/s, >= 0) and either ``preset`` (:data:`TRAIN_PRESETS`) or
    ``cars`` = list of car tables (``[[train.cars]]``, the first car leading)
    with the keys of :data:`CAR_FIELDS`: ``length``, ``bogie_spacing``,
    ``axle_spacing`` (m), ``body_mass`` (car body without the bogies, kg),
    ``bogie_frame_mass`` (one bogie frame without its two wheelsets, kg),
    ``wheelset_mass`` (one wheelset, kg) and ``wheel_radius`` (m), all
    required; ``body_pitch_inertia``, ``bogie_pitch_inertia`` (one frame),
    ``primary_stiffness`` / ``primary_damping`` (one wheelset),
    ``secondary_stiffness`` / ``secondary_damping`` (one bogie),
    ``bump_stop_clearance`` with ``bump_stop_stiffness`` (one bogie) and
    ``name``, each with the default its description states (the assumptions
    of the thesis train, :data:`railvib.vehicle.CAR_TABLE_DEFAULTS`).  Each
    key is the :class:`railvib.vehicle.Car` quantity of the same name
    (:func:`railvib.vehicle.car_from_table`).
``[track]`` (default: ``preset = "convurt"``)
    ``preset`` (:data:`TRACK_PRESETS`; the default unless component tables are
    given), or a definition from scratch: the tables ``[track.rail]``,
    ``[track.pad]``, ``[track.sleeper]``, ``[track.support]`` and
    ``sleeper_spacing``, all required then; with a preset, any of them
    overrides the preset's values (per rail seat, as :mod:`railvib.track`).  ``rails`` (1 or 2).  ``joint`` = ``false``
    (default), ``true`` (a joint with the :class:`railvib.roughness.RailJoint`
    defaults in the middle of the track, ``analysis.track_length / 2``) or a
    ``[track.joint]`` table (``position``, ``gap``, ``dip_depth``,
    ``dip_length``, ``shape``).
``[roughness]`` (default: ``preset = "none"``, a smooth rail)
    ``preset`` (:data:`ROUGHNESS_PRESETS`) or a table ``wavelength = [...]``
    (m) with ``level = [...]`` (dB re 1 um, third-octave bands); ``seed`` (int
    >= 0, for the synthesis of the profile), ``min_wavelength`` /
    ``max_wavelength`` (m, truncation of the spectrum).
``[ground]`` *
    ``model`` = ``"layered"`` (default; the axisymmetric layered half-space)
    or ``"bem25d"`` (the same layers meshed by 2.5D boundary elements,
    :mod:`railvib.ground.bem25d`: the flat surface plus one line per layer
    interface, with ``element_length`` in m, default the mesh rule of 14 nodes
    (``bem25d.NODES_PER_WAVELENGTH``; about 0.3 dB) per shortest shear
    wavelength at the top edge of the ``fmax`` band (coarser meshes down to 6
    nodes warn with their expected error), and
    ``width`` of the meshed surface in m, default 2 x (farthest receiver +
    5 m); much slower than ``"layered"``: a check of the layered model, and
    the base of the tunnel models to come); ``preset`` (:func:`railvib.ground.preset_names`, with
    ``upper_layer_thickness`` for ``"london_clay"``) or ``layers = [{thickness,
    cp, cs, rho, loss_factor}, ...]`` with the thickness of the last layer (the
    half-space) omitted; ``loss_factor`` in (0, 2] (both ground models need
    some damping: e.g. 0.01).
``receivers`` *
    ``receivers = {distances = [4, 6, 8, 10]}`` (optionally ``x``; default the
    middle of the track) or a list of points ``[[receivers]]`` with ``y`` *,
    ``x`` (default: middle of the track) and ``name``.  Distances in m from
    the track centre line.  On an axisymmetric ground a receiver on the centre
    line (``y = 0``) needs ``analysis.disc_radius``.
``[analysis]``
    ``fmin``, ``fmax`` (Hz), ``dt`` (time step, s; ``fmax <= 1 / (2 dt)``),
    ``track_length`` (m), ``duration`` (simulated time, s), ``record_duration``
    (record length T of the spectra, zero padded; s), ``disc_radius`` (radius
    of the loaded disc of the axisymmetric near field, m),
    ``reference_velocity`` (1e-9 or 5e-8 m/s),
    ``passage_normalisation`` (add 10 log10(T / t_v), thesis ch. 5),
    ``criteria`` (list of :data:`CRITERIA`), ``iso2631_axis``,
    ``iso2631_multiplying_factor`` (number >= 1 or a key of
    :data:`railvib.criteria.ISO2631_MULTIPLYING_FACTORS`), ``fta_category``,
    ``fta_events``, ``force_copies_before`` / ``force_copies_after``
    (lengthen the pass-by by copies of the valid sleepers' forces, delayed by
    the travel time, thesis ch. 2.3.1; integers 0-100, default 0).
``[outputs]``
    ``csv``, ``data`` (``"npz"``, ``"netcdf"``: ``results.nc``, CF-style
    netCDF-3 with named dimensions and units, or ``"none"``), ``figures``, ``report``
    (booleans, default true), ``time_histories`` (default false: the
    velocity and sleeper-force histories and the whole pass-by,
    ``passby.npz``, are written only when true), ``spectra`` (narrow-band
    spectra written: ``"bands"`` none, only third-octave levels;
    ``"ground"``, the default, on the frequency grid the ground was evaluated
    on; ``"full"`` on the fine grid of the force spectra).

Errors: every problem found gives one line naming the key path (e.g.
``train.speed``), the bad value and what is allowed; all of them are collected
and raised together as one :class:`ScenarioError` (a ``ValueError``).  A scenario
whose keys are all valid is then checked as a whole, from the inputs alone and
before any work (:class:`RunSize`): the estimated peak memory of the run
(:func:`memory_estimate`) against the memory available
(:func:`available_memory`); a frequency bin of the record in every
third-octave band; ``train.speed`` below the ground's Rayleigh-wave speed (a
warning from 70 % of it); the receivers within the loaded sleepers
(``receivers.x``); the duration on the given track.  Files that cannot be read
raise ``FileNotFoundError`` / ``IsADirectoryError`` naming the path, or a
:class:`ScenarioError` for text that is not UTF-8.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    try:
        import tomli as _toml  # type: ignore[no-redef]
    except ModuleNotFoundError:
        _toml = None  # type: ignore[assignment]

from railvib.criteria import ISO2631_MULTIPLYING_FACTORS, fta_criteria
from railvib.hybrid import MAX_FORCE_COPIES
from railvib.vehicle import CAR_KEYS_NAMED_OTHERWISE, CAR_TABLE_DEFAULTS, car_from_table, car_key_hint

__all__ = [
    "ScenarioError", "Scenario", "TrainSpec", "CarSpec", "TrackSpec", "RailSpec", "PadSpec",
    "SleeperSpec", "SupportSpec", "JointSpec", "RoughnessSpec", "GroundSpec", "LayerSpec",
    "ReceiverSpec", "AnalysisSpec", "OutputSpec", "BuiltScenario",
    "load_scenario", "builtin_scenario", "builtin_scenario_names", "to_toml", "build",
    "RunSize", "memory_estimate", "available_memory",
    "list_presets", "TRAIN_PRESETS", "TRACK_PRESETS", "ROUGHNESS_PRESETS", "GROUND_MODELS",
    "CRITERIA", "REFERENCE_VELOCITIES",
]

# ---------------------------------------------------------------------------
# Names that select library objects (fixed tables: no import by name)
# ---------------------------------------------------------------------------

#: Train presets: scenario name -> function name in railvib.presets.
TRAIN_PRESETS: Mapping[str, str] = {
    "test_3car": "test_train_3car",   # thesis ch. 5: 2 motor cars + 1 trailer
    "convurt": "convurt_train",       # CONVURT 7-car test train (thesis appendix A)
}
#: Track presets: scenario name -> function name in railvib.presets.
TRACK_PRESETS: Mapping[str, str] = {"convurt": "convurt_track"}
#: Roughness presets ("none": smooth rail).
ROUGHNESS_PRESETS: tuple[str, ...] = ("none", "iso3095", "ore_low", "ore_high")
#: Ground models: the axisymmetric layered half-space, and the 2.5D boundary
#: elements (railvib.ground.bem25d) on the same layers.
GROUND_MODELS: tuple[str, ...] = ("layered", "bem25d")
#: Surface beyond the farthest receiver on each side of a default 2.5D BE mesh, m
#: (with edge elements a few metres suffice, railvib.ground.bem25d.halfspace).
BEM_WIDTH_MARGIN = 5.0
#: Ground models that are axisymmetric (point-load Green's function of r only).
AXISYMMETRIC_MODELS: tuple[str, ...] = ("layered",)
#: Criteria a scenario may ask for.
CRITERIA: tuple[str, ...] = ("iso2631_1989", "iso2631_wm", "fta", "din4150", "vdv")
#: Allowed dB references of velocity, m/s.
REFERENCE_VELOCITIES: tuple[float, ...] = (1e-9, 5e-8)
#: Scenario files shipped with railvib (python/railvib/scenarios/*.toml).
_BUILTIN_DIR = "scenarios"

_SUPPORT_KINDS = ("ballast", "sleeper_bed", "tunnel_invert", "slab")  # = railvib.track.SUPPORT_KINDS
_JOINT_SHAPES = ("cosine", "angled")
_ISO2631_AXES = ("z", "xy", "combined")
_ISO2631_FACTOR_NAMES = tuple(ISO2631_MULTIPLYING_FACTORS)
_FTA_CATEGORIES = tuple(fta_criteria().general) + tuple(fta_criteria().special)
_FTA_EVENTS = ("frequent", "occasional", "infrequent")
_DATA_FORMATS = ("npz", "netcdf", "none")
#: What ``[outputs] spectra`` may ask for: third-octave levels only, narrow-band
#: spectra on the ground's frequency grid, or on the fine force-spectrum grid.
_SPECTRA_GRIDS = ("bands", "ground", "full")


def _ground_preset_names() -> tuple[str, ...]:
    from railvib.ground import preset_names

    return preset_names()


# ---------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------


class ScenarioError(ValueError):
    """A scenario that cannot be used.  ``errors``: one message per problem."""

    def __init__(self, errors, source: str = "scenario"):
        self.errors = list(errors)
        self.source = source
        if len(self.errors) == 1:
            text = f"{source}: {self.errors[0]}"
        else:
            text = f"{source}: {len(self.errors)} problems\n" + "\n".join(
                f"  - {e}" for e in self.errors)
        super().__init__(text)


# ---------------------------------------------------------------------------
# The schema: declarative tables of keys
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Field:
    """One allowed key: its kind, whether it is required, and its allowed values.

    ``kind``: "number" (int or float, stored as float), "int", "bool", "str",
    "numbers" (non-empty list of numbers, stored as a tuple of floats), "strs".
    ``low`` / ``high`` bound the value (open if ``*_open``); ``choices`` lists
    the allowed values; ``allow_inf`` allows +inf for a number.
    """

    kind: str
    required: bool = False
    default: Any = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple | None = None
    allow_inf: bool = False
    unit: str = ""
    doc: str = ""

    def allowed(self) -> str:
        """What is allowed, in words."""
        kind = {"number": "a number", "int": "an integer", "bool": "true or false",
                "str": "a string", "numbers": "a list of numbers",
                "strs": "a list of strings"}[self.kind]
        parts = [kind]
        if self.choices is not None:
            choices = ", ".join(_fmt(c) for c in self.choices)
            parts = [f"a list of values from {choices}" if self.kind in ("strs", "numbers")
                     else f"one of {choices}"]
        rng = _range_text(self)
        if rng:
            parts.append(rng)
        if self.unit:
            parts.append(f"in {self.unit}")
        return " ".join(parts)


def _range_text(fld: Field) -> str:
    lo, hi = fld.low, fld.high
    if lo is not None and hi is not None:
        return f"in {'(' if fld.low_open else '['}{lo:g}, {hi:g}{')' if fld.high_open else ']'}"
    if lo is not None:
        return f"{'>' if fld.low_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if fld.high_open else '<='} {hi:g}"
    return ""


def _num(kind="number", required=False, default=None, low=None, high=None, low_open=False,
         high_open=False, unit="", doc="", allow_inf=False):
    return Field(kind, required, default, low, high, low_open, high_open, None, allow_inf, unit, doc)


def _pos(unit="", required=False, doc="", allow_inf=False, default=None):
    return _num(required=required, low=0.0, low_open=True, unit=unit, doc=doc,
                allow_inf=allow_inf, default=default)


def _nonneg(unit="", required=False, doc="", default=None):
    return _num(required=required, low=0.0, unit=unit, doc=doc, default=default)


def _choice(choices, required=False, default=None, doc="", kind="str"):
    return Field(kind, required, default, choices=tuple(choices), doc=doc)


TOP_FIELDS = {
    "name": Field("str", doc="short name of the scenario"),
    "description": Field("str", default="", doc="free text"),
}
SECTIONS = ("train", "track", "roughness", "ground", "receivers", "analysis", "outputs")
REQUIRED_SECTIONS = ("train", "ground", "receivers")

TRAIN_FIELDS = {
    "preset": _choice(TRAIN_PRESETS, doc="a train preset"),
    "speed": _nonneg("m/s", required=True, doc="train speed"),
}
TRAIN_TABLES = ("cars",)


def _car_doc(key: str, text: str) -> str:
    """A car key's description with its default (railvib.vehicle.CAR_TABLE_DEFAULTS)."""
    return f"{text}; default {CAR_TABLE_DEFAULTS[key]}" if key in CAR_TABLE_DEFAULTS else text


#: Keys of one car of a train definition ([[train.cars]]); each is the
#: railvib.vehicle.Car quantity of the same name (railvib.vehicle.car_from_table).
CAR_FIELDS = {
    "length": _pos("m", True, "car length over couplers"),
    "bogie_spacing": _pos("m", True, "distance between the bogie centres"),
    "axle_spacing": _pos("m", True, "distance between the two axles of a bogie"),
    "body_mass": _pos("kg", True, "car body mass without the bogies"),
    "body_pitch_inertia": _pos("kg m^2", doc=_car_doc(
        "body_pitch_inertia", "car body pitch inertia about its centre")),
    "bogie_frame_mass": _pos("kg", True, "mass of one bogie frame without its two wheelsets"),
    "bogie_pitch_inertia": _pos("kg m^2", doc=_car_doc(
        "bogie_pitch_inertia", "pitch inertia of one bogie frame (wheelsets not included)")),
    "wheelset_mass": _pos("kg", True, "mass of one whole wheelset"),
    "wheel_radius": _pos("m", True, "wheel rolling radius (railvib.vehicle.Car.wheelset.radius)"),
    "primary_stiffness": _pos("N/m", doc=_car_doc(
        "primary_stiffness", "primary suspension stiffness of one wheelset (both axle boxes)")),
    "primary_damping": _nonneg("N s/m", doc=_car_doc(
        "primary_damping", "primary suspension damping of one wheelset (both axle boxes)")),
    "secondary_stiffness": _pos("N/m", doc=_car_doc(
        "secondary_stiffness", "secondary suspension stiffness of one bogie (both sides)")),
    "secondary_damping": _nonneg("N s/m", doc=_car_doc(
        "secondary_damping", "secondary suspension damping of one bogie (both sides)")),
    "bump_stop_clearance": _nonneg("m", doc=_car_doc(
        "bump_stop_clearance", "free compression of the secondary bump stop of one bogie "
        "beyond the static position")),
    "bump_stop_stiffness": _pos("N/m", doc=_car_doc(
        "bump_stop_stiffness", "stiffness of the secondary bump stop of one bogie in contact")),
    "name": Field("str", doc=_car_doc("name", "label of the car, e.g. 'motor'")),
}

TRACK_FIELDS = {
    "preset": _choice(TRACK_PRESETS, doc="a track preset"),
    "sleeper_spacing": _pos("m", doc="sleeper spacing"),
    "rails": Field("int", choices=(1, 2), doc="number of rails"),
}
TRACK_TABLES = ("rail", "pad", "sleeper", "support", "joint")
RAIL_FIELDS = {
    "youngs_modulus": _pos("Pa", True),
    "second_moment_of_area": _pos("m^4", True),
    "area": _pos("m^2", True),
    "density": _pos("kg/m^3", True),
    "poisson_ratio": _num(low=-1.0, high=0.5, low_open=True, high_open=True),
    "shear_coefficient": _num(low=0.0, high=1.0, low_open=True),
    "loss_factor": _nonneg(),
}
PAD_FIELDS = {"stiffness": _pos("N/m", True, allow_inf=True, doc="inf = rigid"),
              "loss_factor": _nonneg()}
SLEEPER_FIELDS = {"mass": _pos("kg", True, "per rail seat")}
SUPPORT_FIELDS = {"stiffness": _pos("N/m", True), "loss_factor": _nonneg(),
                  "kind": _choice(_SUPPORT_KINDS)}
JOINT_FIELDS = {
    "position": _num(unit="m", doc="joint position along the track; default the middle"),
    "gap": _nonneg("m", default=0.003),
    "dip_depth": _nonneg("m", default=0.002),
    "dip_length": _pos("m", default=1.0),
    "shape": _choice(_JOINT_SHAPES, default="cosine"),
}

ROUGHNESS_FIELDS = {
    "preset": _choice(ROUGHNESS_PRESETS),
    "wavelength": _num("numbers", low=0.0, low_open=True, unit="m",
                       doc="band centre wavelengths of a table"),
    "level": _num("numbers", unit="dB re 1 um", doc="band levels of a table"),
    "name": Field("str", doc="label of a table"),
    "seed": _num("int", low=0, doc="seed of the profile synthesis"),
    "min_wavelength": _pos("m"),
    "max_wavelength": _pos("m"),
}

GROUND_FIELDS = {
    "model": _choice(GROUND_MODELS, default="layered"),
    "preset": Field("str", doc="a ground preset (railvib.ground.preset_names())"),
    "upper_layer_thickness": _pos("m", doc="only for the 'london_clay' preset"),
    "element_length": _pos("m", doc="2.5D BE element length (model = 'bem25d'; default: "
                           "the mesh rule at the top edge of the analysis.fmax band)"),
    "width": _pos("m", doc="2.5D BE meshed surface width (model = 'bem25d'; default: "
                  "2 (farthest receiver + BEM_WIDTH_MARGIN))"),
}
GROUND_TABLES = ("layers",)
LAYER_FIELDS = {
    "thickness": _pos("m", doc="omitted for the last layer (the half-space)"),
    "cp": _pos("m/s", True),
    "cs": _pos("m/s", True),
    "rho": _pos("kg/m^3", True),
    # > 0: the layered model's wavenumber integration and the 2.5D BE edge elements need
    # damping (without it the surface-wave poles lie on the integration path).
    "loss_factor": _num(required=True, low=0.0, high=2.0, low_open=True,
                        doc="material loss factor, in (0, 2] (the ground models need damping)"),
}

RECEIVER_SET_FIELDS = {
    "distances": _num("numbers", required=True, unit="m", doc="distances from the centre line"),
    "x": _num(unit="m", doc="position along the track; default the middle of the track"),
}
RECEIVER_POINT_FIELDS = {
    "x": _num(unit="m", doc="position along the track; default the middle of the track"),
    "y": _num(unit="m", required=True, doc="distance from the track centre line"),
    "name": Field("str"),
}

ANALYSIS_FIELDS = {
    "fmin": _pos("Hz", default=1.0),
    "fmax": _pos("Hz", default=250.0),
    "dt": _pos("s", doc="time step of the time-domain integration"),
    "track_length": _pos("m"),
    "duration": _pos("s", doc="simulated time"),
    "record_duration": _pos("s", doc="record length T of the spectra (zero padded)"),
    "disc_radius": _pos("m", doc="loaded-disc radius for the axisymmetric near field"),
    "reference_velocity": _choice(REFERENCE_VELOCITIES, default=1e-9, kind="number"),
    "passage_normalisation": Field("bool", default=True),
    "criteria": Field("strs", default=("iso2631_1989",), choices=CRITERIA),
    "iso2631_axis": _choice(_ISO2631_AXES, default="z"),
    "iso2631_multiplying_factor": Field("number", default=1.0, low=1.0,
                                        doc="a number >= 1 or a named factor"),
    "fta_category": _choice(_FTA_CATEGORIES, default="category_2"),
    "fta_events": _choice(_FTA_EVENTS, default="frequent"),
    "force_copies_before": _num("int", default=0, low=0, high=MAX_FORCE_COPIES,
                                doc="copies of the valid sleepers' forces before them (thesis 2.3.1)"),
    "force_copies_after": _num("int", default=0, low=0, high=MAX_FORCE_COPIES,
                               doc="copies of the valid sleepers' forces after them (thesis 2.3.1)"),
}

OUTPUT_FIELDS = {
    "csv": Field("bool", default=True),
    "data": _choice(_DATA_FORMATS, default="npz"),
    "figures": Field("bool", default=True),
    "report": Field("bool", default=True),
    "time_histories": Field("bool", default=False),
    "spectra": _choice(_SPECTRA_GRIDS, default="ground"),
}


# ---------------------------------------------------------------------------
# The scenario as plain frozen data
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CarSpec:
    """One car of a train definition (see :data:`CAR_FIELDS`; None = the default
    :data:`railvib.vehicle.CAR_TABLE_DEFAULTS` states)."""

    length: float
    bogie_spacing: float
    axle_spacing: float
    body_mass: float
    bogie_frame_mass: float
    wheelset_mass: float
    wheel_radius: float
    body_pitch_inertia: float | None = None
    bogie_pitch_inertia: float | None = None
    primary_stiffness: float | None = None
    primary_damping: float | None = None
    secondary_stiffness: float | None = None
    secondary_damping: float | None = None
    bump_stop_clearance: float | None = None
    bump_stop_stiffness: float | None = None
    name: str | None = None


@dataclass(frozen=True)
class TrainSpec:
    """Train: ``preset`` name or ``cars``; ``speed`` in m/s."""

    speed: float
    preset: str | None = None
    cars: tuple[CarSpec, ...] | None = None


@dataclass(frozen=True)
class RailSpec:
    """Rail values (None = from the preset / the railvib.track.Rail default)."""

    youngs_modulus: float | None = None
    second_moment_of_area: float | None = None
    area: float | None = None
    density: float | None = None
    poisson_ratio: float | None = None
    shear_coefficient: float | None = None
    loss_factor: float | None = None


@dataclass(frozen=True)
class PadSpec:
    stiffness: float | None = None
    loss_factor: float | None = None


@dataclass(frozen=True)
class SleeperSpec:
    mass: float | None = None


@dataclass(frozen=True)
class SupportSpec:
    stiffness: float | None = None
    loss_factor: float | None = None
    kind: str | None = None


@dataclass(frozen=True)
class JointSpec:
    """A rail joint (railvib.roughness.RailJoint), position resolved."""

    position: float
    gap: float = 0.003
    dip_depth: float = 0.002
    dip_length: float = 1.0
    shape: str = "cosine"


@dataclass(frozen=True)
class TrackSpec:
    preset: str | None = "convurt"
    sleeper_spacing: float | None = None
    rails: int | None = None
    rail: RailSpec | None = None
    pad: PadSpec | None = None
    sleeper: SleeperSpec | None = None
    support: SupportSpec | None = None
    joint: JointSpec | None = None


@dataclass(frozen=True)
class RoughnessSpec:
    """``preset`` or a table (``wavelength``, ``level``); seed; truncation."""

    preset: str | None = "none"
    wavelength: tuple[float, ...] | None = None
    level: tuple[float, ...] | None = None
    name: str | None = None
    seed: int | None = None
    min_wavelength: float | None = None
    max_wavelength: float | None = None


@dataclass(frozen=True)
class LayerSpec:
    cp: float
    cs: float
    rho: float
    loss_factor: float
    thickness: float | None = None


@dataclass(frozen=True)
class GroundSpec:
    model: str = "layered"
    preset: str | None = None
    upper_layer_thickness: float | None = None
    layers: tuple[LayerSpec, ...] | None = None
    element_length: float | None = None
    width: float | None = None


@dataclass(frozen=True)
class ReceiverSpec:
    """A surface receiver at (x along the track, y across it), m."""

    name: str
    x: float
    y: float


@dataclass(frozen=True)
class AnalysisSpec:
    fmin: float = 1.0
    fmax: float = 250.0
    dt: float | None = None
    track_length: float | None = None
    duration: float | None = None
    record_duration: float | None = None
    disc_radius: float | None = None
    reference_velocity: float = 1e-9
    passage_normalisation: bool = True
    criteria: tuple[str, ...] = ("iso2631_1989",)
    iso2631_axis: str = "z"
    iso2631_multiplying_factor: float | str = 1.0
    fta_category: str = "category_2"
    fta_events: str = "frequent"
    force_copies_before: int = 0
    force_copies_after: int = 0


@dataclass(frozen=True)
class OutputSpec:
    csv: bool = True
    data: str = "npz"
    figures: bool = True
    report: bool = True
    time_histories: bool = False
    spectra: str = "ground"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: plain data (names, numbers, tuples)."""

    name: str
    train: TrainSpec
    ground: GroundSpec
    receivers: tuple[ReceiverSpec, ...]
    track: TrackSpec = TrackSpec()
    roughness: RoughnessSpec = RoughnessSpec()
    analysis: AnalysisSpec = AnalysisSpec()
    outputs: OutputSpec = OutputSpec()
    description: str = ""

    def to_dict(self) -> dict:
        """Nested dict of plain values (None values left out), loadable again."""
        return _scenario_to_dict(self)

    def to_toml(self) -> str:
        """TOML text that :func:`load_scenario` reads back to an equal Scenario."""
        return to_toml(self)


# ---------------------------------------------------------------------------
# Checking values against the schema
# ---------------------------------------------------------------------------


def _fmt(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}" if math.isfinite(value) else repr(value)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, (list, tuple)):
        if len(value) > 6:
            return "[" + ", ".join(_fmt(v) for v in value[:4]) + f", ... ({len(value)} values)]"
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return repr(value)


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return type(value).__name__  # dates and times of TOML


class _Collector:
    """Collects error messages."""

    def __init__(self):
        self.errors: list[str] = []
        self.suggested: set[str] = set()  # key paths offered as "did you mean"

    def add(self, path: str, value, requirement: str) -> None:
        if value is _NOVALUE:
            self.errors.append(f"{path}: {requirement}")
        else:
            self.errors.append(f"{path} = {_fmt(value)}: {requirement}")


_NOVALUE = object()
_BAD = object()


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_number(path, value, fld: Field, err: _Collector):
    if not _is_number(value):
        err.add(path, value, f"must be {fld.allowed()}, not {_type_name(value)}")
        return _BAD
    if fld.kind == "int":
        if not isinstance(value, int):
            err.add(path, value, f"must be {fld.allowed()}, not {_type_name(value)}")
            return _BAD
        out = int(value)
    else:
        out = float(value)
        if math.isnan(out):
            err.add(path, value, f"must be {fld.allowed()}, not NaN")
            return _BAD
        if math.isinf(out) and not (fld.allow_inf and out > 0):
            err.add(path, value, f"must be finite ({fld.allowed()})")
            return _BAD
    if fld.choices is not None:
        if not any(out == c for c in fld.choices):
            err.add(path, value, f"must be {fld.allowed()}")
            return _BAD
        return out
    bad = False
    if fld.low is not None:
        bad |= out <= fld.low if fld.low_open else out < fld.low
    if fld.high is not None:
        bad |= out >= fld.high if fld.high_open else out > fld.high
    if bad:
        err.add(path, value, f"must be {_range_text(fld)}" + (f" {fld.unit}" if fld.unit else ""))
        return _BAD
    return out


def _check_value(path: str, value, fld: Field, err: _Collector):
    """The converted value, or _BAD after recording an error."""
    kind = fld.kind
    if kind in ("number", "int"):
        return _check_number(path, value, fld, err)
    if kind == "bool":
        if not isinstance(value, bool):
            err.add(path, value, f"must be true or false, not {_type_name(value)}")
            return _BAD
        return value
    if kind == "str":
        if not isinstance(value, str):
            err.add(path, value, f"must be {fld.allowed()}, not {_type_name(value)}")
            return _BAD
        if fld.choices is not None and value not in fld.choices:
            err.add(path, value, f"must be {fld.allowed()}" + _suggest(value, fld.choices))
            return _BAD
        return value
    if kind in ("numbers", "strs"):
        if not isinstance(value, list):
            err.add(path, value, f"must be {fld.allowed()}, not {_type_name(value)}")
            return _BAD
        if not value and kind == "numbers":
            err.add(path, value, f"must be {fld.allowed()} (not empty)")
            return _BAD
        item = dataclasses.replace(fld, kind="number" if kind == "numbers" else "str")
        out = [_check_value(f"{path}[{i}]", x, item, err) for i, x in enumerate(value)]
        return _BAD if any(x is _BAD for x in out) else tuple(out)
    raise AssertionError(kind)  # pragma: no cover


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check_table(path: str, table, fields: Mapping[str, Field], err: _Collector, *,
                 tables: tuple[str, ...] = (), partial: bool = False) -> dict | None:
    """Check a table against ``fields``; unknown keys are errors.

    Keys in ``tables`` are allowed but left to the caller (returned raw under
    the same key).  ``partial``: required keys may be missing (overrides of a
    preset).  Returns the converted values (defaults filled, None if absent)
    or None if ``table`` is not a table.
    """
    if not isinstance(table, dict):
        err.add(path, table, f"must be a table, not {_type_name(table)}")
        return None
    allowed = tuple(fields) + tables
    out: dict[str, Any] = {}
    suggested: set[str] = set()
    for key, value in table.items():
        kpath = f"{path}.{key}" if path else key
        if key in tables:
            out[key] = value
        elif key in fields:
            checked = _check_value(kpath, value, fields[key], err)
            out[key] = checked
        else:
            close = difflib.get_close_matches(key, [k for k in allowed if k not in table],
                                              n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            suggested.update(close)
            err.suggested.update(f"{path}.{c}" if path else c for c in close)
            err.add(kpath, _NOVALUE, f"unknown key{hint}; allowed keys: " + ", ".join(allowed))
    for key, fld in fields.items():
        if key not in out:
            if key in suggested:  # reported as a misspelling already: one message
                out[key] = _BAD
            elif fld.required and not partial:
                err.add(f"{path}.{key}" if path else key, _NOVALUE,
                        f"missing (required: {fld.allowed()})")
                out[key] = _BAD
            else:
                out[key] = fld.default
    return out


def _ok(values: dict | None) -> bool:
    return values is not None and not any(v is _BAD for v in values.values())


def _physics_error(path: str, exc: Exception, err: _Collector) -> None:
    """Record the ValueError of a railvib constructor under the scenario path."""
    msg = str(exc)
    m = re.match(r"^([A-Za-z_][\w.]*) = ", msg)
    if m:  # "cs = 300.0: must be ..." -> "ground.layers[0].cs = 300.0: must be ..."
        err.errors.append(f"{path}.{msg}")
    else:
        err.errors.append(f"{path}: {msg}")


# ---------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------


def _train(raw, err: _Collector) -> TrainSpec | None:
    vals = _check_table("train", raw, TRAIN_FIELDS, err, tables=TRAIN_TABLES)
    if vals is None:
        return None
    cars_raw = vals.pop("cars", None)
    cars = None
    if vals["preset"] is None and cars_raw is None:
        if err.suggested & {"train.preset", "train.cars"}:
            return None  # a misspelt preset / cars key: reported already
        err.add("train", _NOVALUE, "give either preset (one of "
                + ", ".join(map(repr, TRAIN_PRESETS)) + ") or a list of cars ([[train.cars]])")
        return None
    if vals["preset"] is not None and cars_raw is not None:
        err.add("train.cars", _NOVALUE, "give either train.preset or train.cars, not both")
        return None
    if cars_raw is not None:
        if not isinstance(cars_raw, list) or not cars_raw:
            err.add("train.cars", cars_raw, "must be a non-empty list of car tables ([[train.cars]])")
            return None
        cars = []
        for i, car in enumerate(cars_raw):
            cv = _check_table(f"train.cars[{i}]", _not_car_keys(f"train.cars[{i}]", car, err),
                              CAR_FIELDS, err)
            if _ok(cv) and _car_is_buildable(f"train.cars[{i}]", cv, err):
                cars.append(CarSpec(**cv))
        if len(cars) != len(cars_raw):
            return None
        cars = tuple(cars)
    if not _ok(vals):
        return None
    return TrainSpec(speed=vals["speed"], preset=vals["preset"], cars=cars)


def _not_car_keys(path: str, car, err: _Collector):
    """The car table without the keys that name a quantity the table calls
    otherwise (railvib.vehicle.CAR_KEYS_NAMED_OTHERWISE), each reported with
    the key to give instead."""
    if not isinstance(car, dict):
        return car
    for key in sorted(set(car) & set(CAR_KEYS_NAMED_OTHERWISE)):
        err.add(f"{path}.{key}", _NOVALUE, "unknown key" + car_key_hint(key, CAR_FIELDS))
    return {k: val for k, val in car.items() if k not in CAR_KEYS_NAMED_OTHERWISE}


def _car_is_buildable(path: str, values: dict, err: _Collector) -> bool:
    """Whether the checked values of a car table make a railvib.vehicle.Car
    (the relations between keys: the wheelbase in the length, a bump stop given
    whole); the reason is recorded under the car's key path if not."""
    try:
        car_from_table(values)
    except ValueError as exc:
        _physics_error(path, exc, err)
        return False
    return True


_TRACK_COMPONENTS = {"rail": (RAIL_FIELDS, RailSpec), "pad": (PAD_FIELDS, PadSpec),
                     "sleeper": (SLEEPER_FIELDS, SleeperSpec),
                     "support": (SUPPORT_FIELDS, SupportSpec)}


def _track(raw, track_length, err: _Collector) -> TrackSpec | None:
    if raw is None:
        raw = {}
    vals = _check_table("track", raw, TRACK_FIELDS, err, tables=TRACK_TABLES)
    if vals is None:
        return None
    ok = _ok(vals)
    components = [name for name in _TRACK_COMPONENTS if name in raw]
    if "preset" not in raw and not components:
        vals["preset"] = "convurt"  # the default track
    preset = vals["preset"]
    defined_from_scratch = "preset" not in raw and bool(components)
    if defined_from_scratch:
        missing = [f"[track.{n}]" for n in _TRACK_COMPONENTS if n not in raw]
        if vals["sleeper_spacing"] is None:
            missing.append("sleeper_spacing")
        if missing:
            err.add("track", _NOVALUE, "without track.preset the track needs [track.rail], "
                    "[track.pad], [track.sleeper], [track.support] and sleeper_spacing; missing: "
                    + ", ".join(missing) + " (or set preset = "
                    + " or ".join(map(repr, TRACK_PRESETS)) + " and override its values)")
            ok = False
    comps: dict[str, Any] = {}
    for name, (fields, cls) in _TRACK_COMPONENTS.items():
        table = vals.pop(name, None)
        if table is None:
            comps[name] = None
            continue
        cv = _check_table(f"track.{name}", table, fields, err, partial=not defined_from_scratch)
        if not _ok(cv):
            ok = False
            continue
        comps[name] = cls(**{k: cv[k] for k in fields})
    joint_raw = vals.pop("joint", False)
    joint = None
    if isinstance(joint_raw, bool):
        if joint_raw:
            joint = _joint({}, track_length, err)
            ok = ok and joint is not None
    elif isinstance(joint_raw, dict):
        joint = _joint(joint_raw, track_length, err)
        ok = ok and joint is not None
    else:
        err.add("track.joint", joint_raw, f"must be true, false or a table [track.joint] "
                f"(keys {', '.join(JOINT_FIELDS)}), not {_type_name(joint_raw)}")
        ok = False
    if not ok:
        return None
    spec = TrackSpec(preset=preset, sleeper_spacing=vals["sleeper_spacing"], rails=vals["rails"],
                     joint=joint, **comps)
    try:  # the physical checks of railvib.track
        _build_track(spec)
    except ValueError as exc:
        _physics_error("track", exc, err)
        return None
    return spec


#: Misspelt keys ("did you mean") after which a missing track length is no news.
_TRACK_LENGTH_KEYS = frozenset({"analysis", "analysis.track_length"})


def _joint(raw, track_length, err: _Collector) -> JointSpec | None:
    vals = _check_table("track.joint", raw, JOINT_FIELDS, err)
    if not _ok(vals):
        return None
    if vals["position"] is None:
        if track_length is None:
            if err.suggested & _TRACK_LENGTH_KEYS:
                return None  # a misspelt analysis section or track_length: reported already
            err.add("track.joint.position", _NOVALUE,
                    "missing: give the joint position (m), or analysis.track_length so that the "
                    "joint goes in the middle of the track")
            return None
        vals["position"] = 0.5 * track_length
    spec = JointSpec(**vals)
    try:
        _build_joint(spec)
    except ValueError as exc:
        _physics_error("track.joint", exc, err)
        return None
    return spec


def _roughness(raw, err: _Collector) -> RoughnessSpec | None:
    if raw is None:
        raw = {"preset": "none"}
    vals = _check_table("roughness", raw, ROUGHNESS_FIELDS, err)
    if not _ok(vals):
        return None
    table = vals["wavelength"] is not None or vals["level"] is not None
    if table and "preset" in raw:
        err.add("roughness", _NOVALUE, "give either roughness.preset or a table "
                "(roughness.wavelength and roughness.level), not both")
        return None
    if table:
        vals["preset"] = None
        for key in ("wavelength", "level"):
            if vals[key] is None:
                err.add(f"roughness.{key}", _NOVALUE,
                        "missing: a roughness table needs both wavelength (m) and level (dB re 1 um)")
                return None
        if len(vals["wavelength"]) != len(vals["level"]):
            err.add("roughness.level", vals["level"],
                    f"must have as many values as roughness.wavelength ({len(vals['wavelength'])})")
            return None
    else:
        if vals["preset"] is None:
            vals["preset"] = "none"
        if vals["name"] is not None:
            err.add("roughness.name", vals["name"], "only for a roughness table")
            return None
        if vals["preset"] == "none":
            for key in ("seed", "min_wavelength", "max_wavelength"):
                if vals[key] is not None:
                    err.add(f"roughness.{key}", vals[key], "has no effect with preset = 'none' "
                            "(a smooth rail): remove it or choose a roughness")
                    return None
    spec = RoughnessSpec(**vals)
    try:
        _build_roughness(spec)
    except ValueError as exc:
        _physics_error("roughness", exc, err)
        return None
    return spec


def _ground(raw, err: _Collector) -> GroundSpec | None:
    vals = _check_table("ground", raw, GROUND_FIELDS, err, tables=GROUND_TABLES)
    if vals is None:
        return None
    layers_raw = vals.pop("layers", None)
    ok = _ok(vals)
    preset = vals["preset"]
    if preset is not None:
        names = _ground_preset_names()
        if preset not in names:
            err.add("ground.preset", preset, "must be one of " + ", ".join(map(repr, names))
                    + _suggest(preset, names))
            ok = False
        elif preset == "london_clay" and vals["upper_layer_thickness"] is None:
            err.add("ground.upper_layer_thickness", _NOVALUE,
                    "missing: the 'london_clay' preset needs the upper-layer thickness (m), which "
                    "the thesis does not give")
            ok = False
    if vals["upper_layer_thickness"] is not None and preset != "london_clay":
        err.add("ground.upper_layer_thickness", vals["upper_layer_thickness"],
                "only for ground.preset = 'london_clay'")
        ok = False
    for key in ("element_length", "width"):
        if vals[key] is not None and vals["model"] != "bem25d":
            err.add(f"ground.{key}", vals[key], f"only for ground.model = 'bem25d' (here "
                    f"{vals['model']!r})")
            ok = False
    if (preset is None) == (layers_raw is None):
        if err.suggested & {"ground.preset", "ground.layers"}:
            pass  # a misspelt preset / layers key: reported already
        elif preset is None and "preset" not in raw:
            err.add("ground", _NOVALUE, "give either preset (one of "
                    + ", ".join(map(repr, _ground_preset_names()))
                    + ") or layers = [{thickness, cp, cs, rho, loss_factor}, ...]")
        elif preset is not None:
            err.add("ground.layers", _NOVALUE, "give either ground.preset or ground.layers, not both")
        return None
    layers = None
    if layers_raw is not None:
        if not isinstance(layers_raw, list) or not layers_raw:
            err.add("ground.layers", layers_raw,
                    "must be a non-empty list of tables {thickness, cp, cs, rho, loss_factor}")
            return None
        layers = []
        n = len(layers_raw)
        for i, layer in enumerate(layers_raw):
            path = f"ground.layers[{i}]"
            lv = _check_table(path, layer, LAYER_FIELDS, err)
            if not _ok(lv):
                ok = False
                continue
            last = i == n - 1
            if last and lv["thickness"] is not None:
                err.add(f"{path}.thickness", lv["thickness"], "the last layer is the half-space: "
                        "omit its thickness")
                ok = False
                continue
            if not last and lv["thickness"] is None:
                err.add(f"{path}.thickness", _NOVALUE, "missing (required for every layer but "
                        "the last, the half-space: a number > 0 in m)")
                ok = False
                continue
            spec = LayerSpec(**lv)
            try:
                _build_layer(spec)
            except ValueError as exc:
                _physics_error(path, exc, err)
                ok = False
                continue
            layers.append(spec)
        layers = tuple(layers)
    if not ok:
        return None
    return GroundSpec(model=vals["model"], preset=preset,
                      upper_layer_thickness=vals["upper_layer_thickness"], layers=layers,
                      element_length=vals["element_length"], width=vals["width"])


def _receivers(raw, track_length, err: _Collector) -> tuple[ReceiverSpec, ...] | None:
    def middle(path):
        if track_length is None:
            if err.suggested & _TRACK_LENGTH_KEYS:
                return None  # a misspelt analysis section or track_length: reported already
            err.add(path, _NOVALUE, "missing: give x (m along the track), or "
                    "analysis.track_length so that the receiver lies at the middle of the track")
            return None
        return 0.5 * track_length

    out = []
    if isinstance(raw, dict):
        vals = _check_table("receivers", raw, RECEIVER_SET_FIELDS, err)
        if not _ok(vals):
            return None
        x = vals["x"] if vals["x"] is not None else middle("receivers.x")
        if x is None:
            return None
        for d in vals["distances"]:
            out.append(ReceiverSpec(name=f"y={d:g} m", x=x, y=d))
    elif isinstance(raw, list):
        if not raw:
            err.add("receivers", raw, "must not be empty")
            return None
        ok = True
        for i, point in enumerate(raw):
            path = f"receivers[{i}]"
            pv = _check_table(path, point, RECEIVER_POINT_FIELDS, err)
            if not _ok(pv):
                ok = False
                continue
            x = pv["x"] if pv["x"] is not None else middle(f"{path}.x")
            if x is None:
                ok = False
                continue
            name = pv["name"] if pv["name"] is not None else f"R{i + 1}"
            out.append(ReceiverSpec(name=name, x=x, y=pv["y"]))
        if not ok:
            return None
    else:
        err.add("receivers", raw, "must be a table {distances = [...]} or a list of points "
                f"[[receivers]] with x, y, name; not {_type_name(raw)}")
        return None
    names = [r.name for r in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        err.add("receivers", _NOVALUE, "receiver names must be unique; repeated: "
                + ", ".join(map(repr, dup)))
        return None
    return tuple(out)


def _analysis(raw, err: _Collector) -> AnalysisSpec | None:
    if raw is None:
        raw = {}
    fields = dict(ANALYSIS_FIELDS)
    factor = raw.get("iso2631_multiplying_factor") if isinstance(raw, dict) else None
    if isinstance(factor, str):
        fields["iso2631_multiplying_factor"] = _choice(_ISO2631_FACTOR_NAMES)
    vals = _check_table("analysis", raw, fields, err)
    if not _ok(vals):
        return None
    ok = True
    if not vals["fmin"] < vals["fmax"]:
        err.add("analysis.fmax", vals["fmax"], f"must be > analysis.fmin = {vals['fmin']:g} Hz")
        ok = False
    if vals["dt"] is not None and vals["fmax"] > 0.5 / vals["dt"] * (1 + 1e-12):
        err.add("analysis.dt", vals["dt"], f"must be <= 1 / (2 fmax) = {0.5 / vals['fmax']:g} s "
                f"for fmax = {vals['fmax']:g} Hz")
        ok = False
    if ok:
        from railvib import spectra

        try:
            top = float(spectra.third_octave_bands(vals["fmin"], vals["fmax"]).upper[-1])
        except ValueError:
            err.add("analysis.fmin", vals["fmin"], f"no third-octave band has its nominal centre between "
                    f"analysis.fmin and analysis.fmax = {vals['fmax']:g} Hz: widen the range")
            return None
        if vals["dt"] is not None and top > 0.5 / vals["dt"] * (1 + 1e-12):
            err.add("analysis.dt", vals["dt"], f"must be <= 1 / (2 f_top) = {0.5 / top:.4g} s: the top "
                    f"third-octave band (analysis.fmax = {vals['fmax']:g} Hz) reaches f_top = "
                    f"{top:.4g} Hz, above the Nyquist frequency 1 / (2 dt) = {0.5 / vals['dt']:.4g} Hz")
            ok = False
    crit = vals["criteria"]
    if len(set(crit)) != len(crit):
        twice = sorted({c for c in crit if crit.count(c) > 1})
        err.add("analysis.criteria", crit, "lists " + ", ".join(map(repr, twice)) + " twice")
        ok = False
    if not ok:
        return None
    return AnalysisSpec(**vals)


def _outputs(raw, err: _Collector) -> OutputSpec | None:
    vals = _check_table("outputs", {} if raw is None else raw, OUTPUT_FIELDS, err)
    return OutputSpec(**vals) if _ok(vals) else None


# ---------------------------------------------------------------------------
# Run size and memory, from the inputs alone (checked before any work)
# ---------------------------------------------------------------------------

#: Bytes per stored value: float64 and complex128.
_F8, _C16 = 8, 16
#: Peak bytes per (frequency, receiver, sleeper) of the ground mobilities: the
#: complex Y and the receptance it is made from, or, when the ground is interpolated
#: from a coarser grid, the log-magnitude and phase columns and their complex
#: exponential (railvib.hybrid.ground_mobilities; measured about 60 B on soft_regular).
_GROUND_BYTES_EXACT, _GROUND_BYTES_INTERPOLATED = 2 * _C16, 4 * _C16
#: Peak bytes per sample of the synthesis of a roughness profile (positions, values,
#: harmonics and the inverse FFT; measured: 184 B on 10 km of the ORE spectrum).
_PROFILE_BYTES_PER_SAMPLE = 23 * _F8
#: Python, numpy, scipy, matplotlib and the extension loaded, before any array, bytes
#: (measured: 117 MB).
_BASE_BYTES = 120e6


@dataclass(frozen=True)
class RunSize:
    """The sizes of a scenario run that set its memory and its frequency grid.

    From the inputs alone, with the defaults of :func:`railvib.timedomain.simulate`
    and :func:`railvib.hybrid.receiver_response` (see :func:`memory_estimate`).
    """

    dt: float                    #: time step, s
    speed: float                 #: train speed, m/s
    duration: float              #: simulated time, s
    track_length: float          #: rail length, m (whole sleeper spacings)
    sleeper_spacing: float       #: m
    n_steps: int                 #: time steps
    n_sleepers: int              #: simulated sleepers
    n_track_dofs: int            #: FE dofs of the track
    n_channels: int              #: float64 channels recorded per time step (the time included)
    records_bytes: float         #: the recorded histories (railvib.timedomain estimate), bytes
    fe_track_bytes: float        #: the FE track and its time-stepping matrices (the same), bytes
    profile_samples: int         #: samples of the rail profile
    n_loaded: int                #: sleepers that load the ground (with force copies)
    loaded_extent: tuple[float, float]  #: x of the first and last loaded sleeper, m
    n_coupled: int               #: samples of the coupled force record (copies, zero padding)
    n_fft: int                   #: FFT length of the coupling
    n_receivers: int
    n_frequencies: int           #: FFT bins inside the analysis bands
    n_ground_frequencies: int    #: frequencies at which the ground is evaluated

    @property
    def bin_spacing(self) -> float:
        """Frequency spacing of the force and receiver spectra, Hz."""
        return 1.0 / (self.n_fft * self.dt)


def _valid_block(s: Scenario, train, length: float, duration: float, spacing: float):
    """(first, last) sleeper index of the pass-by's valid sleepers (railvib.timedomain), or None."""
    from railvib.timedomain import DEFAULT_MARGIN, INFLUENCE_LENGTH, STARTUP_TIME

    speed = s.train.speed
    lo = max(DEFAULT_MARGIN, DEFAULT_MARGIN + train.axle_span + speed * STARTUP_TIME + INFLUENCE_LENGTH)
    hi = min(length - DEFAULT_MARGIN, DEFAULT_MARGIN + speed * duration - INFLUENCE_LENGTH)
    first, last = math.ceil(lo / spacing - 1e-9), math.floor(hi / spacing + 1e-9)
    return (first, last) if last >= first else None


def _profile_samples(s: Scenario, length: float) -> int:
    """Samples of the rail profile of railvib.timedomain.simulate: 1/8 of the shortest
    roughness wavelength (at most 5 mm), or 1/200 of a joint's dip, over the rail."""
    roughness = _build_roughness(s.roughness)
    spacings = []
    if roughness is not None:
        spacings.append(min(0.005, float(roughness.wavelength.min()) / 10.0 ** (1 / 20) / 8.0))
    elif s.track.joint is not None:
        spacings.append(min(0.005, s.track.joint.dip_length / 200.0))
    return int(length / spacings[0]) + 3 if spacings else 0


def _run_size(s: Scenario, train, track) -> RunSize:
    """The :class:`RunSize` of a validated scenario with its built train and track."""
    from railvib import spectra
    from railvib.hybrid import GROUND_EXACT_MAX_FREQUENCIES, GROUND_MAX_FREQUENCY_STEP
    from railvib.timedomain import DEFAULT_DT, _buffer_memory, _pass_by_size

    a = s.analysis
    dt = DEFAULT_DT if a.dt is None else a.dt
    spacing = track.sleeper_spacing
    pass_by = _pass_by_size(s.train.speed, train.axle_span, spacing, dt, a.duration, a.track_length)
    length, duration = pass_by.rail_length, pass_by.duration
    n_steps = max(pass_by.n_steps, 1)
    n_sleepers = int(round(length / spacing)) + 1
    # simulate's buffers: every step recorded, one rail output, rail elements of half a spacing
    buffers = _buffer_memory(train, track, length, 0.5 * spacing, n_steps, 1, 1, s.track.joint is not None)
    profile = _profile_samples(s, length)
    # The coupled record: the simulated one, or the valid block and its copies.
    n_record = n_steps + 1
    n_loaded, extent = n_sleepers, (0.0, length)
    copies = a.force_copies_before + a.force_copies_after
    if copies and s.train.speed > 0.0:
        block = _valid_block(s, train, length, duration, spacing)
        if block is not None:
            n_block = block[1] - block[0] + 1
            block_length = n_block * spacing
            delay_steps = block_length / s.train.speed / dt
            n_record += sum(math.ceil(c * delay_steps - 1e-9)
                            for c in (a.force_copies_before, a.force_copies_after))
            n_loaded = n_block * (1 + copies)
            extent = (block[0] * spacing - a.force_copies_before * block_length,
                      block[1] * spacing + a.force_copies_after * block_length)
    n_coupled = n_record
    if a.record_duration is not None and a.record_duration > n_record * dt:
        n_coupled = int(round(a.record_duration / dt))
    n_fft = 1 << math.ceil(math.log2(2 * n_coupled))
    bands = spectra.third_octave_bands(a.fmin, a.fmax)
    df = 1.0 / (n_fft * dt)
    f_lo, f_hi = float(bands.lower[0]), min(float(bands.upper[-1]), 0.5 / dt)
    n_freq = max(math.floor(f_hi / df) - math.ceil(f_lo / df) + 1, 0)
    n_ground = n_freq
    cs_min = min(layer.cs for layer in _layered_ground(s.ground).layers)
    if s.ground.model in AXISYMMETRIC_MODELS and n_freq > GROUND_EXACT_MAX_FREQUENCIES:
        far = max(math.hypot(max(abs(r.x - extent[0]), abs(r.x - extent[1])), r.y) for r in s.receivers)
        step = min(GROUND_MAX_FREQUENCY_STEP, 0.2 * 0.9 * cs_min / max(far, 1e-9))
        n_ground = min(n_freq, math.ceil((f_hi - f_lo) / step) + 1)
    return RunSize(dt=dt, speed=s.train.speed, duration=duration, track_length=length,
                   sleeper_spacing=spacing, n_steps=n_steps,
                   n_sleepers=n_sleepers, n_track_dofs=buffers["n_dofs"],
                   n_channels=buffers["n_channels"] + 1, records_bytes=buffers["records"],
                   fe_track_bytes=buffers["track"], profile_samples=profile, n_loaded=n_loaded,
                   loaded_extent=extent, n_coupled=n_coupled, n_fft=n_fft,
                   n_receivers=len(s.receivers), n_frequencies=n_freq, n_ground_frequencies=n_ground)


@dataclass(frozen=True)
class MemoryStage:
    """The estimated memory of one part of a run, bytes: ``held`` (arrays kept to the end
    of the run) and ``transient`` (work arrays freed within the stage), and ``what``
    (the arrays in words)."""

    name: str
    held: float
    transient: float
    what: str

    @property
    def bytes(self) -> float:
        return self.held + self.transient


def time_domain_memory(size: RunSize) -> MemoryStage:
    """The time-domain records (every channel, every step: the pass-by), the FE track and
    the rail profile."""
    n_rec = size.n_steps + 1
    records, fe = size.records_bytes, size.fe_track_bytes
    profile = size.profile_samples * _PROFILE_BYTES_PER_SAMPLE
    what = (f"records of {n_rec} time steps x {size.n_channels} channels ({records / 1e9:.3g} GB), "
            f"FE track of {size.n_track_dofs} dofs ({fe / 1e9:.3g} GB)"
            + (f", rail profile of {size.profile_samples} samples ({profile / 1e9:.3g} GB)" if profile else ""))
    return MemoryStage("time domain", records, fe + profile, what)


def coupling_memory(size: RunSize) -> MemoryStage:
    """The sleeper forces prepared for the coupling (copies, zero padding), their spectra and
    the receiver spectra and histories; transient: the FFT's zero-padded copy of its input
    (only the copied samples take memory: the padding stays untouched zero pages)."""
    n_l, n = size.n_loaded, size.n_coupled
    half = size.n_fft // 2 + 1
    padded = n_l * n * _F8
    spectra = n_l * half * _C16
    selected = n_l * size.n_frequencies * _C16
    receivers = size.n_receivers * (half * _C16 + size.n_fft * 2 * _F8)
    held = padded + spectra + selected + receivers
    what = (f"{n_l} sleeper force records of {n} samples and their spectra of {size.n_fft} points "
            f"({(held + padded) / 1e9:.3g} GB)")
    return MemoryStage("coupling", held, padded, what)


def ground_memory(size: RunSize) -> MemoryStage:
    """The ground transfer mobilities (receiver, loaded sleeper, frequency), complex; transient:
    their evaluation and, on a coarser frequency grid, the interpolation of log-magnitude
    and phase."""
    n = size.n_receivers * size.n_loaded
    held = n * size.n_frequencies * _C16
    interpolated = size.n_ground_frequencies < size.n_frequencies
    per = _GROUND_BYTES_INTERPOLATED if interpolated else _GROUND_BYTES_EXACT
    transient = n * (size.n_frequencies * (per - _C16) + size.n_ground_frequencies * _C16)
    what = (f"mobilities of {size.n_receivers} receivers x {size.n_loaded} sleepers x "
            f"{size.n_frequencies} frequencies ({(held + transient) / 1e9:.3g} GB)")
    return MemoryStage("ground", held, transient, what)


def memory_estimate(size: RunSize) -> tuple[float, tuple[MemoryStage, ...]]:
    """Peak memory of a run, bytes, and its stages.  What a stage holds stays alive to the
    end (the pass-by through the coupling, the spectra through the ground evaluation), so
    the peak is the interpreter and libraries, everything held, and the largest work array."""
    stages = (time_domain_memory(size), coupling_memory(size), ground_memory(size))
    return (_BASE_BYTES + sum(st.held for st in stages) + max(st.transient for st in stages),
            stages)


def _memory_driver(s: Scenario, size: RunSize) -> tuple[str, Any, str]:
    """The scenario key that makes a run big (its value, and what to change): the input furthest
    above a thesis pass-by (about 10 s in steps of 1e-4 s, 160 sleepers, 4 receivers)."""
    a = s.analysis
    padded = size.n_coupled > size.n_steps + 1
    copies = a.force_copies_before + a.force_copies_after
    factors = {
        "duration": size.duration / 10.0,
        "analysis.dt": 1e-4 / size.dt,
        "analysis.record_duration": size.n_coupled * size.dt / 25.0 if padded else 0.0,
        "space": size.n_sleepers / 300.0,
        "copies": (1 + copies) / 10.0,
        "receivers": size.n_receivers / 10.0,
    }
    which = max(factors, key=factors.get)
    if which == "duration":
        if a.duration is not None:
            return "analysis.duration", a.duration, "a shorter analysis.duration"
        if a.track_length is not None and a.track_length / 160.0 > 13.9 / max(s.train.speed, 1e-300):
            return "analysis.track_length", a.track_length, ("a shorter analysis.track_length (the train "
                                                             "runs the whole track at train.speed)")
        return "train.speed", s.train.speed, ("give a short analysis.duration (by default the train runs "
                                               "the whole analysis.track_length at train.speed)")
    if which == "analysis.dt":
        return "analysis.dt", size.dt, "a larger analysis.dt (fewer time steps)"
    if which == "analysis.record_duration":
        return "analysis.record_duration", a.record_duration, "a shorter analysis.record_duration"
    if which == "copies":
        return ("analysis.force_copies_before", a.force_copies_before,
                "fewer analysis.force_copies_before / force_copies_after")
    if which == "receivers":
        return "receivers", _NOVALUE, f"fewer receivers (here {size.n_receivers})"
    if size.sleeper_spacing < 0.3:
        return "track.sleeper_spacing", size.sleeper_spacing, "a larger track.sleeper_spacing (fewer sleepers)"
    if a.track_length is not None:
        return "analysis.track_length", a.track_length, "a shorter analysis.track_length (fewer sleepers)"
    return ("analysis.track_length", _NOVALUE,
            f"give analysis.track_length (not given, the track is made {size.track_length / 1e3:.4g} km "
            f"long to hold the distance travelled in {size.duration:g} s) or a shorter analysis.duration")


def available_memory() -> tuple[float | None, str]:
    """Memory a run can still allocate, bytes, and where the number comes from
    (:func:`railvib._memory.available_memory_and_source`: ``MemAvailable``, lowered
    to the cgroup limit in a container; ``(None, ...)`` when the system does not tell)."""
    from railvib import _memory

    return _memory.available_memory_and_source()


def _check_memory(s: Scenario, size: RunSize, err: _Collector) -> None:
    """Refuse a run whose estimated peak memory exceeds what the machine has free."""
    available, source = available_memory()
    if available is None:
        return
    total, stages = memory_estimate(size)
    if total <= available:
        return
    key, value, advice = _memory_driver(s, size)
    parts = "; ".join(f"{st.name}: {st.what}" for st in stages if st.bytes >= 0.01 * total)
    long_track = ""
    if s.analysis.track_length is None and size.track_length > 1e3 and key != "analysis.track_length":
        long_track = (f" (analysis.track_length not given: the track is made "
                      f"{size.track_length / 1e3:.4g} km long to hold the run)")
    err.add(key, value, f"the run would need about {total / 1e9:.3g} GB of memory{long_track}, more than "
            f"the {available / 1e9:.3g} GB available ({source}): {parts}; make it smaller: {advice}")


def _check_band_bins(s: Scenario, size: RunSize, err: _Collector) -> None:
    """Every third-octave band needs at least one FFT bin of the coupled record (else its level is
    -inf or an interpolation across an empty band)."""
    from railvib import spectra

    import numpy as np

    bands = spectra.third_octave_bands(s.analysis.fmin, s.analysis.fmax)
    df = size.bin_spacing
    n_bins = np.floor(bands.upper / df) - np.ceil(bands.lower / df) + 1
    empty = np.nonzero(n_bins < 1)[0]
    if empty.size == 0:
        return
    nominal = bands.nominal
    ok_from = int(empty[-1]) + 1
    record = size.n_coupled * size.dt
    width = float(np.min((bands.upper - bands.lower)[empty]))
    needed = 1.0 / (2.0 * width)  # n_fft >= 2 n samples: bins at most 1 / (2 T) apart
    first = int(empty[0])
    bands_text = ", ".join(f"{nominal[i]:g} Hz" for i in empty[:6]) + (" ..." if empty.size > 6 else "")
    if size.n_coupled > size.n_steps + 1:
        where = "analysis.record_duration"
    elif s.analysis.duration is not None:
        where = "the simulated analysis.duration"
    else:
        where = "the simulated pass-by: the train's run over the track at train.speed"
    fix = [f"set analysis.record_duration >= {math.ceil(needed * 10) / 10:g} s (zero padding "
           "refines the bins)"]
    if ok_from < bands.centre.size:
        fix.insert(0, f"raise analysis.fmin to {nominal[ok_from]:g} Hz")
    err.add("analysis.fmin", s.analysis.fmin,
            f"the third-octave band(s) {bands_text} ({bands.lower[first]:.3g}-{bands.upper[first]:.3g} Hz "
            f"the lowest) contain no frequency bin of the record: its spectra have bins "
            f"{df:.3g} Hz apart (1 / (n_fft dt), n_fft = {size.n_fft}, a {record:.4g} s record from "
            f"{where}); " + " or ".join(fix))


def _check_receivers_on_track(s: Scenario, size: RunSize, one_set: bool, err: _Collector) -> None:
    """A receiver beyond the loaded sleepers sees the end of a finite track, not a line.
    ``one_set``: the receivers are one ``receivers = {distances, x}`` table."""
    lo, hi = size.loaded_extent
    for i, r in enumerate(s.receivers):
        if lo - 1e-9 <= r.x <= hi + 1e-9:
            continue
        path = "receivers.x" if one_set else f"receivers[{i}].x"
        err.add(path, r.x, f"receiver {r.name!r} lies beyond the sleepers that load the ground "
                f"(x from {lo:.4g} to {hi:.4g} m along the {size.track_length:.4g} m track): it would "
                "see the end of a finite track; move it within that range or lengthen "
                "analysis.track_length (or add analysis.force_copies_before / _after)")
        if one_set:
            return


def _lowest_surface_wave_speed(spec: GroundSpec) -> tuple[float, str]:
    """The slowest Rayleigh-wave speed of the layers, m/s, and which layer.

    On a half-space it is the Rayleigh speed; on a layered ground the fundamental
    surface wave is dispersive, its phase speed running between the Rayleigh
    speeds of the top layer (short waves) and of the half-space (long waves), so
    the slowest layer's Rayleigh speed bounds the speed at which the train
    outruns the surface waves in some band.
    """
    import numpy as np

    from railvib.ground import rayleigh_speed

    layers = _layered_ground(spec).layers
    speeds = [rayleigh_speed(layer.cp, layer.cs) for layer in layers]
    i = int(np.argmin(speeds))
    which = "the half-space" if len(layers) == 1 else (
        f"layer {i}" + (" (the half-space)" if i == len(layers) - 1 else ""))
    return float(speeds[i]), which


#: Fraction of the lowest surface-wave speed from which a warning is given.
RAYLEIGH_WARNING_FRACTION = 0.7


def _check_speed_regime(s: Scenario, err: _Collector) -> None:
    """Refuse a train at or above the ground's surface-wave speed; warn when close.

    The hybrid method couples a track on rigid supports with the ground only
    through the sleeper forces: the track does not feel the ground's dynamics.
    Near and above the Rayleigh speed (the "critical speed") the track-ground
    interaction dominates (a Mach cone of surface waves, large track
    deflections) and the decoupled result would be silently wrong.
    """
    import warnings

    speed = s.train.speed
    c_r, which = _lowest_surface_wave_speed(s.ground)
    if speed >= c_r:
        err.add("train.speed", speed, f"must be below the ground's Rayleigh-wave speed {c_r:.4g} m/s "
                f"({which}, ground): at or above it the train outruns the surface waves (the "
                "critical-speed regime), where the track-ground interaction that the hybrid method "
                "leaves out dominates")
    elif speed >= RAYLEIGH_WARNING_FRACTION * c_r:
        warnings.warn(f"train.speed = {speed:g} m/s is {speed / c_r:.0%} of the ground's Rayleigh-wave "
                      f"speed {c_r:.4g} m/s ({which}): close to the critical speed the track-ground "
                      "interaction, which the hybrid method leaves out, amplifies the response; "
                      "treat the levels as a lower bound", UserWarning, stacklevel=5)


#: Time steps per period of the highest frequency the time-domain engine must follow
#: (its default ``min_steps_per_period``).
_STEPS_PER_PERIOD = 10.0


def _time_step_limit(s: Scenario, train, track) -> tuple[float, float, str]:
    """(largest dt s, the frequency Hz that sets it, which): the time-domain engine's rule of
    _STEPS_PER_PERIOD steps per period of the larger of analysis.fmax, the wheel mass on its
    linearised Hertz contact spring and the wheel modes (railvib.timedomain.simulate)."""
    import numpy as np

    from railvib.timedomain import contact_table

    table = contact_table(train.cars[0].wheelset.radius)
    c_h = float(table.c_h[0, int(np.argmin(np.abs(table.offsets)))]) * math.cos(
        float(table.contact_angle.flat[0])) ** 2.5
    loads = train.static_wheelset_loads / track.rails
    masses = np.array([ws.mass for ws in train.wheelsets]) / track.rails
    f_contact = float(np.max(np.sqrt(1.5 * c_h ** (2.0 / 3.0) * loads ** (1.0 / 3.0) / masses))) / (2 * math.pi)
    f_modes = max((m.natural_frequency for c in train.cars for m in c.wheelset.modes), default=0.0)
    candidates = [(s.analysis.fmax, "analysis.fmax"), (f_contact, "the wheel/contact resonance"),
                  (f_modes, "the highest wheel mode")]
    f, which = max(candidates)
    return 1.0 / (_STEPS_PER_PERIOD * f), f, which


def _check_run_inputs(s: Scenario, receiver_set: bool, err: _Collector) -> None:
    """The checks that need the whole scenario: the regime of the speed, the duration on the
    given track, the frequency bins of the record, the receivers' place, and the memory."""
    import warnings

    from railvib.timedomain import DEFAULT_MARGIN

    _check_speed_regime(s, err)
    try:
        train, track = _build_train(s.train), _build_track(s.track)
    except (ValueError, RuntimeError, NotImplementedError):
        return  # a train that cannot be built is reported by build()
    a, speed = s.analysis, s.train.speed
    if a.duration is not None and a.track_length is not None and speed > 0.0:
        # as railvib.timedomain.simulate: the rail in whole sleeper spacings
        rail = math.ceil(a.track_length / track.sleeper_spacing - 1e-9) * track.sleeper_spacing
        travel = rail - 2.0 * DEFAULT_MARGIN - train.axle_span
        if speed * a.duration > travel + 1e-9:
            err.add("analysis.duration", a.duration, f"the train would run off the "
                    f"{a.track_length:g} m track (analysis.track_length): at {speed:g} m/s it may travel "
                    f"{max(travel, 0):.4g} m ({DEFAULT_MARGIN:g} m from each rail end, "
                    f"{train.axle_span:.4g} m axle span), so at most {max(travel, 0) / speed:.4g} s; "
                    "shorten analysis.duration or lengthen analysis.track_length")
            return
    if a.track_length is not None and a.track_length < train.axle_span + 2.0 * DEFAULT_MARGIN:
        err.add("analysis.track_length", a.track_length, f"must be >= {train.axle_span + 2 * DEFAULT_MARGIN:.4g} m: "
                f"the train's axle span ({train.axle_span:.4g} m) plus {DEFAULT_MARGIN:g} m at each rail end")
        return
    if a.dt is not None:
        dt_max, f_check, which = _time_step_limit(s, train, track)
        if a.dt > dt_max * (1 + 1e-9):
            err.add("analysis.dt", a.dt, f"must be <= {dt_max:.4g} s for the time-domain integration: "
                    f"{_STEPS_PER_PERIOD:g} steps per period of {f_check:.4g} Hz ({which})")
            return
    size = _run_size(s, train, track)
    _check_memory(s, size, err)
    if err.errors:
        return
    copies = [k for k in ("force_copies_before", "force_copies_after") if getattr(a, k)]
    if copies and _valid_block(s, train, size.track_length, size.duration, size.sleeper_spacing) is None:
        err.add(f"analysis.{copies[0]}", getattr(a, copies[0]), "the pass-by has no valid sleepers to copy: "
                f"on the {size.track_length:.4g} m track every sleeper is too near a rail end or the "
                f"start of the run; lengthen analysis.track_length or set analysis.{copies[0]} = 0")
        return
    joint = s.track.joint
    if joint is not None and not 0.0 < joint.position < size.track_length:
        err.add("track.joint.position", joint.position, f"must lie on the rail, in (0, "
                f"{size.track_length:.4g}) m (the track of analysis.track_length)")
    _check_band_bins(s, size, err)
    _check_receivers_on_track(s, size, receiver_set, err)
    if speed == 0.0 and a.passage_normalisation and not err.errors:
        warnings.warn("train.speed = 0: a standing train has no passage time, so the levels are "
                      "averaged over the record T (analysis.passage_normalisation is left out)",
                      UserWarning, stacklevel=4)


def _validate(data: dict, default_name: str) -> Scenario:
    err = _Collector()
    tv = _check_table("", data, TOP_FIELDS, err, tables=SECTIONS)
    for sec in REQUIRED_SECTIONS:
        if sec not in data and sec not in err.suggested:
            example = {"train": "[train] with preset (e.g. 'test_3car') and speed (m/s)",
                       "ground": "[ground] with preset (e.g. 'soft') or layers",
                       "receivers": "receivers = {distances = [4, 6, 8, 10]} or [[receivers]] points"}
            err.add(sec, _NOVALUE, f"missing section (required: {example[sec]})")
    analysis = _analysis(data.get("analysis"), err)
    track_length = None
    if analysis is not None:
        track_length = analysis.track_length
    elif isinstance(data.get("analysis"), dict):
        tl = data["analysis"].get("track_length")
        track_length = float(tl) if _is_number(tl) and tl > 0 and math.isfinite(tl) else None
    train = _train(data["train"], err) if "train" in data else None
    track = _track(data.get("track"), track_length, err)
    roughness = _roughness(data.get("roughness"), err)
    ground = _ground(data["ground"], err) if "ground" in data else None
    receivers = _receivers(data["receivers"], track_length, err) if "receivers" in data else None
    outputs = _outputs(data.get("outputs"), err)
    if ground is not None and receivers is not None and analysis is not None and ground.model == "bem25d":
        _check_bem_mesh(ground, receivers, analysis, err)
    if ground is not None and receivers is not None and analysis is not None:
        if ground.model in AXISYMMETRIC_MODELS and analysis.disc_radius is None \
                and not err.suggested & {"analysis", "analysis.disc_radius"}:
            for i, r in enumerate(receivers):
                if r.y == 0.0:
                    err.add(f"receivers[{i}].y", r.y,
                            f"receiver {r.name!r} is on the track centre line, where the point "
                            f"loads of the axisymmetric ground model '{ground.model}' are singular: "
                            "move it off the centre line (y != 0) or set analysis.disc_radius (m)")
    if train is not None and analysis is not None and train.speed == 0.0:
        for key in ("force_copies_before", "force_copies_after"):
            if getattr(analysis, key):
                err.add(f"analysis.{key}", getattr(analysis, key),
                        "copies of the sleeper forces are delayed by the travel time, so they need "
                        f"train.speed > 0 (here 0 m/s): give a speed or set analysis.{key} = 0")
    scenario = None
    if not err.errors:
        scenario = Scenario(name=tv["name"] if tv["name"] is not None else default_name,
                            description=tv["description"], train=train, track=track,
                            roughness=roughness, ground=ground, receivers=receivers,
                            analysis=analysis, outputs=outputs)
        _check_run_inputs(scenario, isinstance(data["receivers"], dict), err)
    if err.errors:
        name = tv.get("name")  # a bad or misspelt name must not garble the header
        raise ScenarioError(err.errors, source=f"scenario {name if isinstance(name, str) and name else default_name!r}")
    return scenario


# ---------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------


def _parse(text: str, source: str) -> dict:
    if _toml is None:  # pragma: no cover - Python 3.10 without tomli
        raise ImportError("reading scenario files needs the TOML parser tomllib (Python >= 3.11) "
                          "or, on Python 3.10, the package tomli: pip install tomli")
    try:
        return _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise ScenarioError([f"not valid TOML: {exc}"], source=source) from None


def load_scenario(path_or_text, name: str | None = None) -> Scenario:
    """Read and validate a scenario.

    Parameters
    ----------
    path_or_text : str or os.PathLike
        A path to a ``.toml`` file, or the TOML text itself (a string with a
        newline or an ``=`` sign is taken as text).
    name : str, optional
        Name to use if the file has no ``name`` key (default: the file stem,
        or "scenario" for text).

    Raises
    ------
    ScenarioError
        With one message per problem (``.errors``).
    """
    if isinstance(path_or_text, str) and ("\n" in path_or_text or "=" in path_or_text):
        text, default = path_or_text, "scenario"
    else:
        path = Path(path_or_text)
        text, default = _read_scenario_file(path), path.stem
        default = name or default
        return _validate(_parse(text, f"scenario file {str(path)!r}"), default)
    default = name or default
    return _validate(_parse(text, f"scenario {default!r}"), default)


def _read_scenario_file(path: Path) -> str:
    """The text of a scenario file; errors name the path (OSError subclasses, or a
    ScenarioError for a file that is not UTF-8 text)."""
    import errno

    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "scenario path is a folder, not a TOML file", str(path))
    if not path.exists():
        raise FileNotFoundError(errno.ENOENT, "scenario file not found", str(path))
    data = path.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ScenarioError([f"not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column "
                             f"{column} cannot be decoded; save the file as UTF-8"],
                            source=f"scenario file {str(path)!r}") from None


def builtin_scenario_names() -> tuple[str, ...]:
    """Names of the scenarios shipped with railvib (sorted)."""
    folder = resources.files("railvib").joinpath(_BUILTIN_DIR)
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def builtin_scenario(name: str) -> Scenario:
    """A scenario shipped with railvib (see :func:`builtin_scenario_names`)."""
    names = builtin_scenario_names()
    if name not in names:
        raise ValueError(f"name = {name!r}: must be one of {', '.join(map(repr, names))}"
                         + _suggest(name, names))
    text = resources.files("railvib").joinpath(_BUILTIN_DIR, f"{name}.toml").read_text("utf-8")
    return _validate(_parse(text, f"scenario {name!r}"), name)


def list_presets() -> dict[str, tuple[str, ...]]:
    """Preset names by category (for ``railvib presets``)."""
    return {
        "trains": tuple(TRAIN_PRESETS),
        "tracks": tuple(TRACK_PRESETS),
        "grounds": _ground_preset_names(),
        "roughness": ROUGHNESS_PRESETS,
        "ground_models": GROUND_MODELS,
        "criteria": CRITERIA,
        "scenarios": builtin_scenario_names(),
    }


# ---------------------------------------------------------------------------
# Writing: to_dict and a small TOML writer
# ---------------------------------------------------------------------------


def _plain(value):
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if getattr(value, f.name) is not None}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _scenario_to_dict(s: Scenario) -> dict:
    out = {"name": s.name, "description": s.description}
    for sec in ("train", "track", "roughness", "ground", "analysis", "outputs"):
        out[sec] = _plain(getattr(s, sec))
    out["receivers"] = _plain(s.receivers)
    return out


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _toml_str(key)


def _toml_str(text: str) -> str:
    out = ['"']
    for ch in text:
        code = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ch == "\r":
            out.append("\\r")
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            raise ValueError("NaN cannot be written to a scenario")
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        return _toml_str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")  # pragma: no cover


def _is_table_list(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _write_table(lines: list[str], path: str, table: dict) -> None:
    simple = {k: v for k, v in table.items() if not isinstance(v, dict) and not _is_table_list(v)}
    for k, v in simple.items():
        lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in table.items():
        sub = f"{path}.{_toml_key(k)}" if path else _toml_key(k)
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{sub}]")
            _write_table(lines, sub, v)
        elif _is_table_list(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{sub}]]")
                _write_table(lines, sub, item)


def dict_to_toml(data: dict) -> str:
    """TOML text of a nested dict of str, bool, int, float, lists and tables."""
    lines: list[str] = []
    _write_table(lines, "", data)
    return "\n".join(lines).lstrip("\n") + "\n"


def to_toml(scenario: Scenario) -> str:
    """The scenario as TOML text (every value explicit; loads back equal)."""
    return ("# railvib scenario (written by railvib.scenario.to_toml)\n"
            + dict_to_toml(_scenario_to_dict(scenario)))


# ---------------------------------------------------------------------------
# Building the physical objects
# ---------------------------------------------------------------------------


def _build_track(spec: TrackSpec):
    from railvib import presets
    from railvib.track import Rail, RailPad, Sleeper, Support, Track

    def given(part) -> dict:
        return {} if part is None else {k: v for k, v in dataclasses.asdict(part).items()
                                        if v is not None}

    if spec.preset is not None:
        base = getattr(presets, TRACK_PRESETS[spec.preset])()
        parts = {
            "rail": dataclasses.replace(base.rail, **given(spec.rail)),
            "pad": dataclasses.replace(base.pad, **given(spec.pad)),
            "sleeper": dataclasses.replace(base.sleeper, **given(spec.sleeper)),
            "support": dataclasses.replace(base.support, **given(spec.support)),
        }
        extra = {}
        if spec.sleeper_spacing is not None:
            extra["sleeper_spacing"] = spec.sleeper_spacing
        if spec.rails is not None:
            extra["rails"] = spec.rails
        return dataclasses.replace(base, **parts, **extra)
    return Track(rail=Rail(**given(spec.rail)), pad=RailPad(**given(spec.pad)),
                 sleeper=Sleeper(**given(spec.sleeper)), support=Support(**given(spec.support)),
                 sleeper_spacing=spec.sleeper_spacing,
                 **({} if spec.rails is None else {"rails": spec.rails}))


def _build_joint(spec: JointSpec | None):
    if spec is None:
        return None
    from railvib.roughness import RailJoint

    return RailJoint(**dataclasses.asdict(spec))


def _build_roughness(spec: RoughnessSpec):
    from railvib import roughness as rg

    if spec.preset == "none":
        return None
    if spec.preset is None:
        out = rg.from_table(list(spec.wavelength), list(spec.level),
                            name=spec.name or "roughness table")
        if spec.min_wavelength is not None or spec.max_wavelength is not None:
            out = out.truncate(spec.min_wavelength, spec.max_wavelength)
        return out
    if spec.preset == "iso3095":
        out = rg.iso3095_limit()
        if spec.min_wavelength is not None or spec.max_wavelength is not None:
            out = out.truncate(spec.min_wavelength, spec.max_wavelength)
        return out
    level = spec.preset.split("_", 1)[1]  # ore_low / ore_high
    kwargs = {}
    if spec.min_wavelength is not None:
        kwargs["min_wavelength"] = spec.min_wavelength
    if spec.max_wavelength is not None:
        kwargs["max_wavelength"] = spec.max_wavelength
    return rg.ore_spectrum(level, **kwargs)


def _build_layer(spec: LayerSpec):
    from railvib.ground import Layer

    return Layer(spec.thickness, cp=spec.cp, cs=spec.cs, rho=spec.rho, loss_factor=spec.loss_factor)


def _layered_ground(spec: GroundSpec):
    """The layered half-space of a ground spec (preset or layers)."""
    from railvib import ground as gr

    if spec.preset is not None:
        options = {}
        if spec.upper_layer_thickness is not None:
            options["upper_layer_thickness"] = spec.upper_layer_thickness
        return gr.ground(spec.preset, **options)
    return gr.LayeredHalfspace(tuple(_build_layer(layer) for layer in spec.layers))


def _bem_top_frequency(analysis) -> float:
    """The highest frequency the ground is evaluated at, Hz: the upper edge of
    the top third-octave band of the analysis range."""
    from railvib import spectra

    return float(spectra.third_octave_bands(analysis.fmin, analysis.fmax).upper[-1])


def _bem_mesh_size(spec: GroundSpec, receivers, fmax: float) -> tuple[float, float, float]:
    """(element length, width) of the 2.5D BE surface mesh, m: as given, or the
    mesh rule at ``fmax`` (bem25d.NODES_PER_WAVELENGTH nodes per shortest shear
    wavelength) and the farthest receiver plus BEM_WIDTH_MARGIN on each side;
    and the shortest shear speed of the layers, m/s."""
    from railvib.ground import bem25d

    cs = min(layer.cs for layer in _layered_ground(spec).layers)
    element = spec.element_length
    if element is None:
        element = bem25d.max_element_length(cs, fmax)
    width = spec.width
    if width is None:
        width = 2.0 * (max(abs(r.y) for r in receivers) + BEM_WIDTH_MARGIN)
    return element, width, cs


def _check_bem_mesh(spec: GroundSpec, receivers, analysis, err: _Collector) -> None:
    from railvib.ground import bem25d

    f_top = _bem_top_frequency(analysis)
    element, width, cs = _bem_mesh_size(spec, receivers, f_top)
    farthest = max(abs(r.y) for r in receivers)
    if width / 2.0 <= farthest:
        err.add("ground.width", width, f"the meshed surface (-width/2 .. width/2) must contain every "
                f"receiver: > {2 * farthest:g} m (farthest receiver at y = {farthest:g} m), a few "
                "metres more for the edge elements")
    limit = bem25d.max_element_length(cs, f_top, bem25d.MIN_NODES_PER_WAVELENGTH)
    if element > limit * (1 + 1e-9):
        err.add("ground.element_length", element, f"must be <= {limit:.4g} m: {bem25d.MIN_NODES_PER_WAVELENGTH:g} "
                f"nodes per shortest shear wavelength ({cs / f_top:.4g} m, thesis eq. 4.1) at {f_top:.4g} Hz, "
                f"the top of the {analysis.fmax:g} Hz band (analysis.fmax); refine it or lower analysis.fmax")
    else:
        bem25d.warn_if_coarse(element, cs, f_top, name="ground.element_length", stacklevel=4)


def _build_ground(spec: GroundSpec, receivers=None, fmax: float | None = None):
    lh = _layered_ground(spec)
    if spec.model != "bem25d":
        return lh
    import warnings

    from railvib.ground import bem25d

    element, width, _ = _bem_mesh_size(spec, receivers, fmax)
    with warnings.catch_warnings():
        # a coarse ground.element_length was reported when the scenario was read
        warnings.filterwarnings("ignore", message="element_length = .* nodes per shortest shear wavelength")
        if len(lh.layers) == 1:
            return bem25d.halfspace(lh, element, width, f_max=fmax)
        return bem25d.layered(lh, element, width, f_max=fmax)


def _build_train(spec: TrainSpec):
    from railvib import presets, vehicle

    if spec.preset is not None:
        return getattr(presets, TRAIN_PRESETS[spec.preset])()
    return vehicle.train_from_cars([dataclasses.asdict(car) for car in spec.cars])


@dataclass(frozen=True)
class BuiltScenario:
    """The physical objects of a scenario.

    ``train`` (the time-domain train), ``speed`` (m/s), ``track``
    (:class:`railvib.track.Track`), ``roughness``
    (:class:`railvib.roughness.RoughnessSpectrum` or None for a smooth rail),
    ``joint`` (:class:`railvib.roughness.RailJoint` or None), ``ground`` (a
    :class:`railvib.ground.GroundModel`), ``receiver_names`` and
    ``receiver_xy`` (tuple of (x, y) surface points, m), and the ``scenario``.
    """

    scenario: Scenario
    train: Any
    speed: float
    track: Any
    roughness: Any
    joint: Any
    ground: Any
    receiver_names: tuple[str, ...]
    receiver_xy: tuple[tuple[float, float], ...]

    def simulate_kwargs(self) -> dict:
        """Keyword arguments for ``railvib.timedomain.simulate`` (None = engine default)."""
        a = self.scenario.analysis
        return {"train": self.train, "track": self.track, "speed": self.speed,
                "roughness": self.roughness, "joint": self.joint, "dt": a.dt,
                "duration": a.duration, "track_length": a.track_length,
                "seed": self.scenario.roughness.seed}


def build(scenario: Scenario, *, train: bool = True) -> BuiltScenario:
    """The physical objects of a validated scenario, from the library presets.

    ``train=False`` skips the train (for the parts of a run that do not need
    the time-domain model; ``BuiltScenario.train`` is then None).
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario = {scenario!r}: must be a railvib.scenario.Scenario "
                         "(from load_scenario or builtin_scenario)")
    ground = _build_ground(scenario.ground, scenario.receivers, _bem_top_frequency(scenario.analysis))
    return BuiltScenario(
        scenario=scenario,
        train=_build_train(scenario.train) if train else None,
        speed=scenario.train.speed,
        track=_build_track(scenario.track),
        roughness=_build_roughness(scenario.roughness),
        joint=_build_joint(scenario.track.joint),
        ground=ground,
        receiver_names=tuple(r.name for r in scenario.receivers),
        receiver_xy=tuple((r.x, r.y) for r in scenario.receivers),
    )
