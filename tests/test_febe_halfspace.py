"""FE-BE models with FE regions reaching the free surface (BE boundaries with corners).

(1) Consistency: a half-space where a rectangular block of soil around the load, reaching
the surface, is finite elements and the rest boundary elements must give the BE-only
half-space's surface response (the same medium discretised two ways; the BE boundary has
corners of 90 degrees where the block's sides meet the surface and of 270 degrees at its
bottom, and the surface traction jumps from the interface's to zero at the surface
corners).  The load is the BE model's: the BE applies a point force at a node as the
traction N_a / w_a (N_a the node's shape function, w_a = int N_a), so the FE-BE model
gets the consistent nodal forces of that traction on the block's top surface,
T_ab / w_a (T_ab = int N_a N_b) at the nodes b of the two edges at a.  (A point force at
the FE node alone differs from that distributed load by ~k^2 h^2 / 20: ~1 dB at 150 Hz
with 0.5 m elements.)

(2) A buried point load in a homogeneous half-space (at a node inside an FE block) against
the analytical half-space (railvib.ground.layered.LayeredHalfspace).

(3) The embankment generator.
"""

from __future__ import annotations

import numpy as np
import pytest

from febe_reciprocity import reciprocity_errors
from railvib.ground import Layer, LayeredHalfspace, bem25d
from railvib.ground import febe25d as fb

SOIL = Layer(None, cp=600.0, cs=300.0, rho=2000.0, loss_factor=0.1)
SOIL_FE = fb.SolidMaterial.from_wave_speeds(SOIL.cp, SOIL.cs, SOIL.rho, SOIL.loss_factor)
H = 0.5           # element length, m
WIDTH = 54.0      # meshed surface width, m


def db(a, b):
    return 20 * np.log10(np.abs(a) / np.abs(b))


def _block(width=3.0, depth=2.0, h=H, **kw):
    return fb.surface_block(width, depth, SOIL_FE, SOIL, element_length=h, surface_width=WIDTH, **kw)


def _be_only(h=H):
    return bem25d.halfspace(SOIL, h, WIDTH)


def _distributed_load(model):
    """FE loads (node, weight) equivalent to the BE's point load at y = 0: the consistent
    nodal forces T_ab / w_a of the traction N_a / w_a on the two top edges at the load node."""
    nodes = model.section.nodes
    top = np.flatnonzero(np.abs(nodes[:, 1]) < 1e-9)
    top = top[np.argsort(nodes[top, 0])]
    a = int(np.flatnonzero(top == model.load_node)[0])
    h = nodes[top[a], 0] - nodes[top[a - 2], 0]
    tm = np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]]) * h / 30.0     # int N_a N_b over an edge of length h
    w = {}
    for edge, ka in ((top[a - 2:a + 1], 2), (top[a:a + 3], 0)):
        for kb, b in enumerate(edge):
            w[int(b)] = w.get(int(b), 0.0) + tm[ka, kb]
    total = sum(w.values())
    return [(b, wt / total) for b, wt in w.items()]


def _febe_fk(model, f, k, y, comp="zz"):
    """U(f, k, y) (n_k, n_y) of the FE-BE model at surface points y for the distributed load."""
    loads = _distributed_load(model)
    ri = {"z": 2, "y": 1}[comp[0]]
    outs = model._outputs(np.asarray(y, float), np.zeros(len(y)))
    raw, _ = model._solve(np.array([f]), [np.asarray(k, float)], outs, [("fe", b, 2) for b, _ in loads])
    w = np.array([wt for _, wt in loads])
    return raw[0][:, :, ri, :] @ w


