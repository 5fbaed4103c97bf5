"""The PNGs' fixes: a legend entry for every layer, building ids where readable, both legs of a
corridor plan, the verdict with the budget."""

from __future__ import annotations

import numpy as np
import pytest

import matplotlib.pyplot as plt
from groundplanner.formats import read_mission
from groundplanner.playback import check
from groundplanner.scenario import load_mission


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions close (kept open here to read them), closed afterwards."""
    kept = []
    real_close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    yield kept
    for f in kept:
        real_close(f)


def _legend_labels(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_playback_picture_legend_ids_and_verdict_with_budget(planned, tmp_path, figures):
    from groundplanner.playback.plot import plot_playback

    sc = load_mission("li2022-urban")
    m = read_mission(planned / "mission.plan")
    res = check(m, sc, battery=sc.vehicle.battery.replace(capacity_wh=10.0))  # NO-GO on energy
    assert res.verdict == "NO-GO"
    plot_playback(res.playback, sc, tmp_path / "pb.png", check=res)
    assert (tmp_path / "pb.png").read_bytes()[:4] == b"\x89PNG"
    fig = figures[-1]
    labels = _legend_labels(fig)
    for want in ("buildings (20), shade = height", "flight area", "rally points (2)", "point of no return",
                 "pickup / home", "drop-off"):
        assert want in labels, labels
    assert any(lab.startswith("flown track") for lab in labels)
    title = fig._suptitle.get_text()
    assert title.startswith("NO-GO: energy") and f"budget {res.budget_j / 1000:.1f} kJ" in title
    assert res.reasons[0] in title
    texts = {t.get_text() for t in fig.axes[0].texts}
    assert {"1", "8", "17", "20"} <= texts   # the large buildings are labelled


def test_corridor_picture_draws_both_legs(tmp_path, figures):
    from groundplanner.planners import corridor as cor
    from groundplanner.planners.corridor.plot import _legs

    sc = load_mission("wu2025-corridor").with_order(return_to_launch=True)
    r = cor.plan(sc, slots=10, search=False, resolution_m=50.0)  # a coarse grid: A* in well under a second
    legs = _legs(r)
    assert [leg[0] for leg in legs] == ["delivery", "return"]
    out, back = legs[0][1], legs[1][1]
    assert len(out) + len(back) == len(r.points_m) + 1     # the drop-off vertex starts the return
    assert np.allclose(back[0], out[-1]) and np.allclose(back[-1], r.points_m[-1])
    assert legs[1][2] == pytest.approx(r.time_s[len(out)])  # the return's clock starts after the hover
    assert legs[1][3] and legs[1][5] is not None           # its blocks and trajectory
    cor.plot(sc, r, tmp_path / "plan.png")
    labels = _legend_labels(figures[-1])
    for want in ("trajectory, delivery", "trajectory, return", "A* path, return", "pickup", "drop-off"):
        assert want in labels, labels
    assert any(lab.startswith("flight blocks, return") for lab in labels)
    assert any(lab.startswith("buildings (6)") for lab in labels)
    assert any("return" in ln.get_label() for ln in figures[-1].axes[1].lines)  # speed of the return leg
