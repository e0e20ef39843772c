"""Vehicle: wheel inputs and wheel mobilities (thesis ch. 3.2.1, eqs. 3.17-3.20).

This module holds the wheel as seen from one wheel/rail contact, and the
multi-body train of the time-domain engine (:class:`Car`, :class:`Train`; a
train from car tables of plain numbers: :func:`train_from_cars`).

Sign convention
---------------
railvib takes vertical displacements, velocities and forces positive
**downwards** and harmonic time dependence ``exp(+1j*omega*t)``.  Every
mobility returned here is the ordinary driving-point mobility of the wheel:
the downward velocity of the wheel at the contact point per unit *downward*
force applied to the wheel there (m/s/N); for a passive wheel its real part is
>= 0.  The contact force ``F`` (compression positive) pushes the rail down and
the wheel **up**, so the wheel moves with ``v_w = -Y_w F`` (thesis eq. 3.17),
while the rail moves with ``v_r = +Y_r F`` (eq. 3.15).  With these signs the
three mobilities add in series and the contact force is
``F = 1j*omega*r / (Y_r + Y_w + Y_c)`` (eq. 3.14, :func:`railvib.contact.contact_force`);
``Y_w`` must therefore be passed as returned by these functions, without
changing its sign.

Mass per wheel
--------------
The vertical track models compute one rail, so a :class:`Wheel` is one wheel
with the mass it brings to its contact point: for a rigid wheelset running on
two rails this is half of the wheelset mass (bounce and roll of a wheelset
whose roll inertia is M s^2, s = half the contact-point spacing, give a driving
point mass M/2 at one wheel).  :class:`Wheelset` holds the mass of the whole
wheelset and converts with :meth:`Wheelset.wheel`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from railvib import _core
from railvib import _validate as v

__all__ = [
    "WheelMode",
    "Wheel",
    "Wheelset",
    "unsprung_mass_mobility",
    "mass_spring_mobility",
    "modal_mobility",
    "wheel_mobility",
    "convurt_wheel",
    "convurt_wheelset",
]


@dataclass(frozen=True)
class WheelMode:
    """One vibration mode of the wheel (or wheelset) seen at the contact point.

    Parameters
    ----------
    natural_frequency : float
        Undamped natural frequency f_n, Hz (>= 0; 0 for a rigid-body mode).
    modal_mass : float
        Modal mass m_n for the mode shape normalisation used, kg (> 0).
    damping_ratio : float
        Modal (viscous) damping ratio zeta_n, dimensionless (>= 0).
    mode_shape_amplitude : float
        Mode shape amplitude Phi_n at the contact point, vertical direction,
        dimensionless (any finite value; only Phi_n^2 / m_n matters for the
        driving-point mobility).
    """

    natural_frequency: float
    modal_mass: float
    damping_ratio: float
    mode_shape_amplitude: float = 1.0

    def __post_init__(self) -> None:
        v.non_negative("mode.natural_frequency", self.natural_frequency)
        v.positive("mode.modal_mass", self.modal_mass)
        v.non_negative("mode.damping_ratio", self.damping_ratio)
        v.finite("mode.mode_shape_amplitude", self.mode_shape_amplitude)


def _check_modes(modes, *, allow_rigid: bool) -> tuple[WheelMode, ...]:
    try:
        modes = tuple(modes)
    except TypeError:
        raise ValueError(f"modes = {modes!r}: must be a sequence of railvib.vehicle.WheelMode") from None
    for i, mode in enumerate(modes):
        if not isinstance(mode, WheelMode):
            raise ValueError(f"modes[{i}] = {mode!r}: must be a railvib.vehicle.WheelMode")
        if not allow_rigid and mode.natural_frequency == 0.0:
            raise ValueError(
                f"modes[{i}].natural_frequency = 0.0: must be > 0 in a Wheel; the rigid-body "
                "mode comes from unsprung_mass (use modal_mobility() to sum a full modal set)")
    return modes


@dataclass(frozen=True)
class Wheel:
    """A wheel as seen from its contact point with one rail.

    Parameters
    ----------
    radius : float
        Rolling radius R_w, m (> 0).
    unsprung_mass : float
        Mass M_w moving with the contact point at low frequency, kg (> 0): for
        one rail of a two-rail track, half of the wheelset mass (thesis eq. 3.19).
    modes : sequence of WheelMode
        Optional flexible modes (natural frequency > 0) added to the rigid-body
        mass term in the modal summation (eq. 3.18).  Default: none.
    spring_stiffness : float or None
        Optional stiffness K_w of a spring in series with the mass (eq. 3.20),
        N/m; it places the mobility zero ("anti-resonance") at
        sqrt(K_w / M_w) / (2 pi).  Cannot be combined with ``modes``.

    The model used by :func:`wheel_mobility`: unsprung mass if neither
    ``modes`` nor ``spring_stiffness`` is given, mass-spring if
    ``spring_stiffness`` is given, rigid mass + modal summation if ``modes``
    are given.
    """

    radius: float
    unsprung_mass: float
    modes: tuple[WheelMode, ...] = ()
    spring_stiffness: float | None = None

    def __post_init__(self) -> None:
        v.positive("wheel.radius", self.radius)
        v.positive("wheel.unsprung_mass", self.unsprung_mass)
        object.__setattr__(self, "modes", _check_modes(self.modes, allow_rigid=False))
        if self.spring_stiffness is not None:
            v.positive("wheel.spring_stiffness", self.spring_stiffness, allow_inf=True)
            if self.modes:
                raise ValueError(
                    f"wheel.spring_stiffness = {self.spring_stiffness!r}: cannot be combined with "
                    "modes (choose the mass-spring model or the modal model)")

    @property
    def model(self) -> str:
        """The mobility model the data select: 'unsprung_mass', 'mass_spring' or 'modal'."""
        if self.modes:
            return "modal"
        if self.spring_stiffness is not None and math.isfinite(self.spring_stiffness):
            return "mass_spring"
        return "unsprung_mass"

    @property
    def antiresonance_frequency(self) -> float | None:
        """sqrt(K_w / M_w) / (2 pi) of the mass-spring model, Hz (None for other models)."""
        if self.model != "mass_spring":
            return None
        assert self.spring_stiffness is not None
        return math.sqrt(self.spring_stiffness / self.unsprung_mass) / (2.0 * math.pi)


@dataclass(frozen=True)
class Wheelset:
    """A wheelset (two wheels on an axle), mass given for the whole wheelset.

    Parameters
    ----------
    radius : float
        Wheel rolling radius, m (> 0).
    mass : float
        Unsprung mass of the whole wheelset (axle, wheels, and the unsprung
        share of brakes / gearbox), kg (> 0).
    modes, spring_stiffness :
        As in :class:`Wheel`, describing the mobility at one wheel's contact point.
    """

    radius: float
    mass: float
    modes: tuple[WheelMode, ...] = ()
    spring_stiffness: float | None = None

    def __post_init__(self) -> None:
        v.positive("wheelset.radius", self.radius)
        v.positive("wheelset.mass", self.mass)
        object.__setattr__(self, "modes", _check_modes(self.modes, allow_rigid=False))
        # Delegate the remaining checks (spring/modes combination) to Wheel.
        self.wheel()

    @property
    def unsprung_mass_per_wheel(self) -> float:
        """Mass at one wheel's contact point when one rail carries half the wheelset, kg."""
        return 0.5 * self.mass

    def wheel(self) -> Wheel:
        """The :class:`Wheel` of this wheelset on one rail (half the wheelset mass)."""
        return Wheel(radius=self.radius, unsprung_mass=self.unsprung_mass_per_wheel,
                     modes=self.modes, spring_stiffness=self.spring_stiffness)


