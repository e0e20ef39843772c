"""Built-in inputs from the thesis (CONVURT / Bakerloo line, thesis appendix A).

Every preset is a function returning a fresh frozen dataclass, so a user can
start from it and override fields with :func:`dataclasses.replace`.
"""

from __future__ import annotations

import math

from railvib.track import Rail, RailPad, Sleeper, Support, Track
from railvib.vehicle import GRAVITY, convurt_wheel, convurt_wheelset

__all__ = ["convurt_rail", "convurt_track", "convurt_wheel", "convurt_wheelset", "ground",
           "convurt_static_wheel_load"]

#: Sleeper spacing used in the thesis FE model, m (nominal on site: 0.95 m).
CONVURT_MODEL_SLEEPER_SPACING = 1.016

#: Thesis appendix A, 1972-stock motor car: tare (body) mass and the mass of one
#: bogie (wheelsets included), kg; two bogies, four wheelsets, eight wheels.
CONVURT_MOTOR_CAR_BODY_MASS = 15330.0
CONVURT_MOTOR_CAR_BOGIE_MASS = 6690.0

#: Transverse radius of the bullhead rail head crown used for the contact, m (12 in).
CONVURT_RAIL_HEAD_RADIUS = 0.3048


def convurt_static_wheel_load() -> float:
    """Static load of one wheel of the 1972-stock motor car on the rail, N.

    Thesis appendix A: tare mass 15330 kg, bogie mass 6690 kg, wheelset 1210 kg.
    Assumption: the tare mass is that of the car body and each of the two bogies
    (with its two wheelsets) weighs 6690 kg, so the car weighs
    15330 + 2 x 6690 = 28710 kg (consistent with the ~28 t of a real 1972-stock
    driving motor car), shared equally by its 8 wheels:
    28710 x 9.80665 / 8 = 35.2 kN.  No passengers.
    """
    car_mass = CONVURT_MOTOR_CAR_BODY_MASS + 2.0 * CONVURT_MOTOR_CAR_BOGIE_MASS
    return car_mass * GRAVITY / 8.0


def convurt_rail() -> Rail:
    """47 kg/m bullhead rail of the Bakerloo line (thesis table A.1).

    E = 2.06e11 Pa, A = 5490e-6 m^2, rho = 7800 kg/m^3, nu = 0.3,
    I = 1.602e-5 m^4 for vertical bending.

    The thesis table prints J22 = 1602e-12 m^4; that is a units slip: the rail's
    second moment of area is 1602 cm^4 = 1.602e-5 m^4, which gives the measured
    380 Hz pinned-pinned resonance at the 0.95-1.016 m sleeper spacing (1602e-12
    m^4 would put it near 4 Hz).  Shear coefficient 0.4 and loss factor 0.2 as in
    thesis table 3.1.
    """
    return Rail(
        youngs_modulus=2.06e11,
        second_moment_of_area=1.602e-5,
        area=5490e-6,
        density=7800.0,
        poisson_ratio=0.3,
        shear_coefficient=0.4,
        loss_factor=0.2,
    )


def convurt_track(sleeper_spacing: float = CONVURT_MODEL_SLEEPER_SPACING) -> Track:
    """Bakerloo-line track of the CONVURT project (thesis ch. 3.1 and appendix A).

    Per rail seat:

    - rail: :func:`convurt_rail` (47 kg bullhead);
    - pad: none, the rail sits in cast-iron chairs on the timber sleeper:
      rigid (``math.inf``);
    - sleeper: 70 kg (thesis table A.1, m's = 70 / 1.016 = 68.9 kg/m in table 3.1);
    - support: the local resilience of the hard Jarrah timber sleeper on the
      concrete slab, about 70 kN/mm (appendix A), loss factor 1.2 as the thesis
      uses for this layer (table 3.1, "ballast loss factor");
    - sleeper spacing 1.016 m as in the thesis model (nominal on site 0.95 m).

    Thesis table 3.1 lists 4.3e7 N/m^2 for the bed of its continuous model,
    which is not 70 kN/mm / 1.016 m = 6.9e7 N/m^2; railvib takes the
    per-sleeper value of appendix A as the input, and its continuous model smears
    it over the sleeper spacing.
    """
    return Track(
        rail=convurt_rail(),
        pad=RailPad(stiffness=math.inf, loss_factor=0.0),
        sleeper=Sleeper(mass=70.0),
        support=Support(stiffness=7.0e7, loss_factor=1.2, kind="sleeper_bed"),
        sleeper_spacing=sleeper_spacing,
        rails=2,
    )


def ground(name: str, **options):
    """A ground of the thesis by name (see :func:`railvib.ground.preset_names`).

    "soft", "stiff", "two_layer" (3 m soft over stiff), "horstwalde",
    "london_clay" (thesis ch. 4 and appendix A, table A.3; needs
    ``upper_layer_thickness``, which the thesis does not give).
    """
    from railvib.ground._presets import ground as _ground

    return _ground(name, **options)


# --- Trains of the time-domain engine (defined in railvib.vehicle) ---

from railvib.vehicle import convurt_car, convurt_train, test_train_3car  # noqa: E402

__all__ += ["convurt_car", "convurt_train", "test_train_3car"]


# --- Tunnels (FE lining coupled to the BE ground, railvib.ground.febe25d) ---


