r"""Reference solution: a thick elastic cylinder welded to an elastic full space, 2.5D.

The formulation behind the Pipe-in-Pipe model (Forrest & Hunt, J. Sound Vib. 294, 2006),
written out here independently of railvib (but for the quadrature of the inverse
transform, see ``k_grid``) so that the 2.5D FE-BE tunnel can be checked
against it.  Everything is in SI units.

Geometry and conventions
------------------------
- Tunnel axis along x; the cross-section is the (y, z) plane, z positive DOWNWARDS, origin
  on the axis.  Time dependence ``exp(+i omega t)``, along-track dependence ``exp(-i k x)``,
  ``u(x) = 1/(2 pi) int U(k) exp(-i k x) dk``.
- Cylindrical coordinates (r, theta, x) with ``y = -r sin(theta)``, ``z = r cos(theta)``:
  theta = 0 is the invert (the lowest point), and (e_r, e_theta, e_x) is right-handed
  (it is the usual polar angle of (y, z) minus pi/2).  ``e_z = cos(theta) e_r -
  sin(theta) e_theta``, ``e_y = -sin(theta) e_r - cos(theta) e_theta``.
- Lining: a <= r <= b (a = inner radius, b = a + thickness); soil: r >= b.  Hysteretic
  damping as complex Lame constants ``lambda (1 + i eta)``, ``mu (1 + i eta)``.

Potentials (Graff, Wave Motion in Elastic Solids, 1975, ch. 8; Forrest & Hunt 2006)
-----------------------------------------------------------------------------------
``u = grad(phi) + curl(psi e_x) + curl curl(chi e_x)`` with
``(nabla^2 + kp^2) phi = 0``, ``(nabla^2 + ks^2)(psi, chi) = 0``, ``kp = omega/cp``,
``ks = omega/cs`` (complex speeds).  For the loads that are symmetric about theta = 0
(a vertical or an along-track force at the invert) the order-n terms are

    phi = F(r) cos(n theta),  psi = G(r) sin(n theta),  chi = H(r) cos(n theta),
    F = Z_n(alpha r),  G, H = Z_n(beta r),
    alpha = sqrt(kp^2 - k^2),  beta = sqrt(ks^2 - k^2),  Im alpha, Im beta <= 0,

and the displacement u = (U_r cos n theta, U_theta sin n theta, U_x cos n theta) with

    U_r     =  F'          + (n/r) G  - i k H'
    U_theta = -(n/r) F     - G'       + i k (n/r) H
    U_x     = -i k F                  + beta^2 H

(derived here: curl(psi e_x) = ((1/r) d_theta psi, -d_r psi, 0), and curl curl(chi e_x) =
grad(d_x chi) - (nabla^2 chi) e_x = -i k grad(chi) + ks^2 chi e_x).  The tractions on a
surface r = const, (sigma_rr cos, sigma_rtheta sin, sigma_rx cos), are

    T_r     = -lambda kp^2 F + 2 mu U_r'            (div u = nabla^2 phi = -kp^2 phi)
    T_theta =  mu (-(n/r) U_r + U_theta' - U_theta / r)
    T_x     =  mu (-i k U_r + U_x')

with the r-derivatives from ``Z'' = -Z'/r + (n^2/r^2 - s^2) Z`` (Bessel's equation).
Radial functions: in the soil only the outgoing ``H_n^(2)(s r)`` (it goes as
``exp(-i s r)``, outgoing for exp(+i omega t) and decaying with Im s < 0); in the lining
``J_n(s r)`` and ``H_n^(2)(s r)`` (rather than J_n, Y_n: with J, H2 one column grows and
one decays through the wall for evanescent arguments, so the pair stays independent
numerically).  Each column is scaled by its exponential growth (``scipy.special.jve``,
``hankel2e``) so that nothing overflows.  The loads with the other symmetry (tangential or
lateral forces) are not needed here and not implemented.

Boundary conditions per (omega, k, n): at r = a the traction the load applies to the
lining, p (force per area, components p_r cos, p_theta sin, p_x cos), gives
``sigma . (-e_r) = p``, i.e. ``T(a) = -p``; at r = b the displacement and the traction
are continuous (welded).  9 equations for 6 lining + 3 soil amplitudes.

Loads
-----
A vertical (downward, +z) point force F0 at the invert (r = a, theta = 0, x = 0) is the
radial traction ``p_r = F0 delta(x) delta(theta) / a`` whose Fourier coefficients are
``p_r,n = eps_n F0 / (2 pi a)`` (eps_0 = 1, eps_n = 2), the same for all k.  An along-track
force gives ``p_x,n`` likewise.  A uniform vertical traction over the patch
|theta| <= theta0, |x| <= x0 (total force F0) has ``p_r = p cos theta``, ``p_theta = -p
sin theta`` (p = F0 / (4 a theta0 x0)), whose coefficients are finite and decay with n,
times ``sinc(k x0)`` in k.

Wavenumber integral
-------------------
For a vertical load U_r, U_theta are even in k and U_x is odd (for an along-track load the
reverse), so ``u = (1/pi) int_0^inf U cos(k x) dk`` (even) or ``(-i/pi) int_0^inf U sin(k x)
dk`` (odd), by composite Gauss-Legendre panels (6 nodes by default): 24 fine panels
(width ks/16, ks the real part of the soil's shear wavenumber) on [0, 1.5 ks], where the
soil's and the lining's waves are; beyond, panels growing by 1.3 from ks/4 up to at most
min(0.5 rad/m, 0.8 of a period of cos(k x_max)), up to ``k_max = 1.5 ks + min(20, 40/d)``
(d: the smallest cross-section distance from the load point to a receiver; the integrand
decays as exp(-k d) beyond ks); a raised-cosine taper over the last 40 % of
[1.5 ks, k_max] removes the truncation ripple of receivers on the lining, whose integrand
decays only algebraically.  Orders n = 0..n_max (20 by default; 40 for a loaded patch).
The converged digits are stated in the tests (tests/test_pip_reference.py).

Range: the unscaled Bessel functions of small argument and high order leave the floating
point range (H_n^(2) of the lining's P wave at 5 Hz beyond n ~ 70): the solver then raises
FloatingPointError rather than returning a wrong number.

Usage
-----
>>> t = pip_reference_tunnel()
>>> t.transfer_receptance(f, x=[0, 10], y=0, z=-10)            # (nf, 2) m/N, like FE-BE
>>> t.receptance(f, ACCEPTANCE_POINTS)                          # (nf, 5) m/N
>>> t.receptance(f, None, patch=(0.25, 0.25), n_max=40)         # invert, 0.5 x 0.5 m patch
"""

