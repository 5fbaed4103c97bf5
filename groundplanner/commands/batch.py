"""`groundplanner batch`: plan and check many orders in parallel (process pool or Dask)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from ..errors import InputError
from ..scenario.missions import DEFAULT_MISSION, mission_order_path

_MAX_REASONS_SHOWN = 10


class _Bar:
    """One stderr progress line: done / failed / remaining and throughput, redrawn in place on a
    terminal, printed about every 5 s otherwise (logs, CI)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.last = 0.0
        self.width = 0

    def __call__(self, p) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        final = p.remaining == 0
        if not self.tty and not final and now - self.last < 5.0:
            return
        self.last = now
        n = 30
        fill = int(n * p.done / p.total) if p.total else n
        line = (f"[{'#' * fill}{'-' * (n - fill)}] {p.done}/{p.total} done, {p.failed} failed, "
                f"{p.remaining} remaining, {p.orders_per_s:.2f} orders/s, {p.elapsed_s:.0f} s"
                + (f", last {p.last_id} {p.last_status}" if p.last_id else ""))
        if self.tty:
            click.echo("\r" + line.ljust(self.width), nl=False, err=True)
            self.width = len(line)
            if final:
                click.echo("", err=True)
        else:
            click.echo(line, err=True)

    def close(self) -> None:
        if self.enabled and self.tty and self.width:
            click.echo("", err=True)
            self.width = 0


