"""The pre-flight check: fly the mission items, then judge energy, clearance, ceiling, speed and
item count, and give GO or NO-GO with every reason.

It reads only the mission items and the scenario (buildings, clearances, ceiling, no-fly zones,
flight area, wind, payload, vehicle and battery), never a planner's internals, so it judges a
mission written by any tool.

Clearance rule, per piece of track between consecutive samples (so nothing slips between two
samples): for a building with footprint F and height h, with d the horizontal distance from the
piece to F and z its lowest height, the piece violates the clearance when d < clearance_h - tol and
z < h + clearance_v - tol, and is inside the building when it enters F shrunk by tol with z < h - tol.
``tol`` (default 0.1 m) is the stated numerical tolerance: Li & Liu 2022 use clearance 0, which
puts routes tangent to the building circles and at roof height, and a tangent must not count.
Near a pad (within the acceptance radius + 1 m) only "inside a building" counts, since a take-off
or landing there is where the order says it must be. Also a violation: a sample above the ceiling
(z > ceiling + tol) or below ground (z < ground - tol), a piece inside a no-fly zone's volume or
leaving the flight area grown by tol. The ceiling and a no-fly zone's floor and ceiling are heights
above the ground under the vehicle (with a DEM, docs/terrain.md; on flat ground above z = 0).

Terrain (a scenario with a DEM, docs/terrain.md): h is the roof's local z, the highest ground under
the footprint plus the building's height; and every piece must stay clearance_v + terrain_error
above the highest DEM cell within clearance_h of it ("terrain"; pads' neighbourhoods excepted, as
for buildings). On flat ground the ground is z = 0 and both rules reduce to the ones above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely

from ..energy.battery import Battery
from ..errors import InputError
from ..mission.items import Mission
from ..scenario.flown import energy_margin, flown_behaviour
from ..scenario.model import Scenario
from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import item_number
from .commands import NAV_COMMANDS, command_name, item_ref
from .margin import BASIS_CONFIDENCE, BASIS_NOMINAL, DEFAULT_CONFIDENCE
from .margin import assess as assess_margin
from .margin import decide as decide_energy
from .track import Playback, fly

DEFAULT_TOL_M = 0.1
_MAX_LISTED = 20


@dataclass(frozen=True)
class CheckResult:
    """Verdict of one mission in one scenario.

    Item numbering: ``seq`` is the index into ``mission.items`` (home not counted); ``item`` is the
    number QGroundControl and Mission Planner show, the .waypoints row (home = 0, first item = 1),
    and the one every reason and warning prints, with the command's name.

    legs: one row per flown item (seq, item, command, t_start_s, duration_s, distance_m, energy_j,
    soc_end, max_ground_speed_mps); energy_j / duration_s: totals of the flight; budget_j =
    usable - reserve; reserve_margin_j = budget_j - energy_j (>= 0 when the reserve is intact);
    violations: events (consecutive samples of one kind and building) with kind, building_id,
    t_start_s, t_end_s, seq, item, command, x_m, y_m, z_m, worst_m; point_of_no_return: see
    ``point_of_no_return``.
    """

    verdict: str
    reasons: tuple[str, ...]
    warnings: tuple[str, ...]
    legs: tuple[dict, ...]
    energy_j: float
    duration_s: float
    budget_j: float
    reserve_j: float
    reserve_margin_j: float
    soc_end: float
    violations: tuple[dict, ...]
    point_of_no_return: dict | None
    battery: Battery
    n_items: int
    max_ground_speed_mps: float
    max_airspeed_mps: float
    completed: bool
    tol_m: float = DEFAULT_TOL_M
    items_log: tuple[dict, ...] = ()
    delivery: dict | None = None
    playback: Playback | None = field(default=None, repr=False, compare=False)
    #: the calibrated energy margin (playback/margin.py): confidence, energy_at_confidence_j,
    #: p_exceed_usable, margin_source, ...; verdict_basis names the energy rule that decided
    margin: dict = field(default_factory=dict)
    verdict_basis: str = ""
    ground_energy_j: float = 0.0
    #: the lowest RTL altitude the straight returns need (``rtl_altitude_needed``), or None
    rtl_altitude: dict | None = None
    #: the operator's word that the ArduPilot vehicle has MIS_OPTIONS bit 2 set (``landing_reasons``)
    continue_after_land: bool = False

    def at_item(self, seq: int) -> dict | None:
        """{seq, command, t_arrive_s, energy_arrive_j, t_s, energy_j, soc} of item ``seq`` (its
        first completion): t_s / energy_j when it completed, *_arrive_* when the vehicle reached
        its position (before a hold there: LOITER_TIME, a waypoint's hold time), or None."""
        for row in self.items_log:
            if row["seq"] == seq:
                return row
        return None

    @property
    def go(self) -> bool:
        return self.verdict == "GO"

    def to_dict(self) -> dict[str, Any]:
        return {
            "verdict": self.verdict,
            "reasons": list(self.reasons),
            "warnings": list(self.warnings),
            "energy_j": self.energy_j,
            "duration_s": self.duration_s,
            "budget_j": self.budget_j,
            "reserve_j": self.reserve_j,
            "reserve_margin_j": self.reserve_margin_j,
            "soc_end": self.soc_end,
            "battery": self.battery.to_dict(),
            "n_items": self.n_items,
            "max_ground_speed_mps": self.max_ground_speed_mps,
            "max_airspeed_mps": self.max_airspeed_mps,
            "completed": self.completed,
            "tol_m": self.tol_m,
            "legs": [dict(r) for r in self.legs],
            "violations": [dict(v) for v in self.violations],
            "point_of_no_return": self.point_of_no_return,
            "items_log": [dict(r) for r in self.items_log],
            "delivery": self.delivery,
            "ground_energy_j": self.ground_energy_j,
            "rtl_altitude_needed_m": (self.rtl_altitude or {}).get("needed_m"),
            "rtl_altitude": self.rtl_altitude,
            "continue_after_land": self.continue_after_land,
            **self.margin,
            "verdict_basis": self.verdict_basis,
        }

    def table(self) -> str:
        """The per-leg table, totals and verdict as text (what ``groundplanner check`` prints)."""
        # "item": the number QGroundControl and Mission Planner show (home = 0, first item = 1)
        lines = [f"{'item':>4} {'command':<22} {'dist m':>9} {'time s':>8} {'energy J':>10} {'SoC end':>8}"]
        for r in self.legs:
            lines.append(f"{r['item']:>4} {r['command']:<22} {r['distance_m']:>9.1f} {r['duration_s']:>8.1f} "
                         f"{r['energy_j']:>10.0f} {100 * r['soc_end']:>7.1f}%")
        dist = sum(r["distance_m"] for r in self.legs)
        lines.append(f"{'':>4} {'total':<22} {dist:>9.1f} {self.duration_s:>8.1f} {self.energy_j:>10.0f} "
                     f"{100 * self.soc_end:>7.1f}%")
        b = self.battery
        lines.append(f"battery {b.capacity_wh:g} Wh: usable {100 * b.usable_fraction:g} %, reserve "
                     f"{100 * b.reserve_fraction:g} % -> budget {self.budget_j:.0f} J; "
                     f"reserve margin {self.reserve_margin_j:.0f} J "
                     f"({100 * self.reserve_margin_j / b.capacity_j:+.1f} % of capacity)")
        m = self.margin
        if m.get("energy_at_confidence_j") is not None:
            lines.append(f"energy at {100 * m['confidence']:g} % confidence {m['energy_at_confidence_j']:.0f} J "
                         f"(margin {100 * m['margin_relative_error']:+.1f} % from {m['margin_source']}); "
                         + _p_exceed_words(m))
        elif m:
            lines.append("energy margin unknown: " + ("no calibration from flight logs"
                                                     if m.get("margin_source") is None else
                                                     "too few held-out flights for this confidence"))
        if self.ground_energy_j:
            lines.append(f"energy includes {self.ground_energy_j:.0f} J of spool-up and spool-down on the ground")
        p = self.point_of_no_return
        if p is not None:
            delivered = (self.delivery or {}).get("delivered", True)
            where = (("the drop-off" if delivered else "the closest approach to the drop-off, no delivery")
                     if p.get("at_dropoff") else f"item {p['item']} ({p['command']})")
            # + 0.0: no "-0 m" for a coordinate a hair below zero
            lines.append(f"point of no return: t = {p['t_s']:.1f} s ({where}, x {round(p['x_m']) + 0.0:.0f} m, "
                         f"y {round(p['y_m']) + 0.0:.0f} m, z {round(p['z_m']) + 0.0:.0f} m); return from there needs "
                         f"{p['return_energy_j']:.0f} J")
        if self.rtl_altitude is not None:
            lines.append(rtl_altitude_line(self.rtl_altitude))
        for w in self.warnings:
            lines.append(f"warning: {w}")
        lines.append(f"verdict: {self.verdict}")
        for r in self.reasons:
            lines.append(f"  - {r}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- pieces


def leg_table(pb: Playback) -> list[dict]:
    """One row per run of consecutive steps booked to the same item (``Playback.step_seq``)."""
    rows: list[dict] = []
    if len(pb.t_s) < 2:
        return rows
    seqs = pb.step_seq[1:]
    step_d = np.linalg.norm(np.diff(pb.pos_m, axis=0), axis=1)
    step_e = np.diff(pb.energy_j)
    step_t = np.diff(pb.t_s)
    gs = pb.ground_speed_mps[1:]
    items = pb.mission.items
    k = 0
    while k < len(seqs):
        j = k
        while j + 1 < len(seqs) and seqs[j + 1] == seqs[k]:
            j += 1
        seq = int(seqs[k])
        rows.append({
            "seq": seq,
            "item": item_number(seq),
            "command": command_name(items[seq].command) if 0 <= seq < len(items) else "-",
            "t_start_s": float(pb.t_s[k]),
            "duration_s": float(step_t[k:j + 1].sum()),
            "distance_m": float(step_d[k:j + 1].sum()),
            "energy_j": float(step_e[k:j + 1].sum()),
            "soc_end": float(pb.soc[j + 1]),
            "max_ground_speed_mps": float(gs[k:j + 1].max()),
        })
        k = j + 1
    return rows


@dataclass(frozen=True)
class _Track:
    """The flown path as a polyline: times (M,), points (M, 3), item being flown (M,)."""

    t_s: np.ndarray
    pos_m: np.ndarray
    seq: np.ndarray

    @classmethod
    def of(cls, pb: Playback) -> "_Track":
        if pb.track_t_s is not None:
            return cls(pb.track_t_s, pb.track_m, pb.track_seq)
        return cls(pb.t_s, pb.pos_m, pb.step_seq)


def _events(mask_idx: np.ndarray, kind: str, pb: Playback, tr: _Track, *, building_id: str | None = None,
            worst: np.ndarray | None = None) -> list[dict]:
    """Group track point indices (sorted) into runs of consecutive points -> event dicts."""
    out = []
    if len(mask_idx) == 0:
        return out
    breaks = np.nonzero(np.diff(mask_idx) > 1)[0]
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(mask_idx) - 1]])
    items = pb.mission.items
    for a, b in zip(starts, ends):
        idx = mask_idx[a:b + 1]
        if worst is not None:
            w = worst[a:b + 1]
            k = int(idx[int(np.argmax(w))])
            wv = float(np.max(w))
        else:
            k, wv = int(idx[0]), 0.0
        seq = int(tr.seq[k])
        out.append({
            "kind": kind, "building_id": building_id,
            "t_start_s": float(tr.t_s[idx[0]]), "t_end_s": float(tr.t_s[idx[-1]]),
            "t_s": float(tr.t_s[k]), "seq": seq, "item": item_number(seq),
            "command": command_name(items[seq].command) if 0 <= seq < len(items) else "-",
            "x_m": float(tr.pos_m[k, 0]), "y_m": float(tr.pos_m[k, 1]), "z_m": float(tr.pos_m[k, 2]),
            "worst_m": wv,
        })
    return out


