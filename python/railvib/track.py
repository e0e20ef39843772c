"""Track: physical inputs and frequency-domain track receptances.

All stiffnesses, masses and loss factors of the pad, sleeper and support are
**per rail seat** (under one rail).  The vertical track models compute one rail;
:attr:`Track.rails` says how many rails the real track has, so that loads per
wheelset and forces to the ground can be split and summed.

Conventions (the same everywhere in railvib): SI units; harmonic time dependence
``exp(+1j * omega * t)``; hysteretic damping as complex stiffness ``k (1 + 1j eta)``
(and complex Young's and shear moduli for the rail); vertical displacement and
force positive downwards.  A receptance is displacement / force in m/N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from railvib import _validate as v

__all__ = [
    "Rail", "RailPad", "Sleeper", "Support", "Invert", "Track",
    "BEAM_THEORIES", "SUPPORT_POSITIONS", "RESONANCE_KINDS", "MIN_LOSS_FACTOR",
    "support_dynamic_stiffness", "bed_stiffness_per_length",
    "continuous_receptance", "discrete_receptance", "mobility", "track_resonance_frequency",
    "fe_receptance", "FE_ELEMENT_LENGTH", "FE_TRACK_LENGTH",
]


@dataclass(frozen=True)
class Rail:
    """A rail as a beam (vertical bending).

    Parameters
    ----------
    youngs_modulus : float
        Young's modulus E, Pa.
    second_moment_of_area : float
        Second moment of area about the horizontal axis (vertical bending), m^4.
    area : float
        Cross-section area, m^2.
    density : float
        Density, kg/m^3.
    poisson_ratio : float
        Poisson's ratio, -1 < nu < 0.5 (gives the shear modulus G = E / (2 (1 + nu))).
    shear_coefficient : float
        Timoshenko shear coefficient kappa (0 < kappa <= 1).
    loss_factor : float
        Rail loss factor, applied as complex E and G.
    """

    youngs_modulus: float
    second_moment_of_area: float
    area: float
    density: float
    poisson_ratio: float = 0.3
    shear_coefficient: float = 0.4
    loss_factor: float = 0.0

    def __post_init__(self) -> None:
        v.positive("youngs_modulus", self.youngs_modulus)
        v.positive("second_moment_of_area", self.second_moment_of_area)
        v.positive("area", self.area)
        v.positive("density", self.density)
        v.in_range("poisson_ratio", self.poisson_ratio, -1.0, 0.5,
                   lower_inclusive=False, upper_inclusive=False)
        v.in_range("shear_coefficient", self.shear_coefficient, 0.0, 1.0, lower_inclusive=False)
        v.non_negative("loss_factor", self.loss_factor)

    @property
    def mass_per_length(self) -> float:
        """Mass per unit length rho A, kg/m."""
        return self.density * self.area

    @property
    def bending_stiffness(self) -> float:
        """Bending stiffness E I, N m^2 (real part; the loss factor is separate)."""
        return self.youngs_modulus * self.second_moment_of_area

    @property
    def shear_modulus(self) -> float:
        """Shear modulus G = E / (2 (1 + nu)), Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class RailPad:
    """Rail pad (or fastening) per rail seat.

    Parameters
    ----------
    stiffness : float
        Vertical stiffness, N/m; ``math.inf`` for a rigid fastening (rail bolted
        to the sleeper, as on the Bakerloo line).
    loss_factor : float
        Loss factor of the pad (hysteretic).
    """

    stiffness: float
    loss_factor: float = 0.0

    def __post_init__(self) -> None:
        v.positive("pad.stiffness", self.stiffness, allow_inf=True)
        v.non_negative("pad.loss_factor", self.loss_factor)

    @property
    def rigid(self) -> bool:
        """True when the pad is rigid (infinite stiffness)."""
        return math.isinf(self.stiffness)


@dataclass(frozen=True)
class Sleeper:
    """Sleeper mass per rail seat, kg (half a two-rail sleeper)."""

    mass: float

    def __post_init__(self) -> None:
        v.positive("sleeper.mass", self.mass)


