"""plan.png drawn ahead, on the second core (issue 16).

matplotlib's import and the drawing are about a third of the default ``plan``'s CPU, and they
need only the scenario and the route. ``plan`` (``plan_scenario(..., draw_ahead=True)``) forks a
child process (multiprocessing's "fork" context: the child has the scenario without copying it)
before the planner runs; the child imports matplotlib while the parent plans, then draws
plan.png as soon as the parent hands it the route, while the parent builds the mission, checks
it and writes the other files. ``write_outputs`` takes the finished picture into the output set.

What the user sees stays the same:
- plan.png is the same file (the same drawing code on the same scenario and route).
- A picture the child could not draw (an error, a crash, a kill) is drawn again by the parent
  the sequential way, so a failing plot raises the same error, with the same exit code, at the
  same point, and leaves no file (the output folder is one atomic set, atomic.folder).
- The child draws into a private temp folder (``groundplanner-plan-png-*`` in the system temp);
  the parent copies the bytes into the output set and removes the folder. Nothing of the child
  reaches the output folder unless the whole set is swapped in.
- No child outlives the command: the parent waits for it (bounded: DRAW_TIMEOUT_S, then it is
  killed and the parent draws), cancels it on any error or Ctrl-C (SIGTERM, bounded join, then
  SIGKILL), and on Linux the child gets SIGTERM when the parent dies (PR_SET_PDEATHSIG), removes
  its temp folder and exits. The child ignores SIGINT: Ctrl-C reaches the whole process group,
  and the parent decides.

Sequential (``start`` returns None) where fork is unavailable or unsafe (Windows, macOS), inside a daemonic
process (a batch worker: the pool already uses both cores), or with GROUNDPLANNER_DRAW_AHEAD=0.
"""

from __future__ import annotations

import logging
import os
import pickle
import shutil
import signal
import sys
import tempfile
import weakref
from pathlib import Path

log = logging.getLogger(__name__)

#: the longest wait for the child's picture before it is killed and the parent draws it itself
#: (the corridor plot at N = 10000 took 10-19 s before it was decimated)
DRAW_TIMEOUT_S = 300.0
#: how long an ended child may take to exit after SIGTERM, and again after SIGKILL
JOIN_TIMEOUT_S = 2.0
ENV_SWITCH = "GROUNDPLANNER_DRAW_AHEAD"

_ROUTE_FILE = "route.pickle"
_PICTURE = "plan.png"
_OK = "ok"


def available() -> bool:
    """Whether a picture can be drawn ahead in a forked child here."""
    if os.environ.get(ENV_SWITCH, "1").strip().lower() in ("0", "no", "false", "off"):
        return False
    if os.name != "posix" or sys.platform == "darwin":
        # macOS: system frameworks are not fork-safe (Python's own default there is spawn)
        return False
    import multiprocessing

    if multiprocessing.current_process().daemon:   # a pool's worker may not have children
        return False
    return "fork" in multiprocessing.get_all_start_methods()


class PictureAhead:
    """plan.png of ``planner`` for ``scenario``, drawn in a forked child. ``start`` it before
    planning, ``give_route`` once the route exists, ``take`` the bytes (or None: draw it
    yourself), and ``cancel`` it on every path out (idempotent)."""

    def __init__(self, planner: str, scenario, proc, conn, folder: Path):
        self.planner = planner
        self.scenario = scenario
        self.route = None
        self._proc, self._conn, self._folder = proc, conn, folder
        self._done = False
        # removes the temp folder and ends the child even when nobody calls cancel (an API user
        # who plans with draw_ahead and never writes), at the latest at interpreter exit
        self._finalizer = weakref.finalize(self, _end, proc, conn, folder)

    @classmethod
    def start(cls, planner: str, scenario) -> "PictureAhead | None":
        """Fork the child (it imports matplotlib and waits for the route); None when it cannot be
        started (see ``available``): the caller draws sequentially."""
        if not available():
            return None
        import multiprocessing

        try:
            folder = Path(tempfile.mkdtemp(prefix="groundplanner-plan-png-"))
        except OSError as e:                    # no writable temp folder: draw here
            log.debug("plan.png is drawn in this process: no temp folder for the drawing process (%s)", e)
            return None
        try:
            ctx = multiprocessing.get_context("fork")
            parent_end, child_end = ctx.Pipe(duplex=True)
            proc = ctx.Process(target=_child, args=(planner, scenario, folder, child_end, os.getpid()),
                               name="groundplanner-plan-png", daemon=True)
            proc.start()
        except (OSError, ValueError) as e:      # no fork (out of processes or memory): draw here
            log.debug("plan.png is drawn in this process: cannot fork a drawing process (%s)", e)
            shutil.rmtree(folder, ignore_errors=True)
            return None
        child_end.close()
        return cls(planner, scenario, proc, parent_end, folder)

    def give_route(self, route) -> None:
        """Hand the child the route to draw. Written to the temp folder, not sent down the pipe,
        so the parent never waits for the child to read a large route (corridor N = 10000)."""
        if self._done:
            return
        try:
            data = pickle.dumps(route, protocol=pickle.HIGHEST_PROTOCOL)
            (self._folder / _ROUTE_FILE).write_bytes(data)
            self._conn.send(_ROUTE_FILE)
        except Exception as e:  # noqa: BLE001 - the picture must never fail the plan
            # a route that does not pickle, no space in the temp folder, a child gone: drawn here
            log.debug("plan.png is drawn in this process: the route cannot go to the drawing process (%s)", e)
            self.cancel()
            return
        self.route = route

    def matches(self, planner: str, scenario, route) -> bool:
        return (not self._done and self.route is not None and planner == self.planner
                and scenario is self.scenario and route is self.route)

    def take(self) -> bytes | None:
        """The child's plan.png (waits for it, at most DRAW_TIMEOUT_S), or None when the child did
        not draw it (an error, a crash, too slow): then draw it in this process, which raises the
        error the sequential way. Ends the child either way."""
        if self._done or self.route is None:
            self.cancel()
            return None
        from multiprocessing.connection import wait

        try:
            msg = None
            if wait([self._conn, self._proc.sentinel], DRAW_TIMEOUT_S):
                if self._conn.poll():
                    try:
                        msg = self._conn.recv()
                    except (EOFError, OSError):
                        msg = None
            if msg != _OK:
                log.debug("plan.png is drawn again in this process: the drawing process %s",
                          "timed out" if msg is None and self._proc.is_alive() else f"reported {msg!r}"
                          if msg is not None else f"exited with code {self._proc.exitcode}")
                return None
            try:
                return (self._folder / _PICTURE).read_bytes()
            except OSError as e:
                log.debug("plan.png is drawn again in this process: %s", e)
                return None
        finally:
            self.cancel()

    def cancel(self) -> None:
        """End the child (bounded) and remove its temp folder."""
        self._done = True
        self._finalizer()


