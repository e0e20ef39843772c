"""Generators of common FE-BE cross-sections for :mod:`railvib.ground.febe25d`.

- :func:`lined_tunnel`: a circular lined tunnel in a full space or under a free
  surface, optionally with a flat invert slab;
- :func:`box_tunnel`: a rectangular cut-and-cover box embedded in a block of FE
  soil whose circular outer boundary is the FE-BE interface;
- :func:`surface_block`: a rectangular block of FE ground reaching the free
  surface (the check of FE-BE consistency, a load inside the ground);
- :func:`embankment`: a trapezoidal FE embankment on the BE half-space.

Each returns a :class:`railvib.ground.febe25d.Model`; all are also importable
from ``railvib.ground.febe25d``.  Units SI; y across the track, z downward.
"""

from __future__ import annotations

import math

import numpy as np

from railvib import _validate as v
from railvib.ground.febe25d import Element, Model, Section, SolidMaterial
from railvib.ground.layered import Layer

__all__ = ["lined_tunnel", "box_tunnel", "surface_block", "embankment", "MIN_ELEMENTS_AROUND"]


# --------------------------------------------------------------------------
# generators of FE-BE models
# --------------------------------------------------------------------------


#: Fewest quadratic elements around a circular FE-BE interface: three-node elements
#: through points of a circle meet at a kink of 1 - cos = 6e-7 with 24 of them (7e-6 with
#: 16), and the BE solver takes a node as smooth (c = I/2) below 1 - cos = 1e-6 (a kink of
#: 1.4e-3 rad); coarser circles get corner free terms, which the tunnel checks (PiP
#: reference, mesh convergence) have not been run with.
MIN_ELEMENTS_AROUND = 24


def _element_oriented(nodes: np.ndarray, corners_then_mids: tuple, material: int) -> Element:
    """An Element of the given nodes (corners in order round it, then the mid-sides), turned
    round if needed so that its corners go round in the positive sense of the (y, z) plane."""
    nd = corners_then_mids
    y0, z0 = nodes[nd[0]]
    y1, z1 = nodes[nd[1]]
    y2, z2 = nodes[nd[2]]
    if (y1 - y0) * (z2 - z0) - (z1 - z0) * (y2 - y0) > 0:
        return Element(tuple(nd), material)
    if len(nd) == 8:
        a, b, c, d, ab, bc, cd, da = nd
        return Element((a, d, c, b, da, cd, bc, ab), material)
    a, b, c, ab, bc, ca = nd
    return Element((a, c, b, ca, bc, ab), material)


