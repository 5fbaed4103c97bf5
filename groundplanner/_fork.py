"""When a command may use a second, forked process (the zones planner's zone loop and the
corridor planner's solves ahead): one rule, so both planners decide alike."""

from __future__ import annotations

import os
import sys


def second_process_allowed(env_switch: str, busy_load_per_core: float,
                           refused: str | None = None) -> tuple[bool, str]:
    """(whether a second, forked process may run; why not).

    No when the environment variable ``env_switch`` asks for one process (0, 1, no, false, off),
    when the caller has its own reason (``refused``), on a platform without a safe fork (Windows,
    macOS), in a process started by multiprocessing (a pool's worker: the pool already uses every
    core), with one usable core, or on a busy machine (the 1-minute load average above
    ``busy_load_per_core`` per core) unless ``env_switch`` is 2."""
    asked = os.environ.get(env_switch, "auto").strip().lower()
    if asked in ("0", "1", "no", "false", "off"):
        return False, f"{env_switch} asks for one process"
    if refused:
        return False, refused
    if os.name != "posix" or sys.platform == "darwin":
        return False, "no safe fork on this platform"
    import multiprocessing

    if multiprocessing.current_process().daemon or multiprocessing.parent_process() is not None:
        return False, "a process started by multiprocessing (a pool's worker)"
    if "fork" not in multiprocessing.get_all_start_methods():
        return False, "no fork start method"
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    if cores < 2:
        return False, "one core"
    if asked != "2":
        try:
            load = os.getloadavg()[0]
        except (AttributeError, OSError):
            load = 0.0
        if load > busy_load_per_core * cores:
            return False, f"a busy machine (load average {load:.1f} on {cores} cores)"
    return True, ""