@click.command("batch")
@click.argument("orders", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output folder: DIR/<order id>/ per order, DIR/summary.csv and summary.json.")
@click.option("--buildings", type=click.Path(dir_okay=False, path_type=Path),
              help="Buildings GeoJSON shared by all orders (default: the base order's / each TOML order's).")
@click.option("--base-order", type=click.Path(dir_okay=False, path_type=Path),
              help="Order TOML giving what table rows do not carry (origin, area, clearances, wind, delivery).")
@click.option("--mission", metavar="NAME", help=f"A bundled mission as the base order (default {DEFAULT_MISSION}).")
@click.option("--workers", type=click.IntRange(min=1), help="Worker processes (default: CPU count).")
@click.option("--dask", "dask_mode", type=click.Choice(["local"]), help="Run on a Dask LocalCluster on 127.0.0.1.")
@click.option("--scheduler", metavar="ADDRESS", help="Run on an existing Dask scheduler, e.g. tcp://host:8786.")
@click.option("--chunk-size", type=click.IntRange(min=1), help="Orders per task (default: 1 on the local pool; Dask: ~4 tasks per worker, <= 8).")
@click.option("--no-resume", is_flag=True, help="Re-plan every order even if DIR/<id>/ is complete.")
@click.option("--planner", type=click.Choice(["zones", "corridor"]), help="Planner for every order (default: each order's).")
@click.option("--clearance", type=float, metavar="M", help="Horizontal clearance from buildings (overrides the orders).")
@click.option("--method", type=click.Choice(["exact", "voronoi"]), help="zones: exact (default) or the paper's Voronoi method.")
@click.option("--flight-height", type=float, metavar="H", help="zones: plan only the zone flying at H m.")
@click.option("--obstacles", type=click.Choice(["auto", "circles", "footprints"]), help="zones: obstacle shape.")
@click.option("--offset", type=click.Choice(["auto", "round", "mitre"]),
              help="zones: clearance offset of footprints: auto (default: round up to 2,000 buildings, "
                   "mitre beyond), round or mitre (see plan --help).")
@click.option("--slots", type=int, metavar="N", help="corridor: time slots per segment.")
@click.option("--solver", help="corridor: QCP solver.")
@click.option("--fill-time", type=click.Choice(["pad", "hover", "early", "paper"]),
              help="corridor: use of a mission time longer than the energy-optimal one (default pad).")
@click.option("--max-items", type=int, metavar="N", help="Mission item limit (default: the vehicle's).")
@click.option("--speed-tolerance", type=float, metavar="MPS",
              help="Emit DO_CHANGE_SPEED where the planned speed changes by more than this (as plan).")
@click.option("--simplify-tolerance", type=float, metavar="M",
              help="Merge nearly collinear waypoints within this distance (as plan).")
@click.option("--no-check", is_flag=True, help="Skip the playback check (status 'planned', no verdict).")
@click.option("--plots", type=click.Choice(["none", "nogo", "all"]), default="nogo", show_default=True,
              help="Which orders get plan.png and mission.html: NO-GO orders only, all or none.")
@click.option("--continue-after-land", is_flag=True,
              help="Every ArduPilot vehicle has MIS_OPTIONS bit 2 (ContinueAfterLand) set: a mission that "
                   "lands and takes off again continues after the landing (NO-GO without it; see docs/playback.md).")
@click.option("--no-progress", is_flag=True, help="No progress line on stderr.")
@click.pass_context
def command(ctx, orders, out_dir, buildings, base_order, mission, workers, dask_mode, scheduler, chunk_size,
            no_resume, planner, clearance, method, flight_height, obstacles, offset, slots, solver, fill_time,
            max_items, speed_tolerance, simplify_tolerance, no_check, plots, continue_after_land, no_progress) -> None:
    """Plan, build and check every order of ORDERS, as `plan` does, in parallel.

    ORDERS: order TOML files, folders of them, or CSV / JSON tables (one row per order; columns in
    docs/batch.md) whose rows take everything else from the base order (--base-order FILE or
    --mission NAME, default li2022-urban). Outputs: DIR/<id>/ (plan's files) per planned order and
    DIR/summary.csv, DIR/summary.json; the pictures (plan.png, mission.html) only for NO-GO
    orders unless --plots all. A bad row or an order without a route is reported and the
    others go on. Re-running with the same DIR skips finished orders. Exit 0 every order GO,
    1 any NO-GO / no route, 2 any bad input, 130 interrupted (Ctrl-C; finished orders are kept).

    \b
    Example:
      groundplanner batch missions/li2022-urban/orders.csv --out fleet/ --workers 2
      groundplanner batch today/*.toml --buildings city.geojson --out today-out/
      groundplanner batch orders.csv --base-order base.toml --out fleet/ --dask local
      groundplanner batch orders.csv --mission li2022-urban --out fleet/ --scheduler tcp://scheduler.example.org:8786
    """
    from .._lazy import import_scipy_array_api

    import_scipy_array_api()   # before scipy (the planners, in the forked workers too): _lazy.py
    from ..atomic import check_output_dir
    from ..batch import BatchInterrupted, BatchOptions, dask_client, read_orders, run_batch
    from ..batch.orders import needs_base
    from ..scenario.order import load_order

    check_output_dir(out_dir)

    if dask_mode and scheduler:
        raise InputError("give --dask local or --scheduler, not both", where="options")
    if mission and base_order:
        raise InputError("give --mission or --base-order, not both", where="options")
    base = None
    if needs_base(orders):  # TOML orders are complete: no base order to load (nor to misread)
        base_path = base_order if base_order is not None else mission_order_path(mission or DEFAULT_MISSION)
        base = load_order(base_path, buildings=buildings, name=None if base_order else (mission or DEFAULT_MISSION))
    zones_opts = {k: v for k, v in (("method", method), ("flight_height_m", flight_height),
                                    ("obstacles", obstacles), ("offset", offset)) if v is not None}
    corr_opts = {k: v for k, v in (("slots", slots), ("solver", solver), ("fill_time", fill_time))
                 if v is not None}
    if clearance is not None and not (clearance >= 0):
        raise InputError(f"clearance must be a number >= 0 m, got {clearance}", where="--clearance")
    mission_opts = {k: v for k, v in (("max_items", max_items), ("speed_tolerance_mps", speed_tolerance),
                                      ("simplify_tolerance_m", simplify_tolerance)) if v is not None}
    options = BatchOptions(planner=planner, zones_options=zones_opts, corridor_options=corr_opts,
                           check=not no_check, clearance_m=clearance, mission_options=mission_opts,
                           plots=plots, continue_after_land=continue_after_land)
    order_set = read_orders(orders, base, buildings=buildings)
    quiet = ctx.find_root().params.get("quiet", False)
    bar = _Bar(enabled=not (no_progress or quiet))
    try:
        if dask_mode or scheduler:
            _quiet_dask_logs()
            with dask_client(scheduler=scheduler, local_workers=workers) as client:
                result = run_batch(order_set, out_dir, options, engine="dask", client=client,
                                   workers=workers, chunk_size=chunk_size, resume=not no_resume, progress=bar)
        else:
            result = run_batch(order_set, out_dir, options, engine="pool", workers=workers,
                               chunk_size=chunk_size, resume=not no_resume, progress=bar)
    except BatchInterrupted as intr:
        bar.close()
        r = intr.result
        click.echo(f"interrupted: {r.counts.get('planned_now', 0)} orders planned this run, "
                   f"{r.counts.get('not-run', 0)} not run; summary in {out_dir}/summary.csv "
                   f"(re-run the same command to resume)", err=True)
        ctx.exit(130)
    bar.close()
    _print_result(result, out_dir)
    ctx.exit(result.exit_code)


def _quiet_dask_logs() -> None:
    """distributed sets its loggers to INFO on import; keep them at our level (-v shows them)."""
    import logging

    import distributed  # noqa: F401  (configures its loggers)

    level = logging.getLogger().getEffectiveLevel()
    if level > logging.INFO:
        for name in ("distributed", "tornado"):
            logging.getLogger(name).setLevel(level)


def _print_result(result, out_dir: Path) -> None:
    c = result.counts
    parts = [f"{c.get(k, 0)} {k}" for k in ("GO", "NO-GO", "no-route", "bad-input", "error", "planned")
             if c.get(k, 0)]
    click.echo(f"{c['orders']} orders: {', '.join(parts) or 'none'}"
               f" ({c['resumed']} resumed, {c['planned_now']} planned in {result.wall_s:.1f} s,"
               f" {result.info['orders_per_s']:.2f} orders/s on {result.info['workers']} {result.info['engine']}"
               f" worker{'s' if result.info['workers'] != 1 else ''})")
    bad = [r for r in result.rows if r["status"] not in ("GO", "planned")]
    for r in bad[:_MAX_REASONS_SHOWN]:
        click.echo(f"  {r['id']}: {r['status']}: {r['reason']}")
    if len(bad) > _MAX_REASONS_SHOWN:
        click.echo(f"  ... {len(bad) - _MAX_REASONS_SHOWN} more in summary.csv")
    click.echo(f"wrote {out_dir}/summary.csv, {out_dir}/summary.json")
