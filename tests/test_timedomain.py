"""Tests of the time-domain train/track engine (railvib.timedomain, issue 4).

References are independent of the engine: the static load shares of the cars,
the closed-form flexibility solution of a free Euler-Bernoulli beam on discrete
springs, the symmetry of an undamped moving-load response, the analytical
contact-filter model of railvib.contact (thesis eq. 3.14) with the FE track
receptance, and a plain NumPy/SciPy implementation of the same model
(railvib.testing.timedomain_reference).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from railvib import contact, presets, roughness, spectra, timedomain as td, track as tk, vehicle as V

G = V.GRAVITY
TRACK = presets.convurt_track()
ONE_CAR = V.Train((V.convurt_car("motor"),))


def _car_wheel_load(car: V.Car) -> float:
    """Static load of one wheel on one rail of a two-rail track, from the car data, N."""
    frame = car.bogie_frame_mass
    return 0.5 * G * (car.body_mass / 4 + frame / 2 + car.wheelset.mass)


# ------------------------------------------------------------------ statics


def test_static_train_at_rest_carries_its_weight():
    train = presets.test_train_3car()
    p = td.simulate(train, TRACK, 0.0, duration=0.05, progress=False)
    weight = G * (2 * (15330 + 2 * 6690) + (10600 + 2 * 4170))  # appendix A, kg -> N
    expected = np.repeat([_car_wheel_load(c) for c in train.cars], 4)
    for k in (0, -1):  # at the start and at the end of the held interval
        total = p.sleeper_force_total[:, k].sum()
        assert abs(total - weight) < 0.005 * weight, (total, weight)
        np.testing.assert_allclose(p.contact_force[:, k], expected, rtol=0.005)
    np.testing.assert_allclose(p.static_wheel_loads, expected, rtol=1e-9)
    # Loads differ between motor and trailer cars (thesis fig. 3.38).
    assert p.contact_force[4, 0] < 0.7 * p.contact_force[0, 0]


def test_static_equilibrium_with_resilient_pads_and_a_joint():
    # Pads give the sleepers their own dofs and the joint adds clamp dofs (both
    # appended after the rail dofs): the engine's banded reordering must cope.
    padded = dataclasses.replace(TRACK, pad=tk.RailPad(stiffness=3e8, loss_factor=0.2))
    p = td.simulate(ONE_CAR, padded, 0.0, duration=0.02, progress=False,
                    joint=roughness.RailJoint(15.748, dip_depth=0.0))
    weight = G * ONE_CAR.total_mass
    assert abs(p.sleeper_force_total[:, -1].sum() - weight) < 0.005 * weight
    np.testing.assert_allclose(p.contact_force[:, -1], _car_wheel_load(ONE_CAR.cars[0]), rtol=0.005)


def _discrete_support_static(ei, k, x_sup, x_load, f_load, x_eval):
    """Free EB beam on springs k at x_sup under point loads: exact flexibility solution.

    w(x) = a + b x + sum_j P_j g(x - xi_j) - sum_n R_n g(x - x_n), g(r) = |r|^3 / (12 EI),
    with w(x_n) = R_n / k and overall force and moment equilibrium (which make
    the moment and shear vanish beyond the outermost points: free ends).
    """
    g = lambda r: np.abs(r) ** 3 / (12.0 * ei)
    n = x_sup.size
    a = np.zeros((n + 2, n + 2))
    rhs = np.zeros(n + 2)
    a[:n, :n] = -g(x_sup[:, None] - x_sup[None, :]) - np.eye(n) / k
    a[:n, n] = 1.0
    a[:n, n + 1] = x_sup
    rhs[:n] = -(g(x_sup[:, None] - x_load[None, :]) @ f_load)
    a[n, :n] = 1.0
    rhs[n] = f_load.sum()
    a[n + 1, :n] = x_sup
    rhs[n + 1] = f_load @ x_load
    sol = np.linalg.solve(a, rhs)
    r, c0, c1 = sol[:n], sol[n], sol[n + 1]
    return c0 + c1 * x_eval + g(x_eval - x_load) @ f_load - g(x_eval - x_sup) @ r


def test_slow_moving_loads_reproduce_the_static_deflection():
    speed = 2.0
    p = td.simulate(ONE_CAR, TRACK, speed, dt=4e-4, duration=9.0, progress=False,
                    rail_output_x=[21.336, 25.4], output_every=25)
    ei = TRACK.rail.bending_stiffness
    xs = p.sleeper_positions
    x_w = p.wheel_positions
    err = []
    for j, x_o in enumerate(p.rail_output_x):
        exact = np.array([_discrete_support_static(ei, TRACK.support.stiffness, xs, x_w[:, k],
                                                   p.contact_force[:, k], np.array([x_o]))[0]
                          for k in range(p.time.size)])
        err.append(np.max(np.abs(p.rail_displacement[j] - exact)) / np.max(np.abs(exact)))
        assert np.max(np.abs(exact)) > 2e-4  # the car passed over the point
    assert max(err) < 0.02, err


def _passage_asymmetry(p, speed):
    """Asymmetry of the rail displacement at the output point about the car centre's passage."""
    w = p.rail_displacement[0]
    centre = p.wheel_positions.mean(axis=0)
    tau = (centre - p.rail_output_x[0]) / speed  # > 0 after passage
    t_pass = p.time[np.argmin(np.abs(tau))]
    lag = np.linspace(0.0, 9.0 / speed, 400)
    assert p.time[0] < t_pass - lag[-1] and t_pass + lag[-1] < p.time[-1]
    after = np.interp(t_pass + lag, p.time, w)
    before = np.interp(t_pass - lag, p.time, w)
    return np.max(np.abs(after - before)) / np.max(np.abs(w))


