"""Reading an FE-BE cross-section from a gmsh ``.msh`` file (through ``meshio``), with checks.

``pip install 'railvib[mesh]'`` installs meshio.  The file's conventions:

- Coordinates: file x is y across the track, file y the elevation, upwards (gmsh's usual
  axes; ``vertical="down"`` when file y is already the depth z).  Quadratic elements only:
  8-node quadrilaterals (``quad8``) and 6-node triangles (``triangle6``) for the finite
  elements, 3-node lines (``line3``) for the boundary elements.
- Physical groups: every 2D group is a material, named as a key of ``materials``; every 1D
  group is a BE boundary of the soil sub-domain named as a key of ``soils`` (a line of the
  FE-BE interface: on FE element edges; a line off the finite elements: the free surface,
  with the soil below it).  A point group named ``load`` (or the ``load`` argument, a (y, z)
  point) gives the load node: an FE node.
- Element node order as gmsh (and :mod:`railvib.ground.febe25d`); each element is turned
  round to the positive sense of the (y, z) plane (z downward) if needed.

Checks, each one ValueError naming the element (its index in the file's cells of that
kind and its physical group) or node: an inverted element (its Jacobian negative somewhere:
a folded element, a mid-side node out of place), a degenerate element (coincident nodes or
zero area), a BE element partly on the finite elements or along no FE edge, an FE boundary
edge facing the soil without a BE element on it (the outer boundary of the FE region; holes
such as a tunnel's inside are free), an unclosed FE-BE interface, and with ``f_max`` the
element sizes against the mesh rule: an element longer than a third of its material's shear
wavelength at ``f_max`` (6 nodes of quadratic elements per wavelength, thesis eq. 4.1) is an
error (the results would be meaningless there); longer than 1/7 (the default
:data:`railvib.ground.bem25d.NODES_PER_WAVELENGTH` = 14 nodes per wavelength) a warning with
the expected error, as for the BE ground.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

import numpy as np

from railvib import _validate as v
from railvib.ground.layered import Layer

__all__ = ["read_msh", "section_from_arrays"]

_FE_KINDS = {"quad8": 8, "triangle6": 6}
_BE_KIND = "line3"


def _meshio():
    try:
        import meshio  # type: ignore[import-untyped]
    except ImportError as exc:  # pragma: no cover - the mesh extra not installed
        raise ImportError("reading gmsh files needs meshio: pip install 'railvib[mesh]' (or pip install "
                          "meshio)") from exc
    return meshio


def _shape_derivatives(n_nodes: int, r: float, s: float) -> np.ndarray:
    """dN/dr, dN/ds (2, n) of the quadratic element at (r, s)."""
    if n_nodes == 8:
        rc = np.array([-1.0, 1.0, 1.0, -1.0])
        sc = np.array([-1.0, -1.0, 1.0, 1.0])
        dr, ds = np.zeros(8), np.zeros(8)
        for i in range(4):
            dr[i] = 0.25 * rc[i] * (1 + sc[i] * s) * (2 * rc[i] * r + sc[i] * s)
            ds[i] = 0.25 * sc[i] * (1 + rc[i] * r) * (rc[i] * r + 2 * sc[i] * s)
        dr[4], ds[4] = -r * (1 - s), -0.5 * (1 - r * r)
        dr[5], ds[5] = 0.5 * (1 - s * s), -s * (1 + r)
        dr[6], ds[6] = -r * (1 + s), 0.5 * (1 - r * r)
        dr[7], ds[7] = -0.5 * (1 - s * s), -s * (1 - r)
        return np.array([dr, ds])
    t = 1.0 - r - s
    dr = np.array([-(4 * t - 1), 4 * r - 1, 0.0, 4 * (t - r), 4 * s, -4 * s])
    ds = np.array([-(4 * t - 1), 0.0, 4 * s - 1, -4 * r, 4 * r, 4 * (t - s)])
    return np.array([dr, ds])


def _sample_points(n_nodes: int):
    if n_nodes == 8:
        g = (-1.0, -0.5, 0.0, 0.5, 1.0)
        return [(r, s) for r in g for s in g]
    t = (0.0, 0.25, 0.5, 0.75, 1.0)
    return [(r, s) for r in t for s in t if r + s <= 1.0 + 1e-12]


def _jacobians(xy: np.ndarray) -> np.ndarray:
    """det J at sample points (corners, mid-sides, inside) of one element with nodes xy (n, 2)."""
    return np.array([np.linalg.det(_shape_derivatives(len(xy), r, s) @ xy) for r, s in _sample_points(len(xy))])


def _signed_corner_area(xy: np.ndarray) -> float:
    corners = xy[:4] if len(xy) == 8 else xy[:3]
    y, z = corners[:, 0], corners[:, 1]
    return 0.5 * float(np.sum(y * np.roll(z, -1) - np.roll(y, -1) * z))


def _turned(nodes: tuple) -> tuple:
    if len(nodes) == 8:
        a, b, c, d, ab, bc, cd, da = nodes
        return (a, d, c, b, da, cd, bc, ab)
    a, b, c, ab, bc, ca = nodes
    return (a, c, b, ca, bc, ab)


def _edges(nodes: tuple):
    n = len(nodes) // 2
    return [(nodes[e], nodes[n + e], nodes[(e + 1) % n]) for e in range(n)]


def section_from_arrays(points, fe_cells, fe_groups, be_cells, be_groups, materials: Mapping,
                        soils: Mapping, load=None, origin=None, f_max: float | None = None,
                        edge: str = "rayleigh", source: str = "mesh"):
    """An FE-BE :class:`railvib.ground.febe25d.Model` from node coordinates and cells, checked.

    ``points`` (n, 2) in (y, z), z downward, m; ``fe_cells`` a list of node tuples (8 or 6
    nodes), ``fe_groups`` their material names; ``be_cells`` (3-node lines) and ``be_groups``
    their soil names; ``materials`` name -> SolidMaterial, ``soils`` name -> Layer (one BE
    sub-domain each); ``load`` (y, z) of the load node (an FE node); ``origin`` (y, z) of the
    receiver frame (default: y = 0 on the free surface, or (0, 0) without one).  What
    :func:`read_msh` does after reading the file; ``source`` names the input in messages.
    """
    from railvib.ground import bem25d
    from railvib.ground import febe25d as fb

    pts = v.array("points", points, ndim=2).astype(float)
    if pts.shape[1] != 2:
        v._fail("points", f"array of shape {pts.shape}", "must be (n, 2): (y, z)")
    mat_names = list(dict.fromkeys(fe_groups))
    for name in mat_names:
        if name not in materials:
            v._fail(f"{source}: physical group", name, "names no material: give materials = {"
                    + ", ".join(repr(n) for n in mat_names) + ": SolidMaterial}")
    soil_names = list(dict.fromkeys(be_groups))
    for name in soil_names:
        if name not in soils or not isinstance(soils[name], Layer):
            v._fail(f"{source}: physical group", name, "names no soil: give soils = {"
                    + ", ".join(repr(n) for n in soil_names) + ": railvib.ground.Layer}")
    if not fe_cells:
        v._fail(source, "no 8-node quadrilaterals or 6-node triangles", "the section needs finite elements")
    if not be_cells:
        v._fail(source, "no 3-node lines", "the FE region needs a BE boundary (the FE-BE interface)")
    scale = float(np.max(np.ptp(pts, axis=0))) or 1.0
    tol = 1e-9 * scale
    # ---- the finite elements: orientation, degenerate and inverted elements
    elements = []
    for i, (cell, group) in enumerate(zip(fe_cells, fe_groups)):
        where = f"{source}: element {i} ({len(cell)}-node, group {group!r})"
        xy = pts[list(cell)]
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        if d.min() <= tol:
            ia, ib = (int(q) for q in np.unravel_index(np.argmin(d), d.shape))
            v._fail(where, list(map(int, cell)), f"degenerate element: nodes {cell[ia]} and {cell[ib]} coincide")
        area = _signed_corner_area(xy)
        if abs(area) <= 1e-9 * scale**2:
            v._fail(where, list(map(int, cell)), "degenerate element: zero area (its corners lie on a line)")
        nodes = tuple(int(n) for n in cell) if area > 0 else _turned(tuple(int(n) for n in cell))
        jac = _jacobians(pts[list(nodes)])
        if np.any(jac <= 0):
            v._fail(where, list(nodes), f"inverted element: its Jacobian is negative somewhere inside (min "
                    f"{jac.min():.3g} m^2 against {jac.max():.3g}): a folded element or a mid-side node out of place")
        elements.append(fb.Element(nodes, mat_names.index(group)))
    fe_nodes = sorted({n for e in elements for n in e.nodes})
    # ---- the BE lines: on FE edges (the interface) or off the FE (the free surface)
    edge_use: dict = {}
    for i, e in enumerate(elements):
        for a, m, b in _edges(e.nodes):
            edge_use.setdefault(frozenset((a, b)), []).append((i, (a, m, b)))
    on_fe = set(fe_nodes)
    be_edges = set()
    be_flip = []
    for i, (cell, group) in enumerate(zip(be_cells, be_groups)):
        where = f"{source}: BE element {i} (line3, group {group!r})"
        a, m, b = (int(n) for n in cell)
        if len({a, m, b}) < 3 or min(np.hypot(*(pts[a] - pts[b])), np.hypot(*(pts[a] - pts[m]))) <= tol:
            v._fail(where, [a, m, b], "degenerate BE element: coincident nodes")
        on = [n in on_fe for n in (a, m, b)]
        tau = pts[b] - pts[a]
        normal = np.array([tau[1], -tau[0]])
        if all(on):
            use = edge_use.get(frozenset((a, b)))
            if not use or use[0][1][1] != m:
                v._fail(where, [a, m, b], "lies on FE nodes but along no FE element edge (corner, mid-side, "
                        "corner): the FE and BE edges must match")
            be_edges.add(frozenset((a, b)))
            fe_el = elements[use[0][0]]
            centre = pts[list(fe_el.nodes)].mean(axis=0)
            # the soil's outward normal points into the finite elements
            be_flip.append(bool(normal @ (centre - pts[m]) < 0))
        elif any(on):
            off = [n for n, o in zip((a, m, b), on) if not o][0]
            v._fail(where, [a, m, b], f"has node {off} off the finite elements while others are FE nodes: a "
                    "BE node must lie on an FE edge, or the BE element wholly off the FE (the free surface)")
        else:
            be_flip.append(bool(normal[1] > 0))       # the free surface: the soil below, normal up
    # ---- the interface closed; open ends only off the finite elements (truncations)
    count: dict = {}
    for cell in be_cells:
        for n in (int(cell[0]), int(cell[2])):
            count[n] = count.get(n, 0) + 1
    ends = [n for n, c in count.items() if c == 1]
    for n in ends:
        if n in on_fe:
            v._fail(f"{source}: node {n}", pts[n].tolist(), "is an open end of the FE-BE interface: the BE "
                    "boundary round the finite elements must be closed")
    # ---- FE boundary edges facing the soil must carry a BE element; holes are free
    boundary = [(i, edge) for key, uses in edge_use.items() if len(uses) == 1 for i, edge in uses]
    loops = _loops([edge for _, edge in boundary])
    for loop in loops:
        area = 0.0
        for a, m, b in loop:
            for p, q in ((a, m), (m, b)):
                area += pts[p, 0] * pts[q, 1] - pts[q, 0] * pts[p, 1]
        if area > 0:       # traversed as the elements are (positive): an outer boundary of the FE region
            for a, m, b in loop:
                if frozenset((a, b)) not in be_edges:
                    owner = [i for i, edge in boundary if edge == (a, m, b)][0]
                    v._fail(f"{source}: element {owner}", [a, m, b], "has a boundary edge facing the soil "
                            "(the outer boundary of the finite elements) with no BE element on it: mesh the "
                            "FE-BE interface as 3-node lines of a soil's physical group")
    # ---- renumber: FE nodes, BE nodes
    fe_index = {n: i for i, n in enumerate(fe_nodes)}
    be_nodes = sorted({int(n) for c in be_cells for n in c})
    be_index = {n: i for i, n in enumerate(be_nodes)}
    section = fb.Section(nodes=pts[fe_nodes], materials=tuple(materials[n] for n in mat_names),
                         elements=tuple(fb.Element(tuple(fe_index[n] for n in e.nodes), e.material)
                                        for e in elements))
    be_el = np.array([[be_index[int(n)] for n in c] for c in be_cells], dtype=np.int64)
    flips = np.array(be_flip)
    domains = tuple((np.flatnonzero(np.array(be_groups) == name), flips[np.array(be_groups) == name])
                    for name in soil_names)
    truncated = tuple((soil_names.index(be_groups[[i for i, c in enumerate(be_cells)
                                                   if n in (int(c[0]), int(c[2]))][0]]), be_index[n])
                      for n in sorted(ends))
    mesh = bem25d.Mesh(pts[be_nodes], be_el, domains, truncated)
    surface = [n for n in be_nodes if n not in on_fe]
    surface_z = None if not surface else float(np.median(pts[surface, 1]))
    if load is None:
        v._fail("load", None, "give the load point (y, z) or a physical point group 'load' in the file")
    ly, lz = (v.finite("load y", load[0]), v.finite("load z", load[1]))
    d = np.hypot(section.nodes[:, 0] - ly, section.nodes[:, 1] - lz)
    if d.min() > 1e-6 * scale:
        v._fail("load", (ly, lz), f"must be an FE node (the nearest is {d.min():.3g} m away)")
    if origin is None:
        origin = (0.0, 0.0 if surface_z is None else surface_z)
    model = fb.Model(section, mesh, tuple(soils[n] for n in soil_names), load_node=int(np.argmin(d)),
                     origin=tuple(origin), surface_depth=surface_z, edge=edge if truncated else "none",
                     description=f"section read from {source}: {len(elements)} finite elements "
                                 f"({', '.join(mat_names)}), {len(be_cells)} boundary elements "
                                 f"({', '.join(soil_names)})")
    if f_max is not None:
        check_element_sizes(model, f_max, source)
    return model


def _loops(edges):
    """Chain (a, m, b) edges into loops (lists of edges, each in its own direction)."""
    by_start: dict = {}
    for e in edges:
        by_start.setdefault(e[0], []).append(e)
    loops, used = [], set()
    for e in edges:
        if e in used:
            continue
        loop, cur = [], e
        while cur is not None and cur not in used:
            used.add(cur)
            loop.append(cur)
            nxt = [x for x in by_start.get(cur[2], []) if x not in used]
            cur = nxt[0] if nxt else None
        loops.append(loop)
    return loops


def check_element_sizes(model, f_max: float, source: str = "mesh") -> None:
    """The elements of a model against the mesh rule at ``f_max`` (Hz): longer than a third of
    the shear wavelength of their material (FE) or soil (BE) is an error, coarser than
    :data:`railvib.ground.bem25d.NODES_PER_WAVELENGTH` nodes per wavelength a warning."""
    from railvib.ground import bem25d

    f_max = v.positive("f_max", f_max)
    sec = model.section
    worst = None
    for i, e in enumerate(sec.elements):
        m = sec.materials[e.material]
        cs = math.sqrt(m.young / (2 * (1 + m.poisson)) / m.density)
        length = max(float(np.hypot(*(sec.nodes[a] - sec.nodes[b]))) for a, _, b in _edges(e.nodes))
        _size_check(f"{source}: element {i}", length, cs, f_max)
        ratio = length / bem25d.max_element_length(cs, f_max)
        if worst is None or ratio > worst[0]:
            worst = (ratio, length, cs, f"{source}: element {i}")
    for i, el in enumerate(model.mesh.elements):
        dom = [d for d, (idx, _) in enumerate(model.mesh.domains) if i in set(idx.tolist())]
        cs = min(model.materials[d].cs for d in dom) if dom else min(m.cs for m in model.materials)
        length = float(model.mesh.element_lengths[i])
        _size_check(f"{source}: BE element {i}", length, cs, f_max)
        ratio = length / bem25d.max_element_length(cs, f_max)
        if worst is None or ratio > worst[0]:
            worst = (ratio, length, cs, f"{source}: BE element {i}")
    if worst is not None:
        bem25d.warn_if_coarse(worst[1], worst[2], f_max, name=f"{worst[3]}: element length", stacklevel=3)


def _size_check(where: str, length: float, cs: float, f_max: float) -> None:
    from railvib.ground import bem25d

    limit = bem25d.max_element_length(cs, f_max, bem25d.MIN_NODES_PER_WAVELENGTH)
    if length > limit * (1 + 1e-9):
        v._fail(f"{where} length", round(length, 6), f"must be <= {limit:.4g} m: {bem25d.MIN_NODES_PER_WAVELENGTH:g} "
                f"nodes per shear wavelength ({cs / f_max:.4g} m at {f_max:.4g} Hz, cs {cs:.4g} m/s; thesis eq. "
                "4.1); refine the mesh or lower f_max")


def read_msh(path, materials: Mapping, soils: Mapping, load=None, origin=None, f_max: float | None = None,
             vertical: str = "up", edge: str = "rayleigh"):
    """An FE-BE :class:`railvib.ground.febe25d.Model` from a gmsh ``.msh`` file (any version meshio
    reads), checked on input (see the module's description).

    Parameters
    ----------
    path : str or os.PathLike
    materials : mapping of 2D physical-group name -> febe25d.SolidMaterial
    soils : mapping of 1D physical-group name -> railvib.ground.Layer (one BE sub-domain each)
    load : (y, z), m, optional
        The load point (an FE node), in the model's (y, z), z downward; default the file's
        point group ``load``.
    origin : (y, z), optional
        The receiver frame's origin in the model's (y, z); default y = 0 on the free surface.
    f_max : float, optional
        Check the element sizes against the mesh rule at this frequency, Hz.
    vertical : {"up", "down"}
        File y is the elevation (z = -y) or already the depth (z = y).
    """
    meshio = _meshio()
    vertical = v.one_of("vertical", vertical, ("up", "down"))
    source = os.fspath(path)
    if not os.path.isfile(source):
        raise FileNotFoundError(2, "mesh file not found", source)
    try:
        raw = meshio.read(source)
    except Exception as exc:  # meshio raises its own ReadError and plain errors
        raise ValueError(f"mesh = {source!r}: not a mesh meshio can read ({exc})") from None
    pts = np.asarray(raw.points, dtype=float)[:, :2].copy()
    if vertical == "up":
        pts[:, 1] = -pts[:, 1]
    names = {int(tag): name for name, (tag, *_) in raw.field_data.items()}
    phys = raw.cell_data.get("gmsh:physical")
    if phys is None:
        v._fail("mesh", source, "has no physical groups: name the materials (2D) and the BE boundaries (1D)")
    fe_cells, fe_groups, be_cells, be_groups = [], [], [], []
    load_point = None
    for block, tags in zip(raw.cells, phys):
        for cell, tag in zip(block.data, tags):
            name = names.get(int(tag), str(int(tag)))
            if block.type in _FE_KINDS:
                fe_cells.append(tuple(int(n) for n in cell))
                fe_groups.append(name)
            elif block.type == _BE_KIND:
                be_cells.append(tuple(int(n) for n in cell))
                be_groups.append(name)
            elif block.type == "vertex" and name == "load":
                load_point = pts[int(cell[0])]
            elif block.type in ("quad", "triangle", "line", "quad9"):
                v._fail("mesh", f"{block.type} cells in group {name!r}", "must be quadratic: quad8, triangle6 "
                        "and line3 (gmsh: Mesh.ElementOrder = 2 and Mesh.SecondOrderIncomplete = 1)")
    if load is None and load_point is not None:
        load = (float(load_point[0]), float(load_point[1]))
    return section_from_arrays(pts, fe_cells, fe_groups, be_cells, be_groups, materials, soils, load=load,
                               origin=origin, f_max=f_max, edge=edge, source=f"mesh {os.path.basename(source)!r}")
