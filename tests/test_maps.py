"""Vibration maps: the coupling in bounded memory, the ground on a distance grid,
the receiver grid, its table and figures."""

from types import SimpleNamespace

import numpy as np
import pytest

from railvib import hybrid, maps, plots, run, scenario
from railvib.report import data as report_data
from railvib.ground.base import GroundModel



class WaveGround(GroundModel):
    """A toy ground, Y = y0 exp(-i w r / c) / sqrt(1 + r) with a slow magnitude ripple in f."""

    def __init__(self, y0=1e-7, c=150.0):
        self.y0, self.c = y0, c

    def __repr__(self):
        return f"WaveGround(y0={self.y0!r}, c={self.c!r})"

    @property
    def slowest_wave_speed(self):
        return self.c

    def transfer_receptance(self, f, x, y, component="zz"):
        r = np.hypot(np.asarray(x, float), np.asarray(y, float))[None, :]
        w = 2 * np.pi * np.asarray(f, float)[:, None]
        ripple = 1.0 + 0.3 * np.cos(w / 40.0)
        return self.y0 * ripple * np.exp(-1j * w * r / self.c) / np.sqrt(1.0 + r) / (1j * w)


def _random_forces(n_s, n_t, dt, seed=0):
    rng = np.random.default_rng(seed)
    return np.arange(n_t) * dt, rng.standard_normal((n_s, n_t)) * 1e3


@pytest.mark.parametrize("blocks", ["one", "many"])
def test_interpolating_kernel_equals_the_materialised_mobilities(blocks):
    # The reference: the mobilities interpolated to every force frequency
    # (ground_mobilities), then sum_i Y_i F_i (receiver_spectrum).
    dt, n_t = 2e-3, 4000
    time, forces = _random_forces(40, n_t, dt)
    xs = np.arange(40) * 0.6
    pts = np.array([(1.0, 3.0), (4.0, -5.0), (2.5, 8.0), (7.0, 2.0), (-3.0, 6.0)])
    f_all, F_all = hybrid.force_spectra(time, forces, n_fft=8192)
    sel = (f_all > 5.0) & (f_all < 120.0)
    f, F = f_all[sel], F_all[:, sel]
    ground = WaveGround()
    Y = hybrid.ground_mobilities(ground, f, xs, pts, frequency_step=0.5)
    V_ref = hybrid.receiver_spectrum(F, Y)
    grid, source = hybrid.coarse_ground_receptances(ground, f, xs, pts, frequency_step=0.5)
    assert grid is not None and grid.size < f.size / 8  # interpolation is exercised
    budget = hybrid.COUPLING_MEMORY_BUDGET
    if blocks == "many":  # room for about 1 receiver and 40 grid points at a time
        budget = 2 * F.nbytes + source.nbytes + 40 * 40 * source.bytes_per_element + 16 * f.size
        assert budget > 1 << 20
        rb, n_gb = hybrid._coupling_blocks(len(pts), 40, grid.size, f.size, source.bytes_per_element,
                                           2 * F.nbytes + source.nbytes, budget)
        assert rb < len(pts) and n_gb < grid.size
    psd, V = hybrid.coupled_psd(F, f, grid, source, 8.0, keep=np.arange(len(pts)), memory_budget=budget)
    scale = np.max(np.abs(V_ref), axis=1, keepdims=True)
    assert np.max(np.abs(V - V_ref) / scale) < 1e-10
    np.testing.assert_allclose(psd, np.abs(V_ref) ** 2 / 8.0, rtol=1e-9)


