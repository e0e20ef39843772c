"""The foundation example: the CONVURT frequency-domain models as PNG + CSV + JSON.

:func:`foundation_example` is the job that ``railvib example --out DIR`` runs:
the frequency-domain models of the CONVURT / Bakerloo-line track and test
train of the thesis (ch. 3.1-3.2.1, appendix A) evaluated and written to a
small report folder.  It is split in two so that other code can reuse either
half: :func:`foundation_results` computes (no file I/O) and
:func:`write_foundation_report` writes.

Files written (all CSV files have one header line ``name [unit],...``, then
one row per frequency or band, comma separated; an empty field is a band with
no energy, i.e. a level of -inf dB):

- ``receptance.csv/.png`` - track point receptance, m/N: continuous support
  (Timoshenko), discrete supports at midspan and above a sleeper (Timoshenko),
  finite elements (Euler-Bernoulli, 48.768 m, 0.508 m elements) at midspan and
  above a sleeper; magnitude and phase.
- ``mobility.csv/.png`` - rail (discrete, midspan and above a sleeper), wheel
  (unsprung mass, eq. 3.19) and Hertz contact spring (eq. 3.22) mobilities, m/s/N.
- ``contact_force.csv`` - narrow band: contact force per unit roughness (eq.
  3.14 with r = 1 m), N/m, and the force PSD for each roughness spectrum, N^2/Hz.
- ``contact_force_bands.csv`` - third-octave bands: roughness level at the
  train speed (dB re 1 um) and contact force level (dB re 1 N) per roughness.
- ``contact_force.png`` - the three contact-force views.
- ``roughness.csv/.png`` - roughness band levels over wavelength, dB re 1 um.
- ``summary.json`` - inputs, key numbers, railvib version, file list.

The folder is written atomically: everything is built in a hidden temporary
sibling directory, which is renamed into place only when complete, so an
interrupted run leaves either the previous folder or the new one, never a
half-written one.  An existing output folder is replaced only if it is empty or
is itself a railvib report (it has a ``summary.json`` written by railvib);
anything else raises ValueError rather than deleting a user's files, unless
``force=True`` (``railvib example --force``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from railvib import _validate as v
from railvib import contact, presets, roughness, spectra, track, vehicle
from railvib.presets import CONVURT_RAIL_HEAD_RADIUS, convurt_static_wheel_load
from railvib.io import REPORT_GENERATOR, _check_target, _out_path, atomic_folder, write_csv
from railvib.io import jsonable as _jsonable

__all__ = [
    "FoundationResults",
    "ReportResult",
    "foundation_results",
    "write_foundation_report",
    "foundation_example",
    "convurt_static_wheel_load",
    "write_csv",
    "REPORT_GENERATOR",
]

#: Upper limit of the ground-borne range used for the contact force, Hz (thesis ch. 3.2.2).
FORCE_FMAX = 250.0

#: Shortest roughness wavelength kept, m (thesis ch. 3.2.1, fig. 3.32).
ROUGHNESS_MIN_WAVELENGTH = 0.04


@dataclass(frozen=True)
class FoundationResults:
    """Everything :func:`foundation_results` computes (SI units, arrays over frequency).

    Attributes
    ----------
    speed : float
        Train speed, m/s.
    track : railvib.track.Track
    wheel : railvib.vehicle.Wheel
    wheel_load : float
        Static wheel load used for the Hertz contact, N.
    hertz : railvib.contact.HertzContact
        At ``wheel_load``.
    hertz_50kn : railvib.contact.HertzContact
        The same contact at a round reference wheel load of 50 kN (a 10 t axle), to
        compare with published contact stiffnesses.
    f : ndarray (n_f,)
        Frequencies of the receptances and mobilities, Hz.
    receptances : dict {label: complex ndarray (n_f,)}
        Track point receptances, m/N.
    mobilities : dict {label: complex ndarray (n_f,)}
        Rail, wheel and contact mobilities, m/s/N.
    f_force : ndarray (n_p,)
        Frequencies of the contact force spectra, Hz.
    force_per_roughness : complex ndarray (n_p,)
        Contact force per metre of roughness (eq. 3.14, r = 1 m), N/m.
    roughness_spectra : dict {label: railvib.roughness.RoughnessSpectrum}
        Roughness spectra truncated below 4 cm.
    force_psd : dict {label: ndarray (n_p,)}
        One-sided contact force PSD per roughness spectrum, N^2/Hz.
    bands : railvib.spectra.ThirdOctaveBands
        Frequency bands of the force levels, Hz.
    roughness_band_levels : dict {label: ndarray (n_bands,)}
        Roughness level in each frequency band at ``speed``, dB re 1 um.
    force_band_levels : dict {label: ndarray (n_bands,)}
        Contact force level in each band, dB re 1 N.
    key_numbers : dict
        Derived numbers (see :func:`foundation_results`).
    """

    speed: float
    track: track.Track
    wheel: vehicle.Wheel
    wheel_load: float
    hertz: contact.HertzContact
    hertz_50kn: contact.HertzContact
    f: np.ndarray
    receptances: dict
    mobilities: dict
    f_force: np.ndarray
    force_per_roughness: np.ndarray
    roughness_spectra: dict
    force_psd: dict
    bands: spectra.ThirdOctaveBands
    roughness_band_levels: dict
    force_band_levels: dict
    key_numbers: dict


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_foundation_report` / :func:`foundation_example` return.

    Attributes
    ----------
    out_dir : pathlib.Path
        The report folder (absolute).
    files : tuple of str
        File names written in it.
    summary : dict
        The content of ``summary.json``.
    results : FoundationResults
    elapsed : float
        Wall-clock time of the whole job, s.
    """

    out_dir: Path
    files: tuple
    summary: dict
    results: FoundationResults
    elapsed: float


