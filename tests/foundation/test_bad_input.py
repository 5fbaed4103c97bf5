"""Every bad-input case: a one-line error naming the place, exit code 2, nothing written."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundplanner.cli import main

GOOD_ORDER = """\
id = "t"
buildings = "b.geojson"
vehicle = "li2022-evtol"

[origin]
lat = -35.363261
lon = 149.165230
ground_elevation_m = 10.0

[pickup]
x_m = 0.0
y_m = 0.0

[dropoff]
x_m = 500.0
y_m = 0.0
"""


def square(lon0, lat0, d=0.0005):
    return [[lon0, lat0], [lon0 + d, lat0], [lon0 + d, lat0 + d], [lon0, lat0 + d], [lon0, lat0]]


def building(coords, **props):
    return {"type": "Feature", "id": props.pop("id", "b1"),
            "geometry": {"type": "Polygon", "coordinates": [coords]},
            "properties": {"height": 20, **props}}


def collection(*features):
    return {"type": "FeatureCollection", "features": list(features)}


GOOD_B = collection(building(square(149.1672, -35.3636)))


def run(tmp_path: Path, order: str = GOOD_ORDER, buildings=GOOD_B, raw_buildings: str | None = None,
        extra=()):
    (tmp_path / "order.toml").write_text(order)
    if raw_buildings is not None:
        (tmp_path / "b.geojson").write_text(raw_buildings)
    elif buildings is not None:
        (tmp_path / "b.geojson").write_text(json.dumps(buildings))
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["plan", "--order", str(tmp_path / "order.toml"), "--out", str(out), *extra])
    return r, out


def assert_bad(r, out: Path, *fragments: str):
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1, r.output
    assert lines[0].startswith("error: ")
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])
    assert not out.exists()


def test_good_order_loads(tmp_path):
    (tmp_path / "order.toml").write_text(GOOD_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(GOOD_B))
    r = CliRunner().invoke(main, ["validate", "--order", str(tmp_path / "order.toml")])
    assert r.exit_code == 0, r.output
    assert "buildings  1;" in r.output


def test_malformed_toml(tmp_path):
    r, out = run(tmp_path, GOOD_ORDER.replace('id = "t"', 'id = "t'))
    assert_bad(r, out, "order.toml:1:", "TOML syntax error")


def test_malformed_json(tmp_path):
    r, out = run(tmp_path, raw_buildings='{"type": "FeatureCollection", "features": [\n  {"type": }]}')
    assert_bad(r, out, "b.geojson:2:", "JSON syntax error")


def test_unknown_field(tmp_path):
    r, out = run(tmp_path, GOOD_ORDER.replace("[pickup]\n", "[pickup]\nheigth_m = 3\n"))
    assert_bad(r, out, "order.toml:", "[pickup].heigth_m", "unknown field", "did you mean height_m?")


def test_missing_field(tmp_path):
    r, out = run(tmp_path, GOOD_ORDER.replace("y_m = 0.0\n\n[dropoff]", "\n[dropoff]"))
    assert_bad(r, out, "[pickup].y_m", "missing required field")


def test_wrong_type(tmp_path):
    r, out = run(tmp_path, GOOD_ORDER.replace('id = "t"\n', 'id = "t"\npayload_kg = "2 kg"\n'))
    assert_bad(r, out, "order.toml:2", "payload_kg", "expected a number in kg")


def test_wrong_unit_height_string(tmp_path):
    b = collection(building(square(149.1672, -35.3636), height="60 ft"))
    r, out = run(tmp_path, buildings=b)
    assert_bad(r, out, "feature 0 (id b1)", "not a number of metres")


def test_self_intersecting_polygon(tmp_path):
    lon, lat = 149.1672, -35.3636
    bowtie = [[lon, lat], [lon + 0.001, lat + 0.001], [lon + 0.001, lat], [lon, lat + 0.001], [lon, lat]]
    r, out = run(tmp_path, buildings=collection(building(square(149.17, -35.36), id="ok"), building(bowtie, id="bow")))
    assert_bad(r, out, "feature 1 (id bow)", "invalid polygon", "Self-intersection")


def test_self_intersecting_polygon_repaired_when_asked(tmp_path):
    lon, lat = 149.1672, -35.3636
    bowtie = [[lon, lat], [lon + 0.001, lat + 0.001], [lon + 0.001, lat], [lon, lat + 0.001], [lon, lat]]
    (tmp_path / "order.toml").write_text(GOOD_ORDER.replace('id = "t"\n', 'id = "t"\nrepair_invalid = true\n'))
    (tmp_path / "b.geojson").write_text(json.dumps(collection(building(bowtie, id="bow"))))
    r = CliRunner().invoke(main, ["validate", "--order", str(tmp_path / "order.toml")])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("h,word", [(-5, "negative height"), (5000, "absurd height")])
def test_bad_heights(tmp_path, h, word):
    r, out = run(tmp_path, buildings=collection(building(square(149.1672, -35.3636), height=h)))
    assert_bad(r, out, "feature 0 (id b1)", word)


def test_pickup_inside_building_plus_clearance(tmp_path):
    # the building sits ~3 m east of the pickup; default clearance is 5 m
    b = collection(building(square(149.165263, -35.3633, 0.0005)))
    r, out = run(tmp_path, buildings=b)
    assert_bad(r, out, "pickup", "building b1", "clearance 5 m")


def test_dropoff_inside_building(tmp_path):
    b = collection(building(square(149.1705, -35.3635, 0.0006), id="tower"))
    r, out = run(tmp_path, buildings=b)
    assert_bad(r, out, "dropoff", "inside building tower")


def test_latlon_out_of_range_in_buildings(tmp_path):
    r, out = run(tmp_path, buildings=collection(building(square(190.0, -35.3636))))
    assert_bad(r, out, "feature 0", "out of range")


def test_latlon_out_of_range_in_order(tmp_path):
    r, out = run(tmp_path, GOOD_ORDER.replace("lat = -35.363261", "lat = -135.363261"))
    assert_bad(r, out, "[origin]", "latitude -135.363261 out of range")


def test_empty_building_set(tmp_path):
    r, out = run(tmp_path, buildings=collection())
    assert_bad(r, out, "b.geojson", "no buildings")


def test_file_not_there(tmp_path):
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["plan", "--order", str(tmp_path / "nope.toml"), "--out", str(out)])
    assert_bad(r, out, "nope.toml", "file not found")


def test_buildings_file_not_there(tmp_path):
    r, out = run(tmp_path, buildings=None)
    assert_bad(r, out, "b.geojson", "file not found")


def test_unknown_vehicle(tmp_path):
    r, out = run(tmp_path, GOOD_ORDER.replace('vehicle = "li2022-evtol"', 'vehicle = "li2022-evtool"'))
    assert_bad(r, out, "unknown vehicle 'li2022-evtool'")


def test_unknown_mission():
    r = CliRunner().invoke(main, ["validate", "--mission", "nowhere"])
    assert r.exit_code == 2 and "unknown mission 'nowhere'" in r.output


def test_missing_height_uses_default_with_one_warning(tmp_path, caplog):
    feats = [building(square(149.167 + 0.0015 * i, -35.3634), id=f"b{i}") for i in range(3)]  # in the area
    for f in feats:
        del f["properties"]["height"]
    feats[0]["properties"]["building:levels"] = 4
    (tmp_path / "order.toml").write_text(GOOD_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(collection(*feats)))
    from groundplanner.scenario import load_order
    with caplog.at_level("WARNING"):
        sc = load_order(tmp_path / "order.toml")
    assert [b.height_m for b in sc.buildings] == [12.0, 10.0, 10.0]
    warnings = [r for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 1 and "2 of 3 buildings" in warnings[0].getMessage()
    # the warning says which ones, so that a user can look them up
    assert "b1, b2" in warnings[0].getMessage()


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_out_where_nothing_can_be_written_is_exit_2(tmp_path):
    # /proc refuses new files even to root, whom access() lets through: was exit 4 (internal error)
    out = Path("/proc/groundplanner-qa-out")
    r = CliRunner().invoke(main, ["plan", "--out", str(out)])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: --out:") and "cannot be written" in lines[0]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("suffix", [".kml", ".plan"])
def test_export_to_a_folder_that_refuses_files_is_exit_2(tmp_path, suffix):
    from groundplanner.formats import write_mission
    from groundplanner.mission.items import Mission, MissionItem

    src = write_mission(Mission(-35.36, 149.16, 10.0, items=(MissionItem(command=22, z=10.0),)).renumbered(),
                        tmp_path / "m.plan")
    target = f"/proc/groundplanner-qa{suffix}"
    r = CliRunner().invoke(main, ["export", str(src), "-o", target])
    assert r.exit_code == 2, r.output            # was exit 4, an internal error
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {target}: cannot write here")


def test_quiet_hides_log_warnings_but_keeps_the_verdicts_own(tmp_path):
    # -q is for scripts: the log's warning (missing heights) goes, but what the GO rests on (the
    # vehicle has no calibrated margin) is still said; the results still go to stdout
    feats = [building(square(149.167 + 0.0015 * i, -35.3634), id=f"b{i}") for i in range(2)]
    del feats[1]["properties"]["height"]
    (tmp_path / "order.toml").write_text(GOOD_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(collection(*feats)))
    args = ["plan", "--order", str(tmp_path / "order.toml")]
    loud = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "a")])
    quiet = CliRunner().invoke(main, ["-q", *args, "--out", str(tmp_path / "b")])
    assert loud.exit_code == quiet.exit_code == 0, (loud.output, quiet.output)
    assert "have no height or building:levels" in loud.stderr
    assert "have no height or building:levels" not in quiet.stderr
    for r in (loud, quiet):
        assert "warning: the energy margin is unknown" in r.stderr
        assert "check: GO" in r.stdout
