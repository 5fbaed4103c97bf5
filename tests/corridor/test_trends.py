"""The paper's trends on wu2025-corridor (Wu et al. 2025, section 3.2-3.3, Figure 14)."""

from __future__ import annotations

import numpy as np
import pytest

from groundplanner.planners import corridor as cor

TIMES_S = (300.0, 325.0, 350.0, 375.0, 400.0)
PAYLOADS_N = (0.0, 5.0, 10.0)


@pytest.fixture(scope="module")
def grid(scenario, corridor):
    g = scenario.vehicle.energy().mass_kg * 0 + 9.8     # the model's g (W = 20 N <-> 2.04 kg)
    out = {}
    for w in PAYLOADS_N:
        sc = scenario.with_order(payload_kg=w / g)
        for T in TIMES_S:
            out[w, T] = cor.plan(sc, slots=50, mission_time_s=T, corridor=corridor, search=False, fill_time="paper", accel_fraction=1.0)
    return out


def test_energy_rises_with_time_and_payload(grid):
    E = np.array([[grid[w, T].energy_j for T in TIMES_S] for w in PAYLOADS_N])
    assert np.all(np.diff(E, axis=1) > 0), E          # Figure 14: rises with mission time
    assert np.all(np.diff(E, axis=0) > 0), E          # ... and with payload


def test_optimised_beats_constant_speed_most_at_short_times(grid):
    saving = np.array([grid[0.0, T].extras["constant_speed_baseline_j"] - grid[0.0, T].extras["qcp_energy_j"]
                       for T in TIMES_S])
    assert np.all(saving > 0), saving                  # the yellow line lies above
    assert saving[0] == saving.max() and saving[0] > saving[-1], saving


def test_algorithm2_min_time_below_350_with_less_energy(scenario, corridor):
    r = cor.plan(scenario, slots=50, mission_time_s=350.0, corridor=corridor, fill_time="paper", accel_fraction=1.0)
    ex = r.extras
    assert ex["min_feasible_time_s"] < 350.0
    assert ex["energy_at_min_time_j"] < r.energy_j
    # the energy-optimal time of the window is at its low end: with the fitted model energy
    # rises with time except within a few seconds of T_min, where the forced high speeds cost
    # more than the hover power saved (E(T) is not exactly monotone, unlike the paper's claim)
    assert ex["energy_optimal_j"] <= ex["energy_at_min_time_j"] + 1e-6
    t_min, t_opt = ex["min_feasible_time_s"], ex["energy_optimal_time_s"]
    assert t_min <= t_opt < t_min + 0.1 * (350.0 - t_min)
    curve = np.array(ex["energy_vs_time"])
    late = curve[curve[:, 0] >= t_opt]
    assert np.all(np.diff(late[:, 1]) > 0)
