"""The playback picture: map of the flown track over the buildings (left), and altitude, speed,
power and state of charge against time (right), with the point of no return and any violation.
Every layer drawn on the map has a legend entry; buildings carry their id where it is readable;
the title gives the verdict with the energy, the budget and the reserve margin it was judged on."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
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
        # ids where they can be read: a label needs about 1.5 % of the map's width
        span = max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
        if len(scenario.buildings) <= 300:
            for b in scenario.buildings:
                x0, y0, x1, y1 = b.footprint.bounds
                if min(x1 - x0, y1 - y0) >= 0.015 * span:
                    ax.annotate(str(b.id), b.centre, ha="center", va="center", fontsize=6, color="0.1",
                                zorder=3)
    handles = []
    if patches:
        handles.append(Patch(facecolor="0.6", edgecolor="0.3", alpha=0.75,
                             label=f"buildings ({len(scenario.buildings)}), shade = height"))
    if scenario.flight_area is not None and not scenario.flight_area.is_empty:
        for ring in _rings(scenario.flight_area):
            ax.plot(ring[:, 0], ring[:, 1], color="tab:green", lw=0.8, ls="--")
        handles.append(Line2D([], [], color="tab:green", lw=0.8, ls="--", label="flight area"))
    for nf in scenario.no_fly:
        for ring in _rings(nf.polygon):
            ax.fill(ring[:, 0], ring[:, 1], color="tab:red", alpha=0.15)
    if scenario.no_fly:
        handles.append(Patch(facecolor="tab:red", alpha=0.15, label=f"no-fly zones ({len(scenario.no_fly)})"))
    track = pb.track_m if pb.track_m is not None else pb.pos_m   # the path itself, not chords
    xy = track[:, :2]
    seg = np.stack([xy[:-1], xy[1:]], axis=1)
    lc = LineCollection(seg, cmap="viridis", linewidth=2.0)
    lc.set_array(track[1:, 2])
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, shrink=0.6, label="height above ground (m)", location=cbar_loc)
    handles.append(Line2D([], [], color=plt.get_cmap("viridis")(0.6), lw=2, label="flown track, colour = height (bar)"))
    rally = [it for it in pb.mission.rally if it.x or it.y]
    if rally:
        rx, ry = scenario.frame.to_local(np.array([it.x / 1e7 for it in rally]), np.array([it.y / 1e7 for it in rally]))
        handles += ax.plot(rx, ry, "o", color="tab:purple", ms=7, mfc="white", mew=2, ls="none",
                           label=f"rally points ({len(rally)})")
    o = scenario.order
    pnr = check.point_of_no_return if check is not None else None
    if pnr is not None:
        # under the pads' markers: at a drop-off it must not hide the drop-off
        handles += ax.plot(pnr["x_m"], pnr["y_m"], "*", color="tab:red", ms=20, ls="none", zorder=4,
                           label="point of no return")
    handles += ax.plot(o.pickup.x_m, o.pickup.y_m, "s", color="tab:blue", ms=9, ls="none", zorder=5,
                       label="pickup / home")
    handles += ax.plot(o.dropoff.x_m, o.dropoff.y_m, "D", color="tab:orange", ms=7, ls="none", zorder=5,
                       label="drop-off")
    if check is not None and check.violations:
        vx = [v["x_m"] for v in check.violations]
        vy = [v["y_m"] for v in check.violations]
        handles += ax.plot(vx, vy, "x", color="red", ms=10, mew=2, ls="none", zorder=6,
                           label=f"violations ({len(check.violations)})")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{scenario.name}: flown track")
    if check is not None:
        # the verdict with the figures it was judged on
        fig.suptitle(f"{check.verdict}: energy {check.energy_j / 1000:.1f} kJ of budget {check.budget_j / 1000:.1f} kJ "
                     f"(reserve margin {check.reserve_margin_j / 1000:+.1f} kJ), {check.duration_s:.0f} s, "
                     f"SoC end {100 * check.soc_end:.1f} %"
                     + (f"; {len(check.reasons)} reason(s), first: {check.reasons[0]}" if check.reasons else ""),
                     fontsize=11, color="tab:green" if check.verdict == "GO" else "tab:red", wrap=True)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize=8, frameon=False)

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

    out = Path(path)
    with atomic.temp_path_for(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
