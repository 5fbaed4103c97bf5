"""Zones planner: Li & Liu 2022 (002) sections 3-4, faithful and then globally optimal.

For every height zone (section 4.1, ``heights``) the planner finds the horizontal path at the
zone's bottom height avoiding the buildings higher than it, prices take-off + cruise + landing
with the vehicle's energy model (eqs. 5-8; ``route3d``) and returns the route of the zone of
minimum total energy (section 4.2), with the per-zone table (like Table 8) in ``Route.table``.

Methods:
  "exact"   (default) the globally shortest collision-free path in the plane: a tangent
            visibility graph with true arcs among circles (``circles``, Dijkstra) or, among
            polygons, Polyanya on the triangulated free space (``navmesh``); the lazily built
            tangent visibility graph (``polygons``) is the second exact polygon engine;
  "voronoi" the paper's method: Voronoi safe nodes, eq. (9) bypasses, Floyd (``voronoi``).

Planning for the path flown (issue 13): obstacles are grown by ``heights.planning_clearance_m``
(the order's clearance plus the fillet and rounding margin of the mission's waypoints) and the
search runs inside ``planning_area`` (the flight area inset by the autopilot's fence margin,
ArduPilot FENCE_MARGIN, groundplanner.mission.fence). A pad that lies in one of those margins
(closer to a building than clearance + margin, or to the area's edge than the fence margin) is
joined by a straight access leg to the nearest free point (``_access_point``), so the margins
bind the horizontal legs, not the vertical climb and descent at the pad.

Public API: ``plan(scenario, ...) -> Route`` and ``plot(scenario, route, path)``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.errors import GEOSException

from ...energy.flown import stops_at_waypoints
from ...errors import InfeasibleError, InputError
from ...mission.fence import FENCE_MARGIN_M, inner_area
from ...mission.flown import CLEARANCE_EPS_M, corner_margin_m
from ...scenario.flown import flown_behaviour
from ...scenario.model import Scenario
from ..route import Route
from .cache import SceneCache
from .circles import shortest_path_circles
from .geometry import OFFSETS, Arc, PlanarPath, circle_polygon, is_convex_polygon, offset_tolerance_pct
from .heights import OBSTACLE_MODES, ZoneObstacles, grown_reach_m, planning_clearance_m, zone_heights, zone_obstacles
from .navmesh import NavMesh, shortest_path_navmesh
from .polygons import PolygonScene, shortest_path_polygons
from . import round_plan
from .round_plan import _ellipse, exact_round  # noqa: F401  (the certified round offset, issue 20)
from .route3d import (CORNER_TOLERANCE_M, LegEnergy, build_route, column_wind_reason, corner_cost,
                      cruise_ground_speeds, dropoff_height_m, hover_energy_j, leg_energy, leg_ramps, stop_cost,
                      _column_j)
from .voronoi import safe_nodes, shortest_path_voronoi

__all__ = ["plan", "plot", "plan_zone", "ZonePlan", "METHODS", "OBSTACLE_MODES", "OFFSETS", "TABLE7_M"]

log = logging.getLogger(__name__)

METHODS = ("exact", "voronoi")
CIRCLE_ENGINE_MAX = 300        # beyond this many circles the polygon engine is used (no O(n^3))
COMPARE_MAX = 200              # the other method's length is reported beside when this small
SAFE_NODES_MAX = 5000          # Voronoi safe nodes are computed for the plot up to this size
ARC_OFFSET_M = 0.05            # arcs are flown as circumscribed polylines at most this far out

# Table 7 of Li & Liu 2022: flight height -> (method of the paper, PSO) path lengths, m
TABLE7_M = {10.0: (2392.82, 2565.8), 20.0: (2357.32, 2553.45), 30.0: (2350.03, 2426.37),
            40.0: (2350.03, 2422.67), 50.0: (2331.11, 2396.9)}


@dataclass
class ZonePlan:
    """The planar result of one zone."""

    height_m: float
    obstacles: ZoneObstacles
    method: str
    path: PlanarPath | None = None
    reason: str = ""
    safe_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    plan_time_s: float = 0.0
    compare: dict = field(default_factory=dict)
    #: (q_start, q_goal, length m) of the path between the access points (``_access_point``), the
    #: part a higher zone's search can bound its own by (``_ellipse_area``)
    core: tuple | None = None
    #: the search area was cut to the ellipse of a lower zone's route (its major axis, m)
    ellipse_m: float | None = None
    #: the longest path between the access points that could still beat the best route found
    #: (``LengthBound.core_max_m``, m), when the search was bounded by it
    bound_m: float | None = None
    #: what the bound proved when no route was found within it: ("searched", bound_m), no path of
    #: at most bound_m; ("higher zone", length_m), not searched, a higher zone's path (a subset of
    #: its obstacles) is longer than the bound; ("lower bound", length_m), the certified round
    #: offset's lower scene (``round_plan``) proved the path at least that long, above the bound.
    #: Either way the zone cannot beat the best route.
    bounded_out: tuple | None = None
    #: (q_start, q_goal): where the path between the access legs starts and ends
    access: tuple | None = None
    #: the certified round offset: a lower bound (m) of the shortest path round the true round
    #: offsets between the access points (its lower scene's route; ``core`` holds the route's
    #: own length, no lower bound): what a lower zone's path is at least (``_length_fact``)
    core_lower_m: float | None = None

    @property
    def feasible(self) -> bool:
        return self.path is not None

    def polyline(self) -> np.ndarray:
        return self.path.polyline(ARC_OFFSET_M)


#: the polygon arrays and STRtrees of the last zone obstacle sets _endpoint_conflict met (a batch
#: worker's zone obstacles are kept per scene, cache.SceneCache.memo: two pads per zone and order
#: tested against 10,000 polygons cost ~50 ms an order on the 10,000-building city)
_POLYGON_TREES: dict[int, tuple] = {}
POLYGON_TREES_MAX = 32


def _polygon_tree(obs: ZoneObstacles) -> tuple[shapely.STRtree, float]:
    """(STRtree, reach): the polygons within d of a point are among the tree's items within
    d + reach of it, by index into obs.polygons. With the footprints recorded the tree holds
    them (reach ``heights.grown_reach_m``: the grown polygons are built only where read,
    ``heights.LazyGrown``), else the polygons themselves (reach 0)."""
    got = _POLYGON_TREES.get(id(obs))
    if got is not None and got[0] is obs:   # (held here, so its id stays its own)
        return got[1], got[2]
    if len(obs.footprints) == len(obs.polygons):
        tree, reach = shapely.STRtree(np.array(obs.footprints, dtype=object)), grown_reach_m(obs.clearance_m)
    else:
        tree, reach = shapely.STRtree(np.array(obs.polygons, dtype=object)), 0.0
    while len(_POLYGON_TREES) >= POLYGON_TREES_MAX:
        _POLYGON_TREES.pop(next(iter(_POLYGON_TREES)))
    _POLYGON_TREES[id(obs)] = (obs, tree, reach)
    return tree, reach


def _polygons_near(obs: ZoneObstacles, pt, distance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(indices ascending, polygons) of the obs.polygons that may come within distance_m of
    point pt: a superset of those that do (the tree's boxes, grown by the reach)."""
    tree, reach = _polygon_tree(obs)
    if reach > 0 or distance_m > 0:
        cand = np.sort(tree.query(pt, predicate="dwithin", distance=distance_m + reach))
    else:
        cand = np.sort(tree.query(pt))   # the polygons whose box holds p: the others cannot
    return cand, np.array([obs.polygons[int(k)] for k in cand], dtype=object)


def _endpoint_conflict(p: np.ndarray, obs: ZoneObstacles, label: str, margin_m: float = 0.0) -> str:
    """A message when pad p lies inside an obstacle deeper than margin_m (inside the building
    grown by the order's own clearance, when the obstacles carry margin_m more), else ''."""
    c = obs.circles
    if len(c):
        d = np.hypot(c[:, 0] - p[0], c[:, 1] - p[1])
        bad = np.nonzero(d < (c[:, 2] - margin_m) * (1 - 1e-9))[0]
        if len(bad):
            return f"{label} inside building {obs.circle_ids[bad[0]]} (clearance included)"
    if obs.polygons:
        pt = shapely.points(p)
        cand, near = _polygons_near(obs, pt, 0.0)
        inside = shapely.contains_properly(near, pt) if len(cand) else np.zeros(0, bool)
        if margin_m > 0 and inside.any():
            k = np.nonzero(inside)[0]
            inside[k] = shapely.distance(shapely.boundary(near[k]), pt) > margin_m * (1 + 1e-9)
        if inside.any():
            pid = obs.polygon_ids[int(cand[np.nonzero(inside)[0][0]])]
            return f"{label} inside {'' if pid.startswith(('no-fly', 'terrain')) else 'building '}{pid} (clearance included)"
    return ""


ACCESS_SEARCH_M = 5.0   # how far round a pad the access point is looked for, beyond the margins
ACCESS_INSET_M = 1e-3   # the access point stands this far inside the free space (not on its edge)


def planning_area(scenario: Scenario):
    """The flight area the search runs in: inset by the fence margin, and on a non-convex area by
    the corner margin too (a path bends at the area's reflex corners, and the fillet flown there
    cuts towards the edge); the flight area itself when the inset leaves no single polygon."""
    area = scenario.flight_area
    m = FENCE_MARGIN_M
    if not is_convex_polygon(area):
        m += corner_margin_m(scenario.vehicle.acceptance_radius_m)
    inner = inner_area(area, m)
    if inner.is_empty or inner.geom_type != "Polygon":
        log.warning("zones: the flight area is too narrow for the %g m fence margin; planning in the area itself", m)
        return area
    return inner


