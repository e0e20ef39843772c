"""Direct stiffness method (Kausel & Roesset 1981) for a layered half-space.

Internal module: batched layer and half-space stiffness matrices for the
P-SV and SH problems in the wavenumber domain, and their assembly into the
flexibility (Green's function) of the layered medium.

Conventions
-----------
- Time dependence ``exp(+1j omega t)``; plane-wave dependence along the
  horizontal wavenumber direction ``xi`` is ``exp(-1j k xi)``.
- ``z`` is positive DOWNWARDS (into the ground); the free surface is z = 0.
- P-SV degrees of freedom at each interface: ``(u_L, u_z)`` with ``u_L`` the
  horizontal displacement along the wavenumber direction; SH: ``u_T``, the
  horizontal displacement perpendicular to it.  The matching generalised
  forces are the external tractions (force per unit area, N/m^2) applied at
  the interface, positive in the +L / +z (downward) / +T direction.
- Vertical dependence of each partial wave ``exp(-s nu z)`` with
  ``nu = sqrt(k^2 - k_w^2)``, ``Re nu >= 0``: ``s = +1`` down-going (referred
  to the top of the layer), ``s = -1`` up-going (referred to the bottom of
  the layer).  Only the decaying factors ``exp(-nu h)`` appear, so thick layers
  and high frequencies cannot overflow (the "stable" form of the stiffness
  matrices).

Everything is vectorised over flat arrays of (omega, k) pairs.
"""

from __future__ import annotations

import numpy as np


def _as_k(k):
    """Wavenumbers as a float array, or complex (points of a deformed integration path)."""
    k = np.asarray(k)
    return k.astype(complex) if np.iscomplexobj(k) else k.astype(float)


def vertical_wavenumber(k: np.ndarray, k_wave: np.ndarray) -> np.ndarray:
    """``nu = sqrt(k^2 - k_wave^2)`` on the branch ``Re nu >= 0`` (decaying / outgoing).

    With damping (Im k_wave < 0) the principal square root already has
    Re nu > 0; it is also the analytic continuation along the complex paths
    ``k = K0 +- 1j t`` (K0 beyond all branch points) used for the tails of the
    wavenumber integrals.  For lossless media on the cut, the limit of vanishing damping
    (Im nu > 0, a down-going wave ``exp(-1j |kz| z)`` for exp(+i omega t)) is taken.
    """
    arg = np.asarray(k, dtype=complex) ** 2 - np.asarray(k_wave, dtype=complex) ** 2
    nu = np.sqrt(arg)
    flip = (nu.real == 0.0) & (nu.imag < 0.0)
    if np.any(flip):
        nu = np.where(flip, -nu, nu)
    return nu


def _psv_wavenumbers(k, omega, cp, cs, rho):
    """``(k, k_s, mu, nu_p, nu_s)`` of a P-SV medium: the wavenumbers k as an array,
    the S wavenumber k_s = omega / c_s (rad/m), the shear modulus mu = rho c_s^2 (Pa)
    and the vertical wavenumbers of the P and S waves (:func:`vertical_wavenumber`)."""
    k = _as_k(k)
    ks = omega / cs
    return k, ks, rho * cs * cs, vertical_wavenumber(k, omega / cp), vertical_wavenumber(k, ks)


def _psv_wave_fields(k, nu_p, nu_s, mu, b_term):
    """Displacement and traction of the four partial waves at their reference depth.

    Returns the coefficient arrays (each shape (N,)) of
    ``u_L, u_z, sigma_zL, sigma_zz`` for P and SV waves with s = +1 and s = -1.
    ``b_term = 2 k^2 - k_s^2``.
    """
    ik = 1j * k
    out = {}
    for s in (1, -1):
        out[("P", s)] = (-ik, -s * nu_p, 2j * mu * k * s * nu_p, mu * b_term)
        out[("S", s)] = (s * nu_s, -ik, -mu * b_term, 2j * mu * k * s * nu_s)
    return out


