"""The zone loop of the zones planner (``zones.plan``): which zone to search next, with what bounds,
and what its search gives (issue 16).

``ZoneLoop`` holds what the loop knows (every zone searched so far, the best route's energy) and
splits each step in three, so that the same loop runs on one core (``run``) or on two
(``parallel.run``, a forked second process searching zones the parent hands it):

- ``next_task``: the next zone in the search order (``zones._search_order``) with the facts known
  now: the zones whose straight-line bound exceeds the best route found are left out ("not
  searched"), and the zone's ``LengthBound`` (the best energy, the paths of higher zones, the
  next lower zone it may rule out too) and the cores of lower zones (its search ellipse) are
  taken from the zones finished so far;
- ``search``: ``plan_zone`` plus the wind and ceiling checks and the pricing of a route
  (``_price_zone``); it reads the loop's inputs only, never its state;
- ``record``: the zone's result into the state (the best energy falls).

Every bound is a fact about zones already searched, so any order of finishing gives the same
chosen zone and route as the search of every zone (the exhaustive search, tests/zones/test_bound.py):
a zone left out or bounded out by an older best energy, or searched without a lower zone's
ellipse, is only searched more. Run sequentially the loop is the one ``plan`` always had: the same
zones searched, in the same order, with the same bounds.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger("groundplanner.planners.zones")

#: ``next_task``'s answer when every zone left must wait for a search in flight (the first
#: route's energy, or a higher zone whose search may rule the zone out)
WAIT = "wait"


@dataclass(frozen=True)
class ZoneTask:
    """One zone to search: its index in ``heights``, the cores of the lower zones searched
    (``plan_zone``'s lower_cores) and its ``LengthBound`` (or None)."""

    k: int
    lower: tuple = ()
    length_bound: object = None
    #: the next lower zone this search may rule out too (LengthBound.lower_zone), or None
    pairs_with: int | None = None


@dataclass
class ZoneResult:
    """What the search of one zone gives: the ZonePlan, its AGL profiles, and when it has a route
    the table columns, the route energy (J) and the priced polyline (M, 2)."""

    k: int
    zone: object
    profile: tuple | None = None
    cols: dict | None = None
    energy_j: float | None = None
    poly: np.ndarray | None = None
    #: CPU seconds of the search and pricing (the process's that ran it)
    cpu_s: float = 0.0


@dataclass
class ZoneLoop:
    """The state and the three steps of the zone loop (module docstring)."""

    scenario: object
    heights: list
    order: list
    bounds: list | None
    rates: list | None
    method: str
    obstacles: str
    offset: str
    agl: bool
    cache: object
    models: tuple
    length_scale: float
    monotone: bool
    by_length: bool
    straight_m: float
    zones: list = field(default_factory=list)
    priced: dict = field(default_factory=dict)
    cols: dict = field(default_factory=dict)
    profiles: dict = field(default_factory=dict)
    best_e: float = math.inf
    #: zones handed out (searched, in flight) or left out by the bound
    visited: set = field(default_factory=set)
    #: zones in flight: index -> its task
    flying: dict = field(default_factory=dict)
    #: CPU seconds of each zone's search and pricing (``ZoneResult.cpu_s``)
    search_cpu_s: dict = field(default_factory=dict)
    #: how the zones were shared between processes (``parallel.run_parallel``), None in one process
    processes: dict | None = None
    #: the first zone of the order is a cheap probe (``zones._search_order``): with other searches
    #: in flight, a zone waits for its route (and so for a length bound) rather than start without
    wait_for_probe: bool = False

    def __post_init__(self):
        if not self.zones:
            self.zones = [None] * len(self.heights)

    # ---- the three steps ---------------------------------------------------------------------
    def next_task(self, *, concurrent: bool = False):
        """The next zone to search (a ZoneTask), WAIT, or None when every zone is visited.
        ``concurrent``: other searches may be in flight (the parallel loop); a zone then waits
        for the probe's route (``wait_for_probe``), and a lower zone for the higher one whose search
        may rule it out, while other zones can go."""
        from . import BOUND_MARGIN, LengthBound, _length_fact

        heights, bounds, zones = self.heights, self.bounds, self.zones
        waiting = False
        for pos, k in enumerate(self.order):
            if k in self.visited:
                continue
            h = heights[k]
            if bounds is not None and bounds[k] > self.best_e * (1.0 + BOUND_MARGIN):
                log.info("zones: %g m not searched (bound %.0f J > best %.0f J)", h, bounds[k], self.best_e)
                self.visited.add(k)
                continue
            if concurrent and self.flying:
                if self.wait_for_probe and self.by_length and not math.isfinite(self.best_e):
                    return WAIT   # (the probe is quick; a search without a length bound is not)
                if any(t.pairs_with == k for t in self.flying.values()):
                    waiting = True
                    continue
            # lower zones' routes bound this zone's (their obstacles contain its own: buildings only)
            lower = (tuple(zz.core for zz in zones if zz is not None and zz.core is not None and zz.height_m < h)
                     if self.monotone else ())
            length_bound = None
            nxt = None
            if self.by_length and math.isfinite(self.best_e):
                # higher zones' paths (or the bounds they exceed) bound this zone's from below
                higher = (tuple(_length_fact(zz) for zz in zones if zz is not None and zz.height_m > h
                                and _length_fact(zz) is not None) if self.monotone else ())
                # the next lower zone, not visited yet (the zones below the probe go down): one
                # search can rule out both
                nxt = (k - 1 if self.monotone and k > 0 and k - 1 not in self.visited and heights[k - 1] < h
                       else None)
                length_bound = LengthBound(self.best_e * (1.0 + BOUND_MARGIN), bounds[k], self.rates[k],
                                           self.straight_m, higher,
                                           None if nxt is None else (bounds[nxt], self.rates[nxt]))
            self.visited.add(k)
            task = ZoneTask(k, lower, length_bound, nxt)
            self.flying[k] = task
            return task
        return WAIT if waiting or (concurrent and self.flying) else None

    def search(self, task: ZoneTask) -> ZoneResult:
        """Search and price the zone of task (reads the loop's inputs, not its state)."""
        from . import _ceiling_reason, _price_zone, _wind_reason, plan_zone
        from . import agl as _agl

        c0 = time.process_time()
        sc, k = self.scenario, task.k
        h = self.heights[k]
        o = sc.order
        z = plan_zone(sc, h, method=self.method, obstacles=self.obstacles, offset=self.offset, agl=self.agl,
                      cache=self.cache, lower_cores=list(task.lower), length_bound=task.length_bound,
                      with_safe_nodes=False)
        profile = None
        if z.feasible and not o.wind.is_calm:
            why = _wind_reason(sc, z.polyline(), h)
            if why:
                z.path, z.reason = None, why
        if z.feasible and sc.terrain is not None:
            poly = z.polyline()
            if self.agl:
                profile = (_agl.profile(sc, poly, h), _agl.profile(sc, poly[::-1], h) if o.return_to_launch else None)
            why = _ceiling_reason(sc, profile[0] if self.agl else poly, h)
            if why:
                z.path, z.reason = None, why
        log.info("zones: %g m, %d buildings avoided, %s (%.3f s)", h, len(z.obstacles.kept),
                 f"{z.path.length_m:.2f} m" if z.feasible else z.reason, z.plan_time_s)
        res = ZoneResult(k, z, profile)
        if z.feasible:
            res.cols, res.energy_j, res.poly = _price_zone(sc, z, self.models, self.length_scale, profile)
        res.cpu_s = time.process_time() - c0
        return res

    def record(self, res: ZoneResult) -> None:
        """The zone's result into the state."""
        k = res.k
        self.flying.pop(k, None)
        self.zones[k] = res.zone
        self.search_cpu_s[k] = res.cpu_s
        if res.profile is not None:
            self.profiles[k] = res.profile
        if res.zone.feasible:
            self.cols[k] = res.cols
            self.priced[k] = (res.energy_j, res.poly)
            self.best_e = min(self.best_e, res.energy_j)

    def give_back(self, k: int) -> None:
        """Zone k's search did not finish (its worker died): it goes back to the zones to visit."""
        self.flying.pop(k, None)
        self.visited.discard(k)

    # ---- one core ------------------------------------------------------------------------------
    def run(self) -> None:
        """Every zone, one after the other (the loop ``plan`` always had)."""
        while True:
            task = self.next_task()
            if task is None:
                return
            self.record(self.search(task))
