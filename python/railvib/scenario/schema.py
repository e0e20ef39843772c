"""The scenario schema: every key declared once, on the Spec dataclass that holds it.

Each key of a scenario file is a field of a frozen ``*Spec`` dataclass declared
with :func:`key` (or :func:`positive`, :func:`nonneg`, :func:`choice`): its kind,
unit, allowed range or choices, default and description live in the field's
metadata as a :class:`Field`.  From that one declaration follow

- the validation (:mod:`railvib.scenario.values` checks a table against
  :func:`fields_of` the Spec; the messages say what :meth:`Field.allowed` says),
- the dataclasses themselves (the Spec default is the file default, unless the
  loader resolves the value, ``resolved=True``),
- the reference page (:mod:`railvib.scenario.reference`, ``docs/scenario-reference.md``),
- the writer (:mod:`railvib.scenario.write`: the Spec fields, None left out).

Nested tables (``[track.rail]``, ``[[train.cars]]``, ...) are fields declared
with :func:`table`, the sections of a scenario with :func:`section`.  Units SI.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from railvib.criteria import ISO2631_MULTIPLYING_FACTORS, fta_criteria
from railvib.hybrid import MAX_FORCE_COPIES
from railvib.vehicle import CAR_TABLE_DEFAULTS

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
GROUND_MODELS: tuple[str, ...] = ("layered", "bem25d", "febe25d")
#: Tunnel presets of the FE-BE ground model "febe25d": scenario name -> function
#: name in railvib.presets (each a lined tunnel in the ground of its own preset).
TUNNEL_PRESETS: Mapping[str, str] = {"pip_tunnel": "pip_tunnel", "convurt_tunnel": "convurt_tunnel"}
#: Where a tunnel of a scenario lies: under a free surface, or in a full space
#: (refused in scenarios: their receivers are on the surface).
TUNNEL_GROUNDS: tuple[str, ...] = ("half_space", "full_space")
#: Surface beyond the farthest receiver on each side of a default 2.5D BE mesh, m
#: (with edge elements a few metres suffice, railvib.ground.bem25d.halfspace).
BEM_WIDTH_MARGIN = 5.0
#: Ground models that are axisymmetric (point-load Green's function of r only).
AXISYMMETRIC_MODELS: tuple[str, ...] = ("layered",)
#: Criteria a scenario may ask for.
CRITERIA: tuple[str, ...] = ("iso2631_1989", "iso2631_wm", "fta", "din4150", "vdv")
#: Allowed dB references of velocity, m/s.
REFERENCE_VELOCITIES: tuple[float, ...] = (1e-9, 5e-8)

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
# One key
# ---------------------------------------------------------------------------

#: Metadata names of a Spec field: a key, a nested table, a section of the file.
SCHEMA, TABLE, SECTION = "railvib.scenario.key", "railvib.scenario.table", "railvib.scenario.section"

_KIND_WORDS = {"number": "a number", "int": "an integer", "bool": "true or false",
               "str": "a string", "numbers": "a list of numbers", "strs": "a list of strings"}


@dataclass(frozen=True)
class Field:
    """One allowed key: its kind, whether it is required, and its allowed values.

    ``kind``: "number" (int or float, stored as float), "int", "bool", "str",
    "numbers" (non-empty list of numbers, stored as a tuple of floats), "strs".
    ``low`` / ``high`` bound the value (open if ``*_open``); ``choices`` lists
    the allowed values; ``allow_inf`` allows +inf for a number.  ``default`` is
    what an absent key becomes; ``default_text`` says it in words where the
    loader works it out (the reference page shows it).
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
    default_text: str = ""

    def allowed(self) -> str:
        """What is allowed, in words."""
        parts = [_KIND_WORDS[self.kind]]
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


def _fmt(value) -> str:
    """A value as the messages and the reference page show it."""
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


def _range_text(fld: Field) -> str:
    lo, hi = fld.low, fld.high
    if lo is not None and hi is not None:
        return f"in {'(' if fld.low_open else '['}{lo:g}, {hi:g}{')' if fld.high_open else ']'}"
    if lo is not None:
        return f"{'>' if fld.low_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if fld.high_open else '<='} {hi:g}"
    return ""


_FILE_DEFAULT = object()


