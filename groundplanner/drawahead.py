"""plan.png drawn ahead, on the second core (issue 16).

matplotlib's import and the drawing are about a third of the default ``plan``'s CPU, and they
need only the scenario and the route. ``plan`` (``plan_scenario(..., draw_ahead=True)``) forks a
child process (multiprocessing's "fork" context: the child has the scenario without copying it)
before the planner runs; the child imports matplotlib while the parent plans, then draws
plan.png as soon as the parent hands it the route, while the parent builds the mission, checks
it and writes the other files. With a terrain model the child draws terrain.png too, once the
check's playback exists (``give_playback``), so ``plan`` imports matplotlib only once.
``write_outputs`` takes the finished pictures into the output set.

What the user sees stays the same:
- plan.png and terrain.png are the same files (the same drawing code on the same data).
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

The files ahead (``FilesAhead``): once the route exists, a second child, forked then (it has the
route and the scenario without copying them), encodes report.json's route table (the 7,000-70,000
row "route", ``pipeline.route_rows_text``) while the parent builds the mission; handed the
mission items (``give_mission``), it writes mission.waypoints, mission.plan, route.geojson and
route.kml while the parent flies the playback check. The same
rules as for the pictures: the same writers on the same data (the same bytes: tested), a private
temp folder whose bytes the parent copies into the output set, a file the child did not write
(an error, a crash, a kill, too slow) written again by the parent the sequential way (so an
error is raised there, exit code and message as before, and the set is not swapped in), no child
outliving the command.

Sequential (``start`` returns None) where fork is unavailable or unsafe (Windows, macOS), inside
a daemonic process (a batch worker: the pool already uses both cores), or with
GROUNDPLANNER_DRAW_AHEAD=0.
"""

from __future__ import annotations

import logging
import os
import pickle
import shutil
import signal
import sys
import tempfile
import time
import weakref
from pathlib import Path

log = logging.getLogger(__name__)

#: the longest wait for the child's picture before it is killed and the parent draws it itself
#: (the corridor plot at N = 10000 took 10-19 s before it was decimated)
DRAW_TIMEOUT_S = 300.0
#: how long an ended child may take to exit after SIGTERM, and again after SIGKILL
JOIN_TIMEOUT_S = 2.0
ENV_SWITCH = "GROUNDPLANNER_DRAW_AHEAD"

PLAN_PNG, TERRAIN_PNG = "plan.png", "terrain.png"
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


class _Ahead:
    """What PictureAhead and FilesAhead share: a forked child (``_proc``) answering on ``_conn``
    with (name, status) once it has put ``name`` in ``_folder``; ``_answers`` the answers read."""

    def _collect(self, name: str, timeout_s: float, done_as: str, role: str, keep: bool) -> bytes | None:
        """The bytes of ``name`` the child made (waits for its answer, at most timeout_s), or None
        when it did not (an error, a crash, too slow; the child is then ended). ``keep``: leave
        the answer for a later take of the same name."""
        from multiprocessing.connection import wait

        deadline = time.monotonic() + timeout_s
        while name not in self._answers:
            left = deadline - time.monotonic()
            if left <= 0 or not wait([self._conn, self._proc.sentinel], left):
                log.debug("%s is %s in this process: the %s process timed out", name, done_as, role)
                self.cancel()
                return None
            try:
                got, status = self._conn.recv() if self._conn.poll() else (None, None)
            except (EOFError, OSError, TypeError, ValueError):
                got = None
            if got is None:        # exited (or closed its end) without an answer
                log.debug("%s is %s in this process: the %s process exited with code %s", name, done_as, role,
                          self._proc.exitcode)
                self.cancel()
                return None
            self._answers[got] = status
        status = self._answers[name] if keep else self._answers.pop(name)
        if status != _OK:
            log.debug("%s is %s again in this process: the %s process reported %s", name, done_as, role, status)
            return None
        try:
            return (self._folder / name).read_bytes()
        except OSError as e:
            log.debug("%s is %s again in this process: %s", name, done_as, e)
            return None

    def cancel(self) -> None:
        """End the child (bounded) and remove its temp folder."""
        self._done = True
        self._finalizer()


