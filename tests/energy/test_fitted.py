"""wu2025-fitted: exactly Table 2 of Wu et al. 2025 (000), and the least-squares fit routine."""

import numpy as np
import pytest

from groundplanner.energy import FittedModel, QuadraticFit, fit_quadratic, make_model


def test_table2_exact():
    m = make_model("wu2025-fitted")
    assert isinstance(m, FittedModel)
    assert (m.horizontal.c0, m.horizontal.c1, m.horizontal.c2) == (116.25, 0.0, 0.22)
    assert (m.vertical.c0, m.vertical.c1, m.vertical.c2) == (123.20, 12.45, 0.28)
    assert m.mass_kg == pytest.approx(20 / 9.8) and m.payload_kg == 0.0


def test_eq33_polynomials():
    m = make_model("wu2025-fitted")
    vh = np.array([0.0, 3.0, 10.0, 30.0])
    vz = np.array([0.0, -2.0, 1.5, 5.0])
    want = (116.25 + 0.22 * vh**2) + (123.20 + 12.45 * vz + 0.28 * vz**2)
    assert np.array_equal(m.power_w(vh, vz, 0.0), want)
    assert m.power_w(0.0, 0.0, 0.0) == pytest.approx(239.45)       # hover, counted twice (eq. 33)
    assert m.power_w(10.0, 0.0, 3000.0) == m.power_w(10.0, 0.0, 0.0)  # fit at one density
    # the printed c1,v makes the vertical fit asymmetric: descending is cheaper than climbing
    assert m.power_w(0.0, -3.0, 0.0) < m.power_w(0.0, 3.0, 0.0)


def test_fit_reproduces_paper_r2():
    """Fitting eq. (24)/(11) at integer speeds on [-30, 30] m/s (V_max of Table 2) gives the
    paper's R^2 0.8414 (horizontal) and 0.9748 (vertical) and Table 2 to ~1 %."""
    fm, r2_h, r2_v = fit_quadratic(make_model("wu2025-multirotor"), 30.0, 30.0, 0.0, n=61)
    assert r2_h == pytest.approx(0.8414, abs=5e-4)
    assert r2_v == pytest.approx(0.9748, abs=5e-4)
    assert fm.horizontal.c1 == 0.0
    assert fm.horizontal.c0 == pytest.approx(116.25, rel=0.015)
    assert fm.horizontal.c2 == pytest.approx(0.22, abs=0.006)
    assert fm.vertical.c0 == pytest.approx(123.20, rel=0.001)
    assert fm.vertical.c1 == pytest.approx(12.45, abs=0.005)
    assert fm.vertical.c2 == pytest.approx(0.28, abs=0.006)


class _Quadratic:
    """A model whose curves are exact quadratics: the fit must return them with R^2 = 1."""

    name, mass_kg, payload_kg = "exact", 1.0, 0.0

    def horizontal_power_w(self, v, alt=0.0):
        return 50.0 + 0.3 * np.asarray(v) ** 2

    def vertical_power_w(self, v, alt=0.0):
        v = np.asarray(v)
        return 60.0 - 2.0 * v + 0.5 * v**2

    def power_w(self, vh, vz, alt=0.0):
        return self.horizontal_power_w(vh) + self.vertical_power_w(vz)

    def with_payload(self, kg):
        return self


def test_fit_exact_quadratic():
    fm, r2_h, r2_v = fit_quadratic(_Quadratic(), 20.0, 10.0, 0.0, n=41)
    assert r2_h == pytest.approx(1.0) and r2_v == pytest.approx(1.0)
    assert (fm.horizontal.c0, fm.horizontal.c2) == pytest.approx((50.0, 0.3))
    assert (fm.vertical.c0, fm.vertical.c1, fm.vertical.c2) == pytest.approx((60.0, -2.0, 0.5))


def test_fit_any_model_increment_split():
    """li2022-evtol has no component curves: P_v is fitted as the increment over hover."""
    m = make_model("li2022-evtol")
    fm, r2_h, r2_v = fit_quadratic(m, 20.0, 5.0, 10.0, n=41)
    assert fm.fit_settings["split"] == "increment"
    assert fm.vertical.c0 == pytest.approx(0.0, abs=1e-6)   # eq. (2) does not depend on v_z
    assert 0 <= r2_h <= 1


def test_payload_refits_from_physical_model():
    m = make_model("wu2025-fitted")
    m5 = m.with_payload(5 / 9.8)                # W = 25 N
    ref, r2_h, r2_v = fit_quadratic(make_model("wu2025-multirotor").with_payload(5 / 9.8), 30.0, 30.0, 0.0, n=61)
    assert m5.horizontal == ref.horizontal and m5.vertical == ref.vertical
    assert m5.horizontal.c0 > 116.25 and m5.vertical.c0 > 123.20
    assert m5.payload_kg == pytest.approx(5 / 9.8) and m5.mass_kg == pytest.approx(25 / 9.8)
    assert m5.r2_h == pytest.approx(r2_h)
    back = m5.with_payload(0.0)                 # payload 0: Table 2 again
    assert back.horizontal == QuadraticFit(116.25, 0.0, 0.22) and back.vertical == QuadraticFit(123.20, 12.45, 0.28)


def test_coefficient_overrides_and_checks():
    m = make_model("wu2025-fitted", {"c0_h": 100.0, "c2_v": 0.3})
    assert m.horizontal.c0 == 100.0 and m.vertical.c2 == 0.3 and m.vertical.c1 == 12.45
    with pytest.raises(ValueError, match="c2"):
        make_model("wu2025-fitted", {"c2_h": -0.1})
    with pytest.raises(ValueError, match="c0"):
        make_model("wu2025-fitted", {"c0_v": "x"})
    # a physical parameter changes the source model and the payload-0 fit
    heavy = make_model("wu2025-fitted", {"empty_weight_n": 25.0})
    assert heavy.horizontal.c0 == pytest.approx(make_model("wu2025-fitted").with_payload(5 / 9.8).horizontal.c0)


def test_fit_input_checks():
    w = make_model("wu2025-multirotor")
    for args in ((0.0, 30.0, 0.0), (30.0, -1.0, 0.0), (float("nan"), 30.0, 0.0)):
        with pytest.raises(ValueError, match="max_mps"):
            fit_quadratic(w, *args)
    with pytest.raises(ValueError, match="n must"):
        fit_quadratic(w, 30.0, 30.0, 0.0, n=2)
