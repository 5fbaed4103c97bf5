"""Property tests of build_mission over generated routes in open space."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

from groundplanner.formats import dumps_plan, loads_plan
from groundplanner.mission import build_mission
from groundplanner.mission import commands as C

from .scenarios import route_from_xy, scenario


@st.composite
def routes(draw):
    n = draw(st.integers(3, 25))
    xy = np.array(draw(st.lists(st.tuples(st.floats(-90, 490), st.floats(-190, 490)), min_size=n, max_size=n)))
    xy[0] = (0.0, 0.0)
    keep = [0] + [k for k in range(1, len(xy)) if np.hypot(*(xy[k] - xy[k - 1])) > 1.0]
    xy = xy[keep]
    if len(xy) < 2:
        xy = np.array([[0.0, 0.0], [100.0, 50.0]])
    speeds = draw(st.lists(st.floats(2.0, 18.0), min_size=len(xy) - 1, max_size=len(xy) - 1))
    return xy, speeds


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(r=routes(), kind=st.sampled_from(["multirotor", "vtol"]), action=st.sampled_from(["land", "winch", "drop"]),
       tol=st.floats(0.0, 5.0), ret=st.booleans())
def test_built_missions_follow_the_route(r, kind, action, tol, ret):
    xy, speeds = r
    sc = scenario(kind=kind, action=action, buildings=())
    hover = action != "land"
    route = route_from_xy(xy, speeds=speeds, ret=ret, end_z=10.0 if hover else 0.0)
    m = build_mission(route, sc, simplify_tolerance_m=tol)
    assert [it.seq for it in m.items] == list(range(len(m.items)))
    assert all(it.frame == 3 for it in m.items)
    c = [it.command for it in m.items]
    assert c[0] == (C.NAV_VTOL_TAKEOFF if kind == "vtol" else C.NAV_TAKEOFF)
    nav = [x for x in c if x in C.POSITIONAL or x in (C.NAV_DELAY, C.NAV_RETURN_TO_LAUNCH)]
    assert nav[-1] in (C.NAV_LAND, C.NAV_VTOL_LAND)
    assert all(it.param2 > 0 for it in m.items if it.command == C.DO_CHANGE_SPEED)
    # every cruise vertex of the route lies within the tolerance of the path the items describe
    pts = [sc.frame.to_local(it.lat_deg, it.lon_deg) for it in m.items
           if it.command in C.POSITIONAL and it.command not in (C.NAV_LOITER_TIME,)]
    line = LineString(pts)
    for p, role in zip(route.points_m, route.roles):
        if role == "cruise":
            assert line.distance(Point(p[0], p[1])) <= tol + 0.03
    assert loads_plan(dumps_plan(m)) == m
