"""Reading the sections of a scenario file into Specs, and the whole file into a Scenario.

One parser per section checks its table against the keys of its Spec
(:mod:`railvib.scenario.schema`, :func:`railvib.scenario.values._check_table`), then
the relations between keys (a preset or a definition from scratch, a roughness table
of equal lengths, ...) and the physical checks of the railvib constructors.
:func:`_validate` runs them all, then the checks of the whole scenario
(:mod:`railvib.scenario.checks`), and raises every problem found as one
:class:`railvib.scenario.values.ScenarioError`.
"""

from __future__ import annotations

import math
from typing import Any

from railvib.scenario.build import (_build_joint, _build_layer, _build_roughness, _build_track,
                                   _build_tunnel_alone)
from railvib.scenario.checks import _check_bem_mesh, _check_run_inputs, _check_tunnel_mesh
from railvib.scenario.schema import (ANALYSIS_FIELDS, AXISYMMETRIC_MODELS, CAR_FIELDS, GROUND_FIELDS,
                                     GROUND_TABLES, JOINT_FIELDS, LAYER_FIELDS, OUTPUT_FIELDS, REGION_FIELDS,
                                     PAD_FIELDS, RAIL_FIELDS, RECEIVER_POINT_FIELDS,
                                     MAX_GRID_RECEIVERS, RECEIVER_GRID_FIELDS, RECEIVER_SET_FIELDS,
                                     RECEIVER_SET_TABLES, REQUIRED_SECTIONS, ROUGHNESS_FIELDS,
                                     SECTIONS, SLEEPER_FIELDS, SUPPORT_FIELDS, TOP_FIELDS,
                                     TRACK_FIELDS, TRACK_PRESETS, TRACK_TABLES, TRAIN_FIELDS,
                                     TRAIN_PRESETS, TRAIN_TABLES, TUNNEL_PRESETS, _ISO2631_FACTOR_NAMES, AnalysisSpec,
                                     CarSpec, Field, GroundSpec, JointSpec, LayerSpec, OutputSpec,
                                     PadSpec, RailSpec, ReceiverGridSpec, ReceiverSpec, RegionSpec, RoughnessSpec,
                                     Scenario,
                                     SleeperSpec, SupportSpec, TrackSpec, TrainSpec,
                                     _ground_preset_names)
from railvib.scenario.values import (_NOVALUE, ScenarioError, _check_table, _Collector,
                                     _accepted, _is_number, _ok, _physics_error, _suggest,
                                     _type_name)
from railvib.vehicle import CAR_KEYS_NAMED_OTHERWISE, car_from_table, car_key_hint


def _each_table(path: str, items: list, fields, err: _Collector):
    """(index, key path, checked values or None) of each table of a list of tables."""
    for i, item in enumerate(items):
        item_path = f"{path}[{i}]"
        yield i, item_path, _check_table(item_path, item, fields, err)


def _train(raw, err: _Collector) -> TrainSpec | None:
    vals = _check_table("train", raw, TRAIN_FIELDS, err, tables=TRAIN_TABLES)
    if vals is None:
        return None
    cars_raw = vals.pop("cars", None)
    cars: tuple[CarSpec, ...] | None = None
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
        accepted: list[CarSpec] = []
        for i, car in enumerate(cars_raw):
            cv = _check_table(f"train.cars[{i}]", _not_car_keys(f"train.cars[{i}]", car, err),
                              CAR_FIELDS, err)
            if _ok(cv) and _car_is_buildable(f"train.cars[{i}]", cv, err):
                accepted.append(CarSpec(**cv))
        if len(accepted) != len(cars_raw):
            return None
        cars = tuple(accepted)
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
    return _accepted(path, values, car_from_table, err) is not None


#: The component tables of a track: name -> (keys, Spec).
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
    return _accepted("track", spec, _build_track, err)  # the physical checks of railvib.track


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
    return _accepted("track.joint", JointSpec(**vals), _build_joint, err)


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
    return _accepted("roughness", RoughnessSpec(**vals), _build_roughness, err)


