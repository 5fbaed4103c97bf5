"""Exact shortest path among polygons: A* over the tangent visibility graph, built lazily.

The shortest collision-free path among polygonal obstacles is a polyline whose interior vertices
are convex obstacle vertices where the path is tangent to the obstacle (both polygon neighbours of
the vertex on the same side of the incoming segment). A* (Euclidean heuristic, consistent) expands
vertices; the successors of a vertex u are computed only when u is expanded, vectorised over all
obstacle vertices:

1. tangent filter at the target v and free-cone filter at u (numpy, O(V));
2. A* pruning: g(u) + |uv| must improve g(v) and g(u) + |uv| + |v goal| must not exceed the best
   complete path found so far;
3. an exact "certainly blocked" prefilter: an angular depth buffer around u. For every obstacle
   polygon P (outside of which u lies) every ray from u whose direction is strictly inside P's
   angular span enters P's interior before it passes P's farthest vertex; so a candidate v whose
   bearing falls in an angular bin wholly inside that span and which is farther than that vertex
   cannot be seen (bins record the smallest such distance);
4. the survivors are checked exactly with shapely (STRtree query against the obstacles shrunk by
   1e-7 of the scene size, so grazing a vertex or sliding along an edge is allowed) and against
   the flight area.

No step is cubic: each expansion is O(V + n log n) plus the exact checks of the few survivors.
Circles enter this engine as circumscribed regular polygons (geometry.circle_polygon).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import shapely
from shapely import STRtree

from .geometry import PlanarPath, is_convex_polygon, points_in_area

_BINS = 4096


class PolygonScene:
    """Obstacles (list of shapely Polygons, clearance included) inside a flight area."""

    def __init__(self, polygons, area):
        polys = []
        for p in polygons:
            if p.is_empty:
                continue
            polys.extend(list(p.geoms) if hasattr(p, "geoms") else [p])
        polys = [p for p in polys if p.area > 0]
        self.polygons = np.array(polys, dtype=object)
        bounds = np.array([area.bounds] + [p.bounds for p in polys])
        self.scale = max(1.0, float(np.max(np.abs(bounds))))
        eps = 1e-7 * self.scale
        self.eps = eps
        self.area = area
        self.area_in = area.buffer(eps, join_style="mitre")
        shapely.prepare(self.area_in)
        self.convex_area = is_convex_polygon(area)
        n = len(polys)
        self.n = n
        if n == 0:
            self.V = np.zeros((0, 2))
            self.prev = self.next = np.zeros((0, 2))
            self.owner = np.zeros(0, int)
            return
        arr = shapely.orient_polygons(self.polygons, exterior_cw=False)  # obstacle on the left
        shrunk = shapely.buffer(arr, -eps, join_style="mitre")
        self.shrunk = shrunk
        self.tree = STRtree(shrunk)
        rings, ring_owner = shapely.get_rings(arr, return_index=True)
        coords, ring_of = shapely.get_coordinates(rings, return_index=True)
        # drop the closing vertex of each ring
        last = np.r_[ring_of[1:] != ring_of[:-1], True]
        coords, ring_of = coords[~last], ring_of[~last]
        start = np.searchsorted(ring_of, np.arange(len(rings)))
        length = np.bincount(ring_of, minlength=len(rings))
        idx = np.arange(len(coords))
        pos = idx - start[ring_of]
        nxt = start[ring_of] + (pos + 1) % length[ring_of]
        prv = start[ring_of] + (pos - 1) % length[ring_of]
        a, b, c = coords[prv], coords, coords[nxt]
        turn = (b[:, 0] - a[:, 0]) * (c[:, 1] - b[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - b[:, 0])
        keep = turn > 1e-12 * self.scale * self.scale  # convex (left turn with obstacle on the left)
        # vertices inside another obstacle or outside the area can never be on a path
        vx = coords[keep]
        inside_other = np.zeros(len(vx), bool)
        hit_pt, hit_poly = self.tree.query(shapely.points(vx), predicate="intersects")
        inside_other[hit_pt] = True
        ok = ~inside_other & points_in_area(self.area_in, vx)
        sel = np.nonzero(keep)[0][ok]
        self.V = coords[sel]
        self.prev = coords[prv[sel]]
        self.next = coords[nxt[sel]]
        self.owner = ring_owner[ring_of[sel]]
        # padded vertex arrays per polygon for the angular depth buffer (exterior rings)
        ext = shapely.get_exterior_ring(arr)
        ec, eo = shapely.get_coordinates(ext, return_index=True)
        counts = np.bincount(eo, minlength=n)
        kmax = int(counts.max())
        P = np.full((n, kmax, 2), np.nan)
        offs = np.arange(len(eo)) - np.searchsorted(eo, eo)
        P[eo, offs] = ec
        for k in range(n):  # pad with the first vertex (closing vertex repeats it anyway)
            P[k, counts[k]:] = P[k, 0]
        self.P = P
        self.centroid = np.nanmean(P, axis=1)

    def within_ellipse(self, a: np.ndarray, b: np.ndarray, length_m: float) -> "PolygonScene":
        """The scene reduced to the obstacles that can meet {p : |p - a| + |p - b| <= length_m}.

        |p - a| + |p - b| is 2-Lipschitz, so a polygon whose centre c and radius r (farthest
        vertex) give |c - a| + |c - b| - 2 r > length_m lies wholly outside the ellipse."""
        if self.n == 0:
            return self
        c = self.centroid
        r = np.nanmax(np.hypot(self.P[..., 0] - c[:, None, 0], self.P[..., 1] - c[:, None, 1]), axis=1)
        s = np.hypot(c[:, 0] - a[0], c[:, 1] - a[1]) + np.hypot(c[:, 0] - b[0], c[:, 1] - b[1])
        keep = s - 2 * r <= length_m
        if keep.all():
            return self
        return PolygonScene(list(self.polygons[keep]), self.area)

    # ------------------------------------------------------------------------------------
    def blocked_depth(self, p: np.ndarray, own: int) -> tuple[np.ndarray, float]:
        """Angular depth buffer around p: (bins,) distance beyond which a bearing is blocked."""
        depth = np.full(_BINS, np.inf)
        if self.n == 0:
            return depth, 0.0
        rel = self.P - p
        dist = np.hypot(rel[..., 0], rel[..., 1])
        cdir = np.arctan2(self.centroid[:, 1] - p[1], self.centroid[:, 0] - p[0])
        ang = np.arctan2(rel[..., 1], rel[..., 0]) - cdir[:, None]
        ang = (ang + math.pi) % (2 * math.pi) - math.pi
        lo = ang.min(axis=1) + cdir
        hi = ang.max(axis=1) + cdir
        far = dist.max(axis=1)
        w = 2 * math.pi / _BINS
        good = (hi - lo < math.pi * 0.95) & (dist.min(axis=1) > self.eps)
        if own >= 0:
            good[own] = False
        first = np.ceil((lo + math.pi) / w).astype(np.int64)
        last = np.floor((hi + math.pi) / w).astype(np.int64) - 1
        cnt = np.where(good, last - first + 1, 0)
        cnt = np.maximum(cnt, 0)
        tot = int(cnt.sum())
        if tot:
            rep = np.repeat(np.arange(self.n), cnt)
            offs = np.arange(tot) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            bins = (first[rep] + offs) % _BINS
            np.minimum.at(depth, bins, far[rep])
        return depth, w

    def visible(self, p: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Exact: segments p -> targets[k] avoid every obstacle interior and stay in the area."""
        if len(targets) == 0:
            return np.zeros(0, bool)
        ok = np.ones(len(targets), bool)
        if self.convex_area:
            ok &= points_in_area(self.area_in, targets)
        lines = shapely.linestrings(np.stack([np.broadcast_to(p, targets.shape), targets], axis=1))
        if not self.convex_area:
            ok &= shapely.covered_by(lines, self.area_in)
        if self.n:
            idx = np.nonzero(ok)[0]
            hit_line, _ = self.tree.query(lines[idx], predicate="intersects")
            ok[idx[np.unique(hit_line)]] = False
        return ok