def key(kind: str = "number", *, required: bool = False, default: Any = None, resolved: bool = False,
        spec_default: Any = _FILE_DEFAULT, choices=None, **schema) -> Any:
    """A Spec field that is a scenario key (``schema``: the other :class:`Field` attributes).

    The Spec's default is the key's ``default``; a required key, or one the loader
    always ``resolved`` (a joint in the middle of the track, a receiver's name), has
    none; ``spec_default`` when the Spec means otherwise (the default track preset,
    which the loader picks only when no component table is given; None for a key
    that a preset's value replaces).
    """
    fld = Field(kind, required, default, choices=None if choices is None else tuple(choices), **schema)
    if spec_default is _FILE_DEFAULT:
        if required or resolved:
            return dataclasses.field(metadata={SCHEMA: fld})
        spec_default = default
    return dataclasses.field(default=spec_default, metadata={SCHEMA: fld})


def positive(unit: str = "", required: bool = False, doc: str = "", **kw) -> Any:
    """A number > 0 (in ``unit``)."""
    return key(required=required, low=0.0, low_open=True, unit=unit, doc=doc, **kw)


def nonneg(unit: str = "", required: bool = False, doc: str = "", **kw) -> Any:
    """A number >= 0 (in ``unit``)."""
    return key(required=required, low=0.0, unit=unit, doc=doc, **kw)


def choice(choices, kind: str = "str", **kw) -> Any:
    """One of ``choices``."""
    return key(kind, choices=choices, **kw)


@dataclass(frozen=True)
class Table:
    """A nested table of a Spec (``many``: a list of tables), of Spec ``spec``."""

    spec: Any
    doc: str
    many: bool = False
    default_text: str = ""


@dataclass(frozen=True)
class Section:
    """A section of a scenario file (a field of :class:`Scenario`), of Spec ``spec``."""

    spec: Any
    doc: str
    required: bool = False
    many: bool = False


def table(spec: Any, doc: str, *, many: bool = False, default_text: str = "") -> Any:
    """A Spec field that is a nested :class:`Table` (absent: None)."""
    return dataclasses.field(default=None, metadata={TABLE: Table(spec, doc, many, default_text)})


def section(spec: Any, doc: str, *, required: bool = False, default: Any = None,
            many: bool = False) -> Any:
    """A field of :class:`Scenario` that is a :class:`Section` of the file."""
    meta = {SECTION: Section(spec, doc, required, many)}
    if required:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def fields_of(cls) -> dict[str, Field]:
    """The keys of a Spec, in the order of the declaration."""
    return {f.name: f.metadata[SCHEMA] for f in dataclasses.fields(cls) if SCHEMA in f.metadata}


def tables_of(cls) -> tuple[str, ...]:
    """The nested tables of a Spec (the keys a section's own parser reads)."""
    return tuple(f.name for f in dataclasses.fields(cls) if TABLE in f.metadata)


def _car_doc(name: str, text: str) -> str:
    """A car key's description with its default (railvib.vehicle.CAR_TABLE_DEFAULTS)."""
    return f"{text}; default {CAR_TABLE_DEFAULTS[name]}" if name in CAR_TABLE_DEFAULTS else text


def _car_key(name: str, unit: str, text: str, make=None) -> Any:
    """An optional car key (``make``: :func:`positive` or :func:`nonneg`, else a string) with
    the default railvib.vehicle.CAR_TABLE_DEFAULTS states, in its description and as its
    default text."""
    doc, default_text = _car_doc(name, text), CAR_TABLE_DEFAULTS[name]
    if make is None:
        return key("str", doc=doc, default_text=default_text)
    return make(unit, doc=doc, default_text=default_text)


_PRESET_VALUE = "the preset's value"


def _component_key(unit: str, doc: str, **kw) -> Any:
    """A number > 0 of a track component: required without a track preset, else the preset's
    value (the Spec's None)."""
    return positive(unit, True, doc, spec_default=None,
                    default_text="the preset's value (required without a track preset)", **kw)


