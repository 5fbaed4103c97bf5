"""3D A* on the voxel grid: 26-connected, step cost = Euclidean length of the move.

Heuristic: the 26-connected "octile" distance, h = r (d1 + (sqrt2 - 1) d2 + (sqrt3 - sqrt2) d3)
with d1 >= d2 >= d3 the sorted absolute index offsets to the goal. It is the exact cost of the
cheapest obstacle-free 26-connected move sequence, hence admissible and consistent, so the
returned path is a shortest 26-connected path (section 3.1 of Wu et al. 2025, step 1).
"""

from __future__ import annotations

import gc
import heapq
import time

import numpy as np

from ...errors import InfeasibleError
from .occupancy import VoxelGrid

_S2 = np.sqrt(2.0) - 1.0
_S3 = np.sqrt(3.0) - np.sqrt(2.0)
#: above this many free cells the search is restricted to the cells on some shortest path (two
#: compiled Dijkstra passes, ~1 s per million free cells, pay off against the Python loop there;
#: benchmarks/corridor.py "astar")
RESTRICT_ABOVE_CELLS = 600_000
#: up to this many cells (padded grid) the search keeps g, h and the parents in flat lists
FLAT_MAX_CELLS = 2_000_000


def octile3(d: np.ndarray) -> np.ndarray:
    """Octile distance in cells for offsets d (..., 3)."""
    a = np.abs(np.asarray(d))
    if not np.issubdtype(a.dtype, np.integer):
        a = np.sort(a, axis=-1)
        return a[..., 2] + _S2 * a[..., 1] + _S3 * a[..., 0]
    return _octile_sorted(a[..., 0], a[..., 1], a[..., 2])


def _octile_sorted(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """octile3 of integer absolute offsets given per axis (broadcast together): the largest, middle
    and smallest by max / min / the exact integer remainder instead of a sort along a 3-long
    axis (several times faster), then the same float sum in the same order."""
    hi = np.maximum(np.maximum(x, y), z)
    lo = np.minimum(np.minimum(x, y), z)
    mid = x + y + z - hi - lo
    return hi + _S2 * mid + _S3 * lo


def astar(grid: VoxelGrid, start: tuple[int, int, int], goal: tuple[int, int, int], *,
          max_expansions: int = 5_000_000, time_limit_s: float = 120.0) -> list[tuple[int, int, int]]:
    """Shortest 26-connected path of free cells from start to goal (both included): the path
    astar_reference returns, found without its Python loop over (nearly) the whole grid.

    InfeasibleError when none exists (or the search exceeds its expansion / time bound).

    How: the search loop runs on a bytearray and flat lists (one scalar operation per neighbour, not a
    dozen numpy calls per expansion). On a large grid (more than RESTRICT_ABOVE_CELLS free cells;
    the octile heuristic is weak among buildings, the reference expands ~90 % of the free cells)
    it is restricted first: one compiled Dijkstra (scipy.sparse.csgraph, on the free cells, from the start
    and from the goal) gives d_s and d_g for every cell; the cells on some shortest path are those
    with d_s + d_g <= D* (+1e-8 m for round-off). A* restricted to those cells takes the same
    decisions on them as the unrestricted search: a shortest-path predecessor of such a cell is such
    a cell, every other neighbour offers a strictly longer g, so the parents along the returned path
    and the order in which those cells are expanded are unchanged.

    Tie-breaking (what makes the path unique among equally short ones), as in astar_reference: the
    open list pops the smallest (f, h, flat cell index), ties in f going to the cell nearer the
    goal; a cell's parent changes only on a strictly smaller g; neighbours are pushed in the fixed
    offset order (di, dj, dk) lexicographic over {-1, 0, 1}^3, with the same float64 sums.
    tests/corridor/test_astar_fast.py checks the cells equal astar_reference's on random maps.
    """
    occ = grid.occupied
    if occ[start] or occ[goal]:
        which = "start" if occ[start] else "goal"
        raise InfeasibleError(f"A*: the {which} cell is occupied (within a clearance)")
    pad = np.pad(occ, 1, constant_values=True)
    px, py, pz = pad.shape
    stride = (py * pz, pz, 1)
    offs = [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)]
    doff = np.array([i * stride[0] + j * stride[1] + k for i, j, k in offs], np.int64)
    step = np.sqrt(np.array([i * i + j * j + k * k for i, j, k in offs], float))
    gi = np.array(goal) + 1
    s_flat = int(np.dot(np.array(start) + 1, stride))
    g_flat = int(np.dot(gi, stride))
    free = ~pad.ravel()
    if int(free.sum()) > RESTRICT_ABOVE_CELLS:
        allowed = _shortest_path_cells(pad, doff, step, s_flat, g_flat)
        if allowed is None:
            raise InfeasibleError("A*: no obstacle-free path from pickup to drop-off under the ceiling")
    else:
        allowed = free
    # the loop allocates a heap entry per push and holds no cycles: the cyclic garbage collector
    # would re-scan the growing heap again and again (a third of the search's time), for nothing
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        parent = _search(allowed, pad.shape, gi, s_flat, g_flat, list(zip(doff.tolist(), step.tolist())),
                         max_expansions, time_limit_s)
    finally:
        if gc_was_on:
            gc.enable()
    path = [g_flat]
    while path[-1] != s_flat:
        path.append(parent[path[-1]])
    path.reverse()
    out = []
    for c in path:
        i, rem = divmod(c, stride[0])
        j, k = divmod(rem, stride[1])
        out.append((i - 1, j - 1, k - 1))
    return out


