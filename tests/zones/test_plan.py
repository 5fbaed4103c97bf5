"""plan(): zones, energy per zone, the 3D route, errors, plot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shapely.geometry import LineString, Point, box

from groundplanner.energy import cruise_energy_j, vertical_energy_j
from groundplanner.energy.wind import Wind
from groundplanner.errors import InfeasibleError, InputError
from groundplanner.planners import zones
from groundplanner.scenario.model import Building, Delivery, NoFlyZone

from .conftest import GOAL, START, TABLE7, circles_at, li2022_scenario


@pytest.fixture(scope="module")
def route(li2022):
    """Every zone searched: the paper's per-zone tables (Tables 7-8) need all of them."""
    return zones.plan(li2022, exhaustive=True)


def test_the_bounded_search_chooses_the_papers_zone_and_route(li2022, route):
    bounded = zones.plan(li2022)
    assert bounded.flight_height_m == route.flight_height_m and bounded.energy_j == route.energy_j
    np.testing.assert_array_equal(bounded.points_m, route.points_m)
    skipped = [r for r in bounded.table if not r["searched"]]
    assert skipped and bounded.extras["zones_skipped"] == len(skipped)
    full = {r["height_m"]: r for r in route.table}
    for r in skipped:   # each zone left out costs more than the chosen route, as its bound says
        assert full[r["height_m"]]["route_energy_j"] >= r["energy_lower_bound_j"] > bounded.energy_j


