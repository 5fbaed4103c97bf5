"""The lower-bound guided Polyanya searches of the certified round offset (navmesh.py:
``DistanceLowerBound``, ``ShrinkingScenes``, ``shortest_path_navmesh(root_h=...)``).

A first exact search from s proves lower bounds of the distance from s at every point of its free
space, valid in every free space inside it; later searches (obstacles refined outwards, the area
cut) run backwards guided by them. Checked: the bounds never exceed the true distance (measured
by separate exact searches to the points), and the guided search returns the unguided shortest
path, bounded or not, on random scenes and a small city."""

import numpy as np
import pytest
import shapely

from groundplanner.planners.zones.navmesh import (DistanceLowerBound, NavMesh, ShrinkingScenes,
                                                  shortest_path_navmesh)
from groundplanner.planners.zones.synthetic import synthetic_city

from .test_navmesh import _random_scene


def _city(n, clearance_m, quad_segs):
    side = int(np.ceil(np.sqrt(n))) * 50.0
    s, g = (1.0, 1.0), (side - 1.0, side - 1.0)
    feet, hts, area = synthetic_city(n, keep_free=[s, g])
    feet = feet[hts > 4.0]
    return feet, list(shapely.buffer(feet, clearance_m, quad_segs=quad_segs)), area, np.array(s), np.array(g)


def _first(polys, area, s, g, reach_m=5.0):
    mesh = NavMesh(polys, area)
    labels = {}
    path = shortest_path_navmesh(s, g, mesh, labels=labels)
    return path, DistanceLowerBound(mesh, labels, s, g, polys, area, reach_m=reach_m)


def _refined(feet, coarse, near_line, clearance_m, reach_m, quad_segs=12):
    """The coarse inscribed offsets with those near the line replaced by finer inscribed ones (which
    contain them: nested vertices on the same circles), as _exact_round's later lower scenes."""
    idx = shapely.STRtree(feet).query(near_line, predicate="dwithin", distance=reach_m)
    out = list(coarse)
    for i in idx:
        out[i] = feet[i].buffer(clearance_m, quad_segs=quad_segs)
        assert out[i].buffer(1e-9).covers(coarse[i])
    return out


def test_bounds_never_exceed_the_distance_in_a_refined_city():
    # the refined scene's corners, head-on ones included (a first version took L - |v t| at
    # corners the search never turned at and overestimated by 230 m on the 10,000-building city)
    feet, coarse, area, s, g = _city(400, 5.0, 2)
    path, bound = _first(coarse, area, s, g)
    fine = _refined(feet, coarse, shapely.LineString(path.vertices), 5.0, 20.0)
    mesh = NavMesh(fine, area)
    fwd = shortest_path_navmesh(s, g, mesh)
    # along the refined scene's shortest path (its bends are what a guided search needs)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(fwd.vertices, axis=0).T))])
    assert np.all(bound.at(fwd.vertices) <= cum + 1e-9)
    # and at corners drawn over the mesh: each against its own exact search from s
    corners = np.nonzero(mesh.corner)[0]
    rng = np.random.default_rng(3)
    for v in rng.choice(corners, 30, replace=False):
        d = shortest_path_navmesh(s, mesh.V[v], mesh)
        if d is not None:
            assert bound.at(mesh.V[v])[0] <= d.length_m + 1e-9


