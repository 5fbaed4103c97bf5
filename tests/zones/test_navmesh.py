"""Polyanya on the triangulated free space (zones/navmesh.py): the default polygon engine.

Checked against the other exact polygon engine (the tangent visibility graph of polygons.py, a
different algorithm), against closed-form lengths, and with shapely on the paths it returns."""

import math

import numpy as np
import pytest
import shapely
from shapely import affinity
from shapely.geometry import LineString, Polygon, box

from groundplanner.planners.zones.navmesh import NavMesh, shortest_path_navmesh
from groundplanner.planners.zones.polygons import PolygonScene, shortest_path_polygons


def _assert_clear(path, polys, area):
    line = LineString(path.vertices)
    assert area.buffer(1e-6).covers(line)
    for p in polys:
        assert line.intersection(p.buffer(-1e-5, join_style="mitre")).is_empty


def _random_scene(seed):
    rng = np.random.default_rng(seed)
    W, H = rng.uniform(200, 1200, 2)
    kind = seed % 3
    if kind == 0:
        area = box(0, 0, W, H)
    elif kind == 1:  # a notch: reflex corner of the area
        area = Polygon([(0, 0), (W, 0), (W, 0.4 * H), (0.5 * W, 0.5 * H), (W, 0.6 * H), (W, H), (0, H)])
    else:  # a hole in the area (a no-fly block inside the flight area)
        area = box(0, 0, W, H).difference(box(0.3 * W, 0.3 * H, 0.45 * W, 0.8 * H))
    polys = []
    for _ in range(int(rng.integers(1, 40))):
        cx, cy = rng.uniform(0, W), rng.uniform(0, H)
        a, b = rng.uniform(5, 100, 2)
        t = rng.integers(0, 3)
        if t == 0:
            p = box(cx - a / 2, cy - b / 2, cx + a / 2, cy + b / 2)
        elif t == 1:  # L-shaped (non-convex)
            p = box(cx - a / 2, cy - b / 2, cx + a / 2, cy + b / 2).difference(box(cx, cy, cx + a, cy + b))
        else:
            ang = np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(3, 9))))
            p = Polygon(np.c_[cx + a * np.cos(ang), cy + b * np.sin(ang)])
            if not p.is_valid:
                p = p.convex_hull
        p = affinity.rotate(p, rng.uniform(0, 90))
        if rng.random() < 0.5:
            p = p.buffer(rng.uniform(1, 10), join_style="mitre")
        polys.append(p)  # overlapping obstacles are allowed
    union = shapely.union_all(polys)
    pts = []
    for _ in range(400):
        q = (float(rng.uniform(0, W)), float(rng.uniform(0, H)))
        if area.contains(shapely.Point(q)) and not union.intersects(shapely.Point(q)):
            pts.append(q)
            if len(pts) == 2:
                break
    return polys, area, pts


@pytest.mark.parametrize("seed", range(45))
def test_equals_the_visibility_graph_engine_on_random_scenes(seed):
    polys, area, pts = _random_scene(seed)
    if len(pts) < 2:
        pytest.skip("no free start/goal drawn")  # pragma: no cover (seeds chosen to draw them)
    s, g = pts
    vis = shortest_path_polygons(s, g, PolygonScene(polys, area))
    nav = shortest_path_navmesh(s, g, NavMesh(polys, area))
    assert (vis is None) == (nav is None)
    if nav is not None:
        assert nav.length_m == pytest.approx(vis.length_m, rel=1e-9, abs=1e-6)
        assert nav.stats["optimal"]
        assert np.allclose(nav.vertices[0], s) and np.allclose(nav.vertices[-1], g)
        _assert_clear(nav, polys, area)


def test_bends_round_a_reflex_corner_of_the_area():
    """A wall from the bottom edge of the area (the area itself is non-convex): the path climbs
    over its top corners (40, 80) and (60, 80). Closed form 2 hypot(30, 70) + 20."""
    area = box(0, 0, 100, 100).difference(box(40, 0, 60, 80))
    s, g = (10.0, 10.0), (90.0, 10.0)
    want = 2 * math.hypot(30, 70) + 20
    nav = shortest_path_navmesh(s, g, NavMesh([], area))
    vis = shortest_path_polygons(s, g, PolygonScene([], area))
    assert nav.length_m == pytest.approx(want, rel=1e-12)
    assert vis.length_m == pytest.approx(want, rel=1e-12)
    assert np.allclose(nav.vertices, [s, (40, 80), (60, 80), g])


