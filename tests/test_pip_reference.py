"""Checks of the lined-tunnel-in-a-full-space reference (tests/reference/pip_fullspace.py).

The reference is the independent solution the 2.5D FE-BE tunnel model is compared with, so it
is verified here on its own: the potentials against the equations of elasticity (finite
differences), the static Lame solution of a thick cylinder in an infinite medium, the cavity
against the full-space Stokes solution, reciprocity, the sign of the input power, and the
convergence in circumferential orders and wavenumber grid.
"""

import dataclasses

import numpy as np
import pytest

from reference import pip_fullspace as pip
from reference.stokes import full_space_green, kelvin_static

SOIL = pip.PIP_SOIL
LINING = pip.PIP_LINING


def db(x):
    return 20 * np.log10(np.abs(x))


# ---------------------------------------------------------------- Stokes reference
def test_stokes_tends_to_kelvin_and_to_the_far_field():
    rvec = np.array([[3.0, -4.0, 12.0], [0.0, 0.0, 20.0], [20.0, 1.0, 0.0]])
    nu = (SOIL.cp**2 - 2 * SOIL.cs**2) / (2 * (SOIL.cp**2 - SOIL.cs**2))
    E = 2 * SOIL.rho * SOIL.cs**2 * (1 + nu)
    G = full_space_green(1e-3, rvec, SOIL.cp, SOIL.cs, SOIL.rho, 0.0)
    K = kelvin_static(rvec, E, nu)
    # the first dynamic correction is the radiation term, of relative order k R ~ 4e-4
    assert np.max(np.abs(G - K)) < 1e-3 * np.abs(K).max()
    # far field, 200 S wavelengths away: transverse S wave 1/(4 pi mu R), longitudinal P
    f, R = 50.0, 200 * SOIL.cs / 50.0
    G = full_space_green(f, np.array([R, 0.0, 0.0]), SOIL.cp, SOIL.cs, SOIL.rho, 0.0)
    ks, kp = 2 * np.pi * f / SOIL.cs, 2 * np.pi * f / SOIL.cp
    s_wave = np.exp(-1j * ks * R) / (4 * np.pi * SOIL.rho * SOIL.cs**2 * R)
    p_wave = np.exp(-1j * kp * R) / (4 * np.pi * SOIL.rho * SOIL.cp**2 * R)
    assert abs(G[2, 2] / s_wave - 1) < 0.01
    assert abs(G[0, 0] / p_wave - 1) < 0.05  # S near field 2/(ks R) of the P level


# ---------------------------------------------------------------- the potentials
def _field_cartesian(material, kind, col, omega, k, n, r_ref, xyz):
    """Displacement (Cartesian y, z, x order) of one basis column at points xyz (y, z, x)."""
    y, z, x = xyz
    r, th = pip.cartesian_to_cylindrical(y, z)
    kp, ks = material.wavenumbers(omega)
    sp, ss = pip._radial(kp, k), pip._radial(ks, k)
    B = pip._basis(kind, np.array([n]), r, k, sp, ss, kp**2, material.lam, material.mu, r_ref)
    B = B.reshape(6, 3)
    ur, ut, ux = (B[i, col] for i in range(3))
    ang = np.exp(-1j * k * x)
    ur, ut, ux = ur * np.cos(n * th) * ang, ut * np.sin(n * th) * ang, ux * np.cos(n * th) * ang
    uy = -ur * np.sin(th) - ut * np.cos(th)
    uz = ur * np.cos(th) - ut * np.sin(th)
    return np.array([uy, uz, ux]), B


