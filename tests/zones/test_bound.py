"""Zones skipped by their lower bound (zones.zone_lower_bounds) and zones searched inside the
ellipse a lower zone's route bounds (zones._ellipse_area): the chosen height and route are
those of the search of every zone in its whole area, on random cities, vehicles and orders; and
the caches of a scene (zones.cache.SceneCache) give the same plans as planning without them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shapely.geometry import box

from groundplanner.planners import zones
from groundplanner.planners.zones.cache import SceneCache
from groundplanner.planners.zones.synthetic import synthetic_city
from groundplanner.scenario.model import Building, Delivery
from groundplanner.vehicles import load_vehicle

from .conftest import li2022_scenario


def city(seed: int, n: int = 30, *, vehicle=None, clearance_m: float = 5.0, **order):
    """A random city of n footprints, pads in opposite corners (random offsets), 5 m clearance."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n))) * 50.0
    s = (10.0 + rng.uniform(0, 20), 10.0 + rng.uniform(0, 20))
    g = (side - 10.0 - rng.uniform(0, 20), side - 10.0 - rng.uniform(0, side / 2))
    polys, hts, area = synthetic_city(n, seed=seed, keep_free=[s, g])
    b = tuple(Building(id=f"b{k}", footprint=p, height_m=float(h), index=k) for k, (p, h) in enumerate(zip(polys, hts)))
    sc = li2022_scenario(clearance_h_m=clearance_m, **order)
    o = sc.order
    o = dataclasses.replace(o, pickup=dataclasses.replace(o.pickup, x_m=s[0], y_m=s[1]),
                            dropoff=dataclasses.replace(o.dropoff, x_m=g[0], y_m=g[1]),
                            vehicle=vehicle if vehicle is not None else o.vehicle)
    return dataclasses.replace(sc, buildings=b, name=f"city-{seed}", flight_area=box(*area.bounds), order=o)


def same_plan(a, b) -> None:
    assert a.flight_height_m == b.flight_height_m
    assert a.energy_j == b.energy_j
    np.testing.assert_array_equal(a.points_m, b.points_m)
    rows_a = {r["height_m"]: r for r in a.table}
    for r in b.table:   # every zone the bounded search searched is priced as in the full search
        if r.get("searched") and r["feasible"]:
            assert rows_a[r["height_m"]]["route_energy_j"] == r["route_energy_j"]


# mitre offsets (fast) but for two cases with the certified round offset
CASES = [
    (1, {"offset": "round"}), (2, {"return_to_launch": True, "payload_kg": 1.0}),
    (3, {"delivery": Delivery(action="winch", hover_s=20.0, winch_height_m=8.0)}),
    (4, {"vehicle": "wu2025-multirotor"}), (5, {"vehicle": "wu2025-multirotor", "return_to_launch": True}),
    (6, {"vehicle": "dji-m100"}), (7, {"offset": "round"}), (8, {"vehicle": "dji-m100", "payload_kg": 0.5}),
]


@pytest.mark.parametrize("seed,order", CASES)
def test_bounded_search_chooses_what_the_exhaustive_search_chooses(seed, order):
    order = dict(order)
    veh = order.pop("vehicle", None)
    offset = order.pop("offset", "mitre")
    sc = city(seed, vehicle=load_vehicle(veh) if veh else None, **order)
    full = zones.plan(sc, exhaustive=True, offset=offset)
    bounded = zones.plan(sc, offset=offset)
    same_plan(full, bounded)
    assert full.extras["zones_skipped"] == 0 and len(bounded.table) == len(full.table)
    assert not any(r.get("search_ellipse_m") for r in full.table)
    cut = [r for r in bounded.table if r.get("search_ellipse_m")]
    # (the certified round offset refines its obstacles per zone: no ellipse there)
    assert bool(cut) == (offset == "mitre"), "a zone searched inside a lower zone's ellipse"
    rows = {r["height_m"]: r for r in full.table}
    for r in bounded.table:
        # the bound is below the zone's energy wherever the full search priced it
        full_row = rows[r["height_m"]]
        if full_row["feasible"]:
            assert r["energy_lower_bound_j"] <= full_row["route_energy_j"] * (1 + 1e-12)
        if not r["searched"]:
            assert r["feasible"] is None and "not searched" in r["reason"]


def test_the_bound_skips_zones_on_a_city():
    sc = city(11, n=64)
    r = zones.plan(sc, offset="mitre")
    assert r.extras["zones_skipped"] > 0
    assert r.extras["zones_searched"] + r.extras["zones_skipped"] == len(r.table)


def test_no_bound_in_wind_every_zone_searched():
    from groundplanner.energy.wind import Wind

    sc = city(3)
    sc = sc.with_order(wind=Wind.steady(4.0, 30.0))
    r = zones.plan(sc, offset="mitre")
    assert r.extras["zones_skipped"] == 0 and "wind" in r.extras["zone_bound"]


