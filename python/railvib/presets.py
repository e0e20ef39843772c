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