def test_undamped_fast_response_is_symmetric_about_the_load():
    undamped = dataclasses.replace(
        TRACK, rail=dataclasses.replace(TRACK.rail, loss_factor=0.0),
        support=dataclasses.replace(TRACK.support, loss_factor=0.0))
    speed = 40.0
    # Constant moving loads (the static wheel loads of one car), no vehicle dynamics.
    kw = dict(dt=1e-4, duration=1.1, progress=False, rail_output_x=[35.56], constant_loads=True)
    p = td.simulate(ONE_CAR, undamped, speed, **kw)
    sym = _passage_asymmetry(p, speed)
    # Not exactly 0: the undamped track keeps the start-up waves (the static
    # start differs from the moving steady state) and the discrete supports
    # radiate weakly above the track cut-on; measured 1.9 %.
    assert sym < 0.03, sym
    # With the heavy support damping of the real track the response lags the load.
    pd = td.simulate(ONE_CAR, TRACK, speed, **kw)
    assert _passage_asymmetry(pd, speed) > 3 * sym


# ------------------------------------------------------------------ roughness


ROUGH = roughness.ore_spectrum("low", min_wavelength=0.04, max_wavelength=10.0)


def test_roughness_contact_force_matches_the_contact_filter():
    speed = 13.9
    kw = dict(duration=3.0, dt=1e-4, progress=False, damping_reference_frequency=63.0)
    p = td.simulate(ONE_CAR, TRACK, speed, roughness=ROUGH, seed=1, **kw)
    smooth = td.simulate(ONE_CAR, TRACK, speed, **kw)
    keep = p.time > td.STARTUP_TIME
    # The smooth run removes the sleeper-passing (parametric) force, which the
    # analytical model does not contain; the rest is the roughness response.
    dyn = p.contact_force[:, keep] - smooth.contact_force[:, keep]
    bands, lev = td.third_octave_levels(dyn, p.sample_rate, 20, 200)
    sim = spectra.db_power(spectra.from_db_power(lev, 1.0).mean(axis=0), 1.0)  # energy mean of 4 wheels
    f = np.linspace(1.0, 300.0, 3000)
    rec = 0.5 * (tk.fe_receptance(TRACK, f, "midspan", damping="viscous", reference_frequency=63.0)
                 + tk.fe_receptance(TRACK, f, "sleeper", damping="viscous", reference_frequency=63.0))
    load = p.static_wheel_loads[0]
    wheel_radius = ONE_CAR.cars[0].wheelset.radius
    hz = contact.hertz(load, wheel_radius, wheel_radius / float(contact.hertz_curvature_ratio(2.0)))
    ana = contact.contact_force_band_levels(
        f, tk.mobility(f, rec), V.wheel_mobility(f, ONE_CAR.cars[0].wheelset),
        contact.contact_mobility(f, hz.stiffness), ROUGH.psd_frequency(f, speed), bands)
    diff = sim - ana
    assert np.all(np.abs(diff) < 3.0), dict(zip(bands.nominal, np.round(diff, 2)))
    # The engine is not trivially reproducing a flat spectrum: the levels vary by > 6 dB.
    assert np.ptp(ana) > 6.0
    # Sleeper force: low-pass (thesis fig. 3.43): over the whole pass-by its
    # levels below 8 Hz (the quasi-static passage of the axles) exceed those
    # from 20 to 200 Hz by more than 20 dB, while the contact force is not
    # low-pass (its dynamic part peaks in the 20-200 Hz range).
    s = int(np.flatnonzero(p.valid_sleepers)[0])
    lb, ls = td.third_octave_levels(p.sleeper_force[s], p.sample_rate, 1, 200)
    _, lc = td.third_octave_levels(p.contact_force[0], p.sample_rate, 1, 200)
    low, high = lb.nominal <= 8, lb.nominal >= 20
    assert ls[low].max() - ls[high].max() > 20.0, ls
    assert lc[low].max() - lc[high].max() < 5.0, lc


