"""railvib: ground-borne vibration and noise from trains.

The hybrid method: a time-domain train/track simulation gives the forces under
the sleepers; a ground model gives the transfer mobilities from each sleeper to
a receiver; the two are combined in the frequency domain into the receiver's
vibration spectrum, compared with criteria in third-octave bands.

Conventions used throughout: SI units; harmonic time dependence
``exp(+1j * omega * t)`` (so a hysteretic loss factor eta enters as a complex
stiffness ``k (1 + 1j eta)`` and outgoing waves go as ``exp(-1j k x)``);
one-sided power spectral densities; decibels with an explicit reference.

Modules: :mod:`railvib.track`, :mod:`railvib.vehicle`, :mod:`railvib.contact`,
:mod:`railvib.roughness`, :mod:`railvib.spectra`, :mod:`railvib.presets`,
:mod:`railvib.ground`.
"""

from railvib._core import __version__
from railvib.errors import ConvergenceError, NonFiniteResultError, RailvibError, SingularMatrixError

__all__ = ["__version__", "RailvibError", "SingularMatrixError", "ConvergenceError",
           "NonFiniteResultError"]

_SUBMODULES = frozenset({
    "track", "vehicle", "contact", "roughness", "spectra", "presets", "ground", "timedomain",
    "hybrid", "criteria", "scenario", "report", "plots", "cli",
})


def __getattr__(name: str):
    # Import the physics modules on first use, so that `import railvib` stays
    # light and `railvib.track` etc. work without an explicit submodule import.
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f"railvib.{name}")
    raise AttributeError(f"module 'railvib' has no attribute {name!r}")