def test_slides_along_aligned_edges_and_touches_corners():
    """Degenerate geometry: start, goal and the tops of three aligned boxes on one line (the path
    runs along their edges and along the bottom of a fourth box above the line), start on an
    obstacle boundary, start = goal."""
    polys = [box(10, 0, 20, 10), box(30, 0, 40, 10), box(50, 0, 60, 10), box(21, 10, 25, 15)]
    area = box(0, -20, 70, 30)
    for s, g, want in [((0.0, 10.0), (70.0, 10.0), 70.0), ((10.0, 5.0), (60.0, 5.0), None),
                       ((5.0, 5.0), (65.0, 5.0), None), ((0.0, 0.0), (0.0, 0.0), 0.0)]:
        nav = shortest_path_navmesh(s, g, NavMesh(polys, area))
        vis = shortest_path_polygons(s, g, PolygonScene(polys, area))
        assert nav is not None and vis is not None
        assert nav.length_m == pytest.approx(vis.length_m, rel=1e-9, abs=1e-9)
        if want is not None:
            assert nav.length_m == pytest.approx(want, abs=1e-9)
        _assert_clear(nav, polys, area)


def test_two_obstacles_touching_at_a_point_close_the_passage():
    """Boxes meeting at one corner leave a gap of width zero: not flyable, so the path goes round
    (the visibility graph engine, whose obstacles are open sets, slips through the point)."""
    polys = [box(10, 0, 20, 10), box(20, 10, 25, 15)]
    area = box(0, -20, 70, 30)
    nav = shortest_path_navmesh((0.0, 10.0), (70.0, 10.0), NavMesh(polys, area))
    assert nav.length_m > 70.5
    _assert_clear(nav, polys, area)


def test_walled_goal_has_no_path():
    ring = box(400, 100, 600, 300).difference(box(420, 120, 580, 280))
    mesh = NavMesh([ring], box(0, 0, 1000, 400))
    assert shortest_path_navmesh((10.0, 10.0), (500.0, 200.0), mesh) is None
    assert shortest_path_navmesh((10.0, 10.0), (990.0, 390.0), mesh) is not None


def test_city_tiles_stitch_into_one_mesh():
    """900 buildings grown by 5 m: the free space is triangulated in tiles; the tiles' triangles
    join along the tile sides, so every mesh edge without a neighbour lies on an obstacle or on
    the area's boundary, and the triangles cover exactly the free area. The optimum equals the
    visibility graph engine's."""
    from groundplanner.planners.zones.geometry import buffer_footprint
    from groundplanner.planners.zones.synthetic import synthetic_city

    polys, hts, area = synthetic_city(900, seed=3, keep_free=[(1.0, 1.0), (1499.0, 1499.0)])
    keep = [buffer_footprint(p, 5.0, offset="mitre") for p in polys[hts > 8.0]]
    mesh = NavMesh(keep, area)
    nb = np.array(mesh.nb).reshape(-1, 3)
    t, k = np.nonzero(nb < 0)
    mid = (mesh.V[mesh.tri[t, k]] + mesh.V[mesh.tri[t, (k + 1) % 3]]) / 2
    union = shapely.union_all(keep)
    walls = shapely.union_all([union.boundary, area.boundary])
    assert shapely.distance(walls, shapely.points(mid)).max() < 1e-6
    P = mesh.V[mesh.tri]
    tri_area = 0.5 * np.sum((P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1])
                            - (P[:, 1, 1] - P[:, 0, 1]) * (P[:, 2, 0] - P[:, 0, 0]))
    assert tri_area == pytest.approx(area.difference(union).area, rel=1e-9)
    s, g = (1.0, 1.0), (1499.0, 1499.0)
    nav = shortest_path_navmesh(s, g, mesh)
    vis = shortest_path_polygons(s, g, PolygonScene(keep, area))
    assert nav.length_m == pytest.approx(vis.length_m, rel=1e-9)
    line = LineString(nav.vertices)
    for p in polys[hts > 8.0]:
        assert line.distance(p) >= 5.0 - 1e-6


