"""Hybrid coupling kernels: sleeper forces x ground mobilities -> receiver spectra (thesis ch. 2.3).

The receiver velocity due to N sleeper forces is (thesis eq. 2.24)

    v_r(omega) = sum_i Y_ri(omega) F_i(omega),

and its PSD is (eq. 2.26) ``S_ww = Y^H S_FF Y`` with the force cross-spectral
matrix ``S_ij = F_i^* F_j / T`` (eq. 2.28, first index conjugated).

Conventions used here (and how they relate to the thesis)
---------------------------------------------------------
- Fourier transform (eq. 2.27) ``F(omega) = int f(t) exp(-1j omega t) dt``,
  approximated by ``dt * rfft(f)[k]`` on the grid ``f_k = k / (n_fft dt)`` (time
  origin at the first sample), consistent with the project's ``exp(+1j omega t)``.
- **One-sided scaling of the spectra** (default ``sided="one"`` in
  :func:`force_spectra`): ``F_k = sqrt(w_k) * dt * rfft(f)[k]`` with ``w_k = 2``
  for ``0 < f_k < f_Nyquist`` and ``w_k = 1`` at DC and (even n_fft) at the
  Nyquist bin.  Then the thesis formula ``S_ij = conj(F_i) F_j / T`` (eq. 2.28,
  first index conjugated) is the **one-sided** cross-PSD, and
  ``sum_k S_ii,k df = (1/T) sum_n f_i[n]^2 dt`` exactly (discrete Parseval): the
  mean square over the duration T.  Eq. 2.28 with the plain transform (no
  sqrt(2)) is the two-sided density; ``sided="two"`` gives that literally.
  Because the factor sits in F, any frequency band ``F[:, k0:k1]`` can be used
  on its own.
- ``Y`` multiplies ``F`` **unconjugated** (``v = sum Y F``); then
  ``Y^H S_FF Y = sum_ij conj(Y_i) conj(F_i) F_j Y_j / T = |sum_i Y_i F_i|^2 / T``
  exactly, i.e. the thesis' eq. 2.26 with eq. 2.28 *is* the rank-1 form (no
  conjugation slip).  With the other common convention ``S_ij = F_i F_j^*`` one
  would need ``Y^T S_FF conj(Y)`` instead.
- ``T`` is the averaging duration the caller chooses, normally the simulated
  record length ``n_time * dt`` (:func:`record_duration`; zero padding adds no
  energy, so the mean square refers to T, not to the padded length).  The thesis
  normalises levels to the passage time t_v = train length / speed by adding
  ``10 log10(T / t_v)`` (:func:`passage_time_correction_db`).

Shapes: forces ``(n_sleepers, n_time)``; spectra ``F`` ``(n_sleepers, n_f)``;
mobilities ``Y`` ``(n_sleepers, n_f)`` for one receiver or
``(n_receivers, n_sleepers, n_f)``; cross-spectral matrices ``(n_f, N, N)``.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
import scipy.fft as sfft

from railvib import _validate as v
from railvib import spectra

__all__ = [
    "record_duration",
    "force_spectra",
    "one_sided_weights",
    "cross_spectral_matrix",
    "averaged_cross_spectral_matrix",
    "replicate_sleeper_forces",
    "copied_record_duration",
    "receiver_spectrum",
    "receiver_psd",
    "receiver_velocity",
    "velocity_from_spectrum",
    "band_velocity_levels",
    "band_acceleration_levels",
    "require_band_frequencies",
    "acceleration_psd",
    "passage_time",
    "passage_time_correction_db",
    "receiver_response",
    "ReceiverResponse",
    "ground_mobilities",
    "ground_frequency_grid",
    "GroundCache",
]


def _uniform_time(time) -> tuple[np.ndarray, float]:
    t = v.array("time", time)
    if t.size < 2:
        raise ValueError("time: need at least 2 samples")
    d = np.diff(t)
    dt = float(d.mean())
    if np.any(d <= 0) or np.ptp(d) > 1e-6 * abs(dt):
        raise ValueError(f"time: must be increasing and uniformly spaced (dt from {d.min()!r} to {d.max()!r} s)")
    return t, dt


def record_duration(time: ArrayLike) -> float:
    """Duration T = n_time * dt of a uniformly sampled record, s (the T of eq. 2.28)."""
    t, dt = _uniform_time(time)
    return t.size * dt


def force_spectra(time: ArrayLike, forces: ArrayLike, n_fft: int | None = None, sided: str = "one",
                  workers: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Complex spectra of real sleeper-force histories (thesis eq. 2.27), zero-padded.

    Parameters
    ----------
    time : array (n_time,)
        Uniform sample times, s.
    forces : array (n_sleepers, n_time) or (n_time,)
        Force histories, N (positive downwards, project convention).
    n_fft : int, optional
        FFT length >= n_time (zero padding refines the frequency grid and
        protects :func:`receiver_velocity` against wrap-around).  Default: the
        next power of two >= n_time.
    sided : ``"one"`` (default) or ``"two"``
        ``"one"``: ``F = sqrt(w_k) dt rfft(forces, n_fft)`` so that
        ``conj(F_i) F_j / T`` is the one-sided cross-PSD (module docstring);
        ``"two"``: ``F = dt rfft(forces, n_fft)``, the plain transform of eq. 2.27.
    workers : int, optional
        Threads of ``scipy.fft.rfft`` (default: the machine's cores).

    Returns
    -------
    f : array (n_fft // 2 + 1,)
        Frequencies, Hz, spacing ``df = 1 / (n_fft dt)``.
    F : array (n_sleepers, n_f) complex
        Spectra, N/Hz (x sqrt(2) inside the band for ``sided="one"``), phase
        referenced to ``time[0]``; stored frequency-major (a transposed view
        of an (n_f, n_sleepers) array).
    """
    t, dt = _uniform_time(time)
    x = v.array("forces", forces, ndim=None)
    if x.ndim not in (1, 2):
        raise ValueError(f"forces: array of shape {x.shape}: must be (n_time,) or (n_sleepers, n_time)")
    if x.shape[-1] != t.size:
        raise ValueError(f"forces: last axis has {x.shape[-1]} samples, time has {t.size}")
    if n_fft is None:
        n_fft = 1 << int(np.ceil(np.log2(t.size)))
    n_fft = v.positive_int("n_fft", n_fft)
    if n_fft < t.size:
        raise ValueError(f"n_fft = {n_fft!r}: must be >= n_time = {t.size}")
    v.one_of("sided", sided, ("one", "two"))
    f = np.fft.rfftfreq(n_fft, dt)
    # Frequency-major in memory (the sleepers contiguous for each frequency,
    # as receiver_spectrum reads them), at the cost of the plain transform.
    workers = (os.cpu_count() or 1) if workers is None else v.positive_int("workers", workers)
    F = sfft.rfft(x.T, n_fft, axis=0, workers=workers).T if x.ndim == 2 else sfft.rfft(x, n_fft, workers=workers)
    scale = dt * (np.sqrt(one_sided_weights(f.size, n_fft)) if sided == "one" else 1.0)
    F *= scale
    return f, F


#: Largest number of copies on either side accepted by :func:`replicate_sleeper_forces`.
MAX_FORCE_COPIES = 100


def _copies(name: str, value) -> int:
    try:
        ok = not isinstance(value, bool) and int(value) == value and 0 <= value <= MAX_FORCE_COPIES
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{name} = {value!r}: must be an integer from 0 to {MAX_FORCE_COPIES}")
    return int(value)


