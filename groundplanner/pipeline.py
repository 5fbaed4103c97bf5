"""The whole job for one order: scenario -> planner -> mission items -> check -> files + report.

This is the Python API the CLI's ``plan`` calls (docs/api.md):

    from groundplanner.scenario import load_mission
    from groundplanner.pipeline import plan_scenario, write_outputs
    result = plan_scenario(load_mission("li2022-urban"))
    write_outputs(result, "groundplanner-out")

Data flows forward only: the planner never writes files, the check reads only mission items.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, atomic
from .errors import InputError
from .planners import get_planner
from .planners.route import Route
from .progress import StageFn, no_stages
from .scenario.model import Scenario

log = logging.getLogger(__name__)

OUTPUT_FILES = ("mission.waypoints", "mission.plan", "route.geojson", "route.kml", "report.json", "plan.png",
                "mission.html")


@dataclass
class PlanResult:
    scenario: Scenario
    planner: str
    route: Route
    mission: Any                # groundplanner.mission.items.Mission
    check: Any | None           # groundplanner.playback CheckResult, or None with check=False
    timings_s: dict[str, float] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)

    @property
    def verdict(self) -> str | None:
        return None if self.check is None else self.check.verdict


def with_clearance(scenario: Scenario, clearance_m: float | None) -> Scenario:
    """The scenario with the order's horizontal clearance overridden (--clearance)."""
    if clearance_m is None:
        return scenario
    if not np.isfinite(clearance_m) or clearance_m < 0:
        raise InputError(f"clearance must be a number >= 0 m, got {clearance_m}", where="--clearance")
    from .scenario.order import validate_scenario

    sc = scenario.with_order(clearance_h_m=float(clearance_m))
    validate_scenario(sc, where="--clearance")
    return sc


def plan_scenario(scenario: Scenario, *, planner: str | None = None,
                  planner_options: dict[str, Any] | None = None, check: bool = True,
                  mission_options: dict[str, Any] | None = None,
                  battery=None, stage: StageFn = no_stages) -> PlanResult:
    """Plan, build the mission and (by default) check it. Raises InfeasibleError when no plan exists.

    stage: wraps each step (``with stage("planning (zones)"): ...``), e.g. progress.Stages.stage
    for stage lines on stderr."""
    from .mission import build_mission

    name = planner or scenario.order.planner
    mod = get_planner(name)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    with stage(f"planning ({name}, {len(scenario.buildings)} buildings)"):
        route = mod.plan(scenario, **(planner_options or {}))
    timings["plan_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with stage("building the mission"):
        mission = build_mission(route, scenario, **(mission_options or {}))
    timings["mission_s"] = time.perf_counter() - t0
    result_check = None
    if check:
        from .playback import check as run_check

        t0 = time.perf_counter()
        with stage("checking the mission (playback)"):
            result_check = run_check(mission, scenario, battery=battery)
        timings["check_s"] = time.perf_counter() - t0
    res = PlanResult(scenario=scenario, planner=name, route=route, mission=mission, check=result_check,
                     timings_s=timings)
    res.report = build_report(res)
    return res


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if np.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (str, int, bool)) or x is None:
        return x
    if hasattr(x, "to_dict"):
        return _jsonable(x.to_dict())
    return str(x)


def scenario_summary(sc: Scenario) -> dict[str, Any]:
    """The report's "scenario": what was planned against, named so that `check report.json` finds
    the same scenario from any folder (``source``: the order's absolute path; ``inputs``: every
    file read, absolute, with its sha256) and refuses it when changed (``sha256``: of the inputs,
    Scenario.content_sha256). ``departure_utc``: the order's departure (ISO 8601) or None."""
    h = [b.height_m for b in sc.buildings]
    o = sc.order
    return {
        "name": sc.name,
        "description": sc.description,
        "source": sc.source,
        "sha256": sc.content_sha256,
        "inputs": [f.to_dict() for f in sc.inputs],
        "departure_utc": (o.departure.astimezone(timezone.utc).isoformat().replace("+00:00", "Z")
                          if o.departure is not None else None),
        "origin": {"lat_deg": sc.frame.lat0_deg, "lon_deg": sc.frame.lon0_deg,
                   "ground_elevation_m": sc.frame.ground_elevation_m},
        "buildings": len(sc.buildings),
        "height_min_m": min(h), "height_max_m": max(h),
        "footprint_area_m2": float(sum(b.footprint.area for b in sc.buildings)),
        "flight_area_bounds_m": list(sc.flight_area.bounds),
        "no_fly_zones": len(sc.no_fly),
        "order": {
            "id": o.id,
            "pickup": {"x_m": o.pickup.x_m, "y_m": o.pickup.y_m, "height_m": o.pickup.height_m},
            "dropoff": {"x_m": o.dropoff.x_m, "y_m": o.dropoff.y_m, "height_m": o.dropoff.height_m},
            "payload_kg": o.payload_kg, "mission_time_s": o.mission_time_s,
            "clearance_h_m": o.clearance_h_m, "clearance_v_m": o.clearance_v_m,
            "ceiling_m": o.ceiling_m, "return_to_launch": o.return_to_launch,
            "wind": o.wind.to_dict(),
            "delivery": {"action": o.delivery.action, "hover_s": o.delivery.hover_s,
                         "winch_height_m": o.delivery.winch_height_m},
        },
    }


