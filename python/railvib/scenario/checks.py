"""The checks of a whole scenario, from the inputs alone and before any work.

The sizes of the run (:class:`RunSize`: steps, sleepers, FFT length, frequencies), its
estimated peak memory (:func:`memory_estimate`) against what the machine has free
(:func:`available_memory`), a frequency bin of the record in every third-octave band,
the train's speed below the ground's Rayleigh-wave speed, the time step of the
time-domain integration, the receivers within the loaded sleepers, the duration on the
given track and the 2.5D BE mesh.  Each problem is recorded in a
:class:`railvib.scenario.values._Collector` under the key that causes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from railvib.scenario.build import (_bem_mesh_size, _bem_top_frequency, _build_roughness,
                                    _build_track, _build_train, _layered_ground, _tunnel_mesh_size)
from railvib.scenario.schema import AXISYMMETRIC_MODELS, GroundSpec, Scenario, _fmt
from railvib.scenario.values import _NOVALUE, _Collector

#: Bytes per stored value: float64 and complex128.
_F8, _C16 = 8, 16
#: Peak bytes per (frequency, receiver, sleeper) of the ground mobilities: the
#: complex Y and the receptance it is made from, or, when the ground is interpolated
#: from a coarser grid, the log-magnitude and phase columns and their complex
#: exponential (railvib.hybrid.ground_mobilities; measured about 60 B on soft_regular).
_GROUND_BYTES_EXACT, _GROUND_BYTES_INTERPOLATED = 2 * _C16, 4 * _C16
#: Peak bytes per sample of the synthesis of a roughness profile (positions, values,
#: harmonics and the inverse FFT; measured: 184 B on 10 km of the ORE spectrum).
_PROFILE_BYTES_PER_SAMPLE = 23 * _F8
#: Python, numpy, scipy, matplotlib and the extension loaded, before any array, bytes
#: (measured: 117 MB).
_BASE_BYTES = 120e6


@dataclass(frozen=True)
class RunSize:
    """The sizes of a scenario run that set its memory and its frequency grid.

    From the inputs alone, with the defaults of :func:`railvib.timedomain.simulate`
    and :func:`railvib.hybrid.receiver_response` (see :func:`memory_estimate`).
    """

    dt: float                    #: time step, s
    speed: float                 #: train speed, m/s
    duration: float              #: simulated time, s
    track_length: float          #: rail length, m (whole sleeper spacings)
    sleeper_spacing: float       #: m
    n_steps: int                 #: time steps
    n_sleepers: int              #: simulated sleepers
    n_track_dofs: int            #: FE dofs of the track
    n_channels: int              #: float64 channels recorded per time step (the time included)
    records_bytes: float         #: the recorded histories (railvib.timedomain estimate), bytes
    fe_track_bytes: float        #: the FE track and its time-stepping matrices (the same), bytes
    profile_samples: int         #: samples of the rail profile
    n_loaded: int                #: sleepers that load the ground (with force copies)
    loaded_extent: tuple[float, float]  #: x of the first and last loaded sleeper, m
    n_coupled: int               #: samples of the coupled force record (copies, zero padding)
    n_fft: int                   #: FFT length of the coupling
    n_receivers: int
    n_frequencies: int           #: FFT bins inside the analysis bands
    n_ground_frequencies: int    #: frequencies at which the ground is evaluated
    n_map_receivers: int = 0     #: receivers of the grid of a vibration map ([receivers.grid])

    @property
    def bin_spacing(self) -> float:
        """Frequency spacing of the force and receiver spectra, Hz."""
        return 1.0 / (self.n_fft * self.dt)


def _valid_block(s: Scenario, train, length: float, duration: float, spacing: float):
    """(first, last) sleeper index of the pass-by's valid sleepers (railvib.timedomain), or None."""
    from railvib.timedomain import DEFAULT_MARGIN, INFLUENCE_LENGTH, STARTUP_TIME

    speed = s.train.speed
    lo = max(DEFAULT_MARGIN, DEFAULT_MARGIN + train.axle_span + speed * STARTUP_TIME + INFLUENCE_LENGTH)
    hi = min(length - DEFAULT_MARGIN, DEFAULT_MARGIN + speed * duration - INFLUENCE_LENGTH)
    first, last = math.ceil(lo / spacing - 1e-9), math.floor(hi / spacing + 1e-9)
    return (first, last) if last >= first else None


