"""Geometry helpers: arc discretisation keeps the clearance, buffered footprints keep it on chords."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from groundplanner.planners.zones.geometry import Arc, PlanarPath, buffer_footprint, circle_polygon, drop_collinear
from groundplanner.planners.zones.voronoi import bypass


@settings(max_examples=60, deadline=None)
@given(r=st.floats(0.5, 500), a0=st.floats(-7, 7), sweep=st.floats(-6.2, 6.2).filter(lambda s: abs(s) > 1e-3))
def test_circumscribed_arc_chords_never_enter_the_circle(r, a0, sweep):
    arc = Arc(10.0, -20.0, r, a0, sweep)
    pts = arc.circumscribed(max_offset_m=0.05)
    assert np.allclose(pts[0], arc.point(0.0)) and np.allclose(pts[-1], arc.point(1.0))
    for p, q in zip(pts[:-1], pts[1:]):
        assert LineString([p, q]).distance(Point(10.0, -20.0)) >= r * (1 - 1e-9)
    # never more than the offset outside and never much longer than the arc
    rad = np.hypot(pts[:, 0] - 10.0, pts[:, 1] + 20.0)
    assert rad.max() <= r + 0.05 + 1e-9
    length = np.sum(np.hypot(*np.diff(pts, axis=0).T))
    assert arc.length_m <= length <= arc.length_m * 1.001 + 1e-9


@settings(max_examples=40, deadline=None)
@given(c=st.floats(0.5, 20.0), w=st.floats(5, 60), h=st.floats(5, 60), rot=st.floats(0, 3.14),
       spike=st.floats(0.0, 80.0))
@example(c=1.0, w=5.0, h=8.0, rot=0.0, spike=0.001953125)  # GEOS fell 5e-7 short on a tiny spike
def test_buffered_footprint_chords_keep_the_clearance(c, w, h, rot, spike):
    # a rectangle with a sharp spike on one side: mitred and bevelled corners both occur
    corners = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2 + spike, 0.0], [w / 2, h / 2], [-w / 2, h / 2]])
    R = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    fp = Polygon(corners @ R.T)
    grown = buffer_footprint(fp, c)
    ring = np.asarray(grown.exterior.coords)
    for p, q in zip(ring[:-1], ring[1:]):
        assert LineString([p, q]).distance(fp) >= c * (1 - 1e-9)


def test_circle_polygon_contains_the_circle():
    poly = circle_polygon(5.0, 7.0, 100.0, max_offset_m=0.05)
    assert poly.contains(Point(5.0, 7.0).buffer(100.0 * (1 - 1e-12), 256))
    rad = np.hypot(*(np.asarray(poly.exterior.coords) - (5.0, 7.0)).T)
    assert rad.max() <= 100.05 + 1e-9


def test_drop_collinear_keeps_turns_and_drops_straight_vertices():
    pts = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 1], [2, 3]], float)
    assert drop_collinear(pts).tolist() == [[0, 0], [2, 0], [2, 3]]
    # a vertex on the LINE but not between its neighbours is a U-turn: kept
    back = np.array([[0, 0], [2, 0], [1, 0]], float)
    assert len(drop_collinear(back)) == 3


def test_eq9_matches_the_tangent_arc_tangent_geometry():
    """Eq. (9) with the corrected first arccos (angle AOB) equals tangent + arc + tangent."""
    a, b, circle = np.array([-300.0, 40.0]), np.array([250.0, 10.0]), (0.0, 0.0, 100.0)
    x, tp, arc = bypass(a, b, circle)
    path = PlanarPath(np.array([a, tp[0], tp[1], b]), (None, arc, None))
    assert math.isclose(x, path.length_m, rel_tol=1e-12)
    # tangency: each straight piece is perpendicular to the radius at its tangent point
    for t, p in ((tp[0], a), (tp[1], b)):
        assert abs(np.dot(t - circle[:2], p - t)) < 1e-6
    # the bypass goes round the side facing AB (the centre is below AB here, so above the centre)
    assert arc.point(0.5)[1] > 0
    # the printed eq. (9) (arccos((l^2 - d1^2 - d2^2) / 2)) is not even defined here
    l2, d1, d2 = np.sum((b - a) ** 2), np.hypot(*a), np.hypot(*b)
    assert abs((l2 - d1 ** 2 - d2 ** 2) / 2) > 1
