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


def fork_child(target, payload, name: str):
    """(process, this end of a duplex pipe): ``target(payload, child_end, parent_pid)`` started in
    a forked daemon process (multiprocessing's "fork": the child has the payload without a copy
    or a pickle). SIGINT is blocked while it starts, so a Ctrl-C waits until the child is known;
    whatever fails or interrupts the start leaves no child and no pipe behind and is raised
    (OSError / ValueError: no second process; the caller goes on with one)."""
    import multiprocessing

    from .drawahead import _block_sigint, _restore_sigmask, _stop

    proc = parent_end = child_end = None
    try:
        ctx = multiprocessing.get_context("fork")
        parent_end, child_end = ctx.Pipe(duplex=True)
        proc = ctx.Process(target=target, args=(payload, child_end, os.getpid()), name=name, daemon=True)
        mask = _block_sigint()
        try:
            proc.start()
            child_end.close()
        finally:
            _restore_sigmask(mask)
        return proc, parent_end
    except BaseException:   # (a Ctrl-C raised at the unmask too: no child left behind)
        for end in (parent_end, child_end):
            if end is not None:
                end.close()
        if proc is not None and proc.pid is not None:
            _stop(proc, 0.0)
        raise
