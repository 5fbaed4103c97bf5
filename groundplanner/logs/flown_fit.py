"""Fit a vehicle's flown behaviour (scenario/flown.py ``[flown]``, plus its horizontal
acceleration and climb / descent speeds) on training flight logs.

These are the figures the mission view (replay (b), and ``check``) flies a mission with; they are
properties of the vehicle and its autopilot, fitted once on many flights and never per flight:

- spool-up / spool-down: median time from motors-on to lift-off and from touchdown to motors-off
  (logs that contain both ends); ground power: energy over time of all those ground phases;
- climb / descent profiles: the median vertical speed in height bands of ``BAND_M`` above the
  ground over the climb and descent phases (descent: above the touchdown point), made monotone
  (never slower higher up), so the playback slows near the ground as the vehicle did;
- stops at waypoints: whether the vehicle came to a stop (horizontal speed below ``STOP_MPS``) at
  most turn points of the rebuilt missions, and the median time it stayed stopped there;
- horizontal acceleration: the median over legs flown from stop to stop of v / (T - L / v), v the
  commanded speed, L the leg's length and T its time: the constant acceleration with which the
  playback's leg (accelerate, cruise, brake) takes the time the vehicle took.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..scenario.flown import FlownBehaviour
from .model import FlightLog
from .rebuild import turn_points
from .segments import FlightSegments, segment_flight

BAND_M = 5.0
STOP_MPS = 0.5
NEAR_M = 6.0


@dataclass(frozen=True)
class FlownFit:
    """The fitted behaviour and the vehicle limits that go with it (vehicle file keys)."""

    flown: FlownBehaviour
    max_accel_mps2: float
    climb_speed_mps: float
    descent_speed_mps: float
    n_flights: int

    def vehicle_overrides(self) -> dict:
        """Keys of a vehicle file: the limits and the [flown] table."""
        return {"max_accel_mps2": self.max_accel_mps2, "climb_speed_mps": self.climb_speed_mps,
                "descent_speed_mps": self.descent_speed_mps, "flown": self.flown.to_dict()}


def _smooth(t: np.ndarray, x: np.ndarray, half_s: float) -> np.ndarray:
    i0 = np.searchsorted(t, t - half_s)
    i1 = np.searchsorted(t, t + half_s, side="right")
    cs = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    cnt = (i1 - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (cs[i1] - cs[i0]) / cnt


def _profile(heights: np.ndarray, speeds: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Median speed per height band, monotone non-decreasing with height; ((h, v), ...)."""
    if len(heights) < 10:
        return ()
    top = float(np.nanmax(heights))
    edges = np.arange(0.0, top + BAND_M, BAND_M)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (heights >= a) & (heights < b)
        if m.sum() >= 5:
            out.append((0.5 * (a + b), float(np.median(speeds[m]))))
    if not out:
        return ()
    v = np.maximum.accumulate(np.array([p[1] for p in out]))
    pts = [(float(h), float(max(s, 0.1))) for (h, _), s in zip(out, v)]
    # knots only where the speed changes: the profile interpolates linearly between them
    keep = [pts[0]] + [pts[k] for k in range(1, len(pts) - 1)
                       if abs(pts[k][1] - pts[k - 1][1]) > 0.05 or abs(pts[k + 1][1] - pts[k][1]) > 0.05]
    if len(pts) > 1:
        keep.append(pts[-1])
    return tuple(keep)