def route_table(route: Route, sc: Scenario) -> list[dict[str, Any]]:
    lat, lon = sc.frame.to_wgs84(route.points_m[:, 0], route.points_m[:, 1])
    lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
    return [
        {"i": i, "role": route.roles[i], "x_m": float(p[0]), "y_m": float(p[1]), "z_m": float(p[2]),
         "lat_deg": float(lat[i]), "lon_deg": float(lon[i]),
         "alt_amsl_m": float(p[2] + sc.frame.ground_elevation_m),
         "time_s": float(route.time_s[i]), "speed_mps": float(route.speed_mps[i])}
        for i, p in enumerate(route.points_m)
    ]


def compare_with_playback(res: PlanResult) -> dict[str, Any] | None:
    """Playback against the planner's own prediction over the span the route covers: from take-off
    to the arrival at the mission item of the route's last vertex (a hold and landing after a
    hover delivery are mission items the route does not plan)."""
    route, chk = res.route, res.check
    if chk is None or route.energy_j <= 0:
        return None
    src = (res.mission.meta or {}).get("item_route_vertex") or []
    last = len(route.roles) - 1
    rows = [chk.at_item(k) for k, v in enumerate(src) if v == last]
    rows = [r for r in rows if r is not None]
    if rows:
        row = min(rows, key=lambda r: r["t_arrive_s"])
        pe, pd, span = row["energy_arrive_j"], row["t_arrive_s"], f"to item {row['seq']} ({row['command']})"
    else:
        pe, pd, span = chk.energy_j, chk.duration_s, "whole mission"
    if pe is None:
        return None
    # the zones planner prices braking for corners apart from its timing (route.extras)
    dur = route.duration_s + float(route.extras.get("corner_time_s", 0.0) or 0.0)
    return {
        "span": span,
        "playback_energy_j": pe, "planner_energy_j": float(route.energy_j),
        "energy_diff_pct": 100.0 * (pe - route.energy_j) / route.energy_j,
        "playback_duration_s": pd, "planner_duration_s": dur,
        "duration_diff_pct": (100.0 * (pd - dur) / dur if pd is not None and dur > 0 else None),
    }


def build_report(res: PlanResult) -> dict[str, Any]:
    sc, route = res.scenario, res.route
    rep: dict[str, Any] = {
        "groundplanner": __version__,
        # when the plan was made: the start of the exported tracks' times when the order gives no
        # departure (formats.view_start_time), so every export of this report is the same file
        "planned_utc": datetime.now(timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z"),
        "planner": res.planner,
        "vehicle": sc.vehicle.to_dict(),
        "scenario": scenario_summary(sc),
        "flight_height_m": route.flight_height_m,
        "table": list(route.table),
        "route": route_table(route, sc),
        "route_length_m": route.length_m,
        "mission": res.mission.to_dict(),
        "energy_j": float(route.energy_j),
        "duration_s": route.duration_s,
        "planner_extras": {k: v for k, v in route.extras.items() if not k.startswith("_")},
        "timings_s": res.timings_s,
    }
    if res.check is not None:
        chk = res.check.to_dict()
        rep["check"] = chk
        rep["verdict"] = res.check.verdict
        cmp_ = compare_with_playback(res)
        if cmp_ is not None:
            rep["playback_vs_planner"] = cmp_
    else:
        rep["verdict"] = None
    return _jsonable(rep)


#: The pictures among OUTPUT_FILES: what ``write_outputs(..., plots=False)`` leaves out (the batch's
#: ``--plots`` policy: drawing them is most of an order's cost, and a fleet day needs them only
#: for the orders an operator opens).
PICTURE_FILES = ("plan.png", "mission.html")


def write_outputs(res: PlanResult, out_dir: str | Path, *, plots: bool = True,
                  stage: StageFn = no_stages) -> list[Path]:
    """Write the output contract into out_dir as one set: assembled beside it and swapped in
    (atomic.folder), so out_dir never holds files of two plans. Returns the paths written.

    plots=False writes everything but PICTURE_FILES; a picture of an earlier plan in out_dir is
    not kept (it would show another plan than the report beside it)."""
    from .formats import write_mission, write_route_geojson, write_route_kml

    from .formats.kml import report_start_time

    final = Path(out_dir)
    start = report_start_time(res.report)
    with stage("writing the files"), atomic.folder(final, owned=OUTPUT_FILES) as out:
        write_mission(res.mission, out / "mission.waypoints")
        write_mission(res.mission, out / "mission.plan")
        write_route_geojson(out / "route.geojson", res.mission, route=res.route, scenario=res.scenario,
                            start_time=start)
        write_route_kml(out / "route.kml", res.mission, route=res.route, scenario=res.scenario,
                        start_time=start)
        if plots:
            get_planner(res.planner).plot(res.scenario, res.route, out / "plan.png")
        atomic.write_text(out / "report.json", json.dumps(res.report, indent=1) + "\n")
        if plots:
            from .formats.html import write_mission_html  # the map page (docs/pictures.md)

            write_mission_html(out / "mission.html", res.mission, scenario=res.scenario, check=res.check,
                               route=res.route, report=res.report)
    names = ("mission.waypoints", "mission.plan", "route.geojson", "route.kml", "plan.png", "report.json",
             "mission.html")
    return [final / name for name in names if plots or name not in PICTURE_FILES]
