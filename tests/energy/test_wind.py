"""Wind (beyond both papers): power at the airspeed, progress at the ground speed.

Acceptance (issue 3): ground speed held at the model's maximum-range speed and a wind slower than
that speed minus the minimum-power speed: a headwind leg costs more than the same leg downwind,
and a closed square loop costs at least as much as in still air.
"""

from pathlib import Path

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


def test_unsorted_layers_are_sorted_and_duplicate_heights_refused(tmp_path):
    from groundplanner.errors import InputError
    from groundplanner.scenario import load_order

    a = Wind(((50.0, 12.0, 90.0), (0.0, 2.0, 300.0), (20.0, 8.0, 180.0)))
    b = Wind(((0.0, 2.0, 300.0), (20.0, 8.0, 180.0), (50.0, 12.0, 90.0)))
    assert a.layers == b.layers
    for z in (0.0, 10.0, 35.0, 80.0):
        assert np.allclose(a.vector_mps(z), b.vector_mps(z))
    with pytest.raises(InputError) as e:
        Wind(((0.0, 2.0, 300.0), (10.0, 4.0, 90.0), (10.0, 12.0, 200.0)))
    assert "same height 10 m" in str(e.value)
    # in an order file: the field is named, the message is a sentence
    base = Path(__file__).resolve().parents[2] / "missions" / "li2022-urban" / "order.toml"
    text = base.read_text().replace('buildings = "buildings.geojson"', f'buildings = "{base.parent / "buildings.geojson"}"')
    text += "\n[wind]\nlayers = [[0.0, 2.0, 300.0], [10.0, 4.0, 90.0], [10.0, 12.0, 200.0]]\n"
    p = tmp_path / "order.toml"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        load_order(p)
    msg = str(e.value)
    assert "[wind].layers: two wind layers are at the same height 10 m" in msg


@pytest.mark.parametrize("speed_mps,from_deg", [(10.0, 270.0), (15.0, 270.0), (20.0, 270.0), (10.0, 90.0)])
def test_planner_prices_the_wind_as_the_playback_flies_it(speed_mps, from_deg):
    """li2022-urban (a VTOL with a 20 m/s maximum airspeed) in winds up to that limit: the
    planner's energy is the playback's within 3 % (vertical columns at the airspeed of the wind
    they hold against, headwind legs at the ground speed the maximum airspeed leaves)."""
    from groundplanner.pipeline import compare_with_playback, plan_scenario
    from groundplanner.scenario import load_mission

    sc = load_mission("li2022-urban").with_order(wind=Wind.steady(speed_mps, from_deg))
    res = plan_scenario(sc, planner_options={"flight_height_m": 10.0})
    assert res.verdict == "GO"
    assert abs(compare_with_playback(res)["energy_diff_pct"]) < 3.0


@pytest.mark.parametrize("layers", [
    ((0.0, 10.0, 0.0),),                                          # crosswind, every zone (60 m chosen)
    ((50.0, 12.0, 90.0), (0.0, 2.0, 300.0), (20.0, 8.0, 180.0)),   # given unsorted
    ((0.0, 2.0, 300.0), (10.0, 4.0, 90.0), (10.5, 12.0, 200.0), (60.0, 8.0, 180.0)),  # a shear at 10 m
])
def test_planner_prices_layered_and_cross_winds_as_flown(layers):
    """Any layering: the columns' ramps in the wind where they happen (a climb accelerates at
    its bottom), horizontal ramps along the stretch they take (not a pad's access leg)."""
    from groundplanner.pipeline import compare_with_playback, plan_scenario
    from groundplanner.scenario import load_mission

    res = plan_scenario(load_mission("li2022-urban").with_order(wind=Wind(layers)))
    assert res.verdict == "GO"
    assert abs(compare_with_playback(res)["energy_diff_pct"]) < 3.0


@pytest.mark.parametrize("speed_mps", [25.0, 40.0])
def test_wind_beyond_the_vehicle_is_refused_with_the_reason(speed_mps):
    from groundplanner.errors import InfeasibleError
    from groundplanner.planners import zones
    from groundplanner.scenario import load_mission

    sc = load_mission("li2022-urban").with_order(wind=Wind.steady(speed_mps, 270.0))
    with pytest.raises(InfeasibleError) as e:
        zones.plan(sc)
    msg = str(e.value)
    assert f"{speed_mps:.1f} m/s" in msg and "maximum airspeed of 20 m/s" in msg


@pytest.mark.parametrize("layer,needle", [("[0.0, nan, 300.0]", "must be finite numbers"),
                                          ("[0.0, inf, 300.0]", "must be finite numbers"),
                                          ('[0.0, "x", 300.0]', "must be three numbers")])
def test_a_bad_wind_layer_names_the_file_and_field_in_a_sentence(tmp_path, layer, needle):
    from groundplanner.errors import InputError
    from groundplanner.scenario import load_order

    base = Path(__file__).resolve().parents[2] / "missions" / "li2022-urban" / "order.toml"
    text = base.read_text().replace('buildings = "buildings.geojson"', f'buildings = "{base.parent / "buildings.geojson"}"')
    p = tmp_path / "order.toml"
    p.write_text(text + f"\n[wind]\nlayers = [{layer}, [10.0, 4.0, 90.0]]\n")
    with pytest.raises(InputError) as e:
        load_order(p)
    msg = str(e.value)
    assert str(p) in msg and "[wind].layers" in msg and needle in msg and "[" + "0.0," not in msg
