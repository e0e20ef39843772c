"""The figures of the run report, with human labels and the basis of every level stated.

Made and saved without pyplot (:func:`railvib.plots.new_figure`,
:func:`railvib.plots.save_figure`).  :func:`figure_jobs` lists them (file name,
caption, the function that makes the figure) in the order the report shows them;
:func:`write_figures` draws them all (:mod:`railvib.report.render`: one process
per core) and returns ``(file name, caption)`` pairs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from railvib import criteria as crit
from railvib import plots, spectra
from railvib.report import content, render
from railvib.report.render import FigureJob

__all__ = ["write_figures", "figure_jobs", "FIGURE_DPI", "receiver_label", "MAX_HISTORY_PANELS"]

#: Resolution of the report's PNG figures, dots per inch.
FIGURE_DPI = 110

#: At most this many receivers get a velocity-history panel (the nearest ones first).
MAX_HISTORY_PANELS = 6

#: Averaging times of the running r.m.s. drawn over the velocity histories, s.
RUNNING_RMS_TAUS = (1.0, 0.125)


def receiver_label(name: str, x: float, y: float) -> str:
    """A receiver in words for a legend: its name and, unless the name says it, its distance."""
    compact = name.replace(" ", "")
    if f"y={y:g}" in compact:
        return f"receiver {name} from the track"
    return f"receiver {name} ({y:g} m from the track)"


def _number(x: float) -> str:
    """``1e-9``, not ``1e-09``."""
    return f"{x:g}".replace("e-0", "e-").replace("e+0", "e+")


def _finite(values) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return np.where(np.isfinite(values), values, np.nan)


def receiver_levels_figure(run, levels, basis: str):
    """Third-octave receiver levels against every chosen criterion's curve (the FTA
    limit, an overall level, as a horizontal line)."""
    r = run.response
    a = run.scenario.analysis
    ref_label = f"dB re {_number(r.reference)} m/s"
    curves = {receiver_label(n, x, y): _finite(levels[i])
              for i, (n, (x, y)) in enumerate(zip(run.built.receiver_names, r.receivers))}
    for name, c in run.criteria.items():
        if "curve_db" in c:
            curves[f"{content.criterion_title(name)} x {content._factor(a):g} ({a.iso2631_axis} axis)"] = \
                _finite(c["curve_db"])
    fig = plots.new_figure((8.0, 5.4))
    plots.band_levels(r.bands, curves, ylabel=f"r.m.s. velocity ({ref_label})", ax=fig.subplots(1, 1),
                            title=f"Receiver levels, {basis}")
    ax = fig.axes[0]
    # The criterion curves dashed, black.
    n_receivers = len(run.built.receiver_names)
    for line in ax.get_lines()[n_receivers:]:
        line.set_linestyle("--")
        line.set_color("black")
    fta = run.criteria.get("fta")
    if fta is not None and fta.get("limit") is not None:
        limit_db = float(spectra.db_amplitude(crit.vdb_to_velocity(fta["limit"]), r.reference))
        ax.axhline(limit_db, color="tab:red", ls=":", lw=1.5,
                   label=f"FTA limit {fta['limit']:g} VdB ({a.fta_category.replace('_', ' ')}, "
                         f"{a.fta_events} events): an overall level, not per band")
    # Below the axes, so that no curve hides behind it.
    ax.legend(fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=2)
    return fig


def level_distance_figure(run, levels, basis: str, passage: bool):
    """Overall levels (unweighted, Wm- and KB-weighted) against the distance from the track."""
    r = run.response
    y = r.receivers[:, 1]
    order = np.argsort(y)
    fig = plots.new_figure()
    ax = fig.subplots(1, 1)
    ax.plot(y[order], spectra.energy_sum_db(levels)[order], "o-", label="unweighted")
    for w, words in (("wm", "Wm-weighted (ISO 2631-2:2003)"), ("kb", "KB-weighted (DIN 4150-2)")):
        ax.plot(y[order], np.asarray(r.weighted_overall_levels(w, passage=passage))[order], "s--",
                label=words)
    b = r.bands
    ax.set_xlabel("distance from the track centre line (m)")
    ax.set_ylabel(f"overall r.m.s. velocity (dB re {_number(r.reference)} m/s)")
    ax.set_title(f"Overall level against distance, {b.nominal[0]:g}-{b.nominal[-1]:g} Hz, {basis}")
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize="small")
    return fig


def velocity_history_figure(run):
    """Receiver velocity histories (mm/s) with their running r.m.s. (1 s and 0.125 s)."""
    r = run.response
    shown = np.argsort(r.receivers[:, 1], kind="stable")[:MAX_HISTORY_PANELS]
    keep = r.time <= r.time[0] + r.duration
    t = r.time[keep]
    fig = plots.new_figure((8.0, 1.2 + 1.6 * shown.size))
    axes = np.atleast_1d(fig.subplots(shown.size, 1, sharex=True, squeeze=False)[:, 0])
    for ax, i in zip(axes, shown):
        vel = r.velocity[i]
        # Every sample's extremes drawn (plots.display_envelope), not every sample.
        ax.plot(*plots.display_envelope(t, vel[keep] * 1e3), color="0.6", lw=0.6, label="velocity")
        for tau, colour in zip(RUNNING_RMS_TAUS, ("tab:red", "tab:blue")):
            rms = crit.running_rms(r.time, vel, tau)[keep]
            ax.plot(*plots.display_envelope(t, rms * 1e3), color=colour, lw=1.3,
                    label=f"running r.m.s., {tau:g} s")
        x, y = r.receivers[i]
        ax.set_title(receiver_label(run.built.receiver_names[i], x, y), fontsize="medium")
        ax.set_ylabel("mm/s")
        ax.grid(True, alpha=0.4)
    axes[0].legend(fontsize="small", ncols=3, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    b = r.bands
    fig.suptitle(f"Vertical velocity at the receivers, band-limited to {b.lower[0]:.3g}-{b.upper[-1]:.3g} Hz")
    return fig


def nearest_simulated_sleeper(run) -> int:
    """Index of the simulated sleeper nearest the first receiver along the track."""
    return int(np.argmin(np.abs(run.passby.sleeper_positions - run.response.receivers[0, 0])))


def _sleeper_force(passby, k: int) -> np.ndarray:
    """``passby.sleeper_force_total[k]``, N, without forming every sleeper's."""
    return passby.rails * passby.sleeper_force[k]


