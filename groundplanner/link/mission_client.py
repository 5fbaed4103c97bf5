"""Ground-station side of the MAVLink mission microservice: upload, download, clear, verify.

Protocol (https://mavlink.io/en/services/mission.html), for each MAV_MISSION_TYPE separately:

* upload:   GCS MISSION_COUNT -> vehicle MISSION_REQUEST_INT(seq) -> GCS MISSION_ITEM_INT(seq) ...
            -> vehicle MISSION_ACK. The VEHICLE drives retries (it re-requests an item it did not
            get) and gives up after its own retry budget, silently (MAVSDK's server: 5 requests,
            0.5 s apart by default). So we answer every request at once — duplicates and
            out-of-order requests included, the legacy MISSION_REQUEST with a float MISSION_ITEM —
            and when the vehicle falls silent mid-transfer for ``abandon_s`` we send MISSION_COUNT
            again: a vehicle still in the transfer ignores it (MAVSDK answers "busy"), one that
            abandoned it starts afresh. If the final MISSION_ACK is lost we verify by download
            instead of guessing.
* download: GCS MISSION_REQUEST_LIST -> vehicle MISSION_COUNT -> GCS MISSION_REQUEST_INT(seq)
            -> vehicle MISSION_ITEM_INT ... -> GCS MISSION_ACK. Here WE drive retries: re-request
            after ``item_timeout_s``; after ``item_retries`` the vehicle has likely given up its
            side, so the download restarts from MISSION_REQUEST_LIST (``max_restarts``).
* clear:    MISSION_CLEAR_ALL -> MISSION_ACK (resent after ``count_timeout_s``).

Every wait is bounded twice: by its retry count and by ``transfer_timeout_s`` wall time.
A MISSION_ACK with an error result raises LinkError(result=MAV_MISSION_RESULT) -> exit 3.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

from ..errors import InputError, LinkError
from ..mission.checks import mission_problem
from ..mission.items import MISSION_TYPE_FENCE, MISSION_TYPE_MISSION, MISSION_TYPE_RALLY, Mission, MissionItem
from . import results as R
from .connection import Link, VehicleInfo
from .wire import (compare_items, encode_item, item_from_msg, item_int_payload, legacy_roundtrip,
                   mission_from_wire, renumber, uses_home_item, wire_lists)

log = logging.getLogger(__name__)

Progress = Callable[[int, int, int], None]   # (mission_type, items done, items total)
MISSION_TYPE_ALL = 255
MSG_ID_MISSION_ITEM_INT = 73


@dataclass(frozen=True)
class TransferPolicy:
    """Timeouts (s) and retry counts of our side of the protocol."""

    count_timeout_s: float = 1.0     # resend MISSION_COUNT / REQUEST_LIST / CLEAR_ALL after this
    count_retries: int = 5
    item_timeout_s: float = 0.25     # download: re-request an item after this
    item_retries: int = 8            # download: then restart from MISSION_REQUEST_LIST
    abandon_s: float = 1.2           # upload: vehicle silent this long mid-transfer -> MISSION_COUNT again
    ack_timeout_s: float = 1.2       # upload: no MISSION_ACK this long after the last item -> verify
    max_restarts: int = 12           # transfer restarts (upload re-counts, download re-lists)
    transfer_timeout_s: float = 0.0  # wall bound per transfer; 0 = 20 s + 0.2 s per item

    def bound_s(self, n_items: int) -> float:
        return self.transfer_timeout_s if self.transfer_timeout_s > 0 else 20.0 + 0.2 * n_items


@dataclass
class TransferStats:
    mission_type: int
    items: int
    seconds: float = 0.0
    requests: int = 0            # requests answered (upload) / sent (download)
    duplicates: int = 0          # repeated requests (upload) / re-requests (download)
    restarts: int = 0
    ack_lost: bool = False       # upload confirmed by download because MISSION_ACK never came
    legacy: bool = False         # the vehicle asked with MISSION_REQUEST (float32 lat/lon)
    verified: bool | None = None


@dataclass
class UploadReport:
    vehicle: VehicleInfo
    home_item0: bool
    transfers: list[TransferStats] = field(default_factory=list)

    @property
    def seconds(self) -> float:
        return sum(t.seconds for t in self.transfers)


class MissionClient:
    """Mission protocol client on ``link`` talking to ``target_system``/``target_component``."""

    def __init__(self, link: Link, *, target_system: int = 1, target_component: int = 1,
                 policy: TransferPolicy | None = None):
        self.link = link
        self.ts = target_system
        self.tc = target_component
        self.policy = policy or TransferPolicy()
        self.mav = link.mav

    # -- helpers -------------------------------------------------------------------------------
    def _from_target(self, msg) -> bool:
        if msg.get_srcSystem() != self.ts:
            return False
        if self.tc and msg.get_srcComponent() != self.tc:
            return False
        tgt = getattr(msg, "target_system", None)
        return tgt in (None, 0, self.mav.srcSystem)

    def _timeout(self, what: str, mission_type: int, extra: str = "") -> LinkError:
        kind = R.MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
        hint = ""
        if self.link.signed and (self.link.badsig_count or self.link.bad_data_count):
            hint = "; replies fail the signature check (signing key mismatch?)"
        elif not self.link.signed and getattr(self.mav.signing, "sig_count", 0):
            hint = ("; the vehicle signs its messages and likely ignores our unsigned ones: "
                    "give --signing-key")
        return LinkError(f"{what} {kind}: timed out on {self.link.url}{extra}{hint}")

    # -- upload --------------------------------------------------------------------------------
    def upload(self, items: Sequence[MissionItem], mission_type: int = MISSION_TYPE_MISSION, *,
               progress: Progress | None = None, verify: bool = True) -> TransferStats:
        """Upload ``items`` (renumbered 0..N-1) as ``mission_type``; then download and compare
        when ``verify``. LinkError on rejection, mismatch or timeout."""
        items = renumber(items, mission_type)
        n = len(items)
        pol = self.policy
        st = TransferStats(mission_type, n)
        t0 = time.monotonic()
        deadline = t0 + pol.bound_s(n)
        # Answering a request must be only a send: on unsigned UDP links (link.fast_wire) each
        # item is one fastwire packet, built once, re-stamped with the sequence number and CRC
        # per send; otherwise a pymavlink message (packed ahead when the link allows it).
        link = self.link
        fast = link.fast_wire
        ts, tc = self.ts, self.tc
        pkts: list = [None] * n
        if fast:
            def prep(k: int):
                p = pkts[k]
                if p is None:
                    p = pkts[k] = link.packet(MSG_ID_MISSION_ITEM_INT, item_int_payload(items[k], ts, tc))
                return p
        else:
            def prep(k: int):
                m = pkts[k]
                if m is None:
                    m = pkts[k] = encode_item(self.mav, items[k], ts, tc)
                return m
        count_msg = self.mav.mission_count_encode(ts, tc, n, mission_type)
        link.send(count_msg)
        last_heard = time.monotonic()
        requested = False            # vehicle has requested at least one item in this attempt
        answered: set[int] = set()
        sent_last = False
        count_resends = 0
        done_max = 0
        shown = 0                    # items reported to ``progress`` (every ~1 % and the last)
        step = max(1, n // 100)
        ok = False
        if n:
            ready, ready_seq = (prep(0) if fast else link.prepare(prep(0))), 0
        else:
            ready, ready_seq = None, -1
        recv = link.recv
        send_packet = link.send_packet
        while time.monotonic() < deadline:
            msg = recv(0.02, fast=True)
            if msg is not None and self._from_target(msg):
                mt = msg.get_type()
                if (mt == "MISSION_REQUEST_INT" or mt == "MISSION_REQUEST") and \
                        getattr(msg, "mission_type", 0) == mission_type:
                    # hot path: answer first, book-keep after (the vehicle paces the transfer)
                    seq = msg.seq
                    legacy = mt == "MISSION_REQUEST"
                    if seq < n and not legacy:
                        if fast:
                            send_packet(pkts[seq] or prep(seq))
                        elif ready is not None and ready_seq == seq:
                            link.send_prepared(ready)
                        else:
                            link.send(prep(seq))
                    last_heard = time.monotonic()
                    requested = True
                    if seq >= n:
                        log.warning("vehicle requested item %d of a %d-item %s list; ignored",
                                    seq, n, R.MISSION_TYPE_NAMES.get(mission_type))
                        continue
                    if legacy:
                        if not st.legacy:
                            st.legacy = True
                            log.warning("the vehicle uses the legacy MISSION_REQUEST: positions travel "
                                        "as float32 degrees (about 0.5 m resolution)")
                        link.send(encode_item(self.mav, items[seq], ts, tc, legacy=True))
                    # the vehicle will most likely ask for seq + 1 next: prepare it while it does
                    if seq + 1 < n and not legacy:
                        if fast:
                            if pkts[seq + 1] is None:
                                prep(seq + 1)
                        else:
                            ready, ready_seq = link.prepare(prep(seq + 1)), seq + 1
                    else:
                        ready, ready_seq = None, -1
                    st.requests += 1
                    if seq in answered:
                        st.duplicates += 1
                    answered.add(seq)
                    if seq == n - 1:
                        sent_last = True
                    if seq + 1 > done_max:
                        done_max = seq + 1
                        if progress is not None and (done_max - shown >= step or done_max == n):
                            shown = done_max
                            progress(mission_type, done_max, n)
                    continue
                if mt == "MISSION_ACK" and getattr(msg, "mission_type", 0) == mission_type:
                    if msg.type == R.MAV_MISSION_ACCEPTED:
                        if sent_last or n == 0:
                            ok = True
                            break
                        continue  # stale ACK of an earlier transfer
                    if msg.type == R.MAV_MISSION_OPERATION_CANCELLED and requested:
                        last_heard = 0.0  # vehicle cancelled its side: restart now
                    else:
                        raise R.result_error(msg.type, mission_type, operation="upload")
            now = time.monotonic()
            silent_s = now - last_heard
            if sent_last and silent_s > pol.ack_timeout_s:
                # Last item went out but no ACK: it may have been lost. Ask the vehicle.
                st.ack_lost = True
                if self._matches(items, mission_type, st.legacy):
                    ok = True
                    st.verified = True
                    break
                sent_last = False
                answered.clear()
                last_heard = 0.0
                continue
            limit = pol.abandon_s if requested else pol.count_timeout_s
            if silent_s > limit:
                if not requested:
                    if count_resends >= pol.count_retries:
                        break
                    count_resends += 1
                else:
                    if st.restarts >= pol.max_restarts:
                        break
                    st.restarts += 1
                log.debug("upload %s: vehicle silent %.2f s, MISSION_COUNT again",
                          R.MISSION_TYPE_NAMES.get(mission_type), silent_s)
                link.send(count_msg)
                last_heard = now
        st.seconds = time.monotonic() - t0
        if not ok:
            if not requested:
                extra = ": the vehicle never requested an item"
            elif done_max == n:
                extra = (f": all {n} items went out but the vehicle neither acknowledged the list "
                         "nor sent it back when asked")
            else:
                extra = f" after {done_max} of {n} items"
            raise self._timeout("upload", mission_type, extra)
        if progress is not None and shown < n:
            progress(mission_type, n, n)
        if verify and st.verified is None:
            got = self.download(mission_type)
            diffs = compare_items(_expected(items, st.legacy), got)
            if diffs:
                raise LinkError(f"verify {R.MISSION_TYPE_NAMES.get(mission_type)}: vehicle holds a "
                                f"different list ({len(diffs)} differences; first: {diffs[0]})")
            st.verified = True
            st.seconds = time.monotonic() - t0
        return st

    def _matches(self, items: Sequence[MissionItem], mission_type: int, legacy: bool = False) -> bool:
        try:
            return not compare_items(_expected(items, legacy), self.download(mission_type))
        except LinkError as err:
            log.debug("verify download failed: %s", err)
            return False

    # -- download ------------------------------------------------------------------------------
    def download(self, mission_type: int = MISSION_TYPE_MISSION, *,
                 progress: Progress | None = None, stats: TransferStats | None = None) -> list[MissionItem]:
        """Download the vehicle's ``mission_type`` list (we drive the retries)."""
        pol = self.policy
        t0 = time.monotonic()
        deadline = None
        legacy = False
        for _attempt in range(pol.max_restarts + 1):
            n = self._request_count(mission_type, t0 + pol.bound_s(0))
            if deadline is None:
                deadline = t0 + pol.bound_s(n)
            got: list[MissionItem] = []
            seq = 0
            tries = 0
            while seq < n and time.monotonic() < deadline and tries < pol.item_retries:
                if legacy:
                    self.link.send(self.mav.mission_request_encode(self.ts, self.tc, seq, mission_type))
                else:
                    self.link.send(self.mav.mission_request_int_encode(self.ts, self.tc, seq, mission_type))
                if stats is not None:
                    stats.requests += 1
                    stats.duplicates += 1 if tries else 0
                tries += 1
                t_req = time.monotonic()
                while time.monotonic() - t_req < pol.item_timeout_s:
                    msg = self.link.recv(pol.item_timeout_s - (time.monotonic() - t_req))
                    if msg is None or not self._from_target(msg):
                        continue
                    mt = msg.get_type()
                    if mt in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.seq == seq and \
                            getattr(msg, "mission_type", 0) == mission_type:
                        got.append(item_from_msg(msg, mission_type))
                        seq += 1
                        tries = 0
                        if progress is not None:
                            progress(mission_type, seq, n)
                        break
                    if mt == "MISSION_ACK" and getattr(msg, "mission_type", 0) == mission_type \
                            and msg.type != R.MAV_MISSION_ACCEPTED:
                        if msg.type == R.MAV_MISSION_UNSUPPORTED and not legacy and seq == 0:
                            legacy = True   # vehicle without MISSION_REQUEST_INT
                            tries = 0
                            break
                        if msg.type == R.MAV_MISSION_OPERATION_CANCELLED:
                            tries = pol.item_retries  # restart
                            break
                        raise R.result_error(msg.type, mission_type, operation="download", seq=seq)
            if seq == n:
                ack = self.mav.mission_ack_encode(self.ts, self.tc, R.MAV_MISSION_ACCEPTED, mission_type)
                self.link.send(ack)
                self.link.send(ack)   # a lost final ACK leaves the vehicle waiting; two are cheap
                return got
            if time.monotonic() >= deadline:
                break
            if stats is not None:
                stats.restarts += 1
            log.debug("download %s: item %d unanswered, restarting", R.MISSION_TYPE_NAMES.get(mission_type), seq)
        raise self._timeout("download", mission_type, "")

    def _request_count(self, mission_type: int, deadline: float) -> int:
        pol = self.policy
        for _ in range(pol.count_retries + 1):
            self.link.send(self.mav.mission_request_list_encode(self.ts, self.tc, mission_type))
            t_req = time.monotonic()
            while time.monotonic() - t_req < pol.count_timeout_s and time.monotonic() < deadline:
                msg = self.link.recv(0.05)
                if msg is None or not self._from_target(msg):
                    continue
                mt = msg.get_type()
                if mt == "MISSION_COUNT" and getattr(msg, "mission_type", 0) == mission_type:
                    return int(msg.count)
                if mt == "MISSION_ACK" and getattr(msg, "mission_type", 0) == mission_type and \
                        msg.type != R.MAV_MISSION_ACCEPTED:
                    raise R.result_error(msg.type, mission_type, operation="download")
        raise self._timeout("download", mission_type, ": no MISSION_COUNT reply")

    # -- clear ---------------------------------------------------------------------------------
    def clear(self, mission_type: int = MISSION_TYPE_ALL) -> None:
        """MISSION_CLEAR_ALL for one type (or 255 = all) and wait for the vehicle's ACK."""
        pol = self.policy
        for _ in range(pol.count_retries + 1):
            self.link.send(self.mav.mission_clear_all_encode(self.ts, self.tc, mission_type))
            t_req = time.monotonic()
            while time.monotonic() - t_req < pol.count_timeout_s:
                msg = self.link.recv(0.05)
                if msg is None or not self._from_target(msg) or msg.get_type() != "MISSION_ACK":
                    continue
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if msg.type == R.MAV_MISSION_ACCEPTED:
                    return
                raise R.result_error(msg.type, mission_type, operation="clear")
        raise self._timeout("clear", mission_type, ": no MISSION_ACK")