def _omega(f) -> np.ndarray:
    return 2.0 * np.pi * v.frequencies("f", f)


def unsprung_mass_mobility(f, mass: float) -> np.ndarray:
    """Mobility of a rigid mass, Y_w = -1j / (omega M) (thesis eq. 3.19).

    Parameters
    ----------
    f : array
        Frequencies, Hz (> 0).
    mass : float
        Unsprung mass M_w, kg.

    Returns
    -------
    complex array, m/s/N.  Phase -90 degrees (mass-like, exp(+1j omega t)).
    """
    omega = _omega(f)
    mass = v.positive("mass", mass)
    return -1j / (omega * mass)


def mass_spring_mobility(f, mass: float, stiffness: float) -> np.ndarray:
    """Mobility of a mass behind a series spring (thesis eq. 3.20).

    Y_w = 1j (M omega^2 - K) / (K M omega) = 1j omega / K - 1j / (omega M):
    mass-like at low frequency, zero at omega = sqrt(K / M), spring-like above.

    Parameters
    ----------
    f : array
        Frequencies, Hz (> 0).
    mass : float
        Unsprung mass M_w, kg.
    stiffness : float
        Series stiffness K_w, N/m (``math.inf``: rigid, gives eq. 3.19).

    Returns
    -------
    complex array, m/s/N.
    """
    omega = _omega(f)
    mass = v.positive("mass", mass)
    stiffness = v.positive("stiffness", stiffness, allow_inf=True)
    return 1j * omega / stiffness - 1j / (omega * mass)


