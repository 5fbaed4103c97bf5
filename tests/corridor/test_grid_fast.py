"""The voxel grid's flight-area test (occupancy._columns_covered) gives shapely.covers of every
column square, exactly, on convex, concave, holed and multi-part areas and several resolutions
(issue 16: the squares away from the boundary are decided by their centres)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from groundplanner.planners.corridor.occupancy import _columns_covered

AREAS = {
    "rectangle": Polygon([(-300, -800), (4300, -800), (4300, 1200), (-300, 1200)]),
    "concave": Polygon([(0, 0), (1000, 200), (800, 900), (300, 600), (100, 1000)]),
    "holed": Polygon([(0, 0), (1000, 0), (1000, 1000), (0, 1000)], [[(300, 300), (600, 300), (600, 700)]]),
    "two parts": shapely.union(Polygon([(0, 0), (400, 0), (400, 400)]),
                               Polygon([(500, 500), (900, 500), (900, 900), (500, 900)])),
    "grid-aligned": Polygon([(0, 0), (500, 0), (500, 250), (250, 250), (250, 500), (0, 500)]),
}


@pytest.mark.parametrize("name", sorted(AREAS))
@pytest.mark.parametrize("r", [12.5, 7.0, 50.0])
def test_same_as_covers_on_every_square(name, r):
    area = AREAS[name].buffer(1e-6)          # as Airspace keeps it (the gap tolerance)
    shapely.prepare(area)
    x0 = -350.0 + np.arange(int(5000 / r)) * r
    y0 = -850.0 + np.arange(int(2200 / r)) * r
    X, Y = np.meshgrid(x0, y0, indexing="ij")
    want = shapely.covers(area, shapely.box(X.ravel(), Y.ravel(), X.ravel() + r, Y.ravel() + r)).reshape(X.shape)
    got = _columns_covered(area, x0, y0, r)
    assert want.any() and not want.all()
    assert np.array_equal(got, want)