def _peak_frequency(f: np.ndarray, values: np.ndarray, lower: float, upper: float):
    """Frequency of the largest |values| strictly inside (lower, upper), parabolic in log f; None if
    the maximum sits on the edge of the window (no peak there) or the window is off the grid."""
    sel = np.flatnonzero((f > lower) & (f < upper))
    if sel.size < 3:
        return None
    mag = np.abs(values[sel])
    i = int(np.argmax(mag))
    if i == 0 or i == sel.size - 1:
        return None
    x = np.log(f[sel[i - 1:i + 2]])
    y = np.log(mag[i - 1:i + 2])
    denom = y[0] - 2.0 * y[1] + y[2]
    shift = 0.0 if denom == 0 else 0.5 * (y[0] - y[2]) / denom
    step = x[1] - x[0]
    return float(np.exp(x[1] + shift * step))


def _first_peak_frequency(f: np.ndarray, values: np.ndarray):
    """Frequency of the lowest local maximum of |values| (parabolic in log f); None if none."""
    mag = np.abs(values)
    inner = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1
    if inner.size == 0:
        return None
    i = int(inner[0])
    return _peak_frequency(f, values, f[i - 1] * (1 - 1e-12), f[i + 1] * (1 + 1e-12))


def _band_total(levels: np.ndarray) -> float | None:
    power = spectra.from_db_power(levels[np.isfinite(levels)], spectra.FORCE_REF)
    return float(spectra.db_power(power.sum(), spectra.FORCE_REF)) if power.size else None


