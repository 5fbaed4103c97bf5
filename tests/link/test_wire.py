"""Home-as-item-0 conversion, wire-precision comparison, URL checks and the seeded proxy."""

from __future__ import annotations

import socket
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundplanner.errors import InputError
from groundplanner.link import LossyUdpProxy, check_url
from groundplanner.link.wire import (compare_items, f32, home_item, legacy_roundtrip, mission_from_wire,
                                     uses_home_item, wire_lists)
from groundplanner.mission.items import Mission, MissionItem

items_st = st.lists(st.builds(
    MissionItem, command=st.sampled_from([16, 21, 22, 178, 5001]),
    frame=st.sampled_from([0, 2, 3]),
    param1=st.floats(-1e4, 1e4, width=32), param2=st.floats(-1e4, 1e4, width=32),
    x=st.integers(-900_000_000, 900_000_000), y=st.integers(-1_800_000_000, 1_800_000_000),
    z=st.floats(-100, 5000, width=32)), max_size=20)


@settings(max_examples=60, deadline=None)
@given(items=items_st, fence=items_st, home_item0=st.booleans(),
       home=st.tuples(st.floats(-80, 80), st.floats(-179, 179), st.floats(-100, 3000, width=32)))
def test_wire_round_trip(items, fence, home_item0, home):
    m = Mission(home[0], home[1], home[2], items=tuple(items), fence=tuple(fence)).renumbered()
    lists = wire_lists(m, home_item0=home_item0)
    assert len(lists[0]) == len(items) + int(home_item0)
    assert [it.seq for it in lists[0]] == list(range(len(lists[0])))
    assert {it.mission_type for it in lists[1]} <= {1}
    back = mission_from_wire(lists, home_item0=home_item0, home=None if home_item0 else home)
    assert compare_items(m.items, back.items) == []
    assert compare_items(m.fence, back.fence) == []
    if home_item0:
        assert back.home_lat_deg == pytest.approx(home[0], abs=1e-7)
        assert back.home_lon_deg == pytest.approx(home[1], abs=1e-7)
        assert back.home_alt_m == pytest.approx(f32(home[2]), abs=1e-3)


def test_home_item_convention():
    assert uses_home_item(3, None) and not uses_home_item(12, None) and not uses_home_item(0, None)
    assert uses_home_item(0, True) and not uses_home_item(3, False)
    h = home_item(Mission(47.5, 8.25, 432.1))
    assert (h.command, h.frame, h.x, h.y, h.z, h.seq) == (16, 0, 475000000, 82500000, 432.1, 0)


def test_compare_finds_each_kind_of_difference():
    a = [MissionItem(command=16, x=1, y=2, z=30.0, param1=0.1)]
    assert compare_items(a, [MissionItem(command=16, x=1, y=2, z=f32(30.0), param1=f32(0.1))]) == []
    assert compare_items(a, [MissionItem(command=16, x=1, y=3, z=30.0, param1=0.1)]) == \
        ["item 0 y: sent 2, vehicle has 3"]
    assert compare_items(a, [MissionItem(command=16, x=1, y=2, z=30.5, param1=0.1)])[0].startswith("item 0 z")
    assert compare_items(a, a + a)[0] == "count: sent 1, vehicle has 2"
    nan = [MissionItem(command=178, frame=2, param4=float("nan"))]
    assert compare_items(nan, nan) == []
    assert compare_items(a, [MissionItem(command=16, x=1, y=2, z=30.0, param1=0.1, current=1)]) == []


def test_legacy_roundtrip_only_touches_global_positions():
    it = MissionItem(command=16, frame=3, x=-353566813, y=1491652300)
    lr = legacy_roundtrip(it)
    assert abs(lr.x - it.x) <= 20 and abs(lr.y - it.y) <= 80
    local = MissionItem(command=178, frame=2, x=5, y=7)
    assert legacy_roundtrip(local) == local


@pytest.mark.parametrize("url", ["udpin:127.0.0.1:14550", "udpout:localhost:1", "tcp:127.0.0.1:5760",
                                 "tcpin:0.0.0.0:5760", "/dev/ttyUSB0"])
def test_urls_accepted(url):
    assert check_url(url) == url


@pytest.mark.parametrize("url", ["127.0.0.1:14550", "udp://127.0.0.1:14550", "udpin:127.0.0.1",
                                 "udpout:host:port", "tcp:h:99999", ""])
def test_urls_refused(url):
    with pytest.raises(InputError, match="connection"):
        check_url(url)


def _through_proxy(seed: int, n: int = 300) -> list[int]:
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(0.5)
    got = []
    with LossyUdpProxy(sink.getsockname()[1], loss=0.2, seed=seed) as px:
        src = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(n):
            src.sendto(i.to_bytes(2, "little"), ("127.0.0.1", px.port))
            time.sleep(0.0005)
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and len(got) < px.stats.up_forwarded or not got:
            try:
                got.append(int.from_bytes(sink.recv(16), "little"))
            except socket.timeout:
                break
        dropped = px.stats.up_dropped
    src.close()
    sink.close()
    assert len(got) + dropped == n
    return got


def test_proxy_drops_are_seeded():
    a, b, c = _through_proxy(1), _through_proxy(1), _through_proxy(2)
    assert a == b != c
    assert 0.1 < 1 - len(a) / 300 < 0.3
