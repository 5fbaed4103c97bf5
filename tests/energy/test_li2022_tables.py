"""Tables 8 and 9 of Li & Liu 2022 (002) reproduced from eqs. (1)-(8), cell by cell."""

import pytest

from groundplanner.energy import li2022_table_row, make_model

# flight height (m), path length (m), P1 (W), Q1, Q2, Q3, Q (J) — as printed in 002
TABLE_8 = [  # ground elevation 10 m (Guangzhou)
    (10, 2392.82, 160.99, 25681.79, 1069.23, 1069.23, 27820.25),
    (20, 2357.32, 160.99, 25300.34, 2180.99, 2180.99, 29662.32),
    (30, 2350.03, 160.99, 25222.10, 3272.27, 3272.27, 31766.64),
    (40, 2350.03, 160.99, 25221.93, 4364.08, 4364.08, 33950.09),
    (50, 2331.11, 160.99, 25018.61, 5456.41, 5456.41, 35931.43),
]
TABLE_9 = [  # ground elevation 2260 m (Xining)
    (10, 2392.82, 164.62, 26260.40, 1218.07, 1218.07, 28696.54),
    (20, 2357.32, 164.66, 25877.09, 2436.76, 2436.76, 30750.61),
    (30, 2350.03, 164.69, 25801.76, 3656.07, 3656.07, 33113.90),
    (40, 2350.03, 164.73, 25808.03, 4875.99, 4875.99, 35560.01),
    (50, 2331.11, 164.76, 25604.91, 6096.54, 6096.54, 37797.99),
]
KEYS = ("horizontal_power_w", "horizontal_energy_j", "takeoff_energy_j", "landing_energy_j", "total_energy_j")
TOL = 1e-3  # 0.1 %


def _cells(table, ground_m):
    for row in table:
        h2, length = row[0], row[1]
        for key, printed in zip(KEYS, row[2:]):
            yield pytest.param(ground_m, h2, length, key, printed, id=f"{ground_m}m-{h2}m-{key}")


# Table 8, 10 m row: (relative gap low, high) of model vs printed — take-off/landing ~2 %, total ~0.15 %
KNOWN_DISCREPANCY = {(10, 10, "takeoff_energy_j"): (0.015, 0.025), (10, 10, "landing_energy_j"): (0.015, 0.025),
                     (10, 10, "total_energy_j"): (0.001, 0.003)}


@pytest.mark.parametrize("ground_m,h2,length,key,printed", list(_cells(TABLE_8, 10)) + list(_cells(TABLE_9, 2260)))
def test_table_cell_within_0_1_percent(ground_m, h2, length, key, printed):
    row = li2022_table_row(make_model("li2022-evtol"), length, h2, ground_m)
    rel = abs(row[key] - printed) / printed
    if (ground_m, h2, key) in KNOWN_DISCREPANCY:
        # known discrepancy of Table 8's 10 m row (see test_table8_10m_row_known_discrepancy)
        lo, hi = KNOWN_DISCREPANCY[(ground_m, h2, key)]
        assert lo < rel < hi and row[key] > printed, f"{key}: expected the known gap, got {rel:.3%}"
        return
    assert rel < TOL, f"{key}: model {row[key]:.2f} vs printed {printed:.2f} ({rel:.3%})"


def test_table8_10m_row_known_discrepancy():
    """Table 8 prints 1069.23 J for the 10 m take-off and landing; the paper's own eqs. (6)-(7)
    and its 20-50 m rows (which grow linearly, ~1090 J per 10 m) give 1090.2 J: ~2 % more."""
    row = li2022_table_row(make_model("li2022-evtol"), 2392.82, 10, 10)
    assert row["takeoff_energy_j"] == pytest.approx(1090.23, rel=1e-4)
    assert row["landing_energy_j"] == pytest.approx(1090.23, rel=1e-4)
    rel = (row["takeoff_energy_j"] - 1069.23) / 1069.23
    assert 0.019 < rel < 0.021
    # the printed total is the sum of the printed (low) cells; ours is consistent with ours
    assert row["total_energy_j"] == pytest.approx(25681.79 + 2 * 1090.23, rel=1e-4)
    assert 25681.79 + 2 * 1069.23 == pytest.approx(27820.25, abs=0.01)
    # the other rows scale with height: 20 m is twice 10 m within the density change
    row20 = li2022_table_row(make_model("li2022-evtol"), 2357.32, 20, 10)
    assert row20["takeoff_energy_j"] / row["takeoff_energy_j"] == pytest.approx(2.0, rel=1e-3)
    assert 2180.99 / 1069.23 == pytest.approx(2.04, abs=0.005)