SUPPORT_KINDS = ("ballast", "sleeper_bed", "tunnel_invert", "slab")


@dataclass(frozen=True)
class Support:
    """Support under the sleeper per rail seat (ballast, sleeper bed, invert).

    Parameters
    ----------
    stiffness : float
        Vertical stiffness to rigid ground (or to the invert), N/m.
    loss_factor : float
        Loss factor (hysteretic).
    kind : str
        What the support represents: one of ``SUPPORT_KINDS``; descriptive only.
    """

    stiffness: float
    loss_factor: float = 0.0
    kind: str = "ballast"

    def __post_init__(self) -> None:
        v.positive("support.stiffness", self.stiffness)
        v.non_negative("support.loss_factor", self.loss_factor)
        v.one_of("support.kind", self.kind, SUPPORT_KINDS)


@dataclass(frozen=True)
class Invert:
    """A flexible support under the sleepers: a tunnel invert (or slab) as a beam.

    Modelled per rail, in the FE track only (:func:`fe_receptance` and the
    time-domain engine): an Euler-Bernoulli beam on the same nodes as the rail,
    on a distributed foundation to rigid ground (lumped at the beam nodes as
    ``foundation_stiffness * tributary length``); each sleeper's support spring
    joins the sleeper to the invert under it instead of rigid ground.

    Parameters
    ----------
    bending_stiffness : float
        Bending stiffness E I of the invert per rail, N m^2 (> 0).
    mass_per_length : float
        Mass per unit length of the invert per rail, kg/m (> 0).
    foundation_stiffness : float
        Stiffness per unit length of the foundation under the invert, from the
        invert to rigid ground, N/m^2 (> 0).
    loss_factor : float
        Loss factor of the invert beam (hysteretic; >= 0).
    foundation_loss_factor : float
        Loss factor of the foundation (hysteretic; >= 0).
    """

    bending_stiffness: float
    mass_per_length: float
    foundation_stiffness: float
    loss_factor: float = 0.0
    foundation_loss_factor: float = 0.0

    def __post_init__(self) -> None:
        v.positive("invert.bending_stiffness", self.bending_stiffness)
        v.positive("invert.mass_per_length", self.mass_per_length)
        v.positive("invert.foundation_stiffness", self.foundation_stiffness)
        v.non_negative("invert.loss_factor", self.loss_factor)
        v.non_negative("invert.foundation_loss_factor", self.foundation_loss_factor)


