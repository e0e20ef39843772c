"""Study files: expansion into cases and one clear message per bad input, before any work."""

import pytest

from railvib import sweep
from railvib.sweep import StudyError

BASE = 'base = "soft_regular"\n'


def test_grid_is_every_combination_and_cases_are_zipped():
    study = sweep.load_study(BASE + """
[set]
"analysis.fmax" = 40.0
[grid]
"train.speed" = [10.0, 13.9, 20.0]
"track.pad.stiffness" = [1.0e8, 2.0e8]
[cases]
"roughness.seed" = [1, 2]
"receivers.distances" = [[4.0], [8.0]]
""")
    assert study.varied == ("train.speed", "track.pad.stiffness", "roughness.seed", "receivers.distances")
    assert len(study.cases) == 3 * 2 * 2
    c = study.cases[-1]
    assert c.parameters == {"train.speed": 20.0, "track.pad.stiffness": 2.0e8, "roughness.seed": 2,
                            "receivers.distances": (8.0,)}
    s = c.scenario
    assert (s.train.speed, s.track.pad.stiffness, s.roughness.seed) == (20.0, 2.0e8, 2)
    assert [r.y for r in s.receivers] == [8.0] and s.analysis.fmax == 40.0
    assert study.cases[0].scenario.train.speed == 10.0
    assert len({case.key for case in study.cases}) == 12  # distinct content keys


def test_realisations_are_seeds_from_the_base_seed():
    study = sweep.load_study(BASE + 'realisations = 3\n[grid]\n"train.speed" = [10.0, 20.0]\n')
    base_seed = study.base.roughness.seed or 0
    assert [c.scenario.roughness.seed for c in study.cases] == [base_seed + k for k in (0, 1, 2)] * 2
    assert study.varied == ("train.speed", "roughness.seed")


def _error(text):
    with pytest.raises(StudyError) as info:
        sweep.load_study(text)
    assert len(info.value.errors) == 1, info.value.errors
    return info.value.errors[0]


@pytest.mark.parametrize("study, words", [
    # an unknown key path, with two values: said once, not once per value
    ('[grid]\n"train.sped" = [10.0, 20.0]\n', ("'sped'", "did you mean 'speed'", "grid")),
    ('[grid]\n"trak.pad.stiffness" = [1e8]\n', ("'trak'", "did you mean 'track'")),
    ('[grid]\n"train.speed" = ["fast", 10.0]\n', ('grid."train.speed" = \'fast\'', "a number", "not a string")),
    ('[cases]\n"roughness.seed" = [1.5]\n', ("roughness.seed", "an integer")),
    ("[grid]\n", ("grid: is empty",)),
    ('[grid]\n"train.speed" = []\n', ("list is empty",)),
    ('[cases]\n"train.speed" = [10.0, 12.0]\n"roughness.seed" = [1]\n',
     ("one length", "'train.speed': 2", "'roughness.seed': 1")),
    ('[grid]\n"train.speed" = [10.0, 300.0]\n', ("case 1 (train.speed = 300)", "Rayleigh-wave speed")),
    ('[set]\n"train.speed" = 10.0\n[grid]\n"train.speed" = [12.0]\n', ("already given in [set]",)),
], ids=["unknown-key", "unknown-section", "wrong-type", "wrong-type-int", "empty-grid", "empty-list",
        "case-lengths", "case-refused", "varied-twice"])
def test_a_bad_study_gets_one_clear_message(study, words):
    msg = _error(BASE + study)
    for w in words:
        assert w in msg, (w, msg)


def test_the_wrong_type_message_starts_with_the_key_path():
    assert _error(BASE + '[grid]\n"train.speed" = ["fast", 10.0]\n').startswith('grid."train.speed" = \'fast\'')


def test_unknown_top_level_key_and_missing_base():
    assert "did you mean 'grid'" in _error(BASE + '[gird]\n"train.speed" = [1.0]\n')
    assert "base: missing" in _error('[grid]\n"train.speed" = [10.0]\n')
    assert "did you mean 'soft_regular'" in _error('base = "soft_regulr"\n[grid]\n"train.speed" = [10.0]\n')


def test_index_into_a_preset_ground_is_explained():
    msg = _error(BASE + '[grid]\n"ground.layers[0].cs" = [100.0]\n')
    assert "ground preset 'soft'" in msg


def test_a_list_without_index_and_a_whole_table():
    assert "give an index" in _error(BASE + '[grid]\n"ground.layers.cs" = [100.0]\n')
    assert "names a whole table" in _error(BASE + '[grid]\n"track.pad" = [1.0]\n')
