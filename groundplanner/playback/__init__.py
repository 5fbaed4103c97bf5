"""Point-mass playback and the pre-flight check: fly a mission's items, price the energy, check
clearance, and give GO / NO-GO. Reads only mission items and the scenario, never planner internals.

    from groundplanner.playback import Simulator, fly, check, plot_playback
    pb = fly(mission, scenario)              # time series (Playback), .to_csv(path)
    res = check(mission, scenario)           # CheckResult: verdict, reasons, legs, totals
"""

from .commands import NAV_COMMANDS, command_name, item_ref
from .sim import Note, SimState, Simulator
from .track import Playback, fly, make_simulator, scenario_surface
from .verdict import CheckResult, check, clearance_violations, leg_table, point_of_no_return

__all__ = [
    "Simulator", "SimState", "Note", "NAV_COMMANDS", "command_name", "item_ref",
    "Playback", "fly", "make_simulator", "scenario_surface",
    "CheckResult", "check", "clearance_violations", "leg_table", "point_of_no_return",
    "plot_playback",
]


def plot_playback(playback, scenario, path, check=None):
    """Map of the flown track over the buildings, and altitude, speed, power and state of charge
    against time (see groundplanner.playback.plot)."""
    from .plot import plot_playback as _plot

    return _plot(playback, scenario, path, check=check)
