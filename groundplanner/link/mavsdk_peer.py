"""MAVSDK (pip ``mavsdk`` >= 4, the C++ library through its ctypes binding) as the third-party
peer for tests and benchmarks: a MissionRawServer vehicle and a MissionRaw ground station.

Not used by the CLI; importing this module needs the optional ``mavsdk`` package.

``timeout_s`` sets MAVSDK's transfer timeout (``Mavsdk::set_timeout_s``, default 0.5 s): the
vehicle re-requests a missing item after it and gives up after 5 requests. The Python binding
does not wrap the call, so it goes straight to libcmavsdk's ``mavsdk_set_timeout_s``.
"""

from __future__ import annotations

import ctypes
import socket
import threading
import time
from dataclasses import dataclass

from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe
from mavsdk.cmavsdk_loader import _cmavsdk_lib
from mavsdk.plugins.mission_raw import MissionItem as RawItem
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.mission_raw_server import MissionRawServer, MissionRawServerResult

from ..mission.items import MissionItem

_cmavsdk_lib.mavsdk_set_timeout_s.argtypes = [ctypes.c_void_p, ctypes.c_double]
_cmavsdk_lib.mavsdk_set_timeout_s.restype = None


def quiet_mavsdk() -> None:
    """Keep MAVSDK's debug/info chatter off stdout (warnings and errors still print)."""
    log_subscribe(lambda level, msg, file, line: int(level) < 2)


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def to_raw(it: MissionItem) -> RawItem:
    return RawItem(seq=it.seq, frame=it.frame, command=it.command, current=it.current,
                   autocontinue=it.autocontinue, param1=it.param1, param2=it.param2,
                   param3=it.param3, param4=it.param4, x=it.x, y=it.y, z=it.z,
                   mission_type=it.mission_type)


def from_raw(r) -> MissionItem:
    return MissionItem(command=r.command, frame=r.frame, param1=r.param1, param2=r.param2,
                       param3=r.param3, param4=r.param4, x=r.x, y=r.y, z=r.z, seq=r.seq,
                       current=r.current, autocontinue=r.autocontinue, mission_type=r.mission_type)


def _make(component: ComponentType, timeout_s: float | None) -> Mavsdk:
    m = Mavsdk(Configuration.create_with_component_type(component))
    if timeout_s is not None:
        _cmavsdk_lib.mavsdk_set_timeout_s(m._handle, float(timeout_s))
    return m


@dataclass
class Received:
    result: int
    items: list[MissionItem]


class MavsdkVehicle:
    """MAVSDK autopilot (system 1, component 1) with a MissionRawServer on udpin://127.0.0.1:port."""

    def __init__(self, port: int | None = None, *, timeout_s: float | None = None):
        self.port = port or free_udp_port()
        self.mavsdk = _make(ComponentType.AUTOPILOT, timeout_s)
        self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
        self.server = MissionRawServer(self.mavsdk.server_component())
        self.received: list[Received] = []
        self._cond = threading.Condition()
        self.server.subscribe_incoming_mission(self._on_mission)

    def _on_mission(self, result, plan, _ud) -> None:
        with self._cond:
            self.received.append(Received(int(result), [from_raw(r) for r in plan.mission_items]))
            self._cond.notify_all()

    @property
    def successes(self) -> list[list[MissionItem]]:
        with self._cond:
            return [r.items for r in self.received if r.result == MissionRawServerResult.SUCCESS]

    def wait_successes(self, n: int, timeout_s: float) -> list[list[MissionItem]]:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while sum(r.result == MissionRawServerResult.SUCCESS for r in self.received) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
        return self.successes

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def close(self) -> None:
        self.mavsdk.destroy()

    def __enter__(self) -> "MavsdkVehicle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class MavsdkGroundStation:
    """MAVSDK ground station (MissionRaw client) sending to ``udpout://127.0.0.1:port``."""

    def __init__(self, port: int, *, timeout_s: float | None = None, connect_timeout_s: float = 5.0):
        self.mavsdk = _make(ComponentType.GROUND_STATION, timeout_s)
        self.mavsdk.add_any_connection(f"udpout://127.0.0.1:{port}")
        self.system = self.mavsdk.first_autopilot(connect_timeout_s)
        if self.system is None:
            self.mavsdk.destroy()
            raise TimeoutError(f"MAVSDK found no autopilot on udp port {port} in {connect_timeout_s} s")
        self.mission = MissionRaw(self.system)

    def upload(self, items: list[MissionItem]) -> None:
        """Blocking MissionRaw.upload_mission; raises MissionRawError on failure."""
        self.mission.upload_mission([to_raw(it) for it in items])

    def download(self) -> list[MissionItem]:
        return [from_raw(r) for r in self.mission.download_mission()]

    def close(self) -> None:
        self.mavsdk.destroy()

    def __enter__(self) -> "MavsdkGroundStation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
