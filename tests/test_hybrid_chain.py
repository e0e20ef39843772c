"""The whole coupling chain PassBy -> ground -> receiver, with simple grounds
whose answers are known in closed form."""

from types import SimpleNamespace

import numpy as np
import pytest

from railvib import hybrid, spectra
from railvib.ground.base import GroundModel


class DecayingWaveGround(GroundModel):
    """A toy axisymmetric ground whose mobility has a frequency-independent magnitude:
    Y = 1j w alpha = y0 exp(-i w r / c) / sqrt(1 + r) (m/s/N)."""

    def __init__(self, y0=1e-7, c=150.0):
        self.y0, self.c = y0, c

    def __repr__(self):  # the GroundCache key
        return f"DecayingWaveGround(y0={self.y0!r}, c={self.c!r})"

    def transfer_receptance(self, f, x, y, component="zz"):
        r = np.hypot(np.asarray(x, float), np.asarray(y, float))
        w = 2 * np.pi * np.asarray(f, float)[:, None]
        return self.y0 * np.exp(-1j * w * r[None, :] / self.c) / np.sqrt(1.0 + r[None, :]) / (1j * w)


def harmonic_passby(f0=40.0, amplitude=1000.0, dt=1e-3, n=8192, positions=(0.0,)):
    t = np.arange(n) * dt
    forces = np.array([amplitude * np.cos(2 * np.pi * f0 * t) for _ in positions])
    return SimpleNamespace(time=t, sleeper_force=forces, sleeper_positions=np.asarray(positions))


def test_single_harmonic_force_gives_the_ground_mobility():
    # A whole number of cycles in the record: the receiver mean square is
    # |Y(f0)|^2 F0^2 / 2 (the finite record spreads the line over neighbouring
    # bins; |Y| is flat here, so only the leakage out of the 9-112 Hz range, ~2e-4, is lost).
    dt, n = 1e-3, 8192
    f0 = round(40.0 * n * dt) / (n * dt)
    pb = harmonic_passby(f0=f0, dt=dt, n=n)
    ground = DecayingWaveGround()
    res = hybrid.receiver_response(pb, ground, [(0.0, 8.0)], fmin=10, fmax=100)
    df = res.frequency[1] - res.frequency[0]
    mean_square = np.sum(res.psd[0]) * df
    y = 1j * 2 * np.pi * f0 * ground.transfer_receptance([f0], [0.0], [8.0])[0, 0]
    expected = abs(y) ** 2 * 1000.0**2 / 2
    assert mean_square == pytest.approx(expected, rel=1e-3)
    # The band containing f0 holds it all but the leakage of the 8 s record
    # into the neighbouring bands (~0.3%).
    band = np.searchsorted(res.bands.upper, f0)
    assert res.band_levels[0, band] == pytest.approx(10 * np.log10(expected / 1e-18), abs=0.05)
    # Time history: steady-state amplitude |Y| F0 in the middle of the record.
    mid = res.velocity[0, n // 4: 3 * n // 4]
    assert np.max(np.abs(mid)) == pytest.approx(abs(y) * 1000.0, rel=0.02)


def test_delayed_copies_interfere_as_the_geometry_says():
    # Two sleepers with the same force, receiver on the perpendicular bisector:
    # equal paths -> fully coherent, 6.02 dB above one sleeper.
    dt, n = 1e-3, 8192
    f0 = round(40.0 * n * dt) / (n * dt)
    one = hybrid.receiver_response(harmonic_passby(f0, dt=dt, n=n, positions=(-2.0,)),
                                   DecayingWaveGround(), [(0.0, 6.0)], fmin=10, fmax=100)
    two = hybrid.receiver_response(harmonic_passby(f0, dt=dt, n=n, positions=(-2.0, 2.0)),
                                   DecayingWaveGround(), [(0.0, 6.0)], fmin=10, fmax=100)
    band = np.searchsorted(one.bands.upper, f0)
    assert two.band_levels[0, band] - one.band_levels[0, band] == pytest.approx(20 * np.log10(2), abs=0.01)


def test_passage_time_normalisation_and_inputs_are_recorded():
    pb = harmonic_passby()
    pb.train_length, pb.speed = 20.0, 10.0
    res = hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 4.0), (0.0, 10.0)], fmin=10, fmax=100)
    T = res.duration
    np.testing.assert_allclose(res.band_levels_passage - res.band_levels, 10 * np.log10(T / 2.0))
    assert res.inputs["fmax"] == 100 and "railvib_version" in res.inputs
    assert res.psd.shape == (2, res.frequency.size)
    # Levels fall with distance for a decaying ground.
    assert res.overall_levels[0] > res.overall_levels[1]