@pytest.mark.parametrize("seed", range(0, 45, 3))
def test_guided_search_equals_the_plain_one_on_random_scenes(seed):
    polys, area, pts = _random_scene(seed)
    if len(pts) < 2:
        pytest.skip("no free start/goal drawn")  # pragma: no cover
    s, g = np.array(pts[0]), np.array(pts[1])
    mesh = NavMesh(polys, area)
    labels = {}
    plain = shortest_path_navmesh(s, g, mesh, labels=labels)
    if plain is None:
        assert labels["length_m"] is None
        with pytest.raises(ValueError):
            DistanceLowerBound(mesh, labels, s, g, polys, area, reach_m=5.0)
        return
    bound = DistanceLowerBound(mesh, labels, s, g, polys, area, reach_m=5.0)
    # a scene inside the first: every obstacle grown by 2 m (mitred, so it holds the original)
    grown = [p.buffer(2.0, join_style="mitre") for p in polys]
    if shapely.union_all(grown).intersects(shapely.MultiPoint([s, g])):
        grown = polys
    m2 = NavMesh(grown, area)
    want = shortest_path_navmesh(s, g, m2)
    back = shortest_path_navmesh(g, s, m2, root_h=bound.for_mesh(m2), start_h=bound.length_m - bound.slack)
    assert (want is None) == (back is None)
    if want is not None:
        assert back.length_m == pytest.approx(want.length_m, rel=1e-9, abs=1e-6)
        tight = shortest_path_navmesh(g, s, m2, bound_m=want.length_m, root_h=bound.for_mesh(m2),
                                      start_h=bound.length_m - bound.slack)
        assert tight is not None and tight.length_m == pytest.approx(want.length_m, rel=1e-9, abs=1e-6)


def test_shrinking_scenes_guide_the_later_searches_and_keep_the_optimum():
    feet, coarse, area, s, g = _city(400, 5.0, 2)
    scenes = ShrinkingScenes(s, g, reach_m=7.5)
    first = scenes.solve(coarse, area)
    fine = _refined(feet, coarse, shapely.LineString(first.vertices), 5.0, 20.0)
    cut = area.intersection(shapely.LineString(first.vertices).buffer(120.0))   # (a corridor: the area cut)
    for polys, region in ((fine, area), (fine, cut)):
        got = scenes.solve(polys, region, inside_first=True)
        want = shortest_path_navmesh(s, g, NavMesh(polys, region))
        assert got.length_m == pytest.approx(want.length_m, rel=1e-9, abs=1e-6)
        assert np.allclose(got.vertices[0], s) and np.allclose(got.vertices[-1], g)
        assert got.stats["guided"] and got.stats["expansions"] < want.stats["expansions"] / 2
    assert scenes.guided == 2
    # a scene the caller does not vouch for is searched plainly
    plain = scenes.solve(coarse, area, inside_first=False)
    assert not plain.stats.get("guided") and scenes.guided == 2


def _zones(n, seed, clearance_m=5.0):
    """A city's higher zone (buildings above 9 m) and lower zone (above 4 m: a superset), coarse
    inscribed offsets as a round zone's first lower scene."""
    side = int(np.ceil(np.sqrt(n))) * 50.0
    s, g = np.array((1.0, 1.0)), np.array((side - 1.0, side - 1.0))
    feet, hts, area = synthetic_city(n, seed=seed, keep_free=[s, g])
    hi = list(shapely.buffer(feet[hts > 9.0], clearance_m, quad_segs=2))
    lo_feet = feet[hts > 4.0]
    lo = list(shapely.buffer(lo_feet, clearance_m, quad_segs=2))
    return lo_feet, hi, lo, area, s, g


