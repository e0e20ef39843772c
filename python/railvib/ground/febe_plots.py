"""Figures of an FE-BE model (:class:`railvib.ground.febe25d.Model`): the cross-section and
its deformed shape at one frequency and track wavenumber.

Axes in m, y across the track to the right, z downwards (as the model: the plot's vertical
axis runs down the page), in the receiver frame of the model (half-space: y from the point
above the tunnel axis, z from the surface; full space: from the axis).
"""

from __future__ import annotations

import numpy as np

__all__ = ["section_figure", "deformed_figure", "element_outline"]

#: Fill colours of the FE materials, in order (then repeated).
MATERIAL_COLOURS = ("#9ecae1", "#fdae6b", "#a1d99b", "#bcbddc", "#fdd0a2", "#c7e9c0")


def element_outline(nodes: tuple) -> list[int]:
    """The nodes of a quadratic element in order round its boundary (corner, mid-side, ...)."""
    order: tuple[int, ...] = (0, 4, 1, 5, 2, 6, 3, 7) if len(nodes) == 8 else (0, 3, 1, 4, 2, 5)
    return [nodes[i] for i in order] + [nodes[0]]


def _frame(model):
    """(dy, dz) to add to mesh coordinates to get the receiver frame."""
    z0 = model.origin[1] if model.full_space else float(model.surface_depth or 0.0)
    return -model.origin[0], -z0


def _draw_section(ax, model, fe_xy, be_xy, *, fill=True, colour=None, label_materials=True, lw=0.6):
    from matplotlib.patches import Polygon

    sec, ms = model.section, model.mesh
    for e in sec.elements:
        pts = fe_xy[element_outline(e.nodes)]
        face = MATERIAL_COLOURS[e.material % len(MATERIAL_COLOURS)] if fill else "none"
        ax.add_patch(Polygon(pts, closed=True, facecolor=face, edgecolor=colour or "0.35", lw=lw))
    if label_materials and fill:
        from matplotlib.patches import Patch

        handles = []
        for i, m in enumerate(sec.materials):
            cs = np.sqrt(m.young / (2 * (1 + m.poisson)) / m.density)
            handles.append(Patch(facecolor=MATERIAL_COLOURS[i % len(MATERIAL_COLOURS)], edgecolor="0.35",
                                 label=f"FE material {i}: E {m.young:.3g} Pa, rho {m.density:.4g} kg/m³, "
                                       f"cs {cs:.4g} m/s"))
        return handles
    for el in ms.elements:
        ax.plot(*be_xy[el].T, color=colour or "tab:red", lw=1.0)
    return []


def _draw_boundary(ax, model, be_xy, colour="tab:red", label="BE boundary", lw=1.6):
    first = True
    for el in model.mesh.elements:
        ax.plot(*be_xy[el].T, color=colour, lw=lw, label=label if first else None)
        first = False


def section_figure(model, receivers_y=(), receivers_z=None, title: str | None = None):
    """The cross-section of an FE-BE model: FE elements filled by material, the BE boundary
    (the FE-BE interface and the free surface) in red, the load point and the receivers marked;
    two panels: the whole model and the FE region.  ``receivers_y`` (and ``receivers_z``,
    default the surface) in the receiver frame, m."""
    from railvib.plots import new_figure

    dy, dz = _frame(model)
    fe_xy = model.section.nodes + [dy, dz]
    be_xy = model.mesh.nodes + [dy, dz]
    load = fe_xy[model.load_node]
    ry = np.atleast_1d(np.asarray(receivers_y, dtype=float))
    rz = np.zeros_like(ry) if receivers_z is None else np.broadcast_to(np.asarray(receivers_z, float), ry.shape)
    fig = new_figure((9.0, 4.6))
    axes = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
    for i, ax in enumerate(axes):
        handles = _draw_section(ax, model, fe_xy, be_xy, label_materials=(i == 1))
        _draw_boundary(ax, model, be_xy)
        ax.plot(*load, marker="v", color="k", ms=8, ls="none", label="load point (unit vertical force)")
        if ry.size and i == 0:
            ax.plot(ry, rz, marker="^", color="tab:green", ms=7, ls="none", label="receivers")
        ax.set_aspect("equal")
        ax.set_xlabel("y across the track (m)")
        ax.set_ylabel("z downwards (m)")
        ax.grid(True, lw=0.3, alpha=0.5)
    lo, hi = fe_xy.min(axis=0), fe_xy.max(axis=0)
    pad = 0.15 * max(hi - lo)
    axes[1].set_xlim(lo[0] - pad, hi[0] + pad)
    axes[1].set_ylim(hi[1] + pad, lo[1] - pad)
    allxy = np.vstack([fe_xy, be_xy] + ([np.column_stack([ry, rz])] if ry.size else []))
    lo, hi = allxy.min(axis=0), allxy.max(axis=0)
    pad = 0.05 * max(hi - lo)
    axes[0].set_xlim(lo[0] - pad, hi[0] + pad)
    axes[0].set_ylim(hi[1] + 3 * pad, lo[1] - 3 * pad)
    axes[0].set_title("the model")
    axes[1].set_title("the finite elements")
    h0, l0 = axes[0].get_legend_handles_labels()
    fig.legend(h0 + handles, l0 + [h.get_label() for h in handles], loc="lower center", ncols=2,
               fontsize="small", bbox_to_anchor=(0.5, -0.02))
    fig.get_layout_engine().set(rect=(0, 0.15, 1, 0.82))
    if title:
        fig.suptitle(title)
    return fig


