"""The interface every ground model of railvib implements.

The coupling code of the hybrid method (track forces -> ground -> receiver)
uses only :meth:`GroundModel.transfer_receptance` (and
:meth:`GroundModel.transfer_mobility`, defined from it here for every model),
so the analytical layered
half-space (:class:`railvib.ground.LayeredHalfspace`) and the 2.5D
boundary-element solvers are interchangeable.

Conventions (the same everywhere in railvib)
--------------------------------------------
- SI units; harmonic time dependence ``exp(+1j * omega * t)``: a receptance
  ``H(f)`` means ``u(t) = Re[H F exp(1j omega t)]`` for a force
  ``Re[F exp(1j omega t)]``.  Outgoing waves go as ``exp(-1j k r)`` (cylindrical
  waves as the Hankel function of the second kind ``H_n^(2)(k r)``), with
  ``Im k < 0`` in damped media (hysteretic damping: complex moduli
  ``mu (1 + 1j eta)``).
- Axes: ``x`` along the track, ``y`` across it (horizontal), ``z`` vertical,
  positive DOWNWARDS into the ground.  A downward load is positive and gives a
  positive static vertical displacement, like the track's downward-positive
  displacement.  (With x along the track and z down, y points to the right of
  an observer looking in +x; only the sign of the mixed ``xy`` / ``yz``
  components depends on that choice.)
- Components are two-letter strings ``"<response><load>"``: the first letter is
  the displacement direction, the second the direction of the unit point
  load, each one of ``x``, ``y``, ``z``.  ``"zz"`` is the vertical
  displacement due to a vertical load, ``"xz"`` the along-track displacement
  due to a vertical load, ``"zx"`` the vertical displacement due to an
  along-track load, and so on.  Axisymmetric models additionally offer
  cylindrical components (``"rz"``, ``"zr"``, ``"rr"``, ``"tt"``, see
  :meth:`railvib.ground.LayeredHalfspace.surface_receptance`).
- A receptance is displacement / force in m/N (mobility = ``1j omega`` times
  receptance, in m/s/N).
"""

from __future__ import annotations

import abc

import numpy as np
from numpy.typing import ArrayLike

from railvib import _validate as v

__all__ = ["GroundModel", "CARTESIAN_COMPONENTS", "surface_points"]

#: The nine Cartesian components, "<response direction><load direction>".
CARTESIAN_COMPONENTS: tuple[str, ...] = (
    "xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz",
)


def surface_points(x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Validate receiver coordinates ``x``, ``y`` (m) and broadcast them to two flat arrays."""
    xa = v.array("x", x, ndim=None)
    ya = v.array("y", y, ndim=None)
    try:
        xb, yb = np.broadcast_arrays(np.ravel(xa), np.ravel(ya))
        return xb, yb
    except ValueError:
        v._fail("y", f"array of shape {ya.shape}", f"must broadcast with x of shape {xa.shape}")


class GroundModel(abc.ABC):
    """A ground model: transfer receptances from a surface point load.

    Subclasses implement :meth:`transfer_receptance`; :meth:`transfer_mobility`
    follows from it.  They may accept further keyword arguments (load size,
    numerical accuracy) with defaults.
    """

    @abc.abstractmethod
    def transfer_receptance(self, f: ArrayLike, x: ArrayLike, y: ArrayLike, component: str = "zz") -> np.ndarray:
        """Surface transfer receptance from a unit point load at the origin.

        Parameters
        ----------
        f : array_like (n_f,)
            Frequencies, Hz (> 0).
        x, y : array_like (n_points,)
            Receiver positions on the ground surface, m: ``x`` along the
            track from the load, ``y`` across it.  Broadcast against each other.
        component : str
            ``"<response><load>"`` with letters in ``x, y, z`` (z downward),
            e.g. ``"zz"`` (default), ``"xz"``, ``"zx"``.

        Returns
        -------
        ndarray, complex, shape (n_f, n_points)
            Displacement per unit force, m/N, time dependence exp(+i omega t).
        """

    def transfer_mobility(self, f: ArrayLike, x: ArrayLike, y: ArrayLike, component: str = "zz",
                          **options) -> np.ndarray:
        """Surface transfer mobility ``1j omega`` times :meth:`transfer_receptance`.

        The same arguments as :meth:`transfer_receptance`, including the
        model's own keyword ``options`` (passed on unchanged).

        Returns
        -------
        ndarray, complex, shape (n_f, n_points)
            Velocity per unit force, m/s/N, time dependence exp(+i omega t).
        """
        freq = v.frequencies("f", f)
        omega = 2.0 * np.pi * freq[:, None]
        out = self.transfer_receptance(freq, x, y, component, **options)
        if isinstance(out, tuple):  # (receptance, extras) when an option asks for extras
            return (1j * omega * out[0],) + out[1:]
        return 1j * omega * out

    @property
    def evaluates_in_parallel(self) -> bool:
        """True when :meth:`transfer_receptance` already uses every core (the
        Rust solvers); callers then evaluate it in one process rather than
        spreading blocks of frequencies over a process pool."""
        return False

    @property
    def slowest_wave_speed(self) -> float | None:
        """A lower bound of the phase speed of the waves the model carries, m/s.

        Used to choose frequency steps fine enough to follow the phase of
        transfer functions over distance (:func:`railvib.hybrid.ground_mobilities`).
        ``None`` when the model cannot tell; models should override it.
        """
        return None