def clearance_violations(pb: Playback, scenario: Scenario, *, tol_m: float = DEFAULT_TOL_M) -> list[dict]:
    """Every violation along the flown track (see the module docstring for the rule).

    ``worst_m`` is how far inside the forbidden volume the worst sample of the event is (m)."""
    order = scenario.order
    tr = _Track.of(pb)
    xy = tr.pos_m[:, :2]
    z = tr.pos_m[:, 2]
    pts = shapely.points(xy)
    out: list[dict] = []
    ch, cv = float(order.clearance_h_m), float(order.clearance_v_m)
    r_pad = _pad_radius_m(scenario)
    near_pad = np.zeros(len(z), dtype=bool)
    for pad in (order.pickup, order.dropoff):
        near_pad |= np.hypot(xy[:, 0] - pad.x_m, xy[:, 1] - pad.y_m) <= r_pad

    # buildings: test each piece of track between consecutive samples (a segment), so nothing
    # slips between two samples however large dt is
    feet = [b.footprint for b in scenario.buildings]
    if feet and len(z) >= 2:
        segs = shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1))
        # a vertical piece (climb, descent, hover) is a point in plan: GEOS's STRtree "dwithin"
        # query misses every building near a zero-length segment
        still = np.all(xy[:-1] == xy[1:], axis=1)
        segs[still] = shapely.points(xy[:-1][still])
        zmin = np.minimum(z[:-1], z[1:])
        seg_pad = near_pad[:-1] | near_pad[1:]
        tree = _scene_tree(scenario.buildings)   # = STRtree(feet), kept per scene
        reach = max(ch, 0.0) + tol_m
        si, bi = tree.query(segs, predicate="dwithin", distance=reach)
        if len(si):
            foot = np.array(feet, dtype=object)
            # only the buildings near the track: a city has thousands, a track passes a few
            near, inv = np.unique(bi, return_inverse=True)
            inner = shapely.buffer(foot[near], -tol_m)[inv]
            d = shapely.distance(segs[si], foot[bi])
            # roofs as local z: the highest ground under the footprint plus the height
            hb = np.array([scenario.roof_m(scenario.buildings[int(j)]) for j in near])[inv]
            zs = zmin[si]
            in_volume = shapely.intersects(segs[si], inner) & (zs < hb - tol_m)
            too_close = (d < ch - tol_m) & (zs < hb + cv - tol_m) & ~seg_pad[si] & ~in_volume
            # penetration depth, sampled at the segment's ends and middle
            depth = np.zeros(len(si))
            if in_volume.any():
                k = np.nonzero(in_volume)[0]
                mids = 0.5 * (xy[si[k]] + xy[si[k] + 1])
                for probe in (xy[si[k]], mids, xy[si[k] + 1]):
                    inside = shapely.contains_xy(foot[bi[k]], probe[:, 0], probe[:, 1])
                    dd = np.where(inside, shapely.distance(shapely.points(probe), shapely.boundary(foot[bi[k]])), 0.0)
                    depth[k] = np.maximum(depth[k], dd)
                depth[k] = np.maximum(depth[k], tol_m)
            for j in np.unique(bi):
                sel = bi == j
                bid = scenario.buildings[int(j)].id
                for kind, m in (("inside building", in_volume), ("clearance", too_close)):
                    mm = sel & m
                    if not mm.any():
                        continue
                    order_idx = np.argsort(si[mm])
                    idx = si[mm][order_idx] + 1          # the sample ending the segment
                    # depth into the forbidden volume: horizontal or vertical, whichever is less
                    dh = depth[mm] if kind == "inside building" else ch - d[mm]
                    dv = hb[mm] + (0.0 if kind == "inside building" else cv) - zs[mm]
                    worst = np.minimum(dh, dv)[order_idx]
                    idx, first = np.unique(idx, return_index=True)
                    out += _events(idx, kind, pb, tr, building_id=bid, worst=worst[first])
    ceil = float(order.ceiling_m)
    ground = scenario.ground_m(xy[:, 0], xy[:, 1])
    # the ceiling is a height above the ground under the vehicle (0 on flat ground: z itself)
    agl = z - ground if scenario.terrain is not None else z
    above = np.nonzero(agl > ceil + tol_m)[0]
    ev = _events(above, "ceiling", pb, tr, worst=agl[above] - ceil)
    if scenario.terrain is not None:
        for e in ev:
            e["ground_m"] = float(scenario.ground_m(e["x_m"], e["y_m"]))
    out += ev
    below = np.nonzero(z < ground - tol_m)[0]
    out += _events(below, "below ground", pb, tr, worst=ground[below] - z[below])
    if scenario.terrain is not None and len(z) >= 2:
        out += terrain_violations(tr, pb, scenario, near_pad, tol_m=tol_m)
    if len(z) >= 2:
        segs = shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1))
        # a vertical piece (climb, descent, hover) is a point in plan: GEOS's STRtree "dwithin"
        # query misses every building near a zero-length segment
        still = np.all(xy[:-1] == xy[1:], axis=1)
        segs[still] = shapely.points(xy[:-1][still])
        zlo, zhi = np.minimum(z[:-1], z[1:]), np.maximum(z[:-1], z[1:])
        # a no-fly zone's floor and ceiling are heights above the ground under the vehicle: a
        # piece is inside when any height it spans over any ground under it falls between them
        g_lo = np.minimum(ground[:-1], ground[1:]) if scenario.terrain is not None else 0.0
        g_hi = np.maximum(ground[:-1], ground[1:]) if scenario.terrain is not None else 0.0
        for nf in scenario.no_fly:
            hit = (shapely.intersects(segs, shapely.buffer(nf.polygon, -tol_m))
                   & (zhi - g_lo >= nf.floor_m) & (zlo - g_hi <= nf.ceiling_m))
            out += _events(np.nonzero(hit)[0] + 1, "no-fly zone", pb, tr, building_id=nf.id)
        if scenario.flight_area is not None and not scenario.flight_area.is_empty:
            area = shapely.buffer(scenario.flight_area, tol_m)
            idx = np.nonzero(~shapely.covers(area, segs))[0] + 1
            dist = shapely.distance(scenario.flight_area, pts[idx])
            out += _events(idx, "outside flight area", pb, tr, worst=np.maximum(dist, tol_m))
    out.sort(key=lambda e: (e["t_start_s"], e["kind"]))
    return out


