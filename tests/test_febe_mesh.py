"""gmsh input of an FE-BE section (railvib.ground.mesh_io, through meshio) and its checks.

The test meshes are written by meshio itself as gmsh 2.2 ASCII files: the lined PiP tunnel
of railvib.ground.febe25d.lined_tunnel (its FE ring, its BE circle and free surface), read
back it must give the very same model and numbers; each broken variant must give one clear
message naming the element or node.
"""

from __future__ import annotations

import numpy as np
import pytest

meshio = pytest.importorskip("meshio")

from railvib import presets  # noqa: E402
from railvib.ground import febe25d as fb  # noqa: E402
from railvib.ground import mesh_io  # noqa: E402

LINING = fb.SolidMaterial(young=50e9, poisson=0.3, density=2500.0, loss_factor=0.03)
SOIL = presets.pip_tunnel_soil()


def reference():
    return presets.pip_tunnel("half_space", n_around=24, depth=10.0, surface_element_length=3.0, surface_width=30.0)


def arrays(model):
    """(points, FE cells, BE cells) of a model, one point list (FE nodes, then BE nodes off them)."""
    fe = model.section.nodes
    shared = {b: a for a, b in model.interface}
    extra = [b for b in range(model.mesh.nodes.shape[0]) if b not in shared]
    number = {b: shared[b] if b in shared else fe.shape[0] + extra.index(b) for b in range(model.mesh.nodes.shape[0])}
    pts = np.vstack([fe, model.mesh.nodes[extra]])
    fe_cells = [list(e.nodes) for e in model.section.elements]
    be_cells = [[number[int(n)] for n in el] for el in model.mesh.elements]
    return pts, fe_cells, be_cells


def write_msh(path, pts, fe_cells, be_cells, fe_kind="quad8", load=None, groups=("lining", "soil")):
    """A gmsh 2.2 ASCII file, file y upwards (= -z)."""
    xyz = np.column_stack([pts[:, 0], -pts[:, 1], np.zeros(len(pts))])
    cells = [(fe_kind, np.array(fe_cells)), ("line3", np.array(be_cells))]
    phys = [np.full(len(fe_cells), 1), np.full(len(be_cells), 2)]
    field = {groups[0]: np.array([1, 2]), groups[1]: np.array([2, 1])}
    if load is not None:
        cells.append(("vertex", np.array([[load]])))
        phys.append(np.array([3]))
        field["load"] = np.array([3, 0])
    mesh = meshio.Mesh(xyz, cells, cell_data={"gmsh:physical": phys, "gmsh:geometrical": phys},
                       field_data=field)
    meshio.write(str(path), mesh, file_format="gmsh22", binary=False)
    return path


def read(path, **kw):
    return mesh_io.read_msh(path, materials={"lining": LINING}, soils={"soil": SOIL}, **kw)


def test_a_gmsh_file_of_the_lined_tunnel_gives_the_same_model(tmp_path):
    ref = reference()
    pts, fe, be = arrays(ref)
    path = write_msh(tmp_path / "tunnel.msh", pts, fe, be, load=ref.load_node)
    assert path.read_text().startswith("$MeshFormat\n2.2 0 8")
    m = read(path)
    assert m.full_space is False and m.surface_depth == 0.0 and len(m.mesh.truncated_ends) == 2
    np.testing.assert_allclose(m.section.nodes[m.load_node], [0.0, 12.75])
    u_ref = ref.response_fk(20.0, [0.0, 0.4], y=[0.0, 10.0])
    u = m.response_fk(20.0, [0.0, 0.4], y=[0.0, 10.0])
    np.testing.assert_allclose(u, u_ref, rtol=1e-9)
    # the load point as an argument instead of the point group
    m2 = read(write_msh(tmp_path / "noload.msh", pts, fe, be), load=(0.0, 12.75))
    assert m2.load_node == m.load_node
    with pytest.raises(ValueError, match="load"):
        read(tmp_path / "noload.msh")


def test_materials_and_soils_are_named_by_physical_group(tmp_path):
    pts, fe, be = arrays(reference())
    path = write_msh(tmp_path / "t.msh", pts, fe, be, groups=("concrete", "clay"))
    with pytest.raises(ValueError, match=r"physical group = 'concrete': names no material: give materials = "
                                         r"\{'concrete': SolidMaterial\}"):
        read(path, load=(0.0, 12.75))
    m = mesh_io.read_msh(path, materials={"concrete": LINING}, soils={"clay": SOIL}, load=(0.0, 12.75))
    assert m.section.materials == (LINING,)


