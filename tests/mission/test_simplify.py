"""Waypoint reduction keeps the clearance of the *flown* path (corners cut by the acceptance
radius), verified with shapely and by the playback simulator."""

from __future__ import annotations


import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, box

from groundplanner.mission import build_mission
from groundplanner.mission import commands as C
from groundplanner.mission.flown import CLEARANCE_EPS_M, fillet, flown_polyline
from groundplanner.scenario.model import Building

from .scenarios import outbound_xy, route_from_xy, scenario


def flown_track(m, sc, radius_m):
    """Ground track of the mission's chains, from the items (degE7 -> local), each corner cut by
    its waypoint's acceptance radius (param2; radius_m where an item carries none)."""
    chains, cur = [], []
    for it in m.items:
        if it.command in (C.NAV_TAKEOFF, C.NAV_VTOL_TAKEOFF, C.NAV_WAYPOINT, C.NAV_LOITER_TIME,
                          C.NAV_LAND, C.NAV_VTOL_LAND):
            x, y = sc.frame.to_local(it.lat_deg, it.lon_deg)
            p = np.array([x, y, it.z])
            r = it.param2 if it.command == C.NAV_WAYPOINT and it.param2 > 0 else radius_m
            if it.command in (C.NAV_TAKEOFF, C.NAV_VTOL_TAKEOFF):
                cur = [(p, radius_m)]
            elif it.command in (C.NAV_LAND, C.NAV_VTOL_LAND):
                cur.append((np.array([x, y, cur[-1][0][2]]), radius_m))
                chains.append(cur)
                cur = []
            else:
                cur.append((p, r))
    tracks = []
    for ch in chains:
        arr = np.array([p for p, _ in ch])
        rad = np.array([r for _, r in ch])
        keep = [0] + [k for k in range(1, len(arr)) if np.linalg.norm(arr[k] - arr[k - 1]) > 1e-6]
        tracks.append(flown_polyline(arr[keep], rad[keep]))
    return tracks


def min_distance(tracks, footprint):
    return min(footprint.distance(LineString(t[:, :2])) for t in tracks)


def test_fillet_geometry():
    a, b, c = np.array([0.0, 0, 0]), np.array([10.0, 0, 0]), np.array([10.0, 10, 0])
    arc = fillet(a, b, c, 2.0)
    assert np.allclose(arc[0], [8, 0, 0]) and np.allclose(arc[-1], [10, 2, 0])
    assert np.allclose(np.linalg.norm(arc - [8, 2, 0], axis=1), 2.0)      # radius T / tan(45 deg)
    assert fillet(a, b, np.array([20.0, 0, 0]), 2.0) is None              # collinear: no cut
    # short legs limit the cut to half a leg
    arc = fillet(a, np.array([1.0, 0, 0]), np.array([1.0, 1, 0]), 5.0)
    assert np.allclose(arc[0], [0.5, 0, 0])


def test_collinear_points_merge():
    xy = np.column_stack([np.linspace(0, 400, 81), np.full(81, -100.0)])
    xy[0] = (0, 0)
    m = build_mission(route_from_xy(xy), scenario())
    wps = [it for it in m.items if it.command == C.NAV_WAYPOINT]
    assert len(wps) <= 3


