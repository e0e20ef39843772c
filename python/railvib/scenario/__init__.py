"""Scenario files: one TOML file describing a whole railvib calculation.

A scenario says which train runs at which speed over which track with which
roughness, on which ground, and where the receivers are; plus the analysis
options and what to write.  It is plain data: a scenario never executes code
(values are only ever numbers, booleans, strings and lists/tables of them;
names select library presets from fixed tables).

Use
---
>>> from railvib import scenario
>>> s = scenario.builtin_scenario("soft_regular")       # or load_scenario("my.toml")
>>> text = scenario.to_toml(s)                           # store the inputs with the results
>>> built = scenario.build(s)                            # Track, roughness, ground, ...
>>> built.simulate_kwargs()                              # for railvib.timedomain.simulate

Schema
------
Every key (its type, unit, allowed range or choices, default and description)
is declared once, as a field of the frozen Spec dataclass that holds it
(:mod:`railvib.scenario.schema`); the validation, the Specs, the writer and the
reference page ``docs/scenario-reference.md`` (:func:`reference_markdown`,
``python -m railvib.scenario.reference``) follow from it.  Units SI.  The
sections: ``[train]`` (required: ``speed`` and a ``preset`` or
``[[train.cars]]``), ``[track]`` (default the ``"convurt"`` preset; a preset
with overrides, or ``[track.rail]``, ``[track.pad]``, ``[track.sleeper]``,
``[track.support]`` and ``sleeper_spacing`` from scratch; ``joint``),
``[roughness]`` (default a smooth rail), ``[ground]`` (required: a ``preset`` or
``layers``, and the ``model``), ``receivers`` (required: ``{distances = [...]}``
or ``[[receivers]]`` points), ``[analysis]`` and ``[outputs]``.

Layout: :mod:`~railvib.scenario.schema` (the keys and the Specs),
:mod:`~railvib.scenario.values` (checking a table against its keys),
:mod:`~railvib.scenario.parse` (the sections), :mod:`~railvib.scenario.checks`
(the run size, memory and physics checks of the whole scenario),
:mod:`~railvib.scenario.load`, :mod:`~railvib.scenario.build`,
:mod:`~railvib.scenario.write` and :mod:`~railvib.scenario.docs` (the reference page).

Errors: every problem found gives one line naming the key path (e.g.
``train.speed``), the bad value and what is allowed; all of them are collected
and raised together as one :class:`ScenarioError` (a ``ValueError``).  A scenario
whose keys are all valid is then checked as a whole, from the inputs alone and
before any work (:class:`RunSize`): the estimated peak memory of the run
(:func:`memory_estimate`) against the memory available
(:func:`available_memory`); a frequency bin of the record in every
third-octave band; ``train.speed`` below the ground's Rayleigh-wave speed (a
warning from 70 % of it); the receivers within the loaded sleepers
(``receivers.x``); the duration on the given track.  Files that cannot be read
raise ``FileNotFoundError`` / ``IsADirectoryError`` naming the path, or a
:class:`ScenarioError` for text that is not UTF-8.
"""

from __future__ import annotations

from railvib.scenario.build import (BuiltScenario, _bem_mesh_size, _bem_top_frequency, _build_ground,
                                    _build_joint, _build_layer, _build_roughness, _build_track,
                                    _build_train, _layered_ground, build, ground_frequency_step)
from railvib.scenario.checks import (RAYLEIGH_WARNING_FRACTION, MemoryStage, RunSize, _check_bem_mesh,
                                     _check_run_inputs, _run_size, available_memory, coupling_memory,
                                     ground_memory, memory_estimate, time_domain_memory)
from railvib.scenario.docs import reference_markdown
from railvib.scenario.load import (_BUILTIN_DIR, _parse, _read_scenario_file, builtin_scenario,
                                   builtin_scenario_names, list_presets, load_scenario)
from railvib.scenario.parse import _validate
from railvib.scenario.schema import (ANALYSIS_FIELDS, AXISYMMETRIC_MODELS, BEM_WIDTH_MARGIN, CAR_FIELDS, CRITERIA,
                                     GROUND_FIELDS, GROUND_MODELS, GROUND_TABLES, JOINT_FIELDS, LAYER_FIELDS,
                                     OUTPUT_FIELDS, PAD_FIELDS, RAIL_FIELDS, RECEIVER_POINT_FIELDS,
                                     RECEIVER_SET_FIELDS, REFERENCE_VELOCITIES, REQUIRED_SECTIONS, ROUGHNESS_FIELDS,
                                     ROUGHNESS_PRESETS, SECTIONS, SLEEPER_FIELDS, SUPPORT_FIELDS, TOP_FIELDS,
                                     TRACK_FIELDS, TRACK_PRESETS, TRACK_TABLES, TRAIN_FIELDS, TRAIN_PRESETS,
                                     TRAIN_TABLES)
from railvib.scenario.schema import (AnalysisSpec, CarSpec, Field, GroundSpec, JointSpec, LayerSpec, OutputSpec,
                                     PadSpec, RailSpec, ReceiverSpec, RoughnessSpec, Scenario, SleeperSpec,
                                     SupportSpec, TrackSpec, TrainSpec, _fmt, _ground_preset_names)
from railvib.scenario.values import ScenarioError, _check_table, _Collector, _suggest
from railvib.scenario.write import dict_to_toml, to_toml

__all__ = [
    "ScenarioError", "Scenario", "TrainSpec", "CarSpec", "TrackSpec", "RailSpec", "PadSpec",
    "SleeperSpec", "SupportSpec", "JointSpec", "RoughnessSpec", "GroundSpec", "LayerSpec",
    "ReceiverSpec", "AnalysisSpec", "OutputSpec", "BuiltScenario",
    "load_scenario", "builtin_scenario", "builtin_scenario_names", "to_toml", "build",
    "RunSize", "memory_estimate", "available_memory", "reference_markdown",
    "list_presets", "TRAIN_PRESETS", "TRACK_PRESETS", "ROUGHNESS_PRESETS", "GROUND_MODELS",
    "CRITERIA", "REFERENCE_VELOCITIES",
]

