"""The built-in thesis chapter-5 scenarios through the whole chain (slow).

Run at up to 100 Hz (the full 250 Hz runs are in benches/bench_scenarios.py,
whose numbers are in the issue notes) with receivers at 4 and 10 m; the
regular and joint cases of each ground share the ground transfer functions.
"""

import dataclasses

import numpy as np
import pytest

from railvib import hybrid, run, scenario

GROUNDS = ("soft", "stiff", "horstwalde", "two_layer")


def reduced(name):
    s = scenario.builtin_scenario(name)
    rec = tuple(r for r in s.receivers if r.y in (4.0, 10.0))
    return dataclasses.replace(s, receivers=rec, analysis=dataclasses.replace(s.analysis, fmax=100.0))


@pytest.fixture(scope="module")
def runs():
    cache = hybrid.GroundCache()
    return {(ground, case): run.run_scenario(reduced(f"{ground}_{case}"), None, progress=False, workers=2,
                                             cache=cache)
            for ground in GROUNDS for case in ("regular", "joint")}


@pytest.fixture(scope="module")
def overall(runs):
    out = {}
    for key, r in runs.items():
        levels = r.response.band_levels_passage
        out[key] = 10 * np.log10(np.sum(10 ** (levels / 10), axis=1))  # (4 m, 10 m)
    return out


@pytest.mark.slow
def test_levels_fall_with_distance(overall):
    for key, lv in overall.items():
        assert lv[0] > lv[1] + 3.0, key


@pytest.mark.slow
def test_joint_raises_levels(overall):
    for ground in GROUNDS:
        assert np.all(overall[ground, "joint"] > overall[ground, "regular"] + 0.5), ground


@pytest.mark.slow
def test_two_layer_ground_gives_higher_levels_than_the_half_spaces(overall):
    for ground in ("stiff", "horstwalde"):
        assert np.all(overall["two_layer", "regular"] > overall[ground, "regular"]), ground


@pytest.mark.slow
def test_two_layer_ground_against_the_soft_half_space(runs, overall):
    # The two-layer ground is the soft ground over a stiffer half-space: below
    # the layer's cut-on (about 16 Hz here) it carries much less (measured
    # 7-19 dB less in the 2-12.5 Hz bands), above it more (up to +4.8 dB at
    # 20-40 Hz), and overall more at 4 m (+0.74 dB) and as much at 10 m (+0.06 dB).
    two, soft = runs["two_layer", "regular"].response, runs["soft", "regular"].response
    nominal = two.bands.nominal
    diff = two.band_levels_passage - soft.band_levels_passage
    assert np.all(diff[:, nominal <= 12.5] < -5.0)
    assert np.all(np.max(diff[:, (nominal >= 20) & (nominal <= 40)], axis=1) > 2.0)
    assert overall["two_layer", "regular"][0] > overall["soft", "regular"][0] + 0.3
    assert overall["two_layer", "regular"][1] > overall["soft", "regular"][1] - 0.3
