"""Batch throughput: orders per second on li2022-urban with 1 and 2 local workers and a 2-worker
Dask LocalCluster, side by side in one run.

    python benchmarks/batch.py --json                  # 200 orders (the first of orders.csv)
    python benchmarks/batch.py --orders 40 --json      # quicker
    python benchmarks/batch.py --city 10000 --orders 100 --ref /tmp/base --json
                                                       # city mode (below), side by side with a tree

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

City mode (``--city N``): ``groundplanner batch`` as a user runs it (a fresh process, 2 workers,
default options, clearance 5 m) of the first --orders orders of the 1,000-order day over the
synthetic N-building city of benchmarks/end_to_end.py (city_orders(seed=2026): the orders of its
city_10000_batch_1000 case), from this tree and, with ``--ref DIR`` (``git archive <commit> | tar
-x -C DIR``), from DIR too, the trees taking turns (--repeat runs each). Figures per tree: CPU
seconds of the batch and its workers (pool start-up and the first meshes included) and per order,
the workers' own CPU per order (summary.json), wall, the peak PSS summed over the processes and
the peak RSS of one; and ``same_answers``: every order's status, verdict and flight height equal
in both trees, energies within 0.5 %, route vertices within 0.1 m (report.json), and the worst
differences found. ``cpu_s_1000_orders_linear`` = CPU per order x 1,000: an extrapolation (the
start-up and the meshes, paid once per worker, are counted 1,000 / --orders times over).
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


def _compare_batches(a: Path, b: Path) -> dict:
    """Order by order: status, verdict, height equal; energy within 0.5 %; route vertices (report.json)."""
    ra = {r["id"]: r for r in json.loads((a / "summary.json").read_text())["orders"]}
    rb = {r["id"]: r for r in json.loads((b / "summary.json").read_text())["orders"]}
    diffs: list[str] = []
    worst_e = worst_v = 0.0
    if ra.keys() != rb.keys():
        diffs.append("different order ids")
    for oid in sorted(ra.keys() & rb.keys()):
        x, y = ra[oid], rb[oid]
        for k in ("status", "verdict", "flight_height_m"):
            if x.get(k) != y.get(k):
                diffs.append(f"{oid} {k}: {x.get(k)!r} vs {y.get(k)!r}")
        if x.get("energy_j") is not None and y.get("energy_j") is not None:
            rel = abs(x["energy_j"] - y["energy_j"]) / max(abs(x["energy_j"]), 1e-9)
            worst_e = max(worst_e, rel)
            if rel > 0.005:
                diffs.append(f"{oid} energy {x['energy_j']} vs {y['energy_j']}")
        elif x.get("energy_j") != y.get("energy_j"):
            diffs.append(f"{oid} energy {x.get('energy_j')} vs {y.get('energy_j')}")
        pa, pb = a / oid / "report.json", b / oid / "report.json"
        if pa.is_file() != pb.is_file():
            diffs.append(f"{oid}: report.json in one batch only")
        elif pa.is_file():
            va, vb = json.loads(pa.read_text())["route"], json.loads(pb.read_text())["route"]
            if len(va) != len(vb):
                diffs.append(f"{oid}: {len(va)} vs {len(vb)} route vertices")
                continue
            for p, q in zip(va, vb):
                worst_v = max(worst_v, max(abs(p[c] - q[c]) for c in ("x_m", "y_m", "z_m")))
            if worst_v > 0.1:
                diffs.append(f"{oid}: route vertices {worst_v:.3f} m apart")
    return {"same_answers": not diffs, "orders_compared": len(ra.keys() & rb.keys()),
            "worst_energy_rel": worst_e, "worst_route_vertex_m": worst_v, "differences": diffs[:20]}


def city_main(a) -> int:
    """City mode (module docstring)."""
    import shutil
    import statistics

    import end_to_end as e2e

    trees = [("this", ROOT)] + ([("ref", a.ref.resolve())] if a.ref is not None else [])
    for _, t in trees:
        if not (t / "groundplanner" / "__init__.py").is_file():
            raise SystemExit(f"no groundplanner package in {t}")
    env_of = {name: {**os.environ, "PYTHONPATH": str(t), "MPLBACKEND": "Agg"} for name, t in trees}
    load_start = list(os.getloadavg())
    runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
    with tempfile.TemporaryDirectory(prefix="gp-bench-batch-city-") as tmp:
        root = Path(tmp)
        order = e2e.write_city(root, a.city)
        day = e2e.city_orders(order, 1000)
        lines = day.read_text().splitlines()
        table = root / f"orders-first-{a.orders}.csv"
        table.write_text("\n".join(lines[:a.orders + 1]) + "\n")
        kept: dict[str, Path] = {}
        for i in range(a.repeat):
            for name, _ in (trees if i % 2 == 0 else trees[::-1]):   # the trees take turns
                out = root / f"b-{name}-{i}"
                cmd = [sys.executable, "-m", "groundplanner", "batch", str(table), "--base-order", str(order),
                       "--clearance", str(a.clearance), "--out", str(out), "--workers", "2", "--no-progress"]
                print(f"batch.py: city {a.city}, {a.orders} orders, tree {name}, run {i + 1}/{a.repeat}",
                      file=sys.stderr, flush=True)
                r = e2e.run_measured(cmd, cwd=root, timeout_s=a.timeout, env=env_of[name])
                fig = e2e.batch_figures(out, a.orders, r["wall_s"])
                runs[name].append({**r, **fig})
                if name in kept:
                    shutil.rmtree(kept[name], ignore_errors=True)
                kept[name] = out
        comparison = _compare_batches(kept["ref"], kept["this"]) if "ref" in kept else None
    res: dict = {}
    for name, rs in runs.items():
        cpu = statistics.median(r["cpu_s"] for r in rs)
        res[name] = {
            "cpu_s": cpu, "runs_cpu_s": [r["cpu_s"] for r in rs], "cpu_s_per_order": cpu / a.orders,
            "worker_cpu_s_per_order": statistics.median((r.get("worker_cpu_s") or 0.0) / a.orders for r in rs),
            "cpu_s_1000_orders_linear": cpu / a.orders * 1000,
            "wall_s": statistics.median(r["wall_s"] for r in rs), "runs_wall_s": [r["wall_s"] for r in rs],
            "peak_pss_sum_mb": max(r["peak_pss_sum_mb"] for r in rs), "peak_rss_mb": max(r["peak_rss_mb"] for r in rs),
            "statuses": rs[-1].get("statuses"), "every_order_has_a_row_and_verdict":
                all(r.get("every_order_has_a_row_and_verdict") for r in rs),
            "exit_codes": sorted({r["exit_code"] for r in rs}),
        }
    out = {"benchmark": "batch-city", "city_buildings": a.city, "orders": a.orders, "clearance_m": a.clearance,
           "generator": "benchmarks/end_to_end.py city_orders(seed=2026), the first orders", "workers": 2,
           "repeat": a.repeat, "trees": {name: str(t) for name, t in trees}, **res,
           **({"cpu_ratio_ref_over_this": res["ref"]["cpu_s"] / res["this"]["cpu_s"], "comparison": comparison}
              if comparison is not None else {}),
           "machine": {**_machine(), "loadavg_at_start": load_start}}
    print(json.dumps(out) if a.json else json.dumps(out, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--city", type=int, help="city mode: the batch over the synthetic city of this many buildings")
    ap.add_argument("--ref", type=Path, help="city mode: another source tree, run in turns with this one")
    ap.add_argument("--repeat", type=int, default=1, help="city mode: runs per tree")
    ap.add_argument("--timeout", type=float, default=3600.0, help="city mode: seconds per batch")
    ap.add_argument("--orders", type=int, default=200)
    ap.add_argument("--clearance", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=4, help="engines take turns on this many slices of the orders")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    if a.city is not None:
        return city_main(a)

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