@dataclass(frozen=True)
class Track:
    """A ballasted or slab track modelled as one rail on discrete supports.

    Parameters
    ----------
    rail, pad, sleeper, support :
        The components; pad, sleeper and support are per rail seat.
    sleeper_spacing : float
        Distance between sleepers, m.
    rails : int
        Number of rails of the real track (1 or 2).  The vertical models compute
        one rail; with 2 rails each wheel carries half of its wheelset's load and
        the force a sleeper puts into the ground is the sum over both rail seats.
    invert : Invert, optional
        A flexible support under the sleepers (the support springs end on it);
        ``None`` (default): the supports stand on rigid ground.  Only the FE
        models (:func:`fe_receptance`, :mod:`railvib.timedomain`) take it into
        account; the analytical receptances raise NotImplementedError.
    """

    rail: Rail
    pad: RailPad
    sleeper: Sleeper
    support: Support
    sleeper_spacing: float
    rails: int = 2
    invert: Invert | None = None

    def __post_init__(self) -> None:
        if self.invert is not None and not isinstance(self.invert, Invert):
            raise ValueError(f"invert = {self.invert!r}: must be None or a railvib.track.Invert")
        for name, cls in (("rail", Rail), ("pad", RailPad), ("sleeper", Sleeper), ("support", Support)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be a railvib.track.{cls.__name__}")
        v.positive("sleeper_spacing", self.sleeper_spacing)
        if self.rails not in (1, 2):
            raise ValueError(f"rails = {self.rails!r}: must be 1 or 2")

    def pinned_pinned_frequency_eb(self) -> float:
        """Pinned-pinned frequency of an Euler-Bernoulli rail on rigid supports, Hz.

        f_pp = (pi / d)^2 sqrt(E I / m') / (2 pi), with d the sleeper spacing.
        The Timoshenko rail and the support flexibility lower it somewhat.
        """
        rail = self.rail
        return (math.pi / self.sleeper_spacing) ** 2 * math.sqrt(
            rail.bending_stiffness / rail.mass_per_length) / (2.0 * math.pi)


# ---------------------------------------------------------------------------
# Analytical track receptances (continuous and discrete supports)
# ---------------------------------------------------------------------------
#
# Rail as an infinite beam, w(x) downwards, load F exp(j omega t) at x = 0.
# Timoshenko:  kG A (w'' - phi') - s w + m' omega^2 w = -F delta(x)
#              E I phi'' + kG A (w' - phi) + rho I omega^2 phi = 0
# With w ~ exp(-j k x) the free waves satisfy k^4 + c2 k^2 + c3 = 0 with
#   c2 = -(rho I omega^2 / E I + (m' omega^2 - s) / kGA)
#   c3 = (m' omega^2 - s) (rho I omega^2 - kGA) / (E I kGA)
# (Euler-Bernoulli: c2 = 0, c3 = -(m' omega^2 - s) / E I).  The spectral
# receptance is W(k) = (E I k^2 + kGA - rho I omega^2) / (E I kGA (k^2 - k1^2)(k^2 - k2^2))
# and the residues of its inverse Fourier transform at the two roots with
# Im k < 0 give the Green's function
#   G(x) = sum_j A_j exp(-j k_j |x|),
#   A_j = -j (E I k_j^2 + kGA - rho I omega^2) / (E I kGA 2 k_j (k_j^2 - k_other^2)).
# Versus thesis eqs. 3.6-3.12: its c2 has the opposite sign, so its k_e, k_p
# (3.10-3.11) are decay exponents (the waves of 3.6 must read exp(-k |x|);
# exp(-j k |x|) as printed grows with |x|); u1 + u2 of 3.7-3.9 has the opposite
# overall sign (negative static receptance); and c2, c3 use a real kGA where
# 3.7 and c1 use the complex one.  Complex E and G are used consistently here.

BEAM_THEORIES = ("timoshenko", "euler_bernoulli")
SUPPORT_POSITIONS = ("midspan", "sleeper")
RESONANCE_KINDS = ("rail_and_sleeper", "sleeper", "rail_on_pad")

#: A loss factor of exactly zero is evaluated as this value: the limit of
#: vanishing damping.  It selects the outgoing / decaying waves unambiguously
#: and keeps the undamped bed away from its exact singularities; its effect on
#: a receptance is of relative order 1e-9 away from undamped resonances.
MIN_LOSS_FACTOR = 1e-9


def _complex_modulus(value: float, loss_factor: float) -> complex:
    return value * (1.0 + 1j * max(loss_factor, MIN_LOSS_FACTOR))


def _check_track(track: object) -> Track:
    if not isinstance(track, Track):
        raise ValueError(f"track = {track!r}: must be a railvib.track.Track")
    if track.invert is not None:
        raise NotImplementedError(
            "track.invert is set: the analytical track models assume supports on rigid ground; "
            "use railvib.track.fe_receptance (FE track on the invert) instead")
    return track


def support_dynamic_stiffness(track: Track, f: ArrayLike) -> np.ndarray:
    """Dynamic stiffness of one support (pad - sleeper mass - support), N/m.

    Thesis eq. 3.13: ``K = Kp (Kb - w^2 ms) / (Kp + Kb - w^2 ms)`` with the
    complex pad and support stiffnesses ``K (1 + 1j eta)``; for a rigid pad
    (``math.inf``) ``K = Kb - w^2 ms``.  Per rail seat.

    Parameters
    ----------
    track : Track
    f : array_like
        Frequencies, Hz (non-empty, finite, > 0).

    Returns
    -------
    ndarray of complex, shape (n_f,)
        Force on the rail per unit rail displacement at the rail seat, N/m.
    """
    track = _check_track(track)
    f = v.frequencies("f", f)
    omega2 = (2.0 * np.pi * f) ** 2
    k_support = _complex_modulus(track.support.stiffness, track.support.loss_factor)
    lower = k_support - omega2 * track.sleeper.mass
    if track.pad.rigid:
        return lower.astype(complex)
    k_pad = _complex_modulus(track.pad.stiffness, track.pad.loss_factor)
    return k_pad * lower / (k_pad + lower)


def bed_stiffness_per_length(track: Track, f: ArrayLike) -> np.ndarray:
    """Stiffness per metre of the continuous two-layer bed, N/m^2 (thesis eq. 3.1).

    Pad stiffness, sleeper mass and support stiffness smeared over the sleeper
    spacing: ``s = sp (sb - w^2 m's) / (sp + sb - w^2 m's)`` with
    ``sp = Kp / d``, ``sb = Kb / d``, ``m's = ms / d``, which is exactly
    :func:`support_dynamic_stiffness` divided by the spacing ``d``.
    """
    return support_dynamic_stiffness(track, f) / track.sleeper_spacing


def _wave_green(rail: Rail, omega: np.ndarray, foundation: np.ndarray, beam: str):
    """Free waves of the rail on a foundation ``s`` (N/m^2, complex, per omega).

    Returns ``(k, amp)``, both complex arrays of shape (n_f, 2), such that the
    displacement for a unit force at x = 0 is ``sum_j amp_j exp(-1j k_j |x|)``,
    with ``Im k_j < 0`` (decaying / outgoing for exp(+j omega t)).
    """
    ei = _complex_modulus(rail.bending_stiffness, rail.loss_factor)
    mass = rail.mass_per_length
    net = mass * omega**2 - foundation  # m' w^2 - s
    if beam == "euler_bernoulli":
        c2 = np.zeros_like(net)
        c3 = -net / ei
    else:
        kga = _complex_modulus(rail.shear_coefficient * rail.shear_modulus * rail.area,
                               rail.loss_factor)
        rot = rail.density * rail.second_moment_of_area * omega**2  # rho I w^2
        c2 = -(rot / ei + net / kga)
        c3 = net * (rot - kga) / (ei * kga)
    # Stable roots of t^2 + c2 t + c3 = 0 (t = k^2).
    disc = np.sqrt(c2 * c2 - 4.0 * c3)
    sign = np.where(np.real(np.conj(c2) * disc) >= 0.0, 1.0, -1.0)
    t1 = -0.5 * (c2 + sign * disc)
    t2 = c3 / t1
    k2 = np.stack([t1, t2], axis=-1)
    k = np.sqrt(k2)
    k = np.where(np.imag(k) > 0.0, -k, k)
    diff = np.stack([t1 - t2, t2 - t1], axis=-1)
    if beam == "euler_bernoulli":
        numerator = 1.0 / ei
    else:
        numerator = (ei * k2 + kga - rot[:, None]) / (ei * kga)
    amp = -1j * numerator / (2.0 * k * diff)
    return k, amp


def _check_beam(beam: str) -> str:
    return v.one_of("beam", beam, BEAM_THEORIES)


def continuous_receptance(track: Track, f: ArrayLike, x: ArrayLike = 0.0, beam: str = "timoshenko") -> np.ndarray:
    """Receptance of an infinite rail on a continuous two-layer bed, m/N.

    The rail (Timoshenko or Euler-Bernoulli beam, complex E and G with the rail
    loss factor) rests on the bed of :func:`bed_stiffness_per_length`: the pad,
    the sleeper mass and the support smeared per metre by dividing by
    ``track.sleeper_spacing`` (thesis eqs. 3.1-3.12, re-derived; a rigid pad puts
    the sleeper mass directly on the support).  Unit harmonic force at x = 0.

    Parameters
    ----------
    track : Track
    f : array_like
        Frequencies, Hz (non-empty, finite, > 0).
    x : float or array_like
        Distance(s) of the response point from the load point, m (the response
        is symmetric: |x| is used).  ``x = 0`` gives the point receptance.
    beam : {"timoshenko", "euler_bernoulli"}

    Returns
    -------
    ndarray of complex
        Shape (n_f,) for a scalar ``x``; shape (n_f, n_x) for a 1-D array ``x``
        (also for an array of length 1).  Displacement per force, m/N.
    """
    track = _check_track(track)
    f = v.frequencies("f", f)
    beam = _check_beam(beam)
    scalar_x = np.ndim(x) == 0
    if scalar_x:
        xs = np.array([v.finite("x", x)])
    else:
        xs = v.array("x", x)
    omega = 2.0 * np.pi * f
    k, amp = _wave_green(track.rail, omega, bed_stiffness_per_length(track, f), beam)
    dist = np.abs(xs)[None, :, None]
    out = np.sum(amp[:, None, :] * np.exp(-1j * k[:, None, :] * dist), axis=-1)
    return out[:, 0] if scalar_x else out


def _decaying_multiplier(c: np.ndarray) -> np.ndarray:
    """Root mu of mu^2 - c mu + 1 = 0 with |mu| < 1 (c = mu + 1/mu)."""
    root = np.sqrt(c * c - 4.0)
    big = np.where(np.abs(c + root) >= np.abs(c - root), c + root, c - root) / 2.0
    return 1.0 / big


def discrete_receptance(track: Track, f: ArrayLike, position: str = "midspan",
                        beam: str = "timoshenko") -> np.ndarray:
    """Point receptance of an infinite rail on periodic discrete supports, m/N.

    The rail (Timoshenko or Euler-Bernoulli, complex E and G) is free between
    supports every ``track.sleeper_spacing``; each support acts on the rail with
    the dynamic stiffness K of :func:`support_dynamic_stiffness` (thesis eq.
    3.13: pad, sleeper mass, support).  Load and response at the same point,
    above a sleeper or at midspan.

    Method (exact, no truncation): the rail displacement is the free-beam
    Green's function of the load plus those of the support reactions
    ``-K w_n``.  A Floquet-Bloch transform over the support index turns the
    infinite system into a scalar one per Bloch angle theta; the lattice sums of
    the two free-beam waves are geometric series in closed form, rational in
    ``c = 2 cos theta``, and the integral over theta is done in closed form by
    partial fractions with
    ``(1/2 pi) int dtheta / (c_p - 2 cos theta) = mu_p / (1 - mu_p^2)``,
    ``mu_p + 1/mu_p = c_p``, ``|mu_p| < 1``.  The poles ``c_p`` are the Floquet
    waves of the periodic track (``1 + K G^(c) = 0``) and, at midspan, also the
    free-beam waves.  The midspan response shows the pinned-pinned resonance.

    Parameters
    ----------
    track : Track
    f : array_like
        Frequencies, Hz (non-empty, finite, > 0).
    position : {"midspan", "sleeper"}
        Load and response point: halfway between two supports, or above one.
    beam : {"timoshenko", "euler_bernoulli"}

    Returns
    -------
    ndarray of complex, shape (n_f,)
        Displacement per force, m/N.
    """
    track = _check_track(track)
    f = v.frequencies("f", f)
    position = v.one_of("position", position, SUPPORT_POSITIONS)
    beam = _check_beam(beam)
    omega = 2.0 * np.pi * f
    spacing = track.sleeper_spacing
    k, amp = _wave_green(track.rail, omega, np.zeros_like(omega, dtype=complex), beam)
    stiff = support_dynamic_stiffness(track, f)[:, None]

    q = np.exp(-1j * k * spacing)            # wave multiplier over one bay, |q| < 1
    q_inv = np.exp(1j * k * spacing)
    gamma = q + q_inv                        # c-poles of the lattice sums
    # Lattice sum over supports: sum_p G(p d) exp(-j p theta) = sum_j at_j / (gamma_j - c)
    at = amp * (q_inv - q)
    g1, g2 = gamma[:, 0:1], gamma[:, 1:2]
    a1, a2 = at[:, 0:1], at[:, 1:2]
    # Floquet dispersion: P(c) = (g1 - c)(g2 - c) + K [a1 (g2 - c) + a2 (g1 - c)], monic in c.
    lin = -(g1 + g2) - stiff * (a1 + a2)
    const = g1 * g2 + stiff * (a1 * g2 + a2 * g1)
    disc = np.sqrt(lin * lin - 4.0 * const)
    sign = np.where(np.real(np.conj(lin) * disc) >= 0.0, 1.0, -1.0)
    r1 = -0.5 * (lin + sign * disc)
    r2 = const / r1
    floquet = np.concatenate([r1, r2], axis=1)          # (n_f, 2)

    if position == "sleeper":
        # w = (1/2pi) int N / P, N(c) = a1 (g2 - c) + a2 (g1 - c)
        poles = floquet
        numer = a1 * (g2 - poles) + a2 * (g1 - poles)
        residue = numer / (poles - poles[:, ::-1])
        mu = _decaying_multiplier(poles)
        return -np.sum(residue * mu / (1.0 - mu * mu), axis=1)

    # midspan: w = G(0) - (1/2pi) int K (2 + c) M^2 / (Q P),
    # M(c) = b1 (g2 - c) + b2 (g1 - c), Q(c) = (c - g1)(c - g2)
    bt = amp * (np.exp(0.5j * k * spacing) - np.exp(-0.5j * k * spacing))
    b1, b2 = bt[:, 0:1], bt[:, 1:2]
    poles = np.concatenate([gamma, floquet], axis=1)    # (n_f, 4)
    mu = np.concatenate([q, _decaying_multiplier(floquet)], axis=1)
    mvals = b1 * (g2 - poles) + b2 * (g1 - poles)
    numer = stiff * (2.0 + poles) * mvals * mvals
    denom = np.ones_like(poles)
    for other in range(4):
        delta = poles - poles[:, other:other + 1]
        delta[:, other] = 1.0
        denom = denom * delta
    residue = numer / denom
    g0 = np.sum(amp, axis=1)
    return g0 + np.sum(residue * mu / (1.0 - mu * mu), axis=1)


def mobility(f: ArrayLike, receptance: ArrayLike) -> np.ndarray:
    """Mobility from receptance, ``Y = 1j * 2 pi f * alpha``, m/s/N.

    Works for point and transfer receptances alike.

    Parameters
    ----------
    f : array_like
        Frequencies, Hz, shape (n_f,) (non-empty, finite, > 0).
    receptance : array_like
        Complex receptance, m/N, with frequency on the first axis: shape
        (n_f,) or (n_f, ...); the factor ``1j omega`` is broadcast over the
        trailing axes (e.g. the distances of :func:`continuous_receptance`).

    Returns
    -------
    ndarray of complex, same shape as ``receptance``.
    """
    f = v.frequencies("f", f)
    rec = v.array("receptance", receptance, ndim=None, dtype=complex)
    if rec.ndim == 0 or rec.shape[0] != f.size:
        raise ValueError(f"receptance = array of shape {rec.shape}: its first axis must have "
                         f"the length of f ({f.size})")
    omega = 2.0 * np.pi * f
    return 1j * omega.reshape((-1,) + (1,) * (rec.ndim - 1)) * rec


def track_resonance_frequency(track: Track, kind: str = "rail_and_sleeper") -> float:
    """Undamped track resonance frequency, Hz (real stiffnesses, loss factors ignored).

    Parameters
    ----------
    track : Track
    kind : {"rail_and_sleeper", "sleeper", "rail_on_pad"}
        - ``"rail_and_sleeper"`` (default): the track resonance proper, the
          lower natural frequency of the rail (mass per metre m'r) and the sleeper
          mass per metre ``ms / d`` moving together in phase along the track, on
          the pad ``Kp / d`` and support ``Kb / d`` per metre (the cut-on of the
          continuously supported rail, where its receptance peaks); for a rigid
          pad ``sqrt(Kb / (m'r d + ms)) / (2 pi)``.
        - ``"sleeper"``: the sleeper mass on its support,
          ``sqrt(Kb / ms) / (2 pi)`` (thesis eq. 3.4: where the bed stiffness of
          eq. 3.1 vanishes).
        - ``"rail_on_pad"``: the upper natural frequency of the same two-mass
          system (rail bouncing on the pads against the sleepers); ``math.inf``
          for a rigid pad.
    """
    track = _check_track(track)
    kind = v.one_of("kind", kind, RESONANCE_KINDS)
    spacing = track.sleeper_spacing
    k_b = track.support.stiffness
    m_s = track.sleeper.mass
    if kind == "sleeper":
        return math.sqrt(k_b / m_s) / (2.0 * math.pi)
    m_r = track.rail.mass_per_length * spacing          # rail mass per bay, kg
    if track.pad.rigid:
        if kind == "rail_on_pad":
            return math.inf
        return math.sqrt(k_b / (m_r + m_s)) / (2.0 * math.pi)
    k_p = track.pad.stiffness
    # det([[k_p - w2 m_r, -k_p], [-k_p, k_p + k_b - w2 m_s]]) = 0, quadratic in w2
    a = m_r * m_s
    b = -(k_p * m_s + (k_p + k_b) * m_r)
    c = k_p * k_b
    root = math.sqrt(b * b - 4.0 * a * c)
    upper = (-b + root) / (2.0 * a)
    lower = c / (a * upper)
    w2 = lower if kind == "rail_and_sleeper" else upper
    return math.sqrt(w2) / (2.0 * math.pi)


# --- Finite-element track (Rust core) ---------------------------------------

#: Default rail element length of the FE track, m (half the thesis' 1.016 m spacing).
FE_ELEMENT_LENGTH = 0.508
#: Default length of the FE track for receptances, m (thesis ch. 3.1.1).
FE_TRACK_LENGTH = 48.768


def _fe_params(track: Track, element_length: float, length: float) -> dict[str, float]:
    """The parameter dict of the Rust FE track (railvib._core) for ``track``.

    Loss factors are passed as hysteretic; dashpots are zero here (the
    time-domain engine converts loss factors to viscous dashpots itself).
    The ``invert_*`` keys are present only when the track has an invert.
    """
    rail = track.rail
    params = {
        "rail_bending_stiffness": rail.bending_stiffness,
        "rail_mass_per_length": rail.mass_per_length,
        "rail_loss_factor": rail.loss_factor,
        "pad_stiffness": track.pad.stiffness,
        "pad_loss_factor": track.pad.loss_factor,
        "pad_dashpot": 0.0,
        "sleeper_mass": track.sleeper.mass,
        "support_stiffness": track.support.stiffness,
        "support_loss_factor": track.support.loss_factor,
        "support_dashpot": 0.0,
        "sleeper_spacing": track.sleeper_spacing,
        "element_length": v.positive("element_length", element_length),
        "length": v.positive("length", length),
    }
    if track.invert is not None:
        inv = track.invert
        params.update({
            "invert_bending_stiffness": inv.bending_stiffness,
            "invert_mass_per_length": inv.mass_per_length,
            "invert_foundation_stiffness": inv.foundation_stiffness,
            "invert_loss_factor": inv.loss_factor,
            "invert_foundation_loss_factor": inv.foundation_loss_factor,
        })
    return params


def _check_fe_memory(track: Track, params: dict, n_outputs: int) -> None:
    """Refuse (ValueError naming ``length`` or ``element_length``) an FE track
    whose matrices cannot fit in the available memory: about 10 kB per dof for
    the model and as much per worker thread (one per core) for its sparse
    factorisation."""
    import os

    from railvib import _memory

    n_nodes = round(params["length"] / params["element_length"]) + 1
    n_sleepers = round(params["length"] / track.sleeper_spacing) + 1
    n_dofs = (2 if track.invert is None else 4) * n_nodes + (0 if track.pad.rigid else n_sleepers)
    needed = n_dofs * _memory.FE_BYTES_PER_DOF * (1 + (os.cpu_count() or 1)) + 16.0 * n_outputs
    name, value = (("element_length", params["element_length"]) if params["element_length"] < 0.05
                   else ("length", params["length"]))
    _memory.check_fits(name, value, needed,
                       f"FE track of {n_dofs} dofs ({params['length']:.6g} m rail, "
                       f"{params['element_length']:.4g} m elements)",
                       "use a shorter rail (length) or longer elements (element_length)")


def fe_receptance(
    track: Track,
    f: ArrayLike,
    position: str = "midspan",
    length: float = FE_TRACK_LENGTH,
    *,
    element_length: float = FE_ELEMENT_LENGTH,
    response_distance: ArrayLike = 0.0,
    damping: str = "hysteretic",
    reference_frequency: float | None = None,
):
    """Receptance of a finite FE track excited at its middle, m/N.

    Euler-Bernoulli rail elements of ``element_length`` (the sleeper spacing must
    be a whole number of elements), a lumped sleeper mass on its pad and support
    springs at every sleeper (to rigid ground, or to the invert beam on its
    foundation when ``track.invert`` is given), free rail ends.  The rail is ``length`` long (a
    whole number of sleeper spacings) and the unit force acts at the sleeper
    nearest the middle (``position="sleeper"``) or midway between the two
    sleepers either side of the middle (``"midspan"``).  The matrices are the
    ones the time-domain engine steps; they are assembled sparse in Rust and
    solved per frequency (frequencies run in parallel, GIL released).

    Parameters
    ----------
    track : Track
    f : array_like
        Frequencies, Hz (> 0).
    position : {"midspan", "sleeper"}
    length : float
        Rail length, m (default 48.768 m as in the thesis).
    element_length : float
        Rail element length, m (default 0.508 m).
    response_distance : float or array_like
        Distance(s) of the response point(s) from the load point along the rail,
        m (0 for the point receptance; may be negative).
    damping : {"hysteretic", "viscous"}
        Loss factors as complex stiffness, or as dashpots eta k / omega_ref.
    reference_frequency : float, optional
        The frequency f_ref (Hz) of omega_ref for the viscous model.

    Returns
    -------
    complex ndarray, shape (n_f,) for a scalar ``response_distance``, else (n_f, n_x).
    """
    import numpy as np

    from railvib import _core

    f = v.frequencies("f", f)
    v.one_of("position", position, ("midspan", "sleeper"))
    v.one_of("damping", damping, ("hysteretic", "viscous"))
    params = _fe_params(track, element_length, length)
    _check_fe_memory(track, params, f.size * max(1, np.size(response_distance)))
    _, sleeper_list = _core.fe_track_layout(params)
    sleeper_x = np.asarray(sleeper_list)
    middle = sleeper_x[np.argmin(np.abs(sleeper_x - 0.5 * params["length"]))]
    force_x = middle if position == "sleeper" else middle + 0.5 * track.sleeper_spacing
    scalar = np.ndim(response_distance) == 0
    distance = v.array("response_distance", response_distance)
    response_x = force_x + distance
    if np.any((response_x < 0) | (response_x > params["length"])):
        raise ValueError(
            f"response_distance = {response_distance!r}: the response points must lie on the "
            f"{params['length']} m rail (load at x = {force_x} m)")
    alpha = _core.fe_track_receptance(
        params, f, float(force_x), response_x, damping, reference_frequency)
    return alpha[:, 0] if scalar else alpha
