"""Reusable plots of frequency responses and spectra (matplotlib, no pyplot).

Every function takes numpy arrays and returns a :class:`matplotlib.figure.Figure`
built directly (not through :mod:`matplotlib.pyplot`), so nothing here touches
the global backend, opens a window or stays registered with pyplot (nothing to
close: a figure is freed with its last reference).  Save it with
:func:`save_figure` or ``fig.savefig(path)`` (PNG output uses the Agg renderer
whatever the interactive backend is), or show it in a notebook.  Every figure
of railvib (:mod:`railvib.timedomain`, :mod:`railvib.ground.plots`, the run
reports) is made by :func:`new_figure`.

Curves are passed as a mapping ``{label: values}``; the labels go into the
legend.  Frequency axes are logarithmic.  Levels in dB always say their
reference in the axis label (the ``reference_label`` arguments).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np

from railvib import spectra

__all__ = [
    "new_figure",
    "save_figure",
    "display_envelope",
    "frequency_response",
    "receptance",
    "mobility",
    "narrowband",
    "band_levels",
    "roughness_bands",
    "contact_force",
]

_FIGSIZE_TWO_PANELS = (8.0, 6.5)
_FIGSIZE_ONE_PANEL = (8.0, 4.5)


def new_figure(figsize=_FIGSIZE_ONE_PANEL, *,
               layout: Literal["constrained", "compressed", "tight"] | None = "constrained"):
    """A new :class:`matplotlib.figure.Figure` of ``figsize`` (width, height) inches,
    made without pyplot: the backend is left alone and no figure is registered."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout=layout)


def save_figure(fig, path, *, dpi: float = 110) -> None:
    """Write ``fig`` to ``path`` (format from the suffix, e.g. ``.png``) at ``dpi``
    dots per inch; the Agg renderer draws PNGs whatever the backend.

    A PNG is drawn once, its layout (constrained layout) done inside that draw:
    the same pixels as ``fig.savefig(path, dpi=dpi)``, which for a figure with a
    layout engine draws it twice (a dry run to lay it out, then the picture).
    Other formats, and savefig settings this does not reproduce (``savefig.bbox``,
    face or edge colour, transparency), go through ``fig.savefig``.
    """
    import matplotlib

    rc = matplotlib.rcParams
    plain = (rc["savefig.bbox"] is None and rc["savefig.facecolor"] == "auto"
             and rc["savefig.edgecolor"] == "auto" and not rc["savefig.transparent"])
    if not (plain and str(path).lower().endswith(".png")):
        fig.savefig(path, dpi=dpi)
        return
    from matplotlib import image
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas, figure_dpi = fig.canvas, fig.dpi
    try:
        agg = FigureCanvasAgg(fig)  # becomes fig.canvas until restored below
        fig.dpi = dpi
        agg.draw()
        image.imsave(path, agg.buffer_rgba(), format="png", origin="upper", dpi=dpi)
    finally:
        fig.dpi = figure_dpi
        fig.set_canvas(canvas)


