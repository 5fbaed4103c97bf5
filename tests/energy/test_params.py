"""Invalid parameters raise InputError naming the parameter; ISA eqs. (3)-(4)."""

import math

import numpy as np
import pytest

from groundplanner.energy import MODEL_NAMES, isa_density, isa_temperature_k, make_model, vertical_energy_j
from groundplanner.energy.base import EnergyModel
from groundplanner.errors import InputError


@pytest.mark.parametrize("name,param,value", [
    ("li2022-evtol", "empty_mass_kg", -1.0),
    ("li2022-evtol", "empty_mass_kg", 0.0),
    ("li2022-evtol", "disc_area_m2", 0.0),
    ("li2022-evtol", "eta_p", 0.0),
    ("li2022-evtol", "eta_m", 1.2),
    ("li2022-evtol", "eta_esc", -0.5),
    ("li2022-evtol", "kappa", 0.0),
    ("li2022-evtol", "transition_speed_mps", 0.0),   # eq. (1) undefined at V = 0
    ("li2022-evtol", "cruise_speed_mps", float("nan")),
    ("li2022-evtol", "cd0", "0.015"),
    ("li2022-evtol", "wing_climb_work", "yes"),
    ("li2022-evtol", "air_density_kg_m3", 0.0),
    ("wu2025-multirotor", "empty_weight_n", -20.0),
    ("wu2025-multirotor", "disc_area_m2", 0.0),
    ("wu2025-multirotor", "omega_rad_s", float("inf")),
    ("wu2025-multirotor", "kappa", -0.1),
    ("wu2025-multirotor", "combination", "sum"),
    ("wu2025-multirotor", "descent_rule", "windmill"),
    ("wu2025-fitted", "disc_area_m2", 0.0),
    ("wu2025-fitted", "c0_h", float("nan")),
    ("wu2025-fitted", "c2_v", -0.1),
    ("wu2025-fitted", "fit_samples", 2),
    ("wu2025-fitted", "fit_v_h_max_mps", 0.0),
])
def test_invalid_parameter_named(name, param, value):
    with pytest.raises(InputError, match=f"parameter '{param}'") as err:
        make_model(name, {param: value})
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_unknown_parameter_and_payload(name):
    with pytest.raises(InputError, match="unknown parameter 'wingspan'"):
        make_model(name, {"wingspan": 2.0})
    with pytest.raises(InputError, match="payload_kg"):
        make_model(name).with_payload(-1.0)
    with pytest.raises(InputError, match="payload_kg"):
        make_model(name, {"payload_kg": float("nan")})


def test_unknown_model():
    with pytest.raises(InputError, match="unknown energy model 'x'"):
        make_model("x")
    with pytest.raises(InputError, match="mapping"):
        make_model("li2022-evtol", [("kappa", 0.9)])


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_protocol_and_bad_speeds(name):
    m = make_model(name)
    assert isinstance(m, EnergyModel)
    assert m.name == name
    d = m.to_dict()
    assert d["name"] == name and d["payload_kg"] == 0.0 and d["mass_kg"] == pytest.approx(m.mass_kg)
    with pytest.raises(InputError, match="v_h_mps"):
        m.power_w(-1.0, 0.0, 0.0)
    with pytest.raises(InputError, match="finite"):
        m.power_w(float("nan"), 0.0, 0.0)
    p = m.power_w(np.linspace(0, 20, 11)[:, None], np.linspace(-5, 5, 3)[None, :], 100.0)
    assert p.shape == (11, 3) and np.all(np.isfinite(p)) and np.all(p >= 0)
    assert vertical_energy_j(m, 10.0, 60.0, 3.0) > 0
    with pytest.raises(InputError, match="v_z_mps"):
        vertical_energy_j(m, 10.0, 60.0, 0.0)


def test_isa_eqs_3_4():
    assert isa_temperature_k(0.0) == 288.15
    assert isa_temperature_k(1000.0) == pytest.approx(281.65)
    assert isa_density(0.0) == 1.225
    exponent = -9.8 / (-0.0065 * 287.05287) - 1
    assert exponent == pytest.approx(4.2523, abs=1e-4)
    assert isa_density(2260.0) == pytest.approx(1.225 * ((288.15 - 0.0065 * 2260) / 288.15) ** exponent)
    assert isa_density(2260.0) == pytest.approx(0.9806, abs=1e-4)  # standard ISA: 0.9807
    h = np.array([0.0, 500.0, 3000.0])
    assert np.all(np.diff(isa_density(h)) < 0)
    for bad in (11000.0, 20000.0, -5000.0, math.nan):
        with pytest.raises(InputError, match="altitude_amsl_m"):
            isa_density(bad)
    with pytest.raises(InputError, match="altitude_amsl_m"):
        make_model("li2022-evtol").power_w(15.0, 0.0, 12000.0)
