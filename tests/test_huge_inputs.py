"""Inputs whose buffers cannot fit are refused quickly with an error naming the
argument and the bytes, never an abort of the process (SIGABRT on a failed
allocation) nor a PanicException.

The available memory is fixed (monkeypatched) so that the Python checks do not
depend on the machine; the Rust core's own checks are exercised with requests
beyond any address space (> 128 TB), which every allocator refuses.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from railvib import _core, _memory, presets, timedomain as td, track as tk, vehicle as V

TRACK = presets.convurt_track()
ONE_CAR = V.Train((V.convurt_car("motor"),))
GB = 1e9


@pytest.fixture
def eight_gb(monkeypatch):
    """A machine with 8 GB available."""
    monkeypatch.setattr(_memory, "available_memory", lambda: int(8 * GB))


def _quick_value_error(call, *words, seconds=5.0):
    t0 = time.perf_counter()
    with pytest.raises(ValueError) as info:
        call()
    elapsed = time.perf_counter() - t0
    msg = str(info.value)
    for w in words:
        assert w in msg, (w, msg)
    assert elapsed < seconds, elapsed
    return msg


def test_static_run_of_a_day_names_duration(eight_gb):
    # speed 0, duration 1e5 s: 1e9 records (was a 48 GB request and SIGABRT)
    msg = _quick_value_error(lambda: td.simulate(ONE_CAR, TRACK, 0.0, duration=1e5, progress=False),
                             "duration = 100000.0", "records:", "GB", "available", "output_every")
    assert "1000000001 records" in msg


def test_long_run_without_track_length_names_duration(eight_gb):
    # duration 1e4 s at 13.9 m/s and no track_length: a 139 km track (was a
    # PanicException after 35 s)
    _quick_value_error(lambda: td.simulate(ONE_CAR, TRACK, 13.9, duration=1e4, progress=False),
                       "duration = 10000.0", "FE track", "dofs", "GB")


def test_millimetre_sleeper_spacing_names_the_spacing(eight_gb):
    # sleeper_spacing 1 mm (was an 819 GB request): 40 000 sleepers, 80 000 elements
    fine = dataclasses.replace(TRACK, sleeper_spacing=0.001)
    _quick_value_error(lambda: td.simulate(ONE_CAR, fine, 13.9, progress=False),
                       "track.sleeper_spacing = 0.001", "element_length", "GB")
    # 10 um rail elements (100 000 per sleeper bay): 8 million elements
    _quick_value_error(lambda: td.simulate(ONE_CAR, TRACK, 13.9, element_length=1.016e-5, progress=False),
                       "element_length = 1.016e-05", "GB")


def test_estimate_matches_the_buffers_of_a_small_run():
    # The records of a short run: channels x records x 8 bytes, exactly the arrays returned.
    p = td.simulate(ONE_CAR, TRACK, 13.9, duration=0.05, progress=False, threads=1)
    arrays = (p.contact_force, p.penetration, p.sleeper_force, p.rail_displacement, p.rail_velocity,
              p.vehicle_acceleration, p.vehicle_displacement, p.bump_stop_force)
    recorded = sum(a.nbytes for a in arrays) + p.time.nbytes + p.newton_iterations.nbytes
    est = td.estimate_simulation_memory(ONE_CAR, TRACK, 13.9, duration=0.05)
    parts = td._simulation_memory(ONE_CAR, TRACK, td._run_layout(ONE_CAR, TRACK, 13.9, None, 0.05, None,
                                                                  td.DEFAULT_MARGIN, None, None), 1, 1, False)
    assert parts["n_records"] == p.time.size
    assert parts["n_dofs"] == p.metadata["n_track_dofs"]
    assert recorded <= parts["records"] <= 1.2 * recorded, (recorded, parts["records"])
    assert est == int(parts["records"] + parts["track"])
    # and it grows with the run: ten times the duration, about ten times the records
    est10 = td.estimate_simulation_memory(ONE_CAR, TRACK, 13.9, duration=0.5)
    assert est10 > est


@pytest.mark.parametrize("variant", ["plain", "wheel_modes", "bump_stop"])
def test_estimated_channels_are_those_recorded(variant):
    # One channel count for simulate's check and the scenario's estimate: exactly the
    # recorded rows, with wheel modes (four rows per mode and car) and bump stops (two
    # per car that has one, none otherwise).
    car = V.convurt_car("motor")
    if variant == "wheel_modes":
        modes = (V.WheelMode(300.0, 100.0, 0.02, 1.0), V.WheelMode(400.0, 80.0, 0.02, 1.0))
        car = dataclasses.replace(car, wheelset=dataclasses.replace(car.wheelset, modes=modes))
    elif variant == "bump_stop":
        car = dataclasses.replace(car, bump_stop=V.BumpStop(0.01, 1e7))
    train = V.Train((car, V.convurt_car("motor")))
    p = td.simulate(train, TRACK, 13.9, duration=0.01, progress=False, threads=1)
    arrays = (p.contact_force, p.penetration, p.sleeper_force, p.rail_displacement, p.rail_velocity,
              p.vehicle_acceleration, p.vehicle_displacement, p.bump_stop_force)
    run = td._run_layout(train, TRACK, 13.9, None, 0.01, None, td.DEFAULT_MARGIN, None, None)
    parts = td._simulation_memory(train, TRACK, run, 1, 1, False)
    assert parts["n_channels"] == sum(a.shape[0] for a in arrays)
    assert parts["records"] == sum(a.nbytes for a in arrays) + p.time.nbytes + p.newton_iterations.nbytes


def test_fe_receptance_of_a_huge_track_names_length(eight_gb):
    _quick_value_error(lambda: tk.fe_receptance(TRACK, [10.0], length=1.016e6),
                       "length = 1016000.0", "FE track", "GB")
    _quick_value_error(lambda: tk.fe_receptance(TRACK, [10.0], element_length=1.016e-5),
                       "element_length = 1.016e-05", "FE track")


# ------------------------------------------------ the Rust core's own checks


def test_rust_record_reservation_beyond_any_memory_is_a_memory_error(monkeypatch):
    monkeypatch.setattr(_memory, "available_memory", lambda: None)  # no Python check
    t0 = time.perf_counter()
    # 1e15 steps: the record times alone are 8e15 bytes (8 PB)
    with pytest.raises(MemoryError, match=r"record times needs 80000000000000\d\d bytes"):
        td.simulate(ONE_CAR, TRACK, 0.0, duration=1e11, progress=False)
    assert time.perf_counter() - t0 < 10.0


def test_rust_fe_track_beyond_any_memory_is_a_memory_error():
    params = tk._fe_params(TRACK, 0.508, 1.016e15)  # 2e15 elements
    with pytest.raises(MemoryError, match="FE track .* bytes"):
        _core.fe_track_layout(params)
    params = tk._fe_params(TRACK, 0.508, 1.016e19)  # element count overflows
    with pytest.raises(MemoryError, match="FE track"):
        _core.fe_track_layout(params)


def test_available_memory_honours_a_cgroup_limit(monkeypatch):
    # In a container the cgroup v2 limit, not the host's MemAvailable, bounds a run:
    # 2 GB limit, 0.5 GB used, a host with 64 GB free -> 1.5 GB, for the simulation's
    # check (available_memory) and the scenario's (with its source).
    import io

    files = {"/proc/meminfo": "MemTotal: 99 kB\nMemAvailable: 67108864 kB\n",
             "/sys/fs/cgroup/memory.max": "2000000000\n", "/sys/fs/cgroup/memory.current": "500000000\n"}
    monkeypatch.setattr(_memory, "open", lambda path, *a, **k: io.StringIO(files[path]), raising=False)
    assert _memory.available_memory_and_source() == (1_500_000_000, "the cgroup memory limit")
    assert _memory.available_memory() == 1_500_000_000
    from railvib import scenario as sc
    assert sc.available_memory() == (1_500_000_000, "the cgroup memory limit")
    files["/sys/fs/cgroup/memory.max"] = "max\n"  # no limit: the host's MemAvailable
    assert _memory.available_memory_and_source() == (64 * 2**30, "MemAvailable in /proc/meminfo")


def test_available_memory_is_read():
    avail = _memory.available_memory()
    assert avail is None or avail > 0
    msg = pytest.raises(ValueError, _memory.check_fits, "x", 3, 2e9, "a buffer", "use less", 1e9).value
    assert str(msg).startswith("x = 3: needs about 2 GB of memory (a buffer), more than the 800 MB usable")
    _memory.check_fits("x", 3, 0.5e9, "a buffer", "use less", 1e9)  # fits: no error
    assert np.isfinite(float(_memory.FE_BYTES_PER_DOF))