def foundation_results(speed: float = 13.9, fmin: float = 1.0, fmax: float = 1000.0, *,
                       wheel_load: float | None = None, n_frequencies: int = 1000,
                       n_force_frequencies: int = 3000) -> FoundationResults:
    """Compute the foundation example of the CONVURT preset (no file I/O).

    Parameters
    ----------
    speed : float
        Train speed, m/s (> 0; thesis: 13.9 m/s).
    fmin, fmax : float
        Frequency range of the receptances and mobilities, Hz (0 < fmin < fmax).
        The contact force is evaluated in the third-octave bands whose nominal
        centres lie in [fmin, min(fmax, 250 Hz)].
    wheel_load : float, optional
        Static wheel load for the Hertz contact, N (> 0); default
        :func:`convurt_static_wheel_load` (35.2 kN, motor car).
    n_frequencies : int
        Number of log-spaced frequencies for the receptances (>= 10).
    n_force_frequencies : int
        Number of log-spaced frequencies for the force spectra (>= 100), over
        the edges of the force bands.

    Returns
    -------
    FoundationResults
        ``key_numbers`` holds: pinned-pinned frequency of the discrete (and FE)
        midspan receptance (peak near the Euler-Bernoulli rigid-support value),
        track resonances (undamped formulae and the peak of the continuous
        receptance), static receptances, Hertz contact (K_H, C_H, semi-axes,
        approach) at the wheel load and at 50 kN, the wheel/track resonance
        (peak of the force per unit roughness) and the overall force levels.

    Model choices
    -------------
    Track: :func:`railvib.presets.convurt_track` (1.016 m spacing, per rail).
    Wheel: :func:`railvib.presets.convurt_wheel` (motor car, 605 kg unsprung
    per wheel, radius 0.35 m).  Contact: Hertz, wheel radius 0.35 m on a
    0.3048 m rail head crown, steel E = 2.1e11 Pa, nu = 0.3.  Rail mobility in
    eq. 3.14: the discrete-support Timoshenko receptance at midspan (the thesis
    uses its FE receptance; the two agree below 300 Hz).  Roughness: the ISO
    3095 limit and the ORE B176 "low" spectrum, both truncated below 4 cm
    (thesis fig. 3.32), as the combined roughness at the contact.
    """
    speed = v.positive("speed", speed)
    fmin = v.positive("fmin", fmin)
    fmax = v.positive("fmax", fmax)
    if not fmax > fmin:
        raise ValueError(f"fmax = {fmax!r}: must be > fmin = {fmin!r} Hz")
    force_fmax = min(fmax, FORCE_FMAX)
    if fmin > force_fmax:
        raise ValueError(f"fmin = {fmin!r}: must be <= {FORCE_FMAX:g} Hz (the contact force is "
                         "evaluated in the ground-borne range up to 250 Hz)")
    n_frequencies = v.positive_int("n_frequencies", n_frequencies)
    n_force_frequencies = v.positive_int("n_force_frequencies", n_force_frequencies)
    if n_frequencies < 10:
        raise ValueError(f"n_frequencies = {n_frequencies!r}: must be >= 10")
    if n_force_frequencies < 100:
        raise ValueError(f"n_force_frequencies = {n_force_frequencies!r}: must be >= 100")
    if wheel_load is None:
        wheel_load = convurt_static_wheel_load()
    wheel_load = v.positive("wheel_load", wheel_load)

    trk = presets.convurt_track()
    wheel = presets.convurt_wheel()
    f = np.geomspace(fmin, fmax, n_frequencies)

    receptances = {
        "continuous_timoshenko": track.continuous_receptance(trk, f, beam="timoshenko"),
        "discrete_midspan_timoshenko": track.discrete_receptance(trk, f, "midspan", "timoshenko"),
        "discrete_sleeper_timoshenko": track.discrete_receptance(trk, f, "sleeper", "timoshenko"),
        "fe_midspan_euler_bernoulli": track.fe_receptance(trk, f, "midspan"),
        "fe_sleeper_euler_bernoulli": track.fe_receptance(trk, f, "sleeper"),
    }

    hz = contact.hertz(load=wheel_load, wheel_radius=wheel.radius,
                       rail_head_radius=CONVURT_RAIL_HEAD_RADIUS)
    hz50 = contact.hertz(load=50e3, wheel_radius=wheel.radius,
                         rail_head_radius=CONVURT_RAIL_HEAD_RADIUS)

    def rail_mobility(freq, position):
        return track.mobility(freq, track.discrete_receptance(trk, freq, position, "timoshenko"))

    mobilities = {
        "rail_midspan": rail_mobility(f, "midspan"),
        "rail_sleeper": rail_mobility(f, "sleeper"),
        "wheel": vehicle.wheel_mobility(f, wheel),
        "contact": contact.contact_mobility(f, hz.stiffness),
    }

    # Contact force on a fine grid covering the edges of the force bands.
    bands = spectra.third_octave_bands(fmin, force_fmax)
    f_force = np.geomspace(bands.lower[0], bands.upper[-1], n_force_frequencies)
    y_rail = rail_mobility(f_force, "midspan")
    y_wheel = vehicle.wheel_mobility(f_force, wheel)
    y_contact = contact.contact_mobility(f_force, hz.stiffness)
    force_unit = contact.contact_force(f_force, y_rail, y_wheel, y_contact)

    rough = {
        "iso3095_limit": roughness.iso3095_limit().truncate(
            min_wavelength=ROUGHNESS_MIN_WAVELENGTH),
        "ore_b176_low": roughness.ore_spectrum(
            "low", min_wavelength=ROUGHNESS_MIN_WAVELENGTH, max_wavelength=25.0),
    }
    force_psd, rough_levels, force_levels = {}, {}, {}
    for label, spec in rough.items():
        s_r = spec.psd_frequency(f_force, speed)
        force_psd[label] = contact.contact_force_psd(f_force, y_rail, y_wheel, y_contact, s_r)
        force_levels[label] = contact.contact_force_band_levels(
            f_force, y_rail, y_wheel, y_contact, s_r, bands)
        rough_levels[label] = spec.band_levels_frequency(speed, bands.nominal[0],
                                                         bands.nominal[-1])[1]

    f_pp_eb = trk.pinned_pinned_frequency_eb()
    key = {
        "pinned_pinned_frequency_eb_rigid_supports_hz": f_pp_eb,
        "pinned_pinned_frequency_discrete_midspan_hz": _peak_frequency(
            f, receptances["discrete_midspan_timoshenko"], 0.6 * f_pp_eb, 1.4 * f_pp_eb),
        "pinned_pinned_frequency_fe_midspan_hz": _peak_frequency(
            f, receptances["fe_midspan_euler_bernoulli"], 0.6 * f_pp_eb, 1.4 * f_pp_eb),
        "track_resonance_rail_and_sleeper_hz": track.track_resonance_frequency(
            trk, "rail_and_sleeper"),
        "track_resonance_sleeper_on_support_hz": track.track_resonance_frequency(trk, "sleeper"),
        "continuous_receptance_peak_hz": _peak_frequency(
            f, receptances["continuous_timoshenko"], 20.0, 0.6 * f_pp_eb),
        "discrete_midspan_receptance_low_peak_hz": _peak_frequency(
            f, receptances["discrete_midspan_timoshenko"], 20.0, 0.6 * f_pp_eb),
        "receptance_at_fmin_m_per_n": {k: float(abs(a[0])) for k, a in receptances.items()},
        "wheel_load_n": wheel_load,
        "hertz": _hertz_summary(hz),
        "hertz_at_50kn": _hertz_summary(hz50),
        "wheel_track_resonance_hz": _first_peak_frequency(f_force, force_unit),
        "max_force_per_roughness_n_per_m": float(np.max(np.abs(force_unit))),
        "overall_contact_force_db_re_1n": {k: _band_total(lv) for k, lv in force_levels.items()},
        "roughness_rms_m": {k: spec.rms() for k, spec in rough.items()},
    }
    return FoundationResults(
        speed=speed, track=trk, wheel=wheel, wheel_load=wheel_load, hertz=hz, hertz_50kn=hz50,
        f=f, receptances=receptances, mobilities=mobilities, f_force=f_force,
        force_per_roughness=force_unit, roughness_spectra=rough, force_psd=force_psd,
        bands=bands, roughness_band_levels=rough_levels, force_band_levels=force_levels,
        key_numbers=key,
    )


