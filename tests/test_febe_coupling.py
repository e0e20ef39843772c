"""FE-BE coupling of railvib.ground.febe25d: interface consistency, a lined tunnel.

Interface consistency: a region of soil meshed with finite elements and coupled to the
boundary elements of the rest of the same soil must give what the BE model alone gives
(the two discretisations of one medium): a wrong sign of the interface tractions or a
wrong traction-to-force matrix T changes the result by a factor of order one.  The
comparisons are per (f, k) pair (no wavenumber integral between the two models) and, for
the half-space, of the surface receptance.
"""

from __future__ import annotations

import numpy as np
import pytest

from febe_reciprocity import reciprocity_errors
from railvib.ground import Layer, bem25d
from railvib.ground import febe25d as fb
from railvib.ground import febe_sections

SOIL = Layer(None, cp=600.0, cs=300.0, rho=2000.0, loss_factor=0.1)
SOIL_FE = fb.SolidMaterial.from_wave_speeds(SOIL.cp, SOIL.cs, SOIL.rho, SOIL.loss_factor)


def db(a, b):
    return 20 * np.log10(np.abs(a) / np.abs(b))


def _cavity_be(radius, n_around, depth=None, surface_element_length=0.5, surface_width=40.0):
    """The BE-only cavity (in a full space or under a free surface): its model and the
    (element, xi) of the invert and the crown."""
    th = np.pi * np.arange(2 * n_around) / n_around
    z_axis = 0.0 if depth is None else depth
    pts = np.column_stack([-radius * np.sin(th), z_axis + radius * np.cos(th)])
    el, fl = febe_sections._circle_be(pts, (0.0, z_axis))
    if depth is None:
        mesh = bem25d.Mesh(pts, el, ((np.arange(el.shape[0]), fl),))
        model = bem25d.Model(mesh, (SOIL,), bem25d.BoundaryConditions.free(pts.shape[0]), load_node=0,
                             edge="none")
    else:
        sn, se = bem25d.flat_surface_mesh(surface_element_length, surface_width)
        off = pts.shape[0]
        nodes = np.vstack([pts, sn])
        els = np.vstack([el, se + off])
        dom = (np.arange(els.shape[0]), np.concatenate([fl, np.zeros(se.shape[0], bool)]))
        mesh = bem25d.Mesh(nodes, els, (dom,), ((0, off), (0, off + sn.shape[0] - 1)))
        model = bem25d.Model(mesh, (SOIL,), bem25d.BoundaryConditions.free(nodes.shape[0]), load_node=0)
    crown = (n_around // 2, -1.0)    # element starting at theta = pi
    return model, crown


def _soil_ring(radius, ring, n_around, n_through, depth=None, **kw):
    """FE-BE: the soil between radius and radius + ring as finite elements."""
    return fb.lined_tunnel(radius, ring, SOIL_FE, SOIL, n_around=n_around, n_through=n_through, depth=depth,
                           **kw)


def test_fe_ring_of_soil_around_a_cavity_matches_the_be_cavity_per_wavenumber():
    """Full space, cavity of radius 1 m loaded vertically at its invert: the cavity wall,
    FE ring of soil (1 to 1.5 m) + BE vs BE alone, at 20 and 60 Hz: the crown and the side
    (zz, yz) for wavenumbers from 0 to 0.9 times the shear wavenumber (above it their
    response decays across the cavity, falls 20-70 dB below the invert's and is resolved by
    neither mesh), the
    invert itself up to k = 6 rad/m: within 0.5 dB and 5 degrees."""
    be, crown = _cavity_be(1.0, 24)
    febe = _soil_ring(1.0, 0.5, 24, 2)
    side_be = (6, -1.0)              # theta = pi / 2: element 6 starts there
    invert_be = (0, -1.0)
    for fr in (20.0, 60.0):
        ks = 2 * np.pi * fr / SOIL.cs
        k = np.array([0.0, 0.5 * ks, 0.9 * ks])
        ref = be._solve(np.array([fr]), [k], [crown, side_be], 2)[0][0]      # (n_k, 2 points, 3)
        got = febe.response_fk(fr, k, y=[0.0, -1.0], z=[-1.0, 0.0], component="zz")[0]
        got_y = febe.response_fk(fr, k, y=[-1.0], z=[0.0], component="yz")[0]
        k_inv = np.array([0.0, 1.2 * ks, 3.0, 6.0])
        ref_inv = be._solve(np.array([fr]), [k_inv], [invert_be], 2)[0][0][:, 0, 2]
        got_inv = febe.response_fk(fr, k_inv, y=[0.0], z=[1.0])[0][:, 0]
        for name, a, b in (("crown zz", got[:, 0], ref[:, 0, 2]), ("side zz", got[:, 1], ref[:, 1, 2]),
                           ("side yz", got_y[:, 0], ref[:, 1, 1]), ("invert zz", got_inv, ref_inv)):
            err = db(a, b)
            ph = np.degrees(np.angle(a / b))
            assert np.all(np.abs(err) < 0.5), (fr, name, err)
            assert np.all(np.abs(ph) < 5.0), (fr, name, ph)


def test_fe_ring_of_soil_under_a_free_surface_matches_the_be_half_space_per_wavenumber():
    """Half-space: a cavity (radius 1 m, axis 4 m deep) loaded at its invert, the soil
    from 1 to 1.5 m as finite elements, the rest (and the free surface, 50 m wide, edge
    elements at its ends) as boundary elements, vs the BE-only model: the vertical and
    lateral surface response at 6, 12 and 24 m, 20 and 60 Hz, wavenumbers from 0 to
    above the shear wavenumber: within 0.5 dB and 3 degrees."""
    be, _ = _cavity_be(1.0, 24, depth=4.0, surface_element_length=0.5, surface_width=50.0)
    febe = _soil_ring(1.0, 0.5, 24, 2, depth=4.0, surface_element_length=0.5, surface_width=50.0)
    y = np.array([6.0, 12.0, 24.0])
    pts = be.mesh.locate(y, 0.0)
    for fr in (20.0, 60.0):
        ks = 2 * np.pi * fr / SOIL.cs
        k = np.array([0.0, 0.5 * ks, 1.2 * ks])
        ref = be._solve(np.array([fr]), [k], pts, 2)[0][0]          # (n_k, n_y, 3)
        for comp, c in (("zz", 2), ("yz", 1)):
            got = febe.response_fk(fr, k, y=y, component=comp)[0]
            err = db(got, ref[:, :, c])
            ph = np.degrees(np.angle(got / ref[:, :, c]))
            assert np.all(np.abs(err) < 0.5), (fr, comp, err)
            assert np.all(np.abs(ph) < 3.0), (fr, comp, ph)


@pytest.mark.slow
def test_reciprocity_between_the_invert_and_the_surface():
    """Tunnel in a half-space: the vertical surface response at 10 m to a unit vertical
    force at the invert equals the invert's vertical response to a unit force at that
    surface point, per wavenumber (zz is even in k), within 1 %.  The BE load is the
    traction N_a / w_a, so its reciprocal is the displacement averaged with the same
    weight, sum_b T_ab u_b / w_a (T_ab = int N_a N_b J of the two elements at a).

    The collocation BE is reciprocal only to its discretisation error.  Measured, max over
    k = 0, 0.4, 1.1 rad/m (%), lining 32 elements around, surface 40 m wide:

    ===================  ======  ======  =====  =====
    surface element, m    0.3     0.2     0.15   0.1
    ===================  ======  ======  =====  =====
    40 Hz                 0.79    0.60    0.56   0.52
    80 Hz                 1.09    0.79    0.64
    ===================  ======  ======  =====  =====

    At k = 1.1 rad/m, above the shear wavenumber at 40 Hz (the field decays across the
    surface, its truncation does not matter), the error is first order in the surface
    element length: 0.79, 0.53, 0.38, 0.24 %.  At the propagating wavenumbers the rest comes
    from the truncated surface: 80 m instead of 40 m lowers k = 0 at 40 Hz from 0.67 to
    0.37 %, and without the Rayleigh edge elements it is 6-7 %; 64 elements around the
    lining instead of 32 change nothing (< 0.02 %).  The test is set at 0.2 m elements."""
    soil = Layer(None, cp=800.0, cs=400.0, rho=2000.0, loss_factor=0.1)
    lining = fb.SolidMaterial(young=30e9, poisson=0.25, density=2400.0, loss_factor=0.02)
    m = fb.lined_tunnel(2.0, 0.3, lining, soil, n_around=32, depth=8.0, surface_element_length=0.2,
                        surface_width=40.0)
    for rel in reciprocity_errors(m, 10.0, [40.0, 80.0], [0.0, 0.4, 1.1]):
        assert np.all(rel < 0.01), rel


def test_interface_edges_must_match_fe_element_edges():
    model = _soil_ring(1.0, 0.5, 24, 1)
    mesh = model.mesh
    # renumber the BE circle so that one element skips a node: its nodes are FE nodes but no FE edge
    el = mesh.elements.copy()
    el[0] = [el[0][0], el[0][2], el[1][1]]
    bad = bem25d.Mesh(mesh.nodes, el, mesh.domains)
    with pytest.raises(ValueError, match=r"mesh.elements\[0\].*not an FE element edge"):
        fb.Model(model.section, bad, model.materials, load_node=model.load_node, surface_depth=None, edge="none")