def pip_tunnel(ground: str = "full_space", n_around: int = 48, n_through: int = 1, depth: float = 20.0,
               surface_element_length: float = 0.5, surface_width: float = 60.0):
    """The Pipe-in-Pipe reference tunnel of the literature (Forrest & Hunt 2006).

    Inner radius 2.75 m, a 0.25 m concrete lining (E 50 GPa, nu 0.3,
    2500 kg/m^3, loss factor 0.03) in soil with cp 944 m/s, cs 309 m/s,
    2000 kg/m^3, loss factor 0.1; ``ground="full_space"`` or
    ``"half_space"`` (axis ``depth`` m below a free surface meshed over
    ``surface_width`` m with ``surface_element_length`` m elements: the
    default 0.5 m meets 8 nodes per shear wavelength up to 80 Hz).
    ``n_around`` elements around (48: 10 nodes per shear wavelength of the
    soil at 150 Hz on the lining's outer surface).  Returns a
    :class:`railvib.ground.febe25d.Model` loaded at the invert.
    """
    from railvib import _validate as v
    from railvib.ground import febe25d as fb

    ground = v.one_of("ground", ground, ("full_space", "half_space"))
    lining = fb.SolidMaterial(young=50e9, poisson=0.3, density=2500.0, loss_factor=0.03)
    soil = pip_tunnel_soil()
    return fb.lined_tunnel(2.75, 0.25, lining, soil, n_around=n_around, n_through=n_through,
                           depth=None if ground == "full_space" else depth,
                           surface_element_length=surface_element_length, surface_width=surface_width)


#: The concrete of the CONVURT tunnel's invert (thesis table A.2: E 3.5e10 Pa, nu 0.28, 2000 kg/m^3;
#: the loss factor, not in the thesis, assumed 0.02).
CONVURT_INVERT_CONCRETE = (3.5e10, 0.28, 2000.0, 0.02)


def convurt_tunnel(depth: float = 28.0, wall_thickness: float = 0.022, wall_density: float = 7200.0,
                   n_around: int = 32, surface_element_length: float = 0.5, surface_width: float = 60.0,
                   full_space: bool = False, invert_height: float = 0.5):
    """The CONVURT tunnel of the thesis (app. A): a cast-iron lining of external radius
    1.953 m, 0.022 m thick (table A.2: E 1.2e11 Pa, nu 0.3, 7200 kg/m^3), its axis
    ``depth`` m (about 28 m) deep in the deep London-clay layer of table A.3 (cp 1571,
    cs 220 m/s, 1980 kg/m^3, loss factor 2 x 0.039).

    ``wall_thickness`` and ``wall_density`` give the equivalent wall of thesis 4.2.3 (the
    thickness grows inwards from the external radius).  The lining's loss factor is not
    in the thesis: 0.02 is used.  The concrete invert (table A.2: E 3.5e10 Pa, nu 0.28,
    2000 kg/m^3, loss factor assumed 0.02) fills the bottom of the lining up to a flat top
    ``invert_height`` m above the lowest point of the inner surface (0.5 m by default: the
    thesis shows the invert only on a drawing, fig. A.2, without its dimensions; the height
    used is the nearest lining node's, in the model's description; 0: no invert); the load
    point is then the centre of the invert's top.  Not modelled: the upper soil layer (the
    tunnel is in a homogeneous half-space, or a full space with ``full_space=True``).
    """
    from railvib import _validate as v
    from railvib.ground import febe25d as fb

    t = v.positive("wall_thickness", wall_thickness)
    if not t < 1.953:
        v._fail("wall_thickness", t, "must be < the external radius 1.953 m")
    lining = fb.SolidMaterial(young=1.2e11, poisson=0.3, density=v.positive("wall_density", wall_density),
                              loss_factor=0.02)
    soil = convurt_tunnel_soil()
    invert_height = v.non_negative("invert_height", invert_height)
    e, nu, rho, eta = CONVURT_INVERT_CONCRETE
    invert = (invert_height, fb.SolidMaterial(e, nu, rho, eta)) if invert_height > 0 else None
    return fb.lined_tunnel(1.953 - t, t, lining, soil, n_around=n_around, n_through=1,
                           depth=None if full_space else depth, surface_element_length=surface_element_length,
                           surface_width=surface_width, invert=invert)


def pip_tunnel_soil():
    """The soil of the Pipe-in-Pipe reference tunnel: cp 944 m/s, cs 309 m/s, 2000 kg/m^3,
    loss factor 0.1 (a :class:`railvib.ground.Layer`, the half-space)."""
    from railvib.ground import Layer

    return Layer(None, cp=944.0, cs=309.0, rho=2000.0, loss_factor=0.1)


def convurt_tunnel_soil():
    """The soil of the CONVURT tunnel: the deep London-clay layer of thesis table A.3, cp
    1571 m/s, cs 220 m/s, 1980 kg/m^3, loss factor 2 x 0.039 (a :class:`railvib.ground.Layer`)."""
    from railvib.ground import Layer

    return Layer(None, cp=1571.0, cs=220.0, rho=1980.0, loss_factor=2 * 0.039)


__all__ += ["pip_tunnel", "convurt_tunnel", "pip_tunnel_soil", "convurt_tunnel_soil"]
