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

FE-BE coupling (:class:`Model`, thesis eqs. 2.16-2.21): the section is
coupled to the boundary elements of :mod:`railvib.ground.bem25d` through
shared nodes (an FE element edge and a BE element on the same three nodes).
The BE traction ``t`` on the interface (with the outward normal of the BE
sub-domain: the force per area the structure applies to the soil) becomes
the FE nodal forces ``F_I = -T t``, ``T_ab = int N_a N_b J ds``.  Per (f, k)
the Rust core (``railvib._core.febe25d_solve``) condenses the FE DOFs off the
interface by a sparse LU, assembles the BE equations of every sub-domain
with the condensed FE equations into one dense system and solves it (faer,
rayon over the pairs, GIL released).  The model implements
:class:`railvib.ground.GroundModel`: ``transfer_receptance(f, x, y,
component="zz", z=None, wavenumbers=None)`` from a unit point force at the
model's load node (the invert of a tunnel) at x = 0; receivers on FE nodes,
on the BE boundary, or (full space) inside the ground.  Half-space models
measure receivers from the surface point above the tunnel axis (z defaults
to 0, the surface); full-space models from the axis (z required; 10 m above
the axis is z = -10).  :func:`lined_tunnel` builds the circular lined tunnel
(optionally with an invert slab), :func:`box_tunnel` a rectangular box embedded
in a block of FE soil whose circular outer boundary is the FE-BE interface.

