"""Mission <-> the item lists that travel on the wire, and item-by-item comparison.

Home convention (explicit, because vehicles differ):

* ArduPilot (HEARTBEAT autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA) keeps home as mission item 0:
  on upload we prepend it (MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, alt AMSL, like Mission Planner),
  on download we strip item 0 and read home from it.
* PX4, MAVSDK's MissionRawServer and other generic servers store exactly the items they receive;
  nothing is added or stripped.

``home_item0=None`` picks by the vehicle's autopilot field; True/False forces it. Fence and rally
lists never carry a home item.

Comparison is at wire precision: params and z are float32 on the wire, x/y int32; ``current``
is ignored (vehicles rewrite it when the current item moves) and ``mission_type`` is implied by
the transfer.
"""

from __future__ import annotations

import math
import struct
from dataclasses import replace
from typing import Iterable, Sequence

from ..errors import InputError
from ..mission.items import (
    MAV_FRAME_GLOBAL,
    MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    Mission,
    MissionItem,
    deg_to_e7,
)

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_CMD_NAV_WAYPOINT = 16
# frames whose x/y are latitude/longitude (MISSION_ITEM carries them as float degrees)
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
COMPARED_FIELDS = ("seq", "frame", "command", "autocontinue",
                   "param1", "param2", "param3", "param4", "x", "y", "z")
_FLOAT_FIELDS = frozenset({"param1", "param2", "param3", "param4", "z"})


def f32(v: float) -> float:
    """Round to IEEE float32, as the MAVLink wire does."""
    return struct.unpack("<f", struct.pack("<f", float(v)))[0]


def uses_home_item(autopilot: int, home_item0: bool | None) -> bool:
    return (autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA) if home_item0 is None else bool(home_item0)


def home_item(mission: Mission) -> MissionItem:
    """ArduPilot's item 0: home position, MAV_FRAME_GLOBAL, altitude AMSL."""
    return MissionItem(command=MAV_CMD_NAV_WAYPOINT, frame=MAV_FRAME_GLOBAL,
                       x=deg_to_e7(mission.home_lat_deg), y=deg_to_e7(mission.home_lon_deg),
                       z=float(mission.home_alt_m), seq=0, current=0, autocontinue=1,
                       mission_type=MISSION_TYPE_MISSION)


def renumber(items: Iterable[MissionItem], mission_type: int) -> tuple[MissionItem, ...]:
    """seq = index and mission_type set (items already numbered are kept as they are)."""
    return tuple(it if (it.seq == i and it.mission_type == mission_type)
                 else replace(it, seq=i, mission_type=mission_type) for i, it in enumerate(items))


def wire_lists(mission: Mission, *, home_item0: bool) -> dict[int, tuple[MissionItem, ...]]:
    """The three lists to upload, keyed by MAV_MISSION_TYPE, seq renumbered from 0."""
    items = tuple(mission.items)
    if home_item0:
        items = (home_item(mission),) + items
    return {
        MISSION_TYPE_MISSION: renumber(items, MISSION_TYPE_MISSION),
        MISSION_TYPE_FENCE: renumber(mission.fence, MISSION_TYPE_FENCE),
        MISSION_TYPE_RALLY: renumber(mission.rally, MISSION_TYPE_RALLY),
    }


def mission_from_wire(lists: dict[int, Sequence[MissionItem]], *, home_item0: bool,
                      home: tuple[float, float, float] | None = None, **fields) -> Mission:
    """Inverse of wire_lists. Without a home item, home comes from ``home`` (lat, lon, alt AMSL),
    else from the first positional mission item (alt 0), else (0, 0, 0)."""
    items = list(lists.get(MISSION_TYPE_MISSION, ()))
    if home_item0 and items:
        h = items.pop(0)
        home = (h.x / 1e7, h.y / 1e7, float(h.z))
    if home is None:
        pos = next((it for it in items if it.x or it.y), None)
        home = (pos.x / 1e7, pos.y / 1e7, 0.0) if pos is not None else (0.0, 0.0, 0.0)
    return Mission(home_lat_deg=home[0], home_lon_deg=home[1], home_alt_m=home[2],
                   items=renumber(items, MISSION_TYPE_MISSION),
                   fence=renumber(lists.get(MISSION_TYPE_FENCE, ()), MISSION_TYPE_FENCE),
                   rally=renumber(lists.get(MISSION_TYPE_RALLY, ()), MISSION_TYPE_RALLY),
                   **fields)


