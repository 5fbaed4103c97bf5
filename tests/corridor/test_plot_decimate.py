"""plan.png decimation (issue 16): time series keep their peaks, polylines stay within a pixel,
and only buildings near the route are drawn, the legend saying how many of how many."""

from __future__ import annotations

import importlib

import numpy as np
import shapely
from shapely.geometry import LineString, box

from groundplanner.scenario.model import Building

# the package exports the plot() function under the module's name
P = importlib.import_module("groundplanner.planners.corridor.plot")


def test_series_keeps_extremes_and_bounds_points():
    t = np.linspace(0, 100, 70_001)
    y = np.sin(t) + 0.01 * np.cos(37 * t)
    y[12_345] = 9.0                                   # a one-sample spike must survive
    y[50_000] = -7.0
    tt, yy = P._series(t, y)
    assert len(tt) <= P.SERIES_MAX + 4
    assert yy.max() == 9.0 and yy.min() == -7.0
    assert tt[0] == t[0] and tt[-1] == t[-1] and np.all(np.diff(tt) > 0)
    short = np.arange(10.0)
    assert np.array_equal(P._series(short, short)[0], short)


def test_simplify_stays_within_tolerance():
    s = np.linspace(0, 1000, 7000)
    xy = np.column_stack([s, 50 * np.sin(s / 80)])
    out = P._simplify(xy, 0.5)
    assert len(out) < len(xy) / 5
    assert np.allclose(out[0], xy[0]) and np.allclose(out[-1], xy[-1])
    line = LineString(out)
    assert max(line.distance(shapely.points(p)) for p in xy[::50]) <= 0.5 + 1e-9


def test_near_buildings_filters_far_ones():
    bs = [Building(id="near", footprint=box(0, 0, 10, 10), height_m=20.0),
          Building(id="far", footprint=box(5000, 5000, 5010, 5010), height_m=20.0),
          Building(id="edge", footprint=box(-P.NEAR_M - 5, 0, -P.NEAR_M + 5, 10), height_m=20.0)]
    got = [b.id for b in P._near_buildings(bs, np.array([0.0, 0.0]), np.array([100.0, 100.0]))]
    assert got == ["near", "edge"]
