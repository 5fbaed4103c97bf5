"""Energy models: battery power of a vehicle as a function of airspeed, vertical speed, altitude.

Presets (``make_model(name, params)``): "li2022-evtol" (Li & Liu 2022, eqs. 1-8, ISA eqs. 3-4),
"wu2025-multirotor" (Wu et al. 2025, eqs. 10-24, corrected), "wu2025-fitted" (Wu et al. 2025,
Table 2 quadratics, eq. 33). Every model implements the EnergyModel protocol of ``base``; see
docs/energy.md for every equation, parameter and finding.
"""

from __future__ import annotations

from .base import EnergyModel
from .battery import J_PER_WH, Battery
from .fitted import (TABLE2_HORIZONTAL, TABLE2_R2, TABLE2_VERTICAL, FittedModel, QuadraticFit,
                     fit_quadratic, sample_curves)
from .flight import airspeed_mps, cruise_energy_j, derived_figures, li2022_table_row, vertical_energy_j
from .isa import isa_density, isa_temperature_k
from .li2022 import Li2022EVTOL
from .presets import MODEL_NAMES, make_model
from .wind import Wind
from .wu2025 import Wu2025Multirotor, induced_velocity_mps

__all__ = [
    "EnergyModel", "Battery", "J_PER_WH", "Wind",
    "make_model", "MODEL_NAMES",
    "Li2022EVTOL", "Wu2025Multirotor", "FittedModel", "QuadraticFit",
    "fit_quadratic", "sample_curves", "induced_velocity_mps",
    "TABLE2_HORIZONTAL", "TABLE2_VERTICAL", "TABLE2_R2",
    "isa_temperature_k", "isa_density",
    "vertical_energy_j", "cruise_energy_j", "airspeed_mps", "li2022_table_row", "derived_figures",
]