def psv_layer_stiffness_solve(k, omega, cp, cs, rho, thickness):
    """P-SV stiffness matrix of one layer, shape (N, 4, 4), by a batched 4x4 solve.

    Reference implementation of :func:`psv_layer_stiffness` (same result,
    slower): ``K = F D^-1`` with the wave-amplitude matrices assembled in full.

    DOF order ``(u_L top, u_z top, u_L bottom, u_z bottom)``; the matrix maps
    interface displacements to the external interface tractions.

    Parameters
    ----------
    k, omega : ndarray (N,)
        Horizontal wavenumber (rad/m) and circular frequency (rad/s).
    cp, cs : complex
        Complex P and S wave speeds (hysteretic damping included), m/s.
    rho : float
        Density, kg/m^3.
    thickness : float
        Layer thickness, m.
    """
    k, ks, mu, nu_p, nu_s = _psv_wavenumbers(k, omega, cp, cs, rho)
    ep = np.exp(-nu_p * thickness)
    es = np.exp(-nu_s * thickness)
    b_term = 2.0 * k * k - ks * ks
    w = _psv_wave_fields(k, nu_p, nu_s, mu, b_term)
    n = k.shape[0]
    disp = np.empty((n, 4, 4), dtype=complex)
    force = np.empty((n, 4, 4), dtype=complex)
    # columns: P down (top ref), SV down (top ref), P up (bottom ref), SV up (bottom ref)
    cols = [(("P", 1), None, ep), (("S", 1), None, es), (("P", -1), ep, None), (("S", -1), es, None)]
    for j, (key, f_top, f_bot) in enumerate(cols):
        u_l, u_z, s_zl, s_zz = w[key]
        top = 1.0 if f_top is None else f_top
        bot = 1.0 if f_bot is None else f_bot
        disp[:, 0, j] = u_l * top
        disp[:, 1, j] = u_z * top
        disp[:, 2, j] = u_l * bot
        disp[:, 3, j] = u_z * bot
        force[:, 0, j] = -s_zl * top
        force[:, 1, j] = -s_zz * top
        force[:, 2, j] = s_zl * bot
        force[:, 3, j] = s_zz * bot
    # K = force @ inv(disp)  <=>  disp^T K^T = force^T
    kt = np.linalg.solve(np.swapaxes(disp, 1, 2), np.swapaxes(force, 1, 2))
    return np.swapaxes(kt, 1, 2)


def _m2(a, b, c, d):
    return (a, b, c, d)


def _mul(x, y):
    return (x[0] * y[0] + x[1] * y[2], x[0] * y[1] + x[1] * y[3],
            x[2] * y[0] + x[3] * y[2], x[2] * y[1] + x[3] * y[3])


def _inv(x):
    det = x[0] * x[3] - x[1] * x[2]
    return (x[3] / det, -x[1] / det, -x[2] / det, x[0] / det)


def _add(x, y, alpha=1.0):
    return tuple(xi + alpha * yi for xi, yi in zip(x, y))


def psv_layer_blocks(k, omega, cp, cs, rho, thickness):
    """P-SV layer stiffness as 2x2 blocks ``(K11, K12, K21, K22)``, closed form.

    Each block is a tuple ``(a11, a12, a21, a22)`` of arrays (N,).  With
    ``P = diag(1, -1)`` the up-going wave fields are ``P (down-going) P``, so
    the layer equations decouple into sum and difference systems
    ``f_top +- P f_bot = Q+- (u_top +- P u_bot)`` with
    ``Q+- = (-T +- P T E)(U +- P U E)^-1`` (U, T: displacement and traction
    of the down-going P and SV waves at their reference, E = diag(exp(-nu_p h),
    exp(-nu_s h))).  Only 2x2 inverses of well-conditioned matrices (their
    singularities are the fixed-interface layer resonances) and decaying
    exponentials appear.
    """
    k, ks, mu, nu_p, nu_s = _psv_wavenumbers(k, omega, cp, cs, rho)
    ep = np.exp(-nu_p * thickness)
    es = np.exp(-nu_s * thickness)
    ik = 1j * k
    mub = mu * (2.0 * k * k - ks * ks)
    # down-going waves: displacement U (rows L, z; columns P, SV) and traction T
    u = (-ik, nu_s, -nu_p, -ik)
    t = (2j * mu * k * nu_p, -mub, mub, 2j * mu * k * nu_s)
    # P X E for X = (x11, x12, x21, x22): rows scaled by (1, -1), columns by (ep, es)
    pue = (u[0] * ep, u[1] * es, -u[2] * ep, -u[3] * es)
    pte = (t[0] * ep, t[1] * es, -t[2] * ep, -t[3] * es)
    neg_t = tuple(-x for x in t)
    q_plus = _mul(_add(neg_t, pte), _inv(_add(u, pue)))
    q_minus = _mul(_add(neg_t, pte, -1.0), _inv(_add(u, pue, -1.0)))
    s_ = _add(q_plus, q_minus)
    d_ = _add(q_plus, q_minus, -1.0)
    k11 = tuple(0.5 * x for x in s_)
    # K12 = D P / 2 (columns scaled by (1, -1)); K21 = P D / 2; K22 = P S P / 2
    k12 = (0.5 * d_[0], -0.5 * d_[1], 0.5 * d_[2], -0.5 * d_[3])
    k21 = (0.5 * d_[0], 0.5 * d_[1], -0.5 * d_[2], -0.5 * d_[3])
    k22 = (0.5 * s_[0], -0.5 * s_[1], -0.5 * s_[2], 0.5 * s_[3])
    return k11, k12, k21, k22