def _access_point(p: np.ndarray, obs: ZoneObstacles, area, label: str, margin_m: float) -> tuple[np.ndarray, str]:
    """(where the horizontal path starts for pad p, reason it cannot): p itself when it is in the
    free space of the search, else the nearest free point within the margins' reach."""
    pt = shapely.points(p)
    c = obs.circles
    near_c = np.zeros(0, int)
    if len(c):
        d = np.hypot(c[:, 0] - p[0], c[:, 1] - p[1])
        near_c = np.nonzero(d < c[:, 2] + margin_m + ACCESS_SEARCH_M)[0]
        in_c = bool(np.any(d[near_c] < c[near_c, 2]))
    else:
        in_c = False
    near_p, polys = _polygons_near(obs, pt, margin_m + ACCESS_SEARCH_M) if obs.polygons else (np.zeros(0, int), None)
    if len(near_p):
        hit = shapely.dwithin(polys, pt, margin_m + ACCESS_SEARCH_M)
        near_p, polys = near_p[hit], polys[hit]
    in_p = bool(np.any(shapely.contains_properly(polys, pt))) if len(near_p) else False
    if not in_c and not in_p and area.covers(pt):
        return p, ""
    reach = margin_m + FENCE_MARGIN_M + ACCESS_SEARCH_M
    region = shapely.intersection(area, pt.buffer(reach, 32))
    blocked = [circle_polygon(*c[i], max_offset_m=0.01) for i in near_c] + (list(polys) if len(near_p) else [])
    if blocked:
        region = shapely.difference(region, shapely.union_all(blocked))
    region = shapely.buffer(region, -ACCESS_INSET_M)
    if region.is_empty:
        return p, f"{label} is walled in by the clearance and fence margins"
    q = np.asarray(shapely.get_coordinates(shapely.shortest_line(region, pt))[0], float)
    return q, ""


def _with_access(path: PlanarPath | None, start, q_start, goal, q_goal) -> PlanarPath | None:
    """path from q_start to q_goal with the straight access legs from the pads prepended / appended."""
    if path is None:
        return None
    verts = [np.asarray(v, float) for v in path.vertices]
    arcs: list[Arc | None] = list(path.arcs)
    if np.hypot(*(np.asarray(q_start) - start)) > 1e-9:
        verts.insert(0, np.asarray(start, float))
        arcs.insert(0, None)
    if np.hypot(*(np.asarray(q_goal) - goal)) > 1e-9:
        verts.append(np.asarray(goal, float))
        arcs.append(None)
    return PlanarPath(np.asarray(verts), tuple(arcs), path.engine, path.stats)


def _polygon_engines(start, goal, polys, area, bound_m: float | None = None, mesh_cache=None,
                     mesh_key=None) -> PlanarPath | None:
    """``mesh_cache`` / ``mesh_key``: a ``cache.SceneCache`` and the key of this obstacle set
    (``_mesh_key``): the mesh is taken from the cache, or built and kept there."""
    try:
        if mesh_cache is not None and mesh_key is not None:
            mesh = mesh_cache.mesh(mesh_key, lambda: NavMesh(polys, area))
        else:
            mesh = NavMesh(polys, area)
    except GEOSException as err:  # a triangulation GEOS refuses: the other exact engine
        log.warning("zones: free-space mesh failed (%s); using the visibility graph engine", err)
        return shortest_path_polygons(start, goal, PolygonScene(polys, area))
    return shortest_path_navmesh(start, goal, mesh, bound_m=bound_m)


def _exact_round(start, goal, obs: ZoneObstacles, area, circle_polys) -> PlanarPath | None:
    """``round_plan.exact_round`` without a length bound: the certified route, or None."""
    return exact_round(start, goal, obs, area, circle_polys).path


def _mesh_key(scenario: Scenario, obs: ZoneObstacles, obstacles: str, area) -> tuple:
    """What a zone's free-space mesh depends on: the obstacle set (buildings kept, the other
    obstacles by id; terrain obstacles change with the height under one id, so then the height
    too), how buildings become obstacles, the offset, the clearance and the search area."""
    terrain = any(pid.startswith("terrain") for pid in obs.polygon_ids)
    return (obs.kept, obs.polygon_ids, obs.circle_ids, obstacles, obs.offset, float(obs.clearance_m), ARC_OFFSET_M, area.wkb,
            obs.height_m if terrain else None)


def _exact(start, goal, obs: ZoneObstacles, area, mesh_cache=None, mesh_key=None,
           bound_m: float | None = None) -> PlanarPath | None:
    """The exact engine for obs. ``bound_m``: only a path of at most that length is wanted (the
    polygon engines return None when there is none; the circle engine ignores it)."""
    if not obs.polygons and len(obs.circles) <= CIRCLE_ENGINE_MAX and is_convex_polygon(area):
        return shortest_path_circles(start, goal, obs.circles, area)
    # (a non-convex area: a shortest path may bend at its reflex corners, which the circle
    # engine's tangent graph does not hold; the mesh does)
    circle_polys = [circle_polygon(*c, max_offset_m=ARC_OFFSET_M) for c in obs.circles]
    if (obs.offset == "round" and obs.clearance_m > 0 and obs.polygons
            and len(obs.footprints) == len(obs.polygons)):
        return _exact_round(start, goal, obs, area, circle_polys)
    return _polygon_engines(start, goal, list(obs.polygons) + circle_polys, area, mesh_cache=mesh_cache,
                            mesh_key=mesh_key, bound_m=bound_m)


#: a whole-area mesh's size per obstacle (MB; cache.mesh_size_mb of the 10,000-building city's
#: zones: 2.6-2.7 KB), to judge whether a batch's cache has room for one more
WHOLE_MESH_MB_PER_OBSTACLE = 0.003
ELLIPSE_SIDES = 64       # sides of the polygon circumscribing a search ellipse
ELLIPSE_PAD_M = 1.0      # and this much larger all round (rounding)
ELLIPSE_MAX_SHARE = 0.8  # an ellipse covering more of the area than this is not worth a mesh of its own


def _ellipse_area(area, q_start, q_goal, length_m: float):
    """The search area cut to the ellipse of foci q_start, q_goal and major axis length_m (every
    path no longer than length_m between them lies inside it), as a polygon circumscribing the
    ellipse ELLIPSE_PAD_M larger; None when that would not cut the area much."""
    a = 0.5 * float(length_m) + ELLIPSE_PAD_M
    c = 0.5 * float(np.hypot(*(np.asarray(q_goal) - q_start)))
    b = math.sqrt(max(a * a - c * c, 0.0)) + ELLIPSE_PAD_M
    if math.pi * a * b > ELLIPSE_MAX_SHARE * area.area:
        return None
    t = (np.arange(ELLIPSE_SIDES) + 0.5) * 2.0 * math.pi / ELLIPSE_SIDES
    grow = 1.0 / math.cos(math.pi / ELLIPSE_SIDES)   # the polygon contains the unit circle's ...
    u, v = a * grow * np.cos(t), b * grow * np.sin(t)  # ... affine image: the ellipse
    d = np.asarray(q_goal, float) - q_start
    ang = math.atan2(d[1], d[0])
    cx, cy = 0.5 * (np.asarray(q_start, float) + q_goal)
    ring = np.column_stack([cx + u * math.cos(ang) - v * math.sin(ang), cy + u * math.sin(ang) + v * math.cos(ang)])
    cut = shapely.intersection(area, shapely.Polygon(ring))
    if cut.is_empty or cut.geom_type != "Polygon":
        return None
    return cut


def _obstacles_within(obs: ZoneObstacles, region) -> ZoneObstacles:
    """obs with only the obstacles that meet region (the others cannot touch a path inside it)."""
    import dataclasses

    keep_p = [k for k, hit in enumerate(shapely.intersects(np.array(obs.polygons, dtype=object), region))
              if hit] if obs.polygons else []
    c = obs.circles
    keep_c = (np.nonzero(shapely.distance(shapely.points(c[:, :2]), region) <= c[:, 2])[0]
              if len(c) else np.zeros(0, int))
    return dataclasses.replace(
        obs, circles=c[keep_c], circle_ids=tuple(obs.circle_ids[k] for k in keep_c),
        polygons=tuple(obs.polygons[k] for k in keep_p), polygon_ids=tuple(obs.polygon_ids[k] for k in keep_p),
        footprints=tuple(obs.footprints[k] for k in keep_p) if len(obs.footprints) == len(obs.polygons) else ())