def test_bad_input():
    pb = harmonic_passby()
    with pytest.raises(ValueError, match="receivers"):
        hybrid.receiver_response(pb, DecayingWaveGround(), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="fmax"):
        hybrid.receiver_response(pb, DecayingWaveGround(), [(0, 4)], fmax=800.0)
    pb.sleeper_positions = np.array([0.0, 1.0])
    with pytest.raises(ValueError, match="sleeper"):
        hybrid.receiver_response(pb, DecayingWaveGround(), [(0, 4)])


def test_end_to_end_harmonic_force_on_layered_halfspace():
    # A stationary harmonic point force through the whole chain reproduces the
    # layered-ground receptance: mean square = |i w alpha(f0, r)|^2 F0^2 / 2.
    from railvib.presets import ground

    soft = ground("soft")
    dt, n = 2e-3, 2048
    f0 = round(40.0 * n * dt) / (n * dt)
    pb = harmonic_passby(f0=f0, dt=dt, n=n)
    res = hybrid.receiver_response(pb, soft, [(0.0, 8.0)], fmin=31.5, fmax=50)
    alpha = soft.surface_receptance([f0], [8.0])[0, 0]
    expected = abs(2 * np.pi * f0 * alpha) ** 2 * 1000.0**2 / 2
    df = res.frequency[1] - res.frequency[0]
    # The finite record spreads the line over neighbouring bins where |Y| differs
    # slightly: allow 0.05 dB.
    assert 10 * np.log10(np.sum(res.psd[0]) * df / expected) == pytest.approx(0.0, abs=0.05)
    k = np.argmin(np.abs(res.frequency - f0))
    y_chain = res.mobility[0, 0, k]
    assert y_chain == pytest.approx(1j * 2 * np.pi * f0 * alpha, rel=1e-10)


def test_longer_averaging_time_lowers_levels_by_its_ratio():
    # Zero-padding to twice the record length: same energy over twice the time.
    pb = harmonic_passby()
    T = pb.time.size * (pb.time[1] - pb.time[0])
    a = hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 6.0)], fmin=10, fmax=100)
    b = hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 6.0)], fmin=10, fmax=100,
                                 duration=2 * T)
    assert b.duration == pytest.approx(2 * T)
    assert b.overall_levels[0] - a.overall_levels[0] == pytest.approx(-10 * np.log10(2), abs=0.02)
    with pytest.raises(ValueError, match="duration"):
        hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 6.0)], duration=0.5 * T)


def test_interpolated_ground_grid_matches_exact_evaluation():
    # Thousands of pass-by frequencies: the ground is evaluated on a coarser grid
    # (0.25 Hz here) and interpolated in log-magnitude and unwrapped phase. On the
    # dispersive two-layer ground, with sleepers up to 20 m away, the error stays
    # below 0.5 % of the largest sleeper mobility at every frequency; a pool of
    # workers gives the same numbers as the serial loop.
    from concurrent.futures import ThreadPoolExecutor

    from railvib.presets import ground

    g = ground("two_layer")
    f = np.arange(5.0, 60.0, 0.05)
    xs = np.arange(0.0, 41.0, 4.064)
    grid = hybrid.ground_frequency_grid(f, 20.4, g.slowest_wave_speed)
    assert grid is not None and grid[1] - grid[0] == pytest.approx(0.25)
    exact = hybrid.ground_mobilities(g, f, xs, [(20.0, 4.0)], frequency_step=0)[0]
    with ThreadPoolExecutor(2) as pool:
        interp = hybrid.ground_mobilities(g, f, xs, [(20.0, 4.0)], executor=pool)[0]
    err = np.abs(interp - exact) / np.abs(exact).max(axis=0)
    assert err.max() < 5e-3
    serial = hybrid.ground_mobilities(g, f, xs, [(20.0, 4.0)])[0]
    np.testing.assert_allclose(serial, interp, rtol=1e-12)


