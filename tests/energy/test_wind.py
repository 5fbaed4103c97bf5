"""Wind (beyond both papers): power at the airspeed, progress at the ground speed.

Acceptance (issue 3): ground speed held at the model's maximum-range speed and a wind slower than
that speed minus the minimum-power speed: a headwind leg costs more than the same leg downwind,
and a closed square loop costs at least as much as in still air.
"""

import numpy as np
import pytest

from groundplanner.energy import Wind, cruise_energy_j, derived_figures, make_model

ALT = 50.0
LEG_M = 1000.0
DIRS = {"N": (0.0, 1.0), "E": (1.0, 0.0), "S": (0.0, -1.0), "W": (-1.0, 0.0)}


@pytest.mark.parametrize("name", ["li2022-evtol", "wu2025-multirotor"])
@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.95])
@pytest.mark.parametrize("from_deg", [0.0, 90.0, 225.0, 300.0])
def test_headwind_downwind_and_square_loop(name, fraction, from_deg):
    m = make_model(name)
    f = derived_figures(m, ALT)
    vg = f["max_range_speed_mps"]
    w_max = f["max_range_speed_mps"] - f["min_power_speed_mps"]
    assert w_max > 0
    wind = Wind.steady(fraction * w_max, from_deg)
    wv = wind.vector_mps(0.0)
    into = -wv / np.linalg.norm(wv)         # flying into the wind (towards where it comes from)
    head = cruise_energy_j(m, LEG_M, vg, ALT, into, wind)
    down = cruise_energy_j(m, LEG_M, vg, ALT, -into, wind)
    assert head > down
    still = cruise_energy_j(m, LEG_M, vg, ALT)
    loop = sum(cruise_energy_j(m, LEG_M, vg, ALT, d, wind) for d in DIRS.values())
    assert loop >= 4 * still
    assert loop > 4 * still                 # strictly, for a non-zero wind


def test_calm_and_airspeed():
    m = make_model("wu2025-multirotor")
    e = cruise_energy_j(m, 500.0, 12.0, 0.0)
    assert e == pytest.approx(m.power_w(12.0, 0.0, 0.0) * 500.0 / 12.0)
    assert cruise_energy_j(m, 500.0, 12.0, 0.0, (1, 0), Wind.calm()) == pytest.approx(e)
    # 4 m/s from the north = air moving south; flying north at 12 m/s -> airspeed 16 m/s
    w = Wind.steady(4.0, 0.0)
    assert cruise_energy_j(m, 500.0, 12.0, 0.0, (0, 1), w) == pytest.approx(m.power_w(16.0, 0.0, 0.0) * 500 / 12)
    assert cruise_energy_j(m, 500.0, 12.0, 0.0, (0, -1), w) == pytest.approx(m.power_w(8.0, 0.0, 0.0) * 500 / 12)
    # crosswind: airspeed sqrt(12^2 + 4^2)
    assert cruise_energy_j(m, 500.0, 12.0, 0.0, (1, 0), w) == pytest.approx(
        m.power_w(np.hypot(12, 4), 0.0, 0.0) * 500 / 12)


def test_wind_profile_height():
    m = make_model("wu2025-multirotor")
    w = Wind(((0.0, 0.0, 0.0), (100.0, 8.0, 0.0)))
    low = cruise_energy_j(m, 500.0, 12.0, 0.0, (0, 1), w, height_m=0.0)
    mid = cruise_energy_j(m, 500.0, 12.0, 0.0, (0, 1), w, height_m=50.0)
    assert mid == pytest.approx(m.power_w(16.0, 0.0, 0.0) * 500 / 12)
    assert low < mid


def test_wind_needs_track():
    with pytest.raises(ValueError, match="track_dir"):
        cruise_energy_j(make_model("wu2025-multirotor"), 100.0, 10.0, 0.0, None, Wind.steady(3.0, 0.0))
    with pytest.raises(ValueError, match="ground_speed"):
        cruise_energy_j(make_model("wu2025-multirotor"), 100.0, 0.0, 0.0)


def test_payload_changes_figures():
    m = make_model("wu2025-multirotor")
    f0 = derived_figures(m, 0.0)
    f1 = derived_figures(m.with_payload(1.0), 0.0)
    assert f1["hover_power_w"] > f0["hover_power_w"]
    assert f1["min_power_speed_mps"] > f0["min_power_speed_mps"]
    assert f1["max_range_energy_per_m_j"] > f0["max_range_energy_per_m_j"]
