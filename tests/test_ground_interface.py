"""The ground interface (railvib.ground.base.GroundModel) shared by every ground model:
``transfer_receptance`` (m/N) and ``transfer_mobility`` (m/s/N, 1j omega times it)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import numpy as np
import pytest

import railvib
from railvib import ground as gr
from railvib.ground import bem25d
from railvib.ground.base import GroundModel

try:
    from railvib import _core
    HAVE_BEM = hasattr(_core, "bem25d_solve")
except ImportError:  # pragma: no cover
    HAVE_BEM = False

F = np.array([5.0, 12.5, 31.5, 63.0])
X = np.array([0.0, 3.0, -2.0])
Y = np.array([6.0, 8.0, 10.0])


def _check_mobility(model, f=F, **options):
    """transfer_mobility against 1j omega transfer_receptance of the same model."""
    rec = model.transfer_receptance(f, X, Y, "zz", **options)
    mob = model.transfer_mobility(f, X, Y, "zz", **options)
    assert mob.shape == rec.shape == (f.size, X.size)
    np.testing.assert_allclose(mob, 1j * 2 * np.pi * f[:, None] * rec, rtol=1e-13, atol=0)
    # A mobility leads the displacement by 90 degrees: its real part is the
    # receptance's -omega Im H (a wrong sign or a missing 1j would not pass).
    np.testing.assert_allclose(mob.real, -2 * np.pi * f[:, None] * rec.imag, rtol=1e-13)


def test_layered_transfer_mobility_is_i_omega_receptance():
    _check_mobility(gr.ground("soft"))
    _check_mobility(gr.ground("two_layer"), load_radius=0.3)  # model options pass through


@pytest.mark.skipif(not HAVE_BEM, reason="railvib._core built without the 'bem' feature")
def test_bem25d_transfer_mobility_is_i_omega_receptance():
    model = bem25d.halfspace(gr.ground("stiff").layers[0], element_length=1.0, width=24.0, f_max=25.0)
    f = np.array([16.0, 25.0])
    rec = model.transfer_receptance(f, X, Y)
    # The solver info the receptance returns on request passes through unchanged.
    mob, info = model.transfer_mobility(f, X, Y, return_info=True)
    assert isinstance(info, dict) and "system_size" in info
    np.testing.assert_allclose(mob, 1j * 2 * np.pi * f[:, None] * rec, rtol=1e-13, atol=0)
    np.testing.assert_allclose(mob.real, -2 * np.pi * f[:, None] * rec.imag, rtol=1e-13)


def test_transfer_mobility_rejects_bad_frequencies():
    with pytest.raises(ValueError, match="f"):
        gr.ground("soft").transfer_mobility([-1.0], 0.0, 5.0)


def _railvib_classes():
    for mod in pkgutil.walk_packages(railvib.__path__, "railvib."):
        module = importlib.import_module(mod.name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__.startswith("railvib."):
                yield cls


def test_every_ground_model_offers_receptance_and_mobility():
    grounds = {cls for cls in _railvib_classes()
               if issubclass(cls, GroundModel) or hasattr(cls, "transfer_receptance")
               or hasattr(cls, "transfer_mobility")}
    concrete = {cls for cls in grounds if not inspect.isabstract(cls)}
    assert {gr.LayeredHalfspace, bem25d.Model} <= concrete
    for cls in grounds:
        assert issubclass(cls, GroundModel), f"{cls.__qualname__} is not a GroundModel"
        assert callable(cls.transfer_receptance) and callable(cls.transfer_mobility), cls
        # One definition of the mobility for every model: the interface's.
        assert cls.transfer_mobility is GroundModel.transfer_mobility, (
            f"{cls.__qualname__} redefines transfer_mobility")
