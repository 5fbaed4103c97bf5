"""Solves ahead on the second core (issue 16): the corridor planner's searches in two processes.

The searches of one ``plan`` (planner.min_time_search, then timing.energy_optimal_time) are a
chain: most solves depend on the one before. But once the first candidate's exact threshold
is known (qcp.min_time_exact), the next few solves of the chain are known too, whatever they
answer: the other candidates' verdicts at the bisection's largest probe, the verdicts next to
the threshold, the solve at the predicted minimum time and the energy search's first probe
(planner._min_time_search, ``_predicted_jobs``). ``Ahead.start`` forks ONE second process
(multiprocessing's "fork": it has the problems, the least-time profiles and the solver without
copying them) that solves the later ones of those while this process solves the earlier ones
the sequential way; when the sequential code asks for a problem the second process solved
(the same problem data, the same solve function and the same active-set prediction: the same
key), it takes that answer instead of solving. Clarabel is deterministic for the same data in
the same process image, so the answer is the one this process would have computed, bit for
bit (tests/corridor/test_ahead.py), and so is every decision taken on it: a prediction that
turns out wrong costs the second process's time only (its answer is never asked for).

One process, silently (``may_fork``), where forking is not allowed or not worth it: a process
started by multiprocessing (a batch worker: the pool already uses every core), no fork on the
platform (Windows, macOS), one usable core, GROUNDPLANNER_CORRIDOR_PROCESSES=1, or a busy
machine (the 1-minute load average above BUSY_LOAD_PER_CORE per core; =2 forks whatever the load).

The second process never outlives the search: it exits after its last answer, is ended when
the search ends or fails (planner.plan's ``finally``; Ctrl-C too: it ignores SIGINT), gets
SIGTERM when this process dies (PR_SET_PDEATHSIG), writes nothing to the user's stdout or
stderr (both are /dev/null there, logging off), and is waited for at most WAIT_S per answer
it has started. A second process that fails, dies or is too slow changes nothing: each problem
it did not answer is solved here, the sequential way (an error raised as without it).
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import time

log = logging.getLogger(__name__)

ENV_SWITCH = "GROUNDPLANNER_CORRIDOR_PROCESSES"
#: one process when the 1-minute load average is above this per core (unless
#: GROUNDPLANNER_CORRIDOR_PROCESSES=2): with every core busy the second process gets no core of
#: its own, and its solves only take CPU from the sessions running (the same rule as the zone
#: loop's, planners/zones/parallel.py)
BUSY_LOAD_PER_CORE = 1.5
#: the longest wait for an answer the second process has started (the search's solves at
#: N <= 100 take 0.01-0.1 s), then it is ended and the problem solved here
WAIT_S = 10.0
#: how long the second process may take to exit after being asked to, then after SIGTERM
JOIN_TIMEOUT_S = 2.0
_IN_SECOND_PROCESS = False


def may_fork() -> tuple[bool, str]:
    """(whether this plan may solve ahead in a second, forked process; why not)."""
    from ..._fork import second_process_allowed

    return second_process_allowed(ENV_SWITCH, BUSY_LOAD_PER_CORE,
                                  "this is the second process" if _IN_SECOND_PROCESS else None)


class Ahead:
    """A second process solving ``jobs`` (key, zero-argument callable) in order, and the answers
    it sent. ``take(key)``: (True, answer) for a job of its list it answered (or was answering:
    waited for), else (False, None) and the caller solves (the second process skips the job if
    it has not started it). An answer is ("ok", value) or ("infeasible", message, where): the
    job raised InfeasibleError; any other exception in the second process is no answer."""

    def __init__(self, proc, conn, keys):
        self.proc, self.conn = proc, conn
        self.keys = {k: i for i, k in enumerate(keys)}
        self.answers: dict[int, tuple] = {}
        self.started: set[int] = set()
        self.failed: set[int] = set()
        self.alive = True
        self.stats = {"jobs": len(keys), "taken": 0, "solved_here": 0, "waited_s": 0.0}

    @classmethod
    def start(cls, jobs) -> "Ahead | None":
        """Fork the second process for ``jobs`` (a list of (key, callable)); None when it cannot."""
        if not jobs:
            return None
        from ..._fork import fork_child

        try:
            proc, parent_end = fork_child(_child, [f for _, f in jobs], "groundplanner-corridor-ahead")
        except (OSError, ValueError) as e:
            log.debug("corridor: no second process (%s)", e)
            return None
        return cls(proc, parent_end, [k for k, _ in jobs])

    def _read(self, timeout_s: float) -> bool:
        """Read one message (waiting at most timeout_s); False when none came or the child is gone."""
        from multiprocessing.connection import wait

        if not self.alive:
            return False
        try:
            if not wait([self.conn, self.proc.sentinel], timeout_s):
                return False
            if not self.conn.poll():
                raise EOFError
            msg = self.conn.recv()
        except (EOFError, OSError, TypeError, ValueError, AttributeError, ImportError) as e:
            log.debug("corridor: the second process ended (%s, exit code %s)", type(e).__name__,
                      self.proc.exitcode)
            self.alive = False
            return False
        kind, i = msg[0], msg[1]
        if kind == "end":            # its last job answered: it exits
            self.alive = False
            return False
        if kind == "start":
            self.started.add(i)
        elif kind == "answer":
            self.answers[i] = msg[2]
        elif kind == "failed":       # no answer: solved here
            self.failed.add(i)
        return True

    def take(self, key) -> tuple[bool, tuple | None]:
        i = self.keys.get(key)
        if i is None:
            return False, None
        while self.alive and self._read(0.0):      # what has arrived so far
            pass
        if i not in self.answers and i in self.started and i not in self.failed and self.alive:
            t0 = time.perf_counter()
            deadline = time.monotonic() + WAIT_S
            while i not in self.answers and i not in self.failed and self.alive:
                left = deadline - time.monotonic()
                if left <= 0:
                    log.debug("corridor: the second process's solve timed out; solving here")
                    self.stop(polite=False)
                    break
                self._read(left)
            self.stats["waited_s"] += time.perf_counter() - t0
        if i in self.answers:
            self.stats["taken"] += 1
            return True, self.answers[i]
        if self.alive:
            try:
                self.conn.send(("skip", i))
            except (OSError, ValueError):
                pass
        self.stats["solved_here"] += 1
        return False, None

    def stop(self, polite: bool = True) -> None:
        """End the second process (bounded); its answers read so far stay takeable."""
        if self.proc is None:
            return
        try:
            self.conn.send(("stop", None))
        except (OSError, ValueError):
            pass
        _end(self.proc, polite=polite)
        try:
            self.conn.close()
        except OSError:
            pass
        self.proc = None
        self.alive = False


def _end(proc, polite: bool = True) -> None:
    from ...drawahead import _stop

    _stop(proc, JOIN_TIMEOUT_S if polite else 0.0)


def answer_of(job) -> tuple:
    """Run one job as the second process does: ("ok", value) or ("infeasible", message, where)."""
    from ...errors import InfeasibleError

    try:
        return ("ok", job())
    except InfeasibleError as e:
        return ("infeasible", e.message, e.where)


def _child(jobs, conn, parent_pid: int) -> None:
    """Answer each job in order (skipping those the parent solved itself) until the last, a
    stop or the parent's end; ends with os._exit (nothing of the parent's runs twice)."""
    from ...drawahead import _child_exit, _child_start

    global _IN_SECOND_PROCESS
    code = 1
    _IN_SECOND_PROCESS = True
    try:
        _child_start(parent_pid, lambda *_: os._exit(128 + signal.SIGTERM))
        # nothing of this process reaches the user's terminal
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        sys.stdout = sys.stderr = open(os.devnull, "w")
        logging.disable(logging.CRITICAL)
        skip: set[int] = set()
        for i, job in enumerate(jobs):
            while conn.poll():
                kind, j = conn.recv()
                if kind == "stop":
                    raise SystemExit
                skip.add(j)
            if i in skip:
                continue
            conn.send(("start", i))
            try:
                ans = answer_of(job)
            except Exception:  # noqa: BLE001 - no answer: the parent solves it the sequential way
                conn.send(("failed", i))
                continue
            conn.send(("answer", i, ans))
        conn.send(("end", None))
        code = 0
    except BaseException:  # noqa: BLE001 - the parent solves what is left
        pass
    finally:
        _child_exit(conn, code)
