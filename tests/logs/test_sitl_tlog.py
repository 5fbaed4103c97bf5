"""Close the loop: the SITL's --tlog, read back through read_log, gives the SITL's own battery
energy and the mission it flew, whatever the speedup."""

from __future__ import annotations

import os
import socket
import sys
import time

import numpy as np
import pytest
from scipy.integrate import trapezoid

os.environ.setdefault("MAVLINK20", "1")

from groundplanner.link import Link, upload_mission  # noqa: E402
from groundplanner.link.mission_server import ServerPolicy  # noqa: E402
from groundplanner.link.sitl import Sitl  # noqa: E402
from groundplanner.logs import read_log  # noqa: E402
from groundplanner.scenario import load_mission  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "link"))
from linktools import FAST, flight_mission  # noqa: E402


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def scenario():
    return load_mission("li2022-urban")


def _fly(scenario, tlog, speedup, n_waypoints=2):
    port = free_udp_port()
    sitl = Sitl(scenario, listen=f"udpin:127.0.0.1:{port}", speedup=speedup,
                server_policy=ServerPolicy(item_timeout_s=0.03), tlog=str(tlog)).start()
    m = flight_mission(scenario, n_waypoints=n_waypoints)
    try:
        with Link(f"udpout:127.0.0.1:{port}") as link:
            upload_mission(link, m, policy=FAST)
            mav = link.mav
            link.send(mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))   # arm
            link.send(mav.command_long_encode(1, 1, 300, 0, 0, 0, 0, 0, 0, 0, 0))   # MISSION_START
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and (not sitl.sim.done or sitl.sim.armed):
                link.recv(0.02)
            assert sitl.sim.done and not sitl.sim.armed, "the SITL did not finish the mission"
    finally:
        sitl.stop()
    return sitl, m


@pytest.mark.parametrize("speedup", [20.0, 200.0])
def test_sitl_tlog_gives_its_energy_and_the_flown_mission(tmp_path, scenario, speedup):
    tlog = tmp_path / "flight.tlog"
    sitl, m = _fly(scenario, tlog, speedup)
    fl = read_log(tlog)
    assert not any("cut" in w for w in fl.warnings), fl.warnings
    # battery at >= 5 Hz of simulated time whatever the speedup
    assert np.max(np.diff(fl.t_s)) <= 0.2 + 1e-6
    # ∫V·I dt over the motors-on span = the SITL's own energy counter
    e_log = trapezoid(fl.power_w, fl.t_s)
    e_sim = sitl.sim.state.energy_j
    assert e_sim > 1000
    assert e_log == pytest.approx(e_sim, rel=0.01)
    # the mission carried by the log is the one uploaded (home item 0, then the items)
    assert [it["command"] for it in fl.mission[1:]] == [it.command for it in m.items]
    # the track passes over every waypoint of the flown mission at its height
    frame_lat, frame_lon, frame_amsl = fl.origin
    from groundplanner.frame import LocalFrame
    frame = LocalFrame(frame_lat, frame_lon, ground_elevation_m=frame_amsl)
    for it in m.items:
        if it.command != 16:
            continue
        x, y = frame.to_local(it.lat_deg, it.lon_deg)
        d = np.hypot(fl.pos_enu_m[:, 0] - x, fl.pos_enu_m[:, 1] - y)
        k = int(np.argmin(d))
        assert d[k] < 2.0, f"waypoint {it.seq}: closest {d[k]:.1f} m"
        assert fl.pos_enu_m[k, 2] == pytest.approx(it.z, abs=1.0)
    # and it ends where the mission lands
    last = m.items[-1]
    x, y = frame.to_local(last.lat_deg, last.lon_deg)
    assert np.hypot(fl.pos_enu_m[-1, 0] - x, fl.pos_enu_m[-1, 1] - y) < 2.0
    assert fl.vel_source == "log"


def test_sitl_cli_writes_tlog_only_when_asked(tmp_path):
    """--tlog is off by default; with it the file appears when the run ends, nothing half-written."""
    from click.testing import CliRunner

    from groundplanner.cli import main

    port = free_udp_port()
    out = tmp_path / "t.tlog"
    r = CliRunner().invoke(main, ["sitl", "--listen", f"udpin:127.0.0.1:{port}", "--speedup", "50",
                                  "--mission", "li2022-urban", "--duration", "0.5", "--tlog", str(out)])
    assert r.exit_code == 0, r.output
    assert out.is_file() and out.stat().st_size > 0
    assert list(tmp_path.glob(".*.tmp")) == []
    r = CliRunner().invoke(main, ["sitl", "--listen", f"udpin:127.0.0.1:{port}", "--speedup", "50",
                                  "--mission", "li2022-urban", "--duration", "0.2"])
    assert r.exit_code == 0, r.output
    assert [p.name for p in tmp_path.iterdir()] == ["t.tlog"]
