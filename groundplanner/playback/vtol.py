"""VTOL transitions: how a VTOL flies once DO_VTOL_TRANSITION has made it wing-borne.

MAVLink MAV_CMD_DO_VTOL_TRANSITION param1 = MAV_VTOL_STATE (3 multicopter, 4 fixed wing). Rotor-
borne (a multirotor, or a VTOL in multicopter state) the simulator turns at a_lat =
max_accel_mps2; wing-borne a plane banks: a_lat = g tan(bank), ArduPlane's default roll limit
LIM_ROLL_CD = 45 deg, and it never slows below the ground speed that keeps its AIRSPEED at the
transition speed along the turn - it widens the turn instead (in a tailwind that floor is a
higher ground speed than in still air).
"""

from __future__ import annotations

import math

import numpy as np

G_MPS2 = 9.80665
FW_BANK_DEG = 45.0   # ArduPlane LIM_ROLL_CD default

#: MAV_VTOL_STATE_FW
STATE_FW = 4


def state_after_transition(param1: float) -> str:
    """'fw' or 'mc': the state a DO_VTOL_TRANSITION item leaves the vehicle in."""
    return "fw" if int(param1) == STATE_FW else "mc"


def wing_borne_turn_speed_mps(r_m: float, transition_speed_mps: float, wind_xy_mps: np.ndarray,
                              tangents: list[np.ndarray]) -> float:
    """Speed limit (ground speed, m/s) on a turn of radius r_m flown wing-borne: the banked
    turn's sqrt(g tan(bank) r), but never below the ground speed that holds the airspeed at
    transition_speed_mps along every unit tangent (3,) given, in the wind (2,) there."""
    v_t = float(transition_speed_mps)
    floor = v_t
    w = np.asarray(wind_xy_mps, dtype=float)
    if v_t > 0:
        for t in tangents:
            h = math.hypot(t[0], t[1])
            if h < 1e-9:
                continue
            ew = (t[0] * w[0] + t[1] * w[1]) / h
            disc = v_t * v_t - float(w[0] ** 2 + w[1] ** 2) + ew * ew
            if disc >= 0:
                floor = max(floor, ew + math.sqrt(disc))
    # At exactly the transition airspeed the energy model's switch (wing-borne at v >= v_t) fell
    # on either side by rounding, a 545 W / 144 W coin toss on a VTOL. Hold the floor a hair above
    # it: a plane in fixed-wing state widens the turn to keep its wing-borne airspeed.
    floor *= 1.0 + 1e-9
    return max(math.sqrt(G_MPS2 * math.tan(math.radians(FW_BANK_DEG)) * r_m), floor)