def _ground(raw, err: _Collector) -> GroundSpec | None:
    vals = _check_table("ground", raw, GROUND_FIELDS, err, tables=GROUND_TABLES)
    if vals is None:
        return None
    layers_raw = vals.pop("layers", None)
    regions_raw = vals.pop("regions", None)
    ok = _ok(vals)
    preset = vals["preset"]
    if preset in TUNNEL_PRESETS and vals["model"] != "febe25d":
        err.add("ground.preset", preset, "is a tunnel: it needs ground.model = 'febe25d'")
        return None
    for key in ("element_length", "width"):
        if vals[key] is not None and vals["model"] not in ("bem25d", "febe25d"):
            err.add(f"ground.{key}", vals[key], f"only for ground.model = 'bem25d' or 'febe25d' (here "
                    f"{vals['model']!r})")
            ok = False
    tunnel = vals["model"] == "febe25d"
    ok = _tunnel_keys(vals, layers_raw, err) and ok
    if tunnel:
        regions = _regions(regions_raw, vals, err)
        if not ok or regions is None:
            return None
        return _accepted("ground.mesh" if vals["mesh"] else "ground",
                         GroundSpec(**{k: vals[k] for k in GROUND_FIELDS}, regions=regions or None),
                         _build_tunnel_alone, err)
    if regions_raw is not None:
        err.add("ground.regions", _NOVALUE, "only for ground.model = 'febe25d' with ground.mesh")
        ok = False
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
    layers: tuple[LayerSpec, ...] | None = None
    if layers_raw is not None:
        if not isinstance(layers_raw, list) or not layers_raw:
            err.add("ground.layers", layers_raw,
                    "must be a non-empty list of tables {thickness, cp, cs, rho, loss_factor}")
            return None
        accepted: list[LayerSpec] = []
        n = len(layers_raw)
        for i, path, lv in _each_table("ground.layers", layers_raw, LAYER_FIELDS, err):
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
            spec = _accepted(path, LayerSpec(**lv), _build_layer, err)
            if spec is None:
                ok = False
                continue
            accepted.append(spec)
        layers = tuple(accepted)
    if not ok:
        return None
    return GroundSpec(model=vals["model"], preset=preset,
                      upper_layer_thickness=vals["upper_layer_thickness"], layers=layers,
                      element_length=vals["element_length"], width=vals["width"],
                      frequency_step=vals["frequency_step"])


#: The keys of a tunnel (ground.model = 'febe25d'), and those of one tunnel preset only.
_TUNNEL_KEYS = ("ground", "depth", "n_around", "wall_thickness", "wall_density", "invert_height", "section_frequency",
                "section_wavenumber")
_TUNNEL_PRESET_KEYS = {"wall_thickness": "convurt_tunnel", "wall_density": "convurt_tunnel",
                       "invert_height": "convurt_tunnel"}


_SOLID_KEYS, _SOIL_KEYS = ("young", "poisson", "density"), ("cp", "cs", "rho")


def _regions(raw, vals: dict, err: _Collector):
    """The [[ground.regions]] of a mesh file (a tuple, () without a mesh), or None if wrong."""
    if vals["mesh"] is None:
        if raw is not None:
            err.add("ground.regions", _NOVALUE, "only with ground.mesh (a tunnel preset has its materials)")
            return None
        return ()
    if not isinstance(raw, list) or not raw:
        err.add("ground.regions", _NOVALUE, "missing: ground.mesh needs [[ground.regions]], one per physical "
                "group of the file: name and young, poisson, density (FE) or cp, cs, rho (BE soil), "
                "loss_factor")
        return None
    out = []
    for i, path, rv in _each_table("ground.regions", raw, REGION_FIELDS, err):
        if not _ok(rv):
            return None
        solid = [k for k in _SOLID_KEYS if rv[k] is not None]
        soil = [k for k in _SOIL_KEYS if rv[k] is not None]
        if bool(solid) == bool(soil) or (solid and len(solid) < 3) or (soil and len(soil) < 3):
            err.add(path, _NOVALUE, "give young, poisson and density (an FE material) or cp, cs and rho (a BE "
                    "soil), not a mix")
            return None
        out.append(RegionSpec(**rv))
    return tuple(out)