def _structured_rings(curves, material_of_layer):
    """Quad8 mesh between closed curves of 2 n points each (the same parameter i on every
    curve): corner curves at curves[0::2], mid curves at curves[1::2] (only their even points
    are nodes).  Element ring j // 2 gets material_of_layer(j // 2).

    Returns (nodes, elements, index) with index[(j, i)] the node of curve j, point i."""
    na = len(curves[0])
    idx = {}
    points: list = []
    for j, curve in enumerate(curves):
        for i in range(na):
            if j % 2 == 1 and i % 2 == 1:
                continue
            idx[(j, i)] = len(points)
            points.append(tuple(curve[i]))
    nodes = np.array(points, dtype=float)
    elements = []
    for j in range(0, len(curves) - 2, 2):
        for i in range(0, na, 2):
            i2 = (i + 2) % na
            nd = (idx[(j, i)], idx[(j, i2)], idx[(j + 2, i2)], idx[(j + 2, i)],
                  idx[(j, i + 1)], idx[(j + 1, i2)], idx[(j + 2, i + 1)], idx[(j + 1, i)])
            elements.append(_element_oriented(nodes, nd, material_of_layer(j // 2)))
    return nodes, elements, idx


def _circle_points(radius: float, n_points: int, z_axis: float) -> np.ndarray:
    """n_points points of a circle, uniformly in the angle theta from the lowest point
    (y = -r sin theta, z = z_axis + r cos theta)."""
    th = 2 * np.pi * np.arange(n_points) / n_points
    return np.column_stack([-radius * np.sin(th), z_axis + radius * np.cos(th)])


def _check_materials(**named) -> None:
    """Each ``name=(value, cls)``: value must be a ``cls`` (SolidMaterial for the FE, Layer
    for the BE soil), else a ValueError naming the parameter."""
    for name, (value, cls) in named.items():
        if not isinstance(value, cls):
            v._fail(name, value, "must be a railvib.ground.Layer" if cls is Layer else f"must be a {cls.__name__}")


def _elements_around(n_around) -> int:
    """``n_around``, the elements round a circular FE-BE interface, checked (>= MIN_ELEMENTS_AROUND)."""
    n = v.positive_int("n_around", n_around)
    if n < MIN_ELEMENTS_AROUND:
        v._fail("n_around", n, f"must be >= {MIN_ELEMENTS_AROUND}: the fewest elements round a circular "
                "FE-BE interface that the tunnel models are verified with")
    return n


def _ring_section(radii, n_around: int, material_of_layer, z_axis: float):
    """Quad8 mesh of an annulus: corner rings at radii[0::2], mid rings at radii[1::2]; 2 n_around
    node angles theta = pi i / n_around from the lowest point (y = -r sin theta, z = z_axis + r cos
    theta).  Returns (nodes, elements, ring_index), ring_index[(j, i)] the node of radius j, angle i
    (mid rings only at even i)."""
    return _structured_rings([_circle_points(r, 2 * n_around, z_axis) for r in radii], material_of_layer)


def _invert_slab(nodes: np.ndarray, idx: dict, n_around: int, height: float, material: int):
    """FE elements of a flat-topped slab filling the bottom of the lining's inner circle (ring 0)
    up to the chord through the inner corner nodes at +-2m, 2m the even angle index whose height
    above the lowest inner point is nearest ``height``: one column of elements under each inner
    lining element (quadrilaterals, a triangle at each end), their bottom edges the lining's.
    Returns (new nodes, elements, top-centre node index, the height used)."""
    na = 2 * n_around
    bottom = nodes[idx[(0, 0)]]
    centre_z = nodes[idx[(0, n_around)]][1] * 0.5 + bottom[1] * 0.5
    radius = bottom[1] - centre_z
    heights = {m: radius * (1 - math.cos(2 * math.pi * m / n_around)) for m in range(1, n_around // 4 + 1)}
    m = min(heights, key=lambda q: abs(heights[q] - height))
    top_z = bottom[1] - heights[m]
    new: list = []
    base = nodes.shape[0]

    def add(y: float, z: float) -> int:
        new.append((y, z))
        return base + len(new) - 1

    def ring(i: int) -> int:
        return idx[(0, i % na)]

    top, side = {}, {}
    for i in range(-2 * m + 2, 2 * m - 1, 2):      # corners strictly inside: a top node above each
        top[i] = add(nodes[ring(i)][0], top_z)
        side[i] = add(nodes[ring(i)][0], 0.5 * (top_z + nodes[ring(i)][1]))
    top[-2 * m], top[2 * m] = ring(-2 * m), ring(2 * m)   # the chord's ends are lining nodes
    elements = []
    for i in range(-2 * m, 2 * m, 2):
        a, b = ring(i), ring(i + 2)
        top_mid = add(0.5 * (nodes[a][0] + nodes[b][0]), top_z)
        if i == -2 * m:        # triangle: lining corners a (on the chord), b, the top node above b
            elements.append(_element_oriented(np.vstack([nodes, new]), (a, b, top[i + 2], ring(i + 1),
                                                                         side[i + 2], top_mid), material))
        elif i + 2 == 2 * m:   # triangle at the other end
            elements.append(_element_oriented(np.vstack([nodes, new]), (a, b, top[i], ring(i + 1), top_mid,
                                                                         side[i]), material))
        else:
            elements.append(_element_oriented(np.vstack([nodes, new]),
                                              (a, b, top[i + 2], top[i], ring(i + 1), side[i + 2], top_mid,
                                               side[i]), material))
    return np.vstack([nodes, new]), elements, top[0], heights[m]


def _circle_be(points: np.ndarray, centre, outward_of_soil_towards_centre: bool = True):
    """BE elements (end, mid, end) of a closed ring of nodes (in order) and
    their flip flags so that the normal points towards the centre (out of the
    soil outside the circle)."""
    n = points.shape[0]
    el = np.array([[2 * e, 2 * e + 1, (2 * e + 2) % n] for e in range(n // 2)], dtype=np.int64)
    flips = []
    for e in el:
        x0, x2 = points[e[0]], points[e[2]]
        tau = x2 - x0
        normal = np.array([tau[1], -tau[0]])
        towards = np.asarray(centre) - points[e[1]]
        flips.append(bool(normal @ towards < 0) == outward_of_soil_towards_centre)
    return el, np.array(flips)


def lined_tunnel(inner_radius: float, thickness: float, lining: SolidMaterial, soil, n_around: int = 32,
                 n_through: int = 1, depth: float | None = None, surface_element_length: float | None = None,
                 surface_width: float = 60.0, edge: str = "rayleigh", ring_materials=None,
                 invert: tuple | None = None) -> Model:
    """A circular lined tunnel in a full space (``depth=None``) or a half-space.

    Parameters
    ----------
    inner_radius, thickness : float
        Lining radii a and b - a, m.
    lining : SolidMaterial
        The lining (``ring_materials`` overrides it per element ring, from the
        inside out, e.g. a ring of soil around the lining).
    soil : railvib.ground.Layer
        The ground outside the lining (BE).
    n_around : int
        Quadratic elements around the circumference (>= MIN_ELEMENTS_AROUND = 24;
        the BE mesh of the lining's outer surface uses the same nodes).
    n_through : int
        Elements through the lining thickness.
    depth : float or None
        Depth of the tunnel axis below the surface, m (half-space); None: full space.
    surface_element_length, surface_width : float
        The BE mesh of the free surface (half-space only): element length
        (default the lining's outer circumference / n_around... capped by the
        soil's shear wavelength rule at 150 Hz is the caller's business) and
        meshed width, m, with truncated ends.
    ring_materials : sequence of SolidMaterial, optional
        One per element ring (n_through of them).

    invert : (height, SolidMaterial) or None
        An invert slab (e.g. concrete) filling the bottom of the lining up to a
        flat top ``height`` m above the lowest point of the inner surface: the top
        is the chord through the lining's inner nodes nearest that height (the
        height used is in the model's description), one column of elements under
        each inner lining element.

    The load node is the invert: the lowest point of the inner surface, or
    with an invert slab the centre of its top (where the track sits);
    receivers: full space (y, z) from the axis, half-space (y, z) from the
    surface point above the axis.
    """
    from railvib.ground import bem25d
    a = v.positive("inner_radius", inner_radius)
    h = v.positive("thickness", thickness)
    n_around = _elements_around(n_around)
    n_through = v.positive_int("n_through", n_through)
    _check_materials(soil=(soil, Layer))
    mats = (lining,) * n_through if ring_materials is None else tuple(ring_materials)
    if len(mats) != n_through or not all(isinstance(m, SolidMaterial) for m in mats):
        v._fail("ring_materials", ring_materials, f"must be {n_through} SolidMaterial (one per element ring)")
    uniq = []
    for m in mats:
        if m not in uniq:
            uniq.append(m)
    z_axis = 0.0 if depth is None else v.positive("depth", depth)
    b = a + h
    if depth is not None and z_axis <= b:
        v._fail("depth", depth, f"must exceed the outer radius {b:g} m")
    radii = np.linspace(a, b, 2 * n_through + 1)
    nodes, elements, idx = _ring_section(radii, n_around, lambda j: uniq.index(mats[j]), z_axis)
    load_node = idx[(0, 0)]
    slab_text = ""
    if invert is not None:
        try:
            slab_height, slab_material = invert
        except (TypeError, ValueError):
            v._fail("invert", invert, "must be (height in m, SolidMaterial)")
        slab_height = v.positive("invert height", slab_height)
        if not slab_height < a:
            v._fail("invert height", slab_height, f"must be < the inner radius {a:g} m")
        if not isinstance(slab_material, SolidMaterial):
            v._fail("invert material", slab_material, "must be a SolidMaterial")
        if slab_material not in uniq:
            uniq.append(slab_material)
        nodes, slab, load_node, used = _invert_slab(nodes, idx, n_around, slab_height, uniq.index(slab_material))
        elements = elements + slab
        slab_text = f", an invert slab {used:.3g} m high (asked {slab_height:.3g} m)"
    section = Section(nodes=nodes, elements=tuple(elements), materials=tuple(uniq))
    jo = 2 * n_through
    outer = np.array([idx[(jo, i)] for i in range(2 * n_around)])
    be_nodes = nodes[outer]
    el, fl = _circle_be(be_nodes, (0.0, z_axis))
    soil_layer = Layer(None, soil.cp, soil.cs, soil.rho, soil.loss_factor)
    text = (f"lined tunnel: inner radius {a:.4g} m, lining {h:.4g} m thick ({n_through} element(s) through, "
            f"{n_around} around){slab_text}, " + ("in a full space" if depth is None else
                                                  f"axis {z_axis:.4g} m below the surface"))
    if depth is None:
        mesh = bem25d.Mesh(be_nodes, el, ((np.arange(el.shape[0]), fl),))
        return Model(section, mesh, (soil_layer,), load_node=load_node, origin=(0.0, 0.0),
                     surface_depth=None, edge="none", description=text)
    le = (2 * np.pi * b / n_around) if surface_element_length is None else v.positive(
        "surface_element_length", surface_element_length)
    sn, se = bem25d.flat_surface_mesh(le, v.positive("surface_width", surface_width))
    off = be_nodes.shape[0]
    all_nodes = np.vstack([be_nodes, sn])
    all_el = np.vstack([el, se + off])
    dom = (np.arange(all_el.shape[0]), np.concatenate([fl, np.zeros(se.shape[0], bool)]))
    mesh = bem25d.Mesh(all_nodes, all_el, (dom,), ((0, off), (0, off + sn.shape[0] - 1)))
    return Model(section, mesh, (soil_layer,), load_node=load_node, origin=(0.0, 0.0), surface_depth=0.0,
                 edge=edge, description=text + f", surface meshed over {surface_width:g} m with {le:.3g} m elements")


def _rectangle_on_rays(half_width: float, half_height: float, z_centre: float, n_points: int):
    """Points of a rectangle (centre (0, z_centre)) where the rays at the angles of
    :func:`_circle_points` cross it, each corner moved onto the nearest even point and the odd
    points set midway between their neighbours (each element then lies on one side).
    Returns (points, indices of the four corners)."""
    th = 2 * np.pi * np.arange(n_points) / n_points
    d = np.column_stack([-np.sin(th), np.cos(th)])
    with np.errstate(divide="ignore"):
        s = np.minimum(half_width / np.abs(d[:, 0]), half_height / np.abs(d[:, 1]))
    pts = s[:, None] * d + [0.0, z_centre]
    corners = []
    for cy, cz in ((-half_width, half_height), (-half_width, -half_height), (half_width, -half_height),
                   (half_width, half_height)):
        angle = math.atan2(-cy, cz) % (2 * np.pi)
        i = int(2 * round(angle / (2 * np.pi) * n_points / 2)) % n_points
        pts[i] = (cy, z_centre + cz)
        corners.append(i)
    for i in range(1, n_points, 2):
        pts[i] = 0.5 * (pts[i - 1] + pts[(i + 1) % n_points])
    return pts, corners


def _rectangle_like(outer: np.ndarray, corners, inner_corners) -> np.ndarray:
    """The points of another rectangle (corners ``inner_corners``, in the order of ``corners``) at
    the same fractions along each side as the points of ``outer``."""
    n = outer.shape[0]
    out = np.empty_like(outer)
    order = sorted(range(4), key=lambda q: corners[q])
    for q in range(4):
        a, b = order[q], order[(q + 1) % 4]
        ia, ib = corners[a], corners[b]
        span = (ib - ia) % n
        pa, pb = outer[ia], outer[ib]
        qa, qb = np.asarray(inner_corners[a], float), np.asarray(inner_corners[b], float)
        length = float(np.linalg.norm(pb - pa))
        for step in range(span):
            i = (ia + step) % n
            t = float(np.linalg.norm(outer[i] - pa)) / length
            out[i] = (1 - t) * qa + t * qb
    return out


def box_tunnel(width: float, height: float, wall_thickness: float, roof_thickness: float,
               floor_thickness: float, lining: SolidMaterial, soil, depth: float | None = None,
               n_around: int = 32, n_soil: int = 2, soil_radius: float | None = None,
               surface_element_length: float | None = None, surface_width: float = 60.0,
               edge: str = "rayleigh") -> Model:
    """A rectangular (cut-and-cover) box tunnel in a block of soil, in a full space or a half-space.

    The BE solver handles smooth boundaries only (its free term is that of a smooth boundary,
    c = I/2), so the box's corners cannot touch the boundary elements: the box (walls, roof and
    floor of ``lining``, an empty inside) is embedded in a ring of soil meshed with finite
    elements whose outer boundary, a circle of radius ``soil_radius`` round the box's centre, is
    the FE-BE interface.  The mesh is structured: ``2 n_around`` node angles uniform round the
    circle (a smooth BE boundary), the rays at those angles give the points of the box (its
    corners moved onto the nearest element corners), ``n_soil`` element rings blend the box into
    the circle.

    Parameters
    ----------
    width, height : float
        Outer dimensions of the box, m (``width`` across the track).
    wall_thickness, roof_thickness, floor_thickness : float
        m; the inside is ``width - 2 wall_thickness`` by ``height - roof - floor``.
    lining : SolidMaterial
        The box's concrete.
    soil : railvib.ground.Layer
        The ground (BE outside the circle, FE between the circle and the box: the same material).
    depth : float or None
        Depth of the box's centre below the surface, m (half-space); None: full space.
    n_around : int
        Elements round the circle (>= MIN_ELEMENTS_AROUND).
    n_soil : int
        Element rings between the box and the circle.
    soil_radius : float, optional
        Radius of the FE-BE interface, m; default 1.3 times the box's half-diagonal.
    surface_element_length, surface_width, edge
        The BE mesh of the free surface (half-space), as :func:`lined_tunnel`.

    The load node is the centre of the floor's top (where the track sits); receivers as in
    :func:`lined_tunnel`: full space (y, z) from the box's centre, half-space (y, z) from the
    surface point above it.
    """
    from railvib.ground import bem25d
    w, h = v.positive("width", width), v.positive("height", height)
    tw, tr, tf = (v.positive(n, x) for n, x in (("wall_thickness", wall_thickness),
                                                ("roof_thickness", roof_thickness),
                                                ("floor_thickness", floor_thickness)))
    if not 2 * tw < w:
        v._fail("wall_thickness", tw, f"must be < width / 2 = {w / 2:g} m")
    if not tr + tf < h:
        v._fail("roof_thickness", tr, f"roof + floor must be < height = {h:g} m (floor {tf:g} m)")
    _check_materials(lining=(lining, SolidMaterial), soil=(soil, Layer))
    n_around = _elements_around(n_around)
    n_soil = v.positive_int("n_soil", n_soil)
    half_diagonal = 0.5 * math.hypot(w, h)
    radius = 1.3 * half_diagonal if soil_radius is None else v.positive("soil_radius", soil_radius)
    if not radius > 1.05 * half_diagonal:
        v._fail("soil_radius", radius, f"must be > 1.05 x the box's half-diagonal ({1.05 * half_diagonal:.4g} m)")
    z_c = 0.0 if depth is None else v.positive("depth", depth)
    if depth is not None and not z_c > radius:
        v._fail("depth", depth, f"must exceed the radius of the soil block round the box, {radius:.4g} m")
    n_points = 2 * n_around
    outer, corners = _rectangle_on_rays(w / 2, h / 2, z_c, n_points)
    if len(set(corners)) != 4 or any(min((a - b) % n_points, (b - a) % n_points) < 2
                                     for a in corners for b in corners if a != b):
        v._fail("n_around", n_around, "too few elements round the box for its proportions: every side needs one")
    inner_corners = [(-w / 2 + tw, z_c + h / 2 - tf), (-w / 2 + tw, z_c - h / 2 + tr),
                     (w / 2 - tw, z_c - h / 2 + tr), (w / 2 - tw, z_c + h / 2 - tf)]
    inner = _rectangle_like(outer, corners, inner_corners)
    circle = _circle_points(radius, n_points, z_c)
    curves = [inner, 0.5 * (inner + outer), outer]
    curves += [(1 - t) * outer + t * circle for t in np.arange(1, 2 * n_soil + 1) / (2 * n_soil)]
    soil_fe = SolidMaterial.from_wave_speeds(soil.cp, soil.cs, soil.rho, soil.loss_factor)
    nodes, elements, idx = _structured_rings(curves, lambda ring: 0 if ring == 0 else 1)
    section = Section(nodes=nodes, elements=tuple(elements), materials=(lining, soil_fe))
    last = len(curves) - 1
    be_nodes = nodes[[idx[(last, i)] for i in range(n_points)]]
    el, fl = _circle_be(be_nodes, (0.0, z_c))
    soil_layer = Layer(None, soil.cp, soil.cs, soil.rho, soil.loss_factor)
    text = (f"box tunnel: {w:.4g} m wide, {h:.4g} m high outside, walls {tw:.3g} m, roof {tr:.3g} m, floor "
            f"{tf:.3g} m, in a block of soil (finite elements, {n_soil} rings) of radius {radius:.4g} m whose "
            f"circle is the FE-BE interface ({n_around} elements round), "
            + ("in a full space" if depth is None else f"centre {z_c:.4g} m below the surface"))
    load_node = idx[(0, 0)]
    if depth is None:
        mesh = bem25d.Mesh(be_nodes, el, ((np.arange(el.shape[0]), fl),))
        return Model(section, mesh, (soil_layer,), load_node=load_node, origin=(0.0, 0.0), surface_depth=None,
                     edge="none", description=text)
    le = (2 * np.pi * radius / n_around) if surface_element_length is None else v.positive(
        "surface_element_length", surface_element_length)
    sn, se = bem25d.flat_surface_mesh(le, v.positive("surface_width", surface_width))
    off = be_nodes.shape[0]
    dom = (np.arange(el.shape[0] + se.shape[0]), np.concatenate([fl, np.zeros(se.shape[0], bool)]))
    mesh = bem25d.Mesh(np.vstack([be_nodes, sn]), np.vstack([el, se + off]), (dom,),
                       ((0, off), (0, off + sn.shape[0] - 1)))
    return Model(section, mesh, (soil_layer,), load_node=load_node, origin=(0.0, 0.0), surface_depth=0.0,
                 edge=edge, description=text + f", surface meshed over {surface_width:g} m with {le:.3g} m elements")


# --------------------------------------------------------------------------
# FE regions on the free surface: a block of ground, an embankment
# --------------------------------------------------------------------------


def _quad8_grid(point, n_y: int, n_z: int, material: int = 0):
    """Quad8 mesh of a mapped quadrilateral region: ``point(i, j)`` gives (y, z)
    of grid node i in [0, 2 n_y], j in [0, 2 n_z] (even i, j: element corners;
    j grows downward, i towards +y).  Returns (nodes, elements, index) with
    index[(i, j)] the node of grid point (i, j) (none at odd i and odd j)."""
    idx: dict = {}
    pts: list = []
    for j in range(2 * n_z + 1):
        for i in range(2 * n_y + 1):
            if i % 2 == 1 and j % 2 == 1:
                continue
            idx[(i, j)] = len(pts)
            pts.append(point(i, j))
    elements = []
    for cj in range(n_z):
        for ci in range(n_y):
            i, j = 2 * ci, 2 * cj
            # corners (i, j), (i+2, j), (i+2, j+2), (i, j+2): positive sense from +y towards +z
            elements.append(Element((idx[(i, j)], idx[(i + 2, j)], idx[(i + 2, j + 2)], idx[(i, j + 2)],
                                     idx[(i + 1, j)], idx[(i + 2, j + 1)], idx[(i + 1, j + 2)], idx[(i, j + 1)]),
                                    material))
    return np.array(pts, dtype=float), elements, idx


def _surface_with_interface(interface_points: np.ndarray, element_length: float, width: float):
    """BE mesh of a free surface z = 0 from -width/2 to width/2 whose middle part
    is replaced by the polyline ``interface_points`` (its nodes in order from the
    left end (y_l, 0) to the right end (y_r, 0), an odd number: end, mid, end,
    ...).  One sub-domain (the ground below), every element traversed towards
    +y along the surface (normal -z there, out of the ground) and along the
    interface in the same sense (normal out of the ground, into the FE region),
    truncated ends at +-width/2.  Returns (nodes, elements, flips, ends)."""
    p = np.asarray(interface_points, dtype=float)
    y_l, y_r = float(p[0, 0]), float(p[-1, 0])
    half = 0.5 * width
    if not (-half < y_l and y_r < half):
        v._fail("surface_width", width, f"must exceed the width of the FE region at the surface ({y_r - y_l:g} m) "
                "by at least an element on each side")
    n_l = max(1, int(math.ceil((y_l + half) / element_length - 1e-9)))
    n_r = max(1, int(math.ceil((half - y_r) / element_length - 1e-9)))
    left = np.column_stack([np.linspace(-half, y_l, 2 * n_l + 1), np.zeros(2 * n_l + 1)])
    right = np.column_stack([np.linspace(y_r, half, 2 * n_r + 1), np.zeros(2 * n_r + 1)])
    nodes = np.vstack([left[:-1], p, right[1:]])
    ne = (nodes.shape[0] - 1) // 2
    elements = np.column_stack([2 * np.arange(ne), 2 * np.arange(ne) + 1, 2 * np.arange(ne) + 2]).astype(np.int64)
    return nodes, elements, np.zeros(ne, bool), ((0, 0), (0, nodes.shape[0] - 1))


def surface_block(width: float, depth: float, material: SolidMaterial, soil, element_length: float = 0.5,
                  surface_width: float = 50.0, load_depth: float = 0.0, edge: str = "rayleigh") -> Model:
    """A rectangular block of finite elements reaching the free surface of a BE half-space.

    The block ``-width/2 <= y <= width/2``, ``0 <= z <= depth`` (z downward
    from the surface) is meshed with quad8 elements of about
    ``element_length``; the rest of the half-space ``soil`` is boundary
    elements: the free surface (``surface_width`` wide, truncated ends with
    edge elements) and the block's sides and bottom.  The BE boundary has
    corners where the sides meet the surface (90 degrees seen from the BE
    ground) and at the bottom (270 degrees).  With the block of the soil's
    own material the model is the homogeneous half-space discretised two
    ways (the FE-BE consistency check); with another material, a stiffened
    or excavated zone, a foundation, a slab.

    Parameters: width, depth (m); material (SolidMaterial of the block);
    soil (railvib.ground.Layer); element_length (m); surface_width (m);
    load_depth (m, >= 0, < depth): the unit load acts at the block's node on
    the axis y = 0 at that depth (rounded to the nearest node row); edge as
    :class:`Model`.  Receivers: (y, z) from the surface point on the axis.
    """
    w = v.positive("width", width)
    dep = v.positive("depth", depth)
    le = v.positive("element_length", element_length)
    _check_materials(material=(material, SolidMaterial), soil=(soil, Layer))
    ld = v.non_negative("load_depth", load_depth)
    if not ld < dep:
        v._fail("load_depth", load_depth, f"must be in [0, {dep:g}) m (inside the block)")
    n_y = 2 * max(1, int(math.ceil(w / (2 * le) - 1e-9)))      # even: a node column on y = 0
    n_z = max(1, int(math.ceil(dep / le - 1e-9)))
    nodes, elements, idx = _quad8_grid(lambda i, j: (-0.5 * w + w * i / (2 * n_y), dep * j / (2 * n_z)), n_y, n_z)
    section = Section(nodes=nodes, elements=tuple(elements), materials=(material,))
    # the interface from the left surface corner down, along the bottom, up the right side
    ring = ([idx[(0, j)] for j in range(2 * n_z + 1)] + [idx[(i, 2 * n_z)] for i in range(1, 2 * n_y + 1)]
            + [idx[(2 * n_y, j)] for j in range(2 * n_z - 1, -1, -1)])
    from railvib.ground import bem25d
    be_nodes, be_el, fl, ends = _surface_with_interface(nodes[ring], le, v.positive("surface_width", surface_width))
    mesh = bem25d.Mesh(be_nodes, be_el, ((np.arange(be_el.shape[0]), fl),), ends)
    j_load = int(round(ld / dep * 2 * n_z))
    load = idx.get((n_y, j_load), idx[(n_y, 2 * (j_load // 2))])
    soil_layer = Layer(None, soil.cp, soil.cs, soil.rho, soil.loss_factor)
    return Model(section, mesh, (soil_layer,), load_node=load, origin=(0.0, 0.0), surface_depth=0.0, edge=edge)


def embankment(crest_width: float, height: float, slope: float, material: SolidMaterial, soil,
               element_length: float = 0.5, surface_width: float = 50.0, n_height: int | None = None,
               edge: str = "rayleigh") -> Model:
    """An embankment of finite elements on a BE half-space.

    The embankment is the trapezoid with the crest ``-crest_width/2 <= y <=
    crest_width/2`` at ``z = -height`` (z downward from the ground surface)
    and side slopes of ``slope`` horizontal to 1 vertical, its base
    ``|y| <= crest_width/2 + slope * height`` on the ground surface z = 0.
    It is meshed with quad8 elements (``n_height`` rows, default about
    ``height / element_length``; across, the base length over
    ``element_length``), the ground ``soil`` below with boundary elements:
    the free surface (``surface_width`` wide, truncated ends with edge
    elements) whose middle part, under the base, is the FE-BE interface.
    At the toes the free surface meets the interface: there the BE traction
    is the interface's on the base side and zero on the free side.

    Parameters: crest_width, height (m, > 0); slope (> 0: the horizontal
    run per unit height); material (SolidMaterial); soil
    (railvib.ground.Layer); element_length, surface_width (m); n_height
    (int); edge as :class:`Model`.

    The unit load acts at the crest's centre (0, -height); receivers: (y, z)
    from the ground surface on the centre line (z = 0 the ground surface,
    z = -height the crest).
    """
    wc = v.positive("crest_width", crest_width)
    h = v.positive("height", height)
    s = v.positive("slope", slope)
    le = v.positive("element_length", element_length)
    _check_materials(material=(material, SolidMaterial), soil=(soil, Layer))
    half_base = 0.5 * wc + s * h
    n_y = 2 * max(1, int(math.ceil(2 * half_base / (2 * le) - 1e-9)))
    n_z = max(1, int(math.ceil(h / le - 1e-9))) if n_height is None else v.positive_int("n_height", n_height)

    def point(i, j):
        # row j from the crest (j = 0) down to the base (j = 2 n_z); across, evenly
        z = -h + h * j / (2 * n_z)
        hw = 0.5 * wc + s * (h + z)
        return (-hw + 2 * hw * i / (2 * n_y), z)

    nodes, elements, idx = _quad8_grid(point, n_y, n_z)
    section = Section(nodes=nodes, elements=tuple(elements), materials=(material,))
    base = [idx[(i, 2 * n_z)] for i in range(2 * n_y + 1)]
    from railvib.ground import bem25d
    be_nodes, be_el, fl, ends = _surface_with_interface(nodes[base], le, v.positive("surface_width", surface_width))
    mesh = bem25d.Mesh(be_nodes, be_el, ((np.arange(be_el.shape[0]), fl),), ends)
    soil_layer = Layer(None, soil.cp, soil.cs, soil.rho, soil.loss_factor)
    return Model(section, mesh, (soil_layer,), load_node=idx[(n_y, 0)], origin=(0.0, 0.0), surface_depth=0.0,
                 edge=edge)

