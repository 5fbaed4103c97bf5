"""Readers reject malformed files with InputError (exit 2) saying where: line for .waypoints,
JSON path for .plan and report.json."""

from __future__ import annotations

import json

import pytest

from groundplanner.errors import InputError
from groundplanner.formats import dumps_plan, loads_plan, loads_waypoints, read_mission
from groundplanner.mission.items import Mission, MissionItem

GOOD_WP = (
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0\t0\t0\t0\t47.3977419\t8.5455938\t488.0\t1\n"
    "1\t0\t3\t22\t0\t0\t0\t0\t47.3977419\t8.5455938\t30.0\t1\n"
    "2\t0\t3\t16\t0\t2\t0\t0\t47.3987419\t8.5465938\t30.0\t1\n"
)


def test_good_waypoints_parse():
    m = loads_waypoints(GOOD_WP)
    assert len(m.items) == 2 and m.items[1].x == 473987419 and m.home_alt_m == 488.0


@pytest.mark.parametrize("text, line, words", [
    ("", 1, "header"),
    ("QGC WPL 100\n", 1, "header"),
    ("QGC WPL 110\n", 2, "home"),
    (GOOD_WP.replace("2\t0\t3\t16\t0\t2", "2\t0\t3\t16\t0"), 4, "12"),
    (GOOD_WP.replace("47.3987419", "forty"), 4, "latitude"),
    (GOOD_WP.replace("47.3987419", "91.0"), 4, "outside"),
    (GOOD_WP.replace("8.5465938", "-180.5"), 4, "longitude"),
    (GOOD_WP.replace("1\t0\t3\t22", "5\t0\t3\t22"), 3, "seq"),
    (GOOD_WP.replace("\t22\t", "\t2.5\t"), 3, "integer"),
    (GOOD_WP.replace("\t22\t", "\t70000\t"), 3, "command"),
    (GOOD_WP.replace("30.0\t1\n", "x\t1\n", 1), 3, "altitude"),
    (GOOD_WP.replace("\t0\t2\t0\t0\t", "\t0\tabc\t0\t0\t"), 4, "param2"),
    (GOOD_WP.replace("30.0\t1\n", "30.0\t7\n", 1), 3, "autocontinue"),
    (GOOD_WP.replace("488.0", "nan"), 2, "home altitude"),
])
def test_malformed_waypoints(text, line, words):
    with pytest.raises(InputError) as err:
        loads_waypoints(text, where="m.waypoints")
    msg = str(err.value)
    assert msg.startswith(f"m.waypoints:{line}:"), msg
    assert words in msg, msg
    assert "\n" not in msg


def _plan() -> dict:
    m = Mission(47.0, 8.0, 400.0, items=(MissionItem(command=16, x=470000001, y=80000001, z=30.0),),
                fence=tuple(MissionItem(command=5001, frame=0, param1=3.0, x=470000000 + i, y=80000000 + 7 * i,
                                        mission_type=1, autocontinue=0) for i in range(3)),
                rally=(MissionItem(command=5100, x=470000005, y=80000005, z=50.0, mission_type=2, autocontinue=0),)
                ).renumbered()
    return json.loads(dumps_plan(m))


def _mutate(path: str, value):
    d = _plan()
    keys = path.split(".")
    obj = d
    for k in keys[:-1]:
        obj = obj[int(k)] if k.isdigit() else obj[k]
    last = keys[-1]
    if value is KeyError:
        del obj[int(last) if last.isdigit() else last]
    elif last.isdigit():
        obj[int(last)] = value
    else:
        obj[last] = value
    return json.dumps(d)


def test_good_plan_parses():
    m = loads_plan(json.dumps(_plan()))
    assert len(m.items) == 1 and len(m.fence) == 3 and len(m.rally) == 1


@pytest.mark.parametrize("path, value, jpath", [
    ("fileType", "Mission", "$.fileType"),
    ("version", 2, "$.version"),
    ("mission", KeyError, "$.mission"),
    ("mission.version", 1, "$.mission.version"),
    ("mission.plannedHomePosition", [1, 2], "$.mission.plannedHomePosition"),
    ("mission.plannedHomePosition.0", 95.0, "$.mission.plannedHomePosition[0]"),
    ("mission.items", {}, "$.mission.items"),
    ("mission.items.0.type", "ComplexItem", "$.mission.items[0].type"),
    ("mission.items.0.command", "sixteen", "$.mission.items[0].command"),
    ("mission.items.0.frame", KeyError, "$.mission.items[0].frame"),
    ("mission.items.0.autoContinue", 1, "$.mission.items[0].autoContinue"),
    ("mission.items.0.params", [0, 0, 0], "$.mission.items[0].params"),
    ("mission.items.0.params.4", 123.0, "$.mission.items[0].params[4]"),
    ("mission.items.0.params.6", "high", "$.mission.items[0].params[6]"),
    ("mission.cruiseSpeed", "fast", "$.mission.cruiseSpeed"),
    ("geoFence.polygons.0.polygon", [[47.0, 8.0]], "$.geoFence.polygons[0].polygon"),
    ("geoFence.polygons.0.polygon.1", [47.0], "$.geoFence.polygons[0].polygon[1]"),
    ("geoFence.polygons.0.inclusion", "yes", "$.geoFence.polygons[0].inclusion"),
    ("geoFence.circles", [{"inclusion": False, "circle": {"center": [47, 8], "radius": -1}}],
     "$.geoFence.circles[0].circle.radius"),
    ("rallyPoints.points.0", [47.0, 8.0], "$.rallyPoints.points[0]"),
])
def test_malformed_plan(path, value, jpath):
    with pytest.raises(InputError) as err:
        loads_plan(_mutate(path, value), where="m.plan")
    msg = str(err.value)
    assert msg.startswith(f"m.plan: {jpath}"), msg
    assert "\n" not in msg


def test_plan_not_json():
    with pytest.raises(InputError, match=r"m.plan: invalid JSON at line 1"):
        loads_plan("{nope", where="m.plan")


@pytest.mark.parametrize("doc, words", [
    ([], "$: expected a JSON object"),
    ({"verdict": "GO"}, "no \"home\""),
    ({"mission": 5}, "$.mission: expected"),
    ({"mission": {"home": {"lat_deg": 1}}}, "$.mission.home"),
    ({"mission": {"home": {"lat_deg": 1, "lon_deg": 2, "alt_m": 3}, "items": [{"command": 16, "x": 1.5}]}},
     "$.mission.items[0].x"),
    ({"home": {"lat_deg": 1, "lon_deg": 2, "alt_m": 3}, "items": [{"x": 1}]}, "$.items[0]"),
])
def test_malformed_report_json(tmp_path, doc, words):
    p = tmp_path / "report.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(InputError) as err:
        read_mission(p)
    assert words in str(err.value)


def test_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_mission(tmp_path / "nope.plan")
    (tmp_path / "m.csv").write_text("a,b\n")
    with pytest.raises(InputError, match="not a .waypoints"):
        read_mission(tmp_path / "m.csv")
    (tmp_path / "m.kml").write_text("<kml/>")
    with pytest.raises(InputError, match="not read back"):
        read_mission(tmp_path / "m.kml")
