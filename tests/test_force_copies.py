"""Copies of sleeper forces for a longer pass-by (thesis ch. 2.3.1): against
closed-form moving pulses and against a longer time-domain simulation."""

from types import SimpleNamespace

import numpy as np
import pytest

from railvib import hybrid, presets, timedomain as td, vehicle as V
from test_hybrid_chain import DecayingWaveGround

SPACING = 0.6


def moving_pulses(time, x, speed, t0=0.6, width=0.02):
    """Force of a pulse travelling at ``speed``: sleeper at x loaded at t0 + x / speed."""
    return np.exp(-((time[None, :] - t0 - x[:, None] / speed) / width) ** 2)


@pytest.mark.parametrize("speed", [12.0, 13.9])  # 12: a whole number of steps per copy; 13.9: not
def test_copies_are_the_block_moved_along_and_delayed(speed):
    dt = 1e-3
    t = 0.25 + np.arange(2000) * dt
    x = 3.0 + np.arange(10) * SPACING
    new_t, new_f, new_x = hybrid.replicate_sleeper_forces(t, moving_pulses(t, x, speed), x, speed,
                                                          copies_after=2, copies_before=1)
    np.testing.assert_allclose(new_x, 3.0 + SPACING * np.arange(-10, 30), atol=1e-12)
    np.testing.assert_allclose(np.diff(new_t), dt, rtol=1e-9)
    delay = 10 * SPACING / speed
    assert new_t[0] <= t[0] - delay + 1e-12 and new_t[-1] >= t[-1] + 2 * delay - dt - 1e-12
    # The block keeps its own samples (a whole-step shift of the record).
    k0 = int(round((t[0] - new_t[0]) / dt))
    np.testing.assert_allclose(new_f[10:20, k0:k0 + t.size], moving_pulses(t, x, speed), atol=1e-12)
    # Every copy is the pulse that would have passed there.
    np.testing.assert_allclose(new_f, moving_pulses(new_t, new_x, speed), atol=1e-12)


def test_block_selection_and_no_copies():
    t = np.arange(1000) * 1e-3
    x = np.arange(12) * SPACING
    f = moving_pulses(t, x, 10.0)
    mask = np.zeros(12, bool)
    mask[3:9] = True
    new_t, new_f, new_x = hybrid.replicate_sleeper_forces(t, f, x, 10.0, copies_after=1, block=mask)
    np.testing.assert_allclose(new_x, x[3] + SPACING * np.arange(12))
    np.testing.assert_allclose(new_f[:6, :t.size], f[3:9], atol=1e-12)
    same = hybrid.replicate_sleeper_forces(t, f, x, 10.0, copies_after=0, block=slice(3, 9))
    np.testing.assert_array_equal(same[1], f[3:9])
    np.testing.assert_array_equal(same[0], t)


def test_copies_of_a_short_run_match_a_longer_simulation():
    # Smooth rail on a uniform track: the forces under a sleeper are the same
    # history at each sleeper, delayed by the travel time.  A 90 m run's valid
    # sleepers (17 m of track), copied once, against a 150 m run: same
    # positions, same times.
    track, train, speed = presets.convurt_track(), V.Train((V.convurt_car("motor"),)), 20.0
    short = td.simulate(train, track, speed, track_length=90.0, progress=False)
    long = td.simulate(train, track, speed, track_length=150.0, progress=False)
    t, f, x = hybrid.replicate_sleeper_forces(short.time, short.sleeper_force, short.sleeper_positions,
                                              speed, copies_after=1, block=short.valid_sleepers)
    assert x.size == 2 * np.count_nonzero(short.valid_sleepers) and t[0] == long.time[0]
    index = np.searchsorted(long.sleeper_positions, x)
    np.testing.assert_allclose(long.sleeper_positions[index], x, atol=1e-9)
    assert np.all(long.valid_sleepers[index])
    n = t.size
    reference = long.sleeper_force[index, :n]
    peak = np.max(np.abs(reference))
    assert np.max(np.abs(f - reference)) < 1e-3 * peak  # measured 1.4e-4
    # And so at a receiver beside the copied half (band levels within 0.05 dB).
    ground = DecayingWaveGround()
    copied = hybrid.receiver_response(short, ground, [(x[-1] - 5.0, 6.0)], fmin=4.0, fmax=160.0,
                                      force_copies_after=1, train_length=train.length)
    simulated = SimpleNamespace(time=long.time[:n], sleeper_force=long.sleeper_force_total[index, :n],
                                sleeper_positions=x, speed=speed)
    ref = hybrid.receiver_response(simulated, ground, [(x[-1] - 5.0, 6.0)], fmin=4.0, fmax=160.0,
                                   train_length=train.length)
    assert copied.duration == pytest.approx(ref.duration)
    np.testing.assert_allclose(copied.band_levels, ref.band_levels, atol=0.05)
    assert copied.inputs["force_copies_after"] == 1 and copied.inputs["loaded_sleepers"][2] == x.size


