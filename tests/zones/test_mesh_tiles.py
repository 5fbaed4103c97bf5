"""Meshes made of kept tiles (issue 20, navmesh.MeshTiles): the certified round offset meshes
the free space of every zone's lower scenes again and again; a tile whose obstacles are the same
as before takes its kept triangles. Checked on random cities: a mesh made of kept tiles equals
a fresh build of the same tiles (the same vertices, triangles, neighbours and corners), and its
shortest paths equal those of the whole-area mesh (``NavMesh`` without tiles) in the region."""

import numpy as np
import pytest
import shapely

from groundplanner.planners.zones.navmesh import MeshTiles, NavMesh, shortest_path_navmesh
from groundplanner.planners.zones.round_plan import _ellipse
from groundplanner.planners.zones.synthetic import synthetic_city


def _same_mesh(a: NavMesh, b: NavMesh) -> None:
    assert a.nt == b.nt
    np.testing.assert_array_equal(a.V, b.V)
    np.testing.assert_array_equal(a.tri, b.tri)
    assert a.nb == b.nb and a.nk == b.nk and a.corner == b.corner


def _city(seed: int, n: int = 150):
    side = int(np.ceil(np.sqrt(n))) * 50.0
    s, g = np.array([2.0, 2.0]), np.array([side - 2.0, side - 2.0])
    feet, hts, area = synthetic_city(n, seed=seed, keep_free=[s, g])
    return feet, hts, area, s, g


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kept_tiles_give_the_mesh_a_fresh_build_gives(seed):
    feet, hts, area, s, g = _city(seed)
    rng = np.random.default_rng(seed)
    coarse = shapely.buffer(feet, 5.0, quad_segs=2)
    kept = MeshTiles(area, len(feet), per_tile=8)
    # a sequence as a plan makes it: zones (higher ones drop buildings), a region cut to an
    # ellipse, obstacles refined along a line, the obstacles passed in another order
    for zone_m in (4.0, 15.0, 12.0, 20.0):
        polys = list(coarse[hts > zone_m])
        region = area
        for rnd in range(3):
            if rnd:
                stretch = 1.02 + 0.05 * rng.random()
                region = shapely.intersection(area, _ellipse(s, g, float(np.hypot(*(g - s))) * stretch))
                near = shapely.dwithin(feet[hts > zone_m], shapely.LineString([s, g]), 20.0 * rnd)
                polys = [f.buffer(5.0, quad_segs=12) if k else p
                         for f, p, k in zip(feet[hts > zone_m], polys, near)]
            order = rng.permutation(len(polys))
            reused = NavMesh([polys[i] for i in order], region, tiles=kept)
            fresh = NavMesh(polys, region, tiles=MeshTiles(area, len(feet), per_tile=8))
            _same_mesh(reused, fresh)
            # and the mesh stitched from the tiles' kept unique points is the one stitched from
            # all their triangle corners
            rings = [r for r in kept.rings(shapely.get_parts(np.array(polys, dtype=object)), region) if len(r)]
            direct = NavMesh.__new__(NavMesh)
            direct.tol, direct.scale = reused.tol, reused.scale
            direct._build(np.concatenate(rings))
            _same_mesh(reused, direct)
    assert kept.hits > 0 and kept.misses > 0
    # the meshes were stitched from the tiles' kept topology (NavMesh._stitch), not built whole
    assert kept.stitched > 0 and kept.rebuilt == 0


def test_stitching_merges_the_points_tiles_place_a_rounding_error_apart():
    # tile sides cut an obstacle's edges at points computed in each tile apart, which can come
    # out 1e-13 m apart: _build merges them; the stitched mesh must merge them alike
    feet, hts, area = synthetic_city(600, seed=0, keep_free=[(10.0, 10.0)])
    coarse = shapely.buffer(feet, 5.0, quad_segs=2)
    kept = MeshTiles(area, len(feet))
    polys = list(coarse[hts > 4.0])
    for _ in range(2):
        m = NavMesh(polys, area, tiles=kept)
        rings = [r for r in kept.rings(shapely.get_parts(np.array(polys, dtype=object)), area) if len(r)]
        direct = NavMesh.__new__(NavMesh)
        direct.tol, direct.scale = m.tol, m.scale
        direct._build(np.concatenate(rings))
        # the corners of every triangle, unmerged: some lie within tol of another one
        assert len(direct.V) < len(np.unique(np.concatenate(rings).reshape(-1, 2), axis=0))
        _same_mesh(m, direct)
    assert kept.stitched == 2 and kept.rebuilt == 0