# ---------------------------------------------------------------------------
# The Specs: the scenario as plain frozen data, each field a key
# ---------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class CarSpec:
    """One car of a train definition (``[[train.cars]]``, the first car leading); each key
    is the :class:`railvib.vehicle.Car` quantity of the same name
    (:func:`railvib.vehicle.car_from_table`); None = the default
    :data:`railvib.vehicle.CAR_TABLE_DEFAULTS` states."""

    length: float = positive("m", True, "car length over couplers")
    bogie_spacing: float = positive("m", True, "distance between the bogie centres")
    axle_spacing: float = positive("m", True, "distance between the two axles of a bogie")
    body_mass: float = positive("kg", True, "car body mass without the bogies")
    body_pitch_inertia: float | None = _car_key(
        "body_pitch_inertia", "kg m^2", "car body pitch inertia about its centre", positive)
    bogie_frame_mass: float = positive("kg", True, "mass of one bogie frame without its two wheelsets")
    bogie_pitch_inertia: float | None = _car_key(
        "bogie_pitch_inertia", "kg m^2", "pitch inertia of one bogie frame (wheelsets not included)",
        positive)
    wheelset_mass: float = positive("kg", True, "mass of one whole wheelset")
    wheel_radius: float = positive("m", True, "wheel rolling radius (railvib.vehicle.Car.wheelset.radius)")
    primary_stiffness: float | None = _car_key(
        "primary_stiffness", "N/m", "primary suspension stiffness of one wheelset (both axle boxes)",
        positive)
    primary_damping: float | None = _car_key(
        "primary_damping", "N s/m", "primary suspension damping of one wheelset (both axle boxes)",
        nonneg)
    secondary_stiffness: float | None = _car_key(
        "secondary_stiffness", "N/m", "secondary suspension stiffness of one bogie (both sides)",
        positive)
    secondary_damping: float | None = _car_key(
        "secondary_damping", "N s/m", "secondary suspension damping of one bogie (both sides)", nonneg)
    bump_stop_clearance: float | None = _car_key(
        "bump_stop_clearance", "m", "free compression of the secondary bump stop of one bogie "
        "beyond the static position", nonneg)
    bump_stop_stiffness: float | None = _car_key(
        "bump_stop_stiffness", "N/m", "stiffness of the secondary bump stop of one bogie in contact",
        positive)
    name: str | None = _car_key("name", "", "label of the car, e.g. 'motor'")


@dataclass(frozen=True, kw_only=True)
class TrainSpec:
    """Train: ``preset`` name or ``cars``; ``speed`` in m/s."""

    preset: str | None = choice(TRAIN_PRESETS, doc="a train preset (or give cars)")
    speed: float = nonneg("m/s", required=True, doc="train speed")
    cars: tuple[CarSpec, ...] | None = table(CarSpec, "the cars of a train defined from scratch, the "
                                             "first car leading; each key is the railvib.vehicle.Car "
                                             "quantity of the same name (or give preset)", many=True)


@dataclass(frozen=True, kw_only=True)
class RailSpec:
    """Rail values (None = from the preset / the railvib.track.Rail default)."""

    youngs_modulus: float | None = _component_key("Pa", "Young's modulus of the rail steel")
    second_moment_of_area: float | None = _component_key(
        "m^4", "second moment of area of the rail section (vertical bending)")
    area: float | None = _component_key("m^2", "cross-section area of the rail")
    density: float | None = _component_key("kg/m^3", "density of the rail steel")
    poisson_ratio: float | None = key(low=-1.0, high=0.5, low_open=True, high_open=True,
                                      doc="Poisson's ratio of the rail steel (Timoshenko shear)",
                                      default_text="the preset's value, or 0.3")
    shear_coefficient: float | None = key(low=0.0, high=1.0, low_open=True,
                                          doc="Timoshenko shear coefficient of the rail section",
                                          default_text="the preset's value, or 0.4")
    loss_factor: float | None = nonneg(doc="loss factor of the rail bending",
                                       default_text="the preset's value, or 0")


@dataclass(frozen=True, kw_only=True)
class PadSpec:
    """Rail pad (or fastening) per rail seat (None = from the preset / railvib.track.RailPad)."""

    stiffness: float | None = _component_key("N/m", "pad stiffness per rail seat; inf = rigid",
                                             allow_inf=True)
    loss_factor: float | None = nonneg(doc="pad loss factor", default_text="the preset's value, or 0")


