"""One input gate for mission files (issue 14): whatever the format, check, simulate, export and
upload accept the same missions and refuse the rest with one line and exit 2, never a traceback."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import fuzz_examples
from groundplanner.cli import main
from groundplanner.formats import read_mission, write_mission
from groundplanner.mission.items import Mission, MissionItem
from groundplanner.scenario import load_mission


@pytest.fixture(scope="module")
def mission() -> Mission:
    sc = load_mission("li2022-urban")
    pad = sc.order.pickup
    lat, lon = sc.frame.to_wgs84(pad.x_m, pad.y_m)
    items = [MissionItem(command=22, z=30.0), MissionItem(command=178, frame=2, param1=1, param2=8, param3=-1)]
    for k in (1, 2):
        la, lo = sc.frame.to_wgs84(pad.x_m + 40.0 * k, pad.y_m + 20.0 * k)
        items.append(MissionItem(command=16, x=round(la * 1e7), y=round(lo * 1e7), z=30.0, param4=math.nan))
    items.append(MissionItem(command=21, x=items[-1].x, y=items[-1].y, z=0.0))
    return Mission(float(lat), float(lon), float(sc.frame.ground_elevation_m + pad.height_m),
                   items=tuple(items)).renumbered()


def _report(tmp_path, m: Mission, edit=None):
    d = {"mission": m.to_dict(), "verdict": "GO"}
    if edit is not None:
        edit(d["mission"])
    p = tmp_path / "report.json"
    p.write_text(json.dumps(d))
    return p


def _run(args):
    res = CliRunner().invoke(main, args)
    return res.exit_code, res.output


def _commands(path, tmp_path):
    return {
        "check": ["check", str(path), "--mission", "li2022-urban"],
        "simulate": ["simulate", str(path), "--mission", "li2022-urban", "-o", str(tmp_path / "pb.csv")],
        "export": ["export", str(path), "--format", "plan", "-o", str(tmp_path / "out.plan")],
        "upload": ["upload", str(path), "--connect", "udpout:127.0.0.1:9", "--heartbeat-timeout", "0.2",
                   "--no-progress"],
    }


def _set(path, value):
    def edit(m):
        node = m
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return edit


@pytest.mark.parametrize("edit,needle", [
    (_set(("home", "lat_deg"), "abc"), "home latitude"),
    (_set(("home", "lat_deg"), 200.0), "home latitude"),
    (_set(("home", "alt_m"), None), "home altitude"),
    (_set(("cruise_speed_mps",), "fast"), "cruise_speed_mps"),
    (_set(("items", 1, "param2"), None), "mission item 2 (DO_CHANGE_SPEED)"),
    (_set(("items", 2, "z"), float("inf")), "mission item 3 (NAV_WAYPOINT)"),
])
@pytest.mark.parametrize("command", ["check", "simulate", "export", "upload"])
def test_every_command_refuses_the_same_bad_report_in_one_line(tmp_path, mission, edit, needle, command):
    path = _report(tmp_path, mission, edit)
    code, out = _run(_commands(path, tmp_path)[command])
    assert code == 2, out
    lines = out.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and str(path) in lines[0], out
    assert not (tmp_path / "out.plan").exists() and not (tmp_path / "pb.csv").exists()


@pytest.mark.parametrize("line_edit,needle", [
    (lambda cols: cols.__setitem__(4, "nan") if cols[3] == "177" else None, "DO_JUMP"),
    (lambda cols: cols.__setitem__(5, "nan") if cols[3] == "178" else None, "DO_CHANGE_SPEED"),
])
def test_waypoints_and_plan_pass_the_same_gate(tmp_path, mission, line_edit, needle):
    m = Mission(mission.home_lat_deg, mission.home_lon_deg, mission.home_alt_m,
                items=mission.items[:4] + (MissionItem(command=177, frame=2, param1=2, param2=1),)
                + mission.items[4:]).renumbered()
    wp = write_mission(m, tmp_path / "m.waypoints")
    rows = wp.read_text().splitlines()
    out = [rows[0]]
    for r in rows[1:]:
        cols = r.split("\t")
        line_edit(cols)
        out.append("\t".join(cols))
    wp.write_text("\n".join(out) + "\n")
    for command in ("check", "export"):
        code, text = _run(_commands(wp, tmp_path)[command])
        assert code == 2 and needle in text and "Traceback" not in text, text


def test_what_export_writes_its_reader_reads(tmp_path, mission):
    path = _report(tmp_path, mission)
    for fmt in ("plan", "waypoints"):
        out = tmp_path / f"m.{fmt}"
        code, text = _run(["export", str(path), "--format", fmt, "-o", str(out)])
        assert code == 0, text
        assert read_mission(out).items == mission.items


_VALUES = st.sampled_from([None, "x", True, [], {}, float("nan"), float("inf"), -1e12, 1e12, -1, 0, 2.5,
                           70000, -2 ** 31])
_FIELDS = st.sampled_from(["command", "frame", "param1", "param2", "param3", "param4", "x", "y", "z",
                           "seq", "autocontinue"])


@settings(max_examples=fuzz_examples(20), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.integers(0, 4), _FIELDS, _VALUES), min_size=1, max_size=3),
       st.sampled_from(["check", "export"]))
def test_random_mutations_end_in_a_verdict_or_one_line(tmp_path, mission, edits, command):
    def edit(m):
        for i, f, v in edits:
            m["items"][i][f] = v
    path = _report(tmp_path, mission, edit)
    code, out = _run(_commands(path, tmp_path)[command])
    assert code in (0, 1, 2), out
    assert "Traceback" not in out and "internal error" not in out, out
    if code == 2:
        assert len(out.strip().splitlines()) == 1, out
