"""The corridor planner of Wu et al. 2025 end to end: A* -> flight blocks -> QCP (35) ->
Algorithm 1 -> Algorithm 2 / energy-optimal time -> Route.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ...errors import InfeasibleError, InputError
from ..route import Route
from .astar import astar
from .blocks import Box, build_corridor
from .occupancy import (Airspace, airspace_from_scenario, build_grid, check_pad_free, default_resolution_m,
                        free_pad_cell)
from .qcp import (_STRETCH_SPEED_RATIO, CorridorQCP, PowerFit, Trajectory, Unverified, energy_j, min_time_exact,
                  screen_from_coarse, slot_power_w, solve_cvxpy, solve_direct, solve_screened)
from . import timing as _timing
from .timing import (allocation_from_lengths, bisect_min_time, energy_optimal_time, first_probes, in_band,
                     kinematic_lower_bound_s, min_feasible_time, threshold_oracle, time_weights)

log = logging.getLogger(__name__)

SOLVERS = ("clarabel", "clarabel-direct", "cvxpy", "cvxpy-clarabel", "ecos", "scs", "osqp", "piqp")
SEARCH_SLOTS = 100   # N used inside the Algorithm 2 / energy-optimal-time searches


@dataclass(frozen=True)
class Corridor:
    """Geometry of one leg: A* path (metres), the chain of blocks and how they were made."""

    start_m: np.ndarray
    end_m: np.ndarray
    astar_path_m: np.ndarray       # (P, 3)
    boxes: tuple[Box, ...]
    resolution_m: float
    info: dict = field(default_factory=dict)

    def reference_points_m(self) -> np.ndarray:
        """(M+1, 3): start, the centres of consecutive block overlaps, end."""
        pts = [self.start_m]
        for a, b in zip(self.boxes[:-1], self.boxes[1:]):
            c = a.intersection(b)
            pts.append(0.5 * (c.lo + c.hi))
        pts.append(self.end_m)
        return np.array(pts)

    def reference_lengths_m(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self.reference_points_m(), axis=0), axis=1)


def pad_point(pad, delivery=None, scenario=None) -> np.ndarray:
    """Pad as a 3D point (local z: with a scenario, its own ground + height); at a winch / drop
    delivery the drop-off point is the hover point."""
    z = float(scenario.pad_z_m(pad)) if scenario is not None else float(pad.height_m)
    if delivery is not None and delivery.action in ("winch", "drop"):
        z += float(delivery.winch_height_m)
    return np.array([pad.x_m, pad.y_m, z], float)


def build_leg_corridor(airspace: Airspace, start_m, end_m, resolution_m: float) -> Corridor:
    """Steps 1-2 of section 3.1: voxel grid, A*, flight blocks."""
    check_pad_free(airspace, start_m, "start")
    check_pad_free(airspace, end_m, "end")
    grid = build_grid(airspace, resolution_m)
    c0, c1 = free_pad_cell(grid, start_m), free_pad_cell(grid, end_m)
    for name, p, c in (("start", start_m, c0), ("end", end_m, c1)):
        lo, hi = grid.cell_box(c)
        if not (np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9)):
            raise InputError(f"the {name} point {np.round(p, 1).tolist()} lies outside the search domain")
    cells = astar(grid, c0, c1)
    path = np.array([grid.centre_of(c) for c in cells])
    path[0], path[-1] = start_m, end_m
    boxes, info = build_corridor(airspace, grid, cells, start_m, end_m)
    info = dict(info, grid_shape=list(grid.shape), occupied_fraction=float(grid.occupied.mean()))
    return Corridor(np.asarray(start_m, float), np.asarray(end_m, float), path, tuple(boxes),
                    float(resolution_m), info)


def power_fits(model, v_max_mps: float, altitude_amsl_m: float):
    """(horizontal, vertical, physical model or None): the fitted model's own coefficients, or a
    least-squares fit of a physical model (energy.fit_quadratic) at the loaded weight."""
    if hasattr(model, "horizontal") and hasattr(model, "vertical"):
        h, v = model.horizontal, model.vertical
        return PowerFit(h.c0, h.c1, h.c2), PowerFit(v.c0, v.c1, v.c2), None
    from ...energy import fit_quadratic

    fm, _, _ = fit_quadratic(model, v_max_mps, v_max_mps, altitude_amsl_m)
    h, v = fm.horizontal, fm.vertical
    return PowerFit(h.c0, h.c1, h.c2), PowerFit(v.c0, v.c1, v.c2), model


def make_solver(solver: str) -> Callable[[CorridorQCP], Trajectory]:
    s = solver.lower()
    if s == "clarabel":
        return solve_screened
    if s == "clarabel-direct":
        return solve_direct
    if s in ("cvxpy", "cvxpy-clarabel"):
        return lambda p: solve_cvxpy(p, "CLARABEL")
    if s in ("ecos", "scs"):
        return lambda p: solve_cvxpy(p, s.upper())
    if s in ("osqp", "piqp"):
        from .polyhedral import solve_polyhedral

        return lambda p: solve_polyhedral(p, s.upper(), compare=False)
    raise InputError(f"unknown corridor solver {solver!r}; choose one of {', '.join(SOLVERS)}",
                     where="--solver")


def constant_speed_energy_j(path_m: np.ndarray, duration_s: float, horizontal: PowerFit,
                            vertical: PowerFit, wind_mps=(0.0, 0.0)) -> float:
    """The path flown at one constant speed L / T (no acceleration phases): the paper's yellow
    line of Figure 14. Each leg's velocity is split into |v_xy| and v_z for eq. (33)."""
    d = np.diff(np.asarray(path_m, float), axis=0)
    L = np.linalg.norm(d, axis=1)
    keep = L > 1e-9
    d, L = d[keep], L[keep]
    vbar = L.sum() / duration_s
    t = L / vbar
    u = d / L[:, None] * vbar
    return float(np.sum(slot_power_w(u, horizontal, vertical, wind_mps) * t))


def lower_bound_j(length_m: float, dz_m: float, horizontal: PowerFit, vertical: PowerFit,
                  v_max_mps: float) -> tuple[float, float]:
    """(E_lb, v*): route length at the energy-optimal constant horizontal speed,
    e(v) = (P_h(v) + P_v(0)) / v per metre, minimised on (0, V_max], plus the linear climb term
    c1_v dz which every profile pays (sum dt c1_v v_z = c1_v dz)."""
    c0 = horizontal.c0 + vertical.c0
    v = np.linspace(0.5, v_max_mps, 2000)
    e = (c0 + horizontal.c1 * v + horizontal.c2 * v * v) / v
    i = int(np.argmin(e))
    return float(length_m * e[i] + vertical.c1 * dz_m), float(v[i])


def _segment_table(traj: Trajectory, corridor: Corridor, p: np.ndarray):
    """Per-segment rows; p (K,) is the power of each slot (W)."""
    seg = traj.segment_of_slot()
    e = p * traj.dt_s
    sp_ = np.linalg.norm(traj.velocity_mps, axis=1)
    acc = traj.accel_mps2()
    lens = traj.segment_lengths_m()
    rows = []
    for i in range(traj.segments):
        m = seg == i
        rows.append({
            "segment": i + 1,
            "time_s": float(traj.dt_s[m].sum()),
            "length_m": float(lens[i]),
            "energy_j": float(e[m].sum()),
            "peak_speed_mps": float(sp_[m].max()),
            "peak_accel_mps2": float(acc[m].max()),
            "block_lo_m": corridor.boxes[i].lo.tolist(),
            "block_hi_m": corridor.boxes[i].hi.tolist(),
        })
    return tuple(rows)


FILL_MODES = ("pad", "hover", "early", "paper")
#: the QCP plans with this fraction of the vehicle's acceleration limit: the autopilot flies the
#: planned turns as fillets at up to the full limit (mission.turns sizes them for 1.1 v^2 / a), so
#: a profile at the limit itself would be flown slower than planned
ACCEL_FRACTION = 0.7
MIN_TAKEOFF_HEIGHT_M = 2.0   # the mission builder's lowest take-off target (mission.build)
MIN_TIME_TOL_S = 0.05        # Algorithm 2 bisection tolerance: the minimum is printed to 0.1 s