FE regions may reach the free surface (:func:`surface_block`,
:func:`embankment`): the BE free term at a corner of the boundary is that of
its interior angle, and a BE element that meets the interface at one end
node (the free surface at an FE region's edge) keeps its own traction
boundary condition there.

Not yet available: the mirror symmetry in the coupled solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from railvib import _validate as v
from railvib.ground.base import CARTESIAN_COMPONENTS, GroundModel, surface_points
from railvib.ground.layered import rayleigh_speed

if TYPE_CHECKING:
    from railvib.ground.bem25d import BoundaryConditions, Mesh

__all__ = ["SolidMaterial", "Element", "Beam", "Spring", "NodeMass", "Section", "Model", "box_tunnel",
           "plate_strip", "lined_tunnel", "wavenumber_panels", "forced_response", "receptance", "dispersion_frequencies",
           "dispersion_wavenumbers", "plate_strip_cut_on_frequencies", "plate_strip_mobility",
           "ALUMINIUM"]

_COMPONENTS = {"x": 0, "y": 1, "z": 2}
_AXES = _COMPONENTS
#: parity of the components under x -> -x (u_c(-k) = p_c p_l u_c(k))
_PARITY = np.array([-1.0, 1.0, 1.0])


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


def forced_response(section: Section, f: ArrayLike, wavenumbers: ArrayLike, loads, outputs) -> np.ndarray:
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


def receptance(section: Section, f: ArrayLike, load, response, x: ArrayLike = 0.0,
               wavenumbers: ArrayLike | None = None) -> np.ndarray:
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


def dispersion_frequencies(section: Section, wavenumbers: ArrayLike) -> list:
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


def dispersion_wavenumbers(section: Section, f: ArrayLike) -> list:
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


def plate_strip_mobility(f: ArrayLike, width: float, thickness: float, material: SolidMaterial, y0: float,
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


def _shape1d(xi: float) -> np.ndarray:
    return np.array([0.5 * xi * (xi - 1.0), 1.0 - xi * xi, 0.5 * xi * (xi + 1.0)])


def _winding_number(mesh, y: float, z: float) -> float:
    """How many times the BE boundary (the polyline through each element's end,
    mid and end nodes) winds round the point (y, z): +-1 inside a closed
    boundary, 0 outside; element order and direction do not matter beyond the sign."""
    nodes = mesh.nodes
    total = 0.0
    for el in mesh.elements:
        for a, b in ((el[0], el[1]), (el[1], el[2])):
            ya, za = nodes[a, 0] - y, nodes[a, 1] - z
            yb, zb = nodes[b, 0] - y, nodes[b, 1] - z
            total += math.atan2(ya * zb - za * yb, ya * yb + za * zb)
    return total / (2.0 * math.pi)


def _locate_on_boundary(mesh, y: float, z: float, tol: float):
    """(element, xi) of the point (y, z) on a quadratic BE element, or None."""
    el = mesh.elements
    x = mesh.nodes[el]                                   # (n_e, 3, 2)
    p = np.array([y, z])
    lo, hi = x.min(axis=1) - tol, x.max(axis=1) + tol
    cand = np.flatnonzero(np.all((lo - 0.5 * (hi - lo) <= p) & (p <= hi + 0.5 * (hi - lo)), axis=1))
    for e in cand:
        xs = x[e]
        best = None
        for xi in np.linspace(-1.0, 1.0, 9):
            for _ in range(30):
                n = _shape1d(xi)
                dn = np.array([xi - 0.5, -2.0 * xi, xi + 0.5])
                r = n @ xs - p
                t = dn @ xs
                step = (r @ t) / (t @ t)
                xi = float(np.clip(xi - step, -1.0, 1.0))
                if abs(step) < 1e-13:
                    break
            d = float(np.linalg.norm(_shape1d(xi) @ xs - p))
            if best is None or d < best[0]:
                best = (d, xi)
        if best is not None and best[0] <= tol:
            return int(e), best[1]
    return None


def _shape2d(n_nodes: int, r: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Shape functions N (n,) and their derivatives (2, n) in (r, s) of the 8-node quadrilateral
    (r, s in [-1, 1]) or the 6-node triangle (r, s >= 0, r + s <= 1), node order as gmsh."""
    if n_nodes == 8:
        rc = np.array([-1.0, 1.0, 1.0, -1.0])
        sc = np.array([-1.0, -1.0, 1.0, 1.0])
        n = np.empty(8)
        n[:4] = 0.25 * (1 + rc * r) * (1 + sc * s) * (rc * r + sc * s - 1)
        n[4], n[6] = 0.5 * (1 - r * r) * (1 - s), 0.5 * (1 - r * r) * (1 + s)
        n[5], n[7] = 0.5 * (1 + r) * (1 - s * s), 0.5 * (1 - r) * (1 - s * s)
        dr = np.empty(8)
        ds = np.empty(8)
        dr[:4] = 0.25 * rc * (1 + sc * s) * (2 * rc * r + sc * s)
        ds[:4] = 0.25 * sc * (1 + rc * r) * (rc * r + 2 * sc * s)
        dr[4], ds[4] = -r * (1 - s), -0.5 * (1 - r * r)
        dr[5], ds[5] = 0.5 * (1 - s * s), -s * (1 + r)
        dr[6], ds[6] = -r * (1 + s), 0.5 * (1 - r * r)
        dr[7], ds[7] = -0.5 * (1 - s * s), -s * (1 - r)
        return n, np.array([dr, ds])
    t = 1.0 - r - s
    n = np.array([t * (2 * t - 1), r * (2 * r - 1), s * (2 * s - 1), 4 * r * t, 4 * r * s, 4 * s * t])
    dr = np.array([-(4 * t - 1), 4 * r - 1, 0.0, 4 * (t - r), 4 * s, -4 * s])
    ds = np.array([-(4 * t - 1), 0.0, 4 * s - 1, -4 * r, 4 * r, 4 * (t - s)])
    return n, np.array([dr, ds])


def _locate_in_element(section: Section, y: float, z: float, tol: float):
    """(element, shape-function weights of its nodes) of the FE element holding (y, z), or None
    (the isoparametric map inverted by Newton's method from the element's centre)."""
    p = np.array([y, z])
    for e, el in enumerate(section.elements):
        xy = section.nodes[list(el.nodes)]
        if np.any(p < xy.min(axis=0) - tol) or np.any(p > xy.max(axis=0) + tol):
            continue
        quad = len(el.nodes) == 8
        rs = np.zeros(2) if quad else np.full(2, 1.0 / 3.0)
        for _ in range(30):
            n, dn = _shape2d(len(el.nodes), rs[0], rs[1])
            jac = dn @ xy                                     # d(y, z) / d(r, s), rows r, s
            step = np.linalg.solve(jac.T, p - n @ xy)
            rs = rs + step
            if np.max(np.abs(step)) < 1e-13:
                break
        n, _ = _shape2d(len(el.nodes), rs[0], rs[1])
        if np.linalg.norm(n @ xy - p) > tol:
            continue
        eps = 1e-9
        inside = (np.all(np.abs(rs) <= 1 + eps) if quad else
                  (rs.min() >= -eps and rs.sum() <= 1 + eps))
        if inside:
            return e, n
    return None


def _find_interface(section: Section, mesh, tol: float) -> tuple:
    """(FE node, BE node) pairs of the nodes at the same point (within tol, m)."""
    pairs = []
    fe = section.nodes
    for b, xb in enumerate(mesh.nodes):
        d = np.hypot(fe[:, 0] - xb[0], fe[:, 1] - xb[1])
        a = int(np.argmin(d))
        if d[a] <= tol:
            pairs.append((a, b))
    return tuple(pairs)


def _fe_edges(section: Section) -> set:
    """The element edges of a section as (corner, mid, corner) triples, both orientations."""
    out = set()
    for e in section.elements:
        nd = e.nodes
        if len(nd) == 8:
            edges = [(nd[0], nd[4], nd[1]), (nd[1], nd[5], nd[2]), (nd[2], nd[6], nd[3]), (nd[3], nd[7], nd[0])]
        else:
            edges = [(nd[0], nd[3], nd[1]), (nd[1], nd[4], nd[2]), (nd[2], nd[5], nd[0])]
        for a, m, b in edges:
            out.add((a, m, b))
            out.add((b, m, a))
    return out


@dataclass(frozen=True)
class Model(GroundModel):
    """An FE structure (or a block of soil) coupled to the 2.5D BE ground.

    Per (f, k) pair the Rust core condenses the FE interior onto the interface
    (sparse LU), turns the BE tractions of the interface into FE nodal forces,
    and solves the dense coupled system; ``transfer_receptance`` then
    integrates over the wavenumbers, like every ground model of railvib.

    Parameters
    ----------
    section : Section
        The finite elements (lining, invert, slab, soil block); the unit load
        acts at ``load_node`` of this section.
    mesh, materials, boundary_conditions, edge
        The boundary elements of the ground, as in :class:`bem25d.Model`; the
        mesh also holds the FE-BE interface (BE elements whose three nodes lie
        on FE nodes, each along an FE element edge), and the boundary
        conditions (default: traction-free) apply off the interface.
    load_node : int
        The FE node of the unit point load (e.g. the tunnel invert).
    interface : sequence of (FE node, BE node), optional
        The shared nodes; default: every BE node that coincides with an FE
        node (within 1e-6 of the smallest BE element).
    origin : (y, z), m
        The point of the mesh that is the origin of the receiver coordinates
        (half-space: the surface point above the tunnel axis; full space: the
        axis).
    surface_depth : float or None
        z (mesh frame) of the ground surface, or None for a full space (then
        every receiver needs its z).

    The receivers are FE nodes, points inside FE elements or on the BE boundary
    (between nodes by the elements' shape functions), or (full space) points of
    the soil.
    """

    section: Section
    mesh: Mesh
    materials: tuple
    load_node: int
    boundary_conditions: BoundaryConditions | None = None
    interface: tuple | None = None
    origin: tuple = (0.0, 0.0)
    surface_depth: float | None = 0.0
    edge: str = "rayleigh"
    description: str = ""

    def __post_init__(self) -> None:
        from railvib.ground import bem25d
        if not isinstance(self.section, Section):
            v._fail("section", type(self.section).__name__, "must be a febe25d.Section")
        mats = bem25d.checked_materials(self.mesh, self.materials, "the wavenumber integral needs damping")
        object.__setattr__(self, "materials", mats)
        v.one_of("edge", self.edge, ("rayleigh", "none"))
        nb = self.mesh.nodes.shape[0]
        bc = self.boundary_conditions if self.boundary_conditions is not None else bem25d.BoundaryConditions.free(nb)
        if not isinstance(bc, bem25d.BoundaryConditions) or bc.ca.shape[0] != nb:
            v._fail("boundary_conditions", bc, f"must be a bem25d.BoundaryConditions with {nb} rows")
        object.__setattr__(self, "boundary_conditions", bc)
        object.__setattr__(self, "load_node", _node_index("load_node", self.load_node, self.section.nodes.shape[0]))
        tol = 1e-6 * float(self.mesh.element_lengths.min())
        pairs = _find_interface(self.section, self.mesh, tol) if self.interface is None else tuple(
            (_node_index(f"interface[{i}]", a, self.section.nodes.shape[0]), _index_be(f"interface[{i}]", b, nb))
            for i, (a, b) in enumerate(self.interface))
        if not pairs:
            v._fail("interface", "no shared nodes", "the FE section and the BE mesh must share nodes (same coordinates)")
        object.__setattr__(self, "interface", pairs)
        be_to_fe = {b: a for a, b in pairs}
        edges = _fe_edges(self.section)
        for e, el in enumerate(self.mesh.elements):
            on = [int(n) in be_to_fe for n in el]
            if all(on):
                tri = tuple(be_to_fe[int(n)] for n in el)
                if tri not in edges:
                    v._fail(f"mesh.elements[{e}]", el.tolist(),
                            f"lies on the FE-BE interface but its nodes (FE nodes {list(tri)}) are not an FE "
                            "element edge (corner, mid-side, corner): the FE and BE edges must match")
            elif any(on) and (on[1] or sum(on) > 1):
                v._fail(f"mesh.elements[{e}]", el.tolist(),
                        f"has {sum(on)} of its 3 nodes on the FE-BE interface: a BE element lies wholly on "
                        "the interface or touches it at one end node (a corner, e.g. where the free surface "
                        "meets the interface)")
        o = tuple(float(c) for c in self.origin)
        if len(o) != 2 or not all(np.isfinite(o)):
            v._fail("origin", self.origin, "must be (y, z) in m")
        object.__setattr__(self, "origin", o)
        if self.surface_depth is not None:
            object.__setattr__(self, "surface_depth", v.finite("surface_depth", self.surface_depth))

    # ------------------------------------------------------------ properties

    def describe(self) -> list[str]:
        """The model in words, one line each (what ``railvib check`` prints): the structure, the
        finite elements and their materials, the boundary elements, the load point."""
        sec, ms = self.section, self.mesh
        n8 = sum(len(e.nodes) == 8 for e in sec.elements)
        lines = [self.description] if self.description else []
        lines.append(f"FE section: {sec.nodes.shape[0]} nodes, {len(sec.elements)} elements ({n8} 8-node "
                     f"quadrilaterals, {len(sec.elements) - n8} 6-node triangles)"
                     + (f", {len(sec.beams)} beams" if sec.beams else "")
                     + (f", {len(sec.springs)} springs" if sec.springs else ""))
        for i, m in enumerate(sec.materials):
            cs = math.sqrt(m.young / (2 * (1 + m.poisson)) / m.density)
            lines.append(f"  material[{i}]: E = {m.young:.4g} Pa, nu = {m.poisson:.4g}, rho = {m.density:.4g} "
                         f"kg/m^3, loss factor {m.loss_factor:.3g} (cs = {cs:.4g} m/s), "
                         f"{sum(e.material == i for e in sec.elements)} elements")
        le = ms.element_lengths
        lines.append(f"BE mesh: {ms.elements.shape[0]} elements ({le.min():.3g} .. {le.max():.3g} m), "
                     f"{len(ms.domains)} sub-domain(s), {len(self.interface or ())} nodes shared with the FE "
                     f"section (the FE-BE interface)"
                     + (f", truncated ends with {self.edge!r} edge elements" if ms.truncated_ends else ""))
        for i, m in enumerate(self.materials):
            lines.append(f"  soil[{i}]: cp = {m.cp:g} m/s, cs = {m.cs:g} m/s, rho = {m.rho:g} kg/m^3, "
                         f"loss factor {m.loss_factor:g}")
        y, z = self.section.nodes[self.load_node]
        if self.full_space:
            where = f"y = {y - self.origin[0] + 0.0:.4g} m, z = {z - self.origin[1] + 0.0:.4g} m from the axis (full space)"
        else:
            where = (f"y = {y - self.origin[0] + 0.0:.4g} m, {z - float(self.surface_depth or 0.0):.4g} m below "
                     "the surface")
        lines.append(f"load point: FE node {self.load_node} ({where}), a vertical point force at x = 0: "
                     "the sleeper forces load it at each sleeper's x")
        return lines

    @property
    def evaluates_in_parallel(self) -> bool:
        return True

    @property
    def full_space(self) -> bool:
        return self.surface_depth is None

    @property
    def slowest_shear_speed(self) -> float:
        """Smallest shear speed of the BE and FE materials, m/s."""
        fe = [math.sqrt(m.young / (2 * (1 + m.poisson)) / m.density) for m in self.section.materials]
        return min([m.cs for m in self.materials] + fe)

    @property
    def slowest_wave_speed(self) -> float:
        return 0.9 * self.slowest_shear_speed

    def _edge_wavenumbers(self, freq):
        ends = self.mesh.truncated_ends
        if self.edge == "none" or not ends:
            return None
        m = self.materials[ends[0][0]]
        c = rayleigh_speed(m.cp, m.cs) * np.sqrt(1.0 + 1j * m.loss_factor)
        return (2 * np.pi * freq / c).astype(complex)

    # -------------------------------------------------------------- receivers

    def _mesh_points(self, x, y, z):
        xa, ya = surface_points(x, y)
        if z is None:
            if self.full_space:
                v._fail("z", None, "a full-space model needs the receiver depth z (m, downward from the axis; "
                        "10 m above the axis is z = -10)")
            za = np.zeros_like(xa)
        else:
            za = v.array("z", z, ndim=None).ravel().astype(float)
            try:
                xa, ya, za = np.broadcast_arrays(xa, ya, za)
            except ValueError:
                v._fail("z", f"array of shape {za.shape}", f"must broadcast with x, y of shape {xa.shape}")
        z0 = self.origin[1] if self.full_space else self.surface_depth
        return xa, ya + self.origin[0], za + z0

    def _outputs(self, ym, zm):
        """Solver outputs for the cross-section points (mesh frame)."""
        tol = 1e-6 * max(1.0, float(np.max(np.abs(self.mesh.nodes))))
        out: list[tuple] = []
        for y, z in zip(ym, zm):
            d = np.hypot(self.section.nodes[:, 0] - y, self.section.nodes[:, 1] - z)
            a = int(np.argmin(d))
            if d[a] <= tol:
                out.append(("fe", a, 0.0, 0.0))
                continue
            hit = _locate_on_boundary(self.mesh, y, z, tol)
            if hit is not None:
                out.append(("be", hit[0], hit[1], 0.0))
                continue
            inside = _locate_in_element(self.section, float(y), float(z), tol)
            if inside is not None:       # between FE nodes: the element's shape functions
                e, weights = inside
                out.append(("fe_at", tuple(zip(self.section.elements[e].nodes, weights))))
                continue
            if len(self.mesh.domains) != 1 or self.mesh.truncated_ends:
                v._fail("receiver", (float(y), float(z)),
                        "must be an FE node or lie on the BE boundary (mesh frame (y, z)); points inside the "
                        "ground are supported for one closed BE sub-domain (a full space)")
            if abs(_winding_number(self.mesh, y, z)) > 0.5:
                v._fail("receiver", (float(y), float(z)),
                        "lies inside the closed BE boundary but in no finite element (mesh frame (y, z)): in the "
                        "structure's cavity, where there is no material")
            out.append(("interior", 0, float(y), float(z)))
        return out

    # -------------------------------------------------------------- the solve

    def _solve(self, freq, ks_list, outputs, loads, mirror_symmetry: bool = True):
        """The core solve.  ``mirror_symmetry``: when the whole model (FE section, BE mesh,
        materials, springs, boundary conditions) is symmetric about y = 0, which the core
        checks, solve the two half-size systems of the parts even and odd in y (only the
        part the loads excite) instead of the full one; False: always the full system."""
        from railvib import _core as core
        from railvib.ground.bem25d import core_mesh
        bc = self.boundary_conditions
        assert bc is not None and self.interface is not None  # set by __post_init__
        # points between FE nodes: the nodes of their element, combined by the shape functions
        expanded: list = []
        weights = np.zeros((len(outputs), 0))
        rows = []
        for o in outputs:
            if o[0] == "fe_at":
                rows.append([(len(expanded) + j, w) for j, (_, w) in enumerate(o[1])])
                expanded += [("fe", int(node), 0.0, 0.0) for node, _ in o[1]]
            else:
                rows.append([(len(expanded), 1.0)])
                expanded.append(o)
        interpolated = len(expanded) != len(outputs)
        if interpolated:
            weights = np.zeros((len(outputs), len(expanded)))
            for p, row in enumerate(rows):
                for q, w in row:
                    weights[p, q] += w
            outputs = expanded
        raw, info = core.febe25d_solve(
            self.section.core, core_mesh(self.mesh, self.materials, bc), list(self.interface), loads, outputs,
            np.ascontiguousarray(freq, dtype=float), [list(map(float, k)) for k in ks_list],
            self._edge_wavenumbers(freq), mirror_symmetry)
        out = [r.reshape(len(k), len(outputs), 3, len(loads)) for r, k in zip(raw, ks_list)]
        if interpolated:
            out = [np.einsum("po,kocl->kpcl", weights, r) for r in out]
        return out, info

    def deformed_shape(self, f: float, k: float = 0.0):
        """Displacements (m/N) of every FE node and every BE node at one (f, k) pair for the unit
        vertical load at the load node: ``(u_fe, u_be)`` complex arrays (n_fe_nodes, 3) and
        (n_be_nodes, 3), components (x, y, z), z downward (the amplitude U(k) of the field
        ``exp(-1j k x)``, per unit force spectrum: m^2/N)."""
        freq = v.frequencies("f", [f])
        kk = abs(v.finite("k", k))
        fe = [("fe", i, 0.0, 0.0) for i in range(self.section.nodes.shape[0])]
        be = []
        for n in range(self.mesh.nodes.shape[0]):
            e, j = np.argwhere(self.mesh.elements == n)[0]
            be.append(("be", int(e), float((-1.0, 0.0, 1.0)[j]), 0.0))
        raw, _ = self._solve(freq, [np.array([kk])], fe + be, [("fe", self.load_node, _AXES["z"])])
        u = raw[0][0, :, :, 0]                                       # (n_outputs, 3)
        if k < 0:
            u = u * _PARITY[:, None].T * _PARITY[_AXES["z"]]
        return u[:len(fe)], u[len(fe):]

    def response_fk(self, f: ArrayLike, k: ArrayLike, x_unused=None, y: ArrayLike = 0.0, component: str = "zz",
                    z: ArrayLike | None = None):
        """Raw U(f, k) (m^2/N) at receivers (y, z) per unit load at the load node; shape (n_f, n_k, n_points)."""
        comp = v.one_of("component", component, CARTESIAN_COMPONENTS)
        freq = v.frequencies("f", f)
        kk = v.array("k", k)
        _, ym, zm = self._mesh_points(np.zeros(np.size(y)), y, z)
        outs = self._outputs(ym, zm)
        raw, _ = self._solve(freq, [np.abs(kk)] * freq.size, outs, [("fe", self.load_node, _AXES[comp[1]])])
        par = _PARITY[_AXES[comp[0]]] * _PARITY[_AXES[comp[1]]]
        return np.stack([np.where((kk < 0)[:, None], par, 1.0) * r[:, :, _AXES[comp[0]], 0] for r in raw])

    def transfer_receptance(self, f: ArrayLike, x: ArrayLike, y: ArrayLike, component: str = "zz",
                            z: ArrayLike | None = None, wavenumbers=None,
                            return_info: bool = False):
        """Transfer receptance (m/N) from the unit point load at the load node (x = 0).

        Receivers at (x, y, z), z downward: half-space models measure z from
        the surface (default 0, the surface) and y from the point above the
        tunnel axis; full-space models measure (y, z) from the axis and need z.

        ``wavenumbers``: optional uniform symmetric grid (rad/m) used for every
        frequency (as :meth:`bem25d.Model.transfer_receptance`); default: per
        frequency Gauss-Legendre panels on k >= 0 (:func:`wavenumber_panels`)
        with the x-parity of the component.  Returns complex (n_f, n_points).
        """
        comp = v.one_of("component", component, CARTESIAN_COMPONENTS)
        freq = v.frequencies("f", f)
        xa, ym, zm = self._mesh_points(x, y, z)
        pts = np.unique(np.column_stack([ym, zm]), axis=0)
        inv = np.array([int(np.flatnonzero((pts[:, 0] == a) & (pts[:, 1] == b))[0]) for a, b in zip(ym, zm)])
        outs = self._outputs(pts[:, 0], pts[:, 1])
        ri, li = _AXES[comp[0]], _AXES[comp[1]]
        par = _PARITY[ri] * _PARITY[li]
        lp = self.section.nodes[self.load_node]
        d_min = float(np.min(np.hypot(pts[:, 0] - lp[0], pts[:, 1] - lp[1])))
        cs = self.slowest_shear_speed
        out = np.empty((freq.size, xa.size), dtype=complex)
        if wavenumbers is None:
            grids = [wavenumber_panels(fr, cs, x_max=float(np.max(np.abs(xa))), d_min=d_min) for fr in freq]
            raw, info = self._solve(freq, [g[0] for g in grids], outs, [("fe", self.load_node, li)])
            for i, ((kq, wq), r) in enumerate(zip(grids, raw)):
                u = r[:, inv, ri, 0]                                    # (n_k, n_points)
                kern = np.cos(np.outer(kq, xa)) if par > 0 else -1j * np.sin(np.outer(kq, xa))
                out[i] = np.sum(wq[:, None] * kern * u, axis=0) / np.pi
        else:
            kk = v.array("wavenumbers", wavenumbers)
            dk = np.diff(kk)
            if kk.size < 2 or np.any(np.abs(dk - dk[0]) > 1e-9 * abs(dk[0])) or dk[0] <= 0:
                v._fail("wavenumbers", v._short(kk), "must be a uniform increasing grid")
            ka = np.unique(np.abs(kk))
            raw, info = self._solve(freq, [ka] * freq.size, outs, [("fe", self.load_node, li)])
            j = np.searchsorted(ka, np.abs(kk))
            for i, r in enumerate(raw):
                u = r[j][:, inv, ri, 0]
                u = np.where((kk < 0)[:, None], par * u, u)
                ph = np.exp(-1j * np.outer(xa, kk))
                out[i] = dk[0] / (2 * np.pi) * np.einsum("pk,kp->p", ph, u)
        if return_info:
            return out, info
        return out


def _index_be(name, value, n):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= int(value) < n:
        v._fail(name, value, f"BE node index must be in [0, {n - 1}]")
    return int(value)


def wavenumber_panels(f: float, slowest_speed: float, x_max: float = 0.0, d_min: float = 0.0,
                      k_max: float | None = None, nodes: int = 4, fine_panels: int = 20):
    """Gauss-Legendre nodes and weights (rad/m) on [0, k_max] for the inverse transform.

    ``fine_panels`` equal panels on [0, 1.5 k_s] (k_s = omega / slowest_speed:
    the waves of the ground and the structure's slow waves lie there), then
    panels growing by 1.3 (at most 0.8 of a period of cos(k x_max) and 0.5
    rad/m wide) up to ``k_max = 1.5 k_s + min(20, 40 / d_min)`` (d_min the
    cross-section distance from the load to the nearest receiver: beyond
    k_s the integrand decays as exp(-k d)), with a raised-cosine taper over
    the last 40 % beyond 1.5 k_s (receivers on the loaded structure decay
    only algebraically).  ``u(x) = (1/pi) sum w U(k) cos(k x)`` for a
    component even in k (``-1j/pi ... sin`` for odd ones).
    """
    ks = 2 * np.pi * v.positive("f", f) / v.positive("slowest_speed", slowest_speed)
    k1 = 1.5 * ks
    if k_max is None:
        k_max = k1 + min(20.0, 40.0 / max(d_min, 1e-9))
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    edges: list = [np.linspace(0.0, k1, fine_panels + 1)]
    h_cap = min(0.5, 0.8 * 2 * np.pi / max(abs(x_max), 1e-9))
    kc, h = k1, ks / 4
    while kc < k_max - 1e-12:
        h = min(h * 1.3, h_cap)
        kc = min(kc + h, k_max)
        edges.append([kc])
    e = np.concatenate(edges)
    lo, hi = e[:-1, None], e[1:, None]
    kk = (0.5 * (hi - lo) * xg + 0.5 * (hi + lo)).ravel()
    ww = (0.5 * (hi - lo) * wg).ravel()
    kt = k1 + 0.6 * (k_max - k1)
    taper = np.where(kk <= kt, 1.0, 0.5 * (1 + np.cos(np.pi * np.clip((kk - kt) / max(k_max - kt, 1e-12), 0, 1))))
    return kk, ww * taper


# The generators of common sections (lined and box tunnels, an FE block at the
# surface, an embankment) are written in railvib.ground.febe_sections, which builds
# on this module, and are part of this module's API: read from there on first use.
_SECTION_GENERATORS = ("lined_tunnel", "box_tunnel", "surface_block", "embankment", "MIN_ELEMENTS_AROUND")
if TYPE_CHECKING:
    from railvib.ground.febe_sections import (MIN_ELEMENTS_AROUND, box_tunnel, embankment, lined_tunnel,
                                              surface_block)

__all__ += ["surface_block", "embankment", "MIN_ELEMENTS_AROUND"]


def __getattr__(name: str) -> Any:
    if name in _SECTION_GENERATORS:
        from railvib.ground import febe_sections
        return getattr(febe_sections, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
