"""What a scenario or a preset resolves to, as text: ``railvib check`` and ``railvib presets --show``.

:func:`resolved_inputs` validates and builds a scenario (without simulating)
and lists every input with the defaults filled in and its unit, the derived
quantities a reviewer checks (train length, rail length and number of
sleepers, simulated and record durations, passage time, band range, ground
model and its numerical settings) and the warnings the inputs already give.
:func:`preset_parameters` lists the parameters of one built-in track, train,
ground, roughness spectrum or scenario.  Both return a list of lines.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

__all__ = ["resolved_inputs", "resolved_sections", "preset_parameters", "PRESET_KINDS"]

#: Units of the fields of the physical objects (railvib.track, railvib.vehicle,
#: railvib.ground, railvib.roughness), SI.
FIELD_UNITS = {
    "youngs_modulus": "Pa", "second_moment_of_area": "m^4", "area": "m^2", "density": "kg/m^3",
    "stiffness": "N/m", "mass": "kg", "sleeper_spacing": "m", "length": "m",
    "body_mass": "kg", "body_pitch_inertia": "kg m^2", "bogie_frame_mass": "kg",
    "bogie_pitch_inertia": "kg m^2", "radius": "m", "bogie_spacing": "m", "axle_spacing": "m",
    "damping": "N s/m", "clearance": "m", "cp": "m/s", "cs": "m/s", "rho": "kg/m^3",
    "thickness": "m", "natural_frequency": "Hz", "modal_mass": "kg", "unsprung_mass": "kg",
    "spring_stiffness": "N/m", "gap": "m", "dip_depth": "m", "dip_length": "m", "position": "m",
    "bending_stiffness": "N m^2", "mass_per_length": "kg/m", "foundation_stiffness": "N/m^2",
}

#: Units of scenario keys whose schema field has none (choices of numbers).
SPEC_UNITS = {"reference_velocity": "m/s"}


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:.6g}"
    if isinstance(value, str):
        return repr(value)
    if value is None:
        return "none"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return str(value)


def _line(indent: int, key: str, value, unit: str = "") -> str:
    return f"{'  ' * indent}{key} = {_value(value)}" + (f" {unit}" if unit and value is not None else "")


def _object_lines(obj, indent: int = 1) -> list[str]:
    """Every field of a (nested) frozen dataclass, with the unit of FIELD_UNITS."""
    lines = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            lines.append(f"{'  ' * indent}{f.name}:")
            lines.extend(_object_lines(value, indent + 1))
        elif isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            for i, item in enumerate(value):
                lines.append(f"{'  ' * indent}{f.name}[{i}]:")
                lines.extend(_object_lines(item, indent + 1))
        elif isinstance(value, np.ndarray):
            lines.append(_line(indent, f.name, tuple(float(x) for x in value), FIELD_UNITS.get(f.name, "")))
        else:
            lines.append(_line(indent, f.name, value, FIELD_UNITS.get(f.name, "")))
    return lines


def _spec_lines(spec, fields, indent: int = 1) -> list[str]:
    """A scenario section (a spec dataclass) with the units of its schema table."""
    lines = []
    for f in dataclasses.fields(spec):
        value = getattr(spec, f.name)
        fld = fields.get(f.name)
        unit = fld.unit if fld is not None and fld.unit else SPEC_UNITS.get(f.name, "")
        if value is None:
            lines.append(f"{'  ' * indent}{f.name} = not set (the default: see the derived quantities)")
        else:
            lines.append(_line(indent, f.name, value, unit))
    return lines


def _track_lines(track) -> list[str]:
    lines = _object_lines(track)
    if math.isinf(track.pad.stiffness):
        lines.append("  (rigid pad: rail and sleeper move together)")
    return lines


def _train_lines(train) -> list[str]:
    lines = [f"  cars = {len(train.cars)}, wheelsets = {train.n_wheelsets}",
             f"  length = {train.length:.6g} m (over couplers)",
             f"  axle span = {train.axle_span:.6g} m",
             f"  total mass = {train.total_mass:.6g} kg"]
    for i, car in enumerate(train.cars):
        lines.append(f"  car[{i}]{' ' + repr(car.name) if car.name else ''}:")
        lines.extend(_object_lines(car, 2))
    return lines


def _ground_lines(layered) -> list[str]:
    lines = []
    for i, layer in enumerate(layered.layers):
        lines.append(f"  layer[{i}]{' (half-space)' if layer.thickness is None else ''}:")
        lines.extend(_object_lines(layer, 2))
    return lines


def _roughness_lines(spectrum) -> list[str]:
    if spectrum is None:
        return ["  smooth rail (no roughness)"]
    lines = [f"  name = {spectrum.name!r}",
             f"  wavelengths = {float(np.min(spectrum.wavelength)):.4g} .. "
             f"{float(np.max(spectrum.wavelength)):.4g} m ({np.size(spectrum.wavelength)} bands)",
             "  band (wavelength m: level dB re 1 um):"]
    lines.extend(f"    {w:.4g}: {lv:.2f}" for w, lv in zip(spectrum.wavelength, spectrum.level))
    return lines


def _derived(built) -> tuple[list[str], list[str]]:
    """Derived quantities and the warnings they give (lines, warnings)."""
    from railvib import hybrid, scenario as sc, spectra, timedomain

    s = built.scenario
    a = s.analysis
    train, track, speed = built.train, built.track, built.speed
    dt = timedomain.DEFAULT_DT if a.dt is None else a.dt
    margin = timedomain.DEFAULT_MARGIN
    span = train.axle_span
    size = timedomain._pass_by_size(speed, span, track.sleeper_spacing, dt, a.duration, a.track_length,
                                    margin)
    n_spacings, rail_length, n_steps = size.n_spacings, size.rail_length, size.n_steps
    simulated = n_steps * dt
    t_v = hybrid.passage_time(train.length, speed) if speed > 0 else None
    record = max(simulated, a.record_duration or 0.0)
    bands = spectra.third_octave_bands(a.fmin, a.fmax)
    lines = [
        f"  train length = {train.length:.6g} m, axle span = {span:.6g} m, speed = {speed:g} m/s",
        f"  passage time t_v = train length / speed = {t_v:.4g} s" if t_v else "  passage time: (speed 0)",
        f"  rail length = {rail_length:.6g} m ({n_spacings} sleeper spacings of "
        f"{track.sleeper_spacing:g} m, {n_spacings + 1} sleepers), margin {margin:g} m at each end",
        f"  simulated time = {simulated:.6g} s ({n_steps} steps of dt = {dt:g} s, "
        f"Nyquist {0.5 / dt:.6g} Hz)",
        f"  record length T = {record:.6g} s (spectra; zero padded beyond the simulated time)"
        + (f", force copies {a.force_copies_before} before / {a.force_copies_after} after"
           if a.force_copies_before or a.force_copies_after else ""),
        f"  frequency resolution = 1 / T = {1.0 / record:.4g} Hz",
        f"  third-octave bands = {bands.nominal[0]:g} .. {bands.nominal[-1]:g} Hz "
        f"({len(bands.nominal)} bands, {bands.lower[0]:.4g} .. {bands.upper[-1]:.4g} Hz)",
        f"  level basis = {'normalised to the passage time t_v' if a.passage_normalisation and t_v else 'averaged over T'}",
        f"  ground model = {s.ground.model!r}",
    ]
    ground = built.ground
    if s.ground.model == "bem25d":
        element, width, cs = sc._bem_mesh_size(s.ground, s.receivers, sc._bem_top_frequency(a))
        lines.append(f"    2.5D BE mesh: element length {element:.4g} m, width {width:.4g} m "
                     f"({math.ceil(width / element)} elements on the surface), shortest shear speed {cs:g} m/s")
    elif s.ground.model == "febe25d":
        lines += ["    " + text for text in ground.describe()]
    else:
        lines.append("    axisymmetric layered half-space, loaded disc radius = "
                     + (f"{a.disc_radius:g} m" if a.disc_radius else "(point load)"))
    slowest = getattr(ground, "slowest_wave_speed", None)
    if slowest:
        n_f = int(round((bands.upper[-1] - bands.lower[0]) * record))
        xs = np.arange(n_spacings + 1) * track.sleeper_spacing
        far = max(float(np.max(np.hypot(x - xs, y))) for x, y in built.receiver_xy)
        step = sc.ground_frequency_step(s.ground, ground, far)
        grid = hybrid.ground_frequency_grid(np.linspace(bands.lower[0], bands.upper[-1], max(n_f, 2)),
                                            far, slowest, step)
        tunnel_default = s.ground.model == "febe25d" and s.ground.frequency_step is None
        lines.append("    ground frequency grid = " + (
            "every analysis frequency" if grid is None
            else f"{grid.size} frequencies, step {grid[1] - grid[0]:.4g} Hz (interpolated between them)")
            + (": the FE-BE default (a phase change of 0.4 pi of the slowest wave over the farthest path "
               "from the load point; ground.frequency_step sets another)" if tunnel_default else ""))
        lines.append(f"    slowest wave speed = {slowest:.4g} m/s, farthest sleeper-receiver distance "
                     f"{far:.4g} m")
    found = []
    copies = a.force_copies_before or a.force_copies_after
    if t_v and not copies and simulated < t_v * (1 - 1e-9):
        found.append(f"the forces will cover {simulated:.3g} s, less than the train's passage time "
                     f"t_v = {t_v:.3g} s: the record misses part of the pass-by, and levels normalised "
                     "to t_v are too low; simulate a longer track or add force copies")
    return lines, found


def _grid_lines(grid) -> list[str]:
    """The receiver grid of a vibration map ([receivers.grid]) in words (none without one)."""
    if grid is None:
        return []
    return [f"  grid (a vibration map): {len(grid.x)} x {len(grid.y)} = {len(grid.x) * len(grid.y)} receivers, "
            f"x = {grid.x[0]:g} .. {grid.x[-1]:g} m ({len(grid.x)} values), y = {grid.y[0]:g} .. "
            f"{grid.y[-1]:g} m ({len(grid.y)} values)",
            "    band map at " + (f"{grid.band:g} Hz" if grid.band is not None
                                  else "the band of the highest level over the grid")]


def resolved_sections(scenario, built=None) -> list[tuple[str, list[str]]]:
    """What :func:`resolved_inputs` prints, as ``(header, lines)`` per section
    (``"[train]"``, ..., ``"derived:"``, ``"warnings:"``); the run report shows the
    same as tables.  ``built``: the scenario built already
    (:func:`railvib.scenario.build`), else it is built here (not simulated).

    Raises what :func:`railvib.scenario.build` raises for a scenario that cannot be built.
    """
    from railvib import scenario as sc

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if built is None:
            built = sc.build(scenario)
        derived, found = _derived(built)
    s = scenario
    train = [_line(1, "speed", s.train.speed, "m/s"),
             _line(1, "preset", s.train.preset) if s.train.preset else "  (cars given in the file)"]
    train += _train_lines(built.train)
    track = _track_lines(built.track)
    track.append("  joint: " + ("none" if built.joint is None else ""))
    if built.joint is not None:
        track += _object_lines(built.joint, 2)
    rough = [_line(1, "seed", s.roughness.seed)] + _roughness_lines(built.roughness)
    ground = [_line(1, "model", s.ground.model)]
    if s.ground.model == "febe25d":
        ground += [_line(1, "tunnel", s.ground.preset) if s.ground.preset else _line(1, "mesh", s.ground.mesh),
                   "  the (slowest) soil around the tunnel (boundary elements):"]
    ground += _ground_lines(sc._layered_ground(s.ground))
    texts = [str(w.message) for w in caught] + found
    return [
        ("[train]", train),
        ("[track]" + (f" (preset {s.track.preset!r}, with the file's overrides if any)"
                      if s.track.preset else ""), track),
        ("[roughness]" + (f" (preset {s.roughness.preset!r})" if s.roughness.preset else ""), rough),
        ("[ground]" + (f" (preset {s.ground.preset!r})" if s.ground.preset else ""), ground),
        ("[receivers]", [f"  {r.name}: x = {r.x:g} m, y = {r.y:g} m" for r in s.receivers]
         + _grid_lines(s.receiver_grid)),
        ("[analysis]", _spec_lines(s.analysis, sc.ANALYSIS_FIELDS)),
        ("[outputs]", _spec_lines(s.outputs, sc.OUTPUT_FIELDS)),
        ("derived:", derived),
        ("warnings:", [f"  - {t}" for t in texts] if texts else ["  (none)"]),
    ]


def resolved_inputs(scenario) -> list[str]:
    """The lines ``railvib check`` prints for a validated scenario (builds, does not simulate).

    Raises what :func:`railvib.scenario.build` raises for a scenario that cannot be built.
    """
    s = scenario
    lines = [f"scenario {s.name!r}" + (f": {s.description}" if s.description else "")]
    for header, body in resolved_sections(scenario):
        lines += ["", header] + body
    return lines


#: Kinds of preset ``railvib presets --show`` knows.
PRESET_KINDS = ("tracks", "trains", "grounds", "roughness", "scenarios")


def _preset_table() -> dict[str, list[tuple[str, str]]]:
    """name -> [(kind, name)] for every preset (a name may be in two kinds)."""
    from railvib import scenario as sc

    table: dict[str, list[tuple[str, str]]] = {}
    presets = sc.list_presets()
    for kind in PRESET_KINDS:
        for name in presets[kind]:
            table.setdefault(name, []).append((kind, name))
    return table


def preset_parameters(name: str) -> list[str]:
    """The parameters of every built-in preset called ``name`` (track, train,
    ground, roughness spectrum or scenario), with units.

    Raises ValueError naming the known presets (and the closest one) for an unknown name.
    """
    from railvib import presets, scenario as sc

    table = _preset_table()
    if name not in table:
        raise ValueError(f"preset = {name!r}: unknown{sc._suggest(name, table)}; known presets: "
                         + ", ".join(sorted(table)))
    lines: list[str] = []
    for kind, _ in table[name]:
        if lines:
            lines.append("")
        if kind == "tracks":
            lines.append(f"track {name!r}:")
            lines += _track_lines(getattr(presets, sc.TRACK_PRESETS[name])())
        elif kind == "trains":
            lines.append(f"train {name!r}:")
            lines += _train_lines(getattr(presets, sc.TRAIN_PRESETS[name])())
        elif kind == "grounds":
            lines.append(f"ground {name!r}:")
            try:
                lines += _ground_lines(presets.ground(name))
            except (TypeError, ValueError) as exc:  # a preset that needs an option
                lines.append(f"  ({' '.join(str(exc).split())})")
        elif kind == "roughness":
            lines.append(f"roughness {name!r}:")
            lines += _roughness_lines(sc._build_roughness(sc.RoughnessSpec(preset=name)))
        else:
            lines.append(f"scenario {name!r} (railvib check --preset {name} for the derived quantities):")
            lines += ["  " + t for t in sc.builtin_scenario(name).to_toml().splitlines()
                      if t and not t.startswith("#")]
    return lines
