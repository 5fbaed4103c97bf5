"""A wing-borne turn's speed floor keeps the airspeed at or above the transition speed on every
tangent, so the energy model never flips to rotor-borne power on rounding (it did at random)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from groundplanner.playback.vtol import wing_borne_turn_speed_mps


@settings(max_examples=200, deadline=None)
@given(st.floats(5.0, 30.0), st.floats(0.0, 12.0), st.floats(0.0, 2 * math.pi),
       st.lists(st.floats(0.0, 2 * math.pi), min_size=1, max_size=9))
def test_airspeed_at_the_floor_is_never_below_the_transition_speed(v_t, wind_speed, wind_dir, headings):
    w = wind_speed * np.array([math.cos(wind_dir), math.sin(wind_dir)])
    tangents = [np.array([math.cos(h), math.sin(h), 0.0]) for h in headings]
    v = wing_borne_turn_speed_mps(1.0, v_t, w, tangents)     # a tight turn: the floor decides
    for t in tangents:
        air = np.hypot(v * t[0] - w[0], v * t[1] - w[1])
        if wind_speed < v_t:                                 # a floor exists on every heading
            assert air >= v_t
