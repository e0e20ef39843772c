"""The scenario reference page (docs/scenario-reference.md) is generated from the schema."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

from railvib import scenario as sc
from railvib.scenario import docs, schema

PAGE = Path(__file__).resolve().parents[1] / "docs" / "scenario-reference.md"


def _specs():
    """(path, Spec) of every table of the schema, depth first."""
    out = []

    def walk(path, cls):
        out.append((path, cls))
        for f in dataclasses.fields(cls):
            if schema.TABLE in f.metadata:
                walk(f"{path}.{f.name}", f.metadata[schema.TABLE].spec)

    for f in dataclasses.fields(sc.Scenario):
        if schema.SECTION in f.metadata:
            walk(f.name, f.metadata[schema.SECTION].spec)
    return out


def test_committed_page_is_current():
    assert PAGE.read_text(encoding="utf-8") == sc.reference_markdown(), (
        f"docs/scenario-reference.md is not what the schema generates; regenerate it with "
        f"`{docs.COMMAND}` (from the repository root)")


def test_module_entry_point_writes_the_page():
    env = dict(os.environ, PYTHONPATH=str(Path(sc.__file__).parents[2]))
    out = subprocess.run([sys.executable, "-m", "railvib.scenario.reference"], capture_output=True,
                         text=True, env=env, check=True)
    assert out.stdout == sc.reference_markdown()
    assert out.stderr == ""


def test_every_key_is_on_the_page_with_its_unit_default_and_doc():
    page = sc.reference_markdown()
    specs = _specs()
    assert [p for p, _ in specs] == [
        "train", "train.cars", "track", "track.rail", "track.pad", "track.sleeper", "track.support",
        "track.joint", "roughness", "ground", "ground.layers", "ground.regions", "receivers", "analysis", "outputs"]
    rows = {line.split(" | ")[0] for line in page.splitlines() if line.startswith("| `")}
    for path, cls in specs + [("", sc.Scenario), ("receivers", None), ("receivers.grid", schema.ReceiverGridSpec)]:
        fields = schema.RECEIVER_SET_FIELDS if cls is None else schema.fields_of(cls)
        for name, fld in fields.items():
            assert f"| `{name}`" in rows, (path, name)
            assert fld.doc, f"{path}.{name} has no description"
    # headings in the order of the schema, nested tables under their section
    headings = [line.split(" ", 1)[1] for line in page.splitlines() if line.startswith("#")]
    order = [h.strip("`").split("`")[0] for h in headings[2:]]
    assert order == ["[train]", "[[train.cars]]", "[track]", "[track.rail]", "[track.pad]",
                     "[track.sleeper]", "[track.support]", "[track.joint]", "[roughness]", "[ground]",
                     "[[ground.layers]]", "[[ground.regions]]", "receivers", "receivers = {distances = [...]}",
                     "[receivers.grid]", "[[receivers]]", "[analysis]", "[outputs]"]


def test_page_states_units_ranges_and_defaults():
    page = sc.reference_markdown()
    # a unit and an open range, a required key, a default from the Spec, choices
    assert "| `speed` | number | m/s | **required** | >= 0 | train speed |" in page
    assert "| `fmax` | number | Hz | 250 | > 0 |" in page
    assert "| `loss_factor` | number |  | **required** | in (0, 2] |" in page
    assert ("| `stiffness` | number | N/m | the preset's value (required without a track preset) "
            "| > 0 (inf allowed) |") in page
    assert "one of 'layered', 'bem25d'" in page
    # the car-table defaults are those of railvib.vehicle, not the description's copy
    from railvib.vehicle import CAR_TABLE_DEFAULTS

    for name, text in CAR_TABLE_DEFAULTS.items():
        assert f"| `{name}` |" in page and f" | {text} | " in page, name
    assert "e.g. 'motor' |" in page and "; default '' (no label)" not in page
    # the ground presets of railvib.ground
    from railvib.ground import preset_names

    assert "one of " + ", ".join(map(repr, preset_names())) in page


def test_spec_defaults_follow_the_keys():
    """The Spec dataclass default is the key's default (or None / none where the loader
    resolves it), so that a Spec built in code means what the file means."""
    for _, cls in _specs() + [("", sc.Scenario)]:
        for f in dataclasses.fields(cls):
            fld = f.metadata.get(schema.SCHEMA)
            if fld is None or f.default is dataclasses.MISSING:
                continue
            if fld.required:
                assert f.default is None, (cls, f.name)  # a track component's key: the preset's
            elif f.default != fld.default:
                assert (cls, f.name) in {(sc.TrackSpec, "preset"), (sc.RoughnessSpec, "preset")}
