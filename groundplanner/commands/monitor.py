"""`groundplanner monitor`: watch a flight with fly's live view, commanding nothing."""

from __future__ import annotations

import click

from .fly import _common, run


@click.command("monitor")
@_common
@click.option("--source-system", type=click.IntRange(1, 255), default=254, show_default=True,
              help="Our MAVLink system id (254: beside a ground station on 255).")
@click.option("--source-component", type=click.IntRange(1, 255), default=190, show_default=True)
def command(**kw) -> None:
    """Follow a vehicle as `fly` does (item, distance along the plan, energy against the plan,
    state of charge, energy to finish and to return, point of no return, the decisions fly would
    take as warnings) without sending any command: a second ground station watching. Ends when
    the vehicle disarms after flying, on a lost link (exit 3) or Ctrl-C.

    \b
    Example:
      groundplanner monitor --connect udpout:127.0.0.1:14550 --plan groundplanner-out/report.json
    """
    run(commanding=False, mission_path=None, **kw)
