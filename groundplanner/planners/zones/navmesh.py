"""Exact shortest path among polygons on a triangulated free space (Polyanya).

Polyanya (Cui, Harabor and Grastien, "Compromise-free pathfinding on a navigation mesh", IJCAI
2017) finds the Euclidean shortest path in a polygonal domain without a visibility graph. The free
space is a mesh of convex cells (here triangles); a search node is an interval I of a mesh edge
together with a root r (the start or an obstacle corner) that sees all of I, and its cost is
f = g(r) + the shortest distance from r through I to the goal (the goal reflected across I's line
when it lies on r's side). Expanding a node pushes the cone from r through I across the triangle
behind I: the parts of the far edges inside the cone keep the root ("observable" successors); the
parts only seen round an interval end that is a convex obstacle corner get that corner as their
root ("non-observable" successors). f never decreases along a successor, so the first goal node
taken off the heap is optimal. A corner is kept as a root only with the least g found for it
("root-level pruning"); a node whose only successor is one observable interval is expanded at
once, without the heap ("intermediate pruning").

Guided searches (issue 20): a finished search from s also proves lower bounds of the distance from
s at every point of its free space (``DistanceLowerBound``), valid in any free space inside it; a
later search there towards s adds them to its f (``root_h``), still a lower bound of every path
through a node, and settles only a thin band round the short routes (``ShrinkingScenes``, used by
the certified round offset's refinement rounds).

Mesh: free space = flight area minus the union of the obstacles, cut into square tiles (the
union and the constrained Delaunay triangulation, GEOS through shapely, grow faster than linearly
with the number of holes), each tile triangulated; tiles share the vertices on their common
sides, so the triangles are stitched by their shared edges. A vertex is a corner when it lies on
the boundary of free space and the free angle around it exceeds pi: only there can a shortest
path turn.

Paths may touch obstacle boundaries (the obstacles are closed sets of the clearance already, as
in the visibility engine of ``polygons``).
"""

from __future__ import annotations

import heapq
import logging
import math
import struct

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from shapely.errors import GEOSException

from .geometry import PlanarPath
from .polygons import PolygonScene, shortest_path_polygons

log = logging.getLogger(__name__)

_POLYS_PER_TILE = 40     # obstacles per tile on average
_MAX_TILES_PER_SIDE = 64
_REC8 = struct.Struct("8d")  # a recorded node (``labels``)


def _union(polys: np.ndarray):
    """Union of polygons: GEOS's disjoint-subset union (shapely >= 2.1) unites each group of
    mutually touching obstacles on its own, several times faster than union_all here."""
    return shapely.disjoint_subset_union_all(polys)


def _polygonal(g):
    """The polygons of g: a clip or difference can leave lines and points where shapes only touch."""
    if g.geom_type in ("Polygon", "MultiPolygon") or g.is_empty:
        return g
    return shapely.union_all([q for q in shapely.get_parts(g) if q.geom_type == "Polygon"])


def _triangle_rings(parts: np.ndarray) -> list[np.ndarray]:
    """Per (Multi)Polygon of ``parts``: its constrained Delaunay triangles' corners, (t, 3, 2)."""
    if len(parts) == 0:
        return []
    tris = shapely.constrained_delaunay_triangles(parts)
    counts = shapely.get_num_geometries(tris)
    xy = shapely.get_coordinates(tris)
    # triangles have no holes: their coordinates are the closed exterior ring, 4 points each;
    # when every part is one, read them off the collections without splitting them
    if len(xy) == 4 * int(counts.sum()):
        ring = xy.reshape(-1, 4, 2)[:, :3]
        return np.split(ring, np.cumsum(counts)[:-1])
    out = []
    for t in tris:
        cells = shapely.get_parts(t)
        cells = cells[shapely.get_type_id(cells) == 3] if len(cells) else cells
        out.append(shapely.get_coordinates(cells).reshape(-1, 4, 2)[:, :3] if len(cells) else np.zeros((0, 3, 2)))
    return out


def _unique_points(ring: np.ndarray):
    """(sorted unique points as complex keys, each corner's index) of (t, 3, 2) triangle corners:
    one complex key per point sorts in one pass (faster than np.unique(axis=0))."""
    flat = np.ascontiguousarray(ring.reshape(-1, 2))
    keys, inv = np.unique(flat.view(np.complex128).ravel(), return_inverse=True)
    return keys, inv.ravel()


def _sorted_unique(c: np.ndarray):
    """np.unique(c, return_inverse=True) of a concatenation of sorted runs (the tiles' sorted
    keys): a stable sort (timsort, which merges the runs) and the same unique keys and inverse."""
    order = np.argsort(c, kind="stable")
    s = c[order]
    new = np.ones(len(s), bool)
    new[1:] = s[1:] != s[:-1]
    inv = np.empty(len(c), np.int64)
    inv[order] = np.cumsum(new) - 1
    return s[new], inv


def _merged_points(pairs: np.ndarray, n_v: int):
    """Points within tol of each other (``pairs`` (k, 2) of indices into n_v points) merged: the
    groups are the connected components of the pair graph, each represented by its first point.
    Returns (rep (n_v,): each point's representative, keepv: the kept points, newid (n_v,): each
    point's index among them). ``NavMesh._build`` and ``NavMesh._stitch`` merge alike. (The
    components of the paired points only: every other point is its own group.)"""
    rep = np.arange(n_v)
    if len(pairs):
        pts, loc = np.unique(pairs, return_inverse=True)
        loc = loc.reshape(-1, 2)
        m = len(pts)
        graph = coo_matrix((np.ones(len(loc)), (loc[:, 0], loc[:, 1])), shape=(m, m))
        _, label = connected_components(graph, directed=False)
        first = np.full(label.max() + 1, n_v, np.int64)
        np.minimum.at(first, label, pts)
        rep[pts] = first[label]
    own = rep == np.arange(n_v)
    keepv = np.nonzero(own)[0]
    newid = (np.cumsum(own) - 1)[rep]
    return rep, keepv, newid


def _topology(V: np.ndarray, inv: np.ndarray, tol: float):
    """Of the triangles with corners ``V[inv]`` ((3 t,) indices): (tri (t', 3) without the
    degenerate ones, counter-clockwise; neighbour triangle and its edge index across each
    directed edge k = (v_k, v_{k+1}), (3 t',), -1 without; the corner angles, 3 arrays (t',),
    corner k of every triangle; whether each edge has a neighbour, (3 t',); which of the t
    triangles were kept, (t,); which of those kept were turned, (t',))."""
    tri = inv.reshape(-1, 3)
    P = V[tri]
    cross = ((P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1])
             - (P[:, 1, 1] - P[:, 0, 1]) * (P[:, 2, 0] - P[:, 0, 0]))
    ok = (np.abs(cross) > tol * tol) & (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) \
        & (tri[:, 0] != tri[:, 2])
    tri, cross = tri[ok], cross[ok]
    neg = cross < 0
    tri[neg] = tri[neg][:, [0, 2, 1]]
    nb, nk, hit = _edge_neighbours(tri, len(V))
    return tri, nb, nk, _angles(V[tri]), hit, ok, neg


def _edge_neighbours(tri: np.ndarray, nv: int):
    """Across each directed edge k = (v_k, v_{k+1}) of the triangles tri (t, 3): the triangle
    holding (v_{k+1}, v_k) and its edge index, (3 t,) each, -1 without; and whether it has one
    (``_reverse_edges``)."""
    a = tri.ravel().astype(np.int64)
    b = tri[:, [1, 2, 0]].ravel().astype(np.int64)
    nb = _reverse_edges(a, b, nv)
    hit = nb >= 0
    return np.where(hit, nb // 3, -1), np.where(hit, nb % 3, -1), hit


def _reverse_edges(a: np.ndarray, b: np.ndarray, nv: int) -> np.ndarray:
    """For each directed edge a[i] -> b[i] (vertex ids < nv) the index j of the edge b -> a, -1
    without. The edges sorted by their undirected key: the two sides of an inner edge lie next
    to each other. (Where a directed edge is given twice, or an undirected one more than twice -
    not a triangulation - the first edge of the reverse key in the directed keys' sort order,
    as a search among the sorted directed keys gives it.)"""
    lo = np.minimum(a, b)
    u = lo * nv + (a + b - lo)
    order = np.argsort(u)
    su = u[order]
    out = np.full(len(su), -1, np.int64)
    if len(su) > 1:
        i = np.nonzero(su[1:] == su[:-1])[0]
        if len(i):
            e1, e2 = order[i], order[i + 1]
            if (len(i) > 1 and (i[1:] == i[:-1] + 1).any()) or (a[e1] == a[e2]).any():
                key = a * nv + b
                order = np.argsort(key)
                skey = key[order]
                pos = np.minimum(np.searchsorted(skey, b * nv + a), len(skey) - 1)
                return np.where(skey[pos] == b * nv + a, order[pos], -1)
            out[e1] = e2
            out[e2] = e1
    return out


def _angles(P: np.ndarray) -> list[np.ndarray]:
    """The corner angles of triangles P (t, 3, 2): corner k of every triangle, 3 arrays (t,)."""
    part = []
    for k in range(3):
        u = P[:, (k + 1) % 3] - P[:, k]
        w = P[:, (k + 2) % 3] - P[:, k]
        part.append(np.arctan2(np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]),
                               u[:, 0] * w[:, 0] + u[:, 1] * w[:, 1]))
    return part


