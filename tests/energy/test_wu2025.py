"""wu2025-multirotor against hand computations from Table 1 of Wu et al. 2025 (000)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundplanner.energy import induced_velocity_mps, isa_density, make_model

# Table 1 of 000
W, RHO, A, R, OMEGA, S, SIGMA, KAPPA, SFP = 20.0, 1.225, 0.503, 0.4, 300.0, 0.05, 0.012, 0.1, 0.0151
P_PROFILE = SIGMA / 8 * RHO * S * A * OMEGA**3 * R**3               # eq. (10)
P_INDUCED = (1 + KAPPA) * W**1.5 / math.sqrt(2 * RHO * A)           # Zeng et al.: (1 + k) W^1.5 / sqrt(2 rho A)
V0 = math.sqrt(W / (2 * RHO * A))                                    # eq. (7)


def hand_ph(v):
    """eq. (24) corrected, written out from Table 1."""
    mu = v / (OMEGA * R)
    return (P_PROFILE * (1 + 3 * mu**2)
            + P_INDUCED * math.sqrt(math.sqrt(1 + v**4 / (4 * V0**4)) - v**2 / (2 * V0**2))
            + 0.5 * RHO * SFP * v**3)


def test_hover_hand_computation():
    assert P_PROFILE == pytest.approx(79.86, abs=0.005)
    assert P_INDUCED == pytest.approx(88.63, abs=0.005)
    assert V0 == pytest.approx(4.03, abs=0.005)        # Table 1's v0 is eq. (7) rounded
    m = make_model("wu2025-multirotor")                # density at 0 m AMSL = 1.225 = Table 1
    assert m.power_w(0.0, 0.0, 0.0) == pytest.approx(79.86 + 88.63, rel=1e-3)
    assert m.power_w(0.0, 0.0, 0.0) == pytest.approx(P_PROFILE + P_INDUCED, rel=1e-9)
    assert m.hover_induced_velocity_mps(0.0) == pytest.approx(V0)


@pytest.mark.parametrize("v", [5.0, 10.0, 15.0, 20.0, 30.0])
def test_cruise_hand_computation(v):
    m = make_model("wu2025-multirotor")
    assert m.power_w(v, 0.0, 0.0) == pytest.approx(hand_ph(v), rel=1e-3)
    assert m.horizontal_power_w(v, 0.0) == pytest.approx(hand_ph(v), rel=1e-9)


def test_10_mps_value():
    # 79.86 * (1 + 3/144) + 88.63 * 0.3998... + 9.25 = 126.0 W
    assert make_model("wu2025-multirotor").power_w(10.0, 0.0, 0.0) == pytest.approx(126.02, abs=0.05)
    # with Table 1's rounded v0 = 4.03 the hand value moves by < 0.1 %
    v0 = 4.03
    alt = (P_PROFILE * (1 + 3 * (10 / 120) ** 2) + P_INDUCED * math.sqrt(math.sqrt(1 + 1e4 / (4 * v0**4))
           - 100 / (2 * v0**2)) + 0.5 * RHO * SFP * 1000)
    assert make_model("wu2025-multirotor").power_w(10.0, 0.0, 0.0) == pytest.approx(alt, rel=1e-3)


def test_vertical_eq11():
    m = make_model("wu2025-multirotor")
    for vc in (0.0, 1.0, 3.0, 8.0):
        hand = P_PROFILE + W * vc + (1 + KAPPA) * W * (-vc / 2 + math.sqrt(vc**2 / 4 + W / (2 * RHO * A)))
        assert m.vertical_power_w(vc, 0.0) == pytest.approx(hand, rel=1e-12)
    assert m.vertical_power_w(-2.0, 0.0) == 0.0                           # P_v = 0 in descent (000)
    mom = make_model("wu2025-multirotor", {"descent_rule": "momentum"})
    vc = -2.0
    hand = P_PROFILE + W * vc + (1 + KAPPA) * W * (-vc / 2 + math.sqrt(vc**2 / 4 + W / (2 * RHO * A)))
    assert mom.vertical_power_w(vc, 0.0) == pytest.approx(hand)
    assert mom.vertical_power_w(-30.0, 0.0) >= 0.0


def test_eq33_counts_hover_twice():
    eq33 = make_model("wu2025-multirotor", {"combination": "eq33"})
    hover = eq33.power_w(0.0, 0.0, 0.0)
    assert hover == pytest.approx(2 * (P_PROFILE + P_INDUCED), rel=1e-9)
    for vh, vz in ((10.0, 2.0), (20.0, -1.0), (0.0, 3.0)):
        assert eq33.power_w(vh, vz, 0.0) == pytest.approx(hand_ph(vh) + eq33.vertical_power_w(vz, 0.0), rel=1e-9)
    assert make_model("wu2025-multirotor").combination == "single-disc"


def test_single_disc_reduces_to_both_papers_equations():
    m = make_model("wu2025-multirotor")
    eq33 = m.with_params(combination="eq33")
    vc = np.linspace(0, 10, 21)
    assert m.power_w(0.0, vc, 0.0) == pytest.approx(eq33.vertical_power_w(vc, 0.0), rel=1e-9)   # eq. 11
    v = np.linspace(0, 30, 31)
    assert m.power_w(v, 0.0, 0.0) == pytest.approx(eq33.horizontal_power_w(v, 0.0), rel=1e-9)   # eq. 24
    # climbing in forward flight costs more than level, less than level + full eq. (11) increment
    p = m.power_w(12.0, 2.0, 0.0)
    assert m.power_w(12.0, 0.0, 0.0) < p < m.power_w(12.0, 0.0, 0.0) + W * 2.0 + 1e-9
    # descent (rule "zero"): level-flight power
    assert m.power_w(12.0, -3.0, 0.0) == pytest.approx(m.power_w(12.0, 0.0, 0.0))
    mom = m.with_params(descent_rule="momentum")
    assert mom.power_w(12.0, -3.0, 0.0) < m.power_w(12.0, 0.0, 0.0)
    assert mom.power_w(0.0, -30.0, 0.0) >= mom.components_w(0.0, -30.0, 0.0)["profile"] - 1e-9


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 40), st.floats(0, 20), st.floats(0.5, 10))
def test_induced_velocity_solves_glauert(v, vc, v0):
    vi = float(induced_velocity_mps(v, vc, v0))
    assert vi > 0
    assert vi**2 * (v**2 + (vc + vi) ** 2) == pytest.approx(v0**4, rel=1e-9)


def test_eq20_corrected_root():
    """eq. (20) must read v_i^4 + V^2 v_i^2 - v0^4 = 0 (printed v0^2): eq. (21)'s v_i is its root
    and satisfies eq. (19) T = 2 rho A v_i sqrt(V^2 + v_i^2) with T = W."""
    for v in (3.0, 10.0, 25.0):
        vi = V0 * math.sqrt(math.sqrt(1 + v**4 / (4 * V0**4)) - v**2 / (2 * V0**2))
        assert vi**4 + v**2 * vi**2 - V0**4 == pytest.approx(0.0, abs=1e-9)
        assert 2 * RHO * A * vi * math.sqrt(v**2 + vi**2) == pytest.approx(W, rel=1e-12)
        assert abs(vi**4 + v**2 * vi**2 - V0**2) > 1.0      # the printed form is not satisfied


def test_payload_and_altitude():
    m = make_model("wu2025-multirotor")
    m5 = m.with_payload(5 / 9.8)                      # +5 N, section 3.2 of 000
    assert m5.weight_n == pytest.approx(25.0)
    assert m5.mass_kg == pytest.approx(25 / 9.8)
    induced5 = (1 + KAPPA) * 25**1.5 / math.sqrt(2 * RHO * A)
    assert m5.power_w(0.0, 0.0, 0.0) == pytest.approx(P_PROFILE + induced5)
    hi = m.power_w(0.0, 0.0, 2260.0)
    rho = isa_density(2260.0)
    assert hi == pytest.approx(P_PROFILE * rho / RHO + (1 + KAPPA) * W**1.5 / math.sqrt(2 * rho * A))
    fixed = make_model("wu2025-multirotor", {"air_density_kg_m3": 1.225})
    assert fixed.power_w(10.0, 0.0, 2260.0) == pytest.approx(m.power_w(10.0, 0.0, 0.0))


def test_printed_kappa_reading_is_available_and_unphysical():
    p = make_model("wu2025-multirotor", {"kappa_reading": "printed"})
    assert p.power_w(0.0, 0.0, 0.0) == pytest.approx(P_PROFILE + KAPPA * W**1.5 / math.sqrt(2 * RHO * A))
    # momentum theory's ideal induced power W^1.5/sqrt(2 rho A) is a lower bound: kf = 0.1 violates it
    assert KAPPA * W**1.5 / math.sqrt(2 * RHO * A) < W**1.5 / math.sqrt(2 * RHO * A)