def test_ground_cache_reuses_and_shares_results(tmp_path):
    ground = DecayingWaveGround()
    f = np.linspace(10.0, 50.0, 30)
    xs = np.arange(0.0, 10.0, 1.0)
    cache = hybrid.GroundCache(tmp_path / "cache")
    first = hybrid.ground_mobilities(ground, f, xs, [(5.0, 4.0)], cache=cache)
    again = hybrid.ground_mobilities(ground, f, xs, [(5.0, 4.0)], cache=cache)
    assert (cache.hits, cache.misses) == (1, 1)
    np.testing.assert_array_equal(first, again)
    # (R, N, n_f), stored frequency-major (sleepers contiguous), as receiver_spectrum reads it fastest.
    assert first.shape == (1, xs.size, f.size) and first.strides[1] == first.itemsize
    # A second process sees the files; other inputs are other keys.
    other = hybrid.GroundCache(tmp_path / "cache")
    np.testing.assert_array_equal(hybrid.ground_mobilities(ground, f, xs, [(5.0, 4.0)], cache=other), first)
    assert other.hits == 1
    hybrid.ground_mobilities(DecayingWaveGround(c=200.0), f, xs, [(5.0, 4.0)], cache=other)
    hybrid.ground_mobilities(ground, f, xs, [(5.0, 6.0)], cache=other)
    assert other.misses == 2


def test_ground_cache_key_sees_whole_arrays_and_refuses_addresses():
    from railvib.ground import bem25d, ground as preset_ground

    f, x, y = np.array([10.0]), np.zeros(1), np.full(1, 4.0)
    a = bem25d.halfspace(preset_ground("soft"), 0.1, 60.0)
    nodes = a.mesh.nodes.copy()
    nodes[600, 0] += 1e-9  # one interior node moved by a nanometre: numpy's repr would elide it
    b = bem25d.Model(bem25d.Mesh(nodes, a.mesh.elements, a.mesh.domains, a.mesh.truncated_ends),
                     a.materials, a.boundary_conditions, load_node=a.load_node)
    assert "..." in repr(a)
    assert hybrid.GroundCache.key(a, f, x, y, "zz", {}) != hybrid.GroundCache.key(b, f, x, y, "zz", {})
    two = bem25d.layered(preset_ground("two_layer"), 0.25, 30.0)
    assert hybrid.GroundCache.key(two, f, x, y, "zz", {}) == hybrid.GroundCache.key(
        bem25d.layered(preset_ground("two_layer"), 0.25, 30.0), f, x, y, "zz", {})

    class Anonymous(DecayingWaveGround):
        __repr__ = object.__repr__

    with pytest.raises(ValueError, match="memory address"):
        hybrid.GroundCache.key(Anonymous(), f, x, y, "zz", {})


def test_acceleration_and_weighted_overall_levels_of_a_harmonic_force():
    # A whole number of 8 Hz cycles: all the energy sits at 8 Hz, where
    # ISO 2631-2:2003 Wm is -4.74 dB (ISO 8041 parameters; -4.70 dB at the band
    # centre 7.943 Hz, Table B.9) and DIN 4150-2 KB is 1 / sqrt(1 + (5.6 / 8)^2).
    dt, n = 1e-3, 16384
    f0 = round(8.0 * n * dt) / (n * dt)
    pb = harmonic_passby(f0=f0, dt=dt, n=n)
    pb.train_length, pb.speed = 20.0, 10.0
    res = hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 8.0)], fmin=2, fmax=50)
    np.testing.assert_allclose(res.weighted_overall_levels("none"), res.overall_levels, atol=1e-10)
    unweighted = res.overall_levels[0]
    assert res.weighted_overall_levels("wm")[0] - unweighted == pytest.approx(-4.74, abs=0.03)
    kb = -10 * np.log10(1 + (5.6 / f0) ** 2)
    assert res.weighted_overall_levels("kb")[0] - unweighted == pytest.approx(kb, abs=0.03)
    band = int(np.searchsorted(res.bands.upper, f0))
    acc = res.band_acceleration_levels()
    # L_a = L_v + 20 log10(2 pi f0) + 20 log10(1e-9 / 1e-6) in the band of f0.
    expected = res.band_levels[0, band] + 20 * np.log10(2 * np.pi * f0) - 60.0
    assert acc[0, band] == pytest.approx(expected, abs=0.02)
    passage = 10 * np.log10(res.duration / 2.0)
    np.testing.assert_allclose(res.band_acceleration_levels(passage=True), acc + passage)
    np.testing.assert_allclose(res.weighted_overall_levels("wm", passage=True),
                               res.weighted_overall_levels("wm") + passage)
    with pytest.raises(ValueError, match="weighting"):
        res.weighted_overall_levels("xx")


def test_a_record_shorter_than_the_passage_is_flagged():
    pb = harmonic_passby(n=2048)  # 2.05 s of forces
    pb.train_length, pb.speed = 40.0, 10.0  # t_v = 4 s
    with pytest.warns(UserWarning, match="less than the train's passage time t_v = 4 s"):
        hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 8.0)], fmin=10, fmax=100, duration=8.0)
    pb.train_length = 15.0  # t_v = 1.5 s: no warning
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 8.0)], fmin=10, fmax=100)
