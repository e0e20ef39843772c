"""The band levels of the eight built-in scenarios (full 2-250 Hz, all receivers)
against the levels computed before the layered ground's product integration
(tests/data): the ground speed-up must leave them within 0.05 dB (measured
6e-6 dB).  Slow: the full chain of every scenario; the regular and joint
cases of a ground share its transfer functions through a ground cache."""

import json
from pathlib import Path

import numpy as np
import pytest

from railvib import hybrid, run, scenario

REFERENCE = Path(__file__).parent / "data" / "builtin_scenario_levels_before_ground_speedup.json"


@pytest.mark.slow
@pytest.mark.parametrize("ground", ["soft", "stiff", "horstwalde", "two_layer"])
def test_levels_unchanged_by_the_ground_speedup(ground):
    reference = json.loads(REFERENCE.read_text())["levels_db"]
    cache = hybrid.GroundCache()
    for case in ("regular", "joint"):
        name = f"{ground}_{case}"
        r = run.run_scenario(scenario.builtin_scenario(name), None, progress=False, workers=2, cache=cache)
        levels = r.response.band_levels_passage
        expected = np.array(reference[name])
        assert levels.shape == expected.shape, name
        np.testing.assert_allclose(levels, expected, rtol=0, atol=0.05, err_msg=name)
