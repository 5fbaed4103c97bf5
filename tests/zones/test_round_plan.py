"""The certified round offset under length bounds (issue 20, zones/round_plan.py): a zone is
searched only for a route short enough to win, its certified lower bound rules lower zones out,
and the plan chooses what the search of every zone in full chooses."""

from __future__ import annotations

import numpy as np
import pytest

from groundplanner.planners import zones
from groundplanner.planners.zones.geometry import buffer_footprint
from groundplanner.planners.zones.heights import ZoneObstacles
from groundplanner.planners.zones.round_plan import exact_round
from groundplanner.planners.zones.synthetic import synthetic_city

from .test_bound import city


def _zone(seed: int = 1, zone_m: float = 10.0, n: int = 36, c: float = 5.0):
    polys, hts, area = synthetic_city(n, seed=seed, keep_free=[(1.0, 1.0), (299.0, 299.0)])
    feet = [f for f in polys[hts > zone_m]]
    obs = ZoneObstacles(zone_m, np.zeros((0, 3)), (), tuple(buffer_footprint(f, c) for f in feet),
                        tuple(str(i) for i in range(len(feet))), (), (), tuple(feet), c, "round")
    return np.array([1.0, 1.0]), np.array([299.0, 299.0]), obs, area


@pytest.mark.parametrize("seed", [1, 2])
def test_a_bound_gives_the_same_route_or_a_proof_that_none_is_that_short(seed):
    s, g, obs, area = _zone(seed)
    full = exact_round(s, g, obs, area, [])
    assert full.path is not None
    L, lower = full.path.length_m, full.path.stats["offset_lower_length_m"]
    assert lower <= L <= lower * (1 + full.path.stats["offset_gap_pct"] / 100.0) + 1e-9
    # a bound above the route: the route found without it (same lower routes, same corridor)
    within = exact_round(s, g, obs, area, [], bound_m=1.002 * L)
    np.testing.assert_allclose(within.path.vertices, full.path.vertices)
    assert within.path.stats["offset_gap_pct"] == pytest.approx(full.path.stats["offset_gap_pct"])
    # below the certified lower bound: no route, and nothing claimed beyond the bound
    short = exact_round(s, g, obs, area, [], bound_m=0.998 * lower)
    assert short.path is None and short.lower_m is None
    # stopped: a lower bound above stop_m, never above the full search's lower bound
    stopped = exact_round(s, g, obs, area, [], bound_m=1.002 * L, stop_m=0.999 * lower)
    assert stopped.path is None and 0.999 * lower < stopped.lower_m <= lower + 1e-9
    # a known route (a lower zone's) as upper bound: a route certified as well, as short
    up = exact_round(s, g, obs, area, [], upper_m=L)
    assert up.path is not None and up.path.stats["offset_gap_pct"] <= full.path.stats["offset_gap_pct"] + 0.05
    assert up.path.length_m <= L * (1 + 5e-4) and up.path.stats["offset_lower_length_m"] <= L
    # an upper bound that is none (below L*): the search falls back and still finds the route
    wrong = exact_round(s, g, obs, area, [], upper_m=0.99 * lower)
    np.testing.assert_allclose(wrong.path.vertices, full.path.vertices)


def test_a_round_zone_bounds_lower_zones_by_its_certified_lower_bound_not_its_route():
    """A round zone's route is up to the tolerance longer than the shortest route round the round
    offset: what a lower zone's path is at least is the certified lower bound."""
    q = (np.zeros(2), np.ones(2))
    z = zones.ZonePlan(height_m=20.0, obstacles=None, method="exact", core=(*q, 100.0), access=q)
    assert zones._length_fact(z)[2:] == (100.0, False)
    z.core_lower_m = 99.97
    assert zones._length_fact(z)[2:] == (99.97, False)
    z.core, z.core_lower_m, z.bounded_out = None, None, ("lower bound", 120.0)
    assert zones._length_fact(z)[2:] == (120.0, False) and zones._was_searched(z)


