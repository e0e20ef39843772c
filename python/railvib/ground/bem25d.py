"""2.5D boundary-element ground model (the role of WANDS in thesis ch. 2.2, 4, app. E).

The ground cross-section (y across the track, z DOWNWARD) is described by
3-node quadratic boundary elements; the track direction x is handled by a
Fourier transform: for every frequency f and track wavenumber k_x the BE
matrices H and G of each homogeneous sub-domain are assembled and solved in
Rust (``railvib._core.bem25d_solve``: faer dense LU, rayon over the (f, k_x)
pairs, GIL released), and the response along the track is rebuilt by the
inverse Fourier transform.

Conventions (as everywhere in railvib): SI units; time dependence
``exp(+1j omega t)``; hysteretic damping (complex Lame constants
``(1 + 1j eta)``); ``U(k_x) = int u(x) exp(+1j k_x x) dx`` and
``u(x) = 1/(2 pi) int U(k_x) exp(-1j k_x x) dk_x`` (the convention of
:meth:`railvib.ground.LayeredHalfspace.receptance_25d`); components
``"<response><load>"``.

Model summary
-------------
- Kernel: the 2.5D full-space Green's functions (3-D Stokes solution
  transformed along x; K0..K3 of complex argument).
- Sub-domains: homogeneous; nodes shared by two sub-domains carry continuity of
  displacement and equilibrium of traction (layer interfaces).
- Boundary conditions per node and component ``c_a u + c_b t = cc`` (thesis
  eq. 2.15): free surface (``c_a = 0, c_b = 1``), rigid (``c_a = 1, c_b = 0``),
  or an impedance; ``cc`` is the load.
- Loads: a unit point force at a node, applied as the traction
  ``N_node / w`` (``w = int N_node J``) so that its resultant is exactly 1 N for
  any element size (the thesis app. E problem, solved in closed form); the
  force is a delta along the track (flat spectrum in k_x).
- Truncation: each open end of the mesh is continued by an "edge element" to
  infinity along the boundary with the decay ``exp(-1j kappa s)`` of the
  dominant surface wave (``kappa = sqrt(k_R^2 - k_x^2)``, Im < 0), which removes
  most of the spurious end reflection; ``edge="none"`` gives plain truncation.
- Symmetries used: ``+-k_x`` (any 2.5D model: ``u_c(-k) = p_c p_l u_c(k)``
  with ``p_x = -1``, ``p_y = p_z = 1``) and, for meshes symmetric in y with
  the load at y = 0, the mirror symmetry (half-size systems).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from railvib import _validate as v
from railvib.ground.base import CARTESIAN_COMPONENTS, GroundModel, surface_points
from railvib.ground.layered import Layer, LayeredHalfspace, rayleigh_speed

__all__ = ["Mesh", "BoundaryConditions", "Model", "halfspace", "layered", "flat_surface_mesh",
           "layered_mesh", "wavenumber_grid", "rectangular_load_spectrum", "NODES_PER_WAVELENGTH",
           "MIN_NODES_PER_WAVELENGTH", "MESH_ERROR_DB", "max_element_length", "nodes_per_wavelength",
           "expected_mesh_error_db", "warn_if_coarse", "FundamentalModeSpeed"]

#: the default mesh rule: nodes (of the 3-node elements) per shortest shear
#: wavelength at the top frequency; it keeps the surface receptance within
#: about 0.3 dB of the layered model at 4-10 m (see MESH_ERROR_DB)
NODES_PER_WAVELENGTH = 14.0
#: the coarsest mesh accepted (thesis eq. 4.1: element <= lambda / 3); meshes
#: between this and NODES_PER_WAVELENGTH are solved with a warning
MIN_NODES_PER_WAVELENGTH = 6.0
#: measured error of the surface receptance (dB, the BE model reads high)
#: against the layered model at the top frequency of the mesh, at 4 and 10 m
#: from the load (soft half-space cs 120 m/s, eta 0.1, at 40 and 80 Hz; the
#: worse of the two): (nodes per shear wavelength, dB)
MESH_ERROR_DB = ((6.0, 1.5), (8.0, 0.9), (10.0, 0.55), (12.0, 0.45), (14.0, 0.31), (16.0, 0.22))
_AXES = {"x": 0, "y": 1, "z": 2}
_PARITY = np.array([-1.0, 1.0, 1.0])


def _core():
    try:
        from railvib import _core
    except ImportError as exc:  # pragma: no cover
        raise ImportError("railvib._core (the Rust extension) is not available") from exc
    if not hasattr(_core, "bem25d_solve"):
        raise NotImplementedError(
            "this build of railvib._core does not include the 2.5D BE solver (Rust feature 'bem')")
    return _core


# --------------------------------------------------------------------------
# mesh
# --------------------------------------------------------------------------


def _index(name: str, value, n: int, what: str) -> int:
    """An integer index in [0, n - 1] (ValueError naming ``name`` otherwise)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        v._fail(name, value, f"must be an integer {what} index")
    if not 0 <= int(value) < n:
        v._fail(name, value, f"must be a {what} index in [0, {n - 1}]")
    return int(value)


