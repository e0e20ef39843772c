"""Analytical layered ground: Green's functions of a horizontally layered half-space.

The role of the "kandr" program of thesis ch. 4.2.1: an axisymmetric layered
visco-elastic half-space solved with the direct stiffness method (Kausel &
Roesset 1981) in the wavenumber domain, and a Hankel-transform integration
back to the receivers.

Physics and conventions
-----------------------
- Navier's equations (thesis eq. 2.3) with Lame constants lambda, mu; wave
  speeds ``cp = sqrt((lambda + 2 mu) / rho)``, ``cs = sqrt(mu / rho)``.
- Time dependence ``exp(+1j omega t)``.  Hysteretic damping: both Lame
  constants are multiplied by ``(1 + 1j eta)`` (eta = loss factor), so the
  complex wave speeds are ``c (1 + 1j eta)^(1/2)`` and the body wavenumbers
  ``omega / c`` have ``Im < 0``; outgoing waves decay as ``exp(-1j k r)``
  (cylindrical: Hankel functions of the second kind).
- ``z`` positive DOWNWARDS, free surface z = 0; a downward point load is
  positive and gives a positive static vertical displacement.
- Components "<response><load>", see :mod:`railvib.ground.base`.

Numerical method
----------------
For each frequency and horizontal wavenumber ``k`` the P-SV (2 DOF per
interface) and SH (1 DOF) stiffness matrices of the layers (stable form: only
decaying exponentials) and of the half-space are assembled and solved,
vectorised over all (frequency, wavenumber) pairs.  The surface response of a
point load is the Hankel transform

    u_z(r) = 1/(2 pi) int_0^inf k G_zz(k) J_0(k r) dk

(and J_1 / J_2 transforms for the other components).  The integration uses
composite Gauss-Legendre panels, graded geometrically (panel width ~ eta k)
through the region of the branch points and the surface-wave poles
``[0.8 omega/cp_max, omega/(0.6 cs_min)]`` so that the damping-broadened
peaks are resolved, with a width never larger than one period of the Bessel
oscillation at the farthest receiver, and carried on beyond it by at least the
same range again plus 12 / (thinnest layer thickness) (``exp(-24)`` decay of
the layer reflections).  The large-k asymptote of the integrand (the static
Boussinesq / Cerruti singularity of the top layer plus its ``1/k^2``
correction) is subtracted and integrated in closed form, so the point-load
singularity at r -> 0 is exact and the truncation error is small; a loaded
disc of radius ``a`` (uniform pressure, the load spectrum ``2 J_1(k a)/(k a)``)
gives finite values at r = 0.

Many distances and frequencies at once (the sleeper-receiver pairs of a
pass-by): frequencies within a ratio of 1.5 share one grid, and the integrand,
smooth on the scale of the damping-broadened poles (``eta k``), is evaluated on
merged panels only and interpolated inside each (product integration); the
Bessel moments of the interpolants over all distances are built once per group
(:meth:`LayeredHalfspace._hankel_group`).  ``_hankel_direct`` is the plain
per-frequency form the tests compare with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, special

from railvib import _validate as v
from railvib.errors import ConvergenceError
from railvib.ground import _stiffness as st
from railvib.ground.base import CARTESIAN_COMPONENTS, GroundModel, surface_points

__all__ = ["Layer", "LayeredHalfspace", "rayleigh_speed", "SURFACE_COMPONENTS"]

#: Components of :meth:`LayeredHalfspace.surface_receptance` (axisymmetric form).
SURFACE_COMPONENTS: tuple[str, ...] = ("zz", "rz", "zr", "rr", "tt")

_GAUSS_NODES = 8
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GAUSS_NODES)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
#: panel width / (eta k) in the pole region
_POLE_PANEL = 1.0
#: lowest phase speed searched for poles / modes, as a fraction of the smallest cs
_SLOWEST = 0.6
#: decay exponent k h beyond which layer reflections are neglected (2 k h = 24)
_LAYER_DECAY = 12.0
#: smallest k r at the start of the complex tail paths
_TAIL_KR = 8.0
#: frequencies within this ratio share one wavenumber grid in a Hankel transform
_GROUP_RATIO = 1.5
#: at most this many frequencies per shared grid
_GROUP_SIZE = 64
#: Bessel-matrix entries (nodes x distances) computed at once
_BESSEL_BLOCK = 1 << 21
#: integrand panel width / (eta k) through the poles and branch points (merged panels of
#: the product integration in LayeredHalfspace._hankel_group)
_INTEGRAND_POLE_PANEL = 0.35
#: integrand panel width times the depth of the layering, at most
_INTEGRAND_PHASE = 0.5
#: integrand panel width / k_lo below the branch points (k < k_lo)
_INTEGRAND_LOW = 0.1
#: (Bessel order, kernel mix) of each axisymmetric component, in units of 1/(2 pi)
_ORDER_TERMS: dict[str, list[tuple[int, dict[str, complex]]]] = {
    "zz": [(0, {"zz": 1.0})],
    "rz": [(1, {"Lz": -1j})],
    "zr": [(1, {"zL": -1j})],
    "rr": [(0, {"LL": 0.5, "TT": 0.5}), (2, {"LL": -0.5, "TT": 0.5})],
    "tt": [(0, {"LL": 0.5, "TT": 0.5}), (2, {"LL": 0.5, "TT": -0.5})],
}


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Layer:
    """One homogeneous, isotropic, visco-elastic layer (or the half-space).

    Parameters
    ----------
    thickness : float or None
        Layer thickness, m (> 0); ``None`` for the underlying half-space (the
        last layer of a :class:`LayeredHalfspace`).
    cp : float
        Compressional (P) wave speed, m/s.
    cs : float
        Shear (S) wave speed, m/s; ``cs < cp / (2/sqrt(3))`` i.e. Poisson's
        ratio in (-1, 0.5).
    rho : float
        Density, kg/m^3.
    loss_factor : float
        Hysteretic loss factor eta >= 0, applied to both Lame constants
        (``mu (1 + 1j eta)``, ``lambda (1 + 1j eta)``).  A material damping
        ratio beta (as in thesis table A.3) corresponds to ``eta = 2 beta``.
    """

    thickness: float | None
    cp: float
    cs: float
    rho: float
    loss_factor: float

    def __post_init__(self) -> None:
        if self.thickness is not None:
            v.positive("thickness", self.thickness)
        cp = v.positive("cp", self.cp)
        cs = v.positive("cs", self.cs)
        v.positive("rho", self.rho)
        v.in_range("loss_factor", self.loss_factor, 0.0, 2.0)
        ratio_min = 2.0 / math.sqrt(3.0)
        if not cp > ratio_min * cs:
            v._fail(
                "cs", self.cs,
                f"must be < cp * sqrt(3)/2 = {cp / ratio_min:.6g} m/s for cp = {cp!r} "
                "(Poisson's ratio must be in (-1, 0.5); cs < cp)",
            )

    @classmethod
    def from_moduli(cls, thickness, youngs_modulus, poisson_ratio, density, loss_factor):
        """Layer from Young's modulus E (Pa), Poisson's ratio nu (-1 < nu < 0.5) and density (kg/m^3)."""
        e = v.positive("youngs_modulus", youngs_modulus)
        nu = v.in_range("poisson_ratio", poisson_ratio, -1.0, 0.5,
                        lower_inclusive=False, upper_inclusive=False)
        rho = v.positive("density", density)
        mu = e / (2.0 * (1.0 + nu))
        lam = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
        return cls(thickness=thickness, cp=math.sqrt((lam + 2.0 * mu) / rho),
                   cs=math.sqrt(mu / rho), rho=rho, loss_factor=loss_factor)

    @property
    def is_halfspace(self) -> bool:
        """True for the underlying half-space (thickness None)."""
        return self.thickness is None

    @property
    def shear_modulus(self) -> float:
        """Shear modulus mu = rho cs^2, Pa (real part)."""
        return self.rho * self.cs ** 2

    @property
    def lame_lambda(self) -> float:
        """First Lame constant lambda = rho (cp^2 - 2 cs^2), Pa (real part)."""
        return self.rho * (self.cp ** 2 - 2.0 * self.cs ** 2)

    @property
    def poisson_ratio(self) -> float:
        """Poisson's ratio nu = lambda / (2 (lambda + mu))."""
        lam, mu = self.lame_lambda, self.shear_modulus
        return lam / (2.0 * (lam + mu))

    @property
    def youngs_modulus(self) -> float:
        """Young's modulus E = 2 mu (1 + nu), Pa (real part)."""
        return 2.0 * self.shear_modulus * (1.0 + self.poisson_ratio)

    @property
    def complex_cp(self) -> complex:
        """Complex P-wave speed ``cp sqrt(1 + 1j eta)``, m/s."""
        return self.cp * complex(1.0, self.loss_factor) ** 0.5

    @property
    def complex_cs(self) -> complex:
        """Complex S-wave speed ``cs sqrt(1 + 1j eta)``, m/s."""
        return self.cs * complex(1.0, self.loss_factor) ** 0.5