def replicate_sleeper_forces(time: ArrayLike, forces: ArrayLike, sleeper_x: ArrayLike, speed: float,
                             copies_after: int = 1, copies_before: int = 0, block=None):
    """A longer pass-by from copies of a block of sleeper forces (thesis ch. 2.3.1).

    A train at constant ``speed`` loads a sleeper a distance L further along
    the track (in +x, the direction of travel) L / speed later.  On a uniform
    track the forces under a block of ``n`` consecutive sleepers (spacing d,
    L = n d) can therefore be copied, each copy shifted by L along the track and
    by L / speed in time, to build the forces of a longer track than was
    simulated, at no extra time-domain cost.  The copies repeat the block's
    roughness and joint excitation too (a periodic track).

    Parameters
    ----------
    time : array (n_time,)
        Uniform sample times, s.
    forces : array (n_sleepers, n_time)
        Sleeper force histories, N.
    sleeper_x : array (n_sleepers,)
        Sleeper positions, m.
    speed : float
        Train speed, m/s (> 0).
    copies_after, copies_before : int
        Copies placed after the block (larger x, later) and before it
        (smaller x, earlier), 0 .. ``MAX_FORCE_COPIES``.
    block : boolean mask, index array or slice, optional
        The sleepers copied: consecutive and evenly spaced, away from the rail
        ends and from the start of the run (e.g. ``PassBy.valid_sleepers``,
        whose forces start and end unloaded).  Default: all.

    Returns
    -------
    time : array (n_time_new,)
        The same dt, starting ``ceil(copies_before L / (speed dt))`` samples
        before the input's first sample and ending
        ``ceil(copies_after L / (speed dt))`` samples after its last.
    forces : array ((1 + copies_before + copies_after) n, n_time_new)
        The block and its copies, zero before and after the input record.
    sleeper_x : array ((1 + copies_before + copies_after) n,)
        Increasing positions, the block at its own place.

    The delays are applied exactly in the frequency domain, ``F e^{-j omega
    tau}`` (the project's transform, eq. 2.27), so a delay that is not a whole
    number of time steps is the band-limited interpolation of the block's
    history; a whole number of steps gives the plain shift.
    """
    t, dt = _uniform_time(time)
    x = v.array("forces", forces, ndim=2)
    xs = v.array("sleeper_x", sleeper_x)
    if x.shape != (xs.size, t.size):
        raise ValueError(f"forces: shape {x.shape} must be (n_sleepers, n_time) = ({xs.size}, {t.size})")
    speed = v.positive("speed", speed)
    after = _copies("copies_after", copies_after)
    before = _copies("copies_before", copies_before)
    index, length = _copy_block(xs, block)
    xb = xs[index]
    delay = length / speed  # s between one copy and the next
    n_copies = 1 + before + after
    # Whole samples before and after the record, so that the block itself
    # keeps its simulated samples (a whole-step shift).
    n_before, n_after = _copy_samples(before, after, delay, dt)
    n_new = t.size + n_before + n_after
    fb = x[index]
    if n_copies == 1:
        return t.copy(), fb.copy(), xb.copy()
    n_fft = 1 << int(np.ceil(np.log2(n_new)))  # room for every shift, no wrap-around
    w = 2.0 * np.pi * np.fft.rfftfreq(n_fft, dt)
    spectrum = sfft.rfft(fb, n_fft, axis=-1)
    out = np.empty((n_copies * index.size, n_new))
    for k in range(n_copies):  # copy k: (k - before) block lengths along, as many delays later
        shift = n_before * dt + (k - before) * delay  # >= 0, s after the new record's start
        shifted = sfft.irfft(spectrum * np.exp(-1j * w * shift), n_fft, axis=-1)
        out[k * index.size:(k + 1) * index.size] = shifted[:, :n_new]
    positions = np.concatenate([xb + (k - before) * length for k in range(n_copies)])
    new_time = t[0] + dt * (np.arange(n_new) - n_before)
    return new_time, out, positions


def _copy_samples(before: int, after: int, delay: float, dt: float) -> tuple[int, int]:
    """Whole time steps that copies add before and after a record (copies ``delay`` s apart)."""
    return int(np.ceil(before * delay / dt - 1e-9)), int(np.ceil(after * delay / dt - 1e-9))


def _copy_block(xs: np.ndarray, block) -> tuple[np.ndarray, float]:
    """Indices of the copied block (validated: consecutive, evenly spaced) and its length, m."""
    if block is not None and not isinstance(block, slice):
        block = np.asarray(block)
        if block.dtype == bool and block.shape != xs.shape:
            raise ValueError(f"block: boolean mask of shape {block.shape}, sleeper_x has {xs.size} sleepers")
        if block.dtype != bool and (block.dtype.kind not in "iu" or block.ndim != 1 or
                                    np.any((block < 0) | (block >= xs.size))):
            raise ValueError(f"block: must be a boolean mask, a slice or sleeper indices 0..{xs.size - 1}")
    index = np.arange(xs.size)[slice(None) if block is None else block]
    if index.size < 1 or np.any(np.diff(index) != 1):
        raise ValueError(f"block: selects {index.size} sleepers; must be one run of consecutive sleepers")
    xb = xs[index]
    if index.size > 1:
        gaps = np.diff(xb)
        if np.any(gaps <= 0) or np.ptp(gaps) > 1e-6 * gaps.mean():
            raise ValueError(f"sleeper_x: the block's spacing varies from {gaps.min()!r} to "
                             f"{gaps.max()!r} m; copies need evenly spaced sleepers")
        spacing = float(gaps.mean())
    elif xs.size > 1:
        spacing = float(np.min(np.abs(np.diff(xs))))
    else:
        raise ValueError("sleeper_x: one sleeper gives no block length; give at least two sleepers")
    return index, spacing * index.size


def _passby_block(passby):
    """The block that force copies copy: the pass-by's ``valid_sleepers`` (None,
    all sleepers, when it has no such attribute); an error when none is valid."""
    valid = getattr(passby, "valid_sleepers", None)
    if valid is not None and not np.any(valid):
        raise ValueError("force_copies: the pass-by has no valid sleepers to copy (every sleeper is "
                         "too near a rail end or the start); simulate a longer track")
    return None if valid is None else np.asarray(valid, dtype=bool)


def copied_record_duration(passby, speed: float, force_copies_before: int = 0,
                           force_copies_after: int = 0) -> float:
    """Record length T, s, of the forces :func:`receiver_response` couples for
    these force copies, before any zero padding (the simulated record when both are 0)."""
    t, dt = _uniform_time(passby.time)
    before = _copies("force_copies_before", force_copies_before)
    after = _copies("force_copies_after", force_copies_after)
    if not (before or after):
        return t.size * dt
    speed = v.positive("speed", speed)
    _, length = _copy_block(v.array("passby.sleeper_positions", passby.sleeper_positions), _passby_block(passby))
    return (t.size + sum(_copy_samples(before, after, length / speed, dt))) * dt


def one_sided_weights(n_f: int, n_fft: int | None = None) -> np.ndarray:
    """Weights w_k that make conj(F) F / T one-sided: 1 at DC, 2 inside, and 1 at
    the Nyquist bin when the FFT length is even (``n_fft = 2 (n_f - 1)``, the
    default assumption; pass ``n_fft`` for odd lengths)."""
    n_f = v.positive_int("n_f", n_f)
    if n_fft is None:
        n_fft = 2 * (n_f - 1)
    n_fft = v.positive_int("n_fft", n_fft)
    if n_fft // 2 + 1 != n_f:
        raise ValueError(f"n_fft = {n_fft!r}: inconsistent with n_f = {n_f} (need n_fft // 2 + 1 == n_f)")
    w = np.full(n_f, 2.0)
    w[0] = 1.0
    if n_fft % 2 == 0 and n_f > 1:
        w[-1] = 1.0
    return w


def _spectra_array(name: str, value, ndim_min: int = 2, ndim: int | None = None) -> np.ndarray:
    """A non-empty real or complex numeric array (no copy for float64 / complex128).

    Finiteness is checked on the (much smaller) results, where any NaN/inf
    input element shows up, to avoid an extra pass over Y
    (:func:`_finite_result` then names the input)."""
    if value is None:
        v._fail(name, value, "must be an array of spectra, not None")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        v._fail(name, f"{type(value).__name__} ({exc})", "must be a rectangular numeric array")
    if a.dtype.kind == "O":
        try:
            a = a.astype(complex)
        except (TypeError, ValueError):
            v._fail(name, f"array of shape {a.shape} and dtype object",
                    "must hold only real or complex numbers")
    if a.dtype.kind not in "iufc":
        v._fail(name, f"array of shape {a.shape} and dtype {a.dtype}",
                "must be a real or complex numeric array")
    if a.dtype.kind != "c":
        a = np.asarray(a, dtype=float)
    if ndim is not None and a.ndim != ndim:
        v._fail(name, f"array of shape {a.shape}", f"must be {ndim}-dimensional")
    if a.ndim < ndim_min:
        v._fail(name, f"array of shape {a.shape}", f"needs at least {ndim_min} dimensions")
    if a.size == 0:
        v._fail(name, f"array of shape {a.shape}", "must not be empty")
    return a


def _averaging_time(T) -> float:
    """The averaging duration T, s: finite, > 0 and a normal float64 (a subnormal
    T, e.g. 5e-324, turns any PSD into overflow)."""
    T = v.positive("T", T)
    if T < sys.float_info.min:
        v._fail("T", T, f"must be a normal float64 >= {sys.float_info.min!r} s (the averaging duration)")
    return T


