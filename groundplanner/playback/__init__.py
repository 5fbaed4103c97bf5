"""Point-mass playback and the pre-flight check: fly a mission's items, price the energy, check
clearance, and give GO / NO-GO. Reads only mission items and the scenario, never planner internals.
"""

from .sim import NAV_COMMANDS, Note, SimState, Simulator, command_name

__all__ = ["Simulator", "SimState", "Note", "NAV_COMMANDS", "command_name"]