def _truncated_ends(entries, n_nodes: int, elements: np.ndarray, domains: list) -> tuple:
    """``Mesh.truncated_ends`` checked: (domain, node) pairs, each node an
    open end of that sub-domain's boundary (an end node of exactly one of its
    elements)."""
    try:
        pairs = [tuple(e) for e in entries]
    except TypeError:
        v._fail("truncated_ends", entries, "must be a sequence of (domain, node) pairs")
    open_ends = []
    for idx, _ in domains:
        ends = elements[idx][:, [0, 2]].ravel()
        count = np.bincount(ends, minlength=n_nodes)
        mids = set(int(n) for n in elements[idx][:, 1])
        open_ends.append(sorted(int(n) for n in np.flatnonzero(count == 1) if int(n) not in mids))
    out = []
    for t, pair in enumerate(pairs):
        name = f"truncated_ends[{t}]"
        if len(pair) != 2:
            v._fail(name, pair, "must be a (domain, node) pair")
        d = _index(f"{name} = {pair!r}: domain", pair[0], len(domains), "sub-domain")
        n = _index(f"{name} = {pair!r}: node", pair[1], n_nodes, "node")
        if n not in open_ends[d]:
            v._fail(name, pair, f"node {n} is not an open end of the boundary of sub-domain {d} "
                    f"(its open ends are nodes {open_ends[d]})")
        out.append((d, n))
    return tuple(out)


@dataclass(frozen=True)
class Mesh:
    """A 2.5D boundary-element mesh.

    Parameters
    ----------
    nodes : array (n, 2)
        (y, z) of the nodes, m (z downward).
    elements : int array (n_e, 3)
        Node indices (end, mid, end) of the quadratic elements.  The element
        normal is ``(tau_z, -tau_y)`` with tau = dX/dxi: a surface traversed in
        +y has the normal -z (upward).
    domains : tuple of (element indices, flipped flags)
        Per homogeneous sub-domain, its boundary elements and whether each
        one's normal must be reversed to point OUT of that sub-domain.
    truncated_ends : tuple of (domain, node)
        Open ends of a sub-domain boundary that are truncations of an infinite
        boundary (continued by edge elements).  Any other open end is an error.
    """

    nodes: np.ndarray
    elements: np.ndarray
    domains: tuple
    truncated_ends: tuple = ()

    def __post_init__(self) -> None:
        nodes = v.array("nodes", self.nodes, ndim=2)
        if nodes.shape[1] != 2:
            v._fail("nodes", f"array of shape {nodes.shape}", "must have shape (n, 2): (y, z)")
        el = np.asarray(self.elements)
        if el.ndim != 2 or el.shape[1] != 3 or not np.issubdtype(el.dtype, np.integer):
            v._fail("elements", f"array of shape {el.shape}", "must be an integer array (n_e, 3)")
        if el.min() < 0 or el.max() >= nodes.shape[0]:
            v._fail("elements", "node index out of range", f"must be in [0, {nodes.shape[0] - 1}]")
        x0, x1, x2 = nodes[el[:, 0]], nodes[el[:, 1]], nodes[el[:, 2]]
        lengths = np.hypot(*(x2 - x0).T)
        half = np.minimum(np.hypot(*(x1 - x0).T), np.hypot(*(x2 - x1).T))
        bad = np.flatnonzero((lengths <= 0) | (half <= 0))
        if bad.size:
            v._fail(f"elements[{bad[0]}]", el[bad[0]].tolist(), "zero-length element (coincident nodes)")
        doms = []
        for d, dom in enumerate(self.domains):
            try:
                idx, flip = dom
            except (TypeError, ValueError):
                v._fail(f"domains[{d}]", dom, "must be (element indices, flipped flags)")
            idx = np.asarray(idx, dtype=np.int64).ravel()
            flip = np.asarray(flip, dtype=bool).ravel()
            if idx.size == 0 or idx.size != flip.size or idx.min() < 0 or idx.max() >= el.shape[0]:
                v._fail(f"domains[{d}]", f"{idx.size} elements / {flip.size} flags",
                        "needs >= 1 valid element index and one flag per element")
            doms.append((idx, flip))
        if not doms:
            v._fail("domains", self.domains, "needs at least one sub-domain")
        ends = _truncated_ends(self.truncated_ends, nodes.shape[0], el, doms)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "elements", el.astype(np.int64))
        object.__setattr__(self, "domains", tuple(doms))
        object.__setattr__(self, "truncated_ends", ends)

    @property
    def element_lengths(self) -> np.ndarray:
        """Chord length of each element, m."""
        x0, x2 = self.nodes[self.elements[:, 0]], self.nodes[self.elements[:, 2]]
        return np.hypot(*(x2 - x0).T)

    def locate(self, y, z: float = 0.0) -> list[tuple[int, float]]:
        """(element, xi) of boundary points at lateral positions y on the line z (straight elements)."""
        ya = v.array("y", y)
        out = []
        x0 = self.nodes[self.elements[:, 0]]
        x2 = self.nodes[self.elements[:, 2]]
        on_line = (np.abs(x0[:, 1] - z) < 1e-9) & (np.abs(x2[:, 1] - z) < 1e-9)
        for yy in ya:
            lo = np.minimum(x0[:, 0], x2[:, 0])
            hi = np.maximum(x0[:, 0], x2[:, 0])
            cand = np.flatnonzero(on_line & (lo - 1e-12 <= yy) & (yy <= hi + 1e-12))
            if cand.size == 0:
                v._fail("y", float(yy), f"must lie on the meshed boundary at z = {z} "
                        f"(y in [{x0[on_line, 0].min() if on_line.any() else np.nan:.6g}, "
                        f"{x2[on_line, 0].max() if on_line.any() else np.nan:.6g}] m)")
            e = int(cand[0])
            xi = 2.0 * (yy - x0[e, 0]) / (x2[e, 0] - x0[e, 0]) - 1.0
            out.append((e, float(np.clip(xi, -1.0, 1.0))))
        return out


