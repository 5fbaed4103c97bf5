"""The planner's searches do less work for the same answers (issue 16): a solve is not repeated
for the same problem, a candidate split the coarse bound rules out costs no full cone program,
and the screened solve next to the minimum time (coarse grid infeasible there) gives the full
problem's answer and verdict."""

from __future__ import annotations

import numpy as np
import pytest

from groundplanner.errors import InfeasibleError
from groundplanner.planners.corridor import planner as cp
from groundplanner.planners.corridor.qcp import (CorridorQCP, PowerFit, min_time_exact, solve_direct,
                                                 solve_screened)

H = PowerFit(116.25, 0.0, 0.22)
V = PowerFit(123.20, 12.45, 0.28)


def _toy(N=20, **kw):
    lo = np.array([[-10, -10, 0], [300, -50, 0], [600, -100, 30], [1500, 0, 0]], float)
    hi = np.array([[400, 40, 40], [800, 100, 70], [1700, 300, 90], [2000, 400, 80]], float)
    return CorridorQCP(lo, hi, np.full(4, 40.0), N, [0, 0, 0], [1900, 300, 60], 30.0, 2.0, H, V, **kw)


def test_memo_solves_a_problem_once_however_its_durations_were_formed():
    calls = []

    def solve(p):
        calls.append(p.mission_time_s)
        return solve_direct(p)

    memo = cp._memo_solve(solve)
    assert memo.__qualname__ == solve.__qualname__       # min_time_search's cache key
    p = _toy(N=10)
    r = np.array([1.0, 2.0, 4.0, 1.5])
    a = memo(p.with_durations(r / r.sum() * 300.0))
    b = memo(p.with_durations((r / r.sum()) / np.sum(r / r.sum()) * 300.0))
    assert a is b and len(calls) == 1
    memo(p.with_durations(r / r.sum() * 301.0))          # another problem: solved
    assert len(calls) == 2
    seeded = cp._memo_solve(solve)
    seeded.seed(a)                                        # a solution found elsewhere
    assert seeded(p.with_durations(r / r.sum() * 300.0)) is a and len(calls) == 2


@pytest.mark.parametrize("r", [(1.0, 1.0, 1.0, 1.0), (1.0, 2.0, 4.0, 1.5), (4.0, 1.0, 1.0, 3.0)])
def test_coarse_bound_rules_out_only_times_below_the_threshold(r):
    """_below_coarse_bound(T) true only when T is below the exact threshold by more than the
    oracle's band (so the oracle would have said infeasible without asking the solver)."""
    p = _toy(N=30, climb_mps=3.0, descent_mps=2.0, a_vertical_mps2=1.0)
    r = np.asarray(r) / np.sum(r)
    t = min_time_exact(p, r, refine=False)
    ruled_out = [f for f in (0.5, 0.9, 0.97, 0.995, 0.9999, 1.0, 1.01) if cp._below_coarse_bound(p, r, f * t)]
    assert 0.5 in ruled_out                               # the bound does rule out a clearly short time
    assert all(f * t < t * (1 - 5e-5) for f in ruled_out)
    assert not cp._below_coarse_bound(p.with_slots(15), r, 0.5 * t)   # no 10-slot grid below 15


def _bundled(corridor, scenario, N):
    M = len(corridor.boxes)
    veh = scenario.vehicle
    return CorridorQCP(np.array([b.lo for b in corridor.boxes]), np.array([b.hi for b in corridor.boxes]),
                       np.full(M, 300.0 / M), N, corridor.start_m, corridor.end_m, veh.max_speed_mps,
                       0.7 * veh.max_accel_mps2, H, V, climb_mps=veh.climb_speed_mps,
                       descent_mps=veh.descent_speed_mps,
                       a_vertical_mps2=min(veh.vertical_accel_mps2, 0.7 * veh.max_accel_mps2))


@pytest.mark.parametrize("f", [1 - 1e-3, 1 - 1e-4, 1 + 1e-4, 1 + 1e-3])
def test_screened_next_to_the_threshold_matches_the_full_problem(f, scenario, corridor):
    """Next to the minimum time of the bundled corridor the 10-slot grid is infeasible: the
    screened solve predicts the active set from that grid flown at its own least time and
    verifies on the full problem; the same verdict and optimum as the full problem."""
    p = _bundled(corridor, scenario, 100)
    r = cp.allocation_from_lengths(corridor.reference_lengths_m(), 1.0)
    t = min_time_exact(p, r)
    assert min_time_exact(p.with_slots(10), r) > t * (1 + 1e-3)   # the coarse grid is infeasible here
    q = p.with_durations(r * t * f)
    try:
        full = solve_direct(q)
    except InfeasibleError:
        full = None
    try:
        scr = solve_screened(q)
    except InfeasibleError:
        scr = None
    assert (full is None) == (scr is None) == (f < 1)
    if full is not None:
        assert scr.stats["solver"] == "clarabel-screened"
        assert abs(scr.energy_j - full.energy_j) <= 1e-6 * full.energy_j
        assert np.max(np.abs(scr.points_m - full.points_m)) < 1e-3


def test_warm_energy_search_equals_the_cold_one(scenario, corridor):
    """The energy-optimal search with neighbouring solutions as the active-set predictions
    evaluates the same times and finds the same optimum as with a coarse solve each."""
    from groundplanner.planners.corridor.timing import energy_optimal_time

    p = _bundled(corridor, scenario, 100)
    r = cp.allocation_from_lengths(corridor.reference_lengths_m(), 1.0)
    t = min_time_exact(p, r) * 1.001
    cold = energy_optimal_time(p, solve_screened, r, t_lo_s=t, t_hi_s=2.0 * t)
    memo = cp._memo_solve(solve_screened)
    memo.warm = True
    warm = energy_optimal_time(p, memo, r, t_lo_s=t, t_hi_s=2.0 * t)
    assert warm[0] == cold[0]
    assert [a for a, _ in warm[2]] == [a for a, _ in cold[2]]
    np.testing.assert_allclose([e for _, e in warm[2]], [e for _, e in cold[2]], rtol=1e-8)
    assert any(tr.stats.get("coarse_slots") == 100 for tr in memo._memo.values())   # warm starts were used