def takeoff_height_m(order) -> float:
    """Height of the vertical take-off / landing column above a ground pad: the order's vertical
    clearance (the cruise stays that far off the ground), at least the mission builder's
    MIN_TAKEOFF_HEIGHT_M."""
    return max(MIN_TAKEOFF_HEIGHT_M, float(order.clearance_v_m))


def column_height_m(scenario, pad) -> float:
    """The take-off / landing column over a ground pad: takeoff_height_m, and over terrain high
    enough that its top clears the terrain obstacles (occupancy.terrain_obstacles: the ground
    within the clearance and the acceptance radius, rounded up to a band, plus the terrain error)
    by the vertical clearance."""
    from .occupancy import TERRAIN_BAND_M

    order = scenario.order
    h = takeoff_height_m(order)
    if getattr(scenario, "terrain", None) is None:
        return h
    reach = float(order.clearance_h_m) + float(scenario.vehicle.acceptance_radius_m) + 1.0
    top = (float(scenario.max_ground_near_m(pad.x_m, pad.y_m, reach)) + TERRAIN_BAND_M
           + scenario.terrain_error_m + float(order.clearance_v_m) + 0.1)
    return max(h, top - scenario.pad_z_m(pad))


def leg_endpoints(scenario, *, start_airborne: bool = False):
    """(start, end, pickup pad or None, drop-off pad or None) of the QCP leg: the tops of the
    vertical take-off and landing columns over ground pads (the QCP flies between them, at rest
    at both), the hover point of a winch / drop delivery, or ``start_airborne``: the pickup is
    already a point in the air (the return leg after a hover delivery)."""
    order = scenario.order
    pk = pad_point(order.pickup, scenario=scenario)
    dp = pad_point(order.dropoff, order.delivery, scenario=scenario)
    pickup_pad = None if start_airborne else pk
    start = pk if start_airborne else pk + np.array([0.0, 0.0, column_height_m(scenario, order.pickup)])
    if order.delivery.action in ("winch", "drop"):
        end, drop_pad = dp, None
    else:
        end, drop_pad = dp + np.array([0.0, 0.0, column_height_m(scenario, order.dropoff)]), dp
    return start, end, pickup_pad, drop_pad


def vertical_profile(z0_m: float, z1_m: float, v_mps: float, a_mps2: float, samples: int = 64):
    """Rest-to-rest vertical move z0 -> z1 at speed <= v and acceleration <= a (the trapezoid an
    autopilot flies for NAV_TAKEOFF / NAV_LAND, as the playback does): (duration_s, t (S,),
    v_z (S,)) with v_z sampled at the midpoints of S equal time steps."""
    L = abs(float(z1_m) - float(z0_m))
    if L <= 1e-9:
        return 0.0, np.zeros(0), np.zeros(0)
    vp = min(v_mps, math.sqrt(L * a_mps2))
    t_acc = vp / a_mps2
    T = 2 * t_acc + (L - vp * vp / a_mps2) / vp
    t = (np.arange(samples) + 0.5) * (T / samples)
    vz = np.minimum(vp, np.minimum(a_mps2 * t, a_mps2 * (T - t)))
    vz *= np.sign(z1_m - z0_m)
    return float(T), t, vz


def _column_energy_j(power, z0_m: float, z1_m: float, v_mps: float, a_mps2: float) -> tuple[float, float]:
    """(duration_s, energy_j) of a vertical column flown as vertical_profile; power(vz, z) in W."""
    T, t, vz = vertical_profile(z0_m, z1_m, v_mps, a_mps2, samples=200)
    if T == 0.0:
        return 0.0, 0.0
    z = z0_m + np.cumsum(vz) * (T / len(t)) - 0.5 * vz * (T / len(t))
    return T, float(np.sum(power(vz, z)) * (T / len(t)))


def _column(power, z0_m: float, z1_m: float, v_mps: float, a_mps2: float, vehicle) -> tuple[float, float]:
    """(duration_s, energy_j) of a pad column: a calibrated vehicle's under its climb / descent
    profile by height above the pad (energy.flown.vertical_move, as the playback flies it), else
    the trapezoid of _column_energy_j. The pad is the column's lower end."""
    from ...energy.flown import has_profile, vertical_move
    from ...scenario.flown import flown_behaviour

    fb = flown_behaviour(vehicle)
    if has_profile(fb, z1_m > z0_m):
        return vertical_move(fb, z0_m, z1_m, v_mps, a_mps2, power, surface_m=min(z0_m, z1_m))
    return _column_energy_j(power, z0_m, z1_m, v_mps, a_mps2)


class _memo_solve:
    """A solve that remembers its feasible answers by slot count and segment durations (to 1 ns:
    the same problem up to round-off in how the durations were formed), for the searches of one
    plan() call on one corridor: the minimum-time search ends with a solve at T_min and the
    energy-optimal search starts there. Its ``__qualname__`` is the solver's (min_time_search's
    cache key names the solver by it).

    ``warm`` (for the energy-optimal search, with the screened solver): a problem whose
    proportions were solved before at a mission time within WARM_RATIO of its own takes that
    solution, instead of a coarse solve, as the prediction of its active set (the golden section
    closes in on one time; the neighbour's active set is the better guess there). Only the
    prediction changes: solve_screened verifies every constraint of (35) on its answer, so the
    optimum is the same to solver tolerance."""

    WARM_RATIO = 0.02

    def __init__(self, solve):
        self._solve = solve
        self._memo: dict = {}
        self._by_split: dict = {}
        self.warm = False
        self.ahead = None        # ahead.Ahead: answers solved on the second core
        self.ahead_allowed = True   # (False: the second core plans the return leg)
        self.__qualname__ = getattr(solve, "__qualname__", repr(solve))

    @staticmethod
    def plain_key(problem: CorridorQCP) -> tuple:
        """The key of ``problem`` solved without a prediction (``__call__`` with no neighbour)."""
        return "plain", int(problem.slots), np.asarray(problem.durations_s, float).tobytes()

    @staticmethod
    def near_key(problem: CorridorQCP, profile: Trajectory) -> tuple:
        """The key of ``problem`` solved with the active set of ``profile`` (``near_threshold``)."""
        return "near", int(problem.slots), np.asarray(problem.durations_s, float).tobytes(), id(profile)

    def _solved(self, key, solve_here: Callable[[], Trajectory]) -> Trajectory:
        """The second process's answer for ``key`` (the same bits as solving here), else
        solve_here(); an infeasible answer raises InfeasibleError as the solve here would."""
        if self.ahead is not None:
            found, ans = self.ahead.take(key)
            if found:
                if ans[0] == "infeasible":
                    raise InfeasibleError(ans[1], where=ans[2])
                return ans[1]
        return solve_here()

    def stop_ahead(self) -> dict | None:
        """End the second process (if any); its counts for the report."""
        a, self.ahead = self.ahead, None
        if a is None:
            return None
        a.stop(polite=False)
        return dict(a.stats)

    @staticmethod
    def _key(slots: int, durations_s: np.ndarray) -> tuple:
        return int(slots), np.round(np.asarray(durations_s, float), 9).tobytes()

    @staticmethod
    def _split(slots: int, durations_s: np.ndarray) -> tuple:
        d = np.asarray(durations_s, float)
        return int(slots), np.round(d / d.sum(), 9).tobytes()

    def _remember(self, durations_s: np.ndarray, tr: Trajectory) -> None:
        self._memo.setdefault(self._key(tr.slots, durations_s), tr)
        self._by_split.setdefault(self._split(tr.slots, durations_s), []).append(
            (float(np.sum(durations_s)), tr))

    def seed(self, tr: Trajectory) -> None:
        """Remember a solution found elsewhere (min_time_search's cache) under its durations."""
        self._remember(tr.dt_s.reshape(-1, tr.slots).sum(axis=1), tr)

    def _neighbour(self, problem: CorridorQCP) -> Trajectory | None:
        T = problem.mission_time_s
        near = [(abs(t - T), t, tr) for t, tr in self._by_split.get(self._split(problem.slots, problem.durations_s), ())
                if abs(t - T) <= self.WARM_RATIO * T]
        return min(near, key=lambda x: x[:2])[2] if near else None

    def __call__(self, problem: CorridorQCP) -> Trajectory:
        k = self._key(problem.slots, problem.durations_s)
        if k not in self._memo:
            nb = self._neighbour(problem) if self.warm and self._solve is solve_screened else None
            if nb is None:
                tr = self._solved(self.plain_key(problem), lambda: self._solve(problem))
            else:
                tr = solve_screened(problem, coarse=nb, screen=screen_from_coarse(problem, nb))
            self._remember(problem.durations_s, tr)
        return self._memo[k]

    @property
    def screened(self) -> bool:
        return self._solve is solve_screened

    def near_threshold(self, problem: CorridorQCP, profile: Trajectory) -> Trajectory:
        """The solve of ``problem`` (remembered like __call__'s) with the active set predicted
        from ``profile``, a least-time profile of the same slot count (qcp.min_time_exact with
        profile=True) instead of the coarse grid; screened solver only (see _solve_near_threshold)."""
        k = self._key(problem.slots, problem.durations_s)
        if k not in self._memo:
            self._remember(problem.durations_s, self._solved(self.near_key(problem, profile),
                                                             lambda: _solve_near_threshold(problem, profile)))
        return self._memo[k]