class PictureAhead(_Ahead):
    """plan.png (and terrain.png) of ``planner`` for ``scenario``, drawn in a forked child.
    ``start`` it before planning, ``give_route`` once the route exists (``give_playback`` after
    the check for terrain.png), ``take`` each picture's bytes (or None: draw it yourself), and
    ``cancel`` it on every path out (idempotent)."""

    def __init__(self, planner: str, scenario, proc, conn, folder: Path):
        self.planner = planner
        self.scenario = scenario
        self.route = None
        self._proc, self._conn, self._folder = proc, conn, folder
        self._done = False
        self._asked: set[str] = set()
        self._answers: dict[str, str] = {}
        # removes the temp folder and ends the child even when nobody calls cancel (an API user
        # who plans with draw_ahead and never writes), at the latest at interpreter exit
        self._finalizer = weakref.finalize(self, _end, proc, conn, folder)

    @classmethod
    def start(cls, planner: str, scenario) -> "PictureAhead | None":
        """Fork the child (it imports matplotlib and waits for the route); None when it cannot be
        started (see ``available``): the caller draws sequentially."""
        return _fork_child(
            "groundplanner-plan-png", "drawing", "plan.png is drawn in this process", _child,
            lambda folder, child_end: (planner, scenario, folder, child_end, os.getpid()),
            lambda proc, parent_end, folder: cls(planner, scenario, proc, parent_end, folder))

    def give_route(self, route) -> None:
        """Hand the child the route: it draws plan.png."""
        if self._give(PLAN_PNG, route):
            self.route = route

    def give_playback(self, playback) -> None:
        """Hand the child the check's playback: after plan.png it draws terrain.png
        (formats.terrain_png, orders with a terrain model) of the route given before."""
        if self.route is not None:
            self._give(TERRAIN_PNG, playback)

    def _give(self, name: str, data) -> bool:
        # written to the temp folder, not sent down the pipe, so this process never waits for
        # the child to read a large route (corridor N = 10000)
        if self._done:
            return False
        try:
            file = f"{name}.pickle"
            (self._folder / file).write_bytes(pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL))
            self._conn.send((name, file))
        except Exception as e:  # noqa: BLE001 - the picture must never fail the plan
            # data that does not pickle, no space in the temp folder, a child gone: drawn here
            log.debug("%s is drawn in this process: its data cannot go to the drawing process (%s)", name, e)
            self.cancel()
            return False
        self._asked.add(name)
        return True

    def matches(self, planner: str, scenario, route) -> bool:
        return (not self._done and self.route is not None and planner == self.planner
                and scenario is self.scenario and route is self.route)

    def take(self, name: str = PLAN_PNG) -> bytes | None:
        """The child's picture ``name`` (waits for it, at most DRAW_TIMEOUT_S), or None when the
        child did not draw it (an error, a crash, too slow; the child is then ended): draw it in
        this process, which raises the error the sequential way."""
        if self._done or name not in self._asked:
            return None
        return self._collect(name, DRAW_TIMEOUT_S, "drawn", "drawing", keep=False)


def _end(proc, conn, folder: Path) -> None:
    try:
        conn.close()            # the child sees EOF if it still waits for the route
    except OSError:
        pass
    _stop(proc, 0.0)
    shutil.rmtree(folder, ignore_errors=True)


def _stop(proc, wait_s: float) -> None:
    """End a child, bounded: wait_s for it to exit by itself, then SIGTERM, then SIGKILL."""
    if proc.exitcode is None:
        proc.join(wait_s)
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


def _fork_child(name: str, role: str, fallback: str, target, args, make):
    """Fork a daemon child ``name`` running target(*args(folder, child_end)) with a fresh temp
    folder and a duplex pipe, and return make(proc, parent_end, folder), the parent's handle
    (which owns the child, the pipe and the folder from then on); None when it cannot be
    started (see ``available``; logged as ``fallback``): the caller works sequentially."""
    if not available():
        return None
    import multiprocessing

    try:
        folder = Path(tempfile.mkdtemp(prefix=name + "-"))
    except OSError as e:                    # no writable temp folder: the work stays here
        log.debug("%s: no temp folder for a %s process (%s)", fallback, role, e)
        return None
    proc = parent_end = child_end = handle = None
    try:
        ctx = multiprocessing.get_context("fork")
        parent_end, child_end = ctx.Pipe(duplex=True)
        proc = ctx.Process(target=target, args=args(folder, child_end), name=name, daemon=True)
        # a Ctrl-C waits (SIGINT blocked) until the child is known and has its finalizer: raised
        # inside multiprocessing's start it would leave a child nobody ends
        mask = _block_sigint()
        try:
            proc.start()
            child_end.close()
            handle = make(proc, parent_end, folder)
        finally:
            _restore_sigmask(mask)
        return handle
    except BaseException as e:
        if handle is not None:
            handle.cancel()
        elif proc is not None and proc.pid is not None:
            _end(proc, parent_end, folder)
        else:
            for end in (parent_end, child_end):
                if end is not None:
                    end.close()
            shutil.rmtree(folder, ignore_errors=True)
        if not isinstance(e, (OSError, ValueError)):
            raise
        log.debug("%s: cannot fork a %s process (%s)", fallback, role, e)
        return None

