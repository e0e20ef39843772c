"""Vibration maps: the hybrid method on a grid of receivers around the track.

A map is :func:`railvib.hybrid.receiver_response` on the points of a
:class:`ReceiverGrid` (the product of an axis along the track and one across
it, both sides allowed), with the velocity histories left out (a history
costs n_fft values per receiver) and the coupling in bounded memory.  The
per-receiver results form one tidy table (:func:`map_table`, a row per
receiver, the columns of the run's ``receivers.csv``), and the figures are
contour maps over the grid with the track drawn (:func:`plot_map`).

>>> grid = receiver_grid(x=np.linspace(50, 110, 40), y=np.r_[-np.geomspace(60, 4, 20), np.geomspace(4, 60, 20)])
>>> vmap = map_response(passby, ground, grid, fmin=2, fmax=250)       # doctest: +SKIP
>>> columns = map_table(vmap, ["iso2631_1989"])                        # doctest: +SKIP
>>> plots.save_figure(plot_map(vmap, "wm"), "map_wm.png")              # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from railvib import hybrid, spectra

__all__ = ["ReceiverGrid", "VibrationMap", "receiver_grid", "map_response", "map_table", "map_values",
           "plot_map", "map_criteria", "band_of_maximum", "MAP_QUANTITIES", "MAP_CRITERIA", "TRACK_CLEARANCE"]

#: Receivers closer than this to the track centre line (|y|, m) within the
#: loaded sleepers are on the track itself (the sleepers are about 2.5 m long).
TRACK_CLEARANCE = 1.5
#: Criteria a map can judge: those that need no velocity history.
MAP_CRITERIA = ("iso2631_1989", "fta", "iso2631_wm")
#: What :func:`plot_map` draws: quantity -> (title, unit label).
MAP_QUANTITIES = {
    "overall": "overall velocity level",
    "wm": "Wm-weighted overall velocity level",
    "margin": "criterion margin",
    "band": "third-octave band velocity level",
}


def _axis(name: str, values) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {values!r}: must be a sequence of coordinates, m") from None
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name}: array of shape {a.shape}: must be a non-empty 1-D sequence of coordinates, m")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} = {a.tolist()!r}: must hold only finite coordinates, m")
    if a.size > 1 and np.any(np.diff(a) <= 0):
        raise ValueError(f"{name} = {a.tolist()!r}: must be strictly increasing, m")
    return a


@dataclass(frozen=True)
class ReceiverGrid:
    """Receivers on the ground surface at every (x, y) of two axes, m.

    ``x`` runs along the track (the sleeper positions' origin), ``y`` across it
    from the centre line (negative on the other side).  Receiver ``k`` is at
    ``(x[k % n_x], y[k // n_x])``: the values of a map reshape to
    ``(n_y, n_x)`` images (:meth:`image`).
    """

    x: np.ndarray
    y: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return (self.y.size, self.x.size)

    @property
    def points(self) -> np.ndarray:
        """(n_y n_x, 2) receiver positions, m."""
        xx, yy = np.meshgrid(self.x, self.y)
        return np.column_stack([xx.ravel(), yy.ravel()])

    def image(self, values) -> np.ndarray:
        """Per-receiver values as an (n_y, n_x) image."""
        return np.asarray(values).reshape(self.shape)


def receiver_grid(x, y) -> ReceiverGrid:
    """The receiver grid of the axes ``x`` (along the track) and ``y`` (across,
    both signs allowed), m: non-empty, finite, strictly increasing."""
    return ReceiverGrid(_axis("x", x), _axis("y", y))


def check_off_track(grid: ReceiverGrid, loaded_x: tuple[float, float], clearance: float = TRACK_CLEARANCE) -> None:
    """ValueError when a receiver is on the track: |y| < ``clearance`` with x
    within the loaded sleepers ``loaded_x = (first, last)``, m."""
    on = np.abs(grid.y) < clearance
    inside = (grid.x >= loaded_x[0] - clearance) & (grid.x <= loaded_x[1] + clearance)
    if on.any() and inside.any():
        raise ValueError(f"y = {grid.y[on].tolist()!r}: receivers within {clearance} m of the track centre line "
                         f"at x = {grid.x[inside][0]:g} .. {grid.x[inside][-1]:g} m are on the track (the loaded "
                         f"sleepers run from x = {loaded_x[0]:g} to {loaded_x[1]:g} m); keep |y| >= {clearance} m")


def _number(x: float) -> str:
    """``1e-9``, not ``1e-09``."""
    return f"{x:g}".replace("e-0", "e-").replace("e+0", "e+")


def _loaded_span(passby, speed, copies_before: int, copies_after: int) -> tuple[float, float]:
    """First and last loaded sleeper position, m, with the force copies of receiver_response."""
    xs = np.asarray(passby.sleeper_positions, dtype=float)
    if not (copies_before or copies_after):
        return float(xs.min()), float(xs.max())
    index, length = hybrid._copy_block(xs, hybrid._passby_block(passby))
    return float(xs[index][0] - copies_before * length), float(xs[index][-1] + copies_after * length)


@dataclass(frozen=True)
class VibrationMap:
    """A vibration map: the grid and the receiver response at its points
    (``response.receivers`` is ``grid.points``)."""

    grid: ReceiverGrid
    response: hybrid.ReceiverResponse


def map_response(passby, ground, grid: ReceiverGrid, *, velocity_receivers=(), **options) -> VibrationMap:
    """The receiver response at every point of ``grid`` (:func:`railvib.hybrid.receiver_response`).

    ``options`` are those of ``receiver_response`` (fmin, fmax, reference,
    speed, train_length, duration, ground_options, executor, cache, force
    copies, ground_distance_step, memory_budget, ...).  No velocity histories
    are kept unless ``velocity_receivers`` (indices into ``grid.points``) asks
    for some.  The grid is checked against the loaded sleepers before the
    ground is evaluated (:func:`check_off_track`).
    """
    if not isinstance(grid, ReceiverGrid):
        raise ValueError(f"grid = {grid!r}: must be a ReceiverGrid (railvib.maps.receiver_grid(x, y))")
    speed = options.get("speed") or getattr(passby, "speed", None)
    check_off_track(grid, _loaded_span(passby, speed, options.get("force_copies_before", 0),
                                       options.get("force_copies_after", 0)))
    response = hybrid.receiver_response(passby, ground, grid.points, velocity_receivers=velocity_receivers,
                                        **options)
    return VibrationMap(grid, response)


def _criteria(vmap: VibrationMap, criteria, passage: bool, **criteria_options) -> tuple[dict, np.ndarray, bool]:
    from railvib import run

    r = vmap.response
    criteria = list(criteria)
    needs_history = [c for c in criteria if c not in MAP_CRITERIA]
    if needs_history and (r.velocity_receivers is None or r.velocity_receivers.size != r.receivers.shape[0]):
        raise ValueError(f"criteria = {criteria!r}: {needs_history} need the velocity history of every "
                         f"receiver, which a map does not keep; a map judges {list(MAP_CRITERIA)}")
    passage = passage and r.band_levels_passage is not None
    judged = run.evaluate_criteria(r, criteria, passage=passage, **criteria_options)
    levels = r.band_levels_passage if passage and r.band_levels_passage is not None else r.band_levels
    return judged, levels, passage


def map_table(vmap: VibrationMap, criteria=("iso2631_1989",), *, passage: bool = True,
              **criteria_options) -> list:
    """The per-receiver results of a map as table columns ``(name, unit, values)``,
    one row per receiver (the columns of a run's ``receivers.csv``:
    ``railvib.io.write_csv`` writes them): receiver name, x, y, overall and
    Wm-/KB-weighted levels, band of maximum and, per criterion, its value,
    limit, margin and worst band.  ``criteria`` and ``criteria_options`` as
    :func:`railvib.run.evaluate_criteria` (criteria without a velocity history
    only); levels on the passage-time basis when ``passage`` and known.
    """
    from railvib.report import data as report_data

    r = vmap.response
    judged, levels, passage = _criteria(vmap, criteria, passage, **criteria_options)
    names = [f"x{x:g}_y{y:g}" for x, y in r.receivers]
    entries = report_data.receiver_entries(r, judged, names, levels, passage)
    return report_data._receiver_table({"receivers": entries}, f"dB re {r.reference:g} m/s")


def map_criteria(criteria) -> tuple[str, ...]:
    """The criteria of ``criteria`` a map can judge (:data:`MAP_CRITERIA`: those without a
    velocity history), in their order."""
    return tuple(c for c in criteria if c in MAP_CRITERIA)


def band_of_maximum(vmap: VibrationMap, passage: bool = True) -> float:
    """The nominal centre, Hz, of the third-octave band with the highest level anywhere on
    the grid (on the passage-time basis when ``passage`` and known)."""
    r = vmap.response
    levels = r.band_levels_passage if passage and r.band_levels_passage is not None else r.band_levels
    finite = np.where(np.isfinite(levels), levels, -np.inf)
    return float(r.bands.nominal[int(np.unravel_index(np.argmax(finite), finite.shape)[1])])


def map_values(vmap: VibrationMap, quantity: str, *, band: float | None = None,
               criterion: str = "iso2631_1989", passage: bool = True, **criteria_options) -> tuple[np.ndarray, str]:
    """An (n_y, n_x) image of ``quantity`` over the grid and its unit label.

    ``"overall"`` and ``"wm"``: overall (Wm-weighted) velocity level; ``"band"``
    the level of the third-octave band of nominal centre ``band`` Hz;
    ``"margin"`` the margin of ``criterion`` (level minus limit, dB; > 0 exceeds).
    """
    r = vmap.response
    if quantity not in MAP_QUANTITIES:
        raise ValueError(f"quantity = {quantity!r}: must be one of {list(MAP_QUANTITIES)}")
    passage = passage and r.band_levels_passage is not None
    levels = r.band_levels_passage if passage and r.band_levels_passage is not None else r.band_levels
    unit = f"dB re {_number(r.reference)} m/s"
    if quantity == "overall":
        values = spectra.energy_sum_db(levels, axis=1)
    elif quantity == "wm":
        values = r.weighted_overall_levels("wm", passage=passage)
    elif quantity == "band":
        nominal = r.bands.nominal
        if band is None or not np.any(np.isclose(nominal, band)):
            raise ValueError(f"band = {band!r}: must be a nominal band centre of the map, "
                             f"{nominal[0]:g} .. {nominal[-1]:g} Hz ({', '.join(f'{c:g}' for c in nominal)})")
        values = levels[:, int(np.argmin(np.abs(nominal - band)))]
    else:
        judged, _, _ = _criteria(vmap, [criterion], passage, **criteria_options)
        margins = judged[criterion].get("margins_db")
        if margins is None:
            raise ValueError(f"criterion = {criterion!r}: has no limit, so no margin to map")
        values, unit = np.asarray(margins, dtype=float), "dB (level - limit)"
    return vmap.grid.image(values), unit


def plot_map(vmap: VibrationMap, quantity: str = "overall", *, band: float | None = None,
             criterion: str = "iso2631_1989", passage: bool = True, gauge: float = 1.435,
             levels: int = 12, title: str | None = None, **criteria_options):
    """A contour map of ``quantity`` over the grid (:func:`map_values`), with the
    track drawn: the centre line and the two rails (``gauge`` apart, m) over
    the loaded sleepers, and the receiver points.  Axes in m, a colour bar with
    the unit.  Returns a :class:`matplotlib.figure.Figure` (no pyplot:
    :func:`railvib.plots.save_figure` writes it).
    """
    from railvib import plots

    image, unit = map_values(vmap, quantity, band=band, criterion=criterion, passage=passage,
                             **criteria_options)
    g = vmap.grid
    if g.x.size < 2 or g.y.size < 2:
        raise ValueError(f"grid: {g.x.size} x {g.y.size} points; a contour map needs at least 2 along each axis")
    fig = plots.new_figure((7.0, 5.4))
    ax = fig.add_subplot()
    finite = image[np.isfinite(image)]
    if finite.size == 0:
        raise ValueError(f"quantity = {quantity!r}: no finite values to map")
    lo, hi = float(finite.min()), float(finite.max())
    diverging = quantity == "margin" and lo < 0 < hi
    if diverging:
        m = max(-lo, hi)
        lo, hi = -m, m
    bounds = _contour_levels(lo, hi, levels)
    cmap = "RdBu_r" if quantity == "margin" else "viridis"
    filled = None
    # One contour plot per side of the track: nothing is interpolated across it.
    for rows in _sides(g.y):
        if rows.size < 2:
            continue
        filled = ax.contourf(g.x, g.y[rows], image[rows], levels=bounds, cmap=cmap, extend="neither")
        if diverging:
            ax.contour(g.x, g.y[rows], image[rows], levels=[0.0], colors="k", linewidths=1.2)
    if filled is None:
        raise ValueError(f"grid: y = {g.y.tolist()!r}: a contour map needs at least 2 values of y on one "
                         "side of the track")
    cbar = fig.colorbar(filled, ax=ax)
    cbar.set_label(f"{MAP_QUANTITIES[quantity]}, {unit}")
    xs = vmap.response.sleeper_positions
    x0, x1 = max(float(xs.min()), g.x[0]), min(float(xs.max()), g.x[-1])
    if x1 > x0:
        ax.plot([x0, x1], [0.0, 0.0], color="0.2", linestyle="--", linewidth=0.8, label="track centre line")
        for side in (-0.5, 0.5):
            ax.plot([x0, x1], [side * gauge, side * gauge], color="k", linewidth=1.5,
                    label="rails" if side < 0 else None)
    pts = g.points
    ax.plot(pts[:, 0], pts[:, 1], ".", color="0.15", markersize=2.0, alpha=0.5, label="receivers")
    ax.set_xlabel("x along the track, m")
    ax.set_ylabel("y across the track, m")
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlim(g.x[0], g.x[-1])
    ax.set_ylim(g.y[0], g.y[-1])
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncols=3, fontsize="small")
    what = MAP_QUANTITIES[quantity] + (f" at {band:g} Hz" if quantity == "band" else "") + \
        (f" ({criterion})" if quantity == "margin" else "")
    ax.set_title(title or what[0].upper() + what[1:])
    return fig


def _sides(y: np.ndarray) -> list[np.ndarray]:
    """Row indices of the grid on each side of the track (y < 0, y >= 0), or all rows when
    the grid lies on one side."""
    below, above = np.flatnonzero(y < 0.0), np.flatnonzero(y >= 0.0)
    return [rows for rows in (below, above) if rows.size]


def _contour_levels(lo: float, hi: float, n: int) -> np.ndarray:
    """About ``n`` contour intervals over [lo, hi] at round steps (1, 2, 2.5, 5 x 10^k dB)."""
    from matplotlib import ticker

    if not hi > lo:
        lo, hi = lo - 0.5, hi + 0.5
    bounds = np.asarray(ticker.MaxNLocator(n, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi), dtype=float)
    step = float(bounds[1] - bounds[0])
    return bounds[(bounds >= lo - step) & (bounds <= hi + step)]