def modal_mobility(f, modes) -> np.ndarray:
    """Driving-point mobility by modal summation (thesis eq. 3.18).

    Y = sum_n 1j omega Phi_n^2 / (m_n (omega_n^2 - omega^2 + 2j zeta_n omega_n omega)).

    A mode of zero natural frequency is a rigid-body mode: a single such mode
    of modal mass M and Phi = 1 gives -1j / (omega M), eq. 3.19.

    Parameters
    ----------
    f : array
        Frequencies, Hz (> 0).
    modes : sequence of WheelMode
        The modes to sum (at least one).

    Returns
    -------
    complex array, m/s/N.
    """
    omega = _omega(f)
    modes = _check_modes(modes, allow_rigid=True)
    if not modes:
        raise ValueError("modes = (): must contain at least one WheelMode")
    omega_n = 2.0 * np.pi * np.array([m.natural_frequency for m in modes])[:, None]
    mass_n = np.array([m.modal_mass for m in modes])[:, None]
    zeta_n = np.array([m.damping_ratio for m in modes])[:, None]
    phi_n = np.array([m.mode_shape_amplitude for m in modes])[:, None]
    w = omega[None, :]
    terms = 1j * w * phi_n**2 / (mass_n * (omega_n**2 - w**2 + 2j * zeta_n * omega_n * w))
    return terms.sum(axis=0)


def wheel_mobility(f, wheel: Wheel | Wheelset) -> np.ndarray:
    """Driving-point mobility of a wheel at its contact point, m/s/N.

    The model follows the data of ``wheel`` (see :attr:`Wheel.model`):

    - unsprung mass only: eq. 3.19;
    - ``spring_stiffness`` given: mass-spring, eq. 3.20;
    - ``modes`` given: rigid-body mass term of ``unsprung_mass`` plus the
      flexible modes, eq. 3.18.

    A :class:`Wheelset` is taken on one rail (half its mass per wheel).
    The result is to be used as ``Y_w`` in eq. 3.14 as it is (see the module
    docstring for the sign convention).
    """
    if isinstance(wheel, Wheelset):
        wheel = wheel.wheel()
    if not isinstance(wheel, Wheel):
        raise ValueError(f"wheel = {wheel!r}: must be a railvib.vehicle.Wheel or Wheelset")
    model = wheel.model
    if model == "unsprung_mass":
        return unsprung_mass_mobility(f, wheel.unsprung_mass)
    if model == "mass_spring":
        assert wheel.spring_stiffness is not None
        return mass_spring_mobility(f, wheel.unsprung_mass, wheel.spring_stiffness)
    rigid = WheelMode(natural_frequency=0.0, modal_mass=wheel.unsprung_mass, damping_ratio=0.0)
    return modal_mobility(f, (rigid,) + wheel.modes)


#: Wheelset masses of the Bakerloo-line test train (thesis appendix A), kg.
CONVURT_WHEELSET_MASS = {"motor": 1210.0, "trailer": 950.0}
#: Wheel rolling radius of the test train: monobloc wheels of about 0.70 m diameter, m.
CONVURT_WHEEL_RADIUS = 0.35


def convurt_wheelset(car: str = "motor") -> Wheelset:
    """Wheelset of the 1972-stock Bakerloo test train (thesis appendix A).

    Monobloc wheels of about 0.70 m diameter (radius 0.35 m); wheelset mass
    1210 kg for a motor car, 950 kg for a trailer car.  Unsprung-mass model.
    """
    car = v.one_of("car", car, tuple(CONVURT_WHEELSET_MASS))
    return Wheelset(radius=CONVURT_WHEEL_RADIUS, mass=CONVURT_WHEELSET_MASS[car])


def convurt_wheel(car: str = "motor") -> Wheel:
    """One wheel of the Bakerloo test train on one rail (thesis appendix A).

    Radius 0.35 m; unsprung mass per wheel = half the wheelset mass:
    605 kg for a motor car (wheelset 1210 kg), 475 kg for a trailer car
    (950 kg).  Unsprung-mass model (eq. 3.19), which the thesis finds valid up
    to about 200 Hz.
    """
    return convurt_wheelset(car).wheel()


# ---------------------------------------------------------------------------
# Multi-body train (vertical plane) for the time-domain engine
# ---------------------------------------------------------------------------
#
# Each car: a car body (bounce, pitch) on two bogie frames (bounce, pitch),
# each on two wheelsets (bounce).  Secondary suspension: one spring-damper per
# bogie between the body (at the bogie centre) and the bogie frame; primary:
# one spring-damper per wheelset between the frame (at the axle) and the
# wheelset.  All values are for the whole car (both sides); the time-domain
# engine models one rail and gives it each car's share ``1 / Track.rails``.