def _profile_samples(s: Scenario, length: float) -> int:
    """Samples of the rail profile of railvib.timedomain.simulate: 1/8 of the shortest
    roughness wavelength (at most 5 mm), or 1/200 of a joint's dip, over the rail."""
    roughness = _build_roughness(s.roughness)
    spacings = []
    if roughness is not None:
        spacings.append(min(0.005, float(roughness.wavelength.min()) / 10.0 ** (1 / 20) / 8.0))
    elif s.track.joint is not None:
        spacings.append(min(0.005, s.track.joint.dip_length / 200.0))
    return int(length / spacings[0]) + 3 if spacings else 0


def _run_size(s: Scenario, train, track) -> RunSize:
    """The :class:`RunSize` of a validated scenario with its built train and track."""
    from railvib import spectra
    from railvib.hybrid import GROUND_EXACT_MAX_FREQUENCIES, GROUND_MAX_FREQUENCY_STEP
    from railvib.timedomain import DEFAULT_DT, _buffer_memory, _pass_by_size

    a = s.analysis
    dt = DEFAULT_DT if a.dt is None else a.dt
    spacing = track.sleeper_spacing
    pass_by = _pass_by_size(s.train.speed, train.axle_span, spacing, dt, a.duration, a.track_length)
    length, duration = pass_by.rail_length, pass_by.duration
    n_steps = max(pass_by.n_steps, 1)
    n_sleepers = int(round(length / spacing)) + 1
    # simulate's buffers: every step recorded, one rail output, rail elements of half a spacing
    buffers = _buffer_memory(train, track, length, 0.5 * spacing, n_steps, 1, 1, s.track.joint is not None)
    profile = _profile_samples(s, length)
    # The coupled record: the simulated one, or the valid block and its copies.
    n_record = n_steps + 1
    n_loaded, extent = n_sleepers, (0.0, length)
    copies = a.force_copies_before + a.force_copies_after
    if copies and s.train.speed > 0.0:
        block = _valid_block(s, train, length, duration, spacing)
        if block is not None:
            n_block = block[1] - block[0] + 1
            block_length = n_block * spacing
            delay_steps = block_length / s.train.speed / dt
            n_record += sum(math.ceil(c * delay_steps - 1e-9)
                            for c in (a.force_copies_before, a.force_copies_after))
            n_loaded = n_block * (1 + copies)
            extent = (block[0] * spacing - a.force_copies_before * block_length,
                      block[1] * spacing + a.force_copies_after * block_length)
    n_coupled = n_record
    if a.record_duration is not None and a.record_duration > n_record * dt:
        n_coupled = int(round(a.record_duration / dt))
    n_fft = 1 << math.ceil(math.log2(2 * n_coupled))
    bands = spectra.third_octave_bands(a.fmin, a.fmax)
    df = 1.0 / (n_fft * dt)
    f_lo, f_hi = float(bands.lower[0]), min(float(bands.upper[-1]), 0.5 / dt)
    n_freq = max(math.floor(f_hi / df) - math.ceil(f_lo / df) + 1, 0)
    n_ground = n_freq
    cs_min = min(layer.cs for layer in _layered_ground(s.ground).layers)
    # the farthest sleeper-receiver distance, m
    far = max(math.hypot(max(abs(r.x - extent[0]), abs(r.x - extent[1])), r.y) for r in s.receivers)
    if s.ground.model in AXISYMMETRIC_MODELS and n_freq > GROUND_EXACT_MAX_FREQUENCIES:
        step = min(GROUND_MAX_FREQUENCY_STEP, 0.2 * 0.9 * cs_min / max(far, 1e-9))
        n_ground = min(n_freq, math.ceil((f_hi - f_lo) / step) + 1)
    elif s.ground.model == "febe25d":
        step = s.ground.frequency_step
        if step is None:  # the FE-BE default (railvib.scenario.build.ground_frequency_step), load at the axis depth
            import inspect

            from railvib.scenario.build import _tunnel_preset, tunnel_frequency_step
            depth = s.ground.depth if s.ground.depth is not None or s.ground.mesh is not None else float(
                inspect.signature(_tunnel_preset(s.ground)).parameters["depth"].default)
            step = tunnel_frequency_step(0.9 * cs_min, far, depth or 0.0)
        if step > 0:
            n_ground = min(n_freq, math.ceil((f_hi - f_lo) / step) + 1)
    return RunSize(dt=dt, speed=s.train.speed, duration=duration, track_length=length,
                   sleeper_spacing=spacing, n_steps=n_steps,
                   n_sleepers=n_sleepers, n_track_dofs=buffers["n_dofs"],
                   n_channels=buffers["n_channels"] + 1, records_bytes=buffers["records"],
                   fe_track_bytes=buffers["track"], profile_samples=profile, n_loaded=n_loaded,
                   loaded_extent=extent, n_coupled=n_coupled, n_fft=n_fft,
                   n_receivers=len(s.receivers), n_frequencies=n_freq, n_ground_frequencies=n_ground,
                   n_map_receivers=0 if s.receiver_grid is None else
                   len(s.receiver_grid.x) * len(s.receiver_grid.y))