@dataclass(frozen=True)
class LengthBound:
    """How long a zone's path may be and still beat the best route found (exact, monotone scenes).

    In calm air over flat ground a zone's route energy is at least ``bound_j`` (its straight-line
    bound, ``zone_bound_terms``) + ``per_m_j`` x (P - d), P the length of its priced polyline and
    d = ``straight_m`` the straight line: cruise (eq. 5) is linear in the length and the ramps and
    corners only add. P is the access legs plus the path between the access points (at least its
    length), so a zone whose path between q_s and q_g is longer than

        core_max = (best_j - bound_j) / per_m_j + d - |s q_s| - |q_g g|

    costs more than ``best_j`` (the best route's energy, with the planner's BOUND_MARGIN): the exact
    search looks for a path of at most core_max only (``navmesh.shortest_path_navmesh``'s
    bound_m), inside the ellipse of foci q_s, q_g and major axis core_max, and no path there
    proves the zone out. ``higher``: (q_s, q_g, length m, strict) of zones whose obstacles are a
    subset of this zone's (higher zones of a scene with buildings only: ``plan``'s monotone rule)
    and the length their path between those access points has (strict False) or exceeds (True,
    a bounded search that found none): this zone's path between the same access points is at
    least as long, and when that is above core_max the zone is not searched at all."""

    best_j: float
    bound_j: float
    per_m_j: float
    straight_m: float
    higher: tuple = ()
    #: (bound_j, per_m_j) of the next lower zone, still to be searched: the search looks for a
    #: path up to the larger of the two zones' core_max, so that finding none rules out both
    #: (the lower zone's path is at least as long, between the same access points)
    lower_zone: tuple | None = None

    def core_max_m(self, start, q_start, goal, q_goal) -> float:
        """The longest path between the access points with which this zone can still win."""
        return self._core_max(self.bound_j, self.per_m_j, start, q_start, goal, q_goal)

    def search_m(self, start, q_start, goal, q_goal) -> float:
        """The length the search looks up to: core_max, or the next lower zone's when larger."""
        own = self.core_max_m(start, q_start, goal, q_goal)
        if self.lower_zone is None:
            return own
        return max(own, self._core_max(*self.lower_zone, start, q_start, goal, q_goal))

    def _core_max(self, bound_j, per_m_j, start, q_start, goal, q_goal) -> float:
        if per_m_j <= 0:
            return math.inf
        access = float(np.hypot(*(np.asarray(q_start) - start))) + float(np.hypot(*(np.asarray(q_goal) - goal)))
        return (self.best_j - bound_j) / per_m_j + self.straight_m - access

    def rules_out(self, q_start, q_goal, core_max_m: float) -> float | None:
        """A length this zone's path between the access points is known to reach (a higher
        zone's path between the same points, or a bound it was shown to exceed) beyond
        core_max_m, or None."""
        for qs, qg, L, strict in self.higher:
            if (np.array_equal(qs, q_start) and np.array_equal(qg, q_goal)
                    and (L > core_max_m * (1.0 + LENGTH_MARGIN) or (strict and L >= core_max_m))):
                return float(L)
        return None


#: a zone is left out when a length it cannot be shorter than exceeds its core_max by this
#: fraction (the lengths are float sums of the same vertices; the energy margin is on top)
LENGTH_MARGIN = 1e-9


def _zone_safe_nodes(obs: ZoneObstacles, area, cache: SceneCache | None = None) -> np.ndarray:
    """The Voronoi safe nodes of the zone's buildings (the plot's, up to SAFE_NODES_MAX buildings;
    kept in the scene cache: they depend on the zone's obstacles and the area, not the order)."""
    if len(obs.kept) > SAFE_NODES_MAX:
        return np.zeros((0, 2))
    if cache is None:
        return safe_nodes(_voronoi_circles(obs), area)
    key = (obs.kept, obs.circle_ids, obs.polygon_ids, obs.offset, float(obs.clearance_m), area.wkb)
    return cache.memo("safe_nodes", key, lambda: safe_nodes(_voronoi_circles(obs), area))


def _voronoi_circles(obs: ZoneObstacles) -> np.ndarray:
    """Faithful mode works on external circles: polygons by their external circle (centroid,
    farthest vertex), as Building.enclosing_radius_m."""
    if not obs.polygons:
        return obs.circles
    polys = np.array(obs.polygons, dtype=object)
    cen = shapely.get_coordinates(shapely.centroid(polys))
    xy, idx = shapely.get_coordinates(shapely.convex_hull(polys), return_index=True)
    d = np.hypot(xy[:, 0] - cen[idx, 0], xy[:, 1] - cen[idx, 1])
    r = np.zeros(len(polys))
    np.maximum.at(r, idx, d)
    return np.vstack([obs.circles, np.column_stack([cen, r])])


def plan_zone_obstacles(scenario: Scenario, height_m: float, method: str, obstacles: str, offset: str,
                        agl: bool, cache: SceneCache | None) -> ZoneObstacles:
    """The obstacles ``plan_zone`` avoids at height_m (kept in the cache, which must be bound to
    the scenario, on flat ground)."""
    o = scenario.order
    mode, off = ("circles", "round") if method == "voronoi" else (obstacles, offset)
    if cache is not None and scenario.terrain is None:
        # the same for every order over the scene (buildings, roofs, no-fly zones: the cache's)
        return cache.memo("zone obstacles", (float(height_m), mode, off, bool(agl), planning_clearance_m(scenario),
                                             float(o.clearance_v_m), scenario.flight_area.wkb),
                          lambda: zone_obstacles(scenario, height_m, mode, off, agl=agl, cache=cache))
    return zone_obstacles(scenario, height_m, mode, off, agl=agl, cache=cache)


