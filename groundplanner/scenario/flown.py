"""How a vehicle actually flies its missions, read from the ``[flown]`` table of its vehicle file
(``Vehicle.flown``, written by ``groundplanner calibrate``), and its calibrated energy margin
(``[calibration.margin]``).

Keys of ``[flown]`` the playback uses (all optional; a vehicle without them flies the playback's
default autopilot):

- ``waypoint_behaviour = "stop"`` (or ``"cut"``): the autopilot stops at every waypoint instead of
  cutting the corner by a fillet (DJI waypoint missions without curved turns stop);
- ``waypoint_dwell_s``: time spent stopped at each waypoint before the next leg (s);
- ``climb_profile`` / ``descent_profile``: arrays of [height_m, speed_mps] pairs, height above the
  surface below the vehicle; the climb (descent) speed is capped by the profile interpolated
  linearly at the current height (nearest end outside it), e.g. the M100 slows its descent near
  the ground: ``descent_profile = [[2.5, 1.0], [17.5, 1.06], [42.5, 2.9], [102.5, 3.0]]``. Without
  a profile, ``descent_slowdown_height_m`` with ``descent_final_speed_mps`` (and the climb
  counterparts) cap the speed below that height;
- ``spool_up_s`` / ``spool_down_s``: motors running on the ground before lift-off and after
  touchdown (s), at ``spool_power_w`` (W; ``ground_idle_power_w``, the power idling without
  taking off, when the file has no spool power).

``[calibration.margin]``: ``relative_errors = [...]``, e = (measured - predicted) / predicted of
the mission-view prediction on flights the calibration did not fit (groundplanner.logs.replay),
and ``source`` saying where they come from. The check takes the energy at confidence P as the
prediction times (1 + the conformal P-quantile of e) (groundplanner.playback.margin).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from ..errors import InputError


@dataclass(frozen=True)
class FlownBehaviour:
    """See the module docstring; profiles are ((height_m, speed_mps), ...) sorted by height."""

    stop_at_waypoints: bool = False
    waypoint_dwell_s: float = 0.0
    climb_profile: tuple[tuple[float, float], ...] = ()
    descent_profile: tuple[tuple[float, float], ...] = ()
    spool_up_s: float = 0.0
    spool_down_s: float = 0.0
    spool_power_w: float = 0.0   # the power of the spool-up and spool-down (W)

    @staticmethod
    def _cap(profile: tuple[tuple[float, float], ...], height_m: float) -> float:
        # linear interpolation, nearest end outside (np.interp's rule; bisect: the playback asks
        # at every step)
        if not profile:
            return math.inf
        if height_m <= profile[0][0]:
            return profile[0][1]
        if height_m >= profile[-1][0]:
            return profile[-1][1]
        k = bisect.bisect_right(profile, (height_m, math.inf))
        (h0, v0), (h1, v1) = profile[k - 1], profile[k]
        return v0 + (v1 - v0) * (height_m - h0) / (h1 - h0) if h1 > h0 else v1

    def climb_cap_mps(self, height_m: float) -> float:
        """Climb speed limit (m/s) at height_m above the surface (inf without a profile)."""
        return self._cap(self.climb_profile, height_m)

    def descent_cap_mps(self, height_m: float) -> float:
        """Descent speed limit (m/s, positive) at height_m above the surface."""
        return self._cap(self.descent_profile, height_m)

    @property
    def ground_energy_j(self) -> float:
        """Energy of the spool-up and spool-down on the ground (J)."""
        return self.spool_power_w * (self.spool_up_s + self.spool_down_s)

    def to_dict(self) -> dict:
        """The [flown] keys that give this behaviour."""
        return {"waypoint_behaviour": "stop" if self.stop_at_waypoints else "cut",
                "waypoint_dwell_s": self.waypoint_dwell_s,
                "climb_profile": [list(p) for p in self.climb_profile],
                "descent_profile": [list(p) for p in self.descent_profile],
                "spool_up_s": self.spool_up_s, "spool_down_s": self.spool_down_s,
                "spool_power_w": self.spool_power_w}


@dataclass(frozen=True)
class EnergyMargin:
    """Held-out relative errors e = (measured - predicted) / predicted of the mission-view
    prediction, (n,), and where they come from."""

    relative_errors: tuple[float, ...]
    source: str = ""

    def to_dict(self) -> dict:
        return {"relative_errors": list(self.relative_errors), "source": self.source}


def _profile_of(name: str, key: str, raw) -> tuple[tuple[float, float], ...]:
    if raw is None:
        return ()
    ok = isinstance(raw, (list, tuple)) and len(raw) >= 1
    pts = []
    for p in raw if ok else ():
        if (not isinstance(p, (list, tuple)) or len(p) != 2
                or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) for c in p)
                or p[0] < 0 or not p[1] > 0):
            ok = False
            break
        pts.append((float(p[0]), float(p[1])))
    if not ok:
        raise InputError(f"vehicle {name}: [flown].{key} must be an array of [height_m >= 0, speed_mps > 0] pairs")
    return tuple(sorted(pts))


def _number(name: str, flown, key: str) -> float:
    v = flown.get(key, 0.0)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
        raise InputError(f"vehicle {name}: [flown].{key} must be a number >= 0")
    return float(v)


def _knee_profile(flown, kind: str, fast_mps: float) -> tuple[tuple[float, float], ...]:
    h, v = flown.get(f"{kind}_slowdown_height_m"), flown.get(f"{kind}_final_speed_mps")
    if not isinstance(h, (int, float)) or not isinstance(v, (int, float)) or not (h > 0 and v > 0):
        return ()
    return ((0.0, float(v)), (float(h), float(v)), (float(h) + 1e-6, max(float(v), fast_mps)))


def flown_behaviour(vehicle) -> FlownBehaviour | None:
    """The vehicle's flown behaviour from its ``flown`` mapping (module docstring), None when it
    has none; InputError naming the vehicle and key on a bad value."""
    flown = getattr(vehicle, "flown", None)
    if not flown:
        return None
    name = getattr(vehicle, "name", "?")
    wb = flown.get("waypoint_behaviour", "cut")
    if wb not in ("stop", "cut"):
        raise InputError(f"vehicle {name}: [flown].waypoint_behaviour must be \"stop\" or \"cut\", got {wb!r}")
    climb = _profile_of(name, "climb_profile", flown.get("climb_profile"))
    descent = _profile_of(name, "descent_profile", flown.get("descent_profile"))
    if not climb:
        climb = _knee_profile(flown, "climb", float(getattr(vehicle, "climb_speed_mps", 0.0)))
    if not descent:
        descent = _knee_profile(flown, "descent", float(getattr(vehicle, "descent_speed_mps", 0.0)))
    return FlownBehaviour(
        stop_at_waypoints=wb == "stop",
        waypoint_dwell_s=_number(name, flown, "waypoint_dwell_s") if wb == "stop" else 0.0,
        climb_profile=climb, descent_profile=descent,
        spool_up_s=_number(name, flown, "spool_up_s"), spool_down_s=_number(name, flown, "spool_down_s"),
        spool_power_w=_number(name, flown, "spool_power_w" if "spool_power_w" in flown
                                    else "ground_idle_power_w"),
    )


def energy_margin(vehicle) -> EnergyMargin | None:
    """The vehicle's calibrated margin (``[calibration.margin]``), None when it has none."""
    cal = getattr(vehicle, "calibration", None) or {}
    m = cal.get("margin") if hasattr(cal, "get") else None
    if not m:
        return None
    name = getattr(vehicle, "name", "?")
    raw = m.get("relative_errors") if hasattr(m, "get") else None
    if (not isinstance(raw, list) or len(raw) < 2
            or any(isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e) or e <= -1
                   for e in raw)):
        raise InputError(f"vehicle {name}: [calibration.margin].relative_errors must be an array of at least 2 "
                         "finite numbers > -1 ((measured - predicted) / predicted per held-out flight)")
    src = m.get("source", "")
    return EnergyMargin(relative_errors=tuple(float(e) for e in raw), source=str(src))
