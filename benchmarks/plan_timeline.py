"""The critical path of one `plan` command across its processes (issue 16): the parent's CPU at
each stage and the work of the drawing and writing children, side by side with another tree.

    python benchmarks/plan_timeline.py [--mission wu2025-corridor --slots 1000] [--ref DIR] [--repeat 4] --json

Every run is a fresh process (PYTHONPATH = the tree) that runs `groundplanner -q plan ...`
through ``cli.main`` with the draw-ahead children, the trees taking turns. Figures per run (CPU
seconds, ``time.process_time``, of the process named; no profiler):
  pre_planner_s        the parent from interpreter start to plan_scenario (imports, the scenario)
  planner_s            the planner (to the writing child's fork, right after the route exists)
  mission_s, check_s   building the mission, the playback check
  after_check_s        the report, the files, waiting for the children, up to the exit handlers
  parent_s             the parent's whole CPU (getrusage at its last exit handler)
  children_s           the children's CPU (the drawing and the writing child, reaped)
  plot_s, route_rows_s the drawing child's plan.png after the route, the writing child's rows
  picture_wait_wall_s  wall seconds the parent waited for plan.png (0: it was there)
  planner_wall_s, after_planner_wall_s, wall_to_exit_s   wall seconds: the planner, from the
                       route to the exit handlers, and from the probe's start (after the
                       interpreter's ~0.05 s) to them: only meaningful on a quiet machine
After the planner three processes share two cores (the parent's mission + check + files, the
drawing, the writing child), so on a quiet machine the wall time after the planner is about the
larger of the parent's chain, the drawing child's and half of their sum; before it the parent is
alone. Medians are reported; CPU seconds hold under load better than wall seconds (not fully:
a busy machine's shared caches slow both trees alike).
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

# runs in the measured process (PYTHONPATH = the tree): marks on the parent's stages, the
# children's drawing and rows timed in the children themselves (they fork after the wrapping)
PROBE = r"""
import atexit, functools, os, resource, sys, time
T0 = time.perf_counter()
marks = {}
def mark(k):
    marks.setdefault(k, (time.perf_counter() - T0, time.process_time()))
mission, slots, out, child_log = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
try:   # what commands/plan.py does first where the tree has it, before the probe's imports
    from groundplanner._lazy import import_scipy_array_api
    import_scipy_array_api()
except ImportError:
    pass
import groundplanner.pipeline as p, groundplanner.mission as gm, groundplanner.playback as pb
import groundplanner.drawahead as da
from groundplanner.planners import get_planner
def wrap(obj, name, label):
    f = getattr(obj, name)
    @functools.wraps(f)
    def g(*a, **k):
        mark(label + " start")
        try:
            return f(*a, **k)
        finally:
            marks[label + " end"] = (time.perf_counter() - T0, time.process_time())
    setattr(obj, name, g)
wrap(p, "plan_scenario", "plan_scenario"); wrap(gm, "build_mission", "mission"); wrap(pb, "check", "check")
wrap(da.FilesAhead, "start", "files_fork"); wrap(da.PictureAhead, "take", "picture_take")
def child_wrap(obj, name, label):
    f = getattr(obj, name)
    @functools.wraps(f)
    def g(*a, **k):
        c = time.process_time()
        try:
            return f(*a, **k)
        finally:
            with open(child_log, "a") as fh:
                fh.write(json.dumps({label: time.process_time() - c}) + "\n")
    setattr(obj, name, g)
import json
planner = "corridor" if mission.startswith("wu2025") else "zones"
mod = get_planner(planner)
plot_mod = sys.modules[mod.plot.__module__]
child_wrap(plot_mod, "plot", "plot_s")
mod.plot = plot_mod.plot
child_wrap(p, "route_rows_text", "route_rows_s")
def done():
    mark("exit")
    s = resource.getrusage(resource.RUSAGE_SELF); c = resource.getrusage(resource.RUSAGE_CHILDREN)
    import groundplanner
    res = {"marks": marks, "parent_s": s.ru_utime + s.ru_stime, "children_s": c.ru_utime + c.ru_stime,
           "file": groundplanner.__file__}
    sys.__stderr__.write("PROBE=" + json.dumps(res) + "\n")