def _block_sigint():
    """Hold a Ctrl-C back while a child is forked and registered: SIGINT blocked in this thread
    (the main thread, the only one where Python raises KeyboardInterrupt) and, since the kernel
    hands a process-wide SIGINT to any thread that does not block it (a progress timer's), the
    Python handler swapped for one that only records it. Returns what _restore_sigmask needs, or
    None where that cannot be done (not the main thread)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    held: list[int] = []
    try:
        old = signal.signal(signal.SIGINT, lambda signum, _frame: held.append(signum))
    except (ValueError, OSError):
        return None
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if hasattr(signal, "pthread_sigmask") else None
    return old, held, mask


def _restore_sigmask(state) -> None:
    """Undo _block_sigint; a Ctrl-C held back is raised again from here on, through the handler
    that was in place (KeyboardInterrupt by default)."""
    if state is None:
        return
    old, held, mask = state
    if mask is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)   # a pending one reaches the recorder now
    signal.signal(signal.SIGINT, old)
    if held:
        signal.raise_signal(signal.SIGINT)


def _die_with_parent() -> None:
    """SIGTERM to this process when the parent dies (Linux), so a killed `plan` leaves no child."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _child_start(parent_pid: int, ended) -> None:
    """A forked child's first steps: Ctrl-C is the parent's to handle (the child was forked with
    SIGINT blocked), SIGTERM runs ``ended`` (which must exit), and the child ends with its
    parent (``_die_with_parent``; ``ended`` at once if the parent died before that)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGTERM, ended)
    _die_with_parent()
    if os.getppid() != parent_pid:         # the parent died before the line above
        ended()


def _removing(folder: Path):
    """A child's SIGTERM handler (and its exit when the parent died): its temp folder removed,
    then os._exit."""
    def ended(*_):
        shutil.rmtree(folder, ignore_errors=True)
        os._exit(128 + signal.SIGTERM)

    return ended


def _own_streams() -> None:
    """Nothing of a child belongs on stdout (`plan --json` prints the report there); a stderr of
    its own, so a lock the parent's stderr held at the fork cannot block the child."""
    sys.stdout = open(os.devnull, "w")
    sys.stderr = os.fdopen(os.dup(2), "w", buffering=1)


def _child_exit(conn, code: int) -> None:
    """A forked child's end: its pipe closed, then os._exit (nothing of the parent's, atexit
    handlers or buffered streams, runs twice)."""
    try:
        conn.close()
    except OSError:
        pass
    os._exit(code)


def _warm_up_drawing() -> None:
    """Draw a small throwaway figure (a line, text, a legend, tight_layout, a PNG in memory)
    while the parent still plans: matplotlib's first text layout and PNG of a process load the
    font, the glyph caches and the writer, ~0.03 s of the corridor plot's 0.5 s (0.52 -> 0.49 s)
    then taken on the idle core instead of after the route. The pictures are the same bytes
    (caches hold glyphs, not drawing state; tests/foundation/test_draw_ahead.py compares the
    child's plan.png with the one drawn in-process). Never fails the picture."""
    import io

    try:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(2, 2))
        try:
            ax.plot([0, 1], [0, 1], label="x")
            ax.set_title("t")
            ax.set_xlabel("x (m)")
            ax.legend(fontsize=7)
            fig.tight_layout()
            fig.savefig(io.BytesIO(), dpi=30, format="png")
        finally:
            plt.close(fig)
    except Exception as e:  # noqa: BLE001 - a warm-up only
        log.debug("the drawing process's warm-up failed (%s)", e)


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


