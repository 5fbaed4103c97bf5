"""End to end on random box cities: every plan passes the independent checker, or the error names
a minimum time at which planning then succeeds."""

from __future__ import annotations

import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import box as sbox

from groundplanner.errors import InfeasibleError
from groundplanner.frame import LocalFrame
from groundplanner.planners import corridor as cor
from groundplanner.scenario.model import Building, Delivery, Order, Pad, Scenario
from groundplanner.vehicles import load_vehicle

from .checker import check_route

VEHICLE = load_vehicle("wu2025-fitted")
FRAME = LocalFrame(-35.363261, 149.165230, 0.0)

rect = st.tuples(st.floats(80, 700), st.floats(-150, 250), st.floats(20, 120), st.floats(20, 200),
                 st.floats(10, 110))


def make(rects, end_z, T):
    b = tuple(Building(f"B{i}", sbox(x, y, x + w, y + d), h, i) for i, (x, y, w, d, h) in enumerate(rects))
    order = Order("prop", Pad(0.0, 0.0, 0.0), Pad(800.0, 100.0, 0.0), VEHICLE, mission_time_s=T,
                  delivery=Delivery(action="winch", winch_height_m=end_z), ceiling_m=120.0)
    return Scenario("prop", FRAME, b, order, sbox(-200, -300, 1000, 400))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(rect, max_size=5), st.floats(5, 80), st.floats(20, 200))
def test_random_city(rects, end_z, T):
    sc = make(rects, end_z, T)
    try:
        r = cor.plan(sc, slots=20, search=False, resolution_m=10.0)
    except InfeasibleError as err:
        msg = str(err)
        m = re.search(r"minimum feasible time (\d+\.\d) s", msg)
        if m is None:      # no path at all (a wall across the area) or a pad inside a clearance
            assert "A*" in msg or "pad" in msg or "no feasible time" in msg, msg
            return
        r = cor.plan(sc, slots=20, search=False, resolution_m=10.0,
                     mission_time_s=float(m.group(1)) + 0.1)
    check_route(sc, r)


def test_no_fly_zone_forces_a_detour():
    from groundplanner.scenario.model import NoFlyZone

    sc = make([], 30.0, 120.0)
    nfz = NoFlyZone("N1", sbox(300, -300, 400, 250), 0.0, 500.0)     # up through the ceiling
    sc2 = Scenario(sc.name, sc.frame, sc.buildings, sc.order, sc.flight_area, no_fly=(nfz,))
    r = cor.plan(sc2, slots=20, search=False, resolution_m=10.0)
    check_route(sc2, r)
    P = r.points_m
    across = (P[:, 0] > 295) & (P[:, 0] < 405)
    assert across.any() and P[across, 1].min() >= 250 + 5.0 - 1e-4     # round its north end


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(rect, min_size=1, max_size=5))
def test_random_city_zero_clearance(rects):
    """The paper's Li & Liu setting (clearance 0): blocks may touch buildings, never enter them."""
    sc = make(rects, 30.0, 200.0).with_order(clearance_h_m=0.0, clearance_v_m=0.0)
    try:
        r = cor.plan(sc, slots=20, search=False, resolution_m=10.0)
    except InfeasibleError:
        return
    check_route(sc, r)


def test_hover_point_beside_a_building_inside_its_clearance_is_refused():
    """Found by test_random_city: the winch hover point (800, 100, 10) is 4.47 m from the corner
    of a 10 m building (clearance 5 m). A point's plan view is a point, not a zero-area polygon
    (GEOS's STRtree misses every neighbour of one): the pad check names the building."""
    import pytest

    for end_z in (10.0, 5.0):
        sc = make([(676.0, 0.0, 120.0, 98.0, 10.0)], end_z, 20.0)
        with pytest.raises(InfeasibleError, match=r"end pad at \(800\.0, 100\.0, .*clearance of B0"):
            cor.plan(sc, slots=20, search=False, resolution_m=10.0)