#: Standard gravity g_n = 9.80665 m/s^2 used for every static load (the
#: time-domain engine's constant, one value for the project).
GRAVITY: float = _core.GRAVITY

__all__ += ["GRAVITY", "Suspension", "BumpStop", "Car", "Train",
            "DEFAULT_PRIMARY", "DEFAULT_SECONDARY", "DEFAULT_BOGIE_FRAME_LENGTH",
            "CAR_TABLE_REQUIRED", "CAR_TABLE_DEFAULTS", "CAR_TABLE_KEYS",
            "uniform_beam_pitch_inertia", "car_from_table", "train_from_cars",
            "convurt_car_table", "convurt_car", "convurt_train", "test_train_3car"]


@dataclass(frozen=True)
class Suspension:
    """A linear spring-damper pair.

    Parameters
    ----------
    stiffness : float
        Vertical stiffness, N/m (> 0).
    damping : float
        Viscous damping coefficient, N s/m (>= 0).
    """

    stiffness: float
    damping: float = 0.0

    def __post_init__(self) -> None:
        v.positive("stiffness", self.stiffness)
        v.non_negative("damping", self.damping)


@dataclass(frozen=True)
class BumpStop:
    """Bump stop in parallel with a secondary suspension (piecewise linear).

    No force until the suspension is compressed by more than ``clearance``
    beyond its static compression; then ``stiffness * (excess)``.

    Parameters
    ----------
    clearance : float
        Free travel in compression from the static position, m (>= 0).
    stiffness : float
        Stiffness once in contact, N/m (> 0).
    """

    clearance: float
    stiffness: float

    def __post_init__(self) -> None:
        v.non_negative("bump_stop.clearance", self.clearance)
        v.positive("bump_stop.stiffness", self.stiffness)


@dataclass(frozen=True)
class Car:
    """One rail vehicle: body on two two-axle bogies (whole car, both sides).

    The model (vertical plane): the car body (bounce, pitch) rests on the two
    bogie frames (bounce, pitch) through the secondary suspension, one per
    bogie at the bogie centre; each frame rests on its two wheelsets (bounce)
    through the primary suspension, one per wheelset at the axle.  The
    wheelsets are bodies of their own: neither the bogie frame's mass nor its
    pitch inertia includes them.

    Each quantity has one name here and in a scenario's car table
    (``[[train.cars]]``, :func:`car_from_table`): the table key is the
    attribute path with ``_`` for ``.`` (``primary.stiffness`` is
    ``primary_stiffness``), except the wheelset's ``radius``, which the table
    calls ``wheel_radius``.

    Parameters
    ----------
    length : float
        Length over couplers, m (> 0; sets the spacing of consecutive cars).
    body_mass : float
        Car body (tare) mass without the bogies, kg (> 0).
    body_pitch_inertia : float
        Body pitch moment of inertia about its centre, kg m^2 (> 0).
    bogie_frame_mass : float
        Mass of one bogie frame, without its two wheelsets, kg (> 0).  The
        mass of the complete bogie is :attr:`bogie_mass_with_wheelsets`.
    bogie_pitch_inertia : float
        Pitch moment of inertia of one bogie frame about its centre (wheelsets
        not included), kg m^2 (> 0).
    wheelset : Wheelset
        The wheelsets (``radius``: wheel rolling radius, m; ``mass``: mass of
        one whole wheelset, kg).
    bogie_spacing : float
        Distance between the bogie centres, m (> axle_spacing).
    axle_spacing : float
        Distance between the two axles of a bogie, m (> 0; the wheelbase
        bogie_spacing + axle_spacing must fit in the length).
    primary : Suspension
        Primary suspension of one wheelset (both axle boxes together).
    secondary : Suspension
        Secondary suspension of one bogie (both sides together).
    bump_stop : BumpStop or None
        Optional secondary bump stop of one bogie (default: none).
    name : str
        Label, e.g. "motor" or "trailer" (default "").
    """

    length: float
    body_mass: float
    body_pitch_inertia: float
    bogie_frame_mass: float
    bogie_pitch_inertia: float
    wheelset: Wheelset
    bogie_spacing: float
    axle_spacing: float
    primary: Suspension
    secondary: Suspension
    bump_stop: BumpStop | None = None
    name: str = ""

    def __post_init__(self) -> None:
        v.positive("length", self.length)
        v.positive("body_mass", self.body_mass)
        v.positive("body_pitch_inertia", self.body_pitch_inertia)
        v.positive("bogie_frame_mass", self.bogie_frame_mass)
        v.positive("bogie_pitch_inertia", self.bogie_pitch_inertia)
        if not isinstance(self.wheelset, Wheelset):
            raise ValueError(f"wheelset = {self.wheelset!r}: must be a railvib.vehicle.Wheelset")
        v.positive("bogie_spacing", self.bogie_spacing)
        v.positive("axle_spacing", self.axle_spacing)
        for name in ("primary", "secondary"):
            if not isinstance(getattr(self, name), Suspension):
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be a railvib.vehicle.Suspension")
        if self.bump_stop is not None and not isinstance(self.bump_stop, BumpStop):
            raise ValueError(f"bump_stop = {self.bump_stop!r}: must be a railvib.vehicle.BumpStop or None")
        if not isinstance(self.name, str):
            raise ValueError(f"name = {self.name!r}: must be a string")
        if self.axle_spacing >= self.bogie_spacing:
            raise ValueError(f"axle_spacing = {self.axle_spacing!r}: must be < bogie_spacing = "
                             f"{self.bogie_spacing!r}")
        if self.bogie_spacing + self.axle_spacing > self.length:
            raise ValueError(f"bogie_spacing + axle_spacing = {self.bogie_spacing + self.axle_spacing!r}: "
                             f"the wheelbase must fit in the car length = {self.length!r}")

    @property
    def bogie_mass_with_wheelsets(self) -> float:
        """Mass of one complete bogie: its frame and its two wheelsets, kg."""
        return self.bogie_frame_mass + 2.0 * self.wheelset.mass

    @property
    def total_mass(self) -> float:
        """Body + 2 complete bogies (frames and wheelsets), kg."""
        return self.body_mass + 2.0 * self.bogie_mass_with_wheelsets

    @property
    def static_wheelset_load(self) -> float:
        """Static load of one wheelset on the rails, N: (body/4 + frame/2 + wheelset) g."""
        return (self.body_mass / 4.0 + self.bogie_frame_mass / 2.0 + self.wheelset.mass) * GRAVITY

    @property
    def axle_offsets(self) -> np.ndarray:
        """x of the four axles relative to the car centre, leading first, m."""
        b, a = 0.5 * self.bogie_spacing, 0.5 * self.axle_spacing
        return np.array([b + a, b - a, -b + a, -b - a])


