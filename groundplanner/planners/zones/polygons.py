"""Exact shortest path among polygons: A* over the tangent visibility graph, built lazily.

The shortest collision-free path among polygonal obstacles is a polyline whose interior vertices
are convex obstacle vertices where the path is tangent to the obstacle (both polygon neighbours of
the vertex on the same side of the incoming segment). A* (Euclidean heuristic, consistent) expands
vertices; the successors of a vertex u are computed only when u is expanded, vectorised:

1. candidate vertices: those that can still lie on a path within the bound (grid cells tested
   with the 2-Lipschitz ellipse bound on large scenes), tangent at the target, not leaving u into
   its own obstacle (numpy);
2. A* pruning: g(u) + |uv| must improve g(v) and g(u) + |uv| + |v goal| must not exceed the bound;
3. an exact "certainly blocked" prefilter: an angular depth buffer around u. For every obstacle
   polygon P (outside of which u lies) every ray from u whose direction is strictly inside P's
   angular span enters P's interior before it passes P's farthest vertex; so a candidate v whose
   bearing falls in an angular bin wholly inside that span and which is farther than that vertex
   cannot be seen. The buffer is built from the polygons near u, and from all polygons for the far
   candidates those leave open (a cost choice: the prefilter never rejects a visible vertex);
4. the survivors are checked exactly with shapely (STRtree query against the obstacles shrunk by
   1e-7 of the scene size, so grazing a vertex or sliding along an edge is allowed) and against
   the flight area.

Bounds (``shortest_path_polygons``): every path no longer than U lies in the ellipse |p - s| +
|p - g| <= U, so the search only needs the obstacles that can meet it. No step is cubic.
Circles enter this engine as circumscribed regular polygons (geometry.circle_polygon).
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely import STRtree

from .geometry import PlanarPath, is_convex_polygon, points_in_area

_BINS = 4096
_COARSE = 16
_LOCAL_MIN = 200      # scenes with more polygons: depth buffer from the polygons near the vertex
_LOCAL_R_M = 250.0
_CELL_MIN_VERTICES = 3000  # larger scenes prune candidate vertices by grid cell per expansion
_CELLS_PER_SIDE = 64
_DEPTH_BATCH = 32          # depth buffers computed together (vertex + heap front)
_DEPTH_CACHE = 600         # buffers kept at most (about 70 kB each)
_SUPER = 4                 # super-cells of 4 x 4 cells for the open-bearing case
_DEPTH_MIN_CANDIDATES = 8  # fewer candidates go straight to the exact check
TIGHT_EXCESS = 0.005  # first round: paths at most 0.5 % longer than the straight line


class PolygonScene:
    """Obstacles (list of shapely Polygons, clearance included) inside a flight area."""

    def __init__(self, polygons, area):
        polys = []
        for p in polygons:
            if p.is_empty:
                continue
            polys.extend(list(p.geoms) if hasattr(p, "geoms") else [p])
        polys = [p for p in polys if p.area > 0]
        if not is_convex_polygon(area):
            # a shortest path may bend round a reflex corner of the area: the area's complement
            # in a box around it enters as obstacles (their corners are those reflex corners)
            x0, y0, x1, y1 = area.bounds
            pad = 0.01 * max(x1 - x0, y1 - y0, 1.0)
            outer = shapely.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad)
            polys += [q for q in shapely.get_parts(outer.difference(area)) if q.area > 0]
            area = outer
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
        # the last column repeats the first (closing vertex or padding): the depth buffer
        # takes minima and maxima over the vertices only, so it reads the columns before it
        self.P_open = np.ascontiguousarray(P[:, :-1]) if kmax > 1 else P
        self.centroid = np.nanmean(P, axis=1)
        self.radius = np.max(np.hypot(P[..., 0] - self.centroid[:, None, 0], P[..., 1] - self.centroid[:, None, 1]),
                             axis=1)
        self.ctree = cKDTree(self.centroid)

    def cells(self) -> tuple[np.ndarray, ...]:
        """Uniform grid over the vertices: (cell centres (c, 2), half-diagonal (c,), cell of each
        vertex (V,), vertices sorted by cell (V,), first index of each cell in that order (c,),
        vertices per cell (c,)). Cached."""
        if getattr(self, "_cells", None) is None:
            lo = self.V.min(axis=0)
            hi = self.V.max(axis=0)
            size = max(float(np.max(hi - lo)) / _CELLS_PER_SIDE, 1e-6)
            n = np.maximum(np.ceil((hi - lo) / size).astype(int), 1)
            ij = np.minimum(((self.V - lo) / size).astype(int), n - 1)
            cell_of = ij[:, 0] * n[1] + ij[:, 1]
            gi, gj = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
            cc = lo + (np.column_stack([gi.ravel(), gj.ravel()]) + 0.5) * size
            cr = np.full(len(cc), size * math.sqrt(0.5))
            order = np.argsort(cell_of, kind="stable")
            count = np.bincount(cell_of, minlength=len(cc))
            first = np.cumsum(count) - count
            self._cells = (cc, cr, cell_of, order, first, count)
            self.grid = (lo, size, n)  # lower corner, cell size, cells per axis (cell = i n[1] + j)
        return self._cells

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
    def blocked_depth(self, p: np.ndarray, own: int, local: bool = True,
                      polys: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """Angular depth buffer around p: (fine, coarse, bin width). A bearing in fine bin b is
        blocked beyond min(fine[b], coarse[b // _COARSE]) metres.

        Near polygons span many fine bins; their interior is written to the coarse buffer (one
        entry per _COARSE fine bins wholly inside the span) and only the two ends to the fine one,
        so the work per polygon is bounded by span / _COARSE + 2 _COARSE entries."""
        fine = np.full(_BINS, np.inf)
        coarse = np.full(_BINS // _COARSE, np.inf)
        w = 2 * math.pi / _BINS
        if self.n == 0:
            return fine, coarse, w
        if polys is not None:
            # any subset of the polygons gives a valid (weaker) buffer
            sel = polys
        elif local and self.n > _LOCAL_MIN:
            # only the polygons near p: they block most bearings; what they leave open goes to
            # the exact check, so this is a cost choice, not an approximation
            sel = np.asarray(self.ctree.query_ball_point(p, _LOCAL_R_M), dtype=np.int64)
            if len(sel) == 0:
                return fine, coarse, w
        else:
            sel = np.arange(self.n)
        both = self._depth_many(np.asarray(p, float)[None, :], np.array([own]), sel, np.zeros(len(sel), np.int64))
        return both[0, :_BINS], both[0, _BINS:], w

    def local_depth_many(self, points: np.ndarray, owns: np.ndarray) -> np.ndarray:
        """blocked_depth(points[i], owns[i]) (local) for many points at once: (B, _BINS +
        _BINS // _COARSE) rows, the fine buffer then the coarse one."""
        B = len(points)
        if self.n == 0:
            return np.full((B, _BINS + _BINS // _COARSE), np.inf)
        if self.n > _LOCAL_MIN:
            lists = self.ctree.query_ball_point(points, _LOCAL_R_M)
            lens = np.fromiter((len(x) for x in lists), np.int64, count=B)
            sel = np.fromiter(itertools.chain.from_iterable(lists), np.int64, count=int(lens.sum()))
            pid = np.repeat(np.arange(B), lens)
        else:
            sel = np.tile(np.arange(self.n), B)
            pid = np.repeat(np.arange(B), self.n)
        return self._depth_many(points, owns, sel, pid)

    def _depth_many(self, points: np.ndarray, owns: np.ndarray, sel: np.ndarray, pid: np.ndarray) -> np.ndarray:
        """Depth buffers (B, _BINS + _BINS // _COARSE) of points[i] from the polygons sel[pid == i]."""
        B = len(points)
        nc = _BINS // _COARSE
        width = _BINS + nc
        out = np.full(B * width, np.inf)
        if len(sel) == 0:
            return out.reshape(B, width)
        w = 2 * math.pi / _BINS
        px = points[pid, 0][:, None]
        py = points[pid, 1][:, None]
        Pp = self.P_open[sel]
        rx = Pp[..., 0] - px
        ry = Pp[..., 1] - py
        cx = self.centroid[sel, 0][:, None] - px
        cy = self.centroid[sel, 1][:, None] - py
        cdir = np.arctan2(cy[:, 0], cx[:, 0])
        # bearing of every vertex relative to the centre's bearing, in [-pi, pi]
        ang = np.arctan2(cx * ry - cy * rx, cx * rx + cy * ry)
        # spans shrunk by 1e-12 rad so that rounding never marks a bin the span only touches
        lo = ang.min(axis=1) + cdir + 1e-12
        hi = ang.max(axis=1) + cdir - 1e-12
        d2 = rx * rx + ry * ry
        far = np.sqrt(d2.max(axis=1))
        good = (hi - lo < math.pi * 0.95) & (d2.min(axis=1) > self.eps * self.eps) & (sel != owns[pid])
        # fine bins wholly inside (lo, hi), unwrapped indices (may exceed _BINS; taken mod later)
        first = np.ceil((lo + math.pi) / w).astype(np.int64) + _BINS
        last = np.floor((hi + math.pi) / w).astype(np.int64) - 1 + _BINS
        cnt = np.where(good, last - first + 1, 0)
        big = cnt > 3 * _COARSE
        small = ~big & (cnt > 0)
        fb, lb, vb, pb = first[big], last[big], far[big], pid[big]
        cf = -(-fb // _COARSE)            # first coarse bin wholly inside
        cl = (lb + 1) // _COARSE - 1      # last coarse bin wholly inside
        # fine ranges: whole span for small polygons, the two ends for big ones; then the coarse
        # ranges of the big ones. One pass over all buffers: coarse bin k of point i is entry
        # i * width + _BINS + k
        st = np.concatenate([first[small], fb, (cl + 1) * _COARSE, cf])
        en = np.concatenate([last[small], cf * _COARSE - 1, lb, cl])
        vv = np.concatenate([far[small], vb, vb, vb])
        row = np.concatenate([pid[small], pb, pb, pb]) * width
        nf = len(st) - len(cf)  # entries before nf are fine ranges
        cnt2 = np.maximum(en - st + 1, 0)
        tot = int(cnt2.sum())
        if not tot:
            return out.reshape(B, width)
        rep = np.repeat(np.arange(len(cnt2)), cnt2)
        k = st[rep] + (np.arange(tot) - np.repeat(np.cumsum(cnt2) - cnt2, cnt2))
        k = np.where(rep < nf, k % _BINS, _BINS + k % nc) + row[rep]
        np.minimum.at(out, k, vv[rep])
        return out.reshape(B, width)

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


def _far_polygons(scene: PolygonScene, p: np.ndarray, bins: np.ndarray, dmax: float) -> np.ndarray:
    """Indices of the polygons whose angular span from p may cover one of the fine ``bins`` and
    whose nearest point may be closer than ``dmax``."""
    nc = _BINS // _COARSE
    wc = 2 * math.pi / nc
    mark = np.zeros(nc, np.int64)
    mark[bins // _COARSE] = 1
    pref = np.concatenate([[0], np.cumsum(np.tile(mark, 3))])
    c = scene.centroid
    dv = np.hypot(c[:, 0] - p[0], c[:, 1] - p[1])
    r = scene.radius
    near = dv - r <= dmax + scene.eps
    th = np.arctan2(c[:, 1] - p[1], c[:, 0] - p[0])
    half = np.arcsin(np.minimum(r / np.maximum(dv, 1e-12), 1.0))
    lo = np.floor((th - half + math.pi) / wc).astype(np.int64) - 1 + nc
    hi = np.floor((th + half + math.pi) / wc).astype(np.int64) + 1 + nc
    hit = pref[np.minimum(hi + 1, 3 * nc)] - pref[np.maximum(lo, 0)] > 0
    return np.nonzero(near & (hit | (dv <= r * 1.01)))[0]


def shortest_path_polygons(start, goal, scene: PolygonScene, *, max_expansions: int = 200_000,
                           weight: float = 1.1) -> PlanarPath | None:
    """Exact shortest path from start to goal among the obstacles of ``scene``.

    A first exact A* pruned at (1 + TIGHT_EXCESS) |start goal| (below) settles open scenes.
    Otherwise two passes. A weighted A* (f = g + weight h; complete, so None means no path at all) gives a
    feasible length U quickly. Every path no longer than U lies in the ellipse |p - start| +
    |p - goal| <= U, so the exact A* (f = g + h, consistent heuristic) then runs on the obstacles
    that can meet that ellipse only, pruning every candidate edge whose f exceeds U.
    """
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    # a first exact round in a thin ellipse is cheap and succeeds in open scenes
    tight = float(np.hypot(*(goal - start))) * (1 + TIGHT_EXCESS) + scene.eps
    sub = scene.within_ellipse(start, goal, tight)
    xy, length, stats = _astar(sub, start, goal, weight=1.0, ub=tight, max_expansions=max_expansions)
    if xy is not None:
        stats = dict(stats, obstacles=int(scene.n), obstacles_searched=int(sub.n), bound_m=tight)
        return PlanarPath(xy, engine="polygons", stats=stats)
    tight_expansions = stats["expansions"]
    xy_w, L_w, st_w = _astar(scene, start, goal, weight=weight, ub=np.inf, max_expansions=max_expansions)
    if xy_w is None:
        return None
    ub = L_w * (1 + 1e-9) + scene.eps
    sub = scene.within_ellipse(start, goal, ub)
    xy, length, stats = _astar(sub, start, goal, weight=1.0, ub=ub, max_expansions=max_expansions)
    if xy is None or length > L_w:  # only by float ties: the weighted path is in the pruned graph
        xy, length, stats = xy_w, L_w, dict(st_w, optimal=False)
    stats = dict(stats, obstacles=int(scene.n), obstacles_searched=int(sub.n), bound_m=float(ub),
                 weighted_expansions=st_w["expansions"], weighted_length_m=float(L_w),
                 tight_round_expansions=tight_expansions)
    return PlanarPath(xy, engine="polygons", stats=stats)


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
    vert_ids = np.arange(nV)
    VPN = np.hstack([V, scene.prev, scene.next]) if nV else np.zeros((0, 6))
    XY3 = np.tile(XY, 3)  # each point repeated three times (vertex, prev, next offsets)
    use_cells = nV > _CELL_MIN_VERTICES
    if use_cells:
        cc, cr, cell_of, cell_order, cell_first, cell_count = scene.cells()
        hc = np.hypot(cc[:, 0] - goal[0], cc[:, 1] - goal[1]) - 2.0 * cr
        occupied = cell_count > 0
        grid_lo, grid_size, grid_n = scene.grid
        gn0, gn1 = int(grid_n[0]), int(grid_n[1])
        # super-cells of _SUPER x _SUPER cells: centre, half-diagonal, occupied cells (CSR)
        ns = -(-grid_n // _SUPER)
        occ = np.nonzero(occupied)[0]
        sup = (occ // grid_n[1]) // _SUPER * ns[1] + (occ % grid_n[1]) // _SUPER
        sc_cells = occ[np.argsort(sup, kind="stable")]
        sc_count = np.bincount(sup, minlength=int(ns[0] * ns[1]))
        sc_first = np.cumsum(sc_count) - sc_count
        si, sj = np.meshgrid(np.arange(ns[0]), np.arange(ns[1]), indexing="ij")
        sc_c = grid_lo + (np.column_stack([si.ravel(), sj.ravel()]) + 0.5) * (_SUPER * grid_size)
        sc_r = np.full(len(sc_c), _SUPER * grid_size * math.sqrt(0.5))
        sc_h = np.hypot(sc_c[:, 0] - goal[0], sc_c[:, 1] - goal[1]) - 2.0 * sc_r
        nbin = _BINS // _COARSE
        levels = int(math.ceil(math.log2(nbin // 2 + 8))) + 1
        # the range-maximum table below, allocated once: the tail of row k (last 2^(k-1)
        # entries) is never written so stays inf, and every row read in an expansion is
        # rewritten in that expansion first (rows are filled in increasing order from 1)
        tab_buf = np.full((levels, 3 * nbin + (1 << levels)), np.inf)
    depth_cache: dict[int, np.ndarray] = {}
    while heap and expansions < max_expansions:
        f, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == G:
            break
        expansions += 1
        p = XY[u]
        bound = min(ub, g[G])
        # --- vertices that can still lie on a path no longer than the bound: |pv| + |v goal|
        # <= bound - g(u), tested per grid cell (2-Lipschitz bound) when the scene is large
        depth = None
        if use_cells:
            # cells: within the bound ellipse, and not wholly hidden behind the angular depth
            # buffer (a vertex v in bin b is visible only if |pv| <= depth[b]; a cell of centre c
            # and half-diagonal r covers bearings within asin(r / |pc|) of c's bearing, so if the
            # largest depth over those bins is below |pc| - r no vertex of the cell can be seen)
            own = int(scene.owner[u]) if u < nV else -1
            row = depth_cache.pop(u, None)
            if row is None:
                # this vertex and the first unexpanded vertices of the heap (most of which A*
                # expands soon): one batched computation of their depth buffers
                if len(depth_cache) > _DEPTH_CACHE:
                    depth_cache.clear()
                batch = [u]
                for _, x in heap[:3 * _DEPTH_BATCH]:
                    if x < nV and not closed[x] and x not in depth_cache and x != u:
                        batch.append(x)
                        if len(batch) == _DEPTH_BATCH:
                            break
                batch = list(dict.fromkeys(batch))
                owns = np.array([int(scene.owner[x]) if x < nV else -1 for x in batch])
                rows = scene.local_depth_many(XY[batch], owns)
                # per row: fine, coarse, their combination (fine bins) and its coarse maxima
                dep = np.minimum(rows[:, :_BINS], np.repeat(rows[:, _BINS:], _COARSE, axis=1))
                cmax = dep.reshape(len(batch), nbin, _COARSE).max(axis=2)
                # per row: the reach (no vertex farther than this is visible) and whether
                # any bearing is blocked at all
                rmax = (cmax.max(axis=1) + scene.eps).tolist()
                some = (~np.isinf(cmax).all(axis=1)).tolist()
                row = (rows[0], dep[0], cmax[0], rmax[0], some[0])
                for i in range(1, len(batch)):
                    depth_cache[batch[i]] = (rows[i], dep[i], cmax[i], rmax[i], some[i])
            fine, coarse, w = row[0][:_BINS], row[0][_BINS:], 2 * math.pi / _BINS
            depth, dmax_c, reach = row[1], row[2], row[3]
            tab = None
            if row[4]:
                # table of maxima over [i, i + 2^k - 1] of the coarse maxima of the depth
                # (repeated three times, inf beyond); a window of 2^k >= a range covers it.
                # Levels are filled on demand (tab_levels[0] = levels filled so far).
                tab = tab_buf
                tab[0, :3 * nbin].reshape(3, nbin)[:] = dmax_c
                tab_levels = [1]

            def cull(centres, radii, hcs):
                """Mask of the regions (discs) that may hold a vertex within the bound and
                within the depth buffer's reach along its bearings."""
                dx, dy = centres[:, 0] - p[0], centres[:, 1] - p[1]
                dc = np.hypot(dx, dy)
                keepc = dc - radii <= reach
                if np.isfinite(bound):
                    keepc &= dc + hcs <= bound - g[u] + 1e-9
                if tab is not None:
                    sel = np.nonzero(keepc & (dc > radii * 1.01))[0]
                    if len(sel):
                        dcs, crs = dc[sel], radii[sel]
                        th = np.arctan2(dy[sel], dx[sel])
                        al = np.arcsin(np.minimum(crs / dcs, 1.0))
                        # coarse bins (maxima of _COARSE fine bins) covering the bearings
                        wc = w * _COARSE
                        lo = np.floor((th - al + math.pi) / wc).astype(np.int64) - 1 + nbin
                        hi = np.floor((th + al + math.pi) / wc).astype(np.int64) + 1 + nbin
                        lv = np.ceil(np.log2(hi - lo + 1)).astype(np.int64)
                        for k in range(tab_levels[0], int(lv.max()) + 1):
                            sh = 1 << (k - 1)
                            np.maximum(tab[k - 1, :-sh], tab[k - 1, sh:], out=tab[k, :-sh])
                        tab_levels[0] = max(tab_levels[0], int(lv.max()) + 1)
                        keepc[sel[tab[lv, lo] + scene.eps < dcs - crs - 1e-9]] = False
                return keepc

            if reach < np.inf:
                # only the cells of the grid window within reach of p
                ix0 = min(max(math.floor((p[0] - grid_lo[0] - reach) / grid_size), 0), gn0 - 1)
                ix1 = min(max(math.floor((p[0] - grid_lo[0] + reach) / grid_size), 0), gn0 - 1)
                iy0 = min(max(math.floor((p[1] - grid_lo[1] - reach) / grid_size), 0), gn1 - 1)
                iy1 = min(max(math.floor((p[1] - grid_lo[1] + reach) / grid_size), 0), gn1 - 1)
                cs = (np.arange(ix0, ix1 + 1)[:, None] * gn1 + np.arange(iy0, iy1 + 1)[None, :]).ravel()
                cs = cs[occupied[cs]]
            else:
                # open bearings: first the super-cells (_SUPER x _SUPER cells), then the
                # occupied cells of those that survive
                ks = np.nonzero(cull(sc_c, sc_r, sc_h))[0]
                cnt = sc_count[ks]
                cs = sc_cells[np.repeat(sc_first[ks] - (np.cumsum(cnt) - cnt), cnt) + np.arange(int(cnt.sum()))]
            keepc = cull(cc[cs], cr[cs], hc[cs])
            cs = cs[keepc]
            cnt = cell_count[cs]
            tot = int(cnt.sum())
            ids = cell_order[np.repeat(cell_first[cs] - (np.cumsum(cnt) - cnt), cnt) + np.arange(tot)]
        else:
            ids = vert_ids
        # --- candidates: tangent vertices, plus the goal
        goal_ok = True
        blk = VPN[ids] - XY3[u]             # (k, 6): vertex, prev, next relative to p
        rx, ry = blk[:, 0], blk[:, 1]
        c_prev = rx * blk[:, 3] - ry * blk[:, 2]
        c_next = rx * blk[:, 5] - ry * blk[:, 4]
        tangent = c_prev * c_next >= 0.0
        rel = blk[:, :2]
        if u < nV:
            # free cone at u: never leave u into its own obstacle (between next and prev, CCW)
            bn = scene.next[u] - p
            ap = scene.prev[u] - p
            into = (bn[0] * rel[:, 1] - bn[1] * rel[:, 0] > 0) & (rel[:, 0] * ap[1] - rel[:, 1] * ap[0] > 0)
            tangent &= ~into
            pu = parent[u]
            if pu >= 0:
                # taut at u: a shortest path bends round u's obstacle, so it turns to the side
                # of the incoming line where the obstacle lies (else the corner could be cut)
                ax, ay = p[0] - XY[pu, 0], p[1] - XY[pu, 1]
                side = (ax * (scene.prev[u, 1] - p[1]) - ay * (scene.prev[u, 0] - p[0])
                        + ax * (scene.next[u, 1] - p[1]) - ay * (scene.next[u, 0] - p[0]))
                if side != 0.0:
                    turn = (ax * ry - ay * rx) * math.copysign(1.0, side)
                    tangent &= turn >= -1e-9 * math.hypot(ax, ay) * np.hypot(rx, ry)
                    gx, gy = goal[0] - p[0], goal[1] - p[1]
                    if (ax * gy - ay * gx) * math.copysign(1.0, side) < -1e-9 * math.hypot(ax, ay) * math.hypot(gx, gy):
                        goal_ok = False
        d = np.append(np.hypot(rx[tangent], ry[tangent]), h[u])
        ids = np.append(ids[tangent], G)
        gn = g[u] + d
        keep = ~closed[ids] & (gn < g[ids] - 1e-9) & (gn + h[ids] <= bound + 1e-9)
        if not goal_ok:
            keep[-1] = False
        cand, d, gn = ids[keep], d[keep], gn[keep]
        if len(cand) == 0:
            continue
        if depth is not None or len(cand) > _DEPTH_MIN_CANDIDATES:
            own = int(scene.owner[u]) if u < nV else -1
            if depth is None:
                fine, coarse, w = scene.blocked_depth(p, own)
            bear = np.arctan2(XY[cand, 1] - p[1], XY[cand, 0] - p[0])
            b = np.clip(((bear + math.pi) / w).astype(np.int64), 0, _BINS - 1)
            keep = d <= np.minimum(fine[b], coarse[b // _COARSE]) + scene.eps
            cand, gn, d, b = cand[keep], gn[keep], d[keep], b[keep]
            far = d > _LOCAL_R_M
            if np.count_nonzero(far) > 8 and scene.n > _LOCAL_MIN:
                # what the near polygons leave open far away: one buffer from the polygons
                # that can cover the far candidates' bearings (centre bearing +- asin(r / dist),
                # widened by a coarse bin; any subset is valid) and lie nearer than the farthest
                fine, coarse, w = scene.blocked_depth(p, own, polys=_far_polygons(scene, p, b[far], d[far].max()))
                keep = ~far | (d <= np.minimum(fine[b], coarse[b // _COARSE]) + scene.eps)
                cand, gn = cand[keep], gn[keep]
            if len(cand) == 0:
                continue
        checks += len(cand)
        vis = scene.visible(p, XY[cand])
        for v, gv in zip(cand[vis], gn[vis]):
            if gv < g[v]:
                g[v] = gv
                parent[v] = u
                heapq.heappush(heap, (gv + hw[v], int(v)))
    stats = {"vertices": int(nV), "expansions": int(expansions), "exact_checks": int(checks),
             "optimal": bool(closed[G]) and weight == 1.0}
    if not np.isfinite(g[G]):
        return None, np.inf, stats
    chain = [G]
    while chain[-1] != S:
        chain.append(int(parent[chain[-1]]))
    chain.reverse()
    return XY[chain], float(g[G]), stats