def test_layered_ground_kernel_and_distance_grid():
    # The layered ground through the distance path: at the distinct distances
    # it reproduces ground_mobilities to the quadrature error; on the distance grid its
    # pair receptances are within 0.05 dB (and 0.5 degree) of the direct ones.
    from railvib.presets import ground

    soft = ground("soft")
    f = np.linspace(20.0, 60.0, 161)
    xs = np.arange(30) * 1.016
    pts = np.array([(10.0, 4.0), (15.0, -12.0), (0.0, 25.0)])
    # today's evaluation of every pair (chunks of frequencies through transfer_receptance)
    direct = hybrid._evaluate_ground(soft, f, (pts[:, None, 0] - xs).ravel(), np.repeat(pts[:, 1], xs.size),
                                     "zz", {}, None, None).reshape(f.size, 3, xs.size)
    _, exact = hybrid.coarse_ground_receptances(soft, f, xs, pts, frequency_step=0, distance_step=0)
    assert exact.exact_index is not None
    # 64 frequencies per ground call there, 8 here: other shared wavenumber grids, so
    # equal within the quadrature error (< 1e-5 of the largest response; 3.6e-6 measured)
    exact_block = exact.block(slice(0, 3), slice(0, f.size))
    scale = np.abs(direct).max(axis=(1, 2), keepdims=True)
    assert np.max(np.abs(exact_block - direct) / scale) < 1e-5
    _, gridded = hybrid.coarse_ground_receptances(soft, f, xs, pts, frequency_step=0, distance_step=None)
    if gridded.exact_index is not None:  # few distances: force the grid
        _, gridded = hybrid.coarse_ground_receptances(soft, f, xs, pts, frequency_step=0,
                                                      distance_step=108.0 / (60.0 * 16))
    assert gridded.exact_index is None
    a = gridded.block(slice(0, 3), slice(0, f.size))
    err_db = np.abs(20 * np.log10(np.abs(a / direct)))
    err_deg = np.degrees(np.abs(np.angle(a / direct)))
    assert err_db.max() < 0.05 and err_deg.max() < 0.5, (err_db.max(), err_deg.max())


def test_distance_grid_is_graded_and_covers_the_range():
    nodes = hybrid.distance_grid(0.5, 100.0, 0.2)
    assert nodes[0] == 0.5 and nodes[-1] >= 100.0
    steps = np.diff(nodes)
    assert np.all(steps <= np.maximum(0.2, hybrid.DISTANCE_RELATIVE_STEP * nodes[1:]) * (1 + 1e-9))
    assert steps[0] < 0.03 and np.isclose(steps[-1], 0.2)


@pytest.mark.parametrize("budget, message", [(0, "memory_budget"), (-5, "memory_budget"), (1.5e6 + 0.5, "memory_budget"),
                                             ("2GB", "memory_budget"), (True, "memory_budget")])
def test_bad_memory_budget_is_named(budget, message):
    with pytest.raises(ValueError, match=message):
        hybrid.memory_budget_bytes(budget)


def test_too_small_a_budget_says_what_it_needs():
    time, forces = _random_forces(4, 2000, 2e-3)
    pb = SimpleNamespace(time=time, sleeper_force=forces, sleeper_positions=np.arange(4) * 0.6)
    with pytest.raises(ValueError, match="memory_budget = 1048576: the coupling needs at least"):
        hybrid.receiver_response(pb, WaveGround(), [(0.0, 5.0)], fmin=5, fmax=100, n_fft=1 << 17,
                                 memory_budget=1 << 20)


def test_velocity_histories_only_for_the_receivers_asked_for():
    time, forces = _random_forces(4, 2000, 2e-3)
    pb = SimpleNamespace(time=time, sleeper_force=forces, sleeper_positions=np.arange(4) * 0.6)
    pts = [(0.0, 5.0), (1.0, 8.0), (2.0, 12.0)]
    full = hybrid.receiver_response(pb, WaveGround(), pts, fmin=5, fmax=100)
    assert full.velocity.shape[0] == 3 and list(full.velocity_receivers) == [0, 1, 2]
    part = hybrid.receiver_response(pb, WaveGround(), pts, fmin=5, fmax=100, velocity_receivers=[2])
    np.testing.assert_array_equal(part.velocity, full.velocity[[2]])
    np.testing.assert_array_equal(part.mobility, full.mobility[[2]])
    np.testing.assert_array_equal(part.psd, full.psd)
    none = hybrid.receiver_response(pb, WaveGround(), pts, fmin=5, fmax=100, velocity_receivers=[])
    assert none.velocity.shape == (0, full.time.size)
    with pytest.raises(ValueError, match="velocity_receivers"):
        hybrid.receiver_response(pb, WaveGround(), pts, fmin=5, fmax=100, velocity_receivers=[3])