@dataclass(frozen=True)
class MemoryStage:
    """The estimated memory of one part of a run, bytes: ``held`` (arrays kept to the end
    of the run) and ``transient`` (work arrays freed within the stage), and ``what``
    (the arrays in words)."""

    name: str
    held: float
    transient: float
    what: str

    @property
    def bytes(self) -> float:
        return self.held + self.transient


def time_domain_memory(size: RunSize) -> MemoryStage:
    """The time-domain records (every channel, every step: the pass-by), the FE track and
    the rail profile."""
    n_rec = size.n_steps + 1
    records, fe = size.records_bytes, size.fe_track_bytes
    profile = size.profile_samples * _PROFILE_BYTES_PER_SAMPLE
    what = (f"records of {n_rec} time steps x {size.n_channels} channels ({records / 1e9:.3g} GB), "
            f"FE track of {size.n_track_dofs} dofs ({fe / 1e9:.3g} GB)"
            + (f", rail profile of {size.profile_samples} samples ({profile / 1e9:.3g} GB)" if profile else ""))
    return MemoryStage("time domain", records, fe + profile, what)


def coupling_memory(size: RunSize) -> MemoryStage:
    """The sleeper forces prepared for the coupling (copies, zero padding), their spectra and
    the receiver spectra and histories; transient: the FFT's zero-padded copy of its input
    (only the copied samples take memory: the padding stays untouched zero pages)."""
    n_l, n = size.n_loaded, size.n_coupled
    half = size.n_fft // 2 + 1
    padded = n_l * n * _F8
    spectra = n_l * half * _C16
    selected = n_l * size.n_frequencies * _C16
    receivers = size.n_receivers * (half * _C16 + size.n_fft * 2 * _F8)
    held = padded + spectra + selected + receivers
    what = (f"{n_l} sleeper force records of {n} samples and their spectra of {size.n_fft} points "
            f"({(held + padded) / 1e9:.3g} GB)")
    return MemoryStage("coupling", held, padded, what)


def ground_memory(size: RunSize) -> MemoryStage:
    """The ground transfer mobilities (receiver, loaded sleeper, frequency), complex; transient:
    their evaluation and, on a coarser frequency grid, the interpolation of log-magnitude
    and phase."""
    n = size.n_receivers * size.n_loaded
    held = n * size.n_frequencies * _C16
    interpolated = size.n_ground_frequencies < size.n_frequencies
    per = _GROUND_BYTES_INTERPOLATED if interpolated else _GROUND_BYTES_EXACT
    transient = n * (size.n_frequencies * (per - _C16) + size.n_ground_frequencies * _C16)
    what = (f"mobilities of {size.n_receivers} receivers x {size.n_loaded} sleepers x "
            f"{size.n_frequencies} frequencies ({(held + transient) / 1e9:.3g} GB)")
    return MemoryStage("ground", held, transient, what)