def _solve_near_threshold(problem: CorridorQCP, profile: Trajectory) -> Trajectory:
    """solve_screened for a mission time next to a least time, its active set predicted from
    the least-time profile at the same N (qcp.min_time_exact(profile=True)) instead of from a
    coarse grid: next to the threshold the coarse grid is infeasible, and its detour (the
    coarse infeasibility, the 10-slot bound, the coarse grid's own least time and a stretched
    coarse solve, ~0.03 s at N = 100) predicts the same thing, a profile riding its limits (the
    speed cones kept from 95 % of V_max, as for the stretched coarse solution). Only the
    prediction differs: a relaxation that is infeasible proves the problem infeasible, one that
    verifies is its optimum (qcp.solve_screened). A prediction that does not verify within
    NEAR_THRESHOLD_ROUNDS rounds (or runs into numerical trouble: a relaxation on the edge of
    feasibility) costs no more rounds: the usual screened solve decides."""
    try:
        return solve_screened(problem, coarse=profile, max_rounds=NEAR_THRESHOLD_ROUNDS, direct_fallback=False,
                              screen=screen_from_coarse(problem, profile, speed_ratio=_STRETCH_SPEED_RATIO))
    except Unverified:
        return solve_screened(problem)


#: rounds of a solve predicted from a least-time profile before the usual screened solve decides
NEAR_THRESHOLD_ROUNDS = 1
#: another candidate's least-time profile predicts a verdict only for proportions within this
#: (relative, every segment) of its own: on the bundled corridor the candidates differ by 0.3 %,
#: on synthetic cities by 340-940 % (a profile of another split there predicts little)
NEAR_PROPORTIONS_REL = 0.05


_MIN_TIME_CACHE: dict = {}


def _problem_key(p: CorridorQCP, solve, extra) -> tuple:
    """Everything of a CorridorQCP but its durations (and the solver): the minimum time of a
    corridor does not depend on the mission time asked for."""
    return (p.lo_m.tobytes(), p.hi_m.tobytes(), p.start_m.tobytes(), p.end_m.tobytes(), p.slots,
            p.v_max_mps, p.a_max_mps2, p.horizontal, p.vertical, p.wind_mps.tobytes(), p.climb_mps,
            p.descent_mps, p.a_vertical_mps2, getattr(solve, "__qualname__", repr(solve)), extra)


def min_time_search(base: CorridorQCP, solve, ref_points_m: np.ndarray, t_lb_s: float, slots: int,
                    solver_name: str = "", v_ref_mps: float | None = None, next_probes=None):
    """Cached :func:`_min_time_search` (same problem and solver, same answer; a process keeps 64)."""
    key = _problem_key(base.with_slots(min(int(slots), SEARCH_SLOTS)), solve,
                       (np.asarray(ref_points_m, float).tobytes(), float(t_lb_s), solver_name, v_ref_mps))
    if key not in _MIN_TIME_CACHE:
        if len(_MIN_TIME_CACHE) >= 64:
            _MIN_TIME_CACHE.pop(next(iter(_MIN_TIME_CACHE)))
        _MIN_TIME_CACHE[key] = _min_time_search(base, solve, ref_points_m, t_lb_s, slots, v_ref_mps,
                                                next_probes)
    return _MIN_TIME_CACHE[key]


#: the estimated cost of a solve ahead, in verdicts next to a threshold (one screened round from
#: a least-time profile); a solve without a prediction (a coarse grid first) about twice that
#: (the bundled corridor: 0.03 s and 0.04-0.06 s)
AHEAD_COST = {"near": 1.0, "plain": 2.0}


def _ahead_split(costs: list[float]) -> int:
    """Where the jobs (in the order the search asks for them) are split: this process solves
    those before the index as it asks for them, the second process those from it on, at the same
    time; the index that balances the two (at least one job each)."""
    total = sum(costs)
    best, at, acc = math.inf, 1, 0.0
    for i in range(1, len(costs)):
        acc += costs[i - 1]
        if max(acc, total - acc) < best:
            best, at = max(acc, total - acc), i
    return at