def test_planner_falls_back_to_the_visibility_graph_when_geos_refuses_the_mesh(monkeypatch, caplog):
    """If GEOS cannot triangulate a zone's free space, the zone is still solved exactly by the
    other polygon engine (logged), not lost."""
    from shapely.errors import GEOSException

    from groundplanner.planners import zones
    from groundplanner.planners.zones.geometry import buffer_footprint
    from groundplanner.planners.zones.synthetic import synthetic_city

    polys, hts, area = synthetic_city(100, seed=2, keep_free=[(1.0, 1.0), (499.0, 499.0)])
    keep = [buffer_footprint(p, 3.0, offset="mitre") for p in polys[hts > 10.0]]
    obs = zones.ZoneObstacles(height_m=10.0, circles=np.zeros((0, 3)), circle_ids=(), polygons=tuple(keep),
                              polygon_ids=tuple(str(k) for k in range(len(keep))), kept=(), ignored=())
    want = zones._exact((1.0, 1.0), (499.0, 499.0), obs, area)

    def refuse(*args, **kwargs):
        raise GEOSException("IllegalArgumentException: simulated")

    monkeypatch.setattr(zones, "NavMesh", refuse)
    got = zones._exact((1.0, 1.0), (499.0, 499.0), obs, area)
    assert want.engine == "navmesh" and got.engine == "polygons"
    assert got.length_m == pytest.approx(want.length_m, rel=1e-9)
    assert "visibility graph engine" in caplog.text


def test_tile_pieces_keep_only_their_polygons():
    """A clip or difference can return a GeometryCollection with the lines where shapes touch;
    the triangulation takes polygons only."""
    from shapely.geometry import GeometryCollection

    from groundplanner.planners.zones.navmesh import _polygonal

    g = GeometryCollection([box(0, 0, 1, 1), LineString([(1, 0), (2, 0)]), shapely.Point(3, 3)])
    assert _polygonal(g).equals(box(0, 0, 1, 1))
    assert _polygonal(box(0, 0, 1, 1)).equals(box(0, 0, 1, 1))
    assert _polygonal(LineString([(0, 0), (1, 1)])).is_empty


@pytest.mark.parametrize("clearance_m, quad_segs", [(0.62, 12), (0.62, 38), (0.3, 12), (1.0, 24)])
def test_dense_arcs_of_short_chords_keep_the_optimum(clearance_m, quad_segs):
    """Round offsets with chords of 0.02-0.1 m (issue 20): the orientation tests used an area
    tolerance, so a root one short chord away saw its neighbours as collinear and the search
    found no route (or a longer one). Compared with the visibility graph engine."""
    from groundplanner.planners.zones.geometry import buffer_footprint

    area = box(0, 0, 1000, 1000)
    slab = buffer_footprint(box(480, 200, 520, 800), clearance_m, quad_segs=quad_segs)
    rot = affinity.rotate(buffer_footprint(box(200, 600, 260, 640), clearance_m, quad_segs=quad_segs), 17)
    polys = [slab, rot]
    mesh = NavMesh(polys, area)
    for s, g in [((100, 500), (900, 500)), ((500, 100), (500, 900)), ((300, 150), (700, 850)),
                 ((450, 190), (900, 900)), ((150, 700), (600, 810))]:
        vis = shortest_path_polygons(s, g, PolygonScene(polys, area))
        nav = shortest_path_navmesh(s, g, mesh)
        assert nav is not None, (s, g)
        assert nav.length_m == pytest.approx(vis.length_m, rel=1e-9, abs=1e-6)
        _assert_clear(nav, polys, area)


def test_a_bound_prunes_without_changing_the_optimum():
    polys, area, (s, g) = _random_scene(3)
    mesh = NavMesh(polys, area)
    free = shortest_path_navmesh(s, g, mesh)
    tight = shortest_path_navmesh(s, g, mesh, bound_m=free.length_m)
    assert tight.length_m == pytest.approx(free.length_m, rel=1e-12)
    assert tight.stats["pushed"] <= free.stats["pushed"]
    assert shortest_path_navmesh(s, g, mesh, bound_m=free.length_m * (1 - 1e-6)) is None


@pytest.mark.parametrize("seed", range(0, 45, 4))
def test_a_bound_at_any_slack_returns_the_unbounded_path(seed):
    """The bound only drops nodes whose f exceeds it (pushes, and the chain of single successors,
    which skips the exact f when the path through the interval's left end is short enough): at
    any bound no shorter than the optimum the search returns the very path of the unbounded
    one, vertex for vertex, and below the optimum none."""
    polys, area, pts = _random_scene(seed)
    if len(pts) < 2:
        pytest.skip("no free start/goal drawn")  # pragma: no cover
    s, g = pts
    mesh = NavMesh(polys, area)
    free = shortest_path_navmesh(s, g, mesh)
    if free is None:
        assert shortest_path_navmesh(s, g, mesh, bound_m=1e9) is None
        return
    L = free.length_m
    for bound in (L, L * (1 + 1e-9), L * 1.001, L * 1.05, 2 * L + 1.0):
        tight = shortest_path_navmesh(s, g, mesh, bound_m=bound)
        assert tight is not None, bound / L
        assert np.array_equal(tight.vertices, free.vertices), bound / L
        assert tight.stats["expansions"] <= free.stats["expansions"]
    assert shortest_path_navmesh(s, g, mesh, bound_m=L * (1 - 1e-6)) is None