def terrain_violations(tr: "_Track", pb: Playback, scenario: Scenario, near_pad: np.ndarray, *,
                       tol_m: float = DEFAULT_TOL_M) -> list[dict]:
    """Pieces of track lower than the highest terrain cell within the horizontal clearance plus
    the vertical clearance and the terrain model's error (docs/terrain.md). Each piece between two
    track points is sampled at most a quarter cell (and 2 m) apart; a sample stands for the half-spacing about
    it (radius grown by that half) at the lowest height the piece reaches there. Pieces touching a
    pad's neighbourhood (take-off, landing) are judged by "below ground" only."""
    order = scenario.order
    ter = scenario.terrain
    p = tr.pos_m
    step = max(min(ter.cell_m / 4.0, 2.0), 0.25)
    seg = np.diff(p, axis=0)
    n = np.maximum(np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step).astype(int), 1)
    si = np.repeat(np.arange(len(seg)), n)
    k = np.concatenate([np.arange(m) for m in n])
    f = (k + 0.5) / n[si]
    sxy = p[si, :2] + f[:, None] * seg[si, :2]
    half = 0.5 * np.hypot(seg[si, 0], seg[si, 1]) / n[si]
    sz = p[si, 2] + f * seg[si, 2] - 0.5 * np.abs(seg[si, 2]) / n[si]
    radius = float(order.clearance_h_m) + float(np.max(half, initial=0.0))
    need = scenario.max_ground_near_m(sxy[:, 0], sxy[:, 1], radius) + ter.error_m + float(order.clearance_v_m)
    pad = near_pad[si] | near_pad[si + 1]
    low = (sz < need - tol_m) & ~pad
    if not low.any():
        return []
    seg_bad = np.zeros(len(seg), dtype=bool)
    worst = np.zeros(len(seg))
    np.maximum.at(worst, si[low], (need - sz)[low])
    seg_bad[si[low]] = True
    idx = np.nonzero(seg_bad)[0]
    ev = _events(idx + 1, "terrain", pb, tr, worst=worst[idx])
    # name the place by the worst sample of each event, not the end of its piece
    for e in ev:
        segs = np.nonzero(seg_bad & (tr.t_s[1:] >= e["t_start_s"]) & (tr.t_s[1:] <= e["t_end_s"]))[0]
        sel = low & np.isin(si, segs)
        j = int(np.argmax(np.where(sel, need - sz, -np.inf)))
        e["x_m"], e["y_m"], e["z_m"] = float(sxy[j, 0]), float(sxy[j, 1]), float(sz[j])
        e["ground_m"] = float(scenario.max_ground_near_m(sxy[j, 0], sxy[j, 1], radius))
    return ev


def _reverse_power_w(pb: Playback, scenario: Scenario) -> np.ndarray:
    """Power (W) of flying each step of the track backwards: ground velocity reversed, the same
    wind and payload, priced with the vehicle's model at airspeed (0 where the step was still)."""
    v = 0.5 * (pb.vel_mps[1:] + pb.vel_mps[:-1])
    z = 0.5 * (pb.pos_m[1:, 2] + pb.pos_m[:-1, 2])
    w = scenario.order.wind.vector_mps(z)
    air_h = np.hypot(-v[:, 0] - w[:, 0], -v[:, 1] - w[:, 1])
    moving = np.linalg.norm(v, axis=1) > 0.05
    alt = z + scenario.frame.ground_elevation_m
    out = np.zeros(len(v))
    payload = pb.payload_kg[:-1]
    for mass in np.unique(payload):
        sel = moving & (payload == mass)
        if sel.any():
            model = scenario.vehicle.energy(float(mass))
            out[sel] = np.asarray(model.power_w(air_h[sel], -v[sel, 2], alt[sel]), dtype=float)
    return out


def dropoff_index(pb: Playback, scenario: Scenario) -> int:
    """Sample index of the delivery: the first release (DO_GRIPPER release or DO_WINCH, with or
    without a payload), else the lowest of the samples nearest the drop-off pad horizontally."""
    rel = [n.t_s for n in pb.notes if n.kind == "release"]
    if rel:
        return int(min(np.searchsorted(pb.t_s, rel[0] - 1e-9), len(pb.t_s) - 1))
    d = np.hypot(pb.pos_m[:, 0] - scenario.order.dropoff.x_m, pb.pos_m[:, 1] - scenario.order.dropoff.y_m)
    near = np.nonzero(d <= float(d.min()) + 1.0)[0]
    # the lowest of the near samples: where it landed or hovered at the pad
    return int(near[np.argmin(pb.pos_m[near, 2])])


def _pad_radius_m(scenario: Scenario) -> float:
    return max(scenario.vehicle.acceptance_radius_m, 1.0) + 1.0


