"""2.5D finite elements of a structure's cross-section (the FE part of WANDS, thesis 2.2.1, app. B-D).

A section in (y, z) (y across the track, z DOWNWARD, as in
:mod:`railvib.ground.bem25d`) that is uniform along the track x is meshed
with quadratic solid elements (8-node quadrilaterals, 6-node triangles);
beams along x (rails, stiffeners) sit at nodes, springs and masses per unit
length (rail pads, slab bearings) join nodes or tie them to the ground.
The field along the track is handled by a Fourier transform: for every
frequency f and track wavenumber k the dynamic stiffness per unit length

    S(omega, k) = K0 + 1j k K1 + k^2 K2 + k^4 K4 - omega^2 M

is assembled and solved in Rust (``railvib._core.Fe25dModel``: faer sparse
LU with the symbolic analysis done once, rayon over the (f, k) pairs, GIL
released).  K1 is antisymmetric (``S(-k) = S(k)^T``), K4 holds the beams'
``EI k^4``.

Conventions (as everywhere in railvib): SI units; time ``exp(+1j omega t)``;
field ``exp(-1j k x)`` (a wave with real k > 0 travels towards +x);
``U(k) = int u(x) exp(+1j k x) dx``, ``u(x) = 1/(2 pi) int U(k) exp(-1j k x) dk``;
hysteretic damping as complex moduli ``(1 + 1j eta)``.

Element node order (as gmsh): 8-node quadrilateral: corners 0-3, then the
mid-sides of edges 0-1, 1-2, 2-3, 3-0; 6-node triangle: corners 0-2, then the
mid-sides of 0-1, 1-2, 2-0.  The corners go round the element in the
positive sense of the (y, z) plane, from +y towards +z: the signed area
``(y1 - y0)(z2 - z0) - (z1 - z0)(y2 - y0)`` of corners 0, 1, 2 is positive
(on a drawing with y to the right and z down the page, clockwise).

The coupling of these elements to the 2.5D boundary-element ground (the FE-BE
:class:`Model`) is not built yet.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from railvib import _validate as v

__all__ = ["SolidMaterial", "Element", "Beam", "Spring", "NodeMass", "Section", "Model",
           "plate_strip", "forced_response", "receptance", "dispersion_frequencies",
           "dispersion_wavenumbers", "plate_strip_cut_on_frequencies", "plate_strip_mobility",
           "ALUMINIUM"]

_COMPONENTS = {"x": 0, "y": 1, "z": 2}


def _core():
    try:
        from railvib import _core
    except ImportError as exc:  # pragma: no cover
        raise ImportError("railvib._core (the Rust extension) is not available") from exc
    return _core


def _component(name: str, value) -> int:
    if isinstance(value, str) and value in _COMPONENTS:
        return _COMPONENTS[value]
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and 0 <= int(value) <= 2:
        return int(value)
    v._fail(name, value, "must be 'x', 'y', 'z' (or 0, 1, 2)")


def _node_index(name: str, value, n_nodes: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        v._fail(name, value, "must be an integer node index")
    if not 0 <= int(value) < n_nodes:
        v._fail(name, value, f"node index must be in [0, {n_nodes - 1}]")
    return int(value)


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class SolidMaterial:
    """Isotropic elastic solid with hysteretic damping.

    Parameters
    ----------
    young : float
        Young's modulus E, Pa (> 0).
    poisson : float
        Poisson's ratio, in (-1, 0.5).
    density : float
        kg/m^3 (> 0).
    loss_factor : float
        eta >= 0: both Lame constants are multiplied by ``(1 + 1j eta)``.
    """

    young: float
    poisson: float
    density: float
    loss_factor: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "young", v.positive("young", self.young))
        object.__setattr__(self, "poisson", v.in_range("poisson", self.poisson, -1.0, 0.5,
                                                       lower_inclusive=False, upper_inclusive=False))
        object.__setattr__(self, "density", v.positive("density", self.density))
        object.__setattr__(self, "loss_factor", v.non_negative("loss_factor", self.loss_factor))

    @classmethod
    def from_wave_speeds(cls, cp: float, cs: float, density: float, loss_factor: float = 0.0):
        """From the P- and S-wave speeds (m/s, ``cp > sqrt(2) cs``) and density (kg/m^3)."""
        cp = v.positive("cp", cp)
        cs = v.positive("cs", cs)
        if not cp > math.sqrt(2.0) * cs:
            v._fail("cp", cp, f"must be > sqrt(2) cs = {math.sqrt(2.0) * cs:g} m/s (Poisson's ratio > 0)"
                    if cp > cs else f"must be > cs = {cs:g} m/s")
        mu = density * cs**2
        lam = density * cp**2 - 2 * mu
        nu = lam / (2 * (lam + mu))
        return cls(young=2 * mu * (1 + nu), poisson=nu, density=density, loss_factor=loss_factor)

    def _tuple(self):
        return (self.young, self.poisson, self.density, self.loss_factor)


#: the aluminium of the plate strip of thesis table B.1 (loss factor 0.1)
ALUMINIUM = SolidMaterial(young=7.1e10, poisson=0.332, density=2700.0, loss_factor=0.1)


@dataclass(frozen=True)
class Element:
    """A quadratic solid element: 8 node indices (quadrilateral) or 6 (triangle), and a material index."""

    nodes: tuple
    material: int = 0

    def __post_init__(self) -> None:
        nodes = tuple(self.nodes)
        if len(nodes) not in (6, 8):
            v._fail("nodes", list(nodes), "an element has 8 nodes (quadrilateral) or 6 (triangle)")
        for n in nodes:
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
                v._fail("nodes", list(nodes), "node indices must be integers")
        object.__setattr__(self, "nodes", tuple(int(n) for n in nodes))


@dataclass(frozen=True)
class Beam:
    """An Euler-Bernoulli beam along the track at a node (a rail, a stiffener).

    Per unit length it adds ``EI_z k^4 - m omega^2`` to the node's z DOF,
    ``EI_y k^4 - m omega^2`` to y and ``EA k^2 - m omega^2`` to x (torsion is
    not modelled: the node has no rotation).  Stiffnesses are multiplied by
    ``(1 + 1j loss_factor)``.

    Parameters: ``bending_stiffness_z`` (vertical bending EI, N m^2),
    ``bending_stiffness_y`` (lateral, N m^2), ``axial_stiffness`` (EA, N),
    ``mass_per_length`` (kg/m), ``loss_factor``.
    """

    node: int
    bending_stiffness_z: float
    mass_per_length: float
    bending_stiffness_y: float = 0.0
    axial_stiffness: float = 0.0
    loss_factor: float = 0.0

    def __post_init__(self) -> None:
        for name in ("bending_stiffness_z", "mass_per_length", "bending_stiffness_y", "axial_stiffness",
                     "loss_factor"):
            object.__setattr__(self, name, v.non_negative(name, getattr(self, name)))


@dataclass(frozen=True)
class Spring:
    """Springs per unit length (N/m per m of track) in x, y, z between ``node_a``
    and ``node_b`` (``None``: the fixed ground), e.g. a rail pad or a slab bearing."""

    node_a: int
    node_b: int | None
    stiffness: tuple
    loss_factor: float = 0.0

    def __post_init__(self) -> None:
        k = tuple(self.stiffness)
        if len(k) != 3:
            v._fail("stiffness", k, "must be (k_x, k_y, k_z), N/m per m")
        object.__setattr__(self, "stiffness", tuple(v.non_negative(f"stiffness[{i}]", x) for i, x in enumerate(k)))
        object.__setattr__(self, "loss_factor", v.non_negative("loss_factor", self.loss_factor))


@dataclass(frozen=True)
class NodeMass:
    """A mass per unit length (kg/m) at a node, acting in x, y and z."""

    node: int
    mass_per_length: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass_per_length", v.non_negative("mass_per_length", self.mass_per_length))


@dataclass(frozen=True)
class Section:
    """A 2.5D finite-element cross-section.

    Parameters
    ----------
    nodes : array (n, 2)
        (y, z) of the nodes, m (z downward).
    elements : sequence of Element
    materials : sequence of SolidMaterial
        ``Element.material`` indexes this.
    beams, springs, masses : sequences of Beam, Spring, NodeMass
    fixed : sequence of (node, component)
        Fixed DOFs; component ``'x'``, ``'y'``, ``'z'`` (or 0, 1, 2).

    Every index is checked here, with an error naming the element, beam,
    spring or node; the element geometry (inverted or degenerate elements)
    is checked when the section is assembled (:attr:`core`, on first use).
    """

    nodes: np.ndarray
    elements: tuple
    materials: tuple
    beams: tuple = ()
    springs: tuple = ()
    masses: tuple = ()
    fixed: tuple = ()
    _core_model: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        nodes = v.array("nodes", self.nodes, ndim=2)
        if nodes.shape[1] != 2 or nodes.shape[0] == 0:
            v._fail("nodes", f"array of shape {nodes.shape}", "must have shape (n, 2): (y, z), n >= 1")
        bad = np.flatnonzero(~np.isfinite(nodes).all(axis=1))
        if bad.size:
            v._fail(f"nodes[{bad[0]}]", nodes[bad[0]].tolist(), "coordinates must be finite")
        nodes = np.array(nodes, dtype=float)
        nodes.setflags(write=False)
        object.__setattr__(self, "nodes", nodes)
        n = nodes.shape[0]
        mats = tuple(self.materials)
        for i, m in enumerate(mats):
            if not isinstance(m, SolidMaterial):
                v._fail(f"materials[{i}]", m, "must be a SolidMaterial")
        object.__setattr__(self, "materials", mats)
        els = tuple(self.elements)
        for i, e in enumerate(els):
            if not isinstance(e, Element):
                v._fail(f"elements[{i}]", e, "must be an Element")
            for nd in e.nodes:
                if not 0 <= nd < n:
                    v._fail(f"elements[{i}]", list(e.nodes), f"node index {nd} out of range [0, {n - 1}]")
            if len(set(e.nodes)) != len(e.nodes):
                v._fail(f"elements[{i}]", list(e.nodes), "degenerate element: a node appears twice")
            if not 0 <= e.material < len(mats):
                v._fail(f"elements[{i}].material", e.material, f"must be in [0, {len(mats) - 1}]")
        object.__setattr__(self, "elements", els)
        for kind, cls in (("beams", Beam), ("springs", Spring), ("masses", NodeMass)):
            items = tuple(getattr(self, kind))
            for i, it in enumerate(items):
                if not isinstance(it, cls):
                    v._fail(f"{kind}[{i}]", it, f"must be a {cls.__name__}")
                for attr in ("node", "node_a", "node_b"):
                    if hasattr(it, attr) and getattr(it, attr) is not None:
                        _node_index(f"{kind}[{i}].{attr}", getattr(it, attr), n)
                if isinstance(it, Spring) and it.node_a == it.node_b:
                    v._fail(f"{kind}[{i}].node_b", it.node_b, "must differ from node_a (or be None: the ground)")
            object.__setattr__(self, kind, items)
        fixed = []
        for i, fx in enumerate(self.fixed):
            try:
                node, comp = fx
            except (TypeError, ValueError):
                v._fail(f"fixed[{i}]", fx, "must be a pair (node, component)")
            fixed.append((_node_index(f"fixed[{i}]", node, n), _component(f"fixed[{i}]", comp)))
        object.__setattr__(self, "fixed", tuple(fixed))
        used = np.zeros(n, bool)
        for e in els:
            used[list(e.nodes)] = True
        for it in self.beams + self.masses:
            used[it.node] = True
        for s in self.springs:
            used[s.node_a] = True
            if s.node_b is not None:
                used[s.node_b] = True
        free = np.flatnonzero(~used)
        if free.size:
            v._fail(f"nodes[{free[0]}]", nodes[free[0]].tolist(),
                    "is not connected to any element, beam, spring or mass (remove it)")

    @property
    def core(self):
        """The assembled Rust model (built on first use; raises ValueError for bad geometry)."""
        if "model" not in self._core_model:
            self._core_model["model"] = _core().Fe25dModel(
                self.nodes, [list(e.nodes) for e in self.elements], [e.material for e in self.elements],
                [m._tuple() for m in self.materials],
                [(b.node, b.bending_stiffness_z, b.bending_stiffness_y, b.axial_stiffness, b.mass_per_length,
                  b.loss_factor) for b in self.beams],
                [(s.node_a, -1 if s.node_b is None else s.node_b, *s.stiffness, s.loss_factor) for s in self.springs],
                [(m.node, m.mass_per_length) for m in self.masses],
                list(self.fixed))
        return self._core_model["model"]

    @property
    def n_dof(self) -> int:
        """Number of free degrees of freedom."""
        return self.core.n_dof

    def nearest_node(self, y: float, z: float) -> int:
        """Index of the node nearest to (y, z), m."""
        d = np.hypot(self.nodes[:, 0] - v.finite("y", y), self.nodes[:, 1] - v.finite("z", z))
        return int(np.argmin(d))


# --------------------------------------------------------------------------
# generators
# --------------------------------------------------------------------------


def plate_strip(width: float = 1.0, thickness: float = 6e-3, material: SolidMaterial = ALUMINIUM,
                n_elements: int = 40, element: str = "quad8") -> Section:
    """The infinite plate strip of thesis app. B, simply supported on its long edges.

    The strip spans ``0 <= y <= width`` and ``-thickness/2 <= z <= thickness/2``
    (mid-plane z = 0), meshed with ``n_elements`` elements across and one
    through the thickness (``element="quad8"``; ``"tri6"`` splits each
    quadrilateral cell into two 6-node triangles).  The simple supports fix
    x, y and z of the mid-thickness node of each edge (thesis B.2.2): a line
    support that leaves the rotation free, as for the thin plate.

    Parameters: width (m), thickness (m), material, n_elements (>= 1).
    """
    width = v.positive("width", width)
    thickness = v.positive("thickness", thickness)
    n_elements = v.positive_int("n_elements", n_elements)
    element = v.one_of("element", element, ("quad8", "tri6"))
    if not isinstance(material, SolidMaterial):
        v._fail("material", material, "must be a SolidMaterial")
    ny = 2 * n_elements + 1
    ys = np.linspace(0.0, width, ny)
    zs = np.array([-0.5, 0.0, 0.5]) * thickness
    grid = np.array([[y, z] for z in zs for y in ys])          # index j * ny + i

    def g(i: int, j: int) -> int:
        return j * ny + i

    elements = []
    for c in range(n_elements):
        i0 = 2 * c
        if element == "quad8":
            elements.append(Element((g(i0, 0), g(i0 + 2, 0), g(i0 + 2, 2), g(i0, 2),
                                     g(i0 + 1, 0), g(i0 + 2, 1), g(i0 + 1, 2), g(i0, 1))))
        else:
            elements.append(Element((g(i0, 0), g(i0 + 2, 0), g(i0 + 2, 2), g(i0 + 1, 0), g(i0 + 2, 1), g(i0 + 1, 1))))
            elements.append(Element((g(i0, 0), g(i0 + 2, 2), g(i0, 2), g(i0 + 1, 1), g(i0 + 1, 2), g(i0, 1))))
    used = sorted({n for e in elements for n in e.nodes})
    renumber = {old: new for new, old in enumerate(used)}
    nodes = grid[used]
    elements = [Element(tuple(renumber[n] for n in e.nodes)) for e in elements]
    left, right = renumber[g(0, 1)], renumber[g(ny - 1, 1)]
    fixed = tuple((n, c) for n in (left, right) for c in ("x", "y", "z"))
    return Section(nodes=nodes, elements=tuple(elements), materials=(material,), fixed=fixed)


# --------------------------------------------------------------------------
# analysis
# --------------------------------------------------------------------------


def _dofs(name: str, section: Section, items) -> list:
    out = []
    for i, it in enumerate(items):
        try:
            node, comp = it
        except (TypeError, ValueError):
            v._fail(f"{name}[{i}]", it, "must be a pair (node, component)")
        out.append((_node_index(f"{name}[{i}]", node, section.nodes.shape[0]), _component(f"{name}[{i}]", comp)))
    return out


def forced_response(section: Section, f, wavenumbers, loads, outputs) -> np.ndarray:
    """Displacement amplitudes U(k) at ``outputs`` for unit forces at ``loads``.

    Parameters
    ----------
    section : Section
    f : array (n_f,)
        Frequencies, Hz (>= 0).
    wavenumbers : array (n_k,) or (n_f, n_k)
        Track wavenumbers k, rad/m (the same for every frequency, or one row each).
    loads, outputs : sequences of (node, component)
        A load is a unit point force (1 N at x = 0, i.e. a flat spectrum in k).

    Returns
    -------
    complex array (n_f, n_k, n_outputs, n_loads), m/N per unit wavenumber
    (the transform of the displacement along x).
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0):
        v._fail("f", f, "must be a 1-D array of finite frequencies >= 0 Hz")
    k = np.asarray(wavenumbers, dtype=float)
    if k.ndim == 1:
        k = np.broadcast_to(k, (f.size, k.size))
    if k.ndim != 2 or k.shape[0] != f.size or k.shape[1] == 0:
        v._fail("wavenumbers", f"array of shape {k.shape}", f"must have shape (n_k,) or ({f.size}, n_k)")
    if not np.all(np.isfinite(k)):
        v._fail("wavenumbers", "non-finite values", "must be finite, rad/m")
    loads = _dofs("loads", section, loads)
    outputs = _dofs("outputs", section, outputs)
    res, _info = section.core.solve(np.ascontiguousarray(f), [list(map(float, r)) for r in k], loads, outputs)
    return np.stack([r.reshape(k.shape[1], len(outputs), len(loads)) for r in res])


