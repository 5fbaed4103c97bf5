"""Acceptance on the bundled missions with the real planners: li2022-urban (zones) - speed
commands equal the planned speeds, the geofence holds every avoided building; wu2025-corridor
(corridor) - the speed commands follow the optimised profile within 0.5 m/s."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from groundplanner.formats import read_mission, write_mission
from groundplanner.mission import build_mission
from groundplanner.mission import commands as C
from groundplanner.mission.fence import FENCE_MARGIN_M
from groundplanner.mission.flown import flown_polyline
from groundplanner.planners import get_planner
from groundplanner.scenario import load_mission

TOL = 0.5


def _legs_in_force(m, route):
    """[(route leg i, commanded speed in force, planned ground speed)] for the route legs between
    consecutive waypoints. The legs before the first waypoint after a take-off are not counted:
    the take-off column replaces them (the corridor's planned acceleration from rest close to
    the ground is flown by the autopilot's own take-off and acceleration). Nor are legs from or
    to a stop (planned speed 0 at one end): their mean L / dt includes the ramp from or to rest
    that the autopilot flies by itself at the commanded speed (the zones planner prices it into
    the leg's time)."""
    vmap = m.meta["item_route_vertex"]
    P, T, V = route.points_m, route.time_s, route.speed_mps
    out, v, prev = [], None, None
    for k, it in enumerate(m.items):
        if it.command in (C.NAV_TAKEOFF, C.NAV_VTOL_TAKEOFF):
            v, prev = None, None
        elif it.command == C.DO_CHANGE_SPEED:
            v = it.param2
        elif it.command in (C.NAV_WAYPOINT, C.NAV_LOITER_TIME) and vmap[k] is not None:
            if prev is not None and v is not None and vmap[k] > prev:
                for i in range(prev, vmap[k]):
                    dt = T[i + 1] - T[i]
                    L = float(np.hypot(*(P[i + 1, :2] - P[i, :2])))
                    if dt > 1e-9 and L > 1.0 and V[i] > 0 and V[i + 1] > 0:
                        out.append((i, v, L / dt))
            prev = vmap[k]
    return out


def test_li2022_urban_speeds_and_geofence(tmp_path):
    sc = load_mission("li2022-urban")
    route = get_planner(sc.order.planner).plan(sc)
    m = build_mission(route, sc)
    write_mission(m, tmp_path / "m.waypoints")
    write_mission(m, tmp_path / "m.plan")
    wp = read_mission(tmp_path / "m.waypoints")
    speeds = [it.param2 for it in wp.items if it.command == C.DO_CHANGE_SPEED]
    planned = {float(s) for s in route.speed_mps if s > 0}
    assert speeds and all(min(abs(s - p) for p in planned) < 1e-6 for s in speeds)
    legs = _legs_in_force(m, route)
    assert len(legs) > 5 and all(abs(v - plan) <= TOL for _, v, plan in legs)
    # the .plan geofence holds every avoided building as an exclusion polygon or circle
    plan = read_mission(tmp_path / "m.plan")
    assert plan.fence == m.fence
    assert m.meta["avoided_buildings"]
    polys, circles, i = [], [], 0
    while i < len(plan.fence):
        it = plan.fence[i]
        if it.command == C.FENCE_POLYGON_VERTEX_EXCLUSION:
            n = int(it.param1)
            polys.append(Polygon([sc.frame.to_local(g.lat_deg, g.lon_deg) for g in plan.fence[i:i + n]]))
            i += n
            continue
        if it.command == C.FENCE_CIRCLE_EXCLUSION:
            circles.append((*sc.frame.to_local(it.lat_deg, it.lon_deg), it.param1))
        i += 1 if it.command != C.FENCE_POLYGON_VERTEX_INCLUSION else int(it.param1)
    by_id = {b.id: b for b in sc.buildings}
    inset = m.meta["fence_inset_m"]
    for bid in m.meta["avoided_buildings"]:
        b = by_id[bid]
        # inset where the flown path passes closer than the autopilot's fence margin (clearance 0)
        ins = inset.get(bid, 0.0)
        if b.circle is not None:
            assert any(np.hypot(cx - b.circle[0], cy - b.circle[1]) < 0.05 and abs(r - (b.circle[2] - ins)) < 1e-3
                       for cx, cy, r in circles), bid
        else:
            want = b.footprint.buffer(-ins) if ins else b.footprint
            assert any(p.symmetric_difference(want).area < 1e-3 * want.area for p in polys), bid
    # the autopilot keeps its fence margin: every exclusion fence is at least FENCE_MARGIN_M from
    # the flown path (items as written, corners cut)
    nav = [it for it in m.items if it.command in C.POSITIONAL]
    xyz = np.array([(*sc.frame.to_local(it.lat_deg, it.lon_deg), it.z) for it in nav])
    radii = [it.param2 if it.command == C.NAV_WAYPOINT and it.param2 > 0 else sc.vehicle.acceptance_radius_m
             for it in nav]
    flown = LineString(flown_polyline(xyz, np.array(radii))[:, :2])
    for cx, cy, r in circles:
        assert Point(cx, cy).distance(flown) - r >= FENCE_MARGIN_M - 0.02
    for p in polys:
        assert p.distance(flown) >= FENCE_MARGIN_M - 0.02
    # every building the route goes round near its path (taller than the cruise height) is avoided
    track = LineString(route.points_m[:, :2])
    for b in sc.buildings:
        if (b.height_m + sc.order.clearance_v_m > route.flight_height_m
                and b.footprint.distance(track) < 20.0 and not b.footprint.buffer(-0.05).intersects(track)):
            assert b.id in m.meta["avoided_buildings"], b.id


def test_wu2025_corridor_speed_commands_follow_the_profile():
    sc = load_mission("wu2025-corridor")
    route = get_planner("corridor").plan(sc, slots=40, search=False)
    m = build_mission(route, sc, speed_tolerance_mps=TOL)
    legs = _legs_in_force(m, route)
    assert len(legs) > 20
    worst = max(abs(v - plan) for _, v, plan in legs)
    assert worst <= TOL + 1e-9, worst
    # ground speed vs the planner's |v|: the corridor climbs gently, so they agree too
    sp = route.speed_mps
    assert max(abs(v - 0.5 * (sp[i] + sp[i + 1])) for i, v, _ in legs) <= TOL + 1.5
    assert len(m.items) + 1 <= sc.vehicle.max_mission_items


def test_wu2025_corridor_flown_as_planned_within_3_percent():
    """Issue 8 item 6 from the mission side: the playback (the independent judge) flies the built
    items to the hover point in energy and time within 3 % of the corridor planner's prediction -
    the gentle turns get acceptance radii r tan(phi/2) (turns.py) instead of 2 m corners flown at
    ~5 m/s, and the speed commands are time-true stretch means."""
    from groundplanner.playback import check

    sc = load_mission("wu2025-corridor")
    route = get_planner("corridor").plan(sc, slots=40, search=False)
    m = build_mission(route, sc)
    R = sc.vehicle.acceptance_radius_m
    wp = [it for it in m.items if it.command == C.NAV_WAYPOINT]
    assert any(it.param2 > 2 * R for it in wp) and all(it.param2 >= R for it in wp)
    chk = check(m, sc)
    assert chk.verdict == "GO", chk.reasons
    last = len(route.points_m) - 1
    seqs = [k for k, v in enumerate(m.meta["item_route_vertex"]) if v == last and chk.at_item(k) is not None]
    row = chk.at_item(seqs[0])
    assert row["energy_arrive_j"] == pytest.approx(route.energy_j, rel=0.03)
    assert row["t_arrive_s"] == pytest.approx(route.duration_s, rel=0.03)


def test_yaw_is_left_to_the_autopilot_and_every_json_output_is_strict(tmp_path):
    """param4 (yaw) of the waypoints, take-offs and landings is NaN, "the current system yaw
    heading mode" - 0 would make PX4 turn north at each of them. The JSON files carry it as null
    (JSON has no NaN), and each file reads back to the same mission."""
    import json
    import math

    from groundplanner.pipeline import plan_scenario, write_outputs

    res = plan_scenario(load_mission("li2022-urban"))
    yaw_cmds = (C.NAV_WAYPOINT, C.NAV_TAKEOFF, C.NAV_LAND, C.NAV_VTOL_TAKEOFF, C.NAV_VTOL_LAND)
    nav = [it for it in res.mission.items if it.command in yaw_cmds]
    assert len(nav) > 10 and all(math.isnan(it.param4) for it in nav)
    write_outputs(res, tmp_path)

    def no_constants(c):
        raise AssertionError(f"non-JSON constant {c}")

    for name in ("report.json", "route.geojson", "mission.plan"):
        json.loads((tmp_path / name).read_text(), parse_constant=no_constants)
    for name in ("report.json", "mission.plan", "mission.waypoints"):
        assert read_mission(tmp_path / name).items == res.mission.items, name
