"""Time-domain train/track interaction: pass-by contact and sleeper forces (thesis ch. 2.1, 3.2).

A vertical-plane train (:class:`railvib.vehicle.Train`) runs at constant speed
over the finite-element track of :func:`railvib.track.fe_receptance` (Euler-
Bernoulli rail elements, sleepers as lumped masses, pad and support springs to
rigid ground, or to a flexible invert beam on its foundation when
``Track.invert`` is given), optionally with a bolted rail joint.  The wheels touch the rail
through nonlinear Hertz springs; the stepping loop runs in the Rust core
(``railvib._core.TimeDomainSimulation``) with the GIL released.

Model and conventions
---------------------
- **One rail.**  The vertical models compute one rail (``Track.rails`` = 2:
  each car is given half its masses, inertias and suspension constants, so each
  wheel carries half its wheelset's load; ``rails`` = 1: the whole car).
  ``PassBy.contact_force`` is per wheel and ``PassBy.sleeper_force`` per rail
  seat (the force in the support spring under one rail, compressive positive);
  for the force a whole sleeper puts into the ground multiply by
  ``Track.rails`` (:attr:`PassBy.sleeper_force_total`, both rails assumed
  equal, as in a vertical model).
- **Wheels.**  Each wheelset is a rigid bounce mass; the flexible modes of
  ``Wheelset.modes`` (modal data at one wheel's contact point, not split per
  rail) add one modal dof q_n per mode and wheel (mass m_n, stiffness
  m_n omega_n^2, damping 2 zeta_n m_n omega_n), the contact point moving by
  ``z_wheel + sum phi_n q_n`` (the receptance of
  :func:`railvib.vehicle.wheel_mobility`, eq. 3.18, on top of the suspension).
  ``Wheelset.spring_stiffness`` (mass-spring wheel) is not modelled here.
- **Supports.**  ``PassBy.sleeper_force`` is the force in the support spring,
  ``k (w_sleeper - w_base) + c (v_sleeper - v_base)``, the base being rigid
  ground or the invert node under the sleeper.
- **Contact.**  ``F = C_H' delta^1.5 (1 + alpha d(delta)/dt)`` for ``delta > 0``,
  zero otherwise (loss of contact is allowed); ``C_H' = C_H cos(angle)^2.5``
  with C_H, the rolling radius and the contact angle looked up (bilinearly) in
  a :class:`ContactTable` against the lateral offset (0 on straight track) and
  the position along the track.  The damping coefficient ``alpha`` (s/m,
  Hunt-Crossley form, so the damping force vanishes with the penetration) is set
  per wheel from ``contact_damping_ratio``: ``alpha = 2 zeta sqrt(K_H m_w) / F_0``
  with the linearised static contact stiffness K_H and the wheel mass m_w.
- **Penetration.**  ``delta = z_wheel - w_rail(x) - r_rail(x) - r_wheel(s)``:
  downward wheel displacement minus the rail displacement under the wheel
  (beam shape functions) minus the rail and wheel profiles, which follow
  :mod:`railvib.roughness` (positive **downwards**, a dip of the running
  surface; the joint dip adds to the rail profile).  A dip therefore opens the
  contact.  (:func:`railvib.contact.contact_force` uses the opposite sign for
  its roughness amplitude; spectra are unaffected.)
- **Damping.**  Time-domain integration needs viscous damping: every loss
  factor eta of the track becomes a dashpot ``eta k / omega_ref`` (stiffness
  proportional for the rail) at ``damping_reference_frequency`` (default 63 Hz,
  the logarithmic middle of 20-200 Hz), exactly as
  ``fe_receptance(..., damping="viscous", reference_frequency=...)``.
- **Integration.**  Newmark average acceleration (beta = 1/4, gamma = 1/2, no
  numerical damping; configurable) with Newton iteration on the contact and
  bump-stop forces each step (tolerance ``newton_tolerance`` times the largest
  static wheel load; failure raises :class:`railvib.ConvergenceError` naming the
  time and wheel).  The start is static equilibrium under gravity; the rail's
  own weight is not applied.
- **Validity.**  The sleeper forces are unaffected by the rail ends and the
  start only away from both: :attr:`PassBy.valid_sleepers` marks the sleepers
  at least ``margin`` from each rail end that every wheel reaches after the
  start-up time (0.3 s) plus 5 m and leaves at least 5 m behind before the end.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from railvib import _memory
from railvib import _validate as v
from railvib._progress import ProgressLine
from railvib import spectra
from railvib.contact import hertz, hertz_curvature_ratio
from railvib.roughness import RailJoint, RoughnessSpectrum
from railvib.track import Track, _fe_params
from railvib.vehicle import Train

__all__ = [
    "ContactTable", "JointClamp", "PassBy", "contact_table", "simulate", "estimate_simulation_memory",
    "force_psd", "third_octave_levels",
    "plot_time_histories", "plot_spectra", "plot_third_octave",
    "DEFAULT_DT", "DEFAULT_MARGIN",
]

#: Default time step, s (thesis ch. 3.2).
DEFAULT_DT = 1e-4
#: Default distance kept between every wheel and the rail ends, m.
DEFAULT_MARGIN = 10.0
#: Start-up time after which the sleeper forces are considered settled, s.
STARTUP_TIME = 0.3
#: Distance over which a wheel load influences a sleeper force, m.
INFLUENCE_LENGTH = 5.0


# ---------------------------------------------------------------------------
# Contact table
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ContactTable:
    """Wheel/rail contact parameters against lateral offset and track position.

    Parameters
    ----------
    offsets : array (n_y,)
        Lateral wheel/rail offsets, m, strictly increasing (one value is fine).
    positions : array (n_x,)
        Positions along the track, m, strictly increasing (one value: the same
        everywhere).
    c_h : array (n_x, n_y)
        Hertz constant of ``F = C_H delta^1.5`` along the contact normal, N/m^1.5.
    rolling_radius : array (n_x, n_y)
        Rolling radius, m (sets the wheel's rotation angle, hence where its
        roughness is read).
    contact_angle : array (n_x, n_y)
        Contact angle, rad (|angle| < 1.4).

    The engine looks the table up bilinearly at every step (clamped at the
    table's ends).
    """

    offsets: np.ndarray
    positions: np.ndarray
    c_h: np.ndarray
    rolling_radius: np.ndarray
    contact_angle: np.ndarray

    def __post_init__(self) -> None:
        off = v.array("offsets", self.offsets)
        pos = v.array("positions", self.positions)
        for name, grid in (("offsets", off), ("positions", pos)):
            if grid.size > 1 and np.any(np.diff(grid) <= 0):
                raise ValueError(f"{name} = {grid!r}: must be strictly increasing")
        shape = (pos.size, off.size)
        object.__setattr__(self, "offsets", off)
        object.__setattr__(self, "positions", pos)
        for name, kw in (("c_h", dict(positive_values=True)),
                         ("rolling_radius", dict(positive_values=True)),
                         ("contact_angle", {})):
            arr = np.broadcast_to(v.array(name, getattr(self, name), ndim=None, **kw), shape).copy()
            object.__setattr__(self, name, arr)
        if np.any(np.abs(self.contact_angle) >= 1.4):
            raise ValueError(f"contact_angle = {self.contact_angle!r}: must satisfy |angle| < 1.4 rad")

    def _core(self) -> dict:
        return {
            "offsets": np.ascontiguousarray(self.offsets, dtype=float),
            "positions": np.ascontiguousarray(self.positions, dtype=float),
            "c_h": np.ascontiguousarray(self.c_h, dtype=float).ravel(),
            "rolling_radius": np.ascontiguousarray(self.rolling_radius, dtype=float).ravel(),
            "contact_angle": np.ascontiguousarray(self.contact_angle, dtype=float).ravel(),
        }


#: Ellipse ratio g = a / b of the thesis' contact (ch. 3.2.1).
THESIS_ELLIPSE_RATIO = 2.0


def contact_table(wheel_radius: float = 0.35, rail_head_radius: float | None = None,
                  youngs_modulus: float = 2.1e11, poisson_ratio: float = 0.3,
                  contact_angle: float = 0.0) -> ContactTable:
    """Contact table of a wheel tread on a rail head on straight track (offset 0).

    C_H from :func:`railvib.contact.hertz` (it does not depend on the load).
    ``rail_head_radius`` default: the transverse radius that gives the
    ellipse ratio g = 2 the thesis uses (ch. 3.2.1) with a straight rail and a
    cylindrical tread, ``R_w / (B/A)`` = 0.35 m / 3.1 = 0.113 m for R_w = 0.35 m.
    """
    wheel_radius = v.positive("wheel_radius", wheel_radius)
    if rail_head_radius is None:
        rail_head_radius = wheel_radius / float(hertz_curvature_ratio(THESIS_ELLIPSE_RATIO))
    h = hertz(1.0e4, wheel_radius, rail_head_radius, youngs_modulus=youngs_modulus,
              poisson_ratio=poisson_ratio)
    one = np.ones((1, 1))
    return ContactTable(offsets=np.zeros(1), positions=np.zeros(1), c_h=h.c_h * one,
                        rolling_radius=wheel_radius * one, contact_angle=contact_angle * one)


# ---------------------------------------------------------------------------
# Rail joint structure
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class JointClamp:
    """Structure of a bolted rail joint (thesis 3.1.4, table 3.2).

    Parameters
    ----------
    area : float
        Cross-section area of the clamp (both fishplates), m^2 (thesis 3.848e-3).
    second_moment_of_area : float
        For vertical bending, m^4 (thesis I_2 = 2.252e-6).
    youngs_modulus, density : float
        Steel like the rail (the thesis assumes the rail's material).
    length : float
        Clamp length, m (assumed 0.6 m; the model rounds the half-length to a
        whole number of rail elements, at least one).
    bolt_stiffness : float
        Stiffness of each of the four bolt springs, N/m (assumed 1e9 N/m: the
        thesis tunes them without giving a value).
    """

    area: float = 3.848e-3
    second_moment_of_area: float = 2.252e-6
    youngs_modulus: float = 2.06e11
    density: float = 7800.0
    length: float = 0.6
    bolt_stiffness: float = 1.0e9

    def __post_init__(self) -> None:
        for name in ("area", "second_moment_of_area", "youngs_modulus", "density", "length",
                     "bolt_stiffness"):
            v.positive(f"clamp.{name}", getattr(self, name))


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------

_ARRAYS = ("time", "contact_force", "sleeper_force", "sleeper_positions", "static_wheel_loads",
           "wheel_start", "rail_output_x", "rail_displacement", "rail_velocity",
           "vehicle_acceleration", "vehicle_displacement", "penetration", "bump_stop_force",
           "valid_sleepers", "newton_iterations")


@dataclass(eq=False)
class PassBy:
    """Result of :func:`simulate`.  Histories have time on the last axis.

    Attributes
    ----------
    time : (n_t,) s
    contact_force : (n_wheels, n_t) N, per wheel, compression positive.
    sleeper_force : (n_sleepers, n_t) N, force in the support spring under one
        rail seat (to the ground), compression positive.
    sleeper_positions : (n_sleepers,) m along the track.
    static_wheel_loads : (n_wheels,) N per wheel (from the vehicle statics).
    wheel_start : (n_wheels,) m, wheel positions at t = 0 (see :attr:`wheel_positions`).
    rail_output_x : (n_out,) m; rail_displacement, rail_velocity : (n_out, n_t) m, m/s.
    vehicle_acceleration, vehicle_displacement : (n_vehicle_dofs, n_t), m/s^2 / m
        (rad/s^2, rad for pitch), dofs named by :attr:`vehicle_dof_names`.
    penetration : (n_wheels, n_t) m, the Hertz approach (negative: no contact).
    bump_stop_force : (n_bump_stops, n_t) N.
    valid_sleepers : (n_sleepers,) bool, see the module doc.
    newton_iterations : (n_t,) Newton iterations of each recorded step.
    speed : m/s; rails : int; metadata : dict (inputs, version).
    """

    time: np.ndarray
    contact_force: np.ndarray
    sleeper_force: np.ndarray
    sleeper_positions: np.ndarray
    static_wheel_loads: np.ndarray
    wheel_start: np.ndarray
    rail_output_x: np.ndarray
    rail_displacement: np.ndarray
    rail_velocity: np.ndarray
    vehicle_acceleration: np.ndarray
    vehicle_displacement: np.ndarray
    penetration: np.ndarray
    bump_stop_force: np.ndarray
    valid_sleepers: np.ndarray
    newton_iterations: np.ndarray
    speed: float
    rails: int
    metadata: dict = field(default_factory=dict)

    @property
    def n_wheels(self) -> int:
        return self.contact_force.shape[0]

    @property
    def sample_rate(self) -> float:
        """Recorded samples per second, Hz."""
        return 1.0 / (self.time[1] - self.time[0]) if self.time.size > 1 else math.inf

    @property
    def wheel_positions(self) -> np.ndarray:
        """(n_wheels, n_t) m: wheel x along the track at each recorded time."""
        return self.wheel_start[:, None] + self.speed * self.time[None, :]

    @property
    def sleeper_force_total(self) -> np.ndarray:
        """(n_sleepers, n_t) N: force of a whole sleeper on the ground, ``rails`` rail seats."""
        return self.rails * self.sleeper_force

    @property
    def vehicle_dof_names(self) -> list[str]:
        """Names of the vehicle dofs: 10 per car, then the wheel modal dofs, if any
        (``car{c}.wheelset{w}.mode{n}``, the modal coordinate q_n, m)."""
        names = []
        n_cars = len(self.metadata.get("train", [])) or self.vehicle_acceleration.shape[0] // 10
        for c in range(n_cars):
            names += [f"car{c}.body.z", f"car{c}.body.pitch", f"car{c}.bogie0.z",
                      f"car{c}.bogie0.pitch", f"car{c}.bogie1.z", f"car{c}.bogie1.pitch"]
            names += [f"car{c}.wheelset{w}.z" for w in range(4)]
        for c, n_modes in enumerate(self.metadata.get("wheel_modes_per_car", [])):
            names += [f"car{c}.wheelset{w}.mode{n}" for w in range(4) for n in range(n_modes)]
        return names

    def save(self, path) -> None:
        """Save losslessly to a ``.npz`` file (arrays + JSON metadata).

        Not compressed: zlib saves 8 % of the thesis pass-by's 125 MB and takes
        ten times as long (4.6 against 0.44 s).
        """
        arrays: dict[str, Any] = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        meta = dict(self.metadata, speed=self.speed, rails=self.rails)
        np.savez(path, **arrays, metadata=np.array(json.dumps(meta)))

    @classmethod
    def load(cls, path) -> "PassBy":
        """Load a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["metadata"]))
            arrays = {name: data[name] for name in _ARRAYS}
        speed = meta.pop("speed")
        rails = meta.pop("rails")
        return cls(**arrays, speed=float(speed), rails=int(rails), metadata=meta)


