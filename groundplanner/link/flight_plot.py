"""`fly --plot`: planned against flown track, energy and state of charge over time, decisions."""

from __future__ import annotations

import math
import os

from .. import atomic


def plot_flight(result, plan, path: str | os.PathLike) -> None:
    """Three panels: the planned path and the flown track (lat / lon), the energy used against
    the plan's prediction at the same point of the path, and the state of charge; a dashed line at
    the moment of each decision."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.samples
    fig, (ax_map, ax_e, ax_soc) = plt.subplots(1, 3, figsize=(15, 4.8))
    if plan is not None:
        lat, lon = plan.frame.to_wgs84(plan.xyz_m[:, 0], plan.xyz_m[:, 1])
        ax_map.plot(lon, lat, "--", color="0.5", label="planned")
    ax_map.plot(s["lon"], s["lat"], "-", color="tab:blue", label="flown")
    if result.landed_at is not None:
        ax_map.plot(result.landed_at[1], result.landed_at[0], "v", color="tab:red", label="landed")
    ax_map.set_xlabel("longitude (deg)")
    ax_map.set_ylabel("latitude (deg)")
    ax_map.set_title("track")
    ax_map.legend(loc="best", fontsize=8)
    t = s["t_s"]
    ax_e.plot(t, [u / 1000 for u in s["used_j"]], label="used (vehicle counter)")
    ax_e.plot(t, [p / 1000 for p in s["plan_j"]], "--", label="plan's prediction at this point")
    ax_e.set_xlabel("time since arming (s)")
    ax_e.set_ylabel("energy (kJ)")
    ax_e.set_title("energy")
    ax_soc.plot(t, [100 * v if not math.isnan(v) else v for v in s["soc"]], color="tab:green")
    ax_soc.set_xlabel("time since arming (s)")
    ax_soc.set_ylabel("state of charge (%)")
    ax_soc.set_title("state of charge")
    for d in result.decisions:
        for ax in (ax_e, ax_soc):
            ax.axvline(d.time_s, color="tab:red", linestyle=":", linewidth=1)
        ax_e.annotate(d.action, (d.time_s, ax_e.get_ylim()[1]), fontsize=8, color="tab:red",
                      rotation=90, va="top", ha="right")
    ax_e.legend(loc="best", fontsize=8)
    fig.suptitle(f"fly: {result.exit_reason}")
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic.write_bytes(path, buf.getvalue())