#: How many indices an error message lists before "...".
_LISTED = 5


def _listed(items) -> str:
    items = list(items)
    more = ", ..." if len(items) > _LISTED else ""
    return ", ".join(str(i) for i in items[:_LISTED]) + more


def _require_finite(name: str, a: np.ndarray) -> None:
    """ValueError naming ``name`` and where it holds NaN or inf."""
    bad = ~np.isfinite(a)
    if bad.any():
        n_bad = int(bad.sum())
        where = [tuple(int(i) for i in idx) for idx in np.argwhere(bad)[:_LISTED]]
        more = ", ..." if n_bad > _LISTED else ""
        raise ValueError(f"{name}: must contain only finite values; {n_bad} of {a.size} are NaN or inf, "
                         f"at index {', '.join(map(str, where))}{more}")


def _finite_result(result: np.ndarray, where: str, *, inputs=(), axis: int = -1,
                   axis_name: str = "frequency", rows: str = "receivers", cause=None) -> np.ndarray:
    """``result`` unchanged if it is all finite; otherwise an error saying where it is not.

    A NaN or inf input among ``inputs`` (``(name, array)`` pairs, checked only
    now) is bad input: ValueError naming it.  With finite inputs the
    computation itself overflowed: :class:`railvib.errors.NonFiniteResultError`
    listing the bad indices along ``axis`` (``axis_name``: frequencies or time
    samples) and, for results with more axes, the bad ``rows`` (receivers,
    sleeper pairs), plus ``cause()`` (a callable, evaluated only on failure).
    """
    bad = ~np.isfinite(result)
    if not bad.any():
        return result
    for name, a in inputs:
        if a is not None:
            _require_finite(name, a)
    b = np.moveaxis(bad, axis, -1)
    b2 = b.reshape(-1, b.shape[-1])
    along = np.flatnonzero(b2.any(axis=0))
    msg = (f"{where}: infinite or NaN at {along.size} of {b.shape[-1]} {axis_name} indices "
           f"({_listed(along.tolist())})")
    if b.ndim > 1:
        lead = np.flatnonzero(b2.any(axis=1))
        names = (lead.tolist() if b.ndim == 2 else
                 [tuple(int(i) for i in idx) for idx in zip(*np.unravel_index(lead, b.shape[:-1]))])
        msg += f", {rows} {_listed(names)}"
    from railvib.errors import NonFiniteResultError

    raise NonFiniteResultError(msg + (f"; {cause()}" if cause else ""))


def _overflow_cause(F=None, Y=None, T=None, S=None):
    """Why a coupling result overflowed: the sizes involved and the likely cause."""
    def largest(a):
        with np.errstate(invalid="ignore"):
            return float(np.max(np.abs(a)))

    def cause() -> str:
        sizes = [f"largest |F| = {largest(F):.3g} N/Hz" if F is not None else "",
                 f"largest |S_FF| = {largest(S):.3g} N^2/Hz" if S is not None else "",
                 f"largest |Y| = {largest(Y):.3g} m/s/N" if Y is not None else "",
                 f"T = {T!r} s" if T is not None else ""]
        return (", ".join(s for s in sizes if s) + ": the products or squares of the spectra exceed the "
                f"float64 range (about {sys.float_info.max:.3g}); forces this large are not physical "
                "(check their units and scale) or T is too short")
    return cause


def cross_spectral_matrix(F: ArrayLike, T: float) -> np.ndarray:
    """Force cross-spectral matrix S_FF (thesis eqs. 2.28-2.29), first index conjugated.

    ``S[k, i, j] = conj(F[i, k]) F[j, k] / T``, N^2/Hz: one-sided when F comes
    from ``force_spectra(..., sided="one")`` (default), two-sided for
    ``sided="two"``.  Hermitian in (i, j), rank one per frequency.  Memory
    n_f * N^2 complex: for long records slice a band ``F[:, k0:k1]`` or use
    :func:`receiver_psd`, which builds it in frequency chunks.

    Parameters
    ----------
    F : array (n_sleepers, n_f) complex
        Force spectra from :func:`force_spectra`.
    T : float
        Record duration, s (a normal float64 > 0).

    Raises :class:`railvib.errors.NonFiniteResultError` when an entry exceeds
    the float64 range (forces of order 1e150 N/Hz and more).
    """
    F = _spectra_array("F", F, ndim=2)
    T = _averaging_time(T)
    with np.errstate(over="ignore", invalid="ignore"):
        S = _outer_products(F) / T
    return _finite_result(S, "cross_spectral_matrix", inputs=[("F", F)], axis=0,
                          rows="sleeper pairs (i, j)", cause=_overflow_cause(F=F, T=T))


def _outer_products(F: np.ndarray) -> np.ndarray:
    """conj(F_i) F_j per frequency, (n_f, N, N), from F (N, n_f)."""
    Ft = np.moveaxis(F, -1, 0)  # (n_f, N)
    return np.conj(Ft)[:, :, None] * Ft[:, None, :]


def averaged_cross_spectral_matrix(forces: ArrayLike, fs: float, nperseg: int | None = None,
                                   noverlap: int | None = None, window="hann",
                                   detrend: str | bool = "constant") -> tuple[np.ndarray, np.ndarray]:
    """Averaged (Welch) one-sided force cross-spectral matrix, scipy.signal.csd scaling.

    ``S[k, i, j]`` equals ``scipy.signal.csd(forces[i], forces[j], fs, window,
    nperseg, noverlap, detrend=detrend, scaling="density")[1][k]`` (first signal
    conjugated, as eq. 2.28), averaged over segments and, when ``forces`` has a
    leading realisation axis, over realisations too.

    Parameters
    ----------
    forces : array (n_sleepers, n_time) or (n_realisations, n_sleepers, n_time)
        Force histories, N.
    fs : float
        Sample rate, Hz.
    nperseg, noverlap, window, detrend
        As in :func:`scipy.signal.csd` (defaults: 256 samples or the record
        length if shorter, 50 % overlap, Hann, constant detrend).

    Returns
    -------
    f : array (n_f,), Hz
    S : array (n_f, N, N) complex, N^2/Hz
    """
    x = v.array("forces", forces, ndim=None)
    if x.ndim == 2:
        x = x[None]
    if x.ndim != 3:
        raise ValueError(f"forces: array of shape {x.shape}: must be (N, n_time) or (n_realisations, N, n_time)")
    fs = v.positive("fs", fs)
    n_time = x.shape[-1]
    if nperseg is None:
        nperseg = min(256, n_time)
    nperseg = v.positive_int("nperseg", nperseg)
    if nperseg > n_time:
        raise ValueError(f"nperseg = {nperseg!r}: must be <= n_time = {n_time}")
    if noverlap is None:
        noverlap = nperseg // 2
    if not (0 <= int(noverlap) < nperseg):
        raise ValueError(f"noverlap = {noverlap!r}: must be in [0, nperseg)")
    from scipy import signal

    win = signal.get_window(window, nperseg) if not isinstance(window, np.ndarray) else np.asarray(window, float)
    if win.shape != (nperseg,):
        raise ValueError(f"window: length {win.size} != nperseg = {nperseg}")
    step = nperseg - int(noverlap)
    n_seg = (n_time - nperseg) // step + 1
    starts = np.arange(n_seg) * step
    seg = np.stack([x[..., s:s + nperseg] for s in starts], axis=1)  # (R, n_seg, N, nperseg)
    if detrend == "constant":
        seg = seg - seg.mean(axis=-1, keepdims=True)
    elif detrend == "linear":
        seg = signal.detrend(seg, axis=-1, type="linear")
    elif detrend not in (False, None):
        raise ValueError(f"detrend = {detrend!r}: must be 'constant', 'linear' or False")
    X = sfft.rfft(seg * win, axis=-1)  # (R, n_seg, N, n_f)
    X = X.reshape(-1, X.shape[-2], X.shape[-1])
    scale = 1.0 / (fs * np.sum(win**2))
    S = np.einsum("mik,mjk->kij", np.conj(X), X, optimize=True) * (scale / X.shape[0])
    S *= one_sided_weights(S.shape[0], nperseg)[:, None, None]
    return np.fft.rfftfreq(nperseg, 1.0 / fs), S