def _search(allowed: np.ndarray, shape, gi: np.ndarray, s_flat: int, g_flat: int, nbrs, max_expansions: int,
            time_limit_s: float) -> "list[int] | dict[int, int]":
    """The A* loop of astar_reference over the allowed (flat bool) cells of the padded grid, on
    a bytearray and flat lists (one scalar operation per neighbour instead of a dozen numpy calls
    on 26-element arrays per expansion; dicts over the allowed cells on a large grid): the parent
    of every cell reached."""
    inf = float("inf")
    if allowed.size <= FLAT_MAX_CELLS:
        # flat lists over the padded grid (list indexing is cheaper than dict lookups in the
        # loop; h is only read at allowed cells, g only written there)
        hh_all = _heuristic(shape, gi).tolist()
        g = [inf] * len(hh_all)
        parent = [-1] * len(hh_all)
    else:
        # a large grid (its search restricted to a few cells): dicts over the allowed cells,
        # not ~32 bytes of Python float per cell of the grid
        cells = np.flatnonzero(allowed)
        hh_all = dict(zip(cells.tolist(), _heuristic_at(cells, shape, gi).tolist()))
        g = dict.fromkeys(hh_all, inf)
        parent = {}
    # open_[c]: allowed and not yet closed
    open_ = bytearray(allowed.astype(np.uint8).tobytes())
    g[s_flat] = 0.0
    heap = [(hh_all[s_flat], hh_all[s_flat], s_flat)]
    push, pop = heapq.heappush, heapq.heappop
    t0 = time.monotonic()
    expansions = 0
    while heap:
        cur = pop(heap)[2]
        if not open_[cur]:
            continue
        if cur == g_flat:
            return parent
        open_[cur] = 0
        expansions += 1
        if expansions > max_expansions or (expansions % 4096 == 0 and time.monotonic() - t0 > time_limit_s):
            raise InfeasibleError(f"A*: search stopped after {expansions} expansions")
        gc = g[cur]
        for d, st in nbrs:
            nb = cur + d
            if open_[nb]:
                ng = gc + st
                if ng < g[nb]:
                    g[nb] = ng
                    parent[nb] = cur
                    h = hh_all[nb]
                    push(heap, (ng + h, h, nb))
    raise InfeasibleError("A*: no obstacle-free path from pickup to drop-off under the ceiling")


