"""fly against MAVSDK's vehicle side (MissionRawServer): it uploads what the vehicle lacks, then
refuses to arm a vehicle that reports no position or battery."""

from __future__ import annotations

import pytest

from groundplanner.errors import InfeasibleError
from groundplanner.formats import read_mission
from groundplanner.link import Link
from groundplanner.link.flight import fly
from groundplanner.link.flight_plan import load_plan

mavsdk_peer = pytest.importorskip("groundplanner.link.mavsdk_peer")

from linktools import FAST, MAVSDK_TIMEOUT_S  # noqa: E402


def test_fly_uploads_to_a_mavsdk_vehicle_and_says_no_go_without_telemetry(planned):
    _, plan_file, report = planned
    mission = read_mission(plan_file)
    mavsdk_peer.quiet_mavsdk()
    lines: list[str] = []
    with mavsdk_peer.MavsdkVehicle(timeout_s=MAVSDK_TIMEOUT_S) as vehicle:
        with Link(vehicle.url) as link:
            with pytest.raises(InfeasibleError, match="NO-GO before arming: the vehicle reports no position"):
                fly(link, mission, load_plan(report, mission), echo=lines.append, policy=FAST,
                    connect_timeout_s=5.0)
        got = vehicle.wait_successes(3, timeout_s=2.0)
    # a generic (non-ArduPilot) vehicle stores exactly what it receives: no home item
    assert [it.command for it in got[0]] == [it.command for it in mission.items]
    assert any("uploaded and verified" in ln for ln in lines)