def item_from_msg(msg, mission_type: int | None = None) -> MissionItem:
    """MissionItem from a pymavlink MISSION_ITEM_INT or (legacy, float) MISSION_ITEM."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InputError(f"mission item {msg.seq}: position ({x}, {y}) is not a number")
        if msg.frame in GLOBAL_FRAMES:
            x, y = deg_to_e7(x), deg_to_e7(y)
        else:
            x, y = int(round(x)), int(round(y))
    mtype = getattr(msg, "mission_type", 0) if mission_type is None else mission_type
    return MissionItem(command=msg.command, frame=msg.frame, param1=msg.param1, param2=msg.param2,
                       param3=msg.param3, param4=msg.param4, x=int(x), y=int(y), z=msg.z,
                       seq=msg.seq, current=msg.current, autocontinue=msg.autocontinue,
                       mission_type=mtype)


def encode_item(mav, it: MissionItem, target_system: int, target_component: int, *, legacy: bool = False):
    """pymavlink MISSION_ITEM_INT (or MISSION_ITEM when ``legacy``) for ``it``."""
    if legacy:
        x, y = ((it.x / 1e7, it.y / 1e7) if it.frame in GLOBAL_FRAMES else (float(it.x), float(it.y)))
        return mav.mission_item_encode(target_system, target_component, it.seq, it.frame, it.command,
                                       it.current, it.autocontinue, it.param1, it.param2, it.param3,
                                       it.param4, x, y, it.z, it.mission_type)
    return mav.mission_item_int_encode(target_system, target_component, it.seq, it.frame, it.command,
                                       it.current, it.autocontinue, it.param1, it.param2, it.param3,
                                       it.param4, it.x, it.y, it.z, it.mission_type)


_ITEM_INT = struct.Struct("<ffffiifHHBBBBBB")   # MISSION_ITEM_INT payload, wire order


def item_int_payload(it: MissionItem, target_system: int, target_component: int) -> bytes:
    """The MISSION_ITEM_INT payload bytes of ``it`` (what encode_item(...).pack() carries, before
    MAVLink 2 strips trailing zeros) for fastwire.make_packet."""
    return _ITEM_INT.pack(it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, it.seq,
                          it.command, target_system, target_component, it.frame, it.current,
                          it.autocontinue, it.mission_type)


def legacy_roundtrip(it: MissionItem) -> MissionItem:
    """``it`` as it arrives through a legacy float MISSION_ITEM: lat/lon as float32 degrees
    (~1e-5 deg resolution, about 0.5 m), everything else unchanged."""
    if it.frame not in GLOBAL_FRAMES:
        return it
    return replace(it, x=deg_to_e7(f32(it.x / 1e7)), y=deg_to_e7(f32(it.y / 1e7)))


def _same(name: str, a, b) -> bool:
    if name in _FLOAT_FIELDS:
        fa, fb = f32(a), f32(b)
        return (math.isnan(fa) and math.isnan(fb)) or fa == fb
    return int(a) == int(b)


def compare_items(sent: Sequence[MissionItem], got: Sequence[MissionItem]) -> list[str]:
    """Differences, one line each ('item 3 param1: sent 2.0, vehicle has 0.0'); [] if identical."""
    diffs: list[str] = []
    if len(sent) != len(got):
        diffs.append(f"count: sent {len(sent)}, vehicle has {len(got)}")
    for i, (a, b) in enumerate(zip(sent, got)):
        for name in COMPARED_FIELDS:
            va, vb = getattr(a, name), getattr(b, name)
            if name == "seq":
                va = i
            if not _same(name, va, vb):
                diffs.append(f"item {i} {name}: sent {va}, vehicle has {vb}")
    return diffs
