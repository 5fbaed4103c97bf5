"""Successive convex approximation of problem (35) with a physical (non-convex) power model.

Beyond Wu et al. 2025 (who solve only the convex Table 2 fit): with the physical multirotor model
(``wu2025-multirotor``, eqs. 10-24) the power is not convex in speed (it falls, then rises), so
problem (35) is solved in the manner of Zeng et al. (ref. 24 of 000): a sequence of convex
problems, each with the same constraints (27)-(32) as the fitted QCP and a convex local model of
the energy around the current trajectory, started from the fitted solution.

Local model of slot k (velocity u_k, duration dt_k, altitude of the slot's mid point):
    dt_k [ p(u^i_k) + g_k . (u_k - u^i_k) + 1/2 sum_a (c_ka + lam) (u_ka - u^i_ka)^2 ]
with g_k the gradient of p(|u_xy|, u_z) (central differences), c_ka >= 0 the non-negative part
of the curvature along axis a and lam >= 0 a proximal weight (a trust region). A step is
accepted only when the TRUE energy sum_k dt_k p(u_k) decreases; otherwise lam grows and the
subproblem is solved again. So the energy decreases monotonically, every iterate satisfies all
constraints (each subproblem has them exactly), and the iteration stops when the relative energy
decrease of an accepted step is below ``tol`` (default 1e-6), or after ``max_iter`` subproblems.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleError
from .qcp import CorridorQCP, Trajectory, assemble, clarabel_settings, trajectory_from_x

log = logging.getLogger(__name__)


def slot_altitudes_m(points_m: np.ndarray, ground_m: float) -> np.ndarray:
    """(K,) AMSL altitude of each slot's mid point."""
    return ground_m + 0.5 * (points_m[1:, 2] + points_m[:-1, 2])


def true_power_w(model, u: np.ndarray, alt_m: np.ndarray, wind_mps=None) -> np.ndarray:
    """(K,) the model's power at the slots' airspeeds (wind (2,) or (K, 2): air velocity E, N)."""
    w = np.zeros(2) if wind_mps is None else np.asarray(wind_mps, float)
    vh = np.hypot(u[:, 0] - w[..., 0], u[:, 1] - w[..., 1])
    return np.asarray(model.power_w(vh, u[:, 2], alt_m), dtype=float)


def slot_wind_mps(wind, points_m: np.ndarray):
    """(K, 2) wind at each slot's mid height (wind: groundplanner.energy.Wind or None)."""
    if wind is None or wind.is_calm:
        return None
    return np.asarray(wind.vector_mps(0.5 * (points_m[1:, 2] + points_m[:-1, 2])), float)


def true_energy_j(model, traj: Trajectory, ground_m: float, wind=None) -> float:
    alt = slot_altitudes_m(traj.points_m, ground_m)
    w = slot_wind_mps(wind, traj.points_m)
    return float(np.sum(true_power_w(model, traj.velocity_mps, alt, w) * traj.dt_s))


def _local_model(model, u: np.ndarray, alt: np.ndarray, w=None, h: float = 1e-3, hc: float = 0.25):
    """Gradient (K, 3) and non-negative axis curvatures (K, 3) of p at u."""
    grad = np.empty_like(u)
    curv = np.empty_like(u)
    p0 = true_power_w(model, u, alt, w)
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        grad[:, a] = (true_power_w(model, u + e, alt, w) - true_power_w(model, u - e, alt, w)) / (2 * h)
        e[a] = hc
        c = (true_power_w(model, u + e, alt, w) - 2 * p0 + true_power_w(model, u - e, alt, w)) / hc ** 2
        curv[:, a] = np.maximum(c, 0.0)
    return p0, grad, curv


