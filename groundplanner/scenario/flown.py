"""How a vehicle actually flies its missions (the ``[flown]`` table of a vehicle file) and the
calibrated energy margin (``[margin]``), both written by calibration from flight logs.

``[flown]`` (all optional; a vehicle without the table flies the playback's default autopilot):

- ``stop_at_waypoints`` (bool): the autopilot stops at every waypoint instead of cutting the corner
  by a fillet (DJI waypoint missions without curved turns do; ArduCopter and PX4 cut them).
- ``waypoint_dwell_s`` (s): time spent stopped at each waypoint before the next leg (a DJI turns
  to the next heading standing still).
- ``climb_profile`` / ``descent_profile``: arrays of [height_m, speed_mps] pairs, height above the
  surface below the vehicle; the climb (descent) speed is capped by the profile interpolated
  linearly at the current height (nearest end outside it), e.g. the M100 slows its descent near
  the ground: ``descent_profile = [[0, 1.0], [20, 1.0], [35, 3.0]]``.
- ``spool_up_s`` / ``spool_down_s`` (s): motors running on the ground before lift-off and after
  touchdown, at ``ground_idle_power_w`` (W).

``[margin]``: the held-out relative errors of the mission-view prediction,
``relative_errors = [...]`` with e = (measured - predicted) / predicted per flight (logs the
calibration did not fit), ``source`` saying where they come from. The check takes the energy at
confidence P as the prediction times (1 + the P-quantile of e) (groundplanner.playback.margin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .fields import Table


@dataclass(frozen=True)
class FlownBehaviour:
    """See the module docstring; profiles are ((height_m, speed_mps), ...) sorted by height."""

    stop_at_waypoints: bool = False
    waypoint_dwell_s: float = 0.0
    climb_profile: tuple[tuple[float, float], ...] = ()
    descent_profile: tuple[tuple[float, float], ...] = ()
    spool_up_s: float = 0.0
    spool_down_s: float = 0.0
    ground_idle_power_w: float = 0.0

    def __contains__(self, key: str) -> bool:
        """Read as a mapping too (key = field name), as calibration's helpers do."""
        return key in self.__dataclass_fields__

    def __getitem__(self, key: str):
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    @staticmethod
    def _cap(profile: tuple[tuple[float, float], ...], height_m: float) -> float:
        if not profile:
            return math.inf
        h = np.array([p[0] for p in profile])
        v = np.array([p[1] for p in profile])
        return float(np.interp(height_m, h, v))

    def climb_cap_mps(self, height_m: float) -> float:
        """Climb speed limit (m/s) at height_m above the surface (inf without a profile)."""
        return self._cap(self.climb_profile, height_m)

    def descent_cap_mps(self, height_m: float) -> float:
        """Descent speed limit (m/s, positive) at height_m above the surface."""
        return self._cap(self.descent_profile, height_m)

    @property
    def ground_energy_j(self) -> float:
        """Energy of the spool-up and spool-down on the ground (J)."""
        return self.ground_idle_power_w * (self.spool_up_s + self.spool_down_s)

    def to_dict(self) -> dict:
        return {"stop_at_waypoints": self.stop_at_waypoints, "waypoint_dwell_s": self.waypoint_dwell_s,
                "climb_profile": [list(p) for p in self.climb_profile],
                "descent_profile": [list(p) for p in self.descent_profile],
                "spool_up_s": self.spool_up_s, "spool_down_s": self.spool_down_s,
                "ground_idle_power_w": self.ground_idle_power_w}


@dataclass(frozen=True)
class EnergyMargin:
    """Held-out relative errors e = (measured - predicted) / predicted of the mission-view
    prediction, (n,), and where they come from."""

    relative_errors: tuple[float, ...]
    source: str = ""

    def to_dict(self) -> dict:
        return {"relative_errors": list(self.relative_errors), "source": self.source}


def _profile(t: Table, key: str) -> tuple[tuple[float, float], ...]:
    if not t.has(key):
        t.raw(key)
        return ()
    pts = sorted(t.points(key))
    for h, v in pts:
        if h < 0 or not v > 0:
            raise t.error(key, f"each pair is [height_m >= 0, speed_mps > 0], got [{h:g}, {v:g}]")
    return tuple(pts)


def flown_from_table(t: Table | None) -> FlownBehaviour | None:
    """The [flown] table of a vehicle file (None when absent); errors name the file and key."""
    if t is None:
        return None
    fb = FlownBehaviour(
        stop_at_waypoints=bool(t.boolean("stop_at_waypoints", False)),
        waypoint_dwell_s=t.number("waypoint_dwell_s", 0.0, min=0, max=600, unit="s"),
        climb_profile=_profile(t, "climb_profile"),
        descent_profile=_profile(t, "descent_profile"),
        spool_up_s=t.number("spool_up_s", 0.0, min=0, max=600, unit="s"),
        spool_down_s=t.number("spool_down_s", 0.0, min=0, max=600, unit="s"),
        ground_idle_power_w=t.number("ground_idle_power_w", 0.0, min=0, unit="W"),
    )
    t.finish()
    return fb


def margin_from_table(t: Table | None) -> EnergyMargin | None:
    """The [margin] table of a vehicle file (None when absent)."""
    if t is None:
        return None
    raw = t.raw("relative_errors")
    if (not isinstance(raw, list) or len(raw) < 2
            or any(isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e) or e <= -1
                   for e in raw)):
        raise t.error("relative_errors", "expected an array of at least 2 finite numbers > -1 "
                                         "((measured - predicted) / predicted per held-out flight)")
    m = EnergyMargin(relative_errors=tuple(float(e) for e in raw), source=t.string("source", ""))
    t.finish()
    return m
