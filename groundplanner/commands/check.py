"""`groundplanner check`: fly any mission's items in its scenario and give GO / NO-GO."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import InfeasibleError, InputError
from ..formats import read_mission
from ..scenario import load_order, mission_names
from ._common import resolve_scenario


def _report_scenario(path: Path, buildings: Path | None):
    """The scenario a pipeline report.json names (bundled mission, else its order file), or None."""
    if path.suffix.lower() != ".json":
        return None
    try:
        root = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None  # read_mission reports the file's own problem
    sc = root.get("scenario") if isinstance(root, dict) else None
    if not isinstance(sc, dict):
        return None
    name, source = sc.get("name"), sc.get("source")
    if isinstance(name, str) and name in mission_names():
        return resolve_scenario(name, None, buildings)
    if isinstance(source, str) and source:
        src = Path(source)
        if not src.is_absolute():
            src = (path.parent / src) if (path.parent / src).is_file() else src
        if src.is_file():
            return load_order(src, buildings=buildings)
    return None


def load_inputs(mission_path: Path, order: Path | None, mission_name: str | None, buildings: Path | None):
    """(Mission, Scenario) for the check and simulate commands: the mission file, and the scenario
    from --order / --mission, or from the report.json itself."""
    mission = read_mission(mission_path)
    scenario = resolve_scenario(mission_name, order, buildings, default=False)
    if scenario is None:
        scenario = _report_scenario(mission_path, buildings)
    if scenario is None:
        raise InputError("no scenario to check against: give --order ORDER or --mission NAME "
                         f"(bundled: {', '.join(mission_names())})", where=str(mission_path))
    return mission, scenario


def battery_for(scenario, battery_wh: float | None, reserve: float | None):
    """The vehicle's battery with --battery-wh / --reserve applied."""
    bat = scenario.vehicle.battery
    if battery_wh is None and reserve is None:
        return bat
    if battery_wh is not None and not battery_wh > 0:
        raise InputError(f"battery capacity must be > 0 Wh, got {battery_wh}", where="--battery-wh")
    if reserve is not None and not 0 <= reserve < 1:
        raise InputError(f"reserve must be a fraction in [0, 1), got {reserve}", where="--reserve")
    try:
        return bat.replace(capacity_wh=battery_wh, reserve_fraction=reserve)
    except InputError as err:
        raise InputError(err.message, where="--battery-wh/--reserve") from None


def mission_arguments(f):
    f = click.option("--buildings", type=click.Path(dir_okay=False, path_type=Path),
                     help="Buildings GeoJSON (overrides the order's).")(f)
    f = click.option("--mission", "mission_name", metavar="NAME",
                     help="Check against a bundled mission's scenario (groundplanner missions).")(f)
    f = click.option("--order", type=click.Path(dir_okay=False, path_type=Path),
                     help="Check against this order TOML's scenario.")(f)
    f = click.argument("mission_path", metavar="MISSION", type=click.Path(dir_okay=False, path_type=Path))(f)
    return f


@click.command("check")
@mission_arguments
@click.option("--battery-wh", type=float, help="Battery capacity in Wh (default: the vehicle preset's).")
@click.option("--reserve", type=float, help="Reserve fraction of the capacity kept at landing (e.g. 0.2).")
@click.option("--dt", "dt_s", type=float, default=0.1, show_default=True, help="Playback time step (s).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the playback picture (PNG).")
@click.option("--confidence", type=float, default=0.95, show_default=True, metavar="P",
              help="Decide on the energy at this confidence, from the vehicle's calibrated margin "
                   "(groundplanner calibrate); without a calibration the margin is unknown.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON instead of the table.")
def command(mission_path, order, mission_name, buildings, battery_wh, reserve, dt_s, plot_path, confidence,
            as_json) -> None:
    """Fly MISSION (.waypoints, .plan or report.json) as an autopilot would and judge it: per-leg
    distance, time, energy and state of charge, totals, reserve margin, point of no return, and
    GO or NO-GO with every reason. Exit 0 for GO, 1 for NO-GO, 2 for bad input.

    \b
    Example:
      groundplanner check groundplanner-out/mission.waypoints --mission li2022-urban
      groundplanner check groundplanner-out/report.json --battery-wh 5 --json
      groundplanner check mission.plan --order m100-order.toml --confidence 0.99
    """
    from ..playback import check, plot_playback
    from ..playback.margin import check_confidence

    if not (dt_s > 0 and dt_s <= 5):
        raise InputError(f"time step must be in (0, 5] s, got {dt_s}", where="--dt")
    check_confidence(confidence)
    mission, scenario = load_inputs(mission_path, order, mission_name, buildings)
    battery = battery_for(scenario, battery_wh, reserve)
    res = check(mission, scenario, battery=battery, dt_s=dt_s, confidence=confidence)
    if plot_path is not None:
        plot_playback(res.playback, scenario, plot_path, check=res)
    if as_json:
        click.echo(json.dumps({"mission": str(mission_path), "scenario": scenario.name, **res.to_dict()},
                              indent=1, default=float))
    else:
        click.echo(f"{mission_path}: {len(mission.items)} items in scenario {scenario.name} "
                   f"(vehicle {scenario.vehicle.name})")
        click.echo(res.table())
    if not res.go:
        raise InfeasibleError(f"NO-GO: {len(res.reasons)} reason(s); first: {res.reasons[0]}")
