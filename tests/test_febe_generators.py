"""Generators of FE-BE sections: the lined tunnel's invert slab and the box tunnel.

Geometry against closed forms (areas of the parabolic-edged elements, exact by Simpson's
rule, against the circular segment and the box), the box tunnel solved coupled to the BE
ground, reciprocity of a transfer pair, and the box against a lined circular tunnel of the
same cross-section area far from it at low frequency.
"""

from __future__ import annotations

import numpy as np
import pytest

from railvib import presets
from railvib.ground import febe25d as fb

CONCRETE = fb.SolidMaterial(young=3.0e10, poisson=0.25, density=2400.0, loss_factor=0.02)
SOIL = presets.pip_tunnel_soil()


def db(a, b):
    return 20 * np.log10(np.abs(a) / np.abs(b))


def element_area(nodes, element):
    """Area of a quadratic element (its edges parabolas through corner, mid, corner): the
    boundary integral of y dz, exact for the cubic integrand by Simpson's rule."""
    nd = element.nodes
    n = len(nd) // 2
    area = 0.0
    for e in range(n):
        a, m, b = nodes[nd[e]], nodes[nd[n + e]], nodes[nd[(e + 1) % n]]
        dz = {xi: (xi - 0.5) * a[1] - 2 * xi * m[1] + (xi + 0.5) * b[1] for xi in (-1.0, 0.0, 1.0)}
        area += (a[0] * dz[-1.0] + 4 * m[0] * dz[0.0] + b[0] * dz[1.0]) / 3
    return area


def areas_by_material(section):
    out = np.zeros(len(section.materials))
    for e in section.elements:
        out[e.material] += element_area(section.nodes, e)
    return out


def test_invert_slab_fills_the_circular_segment_under_a_flat_top():
    m = presets.convurt_tunnel(surface_element_length=2.0)
    sec = m.section
    a = 1.953 - 0.022
    theta = np.pi / 4        # the top: the lining node nearest 0.5 m above the bottom, 45 degrees round
    assert "invert slab 0.566 m high (asked 0.5 m)" in m.description
    segment = a**2 * (theta - np.sin(theta) * np.cos(theta))
    lining = np.pi * (1.953**2 - a**2)
    area = areas_by_material(sec)
    assert area[1] == pytest.approx(segment, rel=2e-4)          # the concrete invert
    assert area[0] == pytest.approx(lining, rel=2e-4)           # the cast-iron lining, unchanged
    # every element positively oriented (signed area > 0: none inverted)
    assert min(element_area(sec.nodes, e) for e in sec.elements) > 0
    top = sec.nodes[[n for e in sec.elements if e.material == 1 for n in e.nodes]]
    z_top = 28.0 + a * np.cos(theta)
    assert np.isclose(top[:, 1].min(), z_top)                   # flat top, nothing above it
    assert np.allclose(sec.nodes[m.load_node], [0.0, z_top])    # the load at the centre of its top
    u = m.response_fk(20.0, [0.0], y=[0.0])
    assert np.all(np.isfinite(u)) and np.abs(u).max() > 0
    none = presets.convurt_tunnel(surface_element_length=2.0, invert_height=0.0)
    assert len(none.section.materials) == 1 and np.isclose(none.section.nodes[none.load_node][1], 28.0 + a)
    with pytest.raises(ValueError, match="invert height"):
        fb.lined_tunnel(2.0, 0.2, CONCRETE, SOIL, n_around=24, invert=(2.5, CONCRETE))


def box(**kw):
    options = dict(depth=12.0, surface_element_length=2.0, surface_width=60.0)
    options.update(kw)
    return fb.box_tunnel(6.0, 6.0, 0.5, 0.5, 0.5, CONCRETE, SOIL, **options)


def test_box_tunnel_geometry():
    m = box()
    area = areas_by_material(m.section)
    assert area[0] == pytest.approx(36.0 - 25.0, rel=1e-12)    # the box's walls, roof and floor
    radius = 1.3 * np.hypot(3.0, 3.0)
    assert area[1] == pytest.approx(np.pi * radius**2 - 36.0, rel=1e-4)   # the soil block
    assert min(element_area(m.section.nodes, e) for e in m.section.elements) > 0
    assert np.allclose(m.section.nodes[m.load_node], [0.0, 12.0 + 3.0 - 0.5])   # the floor's top
    r = np.hypot(m.mesh.nodes[: 64, 0], m.mesh.nodes[: 64, 1] - 12.0)
    assert np.allclose(r, radius) and len(m.interface) == 64   # the BE circle, all shared
    with pytest.raises(ValueError, match="depth"):
        box(depth=5.0)
    with pytest.raises(ValueError, match="wall_thickness"):
        fb.box_tunnel(6.0, 6.0, 3.0, 0.5, 0.5, CONCRETE, SOIL)
    with pytest.raises(ValueError, match="n_around"):
        box(n_around=16)


