"""Batch throughput: orders per second on li2022-urban with 1 and 2 local workers and a 2-worker
Dask LocalCluster, side by side in one run.

    python benchmarks/batch.py --json                  # 200 orders (the first of orders.csv)
    python benchmarks/batch.py --orders 40 --json      # quicker

Every engine plans the same orders (the first of the bundled missions/li2022-urban/orders.csv,
horizontal clearance 5 m), taking turns on --rounds slices of them so that changes in a shared
machine's load hit every engine alike, from scratch into its own temp DIR (resume off), so each figure is the full
pipeline of `plan` per order: zones planner, mission, playback check and the six files.
Figures:
  orders_per_s[engine]      planned orders / wall time of run_batch (Dask: cluster already up)
  scaling_efficiency        pool-2 orders/s / (2 x pool-1 orders/s)
  dask_overhead_per_order_s (Dask wall - pool-2 wall) / orders: what the Dask path adds per order
                            over the local pool with the same number of workers
  dask_cluster_start_s      LocalCluster + Client start-up, workers ready (not in the orders/s)
  chunks[engine]            tasks sent (summed over the rounds)
  worker_s_per_order        mean per-order wall time on a worker, per engine
  worker_cpu_s_per_order    mean per-order CPU time of the worker process, per engine: the cost
                            of an order whatever else the machine runs (wall figures on a shared
                            machine measure the CPU share the batch got as much as the engine)
  scene_load_s, scene_bytes, job_bytes
                            what sharing the scene saves: loading the base scenario (buildings,
                            frame, validation) and the pickled sizes of the scene (sent once per
                            worker) and of one order job (sent per order)
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path
from _machine import machine_info  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundplanner.batch import BatchOptions, dask_client, read_orders, run_batch  # noqa: E402
from groundplanner.batch.orders import OrderSet  # noqa: E402
from groundplanner.scenario import load_mission  # noqa: E402


def _machine() -> dict:
    return machine_info()


def _run(orders, options, out: Path, **kw) -> dict:
    t0 = time.perf_counter()
    res = run_batch(orders, out, options, resume=False, **kw)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "orders": res.counts["planned_now"], "chunks": res.info["chunks"],
            "statuses": {k: v for k, v in res.counts.items() if k not in ("orders", "resumed", "planned_now")},
            "worker_s": sum(r["wall_s"] or 0.0 for r in res.rows), "worker_cpu_s": res.info["worker_cpu_s"]}


def _add(total: dict, part: dict) -> None:
    for k in ("wall_s", "orders", "chunks", "worker_s", "worker_cpu_s"):
        total[k] = total.get(k, 0) + part[k]
    st = total.setdefault("statuses", {})
    for k, v in part["statuses"].items():
        st[k] = st.get(k, 0) + v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--orders", type=int, default=200)
    ap.add_argument("--clearance", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=4, help="engines take turns on this many slices of the orders")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)

    t0 = time.perf_counter()
    base = load_mission("li2022-urban")
    scene_load_s = time.perf_counter() - t0
    table = ROOT / "missions" / "li2022-urban" / "orders.csv"
    full = read_orders([table], base)
    orders = OrderSet(full.jobs[:a.orders], full.scenes)
    options = BatchOptions(clearance_m=a.clearance)
    runs: dict[str, dict] = {"pool-1": {}, "pool-2": {}, "dask-local-2": {}}
    load_start = list(os.getloadavg())
    # The engines take turns on slices of the orders (rounds), so a change in the load of a shared
    # machine hits all three alike instead of whichever happened to run then.
    k = max(1, min(a.rounds, len(orders.jobs)))
    cuts = [round(i * len(orders.jobs) / k) for i in range(k + 1)]
    slices = [OrderSet(orders.jobs[cuts[i]:cuts[i + 1]], orders.scenes) for i in range(k)]
    with tempfile.TemporaryDirectory(prefix="gp-bench-batch-") as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        with dask_client(local_workers=2) as client:
            start_s = time.perf_counter() - t0
            for i, part in enumerate(slices):
                _add(runs["pool-1"], _run(part, options, root / f"pool1-{i}", engine="pool", workers=1))
                _add(runs["pool-2"], _run(part, options, root / f"pool2-{i}", engine="pool", workers=2))
                _add(runs["dask-local-2"], _run(part, options, root / f"dask2-{i}", engine="dask", client=client,
                                                workers=2))
    for v in runs.values():
        v["orders_per_s"] = v["orders"] / v["wall_s"]
    n = len(orders.jobs)
    out = {
        "benchmark": "batch",
        "mission": "li2022-urban",
        "orders": n,
        "clearance_m": a.clearance,
        "orders_per_s": {k: v["orders_per_s"] for k, v in runs.items()},
        "wall_s": {k: v["wall_s"] for k, v in runs.items()},
        "chunks": {k: v["chunks"] for k, v in runs.items()},
        "scaling_efficiency": runs["pool-2"]["orders_per_s"] / (2 * runs["pool-1"]["orders_per_s"]),
        "dask_overhead_per_order_s": (runs["dask-local-2"]["wall_s"] - runs["pool-2"]["wall_s"]) / n,
        "dask_cluster_start_s": start_s,
        "rounds": k,
        "worker_s_per_order": {k: v["worker_s"] / max(1, v["orders"]) for k, v in runs.items()},
        "worker_cpu_s_per_order": {k: v["worker_cpu_s"] / max(1, v["orders"]) for k, v in runs.items()},
        "scene_load_s": scene_load_s,
        "scene_bytes": len(pickle.dumps(orders.scenes)),
        "job_bytes": len(pickle.dumps(orders.jobs[0])),
        "statuses": {k: v["statuses"] for k, v in runs.items()},
        "same_statuses_all_engines": len({json.dumps(v["statuses"], sort_keys=True) for v in runs.values()}) == 1,
        "machine": {**_machine(), "loadavg_at_start": load_start},
    }
    if a.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
