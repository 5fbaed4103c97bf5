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
