"""eVTOL energy model of Li & Liu 2022 (002), section 2, with ISA density (eqs. 3-4).

Battery power in the two phases of the paper:

    P1 = 1/(eta_P eta_M eta_ESC) * (1/2 rho V^3 S C_D0 + 2 k M^2 g^2 / (rho S V))   (eq. 1, wing-borne)
    P2 = 1/(eta_P eta_M eta_ESC) * sqrt((M g)^3 / (2 rho A kappa))                 (eq. 2, rotor-borne)

Regime rule (the paper flies only pure vertical and pure horizontal phases; playback feeds any mix):
- horizontal airspeed v_h >= transition_speed_mps: wing-borne, eq. (1) at V = v_h, plus the climb
  work M g v_z / eta when ``wing_climb_work`` (beyond the paper; a descent lowers the power, never
  below 0 — no energy recovery);
- v_h < transition_speed_mps (hover, slow flight, take-off, landing): rotor-borne, eq. (2),
  independent of v_h and v_z as in the paper (which uses eq. 2 for both the climb at V_T and the
  descent at V_L); ``rotor_climb_work`` adds M g v_z / eta in a climb (off in the preset so that
  Tables 8-9 are reproduced).
eq. (1) has a 1/V term and is undefined at hover; the transition rule keeps it away from V = 0,
so transition_speed_mps must be > 0.

Findings (see docs/energy.md): S of eq. (1) is not in Table 1; the text under eq. (2) calls A the
"reference horizontal windward area", so S = A = 1.313 m^2 (``wing_area_m2`` = None means S = A).
Tables 8-9 come out with eta_P eta_M eta_ESC = 0.5 rather than 0.8^3 = 0.512: the preset keeps
eta_P = eta_M = 0.8 and sets eta_ESC = 0.78125.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ._common import check_payload, flight_inputs, out, param, params_dict, validate_params
from .isa import isa_density

T1 = "002 Table 1"


@dataclass(frozen=True)
class Li2022EVTOL:
    name: str = "li2022-evtol"
    payload_kg: float = 0.0
    empty_mass_kg: float = param(6.2, check="pos", unit="kg", source=T1 + " (M, total take-off mass)")
    disc_area_m2: float = param(1.313, check="pos", unit="m^2", source=T1 + " (A, rotor disc area)")
    wing_area_m2: float | None = param(None, check="opt_pos", unit="m^2",
                                       source="002 text under eq. 2: S = A (None)")
    cd0: float = param(0.015, check="pos", unit="-", source=T1 + " (C_D0)")
    induced_drag_factor: float = param(0.13, check="pos", unit="-", source=T1 + " (k)")
    kappa: float = param(0.94, check="pos", unit="-", source=T1 + " (kappa, 0.9-0.94 under eq. 2)")
    eta_p: float = param(0.8, check="eff", unit="-", source=T1 + " (eta_P)")
    eta_m: float = param(0.8, check="eff", unit="-", source=T1 + " (eta_M)")
    eta_esc: float = param(0.78125, check="eff", unit="-",
                           source="fitted to Tables 8-9 (product 0.5); Table 1 prints 0.8")
    g_mps2: float = param(9.8, check="pos", unit="m/s^2", source=T1 + " (g)")
    cruise_speed_mps: float = param(15.0, check="pos", unit="m/s", source=T1 + " (V_C)")
    takeoff_speed_mps: float = param(5.0, check="pos", unit="m/s", source=T1 + " (V_T)")
    landing_speed_mps: float = param(5.0, check="pos", unit="m/s", source=T1 + " (V_L)")
    transition_speed_mps: float = param(10.0, check="pos", unit="m/s",
                                        source="not in 002: below it the vehicle flies on its rotors")
    max_speed_mps: float = param(20.0, check="pos", unit="m/s",
                                 source="not in 002: upper end of speed searches and curves")
    wing_climb_work: bool = param(True, check="bool", source="beyond 002: M g v_z / eta in wing-borne climb")
    rotor_climb_work: bool = param(False, check="bool", source="beyond 002: M g v_z / eta in rotor climb")
    air_density_kg_m3: float | None = param(None, check="opt_pos", unit="kg/m^3",
                                            source="None: ISA from altitude (002 eqs. 3-4)")

    def __post_init__(self) -> None:
        validate_params(self)
        object.__setattr__(self, "payload_kg", check_payload(self.name, self.payload_kg))

    # --- derived values -------------------------------------------------------------------
    @property
    def mass_kg(self) -> float:
        return self.empty_mass_kg + self.payload_kg

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.g_mps2

    @property
    def efficiency(self) -> float:
        """Combined eta_P * eta_M * eta_ESC of eqs. (1)-(2)."""
        return self.eta_p * self.eta_m * self.eta_esc

    @property
    def s_m2(self) -> float:
        return self.disc_area_m2 if self.wing_area_m2 is None else self.wing_area_m2

    def density(self, altitude_amsl_m):
        if self.air_density_kg_m3 is not None:
            return np.full(np.shape(altitude_amsl_m), self.air_density_kg_m3)
        return np.asarray(isa_density(altitude_amsl_m))

    # --- the paper's equations ------------------------------------------------------------
    def wing_power_w(self, v_mps, altitude_amsl_m):
        """eq. (1): battery power in wing-borne level flight at airspeed v (> 0)."""
        v = np.asarray(v_mps, dtype=float)
        rho = self.density(altitude_amsl_m)
        par, ind = self._wing_parts(v, rho)
        return out(par + ind, np.ndim(v_mps) == 0 and np.ndim(altitude_amsl_m) == 0)

    def _wing_parts(self, v, rho):
        s = self.s_m2
        par = 0.5 * rho * v**3 * s * self.cd0 / self.efficiency
        with np.errstate(divide="ignore"):
            ind = 2 * self.induced_drag_factor * self.mass_kg**2 * self.g_mps2**2 / (rho * s * v) / self.efficiency
        return par, ind

    def rotor_power_w(self, altitude_amsl_m):
        """eq. (2): battery power on the rotors (vertical flight, hover)."""
        rho = self.density(altitude_amsl_m)
        p = np.sqrt(self.weight_n**3 / (2 * rho * self.disc_area_m2 * self.kappa)) / self.efficiency
        return out(p, np.ndim(altitude_amsl_m) == 0)

    def components_w(self, v_h_mps, v_z_mps, altitude_amsl_m) -> dict[str, np.ndarray]:
        """Power split (W, arrays): wing parasite and induced (eq. 1), rotor (eq. 2), climb work."""
        vh, vz, h, _ = flight_inputs(v_h_mps, v_z_mps, altitude_amsl_m)
        rho = self.density(h)
        wing = vh >= self.transition_speed_mps
        par, ind = self._wing_parts(np.where(wing, vh, 1.0), rho)
        par = np.where(wing, par, 0.0)
        ind = np.where(wing, ind, 0.0)
        rotor = np.where(wing, 0.0, np.sqrt(self.weight_n**3 / (2 * rho * self.disc_area_m2 * self.kappa))
                         / self.efficiency)
        climb_w = self.weight_n * vz / self.efficiency
        climb = np.zeros_like(vh)
        if self.wing_climb_work:
            # descent lowers the shaft power down to zero at most (no windmilling recovery)
            climb = np.where(wing, np.maximum(climb_w, -(par + ind)), climb)
        if self.rotor_climb_work:
            climb = np.where(~wing, np.maximum(climb_w, 0.0), climb)
        return {"wing_parasite": par, "wing_induced": ind, "rotor": rotor, "climb": climb}

    def power_w(self, v_h_mps, v_z_mps, altitude_amsl_m):
        """Battery power (W): eq. (1) above the transition speed, eq. (2) below (module doc)."""
        c = self.components_w(v_h_mps, v_z_mps, altitude_amsl_m)
        scalar = all(np.ndim(x) == 0 for x in (v_h_mps, v_z_mps, altitude_amsl_m))
        return out(c["wing_parasite"] + c["wing_induced"] + c["rotor"] + c["climb"], scalar)

    # --- protocol -------------------------------------------------------------------------
    def with_payload(self, payload_kg: float) -> "Li2022EVTOL":
        return replace(self, payload_kg=check_payload(self.name, payload_kg))

    def with_params(self, **params) -> "Li2022EVTOL":
        from ._common import build

        return build(type(self), params, **{**params_dict(self), "name": self.name, "payload_kg": self.payload_kg})

    def to_dict(self) -> dict:
        return {"name": self.name, "mass_kg": self.mass_kg, "payload_kg": self.payload_kg,
                "params": params_dict(self)}
