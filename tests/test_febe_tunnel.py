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


#: The surface receivers of the half-space comparison: above the tunnel axis and 10, 20 m aside.
SURFACE_Y = np.array([0.0, 10.0, 20.0])


def _surface_cases():
    """Receptances (m/N) at the surface points SURFACE_Y (x = 0) per frequency of
    HALF_SPACE_FREQUENCIES, for the unit vertical force at the invert of the PiP tunnel
    (axis 20 m deep, invert 22.75 m): ``tunnel_half`` (FE-BE, the tunnel in the
    half-space), ``tunnel_full`` (the independent full-space tunnel, the same points 20 m
    above the axis), ``soil_half`` (no tunnel: the analytical half-space with the load
    22.75 m deep) and ``soil_full`` (no tunnel, full space: Stokes)."""
    from reference.stokes import full_space_green

    from railvib.ground import LayeredHalfspace

    f = np.array(HALF_SPACE_FREQUENCIES)
    depth = 20.0 + 2.75
    half = pip_model(24, depth=20.0, surface_element_length=1.0, surface_width=60.0)
    tunnel_half = half.transfer_receptance(f, np.zeros(3), SURFACE_Y)
    tunnel_full = pip.pip_reference_tunnel().transfer_receptance(f, np.zeros(3), SURFACE_Y, z=-20.0)
    # r = 0 divides by zero in the Hankel grid of a buried load: 0.1 m off the axis (< 0.01 dB)
    soil_half = LayeredHalfspace([SOIL]).surface_receptance(f, np.maximum(SURFACE_Y, 0.1), "zz",
                                                            load_depth=depth)
    soil_full = np.array([[full_space_green(fr, np.array([0.0, y, -depth]), SOIL.cp, SOIL.cs, SOIL.rho,
                                            SOIL.loss_factor)[2, 2] for y in SURFACE_Y] for fr in f])
    return tunnel_half, tunnel_full, soil_half, soil_full


#: Frequencies of the half-space comparison, Hz (the 1 m surface elements of its mesh meet
#: 8 nodes per shear wavelength up to 40 Hz).
HALF_SPACE_FREQUENCIES = (10.0, 20.0, 40.0)


@pytest.mark.slow
def test_tunnel_in_a_half_space_against_the_full_space_tunnel_and_the_half_space_without_it():
    """The PiP tunnel 20 m deep: vertical surface response above it and 10, 20 m aside.

    (1) The free surface doubles the response above the tunnel: the half-space tunnel over
    the full-space tunnel at the same point (20 m above the axis) is +6 dB (factor 2, the
    incident and the reflected wave at normal incidence) within 1.5 dB at 10-40 Hz.
    (2) At 10 and 20 Hz (shear wavelength 31 and 15 m, longer than the tunnel's 6 m) the
    tunnel changes the half-space's response as it changes the full space's: the tunnel
    over no tunnel in the half-space equals the same ratio in the full space within 2 dB
    at 0, 10 and 20 m (the surface and the tunnel act independently; at 40 Hz, where the
    full-space tunnel's lobes and shadows are sharper, they interact: up to 3.5 dB).
    Measured with the preset's mesh (48 around, 0.5 m surface elements) in the note."""
    th, tf, sh, sf = _surface_cases()
    surface_factor = db(th, tf)
    print("half / full tunnel, dB:\n", np.round(surface_factor, 2))
    assert np.all(np.abs(surface_factor[:, 0] - 20 * np.log10(2.0)) < 1.5), surface_factor
    in_half, in_full = db(th, sh), db(tf, sf)
    print("tunnel / no tunnel, half-space and full space, dB:\n", np.round(in_half, 2), "\n", np.round(in_full, 2))
    low = np.asarray(HALF_SPACE_FREQUENCIES) <= 20.0
    assert np.all(np.abs(in_half[low] - in_full[low]) < 2.0), (in_half, in_full)
