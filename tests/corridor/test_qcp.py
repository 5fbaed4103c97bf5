"""The direct Clarabel assembly solves the same problem as the cvxpy reference (eqs. 25-35)."""

from __future__ import annotations

import numpy as np
import pytest

from groundplanner.errors import InfeasibleError
from groundplanner.planners.corridor.qcp import (CorridorQCP, PowerFit, energy_j, solve_cvxpy,
                                                 solve_direct)

H = PowerFit(116.25, 0.0, 0.22)
V = PowerFit(123.20, 12.45, 0.28)


def toy(N=30, durations=(40.0, 40.0, 60.0, 40.0), h=H, v=V, v_max=30.0):
    lo = np.array([[-10, -10, 0], [300, -50, 0], [600, -100, 30], [1500, 0, 0]], float)
    hi = np.array([[400, 40, 40], [800, 100, 70], [1700, 300, 90], [2000, 400, 80]], float)
    return CorridorQCP(lo, hi, np.array(durations), N, [0, 0, 0], [1900, 300, 60], v_max, 2.0, h, v)


def test_direct_equals_cvxpy_reference():
    p = toy()
    a = solve_direct(p)
    b = solve_cvxpy(p)
    assert a.energy_j == pytest.approx(b.energy_j, rel=1e-7)
    assert energy_j(a, H, V) == pytest.approx(a.energy_j, rel=1e-9)
    assert np.max(np.abs(a.points_m - b.points_m)) < 1e-2   # the optimum is unique up to tol


def test_bundled_corridor_direct_equals_cvxpy(corridor):
    boxes = corridor.boxes
    M = len(boxes)
    p = CorridorQCP(np.array([b.lo for b in boxes]), np.array([b.hi for b in boxes]),
                    np.full(M, 350.0 / M), 20, corridor.start_m, corridor.end_m, 30.0, 2.0, H, V)
    a, b = solve_direct(p), solve_cvxpy(p)
    assert a.energy_j == pytest.approx(b.energy_j, rel=1e-7)


def test_linear_horizontal_term_uses_the_epigraph():
    h = PowerFit(100.0, 3.0, 0.1)
    p = toy(N=20, h=h)
    a, b = solve_direct(p), solve_cvxpy(p)
    assert a.energy_j == pytest.approx(b.energy_j, rel=1e-7)
    assert energy_j(a, h, V) == pytest.approx(a.energy_j, rel=1e-6)


def test_speed_limit_on_the_norm_is_enforced_by_both():
    d = (22.0, 22.0, 40.0, 22.0)          # tight: the free optimum peaks at ~20.1 m/s
    free = solve_direct(toy(N=20, durations=d))
    peak = np.linalg.norm(free.velocity_mps, axis=1).max()
    assert 19.5 < peak < 21.0
    p = toy(N=20, durations=d, v_max=20.2)
    a, b = solve_direct(p), solve_cvxpy(p)
    assert a.energy_j == pytest.approx(b.energy_j, rel=1e-6)
    assert np.linalg.norm(a.velocity_mps, axis=1).max() <= 20.2 + 1e-6
    for solve in (solve_direct, solve_cvxpy):
        with pytest.raises(InfeasibleError):
            solve(toy(N=20, durations=d, v_max=19.0))


@pytest.mark.parametrize("solve", [solve_direct, solve_cvxpy])
def test_too_short_is_infeasible(solve):
    with pytest.raises(InfeasibleError):
        solve(toy(N=20, durations=(5.0, 5.0, 5.0, 5.0)))


def test_endpoint_outside_first_block_is_infeasible():
    p = toy()
    bad = CorridorQCP(p.lo_m, p.hi_m, p.durations_s, 10, [-50, 0, 0], p.end_m, 30, 2, H, V)
    with pytest.raises(InfeasibleError, match="pickup"):
        solve_direct(bad)


