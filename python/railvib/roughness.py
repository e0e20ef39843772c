"""Roughness: wheel and rail irregularity spectra, random profiles and rail joints.

A roughness spectrum is a table of **third-octave band levels over wavelength**
(dB re 1 um, :data:`railvib.spectra.ROUGHNESS_REF`), as rail and wheel roughness
is measured and specified (EN 15610, ISO 3095).  :class:`RoughnessSpectrum`
turns such a table into a continuous one-sided PSD, converts it to frequency at
a train speed, truncates it in wavelength, combines rail and wheel roughness and
synthesises reproducible random profiles along the track or around a wheel.

Conventions
-----------
- **Spatial frequency** ``n`` is in **cycles per metre**, ``n = 1 / wavelength``
  (not rad/m).  Every PSD of this module over space is one-sided in
  m^2/(cycle/m): its integral over ``n >= 0`` is the mean square of the
  roughness, m^2.  (A PSD in rad/m, as the ORE formula, converts by
  ``S_n(n) = 2 pi S_Omega(2 pi n)``.)
- At a train speed ``V`` (m/s) a wavelength ``lambda`` is passed at the
  frequency ``f = V / lambda = V n`` and the PSD over frequency is
  ``S_f(f) = S_n(f / V) / V`` in m^2/Hz (same mean square).
- Third-octave bands over wavelength are the IEC 61260-1 base-10 bands of the
  spatial frequency: exact centres ``n = 10**(j / 10)`` cycles/m (integer ``j``),
  edges ``n 10**(+-1/20)``; the band's wavelength is ``1 / n``.  Tables with
  nominal wavelengths (0.315 m, 3.15 cm, ...) are snapped to the exact centres.
- The profile is the vertical irregularity of the running surface, m, positive
  downwards (a dip), like every vertical displacement in railvib.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, cast

import numpy as np
from numpy.typing import ArrayLike

from railvib import _validate as v
from railvib import spectra

__all__ = [
    "RoughnessSpectrum",
    "RailJoint",
    "iso3095_limit",
    "ore_psd",
    "ore_spectrum",
    "from_psd",
    "from_table",
    "from_csv",
    "ORE_LEVELS",
    "ORE_OMEGA_C",
    "ORE_OMEGA_R",
]

#: Ratio of a third-octave band edge to its centre, 10^(1/20).
_EDGE = 10.0 ** (1.0 / 20.0)
#: Ratio of neighbouring band centres, 10^(1/10).
_STEP = 10.0 ** (1.0 / 10.0)
#: Largest relative distance (a quarter band) between a tabulated wavelength and
#: the exact band centre it is snapped to.
_SNAP = 10.0 ** (1.0 / 40.0)


# ---------------------------------------------------------------------------
# The spectrum
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RoughnessSpectrum:
    """A roughness spectrum given as third-octave band levels over wavelength.

    Parameters
    ----------
    wavelength : array (n_bands,)
        Band centre wavelengths, m (> 0, one value per band, any order).  They
        are snapped to the exact IEC 61260-1 base-10 centres ``10**(-j/10)`` m
        (a nominal 0.315 m becomes 0.3162 m, 0.04 m becomes 0.0398 m); a value
        more than a quarter band (5.9 %) from every exact centre, or two values
        in the same band, raise ValueError.  Stored sorted from the longest to
        the shortest wavelength (increasing spatial frequency).
    level : array (n_bands,)
        Band levels, dB re 1 um: ``10 log10(band mean square / (1e-6 m)^2)``.
    name : str
        A label for plots and reports.

    Notes
    -----
    **Continuous PSD.**  :meth:`psd_wavenumber` is a piecewise power law (linear
    in log-log) through knots at the band centres, continued with the end slopes
    to the outer edges of the first and last bands and zero outside; if the
    bands are not contiguous, each run of contiguous bands is treated so and the
    PSD is zero in the missing bands.  The knot values are solved for (a short
    fixed-point iteration) so that the integral of the PSD over every band
    equals that band's mean square exactly (to 1e-10 relative): band levels
    -> PSD -> band levels is an identity.
    """

    wavelength: np.ndarray
    level: np.ndarray
    name: str = ""
    _band_index: np.ndarray = field(init=False, repr=False)
    _knots: np.ndarray = field(init=False, repr=False)
    _pieces: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        wavelength = v.array("wavelength", self.wavelength, positive_values=True)
        level = v.array("level", self.level)
        if level.size != wavelength.size:
            raise ValueError(
                f"level = array of {level.size} values: must have as many values as "
                f"wavelength ({wavelength.size})"
            )
        if not isinstance(self.name, str):
            raise ValueError(f"name = {self.name!r}: must be a string")
        j_float = -10.0 * np.log10(wavelength)
        j = np.rint(j_float).astype(int)
        off = np.abs(j_float - j) / 10.0  # decades off the exact centre
        if np.any(off > math.log10(_SNAP) + 1e-12):
            bad = wavelength[off > math.log10(_SNAP) + 1e-12]
            raise ValueError(
                f"wavelength = {np.array2string(bad, precision=5)}: not a third-octave "
                "band centre (must lie within a quarter band, 5.9 %, of an IEC 61260-1 "
                "base-10 centre 10**(-j/10) m)"
            )
        order = np.argsort(j)
        j = j[order]
        level = level[order]
        if np.any(np.diff(j) == 0):
            dup = 10.0 ** (-j[:-1][np.diff(j) == 0] / 10.0)
            raise ValueError(
                f"wavelength: two values fall in the same third-octave band "
                f"(centre {np.array2string(dup, precision=5)} m); give one level per band"
            )
        exact = 10.0 ** (-j / 10.0)
        for arr in (exact, level, j):
            arr.setflags(write=False)
        object.__setattr__(self, "wavelength", exact)
        object.__setattr__(self, "level", level)
        object.__setattr__(self, "_band_index", j)
        knots = _solve_knots(j, spectra.from_db_power(level, spectra.ROUGHNESS_REF))
        knots.setflags(write=False)
        object.__setattr__(self, "_knots", knots)
        object.__setattr__(self, "_pieces", _build_pieces(j, knots))

    # -- band views ---------------------------------------------------------

    @property
    def spatial_frequency(self) -> np.ndarray:
        """Band centre spatial frequencies 1 / wavelength, cycles/m (increasing)."""
        return 1.0 / self.wavelength

    @property
    def nominal_wavelength(self) -> np.ndarray:
        """Nominal (rounded) band wavelengths as printed in tables (0.315, 0.04 ...), m."""
        return spectra.nominal_frequency(self.wavelength)

    @property
    def bands(self) -> spectra.ThirdOctaveBands:
        """The bands over spatial frequency (centre, lower, upper edges), cycles/m."""
        n = self.spatial_frequency
        return spectra.ThirdOctaveBands(n, n / _EDGE, n * _EDGE)

    @property
    def band_mean_square(self) -> np.ndarray:
        """Mean square of the roughness in each band, m^2."""
        return spectra.from_db_power(self.level, spectra.ROUGHNESS_REF)

    # -- PSD ------------------------------------------------------------------

    def psd_wavenumber(self, spatial_frequency: ArrayLike, extrapolate: bool = False) -> np.ndarray:
        """One-sided PSD of the roughness over spatial frequency, m^2/(cycle/m).

        Parameters
        ----------
        spatial_frequency : array_like
            Spatial frequency n = 1 / wavelength, **cycles per metre** (>= 0).
        extrapolate : bool
            False (default): zero outside the band range (below the lower edge
            of the longest-wavelength band and above the upper edge of the
            shortest).  True: continue the end power laws beyond them.

        Returns
        -------
        array, same shape as ``spatial_frequency``.
        """
        n = v.array("spatial_frequency", spatial_frequency, ndim=None, non_negative_values=True)
        return _evaluate_pieces(self._pieces, n, extrapolate)

    def psd_frequency(self, f: ArrayLike, speed: float, extrapolate: bool = False) -> np.ndarray:
        """One-sided PSD of the roughness over time frequency at a train speed, m^2/Hz.

        ``S_f(f) = S_n(f / speed) / speed``, so that the integral over f equals
        the integral over n (the mean square).

        Parameters
        ----------
        f : array_like
            Frequencies, Hz (>= 0).
        speed : float
            Train speed, m/s (> 0).
        extrapolate : bool
            As in :meth:`psd_wavenumber`.
        """
        f = v.array("f", f, ndim=None, non_negative_values=True)
        speed = v.positive("speed", speed)
        return self.psd_wavenumber(f / speed, extrapolate=extrapolate) / speed

    def mean_square(self, min_wavelength: float | None = None,
                    max_wavelength: float | None = None) -> float:
        """Integral of the PSD between two wavelengths (default: all), m^2."""
        n_lo, n_hi = 0.0, math.inf
        if max_wavelength is not None:
            n_lo = 1.0 / v.positive("max_wavelength", max_wavelength)
        if min_wavelength is not None:
            n_hi = 1.0 / v.positive("min_wavelength", min_wavelength)
        if n_hi < n_lo:
            raise ValueError(f"min_wavelength = {min_wavelength!r}: must be <= "
                             f"max_wavelength = {max_wavelength!r}")
        return float(self.integral(n_lo, n_hi))

    def rms(self) -> float:
        """Root mean square of the roughness over the whole spectrum, m."""
        return math.sqrt(self.mean_square())

    def integral(self, lower: ArrayLike, upper: ArrayLike) -> np.ndarray:
        """Integral of :meth:`psd_wavenumber` from ``lower`` to ``upper`` cycles/m, m^2.

        Exact for the piecewise power law (no quadrature).  ``lower`` and
        ``upper`` broadcast; ``upper`` may be ``inf``.
        """
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        if np.any(np.isnan(lower)) or np.any(lower < 0):
            raise ValueError("lower: must be >= 0 and not NaN")
        if np.any(np.isnan(upper)) or np.any(upper < lower):
            raise ValueError("upper: must be >= lower and not NaN")
        return _cumulative(self._pieces, upper) - _cumulative(self._pieces, lower)

    def band_levels_frequency(self, speed: float, fmin: float, fmax: float):
        """Band levels in third-octave **frequency** bands at a train speed.

        Parameters
        ----------
        speed : float
            Train speed, m/s (> 0).
        fmin, fmax : float
            Lowest and highest nominal band centre, Hz
            (:func:`railvib.spectra.third_octave_bands`).

        Returns
        -------
        (ThirdOctaveBands, ndarray)
            The frequency bands and the roughness level in each, dB re 1 um
            (``-inf`` in a band that lies wholly outside the spectrum).  The
            band mean square is the exact integral of the PSD over
            ``[f_lower / speed, f_upper / speed]`` cycles/m.
        """
        speed = v.positive("speed", speed)
        bands = spectra.third_octave_bands(fmin, fmax)
        power = self.integral(bands.lower / speed, bands.upper / speed)
        return bands, spectra.db_power(power, spectra.ROUGHNESS_REF)

    # -- derived spectra -------------------------------------------------------

    def truncate(self, min_wavelength: float | None = None,
                 max_wavelength: float | None = None) -> "RoughnessSpectrum":
        """A new spectrum keeping only the bands with ``min <= wavelength <= max``.

        Limits compare with the *nominal* band wavelength, so
        ``truncate(min_wavelength=0.04)`` keeps the 4 cm band (exact centre
        0.0398 m) and drops 3.15 cm and shorter, as in thesis fig. 3.32.
        """
        nominal = self.nominal_wavelength
        keep = np.ones(nominal.size, dtype=bool)
        if min_wavelength is not None:
            keep &= nominal >= v.positive("min_wavelength", min_wavelength) * (1 - 1e-9)
        if max_wavelength is not None:
            keep &= nominal <= v.positive("max_wavelength", max_wavelength) * (1 + 1e-9)
        if not np.any(keep):
            raise ValueError(
                f"min_wavelength = {min_wavelength!r}, max_wavelength = {max_wavelength!r}: "
                f"no band of '{self.name}' ({nominal.min():g}-{nominal.max():g} m) is left"
            )
        return RoughnessSpectrum(self.wavelength[keep], self.level[keep], self.name)

    def shifted(self, delta_db: float, name: str | None = None) -> "RoughnessSpectrum":
        """The same spectrum with every level raised by ``delta_db`` dB."""
        delta_db = v.finite("delta_db", delta_db)
        return RoughnessSpectrum(self.wavelength, self.level + delta_db,
                                 self.name if name is None else name)

    def combine(self, other: "RoughnessSpectrum", name: str | None = None) -> "RoughnessSpectrum":
        """Energy sum of two incoherent roughnesses (rail + wheel): 10 log10(sum 10^(L/10)).

        The result is defined on the union of the two band sets.  Both spectra
        live on the same exact base-10 band grid, so equal bands add directly
        and no level interpolation is needed; in a band covered by only one
        spectrum the other contributes nothing (each spectrum is zero outside
        its band range, consistently with :meth:`psd_wavenumber`).
        """
        if not isinstance(other, RoughnessSpectrum):
            raise ValueError(f"other = {other!r}: must be a RoughnessSpectrum")
        j = np.union1d(self._band_index, other._band_index)
        power = np.zeros(j.size)
        for spec in (self, other):
            power[np.searchsorted(j, spec._band_index)] += spec.band_mean_square
        if name is None:
            name = " + ".join(s for s in (self.name, other.name) if s)
        return RoughnessSpectrum(10.0 ** (-j / 10.0),
                                 spectra.db_power(power, spectra.ROUGHNESS_REF), name)

    def __add__(self, other: "RoughnessSpectrum") -> "RoughnessSpectrum":
        if not isinstance(other, RoughnessSpectrum):
            return NotImplemented
        return self.combine(other)

    # -- synthesis -------------------------------------------------------------

    def synthesise(self, length: float, spacing: float, seed,
                   random_amplitudes: bool = False, period: float | None = None):
        """A reproducible random roughness profile along the track.

        Spectral representation on the harmonics ``n_k = k / period``
        (k = 1 .. N/2 - 1) of a periodic profile of ``period`` (default: the
        profile length rounded to whole samples)::

            r(x) = sum_k a_k cos(2 pi n_k x + phi_k)

        where ``a_k^2 / 2`` is the exact integral of the PSD over the harmonic's
        cell ``n_k +- 1 / (2 period)`` (so ``a_k ~ sqrt(2 S_n(n_k) / period)``
        and the harmonics carry the whole mean square of the spectrum between
        ``1 / (2 period)`` and the Nyquist spatial frequency), and phases ``phi_k``
        uniform on [0, 2 pi) (``random_amplitudes=False``, the default:
        deterministic amplitudes, so the profile's mean square over one period is
        exactly that sum);
        with ``random_amplitudes=True`` the Fourier coefficients are complex
        Gaussian (Rayleigh amplitudes, a true Gaussian process whose mean
        square scatters about the same value).  Evaluated by an inverse real
        FFT; ``numpy.random.default_rng(seed)`` makes it bit-reproducible.

        Parameters
        ----------
        length : float
            Length of track covered, m (> 0).
        spacing : float
            Sample spacing, m; must be at most half the shortest wavelength in
            the spectrum (its upper band edge), otherwise short-wavelength
            roughness would be lost and ValueError is raised.
        seed : int or numpy.random.SeedSequence
            Seed of the random generator.
        random_amplitudes : bool
            See above.
        period : float, optional
            Period of the underlying harmonic series, m (>= length).  A longer
            period gives a finer harmonic grid (better-resolved long
            wavelengths); the returned piece ``[0, length)`` is then not
            periodic.

        Returns
        -------
        x : ndarray (n,)
            Positions 0, spacing, ..., m (n = round(length / spacing)).
        profile : ndarray (n,)
            Roughness, m, positive downwards.
        """
        length = v.positive("length", length)
        spacing = self._check_spacing(spacing)
        n_points = int(round(length / spacing))
        if n_points < 4:
            raise ValueError(f"length = {length!r}: must cover at least 4 samples "
                             f"of spacing {spacing!r}")
        n_period = n_points
        if period is not None:
            period = v.positive("period", period)
            n_period = int(round(period / spacing))
            if n_period < n_points:
                raise ValueError(f"period = {period!r}: must be >= length = {length!r}")
        profile = self._harmonic_series(n_period, n_period * spacing, seed, random_amplitudes)
        x = np.arange(n_points) * spacing
        return x, profile[:n_points]

    def synthesise_periodic(self, circumference: float, n_points: int, seed,
                            random_amplitudes: bool = False):
        """A reproducible random roughness profile around a wheel (periodic).

        Same representation as :meth:`synthesise` with ``period =
        circumference``: only harmonics of 1 / circumference are present, so the
        profile repeats exactly every turn and ``profile[0]`` follows
        ``profile[-1]`` smoothly.  Wavelengths longer than the circumference
        cannot exist on a wheel and are dropped (k >= 1).

        Parameters
        ----------
        circumference : float
            Wheel circumference 2 pi R, m (> 0).
        n_points : int
            Samples per turn (>= 4); the spacing circumference / n_points must
            be at most half the shortest wavelength of the spectrum.
        seed, random_amplitudes
            As in :meth:`synthesise`.

        Returns
        -------
        s : ndarray (n_points,)
            Arc length 0 .. circumference (exclusive), m; the angle is
            ``2 pi s / circumference``.
        profile : ndarray (n_points,)
            Roughness, m, positive towards the wheel centre (a dip), so it adds
            to the rail roughness in the contact.
        """
        circumference = v.positive("circumference", circumference)
        n_points = v.positive_int("n_points", n_points)
        if n_points < 4:
            raise ValueError(f"n_points = {n_points!r}: must be >= 4")
        self._check_spacing(circumference / n_points, name="circumference / n_points")
        profile = self._harmonic_series(n_points, circumference, seed, random_amplitudes)
        return np.arange(n_points) * (circumference / n_points), profile

    def _check_spacing(self, spacing, name: str = "spacing") -> float:
        spacing = v.positive(name, spacing)
        shortest = self.wavelength.min() / _EDGE  # upper band edge in spatial frequency
        if spacing > 0.5 * shortest:
            raise ValueError(
                f"{name} = {spacing!r}: must be <= {0.5 * shortest:.4g} m, half the shortest "
                f"wavelength of '{self.name}' ({shortest:.4g} m, upper edge of its last band)"
            )
        return spacing

    def _harmonic_series(self, n_samples: int, period: float, seed, random_amplitudes: bool):
        rng = np.random.default_rng(seed)
        k = np.arange(n_samples // 2 + 1)
        n_k = k / period
        # Mean square carried by harmonic k: the exact PSD integral over its
        # cell [n_k - dn/2, n_k + dn/2] (dn = 1 / period), so that no energy is
        # lost or doubled however coarse the harmonic grid is.
        half = 0.5 / period
        power = self.integral(np.maximum(n_k - half, 0.0), n_k + half)
        power[0] = 0.0
        if n_samples % 2 == 0:
            power[-1] = 0.0  # the Nyquist harmonic has no phase freedom
        if random_amplitudes:
            gauss = rng.standard_normal((2, k.size))
            coeff = (gauss[0] + 1j * gauss[1]) / math.sqrt(2.0)
        else:
            coeff = np.exp(1j * rng.uniform(0.0, 2.0 * math.pi, k.size))
        # r(x) = sum a_k cos(2 pi k x / P + phi_k) with a_k = sqrt(2 power_k):
        # irfft(c)[m] = (1/N) [c_0 + 2 Re sum_k c_k exp(2 pi i k m / N)]
        spectrum = 0.5 * n_samples * np.sqrt(2.0 * power) * coeff
        return np.fft.irfft(spectrum, n=n_samples)

    def __repr__(self) -> str:
        nom = self.nominal_wavelength
        return (f"RoughnessSpectrum(name={self.name!r}, {nom.size} bands, "
                f"{nom.max():g}-{nom.min():g} m, levels {self.level.min():.1f} to "
                f"{self.level.max():.1f} dB re 1 um)")


# ---------------------------------------------------------------------------
# Piecewise power-law PSD through the band centres
# ---------------------------------------------------------------------------


def _runs(j: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [a, b) of runs of consecutive band indices."""
    breaks = np.flatnonzero(np.diff(j) != 1) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [j.size]])
    return list(zip(starts.tolist(), ends.tolist()))