def sleeper_force_time_figure(run, k: int):
    """The force of one whole sleeper on the ground against time (kN)."""
    p = run.passby
    fig = plots.new_figure()
    ax = fig.subplots(1, 1)
    ax.plot(*plots.display_envelope(p.time, _sleeper_force(p, k) / 1e3), lw=0.9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force on the ground (kN, compression positive)")
    ax.set_title(f"Sleeper at x = {p.sleeper_positions[k]:.2f} m: total force of its {p.rails} rail seats")
    ax.grid(True, alpha=0.4)
    return fig


def sleeper_force_bands(run, k: int):
    """(bands, levels dB re 1 N) of the dynamic force of sleeper ``k`` (static part
    removed, Hann window over the simulated record) in the receivers' band range."""
    from railvib import timedomain

    b = run.response.bands
    return timedomain.third_octave_levels(_sleeper_force(run.passby, k)[None, :], run.passby.sample_rate,
                                          float(b.nominal[0]), float(b.nominal[-1]))


def sleeper_force_band_figure(run, k: int):
    p = run.passby
    bands, levels = sleeper_force_bands(run, k)
    duration = p.time[-1] - p.time[0]
    return plots.band_levels(bands, {f"sleeper at x = {p.sleeper_positions[k]:.2f} m": _finite(levels[0])},
                             ylabel="r.m.s. force (dB re 1 N)",
                             title=f"Sleeper force in third-octave bands: dynamic part, r.m.s. over the "
                                   f"simulated {duration:.2f} s")


def ground_mobility_figure(run):
    """|transfer mobility| from the loaded sleeper nearest each receiver (no phase)."""
    from railvib.report.data import _nearest_sleepers

    r = run.response
    nearest = _nearest_sleepers(run)
    curves = {f"{receiver_label(n, x, y)}, from the sleeper at x = {r.sleeper_positions[k]:.2f} m":
              r.mobility[i, k]
              for i, (n, (x, y), k) in enumerate(zip(run.built.receiver_names, r.receivers, nearest))}
    grid = r.frequency if r.mobility_frequency is None else r.mobility_frequency
    return plots.frequency_response(grid, curves, quantity="vertical transfer mobility",
                                    unit="m/s/N", phase=False,
                                    title=f"Ground transfer mobility ({run.scenario.ground.model} model)")


def _ground_layers(run):
    """The layers of the scenario's ground, or None for a ground without layers."""
    from railvib import scenario as sc

    try:
        layered = sc._layered_ground(run.scenario.ground)
    except (AttributeError, TypeError, ValueError):
        return None
    return getattr(layered, "layers", None) or None


def ground_section_figure(run):
    """The layers of a layered ground: shear and compression wave speeds against depth;
    None for a ground without layers."""
    layers = _ground_layers(run)
    if layers is None:
        return None
    depth = 0.0
    finite = sum(layer.thickness for layer in layers if layer.thickness is not None)
    bottom = max(2.0 * finite, 10.0)
    fig = plots.new_figure((8.0, 3.6))
    ax = fig.subplots(1, 1)
    for i, layer in enumerate(layers):
        lower = bottom if layer.thickness is None else depth + layer.thickness
        for speed, colour, label in ((layer.cs, "tab:blue", "shear wave speed cs"),
                                     (layer.cp, "tab:orange", "compression wave speed cp")):
            ax.plot([speed, speed], [depth, lower], color=colour, lw=2, label=label if i == 0 else None)
        ax.text(layer.cs, 0.5 * (depth + lower),
                f"  rho = {layer.rho:g} kg/m³, loss factor {layer.loss_factor:g}"
                + (" (half-space)" if layer.thickness is None else ""), va="center", fontsize="small")
        ax.axhline(lower, color="0.7", lw=0.8)
        depth = lower
    ax.set_ylim(bottom, 0.0)
    ax.set_xlim(0.0, 1.15 * max(layer.cp for layer in layers))
    ax.set_xlabel("wave speed (m/s)")
    ax.set_ylabel("depth (m)")
    n_finite = sum(layer.thickness is not None for layer in layers)
    ax.set_title("Ground section: " + ("a homogeneous half-space" if n_finite == 0 else
                                       f"{n_finite} layer{'s' if n_finite > 1 else ''} over a half-space"))
    ax.legend(fontsize="small", loc="lower left")
    return fig


#: Frequency of the deformed tunnel section when the scenario names none, Hz (or analysis.fmax if lower).
TUNNEL_SECTION_FREQUENCY = 40.0


def _tunnel_jobs(run) -> list[FigureJob]:
    """The section and the deformed section of an FE-BE ground (none for other grounds), at
    ``[ground] section_frequency`` / ``section_wavenumber``."""
    from railvib.ground import febe25d, febe_plots

    model = run.built.ground
    if not isinstance(model, febe25d.Model):
        return []
    g, a = run.scenario.ground, run.scenario.analysis
    f = g.section_frequency if g.section_frequency is not None else min(TUNNEL_SECTION_FREQUENCY, a.fmax)
    k = g.section_wavenumber if g.section_wavenumber is not None else 0.0
    ys = [y for _, y in run.built.receiver_xy]
    return [
        FigureJob("tunnel_section.png",
                  "The ground's cross-section: the finite elements filled by material, the boundary elements "
                  "(the FE-BE interface and the free surface) in red, the load point (where the sleeper forces "
                  "act, at each sleeper's x) and the receivers; z downwards.",
                  lambda: febe_plots.section_figure(model, ys)),
        FigureJob("tunnel_deformed.png",
                  f"The deformed cross-section at {f:g} Hz and track wavenumber {k:g} rad/m for a unit vertical "
                  "force at the load point: in-plane displacements at the phase of the largest deformation, "
                  "magnified (each panel its own factor).",
                  lambda: febe_plots.deformed_figure(model, f, k), weight=3.0),
    ]


def tunnel_figures(run) -> list:
    """The section and the deformed section of an FE-BE ground (``(file, figure, caption)``;
    none for other grounds), at ``[ground] section_frequency`` / ``section_wavenumber``."""
    return [(job.name, job.make(), job.caption) for job in _tunnel_jobs(run)]


def figure_jobs(run, levels, basis: str, passage: bool) -> list[FigureJob]:
    """The report's figures in the order the report shows them, each as a
    :class:`railvib.report.render.FigureJob` (made when it is drawn)."""
    r = run.response
    k = nearest_simulated_sleeper(run)
    duration = run.passby.time[-1] - run.passby.time[0]
    jobs = [
        FigureJob("receiver_levels.png",
                  f"Third-octave r.m.s. vertical velocity at each receiver ({basis}, dB re "
                  f"{_number(r.reference)} m/s) against the chosen criteria.",
                  lambda: receiver_levels_figure(run, levels, basis)),
        FigureJob("level_vs_distance.png",
                  f"Overall level (the bands summed) against the distance from the track, {basis}.",
                  lambda: level_distance_figure(run, levels, basis, passage)),
        FigureJob("receiver_velocity.png",
                  "Vertical velocity at the receivers (band-limited to the analysis range) and its running "
                  "r.m.s. (exponential, 1 s as the FTA maximum r.m.s., 0.125 s as DIN 4150-2 'fast')"
                  + (f"; the {MAX_HISTORY_PANELS} nearest receivers" if r.receivers.shape[0] > MAX_HISTORY_PANELS
                     else "") + ".",
                  lambda: velocity_history_figure(run), weight=3.0),
        FigureJob("sleeper_forces.png",
                  f"Force of the sleeper nearest the first receiver on the ground (both rail seats), over the "
                  f"simulated {duration:.2f} s.",
                  lambda: sleeper_force_time_figure(run, k)),
        FigureJob("sleeper_force_bands.png",
                  "The same sleeper force in the receivers' third-octave bands: dynamic part (static load "
                  f"removed), r.m.s. over the simulated {duration:.2f} s (Hann window), dB re 1 N.",
                  lambda: sleeper_force_band_figure(run, k)),
        FigureJob("ground_mobility.png",
                  "Magnitude of the vertical transfer mobility (velocity at the receiver per unit force at the "
                  "sleeper) from the sleeper nearest each receiver.",
                  lambda: ground_mobility_figure(run)),
    ]
    tunnel = _tunnel_jobs(run)
    jobs += tunnel
    if not tunnel and _ground_layers(run) is not None:
        jobs.append(FigureJob("ground_section.png",
                              "The ground's layers: wave speeds against depth (the half-space drawn to twice the "
                              "layered depth).",
                              lambda: ground_section_figure(run)))
    return jobs


def write_figures(run, folder: Path, levels, basis: str, passage: bool, *,
                  workers: int | None = 1) -> list[tuple[str, str]]:
    """Write the report's PNG figures into ``folder``; return ``(file name, caption)``.
    ``workers``: processes drawing them (:func:`railvib.report.render.rendering`; 1:
    this process, None: one per core)."""
    jobs = figure_jobs(run, levels, basis, passage)
    with render.rendering(jobs, folder, dpi=FIGURE_DPI, workers=workers):
        pass
    return [(job.name, job.caption) for job in jobs]
