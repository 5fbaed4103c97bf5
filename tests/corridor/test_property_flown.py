"""Property (issue 13): on random small cities, every corridor plan builds into a mission
(never refused for the clearance of its own flown corners), and the flown path of every GO plan
-- the playback's track of the mission items -- keeps its clearance from every building, stays
inside the flight area and the inclusion fence, within the vehicle's speed, climb, descent and
acceleration limits, and agrees with the planner within 3 % in energy and time."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon, box as sbox

from groundplanner.errors import InfeasibleError
from groundplanner.frame import LocalFrame
from groundplanner.pipeline import plan_scenario
from groundplanner.scenario.model import Building, Delivery, Order, Pad, Scenario
from groundplanner.vehicles import load_vehicle

VEHICLE = load_vehicle("wu2025-fitted")
FRAME = LocalFrame(-35.363261, 149.165230, 0.0)
FENCE_INCLUSION = 5001
CLEARANCE_EPS_M = 0.05        # mission.flown's numerical tolerance on the horizontal clearance

rect = st.tuples(st.floats(60, 330), st.floats(-80, 140), st.floats(15, 60), st.floats(15, 60),
                 st.floats(8, 50))


def make(rects, T):
    b = tuple(Building(f"B{i}", sbox(x, y, x + w, y + d), h, i) for i, (x, y, w, d, h) in enumerate(rects))
    order = Order("prop", Pad(0.0, 0.0, 0.0), Pad(400.0, 60.0, 0.0), VEHICLE, mission_time_s=T,
                  delivery=Delivery(action="land"), ceiling_m=100.0, clearance_h_m=5.0, clearance_v_m=5.0,
                  planner="corridor")
    return Scenario("prop", FRAME, b, order, sbox(-100, -150, 500, 250))


def _inclusion(mission) -> Polygon:
    pts = [FRAME.to_local(it.x / 1e7, it.y / 1e7) for it in mission.fence if it.command == FENCE_INCLUSION]
    return Polygon([(float(x), float(y)) for x, y in pts])


@settings(max_examples=4, deadline=None, derandomize=True, phases=[Phase.explicit, Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.lists(rect, min_size=1, max_size=4), st.floats(60.0, 300.0))
def test_flown_path_of_every_go_plan(rects, T):
    """Bounded: 4 examples of one plan + playback each (no shrinking phase), ~15 s quiet."""
    sc = make(rects, T)
    try:
        res = plan_scenario(sc, planner="corridor", planner_options={"slots": 20})
    except InfeasibleError as err:
        # no route, or a mission time below the minimum -- but never the mission builder
        # refusing the plan's own corners (the landed code failed at 4.685 m against 5 m)
        assert "flown path" not in str(err), str(err)
        event("infeasible")
        return
    event(f"verdict {res.verdict}")
    if res.verdict != "GO":
        return
    pb = res.check.playback
    veh, o = sc.vehicle, sc.order
    pos, vel, t = pb.pos_m, pb.vel_mps, pb.t_s
    # clearance from every building, measured on the flown track
    for b in sc.buildings:
        low = pos[:, 2] < b.height_m + o.clearance_v_m - 1e-6
        if low.any():
            d = min(b.footprint.distance(Point(p[0], p[1])) for p in pos[low])
            assert d >= o.clearance_h_m - CLEARANCE_EPS_M - 1e-6, (b.id, d)
    # inside the flight area and the inclusion fence
    area, fence = sc.flight_area.buffer(1e-3), _inclusion(res.mission).buffer(0.05)
    assert all(area.covers(Point(p[0], p[1])) and fence.covers(Point(p[0], p[1])) for p in pos)
    # the vehicle's limits
    assert np.all(np.hypot(vel[:, 0], vel[:, 1]) <= veh.max_speed_mps + 1e-6)
    assert np.all(vel[:, 2] <= veh.climb_speed_mps + 1e-6) and np.all(-vel[:, 2] <= veh.descent_speed_mps + 1e-6)
    speed = np.linalg.norm(vel, axis=1)
    dt = np.diff(t)
    ok = dt > 1e-9
    assert np.all(np.abs(np.diff(speed))[ok] / dt[ok] <= veh.max_accel_mps2 * (1 + 1e-6) + 1e-6)
    # planner and playback agree
    p = res.report["playback_vs_planner"]
    assert abs(p["energy_diff_pct"]) < 3.0 and abs(p["duration_diff_pct"]) < 3.0, p
