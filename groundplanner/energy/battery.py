"""Battery: capacity, usable fraction and reserve, and energy <-> state of charge.

Usable energy = capacity * usable_fraction; the reserve is a fraction of the capacity that must
remain at landing. A mission is energy-feasible when energy_j <= budget_j = capacity *
(usable_fraction - reserve_fraction). State of charge is reported against the full capacity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

J_PER_WH = 3600.0


@dataclass(frozen=True)
class Battery:
    capacity_wh: float
    usable_fraction: float = 0.9
    reserve_fraction: float = 0.2
    source: str = ""

    def __post_init__(self) -> None:
        if not (self.capacity_wh > 0 and np.isfinite(self.capacity_wh)):
            raise InputError(f"battery capacity_wh must be > 0, got {self.capacity_wh}")
        if not 0 < self.usable_fraction <= 1:
            raise InputError(f"battery usable_fraction must be in (0, 1], got {self.usable_fraction}")
        if not 0 <= self.reserve_fraction < self.usable_fraction:
            raise InputError(
                f"battery reserve_fraction must be in [0, usable_fraction), got {self.reserve_fraction}"
            )

    @property
    def capacity_j(self) -> float:
        return self.capacity_wh * J_PER_WH

    @property
    def usable_j(self) -> float:
        return self.capacity_j * self.usable_fraction

    @property
    def reserve_j(self) -> float:
        return self.capacity_j * self.reserve_fraction

    @property
    def budget_j(self) -> float:
        """Energy a mission may use: usable minus reserve."""
        return self.usable_j - self.reserve_j

    def soc(self, energy_used_j):
        """State of charge in [0, 1] (fraction of capacity) after using energy_used_j from full."""
        return 1.0 - np.asarray(energy_used_j, dtype=float) / self.capacity_j

    def replace(self, **kw) -> "Battery":
        d = {**self.__dict__, **{k: v for k, v in kw.items() if v is not None}}
        return Battery(**d)

    def to_dict(self) -> dict:
        return {
            "capacity_wh": self.capacity_wh,
            "usable_fraction": self.usable_fraction,
            "reserve_fraction": self.reserve_fraction,
            "budget_j": self.budget_j,
            "source": self.source,
        }