atexit.register(done)
args = ["-q", "plan", "--mission", mission, "--out", out] + (["--slots", slots] if slots != "-" else [])
from groundplanner.cli import main
try:
    main(args)
except SystemExit:
    pass
"""


def one_run(tree: Path, mission: str, slots: str, tmp: Path, k: int) -> dict:
    child_log = tmp / f"children-{k}.jsonl"
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    # (cwd: a folder of its own, since ``-c`` puts the working directory first on sys.path)
    r = subprocess.run([sys.executable, "-c", PROBE, mission, slots, str(tmp / f"out-{k}"), str(child_log)],
                       env=env, cwd=tmp, capture_output=True, text=True, timeout=600)
    line = [ln for ln in r.stderr.splitlines() if ln.startswith("PROBE=")]
    if not line:
        raise RuntimeError(f"run failed ({r.returncode}): {r.stderr[-500:]}")
    d = json.loads(line[-1][len("PROBE="):])
    if not d["file"].startswith(str(tree)):
        raise RuntimeError(f"the run imported {d['file']}, not the tree {tree}")
    m = {k2: tuple(v) for k2, v in d["marks"].items()}
    cpu = {k2: v[1] for k2, v in m.items()}
    kids = {}
    for ln in child_log.read_text().splitlines() if child_log.exists() else []:
        kids.update(json.loads(ln))
    out = {"pre_planner_s": cpu["plan_scenario start"],
           "planner_s": cpu.get("files_fork start", cpu["mission start"]) - cpu["plan_scenario start"],
           "mission_s": cpu["mission end"] - cpu["mission start"],
           "check_s": cpu["check end"] - cpu["check start"],
           "after_check_s": cpu["exit"] - cpu["check end"],
           "parent_s": d["parent_s"], "children_s": d["children_s"],
           "plot_s": kids.get("plot_s"), "route_rows_s": kids.get("route_rows_s"),
           "picture_wait_wall_s": (m["picture_take end"][0] - m["picture_take start"][0])
           if "picture_take end" in m else None,
           "planner_wall_s": m.get("files_fork start", m["mission start"])[0] - m["plan_scenario start"][0],
           "after_planner_wall_s": m["exit"][0] - m.get("files_fork start", m["mission start"])[0],
           "wall_to_exit_s": m["exit"][0]}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mission", default="wu2025-corridor")
    ap.add_argument("--slots", default="1000", help="corridor time slots ('-' for none)")
    ap.add_argument("--ref", type=Path, help="another source tree, run in turns with this one")
    ap.add_argument("--repeat", type=int, default=4)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    trees = [("this", ROOT)] + ([("ref", a.ref.resolve())] if a.ref else [])
    runs: dict[str, list[dict]] = {t: [] for t, _ in trees}
    with tempfile.TemporaryDirectory(prefix="gp-timeline-") as d:
        tmp = Path(d)
        k = 0
        for _ in range(a.repeat):
            for tag, tree in trees:
                runs[tag].append(one_run(tree, a.mission, a.slots, tmp, k))
                k += 1
    load = os.getloadavg()
    res = {"mission": a.mission, "slots": a.slots, "repeat": a.repeat, "loadavg_at_end": load, "trees": {}}
    for tag, tree in trees:
        rs = runs[tag]
        res["trees"][tag] = {"path": str(tree), "median": {key: statistics.median(r[key] for r in rs)
                                                           for key in rs[0] if all(r[key] is not None for r in rs)},
                             "runs": rs}
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        for tag in res["trees"]:
            print(tag, " ".join(f"{k2} {v:.3f}" for k2, v in res["trees"][tag]["median"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
