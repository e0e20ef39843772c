"""Numerics of the 2.5D boundary-element ground (railvib.ground.bem25d): wide
meshes at high frequency (the edge-element integrals over long distances) and
the accuracy of the default mesh rule against the layered model."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from railvib import scenario as sc
from railvib.ground import Layer, ground

bem25d = pytest.importorskip("railvib.ground.bem25d")
try:
    from railvib import _core
    HAVE_BEM = hasattr(_core, "bem25d_solve")
except ImportError:  # pragma: no cover
    HAVE_BEM = False
pytestmark = pytest.mark.skipif(not HAVE_BEM, reason="railvib._core built without the 'bem' feature")

SOFT = Layer(None, 240.0, 120.0, 1800.0, 0.1)


def db(a, b):
    return 20.0 * np.log10(np.abs(a) / np.abs(b))


def test_wide_mesh_edge_integrals_stay_finite():
    """72 m wide, 0.25 m elements, 150 Hz, k_x = 13.106 rad/m (a point of the
    default wavenumber grid): above the Rayleigh wavenumber (8.4 rad/m) the
    edge wave decays as exp(-10 s) along the surface, so the integrals of the
    far edge element over the 72 m to the other end underflowed while their
    phase factor overflowed (inf x 0, a non-finite solution).  Now finite, and
    equal to the 60 m mesh's (the far edges are ~e^-600 away) within 0.1 %."""
    y = [6.0, 10.0]
    k = [0.0, 5.0, 13.106]
    wide = bem25d.halfspace(SOFT, element_length=0.25, width=72.0).response_fk([150.0], k, y)
    assert np.all(np.isfinite(wide))
    narrow = bem25d.halfspace(SOFT, element_length=0.25, width=60.0).response_fk([150.0], k, y)
    np.testing.assert_allclose(wide, narrow, rtol=1e-3, atol=1e-3 * np.abs(narrow).max())


@pytest.mark.slow
def test_wide_mesh_receptance_at_high_frequency():
    """The same meshes at 150 Hz on the default wavenumber grid: the 72 m mesh
    solves, within 0.05 dB of the 60 m mesh at 6 and 10 m (measured 1e-8 dB;
    both read 1.1 and 1.6 dB above the layered model, the error of this
    6.4-node mesh)."""
    y = np.array([6.0, 10.0])
    wide = bem25d.halfspace(SOFT, element_length=0.25, width=72.0).transfer_receptance([150.0], 0.0, y)
    assert np.all(np.isfinite(wide))
    narrow = bem25d.halfspace(SOFT, element_length=0.25, width=60.0).transfer_receptance([150.0], 0.0, y)
    err = np.abs(db(wide, narrow))
    assert err.max() < 0.05, err


def test_default_mesh_meets_half_a_decibel_at_its_top_frequency():
    """The default rule (NODES_PER_WAVELENGTH at f_max) against the layered
    model at f_max = 40 Hz, 4 and 10 m, width of the scenario default for a
    10 m receiver (2 x (10 + 5) m): within 0.5 dB (the 6-node rule reads 1.2 dB
    high here)."""
    f_max = 40.0
    el = bem25d.max_element_length(SOFT.cs, f_max)
    assert bem25d.nodes_per_wavelength(el, SOFT.cs, f_max) == pytest.approx(bem25d.NODES_PER_WAVELENGTH)
    y = np.array([4.0, 10.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default mesh does not warn
        model = bem25d.halfspace(SOFT, element_length=el, width=30.0, f_max=f_max)
        u = model.transfer_receptance([f_max], 0.0, y)
    ref = ground("soft").transfer_receptance([f_max], 0.0, y)
    err = np.abs(db(u, ref))
    assert err.max() < 0.5, err


def test_coarse_mesh_warns_with_the_expected_error():
    # 1.0 m at 40 Hz: 6 nodes per 3 m shear wavelength, accepted (thesis rule) with a warning
    with pytest.warns(UserWarning, match=r"element_length = 1 m gives 6 nodes per shortest shear "
                                         r"wavelength .* about 1\.5 dB high") as rec:
        bem25d.halfspace(SOFT, element_length=1.0, width=30.0, f_max=40.0)
    assert len(rec) == 1
    with pytest.raises(ValueError, match="element_length"):
        bem25d.halfspace(SOFT, element_length=1.1, width=30.0, f_max=40.0)  # < 6 nodes
    # the table is monotonic and the default meets 0.5 dB with a margin
    n = np.array([4.0, 6.0, 7.0, 9.0, 11.0, 13.0, 14.0, 20.0])
    e = np.array([bem25d.expected_mesh_error_db(x) for x in n])
    assert np.all(np.diff(e) < 0)
    assert bem25d.expected_mesh_error_db(bem25d.NODES_PER_WAVELENGTH) < 0.4
    assert bem25d.expected_mesh_error_db(6.0) == pytest.approx(1.5)


BASE = """
[train]
preset = "test_3car"
speed = 13.9
[ground]
preset = "soft"
model = "bem25d"
{extra}
[receivers]
distances = [4.0, 10.0]
x = 80.0
[analysis]
fmax = 40.0
"""


def test_scenario_default_mesh_follows_the_rule_and_a_coarse_one_warns_once():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = sc.load_scenario(BASE.format(extra=""))
        g = sc.build(s, train=False).ground
    f_top = sc._bem_top_frequency(s.analysis)
    npw = bem25d.nodes_per_wavelength(g.mesh.element_lengths.max(), 120.0, f_top)
    assert bem25d.NODES_PER_WAVELENGTH <= npw < bem25d.NODES_PER_WAVELENGTH + 1.0
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        s = sc.load_scenario(BASE.format(extra="element_length = 0.8"))
        sc.build(s, train=False)
    msgs = [str(w.message) for w in rec if "nodes per shortest shear wavelength" in str(w.message)]
    assert len(msgs) == 1, msgs
    assert msgs[0].startswith("ground.element_length = 0.8 m gives 6.72 nodes per shortest shear wavelength")
    assert "dB high" in msgs[0]
