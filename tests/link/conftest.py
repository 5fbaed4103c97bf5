"""Fixtures for the link tests: MAVSDK peers on 127.0.0.1, missions of N items, a tight policy.

MAVSDK's transfer timeout is set to 0.1 s (default 0.5 s; loopback round trips are ~1 ms) so the
lossy-link tests finish in seconds; the vehicle still gives up after its usual 5 requests.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402


mavsdk_peer = pytest.importorskip("groundplanner.link.mavsdk_peer")

from linktools import MAVSDK_TIMEOUT_S  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def _quiet_mavsdk():
    mavsdk_peer.quiet_mavsdk()


@pytest.fixture
def mavsdk_vehicle():
    v = mavsdk_peer.MavsdkVehicle(timeout_s=MAVSDK_TIMEOUT_S)
    yield v
    v.close()