def map_memory(size: RunSize) -> MemoryStage:
    """A vibration map's velocity PSD (grid receiver, frequency), held; transient: its coupling,
    the coarse receptances of blocks of receivers within the coupling's memory budget
    (railvib.hybrid.COUPLING_MEMORY_BUDGET) and the ground's distance tables."""
    from railvib.hybrid import COUPLING_MEMORY_BUDGET

    n = size.n_map_receivers
    held = n * size.n_frequencies * _F8
    transient = min(float(COUPLING_MEMORY_BUDGET), n * size.n_loaded * size.n_ground_frequencies * _C16)
    what = (f"vibration map of {n} receivers: PSD of {size.n_frequencies} frequencies each "
            f"({held / 1e9:.3g} GB), coupling blocks ({transient / 1e9:.3g} GB)")
    return MemoryStage("map", held, transient, what)


def memory_estimate(size: RunSize) -> tuple[float, tuple[MemoryStage, ...]]:
    """Peak memory of a run, bytes, and its stages.  What a stage holds stays alive to the
    end (the pass-by through the coupling, the spectra through the ground evaluation), so
    the peak is the interpreter and libraries, everything held, and the largest work array.
    A vibration map ([receivers.grid]) is a fourth stage."""
    stages: tuple[MemoryStage, ...] = (time_domain_memory(size), coupling_memory(size), ground_memory(size))
    if size.n_map_receivers:
        stages += (map_memory(size),)
    return (_BASE_BYTES + sum(st.held for st in stages) + max(st.transient for st in stages),
            stages)


def _memory_driver(s: Scenario, size: RunSize) -> tuple[str, Any, str]:
    """The scenario key that makes a run big (its value, and what to change): the input furthest
    above a thesis pass-by (about 10 s in steps of 1e-4 s, 160 sleepers, 4 receivers)."""
    a = s.analysis
    padded = size.n_coupled > size.n_steps + 1
    copies = a.force_copies_before + a.force_copies_after
    factors = {
        "duration": size.duration / 10.0,
        "analysis.dt": 1e-4 / size.dt,
        "analysis.record_duration": size.n_coupled * size.dt / 25.0 if padded else 0.0,
        "space": size.n_sleepers / 300.0,
        "copies": (1 + copies) / 10.0,
        "receivers": size.n_receivers / 10.0,
        # a map's PSD row is a tenth of a plain receiver's ground mobilities, or less
        "receivers.grid": size.n_map_receivers / 100.0,
    }
    which = max(factors, key=factors.__getitem__)
    if which == "duration":
        if a.duration is not None:
            return "analysis.duration", a.duration, "a shorter analysis.duration"
        if a.track_length is not None and a.track_length / 160.0 > 13.9 / max(s.train.speed, 1e-300):
            return "analysis.track_length", a.track_length, ("a shorter analysis.track_length (the train "
                                                             "runs the whole track at train.speed)")
        return "train.speed", s.train.speed, ("give a short analysis.duration (by default the train runs "
                                               "the whole analysis.track_length at train.speed)")
    if which == "analysis.dt":
        return "analysis.dt", size.dt, "a larger analysis.dt (fewer time steps)"
    if which == "analysis.record_duration":
        return "analysis.record_duration", a.record_duration, "a shorter analysis.record_duration"
    if which == "copies":
        return ("analysis.force_copies_before", a.force_copies_before,
                "fewer analysis.force_copies_before / force_copies_after")
    if which == "receivers":
        return "receivers", _NOVALUE, f"fewer receivers (here {size.n_receivers})"
    if which == "receivers.grid":
        return "receivers.grid", _NOVALUE, f"fewer grid points (here {size.n_map_receivers})"
    if size.sleeper_spacing < 0.3:
        return "track.sleeper_spacing", size.sleeper_spacing, "a larger track.sleeper_spacing (fewer sleepers)"
    if a.track_length is not None:
        return "analysis.track_length", a.track_length, "a shorter analysis.track_length (fewer sleepers)"
    return ("analysis.track_length", _NOVALUE,
            f"give analysis.track_length (not given, the track is made {size.track_length / 1e3:.4g} km "
            f"long to hold the distance travelled in {size.duration:g} s) or a shorter analysis.duration")


def available_memory() -> tuple[float | None, str]:
    """Memory a run can still allocate, bytes, and where the number comes from
    (:func:`railvib._memory.available_memory_and_source`: ``MemAvailable``, lowered
    to the cgroup limit in a container; ``(None, ...)`` when the system does not tell)."""
    from railvib import _memory

    return _memory.available_memory_and_source()


