"""Property: over random hills and ridges, a zones plan with the DEM is either refused or GO, and
its flown path keeps the vertical clearance above the DEM away from the pads."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from groundplanner.errors import InfeasibleError
from groundplanner.pipeline import plan_scenario
from groundplanner.scenario import load_order

from .dem import BASE_M, write_dem, write_order

AREA = (-200.0, -300.0, 1700.0, 300.0)


@settings(max_examples=6, deadline=None)
@given(height=st.floats(5.0, 90.0), x0=st.floats(300.0, 1200.0), y0=st.floats(-250.0, 250.0),
       sigma=st.floats(40.0, 250.0), grade=st.floats(-0.02, 0.02), cell=st.sampled_from([10.0, 25.0]))
def test_plan_over_random_terrain_keeps_the_clearance(tmp_path_factory, height, x0, y0, sigma, grade, cell):
    d = tmp_path_factory.mktemp("prop")

    def ground(x, y):
        return BASE_M + grade * x + height * np.exp(-((x - x0) ** 2 + (y - y0) ** 2) / (2 * sigma ** 2))

    write_dem(d / "dem.tif", ground, cell_m=cell)
    sc = load_order(write_order(d, area=AREA, extra="terrain_error_m = 1.5"))
    try:
        res = plan_scenario(sc)
    except InfeasibleError:
        return
    assert res.check.verdict == "GO", res.check.reasons
    pb = res.check.playback
    xy, z = pb.pos_m[:, :2], pb.pos_m[:, 2]
    o = sc.order
    away = np.ones(len(z), bool)
    for p in (o.pickup, o.dropoff):
        away &= np.hypot(xy[:, 0] - p.x_m, xy[:, 1] - p.y_m) > 5.0
    g = sc.ground_m(xy[:, 0], xy[:, 1])
    assert (z[away] - g[away] >= o.clearance_v_m + 1.5 - 0.1).all()