def delivery(pb: Playback, scenario: Scenario) -> dict:
    """Where the flight delivers: the first payload release (DO_GRIPPER, or a winch's line down)
    within the pad radius (acceptance radius + 1 m) of the order's drop-off, horizontally, else a
    landing on the drop-off pad (within that radius, at most 0.5 m above the pad). Returns
    {delivered, how ("release" | "landing" | None), t_s, seq, item, distance_m, x_m, y_m, z_m}: the
    delivery, or when there is none the closest approach to the drop-off (and ``released_away_m``,
    the distance of a release elsewhere, if any: a payload let go away from the pad is not
    delivered, whatever the vehicle does after)."""
    pad = scenario.order.dropoff
    r_pad = _pad_radius_m(scenario)
    t = pb.t_s
    items = pb.mission.items

    def at(t_s: float):
        return np.array([np.interp(t_s, t, pb.pos_m[:, k]) for k in range(3)])

    def row(how, t_s, seq, p, delivered):
        return {"delivered": delivered, "how": how, "t_s": float(t_s), "seq": int(seq), "item": item_number(seq),
                "command": command_name(items[seq].command) if 0 <= seq < len(items) else "-",
                "distance_m": float(math.hypot(p[0] - pad.x_m, p[1] - pad.y_m)),
                "x_m": float(p[0]), "y_m": float(p[1]), "z_m": float(p[2])}

    away = None
    for nt in pb.notes:
        if nt.kind != "release":
            continue
        p = at(nt.t_s)
        d = math.hypot(p[0] - pad.x_m, p[1] - pad.y_m)
        if d <= r_pad:
            return row("release", nt.t_s, nt.seq, p, True)
        away = d if away is None else min(away, d)
    d = np.hypot(pb.pos_m[:, 0] - pad.x_m, pb.pos_m[:, 1] - pad.y_m)
    still = np.linalg.norm(pb.vel_mps, axis=1) < 1e-6
    on_pad = np.nonzero((d <= r_pad) & (pb.pos_m[:, 2] <= scenario.pad_z_m(pad) + 0.5) & still & (pb.t_s > 0))[0]
    # a payload let go elsewhere is not delivered by landing on the pad later
    if len(on_pad) and away is None:
        k = int(on_pad[0])
        return row("landing", t[k], int(pb.step_seq[k]), pb.pos_m[k], True)
    k = int(np.argmin(d))
    out = row(None, t[k], int(pb.step_seq[k]), pb.pos_m[k], False)
    out["released_away_m"] = away
    return out


def point_of_no_return(pb: Playback, scenario: Scenario, budget_j: float) -> dict | None:
    """The last point on the way to the drop-off from which a return to launch keeps the reserve.

    At each sample k before the delivery, returning costs E_used(k) + E_back(k), where E_back is
    the energy of flying the track flown so far backwards (known clear of buildings) with the same
    wind and payload; going on costs the rest of the mission, E_total - E_used(k). The point of no
    return is the last k with E_used(k) + E_back(k) <= budget_j; ``at_dropoff`` says the return is
    possible all the way to the delivery. ``continue_and_back_energy_j`` is what going on to the
    drop-off and back costs from k (the rest of the mission, plus the way back from its end when it
    does not end at home). None when no return is possible even from the start.
    """
    if len(pb.t_s) < 2:
        return None
    k_drop = dropoff_index(pb, scenario)
    p_rev = _reverse_power_w(pb, scenario)
    dt = np.diff(pb.t_s)
    e_back = np.concatenate([[0.0], np.cumsum(p_rev * dt)])
    e_ret = pb.energy_j + e_back
    # the last sample of the stretch, from the start on, where a return keeps the reserve
    bad = np.nonzero(e_ret[: k_drop + 1] > budget_j)[0]
    k = int(bad[0] - 1) if len(bad) else k_drop
    if k < 0:
        return None
    seq = int(pb.step_seq[k])
    home = pb.pos_m[0]
    ends_home = bool(np.hypot(*(pb.pos_m[-1, :2] - home[:2])) <= max(scenario.vehicle.acceptance_radius_m, 1.0) + 1.0)
    return {
        "t_s": float(pb.t_s[k]), "index": k, "seq": seq, "item": item_number(seq),
        "command": command_name(pb.mission.items[seq].command) if 0 <= seq < len(pb.mission.items) else "-",
        "x_m": float(pb.pos_m[k, 0]), "y_m": float(pb.pos_m[k, 1]), "z_m": float(pb.pos_m[k, 2]),
        "lat_deg": float(pb.lat_deg[k]), "lon_deg": float(pb.lon_deg[k]),
        "energy_used_j": float(pb.energy_j[k]),
        "return_energy_j": float(e_back[k]),
        "continue_energy_j": float(pb.energy_j[-1] - pb.energy_j[k]),
        # on to the drop-off and back: the rest of the mission, plus, when it does not end at
        # home, the way back along the flown track from its end
        "continue_and_back_energy_j": float(pb.energy_j[-1] - pb.energy_j[k]
                                            + (0.0 if ends_home else e_back[-1])),
        "at_dropoff": bool(k == k_drop),
        "dropoff_t_s": float(pb.t_s[k_drop]),
    }


def rtl_from_point_of_no_return(mission: Mission, scenario: Scenario, pb: Playback, pnr: dict,
                                rtl_alt_m: float | None = None, needed: dict | None = None) -> str | None:
    """A warning when the vehicle's own RTL from the point of no return is not clear, else None.

    ``point_of_no_return`` prices the way back along the track flown (clear of buildings); an
    autopilot's RTL (a fence, battery or link failsafe, or `fly --on-deficit rtl`) flies instead
    a straight line at max(current height, RTL_ALT above home) to the nearest of home and the
    rally points (playback/return_path.py judges that line: buildings, terrain, no-fly zones,
    flight area, fences). RTL_ALT is the vehicle's parameter, unknown here: ArduPilot's default
    15 m unless given. ``needed`` (``rtl_altitude_needed``) names what to set instead."""
    from .return_path import DEFAULT_RTL_ALT_M, ReturnGuard, describe

    alt = DEFAULT_RTL_ALT_M if rtl_alt_m is None else float(rtl_alt_m)
    home = pb.pos_m[0]
    dests = [("home", float(home[0]), float(home[1]))]
    for i, r in enumerate(mission.rally):
        x, y = scenario.frame.to_local(r.x / 1e7, r.y / 1e7)
        dests.append((f"rally point {i + 1}", float(x), float(y)))
    q = np.array([pnr["x_m"], pnr["y_m"], pnr["z_m"]], float)
    name, x, y = min(dests, key=lambda d: math.hypot(d[1] - q[0], d[2] - q[1]))
    bad = ReturnGuard.of(mission, scenario.frame, scenario).problems(q, (x, y), max(float(q[2]), float(home[2]) + alt))
    if not bad:
        return None
    if needed is not None and needed.get("needed_m") is not None:
        fix = (f"{rtl_parameters_phrase(needed['needed_m'])} for a clear return from {needed['points'] - needed['blocked_points']} "
               f"of {needed['points']} points of the route"
               + (", and add a rally point with a clear line for the rest" if needed["blocked_points"] else ""))
    elif needed is not None:
        fix = ("no RTL altitude under the ceiling makes the line clear (a no-fly zone or an exclusion fence on it "
               "at every height): add a rally point with a clear line")
    else:
        fix = "raise RTL_ALT above the roofs in the way or add a rally point with a clear line"
    return (f"the vehicle's RTL from the point of no return (t = {pnr['t_s']:.0f} s, x {q[0]:.0f} y {q[1]:.0f} m) "
            f"flies straight to {name} at RTL_ALT {alt:g} m (ArduPilot's default) and that line is not clear: "
            f"{describe(bad)}; the point of no return is priced for the way back along the route, which an "
            f"autopilot's RTL does not fly: {fix}")


#: at most this many points of the flown track are judged for rtl_altitude_needed
RTL_SAMPLE_MAX = 120
#: ... at least this far apart along the track (m)
RTL_SAMPLE_STEP_M = 10.0


def _return_points(mission: Mission, scenario: Scenario, pb: Playback) -> list[tuple[str, float, float]]:
    """Where the vehicle's RTL goes: home (the first sample) and the mission's rally points."""
    home = pb.pos_m[0]
    dests = [("home", float(home[0]), float(home[1]))]
    for i, r in enumerate(mission.rally):
        x, y = scenario.frame.to_local(r.x / 1e7, r.y / 1e7)
        dests.append((f"rally point {i + 1}", float(x), float(y)))
    return dests


