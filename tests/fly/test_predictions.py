"""The plan's profile and the energy predictions fly decides on (no vehicle needed)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from groundplanner.errors import InputError
from groundplanner.formats import read_mission
from groundplanner.link.flight import Modes
from groundplanner.link.flight_plan import Predictor, load_plan


@pytest.fixture(scope="module")
def plan(planned):
    _, plan_file, report = planned
    return load_plan(report, read_mission(plan_file))


def test_profile_follows_the_check_from_home_to_the_end(plan, planned):
    import json

    check = json.loads(planned[2].read_text())["check"]
    assert plan.energy_j[0] == 0 and plan.energy_j[-1] == pytest.approx(check["energy_j"])
    assert np.all(np.diff(plan.energy_j) >= 0) and np.all(np.diff(plan.t_s) >= 0)
    assert plan.xyz_m[0] == pytest.approx(plan.home_xyz_m)
    assert plan.length_m == pytest.approx(json.loads(planned[2].read_text())["route_length_m"], rel=0.02)


def test_a_report_of_another_mission_is_refused(planned, tmp_path):
    from dataclasses import replace

    _, plan_file, report = planned
    m = read_mission(plan_file)
    with pytest.raises(InputError, match="checked for"):
        load_plan(report, replace(m, items=m.items[:-1]))


def test_a_headwind_costs_more_and_a_ratio_scales_finish_and_return(plan):
    calm = Predictor(plan)
    head = Predictor(plan)
    # the longest cruise leg (the first may be a short access leg off the pad), flown east
    P = plan.xyz_m
    k = max(range(1, len(P) - 2), key=lambda i: float(np.hypot(*(P[i + 1][:2] - P[i][:2]))))
    leg = P[k + 1] - P[k]
    assert leg[0] > 0
    assert head.set_wind(-3.0, 0.0)                # air moving west: a headwind on it
    mid = 0.5 * (P[k] + P[k + 1])
    a_calm = calm.assess(mid, None, 0.0, 1e9, 10.0)
    a_head = head.assess(mid, None, 0.0, 1e9, 10.0)
    assert a_head.to_finish_j > a_calm.to_finish_j
    # going back (to home or the nearest rally point, as ArduPilot's RTL) the wind is priced at
    # the airspeed |v_ground - wind| along that direction (wing-borne at these speeds)
    v = plan.vehicle
    model = v.energy(plan.payload_kg)
    alt = max(mid[2], plan.home_xyz_m[2] + 15.0) + plan.frame.ground_elevation_m
    _, rx, ry = head.rtl_point(mid)
    e = np.array([rx - mid[0], ry - mid[1]])
    d = float(np.hypot(*e))
    air = np.hypot(*(v.cruise_speed_mps * e / d - np.array([-3.0, 0.0])))
    cruise_head = float(model.power_w(air, 0.0, alt)) * d / v.cruise_speed_mps
    cruise_calm = float(model.power_w(v.cruise_speed_mps, 0.0, alt)) * d / v.cruise_speed_mps
    assert a_head.to_return_j - a_calm.to_return_j == pytest.approx(cruise_head - cruise_calm, rel=0.05)
    scaled = Predictor(plan)
    scaled.on_reached(int(plan.item_index[2]), 1.3 * plan.item_energy_j[int(plan.item_index[2])])
    a = scaled.assess(mid, None, 0.0, 1e9, 10.0)
    assert a.ratio == pytest.approx(1.3)
    assert a.to_finish_j == pytest.approx(1.3 * a_calm.to_finish_j, rel=1e-6)


def test_point_of_no_return_comes_closer_as_energy_runs_short(plan):
    p = Predictor(plan)
    here = plan.xyz_m[1]
    total = plan.energy_total_j
    a_plenty = p.assess(here, None, 0.0, 10 * total, 5.0)
    a_tight = p.assess(here, None, 0.0, 0.8 * total, 5.0)
    a_none = p.assess(here, None, 0.0, 0.0, 5.0)
    assert a_plenty.pnr_in_s is None and not a_plenty.deficit
    assert a_tight.deficit and a_tight.pnr_in_s is not None and 0 < a_tight.pnr_in_s < plan.duration_s
    assert a_none.pnr_passed


def test_mode_numbers_follow_the_autopilot_and_the_frame():
    assert [Modes(3, 2).custom(w) for w in ("AUTO", "RTL", "LAND")] == [3, 6, 9]       # ArduCopter
    assert [Modes(3, 20).custom(w) for w in ("AUTO", "RTL", "LAND")] == [10, 21, 20]   # QuadPlane
    assert [Modes(3, 1).custom(w) for w in ("AUTO", "RTL")] == [10, 11]                # ArduPlane
    px4 = Modes(12, 2)
    assert px4.name(px4.custom("AUTO")) == "AUTO.MISSION" and px4.name(px4.custom("RTL")) == "AUTO.RTL"
    assert px4.set_mode_params("LAND")[:3] == [1.0, 4.0, 6.0]


@pytest.mark.parametrize("cmd", ["fly", "monitor"])
def test_command_help_loads_no_scientific_library(cmd):
    code = ("import sys\nfrom groundplanner.cli import main\ntry:\n    main([%r, '--help'])\nexcept SystemExit:\n"
            "    pass\nprint('LOADED=' + ','.join(m for m in ('numpy', 'scipy', 'pymavlink', 'matplotlib') "
            "if m in sys.modules))") % cmd
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip().splitlines()[-1] == "LOADED=", r.stdout + r.stderr


def test_a_watch_joined_in_flight_takes_the_ratio_from_differences_only(plan):
    p = Predictor(plan, joined_in_flight=True)
    items = [int(i) for i in plan.item_index[1:]]
    e = plan.item_energy_j
    first, later = items[2], items[-2]
    # counting from the join: the energy used before it is unknown, so a cumulative ratio would
    # be optimistic; differences at 1.3 x the plan give 1.3
    p.on_reached(first, 0.0)
    p.on_reached(later, 1.3 * (e[later] - e[first]))
    assert p.assess(plan.xyz_m[-2], None, 0.0, 1e9, 10.0).ratio == pytest.approx(1.3)


def test_a_calibrated_margin_in_the_report_raises_the_bar(planned, tmp_path):
    import json

    _, plan_file, report = planned
    rep = json.loads(report.read_text())
    rep["check"].update(margin_relative_error=0.25, confidence=0.95, margin_source="12 held-out flights",
                        energy_at_confidence_j=1.25 * rep["check"]["energy_j"])
    calibrated = tmp_path / "report.json"
    calibrated.write_text(json.dumps(rep))
    mission = read_mission(plan_file)
    plain, cal = load_plan(report, mission), load_plan(calibrated, mission)
    assert plain.margin_q is None and cal.margin_q == 0.25
    here = plain.xyz_m[1]
    # available just above the nominal need: GO without a calibration, a deficit with it
    need = Predictor(plain).assess(here, None, 0.0, 1e9, 5.0).to_finish_j
    a_plain = Predictor(plain).assess(here, None, 0.0, 1.1 * need, 5.0)
    a_cal = Predictor(cal).assess(here, None, 0.0, 1.1 * need, 5.0)
    assert not a_plain.deficit and a_cal.deficit
    assert a_cal.to_finish_margin_j == pytest.approx(1.25 * a_cal.to_finish_j)