def receiver_spectrum(F: ArrayLike, Y: ArrayLike, workers: int | None = None) -> np.ndarray:
    """Receiver velocity spectrum ``V = sum_i Y_i F_i`` (thesis eq. 2.24), m/s/Hz
    (times sqrt(w_k) for one-sided F).

    ``F`` (N, n_f); ``Y`` (..., N, n_f) (e.g. (n_receivers, N, n_f)); returns (..., n_f).
    Large problems are split into frequency chunks summed on ``workers``
    threads (default: the machine's cores; numpy releases the GIL), with the
    same arithmetic per frequency as one call.

    The sum is bound by reading ``Y`` from memory, and how fast depends on its
    layout.  Mobilities stored frequency-major (the sleepers contiguous for
    each frequency, as :func:`ground_mobilities` returns them) are summed as
    one matrix-vector product ``Y(f) F(f)`` per frequency over all receivers
    (BLAS); sleeper-major arrays (the sleepers' spectra contiguous) by an
    element-wise sum over the sleepers.  Same numbers to rounding.
    """
    F = _spectra_array("F", F, ndim=2)
    Y = _spectra_array("Y", Y)
    if Y.shape[-2:] != F.shape:
        raise ValueError(f"Y: trailing shape {Y.shape[-2:]} must equal F's shape {F.shape} (n_sleepers, n_f)")
    workers = (os.cpu_count() or 1) if workers is None else v.positive_int("workers", workers)
    with np.errstate(over="ignore", invalid="ignore"):
        V = _rank1_sum(F, Y, workers)
    return _finite_result(V, "receiver_spectrum: V = sum_i Y_i F_i", inputs=[("F", F), ("Y", Y)],
                          cause=_overflow_cause(F=F, Y=Y))