def _reciprocity_errors(m, f):
    """|U(top <- floor) / U(floor <- top) - 1| per (f, k) for unit vertical forces at the floor's
    centre and at the top of the soil block (an FE node of the FE-BE interface)."""
    top_z = 12.0 - 1.3 * np.hypot(3.0, 3.0)
    top = int(np.argmin(np.hypot(m.section.nodes[:, 0], m.section.nodes[:, 1] - top_z)))
    outs = [("fe", m.load_node, 0.0, 0.0), ("fe", top, 0.0, 0.0)]
    loads = [("fe", m.load_node, 2), ("fe", top, 2)]
    raw, _ = m._solve(np.array(f), [np.array([0.0, 0.3])] * len(f), outs, loads)
    return np.array([np.abs(r[:, 1, 2, 0] / r[:, 0, 2, 1] - 1) for r in raw])


def test_box_tunnel_transfer_is_reciprocal():
    """Floor centre to the top of the soil block and back, per (f, k = 0, 0.3 rad/m): the FE part
    is symmetric, the collocation BE reciprocal only to its discretisation error.  Measured on
    the default mesh (32 elements round, 2 m surface elements): 0.9-1.0 % at 10 Hz, 1.5 / 4.5 %
    at 30 Hz, and 0.9 / 2.5 % at 30 Hz with 48 round and 1 m surface elements: the error is the
    mesh's and falls with it."""
    coarse = _reciprocity_errors(box(), [10.0, 30.0])
    assert np.all(coarse[0] < 0.02), coarse
    assert np.all(coarse[1] < 0.06), coarse
    fine = _reciprocity_errors(box(n_around=48, surface_element_length=1.0), [30.0])
    assert fine.max() < 0.7 * coarse[1].max(), (coarse, fine)


def test_box_tunnel_far_field_is_that_of_a_circular_tunnel_of_the_same_area():
    """Far from the tunnel and at low frequency (shear wavelength 31-62 m against a 6 m box) the
    ground does not see the tunnel's shape: the surface 20 m aside, per wavenumber, against a
    concrete ring of the same outer area (radius 3.39 m, 0.5 m thick) at the same depth.
    Measured: 1.0-2.1 dB (the load points differ: the box's floor top is 0.4 m higher than
    the ring's invert); checked at 3 dB, against a factor 2 (6 dB) of a wrong coupling."""
    outer = np.sqrt(36.0 / np.pi)
    ring = fb.lined_tunnel(outer - 0.5, 0.5, CONCRETE, SOIL, n_around=32, depth=12.0, surface_element_length=2.0,
                           surface_width=60.0)
    m = box()
    for f in (5.0, 10.0):
        diff = db(m.response_fk(f, [0.0, 0.2], y=[20.0]), ring.response_fk(f, [0.0, 0.2], y=[20.0]))
        print(f, np.round(diff.ravel(), 2))
        assert np.all(np.abs(diff) < 3.0), diff


def test_receivers_between_fe_nodes_by_the_shape_functions():
    """A point in the middle of the lining's thickness, between the nodes of one element ring
    (n_through = 1: the mid ring has nodes at every other angle), against the same point as a
    node of a mesh with two rings through (n_through = 2), full space, per (f, k): within 1 %
    (measured 0.3-0.7 %); 0.1 mm from a node into its element, the node's value within 0.1 %."""
    one = fb.lined_tunnel(2.75, 0.25, CONCRETE, SOIL, n_around=24, n_through=1)
    two = fb.lined_tunnel(2.75, 0.25, CONCRETE, SOIL, n_around=24, n_through=2)
    theta = np.pi * 3 / 24                       # an odd angle of n_around = 24: no mid-ring node of `one`
    r = 2.75 + 0.125
    y, z = -r * np.sin(theta), r * np.cos(theta)
    assert np.min(np.hypot(*(one.section.nodes - [y, z]).T)) > 0.1          # not a node of `one`
    assert np.min(np.hypot(*(two.section.nodes - [y, z]).T)) < 1e-9         # a node of `two`
    for comp in ("zz", "yz"):
        u1 = one.response_fk(30.0, [0.0, 0.5], y=[y], z=[z], component=comp)
        u2 = two.response_fk(30.0, [0.0, 0.5], y=[y], z=[z], component=comp)
        print(comp, np.abs(u1 / u2 - 1).ravel())
        assert np.all(np.abs(u1 / u2 - 1) < 0.01), (comp, u1, u2)
    node = one.section.nodes[5]
    toward = one.section.nodes[[n for e in one.section.elements if 5 in e.nodes for n in e.nodes]].mean(axis=0)
    shifted = node + 1e-4 * (toward - node) / np.linalg.norm(toward - node)   # 0.1 mm into an element
    u_node = one.response_fk(30.0, [0.3], y=[node[0]], z=[node[1]])
    u_near = one.response_fk(30.0, [0.3], y=[shifted[0]], z=[shifted[1]])
    np.testing.assert_allclose(u_near, u_node, rtol=1e-3)