def _min_time_search(base: CorridorQCP, solve, ref_points_m: np.ndarray, t_lb_s: float, slots: int,
                     v_ref_mps: float | None = None, next_probes=None):
    """:func:`_min_time_search_bisect` with every feasibility probe answered by the exact
    threshold of its proportions (qcp.min_time_exact, one cone program per proportion vector;
    feasibility is monotone in T) instead of a QCP solve: the same probes in the same order give
    the same minimum time, from 3-4 cone programs and 1-3 QCP solves instead of ~40 solves (half
    of them infeasible, the slowest kind). A probe within 5e-5 (relative) of a threshold is
    solved (timing.threshold_oracle: the threshold is accurate to a few 1e-6, the solver has its
    own tolerances), so the verdicts are the solver's; should a solve still disagree with them,
    the bisection with solves is run instead."""
    sp_ = base.with_slots(min(int(slots), SEARCH_SLOTS))
    ref = np.asarray(ref_points_m, float)
    stars: dict[bytes, float] = {}
    oracles: dict[bytes, Callable[[float], bool]] = {}
    # the screened solver's verdicts next to a threshold predict their active set from a
    # least-time profile (_solve_near_threshold): the threshold program's own, kept here
    screened = isinstance(solve, _memo_solve) and solve.screened
    profiles: dict[bytes, tuple[np.ndarray, Trajectory]] = {}     # normalised proportions, profile

    def t_star(r: np.ndarray) -> float:
        key = r.tobytes()
        if key not in stars:
            try:
                if screened:
                    stars[key], prof = min_time_exact(sp_, r, refine=False, profile=True)
                    profiles[key] = (r / r.sum(), prof)
                else:
                    stars[key] = min_time_exact(sp_, r, refine=False)
            except InfeasibleError:
                # no threshold (no feasible time at all, or an unbounded / numerically failed
                # cone program, e.g. a leg of zero length): the bisection with solves decides
                raise _NoThreshold from None
        return stars[key]

    def recipe(r: np.ndarray, T: float) -> tuple[CorridorQCP, Trajectory | None]:
        """The problem of mission time T with proportions r, and the least-time profile its
        verdict predicts the active set from: r's threshold's, else the nearest other
        candidate's within NEAR_PROPORTIONS_REL, else None (the usual screened solve)."""
        p = sp_.with_durations(r / r.sum() * T)
        prof = profiles.get(r.tobytes(), (None, None))[1]
        if prof is None:
            # the nearest other candidate's, when its proportions are close to r's
            rn = r / r.sum()
            near = [(float(np.max(np.abs(rn / q - 1.0))), pr) for q, pr in profiles.values()]
            near = [x for x in near if x[0] <= NEAR_PROPORTIONS_REL]
            prof = min(near, key=lambda x: x[0])[1] if near else None
        return p, prof

    def verdict(r: np.ndarray, T: float) -> bool:
        """Is mission time T feasible with proportions r: one solve, next to a threshold (with
        the profile of :func:`recipe`, else the usual screened solve)."""
        p, prof = recipe(r, T)
        try:
            if prof is None:
                solve(p)
            else:
                solve.near_threshold(p, prof)
            return True
        except InfeasibleError:
            return False

    def job(p: CorridorQCP, prof: Trajectory | None):
        """(key, cost, callable) of one solve as the search makes it (``solve``'s own keys)."""
        if prof is None:
            return solve.plain_key(p), AHEAD_COST["plain"], lambda: solve._solve(p)
        return solve.near_key(p, prof), AHEAD_COST["near"], lambda: _solve_near_threshold(p, prof)

    def solve_ahead(t_best: float, r_best: np.ndarray, rest: list[np.ndarray]) -> None:
        """Once the first candidate's minimum is bisected (t_best, proportions r_best): the
        solves the search asks for next whatever they answer, in that order (the later
        candidates' verdicts at the largest probe below t_best, as may_improve asks them; the
        refinement's probes next to r_best's threshold; the solve at the minimum time that
        refinement finds when those probes answer as the threshold says; the energy search's
        first probes from there, ``next_probes``), the later ones given to a second process
        (ahead.py). A prediction that comes out otherwise (a later candidate better, a solver
        verdict against its threshold) only leaves an answer nobody asks for."""
        from . import ahead as _ahead

        ok, why = _ahead.may_fork()
        if not ok:
            log.debug("corridor: the searches in one process (%s)", why)
            return
        jobs = []
        p_last = _largest_probe(t_lb_s, t_best, 1.0)
        for r in rest:
            if p_last is not None and r.tobytes() not in oracles:
                jobs.append(job(*recipe(r, p_last)))
        t_star_best = stars[r_best.tobytes()]
        band: list[float] = []

        def threshold(T: float) -> bool:
            if in_band(T, t_star_best):
                band.append(T)
            return T >= t_star_best

        t_pred = bisect_min_time(threshold, t_lo_s=max(t_lb_s, t_best - 1.0), t_hi_s=t_best, tol_s=MIN_TIME_TOL_S)
        jobs += [job(*recipe(r_best, T)) for T in dict.fromkeys(band)]
        jobs.append(job(sp_.with_durations(r_best / r_best.sum() * t_pred), None))
        if next_probes is not None:
            jobs += [job(p, None) for p in next_probes(t_pred, r_best / r_best.sum())]
        jobs = list({k: (k, c, f) for k, c, f in jobs}.values())     # (a time asked twice: once)
        if len(jobs) < 2:
            return
        at = _ahead_split([c for _, c, _ in jobs])
        solve.ahead = _ahead.Ahead.start([(k, f) for k, _, f in jobs[at:]])
        log.debug("corridor: %d solves ahead (%s), the last %d on a second process%s", len(jobs),
                  ", ".join(k[0] for k, _, _ in jobs), len(jobs) - at, "" if solve.ahead else " (not started)")

    def feasible(r: np.ndarray) -> Callable[[float], bool]:
        """Verdicts for proportions r: the threshold, the solver itself right next to it."""
        key = r.tobytes()
        if key not in oracles:
            oracles[key] = threshold_oracle(t_star(r), lambda T, r=r: verdict(r, T))
        return oracles[key]

    def may_improve(r: np.ndarray, t_best: float) -> bool:
        """False when the bisection below t_best with proportions r certainly ends at t_best (a
        candidate no better than the best): bisect_min_time from (t_lb, t_best) moves below
        t_best only if one of its probes is feasible, and (the verdicts monotone in T) that is so
        iff its largest possible probe, the one after halvings that all came out infeasible, is
        feasible. That one time is decided by the 10-slot bound or by one solve, without r's
        threshold program (the bundled corridor: two of its three candidates). The solve is
        screened: below the 10-slot bound on its threshold it says infeasible without the full
        program (qcp.solve_screened), as the oracle would (outside its band)."""
        p = _largest_probe(t_lb_s, t_best, 1.0)
        if p is None:
            return False
        if r.tobytes() in oracles:
            return oracles[r.tobytes()](p)
        return verdict(r, p)

    try:
        cands = [np.linalg.norm(np.diff(ref, axis=0), axis=1),
                 time_weights(ref, base.v_max_mps, base.climb_mps, base.descent_mps)]
        if v_ref_mps is not None:
            cands.append(time_weights(ref, v_ref_mps, base.climb_mps, base.descent_mps))
        best = None
        hi = max(2.0 * t_lb_s, t_lb_s + 10.0)
        for ci, w in enumerate(cands):
            ratios = allocation_from_lengths(w, 1.0)
            if best is not None and not may_improve(ratios, best[0]):
                continue
            ok = feasible(ratios)
            hi = max(2.0 * t_lb_s, t_lb_s + 10.0) if best is None else best[0]
            found = False
            for _ in range(12):
                if ok(hi):
                    found = True
                    break
                if best is not None:
                    break          # not better than the best candidate
                hi *= 2.0
            if not found:
                continue
            t = bisect_min_time(ok, t_lo_s=t_lb_s, t_hi_s=hi, tol_s=1.0)
            if best is None and screened and solve.ahead is None and solve.ahead_allowed:
                solve_ahead(t, ratios, [allocation_from_lengths(w_, 1.0) for w_ in cands[ci + 1:]])
            if best is None or t < best[0]:
                best = (t, ratios)
        if best is None:
            raise InfeasibleError(f"no feasible mission time was found up to {hi:.0f} s for this corridor")
        t_min, ratios = best
        t_min = bisect_min_time(feasible(ratios), t_lo_s=max(t_lb_s, t_min - 1.0), t_hi_s=t_min,
                                tol_s=MIN_TIME_TOL_S)
        tr = solve(sp_.with_durations(ratios / ratios.sum() * t_min))
        r2 = allocation_from_lengths(time_weights(tr.junctions_m(), base.v_max_mps, base.climb_mps,
                                                  base.descent_mps), 1.0)
        # no mission time up to t_min is feasible with r2 when it is below the coarse bound on
        # r2's threshold: the oracle would say so at t_min without a solve (bisect_min_time
        # raises, r2 is dropped), so its cone program is not needed
        if not _below_coarse_bound(sp_, r2, t_min):
            try:
                t2 = bisect_min_time(feasible(r2), t_lo_s=t_lb_s, t_hi_s=t_min, tol_s=MIN_TIME_TOL_S)
                if t2 < t_min - 1e-9:
                    tr2 = solve(sp_.with_durations(r2 / r2.sum() * t2))
                    t_min, tr, ratios = t2, tr2, r2
            except InfeasibleError:
                if feasible(r2)(t_min):
                    raise       # the verdicts said feasible, the solver did not
    except _NoThreshold:
        return _min_time_search_bisect(base, solve, ref_points_m, t_lb_s, slots, v_ref_mps)
    except InfeasibleError:
        if best is None:
            raise
        log.info("corridor: a solve disagreed with the exact minimum time; bisecting with solves")
        return _min_time_search_bisect(base, solve, ref_points_m, t_lb_s, slots, v_ref_mps)
    return float(t_min), tr, ratios / ratios.sum()


def _largest_probe(t_lo_s: float, t_hi_s: float, tol_s: float, max_solves: int = 40) -> float | None:
    """The last probe of timing.bisect_min_time(t_lo_s, t_hi_s, tol_s) when every probe is
    infeasible: the largest time below t_hi_s it can ask about (None: it asks none)."""
    lo, hi, n, last = t_lo_s, t_hi_s, 1, None
    while hi - lo > tol_s and n < max_solves:
        last = 0.5 * (lo + hi)
        n += 1
        lo = last
    return last