def core_mesh(mesh: Mesh, materials, boundary_conditions: "BoundaryConditions") -> dict:
    """The BE mesh as the Rust solvers take it (``mesh`` of ``_core.bem25d_solve``
    and ``_core.febe25d_solve``): nodes, elements, per sub-domain (cp, cs, rho,
    loss factor, element indices, flipped flags), the boundary-condition
    coefficients and the truncated ends."""
    domains = [(m.cp, m.cs, m.rho, m.loss_factor, [int(i) for i in idx], [bool(b) for b in fl])
               for m, (idx, fl) in zip(materials, mesh.domains)]
    return {"nodes": np.ascontiguousarray(mesh.nodes), "elements": np.ascontiguousarray(mesh.elements),
            "domains": domains, "bc_ca": np.ascontiguousarray(boundary_conditions.ca),
            "bc_cb": np.ascontiguousarray(boundary_conditions.cb),
            "truncated_ends": [(int(d), int(n)) for d, n in mesh.truncated_ends]}


@dataclass(frozen=True)
class BoundaryConditions:
    """Per node and component (x, y, z): ``ca u + cb t = load`` (thesis eq. 2.15).

    Interface nodes (shared by two sub-domains) ignore their entries.
    ``BoundaryConditions.free(n)`` is the traction-free surface.
    """

    ca: np.ndarray
    cb: np.ndarray

    def __post_init__(self) -> None:
        ca = np.asarray(self.ca, dtype=complex)
        cb = np.asarray(self.cb, dtype=complex)
        if ca.ndim != 2 or ca.shape[1] != 3 or ca.shape != cb.shape:
            v._fail("ca", f"shape {ca.shape}", "ca and cb must have the same shape (n_nodes, 3)")
        if not (np.all(np.isfinite(ca)) and np.all(np.isfinite(cb))):
            v._fail("ca, cb", "non-finite values", "must be finite")
        if np.any((ca == 0) & (cb == 0)):
            v._fail("ca, cb", "both zero", "ca and cb must not both be 0 for a node component")
        object.__setattr__(self, "ca", ca)
        object.__setattr__(self, "cb", cb)

    @classmethod
    def free(cls, n_nodes: int) -> "BoundaryConditions":
        """Traction-free boundary (t = 0) at every node."""
        return cls(np.zeros((n_nodes, 3)), np.ones((n_nodes, 3)))


def checked_materials(mesh: Mesh, materials, damping_needed_for: str | None) -> tuple:
    """``materials`` as a tuple of one :class:`Layer` per sub-domain of ``mesh``,
    each checked (ValueError naming ``mesh`` or ``materials[i]``); with
    ``damping_needed_for`` (why, in words) every loss factor must be > 0."""
    if not isinstance(mesh, Mesh):
        v._fail("mesh", type(mesh).__name__, "must be a bem25d.Mesh")
    mats = tuple(materials)
    if len(mats) != len(mesh.domains):
        v._fail("materials", len(mats), f"need one Layer per BE sub-domain ({len(mesh.domains)})")
    for i, m in enumerate(mats):
        if not isinstance(m, Layer):
            v._fail(f"materials[{i}]", m, "must be a railvib.ground.Layer")
        if damping_needed_for is not None and m.loss_factor <= 0:
            v._fail(f"materials[{i}].loss_factor", m.loss_factor, f"must be > 0 ({damping_needed_for})")
    return mats


def flat_surface_mesh(element_length: float, width: float, z: float = 0.0):
    """Nodes (y, z) and elements of a straight line at depth z from -width/2 to width/2.

    The number of elements is even so that y = 0 is an element end node (the
    load node); element_length is rounded down to fit.
    """
    el = v.positive("element_length", element_length)
    w = v.positive("width", width)
    ne = 2 * max(1, int(math.ceil(w / (2.0 * el) - 1e-9)))
    y = np.linspace(-w / 2.0, w / 2.0, 2 * ne + 1)
    nodes = np.column_stack([y, np.full(y.size, float(z))])
    elements = np.column_stack([np.arange(ne) * 2, np.arange(ne) * 2 + 1, np.arange(ne) * 2 + 2])
    return nodes, elements