def _shortest_path_cells(pad: np.ndarray, doff: np.ndarray, step: np.ndarray, s_flat: int,
                         g_flat: int, chunk: int = 131072) -> np.ndarray | None:
    """(pad.size,) bool: free cells on some shortest start-goal path, or None when none exists.
    The free cells' 26-neighbour graph is assembled row by row (CSR, no sort) in chunks."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    free = ~pad.ravel()
    fidx = np.flatnonzero(free)
    lut = np.full(pad.size, -1, np.int32)
    lut[fidx] = np.arange(len(fidx), dtype=np.int32)
    indices, data, counts = [], [], []
    for c0 in range(0, len(fidx), chunk):
        nb = fidx[c0:c0 + chunk, None] + doff[None, :]       # (c, 26) flat neighbour indices
        m = free[nb]
        indices.append(lut[nb[m]])
        data.append(np.broadcast_to(step, m.shape)[m])
        counts.append(m.sum(axis=1))
    indptr = np.concatenate([[0], np.cumsum(np.concatenate(counts))]).astype(np.int64)
    G = csr_matrix((np.concatenate(data), np.concatenate(indices), indptr), shape=(len(fidx), len(fidx)))
    s, g = int(lut[s_flat]), int(lut[g_flat])
    D = dijkstra(G, directed=True, indices=[s, g])           # the graph is symmetric: row 1 is d_g
    total = D[0, g]
    if not np.isfinite(total):
        return None
    on = np.zeros(pad.size, bool)
    on[fidx] = D[0] + D[1] <= total + 1e-8
    return on


def _heuristic_at(cells: np.ndarray, shape: tuple[int, int, int], goal_padded: np.ndarray) -> np.ndarray:
    """octile3 to the goal of the given flat cells of the padded grid."""
    ijk = np.stack(np.unravel_index(cells, shape), axis=-1)
    return octile3(ijk - goal_padded[None, :])


def _heuristic(shape: tuple[int, int, int], goal_padded: np.ndarray) -> np.ndarray:
    """octile3 to the goal for every cell of the padded grid, flat (C order); the per-axis
    offsets broadcast instead of a (cells, 3) array."""
    i = np.abs(np.arange(shape[0], dtype=np.int64) - int(goal_padded[0]))[:, None, None]
    j = np.abs(np.arange(shape[1], dtype=np.int64) - int(goal_padded[1]))[None, :, None]
    k = np.abs(np.arange(shape[2], dtype=np.int64) - int(goal_padded[2]))[None, None, :]
    return _octile_sorted(i, j, k).ravel()


def astar_reference(grid: VoxelGrid, start: tuple[int, int, int], goal: tuple[int, int, int], *,
          max_expansions: int = 5_000_000, time_limit_s: float = 120.0) -> list[tuple[int, int, int]]:
    """The original numpy-per-expansion A* (kept as the reference astar is tested and benchmarked
    against): shortest 26-connected path of free cells from start to goal (both included).

    InfeasibleError when none exists (or the search exceeds its expansion / time bound).
    The grid is padded with one layer of occupied cells so neighbours need no bounds test, and
    the heuristic is precomputed for every cell.
    """
    occ = grid.occupied
    if occ[start] or occ[goal]:
        which = "start" if occ[start] else "goal"
        raise InfeasibleError(f"A*: the {which} cell is occupied (within a clearance)")
    pad = np.pad(occ, 1, constant_values=True)
    px, py, pz = pad.shape
    free = ~pad.ravel()
    stride = np.array([py * pz, pz, 1])
    offs = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                     if (i, j, k) != (0, 0, 0)])
    step = np.linalg.norm(offs, axis=1)
    doff = offs @ stride
    gi = np.array(goal) + 1
    ii, jj, kk = np.meshgrid(np.arange(px), np.arange(py), np.arange(pz), indexing="ij")
    hh_all = octile3(np.stack([ii - gi[0], jj - gi[1], kk - gi[2]], axis=-1)).ravel()
    del ii, jj, kk
    s_flat = int(np.dot(np.array(start) + 1, stride))
    g_flat = int(np.dot(gi, stride))
    n = pad.size
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=bool)
    g[s_flat] = 0.0
    heap = [(float(hh_all[s_flat]), float(hh_all[s_flat]), s_flat)]
    push, pop = heapq.heappush, heapq.heappop
    t0 = time.monotonic()
    expansions = 0
    found = False
    while heap:
        _, _, cur = pop(heap)
        if closed[cur]:
            continue
        if cur == g_flat:
            found = True
            break
        closed[cur] = True
        expansions += 1
        if expansions > max_expansions or (expansions % 4096 == 0 and time.monotonic() - t0 > time_limit_s):
            raise InfeasibleError(f"A*: search stopped after {expansions} expansions")
        nb = cur + doff
        m = free[nb] & ~closed[nb]
        nb = nb[m]
        ng = g[cur] + step[m]
        better = ng < g[nb]
        nb, ng = nb[better], ng[better]
        if len(nb) == 0:
            continue
        g[nb] = ng
        parent[nb] = cur
        hh = hh_all[nb]
        for f_, h_, c_ in zip((ng + hh).tolist(), hh.tolist(), nb.tolist()):
            push(heap, (f_, h_, c_))
    if not found:
        raise InfeasibleError("A*: no obstacle-free path from pickup to drop-off under the ceiling")
    path = [g_flat]
    while path[-1] != s_flat:
        path.append(int(parent[path[-1]]))
    path.reverse()
    out = []
    for c in path:
        i, rem = divmod(c, int(stride[0]))
        j, k = divmod(rem, int(stride[1]))
        out.append((int(i) - 1, int(j) - 1, int(k) - 1))
    return out
