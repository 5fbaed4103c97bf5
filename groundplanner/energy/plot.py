"""Power-vs-speed curves with their components (like Figures 5 and 8 of Wu et al. 2025).

Panel 1: horizontal flight, power against airspeed at v_z = 0, each component and the total;
panel 2: vertical flight, power against v_z at v_h = 0; panel 3: energy per metre over the ground
against ground speed in still air and along/against the wind. Written atomically (PNG/SVG/PDF by
the file suffix) with the matplotlib Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import temp_path_for
from ..errors import InputError
from .flight import derived_figures


def plot_curves(model, path: str | Path, altitude_amsl_m: float = 0.0, *, wind_mps: float = 0.0,
                v_z_max_mps: float = 10.0, max_speed_mps: float | None = None, title: str | None = None) -> Path:
    """Draw the curves of ``model`` at one altitude to ``path``; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise InputError(f"curves file {str(path)!r}: suffix must be .png, .svg or .pdf")
    vmax = float(max_speed_mps if max_speed_mps is not None else getattr(model, "max_speed_mps", 30.0))
    v = np.linspace(0.0, vmax, 601)
    vz = np.linspace(-v_z_max_mps, v_z_max_mps, 401)
    h = float(altitude_amsl_m)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), constrained_layout=True)

    ax = axes[0]
    comps = model.components_w(v, np.zeros_like(v), h)
    for k, c in comps.items():
        if np.any(np.abs(c) > 1e-9):
            ax.plot(v, c, lw=1.2, ls="--", label=k.replace("_", " "))
    ax.plot(v, model.power_w(v, np.zeros_like(v), h), lw=2.2, color="k", label="total")
    still = derived_figures(model, h, 0.0, max_speed_mps=vmax)
    ax.axvline(still["min_power_speed_mps"], color="tab:green", lw=0.8,
               label=f"min power {still['min_power_speed_mps']:.1f} m/s")
    ax.axvline(still["max_range_speed_mps"], color="tab:red", lw=0.8,
               label=f"max range {still['max_range_speed_mps']:.1f} m/s")
    ax.set(xlabel="horizontal airspeed (m/s)", ylabel="battery power (W)", title="horizontal flight (v_z = 0)")
    ax.legend(fontsize=8)

    ax = axes[1]
    comps = model.components_w(np.zeros_like(vz), vz, h)
    for k, c in comps.items():
        if np.any(np.abs(c) > 1e-9):
            ax.plot(vz, c, lw=1.2, ls="--", label=k.replace("_", " "))
    ax.plot(vz, model.power_w(np.zeros_like(vz), vz, h), lw=2.2, color="k", label="total")
    ax.set(xlabel="vertical speed v_z (m/s, + up)", ylabel="battery power (W)", title="vertical flight (v_h = 0)")
    ax.legend(fontsize=8)

    ax = axes[2]
    for w, label in ((0.0, "still air"), (abs(wind_mps), "headwind"), (-abs(wind_mps), "tailwind")):
        if label != "still air" and wind_mps == 0:
            continue
        vg = np.linspace(0.5 + max(-w, 0.0), vmax - max(w, 0.0), 400)
        e = model.power_w(vg + w, np.zeros_like(vg), h) / vg
        ax.plot(vg, e, label=f"{label} ({abs(w):.1f} m/s)" if w else label)
    ax.set(xlabel="ground speed (m/s)", ylabel="energy per metre (J/m)", title="level flight over the ground")
    ax.set_ylim(bottom=0, top=min(float(np.nanmax(e)), 4 * still["max_range_energy_per_m_j"]))
    ax.legend(fontsize=8)

    fig.suptitle(title or f"{model.name}: mass {model.mass_kg:.2f} kg (payload {model.payload_kg:g} kg), "
                          f"{h:g} m AMSL")
    with temp_path_for(path) as tmp:
        fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".").lower())
    plt.close(fig)
    return path