def rayleigh_speed(cp, cs):
    """Rayleigh-wave speed of an elastic half-space, m/s.

    The root in (0, cs) of the Rayleigh equation
    ``(2 - xi^2)^2 = 4 sqrt(1 - xi^2 cs^2/cp^2) sqrt(1 - xi^2)``, ``xi = c/cs``,
    solved as the cubic ``x^3 - 8 x^2 + (24 - 16 g) x - 16 (1 - g) = 0``
    (``x = xi^2``, ``g = cs^2/cp^2``), which has exactly one root in (0, 1).

    Parameters
    ----------
    cp, cs : float or array_like
        P- and S-wave speeds, m/s, with ``cp > 2 cs / sqrt(3)``.
    """
    cp_a = v.array("cp", cp, ndim=None, positive_values=True)
    cs_a = v.array("cs", cs, ndim=None, positive_values=True)
    cp_a, cs_a = np.broadcast_arrays(cp_a, cs_a)
    bad = ~(cp_a > 2.0 / math.sqrt(3.0) * cs_a)
    if np.any(bad):
        v._fail("cs", cs, "must be < cp * sqrt(3)/2 (Poisson's ratio in (-1, 0.5))")
    g = (cs_a / cp_a) ** 2
    out = np.empty(cp_a.shape)
    for idx in np.ndindex(cp_a.shape):
        gi = g[idx]
        poly = lambda x, gi=gi: ((x - 8.0) * x + 24.0 - 16.0 * gi) * x - 16.0 * (1.0 - gi)
        out[idx] = math.sqrt(optimize.brentq(poly, 0.0, 1.0, xtol=1e-15, rtol=1e-15)) * cs_a[idx]
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------
# the layered half-space
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class LayeredHalfspace(GroundModel):
    """A horizontally layered visco-elastic half-space.

    Parameters
    ----------
    layers : sequence of Layer
        From the surface down; every layer but the last has a finite
        thickness, the last is the half-space (``thickness=None``).  A single
        half-space layer is the homogeneous half-space.
    """

    layers: tuple[Layer, ...]

    def __post_init__(self) -> None:
        try:
            layers = tuple(self.layers)
        except TypeError:
            v._fail("layers", self.layers, "must be a sequence of Layer")
        if not layers:
            v._fail("layers", layers, "must contain at least the half-space layer")
        for i, lay in enumerate(layers):
            if not isinstance(lay, Layer):
                v._fail(f"layers[{i}]", lay, "must be a railvib.ground.Layer")
            last = i == len(layers) - 1
            if last and lay.thickness is not None:
                v._fail(f"layers[{i}].thickness", lay.thickness,
                        "the last layer is the half-space and must have thickness None")
            if not last and lay.thickness is None:
                v._fail(f"layers[{i}].thickness", None,
                        "only the last layer (the half-space) may have thickness None")
        object.__setattr__(self, "layers", layers)

    # ---------------------------------------------------------------- helpers

    @property
    def slowest_wave_speed(self) -> float:
        """0.9 x the lowest shear-wave speed of the layers, m/s (below any Rayleigh or
        Love phase speed of the medium: the Rayleigh speed is > 0.87 cs)."""
        return 0.9 * min(layer.cs for layer in self.layers)

    @property
    def interface_depths(self) -> np.ndarray:
        """Depths of the layer interfaces (top of each layer, then top of the half-space), m."""
        return np.concatenate([[0.0], np.cumsum([lay.thickness for lay in self.layers[:-1]])])

    def _layer_at(self, depth: float) -> Layer:
        d = self.interface_depths
        idx = int(np.searchsorted(d, depth, side="right")) - 1
        return self.layers[min(idx, len(self.layers) - 1)]

    def _discretise(self, extra_depths=()):
        """Sublayers (h, cp*, cs*, rho) with extra interfaces, half-space, interface depths."""
        bounds = list(self.interface_depths)
        depths = sorted(set([round(float(b), 12) for b in bounds]
                            + [round(float(d), 12) for d in extra_depths]))
        sub = []
        for top, bot in zip(depths[:-1], depths[1:]):
            lay = self._layer_at(0.5 * (top + bot))
            sub.append((bot - top, lay.complex_cp, lay.complex_cs, lay.rho))
        if depths[-1] < bounds[-1]:  # pragma: no cover - bounds are included
            raise AssertionError
        hs = self.layers[-1]
        # interfaces below the half-space top lie inside the half-space
        return sub, (hs.complex_cp, hs.complex_cs, hs.rho), depths

    def _speeds(self):
        cps = np.array([lay.cp for lay in self.layers])
        css = np.array([lay.cs for lay in self.layers])
        return cps, css

    def _h_min(self) -> float | None:
        h = [lay.thickness for lay in self.layers[:-1] if lay.thickness is not None]  # all have one
        return min(h) if h else None

    def _check_damping(self) -> float:
        etas = [lay.loss_factor for lay in self.layers]
        for i, e in enumerate(etas):
            if e <= 0.0:
                v._fail(f"layers[{i}].loss_factor", e,
                        "must be > 0 for the wavenumber integration (without damping the "
                        "surface-wave poles lie on the integration path); use e.g. 0.01")
        return min(etas)

    # ------------------------------------------------------- wavenumber domain

    def flexibility(self, f: ArrayLike, k: ArrayLike, load_depth: float = 0.0, receiver_depth: float = 0.0):
        """Wavenumber-domain Green's functions of the layered medium.

        For a plane-wave traction ``exp(1j (omega t - k xi))`` at depth
        ``load_depth``, the displacement at ``receiver_depth``.

        Parameters
        ----------
        f : array_like (n_f,)
            Frequencies, Hz.
        k : array_like (n_k,)
            Horizontal wavenumbers, rad/m (>= 0).
        load_depth, receiver_depth : float
            Depths, m (>= 0, z downward).

        Returns
        -------
        dict of complex ndarray (n_f, n_k), units m^3/N (displacement per unit
        2-D Fourier transform of the traction): ``"LL"``, ``"Lz"``, ``"zL"``,
        ``"zz"`` (P-SV; L = horizontal along the wavenumber direction,
        z = vertical, downward; first index response, second load) and
        ``"TT"`` (SH, horizontal transverse).
        """
        freq = v.frequencies("f", f)
        kk = v.array("k", k, non_negative_values=True)
        zl = v.non_negative("load_depth", load_depth)
        zr = v.non_negative("receiver_depth", receiver_depth)
        omega = np.repeat(2.0 * np.pi * freq, kk.size)
        kf = np.tile(kk, freq.size)
        g, gs = self._flex_flat(kf, omega, zl, zr, sh=True)
        shape = (freq.size, kk.size)
        return {"LL": g[:, 0, 0].reshape(shape), "Lz": g[:, 0, 1].reshape(shape),
                "zL": g[:, 1, 0].reshape(shape), "zz": g[:, 1, 1].reshape(shape),
                "TT": gs.reshape(shape)}

    def _flex_flat(self, k, omega, load_depth=0.0, receiver_depth=0.0, sh=False):
        sub, hs, depths = self._discretise((load_depth, receiver_depth))
        li = depths.index(round(float(load_depth), 12))
        ri = depths.index(round(float(receiver_depth), 12))
        # a zero wavenumber is a removable point of the formulation; nudge it
        k = np.where(k == 0.0, 1e-9 * np.maximum(omega, 1.0) / np.max(self._speeds()[1]), k)
        return st.flexibility(k, omega, sub, hs, li, ri, sh=sh)

    # -------------------------------------------------- surface Green's functions

    def surface_receptance(self, f: ArrayLike, r: ArrayLike, component: str = "zz", load_depth: float = 0.0,
                           receiver_depth: float = 0.0, load_radius: float = 0.0,
                           k_resolution: float = 1.0, k_range: float = 1.0) -> np.ndarray:
        """Receptance from a point (or disc) load to receivers at horizontal distances r.

        Parameters
        ----------
        f : array_like (n_f,)
            Frequencies, Hz (> 0).
        r : array_like (n_r,)
            Horizontal distances from the load axis, m (>= 0; r = 0 needs a
            disc load, ``load_radius > 0``).
        component : str
            Axisymmetric components: ``"zz"`` vertical displacement / vertical
            load; ``"rz"`` radial (outward) displacement / vertical load;
            ``"zr"`` vertical displacement at azimuth 0 / horizontal load in
            the azimuth-0 direction (the full field is ``cos(phi)`` times it);
            ``"rr"`` radial displacement / horizontal load at azimuth 0 (field
            ``u_r = cos(phi) rr``); ``"tt"`` horizontal displacement parallel
            to the load at azimuth 90 deg (field ``u_phi = -sin(phi) tt``).
        load_depth, receiver_depth : float
            Depths of the load and the receiver, m (z downward).  Buried cases
            need ``load_depth != receiver_depth`` (coincident buried depths
            are not implemented).
        load_radius : float
            Radius a of a uniformly loaded disc, m (0: point load).  The disc
            carries the unit force as a uniform traction.
        k_resolution, k_range : float
            Multipliers (>= 1 for accuracy checks) of the wavenumber point
            density and of the integration range beyond the pole region.

        Returns
        -------
        ndarray, complex, shape (n_f, n_r)
            Displacement per unit force, m/N.
        """
        comp = v.one_of("component", component, SURFACE_COMPONENTS)
        freq = v.frequencies("f", f)
        rr = v.array("r", r, non_negative_values=True)
        zl = v.non_negative("load_depth", load_depth)
        zr = v.non_negative("receiver_depth", receiver_depth)
        a = v.non_negative("load_radius", load_radius)
        res = v.in_range("k_resolution", k_resolution, 0.25, 64.0)
        rng = v.in_range("k_range", k_range, 0.25, 64.0)
        if a == 0.0 and np.any(rr == 0.0):
            v._fail("r", v._short(rr), "r = 0 is singular for a point load: use load_radius > 0" if zl == zr else
                    "r = 0 needs load_radius > 0: the point load's transform is evaluated by Hankel "
                    "functions, singular on the load axis (the response on the axis of a buried point "
                    "load is finite: take r = 1e-3 m)")
        if zl == zr and zl > 0.0:
            raise NotImplementedError(
                "coincident buried load and receiver depths (load_depth == receiver_depth > 0) "
                "are not implemented; use different depths or surface loads")
        eta_min = self._check_damping()
        out = self._hankel(freq, rr, (comp,), zl, zr, a, res, rng, eta_min)
        return out[comp]

    def transfer_receptance(self, f: ArrayLike, x: ArrayLike, y: ArrayLike, component: str = "zz",
                            load_radius: float = 0.0, k_resolution: float = 1.0,
                            k_range: float = 1.0) -> np.ndarray:
        """Surface transfer receptance (see :meth:`GroundModel.transfer_receptance`).

        Evaluated at ``r = hypot(x, y)``, azimuth ``phi = atan2(y, x)`` from the
        axisymmetric components of :meth:`surface_receptance`.  Components
        "<response><load>" with x along the track, y across, z downward.

        Returns complex (n_f, n_points), m/N.
        """
        comp = v.one_of("component", component, CARTESIAN_COMPONENTS)
        freq = v.frequencies("f", f)
        xa, ya = surface_points(x, y)
        a = v.non_negative("load_radius", load_radius)
        res = v.in_range("k_resolution", k_resolution, 0.25, 64.0)
        rng = v.in_range("k_range", k_range, 0.25, 64.0)
        r = np.hypot(xa, ya)
        if a == 0.0 and np.any(r == 0.0):
            v._fail("x, y", "a point at the load", "r = 0 is singular for a point load: use load_radius > 0")
        phi = np.arctan2(ya, xa)
        c, s = np.cos(phi), np.sin(phi)
        eta_min = self._check_damping()
        need = {"zz": ("zz",), "xz": ("rz",), "yz": ("rz",), "zx": ("zr",), "zy": ("zr",),
                "xx": ("rr", "tt"), "yy": ("rr", "tt"), "xy": ("rr", "tt"), "yx": ("rr", "tt")}[comp]
        ru, inv = np.unique(r, return_inverse=True)
        u = self._hankel(freq, ru, need, 0.0, 0.0, a, res, rng, eta_min)
        u = {key: val[:, inv] for key, val in u.items()}
        if comp == "zz":
            return u["zz"]
        if comp in ("xz", "yz"):
            return u["rz"] * (c if comp == "xz" else s)
        if comp in ("zx", "zy"):
            return u["zr"] * (c if comp == "zx" else s)
        if comp == "xx":
            return u["rr"] * c * c + u["tt"] * s * s
        if comp == "yy":
            return u["rr"] * s * s + u["tt"] * c * c
        return (u["rr"] - u["tt"]) * s * c

    # ------------------------------------------------------------ integration

    def _grid(self, omega, r_max, load_radius, res, rng, eta_min, dz, r_min=np.inf):
        """Real-axis Gauss-Legendre nodes and weights in k for circular frequencies ``omega``
        (the panels of :meth:`_grid_edges`): ``(nodes, weights, k_end)``."""
        edges, k_end = self._grid_edges(omega, r_max, load_radius, res, rng, eta_min, dz, r_min)
        nodes, weights = _gauss_panels(edges)
        return nodes, weights, k_end

    def _grid_edges(self, omega, r_max, load_radius, res, rng, eta_min, dz, r_min=np.inf):
        """Real-axis panel edges in k for circular frequencies ``omega``, and ``k_end``.

        ``omega`` is one circular frequency (rad/s) or an array of them that
        share the grid: every panel is then at most as wide as the grid of each
        frequency alone would make it (the pole-region grading runs from the
        lowest frequency's ``k_lo`` to the highest one's ``k_hi``, the end is
        the largest ``k_end``); for a single frequency the grid is the same.

        Returns ``(edges, k_end)`` (8-point Gauss-Legendre panels between the
        edges, :func:`_gauss_panels`); the integral beyond ``k_end`` is taken along the complex paths of :meth:`_tail_grid` (point loads) or
        is included here (disc loads: the real axis is carried further).
        """
        om = np.atleast_1d(np.asarray(omega, dtype=float))
        om_lo, om_hi = float(om.min()), float(om.max())
        cps, css = self._speeds()
        k_lo, k_lo_top = 0.8 * om_lo / cps.max(), 0.8 * om_hi / cps.max()
        k_hi_low, k_hi = om_lo / (_SLOWEST * css.min()), om_hi / (_SLOWEST * css.min())
        span = r_max + load_radius
        w_osc = 2.0 * np.pi / span if span > 0 else np.inf
        h_min = self._h_min()
        w_smooth = min(w_osc, 1.0 / h_min if h_min else np.inf)
        n1 = max(1, int(math.ceil(k_lo * res / min(w_osc, k_lo))))
        edges = list(np.linspace(0.0, k_lo, n1 + 1))
        # the narrowest panel of the uniform part [0, k_lo(omega)] over the group
        k_lo_all = 0.8 * om / cps.max()
        w_lin = float(np.min(k_lo_all / np.maximum(
            1, np.ceil(k_lo_all * res / np.minimum(w_osc, k_lo_all)))))
        kk = k_lo
        step_rel = _POLE_PANEL * eta_min / res
        while kk < k_hi:
            width = min(step_rel * kk, w_osc / res)
            if kk < k_lo_top:  # still the uniform part for a higher frequency
                width = min(width, w_lin)
            if kk >= k_hi_low:  # already the smooth part for a lower frequency
                width = min(width, w_smooth / res, 0.25 * kk / res)
            kk = min(kk + width, k_hi)
            edges.append(kk)
        k_end = k_hi * (1.0 + 0.25 * rng)
        if h_min:
            k_end += rng * _LAYER_DECAY / h_min
        if load_radius > 0:
            k_end += k_hi * rng + rng * 40.0 / load_radius
        # the complex tails use J_n = (H_n^(1) + H_n^(2))/2: start them where
        # k r >= 8 for every receiver, so that the large Y_n parts cannot cancel
        k_end = max(k_end, _TAIL_KR / r_min)
        edges.extend(_graded(k_hi, k_end, w_smooth / res, 0.25 / res))
        return np.asarray(edges), k_end

    @staticmethod
    def _tail_grid(r_min, r_max, res, rng, dz):
        """Nodes t >= 0 and weights for the complex tail paths k = K0 +- 1j t
        (the panels of :meth:`_tail_edges`)."""
        return _gauss_panels(LayeredHalfspace._tail_edges(r_min, r_max, res, rng, dz))

    @staticmethod
    def _tail_edges(r_min, r_max, res, rng, dz):
        """Panel edges in t >= 0 for the complex tail paths k = K0 +- 1j t.

        The Hankel-function factors decay as exp(-t r): geometric panels from
        0.5 / r_max up to t = 40 / r_min (exp(-40)).
        """
        t_end = 40.0 * rng / r_min
        w = 0.5 / (r_max * res)
        w_cap = np.pi / dz / res if dz > 0 else np.inf
        edges = [0.0]
        while edges[-1] < t_end:
            edges.append(min(edges[-1] + min(w, w_cap), t_end))
            w *= 1.0 + 0.5 / res
        return np.asarray(edges)

    def _asymptotes(self, omega):
        """Large-k asymptotes of k * kernel for a surface load on the top layer.

        ``k G(k) ~ A0 + A2 / k^2``: A0 from the static Boussinesq / Cerruti
        solution of the top layer (complex moduli), A2 by Richardson
        extrapolation of the top-layer half-space kernels.  Returns dict of
        (A0, A2) per kernel "zz", "Lz", "zL", "LL", "TT"; each array (n_f,).
        """
        top = self.layers[0]
        cp, cs, rho = top.complex_cp, top.complex_cs, top.rho
        mu = rho * cs * cs
        lam = rho * cp * cp - 2.0 * mu
        nu = lam / (2.0 * (lam + mu))
        a0 = {"zz": (1.0 - nu) / mu, "LL": (1.0 - nu) / mu, "TT": 1.0 / mu + 0j,
              "Lz": -1j * (1.0 - 2.0 * nu) / (2.0 * mu), "zL": 1j * (1.0 - 2.0 * nu) / (2.0 * mu)}
        k1 = 40.0 * np.abs(omega / cs)
        out = {}
        gk = []
        for kk in (k1, 2.0 * k1):
            g = st.psv_halfspace_stiffness(kk, omega, cp, cs, rho)
            g = st._inv2(g)
            gt = 1.0 / st.sh_halfspace_stiffness(kk, omega, cs, rho)
            gk.append((kk, {"LL": g[:, 0, 0], "Lz": g[:, 0, 1], "zL": g[:, 1, 0],
                            "zz": g[:, 1, 1], "TT": gt}))
        for key in a0:
            (ka, ga), (kb, gb) = gk
            fa = (ka * ga[key] - a0[key]) * ka * ka
            fb = (kb * gb[key] - a0[key]) * kb * kb
            out[key] = (np.full(omega.shape, a0[key], dtype=complex), (4.0 * fb - fa) / 3.0)
        return out

    def _hankel(self, freq, r, comps, zl, zr, a, res, rng, eta_min):
        """Hankel-transform integration of the kernels (see the module docstring).

        Frequencies within a ratio ``_GROUP_RATIO`` share one wavenumber grid
        (:meth:`_grid` of the group), so that the transform of all distances
        and frequencies of a group is one matrix product of the weighted
        integrands (frequencies x nodes) with the Bessel matrix
        ``J_n(k r)`` (nodes x distances), computed once per group.  Real axis
        ``[0, K0]`` on graded Gauss-Legendre panels; for point loads the rest
        ``[K0, inf)`` is split with ``J_n = (H_n^(1) + H_n^(2)) / 2`` and taken
        along ``k = K0 + 1j t`` (H^(1)) and ``k = K0 - 1j t`` (H^(2), the
        complex conjugate of H^(1) there), where the integrand decays as
        exp(-t r) (no singularity lies beyond K0, so the paths are equivalent
        to the real axis).  :meth:`_hankel_direct` is the plain reference.
        """
        out = {comp: np.empty((freq.size, r.size), dtype=complex) for comp in comps}
        hankel_cache: dict = {}
        for sel in _frequency_groups(freq):
            part = self._hankel_group(freq[sel], r, comps, zl, zr, a, res, rng, eta_min, hankel_cache)
            for comp in comps:
                out[comp][sel] = part[comp]
        return out

    def _hankel_group(self, freq, r, comps, zl, zr, a, res, rng, eta_min, hankel_cache=None):
        """:meth:`_hankel` for frequencies that share one wavenumber grid.

        Product integration (Filon type): the Bessel oscillation at the
        farthest distance sets the panels of the quadrature (:meth:`_grid`,
        :meth:`_tail_grid`, the grid of :meth:`_hankel_direct`), but the
        integrand varies on its own, wider scales (the damping-broadened
        poles, the branch points, the layers).  Consecutive panels are merged
        into integrand panels (:func:`_merge_panels`, widths
        :meth:`_integrand_widths`), the integrand is evaluated at their
        8 Gauss-Legendre nodes only and, inside each, taken as its degree-7
        interpolating polynomial.  The transform of all distances is then
        ``integrand @ M`` with the moments ``M = P B``: the Lagrange weights of
        the integrand nodes at the quadrature nodes, times the quadrature
        weights (and a disc load's spectrum), times the Bessel / Hankel matrix
        ``B`` at the quadrature nodes, built once per group of frequencies.
        Where no panels merge (low frequencies, short distances) this is the
        quadrature of :meth:`_hankel_direct` itself.
        """
        omega = 2.0 * np.pi * freq
        r_max, r_min = float(np.max(r)), float(np.min(r))
        dz = abs(zl - zr)
        contour = a == 0.0
        edges, k_end = self._grid_edges(omega, r_max, a, res, rng, eta_min, dz,
                                        r_min if contour else np.inf)
        real_widths, tail_widths = self._integrand_widths(omega, k_end, res, eta_min, dz)
        coarse = _merge_panels(edges, real_widths)
        nodes, wts = _gauss_panels(edges)
        k_s = _gauss_panels(coarse)[0]  # the integrand nodes on the real axis
        interp_real = _panel_interpolation(coarse, nodes, wts)
        if contour:
            t_edges = self._tail_edges(r_min, r_max, res, rng, dz)
            t_coarse = _merge_panels(t_edges, tail_widths)
            t, wt = _gauss_panels(t_edges)
            t_s = _gauss_panels(t_coarse)[0]
            interp_tail = _panel_interpolation(t_coarse, t, wt)
            k_up_s = k_end + 1j * t_s
            k = np.concatenate([k_s, k_up_s, np.conj(k_up_s)])
        else:
            k = k_s
        n_f, n_k = omega.size, k.size
        need_sh = any(c in ("rr", "tt") for c in comps)
        g, gsh = self._flex_flat(np.tile(k, n_f), np.repeat(omega, n_k), zl, zr, sh=need_sh)
        kern = {"LL": g[:, 0, 0], "Lz": g[:, 0, 1], "zL": g[:, 1, 0], "zz": g[:, 1, 1]}
        if need_sh:
            kern["TT"] = gsh
        kern = {key: val.reshape(n_f, n_k) for key, val in kern.items()}
        subtract = dz == 0.0
        if subtract:
            asym = self._asymptotes(omega)
            q = omega / self.layers[0].cs  # real, > 0
        # a disc load's spectrum oscillates in k: it goes into the moments, not the integrand
        load = 2.0 * special.j1(nodes * a) / (nodes * a) if a > 0 else None

        # integrands (frequencies x integrand nodes) of every (component, order),
        # stacked per Bessel order; the closed-form parts are added per row
        rows: dict[int, list[tuple[str, np.ndarray, np.ndarray | float]]] = {}
        for comp in comps:
            for order, mix in _ORDER_TERMS[comp]:
                integrand = sum(cf * kern[key] for key, cf in mix.items()) * k
                closed: np.ndarray | float = 0.0
                if subtract:
                    a0 = cast(np.ndarray, sum(cf * asym[key][0] for key, cf in mix.items()))[:, None]
                    a2 = cast(np.ndarray, sum(cf * asym[key][1] for key, cf in mix.items()))[:, None]
                    if a > 0:
                        integrand = integrand - a0
                        closed = a0 * _disc_integral(order, r, a)[None, :]
                    else:
                        integrand = integrand - a0 - a2 * _order_shape(order, k, q[:, None])
                        closed = a0 / r[None, :] + a2 * _order_closed(order, r[None, :],
                                                                      q[:, None])
                rows.setdefault(order, []).append((comp, integrand, closed))
        results = {comp: np.zeros((n_f, r.size), dtype=complex) for comp in comps}
        n_real = k_s.size
        for order, items in rows.items():
            stacked = np.concatenate([wi for _, wi, _ in items], axis=0)
            part = stacked[:, :n_real] @ _real_axis_moments(order, interp_real, nodes, load, r)
            if contour:
                m_up = _tail_moments(order, interp_tail, k_end + 1j * t, r,
                                     {} if hankel_cache is None else hankel_cache)
                part += stacked[:, n_real:n_real + t_s.size] @ m_up
                part += stacked[:, n_real + t_s.size:] @ np.conj(m_up)
            for i, (comp, _, closed) in enumerate(items):
                results[comp] += part[i * n_f:(i + 1) * n_f] + closed
        return {comp: val / (2.0 * np.pi) for comp, val in results.items()}

    def _integrand_widths(self, omega, k_end, res, eta_min, dz):
        """Widest integrand panels (:meth:`_hankel_group`) on the real axis and the tail paths.

        Returns two functions of the panel start (k, resp. t on ``k_end +- 1j t``),
        rad/m.  Real axis: below ``k_lo`` (all branch points lie beyond
        ``1.25 k_lo``) ``_INTEGRAND_LOW k_lo``; through the poles and branch points
        ``[k_lo, k_hi]`` ``_INTEGRAND_POLE_PANEL * eta k`` (a pole lies ``eta k / 2``
        off the axis: the interpolation error is ``rho^-8`` with ``rho`` of the
        Bernstein ellipse through it); beyond ``k_hi`` ``0.25 k``; everywhere at
        most ``_INTEGRAND_PHASE / D`` with ``D`` the depth of the layering plus
        ``|load_depth - receiver_depth|`` (the vertical phases ``exp(-nu D)``).
        Tails: ``0.25 max(k_end - k_hi, t)`` (the distance to the singularities,
        all at ``|Re k| <= k_hi``), at most ``_INTEGRAND_PHASE / |dz|``.  All
        divided by ``res``.
        """
        cps, css = self._speeds()
        k_lo = 0.8 * float(np.min(omega)) / cps.max()
        k_hi = float(np.max(omega)) / (_SLOWEST * css.min())
        depth = sum(lay.thickness for lay in self.layers[:-1] if lay.thickness is not None) + dz
        cap = _INTEGRAND_PHASE / depth if depth > 0 else np.inf
        tail_cap = _INTEGRAND_PHASE / dz if dz > 0 else np.inf
        step_pole = _INTEGRAND_POLE_PANEL * eta_min

        def real(k):
            w = np.where(k < k_lo, _INTEGRAND_LOW * k_lo, np.where(k < k_hi, step_pole * k, 0.25 * k))
            return np.minimum(w, cap) / res

        def tail(t):
            return np.minimum(0.25 * np.maximum(k_end - k_hi, t), tail_cap) / res

        return real, tail

    def _hankel_direct(self, freq, r, comps, zl, zr, a, res, rng, eta_min):
        """Hankel-transform integration, the direct form: the reference of :meth:`_hankel`.

        One wavenumber grid per frequency and the Bessel functions evaluated
        for every (node, distance) of every frequency.  Kept as the plain
        reference for the tests and ``benches/bench_layered.py``.

        Real axis ``[0, K0]`` on graded Gauss-Legendre panels; for point loads
        the rest ``[K0, inf)`` is split with ``J_n = (H_n^(1) + H_n^(2)) / 2``
        and taken along ``k = K0 + 1j t`` (H^(1)) and ``k = K0 - 1j t`` (H^(2)),
        where the integrand decays as exp(-t r) (no singularity lies beyond
        K0, so the paths are equivalent to the real axis).
        """
        omega_f = 2.0 * np.pi * freq
        r_max = float(np.max(r))
        dz = abs(zl - zr)
        r_min = float(np.min(r))
        grids = [self._grid(om, r_max, a, res, rng, eta_min, dz, r_min if a == 0.0 else np.inf)
                 for om in omega_f]
        contour = a == 0.0
        # node sets: real axis, and (point loads) the upper and lower tail paths
        k_parts, w_parts, f_parts, kind_parts = [], [], [], []
        if contour:
            t, wt = self._tail_grid(float(np.min(r)), r_max, res, rng, dz)
        for i_f, (nodes, wts, k_end) in enumerate(grids):
            k_parts.append(nodes.astype(complex))
            w_parts.append(wts.astype(complex))
            f_parts.append(np.full(nodes.size, i_f))
            kind_parts.append(np.zeros(nodes.size, dtype=np.int8))
            if contour:
                for sign, path_kind in ((1.0, 1), (-1.0, 2)):
                    k_parts.append(k_end + sign * 1j * t)
                    w_parts.append(sign * 1j * wt * 0.5)
                    f_parts.append(np.full(t.size, i_f))
                    kind_parts.append(np.full(t.size, path_kind, dtype=np.int8))
        k = np.concatenate(k_parts)
        w = np.concatenate(w_parts)
        fidx = np.concatenate(f_parts)
        kind = np.concatenate(kind_parts)
        order_idx = np.argsort(fidx, kind="stable")
        k, w, fidx, kind = k[order_idx], w[order_idx], fidx[order_idx], kind[order_idx]
        counts = np.bincount(fidx, minlength=freq.size)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        omega = omega_f[fidx]
        need_sh = any(c in ("rr", "tt") for c in comps)
        if contour:
            g, gsh = self._flex_flat(k, omega, zl, zr, sh=need_sh)
        else:
            g, gsh = self._flex_flat(k.real, omega, zl, zr, sh=need_sh)
        kern = {"LL": g[:, 0, 0], "Lz": g[:, 0, 1], "zL": g[:, 1, 0], "zz": g[:, 1, 1]}
        if need_sh:
            kern["TT"] = gsh
        subtract = dz == 0.0
        if subtract:
            asym = self._asymptotes(omega_f)
            q = omega_f / self.layers[0].cs  # real, > 0
        load = 2.0 * special.j1(k.real * a) / (k.real * a) if a > 0 else None

        terms = _ORDER_TERMS
        bessel = {}
        results = {}
        for comp in comps:
            total = np.zeros((freq.size, r.size), dtype=complex)
            for order, mix in terms[comp]:
                integrand = sum(cf * kern[key] for key, cf in mix.items()) * k
                if subtract:
                    a0 = cast(np.ndarray, sum(cf * asym[key][0] for key, cf in mix.items()))
                    a2 = cast(np.ndarray, sum(cf * asym[key][1] for key, cf in mix.items()))
                    if a > 0:
                        integrand = (integrand - a0[fidx]) * load
                    else:
                        integrand = integrand - a0[fidx] - a2[fidx] * _order_shape(order, k, q[fidx])
                elif a > 0:
                    integrand = integrand * load
                if order not in bessel:
                    bessel[order] = _path_bessel(order, k, r, kind)
                contrib = (w * integrand)[:, None] * bessel[order]
                part = np.add.reduceat(contrib, starts, axis=0)
                if subtract:
                    if a > 0:
                        part = part + a0[:, None] * _disc_integral(order, r, a)[None, :]
                    else:
                        part = part + a0[:, None] / r[None, :] \
                            + a2[:, None] * _order_closed(order, r[None, :], q[:, None])
                total += part
            results[comp] = total / (2.0 * np.pi)
        return results

    # ---------------------------------------------------------------- 2.5D form

    def receptance_25d(self, f: ArrayLike, k_x: ArrayLike, y: ArrayLike, component: str = "zz",
                       load_radius: float = 0.0, k_resolution: float = 1.0,
                       k_range: float = 1.0) -> np.ndarray:
        """The surface response in the (track wavenumber k_x, lateral offset y) domain.

        ``U(k_x, y) = int u(x, y) exp(+1j k_x x) dx`` for a unit point load at
        the origin (time dependence exp(+i omega t)), so that
        ``u(x, y) = 1/(2 pi) int U(k_x, y) exp(-1j k_x x) dk_x`` (inverse FFT).
        Computed as ``U = 1/(2 pi) int G(k_x, k_y) exp(-1j k_y y) dk_y`` from the
        layered-medium kernels, with the large-wavenumber asymptote subtracted
        and integrated in closed form (modified Bessel functions of
        ``sqrt(k_x^2 + q^2) |y|``).

        Parameters
        ----------
        f : array_like (n_f,)
            Frequencies, Hz.
        k_x : array_like (n_kx,)
            Wavenumbers along the track, rad/m (any sign).
        y : array_like (n_y,)
            Lateral offsets, m (y = 0 needs ``load_radius > 0``).
        component : str
            "<response><load>" with letters x, y, z (z downward).
        load_radius : float
            Radius of a uniformly loaded disc, m (0: point load).

        Returns
        -------
        ndarray, complex, shape (n_f, n_kx, n_y), units m^2/N.

        Notes
        -----
        Cost ~ n_f * n_kx * (a few hundred) stiffness solves.
        """
        comp = v.one_of("component", component, CARTESIAN_COMPONENTS)
        freq = v.frequencies("f", f)
        kx = v.array("k_x", k_x)
        ya = v.array("y", y)
        a = v.non_negative("load_radius", load_radius)
        res = v.in_range("k_resolution", k_resolution, 0.25, 64.0)
        rng = v.in_range("k_range", k_range, 0.25, 64.0)
        if a == 0.0 and np.any(ya == 0.0):
            v._fail("y", v._short(ya), "y = 0 is singular for a point load: use load_radius > 0")
        eta_min = self._check_damping()
        cps, css = self._speeds()
        h_min = self._h_min()
        y_abs = np.abs(ya)
        span = float(y_abs.max()) + a
        w_osc = 2.0 * np.pi / span
        odd = comp in ("yz", "zy", "xy", "yx")
        out = np.zeros((freq.size, kx.size, ya.size), dtype=complex)
        top = self.layers[0]
        asym = self._asymptotes(2.0 * np.pi * freq)
        for i_f, fr in enumerate(freq):
            om = 2.0 * np.pi * fr
            k_lo = 0.8 * om / cps.max()
            k_hi = om / (_SLOWEST * css.min())
            q = om / top.cs
            contour = a == 0.0
            if contour:
                t, wt = self._tail_grid(float(y_abs.min()), float(y_abs.max()), res, rng, 0.0)
            nodes_all, w_all, kx_all, kind_all, counts = [], [], [], [], []
            for kxv in kx:
                nodes, wts, k_end = self._grid_ky(abs(kxv), k_lo, k_hi, w_osc, h_min, a, res,
                                                  rng, eta_min)
                parts_k, parts_w, parts_kind = [nodes.astype(complex)], [wts.astype(complex)], \
                    [np.zeros(nodes.size, dtype=np.int8)]
                if contour:
                    # [k_end, inf) along ky = k_end +- 1j t (dky = +-1j dt)
                    for sign, path_kind in ((1.0, 1), (-1.0, 2)):
                        parts_k.append(k_end + sign * 1j * t)
                        parts_w.append(sign * 1j * wt)
                        parts_kind.append(np.full(t.size, path_kind, dtype=np.int8))
                nk = sum(p.size for p in parts_k)
                nodes_all.extend(parts_k)
                w_all.extend(parts_w)
                kind_all.extend(parts_kind)
                kx_all.append(np.full(nk, kxv))
                counts.append(nk)
            ky = np.concatenate(nodes_all)
            wy = np.concatenate(w_all)
            kind = np.concatenate(kind_all)
            kxf = np.concatenate(kx_all)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            kap = np.sqrt(kxf * kxf + ky * ky)
            if not contour:
                kap = kap.real
            g, gsh = self._flex_flat(kap, np.full(kap.size, om), 0.0, 0.0,
                                     sh=comp in ("xx", "yy", "xy", "yx"))
            c = kxf / kap
            s = ky / kap
            kern = {"zz": lambda G, T: G[:, 1, 1],
                    "xz": lambda G, T: G[:, 0, 1] * c, "yz": lambda G, T: G[:, 0, 1] * s,
                    "zx": lambda G, T: G[:, 1, 0] * c, "zy": lambda G, T: G[:, 1, 0] * s,
                    "xx": lambda G, T: G[:, 0, 0] * c * c + T * s * s,
                    "yy": lambda G, T: G[:, 0, 0] * s * s + T * c * c,
                    "xy": lambda G, T: (G[:, 0, 0] - T) * c * s,
                    "yx": lambda G, T: (G[:, 0, 0] - T) * c * s}[comp]
            integrand = kern(g, gsh)
            if a > 0:
                kr = kap * a
                integrand = integrand * (2.0 * special.j1(kr) / kr)
                closed = 0.0
            else:
                a0 = {key: asym[key][0][i_f] for key in asym}
                sub, closed = _asym_25d(comp, a0, kxf, ky, q, kx, y_abs, np.sign(ya))
                integrand = integrand - sub
            trig = _path_trig(ky, y_abs, kind, odd) * (np.sign(ya)[None, :] if odd else 1.0)
            part = np.add.reduceat((wy * integrand)[:, None] * trig, starts, axis=0)
            fac = -1j / np.pi if odd else 1.0 / np.pi
            out[i_f] = fac * part + closed
        return out

    def _grid_ky(self, kx, k_lo, k_hi, w_osc, h_min, a, res, rng, eta_min):
        ky_hi = math.sqrt(max(k_hi * k_hi - kx * kx, 0.0))
        edges = [0.0]
        kk = 0.0
        step_rel = _POLE_PANEL * eta_min / res
        while kk < ky_hi:
            kap = max(math.hypot(kx, kk), k_lo)
            kk = min(kk + min(step_rel * kap, w_osc / res), ky_hi)
            edges.append(kk)
        start = edges[-1]
        k_max = k_hi * (1.0 + 0.25 * rng)
        if h_min:
            k_max += rng * _LAYER_DECAY / h_min
        if a > 0:
            k_max += k_hi * rng + rng * 100.0 / a
        w_smooth = min(w_osc, 1.0 / h_min if h_min else np.inf)
        edges.extend(_graded(max(start, 0.1 * k_hi), k_max, w_smooth / res, 0.25 / res))
        e = np.asarray(edges)
        width = np.diff(e)
        nodes = (e[:-1, None] + width[:, None] * _GL_X[None, :]).ravel()
        weights = (width[:, None] * _GL_W[None, :]).ravel()
        return nodes, weights, float(e[-1])

    # ------------------------------------------------------------- dispersion

    def dispersion_map(self, f: ArrayLike, k: ArrayLike) -> np.ndarray:
        """Frequency-wavenumber map of the vertical surface response.

        The vertical surface displacement per unit vertical load in the
        (frequency, horizontal wavenumber) domain, ``G_zz(f, k)`` in m^3/N: the
        2-D Fourier transform of the point-load response, equal to the 2.5D
        response at track wavenumber ``k_x = k`` of a load uniform across the
        track.  Its peaks (in k at each f) lie on the surface-wave (Rayleigh)
        modes: plot ``20 log10 |map|`` as in thesis figs. 4.4-4.15.

        Returns complex (n_f, n_k).
        """
        return self.flexibility(f, k)["zz"]

    def _elastic_layers(self):
        """``(thickness, cp, cs, rho)`` of every layer (thickness None for the half-space),
        real wave speeds: the elastic medium, loss factors ignored."""
        return tuple((lay.thickness, lay.cp, lay.cs, lay.rho) for lay in self.layers)

    def dispersion_curves(self, f: ArrayLike, n_modes: int = 1, wave_type: str = "rayleigh",
                          n_scan: int = 2000) -> np.ndarray:
        """Modal dispersion curves: phase speeds of the surface-wave modes.

        What is computed
        ----------------
        The modes of the ELASTIC medium: the loss factors are ignored (the
        real wave speeds ``cp``, ``cs`` of the layers are used).  They are the
        real roots ``c`` of the secular function of the layered half-space for
        phase speeds below the shear speed of the half-space (the trapped, i.e.
        non-leaky, modes).  With damping the modal wavenumbers are complex and
        the peaks of :meth:`dispersion_map` broaden and shift; for a
        homogeneous half-space the damped phase speed ``omega / Re k`` is the
        elastic one times ``1 / Re (1 + 1j eta)^(-1/2)``, about
        ``1 + 3 eta^2 / 8`` (+0.4 % at eta = 0.1).

        The secular function is the determinant of the global matrix of the
        wave amplitudes (free-surface tractions, continuity of displacement
        and traction at every interface, only down-going waves in the
        half-space) of the project's partial waves
        (:mod:`railvib.ground._stiffness`).  Down-going waves are referred to
        the top of their layer and up-going waves to its bottom, so only
        decaying (or unimodular) exponentials appear and high frequencies or
        thick layers cannot overflow.  Unlike the determinant of the assembled
        stiffness matrix it has no poles (at the fixed-interface resonances of
        the layers, where a root next to a pole gives no sign change and is
        lost).  Scaled by ``exp(1j Im(nu) h) / nu`` per layer and partial wave
        it is real, continuous through the layers' P and S speeds and has no
        spurious zeros there.

        Root search
        -----------
        At each frequency the function is sampled at ``n_scan`` uniform phase
        speeds from ``0.6 min(cs)`` to the half-space shear speed, 40 more
        approaching it geometrically (where modes cut on), and, for every
        layer, where the vertical phase of its S (and P) waves advances by
        pi/12 (at high frequency the higher modes crowd just above a layer's
        wave speed, ``c - cs ~ cs (n pi cs / (omega h))^2 / 2``).  Sign changes
        are refined (Illinois regula falsi) to 1e-12 relative.  Two roots between two
        samples (no sign change) are caught where ``|det|`` has a local
        minimum without a sign change: the extremum there is located (golden
        section) and, if it crosses zero, both roots are refined.  A frequency
        with fewer roots than a lower one is scanned again, 8 times finer.

        Mode ordering: at each frequency the roots in increasing phase speed,
        mode 0 (the slowest) being the fundamental mode.  A mode that does not
        exist at a frequency (below its cut-off frequency) is NaN there; the
        next mode is not moved down into its place.  (Where the half-space is
        not the fastest material, a trapped mode can become leaky above some
        frequency; the numbering then counts the trapped modes.)

        Validation (tests/test_dispersion.py): against disba (Herrmann's
        surf96: Dunkin's delta matrix for Rayleigh, Haskell-Thomson for Love
        waves) on 4 m of (cp 300, cs 150 m/s) over (700, 350 m/s) and on the
        thesis' two-layer ground, modes 0-2, 2 Hz-1 kHz: within 1e-4 (the two
        codes agree to ~1e-6); the Rayleigh speed of a homogeneous half-space
        (:func:`rayleigh_speed`) to 1e-9.

        Parameters
        ----------
        f : array_like (n_f,)
            Frequencies, Hz.
        n_modes : int
            Number of modes, slowest (fundamental) first.
        wave_type : {"rayleigh", "love"}
            P-SV (Rayleigh) or SH (Love) modes.
        n_scan : int
            Uniform points of the scan in phase speed per frequency (>= 16).

        Returns
        -------
        ndarray (n_f, n_modes), m/s.  NaN marks a mode that does not exist at
        that frequency (below its cut-on frequency); it is not an error value.
        """
        freq = v.frequencies("f", f)
        n_modes = v.positive_int("n_modes", n_modes)
        wave_type = v.one_of("wave_type", wave_type, ("rayleigh", "love"))
        n_scan = v.positive_int("n_scan", n_scan)
        if n_scan < 16:
            v._fail("n_scan", n_scan, "must be >= 16")
        layers = self._elastic_layers()
        sh = wave_type == "love"
        c_hs = self.layers[-1].cs
        c_lo = _SLOWEST * min(lay.cs for lay in self.layers)
        omega = 2.0 * np.pi * freq

        def fun(c, om):
            return _secular(c, om, layers, sh)

        def grids(om, n):
            return [_phase_speed_grid(c_lo, c_hs, n, o, layers, sh) for o in om]

        roots = _secular_roots(fun, omega, grids(omega, n_scan), n_modes)
        # trapped modes do not normally disappear with increasing frequency: a frequency
        # with fewer roots than a lower one is scanned again, 8 times finer
        order = np.argsort(freq, kind="stable")
        counts = np.array([r.size for r in roots])[order]
        short = order[counts < np.maximum.accumulate(counts)]
        if short.size:
            fine = _secular_roots(fun, omega[short], grids(omega[short], 8 * n_scan), n_modes)
            for i, r in zip(short, fine):
                roots[i] = r
        out = np.full((freq.size, n_modes), np.nan)
        for i, r in enumerate(roots):
            out[i, :r.size] = r
        return out


