"""A MAVSDK ground station paired with a MAVSDK autopilot on 127.0.0.1 UDP.

MissionRaw's importers (import_mission_planner_mission, import_qgroundcontrol_mission) live on a
plugin that needs a connected System, so the test stands up both ends of a real MAVLink link:
the autopilot-side Mavsdk sends heartbeats to the ground-station Mavsdk, which discovers it.
"""

from __future__ import annotations

import socket
from contextlib import contextmanager

import mavsdk  # noqa: F401  - must be importable: the test extra installs it (no skip)
from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.mission_raw import MissionRaw


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def mission_raw_peer(timeout_s: float = 10.0):
    """Yield a MissionRaw plugin of the GCS's view of the peer autopilot."""
    port = _free_udp_port()
    gcs = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    ap = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        r = gcs.add_any_connection(f"udpin://127.0.0.1:{port}")
        assert r == ConnectionResult.SUCCESS, f"GCS connection failed: {r}"
        r = ap.add_any_connection(f"udpout://127.0.0.1:{port}")
        assert r == ConnectionResult.SUCCESS, f"autopilot connection failed: {r}"
        system = gcs.first_autopilot(timeout_s)
        assert system is not None, f"no autopilot discovered on 127.0.0.1:{port} within {timeout_s} s"
        yield MissionRaw(system)
    finally:
        ap.destroy()
        gcs.destroy()
