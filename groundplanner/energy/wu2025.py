"""Multirotor energy model of Wu et al. 2025 (000), section 2.1, corrected, with ISA density.

Power parts (T ~ W, mu = V / (Omega R), v0 = sqrt(W / (2 rho A)) the hover induced velocity, eq. 7):

    P_pro,v = sigma/8 rho s A Omega^3 R^3                                   (eq. 10)
    P_v     = P_pro,v + W V_c + kf W (-V_c/2 + sqrt(V_c^2/4 + W/(2 rho A)))   (eq. 11, V_c >= 0)
    P_pro,h = sigma/8 rho s A Omega^3 R^3 (1 + 3 mu^2)                      (eq. 17)
    v_i     = v0 (sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^(1/2)               (eq. 21, corrected)
    P_h     = P_pro,h + kf W^1.5/sqrt(2 rho A) (sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^(1/2)
              + 1/2 rho S_FP V^3                                             (eq. 24, corrected)

Corrections to the printed text (derivations in docs/energy.md): eq. (20) is v_i^4 + V^2 v_i^2 -
v0^4 = 0 (printed v0^2); eqs. (21)/(24) need V^2/(2 v0^2) (printed V^2/(2 v0)); eq. (24)'s profile
term is sigma/8 rho s A ... as in eq. (17) (printed rho A C_D). kappa = 0.1 of Table 1 is the
"incremental correction factor" of Zeng et al. (ref. 24): induced power (1 + kappa) W^1.5 /
sqrt(2 rho A), so kf = 1 + kappa (``kappa_reading="incremental"``); ``"printed"`` uses kf = kappa
as eqs. (11)/(24) literally read (an induced power of 8.9 W at hover: not physical).

Two ways to combine horizontal and vertical flight (``combination``):
- ``"eq33"``: p = P_h(|v_xy|) + P_v(v_z) as eq. (33) does; each part carries its own profile and
  induced power, so hover costs P_h(0) + P_v(0) = 2 x 168.48 W (fidelity with the paper).
- ``"single-disc"`` (preset default, for planning): one rotor disc carries the weight; Glauert's
  inflow with both velocities, v_i^2 (V^2 + (V_c + v_i)^2) = v0^4, which reduces exactly to
  eq. (6) at V = 0 and to eq. (20) at V_c = 0; power = P_pro,h + kf W v_i + W V_c + P_par.
  Hover = 79.86 + 88.63 = 168.48 W.
Electrical side (not in 000, for calibrated vehicles; defaults keep the paper's model): battery
power = ``ancillary_power_w`` + (rotor power) / ``efficiency``; ``descent_credit`` (single disc,
rule "zero") credits that fraction of W |V_c| in descent (never below the profile power).
Descent (``descent_rule``): ``"zero"`` (the paper, after eq. 11): the vertical contribution is 0 for
V_c < 0; ``"momentum"``: eq. (11) evaluated for V_c < 0 (momentum theory outside its validity in
the vortex-ring state; a rough credit), never below 0 (eq33) or below the profile power (single disc).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ._common import check_payload, flight_inputs, out, param, params_dict, validate_params
from .isa import isa_density

T1 = "000 Table 1"
_NEWTON_MAX_ITER = 60


def induced_velocity_mps(v_h_mps, v_c_mps, v0_mps) -> np.ndarray:
    """Rotor induced velocity v_i > 0 solving v_i^2 (V^2 + (V_c + v_i)^2) = v0^4 for V_c >= 0.

    The left side is convex and increasing in v_i > 0, so Newton's method started where it is
    >= 0 converges monotonically; bounded to a fixed number of iterations.
    """
    V, vc, v0 = np.broadcast_arrays(np.asarray(v_h_mps, float), np.maximum(np.asarray(v_c_mps, float), 0.0),
                                    np.asarray(v0_mps, float))
    # Both one-velocity roots are upper bounds of the root (f >= 0 there): eq. (21) at V_c = 0 and
    # eq. (6) at V = 0; Newton from the smaller converges monotonically in a few steps.
    x = V**2 / (2 * v0**2)
    level = v0 * np.sqrt(1.0 / (np.sqrt(1 + x**2) + x))
    climb = v0**2 / (vc / 2 + np.sqrt(vc**2 / 4 + v0**2))
    v = np.minimum(level, climb)
    tol = 1e-13 * max(float(np.max(v0, initial=1.0)), 1.0)
    for _ in range(_NEWTON_MAX_ITER):
        a = V**2 + (vc + v) ** 2
        f = v**2 * a - v0**4
        df = 2 * v * a + 2 * v**2 * (vc + v)
        step = f / df
        v = v - step
        if float(np.max(np.abs(step), initial=0.0)) <= tol:
            break
    return v


@dataclass(frozen=True)
class Wu2025Multirotor:
    name: str = "wu2025-multirotor"
    payload_kg: float = 0.0
    empty_weight_n: float = param(20.0, check="pos", unit="N", source=T1 + " (W)")
    g_mps2: float = param(9.8, check="pos", unit="m/s^2", source="not in 000: as 002 (kg <-> N)")
    disc_area_m2: float = param(0.503, check="pos", unit="m^2", source=T1 + " (A = pi R^2)")
    rotor_radius_m: float = param(0.4, check="pos", unit="m", source=T1 + " (R)")
    omega_rad_s: float = param(300.0, check="pos", unit="rad/s", source=T1 + " (Omega)")
    solidity: float = param(0.05, check="pos", unit="-", source=T1 + " (s = b c R / (pi R^2))")
    profile_drag_coeff: float = param(0.012, check="pos", unit="-", source=T1 + " (sigma)")
    kappa: float = param(0.1, check="nonneg", unit="-", source=T1 + " (kappa, incremental correction factor)")
    kappa_reading: str = param("incremental", check="choice", choices=("incremental", "printed"),
                               source="Zeng et al. (ref. 24 of 000): (1 + kappa) on induced power")
    flat_plate_area_m2: float = param(0.0151, check="nonneg", unit="m^2", source=T1 + " (S_FP)")
    combination: str = param("single-disc", check="choice", choices=("single-disc", "eq33"),
                             source="eq33 = 000 eq. 33; single-disc = one rotor disc (docs/energy.md)")
    descent_rule: str = param("zero", check="choice", choices=("zero", "momentum"),
                              source="000 after eq. 11: P_v = 0 for V_c < 0")
    efficiency: float = param(1.0, check="eff", unit="-",
                              source="not in 000 (1 = rotor power is battery power); fitted by calibrate: "
                                     "battery power = ancillary + rotor power / efficiency")
    ancillary_power_w: float = param(0.0, check="nonneg", unit="W",
                                     source="not in 000 (avionics and payload electronics); calibrate: ground tests")
    descent_credit: float = param(0.0, check="frac", unit="-",
                                  source="not in 000 (0 = its rule, P_v = 0 for V_c < 0); single-disc only: "
                                         "the fraction of W |V_c| a descent gives back (fitted by calibrate)")
    payload_flat_plate_area_m2: float = param(0.0, check="nonneg", unit="m^2",
                                              source="not in 000: drag area added by a carried payload "
                                                     "(its box) whenever payload_kg > 0 (fitted by calibrate)")
    max_speed_mps: float = param(30.0, check="pos", unit="m/s", source="000 Table 2 (V_max)")
    air_density_kg_m3: float | None = param(None, check="opt_pos", unit="kg/m^3",
                                            source="None: ISA from altitude (002 eqs. 3-4); 1.225 at 0 m = 000 Table 1")

    def __post_init__(self) -> None:
        validate_params(self)
        object.__setattr__(self, "payload_kg", check_payload(self.name, self.payload_kg))

    # --- derived values -------------------------------------------------------------------
    @property
    def weight_n(self) -> float:
        """W: empty weight plus payload weight (000 section 3.2 varies it by 0/5/10 N)."""
        return self.empty_weight_n + self.payload_kg * self.g_mps2

    @property
    def mass_kg(self) -> float:
        return self.weight_n / self.g_mps2

    @property
    def drag_area_m2(self) -> float:
        """S_FP of the airframe plus the payload's drag area when a payload is carried."""
        return self.flat_plate_area_m2 + (self.payload_flat_plate_area_m2 if self.payload_kg > 0 else 0.0)

    @property
    def tip_speed_mps(self) -> float:
        return self.omega_rad_s * self.rotor_radius_m

    @property
    def induced_factor(self) -> float:
        return 1.0 + self.kappa if self.kappa_reading == "incremental" else self.kappa

    def density(self, altitude_amsl_m):
        if self.air_density_kg_m3 is not None:
            return np.full(np.shape(altitude_amsl_m), self.air_density_kg_m3)
        return np.asarray(isa_density(altitude_amsl_m))

    def hover_induced_velocity_mps(self, altitude_amsl_m=0.0):
        """eq. (7): v0 = sqrt(W / (2 rho A)); 4.03 m/s in Table 1 (W = 20 N, rho = 1.225)."""
        return out(np.sqrt(self.weight_n / (2 * self.density(altitude_amsl_m) * self.disc_area_m2)),
                   np.ndim(altitude_amsl_m) == 0)

    def _profile(self, rho, v):
        p0 = self.profile_drag_coeff / 8 * rho * self.solidity * self.disc_area_m2 \
            * self.omega_rad_s**3 * self.rotor_radius_m**3
        return p0 * (1 + 3 * (v / self.tip_speed_mps) ** 2)

    # --- the paper's two curves (eq. 24 and eq. 11) ---------------------------------------
    def _horizontal_parts(self, v, rho):
        W = self.weight_n
        v0sq = W / (2 * rho * self.disc_area_m2)
        x = v**2 / (2 * v0sq)
        # sqrt(1 + x^2) - x without cancellation at high speed
        ratio = 1.0 / (np.sqrt(1 + x**2) + x)
        induced = self.induced_factor * W**1.5 / np.sqrt(2 * rho * self.disc_area_m2) * np.sqrt(ratio)
        return self._profile(rho, v), induced, 0.5 * rho * self.drag_area_m2 * v**3

    def _vertical_parts(self, vc, rho):
        W = self.weight_n
        vi = -vc / 2 + np.sqrt(vc**2 / 4 + W / (2 * rho * self.disc_area_m2))
        prof, ind, climb = self._profile(rho, 0.0) + 0 * vc, self.induced_factor * W * vi, W * vc
        if self.descent_rule == "zero":
            d = vc < 0
            prof, ind, climb = np.where(d, 0.0, prof), np.where(d, 0.0, ind), np.where(d, 0.0, climb)
        else:
            climb = np.maximum(climb, -(prof + ind))
        return prof, ind, climb

    def horizontal_power_w(self, v_mps, altitude_amsl_m=0.0):
        """P_h(V), eq. (24) corrected: profile + induced + parasite power in level flight."""
        v = np.abs(np.asarray(v_mps, dtype=float))
        rho = self.density(np.broadcast_to(np.asarray(altitude_amsl_m, float), v.shape))
        p = self.ancillary_power_w + sum(self._horizontal_parts(v, rho)) / self.efficiency
        return out(p, np.ndim(v_mps) == 0 and np.ndim(altitude_amsl_m) == 0)

    def vertical_power_w(self, v_z_mps, altitude_amsl_m=0.0):
        """P_v(V_c), eq. (11) with kf = 1 + kappa; descent per ``descent_rule``."""
        vc = np.asarray(v_z_mps, dtype=float)
        rho = self.density(np.broadcast_to(np.asarray(altitude_amsl_m, float), vc.shape))
        p = sum(self._vertical_parts(vc, rho)) / self.efficiency   # ancillary counted once, in P_h
        return out(p, np.ndim(v_z_mps) == 0 and np.ndim(altitude_amsl_m) == 0)

    def components_w(self, v_h_mps, v_z_mps, altitude_amsl_m) -> dict[str, np.ndarray]:
        """Power split (W, arrays) whose sum is power_w; keys depend on ``combination``."""
        vh, vz, h, _ = flight_inputs(v_h_mps, v_z_mps, altitude_amsl_m)
        rho = self.density(h)
        k = 1.0 / self.efficiency
        anc = np.full(np.shape(vh), self.ancillary_power_w)
        if self.combination == "eq33":
            ph, ih, par = self._horizontal_parts(vh, rho)
            pv, iv, cl = self._vertical_parts(vz, rho)
            return {"profile_h": k * ph, "induced_h": k * ih, "parasite": k * par,
                    "profile_v": k * pv, "induced_v": k * iv, "climb": k * cl, "ancillary": anc}
        W = self.weight_n
        v0 = np.sqrt(W / (2 * rho * self.disc_area_m2))
        vi = induced_velocity_mps(vh, vz, v0)
        prof = self._profile(rho, vh)
        ind = self.induced_factor * W * vi
        par = 0.5 * rho * self.drag_area_m2 * vh**3
        climb = W * np.maximum(vz, 0.0)
        if self.descent_rule == "momentum":
            pv, iv, cl = self._vertical_parts(np.minimum(vz, 0.0), rho)
            credit = (pv + iv + cl) - (self._profile(rho, 0.0) + self.induced_factor * W * v0)
            climb = np.where(vz < 0, np.maximum(credit, -(ind + par)), climb)
        elif self.descent_credit > 0:
            # a calibrated share of the potential energy given back, never below the profile power
            climb = np.where(vz < 0, np.maximum(self.descent_credit * W * vz, -(ind + par)), climb)
        return {"profile": k * prof, "induced": k * ind, "parasite": k * par, "climb": k * climb, "ancillary": anc}

    def power_w(self, v_h_mps, v_z_mps, altitude_amsl_m):
        """Battery power (W) at horizontal airspeed v_h and vertical speed v_z (module doc)."""
        scalar = all(np.ndim(x) == 0 for x in (v_h_mps, v_z_mps, altitude_amsl_m))
        return out(sum(self.components_w(v_h_mps, v_z_mps, altitude_amsl_m).values()), scalar)

    # --- protocol -------------------------------------------------------------------------
    def with_payload(self, payload_kg: float) -> "Wu2025Multirotor":
        return replace(self, payload_kg=check_payload(self.name, payload_kg))

    def with_params(self, **params) -> "Wu2025Multirotor":
        from ._common import build

        return build(type(self), params, **{**params_dict(self), "name": self.name, "payload_kg": self.payload_kg})

    def to_dict(self) -> dict:
        return {"name": self.name, "mass_kg": self.mass_kg, "payload_kg": self.payload_kg,
                "weight_n": self.weight_n, "params": params_dict(self)}