# --------------------------------------------------------------------------
# secular function of the modes and its roots
# --------------------------------------------------------------------------

#: relative distance to a layer's P or S speed within which a phase speed is moved
#: off it (the scaled secular function is continuous there but evaluates 0/0)
_BRANCH_GAP = 1e-9


def _off_branch_points(c, layers):
    """Phase speeds moved off the layers' wave speeds by a relative 2e-9 (see _BRANCH_GAP)."""
    c = np.array(c, dtype=float)
    for _h, cp, cs, _rho in layers:
        for w in (cp, cs):
            near = np.abs(c - w) < _BRANCH_GAP * w
            c[near] = w * (1.0 + 2.0 * _BRANCH_GAP)
    return c


def _assemble_global(down, up, expo, hs_down, n_traction):
    """Global matrix of the wave amplitudes, shape (N, n, n).

    ``down[j]``, ``up[j]``: state vectors (N, n_state, n_w) of layer j's
    down-going waves at the top of the layer and up-going waves at its
    bottom; ``expo[j]`` (N, n_w): ``exp(-nu h)``; ``hs_down`` the half-space's
    down-going waves at its top.  The state is (displacements, tractions);
    rows: the ``n_traction`` free-surface tractions, then the continuity of the
    state at each interface (upper side minus lower side).  Columns per layer:
    down-going then up-going amplitudes, then the half-space's.
    """
    n_pts, n_state, n_w = hs_down.shape
    m = len(down)
    n = 2 * n_w * m + n_w
    g = np.zeros((n_pts, n, n), dtype=complex)
    tr = slice(n_state - n_traction, n_state)
    for j in range(m):
        e = expo[j][:, None, :]
        top = np.concatenate([down[j], up[j] * e], axis=2)
        bottom = np.concatenate([down[j] * e, up[j]], axis=2)
        cols = slice(2 * n_w * j, 2 * n_w * (j + 1))
        if j == 0:
            g[:, :n_traction, cols] = top[:, tr, :]
        else:
            r0 = n_traction + n_state * (j - 1)
            g[:, r0:r0 + n_state, cols] = -top
        r0 = n_traction + n_state * j
        g[:, r0:r0 + n_state, cols] = bottom
    cols = slice(2 * n_w * m, n)
    if m == 0:
        g[:, :, cols] = hs_down[:, tr, :]
    else:
        r0 = n_traction + n_state * (m - 1)
        g[:, r0:r0 + n_state, cols] = -hs_down
    return g


