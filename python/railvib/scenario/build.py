"""The physical objects of a validated scenario, from the library presets.

:func:`build` gives a :class:`BuiltScenario` (the train, the track, the roughness,
the joint, the ground and the receivers); the ``_build_*`` steps are also what the
loader runs to check a section with the constructors of :mod:`railvib.track`,
:mod:`railvib.roughness` and :mod:`railvib.ground`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, cast

from railvib.scenario.schema import (BEM_WIDTH_MARGIN, TRACK_PRESETS, TRAIN_PRESETS, TUNNEL_PRESETS,
                                     GroundSpec,
                                     JointSpec, LayerSpec, RoughnessSpec, Scenario, TrackSpec,
                                     TrainSpec)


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
    rails: dict[str, Any] = {} if spec.rails is None else {"rails": spec.rails}
    # a missing sleeper_spacing (None) is reported by Track's own check
    return Track(rail=Rail(**given(spec.rail)), pad=RailPad(**given(spec.pad)),
                 sleeper=Sleeper(**given(spec.sleeper)), support=Support(**given(spec.support)),
                 sleeper_spacing=cast(float, spec.sleeper_spacing), **rails)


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
        assert spec.wavelength is not None and spec.level is not None  # a table (the loader checks)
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
    kwargs: dict[str, Any] = {}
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

    if spec.model == "febe25d":  # a tunnel: its own soil, the half-space outside the lining
        return gr.LayeredHalfspace((_tunnel_soil(spec),))
    if spec.preset is not None:
        options = {}
        if spec.upper_layer_thickness is not None:
            options["upper_layer_thickness"] = spec.upper_layer_thickness
        return gr.ground(spec.preset, **options)
    assert spec.layers is not None  # either a preset or layers (the loader checks)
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


def _tunnel_preset(spec: GroundSpec):
    """The railvib.presets function of a tunnel preset (ground.model = 'febe25d')."""
    from railvib import presets

    assert spec.preset is not None and spec.preset in TUNNEL_PRESETS  # the loader checks
    return getattr(presets, TUNNEL_PRESETS[spec.preset])


def _mesh_materials(spec: GroundSpec):
    """(materials, soils) by physical-group name of a tunnel's mesh file ([[ground.regions]])."""
    from railvib.ground import Layer
    from railvib.ground.febe25d import SolidMaterial

    materials, soils = {}, {}
    for r in spec.regions or ():
        if r.young is not None:
            assert r.poisson is not None and r.density is not None  # the loader checks
            materials[r.name] = SolidMaterial(r.young, r.poisson, r.density, r.loss_factor)
        else:
            assert r.cp is not None and r.cs is not None and r.rho is not None  # the loader checks
            soils[r.name] = Layer(None, r.cp, r.cs, r.rho, r.loss_factor)
    return materials, soils


def _build_tunnel_mesh(spec: GroundSpec, f_max: float | None = None):
    """The FE-BE model of a tunnel's mesh file (railvib.ground.mesh_io.read_msh)."""
    from railvib.ground import mesh_io

    assert spec.mesh is not None
    materials, soils = _mesh_materials(spec)
    return mesh_io.read_msh(spec.mesh, materials, soils, load=spec.load, f_max=f_max)


def _tunnel_soil(spec: GroundSpec):
    """The soil (a railvib.ground.Layer) of a tunnel preset, or the slowest soil of a mesh file."""
    from railvib import presets

    if spec.mesh is not None:
        return min(_mesh_materials(spec)[1].values(), key=lambda layer: layer.cs)

    assert spec.preset is not None  # the loader checks
    return getattr(presets, TUNNEL_PRESETS[spec.preset] + "_soil")()


def _tunnel_depth(spec: GroundSpec) -> float:
    """Depth of the tunnel axis, m: as given or the preset's default."""
    import inspect

    if spec.depth is not None:
        return spec.depth
    return float(inspect.signature(_tunnel_preset(spec)).parameters["depth"].default)