def _expected(items: Sequence[MissionItem], legacy: bool) -> Sequence[MissionItem]:
    """What the vehicle should hold: legacy float items lose lat/lon below float32 precision."""
    return [legacy_roundtrip(it) for it in items] if legacy else items


# -- whole missions ------------------------------------------------------------------------------

def connect_vehicle(link: Link, *, target_system: int = 1, target_component: int = 1,
                    heartbeat_timeout_s: float = 5.0) -> VehicleInfo:
    """Wait for the vehicle's HEARTBEAT (target 0 = take the first vehicle seen)."""
    return link.wait_vehicle(target_system=target_system, target_component=target_component,
                             timeout_s=heartbeat_timeout_s)


def check_sendable(mission: Mission) -> None:
    """InputError naming the first item that no vehicle should receive (mission.checks), before
    anything is sent. Items are numbered as ground stations show them: home 0, first item 1."""
    bad = mission_problem(mission)
    if bad is not None:
        raise InputError(f"{bad}; nothing was sent")


def upload_mission(link: Link, mission: Mission, *, target_system: int = 1, target_component: int = 1,
                   home_item0: bool | None = None, verify: bool = True,
                   types: Sequence[int] | None = None, policy: TransferPolicy | None = None,
                   progress: Progress | None = None, heartbeat_timeout_s: float = 5.0) -> UploadReport:
    """Upload mission, fence and rally of ``mission``, each verified by download right after its
    upload (some vehicles — MAVSDK's MissionRawServer — keep only the last list they received).

    ``types`` defaults to the mission list always plus fence/rally when non-empty (a vehicle's
    existing fence/rally stays otherwise; ``clear`` removes it). ``home_item0`` as in wire.py.
    """
    check_sendable(mission)
    info = connect_vehicle(link, target_system=target_system, target_component=target_component,
                           heartbeat_timeout_s=heartbeat_timeout_s)
    client = MissionClient(link, target_system=info.system_id, target_component=info.component_id,
                           policy=policy)
    use_home = uses_home_item(info.autopilot, home_item0)
    lists = wire_lists(mission, home_item0=use_home)
    if types is None:
        types = [MISSION_TYPE_MISSION] + [t for t in (MISSION_TYPE_FENCE, MISSION_TYPE_RALLY) if lists[t]]
    report = UploadReport(vehicle=info, home_item0=use_home)
    for t in types:
        report.transfers.append(client.upload(lists[t], t, progress=progress, verify=verify))
    return report


