"""The bundled sloped-city mission: its DEM is what the generator writes, it plans GO over the
ridge, and the flat-ground plan of the same order is refused by the check with the DEM."""

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import rasterio

from groundplanner.pipeline import plan_scenario
from groundplanner.playback import check
from groundplanner.scenario import load_order

ROOT = Path(__file__).resolve().parents[2]
ORDER = ROOT / "missions" / "terrain-sloped-city" / "order.toml"


def test_dem_is_the_generators(tmp_path):
    spec = importlib.util.spec_from_file_location("gen", ROOT / "examples" / "make_terrain_sloped_city.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    gen.main(tmp_path / "dem.tif")
    with rasterio.open(tmp_path / "dem.tif") as a, rasterio.open(ORDER.parent / "dem.tif") as b:
        assert a.crs == b.crs and a.transform == b.transform
        assert np.array_equal(a.read(1), b.read(1))


def test_plans_go_over_the_ridge_and_flat_planning_is_refused():
    sc = load_order(ORDER)
    assert sc.terrain is not None and sc.terrain_error_m == 2.0
    res = plan_scenario(sc)
    assert res.check.verdict == "GO", res.check.reasons
    t = res.report["scenario"]["terrain"]
    assert t["pickup_ground_m_amsl"] == 400.0 and t["dropoff_ground_m_amsl"] == 439.0 and t["error_m"] == 2.0
    assert any(f["role"] == "terrain" for f in res.report["scenario"]["inputs"])
    ridge_top = 400 + 0.03 * 800 + 50 - 400      # local z of the ridge crest (about 74 m)
    assert res.route.extras["selected_height_m"] >= ridge_top + 2.0 + 10.0 - 1.0
    flat = plan_scenario(dataclasses.replace(sc, terrain=None), check=False)
    chk = check(flat.mission, sc)
    assert chk.verdict == "NO-GO" and any(v["kind"] == "terrain" for v in chk.violations)


def test_plan_writes_terrain_png_only_with_a_dem(tmp_path):
    from groundplanner.pipeline import OUTPUT_FILES, write_outputs

    sc = load_order(ORDER)
    res = plan_scenario(sc)
    paths = write_outputs(res, tmp_path / "dem")
    assert (tmp_path / "dem" / "terrain.png").stat().st_size > 10_000
    assert sorted(p.name for p in paths) == sorted(OUTPUT_FILES + ("terrain.png",))
    flat = plan_scenario(dataclasses.replace(sc, terrain=None), check=False)
    write_outputs(flat, tmp_path / "flat")
    assert sorted(p.name for p in (tmp_path / "flat").iterdir()) == sorted(OUTPUT_FILES)