def rtl_altitude_needed(mission: Mission, scenario: Scenario, pb: Playback) -> dict:
    """The lowest RTL altitude above home at which the vehicle's RTL - straight from where it is
    to the nearest of home and the rally points at max(current height, RTL_ALT above home), as
    rtl_from_point_of_no_return - is clear (playback/return_path.py: every building's roof +
    the order's vertical clearance within its horizontal clearance, the terrain with a DEM,
    no-fly zones, flight area, fences) from every judged point of the flown track: points at
    least RTL_SAMPLE_STEP_M apart along the 3-D path, at most RTL_SAMPLE_MAX, the first and last
    included.

    Returns {needed_m (None when no height under the ceiling is clear from any point),
    floor_m, points, blocked_points, blocked_first (a sentence or None), covers, to}. A
    blocked point - a no-fly zone or an exclusion fence on the line at every height - is left
    out of needed_m: no RTL altitude makes its return clear, only a rally point can."""
    from .return_path import RTL_ALT_FLOOR_M, ReturnGuard, describe

    P = np.asarray(pb.pos_m, float)
    home_z = float(P[0, 2])
    # along the 3-D path: the climbs and descents over a pad (low returns, the hardest) count too
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]) if len(P) > 1 else np.zeros(1)
    step = max(RTL_SAMPLE_STEP_M, float(d[-1]) / RTL_SAMPLE_MAX)
    idx = sorted({int(np.searchsorted(d, v)) for v in np.arange(0.0, float(d[-1]), step)} | {len(P) - 1})
    idx = [i for i in idx if i < len(P)]
    guard = ReturnGuard.of(mission, scenario.frame, scenario)
    dests = _return_points(mission, scenario, pb)
    floor_z = home_z + RTL_ALT_FLOOR_M
    per: list[tuple[np.ndarray, tuple[float, float], float]] = []
    need_z = floor_z
    blocked: list[str] = []
    for i in idx:
        q = P[i]
        name, x, y = min(dests, key=lambda t: math.hypot(t[1] - q[0], t[2] - q[1]))
        z_here = max(float(q[2]), floor_z)
        z, why = guard.lowest_clear_z(q, (x, y), z_here)
        if z is None:
            blocked.append(f"from x {q[0]:.0f} y {q[1]:.0f} m to {name}: {describe(why)}")
            continue
        per.append((q, (x, y), float(q[2])))
        if z > float(q[2]) + 1e-9:   # not clear at the height it is at: RTL_ALT must lift it
            need_z = max(need_z, z)
    # a higher return can enter a no-fly zone a lower one passed under: raise until all hold
    for _ in range(8):
        worse = [guard.lowest_clear_z(q, xy, max(qz, need_z))[0] for q, xy, qz in per
                 if guard.problems(q, xy, max(qz, need_z))]
        if not worse:
            break
        if any(z is None for z in worse):
            need_z = None
            break
        need_z = max(worse)
    needed = None if need_z is None or (per == [] and blocked) else float(need_z - home_z)
    to = "home" + (" or the nearest rally point" if len(dests) > 1 else "")
    return {
        "needed_m": needed,
        "floor_m": RTL_ALT_FLOOR_M,
        "points": len(idx),
        "blocked_points": len(blocked),
        "blocked_first": blocked[0] if blocked else None,
        "to": to,
        "covers": (f"the straight RTL line to {to} at max(current height, RTL_ALT above home) from "
                   f"{len(idx)} points of the flown track: building roofs + the vertical clearance "
                   f"{scenario.order.clearance_v_m:g} m within the horizontal clearance "
                   f"{scenario.order.clearance_h_m:g} m"
                   + (", the terrain + clearance + terrain error" if scenario.terrain is not None else "")
                   + ", no-fly zones, the flight area and the mission's fences, under the ceiling "
                   f"{scenario.order.ceiling_m:g} m; the vehicle's minimum {RTL_ALT_FLOOR_M:g} m"),
    }


def rtl_parameters_phrase(needed_m: float) -> str:
    """What to set on the vehicle for a return height of ``needed_m`` above home, rounded up:
    ArduCopter RTL_ALT (cm), ArduPlane RTL_ALTITUDE and QuadPlane Q_RTL_ALT (m), PX4
    RTL_RETURN_ALT (m)."""
    cm = int(math.ceil(needed_m * 100 - 1e-6))
    m = int(math.ceil(needed_m - 1e-6))
    return (f"set RTL_ALT >= {cm} cm (ArduCopter) / RTL_ALTITUDE or Q_RTL_ALT >= {m} m (ArduPlane, "
            f"QuadPlane) / RTL_RETURN_ALT >= {m} m (PX4)")


def rtl_altitude_line(ra: dict) -> str:
    """The RTL altitude figure as one line for check's table and plan's output."""
    n, k = ra["points"], ra["blocked_points"]
    if ra.get("needed_m") is None:
        return (f"RTL altitude: no RTL altitude under the ceiling gives a clear straight return to {ra['to']} "
                f"from {k} of {n} points of the route (first {ra['blocked_first']}); add rally points "
                "with a clear line")
    out = (f"RTL altitude needed: {ra['needed_m']:.1f} m above home: {rtl_parameters_phrase(ra['needed_m'])} "
           f"for a clear return to {ra['to']} from {n - k} of {n} points of the route")
    if ra["needed_m"] <= ra["floor_m"] + 1e-9:
        out += " (the vehicle's minimum: the return at the height the vehicle is at is clear from each)"
    if k:
        out += (f"; from {k} points no RTL altitude under the ceiling is clear (first {ra['blocked_first']}): "
                "add rally points with a clear line")
    return out


def _fmt_kj(e_j: float) -> str:
    return f"{e_j / 1000:.1f} kJ"


#: ArduPilot's FENCE_MARGIN default (AC_FENCE_MARGIN_DEFAULT, mission.fence.FENCE_MARGIN_M)
FENCE_MARGIN_M = 2.0
#: a pad less than this inside the inclusion fence counts as on it: a position estimate at rest
#: wanders by about a metre, and ArduPilot's pre-arm check refuses whenever it falls outside
FENCE_ON_EDGE_M = 1.0
#: a flown path this much short of the margin counts as keeping it (mission.flown's clearance
#: tolerance: the builder places a route right at the inset area's edge, degE7 rounding included)
FENCE_MARGIN_TOL_M = 0.05


def _inclusion_fences(mission: Mission, scenario: Scenario) -> list:
    """The inclusion fences the autopilot holds (polygons, FENCE_POLYGON_VERTEX_INCLUSION runs of
    param1 vertices, and circles, FENCE_CIRCLE_INCLUSION of radius param1) as shapely geometries
    in the local frame."""
    out, run = [], []
    for it in mission.fence:
        if it.command == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION:
            x, y = scenario.frame.to_local(it.x / 1e7, it.y / 1e7)
            run.append((float(x), float(y)))
            if len(run) >= max(int(it.param1), 3):
                out.append(shapely.Polygon(run))
                run = []
        elif it.command == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION:
            x, y = scenario.frame.to_local(it.x / 1e7, it.y / 1e7)
            out.append(shapely.Point(float(x), float(y)).buffer(float(it.param1), 64))
    return [g for g in out if g.is_valid and g.area > 0]