@dataclass(frozen=True, kw_only=True)
class SleeperSpec:
    """Sleeper per rail seat (None = from the preset)."""

    mass: float | None = _component_key("kg", "sleeper mass per rail seat (half a two-rail sleeper)")


@dataclass(frozen=True, kw_only=True)
class SupportSpec:
    """Support under the sleeper per rail seat (None = from the preset / railvib.track.Support)."""

    stiffness: float | None = _component_key("N/m", "support stiffness per rail seat")
    loss_factor: float | None = nonneg(doc="support loss factor", default_text="the preset's value, or 0")
    kind: str | None = choice(_SUPPORT_KINDS, doc="what supports the sleepers",
                              default_text="the preset's value, or 'ballast'")


@dataclass(frozen=True, kw_only=True)
class JointSpec:
    """A rail joint (railvib.roughness.RailJoint), position resolved."""

    position: float = key(unit="m", resolved=True, doc="joint position along the track",
                          default_text="the middle of the track, analysis.track_length / 2")
    gap: float = nonneg("m", default=0.003, doc="gap between the rail ends")
    dip_depth: float = nonneg("m", default=0.002, doc="depth of the dip of the rail ends")
    dip_length: float = positive("m", default=1.0, doc="length of the dip")
    shape: str = choice(_JOINT_SHAPES, default="cosine", doc="shape of the dip")


@dataclass(frozen=True, kw_only=True)
class TrackSpec:
    """Track: a preset with overrides, or the component tables from scratch."""

    preset: str | None = choice(TRACK_PRESETS, spec_default="convurt", doc="a track preset",
                                default_text="'convurt' unless the component tables are given")
    sleeper_spacing: float | None = positive("m", doc="sleeper spacing (required without a preset)",
                                             default_text=_PRESET_VALUE)
    rails: int | None = key("int", choices=(1, 2), doc="number of rails",
                            default_text="the preset's value, or 2")
    rail: RailSpec | None = table(RailSpec, "the rail (overrides of the preset's values)")
    pad: PadSpec | None = table(PadSpec, "the rail pad (overrides of the preset's values)")
    sleeper: SleeperSpec | None = table(SleeperSpec, "the sleeper (overrides of the preset's values)")
    support: SupportSpec | None = table(SupportSpec, "the support (overrides of the preset's values)")
    joint: JointSpec | None = table(JointSpec, "a rail joint (railvib.roughness.RailJoint): false, "
                                    "true (a joint with the defaults in the middle of the track) or "
                                    "a table", default_text="false")


@dataclass(frozen=True, kw_only=True)
class RoughnessSpec:
    """``preset`` or a table (``wavelength``, ``level``); seed; truncation."""

    preset: str | None = choice(ROUGHNESS_PRESETS, spec_default="none", doc="a roughness spectrum",
                                default_text="'none' (a smooth rail) unless a table is given")
    wavelength: tuple[float, ...] | None = key("numbers", low=0.0, low_open=True, unit="m",
                                               doc="band centre wavelengths of a table")
    level: tuple[float, ...] | None = key("numbers", unit="dB re 1 um", doc="band levels of a "
                                          "table (third-octave bands, as many as wavelength)")
    name: str | None = key("str", doc="label of a table", default_text="'roughness table'")
    seed: int | None = key("int", low=0, doc="seed of the profile synthesis",
                           default_text="a fresh random profile each run")
    min_wavelength: float | None = positive("m", doc="shortest wavelength kept (truncation)")
    max_wavelength: float | None = positive("m", doc="longest wavelength kept (truncation)")


@dataclass(frozen=True, kw_only=True)
class LayerSpec:
    """One ground layer; the last is the half-space."""

    thickness: float | None = positive("m", doc="omitted for the last layer (the half-space)",
                                       default_text="required for every layer but the last")
    cp: float = positive("m/s", True, "compressional wave speed")
    cs: float = positive("m/s", True, "shear wave speed")
    rho: float = positive("kg/m^3", True, "density")
    # > 0: the layered model's wavenumber integration and the 2.5D BE edge elements need
    # damping (without it the surface-wave poles lie on the integration path).
    loss_factor: float = key(required=True, low=0.0, high=2.0, low_open=True,
                             doc="material loss factor, in (0, 2] (the ground models need damping)")


