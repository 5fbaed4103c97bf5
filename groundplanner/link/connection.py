"""One MAVLink 2 connection (pymavlink) with a 1 Hz ground-station HEARTBEAT and optional signing.

``Link`` wraps ``mavutil.mavlink_connection``: it validates the connection string, serialises
sends (the heartbeat thread and the protocol code share one MAVLink sequence counter and signing
state), filters BAD_DATA (counting signature rejections) and waits for a vehicle's HEARTBEAT.
A vehicle on ``udpin`` learns where we are from our first datagram, which is why a ground
station heartbeats from the moment it opens the link.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink picks its wire protocol

from pymavlink import mavutil  # noqa: E402

from ..errors import InputError, LinkError  # noqa: E402
from .signing import enable_signing  # noqa: E402

log = logging.getLogger(__name__)

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_COMP_ID_MISSIONPLANNER = 190
GCS_SYSTEM_ID = 255

_NET_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:")


def check_url(url: str) -> str:
    """Validate a pymavlink connection string; InputError with the accepted forms otherwise."""
    u = url.strip()
    if u.startswith(_NET_PREFIXES):
        rest = u.split(":", 1)[1]
        host, sep, port = rest.rpartition(":")
        if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
            raise InputError(f"connection '{url}': expected PREFIX:HOST:PORT, e.g. udpin:127.0.0.1:14550")
        return u
    if u.startswith(("/dev/", "COM")) or os.path.exists(u):
        return u
    raise InputError(f"connection '{url}' not understood: use udpin:HOST:PORT, udpout:HOST:PORT, "
                     "tcp:HOST:PORT, tcpin:HOST:PORT or a serial device (with --baud)")


@dataclass
class VehicleInfo:
    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int


class Link:
    """A MAVLink 2 endpoint. Use as a context manager; ``close()`` stops the heartbeat thread.

    ``heartbeat_type``/``heartbeat_autopilot`` are what we announce (a GCS by default);
    ``signing_key`` (32 bytes) signs everything we send and drops unsigned / wrongly signed input.
    """

    def __init__(self, url: str, *, baud: int = 57600, source_system: int = GCS_SYSTEM_ID,
                 source_component: int = MAV_COMP_ID_MISSIONPLANNER,
                 signing_key: bytes | None = None, heartbeat_hz: float = 1.0,
                 heartbeat_type: int = MAV_TYPE_GCS, heartbeat_autopilot: int = MAV_AUTOPILOT_INVALID):
        self.url = check_url(url)
        try:
            self.conn = mavutil.mavlink_connection(
                self.url, baud=baud, source_system=source_system, source_component=source_component,
                dialect="ardupilotmega", autoreconnect=False)
        except (OSError, ValueError) as err:
            raise LinkError(f"cannot open {self.url}: {err}") from err
        self.mav = self.conn.mav
        self.signed = signing_key is not None
        if signing_key is not None:
            enable_signing(self.conn, signing_key)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._hb_type = heartbeat_type
        self._hb_autopilot = heartbeat_autopilot
        self.bad_data_count = 0
        self._thread: threading.Thread | None = None
        if heartbeat_hz > 0:
            self._period_s = 1.0 / heartbeat_hz
            self._thread = threading.Thread(target=self._heartbeat_loop, name="gcs-heartbeat", daemon=True)
            self._thread.start()

    # -- sending -------------------------------------------------------------------------------
    def send(self, msg) -> None:
        """Send one encoded pymavlink message (thread-safe)."""
        with self._lock:
            try:
                self.mav.send(msg)
            except OSError as err:
                log.debug("send failed: %s", err)

    def send_heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(self._hb_type, self._hb_autopilot, 0, 0, 0))

    def _heartbeat_loop(self) -> None:
        while not self._stop.is_set():
            self.send_heartbeat()
            self._stop.wait(self._period_s)

    # -- receiving -----------------------------------------------------------------------------
    @property
    def badsig_count(self) -> int:
        return int(getattr(self.mav.signing, "badsig_count", 0))

    def recv(self, timeout_s: float) -> object | None:
        """Next good message within ``timeout_s`` (None on timeout); BAD_DATA is counted, skipped."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            try:
                msg = self.conn.recv_msg()
            except OSError as err:
                raise LinkError(f"{self.url}: {err}") from err
            if msg is not None:
                if msg.get_type() == "BAD_DATA":
                    self.bad_data_count += 1
                    continue
                return msg
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.conn.select(min(left, 0.05))

    def wait_vehicle(self, *, target_system: int = 0, target_component: int = 0,
                     timeout_s: float = 5.0) -> VehicleInfo:
        """Wait for a vehicle HEARTBEAT (not a GCS) from target_system/component (0 = any)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.recv(deadline - time.monotonic())
            if msg is None or msg.get_type() != "HEARTBEAT":
                continue
            if msg.type == MAV_TYPE_GCS or msg.autopilot == MAV_AUTOPILOT_INVALID:
                continue
            sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
            if target_system and sysid != target_system:
                continue
            if target_component and compid != target_component:
                continue
            return VehicleInfo(sysid, compid, msg.type, msg.autopilot, msg.base_mode, msg.custom_mode)
        hint = ""
        if self.signed and self.badsig_count:
            hint = (f"; {self.badsig_count} message(s) failed the signature check: "
                    "the vehicle uses another signing key")
        elif self.signed and self.bad_data_count:
            hint = "; only unsigned or wrongly signed messages arrived (signing key mismatch?)"
        who = f"system {target_system}" if target_system else "any vehicle"
        raise LinkError(f"no HEARTBEAT from {who} on {self.url} within {timeout_s:g} s{hint}")

    # -- lifetime ------------------------------------------------------------------------------
    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self.conn.close()
        except OSError:
            pass

    def __enter__(self) -> "Link":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