@dataclass(frozen=True)
class Train:
    """A consist of cars, the first car leading (travelling towards +x).

    Parameters
    ----------
    cars : sequence of Car
    """

    cars: tuple[Car, ...]

    def __post_init__(self) -> None:
        try:
            cars = tuple(self.cars)
        except TypeError:
            raise ValueError(f"cars = {self.cars!r}: must be a sequence of railvib.vehicle.Car") from None
        if not cars:
            raise ValueError("cars = (): a train needs at least one car")
        for i, c in enumerate(cars):
            if not isinstance(c, Car):
                raise ValueError(f"cars[{i}] = {c!r}: must be a railvib.vehicle.Car")
        object.__setattr__(self, "cars", cars)

    @property
    def total_mass(self) -> float:
        """Mass of the whole train, kg."""
        return float(sum(c.total_mass for c in self.cars))

    @property
    def length(self) -> float:
        """Length over couplers, m."""
        return float(sum(c.length for c in self.cars))

    @property
    def car_centres(self) -> np.ndarray:
        """x of each car centre relative to the train front, m (negative)."""
        lengths = np.array([c.length for c in self.cars])
        return -(np.cumsum(lengths) - 0.5 * lengths)

    @property
    def axle_offsets(self) -> np.ndarray:
        """x of every axle relative to the train front, leading first, m (negative)."""
        return np.concatenate([x + c.axle_offsets for x, c in zip(self.car_centres, self.cars)])

    @property
    def axle_span(self) -> float:
        """Distance between the first and the last axle, m."""
        x = self.axle_offsets
        return float(x.max() - x.min())

    @property
    def n_wheelsets(self) -> int:
        return 4 * len(self.cars)

    @property
    def static_wheelset_loads(self) -> np.ndarray:
        """Static load of each wheelset (both wheels), N, leading first."""
        return np.repeat([c.static_wheelset_load for c in self.cars], 4)

    @property
    def wheelsets(self) -> tuple[Wheelset, ...]:
        return tuple(c.wheelset for c in self.cars for _ in range(4))


# ---------------------------------------------------------------------------
# A train from car tables of plain numbers (the scenario's [[train.cars]])
# ---------------------------------------------------------------------------

#: Primary suspension of one wheelset when a car table gives none: 2.0 MN/m and
#: 10 kN s/m (rubber primary, about 1 MN/m per axle box; assumed for the thesis
#: train, whose suspension the thesis does not give).
DEFAULT_PRIMARY = Suspension(stiffness=2.0e6, damping=1.0e4)
#: Secondary suspension of one bogie when a car table gives none: 1.0 MN/m and
#: 30 kN s/m (body bounce about 1.6 Hz for the thesis motor car).
DEFAULT_SECONDARY = Suspension(stiffness=1.0e6, damping=3.0e4)
#: Length of the uniform beam whose pitch inertia a bogie frame has when a car
#: table gives none, m (about the length of a two-axle bogie frame).
DEFAULT_BOGIE_FRAME_LENGTH = 2.6