def receptance(section: Section, f, load, response, x=0.0, wavenumbers=None) -> np.ndarray:
    """Receptance (m/N) along the track by the inverse Fourier transform.

    ``u(x) = 1/(2 pi) int U(k) exp(-1j k x) dk`` over k >= 0 with
    ``U_ab(-k) = U_ba(k)`` (``S(-k) = S(k)^T``), by the trapezoidal rule on
    ``wavenumbers``.

    Parameters
    ----------
    f : array (n_f,), Hz
    load, response : (node, component)
    x : float or array (n_x,), m along the track from the load
    wavenumbers : array (n_k,) or (n_f, n_k), rad/m, increasing from 0
        Must resolve the propagating waves (spacing well below their decay
        ``|Im k|``) and reach far enough for the integrand to have decayed.

    Returns
    -------
    complex array (n_f, n_x) (n_x = 1 for a scalar x).
    """
    if wavenumbers is None:
        raise ValueError("wavenumbers = None: a grid of k >= 0 (rad/m) that resolves the section's waves is "
                         "required (see plate_strip_mobility for an example)")
    f = np.atleast_1d(np.asarray(f, dtype=float))
    k = np.asarray(wavenumbers, dtype=float)
    if k.ndim == 1:
        k = np.broadcast_to(k, (f.size, k.size))
    if k.ndim != 2 or k.shape[0] != f.size or k.shape[1] < 2:
        v._fail("wavenumbers", f"array of shape {k.shape}", f"must have shape (n_k >= 2,) or ({f.size}, n_k)")
    if np.any(k[:, 0] != 0.0) or np.any(np.diff(k, axis=1) <= 0):
        v._fail("wavenumbers", "grid", "must start at 0 and increase")
    xs = np.atleast_1d(np.asarray(x, dtype=float))
    if not np.all(np.isfinite(xs)):
        v._fail("x", x, "must be finite, m")
    u = forced_response(section, f, k, [load, response], [response, load])
    u_ab = u[:, :, 0, 0]          # response at `response` to the load at `load`, k >= 0
    u_ba = u[:, :, 1, 1]          # the reverse: U_ab(-k)
    phase = np.exp(-1j * k[:, :, None] * xs[None, None, :])
    integrand = u_ab[:, :, None] * phase + u_ba[:, :, None] * np.conj(phase)
    dk = np.diff(k, axis=1)[:, :, None]
    return 0.5 * np.sum((integrand[:, 1:] + integrand[:, :-1]) * dk, axis=1) / (2 * np.pi)