def plan_zone(scenario: Scenario, height_m: float, *, method: str = "exact", obstacles: str = "auto",
              offset: str = "round", agl: bool = False, cache: SceneCache | None = None,
              lower_cores=(), length_bound: LengthBound | None = None, with_safe_nodes: bool = True) -> ZonePlan:
    """Horizontal path of one zone (no energy): the planar part of ``plan``. ``agl``: height_m
    is above the ground under the vehicle (zones/agl.py). ``cache``: a ``cache.SceneCache``
    (bound to the scenario here) whose grown footprints and meshes are used.

    ``lower_cores``: ``ZonePlan.core`` of zones whose obstacles contain this zone's (lower zones
    of a scene without no-fly zones or terrain). Their paths run in this zone's free space too, so
    this zone's path between its access points q_s, q_g is at most
    U = min |q_s - q_s'| + L' + |q_g' - q_g| long and lies in the ellipse of foci q_s, q_g and
    major axis U: the exact search runs in the area cut to it (``_ellipse_area``), on the
    obstacles meeting it, and finds the same shortest path. With the certified round offset U
    bounds the shortest route round the true round offsets (a lower zone's certified route keeps
    them), and ``round_plan.exact_round`` prunes its lower searches at it.

    ``length_bound`` (a ``LengthBound``, exact method; with the certified round offset of the
    shortest route round the true round offsets, ``round_plan.exact_round``): only a
    path of at most ``core_max_m`` can make this zone the best, so the search looks for such a
    path only, in the ellipse of that major axis (or in the whole area's mesh when the scene
    cache holds it or keeps whole-area meshes: ``SceneCache.whole_area``); when it finds none, or a
    higher zone's path is already longer, ``ZonePlan.bounded_out`` says so and the zone has no
    path (it is not infeasible: it cannot win).

    ``with_safe_nodes``: the Voronoi safe nodes of the zone for the plot (exact method, up to
    SAFE_NODES_MAX buildings; ``plan`` asks for them for the chosen zone only)."""
    o = scenario.order
    start = np.array(o.pickup.xy, float)
    goal = np.array(o.dropoff.xy, float)
    if cache is not None:
        cache.bind(scenario)
    obs = plan_zone_obstacles(scenario, height_m, method, obstacles, offset, agl, cache)
    zp = ZonePlan(height_m=float(height_m), obstacles=obs, method=method)
    t0 = time.perf_counter()
    margin = corner_margin_m(scenario.vehicle.acceptance_radius_m)
    reason = (_endpoint_conflict(start, obs, "pickup", margin)
              or _endpoint_conflict(goal, obs, "drop-off", margin))
    if reason:
        zp.reason = reason
        return zp
    area = planning_area(scenario)
    q_start, why_s = _access_point(start, obs, area, "pickup", margin)
    q_goal, why_g = _access_point(goal, obs, area, "drop-off", margin)
    if why_s or why_g:
        zp.reason = why_s or why_g
        return zp

    qs0, qg0 = q_start, q_goal
    zp.access = (np.asarray(q_start, float), np.asarray(q_goal, float))

    def framed(path):
        return _with_access(path, start, q_start, goal, q_goal)

    if method == "voronoi":
        circles = _voronoi_circles(obs)
        vp, zp.safe_nodes = shortest_path_voronoi(q_start, q_goal, circles, area)
        if vp is None and area is not scenario.flight_area:
            # eq. (9) bypasses round circles that reach into the fence margin (li2022-urban's
            # buildings 1 and 20 come within 1 m of its edge) find no chain in the inset area:
            # the paper's method plans in the flight area itself, and the mission is then
            # checked against the area, not the margin (Mission.meta["area_rule"])
            vp, zp.safe_nodes = shortest_path_voronoi(start, goal, circles, scenario.flight_area)
            if vp is not None:
                vp = PlanarPath(vp.vertices, vp.arcs, vp.engine, {**vp.stats, "fence_margin": False})
                log.warning("zones: voronoi at %g m has no route inside the %g m fence margin; planned in the "
                            "flight area itself", height_m, FENCE_MARGIN_M)
            q_start, q_goal = start, goal
        zp.path = framed(vp)
        zp.plan_time_s = time.perf_counter() - t0
        if len(circles) <= COMPARE_MAX:
            ex = _with_access(_exact(qs0, qg0, obs, area), start, qs0, goal, qg0)
            zp.compare["exact_length_m"] = None if ex is None else ex.length_m
    else:
        round_refined = (obs.offset == "round" and obs.clearance_m > 0 and obs.polygons
                         and len(obs.footprints) == len(obs.polygons))
        cut = None
        ub = math.inf
        bound = None
        # the polygon engines honour a length bound; the circle engine (true arcs, few circles,
        # convex area) searches in full
        polygon_engine = bool(obs.polygons) or len(obs.circles) > CIRCLE_ENGINE_MAX or not is_convex_polygon(area)
        if length_bound is not None and polygon_engine:
            bound = length_bound.core_max_m(start, q_start, goal, q_goal)
            straight = float(np.hypot(*(q_goal - q_start)))
            lower_m = straight if straight > bound * (1.0 + LENGTH_MARGIN) else length_bound.rules_out(
                q_start, q_goal, bound)
            if lower_m is not None:
                zp.bounded_out = ("higher zone", lower_m)
                zp.bound_m = bound
                why = ("the straight line between its access points" if lower_m == straight else
                       "a higher zone's path, whose buildings it avoids too")
                zp.reason = (f"not searched: its path is at least {lower_m:.1f} m long ({why}), above the "
                             f"{max(bound, 0.0):.1f} m that could beat the best route's {length_bound.best_j:.0f} J")
                zp.plan_time_s = time.perf_counter() - t0
                return zp
            zp.bound_m = bound
            bound = max(bound, length_bound.search_m(start, q_start, goal, q_goal))
        key = _mesh_key(scenario, obs, obstacles, area) if cache is not None else None
        # (only where the polygon engine runs either way: with polygons among the obstacles; the
        # circle engine's choice depends on how many circles there are and the area's convexity)
        if obs.polygons and not round_refined:
            if lower_cores:
                ub = min(float(np.hypot(*(q_start - qs))) + L + float(np.hypot(*(qg - q_goal)))
                         for qs, qg, L in lower_cores)
            if bound is not None:
                ub = min(ub, max(bound, float(np.hypot(*(q_goal - q_start)))))
            # a whole-area mesh a batch keeps (or has) serves every order; an ellipse's is built
            # for this order only
            whole = cache is not None and (cache.has_mesh(key) or (
                cache.whole_area and cache.has_room(WHOLE_MESH_MB_PER_OBSTACLE * len(obs.polygons))))
            if math.isfinite(ub) and not whole:
                cut = _ellipse_area(area, q_start, q_goal, ub)
                if cut is not None:
                    zp.ellipse_m = ub
        lower_m = None
        if round_refined:   # (round_plan: searched within the bound, stopped above core_max)
            # (a lower zone's certified route keeps the clearance of this zone's buildings too)
            up = min((float(np.hypot(*(q_start - qs))) + L + float(np.hypot(*(qg - q_goal)))
                      for qs, qg, L in lower_cores), default=None)
            res = exact_round(q_start, q_goal, obs, area, [circle_polygon(*c, max_offset_m=ARC_OFFSET_M)
                                                           for c in obs.circles], bound_m=bound,
                              stop_m=None if zp.bound_m is None else zp.bound_m * (1.0 + LENGTH_MARGIN),
                              upper_m=up, guides=round_plan.guides_for(cache))
            core, lower_m = res.path, res.lower_m
        elif cut is not None:
            core = _exact(q_start, q_goal, _obstacles_within(obs, cut), cut, bound_m=bound)
        else:
            core = _exact(q_start, q_goal, obs, area, cache, key, bound_m=bound)
        if core is None and lower_m is not None:   # round: the path is at least lower_m > core_max
            zp.bounded_out = ("lower bound", lower_m)
        elif core is None and bound is not None:   # no path of at most bound (>= zp.bound_m)
            zp.bounded_out = ("searched", bound)
        if core is not None:
            zp.core = (np.asarray(q_start, float), np.asarray(q_goal, float), float(core.length_m))
            zp.core_lower_m = core.stats.get("offset_lower_length_m") if round_refined else None
        zp.path = framed(core)
        zp.plan_time_s = time.perf_counter() - t0
        if not obs.polygons and len(obs.circles) <= COMPARE_MAX:
            vp, zp.safe_nodes = shortest_path_voronoi(q_start, q_goal, obs.circles, area)
            vp = framed(vp)
            zp.compare["voronoi_length_m"] = None if vp is None else vp.length_m
        elif with_safe_nodes:
            zp.safe_nodes = _zone_safe_nodes(obs, area, cache)
    if zp.path is None and zp.bounded_out is not None and zp.bounded_out[0] == "lower bound":
        L, B = zp.bounded_out[1], max(zp.bound_m, 0.0)
        zp.reason = (f"its path round the clearance is at least {L:.1f} m long (the certified lower bound of "
                     f"the round offset), above the {B:.1f} m that could beat the best route's "
                     f"{length_bound.best_j:.0f} J" if L > B else
                     f"no route round its refined clearance offsets of at most {B:.1f} m, the length that could "
                     f"beat the best route's {length_bound.best_j:.0f} J (its path is at least {L:.1f} m long)")
    elif zp.path is None and zp.bounded_out is not None:
        zp.reason = (f"no path of at most {max(zp.bounded_out[1], 0.0):.1f} m; one of at most "
                     f"{max(zp.bound_m, 0.0):.1f} m could have beaten the best route's {length_bound.best_j:.0f} J")
    elif zp.path is None:
        zp.reason = ("no edge chain from start to goal through the safe nodes (eq. 9 allows one building "
                     "per edge)" if method == "voronoi" else "goal walled in: no collision-free path in the flight area")
    return zp


def _wind_reason(scenario: Scenario, poly: np.ndarray, height_m: float) -> str:
    """Why the order's wind makes a zone's route unflyable for the vehicle, or '' (the planner
    refuses rather than price a flight the playback would see stall)."""
    o = scenario.order
    zd = dropoff_height_m(scenario)
    why = (column_wind_reason(scenario, scenario.pad_z_m(o.pickup), height_m, "pickup")
           or column_wind_reason(scenario, zd, height_m, "drop-off")
           or cruise_ground_speeds(scenario, poly, height_m)[1])
    if not why and o.return_to_launch:
        why = cruise_ground_speeds(scenario, poly[::-1], height_m)[1]
    return why


def _check_args(scenario: Scenario, method, flight_height_m, obstacles, length_scale, offset="round") -> None:
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}", where="--method")
    if obstacles not in OBSTACLE_MODES:
        raise InputError(f"obstacles must be one of {', '.join(OBSTACLE_MODES)}, got {obstacles!r}",
                         where="--obstacles")
    if offset not in OFFSETS + ("auto",):
        raise InputError(f"offset must be one of auto, {', '.join(OFFSETS)}, got {offset!r}", where="--offset")
    if method == "voronoi" and obstacles == "footprints":
        raise InputError("method voronoi works on the external circles of Li & Liu 2022; use obstacles "
                         "'circles' or 'auto', or method exact for footprints", where="--obstacles")
    area = scenario.flight_area.buffer(1e-6)
    for label, pad in (("pickup", scenario.order.pickup), ("drop-off", scenario.order.dropoff)):
        if not area.covers(pad.point()):
            raise InputError(f"{label} ({pad.x_m:g}, {pad.y_m:g}) m is outside the flight area", where="order")
    if not (isinstance(length_scale, (int, float)) and math.isfinite(length_scale) and length_scale > 0):
        raise InputError(f"length scale must be a number > 0, got {length_scale!r}", where="--length-scale")
    if flight_height_m is not None:
        o = scenario.order
        if not (isinstance(flight_height_m, (int, float)) and math.isfinite(flight_height_m) and flight_height_m > 0):
            raise InputError(f"flight height must be a number > 0 m, got {flight_height_m!r}", where="--flight-height")
        # (over terrain a constant level may stand above the ceiling's local z over low ground
        # only: each zone's path is judged against the ceiling above the ground under it)
        top = o.ceiling_m + (scenario.max_ground_m(scenario.flight_area) if scenario.terrain is not None else 0.0)
        if flight_height_m > top:
            raise InputError(f"flight height {flight_height_m:g} m is above the ceiling {o.ceiling_m:g} m",
                             where="--flight-height")
        lowest = max(scenario.pad_z_m(o.pickup), dropoff_height_m(scenario))
        if flight_height_m < lowest:
            raise InputError(f"flight height {flight_height_m:g} m is below a pad / hover height {lowest:g} m",
                             where="--flight-height")


ARC_RUN_MAX_TURN_RAD = math.radians(25.0)   # a vertex turning less than this, on a short chord, is an arc's
ARC_RUN_MAX_CHORD_M = 3.0


def _seg_dist(p, a, b) -> float:
    ab = b - a
    L2 = float(ab @ ab)
    t = 0.0 if L2 <= 0 else min(1.0, max(0.0, float((p - a) @ ab) / L2))
    return float(np.hypot(*(p - a - t * ab)))


