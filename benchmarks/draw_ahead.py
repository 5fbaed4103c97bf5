"""plan.png drawn ahead (issue 16, groundplanner/drawahead.py): where `plan`'s CPU runs, per
process, side by side with another source tree. One JSON object.

    python benchmarks/draw_ahead.py --ref /tmp/base-tree [--cases default,corridor_N1000] [--repeat 5] --json

Each run is a fresh process running ``groundplanner plan ...`` (the CLI, in that process, every
file written) and reporting its own CPU seconds (``command_cpu_s``: RUSAGE_SELF, the command's
critical path: everything but the picture when it is drawn ahead) and its children's
(``children_cpu_s``: the drawing process), the wall time and, where the tree draws ahead, how long
the command waited for the pictures (``waited_for_picture_s``, plan.png and terrain.png summed)
and whether the child's pictures were used. On an idle 2-core machine the wall is about ``command_cpu_s`` + the wait + interpreter
start-up; on a loaded one the two processes share what the machine gives, so read the CPU split
(it does not depend on the load) beside the wall. Medians over --repeat runs, the trees taking
turns run for run.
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
CASES = {
    "default": [],
    "corridor_N1000": ["--mission", "wu2025-corridor", "--planner", "corridor", "--slots", "1000"],
    "wu2025-corridor": ["--mission", "wu2025-corridor"],
    "terrain-sloped-city": ["--mission", "terrain-sloped-city"],
}

_ONE = r"""
import json, resource, sys, time
t0 = time.perf_counter()
sys.path.insert(0, sys.argv[1])
import groundplanner.cli as cli
info = {}
try:
    import groundplanner.drawahead as da
except ImportError:
    da = None
if da is not None:
    take = da.PictureAhead.take
    def timed_take(self, *a, **k):
        w = time.perf_counter()
        png = take(self, *a, **k)
        info["waited_for_picture_s"] = info.get("waited_for_picture_s", 0.0) + time.perf_counter() - w
        info["picture_from_child"] = info.get("picture_from_child", True) and png is not None
        return png
    da.PictureAhead.take = timed_take
sys.argv = ["groundplanner", "-q", "plan", *sys.argv[2:]]
try:
    cli.main()
except SystemExit as e:
    info["exit_code"] = e.code
info["wall_s"] = time.perf_counter() - t0
me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
info["command_cpu_s"] = me.ru_utime + me.ru_stime
info["children_cpu_s"] = kids.ru_utime + kids.ru_stime
sys.stderr.write("\nDRAW_AHEAD " + json.dumps(info) + "\n")
"""


def one(tree: Path, args: list[str], timeout_s: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(tree))
        p = subprocess.run([sys.executable, "-c", _ONE, str(tree), *args, "--out", str(Path(tmp) / "out")],
                           cwd=tree, env=env, capture_output=True, text=True, timeout=timeout_s)
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("DRAW_AHEAD ")]
    if not lines:
        return {"error": p.stderr[-400:]}
    return json.loads(lines[-1][len("DRAW_AHEAD "):])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", type=Path, required=True, help="another commit's source tree")
    ap.add_argument("--cases", default="default,corridor_N1000")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--json", action="store_true", help="print one JSON object (the only format)")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _machine import machine_info

    trees = [("ref", a.ref.resolve()), ("this tree", ROOT)]
    out: dict = {"machine_before": machine_info(), "ref": str(a.ref.resolve()), "cases": {}}
    for case in a.cases.split(","):
        runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
        for _ in range(a.repeat):
            for name, tree in trees:
                runs[name].append(one(tree, CASES[case], a.timeout))
        res = {}
        for name, rs in runs.items():
            ok = [r for r in rs if "error" not in r]
            med = {k: statistics.median(r[k] for r in ok) for k in ("wall_s", "command_cpu_s", "children_cpu_s")
                   if ok}
            if ok and all("waited_for_picture_s" in r for r in ok):
                med["waited_for_picture_s"] = statistics.median(r["waited_for_picture_s"] for r in ok)
                med["picture_from_child"] = all(r["picture_from_child"] for r in ok)
            res[name] = {"median": med, "runs": rs}
        out["cases"][case] = res
    out["machine_after"] = machine_info()
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
