"""plan.png for the corridor planner: blocks, A* path and trajectory in two views (plan and
profile), speed and power against time (like Figures 11-12 of Wu et al. 2025). With a return leg
(return_to_launch) both legs are drawn: their blocks, A* paths and trajectories, and the return's
speed and power after the delivery hover. Every layer has a legend entry."""

from __future__ import annotations

import numpy as np

from ...atomic import temp_path_for

_LEG_COLOUR = {"delivery": "tab:orange", "return": "tab:purple"}
# the return flies the same corridor back: its blocks fainter and dashed, its lines thinner and
# dashed over the outbound ones
_BLOCK = {"delivery": dict(fc="tab:blue", ec="tab:blue", alpha=0.12, lw=0.8, ls="-"),
          "return": dict(fc="tab:purple", ec="tab:purple", alpha=0.06, lw=0.8, ls="--")}
_LINE = {"delivery": dict(lw=3, ls="-"), "return": dict(lw=1.5, ls="--")}
_ASTAR = {"delivery": dict(color="tab:green", lw=1, ls="-"), "return": dict(color="tab:green", lw=1, ls="--")}


def _legs(route):
    """[(name, points (n, 3), time offset s, boxes, A* path (m, 3), trajectory, slot power or None)]."""
    ex = route.extras
    P = route.points_m
    ret = ex.get("return_leg")
    if not ret:
        return [("delivery", P, 0.0, ex.get("boxes", []), np.asarray(ex.get("astar_path_m", np.zeros((0, 3)))),
                 ex.get("_trajectory"), ex.get("_slot_power_w"))]
    # the outbound leg ends at the first "dropoff" vertex; the return starts right after it
    k = route.roles.index("dropoff") + 1 if "dropoff" in route.roles else len(P)
    t0 = float(route.time_s[k]) if k < len(P) else 0.0
    return [("delivery", P[:k], 0.0, ex.get("boxes", []), np.asarray(ex.get("astar_path_m", np.zeros((0, 3)))),
             ex.get("_trajectory"), ex.get("_slot_power_w")),
            ("return", np.vstack([P[k - 1:k], P[k:]]), t0, ret.get("boxes", []),
             np.asarray(ret.get("astar_path_m", np.zeros((0, 3)))), ex.get("_return_trajectory"),
             ex.get("_return_slot_power_w"))]