def test_wheel_roughness_repeats_every_turn():
    speed = 13.9
    circ = 2 * math.pi * ONE_CAR.cars[0].wheelset.radius
    n = 440
    turn = 2e-5 * np.cos(2 * math.pi * 3 * np.arange(n) / n)  # 3 waves per turn
    kw = dict(duration=2.0, progress=False, contact_damping_ratio=0.0)
    p = td.simulate(ONE_CAR, TRACK, speed, wheel_roughness=turn, **kw)
    smooth = td.simulate(ONE_CAR, TRACK, speed, **kw)
    keep = p.time > 0.5
    f, s = td.force_psd(p.contact_force[0, keep] - smooth.contact_force[0, keep], p.sample_rate)
    f_expected = 3 * speed / circ
    f_peak = f[np.argmax(s * (f > 5))]
    assert abs(f_peak - f_expected) < 1.0, (f_peak, f_expected)
    # A 1-D array is the turn profile of every wheel: the last wheel shows it too.
    f1, s1 = td.force_psd(p.contact_force[3, keep] - smooth.contact_force[3, keep], p.sample_rate)
    assert abs(f1[np.argmax(s1 * (f1 > 5))] - f_expected) < 1.0


# ------------------------------------------------------------------ joint


def test_joint_raises_forces_and_survives_loss_of_contact():
    speed = 13.9
    x_joint = 30.988  # midspan between sleepers
    kw = dict(duration=1.8, dt=1e-4, progress=False)
    smooth = td.simulate(ONE_CAR, TRACK, speed, **kw)
    jp = td.simulate(ONE_CAR, TRACK, speed, joint=roughness.RailJoint(x_joint), **kw)
    assert jp.metadata["joint_position_model"] == pytest.approx(x_joint)
    assert jp.contact_force[0].max() > 1.3 * smooth.contact_force[0].max()
    near = np.argmin(np.abs(jp.sleeper_positions - x_joint))
    far = near + 8
    assert jp.sleeper_force[near].max() > 1.05 * smooth.sleeper_force[near].max()
    assert abs(jp.sleeper_force[far].max() / smooth.sleeper_force[far].max() - 1) < 0.02
    # A deep, short angled dip at speed: the wheel leaves the rail, and lands again.
    hard = td.simulate(ONE_CAR, TRACK, 25.0, duration=1.0, dt=1e-4, progress=False,
                       joint=roughness.RailJoint(x_joint, dip_depth=0.006, dip_length=0.4, shape="angled"))
    f0 = hard.contact_force[0]
    assert np.all(np.isfinite(f0))
    assert f0.min() == 0.0 and np.any(hard.penetration[0] < 0)
    assert f0[-100:].min() > 0.5 * hard.static_wheel_loads[0]


