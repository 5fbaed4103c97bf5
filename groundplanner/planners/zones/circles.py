"""Exact shortest path among circles: the tangent visibility graph with arcs, solved by Dijkstra.

Beyond Li & Liu 2022: their eq. (9) bypasses ONE circle between two Voronoi safe nodes; the
globally shortest collision-free path among disks is made of common tangents (bitangents between
circles, tangents from start/goal) and arcs of the circles between tangent points, so the graph
with those nodes and edges contains it and Dijkstra (scipy.sparse.csgraph) finds it exactly.

Tangent construction (circle i centre c_i radius R_i, theta = direction c_i -> c_j, D = |c_j - c_i|):
  outer tangents (exist if D > |R_i - R_j|): alpha = arccos((R_i - R_j) / D), the tangent points
      are c_i + R_i u(theta +- alpha) and c_j + R_j u(theta +- alpha);
  inner tangents (exist if D > R_i + R_j):   alpha = arccos((R_i + R_j) / D), points
      c_i + R_i u(theta +- alpha) and c_j + R_j u(theta +- alpha + pi);
  from a point p at distance d > R: tangent points c + R u(atan2(p - c) +- arccos(R / d)).
A segment is kept if no circle comes closer to it than its radius and it stays in the flight area;
an arc between angularly consecutive tangent points on a circle is kept if no other circle overlaps
it and its samples are in the flight area. Cost O(n^2) segments x O(n) circles, for the small
circle sets of the paper (the polygon engine handles city-size obstacle sets).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .geometry import TWO_PI, Arc, PlanarPath, is_convex_polygon, points_in_area, segment_circle_distance

_REL_TOL = 1e-9


def shortest_path_circles(start, goal, circles: np.ndarray, area) -> PlanarPath | None:
    """Shortest path from start to goal avoiding the open disks ``circles`` (n, 3) = (cx, cy, R),
    staying in ``area`` (shapely polygon, boundary allowed). None when no path exists."""
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    circles = np.asarray(circles, float).reshape(-1, 3)
    scale = max(1.0, float(np.max(np.abs(np.concatenate([start, goal, circles[:, :2].ravel()])))))
    tol = _REL_TOL * scale
    area_in = area.buffer(1e-7 * scale, join_style="mitre")
    shapely.prepare(area_in)
    convex_area = is_convex_polygon(area)
    circles = _drop_contained(circles, tol)
    C, R = circles[:, :2], circles[:, 2]
    n = len(R)

    # ---- nodes: 0 start, 1 goal, then tangent points (circle id, angle) -------------------
    node_xy = [start[None, :], goal[None, :]]
    node_circle = [np.array([-1, -1])]
    node_angle = [np.array([np.nan, np.nan])]
    seg_u, seg_v = [], []
    count = 2

    def add_nodes(circ_idx, ang):
        nonlocal count
        xy = C[circ_idx] + R[circ_idx, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        ids = np.arange(count, count + len(ang))
        count += len(ang)
        node_xy.append(xy)
        node_circle.append(circ_idx)
        node_angle.append(np.mod(ang, TWO_PI))
        return ids

    # start-goal direct
    seg_u.append(np.array([0]))
    seg_v.append(np.array([1]))
    if n:
        for pid, p in ((0, start), (1, goal)):
            d = np.hypot(*(p - C).T)
            ok = np.nonzero(d > R + tol)[0]
            if len(ok):
                base = np.arctan2(p[1] - C[ok, 1], p[0] - C[ok, 0])
                a = np.arccos(np.clip(R[ok] / d[ok], -1.0, 1.0))
                for sgn in (1.0, -1.0):
                    ids = add_nodes(ok, base + sgn * a)
                    seg_u.append(np.full(len(ids), pid))
                    seg_v.append(ids)
        if n > 1:
            i, j = np.triu_indices(n, 1)
            dx, dy = C[j, 0] - C[i, 0], C[j, 1] - C[i, 1]
            D = np.hypot(dx, dy)
            th = np.arctan2(dy, dx)
            outer = D > np.abs(R[i] - R[j]) + tol
            inner = D > R[i] + R[j] + tol
            for mask, kind in ((outer, 0), (inner, 1)):
                ii, jj = i[mask], j[mask]
                if not len(ii):
                    continue
                rr = (R[ii] - R[jj]) if kind == 0 else (R[ii] + R[jj])
                alpha = np.arccos(np.clip(rr / D[mask], -1.0, 1.0))
                for sgn in (1.0, -1.0):
                    ai = th[mask] + sgn * alpha
                    aj = ai + (0.0 if kind == 0 else math.pi)
                    seg_u.append(add_nodes(ii, ai))
                    seg_v.append(add_nodes(jj, aj))

    xy = np.vstack(node_xy)
    ncirc = np.concatenate(node_circle)
    nang = np.concatenate(node_angle)
    su = np.concatenate(seg_u)
    sv = np.concatenate(seg_v)

    # ---- segment validity ------------------------------------------------------------------
    ok = np.ones(len(su), bool)
    if n:
        chunk = max(1, 4_000_000 // max(1, n))
        for k0 in range(0, len(su), chunk):
            a, b = xy[su[k0:k0 + chunk]], xy[sv[k0:k0 + chunk]]
            dist = segment_circle_distance(a[:, 0:1], a[:, 1:2], b[:, 0:1], b[:, 1:2], C[None, :, 0], C[None, :, 1])
            ok[k0:k0 + chunk] = np.all(dist >= R[None, :] - tol, axis=1)
    # both ends inside the area (convex: enough), else the whole segment
    cand = np.nonzero(ok)[0]
    inside = points_in_area(area_in, xy)
    ok[cand] &= inside[su[cand]] & inside[sv[cand]]
    if not convex_area:
        cand = np.nonzero(ok)[0]
        lines = shapely.linestrings(np.stack([xy[su[cand]], xy[sv[cand]]], axis=1))
        ok[cand] = shapely.covered_by(lines, area_in)
    su, sv = su[ok], sv[ok]
    w = np.hypot(*(xy[sv] - xy[su]).T)
    edge_u, edge_v, edge_w, edge_arc = [su], [sv], [w], [np.full(len(su), -1)]

    # ---- arcs between consecutive used tangent points on each circle ---------------------
    used = np.zeros(len(xy), bool)
    used[su] = used[sv] = True
    used[:2] = False
    arc_list: list[Arc] = []
    if n:
        ids = np.nonzero(used)[0]
        order = np.lexsort((nang[ids], ncirc[ids]))
        ids = ids[order]
        circ_of = ncirc[ids]
        # circles wholly inside the area need no arc samples
        cpts = shapely.points(C)
        whole_inside = (shapely.contains_xy(area_in, C[:, 0], C[:, 1])
                        & (shapely.distance(area_in.boundary, cpts) >= R))
        starts = np.searchsorted(circ_of, np.arange(n), "left")
        ends = np.searchsorted(circ_of, np.arange(n), "right")
        for ci in range(n):
            s, e = starts[ci], ends[ci]
            if e - s < 2:
                continue
            on = ids[s:e]
            a0 = nang[on]
            nxt = np.roll(on, -1)
            sweep = np.mod(np.roll(a0, -1) - a0, TWO_PI)
            valid = _arcs_free(ci, a0, sweep, C, R, tol)
            for k in np.nonzero(valid)[0]:
                arc = Arc(C[ci, 0], C[ci, 1], R[ci], float(a0[k]), float(sweep[k]))
                if not whole_inside[ci]:
                    ang = arc.a0_rad + arc.dtheta_rad * np.linspace(0, 1, max(3, int(sweep[k] / 0.03) + 2))
                    samples = np.column_stack([arc.cx_m + arc.r_m * np.cos(ang), arc.cy_m + arc.r_m * np.sin(ang)])
                    if not np.all(points_in_area(area_in, samples)):
                        continue
                edge_u.append(np.array([on[k]]))
                edge_v.append(np.array([nxt[k]]))
                edge_w.append(np.array([arc.length_m]))
                edge_arc.append(np.array([len(arc_list)]))
                arc_list.append(arc)

    eu = np.concatenate(edge_u)
    ev = np.concatenate(edge_v)
    ew = np.concatenate(edge_w)
    ea = np.concatenate(edge_arc)
    # undirected, keep the cheapest of parallel edges (csgraph would SUM duplicates)
    lo, hi = np.minimum(eu, ev), np.maximum(eu, ev)
    order = np.lexsort((ew, hi, lo))
    lo, hi, ew, ea, eu, ev = lo[order], hi[order], ew[order], ea[order], eu[order], ev[order]
    first = np.ones(len(lo), bool)
    first[1:] = (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1])
    lo, hi, ew, ea, eu, ev = lo[first], hi[first], ew[first], ea[first], eu[first], ev[first]
    N = len(xy)
    G = coo_matrix((ew + 1e-12, (lo, hi)), shape=(N, N)).tocsr()
    dist, pred = dijkstra(G, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return None
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    lookup = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(lo, hi))}
    verts = [xy[chain[0]]]
    arcs: list[Arc | None] = []
    for a, b in zip(chain[:-1], chain[1:]):
        k = lookup[(min(a, b), max(a, b))]
        verts.append(xy[b])
        if ea[k] < 0:
            arcs.append(None)
        else:
            arc = arc_list[ea[k]]
            if eu[k] != a:  # traversed backwards: from the arc's end to its start
                arc = Arc(arc.cx_m, arc.cy_m, arc.r_m, arc.a0_rad + arc.dtheta_rad, -arc.dtheta_rad)
            arcs.append(arc)
    stats = {"nodes": int(N), "edges": int(len(lo)), "circles": int(n)}
    return PlanarPath(np.asarray(verts), tuple(arcs), engine="circles", stats=stats)


def _drop_contained(circles: np.ndarray, tol: float) -> np.ndarray:
    """Remove circles lying inside another one (of identical circles keep the first)."""
    n = len(circles)
    if n < 2:
        return circles
    d = np.hypot(circles[:, None, 0] - circles[None, :, 0], circles[:, None, 1] - circles[None, :, 1])
    inside = d + circles[:, None, 2] <= circles[None, :, 2] + tol  # [i, k]: i inside k
    np.fill_diagonal(inside, False)
    same = inside & inside.T
    drop = (inside & ~same).any(axis=1) | np.triu(same, 0).T.any(axis=1)
    return circles[~drop]


def _arcs_free(ci: int, a0: np.ndarray, sweep: np.ndarray, C: np.ndarray, R: np.ndarray, tol: float) -> np.ndarray:
    """Which CCW arcs [a0, a0 + sweep] of circle ci avoid the interior of every other circle."""
    d = np.hypot(*(C - C[ci]).T)
    others = np.nonzero((np.arange(len(R)) != ci) & (d < R[ci] + R - tol))[0]
    ok = np.ones(len(a0), bool)
    for k in others:
        if d[k] + R[ci] <= R[k] + tol:  # circle ci inside circle k: nothing on it is free
            return np.zeros(len(a0), bool)
        if d[k] + R[k] <= R[ci] + tol:  # circle k inside ci: does not touch ci's boundary
            continue
        phi = math.atan2(C[k, 1] - C[ci, 1], C[k, 0] - C[ci, 0])
        cosb = (R[ci] ** 2 + d[k] ** 2 - R[k] ** 2) / (2 * R[ci] * d[k])
        beta = math.acos(max(-1.0, min(1.0, cosb)))
        rel = np.mod(phi - beta - a0, TWO_PI)  # start of the blocked interval relative to arc start
        width = 2 * beta
        hit = (rel < sweep) | (rel + width > TWO_PI)
        ok &= ~hit
    return ok