@pytest.mark.parametrize("kind", ["J", "H2"])
@pytest.mark.parametrize("col", [0, 1, 2])
def test_potentials_satisfy_navier_and_give_their_tractions(kind, col):
    """Finite differences of the basis displacement: the Navier equation holds and the
    traction sigma . e_r equals the (T_r, T_theta, T_x) of the module, to 1e-5."""
    m, omega, k, n = LINING, 2 * np.pi * 400.0, 0.7, 3
    lam, mu = m.lam, m.mu
    p0 = np.array([-2.9 * np.sin(0.4), 2.9 * np.cos(0.4), 0.3])  # (y, z, x), theta = 0.4
    h = 1e-3

    def u(p):
        return _field_cartesian(m, kind, col, omega, k, n, 3.0, p)[0]

    # gradient du_i/dx_j by central differences (4th order)
    grad = np.zeros((3, 3), complex)
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        grad[:, j] = (8 * (u(p0 + e) - u(p0 - e)) - (u(p0 + 2 * e) - u(p0 - 2 * e))) / (12 * h)

    def stress(p):
        g = np.zeros((3, 3), complex)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            g[:, j] = (8 * (u(p + e) - u(p - e)) - (u(p + 2 * e) - u(p - 2 * e))) / (12 * h)
        eps = 0.5 * (g + g.T)
        return lam * np.trace(eps) * np.eye(3) + 2 * mu * eps

    sig = stress(p0)
    # Navier: div sigma + rho omega^2 u = 0
    div = np.zeros(3, complex)
    for j in range(3):
        e = np.zeros(3)
        e[j] = 5 * h
        div += (stress(p0 + e)[:, j] - stress(p0 - e)[:, j]) / (10 * h)
    inertia = m.rho * omega**2 * u(p0)
    assert np.max(np.abs(div + inertia)) < 1e-3 * np.max(np.abs(inertia))
    # traction on r = const against the module's T
    r, th = pip.cartesian_to_cylindrical(p0[0], p0[1])
    e_r = np.array([-np.sin(th), np.cos(th), 0.0])
    e_t = np.array([-np.cos(th), -np.sin(th), 0.0])
    t = sig @ e_r * np.exp(1j * k * p0[2])
    B = _field_cartesian(m, kind, col, omega, k, n, 3.0, p0)[1][:, col]
    expected = np.array([B[3] * np.cos(n * th), B[4] * np.sin(n * th), B[5] * np.cos(n * th)])
    got = np.array([t @ e_r, t @ e_t, t[2]])
    assert np.max(np.abs(got - expected)) < 1e-5 * np.max(np.abs(expected))


# ---------------------------------------------------------------- static limit
def test_static_axisymmetric_pressure_matches_lame():
    """k = 0, n = 0, omega -> 0: a uniform internal pressure on the lined hole is the plane-
    strain Lame problem of a thick cylinder welded to an infinite medium."""
    t = pip.pip_reference_tunnel()
    omega = 2 * np.pi * 1e-3
    sol = t.modal_solve(omega, np.array([0.0]), np.array([0]))
    lam1, mu1, mu2, a, b = t.lining.lam, t.lining.mu, t.soil.mu, t.a, t.b
    # lining u = A r + B / r, soil u = C / r; sigma_rr(a) = -1 Pa (the unit outward pressure)
    M = np.array([[2 * (lam1 + mu1), -2 * mu1 / a**2, 0],
                  [b, 1 / b, -1 / b],
                  [2 * (lam1 + mu1), -2 * mu1 / b**2, 2 * mu2 / b**2]])
    A, B, C = np.linalg.solve(M, [-1.0, 0.0, 0.0])
    for r in (a, 0.5 * (a + b), b, 2 * b, 10 * b):
        U = t.modal_field(omega, sol, r)[0, 0, :, 0]
        exact = A * r + B / r if r <= b else C / r
        assert abs(U[0] / exact - 1) < 1e-6
        assert abs(U[1]) + abs(U[2]) < 1e-9 * abs(exact)


# ---------------------------------------------------------------- the cavity limits
LATERAL = np.array([[0.0, 20.0, 0.0], [0.0, -20.0, 0.0], [10.0, 20.0, 0.0]])
AROUND = np.array([[0.0, 0.0, -20.0], [10.0, 0.0, -20.0], [0.0, 20.0, 0.0],
                   [0.0, 0.0, 20.0], [10.0, 0.0, 20.0]])


def _stokes_zz(f, points, a):
    src = np.array([0.0, 0.0, a])
    return np.array([[full_space_green(fi, p - src, SOIL.cp, SOIL.cs, SOIL.rho, SOIL.eta)[2, 2]
                      for p in points] for fi in np.atleast_1d(f)])