# ---------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------


def _per_rail_cars(train: Train, rails: int) -> list[dict]:
    share = 1.0 / rails
    cars: list[dict[str, Any]] = []
    for centre, car in zip(train.car_centres, train.cars):
        bs = car.bump_stop
        cars.append({
            "centre_offset": float(centre),
            "body_mass": share * car.body_mass,
            "body_pitch_inertia": share * car.body_pitch_inertia,
            "bogie_frame_mass": share * car.bogie_frame_mass,
            "bogie_pitch_inertia": share * car.bogie_pitch_inertia,
            "wheelset_mass": share * car.wheelset.mass,
            "bogie_spacing": car.bogie_spacing,
            "axle_spacing": car.axle_spacing,
            "primary_stiffness": share * car.primary.stiffness,
            "primary_damping": share * car.primary.damping,
            "secondary_stiffness": share * car.secondary.stiffness,
            "secondary_damping": share * car.secondary.damping,
            "bump_stop_clearance": bs.clearance if bs else 0.0,
            "bump_stop_stiffness": share * bs.stiffness if bs else 0.0,
        })
        if car.wheelset.spring_stiffness is not None:
            raise NotImplementedError(
                f"car {car.name!r}: wheelset.spring_stiffness (mass-spring wheel) is not modelled by the "
                "time-domain engine; give the wheel flexibility as modes (railvib.vehicle.WheelMode)")
        modes = car.wheelset.modes
        if modes:
            # Modal data describe one wheel's contact point: not split per rail.
            cars[-1].update({
                "wheel_mode_frequencies": np.array([m.natural_frequency for m in modes], dtype=float),
                "wheel_mode_masses": np.array([m.modal_mass for m in modes], dtype=float),
                "wheel_mode_damping_ratios": np.array([m.damping_ratio for m in modes], dtype=float),
                "wheel_mode_amplitudes": np.array([m.mode_shape_amplitude for m in modes], dtype=float),
            })
    return cars