def plan(sc, **kw):
    return zones.plan(sc, exhaustive=True, offset="mitre", **kw)


def test_a_cache_kept_between_orders_gives_the_same_plans():
    """Two orders over one scene with one cache: the second takes the meshes of the first
    (hits), and both plans equal those planned without a kept cache."""
    sc1 = city(21, n=25)
    sc2 = dataclasses.replace(sc1, order=dataclasses.replace(
        sc1.order, pickup=dataclasses.replace(sc1.order.pickup, x_m=sc1.order.pickup.x_m + 3.0)))
    cache = SceneCache()
    a1, a2 = plan(sc1, cache=cache), plan(sc2, cache=cache)
    assert cache.hits >= len(a2.table) - 1   # every polygon zone of the second order from the cache
    same_plan(plan(sc1), a1)
    same_plan(plan(sc2), a2)
    # another scene clears the cache: no mesh of the first city answers for the second
    other = city(22, n=25)
    same_plan(plan(other), plan(other, cache=cache))


def test_the_mesh_cache_is_bounded():
    sc = city(21, n=25)
    cache = SceneCache(max_meshes=2)
    plan(sc, cache=cache)
    assert cache.meshes_kept == 2
    cache = SceneCache(max_mesh_mb=0.0)
    plan(sc, cache=cache)
    assert cache.meshes_kept == 0


# ---- length bounds (zones.LengthBound): a zone searched only for a path short enough to win ----

def test_length_bounded_searches_and_higher_zones_rule_zones_out_exactly(monkeypatch):
    """On a dense city (8 m clearance) the lower zones lose by their length: some are searched
    only up to the length that could still win and have no such path, some are not searched
    because a higher zone's path (a subset of their obstacles) is already longer; the choice is
    the exhaustive search's, and every zone ruled out is one the exhaustive search prices above
    the chosen route."""
    # the probe and the pairs as on a city (this one is small enough for the plain bound order)
    monkeypatch.setattr(zones, "PROBE_MIN_KEPT", 0)
    sc = city(46, n=49, clearance_m=8.0)
    full = zones.plan(sc, exhaustive=True, offset="mitre")
    bounded = zones.plan(sc, offset="mitre")
    same_plan(full, bounded)
    rows = {r["height_m"]: r for r in full.table}
    out = [r for r in bounded.table if r.get("search_bound_m") is not None and r["feasible"] is None]
    kinds = {r["searched"] for r in out}
    assert kinds == {True, False}, "both a bounded search without a path and a zone a higher one rules out"
    for r in out:
        ref = rows[r["height_m"]]
        if ref["feasible"]:   # (a walled-in zone has no path of any length)
            assert ref["route_energy_j"] > bounded.energy_j
            # its path between the pads is longer than the bound says a winner could be
            assert ref["horizontal_length_m"] > r["search_bound_m"]
        assert ("no path of at most" in r["reason"]) if r["searched"] else ("higher zone" in r["reason"])
    assert bounded.extras["zones_searched"] + bounded.extras["zones_skipped"] == len(bounded.table)
    assert bounded.extras["zones_searched"] < full.extras["zones_searched"]


@pytest.mark.parametrize("seed,order", [(1, {}), (2, {"return_to_launch": True, "payload_kg": 1.0}),
                                        (4, {"vehicle": "wu2025-multirotor"}), (6, {"vehicle": "dji-m100"}),
                                        (3, {"delivery": Delivery(action="winch", hover_s=20.0, winch_height_m=8.0)})])
def test_a_longer_path_costs_at_least_the_bound_plus_its_extra_metres(seed, order):
    """What LengthBound rests on: every zone's route energy is at least its straight-line bound
    plus the cruise energy per metre times the metres its priced polyline is longer than the
    straight line (zones.zone_bound_terms), on random cities, vehicles, return legs, winch."""
    order = dict(order)
    veh = order.pop("vehicle", None)
    sc = city(seed, vehicle=load_vehicle(veh) if veh else None, **order)
    full = zones.plan(sc, exhaustive=True, offset="mitre")
    heights = [r["height_m"] for r in full.table]
    bounds, rates, why = zones.zone_bound_terms(sc, heights)
    assert bounds is not None, why
    d = float(np.hypot(*np.subtract(sc.order.dropoff.xy, sc.order.pickup.xy)))
    for r, b, c in zip(full.table, bounds, rates):
        if r["feasible"]:
            assert c > 0
            assert r["route_energy_j"] >= (b + c * (r["flown_length_m"] - d)) * (1 - 1e-12)


