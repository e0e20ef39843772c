"""An FE-BE tunnel as the ground of a scenario: [ground] model = "febe25d".

The scenario's sleeper forces load the tunnel invert (the model's load point) as point
forces at each sleeper's x; the receivers are on the surface, y from the point above the
tunnel axis.  The ground evaluation costs about a minute per frequency on a loaded 2-core
machine (the BE assembly), so the end-to-end run is marked slow and keeps to three
frequencies.
"""

from __future__ import annotations

import numpy as np
import pytest

from railvib import presets, scenario as sc
from railvib.ground import febe25d as fb

import small_scenario

#: The shared small scenario (tests/small_scenario.py) on a PiP tunnel 10 m deep, coarse
#: enough for a test: 24 elements around, 3 m surface elements, 3 ground frequencies to 12.5 Hz.
TUNNEL = small_scenario.edit(
    ('name = "small"', 'name = "tunnel"'), ('[track]\npreset = "convurt"\n', ""),
    ('[ground]\npreset = "soft"\n', '[ground]\nmodel = "febe25d"\npreset = "pip_tunnel"\ndepth = 10.0\n'
     'n_around = 24\nelement_length = 3.0\nwidth = 30.0\nfrequency_step = 6.0\n'),
    ("distances = [4.0, 10.0]", "distances = [0.0, 10.0]"), ("fmax = 63.0", "fmax = 12.5"),
    (small_scenario.CRITERIA_LINE, 'criteria = ["iso2631_1989"]\n'))


def errors_of(text: str) -> list[str]:
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(text)
    return info.value.errors


def one_error(text: str) -> str:
    errs = errors_of(text)
    assert len(errs) == 1, errs
    return errs[0]


def edit(old: str, new: str, text: str = TUNNEL) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def test_tunnel_scenario_builds_the_preset_tunnel():
    s = sc.load_scenario(TUNNEL)
    g = sc.build(s, train=False).ground
    assert isinstance(g, fb.Model) and not g.full_space
    ref = presets.pip_tunnel("half_space", n_around=24, depth=10.0, surface_element_length=3.0,
                             surface_width=30.0)
    np.testing.assert_array_equal(g.section.nodes, ref.section.nodes)
    np.testing.assert_array_equal(g.mesh.nodes, ref.mesh.nodes)
    # the load point is the invert, 10 + 2.75 m below the surface, under the track (y = 0)
    assert np.allclose(g.section.nodes[g.load_node], [0.0, 12.75])
    # the soil of the checks (speed regime, mesh rule) is the tunnel's own
    assert sc._layered_ground(s.ground).layers[0].cs == 309.0
    s2 = sc.load_scenario(TUNNEL.replace('preset = "pip_tunnel"', 'preset = "convurt_tunnel"')
                          .replace("depth = 10.0\n", "").replace("width = 30.0\n", "")
                          .replace("element_length = 3.0", "element_length = 2.0")
                          + "\n")
    g2 = sc.build(s2, train=False).ground
    r = np.hypot(g2.section.nodes[:, 0], g2.section.nodes[:, 1] - 28.0)
    ring = g2.section.nodes[np.isclose(r, 1.953 - 0.022)]
    assert np.isclose(r.max(), 1.953) and ring.shape[0] == 48          # 2 x n_around = 24
    # the concrete invert: its flat top, the load point at its centre, 0.566 m above the lowest
    # inner point (the lining node nearest the 0.5 m asked, 45 degrees round)
    assert np.allclose(g2.section.nodes[g2.load_node], [0.0, 28.0 + 1.931 * np.cos(np.pi / 4)])
    assert g2.section.materials[1].young == 3.5e10 and "invert slab 0.566 m high" in g2.description
    # default width: twice the axis depth (beyond the receivers' 2 x (10 + 5) m)
    assert g2.mesh.nodes[:, 0].max() == pytest.approx(28.0)


def test_tunnel_scenario_round_trips_through_toml():
    s = sc.load_scenario(TUNNEL)
    assert sc.load_scenario(s.to_toml()) == s


