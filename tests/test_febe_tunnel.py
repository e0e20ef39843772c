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


def _errors(model, f):
    pts = pip.ACCEPTANCE_POINTS
    ref = pip.pip_reference_tunnel().receptance(f, pts)
    got = model.transfer_receptance(f, pts[:, 0], pts[:, 1], z=pts[:, 2])
    return db(got, ref)


@pytest.mark.slow
def test_lined_tunnel_in_full_space_matches_the_pip_reference():
    """1 dB median / 3 dB max per acceptance point, 5-150 Hz (48 elements around: 10 nodes
    per shear wavelength of the soil at 150 Hz)."""
    f = np.array([5.0, 20.0, 50.0, 100.0, 150.0])
    err = _errors(pip_model(48), f)
    print("dB errors (f x point):\n", np.round(err, 2))
    assert np.all(np.median(np.abs(err), axis=0) < 1.0), err
    assert np.all(np.abs(err) < 3.0), err
