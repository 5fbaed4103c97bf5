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
import math
import logging
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from datetime import datetime, timedelta, timezone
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

#: written besides OUTPUT_FILES when the scenario has a terrain model (docs/terrain.md)
TERRAIN_FILES = ("terrain.png",)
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
    #: plan.png being drawn ahead in a child process (drawahead.PictureAhead), taken by write_outputs
    picture: Any | None = field(default=None, repr=False, compare=False)
    #: the mission's and route's files being written ahead in a child (drawahead.FilesAhead)
    files: Any | None = field(default=None, repr=False, compare=False)
    #: report.json's "planned_utc" (ISO 8601, seconds): when the mission was built
    planned_utc: str | None = None
    #: report.json's text as write_outputs wrote it (``plan --json`` prints it)
    report_text: str | None = field(default=None, repr=False, compare=False)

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
                  battery=None, confidence: float = 0.95, stage: StageFn = no_stages,
                  altitude_frame: str = "relative", continue_after_land: bool = False,
                  draw_ahead: bool = False) -> PlanResult:
    """Plan, build the mission and (by default) check it. Raises InfeasibleError when no plan exists.

    stage: wraps each step (``with stage("planning (zones)"): ...``), e.g. progress.Stages.stage
    for stage lines on stderr. ``altitude_frame`` ("relative", "amsl", "terrain"; mission.frames)
    is the frame of the items written; the check flies those items. ``continue_after_land``: the
    vehicle has ArduPilot's MIS_OPTIONS ContinueAfterLand set (playback.verdict.landing_reasons).
    ``draw_ahead``: plan.png is drawn on another core while the mission is built and checked, and
    the mission's and route's files are written on it while the mission is checked
    (drawahead.py; ``write_outputs`` takes them into the output set): for a command that writes
    the files of one plan, not for a pool's worker."""
    name = planner or scenario.order.planner
    mod = get_planner(name)
    ahead: dict[str, Any] = {}
    try:
        if draw_ahead:
            from .drawahead import PictureAhead

            # forked before planning: the child imports matplotlib while this process plans
            ahead["picture"] = PictureAhead.start(name, scenario)
        res = _plan_scenario(scenario, name, mod, ahead, draw_ahead, planner_options, check, mission_options,
                             battery, confidence, stage, altitude_frame, continue_after_land)
    except BaseException:
        for child in ahead.values():
            if child is not None:
                child.cancel()
        raise
    res.picture, res.files = ahead.get("picture"), ahead.get("files")
    return res