def test_bad_tunnel_keys_name_the_key_value_and_range():
    assert one_error(edit("n_around = 24", "n_around = 16")) == "ground.n_around = 16: must be >= 24"
    assert one_error(edit("depth = 10.0", "depth = 2.0")).startswith(
        "ground.depth = 2.0: must exceed the outer radius 3 m")
    assert one_error(edit('preset = "pip_tunnel"', 'preset = "soft"')).startswith(
        "ground.preset = 'soft': must be a tunnel preset with ground.model = 'febe25d': one of "
        "'pip_tunnel', 'convurt_tunnel'")
    msg = one_error(edit('model = "febe25d"\n', ""))
    assert msg == "ground.preset = 'pip_tunnel': is a tunnel: it needs ground.model = 'febe25d'", msg
    msg = one_error(edit("depth = 10.0", 'ground = "full_space"'))
    assert msg.startswith("ground.ground = 'full_space': a scenario's receivers are on the ground surface")
    msg = one_error(edit("depth = 10.0", "wall_thickness = 0.1"))
    assert msg == "ground.wall_thickness = 0.1: only for ground.preset = 'convurt_tunnel' (here 'pip_tunnel')"
    errs = errors_of(TUNNEL.replace('model = "febe25d"\npreset = "pip_tunnel"', 'preset = "soft"')
                     .replace("element_length = 3.0\nwidth = 30.0\n", ""))
    assert errs == ["ground.depth = 10: only for ground.model = 'febe25d' (a tunnel; here 'layered')",
                    "ground.n_around = 24: only for ground.model = 'febe25d' (a tunnel; here 'layered')"]
    msg = one_error(edit("depth = 10.0", "layers = [{cp = 300.0, cs = 150.0, rho = 1800.0, loss_factor = 0.1}]"))
    assert msg.startswith("ground.layers: not for a tunnel")
    cv = TUNNEL.replace('preset = "pip_tunnel"', 'preset = "convurt_tunnel"').replace("depth = 10.0", "")
    assert one_error(edit("n_around = 24", "wall_thickness = 2.5", cv)).startswith(
        "ground.wall_thickness = 2.5: must be < 1.953 m")


def test_tunnel_mesh_rule_at_fmax():
    # the surface elements and the lining's elements (the FE-BE interface) against
    # 6 nodes per shear wavelength of the soil (309 m/s) at the top of the band
    msg = one_error(edit("fmax = 12.5", "fmax = 40.0"))
    assert msg.startswith("ground.element_length = 3: must be <= 2.306 m: 6 nodes per shortest shear "
                          "wavelength (6.918 m, thesis eq. 4.1) at 44.67 Hz"), msg
    fine = edit("element_length = 3.0", "element_length = 0.3", edit("fmax = 12.5", "fmax = 200.0"))
    fine = edit("dt = 2e-4", "dt = 1e-4", fine)
    msg = one_error(fine)
    assert msg.startswith("ground.n_around = 24: must be >= 41: the lining's outer surface (radius 3 m) is "
                          "the FE-BE interface"), msg
    with pytest.warns(UserWarning, match=r"ground.element_length = 3 m gives 11.6 nodes"):
        sc.load_scenario(edit("fmax = 12.5", "fmax = 16.0"))


def test_check_prints_the_resolved_tunnel():
    from railvib.inspect_inputs import resolved_inputs

    text = "\n".join(resolved_inputs(sc.load_scenario(TUNNEL)))
    assert "ground model = 'febe25d'" in text
    assert ("lined tunnel: inner radius 2.75 m, lining 0.25 m thick (1 element(s) through, 24 around), axis "
            "10 m below the surface, surface meshed over 30 m with 3 m elements") in text
    assert "FE section: 120 nodes, 24 elements (24 8-node quadrilaterals, 0 6-node triangles)" in text
    assert "soil[0]: cp = 944 m/s, cs = 309 m/s, rho = 2000 kg/m^3, loss factor 0.1" in text
    assert "load point: FE node 0 (y = 0 m, 12.75 m below the surface)" in text
    assert "ground frequency grid = 3 frequencies, step 6 Hz" in text
    assert "tunnel = 'pip_tunnel'" in text


def test_scenario_frequency_step_reaches_the_coupling():
    from railvib.run import coupling_options

    s = sc.load_scenario(TUNNEL)
    assert s.ground.frequency_step == 6.0

    class _Built:
        train = type("T", (), {"length": 48.0})()
        speed = 13.9
        receiver_xy = ((40.0, 0.0), (40.0, 10.0))

    assert coupling_options(s, _Built(), None)["ground_frequency_step"] == 6.0


