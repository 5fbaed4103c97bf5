"""The `groundplanner` command line: a thin click group.

Each command lives in groundplanner/commands/<name>.py and exposes a click command called
``command``; this module discovers them, sets up logging and maps GroundPlannerError subclasses
to exit codes (1 infeasible / NO-GO, 2 bad input, 3 link failure).
"""

from __future__ import annotations

import importlib
import logging
import pkgutil
import sys

import click

from . import __version__, commands
from .errors import GroundPlannerError


class _Group(click.Group):
    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except GroundPlannerError as err:
            click.echo(f"error: {err}", err=True)
            sys.exit(err.exit_code)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="groundplanner")
@click.option("-v", "--verbose", count=True, help="More log output (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
def main(verbose: int, quiet: bool) -> None:
    """Energy-aware MAVLink mission planning for delivery drones.

    \b
    Example:
      groundplanner plan                      # plan the bundled default, write ./groundplanner-out/
      groundplanner plan --mission wu2025-corridor --planner corridor
      groundplanner check groundplanner-out/mission.waypoints --mission li2022-urban
    """
    level = logging.ERROR if quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s: %(message)s", force=True)


for _info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
    if _info.name.startswith("_"):
        continue
    _mod = importlib.import_module(f"{commands.__name__}.{_info.name}")
    main.add_command(_mod.command)