@pytest.mark.parametrize("seed,n,clearance_m", [(3, 64, 5.0), (9, 36, 10.0)])
def test_bounded_round_plan_chooses_what_the_search_of_every_zone_chooses(monkeypatch, seed, n, clearance_m):
    """With the probe and the pairs (as on a city), length bounds and ellipses, the certified
    round offset chooses the zone and route of the exhaustive round search; every zone searched
    in both is within the certified tolerances of each other, and every zone left out or proved
    out is priced above the chosen route by the exhaustive search."""
    monkeypatch.setattr(zones, "PROBE_MIN_KEPT", 0)
    sc = city(seed, n=n, clearance_m=clearance_m)
    full = zones.plan(sc, exhaustive=True, offset="round")
    bounded = zones.plan(sc, offset="round")
    assert bounded.flight_height_m == full.flight_height_m
    rows = {r["height_m"]: r for r in full.table}
    sel = next(r for r in bounded.table if r["selected"])
    ref = rows[sel["height_m"]]
    tol = (ref["offset_length_tolerance_pct"] + sel["offset_length_tolerance_pct"]) / 100.0
    assert abs(sel["horizontal_length_m"] - ref["horizontal_length_m"]) <= tol * ref["horizontal_length_m"] + 1e-9
    assert bounded.energy_j == pytest.approx(full.energy_j, rel=1e-3)
    proved_out = 0
    for r in bounded.table:
        f = rows[r["height_m"]]
        if r.get("feasible"):
            assert f["feasible"]
            t = (f["offset_length_tolerance_pct"] + r["offset_length_tolerance_pct"]) / 100.0
            assert abs(r["horizontal_length_m"] - f["horizontal_length_m"]) <= t * f["horizontal_length_m"] + 1e-9
        elif r.get("feasible") is None:   # left out or proved out: it cannot win
            proved_out += r.get("search_bound_m") is not None
            if f["feasible"]:   # (else walled in: no route of any length)
                assert f["route_energy_j"] > full.energy_j
                if r.get("search_bound_m") is not None:
                    assert f["horizontal_length_m"] > r["search_bound_m"] * (1 - 1e-9)
    assert proved_out, "no zone was proved out by its length bound"
    assert bounded.extras["zones_searched"] < full.extras["zones_searched"]


@pytest.mark.parametrize("seed,n", [(3, 64), (4, 49)])
def test_guided_first_searches_change_no_route(monkeypatch, seed, n):
    """The first lower searches guided by a higher zone's distance bounds (round_plan.Guides,
    navmesh.ShrinkingScenes(guide=...)) give every zone the route, the certified tolerance and
    the energy the plain searches give."""
    from groundplanner.planners.zones import round_plan

    monkeypatch.setattr(zones, "PROBE_MIN_KEPT", 0)
    used = []
    real = round_plan.ShrinkingScenes

    class Counting(real):
        def solve(self, *a, **k):
            out = real.solve(self, *a, **k)
            if self.searches == 1 and self.guide_use is not None:
                used.append(self.guide_use)
            return out

    monkeypatch.setattr(round_plan, "ShrinkingScenes", Counting)
    sc = city(seed, n=n, clearance_m=5.0)
    guided = zones.plan(sc, offset="round")
    monkeypatch.setattr(round_plan, "guides_for", lambda cache: None)
    plain = zones.plan(sc, offset="round")
    assert used, "no zone's first search was guided"
    assert guided.flight_height_m == plain.flight_height_m
    assert np.allclose(guided.points_m, plain.points_m, atol=1e-6)
    assert guided.energy_j == pytest.approx(plain.energy_j, rel=1e-12)
    for a, b in zip(guided.table, plain.table):
        assert a["height_m"] == b["height_m"] and a.get("feasible") == b.get("feasible")
        if a.get("feasible"):
            assert a["horizontal_length_m"] == pytest.approx(b["horizontal_length_m"], rel=1e-9)
            assert a["offset_length_tolerance_pct"] == pytest.approx(b["offset_length_tolerance_pct"], abs=1e-9)


def test_a_guide_avoiding_too_few_of_the_zones_buildings_is_not_tried():
    # round_plan.Guides.pick: a higher zone whose free space holds this zone's, but which avoids
    # fewer than GUIDE_MIN_SHARE of its buildings (the probe for the lowest zones of a city), is
    # not tried: its bounds are too far below this zone's distances to guide a search
    import shapely
    from types import SimpleNamespace

    from groundplanner.planners.zones import round_plan

    area = shapely.box(0.0, 0.0, 100.0, 100.0)
    s, g = np.array([1.0, 1.0]), np.array([99.0, 99.0])
    ids = frozenset(range(100))
    guides = round_plan.Guides()

    def guide(n, length_m):
        b = SimpleNamespace(s=s, tol=1e-9, length_m=length_m)
        return round_plan.ZoneGuide(b, (), frozenset(range(n)), 5.0, b"", area)

    far = guide(int(round_plan.GUIDE_MIN_SHARE * 100) - 1, 150.0)
    guides.add(far)
    assert guides.pick(s, g, ids, 5.0, b"", area) is None
    near = guide(int(round_plan.GUIDE_MIN_SHARE * 100), 140.0)
    guides.add(near)
    assert guides.pick(s, g, ids, 5.0, b"", area) is near
