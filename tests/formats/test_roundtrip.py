"""read(write(m)) == m for .waypoints and .plan over generated missions (hypothesis)."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings

from groundplanner.formats import (
    dumps_plan, dumps_waypoints, loads_plan, loads_waypoints, read_mission, write_mission,
)
from groundplanner.mission.items import Mission

from .mission_strategies import COMMANDS, missions

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(missions(with_fence_rally=False, plan_fields=False))
def test_waypoints_roundtrip(m: Mission):
    back = loads_waypoints(dumps_waypoints(m))
    assert back == m
    assert back.items == m.items


@SETTINGS
@given(missions())
def test_plan_roundtrip(m: Mission):
    back = loads_plan(dumps_plan(m))
    assert back == m
    assert (back.fence, back.rally) == (m.fence, m.rally)


@settings(max_examples=10, deadline=None)
@given(missions())
def test_file_roundtrip_through_paths(tmp_path_factory, m: Mission):
    d = tmp_path_factory.mktemp("rt")
    write_mission(m, d / "m.plan")
    assert read_mission(d / "m.plan") == m
    write_mission(m, d / "m.waypoints")
    w = read_mission(d / "m.waypoints")
    assert (w.home_lat_deg, w.home_lon_deg, w.home_alt_m, w.items) == (
        m.home_lat_deg, m.home_lon_deg, m.home_alt_m, m.items)
    assert not list(d.glob(".*.tmp")), "atomic write left a temp file"


def test_generated_missions_use_every_command():
    """The strategy reaches every command (guards the 'every command used' requirement)."""
    from hypothesis import Phase, find, settings

    # generate only: shrinking the example found to a minimal one took minutes and proves nothing
    m = find(missions(), lambda m: {it.command for it in m.items} >= set(COMMANDS),
             settings=settings(phases=[Phase.generate], max_examples=500, database=None))
    assert {it.command for it in m.items} >= set(COMMANDS)


def test_nan_params_survive_plan_as_null():
    from groundplanner.mission.items import MissionItem

    m = Mission(10.0, 20.0, 5.0, items=(MissionItem(command=16, param4=math.nan, x=1, y=2, z=3.0),)).renumbered()
    text = dumps_plan(m)
    assert "null" in text
    assert math.isnan(loads_plan(text).items[0].param4)
    assert math.isnan(loads_waypoints(dumps_waypoints(m)).items[0].param4)


def test_report_json_and_bare_mission_json(tmp_path):
    import json

    from groundplanner.mission.items import MissionItem

    m = Mission(47.1, 8.2, 400.0, items=(MissionItem(command=16, x=471000001, y=82000001, z=30.0),)).renumbered()
    (tmp_path / "report.json").write_text(json.dumps({"verdict": "GO", "mission": m.to_dict()}))
    (tmp_path / "mission.json").write_text(json.dumps(m.to_dict()))
    assert read_mission(tmp_path / "report.json") == m
    assert read_mission(tmp_path / "mission.json") == m
