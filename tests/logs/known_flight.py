"""One known flight, written by the tests in each log format and read back.

The vehicle is armed from t = 2 s to t = 38 s of a 40 s log (5 Hz), flies at a constant ENU
ground velocity from the first fix, in a steady wind, on a battery whose voltage sags and whose
current oscillates; a 4-item mission is carried where the format can carry one.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import trapezoid

from groundplanner.frame import LocalFrame

LAT0, LON0, AMSL0 = 40.4406, -79.9959, 280.0
VEL = np.array([4.0, 3.0, 0.5])            # ENU m/s
WIND = np.array([2.0, -1.0, 0.0])          # air mass over ground, ENU m/s
T_ON, T_OFF, T_END = 2.0, 38.0, 40.0
DT = 0.2
BOOT_US = 5_000_000                        # the log clock at t = 0
UNIX0 = 1_760_000_000.0

MISSION = [  # (command, lat, lon, rel alt)
    (22, 0.0, 0.0, 20.0),
    (16, 40.4410, -79.9950, 20.0),
    (16, 40.4415, -79.9940, 25.0),
    (21, 40.4415, -79.9940, 0.0),
]


def times() -> np.ndarray:
    return np.round(np.arange(0.0, T_END + DT / 2, DT), 6)


def volts(t):
    return 24.0 - 0.02 * t


def amps(t):
    return 12.0 + 4.0 * np.sin(0.5 * t)


def truth():
    """t (N,), lat, lon, amsl (N,), pos ENU (N, 3) from the first fix."""
    t = times()
    pos = t[:, None] * VEL[None, :]
    frame = LocalFrame(LAT0, LON0)
    lat, lon = frame.to_wgs84(pos[:, 0], pos[:, 1])
    return t, np.asarray(lat), np.asarray(lon), AMSL0 + pos[:, 2], pos


def energy_j() -> float:
    """∫V·I dt over the motors-on interval, at the logged samples."""
    t = times()
    on = (t >= T_ON) & (t <= T_OFF)
    return float(trapezoid(volts(t[on]) * amps(t[on]), t[on]))
