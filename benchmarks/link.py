"""Mission upload to MAVSDK's MissionRawServer: our client against MAVSDK's own MissionRaw client,
side by side in one run, lossless and through the seeded lossy UDP proxy.

    python benchmarks/link.py --json                 # 100 and 700 items, 0 % and 5 % loss
    python benchmarks/link.py --runs 3 --loss-runs 4 # quicker

For every (items, loss) case and every run a fresh MAVSDK vehicle (udpin on 127.0.0.1) and, for
lossy cases, a fresh LossyUdpProxy seeded with the run number (both clients see the same seeds).
Timed: from the first MISSION_COUNT to the vehicle's MISSION_ACK (MAVSDK: the blocking
MissionRaw.upload_mission call; ours: MissionClient.upload(verify=False)); the HEARTBEAT wait is
not timed. ``ours_verify_s`` adds our download-and-compare. A run is *complete* when the client
reports success AND the vehicle's last received list equals the items (for our client, also when
the final ACK was lost but our download showed the list arrived).

MAVSDK's transfer timeout (its vehicle re-requests an item after it, and gives up after 5) is
``--vehicle-timeout`` s, default 0.1 (MAVSDK's default is 0.5 s, which makes the lossy 700-item case
take ~40 s a run); MAVSDK's client uses the same timeout, ours a policy scaled to it
(abandon/ACK wait 2.5x, download re-request 0.4x). Figures:
  cases[].{items, loss, client, runs, completed, median_s, mean_s, times_s}
  lossless_ratio[items]    our median / MAVSDK's median, fresh vehicle per run (acceptance: <= 1.10)
  warm_lossless[items]     the same from --warm-reps back-to-back uploads on links that stay up: one
                           vehicle per client, both warmed by 3 untimed uploads, timed uploads
                           interleaved and alternating who goes first; times and load averages
  load_average             {start, end}: os.getloadavg() (1, 5, 15 min), the machine is shared
  completion_at_loss[items] {ours, mavsdk}: completed runs out of --loss-runs (acceptance: ours >= MAVSDK's)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from _machine import machine_info  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MAVLINK20", "1")

from groundplanner.link import Link, LossyUdpProxy, MissionClient, TransferPolicy  # noqa: E402
from groundplanner.link.mavsdk_peer import MavsdkGroundStation, MavsdkVehicle, quiet_mavsdk  # noqa: E402
from groundplanner.link.wire import compare_items  # noqa: E402
from groundplanner.mission.items import MissionItem  # noqa: E402


def make_items(n: int) -> list[MissionItem]:
    return [MissionItem(command=16, param1=float(i % 3), x=473977000 + 37 * i, y=85455000 + 53 * i,
                        z=30.0 + 0.25 * i, seq=i, current=int(i == 0)) for i in range(n)]


def _arrived(vehicle: MavsdkVehicle, items) -> bool:
    got = vehicle.wait_successes(1, timeout_s=2.0)
    return bool(got) and not compare_items(items, got[-1])


def run_ours(items, loss: float, seed: int, vt: float) -> tuple[bool, float, float]:
    pol = TransferPolicy(count_timeout_s=max(0.3, 3 * vt), abandon_s=2.5 * vt, ack_timeout_s=2.5 * vt,
                         item_timeout_s=0.4 * vt, max_restarts=30)
    with MavsdkVehicle(timeout_s=vt) as v:
        proxy = LossyUdpProxy(v.port, loss=loss, seed=seed).start() if loss else None
        try:
            with Link(proxy.url if proxy else v.url) as link:
                link.wait_vehicle(target_system=1, timeout_s=10)
                c = MissionClient(link, policy=pol)
                t0 = time.perf_counter()
                try:
                    st = c.upload(items, verify=False)
                except Exception:   # noqa: BLE001 - a failed run is a figure, not a crash
                    return False, time.perf_counter() - t0, float("nan")
                t_up = time.perf_counter() - t0
                try:
                    if st.verified is None:
                        ok = not compare_items(items, c.download())
                    else:
                        ok = st.verified
                except Exception:   # noqa: BLE001
                    ok = False
                t_ver = time.perf_counter() - t0
            return ok and _arrived(v, items), t_up, t_ver
        finally:
            if proxy:
                proxy.stop()


def run_mavsdk(items, loss: float, seed: int, vt: float) -> tuple[bool, float]:
    with MavsdkVehicle(timeout_s=vt) as v:
        proxy = LossyUdpProxy(v.port, loss=loss, seed=seed).start() if loss else None
        try:
            gs = MavsdkGroundStation(proxy.port if proxy else v.port, timeout_s=vt, connect_timeout_s=10)
            try:
                t0 = time.perf_counter()
                try:
                    gs.upload(items)
                    ok = True
                except Exception:   # noqa: BLE001
                    ok = False
                dt = time.perf_counter() - t0
            finally:
                gs.close()
            return ok and _arrived(v, items), dt
        finally:
            if proxy:
                proxy.stop()


def warm_lossless(items, reps: int, vt: float, warmup: int = 3) -> tuple[list[float], list[float]]:
    """Back-to-back uploads over links that stay up: one MAVSDK vehicle per client, both created
    and connected the same way, both warmed by ``warmup`` untimed uploads of the same items, then
    ``reps`` timed uploads interleaved, alternating who goes first. The per-item cost without
    connection set-up: the steadier lossless figure on a busy machine."""
    ours, theirs = [], []
    with MavsdkVehicle(timeout_s=vt) as va, MavsdkVehicle(timeout_s=vt) as vb:
        with Link(va.url) as link:
            link.wait_vehicle(target_system=1, timeout_s=10)
            c = MissionClient(link)
            gs = MavsdkGroundStation(vb.port, timeout_s=vt, connect_timeout_s=10)
            try:
                for _ in range(warmup):
                    c.upload(items, verify=False)
                    gs.upload(items)
                for r in range(reps):
                    for who in ((0, 1) if r % 2 == 0 else (1, 0)):
                        t0 = time.perf_counter()
                        if who == 0:
                            c.upload(items, verify=False)
                            ours.append(time.perf_counter() - t0)
                        else:
                            gs.upload(items)
                            theirs.append(time.perf_counter() - t0)
            finally:
                gs.close()
        # both vehicles must hold the items (a wrong list would make a fast time meaningless)
        for v in (va, vb):
            got = v.wait_successes(warmup + reps, timeout_s=2.0)
            if len(got) < warmup + reps or compare_items(items, got[-1]):
                raise RuntimeError("warm lossless: a vehicle did not receive every upload intact")
    return ours, theirs


def machine() -> dict:
    import mavsdk
    import pymavlink

    return machine_info(mavsdk=mavsdk.__version__, pymavlink=getattr(pymavlink, "__version__", "?"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--items", type=int, nargs="+", default=[100, 700])
    ap.add_argument("--loss", type=float, default=0.05)
    ap.add_argument("--runs", type=int, default=15, help="lossless runs per client and size")
    ap.add_argument("--loss-runs", type=int, default=10, help="seeded lossy runs per client and size")
    ap.add_argument("--vehicle-timeout", type=float, default=0.1)
    ap.add_argument("--warm-reps", type=int, default=30, help="back-to-back lossless uploads per client")
    a = ap.parse_args()
    quiet_mavsdk()
    load_start = os.getloadavg()
    cases = []
    ratio, completion = {}, {}
    for n in a.items:
        items = make_items(n)
        for loss, runs in ((0.0, a.runs), (a.loss, a.loss_runs)):
            ours, ours_ver, theirs = [], [], []
            ok_ours = ok_theirs = 0
            for r in range(runs):
                seed = 1000 + r
                # alternate who goes first so neither always runs on a warmer machine
                order = (0, 1) if r % 2 == 0 else (1, 0)
                for who in order:
                    if who == 0:
                        ok, t, tv = run_ours(items, loss, seed, a.vehicle_timeout)
                        ok_ours += ok
                        if ok:
                            ours.append(t)
                            ours_ver.append(tv)
                    else:
                        ok, t = run_mavsdk(items, loss, seed, a.vehicle_timeout)
                        ok_theirs += ok
                        if ok:
                            theirs.append(t)
                print(f"  {n} items, loss {loss:.0%}, run {r + 1}/{runs}: ours {ok_ours}, mavsdk {ok_theirs} ok",
                      file=sys.stderr)

            def fig(client, times, ok, extra=None):
                d = {"items": n, "loss": loss, "client": client, "runs": runs, "completed": ok,
                     "median_s": statistics.median(times) if times else None,
                     "mean_s": statistics.fmean(times) if times else None,
                     "times_s": [round(t, 4) for t in times]}
                if extra:
                    d.update(extra)
                return d
            cases.append(fig("groundplanner", ours, ok_ours,
                             {"ours_verify_median_s": statistics.median(ours_ver) if ours_ver else None}))
            cases.append(fig("mavsdk", theirs, ok_theirs))
            if loss == 0.0 and ours and theirs:
                ratio[n] = statistics.median(ours) / statistics.median(theirs)
            if loss > 0:
                completion[n] = {"ours": ok_ours, "mavsdk": ok_theirs, "runs": runs}
    warm = {}
    for n in a.items:
        load_before = os.getloadavg()
        o, t = warm_lossless(make_items(n), a.warm_reps, a.vehicle_timeout)
        warm[n] = {"ours_median_s": statistics.median(o), "mavsdk_median_s": statistics.median(t),
                   "ratio": statistics.median(o) / statistics.median(t), "reps": a.warm_reps,
                   "ours_times_s": [round(x, 5) for x in o], "mavsdk_times_s": [round(x, 5) for x in t],
                   "load_average": [load_before, os.getloadavg()]}
    out = {"benchmark": "link", "machine": machine(),
           "config": {"vehicle_timeout_s": a.vehicle_timeout, "loss": a.loss, "runs": a.runs,
                      "loss_runs": a.loss_runs},
           "cases": cases, "lossless_ratio": ratio, "warm_lossless": warm, "completion_at_loss": completion,
           "load_average": {"start": load_start, "end": os.getloadavg()}}
    if a.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{'items':>5} {'loss':>5} {'client':<14} {'done':>6} {'median s':>9} {'mean s':>8}")
    for c in cases:
        med = f"{c['median_s']:.3f}" if c["median_s"] is not None else "-"
        mean = f"{c['mean_s']:.3f}" if c["mean_s"] is not None else "-"
        print(f"{c['items']:>5} {c['loss']:>5.0%} {c['client']:<14} {c['completed']:>3}/{c['runs']:<2} {med:>9} {mean:>8}")
    print("lossless ratio (ours / MAVSDK):", {k: round(v, 3) for k, v in ratio.items()})
    print("warm lossless (ours / MAVSDK):", {k: round(v["ratio"], 3) for k, v in warm.items()})
    print("load average (1, 5, 15 min) at start / end:", out["load_average"])
    print("completion at loss:", completion)


if __name__ == "__main__":
    main()