@dataclass(frozen=True, kw_only=True)
class RegionSpec:
    """A physical group of a tunnel's mesh file (``[[ground.regions]]``, model = 'febe25d' with
    mesh): an FE material (young, poisson, density) of a 2D group, or the soil (cp, cs, rho) of the
    BE sub-domain a 1D group bounds."""

    name: str = key("str", required=True, doc="the physical group's name in the mesh file")
    young: float | None = positive("Pa", doc="FE material: Young's modulus")
    poisson: float | None = key(low=-1.0, high=0.5, low_open=True, high_open=True,
                                doc="FE material: Poisson's ratio")
    density: float | None = positive("kg/m^3", doc="FE material: density")
    cp: float | None = positive("m/s", doc="BE soil: compressional wave speed")
    cs: float | None = positive("m/s", doc="BE soil: shear wave speed")
    rho: float | None = positive("kg/m^3", doc="BE soil: density")
    loss_factor: float = key(required=True, low=0.0, high=2.0, doc="loss factor (a BE soil's > 0)")


@dataclass(frozen=True, kw_only=True)
class GroundSpec:
    """Ground: a model on the layers of a preset or of ``layers``."""

    model: str = choice(GROUND_MODELS, default="layered", doc="'layered': the axisymmetric layered "
                        "half-space; 'bem25d': the same layers meshed by 2.5D boundary elements "
                        "(much slower: a check of the layered model); 'febe25d': a tunnel, 2.5D "
                        "finite elements of its lining coupled to 2.5D boundary elements of the "
                        "ground (railvib.ground.febe25d); the sleeper forces load the tunnel invert "
                        "as point forces at each sleeper's x")
    preset: str | None = key("str", doc="a ground preset (railvib.ground.preset_names()); with "
                             "model = 'febe25d' a tunnel preset ('pip_tunnel', 'convurt_tunnel')")
    upper_layer_thickness: float | None = positive("m", doc="only for the 'london_clay' preset")
    element_length: float | None = positive("m", doc="2.5D BE element length of the surface (model = "
                                            "'bem25d' or 'febe25d')",
                                            default_text="the mesh rule at the top edge of the "
                                            "analysis.fmax band")
    width: float | None = positive("m", doc="2.5D BE meshed surface width (model = 'bem25d' or "
                                   "'febe25d')", default_text="2 (farthest receiver + BEM_WIDTH_MARGIN), "
                                   "for a tunnel at least 2 depth")
    layers: tuple[LayerSpec, ...] | None = table(LayerSpec, "the layers from the top, the last the "
                                                 "half-space (or give preset)", many=True)
    # --- the FE-BE tunnel (model = "febe25d"): a tunnel preset and its parameters ---
    ground: str | None = choice(TUNNEL_GROUNDS, doc="model = 'febe25d': the tunnel under a free "
                                "surface; 'full_space' is refused in scenarios (their receivers are on "
                                "the surface)", default_text="'half_space'")
    depth: float | None = positive("m", doc="model = 'febe25d': depth of the tunnel axis below the "
                                   "surface", default_text="the tunnel preset's (pip_tunnel 20 m, "
                                   "convurt_tunnel 28 m)")
    n_around: int | None = key("int", low=24, doc="model = 'febe25d': quadratic elements around the "
                               "lining (its outer surface is the FE-BE interface)",
                               default_text="the tunnel preset's (pip_tunnel 48, convurt_tunnel 32)")
    wall_thickness: float | None = positive("m", doc="preset = 'convurt_tunnel': the lining's "
                                            "(equivalent) wall thickness, inwards from the external "
                                            "radius 1.953 m", default_text="0.022 m (cast iron)")
    wall_density: float | None = positive("kg/m^3", doc="preset = 'convurt_tunnel': the density "
                                          "of the (equivalent) wall", default_text="7200 kg/m^3")
    invert_height: float | None = nonneg("m", doc="preset = 'convurt_tunnel': height of the concrete "
                                         "invert's flat top above the lowest point of the lining's "
                                         "inner surface (the nearest lining node's is used; 0: no "
                                         "invert); the load point is the centre of its top",
                                         default_text="0.5 m (assumed: the thesis gives no dimension)")
    mesh: str | None = key("str", doc="model = 'febe25d': a gmsh .msh file of the section instead of "
                           "a tunnel preset (railvib.ground.mesh_io.read_msh: quadratic elements, file y "
                           "upwards), relative to the scenario file; its physical groups named in "
                           "[[ground.regions]]")
    load: tuple[float, ...] | None = key("numbers", unit="m", doc="mesh: the load point [y, z] of the "
                                         "section (an FE node; z downwards, in the file's frame)",
                                         default_text="the file's point group 'load'")
    regions: tuple[RegionSpec, ...] | None = table(RegionSpec, "mesh: the materials and soils of the "
                                                   "mesh file's physical groups", many=True)
    section_frequency: float | None = positive("Hz", doc="model = 'febe25d': the frequency of the "
                                               "report's deformed section", default_text="40 Hz, or "
                                               "analysis.fmax if lower")
    section_wavenumber: float | None = key(unit="rad/m", doc="model = 'febe25d': the track wavenumber "
                                           "of the report's deformed section (0: the section moves "
                                           "alike all along the track)", default_text="0")
    frequency_step: float | None = nonneg("Hz", doc="step of the frequency grid on which the ground "
                                          "is evaluated and interpolated to the force spectra "
                                          "(railvib.hybrid.ground_frequency_grid; 0: every frequency); "
                                          "a coarse step makes an FE-BE tunnel affordable",
                                          default_text="automatic (the phase rule of "
                                          "railvib.hybrid.ground_frequency_grid); for model = "
                                          "'febe25d' a phase change of 0.4 pi of the slowest wave "
                                          "over the farthest path from the load point to a "
                                          "receiver, at any number of frequencies and without the "
                                          "0.25 Hz cap (railvib.scenario.ground_frequency_step: "
                                          "about 1 Hz for a tunnel 20 m deep)")


