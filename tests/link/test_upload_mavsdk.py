"""Our client against MAVSDK's MissionRawServer (a real third-party vehicle side) on 127.0.0.1."""

from __future__ import annotations

import json
import socket
import time

import pytest
from click.testing import CliRunner

from groundplanner.cli import main
from groundplanner.errors import LinkError
from groundplanner.link import Link, LossyUdpProxy, MissionClient, upload_mission
from groundplanner.link.wire import compare_items, home_item
from groundplanner.mission.items import MISSION_TYPE_FENCE, MISSION_TYPE_MISSION, MISSION_TYPE_RALLY

from linktools import FAST, make_mission


def _write_json(tmp_path, mission):
    p = tmp_path / "mission.json"
    p.write_text(json.dumps(mission.to_dict()))
    return p


def test_cli_upload_all_three_types_matches_file(tmp_path, mavsdk_vehicle):
    from groundplanner.formats import read_mission, write_mission
    path = write_mission(make_mission(25, fence=4, rally=2), tmp_path / "m.plan")
    res = CliRunner().invoke(main, ["upload", str(path), "--connect", mavsdk_vehicle.url])   # with progress bars
    assert res.exit_code == 0, res.output
    assert "verified by download" in res.output
    assert "upload mission" in res.output and "upload fence" in res.output   # bar labels (stderr)
    got = mavsdk_vehicle.wait_successes(3, timeout_s=5)
    sent = read_mission(path)
    # MAVSDK's vehicle keeps each list it received; ours arrive in order mission, fence, rally
    assert [len(g) for g in got] == [25, 4, 2]
    assert compare_items(sent.items, got[0]) == []
    assert compare_items(sent.fence, got[1]) == []
    assert compare_items(sent.rally, got[2]) == []
    assert {it.mission_type for it in got[1]} == {MISSION_TYPE_FENCE}
    assert {it.mission_type for it in got[2]} == {MISSION_TYPE_RALLY}


def test_home_item_forced_for_ardupilot_convention(tmp_path, mavsdk_vehicle):
    m = make_mission(5)
    res = CliRunner().invoke(main, ["upload", str(_write_json(tmp_path, m)), "--connect", mavsdk_vehicle.url,
                                    "--home-item", "--no-progress"])
    assert res.exit_code == 0, res.output
    got = mavsdk_vehicle.wait_successes(1, timeout_s=5)[0]
    assert len(got) == 6
    assert compare_items([home_item(m)], got[:1]) == []
    assert compare_items(m.items, [it for it in got[1:]]) == [f"item {i} seq: sent {i}, vehicle has {i + 1}"
                                                             for i in range(5)]
    # and download strips it again into home
    out = tmp_path / "back.json"
    res = CliRunner().invoke(main, ["download", "--connect", mavsdk_vehicle.url, "--home-item",
                                    "-o", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    back = json.loads(out.read_text())
    assert len(back["items"]) == 5
    assert back["home"]["lat_deg"] == pytest.approx(m.home_lat_deg, abs=1e-7)
    assert back["home"]["alt_m"] == pytest.approx(m.home_alt_m)


@pytest.mark.parametrize("n, loss, seed", [(700, 0.05, 7), (100, 0.20, 11)])
def test_lossy_upload_completes_and_verifies(mavsdk_vehicle, n, loss, seed):
    m = make_mission(n)
    with LossyUdpProxy(mavsdk_vehicle.port, loss=loss, seed=seed) as px, Link(px.url) as link:
        rep = upload_mission(link, m, policy=FAST, heartbeat_timeout_s=10)
    st = rep.transfers[0]
    assert st.verified is True and st.items == n
    assert px.stats.up_dropped > 0 and px.stats.down_dropped > 0
    ok = mavsdk_vehicle.wait_successes(1, timeout_s=5)
    # the last complete list the vehicle took is ours, item for item
    assert compare_items(m.items, ok[-1]) == []


def test_silent_endpoint_times_out_bounded():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        t0 = time.monotonic()
        with Link(f"udpout:127.0.0.1:{port}") as link, pytest.raises(LinkError, match="no HEARTBEAT"):
            upload_mission(link, make_mission(3), heartbeat_timeout_s=1.0)
        assert time.monotonic() - t0 < 10
    finally:
        s.close()


def test_cli_silent_endpoint_exit_3(tmp_path):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        path = _write_json(tmp_path, make_mission(3))
        res = CliRunner().invoke(main, ["upload", str(path), "--connect",
                                        f"udpout:127.0.0.1:{s.getsockname()[1]}", "--heartbeat-timeout", "0.5"])
        assert res.exit_code == 3
        assert "no HEARTBEAT" in res.output
    finally:
        s.close()


def test_vehicle_without_mission_service_times_out():
    """A MAVSDK autopilot with no MissionRawServer heartbeats but never requests an item."""
    from groundplanner.link.mavsdk_peer import _make, free_udp_port
    from mavsdk import ComponentType
    port = free_udp_port()
    m = _make(ComponentType.AUTOPILOT, None)
    m.add_any_connection(f"udpin://127.0.0.1:{port}")
    sc = m.server_component()   # a heartbeating autopilot component, no mission plugin
    try:
        with Link(f"udpout:127.0.0.1:{port}") as link:
            link.wait_vehicle(target_system=1, timeout_s=5)
            t0 = time.monotonic()
            with pytest.raises(LinkError, match="never requested"):
                MissionClient(link, policy=FAST).upload(make_mission(3).items)
            assert time.monotonic() - t0 < FAST.count_timeout_s * (FAST.count_retries + 2) + 1
    finally:
        del sc
        m.destroy()


def test_download_and_clear_cli(tmp_path, mavsdk_vehicle):
    from groundplanner.formats import read_mission
    m = make_mission(12)
    with Link(mavsdk_vehicle.url) as link:
        upload_mission(link, m, policy=FAST)
    out = tmp_path / "back.waypoints"
    res = CliRunner().invoke(main, ["download", "--connect", mavsdk_vehicle.url, "-o", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    back = read_mission(out)
    assert compare_items(m.items, back.items) == []
    res = CliRunner().invoke(main, ["clear", "--connect", mavsdk_vehicle.url, "--type", "mission"])
    assert res.exit_code == 0, res.output
    with Link(mavsdk_vehicle.url) as link:
        link.wait_vehicle(target_system=1)
        assert MissionClient(link, policy=FAST).download(MISSION_TYPE_MISSION) == []
