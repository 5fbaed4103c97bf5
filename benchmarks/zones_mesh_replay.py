"""The round-offset plan's mesh builds alone, side by side with a reference tree (issue 20).

    python benchmarks/zones_mesh_replay.py --ref /tmp/base-tree [--n 10000] [--repeat 3] [--json]

The whole plan's CPU on the shared machine varies more from run to run than its meshes cost, so
the meshes are timed apart: one in-process ``zones.plan(offset="round")`` of this tree (zones on
one process, on the city of ``benchmarks/end_to_end.py``'s ``write_city``) records the inputs of
every ``navmesh.NavMesh`` it builds (obstacles, region, and which ``MeshTiles`` store - made
afresh at replay - serves it), then each tree builds the same meshes again in a fresh process,
the trees alternated ``--repeat`` times. Reported per tree: CPU seconds (``time.process_time``)
of the meshes made of kept tiles (the lower scenes) and of the plain ones (the upper corridors),
median and runs; and whether every mesh is the same in both trees (a SHA-1 of its vertices,
triangles, neighbours, corners and the lists the search reads).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_info  # noqa: E402

RECORD = r"""
import os, pickle, sys
os.environ["GROUNDPLANNER_ZONE_PROCESSES"] = "1"
from groundplanner.scenario.order import load_order
from groundplanner.planners import zones
from groundplanner.planners.zones import navmesh
rec, stores = [], {}
tiles_init, mesh_init = navmesh.MeshTiles.__init__, navmesh.NavMesh.__init__
def t_init(self, area, n_obstacles, **kw):
    stores[id(self)] = len(stores)
    rec.append(("tiles", stores[id(self)], area, n_obstacles, kw))
    tiles_init(self, area, n_obstacles, **kw)
def m_init(self, polygons, area, *, tiles=None):
    rec.append(("mesh", None if tiles is None else stores[id(tiles)], list(polygons), area))
    mesh_init(self, polygons, area, tiles=tiles)
navmesh.MeshTiles.__init__, navmesh.NavMesh.__init__ = t_init, m_init
zones.plan(load_order(sys.argv[1]), offset="round")
with open(sys.argv[2], "wb") as f:
    pickle.dump(rec, f)
"""

REPLAY = r"""
import hashlib, json, pickle, sys, time
import numpy as np
from groundplanner.planners.zones import navmesh
with open(sys.argv[1], "rb") as f:
    rec = pickle.load(f)
stores, digests, cpu = {}, [], {"tiled_s": 0.0, "plain_s": 0.0}
for e in rec:
    if e[0] == "tiles":
        stores[e[1]] = navmesh.MeshTiles(e[2], e[3], **e[4])
        continue
    t = time.process_time()
    m = navmesh.NavMesh(e[2], e[3], tiles=None if e[1] is None else stores[e[1]])
    cpu["plain_s" if e[1] is None else "tiled_s"] += time.process_time() - t
    h = hashlib.sha1()
    for a in (m.V, m.tri, m.nb, m.nk, m.corner, m.X, m.Y, m.tv):
        h.update(np.ascontiguousarray(np.asarray(a)).tobytes())
    digests.append(h.hexdigest())
print(json.dumps({**{k: round(v, 3) for k, v in cpu.items()}, "digests": digests}))
"""


def _run(tree: Path, args: list[str]) -> str:
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, text=True, timeout=3600)
    if p.returncode != 0:
        raise SystemExit(f"{tree}: {args[:2]} failed: {p.stderr[-400:]}")
    return p.stdout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", required=True, type=Path, help="the reference tree")
    ap.add_argument("--n", type=int, default=10000, help="buildings of the synthetic city")
    ap.add_argument("--repeat", type=int, default=3, help="replays per tree (alternated)")
    ap.add_argument("--json", action="store_true", help="print one JSON object (default: a summary)")
    args = ap.parse_args(argv)
    trees = {"ref": args.ref.resolve(), "this": ROOT}
    res = {"benchmark": "zones-mesh-replay", "machine": machine_info(), "buildings": args.n,
           "runs": {k: [] for k in trees}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        from end_to_end import write_city

        order = write_city(tmp, args.n)
        recorded = tmp / "meshes.pkl"
        (tmp / "record.py").write_text(RECORD)
        (tmp / "replay.py").write_text(REPLAY)
        _run(ROOT, [str(tmp / "record.py"), str(order), str(recorded)])
        digests = {}
        for _ in range(args.repeat):
            for name, tree in trees.items():
                out = json.loads(_run(tree, [str(tmp / "replay.py"), str(recorded)]).strip().splitlines()[-1])
                digests[name] = out.pop("digests")
                res["runs"][name].append(out)
    res["meshes"] = len(digests["this"])
    res["same_meshes"] = digests["ref"] == digests["this"]
    for name in trees:
        for k in ("tiled_s", "plain_s"):
            res.setdefault("median", {}).setdefault(name, {})[k] = statistics.median(r[k] for r in res["runs"][name])
    m = res["median"]
    res["ratio_median"] = {k: round(m["ref"][k] / m["this"][k], 3) if m["this"][k] else None
                           for k in ("tiled_s", "plain_s")}
    res["machine_after"] = machine_info()
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(f"{res['meshes']} meshes, the same in both trees: {res['same_meshes']}")
        for k in ("tiled_s", "plain_s"):
            print(f"{k}: ref {m['ref'][k]:.2f} s, this {m['this'][k]:.2f} s CPU (median), "
                  f"{res['ratio_median'][k]}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