def _builder_arcs(P: np.ndarray, tol_m: float = CORNER_TOLERANCE_M, keep=None) -> np.ndarray:
    """P with each arc (>= 4 vertices on one circle, ``mission.simplify.find_arcs``) replaced by
    the polygon the mission builder flies instead: circumscribed, vertices at most tol_m (its
    simplify tolerance) outside the circle, the sweep in equal steps; then vertices within tol_m
    of the leg that replaces them are merged, as the builder does (``_greedy_merge``)."""
    from ...mission.simplify import find_arcs

    if len(P) < 4:
        return P
    arcs = find_arcs(np.column_stack([P, np.zeros(len(P))]), set())
    if not arcs:
        return _greedy_merge(P, tol_m, keep)
    pts: list[np.ndarray] = []
    k = 0
    for i, j, cx, cy, r, _turn in arcs:
        pts.extend(P[k:i + 1])
        a = np.arctan2(P[i:j + 1, 1] - cy, P[i:j + 1, 0] - cx)
        sweep = float(np.sum((np.diff(a) + np.pi) % (2 * np.pi) - np.pi))
        d_max = min(2.0 * math.acos(1.0 / (1.0 + tol_m / r)), math.pi / 2) if r > 0 else math.pi / 2
        m = max(1, math.ceil(abs(sweep) / d_max - 1e-9))
        D = sweep / m
        rr = r / math.cos(D / 2)
        ang = a[0] + (np.arange(m) + 0.5) * D
        pts.extend(np.column_stack([cx + rr * np.cos(ang), cy + rr * np.sin(ang)]))
        pts.append(P[j])
        k = j + 1
    pts.extend(P[k:])
    return _greedy_merge(np.asarray(pts), tol_m, keep)


def _greedy_merge(P: np.ndarray, tol_m: float, keep=None) -> np.ndarray:
    """The builder's collinear merging (mission.simplify): from each kept vertex the leg runs to
    the farthest vertex such that every vertex in between lies within tol_m of it and, with
    ``keep`` = (STRtree of footprints, distance), the leg keeps that distance from them (where
    it would not, the builder undoes the merge)."""
    out = [P[0]]
    a, n = 0, len(P)
    while a < n - 1:
        e = a + 1
        while e + 1 < n:
            A, B = P[a], P[e + 1]
            mid = P[a + 1:e + 1]
            ab = B - A
            L2 = float(ab @ ab)
            t = np.clip(((mid - A) @ ab) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(mid))
            if np.max(np.hypot(*(mid - A - t[:, None] * ab).T)) > tol_m:
                break
            if keep is not None:
                tree, dist_m = keep
                seg = shapely.linestrings([A, B])
                near = tree.query(seg, predicate="dwithin", distance=dist_m)
                if len(near) and float(np.min(shapely.distance(tree.geometries[near], seg))) < dist_m:
                    break
            e += 1
        out.append(P[e])
        a = e
    return np.asarray(out)


def corner_polyline(poly: np.ndarray, footprints=(), clearance_m: float = 0.0, *, waypoints: bool = True) -> np.ndarray:
    """The polyline whose corners are priced (``route3d.corner_cost``), lengths being priced on
    the route itself.

    ``waypoints`` (a multirotor): the waypoints the mission builder makes of the route
    (``_builder_arcs``: arcs circumscribed within its 1 m tolerance, vertices within 1 m of the leg
    replacing them merged unless the leg would come closer than the clearance to ``footprints``),
    so the corners are priced where the vehicle turns; a builder's waypoint on a round-offset arc
    sits on the arc, and there the clearance bounds its fillet. Pricing one corner at the meeting
    point of the arc's legs instead, farther out with room for a larger fillet, put the planner
    2.5 % below the playback on the lowest zone of a 600-building city (tests/zones/test_corners.py).
    Then (and without ``waypoints``) each remaining run of small turns on short chords is ONE
    corner at the meeting point of the run's first and last segment lines: pricing every chord as
    a corner overstated the energy by 25 % there."""
    P = np.asarray(poly, float)
    if waypoints:
        keep = None
        if len(footprints) and clearance_m > 0:
            keep = (shapely.STRtree(list(footprints)), clearance_m - CLEARANCE_EPS_M)
        P = _builder_arcs(P, keep=keep)
    if len(P) < 4:
        return P
    d = np.diff(P, axis=0)
    L = np.hypot(d[:, 0], d[:, 1])
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(ang) + np.pi) % (2 * np.pi) - np.pi)           # at interior vertex i + 1
    short = np.minimum(L[:-1], L[1:]) <= ARC_RUN_MAX_CHORD_M
    arcish = (turn < ARC_RUN_MAX_TURN_RAD) & (turn > 1e-6) & short
    out = [P[0]]
    i = 1
    n = len(P)
    while i < n - 1:
        if not arcish[i - 1]:
            out.append(P[i])
            i += 1
            continue
        j = i
        sign = np.sign(d[i - 1][0] * d[i][1] - d[i - 1][1] * d[i][0])
        while j + 1 < n - 1 and arcish[j] and np.sign(d[j][0] * d[j + 1][1] - d[j][1] * d[j + 1][0]) == sign:
            j += 1
        # run of vertices i..j: the lines of segment (i-1 -> i) and (j -> j+1) meet at the corner
        a, u = P[i - 1], d[i - 1]
        b, w = P[j + 1], d[j]
        den = u[0] * w[1] - u[1] * w[0]
        total = abs((ang[j] - ang[i - 1] + np.pi) % (2 * np.pi) - np.pi)
        if j > i and abs(den) > 1e-12 and total < math.radians(170.0):
            t = ((b[0] - a[0]) * w[1] - (b[1] - a[1]) * w[0]) / den
            out.append(a + t * u)
        else:
            out.extend(P[i:j + 1])
        i = j + 1
    out.append(P[-1])
    return np.asarray(out)


def _offset_row(scenario: Scenario, z: ZonePlan, offset: str) -> dict:
    """How the zone's obstacles were grown by the clearance, and the worst-case excess (%) of the
    zone's route over the shortest route round the true round offsets: the gap certified by the
    lazy refinement (``_exact_round``) for "round", the a-priori bound of
    ``geometry.offset_tolerance_pct`` for "mitre", 0 on the circle engine's true arcs or when
    nothing is grown; None for the paper's method (it plans on circles) or without a route."""
    if z.method == "voronoi":
        return {"offset": "circles", "offset_length_tolerance_pct": None}
    grown = z.obstacles.polygons and z.obstacles.clearance_m > 0
    c = z.obstacles.circles
    if not z.feasible:
        return {"offset": offset if grown else ("arcs" if len(c) else "none"), "offset_length_tolerance_pct": None}
    tol = 0.0
    gap = z.path.stats.get("offset_gap_pct")
    if gap is not None:   # certified against the round offsets of the polygons and the true circles
        return {"offset": offset, "offset_length_tolerance_pct": float(gap)}
    if grown:
        tol = offset_tolerance_pct(offset)
    if len(c) and z.path.engine != "circles":
        # circles as circumscribed polygons for the polygon engine: vertices ARC_OFFSET_M out at most
        tol = max(tol, 100.0 * ARC_OFFSET_M / max(float(c[:, 2].min()), 1e-9))
    return {"offset": offset if grown else ("arcs" if len(c) else "none"), "offset_length_tolerance_pct": tol}


def _paper_row(scenario: Scenario, height_m: float) -> dict:
    o = scenario.order
    if not scenario.name.startswith("li2022-urban") or o.clearance_h_m != 0 or o.clearance_v_m != 0:
        return {}
    ref = TABLE7_M.get(round(height_m, 6))
    return {} if ref is None else {"paper_length_m": ref[0], "paper_pso_length_m": ref[1]}


#: "auto" takes the round offset up to this many buildings, the mitre offset beyond: the round
#: offset's certificate searches each zone at least twice over round corners (the lowest zone of
#: the 10,000-building city: 35 s against 3.8 s mitred; of the 2,000-building one ~4 s;
#: docs/bench/zones.md), so a city-scale plan of ~80 zones would take minutes
ROUND_AUTO_MAX_BUILDINGS = 2000


def resolve_offset(scenario: Scenario, offset: str) -> str:
    """The offset ``plan`` uses: "round" / "mitre" as given; "auto" by the scene's size."""
    if offset != "auto":
        return offset
    return "round" if len(scenario.buildings) <= ROUND_AUTO_MAX_BUILDINGS else "mitre"


#: a zone is skipped when its lower bound exceeds the best route's energy by more than this
#: fraction (the bound is exact in real arithmetic; the margin absorbs the quadrature of the
#: corner and ramp integrals, ~1e-9 of a route's energy)
BOUND_MARGIN = 1e-6
#: the corner polyline a zone's corners are priced on (``corner_polyline``) is taken to be at most
#: this many times the straight line from pickup to drop-off long; it only matters when the
#: energy per metre has its minimum below the cruise speed (``_per_metre_slack``)
CORNER_LENGTH_FACTOR = 4.0
_CERT_SPEEDS = 4096   # speeds at which the energy per metre is checked


def _per_metre_slack(model, speed_mps: float, altitude_amsl_m: float) -> float | None:
    """delta = e(V) - min e(v) over v in (0, V] (J/m), e(v) = P(v) / v the energy per metre of
    level flight in calm air and V = speed_mps, when e is unimodal on (0, V] (non-increasing,
    then non-decreasing; checked at _CERT_SPEEDS speeds); None when it is not.

    A route's acceleration ramps and corner slow-downs (``route3d.leg_ramps``, ``corner_cost``)
    fly metres below the cruise speed; with a unimodal e each such metre costs at least
    e(V) - delta, so they cost at least what they cost on the straight leg minus delta per metre
    slowed (0 when, as usual, e only falls up to the cruise speed)."""
    v = np.linspace(speed_mps / _CERT_SPEEDS, speed_mps, _CERT_SPEEDS)
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.asarray(model.power_w(v, np.zeros_like(v), altitude_amsl_m), float) / v
    if not np.all(np.isfinite(e)):
        return None
    tol = 1e-12 * np.abs(e[:-1])
    d = np.diff(e)
    k = int(np.argmin(e))
    if np.any(d[:k] > tol[:k]) or np.any(d[k:] < -tol[k:]):
        return None
    return float(e[-1] - e[k])


