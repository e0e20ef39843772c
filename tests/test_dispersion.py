"""Modal dispersion curves of the layered half-space against an independent code.

The reference is ``disba`` (a numba port of Herrmann's surf96: Dunkin's delta
matrix for Rayleigh waves, the Haskell-Thomson propagator for Love waves),
a test-only dependency.  Both codes compute the modes of the ELASTIC medium
(loss factors ignored).  disba works in km, km/s and g/cm^3 and takes
periods; it leaves out the points where a mode does not exist.
"""

from __future__ import annotations

import numpy as np
import pytest

from railvib.ground import Layer, LayeredHalfspace, ground
from railvib.ground.layered import rayleigh_speed

disba = pytest.importorskip("disba")

#: 4 m of soft soil over a stiffer half-space (the issue's ground)
ISSUE_GROUND = LayeredHalfspace((Layer(4.0, cp=300.0, cs=150.0, rho=1900.0, loss_factor=0.1),
                                 Layer(None, cp=700.0, cs=350.0, rho=2000.0, loss_factor=0.06)))
GROUNDS = {"issue": ISSUE_GROUND, "thesis_two_layer": ground("two_layer")}
F_BAND = np.linspace(2.0, 100.0, 50)
#: disba's phase-speed step of its root bracketing, km/s.  Its default 5 m/s misses
#: roots within one step of the half-space shear speed (just above a cut-off) and, at high
#: frequency, higher modes crowding just above the layer's shear speed (at 1 kHz mode 1 of
#: the thesis ground lies 0.025 m/s above it); 1 cm/s finds them all.
DISBA_DC = 1e-5


def disba_curves(model: LayeredHalfspace, f, n_modes: int, wave: str = "rayleigh"):
    """Phase speeds (n_f, n_modes), m/s, from disba; NaN where disba finds no mode."""
    lay = model.layers
    thickness = np.array([l.thickness for l in lay[:-1]] + [1.0]) / 1e3  # last: ignored
    pd = disba.PhaseDispersion(thickness, np.array([l.cp for l in lay]) / 1e3,
                               np.array([l.cs for l in lay]) / 1e3,
                               np.array([l.rho for l in lay]) / 1e3, dc=DISBA_DC)
    f = np.asarray(f, dtype=float)
    order = np.argsort(1.0 / f)
    period = (1.0 / f)[order]
    out = np.full((f.size, n_modes), np.nan)
    for m in range(n_modes):
        curve = pd(period, mode=m, wave=wave)
        for t, c in zip(curve.period, curve.velocity):
            out[order[np.argmin(np.abs(period - t))], m] = 1e3 * c
    return out


def assert_matches_disba(model, f, n_modes, wave="rayleigh", rtol=5e-3):
    ours = model.dispersion_curves(f, n_modes, wave_type=wave)
    ref = disba_curves(model, f, n_modes, wave)
    both = np.isfinite(ours) & np.isfinite(ref)
    # every mode disba finds is found, at the same phase speed
    assert np.array_equal(np.isfinite(ref), both), (ours, ref)
    err = np.abs(ours[both] / ref[both] - 1.0)
    assert err.max() < rtol, (err.max(), ours, ref)
    return ours, ref, err


@pytest.mark.parametrize("name", sorted(GROUNDS))
def test_rayleigh_modes_match_disba(name):
    model = GROUNDS[name]
    ours, ref, err = assert_matches_disba(model, F_BAND, 3)
    # modes 0-2 all cut on inside the band, and there are enough points to mean something
    assert np.all(np.isfinite(ours[-1])) and np.sum(np.isfinite(ours)) > 120
    assert err.max() < 1e-4  # in fact the two codes agree to ~1e-6
    # a mode is NaN only below its cut-off: once it exists it stays (normal dispersion)
    for m in range(3):
        first = np.argmax(np.isfinite(ours[:, m]))
        assert np.all(np.isfinite(ours[first:, m]))
        assert np.all(np.isnan(ours[:first, m]))
    # what railvib finds and disba does not lies right at a cut-off (c -> cs of the half-space)
    extra = np.isfinite(ours) & np.isnan(ref)
    assert np.all(ours[extra] > 0.995 * model.layers[-1].cs)


@pytest.mark.parametrize("name", sorted(GROUNDS))
def test_modes_are_continuous_in_frequency(name):
    # these normally dispersive grounds have phase speeds falling with frequency: a jump to
    # the next mode up (+13 % in the reported case) breaks that, and any jump is a kink as
    # large as the gap between the modes, while on a 0.5 Hz grid the straight-line
    # extrapolation from the two previous points predicts a mode within 3.6 % (the
    # steepest place: the fundamental mode's drop at 16 Hz on the thesis ground)
    model = GROUNDS[name]
    f = np.arange(2.0, 100.01, 0.5)
    c = model.dispersion_curves(f, 3)
    for m in range(3):
        cm = c[:, m]
        first = np.argmax(np.isfinite(cm))
        assert np.all(np.isfinite(cm[first:]))
        cm = cm[first:]
        assert np.all(np.diff(cm) <= 1e-9 * cm[1:]), m
        kink = np.abs(cm[2:] - (2.0 * cm[1:-1] - cm[:-2])) / cm[2:]
        assert kink.max() < 0.05, (m, kink.max())