@dataclass(frozen=True, kw_only=True)
class ReceiverSpec:
    """A surface receiver at (x along the track, y across it), m (``[[receivers]]``)."""

    x: float = key(unit="m", resolved=True, doc="position along the track",
                   default_text="the middle of the track")
    y: float = key(unit="m", required=True, doc="distance from the track centre line")
    name: str = key("str", resolved=True, doc="label of the receiver", default_text="R1, R2, ...")


#: The other form of ``receivers``: one set of distances (names "y=4 m", ...), or
#: ``[[receivers.points]]``, and a receiver grid ``[receivers.grid]`` with either.
RECEIVER_SET_FIELDS = {
    "distances": Field("numbers", unit="m", doc="distances from the centre line",
                       default_text="required unless [[receivers.points]] are given"),
    "x": Field("number", unit="m", doc="position along the track",
               default_text="the middle of the track"),
}
#: The nested tables of the table form of ``receivers``: (name, many, description).
RECEIVER_SET_TABLES = (
    ("points", True, "receiver points (the keys of [[receivers]]) instead of distances; the form "
     "to list points with a grid"),
    ("grid", False, "a grid of receivers for a vibration map, alongside the plain receivers"),
)

# --- receiver grid (vibration maps) ------------------------------------------

#: The most receivers a scenario's grid may hold (a 100 x 100 grid: on soft_regular's ground at
#: up to 250 Hz about 0.1 s of CPU per receiver, so some 15 minutes on two cores).
MAX_GRID_RECEIVERS = 10_000


@dataclass(frozen=True, kw_only=True)
class ReceiverGridSpec:
    """Receivers on a grid for a vibration map (``[receivers.grid]``): every (x, y) of the two
    axes, m; computed with the plain receivers and written as map.csv and contour maps."""

    x: tuple[float, ...] = key("numbers", required=True, unit="m", doc="positions along the track, "
                               "strictly increasing, within the loaded sleepers (the grid is every "
                               "x with every y)")
    y: tuple[float, ...] = key("numbers", required=True, unit="m", doc="distances from the track "
                               "centre line, strictly increasing, both sides allowed (negative: the "
                               "other side); |y| >= 1.5 m (railvib.maps.TRACK_CLEARANCE, the "
                               f"sleepers' half length); at most {MAX_GRID_RECEIVERS} points in all")
    band: float | None = positive("Hz", doc="nominal centre of the third-octave band of the "
                                  "band-level map (one of the analysis bands)",
                                  default_text="the band of the highest level over the grid")