def zone_lower_bounds(scenario: Scenario, heights, length_scale: float = 1.0) -> tuple[list[float] | None, str]:
    """(lower bound (J) of each zone's route energy, or None, why there is none): the straight
    line priced at each zone's height (``zone_bound_terms``)."""
    bounds, _, why = zone_bound_terms(scenario, heights, length_scale)
    return bounds, why


def zone_bound_terms(scenario: Scenario, heights, length_scale: float = 1.0,
                     cache: SceneCache | None = None) -> tuple[list[float] | None, list[float] | None, str]:
    """(lower bound (J) of each zone's route energy, the cruise energy (J) per metre of the
    priced polyline at each zone's height, or None, None, why there are none).

    The bound of a zone at height h is the route energy ``plan`` prices (route_energy_j) of the
    straight line from pickup to drop-off at h: take-off and landing (eqs. 6-7), the delivery
    hover and the vertical ramps are the zone's own (they depend on the heights only); cruise
    (eq. 5) in calm air is P(V) L / V, linear in the length L, and every route is at least the
    straight line long; the horizontal ramps grow with the leg's length and the corners cost
    >= 0 when slowing down never saves energy; when the energy per metre has its minimum a hair
    below the cruise speed (li2022-evtol: 14.92 m/s against 15, 1e-5 of it), the bound gives up
    that slack on every metre slowed (``_per_metre_slack``: the ramps' V^2 / a and
    CORNER_LENGTH_FACTOR x the straight line for the corners, a fraction of a joule). In wind the
    cruise energy depends on the heading and no bound is given: every zone is searched. Li & Liu
    2022 section 4.2 prices a zone the same way (take-off + cruise + landing); the bound is beyond
    the paper.

    The per-metre energy c (eq. 5 in calm air: P(V) / V, times the length scale, outbound plus
    return leg) makes the bound grow with a length: a route whose priced polyline is P >= the
    straight line d long costs at least bound + c (P - d) (``LengthBound``).

    ``cache`` (a ``SceneCache``, batch workers): in calm air over flat ground the bound depends on
    the pads' positions only through d, and for d >= V^2 / a (the leg reaches cruise speed) it is
    affine in d (cruise, slack and the corner metres linear, the ramps constant); the affine terms
    are then computed once per vehicle, payload, pad heights, delivery and zones, from two
    reference legs, and kept (the orders of a fleet day differ in their pads)."""
    o = scenario.order
    if not o.wind.is_calm:
        return None, None, "wind: the cruise energy depends on the heading, every zone searched"
    start = np.array(o.pickup.xy, float)
    goal = np.array(o.dropoff.xy, float)
    dist = float(np.hypot(*(goal - start)))
    if dist <= 1e-9:
        return None, None, "pickup and drop-off coincide"
    v = scenario.vehicle
    acc = float(v.max_accel_mps2)
    d1 = float(v.cruise_speed_mps) ** 2 / acc + 1.0 if acc > 0 else math.inf
    if cache is not None and scenario.terrain is None and dist >= d1:
        key = (id(v), float(o.payload_kg), scenario.pad_z_m(o.pickup), dropoff_height_m(scenario), repr(o.delivery),
               bool(o.return_to_launch), float(length_scale), scenario.frame.ground_elevation_m,
               tuple(float(h) for h in heights))

        def affine():
            d2 = d1 + 1000.0
            b1, r1, why1 = _line_bound_terms(scenario, heights, length_scale, start, start + [d1, 0.0])
            b2, _, _ = _line_bound_terms(scenario, heights, length_scale, start, start + [d2, 0.0])
            if b1 is None:
                return v, None, None, why1
            slope = [(e2 - e1) / (d2 - d1) for e1, e2 in zip(b1, b2)]
            return v, [e1 - k * d1 for e1, k in zip(b1, slope)], slope, r1

        got = cache.memo("bound terms", key, affine)
        if got[0] is v:   # (the key holds the vehicle by id; the value keeps it alive)
            if got[1] is None:
                return None, None, got[3]
            return [float(a + k * dist) for a, k in zip(got[1], got[2])], list(got[3]), ""
    return _line_bound_terms(scenario, heights, length_scale, start, goal)


def _line_bound_terms(scenario: Scenario, heights, length_scale: float, start, goal):
    """``zone_bound_terms`` for the straight leg from start to goal (the reference legs of the
    affine terms too)."""
    o = scenario.order
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    dist = float(np.hypot(*(goal - start)))
    v = scenario.vehicle
    V, acc = float(v.cruise_speed_mps), float(v.max_accel_mps2)
    h0 = scenario.frame.ground_elevation_m
    model_out = v.energy(o.payload_kg)
    model_back = v.energy(0.0) if o.return_to_launch else None
    zp_h, zd_h = scenario.pad_z_m(o.pickup), dropoff_height_m(scenario)
    line = np.vstack([start, goal])
    hover = hover_energy_j(scenario, model_out, zd_h)
    slowed_m = (V * V / acc if acc > 0 else 0.0) + CORNER_LENGTH_FACTOR * dist
    out, rates = [], []
    for h in heights:
        slack = 0.0
        for m in (model_out, model_back):
            if m is None:
                continue
            d = _per_metre_slack(m, V, h0 + h)
            if d is None:
                return None, None, f"the energy per metre of this vehicle is not unimodal at {h:g} m: every zone searched"
            slack += d * slowed_m
        leg = leg_energy(scenario, model_out, line, h, zp_h, zd_h, length_scale=length_scale)
        e = leg.total_j + hover
        rate = leg.cruise_j / dist
        e += leg_ramps(scenario, model_out, line, h, zp_h, zd_h)[0]
        if model_back is not None:
            leg = leg_energy(scenario, model_back, line[::-1], h, zd_h, zp_h, length_scale=length_scale)
            e += leg.total_j
            rate += leg.cruise_j / dist
            e += leg_ramps(scenario, model_back, line[::-1], h, zd_h, zp_h)[0]
        out.append(float(e - slack))
        rates.append(float(rate))
    return out, rates, ""


class _ScalarPowerMemo:
    """An energy model whose ``power_w`` at scalar arguments is computed once per (airspeed,
    vertical speed, altitude): the pricing of a zone asks it once per segment of the route at the
    same cruise airspeed and height in calm air (~500 calls a zone on the 10,000-building city,
    about as many distinct values as zones). The same floats as the model's own calls; array
    calls and every other attribute go to the model itself."""

    __slots__ = ("model", "memo")

    def __init__(self, model):
        self.model = model
        self.memo: dict = {}

    def __getattr__(self, name):
        return getattr(self.model, name)

    def power_w(self, *args, **kwargs):
        if kwargs:
            return self.model.power_w(*args, **kwargs)
        try:
            got = self.memo.get(args)
        except TypeError:   # (arrays: not hashable)
            return self.model.power_w(*args)
        if got is None:
            got = self.memo[args] = self.model.power_w(*args)
        return got


