"""The zones of one plan searched on two processes (zones/parallel.py): the same chosen zone, route
and energies as the loop in one process and as the exhaustive search, every zone in the table
with an honest status; a second process that fails or dies leaves the plan to this one (stated
on stderr); never a second process in a batch worker, in a process multiprocessing started, on
one core or with a scene cache kept between plans."""

from __future__ import annotations

import logging
import os
import signal
from concurrent.futures import ProcessPoolExecutor

import multiprocessing

import numpy as np
import pytest

from groundplanner.planners import zones
from groundplanner.planners.zones import loop as zone_loop
from groundplanner.planners.zones import parallel
from groundplanner.planners.zones.cache import SceneCache
from groundplanner.vehicles import load_vehicle

from .test_bound import city, same_plan

def _forkable() -> tuple:
    """may_fork here, whatever the machine's load (the tests run on busy machines too)."""
    old = parallel.BUSY_LOAD_PER_CORE
    parallel.BUSY_LOAD_PER_CORE = float("inf")
    try:
        return parallel.may_fork()
    finally:
        parallel.BUSY_LOAD_PER_CORE = old


pytestmark = pytest.mark.skipif(not _forkable()[0], reason="no second process here: " + _forkable()[1])


@pytest.fixture(autouse=True)
def any_load(monkeypatch):
    monkeypatch.setattr(parallel, "BUSY_LOAD_PER_CORE", float("inf"))


@pytest.fixture
def small_scenes(monkeypatch):
    """Two processes on small cities too, with the city's probe and pairs (fast tests)."""
    monkeypatch.setattr(parallel, "PARALLEL_MIN_KEPT", 0)
    monkeypatch.setattr(zones, "PROBE_MIN_KEPT", 0)


def one_process(sc, monkeypatch, **kw):
    with monkeypatch.context() as m:
        m.setenv(parallel.ENV_SWITCH, "1")
        return zones.plan(sc, **kw)


def same_route(one, two) -> None:
    """The same chosen zone, route and energy (the tables' other zones may differ in status)."""
    assert two.flight_height_m == one.flight_height_m
    assert two.energy_j == one.energy_j
    np.testing.assert_array_equal(two.points_m, one.points_m)
    assert two.extras["horizontal_length_m"] == one.extras["horizontal_length_m"]


def honest(two, one, full) -> None:
    """Every zone of the two-process table is in the one-process and exhaustive tables; where it
    has a route its length and energy are the exhaustive search's; where it was left out or
    bounded out, the exhaustive search prices it above the chosen route (or it has none)."""
    assert [r["height_m"] for r in two.table] == [r["height_m"] for r in one.table] == [r["height_m"] for r in full.table]
    assert [r["selected"] for r in two.table] == [r["selected"] for r in one.table]
    for r, ref in zip(two.table, full.table):
        if r["feasible"]:
            assert r["horizontal_length_m"] == ref["horizontal_length_m"]
            assert r["route_energy_j"] == ref["route_energy_j"]
        elif r["feasible"] is None:      # not searched, or no path short enough to win
            assert "not searched" in r["reason"] or "no path of at most" in r["reason"], r["reason"]
            assert not ref["feasible"] or ref["route_energy_j"] > two.energy_j
        else:
            assert ref["feasible"] is False


@pytest.mark.parametrize("seed,n,clearance_m,vehicle,offset,probe", [
    (46, 49, 8.0, None, "mitre", True), (11, 120, 5.0, None, "mitre", True),
    (12, 150, 6.0, "wu2025-multirotor", "mitre", True),
    # no probe (the plain bound order: the second zone starts unbounded), the certified round offset
    (13, 100, 5.0, None, "mitre", False), (14, 36, 5.0, None, "round", False)])
def test_two_processes_choose_what_one_does(small_scenes, monkeypatch, seed, n, clearance_m, vehicle, offset, probe):
    if not probe:
        monkeypatch.setattr(zones, "PROBE_MIN_KEPT", 10**9)
    sc = city(seed, n=n, clearance_m=clearance_m, vehicle=load_vehicle(vehicle) if vehicle else None)
    two = zones.plan(sc, offset=offset)
    one = one_process(sc, monkeypatch, offset=offset)
    full = one_process(sc, monkeypatch, offset=offset, exhaustive=True)
    procs = two.extras["zone_processes"]
    assert procs["processes"] == 2 and procs["zones_second_process"] >= 1
    assert one.extras["zone_processes"] == {"processes": 1, "why": f"{parallel.ENV_SWITCH} asks for one process"}
    same_route(one, two)
    same_plan(full, two)
    assert two.extras["kept_buildings"] == one.extras["kept_buildings"]
    assert two.extras["safe_nodes"] == one.extras["safe_nodes"]
    honest(two, one, full)
    # every zone's obstacles are this process's again (the second sends them without polygons)
    for r, ref in zip(two.table, full.table):
        if r.get("buildings_kept") is not None:
            assert (r["buildings_kept"], r["buildings_ignored"]) == (ref["buildings_kept"], ref["buildings_ignored"])


