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

import math
import os
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
import scipy.fft as sfft

from railvib import _validate as v
from railvib import spectra
from railvib.cache import GroundCache

__all__ = [
    "record_duration",
    "force_spectra",
    "force_spectrum_frequencies",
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
                  workers: int | None = None, lines=None) -> tuple[np.ndarray, np.ndarray]:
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
    lines : index array or slice, optional
        Keep only these of the ``n_fft // 2 + 1`` frequency lines (default all):
        the same values, bit for bit, in the memory of the lines kept.

    Returns
    -------
    f : array (n_fft // 2 + 1,) or the lines kept
        Frequencies, Hz, spacing ``df = 1 / (n_fft dt)``.
    F : array (n_sleepers, n_f) complex
        Spectra, N/Hz (x sqrt(2) inside the band for ``sided="one"``), phase
        referenced to ``time[0]``; stored frequency-major (a transposed view
        of an (n_f, n_sleepers) array).

    The histories are transformed ``FORCE_FFT_BLOCK`` sleepers at a time and cut
    to ``lines`` at once (the whole transposed array at once copied the
    zero-padded histories, 640 MB for 153 sleepers x 2^19 samples).  When the
    lines kept lie below ``n_fft / (2 D)`` for a ``D`` (a power of two up to
    ``FORCE_POLYPHASE_MAX``) dividing ``n_fft``, they come from the ``D``
    polyphase components instead (:func:`_polyphase_lines`: ``D`` transforms of
    length ``n_fft / D``, which stay in the processor's cache, and one sum): the
    same spectrum to 1e-15 of its largest value (a pass-by's force spectra up to
    280 Hz of a 2^19-point, 10 kHz record: 2-3 times faster than the full transform).
    """
    t, dt = _uniform_time(time)
    x = v.array("forces", forces, ndim=None)
    if x.ndim not in (1, 2):
        raise ValueError(f"forces: array of shape {x.shape}: must be (n_time,) or (n_sleepers, n_time)")
    if x.shape[-1] != t.size:
        raise ValueError(f"forces: last axis has {x.shape[-1]} samples, time has {t.size}")
    n_fft = _fft_length(t.size, n_fft)
    v.one_of("sided", sided, ("one", "two"))
    f = np.fft.rfftfreq(n_fft, dt)
    try:
        lines = np.arange(f.size)[slice(None) if lines is None else lines]
    except IndexError:
        raise ValueError(f"lines: must select from the n_fft // 2 + 1 = {f.size} frequency lines") from None
    workers = (os.cpu_count() or 1) if workers is None else v.positive_int("workers", workers)
    scale = dt * (np.sqrt(one_sided_weights(f.size, n_fft)) if sided == "one" else np.ones(f.size))
    scale = scale[lines]
    d = _polyphase_factor(n_fft, int(lines.max()) if lines.size else 0)
    # exp(-2 pi i k p / n_fft) of line k and phase p, the product reduced mod n_fft first (exact)
    twiddle = np.exp(-2j * np.pi * (np.outer(np.arange(d), lines) % n_fft) / n_fft) if d > 1 else None
    rows = x.reshape(-1, t.size)
    F = np.empty((lines.size, rows.shape[0]), dtype=complex)  # frequency-major, as the coupling reads it
    for i0 in range(0, rows.shape[0], FORCE_FFT_BLOCK):
        block = slice(i0, min(i0 + FORCE_FFT_BLOCK, rows.shape[0]))
        if twiddle is None:
            spectrum = sfft.rfft(rows[block], n_fft, axis=-1, workers=workers)[:, _as_slice(lines)]
        else:
            spectrum = _polyphase_lines(rows[block], n_fft, lines, twiddle, workers)
        spectrum *= scale
        F[:, block] = spectrum.T
    return f[lines], (F.T if x.ndim == 2 else F[:, 0])


#: Sleepers transformed at a time by :func:`force_spectra` (16 x 2^19 bins: 67 MB of spectra).
FORCE_FFT_BLOCK = 16
#: Most polyphase components :func:`force_spectra` splits a record into (the sum over them
#: costs D operations per line kept).
FORCE_POLYPHASE_MAX = 16


def _polyphase_factor(n_fft: int, top_line: int) -> int:
    """The largest power of two ``D <= FORCE_POLYPHASE_MAX`` dividing ``n_fft`` whose
    components' transforms (length ``n_fft / D``) still hold line ``top_line``; 1 if none."""
    d = 1
    while 2 * d <= FORCE_POLYPHASE_MAX and n_fft % (2 * d) == 0 and top_line <= n_fft // (2 * d) // 2:
        d *= 2
    return d


def _polyphase_lines(x: np.ndarray, n_fft: int, lines: np.ndarray, twiddle: np.ndarray,
                     workers: int) -> np.ndarray:
    """Lines ``lines`` of ``rfft(x, n_fft)`` from the ``D`` polyphase components of ``x``.

    With ``m = q D + p`` (``D = twiddle.shape[0]`` dividing ``n_fft``, ``L = n_fft / D``)::

        X_k = sum_m x_m exp(-2 pi i k m / n_fft)
            = sum_p exp(-2 pi i k p / n_fft) sum_q x_{qD+p} exp(-2 pi i k q / L)
            = sum_p twiddle[p, k] rfft(x[p::D], L)_k          (k <= L / 2)

    ``x`` (n_rows, n_time) with ``n_time <= n_fft``; returns (n_rows, lines.size).
    """
    d = twiddle.shape[0]
    n_rows, n = x.shape
    m = -(-n // d) * d
    padded = np.zeros((n_rows, m))
    padded[:, :n] = x
    # the components zero-padded to L in one array (n_rows, D, L), contiguous: the
    # transforms read them in order and need no padded copy of their own
    components = np.zeros((n_rows, d, n_fft // d))
    components[:, :, :m // d] = padded.reshape(n_rows, m // d, d).transpose(0, 2, 1)
    sub = sfft.rfft(components, axis=-1, workers=workers)
    return np.einsum("pk,rpk->rk", twiddle, sub[:, :, _as_slice(lines)])


def _as_slice(index: np.ndarray):
    """``index`` as a slice when it is a run of consecutive integers (a view, not a copy)."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


def _fft_length(n_time: int, n_fft: int | None) -> int:
    """The FFT length of :func:`force_spectra`: ``n_fft`` checked (>= n_time), default the
    next power of two >= n_time."""
    if n_fft is None:
        n_fft = 1 << int(np.ceil(np.log2(n_time)))
    n_fft = v.positive_int("n_fft", n_fft)
    if n_fft < n_time:
        raise ValueError(f"n_fft = {n_fft!r}: must be >= n_time = {n_time}")
    return n_fft


def force_spectrum_frequencies(time: ArrayLike, n_fft: int | None = None) -> np.ndarray:
    """The frequencies of :func:`force_spectra` ``(time, forces, n_fft)``, Hz (the same
    array, bit for bit), without the transform."""
    t, dt = _uniform_time(time)
    return np.fft.rfftfreq(_fft_length(t.size, n_fft), dt)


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
    time : (n_fft,) s and velocity : (n_kept, n_fft) m/s
        Band-limited receiver velocity histories (inverse FFT of sum_i Y_i F_i
        with the mobilities set to zero outside the analysis range), over the
        whole zero-padded length so that the response after the last force
        sample is kept: ``sum(velocity**2) dt / duration`` equals the integral
        of ``psd``; only of the receivers ``velocity_receivers`` (row j is
        receiver ``velocity_receivers[j]``; all of them for a few receivers).
    mobility : (n_kept, n_sleepers, n_grid) m/s/N
        The transfer mobilities used (sleeper -> receiver) of the same
        receivers, on the frequencies the ground was evaluated at
        (``mobility_frequency``); :meth:`sleeper_mobility` interpolates them to
        ``frequency`` as the coupling does.
    sleeper_positions : (n_sleepers,) m
        Where the sleepers of ``mobility`` are: the pass-by's, or with force
        copies the copied block and its copies.
    inputs : dict
        What produced the result (ground description, ranges, reference, version).
    mobility_frequency : (n_grid,) Hz
        The frequencies of ``mobility`` (``frequency`` when the ground was
        evaluated at every analysis frequency).
    velocity_receivers : (n_kept,) int
        The receivers of ``velocity`` and ``mobility``.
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
    mobility_frequency: np.ndarray | None = None
    velocity_receivers: np.ndarray | None = None

    def sleeper_mobility(self, sleepers) -> np.ndarray:
        """The mobility from sleeper ``sleepers[j]`` to kept receiver j on the
        analysis grid ``frequency``, (n_kept, n_f) m/s/N: interpolated from
        ``mobility_frequency`` in log-magnitude and phase, as the coupling does."""
        sleepers = np.asarray(sleepers, dtype=int)
        if sleepers.shape != (self.mobility.shape[0],):
            raise ValueError(f"sleepers: shape {sleepers.shape}, need one sleeper index per kept "
                             f"receiver ({self.mobility.shape[0]})")
        y = self.mobility[np.arange(sleepers.size), sleepers]  # (n_kept, n_grid)
        grid = self.frequency if self.mobility_frequency is None else self.mobility_frequency
        if grid.size == self.frequency.size and np.array_equal(grid, self.frequency):
            return y
        alpha = (y / (1j * 2.0 * np.pi * grid)).T
        return (1j * 2.0 * np.pi * self.frequency)[None, :] * _log_polar_interpolation(self.frequency, grid, alpha).T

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
        alpha = _log_polar_interpolation(f, grid, alpha)
    Y = (1j * 2.0 * np.pi * f)[:, None] * alpha
    # Frequency-major in memory, as computed (no copy): the rank-1 sum reads it
    # fastest that way (see receiver_spectrum).
    return np.transpose(Y.reshape(f.size, pts.shape[0], xs.size), (1, 2, 0))


# --------------------------------------------------------------------------
# coupling in bounded memory: coarse-grid receptances, interpolated in the kernel
# --------------------------------------------------------------------------

#: Default working-memory budget of the coupling in :func:`receiver_response`, bytes.
COUPLING_MEMORY_BUDGET = 2 * 1024**3
#: Receivers coupled per block at most (larger blocks are no faster).
COUPLING_RECEIVER_BLOCK = 64
#: Up to this many receivers, :func:`receiver_response` keeps the velocity
#: histories and mobilities of all of them by default (none above).
DETAILED_RECEIVERS = 20
#: Frequencies per ground call on a distance grid (they share its Bessel matrices).
DISTANCE_CHUNK = 64
#: Distance-grid points per wavelength of the slowest wave (4-point Lagrange
#: interpolation of exp(-i k r): error about 0.023 (k h)^4, 0.05 % at 16).
DISTANCE_POINTS_PER_WAVELENGTH = 16
#: The distance grid replaces the distinct distances only when they are this
#: many times more than its points (a few receivers keep the exact distances).
DISTANCE_GRID_SAVING = 4
#: Largest distance-grid step relative to the distance (the near field, ~1/r).
DISTANCE_RELATIVE_STEP = 0.05


def memory_budget_bytes(value) -> int:
    """A validated working-memory budget, bytes (an integer >= 1 MiB)."""
    try:
        ok = not isinstance(value, bool) and float(value) == int(value) and int(value) >= 1 << 20
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"memory_budget = {value!r}: must be a whole number of bytes >= {1 << 20} (1 MiB)")
    return int(value)


def distance_grid(d_min: float, d_max: float, step: float) -> np.ndarray:
    """Distances from ``d_min`` to (at least) ``d_max``, m, for interpolating a
    field in distance: steps ``min(step, DISTANCE_RELATIVE_STEP * r)`` (graded
    near the load, where the field varies like 1/r, uniform beyond), >= 4 points."""
    d_min, d_max, step = float(d_min), float(d_max), float(step)
    rel = DISTANCE_RELATIVE_STEP
    r_switch = min(d_max, max(d_min, step / rel))
    n_geo = int(np.ceil(np.log(r_switch / d_min) / np.log1p(rel) - 1e-12)) if r_switch > d_min else 0
    geometric = d_min * (1.0 + rel) ** np.arange(n_geo + 1)
    start = geometric[-1]
    n_uni = int(np.ceil((d_max - start) / step - 1e-12)) if d_max > start else 0
    nodes = np.concatenate([geometric, start + step * np.arange(1, n_uni + 1)])
    if nodes.size < 4:
        nodes = np.linspace(d_min, max(d_max, d_min + 3 * step), 4)
    return nodes


def _lagrange4(nodes: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4-point Lagrange interpolation in distance: first stencil node j (shape of d)
    and weights w (..., 4) of nodes j..j+3 (the two middle ones bracket d)."""
    j = np.clip(np.searchsorted(nodes, d, side="right") - 2, 0, nodes.size - 4)
    x = nodes[j[..., None] + np.arange(4)]
    w = np.ones(d.shape + (4,))
    for q in range(4):
        for p in range(4):
            if p != q:
                w[..., q] *= (d - x[..., p]) / (x[..., q] - x[..., p])
    return j, w


class _PairReceptances:
    """Coarse-grid receptances of every (receiver, sleeper) pair, stored whole
    (any ground model: :func:`_evaluate_ground`)."""

    bytes_per_element = 16  # the contiguous copy of a block

    def __init__(self, alpha: np.ndarray, n_receivers: int, n_sleepers: int):
        self.alpha = alpha.reshape(alpha.shape[0], n_receivers, n_sleepers)
        self.n_receivers = n_receivers
        self.nbytes = alpha.nbytes

    def block(self, rows, g: slice) -> np.ndarray:
        return np.ascontiguousarray(self.alpha[g, rows])


class _DistanceReceptances:
    """Coarse-grid receptances of an axisymmetric ground, which depend on the
    sleeper-receiver distance only: computed at the distinct distances
    (``exact``) or on distance grids per frequency chunk, and interpolated to
    the pairs of a block of receivers when the kernel asks for them."""

    bytes_per_element = 32  # the block and the interpolation's result before it is copied in

    def __init__(self, distance: np.ndarray, chunks: list, alphas: list, exact_index=None):
        self.distance = distance  # (n_r, n_s)
        self.n_receivers = distance.shape[0]
        self.chunks = chunks  # [(slice of the coarse grid, distance nodes)]
        self.alphas = alphas  # [(n_chunk, n_nodes)]
        self.exact_index = exact_index  # (n_r, n_s) node of each pair, or None
        self.nbytes = sum(a.nbytes for a in alphas) + distance.nbytes * (2 if exact_index is not None else 1)

    def block(self, rows, g: slice) -> np.ndarray:
        d = self.distance[rows]
        out = np.empty((g.stop - g.start,) + d.shape, dtype=complex)
        from railvib import _core

        for (sl, nodes), alpha in zip(self.chunks, self.alphas):
            lo, hi = max(sl.start, g.start), min(sl.stop, g.stop)
            if lo >= hi:
                continue
            a = alpha[lo - sl.start:hi - sl.start]
            target = out[lo - g.start:hi - g.start]
            if self.exact_index is not None:
                np.take(a, self.exact_index[rows], axis=1, out=target, mode="clip")
                continue
            j, w = _lagrange4(nodes, d)
            target[...] = _core.lagrange_interpolate_rows(
                a, j.ravel().astype(np.int64), w.reshape(-1, 4)).reshape(target.shape)
        return out


class _DistanceBlock:
    """One chunk of frequencies of an axisymmetric ground on distance nodes (picklable):
    the given ``nodes``, or the distance grid for the chunk's highest frequency."""

    def __init__(self, ground, options, nodes=None, d_range=None, step=None):
        self.ground, self.options, self.nodes = ground, options, nodes
        self.d_range, self.step = d_range, step

    def nodes_for(self, f_block) -> np.ndarray:
        if self.nodes is not None:
            return self.nodes
        assert self.d_range is not None and self.step is not None
        d_min, d_max = self.d_range
        return distance_grid(d_min, d_max, self.step(float(np.max(f_block))))

    def __call__(self, f_block):
        return np.asarray(self.ground.surface_receptance(f_block, self.nodes_for(f_block), component="zz",
                                                         **self.options))


class _WavelengthStep:
    """The automatic distance step for a frequency: the slowest wavelength / points per wavelength (picklable)."""

    def __init__(self, slowest_speed: float):
        self.slowest_speed = slowest_speed

    def __call__(self, f_max: float) -> float:
        return self.slowest_speed / (max(f_max, 1e-9) * DISTANCE_POINTS_PER_WAVELENGTH)


class _FixedStep:
    def __init__(self, step: float):
        self.step = step

    def __call__(self, f_max: float) -> float:
        return self.step


def _is_axisymmetric(ground, component: str) -> bool:
    """Whether the ground's ``component`` depends on the distance only (``surface_receptance(f, r)``)."""
    return component == "zz" and callable(getattr(ground, "surface_receptance", None))


def coarse_ground_receptances(ground, f, sleeper_x, receivers, component: str = "zz",
                              ground_options: dict | None = None, frequency_step: float | None = None,
                              distance_step: float | None = None, progress=None, executor=None,
                              cache: GroundCache | None = None):
    """The ground receptances of every sleeper-receiver pair on the coarse ground
    frequency grid, as a source of blocks for the coupling kernel.

    Returns ``(grid, source)``: ``grid`` the frequencies the ground was evaluated
    at (:func:`ground_frequency_grid`; None: every analysis frequency ``f``) and
    ``source.block(rows, g)`` the receptances (len(g), n_rows, n_sleepers), m/N,
    of receivers ``rows`` at grid points ``g``.

    For an axisymmetric ground (a ``surface_receptance(f, r)`` method and
    component ``"zz"``, as :class:`railvib.ground.layered.LayeredHalfspace`),
    the receptance depends on the distance r only: it is computed at the
    distinct distances when there are few (fewer than ``DISTANCE_GRID_SAVING``
    times the grid's points; ``distance_step=0`` always: the numbers of
    :func:`ground_mobilities` within the quadrature error, 64 frequencies per
    call instead of 8), and otherwise on a distance grid per
    chunk of ``DISTANCE_CHUNK`` frequencies, step ``min(step,
    DISTANCE_RELATIVE_STEP r)`` with ``step = distance_step`` or (None)
    the slowest wavelength at the chunk's highest frequency over
    ``DISTANCE_POINTS_PER_WAVELENGTH``, and interpolated to the pairs by
    4-point Lagrange polynomials.  Any other ground is evaluated at every pair
    (:func:`ground_mobilities`' evaluation) and stored whole.
    """
    f = v.frequencies("f", f)
    xs = v.array("sleeper_x", sleeper_x)
    pts = _receiver_points(receivers)
    options = ground_options or {}
    dx = pts[:, None, 0] - xs[None, :]
    dy = np.broadcast_to(pts[:, None, 1], dx.shape)
    distance = np.hypot(dx, dy)
    grid = ground_frequency_grid(f, float(np.max(distance)), getattr(ground, "slowest_wave_speed", None),
                                 frequency_step)
    f_eval = f if grid is None else grid
    if distance_step is not None:
        distance_step = v.non_negative("ground_distance_step", distance_step)
    if not _is_axisymmetric(ground, component):
        dxr, dyr = dx.ravel(), np.ascontiguousarray(dy).ravel()
        key = cache.key(ground, f_eval, dxr, dyr, component, options) if cache else None
        alpha = cache.get(key, shape=(f_eval.size, dxr.size)) if cache and key else None
        if alpha is None:
            alpha = _evaluate_ground(ground, f_eval, dxr, dyr, component, options, executor, progress)
            if cache and key:
                cache.put(key, alpha, cache.key_inputs(ground, f_eval, dxr, dyr, component, options))
        _require_finite_ground(alpha, f_eval)
        return grid, _PairReceptances(alpha, pts.shape[0], xs.size)
    unique, inverse = np.unique(distance, return_inverse=True)
    slowest = getattr(ground, "slowest_wave_speed", None)
    step = (_FixedStep(distance_step) if distance_step else
            _WavelengthStep(slowest) if slowest else None)
    d_range = (float(unique[0]), float(unique[-1]))
    exact = (distance_step == 0.0 or step is None or
             (distance_step is None and
              unique.size <= DISTANCE_GRID_SAVING * distance_grid(*d_range, step(f_eval[-1])).size))
    if exact:
        call = _DistanceBlock(ground, options, nodes=unique)
        # as many frequencies per call as on a distance grid: the layered ground's
        # Hankel transform builds its Bessel moments once per call (per group)
        chunk = DISTANCE_CHUNK
    else:
        if unique[0] == 0.0:
            raise ValueError("receivers: a receiver at a sleeper (distance 0) needs the exact distances "
                             "(ground_distance_step=0) and a disc load")
        call = _DistanceBlock(ground, options, d_range=d_range, step=step)
        chunk = DISTANCE_CHUNK
    slices = [slice(k0, min(k0 + chunk, f_eval.size)) for k0 in range(0, f_eval.size, chunk)]
    nodes = [call.nodes_for(f_eval[sl]) for sl in slices]
    sizes = np.array([(sl.stop - sl.start) * n.size for sl, n in zip(slices, nodes)])
    key = None
    if cache:
        all_nodes = np.concatenate(nodes)
        key = cache.key(ground, f_eval, all_nodes, sizes.astype(float), f"{component} at distances", options)
    flat = cache.get(key, shape=(int(sizes.sum()),)) if cache and key else None
    if flat is None:
        results = (executor.map(call, [f_eval[sl] for sl in slices]) if executor is not None
                   else map(call, (f_eval[sl] for sl in slices)))
        alphas = []
        for sl, n, block in zip(slices, nodes, results):
            if block.shape != (sl.stop - sl.start, n.size):
                raise ValueError(f"ground.surface_receptance returned shape {block.shape}, "
                                 f"expected {(sl.stop - sl.start, n.size)}")
            alphas.append(block)
            if progress:
                progress(sl.stop, f_eval.size)
        if cache and key:
            cache.put(key, np.concatenate([a.ravel() for a in alphas]),
                      cache.key_inputs(ground, f_eval, all_nodes, sizes, f"{component} at distances", options))
    else:
        bounds = np.concatenate([[0], np.cumsum(sizes)])
        alphas = [flat[b0:b1].reshape(sl.stop - sl.start, n.size)
                  for b0, b1, sl, n in zip(bounds[:-1], bounds[1:], slices, nodes)]
    for sl, a in zip(slices, alphas):
        _require_finite_ground(a, f_eval[sl])
    source = _DistanceReceptances(distance, list(zip(slices, nodes)), alphas,
                                  exact_index=inverse.reshape(distance.shape) if exact else None)
    return grid, source


def _require_finite_ground(alpha: np.ndarray, f: np.ndarray) -> None:
    """ValueError when a ground model returned NaN or inf receptances (naming the frequencies)."""
    bad = ~np.isfinite(alpha)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        raise ValueError(f"ground: the transfer receptances hold NaN or inf at {rows.size} of {f.size} "
                         f"frequencies ({_listed(f'{x:g} Hz' for x in f[rows])}); a ground model must "
                         "return finite values")


def _interpolation_weights(f: np.ndarray, grid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Coarse interval and fraction of each analysis frequency (as :func:`_interp_columns`);
    every frequency its own grid point at fraction 0 when ``grid`` is None."""
    if grid is None:
        return np.arange(f.size, dtype=np.int64), np.zeros(f.size)
    i = np.clip(np.searchsorted(grid, f) - 1, 0, grid.size - 2)
    t = np.clip((f - grid[i]) / (grid[i + 1] - grid[i]), 0.0, 1.0)
    return i.astype(np.int64), t


def _coupling_blocks(n_r: int, n_s: int, n_g: int, n_f: int, per_element: int, fixed: int,
                     budget: int) -> tuple[int, int]:
    """Receivers and coarse frequencies per block of the coupling within ``budget`` bytes."""
    avail = budget - fixed
    minimum = 2 * n_s * per_element + n_f * 16
    if avail < minimum:
        raise ValueError(f"memory_budget = {budget!r}: the coupling needs at least {fixed + minimum} bytes "
                         f"({fixed} for the force spectra and the ground's receptances, {minimum} for "
                         "one receiver's block)")
    rb = int(min(n_r, COUPLING_RECEIVER_BLOCK, max(1, avail // (n_g * n_s * per_element + n_f * 16))))
    n_gb = int(min(n_g, max(2, (avail - rb * n_f * 16) // (rb * n_s * per_element))))
    return rb, n_gb


def coupled_psd(F, f, grid, source, T: float, keep=(), memory_budget: int = COUPLING_MEMORY_BUDGET):
    """Receiver PSD ``|sum_i Y_i F_i|^2 / T`` with the ground on its coarse grid.

    The mobilities ``Y = i omega alpha`` are interpolated from ``grid`` to the
    analysis frequencies ``f`` inside the kernel (``railvib._core``), linearly
    in log-magnitude and unwrapped phase as :func:`ground_mobilities`, in blocks
    of receivers and coarse frequencies sized so that the working memory (the
    receptances of a block, one temporary, the block's spectra; plus the force
    spectra and the ground's receptances held by ``source``) stays within
    ``memory_budget`` bytes.  Nothing of size receivers x sleepers x analysis
    frequencies is stored.

    ``F`` (N, n_f) force spectra; ``source`` from :func:`coarse_ground_receptances`;
    ``keep`` receiver indices whose spectra V are returned too.
    Returns ``psd`` (n_r, n_f), (m/s)^2/Hz, and ``V`` (len(keep), n_f), m/s/Hz.
    """
    from railvib import _core

    budget = memory_budget_bytes(memory_budget)
    n_s, n_f = F.shape
    n_r = source.n_receivers
    Fk = np.ascontiguousarray(F.T)  # (n_f, N): the sleepers of a frequency contiguous
    interval, fraction = _interpolation_weights(f, grid)
    n_g = f.size if grid is None else grid.size
    n_int = max(1, n_g - 1)
    rb, n_gb = _coupling_blocks(n_r, n_s, n_g, n_f, source.bytes_per_element, 2 * Fk.nbytes + source.nbytes,
                                budget)
    iw = 1j * 2.0 * np.pi * f
    psd = np.empty((n_r, n_f))
    keep = np.asarray(keep, dtype=int)
    V_keep = np.empty((keep.size, n_f), dtype=complex)
    # coarse blocks: intervals i0..i1-1 use grid points i0..i1 (one shared with the next block)
    starts = list(range(0, n_int, max(1, n_gb - 1)))
    k_bounds = np.searchsorted(interval, starts + [n_int if grid is not None else n_g])
    for r0 in range(0, n_r, rb):
        rows = slice(r0, min(r0 + rb, n_r))
        for b, i0 in enumerate(starts):
            k0, k1 = int(k_bounds[b]), int(k_bounds[b + 1])
            if b == len(starts) - 1:
                k1 = n_f
            if k1 <= k0:
                continue
            i1 = min(n_g, int(interval[k1 - 1]) + 2)
            alpha = source.block(rows, slice(i0, i1))
            if grid is not None and np.any(alpha == 0):
                raise ValueError("ground: a zero transfer receptance cannot be interpolated in "
                                 "log-magnitude; use ground_frequency_step=0")
            with np.errstate(over="ignore", invalid="ignore"):
                V = _core.interpolated_rank1_sum(alpha, interval[k0:k1] - i0, fraction[k0:k1], Fk[k0:k1])
                V *= iw[k0:k1]
                psd[rows, k0:k1] = (V.real**2 + V.imag**2) / T
            sel = (keep >= rows.start) & (keep < rows.stop)
            if sel.any():
                V_keep[sel, k0:k1] = V[keep[sel] - rows.start]
    return psd, V_keep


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


def _log_polar_interpolation(f: np.ndarray, grid: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Receptances ``alpha`` (n_grid, m) on ``grid`` interpolated to ``f`` (n_f, m),
    linearly in log-magnitude and unwrapped phase (thesis ch. 2.3.2)."""
    if np.any(alpha == 0):
        raise ValueError("ground: a zero transfer receptance cannot be interpolated in "
                         "log-magnitude; use frequency_step=0")
    log_mag = np.log(np.abs(alpha))
    phase = np.unwrap(np.angle(alpha), axis=0)
    return np.exp(_interp_columns(f, grid, log_mag) + 1j * _interp_columns(f, grid, phase))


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
                      force_copies_before: int = 0, force_copies_after: int = 0,
                      ground_distance_step: float | None = None, velocity_receivers=None,
                      memory_budget: int = COUPLING_MEMORY_BUDGET) -> ReceiverResponse:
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
    ground_distance_step : float, optional
        For an axisymmetric ground (the layered half-space), the step of the
        distance grid its receptances are computed on and interpolated from,
        m (:func:`coarse_ground_receptances`): None automatic (the distinct
        distances unless there are many times more of them than grid points,
        as for thousands of receivers), 0 always the distinct distances, > 0 a grid of that step.
    velocity_receivers : sequence of int, optional
        Indices of the receivers whose velocity histories and mobilities are
        kept (``velocity``, ``mobility``; they cost n_fft resp. n_sleepers x
        n_grid values per receiver).  Default: all receivers when there are at
        most ``DETAILED_RECEIVERS``, none for more (a vibration map); ``[]`` none.
    memory_budget : int
        Working memory of the coupling, bytes (default 2 GiB,
        :func:`coupled_psd`): the mobilities stay on the ground's coarse
        frequency grid and are interpolated inside the kernel in blocks of
        receivers and frequencies, so the coupling's memory does not grow
        with the number of receivers beyond the results (the PSD, n_r x n_f).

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
    keep = _velocity_receivers(velocity_receivers, pts.shape[0])
    memory_budget = memory_budget_bytes(memory_budget)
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
        T = record_duration(time)  # the forces zero after their record (padded by the transform)
    if n_fft is None:
        n_fft = 1 << int(np.ceil(np.log2(2 * time.size)))
    # The spectrum's frequencies now, the transform after the ground evaluation: what the
    # ground is asked for does not depend on the forces (a study plans its grounds so).
    f_all = force_spectrum_frequencies(time, n_fft)
    n_f_all = f_all.size
    if bands.upper[-1] > f_all[-1]:
        raise ValueError(f"fmax = {fmax!r}: the top band reaches {bands.upper[-1]:.1f} Hz, above the "
                         f"Nyquist frequency {f_all[-1]:.1f} Hz of the pass-by time step")
    sel = np.nonzero((f_all >= bands.lower[0]) & (f_all <= bands.upper[-1]))[0]
    if sel.size < 2:
        raise ValueError(f"passby.time: record too short ({T} s) to resolve {fmin}-{fmax} Hz")
    f = f_all[sel]
    # Before the (long) ground evaluation: every band needs a spectral line.
    require_band_frequencies(f, bands)
    grid, source = coarse_ground_receptances(
        ground, f, sleeper_x, pts, component=component, ground_options=ground_options,
        frequency_step=ground_frequency_step, distance_step=ground_distance_step, progress=progress,
        executor=executor, cache=cache)
    # the forces as simulated (zero after their record: padded to n_fft by the transform)
    F = force_spectra(time[:forces.shape[1]], forces, n_fft=n_fft, lines=sel)[1]
    # Rank-1 coupling (S_FF of one pass-by has rank one): V = sum_i Y_i F_i,
    # S_ww = |V|^2 / T, as receiver_psd(method="rank1"), the mobilities
    # interpolated from the ground's grid inside the kernel.
    psd, V = coupled_psd(F, f, grid, source, T, keep=keep, memory_budget=memory_budget)
    _finite_result(psd, "receiver_response: velocity PSD", inputs=[("passby.sleeper_force", forces)],
                   cause=_overflow_cause(F=F, T=T))
    levels = _finite_levels(band_velocity_levels(f, psd, bands, reference), bands)
    f_grid = f if grid is None else grid
    Y = (1j * 2.0 * np.pi * f_grid)[:, None, None] * source.block(keep, slice(0, f_grid.size))
    Y = np.transpose(Y, (1, 2, 0))  # (n_kept, n_sleepers, n_grid), frequency-major in memory
    # Band-limited velocity history (mobilities zero outside the analysis
    # range) over the whole padded length: the response outlasts the forces
    # (propagation, ringing), so nothing of the energy is cut off.
    V_full = np.zeros((keep.size, n_f_all), dtype=complex)
    V_full[:, sel] = V
    with np.errstate(over="ignore", invalid="ignore"):
        velocity = (velocity_from_spectrum(V_full, n_fft, time[1] - time[0]) if keep.size
                    else np.zeros((0, n_fft)))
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
              "ground_frequency_step": ground_frequency_step, "ground_distance_step": ground_distance_step,
              "n_fft": int(n_fft), "component": component, "railvib_version": __version__,
              "force_copies_before": copies[0], "force_copies_after": copies[1],
              "loaded_sleepers": [float(sleeper_x[0]), float(sleeper_x[-1]), int(sleeper_x.size)]}
    return ReceiverResponse(frequency=f, receivers=pts, psd=psd, bands=bands, band_levels=levels,
                            band_levels_passage=passage, reference=reference, duration=T,
                            passage_time=t_v, time=time, velocity=velocity, mobility=Y,
                            sleeper_positions=sleeper_x, inputs=inputs, mobility_frequency=f_grid,
                            velocity_receivers=keep)


def _velocity_receivers(value, n_receivers: int) -> np.ndarray:
    """Validated indices of the receivers whose histories are kept (see :func:`receiver_response`)."""
    if value is None:
        return np.arange(n_receivers) if n_receivers <= DETAILED_RECEIVERS else np.arange(0)
    idx = np.asarray(value)
    if idx.size == 0:
        return np.arange(0)
    if (idx.dtype.kind not in "iu" or idx.ndim != 1 or np.any(idx < 0) or np.any(idx >= n_receivers)
            or np.unique(idx).size != idx.size):
        raise ValueError(f"velocity_receivers = {v._short(idx)}: must be "
                         f"distinct receiver indices from 0 to {n_receivers - 1}")
    return idx.astype(int)
