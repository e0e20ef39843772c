"""Writing a scenario: plain nested data from the Specs, and TOML text by ``tomli-w``.

The keys written are the Spec fields (:mod:`railvib.scenario.schema`), every value
explicit and None left out, so that :func:`railvib.scenario.load_scenario` reads the
text back to an equal :class:`~railvib.scenario.schema.Scenario`.
"""

from __future__ import annotations

import dataclasses

import tomli_w

from railvib.scenario.schema import SECTIONS, TOP_FIELDS, Scenario

#: The first line of a written scenario.
HEADER = "# railvib scenario (written by railvib.scenario.to_toml)\n"


def _plain(value):
    """A Spec (or a tuple of them) as dicts and lists of plain values, None left out."""
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if getattr(value, f.name) is not None}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def scenario_to_dict(s: Scenario) -> dict:
    """Nested dict of plain values (None values left out): the top-level keys, then the sections."""
    out = {name: getattr(s, name) for name in TOP_FIELDS}
    out.update((sec, _plain(getattr(s, sec))) for sec in SECTIONS)
    if s.receiver_grid is not None:  # [receivers.grid] lives in the table form of the receivers
        out["receivers"] = {"points": out["receivers"], "grid": _plain(s.receiver_grid)}
    return out


def dict_to_toml(data: dict) -> str:
    """TOML text of a nested dict of str, bool, int, float, lists and tables."""
    return tomli_w.dumps(data)


def to_toml(scenario: Scenario) -> str:
    """The scenario as TOML text (every value explicit; loads back equal)."""
    return HEADER + dict_to_toml(scenario_to_dict(scenario))