def _tunnel_keys(vals: dict, layers_raw, err: _Collector) -> bool:
    """The relations of the tunnel keys (ground.model = 'febe25d'); False if one is wrong."""
    ok = True
    model, preset = vals["model"], vals["preset"]
    if model != "febe25d":
        for key in _TUNNEL_KEYS + ("mesh", "load"):
            if vals[key] is not None:
                err.add(f"ground.{key}", vals[key], f"only for ground.model = 'febe25d' (a tunnel; here "
                        f"{model!r})")
                ok = False
        return ok
    if vals["mesh"] is not None:
        if preset is not None:
            err.add("ground.mesh", vals["mesh"], "give either ground.preset (a tunnel preset) or ground.mesh, "
                    "not both")
            return False
        for key in _TUNNEL_KEYS[:5] + ("invert_height", "element_length", "width"):
            if vals.get(key) is not None:
                err.add(f"ground.{key}", vals[key], "only for a tunnel preset: a mesh file gives the section")
                ok = False
        if vals["load"] is not None and len(vals["load"]) != 2:
            err.add("ground.load", list(vals["load"]), "must be [y, z], m")
            ok = False
        return ok
    for key in ("load",):
        if vals[key] is not None:
            err.add(f"ground.{key}", list(vals[key]), "only with ground.mesh")
            ok = False
    if preset is None:
        if not err.suggested & {"ground.preset"}:
            err.add("ground.preset", _NOVALUE, "missing: ground.model = 'febe25d' needs a tunnel preset, "
                    "one of " + ", ".join(map(repr, TUNNEL_PRESETS)) + ", or a mesh file (ground.mesh)")
        return False
    if preset not in TUNNEL_PRESETS:
        err.add("ground.preset", preset, "must be a tunnel preset with ground.model = 'febe25d': one of "
                + ", ".join(map(repr, TUNNEL_PRESETS)) + _suggest(preset, tuple(TUNNEL_PRESETS)))
        return False
    for key in ("upper_layer_thickness",):
        if vals[key] is not None:
            err.add(f"ground.{key}", vals[key], f"not for a tunnel (ground.model = 'febe25d'): the tunnel "
                    f"preset {preset!r} has its own ground")
            ok = False
    if layers_raw is not None:
        err.add("ground.layers", _NOVALUE, f"not for a tunnel (ground.model = 'febe25d'): the tunnel preset "
                f"{preset!r} has its own ground")
        ok = False
    for key, only in _TUNNEL_PRESET_KEYS.items():
        if vals[key] is not None and preset != only:
            err.add(f"ground.{key}", vals[key], f"only for ground.preset = {only!r} (here {preset!r})")
            ok = False
    if vals["ground"] == "full_space":
        err.add("ground.ground", "full_space", "a scenario's receivers are on the ground surface, which a "
                "full space does not have: use 'half_space' (the Python API, e.g. "
                "railvib.presets.pip_tunnel('full_space'), takes receivers at any depth)")
        ok = False
    if vals["wall_thickness"] is not None and not vals["wall_thickness"] < 1.953:
        err.add("ground.wall_thickness", vals["wall_thickness"], "must be < 1.953 m, the external radius of "
                "the CONVURT tunnel")
        ok = False
    return ok


