"""Problem (35) for QP solvers (OSQP, PIQP): the balls of (28) and of the speed limit replaced by
an INSCRIBED polytope, so every solution is feasible for the conic problem (conservative).

Polytope: {w : n_i . w <= r cos(theta)} for unit normals n_i (a Fibonacci sphere of
``n_facets`` points) whose covering angle is theta (every direction is within theta of some
n_i), computed exactly from the polytope's vertices; then |w| <= r on the whole polytope. The report carries the facet count, theta,
and the energy difference to the conic optimum (solved as well, with Clarabel).
"""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

from ...errors import InfeasibleError, InputError
from .qcp import CorridorQCP, Trajectory, solve_screened


@lru_cache(maxsize=8)
def inscribed_normals(n_facets: int = 64) -> tuple[np.ndarray, float]:
    """(normals (n, 3), theta) for the polytope {n_i . w <= cos(theta)} inscribed in the unit
    ball. Exact: the polytope's vertices are enumerated (all triples of facets) and theta is set
    so that the farthest vertex lies on the sphere."""
    from itertools import combinations

    i = np.arange(n_facets) + 0.5
    phi = np.arccos(1 - 2 * i / n_facets)
    th = np.pi * (1 + 5 ** 0.5) * i
    n = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)
    tri = np.array(list(combinations(range(n_facets), 3)))
    A = n[tri]                                            # (T, 3, 3)
    ok = np.abs(np.linalg.det(A)) > 1e-9
    x = np.linalg.solve(A[ok], np.ones((int(ok.sum()), 3, 1)))[:, :, 0]   # vertices for c = 1
    feas = np.all(x @ n.T <= 1 + 1e-9, axis=1)
    rmax = float(np.max(np.linalg.norm(x[feas], axis=1)))
    return n, float(np.arccos(1.0 / rmax))


def solve_polyhedral(problem: CorridorQCP, solver: str = "OSQP", n_facets: int = 64,
                     compare: bool = True) -> Trajectory:
    import cvxpy as cp

    if problem.horizontal.c1 != 0:
        raise InputError("the polyhedral (OSQP/PIQP) path needs c1_h = 0 (the Table 2 form); "
                         "use a conic solver", where="--solver")
    t0 = time.perf_counter()
    nrm, theta = inscribed_normals(n_facets)
    shrink = float(np.cos(theta))
    M, N, K = problem.segments, problem.slots, problem.total_slots
    dt = problem.dt_s()
    h, v = problem.horizontal, problem.vertical
    s = cp.Variable((K + 1, 3))
    u = cp.Variable((K, 3))
    cons = [s[0] == problem.start_m, s[K] == problem.end_m, u[K - 1] == 0,
            s[1:] == s[:-1] + cp.multiply(dt[:, None], u),
            cp.abs(u) <= problem.v_max_mps,
            u @ nrm.T <= problem.v_max_mps * shrink]
    du = cp.vstack([u[:1], u[1:] - u[:-1]])
    cons += [du @ nrm.T <= (problem.a_max_mps2 * shrink) * dt[:, None]]
    lo_z, hi_z = problem.vz_bounds
    cons += [u[:, 2] <= hi_z, u[:, 2] >= lo_z]                       # climb / descent (linear, exact)
    if problem.has_az_bound:
        cons += [cp.abs(du[:, 2]) <= problem.a_vertical_mps2 * dt]
    for i in range(M):
        seg = s[i * N:(i + 1) * N + 1]
        cons += [seg >= problem.lo_m[i][None, :], seg <= problem.hi_m[i][None, :]]
    e = (float(np.sum(dt)) * (h.c0 + v.c0)
         + h.c2 * cp.sum(cp.multiply(dt[:, None], cp.square(u[:, :2] - problem.wind_mps[None, :])))
         + v.c1 * (dt @ u[:, 2]) + v.c2 * cp.sum(cp.multiply(dt, cp.square(u[:, 2]))))
    prob = cp.Problem(cp.Minimize(e), cons)
    opts = {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 200000, "polishing": True} \
        if solver.upper() == "OSQP" else {}
    try:
        prob.solve(solver=solver.upper(), **opts)
    except cp.error.SolverError as err:
        raise InfeasibleError(f"corridor QCP (polyhedral): solver {solver} failed: {err}") from err
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise InfeasibleError(f"corridor QCP (polyhedral inner approximation) is {prob.status} for "
                              f"mission time {problem.mission_time_s:.1f} s")
    stats = {"solver": f"cvxpy+{solver.lower()} (polyhedral inner approximation)",
             "status": prob.status, "approximation": "inscribed polytope",
             "facets": int(n_facets), "covering_angle_deg": float(np.degrees(theta)),
             "radius_factor": shrink, "wall_s": time.perf_counter() - t0}
    if compare:
        try:
            conic = solve_screened(problem)
            stats["conic_energy_j"] = conic.energy_j
            stats["energy_difference_rel"] = (float(prob.value) - conic.energy_j) / conic.energy_j
        except InfeasibleError:
            stats["conic_energy_j"] = None
    return Trajectory(points_m=np.asarray(s.value), velocity_mps=np.asarray(u.value), dt_s=dt,
                      time_s=np.concatenate([[0.0], np.cumsum(dt)]), energy_j=float(prob.value),
                      slots=N, stats=stats)
