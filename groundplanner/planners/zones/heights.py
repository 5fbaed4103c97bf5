"""Height zones, Li & Liu 2022 section 4.1, and the obstacles of one zone.

Section 4.1: sort the heights of the buildings in the flight area; adjacent heights (A, B) form a
zone; the vehicle flies at A, the bottom of the zone (section 4.2: take-off and landing energy grow
with height and the horizontal path is the same across the zone), flying over every building no
higher than A and round every building higher than A. With a vertical clearance c_v the zone
bottoms are the roof heights + c_v and a building is flown over iff height + c_v <= A.
Beyond the paper: the zone above the tallest building (nothing to avoid: the straight line) is
included when the ceiling allows it, and a zone below a pad's height is skipped.

The horizontal clearance the search plans with is ``planning_clearance_m``: the order's clearance
plus what the mission's flown path needs (groundplanner.mission.flown.corner_margin_m: the
fillets an autopilot flies at each waypoint's acceptance radius and the degE7 rounding of the
items, 0.62 m for a 2 m radius), so the clearance the planner accepts holds for the path flown.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from ...errors import InputError
from ...mission.flown import corner_margin_m
from ...scenario.model import Scenario
from .geometry import OFFSETS, buffer_footprint

OBSTACLE_MODES = ("auto", "circles", "footprints")
_EPS_M = 1e-9


def grown_reach_m(clearance_m: float) -> float:
    """How far beyond its footprint a ``buffer_footprint`` of clearance_m reaches at most: the
    round offset's circumscribed radius (~1.0003 R at 38 segments a quarter) or the mitre's
    corners (at most mitre_limit = 2 times R), with room: a grown polygon meets a point only
    when its footprint comes within this of it."""
    return 2.5 * float(clearance_m) + 1e-9


class _Pending:
    __slots__ = ("i",)

    def __init__(self, i: int):
        self.i = i


class LazyGrown(Sequence):
    """``ZoneObstacles.polygons`` whose buildings' grown footprints are built when first read
    (``SceneCache.grown``, kept for the scene): the certified round offset meshes offsets of its
    own from the footprints (``round_plan``), so a round zone reads only the few polygons near
    its pads (``zones._endpoint_conflict``, ``zones._access_point``, found by the footprints:
    ``grown_reach_m``) and, for the chosen zone's plot, its safe nodes. Reads as the tuple of
    the polygons would (index, slice, iteration, len); pickles as that tuple."""

    __slots__ = ("_items", "_make")

    def __init__(self, items: list, make):
        self._items = items       # geometries, or _Pending(building index) to build by make(i)
        self._make = make

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return tuple(self[i] for i in range(*k.indices(len(self._items))))
        x = self._items[k]
        if isinstance(x, _Pending):
            x = self._items[k] = self._make(x.i)
        return x

    def __iter__(self):
        for k in range(len(self._items)):
            yield self[k]

    def __reduce__(self):
        return (tuple, (tuple(self),))

    @property
    def n_built(self) -> int:
        """How many of the polygons were built (read) so far."""
        return sum(not isinstance(x, _Pending) for x in self._items)


@dataclass(frozen=True)
class ZoneObstacles:
    """What the planar search at height_m must avoid (clearance included).

    circles: (k, 3) (cx, cy, R) with R = external circle radius + planning clearance;
    polygons: footprints / no-fly zones grown by the planning clearance (a ``LazyGrown`` with the
    round offset and a scene cache: built when read); kept / ignored: building indices
    into scenario.buildings; circle_ids / polygon_ids: a label per obstacle for messages; footprints:
    the polygons before growing (one per polygon; empty when not recorded), grown by clearance_m
    with the ``offset`` joins (the exact engine refines the round offset lazily from them).
    """

    height_m: float
    circles: np.ndarray
    circle_ids: tuple[str, ...]
    polygons: tuple
    polygon_ids: tuple[str, ...]
    kept: tuple[int, ...]
    ignored: tuple[int, ...]
    footprints: tuple = ()
    clearance_m: float = 0.0
    offset: str = "round"


def planning_clearance_m(scenario: Scenario) -> float:
    """Horizontal clearance (m) of the planar search: the order's plus the flown path's corner
    margin (module docstring)."""
    return float(scenario.order.clearance_h_m) + corner_margin_m(scenario.vehicle.acceptance_radius_m)


def buildings_in_area(scenario: Scenario, cache=None) -> np.ndarray:
    """Indices of the buildings whose footprint grown by the planning clearance meets the
    flight area (the others can never touch a route kept inside the area). ``cache``: a
    ``cache.SceneCache`` bound to the scenario (an STRtree query, kept per area and clearance)."""
    if not scenario.buildings:
        return np.zeros(0, int)
    ch = planning_clearance_m(scenario)
    if cache is not None:
        return cache.in_area(scenario, ch)
    fps = np.array([b.footprint for b in scenario.buildings], dtype=object)
    near = shapely.dwithin(fps, scenario.flight_area, ch) if ch > 0 else shapely.intersects(fps, scenario.flight_area)
    return np.nonzero(near)[0]


def zone_heights(scenario: Scenario, cache=None) -> list[float]:
    """Flight heights (m above ground) of the zones, lowest first (section 4.1)."""
    o = scenario.order
    idx = buildings_in_area(scenario, cache)
    from .route3d import dropoff_height_m

    from .terrain_levels import terrain_levels, terrain_pad_floor_m

    # pads and the winch hover point, as local z (over terrain: their own ground + height)
    pad_floor = max(scenario.pad_z_m(o.pickup), dropoff_height_m(scenario), terrain_pad_floor_m(scenario))
    # the ceiling is above the ground under the vehicle: over terrain no level above the highest
    # ground + ceiling can keep it (plan() judges each zone's path against it)
    top = o.ceiling_m + (scenario.max_ground_m(scenario.flight_area) if scenario.terrain is not None else 0.0)
    extra = terrain_levels(scenario, pad_floor, top)  # [] on flat ground
    if len(idx) == 0 and not extra:
        h = max(o.clearance_v_m, pad_floor, 10.0)
        return [h] if h <= top + _EPS_M else []
    # roofs as local z: the highest ground under the footprint + height (height on flat ground)
    roofs = (cache.roofs_m[idx] if cache is not None
             else np.array([scenario.roof_m(scenario.buildings[i]) for i in idx], float))
    tops = np.unique(np.round(list(roofs + o.clearance_v_m) + extra, 9))
    return [float(h) for h in tops if h <= top + _EPS_M and h >= pad_floor - _EPS_M]


def zone_obstacles(scenario: Scenario, height_m: float, obstacles: str = "auto", offset: str = "round",
                   agl: bool = False, cache=None) -> ZoneObstacles:
    """The obstacles at flight height height_m (m above ground); polygons grown with the
    ``offset`` joins of ``geometry.buffer_footprint`` (round: circumscribed, or mitre). ``agl``:
    height_m is above the ground under the vehicle (zones/agl.py): a building blocks it by its
    height over its own ground, and the terrain is no obstacle. ``cache``: a ``cache.SceneCache``
    bound to the scenario (roofs, in-area index and grown footprints computed once per scene
    instead of once per zone)."""
    if obstacles not in OBSTACLE_MODES:
        raise InputError(f"obstacles must be one of {', '.join(OBSTACLE_MODES)}, got {obstacles!r}",
                         where="zones planner")
    if offset not in OFFSETS:
        raise InputError(f"offset must be one of {', '.join(OFFSETS)}, got {offset!r}", where="zones planner")
    o = scenario.order
    ch, cv = planning_clearance_m(scenario), o.clearance_v_m
    kept, ignored = [], []
    circles, circle_ids, polys, poly_ids, raw = [], [], [], [], []
    from .agl import keeps_building as agl_keeps

    idx = buildings_in_area(scenario, cache)
    roofs = (cache.roofs_m[idx] if cache is not None
             else np.array([scenario.roof_m(scenario.buildings[int(i)]) for i in idx], float))
    # the round offsets of the buildings built when read (LazyGrown): the certified engine
    # meshes its own offsets, built from the footprints
    lazy = cache is not None and offset == "round" and ch > 0
    if agl:
        below = np.array([not agl_keeps(scenario, scenario.buildings[int(i)], height_m) for i in idx], bool)
    else:
        # (the same float64 sums and comparison as building by building)
        below = np.asarray(roofs, float) + cv <= height_m + _EPS_M
    idx = np.asarray(idx, int)
    ignored = idx[below].tolist()
    for i in idx[~below].tolist():
        b = scenario.buildings[i]
        kept.append(i)
        as_circle = obstacles == "circles" or (obstacles == "auto" and b.circle is not None)
        if as_circle:
            cx, cy = b.centre
            circles.append((cx, cy, b.enclosing_radius_m + ch))
            circle_ids.append(b.id)
        else:
            polys.append(_Pending(i) if lazy else cache.grown(scenario, i, ch, offset)
                         if cache is not None else buffer_footprint(b.footprint, ch, offset=offset))
            raw.append(b.footprint)
            poly_ids.append(b.id)
    from .terrain_levels import terrain_obstacles

    for k, (foot, grown) in enumerate([] if agl else terrain_obstacles(scenario, height_m, ch, offset)):  # none if flat
        polys.append(grown)
        raw.append(foot)
        poly_ids.append(f"terrain {k}")
    for z in scenario.no_fly:
        # floor and ceiling are above the ground under the vehicle: at a constant level over
        # terrain they span the zone's lowest to highest ground; at an AGL level the height over
        # the ground under the zone varies with it: avoided always
        g_lo = g_hi = 0.0
        if scenario.terrain is not None:
            g_lo, g_hi = scenario.min_ground_m(z.polygon), scenario.max_ground_m(z.polygon)
        if agl or z.floor_m + g_lo - cv <= height_m <= z.ceiling_m + g_hi + cv:
            polys.append(buffer_footprint(z.polygon, ch, offset=offset))
            raw.append(z.polygon)
            poly_ids.append(f"no-fly {z.id}")
    grown = (LazyGrown(polys, lambda i: cache.grown(scenario, i, ch, offset))
             if lazy and any(isinstance(q, _Pending) for q in polys) else tuple(polys))
    return ZoneObstacles(float(height_m), np.asarray(circles, float).reshape(-1, 3), tuple(circle_ids),
                         grown, tuple(poly_ids), tuple(kept), tuple(ignored), tuple(raw), ch, offset)