class NavMesh:
    """Triangulated free space of ``area`` minus the ``polygons`` (clearance included).

    ``tiles``: a ``MeshTiles`` of a flight area holding ``area``: the mesh is then the free space
    of the TILES MEETING ``area`` (a superset of it, by whole tiles; pass every obstacle, not only
    those in ``area``), its tiles' triangulations taken from the store when a tile holds the same
    obstacles as before (``MeshTiles.rings``)."""

    def __init__(self, polygons, area, *, tiles: "MeshTiles | None" = None):
        polys = np.array([p for p in polygons if p is not None], dtype=object)
        # (multi-part obstacles split; a polygon is its own only part, kept as it is)
        if len(polys) and not (shapely.get_type_id(polys) == 3).all():
            polys = shapely.get_parts(polys)
        polys = polys[shapely.area(polys) > 0] if len(polys) else polys
        self.n_obstacles = len(polys)
        bounds = np.vstack([np.array(area.bounds)[None, :], shapely.bounds(polys).reshape(-1, 4)])
        self.scale = max(1.0, float(np.max(np.abs(bounds))))
        self.tol = 1e-9 * self.scale
        self.area = area
        if tiles is not None:
            kept = [e for e in tiles.tiles(polys, area) if len(e[1])]
            if not kept:
                self._empty()
                return
            # the unique corners of the whole mesh from each tile's (kept) unique corners: the
            # same sorted keys and inverse as np.unique over every triangle corner
            keys, ginv = _sorted_unique(np.concatenate([e[0] for e in kept]))
            off = np.cumsum([0] + [len(e[0]) for e in kept[:-1]])
            if self._stitch(tiles, kept, keys, ginv, off):
                tiles.stitched += 1
                return
            tiles.rebuilt += 1
            inv = ginv[np.concatenate([e[1] + o for e, o in zip(kept, off)])]
            self._build(None, keys=keys, inv=inv)
            return
        rings = [r for r in _triangle_rings(self._free_tiles(polys, area)) if len(r)]
        if not rings:
            self._empty()
            return
        self._build(np.concatenate(rings) if len(rings) > 1 else rings[0])

    # ---------------------------------------------------------------------------------
    @staticmethod
    def _free_tiles(polys: np.ndarray, area) -> np.ndarray:
        """Free space cut into tiles: array of (Multi)Polygons."""
        x0, y0, x1, y1 = area.bounds
        k = int(min(_MAX_TILES_PER_SIDE, max(1, math.ceil(math.sqrt(len(polys) / _POLYS_PER_TILE)))))
        xs = np.linspace(x0, x1, k + 1)
        ys = np.linspace(y0, y1, k + 1)
        # tile sides at the exact same coordinates for both neighbours
        xs[-1], ys[-1] = x1, y1
        ii, jj = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
        ii, jj = ii.ravel(), jj.ravel()
        boxes = shapely.box(xs[ii], ys[jj], xs[ii + 1], ys[jj + 1])
        pieces = shapely.intersection(area, boxes) if k > 1 else np.array([area], dtype=object)
        if len(polys) == 0:
            pieces = np.array([_polygonal(q) for q in pieces], dtype=object)
            return pieces[~shapely.is_empty(pieces)]
        tree = shapely.STRtree(polys)
        bi, oi = tree.query(boxes, predicate="intersects")
        first = np.searchsorted(bi, np.arange(len(boxes) + 1))
        out = []
        for t in range(len(boxes)):
            piece = _polygonal(pieces[t])
            if piece.is_empty:
                continue
            idx = oi[first[t]:first[t + 1]]
            if len(idx):
                local = shapely.clip_by_rect(polys[idx], xs[ii[t]], ys[jj[t]], xs[ii[t] + 1], ys[jj[t] + 1])
                piece = _polygonal(piece.difference(_union(local)))
            if not piece.is_empty:
                out.append(piece)
        return np.array(out, dtype=object)

    def _empty(self):
        self.nt = 0
        self.X = self.Y = []
        self.tv = self.nb = self.nk = []
        self.corner = []
        self.V = np.zeros((0, 2))
        self.tri = np.zeros((0, 3), np.int64)
        self.n_corners = 0

    def _build(self, ring: np.ndarray | None, *, keys: np.ndarray | None = None, inv: np.ndarray | None = None):
        """Vertices, triangles (CCW), neighbours and corners from (t, 3, 2) triangle corners, or
        from their unique points as complex ``keys`` (sorted) and each corner's index ``inv``."""
        if keys is None:
            keys, inv = _unique_points(ring)
        V = np.column_stack([keys.real, keys.imag])
        inv = inv.ravel()
        # tiles computed apart may place a shared vertex a rounding error apart: merge
        pairs = cKDTree(V).query_pairs(self.tol, output_type="ndarray")
        if len(pairs):
            # groups of points within tol of each other: one representative each (the connected
            # components of the pair graph, labelled in order of their first point)
            rep, keepv, newid = _merged_points(pairs, len(V))
            V = V[keepv]
            inv = newid[inv]
        tri, nb, nk, part, hit = _topology(V, inv, self.tol)[:5]
        a = tri.ravel()
        b = tri[:, [1, 2, 0]].ravel()
        # (bincount adds in input order, corner 0 of every triangle first: the sums np.add.at
        # made corner by corner, to the bit, several times faster)
        ang = np.bincount(tri.T.ravel(), weights=np.concatenate(part), minlength=len(V))
        self._set(V, tri, nb, nk, ang, a[~hit], b[~hit])

    def _stitch(self, tiles: "MeshTiles", kept: list, keys: np.ndarray, ginv: np.ndarray, off) -> bool:
        """``_build`` of kept tiles by stitching their borders only: each tile's triangles,
        orientation, neighbours inside the tile and corner angles are kept with it
        (``MeshTiles.local``, for this tolerance), and only the edges without a neighbour in
        their tile are matched across tiles. The same arrays as ``_build``: the points within
        tol of each other that ``_build`` merges lie in one tile (then False: nothing set, for
        ``_build``) or within tol of both tiles' sides (looked for there, merged alike; the
        triangles at a merged point get their test, turn and angles again, and False when a
        test or turn differs from the tile's own)."""
        tol = self.tol
        locs = tiles.local(kept, tol)
        if any(lc[6] for lc in locs):
            return False
        off = np.asarray(off, np.int64)
        nT = np.array([len(lc[0]) for lc in locs], np.int64)
        toff = np.cumsum(nT) - nT
        V = np.column_stack([keys.real, keys.imag])
        nv = len(V)
        border = ginv[np.concatenate([lc[5] + o for lc, o in zip(locs, off.tolist())])]
        pairs = np.zeros((0, 2), np.int64)
        if len(border) > 1:
            border = np.unique(border)
            pairs = border[cKDTree(V[border]).query_pairs(tol, output_type="ndarray")]
        # every tile's triangles as indices into the mesh's points (tile order: as _build)
        tri = ginv[np.concatenate([lc[0] for lc in locs]).astype(np.int64) + np.repeat(off, nT)[:, None]]
        part = np.concatenate([lc[3] for lc in locs], axis=1)   # (3, t): corner k's angles in row k
        if len(pairs):
            # the vertices of two tiles a rounding error apart on their common side: merged as
            # ``_build`` merges them (the same pairs, so the same groups and representatives)
            rep, keepv, newid = _merged_points(pairs, nv)
            moved = rep != np.arange(nv)
            dropped = [lc[7] + o for lc, o in zip(locs, off.tolist()) if len(lc[7])]
            if dropped and moved[ginv[np.concatenate(dropped)]].any():
                return False   # a dropped triangle's vertex moved: it might not be degenerate now
            aff = np.nonzero(moved[tri].any(axis=1))[0]
            tri = newid[tri]
            V = V[keepv]
            nv = len(V)
            if len(aff):
                # the triangles at a moved vertex: their test, turn and angles with the merged
                # coordinates, as ``_build`` computes them
                turned = np.concatenate([lc[8] for lc in locs])[aff]
                orig = tri[aff].copy()
                orig[turned] = orig[turned][:, [0, 2, 1]]
                P = V[orig]
                cross = ((P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1])
                         - (P[:, 1, 1] - P[:, 0, 1]) * (P[:, 2, 0] - P[:, 0, 0]))
                if not (np.abs(cross) > tol * tol).all() or ((cross < 0) != turned).any():
                    return False
                again = _angles(V[tri[aff]])
                for k in range(3):
                    part[k][aff] = again[k]
        lnb = np.concatenate([lc[1] for lc in locs]).astype(np.int64)
        nb = np.where(lnb >= 0, lnb + np.repeat(toff, 3 * nT), -1)
        nk = np.concatenate([lc[2] for lc in locs]).astype(np.int64)
        nfree = np.array([len(lc[4]) for lc in locs], np.int64)
        f = np.concatenate([lc[4] for lc in locs]).astype(np.int64) + np.repeat(3 * toff, nfree)
        a = tri.ravel()[f]
        b = tri[:, [1, 2, 0]].ravel()[f]
        # the edges without a neighbour in their tile: matched across the tiles' sides
        rev = _reverse_edges(a, b, nv)
        hit = rev >= 0
        nb[f[hit]] = f[rev[hit]] // 3
        nk[f[hit]] = f[rev[hit]] % 3
        ang = np.bincount(tri.T.ravel(), weights=part.ravel(), minlength=nv)
        self._set(V, tri, nb, nk, ang, a[~hit], b[~hit])
        return True

    def _set(self, V, tri, nb, nk, ang, free_a, free_b) -> None:
        """The mesh's arrays; corners: on the boundary of free space (an endpoint of an edge
        without neighbour, ``free_a`` -> ``free_b``) with a free angle ``ang`` > pi."""
        nv = len(V)
        boundary = np.zeros(nv, bool)
        boundary[free_a] = True
        boundary[free_b] = True
        corner = boundary & (ang > math.pi + 1e-9)
        self.nt = len(tri)
        self.V = V
        self.tri = tri
        self.X = V[:, 0].tolist()
        self.Y = V[:, 1].tolist()
        self.tv = tri.ravel().tolist()
        self.nb = nb.tolist()
        self.nk = nk.tolist()
        self.corner = corner.tolist()
        self.n_corners = int(corner.sum())

    # ---------------------------------------------------------------------------------
    def triangles_at(self, p) -> list[int]:
        """Triangles that contain the point p within the distance tolerance ``tol`` (boundary
        included), ascending ids.

        A triangle holds p when p is inside it or within ``tol`` of one of its sides: a DISTANCE
        tolerance. (An area tolerance, orient >= -tol x scale, accepted points eps / |edge|
        outside a side: 12 m beyond the 2 mm side of a sliver on the 10,000-building city's
        lowest zone, where the start's nodes would have had a root outside their triangle.)

        The first two calls on a mesh (one search: start and goal) test every triangle in numpy
        (``_scan``); from the third on a uniform grid of the triangles' boxes gives the
        candidates (``_build_grid``, built then: a mesh searched once pays no index, ~2.5 scans'
        CPU). Both end in the same exact test (``_holding``), so they return the same ids."""
        if self.nt == 0:
            return []
        x, y = float(p[0]), float(p[1])
        self._calls = getattr(self, "_calls", 0) + 1
        if self._calls <= 2 and getattr(self, "_cells", None) is None:
            return self._scan(x, y)
        if getattr(self, "_cells", None) is None:
            self._build_grid()
        gx0, gy0, h, nx, ny = self._grid
        fi = (x - gx0) / h
        fj = (y - gy0) / h
        if not (0.0 <= fi < nx and 0.0 <= fj < ny):
            return []
        c = int(fj) * nx + int(fi)
        cand = self._cell_tris[self._cells[c]:self._cells[c + 1]]
        return self._holding(cand, x, y)

    # margin of the triangles' boxes: more than tol (the test's reach) by far more than rounding
    def _box_margin(self) -> float:
        return 2.0 * self.tol

    def _scan(self, x: float, y: float) -> list[int]:
        """triangles_at without the index: every triangle's orient tests with an area margin
        3 tol x scale (a point within tol of a triangle has orient >= -tol |edge| on every side,
        and no edge is longer than 2 sqrt(2) scale), then ``_holding`` on those."""
        P = self.V[self.tri]
        eps = 3.0 * self.tol * self.scale
        near = np.ones(self.nt, bool)
        for k in range(3):
            a, b = P[:, k], P[:, (k + 1) % 3]
            near &= (b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (b[:, 1] - a[:, 1]) * (x - a[:, 0]) >= -eps
        return self._holding(np.nonzero(near)[0], x, y)

    def _holding(self, cand: np.ndarray, x: float, y: float) -> list[int]:
        """The candidates (ascending triangle ids) within tol of (x, y): inside (the triangles
        are counter-clockwise: every side's orient >= 0) or within tol of a side segment."""
        if len(cand) == 0:
            return []
        P = self.V[self.tri[cand]]
        inside = np.ones(len(cand), bool)
        d2 = np.full(len(cand), np.inf)
        for k in range(3):
            a, b = P[:, k], P[:, (k + 1) % 3]
            ex, ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
            wx, wy = x - a[:, 0], y - a[:, 1]
            inside &= ex * wy - ey * wx >= 0.0
            t = np.clip((wx * ex + wy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
            d2 = np.minimum(d2, (wx - t * ex) ** 2 + (wy - t * ey) ** 2)
        return cand[inside | (d2 <= self.tol * self.tol)].tolist()

    #: grid cells' triangle entries at most per triangle (the cell side doubles until it holds)
    GRID_ENTRIES_PER_TRIANGLE = 3

    @property
    def index_nbytes_max(self) -> int:
        """Upper bound of the bytes the grid index takes once built (int32 entries: at most
        GRID_ENTRIES_PER_TRIANGLE per triangle, and at most one cell per triangle + 1)."""
        return 4 * (self.GRID_ENTRIES_PER_TRIANGLE + 1) * self.nt + 64

    def _build_grid(self) -> None:
        """Uniform grid over the triangles' boxes (grown by ``_box_margin``), CSR: cell c holds
        triangle ids ``_cell_tris[_cells[c]:_cells[c + 1]]``, ascending. A point's cell then
        lists every triangle whose grown box holds it (flooring is monotone, so a box's cell
        range and a point's cell are computed alike), ~2 a cell."""
        m = self._box_margin()
        X, Y = self.V[:, 0][self.tri], self.V[:, 1][self.tri]
        x0 = np.minimum(np.minimum(X[:, 0], X[:, 1]), X[:, 2]) - m
        x1 = np.maximum(np.maximum(X[:, 0], X[:, 1]), X[:, 2]) + m
        y0 = np.minimum(np.minimum(Y[:, 0], Y[:, 1]), Y[:, 2]) - m
        y1 = np.maximum(np.maximum(Y[:, 0], Y[:, 1]), Y[:, 2]) + m
        gx0, gy0 = float(x0.min()), float(y0.min())
        wx, wy = max(float(x1.max()) - gx0, m), max(float(y1.max()) - gy0, m)
        nt = self.nt
        h = max(math.sqrt(wx * wy / nt), m)     # about one cell per triangle to start
        while True:
            nx, ny = max(1, math.ceil(wx / h)), max(1, math.ceil(wy / h))
            i0 = np.minimum(((x0 - gx0) / h).astype(np.int64), nx - 1)
            i1 = np.minimum(((x1 - gx0) / h).astype(np.int64), nx - 1)
            j0 = np.minimum(((y0 - gy0) / h).astype(np.int64), ny - 1)
            j1 = np.minimum(((y1 - gy0) / h).astype(np.int64), ny - 1)
            sx = i1 - i0 + 1
            cnt = sx * (j1 - j0 + 1)
            total = int(cnt.sum())
            if (total <= self.GRID_ENTRIES_PER_TRIANGLE * nt and nx * ny <= nt) or (nx == 1 and ny == 1):
                break
            h *= 2.0
        ncell = nx * ny
        base = (j0 * nx + i0).astype(np.int32)
        if total == nt:                      # every box in one cell (most of them usually)
            cell = base
        else:
            k = np.arange(total, dtype=np.int32) - np.repeat((np.cumsum(cnt) - cnt).astype(np.int32), cnt)
            sxr = np.repeat(sx.astype(np.int32), cnt)
            cell = np.repeat(base, cnt) + (k // sxr) * nx + k % sxr
        # a stable sort keeps the ids ascending within a cell; numpy's stable sort of 16-bit keys
        # is a radix sort (10x faster than of 32-bit ones): least significant half first
        order = np.argsort((cell & 0xFFFF).astype(np.uint16), kind="stable")
        if ncell > 0x10000:
            order = order[np.argsort((cell[order] >> 16).astype(np.uint16), kind="stable")]
        if total == nt:
            self._cell_tris = order.astype(np.int32)
        else:
            self._cell_tris = np.repeat(np.arange(nt, dtype=np.int32), cnt)[order]
        starts = np.zeros(ncell + 1, np.int32)
        np.cumsum(np.bincount(cell, minlength=ncell), out=starts[1:])
        self._cells = starts
        # the cell of a point outside [0, nx) x [0, ny) holds no triangle's box: x beyond
        # gx0 + nx h lies beyond every box (boxes end before gx0 + wx <= gx0 + nx h)
        self._grid = (gx0, gy0, h, nx, ny)

    @property
    def index_nbytes(self) -> int:
        """Bytes of the grid index (0 until built)."""
        c = getattr(self, "_cells", None)
        return 0 if c is None else int(c.nbytes + self._cell_tris.nbytes)


class MeshTiles:
    """A fixed square tiling of one flight area whose tiles' triangulations are kept (issue 20).

    The certified round offset meshes the free space many times over in one plan: each zone's
    lower scenes (the coarse inscribed offsets, then refined near the route) and every zone again
    with a subset of the obstacles. Most tiles hold the same obstacles from one mesh to the next
    (the refined ones lie along the route; a higher zone drops the buildings of one height), and
    a tile's triangles depend only on its box, the flight area and the obstacles meeting the box.
    So the tiles here are fixed by the flight area (``k`` x ``k``, about ``per_tile`` of
    ``n_obstacles`` each, not by the mesh's region), a mesh is made of the tiles meeting its
    region (``NavMesh(..., tiles=)``), and a tile's triangles are kept under the exact bytes
    (WKB) of the obstacles meeting it, in a canonical order (sorted by those bytes, so the union
    they go through is the same whatever order the caller passes them in): a kept tile is what
    building it again gives, bit for bit (``tests/zones/test_mesh_tiles.py``). The store keeps
    at most ``max_triangles`` triangles (least recently used dropped first)."""

    def __init__(self, area, n_obstacles: int, *, per_tile: float = 10, max_triangles: int = 1_500_000):
        from collections import OrderedDict

        self.area = area
        x0, y0, x1, y1 = area.bounds
        k = int(min(_MAX_TILES_PER_SIDE, max(1, math.ceil(math.sqrt(max(n_obstacles, 1) / per_tile)))))
        xs = np.linspace(x0, x1, k + 1)
        ys = np.linspace(y0, y1, k + 1)
        xs[-1], ys[-1] = x1, y1   # (tile sides at the exact same coordinates for both neighbours)
        ii, jj = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
        self.k = k
        self.rect = np.column_stack([xs[ii.ravel()], ys[jj.ravel()], xs[ii.ravel() + 1], ys[jj.ravel() + 1]])
        self.boxes = shapely.box(*self.rect.T)
        pieces = shapely.intersection(area, self.boxes) if k > 1 else np.array([area], dtype=object)
        self.pieces = np.array([_polygonal(q) for q in pieces], dtype=object)
        self.live = np.nonzero(~shapely.is_empty(self.pieces))[0]
        self.store: OrderedDict = OrderedDict()
        self.max_triangles = int(max_triangles)
        self.n_triangles = 0
        self.hits = self.misses = 0
        self.stitched = self.rebuilt = 0   # meshes stitched from the tiles' kept topology / built whole

    def rings(self, polys: np.ndarray, region) -> list[np.ndarray]:
        """Triangle corners (t, 3, 2) of each tile meeting ``region`` (in tile order): the tile's
        piece of the flight area minus the ``polys`` meeting its box."""
        return [np.column_stack([e[0].real, e[0].imag])[e[1]].reshape(-1, 3, 2) for e in self.tiles(polys, region)]

    def local(self, entries: list, tol: float) -> list[tuple]:
        """Each kept tile's own topology for ``NavMesh._stitch`` at the distance tolerance tol
        (computed once, for the tiles without it in one pass, and kept with the tile while tol
        stays the same): (triangles (t, 3) as indices into its unique points, degenerate ones
        dropped, counter-clockwise; neighbour and its edge index across each edge inside the
        tile, (3 t,), -1 without; the corner angles, (3, t) (row k: corner k); the edges without a
        neighbour in the tile, flat indices 3 i + k; the points within 2 tol of the tile's sides
        (the only ones another tile's point can lie within tol of); whether two of its points
        lie within tol of each other; the degenerate triangles dropped, (d, 3); which triangles
        were turned counter-clockwise, (t,))."""
        todo = [e for e in entries if e[3] is None or e[3][0] != tol]
        if todo:
            nK = np.array([len(e[0]) for e in todo], np.int64)
            nC = np.array([len(e[1]) // 3 for e in todo], np.int64)
            koff = np.cumsum(nK) - nK
            keys = np.concatenate([e[0] for e in todo])
            V = np.column_stack([keys.real, keys.imag])
            # the tiles' points apart (each tile its own indices): only in-tile neighbours
            inv = np.concatenate([e[1] for e in todo]).astype(np.int64) + np.repeat(koff, 3 * nC)
            tri, nb, nk, part, hit, ok, neg = _topology(V, inv, tol)
            tile_of_tri = np.repeat(np.arange(len(todo)), nC)
            nT = np.bincount(tile_of_tri[ok], minlength=len(todo))
            tend = np.cumsum(nT)
            tbeg = tend - nT
            tile_of_pt = np.repeat(np.arange(len(todo)), nK)
            r = self.rect[[e[2] for e in todo]][tile_of_pt]
            m = 2.0 * tol
            near = ((V[:, 0] - r[:, 0] <= m) | (r[:, 2] - V[:, 0] <= m)
                    | (V[:, 1] - r[:, 1] <= m) | (r[:, 3] - V[:, 1] <= m))
            bend = np.cumsum(np.bincount(tile_of_pt[near], minlength=len(todo)))
            bidx = np.nonzero(near)[0]
            own = _own_pairs(V, tile_of_pt, tol, len(todo))
            drop = inv.reshape(-1, 3)[~ok]
            dtile = tile_of_tri[~ok]
            # every tile's arrays in its own indices at once, then cut per tile (copies: a kept
            # tile holds only its own)
            kt = tile_of_tri[ok]
            ltri = (tri - koff[kt][:, None]).astype(np.int32)
            lnb = np.where(nb >= 0, nb - np.repeat(tbeg[kt], 3), -1).astype(np.int32)
            lnk = nk.astype(np.int8)
            P = np.stack(part)
            fidx = np.nonzero(~hit)[0]
            fcut = np.searchsorted(fidx, 3 * np.concatenate([tbeg, tend[-1:]])).tolist()
            fl = (fidx - 3 * np.repeat(tbeg, np.diff(fcut))).astype(np.int32)
            lb = (bidx - koff[tile_of_pt[bidx]]).astype(np.int32)
            bcut = [0] + bend.tolist()
            ldrop = (drop - koff[dtile][:, None]).astype(np.int32)
            dcut = np.searchsorted(dtile, np.arange(len(todo) + 1)).tolist()
            tb, te = tbeg.tolist(), tend.tolist()
            for n, e in enumerate(todo):
                t0, t1 = tb[n], te[n]
                out = (ltri[t0:t1].copy(), lnb[3 * t0:3 * t1].copy(), lnk[3 * t0:3 * t1].copy(),
                       P[:, t0:t1].copy(), fl[fcut[n]:fcut[n + 1]].copy(), lb[bcut[n]:bcut[n + 1]].copy(),
                       bool(own[n]), ldrop[dcut[n]:dcut[n + 1]].copy(), neg[t0:t1].copy())
                e[3] = (tol, out)
        return [e[3][1] for e in entries]

    def tiles(self, polys: np.ndarray, region) -> list[tuple]:
        """``rings`` as kept: each tile's unique points (``_unique_points``: sorted complex keys)
        and its triangles' corners as int32 indices into them, (3 t,) (about 22 bytes a
        triangle, a third of the corners' coordinates). The tiles not kept are cut and
        triangulated in one vectorised pass (``_cut_pieces``, ``_triangle_rings``,
        ``_tile_points``: the same GEOS operations on the same inputs as one by one)."""
        live = self.live
        if region is not self.area:
            live = live[shapely.intersects(self.boxes[live], region)]
        if len(polys):
            bi, oi = shapely.STRtree(polys).query(self.boxes[live], predicate="intersects")
            used = np.unique(oi)
            wkb_used = shapely.to_wkb(polys[used])
            # each tile's obstacles in the order of their WKB bytes (a stable sort by the bytes'
            # rank among the used ones, then by tile: ties keep the query's order, as sorted())
            rank = np.empty(len(polys), np.int64)
            rank[used] = np.argsort(np.argsort(wkb_used, kind="stable"), kind="stable")
            o = np.lexsort((rank[oi], bi))
            bi, oi = bi[o], oi[o]
            wkb = np.empty(len(polys), dtype=object)
            wkb[used] = wkb_used
            wl = wkb[oi].tolist()
        else:
            bi = oi = np.zeros(0, np.int64)
            wl = []
        first = np.searchsorted(bi, np.arange(len(live) + 1)).tolist()
        out: list = [None] * len(live)
        todo, keys = [], []
        store_get = self.store.get
        move = self.store.move_to_end
        for n, t in enumerate(live.tolist()):
            key = (t, tuple(wl[first[n]:first[n + 1]]))
            ring = store_get(key)
            if ring is not None:
                move(key)
                out[n] = ring
            else:
                todo.append((n, t, oi[first[n]:first[n + 1]]))
                keys.append(key)
        self.hits += len(live) - len(todo)
        self.misses += len(todo)
        if todo:
            parts = self._cut_pieces(polys, todo)
            full = ~shapely.is_empty(parts)
            made = _triangle_rings(parts[full])
            rings = [np.zeros((0, 3, 2))] * len(todo)
            for j, r in zip(np.nonzero(full)[0].tolist(), made):
                rings[j] = r
            for (n, t, idx), key, (ukeys, uinv), ring in zip(todo, keys, _tile_points(rings), rings):
                entry = [ukeys, uinv, t, None]   # (the last: ``local``)
                out[n] = entry
                self.store[key] = entry
                self.n_triangles += len(ring)
            while self.n_triangles > self.max_triangles and len(self.store) > 1:
                _, old = self.store.popitem(last=False)
                self.n_triangles -= len(old[1]) // 3
        return out

    def _cut_pieces(self, polys: np.ndarray, todo: list) -> np.ndarray:
        """Each tile's piece of the flight area minus the union of its obstacles clipped to its
        box (``todo``: (n, tile, obstacle indices) each), in one vectorised pass: clip_by_rect,
        a collection per tile, GEOS's disjoint-subset union of each and the difference, the
        same operations on the same inputs as ``_polygonal(piece.difference(_union(local)))``
        tile by tile."""
        tl = np.array([t for _, t, _ in todo], np.int64)
        cnt = np.array([len(idx) for _, _, idx in todo], np.int64)
        parts = self.pieces[tl].copy()
        has = np.nonzero(cnt)[0]
        if len(has):
            flat = np.concatenate([todo[j][2] for j in has.tolist()])
            grp = np.repeat(np.arange(len(has)), cnt[has])
            r = self.rect[tl[has]][grp]
            local = shapely.lib.clip_by_rect(polys[flat], r[:, 0], r[:, 1], r[:, 2], r[:, 3])
            union = shapely.lib.disjoint_subset_union(shapely.geometrycollections(local, indices=grp))
            cut = shapely.difference(parts[has], union)
            odd = np.nonzero(~np.isin(shapely.get_type_id(cut), (3, 6)) & ~shapely.is_empty(cut))[0]
            for j in odd.tolist():
                cut[j] = _polygonal(cut[j])
            parts[has] = cut
        return parts


def _own_pairs(V: np.ndarray, tile: np.ndarray, tol: float, n_tiles: int) -> np.ndarray:
    """Which tiles hold two points within tol of each other (Euclidean, as cKDTree's
    query_pairs), of the points V (p, 2) of tiles ``tile`` (p,), each tile's sorted by x then y.
    Two points of a tile within tol whose x are equal lie next to each other in that order; so
    unless two neighbours' x differ by at most tol without being equal (then the tree decides),
    neighbours with equal x whose squared y difference is at most tol^2 are the pairs."""
    own = np.zeros(n_tiles, bool)
    if len(V) < 2:
        return own
    same = tile[1:] == tile[:-1]
    dx = V[1:, 0] - V[:-1, 0]
    if (same & (dx > 0.0) & (dx <= tol)).any():
        pairs = cKDTree(V).query_pairs(tol, output_type="ndarray")
        if len(pairs):
            inside = tile[pairs[:, 0]] == tile[pairs[:, 1]]
            own[tile[pairs[inside, 0]]] = True
        return own
    dy = V[1:, 1] - V[:-1, 1]
    close = same & (dx == 0.0) & (dy * dy <= tol * tol)
    own[tile[1:][close]] = True
    return own


def _tile_points(rings: list[np.ndarray]) -> list[tuple]:
    """``_unique_points`` of each of several tiles' triangle corners (t_i, 3, 2), in one sort:
    (sorted unique complex keys, each corner's int32 index into them) per tile, the keys and
    indices np.unique gives tile by tile."""
    n = np.array([3 * len(r) for r in rings], np.int64)
    if not n.sum():
        return [(np.zeros(0, np.complex128), np.zeros(0, np.int32)) for _ in rings]
    flat = np.ascontiguousarray(np.concatenate([r.reshape(-1, 2) for r in rings]))
    keys = flat.view(np.complex128).ravel()
    tile = np.repeat(np.arange(len(rings)), n)
    # sorted by key (complex: real, then imaginary part), then stably by tile (a radix sort of
    # 16-bit tile numbers): by tile, and by key within each tile
    order = np.argsort(keys, kind="stable")
    order = order[np.argsort(tile[order].astype(np.int16 if len(rings) < 32768 else np.int64), kind="stable")]
    sk, st = keys[order], tile[order]
    new = np.ones(len(sk), bool)
    new[1:] = (sk[1:] != sk[:-1]) | (st[1:] != st[:-1])
    rank = np.cumsum(new) - 1
    uk = sk[new]
    ubeg = np.searchsorted(st[new], np.arange(len(rings) + 1))
    inv = np.empty(len(sk), np.int64)
    inv[order] = rank
    inv -= ubeg[tile]
    inv = inv.astype(np.int32)
    cbeg = np.concatenate([[0], np.cumsum(n)])
    ub, cb = ubeg.tolist(), cbeg.tolist()
    return [(uk[ub[i]:ub[i + 1]], inv[cb[i]:cb[i + 1]]) for i in range(len(rings))]


def _hval(rx, ry, ax, ay, bx, by, gx, gy):
    """Shortest distance from r through the interval [a, b] to the goal g (the goal reflected
    across the interval's line when it lies on the root's side). The search inlines the same
    arithmetic (``shortest_path_navmesh``); this one serves its start nodes."""
    hypot = math.hypot
    hdx, hdy = bx - ax, by - ay
    hwx, hwy = gx, gy
    hs = hdx * (gy - ay) - hdy * (gx - ax)
    if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
        hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
        hwx, hwy = gx + hs * hdy, gy - hs * hdx
    hux, huy = hwx - rx, hwy - ry
    if (hux * (ay - ry) - huy * (ax - rx)) * (hux * (by - ry) - huy * (bx - rx)) <= 0.0:
        h = hypot(hux, huy)
    else:
        h = hypot(ax - rx, ay - ry) + hypot(hwx - ax, hwy - ay)
        hs = hypot(bx - rx, by - ry) + hypot(hwx - bx, hwy - by)
        if hs < h:
            h = hs
    return h


def _side(s, ux, uy, tol2):
    """+1 / -1 when the point whose orientation against the ray of direction (ux, uy) is s
    lies left / right of the ray by more than the distance tolerance (tol2 = its square), else 0."""
    if s * s <= tol2 * (ux * ux + uy * uy):
        return 0
    return 1 if s > 0.0 else -1


def shortest_path_navmesh(start, goal, mesh: NavMesh, *, max_expansions: int = 5_000_000,
                          bound_m: float | None = None, root_h=None, start_h: float = 0.0,
                          labels: dict | None = None) -> PlanarPath | None:
    """Exact Euclidean shortest path from start to goal in the mesh's free space, or None.

    ``bound_m``: a length no shorter than the shortest path (a feasible route's, or more): nodes
    whose f exceeds it are not pushed (f is a lower bound of every path through the node), and
    None means no path of at most that length.

    ``root_h``: per mesh vertex, a lower bound of its distance to the goal in this free space
    (``DistanceLowerBound.for_mesh``), ``start_h`` the start's: a node's f is then
    g + max(distance through its interval to the goal, root_h[root]) -- still a lower bound of
    every path through it, so the first goal node off the heap is still the shortest path (the
    search reopens a corner reached again shorter), but nodes whose root is far off every short
    route are never expanded.

    ``labels``: a dict filled with what the search proved (``DistanceLowerBound``): every node
    expanded (``nodes``, (n, 8): triangle, root x, y, interval ends a x, y, b x, y, g), the
    length found (``length_m``, None when there is no path), whether ``root_h`` guided it and
    whether it stopped at ``max_expansions`` without a path (``capped``: then None proves nothing).

    The inner loop is written out by hand (the distance through an interval, the corner turns
    and the bounded push inlined, every name a local): it runs ~10^5-10^6 times per search and
    Python pays for each call, closure cell and attribute lookup; the arithmetic is exactly that
    of ``_hval`` and ``_side``."""
    sx, sy = float(start[0]), float(start[1])
    gx, gy = float(goal[0]), float(goal[1])
    st_tris = mesh.triangles_at((sx, sy))
    goal_tris = set(mesh.triangles_at((gx, gy)))
    stats = {"triangles": int(mesh.nt), "corners": mesh.n_corners,
             "expansions": 0, "pushed": 0}
    if not st_tris or not goal_tris:
        return None
    X, Y, TV, NB, NK, CORNER = mesh.X, mesh.Y, mesh.tv, mesh.nb, mesh.nk, mesh.corner
    # (Python floats: numpy scalars from list(array) make every comparison and sum with them slow)
    RH = None if root_h is None else np.asarray(root_h, dtype=float).tolist()
    # the expanded nodes, 8 doubles each, packed into bytes (3x cheaper than array.extend)
    REC = None if labels is None else bytearray()
    rec = _REC8.pack
    start_h = float(start_h)
    # (a list: its subscript is specialised by the interpreter, a bytearray's is not)
    GOAL = [False] * mesh.nt
    for t in goal_tris:
        GOAL[t] = True
    NEXT, PREV = (1, 2, 0), (2, 0, 1)
    tol = mesh.tol
    tol2 = tol * tol
    # Orientation tests orient(r, e, o) = |e - r| x (distance of o from the line r -> e) are
    # decided with a DISTANCE tolerance tol: |orient| <= tol |e - r|. An area tolerance
    # (tol x scale) let a root one short chord (0.1 m) from e call every vertex within
    # tol x scale / 0.1 m (centimetres) of its ray "on it": the cone then missed or crossed arc
    # vertices and the search lost routes round dense arcs (issue 20).
    hypot = math.hypot
    heap: list = []
    heappush = heapq.heappush
    pop = heapq.heappop
    pushpop = heapq.heappushpop
    bounded = bound_m is not None
    # nodes with f above lim are not pushed (inf: every node is); sq numbers the nodes made
    # (pushed or not), the heap's tie-break
    lim = float(bound_m) * (1.0 + 1e-9) + tol if bounded else math.inf
    best: dict[int, float] = {}
    pred: dict[int, int] = {}
    best_get = best.get
    sq = 0

    # start: the three edges of every triangle holding it
    if goal_tris.intersection(st_tris):
        d = hypot(gx - sx, gy - sy)
        if d <= lim:
            heappush(heap, (d, sq, d, -1, sx, sy, gx, gy, gx, gy, -1, 0))
        sq += 1
    for t in st_tris:
        for k in range(3):
            vp, vq = TV[3 * t + k], TV[3 * t + (k + 1) % 3]
            n = NB[3 * t + k]
            if n < 0:
                continue
            px, py, qx, qy = X[vp], Y[vp], X[vq], Y[vq]
            if _side((qx - px) * (sy - py) - (qy - py) * (sx - px), qx - px, qy - py, tol2) <= 0:
                continue  # start on this edge: the neighbour holds the start too
            # in the neighbour the edge runs q -> p: q is the left end seen from the start
            h = _hval(sx, sy, qx, qy, px, py, gx, gy)
            f = h if h > start_h else start_h
            if f <= lim:
                heappush(heap, (f, sq, 0.0, -1, sx, sy, qx, qy, px, py, n, NK[3 * t + k]))
            sq += 1
    expansions = 0
    found = None
    # the last successor an expansion made, not pushed yet: the next node is then
    # heappushpop(heap, carry), which returns it at once when it is the least (no heap work),
    # and pops exactly what a push and a pop would (the keys (f, sq) are all distinct)
    carry = None
    while expansions < max_expansions:
        if carry is None:
            if not heap:
                break
            node = pop(heap)
        else:
            node = pushpop(heap, carry)
            carry = None
        f, _, g, root, rx, ry, ax, ay, bx, by, t, k = node
        if root >= 0 and g > best[root] + tol:
            continue  # a better way to this root was found after the node was pushed
        if t < 0:
            found = node
            break
        Hr = 0.0 if RH is None else RH[root] if root >= 0 else start_h
        # a chain's next node is dropped when its f exceeds lim (below); when the path through
        # its interval's left end is shorter than room, its f cannot, whatever the rounding
        room = lim - tol - g
        if Hr > room:
            room = -1.0
        # ... nor when its left end a lies within (room - |g - r| - tol) / 2 of r: |a - r| +
        # |g - a| <= 2 |a - r| + |g - r| (the triangle inequality; tol >> the rounding), so
        # the exact test is skipped while |a - r|^2 <= near2 (it decides the same)
        near2 = math.inf
        if bounded:
            near2 = room - hypot(gx - rx, gy - ry) - tol
            near2 = 0.25 * near2 * near2 if near2 > 0.0 else -1.0
        b3 = 3 * t
        eq, eo = b3 + NEXT[k], b3 + PREV[k]
        vp, vq = TV[b3 + k], TV[eq]
        px = X[vp]
        py = Y[vp]
        qx = X[vq]
        qy = Y[vq]
        # |a - r|^2 and |b - r|^2: the root on an interval end when within tol, and the
        # scale of the orientation tests against the rays r -> a and r -> b
        uxa, uya = ax - rx, ay - ry
        d2a = uxa * uxa + uya * uya
        uxb, uyb = bx - rx, by - ry
        d2b = uxb * uxb + uyb * uyb
        # Intermediate pruning (as in Polyanya): a node whose only successor is one
        # observable interval (no corner turned, no fork) is expanded at once instead of being
        # pushed and popped; f never decreases along a successor, so expanding it early changes
        # no result, only saves the heap (in a street the cone crosses many thin triangles).
        # Along such a chain the next triangle shares the crossed edge: two of its corners (and
        # their coordinates) are carried over, only the third is looked up.
        while True:
            expansions += 1
            if REC is not None:
                REC += rec(t, rx, ry, ax, ay, bx, by, g)
            vo = TV[eo]
            ox = X[vo]
            oy = Y[vo]
            orx = ox - rx
            ory = oy - ry
            if GOAL[t]:
                if ((d2a <= tol2 or _side((ax - rx) * (gy - ry) - (ay - ry) * (gx - rx), ax - rx, ay - ry, tol2) <= 0)
                        and (d2b <= tol2 or _side((bx - rx) * (gy - ry) - (by - ry) * (gx - rx), bx - rx, by - ry, tol2) >= 0)):
                    d = g + hypot(gx - rx, gy - ry)
                    if d <= lim:
                        heappush(heap, (d, sq, g, root, rx, ry, gx, gy, gx, gy, -1, 0))
                    sq += 1
            # where the cone's rays r -> a (left) and r -> b (right) meet the far boundary
            # q -> o -> p: sa / sb = 0 on edge q-o, 1 at o, 2 on edge o-p, by the side of o from
            # the ray (``_side``); turn_p / turn_q: the cone's end runs along the edge to the
            # corner p / q (a is p and o is not right of r -> a; b is q and o not left of r -> b)
            if d2a <= tol2:
                sa, Ax, Ay = 2, px, py
                turn_p = False
            else:
                s_l = uxa * ory - uya * orx
                if s_l * s_l <= tol2 * d2a:
                    sa, Ax, Ay = 1, ox, oy
                    if CORNER[vp]:
                        dx, dy = ax - px, ay - py
                        turn_p = dx * dx + dy * dy <= tol2
                    else:
                        turn_p = False
                elif s_l > 0.0:
                    c = uxa * (qy - ry) - uya * (qx - rx)
                    u = c / (c - s_l)
                    # (with c <= 0 < s_l the rounded u lies in [0, 1] already: |c| <= |c - s_l|;
                    # alike below, so the clamp is only needed on the wrong side)
                    if c > 0.0:
                        u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
                    sa, Ax, Ay = 0, qx + u * (ox - qx), qy + u * (oy - qy)
                    if CORNER[vp]:
                        dx, dy = ax - px, ay - py
                        turn_p = dx * dx + dy * dy <= tol2
                    else:
                        turn_p = False
                else:
                    turn_p = False
                    dx, dy = ax - px, ay - py
                    if dx * dx + dy * dy <= tol2:
                        sa, Ax, Ay = 2, px, py
                    else:
                        c = uxa * (py - ry) - uya * (px - rx)
                        u = s_l / (s_l - c)
                        if c < 0.0:
                            u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
                        sa, Ax, Ay = 2, ox + u * (px - ox), oy + u * (py - oy)
            if d2b <= tol2:
                sb, Bx, By = 0, qx, qy
                turn_q = False
            else:
                s_r = uxb * ory - uyb * orx
                if s_r * s_r <= tol2 * d2b:
                    sb, Bx, By = 1, ox, oy
                    if CORNER[vq]:
                        dx, dy = bx - qx, by - qy
                        turn_q = dx * dx + dy * dy <= tol2
                    else:
                        turn_q = False
                elif s_r > 0.0:
                    turn_q = False
                    dx, dy = bx - qx, by - qy
                    if dx * dx + dy * dy <= tol2:
                        sb, Bx, By = 0, qx, qy
                    else:
                        c = uxb * (qy - ry) - uyb * (qx - rx)
                        u = c / (c - s_r)
                        if c > 0.0:
                            u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
                        sb, Bx, By = 0, qx + u * (ox - qx), qy + u * (oy - qy)
                else:
                    c = uxb * (py - ry) - uyb * (px - rx)
                    u = s_r / (s_r - c)
                    if c < 0.0:
                        u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
                    sb, Bx, By = 2, ox + u * (px - ox), oy + u * (py - oy)
                    if CORNER[vq]:
                        dx, dy = bx - qx, by - qy
                        turn_q = dx * dx + dy * dy <= tol2
                    else:
                        turn_q = False
            # observable successors (same root): at most one per far edge, on edge q -> o (has_r:
            # in the neighbour it runs o -> q, left end near o) and on edge o -> p (has_l: it
            # runs p -> o, left end near p)
            # (the neighbours nR across q -> o and nL across o -> p looked up only where needed)
            has_r = has_l = False
            if sb == 0:
                nR = NB[eq]
                if nR >= 0:
                    if sa == 0:
                        r_lx, r_ly = Ax, Ay
                    else:
                        r_lx, r_ly = ox, oy
                    dx, dy = r_lx - Bx, r_ly - By
                    has_r = dx * dx + dy * dy > tol2
            if sa == 2:
                nL = NB[eo]
                if nL >= 0:
                    if sb == 2:
                        l_ux, l_uy = Bx, By
                    else:
                        l_ux, l_uy = ox, oy
                    dx, dy = Ax - l_ux, Ay - l_uy
                    has_l = dx * dx + dy * dy > tol2
            # non-observable successors: round the corner p (left) or q (right), which becomes
            # a root unless a shorter way to it is known (root-level pruning; an equal one from
            # another parent turns again); its nodes: the goal if the corner's triangle holds
            # it, then the far edges' parts seen round the corner
            if turn_p:
                nR = NB[eq]
                nL = NB[eo]
                gc = g + hypot(px - rx, py - ry)
                old = best_get(vp)
                if old is None or not (gc > old + tol or (gc >= old - tol and pred[vp] == root)):
                    if old is None or gc < old:
                        best[vp] = gc
                        pred[vp] = root
                    if GOAL[t]:
                        d = gc + hypot(gx - px, gy - py)
                        if d <= lim:
                            heappush(heap, (d, sq, gc, vp, px, py, gx, gy, gx, gy, -1, 0))
                        sq += 1
                    hv = 0.0 if RH is None else RH[vp]
                    if sa == 0 and nR >= 0 and (Ax - ox) ** 2 + (Ay - oy) ** 2 > tol2:
                        hdx, hdy = Ax - ox, Ay - oy
                        hwx, hwy = gx, gy
                        hs = hdx * (gy - oy) - hdy * (gx - ox)
                        if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
                            hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
                            hwx, hwy = gx + hs * hdy, gy - hs * hdx
                        hux, huy = hwx - px, hwy - py
                        if (hux * (oy - py) - huy * (ox - px)) * (hux * (Ay - py) - huy * (Ax - px)) <= 0.0:
                            h = hypot(hux, huy)
                        else:
                            h = hypot(ox - px, oy - py) + hypot(hwx - ox, hwy - oy)
                            hs = hypot(Ax - px, Ay - py) + hypot(hwx - Ax, hwy - Ay)
                            if hs < h:
                                h = hs
                        f = gc + (h if h > hv else hv)
                        if f <= lim:
                            heappush(heap, (f, sq, gc, vp, px, py, ox, oy, Ax, Ay, nR, NK[eq]))
                        sq += 1
                    if nL >= 0:
                        hdx, hdy = ox - px, oy - py
                        hwx, hwy = gx, gy
                        hs = hdx * (gy - py) - hdy * (gx - px)
                        if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
                            hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
                            hwx, hwy = gx + hs * hdy, gy - hs * hdx
                        hux, huy = hwx - px, hwy - py
                        if (hux * (py - py) - huy * (px - px)) * (hux * (oy - py) - huy * (ox - px)) <= 0.0:
                            h = hypot(hux, huy)
                        else:
                            h = hypot(px - px, py - py) + hypot(hwx - px, hwy - py)
                            hs = hypot(ox - px, oy - py) + hypot(hwx - ox, hwy - oy)
                            if hs < h:
                                h = hs
                        f = gc + (h if h > hv else hv)
                        if f <= lim:
                            heappush(heap, (f, sq, gc, vp, px, py, px, py, ox, oy, nL, NK[eo]))
                        sq += 1
            if turn_q:
                nR = NB[eq]
                nL = NB[eo]
                gc = g + hypot(qx - rx, qy - ry)
                old = best_get(vq)
                if old is None or not (gc > old + tol or (gc >= old - tol and pred[vq] == root)):
                    if old is None or gc < old:
                        best[vq] = gc
                        pred[vq] = root
                    if GOAL[t]:
                        d = gc + hypot(gx - qx, gy - qy)
                        if d <= lim:
                            heappush(heap, (d, sq, gc, vq, qx, qy, gx, gy, gx, gy, -1, 0))
                        sq += 1
                    hv = 0.0 if RH is None else RH[vq]
                    if sb == 2 and nL >= 0 and (Bx - ox) ** 2 + (By - oy) ** 2 > tol2:
                        hdx, hdy = ox - Bx, oy - By
                        hwx, hwy = gx, gy
                        hs = hdx * (gy - By) - hdy * (gx - Bx)
                        if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
                            hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
                            hwx, hwy = gx + hs * hdy, gy - hs * hdx
                        hux, huy = hwx - qx, hwy - qy
                        if (hux * (By - qy) - huy * (Bx - qx)) * (hux * (oy - qy) - huy * (ox - qx)) <= 0.0:
                            h = hypot(hux, huy)
                        else:
                            h = hypot(Bx - qx, By - qy) + hypot(hwx - Bx, hwy - By)
                            hs = hypot(ox - qx, oy - qy) + hypot(hwx - ox, hwy - oy)
                            if hs < h:
                                h = hs
                        f = gc + (h if h > hv else hv)
                        if f <= lim:
                            heappush(heap, (f, sq, gc, vq, qx, qy, Bx, By, ox, oy, nL, NK[eo]))
                        sq += 1
                    if nR >= 0:
                        hdx, hdy = qx - ox, qy - oy
                        hwx, hwy = gx, gy
                        hs = hdx * (gy - oy) - hdy * (gx - ox)
                        if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
                            hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
                            hwx, hwy = gx + hs * hdy, gy - hs * hdx
                        hux, huy = hwx - qx, hwy - qy
                        if (hux * (oy - qy) - huy * (ox - qx)) * (hux * (qy - qy) - huy * (qx - qx)) <= 0.0:
                            h = hypot(hux, huy)
                        else:
                            h = hypot(ox - qx, oy - qy) + hypot(hwx - ox, hwy - oy)
                            hs = hypot(qx - qx, qy - qy) + hypot(hwx - qx, hwy - qy)
                            if hs < h:
                                h = hs
                        f = gc + (h if h > hv else hv)
                        if f <= lim:
                            heappush(heap, (f, sq, gc, vq, qx, qy, ox, oy, qx, qy, nR, NK[eq]))
                        sq += 1
            if turn_p or turn_q or (has_r and has_l) or expansions >= max_expansions:
                if has_r:
                    hdx, hdy = Bx - r_lx, By - r_ly
                    hwx, hwy = gx, gy
                    hs = hdx * (gy - r_ly) - hdy * (gx - r_lx)
                    if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
                        hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
                        hwx, hwy = gx + hs * hdy, gy - hs * hdx
                    hux, huy = hwx - rx, hwy - ry
                    if (hux * (r_ly - ry) - huy * (r_lx - rx)) * (hux * (By - ry) - huy * (Bx - rx)) <= 0.0:
                        h = hypot(hux, huy)
                    else:
                        h = hypot(r_lx - rx, r_ly - ry) + hypot(hwx - r_lx, hwy - r_ly)
                        hs = hypot(Bx - rx, By - ry) + hypot(hwx - Bx, hwy - By)
                        if hs < h:
                            h = hs
                    f = g + (h if h > Hr else Hr)
                    if f <= lim:
                        if has_l:
                            heappush(heap, (f, sq, g, root, rx, ry, r_lx, r_ly, Bx, By, nR, NK[eq]))
                        else:
                            carry = (f, sq, g, root, rx, ry, r_lx, r_ly, Bx, By, nR, NK[eq])
                    sq += 1
                if has_l:
                    hdx, hdy = l_ux - Ax, l_uy - Ay
                    hwx, hwy = gx, gy
                    hs = hdx * (gy - Ay) - hdy * (gx - Ax)
                    if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
                        hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
                        hwx, hwy = gx + hs * hdy, gy - hs * hdx
                    hux, huy = hwx - rx, hwy - ry
                    if (hux * (Ay - ry) - huy * (Ax - rx)) * (hux * (l_uy - ry) - huy * (l_ux - rx)) <= 0.0:
                        h = hypot(hux, huy)
                    else:
                        h = hypot(Ax - rx, Ay - ry) + hypot(hwx - Ax, hwy - Ay)
                        hs = hypot(l_ux - rx, l_uy - ry) + hypot(hwx - l_ux, hwy - l_uy)
                        if hs < h:
                            h = hs
                    f = g + (h if h > Hr else Hr)
                    if f <= lim:
                        carry = (f, sq, g, root, rx, ry, Ax, Ay, l_ux, l_uy, nL, NK[eo])
                    sq += 1
                break
            # the next triangle across q -> o (there it runs o -> q: p := o) or o -> p (there
            # p -> o: q := o)
            if has_r:
                ax = r_lx
                ay = r_ly
                bx = Bx
                by = By
                t = nR
                k = NK[eq]
                vp = vo
                px = ox
                py = oy
            elif has_l:
                ax = Ax
                ay = Ay
                bx = l_ux
                by = l_uy
                t = nL
                k = NK[eo]
                vq = vo
                qx = ox
                qy = oy
            else:
                break   # a dead end
            b3 = 3 * t
            eq, eo = b3 + NEXT[k], b3 + PREV[k]
            uxa, uya = ax - rx, ay - ry
            d2a = uxa * uxa + uya * uya
            uxb, uyb = bx - rx, by - ry
            d2b = uxb * uxb + uyb * uyb
            if d2a > near2 and hypot(uxa, uya) + hypot(gx - ax, gy - ay) > room:
                hdx, hdy = bx - ax, by - ay
                hwx, hwy = gx, gy
                hs = hdx * (gy - ay) - hdy * (gx - ax)
                if hs < 0.0:  # the goal is on the root's side: reflect it across the interval's line
                    hs = 2.0 * hs / (hdx * hdx + hdy * hdy)
                    hwx, hwy = gx + hs * hdy, gy - hs * hdx
                hux, huy = hwx - rx, hwy - ry
                if (hux * (ay - ry) - huy * (ax - rx)) * (hux * (by - ry) - huy * (bx - rx)) <= 0.0:
                    h = hypot(hux, huy)
                else:
                    h = hypot(ax - rx, ay - ry) + hypot(hwx - ax, hwy - ay)
                    hs = hypot(bx - rx, by - ry) + hypot(hwx - bx, hwy - by)
                    if hs < h:
                        h = hs
                if g + (Hr if Hr > h else h) > lim:
                    break   # (what the push would have dropped)
    stats.update(expansions=expansions, pushed=sq, roots=len(best))
    if labels is not None:
        labels.update(nodes=np.frombuffer(REC, float).reshape(-1, 8) if REC else np.zeros((0, 8)),
                      length_m=None if found is None else float(found[0]), guided=RH is not None,
                      capped=found is None and expansions >= max_expansions)
    if found is None:
        return None
    pts = [(gx, gy)]
    r = found[3]
    seen = set()
    while r >= 0 and r not in seen:
        seen.add(r)
        pts.append((X[r], Y[r]))
        r = pred[r]
    pts.append((sx, sy))
    xy = np.array(pts[::-1])
    stats["optimal"] = True
    return PlanarPath(xy, engine="navmesh", stats=stats)


class DistanceLowerBound:
    """Lower (and upper) bounds of the distance from a point s, in any free space F' inside the
    free space F of a finished search from s to t (``shortest_path_navmesh(s, t, mesh,
    labels=...)``, length L): obstacles only grown, the area only cut, so d_F'(s, v) >= d_F(s, v).

    What the search proves, for any point v of F. The shortest path from s to v enters v's
    triangle through an interval I seen from its last bend r (a Polyanya node (r, I); the search
    is complete). Every expanded node's g(r) + |r v|, when its triangle and cone hold v, is the
    length of a path of F to v: their least, D(v), is an UPPER bound of d_F(s, v) (``upper``,
    inf where no expanded cone holds v), and it is d_F(s, v) itself when that node was expanded.

    * Plain search (no ``root_h``): f(r, I) <= g(r) + |r p| + |p t| <= d(s, v) + |v t| (p where
      r -> v crosses I; f's heuristic never decreases along a successor). If f < L the node was
      expanded before the goal, so d(s, v) = D(v); else d(s, v) >= L - |v t|.
    * Guided search (``root_h`` from a ``guide``: lower bounds b(r) <= d_G(r, t) of a free space
      G containing F, i.e. the guide's anchor is t): f(r, I) = g(r) + max(h(r, I), b(r)), and
      b(r) <= d_G(r, t) <= d_G(r, v) + d_G(v, t) <= d_F(r, v) + U(v) for any upper bound U(v)
      of d_G(v, t) (F inside G, so paths of F are paths of G; r sees v). So
      f <= d(s, v) + max(|v t|, U(v)) for every node on the shortest path to v (with its least
      g, the one the search keeps open until it is expanded), and either that node was expanded
      (d(s, v) = D(v)) or d(s, v) >= L - max(|v t|, U(v)). U is the guide's ``upper_at``: its
      own search's path lengths. A node pruned by b alone therefore still proves a bound where
      the guide's search reached v, and nothing more than |v s| where it did not (U = inf).

    Either way d(s, v) >= min(D(v), L - max(|v t|, U(v))) (U = 0 for a plain search), and always
    >= |v s|. That is evaluated at every vertex of F's mesh (the cone test inclusive, with a
    tolerance: a vertex wrongly counted in only lowers D); a point v that is no vertex of it (a
    vertex of an obstacle refined since) gets bound(u) - |u v| from vertices u of F within
    ``reach_m`` that it sees in F (the segment crosses no obstacle of F and stays in its area).
    The bounds are lowered, and the upper bounds raised, by 1e-7 of L plus 1 um (rounding).

    ``for_mesh(mesh)`` gives them per vertex of another mesh, as ``shortest_path_navmesh``'s
    ``root_h`` for a search from t' to s (the goal s); ``length_m`` - ``slack`` its ``start_h``
    when t' = t (d(s, t) = L)."""

    def __init__(self, mesh: NavMesh, labels: dict, s, t, obstacles, area, *, reach_m: float,
                 neighbours: int = 2, guide: "DistanceLowerBound | None" = None):
        if labels.get("length_m") is None:
            raise ValueError("a lower bound needs a finished search")
        if labels.get("guided") and guide is None:
            raise ValueError("the bounds of a guided search need its guide (the upper bounds of its distances)")
        self.s = np.asarray(s, float)
        self.t = np.asarray(t, float)
        if labels.get("guided") and not np.allclose(guide.s, self.t, rtol=0.0, atol=mesh.tol):
            raise ValueError("the guide of a search from s to t bounds the distance from t")
        L = float(labels["length_m"])
        self.length_m = L
        self.slack = 1e-7 * L + 1e-6
        V = mesh.V
        nodes = labels["nodes"]
        D = np.full(len(V), np.inf)
        if len(nodes):
            tri = nodes[:, 0].astype(np.int64)
            # (contiguous columns: the same arithmetic as on the (n, 2) slices, a fifth faster)
            rx, ry, g = nodes[:, 1].copy(), nodes[:, 2].copy(), nodes[:, 7]
            eax, eay = nodes[:, 3] - rx, nodes[:, 4] - ry
            ebx, eby = nodes[:, 5] - rx, nodes[:, 6] - ry
            la, lb = np.hypot(eax, eay), np.hypot(ebx, eby)
            tol = 1e-7 * max(1.0, mesh.scale)
            ta, tb = tol * la, -tol * lb
            a_end, b_end = la <= tol, lb <= tol
            X, Y = V[:, 0].copy(), V[:, 1].copy()
            cand = []
            for k in range(3):
                u = mesh.tri[tri, k]
                wx, wy = X[u] - rx, Y[u] - ry
                # inside the cone: right of (or on) r -> a and left of (or on) r -> b; a root on
                # an interval end sees the whole triangle
                inside = (a_end | ((eax * wy - eay * wx) <= ta)) & (b_end | ((ebx * wy - eby * wx) >= tb))
                cand.append((u[inside], g[inside] + np.hypot(wx[inside], wy[inside])))
            # the least per vertex (numpy >= 2's ufunc.at: 50x a sort and reduceat here, the same minima)
            for uk, vk in cand:
                np.minimum.at(D, uk, vk)
        # upper bounds: the path lengths (a vertex counted in by the cone's tolerance is seen
        # within it: its path is longer than D by far less than the slack)
        self.U = D + self.slack
        far = np.hypot(*(V - self.t).T)
        if labels.get("guided"):
            # (only where L - |v t| exceeds |v s|: elsewhere the bound is |v s| whatever U is)
            need = np.nonzero(L - far > np.hypot(*(V - self.s).T))[0]
            far[need] = np.maximum(far[need], guide.upper_at(V[need]))
        D = np.minimum(D, L - far)
        self.D = np.maximum(D, np.hypot(*(V - self.s).T)) - self.slack
        self.guided = bool(labels.get("guided"))
        #: the nodes the search expanded
        self.expansions = len(nodes)
        self.tri = mesh.tri
        self._vertex_tris = None
        self.xy = V
        self.tree = cKDTree(V) if len(V) else None
        self._keys = self._order = None   # (V's coordinates as sorted complex keys, ``_near``)
        self.obstacles = np.asarray([q for q in obstacles if q is not None and not q.is_empty], dtype=object)
        self.obstacle_tree = shapely.STRtree(self.obstacles)
        self.area = area
        self.convex = (area.geom_type == "Polygon" and len(area.interiors) == 0
                       and bool(area.convex_hull.area - area.area <= 1e-12 * max(1.0, area.area)))
        self.reach_m = float(reach_m)
        self.neighbours = int(neighbours)
        self.tol = mesh.tol

    def _near(self, xy: np.ndarray):
        """The up to ``neighbours`` vertices of F within ``reach_m`` of each point xy (m, 2):
        (dist (m, k), idx (m, k); inf / len(F) where none), and whether the nearest is the point
        itself (within tol: a vertex of F's mesh)."""
        k = min(self.neighbours, len(self.xy))
        # most points asked are vertices of F's mesh to the bit (a later mesh's kept tiles): found
        # by their sorted coordinates, as the tree would find them (distance 0, no duplicates);
        # the tree for the others
        if self._keys is None:
            keys = self.xy[:, 0] + 1j * self.xy[:, 1]
            self._order = np.argsort(keys, kind="stable")
            self._keys = keys[self._order]
        q = xy[:, 0] + 1j * xy[:, 1]
        pos = np.minimum(np.searchsorted(self._keys, q), len(self._keys) - 1)
        hit = self._keys[pos] == q
        dist = np.full((len(xy), k), np.inf)
        idx = np.full((len(xy), k), len(self.xy), dtype=np.intp)
        dist[hit, 0] = 0.0
        idx[hit, 0] = self._order[pos[hit]]
        rest = np.nonzero(~hit)[0]
        if len(rest):
            d, i = self.tree.query(xy[rest], k=k, distance_upper_bound=self.reach_m)
            dist[rest], idx[rest] = d.reshape(len(rest), k), i.reshape(len(rest), k)
        return dist, idx, dist[:, 0] <= self.tol

    def upper_at(self, xy) -> np.ndarray:
        """Upper bounds of d_F(s, v) for the points xy (m, 2): a vertex of F's mesh (within tol)
        takes its path length (``U``); another point the least U(u) + |u v| over the vertices u
        of F within ``reach_m`` that see it in F; inf when none does (an upper bound needs a
        path)."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        out = np.full(len(xy), np.inf)
        if self.tree is None or not len(xy):
            return out
        dist, idx, same = self._near(xy)
        out[same] = self.U[idx[same, 0]] + dist[same, 0]
        rows, cols = np.nonzero(np.isfinite(dist) & ~same[:, None])
        if len(rows):
            keep = np.isfinite(self.U[idx[rows, cols]])
            rows, cols = rows[keep], cols[keep]
        if len(rows):
            val = self.U[idx[rows, cols]] + dist[rows, cols]
            val[~self._sees(idx[rows, cols], xy[rows])] = np.inf
            np.minimum.at(out, rows, val)
        return out

    def _in_own_triangle(self, ui: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Whether each point v lies in a triangle of F's mesh incident to vertex ui (inside or on
        its sides, exact orientation tests): then the segment ui -> v lies in that triangle, a
        convex piece of F, so ui sees v (most new corners lie beside their own obstacle's
        vertex, in the triangle on that side)."""
        if self._vertex_tris is None:
            flat = self.tri.ravel()
            order = np.argsort(flat, kind="stable")
            self._vertex_tris = (order // 3, np.searchsorted(flat[order], np.arange(len(self.xy) + 1)))
        tris, first = self._vertex_tris
        cnt = first[ui + 1] - first[ui]
        pair = np.repeat(np.arange(len(ui)), cnt)
        k = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        t = tris[np.repeat(first[ui], cnt) + k]
        P = self.xy[self.tri[t]]
        x, y = v[pair, 0], v[pair, 1]
        inside = np.ones(len(t), bool)
        for j in range(3):
            a, b = P[:, j], P[:, (j + 1) % 3]
            inside &= (b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (b[:, 1] - a[:, 1]) * (x - a[:, 0]) >= 0.0
        out = np.zeros(len(ui), bool)
        out[pair[inside]] = True
        return out

    def _sees(self, ui: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Whether each segment from vertex ui of F's mesh to the point v lies in F (crosses no
        obstacle's interior, stays in the area): in a triangle of ui, else tested by shapely."""
        free = self._in_own_triangle(ui, v)
        rest = np.nonzero(~free)[0]
        if len(rest):
            segs = shapely.linestrings(np.stack([self.xy[ui[rest]], v[rest]], axis=1))
            # (in a convex area every segment between two of its points is)
            ok = np.ones(len(segs), bool) if self.convex else shapely.covered_by(segs, self.area)
            si, oi = self.obstacle_tree.query(segs, predicate="intersects")
            crosses = ~shapely.touches(segs[si], self.obstacles[oi])
            ok[si[crosses]] = False
            free[rest] = ok
        return free

    def at(self, xy) -> np.ndarray:
        """Lower bounds of d(s, v) for the points xy (m, 2) of F."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        out = np.hypot(*(xy - self.s).T) - self.slack
        if self.tree is None or not len(xy):
            return out
        dist, idx, same = self._near(xy)
        # a vertex of F's mesh: its own bound
        out[same] = np.maximum(out[same], self.D[idx[same, 0]])
        # other points: through the vertices of F they see within reach
        rows, cols = np.nonzero(np.isfinite(dist) & ~same[:, None])
        if len(rows):
            free = self._sees(idx[rows, cols], xy[rows])
            val = np.where(free, self.D[idx[rows, cols]] - dist[rows, cols], -np.inf)
            np.maximum.at(out, rows, val)
        return out

    def for_mesh(self, mesh: NavMesh) -> np.ndarray:
        """Lower bounds of d(s, v) per vertex of ``mesh`` (0 for vertices that are no corner: they
        are never roots)."""
        out = np.zeros(len(mesh.V))
        if mesh.nt:
            c = np.nonzero(np.asarray(mesh.corner, bool))[0]
            out[c] = np.maximum(self.at(mesh.V[c]), 0.0)
        return out


class ShrinkingScenes:
    """Exact shortest paths from start to goal in a sequence of free spaces each inside the first
    (``_exact_round``'s lower scenes: obstacles refined outwards, the area cut to an ellipse).

    The first is searched with its labels kept (``DistanceLowerBound``); a later one the caller
    says lies inside the first (``inside_first``) is searched towards the bounds' anchor (from the
    goal when the first ran from the start), guided by them (``root_h``): the same shortest path,
    but the search settles only the corners whose route via them can still be short instead of
    the whole ellipse of the plain heuristic (on the 10,000-building city's lowest zone the second
    lower search takes 121,000 expansions instead of 729,000, the upper corridor 52,000 instead of
    71,000; docs/bench/zones.md). ``reach_m``: how far from a vertex of the first scene a new
    corner may take its bound (``DistanceLowerBound``).

    ``guide``: the bounds of a plain first search of a free space holding this first one (a higher
    zone's, ``round_plan.Guides``), anchored at the start or the goal. The first search then runs
    towards that anchor guided by them, and stops after GUIDE_MAX_SHARE of the guide's own
    expansions (a guide far from this scene's distances saves nothing: the plain search follows).
    The later searches are guided by the guide itself when this first route is within
    GUIDE_CLOSE of the guide's (its bounds are then nearly this scene's distances: a thin band),
    else by the guided search's own bounds (sound through the guide's upper bounds,
    ``DistanceLowerBound``). Not thread-safe (one sequence of scenes)."""

    #: the guided first search gives up after this share of the guide's own expansions (0.3 before:
    #: the 15 m and 17 m zones of the 10,000-building city gave up at 36 % and 37 %, then paid a
    #: plain search of 1.4 and 1.9 x the guide's)
    GUIDE_MAX_SHARE = 0.6
    #: the guide serves the later searches when this first route is at most this much longer
    GUIDE_CLOSE = 5e-4

    def __init__(self, start, goal, *, reach_m: float, guide: DistanceLowerBound | None = None):
        self.start = np.asarray(start, float)
        self.goal = np.asarray(goal, float)
        self.reach_m = float(reach_m)
        if guide is not None and (guide.guided or not any(np.allclose(guide.s, p, rtol=0.0, atol=guide.tol)
                                                          for p in (self.start, self.goal))):
            guide = None   # (anchored elsewhere it bounds no distance this search needs)
        self.guide = guide
        #: the first search's own bounds (plain, or guided when it succeeded)
        self.first: DistanceLowerBound | None = None
        #: the bounds that guide the later searches (``first``, or the guide)
        self.later: DistanceLowerBound | None = None
        self.searches = 0
        self.guided = 0
        #: how the guide served: None (no guide), "close" / "own" (later searches guided by the
        #: guide / by the guided search's own bounds), "capped" (given up: a plain search)
        self.guide_use: str | None = None

    def _towards(self, anchor: DistanceLowerBound, mesh: NavMesh, bound_m, labels=None, max_expansions=5_000_000):
        """The shortest path start -> goal on mesh, searched from the end that is not anchor's
        towards anchor.s, guided by anchor's bounds (``root_h``); oriented start -> goal."""
        back = np.allclose(anchor.s, self.start, rtol=0.0, atol=anchor.tol)
        a, b = (self.goal, self.start) if back else (self.start, self.goal)
        h0 = float(np.maximum(anchor.at(a)[0], 0.0))
        if np.allclose(anchor.t, a, rtol=0.0, atol=anchor.tol):
            h0 = max(h0, anchor.length_m - anchor.slack)
        path = shortest_path_navmesh(a, b, mesh, bound_m=bound_m, root_h=anchor.for_mesh(mesh), start_h=h0,
                                     labels=labels, max_expansions=max_expansions)
        if path is None:
            return None
        xy = path.vertices[::-1].copy() if back else path.vertices
        return PlanarPath(xy, engine=path.engine, stats=dict(path.stats, guided=True))

    def _first_guided(self, mesh: NavMesh, polys, area, bound_m):
        """The first search guided by ``guide`` (class docstring); (path, True) when it decided,
        (None, False) when it gave up."""
        gd = self.guide
        labels: dict = {}
        cap = max(1000, int(self.GUIDE_MAX_SHARE * gd.expansions))
        path = self._towards(gd, mesh, bound_m, labels, max_expansions=cap)
        if labels.get("capped"):
            self.guide_use = "capped"
            return None, False
        self.guided += 1
        if labels.get("length_m") is not None:
            back = np.allclose(gd.s, self.start, rtol=0.0, atol=gd.tol)
            a, b = (self.goal, self.start) if back else (self.start, self.goal)
            self.first = DistanceLowerBound(mesh, labels, a, b, polys, area, reach_m=self.reach_m, guide=gd)
            close = labels["length_m"] <= (1.0 + self.GUIDE_CLOSE) * gd.length_m
            self.later = gd if close else self.first
            self.guide_use = "close" if close else "own"
        return path, True

    def solve(self, polys, area, *, bound_m: float | None = None, inside_first: bool = False,
              tiles: MeshTiles | None = None) -> PlanarPath | None:
        """The shortest path from start to goal among ``polys`` in ``area`` (``bound_m`` as in
        ``shortest_path_navmesh``); ``inside_first``: this free space lies inside the first's.
        ``tiles``: mesh the tiles meeting ``area`` (``NavMesh``; every path of at most bound_m
        must lie in ``area``, the tiles only add free space farther away)."""
        self.searches += 1
        try:
            mesh = NavMesh(polys, area, tiles=tiles)
        except GEOSException as err:  # a triangulation GEOS refuses: the other exact engine
            log.warning("zones: free-space mesh failed (%s); using the visibility graph engine", err)
            return shortest_path_polygons(self.start, self.goal, PolygonScene(polys, area))
        if self.searches == 1:
            if self.guide is not None:
                path, decided = self._first_guided(mesh, polys, area, bound_m)
                if decided:
                    return path
            labels: dict = {}
            path = shortest_path_navmesh(self.start, self.goal, mesh, bound_m=bound_m, labels=labels)
            if labels.get("length_m") is not None:
                self.first = self.later = DistanceLowerBound(mesh, labels, self.start, self.goal, polys, area,
                                                             reach_m=self.reach_m)
            return path
        if self.later is None or not inside_first:
            return shortest_path_navmesh(self.start, self.goal, mesh, bound_m=bound_m)
        self.guided += 1
        return self._towards(self.later, mesh, bound_m)