def fence_at_pads(mission: Mission, scenario: Scenario) -> tuple[list[str], list[str]]:
    """(reasons, warnings) for the pads the vehicle stands on - home, where it arms, and every
    landing spot - against the inclusion fences of the mission.

    ArduPilot's pre-arm check (AC_Fence::pre_arm_check) refuses to arm a vehicle whose position
    breaches a fence ("Vehicle breaching Polygon fence"), and in the air a breach runs
    FENCE_ACTION (RTL or LAND). A pad outside the fence, or on it (less than FENCE_ON_EDGE_M
    inside: the position estimate at rest puts it outside as often as not) is a NO-GO; a pad less
    than FENCE_MARGIN_M inside arms, but its take-off and landing columns fly inside the margin
    the autopilot keeps from its fence: a warning naming the pad."""
    fences = _inclusion_fences(mission, scenario)
    if not fences:
        return [], []
    hx, hy = scenario.frame.to_local(mission.home_lat_deg, mission.home_lon_deg)
    pads = [("home (item 0)", float(hx), float(hy))]
    for i, it in enumerate(mission.items):
        if it.command in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_VTOL_LAND) and (it.x or it.y):
            x, y = scenario.frame.to_local(it.x / 1e7, it.y / 1e7)
            pads.append((f"the landing at {item_ref(mission, i)}", float(x), float(y)))
    reasons, warnings = [], []
    seen: list[tuple[float, float]] = []
    for name, x, y in pads:
        # one message per pad (a mission that lands back at home names home)
        if any(math.hypot(x - a, y - b) < 0.5 for a, b in seen):
            continue
        seen.append((x, y))
        pt = shapely.Point(x, y)
        # signed distance inside the tightest inclusion fence (negative: outside)
        inside = min((g.exterior.distance(pt) if g.covers(pt) else -g.exterior.distance(pt)) for g in fences)
        where = f"{name} at x {x:.1f} y {y:.1f} m"
        if inside < FENCE_ON_EDGE_M:
            state = f"{-inside:.1f} m outside" if inside < 0 else f"{inside:.2f} m inside"
            reasons.append(f"{where} is {state} the inclusion fence, on or beyond it: ArduPilot refuses "
                           "to arm a vehicle whose position breaches a fence (pre-arm: Vehicle breaching "
                           "Polygon fence) or runs FENCE_ACTION when it does in the air; move the pad or "
                           f"the flight area so the pad stands at least {FENCE_MARGIN_M:g} m inside")
        elif inside < FENCE_MARGIN_M:
            warnings.append(f"{where} is {inside:.1f} m inside the inclusion fence, within the "
                            f"{FENCE_MARGIN_M:g} m FENCE_MARGIN the autopilot keeps from it: its take-off "
                            "and landing fly inside the margin")
    return reasons, warnings


def fence_in_flight(mission: Mission, scenario: Scenario, pb: Playback) -> tuple[list[str], list[str]]:
    """(reasons, warnings) for the flown track against the mission's inclusion fences, away from
    the pads (``fence_at_pads`` judges those): the same rule in the air - less than
    FENCE_ON_EDGE_M inside a fence is on it, and a breach there runs FENCE_ACTION (RTL or LAND)
    in the middle of the mission: a NO-GO naming the place; less than FENCE_MARGIN_M inside is a
    warning. (The paper's Voronoi method on li2022-urban flies 0.6 m inside the area's edge.)"""
    fences = _inclusion_fences(mission, scenario)
    if not fences:
        return [], []
    xyz = pb.track_m if pb.track_m is not None and len(pb.track_m) else pb.pos_m
    if xyz is None or not len(xyz):
        return [], []
    hx, hy = scenario.frame.to_local(mission.home_lat_deg, mission.home_lon_deg)
    pads = [(float(hx), float(hy))]
    for it in mission.items:
        if it.command in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_VTOL_LAND) and (it.x or it.y):
            x, y = scenario.frame.to_local(it.x / 1e7, it.y / 1e7)
            pads.append((float(x), float(y)))
    xy = np.asarray(xyz, float)[:, :2]
    near_pad = np.zeros(len(xy), bool)
    # the way off a pad near the fence is the pad's matter (its access leg, mission.fence)
    pad_zone_m = FENCE_MARGIN_M + float(scenario.vehicle.acceptance_radius_m)
    for x, y in pads:
        near_pad |= np.hypot(xy[:, 0] - x, xy[:, 1] - y) < pad_zone_m
    xy = xy[~near_pad]
    if not len(xy):
        return [], []
    pts = shapely.points(xy)
    worst, where = math.inf, None
    for g in fences:
        d = shapely.distance(g.exterior, pts)
        signed = np.where(shapely.covers(g, pts), d, -d)
        k = int(np.argmin(signed))
        if signed[k] < worst:
            worst, where = float(signed[k]), xy[k]
    # the mission builder keeps the flown path the margin inside, to its numerical tolerance
    if worst >= FENCE_MARGIN_M - FENCE_MARGIN_TOL_M:
        return [], []
    at = f"x {where[0]:.1f} y {where[1]:.1f} m"
    if worst < FENCE_ON_EDGE_M:
        state = f"{-worst:.1f} m outside" if worst < 0 else f"{worst:.2f} m inside"
        return [f"the flown path comes {state} the inclusion fence at {at}, on or beyond it: a position "
                "error of that size is a fence breach, and the autopilot runs FENCE_ACTION (RTL or LAND) "
                "in the middle of the mission"], []
    return [], [f"the flown path comes {worst:.1f} m inside the inclusion fence at {at}, within the "
                f"{FENCE_MARGIN_M:g} m FENCE_MARGIN the autopilot keeps from it"]


def landings_then_takeoff(mission: Mission) -> list[tuple[int, int]]:
    """(land seq, take-off seq) of every NAV_LAND / NAV_VTOL_LAND that the mission follows with a
    take-off: the next navigation item after it, skipping DO items and NAV_DELAY, is NAV_TAKEOFF or
    NAV_VTOL_TAKEOFF - the test ArduPilot makes at touchdown (AP_Mission::is_takeoff_next, called
    by continue_after_land_check_for_takeoff from ArduCopter's ModeAuto::verify_land)."""
    lands = (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_VTOL_LAND)
    takeoffs = (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF)
    items = mission.items
    out: list[tuple[int, int]] = []
    for i, it in enumerate(items):
        if it.command not in lands:
            continue
        for k in range(i + 1, len(items)):
            c = items[k].command
            if c in NAV_COMMANDS and c != mavlink.MAV_CMD_NAV_DELAY:
                if c in takeoffs:
                    out.append((i, k))
                break
    return out


def landing_reasons(mission: Mission, pb: Playback, *,
                    continue_after_land: bool = False) -> tuple[list[str], list[str]]:
    """NO-GO reasons and warnings for landing mid-mission and taking off again (a land delivery
    with a return leg), as the autopilot named by ``mission.autopilot`` flies it.

    ArduPilot (MAV_AUTOPILOT 3 and anything not PX4): at touchdown ArduCopter's
    ModeAuto::verify_land disarms and leaves the mission at the NAV_LAND unless
    AP_Mission::continue_after_land_check_for_takeoff holds - MIS_OPTIONS bit 2
    (ContinueAfterLand, value 4) set and a take-off next (``landings_then_takeoff``); QuadPlane's
    check_land_complete disarms unless AP_Mission::continue_after_land (the bit alone). MIS_OPTIONS
    is 0 by default, so without ``continue_after_land`` (the operator's word that the bit is set) it
    is a NO-GO. With it, the vehicle idles landed and armed, where Copter::auto_disarm_check
    disarms after DISARM_DELAY (10 s by default) with the throttle low and the mission resets
    (AP_Arming disarm): a longer ground wait there is a NO-GO.
    PX4 (12): MissionBlock::is_mission_item_reached completes a land item when landed and the
    mission goes on; Commander::handleAutoDisarm skips COM_DISARM_LAND while landed amid an
    unfinished mission, so any wait flies (priced at idle, no reason)."""
    from .sim import AUTO_DISARM_S

    pairs = landings_then_takeoff(mission)
    reasons: list[str] = []
    warnings: list[str] = []
    if int(mission.autopilot) == mavlink.MAV_AUTOPILOT_PX4:
        return reasons, warnings
    # a landing the mission follows with navigation but no take-off: ArduPilot disarms at
    # touchdown whatever MIS_OPTIONS says (is_takeoff_next is false), the rest never flies
    lands = (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_VTOL_LAND)
    followed = {land for land, _ in pairs}
    for i, it in enumerate(mission.items):
        if it.command not in lands or i in followed:
            continue
        nxt = next((k for k in range(i + 1, len(mission.items))
                    if mission.items[k].command in NAV_COMMANDS
                    and mission.items[k].command != mavlink.MAV_CMD_NAV_DELAY), None)
        if nxt is not None:
            reasons.append(
                f"landing mid-mission: {item_ref(mission, i)} lands and {item_ref(mission, nxt)} follows "
                "without a take-off; ArduPilot disarms at touchdown and stops the mission there, so the "
                "rest of the mission would not fly: put a NAV_TAKEOFF after the landing")
    if not pairs:
        return reasons, warnings
    idle_w = float(pb.meta.get("ground_idle_power_w", 0.0))
    if not continue_after_land:
        for land, takeoff in pairs:
            reasons.append(
                f"landing mid-mission: {item_ref(mission, land)} lands and the mission takes off again at "
                f"{item_ref(mission, takeoff)}; ArduPilot disarms at touchdown and stops the mission there "
                "unless its parameter MIS_OPTIONS has bit 2 set (ContinueAfterLand, value 4; default 0), so "
                "the rest of the mission would not fly: set it on the vehicle and check with "
                "--continue-after-land")
        return reasons, warnings
    landed = {land for land, _ in pairs}
    ends = {land: takeoff for land, takeoff in pairs}
    for seq, _t, hold_s, taken_off in pb.meta.get("ground_holds", ()):
        if not taken_off:
            continue
        land = max((s for s in landed if s < seq and ends[s] > seq), default=None)
        if land is None or hold_s <= AUTO_DISARM_S:
            continue
        reasons.append(
            f"ground wait: {item_ref(mission, seq)}: a {hold_s:.0f} s wait on the ground, armed, after the "
            f"landing at {item_ref(mission, land)}; ArduPilot disarms a landed vehicle with the throttle "
            f"low after DISARM_DELAY ({AUTO_DISARM_S:g} s by default) even with MIS_OPTIONS "
            "ContinueAfterLand, and the rest of the mission does not fly: wait at most "
            f"{AUTO_DISARM_S:g} s (hover_s) or raise DISARM_DELAY on the vehicle (priced at "
            f"{idle_w:.0f} W ground idle)")
    return reasons, warnings