def test_the_store_keeps_its_bound():
    feet, hts, area, s, g = _city(3)
    coarse = shapely.buffer(feet, 5.0, quad_segs=2)
    kept = MeshTiles(area, len(feet), per_tile=8, max_triangles=3000)
    for zone_m in (4.0, 10.0, 15.0, 20.0, 25.0):
        m = NavMesh(list(coarse[hts > zone_m]), area, tiles=kept)
        _same_mesh(m, NavMesh(list(coarse[hts > zone_m]), area, tiles=MeshTiles(area, len(feet), per_tile=8)))
        assert kept.n_triangles == sum(len(e[1]) // 3 for e in kept.store.values())
        assert kept.n_triangles <= 3000 or len(kept.store) == 1


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_tiled_meshes_find_the_whole_area_meshes_paths(seed):
    # the tiles meeting the region hold it (and more, by whole tiles): the paths of at most the
    # ellipse's string length are those of the mesh of the region itself
    feet, hts, area, s, g = _city(seed, n=200)
    rng = np.random.default_rng(seed)
    polys = list(shapely.buffer(feet[hts > 10.0], 5.0, quad_segs=3))
    kept = MeshTiles(area, len(feet), per_tile=10)
    full = shortest_path_navmesh(s, g, NavMesh(polys, area))
    assert full is not None
    L = 1.01 * full.length_m
    region = shapely.intersection(area, _ellipse(s, g, L))
    inside = [p for p in polys if p.intersects(region)]
    for mesh in (NavMesh(polys, area, tiles=kept), NavMesh(polys, region, tiles=kept)):
        nav = shortest_path_navmesh(s, g, mesh, bound_m=L)
        assert nav.length_m == pytest.approx(full.length_m, rel=1e-9)
        np.testing.assert_allclose(nav.vertices, full.vertices, atol=1e-6)
    ref = shortest_path_navmesh(s, g, NavMesh(inside, region), bound_m=L)
    assert ref.length_m == pytest.approx(full.length_m, rel=1e-9)
    # random pairs of free points in the region: the same lengths as the untiled whole-area mesh
    free = shapely.difference(region, shapely.union_all(polys))
    tiled, plain = NavMesh(polys, region, tiles=kept), NavMesh(polys, area)
    x0, y0, x1, y1 = region.bounds
    done = 0
    for _ in range(200):
        a, b = rng.uniform([x0, y0], [x1, y1], size=(2, 2))
        if not (free.contains(shapely.Point(a)) and free.contains(shapely.Point(b))):
            continue
        want = shortest_path_navmesh(a, b, plain)
        if want is None or not region.buffer(-1.0).contains(shapely.LineString(want.vertices)):
            continue    # (a path leaving the region may differ: the tiles hold less than the area)
        got = shortest_path_navmesh(a, b, tiled)
        assert got is not None and got.length_m == pytest.approx(want.length_m, rel=1e-9, abs=1e-9)
        done += 1
        if done == 12:
            break
    assert done >= 6


@pytest.mark.parametrize("seed", [7, 8])
def test_a_round_plan_on_kept_tiles_and_offsets_is_the_plan_on_fresh_ones(seed, monkeypatch):
    # the same scene planned again in one process takes every lower scene's tiles and every
    # offset from the stores (a batch worker does): the same zone, route and table as when the
    # stores were empty
    from groundplanner.planners import zones
    from groundplanner.planners.zones import round_plan

    from .test_bound import city

    sc = city(seed, n=80)
    monkeypatch.setenv("GROUNDPLANNER_ZONE_PROCESSES", "1")
    monkeypatch.setattr(round_plan, "_TILES", {})
    monkeypatch.setattr(round_plan, "OFFSETS", round_plan.OffsetCache())
    cold = zones.plan(sc, offset="round")
    hits = sum(t.hits for t in round_plan._TILES.values())
    warm = zones.plan(sc, offset="round")
    assert sum(t.hits for t in round_plan._TILES.values()) > hits and round_plan.OFFSETS.hits > 0
    assert cold.flight_height_m == warm.flight_height_m
    np.testing.assert_array_equal(cold.points_m, warm.points_m)
    keep = ("height_m", "horizontal_length_m", "feasible", "searched", "reason", "offset_length_tolerance_pct")
    assert [{k: r.get(k) for k in keep} for r in cold.table] == [{k: r.get(k) for k in keep} for r in warm.table]


def test_a_holed_non_convex_area():
    # an L-shaped flight area with a hole (a closed block): tiles cut by the area's reflex corner
    # and the hole, the same mesh kept or fresh, the routes of the untiled mesh
    from shapely.geometry import box

    feet, hts, area, s, g = _city(9, n=100)
    x0, y0, x1, y1 = area.bounds
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    holed = box(x0, y0, x1, y1).difference(box(x1 - 120, y0, x1, y0 + 120))
    holed = holed.difference(box(cx - 60, cy - 60, cx + 60, cy + 60))
    polys = list(shapely.buffer(feet[hts > 10.0], 5.0, quad_segs=3))
    kept = MeshTiles(holed, len(feet), per_tile=8)
    for _ in range(2):
        reused = NavMesh(polys, holed, tiles=kept)
        _same_mesh(reused, NavMesh(polys, holed, tiles=MeshTiles(holed, len(feet), per_tile=8)))
    want = shortest_path_navmesh(s, g, NavMesh(polys, holed))
    got = shortest_path_navmesh(s, g, reused)
    assert want is not None and got.length_m == pytest.approx(want.length_m, rel=1e-9)


def test_the_tiles_cut_and_keyed_in_one_pass_are_the_tiles_cut_one_by_one():
    # MeshTiles cuts the tiles it has not kept in one vectorised pass (_cut_pieces) and takes
    # their unique points in one sort (_tile_points): the pieces, points and indices of the
    # tile-by-tile operations (clip, union, difference; np.unique), bit for bit, with empty
    # tiles, obstacles shared by tiles and obstacles given twice
    from groundplanner.planners.zones.navmesh import (_polygonal, _tile_points, _triangle_rings, _union,
                                                      _unique_points)

    feet, hts, area, s, g = _city(10, n=120)
    polys = shapely.buffer(feet[hts > 8.0], 5.0, quad_segs=2)
    polys = np.concatenate([polys, polys[:3]])
    kept = MeshTiles(area, len(feet), per_tile=6)
    bi, oi = shapely.STRtree(polys).query(kept.boxes[kept.live], predicate="intersects")
    todo = [(n, int(t), oi[bi == n]) for n, t in enumerate(kept.live.tolist())]
    todo.insert(2, (len(todo), int(kept.live[0]), oi[:0]))   # (a tile without obstacles)
    got = kept._cut_pieces(polys, todo)
    assert any(len(idx) == 0 for _, _, idx in todo) and any(len(idx) > 3 for _, _, idx in todo)
    for (n, t, idx), piece in zip(todo, got):
        want = kept.pieces[t]
        if len(idx):
            x0, y0, x1, y1 = kept.rect[t]
            want = _polygonal(want.difference(_union(shapely.clip_by_rect(polys[idx], x0, y0, x1, y1))))
        assert shapely.to_wkb(piece) == shapely.to_wkb(want)
    rings = _triangle_rings(got[~shapely.is_empty(got)])
    rings.insert(1, np.zeros((0, 3, 2)))
    for ring, (keys, inv) in zip(rings, _tile_points(rings)):
        want_keys, want_inv = _unique_points(ring)
        np.testing.assert_array_equal(keys, want_keys)
        np.testing.assert_array_equal(inv, want_inv)
        assert inv.dtype == np.int32


def test_the_edge_matching_and_point_merging_shortcuts_give_the_general_answers():
    # _edge_neighbours pairs the two sides of each inner edge from one sort of undirected keys,
    # _merged_points labels only the paired points' components, _sorted_unique merges sorted
    # runs: the answers of the general computations (reverse-key search, the whole pair graph,
    # np.unique), also where a directed edge is held twice or an edge by three triangles
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from groundplanner.planners.zones.navmesh import _edge_neighbours, _merged_points, _sorted_unique

    def searched(a, b, nv):   # (the general way: each edge's reverse key among the sorted keys)
        key = a * nv + b
        order = np.argsort(key)
        skey = key[order]
        pos = np.minimum(np.searchsorted(skey, b * nv + a), len(skey) - 1)
        hit = skey[pos] == b * nv + a
        return np.where(hit, order[pos] // 3, -1), np.where(hit, order[pos] % 3, -1), hit

    feet, hts, area, s, g = _city(11, n=100)
    m = NavMesh(list(shapely.buffer(feet[hts > 8.0], 5.0, quad_segs=2)), area)
    tri = m.tri.copy()
    for extra in (None, tri[:1], tri[:1][:, [0, 2, 1]], np.array([[tri[0, 0], tri[0, 1], len(m.V)]])):
        t = tri if extra is None else np.vstack([tri, extra])
        got = _edge_neighbours(t, len(m.V) + 1)
        a, b = t.ravel().astype(np.int64), t[:, [1, 2, 0]].ravel().astype(np.int64)
        for x, y in zip(got, searched(a, b, len(m.V) + 1)):
            np.testing.assert_array_equal(x, y)
    rng = np.random.default_rng(0)
    for n_v, k in ((50, 0), (50, 30), (400, 60)):
        pairs = np.sort(rng.integers(0, n_v, size=(k, 2)), axis=1)
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        _, label = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                                                   shape=(n_v, n_v)), directed=False)
        first = np.full(label.max() + 1, n_v)
        np.minimum.at(first, label, np.arange(n_v))
        keepv, newid = np.unique(first[label], return_inverse=True)
        rep2, keepv2, newid2 = _merged_points(pairs, n_v)
        np.testing.assert_array_equal(rep2, first[label])
        np.testing.assert_array_equal(keepv2, keepv)
        np.testing.assert_array_equal(newid2, newid.ravel())
    runs = [np.sort(rng.integers(0, 20, 30) + 1j * rng.integers(0, 3, 30)) for _ in range(5)]
    c = np.concatenate(runs)
    u, inv = np.unique(c, return_inverse=True)
    u2, inv2 = _sorted_unique(c)
    np.testing.assert_array_equal(u2, u)
    np.testing.assert_array_equal(inv2, inv.ravel())