def shortest_path_polygons(start, goal, scene: PolygonScene, *, max_expansions: int = 200_000) -> PlanarPath | None:
    """Exact shortest path from start to goal among the obstacles of ``scene``.

    Ellipse deepening: every path no longer than U lies in the ellipse |p - start| + |p - goal|
    <= U, so A* restricted to the obstacles that can meet that ellipse and pruned at U either
    finds the global optimum (if it is <= U) or proves it is longer; U grows from 1.005 |start
    goal| by factors of 4 in excess length, and the last round is the whole scene unbounded.
    """
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    d = float(np.hypot(*(goal - start)))
    rounds = []
    for excess in (0.005, 0.02, 0.08, 0.32, 1.28, np.inf):
        ub = d * (1.0 + excess) + scene.eps if np.isfinite(excess) else np.inf
        sub = scene.within_ellipse(start, goal, ub) if np.isfinite(ub) else scene
        res = _astar(sub, start, goal, weight=1.0, ub=ub, max_expansions=max_expansions)
        rounds.append({"bound_m": float(ub), "obstacles": int(sub.n),
                       "expansions": 0 if res is None else res[2]["expansions"]})
        if res is not None:
            xy, length, stats = res
            stats = dict(stats, obstacles=int(scene.n), obstacles_searched=int(sub.n), rounds=rounds)
            return PlanarPath(xy, engine="polygons", stats=stats)
    return None