def _layer_scale(nu, k, thickness):
    """``exp(1j Im(nu) h) / (nu / k)`` for each partial wave of a layer, multiplied.

    Removes the odd dependence of the determinant on each ``nu`` (the
    down- and up-going waves swap when nu changes sign) and its unimodular
    phase where the wave propagates vertically: what is left is real and
    differs from an even function of the ``nu`` (analytic in ``nu^2``, so
    without a zero at ``nu = 0``) by the positive factor ``exp(-Re(nu) h)``,
    which keeps it bounded.
    """
    out = np.ones(k.shape, dtype=complex)
    for q in range(nu.shape[1]):
        out *= np.exp(1j * nu[:, q].imag * thickness) / (nu[:, q] / k)
    return out


def _psv_partial_waves(k, omega, cp, cs, rho, mu_ref):
    """Scaled state vectors of the P and SV partial waves of one layer (elastic).

    The partial waves of :func:`railvib.ground._stiffness._psv_wave_fields`
    with the state ``(u_L, u_z, sigma_zL, sigma_zz)`` scaled by
    ``(1, -1j, 1/(mu_ref k), -1j/(mu_ref k)) / k`` and the P-wave amplitudes by
    1j, which makes them real for real ``nu``: with ``p = nu_p/k``,
    ``q = nu_s/k``, ``g = mu/mu_ref``, ``b = 2 - (c/cs)^2``, the down-going
    waves at their reference are ``P: (1, -p, -2 g p, g b)``,
    ``SV: (q, -1, -g b, 2 g q)``, and the up-going ones ``R (down) diag(1, -1)``
    with ``R = diag(1, -1, -1, 1)``.

    Returns ``nu`` (N, 2), down-going and up-going states (N, 4, 2).
    """
    nu = np.stack([st.vertical_wavenumber(k, omega / cp), st.vertical_wavenumber(k, omega / cs)], 1)
    p, q = nu[:, 0] / k, nu[:, 1] / k
    g = rho * cs * cs / mu_ref
    gb = g * (2.0 - (omega / (k * cs)) ** 2)
    down = np.empty((k.size, 4, 2), dtype=complex)
    down[:, :, 0] = np.stack([np.ones_like(p), -p, -2.0 * g * p, gb * np.ones_like(p)], 1)
    down[:, :, 1] = np.stack([q, -np.ones_like(q), -gb * np.ones_like(q), 2.0 * g * q], 1)
    up = down * np.array([1.0, -1.0, -1.0, 1.0])[None, :, None] * np.array([1.0, -1.0])
    return nu, down, up


