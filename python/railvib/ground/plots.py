"""Figures of ground receptances and dispersion maps (thesis ch. 4 style).

Each function returns a :class:`matplotlib.figure.Figure` made by
:func:`railvib.plots.new_figure` (no pyplot: the backend is left alone and no
figure stays registered); matplotlib is imported only when a figure is made.
"""

from __future__ import annotations

import numpy as np

from railvib import _validate as v

__all__ = ["plot_receptance", "plot_dispersion_map"]


def _figure(figsize):
    from railvib import plots

    return plots.new_figure(figsize, layout=None)


def plot_receptance(f, receptance, distances, *, title: str | None = None,
                    reference: float = 1.0, ax=None):
    """Receptance magnitude vs frequency, one line per distance (0 m top ... 24 m bottom).

    Parameters
    ----------
    f : array_like (n_f,)
        Frequencies, Hz (log axis).
    receptance : array_like, complex (n_f, n_d)
        Receptances, m/N.
    distances : array_like (n_d,)
        Receiver distances, m (legend), sorted near to far for the thesis look.
    reference : float
        dB reference, m/N: the curve is ``20 log10(|H| / reference)`` dB re 1 m/N
        by default.
    ax : matplotlib Axes, optional
        Draw into this axes instead of a new figure.
    """
    freq = v.frequencies("f", f)
    h = np.asarray(receptance)
    d = v.array("distances", distances, non_negative_values=True)
    if h.shape != (freq.size, d.size):
        v._fail("receptance", f"array of shape {h.shape}",
                f"must have shape (n_f, n_d) = ({freq.size}, {d.size})")
    ref = v.positive("reference", reference)
    if ax is None:
        fig = _figure((6.4, 4.4))
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    with np.errstate(divide="ignore"):
        level = 20.0 * np.log10(np.abs(h) / ref)
    for j, dist in enumerate(d):
        ax.semilogx(freq, level[:, j], label=f"{dist:g} m")
    ax.set_xlabel("Frequency [Hz]")
    ax.set_ylabel(f"Receptance [dB re {ref:g} m/N]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    return fig


def plot_dispersion_map(f, k, response, *, curves=None, title: str | None = None,
                        dynamic_range_db: float = 60.0, ax=None):
    """Frequency-wavenumber map ``20 log10 |response|`` (thesis figs. 4.4-4.15).

    Parameters
    ----------
    f : array_like (n_f,)
        Frequencies, Hz (vertical axis).
    k : array_like (n_k,)
        Wavenumbers, rad/m (horizontal axis).
    response : array_like (n_f, n_k)
        E.g. :meth:`railvib.ground.LayeredHalfspace.dispersion_map`.
    curves : array_like (n_f, n_modes), optional
        Modal phase speeds (m/s, NaN where absent) drawn as k = 2 pi f / c.
    dynamic_range_db : float
        Colour range below the maximum of each map, dB.
    """
    freq = v.frequencies("f", f)
    kk = v.array("k", k)
    resp = np.asarray(response)
    if resp.shape != (freq.size, kk.size):
        v._fail("response", f"array of shape {resp.shape}",
                f"must have shape (n_f, n_k) = ({freq.size}, {kk.size})")
    rng = v.positive("dynamic_range_db", dynamic_range_db)
    if ax is None:
        fig = _figure((6.4, 4.8))
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    with np.errstate(divide="ignore"):
        level = 20.0 * np.log10(np.abs(resp))
    top = np.nanmax(level[np.isfinite(level)])
    mesh = ax.pcolormesh(kk, freq, level, shading="auto", vmin=top - rng, vmax=top, cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="dB re 1 m^3/N")
    if curves is not None:
        c = np.asarray(curves, dtype=float)
        if c.ndim != 2 or c.shape[0] != freq.size:
            v._fail("curves", f"array of shape {c.shape}", f"must have shape ({freq.size}, n_modes)")
        for j in range(c.shape[1]):
            ax.plot(2.0 * np.pi * freq / c[:, j], freq, "w--", lw=0.8)
        ax.set_xlim(kk.min(), kk.max())
    ax.set_xlabel("Wavenumber [rad/m]")
    ax.set_ylabel("Frequency [Hz]")
    if title:
        ax.set_title(title)
    return fig