def fit_flown(logs: Sequence[FlightLog], segments: Sequence[FlightSegments] | None = None) -> FlownFit:
    """Fit the flown behaviour on ``logs`` (module docstring); InputError when none flew."""
    segs = list(segments) if segments is not None else [segment_flight(lg) for lg in logs]
    ups, downs, g_e, g_t = [], [], 0.0, 0.0
    clh, clv, deh, dev = [], [], [], []
    stops, dwell, accels = [], [], []
    flown_n = 0
    for lg, sg in zip(logs, segs):
        if not sg.flew:
            continue
        flown_n += 1
        t = lg.t_s
        p = lg.power_w
        if sg.spool_up_s is not None:
            ups.append(sg.spool_up_s)
        if sg.spool_down_s is not None:
            downs.append(sg.spool_down_s)
        for ph in sg.of_kind("ground"):
            sl = slice(ph.i0, ph.i1 + 1)
            ok = np.isfinite(p[sl])
            if ok.sum() >= 2:
                g_e += float(np.trapezoid(p[sl][ok], t[sl][ok]))
                g_t += float(t[sl][ok][-1] - t[sl][ok][0])
        v = _smooth(t, lg.vel_enu_mps, 0.5)
        z = lg.pos_enu_m[:, 2]
        z_lift, z_td = z[sg.i_liftoff], z[sg.i_touchdown]
        for ph in sg.of_kind("climb"):
            sl = slice(ph.i0, ph.i1 + 1)
            clh.append(z[sl] - z_lift)
            clv.append(np.abs(v[sl, 2]))
        for ph in sg.of_kind("descent"):
            sl = slice(ph.i0, ph.i1 + 1)
            deh.append(z[sl] - z_td)
            dev.append(np.abs(v[sl, 2]))
        # turn points of the flight's own geometry: did it stop there, and for how long?
        air = slice(sg.i_liftoff, sg.i_touchdown + 1)
        try:
            pts = turn_points(lg.pos_enu_m[air] - np.array([0, 0, z_lift]))
        except InputError:
            continue
        vh = np.hypot(v[:, 0], v[:, 1])
        xy = lg.pos_enu_m[:, :2]
        halts: list[tuple[int, int] | None] = []   # (first, last) still sample at each turn point
        for q in pts[1:-1]:
            near = np.flatnonzero(np.hypot(*(xy[air] - q[:2]).T) < NEAR_M) + sg.i_liftoff
            if len(near) < 2 or math.hypot(*q[:2]) < NEAR_M:
                halts.append(None)   # above the pads: the climb / descent, not a waypoint
                continue
            still = near[vh[near] < STOP_MPS]
            stops.append(len(still) > 0)
            halts.append((int(still[0]), int(still[-1])) if len(still) else None)
            if len(still) >= 2:
                dwell.append(float(t[still[-1]] - t[still[0]]))
        # legs from stop to stop: T = L / v + v / a (accelerate and brake at a) gives the
        # acceleration that makes the playback's leg time the flown one
        v_cmd = lg.commanded_speed_mps
        for k in range(len(halts) - 1):
            h0, h1 = halts[k], halts[k + 1]
            if h0 is None or h1 is None or not v_cmd or h1[0] <= h0[1]:
                continue
            L = math.hypot(*(pts[k + 2][:2] - pts[k + 1][:2]))
            T = float(t[h1[0]] - t[h0[1]])
            if L >= 4 * NEAR_M and T > L / v_cmd:
                accels.append(v_cmd / (T - L / v_cmd))
    if flown_n == 0:
        raise InputError("no flight among the logs (no lift-off and touchdown) to fit the flown behaviour on")
    climb = _profile(np.concatenate(clh) if clh else np.zeros(0), np.concatenate(clv) if clv else np.zeros(0))
    descent = _profile(np.concatenate(deh) if deh else np.zeros(0), np.concatenate(dev) if dev else np.zeros(0))
    stop = bool(stops) and float(np.mean(stops)) >= 0.5
    fb = FlownBehaviour(
        stop_at_waypoints=stop,
        waypoint_dwell_s=float(np.median(dwell)) if stop and dwell else 0.0,
        climb_profile=climb, descent_profile=descent,
        spool_up_s=float(np.median(ups)) if ups else 0.0,
        spool_down_s=float(np.median(downs)) if downs else 0.0,
        spool_power_w=g_e / g_t if g_t > 0 else 0.0,
    )
    return FlownFit(flown=fb,
                    max_accel_mps2=float(np.median(accels)) if accels else 2.0,
                    climb_speed_mps=max((v for _, v in climb), default=3.0),
                    descent_speed_mps=max((v for _, v in descent), default=3.0),
                    n_flights=flown_n)