@pytest.mark.parametrize("N", [60, 300])
def test_screened_solve_equals_direct_and_cvxpy(N):
    from groundplanner.planners.corridor.qcp import solve_screened

    p = toy(N=N)
    a = solve_screened(p)
    b = solve_direct(p)
    assert a.stats["solver"] == "clarabel-screened"     # it did not fall back
    assert a.energy_j == pytest.approx(b.energy_j, rel=1e-7)
    assert energy_j(a, H, V) == pytest.approx(a.energy_j, rel=1e-7)
    if N <= 60:
        assert a.energy_j == pytest.approx(solve_cvxpy(p).energy_j, rel=1e-7)
    assert np.max(np.abs(a.points_m - b.points_m)) < 5e-2


def test_screened_on_bundled_corridor_adds_violated_constraints(corridor):
    """Start from an empty screen: the verification loop must find and add what binds."""
    from groundplanner.planners.corridor.qcp import Screen, solve_screened

    boxes = corridor.boxes
    M = len(boxes)
    p = CorridorQCP(np.array([b.lo for b in boxes]), np.array([b.hi for b in boxes]),
                    np.full(M, 350.0 / M), 50, corridor.start_m, corridor.end_m, 30.0, 2.0, H, V)
    empty = Screen((np.zeros(0, int),) * 3, np.zeros(0, int), np.zeros(0, int))
    assert empty.empty()
    a = solve_screened(p, screen=empty, max_rounds=30)
    b = solve_direct(p)
    assert a.stats["solver"] == "clarabel-screened" and len(a.stats["rounds"]) > 1
    assert a.stats["rounds"][0]["violated"]["accel"] > 0
    assert a.energy_j == pytest.approx(b.energy_j, rel=1e-7)


def test_screened_infeasible_matches_direct():
    from groundplanner.planners.corridor.qcp import solve_screened

    with pytest.raises(InfeasibleError):
        solve_screened(toy(N=200, durations=(5.0, 5.0, 5.0, 5.0)))


@pytest.mark.parametrize("solver,N", [("PIQP", 30), ("OSQP", 10)])
def test_polyhedral_inner_approximation_is_feasible_and_close(solver, N):
    from groundplanner.planners.corridor.polyhedral import inscribed_normals, solve_polyhedral

    p = toy(N=N)
    a = solve_polyhedral(p, solver)
    st = a.stats
    assert "inner approximation" in st["solver"] and st["conic_energy_j"] is not None
    # inner approximation: never better than the conic optimum, and feasible for the true cones
    assert a.energy_j >= st["conic_energy_j"] * (1 - 1e-6)
    assert 0 <= st["energy_difference_rel"] < 1e-3
    assert np.linalg.norm(a.velocity_mps, axis=1).max() <= p.v_max_mps + 1e-5
    acc = a.accel_mps2()
    assert acc.max() <= p.a_max_mps2 * (1 + 1e-5)
    # the polytope really is inscribed: random points of it stay in the unit ball
    n, th = inscribed_normals(64)
    rng = np.random.default_rng(1)
    w = rng.uniform(-1, 1, size=(20000, 3))
    inside = np.all(w @ n.T <= np.cos(th), axis=1)
    assert inside.any() and np.linalg.norm(w[inside], axis=1).max() <= 1 + 1e-9


@pytest.mark.parametrize("h", [H, PowerFit(100.0, 3.0, 0.1)])
def test_wind_all_formulations_agree(h):
    from dataclasses import replace

    from groundplanner.planners.corridor.qcp import solve_screened

    p = replace(toy(N=60, h=h), wind_mps=np.array([4.0, -3.0]))
    a, b, c = solve_screened(p), solve_direct(p), solve_cvxpy(p)
    assert a.energy_j == pytest.approx(c.energy_j, rel=1e-7)
    assert b.energy_j == pytest.approx(c.energy_j, rel=1e-7)
    assert energy_j(a, h, V, p.wind_mps) == pytest.approx(a.energy_j, rel=1e-7)
    calm = solve_direct(toy(N=60, h=h))
    assert abs(calm.energy_j - a.energy_j) > 1.0            # the wind matters


@pytest.mark.parametrize("solver,rel", [("ECOS", 1e-6), ("SCS", 1e-3)])
def test_other_conic_solvers_on_the_reference(solver, rel):
    p = toy(N=20)
    assert solve_cvxpy(p, solver).energy_j == pytest.approx(solve_direct(p).energy_j, rel=rel)