def uniform_beam_pitch_inertia(mass: float, length: float) -> float:
    """Pitch moment of inertia of a uniform slender beam about its centre, kg m^2:
    ``mass * length**2 / 12`` (mass in kg, length in m)."""
    return mass * length**2 / 12.0


#: The keys of a car table (:func:`car_from_table`) that must be given: the
#: quantity each one is, in :class:`Car` terms.
CAR_TABLE_REQUIRED: Mapping[str, str] = {
    "length": "Car.length: length over couplers, m (> 0)",
    "bogie_spacing": "Car.bogie_spacing: distance between the bogie centres, m (> 0)",
    "axle_spacing": "Car.axle_spacing: distance between the two axles of a bogie, m (> 0)",
    "body_mass": "Car.body_mass: car body mass without the bogies, kg (> 0)",
    "bogie_frame_mass": "Car.bogie_frame_mass: mass of one bogie frame without its two "
                        "wheelsets, kg (> 0)",
    "wheelset_mass": "Car.wheelset.mass: mass of one whole wheelset, kg (> 0)",
    "wheel_radius": "Car.wheelset.radius: wheel rolling radius, m (> 0)",
}
#: The keys of a car table that may be left out, with their defaults.
CAR_TABLE_DEFAULTS: Mapping[str, str] = {
    "body_pitch_inertia": "body_mass * length^2 / 12 (uniform beam)",
    "bogie_pitch_inertia": f"bogie_frame_mass * ({DEFAULT_BOGIE_FRAME_LENGTH:g} m)^2 / 12 "
                           "(uniform beam of a bogie frame's length)",
    "primary_stiffness": f"{DEFAULT_PRIMARY.stiffness:g} N/m",
    "primary_damping": f"{DEFAULT_PRIMARY.damping:g} N s/m",
    "secondary_stiffness": f"{DEFAULT_SECONDARY.stiffness:g} N/m",
    "secondary_damping": f"{DEFAULT_SECONDARY.damping:g} N s/m",
    "bump_stop_clearance": "no bump stop (give it with bump_stop_stiffness)",
    "bump_stop_stiffness": "no bump stop (give it with bump_stop_clearance)",
    "name": "'' (no label)",
}
#: Every key of a car table.
CAR_TABLE_KEYS: tuple[str, ...] = tuple(CAR_TABLE_REQUIRED) + tuple(CAR_TABLE_DEFAULTS)

#: Names that a car quantity is not called (the complete bogie's mass is not an
#: input): the key to give instead, and what it is.
CAR_KEYS_NAMED_OTHERWISE: Mapping[str, tuple[str, str]] = {
    "bogie_mass": ("bogie_frame_mass", "the mass of one bogie frame without its two wheelsets, kg: "
                   "the complete bogie's mass minus 2 wheelset masses"),
}