def _check_memory(s: Scenario, size: RunSize, err: _Collector) -> None:
    """Refuse a run whose estimated peak memory exceeds what the machine has free."""
    from railvib import scenario  # looked up on the package, where a caller (a test) may replace it

    available, source = scenario.available_memory()
    if available is None:
        return
    total, stages = memory_estimate(size)
    if total <= available:
        return
    key, value, advice = _memory_driver(s, size)
    parts = "; ".join(f"{st.name}: {st.what}" for st in stages if st.bytes >= 0.01 * total)
    long_track = ""
    if s.analysis.track_length is None and size.track_length > 1e3 and key != "analysis.track_length":
        long_track = (f" (analysis.track_length not given: the track is made "
                      f"{size.track_length / 1e3:.4g} km long to hold the run)")
    err.add(key, value, f"the run would need about {total / 1e9:.3g} GB of memory{long_track}, more than "
            f"the {available / 1e9:.3g} GB available ({source}): {parts}; make it smaller: {advice}")


def _check_band_bins(s: Scenario, size: RunSize, err: _Collector) -> None:
    """Every third-octave band needs at least one FFT bin of the coupled record (else its level is
    -inf or an interpolation across an empty band)."""
    from railvib import spectra

    import numpy as np

    bands = spectra.third_octave_bands(s.analysis.fmin, s.analysis.fmax)
    df = size.bin_spacing
    n_bins = np.floor(bands.upper / df) - np.ceil(bands.lower / df) + 1
    empty = np.nonzero(n_bins < 1)[0]
    if empty.size == 0:
        return
    nominal = bands.nominal
    ok_from = int(empty[-1]) + 1
    record = size.n_coupled * size.dt
    width = float(np.min((bands.upper - bands.lower)[empty]))
    needed = 1.0 / (2.0 * width)  # n_fft >= 2 n samples: bins at most 1 / (2 T) apart
    first = int(empty[0])
    bands_text = ", ".join(f"{nominal[i]:g} Hz" for i in empty[:6]) + (" ..." if empty.size > 6 else "")
    if size.n_coupled > size.n_steps + 1:
        where = "analysis.record_duration"
    elif s.analysis.duration is not None:
        where = "the simulated analysis.duration"
    else:
        where = "the simulated pass-by: the train's run over the track at train.speed"
    fix = [f"set analysis.record_duration >= {math.ceil(needed * 10) / 10:g} s (zero padding "
           "refines the bins)"]
    if ok_from < bands.centre.size:
        fix.insert(0, f"raise analysis.fmin to {nominal[ok_from]:g} Hz")
    err.add("analysis.fmin", s.analysis.fmin,
            f"the third-octave band(s) {bands_text} ({bands.lower[first]:.3g}-{bands.upper[first]:.3g} Hz "
            f"the lowest) contain no frequency bin of the record: its spectra have bins "
            f"{df:.3g} Hz apart (1 / (n_fft dt), n_fft = {size.n_fft}, a {record:.4g} s record from "
            f"{where}); " + " or ".join(fix))


def _check_receivers_on_track(s: Scenario, size: RunSize, one_set: bool, err: _Collector,
                              points_path: str = "receivers") -> None:
    """A receiver beyond the loaded sleepers sees the end of a finite track, not a line.
    ``one_set``: the receivers are one ``receivers = {distances, x}`` table; else
    points at ``points_path`` (``[[receivers]]`` or ``[[receivers.points]]``)."""
    lo, hi = size.loaded_extent
    for i, r in enumerate(s.receivers):
        if lo - 1e-9 <= r.x <= hi + 1e-9:
            continue
        path = "receivers.x" if one_set else f"{points_path}[{i}].x"
        err.add(path, r.x, f"receiver {r.name!r} lies beyond the sleepers that load the ground "
                f"(x from {lo:.4g} to {hi:.4g} m along the {size.track_length:.4g} m track): it would "
                "see the end of a finite track; move it within that range or lengthen "
                "analysis.track_length (or add analysis.force_copies_before / _after)")
        if one_set:
            return