def test_lining_of_soil_is_the_bare_cavity():
    """A lining of the soil's own material welded to the soil is no interface at all."""
    f = [7.0, 60.0]
    pts = np.array([[0.0, 0.0, -10.0], [4.0, 3.0, 1.0], [2.0, -2.9 * np.sin(1.0), 2.9 * np.cos(1.0)]])
    lined = pip.PipFullSpace(2.75, 0.25, SOIL, SOIL)
    cavity = pip.PipFullSpace(2.75, 0.0, None, SOIL)
    for comp in ("zz", "yz", "xz"):
        u1, u2 = lined.receptance(f, pts, comp), cavity.receptance(f, pts, comp)
        assert np.max(np.abs(u1 - u2)) < 1e-8 * np.max(np.abs(u2))


def test_cavity_far_field_is_the_full_space_green_function():
    """A force on the wall of a cavity, seen 20 m away beside it at 5-20 Hz, is the
    full-space point force within 1 dB; the error shrinks with the radius (it is of order
    a / R: the cavity's dipole), to 0.5 dB all round for a = 0.5 m and 0.15 dB for 0.1 m."""
    f = np.array([5.0, 10.0, 20.0])
    big = pip.PipFullSpace(2.75, 0.0, None, SOIL).receptance(f, LATERAL)
    assert np.max(np.abs(db(big / _stokes_zz(f, LATERAL, 2.75)))) < 1.0
    f = np.array([5.0, 10.0])
    err = {}
    for a in (2.75, 0.5, 0.1):
        u = pip.PipFullSpace(a, 0.0, None, SOIL).receptance(f, AROUND)
        err[a] = np.max(np.abs(db(u / _stokes_zz(f, AROUND, a))))
    assert err[2.75] > err[0.5] > err[0.1]
    assert err[0.5] < 0.5 and err[0.1] < 0.15


def test_small_lined_hole_of_soil_is_the_full_space_green_function():
    """Lining material = soil, inner radius small against the wavelength: within 0.05 dB
    beside the tunnel (straight above or below it, at 20 Hz, u_zz is 18 dB lower, where
    the P far field and the S near field interfere, and small perturbations count more)."""
    f = np.array([5.0, 20.0])
    t = pip.PipFullSpace(0.1, 0.15, SOIL, SOIL)
    u = t.receptance(f, LATERAL)
    assert np.max(np.abs(db(u / _stokes_zz(f, LATERAL, 0.1)))) < 0.05


# ---------------------------------------------------------------- reciprocity, power
def test_reciprocity_between_vertical_and_along_track_loads():
    """u_x at B from a vertical force at the invert equals u_r at the invert from an
    along-track force at B (B on the tunnel wall, 5 m along, 57 degrees round); by the
    symmetry of the cylinder the latter is u_r at the mirror image of B from an
    along-track force at the invert."""
    t = pip.pip_reference_tunnel()
    th, xb, f = 1.0, 5.0, [10.0, 80.0]
    B = np.array([[xb, -t.a * np.sin(th), t.a * np.cos(th)]])
    B_mirror = np.array([[-xb, t.a * np.sin(th), t.a * np.cos(th)]])
    ux = t.receptance(f, B, "xz")[:, 0]
    ur = (np.sin(th) * t.receptance(f, B_mirror, "yx")[:, 0]
          + np.cos(th) * t.receptance(f, B_mirror, "zx")[:, 0])
    assert np.max(np.abs(ux / ur - 1)) < 0.01


def test_loaded_patch_takes_power_and_converges_in_orders():
    """The invert's own receptance, as the average over a 0.5 m x 0.5 m loaded patch: the
    input power Re(i omega H) |F|^2 / 2 is positive, and 40 orders give it within 0.1 dB
    of 60."""
    t = pip.pip_reference_tunnel()
    f = np.array([5.0, 150.0])
    h40 = t.receptance(f, None, patch=(0.25, 0.25), n_max=40)[:, 0]
    h60 = t.receptance(f, None, patch=(0.25, 0.25), n_max=60)[:, 0]
    assert np.all(np.real(1j * 2 * np.pi * f * h40) > 0)
    assert np.max(np.abs(db(h40 / h60))) < 0.1
    # the static-like level: of the order of a point force on a half-space of the
    # lining's stiffness spread over the patch, i.e. between the soil and the lining
    assert 1e-10 < abs(h40[0]) < 1e-8