def test_inverted_element_is_named(tmp_path):
    pts, fe, be = arrays(reference())
    e = fe[5]
    # move a mid-side node of element 5 (on the lining's inside, its own) across the element:
    # the element folds
    mid = next(k for k in range(4, 8) if sum(e[k] in c for c in fe) == 1)
    corner = e[(mid - 4 + 2) % 4]
    pts = pts.copy()
    pts[e[mid]] = pts[corner] + 0.3 * (pts[corner] - pts[e[mid]])
    with pytest.raises(ValueError, match=r"element 5 \(8-node, group 'lining'\).*inverted element: its Jacobian "
                                         r"is negative"):
        read(write_msh(tmp_path / "t.msh", pts, fe, be), load=(0.0, 12.75))


def test_an_element_wound_the_other_way_is_turned_round(tmp_path):
    ref = reference()
    pts, fe, be = arrays(ref)
    fe = [list(mesh_io._turned(tuple(c))) if i == 3 else c for i, c in enumerate(fe)]
    m = read(write_msh(tmp_path / "t.msh", pts, fe, be), load=(0.0, 12.75))
    np.testing.assert_allclose(m.response_fk(20.0, [0.2], y=[10.0]), ref.response_fk(20.0, [0.2], y=[10.0]),
                               rtol=1e-9)


def test_degenerate_element_is_named(tmp_path):
    pts, fe, be = arrays(reference())
    fe = [list(c) for c in fe]
    fe[7][4] = fe[7][0]                         # a mid-side node on a corner
    with pytest.raises(ValueError, match=r"element 7 .*degenerate element: nodes \d+ and \d+ coincide"):
        read(write_msh(tmp_path / "t.msh", pts, fe, be), load=(0.0, 12.75))


def test_be_edges_that_do_not_match_the_fe_edges(tmp_path):
    pts, fe, be = arrays(reference())
    # a BE element whose middle node is off the FE edge it spans
    bad = [list(c) for c in be]
    i = next(j for j, c in enumerate(bad) if all(n < 120 for n in c))    # on the lining (120 FE nodes)
    extra = np.vstack([pts, 0.5 * (pts[bad[i][0]] + pts[bad[i][2]])])
    bad[i][1] = len(pts)
    with pytest.raises(ValueError, match=rf"BE element {i} \(line3, group 'soil'\).*has node {len(pts)} off the "
                                         "finite elements"):
        read(write_msh(tmp_path / "a.msh", extra, fe, bad), load=(0.0, 12.75))
    # FE nodes, but along no FE edge (the middle node of the next element)
    bad = [list(c) for c in be]
    bad[i] = [be[i][0], be[i + 1][1], be[i][2]]
    with pytest.raises(ValueError, match=rf"BE element {i} .*along no FE element edge"):
        read(write_msh(tmp_path / "b.msh", pts, fe, bad), load=(0.0, 12.75))


def test_an_unclosed_interface_and_an_fe_edge_facing_the_soil_without_be(tmp_path):
    ref = reference()
    pts, fe, be = arrays(ref)
    n_fe = ref.section.nodes.shape[0]
    interface = [j for j, c in enumerate(be) if all(n < n_fe for n in c)]
    # one BE element of the circle removed: the interface is open at its two end nodes
    gone = [c for j, c in enumerate(be) if j != interface[3]]
    with pytest.raises(ValueError, match=rf"node {be[interface[3]][0]} = \[.*\]: is an open end of the FE-BE "
                                         "interface"):
        read(write_msh(tmp_path / "t.msh", pts, fe, gone), load=(0.0, 12.75))
    # an FE element added outside the circle: the BE stays closed, its outer edges face the soil bare
    a, m, b = be[interface[0]]
    centre = np.array([0.0, 10.0])
    out = [pts[n] + 0.2 * (pts[n] - centre) / np.linalg.norm(pts[n] - centre) for n in (a, m, b)]
    k = len(pts)
    extra = np.vstack([pts, out, [0.5 * (pts[a] + out[0]), 0.5 * (pts[b] + out[2])]])
    bump = [a, b, k + 2, k, m, k + 4, k + 1, k + 3]
    with pytest.raises(ValueError, match=rf"element {len(fe)} = \[.*\]: has a boundary edge facing the soil"):
        read(write_msh(tmp_path / "u.msh", extra, fe + [bump], be), load=(0.0, 12.75))


def test_element_sizes_against_the_mesh_rule(tmp_path):
    pts, fe, be = arrays(reference())
    path = write_msh(tmp_path / "t.msh", pts, fe, be)
    # the 3 m surface elements against 6 nodes per shear wavelength (309 m/s): 309 / 3 / 34.3 Hz = 3 m
    with pytest.raises(ValueError, match=r"BE element \d+ length = 3.0: must be <= 2.06 m: 6 nodes per shear "
                                         r"wavelength \(6.18 m at 50 Hz, cs 309 m/s"):
        read(path, load=(0.0, 12.75), f_max=50.0)
    with pytest.warns(UserWarning, match=r"BE element \d+: element length = 3 m gives"):
        read(path, load=(0.0, 12.75), f_max=20.0)