def test_receiver_response_copies_equal_copying_first():
    t = np.arange(4096) * 1e-3
    x = np.arange(8) * SPACING
    pb = SimpleNamespace(time=t, sleeper_force=1e3 * moving_pulses(t, x, 10.0, t0=0.5), sleeper_positions=x,
                         speed=10.0)
    ground = DecayingWaveGround()
    res = hybrid.receiver_response(pb, ground, [(2.0, 5.0)], fmin=5, fmax=100, force_copies_before=2,
                                   force_copies_after=1)
    t2, f2, x2 = hybrid.replicate_sleeper_forces(t, pb.sleeper_force, x, 10.0, copies_after=1, copies_before=2)
    ref = hybrid.receiver_response(SimpleNamespace(time=t2, sleeper_force=f2, sleeper_positions=x2, speed=10.0),
                                   ground, [(2.0, 5.0)], fmin=5, fmax=100)
    np.testing.assert_allclose(res.psd, ref.psd, rtol=1e-12)
    # Four blocks instead of one: four times the force energy (the shifts move it, whole).
    assert np.sum(f2**2) == pytest.approx(4 * np.sum(pb.sleeper_force**2), rel=1e-9)


def test_bad_input_is_named():
    t = np.arange(100) * 1e-3
    x = np.arange(5) * SPACING
    f = np.zeros((5, 100))
    cases = [
        (dict(speed=0.0), "speed"),
        (dict(speed=10.0, copies_after=-1), "copies_after"),
        (dict(speed=10.0, copies_before=1.5), "copies_before"),
        (dict(speed=10.0, copies_after=101), "copies_after"),
        (dict(speed=10.0, copies_after="two"), "copies_after = 'two': must be an integer from 0 to 100"),
        (dict(speed=10.0, block=[0, 2, 3]), "consecutive"),
        (dict(speed=10.0, block=np.ones(4, bool)), "mask"),
    ]
    for kwargs, match in cases:
        with pytest.raises(ValueError, match=match):
            hybrid.replicate_sleeper_forces(t, f, x, **kwargs)
    with pytest.raises(ValueError, match="spacing"):
        hybrid.replicate_sleeper_forces(t, f, np.array([0, 0.6, 1.2, 1.9, 2.4]), 10.0)
    with pytest.raises(ValueError, match="forces"):
        hybrid.replicate_sleeper_forces(t, f[:, :50], x, 10.0)
    pb = SimpleNamespace(time=t, sleeper_force=f, sleeper_positions=x)  # no speed
    with pytest.raises(ValueError, match="speed"):
        hybrid.receiver_response(pb, DecayingWaveGround(), [(0.0, 5.0)], fmin=5, fmax=100,
                                 force_copies_after=1)


def test_copied_record_duration_is_the_length_of_the_copied_record():
    t = np.arange(1000) * 1e-3
    x = np.arange(12) * SPACING
    mask = np.zeros(12, bool)
    mask[2:9] = True
    pb = SimpleNamespace(time=t, sleeper_force=moving_pulses(t, x, 13.9), sleeper_positions=x,
                         valid_sleepers=mask)
    for before, after in ((0, 0), (1, 0), (2, 3)):
        t2, _, _ = hybrid.replicate_sleeper_forces(t, pb.sleeper_force, x, 13.9, copies_after=after,
                                                   copies_before=before, block=mask)
        assert hybrid.copied_record_duration(pb, 13.9, before, after) == pytest.approx(
            hybrid.record_duration(t2), rel=1e-12)
