"""fastwire (the upload's fast path) against pymavlink itself: the packets we send are the bytes
pymavlink would send, and what we decode is what pymavlink decodes — or we step aside."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402
from pymavlink.generator.mavcrc import x25crc_slow  # noqa: E402

from groundplanner.link import fastwire  # noqa: E402
from groundplanner.link.wire import encode_item, item_int_payload  # noqa: E402
from groundplanner.mission.items import MissionItem  # noqa: E402

f32s = st.floats(width=32, allow_nan=False)
item_st = st.builds(
    MissionItem, command=st.integers(0, 65535), frame=st.integers(0, 255),
    param1=f32s, param2=f32s, param3=f32s, param4=f32s,
    x=st.integers(-2**31, 2**31 - 1), y=st.integers(-2**31, 2**31 - 1), z=f32s,
    seq=st.integers(0, 65535), current=st.integers(0, 1), autocontinue=st.integers(0, 1),
    mission_type=st.sampled_from([0, 1, 2]))


def _mav(sysid: int = 255, compid: int = 190) -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)


@settings(max_examples=200, deadline=None)
@given(data=st.binary(max_size=300))
def test_crc_is_pymavlinks(data):
    assert fastwire.x25crc(data) == x25crc_slow(data).crc


@settings(max_examples=200, deadline=None)
@given(it=item_st, seq=st.integers(0, 255), seq2=st.integers(0, 255),
       ts=st.integers(0, 255), tc=st.integers(0, 255))
def test_item_packet_equals_pymavlink_pack(it, seq, seq2, ts, tc):
    mav = _mav()
    pkt = fastwire.make_packet(73, item_int_payload(it, ts, tc), 255, 190)
    for s in (seq, seq2):   # re-stamping the same packet with another sequence number
        mav.seq = s
        assert bytes(fastwire.restamp(pkt, s)) == encode_item(mav, it, ts, tc).pack(mav)


@settings(max_examples=200, deadline=None)
@given(req=st.tuples(st.sampled_from(["req_int", "req", "ack"]), st.integers(0, 65535),
                     st.sampled_from([0, 1, 2, 255]), st.integers(0, 255)),
       flip=st.integers(0, 10_000))
def test_decode_matches_pymavlink_and_rejects_bad_crc(req, flip):
    kind, a, mtype, pseq = req
    mav = _mav(1, 1)
    mav.seq = pseq
    if kind == "req_int":
        msg = mav.mission_request_int_encode(255, 190, a, mtype)
    elif kind == "req":
        msg = mav.mission_request_encode(255, 190, a, mtype)
    else:
        msg = mav.mission_ack_encode(255, 190, a % 31, mtype)
    buf = msg.pack(mav)
    got = fastwire.decode_fast(buf)
    ref = _mav().decode(bytearray(buf))
    assert got is not None and got is not fastwire.BAD
    assert got.get_type() == ref.get_type()
    assert (got.get_srcSystem(), got.get_srcComponent()) == (1, 1)
    for name in ref.get_fieldnames():
        assert getattr(got, name) == getattr(ref, name), name
    bad = bytearray(buf)
    i = 1 + flip % (len(buf) - 1)          # any byte after the magic
    bad[i] ^= 1 << (flip % 8)
    out = fastwire.decode_fast(bytes(bad))
    # a corrupted packet is either refused (BAD) or left to pymavlink (length/id/flags changed)
    assert out is fastwire.BAD or out is None


def test_steps_aside_for_signed_other_and_partial_packets():
    mav = _mav(1, 1)
    req = mav.mission_request_int_encode(255, 190, 3, 0).pack(mav)
    assert fastwire.decode_fast(req[:-1]) is None                 # fragment
    assert fastwire.decode_fast(req + req) is None                # two packets in one datagram
    assert fastwire.decode_fast(mav.heartbeat_encode(2, 3, 0, 0, 0).pack(mav)) is None   # not ours
    v1 = mav.mission_request_int_encode(255, 190, 3, 0).pack(mav, force_mavlink1=True)
    assert fastwire.decode_fast(v1) is None                       # MAVLink 1

    mav.signing.secret_key = bytes(range(32))   # pymavlink's own signing of outgoing packets
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = 1
    signed = mav.mission_request_int_encode(255, 190, 3, 0).pack(mav)
    assert signed[2] & 0x01
    assert fastwire.decode_fast(signed) is None                   # signature checks stay pymavlink's


def test_fast_path_only_on_unsigned_udp():
    from groundplanner.link import Link
    from groundplanner.link.mavsdk_peer import free_udp_port
    url = f"udpout:127.0.0.1:{free_udp_port()}"
    with Link(url, heartbeat_hz=0) as plain:
        assert plain.fast_wire
    with Link(url, heartbeat_hz=0, signing_key=bytes(range(32))) as signed:
        assert not signed.fast_wire   # signed packets: pymavlink signs and checks
