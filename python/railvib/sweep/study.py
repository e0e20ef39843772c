"""Study files: a base scenario and what varies, expanded to validated cases.

A study is TOML::

    base = "soft_regular"          # a built-in scenario or a path (relative to the study file)
    realisations = 2               # roughness seeds per case (optional): seed, seed + 1, ...
    [set]                          # applied to every case (optional)
    "analysis.fmax" = 80.0
    [grid]                         # every combination
    "train.speed" = [10.0, 13.9, 20.0]
    "track.pad.stiffness" = [1.0e8, 2.0e8]
    [cases]                        # zipped lists (all of one length), combined with the grid
    "ground.layers[0].cs" = [100.0, 150.0]
    "ground.layers[0].cp" = [200.0, 300.0]

Keys are scenario key paths: ``section.key``, ``section.table.key`` and
``section.list[i].key`` for the lists of tables (``ground.layers``,
``train.cars``, ``receivers``).  Every path is checked against the scenario
schema (:mod:`railvib.scenario.schema`) and every value against the declaration
of its key, before any work; then each case is a whole scenario validated by
:mod:`railvib.scenario` (a case that breaks a range or a check of the whole
scenario is refused with its parameters named).  All problems are collected in
one :class:`StudyError`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path

from railvib import scenario as sc
from railvib.scenario import schema
from railvib.scenario.values import _BAD, ScenarioError, _check_value, _Collector, _suggest

__all__ = ["Study", "Case", "StudyError", "load_study", "resolve_key"]

#: Top-level keys of a study file.
STUDY_KEYS = ("base", "name", "realisations", "set", "grid", "cases")
#: Most cases a study may expand to (a typing slip in a grid multiplies quickly).
MAX_CASES = 10000


class StudyError(ScenarioError):
    """A study that cannot be run (a ``ValueError``).  ``errors``: one message per problem."""

    def __init__(self, errors, source: str = "study"):
        super().__init__(errors, source)


@dataclass(frozen=True)
class Case:
    """One case of a study: its index, the varied parameters (key path -> value) and the scenario."""

    index: int
    parameters: dict
    scenario: sc.Scenario

    @property
    def key(self) -> str:
        """A content hash of the case's scenario and the railvib version (names its result)."""
        from railvib import __version__

        text = json.dumps({"version": __version__, "scenario": _canonical(self.scenario.to_dict())},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def label(self) -> str:
        """The parameters in words: ``train.speed = 10, track.pad.stiffness = 1e+08``."""
        return ", ".join(f"{k} = {schema._fmt(v)}" for k, v in self.parameters.items()) or "the base scenario"


@dataclass(frozen=True)
class Study:
    """A validated study: the base scenario, the varied key paths and the cases."""

    name: str
    base: sc.Scenario
    varied: tuple[str, ...]
    cases: tuple[Case, ...]
    text: str = ""
    #: Roughness realisations per case (``realisations``; 1 without): the seeds vary
    #: fastest, so cases ``k * realisations ... (k + 1) * realisations - 1`` are one case's.
    realisations: int = 1
    #: The study as an array: (name, values) per axis in the order the cases run through
    #: them (the last fastest): each grid key, then ``"cases"`` (the index into the zipped
    #: lists) and ``"roughness.seed"`` (the realisations); case index = its flat position.
    axes: tuple = ()


def _canonical(value):
    """Nested data with tuples as lists (for hashing as JSON)."""
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return value


# ---------------------------------------------------------------------------
# Key paths against the schema
# ---------------------------------------------------------------------------

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


def _section_keys(spec) -> dict:
    """Names of a Spec's keys and nested tables -> Field or Table."""
    out = dict(schema.fields_of(spec))
    for f in dataclasses.fields(spec):
        if schema.TABLE in f.metadata:
            out[f.name] = f.metadata[schema.TABLE]
    return out


def _top_keys() -> dict:
    out = dict(schema.TOP_FIELDS)
    for f in dataclasses.fields(schema.Scenario):
        if schema.SECTION in f.metadata:
            out[f.name] = f.metadata[schema.SECTION]
    return out


def resolve_key(path: str):
    """The :class:`railvib.scenario.schema.Field` of a scenario key path, and the parsed path.

    Returns ``(field, parts)`` with ``parts`` a list of ``(name, index or None)``.
    Raises ValueError naming the path, what is allowed there and a "did you mean".
    """
    if not isinstance(path, str) or not path:
        raise ValueError(f"key path {path!r}: must be a non-empty string such as 'train.speed'")
    raw = path.split(".")
    parts = []
    for p in raw:
        m = _PART.match(p)
        if not m:
            raise ValueError(f"{path!r}: {p!r} is not a key name (letters, digits, _; "
                             "optionally an index [i] for a list of tables)")
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    level = _top_keys()
    where = "the scenario"
    for depth, (name, index) in enumerate(parts):
        done = ".".join(raw[:depth]) or where
        if name not in level:
            raise ValueError(f"{path!r}: unknown key {name!r} in {done}; the keys there are "
                             f"{', '.join(sorted(level))}" + _suggest(name, tuple(level)))
        item = level[name]
        last = depth == len(parts) - 1
        if isinstance(item, schema.Field):
            if index is not None:
                raise ValueError(f"{path!r}: {name!r} is a single key, not a list of tables: no [{index}]")
            if not last:
                raise ValueError(f"{path!r}: {name!r} is a key ({item.allowed()}), not a table")
            return item, parts
        spec, many = item.spec, item.many
        if name == "receivers" and index is None and not last:  # the {distances = [...], x = ...} form
            level = dict(schema.RECEIVER_SET_FIELDS)
            continue
        if many and index is None:
            raise ValueError(f"{path!r}: {name!r} is a list of tables: give an index, e.g. {name}[0]")
        if not many and index is not None:
            raise ValueError(f"{path!r}: {name!r} is a table, not a list: no [{index}]")
        if last:
            raise ValueError(f"{path!r}: names a whole table; give one of its keys: "
                             f"{', '.join(sorted(_section_keys(spec)))}")
        level = _section_keys(spec)
    raise AssertionError("unreachable")  # pragma: no cover


def _set_path(data: dict, parts, value, path: str) -> None:
    """Set ``value`` at the key path ``parts`` in a scenario's nested dict (tables created as needed)."""
    node = data
    for depth, (name, index) in enumerate(parts):
        last = depth == len(parts) - 1
        if last:
            node[name] = value
            return
        if name == "receivers" and index is None:
            current = node.get("receivers")
            if not isinstance(current, dict):  # points in the base: replaced by the set form
                xs = {p.get("x") for p in current or [] if isinstance(p, dict)}
                node["receivers"] = {} if len(xs) != 1 else {"x": xs.pop()}
            node = node["receivers"]
            continue
        if index is None:
            child = node.get(name)
            if not isinstance(child, dict):
                child = node[name] = {}
            node = child
            continue
        items = node.get(name)
        if not isinstance(items, list) or index >= len(items):
            have = len(items) if isinstance(items, list) else 0
            hint = ""
            if name == "layers" and node.get("preset"):
                hint = f" (the base uses the ground preset {node['preset']!r}: give the layers in the base)"
            if name == "cars" and node.get("preset"):
                hint = f" (the base uses the train preset {node['preset']!r}: give the cars in the base)"
            raise ValueError(f"{path!r}: the base scenario has {have} entries in {name}, no [{index}]{hint}")
        node = items[index]


def _check_parameter(where: str, path: str, value, err: _Collector):
    """Check one value of the study against its key's declaration; the converted value or None."""
    try:
        fld, parts = resolve_key(path)
    except ValueError as exc:
        err.errors.append(f"{where}: {exc}")
        return None
    out = _check_value(f'{where}."{path}"', value, fld, err)
    return None if out is _BAD else (parts, out)


# ---------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------


def load_study(path_or_text, name: str | None = None) -> Study:
    """Read and validate a study (a path to a TOML file, or the TOML text).

    Raises :class:`StudyError` with one message per problem: an unknown top-level
    key, an unknown or malformed key path (with "did you mean"), a value of the
    wrong type or range for its key, an empty grid or list, lists of different
    lengths in ``cases``, a key varied twice, and the cases whose scenario is
    refused (their parameters named with the scenario's messages).
    """
    from railvib.scenario.load import _parse, _read_scenario_file

    folder = Path.cwd()
    if isinstance(path_or_text, str) and ("\n" in path_or_text or "=" in path_or_text):
        text, default, source = path_or_text, name or "study", "study"
    else:
        path = Path(path_or_text)
        if not path.is_file() and not path.is_dir():
            import errno

            raise FileNotFoundError(errno.ENOENT, "study file not found", str(path))
        text, default, source = _read_scenario_file(path), name or path.stem, f"study file {str(path)!r}"
        folder = path.parent
    try:
        data = _parse(text, source)
    except ScenarioError as exc:
        raise StudyError(exc.errors, source) from None
    return _study_from_data(data, default, source, folder, text)


def _study_from_data(data: dict, default: str, source: str, folder: Path, text: str) -> Study:
    err = _Collector()
    for k in data:
        if k not in STUDY_KEYS:
            err.errors.append(f"unknown key {k!r}: a study has {', '.join(STUDY_KEYS)}"
                              + _suggest(k, STUDY_KEYS))
    base = _load_base(data.get("base"), folder, err)
    name = data.get("name", default)
    if not isinstance(name, str) or not name:
        err.errors.append(f"name = {name!r}: must be a non-empty string")
    realisations = data.get("realisations", 1)
    if isinstance(realisations, bool) or not isinstance(realisations, int) or not 1 <= realisations <= 1000:
        err.errors.append(f"realisations = {realisations!r}: must be an integer in [1, 1000]")
        realisations = 1
    fixed = _tables(data, "set", err, lists=False)
    grid = _tables(data, "grid", err, lists=True)
    zipped = _tables(data, "cases", err, lists=True)
    if "grid" in data and isinstance(data["grid"], dict) and not data["grid"]:
        err.errors.append("grid: is empty; give at least one key path with a list of values, "
                          "e.g. \"train.speed\" = [10.0, 20.0]")
    if "cases" in data and isinstance(data["cases"], dict) and not data["cases"]:
        err.errors.append("cases: is empty; give key paths with lists of one length")
    lengths = {k: len(v) for k, v in zipped.items()}
    if len(set(lengths.values())) > 1:
        err.errors.append("cases: the lists must have one length (they are zipped), not "
                          + ", ".join(f"{k!r}: {n}" for k, n in lengths.items()))
    seen: dict[str, str] = {}
    for table_name, table in (("set", fixed), ("grid", grid), ("cases", zipped)):
        for k in table:
            if k in seen:
                err.errors.append(f"{table_name}.{k!r}: already given in [{seen[k]}]; vary a key once")
            seen.setdefault(k, table_name)
    if realisations > 1 and "roughness.seed" in seen:
        err.errors.append(f"realisations = {realisations}: the seeds are roughness.seed, "
                          f"which [{seen['roughness.seed']}] already varies; use one or the other")
    checked = {}
    for table_name, table in (("set", fixed), ("grid", grid), ("cases", zipped)):
        for k, values in table.items():
            one = table_name == "set"
            out = []
            try:  # the key path once, not once per value
                resolve_key(k)
            except ValueError as exc:
                err.errors.append(f"{table_name}: {exc}")
                continue
            for val in [values] if one else values:
                res = _check_parameter(table_name, k, val, err)
                if res is not None:
                    out.append(res[1])
                    parts = res[0]
            if len(out) == (1 if one else len(values)) and out:
                checked[(table_name, k)] = (parts, out)
    if err.errors or base is None:
        raise StudyError(err.errors or ["base: missing"], source)
    return _expand(name, base, checked, fixed, grid, zipped, realisations, source, text)


def _load_base(base, folder: Path, err: _Collector):
    if base is None:
        err.errors.append("base: missing; give a built-in scenario name ("
                          + ", ".join(sc.builtin_scenario_names()) + ") or a path to a scenario file")
        return None
    if not isinstance(base, str):
        err.errors.append(f"base = {schema._fmt(base)}: must be a built-in scenario name or a path (a string)")
        return None
    try:
        if base in sc.builtin_scenario_names():
            return sc.builtin_scenario(base)
        path = Path(base) if Path(base).is_absolute() else folder / base
        if not path.exists() and not base.endswith(".toml"):
            names = sc.builtin_scenario_names()
            err.errors.append(f"base = {base!r}: neither a built-in scenario ({', '.join(names)}) nor a file"
                              + _suggest(base, names))
            return None
        return sc.load_scenario(path)
    except (ValueError, OSError) as exc:
        err.errors.append(f"base = {base!r}: {exc}")
        return None


def _tables(data: dict, name: str, err: _Collector, *, lists: bool) -> dict:
    table = data.get(name, {})
    if not isinstance(table, dict):
        err.errors.append(f"{name} = {schema._fmt(table)}: must be a table of key paths")
        return {}
    if not lists:
        return dict(table)
    out = {}
    for k, values in table.items():
        if not isinstance(values, list):
            err.errors.append(f"{name}.{k!r} = {schema._fmt(values)}: must be a list of values "
                              f"(one per case), e.g. [{schema._fmt(values)}]")
        elif not values:
            err.errors.append(f"{name}.{k!r}: the list is empty; give at least one value")
        else:
            out[k] = values
    return out


def _expand(name, base, checked, fixed, grid, zipped, realisations, source, text) -> Study:
    base_data = base.to_dict()
    grid_keys = list(grid)
    zip_keys = list(zipped)
    n_zip = len(next(iter(zipped.values()))) if zipped else 1
    combos = list(itertools.product(*[range(len(grid[k])) for k in grid_keys])) if grid_keys else [()]
    seeds: list[int | None] = [None]
    if realisations > 1:
        first = base.roughness.seed if base.roughness.seed is not None else 0
        seeds = [first + r for r in range(realisations)]
    n_cases = len(combos) * n_zip * len(seeds)
    if n_cases > MAX_CASES:
        raise StudyError([f"the study expands to {n_cases} cases, more than {MAX_CASES}: "
                          "split it into smaller studies"], source)
    varied = tuple(grid_keys + zip_keys + (["roughness.seed"] if realisations > 1 else []))
    errors: list[str] = []
    cases: list[Case] = []
    for combo in combos:
        for j in range(n_zip):
            for seed in seeds:
                data = json.loads(json.dumps(_canonical(base_data)))
                params = {}
                assignments = [(("set", k), 0, False) for k in fixed]
                assignments += [(("grid", k), combo[i], True) for i, k in enumerate(grid_keys)]
                assignments += [(("cases", k), j, True) for k in zip_keys]
                try:
                    for (table, k), i, show in assignments:
                        parts, values = checked[(table, k)]
                        value = list(values[i]) if isinstance(values[i], tuple) else values[i]
                        _set_path(data, parts, value, k)
                        if show:
                            params[k] = values[i]
                    if seed is not None:
                        data.setdefault("roughness", {})["seed"] = seed
                        params["roughness.seed"] = seed
                except ValueError as exc:
                    errors.append(str(exc))
                    if "entries in" in str(exc):
                        raise StudyError(errors, source) from None
                    continue
                label = ", ".join(f"{k} = {schema._fmt(v)}" for k, v in params.items()) or "base"
                data["name"] = f"{name} [{label}]"
                try:
                    scen = _validate(data)
                except ScenarioError as exc:
                    errors.append(f"case {len(cases) + len(errors)} ({label}): " + "; ".join(exc.errors))
                    continue
                cases.append(Case(index=len(cases), parameters=params, scenario=scen))
    if errors:
        raise StudyError(errors, source)
    axes = tuple((k, tuple(checked[("grid", k)][1])) for k in grid_keys)
    if zip_keys:
        axes += (("cases", tuple(range(n_zip))),)
    if realisations > 1:
        axes += (("roughness.seed", tuple(seeds)),)
    return Study(name=name, base=base, varied=varied, cases=tuple(cases), text=text,
                 realisations=realisations, axes=axes)


def _validate(data: dict) -> sc.Scenario:
    from railvib.scenario.parse import _validate as validate

    return validate(data, data["name"])