def test_a_tunnel_without_frequency_step_is_evaluated_on_the_fe_be_default_grid():
    """Without ground.frequency_step an FE-BE tunnel is evaluated on the grid of a phase
    change of 0.4 pi of the slowest wave (0.9 x 309 m/s) over the farthest path from the
    invert (12.75 m deep) to a receiver (40 m along, 10 m across): about 1.3 Hz, not at
    each of the analysis frequencies (a minute or more each); ``railvib check`` says so.  A
    layered ground keeps its automatic rule (None)."""
    from railvib.inspect_inputs import resolved_inputs
    from railvib.run import _ground_grid_caveat, coupling_options

    s = sc.load_scenario(edit("frequency_step = 6.0\n", ""))
    assert s.ground.frequency_step is None
    built = sc.build(s)

    class _PassBy:
        sleeper_positions = np.linspace(0.0, 80.0, 134)

    step = coupling_options(s, built, _PassBy())["ground_frequency_step"]
    expected = 0.2 * 0.9 * 309.0 / np.sqrt(40.0**2 + 10.0**2 + 12.75**2)
    assert step == pytest.approx(expected, rel=1e-9) and 1.2 < step < 1.4, step
    text = "\n".join(resolved_inputs(s))
    line = next(x for x in text.splitlines() if "ground frequency grid" in x)
    assert "the FE-BE default" in line and "step 1.2" in line, line
    layered = sc.load_scenario(small_scenario.SMALL)
    assert coupling_options(layered, sc.build(layered), _PassBy())["ground_frequency_step"] is None

    class _Response:        # what the run's caveat reads of hybrid.ReceiverResponse
        frequency = np.arange(3.5, 14.0, 0.05)
        receivers = np.array([[40.0, 0.0], [40.0, 10.0]])
        sleeper_positions = _PassBy.sleeper_positions
        inputs = {"ground_frequency_step": step}

    caveat = _ground_grid_caveat(built, _Response())
    assert "step 1.29 Hz" in caveat and "the default step of an FE-BE tunnel" in caveat, caveat


@pytest.mark.slow
def test_tunnel_scenario_runs_end_to_end(tmp_path):
    """``railvib run`` of the tunnel: the report folder is written, the levels are finite
    and the receiver above the tunnel hears more than the one 10 m aside (measured: 4 to 8
    minutes on a loaded 2-core machine, the ground's 3 frequencies x 160 wavenumbers)."""
    from railvib import run

    out = tmp_path / "out"
    result = run.run_scenario(sc.load_scenario(TUNNEL), out, progress=False, workers=1)
    r = result.response
    assert np.all(np.isfinite(r.band_levels))
    assert r.overall_levels[0] > r.overall_levels[1]
    for name in ("report.html", "summary.json", "receivers.csv", "tunnel_section.png", "tunnel_deformed.png"):
        assert (out / name).exists(), name
    assert any("interpolated" in c for c in result.caveats)


def test_deformed_shape_is_the_response_of_the_solver_at_its_nodes():
    """The report's deformed section reads the same solution as the receptance: at the invert
    (an FE node) and at the surface point above the axis (a BE node), for k and -k (the
    along-track component changes sign with k, the in-plane ones do not)."""
    m = sc.build(sc.load_scenario(TUNNEL), train=False).ground
    u_fe, u_be = m.deformed_shape(12.5, 0.3)
    ref = m.response_fk(12.5, [0.3, -0.3], y=[0.0, 0.0], z=[12.75, 0.0], component="zz")[0]
    np.testing.assert_allclose([u_fe[m.load_node, 2], u_be[np.argmin(np.hypot(*m.mesh.nodes.T)), 2]],
                               ref[0], rtol=1e-10)
    xz = m.response_fk(12.5, [-0.3], y=[0.0], z=[0.0], component="xz")[0, 0, 0]
    u_fe_neg, u_be_neg = m.deformed_shape(12.5, -0.3)
    surface = np.argmin(np.hypot(*m.mesh.nodes.T))
    np.testing.assert_allclose(u_be_neg[surface, 0], xz, rtol=1e-10)
    np.testing.assert_allclose(u_be_neg[surface, 0], -u_be[surface, 0], rtol=1e-10)
    np.testing.assert_allclose(u_fe_neg[:, 1:], u_fe[:, 1:], rtol=1e-10)


