"""The check with terrain: vertical clearance above the DEM and above roofs on sloped ground."""

import dataclasses

import numpy as np

import pytest

from groundplanner.pipeline import plan_scenario
from groundplanner.playback import check
from groundplanner.scenario import load_order

from .dem import hill, slope, write_dem, write_order

AREA = (-200.0, -300.0, 1700.0, 300.0)


@pytest.fixture(scope="module")
def hill_case(tmp_path_factory):
    d = tmp_path_factory.mktemp("hill")
    write_dem(d / "dem.tif", hill(60.0), cell_m=20.0)
    with_dem = load_order(write_order(d, area=AREA))
    flat = dataclasses.replace(with_dem, terrain=None)
    return flat, with_dem


def test_flat_planning_cuts_the_hill_and_the_check_says_no_go(hill_case):
    flat, with_dem = hill_case
    res = plan_scenario(flat, check=True)
    assert res.check.verdict == "GO"          # on flat ground the plan is fine
    chk = check(res.mission, with_dem)
    assert chk.verdict == "NO-GO"
    terr = [v for v in chk.violations if v["kind"] == "terrain"]
    assert terr, chk.reasons
    worst = max(terr, key=lambda v: v["worst_m"])
    # the worst place is over the summit (750, 0), and the reason names it in local and WGS84
    assert abs(worst["x_m"] - 750.0) < 150.0 and abs(worst["y_m"]) < 150.0
    msg = next(r for r in chk.reasons if "terrain" in r)
    assert "lat 47." in msg and "lon 8." in msg and "AMSL" in msg


def test_terrain_error_enters_the_clearance(tmp_path):
    write_dem(tmp_path / "dem.tif", slope(0.0), cell_m=20.0)   # flat DEM at the origin's height
    sc = load_order(write_order(tmp_path, area=AREA, clearance_v_m=5.0))
    res = plan_scenario(dataclasses.replace(sc, terrain=None), check=False)
    cruise = max(it.z for it in res.mission.items if it.command == 16)
    assert check(res.mission, sc).verdict == "GO"
    # the same DEM said to be off by more than the cruise height's margin: NO-GO
    err = cruise - 5.0 + 1.0
    bad = dataclasses.replace(sc, terrain=dataclasses.replace(sc.terrain, error_m=err, _cache={}))
    chk = check(res.mission, bad)
    assert chk.verdict == "NO-GO" and any("terrain error" in r for r in chk.reasons)


def test_roof_on_a_slope_counts_its_ground(tmp_path):
    """A 10 m house on ground 30 m above home: a route at 25 m above home flies into it."""
    write_dem(tmp_path / "dem.tif", slope(0.0), cell_m=20.0)
    ring = [(700, -20), (760, -20), (760, 20), (700, 20), (700, -20)]
    flat_sc = load_order(write_order(tmp_path, area=AREA, buildings=[("low", ring, 10.0)], clearance_v_m=5.0))
    res = plan_scenario(dataclasses.replace(flat_sc, terrain=None), check=False)
    write_dem(tmp_path / "dem2.tif", lambda x, y: 400.0 + 30.0 * ((x > 650) & (x < 810) & (abs(y) < 80)),
              cell_m=20.0)
    raised = load_order(write_order(tmp_path, area=AREA, terrain="dem2.tif", buildings=[("low", ring, 10.0)],
                                    clearance_v_m=5.0))
    chk = check(res.mission, raised)
    assert chk.verdict == "NO-GO"
    assert any(v["kind"] in ("inside building", "clearance") and v["building_id"] == "low" for v in chk.violations)


def test_zones_plan_with_the_dem_keeps_its_clearance_over_the_hill(hill_case):
    """Acceptance (issue 19): with the DEM the plan clears the 60 m hill and the check says GO."""
    _, with_dem = hill_case
    res = plan_scenario(with_dem, check=True)
    assert res.check.verdict == "GO", res.check.reasons
    assert not [v for v in res.check.violations if v["kind"] in ("terrain", "below ground")]
    # the flown path stays clearance_v above the DEM along the whole route, beyond the pads
    pb = res.check.playback
    xy, z = pb.pos_m[:, :2], pb.pos_m[:, 2]
    g = with_dem.ground_m(xy[:, 0], xy[:, 1])
    away = (np.hypot(xy[:, 0], xy[:, 1]) > 10) & (np.hypot(xy[:, 0] - 1500, xy[:, 1]) > 10)
    assert (z[away] - g[away] >= with_dem.order.clearance_v_m - 0.1).all()


def test_pads_on_their_own_ground(tmp_path):
    """Drop-off 30 m above the pickup's ground: the mission lands there (relative altitude +30 m)
    and the planner's climb starts from each pad's own ground."""
    write_dem(tmp_path / "dem.tif", slope(0.02), cell_m=20.0)
    sc = load_order(write_order(tmp_path, area=AREA))
    assert sc.pad_z_m(sc.order.dropoff) == pytest.approx(30.0, abs=0.3)
    res = plan_scenario(sc, check=True)
    assert res.check.verdict == "GO", res.check.reasons
    land = [it for it in res.mission.items if it.command == 21][-1]
    assert land.z == pytest.approx(sc.pad_z_m(sc.order.dropoff) - sc.pad_z_m(sc.order.pickup), abs=1e-3)
    assert res.mission.home_alt_m == pytest.approx(float(sc.ground_amsl_m(0.0, 0.0)), abs=1e-6)


def test_corridor_plan_carries_the_terrain(tmp_path):
    """The corridor's voxel map holds the hill: its plan says GO, the same order planned on flat
    ground cuts the hill and the check refuses it."""
    write_dem(tmp_path / "dem.tif", hill(40.0, x0_m=250.0, sigma_m=70.0), bounds_m=(-400, -400, 900, 400))
    sc = load_order(write_order(tmp_path, area=(-150.0, -200.0, 650.0, 200.0), dropoff=(500.0, 0.0),
                                extra='planner = "corridor"\nmission_time_s = 100'))
    res = plan_scenario(sc, planner_options={"slots": 20})
    assert res.check.verdict == "GO", res.check.reasons
    flat = plan_scenario(dataclasses.replace(sc, terrain=None), planner_options={"slots": 20}, check=False)
    chk = check(flat.mission, sc)
    assert chk.verdict == "NO-GO" and any(v["kind"] == "terrain" for v in chk.violations)


def test_valley_between_rims(tmp_path):
    """Pads on the rims of a 40 m deep valley: a constant level crosses it; the take-off climbs
    from the pickup's ground and the flown path keeps the clearance over both slopes."""
    valley = lambda x, y: 440.0 - 40.0 * np.exp(-((x - 750.0) ** 2) / (2 * 200.0 ** 2))  # noqa: E731
    write_dem(tmp_path / "dem.tif", valley, cell_m=20.0)
    sc = load_order(write_order(tmp_path, area=AREA, origin_elev=None))
    assert sc.frame.ground_elevation_m == pytest.approx(440.0, abs=0.5)
    assert float(sc.ground_m(750.0, 0.0)) == pytest.approx(-40.0, abs=0.5)  # below local z = 0
    res = plan_scenario(sc)
    assert res.check.verdict == "GO", res.check.reasons
    pb = res.check.playback
    g = sc.ground_m(pb.pos_m[:, 0], pb.pos_m[:, 1])
    assert (pb.pos_m[:, 2] >= g - 0.1).all()
    # the level is set by the rims (the pads' surroundings), not by the valley floor
    assert res.route.extras["selected_height_m"] >= 10.0 - 0.5