def dispersion_frequencies(section: Section, wavenumbers) -> list:
    """Frequencies (Hz) of the free waves of each real wavenumber (rad/m).

    The eigenvalues omega^2 of ``(K0 + 1j k K1 + k^2 K2 + k^4 K4) q = omega^2 M q``
    (thesis eq. B.13), as ``sqrt(omega^2) / (2 pi)``: real for an undamped
    section, complex with damping.  One array per wavenumber, sorted by real
    part; k = 0 gives the cut-on frequencies.
    """
    k = np.atleast_1d(np.asarray(wavenumbers, dtype=float))
    if k.ndim != 1 or not np.all(np.isfinite(k)):
        v._fail("wavenumbers", wavenumbers, "must be a 1-D array of finite wavenumbers, rad/m")
    out = []
    for w2 in section.core.omega_squared([float(x) for x in k]):
        w2 = np.asarray(w2)
        fr = np.sqrt(w2.astype(complex)) / (2 * np.pi)
        out.append(fr.real if np.all(np.abs(w2.imag) <= 1e-12 * np.abs(w2).max(initial=1.0)) else fr)
    return out


def dispersion_wavenumbers(section: Section, f) -> list:
    """Complex wavenumbers (rad/m) of the free waves at each frequency (Hz).

    The finite eigenvalues k of ``(K0 - omega^2 M + 1j k K1 + k^2 K2 + k^4 K4) q = 0``
    (linearised to a generalised eigenproblem of twice the size, four times
    with beams; dense, for sections of up to a few hundred DOFs): waves in
    both directions, ``exp(-1j k x)``; propagating ones have ``Im k ~ 0``,
    those travelling/decaying towards +x have ``Re k > 0`` / ``Im k < 0``.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0):
        v._fail("f", f, "must be a 1-D array of finite frequencies >= 0 Hz")
    return [np.asarray(x) for x in section.core.wavenumbers([float(x) for x in f])]


# --------------------------------------------------------------------------
# closed forms of the plate strip (thesis app. B, C)
# --------------------------------------------------------------------------


def _plate_constants(material: SolidMaterial, thickness: float):
    d = material.young * thickness**3 / (12 * (1 - material.poisson**2))
    return d, material.density * thickness


def plate_strip_cut_on_frequencies(width: float, thickness: float, material: SolidMaterial, n_modes: int) -> np.ndarray:
    """Cut-on frequencies (Hz) of the simply supported thin plate strip, thesis eq. B.8:
    ``omega_m = (m pi / L)^2 sqrt(D / (rho h))``, m = 1 .. n_modes."""
    d, mass = _plate_constants(material, v.positive("thickness", thickness))
    m = np.arange(1, v.positive_int("n_modes", n_modes) + 1)
    return (m * np.pi / v.positive("width", width)) ** 2 * np.sqrt(d / mass) / (2 * np.pi)


def plate_strip_mobility(f, width: float, thickness: float, material: SolidMaterial, y0: float,
                         x: float = 0.0, y: float | None = None, n_modes: int = 2000) -> np.ndarray:
    """Mobility (m/s/N) of the simply supported thin plate strip (thesis eqs. B.10 / C.16).

    A point force at (0, y0); response at (x, y) (default y = y0). The bending
    stiffness is ``D (1 + 1j eta)``; both wavenumbers of each mode are taken
    with ``Im k <= 0`` (waves decaying away from the force).
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    width = v.positive("width", width)
    y = y0 if y is None else y
    d, mass = _plate_constants(material, thickness)
    d = d * (1 + 1j * material.loss_factor)
    w = 2 * np.pi * f[:, None]
    a = np.arange(1, n_modes + 1)[None, :] * np.pi / width
    kb2 = np.sqrt(mass * w**2 / d)

    def decaying(k2):
        k = np.sqrt(k2.astype(complex))
        return np.where(k.imag > 0, -k, k)

    k1 = decaying(kb2 - a**2)
    k2 = decaying(-kb2 - a**2)
    amp = -1j * (2 / width) * np.sin(a * y0) / (2 * d * k1 * (k1**2 - k2**2))
    shape = np.exp(-1j * k1 * abs(x)) - k1 / k2 * np.exp(-1j * k2 * abs(x))
    return 1j * w[:, 0] * np.sum(amp * shape * np.sin(a * y), axis=1)


# --------------------------------------------------------------------------
# FE-BE model
# --------------------------------------------------------------------------


class Model:
    """The FE-BE ground model (FE structure coupled to the 2.5D BE ground).

    Not built yet: the finite-element section (:class:`Section`,
    :func:`forced_response`, :func:`receptance`, dispersion) is available, the
    coupling to the boundary-element ground is not.
    """

    def __init__(self, *args, **kwargs) -> None:
        raise NotImplementedError(
            "the FE-BE coupling of railvib.ground.febe25d is not built yet: only the finite-element "
            "section (Section, forced_response, receptance, dispersion_*) can be used; for the ground "
            "alone use railvib.ground.bem25d")