def plot(scenario, route, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    ex = route.extras
    legs = _legs(route)
    two = len(legs) > 1
    fig, axs = plt.subplots(2, 2, figsize=(13, 8.5))
    ax = axs[0, 0]
    for b in scenario.buildings:
        geoms = getattr(b.footprint, "geoms", [b.footprint])
        for g in geoms:
            x, y = g.exterior.xy
            ax.fill(x, y, color="0.55", alpha=0.8, lw=0)
            ax.text(*b.centre, f"{b.id}\n{b.height_m:.0f} m", ha="center", va="center", fontsize=7)
    handles = [Patch(color="0.55", alpha=0.8, label=f"buildings ({len(scenario.buildings)}): id, height")]
    for name, P, _, boxes, astar, _, _ in legs:
        c = _LEG_COLOUR[name]
        for (lo, hi) in boxes:
            ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], **_BLOCK[name]))
        handles.append(Patch(fc=_BLOCK[name]["fc"], ec=_BLOCK[name]["ec"], alpha=0.2,
                             label=f"flight blocks, {name} ({len(boxes)})" if two else f"flight blocks ({len(boxes)})"))
        if len(astar):
            handles += ax.plot(astar[:, 0], astar[:, 1], **_ASTAR[name], label=f"A* path, {name}" if two else "A* path")
        handles += ax.plot(P[:, 0], P[:, 1], color=c, **_LINE[name],
                           label=f"trajectory, {name}" if two else "trajectory")
    P = route.points_m
    J = P[:: max(1, int(ex.get("slots", 1)))]
    handles += ax.plot(J[:, 0], J[:, 1], "o", mfc="none", color="0.3", ms=6, ls="none", label="segment joints")
    o = scenario.order
    handles += ax.plot(*o.pickup.xy, marker="^", color="k", ms=8, ls="none", label="pickup")
    handles += ax.plot(*o.dropoff.xy, marker="v", color="k", ms=8, ls="none", label="drop-off")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title("plan view: " + ", ".join(f"{len(leg[3])} flight blocks" + (f" {leg[0]}" if two else "")
                                           for leg in legs))
    ax.legend(handles=handles, loc="upper center", fontsize=6.5, ncol=3, framealpha=0.85)

    ax = axs[1, 0]
    for b in scenario.buildings:
        x0, _, x1, _ = b.footprint.bounds
        ax.add_patch(Rectangle((x0, 0), x1 - x0, b.height_m, fc="0.55", alpha=0.6, lw=0))
    handles = [Patch(color="0.55", alpha=0.6, label="buildings (x-extent, height)")]
    for name, P, _, boxes, astar, _, _ in legs:
        for (lo, hi) in boxes:
            ax.add_patch(Rectangle((lo[0], lo[2]), hi[0] - lo[0], hi[2] - lo[2], **_BLOCK[name]))
        if len(astar):
            handles += ax.plot(astar[:, 0], astar[:, 2], **_ASTAR[name], label=f"A* path, {name}" if two else "A* path")
        handles += ax.plot(P[:, 0], P[:, 2], color=_LEG_COLOUR[name], **_LINE[name],
                           label=f"trajectory, {name}" if two else "trajectory")
    handles.append(ax.axhline(scenario.order.ceiling_m, color="k", ls=":", lw=0.8,
                              label=f"ceiling {scenario.order.ceiling_m:g} m"))
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("height (m)")
    ax.set_title("profile (x-z)")
    ax.legend(handles=handles, loc="best", fontsize=7)

    t = route.time_s
    ax = axs[0, 1]
    for name, _, t0, _, _, traj, _ in legs:
        if traj is None:
            continue
        u = traj.velocity_mps
        tm = t0 + traj.time_s[1:]
        sfx = f", {name}" if two else ""
        ax.plot(tm, np.hypot(u[:, 0], u[:, 1]), color="tab:blue", ls="-" if name == "delivery" else "--",
                label=f"horizontal |v_xy|{sfx}")
        ax.plot(tm, u[:, 2], color="tab:orange", ls="-" if name == "delivery" else "--", label=f"vertical v_z{sfx}")
    ax.plot(t, route.speed_mps, color="k", lw=0.8, ls=":", label="|v| at the vertices")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title(f"speed (peak {ex.get('peak_speed_mps', float('nan')):.1f} m/s, "
                 f"peak accel {ex.get('peak_accel_mps2', float('nan')):.2f} m/s²)")
    ax.legend(fontsize=7)
    ax = axs[1, 1]
    for name, _, t0, _, _, traj, slot_p in legs:
        if traj is None:
            continue
        sfx = f", {name}" if two else ""
        ls = "-" if name == "delivery" else "--"
        tm = t0 + traj.time_s[1:]
        if slot_p is not None and ex.get("energy_model"):
            ax.plot(tm, slot_p, color="k", lw=1, ls=ls, label=f"total ({ex['energy_model']}){sfx}")
        elif "power_fit" in ex:
            from .qcp import PowerFit

            h = PowerFit(*ex["power_fit"]["horizontal"])
            v = PowerFit(*ex["power_fit"]["vertical"])
            u = traj.velocity_mps
            ph = h(np.hypot(u[:, 0], u[:, 1]))
            pv = v(u[:, 2])
            ax.plot(tm, ph, color="tab:blue", ls=ls, label=f"P_h{sfx}")
            ax.plot(tm, pv, color="tab:orange", ls=ls, label=f"P_v{sfx}")
            ax.plot(tm, ph + pv, color="k", lw=1, ls=ls, label=f"total{sfx}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("power (W)")
    title = f"power: energy {route.energy_j / 1000:.2f} kJ in {route.duration_s:.0f} s"
    if two:
        title += (f" (delivery {ex.get('delivery_leg_energy_j', float('nan')) / 1000:.2f}, hover "
                  f"{ex.get('delivery_hover_j', 0.0) / 1000:.2f}, return "
                  f"{ex['return_leg'].get('energy_j', float('nan')) / 1000:.2f} kJ)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7)
    fig.suptitle(f"{scenario.name}: corridor planner (Wu et al. 2025)" + (", delivery and return legs" if two else ""))
    fig.tight_layout()
    with temp_path_for(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