def _check_grid_on_track(grid, size: RunSize, err: _Collector) -> None:
    """The points of a receiver grid within the loaded sleepers (as the plain receivers) and
    off the track itself: |y| >= railvib.maps.TRACK_CLEARANCE alongside the loaded sleepers."""
    from railvib import maps

    lo, hi = size.loaded_extent
    outside = [x for x in grid.x if not lo - 1e-9 <= x <= hi + 1e-9]
    if outside:
        err.add("receivers.grid.x", list(grid.x), f"{_fmt(outside)} lie beyond the sleepers that load the "
                f"ground (x from {lo:.4g} to {hi:.4g} m along the {size.track_length:.4g} m track): they "
                "would see the end of a finite track; keep the grid within that range or lengthen "
                "analysis.track_length (or add analysis.force_copies_before / _after)")
        return
    clearance = maps.TRACK_CLEARANCE
    on_track = [y for y in grid.y if abs(y) < clearance]
    if on_track:
        err.add("receivers.grid.y", list(grid.y), f"{_fmt(on_track)} lie within {clearance:g} m of the "
                f"track centre line, on the track itself (the sleepers are about 2.5 m long; the ground's "
                f"point loads are singular at y = 0): keep |y| >= {clearance:g} m")


def _lowest_surface_wave_speed(spec: GroundSpec) -> tuple[float, str]:
    """The slowest Rayleigh-wave speed of the layers, m/s, and which layer.

    On a half-space it is the Rayleigh speed; on a layered ground the fundamental
    surface wave is dispersive, its phase speed running between the Rayleigh
    speeds of the top layer (short waves) and of the half-space (long waves), so
    the slowest layer's Rayleigh speed bounds the speed at which the train
    outruns the surface waves in some band.
    """
    import numpy as np

    from railvib.ground import rayleigh_speed

    layers = _layered_ground(spec).layers
    speeds = [rayleigh_speed(layer.cp, layer.cs) for layer in layers]
    i = int(np.argmin(speeds))
    which = "the half-space" if len(layers) == 1 else (
        f"layer {i}" + (" (the half-space)" if i == len(layers) - 1 else ""))
    return float(speeds[i]), which


#: Fraction of the lowest surface-wave speed from which a warning is given.
RAYLEIGH_WARNING_FRACTION = 0.7


def _check_speed_regime(s: Scenario, err: _Collector) -> None:
    """Refuse a train at or above the ground's surface-wave speed; warn when close.

    The hybrid method couples a track on rigid supports with the ground only
    through the sleeper forces: the track does not feel the ground's dynamics.
    Near and above the Rayleigh speed (the "critical speed") the track-ground
    interaction dominates (a Mach cone of surface waves, large track
    deflections) and the decoupled result would be silently wrong.
    """
    import warnings

    speed = s.train.speed
    c_r, which = _lowest_surface_wave_speed(s.ground)
    if speed >= c_r:
        err.add("train.speed", speed, f"must be below the ground's Rayleigh-wave speed {c_r:.4g} m/s "
                f"({which}, ground): at or above it the train outruns the surface waves (the "
                "critical-speed regime), where the track-ground interaction that the hybrid method "
                "leaves out dominates")
    elif speed >= RAYLEIGH_WARNING_FRACTION * c_r:
        warnings.warn(f"train.speed = {speed:g} m/s is {speed / c_r:.0%} of the ground's Rayleigh-wave "
                      f"speed {c_r:.4g} m/s ({which}): close to the critical speed the track-ground "
                      "interaction, which the hybrid method leaves out, amplifies the response; "
                      "treat the levels as a lower bound", UserWarning, stacklevel=5)


#: Time steps per period of the highest frequency the time-domain engine must follow
#: (its default ``min_steps_per_period``).
_STEPS_PER_PERIOD = 10.0


