"""ISA troposphere as printed in Li & Liu 2022 (002), eqs. (3)-(4).

    T   = T0 - 0.0065 H                              (eq. 3)
    rho = rho0 (T / T0) ** (-g / (K_T R) - 1)         (eq. 4)

with the constants the paper gives (section 2.2, "according to the BADA manual"):
rho0 = 1.225 kg/m^3, T0 = 288.15 K, R = 287.05287 m^2/(K s^2), K_T = -0.0065 K/m, g = 9.8 m/s^2.
H is the altitude above mean sea level in metres (ground elevation + flight height, eq. 5), valid
in the troposphere (H < 11 000 m). With these constants the exponent is 4.25229...
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

RHO0_KG_M3 = 1.225          # sea-level density, 002 section 2.2
T0_K = 288.15               # sea-level temperature, 002 section 2.2
R_AIR_M2_PER_K_S2 = 287.05287  # gas constant of air, 002 under eq. 4
K_T_K_PER_M = -0.0065       # temperature gradient below the tropopause, 002 under eq. 4
G_ISA_MPS2 = 9.8            # g as 002 takes it (under eqs. 1 and 4)
TROPOPAUSE_M = 11_000.0     # eq. 4 holds for H < 11 000 m (002 section 2.2)
MIN_ALTITUDE_M = -1_000.0   # below the lowest dry land on Earth: treat as input error

ISA_EXPONENT = -G_ISA_MPS2 / (K_T_K_PER_M * R_AIR_M2_PER_K_S2) - 1.0


def _altitude(h_amsl) -> np.ndarray:
    h = np.asarray(h_amsl, dtype=float)
    if not np.all(np.isfinite(h)):
        raise InputError("altitude_amsl_m must be finite")
    if np.any(h >= TROPOPAUSE_M) or np.any(h < MIN_ALTITUDE_M):
        bad = h[(h >= TROPOPAUSE_M) | (h < MIN_ALTITUDE_M)].ravel()[0]
        raise InputError(
            f"altitude_amsl_m {bad:g} m is outside the ISA troposphere model "
            f"[{MIN_ALTITUDE_M:g}, {TROPOPAUSE_M:g}) m (eqs. 3-4 of Li & Liu 2022)"
        )
    return h


def _out(x: np.ndarray, *inputs):
    return float(x) if all(np.ndim(i) == 0 for i in inputs) else x


def isa_temperature_k(h_amsl):
    """Air temperature (K) at altitude h_amsl (m AMSL): eq. (3) of Li & Liu 2022."""
    h = _altitude(h_amsl)
    return _out(T0_K - 0.0065 * h, h_amsl)


def isa_density(h_amsl):
    """Air density (kg/m^3) at altitude h_amsl (m AMSL): eq. (4) of Li & Liu 2022."""
    h = _altitude(h_amsl)
    t = T0_K - 0.0065 * h
    return _out(RHO0_KG_M3 * (t / T0_K) ** ISA_EXPONENT, h_amsl)
