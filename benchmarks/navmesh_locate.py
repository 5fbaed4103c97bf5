"""Point location on one navmesh (``NavMesh.triangles_at``), side by side with a reference tree
(issue 16): CPU per call, the cost of a mesh's first calls, the index's size, the answers.

    python benchmarks/navmesh_locate.py --ref /tmp/base-tree [--n 10000] [--points 400] [--repeats 3] [--json]

Each tree runs in a fresh process per repeat (PYTHONPATH = that tree), the trees alternating; a
process builds the mesh of the lowest zone of ``synthetic_city(n, seed=0)`` (buildings above 4 m
grown by 5 m, mitred joins, the whole area: ``benchmarks/navmesh_search.py``'s mesh) and times
(``time.process_time``) on it:
  first_search_ms   the first two calls on the fresh mesh (one search's start and goal)
  third_call_ms     the third call (a tree with a lazily built index builds it there)
  per_call_us       the mean of a call over ``points`` points once the mesh is warm: random
                    points of the area, mesh vertices, side midpoints (each a few triangles)
  index_bytes_per_triangle  the index's bytes (``NavMesh.index_nbytes``; 0 without one)
Reported: the least of each over the repeats per tree, and whether the answers are the same, or
on how many points they differ (a change of the containment tolerance shows there).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_info  # noqa: E402

WORKER = r"""
import json, sys, time
import numpy as np
from groundplanner.planners.zones.geometry import buffer_footprint
from groundplanner.planners.zones.navmesh import NavMesh
from groundplanner.planners.zones.synthetic import synthetic_city
n, npts = int(sys.argv[1]), int(sys.argv[2])
side = int(np.ceil(np.sqrt(n))) * 50.0
s0, g0 = np.array((1.0, 1.0)), np.array((side - 1.0, side - 1.0))
polys, hts, area = synthetic_city(n, seed=0, keep_free=[s0, g0])
mesh = NavMesh([buffer_footprint(f, 5.0, offset="mitre") for f in polys[hts > 4.0]], area)
rng = np.random.default_rng(2)
k = npts // 3
pts = np.vstack([rng.uniform(0, side, (npts - 2 * k, 2)), mesh.V[rng.integers(0, len(mesh.V), k)],
                 mesh.V[mesh.tri[rng.integers(0, mesh.nt, k)]][:, :2].mean(axis=1)])
t = time.process_time()
mesh.triangles_at(tuple(s0)); mesh.triangles_at(tuple(g0))
first = time.process_time() - t
t = time.process_time()
mesh.triangles_at(tuple(pts[0]))
third = time.process_time() - t
t = time.process_time()
got = [mesh.triangles_at(tuple(p)) for p in pts]
per = (time.process_time() - t) / len(pts)
print(json.dumps({"triangles": mesh.nt, "first_search_ms": first * 1e3, "third_call_ms": third * 1e3,
                  "per_call_us": per * 1e6,
                  "index_bytes_per_triangle": getattr(mesh, "index_nbytes", 0) / mesh.nt,
                  "answers": got}))
"""


def run(tree: Path, n: int, npts: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, "-c", WORKER, str(n), str(npts)], cwd=tree, env=env,
                       capture_output=True, text=True, timeout=1800)
    if p.returncode != 0:
        raise SystemExit(f"The worker failed in {tree}: {p.stderr[-300:]}")
    return json.loads(p.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", required=True, help="the reference tree")
    ap.add_argument("--n", type=int, default=10000, help="buildings of the synthetic city")
    ap.add_argument("--points", type=int, default=400, help="points located on the warm mesh")
    ap.add_argument("--repeats", type=int, default=3, help="processes per tree (the least is kept)")
    ap.add_argument("--json", action="store_true", help="print one JSON object (default: a summary)")
    a = ap.parse_args()
    trees = {"ref": Path(a.ref).resolve(), "this": ROOT}
    runs: dict = {k: [] for k in trees}
    for _ in range(a.repeats):
        for k, tree in trees.items():
            runs[k].append(run(tree, a.n, a.points))
    keys = ("first_search_ms", "third_call_ms", "per_call_us")
    out = {"machine": machine_info(), "n": a.n, "points": a.points, "repeats": a.repeats,
           "triangles": runs["this"][0]["triangles"]}
    for k in trees:
        out[k] = {m: round(min(r[m] for r in runs[k]), 3) for m in keys}
        out[k]["index_bytes_per_triangle"] = round(runs[k][0]["index_bytes_per_triangle"], 2)
    out["per_call_ratio"] = round(out["ref"]["per_call_us"] / out["this"]["per_call_us"], 1)
    ra, tb = runs["ref"][0]["answers"], runs["this"][0]["answers"]
    out["answers_same"] = ra == tb
    out["answers_differ_on"] = sum(x != y for x, y in zip(ra, tb))
    out["answers_sha1"] = {k: hashlib.sha1(json.dumps(runs[k][0]["answers"]).encode()).hexdigest()[:12]
                           for k in trees}
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        for k in trees:
            print(k, out[k])
        print("per call ratio", out["per_call_ratio"], "answers same", out["answers_same"],
              "differ on", out["answers_differ_on"])


if __name__ == "__main__":
    main()
