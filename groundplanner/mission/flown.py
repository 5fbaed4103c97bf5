"""The path an autopilot flies through a chain of pass-through waypoints, and its clearance.

Flown-path model (the same as groundplanner.playback's, see docs/formats.md): at every interior
waypoint b of a chain a -> b -> c the vehicle leaves the polyline at the tangent distance
T = min(R, |ab|/2, |bc|/2) before b and flies a circular fillet tangent to both legs, rejoining
at T after b (R = the waypoint's acceptance radius). The fillet lies between the chord of the cut
and the corner; we sample it as a polyline inscribed in the arc (16 pieces), which is at most the
sagitta of one piece inside the arc - a conservative error of < 1 mm for R <= 5 m.

Clearance: a building is an obstacle for a piece of path when its roof is not at least the
order's vertical clearance below the piece's lowest point (roof + clearance_v_m > z_min; the roof
is height_m on flat ground, the highest DEM cell under the footprint plus height_m with a DEM);
the horizontal distance from the piece's ground track to the footprint must then be at least the
required horizontal clearance (shapely distance, metres in the local frame). The flight area is
checked the same way when ``Obstacles.allowed`` is set: every piece must lie in that region (the
flight area less the autopilot's fence margin, pads' access excepted, groundplanner.mission.fence).

What a planner must leave for the flown path (``corner_margin_m``): a fillet of tangent distance
T <= R at a corner of turning angle phi lies at most r (1 - cos(phi/2)) = T (1 - cos x) cos x / sin x
(x = phi/2, r = T / tan x) from the planned polyline, at most FILLET_DEVIATION = 0.3003 T over all
phi (x = 0.905 rad). Distance to a footprint is 1-Lipschitz, so a polyline that keeps c +
0.3003 R + QUANTISATION_M from every footprint flies at least c with its corners cut at R and its
vertices rounded to degE7 (1.1 cm north, less east).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Point

ARC_PIECES = 16
CLEARANCE_EPS_M = 0.05     # numerical tolerance on the horizontal clearance (stated in docs)
FILLET_DEVIATION = 0.30029  # max over phi of the fillet's distance from the polyline, per metre of T
QUANTISATION_M = 0.02      # degE7 rounding of a waypoint (<= 0.6 cm) with room to spare


def corner_margin_m(acceptance_radius_m: float) -> float:
    """Horizontal margin (m) a planner adds to the clearance so that the path flown through its
    polyline's vertices (corners cut at the acceptance radius, degE7 rounding) keeps the
    clearance (module docstring)."""
    return FILLET_DEVIATION * max(float(acceptance_radius_m), 0.0) + QUANTISATION_M


def fillet(a: np.ndarray, b: np.ndarray, c: np.ndarray, radius_m: float) -> np.ndarray | None:
    """(k, 3) points of the fillet at corner b (first = entry tangent point, last = exit), or
    None when the corner is not cut (collinear legs, degenerate leg or a reversal)."""
    d1, d2 = b - a, c - b
    l1, l2 = float(np.linalg.norm(d1)), float(np.linalg.norm(d2))
    if l1 < 1e-6 or l2 < 1e-6:
        return None
    u1, u2 = d1 / l1, d2 / l2
    cosphi = float(np.clip(np.dot(u1, u2), -1.0, 1.0))
    phi = math.acos(cosphi)
    T = min(radius_m, 0.5 * l1, 0.5 * l2)
    if phi < 1e-6 or phi > math.pi - 1e-3 or T <= 1e-6:
        return None
    perp = u2 - cosphi * u1
    n = perp / np.linalg.norm(perp)
    r = T / math.tan(0.5 * phi)
    p = b - T * u1
    centre = p + r * n
    ang = np.linspace(0.0, phi, ARC_PIECES + 1)
    # rotate (p - centre) about the arc's axis in the plane spanned by u1 and n
    return centre + r * (-np.cos(ang)[:, None] * n + np.sin(ang)[:, None] * u1)


def flown_polyline(chain: np.ndarray, radii_m: np.ndarray | float) -> np.ndarray:
    """(M, 3) flown path of a chain (K, 3): start, interior waypoints (corners cut), end.

    radii_m: acceptance radius of every chain point (only interior ones are used)."""
    chain = np.asarray(chain, dtype=float)
    if len(chain) < 3:
        return chain.copy()
    radii = np.broadcast_to(np.asarray(radii_m, dtype=float), (len(chain),))
    out = [chain[0]]
    for k in range(1, len(chain) - 1):
        arc = fillet(chain[k - 1], chain[k], chain[k + 1], float(radii[k]))
        if arc is None:
            out.append(chain[k])
        else:
            out.extend(arc)
    out.append(chain[-1])
    return np.asarray(out)


#: building tuples whose footprint arrays, shrunk footprints and STRtree are kept (scene_geoms)
SCENE_GEOMS_MAX = 2
_SCENE_GEOMS: dict[int, tuple] = {}


def scene_geoms(buildings) -> tuple[np.ndarray, np.ndarray, shapely.STRtree]:
    """(footprints (B,), footprints shrunk by CLEARANCE_EPS_M (B,), STRtree of the footprints) of
    buildings. Kept for the last SCENE_GEOMS_MAX tuples of buildings: a batch's orders over a city
    share one tuple (batch.orders.Scene), and building these anew cost ~0.17 s an order on a
    10,000-building city (docs/bench/batch.md). A tuple cannot change, and the cache holds it, so
    its id stays its own; a list is not kept."""
    got = _SCENE_GEOMS.get(id(buildings))
    if got is not None and got[0] is buildings:
        return got[1], got[2], got[3]
    fps = np.array([b.footprint for b in buildings], dtype=object)
    shrunk = np.array([shapely.buffer(f, -CLEARANCE_EPS_M) for f in fps], dtype=object)
    tree = shapely.STRtree(fps)
    if isinstance(buildings, tuple):
        while len(_SCENE_GEOMS) >= SCENE_GEOMS_MAX:
            _SCENE_GEOMS.pop(next(iter(_SCENE_GEOMS)))
        _SCENE_GEOMS[id(buildings)] = (buildings, fps, shrunk, tree)
    return fps, shrunk, tree


@dataclass(frozen=True)
class Obstacles:
    """Buildings as clearance obstacles: footprints, roof heights, the clearances of the order."""

    ids: tuple[str, ...]
    footprints: np.ndarray        # (B,) shapely geometries
    heights_m: np.ndarray         # (B,)
    clearance_h_m: float
    clearance_v_m: float
    tree: shapely.STRtree
    shrunk: np.ndarray            # (B,) footprints shrunk by CLEARANCE_EPS_M (for clearance 0: no entry)
    allowed: object = None        # shapely region every piece must lie in (None: not checked)

    @classmethod
    def of(cls, buildings, clearance_h_m: float, clearance_v_m: float, allowed=None,
           roofs_m=None) -> "Obstacles":
        """roofs_m: the roofs' local z (B,) when the ground is not flat (``Scenario.roof_m``: the
        highest DEM cell under the footprint plus the height); None: the heights (flat ground)."""
        fps, shrunk, tree = scene_geoms(buildings)
        if allowed is not None:
            shapely.prepare(allowed)
        tops = [b.height_m for b in buildings] if roofs_m is None else roofs_m
        return cls(tuple(b.id for b in buildings), fps, np.array(tops, float),
                   float(clearance_h_m), float(clearance_v_m), tree, shrunk, allowed)

    def outside(self, p0: np.ndarray, p1: np.ndarray) -> bool:
        """Whether piece p0-p1 leaves the allowed region (False when none is set)."""
        return self.allowed is not None and not self.allowed.covers(self.piece_geom(p0, p1))

    def near(self, geom, within_m: float) -> np.ndarray:
        """Indices of footprints within within_m of geom (2D)."""
        if len(self.ids) == 0:
            return np.zeros(0, dtype=int)
        return np.asarray(self.tree.query(geom, predicate="dwithin", distance=within_m), dtype=int)

    def relevant(self, idx: np.ndarray, z_min_m: float) -> np.ndarray:
        return idx[self.heights_m[idx] + self.clearance_v_m > z_min_m + 1e-6]

    def piece_geom(self, p0: np.ndarray, p1: np.ndarray):
        """The piece's ground track: a point where its ends coincide in plan (np.allclose's test,
        written out: np.allclose costs ~100 us a call, thousands of calls per mission)."""
        x0, y0, x1, y1 = float(p0[0]), float(p0[1]), float(p1[0]), float(p1[1])
        if abs(x0 - x1) <= 1e-8 + 1e-5 * abs(x1) and abs(y0 - y1) <= 1e-8 + 1e-5 * abs(y1):
            return Point(x0, y0)
        return LineString([(x0, y0), (x1, y1)])

    def violations(self, p0: np.ndarray, p1: np.ndarray, required_m: dict, within_m: float) -> list[int]:
        """Relevant buildings piece p0-p1 comes too close to. A required distance <= 0 (clearance
        0, or a planner route that touches the building) means: do not enter the footprint deeper
        than CLEARANCE_EPS_M; None means the building is not checked (the planner's own route
        already enters it)."""
        g = self.piece_geom(p0, p1)
        idx = self.relevant(self.near(g, within_m), min(float(p0[2]), float(p1[2])))
        bad = []
        for i in idx:
            r = required_m.get(int(i), self.clearance_h_m - CLEARANCE_EPS_M)
            if r is None:
                continue
            if r > 0:
                if shapely.distance(self.footprints[i], g) < r:
                    bad.append(int(i))
            elif shapely.intersects(self.shrunk[i], g):
                bad.append(int(i))
        return bad

    def piece_ok(self, p0: np.ndarray, p1: np.ndarray, required_m: dict, within_m: float) -> bool:
        return not self.outside(p0, p1) and not self.violations(p0, p1, required_m, within_m)

    # ---- the same tests for n pieces at once (issue 16: one STRtree query and one vectorised
    # shapely predicate per kind instead of n Python calls of each; tests/mission/test_flown_batch.py
    # checks them against the per-piece methods above) ------------------------------------------

    def _near_pairs(self, geoms, z_min: np.ndarray, within_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(piece, building) index pairs: the relevant buildings within within_m of each piece,
        as near() then relevant() piece by piece."""
        if len(self.ids) == 0 or len(geoms) == 0:
            return np.zeros(0, int), np.zeros(0, int)
        gi, ti = self.tree.query(geoms, predicate="dwithin", distance=within_m)
        gi, ti = np.asarray(gi, int), np.asarray(ti, int)
        rel = self.heights_m[ti] + self.clearance_v_m > z_min[gi] + 1e-6
        return gi[rel], ti[rel]

    def _bad_pairs(self, geoms, z_min: np.ndarray, required_m: dict, within_m: float,
                   default_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(piece, building) pairs violating the clearance, as violations() piece by piece;
        default_m: the requirement of a building required_m does not list (default: the order's
        clearance less CLEARANCE_EPS_M)."""
        gi, ti = self._near_pairs(geoms, z_min, within_m)
        if len(gi) == 0:
            return gi, ti
        default = self.clearance_h_m - CLEARANCE_EPS_M if default_m is None else default_m
        req = [required_m.get(int(i), default) for i in ti]
        checked = np.array([r is not None for r in req], bool)
        r = np.array([r if r is not None else np.nan for r in req], float)
        pos = checked & (r > 0)
        neg = checked & ~(r > 0)
        bad = np.zeros(len(gi), bool)
        if pos.any():
            bad[pos] = shapely.distance(self.footprints[ti[pos]], geoms[gi[pos]]) < r[pos]
        if neg.any():
            bad[neg] = shapely.intersects(self.shrunk[ti[neg]], geoms[gi[neg]])
        return gi[bad], ti[bad]

    def pieces_outside(self, geoms) -> np.ndarray:
        """(n,) outside() of every piece geometry."""
        if self.allowed is None:
            return np.zeros(len(geoms), bool)
        return ~np.asarray(shapely.covers(self.allowed, geoms), bool)

    def pieces_ok(self, P0: np.ndarray, P1: np.ndarray, required_m: dict, within_m: float,
                  default_m: float | None = None) -> np.ndarray:
        """(n,) piece_ok(P0[i], P1[i], required_m, within_m) for pieces (n, 3) -> (n, 3) (P0 may be
        one point (3,) shared by all)."""
        P1 = np.asarray(P1, float).reshape(-1, 3)
        P0 = np.broadcast_to(np.asarray(P0, float), P1.shape)
        n = len(P1)
        if n == 0 or (len(self.ids) == 0 and self.allowed is None):
            return np.ones(n, bool)
        geoms = piece_geoms(P0, P1)
        ok = ~self.pieces_outside(geoms)
        gi, _ = self._bad_pairs(geoms, np.minimum(P0[:, 2], P1[:, 2]), required_m, within_m, default_m)
        ok[gi] = False
        return ok

    def path_enters(self, path: np.ndarray, within_m: float) -> set[int]:
        """Relevant buildings whose shrunk footprint a (M, 3) path enters."""
        path = np.asarray(path, float)
        if len(path) < 2:
            return set()
        geoms = piece_geoms(path[:-1], path[1:])
        gi, ti = self._near_pairs(geoms, np.minimum(path[:-1, 2], path[1:, 2]), within_m)
        if len(gi) == 0:
            return set()
        hit = np.asarray(shapely.intersects(self.shrunk[ti], geoms[gi]), bool)
        return {int(i) for i in np.unique(ti[hit])}

    def piece_distances(self, p0: np.ndarray, p1: np.ndarray, within_m: float) -> dict[int, float]:
        """{building index: 2D distance} of the relevant buildings within within_m of piece p0-p1."""
        g = self.piece_geom(p0, p1)
        idx = self.relevant(self.near(g, within_m), min(float(p0[2]), float(p1[2])))
        if len(idx) == 0:
            return {}
        d = shapely.distance(self.footprints[idx], g)
        return {int(i): float(v) for i, v in zip(idx, d)}

    def path_distances(self, path: np.ndarray, within_m: float) -> dict[int, float]:
        """{building index: smallest 2D distance} over the pieces of a (M, 3) path."""
        path = np.asarray(path, float)
        if len(path) == 1:
            return self.piece_distances(path[0], path[0], within_m)
        if len(path) == 0:
            return {}
        geoms = piece_geoms(path[:-1], path[1:])
        gi, ti = self._near_pairs(geoms, np.minimum(path[:-1, 2], path[1:, 2]), within_m)
        if len(gi) == 0:
            return {}
        d = np.asarray(shapely.distance(self.footprints[ti], geoms[gi]), float)
        best = np.full(len(self.ids), np.inf)
        np.minimum.at(best, ti, d)
        _, first = np.unique(ti, return_index=True)      # keys in the order first met, as before
        return {int(i): float(best[i]) for i in ti[np.sort(first)]}


def piece_geoms(P0: np.ndarray, P1: np.ndarray) -> np.ndarray:
    """(n,) object array of Obstacles.piece_geom(P0[i], P1[i]) for (n, 3) ends: a point where the
    ends coincide in plan (np.allclose's test), else the 2-point line string."""
    P0 = np.asarray(P0, float).reshape(-1, 3)
    P1 = np.asarray(P1, float).reshape(-1, 3)
    n = len(P1)
    same = np.all(np.abs(P0[:, :2] - P1[:, :2]) <= 1e-8 + 1e-5 * np.abs(P1[:, :2]), axis=1)
    geoms = np.empty(n, dtype=object)
    if same.any():
        geoms[same] = shapely.points(P0[same, :2])
    if (~same).any():
        geoms[~same] = shapely.linestrings(np.stack([P0[~same, :2], P1[~same, :2]], axis=1))
    return geoms
