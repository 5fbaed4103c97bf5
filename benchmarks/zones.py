"""Benchmark of the zones planner (issue 4): python benchmarks/zones.py [--json] [--quick]

Figures, each comparison measured side by side in the same run:
  li2022_urban      plan() over all zones (exact and voronoi), time per zone and in total,
                    lengths beside Table 7 of Li & Liu 2022;
  city_1000/10000   synthetic cities (groundplanner.planners.zones.synthetic): time of the planar
                    search per zone at several zone heights (the lowest zone is the hardest);
  vs_extremitypathfinder  the same polygon environment solved by extremitypathfinder 2.x
                    (store + prepare + query) and by our polygon engine (scene + search):
                    lengths and the time ratio.
Times are wall-clock seconds, best of ``repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import box

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from groundplanner.planners import zones  # noqa: E402
from groundplanner.planners.zones.geometry import circle_polygon  # noqa: E402
from groundplanner.planners.zones.polygons import PolygonScene, shortest_path_polygons  # noqa: E402
from groundplanner.planners.zones.synthetic import synthetic_city  # noqa: E402


def best_of(fn, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def machine() -> dict:
    cpu = platform.processor()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import scipy

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "shapely": shapely.__version__, "platform": platform.platform()}


def bench_li2022(repeat: int) -> dict:
    from groundplanner.scenario import load_mission

    sc = load_mission("li2022-urban")
    out = {}
    for method in ("exact", "voronoi"):
        t, route = best_of(lambda: zones.plan(sc, method=method), repeat)
        per_zone = {f"{r['height_m']:g}": r["plan_time_s"] for r in route.table}
        out[method] = {
            "total_s": t, "zones": len(route.table), "per_zone_search_s": per_zone,
            "lengths_m": {f"{r['height_m']:g}": r.get("horizontal_length_m") for r in route.table},
            "selected_height_m": route.flight_height_m, "energy_j": route.energy_j,
        }
    out["table7_m"] = {f"{h:g}": v[0] for h, v in zones.TABLE7_M.items()}
    return out


def bench_city(n: int, heights, repeat: int, clearance_m: float = 0.0) -> dict:
    """Planar search per zone (obstacles = footprints grown by clearance_m, mitred)."""
    from groundplanner.planners.zones.geometry import buffer_footprint

    side = int(np.ceil(np.sqrt(n))) * 50.0
    s, g = (1.0, 1.0), (side - 1.0, side - 1.0)
    polys, hts, area = synthetic_city(n, keep_free=[s, g])
    rows = []
    for h in heights:
        keep = [buffer_footprint(p, clearance_m) for p in polys[hts > h]]
        t, path = best_of(lambda: shortest_path_polygons(s, g, PolygonScene(list(keep), area)), repeat)
        rows.append({"zone_height_m": h, "obstacles": int(len(keep)), "time_s": t,
                     "length_m": None if path is None else path.length_m,
                     "expansions": None if path is None else path.stats.get("expansions"),
                     "obstacles_searched": None if path is None else path.stats.get("obstacles_searched")})
    n_zones = int(len(np.unique(hts)))
    return {"buildings": int(len(polys)), "clearance_m": clearance_m, "area_m": [side, side],
            "distinct_heights": n_zones,
            "straight_m": float(np.hypot(g[0] - s[0], g[1] - s[1])), "zones": rows,
            "max_zone_s": max(r["time_s"] for r in rows)}


def bench_city_all_zones(n: int) -> dict:
    """Every zone of a synthetic city through plan(): building list -> Scenario -> Route."""
    import dataclasses

    from groundplanner.scenario import load_mission
    from groundplanner.scenario.model import Building, Pad

    side = int(np.ceil(np.sqrt(n))) * 50.0
    s, g = (1.0, 1.0), (side - 1.0, side - 1.0)
    polys, hts, area = synthetic_city(n, keep_free=[s, g])
    base = load_mission("li2022-urban")
    b = tuple(Building(id=str(k), footprint=p, height_m=float(h), index=k) for k, (p, h) in enumerate(zip(polys, hts)))
    sc = dataclasses.replace(base, name=f"city-{n}", buildings=b, flight_area=area)
    sc = sc.with_order(pickup=Pad(*s), dropoff=Pad(*g))
    t, route = best_of(lambda: zones.plan(sc), 1)
    times = [r["plan_time_s"] for r in route.table]
    return {"buildings": len(b), "zones": len(route.table), "total_s": t, "max_zone_s": max(times),
            "mean_zone_s": float(np.mean(times)), "selected_height_m": route.flight_height_m}


def _epf(polys, bounds, s, g):
    from extremitypathfinder import PolygonEnvironment

    x0, y0, x1, y1 = bounds
    env = PolygonEnvironment()
    holes = [np.asarray(shapely.orient_polygons(p, exterior_cw=True).exterior.coords)[:-1] for p in polys]
    env.store([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], holes, validate=False)
    path, length = env.find_shortest_path(s, g)
    return length


def bench_vs_epf(cases) -> list[dict]:
    import extremitypathfinder

    out = []
    for name, polys, bounds, s, g in cases:
        area = box(*bounds)
        t_e, L_e = best_of(lambda: _epf(polys, bounds, s, g), 1)
        t_o, path = best_of(lambda: shortest_path_polygons(s, g, PolygonScene(polys, area)), 3)
        out.append({"case": name, "polygons": len(polys),
                    "vertices": int(sum(len(p.exterior.coords) - 1 for p in polys)),
                    "extremitypathfinder_version": getattr(extremitypathfinder, "__version__", "2.x"),
                    "extremitypathfinder_s": t_e, "extremitypathfinder_length_m": L_e,
                    "ours_s": t_o, "ours_length_m": path.length_m, "speedup": t_e / t_o,
                    "length_diff_m": path.length_m - L_e})
    return out


def epf_cases(quick: bool):
    from groundplanner.scenario import load_mission

    sc = load_mission("li2022-urban")
    cases = []
    for h in ((30.0,) if quick else (10.0, 30.0)):
        polys = [circle_polygon(b.circle[0], b.circle[1], b.circle[2], max_offset_m=0.5)
                 for b in sc.buildings if b.height_m > h]
        cases.append((f"li2022-urban {h:g} m (circles as polygons)", polys, (-1.0, -1.0, 2201.0, 731.0),
                      (0.0, 730.0), (2200.0, 0.0)))
    polys, hts, area = synthetic_city(1000, keep_free=[(1.0, 1.0), (1599.0, 1599.0)])
    for h in ((40.0,) if quick else (30.0, 20.0)):
        keep = list(shapely.union_all(polys[hts > h]).geoms)
        cases.append((f"city-1000 zone {h:g} m", keep, (-1.0, -1.0, 1601.0, 1601.0), (1.0, 1.0), (1599.0, 1599.0)))
    return cases


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quick", action="store_true", help="smaller cases (smoke run)")
    args = ap.parse_args(argv)
    res = {"benchmark": "zones", "machine": machine()}
    res["li2022_urban"] = bench_li2022(1 if args.quick else 5)
    res["city_1000"] = bench_city(1000, (4.0, 15.0, 30.0, 50.0), 1 if args.quick else 3)
    res["city_1000_all_zones"] = bench_city_all_zones(1000)
    res["city_1000_clearance_5m"] = bench_city(1000, (4.0, 15.0, 30.0), 1 if args.quick else 3, clearance_m=5.0)
    if not args.quick:
        res["city_10000"] = bench_city(10000, (4.0, 10.0, 15.0, 20.0, 30.0, 50.0), 1)
        res["city_10000_clearance_5m"] = bench_city(10000, (4.0, 15.0, 30.0), 1, clearance_m=5.0)
    res["vs_extremitypathfinder"] = bench_vs_epf(epf_cases(args.quick))
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    li = res["li2022_urban"]
    print(f"li2022-urban exact: {li['exact']['total_s'] * 1e3:.1f} ms for {li['exact']['zones']} zones, "
          f"voronoi {li['voronoi']['total_s'] * 1e3:.1f} ms")
    for key in ("city_1000", "city_1000_clearance_5m", "city_10000", "city_10000_clearance_5m"):
        if key in res:
            for r in res[key]["zones"]:
                print(f"{key} zone {r['zone_height_m']:g} m: {r['obstacles']} obstacles, {r['time_s']:.2f} s")
    a = res["city_1000_all_zones"]
    print(f"city_1000 all {a['zones']} zones through plan(): {a['total_s']:.2f} s (max zone {a['max_zone_s']:.2f} s)")
    for r in res["vs_extremitypathfinder"]:
        print(f"{r['case']}: epf {r['extremitypathfinder_s']:.2f} s {r['extremitypathfinder_length_m']:.2f} m, "
              f"ours {r['ours_s'] * 1e3:.1f} ms {r['ours_length_m']:.2f} m, x{r['speedup']:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
