"""SCA with the physical wu2025-multirotor model (beyond the paper), checked independently."""

from __future__ import annotations

import pytest

from groundplanner.planners import corridor as cor
from groundplanner.vehicles import load_vehicle

from .checker import check_route


@pytest.fixture(scope="module")
def physical_route(scenario, corridor):
    sc = scenario.with_order(vehicle=load_vehicle("wu2025-multirotor"))
    return sc, cor.plan(sc, slots=40, corridor=corridor)


def test_sca_route_passes_checker_with_the_physical_energy(physical_route):
    sc, r = physical_route
    figs = check_route(sc, r)                  # energy recomputed with the physical power_w
    assert r.extras["qcp_energy_j"] == pytest.approx(figs["energy_j"], rel=1e-6)
    s = r.extras["sca"]
    assert s["converged"] and s["iterations"] >= s["accepted_steps"] >= 1
    assert s["physical_energy_j"] <= s["start_physical_energy_j"]
    h = s["history_j"]
    assert all(b <= a for a, b in zip(h, h[1:]))          # monotone decrease
    assert "fitted_qcp_energy_j" in r.extras
    import json

    json.dumps({k: v for k, v in r.extras.items() if not k.startswith("_")})   # report.json-able


def test_physical_energy_optimal_time_is_inside_the_window(physical_route):
    """With the physical model energy against time is not monotone: the optimum is interior."""
    _, r = physical_route
    ex = r.extras
    lo, hi = ex["time_window_s"]
    assert lo + 5.0 < ex["energy_optimal_time_s"] < hi - 5.0
    assert ex["energy_optimal_j"] < ex["energy_at_min_time_j"]


def test_sca_refused_for_the_fitted_model(scenario, corridor):
    from groundplanner.errors import InputError

    with pytest.raises(InputError, match="sca"):
        cor.plan(scenario, slots=20, corridor=corridor, sca=True, search=False)
