"""A link that no bytes can wedge or crash (issue 14): stray and cut frames on both sides,
malformed commands and items at the SITL, two ground stations at once, items never sent."""

from __future__ import annotations

import math
import random
import socket
import time
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import fuzz_examples
from groundplanner.errors import InputError
from groundplanner.link import Link, upload_mission
from groundplanner.link import results as R
from groundplanner.link.mavsdk_peer import free_udp_port
from groundplanner.link.wire import compare_items
from groundplanner.mission.checks import item_problem
from groundplanner.mission.items import Mission, MissionItem

from linktools import FAST, flight_mission

# the `scenario` (li2022-urban) and `sitl` (a started Sitl at 50x on a free loopback port)
# fixtures are tests/link/test_sitl.py's, shared through conftest.py


def _raw(port: int, *datagrams: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for d in datagrams:
            s.sendto(d, ("127.0.0.1", port))


def _next(link: Link, kind: str, timeout_s: float = 3.0, pred=lambda m: True):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = link.recv(deadline - time.monotonic())
        if msg is not None and msg.get_type() == kind and pred(msg):
            return msg
    return None


def test_a_cut_frame_does_not_deafen_the_sitl(scenario, sitl):
    _raw(sitl.port, b"\xfd\xff\x00")                # a MAVLink 2 header promising 255 bytes
    time.sleep(0.1)
    with Link(f"udpout:127.0.0.1:{sitl.port}") as link:
        assert link.wait_vehicle(timeout_s=3.0).autopilot == 3
        rep = upload_mission(link, flight_mission(scenario), policy=FAST)
        assert rep.transfers[0].verified


def test_a_cut_frame_does_not_deafen_the_ground_side():
    port = free_udp_port()
    with Link(f"udpin:127.0.0.1:{port}", heartbeat_hz=0) as ground:
        _raw(port, b"\xfd\xff\x00")
        time.sleep(0.05)
        with Link(f"udpout:127.0.0.1:{port}", heartbeat_hz=0, source_system=1, source_component=1) as veh:
            veh.send(veh.mav.heartbeat_encode(2, 3, 0, 0, 3))
            msg = _next(ground, "HEARTBEAT", 2.0)
        assert msg is not None and msg.get_srcSystem() == 1
        assert ground.bad_data_count >= 1


@settings(max_examples=fuzz_examples(25), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.binary(min_size=1, max_size=300), min_size=1, max_size=30))
def test_random_datagrams_then_a_real_upload_succeeds(scenario, sitl, junk):
    # garbage, MAVLink-looking headers and cut frames, all at the vehicle's port
    rnd = random.Random(len(junk))
    frames = [bytes([rnd.choice((0xFD, 0xFE, 0x55))]) + j for j in junk]
    _raw(sitl.port, *frames)
    with Link(f"udpout:127.0.0.1:{sitl.port}", heartbeat_hz=5) as link:
        # the default policy: this test is about bytes, not about how fast a loaded machine answers
        rep = upload_mission(link, flight_mission(scenario, n_waypoints=2))
        assert rep.transfers[0].verified