def _without_layout_predraw() -> None:
    """``fig.tight_layout()`` leaves matplotlib's PlaceHolderLayoutEngine on the figure (it
    marks that a layout engine was removed), and ``savefig`` then draws the whole figure once
    without rendering before it draws it for the PNG: a pass that lets a constrained layout
    settle, and that a placeholder, which adjusts nothing, does not need. In this process the
    placeholder is dropped after each ``tight_layout`` (no engine, as before it), so savefig draws
    once: the corridor plot 846,000 -> 667,000 Python calls, ~0.1 s of its ~0.55 s after the route
    exists, where the drawing child is the longest of the three processes. The subplot layout is
    tight_layout's as before and the drawing the same, byte for byte
    (tests/foundation/test_draw_ahead.py compares the child's pictures with those drawn
    in-process). Left as it is where matplotlib's rc asks for a layout engine on every figure
    (``figure.autolayout``, ``figure.constrained_layout.use``), or has no such engine."""
    try:
        import matplotlib
        from matplotlib.figure import Figure
        from matplotlib.layout_engine import PlaceHolderLayoutEngine
    except ImportError:
        return
    if matplotlib.rcParams.get("figure.autolayout") or matplotlib.rcParams.get("figure.constrained_layout.use"):
        return
    tight = Figure.tight_layout
    if getattr(tight, "_drops_placeholder", False):
        return

    def tight_layout(self, *args, **kwargs):
        out = tight(self, *args, **kwargs)
        if isinstance(self.get_layout_engine(), PlaceHolderLayoutEngine):
            self.set_layout_engine(None)      # (no rc engine: back to none, as before tight_layout)
        return out

    tight_layout._drops_placeholder = True
    Figure.tight_layout = tight_layout


def _child(planner: str, scenario, folder: Path, conn, parent_pid: int) -> None:
    """The drawing process: import matplotlib, then draw each picture asked for (plan.png from
    the route, terrain.png from the playback), answering (name, "ok" or the error) for each, until
    the parent closes its end. Ends with os._exit: nothing of the parent's (atexit handlers,
    buffered streams) runs twice."""
    code = 1
    ended = _removing(folder)
    try:
        _child_start(parent_pid, ended)
        _own_streams()
        import matplotlib

        matplotlib.use("Agg")
        _without_set_docstrings()
        import matplotlib.pyplot  # noqa: F401  (the import is the point: taken while the parent plans)

        _without_layout_predraw()

        from .planners import get_planner

        mod = get_planner(planner)
        if not conn.poll(0):        # the route is not there yet: the parent still plans
            _warm_up_drawing()
        route = None
        while True:
            try:
                name, file = conn.recv()
            except (EOFError, OSError):        # the parent is done, gave up (an error, Ctrl-C) or died
                break
            try:
                data = pickle.loads((folder / file).read_bytes())
                if name == PLAN_PNG:
                    route = data
                    mod.plot(scenario, route, folder / PLAN_PNG)
                elif name == TERRAIN_PNG:
                    from .formats.terrain_png import write_terrain_png

                    write_terrain_png(folder / TERRAIN_PNG, scenario, route=route, playback=data)
                else:
                    raise ValueError(f"no such picture {name!r}")
                status = _OK
            except Exception as e:  # noqa: BLE001 - reported: the parent draws it again itself
                status = f"{type(e).__name__}: {e}"[:300]
            conn.send((name, status))
        code = 0
    except BaseException:  # noqa: BLE001 - the parent sees the exit and draws what is left itself
        pass
    finally:
        _child_exit(conn, code)


# ----------------------------------------------------------------------------- the files ahead

#: the files FilesAhead writes (pipeline.write_outputs takes them), and report.json's route rows
FILES_AHEAD = ("mission.waypoints", "mission.plan", "route.geojson", "route.kml")
ROUTE_ROWS = "report-route-rows.json-part"
#: the longest wait for the files child before it is killed and the parent writes the files
FILES_TIMEOUT_S = 300.0