@dataclass(frozen=True, kw_only=True)
class AnalysisSpec:
    """Analysis options: frequency range, time step, lengths, levels and criteria."""

    fmin: float = positive("Hz", default=1.0, doc="lowest frequency of the analysis")
    fmax: float = positive("Hz", default=250.0, doc="highest frequency of the analysis")
    dt: float | None = positive("s", doc="time step of the time-domain integration; fmax <= 1 / (2 dt)",
                                default_text="the time-domain engine's, "
                                "railvib.timedomain.DEFAULT_DT")
    track_length: float | None = positive("m", doc="length of the simulated track",
                                          default_text="the axle span, the margins "
                                          "(railvib.timedomain.DEFAULT_MARGIN at each end) and "
                                          "the distance travelled")
    duration: float | None = positive("s", doc="simulated time",
                                      default_text="the run over analysis.track_length less "
                                      "the margins, else 40 m of travel (1 s for a standing train)")
    record_duration: float | None = positive("s", doc="record length T of the spectra (zero padded)",
                                             default_text="the simulated time")
    disc_radius: float | None = positive("m", doc="loaded-disc radius for the axisymmetric near field",
                                         default_text="point loads")
    reference_velocity: float = choice(REFERENCE_VELOCITIES, kind="number", default=1e-9,
                                       doc="dB reference of velocity, m/s")
    passage_normalisation: bool = key("bool", default=True,
                                      doc="add 10 log10(T / t_v), the levels over the passage time")
    criteria: tuple[str, ...] = key("strs", default=("iso2631_1989",), choices=CRITERIA,
                                    doc="criteria the levels are assessed against")
    iso2631_axis: str = choice(_ISO2631_AXES, default="z", doc="axis of the ISO 2631 weighting")
    iso2631_multiplying_factor: float | str = key(default=1.0, low=1.0, doc="a number >= 1 or a named "
                                                  "factor (" + ", ".join(map(repr, _ISO2631_FACTOR_NAMES))
                                                  + ")")
    fta_category: str = choice(_FTA_CATEGORIES, default="category_2", doc="FTA building category")
    fta_events: str = choice(_FTA_EVENTS, default="frequent", doc="FTA event frequency")
    force_copies_before: int = key("int", default=0, low=0, high=MAX_FORCE_COPIES,
                                   doc="copies of the valid sleepers' forces before them (thesis 2.3.1)")
    force_copies_after: int = key("int", default=0, low=0, high=MAX_FORCE_COPIES,
                                  doc="copies of the valid sleepers' forces after them (thesis 2.3.1)")


