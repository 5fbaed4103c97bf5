"""`groundplanner plan`: the main job — plan, build the mission, check it, write the files."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from ..atomic import check_output_dir
from ..errors import InfeasibleError
from ..progress import Stages
from ._common import resolve_scenario, scenario_options


# the columns printed for the zones planner's per-zone table (all of them are in report.json)
ZONE_COLUMNS = ("height_m", "searched", "feasible", "horizontal_length_m", "horizontal_power_w", "horizontal_energy_j",
                "takeoff_energy_j", "landing_energy_j", "total_energy_j", "ramp_energy_j", "route_energy_j",
                "energy_lower_bound_j",
                "offset", "offset_length_tolerance_pct", "paper_length_m", "selected")


def _route_leaves_out(report: dict) -> str:
    """What the route's energy leaves out that the planner-vs-playback line adds (the delivery
    hover, the descent onto the pad, spool on the ground ...), so the figure says what it includes."""
    pvp = report.get("playback_vs_planner") if isinstance(report, dict) else None
    added = [a.get("what") for a in (pvp or {}).get("planner_added") or [] if isinstance(a, dict) and a.get("what")]
    return ("; without " + ", ".join(added) + ", added in the comparison below") if added else ""


def _print_table(rows: list[dict]) -> None:
    if not rows:
        return
    cols = [c for c in rows[0] if not isinstance(rows[0][c], (dict, list))]
    if any(all(c in r for c in ("height_m", "feasible", "horizontal_length_m")) for r in rows):
        # (a zone not searched, or without a route, has no lengths: columns from every row)
        cols = [c for c in ZONE_COLUMNS if any(c in r for r in rows)]
    width = {c: max(len(c), *(len(_fmt(r.get(c))) for r in rows)) for c in cols}
    click.echo("  ".join(c.rjust(width[c]) for c in cols))
    for r in rows:
        click.echo("  ".join(_fmt(r.get(c)).rjust(width[c]) for c in cols))


#: the youngest generation's collection threshold while `plan` runs (CPython's default is 700)
GC_GEN0_THRESHOLD = 10_000


class _FewerCollections:
    """Fewer garbage collections while `plan` runs. No collection while the libraries are
    imported (each full collection walks every object made so far); then ``freeze``: everything
    imported (numpy, scipy, shapely, pyproj, the planner ...: about 400,000 objects) moves to the
    permanent generation (gc.freeze), which no collection traverses again, and the youngest
    generation is collected every GC_GEN0_THRESHOLD allocations instead of 700. The corridor plan
    at N = 1000 spent 0.13 s of its CPU in ~400 collections, three of them full ones over every
    imported object; 0.01 s with this. Cycles are still collected, a little later. The frozen
    objects are not written by a collection in the forked children either (drawahead.py), so
    their pages stay shared. On exit the collector is as before (unfrozen, the old thresholds):
    an in-process caller (CliRunner, a test) keeps no frozen garbage.

    At interpreter exit everything is frozen again (``_freeze_at_exit``, an atexit handler):
    the interpreter's own collections while it tears down (finalize_modules) otherwise walk
    every object of numpy, scipy, shapely, pyproj and the plan once more, 0.15-0.25 s of CPU
    after the last file was written and the last line printed, on the command's critical path
    (the corridor at N = 1000: 0.04 s of teardown with it)."""

    def __enter__(self) -> "_FewerCollections":
        import gc

        _register_freeze_at_exit()
        self._enabled, self._threshold = gc.isenabled(), gc.get_threshold()
        gc.disable()
        return self

    def freeze(self) -> None:
        import gc

        gc.freeze()
        g0, g1, g2 = self._threshold
        gc.set_threshold(max(g0, GC_GEN0_THRESHOLD), g1, g2)
        gc.enable()

    def __exit__(self, *exc) -> None:
        import gc

        gc.unfreeze()
        gc.set_threshold(*self._threshold)
        (gc.enable if self._enabled else gc.disable)()


_exit_freeze_registered = False


def _freeze_at_exit() -> None:
    """atexit: the young generations collected (recent garbage still finalised, e.g. a file in a
    reference cycle flushed and closed), then every object frozen, so that the interpreter's
    shutdown collections skip what the command imported and made (_FewerCollections). Runs
    before logging's and multiprocessing's exit handlers (registered earlier, atexit runs last
    in first out), which work as before; nothing is frozen while the process still runs."""
    import gc

    gc.collect(1)
    gc.freeze()


def _register_freeze_at_exit() -> None:
    global _exit_freeze_registered
    if not _exit_freeze_registered:
        import atexit

        atexit.register(_freeze_at_exit)
        _exit_freeze_registered = True


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.2f}"
    return "" if v is None else str(v)


@click.command("plan")
@scenario_options
@click.option("--planner", type=click.Choice(["zones", "corridor"]), help="Planner (default: the order's, else zones).")
@click.option("--clearance", type=float, metavar="M", help="Horizontal clearance from buildings (overrides the order).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("groundplanner-out"), show_default=True, help="Output folder.")
@click.option("--json", "as_json", is_flag=True, help="Print report.json to stdout.")
@click.option("--method", type=click.Choice(["exact", "voronoi"]), help="zones: exact (default) or the paper's Voronoi method.")
@click.option("--flight-height", type=float, metavar="H", help="zones: plan only the zone flying at H m.")
@click.option("--obstacles", type=click.Choice(["auto", "circles", "footprints"]), help="zones: obstacle shape.")
@click.option("--offset", type=click.Choice(["auto", "round", "mitre"]),
              help="zones: clearance offset of footprints: round (circumscribed, within 0.05 % of the round "
                   "offset), mitre (fewer vertices, longer routes) or auto (default: round up to 2,000 "
                   "buildings, mitre beyond).")
@click.option("--level-reference", type=click.Choice(["amsl", "agl"]),
              help="zones: a height zone is a constant AMSL level (amsl) or a height above the ground "
                   "under the vehicle, terrain following (agl); default: the order's level_reference, "
                   "else amsl (the same on flat ground; docs/terrain.md).")
@click.option("--length-scale", type=float, metavar="K", help="zones: scale path lengths (Table 10: 10).")
@click.option("--slots", type=int, metavar="N", help="corridor: time slots per segment (default 100).")
@click.option("--mission-time", type=float, metavar="S", help="corridor: mission time (overrides the order).")
@click.option("--solver", help="corridor: QCP solver (clarabel, ecos, scs, osqp, piqp, ...).")
@click.option("--fill-time", type=click.Choice(["pad", "hover", "early", "paper"]),
              help="corridor: a mission time longer than the energy-optimal one: pad (default: wait on "
                   "the pickup pad, then fly the energy-optimal profile), hover (fly it, then hover at the "
                   "end point), early (fly it, arrive early), paper (Wu et al.'s fixed-time QCP).")
@click.option("--max-items", type=int, metavar="N", help="Mission item limit (default: the vehicle's).")
@click.option("--speed-tolerance", type=float, metavar="MPS", default=0.5, show_default=True,
              help="Emit DO_CHANGE_SPEED where the planned speed changes by more than this.")
@click.option("--simplify-tolerance", type=float, metavar="M", default=1.0, show_default=True,
              help="Merge nearly collinear waypoints within this distance (never closer to a building).")
@click.option("--altitude-frame", type=click.Choice(["relative", "amsl", "terrain"]), default="relative",
              show_default=True,
              help="Item altitudes above home (frame 3), AMSL (frame 0) or above terrain (frame 10; see docs/terrain.md).")
@click.option("--no-check", is_flag=True, help="Skip the pre-flight playback check.")
@click.option("--continue-after-land", is_flag=True,
              help="The ArduPilot vehicle has MIS_OPTIONS bit 2 (ContinueAfterLand) set, so a land delivery "
                   "with a return leg takes off again after the landing (NO-GO without it).")
@click.option("--confidence", type=float, default=0.95, show_default=True, metavar="P",
              help="Check: decide on the energy at this confidence (the vehicle's calibrated margin).")
def command(mission, order, buildings, planner, clearance, out_dir, as_json, method, flight_height,
            obstacles, offset, level_reference, length_scale, slots, mission_time, solver, fill_time, max_items, speed_tolerance,
            simplify_tolerance, altitude_frame, no_check, continue_after_land, confidence) -> None:
    """Plan a delivery and write the mission files, report and picture into OUT.

    With no arguments it plans the bundled default (li2022-urban) into ./groundplanner-out/:
    mission.waypoints, mission.plan, route.geojson, route.kml, report.json, plan.png and
    mission.html (the offline map page).
    Exit 0 GO, 1 infeasible or NO-GO (files are still written for a NO-GO), 2 bad input.

    \b
    Example:
      groundplanner plan
      groundplanner plan --mission li2022-urban --method voronoi --clearance 0 --out out-voronoi
      groundplanner plan --mission wu2025-corridor --planner corridor --slots 200 --json
      groundplanner plan --order order.toml --buildings city.geojson --out today/
    """
    with _FewerCollections() as gc_policy:
        # the heavy libraries come with these, here and not at import, so `plan --help` starts fast
        # (no garbage collection meanwhile: _FewerCollections); scipy's numpy namespace first,
        # without numpy's f2py, testing, ma ... (_lazy.import_scipy_array_api: ~0.09 s)
        from .._lazy import import_scipy_array_api

        import_scipy_array_api()
        from ..pipeline import plan_scenario, report_json, with_clearance, write_outputs
        from ..playback.margin import check_confidence

        check_confidence(confidence)
        check_output_dir(out_dir)          # before the planning work, not after it
        level = logging.getLogger().getEffectiveLevel()
        # a stage still running after 2 s gets a line on stderr (a big city, a long solve); not with -q
        stages = Stages(lambda msg: click.echo(msg, err=True), enabled=level <= logging.WARNING)
        with stages.stage("reading the scenario"):
            sc = resolve_scenario(mission, order, buildings)
            sc = with_clearance(sc, clearance)
        name = planner or sc.order.planner
        from ..planners import get_planner

        get_planner(name)               # the planner's libraries (scipy.sparse, clarabel, ...) too
        gc_policy.freeze()
        opts: dict = {}
        if name == "zones":
            for k, v in (("method", method), ("flight_height_m", flight_height), ("obstacles", obstacles),
                         ("offset", offset), ("level_reference", level_reference), ("length_scale", length_scale)):
                if v is not None:
                    opts[k] = v
        else:
            for k, v in (("slots", slots), ("mission_time_s", mission_time), ("solver", solver),
                         ("fill_time", fill_time)):
                if v is not None:
                    opts[k] = v
            # stage-by-stage progress on stderr (the solve and time searches take seconds); with -v
            # the same lines come through logging, with -q nothing extra is printed; --json keeps
            # them (stdout holds only the report)
            if logging.INFO < level <= logging.WARNING:
                opts["progress"] = lambda msg: click.echo(f"  {msg}", err=True)
        mopts = {"speed_tolerance_mps": speed_tolerance, "simplify_tolerance_m": simplify_tolerance}
        if max_items is not None:
            mopts["max_items"] = max_items
        res = plan_scenario(sc, planner=name, planner_options=opts, check=not no_check, mission_options=mopts,
                            confidence=confidence, stage=stages.stage, altitude_frame=altitude_frame,
                            continue_after_land=continue_after_land,
                            draw_ahead=True)     # plan.png on the second core meanwhile (drawahead.py)
        paths = write_outputs(res, out_dir, stage=stages.stage)
        if as_json:
            click.echo(res.report_text if res.report_text is not None else report_json(res.report))
        else:
            click.echo(f"{sc.name}: planner {name}, vehicle {sc.vehicle.name}")
            _print_table(list(res.route.table))
            fh = res.route.flight_height_m
            click.echo(f"route: {res.route.length_m:.1f} m"
                       + (f" at {fh:g} m" if fh is not None else "")
                       + (" above the ground (terrain following)" if res.route.extras.get("level_reference") == "agl"
                          else "")
                       + f", {res.route.duration_s:.1f} s, {res.route.energy_j / 1000:.2f} kJ (planner"
                       + _route_leaves_out(res.report) + "), "
                       f"{len(res.mission.items)} mission items")
            ft = res.route.extras.get("fill_time")
            if ft and ft.get("fill_s", 0) > 0:
                what = {"pad": f"waits {ft['pad_wait_s']:.1f} s on the pickup pad, disarmed (0 J), before the "
                               "mission starts",
                        "hover": f"hovers {ft['hover_s']:.1f} s at the end point ({ft['hover_energy_j'] / 1000:.2f} kJ, "
                                 "included)",
                        "early": f"arrives {ft['fill_s']:.1f} s early"}.get(ft["mode"], "")
                click.echo(f"mission time {ft['mission_time_s']:.1f} s: flies the energy-optimal "
                           f"{ft['flight_time_s']:.1f} s and {what} (--fill-time {ft['mode']})")
                st = res.report.get("scheduled_start")
                if st:
                    click.echo(f"scheduled start: {st['instruction']}")
            ex = res.route.extras
            if res.route.planner == "corridor" and ex.get("min_feasible_time_s") is not None:
                click.echo(f"minimum mission time {ex['min_feasible_time_s']:.1f} s, energy-optimal "
                           f"{ex.get('energy_optimal_time_s', float('nan')):.1f} s")
            if res.check is not None:
                c = res.report.get("check", {})
                click.echo(f"check: {res.check.verdict}"
                           + (f" — playback {c.get('energy_j', 0) / 1000:.2f} kJ, {c.get('duration_s', 0):.1f} s"
                              if c.get("energy_j") is not None else ""))
                if c.get("energy_at_confidence_j") is not None:
                    click.echo(f"  energy at {100 * c['confidence']:g} % confidence "
                               f"{c['energy_at_confidence_j'] / 1000:.2f} kJ ({c['margin_source']})")
                elif c.get("confidence") is not None:
                    click.echo("  energy margin unknown (the vehicle has no calibration from flight logs)")
                pvp = res.report.get("playback_vs_planner")
                if pvp:
                    click.echo(pvp_line(pvp))
                ra = getattr(res.check, "rtl_altitude", None)
                if ra:
                    from ..playback.verdict import rtl_altitude_line

                    click.echo(f"  {rtl_altitude_line(ra)}")
            if res.check is not None:
                for w in getattr(res.check, "warnings", []) or []:
                    click.echo(f"warning: {w}", err=True)
                for r in getattr(res.check, "reasons", []) or []:
                    click.echo(f"  - {r}")
            click.echo(f"wrote {', '.join(p.name for p in paths)} to {out_dir}/")
        if res.check is not None and res.check.verdict != "GO":
            reasons = "; ".join(getattr(res.check, "reasons", []) or []) or "NO-GO"
            raise InfeasibleError(f"NO-GO: {reasons}")


def pvp_line(pvp: dict) -> str:
    """The playback-vs-planner line, with both figures compared and what the planner's figure adds
    to the route's (delivery hover, descent onto the pad), so the percentages can be traced."""
    added = [a for a in pvp.get("planner_added") or [] if a.get("energy_j") or a.get("duration_s")]
    inc = "".join(f" + {a['what']} {a['energy_j'] / 1000:.2f} kJ, {a['duration_s']:.1f} s" for a in added)
    d_pct = pvp.get("duration_diff_pct")
    return (f"playback vs planner ({pvp['span']}): playback {pvp['playback_energy_j'] / 1000:.2f} kJ, "
            f"{pvp['playback_duration_s']:.1f} s; planner {pvp['planner_energy_j'] / 1000:.2f} kJ, "
            f"{pvp['planner_duration_s']:.1f} s"
            + (f" (route {pvp['planner_route_energy_j'] / 1000:.2f} kJ{inc})" if added else "")
            + f": energy {pvp['energy_diff_pct']:+.2f} %"
            + (f", duration {d_pct:+.2f} %" if d_pct is not None else ""))