@pytest.mark.parametrize("cmd,params", [
    (176, (math.nan, 3.0)),            # DO_SET_MODE, base mode NaN
    (176, (1.0, math.inf)),            # DO_SET_MODE, custom mode inf
    (512, (math.nan,)),                # REQUEST_MESSAGE
    (300, (math.nan,)),                # MISSION_START
    (224, (math.inf,)),                # DO_SET_MISSION_CURRENT
    (400, (math.nan,)),                # ARM
])
def test_non_finite_command_parameters_are_denied_and_the_sitl_lives(sitl, cmd, params):
    p = list(params) + [0.0] * (7 - len(params))
    with Link(f"udpout:127.0.0.1:{sitl.port}") as link:
        link.wait_vehicle(timeout_s=3.0)
        link.send(link.mav.command_long_encode(1, 1, cmd, 0, *p))
        ack = _next(link, "COMMAND_ACK", 3.0, lambda m: m.command == cmd)
        assert ack is not None and ack.result == 2          # MAV_RESULT_DENIED
        link.send(link.mav.command_long_encode(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
        assert _next(link, "HOME_POSITION", 3.0) is not None   # still serving


def _upload_raw(link: Link, items: list) -> int:
    """Drive an upload by hand (as a buggy ground station would) and return the MISSION_ACK type."""
    mav = link.mav
    link.send(mav.mission_count_encode(1, 1, len(items), 0))
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        msg = link.recv(0.2)
        if msg is None:
            continue
        t = msg.get_type()
        if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            it = items[msg.seq]
            link.send(mav.mission_item_int_encode(1, 1, msg.seq, it.frame, it.command, 0, 1, it.param1,
                                                  it.param2, it.param3, it.param4, it.x, it.y, it.z, 0))
        elif t == "MISSION_ACK":
            return msg.type
    raise AssertionError("no MISSION_ACK")


def test_items_the_vehicle_cannot_use_are_refused_with_the_parameter(scenario, sitl):
    good = flight_mission(scenario, n_waypoints=2)
    with Link(f"udpout:127.0.0.1:{sitl.port}") as link:
        link.wait_vehicle(timeout_s=3.0)
        upload_mission(link, good, policy=FAST)
        before = sitl.server.lists[0]
        wp = good.items[1]
        speed_nan = MissionItem(command=178, frame=2, param1=1.0, param2=math.nan, param3=-1.0)
        z_nan = MissionItem(command=16, x=wp.x, y=wp.y, z=math.nan)
        assert _upload_raw(link, [good.items[0], speed_nan]) == R.MAV_MISSION_INVALID_PARAM2
        assert _upload_raw(link, [good.items[0], z_nan]) == R.MAV_MISSION_INVALID_PARAM7
        assert sitl.server.lists[0] == before                 # what was on board stays
        # a legacy float MISSION_ITEM whose latitude is NaN
        mav = link.mav
        link.send(mav.mission_count_encode(1, 1, 1, 0))
        req = _next(link, "MISSION_REQUEST_INT", 2.0)
        assert req is not None
        link.send(mav.mission_item_encode(1, 1, 0, 3, 16, 0, 1, 0, 0, 0, 0, math.nan, 149.0, 30.0, 0))
        ack = _next(link, "MISSION_ACK", 2.0)
        assert ack is not None and ack.type == R.MAV_MISSION_INVALID_PARAM5_X
        # and the vehicle still takes a good upload
        assert upload_mission(link, good, policy=FAST).transfers[0].verified


def test_a_second_ground_station_is_denied_during_an_upload(scenario, sitl):
    m = flight_mission(scenario, n_waypoints=3)
    with Link(f"udpout:127.0.0.1:{sitl.port}", source_system=255, source_component=190) as a, \
            Link(f"udpout:127.0.0.1:{sitl.port}", source_system=254, source_component=190) as b:
        a.wait_vehicle(timeout_s=3.0)
        b.wait_vehicle(timeout_s=3.0)
        a.send(a.mav.mission_count_encode(1, 1, 5, 0))      # A starts and then stalls
        assert _next(a, "MISSION_REQUEST_INT", 2.0) is not None
        b.send(b.mav.mission_count_encode(1, 1, 2, 0))
        ack = _next(b, "MISSION_ACK", 2.0)
        assert ack is not None and ack.type == R.MAV_MISSION_DENIED
        b.send(b.mav.mission_clear_all_encode(1, 1, 0))
        ack = _next(b, "MISSION_ACK", 2.0)
        assert ack is not None and ack.type == R.MAV_MISSION_DENIED
        a.send(a.mav.mission_ack_encode(1, 1, R.MAV_MISSION_OPERATION_CANCELLED, 0))   # A gives up
        time.sleep(0.1)
        rep = upload_mission(b, m, policy=FAST)
        assert rep.transfers[0].verified
        assert compare_items(m.items, sitl.sim.mission.items) == []


def test_the_ground_side_never_sends_an_unusable_item(scenario):
    m = flight_mission(scenario, n_waypoints=2)
    bad = Mission(m.home_lat_deg, m.home_lon_deg, m.home_alt_m,
                  items=m.items[:2] + (MissionItem(command=178, frame=2, param1=1, param2=math.nan),)
                  + m.items[2:]).renumbered()
    port = free_udp_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
        listener.bind(("127.0.0.1", port))
        listener.settimeout(0.3)
        with Link(f"udpout:127.0.0.1:{port}", heartbeat_hz=0) as link:
            with pytest.raises(InputError, match=r"mission item 3 \(DO_CHANGE_SPEED\).*param2"):
                upload_mission(link, bad, policy=FAST, heartbeat_timeout_s=0.2)
        with pytest.raises(socket.timeout):
            listener.recv(1024)                                  # nothing went out


@pytest.mark.parametrize("item,field", [
    (MissionItem(command=16, x=10, y=10, z=math.nan), "z"),
    (MissionItem(command=16, x=10, y=10, z=10.0, param1=math.inf), "param1"),
    (MissionItem(command=177, frame=2, param1=math.nan, param2=1), "param1"),
    (MissionItem(command=211, frame=2, param1=1, param2=math.nan), "param2"),
    (MissionItem(command=3000, frame=2, param1=math.nan), "param1"),
    (MissionItem(command=16, x=950_000_000, y=10, z=10.0), "x"),
])
def test_item_problem_names_the_field(item, field):
    bad = item_problem(item)
    assert bad is not None and bad[0] == field


def test_nan_yaw_is_the_autopilots_default_not_a_problem():
    assert item_problem(MissionItem(command=16, x=10, y=10, z=10.0, param4=math.nan)) is None


def test_source_system_option_lets_two_stations_coexist(tmp_path, scenario, sitl):
    from click.testing import CliRunner

    from groundplanner.cli import main
    from groundplanner.formats import write_mission
    path = write_mission(flight_mission(scenario, n_waypoints=2), tmp_path / "m.waypoints")
    res = CliRunner().invoke(main, ["upload", str(path), "--connect", f"udpout:127.0.0.1:{sitl.port}",
                                    "--source-system", "42", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert sitl._gcs[0] == 42                       # the vehicle saw us as system 42


def test_a_serial_device_that_is_not_there_is_a_link_failure(tmp_path):
    from click.testing import CliRunner

    from groundplanner.cli import main
    out = tmp_path / "onboard.plan"
    res = CliRunner().invoke(main, ["download", "--connect", "/dev/ttyGP-not-there", "-o", str(out),
                                    "--no-progress"])
    assert res.exit_code == 3, res.output
    assert "cannot open /dev/ttyGP-not-there" in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_a_refused_tcp_connection_is_one_line_on_stderr_and_nothing_on_stdout(tmp_path):
    import subprocess
    import sys
    with socket.socket() as s:          # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = subprocess.run([sys.executable, "-m", "groundplanner", "download", "--connect", f"tcp:127.0.0.1:{port}",
                        "-o", str(tmp_path / "x.plan")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 3
    assert r.stdout == ""
    assert r.stderr.strip().count("\n") == 0 and "Connection refused" in r.stderr


def test_an_upload_whose_ack_never_comes_says_every_item_went_out(scenario):
    """A vehicle that requests every item and then goes silent (no ACK, no download answer)."""
    import threading

    from groundplanner.errors import LinkError
    port = free_udp_port()
    stop = threading.Event()

    def mute_vehicle():
        with Link(f"udpin:127.0.0.1:{port}", heartbeat_hz=0, source_system=1, source_component=1,
                  heartbeat_type=2, heartbeat_autopilot=3) as v:
            n, nxt, peer = 0, 0, None
            t_end = time.monotonic() + 20
            while not stop.is_set() and time.monotonic() < t_end:
                v.send_heartbeat()
                msg = v.recv(0.05)
                if msg is None:
                    continue
                t = msg.get_type()
                if t == "MISSION_COUNT" and peer is None:
                    n, nxt, peer = msg.count, 0, (msg.get_srcSystem(), msg.get_srcComponent())
                    v.send(v.mav.mission_request_int_encode(*peer, 0, 0))
                elif t == "MISSION_ITEM_INT" and peer is not None and msg.seq == nxt:
                    nxt += 1
                    if nxt < n:
                        v.send(v.mav.mission_request_int_encode(*peer, nxt, 0))

    th = threading.Thread(target=mute_vehicle, daemon=True)
    th.start()
    m = flight_mission(scenario, n_waypoints=6)
    try:
        with Link(f"udpout:127.0.0.1:{port}") as link:
            with pytest.raises(LinkError, match=rf"all {len(m.items) + 1} items went out"):
                upload_mission(link, m, policy=replace(FAST, max_restarts=2), heartbeat_timeout_s=3.0)
    finally:
        stop.set()
        th.join(5)


_FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32), st.sampled_from([0.0, 30.0]))


@settings(max_examples=fuzz_examples(12), deadline=None)
@given(st.lists(st.tuples(st.integers(0, 65535), st.integers(0, 12), _FLOATS, _FLOATS, _FLOATS,
                          st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(-2 ** 31, 2 ** 31 - 1)),
                min_size=1, max_size=4),
       st.booleans())
def test_a_vehicle_sending_random_item_fields_never_crashes_a_download(fields, legacy):
    """The ground side against a vehicle that answers a download with random field values: the
    download gives a mission that passes the input gate, or a LinkError; nothing else."""
    import threading

    from groundplanner.errors import LinkError
    from groundplanner.link import download_mission
    from groundplanner.mission.checks import mission_problem
    port = free_udp_port()
    stop = threading.Event()

    def vehicle():
        with Link(f"udpin:127.0.0.1:{port}", heartbeat_hz=0, source_system=1, source_component=1,
                  heartbeat_type=2, heartbeat_autopilot=0) as v:
            t_end = time.monotonic() + 10
            while not stop.is_set() and time.monotonic() < t_end:
                v.send_heartbeat()
                msg = v.recv(0.05)
                if msg is None:
                    continue
                t, peer = msg.get_type(), (msg.get_srcSystem(), msg.get_srcComponent())
                mtype = getattr(msg, "mission_type", 0)
                if t == "MISSION_REQUEST_LIST":
                    v.send(v.mav.mission_count_encode(*peer, len(fields) if mtype == 0 else 0, mtype))
                elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.seq < len(fields):
                    cmd, frame, p1, z, p4, x, y = fields[msg.seq]
                    if legacy:
                        v.send(v.mav.mission_item_encode(*peer, msg.seq, frame, cmd, 0, 1, p1, 0, 0, p4,
                                                         float(x) / 1e7 if frame != 2 else p1, float(y) / 1e7,
                                                         z, 0))
                    else:
                        v.send(v.mav.mission_item_int_encode(*peer, msg.seq, frame, cmd, 0, 1, p1, 0, 0, p4,
                                                             x, y, z, 0))
                elif t == "MISSION_ACK":
                    pass

    th = threading.Thread(target=vehicle, daemon=True)
    th.start()
    try:
        with Link(f"udpout:127.0.0.1:{port}") as link:
            try:
                m = download_mission(link, policy=FAST, heartbeat_timeout_s=3.0, home_item0=False)
            except LinkError:
                return
            assert mission_problem(m) is None
    finally:
        stop.set()
        th.join(5)
