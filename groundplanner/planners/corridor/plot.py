"""plan.png for the corridor planner: blocks, A* path and trajectory in two views (plan and
profile), speed and power against time (like Figures 11-12 of Wu et al. 2025)."""

from __future__ import annotations

import numpy as np

from ...atomic import temp_path_for


def plot(scenario, route, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    ex = route.extras
    boxes = ex.get("boxes", [])
    astar = np.asarray(ex.get("astar_path_m", np.zeros((0, 3))))
    P = route.points_m
    fig, axs = plt.subplots(2, 2, figsize=(13, 8.5))
    ax = axs[0, 0]
    for b in scenario.buildings:
        geoms = getattr(b.footprint, "geoms", [b.footprint])
        for g in geoms:
            x, y = g.exterior.xy
            ax.fill(x, y, color="0.55", alpha=0.8, lw=0)
            ax.text(*b.centre, f"{b.id}\n{b.height_m:.0f} m", ha="center", va="center", fontsize=7)
    for (lo, hi) in boxes:
        ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fc="tab:blue",
                               alpha=0.12, ec="tab:blue", lw=0.8))
    if len(astar):
        ax.plot(astar[:, 0], astar[:, 1], color="tab:green", lw=1, label="A* path")
    ax.plot(P[:, 0], P[:, 1], color="tab:orange", lw=2, label="trajectory")
    J = P[:: max(1, int(ex.get("slots", 1)))]
    ax.plot(J[:, 0], J[:, 1], "o", mfc="none", color="tab:orange", ms=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"plan view: {len(boxes)} flight blocks")
    ax.legend(loc="best", fontsize=8)

    ax = axs[1, 0]
    for b in scenario.buildings:
        x0, _, x1, _ = b.footprint.bounds
        ax.add_patch(Rectangle((x0, 0), x1 - x0, b.height_m, fc="0.55", alpha=0.6, lw=0))
    for (lo, hi) in boxes:
        ax.add_patch(Rectangle((lo[0], lo[2]), hi[0] - lo[0], hi[2] - lo[2], fc="tab:blue",
                               alpha=0.12, ec="tab:blue", lw=0.8))
    if len(astar):
        ax.plot(astar[:, 0], astar[:, 2], color="tab:green", lw=1)
    ax.plot(P[:, 0], P[:, 2], color="tab:orange", lw=2)
    ax.axhline(scenario.order.ceiling_m, color="k", ls=":", lw=0.8)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("height (m)")
    ax.set_title("profile (x-z); grey = building x-extent, dotted = ceiling")

    traj = ex.get("_trajectory")
    t = route.time_s
    ax = axs[0, 1]
    if traj is not None:
        u = traj.velocity_mps
        tm = traj.time_s[1:]
        ax.plot(tm, np.hypot(u[:, 0], u[:, 1]), label="horizontal |v_xy|")
        ax.plot(tm, u[:, 2], label="vertical v_z")
    ax.plot(t, route.speed_mps, color="k", lw=0.8, ls="--", label="|v|")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title(f"speed (peak {ex.get('peak_speed_mps', float('nan')):.1f} m/s, "
                 f"peak accel {ex.get('peak_accel_mps2', float('nan')):.2f} m/s²)")
    ax.legend(fontsize=8)
    ax = axs[1, 1]
    if traj is not None and ex.get("_slot_power_w") is not None and ex.get("energy_model"):
        ax.plot(traj.time_s[1:], ex["_slot_power_w"], color="k", lw=1,
                label=f"total ({ex['energy_model']})")
    elif traj is not None and "power_fit" in ex:
        from .qcp import PowerFit

        h = PowerFit(*ex["power_fit"]["horizontal"])
        v = PowerFit(*ex["power_fit"]["vertical"])
        u = traj.velocity_mps
        tm = traj.time_s[1:]
        ph = h(np.hypot(u[:, 0], u[:, 1]))
        pv = v(u[:, 2])
        ax.plot(tm, ph, label="P_h")
        ax.plot(tm, pv, label="P_v")
        ax.plot(tm, ph + pv, color="k", lw=1, label="total")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("power (W)")
    ax.set_title(f"power: energy {route.energy_j / 1000:.2f} kJ in {route.duration_s:.0f} s")
    ax.legend(fontsize=8)
    fig.suptitle(f"{scenario.name}: corridor planner (Wu et al. 2025)")
    fig.tight_layout()
    with temp_path_for(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