def _profile_dict(start: float, spacing: float, values) -> dict:
    return {"start": float(start), "spacing": float(spacing),
            "values": np.ascontiguousarray(values, dtype=float)}


def _explicit_profile(name: str, value) -> tuple[np.ndarray, np.ndarray]:
    try:
        x, r = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a RoughnessSpectrum or a tuple (x, profile) "
                         "of arrays") from None
    x = v.array(f"{name} x", x)
    r = v.array(f"{name} profile", r)
    if x.size != r.size or x.size < 2 or np.any(np.diff(x) <= 0):
        raise ValueError(f"{name}: x must be strictly increasing with the same length (>= 2) as "
                         "the profile")
    return x, r


def _progress_printer(enabled) -> Callable[[float, float, float], None] | None:
    if callable(enabled):
        return enabled
    if not enabled:
        return None

    line = ProgressLine("railvib.timedomain")

    def show(fraction: float, t: float, t_end: float) -> None:
        line(fraction, f"t = {t:.3f} of {t_end:.3f} s")

    return show


@dataclass(frozen=True)
class _RunLayout:
    """The resolved size of a run: speed (m/s), dt (s), margin (m), rail
    element length (m), duration (s), rail length (m), train front at t = 0
    (m) and the number of time steps."""

    speed: float
    dt: float
    margin: float
    element_length: float
    duration: float
    length: float
    front_position: float
    n_steps: int


