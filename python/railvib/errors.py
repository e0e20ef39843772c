"""Exceptions raised by railvib.

Bad input always raises the built-in :class:`ValueError` (with the parameter's
name, its value and the valid range in the message).  Numerical failures raise
a subclass of :class:`RailvibError`.  The classes raised by the Rust core are
defined there so that errors raised there and here are the same classes.
"""

from railvib._core import ConvergenceError, RailvibError, SingularMatrixError

__all__ = ["RailvibError", "SingularMatrixError", "ConvergenceError", "NonFiniteResultError"]


class NonFiniteResultError(RailvibError):
    """A computed result is infinite or NaN although every input was finite
    (e.g. spectra whose squares exceed the float64 range, about 1.8e308); the
    message says where (which frequencies, receivers or bands) and the likely cause."""