def _end(proc, conn, folder: Path) -> None:
    try:
        conn.close()            # the child sees EOF if it still waits for the route
    except OSError:
        pass
    if proc.exitcode is None:
        proc.join(0.0)
    if proc.exitcode is None:
        proc.terminate()
        proc.join(JOIN_TIMEOUT_S)
    if proc.exitcode is None:
        proc.kill()
        proc.join(JOIN_TIMEOUT_S)
    try:
        proc.close()
    except ValueError:           # still running after SIGKILL (uninterruptible I/O): leave it
        pass
    shutil.rmtree(folder, ignore_errors=True)


def _die_with_parent() -> None:
    """SIGTERM to this process when the parent dies (Linux), so a killed `plan` leaves no child."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _without_set_docstrings() -> None:
    """matplotlib writes the docstring of every Artist subclass's ``set()`` while it imports
    (``matplotlib.artist.kwdoc``, about a third of pyplot's import, ~0.1 s): this process never
    shows a docstring, so it skips that text. Only docstrings change (the drawing is the same:
    tests/foundation/test_draw_ahead.py compares the bytes with plan.png drawn in-process); a
    matplotlib without ``kwdoc`` is left as it is."""
    try:
        import matplotlib.artist as artist
    except ImportError:
        return
    if callable(getattr(artist, "kwdoc", None)):
        artist.kwdoc = lambda _artist: ""


def _child(planner: str, scenario, folder: Path, conn, parent_pid: int) -> None:
    """The drawing process: import matplotlib, wait for the route, draw, say "ok", exit. Ends
    with os._exit: nothing of the parent's (atexit handlers, buffered streams) runs twice."""
    code = 1

    def ended(*_):
        shutil.rmtree(folder, ignore_errors=True)
        os._exit(128 + signal.SIGTERM)

    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, ended)
        _die_with_parent()
        if os.getppid() != parent_pid:         # the parent died before the line above
            ended()
        # nothing of the child belongs on stdout (`plan --json` prints the report there); a fresh
        # stderr, so a lock the parent's stderr held at the fork cannot block the child
        sys.stdout = open(os.devnull, "w")
        sys.stderr = os.fdopen(os.dup(2), "w", buffering=1)
        import matplotlib

        matplotlib.use("Agg")
        _without_set_docstrings()
        import matplotlib.pyplot  # noqa: F401  (the import is the point: taken while the parent plans)

        from .planners import get_planner

        mod = get_planner(planner)
        try:
            name = conn.recv()
        except (EOFError, OSError):            # the parent gave up (planning failed, Ctrl-C)
            code = 0
            return
        route = pickle.loads((folder / name).read_bytes())
        mod.plot(scenario, route, folder / _PICTURE)
        conn.send(_OK)
        code = 0
    except BaseException as e:  # noqa: BLE001 - reported to the parent, which draws again itself
        try:
            conn.send(f"{type(e).__name__}: {e}"[:300])
        except (OSError, ValueError):
            pass
    finally:
        try:
            conn.close()
        except OSError:
            pass
        os._exit(code)