class FilesAhead(_Ahead):
    """FILES_AHEAD and report.json's route rows of one plan, written by a child forked once the
    route exists (``start``; the rows at once), handed the mission (``give_mission``: the files):
    ``take(name)`` each file's bytes (or None: write it yourself), ``route_rows(report)`` the
    rows' text (or None), ``cancel`` on every path out (idempotent)."""

    def __init__(self, scenario, route, proc, conn, folder: Path):
        self.scenario, self.route = scenario, route
        self.mission = self.start_time = None     # what the files are written from (give_mission)
        self._proc, self._conn, self._folder = proc, conn, folder
        self._done = False
        self._answers: dict[str, str] = {}
        self.report = self.report_rows = None   # the report (and its "route" list) the rows are of
        self._finalizer = weakref.finalize(self, _end, proc, conn, folder)

    @classmethod
    def start(cls, scenario, route, picture: "PictureAhead | None" = None) -> "FilesAhead | None":
        """Fork the child that encodes ``route``'s rows and, once given the mission, writes the
        files; None when it cannot (see ``available``). ``picture``: the drawing child of the same
        plan, whose pipe end the new child closes (else the drawing child would not see the
        parent close it)."""
        inherited = (picture._conn,) if picture is not None else ()
        return _fork_child(
            "groundplanner-plan-files", "writing", "the files are written in this process", _files_child,
            lambda folder, child_end: (scenario, route, folder, child_end, os.getpid(), inherited),
            lambda proc, parent_end, folder: cls(scenario, route, proc, parent_end, folder))

    def give_mission(self, mission, start_time) -> None:
        """Hand the child the mission items: it writes FILES_AHEAD (the tracks on the clock at
        ``start_time``, as write_outputs will ask). Pickled to the temp folder, as PictureAhead
        hands over the route."""
        if self._done:
            return
        try:
            (self._folder / "mission.pickle").write_bytes(
                pickle.dumps((mission, start_time), protocol=pickle.HIGHEST_PROTOCOL))
            self._conn.send("mission.pickle")
        except Exception as e:  # noqa: BLE001 - the files must never fail the plan: written here
            log.debug("the files are written in this process: the mission cannot go to the writing process (%s)", e)
            self.cancel()
            return
        self.mission, self.start_time = mission, start_time

    def matches(self, scenario, route, mission, start_time) -> bool:
        """Whether the child wrote from these very objects (and the same clock)."""
        return (not self._done and self.scenario is scenario and self.route is route
                and self.mission is mission and self.start_time == start_time)

    def bind_report(self, report: dict) -> None:
        """The report whose "route" rows the child encoded (pipeline._plan_scenario, at once)."""
        self.report, self.report_rows = report, report.get("route") if isinstance(report, dict) else None

    def route_rows(self, report: dict) -> str | None:
        """report.json's "route" text from the child, when ``report`` is the one bound and its
        route table is still the list made then (else None: encode it yourself)."""
        if (report is None or report is not self.report or self.report_rows is None
                or report.get("route") is not self.report_rows):
            return None
        data = self.take(ROUTE_ROWS)
        return None if data is None else data.decode("utf-8")

    def take(self, name: str) -> bytes | None:
        """The bytes of ``name`` the child wrote (waits for it, at most FILES_TIMEOUT_S), or None
        when it did not (an error, a crash, too slow; the child is then ended)."""
        if self._done or (name != ROUTE_ROWS and self.mission is None):
            return None
        return self._collect(name, FILES_TIMEOUT_S, "written", "writing", keep=True)


def _files_child(scenario, route, folder: Path, conn, parent_pid: int, inherited=()) -> None:
    """The writing process: the route rows, then, once the mission comes, each of FILES_AHEAD,
    into ``folder`` (not fsynced: the parent reads them back and writes them durably), answering
    (name, "ok" or the error) for each; ends with os._exit (see _child) when the parent closes its
    end (or dies: SIGTERM)."""
    code = 1
    ended = _removing(folder)
    try:
        _child_start(parent_pid, ended)
        for other in inherited:         # the parent's ends of its other children's pipes
            try:
                other.close()
            except OSError:
                pass
        _own_streams()
        from . import atomic
        from .formats import write_mission, write_route_geojson, write_route_kml
        from .pipeline import route_rows_text

        def run(name, job) -> None:
            try:
                job(folder / name)
                status = _OK
            except Exception as e:  # noqa: BLE001 - reported: the parent writes it again itself
                status = f"{type(e).__name__}: {e}"[:300]
            conn.send((name, status))

        with atomic.scratch():
            run(ROUTE_ROWS, lambda p: atomic.write_text(p, route_rows_text(route, scenario)))
            try:
                file = conn.recv()
            except (EOFError, OSError):        # the parent is done, gave up (an error, Ctrl-C) or died
                file = None
            if file is not None:
                mission, start_time = pickle.loads((folder / file).read_bytes())
                for name, job in (
                        ("mission.waypoints", lambda p: write_mission(mission, p)),
                        ("mission.plan", lambda p: write_mission(mission, p)),
                        ("route.geojson", lambda p: write_route_geojson(p, mission, route=route, scenario=scenario,
                                                                        start_time=start_time)),
                        ("route.kml", lambda p: write_route_kml(p, mission, route=route, scenario=scenario,
                                                                start_time=start_time))):
                    run(name, job)
                # alive until the parent is done (EOF), as the drawing child: a parent killed now
                # still gets its temp folder removed (SIGTERM on its death, ``ended``)
                try:
                    while True:
                        conn.recv()
                except (EOFError, OSError):
                    pass
        code = 0
    except BaseException:  # noqa: BLE001 - the parent sees the exit and writes what is left itself
        pass
    finally:
        _child_exit(conn, code)