def _in_second_process() -> bool:
    return multiprocessing.parent_process() is not None


def test_a_second_process_that_dies_leaves_the_zones_to_this_one(small_scenes, monkeypatch, caplog):
    sc = city(11, n=120)
    one = one_process(sc, monkeypatch, offset="mitre")
    search = zone_loop.ZoneLoop.search

    def dies(self, task):
        if _in_second_process():
            os.kill(os.getpid(), signal.SIGKILL)
        return search(self, task)

    monkeypatch.setattr(zone_loop.ZoneLoop, "search", dies)
    with caplog.at_level(logging.WARNING, logger="groundplanner.planners.zones"):
        two = zones.plan(sc, offset="mitre")
    assert any("second process ended" in m and "searching the rest in this process" in m
               for m in caplog.messages), caplog.messages
    assert two.extras["zone_processes"]["zones_second_process"] == 0
    same_route(one, two)
    assert [r["height_m"] for r in two.table] == [r["height_m"] for r in one.table]


def test_a_search_that_fails_in_the_second_process_is_searched_here(small_scenes, monkeypatch, caplog):
    sc = city(12, n=150, clearance_m=6.0)
    one = one_process(sc, monkeypatch, offset="mitre")
    search = zone_loop.ZoneLoop.search

    def fails(self, task):
        if _in_second_process():
            raise RuntimeError("out of luck")
        return search(self, task)

    monkeypatch.setattr(zone_loop.ZoneLoop, "search", fails)
    with caplog.at_level(logging.WARNING, logger="groundplanner.planners.zones"):
        two = zones.plan(sc, offset="mitre")
    assert any("second process failed at the" in m and "RuntimeError: out of luck" in m for m in caplog.messages)
    same_route(one, two)


def test_an_error_in_this_process_ends_the_second_one(small_scenes, monkeypatch):
    sc = city(11, n=120)
    search = zone_loop.ZoneLoop.search
    seen = []

    def fails_here(self, task):
        if not _in_second_process():
            seen.append(task.k)
            if len(seen) == 2:
                raise RuntimeError("disk on fire")
        return search(self, task)

    monkeypatch.setattr(zone_loop.ZoneLoop, "search", fails_here)
    before = set(multiprocessing.active_children())
    with pytest.raises(RuntimeError, match="disk on fire"):
        zones.plan(sc, offset="mitre")
    assert not [p for p in multiprocessing.active_children() if p not in before]


def _may_fork_here() -> tuple:
    return parallel.may_fork()


def test_never_a_second_process_in_a_worker_one_core_or_with_a_kept_cache(small_scenes, monkeypatch):
    # a pool's worker (a batch worker: ProcessPoolExecutor's are not daemonic)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as ex:
        ok, why = ex.submit(_may_fork_here).result(timeout=60)
    assert not ok and "multiprocessing" in why
    # a scene cache kept between plans (what every batch worker passes)
    sc = city(11, n=120)
    assert "zone_processes" not in zones.plan(sc, offset="mitre", cache=SceneCache(whole_area=True)).extras
    assert parallel.may_fork(SceneCache())[0] is False
    # one core
    with monkeypatch.context() as m:
        m.setattr(os, "sched_getaffinity", lambda pid: {0})
        assert parallel.may_fork() == (False, "one core")
        assert zones.plan(sc, offset="mitre").extras["zone_processes"] == {"processes": 1, "why": "one core"}
    # a busy machine (every core already busy: a second process would only slow both), unless asked
    monkeypatch.setattr(parallel, "BUSY_LOAD_PER_CORE", 2.0)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(os, "getloadavg", lambda: (9.0, 8.0, 7.0))
    ok, why = parallel.may_fork()
    assert not ok and why == "a busy machine (load average 9.0 on 2 cores)"
    monkeypatch.setenv(parallel.ENV_SWITCH, "2")
    assert parallel.may_fork() == (True, "")
    monkeypatch.setattr(os, "getloadavg", lambda: (3.5, 8.0, 7.0))
    monkeypatch.delenv(parallel.ENV_SWITCH)
    assert parallel.may_fork() == (True, "")


def test_small_scenes_stay_in_one_process(monkeypatch):
    sc = city(11, n=120)   # (the default PARALLEL_MIN_KEPT: 200 buildings)
    assert "zone_processes" not in zones.plan(sc, offset="mitre").extras
