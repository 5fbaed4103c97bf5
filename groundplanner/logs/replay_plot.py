"""Picture of a replay: measured and predicted battery power against time, and the cumulative
energy, for each log (issue 15, item 5)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import atomic  # noqa: E402
from .replay import Replay  # noqa: E402

#: at most this many logs are drawn (the title says how many of how many)
MAX_LOGS = 8


def _cumulative_j(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    ok = np.isfinite(p)
    pp = np.where(ok, p, 0.0)
    return np.concatenate([[0.0], np.cumsum(0.5 * (pp[1:] + pp[:-1]) * np.diff(t))])


def plot_replays(replays: Sequence[Replay], path: str | Path) -> Path:
    """Two panels per log (power, cumulative energy) from motors-on to motors-off; the mission
    view (b) on its own predicted clock, the log and (a) on the log's."""
    out = Path(path)
    shown = list(replays)[:MAX_LOGS]
    fig, axes = plt.subplots(len(shown), 2, figsize=(12, 3.2 * len(shown)), squeeze=False)
    for row, r in zip(axes, shown):
        ax_p, ax_e = row
        if r.t_s is not None and len(r.t_s):
            ax_p.plot(r.t_s, r.measured_power_w, color="k", lw=1.0, label="measured V·I")
            ax_e.plot(r.t_s, _cumulative_j(r.t_s, r.measured_power_w) / 1e3, color="k", lw=1.2,
                      label=f"measured {r.measured_energy_j / 1e3:.1f} kJ")
        if r.kinematics_power_w is not None:
            ax_p.plot(r.t_s, r.kinematics_power_w, color="tab:blue", lw=0.9, label="(a) kinematics")
            ax_e.plot(r.t_s, _cumulative_j(r.t_s, r.kinematics_power_w) / 1e3, color="tab:blue", lw=1.0,
                      label=f"(a) kinematics {r.kinematics_energy_j / 1e3:.1f} kJ")
        if r.mission_power_w is not None:
            ax_p.step(r.mission_t_s, r.mission_power_w, where="pre", color="tab:orange", lw=0.9,
                      label="(b) mission (its own clock)")
            ax_e.plot(r.mission_t_s, _cumulative_j(r.mission_t_s, r.mission_power_w) / 1e3, color="tab:orange",
                      lw=1.0, label=f"(b) mission {r.mission_energy_j / 1e3:.1f} kJ")
        title = f"{r.flight_id or r.log}"
        if r.mission_error:
            title += " — (b): no mission"
        ax_p.set_title(f"{title}: battery power", fontsize=9)
        ax_e.set_title(f"{title}: energy since motors-on", fontsize=9)
        ax_p.set_xlabel("time since motors-on (s)")
        ax_e.set_xlabel("time since motors-on (s)")
        ax_p.set_ylabel("W")
        ax_e.set_ylabel("kJ")
        ax_p.legend(fontsize=7, loc="lower center")
        ax_e.legend(fontsize=7, loc="upper left")
        ax_p.grid(alpha=0.3)
        ax_e.grid(alpha=0.3)
    more = f" (first {len(shown)} of {len(replays)} logs)" if len(replays) > len(shown) else ""
    fig.suptitle("replay: measured against predicted energy, motors-on to motors-off" + more, fontsize=10)
    fig.tight_layout()
    with atomic.temp_path_for(out) as tmp:
        fig.savefig(tmp, dpi=100, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