def _rank1_sum(F: np.ndarray, Y: np.ndarray, workers: int) -> np.ndarray:
    """sum_i Y_i F_i (the body of :func:`receiver_spectrum`, inputs validated)."""
    n_s, n_f = F.shape
    lead = Y.shape[:-2]
    # (n_f, R, N) view of Y: matrix-vector products need the sleepers at unit stride.
    Yr = Y.reshape((-1, n_s, n_f)) if Y.ndim != 3 else Y
    Yk = np.transpose(Yr, (2, 0, 1))
    dtype = np.result_type(Y, F)
    frequency_major = n_s > 1 and Yk.dtype == dtype and Yk.strides[-1] == Yk.itemsize
    if not frequency_major and (workers == 1 or Y.size < 1 << 20):
        return np.einsum("...if,if->...f", Y, F)
    out = np.empty((Yr.shape[0], n_f), dtype=dtype)
    chunk = max(1024, -(-n_f // (4 * workers)))

    def one_chunk(start: int) -> None:
        sl = slice(start, min(start + chunk, n_f))
        with np.errstate(over="ignore", invalid="ignore"):  # checked by the caller
            one_block(sl)

    def one_block(sl: slice) -> None:
        if frequency_major:
            Fk = np.ascontiguousarray(F[:, sl].T, dtype=dtype)  # (n_chunk, N)
            out[:, sl] = np.matmul(Yk[sl], Fk[:, :, None])[..., 0].T
        else:
            out[:, sl] = np.einsum("rif,if->rf", Yr[..., sl], F[:, sl])

    if workers == 1:
        for start in range(0, n_f, chunk):
            one_chunk(start)
    else:
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(one_chunk, range(0, n_f, chunk)))
    return out.reshape(lead + (n_f,))


def receiver_psd(F: ArrayLike, Y: ArrayLike, T: float | None = None, method: str = "rank1", *,
                 S_FF: ArrayLike | None = None, chunk: int = 32, workers: int | None = None) -> np.ndarray:
    """Receiver velocity PSD ``S_ww = Y^H S_FF Y`` (thesis eq. 2.26), (m/s)^2/Hz.

    Parameters
    ----------
    F : array (N, n_f) complex or None
        Force spectra (:func:`force_spectra`; one-sided scaling gives a one-sided
        PSD).  May be None when ``S_FF`` is given.
    Y : array (N, n_f) or (n_receivers, N, n_f) complex
        Transfer mobilities sleeper -> receiver, m/s/N, on the same frequency grid
        (``Y`` is not conjugated: v = sum_i Y_i F_i).  Stored frequency-major
        (as :func:`ground_mobilities` returns them) they are summed fastest;
        see :func:`receiver_spectrum`.
    T : float
        Record duration, s (not needed with ``S_FF``).
    method : ``"rank1"`` (default) or ``"full"``
        ``"rank1"``: ``|sum_i F_i Y_i|^2 / T``, exact for a single realisation
        (S_FF = conj(F) F^T / T has rank one), O(N n_f).
        ``"full"``: ``sum_ij conj(Y_i) S_ij Y_j`` with the N x N matrix, O(N^2 n_f);
        S_FF is built from F in frequency chunks of ``chunk`` bins, or taken from ``S_FF``.
    S_FF : array (n_f, N, N), optional
        A precomputed (e.g. averaged, :func:`averaged_cross_spectral_matrix`)
        cross-spectral matrix with the same sidedness as wanted; needs ``method="full"``.
    workers : int, optional
        Threads of the rank-1 sum (:func:`receiver_spectrum`).

    Returns
    -------
    array (n_f,) or (n_receivers, n_f), real.
    """
    v.one_of("method", method, ("rank1", "full"))
    Y = _spectra_array("Y", Y)
    if S_FF is not None:
        S = _spectra_array("S_FF", S_FF, ndim=3)
        if S.shape[-1] != S.shape[-2] or S.shape[0] != Y.shape[-1] or S.shape[-1] != Y.shape[-2]:
            raise ValueError(f"S_FF: shape {S.shape} must be (n_f, N, N) = ({Y.shape[-1]}, {Y.shape[-2]}, "
                             f"{Y.shape[-2]}) to match Y {Y.shape}")
        if method == "rank1":
            raise ValueError("method = 'rank1': not available with S_FF (use method='full')")
        with np.errstate(over="ignore", invalid="ignore"):
            q = _quadratic_form(S, Y)
        return _finite_result(q, "receiver_psd (S_FF)", inputs=[("S_FF", S), ("Y", Y)],
                              cause=_overflow_cause(S=S, Y=Y))
    if F is None:
        raise ValueError("F = None: force spectra are required unless S_FF is given")
    F = _spectra_array("F", F, ndim=2)
    T = _averaging_time(T)
    if Y.shape[-2:] != F.shape:
        raise ValueError(f"Y: trailing shape {Y.shape[-2:]} must equal F's shape {F.shape} (n_sleepers, n_f)")
    if method == "rank1":
        V = receiver_spectrum(F, Y, workers=workers)
        with np.errstate(over="ignore"):
            psd = (V.real**2 + V.imag**2) / T
        return _finite_result(psd, "receiver_psd (rank-1)", cause=_overflow_cause(F=F, Y=Y, T=T))
    chunk = v.positive_int("chunk", chunk)
    out = np.empty(Y.shape[:-2] + F.shape[-1:], dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        for k0 in range(0, F.shape[-1], chunk):
            sl = slice(k0, min(k0 + chunk, F.shape[-1]))
            out[..., sl] = _scaled_quadratic_form(F[:, sl], Y[..., sl], T)
    return _finite_result(out, "receiver_psd (full)", inputs=[("F", F), ("Y", Y)],
                          cause=_overflow_cause(F=F, Y=Y, T=T))


def _scaled_quadratic_form(F: np.ndarray, Y: np.ndarray, T: float) -> np.ndarray:
    """Y^H S_FF Y with S_FF = conj(F) F^T / T, built from F scaled by a power of
    two (exact) so that the N x N products neither overflow nor underflow where
    the PSD itself is representable (as the rank-1 form)."""
    largest = float(np.max(np.abs(F)))
    exponent = int(np.frexp(largest)[1]) if np.isfinite(largest) and largest > 0 else 0
    q = _quadratic_form(_outer_products(np.ldexp(1.0, -exponent) * F), Y) / T
    return np.ldexp(q, 2 * exponent)


def _quadratic_form(S: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """sum_ij conj(Y_i) S_ij Y_j per frequency; S (n_f, N, N), Y (..., N, n_f)."""
    lead = Y.shape[:-2]
    Yr = Y.reshape((-1,) + Y.shape[-2:])  # (R, N, n_f)
    Yf = np.transpose(Yr, (2, 1, 0))  # (n_f, N, R)
    SY = S @ Yf  # (n_f, N, R)
    q = np.einsum("fir,fir->rf", np.conj(Yf), SY)
    return q.real.reshape(lead + (S.shape[0],))


def receiver_velocity(F: ArrayLike, Y: ArrayLike, n_time: int, dt: float, sided: str = "one") -> np.ndarray:
    """Receiver velocity history from ``sum_i Y_i F_i`` (eq. 2.24 in time), m/s.

    Inverse of the :func:`force_spectra` scaling: ``v = irfft(V / (sqrt(w_k) dt))``
    (``sided="one"``) or ``irfft(V / dt)`` (``"two"``), with ``n_time`` the FFT
    length used there (``n_fft``) and ``dt`` the sample interval; samples at
    ``time[0] + n dt``, n = 0 .. n_time-1.  ``F`` must cover the whole grid
    0 .. n_time // 2.  The result is the circular convolution of forces and
    ground impulse responses over the padded length: pad enough that the
    response has decayed.  The DC and (even n_time) Nyquist values of ``Y``
    must be real, as for any real impulse response (a mobility vanishes at DC
    anyway); ``irfft`` drops their imaginary parts.  Parseval: ``sum(v^2) dt / T``
    equals ``sum(receiver_psd(F, Y, T)) df`` exactly.
    """
    return velocity_from_spectrum(receiver_spectrum(F, Y), n_time, dt, sided)


def velocity_from_spectrum(V: ArrayLike, n_time: int, dt: float, sided: str = "one") -> np.ndarray:
    """Velocity history from a receiver spectrum ``V = sum_i Y_i F_i`` on the
    whole grid 0 .. n_time // 2 (:func:`receiver_spectrum`), m/s; the inverse
    transform of :func:`receiver_velocity`."""
    n_time = v.positive_int("n_time", n_time)
    dt = v.positive("dt", dt)
    v.one_of("sided", sided, ("one", "two"))
    V = _spectra_array("V", V, ndim_min=1)
    if V.shape[-1] != n_time // 2 + 1:
        raise ValueError(f"n_time = {n_time!r}: spectra have {V.shape[-1]} bins, need n_time // 2 + 1")
    scale = dt * (np.sqrt(one_sided_weights(V.shape[-1], n_time)) if sided == "one" else 1.0)
    return sfft.irfft(V / scale, n_time, axis=-1)


def acceleration_psd(f: ArrayLike, velocity_psd: ArrayLike) -> np.ndarray:
    """Acceleration PSD from velocity PSD: ``(2 pi f)^2 S_v``, (m/s^2)^2/Hz."""
    f = v.array("f", f, non_negative_values=True)
    p = np.asarray(velocity_psd, dtype=float)
    if p.shape[-1] != f.size:
        raise ValueError(f"velocity_psd: last axis has {p.shape[-1]} values, f has {f.size}")
    return (2 * np.pi * f) ** 2 * p


def band_velocity_levels(f: ArrayLike, psd: ArrayLike, bands: spectra.ThirdOctaveBands,
                         reference: float = spectra.VELOCITY_REF):
    """Band r.m.s. velocity levels, dB re ``reference`` (1e-9 m/s default; 5e-8 m/s is
    ``spectra.VELOCITY_REF_5E8``), from a one-sided velocity PSD (railvib.spectra.band_levels).

    Every band must hold at least one frequency of ``f`` (ValueError naming the
    bands otherwise: a band between or beyond the spectral lines has no
    measured level); a PSD that is zero over a whole band gives -inf there.
    """
    require_band_frequencies(f, bands)
    return spectra.band_levels(f, psd, bands, reference)


def band_acceleration_levels(f: ArrayLike, velocity_psd: ArrayLike, bands: spectra.ThirdOctaveBands,
                             reference: float = spectra.ACCELERATION_REF):
    """Band r.m.s. acceleration levels, dB re ``reference`` (1e-6 m/s^2), from a velocity PSD
    (every band must hold a frequency of ``f``, as in :func:`band_velocity_levels`)."""
    require_band_frequencies(f, bands)
    return spectra.band_levels(f, acceleration_psd(f, velocity_psd), bands, reference)


def require_band_frequencies(f: ArrayLike, bands: spectra.ThirdOctaveBands) -> None:
    """ValueError unless every band holds at least one of the frequencies ``f``, Hz
    (:func:`railvib.spectra.bands_without_frequencies`); the message names the
    bands and the frequency spacing."""
    f = v.array("f", f, non_negative_values=True)
    if not isinstance(bands, spectra.ThirdOctaveBands):
        raise ValueError(f"bands = {bands!r}: must be a railvib.spectra.ThirdOctaveBands")
    empty = spectra.bands_without_frequencies(f, bands)
    if empty.size:
        nominal = spectra.nominal_frequency(bands.centre[empty])
        spacing = f" at spacing {f[1] - f[0]:.3g} Hz" if f.size > 1 else ""
        raise ValueError(f"bands: {empty.size} of {bands.centre.size} third-octave bands hold no frequency "
                         f"of the spectrum (nominal centres {_listed(f'{c:g} Hz' for c in nominal)}); the "
                         f"spectrum has {f.size} lines from {f[0]:.4g} to {f[-1]:.4g} Hz{spacing}: "
                         "leave those bands out (fmin, fmax) or use a longer record for finer lines")


def passage_time(train_length: float, speed: float) -> float:
    """Train passage time t_v = train length / speed, s."""
    return v.positive("train_length", train_length) / v.positive("speed", speed)


def passage_time_correction_db(T: float, train_length: float, speed: float) -> float:
    """Thesis ch. 5 normalisation ``10 log10(T / t_v)``, dB, to add to levels computed with
    averaging time T so that they refer to the passage time t_v = train_length / speed
    (same energy, averaged over t_v instead of T)."""
    return 10.0 * np.log10(v.positive("T", T) / passage_time(train_length, speed))


@dataclass(frozen=True)
class ReceiverResponse:
    """Receiver vibration due to a pass-by: the result of :func:`receiver_response`.

    Attributes
    ----------
    frequency : (n_f,) Hz
        Analysis frequencies (the force-spectrum grid within the analysis range).
    receivers : (n_r, 2) m
        Receiver positions (x along the track, y across it).
    psd : (n_r, n_f) (m/s)^2/Hz
        One-sided vertical velocity PSD at each receiver, averaged over ``duration``.
    bands : railvib.spectra.ThirdOctaveBands
    band_levels : (n_r, n_bands) dB re ``reference``
        Third-octave r.m.s. velocity levels over ``duration``.
    band_levels_passage : (n_r, n_bands) dB re ``reference`` or None
        The same normalised to the passage time t_v = train length / speed
        (``band_levels + 10 log10(T / t_v)``, thesis ch. 5).
    reference : float
        Velocity reference of the levels, m/s.
    duration : float
        Averaging time T = simulated record length, s.
    passage_time : float or None
        t_v, s.
    time : (n_fft,) s and velocity : (n_r, n_fft) m/s
        Band-limited receiver velocity histories (inverse FFT of sum_i Y_i F_i
        with the mobilities set to zero outside the analysis range), over the
        whole zero-padded length so that the response after the last force
        sample is kept: ``sum(velocity**2) dt / duration`` equals the integral
        of ``psd``.
    mobility : (n_r, n_sleepers, n_f) m/s/N
        The transfer mobilities used (sleeper -> receiver).
    sleeper_positions : (n_sleepers,) m
        Where the sleepers of ``mobility`` are: the pass-by's, or with force
        copies the copied block and its copies.
    inputs : dict
        What produced the result (ground description, ranges, reference, version).
    """

    frequency: np.ndarray
    receivers: np.ndarray
    psd: np.ndarray
    bands: spectra.ThirdOctaveBands
    band_levels: np.ndarray
    band_levels_passage: np.ndarray | None
    reference: float
    duration: float
    passage_time: float | None
    time: np.ndarray
    velocity: np.ndarray
    mobility: np.ndarray
    sleeper_positions: np.ndarray
    inputs: dict

    @property
    def overall_levels(self) -> np.ndarray:
        """Overall (sum over the bands) velocity level per receiver, dB re ``reference``."""
        return spectra.energy_sum_db(self.band_levels)

    def _passage_db(self, passage: bool) -> float:
        """10 log10(T / t_v) when the passage-time basis is asked for and known, else 0 dB."""
        if passage and self.passage_time:
            return 10.0 * math.log10(self.duration / self.passage_time)
        return 0.0

    def band_acceleration_levels(self, reference: float = spectra.ACCELERATION_REF,
                                 passage: bool = False) -> np.ndarray:
        """Third-octave r.m.s. acceleration levels (n_r, n_bands), dB re ``reference``
        (1e-6 m/s^2 default), over T or (``passage=True``) normalised to t_v."""
        reference = v.positive("reference", reference)
        return band_acceleration_levels(self.frequency, self.psd, self.bands, reference) + self._passage_db(passage)

    def weighted_overall_levels(self, weighting: str = "wm", passage: bool = False) -> np.ndarray:
        """Overall frequency-weighted r.m.s. velocity level per receiver, dB re ``reference``.

        ``10 log10( integral |W(f)|^2 S_v(f) df / reference^2 )`` over the
        analysis bands, with W an ISO 8041 weighting (``"wm"``: ISO 2631-2:2003
        buildings, ``"wb"``, ...; a weighting is a linear filter, so it weights
        velocity as it weights acceleration), ``"kb"`` (DIN 4150-2,
        1 / sqrt(1 + (5.6 / f)^2)) or ``"none"`` (:attr:`overall_levels`);
        over T or (``passage=True``) normalised to t_v.
        """
        from railvib import criteria

        f = self.frequency
        if weighting == "none":
            w2 = np.ones_like(f)
        elif weighting == "kb":
            w2 = np.abs(criteria.kb_weighting(f)) ** 2
        else:
            w2 = np.abs(criteria.frequency_weighting(f, weighting)) ** 2
        mean_square = np.sum(spectra.band_power(f, w2 * self.psd, self.bands), axis=-1)
        return spectra.db_power(mean_square, self.reference) + self._passage_db(passage)


def _receiver_points(receivers) -> np.ndarray:
    pts = np.asarray(receivers, dtype=float)
    if pts.ndim == 1:
        pts = pts.reshape(-1, 2) if pts.size % 2 == 0 and pts.size > 0 else pts
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise ValueError(f"receivers: array of shape {np.shape(receivers)}: must be a list of (x, y) points, m")
    if not np.all(np.isfinite(pts)):
        raise ValueError("receivers: must contain only finite coordinates")
    return pts


#: Analysis frequencies up to which the ground is evaluated at every frequency.
GROUND_EXACT_MAX_FREQUENCIES = 400
#: Largest automatic step of the ground frequency grid, Hz.
GROUND_MAX_FREQUENCY_STEP = 0.25
#: Frequencies per call of the ground model (bounds the memory of its integration).
GROUND_CHUNK = 8


def ground_frequency_grid(f: ArrayLike, max_distance: float, slowest_wave_speed: float | None,
                          step: float | None = None) -> np.ndarray | None:
    """The frequencies at which :func:`ground_mobilities` evaluates the ground, Hz.

    ``None`` means "every analysis frequency".  Otherwise a uniform grid of
    spacing ``step`` covering ``f``.  The automatic step (``step=None``) keeps the
    phase change of a wave at the slowest speed over the largest distance below
    0.4 pi between grid points (so the phase unwraps reliably and the dispersive
    features of layered grounds are followed: measured on the two-layer ground,
    0.25 Hz steps keep the interpolation error below 0.2 % of the largest
    sleeper mobility at each frequency, 0.5 Hz steps 1.6 %) and at most
    ``GROUND_MAX_FREQUENCY_STEP``; with at most ``GROUND_EXACT_MAX_FREQUENCIES``
    analysis frequencies, or an unknown slowest speed, the ground is evaluated at
    every frequency.  ``step=0`` forces the exact evaluation.
    """
    f = v.frequencies("f", f)
    if step is None:
        if f.size <= GROUND_EXACT_MAX_FREQUENCIES or not slowest_wave_speed:
            return None
        step = min(GROUND_MAX_FREQUENCY_STEP, 0.2 * slowest_wave_speed / max(max_distance, 1e-9))
    else:
        step = v.non_negative("ground_frequency_step", step)
        if step == 0.0:
            return None
    n = int(np.ceil((f[-1] - f[0]) / step)) + 1
    grid = f[0] + step * np.arange(n)
    return grid if grid.size < f.size else None


def ground_mobilities(ground, f: ArrayLike, sleeper_x: ArrayLike, receivers: ArrayLike, component: str = "zz",
                      ground_options: dict | None = None, frequency_step: float | None = None,
                      progress=None, executor=None, cache: GroundCache | None = None) -> np.ndarray:
    """Transfer mobilities from each sleeper (at (x_i, 0)) to each receiver, m/s/N.

    Uses only the project ground interface ``ground.transfer_receptance(f, x, y,
    component)`` with the receiver relative to the sleeper, ``(x_r - x_i, y_r)``:
    for an axisymmetric model this is the distance ``hypot(x_r - x_i, y_r)``,
    for a 2.5D model the "moving receiver" of thesis fig. 2.3.  ``ground_options``
    are passed on to ``transfer_receptance`` (e.g. ``{"load_radius": 0.3}`` for
    the loaded disc of the layered model).

    A pass-by gives thousands of closely spaced force frequencies; the ground is
    then evaluated on the coarser grid of :func:`ground_frequency_grid`
    (``frequency_step``) and interpolated linearly in log-magnitude and unwrapped
    phase (the "linear interpolation" of thesis ch. 2.3.2, made safe for the
    rapidly turning phase of distant sleepers by the choice of step).
    ``progress(done, total)`` is called after each block of frequencies.  Blocks
    run on ``executor`` (any ``concurrent.futures.Executor``, e.g. a process pool
    or a Dask client's executor) when one is given; the ground must then pickle.
    With a :class:`GroundCache`, receptances computed before for the same ground,
    frequencies and geometry are reused.

    Returns (n_receivers, n_sleepers, n_f) complex, ``Y = 1j omega alpha``,
    stored frequency-major (a transposed view of an (n_f, n_receivers,
    n_sleepers) array).
    """
    f = v.frequencies("f", f)
    xs = v.array("sleeper_x", sleeper_x)
    pts = _receiver_points(receivers)
    dx = (pts[:, None, 0] - xs[None, :]).ravel()
    dy = np.broadcast_to(pts[:, None, 1], (pts.shape[0], xs.size)).ravel()
    grid = ground_frequency_grid(f, float(np.max(np.hypot(dx, dy))),
                                 getattr(ground, "slowest_wave_speed", None), frequency_step)
    f_eval = f if grid is None else grid
    key = cache.key(ground, f_eval, dx, dy, component, ground_options or {}) if cache else None
    alpha = cache.get(key, shape=(f_eval.size, dx.size)) if cache and key else None
    if alpha is None:
        alpha = _evaluate_ground(ground, f_eval, dx, dy, component, ground_options or {},
                                 executor, progress)
        if cache and key:
            cache.put(key, alpha, cache.key_inputs(ground, f_eval, dx, dy, component, ground_options or {}))
    if grid is not None:
        if np.any(alpha == 0):
            raise ValueError("ground: a zero transfer receptance cannot be interpolated in "
                             "log-magnitude; use frequency_step=0")
        log_mag = np.log(np.abs(alpha))
        phase = np.unwrap(np.angle(alpha), axis=0)
        alpha = np.exp(_interp_columns(f, grid, log_mag) + 1j * _interp_columns(f, grid, phase))
    Y = (1j * 2.0 * np.pi * f)[:, None] * alpha
    # Frequency-major in memory, as computed (no copy): the rank-1 sum reads it
    # fastest that way (see receiver_spectrum).
    return np.transpose(Y.reshape(f.size, pts.shape[0], xs.size), (1, 2, 0))


class GroundCache:
    """A cache of ground transfer receptances, in memory and optionally on disk.

    Keys are a SHA-256 of everything the receptances depend on: the railvib
    version, the ground model's ``repr`` (frozen dataclasses print every
    parameter; arrays are printed whole and to full precision), the component,
    the ground's numerical options, the frequencies and the relative positions.
    With a ``directory``, entries are also stored there as ``<key>.npz`` files
    (the receptances and a JSON record: key, railvib version, shape, dtype,
    SHA-256 of the bytes and what the key was made of), so that separate
    processes or machines sharing the folder (a parameter sweep on a cluster)
    reuse each other's results.  Files are written to a temporary name and
    renamed into place, so a reader sees a whole entry or none.  An entry that
    cannot be read or does not match its record or the expected shape (a
    truncated, empty, edited or foreign file) is reported by one warning naming
    its path, recomputed and replaced.
    """

    #: Version of the on-disk entry layout (part of the key).
    FORMAT = 2

    def __init__(self, directory=None):
        self.directory = None if directory is None else self._usable_folder(Path(directory))
        self._memory: dict[str, np.ndarray] = {}
        self.hits = 0
        self.misses = 0

    @staticmethod
    def _usable_folder(folder: Path) -> Path:
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"cache directory = {str(folder)!r}: exists and is not a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"cache directory = {str(folder)!r}: cannot create it "
                             f"({exc.strerror or exc})") from None
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ValueError(f"cache directory = {str(folder)!r}: no permission to write in it")
        return folder

    @staticmethod
    def key(ground, f, x, y, component: str, options: dict) -> str:
        from railvib import __version__

        h = hashlib.sha256()
        # Every array element in full precision: numpy's default repr elides
        # long arrays ("...") and rounds, so two meshes could print alike.
        with np.printoptions(threshold=sys.maxsize, floatmode="unique"):
            token = repr(ground)
        if " at 0x" in token:
            raise ValueError(f"ground: its repr names an object by memory address ({token[:120]}...), "
                             "so it cannot key a GroundCache; give it a repr that lists its parameters")
        h.update(f"railvib {__version__}, cache format {GroundCache.FORMAT}\n".encode())
        h.update(token.encode())
        h.update(component.encode())
        h.update(repr(sorted(options.items())).encode())
        for a in (f, x, y):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        return h.hexdigest()

    @staticmethod
    def key_inputs(ground, f, x, y, component: str, options: dict) -> dict:
        """What a key was made of, in words (stored with each entry, for people reading the cache)."""
        f = np.asarray(f, dtype=float)
        return {"ground": repr(ground)[:2000], "component": component,
                "options": {str(k): repr(val) for k, val in sorted(options.items())},
                "frequencies": [f.size, float(f[0]), float(f[-1])] if f.size else [0],
                "relative_positions": int(np.size(x))}

    def path(self, key: str) -> Path | None:
        """The file of entry ``key`` (None without a directory)."""
        return None if self.directory is None else self.directory / f"{key}.npz"

    def get(self, key: str, shape: tuple | None = None):
        """The receptances stored under ``key`` (of ``shape`` if given), or None."""
        if key in self._memory and (shape is None or self._memory[key].shape == tuple(shape)):
            self.hits += 1
            return self._memory[key]
        path = self.path(key)
        if path is not None and path.is_file():
            try:
                value = _read_cache_entry(path, key, shape)
            except _BadCacheEntry as exc:
                _warn_cache_once(path, f"ground cache entry {path}: {exc}; recomputing it")
            else:
                self._memory[key] = value
                self.hits += 1
                return value
        self.misses += 1
        return None

    def put(self, key: str, value: np.ndarray, inputs: dict | None = None) -> None:
        """Store ``value`` under ``key`` (replacing an entry there); ``inputs`` as :meth:`key_inputs`."""
        from railvib import __version__

        value = np.ascontiguousarray(value)
        self._memory[key] = value
        path = self.path(key)
        if path is None:
            return
        import json
        import tempfile

        record = {"format": self.FORMAT, "key": key, "railvib_version": __version__,
                  "shape": list(value.shape), "dtype": value.dtype.str,
                  "sha256": hashlib.sha256(value.tobytes()).hexdigest(), "inputs": inputs or {}}
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{key}.", suffix=".tmp", dir=path.parent)
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, receptance=value, record=np.array(json.dumps(record)))
            os.replace(tmp, path)
        except OSError as exc:
            _warn_cache_once(path, f"ground cache entry {path}: could not be written "
                                   f"({exc.strerror or exc}); the run goes on without it")
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)