def test_issue_case_third_mode_is_smooth():
    # reported: 274.9, 311.6, 263.8 m/s at 50, 52, 54 Hz (a jump to the fourth mode at 52 Hz)
    f = np.linspace(2.0, 100.0, 50)
    c = ISSUE_GROUND.dispersion_curves(f, n_modes=3)
    sel = np.isin(f, [50.0, 52.0, 54.0])
    third = c[sel, 2]
    ref = disba_curves(ISSUE_GROUND, [50.0, 52.0, 54.0], 3)[:, 2]
    np.testing.assert_allclose(third, ref, rtol=1e-4)
    np.testing.assert_allclose(third, [274.86, 269.50, 263.77], atol=0.02)
    assert abs(third[1] - 0.5 * (third[0] + third[2])) < 2e-3 * third[1]


@pytest.mark.parametrize("name", sorted(GROUNDS))
def test_high_frequency_modes_match_disba(name):
    # the secular function uses only decaying exponentials: no overflow at high frequency
    model = GROUNDS[name]
    f = np.array([200.0, 500.0, 1000.0])
    ours, _, err = assert_matches_disba(model, f, 3)
    assert np.all(np.isfinite(ours)) and err.max() < 1e-4
    top = model.layers[0]
    assert abs(ours[-1, 0] / rayleigh_speed(top.cp, top.cs) - 1.0) < 1e-3


@pytest.mark.parametrize("name", sorted(GROUNDS))
def test_love_modes_match_disba(name):
    ours, _, err = assert_matches_disba(GROUNDS[name], F_BAND, 3, wave="love")
    assert np.sum(np.isfinite(ours)) > 100 and err.max() < 1e-4


@pytest.mark.parametrize("preset", ["soft", "stiff", "horstwalde"])
def test_homogeneous_halfspace_gives_the_rayleigh_speed(preset):
    model = ground(preset)
    lay = model.layers[0]
    c = model.dispersion_curves([0.5, 10.0, 100.0, 1000.0], 2)
    np.testing.assert_allclose(c[:, 0], rayleigh_speed(lay.cp, lay.cs), rtol=1e-3)
    # one mode only; a higher mode does not exist (NaN, not a copy of the first)
    assert np.all(np.isnan(c[:, 1]))


def test_higher_modes_crowding_above_the_layer_shear_speed():
    # at high frequency the higher modes of the 3 m layer crowd just above its shear speed,
    # c - cs ~ cs (n pi cs / (omega h))^2 / 2: closer than 1e-5 cs at 5 kHz, found in order
    model = ground("two_layer")
    c = model.dispersion_curves([5e3, 2e4], 3)
    cs = model.layers[0].cs
    excess = c[:, 1:] / cs - 1.0
    assert np.all(excess > 0.0) and np.all(excess[0] < 1e-4)
    np.testing.assert_allclose(excess[0] / excess[1], 16.0, rtol=0.05)  # 1 / f^2
    np.testing.assert_allclose(excess[:, 1] / excess[:, 0], 4.0, rtol=0.05)  # n^2
    top = model.layers[0]
    np.testing.assert_allclose(c[:, 0], rayleigh_speed(top.cp, top.cs), rtol=1e-9)


@pytest.mark.parametrize("wave", ["rayleigh", "love"])
def test_secular_function_is_continuous_through_the_layer_wave_speeds(wave):
    # scaled by exp(1j Im(nu) h) / nu per layer and wave, the determinant is real, continuous
    # and not zero where a layer's waves turn from evanescent to propagating (c = cs, cp);
    # without the 1 / nu it would vanish there (spurious roots)
    from railvib.ground.layered import _secular

    layers = ISSUE_GROUND._elastic_layers()
    for c_w in (150.0, 300.0) if wave == "rayleigh" else (150.0,):
        c = c_w * (1.0 + np.array([-1e-3, -1e-10, 0.0, 1e-10, 1e-3]))
        vals = _secular(c, np.full(5, 2 * np.pi * 40.0), layers, wave == "love")
        assert np.all(np.isfinite(vals))
        np.testing.assert_allclose(vals[1:4], vals[2], rtol=1e-4)
        assert abs(vals[2]) > 0.02 * max(abs(vals[0]), abs(vals[4]))


def test_root_search_finds_two_roots_between_two_samples():
    # a pair 0.01 apart on a grid of spacing 1: no sign change, caught at the |f| minimum
    from railvib.ground.layered import _secular_roots

    def fun(c, om):
        return (c - 100.3) * (c - 100.31) * om

    grid = np.arange(90.0, 111.0)
    roots = _secular_roots(fun, np.array([1.0, 2.0]), [grid, grid], 3)
    for r in roots:
        np.testing.assert_allclose(r, [100.3, 100.31], rtol=1e-10)
    # with a single root requested only the lower one
    assert _secular_roots(fun, np.array([1.0]), [grid], 1)[0].size == 1


@pytest.mark.parametrize("kwargs, name", [({"n_scan": 8}, "n_scan"), ({"n_modes": 0}, "n_modes"),
                                          ({"wave_type": "scholte"}, "wave_type")])
def test_bad_arguments_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ground("soft").dispersion_curves([10.0], **kwargs)
