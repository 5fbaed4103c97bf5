"""The corridor searches' solves ahead on a second core (planners/corridor/ahead.py): the same
plan, bit for bit, as in one process; GROUNDPLANNER_CORRIDOR_PROCESSES=1 turns it off; a
second process that fails or dies changes nothing; it writes nothing to the user's terminal."""

from __future__ import annotations

import os

import numpy as np
import pytest

from groundplanner.planners.corridor import ahead
from groundplanner.planners.corridor import planner as cp


def _plan(scenario, corridor, monkeypatch, processes: str):
    monkeypatch.setenv(ahead.ENV_SWITCH, processes)
    cp._MIN_TIME_CACHE.clear()          # searched afresh, not remembered from another test
    return cp.plan(scenario, slots=100, corridor=corridor)


def _same(a, b) -> None:
    """Two plans equal bit for bit: the route, the trajectory and every search figure."""
    assert np.array_equal(a.points_m, b.points_m)
    assert np.array_equal(a.time_s, b.time_s)
    assert a.energy_j == b.energy_j
    ta, tb = a.extras["_trajectory"], b.extras["_trajectory"]
    assert np.array_equal(ta.points_m, tb.points_m)
    assert np.array_equal(ta.velocity_mps, tb.velocity_mps)
    for k in ("min_feasible_time_s", "energy_at_min_time_j", "energy_optimal_time_s", "energy_optimal_j",
              "energy_vs_time", "segment_times_s"):
        assert a.extras.get(k) == b.extras.get(k), k


def test_two_processes_plan_the_same_bits(scenario, corridor, monkeypatch):
    one = _plan(scenario, corridor, monkeypatch, "1")
    two = _plan(scenario, corridor, monkeypatch, "2")
    assert one.extras["_search_processes"] == {"processes": 1}
    got = two.extras["_search_processes"]
    assert got["processes"] == 2
    # the bundled corridor's predictions all come true: every answer of the second process is used
    assert got["taken"] >= 1 and got["taken"] == got["jobs"]
    _same(one, two)


def test_switch_turns_the_second_process_off(scenario, corridor, monkeypatch):
    def no_fork(*a, **k):
        raise AssertionError("forked although GROUNDPLANNER_CORRIDOR_PROCESSES=1")

    monkeypatch.setattr(ahead.Ahead, "start", classmethod(no_fork))
    r = _plan(scenario, corridor, monkeypatch, "1")
    assert r.extras["_search_processes"] == {"processes": 1}
    for off in ("0", "off", "no"):
        monkeypatch.setenv(ahead.ENV_SWITCH, off)
        assert ahead.may_fork() == (False, f"{ahead.ENV_SWITCH} asks for one process")


def test_a_second_process_that_dies_changes_nothing(scenario, corridor, monkeypatch):
    one = _plan(scenario, corridor, monkeypatch, "1")

    def dies(jobs, conn, parent_pid):
        os._exit(3)

    monkeypatch.setattr(ahead, "_child", dies)
    two = _plan(scenario, corridor, monkeypatch, "2")
    got = two.extras["_search_processes"]
    assert got["processes"] == 2 and got["taken"] == 0 and got["solved_here"] >= 1
    _same(one, two)


def test_a_job_that_fails_there_is_solved_here():
    def fails():
        raise RuntimeError("no answer")

    a = ahead.Ahead.start([("a", fails), ("b", lambda: 41 + 1)])
    try:
        a.proc.join(30)          # (answered, or it would be solved here: not what is tested)
        assert a.take("b") == (True, ("ok", 42))
        assert a.take("a") == (False, None)
        assert a.take("never submitted") == (False, None)
    finally:
        a.stop()


def test_a_failed_job_is_not_waited_for(monkeypatch):
    import time

    def fails():
        raise RuntimeError("no answer")

    monkeypatch.setattr(ahead, "WAIT_S", 0.5)
    a = ahead.Ahead.start([("a", fails), ("slow", lambda: time.sleep(20))])
    try:
        t0 = time.monotonic()
        while 1 not in a.started and time.monotonic() - t0 < 30:
            a._read(1.0)
        # "a" started and failed there: solved here at once, the second process not ended for
        # keeping this one waiting (it would be, after WAIT_S, if the failure went unseen)
        assert a.take("a") == (False, None)
        assert 0 in a.failed and a.alive
    finally:
        a.stop(polite=False)