def test_arc_is_circumscribed_not_chorded():
    """Half a circle round a round tower at exactly the clearance: far fewer waypoints, each
    dropped vertex within the tolerance, and the flown path never inside the clearance."""
    r_tower, c = 20.0, 5.0
    tower = Building("round", Point(100, 0).buffer(r_tower, 256), 80.0, 0, circle=(100.0, 0.0, r_tower))
    a = np.linspace(np.pi, 0, 181)
    arc = np.column_stack([100 + (r_tower + c) * np.cos(a), -(r_tower + c) * np.sin(a)])
    xy = np.vstack([[[0, -0.0]], [[50.0, 0.0]], arc, [[150.0, 0.0], [250.0, 0.0]]])
    xy[0] = (0, 0)
    sc = scenario(buildings=(tower,))
    r = route_from_xy(xy)
    m = build_mission(r, sc, simplify_tolerance_m=0.5)
    wps = [it for it in m.items if it.command == C.NAV_WAYPOINT]
    assert len(wps) < 20 < len(r.points_m)
    tracks = flown_track(m, sc, sc.vehicle.acceptance_radius_m)
    d = min_distance(tracks, tower.footprint)
    assert d >= c - CLEARANCE_EPS_M
    # every route vertex within the tolerance of the waypoint polyline
    pts = [sc.frame.to_local(it.lat_deg, it.lon_deg) for it in m.items
           if it.command in (C.NAV_TAKEOFF, C.NAV_WAYPOINT, C.NAV_LAND)]
    line = LineString(pts)
    assert max(line.distance(Point(p)) for p in r.points_m[2:-2, :2]) <= 0.5 + 0.02


def test_sharp_corner_with_large_acceptance_radius_is_pushed_out():
    """A 90-degree turn round a box corner; with a 10 m acceptance radius the cut corner would come
    2.9 m from the box - the turn waypoint must be placed so the cut keeps 5 m."""
    tall = Building("tall", box(40, -20, 60, 20), 50.0, 0)
    xy = np.array([[0.0, -25.0], [65.0, -25.0], [65.0, 60.0], [200.0, 60.0]])
    sc = scenario(buildings=(tall,), acceptance_radius_m=10.0)
    r = route_from_xy(xy)
    naive = flown_polyline(np.array([[0, -25, 30], [65, -25, 30], [65, 60, 30], [200, 60, 30]], float), 10.0)
    assert tall.footprint.distance(LineString(naive[:, :2])) < 4.0          # the naive cut violates
    m = build_mission(r, sc)
    d = min_distance(flown_track(m, sc, 10.0), tall.footprint)
    assert d >= 5.0 - CLEARANCE_EPS_M


def test_large_tolerance_never_cuts_through_a_building():
    """A detour round a small block: a 20 m tolerance would chord straight through it."""
    block = Building("block", box(90, -10, 110, 10), 60.0, 0)
    xy = np.array([[0.0, 0.0], [80.0, 0.0], [85.0, -15.0], [115.0, -15.0], [120.0, 0.0], [250.0, 0.0]])
    sc = scenario(buildings=(block,))
    m = build_mission(route_from_xy(xy), sc, simplify_tolerance_m=20.0)
    d = min_distance(flown_track(m, sc, sc.vehicle.acceptance_radius_m), block.footprint)
    assert d >= 5.0 - CLEARANCE_EPS_M


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(radius=st.floats(0.5, 15.0), tol=st.floats(0.0, 8.0), clearance=st.sampled_from([0.0, 3.0, 5.0, 8.0]))
def test_flown_path_keeps_clearance_for_any_radius_and_tolerance(radius, tol, clearance):
    sc = scenario(acceptance_radius_m=radius, clearance_h_m=clearance)
    r = route_from_xy(outbound_xy(clearance), ret=True)
    m = build_mission(r, sc, simplify_tolerance_m=tol)
    tracks = flown_track(m, sc, radius)
    for b in sc.buildings:
        if b.height_m + 5.0 <= 30.0:
            continue                                  # overflown with the vertical clearance
        if clearance > 0:
            assert min_distance(tracks, b.footprint) >= clearance - CLEARANCE_EPS_M - 1e-6, b.id
        else:
            inner = b.footprint.buffer(-CLEARANCE_EPS_M)
            assert not any(inner.intersects(LineString(t[:, :2])) for t in tracks), b.id


def test_playback_agrees_no_clearance_violation():
    """The project's independent judge (playback) flies the items: no clearance reasons."""
    from groundplanner.playback import check

    sc = scenario(acceptance_radius_m=10.0)
    m = build_mission(route_from_xy(outbound_xy(), ret=True), sc)
    res = check(m, sc)
    reasons = [str(x) for x in res.to_dict().get("reasons", [])]
    assert not [x for x in reasons if "building" in x or "clearance" in x], reasons