def download_mission(link: Link, *, target_system: int = 1, target_component: int = 1,
                     home_item0: bool | None = None, types: Sequence[int] = (0, 1, 2),
                     policy: TransferPolicy | None = None, progress: Progress | None = None,
                     heartbeat_timeout_s: float = 5.0) -> Mission:
    """Download the vehicle's lists into a Mission (home from item 0 on ArduPilot-style vehicles)."""
    info = connect_vehicle(link, target_system=target_system, target_component=target_component,
                           heartbeat_timeout_s=heartbeat_timeout_s)
    client = MissionClient(link, target_system=info.system_id, target_component=info.component_id,
                           policy=policy)
    use_home = uses_home_item(info.autopilot, home_item0)
    try:
        lists = {t: client.download(t, progress=progress) for t in types}
    except InputError as err:   # an item on the wire that is not a number where it must be one
        raise LinkError(f"download: the vehicle sent an unusable item: {err}") from None
    m = mission_from_wire(lists, home_item0=use_home, mav_type=info.mav_type, autopilot=info.autopilot)
    bad = mission_problem(m)
    if bad is not None:
        raise LinkError(f"download: the vehicle holds a mission that cannot be used: {bad}; nothing written")
    return m


def clear_mission(link: Link, *, target_system: int = 1, target_component: int = 1,
                  mission_type: int = MISSION_TYPE_ALL, policy: TransferPolicy | None = None,
                  heartbeat_timeout_s: float = 5.0) -> VehicleInfo:
    info = connect_vehicle(link, target_system=target_system, target_component=target_component,
                           heartbeat_timeout_s=heartbeat_timeout_s)
    MissionClient(link, target_system=info.system_id, target_component=info.component_id,
                  policy=policy).clear(mission_type)
    return info