def check(mission: Mission, scenario: Scenario, *, battery: Battery | None = None, dt_s: float = 0.1,
          tol_m: float = DEFAULT_TOL_M, playback: Playback | None = None, allow_open_end: bool = False,
          allow_no_delivery: bool = False, confidence: float = DEFAULT_CONFIDENCE,
          continue_after_land: bool = False) -> CheckResult:
    """GO / NO-GO for ``mission`` in ``scenario`` with every reason.

    NO-GO reasons: energy beyond the budget (usable minus reserve), any clearance / building /
    ceiling / ground / no-fly / flight-area violation, a commanded speed above the vehicle's limit,
    more items (home included) than the vehicle takes, a mission that does not finish, a path the
    playback cannot fly as the autopilot would ("not modelled"), an open end - a mission that
    ends in the air, holds for ever (NAV_LOITER_UNLIM) or loops for ever (DO_JUMP repeat -1) -
    unless ``allow_open_end`` (then a warning: survey-type missions), and a mission that never
    delivers at the order's drop-off (see ``delivery``) unless ``allow_no_delivery`` (a warning).
    An ArduPilot mission that lands mid-mission and takes off again is NO-GO unless
    ``continue_after_land`` says the vehicle has MIS_OPTIONS bit 2 (ContinueAfterLand) set
    (``landing_reasons``); then, and on PX4, only a ground wait past the auto-disarm delay is.
    ``battery`` defaults to the vehicle's (``scenario.vehicle.battery``); the wind and payload are
    the order's.
    """
    if not (tol_m >= 0 and math.isfinite(tol_m)):
        raise InputError(f"tolerance must be >= 0 m, got {tol_m}")
    bat = battery if battery is not None else scenario.vehicle.battery
    veh = scenario.vehicle
    pb = playback if playback is not None else fly(mission, scenario, dt_s=dt_s, battery=bat)
    reasons: list[str] = []
    warnings: list[str] = []

    n_items = len(mission.items)
    # the vehicle stores home as item 0 (ArduPilot), as the mission builder counts it
    if n_items + 1 > veh.max_mission_items:
        reasons.append(f"too many items: {n_items} mission items + home, vehicle {veh.name} takes at "
                       f"most {veh.max_mission_items}")
    if not pb.completed:
        reasons.append(f"the mission does not finish: {pb.stop_reason or 'stopped early'}")
    if scenario.terrain is None:
        # without the ground under the route, a terrain-frame leg's flown height is unknown: the
        # autopilot follows its own terrain data, never the straight line the items span
        terr = [i for i, it in enumerate(mission.items) if it.command in NAV_COMMANDS
                and it.frame in (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)]
        if terr:
            more = f" and {len(terr) - 1} more" if len(terr) > 1 else ""
            reasons.append(f"terrain frame needs the order's DEM: {item_ref(mission, terr[0])}{more} "
                           f"{'fly' if more else 'flies'} above the terrain (MAV_FRAME_GLOBAL_TERRAIN_ALT) and the order has no "
                           "terrain model to follow (set terrain = \"dem.tif\" in the order)")
    # spool-up and spool-down on the ground, when the vehicle file says how it flies (scenario/flown.py)
    flown = flown_behaviour(veh)
    ground_j = float(flown.ground_energy_j) if flown is not None else 0.0
    energy = pb.energy_total_j + ground_j
    budget = bat.budget_j
    mres = assess_margin(energy, bat, energy_margin(veh), confidence)
    if mres.known:
        basis, e_rule, ok = decide_energy([(BASIS_CONFIDENCE, mres.energy_at_confidence_j)], budget)
        what = f"energy at {100 * mres.confidence:g} % confidence {_fmt_kj(e_rule)} (playback {_fmt_kj(energy)})"
    else:
        basis, e_rule, ok = decide_energy([(BASIS_NOMINAL, energy)], budget)
        what = f"energy {_fmt_kj(energy)}"
        if mres.margin_source is not None:   # calibrated, but too few flights for this confidence
            reasons.append(f"{mres.note}; the energy at that confidence is unknown")
        else:
            warnings.append(mres.note)
    if not ok:
        reasons.append(
            f"{what} exceeds the budget {_fmt_kj(budget)} (usable "
            f"{100 * bat.usable_fraction:g} % minus reserve {100 * bat.reserve_fraction:g} % of "
            f"{bat.capacity_wh:g} Wh); short by {_fmt_kj(e_rule - budget)}")
    viol = clearance_violations(pb, scenario, tol_m=tol_m)
    order = scenario.order
    for v in viol[:_MAX_LISTED]:
        where = f"t = {v['t_s']:.1f} s, {item_ref(mission, v['seq'])}, x {v['x_m']:.1f} y {v['y_m']:.1f} z {v['z_m']:.1f} m"
        k = v["kind"]
        if k == "inside building":
            reasons.append(f"inside building {v['building_id']} by {v['worst_m']:.2f} m at {where}")
        elif k == "clearance":
            reasons.append(f"closer than the clearance ({order.clearance_h_m:g} m horizontal, "
                           f"{order.clearance_v_m:g} m vertical) to building {v['building_id']} "
                           f"by {v['worst_m']:.2f} m at {where}")
        elif k == "ceiling" and "ground_m" in v:
            reasons.append(f"{v['z_m'] - v['ground_m']:.1f} m above the ground "
                           f"({v['ground_m'] + scenario.frame.ground_elevation_m:.1f} m AMSL), above the ceiling "
                           f"{order.ceiling_m:g} m above the ground, at {where}")
        elif k == "ceiling":
            reasons.append(f"altitude {v['z_m']:.1f} m above the ceiling {order.ceiling_m:g} m at {where}")
        elif k == "terrain":
            lat, lon = scenario.frame.to_wgs84(v["x_m"], v["y_m"])
            reasons.append(
                f"closer than the clearance ({order.clearance_v_m:g} m vertical"
                + (f" + {scenario.terrain_error_m:g} m terrain error" if scenario.terrain_error_m else "")
                + f") to the terrain (ground {v['ground_m'] + scenario.frame.ground_elevation_m:.1f} m AMSL "
                f"within {order.clearance_h_m:g} m) by {v['worst_m']:.2f} m at {where} "
                f"(lat {float(lat):.6f}, lon {float(lon):.6f})")
        elif k == "below ground":
            reasons.append(f"below ground by {v['worst_m']:.2f} m at {where}")
        elif k == "no-fly zone":
            reasons.append(f"inside no-fly zone {v['building_id']} at {where}")
        else:
            reasons.append(f"outside the flight area by {v['worst_m']:.1f} m at {where}")
    if len(viol) > _MAX_LISTED:
        reasons.append(f"... and {len(viol) - _MAX_LISTED} more violations")
    for nt in pb.notes:
        if nt.kind == "speed":
            reasons.append(f"speed above the vehicle's limit: {item_ref(mission, nt.seq)}: {nt.message}")
        elif nt.kind in ("unsupported", "wind"):
            warnings.append(f"{item_ref(mission, nt.seq)}: {nt.message}")
    for nt in pb.notes:
        if nt.kind == "not modelled":
            reasons.append(f"not modelled: {item_ref(mission, nt.seq)}: {nt.message}")
    # open ends: a delivery flight must come down by itself
    open_end = [f"{item_ref(mission, nt.seq)}: {nt.message}" for nt in pb.notes if nt.kind == "endless"]
    if pb.completed and not pb.end_landed and not open_end:
        open_end.append("the mission ends in the air (no landing or return to launch at the end)")
    for msg in dict.fromkeys(open_end):
        if allow_open_end:
            warnings.append(f"{msg} (accepted: open end allowed)")
        else:
            reasons.append(f"open end: {msg}; a survey-type mission may be checked with --allow-open-end")
    dl = delivery(pb, scenario)
    if not dl["delivered"]:
        dz = scenario.order.dropoff
        if dl.get("released_away_m") is not None:
            msg = (f"the payload is released {dl['released_away_m']:.0f} m from the order's drop-off "
                   f"(x {dz.x_m:g} y {dz.y_m:g} m), not over it")
        else:
            msg = (f"the mission never reaches the order's drop-off (x {dz.x_m:g} y {dz.y_m:g} m): no "
                   f"landing on it and no payload release over it; closest {dl['distance_m']:.0f} m "
                   f"at t = {dl['t_s']:.1f} s, {item_ref(mission, dl['seq'])}, z {dl['z_m']:.1f} m")
        if allow_no_delivery:
            warnings.append(f"{msg} (accepted: no delivery required)")
        else:
            reasons.append(f"no delivery: {msg}")
    off = float(pb.meta.get("home_alt_offset_m", 0.0))
    if abs(off) > 1.0:
        warnings.append(f"the mission's home altitude is {off:+.1f} m from the ground at home in this "
                        "scenario: relative altitudes are flown above the ground at home, where an "
                        "autopilot sets home when it arms")
    # a wait on the ground, armed: the motors idle (priced, Simulator.ground_idle_power_w);
    # before the take-off the autopilot disarms after 10 s by default with the throttle low -
    # ArduCopter's auto_disarm_check (DISARM_DELAY, landed and throttle zero, any mode) and PX4's
    # pre-take-off timeout (COM_DISARM_PRFLT); disarmed before the take-off, the mission never flies
    from .sim import AUTO_DISARM_S
    for seq, _t, hold_s, taken_off in pb.meta.get("ground_holds", ()):
        if hold_s <= AUTO_DISARM_S or taken_off:
            continue
        reasons.append(
            f"ground wait: {item_ref(mission, seq)}: a {hold_s:.0f} s wait on the ground, armed, before the "
            f"take-off; the autopilot disarms a vehicle that has not taken off after {AUTO_DISARM_S:g} s "
            "(ArduPilot DISARM_DELAY, PX4 COM_DISARM_PRFLT, both 10 s by default), so the mission "
            "never takes off: start the mission later instead (a scheduled start, waited disarmed)")
    r_land, w_land = landing_reasons(mission, pb, continue_after_land=continue_after_land)
    reasons += r_land
    warnings += w_land
    # a NAV_DELAY before the take-off (a wait on the pad) is skipped, as both autopilots do:
    # ArduPilot's AP_Mission::is_takeoff_next (behind starts_with_takeoff_cmd, which ModeAuto
    # asks before leaving the ground) and PX4's MissionFeasibilityChecker::checkTakeoff
    first_nav = next((it.command for it in mission.items
                      if it.command in NAV_COMMANDS and it.command != mavlink.MAV_CMD_NAV_DELAY), None)
    if first_nav not in (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF):
        warnings.append("the first navigation item is not a take-off: ArduPilot will not leave the "
                        "ground in AUTO (the playback flies it anyway)")
    for r_f, w_f in (fence_at_pads(mission, scenario), fence_in_flight(mission, scenario, pb)):
        reasons += r_f
        warnings += w_f
    pnr = point_of_no_return(pb, scenario, budget)
    rtl_need = rtl_altitude_needed(mission, scenario, pb)
    if pnr is None:
        warnings.append("no return to launch keeps the reserve, even from the start")
    else:
        rtl = rtl_from_point_of_no_return(mission, scenario, pb, pnr, needed=rtl_need)
        if rtl:
            warnings.append(rtl)
    legs = leg_table(pb)
    arrived = {}
    for t_a, seq, e_a in pb.arrived:
        arrived.setdefault(seq, (t_a, e_a))
    items_log = []
    for (t_s, seq), e_j in zip(pb.reached, pb.reached_energy_j):
        t_a, e_a = arrived.get(seq, (t_s, e_j))
        items_log.append({"seq": int(seq), "item": item_number(seq),
                          "command": command_name(mission.items[seq].command),
                          "t_arrive_s": float(t_a), "energy_arrive_j": float(e_a),
                          "t_s": float(t_s), "energy_j": float(e_j), "soc": float(bat.soc(e_j))})
    return CheckResult(
        verdict="GO" if not reasons else "NO-GO",
        reasons=tuple(reasons), warnings=tuple(dict.fromkeys(warnings)), legs=tuple(legs),
        energy_j=energy, duration_s=pb.duration_s, budget_j=budget, reserve_j=bat.reserve_j,
        reserve_margin_j=budget - energy, soc_end=float(pb.soc[-1]), violations=tuple(viol),
        point_of_no_return=pnr,
        battery=bat, n_items=n_items,
        max_ground_speed_mps=float(pb.ground_speed_mps.max()),
        max_airspeed_mps=float(pb.airspeed_mps.max()),
        completed=pb.completed, tol_m=tol_m, items_log=tuple(items_log), delivery=dl, playback=pb,
        margin=mres.to_dict(), verdict_basis=basis, ground_energy_j=ground_j,
        rtl_altitude=rtl_need, continue_after_land=bool(continue_after_land),
    )