def _astar(scene: PolygonScene, start: np.ndarray, goal: np.ndarray, *, weight: float, ub: float,
           max_expansions: int):
    """A* (f = g + weight * h) over the tangent visibility graph; (vertices, length, stats) or None."""
    V = scene.V
    nV = len(V)
    S, G = nV, nV + 1
    XY = np.vstack([V, start, goal])
    h = np.hypot(XY[:, 0] - goal[0], XY[:, 1] - goal[1])
    hw = weight * h
    g = np.full(nV + 2, np.inf)
    parent = np.full(nV + 2, -1, dtype=np.int64)
    closed = np.zeros(nV + 2, bool)
    g[S] = 0.0
    heap = [(hw[S], S)]
    expansions = checks = 0
    all_ids = np.arange(nV + 2)
    best = ub
    while heap and expansions < max_expansions:
        f, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == G:
            break
        expansions += 1
        p = XY[u]
        # --- candidates: tangent vertices, plus the goal
        rel = V - p
        c_prev = rel[:, 0] * (scene.prev[:, 1] - p[1]) - rel[:, 1] * (scene.prev[:, 0] - p[0])
        c_next = rel[:, 0] * (scene.next[:, 1] - p[1]) - rel[:, 1] * (scene.next[:, 0] - p[0])
        tangent = c_prev * c_next >= 0.0
        if u < nV:
            # free cone at u: never leave u into its own obstacle (between next and prev, CCW)
            bn = scene.next[u] - p
            ap = scene.prev[u] - p
            into = (bn[0] * rel[:, 1] - bn[1] * rel[:, 0] > 0) & (rel[:, 0] * ap[1] - rel[:, 1] * ap[0] > 0)
            tangent &= ~into
        mask = np.r_[tangent, False, True] & ~closed
        d = np.hypot(XY[:, 0] - p[0], XY[:, 1] - p[1])
        gn = g[u] + d
        mask &= gn < g - 1e-9
        mask &= gn + h <= min(best, g[G]) + 1e-9
        cand = all_ids[mask]
        if len(cand) == 0:
            continue
        if len(cand) > 8:
            own = int(scene.owner[u]) if u < nV else -1
            depth, w = scene.blocked_depth(p, own)
            bear = np.arctan2(XY[cand, 1] - p[1], XY[cand, 0] - p[0])
            b = np.clip(((bear + math.pi) / w).astype(np.int64), 0, _BINS - 1)
            cand = cand[d[cand] <= depth[b] + scene.eps]
            if len(cand) == 0:
                continue
        checks += len(cand)
        vis = scene.visible(p, XY[cand])
        for v in cand[vis]:
            gv = gn[v]
            if gv < g[v]:
                g[v] = gv
                parent[v] = u
                heapq.heappush(heap, (gv + hw[v], int(v)))
    if not np.isfinite(g[G]):
        return None
    chain = [G]
    while chain[-1] != S:
        chain.append(int(parent[chain[-1]]))
    chain.reverse()
    stats = {"vertices": int(nV), "expansions": int(expansions), "exact_checks": int(checks),
             "optimal": bool(closed[G]) and weight == 1.0}
    return XY[chain], float(g[G]), stats