def _tunnel_mesh_size(spec: GroundSpec, receivers, fmax: float) -> tuple[float, float, float]:
    """(element length, width) of the BE surface mesh over a tunnel, m: as given, or the mesh
    rule at ``fmax`` and the farthest receiver plus BEM_WIDTH_MARGIN on each side (at least
    twice the depth of the axis); and the soil's shear speed, m/s."""
    from railvib.ground import bem25d

    cs = _tunnel_soil(spec).cs
    element = spec.element_length if spec.element_length is not None else bem25d.max_element_length(cs, fmax)
    width = spec.width
    if width is None:
        width = max(2.0 * (max(abs(r.y) for r in receivers) + BEM_WIDTH_MARGIN), 2.0 * _tunnel_depth(spec))
    return element, width, cs


def _build_tunnel(spec: GroundSpec, element_length: float, width: float):
    """The FE-BE tunnel (railvib.ground.febe25d.Model) of a ground spec with model 'febe25d'."""
    options: dict[str, Any] = {"surface_element_length": element_length, "surface_width": width}
    if spec.preset == "pip_tunnel":
        options["ground"] = spec.ground or "half_space"
    for name in ("depth", "n_around", "wall_thickness", "wall_density", "invert_height"):
        if getattr(spec, name) is not None:
            options[name] = getattr(spec, name)
    return _tunnel_preset(spec)(**options)


def _build_tunnel_alone(spec: GroundSpec):
    """The loader's check of a tunnel spec: the tunnel built with a coarse surface mesh (the
    mesh of the run follows from the receivers and analysis.fmax)."""
    if spec.mesh is not None:
        return _build_tunnel_mesh(spec)
    depth = _tunnel_depth(spec)
    return _build_tunnel(spec, spec.element_length or depth / 4.0, spec.width or 4.0 * depth)


def _build_ground(spec: GroundSpec, receivers=None, fmax: float | None = None):
    if spec.model == "febe25d" and spec.mesh is not None:
        return _build_tunnel_mesh(spec)
    if spec.model == "febe25d":
        assert fmax is not None  # the mesh rule of the surface is set at fmax
        element, width, _ = _tunnel_mesh_size(spec, receivers, fmax)
        return _build_tunnel(spec, element, width)
    lh = _layered_ground(spec)
    if spec.model != "bem25d":
        return lh
    import warnings

    from railvib.ground import bem25d

    assert fmax is not None  # the mesh rule of a 2.5D BE ground is set at fmax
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
    assert spec.cars is not None  # either a preset or cars (the loader checks)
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


#: The phase change (rad) of the slowest wave between the frequencies at which an FE-BE
#: tunnel is evaluated by default (the phase rule of railvib.hybrid.ground_frequency_grid).
TUNNEL_PHASE_STEP = 0.4 * math.pi


def ground_frequency_step(spec: GroundSpec, ground, max_distance: float) -> float | None:
    """The step (Hz) of the frequency grid on which a scenario's ground is evaluated.

    ``ground.frequency_step`` when given.  For an FE-BE tunnel (``model =
    'febe25d'``) without it: the step at which the slowest wave of ``ground``
    (its ``slowest_wave_speed``, m/s) changes phase by ``TUNNEL_PHASE_STEP``
    over the farthest path from the tunnel's load point to a receiver,
    ``hypot(max_distance, load depth)`` (``max_distance``: the farthest
    horizontal sleeper-receiver distance, m): the rule of
    :func:`railvib.hybrid.ground_frequency_grid` without its 0.25 Hz cap, and
    used at any number of analysis frequencies, since each frequency of an
    FE-BE ground costs minutes (a PiP tunnel 20 m deep, receivers 20 m across and
    50 m along the track: about 0.95 Hz).  None otherwise (the automatic rule).
    """
    if spec.frequency_step is not None or spec.model != "febe25d":
        return spec.frequency_step
    load_y, load_z = ground.section.nodes[ground.load_node]
    depth = 0.0 if ground.full_space else float(load_z) - float(ground.surface_depth)
    return tunnel_frequency_step(float(ground.slowest_wave_speed), max_distance, depth)


def tunnel_frequency_step(slowest_speed: float, max_distance: float, depth: float) -> float:
    """The FE-BE default step (Hz): ``slowest_speed`` (m/s) changes phase by
    ``TUNNEL_PHASE_STEP`` over ``hypot(max_distance, depth)`` (m)."""
    path = math.hypot(max_distance, depth)
    return TUNNEL_PHASE_STEP / (2 * math.pi) * slowest_speed / max(path, 1e-9)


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