@dataclass(frozen=True, kw_only=True)
class OutputSpec:
    """What a run writes."""

    csv: bool = key("bool", default=True, doc="third-octave levels and criteria as CSV")
    data: str = choice(_DATA_FORMATS, default="npz", doc="the results as arrays: 'npz', 'netcdf' "
                       "(results.nc, CF-style netCDF-3) or 'none'")
    figures: bool = key("bool", default=True, doc="figures of the levels")
    report: bool = key("bool", default=True, doc="the HTML report")
    time_histories: bool = key("bool", default=False, doc="the velocity and sleeper-force histories "
                               "and the whole pass-by (passby.npz)")
    spectra: str = choice(_SPECTRA_GRIDS, default="ground", doc="narrow-band spectra written: 'bands' "
                          "none (third-octave levels only), 'ground' on the ground's frequency grid, "
                          "'full' on the fine grid of the force spectra")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A validated scenario: plain data (names, numbers, tuples)."""

    name: str = key("str", resolved=True, doc="short name of the scenario",
                    default_text="the file name without .toml ('scenario' for text)")
    description: str = key("str", default="", doc="free text")
    train: TrainSpec = section(
        TrainSpec, "which train runs at which speed: speed and either a preset or a list of cars",
        required=True)
    track: TrackSpec = section(
        TrackSpec, "the track: a preset (values per rail seat, as railvib.track), any component "
        "table given overriding its values, or a definition from scratch: [track.rail], [track.pad], "
        "[track.sleeper], [track.support] and sleeper_spacing, all required then; and a rail joint",
        default=TrackSpec())
    roughness: RoughnessSpec = section(
        RoughnessSpec, "the rail roughness: a preset, or a table of third-octave band levels "
        "(wavelength with level); the seed of the profile synthesis and a truncation of the spectrum",
        default=RoughnessSpec())
    ground: GroundSpec = section(
        GroundSpec, "the ground: the layers of a preset or of layers, and the model that gives "
        "its mobilities, 'layered' (the axisymmetric layered half-space) or 'bem25d' (2.5D boundary "
        "elements: the flat surface and one line per layer interface; much slower, a check of the "
        "layered model); or a tunnel, model = 'febe25d' with a tunnel preset and its parameters (2.5D "
        "finite elements of the lining coupled to 2.5D boundary elements of the soil; the sleeper "
        "forces load the tunnel invert as point forces at each sleeper's x: how the track sits on the "
        "invert is not modelled; receivers on the surface, y from the point above the tunnel axis)",
        required=True)
    receivers: tuple[ReceiverSpec, ...] = section(
        ReceiverSpec, "surface receivers: receivers = {distances = [...], x = ...} or a list of "
        "points [[receivers]]; on an axisymmetric ground a receiver on the centre line (y = 0) "
        "needs analysis.disc_radius.  A vibration map adds [receivers.grid] to the table form "
        "(distances, or the points as [[receivers.points]]): the plain receivers are run as "
        "without it, and the grid's points in addition, through the same pass-by and ground",
        required=True, many=True)
    #: ``[receivers.grid]``: read with the receivers section, written inside it.
    receiver_grid: ReceiverGridSpec | None = table(
        ReceiverGridSpec, "a grid of receivers for a vibration map ([receivers.grid])")
    analysis: AnalysisSpec = section(
        AnalysisSpec, "the analysis options: frequency range, time step, track length and duration, "
        "record length, the dB reference, the criteria and force copies", default=AnalysisSpec())
    outputs: OutputSpec = section(OutputSpec, "what a run writes", default=OutputSpec())

    def to_dict(self) -> dict:
        """Nested dict of plain values (None values left out), loadable again."""
        from railvib.scenario.write import scenario_to_dict

        return scenario_to_dict(self)

    def to_toml(self) -> str:
        """TOML text that :func:`load_scenario` reads back to an equal Scenario."""
        from railvib.scenario.write import to_toml

        return to_toml(self)


# ---------------------------------------------------------------------------
# The key tables, derived from the Specs (what the validator and the docs read)
# ---------------------------------------------------------------------------

TOP_FIELDS = fields_of(Scenario)
SECTIONS = tuple(f.name for f in dataclasses.fields(Scenario) if SECTION in f.metadata)
REQUIRED_SECTIONS = tuple(f.name for f in dataclasses.fields(Scenario)
                          if SECTION in f.metadata and f.metadata[SECTION].required)
TRAIN_FIELDS, TRAIN_TABLES = fields_of(TrainSpec), tables_of(TrainSpec)
#: Keys of one car of a train definition ([[train.cars]]); each is the
#: railvib.vehicle.Car quantity of the same name (railvib.vehicle.car_from_table).
CAR_FIELDS = fields_of(CarSpec)
TRACK_FIELDS, TRACK_TABLES = fields_of(TrackSpec), tables_of(TrackSpec)
#: The keys of the track's component tables and of its joint.
RAIL_FIELDS, PAD_FIELDS, SLEEPER_FIELDS, SUPPORT_FIELDS, JOINT_FIELDS = (
    fields_of(cls) for cls in (RailSpec, PadSpec, SleeperSpec, SupportSpec, JointSpec))
ROUGHNESS_FIELDS = fields_of(RoughnessSpec)
GROUND_FIELDS, GROUND_TABLES = fields_of(GroundSpec), tables_of(GroundSpec)
LAYER_FIELDS, RECEIVER_POINT_FIELDS = fields_of(LayerSpec), fields_of(ReceiverSpec)
RECEIVER_GRID_FIELDS = fields_of(ReceiverGridSpec)
REGION_FIELDS = fields_of(RegionSpec)
ANALYSIS_FIELDS, OUTPUT_FIELDS = fields_of(AnalysisSpec), fields_of(OutputSpec)
