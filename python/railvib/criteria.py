"""Vibration criteria and human-response metrics for ground-borne vibration.

What is implemented, and from which clause or table
--------------------------------------------------
- ISO 8041:2005 frequency weightings (Table 3 parameter set; band-limiting,
  acceleration-velocity transition and upward-step factors, acceleration input),
  in particular **Wm** of ISO 2631-2:2003 (Annex A) for vibration in buildings,
  and Wb (BS 6841 / ISO 2631-4), Wk, Wd, ... for VDV.  See
  :func:`frequency_weighting`, :func:`wm_weighting`, :func:`apply_weighting`.
- ISO 2631-2:1989 base curves (vertical z, horizontal x/y, combined; Annex A,
  figures 2a, 2b, 3 and their tables) in third-octave r.m.s. acceleration or
  velocity, with the multiplying factors of Table 4 of that edition (continuous
  vibration).  :func:`iso2631_base_curve`.
- US FTA, *Transit Noise and Vibration Impact Assessment Manual* (FTA Report
  0123, September 2018): ground-borne vibration and noise impact criteria
  (Table 6-3 general assessment, Table 6-4 special buildings; Table 8-1 / 8-2
  of the 2006 edition FTA-VA-90-1003-06), VdB re 1 micro-inch/s, the event
  classes (Table 6-2), and the ground-borne noise estimate from floor vibration
  (Table 6-14) with the IEC 61672-1 A-weighting.  :func:`fta_criteria`,
  :func:`fta_event_class`, :func:`velocity_to_vdb`,
  :func:`fta_ground_borne_noise`, :func:`fta_ground_borne_noise_from_bands`.
- DIN 4150-2:1999 with the meter of DIN 45669-1:2010-09: KB weighting
  (f0 = 5.6 Hz, Formula (4)) with the 1-80 Hz band limitation (Formula (3)),
  running r.m.s. KB_F(t) with tau = 0.125 s (Formula (1)) and its maximum
  KB_Fmax.  :func:`kb_weighting`, :func:`kb_f`, :func:`kb_fmax`.
- Vibration dose value VDV (ISO 2631-1:1997 clause 6.3.2, eq. 8; used with Wb
  by BS 6472-1:2008).  :func:`vdv`.

Verification status of the numbers (none of the standards' own texts was at
hand; what each number was checked against is stated here, at the number and
in tests/test_criteria.py, which tests against the tabulated values)
-----------------------------------------------------------------------------
- ISO 8041 weightings: **verified**.  The Table 3 parameters agree with the
  table reproduced from ISO 8041 in the Larson Davis HVM200 Reference Manual
  (Table 3.1, "source: ISO 8041"), and :func:`frequency_weighting` reproduces
  every design-goal factor of ISO 8041-1:2017 Annex B, Tables B.1-B.9 (all nine
  weightings, 0.1 Hz to 398 Hz, 4 significant figures) and the Wm phases of
  Table B.9, as transcribed in the public test data of the ``phonometry``
  package (github.com/jmrplens/phonometry, tests/reference_data/vibration.py),
  to within the print rounding.
- VDV and the time-domain weighting filters: **verified** against the
  saw-tooth signal-burst indications of ISO 8041-1:2017 Table 8 (r.m.s. and
  VDV, Wb, Wk, Wm and band limiting, 1-16 cycles and continuous; same
  transcription), to 1 % (the standard allows 10 % / 12 %).
- ISO 2631-2:1989 base curves: **verified** against the third-octave
  reference tables (acceleration and velocity; z, x/y, combined) of
  AS 2670.2-1990 (identical to ISO 2631-2:1989) as typed into the public
  ``Moosevellous/Trace`` acoustics workbook (``Vibration.bas``; a secondary
  transcription), to the tables' print rounding; the z curve also against the
  "ISO baseline" of AISC Design Guide 11, fig. 2-1.  Multiplying factors 1 / 1.4 / 2 / 4 / 8 as in the same
  workbook; the upper day factor 4 (of "2 to 4") is **not verified**.
- FTA criteria: the frequent and infrequent columns of Table 6-3 agree with
  secondary reproductions of the FTA criteria (City of Ramsey EIS Table 24.8;
  DFW Northwest Corridor LRT EIS Table 3-25) and the 70 events/day boundary
  with the 2006 manual's chapter 8 text; the occasional column, Table 6-4, the
  30 events/day boundary and the ground-borne noise K values agree with an
  independent public transcription of FTA Report 0123 (github.com/naelolaiz/
  acoustic-spaces, src/acoustic_spaces/vibration.py) but were **not verified**
  against the manual's own text.  The A-weighting reproduces the IEC 61672-1
  table at the exact third-octave frequencies (10 Hz - 20 kHz, 0.1 dB).
- DIN 4150-2 KB (DIN 45669-1:2010-09 meter): f0 = 5.6 Hz, the band limitation
  and tau = 0.125 s as implemented from DIN 45669-1 in the ``phonometry``
  package (src/phonometry/vibration/immission/vibration_meter.py); KB_Fmax and
  KB_F reproduce the check values of DIN 45669-1 Table 9 and 6.2.3.12 (1 mm/s
  sine, 1 to 315 Hz) to +-1 in their last printed digit.  The Anhaltswerte
  A_u, A_o, A_r (DIN 4150-2 Table 1) and the clock-maximum KB_FTm / KB_FTr are
  not implemented.

Conventions: SI units; all weightings are complex frequency responses with the
project's ``exp(+1j omega t)`` time dependence, i.e. evaluated at
``s = 1j * 2 pi f``; r.m.s. values are in m/s or m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from railvib import _validate as v
from railvib import spectra

__all__ = [
    "WeightingParameters",
    "ISO8041_WEIGHTINGS",
    "frequency_weighting",
    "frequency_weighting_magnitude_db",
    "wm_weighting",
    "wm_weighting_magnitude_db",
    "weighting_zpk",
    "weighting_sos",
    "apply_weighting",
    "weighted_rms_from_psd",
    "iso2631_base_curve",
    "ISO2631_MULTIPLYING_FACTORS",
    "FTALimits",
    "FTACategory",
    "FTACriteria",
    "fta_criteria",
    "fta_event_class",
    "FTA_VELOCITY_REF",
    "velocity_to_vdb",
    "vdb_to_velocity",
    "a_weighting_db",
    "fta_ground_borne_noise",
    "fta_ground_borne_noise_from_bands",
    "KB_WORKING_RANGES",
    "kb_weighting",
    "kb_weighted_velocity",
    "running_rms",
    "kb_f",
    "kb_fmax",
    "vdv",
]


# ---------------------------------------------------------------------------
# ISO 8041 frequency weightings
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class WeightingParameters:
    """Parameters of an ISO 8041:2005 frequency weighting (Table 3), Hz.

    The same parameter set is kept in ISO 8041-1:2017 Table 3; the values in
    :data:`ISO8041_WEIGHTINGS` were checked against the copy of that table in
    the Larson Davis HVM200 Reference Manual (Table 3.1) and, through
    :func:`frequency_weighting`, against ISO 8041-1:2017 Annex B (see the module
    docstring).

    The weighting (acceleration input) is ``K * Hh * Hl * Ht * Hs`` with, for
    ``s = 1j omega`` and ``omega_n = 2 pi f_n``:

    - high-pass band limiting ``Hh = s^2 / (s^2 + omega1 s / Q1 + omega1^2)``
    - low-pass band limiting ``Hl = omega2^2 / (s^2 + omega2 s / Q2 + omega2^2)``
    - a-v transition ``Ht = (1 + s / omega3) / (1 + s / (Q4 omega4) + s^2 / omega4^2)``
    - upward step ``Hs = (s^2 + omega5 s / Q5 + omega5^2) / (s^2 + omega6 s / Q6 + omega6^2)``

    A frequency of ``math.inf`` removes the corresponding term (factor 1),
    as the dashes / infinity signs in the standard's table do.
    """

    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float = math.inf
    q5: float = 1.0
    f6: float = math.inf
    q6: float = 1.0
    gain: float = 1.0
    q1: float = 1.0 / math.sqrt(2.0)
    q2: float = 1.0 / math.sqrt(2.0)
    description: str = ""

    def __post_init__(self) -> None:
        for name in ("f1", "f2", "f3", "f4", "f5", "f6"):
            v.positive(name, getattr(self, name), allow_inf=True)
        for name in ("q1", "q2", "q4", "q5", "q6", "gain"):
            v.positive(name, getattr(self, name))
        if math.isinf(self.f5) != math.isinf(self.f6):
            raise ValueError(
                f"f5 = {self.f5!r}, f6 = {self.f6!r}: the upward step needs both finite or both inf"
            )


_INF = math.inf
_SQ = 1.0 / math.sqrt(2.0)
_WM_AV = 1.0 / (0.028 * 2.0 * math.pi)  # 5.684 Hz: a-v transition of Wm (time constant 0.028 s)

#: ISO 8041:2005 Table 3 weighting parameters (keys: lower-case weighting name).
#: Verified: parameters as in ISO 8041 Table 3 (reproduced in the Larson Davis
#: HVM200 manual, Table 3.1); resulting |W| and phase match ISO 8041-1:2017
#: Annex B Tables B.1-B.9 to 4 significant figures (tests/test_criteria.py).
ISO8041_WEIGHTINGS: Mapping[str, WeightingParameters] = MappingProxyType(
    {
        "wb": WeightingParameters(0.4, 100, 16, 16, 0.55, 2.5, 0.9, 4.0, 0.95, 1.024,
                                  description="Wb: vertical, BS 6841 / ISO 2631-4 / BS 6472-1 (VDV)"),
        "wc": WeightingParameters(0.4, 100, 8, 8, 0.63, description="Wc: seat-back x (ISO 2631-1)"),
        "wd": WeightingParameters(0.4, 100, 2, 2, 0.63, description="Wd: horizontal x, y (ISO 2631-1)"),
        "we": WeightingParameters(0.4, 100, 1, 1, 0.63, description="We: rotational (ISO 2631-1)"),
        "wf": WeightingParameters(0.08, 0.63, _INF, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80,
                                  description="Wf: motion sickness (ISO 2631-1)"),
        "wh": WeightingParameters(10 ** 0.8, 10 ** 3.1, 100 / (2 * math.pi), 100 / (2 * math.pi), 0.64,
                                  description="Wh: hand-arm (ISO 5349-1)"),
        "wj": WeightingParameters(0.4, 100, _INF, _INF, 1.0, 3.75, 0.91, 5.32, 0.91,
                                  description="Wj: vertical recumbent, head (ISO 2631-1)"),
        "wk": WeightingParameters(0.4, 100, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91,
                                  description="Wk: vertical z (ISO 2631-1)"),
        "wm": WeightingParameters(10 ** -0.1, 100, _WM_AV, _WM_AV, 0.5,
                                  description="Wm: buildings, any direction (ISO 2631-2:2003 Annex A)"),
    }
)


def _weighting_parameters(weighting: str | WeightingParameters) -> WeightingParameters:
    if isinstance(weighting, WeightingParameters):
        return weighting
    key = str(weighting).lower()
    v.one_of("weighting", key, tuple(ISO8041_WEIGHTINGS))
    return ISO8041_WEIGHTINGS[key]


def frequency_weighting(f: ArrayLike, weighting: str | WeightingParameters = "wm") -> np.ndarray:
    """Complex frequency response of an ISO 8041:2005 weighting (acceleration input).

    Implements ISO 8041:2005 clause 5.6 / Table 3 (the same definitions as
    ISO 2631-1:1997 Annex A and, for Wm, ISO 2631-2:2003 Annex A).

    Parameters
    ----------
    f : array_like
        Frequencies, Hz (>= 0; 0 gives the DC value, 0 for all band-limited weightings).
    weighting : str or WeightingParameters
        ``"wb", "wc", "wd", "we", "wf", "wh", "wj", "wk", "wm"`` or a parameter set.

    Returns
    -------
    ndarray of complex, same shape as ``f``: weighted / unweighted acceleration.
    """
    p = _weighting_parameters(weighting)
    f = np.asarray(f, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError(f"f = {v._short(f)}: frequencies must be finite and >= 0 Hz")
    s = 2j * np.pi * f
    w1, w2 = 2 * np.pi * p.f1, 2 * np.pi * p.f2
    h = s**2 / (s**2 + w1 / p.q1 * s + w1**2)
    h = h * (w2**2 / (s**2 + w2 / p.q2 * s + w2**2))
    if math.isfinite(p.f4):
        w4 = 2 * np.pi * p.f4
        num = 1.0 + s / (2 * np.pi * p.f3) if math.isfinite(p.f3) else 1.0
        h = h * num / (1.0 + s / (p.q4 * w4) + (s / w4) ** 2)
    if math.isfinite(p.f5):
        w5, w6 = 2 * np.pi * p.f5, 2 * np.pi * p.f6
        h = h * (s**2 + w5 / p.q5 * s + w5**2) / (s**2 + w6 / p.q6 * s + w6**2)
    return p.gain * h


def frequency_weighting_magnitude_db(f: ArrayLike, weighting: str | WeightingParameters = "wm") -> np.ndarray:
    """20 log10 |W(f)| of an ISO 8041 weighting, dB (re unweighted)."""
    return 20.0 * np.log10(np.abs(frequency_weighting(f, weighting)))


def wm_weighting(f: ArrayLike) -> np.ndarray:
    """Complex Wm weighting of ISO 2631-2:2003 (Annex A), acceleration input.

    Parameters from ISO 8041:2005 Table 3: f1 = 10^-0.1 Hz (0.794 Hz),
    f2 = 100 Hz, Q1 = Q2 = 1/sqrt(2) (band limiting, Butterworth);
    f3 = f4 = 1/(0.028 * 2 pi) Hz = 5.684 Hz, Q4 = 0.5 (a-v transition, which
    with Q4 = 0.5 and f3 = f4 reduces to 1 / (1 + 0.028 s)); no upward step;
    K = 1.  Above ~6 Hz the weighting is proportional to velocity.

    Verified: the parameters agree with ISO 8041 Table 3 as reproduced in the
    Larson Davis HVM200 Reference Manual (Table 3.1), and |Wm| and its phase
    reproduce ISO 8041-1:2017 Annex B Table B.9 at all 37 one-third-octave
    bands 10^(n/10) Hz, n = -10 ... 26 (e.g. 0.8329 at 1 Hz, 0.5819 at
    7.943 Hz, 0.06036 at 79.43 Hz), to the table's 4 significant figures.

    Multiply an acceleration spectrum by this to get the Wm-weighted acceleration.
    """
    return frequency_weighting(f, "wm")


def wm_weighting_magnitude_db(f: ArrayLike) -> np.ndarray:
    """20 log10 |Wm(f)|, dB.

    E.g. -1.59 dB at 1 Hz; at the exact band centres of ISO 8041-1:2017
    Table B.9, -4.70 dB at 7.943 Hz (factor 0.5819) and -24.38 dB at 79.43 Hz
    (factor 0.06036); at exactly 8 Hz and 80 Hz, -4.74 dB and -24.48 dB.
    """
    return frequency_weighting_magnitude_db(f, "wm")


def weighting_zpk(weighting: str | WeightingParameters = "wm"):
    """Analog zeros, poles (rad/s) and gain of an ISO 8041 weighting (same H as
    :func:`frequency_weighting`), for ``scipy.signal`` filter design."""
    p = _weighting_parameters(weighting)
    zeros: list[complex] = [0.0, 0.0]
    w1, w2 = 2 * np.pi * p.f1, 2 * np.pi * p.f2
    poles = list(np.roots([1.0, w1 / p.q1, w1**2])) + list(np.roots([1.0, w2 / p.q2, w2**2]))
    gain = p.gain * w2**2
    if math.isfinite(p.f4):
        w4 = 2 * np.pi * p.f4
        poles += list(np.roots([1.0, w4 / p.q4, w4**2]))
        gain *= w4**2
        if math.isfinite(p.f3):
            w3 = 2 * np.pi * p.f3
            zeros.append(-w3)
            gain /= w3
    if math.isfinite(p.f5):
        w5, w6 = 2 * np.pi * p.f5, 2 * np.pi * p.f6
        zeros += list(np.roots([1.0, w5 / p.q5, w5**2]))
        poles += list(np.roots([1.0, w6 / p.q6, w6**2]))
    return np.asarray(zeros, dtype=complex), np.asarray(poles, dtype=complex), float(gain)


def weighting_sos(weighting: str | WeightingParameters, fs: float) -> np.ndarray:
    """Digital second-order sections of an ISO 8041 weighting at sample rate ``fs`` (Hz).

    Bilinear transform (``scipy.signal.bilinear_zpk``) of the analog filter of
    :func:`weighting_zpk`, as in the informative realisation of ISO 8041.  The
    frequency warping error is ``(pi f / fs)^2 / 3`` relative in frequency
    (0.02 % at f = fs/40); use fs >= 10 x the highest frequency of interest.
    """
    fs = v.positive("fs", fs)
    z, p, k = weighting_zpk(weighting)
    from scipy import signal  # on use: its import takes 1.5-2 s
    zd, pd, kd = signal.bilinear_zpk(z, p, k, fs)
    return signal.zpk2sos(zd, pd, kd)


def _uniform_dt(t) -> tuple[np.ndarray, float]:
    t = v.array("t", t)
    if t.size < 2:
        raise ValueError("t: need at least 2 samples")
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * abs(dt.mean()):
        raise ValueError(f"t: must be uniformly spaced and increasing (dt from {dt.min()!r} to {dt.max()!r} s)")
    return t, float(dt.mean())


def _signal_for(t, x, name: str) -> tuple[np.ndarray, float]:
    t, dt = _uniform_dt(t)
    x = v.array(name, x, ndim=None)
    if x.shape[-1] != t.size:
        raise ValueError(f"{name}: last axis has {x.shape[-1]} samples, t has {t.size}")
    return x, dt


def apply_weighting(t: ArrayLike, x: ArrayLike, weighting: str | WeightingParameters = "wm",
                    method: str = "iir") -> np.ndarray:
    """Frequency-weight a time history (last axis) with an ISO 8041 weighting.

    Parameters
    ----------
    t : array (n,)
        Uniform sample times, s.
    x : array (..., n)
        Acceleration, m/s^2 (the weightings are defined for acceleration input).
    method : ``"iir"`` or ``"fft"``
        ``"iir"``: causal bilinear-transformed filter (:func:`weighting_sos`),
        as a measuring instrument would (start-up transients included).
        ``"fft"``: multiplication of the DFT by the exact analog response, i.e.
        the steady-state response of the periodically continued record; zero-pad
        the signal yourself if it is not periodic.
    """
    x, dt = _signal_for(t, x, "x")
    v.one_of("method", method, ("iir", "fft"))
    if method == "iir":
        from scipy import signal  # on use: its import takes 1.5-2 s
        return signal.sosfilt(weighting_sos(weighting, 1.0 / dt), x, axis=-1)
    n = x.shape[-1]
    f = np.fft.rfftfreq(n, dt)
    return np.fft.irfft(np.fft.rfft(x, axis=-1) * frequency_weighting(f, weighting), n, axis=-1)


def weighted_rms_from_psd(f: ArrayLike, psd: ArrayLike, weighting: str | WeightingParameters = "wm",
                          quantity: str = "velocity") -> np.ndarray:
    """Overall frequency-weighted r.m.s. acceleration, m/s^2, from a one-sided PSD.

    ``a_w = sqrt( integral |W(f)|^2 S_a(f) df )`` (ISO 2631-1:1997 eq. 1 in the
    frequency domain), with ``S_a = (2 pi f)^2 S_v`` when ``quantity="velocity"``
    (PSD in (m/s)^2/Hz) or ``S_a = psd`` for ``quantity="acceleration"``.
    Trapezoidal integration over the given grid; ``psd`` may have leading axes.
    """
    f = v.array("f", f, non_negative_values=True)
    psd = np.asarray(psd, dtype=float)
    if psd.shape[-1] != f.size or not np.all(np.isfinite(psd)):
        raise ValueError(f"psd: must be finite with last axis of length {f.size}")
    v.one_of("quantity", quantity, ("velocity", "acceleration"))
    s_a = psd * (2 * np.pi * f) ** 2 if quantity == "velocity" else psd
    return np.sqrt(np.trapezoid(np.abs(frequency_weighting(f, weighting)) ** 2 * s_a, f, axis=-1))


# ---------------------------------------------------------------------------
# ISO 2631-2:1989 base curves
# ---------------------------------------------------------------------------

#: Multiplying factors of ISO 2631-2:1989 Table 4 for continuous or intermittent
#: vibration (the same table gives much larger factors for transient vibration
#: excitation, which are not implemented here).  Where the standard gives a range
#: (residential, day: 2 to 4) the lower, more protective value is used; ``_high``
#: keys give the upper value.  Factor 1 is the base curve ("critical working
#: areas": hospital operating theatres, precision laboratories).
#:
#: Verification: the factors 1 (critical working areas), 1.4 (residential,
#: night), 2 (residential, day), 4 (office) and 8 (workshop) are those of the
#: AS 2670.2-1990 (= ISO 2631-2:1989) tool in the public ``Moosevellous/Trace``
#: acoustics workbook (``Vibration.bas``, ``frmAS2670``); 1 / 2 / 4 / 8 also agree
#: with the r.m.s. limits 0.005 / 0.010 / 0.020 / 0.040 m/s^2 (hospital /
#: residential / office / workshop) quoted from BS 6472-1:2008 / SCI P354
#: (gpalacios.es, "dynAPP comfort").  The upper day value 4 of the 2-to-4 range
#: was not found in any source.
ISO2631_MULTIPLYING_FACTORS: Mapping[str, float] = MappingProxyType(
    {
        "critical": 1.0,
        "base": 1.0,
        "residential_night": 1.4,
        "residential_day": 2.0,
        "residential_day_high": 4.0,
        "office": 4.0,
        "workshop": 8.0,
    }
)

# x/y (horizontal) base curve: 3.6e-3 m/s^2 for 1-2 Hz, 1.8e-3 f above (continuous at
# 2 Hz); see iso2631_base_curve for the tabulated values this reproduces.
_XY_PLATEAU = 3.6e-3
_XY_SLOPE = _XY_PLATEAU / 2.0


def _z_curve_acc(f: np.ndarray) -> np.ndarray:
    return np.where(f < 4.0, 1e-2 / np.sqrt(f), np.where(f <= 8.0, 5e-3, 6.25e-4 * f))


def _xy_curve_acc(f: np.ndarray) -> np.ndarray:
    return np.where(f <= 2.0, _XY_PLATEAU, _XY_SLOPE * f)


def _combined_curve_acc(f: np.ndarray) -> np.ndarray:
    # x/y plateau to 2 Hz, straight line (linear in f) to the z plateau at 8 Hz, z curve above.
    ramp = _XY_PLATEAU + (5e-3 - _XY_PLATEAU) * (f - 2.0) / 6.0
    return np.where(f <= 2.0, _XY_PLATEAU, np.where(f <= 8.0, ramp, 6.25e-4 * f))


def iso2631_base_curve(f: ArrayLike, axis: str = "z", quantity: str = "velocity",
                       multiplying_factor: float | str = 1.0) -> np.ndarray:
    """ISO 2631-2:1989 base curve (building vibration, 1-80 Hz), third-octave r.m.s.

    Acceleration base curves of ISO 2631-2:1989 Annex A (figures 2a, 2b and 3 and
    their tables of numerical values; identical in AS 2670.2-1990 and BS 6472:1992):

    - ``axis="z"`` (foot-to-head): a = 1e-2 / sqrt(f) m/s^2 for 1 <= f < 4 Hz,
      5e-3 m/s^2 for 4 <= f <= 8 Hz, 6.25e-4 f m/s^2 for 8 < f <= 80 Hz;
    - ``axis="xy"`` (horizontal): a = 3.6e-3 m/s^2 for 1 <= f <= 2 Hz,
      1.8e-3 f m/s^2 for 2 < f <= 80 Hz (velocity 0.287 mm/s, flat, above 2 Hz);
    - ``axis="combined"`` (posture unknown or varying, figure 3): the x/y
      plateau 3.6e-3 m/s^2 for 1-2 Hz, a straight line (linear in f) from
      3.6e-3 m/s^2 at 2 Hz to 5e-3 m/s^2 at 8 Hz, the z curve above 8 Hz.  It
      lies *below* both the z and the x/y curve between 2 and 8 Hz (it is not
      their lower envelope).

    Verification: every third-octave value of the standard's tables as
    transcribed in the public ``Moosevellous/Trace`` acoustics workbook
    (``Vibration.bas``, function ``AS2670_Curve``: acceleration and velocity,
    z, x/y and combined, 1-80 Hz) is reproduced to within the tables' print
    rounding (tests/test_criteria.py): to 0.6 %, except the z-axis values
    between 1.6 and 3.15 Hz, which the tables print to two figures
    (e.g. 8.0e-3 m/s^2 at 1.6 Hz, 1e-2 / sqrt(1.6) = 7.91e-3), to 1.3 %.  The
    z curve also matches the "ISO baseline" of AISC Design Guide 11, fig. 2-1
    (0.1 %g at 1 Hz, 0.05 %g from 4 to 8 Hz, 0.4 %g at 64 Hz).

    Velocity curves are ``a / (2 pi f)`` (so the z curve is 6.25e-4 / (2 pi)
    = 0.995e-4 m/s, flat from 8 to 80 Hz, as tabulated; in practice it is often
    quoted rounded as 1e-4 m/s = 0.1 mm/s, i.e. 100 dB re 1e-9 m/s; the rounded
    value is not used here).

    Parameters
    ----------
    f : array_like
        Band centre frequencies, Hz, in [1, 80] (the standard's range).
    axis : ``"z"``, ``"xy"`` or ``"combined"``
    quantity : ``"velocity"`` (m/s) or ``"acceleration"`` (m/s^2)
    multiplying_factor : float or str
        Number >= 1 or a key of :data:`ISO2631_MULTIPLYING_FACTORS`
        (e.g. ``"residential_night"`` = 1.4).
    """
    f = v.array("f", f, ndim=None)
    if np.any(f < 1.0 - 1e-9) or np.any(f > 80.0 * (1 + 1e-9)):
        raise ValueError(f"f = {v._short(f)}: ISO 2631-2:1989 base curves are defined for 1 <= f <= 80 Hz")
    v.one_of("axis", axis, ("z", "xy", "combined"))
    v.one_of("quantity", quantity, ("velocity", "acceleration"))
    if isinstance(multiplying_factor, str):
        v.one_of("multiplying_factor", multiplying_factor, tuple(ISO2631_MULTIPLYING_FACTORS))
        factor = ISO2631_MULTIPLYING_FACTORS[multiplying_factor]
    else:
        factor = v.in_range("multiplying_factor", multiplying_factor, 1.0, 1e4)
    if axis == "z":
        a = _z_curve_acc(f)
    elif axis == "xy":
        a = _xy_curve_acc(f)
    else:
        a = _combined_curve_acc(f)
    a = factor * a
    return a / (2 * np.pi * f) if quantity == "velocity" else a


# ---------------------------------------------------------------------------
# US FTA criteria
# ---------------------------------------------------------------------------

#: FTA vibration velocity reference: 1 micro-inch/s = 2.54e-8 m/s.
FTA_VELOCITY_REF = 2.54e-8


class FTALimits(NamedTuple):
    """Impact limits for frequent (> 70 events/day), occasional (30-70) and
    infrequent (< 30) events; ``None`` where the manual gives no limit."""

    frequent: float | None
    occasional: float | None
    infrequent: float | None


@dataclass(frozen=True)
class FTACategory:
    """One row of FTA 2018 Table 6-3 or 6-4: vibration limits in VdB re 1 micro-inch/s,
    ground-borne noise limits in dBA re 20 micro-Pa."""

    name: str
    description: str
    vibration_vdb: FTALimits
    noise_dba: FTALimits


@dataclass(frozen=True)
class FTACriteria:
    """FTA (2018) ground-borne vibration and noise impact criteria.

    ``general``: Table 6-3 (general assessment) land-use categories 1-3
    (Table 8-1 of the 2006 manual); event classes of Table 6-2;
    ``special``: Table 6-4 special buildings (the manual gives one column for
    frequent events and one for occasional or infrequent events; the latter
    fills both ``occasional`` and ``infrequent`` here).
    """

    general: Mapping[str, FTACategory]
    special: Mapping[str, FTACategory]
    reference_velocity: float = FTA_VELOCITY_REF
    source: str = ("FTA Transit Noise and Vibration Impact Assessment Manual, FTA Report No. 0123 "
                   "(Sept. 2018), Tables 6-3 and 6-4")
    event_classes: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({
        "frequent": "more than 70 vibration events of the same source per day",
        "occasional": "between 30 and 70 vibration events of the same source per day",
        "infrequent": "fewer than 30 vibration events of the same source per day",
    }))

    def limit(self, category: str, events: str = "frequent", quantity: str = "vibration") -> float | None:
        """The limit for a category key (general or special), event class and
        quantity (``"vibration"`` VdB or ``"noise"`` dBA)."""
        table = {**self.general, **self.special}
        v.one_of("category", category, tuple(table))
        v.one_of("events", events, FTALimits._fields)
        v.one_of("quantity", quantity, ("vibration", "noise"))
        row = table[category]
        limits = row.vibration_vdb if quantity == "vibration" else row.noise_dba
        return getattr(limits, events)


def fta_criteria() -> FTACriteria:
    """The FTA (2018) ground-borne vibration (VdB) and noise (dBA) impact criteria.

    FTA Report 0123 (2018) Table 6-3 (general assessment) and Table 6-4 (special
    buildings); the same values as Tables 8-1 and 8-2 of the 2006 manual
    (FTA-VA-90-1003-06).

    Verification: the frequent and infrequent columns of the general table
    (65 / 65, 72 / 80, 75 / 83 VdB; 35 / 43, 40 / 48 dBA) agree with secondary
    reproductions of the FTA criteria (City of Ramsey, MN, EIS Table 24.8;
    DFW Northwest Corridor LRT PE/EIS Table 3-25, both from the earlier FTA
    manual with two event classes).  The occasional column (75 / 78 VdB,
    38 / 43 dBA), the special-building values and the table numbers agree
    with an independent public transcription of FTA Report 0123
    (github.com/naelolaiz/acoustic-spaces, src/acoustic_spaces/vibration.py,
    ``CRITERIA`` / ``SPECIAL_BUILDINGS``), but were not checked against the
    manual's own text.

    Table 6-3 (general vibration assessment):

    ============================================  ==========  ===========
    Land use                                      GBV (VdB)   GBN (dBA)
                                                  F / O / I   F / O / I
    ============================================  ==========  ===========
    Cat. 1: low ambient vibration essential       65/65/65    -- (n/a)
    Cat. 2: residences, where people sleep        72/75/80    35/38/43
    Cat. 3: institutional, primarily daytime      75/78/83    40/43/48
    ============================================  ==========  ===========

    Table 6-4 (special buildings, frequent / occasional-or-infrequent):
    concert halls, TV and recording studios 65/65 VdB, 25/25 dBA;
    auditoriums 72/80 VdB, 30/38 dBA; theatres 72/80 VdB, 35/43 dBA.
    """
    F = FTALimits
    general = {
        "category_1": FTACategory("category_1", "Buildings where vibration would interfere with interior operations",
                                  F(65.0, 65.0, 65.0), F(None, None, None)),
        "category_2": FTACategory("category_2", "Residences and buildings where people normally sleep",
                                  F(72.0, 75.0, 80.0), F(35.0, 38.0, 43.0)),
        "category_3": FTACategory("category_3", "Institutional land uses with primarily daytime use",
                                  F(75.0, 78.0, 83.0), F(40.0, 43.0, 48.0)),
    }
    special = {
        "concert_hall": FTACategory("concert_hall", "Concert halls", F(65.0, 65.0, 65.0), F(25.0, 25.0, 25.0)),
        "tv_studio": FTACategory("tv_studio", "TV studios", F(65.0, 65.0, 65.0), F(25.0, 25.0, 25.0)),
        "recording_studio": FTACategory("recording_studio", "Recording studios",
                                        F(65.0, 65.0, 65.0), F(25.0, 25.0, 25.0)),
        "auditorium": FTACategory("auditorium", "Auditoriums", F(72.0, 80.0, 80.0), F(30.0, 38.0, 38.0)),
        "theater": FTACategory("theater", "Theaters", F(72.0, 80.0, 80.0), F(35.0, 43.0, 43.0)),
    }
    return FTACriteria(MappingProxyType(general), MappingProxyType(special))


def fta_event_class(events_per_day: float) -> str:
    """FTA event class: ``"frequent"`` (> 70/day), ``"occasional"`` (30-70), ``"infrequent"`` (< 30).

    FTA Report 0123 (2018) Table 6-2 / footnotes of Table 6-3.  The "more than
    70 events per day" definition of frequent events is in the 2006 manual's
    chapter 8 text (and in the secondary reproductions cited at
    :func:`fta_criteria`); the 30/day lower bound of the occasional class agrees
    with the independent transcription cited there (``events``: occasional from
    30 to 70), not checked against the manual's own text.
    """
    n = v.non_negative("events_per_day", events_per_day)
    if n > 70:
        return "frequent"
    return "occasional" if n >= 30 else "infrequent"


def velocity_to_vdb(velocity_rms: ArrayLike) -> np.ndarray:
    """FTA vibration velocity level L_v = 20 log10(v_rms / 1 micro-inch/s), VdB (v in m/s)."""
    return 20.0 * np.log10(np.abs(np.asarray(velocity_rms, dtype=float)) / FTA_VELOCITY_REF)


def vdb_to_velocity(level_vdb: ArrayLike) -> np.ndarray:
    """Inverse of :func:`velocity_to_vdb`: r.m.s. velocity in m/s."""
    return FTA_VELOCITY_REF * 10.0 ** (np.asarray(level_vdb, dtype=float) / 20.0)


def a_weighting_db(f: ArrayLike) -> np.ndarray:
    """A-weighting of IEC 61672-1:2013 (Annex E, eq. E.6), dB, normalised to 0 dB at 1 kHz.

    Reproduces the standard's table of A-weighting values at the exact
    third-octave frequencies 1000 * 10^(n/10) Hz, e.g. -70.4 dB at 10 Hz,
    -39.4 dB at 31.5 Hz, -26.2 dB at 63 Hz, -16.1 dB at 125 Hz, 0.0 dB at 1 kHz,
    +1.3 dB at 2.5 kHz (tests/test_criteria.py, 10 Hz - 20 kHz, 0.1 dB).
    """
    f = v.array("f", f, ndim=None, positive_values=True)
    f1, f2, f3, f4 = 20.598997, 107.65265, 737.86223, 12194.217
    ra = (f4**2 * f**4) / ((f**2 + f1**2) * np.sqrt((f**2 + f2**2) * (f**2 + f3**2)) * (f**2 + f4**2))
    return 20.0 * np.log10(ra) + 2.0


#: FTA (2018) adjustment from floor vibration (VdB) to A-weighted ground-borne
#: noise (dBA): L_A = L_v + K, by the frequency of the vibration spectrum peak
#: (FTA Report 0123 Table 6-14, General Vibration Assessment; Table 10-1
#: "conversion to ground-borne noise" of the 2006 manual).  Agrees with the
#: independent transcription cited at :func:`fta_criteria` (``NOISE_DB``);
#: not checked against the manual's own text.
_FTA_GBN_K = MappingProxyType({"low": -50.0, "typical": -35.0, "high": -20.0})


def fta_ground_borne_noise(level_vdb: ArrayLike, spectrum: str = "typical") -> np.ndarray:
    """A-weighted ground-borne noise from the floor vibration level, FTA (2018) general assessment.

    ``L_A = L_v + K`` with L_v in VdB re 1 micro-inch/s and L_A in dBA re 20 micro-Pa;
    K = -50 dB for low-frequency spectra (peak < 30 Hz), -35 dB for typical
    spectra (peak 30-60 Hz), -20 dB for high-frequency spectra (peak > 60 Hz)
    (FTA 2018 Table 6-14, General Vibration Assessment, "conversion to
    ground-borne noise").  The K values combine the radiation from the room
    surfaces with the A-weighting near the spectrum peak: with L_p ~ L_v they
    are A(20 Hz) = -50.5, A(40 Hz) = -34.6, A(100 Hz) = -19.1 dB; the
    independent transcription of the manual cited at :func:`fta_criteria`
    reads them as A(25 / 50 / 125 Hz) with L_p ~ L_v - 5 dB.  The K values
    agree with that transcription, not checked against the manual's own text.
    """
    v.one_of("spectrum", spectrum, tuple(_FTA_GBN_K))
    return np.asarray(level_vdb, dtype=float) + _FTA_GBN_K[spectrum]


def fta_ground_borne_noise_from_bands(band_centres: ArrayLike, level_vdb_bands: ArrayLike,
                                      radiation_adjustment_db: float = 0.0):
    """A-weighted ground-borne noise from third-octave floor-vibration levels (FTA detailed analysis).

    ``L_A = 10 log10 sum_i 10^((L_v,i + K_rad + A(f_i)) / 10)`` with L_v,i in
    VdB re 1 micro-inch/s, K_rad the radiation adjustment (0 dB for typical
    rooms: sound pressure level re 20 micro-Pa ~ velocity level re 1 micro-inch/s)
    and A(f) the IEC 61672-1 A-weighting at the band centres.  Levels over the
    last axis.  (The independent transcription of FTA Report 0123 cited at
    :func:`fta_criteria` takes the unweighted sound level as "approximately
    5 dB" below the surface vibration level, i.e. ``radiation_adjustment_db=-5``;
    not checked against the manual's own text, so the default stays 0 dB.)
    """
    a = a_weighting_db(band_centres)
    lv = np.asarray(level_vdb_bands, dtype=float)
    if lv.shape[-1] != a.size:
        raise ValueError(f"level_vdb_bands: last axis has {lv.shape[-1]} bands, band_centres has {a.size}")
    k = v.finite("radiation_adjustment_db", radiation_adjustment_db)
    return spectra.energy_sum_db(lv + k + a)


# ---------------------------------------------------------------------------
# DIN 4150-2 KB values (meter of DIN 45669-1)
# ---------------------------------------------------------------------------

# DIN 4150-2:1999 sec. 3 / DIN 45669-1:2010-09 5.2.3 Formula (4): KB corner f0 = 5.6 Hz;
# DIN 4150-2:1999 / DIN 45669-1:2010-09 Formula (1): running r.m.s. time constant 0.125 s.
# Checked against DIN 45669-1:2010-09 (as implemented and transcribed in the public
# phonometry package, src/phonometry/vibration/immission/vibration_meter.py) and the
# Table 9 check values reproduced in tests/test_criteria.py.
_KB_F0 = 5.6  # Hz
_KB_TAU = 0.125  # s

#: Working ranges (f_u, f_o) of the KB meter, Hz, DIN 45669-1:2010-09 5.2.3.1:
#: ``"building"`` (1-80 Hz, the range of DIN 4150-2) and ``"railway"`` (4-315 Hz,
#: DIN 45672-1).  The band limitation (Formula (3)) is a 2nd-order Butterworth
#: high-pass at 0.8 f_u and a 2nd-order Butterworth low-pass at f_o / 0.8.
KB_WORKING_RANGES: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"building": (1.0, 80.0), "railway": (4.0, 315.0)}
)
_KB_BAND_CORNER = 0.8


def _kb_band_corners(working_range: str) -> tuple[float, float]:
    v.one_of("working_range", working_range, tuple(KB_WORKING_RANGES))
    f_u, f_o = KB_WORKING_RANGES[working_range]
    return _KB_BAND_CORNER * f_u, f_o / _KB_BAND_CORNER


def kb_weighting(f: ArrayLike, working_range: str | None = None) -> np.ndarray:
    """DIN 4150-2:1999 KB frequency weighting, complex, applied to velocity.

    ``H_KB(f) = (1j f / f0) / (1 + 1j f / f0) = 1 / (1 - 1j f0 / f)`` with
    f0 = 5.6 Hz: a first-order high-pass, magnitude ``1 / sqrt(1 + (f0 / f)^2)``
    (DIN 4150-2:1999 sec. 3; DIN 45669-1:2010-09 Formula (4), whose complex form
    fixes the phase: +45 deg at f0).  E.g. |H| = 0.1758 at 1 Hz, 0.7071 at 5.6 Hz,
    0.9975 at 80 Hz.

    ``working_range=None`` (default) gives this weighting term alone.
    ``working_range="building"`` (1-80 Hz) or ``"railway"`` (4-315 Hz)
    multiplies it by the band limitation of the standardised meter
    (DIN 45669-1:2010-09 Formula (3): 2nd-order Butterworth high-pass at
    0.8 f_u, low-pass at f_o / 0.8), which is the complete KB response that
    :func:`kb_f` / :func:`kb_fmax` use by default.
    """
    f = np.asarray(f, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError(f"f = {v._short(f)}: frequencies must be finite and >= 0 Hz")
    x = 1j * f / _KB_F0
    h = x / (1.0 + x)
    if working_range is not None:
        f_hp, f_lp = _kb_band_corners(working_range)
        s_hp, s_lp = 1j * f / f_hp, 1j * f / f_lp
        h = h * s_hp**2 / (s_hp**2 + math.sqrt(2.0) * s_hp + 1.0) / (s_lp**2 + math.sqrt(2.0) * s_lp + 1.0)
    return h


def _kb_sos(fs: float, working_range: str | None) -> np.ndarray:
    # Bilinear transform of the analog zpk of kb_weighting (s in rad/s).
    w0 = 2 * np.pi * _KB_F0
    zeros: list[complex] = [0.0]
    poles: list[complex] = [-w0]
    gain = 1.0
    if working_range is not None:
        f_hp, f_lp = _kb_band_corners(working_range)
        if fs <= 2.0 * KB_WORKING_RANGES[working_range][1]:
            raise ValueError(f"t: sample rate {fs:g} Hz too low for the {working_range!r} KB working range "
                             f"(need > {2.0 * KB_WORKING_RANGES[working_range][1]:g} Hz)")
        w_hp, w_lp = 2 * np.pi * f_hp, 2 * np.pi * f_lp
        zeros += [0.0, 0.0]
        poles += list(np.roots([1.0, math.sqrt(2.0) * w_hp, w_hp**2]))
        poles += list(np.roots([1.0, math.sqrt(2.0) * w_lp, w_lp**2]))
        gain = w_lp**2
    from scipy import signal  # on use: its import takes 1.5-2 s
    zd, pd, kd = signal.bilinear_zpk(np.asarray(zeros, dtype=complex), np.asarray(poles, dtype=complex), gain, fs)
    return signal.zpk2sos(zd, pd, kd)


def kb_weighted_velocity(t: ArrayLike, velocity: ArrayLike, method: str = "iir",
                         working_range: str | None = "building") -> np.ndarray:
    """KB(t): velocity (m/s) weighted with :func:`kb_weighting` (same ``working_range``).

    ``working_range="building"`` (default): the KB signal of the DIN 45669-1
    meter for DIN 4150-2 (band-limited 1-80 Hz); ``None``: the weighting term only.
    ``method="iir"``: bilinear transform of the analog filter (causal, starting
    from rest; needs a sample rate above 2 f_o when band-limited);
    ``"fft"``: exact response of the periodically continued record.
    """
    x, dt = _signal_for(t, velocity, "velocity")
    v.one_of("method", method, ("iir", "fft"))
    if working_range is not None:
        _kb_band_corners(working_range)
    if method == "fft":
        n = x.shape[-1]
        f = np.fft.rfftfreq(n, dt)
        return np.fft.irfft(np.fft.rfft(x, axis=-1) * kb_weighting(f, working_range), n, axis=-1)
    from scipy import signal  # on use: its import takes 1.5-2 s
    return signal.sosfilt(_kb_sos(1.0 / dt, working_range), x, axis=-1)


def running_rms(t: ArrayLike, x: ArrayLike, tau: float) -> np.ndarray:
    """Exponential running r.m.s. ``sqrt( (1/tau) int_0^t exp(-(t - xi)/tau) x(xi)^2 dxi )``.

    Discretised exactly for a piecewise-constant x^2 held over each sample
    interval: ``m_n = a m_{n-1} + (1 - a) x_n^2``, ``a = exp(-dt / tau)``,
    starting from rest (so a constant x^2 = c gives c (1 - exp(-t_n/tau)) with
    t_n = (n + 1) dt).  Last axis is time.
    """
    x, dt = _signal_for(t, x, "x")
    tau = v.positive("tau", tau)
    a = math.exp(-dt / tau)
    return np.sqrt(np.maximum(_exponential_average(x * x, a), 0.0))


def _exponential_average(y: np.ndarray, a: float) -> np.ndarray:
    """``m_n = a m_{n-1} + (1 - a) y_n`` along the last axis from ``m_{-1} = 0``, for y >= 0.

    In blocks of B samples (``a^-B <= e``): inside a block
    ``m_{j} = a^{j+1} m_{-1} + (1 - a) a^j cumsum(a^-i y_i)_j`` (sums of positive
    terms, so to ~B eps relative), and the blocks' last values carried from one to the
    next; the same as the recursion filtered sample by sample (``scipy.signal.lfilter``,
    whose import takes 1.5-2 s) to about 1e-13 relative.
    """
    n = y.shape[-1]
    block = int(max(1, min(n, 1.0 / -math.log(a) if a < 1.0 else n)))
    n_blocks = -(-n // block)
    padded = np.zeros(y.shape[:-1] + (n_blocks * block,))
    padded[..., :n] = y
    blocks = padded.reshape(y.shape[:-1] + (n_blocks, block))
    j = np.arange(block)
    within = (1.0 - a) * a ** j * np.cumsum(blocks * a ** -j, axis=-1)  # from rest in each block
    carried = a ** (j + 1)  # what the value before the block contributes, per unit
    out = np.empty_like(blocks)
    before = np.zeros(y.shape[:-1])
    for b in range(n_blocks):
        out[..., b, :] = within[..., b, :] + carried * before[..., None]
        before = out[..., b, -1]
    return out.reshape(padded.shape)[..., :n]


def kb_f(t: ArrayLike, velocity: ArrayLike, tau: float = _KB_TAU, method: str = "iir",
         working_range: str | None = "building") -> np.ndarray:
    """DIN 4150-2:1999 KB_F(t): KB-weighted velocity, running r.m.s. with tau = 0.125 s.

    DIN 45669-1:2010-09 Formula (1) (the "Fast" time weighting of DIN 4150-2):
    ``KB_F(t) = sqrt( (1/tau) int_0^t exp(-(t - xi)/tau) KB(xi)^2 dxi )`` of the
    KB signal of :func:`kb_weighted_velocity`.  For a steady sine of amplitude
    A the mean square settles to ``(A |H|)^2 / 2`` with a ripple at twice the
    frequency of relative amplitude ``1 / sqrt(1 + (4 pi f tau)^2)``.

    Parameters
    ----------
    t : array (n,)
        Uniform sample times, s.
    velocity : array (..., n)
        Vibration velocity, m/s (the standard states KB values, dimensionless,
        as the velocity in mm/s; KB here is in m/s).
    tau : float
        Time constant, s (0.125 s, "Fast").
    method, working_range : see :func:`kb_weighted_velocity` (default: the
        band-limited 1-80 Hz meter of DIN 45669-1 used by DIN 4150-2).
    """
    return running_rms(t, kb_weighted_velocity(t, velocity, method=method, working_range=working_range), tau)


def kb_fmax(t: ArrayLike, velocity: ArrayLike, tau: float = _KB_TAU, method: str = "iir",
            working_range: str | None = "building") -> np.ndarray:
    """DIN 4150-2:1999 KB_Fmax (maximale bewertete Schwingstaerke): maximum of
    :func:`kb_f` over the record (last axis), m/s.

    Checked against the KB_Fmax check values of DIN 45669-1:2010-09 Table 9
    (1 mm/s sine: 0.130 at 1 Hz, 0.528 at 5.6 Hz, 0.700 at 31.5 Hz, 0.597 at
    80 Hz, 0.071 at 315 Hz) and the reference value 0.680 at 16 Hz
    (6.2.3.12), tests/test_criteria.py.
    """
    return np.max(kb_f(t, velocity, tau=tau, method=method, working_range=working_range), axis=-1)


# ---------------------------------------------------------------------------
# VDV
# ---------------------------------------------------------------------------


def vdv(t: ArrayLike, acceleration: ArrayLike, weighting: str | WeightingParameters | None = "wb",
        method: str = "iir") -> np.ndarray:
    """Vibration dose value ``VDV = ( int a_w(t)^4 dt )^(1/4)``, m/s^1.75.

    ISO 2631-1:1997 clause 6.3.2 eq. (8); BS 6472-1:2008 evaluates it with the
    Wb weighting for vertical vibration in buildings.  The weighting is applied
    in the time domain by :func:`apply_weighting` (``method="iir"``: causal
    bilinear-transformed ISO 8041 filter; ``"fft"``: exact analog response of
    the periodically continued record); ``weighting=None`` uses the signal as
    given (already weighted).  The integral is the rectangle sum ``dt sum a^4``.

    Verified against the VDV column of ISO 8041-1:2017 Table 8 (saw-tooth
    signal bursts of Table 6 through Wb, Wk, Wm and the band limiting, e.g.
    Wb: 0.342 m/s^1.75 for one cycle per burst, 1.22 m/s^1.75 continuous;
    Wm: 0.165 and 0.52), to 1 % with ``method="iir"`` (tests/test_criteria.py).
    For a constant sine of amplitude A over T, ``VDV = A |W| (3 T / 8)^(1/4)``.
    """
    x, dt = _signal_for(t, acceleration, "acceleration")
    if weighting is not None:
        x = apply_weighting(t, x, weighting, method=method)
    return (dt * np.sum(x**4, axis=-1)) ** 0.25