class _BadCacheEntry(Exception):
    pass


#: Cache files already warned about in this process (one warning per file).
_CACHE_WARNED: set[str] = set()


def _warn_cache_once(path: Path, message: str) -> None:
    if str(path) not in _CACHE_WARNED:
        _CACHE_WARNED.add(str(path))
        warnings.warn(message, RuntimeWarning, stacklevel=3)


def _read_cache_entry(path: Path, key: str, shape) -> np.ndarray:
    """The receptances of a cache file, checked against its record; raises _BadCacheEntry."""
    import json

    from railvib import __version__

    try:
        with np.load(path, allow_pickle=False) as data:
            record = json.loads(str(data["record"]))
            value = data["receptance"]
    except Exception as exc:  # truncated, empty, not an npz, missing arrays, bad JSON
        raise _BadCacheEntry(f"unreadable ({type(exc).__name__}: {' '.join(str(exc).split())[:120]})") from None
    if not isinstance(record, dict):
        raise _BadCacheEntry("its record is not a JSON object")
    expected = {"format": GroundCache.FORMAT, "key": key, "railvib_version": __version__}
    for name, want in expected.items():
        if record.get(name) != want:
            raise _BadCacheEntry(f"record {name} = {record.get(name)!r}, expected {want!r}")
    if value.dtype.str != record.get("dtype") or value.dtype != np.complex128:
        raise _BadCacheEntry(f"dtype {value.dtype}, record says {record.get('dtype')!r}, expected complex128")
    if list(value.shape) != record.get("shape") or (shape is not None and value.shape != tuple(shape)):
        raise _BadCacheEntry(f"shape {value.shape}, record says {record.get('shape')}, "
                             f"expected {tuple(shape) if shape is not None else record.get('shape')}")
    if hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest() != record.get("sha256"):
        raise _BadCacheEntry("the SHA-256 of its values does not match its record")
    if not np.all(np.isfinite(value)):
        raise _BadCacheEntry("it holds non-finite values")
    return value