@dataclass(frozen=True)
class _PassBySize:
    """The default size of a pass-by (:func:`pass_by_size`): simulated time
    ``duration`` (s), the asked ``track_length`` (m), the rail of
    ``n_spacings`` whole sleeper spacings, ``rail_length`` (m), and the
    ``n_steps`` time steps (``round(duration / dt)``, may be 0)."""

    duration: float
    track_length: float
    n_spacings: int
    rail_length: float
    n_steps: int


def _pass_by_size(speed: float, axle_span: float, sleeper_spacing: float, dt: float,
                  duration: float | None = None, track_length: float | None = None,
                  margin: float = DEFAULT_MARGIN) -> _PassBySize:
    """The defaults of :func:`simulate` for the size of a run, without checks.

    ``duration`` (s) by default: 1 s for a standing train, else the time the
    train (``axle_span``, m) takes at ``speed`` (m/s) to run the given
    ``track_length`` less a ``margin`` (m) at each end, else 40 m of travel;
    ``track_length`` by default the axle span, the margins and the distance
    travelled; the rail that many whole ``sleeper_spacing`` (m).  The
    arguments are taken as valid (:func:`_run_layout` checks them first).
    """
    if duration is None:
        if speed == 0.0:
            duration = 1.0
        elif track_length is not None:
            duration = (track_length - 2.0 * margin - axle_span) / speed
        else:
            duration = 40.0 / speed
    if track_length is None:
        track_length = axle_span + 2.0 * margin + speed * duration
    n_spacings = math.ceil(track_length / sleeper_spacing - 1e-9)
    return _PassBySize(duration, track_length, n_spacings, n_spacings * sleeper_spacing,
                      int(round(duration / dt)))


def _run_layout(train: Train, track: Track, speed, dt, duration, track_length, margin,
                element_length, front_position) -> _RunLayout:
    """Check the size arguments of :func:`simulate` and resolve their defaults."""
    if not isinstance(train, Train):
        raise ValueError(f"train = {train!r}: must be a railvib.vehicle.Train")
    if not isinstance(track, Track):
        raise ValueError(f"track = {track!r}: must be a railvib.track.Track")
    speed = v.non_negative("speed", speed)
    dt = DEFAULT_DT if dt is None else v.positive("dt", dt)
    margin = v.non_negative("margin", margin)
    spacing = track.sleeper_spacing
    element_length = 0.5 * spacing if element_length is None else v.positive("element_length", element_length)

    offsets = train.axle_offsets
    span = train.axle_span
    front_gap = -offsets.max()           # train front to the leading axle
    duration_given = duration is not None
    if duration is not None:
        duration = v.positive("duration", duration)
    if track_length is not None:
        track_length = v.positive("track_length", track_length)
        if track_length < span + 2.0 * margin:
            raise ValueError(
                f"track_length = {track_length!r}: the train (axle span {span:.2f} m) plus the margin "
                f"of {margin} m at each end needs at least {span + 2 * margin:.2f} m")
    size = _pass_by_size(speed, span, spacing, dt, duration, track_length, margin)
    if not duration_given and size.duration <= 0.0:
        raise ValueError(f"track_length = {track_length!r}: too short for the train to move")
    duration, length, n_steps = size.duration, size.rail_length, size.n_steps
    if front_position is None:
        front_position = margin + span + front_gap
    front_position = v.finite("front_position", front_position)
    first0 = front_position - front_gap
    last0 = first0 - span
    if last0 < 0.0 or first0 > length:
        raise ValueError(
            f"front_position = {front_position!r}: wheel not on the rail at the start (axles from "
            f"{last0:.3f} to {first0:.3f} m, rail from 0 to {length:.3f} m)")
    if first0 + speed * duration > length - margin + 1e-9:
        raise ValueError(
            f"duration = {duration!r}: the leading wheel would come within {margin} m of the rail end "
            f"(x = {first0 + speed * duration:.2f} m on a {length:.2f} m rail); lengthen track_length")
    if n_steps < 1:
        raise ValueError(f"duration = {duration!r}: shorter than one time step dt = {dt!r}")

    return _RunLayout(speed, dt, margin, element_length, duration, length, front_position, n_steps)


def _check_threads(threads) -> int:
    """``threads`` of :func:`simulate` as the core's option (0: automatic)."""
    if threads is None:
        return 0
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads not in (1, 2):
        raise ValueError(f"threads = {threads!r}: must be 1, 2 or None (automatic: 2 on a machine "
                         "with two or more cores)")
    return int(threads)


def _vehicle_dofs(train: Train) -> int:
    """Degrees of freedom of the vertical train model: per car the body and two
    bogies (bounce, pitch) and its wheelsets (bounce plus one per wheel mode)."""
    return sum(6 + 4 * (1 + len(car.wheelset.modes)) for car in train.cars)


def _simulation_memory(train: Train, track: Track, run: _RunLayout, output_every: int,
                       n_rail_outputs: int, joint: bool) -> dict:
    """The large buffers of a run, bytes: ``records`` (the recorded histories)
    and ``track`` (the FE track and its time-stepping matrices), with the
    counts they come from (:func:`_buffer_memory` of the run's layout)."""
    return _buffer_memory(train, track, run.length, run.element_length, run.n_steps, output_every,
                          n_rail_outputs, joint)


