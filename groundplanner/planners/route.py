"""What every planner returns and mission generation consumes.

A Route is a polyline in the local frame (metres, x east, y north, z height above ground) with
the planned timing: ``time_s[i]`` is the time at vertex i (time_s[0] == 0) and ``speed_mps[i]``
the planned ground speed at vertex i (0 where the vehicle is at rest, e.g. on a pad). Between
vertices the speed is understood to vary linearly in time unless the planner says otherwise.

Vertex roles (``roles[i]``) tell mission generation what each vertex is:
  "pickup"    on the pickup pad, at rest (first vertex)
  "climb"     top of the vertical take-off
  "cruise"    a horizontal-path vertex (arc points included)
  "descend"   top of the vertical descent onto a pad
  "dropoff"   on the drop-off pad (or hover point for winch/drop), delivery action happens here
  "home"      back on the pickup pad after the return leg
A planner that flies a free 3D trajectory (corridor) marks intermediate samples "cruise".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

ROLES = ("pickup", "climb", "cruise", "descend", "dropoff", "home")


@dataclass(frozen=True)
class Route:
    planner: str
    points_m: np.ndarray      # (N, 3) local ENU metres, z above ground
    time_s: np.ndarray        # (N,) seconds from take-off, non-decreasing
    speed_mps: np.ndarray     # (N,) planned ground speed at each vertex
    roles: tuple[str, ...]    # (N,) one of ROLES
    energy_j: float           # the planner's own energy prediction for the whole route
    flight_height_m: float | None = None   # cruise height above ground (zones planner)
    table: tuple[dict, ...] = ()           # per-zone or per-segment rows for the report
    extras: dict[str, Any] = field(default_factory=dict)  # planner-specific report/plot data

    def __post_init__(self) -> None:
        n = len(self.points_m)
        assert self.points_m.shape == (n, 3)
        assert self.time_s.shape == (n,) and self.speed_mps.shape == (n,)
        assert len(self.roles) == n and all(r in ROLES for r in self.roles)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points_m, axis=0), axis=1)))

    @property
    def horizontal_length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points_m[:, :2], axis=0), axis=1)))

    def index_of(self, role: str) -> int:
        return self.roles.index(role)
