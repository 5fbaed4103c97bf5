"""The interface every energy model implements (planners and playback use only this).

Units: SI. Speeds are AIRSPEEDS: ``v_h_mps`` is the horizontal airspeed magnitude (>= 0) and
``v_z_mps`` the vertical speed (positive up; vertical air motion is ignored). ``altitude_amsl_m``
is altitude above mean sea level, which sets the air density (ISA, eqs. 3-4 of Li & Liu 2022).
Power is electrical power drawn from the battery, in W. All methods accept numpy arrays that
broadcast together and return arrays (or floats for scalar input).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class EnergyModel(Protocol):
    name: str
    mass_kg: float          # total mass including the current payload
    payload_kg: float

    def power_w(self, v_h_mps, v_z_mps, altitude_amsl_m):
        """Battery power (W) flying at horizontal airspeed v_h and vertical speed v_z."""
        ...

    def with_payload(self, payload_kg: float) -> "EnergyModel":
        """The same vehicle carrying payload_kg (replacing, not adding to, the current payload)."""
        ...

    def to_dict(self) -> dict:
        """Name and parameters, for report.json."""
        ...