def test_fe_block_reaching_the_surface_matches_the_be_half_space_per_wavenumber():
    """The block 3 m wide and 2 m deep of FE soil, the BE-only half-space: vertical and
    lateral surface response at 6, 12 and 24 m, wavenumbers from 0 to above the shear
    wavenumber: within 0.5 dB and 3 degrees; at 5 and 40 Hz with 0.5 m elements, at 150 Hz
    with 0.25 m (8 quad8 elements per shear wavelength: with 0.5 m the two
    discretisations differ by up to 0.4 dB and 3.3 degrees there, with 0.25 m by 0.06 dB
    and 0.4 degrees, the mesh convergence of two models of one medium)."""
    y = np.array([6.0, 12.0, 24.0])
    for fr, h in ((5.0, H), (40.0, H), (150.0, 0.5 * H)):
        be = _be_only(h)
        febe = _block(h=h)
        ks = 2 * np.pi * fr / SOIL.cs
        k = np.array([0.0, 0.5 * ks, 1.2 * ks])
        for comp in ("zz", "yz"):
            ref = be.response_fk(fr, k, y, component=comp)[0]
            got = _febe_fk(febe, fr, k, y, comp)
            err = db(got, ref)
            ph = np.degrees(np.angle(got / ref))
            print(fr, comp, np.round(err, 3), np.round(ph, 2))
            assert np.all(np.abs(err) < 0.5), (fr, comp, err)
            assert np.all(np.abs(ph) < 3.0), (fr, comp, ph)


def test_fe_block_and_be_half_space_surface_receptance_integrated():
    """The surface receptance (the wavenumber integral at x = 0 and x = 10 m) of the FE
    block model and of the BE-only half-space over the same wavenumber nodes, at 6, 12 and
    24 m, at 5, 20, 60 and 150 Hz: within 0.5 dB."""
    be = _be_only()
    febe = _block()
    y = np.array([6.0, 12.0, 24.0])
    worst = 0.0
    for fr in (5.0, 20.0, 60.0, 150.0):
        kq, wq = fb.wavenumber_panels(fr, SOIL.cs * 0.9, x_max=10.0, d_min=6.0)
        ref_k = be.response_fk(fr, kq, y)[0]
        got_k = _febe_fk(febe, fr, kq, y)
        for x in (0.0, 10.0):
            ker = wq * np.cos(kq * x) / np.pi
            err = db(ker @ got_k, ker @ ref_k)
            worst = max(worst, float(np.max(np.abs(err))))
            assert np.all(np.abs(err) < 0.5), (fr, x, err)
    print("worst |dB|", worst)


test_fe_block_and_be_half_space_surface_receptance_integrated = pytest.mark.slow(
    test_fe_block_and_be_half_space_surface_receptance_integrated)


@pytest.mark.parametrize("which", ["block", "embankment"])
def test_reciprocity_with_fe_regions_at_the_surface(which):
    """Load at the FE load node / receiver on the BE surface at 10 m, and back: per
    wavenumber (zz is even in k) within 2 %."""
    if which == "block":
        model = _block(load_depth=1.0)
    else:
        model = fb.embankment(3.0, 1.5, 1.5, fb.SolidMaterial(young=2e8, poisson=0.3, density=1900.0,
                                                              loss_factor=0.05),
                              SOIL, element_length=H, surface_width=40.0)
    for rel in reciprocity_errors(model, 10.0, [20.0, 60.0], [0.0, 0.5, 1.5]):
        print(which, rel)
        assert np.all(rel < 0.02), rel


