"""Issue 13: corridor plans the vehicle can fly -- vertical limits, a deterministic minimum time,
--fill-time, no crawling speed commands, SCA non-convergence seen, and the planner and the
playback agreeing on the mission items built from the plan."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from groundplanner.pipeline import plan_scenario
from groundplanner.planners import corridor as cor
from groundplanner.planners.zones.synthetic import synthetic_city
from groundplanner.scenario import load_mission
from groundplanner.scenario.model import Building, Pad
from groundplanner.vehicles import load_vehicle

from .checker import check_route, qcp_span

CHANGE_SPEED = 178


def city(n: int = 20, seed: int = 1, T: float = 120.0):
    """A synthetic district of n buildings (5 m clearances), wu2025-multirotor (3 / 2 m/s)."""
    side = int(np.ceil(np.sqrt(n))) * 50.0
    s, g = (30.0, 30.0), (side - 50.0, side - 90.0)
    polys, hts, area = synthetic_city(n, seed=seed, keep_free=[s, g])
    base = load_mission("li2022-urban")
    b = tuple(Building(id=str(k), footprint=p, height_m=float(h), index=k) for k, (p, h) in enumerate(zip(polys, hts)))
    sc = dataclasses.replace(base, name=f"city-{n}", buildings=b, flight_area=area)
    return sc.with_order(pickup=Pad(*s), dropoff=Pad(*g), vehicle=load_vehicle("wu2025-multirotor"),
                         clearance_h_m=5.0, clearance_v_m=5.0, mission_time_s=T, planner="corridor")


def _slot_velocities(route):
    i0, i1 = qcp_span(route)
    P, t = route.points_m[i0:i1 + 1], route.time_s[i0:i1 + 1]
    return np.diff(P, axis=0) / np.diff(t)[:, None], np.diff(t)


def test_tight_vertical_limits_are_kept():
    """The QCP carries the vehicle's climb / descent speeds and vertical acceleration: with a
    climb of 1 m/s and a vertical acceleration of 0.3 m/s^2 over a city of tall buildings the
    profile never exceeds them (the landed code flew 11.8 m/s climbs for a 3 m/s vehicle)."""
    sc = city(20, seed=3, T=200.0)
    veh = dataclasses.replace(sc.vehicle, climb_speed_mps=1.0, descent_speed_mps=0.8,
                              max_vertical_accel_mps2=0.3)
    sc = sc.with_order(vehicle=veh)
    r = cor.plan(sc, slots=20, fill_time="paper")
    figs = check_route(sc, r)
    u, dt = _slot_velocities(r)
    assert u[:, 2].max() <= 1.0 + 1e-4 and -u[:, 2].min() <= 0.8 + 1e-4
    duz = np.abs(np.diff(np.concatenate([[0.0], u[:, 2]]))) / dt
    assert duz.max() <= 0.3 + 1e-3
    assert figs["peak_climb_mps"] > 0.5           # it does climb (the limit is what binds)


def test_minimum_time_is_deterministic_and_independent_of_the_mission_time():
    from groundplanner.planners.corridor import planner as cp

    sc = city(20, seed=1)
    figs = []
    for T in (60.0, 90.0, 60.0):
        cp._MIN_TIME_CACHE.clear()          # searched afresh every time, not remembered
        figs.append(cor.plan(sc, slots=20, mission_time_s=T, search=False, sca=False).extras["min_feasible_time_s"])
    assert max(figs) - min(figs) < 0.05, figs
    t_min = figs[0]
    with pytest.raises(Exception, match=rf"minimum feasible time {t_min:.1f} s"):
        cor.plan(sc, slots=20, mission_time_s=t_min - 1.0, search=False, sca=False)


@pytest.fixture(scope="module")
def fills():
    sc = city(20, seed=1)
    t_opt = cor.plan(sc, slots=20, mission_time_s=200.0, sca=False).extras["energy_optimal_time_s"]
    T = 2.0 * t_opt
    return sc, t_opt, T, {m: cor.plan(sc, slots=20, mission_time_s=T, fill_time=m, sca=False)
                          for m in ("pad", "hover", "early", "paper")}


def test_fill_time_modes(fills):
    sc, t_opt, T, r = fills
    for m, route in r.items():
        check_route(sc, route)
    pad, hover, early, paper = r["pad"], r["hover"], r["early"], r["paper"]
    # pad: wait on the pickup pad (motors stopped, 0 J), fly the energy-optimal profile, arrive at T
    assert pad.roles[:2] == ("pickup", "pickup") and pad.time_s[1] == pytest.approx(T - t_opt, abs=0.6)
    assert pad.extras["fill_time"]["pad_wait_energy_j"] == 0.0 and pad.time_s[-1] == pytest.approx(T)
    # hover: the same flight, then hover at the end point: priced at the hover power
    assert hover.extras["fill_time"]["hover_energy_j"] > 0
    assert hover.energy_j == pytest.approx(pad.energy_j + hover.extras["fill_time"]["hover_energy_j"], rel=1e-6)
    # early: the same flight, arriving early
    assert early.time_s[-1] == pytest.approx(t_opt, abs=0.6) and early.energy_j == pytest.approx(pad.energy_j)
    # paper: Wu et al.'s fixed-time QCP fills T with the flight itself, slowly, at a higher cost
    assert paper.extras["leg_time_s"] > 1.5 * pad.extras["leg_time_s"]
    assert paper.energy_j > pad.energy_j


def _agreement(res):
    p = res.report["playback_vs_planner"]
    return abs(p["energy_diff_pct"]), abs(p["duration_diff_pct"])


def test_bundled_mission_planner_and_playback_agree():
    res = plan_scenario(load_mission("wu2025-corridor"), planner="corridor", planner_options={"slots": 20})
    assert res.verdict == "GO"
    e, t = _agreement(res)
    assert e < 3.0 and t < 3.0, res.report["playback_vs_planner"]


@pytest.fixture(scope="module")
def city_times():
    sc = city(20, seed=1)
    return sc, cor.plan(sc, slots=20, mission_time_s=200.0, sca=False).extras


@pytest.mark.parametrize("which", ["min", "opt", "2x", "2x-hover", "2x-early"])
def test_city_planner_and_playback_agree(which, city_times):
    sc, ex = city_times
    T = {"min": math.ceil(ex["min_feasible_time_s"] * 10) / 10, "opt": ex["energy_optimal_time_s"]}.get(
        which, 2.0 * ex["energy_optimal_time_s"])
    fill = which.split("-")[1] if "-" in which else "pad"
    res = plan_scenario(sc.with_order(mission_time_s=T), planner="corridor",
                        planner_options={"slots": 20, "fill_time": fill})
    if fill == "hover":
        # the hover is a hold in the mission (NAV_WAYPOINT param1), flown and priced by the playback
        assert any(it.command == 16 and it.param1 > 0.4 * T for it in res.mission.items)
    assert res.verdict == "GO"
    e, t = _agreement(res)
    assert e < 3.0 and t < 3.0, res.report["playback_vs_planner"]
    # never a crawling speed command
    v = [it.param2 for it in res.mission.items if it.command == CHANGE_SPEED]
    assert v and min(v) >= sc.vehicle.min_speed_mps - 1e-9
    # the vertical speeds of the planned profile are the vehicle's
    u, _ = _slot_velocities(res.route)
    assert u[:, 2].max() <= sc.vehicle.climb_speed_mps + 1e-4
    assert -u[:, 2].min() <= sc.vehicle.descent_speed_mps + 1e-4
    assert res.report["vehicle"]["climb_speed_mps"] == 3.0 and res.report["vehicle"]["descent_speed_mps"] == 2.0
    assert all("time_s" in p and "z_m" in p for p in res.report["route"])


def test_sca_not_converged_is_a_warning_in_the_report(monkeypatch, caplog):
    """The landed code left ``sca.converged: false`` in report.json unseen."""
    from groundplanner.planners.corridor import sca as sca_mod

    real = sca_mod.sca_solve
    monkeypatch.setattr(sca_mod, "sca_solve", lambda *a, **k: real(*a, **{**k, "max_iter": 1}))
    with caplog.at_level("WARNING"):
        res = plan_scenario(city(20, seed=1), planner="corridor", planner_options={"slots": 20}, check=False)
    assert res.report["planner_extras"]["sca"]["converged"] is False
    assert any("SCA did not converge" in w for w in res.report["planner_extras"]["warnings"])
    assert any("SCA did not converge" in r.getMessage() for r in caplog.records)


def test_new_vehicle_fields(tmp_path):
    from groundplanner.errors import InputError
    from groundplanner.vehicles import load_vehicle as lv

    v = lv("wu2025-multirotor")
    assert v.min_speed_mps == 1.0 and v.vertical_accel_mps2 == 2.0
    v = lv("wu2025-multirotor", {"max_vertical_accel_mps2": 1.0, "min_speed_mps": 0.5})
    assert v.vertical_accel_mps2 == 1.0 and v.min_speed_mps == 0.5
    assert lv("li2022-evtol").vertical_accel_mps2 == lv("li2022-evtol").max_accel_mps2   # default
    with pytest.raises(InputError, match="min_speed_mps"):
        lv("wu2025-multirotor", {"min_speed_mps": 50.0})