def _receiver_points(path: str, raw, middle, err: _Collector) -> list[ReceiverSpec] | None:
    """The receivers of a list of point tables (``[[receivers]]`` or ``[[receivers.points]]``);
    ``middle(key path)`` gives the default x (the middle of the track) or None after an error."""
    if not isinstance(raw, list) or not raw:
        err.add(path, raw, "must be a non-empty list of points (tables with x, y, name)")
        return None
    out, ok = [], True
    for i, item_path, pv in _each_table(path, raw, RECEIVER_POINT_FIELDS, err):
        if not _ok(pv):
            ok = False
            continue
        x = pv["x"] if pv["x"] is not None else middle(f"{item_path}.x")
        if x is None:
            ok = False
            continue
        name = pv["name"] if pv["name"] is not None else f"R{i + 1}"
        out.append(ReceiverSpec(name=name, x=x, y=pv["y"]))
    return out if ok else None


def _receiver_grid(raw, err: _Collector) -> ReceiverGridSpec | None:
    """``[receivers.grid]``: the axes (non-empty, finite, strictly increasing, as
    railvib.maps.receiver_grid) and at most MAX_GRID_RECEIVERS points."""
    from railvib import maps

    vals = _check_table("receivers.grid", raw, RECEIVER_GRID_FIELDS, err)
    if not _ok(vals):
        return None
    try:
        maps.receiver_grid(vals["x"], vals["y"])
    except ValueError as exc:
        _physics_error("receivers.grid", exc, err)
        return None
    n = len(vals["x"]) * len(vals["y"])
    if n > MAX_GRID_RECEIVERS:
        err.add("receivers.grid", _NOVALUE, f"{len(vals['x'])} x {len(vals['y'])} = {n} points: at most "
                f"{MAX_GRID_RECEIVERS} (railvib.scenario.schema.MAX_GRID_RECEIVERS, about 0.1 s of CPU "
                "each at 250 Hz); take fewer x or y values")
        return None
    return ReceiverGridSpec(**vals)


def _check_grid(grid: ReceiverGridSpec, ground: GroundSpec, analysis: AnalysisSpec, err: _Collector) -> None:
    """The grid against the ground model (axisymmetric: a map evaluates the ground by
    distance) and its band against the analysis bands."""
    if ground.model not in AXISYMMETRIC_MODELS:
        err.add("receivers.grid", _NOVALUE, f"a vibration map needs an axisymmetric ground model "
                f"({', '.join(map(repr, AXISYMMETRIC_MODELS))}), whose mobilities depend on the "
                f"distance only; ground.model = {ground.model!r} would be evaluated at every "
                "sleeper-receiver pair of the grid")
    if grid.band is not None:
        from railvib import spectra

        nominal = spectra.third_octave_bands(analysis.fmin, analysis.fmax).nominal
        if not any(math.isclose(grid.band, c, rel_tol=1e-9) for c in nominal):
            err.add("receivers.grid.band", grid.band, "must be the nominal centre of an analysis band, "
                    "one of " + ", ".join(f"{c:g}" for c in nominal) + " Hz (analysis.fmin "
                    f"{analysis.fmin:g} to fmax {analysis.fmax:g} Hz)")