def _time_step_limit(s: Scenario, train, track) -> tuple[float, float, str]:
    """(largest dt s, the frequency Hz that sets it, which): the time-domain engine's rule of
    _STEPS_PER_PERIOD steps per period of the larger of analysis.fmax, the wheel mass on its
    linearised Hertz contact spring and the wheel modes (railvib.timedomain.simulate)."""
    import numpy as np

    from railvib.timedomain import contact_table

    table = contact_table(train.cars[0].wheelset.radius)
    c_h = float(table.c_h[0, int(np.argmin(np.abs(table.offsets)))]) * math.cos(
        float(table.contact_angle.flat[0])) ** 2.5
    loads = train.static_wheelset_loads / track.rails
    masses = np.array([ws.mass for ws in train.wheelsets]) / track.rails
    f_contact = float(np.max(np.sqrt(1.5 * c_h ** (2.0 / 3.0) * loads ** (1.0 / 3.0) / masses))) / (2 * math.pi)
    f_modes = max((m.natural_frequency for c in train.cars for m in c.wheelset.modes), default=0.0)
    candidates = [(s.analysis.fmax, "analysis.fmax"), (f_contact, "the wheel/contact resonance"),
                  (f_modes, "the highest wheel mode")]
    f, which = max(candidates)
    return 1.0 / (_STEPS_PER_PERIOD * f), f, which


def _check_run_inputs(s: Scenario, receiver_set: bool, err: _Collector,
                      points_path: str = "receivers") -> None:
    """The checks that need the whole scenario: the regime of the speed, the duration on the
    given track, the frequency bins of the record, the receivers' place, and the memory.
    ``receiver_set``: the receivers are one set of distances, else points at ``points_path``."""
    import warnings

    from railvib.timedomain import DEFAULT_MARGIN

    _check_speed_regime(s, err)
    try:
        train, track = _build_train(s.train), _build_track(s.track)
    except (ValueError, RuntimeError, NotImplementedError):
        return  # a train that cannot be built is reported by build()
    a, speed = s.analysis, s.train.speed
    if a.duration is not None and a.track_length is not None and speed > 0.0:
        # as railvib.timedomain.simulate: the rail in whole sleeper spacings
        rail = math.ceil(a.track_length / track.sleeper_spacing - 1e-9) * track.sleeper_spacing
        travel = rail - 2.0 * DEFAULT_MARGIN - train.axle_span
        if speed * a.duration > travel + 1e-9:
            err.add("analysis.duration", a.duration, f"the train would run off the "
                    f"{a.track_length:g} m track (analysis.track_length): at {speed:g} m/s it may travel "
                    f"{max(travel, 0):.4g} m ({DEFAULT_MARGIN:g} m from each rail end, "
                    f"{train.axle_span:.4g} m axle span), so at most {max(travel, 0) / speed:.4g} s; "
                    "shorten analysis.duration or lengthen analysis.track_length")
            return
    if a.track_length is not None and a.track_length < train.axle_span + 2.0 * DEFAULT_MARGIN:
        err.add("analysis.track_length", a.track_length, f"must be >= {train.axle_span + 2 * DEFAULT_MARGIN:.4g} m: "
                f"the train's axle span ({train.axle_span:.4g} m) plus {DEFAULT_MARGIN:g} m at each rail end")
        return
    if a.dt is not None:
        dt_max, f_check, which = _time_step_limit(s, train, track)
        if a.dt > dt_max * (1 + 1e-9):
            err.add("analysis.dt", a.dt, f"must be <= {dt_max:.4g} s for the time-domain integration: "
                    f"{_STEPS_PER_PERIOD:g} steps per period of {f_check:.4g} Hz ({which})")
            return
    size = _run_size(s, train, track)
    _check_memory(s, size, err)
    if err.errors:
        return
    copies = [k for k in ("force_copies_before", "force_copies_after") if getattr(a, k)]
    if copies and _valid_block(s, train, size.track_length, size.duration, size.sleeper_spacing) is None:
        err.add(f"analysis.{copies[0]}", getattr(a, copies[0]), "the pass-by has no valid sleepers to copy: "
                f"on the {size.track_length:.4g} m track every sleeper is too near a rail end or the "
                f"start of the run; lengthen analysis.track_length or set analysis.{copies[0]} = 0")
        return
    joint = s.track.joint
    if joint is not None and not 0.0 < joint.position < size.track_length:
        err.add("track.joint.position", joint.position, f"must lie on the rail, in (0, "
                f"{size.track_length:.4g}) m (the track of analysis.track_length)")
    _check_band_bins(s, size, err)
    _check_receivers_on_track(s, size, receiver_set, err, points_path)
    if s.receiver_grid is not None:
        _check_grid_on_track(s.receiver_grid, size, err)
    if speed == 0.0 and a.passage_normalisation and not err.errors:
        warnings.warn("train.speed = 0: a standing train has no passage time, so the levels are "
                      "averaged over the record T (analysis.passage_normalisation is left out)",
                      UserWarning, stacklevel=4)