def _buffer_memory(train: Train, track: Track, length: float, element_length: float, n_steps: int,
                   output_every: int, n_rail_outputs: int, joint: bool) -> dict:
    """The large buffers of a run of ``n_steps`` on a rail of ``length`` (m) in
    elements of ``element_length`` (m), bytes: ``records`` (the recorded
    histories: time, Newton counts and ``n_channels`` float64 channels) and
    ``track`` (the FE track and its time-stepping matrices), with the counts
    they come from (``n_records``, ``n_channels``, ``n_dofs``)."""
    n_elements = round(length / element_length)
    n_nodes = n_elements + 1
    n_sleepers = round(length / track.sleeper_spacing) + 1
    n_dofs = 2 * n_nodes + (0 if track.pad.rigid else n_sleepers)
    if joint:
        n_dofs += 2 + 2 * (2 * max(1, round(0.5 * JointClamp().length / element_length)) + 1)
    if track.invert is not None:
        n_dofs += 2 * n_nodes
    n_w = train.n_wheelsets
    n_bump_stops = sum(2 for car in train.cars if car.bump_stop is not None)  # one per bogie
    n_channels = (2 * n_w + n_bump_stops + n_sleepers + 2 * n_rail_outputs
                  + 2 * _vehicle_dofs(train))
    n_records = n_steps // output_every + 1
    records = n_records * (8.0 * n_channels + 8.0 + 4.0)
    inverse_block = 8.0 * n_dofs * min(2 * n_nodes, _memory.INVERSE_BLOCK)
    fe = n_dofs * float(_memory.FE_BYTES_PER_DOF) + inverse_block
    return {"records": records, "track": fe, "n_records": n_records, "n_channels": n_channels,
            "n_dofs": n_dofs}


def estimate_simulation_memory(train: Train, track: Track, speed: float, *, dt: float | None = None,
                               duration: float | None = None, track_length: float | None = None,
                               element_length: float | None = None, margin: float = DEFAULT_MARGIN,
                               front_position: float | None = None, output_every: int = 1,
                               rail_output_x=None, joint: RailJoint | None = None) -> int:
    """Bytes the large buffers of ``simulate(train, track, speed, ...)`` need.

    The same arguments (and defaults) as :func:`simulate`; the sum of the
    recorded histories (channels x records x 8 bytes: the contact forces and
    penetrations, one sleeper force per sleeper, the rail outputs and the
    vehicle dofs) and the FE track with its time-stepping matrices (about
    10 kB per track dof plus a dense block of 256 inverse columns).  An
    estimate of the peak, accurate to tens of percent; :func:`simulate`
    refuses a run whose estimate exceeds 80 % of the memory available.
    """
    run = _run_layout(train, track, speed, dt, duration, track_length, margin, element_length,
                      front_position)
    n_out = 1 if rail_output_x is None else v.array("rail_output_x", rail_output_x).size
    parts = _simulation_memory(train, track, run, v.positive_int("output_every", output_every), n_out,
                               joint is not None)
    return int(parts["records"] + parts["track"])


def _check_simulation_memory(train: Train, track: Track, run: _RunLayout, output_every: int,
                             n_rail_outputs: int, joint: bool, duration_given: bool,
                             track_length_given: bool) -> None:
    """Refuse (ValueError) a run whose buffers cannot fit in the available memory,
    naming the argument that makes them large."""
    parts = _simulation_memory(train, track, run, output_every, n_rail_outputs, joint)
    needed = parts["records"] + parts["track"]
    detail = (f"records: {parts['n_channels']} channels x {parts['n_records']} records x 8 bytes = "
              f"{_memory.format_bytes(parts['records'])}; FE track: {parts['n_dofs']} dofs, "
              f"{_memory.format_bytes(parts['track'])}")
    if track.sleeper_spacing < 0.2 or run.element_length < 0.05:
        # an unusually fine track (sleepers, hence sleeper-force channels, or elements)
        name, value = (("track.sleeper_spacing", track.sleeper_spacing) if track.sleeper_spacing < 0.2
                       else ("element_length", run.element_length))
        advice = (f"use a realistic sleeper spacing and rail elements of a few decimetres "
                  f"(element_length = {run.element_length:.4g} m on a {run.length:.6g} m rail)")
    elif parts["records"] >= parts["track"]:
        name, value = ("duration", run.duration) if duration_given or run.speed == 0.0 else \
            ("track_length", run.length)
        advice = (f"shorten the run (duration {run.duration:.6g} s at dt = {run.dt:.3g} s is "
                  f"{run.n_steps} steps), record less often (output_every = {output_every}) or "
                  "split it into shorter runs")
    else:
        name, value = ("track_length", run.length) if track_length_given else ("duration", run.duration)
        advice = f"shorten the track ({run.length:.6g} m; set track_length, or a shorter duration)"
    _memory.check_fits(name, value, needed, detail, advice)