@dataclass(frozen=True)
class SCAResult:
    trajectory: Trajectory
    energy_j: float                 # physical energy of the final trajectory
    start_energy_j: float           # physical energy of the fitted (starting) trajectory
    fitted_energy_j: float          # the fitted QCP's own energy of the starting trajectory
    iterations: int                 # subproblems solved
    accepted: int
    converged: bool
    tol: float
    history_j: tuple[float, ...]

    def report(self) -> dict:
        return {"physical_energy_j": self.energy_j, "start_physical_energy_j": self.start_energy_j,
                "fitted_energy_j": self.fitted_energy_j, "iterations": self.iterations,
                "accepted_steps": self.accepted, "converged": self.converged, "tol": self.tol,
                "saving_vs_fitted_trajectory": 1.0 - self.energy_j / self.start_energy_j,
                "history_j": list(self.history_j)}


def sca_solve(problem: CorridorQCP, model, start: Trajectory, *, altitude_amsl_m: float = 0.0,
              ground_m: float | None = None, tol: float = 1e-6, max_iter: int = 60,
              wind=None, lam_grow: float = 4.0, lam_shrink: float = 0.3,
              lam_start: float = 0.1) -> SCAResult:
    """Minimise the physical energy over the constraints of ``problem`` by SCA from ``start``.

    ``ground_m``: ground elevation AMSL for the per-slot altitudes (default: altitude_amsl_m
    minus the mean start/end height, i.e. the caller's reference altitude).
    """
    import clarabel

    if ground_m is None:
        ground_m = altitude_amsl_m - 0.5 * float(problem.start_m[2] + problem.end_m[2])
    dt = problem.dt_s()
    traj = start
    E = true_energy_j(model, traj, ground_m, wind)
    E0 = E
    hist = [E]
    lam = 0.0
    lam_floor = 0.0
    it = acc = 0
    converged = False
    t0 = time.perf_counter()
    while it < max_iter:
        u0 = traj.velocity_mps
        alt = slot_altitudes_m(traj.points_m, ground_m)
        p0, g, c = _local_model(model, u0, alt, slot_wind_mps(wind, traj.points_m))
        # a small floor on the prox weight keeps every subproblem strictly convex
        lam_floor = 1e-3 * float(np.mean(c[c > 0])) if np.any(c > 0) else 1e-3
        lam = max(lam, lam_floor)
        while it < max_iter:
            it += 1
            w = dt[:, None] * (c + lam)
            lin = dt[:, None] * g - w * u0
            const = float(np.sum(dt * (p0 - np.sum(g * u0, axis=1)) + 0.5 * np.sum(w * u0 * u0, axis=1)))
            data = assemble(problem, weights=w, linear=lin, const=const)
            sol = clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones,
                                         clarabel_settings(1e-8, 200, False)).solve()
            status = str(sol.status)
            if "PrimalInfeasible" in status and "Almost" not in status:
                # cannot happen in exact arithmetic: the current iterate is feasible
                raise InfeasibleError(f"SCA subproblem {it} is {status}")
            if "Solved" in status:
                cand = trajectory_from_x(problem, np.asarray(sol.x), float(sol.obj_val) + const, {})
                E_new = true_energy_j(model, cand, ground_m, wind)
            else:               # numerical trouble: treat as a rejected step (larger prox weight)
                E_new = np.inf
            if E_new <= E:
                dec = (E - E_new) / E
                traj, E = cand, E_new
                hist.append(E)
                acc += 1
                lam = max(lam * lam_shrink, lam_floor)
                log.info("SCA step %d (subproblem %d): physical energy %.2f J (-%.2e)", acc, it, E, dec)
                if dec < tol:
                    converged = True
                break
            lam = max(lam_grow * lam, lam_start * float(np.mean(c[c > 0])) if np.any(c > 0) else 1.0)
        if converged:
            break
    stats = dict(start.stats)
    stats.update({"sca_iterations": it, "sca_wall_s": time.perf_counter() - t0})
    final = Trajectory(points_m=traj.points_m, velocity_mps=traj.velocity_mps, dt_s=traj.dt_s,
                       time_s=traj.time_s, energy_j=E, slots=traj.slots, stats=stats)
    return SCAResult(final, E, E0, float(start.energy_j), it, acc, converged, tol, tuple(hist))