def _sh_partial_waves(k, omega, cs, rho, mu_ref):
    """Scaled states ``(u_T, sigma_zT / (mu_ref k))`` of the SH partial waves of one layer:
    down-going ``(1, -g q)``, up-going ``(1, g q)`` (``q = nu_s / k``, ``g = mu / mu_ref``).

    Returns ``nu`` (N, 1), down-going and up-going states (N, 2, 1).
    """
    nu = st.vertical_wavenumber(k, omega / cs)[:, None]
    gq = (rho * cs * cs / mu_ref) * nu / k[:, None]
    one = np.ones_like(gq)
    return nu, np.stack([one, -gq], 1), np.stack([one, gq], 1)


def _secular(c, omega, layers, sh):
    """Real secular function of the P-SV (Rayleigh) or SH (Love) modes at phase speeds c, (N,).

    ``layers``: ``(thickness, cp, cs, rho)`` from the surface down, the last
    (thickness None) the half-space, real (elastic) speeds.  The determinant
    of :func:`_assemble_global` times :func:`_layer_scale` of every layer:
    real up to rounding (the imaginary part is dropped).
    """
    c = _off_branch_points(c, layers)
    k = omega / c
    mu_ref = layers[-1][3] * layers[-1][2] ** 2

    def waves(cp, cs, rho):
        if sh:
            return _sh_partial_waves(k, omega, cs, rho, mu_ref)
        return _psv_partial_waves(k, omega, cp, cs, rho, mu_ref)

    down, up, expo = [], [], []
    scale = np.ones(k.shape, dtype=complex)
    for h, cp, cs, rho in layers[:-1]:
        nu, dn, upw = waves(cp, cs, rho)
        down.append(dn)
        up.append(upw)
        expo.append(np.exp(-nu * h))
        scale *= _layer_scale(nu, k, h)
    hs_down = waves(*layers[-1][1:])[1]
    n_traction = 1 if sh else 2
    det = np.linalg.det(_assemble_global(down, up, expo, hs_down, n_traction)) * scale
    return det.real