def _mesh_of_triangles(ring, scale):
    """A NavMesh of the given (t, 3, 2) triangles, its tolerances those of a scene of that scale."""
    mesh = NavMesh.__new__(NavMesh)
    mesh.scale, mesh.tol = float(scale), 1e-9 * float(scale)
    mesh._build(np.asarray(ring, float))
    return mesh


def test_a_point_beyond_a_needles_short_side_is_not_in_it():
    """The tolerance is a distance (1e-9 x scale), not an area: a point 1 m beyond the 2 mm side
    of a 16 m needle on a 5 km scene is 1 m outside it. (The area tolerance tol x scale accepted
    it, eps / |side| = 12.5 m out; such needles are in the 10,000-building city's mesh.)"""
    needle = [(0.0, 0.0), (16.0, -0.001), (16.0, 0.001)]
    mesh = _mesh_of_triangles([needle], 5000.0)
    t_needle = 0
    for q in ((17.0, 0.0), (16.5, 0.0), (16.0 + 1e-4, 0.0), (-0.01, 0.0)):
        assert mesh.triangles_at(q) == [], q
    for q in ((16.0, 0.0), (16.0 + 0.5 * mesh.tol, 0.0), (8.0, 0.0), (0.0, 0.0), (16.0, 0.001)):
        assert mesh.triangles_at(q) == [t_needle], q


@pytest.mark.parametrize("seed", range(6))
def test_triangles_at_with_the_grid_equals_the_scan(seed):
    """The grid index answers exactly what testing every triangle answers (the same ids, in
    ascending order) on points inside, on sides, on vertices, a tolerance in or out of sides and
    outside, of random meshes; and both agree with shapely's distance where it is not a tie."""
    polys, area, _ = _random_scene(seed)
    mesh = NavMesh(polys, area)
    rng = np.random.default_rng(seed)
    V, tri = mesh.V, mesh.tri
    x0, y0, x1, y1 = area.bounds
    pick = rng.integers(0, mesh.nt, 120)
    a, b = V[tri[pick, 0]], V[tri[pick, 1]]
    e = b - a
    nrm = np.c_[e[:, 1], -e[:, 0]] / np.hypot(e[:, 0], e[:, 1])[:, None]   # out of the CCW side
    mid = (a + b) / 2
    pts = np.vstack([rng.uniform((x0 - 20, y0 - 20), (x1 + 20, y1 + 20), (300, 2)),
                     V[rng.integers(0, len(V), 80)], mid,
                     V[tri[pick]].mean(axis=1),
                     mid + 0.5 * mesh.tol * nrm, mid + 3 * mesh.tol * nrm, mid + 1e-3 * nrm])
    scan = [mesh._scan(float(x), float(y)) for x, y in pts]
    mesh._build_grid()
    grid = [mesh.triangles_at(p) for p in pts]
    assert grid == scan
    assert all(g == sorted(g) for g in grid)
    assert sum(map(len, grid)) > len(pts) // 2
    cells = shapely.polygons(V[tri])
    for p, got in zip(pts, grid):
        d = shapely.distance(cells, shapely.Point(p))
        assert set(np.nonzero(d <= 0.5 * mesh.tol)[0]) <= set(got)
        assert set(got) <= set(np.nonzero(d <= 2 * mesh.tol)[0])
    assert mesh.index_nbytes <= mesh.index_nbytes_max


def test_the_grid_is_built_only_from_the_second_search_on():
    polys, area, pts = _random_scene(3)
    mesh = NavMesh(polys, area)
    s, g = pts
    first = shortest_path_navmesh(s, g, mesh)
    assert mesh.index_nbytes == 0                 # one search: start and goal by the scan
    second = shortest_path_navmesh(s, g, mesh)
    assert mesh.index_nbytes > 0
    assert np.array_equal(first.vertices, second.vertices)
