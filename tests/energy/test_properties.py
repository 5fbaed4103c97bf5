"""Properties over the whole input range the playback can feed (hypothesis)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundplanner.energy import MODEL_NAMES, make_model

MODELS = {n: make_model(n) for n in MODEL_NAMES}
MODELS["wu2025-multirotor/eq33"] = make_model("wu2025-multirotor", {"combination": "eq33"})
MODELS["wu2025-multirotor/momentum"] = make_model("wu2025-multirotor", {"descent_rule": "momentum"})
MODELS["li2022-evtol/rotor-climb"] = make_model("li2022-evtol", {"rotor_climb_work": True})

speeds = st.floats(0.0, 40.0)
vert = st.floats(-15.0, 15.0)
alts = st.floats(-400.0, 6000.0)


@pytest.mark.parametrize("key", sorted(MODELS))
@settings(max_examples=150, deadline=None)
@given(vh=speeds, vz=vert, h=alts)
def test_power_finite_nonnegative_and_scalar_equals_vector(key, vh, vz, h):
    m = MODELS[key]
    p = m.power_w(vh, vz, h)
    assert isinstance(p, float) and np.isfinite(p) and p >= 0
    arr = m.power_w(np.array([vh, vh]), np.array([vz, vz]), np.array([h, h]))
    assert arr.shape == (2,) and arr[0] == pytest.approx(p, rel=1e-12, abs=1e-9)
    comps = m.components_w(vh, vz, h)
    assert sum(float(np.asarray(c)) for c in comps.values()) == pytest.approx(p, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("name", ["li2022-evtol", "wu2025-multirotor"])
@settings(max_examples=100, deadline=None)
@given(vh=st.floats(0.0, 30.0), vz=st.floats(0.0, 10.0), kg=st.floats(0.01, 3.0))
def test_payload_and_thin_air_never_help_at_hover_or_climb(name, vh, vz, kg):
    m = MODELS[name]
    assert m.with_payload(kg).power_w(0.0, vz, 100.0) > m.power_w(0.0, vz, 100.0)
    if name == "li2022-evtol":
        assert m.power_w(0.0, vz, 3000.0) > m.power_w(0.0, vz, 0.0)
    else:
        # Omega is fixed (Table 1 of 000), so profile power falls with rho and induced power rises
        thin, sea = m.components_w(0.0, vz, 3000.0), m.components_w(0.0, vz, 0.0)
        assert thin["induced"] > sea["induced"] and thin["profile"] < sea["profile"]


@settings(max_examples=100, deadline=None)
@given(vh=st.floats(0.0, 30.0), vz=st.floats(0.01, 10.0))
def test_climbing_costs_more_than_level(vh, vz):
    m = MODELS["wu2025-multirotor"]
    assert m.power_w(vh, vz, 0.0) > m.power_w(vh, 0.0, 0.0)
    assert m.power_w(vh, -vz, 0.0) <= m.power_w(vh, 0.0, 0.0) + 1e-9