def test_efficiency_0_512_misses_the_tables():
    """With Table 1's eta = 0.8^3 = 0.512 the cells are 2.3 % low: the tables use 0.5."""
    m = make_model("li2022-evtol", {"eta_esc": 0.8})
    assert m.efficiency == pytest.approx(0.512)
    row = li2022_table_row(m, 2357.32, 20, 10)
    assert row["horizontal_power_w"] == pytest.approx(160.99 * 0.5 / 0.512, rel=1e-4)
    assert abs(row["total_energy_j"] - 29662.32) / 29662.32 > 0.02
    assert make_model("li2022-evtol").efficiency == pytest.approx(0.5)


def test_windward_area_is_disc_area():
    m = make_model("li2022-evtol")
    assert m.s_m2 == m.disc_area_m2 == 1.313
    other = make_model("li2022-evtol", {"wing_area_m2": 0.8})
    assert other.power_w(15.0, 0.0, 20.0) != pytest.approx(m.power_w(15.0, 0.0, 20.0), rel=1e-3)


def test_vertical_energy_integrates_density():
    """eq. (6) integrates over the climb: the result lies strictly between the end-point powers."""
    from groundplanner.energy import vertical_energy_j

    m = make_model("li2022-evtol")
    e = vertical_energy_j(m, 2260.0, 2310.0, 5.0)
    lo, hi = m.rotor_power_w(2260.0) * 10.0, m.rotor_power_w(2310.0) * 10.0
    assert lo < e < hi
    mid = m.rotor_power_w(2285.0) * 10.0
    assert e == pytest.approx(mid, rel=1e-5)  # nearly linear in height
    assert vertical_energy_j(m, 2310.0, 2260.0, 5.0) == pytest.approx(e, rel=1e-12)  # eq. 7 = eq. 6 here
    assert vertical_energy_j(m, 100.0, 100.0, 5.0) == 0.0


# Table 10 (large area): path length x 10, same take-off/landing: flight height, L,
# Q1 high (2260 m), Q1 low (10 m), Q high, Q low — as printed in 002
TABLE_10 = [
    (10, 2392.82, 262604.00, 256817.90, 265040.20, 258956.30),
    (20, 2357.32, 258770.90, 253003.40, 263644.40, 257365.30),
    (30, 2350.03, 258017.60, 252221.10, 265329.30, 258765.60),
    (40, 2350.03, 258080.30, 252219.30, 267832.30, 260947.50),
    (50, 2331.11, 256049.10, 250618.10, 268242.20, 261098.90),
]


@pytest.mark.parametrize("h2,length,q1_high,q1_low,q_high,q_low", TABLE_10)
def test_table10_within_0_1_percent(h2, length, q1_high, q1_low, q_high, q_low):
    m = make_model("li2022-evtol")
    hi = li2022_table_row(m, 10 * length, h2, 2260)
    lo = li2022_table_row(m, 10 * length, h2, 10)
    if h2 == 50:
        # misprint: Table 10 prints 250,618.10 for 10 x Table 8's 25,018.61 = 250,186.1 (digits
        # swapped); its own total 261,098.90 = 250,186.1 + 2 x 5456.41 confirms it
        assert q1_low == 250618.10 and abs(lo["horizontal_energy_j"] - 250186.1) / 250186.1 < TOL
        assert q_low == pytest.approx(250186.1 + 2 * 5456.41, abs=0.05)
        q1_low = 250186.1
    for got, printed in ((hi["horizontal_energy_j"], q1_high), (lo["horizontal_energy_j"], q1_low),
                         (hi["total_energy_j"], q_high), (lo["total_energy_j"], q_low)):
        assert abs(got - printed) / printed < TOL