def test_sleeper_mobility_is_the_interpolated_one():
    time, forces = _random_forces(6, 20000, 2e-3)
    xs = np.arange(6) * 0.6
    pb = SimpleNamespace(time=time, sleeper_force=forces, sleeper_positions=xs)
    r = hybrid.receiver_response(pb, WaveGround(), [(0.0, 5.0), (2.0, 9.0)], fmin=5, fmax=100)
    assert r.mobility_frequency.size < r.frequency.size  # the ground on a coarse grid
    Y = hybrid.ground_mobilities(WaveGround(), r.frequency, xs, r.receivers)
    np.testing.assert_allclose(r.sleeper_mobility([1, 4]), Y[[0, 1], [1, 4]], rtol=1e-10)


# ---------------------------------------------------------------- grids


def test_receiver_grid_points_and_image():
    g = maps.receiver_grid([0.0, 1.0, 2.0], [-5.0, 4.0])
    assert g.shape == (2, 3)
    np.testing.assert_array_equal(g.points, [[0, -5], [1, -5], [2, -5], [0, 4], [1, 4], [2, 4]])
    np.testing.assert_array_equal(g.image(np.arange(6)), [[0, 1, 2], [3, 4, 5]])


@pytest.mark.parametrize("x, y, name", [
    ([], [4.0], "x"), ([1.0], [], "y"), ([0.0, np.nan], [4.0], "x"), ([1.0], [np.inf], "y"),
    ([2.0, 1.0], [4.0], "x"), ([[1.0, 2.0]], [4.0], "x"), ("abc", [4.0], "x")])
def test_bad_grid_axes_are_named(x, y, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        maps.receiver_grid(x, y)


def test_a_receiver_on_the_track_is_refused_before_the_ground():
    time, forces = _random_forces(6, 2000, 2e-3)
    pb = SimpleNamespace(time=time, sleeper_force=forces, sleeper_positions=np.arange(6) * 0.6)

    class Unused(WaveGround):
        def transfer_receptance(self, *args, **kwargs):
            raise AssertionError("the ground must not be evaluated")

    grid = maps.receiver_grid([0.0, 1.0], [-4.0, 0.5, 6.0])
    with pytest.raises(ValueError, match=r"^y = \[0.5\]: receivers within 1.5 m of the track"):
        maps.map_response(pb, Unused(), grid, fmin=5, fmax=100)
    # Beyond the loaded sleepers, the centre line is ground like any other.
    beyond = maps.receiver_grid([20.0, 21.0], [0.0, 4.0])
    maps.map_response(pb, WaveGround(), beyond, fmin=5, fmax=100)


# ---------------------------------------------------------------- a map of the small scenario

CHEAP_SOFT_REGULAR = scenario.builtin_scenario("soft_regular").to_toml()


def _cheap_soft_regular():
    # soft_regular with a shorter track and pass-by and a lower fmax (the same
    # ground, train and receivers at 4, 6, 8 and 10 m from the middle of the track)
    text = (CHEAP_SOFT_REGULAR.replace("track_length = 160.0", "track_length = 80.0")
            .replace("x = 80.0", "x = 40.0").replace("fmax = 250.0", "fmax = 31.5")
            .replace("dt = 0.0001", "dt = 0.0004").replace("record_duration = 22.5", "record_duration = 8.0"))
    sc = scenario.load_scenario(text)
    assert sc.analysis.fmax == 31.5 and sc.analysis.track_length == 80.0
    return sc


@pytest.fixture(scope="module")
def cheap_run():
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "passby.time: the forces cover")
        return run.run_scenario(_cheap_soft_regular(), None, progress=False, workers=1)


