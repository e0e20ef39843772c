"""Spectral utilities: third-octave bands, band levels, decibels, PSD/CSD.

Conventions
-----------
- Power spectral densities are **one-sided** (defined for f >= 0 and containing
  all the power: the integral over 0..inf equals the mean square), in units^2/Hz.
- Third-octave bands are the IEC 61260-1 base-10 bands: exact mid-band
  frequencies ``f_m = 1000 * 10**(x / 10)`` Hz for integer ``x`` and band edges
  ``f_m * 10**(-1/20)`` and ``f_m * 10**(1/20)``.
- Decibels always take an explicit reference: ``level = 10 log10(power / ref^2)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from railvib import _validate as v

__all__ = [
    "ThirdOctaveBands",
    "third_octave_bands",
    "nominal_frequency",
    "band_power",
    "band_levels",
    "bands_without_frequencies",
    "db_power",
    "db_amplitude",
    "energy_sum_db",
    "from_db_power",
    "psd",
    "csd",
    "VELOCITY_REF",
    "VELOCITY_REF_5E8",
    "ACCELERATION_REF",
    "ROUGHNESS_REF",
    "FORCE_REF",
]

#: Velocity reference 1e-9 m/s (ISO 1683 / EN practice), m/s.
VELOCITY_REF = 1e-9
#: Velocity reference 5e-8 m/s (older UK / thesis practice), m/s.
VELOCITY_REF_5E8 = 5e-8
#: Acceleration reference 1e-6 m/s^2 (ISO 1683), m/s^2.
ACCELERATION_REF = 1e-6
#: Roughness reference 1 micrometre, m.
ROUGHNESS_REF = 1e-6
#: Force reference 1 N.
FORCE_REF = 1.0

_BAND_RATIO_EDGE = 10.0 ** (1.0 / 20.0)
_NOMINAL = np.array([1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0])


class ThirdOctaveBands(NamedTuple):
    """Third-octave bands: exact mid-band frequency and band edges, Hz."""

    centre: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def nominal(self) -> np.ndarray:
        """Nominal (rounded) mid-band frequencies as printed in IEC 61260-1, Hz."""
        return nominal_frequency(self.centre)

    @property
    def bandwidth(self) -> np.ndarray:
        """Band widths upper - lower, Hz."""
        return self.upper - self.lower


def third_octave_bands(fmin: float, fmax: float) -> ThirdOctaveBands:
    """The IEC 61260-1 base-10 third-octave bands whose nominal centres lie in [fmin, fmax].

    Parameters
    ----------
    fmin, fmax : float
        Lowest and highest band centre wanted, Hz (nominal values such as 1 and
        250 select those bands; 0 < fmin <= fmax).
    """
    fmin = v.positive("fmin", fmin)
    fmax = v.positive("fmax", fmax)
    if fmax < fmin:
        raise ValueError(f"fmax = {fmax!r}: must be >= fmin = {fmin!r}")
    # Band index x: f_m = 1000 * 10^(x/10).  Accept a centre within half a band of
    # the limit so that nominal values (e.g. 1.25 for 1.2589) select their band.
    x_lo = int(np.ceil(10.0 * np.log10(fmin / 1000.0) - 0.5 + 1e-9))
    x_hi = int(np.floor(10.0 * np.log10(fmax / 1000.0) + 0.5 - 1e-9))
    x = np.arange(x_lo, x_hi + 1)
    centre = 1000.0 * 10.0 ** (x / 10.0)
    # Keep only bands whose nominal centre really lies in [fmin, fmax].
    nominal = nominal_frequency(centre)
    keep = (nominal >= fmin * (1 - 1e-9)) & (nominal <= fmax * (1 + 1e-9))
    centre = centre[keep]
    if centre.size == 0:
        raise ValueError(f"fmin = {fmin!r}, fmax = {fmax!r}: no third-octave band centre in range")
    return ThirdOctaveBands(centre, centre / _BAND_RATIO_EDGE, centre * _BAND_RATIO_EDGE)


def nominal_frequency(centre: ArrayLike) -> np.ndarray:
    """Nominal third-octave frequencies (1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8 x 10^n), Hz."""
    centre = np.asarray(centre, dtype=float)
    decade = np.floor(np.log10(centre) + 1e-9)
    mantissa_index = np.rint(10.0 * (np.log10(centre) - decade)).astype(int)
    decade = decade + (mantissa_index // 10)
    return _NOMINAL[mantissa_index % 10] * 10.0 ** decade


def band_power(f: ArrayLike, psd_values: ArrayLike, bands: ThirdOctaveBands) -> np.ndarray:
    """Integrate a one-sided narrow-band PSD over each band (energy-conserving).

    The PSD is taken as piecewise linear between the given frequencies; its
    integral over each band is evaluated exactly for that interpolant, so bands
    that split a frequency bin get their share.  Each band is summed over its
    own segments (not as a difference of running totals), so a band whose
    power is many orders of magnitude below the total keeps full precision.

    Parameters
    ----------
    f : array (n_f,)
        Increasing frequencies, Hz (>= 0).
    psd_values : array (..., n_f)
        PSD, units^2/Hz, along the last axis.
    bands : ThirdOctaveBands

    Returns
    -------
    array (..., n_bands)
        Mean-square value in each band, units^2.  Bands (or parts of bands)
        outside [f[0], f[-1]] contribute nothing
        (:func:`bands_without_frequencies` finds the bands that hold no frequency).
    """
    f = v.array("f", f, non_negative_values=True)
    if f.size < 2 or np.any(np.diff(f) <= 0):
        raise ValueError("f: must be strictly increasing with at least 2 values")
    p = np.asarray(psd_values, dtype=float)
    if p.shape[-1] != f.size:
        raise ValueError(f"psd_values: last axis has {p.shape[-1]} values, f has {f.size}")
    if not np.all(np.isfinite(p)):
        raise ValueError("psd_values: must contain only finite values")
    segment = 0.5 * (p[..., 1:] + p[..., :-1]) * np.diff(f)
    lower = np.clip(np.asarray(bands.lower, dtype=float), f[0], f[-1])
    upper = np.clip(np.asarray(bands.upper, dtype=float), f[0], f[-1])
    # Segment holding each edge (f[i] <= x < f[i + 1]; the last segment for x = f[-1]).
    i_lo = np.clip(np.searchsorted(f, lower, side="right") - 1, 0, f.size - 2)
    i_hi = np.clip(np.searchsorted(f, upper, side="right") - 1, 0, f.size - 2)
    out = np.empty(p.shape[:-1] + (lower.size,))
    for k, (a, b, i, j) in enumerate(zip(lower, upper, i_lo, i_hi)):
        if i == j:
            out[..., k] = _partial_segment(f, p, i, a, b)
        else:
            out[..., k] = (_partial_segment(f, p, i, a, f[i + 1]) + np.sum(segment[..., i + 1:j], axis=-1)
                           + _partial_segment(f, p, j, f[j], b))
    return out


def _partial_segment(f: np.ndarray, p: np.ndarray, i: int, a: float, b: float) -> np.ndarray:
    """Integral of the linear interpolant of p on segment i (f[i]..f[i+1]) from a to b:
    the width times the value at the midpoint (no cancellation for p >= 0)."""
    t = (0.5 * (a + b) - f[i]) / (f[i + 1] - f[i])
    return (b - a) * ((1.0 - t) * p[..., i] + t * p[..., i + 1])


def bands_without_frequencies(f: ArrayLike, bands: ThirdOctaveBands) -> np.ndarray:
    """Indices of the bands that hold none of the (increasing) frequencies ``f``, Hz.

    :func:`band_power` gives such a band zero power (outside ``f[0]..f[-1]``,
    a level of -inf dB) or, between two frequencies, a share of the straight
    line joining them: no spectral line measures it.
    """
    f = np.asarray(f, dtype=float)
    first = np.searchsorted(f, bands.lower, side="left")
    past = np.searchsorted(f, bands.upper, side="right")
    return np.flatnonzero(past <= first)


def band_levels(
    f: ArrayLike, psd_values: ArrayLike, bands: ThirdOctaveBands, reference: float
) -> np.ndarray:
    """Band levels in dB re ``reference``: 10 log10(band mean square / reference^2)."""
    return db_power(band_power(f, psd_values, bands), reference)


def db_power(power: ArrayLike, reference: float) -> np.ndarray:
    """10 log10(power / reference^2) for a mean-square quantity; 0 power gives -inf."""
    reference = v.positive("reference", reference)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(np.asarray(power, dtype=float) / reference**2)


def db_amplitude(amplitude: ArrayLike, reference: float) -> np.ndarray:
    """20 log10(|amplitude| / reference) for an RMS or complex amplitude."""
    reference = v.positive("reference", reference)
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(amplitude) / reference)


def energy_sum_db(levels_db: ArrayLike, axis: int | None = -1) -> np.ndarray:
    """Energy (incoherent) sum of levels in dB: ``10 log10 sum_i 10^(L_i / 10)``.

    The sum runs over ``axis`` (the last by default; ``None`` sums all).  The
    result is in dB re the same reference as the inputs: a common reference
    ``ref`` factors out of the sum (``sum p_i / ref^2 = (sum p_i) / ref^2``), so
    the function needs none, and all levels must share one reference.  A level
    of -inf dB (zero power) adds nothing; an empty sum or one of -inf levels
    only gives -inf dB, not NaN and without a warning.  NaN stays NaN.
    """
    levels = np.asarray(levels_db, dtype=float)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(np.sum(10.0 ** (levels / 10.0), axis=axis))


def from_db_power(level: ArrayLike, reference: float) -> np.ndarray:
    """Mean square from a level: reference^2 * 10^(level / 10)."""
    reference = v.positive("reference", reference)
    return reference**2 * 10.0 ** (np.asarray(level, dtype=float) / 10.0)


def psd(x: ArrayLike, fs: float, nperseg: int | None = None, window: str = "hann"):
    """One-sided PSD of a real signal by Welch's method (scipy.signal.welch).

    Returns ``(f, Pxx)`` with f in Hz and Pxx in units^2/Hz; the integral of Pxx
    over f approximates the mean square of x.
    """
    x = v.array("x", x, ndim=None)
    fs = v.positive("fs", fs)
    if window == "hann" and nperseg is not None and nperseg == x.shape[-1]:
        return _one_segment_hann_psd(x, fs)
    from scipy import signal  # on use: its import takes 1.5-2 s
    return signal.welch(x, fs=fs, window=window, nperseg=nperseg, scaling="density", axis=-1)


def _one_segment_hann_psd(x: np.ndarray, fs: float):
    """``scipy.signal.welch`` of one segment (the whole record) with the periodic Hann
    window, mean removed, density scaling (its defaults), in numpy: a run's figures
    need no more of scipy.signal, whose import takes 1.5-2 s."""
    n = x.shape[-1]
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    spectrum = np.fft.rfft((x - x.mean(axis=-1, keepdims=True)) * window, axis=-1)
    p = (spectrum.real ** 2 + spectrum.imag ** 2) / (fs * np.sum(window ** 2))
    p[..., 1:n // 2 + (n % 2)] *= 2.0  # one-sided: all but DC and (n even) Nyquist
    return np.fft.rfftfreq(n, 1.0 / fs), p


def csd(x: ArrayLike, y: ArrayLike, fs: float, nperseg: int | None = None, window: str = "hann"):
    """One-sided cross-spectral density S_xy = E[conj(X) Y] (scipy.signal.csd).

    The first signal is conjugated, as in thesis eq. 2.28.  Returns ``(f, Pxy)``.
    """
    x = v.array("x", x, ndim=None)
    y = v.array("y", y, ndim=None)
    fs = v.positive("fs", fs)
    from scipy import signal  # on use: its import takes 1.5-2 s
    return signal.csd(x, y, fs=fs, window=window, nperseg=nperseg, scaling="density", axis=-1)
