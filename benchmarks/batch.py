"""Batch throughput: orders per second on li2022-urban with 1 and 2 local workers and a 2-worker
Dask LocalCluster, side by side in one run.

    python benchmarks/batch.py --json                  # 200 orders (the first of orders.csv)
    python benchmarks/batch.py --orders 40 --json      # quicker

Every engine plans the same orders (the bundled missions/li2022-urban/orders.csv, horizontal
clearance 5 m) from scratch into its own temp DIR (resume off), so each figure is the full
pipeline of `plan` per order: zones planner, mission, playback check and the six files.
Figures:
  orders_per_s[engine]      planned orders / wall time of run_batch (Dask: cluster already up)
  scaling_efficiency        pool-2 orders/s / (2 x pool-1 orders/s)
  dask_overhead_per_order_s (Dask wall - pool-2 wall) / orders: what the Dask path adds per order
                            over the local pool with the same number of workers
  dask_cluster_start_s      LocalCluster + Client start-up (not in the orders/s)
  worker_s_per_order        mean per-order wall time on a worker (pool-1 run)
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
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundplanner.batch import BatchOptions, dask_client, read_orders, run_batch  # noqa: E402
from groundplanner.batch.orders import OrderSet  # noqa: E402
from groundplanner.scenario import load_mission  # noqa: E402


def _machine() -> dict:
    info = {"python": platform.python_version(), "platform": platform.platform(),
            "cpus": os.cpu_count(), "affinity_cpus": len(os.sched_getaffinity(0))}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        info["loadavg_1_5_15"] = list(os.getloadavg())
    except OSError:
        pass
    return info


def _run(orders, options, root: Path, name: str, **kw) -> dict:
    t0 = time.perf_counter()
    res = run_batch(orders, root / name, options, resume=False, **kw)
    wall = time.perf_counter() - t0
    n = res.counts["planned_now"]
    return {"wall_s": wall, "orders": n, "orders_per_s": n / wall, "chunks": res.info["chunks"],
            "statuses": {k: v for k, v in res.counts.items() if k not in ("orders", "resumed", "planned_now")},
            "worker_s_per_order": sum(r["wall_s"] or 0.0 for r in res.rows) / max(1, n)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--orders", type=int, default=200)
    ap.add_argument("--clearance", type=float, default=5.0)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)

    t0 = time.perf_counter()
    base = load_mission("li2022-urban")
    scene_load_s = time.perf_counter() - t0
    table = ROOT / "missions" / "li2022-urban" / "orders.csv"
    full = read_orders([table], base)
    orders = OrderSet(full.jobs[:a.orders], full.scenes)
    options = BatchOptions(clearance_m=a.clearance)
    runs: dict[str, dict] = {}
    load_start = list(os.getloadavg())
    with tempfile.TemporaryDirectory(prefix="gp-bench-batch-") as tmp:
        root = Path(tmp)
        runs["pool-1"] = _run(orders, options, root, "pool1", engine="pool", workers=1)
        runs["pool-2"] = _run(orders, options, root, "pool2", engine="pool", workers=2)
        t0 = time.perf_counter()
        with dask_client(local_workers=2) as client:
            client.wait_for_workers(2, timeout=60)
            start_s = time.perf_counter() - t0
            runs["dask-local-2"] = _run(orders, options, root, "dask2", engine="dask", client=client, workers=2)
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
        "worker_s_per_order": runs["pool-1"]["worker_s_per_order"],
        "scene_load_s": scene_load_s,
        "scene_bytes": len(pickle.dumps(orders.scenes)),
        "job_bytes": len(pickle.dumps(orders.jobs[0])),
        "statuses": runs["pool-1"]["statuses"],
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