def _check_bem_mesh(spec: GroundSpec, receivers, analysis, err: _Collector) -> None:
    from railvib.ground import bem25d

    f_top = _bem_top_frequency(analysis)
    element, width, cs = _bem_mesh_size(spec, receivers, f_top)
    if _check_surface_mesh(element, width, cs, f_top, receivers, analysis, err) is not None:
        bem25d.warn_if_coarse(element, cs, f_top, name="ground.element_length", stacklevel=4)


def _mesh_rule(cs: float, f_top: float, analysis) -> str:
    """The mesh rule in words, for the messages."""
    from railvib.ground import bem25d
    return (f"{bem25d.MIN_NODES_PER_WAVELENGTH:g} nodes per shortest shear wavelength ({cs / f_top:.4g} m, "
            f"thesis eq. 4.1) at {f_top:.4g} Hz, the top of the {analysis.fmax:g} Hz band (analysis.fmax)")


def _check_surface_mesh(element: float, width: float, cs: float, f_top: float, receivers, analysis,
                        err: _Collector) -> float | None:
    """The meshed free surface of a BE ground (ground.element_length, ground.width) against
    the receivers and the mesh rule at ``f_top``: the longest element allowed (m), or None
    when ground.element_length is over it (said in ``err``)."""
    from railvib.ground import bem25d
    farthest = max(abs(r.y) for r in receivers)
    if width / 2.0 <= farthest:
        err.add("ground.width", width, f"the meshed surface (-width/2 .. width/2) must contain every "
                f"receiver: > {2 * farthest:g} m (farthest receiver at y = {farthest:g} m), a few "
                "metres more for the edge elements")
    limit = bem25d.max_element_length(cs, f_top, bem25d.MIN_NODES_PER_WAVELENGTH)
    if element > limit * (1 + 1e-9):
        err.add("ground.element_length", element, f"must be <= {limit:.4g} m: {_mesh_rule(cs, f_top, analysis)}; "
                "refine it or lower analysis.fmax")
        return None
    return limit


def _check_tunnel_mesh(spec: GroundSpec, receivers, analysis, err: _Collector) -> None:
    """The meshes of an FE-BE tunnel (ground.model = 'febe25d') against the receivers and the
    mesh rule at the top of the analysis range: the surface (ground.element_length, ground.width)
    and the lining's outer surface, the FE-BE interface (ground.n_around)."""
    import inspect

    from railvib.ground import bem25d
    from railvib.scenario.build import _tunnel_preset

    f_top = _bem_top_frequency(analysis)
    if spec.mesh is not None:
        from railvib.scenario.build import _build_tunnel_mesh
        from railvib.scenario.values import _physics_error

        try:
            _build_tunnel_mesh(spec, f_max=f_top)
        except ValueError as exc:
            _physics_error("ground.mesh", exc, err)
        return
    element, width, cs = _tunnel_mesh_size(spec, receivers, f_top)
    limit = _check_surface_mesh(element, width, cs, f_top, receivers, analysis, err)
    if limit is None:
        return
    n_around = spec.n_around if spec.n_around is not None else int(
        inspect.signature(_tunnel_preset(spec)).parameters["n_around"].default)
    outer_radius = {"pip_tunnel": 3.0, "convurt_tunnel": 1.953}[str(spec.preset)]
    arc = 2.0 * math.pi * outer_radius / n_around
    if arc > limit * (1 + 1e-9):
        need = math.ceil(2.0 * math.pi * outer_radius / limit)
        err.add("ground.n_around", n_around, f"must be >= {need}: the lining's outer surface (radius "
                f"{outer_radius:g} m) is the FE-BE interface, its elements {arc:.3g} m long must be <= "
                f"{limit:.4g} m: {_mesh_rule(cs, f_top, analysis)}")
        return
    bem25d.warn_if_coarse(element, cs, f_top, name="ground.element_length", stacklevel=4)
    bem25d.warn_if_coarse(arc, cs, f_top, name=f"the lining's element length (ground.n_around = {n_around})",
                          stacklevel=4)