def _below_coarse_bound(sp_: CorridorQCP, ratios: np.ndarray, t_s: float, coarse_slots: int = 10,
                        margin: float = 1e-3) -> bool:
    """True when mission time t_s is certainly infeasible with proportions ``ratios`` at
    sp_.slots: below the lower bound on that threshold from a ``coarse_slots`` grid
    (qcp.min_time_exact with finer = sp_.slots / coarse_slots, one cone program of a tenth of the
    size) by ``margin`` (relative; the bound and the threshold are each accurate to a few 1e-6,
    the threshold oracle asks the solver within 5e-5 of the threshold). False when it cannot
    tell (no such grid, or no bound)."""
    n = sp_.slots
    if n % coarse_slots or n <= coarse_slots:
        return False
    try:
        lb = min_time_exact(sp_.with_slots(coarse_slots), ratios, finer=n // coarse_slots)
    except InfeasibleError:
        return False
    return t_s < lb * (1.0 - margin)


class _NoThreshold(Exception):
    """qcp.min_time_exact gave no threshold for some proportions (_min_time_search falls back)."""


def _min_time_search_bisect(base: CorridorQCP, solve, ref_points_m: np.ndarray, t_lb_s: float, slots: int,
                            v_ref_mps: float | None = None):
    """Algorithm 2 made independent of the requested mission time (so the same input gives the
    same figure). Candidate proportions from the corridor's reference points (start, overlap
    centres, end): the paper's distances and timing.time_weights at V_max and at v_ref (the
    cruise speed); each is bisected to 1 s from a bracket found by doubling up from the kinematic lower
    bound, the best is refined to MIN_TIME_TOL_S, then once more with the Algorithm 1 proportions
    (time_weights at V_max) of its solution; the smallest is kept. Returns (T_min, trajectory,
    proportions)."""
    sp_ = base.with_slots(min(int(slots), SEARCH_SLOTS))
    ref = np.asarray(ref_points_m, float)
    cands = [np.linalg.norm(np.diff(ref, axis=0), axis=1),
             time_weights(ref, base.v_max_mps, base.climb_mps, base.descent_mps)]
    if v_ref_mps is not None:
        cands.append(time_weights(ref, v_ref_mps, base.climb_mps, base.descent_mps))
    best = None
    for w in cands:
        ratios = allocation_from_lengths(w, 1.0)
        hi = max(2.0 * t_lb_s, t_lb_s + 10.0) if best is None else best[0]
        found = False
        for _ in range(12):
            try:
                solve(sp_.with_durations(ratios * hi))
                found = True
                break
            except InfeasibleError:
                if best is not None:
                    break          # not better than the best candidate
                hi *= 2.0
        if not found:
            continue
        t, tr = min_feasible_time(sp_, solve, ratios, t_lo_s=t_lb_s, t_hi_s=hi, tol_s=1.0)
        if best is None or t < best[0]:
            best = (t, tr, ratios)
    if best is None:
        raise InfeasibleError(f"no feasible mission time was found up to {hi:.0f} s for this corridor")
    t_min, tr, ratios = best
    t_min, tr = min_feasible_time(sp_, solve, ratios, t_lo_s=max(t_lb_s, t_min - 1.0), t_hi_s=t_min,
                                  tol_s=MIN_TIME_TOL_S)
    r2 = allocation_from_lengths(time_weights(tr.junctions_m(), base.v_max_mps, base.climb_mps,
                                              base.descent_mps), 1.0)
    try:
        t2, tr2 = min_feasible_time(sp_, solve, r2, t_lo_s=t_lb_s, t_hi_s=t_min, tol_s=MIN_TIME_TOL_S)
        if t2 < t_min - 1e-9:
            t_min, tr, ratios = t2, tr2, r2
    except InfeasibleError:
        pass
    return float(t_min), tr, ratios / ratios.sum()


def plan(scenario, *, slots: int = 100, mission_time_s: float | None = None,
         solver: str = "clarabel", resolution_m: float | None = None, reallocate: bool = True,
         sca: bool | None = None, window_s: tuple[float, float] | None = None, search: bool = True,
         corridor: Corridor | None = None, progress: Callable[[str], None] | None = None,
         fill_time: str = "pad", accel_fraction: float = ACCEL_FRACTION,
         _start_airborne: bool = False) -> Route:
    """Plan the delivery leg of ``scenario`` with the corridor method (Wu et al. 2025, 2.2-3).

    slots: N per segment; mission_time_s: T_t (default: the order's); solver: "clarabel"
    (direct assembly, screened multi-resolution solve), "clarabel-direct" (direct assembly of
    the full problem), "cvxpy" (reference), "ecos", "scs", or "osqp"/"piqp" (polyhedral inner
    approximation of the cones); resolution_m: voxel size (default from the domain size);
    reallocate: Algorithm 1; sca: successive convex approximation on the physical model
    (default: on when the vehicle's model is physical); window_s: (lo, hi) for the
    energy-optimal time (default [T_min, T_t]); search: run Algorithm 2 and the energy-optimal
    search (at N = 100); corridor: a prebuilt Corridor for this scenario (skips A* and blocks);
    progress: called with a one-line message after each stage (corridor, QCP, searches, SCA),
    for a CLI progress display (the stages are also logged at INFO); fill_time: what to do with
    a mission time longer than the energy-optimal one (docs/corridor.md): "pad" (default: fly
    the energy-optimal profile after waiting on the pickup pad, motors stopped), "hover" (fly it,
    then hover at the end point), "early" (fly it and arrive early), "paper" (Wu et al.'s
    fixed-time QCP over the whole mission time).
    InfeasibleError when T_t is below the minimum feasible time (the message names it).
    """
    t_start = time.perf_counter()
    order = scenario.order
    veh = scenario.vehicle
    if isinstance(slots, bool) or not isinstance(slots, (int, np.integer)) or slots < 2:
        raise InputError(f"slots must be an integer >= 2, got {slots!r}", where="--slots")
    if fill_time not in FILL_MODES:
        raise InputError(f"unknown fill-time mode {fill_time!r}; choose one of {', '.join(FILL_MODES)}",
                         where="--fill-time")
    T = mission_time_s if mission_time_s is not None else order.mission_time_s
    if T is None:
        raise InputError("the corridor planner needs a mission time: set mission_time_s in the order "
                         "or pass --mission-time", where=f"order {order.id}")
    T = float(T)
    if not (math.isfinite(T) and T > 0):
        raise InputError(f"mission time must be > 0 s, got {T}", where="--mission-time")
    if window_s is not None:
        try:
            lo_, hi_ = (float(x) for x in window_s)
        except (TypeError, ValueError):
            raise InputError(f"window_s must be (lo, hi) in seconds, got {window_s!r}") from None
        if not (0 <= lo_ < hi_):
            raise InputError(f"window_s must satisfy 0 <= lo < hi, got {window_s!r}")
        window_s = (lo_, hi_)
    solve = make_solver(solver)
    polyhedral = solver.lower() in ("osqp", "piqp")
    # the searches (Algorithm 2 bisection, energy-optimal time) take ~20 solves: with the slow
    # polyhedral QP path they use the conic solver, reported in extras["search_solver"]
    search_solve = _memo_solve(solve_screened if polyhedral else solve)
    v_max, a_max = float(veh.max_speed_mps), float(veh.max_accel_mps2)
    if not (v_max > 0 and a_max > 0):
        raise InputError("vehicle max_speed_mps and max_accel_mps2 must be > 0", where=f"vehicle {veh.name}")
    v_up, v_down, a_z = float(veh.climb_speed_mps), float(veh.descent_speed_mps), float(veh.vertical_accel_mps2)
    if not (0 < accel_fraction <= 1):
        raise InputError(f"accel_fraction must be in (0, 1], got {accel_fraction}")
    a_max = a_max * float(accel_fraction)
    a_z_col = a_z      # the columns are flown straight up and down, at the full vertical limit
    a_z = min(a_z, a_max)

    start, end, pickup_pad, drop_pad = leg_endpoints(scenario, start_airborne=_start_airborne)
    for name, pad in (("start", pickup_pad), ("end", drop_pad)):
        if pad is not None:
            check_pad_free(airspace_from_scenario(scenario, terrain=False), pad, name)
    floor = float(min(takeoff_height_m(order), start[2], end[2]))
    # the autopilot cuts every corner by up to its acceptance radius (mission.flown): the blocks
    # keep that much more than the clearance, so the flown path keeps the clearance itself
    margin = float(veh.acceptance_radius_m)
    airspace = airspace_from_scenario(scenario, extra_clearance_h_m=margin, floor_m=floor)
    if airspace.blocking(start, start) or airspace.blocking(end, end):
        # a column top inside the widened clearance: plan at the order's clearance (the mission
        # builder then checks the flown corners against it and may refuse)
        log.warning("corridor: a pad column lies within the clearance plus the %.1f m acceptance "
                    "radius of a building; planning without the corner margin", margin)
        margin = 0.0
        airspace = airspace_from_scenario(scenario, floor_m=floor)
    res = float(resolution_m) if resolution_m is not None else default_resolution_m(airspace)
    t0 = time.perf_counter()
    if corridor is None:
        corridor = build_leg_corridor(airspace, start, end, res)
    else:
        res = corridor.resolution_m
        if not (np.allclose(corridor.start_m, start) and np.allclose(corridor.end_m, end)):
            raise InputError("the prebuilt corridor does not join this scenario's leg end points "
                             "(build it with leg_endpoints())", where="corridor")
    t_geom = time.perf_counter() - t0
    say = progress or (lambda msg: None)
    log.info("corridor: %d flight blocks from a %d-cell A* path (%.2f s)", len(corridor.boxes),
             len(corridor.astar_path_m), t_geom)
    say(f"corridor: {len(corridor.boxes)} flight blocks ({t_geom:.1f} s)")

    model = veh.energy(order.payload_kg)
    alt = float(scenario.frame.ground_elevation_m + 0.5 * (start[2] + end[2]))
    h, v, physical = power_fits(model, v_max, alt)
    if sca is None:
        sca = physical is not None
    if sca and physical is None:
        raise InputError(f"--sca needs a physical energy model; {veh.energy_model!r} is already the "
                         "convex fit", where="--sca")
    # the return leg (return_to_launch) starts at this leg's end point, known now: it is
    # planned on a second core while this process plans this leg (ahead.py, _return_ahead)
    ret_options = dict(slots=int(slots), mission_time_s=T, solver=solver, resolution_m=res, reallocate=reallocate,
                       sca=sca, search=search, fill_time="paper" if fill_time == "paper" else "early")
    ret_ahead = _return_ahead(scenario, end if drop_pad is None else drop_pad, ret_options) \
        if order.return_to_launch else None
    search_solve.ahead_allowed = ret_ahead is None
    try:
        gm = float(scenario.frame.ground_elevation_m)

        # the vertical columns, flown before and after the QCP leg
        if physical is not None:
            col_power = lambda vz, z: np.asarray(physical.power_w(0.0 * vz, vz, gm + z), float)  # noqa: E731
        else:
            col_power = lambda vz, z: h(0.0 * vz) + v(vz)  # noqa: E731
        t_up, e_up = (0.0, 0.0) if pickup_pad is None else _column(col_power, pickup_pad[2], start[2], v_up, a_z_col, veh)
        t_dn, e_dn = (0.0, 0.0) if drop_pad is None else _column(col_power, end[2], drop_pad[2], v_down, a_z_col, veh)
        T_leg = T - t_up - t_dn
        if T_leg <= 0:
            raise InfeasibleError(f"mission time {T:.1f} s does not even cover the vertical take-off and "
                                  f"landing ({t_up + t_dn:.1f} s)")

        boxes = corridor.boxes
        M = len(boxes)
        wind = order.wind
        calm = wind is None or wind.is_calm
        # the QCP takes one wind vector per leg, at the leg's mean pad height (SCA and the reported
        # physical energy use the wind at each slot's height)
        wind_vec = np.zeros(2) if calm else np.asarray(wind.vector_mps(0.5 * (start[2] + end[2])), float)
        base = CorridorQCP(np.array([b.lo for b in boxes]), np.array([b.hi for b in boxes]),
                           np.full(M, T_leg / M), int(slots), start, end, v_max, a_max, h, v, wind_vec,
                           climb_mps=v_up, descent_mps=v_down, a_vertical_mps2=a_z)
        # the splits weigh each segment by the time its climb, descent and horizontal run need
        # (timing.time_weights; the paper's distance split when the vertical limits are V_max)
        v_ref = min(float(veh.cruise_speed_mps), v_max)
        geo_len = time_weights(corridor.reference_points_m(), v_ref, v_up, v_down)
        weigh = lambda P: time_weights(P, v_ref, v_up, v_down)  # noqa: E731
        dz = float(end[2] - start[2])
        t_lb = max(kinematic_lower_bound_s(float(np.linalg.norm(end - start)), v_max, a_max),
                   kinematic_lower_bound_s(abs(dz), v_up if dz > 0 else v_down, a_z))
        score = None
        if physical is not None:
            from .sca import true_energy_j

            score = lambda tr: true_energy_j(physical, tr, gm, wind)   # noqa: E731
        extras: dict = {}
        t_cols = t_up + t_dn

        # Algorithm 2 (minimum time) and the energy-optimal time: before the plan, independent of the
        # requested time, so the same input always gives the same figures
        t_min = t_opt = None
        t0 = time.perf_counter()
        # always searched (a few dozen solves at N <= 100): plan() accepts exactly the mission times
        # from this minimum up, so the figure it names is the one it works by
        sp_ = base.with_slots(min(int(slots), SEARCH_SLOTS))

        def search_window(t_min_s: float) -> tuple[float, float]:
            """The energy-optimal time's window of QCP leg times from a minimum time."""
            lo_w, hi_w = (t_min_s, max(T_leg, t_min_s)) if window_s is None else (window_s[0] - t_cols,
                                                                                  window_s[1] - t_cols)
            w_lo = max(t_min_s, lo_w)
            return w_lo, max(hi_w, w_lo + 1e-6)

        def next_probes(t_min_s: float, r: np.ndarray) -> list[CorridorQCP]:
            """The problems the energy search solves first when the minimum time is t_min_s with
            proportions r (min_time_search solves them ahead, on a second core)."""
            if not search:
                return []
            rr = np.asarray(r, float) / np.sum(r)            # (as energy_optimal_time normalises)
            return [sp_.with_durations(rr * q) for q in first_probes(*search_window(t_min_s), slopes=score is None)]

        try:
            t_min, tr_min, ratios = min_time_search(base, search_solve, corridor.reference_points_m(), t_lb, int(slots),
                                                    "clarabel" if polyhedral else solver.lower(), v_ref, next_probes)
            search_solve.seed(tr_min)      # the energy search starts at t_min: the same problem
            search_solve.warm = True
            extras.update({"min_feasible_time_s": t_min + t_cols,
                           "energy_at_min_time_j": (tr_min.energy_j if score is None else score(tr_min)) + e_up + e_dn})
            if T_leg < t_min - 1e-9:
                raise InfeasibleError(
                    f"mission time {T:.1f} s is below the minimum feasible time {t_min + t_cols:.1f} s "
                    f"for this corridor (Algorithm 2, N = {min(int(slots), SEARCH_SLOTS)}, vertical "
                    f"take-off and landing included); allow at least "
                    f"{math.ceil((t_min + t_cols) * 10) / 10:.1f} s")
            if search:
                w_lo, w_hi = search_window(t_min)
                t_opt, tr_opt, curve = energy_optimal_time(sp_, search_solve, ratios, t_lo_s=w_lo, t_hi_s=w_hi,
                                                           score=score,
                                                           slope=lambda tr: tr.stats.get("energy_slope_j_per_s"))
        finally:
            ahead_stats = search_solve.stop_ahead()
        if ahead_stats is not None:
            log.debug("corridor: %d of %d solves ahead taken from the second process (%d solved here, %.3f s waited)",
                      ahead_stats["taken"], ahead_stats["jobs"], ahead_stats["solved_here"], ahead_stats["waited_s"])
        extras["_search_processes"] = {"processes": 1} if ahead_stats is None else {"processes": 2, **ahead_stats}
        if search:
            extras.update({
                "energy_optimal_time_s": t_opt + t_cols,
                "energy_optimal_j": (tr_opt.energy_j if score is None else score(tr_opt)) + e_up + e_dn,
                "energy_search_model": "fitted QCP" if score is None else
                "physical model on the fitted solutions (no SCA inside the search)",
                "time_window_s": [w_lo + t_cols, w_hi + t_cols],
                "energy_vs_time": [[float(a) + t_cols, float(b) + e_up + e_dn] for a, b in curve],
                "search_slots": sp_.slots,
                "search_solver": "clarabel (screened)" if polyhedral else solver,
                "search_s": time.perf_counter() - t0,
            })
            say(f"corridor: minimum time {t_min + t_cols:.1f} s, energy-optimal time {t_opt + t_cols:.1f} s "
                f"({time.perf_counter() - t0:.1f} s)")

        # the time the QCP flies: the whole mission time (paper), or the energy-optimal one when the
        # mission time is longer (the rest is waited on the pad, hovered, or not used)
        fill_s = 0.0
        T_fly = T_leg
        if fill_time != "paper" and t_opt is not None and T_leg > t_opt + 0.5:
            T_fly = float(t_opt)
            fill_s = T_leg - T_fly
        prob = base.with_durations(np.full(M, T_fly / M))
        t0 = time.perf_counter()
        try:
            if reallocate:
                ra = _timing.reallocate(prob, solve, geo_len, weigh)
                traj, durations, first = ra.final, ra.durations_s, ra.first
                fallback = ra.fallback
            else:
                traj = solve(prob)
                durations, first, fallback = prob.durations_s, None, False
        except InfeasibleError:
            if ratios is None:
                ratios = allocation_from_lengths(geo_len, 1.0)
            try:
                traj = solve(prob.with_durations(ratios * T_fly))
                durations, first, fallback = ratios * T_fly, None, True
            except InfeasibleError:
                raise InfeasibleError(
                    f"mission time {T:.1f} s is below the minimum feasible time {t_min + t_cols:.1f} s "
                    f"for this corridor (Algorithm 2, N = {min(int(slots), SEARCH_SLOTS)}, vertical take-off "
                    f"and landing included); allow at least {math.ceil((t_min + t_cols) * 10) / 10:.1f} s") from None
        if polyhedral:
            try:
                conic = solve_screened(prob.with_durations(durations))
                traj.stats["conic_energy_j"] = conic.energy_j
                traj.stats["energy_difference_rel"] = (traj.energy_j - conic.energy_j) / conic.energy_j
            except InfeasibleError:
                traj.stats["conic_energy_j"] = None
        t_qcp = time.perf_counter() - t0
        log.info("corridor: QCP (35) M=%d N=%d solved in %.2f s: %.2f kJ", M, int(slots), t_qcp,
                 traj.energy_j / 1000.0)
        say(f"corridor: QCP M={M} N={int(slots)} solved ({t_qcp:.1f} s): {traj.energy_j / 1000.0:.2f} kJ")

        E = float(traj.energy_j)
        length = float(np.sum(np.linalg.norm(np.diff(traj.points_m, axis=0), axis=1)))
        lb, v_star = lower_bound_j(length, float(end[2] - start[2]), h, v, v_max)
        baseline = constant_speed_energy_j(corridor.astar_path_m, T_fly, h, v, wind_vec)
        extras.update({
            "mission_time_s": T,
            "flight_time_s": T_fly + t_cols,
            "leg_time_s": T_fly,
            "slots": int(slots),
            "segments": M,
            "segment_times_s": [float(x) for x in durations],
            "first_solve_energy_j": None if first is None else float(first.energy_j),
            "equal_split_infeasible": bool(fallback),
            "energy_recomputed_j": energy_j(traj, h, v, wind_vec),
            "wind_mps": wind_vec.tolist(),
            "lower_bound_j": lb,
            "lower_bound_speed_mps": v_star,
            "gap_to_lower_bound": (E - lb) / lb if lb > 0 else None,
            "constant_speed_baseline_j": baseline,
            "trajectory_length_m": length,
            "astar_length_m": float(np.sum(np.linalg.norm(np.diff(corridor.astar_path_m, axis=0), axis=1))),
            "boxes": [b.to_list() for b in boxes],
            "astar_path_m": corridor.astar_path_m.tolist(),
            "corridor": corridor.info,
            "corner_margin_m": margin,
            "resolution_m": res,
            "power_fit": {"horizontal": [h.c0, h.c1, h.c2], "vertical": [v.c0, v.c1, v.c2]},
            "solver": dict(traj.stats),
            "_corridor": corridor,
        })
        if sca:
            from .sca import sca_solve

            t0 = time.perf_counter()
            res_sca = sca_solve(prob.with_durations(durations), physical, traj, ground_m=gm, wind=wind)
            traj = res_sca.trajectory
            extras["sca"] = {**res_sca.report(), "wall_s": time.perf_counter() - t0}
            say(f"corridor: SCA {res_sca.iterations} subproblems, physical energy "
                f"{res_sca.energy_j / 1000.0:.2f} kJ ({time.perf_counter() - t0:.1f} s)")
            if not res_sca.converged:
                msg = (f"SCA did not converge in {res_sca.iterations} subproblems (last relative step "
                       f"above {res_sca.tol:g}); the trajectory is feasible but its energy "
                       f"{res_sca.energy_j / 1000.0:.2f} kJ may be above the optimum")
                log.warning("corridor: %s", msg)
                extras.setdefault("warnings", []).append(msg)
            extras["fitted_qcp_energy_j"] = E
            E = res_sca.energy_j
        if physical is not None:
            from .sca import slot_altitudes_m, slot_wind_mps, true_power_w

            p_slot = true_power_w(physical, traj.velocity_mps, slot_altitudes_m(traj.points_m, gm),
                                  slot_wind_mps(wind, traj.points_m))
            extras["energy_model"] = getattr(physical, "name", "physical")
            extras["physical_energy_j"] = float(np.sum(p_slot * traj.dt_s))
            # the energy reported is always the vehicle's model (without SCA: of the fitted solution)
            extras.setdefault("fitted_qcp_energy_j", E)
            E = extras["physical_energy_j"]
        else:
            p_slot = slot_power_w(traj.velocity_mps, h, v, wind_vec)
        extras["_slot_power_w"] = p_slot
        extras["_trajectory"] = traj
        extras["qcp_energy_j"] = E
        extras["peak_speed_mps"] = float(np.max(np.linalg.norm(traj.velocity_mps, axis=1)))
        extras["peak_accel_mps2"] = float(np.max(traj.accel_mps2()))
        extras["peak_climb_mps"] = float(max(0.0, np.max(traj.velocity_mps[:, 2])))
        extras["peak_descent_mps"] = float(max(0.0, -np.min(traj.velocity_mps[:, 2])))
        duz = np.diff(np.concatenate([[0.0], traj.velocity_mps[:, 2]])) / traj.dt_s
        extras["peak_vertical_accel_mps2"] = float(np.max(np.abs(duz)))

        # the QCP's last slot is at rest (v_{M,N} = 0, eq. (26)): the vehicle hovers at the end
        # point for dt_K before the landing or the delivery starts. No mission item flies that pause
        # (an autopilot starts NAV_LAND / the hover item on arrival, and ArduPilot's hold is in whole
        # seconds), so the planner prices what will be flown: without it, in energy and in time. In
        # --fill-time pad / hover the pause goes to the wait / the hover, so the arrival stays at the
        # mission time; otherwise the vehicle arrives that much earlier (a deadline still met).
        qp, qt, qs = traj.points_m, traj.time_s, traj.point_speed_mps()
        rest_s = rest_j = 0.0
        brake_s = brake_j = 0.0
        if len(qp) > 2 and float(np.linalg.norm(traj.velocity_mps[-1])) < 1e-6:
            rest_s = float(traj.dt_s[-1])
            # but the slot model stops instantly from the last moving slot's velocity u_{K-2}:
            # braking at the vehicle's acceleration limit onto the end point takes u / (2 a) longer
            # than flying that distance at u. That part of the pause is flown (the playback brakes
            # so; 20-building seed 3: 0.4 s): priced at the slot's power at rest, before the
            # landing column (without one, the delivery after the arrival starts at rest anyway).
            a_brake = float(scenario.vehicle.max_accel_mps2) if drop_pad is not None else 0.0
            u_last = float(np.linalg.norm(traj.velocity_mps[-2]))
            brake_s = min(rest_s, u_last / (2.0 * a_brake)) if a_brake > 0 else 0.0
            brake_j = float(p_slot[-1]) * brake_s
            rest_s -= brake_s
            rest_j = float(p_slot[-1]) * rest_s
            qp, qt, qs = qp[:-1].copy(), qt[:-1], qs[:-1].copy()
            qp[-1] = traj.points_m[-1]
            E -= rest_j
            T_fly -= rest_s
        extras["final_rest_slot"] = {"time_s": rest_s, "energy_j": rest_j, "flown": False,
                                     "brake_s": brake_s, "brake_energy_j": brake_j}
        # the route: [pad wait] take-off column, the QCP points, [hover], landing column
        pts = [qp]
        tt = [qt]
        spd = [qs]
        roles = ["cruise"] * len(qp)
        roles[0] = "pickup" if pickup_pad is None else "climb"
        roles[-1] = "dropoff" if drop_pad is None else "descend"
        offset = 0.0
        if fill_s > 0 and fill_time in ("pad", "hover"):
            fill_s += rest_s
        wait_s = fill_s if fill_time == "pad" else 0.0
        hover_s = fill_s if fill_time == "hover" else 0.0
        if pickup_pad is not None:
            head_p = [pickup_pad[None, :]]
            head_t = [np.zeros(1)]
            head_r = ["pickup"]
            if wait_s > 0:
                head_p.append(pickup_pad[None, :])
                head_t.append(np.array([wait_s]))
                head_r.append("pickup")
            offset = wait_s + t_up
            pts.insert(0, np.vstack(head_p))
            tt[0] = tt[0] + offset
            tt.insert(0, np.concatenate(head_t))
            spd.insert(0, np.zeros(len(head_r)))
            roles = head_r + roles
        elif fill_time == "pad" and fill_s > 0:
            # an airborne start (the return leg after a hover delivery) has no pad to wait on
            wait_s, hover_s = 0.0, 0.0
        e_hover = 0.0
        t_end = offset + T_fly
        if hover_s > 0:
            if physical is not None:
                e_hover = float(physical.power_w(0.0, 0.0, gm + end[2])) * hover_s
            else:
                e_hover = float(h(0.0) + v(0.0)) * hover_s
            pts.append(end[None, :])
            tt.append(np.array([t_end + hover_s]))
            spd.append(np.zeros(1))
            roles.append(roles[-1])
            roles[-2] = "cruise" if roles[-2] in ("dropoff", "descend") else roles[-2]
            t_end += hover_s
        if drop_pad is not None:
            pts.append(drop_pad[None, :])
            tt.append(np.array([t_end + t_dn]))
            spd.append(np.zeros(1))
            roles.append("dropoff")
            t_end += t_dn
        E_total = float(E + e_up + e_dn + e_hover)
        extras.update({
            "energy_kj": E_total / 1000.0,
            "fill_time": {"mode": fill_time, "mission_time_s": T, "flight_time_s": T_fly + t_cols,
                          "fill_s": fill_s, "pad_wait_s": wait_s, "pad_wait_energy_j": 0.0,
                          "hover_s": hover_s, "hover_energy_j": e_hover,
                          "arrival_s": float(t_end),
                          "applied": t_opt is not None},
            "takeoff": {"height_m": float(start[2] - pickup_pad[2]) if pickup_pad is not None else 0.0,
                        "time_s": t_up, "energy_j": e_up},
            "landing": {"height_m": float(end[2] - drop_pad[2]) if drop_pad is not None else 0.0,
                        "time_s": t_dn, "energy_j": e_dn},
            "timing_s": {"corridor": t_geom, "qcp": t_qcp, "total": time.perf_counter() - t_start},
        })
        route = Route(planner="corridor", points_m=np.vstack(pts), time_s=np.concatenate(tt),
                      speed_mps=np.concatenate(spd), roles=tuple(roles), energy_j=E_total,
                      flight_height_m=None, table=_segment_table(traj, corridor, p_slot), extras=extras)
        if order.return_to_launch:
            say("corridor: planning the return leg")
            route = _with_return_leg(scenario, route, ahead=ret_ahead, progress=progress, **ret_options)
        return route
    finally:
        if ret_ahead is not None:
            ret_ahead.stop(polite=False)


def _plan_return_leg(scenario, end_m: np.ndarray, options: dict, progress=None) -> Route:
    """The return leg of ``scenario`` from the delivery leg's end point ``end_m`` (plan's
    options but the progress display)."""
    from ...scenario.model import Delivery, Pad

    o = scenario.order
    back = scenario.with_order(pickup=Pad(float(end_m[0]), float(end_m[1]), float(end_m[2])),
                               dropoff=o.pickup, payload_kg=0.0, return_to_launch=False,
                               delivery=Delivery(action="land", hover_s=0.0))
    return plan(back, _start_airborne=o.delivery.action in ("winch", "drop"), progress=progress, **options)


def _return_ahead(scenario, end_m: np.ndarray, options: dict):
    """The return leg planned in a second, forked process (ahead.py, same rules) from ``end_m``,
    the delivery leg's end point as leg_endpoints gives it, while this process plans the
    delivery leg; None (planned here afterwards) where ahead.may_fork says no. The answer is
    (route, its progress lines, its log records): the same plan call on the same data, so the
    same route bit for bit (tests/corridor/test_ahead.py); _with_return_leg takes it only when
    the delivery leg's route really ends at ``end_m``."""
    from . import ahead as _ahead

    ok, why = _ahead.may_fork()
    if not ok:
        log.debug("corridor: the return leg after the delivery leg (%s)", why)
        return None
    end_m = np.array(end_m, float)

    def job():
        records: list = []
        lines: list[str] = []

        class _Keep(logging.Handler):
            def emit(self, record):
                record.msg, record.args = record.getMessage(), None
                record.exc_info = record.exc_text = None
                records.append(record)

        logging.disable(logging.NOTSET)
        root = logging.getLogger()
        root.handlers = [_Keep(level=logging.NOTSET)]   # (a forked process: its own loggers)
        return _plan_return_leg(scenario, end_m, options, progress=lines.append), lines, records

    return _ahead.Ahead.start([(("return", end_m.tobytes()), job)])


def _with_return_leg(scenario, out: Route, *, ahead=None, progress=None, **options) -> Route:
    """Append the return leg (return_to_launch): a second corridor and QCP from the drop-off
    point back to the pickup pad, empty (payload 0), with the same mission time, after the
    delivery hover of delivery.hover_s at the drop-off point. Its energy is added, and so is the
    hover energy at the drop-off (the model's power at rest, with the payload) for a hover
    delivery; after landing the vehicle waits on the pad with its motors stopped. ``ahead``:
    the return leg planned in a second process (_return_ahead), taken if it starts where this
    route ends (its progress lines and log records replayed here), else planned here."""
    o = scenario.order
    end = out.points_m[-1]
    found, ans = (False, None) if ahead is None else ahead.take(("return", np.asarray(end, float).tobytes()))
    taken = found and ans[0] == "ok"
    if taken:
        ret, lines, records = ans[1]
        for rec in records:
            lg = logging.getLogger(rec.name)
            if lg.isEnabledFor(rec.levelno):
                lg.handle(rec)
        for line in lines:
            if progress is not None:
                progress(line)
    else:
        ret = _plan_return_leg(scenario, end, options, progress=progress)
    hover_s = float(o.delivery.hover_s)
    model = scenario.vehicle.energy(o.payload_kg)
    alt = float(scenario.frame.ground_elevation_m + end[2])
    hover_j = sum(float((model if loaded else model.with_payload(0.0)).power_w(0.0, 0.0, alt)) * dt
                  for dt, loaded in o.delivery.hover_phases())   # as flown: winch half loaded
    t0 = out.time_s[-1] + hover_s
    pts = np.vstack([out.points_m, ret.points_m])
    t = np.concatenate([out.time_s, t0 + ret.time_s])
    spd = np.concatenate([out.speed_mps, ret.speed_mps])
    roles = out.roles + ("cruise",) + tuple(ret.roles[1:-1]) + ("home",)
    table = out.table + tuple(dict(r, leg="return") for r in ret.table)
    extras = dict(out.extras)
    extras["return_leg"] = {k: v for k, v in ret.extras.items()
                            if k in ("energy_kj", "segment_times_s", "segments", "boxes", "astar_path_m",
                                     "min_feasible_time_s", "peak_speed_mps", "peak_accel_mps2",
                                     "lower_bound_j", "solver", "sca")}
    extras["return_leg"]["energy_j"] = ret.energy_j
    extras["delivery_hover_s"] = hover_s
    extras["delivery_hover_j"] = hover_j
    extras["delivery_leg_energy_j"] = out.energy_j
    extras["_return_trajectory"] = ret.extras.get("_trajectory")
    extras["_return_slot_power_w"] = ret.extras.get("_slot_power_w")  # plan.png draws both legs
    extras["_return_leg_processes"] = 2 if taken else 1     # (planned on the second core, or here)
    return Route(planner="corridor", points_m=pts, time_s=t, speed_mps=spd, roles=roles,
                 energy_j=float(out.energy_j + hover_j + ret.energy_j), flight_height_m=None,
                 table=table, extras=extras)