#: largest step of the vertical phase ``omega h sqrt(1/c_w^2 - 1/c^2)`` of any layer and
#: wave between two samples of the root scan, rad
_PHASE_STEP = np.pi / 12.0


def _phase_speed_grid(c_lo, c_hs, n_scan, omega, layers, sh):
    """Increasing phase speeds from c_lo to just below c_hs for the root scan at omega.

    ``n_scan`` uniform points; 40 more approaching c_hs geometrically (to
    1e-10 c_hs), where modes cut on; and, for every layer and wave speed
    ``c_w`` (cs, and cp for P-SV) below c_hs, the speeds at which the vertical
    phase ``omega h sqrt(1/c_w^2 - 1/c^2)`` steps by _PHASE_STEP: at high
    frequency the higher modes crowd just above the layers' wave speeds
    (``c - c_w ~ c_w (n pi c_w / (omega h))^2 / 2``), far closer than any
    uniform grid.
    """
    uniform = np.linspace(c_lo, c_hs, n_scan)[:-1]
    gap = (c_hs - c_lo) / (n_scan - 1)
    parts = [uniform, c_hs - np.geomspace(gap, 1e-10 * c_hs, 41)[1:]]
    for h, cp, cs, _rho in layers[:-1]:
        for c_w in ((cs,) if sh else (cs, cp)):
            if c_w >= c_hs:
                continue
            phase_max = omega * h * math.sqrt(1.0 / c_w ** 2 - 1.0 / c_hs ** 2)
            phase = np.arange(1.0, phase_max / _PHASE_STEP) * _PHASE_STEP
            parts.append(1.0 / np.sqrt(1.0 / c_w ** 2 - (phase / (omega * h)) ** 2))
    return np.unique(np.concatenate(parts))


