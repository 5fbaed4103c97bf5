"""Battery: energy budget and state of charge (the check issue raises on them)."""

import pytest

from groundplanner.energy import Battery, J_PER_WH
from groundplanner.errors import InputError


def test_budget_and_soc():
    b = Battery(capacity_wh=74.0, usable_fraction=0.9, reserve_fraction=0.2)
    assert b.capacity_j == 74.0 * J_PER_WH
    assert b.budget_j == pytest.approx(74.0 * 3600 * 0.7)
    assert b.soc(0.0) == 1.0
    assert b.soc(b.capacity_j / 2) == pytest.approx(0.5)
    assert b.soc(b.budget_j) == pytest.approx(0.3)


@pytest.mark.parametrize("kw,msg", [
    ({"capacity_wh": 0.0}, "capacity_wh"),
    ({"capacity_wh": 10.0, "usable_fraction": 1.5}, "usable_fraction"),
    ({"capacity_wh": 10.0, "reserve_fraction": 0.95}, "reserve_fraction"),
])
def test_invalid(kw, msg):
    with pytest.raises(InputError, match=msg):
        Battery(**kw)