def _map_of(result, grid, **extra):
    a = result.scenario.analysis
    duration = a.record_duration
    if duration is not None and duration < hybrid.copied_record_duration(result.passby, result.built.speed):
        duration = None
    return maps.map_response(result.passby, result.built.ground, grid, fmin=a.fmin, fmax=a.fmax,
                             reference=a.reference_velocity, train_length=result.built.train.length,
                             speed=result.built.speed, duration=duration, **extra)


@pytest.mark.filterwarnings("ignore:passby.time")
@pytest.mark.parametrize("distance_step", [0.0, None])
def test_map_at_the_builtin_receivers_equals_the_plain_run(cheap_run, distance_step):
    # A grid through the four receivers (x = 40 m, y = 4, 6, 8, 10 m) and more.
    grid = maps.receiver_grid([32.0, 40.0, 47.5], [-10.0, -3.0, 4.0, 6.0, 8.0, 10.0, 20.0])
    vmap = _map_of(cheap_run, grid, ground_distance_step=distance_step)
    r = vmap.response
    at = [int(np.flatnonzero((r.receivers[:, 0] == 40.0) & (r.receivers[:, 1] == y))[0]) for y in (4, 6, 8, 10)]
    plain = cheap_run.response
    np.testing.assert_array_equal(r.receivers[at], plain.receivers)
    # dB: the layered ground's wavenumber quadrature adapts to the range of the
    # distances evaluated together (about 1e-3 dB apart for other receivers),
    # and the distance grid adds its interpolation
    tol = 0.01 if distance_step == 0.0 else 0.05
    np.testing.assert_allclose(r.band_levels_passage[at], plain.band_levels_passage, atol=tol, rtol=0)
    assert r.velocity.shape[0] == 0  # a map keeps no histories
    # The table: one row per receiver, the run's receivers.csv columns.
    cols = {name: (unit, values) for name, unit, values in maps.map_table(vmap, ["iso2631_1989", "fta"])}
    assert all(len(values) == 21 for _, values in cols.values())
    np.testing.assert_array_equal(cols["x"][1], r.receivers[:, 0])
    np.testing.assert_array_equal(cols["y"][1], r.receivers[:, 1])
    for name in ("overall_level", "overall_wm_weighted_level", "iso2631_1989_margin", "fta_value", "fta_margin"):
        assert name in cols, name
    summary = report_data._summary(cheap_run)
    for k, i in enumerate(at):
        rec = summary["receivers"][k]
        assert cols["overall_level"][1][i] == pytest.approx(rec["overall_level_db"], abs=tol)
        assert cols["overall_wm_weighted_level"][1][i] == pytest.approx(
            rec["overall_weighted_level_db"]["wm"], abs=tol)
        assert cols["iso2631_1989_margin"][1][i] == pytest.approx(
            rec["criteria"]["iso2631_1989"]["margin_db"], abs=tol)


@pytest.mark.filterwarnings("ignore:passby.time")
def test_map_refuses_criteria_that_need_histories(cheap_run):
    vmap = _map_of(cheap_run, maps.receiver_grid([35.0, 45.0], [5.0, 9.0]))
    with pytest.raises(ValueError, match="din4150.*velocity history"):
        maps.map_table(vmap, ["iso2631_1989", "din4150"])


