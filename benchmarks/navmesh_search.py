"""Polyanya searches on one cached mesh, as a batch worker runs them, side by side with a
reference tree (issues 16 + 20): CPU seconds of the searches alone, and their answers.

    python benchmarks/navmesh_search.py --ref /tmp/base-tree [--n 10000] [--pairs 8] [--repeats 3] [--json]

``--ref``: a checkout of the commit to compare with (``git archive <commit> | tar -x -C DIR``); the
other tree is this repository. Each tree runs in a fresh process per repeat (PYTHONPATH = that
tree), the trees alternating; a process builds the mesh of the lowest zone of
``synthetic_city(n, seed=0)`` (buildings above 4 m grown by 5 m with mitred joins, the whole
area, as ``benchmarks/zones_engine.py``'s zone case) and times (``time.process_time``, the mesh
build excluded) the searches of ``pairs`` start/goal pairs on it: the opposite corners and
random free points at least a third of the side apart (seed 1). Modes, each over all pairs:
  plain    ``shortest_path_navmesh(s, g, mesh)``
  bounded  with ``bound_m`` = 1.003 x the plain length (the zone loop's energy bound; the plain
           length comes from the plain mode, not timed twice)
  labels   recording the expanded nodes (``labels=``, the first search of a certified round
           offset)
Reported per mode: the least CPU over the repeats per tree, the ratio, and whether every answer
(length, vertex sequence, expansions, pushes; the recorded nodes for labels) is identical.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_info  # noqa: E402

WORKER = r"""
import hashlib, json, sys, time
import numpy as np, shapely
from groundplanner.planners.zones.geometry import buffer_footprint
from groundplanner.planners.zones.navmesh import NavMesh, shortest_path_navmesh
from groundplanner.planners.zones.synthetic import synthetic_city
n, npairs = int(sys.argv[1]), int(sys.argv[2])
side = int(np.ceil(np.sqrt(n))) * 50.0
s0, g0 = np.array((1.0, 1.0)), np.array((side - 1.0, side - 1.0))
polys, hts, area = synthetic_city(n, seed=0, keep_free=[s0, g0])
grown = [buffer_footprint(f, 5.0, offset="mitre") for f in polys[hts > 4.0]]
t = time.process_time()
mesh = NavMesh(grown, area)
mesh_s = time.process_time() - t
tree = shapely.STRtree(grown)
rng = np.random.default_rng(1)
pairs = [(tuple(s0), tuple(g0))]
while len(pairs) < npairs:
    p = rng.uniform(0, side, (2, 2))
    if np.hypot(*(p[0] - p[1])) < side / 3 or not all(area.contains(shapely.Point(q)) for q in p):
        continue
    if any(len(tree.query(shapely.Point(q), predicate="intersects")) for q in p):
        continue
    pairs.append((tuple(p[0]), tuple(p[1])))
out = {"triangles": mesh.nt, "mesh_cpu_s": mesh_s, "modes": {}}
plain = []
for mode in ("plain", "bounded", "labels"):
    cpu, answers, digest = 0.0, [], hashlib.sha256()
    for i, (s, g) in enumerate(pairs):
        kw = {}
        if mode == "bounded":
            kw["bound_m"] = None if plain[i] is None else 1.003 * plain[i]
        lab = {} if mode == "labels" else None
        t = time.process_time()
        p = shortest_path_navmesh(s, g, mesh, labels=lab, **kw)
        cpu += time.process_time() - t
        if mode == "plain":
            plain.append(None if p is None else p.length_m)
        if lab is not None:
            digest.update(np.ascontiguousarray(lab["nodes"]).tobytes())
        answers.append(None if p is None else [p.length_m, p.vertices.tolist(), p.stats["expansions"],
                                               p.stats["pushed"]])
    out["modes"][mode] = {"cpu_s": cpu, "answers": answers, "nodes_sha256": digest.hexdigest(),
                          "expansions": sum(a[2] for a in answers if a)}
print(json.dumps(out))
"""


def run(tree: Path, n: int, pairs: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, "-c", WORKER, str(n), str(pairs)], cwd=tree, env=env,
                       capture_output=True, text=True, timeout=3600)
    if p.returncode != 0:
        raise SystemExit(f"the worker failed in {tree}: {p.stderr[-400:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", required=True, type=Path, help="the reference tree")
    ap.add_argument("--n", type=int, default=10000, help="buildings of the synthetic city")
    ap.add_argument("--pairs", type=int, default=8, help="start/goal pairs searched on the mesh")
    ap.add_argument("--repeats", type=int, default=3, help="processes per tree (the least CPU is kept)")
    ap.add_argument("--json", action="store_true", help="print one JSON object (default: a summary)")
    args = ap.parse_args(argv)
    trees = {"ref": args.ref.resolve(), "this": ROOT}
    runs: dict[str, list] = {k: [] for k in trees}
    for r in range(args.repeats):
        order = list(trees.items()) if r % 2 == 0 else list(trees.items())[::-1]
        for name, tree in order:
            runs[name].append(run(tree, args.n, args.pairs))
    res = {"benchmark": "navmesh-search", "machine": machine_info(), "buildings": args.n,
           "pairs": args.pairs, "repeats": args.repeats, "triangles": runs["this"][0]["triangles"],
           "mesh_cpu_s": {k: round(min(x["mesh_cpu_s"] for x in v), 3) for k, v in runs.items()},
           "modes": {}}
    for mode in ("plain", "bounded", "labels"):
        ref, this = runs["ref"][0]["modes"][mode], runs["this"][0]["modes"][mode]
        same = all(x["modes"][mode]["answers"] == ref["answers"]
                   and x["modes"][mode]["nodes_sha256"] == ref["nodes_sha256"]
                   for v in runs.values() for x in v)
        cpu = {k: min(x["modes"][mode]["cpu_s"] for x in v) for k, v in runs.items()}
        res["modes"][mode] = {"ref_cpu_s": round(cpu["ref"], 3), "this_cpu_s": round(cpu["this"], 3),
                              "cpu_ratio": round(cpu["ref"] / cpu["this"], 2) if cpu["this"] else None,
                              "expansions": this["expansions"],
                              "us_per_expansion": {k: round(1e6 * c / max(1, this["expansions"]), 2)
                                                   for k, c in cpu.items()},
                              "identical": same}
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        for mode, c in res["modes"].items():
            print(f"{mode}: ref {c['ref_cpu_s']} s, this {c['this_cpu_s']} s CPU (x{c['cpu_ratio']}), "
                  f"identical: {c['identical']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