def layered_mesh(depths: Sequence[float], element_length: float, width: float) -> Mesh:
    """Mesh of a layered ground: the surface (depth 0) and one line per layer interface.

    Sub-domain i (layer i, the last one the half-space) is bounded by line i
    above (normal up) and line i+1 below (normal down, i.e. flipped); all
    line ends are truncations.
    """
    depths = [0.0] + [v.positive(f"depths[{i}]", d) for i, d in enumerate(depths)]
    if any(b <= a for a, b in zip(depths[:-1], depths[1:])):
        v._fail("depths", depths[1:], "interface depths must increase")
    all_nodes, all_el, lines = [], [], []
    off = 0
    for z in depths:
        nd, el = flat_surface_mesh(element_length, width, z)
        all_nodes.append(nd)
        all_el.append(el + off)
        lines.append((np.arange(el.shape[0]) + sum(e.shape[0] for e in all_el[:-1]), off, off + nd.shape[0] - 1))
        off += nd.shape[0]
    nodes = np.vstack(all_nodes)
    elements = np.vstack(all_el)
    domains, ends = [], []
    for i in range(len(depths)):
        top_el, t0, t1 = lines[i]
        idx = [top_el]
        flip = [np.zeros(top_el.size, bool)]
        ends += [(i, t0), (i, t1)]
        if i + 1 < len(depths):
            bot_el, b0, b1 = lines[i + 1]
            idx.append(bot_el)
            flip.append(np.ones(bot_el.size, bool))
            ends += [(i, b0), (i, b1)]
        domains.append((np.concatenate(idx), np.concatenate(flip)))
    return Mesh(nodes, elements, tuple(domains), tuple(ends))