from __future__ import annotations

import dataclasses
import numpy as np
from scipy import special

__all__ = [
    "Material",
    "PipFullSpace",
    "pip_reference_tunnel",
    "cartesian_to_cylindrical",
    "PIP_LINING",
    "PIP_SOIL",
    "ACCEPTANCE_POINTS",
]


@dataclasses.dataclass(frozen=True)
class Material:
    """An isotropic elastic solid: real wave speeds cp, cs (m/s), density rho (kg/m^3),
    hysteretic loss factor eta (on both Lame constants)."""

    cp: float
    cs: float
    rho: float
    eta: float

    @classmethod
    def from_young(cls, E, nu, rho, eta):
        """From Young's modulus E (Pa) and Poisson's ratio nu."""
        mu = E / (2 * (1 + nu))
        lam = E * nu / ((1 + nu) * (1 - 2 * nu))
        return cls(cp=float(np.sqrt((lam + 2 * mu) / rho)), cs=float(np.sqrt(mu / rho)),
                   rho=float(rho), eta=float(eta))

    @property
    def mu(self) -> complex:
        """Complex shear modulus (Pa)."""
        return self.rho * self.cs**2 * (1 + 1j * self.eta)

    @property
    def lam(self) -> complex:
        """Complex first Lame constant (Pa)."""
        return self.rho * (self.cp**2 - 2 * self.cs**2) * (1 + 1j * self.eta)

    def wavenumbers(self, omega):
        """Complex P and S wavenumbers (rad/m), Im < 0."""
        s = np.sqrt(1 + 1j * self.eta)
        return omega / (self.cp * s), omega / (self.cs * s)


def _radial(kw, k):
    """sqrt(kw^2 - k^2) on the branch Im <= 0 (outgoing waves decay)."""
    s = np.sqrt(kw**2 - k**2 + 0j)
    return np.where(s.imag > 0, -s, s)