def _utc_now_text() -> str:
    return datetime.now(timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def _departure_utc(sc: Scenario) -> str | None:
    """The order's departure as report.json writes it (ISO 8601 UTC), or None."""
    dep = sc.order.departure
    return dep.astimezone(timezone.utc).isoformat().replace("+00:00", "Z") if dep is not None else None


def _plan_scenario(scenario, name, mod, ahead, draw_ahead, planner_options, check, mission_options, battery,
                   confidence, stage, altitude_frame, continue_after_land) -> PlanResult:
    from .mission import build_mission

    picture = ahead.get("picture")

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    with stage(f"planning ({name}, {len(scenario.buildings)} buildings)"):
        route = mod.plan(scenario, **(planner_options or {}))
    timings["plan_s"] = time.perf_counter() - t0
    if picture is not None:
        picture.give_route(route)
    if draw_ahead:
        from .drawahead import FilesAhead

        # forked now: the child encodes the route's rows while this process builds the mission,
        # then writes the mission's files while it checks the mission
        ahead["files"] = FilesAhead.start(scenario, route, picture)
    t0 = time.perf_counter()
    with stage("building the mission"):
        mission = build_mission(route, scenario, **(mission_options or {}))
        if altitude_frame != "relative":
            from .mission.frames import with_altitude_frame

            mission = with_altitude_frame(mission, scenario, altitude_frame)
    timings["mission_s"] = time.perf_counter() - t0
    planned_utc = _utc_now_text()
    if ahead.get("files") is not None:
        from .formats._view import report_start_time

        start = report_start_time({"scenario": {"departure_utc": _departure_utc(scenario)},
                                   "planned_utc": planned_utc})
        ahead["files"].give_mission(mission, start)
    result_check = None
    if check:
        from .playback import check as run_check

        t0 = time.perf_counter()
        with stage("checking the mission (playback)"):
            result_check = run_check(mission, scenario, battery=battery, confidence=confidence,
                                     continue_after_land=continue_after_land)
        timings["check_s"] = time.perf_counter() - t0
    res = PlanResult(scenario=scenario, planner=name, route=route, mission=mission, check=result_check,
                     timings_s=timings, planned_utc=planned_utc)
    if result_check is not None:
        res.check = judge_with_planner(result_check, compare_with_playback(res))
    res.report = build_report(res)
    if ahead.get("files") is not None:
        ahead["files"].bind_report(res.report)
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
    out = {
        "name": sc.name,
        "description": sc.description,
        "source": sc.source,
        "sha256": sc.content_sha256,
        "inputs": [f.to_dict() for f in sc.inputs],
        "departure_utc": _departure_utc(sc),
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
    if sc.terrain is not None:   # (absent on flat ground: the flat reports are unchanged)
        t = sc.terrain
        out["terrain"] = {
            "path": t.path, "datum": t.datum, "error_m": t.error_m, "cell_m": t.cell_m,
            "ground_min_m_amsl": float(np.nanmin(t.heights_m)),   # of the window read round the area
            "ground_max_in_area_m_amsl": float(sc.max_ground_m(sc.flight_area) + sc.frame.ground_elevation_m),
            "pickup_ground_m_amsl": float(sc.pad_ground_m(o.pickup) + sc.frame.ground_elevation_m),
            "dropoff_ground_m_amsl": float(sc.pad_ground_m(o.dropoff) + sc.frame.ground_elevation_m),
        }
    return out


def route_table(route: Route, sc: Scenario) -> list[dict[str, Any]]:
    """report.json's "route": one row per route vertex (a corridor slot), JSON-ready (plain
    Python numbers; a non-finite value as None, as _jsonable writes it). Columns come from numpy
    in one call each: the corridor's N = 10000 has 70,003 rows."""
    pts = np.asarray(route.points_m, dtype=float)
    lat, lon = sc.frame.to_wgs84(pts[:, 0], pts[:, 1])

    def col(a) -> list:
        a = np.atleast_1d(np.asarray(a, dtype=float))
        if np.isfinite(a).all():
            return a.tolist()
        return [v if np.isfinite(v) else None for v in a.tolist()]

    cols = (col(pts[:, 0]), col(pts[:, 1]), col(pts[:, 2]), col(lat), col(lon),
            col(pts[:, 2] + sc.frame.ground_elevation_m), col(route.time_s), col(route.speed_mps))
    return [
        {"i": i, "role": role, "x_m": x, "y_m": y, "z_m": z, "lat_deg": la, "lon_deg": lo, "alt_amsl_m": alt,
         "time_s": t, "speed_mps": v}
        for i, (role, x, y, z, la, lo, alt, t, v) in enumerate(zip(route.roles, *cols))
    ]


def _rows_text(rows: list, depth: int) -> str:
    """A long table's JSON text in report_json's layout: one row a line at ``depth``."""
    pad = " " * depth
    enc = json.JSONEncoder(separators=(", ", ": "))
    return "[\n" + ",\n".join(pad + " " + enc.encode(r) for r in rows) + "\n" + pad + "]"


def route_rows_text(route: Route, sc: Scenario) -> str:
    """report.json's "route" text (route_table in report_json's layout), as report_json writes it:
    what drawahead.FilesAhead encodes ahead (0.05 s at the corridor's N = 1000, 0.5 s at 10000)."""
    return _rows_text(route_table(route, sc), 1)


def report_json(report: dict[str, Any], *, encoded: dict[tuple[str, ...], str] | None = None) -> str:
    """report.json's text: indented (one level a space) as ``json.dumps(report, indent=1)``, but
    the long per-vertex tables ("route"; "check" "legs" and "items_log") one row a line. Same JSON
    value; json's indented encoder is pure Python (1 s for the corridor's 70,003 route rows at
    N = 10000), the compact one is C. ``encoded``: a table's text made before (``route_rows_text``
    for ("route",)), used instead of encoding its rows again."""
    long_rows = {("route",), ("check", "legs"), ("check", "items_log")}
    marks: dict[str, str] = {}
    top = dict(report)
    for key_path in long_rows:
        parent, holder = top, None
        for k in key_path[:-1]:
            holder = parent
            parent = parent.get(k) if isinstance(parent, dict) else None
        rows = parent.get(key_path[-1]) if isinstance(parent, dict) else None
        if not isinstance(rows, list) or not rows:
            continue
        if holder is not None:          # copy the parent dict: the report itself stays untouched
            parent = dict(parent)
            holder[key_path[-2]] = parent
        mark = f"\u0000groundplanner-rows-{len(marks)}"
        text = (encoded or {}).get(key_path)
        marks[json.dumps(mark)] = text if text is not None else _rows_text(rows, len(key_path))
        parent[key_path[-1]] = mark
    text = json.dumps(top, indent=1)
    for m, rows_text in marks.items():
        text = text.replace(m, rows_text, 1)
    return text


#: planner and playback disagreeing by more than this (energy or duration, %) is a warning ...
DISAGREE_WARN_PCT = 3.0
#: ... and by more than this a NO-GO: one of the two models is wrong about this flight
DISAGREE_NO_GO_PCT = 10.0


def _route_hover_j(route: Route) -> float | None:
    """The delivery hover energy the planner put in route.energy_j, or None when it left it out:
    the corridor planner prices it with a return leg only (extras "delivery_hover_j"), the zones
    planner always (the selected height zone's "delivery_energy_j")."""
    if route.extras.get("delivery_hover_j") is not None:
        return float(route.extras["delivery_hover_j"])
    for row in route.table:
        if row.get("selected") and row.get("delivery_energy_j") is not None:
            return float(row["delivery_energy_j"])
    return None


def compare_with_playback(res: PlanResult) -> dict[str, Any] | None:
    """Planner against playback over the same span: from take-off to the end of the mission - the
    delivery done (hover over, winch back up) and the touchdown.

    The planner's side is its route (``route.energy_j``, ``route.duration_s`` plus the zones
    planner's corner braking time) plus what the mission flies but the route does not plan, priced
    with the vehicle's energy model as the planners price a hover (``power_w(0, 0, alt)`` over
    ``Delivery.hover_phases``: the payload on board until it is delivered): the
    delivery hover of ``delivery.hover_s`` when the route left it out of its
    energy or timeline, after a one-way hover delivery the descent from the hover point onto
    the drop-off pad (at the descent speed, empty; under a calibrated vehicle's descent profile,
    energy.flown.vertical_move), and a calibrated vehicle's spool-up and spool-down on the ground
    (energy only, as the check counts them). Both are listed in ``planner_added``. When the
    mission ends with a return to launch after a one-way hover delivery (a flight the route does
    not plan), both sides stop at the end of the delivery instead. ``span`` says which.

    ``energy_diff_pct`` / ``duration_diff_pct`` = 100 (playback - planner) / planner;
    ``verdict_energy_j`` / ``verdict_duration_s`` are the larger of the two, the figures the verdict
    uses (``judge_with_planner``); ``warning`` is set above DISAGREE_WARN_PCT.
    """
    route, chk, sc = res.route, res.check, res.scenario
    if chk is None or route.energy_j <= 0 or chk.playback is None:
        return None
    from .mission.items import item_number
    from .playback import command_name
    from .playback.commands import CMD_LAND, CMD_RTL, CMD_VTOL_LAND

    from .energy.flown import has_profile, spool, stops_at_waypoints, vertical_move
    from .scenario.flown import flown_behaviour

    pb = chk.playback
    o = sc.order
    flown = flown_behaviour(sc.vehicle)
    items = res.mission.items
    veh = sc.vehicle
    hover_s = float(o.delivery.hover_s) if o.delivery.hovers else 0.0
    ends_hovering = route.roles[-1] == "dropoff" and o.delivery.hovers
    hover_alt = float(sc.frame.ground_elevation_m + route.points_m[route.roles.index("dropoff")][2])
    added: list[dict[str, Any]] = []
    pe_plan = float(route.energy_j)
    pd_plan = route.duration_s + float(route.extras.get("corner_time_s", 0.0) or 0.0)
    if hover_s > 0:
        in_energy = _route_hover_j(route)
        # both planners put the hover in the timeline before a return leg, never at the route's end
        in_time = not ends_hovering
        e_h = sum(float(veh.energy(o.payload_kg if loaded else 0.0).power_w(0.0, 0.0, hover_alt)) * dt
                  for dt, loaded in o.delivery.hover_phases())     # as flown (winch: half loaded)
        if not in_energy or not in_time:
            added.append({"what": "delivery hover", "energy_j": 0.0 if in_energy else e_h,
                          "duration_s": 0.0 if in_time else hover_s})
    last = items[-1].command if items else None
    span = "take-off to touchdown, the whole mission"
    pe_pb, pd_pb = float(chk.energy_j), float(chk.duration_s)
    wait_s = float(res.mission.start_wait_s)
    if wait_s > 0:
        # a scheduled start (--fill-time pad): the planner's time holds the wait on the pad, the
        # playback flies from the take-off; the wait is disarmed, 0 J on both sides
        pd_pb += wait_s
        span = (f"the {wait_s:.1f} s scheduled wait on the pickup pad (disarmed, 0 J, before the mission "
                "starts: not flown by the playback, added to its time), then take-off to touchdown: "
                "the whole mission")
    if ends_hovering and last in (CMD_LAND, CMD_VTOL_LAND):
        h = float(route.points_m[-1][2] - sc.pad_z_m(o.dropoff))
        if h > 0:
            v_d, a = float(veh.descent_speed_mps), float(veh.max_accel_mps2)
            if has_profile(flown, False):
                # under the vehicle's descent profile (energy.flown, as the playback flies it)
                zp_d, m0, gm = sc.pad_z_m(o.dropoff), veh.energy(0.0), float(sc.frame.ground_elevation_m)
                t_d, e_d = vertical_move(flown, zp_d + h, zp_d, v_d, a,
                                         lambda vz, z: m0.power_w(np.zeros_like(z), vz, gm + z), surface_m=zp_d)
            else:
                t_d = h / v_d + v_d / a if h >= v_d * v_d / a else 2.0 * (h / a) ** 0.5
                e_d = float(veh.energy(0.0).power_w(0.0, -v_d, hover_alt - 0.5 * h)) * t_d
            added.append({"what": "descent onto the drop-off pad", "energy_j": e_d, "duration_s": t_d})
    elif ends_hovering and last == CMD_RTL:
        # up to the end of the delivery: the hover item's completion, or the winch back up if later
        src = (res.mission.meta or {}).get("item_route_vertex") or []
        lv = len(route.roles) - 1
        seqs = [k for k, v in enumerate(src) if v == lv and items[k].command in _hover_commands()]
        rows = [r for r in (chk.at_item(k) for k in seqs) if r is not None]
        if rows:
            row = max(rows, key=lambda r: r["t_s"])
            t_end = row["t_s"]
            ups = [w[1] for w in pb.meta.get("winch_log", []) if w[3] == "raise"]
            t_end = max([t_end] + ups)
            pe_pb = float(np.interp(t_end, pb.t_s, pb.energy_j))
            pd_pb = float(t_end)
            span = (f"take-off to the end of the delivery at item {item_number(row['seq'])} "
                    f"({command_name(items[row['seq']].command)}); the return to launch after it is not planned")
    if stops_at_waypoints(flown) and not route.extras.get("flown_stops_priced"):
        st = _mission_stops(res, flown)
        if st is not None:
            added.append(st)
    if flown is not None and flown.ground_energy_j > 0:
        # the check adds them to the playback's energy (not to its take-off-to-touchdown duration)
        added.append({"what": "spool-up and spool-down on the ground", "energy_j": spool(flown)[1],
                      "duration_s": 0.0})
    for a_ in added:
        pe_plan += a_["energy_j"]
        pd_plan += a_["duration_s"]
    e_pct = 100.0 * (pe_pb - pe_plan) / pe_plan
    d_pct = 100.0 * (pd_pb - pd_plan) / pd_plan if pd_plan > 0 else None
    out: dict[str, Any] = {
        "span": span,
        "playback_energy_j": pe_pb, "planner_energy_j": pe_plan,
        "energy_diff_pct": e_pct,
        "playback_duration_s": pd_pb, "planner_duration_s": pd_plan,
        "duration_diff_pct": d_pct,
        "planner_route_energy_j": float(route.energy_j),
        "planner_added": added,
        "verdict_energy_j": max(pe_pb, pe_plan),
        "verdict_duration_s": max(pd_pb, pd_plan),
    }
    worst = max(abs(e_pct), abs(d_pct) if d_pct is not None else 0.0)
    if worst > DISAGREE_WARN_PCT:
        out["warning"] = _disagreement(out)
    return out


def _mission_stops(res: PlanResult, flown) -> dict[str, Any] | None:
    """What a vehicle that stops at every waypoint ([flown] waypoint_behaviour = "stop") adds to a
    route whose planner flies through them (the corridor's QCP): each leg between the mission's
    stops (take-off top, NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND's approach) flown rest to rest at
    its commanded speed (DO_CHANGE_SPEED, capped by the climb / descent speed along a 3D leg) over
    the same leg at that speed (energy.flown.rest_to_rest), and the dwell hover at each
    NAV_WAYPOINT (energy.flown.dwell). Priced from the mission items only (never from the
    playback). None when an item's frame is not above home or AMSL."""
    from .energy.flown import dwell, rest_to_rest
    from .playback.commands import (CMD_CHANGE_SPEED, CMD_GRIPPER, CMD_LAND, CMD_LOITER_TIME, CMD_TAKEOFF,
                                    CMD_WAYPOINT, CMD_WINCH)

    sc, veh, o = res.scenario, res.scenario.vehicle, res.scenario.order
    gm = float(sc.frame.ground_elevation_m)
    z_home = float(sc.pad_z_m(o.pickup))
    w_of = o.wind
    a = float(veh.max_accel_mps2)
    v_h = float(veh.cruise_speed_mps)
    models = {True: veh.energy(o.payload_kg), False: veh.energy(0.0)}
    loaded = o.payload_kg > 0
    pos = None
    t_x = e_x = 0.0
    n_wp = 0
    for it in res.mission.items:
        if it.command == CMD_CHANGE_SPEED and int(it.param1) in (0, 1) and it.param2 > 0:
            v_h = min(float(it.param2), float(veh.max_speed_mps))
            continue
        if it.command == CMD_GRIPPER or (it.command == CMD_WINCH and it.param3 > 0):
            loaded = False   # empty after the release (a winch's: during the hover, which is no leg)
            continue
        if it.command not in (CMD_TAKEOFF, CMD_WAYPOINT, CMD_LOITER_TIME, CMD_LAND):
            continue
        if it.frame in (3, 6):
            z = float(it.z) + z_home
        elif it.frame in (0, 5):
            z = float(it.z) - gm
        else:
            return None
        x, y = sc.frame.to_local(it.lat_deg, it.lon_deg) if (it.x or it.y) else (pos[0], pos[1]) if pos is not None else (o.pickup.x_m, o.pickup.y_m)
        p = np.array([float(x), float(y), z])
        if it.command == CMD_TAKEOFF:
            pos = np.array([o.pickup.x_m, o.pickup.y_m, z]) if pos is None else np.array([pos[0], pos[1], z])
            continue
        if pos is None:
            return None
        if it.command == CMD_LAND:
            p[2] = pos[2]    # the approach at the current height; the descent is priced apart
        d = p - pos
        L = float(np.linalg.norm(d))
        if L > 1e-6:
            u = d / L
            hf, vf = float(np.hypot(u[0], u[1])), float(u[2])
            cap = v_h / hf if hf > 1e-9 else math.inf
            if vf > 1e-9:
                cap = min(cap, float(veh.climb_speed_mps) / vf)
            elif vf < -1e-9:
                cap = min(cap, float(veh.descent_speed_mps) / -vf)
            zm = 0.5 * (pos[2] + p[2])
            w = np.asarray(w_of.vector_mps(zm), float)
            m = models[loaded]

            def power(s, u=u, w=w, m=m, zm=zm):
                s = np.asarray(s, float)
                air = np.hypot(s * u[0] - w[0], s * u[1] - w[1])
                return m.power_w(air, s * u[2], gm + zm)

            dt_, de_ = rest_to_rest(L, cap, a, power)
            t_x, e_x = t_x + dt_, e_x + de_
        if it.command == CMD_WAYPOINT:
            w = np.asarray(w_of.vector_mps(p[2]), float)
            dt_, de_ = dwell(flown, float(models[loaded].power_w(float(np.hypot(*w)), 0.0, gm + p[2])))
            t_x, e_x, n_wp = t_x + dt_, e_x + de_, n_wp + 1
        pos = p
    return {"what": f"stops at {n_wp} waypoints (the vehicle stops and dwells {flown.waypoint_dwell_s:g} s at each)",
            "energy_j": float(e_x), "duration_s": float(t_x)}


def _hover_commands() -> tuple[int, ...]:
    from .playback.commands import CMD_DELAY, CMD_LOITER_TIME, CMD_LOITER_TURNS, CMD_WAYPOINT

    return (CMD_LOITER_TIME, CMD_LOITER_TURNS, CMD_DELAY, CMD_WAYPOINT)


def _disagreement(cmp_: dict[str, Any]) -> str:
    d = cmp_.get("duration_diff_pct")
    return (f"planner and playback disagree over {cmp_['span']}: energy planner "
            f"{cmp_['planner_energy_j'] / 1000:.2f} kJ, playback {cmp_['playback_energy_j'] / 1000:.2f} kJ "
            f"({cmp_['energy_diff_pct']:+.1f} %); duration planner {cmp_['planner_duration_s']:.1f} s, "
            f"playback {cmp_['playback_duration_s']:.1f} s"
            + (f" ({d:+.1f} %)" if d is not None else ""))


def judge_with_planner(chk, cmp_: dict[str, Any] | None):
    """The check's verdict with the planner's own prediction in it: never more optimistic than
    the more pessimistic of the two. A disagreement above DISAGREE_NO_GO_PCT is a NO-GO reason
    naming both figures, above DISAGREE_WARN_PCT a warning; the energy budget is judged on the
    larger energy (the playback's whole flight plus what the planner predicts above it over the
    span). Returns a new CheckResult."""
    if chk is None or cmp_ is None:
        return chk
    reasons, warnings = list(chk.reasons), list(chk.warnings)
    worst = max(abs(cmp_["energy_diff_pct"]), abs(cmp_.get("duration_diff_pct") or 0.0))
    if worst > DISAGREE_NO_GO_PCT:
        reasons.append(f"{_disagreement(cmp_)}: above {DISAGREE_NO_GO_PCT:g} %, one of the two models is "
                       "wrong about this flight")
    elif worst > DISAGREE_WARN_PCT:
        warnings.append(f"{_disagreement(cmp_)} (above {DISAGREE_WARN_PCT:g} %)")
    extra = max(0.0, cmp_["planner_energy_j"] - cmp_["playback_energy_j"])
    energy = chk.energy_j + extra
    bat = chk.battery
    # the check's own energy rule (the energy at confidence when calibrated, playback/margin.py)
    # and this one: the stricter decides, and verdict_basis names it
    from .playback.margin import BASIS_MISMATCH, decide

    e_conf = (chk.margin or {}).get("energy_at_confidence_j")
    own = e_conf if e_conf is not None else chk.energy_j
    candidates = [(chk.verdict_basis or "nominal_energy", own)]
    if extra > 0:
        candidates.append((BASIS_MISMATCH, energy))
    basis, _, _ = decide(candidates, chk.budget_j)
    if extra > 0 and energy > chk.budget_j and own <= chk.budget_j:
        reasons.append(
            f"energy {energy / 1000:.1f} kJ (the planner predicts {extra / 1000:.1f} kJ more than the playback) "
            f"exceeds the budget {chk.budget_j / 1000:.1f} kJ (usable {100 * bat.usable_fraction:g} % minus "
            f"reserve {100 * bat.reserve_fraction:g} % of {bat.capacity_wh:g} Wh)")
    return replace(chk, verdict="GO" if not reasons else "NO-GO", reasons=tuple(reasons),
                   warnings=tuple(dict.fromkeys(warnings)), verdict_basis=basis)


def scheduled_start(mission, sc) -> dict[str, Any] | None:
    """The mission's scheduled start (Mission.start_wait_s > 0, the corridor planner's
    --fill-time pad), None without one: the wait in seconds, the start time (the order's
    departure plus the wait, ISO 8601 UTC, or None without a departure) and the instruction."""
    wait_s = float(getattr(mission, "start_wait_s", 0.0) or 0.0)
    if wait_s <= 0:
        return None
    dep = sc.order.departure
    at = None
    if dep is not None:
        at = ((dep + timedelta(seconds=wait_s)).astimezone(timezone.utc).replace(microsecond=0)
              .isoformat().replace("+00:00", "Z"))
    text = (f"start the mission at {at} (departure + {wait_s:.1f} s)" if at is not None else
            f"wait {wait_s:.1f} s on the pad, disarmed, then start the mission")
    return {"start_wait_s": wait_s, "start_utc": at,
            "instruction": text + "; the wait is not a mission item (an armed vehicle auto-disarms "
                                  "on the ground after 10 s), `groundplanner fly` waits it disarmed"}


def build_report(res: PlanResult) -> dict[str, Any]:
    sc, route = res.scenario, res.route
    rep: dict[str, Any] = {
        "groundplanner": __version__,
        # when the plan was made (the mission built): the start of the exported tracks' times when
        # the order gives no departure (formats.view_start_time), so every export of this report is
        # the same file
        "planned_utc": res.planned_utc or _utc_now_text(),
        "planner": res.planner,
        "vehicle": sc.vehicle.to_dict(),
        "scenario": scenario_summary(sc),
        "flight_height_m": route.flight_height_m,
        "table": list(route.table),
        "route": None,         # route_table(route, sc), added after _jsonable: already plain
        "route_length_m": route.length_m,
        "mission": res.mission.to_dict(),
        "energy_j": float(route.energy_j),
        "duration_s": route.duration_s,
        "planner_extras": {k: v for k, v in route.extras.items() if not k.startswith("_")},
        "timings_s": res.timings_s,
    }
    start = scheduled_start(res.mission, sc)
    if start is not None:
        rep["scheduled_start"] = start
    if res.check is not None:
        chk = res.check.to_dict()
        rep["check"] = chk
        rep["verdict"] = res.check.verdict
        cmp_ = compare_with_playback(res)
        if cmp_ is not None:
            rep["playback_vs_planner"] = cmp_
    else:
        rep["verdict"] = None
    rep = _jsonable(rep)
    rep["route"] = route_table(route, sc)
    return rep


@contextmanager
def _fsynced_together(folder: Path):
    """The files written in ``folder`` within the block are not fsynced one by one but all at
    once at its end (atomic.fsync_files: the file system commits them together), before the set
    is swapped in; nothing is fsynced where the caller writes a scratch copy (atomic.scratch)."""
    with atomic.scratch():
        yield
    atomic.fsync_files(sorted(p for p in folder.iterdir() if p.is_file()))


#: The pictures among OUTPUT_FILES: what ``write_outputs(..., plots=False)`` leaves out (the batch's
#: ``--plots`` policy: drawing them is most of an order's cost, and a fleet day needs them only
#: for the orders an operator opens).
PICTURE_FILES = ("plan.png", "mission.html")


def write_outputs(res: PlanResult, out_dir: str | Path, *, plots: bool = True,
                  stage: StageFn = no_stages) -> list[Path]:
    """Write the output contract into out_dir as one set: assembled beside it and swapped in
    (atomic.folder), so out_dir never holds files of two plans. Returns the paths written.

    plots=False writes everything but PICTURE_FILES; a picture of an earlier plan in out_dir is
    not kept (it would show another plan than the report beside it). plan.png drawn ahead
    (``plan_scenario(..., draw_ahead=True)``) is taken here; drawn here when it was not; the same
    for the files written ahead (drawahead.FilesAhead). The files are fsynced together before the
    set is swapped in (atomic.fsync_files), not one after the other."""
    picture, res.picture = res.picture, None
    files, res.files = res.files, None
    try:
        return _write_outputs(res, Path(out_dir), plots, stage, picture, files)
    finally:
        for child in (picture, files):
            if child is not None:
                child.cancel()


def _write_outputs(res: PlanResult, final: Path, plots: bool, stage: StageFn, picture, files) -> list[Path]:
    from . import formats
    from .formats._view import report_start_time

    start = report_start_time(res.report)
    ahead = picture is not None and picture.matches(res.planner, res.scenario, res.route)
    if files is not None and not files.matches(res.scenario, res.route, res.mission, start):
        files.cancel()          # (res changed since: written here from what it holds now)
    terrain = plots and res.scenario.terrain is not None
    if ahead and terrain:        # drawn by the child while the files below are written
        picture.give_playback(res.check.playback if res.check is not None else None)

    def put(name: str, write) -> None:
        # the child's bytes when it wrote the file, else written here (raising the writer's error)
        data = files.take(name) if files is not None else None
        if data is not None:
            atomic.write_bytes(out / name, data)
        else:
            write(out / name)

    with stage("writing the files"), atomic.folder(final, owned=OUTPUT_FILES + TERRAIN_FILES) as out, \
            _fsynced_together(out):
        # this process's own files first (report.json with the route rows encoded ahead, the map
        # page), then what the children made meanwhile: a child still writing (route.kml of the
        # corridor's 70,003 slots) is waited for after this process's work, not before it
        rows = files.route_rows(res.report) if files is not None else None
        res.report_text = report_json(res.report, encoded={("route",): rows} if rows is not None else None)
        atomic.write_text(out / "report.json", res.report_text + "\n")
        if plots:
            from .formats.html import write_mission_html  # the map page (docs/pictures.md)

            write_mission_html(out / "mission.html", res.mission, scenario=res.scenario, check=res.check,
                               route=res.route, report=res.report)
        # the pictures drawn ahead are taken; drawn here when they were not, or the child did
        # not draw them (so an error is raised here, the sequential way)
        if plots:
            png = picture.take("plan.png") if ahead else None
            if png is not None:
                atomic.write_bytes(out / "plan.png", png)
            else:
                get_planner(res.planner).plot(res.scenario, res.route, out / "plan.png")
        if terrain:
            png = picture.take("terrain.png") if ahead else None
            if png is not None:
                atomic.write_bytes(out / "terrain.png", png)
            else:
                from .formats.terrain_png import write_terrain_png

                write_terrain_png(out / "terrain.png", res.scenario, route=res.route,
                                  playback=res.check.playback if res.check is not None else None)
        # (the writers looked up only when needed: their modules, xml.etree's too, stay unimported
        # in this process when the child wrote the files)
        put("mission.waypoints", lambda p: formats.write_mission(res.mission, p))
        put("mission.plan", lambda p: formats.write_mission(res.mission, p))
        put("route.geojson", lambda p: formats.write_route_geojson(p, res.mission, route=res.route,
                                                                   scenario=res.scenario, start_time=start))
        put("route.kml", lambda p: formats.write_route_kml(p, res.mission, route=res.route, scenario=res.scenario,
                                                           start_time=start))
    names = ("mission.waypoints", "mission.plan", "route.geojson", "route.kml", "plan.png", "report.json",
             "mission.html") + (TERRAIN_FILES if plots and res.scenario.terrain is not None else ())
    return [final / name for name in names if plots or name not in PICTURE_FILES]