#: points per batch of secular-function evaluations (memory ~ 600 bytes x dofs^2 each)
_SECULAR_BATCH = 20000
#: relative width to which the roots are refined
_ROOT_RTOL = 1e-12
#: relative width to which a minimum of |det| between two samples is located: two roots
#: closer than this are taken for a double root (a tangency), i.e. neither is reported
_DIP_RTOL = 1e-9


def _batched(fun, c, omega):
    """``fun(c, omega)`` over flat arrays, evaluated in batches of _SECULAR_BATCH."""
    out = np.empty(c.shape)
    for s in range(0, c.size, _SECULAR_BATCH):
        out[s:s + _SECULAR_BATCH] = fun(c[s:s + _SECULAR_BATCH], omega[s:s + _SECULAR_BATCH])
    if not np.all(np.isfinite(out)):  # pragma: no cover - bounded by construction
        raise ConvergenceError("dispersion_curves: the secular function is not finite at some "
                               "phase speeds; the root search cannot proceed")
    return out


def _secular_roots(fun, omega, grids, n_roots):
    """The lowest ``n_roots`` roots in phase speed of ``fun(c, omega)`` at each omega.

    ``fun`` maps flat arrays (c, omega) to the real secular function;
    ``grids[i]`` is the increasing sampling grid at ``omega[i]``.  Sign
    changes between samples are brackets.  Where ``|fun|`` has a local
    minimum without a sign change on either side (two roots between samples,
    or a near miss), the extremum between the neighbouring samples is located
    (golden section); if it has the opposite sign it splits the interval into
    two brackets.  All brackets are refined together (Illinois method) to a
    relative width _ROOT_RTOL.

    Returns a list (one per omega) of increasing root arrays (at most n_roots).
    """
    row = np.concatenate([np.full(g.size, i) for i, g in enumerate(grids)])
    c = np.concatenate(grids)
    vals = _batched(fun, c, omega[row])
    pos = vals > 0.0
    same_row = row[1:] == row[:-1]
    change = (pos[1:] != pos[:-1]) & same_row  # interval (c_j, c_j+1] holds a root
    # only the intervals below the n_roots-th sign change of their row matter
    before = np.cumsum(change) - change
    start = np.searchsorted(row[:-1], np.arange(omega.size))
    relevant = same_row & (before - before[np.minimum(start, before.size - 1)][row[:-1]] < n_roots)
    change &= relevant
    mag = np.abs(vals)
    dip = np.zeros(c.size, dtype=bool)
    dip[1:-1] = (relevant[:-1] & relevant[1:] & ~change[:-1] & ~change[1:]
                 & (mag[1:-1] <= mag[:-2]) & (mag[1:-1] < mag[2:]))
    j_b = np.nonzero(change)[0]
    row_b, lo, hi, f_lo, f_hi = row[j_b], c[j_b], c[j_b + 1], vals[j_b], vals[j_b + 1]
    j_d = np.nonzero(dip)[0]  # a dip at sample j: the interval (c_j-1, c_j+1)
    if j_d.size:
        row_d, sgn = row[j_d], np.where(pos[j_d], 1.0, -1.0)
        a, b = c[j_d - 1], c[j_d + 1]
        x = _golden_minimum(lambda xx: sgn * fun(xx, omega[row_d]), a, b)
        f_x = fun(x, omega[row_d])
        split = sgn * f_x < 0.0
        row_b = np.concatenate([row_b, row_d[split], row_d[split]])
        lo = np.concatenate([lo, a[split], x[split]])
        hi = np.concatenate([hi, x[split], b[split]])
        f_lo = np.concatenate([f_lo, vals[j_d - 1][split], f_x[split]])
        f_hi = np.concatenate([f_hi, f_x[split], vals[j_d + 1][split]])
    roots = _illinois(fun, omega[row_b], lo, hi, f_lo, f_hi)
    return [np.sort(roots[row_b == i])[:n_roots] for i in range(omega.size)]


def _illinois(fun, omega, lo, hi, f_lo, f_hi):
    """Roots in the brackets [lo, hi] (``f_lo``, ``f_hi`` of opposite signs), all at once.

    Regula falsi with the Illinois modification (the value at an end kept
    twice in a row is halved), which keeps the bracket and converges
    superlinearly; until every bracket is narrower than _ROOT_RTOL relative.
    """
    lo, hi, f_lo, f_hi = lo.copy(), hi.copy(), f_lo.copy(), f_hi.copy()
    kept = np.zeros(lo.shape, dtype=int)  # +1: lo kept last time, -1: hi kept
    for _ in range(200):
        active = (hi - lo > _ROOT_RTOL * hi) & (f_lo != 0.0) & (f_hi != 0.0)
        if not np.any(active):
            break
        x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        x = np.where(active & (x > lo) & (x < hi), x, 0.5 * (lo + hi))
        f_x = np.zeros_like(x)
        f_x[active] = fun(x[active], omega[active])
        left = active & ((f_x > 0.0) == (f_lo > 0.0)) & (f_x != 0.0)  # x replaces lo
        right = active & ~left
        f_hi = np.where(left & (kept == -1), 0.5 * f_hi, f_hi)
        f_lo = np.where(right & (kept == 1), 0.5 * f_lo, f_lo)
        lo, f_lo = np.where(left, x, lo), np.where(left, f_x, f_lo)
        hi, f_hi = np.where(right, x, hi), np.where(right, f_x, f_hi)
        kept = np.where(left, -1, np.where(right, 1, kept))
    return np.where(f_lo == 0.0, lo, np.where(f_hi == 0.0, hi, 0.5 * (lo + hi)))


_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))


def _golden_minimum(fun, a, b):
    """Location of the minimum of ``fun`` in each interval [a, b] (golden section, all at once)."""
    a, b = a.copy(), b.copy()
    x1 = a + _GOLDEN * (b - a)
    x2 = b - _GOLDEN * (b - a)
    f1, f2 = fun(x1), fun(x2)
    for _ in range(200):
        if np.all(b - a <= _DIP_RTOL * b):
            break
        left = f1 < f2  # the minimum is in [a, x2]
        b = np.where(left, x2, b)
        a = np.where(left, a, x1)
        x_new = np.where(left, a + _GOLDEN * (b - a), b - _GOLDEN * (b - a))
        f_new = fun(x_new)
        x1, x2, f1, f2 = (np.where(left, x_new, x2), np.where(left, x1, x_new),
                          np.where(left, f_new, f2), np.where(left, f1, f_new))
    return 0.5 * (a + b)


# --------------------------------------------------------------------------
# closed-form integrals
# --------------------------------------------------------------------------


def _bessel(order: int, x: np.ndarray) -> np.ndarray:
    if order == 0:
        return special.j0(x)
    if order == 1:
        return special.j1(x)
    return special.jv(order, x)


def _frequency_groups(freq: np.ndarray) -> list[np.ndarray]:
    """Indices of the frequencies that share one wavenumber grid: ascending runs
    within the ratio ``_GROUP_RATIO`` and at most ``_GROUP_SIZE`` long."""
    order = np.argsort(freq, kind="stable")
    groups, start = [], 0
    for i in range(1, order.size + 1):
        if (i == order.size or freq[order[i]] > _GROUP_RATIO * freq[order[start]]
                or i - start >= _GROUP_SIZE):
            groups.append(order[start:i])
            start = i
    return groups