def return_energy_curve(pb: Playback, scenario: Scenario) -> np.ndarray:
    """E_used + E_back at every sample (J), (N,): what a return to launch from there would need
    in total (for the plot of the point of no return)."""
    p_rev = _reverse_power_w(pb, scenario)
    return pb.energy_j + np.concatenate([[0.0], np.cumsum(p_rev * np.diff(pb.t_s))])


def _p_exceed_words(m: dict) -> str:
    """The conformal (k + 1) / (n + 1) said with what it counts: with no held-out error reaching
    the usable energy it is the least n flights can show, an upper bound, not a measured rate."""
    p, n = float(m["p_exceed_usable"]), int(m.get("margin_flights") or 0)
    k = round(p * (n + 1)) - 1 if n else None
    if k == 0:
        return (f"probability of exceeding the usable energy at most {100 * p:.1f} % (none of the {n} "
                f"held-out flights' errors reaches it; 1 in {n + 1} is the least {n} flights can show)")
    held = f" ({k} of {n} held-out flights' errors reach it)" if k is not None else ""
    return f"probability of exceeding the usable energy {100 * p:.1f} %{held}"


def _scene_tree(buildings):
    """The STRtree of the buildings' footprints (mission.flown.scene_geoms: built once per tuple of
    buildings, so a batch's orders over a city share it; the same tree as STRtree of the list)."""
    from ..mission.flown import scene_geoms

    return scene_geoms(buildings)[2]