def _bessel_scaled(kind, n, s, r, r_ref):
    """Z_n(s r) and Z_{n-1}(s r) times a column scale that depends on s and r_ref only.

    kind "J": J_n(s r) exp(Im(s) r_ref)  (J grows like exp(-Im(s) r); r <= r_ref keeps it <= 1)
    kind "H2": H2_n(s r) exp(-Im(s) r_ref) (H2 decays like exp(Im(s) r); r >= r_ref)
    n : (1, nn) orders; consecutive orders share one evaluation of the functions.
    """
    z = s * r
    if kind == "J":
        fac = np.exp(-s.imag * (r - r_ref))
        fun = special.jve
    else:
        fac = np.exp(-1j * s.real * r + s.imag * (r - r_ref))
        fun = special.hankel2e
    nv = np.ravel(n)
    if nv.size > 1 and np.all(np.diff(nv) == 1):
        orders = np.arange(nv[0] - 1, nv[-1] + 1)
        zz = fun(orders, z) * fac
        return zz[..., 1:], zz[..., :-1]
    return fun(n, z) * fac, fun(n - 1, z) * fac


def _basis(kind, n, r, k, s_p, s_s, kp2, lam, mu, r_ref):
    """Radial amplitudes [U_r, U_th, U_x, T_r, T_th, T_x] of the three potentials.

    Shapes broadcast over k, n; returns (..., 6, 3), columns phi, psi, chi.
    """
    out = []
    bes_p = _bessel_scaled(kind, n, s_p, r, r_ref)
    bes_s = _bessel_scaled(kind, n, s_s, r, r_ref)
    for col, s in enumerate((s_p, s_s, s_s)):
        zn, zm = bes_p if col == 0 else bes_s
        f = zn
        f1 = s * zm - (n / r) * zn  # d/dr Z_n(s r) = s Z_{n-1} - (n/r) Z_n
        f2 = -f1 / r + (n**2 / r**2 - s**2) * f
        if col == 0:
            ur, ut, ux = f1, -(n / r) * f, -1j * k * f
            dur, dut, dux = f2, (n / r**2) * f - (n / r) * f1, -1j * k * f1
            div = -kp2 * f
        elif col == 1:
            ur, ut, ux = (n / r) * f, -f1, 0 * f
            dur, dut, dux = -(n / r**2) * f + (n / r) * f1, -f2, 0 * f
            div = 0 * f
        else:
            b2 = s**2
            ur, ut, ux = -1j * k * f1, 1j * k * (n / r) * f, b2 * f
            dur = -1j * k * f2
            dut = 1j * k * (-(n / r**2) * f + (n / r) * f1)
            dux = b2 * f1
            div = 0 * f
        tr = lam * div + 2 * mu * dur
        tt = mu * (-(n / r) * ur + dut - ut / r)
        tx = mu * (-1j * k * ur + dux)
        out.append(np.stack(np.broadcast_arrays(ur, ut, ux, tr, tt, tx), axis=-1))
    return np.stack(out, axis=-1)


def cartesian_to_cylindrical(y, z):
    """(r, theta) of cross-section points (y, z) (m), theta = 0 at the invert (+z)."""
    y, z = np.asarray(y, float), np.asarray(z, float)
    return np.hypot(y, z), np.arctan2(-y, z)


