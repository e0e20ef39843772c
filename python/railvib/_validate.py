"""Input validation shared by every module.

Each checker returns the converted value so that it can be used inline::

    mass = positive("mass", mass)

and raises :class:`ValueError` whose message names the parameter, shows the
value and states the valid range.
"""

from __future__ import annotations

import math
from typing import Any, NoReturn

import numpy as np


def _fail(name: str, value: Any, requirement: str) -> NoReturn:
    raise ValueError(f"{name} = {value!r}: {requirement}")


def real_scalar(name: str, value: Any) -> float:
    """Convert to float; reject non-numbers and NaN (inf is allowed)."""
    if isinstance(value, bool):
        _fail(name, value, "must be a real number, not a bool")
    try:
        out = float(value)
    except (TypeError, ValueError):
        _fail(name, value, "must be a real number")
    if math.isnan(out):
        _fail(name, value, "must not be NaN")
    return out


def finite(name: str, value: Any) -> float:
    """A finite real number."""
    out = real_scalar(name, value)
    if not math.isfinite(out):
        _fail(name, value, "must be finite")
    return out


def positive(name: str, value: Any, *, allow_inf: bool = False) -> float:
    """A real number > 0 (finite unless ``allow_inf``)."""
    out = real_scalar(name, value)
    if not (out > 0) or (math.isinf(out) and not allow_inf):
        rng = "> 0 (math.inf allowed)" if allow_inf else "finite and > 0"
        _fail(name, value, f"must be {rng}")
    return out


def non_negative(name: str, value: Any) -> float:
    """A finite real number >= 0."""
    out = finite(name, value)
    if out < 0:
        _fail(name, value, "must be >= 0")
    return out


def in_range(
    name: str,
    value: Any,
    lower: float,
    upper: float,
    *,
    lower_inclusive: bool = True,
    upper_inclusive: bool = True,
) -> float:
    """A finite real number within [lower, upper] (bounds open or closed)."""
    out = finite(name, value)
    ok_low = out >= lower if lower_inclusive else out > lower
    ok_up = out <= upper if upper_inclusive else out < upper
    if not (ok_low and ok_up):
        lb = "[" if lower_inclusive else "("
        ub = "]" if upper_inclusive else ")"
        _fail(name, value, f"must be in {lb}{lower}, {upper}{ub}")
    return out


def positive_int(name: str, value: Any) -> int:
    """An integer >= 1."""
    if isinstance(value, bool) or int(value) != value or value < 1:
        _fail(name, value, "must be an integer >= 1")
    return int(value)


def array(
    name: str,
    value: Any,
    *,
    ndim: int | None = 1,
    dtype: Any = float,
    positive_values: bool = False,
    non_negative_values: bool = False,
    allow_empty: bool = False,
) -> np.ndarray:
    """A finite numeric array (1-D by default; scalars become length-1 arrays)."""
    try:
        out = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        _fail(name, value, f"must be an array of {np.dtype(dtype).name}")
    if ndim == 1 and out.ndim == 0:
        out = out.reshape(1)
    if ndim is not None and out.ndim != ndim:
        _fail(name, f"array of shape {out.shape}", f"must be {ndim}-dimensional")
    if out.size == 0 and not allow_empty:
        _fail(name, "empty array", "must not be empty")
    if not np.all(np.isfinite(out)):
        _fail(name, _short(out), "must contain only finite values")
    if positive_values and np.any(np.real(out) <= 0):
        _fail(name, _short(out), "all values must be > 0")
    if non_negative_values and np.any(np.real(out) < 0):
        _fail(name, _short(out), "all values must be >= 0")
    return out


def frequencies(name: str, value: Any) -> np.ndarray:
    """A non-empty 1-D array of finite frequencies > 0 in Hz."""
    return array(name, value, positive_values=True)


def one_of(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """A string among ``choices``."""
    if value not in choices:
        _fail(name, value, f"must be one of {', '.join(repr(c) for c in choices)}")
    return value


def _short(a: np.ndarray) -> str:
    flat = np.ravel(a)
    if flat.size <= 6:
        return np.array2string(flat, precision=4)
    bad = flat[~np.isfinite(flat)] if not np.all(np.isfinite(flat)) else flat[:3]
    return f"array of {flat.size} values, e.g. {np.array2string(bad[:3], precision=4)}"
