"""Physical parameters of the powered solid-axle wheelset and of the vehicle share it drives.

Symbols follow the seed paper (Hussain, Mei et al., "Multiple model based real time estimation of wheel-rail
contact conditions", eqs. 1-16). The defaults are the wheelset of the Mei-Goodall-Hussain studies; where a
value is not printed in those papers it is derived from a standard, and the comment says how. Every value is
in SI units. ``docs/model.md`` lists the same table with its sources.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np

from ..errors import ParameterError

#: Lowest forward speed the plant accepts, m/s. The creepages (eqs. 1-3) divide by v and the steady creep laws
#: assume the contact patch is renewed much faster than the creep forces change; near standstill both fail
#: (the transient creep regime, relaxation length of the order of the patch size, ~1 cm), so we stop at
#: walking pace.
MIN_SPEED = 2.0

#: Highest forward speed the plant accepts, m/s (360 km/h, the top of TSI high-speed operation). Above it the
#: single-wheelset model without aerodynamics and flange contact stops being a credible description.
MAX_SPEED = 100.0

STANDARD_GRAVITY = 9.80665  # m/s^2, ISO 80000-3


@dataclass(frozen=True)
class WheelsetParams:
    """Wheelset and vehicle parameters (SI units).

    Sources (see ``docs/model.md`` for the full table):
    [M]  T.X. Mei & R.M. Goodall, "Practical strategies for controlling railway wheelsets independently
         rotating wheels", J. Dyn. Sys. Meas. Control 125 (2003); and Mei & Goodall, "Recent development in
         active steering of railway vehicles", Vehicle System Dynamics 39 (2003): m_w, I_w, L_g, gamma.
    [H]  I. Hussain, T.X. Mei & R.T. Ritchings, "Estimation of wheel-rail contact conditions and adhesion
         using the multiple model approach", Vehicle System Dynamics 51(1) (2013): r_o, wheel spin inertias,
         normal load, speed.
    [E]  EN 15663 / UIC 700 axle-load classes: a 12 t axle (C2-class passenger vehicle) gives the normal load.
    [A]  Shaft torsion from the elastic formula K_s = G J / l for a 200 mm steel axle (G = 81 GPa, l = 1.5 m).
    """

    wheelset_mass: float = 1250.0
    """m_w, kg: wheelset mass in lateral motion [M]."""
    yaw_inertia: float = 700.0
    """I_w, kg m^2: wheelset yaw moment of inertia [M]."""
    wheel_radius: float = 0.5
    """r_o, m: nominal rolling radius [H]."""
    half_gauge: float = 0.7
    """L_g, m: half the lateral distance between the two contact points, ~1.435 m gauge / 2 [M]."""
    conicity: float = 0.2
    """gamma, -: effective conicity of the wheel profile [M]."""
    yaw_stiffness: float = 1.0e7
    """k_w, N m/rad: yaw stiffness of the primary longitudinal suspension, 2 k_x b^2 with k_x = 5 MN/m per
    axlebox and b = 1.0 m half the axlebox spacing [M]. With it the eq. 14 wheelset is stable up to about
    120 m/s at dry-rail creep coefficients, above MAX_SPEED (checked in tests/physics/test_linear.py)."""
    wheel_inertia_left: float = 100.0
    """I_L, kg m^2: spin inertia of the left wheel with its half of the axle [H]."""
    wheel_inertia_right: float = 100.0
    """I_R, kg m^2: spin inertia of the right (driven) wheel with its half of the axle and the motor rotor
    referred through the gearbox [H]."""
    shaft_stiffness: float = 8.5e6
    """K_s, N m/rad: torsional stiffness of the axle between the two wheels [A]."""
    normal_load: float = 58.84e3
    """N, N: vertical load on each wheel, half of a 12 t axle load [E]."""
    vehicle_mass: float = 60.0e3
    """M_v, kg: vehicle mass that this wheelset accelerates (eq. 5), i.e. train mass per powered axle: a
    four-axle 80 t locomotive hauling 160 t of coaches, 240 t over 4 powered axles. At the peak of dry rail
    (0.4) it accelerates at 0.8 m/s^2, a typical upper bound for passenger trains."""
    speed: float = 20.0
    """v, m/s: nominal forward speed, the initial speed of a simulation and the speed filters are designed
    at [H]."""

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ParameterError(f"{field.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{field.name} must be finite, got {value!r}")
            if value <= 0.0:
                raise ParameterError(f"{field.name} must be positive, got {value!r}")
        if not MIN_SPEED <= self.speed <= MAX_SPEED:
            raise ParameterError(f"speed must lie in [{MIN_SPEED}, {MAX_SPEED}] m/s, got {self.speed!r}")

    def replace(self, **changes: float) -> "WheelsetParams":
        """A copy with some fields changed (validated like the original)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            valid = ", ".join(f.name for f in fields(self))
            raise ParameterError(f"unknown parameter(s) {sorted(unknown)}; valid names: {valid}")
        return dataclasses.replace(self, **changes)

    def as_array(self) -> np.ndarray:
        """The fields as a float64 vector in declaration order (the layout the compiled plant reads)."""
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=np.float64)

    @property
    def kinematic_wavelength(self) -> float:
        """Klingel wavelength 2 pi sqrt(r_o L_g / gamma) of the free wheelset's hunting motion, m."""
        return 2.0 * math.pi * math.sqrt(self.wheel_radius * self.half_gauge / self.conicity)


#: Index of each field in :meth:`WheelsetParams.as_array`, for the compiled plant.
PARAM_INDEX = {f.name: i for i, f in enumerate(fields(WheelsetParams))}
