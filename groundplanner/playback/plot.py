"""The playback picture: map of the flown track over the buildings (left), and altitude, speed,
power and state of charge against time (right), with the point of no return and any violation."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402

from .. import atomic  # noqa: E402
from ..scenario.model import Scenario  # noqa: E402
from .track import Playback  # noqa: E402


def _rings(geom):
    if geom.geom_type == "Polygon":
        yield np.asarray(geom.exterior.coords)
    elif hasattr(geom, "geoms"):
        for g in geom.geoms:
            yield from _rings(g)


def plot_playback(pb: Playback, scenario: Scenario, path: str | os.PathLike, check=None) -> Path:
    """Write the picture to ``path`` (PNG, atomically). ``check`` (a CheckResult) adds the
    verdict, the point of no return and the violations."""
    xs = [pb.pos_m[:, 0].min(), pb.pos_m[:, 0].max()]
    ys = [pb.pos_m[:, 1].min(), pb.pos_m[:, 1].max()]
    if scenario.flight_area is not None and not scenario.flight_area.is_empty:
        x0, y0, x1, y1 = scenario.flight_area.bounds
        xs += [x0, x1]
        ys += [y0, y1]
    aspect = (max(xs) - min(xs)) / max(1.0, max(ys) - min(ys))
    if aspect > 1.6:
        # a wide area: the map across the top, the time series in two columns below
        fig = plt.figure(figsize=(15, 11), constrained_layout=True)
        gs = fig.add_gridspec(3, 2, height_ratios=[1.5, 1, 1])
        ax = fig.add_subplot(gs[0, :])
        axes = [fig.add_subplot(gs[1 + i // 2, i % 2]) for i in range(4)]
        bottom = (2, 3)
    else:
        fig = plt.figure(figsize=(15, 8.5), constrained_layout=True)
        gs = fig.add_gridspec(4, 2, width_ratios=[1.35, 1])
        ax = fig.add_subplot(gs[:, 0])
        axes = [fig.add_subplot(gs[i, 1]) for i in range(4)]
        bottom = (3,)
    for a in axes[1:]:
        a.sharex(axes[0])
    cbar_loc = "right" if aspect > 1.6 else "bottom"

    # --- map
    heights = np.array([b.height_m for b in scenario.buildings]) if scenario.buildings else np.zeros(0)
    patches, vals = [], []
    for b in scenario.buildings:
        for ring in _rings(b.footprint):
            patches.append(MplPolygon(ring[:, :2], closed=True))
            vals.append(b.height_m)
    if patches:
        pc = PatchCollection(patches, cmap="Greys", alpha=0.75, edgecolor="0.3", linewidth=0.5)
        pc.set_array(np.array(vals))
        pc.set_clim(0, max(1.0, float(heights.max()) * 1.2))
        ax.add_collection(pc)
        fig.colorbar(pc, ax=ax, shrink=0.6, label="building height (m)", location=cbar_loc)
    if scenario.flight_area is not None and not scenario.flight_area.is_empty:
        for ring in _rings(scenario.flight_area):
            ax.plot(ring[:, 0], ring[:, 1], color="tab:green", lw=0.8, ls="--", label="flight area")
    for nf in scenario.no_fly:
        for ring in _rings(nf.polygon):
            ax.fill(ring[:, 0], ring[:, 1], color="tab:red", alpha=0.15)
    track = pb.track_m if pb.track_m is not None else pb.pos_m   # the path itself, not chords
    xy = track[:, :2]
    seg = np.stack([xy[:-1], xy[1:]], axis=1)
    lc = LineCollection(seg, cmap="viridis", linewidth=2.0)
    lc.set_array(track[1:, 2])
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, shrink=0.6, label="height above ground (m)", location=cbar_loc)
    o = scenario.order
    ax.plot(o.pickup.x_m, o.pickup.y_m, "s", color="tab:blue", ms=9, label="pickup / home")
    ax.plot(o.dropoff.x_m, o.dropoff.y_m, "D", color="tab:orange", ms=9, label="drop-off")
    pnr = check.point_of_no_return if check is not None else None
    if pnr is not None:
        ax.plot(pnr["x_m"], pnr["y_m"], "*", color="tab:red", ms=16, label="point of no return")
    if check is not None and check.violations:
        vx = [v["x_m"] for v in check.violations]
        vy = [v["y_m"] for v in check.violations]
        ax.plot(vx, vy, "x", color="red", ms=10, mew=2, label="violation")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    title = f"{scenario.name}: flown track"
    if check is not None:
        title += f" - {check.verdict}"
    ax.set_title(title)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=6, fontsize=8, frameon=False)

    # --- time series
    t = pb.t_s
    axes[0].plot(t, pb.pos_m[:, 2], color="tab:blue")
    axes[0].axhline(o.ceiling_m, color="tab:red", ls=":", lw=1, label=f"ceiling {o.ceiling_m:g} m")
    axes[0].set_ylabel("height (m)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].plot(t, pb.ground_speed_mps, label="ground speed", color="tab:blue")
    axes[1].plot(t, pb.airspeed_mps, label="airspeed", color="tab:orange", alpha=0.8)
    axes[1].plot(t, pb.vel_mps[:, 2], label="vertical", color="tab:green", alpha=0.8)
    axes[1].set_ylabel("speed (m/s)")
    axes[1].legend(loc="upper right", fontsize=8)
    axes[2].plot(t[1:], pb.power_w[1:], color="tab:purple")
    axes[2].set_ylabel("power (W)")
    b = pb.battery
    axes[3].plot(t, 100 * pb.soc, color="tab:blue", label="state of charge")
    if pnr is not None:
        from .verdict import dropoff_index, return_energy_curve

        k = dropoff_index(pb, scenario) + 1
        soc_ret = 100 * b.soc(return_energy_curve(pb, scenario)[:k])
        axes[3].plot(t[:k], soc_ret, color="tab:orange", ls="--", lw=1,
                     label="SoC after a return from here")
    floor = 100 * (1 - b.usable_fraction + b.reserve_fraction)
    axes[3].axhline(floor, color="tab:red", ls=":", lw=1, label=f"reserve floor {floor:.0f} %")
    axes[3].set_ylabel("SoC (%)")
    for i in bottom:
        axes[i].set_xlabel("time (s)")
    if pnr is not None:
        for a in axes:
            a.axvline(pnr["t_s"], color="tab:red", ls="--", lw=0.8)
        axes[3].plot([], [], color="tab:red", ls="--", lw=0.8, label="point of no return")
    axes[3].legend(loc="lower left", fontsize=8)
    for i, a in enumerate(axes):
        if i not in bottom:
            a.tick_params(labelbottom=False)
    for a in axes:
        a.grid(alpha=0.3)
    if check is not None:
        axes[0].set_title(f"energy {check.energy_j / 1000:.1f} kJ of budget {check.budget_j / 1000:.1f} kJ, "
                          f"{check.duration_s:.0f} s, SoC end {100 * check.soc_end:.1f} %", fontsize=10)

    out = Path(path)
    with atomic.temp_path_for(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