def _evaluate_ground(ground, f_eval, dx, dy, component, options, executor, progress) -> np.ndarray:
    alpha = np.empty((f_eval.size, dx.size), dtype=complex)
    blocks = [slice(k0, min(k0 + GROUND_CHUNK, f_eval.size)) for k0 in range(0, f_eval.size, GROUND_CHUNK)]
    call = _GroundBlock(ground, dx, dy, component, options)
    results = (executor.map(call, [f_eval[sl] for sl in blocks]) if executor is not None
               else map(call, (f_eval[sl] for sl in blocks)))
    for sl, block in zip(blocks, results):
        if block.shape != (sl.stop - sl.start, dx.size):
            raise ValueError(f"ground.transfer_receptance returned shape {block.shape}, "
                             f"expected {(sl.stop - sl.start, dx.size)}")
        alpha[sl] = block
        if progress:
            progress(sl.stop, f_eval.size)
    return alpha


class _GroundBlock:
    """One block of frequencies of the ground evaluation (a picklable callable)."""

    def __init__(self, ground, x, y, component, options):
        self.ground, self.x, self.y, self.component, self.options = ground, x, y, component, options

    def __call__(self, f_block):
        return np.asarray(self.ground.transfer_receptance(f_block, self.x, self.y,
                                                          component=self.component, **self.options))