@pytest.mark.parametrize("seed", [1, 2])
def test_bounds_of_a_guided_search_never_exceed_the_distance(seed):
    # a lower zone searched from the goal, guided by the higher zone's plain bounds (anchored at
    # the start): its own bounds of the distance from the goal, sound through the guide's upper
    # bounds (a node the guide pruned proves d(t, v) >= L - max(|v s|, U(v)) only), checked
    # against exact searches from the goal, in the scene itself and in one refined inside it
    feet, hi, lo, area, s, g = _zones(300, seed)
    _, guide = _first(hi, area, s, g)
    mesh = NavMesh(lo, area)
    labels = {}
    back = shortest_path_navmesh(g, s, mesh, root_h=guide.for_mesh(mesh), start_h=guide.length_m - guide.slack,
                                 labels=labels)
    plain = shortest_path_navmesh(s, g, mesh)
    assert back.length_m == pytest.approx(plain.length_m, rel=1e-9, abs=1e-6)
    assert labels["guided"] and not labels["capped"]
    with pytest.raises(ValueError):   # (a guided search's labels alone prove no bound off its band)
        DistanceLowerBound(mesh, labels, g, s, lo, area, reach_m=7.5)
    own = DistanceLowerBound(mesh, labels, g, s, lo, area, reach_m=7.5, guide=guide)
    fine = _refined(feet, lo, shapely.LineString(plain.vertices), 5.0, 20.0)
    # the labels read as a plain search's (off its band L - |v s|) overestimate: what the guide's
    # upper bounds are for
    naive = DistanceLowerBound(mesh, dict(labels, guided=False), g, s, lo, area, reach_m=7.5)
    over = 0
    rng = np.random.default_rng(seed)
    hi_mesh = NavMesh(hi, area)
    for polys in (lo, fine):
        m = mesh if polys is lo else NavMesh(polys, area)
        corners = np.nonzero(m.corner)[0]
        for v in m.V[rng.choice(corners, 60 if polys is lo else 15, replace=False)]:
            d = shortest_path_navmesh(g, v, m)
            if d is not None:
                assert own.at(v)[0] <= d.length_m + 1e-9
                over += polys is lo and naive.at(v)[0] > d.length_m + 1e-6
                # and the upper bounds of the plain guide are paths: never below its distance
                dh = shortest_path_navmesh(s, v, hi_mesh)
                assert guide.upper_at(v)[0] >= dh.length_m - 1e-9
    assert over > 0
    # the bound is useful: at the route's own vertices (exact labels there) it is the distance
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(back.vertices, axis=0).T))])
    assert np.all(own.at(back.vertices) <= cum + 1e-9)


@pytest.mark.parametrize("mode", ["close", "own"])
@pytest.mark.parametrize("seed", [1, 4])
def test_scenes_guided_by_a_higher_zone_keep_every_route(seed, mode, monkeypatch):
    # ShrinkingScenes(guide=...) gives the plain searches' routes in each scene of a refinement
    # sequence, whether its later searches are guided by the guide or by its own bounds
    monkeypatch.setattr(ShrinkingScenes, "GUIDE_CLOSE", 1.0 if mode == "close" else -1.0)
    # (a guide of fewer buildings than the first scene: its distances differ, so the guided search
    # is not cut short at the default share of the guide's expansions here)
    monkeypatch.setattr(ShrinkingScenes, "GUIDE_MAX_SHARE", 2.0)
    feet, hi, lo, area, s, g = _zones(300, seed)
    higher = ShrinkingScenes(s, g, reach_m=7.5)
    higher.solve(hi, area)
    scenes = ShrinkingScenes(s, g, reach_m=7.5, guide=higher.first)
    first = scenes.solve(lo, area)
    want = shortest_path_navmesh(s, g, NavMesh(lo, area))
    assert first.length_m == pytest.approx(want.length_m, rel=1e-9, abs=1e-6)
    assert first.stats["guided"] and first.stats["expansions"] < want.stats["expansions"]
    assert scenes.guide_use == mode
    fine = _refined(feet, lo, shapely.LineString(first.vertices), 5.0, 20.0)
    cut = area.intersection(shapely.LineString(first.vertices).buffer(150.0))
    for polys, region in ((fine, area), (fine, cut)):
        got = scenes.solve(polys, region, inside_first=True)
        want = shortest_path_navmesh(s, g, NavMesh(polys, region))
        assert got.length_m == pytest.approx(want.length_m, rel=1e-9, abs=1e-6)
        assert np.allclose(got.vertices[0], s) and np.allclose(got.vertices[-1], g)
        assert got.stats["guided"]


