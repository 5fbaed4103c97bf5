"""Time allocation: Algorithm 1 (reallocation by segment length) and Algorithm 2 (minimum
feasible mission time by bisection) of Wu et al. 2025, plus the energy-optimal mission time in a
window (beyond the paper: with a physical model energy against time is not monotone).

A ``solve`` callable maps a CorridorQCP to a Trajectory or raises InfeasibleError; every
function here is solver-agnostic.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...errors import InfeasibleError
from .qcp import CorridorQCP, Trajectory

log = logging.getLogger(__name__)

Solve = Callable[[CorridorQCP], Trajectory]


def kinematic_lower_bound_s(distance_m: float, v_max_mps: float, a_max_mps2: float) -> float:
    """Least time to cover distance_m from rest to rest with |v| <= V, |a| <= A (straight line):
    a valid lower bound on any feasible mission time."""
    if distance_m <= 0:
        return 0.0
    if distance_m >= v_max_mps ** 2 / a_max_mps2:
        return distance_m / v_max_mps + v_max_mps / a_max_mps2
    return 2.0 * math.sqrt(distance_m / a_max_mps2)


def allocation_from_lengths(lengths_m: np.ndarray, total_s: float) -> np.ndarray:
    """t_i = D_i / TD * T_t (Algorithm 1, lines 11-14)."""
    lengths_m = np.maximum(np.asarray(lengths_m, float), 1e-6)
    return lengths_m / lengths_m.sum() * total_s


@dataclass(frozen=True)
class Reallocation:
    first: Trajectory | None        # the equal-split solve (None if it was infeasible)
    final: Trajectory
    durations_s: np.ndarray         # the reallocated T_i
    fallback: bool                  # True: the equal split was infeasible, geometric split used


def time_weights(points_m: np.ndarray, v_h_mps: float, climb_mps: float, descent_mps: float) -> np.ndarray:
    """(M,) time each leg between consecutive points (M+1, 3) needs at speed v_h horizontally and
    the climb / descent limits vertically, max(|dxy| / v_h, dz+ / climb, dz- / descent), in seconds.
    Algorithm 1 allocates time in proportion to distance because the paper has one V_max on
    every axis; with a multirotor's slow climbs a proportional split starves the climbing
    segments (the minimum time is then set by one of them and every other segment gets time it
    fills with loops), so the split here is in proportion to this time."""
    d = np.diff(np.asarray(points_m, float), axis=0)
    dh = np.hypot(d[:, 0], d[:, 1])
    up = np.maximum(d[:, 2], 0.0)
    dn = np.maximum(-d[:, 2], 0.0)
    return np.maximum.reduce([dh / v_h_mps, up / climb_mps, dn / descent_mps])


def reallocate(problem: CorridorQCP, solve: Solve, geometric_lengths_m: np.ndarray,
               weigh=None) -> Reallocation:
    """Algorithm 1: solve with T_t split equally over the blocks, measure the distance between
    consecutive segment end points P_i (= J_{i,N}), reallocate T_t in proportion and solve again.

    If the equal split is infeasible (a long segment cannot be flown in T_t / M) the first solve
    uses the split in proportion to ``geometric_lengths_m`` (the corridor's reference path)
    instead; this is reported as ``fallback``. ``weigh`` maps the junctions (M+1, 3) to the
    (M,) weights of the split (default: their distances, as printed; see :func:`time_weights`).
    """
    M = problem.segments
    T = problem.mission_time_s
    first = None
    fallback = False
    try:
        first = solve(problem.with_durations(np.full(M, T / M)))
    except InfeasibleError:
        fallback = True
        first_p = problem.with_durations(allocation_from_lengths(geometric_lengths_m, T))
        first = solve(first_p)       # raises InfeasibleError if this is infeasible too
    P = first.junctions_m()
    d = np.linalg.norm(np.diff(P, axis=0), axis=1) if weigh is None else weigh(P)
    durations = allocation_from_lengths(d, T)
    try:
        final = solve(problem.with_durations(durations))
    except InfeasibleError:
        # the reallocated split can be infeasible where the first was not (e.g. a short but
        # slow segment); keep the feasible first solution and say so
        log.info("Algorithm 1: reallocated split infeasible, keeping the first allocation")
        durations = first.dt_s.reshape(M, -1).sum(axis=1)
        final = first
    return Reallocation(first=first, final=final, durations_s=durations, fallback=fallback)


def min_feasible_time(problem: CorridorQCP, solve: Solve, ratios: np.ndarray, *,
                      t_lo_s: float, t_hi_s: float, tol_s: float = 1.0,
                      max_solves: int = 40) -> tuple[float, Trajectory]:
    """Algorithm 2: bisection on the mission time T in [t_lo, t_hi] for the smallest T at which
    model (35) is solvable with durations ratios * T (the Algorithm 1 proportions).

    Returns (T_min, its trajectory). InfeasibleError if even t_hi is infeasible. The result is
    within tol_s of the true threshold (the paper bisects on whole seconds: tol_s = 1).
    """
    ratios = np.asarray(ratios, float) / np.sum(ratios)

    def at(T: float) -> Trajectory:
        return solve(problem.with_durations(ratios * T))

    best_T = t_hi_s
    best = at(t_hi_s)          # raises if infeasible at the top of the window
    lo, hi = t_lo_s, t_hi_s
    n = 1
    while hi - lo > tol_s and n < max_solves:
        mid = 0.5 * (lo + hi)
        n += 1
        try:
            tr = at(mid)
        except InfeasibleError:
            lo = mid
            continue
        hi, best_T, best = mid, mid, tr
    return best_T, best


#: threshold_oracle asks the solver within this (relative) of a threshold
THRESHOLD_BAND = 5e-5


def in_band(T: float, t_star_s: float, band: float = THRESHOLD_BAND) -> bool:
    """Whether :func:`threshold_oracle` asks the solver about T (next to the threshold)."""
    return abs(T - t_star_s) <= band * max(abs(t_star_s), 1.0)


def threshold_oracle(t_star_s: float, probe: Callable[[float], bool] | None = None,
                     band: float = THRESHOLD_BAND) -> Callable[[float], bool]:
    """Feasibility of mission time T from the exact threshold (qcp.min_time_exact; feasibility is
    monotone in T): T >= t_star_s, except within ``band`` (relative) of it, where the solver's
    own verdict ``probe(T)`` decides (the threshold is accurate to a few 1e-6; the solver accepts
    within its tolerances): the same verdicts as a solve at every probe."""
    def feasible(T: float) -> bool:
        if probe is not None and in_band(T, t_star_s, band):
            return probe(T)
        return T >= t_star_s
    return feasible


def bisect_min_time(t_star_s: float | Callable[[float], bool], *, t_lo_s: float, t_hi_s: float,
                    tol_s: float = 1.0, max_solves: int = 40) -> float:
    """The T that :func:`min_feasible_time` returns when every probe's verdict is the threshold
    ``t_star_s`` (T >= t_star_s feasible) or a :func:`threshold_oracle`: the same probes and the
    same answer, without a solve per probe. InfeasibleError if t_hi_s is infeasible."""
    feasible = t_star_s if callable(t_star_s) else (lambda T: T >= t_star_s)
    if not feasible(t_hi_s):
        raise InfeasibleError(f"corridor QCP is infeasible for mission time {t_hi_s:.1f} s")
    best_T = t_hi_s
    lo, hi = t_lo_s, t_hi_s
    n = 1
    while hi - lo > tol_s and n < max_solves:
        mid = 0.5 * (lo + hi)
        n += 1
        if not feasible(mid):
            lo = mid
            continue
        hi, best_T = mid, mid
    return best_T


def energy_optimal_time(problem: CorridorQCP, solve: Solve, ratios: np.ndarray, *,
                        t_lo_s: float, t_hi_s: float, tol_s: float = 1.0, max_solves: int = 30,
                        score: Callable[[Trajectory], float] | None = None,
                        slope: Callable[[Trajectory], float | None] | None = None
                        ) -> tuple[float, Trajectory, list[tuple[float, float]]]:
    """Mission time in [t_lo, t_hi] (t_lo feasible) minimising the QCP energy, by golden-section
    search (E(T) is unimodal for the models here; every evaluated (T, E) is returned so the
    caller can see the curve). With the fitted model E rises with T and this returns ~t_lo.
    ``score`` maps a solution to the energy compared (default: its QCP energy; a physical model's
    energy of the fitted solution for physical vehicles).

    ``slope`` (with the default score only): dE/dT of a solution (qcp.energy_slope, from its
    dual variables), or None. Then the same golden section is run without solving at most of
    its points (:func:`_golden_with_slopes`): the same answer from about half the solves."""
    ratios = np.asarray(ratios, float) / np.sum(ratios)
    cache: dict[float, Trajectory] = {}
    curve: list[tuple[float, float]] = []

    score_fn = score or (lambda tr: tr.energy_j)
    scores: dict[float, float] = {}

    def E(T: float) -> float:
        if T not in cache:
            cache[T] = solve(problem.with_durations(ratios * T))
            scores[T] = float(score_fn(cache[T]))
            curve.append((T, scores[T]))
        return scores[T]

    if slope is not None and score is None:
        T_best = _golden_with_slopes(E, lambda T: slope(cache[T]), t_lo_s, t_hi_s, tol_s, max_solves)
        if T_best is not None:
            return T_best, cache[T_best], sorted(curve)

    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = t_lo_s, t_hi_s
    E(a)
    E(b)
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = E(c), E(d)
    n = 4
    while b - a > tol_s and n < max_solves:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = E(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = E(d)
        n += 1
    T_best = min(scores, key=lambda t: scores[t])
    return T_best, cache[T_best], sorted(curve)


#: |dE/dT| below this (relative to E / T) is no sign: the solver's duals are good to ~1e-8
SLOPE_EPS_REL = 1e-5
#: the first bracket of the optimum is narrowed (secant steps on dE/dT) to this fraction of
#: tol_s; the golden section's own solves narrow it further (each gives a slope too)
BRACKET_FRACTION = 1.0
#: at most this many secant steps before the golden section (each a solve; the golden
#: section's solves narrow the bracket too: more steps cost more than they save on the
#: curves of tests/corridor/test_energy_slope.py)
SECANT_STEPS = 1
#: ... and only on a bracket wider than this fraction of the window: a narrower one is closed in
#: on by the golden section's own solves (each gives a slope), which it needs anyway
SECANT_MIN_WIDTH = 0.2
#: the first step of the bracket's doubling steps out of t_lo, as a fraction of t_lo (0.02 before:
#: 403 solves on the curves of tests/corridor/test_energy_slope.py against 381; the bundled
#: corridor 7 -> 6 solves)
FIRST_STEP = 0.03


def _first_step(t_lo: float, tol_s: float) -> float:
    """The first of the bracket's doubling steps out of t_lo (:func:`_golden_with_slopes`)."""
    return max(tol_s, FIRST_STEP * t_lo)


def first_probes(t_lo_s: float, t_hi_s: float, *, tol_s: float = 1.0, slopes: bool = True) -> list[float]:
    """The mission times :func:`energy_optimal_time` solves first after t_lo_s (whose solution it
    is given), whatever the solutions say: with slopes, the bracket's first step out of t_lo_s
    (taken unless t_lo_s itself has dE/dT >= 0: at the minimum time energy falls with T);
    without, the golden section's t_hi_s and its two inner points. For solving them ahead
    (planner._min_time_search, on a second core); a time not asked for is a wasted solve only."""
    if not t_hi_s - t_lo_s > tol_s:
        return []
    if slopes:
        return [min(t_lo_s + _first_step(t_lo_s, tol_s), t_hi_s)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = t_lo_s, t_hi_s
    return [b, b - g * (b - a), a + g * (b - a)]


def _golden_with_slopes(E: Callable[[float], float], dE: Callable[[float], "float | None"], t_lo: float,
                        t_hi: float, tol_s: float, max_iter: int) -> float | None:
    """The time the golden section of :func:`energy_optimal_time` returns, from fewer solves.

    Unimodality (which the golden section assumes) with a sign of dE/dT: a time p with
    dE/dT(p) > 0 lies right of the optimum T*, so E increases on [p, t_hi]; dE/dT(p) < 0: E
    decreases on [t_lo, p]. 1. Bracket T* by such times, L < T* < R: from t_lo out in doubling
    steps, then SECANT_STEPS secant steps on dE/dT. 2. Replay the golden section: a comparison
    E(c) <= E(d) is decided without solving when both points lie right of R (left of L), or when
    bounds on the two values already order them (right of R, E(x) lies between the values of the
    solved times either side of x; left of L likewise; on [L, R] it is below the larger end);
    otherwise one point is solved (its slope may decide it), then the other, and the values are
    compared as before. 3. Its answer, the smallest E of all its points, is taken over the solved
    ones after checking that no skipped point can be below them: a skipped point x >= R has
    E(x) >= E(r) for every solved r in [R, x] (x <= L likewise); where that does not settle it,
    x is solved. Returns None (the caller runs the plain golden section) when a solution has no
    slope. tests/corridor/test_energy_slope.py: the same answer on 44 curves, never more solves."""
    evaluated: set[float] = set()

    def ev(T: float) -> float:
        evaluated.add(T)
        return E(T)

    def sign(T: float) -> int | None:
        e = ev(T)
        s = dE(T)
        if s is None:
            return None
        eps = SLOPE_EPS_REL * abs(e) / max(T, 1e-9)
        return 1 if s > eps else (-1 if s < -eps else 0)

    a0, b0 = t_lo, t_hi
    # 1. the bracket
    L, R = -math.inf, math.inf
    pts: list[tuple[float, float]] = []       # (time, dE/dT) of the bracketing solves

    def probe(T: float) -> int | None:
        nonlocal L, R
        sT = sign(T)
        if sT is None:
            return None
        pts.append((T, float(dE(T))))
        if sT > 0:
            R = min(R, T)
        elif sT < 0:
            L = max(L, T)
        return sT

    def close_around(q: float) -> bool:
        """dE/dT(q) is within its noise of 0: bracket T* by two times just either side."""
        d_ = 0.5 * BRACKET_FRACTION * tol_s
        for r_ in (q - d_, q + d_):
            if a0 <= r_ <= b0 and probe(r_) is None:
                return False
        return True

    sa = probe(a0)
    if sa is None:
        return None
    if sa == 0 and not close_around(a0):
        return None
    step = _first_step(a0, tol_s)
    p = a0
    while R == math.inf and p < b0:            # out from t_lo in doubling steps
        q = min(p + step, b0)
        sq = probe(q)
        if sq is None:
            return None
        if sq == 0:
            if not close_around(q):
                return None
            break
        p, step = q, 2.0 * step
    w_prev = math.inf
    for _ in range(SECANT_STEPS):               # secant steps on dE/dT inside [L, R]
        w = R - L
        if not (math.isfinite(w) and w > BRACKET_FRACTION * tol_s and w > SECANT_MIN_WIDTH * (b0 - a0)):
            break
        (t1, s1), (t2, s2) = pts[-2], pts[-1]
        q = t2 - s2 * (t2 - t1) / (s2 - s1) if s2 != s1 else 0.5 * (L + R)
        if w > 0.5 * w_prev or not math.isfinite(q):
            q = 0.5 * (L + R)                   # the last step did not halve it: bisect
        q = min(max(q, L + 0.05 * w), R - 0.05 * w)
        w_prev = w
        sq = probe(q)
        if sq is None:
            return None
        if sq == 0:
            if not close_around(q):
                return None
            break

    # 2. the golden section's comparisons
    golden: list[float] = []

    def strictly_beyond(r: float, x: float) -> bool:
        """E(x) > E(r) for a solved r with a slope sign: E rises on [r, x] and r's slope is
        positive (or falls on [x, r] and r's slope is negative): just past r, E is above E(r)
        already, and on to x it does not come back down (unimodality)."""
        s_ = dE(r)
        if s_ is None:
            return False
        eps = SLOPE_EPS_REL * abs(E(r)) / max(r, 1e-9)
        return (R <= r < x and s_ > eps) or (x < r <= L and s_ < -eps)

    def bounds(x: float) -> tuple[float, float, bool]:
        """[lower, upper] of E(x) from the solved times and the monotone sides, and whether
        E(x) is strictly above the lower bound (strictly_beyond the solved time giving it)."""
        if x in evaluated:
            return E(x), E(x), False
        lo_, hi_, strict = -math.inf, math.inf, False
        if x >= R:                              # E increases on [R, t_hi]
            for r in evaluated:
                if r >= R:
                    if r <= x:
                        if E(r) >= lo_:
                            strict = strictly_beyond(r, x) or (E(r) == lo_ and strict)
                            lo_ = E(r)
                    else:
                        hi_ = min(hi_, E(r))
        elif x <= L:                            # E decreases on [t_lo, L]
            for r in evaluated:
                if r <= L:
                    if r >= x:
                        if E(r) >= lo_:
                            strict = strictly_beyond(r, x) or (E(r) == lo_ and strict)
                            lo_ = E(r)
                    else:
                        hi_ = min(hi_, E(r))
        if math.isfinite(L) and math.isfinite(R) and L <= x <= R:
            hi_ = min(hi_, max(E(L), E(R)))     # unimodal: below its ends on [L, R]
        return lo_, hi_, strict

    def le(c: float, d: float) -> bool:
        """E(c) <= E(d), c < d: from the monotone sides, else from bounds on both values, else
        from the values (a time solved gives its slope too, which may decide it before the
        other is solved)."""
        for x in (c, d, None):
            if c >= R:
                return True
            if d <= L:
                return False
            (lc, hc, sc), (ld, hd, sd) = bounds(c), bounds(d)
            m = 1e-9 * (abs(lc) + abs(ld) if math.isfinite(lc + ld) else 0.0) + 1e-9
            if hc + m < ld:
                return True
            if hd + m < lc:
                return False
            # E(d) <= hd <= lc < E(c) (e.g. c left of L, d in [L, R] below E(L)): no solve
            if sc and hd <= lc:
                return False
            if sd and hc <= ld:
                return True
            if x is None:
                return ev(c) <= ev(d)
            if x not in evaluated and probe(x) is None:
                return ev(c) <= ev(d)
        raise AssertionError("unreachable")

    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = a0, b0
    golden += [a, b]
    c, d = b - g * (b - a), a + g * (b - a)
    golden += [c, d]
    n = 4
    while b - a > tol_s and n < max_iter:
        if le(c, d):
            b, d = d, c
            c = b - g * (b - a)
            golden.append(c)
        else:
            a, c = c, d
            d = a + g * (b - a)
            golden.append(d)
        n += 1
    # 3. its answer over its own points (the bracket's times are not among them); a skipped
    # point nearest the best first: once solved it is the witness for those beyond it
    best = min((t for t in dict.fromkeys(golden) if t in evaluated), key=E)
    margin = 1e-9 * abs(E(best)) + 1e-9
    for x in sorted(dict.fromkeys(golden), key=lambda t: abs(t - best)):
        if x in evaluated:
            continue
        if x >= R:
            wit = [r for r in evaluated if R <= r <= x]
        elif x <= L:
            wit = [r for r in evaluated if x <= r <= L]
        else:
            wit = []
        if not any(E(r) > E(best) + margin or (E(r) >= E(best) and strictly_beyond(r, x)) for r in wit):
            ev(x)
    return min((t for t in dict.fromkeys(golden) if t in evaluated), key=E)