@pytest.mark.filterwarnings("ignore:passby.time")
def test_map_figures(cheap_run, tmp_path):
    vmap = _map_of(cheap_run, maps.receiver_grid(np.linspace(20, 60, 5), [-12.0, -6.0, -3.0, 3.0, 6.0, 12.0]))
    for quantity, extra in [("overall", {}), ("wm", {}), ("margin", {}), ("band", {"band": 16.0})]:
        fig = maps.plot_map(vmap, quantity, **extra)
        ax = fig.axes[0]
        assert ax.get_xlabel().endswith(", m") and ax.get_ylabel().endswith(", m")
        assert "dB" in fig.axes[1].get_ylabel()  # the colour bar and its unit
        assert any(line.get_label() == "rails" for line in ax.get_lines())
        plots.save_figure(fig, tmp_path / f"{quantity}.png")
        assert (tmp_path / f"{quantity}.png").stat().st_size > 10_000
    image, unit = maps.map_values(vmap, "overall")
    assert image.shape == (6, 5) and unit.startswith("dB re")
    # Levels fall away from the track on both sides.
    assert image[2, 2] > image[0, 2] and image[3, 2] > image[5, 2]
    with pytest.raises(ValueError, match="band = 17.0"):
        maps.plot_map(vmap, "band", band=17.0)
    with pytest.raises(ValueError, match="quantity"):
        maps.plot_map(vmap, "loudness")


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:passby.time")
@pytest.mark.parametrize("name", scenario.builtin_scenario_names())
def test_builtin_scenario_levels_unchanged_by_the_bounded_coupling(name):
    # Each built-in scenario (shortened: 80 m of track, up to 31.5 Hz, its own
    # receivers and ground) through receiver_response against the materialised
    # path (ground_mobilities + receiver_spectrum on the fine grid).
    from railvib import spectra, timedomain

    text = (scenario.builtin_scenario(name).to_toml().replace("track_length = 160.0", "track_length = 80.0")
            .replace("x = 80.0", "x = 40.0").replace("fmax = 250.0", "fmax = 31.5")
            .replace("dt = 0.0001", "dt = 0.0004"))
    sc = scenario.load_scenario(text)
    built = scenario.build(sc)
    a = sc.analysis
    passby = timedomain.simulate(**built.simulate_kwargs(), progress=False, max_frequency=a.fmax)
    res = hybrid.receiver_response(passby, built.ground, built.receiver_xy, fmin=a.fmin, fmax=a.fmax)
    n_fft = 1 << int(np.ceil(np.log2(2 * passby.time.size)))
    f_all, F_all = hybrid.force_spectra(passby.time, passby.sleeper_force_total, n_fft=n_fft)
    sel = (f_all >= res.bands.lower[0]) & (f_all <= res.bands.upper[-1])
    Y = hybrid.ground_mobilities(built.ground, f_all[sel], passby.sleeper_positions, built.receiver_xy)
    V = hybrid.receiver_spectrum(F_all[:, sel], Y)
    ref = hybrid.band_velocity_levels(f_all[sel], np.abs(V) ** 2 / hybrid.record_duration(passby.time), res.bands,
                                      spectra.VELOCITY_REF)
    # dB (the criterion: 0.05 dB).  At 31.5 Hz the distance grid of the stiffer
    # grounds has so few points that it replaces the distinct distances (about
    # 0.002 dB off); at the scenarios' 250 Hz they keep the exact distances.
    assert np.max(np.abs(res.band_levels - ref)) < 0.01


def test_history_criteria_refuse_a_response_without_every_history():
    """DIN 4150-2 KB_Fmax and the VDV are computed from the velocity histories: a
    response that kept them for only some receivers is refused by name, not judged
    row by row against the wrong receivers."""
    r = SimpleNamespace(receivers=np.zeros((3, 2)), velocity_receivers=np.array([0]),
                        velocity=np.zeros((1, 8)), time=np.arange(8) * 0.01,
                        band_levels=np.zeros((3, 4)), band_levels_passage=None, bands=None)
    for name in ("din4150", "vdv"):
        with pytest.raises(ValueError, match=f"'{name}' is judged on the velocity histories"):
            run.evaluate_criteria(r, [name], passage=False)