def test_a_guide_far_from_the_scene_is_given_up():
    # the guide's own expansions cap the guided search: a guide whose distances are far below the
    # scene's (here: no obstacles at all) saves nothing, and the plain search runs instead
    feet, hi, lo, area, s, g = _zones(300, 1)
    empty = ShrinkingScenes(s, g, reach_m=7.5)
    empty.solve([], area)
    scenes = ShrinkingScenes(s, g, reach_m=7.5, guide=empty.first)
    got = scenes.solve(lo, area)
    want = shortest_path_navmesh(s, g, NavMesh(lo, area))
    assert scenes.guide_use == "capped" and not got.stats.get("guided")
    assert got.length_m == pytest.approx(want.length_m, rel=1e-9, abs=1e-6)
    assert scenes.first is not None and not scenes.first.guided


def test_a_new_corner_seen_in_its_vertex_triangle_is_seen():
    # DistanceLowerBound takes a new corner's bound through a vertex of the first mesh it sees;
    # the quick test (the corner lies in a triangle of that vertex) never calls a blocked segment
    # free: no such segment meets an obstacle's interior (the obstacle shrunk by 1 um: shapely's
    # own test sees crossings of 1e-14 m where a vertex lies on a side within rounding)
    feet, coarse, area, s, g = _city(300, 5.0, 2)
    path, bound = _first(coarse, area, s, g)
    fine = _refined(feet, coarse, shapely.LineString(path.vertices), 5.0, 30.0)
    m = NavMesh(fine, area)
    xy = m.V[np.nonzero(m.corner)[0]]
    dist, idx = bound.tree.query(xy, k=2, distance_upper_bound=bound.reach_m)
    rows, cols = np.nonzero(np.isfinite(dist) & (dist[:, :1] > bound.tol))
    ui, v = idx[rows, cols], xy[rows]
    quick = bound._in_own_triangle(ui, v)
    assert quick.sum() > 0.5 * len(ui)       # (most new corners: no shapely test needed)
    segs = shapely.linestrings(np.stack([bound.xy[ui[quick]], v[quick]], axis=1))
    si, oi = bound.obstacle_tree.query(segs, predicate="intersects")
    inner = shapely.buffer(bound.obstacles[oi], -1e-6)
    assert np.all(shapely.length(shapely.intersection(segs[si], inner)) <= 1e-9)
    assert np.all(bound._sees(ui, v)[quick])


def test_vertices_found_by_their_coordinates_are_the_trees_neighbours():
    # DistanceLowerBound._near finds the points that are vertices of its mesh (to the bit) by
    # their sorted coordinates and asks the KD-tree for the others only: the same bounds as the
    # tree for every point, vertices of the first mesh, new corners and points off the mesh
    feet, coarse, area, s, g = _city(300, 5.0, 2)
    path, bound = _first(coarse, area, s, g)
    fine = _refined(feet, coarse, shapely.LineString(path.vertices), 5.0, 30.0)
    m = NavMesh(fine, area)
    rng = np.random.default_rng(5)
    xy = np.vstack([m.V[np.nonzero(m.corner)[0]], bound.xy[rng.choice(len(bound.xy), 200)] + 1e-3,
                    rng.uniform(0.0, area.bounds[2], (200, 2))])
    same_vertex = (bound.tree.query(xy, k=1)[0] == 0.0)
    assert 0.2 * len(xy) < same_vertex.sum() < len(xy)    # (both kinds of point asked)

    def by_tree(self, q):
        k = min(self.neighbours, len(self.xy))
        dist, idx = self.tree.query(q, k=k, distance_upper_bound=self.reach_m)
        dist, idx = dist.reshape(len(q), k), idx.reshape(len(q), k)
        return dist, idx, dist[:, 0] <= self.tol

    got_at, got_up = bound.at(xy), bound.upper_at(xy)
    bound._near = by_tree.__get__(bound)
    assert np.array_equal(got_at, bound.at(xy))
    assert np.array_equal(got_up, bound.upper_at(xy))