def test_zones_are_the_papers_plus_the_straight_line(route):
    assert [r["height_m"] for r in route.table] == [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    assert [r["buildings_ignored"] for r in route.table] == [6, 9, 14, 16, 19, 20]  # 002 section 5.2.1
    assert all(r["feasible"] for r in route.table)


def test_minimum_energy_zone_is_chosen(route):
    totals = [r["route_energy_j"] for r in route.table]
    k = int(np.argmin(totals))
    assert route.flight_height_m == route.table[k]["height_m"] == 10.0
    assert int(np.argmin([r["total_energy_j"] for r in route.table])) == k  # eqs. 5-8 alone agree
    assert route.table[k]["selected"] and sum(r["selected"] for r in route.table) == 1
    assert route.energy_j == pytest.approx(totals[k], rel=1e-12)
    for r in route.table:
        assert r["route_energy_j"] == pytest.approx(r["total_energy_j"] + r["ramp_energy_j"], rel=1e-12)
        assert r["ramp_energy_j"] > 0 and r["ramp_time_s"] > 0


def test_ramp_energy_matches_a_fine_integration_of_the_speed_profile(li2022):
    """Trapezoidal profile at a = 2 m/s^2, integrated on 200,000 samples (independent of the
    Gauss-Legendre ramps), minus the instant-speed energy."""
    from groundplanner.planners.zones.route3d import ramp_energy_j, ramp_time_s

    model = li2022.vehicle.energy(0.0)
    for length, v in ((2387.0, 15.0), (40.0, 15.0), (10.0, 5.0)):
        def power(s):
            return model.power_w(s, np.zeros_like(s), 20.0)

        a = 2.0
        t_ramp = min(v / a, np.sqrt(length / a))
        vpk = a * t_ramp
        t_total = 2 * t_ramp + max(0.0, length - vpk * t_ramp) / v
        t = np.linspace(0.0, t_total, 200_001)
        speed = np.minimum(np.minimum(a * t, vpk), a * (t_total - t))
        ramped = (getattr(np, "trapezoid", None) or np.trapz)(power(speed), t)  # numpy < 2 has trapz
        instant = length / v * float(power(np.array([v]))[0])
        assert ramp_energy_j(power, length, v, a, breaks_mps=(10.0,)) == pytest.approx(ramped - instant, rel=1e-4,
                                                                      abs=1e-3)
        assert ramp_time_s(length, v, a) == pytest.approx(t_total - length / v, rel=1e-9)


def test_table_rows_are_consistent_with_the_energy_module(li2022, route):
    model = li2022.vehicle.energy(0.0)
    for row in route.table:
        h = row["height_m"]
        up = vertical_energy_j(model, 10.0, 10.0 + h, 5.0)
        down = vertical_energy_j(model, 10.0 + h, 10.0, 5.0)
        assert row["takeoff_energy_j"] == pytest.approx(up, rel=1e-12)
        assert row["landing_energy_j"] == pytest.approx(down, rel=1e-12)
        cruise = cruise_energy_j(model, row["flown_length_m"], 15.0, 10.0 + h)
        assert row["horizontal_energy_j"] == pytest.approx(cruise, rel=1e-9)
        assert row["total_energy_j"] == pytest.approx(up + down + cruise, rel=1e-9)
        assert row["flown_length_m"] >= row["horizontal_length_m"] - 1e-9
        if h in TABLE7:
            assert row["paper_length_m"] == TABLE7[h][0] and row["paper_pso_length_m"] == TABLE7[h][1]
            # (None: the eq. 9 chain needs the fence margin li2022-urban's edge buildings leave no room for)
            assert row["voronoi_length_m"] is None or row["voronoi_length_m"] >= row["horizontal_length_m"] - 1e-6


def test_route_shape_roles_times_speeds(li2022, route):
    p, roles = route.points_m, route.roles
    assert roles[0] == "pickup" and roles[1] == "climb" and roles[-2] == "descend" and roles[-1] == "dropoff"
    assert set(roles[2:-2]) <= {"cruise"}
    assert np.allclose(p[0], (*START, 0.0)) and np.allclose(p[-1], (*GOAL, 0.0))
    assert np.allclose(p[1:-1, 2], 10.0)
    assert np.allclose(p[1, :2], START) and np.allclose(p[-2, :2], GOAL)
    assert np.all(np.diff(route.time_s) >= 0) and route.time_s[0] == 0
    # 10 m at 5 m/s with 2 m/s^2 never reaches 5 m/s: peak sqrt(2 * 10) = 4.47 m/s, 2 x 2.236 s
    assert route.time_s[1] == pytest.approx(2 * np.sqrt(10.0 / 2.0))
    horiz = route.horizontal_length_m
    assert route.duration_s == pytest.approx(2 * route.time_s[1] + horiz / 15.0 + 15.0 / 2.0, rel=1e-9)
    assert route.speed_mps[0] == route.speed_mps[1] == route.speed_mps[-2] == route.speed_mps[-1] == 0
    assert np.all(route.speed_mps[2:-2] == 15.0)
    assert route.extras["selected_height_m"] == 10.0
    assert set(route.extras["ignored_buildings"]) == {"4", "9", "11", "15", "16", "18"}
    assert len(route.extras["_zones"]) == 6 and all(z["path_xy"] for z in route.extras["_zones"])


def test_route_keeps_clearance_from_buffered_footprints_with_shapely():
    """Real footprints (rectangles) with a 5 m clearance: no sample closer than 5 m to a kept one."""
    rects = [box(300, 200, 500, 700), box(800, 0, 950, 450), box(1300, 300, 1500, 730), box(1700, 100, 1900, 500)]
    sc = li2022_scenario(clearance_h_m=5.0)
    b = tuple(Building(id=f"r{k}", footprint=r, height_m=40.0 + 10 * k, index=k) for k, r in enumerate(rects))
    sc = dataclasses.replace(sc, buildings=b, name="rects")
    r = zones.plan(sc, flight_height_m=45.0)
    line = LineString(r.points_m[2:-2, :2] if len(r.points_m) > 4 else r.points_m[:, :2])
    flown = LineString(r.points_m[:, :2])
    for bb in b[1:]:  # rect 0 (40 m) is below 45 m: ignored
        assert flown.distance(bb.footprint) >= 5.0 - 1e-6
    assert flown.distance(b[0].footprint) < 5.0  # and the ignored one is flown over / near
    assert r.extras["engine"] == "navmesh"
    assert line.length > 0


def test_footprints_mode_is_shorter_than_circles_on_real_shapes():
    rects = [box(300, 100, 340, 700), box(900, 30, 940, 720)]  # thin slabs: their circles are huge
    sc = li2022_scenario()
    b = tuple(Building(id=f"s{k}", footprint=r, height_m=30.0, index=k) for k, r in enumerate(rects))
    sc = dataclasses.replace(sc, buildings=b, name="slabs", flight_area=box(-100, -400, 2300, 1130))
    fp = zones.plan(sc, obstacles="footprints", flight_height_m=20.0)
    ci = zones.plan(sc, obstacles="circles", flight_height_m=20.0)
    assert fp.extras["horizontal_length_m"] < ci.extras["horizontal_length_m"]


def test_single_flight_height(li2022):
    """One zone; its route keeps the margins the flown path needs: the corner margin from every
    circle it avoids and the fence margin from the area's edge (pads' access legs excepted), so
    it cannot take the paper's 1 m gap between building 20 and the edge (Table 7's 2350 m)."""
    from groundplanner.mission.fence import FENCE_MARGIN_M
    from groundplanner.mission.flown import corner_margin_m
    from groundplanner.planners.zones.circles import shortest_path_circles

    r = zones.plan(li2022, flight_height_m=30.0)
    assert len(r.table) == 1 and r.flight_height_m == 30.0
    free = shortest_path_circles(START, GOAL, circles_at(30), li2022.flight_area).length_m
    assert free < TABLE7[30][0] < r.table[0]["horizontal_length_m"]
    poly = np.array(r.extras["_zones"][0]["path_xy"])
    line = LineString(poly)
    m = corner_margin_m(li2022.vehicle.acceptance_radius_m)
    for cx, cy, rad in circles_at(30):
        assert Point(cx, cy).distance(line) >= rad + m - 1e-6
    inner = li2022.flight_area.buffer(-FENCE_MARGIN_M + 1e-6, join_style="mitre")
    assert inner.covers(LineString(poly[1:-1]))
    assert np.hypot(*(poly[1] - poly[0])) < 3.0 and np.hypot(*(poly[-1] - poly[-2])) < 3.0


def test_voronoi_method_reports_exact_beside(li2022):
    r = zones.plan(li2022, method="voronoi", exhaustive=True)
    for row in r.table:
        assert row["method"] == "voronoi"
        assert row["exact_length_m"] is not None
        if row["fence_margin_kept"]:
            assert row["horizontal_length_m"] >= row["exact_length_m"] - 1e-6
    # li2022-urban's edge buildings leave eq. (9) no chain inside the fence margin: the paper's
    # method plans in the area itself, and its mission is checked against the area
    assert not all(row["fence_margin_kept"] for row in r.table)


def test_large_area_length_scale(li2022):
    small = zones.plan(li2022, exhaustive=True)
    large = zones.plan(li2022, length_scale=10.0, exhaustive=True)
    for a, b in zip(small.table, large.table):
        assert b["horizontal_energy_j"] == pytest.approx(10 * a["horizontal_energy_j"], rel=1e-9)
        assert b["takeoff_energy_j"] == a["takeoff_energy_j"]
    # Table 10 finding: over a 10x longer path the lowest zone no longer wins
    assert large.flight_height_m != 10.0
    assert large.energy_j < large.table[[r["selected"] for r in large.table].index(True)]["total_energy_j"]


def test_return_leg_and_winch_delivery():
    sc = li2022_scenario(return_to_launch=True, payload_kg=1.0,
                         delivery=Delivery(action="winch", hover_s=20.0, winch_height_m=8.0))
    r = zones.plan(sc, flight_height_m=50.0)
    roles = r.roles
    assert roles[-1] == "home" and roles.count("dropoff") == 1 and roles.count("climb") == 2
    k = r.index_of("dropoff")
    assert r.points_m[k, 2] == pytest.approx(8.0)
    assert r.time_s[k + 1] - r.time_s[k] == pytest.approx(20.0 + (50.0 - 8.0) / 5.0 + 5.0 / 2.0)
    row = r.table[0]
    full = sc.vehicle.energy(1.0)
    # as flown (Delivery.hover_phases): 10 s lowering with the payload on the line, 10 s winding up
    hover = (float(full.power_w(0.0, 0.0, 18.0)) + float(sc.vehicle.energy(0.0).power_w(0.0, 0.0, 18.0))) * 10.0
    assert row["delivery_energy_j"] == pytest.approx(hover, rel=1e-12)
    assert row["landing_energy_j"] == pytest.approx(vertical_energy_j(full, 60.0, 18.0, 5.0), rel=1e-12)
    assert row["return_energy_j"] > 0
    # payload 0 on the way back, priced with the empty vehicle's model
    empty = sc.vehicle.energy(0.0)
    poly = np.asarray(r.extras["_zones"][0]["path_xy"])[::-1]
    seg = np.hypot(*np.diff(poly, axis=0).T)
    back = (vertical_energy_j(empty, 18.0, 60.0, 5.0) + vertical_energy_j(empty, 60.0, 10.0, 5.0)
            + sum(cruise_energy_j(empty, float(L), 15.0, 60.0) for L in seg))
    assert row["return_energy_j"] == pytest.approx(back, rel=1e-9)
    assert row["return_energy_j"] < row["outbound_energy_j"]
    assert r.energy_j == pytest.approx(row["outbound_energy_j"] + hover + row["return_energy_j"]
                                       + row["ramp_energy_j"], rel=1e-12)
    assert np.allclose(r.points_m[-1], (*START, 0.0))


def test_wind_prices_each_segment_by_direction():
    calm = zones.plan(li2022_scenario(), flight_height_m=60.0)
    head = zones.plan(li2022_scenario(wind=Wind.steady(5.0, 90.0)), flight_height_m=60.0)  # from the east
    tail = zones.plan(li2022_scenario(wind=Wind.steady(5.0, 270.0)), flight_height_m=60.0)
    assert head.table[0]["horizontal_energy_j"] != calm.table[0]["horizontal_energy_j"]
    assert head.table[0]["horizontal_energy_j"] != tail.table[0]["horizontal_energy_j"]
    assert head.duration_s == pytest.approx(calm.duration_s)  # ground speed is held


def test_walled_in_goal_is_infeasible_naming_the_zones():
    ring = tuple(
        Building(id=f"w{k}", footprint=Point(1500 + 120 * np.cos(a), 300 + 120 * np.sin(a)).buffer(40, 16),
                 height_m=70.0, index=k, circle=(1500 + 120 * np.cos(a), 300 + 120 * np.sin(a), 40.0))
        for k, a in enumerate(np.linspace(0, 2 * np.pi, 12, endpoint=False))
    )
    sc = li2022_scenario(dropoff=dataclasses.replace(li2022_scenario().order.dropoff, x_m=1500.0, y_m=300.0),
                         ceiling_m=65.0)
    sc = dataclasses.replace(sc, buildings=sc.buildings + ring)
    with pytest.raises(InfeasibleError) as e:
        zones.plan(sc)
    msg = str(e.value)
    assert "no route" in msg and "10, 20, 30, 40, 50, 60 m" in msg
    with pytest.raises(InfeasibleError):
        zones.plan(sc, method="voronoi")


def test_pickup_inside_a_building_is_reported():
    sc = li2022_scenario(pickup=dataclasses.replace(li2022_scenario().order.pickup, x_m=286.0, y_m=528.0))
    r = zones.plan(sc)  # inside building 1 (30 m): only zones >= 30 m are feasible
    assert r.flight_height_m >= 30.0
    bad = [row for row in r.table if row["feasible"] is False]  # (None: not searched)
    assert bad and all("pickup inside building 1" in row["reason"] for row in bad)


def test_no_fly_zone_is_avoided():
    nfz = NoFlyZone(id="stadium", polygon=box(1000, 100, 1200, 730), floor_m=0.0, ceiling_m=200.0)
    sc = dataclasses.replace(li2022_scenario(), no_fly=(nfz,))
    r = zones.plan(sc, flight_height_m=60.0)
    assert LineString(r.points_m[:, :2]).intersection(nfz.polygon.buffer(-1e-6)).is_empty


@pytest.mark.parametrize("kwargs,where", [
    ({"method": "astar"}, "--method"), ({"obstacles": "boxes"}, "--obstacles"),
    ({"flight_height_m": 500.0}, "--flight-height"), ({"flight_height_m": -1.0}, "--flight-height"),
    ({"length_scale": 0.0}, "--length-scale"), ({"method": "voronoi", "obstacles": "footprints"}, "--obstacles"),
])
def test_bad_options_are_input_errors(li2022, kwargs, where):
    with pytest.raises(InputError) as e:
        zones.plan(li2022, **kwargs)
    assert e.value.where == where


def test_plot_writes_a_png_atomically(li2022, route, tmp_path):
    out = tmp_path / "plan.png"
    zones.plot(li2022, route, out)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert [p.name for p in tmp_path.iterdir()] == ["plan.png"]


def test_bundled_mission_matches_the_hand_built_scene():
    """The bundled mission is the paper's scene, its pads moved 3 m in from the area's corners
    (missions/li2022-urban/README.md: home on the inclusion fence would not arm)."""
    from groundplanner.scenario import load_mission
    from groundplanner.scenario.model import Pad

    sc = load_mission("li2022-urban")
    assert sc.order.pickup.xy == (START[0] + 3.0, START[1] - 3.0) and sc.order.dropoff.xy == (GOAL[0] - 3.0, GOAL[1] + 3.0)
    hand = zones.plan(li2022_scenario(pickup=Pad(*sc.order.pickup.xy), dropoff=Pad(*sc.order.dropoff.xy)),
                      exhaustive=True)
    r = zones.plan(sc, exhaustive=True)
    assert [x["height_m"] for x in r.table] == [x["height_m"] for x in hand.table]
    for a, b in zip(r.table, hand.table):
        assert a["horizontal_length_m"] == pytest.approx(b["horizontal_length_m"], rel=1e-9)


def test_plot_stays_a_function_after_use(li2022, route, tmp_path):
    """Regression: a submodule named plot replaced the package's plot() on first import."""
    zones.plot(li2022, route, tmp_path / "a.png")
    zones.plot(li2022, route, tmp_path / "b.png")
    assert callable(zones.plot) and (tmp_path / "b.png").stat().st_size > 0


def test_pad_outside_the_flight_area_is_an_input_error():
    sc = li2022_scenario(dropoff=dataclasses.replace(li2022_scenario().order.dropoff, x_m=2500.0))
    with pytest.raises(InputError) as e:
        zones.plan(sc)
    assert "drop-off" in str(e.value) and "outside the flight area" in str(e.value)


def test_no_buildings_flies_the_straight_line():
    sc = dataclasses.replace(li2022_scenario(), buildings=())
    r = zones.plan(sc)
    # the pads sit on the area's corners: a 2.83 m access leg from each into the area inset by
    # the 2 m fence margin, the straight line between
    legs = 2 * np.hypot(2.0, 2.0) + np.hypot(2196.0, 726.0)
    assert len(r.table) == 1 and r.extras["horizontal_length_m"] == pytest.approx(legs, abs=0.01)
    assert r.roles == ("pickup", "climb", "cruise", "cruise", "descend", "dropoff")


def test_non_convex_flight_area_bends_at_its_reflex_corners(li2022):
    """A flight area with a notch cut from its bottom edge (x 1000-1010 m, up to 600 m): the
    circles engine's tangent graph has no vertex at the notch's corners, so with a non-convex area
    the planner takes the mesh engine (circles as circumscribed polygons). The route stays in the
    area and is as long as the visibility graph engine's on the same obstacles (complement of
    the area as obstacles there)."""
    from groundplanner.planners.zones.geometry import circle_polygon
    from groundplanner.planners.zones.polygons import PolygonScene, shortest_path_polygons

    area = li2022.flight_area.difference(box(1000, -1, 1010, 600))
    sc = dataclasses.replace(li2022, flight_area=area)
    zp = zones.plan_zone(sc, 30.0)
    assert zp.feasible and zp.path.engine == "navmesh"
    assert area.buffer(1e-6).covers(LineString(zp.polyline()))
    circles = [circle_polygon(*c, max_offset_m=zones.ARC_OFFSET_M) for c in zp.obstacles.circles]
    v = zp.path.vertices  # pads on the corners: access legs into the inset area, then the search
    vis = shortest_path_polygons(v[1], v[-2], PolygonScene(circles, zones.planning_area(sc)))
    access = np.hypot(*(v[1] - v[0])) + np.hypot(*(v[-1] - v[-2]))
    assert zp.path.length_m == pytest.approx(vis.length_m + access, rel=1e-9)
    straight = zones.plan_zone(li2022, 30.0).path.length_m
    assert zp.path.length_m > straight + 1.0  # the notch is in the way


def test_waiting_on_the_pad_after_landing_costs_no_hover_energy():
    """A land delivery waits hover_s on the drop-off pad, motors stopped (the playback prices
    the ground at 0 W): no delivery energy; a winch delivery hovers for it."""
    land = zones.plan(li2022_scenario(delivery=Delivery(action="land", hover_s=30.0)), flight_height_m=30.0)
    winch = zones.plan(li2022_scenario(delivery=Delivery(action="winch", hover_s=30.0, winch_height_m=8.0)),
                       flight_height_m=30.0)
    assert land.table[0]["delivery_energy_j"] == 0.0
    assert winch.table[0]["delivery_energy_j"] > 0.0


def test_the_pricing_memo_returns_the_models_own_powers(li2022, monkeypatch):
    # _price_zone asks the model through _ScalarPowerMemo: each scalar (airspeed, climb,
    # altitude) computed once, the very float the model gives; arrays go to the model
    model = li2022.vehicle.energy(li2022.order.payload_kg)
    calls = []
    real = type(model).power_w

    def counted(self, *a):
        calls.append(a)
        return real(self, *a)

    monkeypatch.setattr(type(model), "power_w", counted)
    memo = zones._ScalarPowerMemo(model)
    for v in (15.0, 12.5, 15.0, 15, np.float64(15.0)):
        assert memo.power_w(v, 0.0, 40.0) == real(model, v, 0.0, 40.0)
    assert len(calls) == 2
    speeds = np.array([5.0, 15.0, 18.0])
    assert np.array_equal(memo.power_w(speeds, np.zeros(3), 40.0), real(model, speeds, np.zeros(3), 40.0))
    assert memo.with_payload(0.0) == model.with_payload(0.0)
    # a whole zone priced through the memo: the row the model itself gives
    monkeypatch.setattr(type(model), "power_w", real)
    z = zones.plan_zone(li2022, 30.0)
    models = (model, None)
    got = zones._price_zone(li2022, z, models, 1.0)
    monkeypatch.setattr(zones, "_ScalarPowerMemo", lambda m: m)
    want = zones._price_zone(li2022, z, models, 1.0)
    assert got[0] == want[0] and got[1] == want[1]