# ------------------------------------------------------------------ engine details


def test_seeded_runs_are_bit_reproducible():
    kw = dict(roughness=ROUGH, wheel_roughness=ROUGH, duration=0.2, progress=False)
    a = td.simulate(ONE_CAR, TRACK, 13.9, seed=7, **kw)
    b = td.simulate(ONE_CAR, TRACK, 13.9, seed=7, **kw)
    c = td.simulate(ONE_CAR, TRACK, 13.9, seed=8, **kw)
    assert np.array_equal(a.contact_force, b.contact_force)
    assert np.array_equal(a.sleeper_force, b.sleeper_force)
    assert not np.array_equal(a.contact_force, c.contact_force)


def test_penetration_follows_the_position_dependent_contact_table():
    base = td.contact_table(0.35)
    c_h = base.c_h[0, 0]
    table = td.ContactTable(offsets=[-0.01, 0.01], positions=[0.0, 60.0],
                            c_h=[[c_h, c_h], [2 * c_h, 2 * c_h]],
                            rolling_radius=0.35 * np.ones((2, 2)), contact_angle=np.zeros((2, 2)))
    p = td.simulate(ONE_CAR, TRACK, 13.9, duration=0.3, contact=table, progress=False,
                    contact_damping_ratio=0.0)
    x = p.wheel_positions
    c_at = c_h * (1 + x / 60.0)
    np.testing.assert_allclose(p.penetration, (p.contact_force / c_at) ** (2 / 3), rtol=1e-6)


def test_bump_stop_force_is_the_piecewise_linear_law():
    k_bs = 5e6
    car = V.convurt_car("motor", bump_stop=V.BumpStop(clearance=0.0, stiffness=k_bs))
    p = td.simulate(V.Train((car,)), TRACK, 13.9, duration=0.6, progress=False,
                    joint=roughness.RailJoint(20.828, dip_depth=0.004))
    z = p.vehicle_displacement
    comp = z[0] + 5.17 * z[1] - z[2]                # body at the leading bogie minus the bogie
    excess = comp - comp[0]                         # static compression at t = 0
    np.testing.assert_allclose(p.bump_stop_force[0], 0.5 * k_bs * np.maximum(excess, 0.0),
                               atol=1e-6 * k_bs * np.abs(excess).max())
    assert p.bump_stop_force[0].max() > 0.0


def test_save_and_load_are_lossless(tmp_path):
    p = td.simulate(ONE_CAR, TRACK, 13.9, roughness=ROUGH, seed=3, duration=0.05, progress=False)
    path = tmp_path / "passby.npz"
    p.save(path)
    q = td.PassBy.load(path)
    for name in td._ARRAYS:
        assert np.array_equal(getattr(p, name), getattr(q, name)), name
    assert q.speed == p.speed and q.rails == 2
    assert q.metadata["railvib_version"] == p.metadata["railvib_version"]
    assert q.metadata["seed"] == "3"


def test_plots_return_figures():
    import matplotlib.figure

    p = td.simulate(ONE_CAR, TRACK, 13.9, roughness=ROUGH, seed=3, duration=0.5, progress=False)
    for fn in (td.plot_time_histories, td.plot_spectra, td.plot_third_octave):
        for which in ("contact", "sleeper"):
            assert isinstance(fn(p, which), matplotlib.figure.Figure)


def test_progress_callback_is_called():
    calls = []
    td.simulate(ONE_CAR, TRACK, 13.9, duration=0.3, progress=lambda fr, t, te: calls.append(fr))
    assert calls and calls[-1] == 1.0


def test_presets():
    train = presets.convurt_train()
    assert len(train.cars) == 7 and train.n_wheelsets == 28
    assert [c.name for c in train.cars] == ["motor", "trailer", "motor", "motor", "trailer", "trailer", "motor"]
    assert train.total_mass == pytest.approx(4 * (15330 + 2 * 6690) + 3 * (10600 + 2 * 4170))
    assert train.length == pytest.approx(112.29, abs=0.02)
    t3 = presets.test_train_3car()
    assert [c.name for c in t3.cars] == ["motor", "trailer", "motor"]
    assert np.all(np.diff(t3.axle_offsets) < 0)