def _receivers(raw, track_length, err: _Collector) -> tuple[ReceiverSpec, ...] | None:
    def middle(path):
        if track_length is None:
            if err.suggested & _TRACK_LENGTH_KEYS:
                return None  # a misspelt analysis section or track_length: reported already
            err.add(path, _NOVALUE, "missing: give x (m along the track), or "
                    "analysis.track_length so that the receiver lies at the middle of the track")
            return None
        return 0.5 * track_length

    out: list[ReceiverSpec] | None
    if isinstance(raw, dict):
        vals = _check_table("receivers", raw, RECEIVER_SET_FIELDS, err,
                            tables=tuple(name for name, _, _ in RECEIVER_SET_TABLES))
        if not _ok(vals):
            return None
        points = vals.pop("points", None)
        vals.pop("grid", None)  # read by _receiver_grid
        if points is not None:
            if vals["distances"] is not None or vals["x"] is not None:
                err.add("receivers.points", _NOVALUE, "give either receivers.distances (with x) or "
                        "[[receivers.points]], not both")
                return None
            out = _receiver_points("receivers.points", points, middle, err)
        elif vals["distances"] is None:
            if "grid" in raw:
                err.add("receivers", _NOVALUE, "a receiver grid ([receivers.grid]) comes with plain "
                        "receivers: give receivers.distances or [[receivers.points]] too (the "
                        "report's receiver tables, criteria and figures are of the plain receivers)")
            elif not err.suggested & {"receivers.distances", "receivers.points"}:
                err.add("receivers.distances", _NOVALUE, "missing (required: a list of numbers in m, "
                        "or the points as [[receivers.points]])")
            return None
        else:
            x = vals["x"] if vals["x"] is not None else middle("receivers.x")
            if x is None:
                return None
            out = [ReceiverSpec(name=f"y={d:g} m", x=x, y=d) for d in vals["distances"]]
    elif isinstance(raw, list):
        for i, item in enumerate(raw):
            if isinstance(item, dict) and "grid" in item:
                # [receivers.grid] after [[receivers]] points is a table of the last point in TOML
                err.add(f"receivers[{i}].grid", _NOVALUE, "a receiver grid needs the table form of "
                        "receivers: [receivers] with distances (and x), or the points as "
                        "[[receivers.points]], and then [receivers.grid]")
                return None
        out = _receiver_points("receivers", raw, middle, err)
    else:
        err.add("receivers", raw, "must be a table {distances = [...]} or a list of points "
                f"[[receivers]] with x, y, name; not {_type_name(raw)}")
        return None
    if out is None:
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
        fields["iso2631_multiplying_factor"] = Field("str", choices=_ISO2631_FACTOR_NAMES)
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


def _validate(data: dict, default_name: str) -> Scenario:
    err = _Collector()
    tv = _check_table("", data, TOP_FIELDS, err, tables=SECTIONS)
    assert tv is not None  # data is a table (a parsed TOML document)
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
    grid_raw = data["receivers"].get("grid") if isinstance(data.get("receivers"), dict) else None
    receiver_grid = _receiver_grid(grid_raw, err) if grid_raw is not None else None
    if receiver_grid is not None and ground is not None and analysis is not None:
        _check_grid(receiver_grid, ground, analysis, err)
    outputs = _outputs(data.get("outputs"), err)
    if ground is not None and receivers is not None and analysis is not None and ground.model == "bem25d":
        _check_bem_mesh(ground, receivers, analysis, err)
    if ground is not None and receivers is not None and analysis is not None and ground.model == "febe25d":
        _check_tunnel_mesh(ground, receivers, analysis, err)
    if ground is not None and receivers is not None and analysis is not None:
        if ground.model in AXISYMMETRIC_MODELS and analysis.disc_radius is None \
                and not err.suggested & {"analysis", "analysis.disc_radius"}:
            for i, r in enumerate(receivers):
                if r.y == 0.0:
                    raw_r = data["receivers"]
                    points = isinstance(raw_r, dict) and "points" in raw_r
                    err.add(f"receivers{'.points' if points else ''}[{i}].y", r.y,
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
        # a section parser that returns None has recorded why
        assert (train is not None and track is not None and roughness is not None
                and ground is not None and receivers is not None and analysis is not None
                and outputs is not None)
        scenario = Scenario(name=tv["name"] if tv["name"] is not None else default_name,
                            description=tv["description"], train=train, track=track,
                            roughness=roughness, ground=ground, receivers=receivers,
                            receiver_grid=receiver_grid, analysis=analysis, outputs=outputs)
        raw_receivers = data["receivers"]
        points = isinstance(raw_receivers, dict) and "points" in raw_receivers
        _check_run_inputs(scenario, isinstance(raw_receivers, dict) and not points, err,
                          points_path="receivers.points" if points else "receivers")
    if err.errors:
        name = tv.get("name")  # a bad or misspelt name must not garble the header
        raise ScenarioError(err.errors, source=f"scenario {name if isinstance(name, str) and name else default_name!r}")
    assert scenario is not None  # no errors
    return scenario