def psv_layer_stiffness(k, omega, cp, cs, rho, thickness):
    """P-SV stiffness matrix of one layer, shape (N, 4, 4).

    DOF order ``(u_L top, u_z top, u_L bottom, u_z bottom)``; the matrix maps
    interface displacements to the external interface tractions.  Closed
    form (:func:`psv_layer_blocks`); :func:`psv_layer_stiffness_solve` is the
    plain reference.
    """
    blocks = psv_layer_blocks(k, omega, cp, cs, rho, thickness)
    n = np.shape(blocks[0][0])[0]
    out = np.empty((n, 4, 4), dtype=complex)
    for (i0, j0), blk in zip(((0, 0), (0, 2), (2, 0), (2, 2)), blocks):
        out[:, i0, j0], out[:, i0, j0 + 1], out[:, i0 + 1, j0], out[:, i0 + 1, j0 + 1] = blk
    return out


def _psv_halfspace_tuple(k, omega, cp, cs, rho):
    k, ks, mu, nu_p, nu_s = _psv_wavenumbers(k, omega, cp, cs, rho)
    mub = mu * (2.0 * k * k - ks * ks)
    u = (-1j * k, nu_s, -nu_p, -1j * k)
    f = (-2j * mu * k * nu_p, mub, -mub, -2j * mu * k * nu_s)
    return _mul(f, _inv(u))


def psv_halfspace_stiffness(k, omega, cp, cs, rho):
    """P-SV stiffness of a half-space (its top surface), shape (N, 2, 2), closed form."""
    k, ks, mu, nu_p, nu_s = _psv_wavenumbers(k, omega, cp, cs, rho)
    b_term = 2.0 * k * k - ks * ks
    # displacement matrix D (rows u_L, u_z; cols P down, SV down) and force matrix F = -sigma
    d11, d12, d21, d22 = -1j * k, nu_s, -nu_p, -1j * k
    f11, f12 = -2j * mu * k * nu_p, mu * b_term
    f21, f22 = -mu * b_term, -2j * mu * k * nu_s
    det_d = d11 * d22 - d12 * d21
    i11, i12, i21, i22 = d22 / det_d, -d12 / det_d, -d21 / det_d, d11 / det_d
    out = np.empty((k.shape[0], 2, 2), dtype=complex)
    out[:, 0, 0] = f11 * i11 + f12 * i21
    out[:, 0, 1] = f11 * i12 + f12 * i22
    out[:, 1, 0] = f21 * i11 + f22 * i21
    out[:, 1, 1] = f21 * i12 + f22 * i22
    return out


def sh_layer_stiffness(k, omega, cs, rho, thickness):
    """SH stiffness of one layer, shape (N, 2, 2): ``mu nu / (1 - E^2) [[1+E^2, -2E], [-2E, 1+E^2]]``."""
    ks = omega / cs
    mu = rho * cs * cs
    nu = vertical_wavenumber(k, ks)
    e = np.exp(-nu * thickness)
    fac = mu * nu / (1.0 - e * e)
    out = np.empty((np.shape(k)[0], 2, 2), dtype=complex)
    out[:, 0, 0] = fac * (1.0 + e * e)
    out[:, 1, 1] = out[:, 0, 0]
    out[:, 0, 1] = -2.0 * fac * e
    out[:, 1, 0] = out[:, 0, 1]
    return out


def sh_halfspace_stiffness(k, omega, cs, rho):
    """SH stiffness of a half-space, shape (N,): ``mu nu``."""
    ks = omega / cs
    return rho * cs * cs * vertical_wavenumber(k, ks)


def global_psv_stiffness(k, omega, sublayers, halfspace):
    """Assembled P-SV stiffness, shape (N, 2M+2, 2M+2) for M finite sublayers.

    ``sublayers``: sequence of ``(thickness, cp, cs, rho)`` (complex speeds);
    ``halfspace``: ``(cp, cs, rho)``.  Interface j is the top of sublayer j;
    interface M is the top of the half-space.
    """
    m = len(sublayers)
    n = np.shape(k)[0]
    kg = np.zeros((n, 2 * m + 2, 2 * m + 2), dtype=complex)
    for j, (h, cp, cs, rho) in enumerate(sublayers):
        kg[:, 2 * j:2 * j + 4, 2 * j:2 * j + 4] += psv_layer_stiffness(k, omega, cp, cs, rho, h)
    cp, cs, rho = halfspace
    kg[:, 2 * m:, 2 * m:] += psv_halfspace_stiffness(k, omega, cp, cs, rho)
    return kg


