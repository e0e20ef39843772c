"""Wheel/rail contact: Hertz contact and the analytical contact force (thesis ch. 3.2.1).

Hertz contact (thesis eqs. 3.23-3.26, after Thompson, *Railway Noise and
Vibration*, ref. [10] of the thesis)
--------------------------------------------------------------------------
Two bodies of the same elastic material (plane-strain modulus
``E' = E / (1 - nu^2)``) touch with principal relative curvatures

    A = (1/R_w  + 1/R_r ) / 2     (rolling direction x, semi-axis a)
    B = (1/R_wt + 1/R_rt) / 2     (transverse direction y, semi-axis b)

and ``1/R0 = A + B`` (eq. 3.24, the printed ``R_w t`` is the transverse wheel
radius R_wt).  With the length ``L = (3 F0 R0 / (2 E'))^(1/3)``:

    a = sigma1 L,  b = sigma2 L                          (3.23a, b)
    approach delta0 = xi / (2 R0) * L^2                  (3.25, corrected)
    1 / K_H = d delta / dF = (xi/2) (2 / (3 E'^2 F0 R0))^(1/3)   (3.26)

Eq. 3.25 as printed in the thesis has ``L`` to the power 1, which is
dimensionless once divided by R0; the approach is a length only with ``L^2``,
i.e. the exponent 2/3 on the bracket ``(3 F0 R0 / (2 E'))``.  Eq. 3.26 is
exactly the derivative of the corrected 3.25: delta ~ F^(2/3) gives
d delta / dF = (2/3) delta / F = (xi/2) (2/3)^(1/3) (E'^2 F0 R0)^(-1/3).
The nonlinear law is ``F = C_H delta^(3/2)`` with
``C_H = (2 E' / 3) sqrt(R0) (xi/2)^(-3/2)``, and ``K_H = 1.5 C_H delta0^(1/2)
= 1.5 F0 / delta0``.

The coefficients come from the exact Hertz solution (Johnson, *Contact
Mechanics*, ch. 4).  For the long semi-axis ``l``, short ``s``, ratio
``rho = l / s >= 1``, ``e^2 = 1 - 1/rho^2`` and complete elliptic integrals
``K(e), E(e)``:

    large curvature / small curvature = (rho^2 E - K) / (K - E)
                                      = R_D(0, 1, 1-e^2) / R_D(0, 1-e^2, 1)
    sigma_short = (2 E(e) / (pi rho))^(1/3),  sigma_long = rho sigma_short
    xi / 2      = 2 K(e) / (pi sigma_long)

(the long semi-axis lies across the direction of larger relative curvature).
These are the classical Johnson/Timoshenko results rewritten in the thesis
normalisation; no other mapping is needed: at g = 2 they give sigma1 = 1.4556,
sigma2 = 0.7278, xi/2 = 0.9432 against the thesis's tabulated 1.4536, 0.7285,
0.9436 (differences 0.14 %, 0.10 %, 0.04 %, table rounding/interpolation).
For a sphere on a plane (g = 1) all three are 1: ``a = L = (3 F R / (4 E*))^(1/3)``
with ``E* = E'/2`` and ``delta0 = a^2 / R``.

Contact force (thesis eq. 3.14)
-------------------------------
``F = 1j omega r / (Y_r + Y_w + Y_c)`` with all three the ordinary driving-point
mobilities (m/s/N, downward positive, see :mod:`railvib.vehicle` for why the
wheel mobility enters with a plus sign) and ``r`` the roughness amplitude (m)
at the contact; ``F`` is the dynamic contact force (compression positive), N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, special

from railvib import _validate as v
from railvib import spectra

__all__ = [
    "HertzCoefficients",
    "HertzContact",
    "hertz",
    "hertz_coefficients",
    "hertz_curvature_ratio",
    "hertz_ellipse_ratio",
    "contact_mobility",
    "contact_force",
    "contact_force_psd",
    "contact_force_band_levels",
]


class HertzCoefficients(NamedTuple):
    """Hertz ellipse coefficients in the thesis normalisation (eqs. 3.23, 3.25).

    sigma1 : a / L (rolling direction); sigma2 : b / L (transverse);
    xi : approach coefficient, delta0 = xi / (2 R0) * L^2 (the thesis tabulates xi/2).
    """

    sigma1: np.ndarray | float
    sigma2: np.ndarray | float
    xi: np.ndarray | float


def _axis_ratio_squared(ellipse_ratio: np.ndarray) -> np.ndarray:
    """p = (short / long)^2 = 1 - e^2 for g = a/b."""
    return np.where(ellipse_ratio >= 1.0, 1.0 / ellipse_ratio**2, ellipse_ratio**2)


def hertz_coefficients(ellipse_ratio: ArrayLike) -> HertzCoefficients:
    """sigma1, sigma2 and xi of the thesis eqs. 3.23 and 3.25 for g = a / b.

    Computed from complete elliptic integrals (scipy.special.ellipe,
    ellipkm1), not from a table.

    Parameters
    ----------
    ellipse_ratio : float or array
        g = a / b, ratio of the semi-axis in the rolling direction to the
        transverse one (> 0; g = 1 is a circle; g < 1 when the ellipse is
        longer across the rail).

    Returns
    -------
    HertzCoefficients
        Arrays (or floats for scalar input) sigma1, sigma2, xi, dimensionless.
    """
    scalar = np.ndim(ellipse_ratio) == 0
    g = v.array("ellipse_ratio", ellipse_ratio, ndim=None, positive_values=True)
    p = _axis_ratio_squared(g)
    rho = 1.0 / np.sqrt(p)  # long / short >= 1
    sigma_short = np.cbrt(2.0 * special.ellipe(1.0 - p) / (np.pi * rho))
    sigma_long = rho * sigma_short
    xi = 2.0 * 2.0 * special.ellipkm1(p) / (np.pi * sigma_long)
    sigma1 = np.where(g >= 1.0, sigma_long, sigma_short)
    sigma2 = np.where(g >= 1.0, sigma_short, sigma_long)
    if scalar:
        return HertzCoefficients(float(sigma1), float(sigma2), float(xi))
    return HertzCoefficients(sigma1, sigma2, xi)


def _curvature_ratio_long(p):
    """(large curvature)/(small curvature) >= 1 for (short/long axis)^2 = p in (0, 1]."""
    return special.elliprd(0.0, 1.0, p) / special.elliprd(0.0, p, 1.0)


def hertz_curvature_ratio(ellipse_ratio: ArrayLike):
    """Curvature ratio B / A (transverse / rolling) that gives the ellipse ratio g = a / b.

    B / A = (g^2 E(e) - K(e)) / (K(e) - E(e)) for g >= 1 (e^2 = 1 - 1/g^2),
    evaluated stably as R_D(0, 1, 1/g^2) / R_D(0, 1/g^2, 1) (Carlson), and the
    reciprocal relation for g < 1.  Increasing in g; 1 at g = 1.
    """
    scalar = np.ndim(ellipse_ratio) == 0
    g = v.array("ellipse_ratio", ellipse_ratio, ndim=None, positive_values=True)
    r = _curvature_ratio_long(_axis_ratio_squared(g))
    out = np.where(g >= 1.0, r, 1.0 / r)
    return float(out) if scalar else out


def _solve_axis_ratio_squared(q: float) -> float:
    """p in (0, 1] with _curvature_ratio_long(p) = q >= 1."""
    if q == 1.0:
        return 1.0
    log_q = math.log(q)

    def residual(x: float) -> float:
        return math.log(float(_curvature_ratio_long(math.exp(x)))) - log_q

    lower = -1.0
    while residual(lower) <= 0.0:
        lower *= 2.0
        if lower < -600.0:
            raise ValueError(f"curvature_ratio = {q!r}: too extreme for a Hertz ellipse")
    x = optimize.brentq(residual, lower, 0.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    return math.exp(x)


def hertz_ellipse_ratio(curvature_ratio: ArrayLike):
    """Ellipse ratio g = a / b for a curvature ratio B / A (inverse of :func:`hertz_curvature_ratio`).

    Parameters
    ----------
    curvature_ratio : float or array
        B / A, relative curvature across the rail over that in the rolling
        direction (> 0).

    Returns
    -------
    float or array
        g = a / b (> 1 when B > A: the ellipse is long in the rolling direction).
    """
    scalar = np.ndim(curvature_ratio) == 0
    q = v.array("curvature_ratio", curvature_ratio, ndim=None, positive_values=True)
    flat = q.ravel()
    g = np.empty_like(flat)
    for i, qi in enumerate(flat):  # a root per curvature ratio (not a loop over frequency)
        qq = qi if qi >= 1.0 else 1.0 / qi
        rho = 1.0 / math.sqrt(_solve_axis_ratio_squared(float(qq)))
        g[i] = rho if qi >= 1.0 else 1.0 / rho
    g = g.reshape(q.shape)
    return float(g) if scalar else g


@dataclass(frozen=True)
class HertzContact:
    """Result of :func:`hertz` (all SI).

    Attributes
    ----------
    load : float
        Static normal load F0, N.
    a, b : float
        Contact ellipse semi-axes in the rolling and transverse directions, m.
    approach : float
        Static approach (mutual compression) delta0 of the two bodies, m.
    stiffness : float
        Linearised contact stiffness K_H = dF/d delta at F0, N/m (eq. 3.26).
    c_h : float
        Constant of the nonlinear law F = c_h * delta^1.5, N/m^1.5.
    ellipse_ratio : float
        g = a / b.
    sigma1, sigma2, xi : float
        Coefficients of eqs. 3.23 and 3.25 (the thesis tabulates xi/2).
    effective_radius : float
        R0 of eq. 3.24, m.
    curvature_ratio : float
        B / A, transverse over rolling-direction relative curvature.
    plane_strain_modulus : float
        E' = E / (1 - nu^2), Pa.
    max_pressure : float
        Peak Hertz pressure p0 = 3 F0 / (2 pi a b), Pa.
    """

    load: float
    a: float
    b: float
    approach: float
    stiffness: float
    c_h: float
    ellipse_ratio: float
    sigma1: float
    sigma2: float
    xi: float
    effective_radius: float
    curvature_ratio: float
    plane_strain_modulus: float
    max_pressure: float

    def force(self, approach: ArrayLike):
        """Nonlinear Hertz force c_h * max(delta, 0)^1.5 for an approach delta (m), N.

        Zero for delta <= 0 (loss of contact).  Vectorised.
        """
        delta = np.asarray(approach, dtype=float)
        return self.c_h * np.maximum(delta, 0.0) ** 1.5


def hertz(
    load: float,
    wheel_radius: float,
    rail_head_radius: float,
    wheel_transverse_radius: float = math.inf,
    youngs_modulus: float = 2.1e11,
    poisson_ratio: float = 0.3,
    rail_rolling_radius: float = math.inf,
) -> HertzContact:
    """Hertz contact of a wheel on a rail head (thesis eqs. 3.23-3.26, 3.25 corrected).

    Parameters
    ----------
    load : float
        Static normal load F0 on the contact, N (> 0).
    wheel_radius : float
        Wheel rolling radius R_w (rolling direction), m (> 0).
    rail_head_radius : float
        Transverse radius R_rt of the rail head crown, m (> 0; ``math.inf`` for
        a flat head, which needs a finite wheel transverse radius).
    wheel_transverse_radius : float
        Transverse radius R_wt of the wheel tread, m; ``math.inf`` for a
        conical/cylindrical tread (default), negative for a concave (worn)
        tread, in which case |R_wt| must exceed R_rt.
    youngs_modulus : float
        Young's modulus E of both bodies, Pa.
    poisson_ratio : float
        Poisson's ratio nu of both bodies, -1 < nu < 0.5.
    rail_rolling_radius : float
        Radius R_r of the rail in the rolling direction, m (default ``math.inf``,
        a straight rail).

    Returns
    -------
    HertzContact
    """
    load = v.positive("load", load)
    wheel_radius = v.positive("wheel_radius", wheel_radius)
    rail_head_radius = v.positive("rail_head_radius", rail_head_radius, allow_inf=True)
    wheel_transverse_radius = v.real_scalar("wheel_transverse_radius", wheel_transverse_radius)
    if wheel_transverse_radius == 0.0:
        raise ValueError("wheel_transverse_radius = 0.0: must be non-zero (math.inf for a flat tread)")
    youngs_modulus = v.positive("youngs_modulus", youngs_modulus)
    poisson_ratio = v.in_range("poisson_ratio", poisson_ratio, -1.0, 0.5,
                               lower_inclusive=False, upper_inclusive=False)
    rail_rolling_radius = v.positive("rail_rolling_radius", rail_rolling_radius, allow_inf=True)

    curv_rolling = 0.5 * (1.0 / wheel_radius + 1.0 / rail_rolling_radius)
    curv_transverse = 0.5 * (1.0 / wheel_transverse_radius + 1.0 / rail_head_radius)
    if not curv_transverse > 0.0:
        raise ValueError(
            f"wheel_transverse_radius = {wheel_transverse_radius!r}, rail_head_radius = "
            f"{rail_head_radius!r}: the transverse relative curvature (1/R_wt + 1/R_rt)/2 = "
            f"{curv_transverse!r} 1/m must be > 0 (a concave tread must be flatter than the rail head)")

    e_prime = youngs_modulus / (1.0 - poisson_ratio**2)
    effective_radius = 1.0 / (curv_rolling + curv_transverse)
    curvature_ratio = curv_transverse / curv_rolling
    g = hertz_ellipse_ratio(curvature_ratio)
    sigma1, sigma2, xi = map(float, hertz_coefficients(g))
    length = (3.0 * load * effective_radius / (2.0 * e_prime)) ** (1.0 / 3.0)
    a = sigma1 * length
    b = sigma2 * length
    approach = 0.5 * xi * length**2 / effective_radius
    c_h = (2.0 * e_prime / 3.0) * math.sqrt(effective_radius) * (0.5 * xi) ** -1.5
    stiffness = 1.0 / (0.5 * xi * (2.0 / (3.0 * e_prime**2 * load * effective_radius)) ** (1.0 / 3.0))
    return HertzContact(
        load=load, a=a, b=b, approach=approach, stiffness=stiffness, c_h=c_h,
        ellipse_ratio=g, sigma1=sigma1, sigma2=sigma2, xi=xi,
        effective_radius=effective_radius, curvature_ratio=curvature_ratio,
        plane_strain_modulus=e_prime, max_pressure=3.0 * load / (2.0 * math.pi * a * b),
    )


def contact_mobility(f: ArrayLike, stiffness: float) -> np.ndarray:
    """Mobility of the linearised contact spring, Y_c = 1j omega / K_H (eq. 3.22), m/s/N.

    Parameters
    ----------
    f : array
        Frequencies, Hz (> 0).
    stiffness : float
        K_H, N/m (``math.inf`` for a rigid contact, Y_c = 0).
    """
    f = v.frequencies("f", f)
    stiffness = v.positive("stiffness", stiffness, allow_inf=True)
    return 1j * 2.0 * np.pi * f / stiffness


def _complex_on(name: str, value, f: np.ndarray) -> np.ndarray:
    arr = v.array(name, value, ndim=None, dtype=complex)
    try:
        return np.broadcast_to(arr, np.broadcast_shapes(arr.shape, f.shape))
    except ValueError:
        raise ValueError(f"{name}: shape {arr.shape} does not broadcast against f of shape {f.shape} "
                         "(frequency must be the last axis)") from None


def _force_per_roughness(f, rail_mobility, wheel_mobility,
                         contact_mobility_) -> tuple[np.ndarray, np.ndarray]:
    f = v.frequencies("f", f)
    total = (_complex_on("rail_mobility", rail_mobility, f)
             + _complex_on("wheel_mobility", wheel_mobility, f)
             + _complex_on("contact_mobility", contact_mobility_, f))
    if np.any(total == 0):
        raise ValueError("rail_mobility + wheel_mobility + contact_mobility = 0 at some frequency: "
                         "a rigid wheel on a rigid rail with a rigid contact has no finite contact force")
    return f, 1j * 2.0 * np.pi * f / total


def contact_force(f: ArrayLike, rail_mobility: ArrayLike, wheel_mobility: ArrayLike,
                  contact_mobility: ArrayLike, roughness: ArrayLike = 1.0) -> np.ndarray:
    """Dynamic contact force F = 1j omega r / (Y_r + Y_w + Y_c) (thesis eq. 3.14), N.

    Parameters
    ----------
    f : array (n_f,)
        Frequencies, Hz (> 0).
    rail_mobility, wheel_mobility, contact_mobility : complex arrays
        Driving-point mobilities Y_r, Y_w, Y_c, m/s/N, broadcastable against f
        (frequency on the last axis; a scalar 0 for a rigid component).  Pass
        the wheel mobility as returned by :mod:`railvib.vehicle` (no sign change).
    roughness : complex array or float
        Complex amplitude r of the combined wheel + rail roughness at each
        frequency, m, positive where the surfaces bulge towards each other
        (a bump on the rail head); default 1.0: the force per unit roughness, N/m.
        With a rigid rail and contact the result is ``-omega^2 M_w r``: at a bump
        crest the wheel accelerates downwards, so the contact unloads.

    Returns
    -------
    complex array, N (per metre of roughness for ``roughness=1``).
    """
    f, h = _force_per_roughness(f, rail_mobility, wheel_mobility, contact_mobility)
    return h * _complex_on("roughness", roughness, f)


def contact_force_psd(f: ArrayLike, rail_mobility: ArrayLike, wheel_mobility: ArrayLike,
                      contact_mobility: ArrayLike, roughness_psd: ArrayLike) -> np.ndarray:
    """One-sided PSD of the contact force, |1j omega / (Y_r + Y_w + Y_c)|^2 S_r, N^2/Hz.

    Parameters
    ----------
    f, rail_mobility, wheel_mobility, contact_mobility :
        As in :func:`contact_force`.
    roughness_psd : array
        One-sided PSD of the combined roughness displacement at the contact, as
        a function of frequency (e.g. a roughness spectrum's
        ``psd_frequency(f, speed)``), m^2/Hz (>= 0).
    """
    f, h = _force_per_roughness(f, rail_mobility, wheel_mobility, contact_mobility)
    s_r = v.array("roughness_psd", roughness_psd, ndim=None, non_negative_values=True)
    return np.abs(h) ** 2 * s_r


def contact_force_band_levels(
    f: ArrayLike, rail_mobility: ArrayLike, wheel_mobility: ArrayLike, contact_mobility: ArrayLike,
    roughness_psd: ArrayLike, bands: spectra.ThirdOctaveBands,
) -> np.ndarray:
    """Third-octave band levels of the contact force, dB re 1 N.

    The narrow-band force PSD of :func:`contact_force_psd` is integrated over
    each band with :func:`railvib.spectra.band_levels` (energy-conserving);
    ``f`` must be increasing and should cover the bands (a band partly outside
    ``f`` gets only its covered part).

    Parameters
    ----------
    f, rail_mobility, wheel_mobility, contact_mobility, roughness_psd :
        As in :func:`contact_force_psd`.
    bands : railvib.spectra.ThirdOctaveBands
        E.g. ``railvib.spectra.third_octave_bands(4, 250)``.

    Returns
    -------
    array (..., n_bands), dB re ``railvib.spectra.FORCE_REF`` = 1 N.
    """
    s_f = contact_force_psd(f, rail_mobility, wheel_mobility, contact_mobility, roughness_psd)
    return spectra.band_levels(np.asarray(f, dtype=float), s_f, bands, spectra.FORCE_REF)