def _hertz_summary(hz: contact.HertzContact) -> dict:
    return {
        "load_n": hz.load,
        "stiffness_k_h_n_per_m": hz.stiffness,
        "c_h_n_per_m1.5": hz.c_h,
        "approach_m": hz.approach,
        "semi_axis_a_m": hz.a,
        "semi_axis_b_m": hz.b,
        "ellipse_ratio_g": hz.ellipse_ratio,
        "effective_radius_m": hz.effective_radius,
        "max_pressure_pa": hz.max_pressure,
    }


# ---------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------


#: Plot labels of the curves of :class:`FoundationResults` (the dict keys name the CSV columns).
LABELS = {
    "continuous_timoshenko": "continuous support (Timoshenko)",
    "discrete_midspan_timoshenko": "discrete supports, midspan (Timoshenko)",
    "discrete_sleeper_timoshenko": "discrete supports, above sleeper (Timoshenko)",
    "fe_midspan_euler_bernoulli": "FE 48.8 m, midspan (Euler-Bernoulli)",
    "fe_sleeper_euler_bernoulli": "FE 48.8 m, above sleeper (Euler-Bernoulli)",
    "rail_midspan": "rail, midspan (discrete supports, Timoshenko)",
    "rail_sleeper": "rail, above sleeper (discrete supports, Timoshenko)",
    "wheel": "wheel (unsprung mass {mass:g} kg)",
    "contact": "contact spring (Hertz, K_H = {k_h:.3g} N/m)",
    "iso3095_limit": "ISO 3095 limit rail roughness, >= 4 cm",
    "ore_b176_low": "ORE B176 low level, 25 m - 4 cm",
}