def global_sh_stiffness(k, omega, sublayers, halfspace):
    """Assembled SH stiffness, shape (N, M+1, M+1)."""
    m = len(sublayers)
    n = np.shape(k)[0]
    kg = np.zeros((n, m + 1, m + 1), dtype=complex)
    for j, (h, _cp, cs, rho) in enumerate(sublayers):
        kg[:, j:j + 2, j:j + 2] += sh_layer_stiffness(k, omega, cs, rho, h)
    _cp, cs, rho = halfspace
    kg[:, m, m] += sh_halfspace_stiffness(k, omega, cs, rho)
    return kg


def _condensed_surface_psv(k, omega, sublayers, halfspace):
    """Surface P-SV flexibility (N, 2, 2) by recursive condensation from the bottom.

    ``K_top = K11 - K12 (K22 + K_below)^-1 K21`` layer by layer, all in
    closed-form 2x2 algebra: used when load and receiver are at the surface.
    """
    cp, cs, rho = halfspace
    kb = _psv_halfspace_tuple(k, omega, cp, cs, rho)
    for h, cp, cs, rho in reversed(sublayers):
        k11, k12, k21, k22 = psv_layer_blocks(k, omega, cp, cs, rho, h)
        kb = _add(k11, _mul(k12, _mul(_inv(_add(k22, kb)), k21)), -1.0)
    g = _inv(kb)
    out = np.empty((np.shape(g[0])[0], 2, 2), dtype=complex)
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = g
    return out


def _inv2(a):
    """Closed-form inverse of a batch of 2x2 matrices."""
    det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
    out = np.empty_like(a)
    out[:, 0, 0] = a[:, 1, 1] / det
    out[:, 1, 1] = a[:, 0, 0] / det
    out[:, 0, 1] = -a[:, 0, 1] / det
    out[:, 1, 0] = -a[:, 1, 0] / det
    return out


def _condensed_surface_sh(k, omega, sublayers, halfspace):
    """Surface SH flexibility (N,) by recursive condensation."""
    _cp, cs, rho = halfspace
    kb = sh_halfspace_stiffness(k, omega, cs, rho)
    for h, _cp, cs, rho in reversed(sublayers):
        kl = sh_layer_stiffness(k, omega, cs, rho, h)
        kb = kl[:, 0, 0] - kl[:, 0, 1] * kl[:, 1, 0] / (kl[:, 1, 1] + kb)
    return 1.0 / kb


def flexibility(k, omega, sublayers, halfspace, load_iface=0, recv_iface=0, sh=False):
    """Flexibility of the layered medium between two interfaces.

    Returns ``g_psv`` of shape (N, 2, 2) with ``g_psv[:, a, b]`` the
    displacement component a in (L, z) at interface ``recv_iface`` due to a
    unit traction in direction b in (L, z) at interface ``load_iface``, and (if
    ``sh``) ``g_sh`` (N,), the SH displacement per unit SH traction.
    Units: m / (N/m^2) per unit wavenumber area, i.e. m^3/N.
    """
    k = _as_k(k)
    omega = np.asarray(omega, dtype=float)
    if load_iface == 0 and recv_iface == 0:
        g_psv = _condensed_surface_psv(k, omega, sublayers, halfspace)
        g_sh = _condensed_surface_sh(k, omega, sublayers, halfspace) if sh else None
        return g_psv, g_sh
    kg = global_psv_stiffness(k, omega, sublayers, halfspace)
    n_dof = kg.shape[1]
    rhs = np.zeros((k.shape[0], n_dof, 2), dtype=complex)
    rhs[:, 2 * load_iface, 0] = 1.0
    rhs[:, 2 * load_iface + 1, 1] = 1.0
    u = np.linalg.solve(kg, rhs)
    g_psv = u[:, 2 * recv_iface:2 * recv_iface + 2, :]
    g_sh = None
    if sh:
        kgs = global_sh_stiffness(k, omega, sublayers, halfspace)
        rhs = np.zeros((k.shape[0], kgs.shape[1], 1), dtype=complex)
        rhs[:, load_iface, 0] = 1.0
        g_sh = np.linalg.solve(kgs, rhs)[:, recv_iface, 0]
    return g_psv, g_sh
