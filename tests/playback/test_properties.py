"""Property tests: any chain of waypoints (duplicates, reversals, vertical legs, tight zig-zags)
is flown to the end, within the fillet model's distance of the polyline, with energy never
decreasing and the items reached in order."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString

from groundplanner.playback import fly

from .helpers import M, item, mission, scenario

SC = scenario()
coord = st.floats(-150, 150, allow_nan=False).map(lambda v: round(v, 1))
point = st.tuples(coord, coord, st.floats(5, 60).map(lambda v: round(v, 1)))
radius = st.sampled_from([0.0, 1.0, 2.0, 10.0, 40.0])


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(pts=st.lists(point, min_size=1, max_size=6), radii=st.lists(radius, min_size=6, max_size=6),
       speed=st.floats(3.0, 30.0), dup=st.booleans())
# a 3D fillet's apex lies between the five points a step tested: flown at 4.00026 m/s of 4
@example(pts=[(0.0, -21.0, 7.0), (0.0, 0.0, 40.0), (0.0, 20.0, 25.0)], radii=[0.0, 40.0, 0.0, 0.0, 0.0, 0.0],
         speed=4.0, dup=False)
def test_any_waypoint_chain_is_flown(pts, radii, speed, dup):
    if dup:
        pts = pts + [pts[-1]]           # a zero-length leg
    items = [item(M.MAV_CMD_NAV_TAKEOFF, z=pts[0][2]),
             item(M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=speed, param3=-1)]
    for (x, y, z), r in zip(pts, radii + [0.0]):
        items.append(item(M.MAV_CMD_NAV_WAYPOINT, x, y, z, param2=r))
    items.append(item(M.MAV_CMD_NAV_LAND))
    ms = mission(items)
    pb = fly(ms, SC, dt_s=0.25, max_duration_s=3600)
    assert pb.completed and pb.end_landed
    assert np.all(np.diff(pb.energy_j) >= 0) and np.all(np.diff(pb.t_s) > 0)
    seqs = [s for _, s in pb.reached]
    assert seqs == list(range(len(ms.items)))
    # (on a 3D fillet the limit is enforced at five points of each step)
    assert pb.ground_speed_mps.max() <= min(speed, SC.vehicle.max_speed_mps) * (1 + 1e-5)
    # the flown ground track stays within the largest acceptance radius of the polyline
    poly = [(0.0, 0.0)] + [(x, y) for x, y, _ in pts]
    lim = max(radii + [SC.vehicle.acceptance_radius_m]) + 0.05
    if len(set(poly)) > 1:
        line = LineString(poly)
        d = np.array([line.distance(_pt(p)) for p in pb.pos_m[:, :2]])
        assert d.max() <= lim
    # lands at the last waypoint's spot (NAV_LAND without a position)
    assert np.allclose(pb.pos_m[-1, :2], poly[-1], atol=0.05)


def _pt(p):
    from shapely.geometry import Point

    return Point(float(p[0]), float(p[1]))


@settings(max_examples=15, deadline=None, derandomize=True)
@given(offset=st.floats(0.5, 12.0).filter(lambda v: abs(v - 4.9) > 0.05),
       z=st.floats(10.0, 60.0).filter(lambda v: abs(v - 44.9) > 0.05))
def test_clearance_verdict_matches_geometry(offset, z):
    """A straight leg past B1 (40 m tall, south wall y = -20) at lateral offset and height z, with
    5 m clearances and tolerance 0.1 m: NO-GO exactly when offset < 4.9 m and z < 44.9 m."""
    from groundplanner.playback import check

    y = -20.0 - offset
    ms = mission([item(M.MAV_CMD_NAV_TAKEOFF, z=z), item(M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=15),
                  item(M.MAV_CMD_NAV_WAYPOINT, 200.0, y, z), item(M.MAV_CMD_NAV_WAYPOINT, 650.0, y, z),
                  item(M.MAV_CMD_NAV_LAND, 650.0, y, 0)])
    res = check(ms, SC, dt_s=0.5)
    expect = offset < 4.9 and z < 44.9
    kinds = {v["kind"] for v in res.violations}
    assert (kinds == {"clearance"}) == expect, (offset, z, res.reasons)
    assert kinds <= {"clearance"}
