"""A fast path for the few MAVLink 2 packets of a mission upload: unsigned UDP only.

Why: on loopback a mission item round trip is ~40 µs and the vehicle paces the upload, so our
turnaround per item is the upload time. pymavlink computes the packet CRC (CRC-16/MCRF4XX, the
"X.25" CRC of the MAVLink spec) in a pure-Python byte loop unless the optional ``fastcrc`` wheel
is installed: ~15 µs for a MISSION_ITEM_INT, ~6 µs for a MISSION_REQUEST_INT, plus its message
object machinery. Here the same CRC comes from ``binascii.crc_hqx`` (C): MCRF4XX is the bit-
reflected form of the CCITT CRC that crc_hqx computes (same polynomial 0x1021, init 0xFFFF, no
final XOR), so ``crc = reflect16(crc_hqx(reflect8_each(data), 0xFFFF))`` — about 1 µs.

What is covered, and nothing else (every other packet goes to pymavlink's full parser):

* receiving: MISSION_REQUEST_INT, MISSION_REQUEST and MISSION_ACK in a datagram that holds
  exactly one unsigned MAVLink 2 packet (incompat_flags 0). The CRC (with the message's CRC_EXTRA)
  is checked exactly as pymavlink does; a mismatch is a bad packet. A signed packet (incompat
  flag 1) is never taken here, so signature checks stay pymavlink's;
* sending: a packet built once (``make_packet``) and re-stamped per send with the link's current
  MAVLink sequence number and its CRC (``restamp``) — never used when we sign (a signed packet
  carries a fresh timestamp and signature each time: those go through pymavlink).
"""

from __future__ import annotations

import struct
from binascii import crc_hqx

from pymavlink.dialects.v20 import ardupilotmega as _mavlink

_REV8 = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))
_HEADER = struct.Struct("<BBBBBBBHB")
MAGIC_V2 = 0xFD
BAD = object()   # marker: a packet of a fast type whose CRC does not match


def x25crc(data: bytes | bytearray) -> int:
    """CRC-16/MCRF4XX of ``data`` (what pymavlink's ``x25crc(data).crc`` returns)."""
    r = crc_hqx(data.translate(_REV8), 0xFFFF)
    return (_REV8[r & 0xFF] << 8) | _REV8[r >> 8]


def _crc_extra_rev(msgid: int) -> bytes:
    return bytes((_REV8[_mavlink.mavlink_map[msgid].crc_extra],))


class FastMsg:
    """The fields of one decoded packet, with the part of pymavlink's message interface the
    mission client reads: get_type(), get_srcSystem(), get_srcComponent(), fields as attributes."""

    __slots__ = ("_type", "_src_system", "_src_component", "__dict__")

    def __init__(self, msg_type: str, src_system: int, src_component: int):
        self._type = msg_type
        self._src_system = src_system
        self._src_component = src_component

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:  # noqa: N802 - pymavlink's name
        return self._src_system

    def get_srcComponent(self) -> int:  # noqa: N802 - pymavlink's name
        return self._src_component

    def __repr__(self) -> str:
        return f"{self._type} {self.__dict__}"


def _spec(msgid: int):
    cls = _mavlink.mavlink_map[msgid]
    if any(cls.array_lengths):
        raise ValueError(f"{cls.msgname}: array fields are not handled by the fast path")
    return (cls.msgname, cls.unpacker, cls.unpacker.size, tuple(cls.ordered_fieldnames), _crc_extra_rev(msgid))


# msgid -> (type name, unpacker, full payload size, field names in wire order, reflected CRC_EXTRA)
_FAST_RX = {mid: _spec(mid) for mid in (_mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
                                        _mavlink.MAVLINK_MSG_ID_MISSION_REQUEST,
                                        _mavlink.MAVLINK_MSG_ID_MISSION_ACK)}


def decode_fast(data: bytes):
    """FastMsg for a datagram holding exactly one unsigned MAVLink 2 packet of a fast type;
    BAD if its CRC is wrong; None for anything else (the caller hands it to pymavlink)."""
    n = len(data)
    if n < 12 or data[0] != MAGIC_V2 or data[2] != 0:
        return None
    spec = _FAST_RX.get(data[7] | (data[8] << 8) | (data[9] << 16))
    if spec is None:
        return None
    plen = data[1]
    name, unpacker, size, names, extra = spec
    if n != 12 + plen or plen > size:
        return None
    r = crc_hqx(extra, crc_hqx(data[1:n - 2].translate(_REV8), 0xFFFF))
    if ((_REV8[r & 0xFF] << 8) | _REV8[r >> 8]) != (data[n - 2] | (data[n - 1] << 8)):
        return BAD
    payload = data[10:n - 2]
    if plen < size:   # MAVLink 2 strips trailing zero bytes of the payload
        payload += bytes(size - plen)
    msg = FastMsg(name, data[5], data[6])
    msg.__dict__.update(zip(names, unpacker.unpack(payload)))
    return msg


class Packet:
    """An unsigned MAVLink 2 packet built once, re-stamped (sequence number, CRC) per send."""

    __slots__ = ("buf", "crc_extra_rev")

    def __init__(self, buf: bytearray, crc_extra_rev: bytes):
        self.buf = buf
        self.crc_extra_rev = crc_extra_rev


def make_packet(msgid: int, payload: bytes, src_system: int, src_component: int) -> Packet:
    """The packet for ``payload`` (the message's full little-endian payload, as its pymavlink
    unpacker packs it), trailing zero bytes stripped as MAVLink 2 (and pymavlink) does."""
    plen = len(payload)
    while plen > 1 and payload[plen - 1] == 0:
        plen -= 1
    buf = bytearray(_HEADER.pack(MAGIC_V2, plen, 0, 0, 0, src_system, src_component,
                                 msgid & 0xFFFF, msgid >> 16))
    buf += payload[:plen]
    buf += b"\0\0"
    return Packet(buf, _crc_extra_rev(msgid))


def restamp(pkt: Packet, seq: int) -> bytearray:
    """Set the packet's sequence number and recompute its CRC; returns the bytes to send."""
    buf = pkt.buf
    buf[4] = seq
    r = crc_hqx(pkt.crc_extra_rev, crc_hqx(buf[1:-2].translate(_REV8), 0xFFFF))
    buf[-2] = _REV8[r >> 8]
    buf[-1] = _REV8[r & 0xFF]
    return buf
