"""The scenario reference page, generated from the schema (:mod:`railvib.scenario.schema`).

:func:`reference_markdown` walks the sections of :class:`Scenario` and the Specs of
their nested tables in the order of their declaration, and writes every key with its
type, unit, default, allowed range or choices and description.  The page is committed
as ``docs/scenario-reference.md``; ``python -m railvib.scenario.reference`` writes it.
"""

from __future__ import annotations

import dataclasses

from railvib.scenario.schema import (RECEIVER_SET_FIELDS, RECEIVER_SET_TABLES, SECTION, TABLE, Field, Scenario, Table,
                                     _fmt, _ground_preset_names, _range_text, fields_of)

#: The command that writes the page (named on the page and by the test that it is current).
COMMAND = "python -m railvib.scenario.reference > docs/scenario-reference.md"

_TYPES = {"number": "number", "int": "integer", "bool": "boolean", "str": "string",
          "numbers": "list of numbers", "strs": "list of strings"}

_INTRO = f"""\
# Scenario reference

A scenario is one TOML file that describes a whole railvib calculation: which train
runs at which speed over which track with which roughness, on which ground, where the
receivers are, the analysis options and what to write (`railvib check FILE`,
`railvib run FILE`).  Units are SI.  A key not given takes its default; **required**
keys must be given.  An unknown key, a value of the wrong type or outside its range is
an error that names the key path, the value and what is allowed.

This page is generated from the schema (`railvib/scenario/schema.py`), where every key
is declared once; do not edit it by hand, regenerate it with

    {COMMAND}
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _allowed(path: str, fld: Field) -> str:
    """The allowed values of a key: its choices or its range (and inf where allowed)."""
    if path == "ground.preset":  # the ground presets are a table of railvib.ground
        return "one of " + ", ".join(map(repr, _ground_preset_names()))
    if fld.choices is not None:
        return ("values from " if fld.kind in ("strs", "numbers") else "one of ") + ", ".join(
            _fmt(c) for c in fld.choices)
    text = _range_text(fld)
    if fld.allow_inf:
        text += " (inf allowed)"
    if fld.kind == "numbers":
        text = "non-empty" + (f", each {text}" if text else "")
    return text


def _default(fld: Field) -> str:
    if fld.default_text:
        return fld.default_text
    if fld.required:
        return "**required**"
    if fld.default is None:
        return "not set"
    return _fmt(fld.default)


def _doc(fld: Field) -> str:
    """The description, without a default that the default column says already."""
    suffix = f"; default {fld.default_text}"
    return fld.doc[:-len(suffix)] if fld.default_text and fld.doc.endswith(suffix) else fld.doc


def _key_table(path: str, fields: dict[str, Field], tables: list[tuple[str, str, str]]) -> list[str]:
    lines = ["| key | type | unit | default | allowed | description |",
             "| --- | --- | --- | --- | --- | --- |"]
    for name, fld in fields.items():
        full = f"{path}.{name}" if path else name
        lines.append("| " + " | ".join(_cell(c) for c in (
            f"`{name}`", _TYPES[fld.kind], fld.unit, _default(fld), _allowed(full, fld), _doc(fld))) + " |")
    for name, kind, doc in tables:
        lines.append("| " + " | ".join(_cell(c) for c in (f"`{name}`", kind, "", "", "", doc)) + " |")
    return lines


def _nested(cls) -> list[tuple[str, Table]]:
    """The nested tables of a Spec: (name, table)."""
    return [(f.name, f.metadata[TABLE]) for f in dataclasses.fields(cls) if TABLE in f.metadata]


def _title(path: str, many: bool) -> str:
    """The TOML header of a table (``[[...]]`` for a list of tables)."""
    return f"[[{path}]]" if many else f"[{path}]"


def _sentence(text: str) -> str:
    return text[0].upper() + text[1:] + ("" if text.endswith(".") else ".")


def _spec_pages(path: str, cls, heading: str, level: int, intro: str) -> list[str]:
    """A heading, ``intro`` (what the table is), the Spec's keys and then its nested
    tables, depth first."""
    nested = _nested(cls)
    tables = [(name, "list of tables" if t.many else "table",
               t.doc + (f"; default {t.default_text}" if t.default_text else "")
               + f" (see {_title(f'{path}.{name}', t.many)})") for name, t in nested]
    lines = ["", "#" * level + " " + heading, "", _sentence(intro), ""]
    lines += _key_table(path, fields_of(cls), tables)
    for name, t in nested:
        sub = f"{path}.{name}"
        lines += _spec_pages(sub, t.spec, f"`{_title(sub, t.many)}`", level + 1, t.doc)
    return lines


def reference_markdown() -> str:
    """The scenario reference page (Markdown): every section and key of the schema with its
    type, unit, default, allowed range or choices and description, in the schema's order."""
    sections = [f for f in dataclasses.fields(Scenario) if SECTION in f.metadata]
    top = [(f.name, "list of tables" if f.metadata[SECTION].many else "table",
            ("**required**: " if f.metadata[SECTION].required else "") + f.metadata[SECTION].doc)
           for f in sections]
    lines = [_INTRO.rstrip("\n"), "", "## Top level", ""] + _key_table("", fields_of(Scenario), top)
    for f in sections:
        sec = f.metadata[SECTION]
        required = " (required)" if sec.required else ""
        if sec.many:  # receivers: one set of distances, or a list of points
            lines += ["", f"## `{f.name}`{required}", "", _sentence(sec.doc),
                      "", f"### `{f.name} = {{distances = [...]}}`", "",
                      "One set of receivers at the same x, named `y=4 m`, `y=6 m`, ...", ""]
            nested = [(name, "list of tables" if many else "table",
                       doc + f" (see {_title(f'{f.name}.{name}', many)})")
                      for name, many, doc in RECEIVER_SET_TABLES]
            lines += _key_table(f.name, RECEIVER_SET_FIELDS, nested)
            grid = next(g for g in dataclasses.fields(Scenario) if g.name == "receiver_grid")
            lines += _spec_pages(f"{f.name}.grid", grid.metadata[TABLE].spec, f"`[{f.name}.grid]`", 4,
                                 grid.metadata[TABLE].doc + ": the plain receivers (distances or "
                                 "[[receivers.points]], each a table with the keys of [[receivers]] "
                                 "below) are run as without it, and the grid's points in addition "
                                 "through the same pass-by and ground; the run writes map.csv (a row "
                                 "per grid point: x, y, overall and Wm-weighted levels, the criteria "
                                 "a map can judge: iso2631_1989, fta, iso2631_wm) and contour maps of "
                                 "the overall, Wm-weighted and band levels and the criterion margin")
            lines += _spec_pages(f.name, sec.spec, f"`[[{f.name}]]`", 3, "a list of points, each a table")
        else:
            lines += _spec_pages(f.name, sec.spec, f"`[{f.name}]`{required}", 2, sec.doc)
    return "\n".join(lines) + "\n"
