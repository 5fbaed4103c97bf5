"""Faithful mode: Li & Liu 2022 sections 3.1-3.3 (Voronoi safe nodes, Dubins bypass, Floyd).

1. Safe nodes (section 3.1): the vertices of the Voronoi diagram of the remaining buildings'
   centres (scipy.spatial.Voronoi), kept if inside the flight area and outside every threat circle.
2. Edges (section 3.2): between ANY two nodes (start and goal included) — the straight segment
   when no circle blocks it; the tangent-arc-tangent bypass of eq. (9) when exactly one circle
   blocks it; no edge otherwise ("at most one building between the safe nodes"). Eq. (9) as
   printed is misprinted; with A, B the nodes, O the centre, d1 = |AO|, d2 = |OB|, l = |AB|:
       X = sqrt(d1^2 - r^2) + sqrt(d2^2 - r^2)
           + r [ arccos((d1^2 + d2^2 - l^2) / (2 d1 d2)) - arccos(r / d1) - arccos(r / d2) ]
   (the first arccos is the angle AOB). The bypass goes round the side of O facing AB; beyond the
   paper it must itself clear the other circles and stay in the flight area, else no edge.
3. Shortest path (section 3.3): Floyd-Warshall (scipy.sparse.csgraph.floyd_warshall) over the
   node graph, path start -> safe nodes -> goal.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse.csgraph import floyd_warshall
from scipy.spatial import QhullError, Voronoi, cKDTree

from .geometry import Arc, PlanarPath, is_convex_polygon, points_in_area, segment_circle_distance

_TOL = 1e-9


def safe_nodes(circles: np.ndarray, area) -> np.ndarray:
    """(k, 2) Voronoi vertices of the circle centres inside ``area`` and outside every circle."""
    circles = np.asarray(circles, float).reshape(-1, 3)
    if len(circles) < 3:
        return np.zeros((0, 2))
    try:
        vor = Voronoi(circles[:, :2])
    except QhullError:  # all centres collinear: no Voronoi vertices
        return np.zeros((0, 2))
    v = vor.vertices
    if len(v) == 0:
        return np.zeros((0, 2))
    area_in = area.buffer(1e-7 * max(1.0, float(np.max(np.abs(area.bounds)))))
    inside = points_in_area(area_in, v)
    v = v[inside]
    tree = cKDTree(circles[:, :2])
    rmax = float(circles[:, 2].max())
    free = np.ones(len(v), bool)
    for k, near in enumerate(tree.query_ball_point(v, rmax)):
        if near:
            c = circles[near]
            free[k] = bool(np.all(np.hypot(c[:, 0] - v[k, 0], c[:, 1] - v[k, 1]) > c[:, 2]))
    return v[free]


def bypass(a: np.ndarray, b: np.ndarray, circle) -> tuple[float, np.ndarray, Arc] | None:
    """Tangent-arc-tangent path from a to b round ``circle`` on the side facing ab, eq. (9).

    Returns (length X, (2, 2) tangent points [T_a, T_b], arc T_a -> T_b) or None when a or b is
    inside the circle."""
    ox, oy, r = circle
    oa, ob = a - (ox, oy), b - (ox, oy)
    d1, d2 = math.hypot(*oa), math.hypot(*ob)
    if d1 <= r or d2 <= r:
        return None
    l2 = float(np.sum((b - a) ** 2))
    aob = math.acos(max(-1.0, min(1.0, (d1 * d1 + d2 * d2 - l2) / (2 * d1 * d2))))
    sweep = aob - math.acos(r / d1) - math.acos(r / d2)
    if sweep < 0:  # ab does not reach the circle: no detour needed (caller checks first)
        sweep = 0.0
    x = math.sqrt(d1 * d1 - r * r) + math.sqrt(d2 * d2 - r * r) + r * sweep
    sigma = 1.0 if oa[0] * ob[1] - oa[1] * ob[0] >= 0 else -1.0  # turn from OA to OB
    ta = math.atan2(oa[1], oa[0]) + sigma * math.acos(r / d1)
    arc = Arc(ox, oy, r, ta, sigma * sweep)
    return x, np.array([arc.point(0.0), arc.point(1.0)]), arc


def shortest_path_voronoi(start, goal, circles: np.ndarray, area) -> tuple[PlanarPath | None, np.ndarray]:
    """Faithful Li & Liu 2022 path; returns (path or None, safe nodes (k, 2))."""
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    circles = np.asarray(circles, float).reshape(-1, 3)
    nodes = safe_nodes(circles, area)
    P = np.vstack([start, goal, nodes])
    N = len(P)
    scale = max(1.0, float(np.max(np.abs(P))))
    tol = _TOL * scale
    area_in = area.buffer(1e-7 * scale)
    convex = is_convex_polygon(area)
    i, j = np.triu_indices(N, 1)
    W = np.full((N, N), np.inf)
    how: dict[tuple[int, int], tuple | None] = {}
    if len(circles):
        dist = segment_circle_distance(P[i, 0:1], P[i, 1:2], P[j, 0:1], P[j, 1:2],
                                       circles[None, :, 0], circles[None, :, 1])
        blocking = dist < circles[None, :, 2] - tol
        nblock = blocking.sum(axis=1)
    else:
        blocking = np.zeros((len(i), 0), bool)
        nblock = np.zeros(len(i), int)
    for k in range(len(i)):
        a, b = P[i[k]], P[j[k]]
        if not convex:
            from shapely.geometry import LineString

            if not area_in.covers(LineString([a, b])):
                continue
        if nblock[k] == 0:
            W[i[k], j[k]] = float(np.hypot(*(b - a)))
            how[(i[k], j[k])] = None
        elif nblock[k] == 1:
            c = int(np.nonzero(blocking[k])[0][0])
            res = bypass(a, b, circles[c])
            if res is None:
                continue
            x, tp, arc = res
            if not _bypass_clear(a, b, tp, arc, circles, c, area_in, tol):
                continue
            W[i[k], j[k]] = x
            how[(i[k], j[k])] = (tp, arc)
    W = np.minimum(W, W.T)
    np.fill_diagonal(W, 0.0)
    D, pred = floyd_warshall(W, directed=False, return_predecessors=True)
    if not np.isfinite(D[0, 1]):
        return None, nodes
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[0, chain[-1]]))
    chain.reverse()
    verts = [P[0]]
    arcs: list[Arc | None] = []
    for a, b in zip(chain[:-1], chain[1:]):
        key = (min(a, b), max(a, b))
        info = how[key]
        if info is None:
            verts.append(P[b])
            arcs.append(None)
            continue
        tp, arc = info
        if a > b:  # stored from the lower index to the higher one: reverse
            tp = tp[::-1]
            arc = Arc(arc.cx_m, arc.cy_m, arc.r_m, arc.a0_rad + arc.dtheta_rad, -arc.dtheta_rad)
        verts += [tp[0], tp[1], P[b]]
        arcs += [None, arc, None]
    path = PlanarPath(np.asarray(verts), tuple(arcs), engine="voronoi",
                      stats={"safe_nodes": int(len(nodes)), "route_nodes": [int(c) - 2 for c in chain[1:-1]]})
    return path, nodes


def _bypass_clear(a, b, tp, arc: Arc, circles, c, area_in, tol) -> bool:
    others = np.arange(len(circles)) != c
    oc = circles[others]
    if len(oc):
        for p, q in ((a, tp[0]), (tp[1], b)):
            d = segment_circle_distance(p[0], p[1], q[0], q[1], oc[:, 0], oc[:, 1])
            if np.any(d < oc[:, 2] - tol):
                return False
    samples = np.array([arc.point(t) for t in np.linspace(0.0, 1.0, 33)])
    if len(oc):
        d = np.hypot(samples[:, None, 0] - oc[None, :, 0], samples[:, None, 1] - oc[None, :, 1])
        if np.any(d < oc[None, :, 2] - tol):
            return False
    pts = np.vstack([tp, samples])
    return bool(np.all(points_in_area(area_in, pts)))