# ---------------------------------------------------------------- convergence
@pytest.mark.slow
def test_convergence_in_orders_and_wavenumber_grid():
    """At the acceptance receivers, 5-150 Hz: 12 orders within 0.1 dB of 20, and the
    default grid within 0.05 dB of a finer, longer one (8 nodes, 36 fine panels,
    k_max + 40 rad/m)."""
    t = pip.pip_reference_tunnel()
    f = np.array([5.0, 50.0, 150.0])
    pts = pip.ACCEPTANCE_POINTS
    ref = t.receptance(f, pts)
    n12 = t.receptance(f, pts, n_max=12)
    fine = t.receptance(f, pts, nodes=8, fine_panels=36, k_max=1.5 * 2 * np.pi * 150 / 309 + 60)
    assert np.max(np.abs(db(n12 / ref))) < 0.1
    assert np.max(np.abs(db(fine / ref))) < 0.05


# ---------------------------------------------------------------- API
def test_transfer_receptance_api_and_bad_input():
    t = pip.pip_reference_tunnel()
    u = t.transfer_receptance([20.0], [0.0, 10.0], 0.0, z=-10.0)
    assert u.shape == (1, 2)
    assert np.allclose(u, t.receptance([20.0], pip.ACCEPTANCE_POINTS[1:3]))
    with pytest.raises(ValueError, match="z"):
        t.transfer_receptance([20.0], 0.0, 0.0)
    with pytest.raises(ValueError, match="component"):
        t.receptance([20.0], pip.ACCEPTANCE_POINTS, "zy")
    with pytest.raises(ValueError, match="inside the tunnel"):
        t.receptance([20.0], [[0.0, 0.0, 1.0]])


@pytest.mark.parametrize("n", [0, 2, 5])
def test_undamped_modal_power_flux_is_conserved_through_lining_and_soil(n):
    """Without damping, the power of one (k, n) term flowing out through r = const,
    -1/2 Re(T^* . i omega U) r, is the same at every radius from the loaded surface, through
    the lining and the welded interface, to far out in the soil (1e-8), and positive."""
    lining = dataclasses.replace(LINING, eta=0.0)
    soil = dataclasses.replace(SOIL, eta=0.0)
    t = pip.PipFullSpace(2.75, 0.25, lining, soil)
    omega = 2 * np.pi * 40.0
    k = np.array([0.3 * omega / soil.cs])
    sol = t.modal_solve(omega, k, np.array([n]))
    load = np.array([1.0, 0.0, 0.4j])  # radial and along-track traction coefficients
    flux = []
    for r in (t.a, 2.8, t.b, 2 * t.b, 20 * t.b):
        U = t.modal_field(omega, sol, r)[0, 0] @ load
        # traction at r: the soil's or the lining's basis times the amplitudes
        p = pip._radial
        if r >= t.b:
            m, cols = soil, sol["soil"][0, 0] @ load
            kp, ks = m.wavenumbers(omega)
            B = pip._basis("H2", np.array([[n]]), r, k[:, None], p(kp, k[:, None]),
                           p(ks, k[:, None]), kp**2, m.lam, m.mu, t.b)[0, 0]
            T = B[3:] @ cols
        else:
            m = lining
            kp, ks = m.wavenumbers(omega)
            c = sol["lining"][0, 0] @ load
            kc = k[:, None]
            args = (np.array([[n]]), r, kc, p(kp, kc), p(ks, kc), kp**2, m.lam, m.mu)
            T = (pip._basis("J", *args, t.b)[0, 0][3:] @ c[:3]
                 + pip._basis("H2", *args, t.a)[0, 0][3:] @ c[3:])
        if n == 0:
            T, U = T[[0, 2]], U[[0, 2]]
        flux.append(-0.5 * np.real(np.vdot(T, 1j * omega * U)) * r)
    flux = np.array(flux)
    assert flux[0] > 0
    assert np.max(np.abs(flux / flux[0] - 1)) < 1e-8