# ------------------------------------------------------------------ reference implementation


def test_engine_agrees_with_the_numpy_reference():
    from railvib.testing.timedomain_reference import reference_simulate

    x = np.arange(0.0, 60.0, 0.005)
    prof = 5e-5 * np.sin(2 * math.pi * x / 0.7) + 2e-5 * np.sin(2 * math.pi * x / 0.11)
    kw = dict(duration=0.1, dt=1e-4, roughness=(x, prof), track_length=40.0)
    p = td.simulate(ONE_CAR, TRACK, 13.9, progress=False, **kw)
    ref = reference_simulate(ONE_CAR, TRACK, 13.9, **kw)
    scale = p.static_wheel_loads.max()
    assert np.max(np.abs(p.contact_force - ref["contact_force"])) < 1e-6 * scale
    assert np.max(np.abs(p.sleeper_force - ref["sleeper_force"])) < 1e-6 * scale


def test_newton_failure_names_time_and_wheel():
    from railvib import ConvergenceError

    with pytest.raises(ConvergenceError, match=r"t = .* s \(worst wheel \d"):
        td.simulate(ONE_CAR, TRACK, 13.9, roughness=ROUGH, seed=1, duration=0.05,
                    max_newton_iterations=1, progress=False)


# ------------------------------------------------------------------ bad input


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="track_length"):
        td.simulate(presets.test_train_3car(), TRACK, 13.9, track_length=40.0, progress=False)
    with pytest.raises(ValueError, match="dt"):
        td.simulate(ONE_CAR, TRACK, 13.9, dt=5e-3, duration=0.1, progress=False)
    with pytest.raises(ValueError, match="stiffness"):
        V.Suspension(stiffness=-1e6)
    with pytest.raises(ValueError, match="support.stiffness"):
        dataclasses.replace(TRACK, support=tk.Support(stiffness=-7e7))
    with pytest.raises(ValueError, match="front_position"):
        td.simulate(ONE_CAR, TRACK, 13.9, front_position=-3.0, duration=0.1, progress=False)
    with pytest.raises(ValueError, match="duration"):
        td.simulate(ONE_CAR, TRACK, 13.9, track_length=40.0, duration=10.0, progress=False)
    with pytest.raises(ValueError, match="speed"):
        td.simulate(ONE_CAR, TRACK, -1.0, progress=False)
    with pytest.raises(ValueError, match="beta"):
        td.simulate(ONE_CAR, TRACK, 13.9, duration=0.1, beta=0.1, progress=False)


def test_look_ahead_thread_gives_bit_identical_results():
    """threads=2 (time-only work computed ahead on a second thread, which also
    moves the record rows to the histories) reproduces threads=1 exactly, in
    every recorded quantity, with roughness on rail and wheels; here over three
    advance() calls of 1000, 1000 and 10 steps (the last too short for the
    second thread: it runs on the caller's) and a record count that is not a
    whole number of record blocks (671 records of every 3rd step)."""
    train = presets.test_train_3car()
    track = presets.convurt_track()
    rough = roughness.ore_spectrum("low", min_wavelength=0.04, max_wavelength=10.0)
    kw = dict(roughness=rough, wheel_roughness=rough, dt=1e-4, duration=0.201, output_every=3,
              max_frequency=1.0e3 / 6.0 - 1.0, track_length=120 * track.sleeper_spacing, seed=7,
              progress=False)
    one = td.simulate(train, track, 13.9, threads=1, **kw)
    two = td.simulate(train, track, 13.9, threads=2, **kw)
    assert one.time.size == 2010 // 3 + 1
    for name in ("time", "contact_force", "sleeper_force", "rail_displacement", "rail_velocity",
                 "vehicle_acceleration", "vehicle_displacement", "penetration", "bump_stop_force",
                 "newton_iterations"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    np.testing.assert_allclose(np.diff(one.time), 3e-4, rtol=1e-9)
    with pytest.raises(ValueError, match="threads"):
        td.simulate(train, track, 13.9, threads=0, **kw)
