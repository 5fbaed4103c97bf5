"""li2022-evtol regimes: rotor-borne below the transition speed, wing-borne above (docs/energy.md)."""

import numpy as np
import pytest

from groundplanner.energy import derived_figures, isa_density, make_model


def test_rotor_below_transition_wing_above():
    m = make_model("li2022-evtol")
    assert m.transition_speed_mps == 10.0
    p2 = m.rotor_power_w(100.0)
    for v in (0.0, 1.0, 5.0, 9.99):
        assert m.power_w(v, 0.0, 100.0) == pytest.approx(p2)
    # eq. (2) hand computation at 100 m AMSL
    rho = isa_density(100.0)
    assert p2 == pytest.approx(np.sqrt((6.2 * 9.8) ** 3 / (2 * rho * 1.313 * 0.94)) / 0.5, rel=1e-12)
    for v in (10.0, 12.0, 15.0, 20.0):
        p1 = (0.5 * rho * v**3 * 1.313 * 0.015 + 2 * 0.13 * 6.2**2 * 9.8**2 / (rho * 1.313 * v)) / 0.5
        assert m.power_w(v, 0.0, 100.0) == pytest.approx(p1, rel=1e-12)
    # hover and slow flight are finite: the 1/V term of eq. (1) never sees V = 0
    p = m.power_w(np.linspace(0, 20, 201), 0.0, 10.0)
    assert np.all(np.isfinite(p)) and np.all(p > 0)


def test_transition_speed_is_a_parameter():
    m = make_model("li2022-evtol", {"transition_speed_mps": 6.0})
    assert m.power_w(7.0, 0.0, 0.0) < m.rotor_power_w(0.0)
    assert make_model("li2022-evtol").power_w(7.0, 0.0, 0.0) == pytest.approx(m.rotor_power_w(0.0))


def test_vertical_speed_rules():
    m = make_model("li2022-evtol")
    p2 = m.rotor_power_w(50.0)
    # rotor-borne: eq. (2) for climb and descent as the paper uses it (take-off and landing alike)
    assert m.power_w(0.0, 5.0, 50.0) == pytest.approx(p2)
    assert m.power_w(0.0, -5.0, 50.0) == pytest.approx(p2)
    # optional climb work on the rotors
    mc = make_model("li2022-evtol", {"rotor_climb_work": True})
    assert mc.power_w(0.0, 2.0, 50.0) == pytest.approx(p2 + 6.2 * 9.8 * 2.0 / 0.5)
    assert mc.power_w(0.0, -2.0, 50.0) == pytest.approx(p2)
    # wing-borne climb adds M g v_z / eta; descent lowers power but never below zero
    p1 = m.power_w(15.0, 0.0, 50.0)
    assert m.power_w(15.0, 1.0, 50.0) == pytest.approx(p1 + 6.2 * 9.8 / 0.5)
    assert m.power_w(15.0, -0.5, 50.0) == pytest.approx(p1 - 6.2 * 9.8 * 0.5 / 0.5)
    assert m.power_w(15.0, -10.0, 50.0) == 0.0
    off = make_model("li2022-evtol", {"wing_climb_work": False})
    assert off.power_w(15.0, 1.0, 50.0) == pytest.approx(p1)


def test_vectorised_and_scalar():
    m = make_model("li2022-evtol")
    vh = np.array([0.0, 5.0, 12.0, 15.0])
    vz = np.array([2.0, 0.0, 0.0, -1.0])
    p = m.power_w(vh, vz, 10.0)
    assert p.shape == (4,)
    assert [m.power_w(float(a), float(b), 10.0) for a, b in zip(vh, vz)] == pytest.approx(list(p))
    assert isinstance(m.power_w(15.0, 0.0, 10.0), float)


def test_payload_is_added_mass():
    m = make_model("li2022-evtol")
    m2 = m.with_payload(1.0)
    assert m2.mass_kg == pytest.approx(7.2) and m2.payload_kg == 1.0
    assert m2.rotor_power_w(0.0) == pytest.approx(m.rotor_power_w(0.0) * (7.2 / 6.2) ** 1.5)
    assert m2.with_payload(0.0).mass_kg == pytest.approx(6.2)  # replaces, not adds
    assert make_model("li2022-evtol", {"payload_kg": 1.0}).mass_kg == pytest.approx(7.2)


def test_min_power_and_max_range_speed_analytic():
    """eq. (1): dP/dV = 0 at V^4 = 4 k M^2 g^2 / (3 rho^2 S^2 C_D0); d(P/V)/dV = 0 without the 3."""
    m = make_model("li2022-evtol")
    rho = isa_density(10.0)
    base = 4 * 0.13 * 6.2**2 * 9.8**2 / (rho**2 * 1.313**2 * 0.015)
    f = derived_figures(m, 10.0)
    assert f["min_power_speed_mps"] == pytest.approx((base / 3) ** 0.25, rel=1e-4)
    assert f["max_range_speed_mps"] == pytest.approx(base**0.25, rel=1e-4)
    assert f["max_range_speed_mps"] == pytest.approx(15.0, abs=0.1)  # the paper's V_C is the max-range speed
    assert f["hover_power_w"] == pytest.approx(m.rotor_power_w(10.0))
    assert f["climb_power_w"] == pytest.approx(m.rotor_power_w(10.0))
    head = derived_figures(m, 10.0, 3.0)
    assert head["max_range_speed_mps"] > f["max_range_speed_mps"]
    assert head["max_range_energy_per_m_j"] > f["max_range_energy_per_m_j"]
    tail = derived_figures(m, 10.0, -3.0)
    assert tail["max_range_speed_mps"] < f["max_range_speed_mps"]
    assert tail["max_range_energy_per_m_j"] < f["max_range_energy_per_m_j"]


def test_to_dict_round_trip():
    m = make_model("li2022-evtol", {"payload_kg": 0.5, "kappa": 0.9})
    d = m.to_dict()
    assert d["name"] == "li2022-evtol" and d["payload_kg"] == 0.5 and d["params"]["kappa"] == 0.9
    again = make_model("li2022-evtol", {**d["params"], "payload_kg": d["payload_kg"]})
    assert again == m