def _interp_columns(x_new: np.ndarray, x: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (n_x, m) from ``x`` to ``x_new``."""
    i = np.clip(np.searchsorted(x, x_new) - 1, 0, x.size - 2)
    t = ((x_new - x[i]) / (x[i + 1] - x[i]))[:, None]
    return (1.0 - t) * values[i] + t * values[i + 1]


def _finite_levels(levels: np.ndarray, bands: spectra.ThirdOctaveBands) -> np.ndarray:
    """Band levels (n_r, n_bands), checked: -inf (no power in a band) is a failure."""
    bad = ~np.isfinite(levels)
    if bad.any():
        from railvib.errors import NonFiniteResultError

        nominal = spectra.nominal_frequency(bands.centre[bad.any(axis=0)])
        raise NonFiniteResultError(
            f"receiver_response: band levels are -inf (zero power) in {int(bad.any(axis=0).sum())} of "
            f"{bands.centre.size} bands (nominal centres {_listed(f'{c:g} Hz' for c in nominal)}) at "
            f"receivers {_listed(np.flatnonzero(bad.any(axis=1)).tolist())}: the sleeper forces or the "
            "ground mobilities vanish there (all forces zero? a ground model returning zero?)")
    return levels


def receiver_response(passby, ground, receivers: ArrayLike, *, fmin: float = 1.0, fmax: float = 250.0,
                      reference: float = spectra.VELOCITY_REF, n_fft: int | None = None,
                      train_length: float | None = None, speed: float | None = None,
                      component: str = "zz", duration: float | None = None,
                      ground_options: dict | None = None, ground_frequency_step: float | None = None,
                      progress=None, executor=None,
                      cache: GroundCache | None = None,
                      force_copies_before: int = 0, force_copies_after: int = 0) -> ReceiverResponse:
    """Receiver vibration from a pass-by: sleeper forces x ground mobilities (thesis ch. 2.3).

    Parameters
    ----------
    passby :
        A :class:`railvib.timedomain.PassBy` (its ``sleeper_force_total``: the
        force of each whole sleeper, all rail seats), or any object with ``time``
        (n_t,) s, ``sleeper_force`` (n_sleepers, n_t) N, downward positive, and
        ``sleeper_positions`` (n_sleepers,) m: the forces the track puts into the
        ground, applied at (x_i, 0) on the ground surface.
    ground :
        Any ground model of the project (``transfer_receptance`` interface).
    receivers : sequence of (x, y)
        Receiver positions on the ground surface, m (x along the track, same
        origin as the sleeper positions; y the distance from the track centre line).
    fmin, fmax : float
        Analysis range, Hz: third-octave bands with nominal centres in it; the
        ground is evaluated at the force-spectrum frequencies within the bands.
    reference : float
        Velocity reference of the levels, m/s (1e-9 default; 5e-8 offered as
        ``railvib.spectra.VELOCITY_REF_5E8``).
    n_fft : int, optional
        FFT length (zero padding); default the next power of two >= 2 n_t so
        that the velocity history does not wrap around.
    train_length, speed : float, optional
        For the passage-time normalisation 10 log10(T / t_v); taken from the
        pass-by (``passby.train_length``, ``passby.speed``) when it has them.
    duration : float, optional
        Averaging time T, s (>= the record length; the forces are zero-padded
        to it).  Default: the record length.
    ground_options : dict, optional
        Extra keyword arguments of ``ground.transfer_receptance``.
    ground_frequency_step : float, optional
        Step of the frequency grid on which the ground is evaluated and then
        interpolated, Hz (:func:`ground_frequency_grid`; None automatic, 0 exact).
    progress : callable, optional
        ``progress(done, total)`` during the ground evaluation.
    executor : concurrent.futures.Executor, optional
        Where the blocks of ground frequencies run (:func:`ground_mobilities`).
    cache : GroundCache, optional
        Reuse ground receptances computed before for the same inputs.
    force_copies_before, force_copies_after : int
        Lengthen the pass-by by copies of the sleeper forces, delayed by the
        travel time (:func:`replicate_sleeper_forces`, thesis ch. 2.3.1): the
        block copied is the pass-by's ``valid_sleepers`` (all sleepers when
        the pass-by has no such attribute; an error when none is valid), and
        only the block and its copies load the ground.  Needs the speed.
        Default 0 and 0: the simulated sleepers as they are.

    The receiver PSD is the rank-1 form |sum_i F_i Y_i|^2 / T (exact for one
    realisation, :func:`receiver_psd`), averaged over the record length T.
    """
    time = v.array("passby.time", passby.time)
    forces = getattr(passby, "sleeper_force_total", None)
    forces = v.array("passby.sleeper_force", passby.sleeper_force if forces is None else forces, ndim=2)
    sleeper_x = v.array("passby.sleeper_positions", passby.sleeper_positions)
    if forces.shape[0] != sleeper_x.size:
        raise ValueError(f"passby.sleeper_force: {forces.shape[0]} rows but {sleeper_x.size} sleeper positions")
    speed = speed if speed is not None else getattr(passby, "speed", None)
    copies = (_copies("force_copies_before", force_copies_before),
              _copies("force_copies_after", force_copies_after))
    block = None
    if any(copies):
        if not speed:
            raise ValueError(f"speed = {speed!r}: copies of the sleeper forces need the train speed (> 0 m/s)")
        block = _passby_block(passby)
        time, forces, sleeper_x = replicate_sleeper_forces(time, forces, sleeper_x, speed, copies_after=copies[1],
                                                           copies_before=copies[0], block=block)
    pts = _receiver_points(receivers)
    bands = spectra.third_octave_bands(fmin, fmax)
    T = record_duration(time)
    simulated = T  # before any zero padding
    if duration is not None:
        duration = v.positive("duration", duration)
        if duration < T * (1 - 1e-9):
            copied = " of the pass-by and its force copies" if any(copies) else ""
            raise ValueError(f"duration = {duration!r}: must be >= the record length {T} s{copied}")
        n_pad = int(round(duration / (time[1] - time[0])))
        time = time[0] + (time[1] - time[0]) * np.arange(n_pad)
        forces = np.pad(forces, ((0, 0), (0, n_pad - forces.shape[1])))
        T = record_duration(time)
    if n_fft is None:
        n_fft = 1 << int(np.ceil(np.log2(2 * time.size)))
    f_all, F_all = force_spectra(time, forces, n_fft=n_fft)
    if bands.upper[-1] > f_all[-1]:
        raise ValueError(f"fmax = {fmax!r}: the top band reaches {bands.upper[-1]:.1f} Hz, above the "
                         f"Nyquist frequency {f_all[-1]:.1f} Hz of the pass-by time step")
    sel = np.nonzero((f_all >= bands.lower[0]) & (f_all <= bands.upper[-1]))[0]
    if sel.size < 2:
        raise ValueError(f"passby.time: record too short ({T} s) to resolve {fmin}-{fmax} Hz")
    f = f_all[sel]
    # Before the (long) ground evaluation: every band needs a spectral line.
    require_band_frequencies(f, bands)
    Y = ground_mobilities(ground, f, sleeper_x, pts, component=component, ground_options=ground_options,
                          frequency_step=ground_frequency_step, progress=progress, executor=executor,
                          cache=cache)
    # Rank-1 coupling (S_FF of one pass-by has rank one): V = sum_i Y_i F_i,
    # S_ww = |V|^2 / T, as receiver_psd(method="rank1").
    V = receiver_spectrum(F_all[:, sel], Y)
    with np.errstate(over="ignore"):
        psd = (V.real**2 + V.imag**2) / T
    _finite_result(psd, "receiver_response: velocity PSD", cause=_overflow_cause(F=F_all[:, sel], Y=Y, T=T))
    levels = _finite_levels(band_velocity_levels(f, psd, bands, reference), bands)
    # Band-limited velocity history (mobilities zero outside the analysis
    # range) over the whole padded length: the response outlasts the forces
    # (propagation, ringing), so nothing of the energy is cut off.
    V_full = np.zeros((pts.shape[0], f_all.size), dtype=complex)
    V_full[:, sel] = V
    with np.errstate(over="ignore", invalid="ignore"):
        velocity = velocity_from_spectrum(V_full, n_fft, time[1] - time[0])
    _finite_result(velocity, "receiver_response: velocity history", axis_name="time sample",
                   cause=lambda: f"largest |V| = {np.max(np.abs(V)):.3g} m/s/Hz divided by dt = "
                                 f"{time[1] - time[0]!r} s exceeds the float64 range")
    time = time[0] + (time[1] - time[0]) * np.arange(n_fft)
    train_length = train_length if train_length is not None else getattr(passby, "train_length", None)
    t_v = passage_time(train_length, speed) if train_length and speed else None
    if t_v and simulated < t_v * (1 - 1e-9):
        warnings.warn(f"passby.time: the forces cover {simulated:.3g} s, less than the train's passage "
                      f"time t_v = {t_v:.3g} s: the record misses part of the pass-by, and levels "
                      "normalised to t_v are too low; simulate a longer track or add force copies",
                      stacklevel=2)
    passage = levels + passage_time_correction_db(T, train_length, speed) if t_v and train_length and speed else None
    if passage is not None:
        _finite_result(passage, "receiver_response: passage-time levels", axis_name="band",
                       cause=lambda: f"10 log10(T / t_v) with T = {T!r} s, t_v = {t_v!r} s")
    from railvib import __version__

    inputs = {"ground": repr(ground), "fmin": fmin, "fmax": fmax, "reference": reference,
              "ground_frequency_step": ground_frequency_step,
              "n_fft": int(n_fft), "component": component, "railvib_version": __version__,
              "force_copies_before": copies[0], "force_copies_after": copies[1],
              "loaded_sleepers": [float(sleeper_x[0]), float(sleeper_x[-1]), int(sleeper_x.size)]}
    return ReceiverResponse(frequency=f, receivers=pts, psd=psd, bands=bands, band_levels=levels,
                            band_levels_passage=passage, reference=reference, duration=T,
                            passage_time=t_v, time=time, velocity=velocity, mobility=Y,
                            sleeper_positions=sleeper_x, inputs=inputs)