def test_report_draws_the_tunnel_section_and_its_deformed_shape(tmp_path):
    from types import SimpleNamespace

    from railvib import plots
    from railvib.report import figures

    s = sc.load_scenario(TUNNEL.replace("frequency_step = 6.0", "frequency_step = 6.0\nsection_frequency = 8.0"))
    run = SimpleNamespace(scenario=s, built=sc.build(s, train=False))
    made = figures.tunnel_figures(run)
    assert [name for name, _, _ in made] == ["tunnel_section.png", "tunnel_deformed.png"]
    assert "at 8 Hz and track wavenumber 0 rad/m" in made[1][2]
    for name, fig, _ in made:
        ax = fig.axes[0]
        assert ax.get_ylim()[0] > ax.get_ylim()[1]            # z downwards
        assert ax.get_xlabel() == "y across the track (m)" and ax.get_ylabel() == "z downwards (m)"
        plots.save_figure(fig, tmp_path / name)
        assert (tmp_path / name).stat().st_size > 20_000
    # the section: one filled patch per element, the receivers drawn where they are
    sec = made[0][1].axes[0]
    assert len(sec.patches) == 24
    rec = [ln for ln in sec.get_lines() if ln.get_label() == "receivers"][0]
    np.testing.assert_allclose(rec.get_xdata(), [0.0, 10.0])
    # a layered ground has no tunnel figures
    layered = sc.load_scenario(TUNNEL.replace('model = "febe25d"\npreset = "pip_tunnel"\ndepth = 10.0\n'
                                              'n_around = 24\nelement_length = 3.0\nwidth = 30.0\n',
                                              'preset = "soft"\n').replace("[0.0, 10.0]", "[4.0, 10.0]"))
    assert figures.tunnel_figures(SimpleNamespace(scenario=layered, built=sc.build(layered, train=False))) == []


MESH_GROUND = """[ground]
model = "febe25d"
mesh = "section.msh"
frequency_step = 6.0
[[ground.regions]]
name = "lining"
young = 50e9
poisson = 0.3
density = 2500.0
loss_factor = 0.03
[[ground.regions]]
name = "soil"
cp = 944.0
cs = 309.0
rho = 2000.0
loss_factor = 0.1
"""


def _mesh_scenario(tmp_path, ground=MESH_GROUND):
    pytest.importorskip("meshio")
    from test_febe_mesh import arrays, reference, write_msh

    ref = reference()
    pts, fe, be = arrays(ref)
    write_msh(tmp_path / "section.msh", pts, fe, be, load=ref.load_node)
    head, tail = TUNNEL.split("[ground]")
    text = head + ground + "[receivers]" + tail.split("[receivers]")[1]
    path = tmp_path / "tunnel.toml"
    path.write_text(text)
    return ref, path


def test_a_scenario_takes_a_mesh_file_relative_to_itself(tmp_path, monkeypatch):
    ref, path = _mesh_scenario(tmp_path)
    monkeypatch.chdir("/")
    s = sc.load_scenario(path)
    assert s.ground.mesh == str(tmp_path / "section.msh")
    g = sc.build(s, train=False).ground
    np.testing.assert_allclose(g.response_fk(20.0, [0.3], y=[10.0]), ref.response_fk(20.0, [0.3], y=[10.0]),
                               rtol=1e-9)
    assert sc._layered_ground(s.ground).layers[0].cs == 309.0
    from railvib.inspect_inputs import resolved_inputs

    text = "\n".join(resolved_inputs(s))
    assert "section read from mesh 'section.msh': 24 finite elements (lining), 34 boundary elements (soil)" in text


def test_bad_mesh_scenarios_name_the_key(tmp_path):
    _, path = _mesh_scenario(tmp_path, MESH_GROUND.replace('name = "soil"', 'name = "clay"'))
    msg = one_error(path.read_text().replace('mesh = "section.msh"', f'mesh = "{tmp_path / "section.msh"}"'))
    assert msg.startswith("ground.mesh: mesh 'section.msh': physical group = 'soil': names no soil"), msg
    _, path = _mesh_scenario(tmp_path, MESH_GROUND.replace("density = 2500.0\n", ""))
    with pytest.raises(sc.ScenarioError, match=r"ground.regions\[0\]: give young, poisson and density"):
        sc.load_scenario(path)
    _, path = _mesh_scenario(tmp_path, MESH_GROUND.replace('mesh = "section.msh"',
                                                           'mesh = "section.msh"\npreset = "pip_tunnel"'))
    with pytest.raises(sc.ScenarioError, match="ground.mesh = .*give either ground.preset"):
        sc.load_scenario(path)
    # the mesh rule at fmax: the 3 m surface elements are too long at 50 Hz
    _, path = _mesh_scenario(tmp_path)
    text = path.read_text().replace("fmax = 12.5", "fmax = 50.0")
    msg = one_error(text.replace('mesh = "section.msh"', f'mesh = "{tmp_path / "section.msh"}"'))
    assert msg.startswith("ground.mesh: mesh 'section.msh': BE element 24 length = 3.0: must be <= 1.832 m: 6 nodes per shear wavelength (5.495 m at 56.23 Hz"), msg