def display_envelope(x, y, bins: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """The points of a long sampled curve ``y(x)`` that a line drawing needs: in each
    of ``bins`` consecutive blocks of samples its minimum and maximum, in the order
    they occur, and the first and last sample.

    A line through these points covers, block by block, the same range of values as
    the line through every sample, so drawn at most about ``bins / 2`` pixels wide
    it looks the same (a 22 s record at 23 kHz: 8 k points instead of 524 k, and
    the figure draws several times faster).  Curves of at most ``4 bins`` samples
    are returned unchanged.  ``x``, ``y``: 1-D arrays of one length.
    """
    x, y = np.asarray(x), np.asarray(y)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"x, y: shapes {x.shape} and {y.shape}, must be one length (n,)")
    bins = int(bins)
    if bins < 1:
        raise ValueError(f"bins = {bins}: must be >= 1")
    n = y.size
    if n <= 4 * bins:
        return x, y
    per_bin = -(-n // bins)
    bins = -(-n // per_bin)  # the last block is the only one padded (with the last sample)
    blocks = np.concatenate([y, np.full(bins * per_bin - n, y[-1])]).reshape(bins, per_bin)
    start = np.arange(bins) * per_bin
    extremes = np.sort(np.column_stack([start + np.argmin(blocks, axis=1),
                                        start + np.argmax(blocks, axis=1)]), axis=1).ravel()
    keep = np.concatenate([[0], np.minimum(extremes, n - 1), [n - 1]])
    return x[keep], y[keep]


def _curves(name: str, curves: Mapping, n: int | None, dtype=float) -> dict:
    if not isinstance(curves, Mapping) or not curves:
        raise ValueError(f"{name} = {curves!r}: must be a non-empty mapping {{label: values}}")
    out = {}
    for label, values in curves.items():
        arr = np.asarray(values, dtype=dtype)
        if arr.ndim != 1 or (n is not None and arr.size != n):
            raise ValueError(f"{name}[{label!r}]: shape {arr.shape}, must be ({n},) like the "
                             "frequency axis")
        out[str(label)] = arr
    return out


def _frequency(name: str, f) -> np.ndarray:
    f = np.asarray(f, dtype=float)
    if f.ndim != 1 or f.size < 2 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError(f"{name}: must be a 1-D array of at least 2 finite frequencies > 0, Hz")
    return f


def _plain_log_ticks(axis) -> None:
    """Label a logarithmic axis with plain numbers (4, 10, 63), not 4x10^0."""
    from matplotlib import ticker

    axis.set_major_formatter(ticker.LogFormatter(labelOnlyBase=False))
    axis.set_minor_formatter(ticker.LogFormatter(labelOnlyBase=False, minor_thresholds=(1.2, 0.4)))


def _style_frequency_axis(ax, f) -> None:
    ax.set_xscale("log")
    ax.set_xlim(f[0], f[-1])
    _plain_log_ticks(ax.xaxis)
    ax.grid(True, which="major", alpha=0.5)
    ax.grid(True, which="minor", alpha=0.15)


def frequency_response(f, curves: Mapping, *, quantity: str, unit: str,
                       title: str | None = None, phase: bool = True):
    """Magnitude (log scale) and phase of complex frequency responses.

    Parameters
    ----------
    f : array (n_f,)
        Frequencies, Hz (> 0, increasing).
    curves : mapping {label: complex array (n_f,)}
    quantity, unit : str
        Axis label, e.g. ``"Receptance"``, ``"m/N"``.
    title : str, optional
    phase : bool
        Add a phase panel (degrees) below the magnitude (default True).

    Returns
    -------
    matplotlib.figure.Figure
    """
    f = _frequency("f", f)
    curves = _curves("curves", curves, f.size, complex)
    fig = new_figure(_FIGSIZE_TWO_PANELS if phase else _FIGSIZE_ONE_PANEL)
    if phase:
        ax_mag, ax_phase = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    else:
        ax_mag, ax_phase = fig.subplots(1, 1), None
    for label, values in curves.items():
        line, = ax_mag.plot(f, np.abs(values), label=label, lw=1.3)
        if ax_phase is not None:
            ax_phase.plot(f, np.degrees(np.angle(values)), color=line.get_color(), lw=1.1)
    ax_mag.set_yscale("log")
    ax_mag.set_ylabel(f"|{quantity}| ({unit})")
    ax_mag.legend(fontsize="small")
    _style_frequency_axis(ax_mag, f)
    if title:
        ax_mag.set_title(title)
    last = ax_mag
    if ax_phase is not None:
        ax_phase.set_ylabel("Phase (deg)")
        ax_phase.set_ylim(-180, 180)
        ax_phase.set_yticks([-180, -90, 0, 90, 180])
        _style_frequency_axis(ax_phase, f)
        last = ax_phase
    last.set_xlabel("Frequency (Hz)")
    return fig


def receptance(f, curves: Mapping, title: str | None = None):
    """Receptance magnitude (m/N, log) and phase of several curves (see :func:`frequency_response`)."""
    return frequency_response(f, curves, quantity="Receptance", unit="m/N", title=title)


def mobility(f, curves: Mapping, title: str | None = None):
    """Mobility magnitude (m/s/N, log) and phase of several curves (see :func:`frequency_response`)."""
    return frequency_response(f, curves, quantity="Mobility", unit="m/s/N", title=title)


def narrowband(f, curves: Mapping, *, ylabel: str, title: str | None = None,
               db_reference: float | None = None, power: bool = True, ax=None):
    """Real narrow-band spectra against frequency (log frequency axis).

    Parameters
    ----------
    f : array (n_f,)
        Frequencies, Hz.
    curves : mapping {label: real array (n_f,)}
        Non-negative spectra (PSD, magnitude).
    ylabel : str
        Axis label with units; with ``db_reference`` it must state the reference,
        e.g. ``"Force PSD (dB re 1 N^2/Hz)"``.
    db_reference : float, optional
        Plot ``10 log10(value / ref^2)`` (``power=True``) or ``20 log10(value /
        ref)`` (``power=False``) instead of the value on a log axis.
    ax : matplotlib Axes, optional
        Draw into this axes (of a figure built by the caller) instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    f = _frequency("f", f)
    curves = _curves("curves", curves, f.size)
    fig = new_figure(_FIGSIZE_ONE_PANEL) if ax is None else ax.figure
    if ax is None:
        ax = fig.subplots(1, 1)
    for label, values in curves.items():
        if db_reference is None:
            y = np.where(values > 0, values, np.nan)
        else:
            y = (spectra.db_power(values, db_reference) if power
                 else spectra.db_amplitude(values, db_reference))
            y = np.where(np.isfinite(y), y, np.nan)
        ax.plot(f, y, label=label, lw=1.2)
    if db_reference is None:
        ax.set_yscale("log")
    ax.set_ylabel(ylabel)
    ax.set_xlabel("Frequency (Hz)")
    ax.legend(fontsize="small")
    _style_frequency_axis(ax, f)
    if title:
        ax.set_title(title)
    return fig


def _band_steps(lower: np.ndarray, upper: np.ndarray, level: np.ndarray):
    """x, y of a step curve with a flat segment over each band; gaps where level is not finite."""
    x = np.column_stack([lower, upper, upper]).ravel()
    y = np.column_stack([level, level, np.full_like(level, np.nan)]).ravel()
    # Join neighbouring finite bands with a vertical riser (contiguous bands share an edge).
    joined = np.isfinite(level[:-1]) & np.isfinite(level[1:]) & np.isclose(upper[:-1], lower[1:])
    y[2::3][:-1][joined] = level[1:][joined]
    y[2::3][-1] = np.nan
    return x, np.where(np.isfinite(y), y, np.nan)


def band_levels(bands: spectra.ThirdOctaveBands, curves: Mapping, *, ylabel: str,
                title: str | None = None, xlabel: str = "Frequency (Hz)",
                invert_x: bool = False, ax=None, nominal_ticks: bool = True):
    """Third-octave band levels as step curves (one flat step per band).

    Parameters
    ----------
    bands : railvib.spectra.ThirdOctaveBands
        Centres and edges (Hz, or cycles/m, or m: whatever ``xlabel`` says).
    curves : mapping {label: array (n_bands,)}
        Levels in dB; ``-inf`` (no energy in a band) leaves a gap.
    ylabel : str
        With the reference, e.g. ``"Contact force (dB re 1 N)"``.
    xlabel : str
    invert_x : bool
        Decreasing x axis (e.g. wavelength from long to short).
    ax : matplotlib Axes, optional
        Draw into this axes instead of a new figure.
    nominal_ticks : bool
        Label the x axis with the nominal band centres (1, 1.25, ..., 250).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(bands, spectra.ThirdOctaveBands):
        raise ValueError(f"bands = {bands!r}: must be a railvib.spectra.ThirdOctaveBands")
    lower, upper = np.asarray(bands.lower, float), np.asarray(bands.upper, float)
    curves = _curves("curves", curves, lower.size)
    fig = new_figure(_FIGSIZE_ONE_PANEL) if ax is None else ax.figure
    if ax is None:
        ax = fig.subplots(1, 1)
    for label, level in curves.items():
        x, y = _band_steps(lower, upper, level)
        ax.plot(x, y, label=label, lw=1.5)
    ax.set_xscale("log")
    ax.set_xlim((upper[-1], lower[0]) if invert_x else (lower[0], upper[-1]))
    if nominal_ticks:
        nominal = spectra.nominal_frequency(bands.centre)
        step = max(1, int(np.ceil(nominal.size / 12)))
        ticks = bands.centre[::step]
        ax.set_xticks(ticks, [f"{n:g}" for n in nominal[::step]])
        ax.set_xticks([], minor=True)
    ax.grid(True, alpha=0.4)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    return fig


def roughness_bands(spectra_by_label: Mapping, title: str | None = None,
                    speed: float | None = None):
    """Third-octave roughness levels over wavelength, dB re 1 um, long wavelengths on the left.

    Parameters
    ----------
    spectra_by_label : mapping {label: railvib.roughness.RoughnessSpectrum}
        Spectra on possibly different band sets; drawn on a common wavelength axis.
    title : str, optional
    speed : float, optional
        Train speed, m/s: adds a top axis with the frequency ``speed / wavelength``, Hz.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(spectra_by_label, Mapping) or not spectra_by_label:
        raise ValueError("spectra_by_label: must be a non-empty mapping {label: RoughnessSpectrum}")
    fig = new_figure(_FIGSIZE_ONE_PANEL)
    ax = fig.subplots(1, 1)
    longest, shortest = 0.0, np.inf
    for label, spectrum in spectra_by_label.items():
        wavelength = np.asarray(spectrum.wavelength, float)
        edge = 10.0 ** (1.0 / 20.0)
        x, y = _band_steps(wavelength * edge, wavelength / edge, np.asarray(spectrum.level, float))
        ax.plot(x, y, label=str(label), lw=1.5)
        longest = max(longest, wavelength.max() * edge)
        shortest = min(shortest, wavelength.min() / edge)
    ax.set_xscale("log")
    ax.set_xlim(longest, shortest)
    ax.grid(True, which="major", alpha=0.5)
    ax.grid(True, which="minor", alpha=0.15)
    ax.set_xlabel("Wavelength (m)")
    ax.set_ylabel("Roughness level (dB re 1 µm)")
    ax.legend(fontsize="small")
    if speed is not None:
        speed = float(speed)
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError(f"speed = {speed!r}: must be finite and > 0, m/s")

        def convert(x):
            x = np.asarray(x, dtype=float)
            with np.errstate(divide="ignore"):
                return speed / x

        top = ax.secondary_xaxis("top", functions=(convert, convert))
        top.set_xlabel(f"Frequency at {speed:g} m/s (Hz)")
    if title:
        ax.set_title(title)
    return fig


def contact_force(f_unit, force_per_roughness: Mapping, f_psd, force_psd: Mapping,
                  bands: spectra.ThirdOctaveBands, band_levels_by_label: Mapping,
                  title: str | None = None):
    """Three panels: force per unit roughness (N/m), force PSD and third-octave force levels.

    Parameters
    ----------
    f_unit : array (n_f,)
        Frequencies of ``force_per_roughness``, Hz.
    force_per_roughness : mapping {label: complex or real array (n_f,)}
        Contact force per metre of roughness (eq. 3.14 with r = 1), N/m; the
        magnitude is plotted.
    f_psd : array (n_p,)
        Frequencies of ``force_psd``, Hz.
    force_psd : mapping {label: array (n_p,)}
        One-sided contact force PSD, N^2/Hz (plotted in dB re 1 N^2/Hz).
    bands : railvib.spectra.ThirdOctaveBands
    band_levels_by_label : mapping {label: array (n_bands,)}
        Third-octave contact force levels, dB re 1 N.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure((8.0, 10.0))
    ax_unit, ax_psd, ax_band = fig.subplots(3, 1)
    narrowband(f_unit, {k: np.abs(np.asarray(v, complex)) for k, v in force_per_roughness.items()},
               ylabel="|F / r| (N/m)", ax=ax_unit,
               title="Contact force per unit roughness (eq. 3.14, r = 1 m)")
    narrowband(f_psd, force_psd, ylabel="Force PSD (dB re 1 N²/Hz)",
               db_reference=spectra.FORCE_REF, ax=ax_psd, title="Contact force PSD")
    band_levels(bands, band_levels_by_label, ylabel="Contact force (dB re 1 N)", ax=ax_band,
                title="Contact force in third-octave bands")
    if title:
        fig.suptitle(title)
    return fig
