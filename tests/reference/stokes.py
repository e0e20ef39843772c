"""The 3D full-space point-force Green's function in the frequency domain (Stokes).

Time dependence ``exp(+i omega t)``; a unit point force ``F e_j`` at the origin of an
isotropic elastic full space (complex Lame constants for hysteretic damping) gives the
displacement (Eringen & Suhubi; Aki & Richards eq. 4.23 in the frequency domain)

    u_i = G_ij F_j,
    G_ij = 1/(4 pi rho omega^2) [ ks^2 g_s delta_ij + d_i d_j (g_s - g_p) ],
    g_w = exp(-i k_w R) / R,   k_w = omega / c_w,   Im k_w < 0 (outgoing, decaying),

and ``d_i d_j h(R) = h''(R) n_i n_j + h'(R)/R (delta_ij - n_i n_j)``, ``n = R_vec / R``.
As omega -> 0 it tends to Kelvin's solution
``[(3 - 4 nu) delta_ij + n_i n_j] / (16 pi mu (1 - nu) R)`` (checked in the tests).
"""

from __future__ import annotations

import numpy as np


def _g_and_derivatives(kw, R):
    """g = exp(-i k R)/R and its first two derivatives in R."""
    g = np.exp(-1j * kw * R) / R
    a = 1j * kw + 1.0 / R
    g1 = -a * g
    g2 = (a * a + 1.0 / R**2) * g
    return g, g1, g2


def full_space_green(f, rvec, cp, cs, rho, eta_p=0.0, eta_s=None):
    """Displacement tensor G_ij (m/N) of a unit point force at the origin.

    Parameters
    ----------
    f : float, frequency (Hz), > 0.
    rvec : array (..., 3), receiver position relative to the force (m), any Cartesian axes.
    cp, cs : float, real P and S wave speeds (m/s); rho : float, density (kg/m^3).
    eta_p, eta_s : loss factors of lambda + 2 mu and of mu (eta_s defaults to eta_p):
        complex speeds c sqrt(1 + i eta).

    Returns
    -------
    array (..., 3, 3) complex: G[..., i, j] = u_i per unit force along j.
    """
    if eta_s is None:
        eta_s = eta_p
    rvec = np.asarray(rvec, dtype=float)
    omega = 2 * np.pi * f
    cpc = cp * np.sqrt(1 + 1j * eta_p)
    csc = cs * np.sqrt(1 + 1j * eta_s)
    kp, ks = omega / cpc, omega / csc
    R = np.linalg.norm(rvec, axis=-1)
    n = rvec / R[..., None]
    gs, gs1, gs2 = _g_and_derivatives(ks, R)
    gp, gp1, gp2 = _g_and_derivatives(kp, R)
    h1 = (gs1 - gp1)[..., None, None]
    h2 = (gs2 - gp2)[..., None, None]
    nn = n[..., :, None] * n[..., None, :]
    eye = np.eye(3)
    ddh = h2 * nn + h1 / R[..., None, None] * (eye - nn)
    return (ks**2 * gs[..., None, None] * eye + ddh) / (4 * np.pi * rho * omega**2)


def kelvin_static(rvec, E, nu):
    """Kelvin's static point-force solution (m/N), array (..., 3, 3)."""
    rvec = np.asarray(rvec, dtype=float)
    mu = E / (2 * (1 + nu))
    R = np.linalg.norm(rvec, axis=-1)
    n = rvec / R[..., None]
    nn = n[..., :, None] * n[..., None, :]
    return ((3 - 4 * nu) * np.eye(3) + nn) / (16 * np.pi * mu * (1 - nu) * R[..., None, None])
