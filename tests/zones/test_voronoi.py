"""Faithful mode (002 sections 3.1-3.3): Voronoi safe nodes, eq. (9) edges, Floyd."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from groundplanner.planners.zones.circles import shortest_path_circles
from groundplanner.planners.zones.voronoi import safe_nodes, shortest_path_voronoi

from .conftest import AREA, GOAL, START, TABLE3, circles_at


def test_table3_safe_nodes_reproduced_one_to_one():
    nodes = safe_nodes(circles_at(10), AREA)
    paper = np.array(list(TABLE3.values()), float)
    d = np.hypot(paper[:, None, 0] - nodes[None, :, 0], paper[:, None, 1] - nodes[None, :, 1])
    rows, cols = linear_sum_assignment(d)  # one to one: j1 and m1 are 7 m apart
    matched = int(np.sum(d[rows, cols] <= 25.0))
    assert matched >= 10, (matched, dict(zip(np.array(list(TABLE3))[rows], np.round(d[rows, cols], 1))))


def test_safe_nodes_are_free_and_in_the_area():
    for h in (10, 20, 30, 40):
        c = circles_at(h)
        for x, y in safe_nodes(c, AREA):
            assert AREA.buffer(1e-6).contains(__import__("shapely").geometry.Point(x, y))
            assert np.all(np.hypot(c[:, 0] - x, c[:, 1] - y) > c[:, 2])


def test_no_safe_nodes_with_fewer_than_three_buildings():
    assert len(safe_nodes(circles_at(50), AREA)) == 0  # only building 20 (Table 5-6 text, 50 m)


@pytest.mark.parametrize("h", (10, 20, 30, 40, 50))
def test_voronoi_path_is_feasible_and_never_shorter_than_exact(h):
    c = circles_at(h)
    path, _ = shortest_path_voronoi(START, GOAL, c, AREA)
    exact = shortest_path_circles(START, GOAL, c, AREA)
    assert path is not None
    assert path.length_m >= exact.length_m - 1e-6
    pts = path.polyline(0.05)
    import shapely
    from shapely.geometry import LineString

    samples = shapely.get_coordinates(shapely.segmentize(LineString(pts), 0.5))
    d = np.hypot(samples[:, None, 0] - c[None, :, 0], samples[:, None, 1] - c[None, :, 1])
    assert np.all(d >= c[None, :, 2] - 1e-6)


def test_single_circle_faithful_equals_exact():
    """With one circle and no safe node, Floyd picks the eq. (9) bypass: the exact optimum."""
    c = circles_at(50)
    path, nodes = shortest_path_voronoi(START, GOAL, c, AREA)
    assert len(nodes) == 0
    assert path.length_m == pytest.approx(shortest_path_circles(START, GOAL, c, AREA).length_m, rel=1e-9)


def test_two_blocking_buildings_means_no_edge():
    # two circles on the start-goal line and nothing else: no safe node (< 3 centres), no edge
    c = np.array([[700.0, 365.0, 100.0], [1500.0, 365.0, 100.0]])
    path, nodes = shortest_path_voronoi((0.0, 365.0), (2200.0, 365.0), c, AREA)
    assert len(nodes) == 0 and path is None
