"""Benchmark of the corridor planner (issue 5): python benchmarks/corridor.py [--json] [--quick]

Figures, measured side by side in one run on the bundled wu2025-corridor mission:
  qcp[N]        problem (35) for N = 100, 1000, 10000 slots per segment on the mission's corridor
                (its M blocks, the Algorithm 1 segment times at 350 s), three ways:
                  ours      solve_screened: direct assembly + multi-resolution active set on
                            Clarabel, verified against every constraint (the planner's default)
                  direct    the full problem assembled directly for Clarabel (solve_direct)
                  cvxpy     the cvxpy reference formulation solved by Clarabel (solve_cvxpy)
                wall seconds including model assembly (best of --repeat for N <= 1000, one run
                at 10000), energies and the relative energy difference to cvxpy/direct.
                The targets (M = 6): N=100 <= 0.05 s, N=1000 <= 0.5 s, N=10000 <= 6 s, and at most
                12x per 10x N; our instance has M = 7 (17 % more slots than the paper's M = 6).
  plan          the planner end to end at 350 s, N = 100: energy, segment times, peak speed and
                acceleration, Algorithm 2 minimum time and its energy, energy-optimal time, the
                lower bound and the constant-speed baseline (the paper's yellow line).
  figure14      energy (kJ) at 300..400 s for payloads 0, 5, 10 N, and the constant-speed line.
  cities        issue 13: synthetic 2,000- and 10,000-building cities (--quick: 2,000 only),
                wu2025-multirotor, 5 m clearances, mission time 1,200 s, N = 20: the whole
                `plan` pipeline (plan, mission, playback check) with --fill-time pad (default)
                and paper side by side: times, minimum and energy-optimal time, energy, flown
                length against A* and the straight line, peak climb / descent, planner against
                playback (energy, time), items, DO_CHANGE_SPEED count and slowest command.
  astar         issue 16: the A* of the corridor planner on the bundled missions' voxel grids (as
                `plan --planner corridor` builds them), the reference (numpy per expansion,
                astar_reference) and ours (astar) alternately, median of --repeat: same cells?
  command       issue 16: the whole `groundplanner plan --mission wu2025-corridor --planner corridor
                --slots N` (all files written, subprocess wall time) at N = 100, 1000, 10000 for
                  base        the branch's base commit (git merge-base HEAD main; one run, N <= 1000 -
                              N = 10000 did not finish in 15 minutes there)
                  branch      this tree as committed (N <= 1000: simplify._reduce is quadratic)
                  hooked      this tree with mission.reduce_fast in place of simplify._reduce
                and whether mission.waypoints, mission.plan and the route are identical to base's.
  machine       CPU, cores, versions.
Progress lines go to stderr for the slow solves. --only astar,command runs just those sections.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from _machine import machine_info  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundplanner.planners import corridor as cor  # noqa: E402
from groundplanner.planners.corridor.qcp import (CorridorQCP, solve_cvxpy, solve_direct,  # noqa: E402
                                                 solve_screened)
from groundplanner.scenario import load_mission  # noqa: E402

PAPER = {"energy_350_kj": 103.29, "segment_times_s": [71, 77, 47, 54, 45, 56],
         "min_time_s": 210.0, "energy_min_time_kj": 81.96,
         "qcp_s": {100: 0.12, 1000: 3.48, 10000: 74.27}, "segments": 6,
         "machine": "Intel i9 3.1 GHz, 16 GB, Gurobi 12.0.0"}
TARGET_S = {100: 0.05, 1000: 0.5, 10000: 6.0}


def _machine() -> dict:
    import clarabel
    import cvxpy

    return machine_info(clarabel=clarabel.__version__, cvxpy=cvxpy.__version__, numpy=np.__version__)


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _time(fn, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def city_scenario(n: int, seed: int = 1, mission_time_s: float = 1200.0):
    """A synthetic district of n buildings (groundplanner.planners.zones.synthetic), pads in two
    opposite corners, wu2025-multirotor (climb 3, descent 2 m/s), 5 m clearances."""
    import dataclasses

    from groundplanner.planners.zones.synthetic import synthetic_city
    from groundplanner.scenario.model import Building, Pad
    from groundplanner.vehicles import load_vehicle

    side = int(np.ceil(np.sqrt(n))) * 50.0
    s, g = (30.0, 30.0), (side - 50.0, side - 90.0)
    polys, hts, area = synthetic_city(n, seed=seed, keep_free=[s, g])
    base = load_mission("li2022-urban")
    b = tuple(Building(id=str(k), footprint=p, height_m=float(h), index=k)
              for k, (p, h) in enumerate(zip(polys, hts)))
    sc = dataclasses.replace(base, name=f"city-{n}", buildings=b, flight_area=area)
    return sc.with_order(pickup=Pad(*s), dropoff=Pad(*g), vehicle=load_vehicle("wu2025-multirotor"),
                         clearance_h_m=5.0, clearance_v_m=5.0, mission_time_s=mission_time_s,
                         planner="corridor")


def bench_city(n: int, fill: str, slots: int = 20) -> dict:
    from groundplanner.pipeline import plan_scenario

    sc = city_scenario(n)
    t0 = time.perf_counter()
    res = plan_scenario(sc, planner="corridor", planner_options={"slots": slots, "fill_time": fill})
    wall = time.perf_counter() - t0
    r, ex = res.route, res.route.extras
    pvp = res.report.get("playback_vs_planner") or {}
    cmd = [it.param2 for it in res.mission.items if it.command == 178]
    P = r.points_m
    return {"buildings": len(sc.buildings), "fill_time": fill, "mission_time_s": sc.order.mission_time_s,
            "wall_s": wall, "timings_s": res.timings_s, "planner_timing_s": ex["timing_s"],
            "segments": ex["segments"], "slots": slots, "verdict": res.verdict,
            "min_feasible_time_s": ex["min_feasible_time_s"], "energy_optimal_time_s": ex.get("energy_optimal_time_s"),
            "flight_time_s": ex["flight_time_s"], "pad_wait_s": ex["fill_time"]["pad_wait_s"],
            "energy_kj": r.energy_j / 1000.0, "trajectory_length_m": ex["trajectory_length_m"],
            "astar_length_m": ex["astar_length_m"],
            "straight_line_m": float(np.linalg.norm(P[-1, :2] - P[0, :2])),
            "peak_climb_mps": ex["peak_climb_mps"], "peak_descent_mps": ex["peak_descent_mps"],
            "peak_speed_mps": ex["peak_speed_mps"], "peak_accel_mps2": ex["peak_accel_mps2"],
            "sca_converged": (ex.get("sca") or {}).get("converged"),
            "playback_energy_diff_pct": pvp.get("energy_diff_pct"),
            "playback_duration_diff_pct": pvp.get("duration_diff_pct"),
            "mission_items": len(res.mission.items), "change_speed_items": len(cmd),
            "slowest_change_speed_mps": min(cmd) if cmd else None}


def _grid_inputs(mission: str):
    """(grid, start cell, goal cell) as `plan --planner corridor` builds them for the mission."""
    from groundplanner.planners.corridor import planner as pl

    sc = load_mission(mission)
    start, end, _, _ = pl.leg_endpoints(sc)
    floor = float(min(pl.takeoff_height_m(sc.order), start[2], end[2]))
    air = pl.airspace_from_scenario(sc, extra_clearance_h_m=float(sc.vehicle.acceptance_radius_m), floor_m=floor)
    grid = pl.build_grid(air, pl.default_resolution_m(air))
    return grid, pl.free_pad_cell(grid, start), pl.free_pad_cell(grid, end)


def bench_astar(repeat: int) -> dict:
    from groundplanner.planners.corridor.astar import RESTRICT_ABOVE_CELLS, astar, astar_reference

    out = {}
    for mission in ("wu2025-corridor", "li2022-urban"):
        grid, a, b = _grid_inputs(mission)
        ts = {"reference": [], "ours": []}
        same = True
        for _ in range(repeat):
            for name, fn in (("reference", astar_reference), ("ours", astar)):
                t0 = time.perf_counter()
                cells = fn(grid, a, b)
                ts[name].append(time.perf_counter() - t0)
                if name == "reference":
                    ref = cells
                else:
                    same &= cells == ref
        med = {k: float(np.median(v)) for k, v in ts.items()}
        free = int((~grid.occupied).sum())
        out[mission] = {"grid_shape": list(grid.shape), "free_cells": free,
                        "restricted": free > RESTRICT_ABOVE_CELLS, "path_cells": len(ref),
                        "reference_median_s": med["reference"], "ours_median_s": med["ours"],
                        "speedup": med["reference"] / med["ours"], "runs": repeat, "same_cells": bool(same)}
        _say(f"[corridor bench] A* {mission}: {out[mission]}")
    return out


_HOOK = ("import sys; from groundplanner.mission import simplify; "
         "from groundplanner.mission.reduce_fast import reduce_fast; simplify._reduce = reduce_fast; "
         "from groundplanner.cli import main; sys.argv[0] = 'groundplanner'; main()")


def _run_plan(tree: Path, N: int, out: Path, hooked: bool, timeout_s: float) -> dict:
    import os
    import subprocess

    cmd = [sys.executable] + (["-c", _HOOK] if hooked else ["-m", "groundplanner"])
    cmd += ["plan", "--mission", "wu2025-corridor", "--planner", "corridor", "--slots", str(N), "--out", str(out)]
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout_s, cwd=str(out.parent))
    except subprocess.TimeoutExpired:
        return {"wall_s": None, "timed_out_after_s": timeout_s}
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "exit": r.returncode, "last_line": (r.stdout.strip().splitlines() or [""])[-1]}


def _same_outputs(a: Path, b: Path) -> dict:
    rep = [json.loads((d / "report.json").read_text()) for d in (a, b)]
    ra, rb = (np.array([[p["x_m"], p["y_m"], p["z_m"]] for p in r["route"]]) for r in rep)
    out = {f: (a / f).read_bytes() == (b / f).read_bytes() for f in ("mission.waypoints", "mission.plan")}
    out["energy_rel"] = abs(rep[0]["energy_j"] - rep[1]["energy_j"]) / rep[0]["energy_j"]
    out["verdicts"] = [rep[0].get("verdict"), rep[1].get("verdict")]
    out["route_vertices"] = [len(ra), len(rb)]
    if ra.shape == rb.shape:
        out["route_max_dev_m"] = float(np.abs(ra - rb).max())
    return out


def bench_command(repeat: int, Ns=(100, 1000, 10000)) -> dict:
    import subprocess
    import tempfile

    work = Path(tempfile.mkdtemp(prefix="gp-bench-cmd-"))
    base_ref = subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], capture_output=True,
                              text=True).stdout.strip()
    base = work / "base"
    base.mkdir()
    subprocess.run(f"git -C {ROOT} archive {base_ref} groundplanner | tar -x -C {base}", shell=True, check=True)
    res = {"base_commit": base_ref, "runs_branch": repeat}
    for N in Ns:
        row = {}
        if N <= 1000:
            _say(f"[corridor bench] plan N={N}: base ...")
            row["base"] = _run_plan(base, N, work / f"base-{N}", False, 900)
        for name, hooked in (("branch", False), ("hooked", True)):
            if N > 1000 and not hooked:
                # simplify._reduce is quadratic in the route's samples (7,000 at N = 1000, 70,000 here)
                row[name] = {"median_wall_s": None, "skipped": "simplify._reduce quadratic: hours"}
                continue
            runs = []
            for k in range(repeat if N <= 1000 else 1):
                _say(f"[corridor bench] plan N={N}: {name} run {k + 1} ...")
                runs.append(_run_plan(ROOT, N, work / f"{name}-{N}", hooked, 900))
            walls = [r["wall_s"] for r in runs if r["wall_s"] is not None]
            row[name] = {"median_wall_s": float(np.median(walls)) if walls else None, "runs": runs}
        if "base" in row and row["base"]["wall_s"]:
            for name in ("branch", "hooked"):
                if not row[name]["median_wall_s"]:
                    continue
                row[name]["speedup_vs_base"] = row["base"]["wall_s"] / row[name]["median_wall_s"]
                row[name]["same_as_base"] = _same_outputs(work / f"base-{N}", work / f"{name}-{N}")
        res[str(N)] = row
        _say(f"[corridor bench] plan N={N}: {json.dumps(row, default=str)}")
    res["targets_s"] = {"1000": 2.0, "10000": 10.0}
    return res


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quick", action="store_true", help="N = 100, 1000 only; no cvxpy at 1000")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default="", help="comma-separated sections: astar, command")
    ap.add_argument("--ns", default="100,1000,10000", help="command section: the N values")
    args = ap.parse_args(argv)
    if args.only:
        only = set(args.only.split(","))
        out = {"benchmark": "corridor"}
        if "astar" in only:
            out["astar"] = bench_astar(args.repeat)
        if "command" in only:
            out["command"] = bench_command(args.repeat, tuple(int(v) for v in args.ns.split(",")))
        out["machine"] = _machine()
        print(json.dumps(out, indent=1, default=float))
        return out

    sc = load_mission("wu2025-corridor")
    t0 = time.perf_counter()
    route = cor.plan(sc, slots=100, fill_time="paper")
    plan_s = time.perf_counter() - t0
    ex = route.extras
    corridor = ex["_corridor"]
    boxes = corridor.boxes
    M = len(boxes)
    durations = np.array(ex["segment_times_s"])
    fits = ex["power_fit"]
    from groundplanner.planners.corridor.qcp import PowerFit

    h, v = PowerFit(*fits["horizontal"]), PowerFit(*fits["vertical"])
    veh = sc.vehicle

    def problem(N):
        return CorridorQCP(np.array([b.lo for b in boxes]), np.array([b.hi for b in boxes]),
                           durations, N, corridor.start_m, corridor.end_m, veh.max_speed_mps,
                           veh.max_accel_mps2 * cor.planner.ACCEL_FRACTION, h, v,
                           climb_mps=veh.climb_speed_mps, descent_mps=veh.descent_speed_mps,
                           a_vertical_mps2=min(veh.vertical_accel_mps2,
                                               veh.max_accel_mps2 * cor.planner.ACCEL_FRACTION))

    Ns = (100, 1000) if args.quick else (100, 1000, 10000)
    qcp = {}
    for N in Ns:
        rep = args.repeat if N <= 1000 else 1
        row = {"segments": M, "slots_total": M * N}
        _say(f"[corridor bench] N={N}: ours ...")
        t, tr = _time(lambda: solve_screened(problem(N)), rep)
        row["ours_s"], row["ours_energy_j"] = t, tr.energy_j
        row["ours_iterations"] = tr.stats.get("iterations")
        row["ours_rounds"] = len(tr.stats.get("rounds", []))
        _say(f"[corridor bench] N={N}: ours {t:.3f} s; direct ...")
        t, td = _time(lambda: solve_direct(problem(N)), rep)
        row["direct_s"], row["direct_energy_j"] = t, td.energy_j
        if not (args.quick and N > 100):
            _say(f"[corridor bench] N={N}: direct {t:.3f} s; cvxpy+clarabel ...")
            t, tc = _time(lambda: solve_cvxpy(problem(N)), rep)
            row["cvxpy_s"], row["cvxpy_energy_j"] = t, tc.energy_j
            row["ours_vs_cvxpy_rel"] = (tr.energy_j - tc.energy_j) / tc.energy_j
        row["ours_vs_direct_rel"] = (tr.energy_j - td.energy_j) / td.energy_j
        row["paper_gurobi_s"] = PAPER["qcp_s"][N]
        row["target_s"] = TARGET_S[N]
        row["target_met"] = row["ours_s"] <= TARGET_S[N]
        row["speedup_vs_paper"] = PAPER["qcp_s"][N] / row["ours_s"]
        qcp[N] = row
        _say(f"[corridor bench] N={N}: done")
    growth = {f"{a}->{b}": qcp[b]["ours_s"] / qcp[a]["ours_s"] for a, b in zip(Ns[:-1], Ns[1:])}

    t_min = ex["min_feasible_time_s"]
    plan = {
        "energy_kj": route.energy_j / 1000.0,
        "mission_time_s": route.duration_s,
        "segments": M,
        "segment_times_s": ex["segment_times_s"],
        "segment_lengths_m": [r["length_m"] for r in route.table],
        "peak_speed_mps": ex["peak_speed_mps"],
        "peak_accel_mps2": ex["peak_accel_mps2"],
        "min_feasible_time_s": t_min,
        "energy_at_min_time_kj": ex["energy_at_min_time_j"] / 1000.0,
        "energy_optimal_time_s": ex["energy_optimal_time_s"],
        "energy_optimal_kj": ex["energy_optimal_j"] / 1000.0,
        "lower_bound_kj": ex["lower_bound_j"] / 1000.0,
        "gap_to_lower_bound": ex["gap_to_lower_bound"],
        "constant_speed_baseline_kj": ex["constant_speed_baseline_j"] / 1000.0,
        "trajectory_length_m": ex["trajectory_length_m"],
        "astar_length_m": ex["astar_length_m"],
        "plan_wall_s": plan_s,
        "timing_s": ex["timing_s"],
        "paper": PAPER,
    }
    fig14 = {"times_s": [300, 325, 350, 375, 400], "energy_kj": {}, "constant_speed_kj": []}
    g = 9.8
    for w in (0.0, 5.0, 10.0):
        scw = sc.with_order(payload_kg=w / g)
        es = []
        for T in fig14["times_s"]:
            r = cor.plan(scw, slots=100, mission_time_s=float(T), corridor=corridor, search=False,
                         fill_time="paper")
            es.append(r.energy_j / 1000.0)
            if w == 0.0:
                fig14["constant_speed_kj"].append(r.extras["constant_speed_baseline_j"] / 1000.0)
        fig14["energy_kj"][f"{w:g}N"] = es
    cities = {}
    for n in ((2000,) if args.quick else (2000, 10000)):
        cities[str(n)] = {}
        for fill in ("pad", "paper"):
            _say(f"[corridor bench] {n}-building city, --fill-time {fill} ...")
            cities[str(n)][fill] = bench_city(n, fill)
    out = {"benchmark": "corridor", "qcp": {str(k): v for k, v in qcp.items()}, "growth_ours": growth,
           "growth_target_max": 12.0, "plan": plan, "figure14": fig14, "cities": cities,
           "machine": _machine()}
    if args.json:
        print(json.dumps(out, indent=1, default=float))
    else:
        for N, r in qcp.items():
            print(f"N={N:>6}: ours {r['ours_s']:.3f} s  direct {r['direct_s']:.3f} s  "
                  f"cvxpy {r.get('cvxpy_s', float('nan')):.3f} s  paper {r['paper_gurobi_s']} s  "
                  f"target {r['target_s']} s {'met' if r['target_met'] else 'NOT met'}")
        print(f"plan: {plan['energy_kj']:.2f} kJ at 350 s, T_min {t_min:.1f} s "
              f"({plan['energy_at_min_time_kj']:.2f} kJ)")
    return out


if __name__ == "__main__":
    main()