def _price_zone(scenario: Scenario, z: ZonePlan, models, length_scale: float,
                profile: tuple | None = None) -> tuple[dict, float, np.ndarray]:
    """(table columns, route energy J as compared between zones, priced polyline) of a zone with a
    route. ``profile``: an AGL level's (outbound, back) cruise profiles (zones/agl.py), else None."""
    o = scenario.order
    model_out, model_back = (None if m is None else _ScalarPowerMemo(m) for m in models)
    zp_h, zd_h = scenario.pad_z_m(o.pickup), dropoff_height_m(scenario)
    poly = z.polyline()
    # the height the ramps and corners are priced at: the level, or an AGL profile's mean
    hz = z.height_m
    agl_cols = {}
    if profile is not None:
        prof, prof_back = profile
        out = _agl_leg(scenario, model_out, prof, zp_h, zd_h)
        hz = float(np.mean(prof[:, 2]))
        agl_cols = {"level_reference": "agl", "profile_waypoints": len(prof),
                    "climb_m": float(np.sum(np.clip(np.diff(prof[:, 2]), 0.0, None))),
                    "height_amsl_min_m": float(prof[:, 2].min() + scenario.frame.ground_elevation_m),
                    "height_amsl_max_m": float(prof[:, 2].max() + scenario.frame.ground_elevation_m)}
    else:
        out = leg_energy(scenario, model_out, poly, z.height_m, zp_h, zd_h, length_scale=length_scale)
    hover = hover_energy_j(scenario, model_out, zd_h)
    back = 0.0
    # a calibrated vehicle that stops at every waypoint ([flown], energy.flown): each leg between
    # the builder's waypoints rest to rest plus the dwell, in place of the leg's ramp and corners
    stops = stops_at_waypoints(flown_behaviour(scenario.vehicle))
    ramp_e, ramp_t = leg_ramps(scenario, model_out, poly, hz, zp_h, zd_h, horizontal=not stops)
    feet = [scenario.buildings[i].footprint for i in z.obstacles.kept]
    # a multirotor turns where the builder puts its waypoints; a wing-borne VTOL's turn is
    # set by its bank angle, not by the waypoints (mission.build), priced on the route
    cpoly = corner_polyline(poly, feet, o.clearance_h_m, waypoints=scenario.vehicle.kind == "multirotor" or stops)

    def corners_of(m, line):
        return stop_cost(scenario, m, line, hz) if stops else corner_cost(scenario, m, line, hz, feet)

    corner_e, corner_t, corners = corners_of(model_out, cpoly)
    if model_back is not None:
        if profile is not None:
            back = _agl_leg(scenario, model_back, profile[1], zd_h, zp_h).total_j
        else:
            back = leg_energy(scenario, model_back, poly[::-1], z.height_m, zd_h, zp_h,
                              length_scale=length_scale).total_j
        e2, t2 = leg_ramps(scenario, model_back, poly[::-1], hz, zd_h, zp_h, horizontal=not stops)
        ramp_e, ramp_t = ramp_e + e2, ramp_t + t2
        e2, t2, _ = corners_of(model_back, cpoly[::-1])
        corner_e, corner_t = corner_e + e2, corner_t + t2
    total = out.total_j + hover + back
    row = {
        "horizontal_length_m": float(z.path.length_m * length_scale),
        "flown_length_m": out.cruise_length_m,
        "horizontal_power_w": (out.cruise_j * scenario.vehicle.cruise_speed_mps / out.cruise_length_m
                               if out.cruise_length_m > 0 else 0.0),
        "horizontal_energy_j": out.cruise_j,
        "takeoff_energy_j": out.takeoff_j,
        "landing_energy_j": out.landing_j,
        "outbound_energy_j": out.total_j,
        "delivery_energy_j": hover,
        "return_energy_j": back,
        "total_energy_j": total,
        "ramp_energy_j": ramp_e,
        "ramp_time_s": ramp_t,
        "corners_slowed": corners,
        "corner_energy_j": corner_e,
        "corner_time_s": corner_t,
        "route_energy_j": total + ramp_e + corner_e,
        "engine": z.path.engine,
        # False: the Voronoi chain exists only in the flight area itself (module docstring)
        "fence_margin_kept": bool(z.path.stats.get("fence_margin", True)),
    }
    row = {**agl_cols, **row}
    return row, total + ramp_e + corner_e, poly


def plan(scenario: Scenario, *, method: str = "exact", flight_height_m: float | None = None,
         obstacles: str = "auto", length_scale: float = 1.0, offset: str = "auto",
         level_reference: str | None = None, exhaustive: bool = False,
         cache: SceneCache | None = None) -> Route:
    """Plan the height zones (or only ``flight_height_m``) and return the minimum-energy route.

    ``offset``: how footprints are grown by the clearance (``geometry.buffer_footprint``): "round"
    (circumscribed round joins, certified within 0.05 % of the round offset), "mitre" (never inside
    the round offset, fewer vertices, longer routes), or "auto" (default): round up to
    ROUND_AUTO_MAX_BUILDINGS buildings, mitre beyond, with a warning; the table says which.

    ``level_reference``: "amsl" (a zone is a constant local z) or "agl" (a height above the
    ground under the vehicle, terrain following: zones/agl.py); default the order's
    ``level_reference``. Without a terrain model both are the same.

    Zones are searched in the order of their lower bound (``zone_lower_bounds``; flat ground
    only), and a zone whose bound exceeds the best route found (by BOUND_MARGIN) is not searched:
    its row in the table says so, with the bound. The chosen zone and route are those of the
    search of every zone (``exhaustive=True``: every zone searched in the whole area;
    tests/zones/test_bound.py compares the two). A zone above one searched already is searched
    inside the ellipse that zone's route bounds (``plan_zone``'s lower_cores). ``cache``: a
    ``cache.SceneCache`` kept between plans over the same scene (batch workers); by default one
    for this plan, so zones with the same obstacle set share their mesh.

    Raises InfeasibleError naming the zones tried when no zone has a route.
    """
    _check_args(scenario, method, flight_height_m, obstacles, length_scale, offset)
    from . import agl as _agl

    if level_reference is not None and level_reference not in _agl.LEVEL_REFERENCES:
        raise InputError(f"level reference must be one of {', '.join(_agl.LEVEL_REFERENCES)}, got "
                         f"{level_reference!r}", where="--level-reference")
    agl = _agl.uses_agl(scenario, level_reference)
    asked, offset = offset, resolve_offset(scenario, offset)
    if asked == "auto" and offset == "mitre" and scenario.order.clearance_h_m > 0:
        log.warning("zones: %d buildings: the clearance offset is mitred (--offset round for the "
                    "certified round offset, slower at this size)", len(scenario.buildings))
    o = scenario.order
    kept_cache = cache   # a cache kept between plans (batch workers): worth the bounds' affine terms
    cache = (cache if cache is not None else SceneCache()).bind(scenario)
    heights = ([float(flight_height_m)] if flight_height_m is not None
               else _agl.zone_heights(scenario) if agl else zone_heights(scenario, cache))
    if not heights:
        raise InfeasibleError(f"no height zone between the pads and the ceiling {o.ceiling_m:g} m "
                              f"(building tops + vertical clearance {o.clearance_v_m:g} m)")
    t0 = time.perf_counter()
    models = (scenario.vehicle.energy(o.payload_kg), scenario.vehicle.energy(0.0) if o.return_to_launch else None)
    # the straight-line bound holds for constant levels over flat ground; over terrain (pads on
    # their own ground, AGL profiles with climbs) every zone is searched
    bounds, rates, no_bound = ((None, None, "exhaustive search asked") if exhaustive or len(heights) == 1 else
                               (None, None, "terrain: every zone searched") if scenario.terrain is not None else
                               zone_bound_terms(scenario, heights, length_scale, kept_cache))
    # a lower zone avoids every obstacle a higher one does, unless no-fly zones (active between
    # their floor and ceiling) or terrain obstacles (per height) come in
    monotone = method == "exact" and not scenario.no_fly and scenario.terrain is None and not exhaustive
    # the exact search of a zone looks only for a path short enough to beat the best route
    # (LengthBound), so a good best early makes every later search smaller
    by_length = method == "exact" and bounds is not None
    if by_length:
        order = _search_order(heights, bounds, _kept_counts(scenario, heights, cache))
    elif bounds is not None:
        order = sorted(range(len(heights)), key=lambda k: (bounds[k], k))
    else:
        order = list(range(len(heights)))
    straight_m = float(np.hypot(*(np.subtract(o.dropoff.xy, o.pickup.xy))))
    # the zone loop (zones/loop.py), on both cores when this process may fork (zones/parallel.py)
    from .loop import ZoneLoop
    from .parallel import run_parallel

    loop = ZoneLoop(scenario, heights, order, bounds, rates, method, obstacles, offset, agl, cache, models,
                    length_scale, monotone, by_length, straight_m)
    if not run_parallel(loop, kept_cache=kept_cache):
        loop.run()
    zones, priced, cols, profiles, best_e = loop.zones, loop.priced, loop.cols, loop.profiles, loop.best_e
    searched = [z for z in zones if z is not None and _was_searched(z)]
    if not priced:
        tried = ", ".join(f"{z.height_m:g}" for z in searched)
        why = "; ".join(sorted({z.reason for z in searched}))
        raise InfeasibleError(f"no route at any height zone tried ({tried} m): {why}")

    rows = []
    for k, z in enumerate(zones):
        if z is None:   # not searched: the bound says why
            row = {"height_m": heights[k], "method": method, "feasible": None, "searched": False,
                   "energy_lower_bound_j": bounds[k],
                   "reason": (f"not searched: its lower bound {bounds[k]:.0f} J is above the best route's "
                              f"{best_e:.0f} J")}
            if length_scale != 1.0:
                row["length_scale"] = length_scale
            rows.append(row)
            continue
        row = {"height_m": z.height_m, "method": method,
               "feasible": None if z.bounded_out is not None else z.feasible, "searched": _was_searched(z),
               "buildings_kept": len(z.obstacles.kept), "buildings_ignored": len(z.obstacles.ignored),
               "plan_time_s": z.plan_time_s, "search_ellipse_m": z.ellipse_m, "search_bound_m": z.bound_m}
        if bounds is not None:
            row["energy_lower_bound_j"] = bounds[k]
        row.update(_offset_row(scenario, z, offset))
        if z.feasible:
            row.update(cols[k])
        else:
            row["reason"] = z.reason
        if length_scale != 1.0:
            row["length_scale"] = length_scale
        row.update({k2: (float(v * length_scale) if v is not None else None) for k2, v in z.compare.items()})
        row.update(_paper_row(scenario, z.height_m))
        rows.append(row)
    # the lowest index among equal energies, as the search of every zone in height order
    best = min(sorted(priced), key=lambda k: priced[k][0])
    zbest = zones[best]
    if method == "exact" and not len(zbest.safe_nodes) and not (not zbest.obstacles.polygons
                                                                and len(zbest.obstacles.circles) <= COMPARE_MAX):
        # (the plot's safe nodes: of the chosen zone only, as plan_zone would have made them)
        zbest.safe_nodes = _zone_safe_nodes(zbest.obstacles, planning_area(scenario), cache)
    poly = priced[best][1]
    energy_j = priced[best][0]
    model_out, model_back = models
    zp_h, zd_h = scenario.pad_z_m(o.pickup), dropoff_height_m(scenario)
    if length_scale != 1.0 and not agl:  # the route itself is priced at its real length
        out = leg_energy(scenario, model_out, poly, zbest.height_m, zp_h, zd_h)
        energy_j = (out.total_j + hover_energy_j(scenario, model_out, zd_h) + rows[best]["ramp_energy_j"]
                    + rows[best]["corner_energy_j"])
        if model_back is not None:
            energy_j += leg_energy(scenario, model_back, poly[::-1], zbest.height_m, zd_h, zp_h).total_j
    for k, row in enumerate(rows):
        row["selected"] = k == best
    b = scenario.buildings
    zone_rows = []
    zone_paths = []
    for k, z in enumerate(zones):
        if z is None:
            zone_rows.append({"height_m": heights[k], "feasible": None, "searched": False, "reason": rows[k]["reason"]})
            zone_paths.append({"height_m": heights[k], "path_xy": [], "safe_nodes": []})
            continue
        zone_rows.append({"height_m": z.height_m, "feasible": None if z.bounded_out is not None else z.feasible,
                          "searched": _was_searched(z), "reason": z.reason,
                          "ignored_buildings": len(z.obstacles.ignored), "kept_buildings": len(z.obstacles.kept)})
        zone_paths.append({"height_m": z.height_m,
                           "path_xy": [] if not z.feasible else (priced[k][1].tolist() if k in priced
                                                                  else z.polyline().tolist()),
                           "safe_nodes": z.safe_nodes.tolist()})
    extras = {
        "method": method,
        "obstacles": obstacles,
        "offset": offset,
        **({"level_reference": "agl"} if agl else {}),
        "length_scale": length_scale,
        "selected_height_m": zbest.height_m,
        "horizontal_length_m": float(zbest.path.length_m),
        # braking for corners, priced in the energy; not in the route's timing, whose leg times
        # set the commanded speeds (the vehicle brakes near a corner, not along the whole leg)
        "corner_time_s": rows[best]["corner_time_s"],
        # a calibrated vehicle that stops at waypoints: the stops are in corner_energy_j / _time_s
        **({"flown_stops_priced": True} if stops_at_waypoints(flown_behaviour(scenario.vehicle)) else {}),
        "engine": zbest.path.engine,
        "engine_stats": zbest.path.stats,
        "ignored_buildings": [b[i].id for i in zbest.obstacles.ignored],
        "kept_buildings": [b[i].id for i in zbest.obstacles.kept],
        "safe_nodes": zbest.safe_nodes.tolist(),
        # the per-zone summary; the zones' geometry (every zone's path and safe nodes, megabytes on a
        # city) is under "_zones" for the plot and is left out of report.json (pipeline.build_report)
        "zones": zone_rows,
        "_zones": zone_paths,
        "zones_searched": len(searched),
        "zones_skipped": len(heights) - len(searched),
        "zone_bound": "straight line at the zone's height" if bounds is not None else no_bound,
        "mesh_cache": {"hits": cache.hits, "misses": cache.misses, "kept": cache.meshes_kept,
                       "estimated_mb": round(cache.mesh_mb, 1)},
        "plan_time_s": time.perf_counter() - t0,
        # the zones searched on two processes (zones/parallel.py): how many by the second one, this
        # process's wall and CPU seconds in the loop and its wait for the second, the second's CPU
        **({"zone_processes": loop.processes} if loop.processes else {}),
    }
    log.info("zones: %d zone(s), %d searched, chose %.1f m (%.0f J)", len(zones), len(searched),
             zbest.height_m, energy_j)
    return build_route(scenario, poly, zbest.height_m, energy_j=energy_j, table=tuple(rows), extras=extras,
                       profiles=profiles.get(best))