def _slopes(j: np.ndarray, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Log-log slopes below and above each knot (end slopes continued; 0 for a lone band)."""
    lo = np.zeros(j.size)
    hi = np.zeros(j.size)
    for a, b in _runs(j):
        if b - a < 2:
            continue
        seg = np.log(knots[a + 1:b] / knots[a:b - 1]) / math.log(_STEP)
        hi[a:b - 1] = seg
        hi[b - 1] = seg[-1]
        lo[a + 1:b] = seg
        lo[a] = seg[0]
    return lo, hi


def _power_law_integral(p_ref, n_ref, slope, t_lo, t_hi):
    """Integral of p_ref (n / n_ref)^slope dn from n_ref t_lo to n_ref t_hi."""
    e = slope + 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        general = (t_hi ** e - t_lo ** e) / e
    log_case = np.log(t_hi / t_lo)
    return p_ref * n_ref * np.where(np.abs(e) < 1e-12, log_case, general)


def _band_integrals(j: np.ndarray, knots: np.ndarray) -> np.ndarray:
    n = 10.0 ** (j / 10.0)
    lo, hi = _slopes(j, knots)
    return (_power_law_integral(knots, n, lo, 1.0 / _EDGE, 1.0)
            + _power_law_integral(knots, n, hi, 1.0, _EDGE))


def _solve_knots(j: np.ndarray, mean_square: np.ndarray) -> np.ndarray:
    """Knot PSD values whose band integrals equal the band mean squares."""
    n = 10.0 ** (j / 10.0)
    knots = mean_square / (n * (_EDGE - 1.0 / _EDGE))  # flat-band first guess
    for _ in range(500):
        ratio = mean_square / _band_integrals(j, knots)
        knots = knots * ratio
        if np.max(np.abs(ratio - 1.0)) < 1e-13:
            break
    err = np.max(np.abs(_band_integrals(j, knots) / mean_square - 1.0))
    if not err < 1e-10:  # pragma: no cover - guards a pathological table
        from railvib.errors import ConvergenceError

        raise ConvergenceError(
            f"roughness PSD knots did not converge (band integral error {err:.2e}); "
            "the table has level jumps too large for a smooth log-log interpolation"
        )
    return knots


def _build_pieces(j: np.ndarray, knots: np.ndarray):
    """Pieces (start, end, p_ref, n_ref, slope) of the PSD in increasing n, and flags."""
    n = 10.0 ** (j / 10.0)
    lo, hi = _slopes(j, knots)
    start = np.concatenate([n / _EDGE, n])
    end = np.concatenate([n, n * _EDGE])
    slope = np.concatenate([lo, hi])
    order = np.argsort(start, kind="stable")
    start, end, slope = start[order], end[order], slope[order]
    p_ref = np.concatenate([knots, knots])[order]
    n_ref = np.concatenate([n, n])[order]
    # Join the pieces of neighbouring bands exactly (n_i E and n_{i+1} / E differ
    # by rounding; a point in between must not fall into a gap).
    touching = np.abs(start[1:] - end[:-1]) <= 1e-12 * end[:-1]
    start[1:][touching] = end[:-1][touching]
    seg = _power_law_integral(p_ref, n_ref, slope, start / n_ref, end / n_ref)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return start, end, p_ref, n_ref, slope, cum


def _evaluate_pieces(pieces, n: np.ndarray, extrapolate: bool) -> np.ndarray:
    start, end, p_ref, n_ref, slope, _ = pieces
    i = np.clip(np.searchsorted(start, n, side="right") - 1, 0, start.size - 1)
    inside = (n >= start[i]) & (n <= end[i])
    if extrapolate:
        inside |= (n < start[0]) | (n > end[-1])
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        value = p_ref[i] * (n / n_ref[i]) ** slope[i]
    return np.where(inside & (n > 0), value, 0.0)


def _cumulative(pieces, n: np.ndarray) -> np.ndarray:
    """Integral of the (non-extrapolated) PSD from 0 to n."""
    start, end, p_ref, n_ref, slope, cum = pieces
    n = np.asarray(n, dtype=float)
    i = np.clip(np.searchsorted(start, n, side="right") - 1, 0, start.size - 1)
    top = np.clip(n, start[i], end[i])
    partial = _power_law_integral(p_ref[i], n_ref[i], slope[i], start[i] / n_ref[i], top / n_ref[i])
    return np.where(n < start[0], 0.0, cum[i] + partial)


# ---------------------------------------------------------------------------
# Built-in and user spectra
# ---------------------------------------------------------------------------

#: ISO 3095:2013 Figure 2 / EN 15610:2009 Annex B.9.2 (the "2007 TSI limit"):
#: nominal band wavelength (m) and rail roughness limit (dB re 1 um).
_ISO3095_WAVELENGTH = (
    0.40, 0.315, 0.25, 0.20, 0.16, 0.125, 0.10, 0.08, 0.063, 0.05, 0.04,
    0.0315, 0.025, 0.02, 0.016, 0.0125, 0.01, 0.008, 0.0063, 0.005, 0.004, 0.00315,
)
_ISO3095_LEVEL = (
    17.1, 15.0, 13.0, 11.0, 9.0, 7.0, 4.9, 2.9, 0.9, -1.1, -3.2,
    -5.0, -5.6, -6.2, -6.8, -7.4, -8.0, -8.6, -9.2, -9.8, -10.4, -11.0,
)


def iso3095_limit() -> RoughnessSpectrum:
    """The ISO 3095:2013 upper limit of rail roughness for the reference track.

    22 third-octave bands from 40 cm to 0.315 cm wavelength, dB re 1 um:
    17.1 dB at 40 cm falling about 2 dB per band to -3.2 dB at 4 cm, then
    0.6 dB per band to -11.0 dB at 0.315 cm.

    Source: ISO 3095:2013 (Railway applications - Acoustics - Measurement of
    noise emitted by railbound vehicles), Figure 2, the level printed beside
    each point; the same curve is listed numerically in EN 15610:2009 Annex
    B.9.2 as the "2007 TSI limit" (the TSI Noise reference-track limit).  The
    values were taken from the transcription of both printings in the
    open-source *phonometry* library (jmrplens/phonometry,
    ``tests/reference_data/rolling_stock_noise.py``), which checks the two
    printings against each other; the standard itself was not available here.
    """
    return RoughnessSpectrum(np.array(_ISO3095_WAVELENGTH), np.array(_ISO3095_LEVEL),
                             "ISO 3095:2013 rail roughness limit")


#: ORE B176 vertical-profile irregularity levels A, m rad ("low" / "high" level).
ORE_LEVELS = {"low": 4.032e-7, "high": 1.080e-6}
#: ORE B176 cut-off spatial frequency Omega_c, rad/m.
ORE_OMEGA_C = 0.8246
#: ORE B176 lower cut-off Omega_r, rad/m.
ORE_OMEGA_R = 0.0206


def ore_psd(omega: ArrayLike, level: str | float = "low", two_sided: bool = False) -> np.ndarray:
    """ORE B176 vertical track irregularity PSD over angular spatial frequency.

    ``S(Omega) = A Omega_c^2 / ((Omega^2 + Omega_r^2) (Omega^2 + Omega_c^2))``
    with ``Omega`` in rad/m, ``Omega_c = 0.8246`` rad/m, ``Omega_r = 0.0206``
    rad/m and ``A = 4.032e-7`` m rad (low level of irregularity) or
    ``1.080e-6`` m rad (high level).

    Parameters
    ----------
    omega : array_like
        Angular spatial frequency Omega = 2 pi / wavelength, **rad/m** (>= 0).
    level : "low", "high" or float
        Irregularity level, or the coefficient A itself (m rad, > 0).
    two_sided : bool
        The formula is taken as **one-sided** by default (integral over
        Omega >= 0 = variance), the reading under which the usual
        harmonic-superposition synthesis (amplitudes sqrt(2 S(Omega_k)
        dOmega)) reproduces it.  Sources that define it as two-sided (variance
        = integral over -inf..inf) describe a roughness with twice that mean
        square: pass ``two_sided=True`` to get the one-sided equivalent 2 S.

    Returns
    -------
    ndarray
        One-sided PSD, m^2/(rad/m).

    Notes
    -----
    Constants as used in the literature on the ORE B176 / "German"
    high-speed track spectra (ORE Question B176, RP1, 1989; e.g. the railway
    dynamics codes of Zhai and co-workers and of train-bridge interaction
    studies, which quote the same A, Omega_c, Omega_r); the ORE report itself was
    not available here.  Convert to cycles/m with ``S_n(n) = 2 pi S(2 pi n)``.
    """
    omega = v.array("omega", omega, ndim=None, non_negative_values=True)
    a = _ore_coefficient(level)
    s = a * ORE_OMEGA_C**2 / ((omega**2 + ORE_OMEGA_R**2) * (omega**2 + ORE_OMEGA_C**2))
    return 2.0 * s if two_sided else s


def _ore_coefficient(level) -> float:
    if isinstance(level, str):
        return ORE_LEVELS[v.one_of("level", level, tuple(ORE_LEVELS))]
    return v.positive("level", level)


def from_psd(psd: Callable[[np.ndarray], np.ndarray], min_wavelength: float,
             max_wavelength: float, name: str = "", points_per_band: int = 64) -> RoughnessSpectrum:
    """Third-octave spectrum from a PSD function of spatial frequency (band integration).

    Parameters
    ----------
    psd : callable
        ``psd(n)`` -> one-sided PSD in m^2/(cycle/m) for spatial frequencies
        ``n`` in cycles/m (vectorised).
    min_wavelength, max_wavelength : float
        Nominal wavelengths of the shortest and longest bands kept, m.
    name : str
    points_per_band : int
        Gauss-Legendre points per band (default 64: exact to rounding for
        smooth PSDs).

    Returns
    -------
    RoughnessSpectrum
        Band levels ``10 log10(integral of psd over the band / (1 um)^2)``.
    """
    min_wavelength = v.positive("min_wavelength", min_wavelength)
    max_wavelength = v.positive("max_wavelength", max_wavelength)
    if max_wavelength < min_wavelength:
        raise ValueError(
            f"max_wavelength = {max_wavelength!r}: must be >= min_wavelength = {min_wavelength!r}"
        )
    points_per_band = v.positive_int("points_per_band", points_per_band)
    # Select bands by their nominal wavelength (the nominal series of the
    # wavelength, 0.315 m ..., not that of 1/wavelength).
    j = np.arange(math.floor(-10.0 * math.log10(max_wavelength)) - 1,
                  math.ceil(-10.0 * math.log10(min_wavelength)) + 2)
    nominal = spectra.nominal_frequency(10.0 ** (-j / 10.0))
    j = j[(nominal >= min_wavelength * (1 - 1e-9)) & (nominal <= max_wavelength * (1 + 1e-9))]
    if j.size == 0:
        raise ValueError(
            f"min_wavelength = {min_wavelength!r}, max_wavelength = {max_wavelength!r}: "
            "no band in range"
        )
    centre = 10.0 ** (j / 10.0)
    lower, upper = centre / _EDGE, centre * _EDGE
    t, w = np.polynomial.legendre.leggauss(points_per_band)
    nodes = 0.5 * (upper - lower)[:, None] * t[None, :] + 0.5 * (upper + lower)[:, None]
    values = np.asarray(psd(nodes), dtype=float)
    if values.shape != nodes.shape or not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError("psd: must return finite, non-negative values "
                         "of the same shape as its input")
    power = 0.5 * (upper - lower) * (values @ w)
    if np.any(power <= 0):
        raise ValueError("psd: integrates to zero in some band; the level would be -inf")
    return RoughnessSpectrum(1.0 / centre, spectra.db_power(power, spectra.ROUGHNESS_REF), name)


def ore_spectrum(level: str | float = "low", min_wavelength: float = 0.04,
                 max_wavelength: float = 25.0, two_sided: bool = False) -> RoughnessSpectrum:
    """The ORE B176 vertical irregularity PSD (:func:`ore_psd`) as third-octave band levels.

    Default range 25 m to 4 cm: from the long track-geometry wavelengths down
    to the truncation the thesis uses (4 cm at 13.9 m/s is about 350 Hz, the top
    of the ground-borne range; thesis ch. 3.2.1).  Below about 1 m wavelength
    the formula is an extrapolation of a track-geometry spectrum (its
    ``Omega^-4`` tail), as in the thesis' use of "the ORE standards" for
    roughness; use :func:`iso3095_limit` or measured data for short wavelengths.

    Parameters
    ----------
    level : "low", "high" or float
        See :func:`ore_psd`.
    min_wavelength, max_wavelength : float
        Nominal wavelengths of the shortest and longest bands, m.
    two_sided : bool
        See :func:`ore_psd`.
    """
    a = _ore_coefficient(level)
    label = level if isinstance(level, str) else f"A={a:g} m rad"

    def psd_cycles(n):
        return 2.0 * math.pi * ore_psd(2.0 * math.pi * n, a, two_sided=two_sided)

    return from_psd(psd_cycles, min_wavelength, max_wavelength, name=f"ORE B176 ({label})")


def from_table(wavelength: ArrayLike, level: ArrayLike, name: str = "") -> RoughnessSpectrum:
    """A user table of third-octave band levels (wavelength m, level dB re 1 um)."""
    # RoughnessSpectrum.__post_init__ validates both and converts them to arrays
    return RoughnessSpectrum(cast(np.ndarray, wavelength), cast(np.ndarray, level), name)


def from_csv(path, name: str | None = None) -> RoughnessSpectrum:
    """Read a spectrum from a CSV file with columns wavelength (m), level (dB re 1 um).

    Comma-, semicolon- or whitespace-separated; blank lines, lines starting
    with ``#`` and a header line (whose first field is not a number) are
    skipped.  The name defaults to the file's stem.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path = {str(path)!r}: no such file")
    wavelength: list[float] = []
    level: list[float] = []
    with path.open(newline="") as fh:
        for line_no, line in enumerate(fh, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            if "," in text or ";" in text:
                fields = next(csv.reader([text.replace(";", ",")]))
            else:
                fields = text.split()
            fields = [f.strip() for f in fields if f.strip()]
            try:
                values = [float(f) for f in fields[:2]]
            except ValueError:
                if not wavelength:
                    continue  # header line
                raise ValueError(f"path = {str(path)!r}: line {line_no} is not "
                                 f"two numbers: {text!r}")
            if len(values) < 2:
                raise ValueError(f"path = {str(path)!r}: line {line_no} has fewer than two columns")
            wavelength.append(values[0])
            level.append(values[1])
    if not wavelength:
        raise ValueError(f"path = {str(path)!r}: no data rows")
    return RoughnessSpectrum(np.array(wavelength), np.array(level),
                             path.stem if name is None else name)


# ---------------------------------------------------------------------------
# Rail joint
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RailJoint:
    """A rail joint: geometric dip of the running surface, and the rail gap.

    Parameters
    ----------
    position : float
        Position of the joint (rail-end gap centre) along the track, m.
    gap : float
        Gap between the rail ends, m (default 3 mm; >= 0).  Only carried for
        the structural model (rail discontinuity bridged by the fishplate,
        :class:`railvib.timedomain.JointClamp`): a 3 mm gap is much shorter
        than the contact patch and wheel, so it adds nothing to the geometric
        profile here.
    dip_depth : float
        Depth of the dip at the joint, m (>= 0).  Default 2 mm.
    dip_length : float
        Total length of the dip, centred on the joint, m (> 0).  Default 1 m.
    shape : "cosine" or "angled"
        ``"cosine"`` (default): a smooth raised-cosine dip
        ``d(x) = dip_depth/2 (1 + cos(2 pi (x - position) / dip_length))`` for
        ``|x - position| <= dip_length/2``, zero outside (continuous with a
        continuous slope).  ``"angled"``: the classical dipped joint, two
        straight drooping rail ends meeting at the joint,
        ``d(x) = dip_depth (1 - 2 |x - position| / dip_length)``, whose slope
        changes by the total dip angle ``4 dip_depth / dip_length`` rad at the
        joint.

    Notes
    -----
    The defaults (2 mm over 1 m) are a moderate dip of worn jointed track;
    depths of about 1-5 mm over 0.3-1 m are the usual range.  They are an
    assumption, not a value from the thesis, which does not give its joint
    geometry numerically.  The profile is positive downwards (a dip), the sign
    of the roughness in railvib, and adds to the rail roughness.
    """

    position: float
    gap: float = 0.003
    dip_depth: float = 0.002
    dip_length: float = 1.0
    shape: str = "cosine"

    def __post_init__(self) -> None:
        v.finite("position", self.position)
        v.non_negative("gap", self.gap)
        v.non_negative("dip_depth", self.dip_depth)
        v.positive("dip_length", self.dip_length)
        v.one_of("shape", self.shape, ("cosine", "angled"))

    @property
    def dip_angle(self) -> float:
        """Total change of slope across the joint for the angled shape, rad (0 for cosine)."""
        return 4.0 * self.dip_depth / self.dip_length if self.shape == "angled" else 0.0

    def profile(self, x: ArrayLike) -> np.ndarray:
        """Vertical geometric irregularity of the joint at positions x, m (positive = dip)."""
        x = v.array("x", x, ndim=None)
        u = (x - self.position) / self.dip_length  # -1/2 .. 1/2 over the dip
        inside = np.abs(u) <= 0.5
        if self.shape == "cosine":
            d = 0.5 * self.dip_depth * (1.0 + np.cos(2.0 * math.pi * u))
        else:
            d = self.dip_depth * (1.0 - 2.0 * np.abs(u))
        return np.where(inside, d, 0.0)

    def slope(self, x: ArrayLike) -> np.ndarray:
        """Slope d(profile)/dx at positions x, 1 (for the angled shape, 0 exactly at the joint)."""
        x = v.array("x", x, ndim=None)
        u = (x - self.position) / self.dip_length
        inside = np.abs(u) <= 0.5
        if self.shape == "cosine":
            s = -math.pi * self.dip_depth / self.dip_length * np.sin(2.0 * math.pi * u)
        else:
            s = -2.0 * self.dip_depth / self.dip_length * np.sign(u)
        return np.where(inside, s, 0.0)