def test_a_very_low_embankment_of_soil_is_the_half_space():
    """An embankment of the soil itself, 0.1 m high (crest 3 m, slopes 1.5:1), loaded on
    its crest: the surface response at 6, 12 and 24 m per wavenumber at 10 and 40 Hz is the
    BE half-space's within 0.5 dB and 3 degrees (the 0.1 m of extra soil is 1/75 of the
    shortest shear wavelength; the crest load is distributed as the BE's point load)."""
    be = _be_only()
    emb = fb.embankment(3.0, 0.1, 1.5, SOIL_FE, SOIL, element_length=H, surface_width=WIDTH, n_height=1)
    nodes = emb.section.nodes
    crest = np.flatnonzero(np.abs(nodes[:, 1] + 0.1) < 1e-9)
    crest = crest[np.argsort(nodes[crest, 0])]
    a = int(np.flatnonzero(crest == emb.load_node)[0])
    h = nodes[crest[2], 0] - nodes[crest[0], 0]
    tm = np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]]) * h / 30.0
    wts: dict = {}
    for edge, ka in ((crest[a - 2:a + 1], 2), (crest[a:a + 3], 0)):
        for kb, b in enumerate(edge):
            wts[int(b)] = wts.get(int(b), 0.0) + tm[ka, kb]
    loads = [("fe", b, 2) for b in wts]
    w = np.array(list(wts.values()))
    w /= w.sum()
    y = np.array([6.0, 12.0, 24.0])
    outs = emb._outputs(y, np.zeros(3))
    for fr in (10.0, 40.0):
        ks = 2 * np.pi * fr / SOIL.cs
        k = np.array([0.0, 0.5 * ks, 1.2 * ks])
        ref = be.response_fk(fr, k, y)[0]
        raw, _ = emb._solve(np.array([fr]), [k], outs, loads)
        got = raw[0][:, :, 2, :] @ w
        err = db(got, ref)
        ph = np.degrees(np.angle(got / ref))
        print(fr, np.round(err, 3), np.round(ph, 2))
        assert np.all(np.abs(err) < 0.5), (fr, err)
        assert np.all(np.abs(ph) < 3.0), (fr, ph)


def test_embankment_geometry_and_bad_input():
    soil_fe = SOIL_FE
    emb = fb.embankment(4.0, 2.0, 1.5, soil_fe, SOIL, element_length=0.5, surface_width=40.0)
    nodes = emb.section.nodes
    assert np.isclose(nodes[:, 1].min(), -2.0) and np.isclose(nodes[:, 1].max(), 0.0)
    base = nodes[np.abs(nodes[:, 1]) < 1e-9, 0]
    assert np.isclose(base.min(), -(2.0 + 3.0)) and np.isclose(base.max(), 5.0)
    assert np.allclose(nodes[emb.load_node], [0.0, -2.0])
    # the interface is the base: the BE surface is straight (no BE corner), the toes are
    # where the free surface meets the interface
    assert np.allclose(emb.mesh.nodes[:, 1], 0.0)
    with pytest.raises(ValueError, match="slope"):
        fb.embankment(4.0, 2.0, 0.0, soil_fe, SOIL)
    with pytest.raises(ValueError, match="surface_width"):
        fb.embankment(4.0, 2.0, 1.5, soil_fe, SOIL, surface_width=8.0)
    with pytest.raises(ValueError, match="load_depth"):
        fb.surface_block(3.0, 2.0, soil_fe, SOIL, load_depth=2.0)


def _buried_load_cases():
    return (5.0, 20.0, 60.0, 150.0)


@pytest.mark.slow
def test_buried_point_load_in_an_fe_block_matches_the_analytical_half_space():
    """A vertical point load 2 m deep at a node of an FE block of soil (4 m wide, 4 m
    deep, reaching the surface) in the BE half-space, against
    LayeredHalfspace.surface_receptance with load_depth 2 m: the vertical surface
    receptance at 0, 10 and 20 m (x = 0), 5-150 Hz, within 1 dB."""
    model = _block(width=4.0, depth=4.0, load_depth=2.0)
    assert np.allclose(model.section.nodes[model.load_node], [0.0, 2.0])
    ref_model = LayeredHalfspace([Layer(None, SOIL.cp, SOIL.cs, SOIL.rho, SOIL.loss_factor)])
    f = np.array(_buried_load_cases())
    y = np.array([0.0, 10.0, 20.0])
    got = model.transfer_receptance(f, np.zeros(3), y)
    # (r = 0 with a buried load divides by zero in the Hankel grid: 1 mm off the axis)
    ref = ref_model.surface_receptance(f, np.maximum(y, 1e-3), "zz", load_depth=2.0)
    err = db(got, ref)
    print(np.round(err, 2))
    assert np.all(np.abs(err) < 1.0), err
