"""Reciprocity of an FE-BE model, shared by the FE-BE tests: a unit vertical force at the
model's FE load node against a unit vertical point load on the BE surface, and back."""

import numpy as np


def reciprocity_errors(model, y_receiver: float, f, k) -> list:
    """Per frequency of ``f`` (Hz), the relative difference per wavenumber of ``k`` (rad/m)
    between the surface's vertical response (at the BE element end node nearest
    ``y_receiver``, m) to the unit force at the load node, and the load node's vertical
    response to a unit force at that surface node.  The BE load is the traction N_a / w_a,
    so its reciprocal is the displacement averaged with the same weight, sum_b T_ab u_b /
    w_a (T_ab = int N_a N_b J of the two elements at a)."""
    ms = model.mesh
    ends = np.unique(ms.elements[:, [0, 2]])
    ends = ends[np.abs(ms.nodes[ends, 1]) < 1e-9]
    a = int(ends[np.argmin(np.abs(ms.nodes[ends, 0] - y_receiver))])
    els = [e for e in range(ms.elements.shape[0]) if a in (ms.elements[e, 0], ms.elements[e, 2])]
    outs = [("fe", model.load_node, 0.0, 0.0)]
    weights = []
    for e in els:
        tm = np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]]) * ms.element_lengths[e] / 30.0
        ka = list(ms.elements[e]).index(a)
        for kb in range(3):
            outs.append(("be", e, float([-1.0, 0.0, 1.0][kb]), 0.0))
            weights.append(tm[ka, kb])
    weights = np.array(weights) / np.sum(weights)
    f = np.asarray(f, dtype=float)
    raw, _ = model._solve(f, [np.asarray(k, dtype=float)] * f.size, outs,
                          [("fe", model.load_node, 2), ("be", a, 2)])
    out = []
    for r in raw:
        surface_from_load = np.einsum("kp,p->k", r[:, 1:, 2, 0], weights)
        load_from_surface = r[:, 0, 2, 1]
        out.append(np.abs(surface_from_load / load_from_surface - 1))
    return out
