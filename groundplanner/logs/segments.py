"""Flight phases found from a FlightLog itself (battery current and vertical / horizontal motion).

Events (seconds on the log's ``t_s`` clock, None when not in the log):

- motors-on: first sample from which the current stays above ``MOTORS_ON_A`` for ``MIN_RUN_S``
  (motors off the M100 reads -0.2..0.1 A, idling on the ground with propellers ~1.5 A);
  motors-off: the last such sample. A log that starts (ends) with the current already above it
  starts (ends) inside the span: ``starts_inside`` (``ends_inside``).
- a log that starts (ends) with the current above ``AIRBORNE_A`` began (ended) in the air (the
  hover tests H): lift-off (touchdown) is None and the phases start (end) at the log's edge.
- lift-off: the last sample before the vehicle is ``LIFT_M`` above its height at motors-on where
  the vertical speed was still below ``VZ_MOVE_MPS``; touchdown likewise backwards from motors-off.

Phases (``Segment.kind``) cover lift-off..touchdown without gaps: "climb", "cruise" (one segment per
leg: a leg ends where the course turns by more than ``LEG_TURN_DEG`` or the vehicle stops),
"descent", "hover"; plus "ground" before lift-off and after touchdown while motors are on.
A run shorter than ``MIN_RUN_S`` joins its predecessor (sensor noise, brief overshoots).

Samples are labelled on velocities averaged over ``SMOOTH_S`` (the CMU set has 5-10 Hz samples).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import FlightLog

MOTORS_ON_A = 0.3
MIN_RUN_S = 2.0
LIFT_M = 1.5
VZ_MOVE_MPS = 0.2
H_MOVE_MPS = 1.0          # above this horizontal ground speed the vehicle is "cruising"
VZ_PHASE_MPS = 0.4        # above this |v_z| (and not cruising) it climbs or descends
LEG_TURN_DEG = 45.0
SMOOTH_S = 1.0
AIRBORNE_A = 8.0          # a log starting above this current started in the air (ground idle ~1.5 A)


@dataclass(frozen=True)
class Segment:
    kind: str          # "ground" | "climb" | "cruise" | "hover" | "descent"
    i0: int            # first sample index (inclusive)
    i1: int            # last sample index (inclusive)
    t0_s: float
    t1_s: float

    @property
    def duration_s(self) -> float:
        return self.t1_s - self.t0_s


@dataclass(frozen=True)
class FlightSegments:
    """Events (s on the log clock) and phases of one flight; see the module doc for the rules."""

    motors_on_s: float | None
    liftoff_s: float | None
    touchdown_s: float | None
    motors_off_s: float | None
    phases: tuple[Segment, ...]
    starts_inside: bool = False   # the log starts with the motors already on
    ends_inside: bool = False     # the log ends with the motors still on
    i_on: int | None = None       # sample indices of the four events
    i_liftoff: int | None = None
    i_touchdown: int | None = None
    i_off: int | None = None

    @property
    def flew(self) -> bool:
        return self.liftoff_s is not None and self.touchdown_s is not None

    def of_kind(self, kind: str) -> tuple[Segment, ...]:
        return tuple(s for s in self.phases if s.kind == kind)

    def mask(self, n: int, kind: str) -> np.ndarray:
        """(n,) bool: samples inside phases of ``kind``."""
        m = np.zeros(n, dtype=bool)
        for s in self.of_kind(kind):
            m[s.i0:s.i1 + 1] = True
        return m

    @property
    def spool_up_s(self) -> float | None:
        """Motors-on to lift-off (s), when both are in the log and the log starts before motors-on."""
        if self.motors_on_s is None or self.liftoff_s is None or self.starts_inside:
            return None
        return self.liftoff_s - self.motors_on_s

    @property
    def spool_down_s(self) -> float | None:
        if self.motors_off_s is None or self.touchdown_s is None or self.ends_inside:
            return None
        return self.motors_off_s - self.touchdown_s


def _window_mean(t: np.ndarray, x: np.ndarray, half_s: float) -> np.ndarray:
    """Mean of x over [t - half_s, t + half_s] per sample (prefix sums; x (N,) or (N, k))."""
    i0 = np.searchsorted(t, t - half_s)
    i1 = np.searchsorted(t, t + half_s, side="right")
    cs = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    cnt = (i1 - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (cs[i1] - cs[i0]) / cnt


def _first_sustained(mask: np.ndarray, t: np.ndarray, min_s: float, reverse: bool = False) -> int | None:
    """First (last when reverse) index starting a run of True lasting >= min_s (or up to the end)."""
    idx = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    starts, ends = idx[::2], idx[1::2] - 1
    runs = [(s, e) for s, e in zip(starts, ends) if t[e] - t[s] >= min_s or e == len(t) - 1 or s == 0]
    if not runs:
        return None
    return int(runs[-1][1]) if reverse else int(runs[0][0])


def segment_flight(log: FlightLog) -> FlightSegments:
    """Events and phases of ``log`` from its current and motion (module doc for the rules)."""
    t = log.t_s
    n = len(t)
    cur = np.nan_to_num(log.current_a, nan=0.0)
    on = cur > MOTORS_ON_A
    i_on = _first_sustained(on, t, MIN_RUN_S)
    i_off = _first_sustained(on, t, MIN_RUN_S, reverse=True)
    if i_on is None or i_off is None or i_off <= i_on:
        return FlightSegments(None, None, None, None, ())
    starts_inside, ends_inside = i_on == 0 and on[0], i_off == n - 1 and on[-1]

    v = _window_mean(t, log.vel_enu_mps, SMOOTH_S / 2)
    z = log.pos_enu_m[:, 2]
    vz, vh = v[:, 2], np.hypot(v[:, 0], v[:, 1])

    # A log that starts (ends) with the current far above ground idling was cut in the air (the
    # hover tests H): lift-off (touchdown) is outside the log, phases start (end) at its edge.
    air_start = bool(starts_inside) and float(np.mean(cur[t <= t[0] + MIN_RUN_S])) > AIRBORNE_A
    air_end = bool(ends_inside) and float(np.mean(cur[t >= t[-1] - MIN_RUN_S])) > AIRBORNE_A
    i_lift = i_td = None
    span = np.arange(i_on, i_off + 1)
    up = span[z[span] - z[i_on] > LIFT_M]
    down = span[z[span] - z[i_off] > LIFT_M]
    if len(up) and len(down):
        k = int(up[0])
        while k > i_on and vz[k - 1] > VZ_MOVE_MPS:
            k -= 1
        i_lift = max(k - 1, i_on) if k > i_on else i_on
        k = int(down[-1])
        while k < i_off and vz[k + 1] < -VZ_MOVE_MPS:
            k += 1
        i_td = min(k + 1, i_off)
        if i_td <= i_lift:
            i_lift = i_td = None
    if air_start or air_end:
        a = i_on if air_start else (i_lift if i_lift is not None else None)
        b = i_off if air_end else (i_td if i_td is not None else None)
        if b is None and air_start:
            # the height drifts a few metres over a hover test: land where the current drops
            high = np.flatnonzero(cur[:i_off + 1] > AIRBORNE_A)
            b = int(high[-1]) if len(high) else None
        if a is not None and b is not None and b > a:
            phases = _airborne_phases(t, vh, vz, v, a, b)
            if not air_start and a > i_on:
                phases.insert(0, Segment("ground", i_on, a, float(t[i_on]), float(t[a])))
            if not air_end and i_off > b:
                phases.append(Segment("ground", b, i_off, float(t[b]), float(t[i_off])))
            return FlightSegments(float(t[i_on]), None if air_start else float(t[a]),
                                  None if air_end else float(t[b]), float(t[i_off]), tuple(phases),
                                  True if air_start else bool(starts_inside), True if air_end else bool(ends_inside),
                                  i_on, None if air_start else a, None if air_end else b, i_off)

    phases: list[Segment] = []
    if i_lift is None:
        phases.append(Segment("ground", i_on, i_off, float(t[i_on]), float(t[i_off])))
        return FlightSegments(float(t[i_on]), None, None, float(t[i_off]), tuple(phases), bool(starts_inside),
                              bool(ends_inside), i_on, None, None, i_off)
    if i_lift > i_on:
        phases.append(Segment("ground", i_on, i_lift, float(t[i_on]), float(t[i_lift])))
    phases.extend(_airborne_phases(t, vh, vz, v, i_lift, i_td))
    if i_off > i_td:
        phases.append(Segment("ground", i_td, i_off, float(t[i_td]), float(t[i_off])))
    return FlightSegments(float(t[i_on]), float(t[i_lift]), float(t[i_td]), float(t[i_off]), tuple(phases),
                          bool(starts_inside), bool(ends_inside), i_on, i_lift, i_td, i_off)


def _airborne_phases(t, vh, vz, v, i0: int, i1: int) -> list[Segment]:
    sl = slice(i0, i1 + 1)
    lab = np.where(vh[sl] > H_MOVE_MPS, 0, np.where(vz[sl] > VZ_PHASE_MPS, 1,
                                                      np.where(vz[sl] < -VZ_PHASE_MPS, 2, 3)))
    names = ("cruise", "climb", "descent", "hover")
    # runs of equal labels, short ones merged into their predecessor (or successor at the start)
    runs: list[list[int]] = []   # [label, start, end] in absolute indices
    for k, lb in enumerate(lab):
        i = i0 + k
        if runs and runs[-1][0] == lb:
            runs[-1][2] = i
        else:
            runs.append([int(lb), i, i])
    merged: list[list[int]] = []
    for r in runs:
        if merged and (t[r[2]] - t[r[1]] < MIN_RUN_S or merged[-1][0] == r[0]):
            merged[-1][2] = r[2]
        else:
            merged.append(r)
    if len(merged) > 1 and t[merged[0][2]] - t[merged[0][1]] < MIN_RUN_S:
        merged[1][1] = merged[0][1]
        merged.pop(0)
    out: list[Segment] = []
    for lb, a, b in merged:
        if names[lb] == "cruise":
            for a2, b2 in _legs(t, v, a, b):
                out.append(Segment("cruise", a2, b2, float(t[a2]), float(t[b2])))
        else:
            out.append(Segment(names[lb], a, b, float(t[a]), float(t[b])))
    # consecutive segments share their boundary sample
    for k in range(1, len(out)):
        if out[k].i0 != out[k - 1].i1:
            out[k] = Segment(out[k].kind, out[k - 1].i1, out[k].i1, out[k - 1].t1_s, out[k].t1_s)
    return out


def _legs(t, v, a: int, b: int) -> list[tuple[int, int]]:
    """Split a cruise run where the course turns by more than LEG_TURN_DEG from the leg's course."""
    course = np.degrees(np.arctan2(v[a:b + 1, 0], v[a:b + 1, 1]))
    legs = []
    start = a
    ref = None
    for k in range(a, b + 1):
        c = course[k - a]
        if ref is None:
            if t[k] - t[start] >= 1.0:
                ref = float(np.degrees(np.arctan2(np.mean(v[start:k + 1, 0]), np.mean(v[start:k + 1, 1]))))
            continue
        if abs((c - ref + 180) % 360 - 180) > LEG_TURN_DEG and t[k] - t[start] >= MIN_RUN_S and t[b] - t[k] >= MIN_RUN_S:
            legs.append((start, k))
            start, ref = k, None
    legs.append((start, b))
    return legs
