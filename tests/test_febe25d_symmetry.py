"""The mirror symmetry y -> -y of the FE-BE tunnel solve (railvib.ground.febe25d).

A model symmetric about the plane y = 0 (FE section, BE mesh, materials,
boundary conditions) is solved as two half-size systems, the parts of the
response even and odd in y (only the part the loads excite); the core checks
the symmetry and otherwise solves the full system.  The reference here is the
full solve of the same model (``mirror_symmetry=False``): the halves must
give the same receptances to rounding (1e-9 of the largest), for a vertical
load on the plane, a load off it (both parts) and the y load on it (the odd
part only).  The Rust tests (``cargo test --release febe_mirror``) check the
same on a lined cavity and that asymmetric sections (a moved node, a
one-sided material or spring, an asymmetric BE mesh) are detected.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from railvib import presets
from railvib.ground import bem25d

PAIRS = [(5.0, 0.0), (40.0, 0.3), (80.0, 1.7)]


def lining_node(model, angle_deg):
    """The FE node of the lining's outer surface nearest the angle from the invert (mesh frame)."""
    nodes = model.section.nodes
    centre = nodes.mean(axis=0)
    r = np.hypot(*(nodes - centre).T)
    th = np.radians(angle_deg)
    target = centre + r.max() * np.array([np.sin(th), np.cos(th)])
    return int(np.argmin(np.hypot(*(nodes - target).T)))


def solve_both(model, loads, pairs=PAIRS):
    outs = model._outputs(np.array([0.0, 7.0, -12.0]), np.zeros(3))
    outs += [("fe", lining_node(model, a), 0.0, 0.0) for a in (0.0, 50.0, -120.0)]
    f = np.array([p[0] for p in pairs])
    ks = [np.array([p[1]]) for p in pairs]
    sym, info_s = model._solve(f, ks, outs, loads)
    full, info_f = model._solve(f, ks, outs, loads, mirror_symmetry=False)
    return np.array(sym), np.array(full), info_s, info_f


def max_rel_diff(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def convurt():
    return presets.convurt_tunnel()


@pytest.fixture(scope="module")
def pip_half():
    return presets.pip_tunnel("half_space", n_around=24, surface_width=30.0, surface_element_length=1.0)


@pytest.mark.parametrize("name", ["convurt", "pip_half"])
def test_mirror_solve_equals_full_solve_for_a_vertical_load_on_the_plane(name, request):
    model = request.getfixturevalue(name)
    sym, full, info_s, info_f = solve_both(model, [("fe", model.load_node, 2)])
    assert info_s["mirror_symmetric"] and info_f["mirror_symmetric"]
    # a vertical load on y = 0: the symmetric part only, one system of about half the size
    (n_sym,) = info_s["solved_system_sizes"]
    n = info_s["full_system_size"]
    assert info_f["solved_system_sizes"] == [n]
    assert 0.45 * n < n_sym < 0.56 * n, (n_sym, n)
    assert max_rel_diff(sym, full) < 1e-9


def test_mirror_solve_equals_full_solve_for_loads_off_and_across_the_plane(convurt):
    # a vertical and a horizontal load at 50 degrees from the invert (both parts) and the
    # lateral load at the load point on y = 0 (the odd part)
    off = lining_node(convurt, 50.0)
    assert abs(convurt.section.nodes[off, 0]) > 1.0
    loads = [("fe", off, 2), ("fe", off, 1), ("fe", convurt.load_node, 1)]
    sym, full, info_s, _ = solve_both(convurt, loads, PAIRS[1:])
    assert len(info_s["solved_system_sizes"]) == 2
    assert max_rel_diff(sym, full) < 1e-9
    # per load, against its own largest response (the lateral load's is smaller)
    for li in range(len(loads)):
        assert max_rel_diff(sym[..., li], full[..., li]) < 1e-9, li


def test_asymmetric_model_falls_back_to_the_full_solve(pip_half):
    # one surface node off the plane held (u = 0): the BE model is no longer symmetric
    bc = pip_half.boundary_conditions
    nodes = pip_half.mesh.nodes
    surface = np.flatnonzero((np.abs(nodes[:, 1] - nodes[:, 1].min()) < 1e-9) & (nodes[:, 0] > 5.0))
    ca, cb = bc.ca.copy(), bc.cb.copy()
    ca[surface[0]], cb[surface[0]] = 1.0, 0.0
    model = dataclasses.replace(pip_half, boundary_conditions=bem25d.BoundaryConditions(ca, cb))
    sym, full, info_s, _ = solve_both(model, [("fe", model.load_node, 2)], PAIRS[1:2])
    assert not info_s["mirror_symmetric"]
    assert info_s["solved_system_sizes"] == [info_s["full_system_size"]]
    np.testing.assert_array_equal(sym, full)
    # and the held node changed the response (the test is not empty)
    ref, _, _, _ = solve_both(pip_half, [("fe", pip_half.load_node, 2)], PAIRS[1:2])
    assert max_rel_diff(sym, ref) > 1e-6
