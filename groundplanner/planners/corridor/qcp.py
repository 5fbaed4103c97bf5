"""The time-discretised energy QCP of Wu et al. 2025, eqs. (25)-(35).

Indexing used throughout this package (global slots, which makes the continuity conditions
(31)-(32) hold by construction):

* M segments (one per safe flight block), N slots each, K = M*N slots in all.
* slot k (0 <= k < K) belongs to segment i = k // N and lasts dt_k = T_i / N seconds.
* points s_0 .. s_K (metres, local ENU, z above ground); s_0 = pickup, s_K = drop-off.
  Segment i owns the N+1 points s_{iN} .. s_{(i+1)N}; the junction point s_{(i+1)N} is shared
  with segment i+1 (eq. 32) and therefore lies in both blocks.
* u_k (m/s) is the constant velocity of slot k: s_{k+1} = s_k + u_k dt_k (eq. 29). The paper's
  v_{i,j} (j = 1..N) is u_{iN+j-1}; its v_{i,0} = v_{i-1,N} is u_{iN-1} (eq. 31) and v_{1,0} = 0.
* start at rest: u_{-1} = 0 (v_{1,0} = 0); end at rest: u_{K-1} = 0 (v_{M,N} = 0), as printed.

Constraints: |u_k^a| <= V_max per axis (27) and ||u_k|| <= V_max (vehicle limit on the norm);
||u_k - u_{k-1}|| <= A_max dt_k (28, a second-order cone); lo_i <= s_p <= hi_i for the points
of segment i (30, axis-aligned blocks). Objective (33)-(35): sum_k dt_k p(u_k) with
p(u) = P_h(||u_xy||) + P_v(u_z), P(v) = c0 + c1 v + c2 v^2 (Table 2 fit).

Two formulations of the same problem live here:
* :func:`solve_cvxpy` -- the readable reference (cvxpy, velocity + position variables);
* :func:`solve_direct` -- the same problem assembled directly as Clarabel conic data in
  position-only form (velocities eliminated), vectorised with numpy/scipy.sparse.
Tests check both agree to solver tolerance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from ...errors import InfeasibleError, InputError


@dataclass(frozen=True)
class PowerFit:
    """p(v) = c0 + c1 v + c2 v^2 in W (v in m/s): Table 2 of Wu et al. 2025."""

    c0: float
    c1: float
    c2: float

    def __call__(self, v):
        v = np.asarray(v, dtype=float)
        return self.c0 + self.c1 * v + self.c2 * v * v


@dataclass(frozen=True)
class CorridorQCP:
    """Data of one instance of problem (35).

    lo_m, hi_m: (M, 3) block bounds (eq. 30); durations_s: (M,) segment times T_i (eq. 26);
    slots: N per segment; start_m / end_m: (3,) pads (at rest); v_max_mps, a_max_mps2: limits;
    horizontal / vertical: the power fits of eq. (33).
    """

    lo_m: np.ndarray
    hi_m: np.ndarray
    durations_s: np.ndarray
    slots: int
    start_m: np.ndarray
    end_m: np.ndarray
    v_max_mps: float
    a_max_mps2: float
    horizontal: PowerFit
    vertical: PowerFit

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo_m, dtype=float).reshape(-1, 3)
        hi = np.asarray(self.hi_m, dtype=float).reshape(-1, 3)
        d = np.asarray(self.durations_s, dtype=float).reshape(-1)
        object.__setattr__(self, "lo_m", lo)
        object.__setattr__(self, "hi_m", hi)
        object.__setattr__(self, "durations_s", d)
        object.__setattr__(self, "start_m", np.asarray(self.start_m, dtype=float).reshape(3))
        object.__setattr__(self, "end_m", np.asarray(self.end_m, dtype=float).reshape(3))
        if lo.shape != hi.shape or len(d) != len(lo) or len(lo) == 0:
            raise InputError("corridor QCP: blocks and segment durations disagree in number")
        if np.any(hi < lo):
            raise InputError("corridor QCP: a block has hi < lo")
        if not (np.all(np.isfinite(d)) and np.all(d > 0)):
            raise InputError(f"corridor QCP: segment durations must be > 0, got {d.tolist()}")
        if self.slots < 2:
            raise InputError(f"--slots must be >= 2, got {self.slots}")
        if self.v_max_mps <= 0 or self.a_max_mps2 <= 0:
            raise InputError("corridor QCP: speed and acceleration limits must be > 0")
        if self.horizontal.c2 < 0 or self.vertical.c2 < 0 or self.horizontal.c1 < 0:
            raise InputError(
                "corridor QCP: the power fit must be convex (c2 >= 0) and, horizontally, "
                "non-decreasing (c1 >= 0); refit or use SCA"
            )

    @property
    def segments(self) -> int:
        return len(self.durations_s)

    @property
    def total_slots(self) -> int:
        return self.segments * self.slots

    @property
    def mission_time_s(self) -> float:
        return float(np.sum(self.durations_s))

    def dt_s(self) -> np.ndarray:
        """(K,) slot durations."""
        return np.repeat(self.durations_s / self.slots, self.slots)

    def with_durations(self, durations_s) -> "CorridorQCP":
        return replace(self, durations_s=np.asarray(durations_s, dtype=float))

    def with_slots(self, slots: int) -> "CorridorQCP":
        return replace(self, slots=int(slots))


@dataclass(frozen=True)
class Trajectory:
    """A solution of problem (35).

    points_m: (K+1, 3); velocity_mps: (K, 3) slot velocities u_k; dt_s: (K,); time_s: (K+1,)
    times of the points; energy_j: objective (35) as the solver reported it (constant terms
    included); segment_of_slot: (K,) segment index.
    """

    points_m: np.ndarray
    velocity_mps: np.ndarray
    dt_s: np.ndarray
    time_s: np.ndarray
    energy_j: float
    slots: int
    stats: dict = field(default_factory=dict)

    @property
    def segments(self) -> int:
        return len(self.dt_s) // self.slots

    def segment_of_slot(self) -> np.ndarray:
        return np.arange(len(self.dt_s)) // self.slots

    def junctions_m(self) -> np.ndarray:
        """(M+1, 3) points at segment starts/ends (the orange circles of Figure 10)."""
        return self.points_m[:: self.slots]

    def segment_lengths_m(self) -> np.ndarray:
        d = np.linalg.norm(np.diff(self.points_m, axis=0), axis=1)
        return d.reshape(self.segments, self.slots).sum(axis=1)

    def point_speed_mps(self) -> np.ndarray:
        """(K+1,) |v| at the points: 0 at the start, |u_{k-1}| at point k (paper's v_{i,j})."""
        sp_ = np.linalg.norm(self.velocity_mps, axis=1)
        return np.concatenate([[0.0], sp_])

    def accel_mps2(self) -> np.ndarray:
        """(K,) ||u_k - u_{k-1}|| / dt_k with u_{-1} = 0 (eq. 28)."""
        u = np.vstack([np.zeros((1, 3)), self.velocity_mps])
        return np.linalg.norm(np.diff(u, axis=0), axis=1) / self.dt_s


def slot_power_w(velocity_mps: np.ndarray, horizontal: PowerFit, vertical: PowerFit) -> np.ndarray:
    """(K,) power of eq. (33) for slot velocities (K, 3)."""
    vh = np.hypot(velocity_mps[:, 0], velocity_mps[:, 1])
    return horizontal(vh) + vertical(velocity_mps[:, 2])


def energy_j(traj: Trajectory, horizontal: PowerFit, vertical: PowerFit) -> float:
    """Energy of eq. (34)-(35) recomputed from a profile."""
    return float(np.sum(slot_power_w(traj.velocity_mps, horizontal, vertical) * traj.dt_s))


def _check_endpoints(problem: CorridorQCP) -> None:
    tol = 1e-6
    if np.any(problem.start_m < problem.lo_m[0] - tol) or np.any(problem.start_m > problem.hi_m[0] + tol):
        raise InfeasibleError("corridor QCP: the pickup is outside the first flight block")
    if np.any(problem.end_m < problem.lo_m[-1] - tol) or np.any(problem.end_m > problem.hi_m[-1] + tol):
        raise InfeasibleError("corridor QCP: the drop-off is outside the last flight block")


def _point_bounds(problem: CorridorQCP) -> tuple[np.ndarray, np.ndarray]:
    """(K+1, 3) lower/upper bounds of every point: junctions take the intersection of blocks."""
    M, N = problem.segments, problem.slots
    lo = np.repeat(problem.lo_m, N, axis=0)
    hi = np.repeat(problem.hi_m, N, axis=0)
    lo = np.vstack([lo, problem.lo_m[-1:]])
    hi = np.vstack([hi, problem.hi_m[-1:]])
    # junction s_{iN} (i = 1..M-1) also belongs to block i-1
    j = np.arange(1, M) * N
    lo[j] = np.maximum(lo[j], problem.lo_m[:-1])
    hi[j] = np.minimum(hi[j], problem.hi_m[:-1])
    return lo, hi


# --------------------------------------------------------------------------------------------
# reference formulation (cvxpy)
# --------------------------------------------------------------------------------------------


def build_cvxpy(problem: CorridorQCP):
    """The readable reference: problem (35) in cvxpy, velocity and position variables.

    Returns (cvxpy.Problem, s Variable (K+1, 3), u Variable (K, 3)).
    """
    import cvxpy as cp

    M, N, K = problem.segments, problem.slots, problem.total_slots
    dt = problem.dt_s()
    h, v = problem.horizontal, problem.vertical
    s = cp.Variable((K + 1, 3), name="s")
    u = cp.Variable((K, 3), name="u")
    cons = [s[0] == problem.start_m, s[K] == problem.end_m]
    cons += [s[1:] == s[:-1] + cp.multiply(dt[:, None], u)]                       # (29)
    cons += [cp.abs(u) <= problem.v_max_mps]                                       # (27)
    cons += [cp.norm(u, 2, axis=1) <= problem.v_max_mps]                           # vehicle
    du = cp.vstack([u[:1], u[1:] - u[:-1]])                                        # u_{-1} = 0
    cons += [cp.norm(du, 2, axis=1) <= problem.a_max_mps2 * dt]                    # (28)
    cons += [u[K - 1] == 0]                                                        # v_{M,N} = 0
    for i in range(M):                                                             # (30)
        seg = s[i * N:(i + 1) * N + 1]
        cons += [seg >= problem.lo_m[i][None, :], seg <= problem.hi_m[i][None, :]]
    vh = cp.norm(u[:, :2], 2, axis=1)
    # per-slot energy e_k = dt_k p_k (eq. 34), summed (eq. 35)
    e = (
        float(np.sum(dt)) * (h.c0 + v.c0)
        + h.c1 * (dt @ vh)
        + h.c2 * cp.sum(cp.multiply(dt[:, None], cp.square(u[:, :2])))
        + v.c1 * (dt @ u[:, 2])
        + v.c2 * cp.sum(cp.multiply(dt, cp.square(u[:, 2])))
    )
    return cp.Problem(cp.Minimize(e), cons), s, u


def solve_cvxpy(problem: CorridorQCP, solver: str = "CLARABEL", **solver_opts) -> Trajectory:
    """Solve the reference formulation; InfeasibleError if the solver proves infeasibility."""
    import cvxpy as cp

    _check_endpoints(problem)
    t0 = time.perf_counter()
    prob, s, u = build_cvxpy(problem)
    try:
        prob.solve(solver=solver.upper(), **solver_opts)
    except cp.error.SolverError as err:
        raise InfeasibleError(f"corridor QCP: solver {solver} failed: {err}") from err
    wall = time.perf_counter() - t0
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise InfeasibleError(f"corridor QCP is {prob.status} for mission time "
                              f"{problem.mission_time_s:.1f} s")
    dt = problem.dt_s()
    return Trajectory(
        points_m=np.asarray(s.value),
        velocity_mps=np.asarray(u.value),
        dt_s=dt,
        time_s=np.concatenate([[0.0], np.cumsum(dt)]),
        energy_j=float(prob.value),
        slots=problem.slots,
        stats={"solver": f"cvxpy+{solver.lower()}", "status": prob.status, "wall_s": wall,
               "iterations": getattr(prob.solver_stats, "num_iters", None)},
    )


# --------------------------------------------------------------------------------------------
# direct assembly (position-only form) for Clarabel
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ConicData:
    """min 0.5 x'Px + q'x + const  s.t.  b - Ax in cones (Clarabel's standard form).

    Variables are time-interleaved: x = [s_0, u_0, s_1, u_1, ..., s_{K-1}, u_{K-1}, s_K, t],
    3 entries each (t = epigraph of ||u_xy|| when c1_h != 0, K entries), which keeps the KKT
    matrix banded in time.
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    cones: list
    cone_sizes: tuple       # (zero rows, nonneg rows, n_soc4, n_soc3)
    const: float
    K: int


def _idx_s(k, a, K):
    return 6 * np.asarray(k) + a


def _idx_u(k, a, K):
    return 6 * np.asarray(k) + 3 + a


def assemble(problem: CorridorQCP, *, per_axis: bool | None = None) -> ConicData:
    """Problem (35) as Clarabel conic data, assembled with vectorised numpy (no modelling layer).

    Rows: zero cone -- s_0 = pickup, s_K = drop-off, u_{K-1} = 0 (v_{M,N} = 0), kinematics (29);
    nonnegative cone -- blocks (30) and, when tighter than the norm limit, the per-axis speed
    bound (27) (with the same V_max on both, |u^a| <= ||u|| <= V_max makes (27) redundant, so it
    is left out: the feasible set is unchanged); second-order cones -- [V_max; u_k],
    [A_max dt_k; u_k - u_{k-1}] (28, u_{-1} = 0) and [t_k; u_k^xy] when c1_h != 0.
    """
    import clarabel

    _check_endpoints(problem)
    K = problem.total_slots
    dt = problem.dt_s()
    h, v = problem.horizontal, problem.vertical
    use_t = h.c1 != 0.0
    n_su = 6 * K + 3
    n_t = K if use_t else 0
    nx = n_su + n_t
    k = np.arange(K)
    ax = np.arange(3)

    # objective ------------------------------------------------------------------------------
    pdiag = np.zeros(nx)
    for a, c2 in ((0, h.c2), (1, h.c2), (2, v.c2)):
        pdiag[_idx_u(k, a, K)] = 2.0 * c2 * dt
    P = sp.diags(pdiag, format="csc")
    q = np.zeros(nx)
    q[_idx_u(k, 2, K)] = v.c1 * dt
    if use_t:
        q[n_su:] = h.c1 * dt
    const = float(np.sum(dt)) * (h.c0 + v.c0)

    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    bs: list[np.ndarray] = []
    r0 = [0]

    def add(r, c, val, nrows, b):
        rows.append(np.asarray(r).reshape(-1) + r0[0])
        cols.append(np.asarray(c).reshape(-1))
        vals.append(np.broadcast_to(np.asarray(val, dtype=float), np.shape(c)).reshape(-1))
        if b is not None:
            bs.append(np.asarray(b, dtype=float).reshape(-1))

    # zero cone ------------------------------------------------------------------------------
    add(ax, _idx_s(0, ax, K), 1.0, 3, problem.start_m)
    r0[0] += 3
    add(ax, _idx_s(K, ax, K), 1.0, 3, problem.end_m)
    r0[0] += 3
    add(ax, _idx_u(K - 1, ax, K), 1.0, 3, np.zeros(3))
    r0[0] += 3
    # s_{k+1} - s_k - dt_k u_k = 0  (rows 3k + a)
    rk = 3 * k[:, None] + ax[None, :]
    add(rk, _idx_s(k[:, None] + 1, ax[None, :], K), 1.0, 3 * K, None)
    add(rk, _idx_s(k[:, None], ax[None, :], K), -1.0, 3 * K, None)
    add(rk, _idx_u(k[:, None], ax[None, :], K), -np.repeat(dt, 3).reshape(K, 3), 3 * K, None)
    bs.append(np.zeros(3 * K))
    r0[0] += 3 * K
    n_zero = r0[0]

    # nonnegative cone -----------------------------------------------------------------------
    lo, hi = _point_bounds(problem)
    if np.any(lo > hi + 1e-9):
        raise InfeasibleError("corridor QCP: consecutive flight blocks do not overlap")
    kp = np.arange(K + 1)
    rp = 3 * kp[:, None] + ax[None, :]
    add(rp, _idx_s(kp[:, None], ax[None, :], K), 1.0, 3 * (K + 1), hi)
    r0[0] += 3 * (K + 1)
    add(rp, _idx_s(kp[:, None], ax[None, :], K), -1.0, 3 * (K + 1), -lo)
    r0[0] += 3 * (K + 1)
    if per_axis is None:
        per_axis = False  # same V_max per axis and on the norm: (27) is implied by the cone
    if per_axis:
        add(rk, _idx_u(k[:, None], ax[None, :], K), 1.0, 3 * K, np.full(3 * K, problem.v_max_mps))
        r0[0] += 3 * K
        add(rk, _idx_u(k[:, None], ax[None, :], K), -1.0, 3 * K, np.full(3 * K, problem.v_max_mps))
        r0[0] += 3 * K
    n_nonneg = r0[0] - n_zero

    # second-order cones, slot-major: per slot [V; u_k] (4 rows), [a dt; u_k - u_{k-1}] (4 rows),
    # [t_k; u_k^xy] (3 rows)
    per = 11 if use_t else 8
    base = per * k
    bsoc = np.zeros((K, per))
    bsoc[:, 0] = problem.v_max_mps
    bsoc[:, 4] = problem.a_max_mps2 * dt
    # b - A x = [V; u] -> A rows = -u
    add(base[:, None] + 1 + ax[None, :], _idx_u(k[:, None], ax[None, :], K), -1.0, None, None)
    add(base[:, None] + 5 + ax[None, :], _idx_u(k[:, None], ax[None, :], K), -1.0, None, None)
    kk = k[1:]
    add(base[1:, None] + 5 + ax[None, :], _idx_u(kk[:, None] - 1, ax[None, :], K), 1.0, None, None)
    if use_t:
        add(base + 8, n_su + k, -1.0, None, None)
        add(base[:, None] + 9 + np.arange(2)[None, :], _idx_u(k[:, None], np.arange(2)[None, :], K),
            -1.0, None, None)
    bs.append(bsoc.reshape(-1))
    r0[0] += per * K
    cones = [clarabel.ZeroConeT(n_zero), clarabel.NonnegativeConeT(n_nonneg)]
    one = [clarabel.SecondOrderConeT(4), clarabel.SecondOrderConeT(4)]
    if use_t:
        one.append(clarabel.SecondOrderConeT(3))
    cones += one * K
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(r0[0], nx))
    b = np.concatenate(bs)
    return ConicData(P=P, q=q, A=A, b=b, cones=cones,
                     cone_sizes=(n_zero, n_nonneg, 2 * K, K if use_t else 0), const=const, K=K)


def clarabel_settings(tol: float = 1e-8, max_iter: int = 200, verbose: bool = False, **extra):
    import clarabel

    st = clarabel.DefaultSettings()
    st.verbose = verbose
    st.tol_gap_abs = tol
    st.tol_gap_rel = tol
    st.tol_feas = tol
    st.max_iter = max_iter
    for key, val in extra.items():
        setattr(st, key, val)
    return st


def trajectory_from_x(problem: CorridorQCP, x: np.ndarray, energy: float, stats: dict) -> Trajectory:
    K = problem.total_slots
    su = x[: 6 * K].reshape(K, 6)
    pts = np.vstack([su[:, :3], x[6 * K:6 * K + 3][None, :]])
    u = su[:, 3:].copy()
    dt = problem.dt_s()
    return Trajectory(points_m=pts, velocity_mps=u, dt_s=dt,
                      time_s=np.concatenate([[0.0], np.cumsum(dt)]), energy_j=energy,
                      slots=problem.slots, stats=stats)


def solve_direct(problem: CorridorQCP, *, tol: float = 1e-8, max_iter: int = 200,
                 verbose: bool = False, **settings) -> Trajectory:
    """Solve problem (35) assembled directly for Clarabel (same problem as :func:`solve_cvxpy`)."""
    import clarabel

    t0 = time.perf_counter()
    data = assemble(problem)
    t1 = time.perf_counter()
    solver = clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones,
                                    clarabel_settings(tol, max_iter, verbose, **settings))
    sol = solver.solve()
    t2 = time.perf_counter()
    status = str(sol.status)
    if "Solved" not in status:
        raise InfeasibleError(f"corridor QCP is {status} for mission time "
                              f"{problem.mission_time_s:.1f} s")
    stats = {"solver": "clarabel-direct", "status": status, "iterations": int(sol.iterations),
             "assembly_s": t1 - t0, "solve_s": t2 - t1, "wall_s": t2 - t0}
    return trajectory_from_x(problem, np.asarray(sol.x), float(sol.obj_val) + data.const, stats)
