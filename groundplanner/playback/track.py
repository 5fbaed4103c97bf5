"""Batch playback: fly a mission with the Simulator and keep the time series.

``fly`` is nothing but a loop over ``Simulator.step`` (the SITL drives the very same object), so
the series is what a vehicle following these items would do, sample by sample.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import shapely

from .. import atomic
from ..energy.battery import Battery
from ..errors import InputError
from ..mission.items import Mission
from ..scenario.model import Scenario
from .commands import item_ref
from .sim import Note, Simulator

#: hard bound on the simulated flight time of one playback (s)
DEFAULT_MAX_DURATION_S = 4 * 3600.0
#: playback gives up this long after the simulator found it can make no progress (s)
STUCK_LIMIT_S = 60.0


@dataclass(frozen=True)
class Playback:
    """Time series of one flight, one row per step; sample 0 is the state at start.

    Arrays are (N,) unless stated: t_s; pos_m (N, 3) local ENU (z above ground); lat_deg, lon_deg,
    alt_amsl_m; vel_mps (N, 3) ground velocity; airspeed_mps (horizontal, mean over the step);
    power_w (mean over the step ending at the sample); energy_j cumulative; soc (fraction of the
    capacity); current_seq (item current at the END of the step, index into mission.items);
    step_seq (item current at the START of the step: the item the step's energy is booked to);
    payload_kg; mode.
    """

    mission: Mission
    battery: Battery
    dt_s: float
    t_s: np.ndarray
    pos_m: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_amsl_m: np.ndarray
    vel_mps: np.ndarray
    airspeed_mps: np.ndarray
    power_w: np.ndarray
    energy_j: np.ndarray
    soc: np.ndarray
    current_seq: np.ndarray
    step_seq: np.ndarray
    payload_kg: np.ndarray
    mode: np.ndarray
    completed: bool
    end_landed: bool
    duration_s: float
    reached: tuple[tuple[float, int], ...] = ()   # (t_s, seq) as items completed (exact times)
    reached_energy_j: tuple[float, ...] = ()       # energy used when each of ``reached`` completed
    arrived: tuple[tuple[float, int, float], ...] = ()  # (t_s, seq, energy_j): nav item position reached
    notes: tuple[Note, ...] = ()
    stop_reason: str = ""
    #: the flown path itself: samples merged with the path's vertices between them (piece ends,
    #: arc points within 1 cm), sorted by time; (M,), (M, 3), (M,) item being flown
    track_t_s: np.ndarray | None = None
    track_m: np.ndarray | None = None
    track_seq: np.ndarray | None = None
    meta: dict = field(default_factory=dict, compare=False)

    @property
    def energy_total_j(self) -> float:
        return float(self.energy_j[-1])

    @property
    def ground_speed_mps(self) -> np.ndarray:
        return np.hypot(self.vel_mps[:, 0], self.vel_mps[:, 1])

    @property
    def distance_m(self) -> np.ndarray:
        """Cumulative 3D distance flown, (N,)."""
        d = np.linalg.norm(np.diff(self.pos_m, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(d)])

    def __len__(self) -> int:
        return len(self.t_s)

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write the series as CSV (one header row), atomically. Column ``item`` is the item being
        flown as ground stations number it (home = 0, first item = 1), as check prints it."""
        buf = io.StringIO()
        cols = ["t_s", "x_m", "y_m", "z_m", "lat_deg", "lon_deg", "alt_amsl_m", "vx_mps", "vy_mps",
                "vz_mps", "ground_speed_mps", "airspeed_mps", "power_w", "energy_j", "soc",
                "item", "payload_kg", "mode"]
        buf.write(",".join(cols) + "\n")
        gs = self.ground_speed_mps
        for k in range(len(self.t_s)):
            p, v = self.pos_m[k], self.vel_mps[k]
            buf.write(
                f"{self.t_s[k]:.3f},{p[0]:.3f},{p[1]:.3f},{p[2]:.3f},{self.lat_deg[k]:.8f},"
                f"{self.lon_deg[k]:.8f},{self.alt_amsl_m[k]:.3f},{v[0]:.4f},{v[1]:.4f},{v[2]:.4f},"
                f"{gs[k]:.4f},{self.airspeed_mps[k]:.4f},{self.power_w[k]:.3f},{self.energy_j[k]:.3f},"
                f"{self.soc[k]:.6f},{int(self.current_seq[k]) + 1},{self.payload_kg[k]:g},{self.mode[k]}\n"
            )
        return atomic.write_text(path, buf.getvalue())


def scenario_surface(scenario: Scenario) -> Callable[[float, float], float]:
    """Height (local z) of the surface a landing at (x, y) stops on: a pad (its ground plus its
    height) within the acceptance radius + 1 m of the pickup or drop-off pad, a roof (the highest
    ground under its footprint plus its height) inside a footprint, else the ground there (0 on
    flat ground; the scenario's terrain model when it has one)."""
    order = scenario.order
    r_pad = max(scenario.vehicle.acceptance_radius_m, 1.0) + 1.0
    pads = [(p.x_m, p.y_m, scenario.pad_ground_m(p) + p.height_m) for p in (order.pickup, order.dropoff)]
    feet = [b.footprint for b in scenario.buildings]
    # (the scene's tree, kept per tuple of buildings: the same tree as STRtree(feet))
    tree = _scene_tree(scenario.buildings) if feet else None
    flat = scenario.terrain is None
    roofs: dict[int, float] = {}   # priced when first landed on: a city has thousands of roofs

    def roof(k: int) -> float:
        h = roofs.get(k)
        if h is None:
            h = roofs[k] = float(scenario.roof_m(scenario.buildings[k]))
        return h

    def surface(x: float, y: float) -> float:
        for px, py, ph in pads:
            if math.hypot(x - px, y - py) <= r_pad:
                return float(ph)
        ground = 0.0 if flat else float(scenario.ground_m(x, y))
        if tree is None:
            return ground
        hits = tree.query(shapely.Point(x, y), predicate="intersects")
        return max(max(roof(int(k)) for k in hits), ground) if len(hits) else ground

    return surface


def make_simulator(mission: Mission, scenario: Scenario, *, dt_s: float = 0.1,
                   battery: Battery | None = None, price_later: bool = False) -> Simulator:
    """A Simulator for mission in scenario: its vehicle, frame, wind, payload and pad / roof
    landing surfaces (what ``fly`` and the SITL use; ``price_later``: see Simulator)."""
    return Simulator(
        mission, scenario.vehicle, scenario.frame, wind=scenario.order.wind,
        payload_kg=scenario.order.payload_kg, dt_s=dt_s,
        battery=battery if battery is not None else scenario.vehicle.battery,
        surface_m=scenario_surface(scenario),
        ground_m=scenario.follow_ground_m if scenario.terrain is not None else None,
        terrain_step_m=scenario.terrain.cell_m / 2.0 if scenario.terrain is not None else 10.0,
        price_later=price_later,
    )


def fly(mission: Mission, scenario: Scenario, *, dt_s: float = 0.1, battery: Battery | None = None,
        max_duration_s: float | None = None) -> Playback:
    """Fly ``mission`` in ``scenario`` from home: arm, AUTO from item 0, step until the mission is
    done. The battery does not stop the flight (the check needs the whole mission's energy, and
    the state of charge may go below 0). Bounded: stops after ``max_duration_s`` (default 4 h) of
    simulated time, or 60 s after the simulator found it can make no progress; ``completed`` and
    ``stop_reason`` tell.
    """
    if not mission.items:
        raise InputError("the mission has no items to fly")
    # priced after the flight, in one vectorised call of the energy model (the same energies as
    # pricing each slice as it is flown: nothing the vehicle does depends on them)
    sim = make_simulator(mission, scenario, dt_s=dt_s, battery=battery, price_later=True)
    bound_s = DEFAULT_MAX_DURATION_S if max_duration_s is None else float(max_duration_s)
    max_steps = int(math.ceil(bound_s / sim.dt_s)) + 1
    if not sim.arm() or not sim.start():  # pragma: no cover - a fresh simulator always accepts
        raise InputError("the simulator refused to start the mission")

    rows = [sim._sample()]
    step_seq = [sim.current_seq]
    stop_reason = ""
    t_done = None
    stuck = None
    for _ in range(max_steps):
        seq0 = sim.current_seq
        sim.advance()
        rows.append(sim._sample())
        step_seq.append(seq0)
        if sim.done:
            t_done = sim.t_done_s
            break
        if stuck is None:
            stuck = next((nt for nt in sim.notes if nt.kind == "stuck"), None)
        if stuck is not None and rows[-1][0] - stuck.t_s > STUCK_LIMIT_S:
            stop_reason = f"no progress on {item_ref(mission, stuck.seq)} for {STUCK_LIMIT_S:g} s: {stuck.message}"
            break
    else:
        stop_reason = f"not finished after {bound_s:g} s of flight"

    n = len(rows)
    # rows: Simulator._sample() = (t_s, pos (3,), vel (3,), airspeed, current_seq, mode, landed,
    # payload_kg, slices flown)
    t_arr = np.array([r[0] for r in rows])
    pos = np.array([r[1] for r in rows])
    seq_arr = np.array(step_seq, dtype=int)
    cum_j = sim.priced_energy_j()
    energy = cum_j[np.array([r[8] for r in rows], dtype=int)]
    power = np.zeros(n)
    power[1:] = np.diff(energy) / sim.dt_s   # the mean over the step ending at the sample
    if sim.path_log:
        extra = np.array(sim.path_log)
        tt = np.concatenate([t_arr, extra[:, 0]])
        pp = np.concatenate([pos, extra[:, 1:4]])
        ss = np.concatenate([seq_arr, extra[:, 4].astype(int)])
        order = np.argsort(tt, kind="stable")
        track = (tt[order], pp[order], ss[order])
    else:
        track = (t_arr, pos, seq_arr)
    lat, lon = scenario.frame.to_wgs84(pos[:, 0], pos[:, 1])
    last = rows[-1]

    def priced(log):   # (t_s, seq, slices flown) -> energy at that moment
        return [(t, s_, float(cum_j[k])) for t, s_, k in log]

    reached_log, arrived_log = priced(sim.reached_log), priced(sim.arrived_log)
    return Playback(
        mission=mission, battery=sim.battery, dt_s=sim.dt_s,
        t_s=t_arr,
        pos_m=pos,
        lat_deg=np.atleast_1d(np.asarray(lat, dtype=float)),
        lon_deg=np.atleast_1d(np.asarray(lon, dtype=float)),
        alt_amsl_m=pos[:, 2] + scenario.frame.ground_elevation_m,
        vel_mps=np.array([r[2] for r in rows]),
        airspeed_mps=np.array([r[3] for r in rows]),
        power_w=power,
        energy_j=energy,
        soc=np.asarray(sim.battery.soc(energy), dtype=float),
        current_seq=np.array([r[4] for r in rows], dtype=int),
        step_seq=seq_arr,
        payload_kg=np.array([r[7] for r in rows]),
        mode=np.array([r[5] for r in rows]),
        completed=t_done is not None and not any(nt.kind == "stuck" for nt in sim.notes),
        end_landed=bool(last[6]),
        duration_s=float(t_done if t_done is not None else last[0]),
        reached=tuple((t, s) for t, s, _ in reached_log),
        reached_energy_j=tuple(e for _, _, e in reached_log),
        arrived=tuple(arrived_log),
        notes=tuple(sim.notes),
        stop_reason=stop_reason,
        track_t_s=track[0], track_m=track[1], track_seq=track[2],
        meta={"samples": n, "home_alt_offset_m": float(sim.home_alt_offset_m),
              # (t_start_s, t_end_s, seq, "lower" | "raise", length_m) of every winch movement
              "winch_log": [tuple(w) for w in sim.winch_log],
              # (seq, t_s, hold_s, taken_off) of every wait begun on the ground, armed (priced at
              # the vehicle's ground idle power, Simulator.ground_idle_power_w)
              "ground_holds": [tuple(g) for g in sim.ground_holds],
              "ground_idle_power_w": float(sim.ground_idle_power_w())},
    )


def _scene_tree(buildings):
    """The STRtree of the buildings' footprints (mission.flown.scene_geoms: built once per tuple of
    buildings, so a batch's orders over a city share it; the same tree as STRtree of the list)."""
    from ..mission.flown import scene_geoms

    return scene_geoms(buildings)[2]