def simulate(train: Train, track: Track, speed: float, roughness=None, joint: RailJoint | None = None,
             dt: float | None = None, duration: float | None = None,
             track_length: float | None = None, seed=None, progress=True, *,
             wheel_roughness=None, contact: ContactTable | None = None,
             contact_damping_ratio: float = 0.02, damping_reference_frequency: float = 63.0,
             max_frequency: float = 250.0, min_steps_per_period: float = 10.0,
             element_length: float | None = None, margin: float = DEFAULT_MARGIN,
             front_position: float | None = None, rail_output_x=None, output_every: int = 1,
             beta: float = 0.25, gamma: float = 0.5, newton_tolerance: float = 1e-9,
             max_newton_iterations: int = 50, clamp: JointClamp | None = None,
             roughness_spacing: float | None = None, constant_loads: bool = False,
             threads: int | None = None) -> PassBy:
    """Simulate a train passing over the FE track (time domain, nonlinear contact).

    Parameters
    ----------
    train : railvib.vehicle.Train
    track : railvib.track.Track
    speed : float
        Train speed, m/s (>= 0; 0 holds the static solution for ``duration``).
    roughness : RoughnessSpectrum or (x, profile), optional
        Rail roughness: a spectrum is synthesised along the whole rail with
        ``seed`` (deterministic amplitudes, random phases); an explicit profile
        (m, positive downwards) is interpolated (zero outside its range).
    joint : railvib.roughness.RailJoint, optional
        A bolted joint: rail cut bridged by the clamp (``clamp``) plus the
        geometric dip of ``joint.profile``.  The structural joint sits on the
        rail node nearest ``joint.position`` that is not above a sleeper; the
        dip is centred there too (``metadata["joint_position_model"]``).
    dt : float, optional
        Time step, s (default 1e-4).  Rejected when coarser than
        ``1 / (min_steps_per_period * max(max_frequency, f_contact))`` with
        f_contact the wheel mass on its linearised contact spring.
    duration : float, optional
        Simulated time, s.  Default: until the leading wheel is ``margin``
        from the far rail end (1 s at speed 0).
    track_length : float, optional
        Rail length, m, rounded up to a whole number of sleeper spacings.
        Default: the axle span plus ``2 margin`` plus the distance travelled.
    seed : int or numpy.random.SeedSequence, optional
        Seed of the roughness synthesis (rail, then each wheel); runs with the
        same inputs and seed are bit-identical.
    progress : bool or callable
        Print progress to stderr, or call ``progress(fraction, t, t_end)``.
    wheel_roughness : RoughnessSpectrum or array, optional
        Wheel roughness: a spectrum is synthesised around each wheel's
        circumference (own seed per wheel); an array (n_points,) or
        (n_wheels, n_points) gives one turn, m, positive towards the centre.
    contact : ContactTable, optional
        Default :func:`contact_table` for the first wheelset's radius.
    contact_damping_ratio : float
        Damping ratio of the linearised contact on the wheel mass (>= 0).
    damping_reference_frequency : float
        Frequency at which the track loss factors are matched by dashpots, Hz.
    max_frequency : float
        Highest frequency of interest, Hz (dt check).
    element_length : float, optional
        Rail element length, m (default half the sleeper spacing).
    margin : float
        Minimum distance of every wheel from the rail ends, m.
    front_position : float, optional
        x of the train front at t = 0, m (default: last axle ``margin`` from x = 0).
    rail_output_x : array, optional
        Rail points whose displacement and velocity are recorded, m (default
        the middle of the rail).
    output_every : int
        Record every n-th step (plain sampling, no anti-alias filter: force
        content above half the record rate folds into the band below it).
        Recording 153 sleepers every step at 10 kHz costs about 10 % of the run
        and 130 MB for the thesis pass-by; a coarser record rate is safe only
        where the recorded forces are negligible above half of it (the sleeper
        forces are low-passed by the track; contact forces are not).
    beta, gamma : float
        Newmark parameters (default average acceleration).
    newton_tolerance : float
        Newton tolerance relative to the largest static wheel load.
    clamp : JointClamp, optional
        Joint structure (default :class:`JointClamp`).
    roughness_spacing : float, optional
        Sample spacing of the synthesised profiles, m (default 1/8 of the
        shortest wavelength, at most 5 mm).
    constant_loads : bool
        Moving-load model: replace the wheels by constant forces equal to their
        static loads moving at ``speed`` (no vehicle dynamics, no contact,
        roughness ignored); for validation against moving-load solutions.
    threads : int, optional
        1: everything on the calling thread; 2: the time-only work of each
        step (wheel positions, contact table, roughness, contact flexibility)
        is computed ahead on a second thread, which also moves the records
        into the result arrays.  Default: 2 when the machine has
        two or more cores.  Use 1 where every core is already busy (one
        simulation per core in a parameter sweep).  Results are bit-identical.

    Returns
    -------
    PassBy

    Raises
    ------
    ValueError
        Bad input, and before any work a run whose buffers
        (:func:`estimate_simulation_memory`) exceed 80 % of the memory
        available, naming the argument that makes them large.
    """
    from railvib import __version__, _core

    run = _run_layout(train, track, speed, dt, duration, track_length, margin, element_length,
                      front_position)
    output_every = v.positive_int("output_every", output_every)
    contact_damping_ratio = v.non_negative("contact_damping_ratio", contact_damping_ratio)
    threads = _check_threads(threads)
    n_rail_outputs = 1 if rail_output_x is None else v.array("rail_output_x", rail_output_x).size
    _check_simulation_memory(train, track, run, output_every, n_rail_outputs, joint is not None,
                             duration is not None, track_length is not None)
    speed, dt, margin, element_length = run.speed, run.dt, run.margin, run.element_length
    duration, length, front_position, n_steps = run.duration, run.length, run.front_position, run.n_steps
    spacing = track.sleeper_spacing

    rails = track.rails
    n_w = train.n_wheelsets
    seeds = np.random.SeedSequence(seed).spawn(1 + n_w) if seed is not None or roughness is not None \
        or wheel_roughness is not None else None

    # Rail profile (roughness + joint dip) on a uniform grid.
    def spectrum_spacing(spec: RoughnessSpectrum) -> float:
        if roughness_spacing is not None:
            return v.positive("roughness_spacing", roughness_spacing)
        return min(0.005, float(spec.wavelength.min()) / 10.0 ** (1 / 20) / 8.0)

    grid_x = None
    rail_values = None
    if isinstance(roughness, RoughnessSpectrum):
        ds = spectrum_spacing(roughness)
        assert seeds is not None  # a roughness spectrum always draws seeds
        grid_x, rail_values = roughness.synthesise(length + 2 * ds, ds, seeds[0])
    elif roughness is not None:
        x_in, r_in = _explicit_profile("roughness", roughness)
        ds = roughness_spacing or min(0.005, float(np.min(np.diff(x_in))))
        grid_x = np.arange(0.0, length + 2 * ds, ds)
        rail_values = np.interp(grid_x, x_in, r_in, left=0.0, right=0.0)
    joint_params = None
    joint_x = None
    if joint is not None:
        if not isinstance(joint, RailJoint):
            raise ValueError(f"joint = {joint!r}: must be a railvib.roughness.RailJoint")
        clamp = JointClamp() if clamp is None else clamp
        if not isinstance(clamp, JointClamp):
            raise ValueError(f"clamp = {clamp!r}: must be a railvib.timedomain.JointClamp")
        per = int(round(spacing / element_length))
        node = int(round(joint.position / element_length))
        if node % per == 0:
            node += 1 if joint.position / element_length >= node else -1
        joint_x = node * element_length
        if not (0.0 < joint_x < length):
            raise ValueError(f"joint.position = {joint.position!r}: must lie on the rail (0, {length:.3f}) m")
        joint_params = {
            "position": joint_x, "gap": joint.gap,
            "clamp_bending_stiffness": clamp.youngs_modulus * clamp.second_moment_of_area,
            "clamp_mass_per_length": clamp.density * clamp.area,
            "clamp_length": clamp.length, "bolt_stiffness": clamp.bolt_stiffness,
        }
        if grid_x is None:
            ds = roughness_spacing or min(0.005, joint.dip_length / 200.0)
            grid_x = np.arange(0.0, length + 2 * ds, ds)
            rail_values = np.zeros_like(grid_x)
        shifted = RailJoint(position=joint_x, gap=joint.gap, dip_depth=joint.dip_depth,
                            dip_length=joint.dip_length, shape=joint.shape)
        rail_values = rail_values + shifted.profile(grid_x)
    rail_profile = (_profile_dict(0.0, grid_x[1] - grid_x[0], rail_values) if grid_x is not None
                    else _profile_dict(0.0, 1.0, np.zeros(0)))

    # Wheel profiles, one turn each.
    wheel_profiles = []
    if wheel_roughness is not None:
        for i, ws in enumerate(train.wheelsets):
            circ = 2.0 * math.pi * ws.radius
            if isinstance(wheel_roughness, RoughnessSpectrum):
                ds = spectrum_spacing(wheel_roughness)
                n_pts = int(math.ceil(circ / ds))
                assert seeds is not None  # a roughness spectrum always draws seeds
                _, prof = wheel_roughness.synthesise_periodic(circ, n_pts, seeds[1 + i])
            else:
                arr = v.array("wheel_roughness", wheel_roughness, ndim=None)
                if arr.ndim == 1:
                    prof = arr
                elif arr.ndim == 2 and arr.shape[0] == n_w:
                    prof = arr[i]
                else:
                    raise ValueError(f"wheel_roughness: shape {arr.shape} must be (n_points,) or "
                                     f"(n_wheels={n_w}, n_points)")
                if prof.size < 4:
                    raise ValueError("wheel_roughness: needs >= 4 points per turn")
            wheel_profiles.append(_profile_dict(0.0, circ / prof.size, prof))

    table = contact if contact is not None else contact_table(train.cars[0].wheelset.radius)
    if not isinstance(table, ContactTable):
        raise ValueError(f"contact = {table!r}: must be a railvib.timedomain.ContactTable")

    # Contact damping per wheel from the damping ratio.
    loads = train.static_wheelset_loads / rails
    c_h0 = float(table.c_h[0, int(np.argmin(np.abs(table.offsets)))]) * math.cos(
        float(table.contact_angle.flat[0])) ** 2.5
    k_h = 1.5 * c_h0 ** (2.0 / 3.0) * loads ** (1.0 / 3.0)
    m_w = np.array([ws.mass for ws in train.wheelsets]) / rails
    alpha = 2.0 * contact_damping_ratio * np.sqrt(k_h * m_w) / loads

    if rail_output_x is None:
        rail_output_x = np.array([0.5 * length])
    rail_output_x = v.array("rail_output_x", rail_output_x)
    options = {
        "speed": speed, "dt": dt, "beta": v.positive("beta", beta), "gamma": v.positive("gamma", gamma),
        "damping_reference_frequency": v.positive("damping_reference_frequency", damping_reference_frequency),
        "front_position": front_position, "contact_damping": np.ascontiguousarray(alpha),
        "lateral_offset": 0.0, "newton_tolerance": v.positive("newton_tolerance", newton_tolerance),
        "max_newton_iterations": v.positive_int("max_newton_iterations", max_newton_iterations),
        "output_every": output_every, "rail_output_x": rail_output_x,
        "max_frequency": v.positive("max_frequency", max_frequency),
        "min_steps_per_period": v.positive("min_steps_per_period", min_steps_per_period),
        "constant_loads": bool(constant_loads),
        "threads": threads,
    }
    params = _fe_params(track, element_length, length)
    sim = _core.TimeDomainSimulation(params, _per_rail_cars(train, rails), table._core(),
                                     rail_profile, wheel_profiles, options, joint_params)
    show = _progress_printer(progress)
    chunk = max(1000, n_steps // 50)
    sim.reserve(n_steps // output_every)
    done = 0
    while done < n_steps:
        step = min(chunk, n_steps - done)
        sim.advance(step)
        done += step
        if show is not None:
            show(done / n_steps, done * dt, n_steps * dt)
    res = sim.results()

    sleeper_x = np.asarray(res["sleeper_positions"])
    t_end = n_steps * dt
    wheel_start = np.asarray(res["wheel_start"])
    valid = (sleeper_x >= margin) & (sleeper_x <= length - margin)
    if speed > 0.0:
        valid &= sleeper_x >= wheel_start.max() + speed * STARTUP_TIME + INFLUENCE_LENGTH
        valid &= sleeper_x <= wheel_start.min() + speed * t_end - INFLUENCE_LENGTH
    metadata: dict[str, Any] = {
        "model": "railvib.timedomain: vertical multi-body train on an EB-rail FE track, Hertz contact, "
                 "Newmark + Newton",
        "railvib_version": __version__,
        "train": [{"name": c.name, "length": c.length, "total_mass": c.total_mass} for c in train.cars],
        "train_total_mass": train.total_mass,
        "track_fe_params": {k: (float(val) if np.isscalar(val) else val)  # type: ignore[arg-type]
                            for k, val in params.items()},
        "track_length": length, "dt": dt, "duration": t_end, "n_steps": n_steps,
        "front_position": front_position, "margin": margin, "seed": None if seed is None else str(seed),
        "roughness": repr(roughness) if not isinstance(roughness, tuple) else "explicit profile",
        "wheel_roughness": None if wheel_roughness is None else repr(wheel_roughness)[:200],
        "joint": None if joint is None else {"position": joint.position, "gap": joint.gap,
                                             "dip_depth": joint.dip_depth, "dip_length": joint.dip_length,
                                             "shape": joint.shape},
        "joint_position_model": joint_x,
        "clamp": None if joint is None else vars(clamp),
        "contact_c_h": float(table.c_h.item(0)), "contact_damping_ratio": contact_damping_ratio,
        "damping_reference_frequency": damping_reference_frequency, "beta": beta, "gamma": gamma,
        "newton_tolerance": newton_tolerance, "output_every": output_every,
        "constant_loads": bool(constant_loads),
        "n_track_dofs": int(res["n_track_dofs"]),
        "wheel_modes_per_car": [len(c.wheelset.modes) for c in train.cars],
    }
    metadata["track_fe_params"]["pad_stiffness"] = str(params["pad_stiffness"])
    return PassBy(
        time=np.asarray(res["time"]),
        contact_force=np.asarray(res["contact_force"]),
        sleeper_force=np.asarray(res["sleeper_force"]),
        sleeper_positions=sleeper_x,
        static_wheel_loads=np.asarray(res["static_wheel_loads"]),
        wheel_start=wheel_start,
        rail_output_x=rail_output_x,
        rail_displacement=np.asarray(res["rail_displacement"]),
        rail_velocity=np.asarray(res["rail_velocity"]),
        vehicle_acceleration=np.asarray(res["vehicle_acceleration"]),
        vehicle_displacement=np.asarray(res["vehicle_displacement"]),
        penetration=np.asarray(res["penetration"]),
        bump_stop_force=np.asarray(res["bump_stop_force"]),
        valid_sleepers=valid,
        newton_iterations=np.asarray(res["newton_iterations"]),
        speed=speed, rails=rails, metadata=metadata,
    )


# ---------------------------------------------------------------------------
# Spectra and plots
# ---------------------------------------------------------------------------


def force_psd(force, sample_rate: float, nperseg: int | None = None):
    """One-sided PSD of the dynamic part (mean removed) of force histories, N^2/Hz.

    ``force`` (..., n_t); Welch with a Hann window (:func:`railvib.spectra.psd`),
    ``nperseg`` default: the whole record.  Returns ``(f, psd)``.
    """
    x = v.array("force", force, ndim=None)
    x = x - x.mean(axis=-1, keepdims=True)
    return spectra.psd(x, sample_rate, nperseg=nperseg or x.shape[-1])


def third_octave_levels(force, sample_rate: float, fmin: float = 4.0, fmax: float = 250.0,
                        nperseg: int | None = None):
    """Third-octave band levels of force histories, dB re 1 N (:data:`railvib.spectra.FORCE_REF`).

    Returns ``(bands, levels)`` with levels shaped (..., n_bands).
    """
    f, p = force_psd(force, sample_rate, nperseg)
    bands = spectra.third_octave_bands(fmin, fmax)
    return bands, spectra.band_levels(f, p, bands, spectra.FORCE_REF)


def _figure():
    """A one-panel Figure and its axes (:func:`railvib.plots.new_figure`: no pyplot,
    the backend untouched)."""
    from railvib import plots

    fig = plots.new_figure((8.0, 4.5))
    return fig, fig.subplots()


def _select(passby: PassBy, which: str, index):
    v.one_of("which", which, ("contact", "sleeper"))
    data = passby.contact_force if which == "contact" else passby.sleeper_force
    if index is None:
        index = [0] if which == "contact" else [int(np.flatnonzero(passby.valid_sleepers)[0])
                                               if passby.valid_sleepers.any() else 0]
    index = np.atleast_1d(index).astype(int)
    label = "wheel" if which == "contact" else "sleeper"
    return data, index, label


def plot_time_histories(passby: PassBy, which: str = "contact", index=None):
    """Force time histories (thesis figs. 3.38, 3.42); returns a matplotlib Figure."""
    data, index, label = _select(passby, which, index)
    fig, ax = _figure()
    for i in index:
        ax.plot(passby.time, data[i] / 1e3, label=f"{label} {i}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{which} force (kN, compression positive)")
    ax.legend()
    ax.grid(True, alpha=0.3)
    return fig


def plot_spectra(passby: PassBy, which: str = "contact", index=None):
    """Narrow-band force PSDs in dB re 1 N^2/Hz (thesis fig. 3.39); returns a Figure."""
    data, index, label = _select(passby, which, index)
    f, p = force_psd(data[index], passby.sample_rate)
    fig, ax = _figure()
    for k, i in enumerate(index):
        ax.semilogx(f[1:], spectra.db_power(p[k, 1:], spectra.FORCE_REF), label=f"{label} {i}")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("force PSD (dB re 1 N^2/Hz)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    return fig


def plot_third_octave(passby: PassBy, which: str = "contact", index=None, fmin: float = 4.0,
                      fmax: float = 250.0, reference=None):
    """Third-octave force levels, dB re 1 N (thesis figs. 3.40-3.58); returns a Figure.

    ``reference``: optional ``(bands, levels, label)`` drawn for comparison
    (e.g. the analytical contact-filter model).
    """
    data, index, label = _select(passby, which, index)
    bands, levels = third_octave_levels(data[index], passby.sample_rate, fmin, fmax)
    fig, ax = _figure()
    for k, i in enumerate(index):
        ax.semilogx(bands.centre, levels[k], "o-", label=f"{label} {i}")
    if reference is not None:
        rb, rl, rlab = reference
        ax.semilogx(rb.centre, rl, "k--", label=rlab)
    ax.set_xlabel("third-octave band centre (Hz)")
    ax.set_ylabel("force level (dB re 1 N)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    return fig
