"""MAVLink link: mission/fence/rally transfer with verification, message signing, a lossy-link
proxy for tests, and a built-in SITL vehicle (groundplanner.link.sitl).

Public API::

    Link(url, *, baud, signing_key, ...)                  connection + 1 Hz GCS heartbeat
    upload_mission(link, mission, *, target_system, target_component, home_item0, verify, policy, progress)
    download_mission(link, *, target_system, target_component, home_item0, types, policy, progress) -> Mission
    clear_mission(link, *, mission_type)
    MissionClient(link, ...).upload(items, mission_type) / .download(mission_type) / .clear(mission_type)
    load_signing_key(path) -> bytes
    LossyUdpProxy(target_port, loss=, seed=)
"""

from .connection import Link, VehicleInfo, check_url
from .mission_client import (
    MISSION_TYPE_ALL,
    MissionClient,
    TransferPolicy,
    TransferStats,
    UploadReport,
    clear_mission,
    download_mission,
    upload_mission,
)
from .proxy import LossyUdpProxy
from .signing import load_signing_key, parse_signing_key

__all__ = [
    "Link", "VehicleInfo", "check_url", "MissionClient", "TransferPolicy", "TransferStats",
    "UploadReport", "upload_mission", "download_mission", "clear_mission", "MISSION_TYPE_ALL",
    "LossyUdpProxy", "load_signing_key", "parse_signing_key",
]