def test_the_tiles_with_two_points_within_the_tolerance_are_those_the_tree_finds():
    # _own_pairs finds them from each tile's sorted points (equal x: neighbours in y), the tree
    # only when two neighbours' x differ by at most tol without being equal
    from scipy.spatial import cKDTree

    from groundplanner.planners.zones.navmesh import _own_pairs

    rng = np.random.default_rng(1)
    tol = 1e-6
    for case in range(6):
        n_tiles = 40
        tile = np.sort(rng.integers(0, n_tiles, 600))
        xy = np.round(rng.uniform(0, 10, (600, 2)), 1)   # equal x often, as rectangles' corners
        pick = rng.choice(600, 5, replace=False)
        if case % 3 == 1:     # a point a rounding error above another one of its tile (equal x)
            xy[pick] = xy[pick - 1] + [0.0, 0.5 * tol]
            tile[pick] = tile[pick - 1]
        elif case % 3 == 2:   # ... and beside it (x within tol, not equal: the tree decides)
            xy[pick] = xy[pick - 1] + [0.3 * tol, 0.3 * tol]
            tile[pick] = tile[pick - 1]
        o = np.lexsort((xy[:, 1], xy[:, 0], tile))
        xy, tile = xy[o], tile[o]
        want = np.zeros(n_tiles, bool)
        pairs = cKDTree(xy).query_pairs(tol, output_type="ndarray")
        if len(pairs):
            same = tile[pairs[:, 0]] == tile[pairs[:, 1]]
            want[tile[pairs[same, 0]]] = True
        np.testing.assert_array_equal(_own_pairs(xy, tile, tol, n_tiles), want)
        assert want.any() or case % 3 == 0   # (the cases with a pair have one)
