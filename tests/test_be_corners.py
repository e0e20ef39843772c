"""BE boundaries with corners: the free term of a corner (railvib.ground.bem25d).

The free term c of the boundary integral equation is I/2 on a smooth boundary; at a
corner it is that of the interior angle (the static plane-strain and anti-plane corner
term; Rust unit tests check it against its closed form at 60, 90, 270 and 300 degrees,
c(inner) + c(outer) = I, and against the rigid-body row sums of the assembled H on a
square).  Here: a surface with small kinks gives the smooth surface's response, and
(tests/test_febe_halfspace.py) FE blocks whose edges meet the free surface at right
angles give the BE-only half-space's.
"""

from __future__ import annotations

import numpy as np
import pytest

from railvib.ground import Layer, bem25d

SOIL = Layer(None, cp=600.0, cs=300.0, rho=2000.0, loss_factor=0.1)


def _halfspace(kink_at=None, rise=0.0, element_length=0.5, width=50.0):
    """BE half-space; optionally the end node nearest y = kink_at raised by ``rise``
    (m), its elements kept straight: kinks at that node and at its two neighbours."""
    nodes, elements = bem25d.flat_surface_mesh(element_length, width)
    nodes = nodes.copy()
    if kink_at is not None:
        a = int(np.argmin(np.abs(nodes[:, 0] - kink_at)))
        a -= a % 2                                      # an element end node
        nodes[a, 1] = -rise
        nodes[a - 1, 1] = nodes[a + 1, 1] = -0.5 * rise  # the mid nodes: straight elements
    n = nodes.shape[0]
    mesh = bem25d.Mesh(nodes, elements, ((np.arange(elements.shape[0]), np.zeros(elements.shape[0], bool)),),
                       ((0, 0), (0, n - 1)))
    return bem25d.Model(mesh, (SOIL,), bem25d.BoundaryConditions.free(n), load_node=n // 2)


def test_slightly_kinked_surface_gives_the_smooth_surface_response():
    """A node of the surface 3 m from the load raised by 10 mm (kinks of 1.1 and 2.3
    degrees, above the smooth tolerance, so the corner free terms are used): the surface
    response at 6, 12 and 24 m, per wavenumber at 20 and 80 Hz, is the flat surface's
    within 0.1 dB and 1 degree (the bump is 1/100 of the element and 1/40 of the
    shortest shear wavelength)."""
    flat = _halfspace()
    kinked = _halfspace(kink_at=3.0, rise=0.01)
    y = np.array([6.0, 12.0, 24.0])
    for fr in (20.0, 80.0):
        ks = 2 * np.pi * fr / SOIL.cs
        k = np.array([0.0, 0.5 * ks, 1.1 * ks])
        for comp in ("zz", "yz"):
            a = kinked.response_fk(fr, k, y, component=comp)[0]
            b = flat.response_fk(fr, k, y, component=comp)[0]
            err = 20 * np.log10(np.abs(a / b))
            ph = np.degrees(np.angle(a / b))
            assert np.all(np.abs(err) < 0.1), (fr, comp, err)
            assert np.all(np.abs(ph) < 1.0), (fr, comp, ph)


def test_a_cusp_is_refused():
    """A boundary folding back on itself at a node (interior angle 0) is an error naming it."""
    nodes = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [0.5, 1e-7], [0.0, 2e-7]])
    elements = np.array([[0, 1, 2], [2, 3, 4]])
    mesh = bem25d.Mesh(nodes, elements, ((np.arange(2), np.zeros(2, bool)),), ((0, 0), (0, 4)))
    model = bem25d.Model(mesh, (SOIL,), bem25d.BoundaryConditions.free(5), load_node=0)
    with pytest.raises(ValueError, match=r"domains\[0\] boundary.*node 2.*cusp"):
        model.response_fk(20.0, [0.0], [0.25])