def _real_shape(u: np.ndarray) -> np.ndarray:
    """The real displacement pattern of the complex amplitudes ``u`` at the phase where it is largest."""
    phase = 0.5 * np.angle(np.sum(u * u))
    return np.real(u * np.exp(-1j * phase))


def deformed_figure(model, f: float, k: float = 0.0, title: str | None = None):
    """The deformed cross-section at frequency ``f`` (Hz) and track wavenumber ``k`` (rad/m) for the
    unit load at the load point: in-plane displacements (y, z) at the phase of the largest
    deformation, magnified; the FE region and the BE boundary in two panels, each with its own
    magnification (with a free surface, the second panel shows the surface's displacement only,
    the structure undeformed: it moves far more)."""
    from railvib.plots import new_figure

    u_fe, u_be = model.deformed_shape(f, k)
    dy, dz = _frame(model)
    fe_xy = model.section.nodes + [dy, dz]
    be_xy = model.mesh.nodes + [dy, dz]
    both = _real_shape(np.vstack([u_fe, u_be])[:, 1:])
    d_fe, d_be = both[:len(u_fe)], both[len(u_fe):]
    fig = new_figure((9.0, 4.4))
    axes = fig.subplots(1, 2, width_ratios=(1.0, 1.6))
    size_fe = float(np.max(np.ptp(fe_xy, axis=0)))
    size_be = float(np.max(np.ptp(be_xy, axis=0)))
    shared = np.zeros(be_xy.shape[0], bool)
    shared[[b for _, b in model.interface]] = True
    free = ~shared[model.mesh.elements].any(axis=1)        # BE elements off the interface: the surface
    for i, (ax, size) in enumerate(((axes[0], size_fe), (axes[1], size_be))):
        surface_panel = i == 1 and free.any()
        d_max = np.abs(d_fe).max() if i == 0 else np.abs(d_be[~shared] if surface_panel else d_be).max()
        scale = 0.08 * size / max(d_max, 1e-300)
        name = ("the finite elements" if i == 0 else "the free surface" if surface_panel
                else "the boundary elements")
        _draw_section(ax, model, fe_xy, be_xy, fill=False, colour="0.75", label_materials=False, lw=0.5)
        _draw_boundary(ax, model, be_xy, colour="0.75", label="undeformed", lw=0.8)
        if surface_panel:  # the structure moves far more than the surface: drawn undeformed here
            for el in model.mesh.elements[free]:
                ax.plot(*(be_xy + scale * d_be)[el].T, color="tab:red", lw=1.6)
            ax.plot([], [], color="tab:red", lw=1.6, label="deformed BE boundary")
        else:
            _draw_section(ax, model, fe_xy + scale * d_fe, be_xy + scale * d_be, fill=True,
                          label_materials=False)
            _draw_boundary(ax, model, be_xy + scale * d_be, colour="tab:red", label="deformed BE boundary")
        ax.plot(*fe_xy[model.load_node], marker="v", color="k", ms=7, ls="none", label="load point")
        ax.set_aspect("equal")
        ax.set_xlabel("y across the track (m)")
        ax.set_ylabel("z downwards (m)")
        ax.set_title(f"{name}, displacements x {scale:.3g}", fontsize="medium")
        ax.grid(True, lw=0.3, alpha=0.5)
    lo, hi = fe_xy.min(axis=0), fe_xy.max(axis=0)
    pad = 0.2 * size_fe
    axes[0].set_xlim(lo[0] - pad, hi[0] + pad)
    axes[0].set_ylim(hi[1] + pad, lo[1] - pad)
    lo, hi = be_xy.min(axis=0), be_xy.max(axis=0)
    pad = 0.12 * size_be
    axes[1].set_xlim(lo[0] - pad, hi[0] + pad)
    axes[1].set_ylim(hi[1] + pad, lo[1] - pad)
    h, lab = axes[1].get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncols=3, fontsize="small", bbox_to_anchor=(0.5, -0.01))
    fig.get_layout_engine().set(rect=(0, 0.08, 1, 0.92))
    fig.suptitle(title or f"Deformed section at f = {f:g} Hz, k = {k:g} rad/m (unit load at the load point)")
    return fig