def wavenumber_grid(f: float, slowest_speed: float, loss_factor: float, r_max: float,
                    y_min: float = 1.0, k_max: float | None = None) -> np.ndarray:
    """FFT-ready symmetric track-wavenumber grid for one frequency, rad/m.

    ``k_j = (j - N/2) dk``, ``N`` an even FFT-friendly length (5-smooth,
    ``scipy.fft.next_fast_len``).  The range covers the slowest
    wave with margin, ``k_max = 1.3 omega / (0.9 c_slow) + 15 / max(y_min, 1 m)``
    (the response at lateral offset y decays beyond the Rayleigh wavenumber as
    ``exp(-sqrt(k^2 - k_R^2) y)``); the resolution makes the spatial period
    ``2 pi / dk`` at least ``2 r_max + 5 / alpha`` (alpha = the spatial decay rate
    of the slowest wave), so that the periodic images of the inverse transform
    are below -60 dB.
    """
    om = 2.0 * math.pi * f
    if k_max is None:
        k_max = 1.3 * om / (0.9 * slowest_speed) + 15.0 / max(y_min, 1.0)
    alpha = -(om / (slowest_speed * np.sqrt(1.0 + 1j * loss_factor))).imag
    period = min(2.0 * r_max + 5.0 / max(alpha, 1e-6), 4000.0)
    dk = 2.0 * math.pi / period
    n = _fast_even(max(2.0 * k_max / dk, 64.0))
    dk = 2.0 * k_max / n
    if 2.0 * math.pi / dk < period:
        dk = 2.0 * math.pi / period
        n = _fast_even(2.0 * k_max / dk)
    return (np.arange(n) - n // 2) * dk


def _fast_even(n: float) -> int:
    from scipy.fft import next_fast_len
    m = next_fast_len(int(math.ceil(n)))
    while m % 2:
        m = next_fast_len(m + 1)
    return m


# --------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Model(GroundModel):
    """A 2.5D BE ground model.

    Parameters
    ----------
    mesh : Mesh
    materials : sequence of Layer
        One per sub-domain (``Layer`` thickness is ignored; use ``None``).
    boundary_conditions : BoundaryConditions
    load_node : int
        The node of the unit point load (on the surface, traction BC).
    load_elements : sequence of int, optional
        Instead of the point force: a traction of unit resultant (1 N, with
        the same distribution along the track as the point force: a delta,
        or ``load_spectrum``) spread uniformly over these boundary elements of
        one sub-domain across the section.  The
        BE traction is interpolated by the elements' shape functions, so the
        traction is uniform over the given elements and tapers to zero over
        the half of each neighbouring element next to the loaded ones (the
        traction at a node shared with a neighbour is single-valued).
    edge : {"rayleigh", "none"}
        Truncation treatment of the open ends (see the module doc).
    edge_speed : callable f -> complex phase speed, optional
        Overrides the surface-wave speed of the edge elements (default: the
        Rayleigh speed of the material of the loaded sub-domain, with its damping).
    """

    mesh: Mesh
    materials: tuple
    boundary_conditions: BoundaryConditions
    load_node: int = 0
    load_elements: tuple = ()
    edge: str = "rayleigh"
    edge_speed: Callable[[float], complex] | None = None
    surface_depth: float = 0.0

    def __post_init__(self) -> None:
        mats = checked_materials(self.mesh, self.materials, None if self.edge == "none" else
                                 "the edge elements and the wavenumber grid need damping")
        if not isinstance(self.boundary_conditions, BoundaryConditions):
            v._fail("boundary_conditions", self.boundary_conditions, "must be a BoundaryConditions")
        if self.boundary_conditions.ca.shape[0] != self.mesh.nodes.shape[0]:
            v._fail("boundary_conditions", self.boundary_conditions.ca.shape,
                    f"need one row per node ({self.mesh.nodes.shape[0]})")
        v.one_of("edge", self.edge, ("rayleigh", "none"))
        ln = int(self.load_node)
        if not 0 <= ln < self.mesh.nodes.shape[0]:
            v._fail("load_node", self.load_node, f"must be a node index in [0, {self.mesh.nodes.shape[0] - 1}]")
        object.__setattr__(self, "materials", mats)
        object.__setattr__(self, "load_node", ln)
        le = tuple(int(e) for e in np.atleast_1d(np.asarray(self.load_elements, dtype=int)))
        n_el = self.mesh.elements.shape[0]
        for e in le:
            if not 0 <= e < n_el:
                v._fail("load_elements", e, f"must be element indices in [0, {n_el - 1}]")
        if le:
            doms = [d for d, (idx, _) in enumerate(self.mesh.domains) if set(le) <= set(int(i) for i in idx)]
            if not doms:
                v._fail("load_elements", le, "must all lie on the boundary of one sub-domain")
        object.__setattr__(self, "load_elements", le)

    # ------------------------------------------------------------ properties

    @property
    def evaluates_in_parallel(self) -> bool:
        """The (f, k_x) solves run on every core in the Rust core."""
        return True

    @property
    def slowest_shear_speed(self) -> float:
        """Smallest shear speed of the materials, m/s."""
        return min(m.cs for m in self.materials)

    @property
    def max_frequency(self) -> float:
        """Highest frequency meeting the coarsest mesh rule (MIN_NODES_PER_WAVELENGTH = 6 nodes per
        shortest shear wavelength, thesis eq. 4.1), Hz."""
        h = float(self.mesh.element_lengths.max())
        return self.slowest_shear_speed * 2.0 / (MIN_NODES_PER_WAVELENGTH * h)

    def _load_domain(self) -> int:
        for d, (idx, _) in enumerate(self.mesh.domains):
            if self.load_elements:
                if set(self.load_elements) <= set(int(i) for i in idx):
                    return d
            elif np.any(self.mesh.elements[idx] == self.load_node):
                return d
        v._fail("load_node", self.load_node, "is not on any sub-domain boundary")

    def surface_elements(self, y_min: float, y_max: float, z: float | None = None):
        """Indices of the elements on the line z (default the surface) lying in
        ``y_min <= y <= y_max`` (both end nodes), e.g. a sleeper's footprint
        across the track for ``load_elements``."""
        z0 = self.surface_depth if z is None else float(z)
        nd = self.mesh.nodes[self.mesh.elements[:, [0, 2]]]  # (n_e, 2 ends, (y, z))
        tol = 1e-9 * max(1.0, float(np.max(np.abs(self.mesh.nodes))))
        on = np.all(np.abs(nd[..., 1] - z0) <= tol, axis=1)
        inside = np.all((nd[..., 0] >= y_min - tol) & (nd[..., 0] <= y_max + tol), axis=1)
        sel = np.flatnonzero(on & inside)
        if sel.size == 0:
            v._fail("y_min, y_max", (y_min, y_max), f"no element of the line z = {z0} lies inside")
        return tuple(int(e) for e in sel)

    def _load_cases(self):
        """The load as unit-point-force cases and their weights ``[(node, weight)]``.

        A unit point force at node a is the traction ``N_a / w_a`` (``w_a`` the
        integral of the node's shape function over its elements of the loaded
        sub-domain: the solver's exact point force, thesis app. E), so the
        traction ``tau sum_a N_a`` over the nodes of ``load_elements`` is
        ``sum_a tau w_a`` times those cases, with ``tau = 1 / sum_a w_a`` for a
        unit resultant.  Exact superposition, no approximation."""
        if not self.load_elements:
            return [(self.load_node, 1.0)]
        ms = self.mesh
        idx = ms.domains[self._load_domain()][0]
        nodes = sorted({int(a) for e in self.load_elements for a in ms.elements[e]})
        xg, wg = np.polynomial.legendre.leggauss(8)
        shp = np.stack([0.5 * xg * (xg - 1.0), 1.0 - xg**2, 0.5 * xg * (xg + 1.0)])  # (3, n_g)
        dsh = np.stack([xg - 0.5, -2.0 * xg, xg + 0.5])
        w = dict.fromkeys(nodes, 0.0)
        for e in idx:
            el = ms.elements[int(e)]
            jac = np.hypot(*(dsh.T @ ms.nodes[el]).T)  # |dX/dxi| at the Gauss points
            for k, a in enumerate(el):
                if int(a) in w:
                    w[int(a)] += float(np.sum(wg * shp[k] * jac))
        total = sum(w.values())
        return [(a, w[a] / total) for a in nodes]

    def _edge_wavenumbers(self, freq):
        if self.edge == "none":
            return None
        om = 2.0 * np.pi * freq
        if self.edge_speed is not None:
            c = np.array([complex(self.edge_speed(f)) for f in freq])
        else:
            m = self.materials[self._load_domain()]
            c = rayleigh_speed(m.cp, m.cs) * np.sqrt(1.0 + 1j * m.loss_factor) * np.ones(freq.size)
        return (om / c).astype(complex)

    def _check_frequencies(self, f):
        freq = v.frequencies("f", f)
        fmax = self.max_frequency
        if np.any(freq > fmax * (1 + 1e-9)):
            warnings.warn(
                f"under-resolved mesh: element length {self.mesh.element_lengths.max():.4g} m gives fewer "
                f"than {MIN_NODES_PER_WAVELENGTH:g} nodes per shear wavelength above {fmax:.4g} Hz "
                f"(max f = {freq.max():.4g} Hz; thesis eq. 4.1)", UserWarning, stacklevel=3)
        return freq

    # -------------------------------------------------------------- raw solve

    def _solve(self, freq, ks_list, points, load_component: int):
        core = _core()
        cases = self._load_cases()
        raw, info = core.bem25d_solve(
            core_mesh(self.mesh, self.materials, self.boundary_conditions),
            [(a, load_component) for a, _ in cases], points,
            np.ascontiguousarray(freq, dtype=float), [list(map(float, k)) for k in ks_list],
            self._edge_wavenumbers(freq))
        weights = np.array([wt for _, wt in cases])
        return [r.reshape(len(k), len(points), 3, len(cases)) @ weights for r, k in zip(raw, ks_list)], info

    def response_fk(self, f: ArrayLike, k: ArrayLike, y: ArrayLike, component: str = "zz", z: float | None = None):
        """Raw (f, k_x) displacements at boundary points y (on the line z, default the surface).

        ``U(f, k_x, y)`` per unit point force at the load node, m^2/N (the
        Fourier transform along x of the receptance).  Only ``|k|`` is solved;
        negative k follow from the x-mirror symmetry.

        Returns complex (n_f, n_k, n_y).
        """
        comp = v.one_of("component", component, CARTESIAN_COMPONENTS)
        freq = self._check_frequencies(f)
        kk = v.array("k", k)
        pts = self.mesh.locate(y, self.surface_depth if z is None else z)
        out, _ = self._response_grids(freq, [kk] * freq.size, pts, comp)
        return np.stack(out)

    def _response_grids(self, freq, ks, pts, comp):
        ri, li = _AXES[comp[0]], _AXES[comp[1]]
        kabs = [np.unique(np.abs(k)) for k in ks]
        raw, info = self._solve(freq, kabs, pts, li)
        out = []
        par = _PARITY[ri] * _PARITY[li]
        for k, ka, r in zip(ks, kabs, raw):
            j = np.searchsorted(ka, np.abs(k))
            u = r[j, :, ri]
            u = np.where((k < 0)[:, None], par * u, u)
            out.append(u)
        return out, info

    # --------------------------------------------------------- ground interface

    def transfer_receptance(self, f: ArrayLike, x: ArrayLike, y: ArrayLike, component: str = "zz", wavenumbers=None,
                            return_info: bool = False, load_spectrum=None):
        """Surface transfer receptance from the unit point load (see GroundModel).

        ``u(x, y) = dk/(2 pi) sum_j U(k_j, y) exp(-1j k_j x)`` on a uniform,
        FFT-ready wavenumber grid (the trapezoid rule of the inverse FFT, thesis
        4.2.1: dx = 2 pi / (k range), maximum distance 2 pi / dk).  ``y`` must lie
        on the meshed surface.

        Parameters
        ----------
        f : array_like (n_f,), Hz (> 0)
        x, y : array_like (n_points,), m (broadcast)
        component : "<response><load>", e.g. "zz"
        wavenumbers : array_like (n_k,), optional
            A uniform grid (rad/m) used for every frequency, e.g. the thesis
            ``np.linspace(-10, 10, 512, endpoint=False)``; default: per frequency
            :func:`wavenumber_grid` (a warning is issued when a given grid does
            not cover 1.1 omega / c_slow, i.e. under-resolves the slowest wave).
        load_spectrum : callable, optional
            The load's distribution along the track as a wavenumber spectrum:
            ``P(k) = integral p(x) exp(+1j k x) dx`` for a load ``p(x)`` (1/m)
            per newton of total force, called with the wavenumber array (rad/m)
            and returning complex values of the same shape.  Default: 1, the
            point force (a delta along x).  E.g. ``exp(1j * k * x0)`` moves the
            point force to x0; :func:`rectangular_load_spectrum` spreads it
            uniformly over a length.

        Returns
        -------
        complex (n_f, n_points), m/N  (and the solver info dict if return_info).
        """
        comp = v.one_of("component", component, CARTESIAN_COMPONENTS)
        freq = self._check_frequencies(f)
        xa, ya = surface_points(x, y)
        yu, inv = np.unique(ya, return_inverse=True)
        pts = self.mesh.locate(yu, self.surface_depth)
        cs = self.slowest_shear_speed
        eta = min(m.loss_factor for m in self.materials)
        r_max = float(np.max(np.hypot(xa, ya)))
        if wavenumbers is None:
            y_min = float(np.min(np.abs(ya)))
            ks = [wavenumber_grid(fr, cs, eta, r_max, y_min) for fr in freq]
        else:
            kk = v.array("wavenumbers", wavenumbers)
            dk = np.diff(kk)
            if kk.size < 2 or np.any(np.abs(dk - dk[0]) > 1e-9 * abs(dk[0])) or dk[0] <= 0:
                v._fail("wavenumbers", v._short(kk), "must be a uniform increasing grid")
            need = 1.1 * 2 * np.pi * freq / cs
            if np.any(np.max(np.abs(kk)) < need):
                warnings.warn(
                    f"the wavenumber range +-{np.max(np.abs(kk)):.4g} rad/m under-resolves the slowest "
                    f"wave above {np.max(np.abs(kk)) * cs / (1.1 * 2 * np.pi):.4g} Hz (thesis 4.2.1)",
                    UserWarning, stacklevel=2)
            ks = [kk] * freq.size
        if load_spectrum is not None and not callable(load_spectrum):
            v._fail("load_spectrum", load_spectrum, "must be a callable P(k) (or None for a point force)")
        u_k, info = self._response_grids(freq, ks, pts, comp)
        out = np.empty((freq.size, xa.size), dtype=complex)
        for i, (k, u) in enumerate(zip(ks, u_k)):
            dk = k[1] - k[0]
            if load_spectrum is not None:
                pk = np.asarray(load_spectrum(k), dtype=complex)
                if pk.shape != k.shape or not np.all(np.isfinite(pk)):
                    v._fail("load_spectrum", f"P(k) of shape {pk.shape}",
                            f"must return finite values of the wavenumbers' shape {k.shape}")
                u = u * pk[:, None]
            ph = np.exp(-1j * np.outer(xa, k))  # (n_points, n_k)
            out[i] = dk / (2 * np.pi) * np.einsum("pk,kp->p", ph, u[:, inv])
        if return_info:
            return out, info
        return out

    def dispersion_map(self, f: ArrayLike, k: ArrayLike | None = None, y: float = 0.0, component: str = "zz"):
        """Frequency-wavenumber map ``U(f, k_x)`` of the surface response at y (default the load node).

        Its peaks lie on the surface-wave dispersion curves (thesis figs.
        4.4-4.15); plot ``20 log10 |U|``.  Default k: 256 points over
        ``+-1.3 omega_max / c_slow``.  Returns complex (n_f, n_k), m^2/N.
        """
        freq = v.frequencies("f", f)
        if k is None:
            kmax = 1.3 * 2 * np.pi * freq.max() / self.slowest_shear_speed
            k = np.linspace(-kmax, kmax, 256, endpoint=False)
        return self.response_fk(freq, k, [y], component)[:, :, 0]

    def save_result(self, path, f, k, y, component: str = "zz"):
        """Compute ``response_fk`` and save it with the mesh and inputs to an .npz file."""
        resp = self.response_fk(f, k, y, component)
        np.savez(path, frequencies=np.asarray(f, float), wavenumbers=np.asarray(k, float),
                 y=np.asarray(y, float), component=component, response=resp,
                 nodes=self.mesh.nodes, elements=self.mesh.elements,
                 materials=np.array([[m.cp, m.cs, m.rho, m.loss_factor] for m in self.materials]),
                 load_node=self.load_node, load_elements=np.asarray(self.load_elements, dtype=int),
                 load_cases=np.array(self._load_cases()), edge=self.edge,
                 bc_ca=self.boundary_conditions.ca, bc_cb=self.boundary_conditions.cb)
        return resp


def rectangular_load_spectrum(length: float):
    """Wavenumber spectrum of a unit force spread uniformly over ``length`` (m)
    along the track, centred on x = 0: ``P(k) = sin(k L / 2) / (k L / 2)``
    (for ``Model.transfer_receptance(load_spectrum=...)``; e.g. a sleeper's
    footprint along the track)."""
    half = 0.5 * v.positive("length", length)
    return lambda k: np.sinc(np.asarray(k, dtype=float) * half / np.pi).astype(complex)


# --------------------------------------------------------------------------
# ready-made flat grounds
# --------------------------------------------------------------------------


def max_element_length(shear_speed: float, f_max: float,
                       nodes_per_wavelength: float = NODES_PER_WAVELENGTH) -> float:
    """Longest element of the mesh rule, m: ``nodes_per_wavelength`` nodes (of
    the 3-node elements, default :data:`NODES_PER_WAVELENGTH`) per shear
    wavelength ``shear_speed / f_max``."""
    npw = v.positive("nodes_per_wavelength", nodes_per_wavelength)
    return v.positive("shear_speed", shear_speed) / v.positive("f_max", f_max) / (npw / 2.0)


def nodes_per_wavelength(element_length: float, shear_speed: float, f: float) -> float:
    """Nodes (of the 3-node elements) per shear wavelength ``shear_speed / f`` of a mesh."""
    return 2.0 * v.positive("shear_speed", shear_speed) / (v.positive("f", f)
                                                          * v.positive("element_length", element_length))


def expected_mesh_error_db(nodes: float) -> float:
    """Expected error (dB, high) of the surface receptance at 4-10 m at the top
    frequency of a mesh with ``nodes`` nodes per shear wavelength: the measured
    :data:`MESH_ERROR_DB`, interpolated in log-log (beyond its ends extrapolated
    with the error ~ 1/nodes^2 of the quadratic elements' dispersion)."""
    n = v.positive("nodes", nodes)
    tab = np.array(MESH_ERROR_DB)
    ln, le = np.log(tab[:, 0]), np.log(tab[:, 1])
    x = math.log(n)
    if x <= ln[0]:
        return float(np.exp(le[0] - 2.0 * (x - ln[0])))
    if x >= ln[-1]:
        return float(np.exp(le[-1] - 2.0 * (x - ln[-1])))
    return float(np.exp(np.interp(x, ln, le)))


def warn_if_coarse(element_length: float, shear_speed: float, f_max: float,
                   name: str = "element_length", stacklevel: int = 3) -> bool:
    """Warn (one UserWarning) when a mesh is coarser than the default rule
    (:data:`NODES_PER_WAVELENGTH` at ``f_max``), naming the parameter ``name``,
    its nodes per wavelength and the expected error; returns whether it warned."""
    npw = nodes_per_wavelength(element_length, shear_speed, f_max)
    if npw >= NODES_PER_WAVELENGTH * (1 - 1e-9):
        return False
    warnings.warn(
        f"{name} = {element_length:.4g} m gives {npw:.3g} nodes per shortest shear wavelength "
        f"({shear_speed / f_max:.4g} m) at {f_max:.4g} Hz, coarser than the default "
        f"{NODES_PER_WAVELENGTH:g} (element length {max_element_length(shear_speed, f_max):.4g} m): expect "
        f"the surface receptance about {expected_mesh_error_db(npw):.1f} dB high there at 4-10 m "
        f"(the default mesh: {expected_mesh_error_db(NODES_PER_WAVELENGTH):.1f} dB)",
        UserWarning, stacklevel=stacklevel)
    return True


def _check_rule(element_length, cs, f_max):
    if f_max is None:
        return
    fm = v.positive("f_max", f_max)
    limit = max_element_length(cs, fm, MIN_NODES_PER_WAVELENGTH)
    if element_length > limit * (1 + 1e-9):
        v._fail("element_length", element_length,
                f"must be <= {limit:.4g} m: {MIN_NODES_PER_WAVELENGTH:g} nodes "
                f"per shortest shear wavelength {cs / fm:.4g} m at f_max = {fm:g} Hz (thesis eq. 4.1; "
                f"the default {NODES_PER_WAVELENGTH:g} nodes: {max_element_length(cs, fm):.4g} m)")
    warn_if_coarse(element_length, cs, fm, stacklevel=4)


def halfspace(layer: Layer, element_length: float, width: float, f_max: float | None = None,
              edge: str = "rayleigh") -> Model:
    """BE model of a homogeneous half-space: the flat surface from -width/2 to width/2.

    Parameters
    ----------
    layer : Layer
        The ground (thickness ignored).
    element_length : float
        Element length, m (the number of elements is even; the load node is y = 0);
        ``max_element_length(layer.cs, f_max)`` is the default mesh rule
        (:data:`NODES_PER_WAVELENGTH` nodes per shear wavelength at f_max).
    width : float
        Meshed surface width, m (receivers must lie inside it; with edge
        elements a margin of a few metres beyond the farthest receiver is enough).
    f_max : float, optional
        If given, the coarsest mesh rule (6 nodes per shear wavelength at
        f_max, thesis eq. 4.1) is enforced (ValueError) and a mesh coarser than
        the default rule warns with its expected error (:data:`MESH_ERROR_DB`);
        otherwise the 6-node rule is checked with a warning when solving.
    edge : {"rayleigh", "none"}
        Truncation treatment.
    """
    if isinstance(layer, LayeredHalfspace):
        if len(layer.layers) != 1:
            v._fail("layer", layer, "use bem25d.layered for more than one layer")
        layer = layer.layers[0]
    if not isinstance(layer, Layer):
        v._fail("layer", layer, "must be a railvib.ground.Layer")
    el = v.positive("element_length", element_length)
    w = v.positive("width", width)
    if w < 4 * el:
        v._fail("width", w, f"must be >= 4 element lengths ({4 * el:g} m)")
    _check_rule(el, layer.cs, f_max)
    nodes, elements = flat_surface_mesh(el, w)
    n = nodes.shape[0]
    mesh = Mesh(nodes, elements, ((np.arange(elements.shape[0]), np.zeros(elements.shape[0], bool)),),
                ((0, 0), (0, n - 1)))
    return Model(mesh, (layer,), BoundaryConditions.free(n), load_node=n // 2, edge=edge)


def layered(layers, element_length: float, width: float, f_max: float | None = None,
            edge: str = "rayleigh") -> Model:
    """BE model of a layered half-space (surface + one line per interface, each a sub-domain boundary).

    ``layers``: a LayeredHalfspace or a sequence of Layer (last with thickness
    None).  Edge elements use the phase speed of the fundamental Rayleigh mode
    of the layered medium (``LayeredHalfspace.dispersion_curves``) with the
    damping of the top layer.
    """
    lh = layers if isinstance(layers, LayeredHalfspace) else LayeredHalfspace(tuple(layers))
    el = v.positive("element_length", element_length)
    w = v.positive("width", width)
    if w < 4 * el:
        v._fail("width", w, f"must be >= 4 element lengths ({4 * el:g} m)")
    _check_rule(el, min(l.cs for l in lh.layers), f_max)
    depths = list(np.cumsum([l.thickness for l in lh.layers[:-1]]))
    mesh = layered_mesh(depths, el, w)
    n = mesh.nodes.shape[0]
    n_surf = flat_surface_mesh(el, w)[0].shape[0]
    mats = tuple(Layer(None, l.cp, l.cs, l.rho, l.loss_factor) for l in lh.layers)
    return Model(mesh, mats, BoundaryConditions.free(n), load_node=n_surf // 2, edge=edge,
                 edge_speed=FundamentalModeSpeed(lh) if len(lh.layers) > 1 else None)


@dataclass(frozen=True)
class FundamentalModeSpeed:
    """Edge-element wave speed of a layered ground: the phase speed of its
    fundamental Rayleigh mode at f (the top layer's Rayleigh speed where the
    mode is not found), with the damping of the top layer; m/s, complex.

    A named object rather than a closure, so that the model's ``repr`` (the
    key of :class:`railvib.hybrid.GroundCache`) says what it is.
    """

    ground: LayeredHalfspace

    def __call__(self, f: float) -> complex:
        top = self.ground.layers[0]
        c = float(self.ground.dispersion_curves([f], 1)[0, 0])
        if not np.isfinite(c):
            c = rayleigh_speed(top.cp, top.cs)
        return c * np.sqrt(1.0 + 1j * top.loss_factor)