def test_infeasible_answers_raise_as_here():
    from groundplanner.errors import InfeasibleError

    def infeasible():
        raise InfeasibleError("too short", where="leg")

    a = ahead.Ahead.start([("x", infeasible)])
    try:
        a.proc.join(30)
        found, ans = a.take("x")
    finally:
        a.stop()
    assert found and ans == ("infeasible", "too short", "leg")


def test_a_job_not_started_there_is_solved_here_and_skipped_there():
    import time

    a = ahead.Ahead.start([("slow", lambda: time.sleep(3.0)), ("next", lambda: 1)])
    try:
        t0 = time.monotonic()
        while 0 not in a.started and time.monotonic() - t0 < 30:
            a._read(1.0)
        assert a.take("next") == (False, None)      # queued behind "slow": solved here
        a.proc.join(30)
        assert a.take("slow")[0] is True
        assert 1 not in a.started                   # skipped there
    finally:
        a.stop()


def test_second_process_writes_nothing_to_the_terminal(capfd):
    import sys

    def noisy():
        print("to stdout")
        sys.stderr.write("to stderr\n")
        os.write(1, b"fd 1\n")
        os.write(2, b"fd 2\n")
        return 7

    a = ahead.Ahead.start([("n", noisy)])
    try:
        a.proc.join(30)
        assert a.take("n") == (True, ("ok", 7))
    finally:
        a.stop()
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_one_process_on_a_busy_machine_or_in_a_pool(monkeypatch):
    monkeypatch.setenv(ahead.ENV_SWITCH, "auto")
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(os, "getloadavg", lambda: (100.0, 100.0, 100.0))
    ok, why = ahead.may_fork()
    assert not ok and "busy" in why
    monkeypatch.setenv(ahead.ENV_SWITCH, "2")          # forks whatever the load
    assert ahead.may_fork() == (True, "")
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert ahead.may_fork()[0] is False

    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=lambda: q.put(ahead.may_fork()))
    p.start()
    res = q.get(timeout=30)
    p.join(30)
    assert res[0] is False and "multiprocessing" in res[1]


@pytest.mark.parametrize("costs, at", [([1, 1, 1, 2, 2], 3), ([1, 2, 2], 2), ([2, 1], 1), ([1, 1], 1)])
def test_split_balances_the_two_processes(costs, at):
    assert cp._ahead_split(costs) == at


def test_return_leg_on_the_second_core_is_the_same_route(scenario, corridor, monkeypatch):
    sc = scenario.with_order(return_to_launch=True)
    plans = []
    for processes in ("1", "2"):
        monkeypatch.setenv(ahead.ENV_SWITCH, processes)
        cp._MIN_TIME_CACHE.clear()
        lines: list[str] = []
        # (N > 40: the screened solver, whose last point is the drop-off point exactly, as predicted)
        plans.append((cp.plan(sc, slots=50, corridor=corridor, progress=lines.append), lines))
    (one, l1), (two, l2) = plans
    assert one.extras["_return_leg_processes"] == 1 and two.extras["_return_leg_processes"] == 2
    _same(one, two)
    assert one.table == two.table and one.roles == two.roles
    ra, rb = one.extras["_return_trajectory"], two.extras["_return_trajectory"]
    assert np.array_equal(ra.points_m, rb.points_m) and np.array_equal(ra.velocity_mps, rb.velocity_mps)
    assert one.extras["return_leg"]["segment_times_s"] == two.extras["return_leg"]["segment_times_s"]
    # the return leg's progress lines are shown here too, in the same order (their timings differ)
    strip = [ln.split(" (")[0] for ln in l1], [ln.split(" (")[0] for ln in l2]
    assert strip[0] == strip[1] and "corridor: planning the return leg" in l2


def test_return_leg_planned_here_when_the_delivery_leg_ends_elsewhere(scenario, corridor, monkeypatch):
    # N <= 40: the direct solver's last point is the drop-off point up to round-off, not the
    # point the second process started from: its return leg is not taken, the same one is planned here
    sc = scenario.with_order(return_to_launch=True)
    got = []
    for processes in ("1", "2"):
        monkeypatch.setenv(ahead.ENV_SWITCH, processes)
        cp._MIN_TIME_CACHE.clear()
        got.append(cp.plan(sc, slots=30, corridor=corridor, search=False))
    assert got[1].extras["_return_leg_processes"] == 1
    _same(*got)