@dataclasses.dataclass(frozen=True)
class PipFullSpace:
    """A lined circular tunnel (inner radius a, lining thickness h, both m) in a full space.

    ``lining=None`` is an unlined cavity of radius a in the soil.
    """

    a: float
    h: float
    lining: Material | None
    soil: Material

    @property
    def b(self) -> float:
        """Outer radius of the lining (m)."""
        return self.a + (self.h if self.lining is not None else 0.0)

    # ------------------------------------------------------------------ modal solve
    def modal_solve(self, omega, k, n):
        """Amplitudes for unit traction coefficients at r = a.

        omega : float (rad/s); k : array (nk,) of wavenumbers (rad/m); n : array (nn,) of
        orders.  The three unit loads are p_r = cos(n theta), p_theta = sin(n theta),
        p_x = cos(n theta) (N/m^2 per unit of the k-transform).  Returns a dict with the
        lining amplitudes "lining" (nk, nn, 6, 3) (columns: J then H2 of phi, psi, chi;
        last axis: the load) and "soil" (nk, nn, 3, 3), both in the scaled basis of
        :func:`_basis`.
        """
        k = np.asarray(k, float)[:, None]
        n = np.asarray(n)[None, :]
        soil = self.soil
        kps, kss = soil.wavenumbers(omega)
        sps, sss = _radial(kps, k), _radial(kss, k)
        soil_b = _basis("H2", n, self.b, k, sps, sss, kps**2, soil.lam, soil.mu, self.b)
        rhs = np.zeros(soil_b.shape[:-2] + (9 if self.lining else 3, 3), complex)
        rhs[..., 0, 0] = rhs[..., 1, 1] = rhs[..., 2, 2] = -1.0
        if self.lining is None:
            A = soil_b[..., 3:, :]
        else:
            lin = self.lining
            kpl, ksl = lin.wavenumbers(omega)
            spl, ssl = _radial(kpl, k), _radial(ksl, k)
            args = (k, spl, ssl, kpl**2, lin.lam, lin.mu)
            la_j = _basis("J", n, self.a, *args, r_ref=self.b)
            lb_j = _basis("J", n, self.b, *args, r_ref=self.b)
            la_h = _basis("H2", n, self.a, *args, r_ref=self.a)
            lb_h = _basis("H2", n, self.b, *args, r_ref=self.a)
            A = np.zeros(soil_b.shape[:-2] + (9, 9), complex)
            A[..., 0:3, 0:3] = la_j[..., 3:, :]
            A[..., 0:3, 3:6] = la_h[..., 3:, :]
            A[..., 3:9, 0:3] = lb_j
            A[..., 3:9, 3:6] = lb_h
            A[..., 3:9, 6:9] = -soil_b
        if not np.all(np.isfinite(A)):
            raise FloatingPointError(
                "pip reference: Bessel functions out of floating-point range (omega="
                f"{omega} rad/s, orders up to {int(n.max())}); use a smaller n_max")
        # column equilibration, then a batched LU solve
        scale = np.max(np.abs(A), axis=-2, keepdims=True)
        X = np.linalg.solve(A / scale, rhs) / np.swapaxes(scale, -1, -2)
        if not np.all(np.isfinite(X)):
            raise FloatingPointError("pip reference: non-finite modal amplitudes "
                                     f"(omega={omega}, orders up to {int(n.max())})")
        if self.lining is None:
            return {"lining": None, "soil": X, "s": (sps, sss, k, n)}
        return {"lining": X[..., 0:6, :], "soil": X[..., 6:9, :], "s": (sps, sss, k, n),
                "sl": (spl, ssl, kpl**2), "at_a": (la_j, la_h)}

    def modal_field(self, omega, sol, r):
        """Radial amplitudes (U_r, U_theta, U_x) at radius r (m): (nk, nn, 3, 3 loads)."""
        sps, sss, k, n = sol["s"]
        if r >= self.b - 1e-12 * self.b:
            kps, _ = self.soil.wavenumbers(omega)
            B = _basis("H2", n, r, k, sps, sss, kps**2, self.soil.lam, self.soil.mu, self.b)
            return np.einsum("...ij,...jl->...il", B[..., :3, :], sol["soil"])
        if r < self.a * (1 - 1e-12):
            raise ValueError(f"r={r} m is inside the tunnel (r < a = {self.a} m)")
        spl, ssl, kpl2 = sol["sl"]
        lin = self.lining
        if r == self.a:
            Bj, Bh = (B[..., :3, :] for B in sol["at_a"])
        else:
            Bj = _basis("J", n, r, k, spl, ssl, kpl2, lin.lam, lin.mu, self.b)[..., :3, :]
            Bh = _basis("H2", n, r, k, spl, ssl, kpl2, lin.lam, lin.mu, self.a)[..., :3, :]
        c = sol["lining"]
        return (np.einsum("...ij,...jl->...il", Bj, c[..., 0:3, :])
                + np.einsum("...ij,...jl->...il", Bh, c[..., 3:6, :]))

    # ------------------------------------------------------------------ k grid
    def k_grid(self, f, k_max=None, x_max=0.0, d_min=0.0, nodes=8, fine_panels=24):
        """Gauss-Legendre nodes and weights on [0, k_max], with the taper, see module doc.

        x_max : largest |x| of the receivers (m); d_min : smallest cross-section distance
        (m) from the load point to a receiver (the integrand decays as exp(-k d) beyond the
        soil's wavenumbers).  Default k_max = 1.5 ks + min(20, 40 / d_min) rad/m.

        The quadrature of the inverse transform is the package's panel scheme
        (``railvib.ground.febe25d.wavenumber_panels``, the one thing this reference takes
        from railvib: it checks the per-wavenumber physics, not the quadrature), on the
        soil's damped shear wavenumber Re(ks) and with finer defaults (8 Gauss nodes, 24
        fine panels against 4 and 20), so that a grid too coarse in the package does not
        cancel in the comparison.
        """
        from railvib.ground.febe25d import wavenumber_panels
        omega = 2 * np.pi * f
        ks = float(np.real(self.soil.wavenumbers(omega)[1]))
        return wavenumber_panels(f, omega / ks, x_max=x_max, d_min=d_min, k_max=k_max,
                                 nodes=nodes, fine_panels=fine_panels)

    # ------------------------------------------------------------------ responses
    def _load_coefficients(self, n, kk, load, patch):
        """Traction coefficients (nk, nn, 3) of a unit force at the invert."""
        eps = np.where(n == 0, 1.0, 2.0)
        Q = np.zeros((kk.size, n.size, 3))
        if patch is None:
            j = {"z": 0, "x": 2}[load]
            Q[:, :, j] = eps / (2 * np.pi * self.a)
            return Q
        th0, x0 = patch[0] / self.a, patch[1]
        if load != "z":
            raise NotImplementedError("patch loads are vertical only")

        def S(m):
            m = np.asarray(m, float)
            return np.where(m == 0, th0, np.sin(m * th0) / np.where(m == 0, 1, m))

        p = 1.0 / (2 * self.a * th0)  # per unit of the x-transform
        cr = (S(n - 1) + S(n + 1)) * p * eps / (2 * np.pi)   # int p cos(t) cos(nt) dt
        ct = -(S(n - 1) - S(n + 1)) * p / np.pi             # int -p sin(t) sin(nt) dt
        sinc = np.sinc(kk * x0 / np.pi)
        Q[:, :, 0] = sinc[:, None] * cr
        Q[:, :, 1] = sinc[:, None] * ct
        return Q

    def receptance(self, f, points, component="zz", n_max=20, k_max=None, patch=None,
                   nodes=6, fine_panels=24):
        """Displacement (m/N) at points per unit force at the invert (r = a, theta = 0, x = 0).

        Parameters
        ----------
        f : array of frequencies (Hz), > 0.
        points : array (m, 3) of receivers (x, y, z) in m, origin on the tunnel axis, z
            downwards (10 m above the axis: z = -10); in the soil (r >= b) or on/in the
            lining (a <= r <= b).
        component : "<response><load>", response in x, y, z, load "z" (downward vertical
            point force) or "x" (along-track).
        n_max : highest circumferential order (orders 0..n_max).
        k_max : upper end of the wavenumber integral (rad/m); default 1.5 ks + min(20, 40/d)
            with d the smallest cross-section distance from the load point to a receiver.
        nodes, fine_panels : Gauss-Legendre nodes per panel, number of panels on [0, 1.5 ks]
            (see :meth:`k_grid`).
        patch : None for a point force, or (s0, x0) (m): the force spread uniformly (vertical
            traction) over the arc |a theta| <= s0 and |x| <= x0, and the result averaged over
            the same patch (then ``points`` is ignored and only "zz" is available: the
            patch's own receptance, whose Re(i omega .) is the input power per |F|^2/2).

        Returns
        -------
        array (nf, m) complex (nf, 1 for a patch).
        """
        f = np.atleast_1d(np.asarray(f, float))
        resp, load = component[0], component[1]
        if resp not in "xyz" or load not in "xz" or len(component) != 2:
            raise ValueError(f"component={component!r}: must be '<x|y|z><x|z>'")
        n = np.arange(n_max + 1)
        if patch is None:
            pts = np.atleast_2d(np.asarray(points, float))
            r, th = cartesian_to_cylindrical(pts[:, 1], pts[:, 2])
            x = pts[:, 0]
        else:
            if component != "zz":
                raise ValueError("patch: component must be 'zz'")
            r, th, x = np.array([self.a]), np.array([0.0]), np.array([0.0])
        out = np.zeros((f.size, r.size), complex)
        d_min = np.min(np.hypot(r * np.sin(th), r * np.cos(th) - self.a))
        # parity of (U_r, U_theta, U_x) in k: vertical load even/even/odd, axial the reverse
        odd = np.array([False, False, True]) if load == "z" else np.array([True, True, False])
        for i, fi in enumerate(f):
            omega = 2 * np.pi * fi
            kk, ww = self.k_grid(fi, k_max, x_max=np.max(np.abs(x)), d_min=d_min,
                                 nodes=nodes, fine_panels=fine_panels)
            sol = self.modal_solve(omega, kk, n)
            Q = self._load_coefficients(n, kk, load, patch)
            for ru in np.unique(r):
                sel = np.nonzero(r == ru)[0]
                U = np.einsum("knil,knl->kni", self.modal_field(omega, sol, ru), Q)
                if patch is not None:
                    th0, x0 = patch[0] / self.a, patch[1]
                    S = lambda m: np.where(m == 0, th0, np.sin(m * th0) / np.where(m == 0, 1, m))
                    avg_c = (S(n - 1) + S(n + 1)) / (2 * th0)   # mean of cos(n t) cos t
                    avg_s = (S(n - 1) - S(n + 1)) / (2 * th0)   # mean of sin(n t) sin t
                    sinc = np.sinc(kk * x0 / np.pi)
                    uz = (U[..., 0] * avg_c - U[..., 1] * avg_s).sum(axis=1)
                    out[i, 0] = np.sum(ww * sinc * uz) / np.pi
                    continue
                for j in sel:
                    ang = np.stack([np.cos(n * th[j]), np.sin(n * th[j]), np.cos(n * th[j])], -1)
                    Un = (U * ang).sum(axis=1)  # (nk, 3): u_r, u_theta, u_x per k
                    kern = np.where(odd, -1j * np.sin(kk[:, None] * x[j]),
                                    np.cos(kk[:, None] * x[j]))
                    ur, ut, ux = (ww[:, None] * kern * Un).sum(axis=0) / np.pi
                    if resp == "z":
                        out[i, j] = ur * np.cos(th[j]) - ut * np.sin(th[j])
                    elif resp == "y":
                        out[i, j] = -ur * np.sin(th[j]) - ut * np.cos(th[j])
                    else:
                        out[i, j] = ux
        return out

    def transfer_receptance(self, f, x, y, component="zz", z=None, **options):
        """The FE-BE model's interface: receivers (x, y, z) broadcast, z required (m).

        Returns (nf, n_receivers) like :meth:`receptance`.
        """
        if z is None:
            raise ValueError("z: None; a full-space model needs the receiver depth "
                             "(m, downwards from the axis)")
        xb, yb, zb = np.broadcast_arrays(np.ravel(x), np.ravel(y), np.ravel(z))
        return self.receptance(f, np.stack([xb, yb, zb], -1), component, **options)


#: the PiP reference tunnel of the literature (Forrest & Hunt 2006; Hussein & Hunt)
PIP_LINING = Material.from_young(50e9, 0.3, 2500.0, 0.03)
PIP_SOIL = Material(cp=944.0, cs=309.0, rho=2000.0, eta=0.1)


def pip_reference_tunnel() -> PipFullSpace:
    """Inner radius 2.75 m, 0.25 m concrete lining (E 50 GPa, nu 0.3, 2500 kg/m^3, eta 0.03)
    in soil cp 944, cs 309 m/s, 2000 kg/m^3, eta 0.1."""
    return PipFullSpace(a=2.75, h=0.25, lining=PIP_LINING, soil=PIP_SOIL)


#: The receivers of the acceptance test (x, y, z) in m, origin on the axis, z down: the
#: invert 10 m along the tunnel, and the soil 10 and 20 m above the axis at x = 0 and 10 m.
ACCEPTANCE_POINTS = np.array([
    [10.0, 0.0, 2.75],
    [0.0, 0.0, -10.0],
    [10.0, 0.0, -10.0],
    [0.0, 0.0, -20.0],
    [10.0, 0.0, -20.0],
])
