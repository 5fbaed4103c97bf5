"""The mission builder's per-scene geometry (flown.scene_geoms: footprints, shrunk footprints and
their STRtree, kept per tuple of buildings: a batch's orders over a city share one) and the
fence's avoided buildings found through that tree: the same answers as building them for every
order and measuring the distance to every building (issue 16)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from groundplanner.mission import flown
from groundplanner.mission.fence import TOUCH_EPS_M, avoid_distance_m, avoided_buildings
from groundplanner.mission.flown import CLEARANCE_EPS_M, Obstacles, scene_geoms
from groundplanner.scenario import load_mission


def _ref_avoided(sc, track_xy, z_min):
    """The rule of mission.fence, building by building over the whole scene."""
    track = shapely.LineString(track_xy)
    near = avoid_distance_m(sc.order.clearance_h_m)
    out = []
    for b in sc.buildings:
        if not sc.roof_m(b) + sc.order.clearance_v_m > z_min + 1e-6:
            continue
        if b.footprint.distance(track) > near:
            continue
        inner = b.footprint.buffer(-TOUCH_EPS_M)
        if not inner.is_empty and inner.intersects(track):
            continue
        out.append(b)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_avoided_buildings_are_those_of_the_rule(seed, monkeypatch):
    monkeypatch.setattr(flown, "_SCENE_GEOMS", {})
    sc = load_mission("li2022-urban")
    rng = np.random.default_rng(900 + seed)
    x0, y0, x1, y1 = sc.flight_area.bounds
    found = 0
    for _ in range(6):
        n = int(rng.integers(2, 12))
        track = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])
        z_min = float(rng.choice([5.0, 15.0, 25.0, 45.0]))
        got = avoided_buildings(sc, track, z_min)
        want = _ref_avoided(sc, track, z_min)
        assert [b.id for b in got] == [b.id for b in want]
        found += len(want)
    assert found > 0
    # a track passing at about the avoid distance from a footprint: the same verdict both ways
    b = sc.buildings[3]
    far = avoid_distance_m(sc.order.clearance_h_m)
    x, y = b.footprint.bounds[2] + far, b.footprint.bounds[1] - 500.0
    for dx in (-1e-9, 0.0, 1e-9, 0.5):
        track = np.array([[x + dx, y], [x + dx, y + 1000.0]])
        assert [q.id for q in avoided_buildings(sc, track, 1.0)] == [q.id for q in _ref_avoided(sc, track, 1.0)]


def test_scene_geoms_kept_per_tuple_of_buildings(monkeypatch):
    monkeypatch.setattr(flown, "_SCENE_GEOMS", {})
    sc = load_mission("li2022-urban")
    bs = tuple(sc.buildings)
    fps, shrunk, tree = scene_geoms(bs)
    assert [f.equals(b.footprint) for f, b in zip(fps, bs)] == [True] * len(bs)
    assert all(s.equals(shapely.buffer(b.footprint, -CLEARANCE_EPS_M)) for s, b in zip(shrunk, bs))
    again = scene_geoms(bs)
    assert again[0] is fps and again[1] is shrunk and again[2] is tree
    # two orders' obstacles over one scene share them, with their own clearances
    a = Obstacles.of(bs, 5.0, 0.0)
    b = Obstacles.of(bs, 2.0, 1.0)
    assert a.tree is b.tree is tree and a.clearance_h_m == 5.0 and b.clearance_v_m == 1.0
    # a list can change under its id: never kept
    lst = list(bs)
    assert scene_geoms(lst)[2] is not scene_geoms(lst)[2]
    # bounded: the oldest tuple is dropped
    others = [tuple(bs[k:]) for k in range(1, flown.SCENE_GEOMS_MAX + 1)]
    for o in others:
        scene_geoms(o)
    assert len(flown._SCENE_GEOMS) == flown.SCENE_GEOMS_MAX
    assert scene_geoms(bs)[2] is not tree
