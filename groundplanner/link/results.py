"""MAV_MISSION_RESULT codes (common.xml) and the one-line messages we show for them."""

from __future__ import annotations

from ..errors import LinkError

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_ERROR = 1
MAV_MISSION_UNSUPPORTED_FRAME = 2
MAV_MISSION_UNSUPPORTED = 3
MAV_MISSION_NO_SPACE = 4
MAV_MISSION_INVALID = 5
MAV_MISSION_INVALID_PARAM1 = 6
MAV_MISSION_INVALID_PARAM2 = 7
MAV_MISSION_INVALID_PARAM3 = 8
MAV_MISSION_INVALID_PARAM4 = 9
MAV_MISSION_INVALID_PARAM5_X = 10
MAV_MISSION_INVALID_PARAM6_Y = 11
MAV_MISSION_INVALID_PARAM7 = 12
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_DENIED = 14
MAV_MISSION_OPERATION_CANCELLED = 15

RESULT_TEXT: dict[int, tuple[str, str]] = {
    MAV_MISSION_ACCEPTED: ("MAV_MISSION_ACCEPTED", "accepted"),
    MAV_MISSION_ERROR: ("MAV_MISSION_ERROR", "the vehicle reported a generic error"),
    MAV_MISSION_UNSUPPORTED_FRAME: ("MAV_MISSION_UNSUPPORTED_FRAME",
                                    "the vehicle does not support an item's coordinate frame"),
    MAV_MISSION_UNSUPPORTED: ("MAV_MISSION_UNSUPPORTED",
                              "the vehicle does not support a command or this mission type"),
    MAV_MISSION_NO_SPACE: ("MAV_MISSION_NO_SPACE", "the mission has more items than the vehicle can store"),
    MAV_MISSION_INVALID: ("MAV_MISSION_INVALID", "one of the parameters has an invalid value"),
    MAV_MISSION_INVALID_PARAM1: ("MAV_MISSION_INVALID_PARAM1", "param1 has an invalid value"),
    MAV_MISSION_INVALID_PARAM2: ("MAV_MISSION_INVALID_PARAM2", "param2 has an invalid value"),
    MAV_MISSION_INVALID_PARAM3: ("MAV_MISSION_INVALID_PARAM3", "param3 has an invalid value"),
    MAV_MISSION_INVALID_PARAM4: ("MAV_MISSION_INVALID_PARAM4", "param4 has an invalid value"),
    MAV_MISSION_INVALID_PARAM5_X: ("MAV_MISSION_INVALID_PARAM5_X", "x / latitude has an invalid value"),
    MAV_MISSION_INVALID_PARAM6_Y: ("MAV_MISSION_INVALID_PARAM6_Y", "y / longitude has an invalid value"),
    MAV_MISSION_INVALID_PARAM7: ("MAV_MISSION_INVALID_PARAM7", "z / altitude has an invalid value"),
    MAV_MISSION_INVALID_SEQUENCE: ("MAV_MISSION_INVALID_SEQUENCE", "an item arrived out of sequence"),
    MAV_MISSION_DENIED: ("MAV_MISSION_DENIED", "the vehicle refuses missions now (armed or busy?)"),
    MAV_MISSION_OPERATION_CANCELLED: ("MAV_MISSION_OPERATION_CANCELLED", "the transfer was cancelled"),
}

MISSION_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally", 255: "all"}


def result_name(code: int) -> str:
    return RESULT_TEXT.get(code, (f"MAV_MISSION_RESULT {code}", ""))[0]


def result_error(code: int, mission_type: int, *, operation: str, seq: int | None = None) -> LinkError:
    """LinkError for a MISSION_ACK carrying error ``code`` (exit 3), e.g.
    'upload mission rejected: MAV_MISSION_NO_SPACE (the mission has more items ...)'."""
    name, text = RESULT_TEXT.get(code, (f"MAV_MISSION_RESULT {code}", "unknown result code"))
    at = f" at item {seq}" if seq is not None else ""
    kind = MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
    return LinkError(f"{operation} {kind} rejected{at}: {name} ({text})", result=code)