def _gauss_panels(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of 8-point Gauss-Legendre rules on the panels between ``edges``."""
    width = np.diff(edges)
    nodes = (edges[:-1, None] + width[:, None] * _GL_X[None, :]).ravel()
    weights = (width[:, None] * _GL_W[None, :]).ravel()
    return nodes, weights


def _merge_panels(edges: np.ndarray, widest) -> np.ndarray:
    """Edges of panels made of consecutive panels of ``edges``, each as wide as
    ``widest(start)`` at most (a panel wider than that alone stays as it is):
    a subset of ``edges`` with the same ends."""
    limit = widest(edges[:-1])
    kept = [float(edges[0])]
    start, allowed = float(edges[0]), float(limit[0])
    for i in range(1, edges.size - 1):
        if edges[i + 1] - start > allowed:
            kept.append(float(edges[i]))
            start, allowed = float(edges[i]), float(limit[i])
    kept.append(float(edges[-1]))
    return np.asarray(kept)


def _lagrange_at(x: np.ndarray) -> np.ndarray:
    """Lagrange basis polynomials of the Gauss-Legendre nodes ``_GL_X`` on [0, 1] at x, (n, 8)."""
    out = np.ones((x.size, _GAUSS_NODES))
    for m in range(_GAUSS_NODES):
        for q in range(_GAUSS_NODES):
            if q != m:
                out[:, m] *= (x - _GL_X[q]) / (_GL_X[m] - _GL_X[q])
    return out


def _panel_interpolation(coarse: np.ndarray, nodes: np.ndarray, weights: np.ndarray):
    """Quadrature weights times the interpolation of the integrand from the nodes of
    the ``coarse`` panels to the quadrature ``nodes``: a sparse (n_coarse_nodes,
    n_nodes) matrix P with ``sum_j w_j f(k_j) B_j ~ sum_s f(k_s) (P B)_s``.
    A coarse panel that is one quadrature panel keeps its nodes (P = diag(w))."""
    from scipy import sparse

    n_coarse = (coarse.size - 1) * _GAUSS_NODES
    if n_coarse == nodes.size:  # no panels merged: the quadrature itself
        return sparse.diags(weights, format="csr")
    panel = np.clip(np.searchsorted(coarse, nodes, side="right") - 1, 0, coarse.size - 2)
    lo, width = coarse[panel], np.diff(coarse)[panel]
    x = (nodes - lo) / width
    basis = _lagrange_at(x)
    # quadrature nodes on a coarse panel's own Gauss nodes: the identity, exactly
    own = np.abs(x[:, None] - _GL_X[None, :]) < 1e-12
    basis = np.where(own.any(axis=1, keepdims=True), own.astype(float), basis)
    # column j (quadrature node j) holds the 8 nodes of its coarse panel: CSC directly
    rows = panel[:, None] * _GAUSS_NODES + np.arange(_GAUSS_NODES)[None, :]
    indptr = np.arange(nodes.size + 1) * _GAUSS_NODES
    return sparse.csc_matrix(((basis * weights[:, None]).ravel(), rows.ravel(), indptr),
                             shape=(n_coarse, nodes.size))


def _real_axis_moments(order, interp, nodes, load, r):
    """``interp @ (load J_order(k r))`` at the real-axis quadrature nodes, (n_coarse_nodes, n_r),
    in blocks of distances (at most ``_BESSEL_BLOCK`` Bessel values at once)."""
    from scipy import sparse

    weights = interp if load is None else interp @ sparse.diags(load)
    out = np.empty((interp.shape[0], r.size))
    step = max(1, _BESSEL_BLOCK // max(1, nodes.size))
    for j0 in range(0, r.size, step):
        rj = r[j0:j0 + step]
        out[:, j0:j0 + step] = weights @ _bessel(order, np.outer(nodes, rj))
    return out


def _tail_moments(order, interp, k_up, r, hankel_cache):
    """Moments of the upper tail path ``k_up = K0 + 1j t``: ``0.5j interp @ H_order^(1)(k r)``
    (the weight ``dk = 1j dt`` and the half of ``J_n = (H^(1) + H^(2)) / 2``); the lower
    path's are their complex conjugates (``H^(2)(conj z) = conj H^(1)(z)``).  The Hankel
    matrix depends on the path start K0 only (not on the frequencies): frequency groups
    that share K0 (at low frequencies K0 = _TAIL_KR / r_min) share it through
    ``hankel_cache`` (a dict, keyed by order and K0)."""
    key = (order, complex(k_up[0]))
    h = hankel_cache.get(key)
    if h is None:
        h = _hankel_fn(1, order, np.outer(k_up, r))
        hankel_cache[key] = h
    return 0.5j * (interp @ h)


def _graded(start, end, max_width, rel_width):
    """Panel edges after ``start`` up to ``end``: widths min(max_width, rel_width * k)."""
    edges = []
    kk = start
    while kk < end:
        kk = min(kk + min(max_width, rel_width * max(kk, 1e-300)), end)
        edges.append(kk)
    return edges


def _path_bessel(order, k, r, kind):
    """J_n(k r) on the real axis (kind 0); H_n^(1) (kind 1) and H_n^(2) (kind 2) on the tail paths."""
    out = np.empty((k.size, r.size), dtype=complex)
    real = kind == 0
    out[real] = _bessel(order, np.outer(k[real].real, r))
    for kd in (1, 2):
        sel = kind == kd
        if np.any(sel):
            out[sel] = _hankel_fn(kd, order, np.outer(k[sel], r))
    return out


#: |z| above which the Hankel functions use their asymptotic expansion.
_HANKEL_ASYMPTOTIC_MIN = 35.0
_HANKEL_TERMS = 14


#: (smallest |z|, terms) of Hankel's expansion: the first omitted term is < 1e-14 of the
#: sum for order <= 2 in each range (14 terms from |z| = 35: < 5e-13)
_HANKEL_TERM_RANGES = ((_HANKEL_ASYMPTOTIC_MIN, _HANKEL_TERMS), (100.0, 8), (400.0, 6))


def _hankel_fn(kind: int, order: int, z: np.ndarray) -> np.ndarray:
    """H_order^(kind)(z): scipy (AMOS) for small |z|, Hankel's expansion (DLMF 10.17.3-4,
    relative error < 5e-13 for |z| > 35 and order <= 2; fewer terms at larger |z|, see
    _HANKEL_TERM_RANGES, summed by Horner's rule) for large |z|, which is most of the
    tail paths and many times faster."""
    out = np.empty(z.shape, dtype=complex)
    mag = np.abs(z)
    small = ~(mag > _HANKEL_ASYMPTOTIC_MIN)
    fn = special.hankel1 if kind == 1 else special.hankel2
    if np.any(small):
        out[small] = fn(order, z[small])
    sign = 1.0 if kind == 1 else -1.0
    mu = 4.0 * order * order
    # coefficients of the series in 1/z: c_m = prod_j (+-1j) (mu - (2j - 1)^2) / (8 j)
    coef = [1.0 + 0j]
    for m in range(1, _HANKEL_TERMS):
        coef.append(coef[-1] * sign * 1j * (mu - (2 * m - 1) ** 2) / (8.0 * m))
    bounds = [lo for lo, _ in _HANKEL_TERM_RANGES[1:]] + [np.inf]
    for (lo, n_terms), hi in zip(_HANKEL_TERM_RANGES, bounds):
        sel = (mag > lo) & (mag <= hi)
        if not np.any(sel):
            continue
        zb = z[sel]
        inv = 1.0 / zb
        total = np.full(zb.shape, coef[n_terms - 1])
        for m in range(n_terms - 2, -1, -1):
            total = total * inv + coef[m]
        phase = zb - (0.5 * order + 0.25) * np.pi
        out[sel] = np.sqrt(2.0 / np.pi * inv) * np.exp(sign * 1j * phase) * total
    return out


def _path_trig(ky, y_abs, kind, odd):
    """cos / sin(ky |y|) on the real axis; their exp(+-1j ky |y|) halves on the tail paths."""
    out = np.empty((ky.size, y_abs.size), dtype=complex)
    real = kind == 0
    arg = np.outer(ky[real].real, y_abs)
    out[real] = np.sin(arg) if odd else np.cos(arg)
    for kd, sign in ((1, 1.0), (2, -1.0)):
        sel = kind == kd
        if np.any(sel):
            half = 0.5 * np.exp(sign * 1j * np.outer(ky[sel], y_abs))
            out[sel] = sign * half / 1j if odd else half
    return out


def _order_shape(order, k, q):
    """Regular functions ~ 1/k^2 at large k with closed-form J_order Hankel integrals."""
    if order == 0:
        return k / (k * k + q * q) ** 1.5
    if order == 1:
        return k * k / (k * k + q * q) ** 2
    return k ** 3 / (k * k + q * q) ** 2.5


def _order_closed(order, r, q):
    """int_0^inf _order_shape(order, k, q) J_order(k r) dk."""
    if order == 0:
        return np.exp(-q * r) / q
    if order == 1:
        return 0.5 * r * special.k0(q * r)
    return r * np.exp(-q * r) / 3.0


def _disc_integral(order, r, a):
    """int_0^inf (2 J1(k a)/(k a)) J_order(k r) dk (Weber-Schafheitlin), -> 1/r for a -> 0."""
    r = np.asarray(r, dtype=float)
    out = np.empty(r.shape)
    inside = r < a
    ri, ro = r[inside], r[~inside]
    mi, mo = (ri / a) ** 2, (a / ro) ** 2
    if order == 0:
        out[inside] = 2.0 / a * special.hyp2f1(0.5, -0.5, 1.0, mi)
        out[~inside] = special.hyp2f1(0.5, 0.5, 2.0, mo) / ro
    elif order == 1:
        out[inside] = ri / (a * a)
        out[~inside] = 1.0 / ro
    else:
        out[inside] = ri * ri / (4.0 * a ** 3) * special.hyp2f1(1.5, 0.5, 3.0, mi)
        out[~inside] = special.hyp2f1(1.5, -0.5, 2.0, mo) / ro
    return out


def _asym_25d(comp, a0, kxf, ky, q, kx, y_abs, y_sign):
    """Large-wavenumber asymptote of the 2.5D integrand and its closed-form y integral."""
    kap2 = kxf * kxf + ky * ky + q * q
    s = np.sqrt(kx * kx + q * q)[:, None]
    kxc = kx[:, None]
    sy = s * y_abs[None, :]
    k0 = special.k0(sy)
    k1 = special.k1(sy)
    ex = np.exp(-sy)
    sg = y_sign[None, :]
    if comp == "zz":
        sub = a0["zz"] / np.sqrt(kap2)
        closed = a0["zz"] / np.pi * k0
    elif comp in ("xz", "zx"):
        key = "Lz" if comp == "xz" else "zL"
        sub = a0[key] * kxf / kap2
        closed = a0[key] * kxc * ex / (2.0 * s)
    elif comp in ("yz", "zy"):
        key = "Lz" if comp == "yz" else "zL"
        sub = a0[key] * ky / kap2
        closed = -0.5j * a0[key] * sg * ex
    elif comp in ("xx", "yy"):
        al, at = a0["LL"], a0["TT"]
        if comp == "yy":
            sub = (al * ky * ky + at * kxf * kxf) / kap2 ** 1.5
            closed = (al * (k0 - sy * k1) + at * kxc * kxc * (y_abs / s) * k1) / np.pi
        else:
            sub = (al * kxf * kxf + at * ky * ky) / kap2 ** 1.5
            closed = (al * kxc * kxc * (y_abs / s) * k1 + at * (k0 - sy * k1)) / np.pi
    else:  # xy, yx
        d = a0["LL"] - a0["TT"]
        sub = d * kxf * ky / kap2 ** 1.5
        closed = -1j / np.pi * d * kxc * (sg * y_abs) * k0
    return sub, closed