def test_length_bound_core_max_is_where_the_energy_reaches_the_best():
    lb = zones.LengthBound(best_j=1000.0, bound_j=900.0, per_m_j=2.0, straight_m=100.0,
                           lower_zone=(800.0, 4.0))
    s, g = np.array([0.0, 0.0]), np.array([100.0, 0.0])
    assert lb.core_max_m(s, s, g, g) == pytest.approx(150.0)
    # access legs count against it; the next lower zone's bound widens the search only
    assert lb.core_max_m(s, np.array([3.0, 4.0]), g, g) == pytest.approx(145.0)
    assert lb.search_m(s, s, g, g) == pytest.approx(150.0)
    lb2 = dataclasses.replace(lb, lower_zone=(700.0, 2.0))
    assert lb2.search_m(s, s, g, g) == pytest.approx(250.0)
    # a higher zone's path (or a bound it exceeds) rules the zone out only between the same points
    hi = dataclasses.replace(lb, higher=((s, g, 151.0, False),))
    assert hi.rules_out(s, g, 150.0) == 151.0
    assert hi.rules_out(s, np.array([100.0, 1.0]), 150.0) is None
    assert dataclasses.replace(lb, higher=((s, g, 150.0, False),)).rules_out(s, g, 150.0) is None
    assert dataclasses.replace(lb, higher=((s, g, 150.0, True),)).rules_out(s, g, 150.0) == 150.0


def test_whole_area_meshes_of_a_batch_cache_give_the_same_plans():
    """A batch worker's cache searches every zone on the whole area's mesh (kept for the next
    orders); the plans are those of the ellipse meshes of one plan and of the exhaustive search."""
    sc1 = city(46, n=49, clearance_m=8.0)
    sc2 = dataclasses.replace(sc1, order=dataclasses.replace(
        sc1.order, dropoff=dataclasses.replace(sc1.order.dropoff, x_m=sc1.order.dropoff.x_m - 40.0)))
    cache = SceneCache(whole_area=True)
    for sc in (sc1, sc2):
        kept = zones.plan(sc, offset="mitre", cache=cache)
        assert not any(r.get("search_ellipse_m") for r in kept.table)
        same_plan(zones.plan(sc, offset="mitre"), kept)
        same_plan(zones.plan(sc, offset="mitre", exhaustive=True), kept)
    assert cache.hits > 0


@pytest.mark.parametrize("seed,order", [(2, {"return_to_launch": True, "payload_kg": 1.0}), (6, {"vehicle": "dji-m100"}),
                                        (3, {"delivery": Delivery(action="winch", hover_s=20.0, winch_height_m=8.0)})])
def test_bounds_kept_for_a_batch_are_the_bounds_of_each_order(seed, order):
    """A batch's cache keeps each zone's bound as affine in the pads' distance (computed once per
    vehicle, payload and pads' heights): for every order it is the order's own bound, and a
    short leg (below the cruise ramp's length) is computed directly."""
    order = dict(order)
    veh = order.pop("vehicle", None)
    sc = city(seed, vehicle=load_vehicle(veh) if veh else None, **order)
    from groundplanner.planners.zones.heights import zone_heights

    heights = zone_heights(sc)
    cache = SceneCache().bind(sc)
    o = sc.order
    for dx, dy in ((0.0, 0.0), (-60.0, 13.0), (-150.0, -95.0)):
        sc2 = dataclasses.replace(sc, order=dataclasses.replace(
            o, dropoff=dataclasses.replace(o.dropoff, x_m=o.dropoff.x_m + dx, y_m=o.dropoff.y_m + dy)))
        direct = zones.zone_bound_terms(sc2, heights)
        kept = zones.zone_bound_terms(sc2, heights, cache=cache)
        np.testing.assert_allclose(kept[0], direct[0], rtol=1e-10)
        np.testing.assert_allclose(kept[1], direct[1], rtol=1e-10)
    assert len(cache._memo["bound terms"]) == 1
    v = sc.vehicle
    near = dataclasses.replace(o, dropoff=dataclasses.replace(o.dropoff, x_m=o.pickup.x_m + 0.5 * v.cruise_speed_mps ** 2
                                                              / v.max_accel_mps2, y_m=o.pickup.y_m))
    sc3 = dataclasses.replace(sc, order=near)
    assert zones.zone_bound_terms(sc3, heights, cache=cache) == zones.zone_bound_terms(sc3, heights)


def test_small_scenes_search_in_bound_order_and_choose_as_the_probe_order_does(monkeypatch):
    """Below PROBE_MIN_KEPT buildings the zones are searched in the order of their bound (no probe,
    no pairs): the same choice as with them and as the exhaustive search, fewer zones searched."""
    assert zones._search_order([10.0, 20.0, 30.0], [3.0, 1.0, 2.0], [5, 3, 1]) == [1, 2, 0]
    sc = city(46, n=49, clearance_m=8.0)
    plain = zones.plan(sc, offset="mitre")
    monkeypatch.setattr(zones, "PROBE_MIN_KEPT", 0)
    probed = zones.plan(sc, offset="mitre")
    for other in (probed, zones.plan(sc, exhaustive=True, offset="mitre")):
        assert plain.flight_height_m == other.flight_height_m and plain.energy_j == other.energy_j
        np.testing.assert_array_equal(plain.points_m, other.points_m)
