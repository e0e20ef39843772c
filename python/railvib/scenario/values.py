"""Checking a table of a scenario file against its keys (:mod:`railvib.scenario.schema`).

Every problem is one message naming the key path (``train.speed``), the bad value and
what is allowed (:meth:`railvib.scenario.schema.Field.allowed`), with a "did you mean"
for a misspelt key or choice; a :class:`_Collector` gathers them, and the loader raises
them together as one :class:`ScenarioError`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from typing import Any, Mapping, TypeGuard

from railvib.scenario.schema import Field, _fmt, _range_text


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


#: What a value of TOML is called in a message (bool before int: True is an int).
_TYPE_NAMES = ((bool, "a boolean"), (int, "an integer"), (float, "a number"), (str, "a string"),
               (dict, "a table"), (list, "a list"))


def _type_name(value) -> str:
    for cls, name in _TYPE_NAMES:
        if isinstance(value, cls):
            return name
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
        out: float = int(value)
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


def _ok(values: dict | None) -> TypeGuard[dict]:
    """Whether ``values`` (from :func:`_check_table`) is a table with every value accepted."""
    return values is not None and not any(v is _BAD for v in values.values())


def _physics_error(path: str, exc: Exception, err: _Collector) -> None:
    """Record the ValueError of a railvib constructor under the scenario path."""
    msg = str(exc)
    m = re.match(r"^([A-Za-z_][\w.]*) = ", msg)
    if m:  # "cs = 300.0: must be ..." -> "ground.layers[0].cs = 300.0: must be ..."
        err.errors.append(f"{path}.{msg}")
    else:
        err.errors.append(f"{path}: {msg}")


def _accepted(path: str, spec, build, err: _Collector):
    """``spec`` if ``build(spec)`` (the railvib constructors: the physical checks) accepts
    it, else None, its ValueError recorded under ``path``."""
    try:
        build(spec)
    except ValueError as exc:
        _physics_error(path, exc, err)
        return None
    return spec
