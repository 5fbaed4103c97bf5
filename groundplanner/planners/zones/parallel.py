"""The zone loop on two cores (issue 16): one ``plan`` searches its height zones in two processes.

The zones' searches are independent given the scene; only their bounds (``zones.LengthBound``,
the best energy found) tie them together, and each bound is a fact about zones searched
already. ``run_parallel`` forks ONE second process (multiprocessing's "fork": it has the scene,
the grown footprints and the loop's inputs without copying them) after the loop's inputs are
built, and both processes search zones of the one ``loop.ZoneLoop``, which stays in this process:

- this process takes the next zone of the search order (``ZoneLoop.next_task``), searches it,
  records it; a thread of it hands the second process the next zone whenever that one is free
  and records what it sends back, so each zone starts with the bounds of every zone finished
  before it (``loop`` module docstring: the chosen zone, its route and every energy are those of
  the sequential loop; a zone may be searched where the sequential loop would have left it out or
  bounded it out with a best found later, and its row then says what its own search found);
- the second process sends each zone's ZonePlan without its obstacle polygons (they are rebuilt
  here from the same grown footprints, ``plan_zone_obstacles``), and its mesh-cache counts.

One process (``ZoneLoop.run``) instead, silently, where forking is not allowed or not worth it:
- the caller passed its own ``SceneCache`` (a batch worker: the pool already uses every core, and
  meshes built in a child would be lost to the worker's later orders);
- this process was started by multiprocessing (a pool's worker, daemonic or not: a
  ProcessPoolExecutor's workers are not daemonic) or cannot fork (Windows, macOS: the same rule as
  ``drawahead.available``);
- one core only (``os.sched_getaffinity``), GROUNDPLANNER_ZONE_PROCESSES=1, fewer than two zones,
  or a scene whose most crowded zone avoids fewer than PARALLEL_MIN_KEPT buildings;
- a busy machine: the load average above BUSY_LOAD_PER_CORE per core (GROUNDPLANNER_ZONE_PROCESSES=2
  forks whatever the load).

Failures: a search that raises in the second process, or a second process that dies (killed,
out of memory), is reported on stderr ("... searching the rest in this process") and its zone is
searched again here, the sequential way, so an error is raised as without the second process.
The second process never outlives the loop: it is stopped when the loop ends or fails (Ctrl-C
too: it ignores SIGINT and the parent decides), and on Linux it gets SIGTERM when the parent
dies (PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import signal
import sys
import threading
import time

log = logging.getLogger("groundplanner.planners.zones")

ENV_SWITCH = "GROUNDPLANNER_ZONE_PROCESSES"
#: below this many buildings avoided by the most crowded zone the zones are searched in one
#: process: the bundled missions' zones (20 buildings) take milliseconds, less than forking and
#: handing them over; from a few hundred buildings on a plan's zones take a second or more
#: (a 100-building city's 10 round-offset zones ~0.7 s CPU; the two processes cost ~0.05 s more)
PARALLEL_MIN_KEPT = 200
#: how long this process waits for the second one's zone, with nothing else to do, before it
#: stops it and searches the zone itself (a zone of a 10,000-building city takes 0.1-35 s)
STALL_S = 600.0
#: how long the second process may take to exit after being asked to, then after SIGTERM
JOIN_TIMEOUT_S = 2.0


#: one process when the 1-minute load average is above this per core (unless
#: GROUNDPLANNER_ZONE_PROCESSES=2): with every core busy a second process gets no more CPU
#: (the scheduler shares it between sessions), and two busy cores run each search 10-25 % slower
#: (the 10,000-building city's zones, docs/bench/end_to_end.md), so the plan only costs more
BUSY_LOAD_PER_CORE = 1.5


def may_fork(kept_cache=None) -> tuple[bool, str]:
    """(whether this plan may search its zones in a second, forked process; why not)."""
    from ..._fork import second_process_allowed

    return second_process_allowed(ENV_SWITCH, BUSY_LOAD_PER_CORE,
                                  "a scene cache kept between plans (a batch worker)" if kept_cache is not None else None)


def worth_it(loop) -> bool:
    """Whether the scene is large enough for two processes (PARALLEL_MIN_KEPT); sets the loop's
    ``wait_for_probe`` when its first zone is a probe (``zones._search_order``'s rule)."""
    from . import PROBE_MIN_KEPT, _kept_counts

    if len(loop.order) < 2:
        return False
    most = max(_kept_counts(loop.scenario, loop.heights, loop.cache), default=0)
    loop.wait_for_probe = loop.by_length and most >= PROBE_MIN_KEPT
    return most >= PARALLEL_MIN_KEPT


def run_parallel(loop, *, kept_cache=None) -> bool:
    """Run ``loop`` (a ``loop.ZoneLoop``) on two processes; False (nothing done) when it may not
    or should not (module docstring): the caller then runs it in this process."""
    ok, why = may_fork(kept_cache)
    if not worth_it(loop):
        log.debug("zones: one process (a small scene)")
        return False
    if not ok:
        log.debug("zones: one process (%s)", why)
        if kept_cache is None:   # (the report says why a large scene's plan took one process)
            loop.processes = {"processes": 1, "why": why}
        return False
    if loop.scenario.terrain is None and loop.heights:
        # the lowest zone's obstacles grow every footprint any zone avoids: grown once, here,
        # both processes have them (and this process rebuilds the other's zones' obstacles)
        _obstacles_of(loop, min(range(len(loop.heights)), key=lambda k: loop.heights[k]))
    pair = _Pair.start(loop)
    if pair is None:
        return False
    pair.run()
    return True


def _obstacles_of(loop, k: int):
    from . import plan_zone_obstacles

    return plan_zone_obstacles(loop.scenario, loop.heights[k], loop.method, loop.obstacles, loop.offset,
                               loop.agl, loop.cache)


def _light(res):
    """res without its obstacle polygons (rebuilt by the parent: ``_Pair._restore``)."""
    z = res.zone
    shell = dataclasses.replace(z.obstacles, polygons=(), footprints=())
    return dataclasses.replace(res, zone=dataclasses.replace(z, obstacles=shell))


class _Pair:
    """This process and the second one, searching the zones of one loop (module docstring)."""

    def __init__(self, loop, proc, conn):
        self.loop = loop
        self.proc, self.conn = proc, conn
        self.cv = threading.Condition()
        self.child_task = None          # the zone the second process searches, or None
        self.child_since = 0.0
        self.child_ok = True            # False once it died, failed or was stopped
        self.stopping = False
        self.child_zones: list[int] = []   # zones it searched (their obstacles to rebuild here)
        self.restored: set[int] = set()
        self.wait_s = 0.0               # this process's time waiting for the second one
        self.child_cpu_s = 0.0
        self.cache_counts = [0, 0]      # the second process's mesh-cache hits, misses

    @classmethod
    def start(cls, loop) -> "_Pair | None":
        from ..._fork import fork_child

        try:
            proc, parent_end = fork_child(_child, loop, "groundplanner-zones")
        except (OSError, ValueError) as e:
            log.debug("zones: one process: cannot fork a second one (%s)", e)
            return None
        return cls(loop, proc, parent_end)

    # ---- this process ------------------------------------------------------------------------
    def run(self) -> None:
        from .loop import WAIT

        loop = self.loop
        server = threading.Thread(target=self._serve, name="groundplanner-zones-server", daemon=True)
        t0 = time.perf_counter()
        c0 = time.process_time()
        finished = False
        try:
            server.start()
            while True:
                with self.cv:
                    # this process first: the zone a search here has just made next (the lower zone
                    # of a pair) is searched where the higher one's distance bounds are kept
                    # (round_plan.Guides); the second process takes the one after
                    task = loop.next_task(concurrent=True)
                    self._feed_child()
                    if task is WAIT:
                        self._wait()
                        continue
                if task is None:
                    break
                res = loop.search(task)
                with self.cv:
                    loop.record(res)
                    self._feed_child()
                    self.cv.notify_all()
            finished = True
        finally:
            self._stop(server, finished)
        for k in self.child_zones:
            self._restore(k)
        hits, misses = self.cache_counts
        loop.cache.hits += hits
        loop.cache.misses += misses
        mine = sum(v for k, v in loop.search_cpu_s.items() if k not in self.child_zones)
        loop.processes = {"processes": 2, "zones_second_process": len(self.child_zones),
                          "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                          "waited_s": self.wait_s, "second_process_cpu_s": self.child_cpu_s,
                          # the zones' searches and pricing alone, in each process
                          "search_cpu_s": mine,
                          "second_process_search_cpu_s": sum(loop.search_cpu_s[k] for k in self.child_zones)}

    def _wait(self) -> None:
        """Wait (holding the condition) for the second process's zone; stop it when it stalls."""
        t = time.perf_counter()
        self.cv.wait(timeout=1.0)
        self.wait_s += time.perf_counter() - t
        if self.child_task is not None and time.perf_counter() - self.child_since > STALL_S:
            log.warning("zones: the second process has searched the %g m zone for more than %.0f s; "
                        "searching the rest in this process", self.loop.heights[self.child_task.k], STALL_S)
            self._drop_child()

    def _feed_child(self) -> None:
        """Hand the second process the next zone when it is free (holding the condition)."""
        from .loop import ZoneTask

        if not self.child_ok or self.child_task is not None:
            return
        task = self.loop.next_task(concurrent=True)
        if not isinstance(task, ZoneTask):
            return
        try:
            self.conn.send(("task", task))
        except (OSError, ValueError) as e:
            self.loop.give_back(task.k)
            log.warning("zones: the second process cannot take a zone (%s); searching the rest in this process", e)
            self._drop_child()
            return
        self.child_task = task
        self.child_since = time.perf_counter()

    def _drop_child(self) -> None:
        """The second process takes no more zones; its zone in flight goes back (holding the condition)."""
        self.child_ok = False
        if self.child_task is not None:
            self.loop.give_back(self.child_task.k)
            self.child_task = None
        self.cv.notify_all()

    def _restore(self, k: int) -> None:
        """The obstacles of zone k, searched by the second process, rebuilt here."""
        if k in self.restored:
            return
        z = self.loop.zones[k]
        if z is None:
            return
        obs = _obstacles_of(self.loop, k)
        if obs.kept != z.obstacles.kept:     # (the same scene and the same rule: cannot differ)
            raise RuntimeError(f"zones: the {z.height_m:g} m zone's obstacles differ between the two processes")
        z.obstacles = obs
        self.restored.add(k)

    def _stop(self, server: threading.Thread, finished: bool) -> None:
        """End the second process: asked to when the loop finished (it waits for a zone then),
        else (an error here, Ctrl-C) at once, whatever it searches."""
        with self.cv:
            self.stopping = True
            self.child_ok = False
        try:
            self.conn.send(("stop", None))
        except (OSError, ValueError):
            pass
        _end(self.proc, polite=finished)   # (its end of the pipe closes: the server thread sees EOF)
        server.join(JOIN_TIMEOUT_S)
        try:
            self.conn.close()
        except OSError:
            pass

    # ---- the server thread: what the second process sends --------------------------------------
    def _serve(self) -> None:
        while True:
            try:
                kind, payload = self.conn.recv()
            except (EOFError, OSError, TypeError, ValueError):
                kind, payload = "gone", None
            with self.cv:
                if self.stopping:
                    return
                if kind == "done":
                    res, cpu_s, counts = payload
                    if self.child_task is not None and res.k == self.child_task.k:
                        self.loop.record(res)
                        self.child_zones.append(res.k)
                        self.child_task = None
                    self.child_cpu_s = cpu_s
                    self.cache_counts = list(counts)
                    self._feed_child()
                    self.cv.notify_all()
                    continue
                k = self.child_task.k if self.child_task is not None else None
                where = f" at the {self.loop.heights[k]:g} m zone" if k is not None else ""
                if kind == "error":
                    log.warning("zones: the second process failed%s (%s); searching the rest in this process",
                                where, payload)
                else:
                    log.warning("zones: the second process ended%s (exit code %s); searching the rest in this "
                                "process", where, self.proc.exitcode)
                self._drop_child()
                return


def _end(proc, polite: bool = True) -> None:
    """The second process ended (bounded): asked (``polite``), then SIGTERM, then SIGKILL."""
    from ...drawahead import _stop

    _stop(proc, JOIN_TIMEOUT_S if polite else 0.0)


# ---- the second process ------------------------------------------------------------------------
def _child(loop, conn, parent_pid: int) -> None:
    """Search each zone the parent sends until it says stop or goes; ends with os._exit (nothing
    of the parent's, atexit handlers or buffered streams, runs twice)."""
    from ...drawahead import _child_exit, _child_start, _own_streams

    code = 1
    try:
        _child_start(parent_pid, lambda *_: os._exit(128 + signal.SIGTERM))
        _own_streams()      # (its log lines, -v, go to that stderr)
        for h in logging.getLogger().handlers:
            if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler):
                h.setStream(sys.stderr)
        cache = loop.cache
        base = (cache.hits, cache.misses)     # (the parent's counts up to the fork)
        while True:
            try:
                kind, task = conn.recv()
            except (EOFError, OSError):
                break
            if kind != "task":
                break
            try:
                res = _light(loop.search(task))
            except Exception as e:  # noqa: BLE001 - reported: the parent searches the zone itself
                conn.send(("error", f"{type(e).__name__}: {e}"[:300]))
                continue
            conn.send(("done", (res, time.process_time(), (cache.hits - base[0], cache.misses - base[1]))))
        code = 0
    except BaseException:  # noqa: BLE001 - the parent sees the exit and searches what is left
        pass
    finally:
        _child_exit(conn, code)
