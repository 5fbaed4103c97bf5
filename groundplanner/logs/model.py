"""One normalised form for every flight log (CSV of the CMU M100 set, PX4 ULog, ArduPilot .bin, .tlog).

Readers live beside this module and each returns a FlightLog; calibration and replay read only
FlightLog, never a file format. Conventions (stated here, where the data is defined):

- time: ``t_s`` (N,) seconds from the log's first sample, strictly increasing after reading
  (duplicate stamps dropped, order sorted); samples may be irregular (the CMU set has 5-10 Hz with
  gaps up to ~2 s).
- position: ``pos_enu_m`` (N, 3) local ENU metres (x east, y north, z up) around ``origin`` =
  (lat_deg, lon_deg, amsl_m) of the first valid position fix; ``amsl_m`` (N,) altitude above mean sea
  level (z + origin amsl).
- ground velocity: ``vel_enu_mps`` (N, 3) ENU m/s of the vehicle over ground (from the log when it
  carries a trustworthy velocity, else differentiated positions; ``vel_source`` says which).
- air-relative velocity: ``air_enu_mps`` (N, 3) or None: the vehicle's velocity relative to the air
  (ground velocity minus wind), ENU; None when the log has no airspeed / wind / anemometer data.
- battery: ``voltage_v`` (N,), ``current_a`` (N,) positive when discharging, ``power_w`` = V*I (N,).
  NaN where a sample has no battery reading.
- ``payload_kg``, ``vehicle``, ``commanded_speed_mps``: known metadata or None.
- ``mission``: the mission items the log carries (list of dicts with MAVLink field names:
  seq, frame, command, param1..param4, x (lat deg), y (lon deg), z (m)) or None.
- ``warnings``: one sentence per problem met while reading (e.g. a file cut mid-record).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FlightLog:
    source: str                       # file path (or name) the log came from
    t_s: np.ndarray                   # (N,)
    pos_enu_m: np.ndarray             # (N, 3)
    amsl_m: np.ndarray                # (N,)
    vel_enu_mps: np.ndarray           # (N, 3)
    voltage_v: np.ndarray             # (N,)
    current_a: np.ndarray             # (N,)
    origin: tuple[float, float, float]  # (lat_deg, lon_deg, amsl_m) of local (0, 0, 0)
    air_enu_mps: np.ndarray | None = None   # (N, 3)
    vel_source: str = "log"           # "log" or "differentiated"
    payload_kg: float | None = None
    vehicle: str | None = None
    commanded_speed_mps: float | None = None
    mission: list[dict] | None = None
    flight_id: str | None = None
    extra: dict = field(default_factory=dict)   # reader-specific series, e.g. {"wind_speed": (N,)}
    warnings: tuple[str, ...] = ()

    @property
    def power_w(self) -> np.ndarray:
        """Battery power V*I (W), (N,); positive when discharging."""
        return self.voltage_v * self.current_a

    def __len__(self) -> int:
        return int(self.t_s.shape[0])