def _labelled(curves: dict, results: "FoundationResults | None" = None) -> dict:
    fields = {}
    if results is not None:
        fields = {"mass": results.wheel.unsprung_mass, "k_h": results.hertz.stiffness}
    return {LABELS.get(key, key).format(**fields): val for key, val in curves.items()}


def _complex_columns(prefix_values: dict, unit: str):
    cols = []
    for label, values in prefix_values.items():
        cols.append((f"{label}_magnitude", unit, np.abs(values)))
        cols.append((f"{label}_phase", "deg", np.degrees(np.angle(values))))
    return cols


def write_foundation_report(results: FoundationResults, out_dir, *,
                            started: float | None = None, force: bool = False) -> ReportResult:
    """Write the report folder of :func:`foundation_results` atomically (see the module doc).

    Parameters
    ----------
    results : FoundationResults
    out_dir : path-like
        Folder to create (or replace, if it is empty or a previous railvib report).
        Missing parent folders are created.
    started : float, optional
        ``time.perf_counter()`` at the start of the job, for the elapsed time.
    force : bool
        Replace an existing non-empty ``out_dir`` railvib did not write.

    Returns
    -------
    ReportResult
    """
    import railvib
    from railvib import plots

    t0 = time.perf_counter() if started is None else started
    if not isinstance(results, FoundationResults):
        raise ValueError(f"results = {results!r}: must be a FoundationResults")
    out = _out_path(out_dir)
    with atomic_folder(out, force=force) as tmp:
        r = results
        files = {}
        dpi = 120

        def save(fig, name, what):
            plots.save_figure(fig, tmp / name, dpi=dpi)
            files[name] = what

        title = f"CONVURT track (sleeper spacing {r.track.sleeper_spacing:g} m, one rail)"
        write_csv(tmp / "receptance.csv",
                  [("frequency", "Hz", r.f)] + _complex_columns(r.receptances, "m/N"))
        files["receptance.csv"] = "track point receptances: <curve>_magnitude (m/N), _phase (deg)"
        save(plots.receptance(r.f, _labelled(r.receptances), title=f"Track receptance - {title}"),
             "receptance.png", "track point receptances")

        write_csv(tmp / "mobility.csv",
                  [("frequency", "Hz", r.f)] + _complex_columns(r.mobilities, "m/s/N"))
        files["mobility.csv"] = ("rail, wheel and contact mobilities: <curve>_magnitude (m/s/N), "
                                 "_phase (deg)")
        save(plots.mobility(r.f, _labelled(r.mobilities, r),
                            title="Rail, wheel and contact mobilities"),
             "mobility.png", "rail, wheel and contact mobilities")

        cols = [("frequency", "Hz", r.f_force)]
        cols += _complex_columns({"force_per_roughness": r.force_per_roughness}, "N/m")
        cols += [(f"force_psd_{key}", "N^2/Hz", s_f) for key, s_f in r.force_psd.items()]
        write_csv(tmp / "contact_force.csv", cols)
        files["contact_force.csv"] = ("narrow band: contact force per unit roughness (N/m, deg) and "
                                      "force PSD for each roughness spectrum (N^2/Hz)")

        b = r.bands
        cols = [("nominal_centre", "Hz", b.nominal), ("exact_centre", "Hz", b.centre),
                ("lower_edge", "Hz", b.lower), ("upper_edge", "Hz", b.upper)]
        cols += [(f"roughness_{key}", "dB re 1 um", lv) for key, lv in r.roughness_band_levels.items()]
        cols += [(f"force_{key}", "dB re 1 N", lv) for key, lv in r.force_band_levels.items()]
        write_csv(tmp / "contact_force_bands.csv", cols)
        files["contact_force_bands.csv"] = (
            f"third-octave bands at {r.speed:g} m/s: roughness (dB re 1 um) and contact force "
            "(dB re 1 N) per roughness spectrum; empty field = no roughness in the band")
        save(plots.contact_force(
            r.f_force, {f"rail midspan + wheel {r.wheel.unsprung_mass:g} kg + Hertz spring":
                        r.force_per_roughness},
            r.f_force, _labelled(r.force_psd), r.bands, _labelled(r.force_band_levels),
            title=f"Contact force, CONVURT motor car at {r.speed:g} m/s"),
            "contact_force.png", "contact force: per unit roughness, PSD, third-octave levels")

        j_all = sorted({round(-10 * math.log10(w)) for s in r.roughness_spectra.values()
                        for w in s.wavelength})
        wl = 10.0 ** (-np.array(j_all) / 10.0)
        cols = [("nominal_wavelength", "m", spectra.nominal_frequency(wl)),
                ("exact_centre_wavelength", "m", wl),
                ("frequency_at_speed", "Hz", r.speed / wl)]
        for key, spec in r.roughness_spectra.items():
            level = np.full(wl.size, -np.inf)
            idx = np.searchsorted(j_all, np.rint(-10 * np.log10(spec.wavelength)).astype(int))
            level[idx] = spec.level
            cols.append((f"roughness_{key}", "dB re 1 um", level))
        write_csv(tmp / "roughness.csv", cols)
        files["roughness.csv"] = ("roughness third-octave band levels over wavelength, dB re 1 um "
                                  "(empty field = band not in that spectrum)")
        save(plots.roughness_bands(_labelled(r.roughness_spectra), speed=r.speed,
                                   title="Roughness spectra (truncated below 4 cm)"),
             "roughness.png", "roughness band levels over wavelength")

        files["summary.json"] = "inputs, key numbers, version"
        summary: dict[str, Any] = {
            "generator": REPORT_GENERATOR,
            "example": "foundation (CONVURT / Bakerloo line, thesis ch. 3.1-3.2.1)",
            "railvib_version": railvib.__version__,
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "inputs": {
                "speed_m_per_s": r.speed,
                "frequency_range_hz": [float(r.f[0]), float(r.f[-1])],
                "n_frequencies": int(r.f.size),
                "force_bands_nominal_hz": [float(b.nominal[0]), float(b.nominal[-1])],
                "track": r.track,
                "wheel": r.wheel,
                "wheel_load_n": r.wheel_load,
                "wheel_load_assumption": (
                    "static load of one wheel of the motor car, thesis appendix A: (tare/body "
                    "15330 kg + 2 bogies x 6690 kg) x g / 8 wheels"
                    if math.isclose(r.wheel_load, convurt_static_wheel_load())
                    else "given by the user"),
                "contact": {"wheel_radius_m": r.wheel.radius,
                            "rail_head_radius_m": CONVURT_RAIL_HEAD_RADIUS,
                            "wheel_transverse_radius_m": "inf",
                            "youngs_modulus_pa": 2.1e11, "poisson_ratio": 0.3},
                "rail_mobility_in_contact_force": "discrete supports, midspan, Timoshenko",
                "roughness": {label: {"name": s.name, "min_wavelength_m":
                                      ROUGHNESS_MIN_WAVELENGTH}
                              for label, s in r.roughness_spectra.items()},
            },
            "results": r.key_numbers,
            "files": dict(sorted(files.items())),
        }
        summary["elapsed_s"] = round(time.perf_counter() - t0, 3)
        summary = _jsonable(summary)
        with open(tmp / "summary.json", "w", encoding="utf-8") as fh:
            json.dump(summary, fh, indent=2, allow_nan=False)
            fh.write("\n")
    return ReportResult(out_dir=out, files=tuple(sorted(files)), summary=summary, results=results,
                        elapsed=time.perf_counter() - t0)


def foundation_example(out_dir, speed: float = 13.9, fmin: float = 1.0, fmax: float = 1000.0, *,
                       wheel_load: float | None = None, force: bool = False) -> ReportResult:
    """Compute the CONVURT foundation example and write its report folder.

    ``foundation_results(speed, fmin, fmax, wheel_load=...)`` followed by
    ``write_foundation_report(results, out_dir)``; see both and the module
    docstring for what is computed and written.  The output folder is checked
    before the computation so that a bad path fails fast; ``force`` replaces
    an existing non-empty folder railvib did not write.

    Returns
    -------
    ReportResult
    """
    t0 = time.perf_counter()
    _check_target(_out_path(out_dir), force=force)
    results = foundation_results(speed, fmin, fmax, wheel_load=wheel_load)
    return write_foundation_report(results, out_dir, started=t0, force=force)
