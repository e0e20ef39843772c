"""The lined tunnel of railvib.ground.febe25d against the independent full-space solution.

Reference: tests/reference/pip_fullspace.py (a thick elastic cylinder welded to an infinite
elastic medium, solved per circumferential order: the formulation behind the Pipe-in-Pipe
model), at its acceptance points: the invert 10 m along the tunnel and the soil 10 and 20 m
above the axis at x = 0 and 10 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from reference import pip_fullspace as pip
from railvib.ground import Layer
from railvib.ground import febe25d as fb

LINING = fb.SolidMaterial(young=50e9, poisson=0.3, density=2500.0, loss_factor=0.03)
SOIL = Layer(None, cp=944.0, cs=309.0, rho=2000.0, loss_factor=0.1)


def db(a, b):
    return 20 * np.log10(np.abs(a) / np.abs(b))


def pip_model(n_around, n_through=1, depth=None, **kw):
    return fb.lined_tunnel(2.75, 0.25, LINING, SOIL, n_around=n_around, n_through=n_through, depth=depth, **kw)


@pytest.mark.slow
def test_lined_tunnel_in_full_space_matches_the_pip_reference():
    """1 dB median / 3 dB max per acceptance point, 5-150 Hz, 32 elements around (the
    lining's outer surface: 7 nodes per shear wavelength of the soil at 150 Hz).  Measured
    (this mesh, 10 / 50 / 120 Hz): at most 0.42 dB (soil 10 m above the axis, x = 0,
    120 Hz), medians 0.01-0.18 dB; about 200 s on 2 cores."""
    f = np.array([5.0, 50.0, 150.0])
    err = _errors(pip_model(32), f)
    print("dB errors (f x point):\n", np.round(err, 2))
    assert np.all(np.median(np.abs(err), axis=0) < 1.0), err
    assert np.all(np.abs(err) < 3.0), err


def _errors(model, f):
    pts = pip.ACCEPTANCE_POINTS
    ref = pip.pip_reference_tunnel().receptance(f, pts)
    # the invert on its own: its wavenumber grid reaches further (the lining's near field)
    inv = model.transfer_receptance(f, pts[:1, 0], pts[:1, 1], z=pts[:1, 2])
    soil = model.transfer_receptance(f, pts[1:, 0], pts[1:, 1], z=pts[1:, 2])
    return db(np.column_stack([inv, soil]), ref)


def test_lined_tunnel_geometry_and_load_point():
    m = pip_model(16 + 8)
    # the load node is the invert: the lowest point of the inner surface
    assert np.allclose(m.section.nodes[m.load_node], [0.0, 2.75])
    # the BE circle is the lining's outer surface, every node shared with the FE ring
    r = np.hypot(*m.mesh.nodes.T)
    assert np.allclose(r, 3.0) and len(m.interface) == m.mesh.nodes.shape[0]
    with pytest.raises(ValueError, match="z"):
        m.transfer_receptance([10.0], [0.0], [0.0])            # full space: z is required


def test_tunnel_presets_are_ground_models():
    from railvib import presets
    from railvib.ground import GroundModel
    full = presets.pip_tunnel()
    half = presets.pip_tunnel("half_space", n_around=24, surface_width=40.0, surface_element_length=1.0)
    cv = presets.convurt_tunnel(n_around=24, surface_width=40.0, surface_element_length=1.0)
    for m in (full, half, cv):
        assert isinstance(m, GroundModel) and isinstance(m, fb.Model)
    assert full.full_space and not half.full_space
    assert np.isclose(np.max(np.hypot(cv.section.nodes[:, 0], cv.section.nodes[:, 1] - 28.0)), 1.953)
    # one (f, k) pair of the half-space tunnel: the surface above it moves, finite
    u = half.response_fk(20.0, [0.1], y=[0.0, 10.0])
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) > 0)
    with pytest.raises(ValueError, match="ground"):
        presets.pip_tunnel("layered")


def test_receivers_inside_the_structure_are_refused_not_taken_for_soil():
    """A full-space receiver that is neither an FE node nor on the BE boundary is taken as
    a point of the soil; one in the tunnel's cavity is inside the structure, in no element,
    and must be refused, not given the soil's Green's function (one inside the lining is
    interpolated in its element: tests/test_febe_generators.py)."""
    model = pip_model(24)
    with pytest.raises(ValueError, match="inside the closed BE boundary but in no finite element"):
        model.transfer_receptance(np.array([20.0]), 0.0, 0.0, "zz", z=0.0)