def _was_searched(z: ZonePlan) -> bool:
    """Whether a search ran for the zone (not when a higher zone's path already ruled it out)."""
    return z.bounded_out is None or z.bounded_out[0] in ("searched", "lower bound")


def _length_fact(z: ZonePlan) -> tuple | None:
    """(q_start, q_goal, length m, strict) with the zone's path between those access points
    that long (strict False) or longer (True: no path of at most that length): a lower bound of
    every lower zone's path between the same points (monotone scenes)."""
    if z.access is None:
        return None
    if z.core is not None:   # (round: the lower bound of the round offset, not the route's length)
        return (*z.core, False) if z.core_lower_m is None else (*z.core[:2], float(z.core_lower_m), False)
    if z.bounded_out is not None:
        return (*z.access, float(z.bounded_out[1]), z.bounded_out[0] == "searched")
    return None


#: the first zone searched is the lowest-bound one among those avoiding at most this share of the
#: most buildings any zone avoids: cheap to search and, its corners being few, a good best early
PROBE_SHARE = 1.0 / 3.0
#: below this many buildings avoided by the lowest zone the probe and the pairs are not used (the
#: bundled missions' orders searched 3 zones an order with them, 1 without: +20 % planner CPU)
PROBE_MIN_KEPT = 1000


def _kept_counts(scenario: Scenario, heights, cache: SceneCache) -> list[int]:
    """How many buildings each zone avoids (heights.zone_obstacles' rule, without building them)."""
    from .heights import buildings_in_area

    idx = buildings_in_area(scenario, cache)
    roofs = np.sort(cache.roofs_m[idx] + scenario.order.clearance_v_m) if len(idx) else np.zeros(0)
    # a building is flown over iff roof + c_v <= h + 1e-9 (heights._EPS_M)
    return [int(len(roofs) - np.searchsorted(roofs, h + 1e-9, side="right")) for h in heights]


def _search_order(heights, bounds, kept) -> list[int]:
    """The order zones are searched in with length bounds (``LengthBound``): first a probe (the
    lowest-bound zone among the cheap ones, PROBE_SHARE), so that the expensive low zones are
    searched for paths short enough to beat it only; then the others in the order of their
    bound, so that a zone whose bound exceeds the best route is left out (as without the probe:
    at most the probe and one zone of the last pair are searched more), neighbouring zones in
    pairs, the higher first. Any order gives the same choice."""
    n = len(heights)
    if max(kept, default=0) < PROBE_MIN_KEPT:
        # a small scene: every search is cheap, the plain bound order searches the fewest zones
        return sorted(range(n), key=lambda k: (bounds[k], k))
    cheap = [k for k in range(n) if kept[k] <= PROBE_SHARE * max(kept, default=0)] or list(range(n))
    p = min(cheap, key=lambda k: (bounds[k], k))
    rest = sorted((k for k in range(n) if k != p), key=lambda k: (bounds[k], k))
    # in pairs of neighbouring zones, the higher one first: its search, bounded by what the lower
    # one could still win with, rules out both when it finds no path that short (``plan``)
    out = [p]
    i = 0
    while i < len(rest):
        if i + 1 < len(rest) and rest[i + 1] == rest[i] + 1:
            out += [rest[i + 1], rest[i]]
            i += 2
        else:
            out.append(rest[i])
            i += 1
    return out


def _ceiling_reason(scenario: Scenario, path: np.ndarray, height_m: float) -> str:
    """Why a zone's cruise (planar (M, 2) at local z height_m, or an AGL profile (M, 3)) rises
    above the ceiling, a height above the ground under the vehicle (docs/terrain.md), or ''.
    Sampled every half DEM cell."""
    o = scenario.order
    path = np.asarray(path, float)
    zs = path[:, 2] if path.shape[1] == 3 else np.full(len(path), float(height_m))
    step = max(scenario.terrain.cell_m / 2.0, 0.5)
    pts = [np.append(path[0, :2], zs[0])]
    for a, b, za, zb in zip(path[:-1, :2], path[1:, :2], zs[:-1], zs[1:]):
        n = max(1, int(math.ceil(float(np.hypot(*(b - a))) / step)))
        f = (np.arange(n) + 1.0) / n
        pts.extend(np.column_stack([a + f[:, None] * (b - a), za + f * (zb - za)]))
    P = np.asarray(pts)
    agl = P[:, 2] - scenario.ground_m(P[:, 0], P[:, 1])
    k = int(np.argmax(agl))
    if agl[k] <= o.ceiling_m + 1e-9:
        return ""
    return (f"{agl[k]:.1f} m above the ground at x {P[k, 0]:.0f} y {P[k, 1]:.0f} m, above the ceiling "
            f"{o.ceiling_m:g} m above the ground")


def _agl_leg(scenario: Scenario, model, prof: np.ndarray, z_from_m: float, z_to_m: float) -> LegEnergy:
    """One leg of an AGL level (zones/agl.py): climb from the pad to the profile's first height,
    the profile with its climbs and descents, descent from its last height to the pad."""
    from . import agl as _agl

    v = scenario.vehicle
    cruise_j, _, length = _agl.cruise_energy_j(scenario, model, prof)
    return LegEnergy(_column_j(scenario, model, z_from_m, float(prof[0, 2]), v.climb_speed_mps, prof[0]), cruise_j,
                     _column_j(scenario, model, float(prof[-1, 2]), z_to_m, v.descent_speed_mps, prof[-1]), length)


def plot(scenario: Scenario, route: Route, path) -> None:
    """plan.png: buildings by height (ignored ones faded), safe nodes, every zone's path, the
    chosen one highlighted (Figures 10-14 of Li & Liu 2022)."""
    from .plotting import plot_plan

    plot_plan(scenario, route, path)
