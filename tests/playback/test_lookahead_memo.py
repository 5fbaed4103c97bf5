"""The lookahead keeps its predictions of waypoint phases (TaskBuilder._predicted, _look_memo):
the check flies exactly as when every prediction is built afresh - same legs, energies, track -
on missions where it is used (many short legs with corners at changing speeds, in calm air, in
wind, a VTOL)."""

from __future__ import annotations

import numpy as np
import pytest

from groundplanner.energy.wind import Wind
from groundplanner.playback import check
from groundplanner.playback import sim as sim_mod

from .helpers import M, item, mission, scenario, speed


class _NoMemo(dict):
    """A memo that keeps nothing: every prediction is built afresh."""

    def __setitem__(self, key, value):
        pass


def _fresh(monkeypatch):
    init = sim_mod.Simulator.__init__

    def no_memo_init(self, *a, **k):
        init(self, *a, **k)
        self._look_memo = _NoMemo()

    monkeypatch.setattr(sim_mod.Simulator, "__init__", no_memo_init)


def _zigzag(n: int, *, speeds=(6.0, 9.0, 12.0, 15.0)) -> list:
    """Short legs with corners at changing speeds (a corridor mission's shape)."""
    out = [item(M.MAV_CMD_NAV_TAKEOFF, z=40.0)]
    for k in range(n):
        out.append(speed(speeds[k % len(speeds)]))
        out.append(item(M.MAV_CMD_NAV_WAYPOINT, 12.0 * k, 4.0 * ((k // 3) % 2) + 0.3 * (k % 2), 40.0 + 0.5 * (k % 5),
                        param2=3.0))
    out.append(item(M.MAV_CMD_NAV_LAND, 12.0 * n, 0.0, 0.0))
    return out


def _same(a, b):
    assert a.verdict == b.verdict and a.reasons == b.reasons
    assert a.energy_j == b.energy_j and a.duration_s == b.duration_s
    assert a.legs == b.legs
    pa, pb = a.playback, b.playback
    assert np.array_equal(pa.pos_m, pb.pos_m) and np.array_equal(pa.t_s, pb.t_s)


@pytest.mark.parametrize("case", ["calm", "wind", "vtol"])
def test_check_with_the_lookahead_memo_equals_the_check_without(case, monkeypatch):
    sc = {"calm": scenario(), "wind": scenario(wind=Wind.steady(6.0, 250.0)),
          "vtol": scenario("li2022-evtol")}[case]
    ms = mission(_zigzag(40))
    with_memo = check(ms, sc)
    hits = []
    orig = sim_mod.Simulator._predicted

    def counted(self, seq, pos, arc):
        n = len(self._look_memo)
        out = orig(self, seq, pos, arc)
        hits.append(len(self._look_memo) == n)
        return out

    monkeypatch.setattr(sim_mod.Simulator, "_predicted", counted)
    check(ms, sc)
    assert sum(hits) > len(hits) / 2            # the memo is used
    monkeypatch.setattr(sim_mod.Simulator, "_predicted", orig)
    _fresh(monkeypatch)
    _same(with_memo, check(ms, sc))


def _allowed_one_by_one(sim, ph, s, cap, v0, dt):
    """_allowed_speed's braking bounds as one pass over every constraint (before its rewrite)."""
    import math

    a = sim._accel()
    adt = a * dt
    for d, vc in ph.constraints:
        if d > s:
            c = vc * vc + 2 * a * (d - s) - adt * v0
            v1 = 0.5 * (-adt + math.sqrt(adt * adt + 4 * c)) if c > 0 else 0.0
            cap = min(cap, max(v1, min(vc, math.sqrt(max(0.0, vc * vc + 2 * a * (d - s))))))
    return cap


@pytest.mark.parametrize("sorted_", [True, False])
def test_allowed_speed_equals_the_pass_over_every_constraint(sorted_):
    from groundplanner.playback import Simulator
    from groundplanner.playback.path import Line, Phase

    sc = scenario()
    sim = Simulator(mission(_zigzag(3)), sc.vehicle, sc.frame)
    rng = np.random.default_rng(11 if sorted_ else 12)
    piece = Line(np.zeros(3), np.array([100.0, 0.0, 0.0]))
    for _ in range(40):
        d = np.round(rng.uniform(0, 100, int(rng.integers(0, 30))), int(rng.integers(0, 3)))   # ties too
        d = np.sort(d) if sorted_ else d
        cons = [(float(x), float(rng.choice([0.0, rng.uniform(0, 20)]))) for x in d]
        ph = Phase("path", pieces=[piece]).finalize()
        ph.constraints = cons
        for s in np.r_[rng.uniform(0, 100, 10), d[:3]]:
            v0, dt = float(rng.uniform(0, 20)), float(rng.choice([0.05, 0.1, 0.5]))
            cap = sim._dir_cap(piece.tangent(0.0), 40.0)
            want = _allowed_one_by_one(sim, ph, float(s), cap, v0, dt)
            assert sim._allowed_speed(ph, float(s), piece, float(s), 40.0, v0, dt) == want


@pytest.mark.parametrize("wind", [None, Wind(((0.0, 0.0, 90.0), (50.0, 0.0, 270.0)))])
def test_calm_air_limit_is_the_formula_with_no_wind(wind):
    """In calm air (no layers, or layers of speed 0) the air-limited ground speed skips the wind
    lookup: the same float as the formula with w = 0, for any direction and height."""
    import math

    from groundplanner.playback import Simulator

    sc = scenario()
    sim = Simulator(mission(_zigzag(2)), sc.vehicle, sc.frame, wind=wind)
    assert sim._calm
    rng = np.random.default_rng(5)
    vmax = sim.vehicle.max_speed_mps
    for _ in range(50):
        e = rng.normal(size=2)
        e /= np.hypot(*e)
        z = float(rng.uniform(0, 120))
        w = np.asarray(sim.wind.vector_mps(z), float)
        ew = float(e @ w)
        want = max(0.0, ew + math.sqrt(ew * ew - float(w @ w) + vmax * vmax))
        assert sim._air_limited_ground_speed(e, z) == want