def car_key_hint(key: str, keys) -> str:
    """A " (did you mean ...)" text for a key that is not one of ``keys``, or ''."""
    if key in CAR_KEYS_NAMED_OTHERWISE:
        instead, meaning = CAR_KEYS_NAMED_OTHERWISE[key]
        return f" (did you mean {instead!r}? It is {meaning})"
    close = difflib.get_close_matches(str(key), list(keys), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def car_from_table(table: Mapping[str, Any]) -> Car:
    """A :class:`Car` from a table of plain numbers (a scenario's ``[[train.cars]]``).

    The keys and the quantities they are (SI units; a key given as None is
    left out):

    - required: ``length``, ``bogie_spacing``, ``axle_spacing`` (m),
      ``body_mass`` (car body without the bogies, kg), ``bogie_frame_mass``
      (one bogie frame without its two wheelsets, kg), ``wheelset_mass`` (one
      whole wheelset, kg), ``wheel_radius`` (rolling radius, m);
    - optional, with their defaults: ``body_pitch_inertia`` (kg m^2; default
      ``body_mass * length^2 / 12``, a uniform beam), ``bogie_pitch_inertia``
      (one frame, kg m^2; default ``bogie_frame_mass * (2.6 m)^2 / 12``),
      ``primary_stiffness`` / ``primary_damping`` (one wheelset, N/m and
      N s/m; default 2.0e6 and 1.0e4, :data:`DEFAULT_PRIMARY`),
      ``secondary_stiffness`` / ``secondary_damping`` (one bogie; default
      1.0e6 and 3.0e4, :data:`DEFAULT_SECONDARY`), ``bump_stop_clearance``
      (m) with ``bump_stop_stiffness`` (N/m), both or neither (default: no
      bump stop), ``name`` (default '').

    The defaults are the assumptions behind the thesis train
    (:func:`convurt_car`), so a table with the thesis values gives the preset's
    car exactly.  Each key is the :class:`Car` attribute of the same name
    (``primary_stiffness`` is ``Car.primary.stiffness``, ``wheelset_mass`` is
    ``Car.wheelset.mass``), except ``wheel_radius``: ``Car.wheelset.radius``.

    Raises
    ------
    ValueError
        Naming the key, its value and what is allowed: an unknown or missing
        key, a value out of range, a bump stop given by half, a wheelbase
        that does not fit.
    """
    if not isinstance(table, Mapping):
        raise ValueError(f"car table = {table!r}: must be a mapping of the keys "
                         + ", ".join(CAR_TABLE_KEYS))
    given = {k: val for k, val in table.items() if val is not None}
    for key in given:
        if key not in CAR_TABLE_KEYS:
            raise ValueError(f"{key} = {given[key]!r}: not a key of a car table"
                             + car_key_hint(key, CAR_TABLE_KEYS)
                             + "; the keys are " + ", ".join(CAR_TABLE_KEYS))
    missing = [k for k in CAR_TABLE_REQUIRED if k not in given]
    if missing:
        raise ValueError("car table: missing " + "; ".join(f"{k} ({CAR_TABLE_REQUIRED[k]})"
                                                         for k in missing))
    num = {}
    for key in CAR_TABLE_KEYS:
        if key in given and key != "name":
            check = v.non_negative if key.endswith("_damping") or key == "bump_stop_clearance" \
                else v.positive
            num[key] = check(key, given[key])
    name = given.get("name", "")
    if not isinstance(name, str):
        raise ValueError(f"name = {name!r}: must be a string")
    bump = [k for k in ("bump_stop_clearance", "bump_stop_stiffness") if k in num]
    if len(bump) == 1:
        other = "bump_stop_stiffness" if bump[0] == "bump_stop_clearance" else "bump_stop_clearance"
        raise ValueError(f"{bump[0]} = {num[bump[0]]!r}: a bump stop needs {other} too "
                         "(give both, or neither for no bump stop)")
    return Car(
        length=num["length"],
        body_mass=num["body_mass"],
        body_pitch_inertia=num.get("body_pitch_inertia",
                                   uniform_beam_pitch_inertia(num["body_mass"], num["length"])),
        bogie_frame_mass=num["bogie_frame_mass"],
        bogie_pitch_inertia=num.get("bogie_pitch_inertia", uniform_beam_pitch_inertia(
            num["bogie_frame_mass"], DEFAULT_BOGIE_FRAME_LENGTH)),
        wheelset=Wheelset(radius=num["wheel_radius"], mass=num["wheelset_mass"]),
        bogie_spacing=num["bogie_spacing"],
        axle_spacing=num["axle_spacing"],
        primary=Suspension(num.get("primary_stiffness", DEFAULT_PRIMARY.stiffness),
                           num.get("primary_damping", DEFAULT_PRIMARY.damping)),
        secondary=Suspension(num.get("secondary_stiffness", DEFAULT_SECONDARY.stiffness),
                             num.get("secondary_damping", DEFAULT_SECONDARY.damping)),
        bump_stop=(BumpStop(num["bump_stop_clearance"], num["bump_stop_stiffness"])
                   if bump else None),
        name=name,
    )


def train_from_cars(cars) -> Train:
    """A :class:`Train` from car tables, the first car leading.

    Parameters
    ----------
    cars : sequence of mappings (see :func:`car_from_table`) or of :class:`Car`
        One item per car.

    Raises
    ------
    ValueError
        As :func:`car_from_table`, the key path prefixed by ``cars[i].``.
    """
    if isinstance(cars, (str, bytes, Mapping)):
        raise ValueError(f"cars = {cars!r}: must be a sequence of car tables (one mapping per car)")
    try:
        items = list(cars)
    except TypeError:
        raise ValueError(f"cars = {cars!r}: must be a sequence of car tables (one mapping per car)") from None
    if not items:
        raise ValueError("cars = []: a train needs at least one car")
    out = []
    for i, item in enumerate(items):
        if isinstance(item, Car):
            out.append(item)
            continue
        try:
            out.append(car_from_table(item))
        except ValueError as exc:
            msg = str(exc)
            sep = "." if re.match(r"^[A-Za-z_]\w* = ", msg) else ": "
            raise ValueError(f"cars[{i}]{sep}{msg}") from None
    return Train(tuple(out))


#: Bakerloo 1972-stock data of thesis appendix A (whole car): length over
#: couplers (m), tare mass = car body without bogies (kg), and the mass of one
#: complete bogie, its two wheelsets included (kg).
CONVURT_CAR_DATA = {
    "motor": dict(length=16.09, body_mass=15330.0, bogie_mass_with_wheelsets=6690.0),
    "trailer": dict(length=15.98, body_mass=10600.0, bogie_mass_with_wheelsets=4170.0),
}
#: Bogie centres and axle spacing of the test train (thesis appendix A), m.
CONVURT_BOGIE_SPACING = 10.34
CONVURT_AXLE_SPACING = 1.91


def convurt_car_table(car: str = "motor") -> dict:
    """The car table (:func:`car_from_table`) of a car of the Bakerloo test
    train: the thesis values only; the rest takes the car-table defaults."""
    car = v.one_of("car", car, tuple(CONVURT_CAR_DATA))
    data = CONVURT_CAR_DATA[car]
    wheelset = convurt_wheelset(car)
    return dict(
        length=data["length"],
        bogie_spacing=CONVURT_BOGIE_SPACING,
        axle_spacing=CONVURT_AXLE_SPACING,
        body_mass=data["body_mass"],
        bogie_frame_mass=data["bogie_mass_with_wheelsets"] - 2.0 * wheelset.mass,
        wheelset_mass=wheelset.mass,
        wheel_radius=wheelset.radius,
        name=car,
    )


def convurt_car(car: str = "motor", **overrides) -> Car:
    """A car of the 1972-stock Bakerloo test train (thesis appendix A).

    From the thesis: car length 16.09 m (motor) / 15.98 m (trailer), bogie
    centres 10.34 m, axles 1.91 m, wheel diameter 0.70 m, tare mass 15330 /
    10600 kg, bogie mass 6690 / 4170 kg, wheelset mass 1210 / 950 kg.

    Interpretation and assumptions (the thesis gives no other values; they are
    the defaults of :func:`car_from_table`):

    - the tare mass is the car body without bogies and each bogie mass includes
      its two wheelsets (so a motor car weighs 15330 + 2 * 6690 = 28710 kg,
      plausible for this stock); the bogie frame is 6690 - 2 * 1210 = 4270 kg
      (motor) and 4170 - 2 * 950 = 2270 kg (trailer), :attr:`Car.bogie_frame_mass`;
    - body pitch inertia ``body_mass * length^2 / 12`` (uniform beam);
    - bogie frame pitch inertia ``bogie_frame_mass * (2.6 m)^2 / 12``;
    - primary suspension 2.0 MN/m and 10 kN s/m per wheelset (rubber primary,
      about 1 MN/m per axle box), :data:`DEFAULT_PRIMARY`;
    - secondary suspension 1.0 MN/m and 30 kN s/m per bogie (body bounce about
      1.6 Hz for the motor car), :data:`DEFAULT_SECONDARY`;
    - no bump stop.

    Any field of :class:`Car` can be overridden by keyword, e.g.
    ``convurt_car("motor", primary=Suspension(3e6, 2e4))`` (the derived values
    above stay those of the thesis data).
    """
    base = car_from_table(convurt_car_table(car))
    fields = [f.name for f in dataclasses.fields(Car)]
    for key in overrides:
        if key not in fields:
            raise ValueError(f"overrides: {key} = {overrides[key]!r} is not a field of "
                             "railvib.vehicle.Car" + car_key_hint(key, fields)
                             + "; the fields are " + ", ".join(fields))
    return dataclasses.replace(base, **overrides)


def convurt_train(**overrides) -> Train:
    """The 7-car CONVURT test train (thesis appendix A): driving motor, trailer,
    two non-driving motors, two trailers, driving motor (see :func:`convurt_car`
    for the data and assumptions; ``overrides`` apply to every car).

    Note: with these car lengths the train is 112.30 m long (thesis: 112.29 m)
    and, with the bogies centred in the cars, its first and last axles are
    108.46 m apart (thesis: 108.33 m, i.e. the end overhangs are about 6 cm
    longer than centred bogies give; not modelled).
    """
    order = ("motor", "trailer", "motor", "motor", "trailer", "trailer", "motor")
    return Train(tuple(convurt_car(c, **overrides) for c in order))


def test_train_3car(**overrides) -> Train:
    """The 3-car train of the thesis simulations (ch. 2.1.2): two motor cars and
    one trailer (motor, trailer, motor), data as :func:`convurt_car`."""
    return Train(tuple(convurt_car(c, **overrides) for c in ("motor", "trailer", "motor")))


# pytest would collect a module-level function named test_*; it is not a test.
test_train_3car.__test__ = False  # type: ignore[attr-defined]
