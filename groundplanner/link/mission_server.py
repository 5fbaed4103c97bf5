"""Vehicle side of the MAVLink mission microservice (used by the SITL): store mission, fence and
rally lists received from a ground station and serve them back.

Upload (the vehicle drives retries, so the retry policy here is ours):

* MISSION_COUNT starts a transfer (a repeated COUNT of the transfer in progress only re-requests
  the item we wait for; a different COUNT restarts); counts above ``capacity`` get
  MAV_MISSION_NO_SPACE, unknown mission types MAV_MISSION_UNSUPPORTED.
* Items are requested one at a time with MISSION_REQUEST_INT and re-requested after
  ``item_timeout_s`` up to ``item_retries`` times, then the transfer is cancelled
  (MISSION_ACK MAV_MISSION_OPERATION_CANCELLED, as ArduPilot does).
* MAVSDK's client answers at most 5 requests per item: every repeated request it gets counts,
  and it gives up (fails the whole upload) at the sixth. A request for exactly the item after
  the last one it sent counts as "fresh" and resets the count, and answering a request for k-1
  makes k the next one. So a re-request of item k > 0 is the pair (k-1, k) — both legitimate
  requests — or, when the duplicate k-1 that our last k-1 request produced has come back (so
  the client now expects k), (k, k). A Monte Carlo of MAVSDK's counter at 20 % loss each way
  gives ~2e-5 failures per lost item with this, 1.6e-3 with plain re-requests of k (a 700-item
  upload then fails about one time in three).
* One transfer at a time: while an upload from one ground station (system, component) is in
  progress, another's MISSION_COUNT or MISSION_CLEAR_ALL gets MAV_MISSION_DENIED (a stalled upload
  frees the vehicle when it is cancelled after its retries).
* An item that is not usable (mission.checks.item_problem: a parameter the command needs is NaN,
  anything infinite, a position off the globe) ends the upload with MAV_MISSION_INVALID_PARAMn;
  the stored list stays as it was.
* Duplicate and out-of-order items are dropped; the final MISSION_ACK is repeated a few times
  over ``ack_repeat_s`` (a lost final ACK fails MAVSDK's upload) and re-sent whenever a late
  duplicate of the finished transfer arrives.

Download is stateless: MISSION_REQUEST_LIST -> MISSION_COUNT, each MISSION_REQUEST_INT /
MISSION_REQUEST answered from the stored list. MISSION_CLEAR_ALL empties one list or all.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Callable

from ..errors import InputError
from ..mission.checks import INVALID_RESULT, item_problem
from ..mission.items import MissionItem
from . import results as R
from .wire import encode_item, item_from_msg

log = logging.getLogger(__name__)

SUPPORTED_TYPES = (0, 1, 2)
MAV_MISSION_TYPE_ALL = 255
SUPPORTED_FRAMES = frozenset({0, 2, 3, 5, 6, 10, 11})


@dataclass(frozen=True)
class ServerPolicy:
    item_timeout_s: float = 0.1       # re-request an item after this (wall time)
    item_retries: int = 60            # then cancel the transfer
    ack_repeat_s: tuple[float, ...] = (0.0, 0.05, 0.2, 0.5, 1.0)   # final ACK send times
    finished_memory_s: float = 3.0    # re-ACK late duplicates of a finished upload this long
    step_back: bool = True            # re-request k as (k-1, k) / (k, k), see module docstring
    legacy_requests: bool = False     # ask with MISSION_REQUEST (float items), like ArduCopter 3.6


@dataclass
class _Rx:
    mission_type: int
    count: int
    peer: tuple[int, int]
    items: list
    next_seq: int = 0
    retries: int = 0
    last_s: float = 0.0
    saw_prev_dup: bool = False   # a duplicate of item next_seq-1 arrived since the last re-request


class MissionServer:
    """Mission/fence/rally storage and protocol. ``send(msg)`` sends on the vehicle's link;
    ``on_stored(mission_type, items)`` is called once an upload (or clear) completes."""

    def __init__(self, mav, send: Callable, *, capacity: dict[int, int] | None = None,
                 policy: ServerPolicy | None = None,
                 on_stored: Callable[[int, tuple[MissionItem, ...]], None] | None = None,
                 on_refused: Callable[[str], None] | None = None):
        self.mav = mav
        self.send = send
        self.capacity = capacity or {0: 700, 1: 100, 2: 20}
        self.policy = policy or ServerPolicy()
        self.on_stored = on_stored
        self.on_refused = on_refused
        self.lists: dict[int, tuple[MissionItem, ...]] = {t: () for t in SUPPORTED_TYPES}
        self._rx: _Rx | None = None
        self._acks: list[tuple[float, tuple[int, int], int]] = []   # (due, peer, type)
        self._finished: dict[int, tuple[float, int, tuple[int, int]]] = {}  # type -> (until, count, peer)
        self.stats = {"requests": 0, "rerequests": 0, "uploads": 0, "cancelled": 0}

    @property
    def busy(self) -> bool:
        return self._rx is not None

    # -- messages ------------------------------------------------------------------------------
    def handle(self, msg, now: float | None = None) -> bool:
        """Process one message; True if it belonged to the mission protocol."""
        now = time.monotonic() if now is None else now
        t = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", 0)
        if t == "MISSION_COUNT":
            if self._busy_for_other(peer, now):
                self._ack(peer, mtype, R.MAV_MISSION_DENIED)
                return True
            self._on_count(msg.count, mtype, peer, now)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(msg, mtype, peer, now)
        elif t == "MISSION_REQUEST_LIST":
            if mtype not in SUPPORTED_TYPES:
                self._ack(peer, mtype, R.MAV_MISSION_UNSUPPORTED)
            else:
                self.send(self.mav.mission_count_encode(peer[0], peer[1], len(self.lists[mtype]), mtype))
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            lst = self.lists.get(mtype, ())
            if 0 <= msg.seq < len(lst):
                self.send(encode_item(self.mav, lst[msg.seq], peer[0], peer[1], legacy=(t == "MISSION_REQUEST")))
            else:
                self._ack(peer, mtype, R.MAV_MISSION_INVALID_SEQUENCE)
        elif t == "MISSION_ACK":
            rx = self._rx   # end of a download (nothing to release), or the GCS gave up an upload
            if rx is not None and rx.peer == peer and rx.mission_type == mtype and \
                    msg.type == R.MAV_MISSION_OPERATION_CANCELLED:
                self._rx = None
                self.stats["cancelled"] += 1
        elif t == "MISSION_CLEAR_ALL":
            if self._busy_for_other(peer, now):
                self._ack(peer, mtype, R.MAV_MISSION_DENIED)
                return True
            types = SUPPORTED_TYPES if mtype == MAV_MISSION_TYPE_ALL else (mtype,)
            if any(x not in SUPPORTED_TYPES for x in types):
                self._ack(peer, mtype, R.MAV_MISSION_UNSUPPORTED)
            else:
                for x in types:
                    self._store(x, ())
                self._ack(peer, mtype, R.MAV_MISSION_ACCEPTED)
        else:
            return False
        return True

    def _on_count(self, count: int, mtype: int, peer, now: float) -> None:
        if mtype not in SUPPORTED_TYPES:
            self._ack(peer, mtype, R.MAV_MISSION_UNSUPPORTED)
            return
        if count > self.capacity.get(mtype, 0):
            self._ack(peer, mtype, R.MAV_MISSION_NO_SPACE)
            return
        rx = self._rx
        if rx is not None and rx.mission_type == mtype and rx.count == count and rx.peer == peer:
            self._request(rx, now)      # the GCS repeated its COUNT: our request was lost
            return
        if count == 0:
            self._rx = None
            self._store(mtype, ())
            self._schedule_acks(peer, mtype, now)
            return
        self._rx = _Rx(mtype, count, peer, [])
        self._request(self._rx, now)

    def _on_item(self, msg, mtype: int, peer, now: float) -> None:
        rx = self._rx
        if rx is None or rx.mission_type != mtype or rx.peer != peer:
            fin = self._finished.get(mtype)
            if fin is not None and now < fin[0] and fin[2] == peer and msg.seq == fin[1] - 1:
                self._ack(peer, mtype, R.MAV_MISSION_ACCEPTED)   # our final ACK was lost
            return
        if msg.seq != rx.next_seq:
            if msg.seq == rx.next_seq - 1:
                rx.saw_prev_dup = True
            return      # duplicate (we asked twice) or out of order: wait for the one we need
        if msg.frame not in SUPPORTED_FRAMES:
            self._rx = None
            self._ack(peer, mtype, R.MAV_MISSION_UNSUPPORTED_FRAME)
            return
        try:
            item = replace(item_from_msg(msg, mtype), seq=rx.next_seq)
        except InputError as err:       # a legacy float item whose position is not a number
            self._refuse(rx, str(err), R.MAV_MISSION_INVALID_PARAM5_X)
            return
        bad = item_problem(item)
        if bad is not None:
            self._refuse(rx, bad[1], INVALID_RESULT.get(bad[0], R.MAV_MISSION_INVALID))
            return
        rx.items.append(item)
        rx.next_seq += 1
        rx.retries = 0
        rx.saw_prev_dup = False
        if rx.next_seq == rx.count:
            self._rx = None
            self.stats["uploads"] += 1
            self._store(mtype, tuple(rx.items))
            self._finished[mtype] = (now + self.policy.finished_memory_s, rx.count, peer)
            self._schedule_acks(peer, mtype, now)
        else:
            self._request(rx, now)

    def _busy_for_other(self, peer, now: float) -> bool:
        """An upload from another ground station is in progress: one transfer at a time (MAVLink
        mission protocol), so a second station's COUNT or CLEAR_ALL is denied, never spliced in."""
        rx = self._rx
        return rx is not None and rx.peer != peer

    def _refuse(self, rx: _Rx, why: str, result: int) -> None:
        """End the upload on an unusable item (what ArduPilot does): the stored list is unchanged."""
        log.warning("upload of %s refused at item %d: %s", R.MISSION_TYPE_NAMES.get(rx.mission_type),
                    rx.next_seq, why)
        self._rx = None
        self.stats["refused"] = self.stats.get("refused", 0) + 1
        if self.on_refused is not None:
            self.on_refused(f"item {rx.next_seq} refused: {why}")
        self._ack(rx.peer, rx.mission_type, result)

    # -- timers --------------------------------------------------------------------------------
    def poll(self, now: float | None = None) -> None:
        """Re-request overdue items and send scheduled ACKs; call often (every few ms)."""
        now = time.monotonic() if now is None else now
        if self._acks:
            due = [a for a in self._acks if a[0] <= now]
            self._acks = [a for a in self._acks if a[0] > now]
            for _, peer, mtype in due:
                self._ack(peer, mtype, R.MAV_MISSION_ACCEPTED)
        rx = self._rx
        if rx is None or now - rx.last_s < self.policy.item_timeout_s:
            return
        if rx.retries >= self.policy.item_retries:
            log.info("upload of %s abandoned at item %d/%d", R.MISSION_TYPE_NAMES.get(rx.mission_type),
                     rx.next_seq, rx.count)
            self._rx = None
            self.stats["cancelled"] += 1
            self._ack(rx.peer, rx.mission_type, R.MAV_MISSION_OPERATION_CANCELLED)
            return
        rx.retries += 1
        self.stats["rerequests"] += 1
        if rx.next_seq > 0 and self.policy.step_back:
            first = rx.next_seq if rx.saw_prev_dup else rx.next_seq - 1
            rx.saw_prev_dup = False
            self._send_request(rx, first)
        self._request(rx, now)

    # -- helpers -------------------------------------------------------------------------------
    def _send_request(self, rx: _Rx, seq: int) -> None:
        enc = self.mav.mission_request_encode if self.policy.legacy_requests else self.mav.mission_request_int_encode
        self.send(enc(rx.peer[0], rx.peer[1], seq, rx.mission_type))

    def _request(self, rx: _Rx, now: float) -> None:
        self.stats["requests"] += 1
        self._send_request(rx, rx.next_seq)
        rx.last_s = now

    def _ack(self, peer, mtype: int, result: int) -> None:
        self.send(self.mav.mission_ack_encode(peer[0], peer[1], result, mtype))

    def _schedule_acks(self, peer, mtype: int, now: float) -> None:
        self._acks = [a for a in self._acks if a[2] != mtype]
        for dt in self.policy.ack_repeat_s:
            self._acks.append((now + dt, peer, mtype))
        self.poll(now)

    def _store(self, mtype: int, items: tuple[MissionItem, ...]) -> None:
        self.lists[mtype] = items
        if self.on_stored is not None:
            self.on_stored(mtype, items)
