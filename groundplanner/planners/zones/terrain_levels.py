"""Height zones over terrain (issue 19): flight levels are constant local z (constant AMSL), and at
a level the obstacles are the buildings whose roof (highest ground under the footprint + height)
plus the vertical clearance reaches it, and the terrain itself where ground + terrain error +
vertical clearance reaches it (hills as obstacles at a level, grown by the horizontal clearance).

Without a terrain model every function here returns what the flat-ground zones use (nothing
added), so the bundled missions plan exactly as before.
"""

from __future__ import annotations

import math

import numpy as np

from ...scenario.model import Scenario
from .geometry import buffer_footprint

#: spacing of the extra levels over terrain between the lowest usable level and the level that
#: clears all the terrain of the flight area
TERRAIN_LEVEL_STEP_M = 10.0
#: extra horizontal margin round terrain obstacles: the check samples a flown piece at most 2 m
#: apart and reaches half that spacing further (playback/verdict.py terrain_violations)
TERRAIN_MARGIN_M = 1.5


def terrain_clear_m(scenario: Scenario) -> float:
    """Local z clearing every DEM cell of the flight area (ground + error + vertical clearance)."""
    o = scenario.order
    return scenario.max_ground_m(scenario.flight_area) + scenario.terrain_error_m + o.clearance_v_m


def terrain_pad_floor_m(scenario: Scenario) -> float:
    """The lowest level whose terrain obstacles leave both pads free; -inf on flat ground."""
    return _pad_terrain_floor_m(scenario)


def terrain_levels(scenario: Scenario, pad_floor_m: float, ceiling_m: float) -> list[float]:
    """Extra zone heights (local z) over terrain: every TERRAIN_LEVEL_STEP_M from pad_floor_m up
    to the level clearing all terrain, and that level; [] on flat ground."""
    if scenario.terrain is None:
        return []
    top = terrain_clear_m(scenario)
    lo = max(pad_floor_m, _pad_terrain_floor_m(scenario))
    levels = list(np.arange(np.ceil(lo / TERRAIN_LEVEL_STEP_M) * TERRAIN_LEVEL_STEP_M, top, TERRAIN_LEVEL_STEP_M))
    levels.append(top)
    return [float(h) for h in levels if lo - 1e-9 <= h <= ceiling_m + 1e-9]


def _pad_terrain_floor_m(scenario: Scenario) -> float:
    """Below this level a pad sits inside a terrain obstacle (ground within the horizontal
    clearance of the pad + error + vertical clearance); -inf on flat ground."""
    if scenario.terrain is None:
        return float("-inf")
    o = scenario.order
    r = o.clearance_h_m + TERRAIN_MARGIN_M
    g = [float(scenario.max_ground_near_m(p.x_m, p.y_m, r)) for p in (o.pickup, o.dropoff)]
    return max(g) + scenario.terrain_error_m + o.clearance_v_m


def terrain_obstacles(scenario: Scenario, height_m: float, clearance_m: float | None = None,
                      offset: str = "round") -> list[tuple]:
    """(footprint, grown) pairs the planar search at height_m must avoid because of the ground:
    the cells where ground + terrain error + vertical clearance > height_m, as local polygons
    grown by TERRAIN_MARGIN_M (``footprint``, exact), then by the planning clearance
    ``clearance_m`` (default: the order's horizontal clearance) with ``offset`` joins (``grown``,
    as the buildings' polygons). [] on flat ground."""
    if scenario.terrain is None:
        return []
    o = scenario.order
    ch = float(o.clearance_h_m) if clearance_m is None else float(clearance_m)
    level_amsl = height_m + scenario.frame.ground_elevation_m - scenario.terrain_error_m - o.clearance_v_m
    out = []
    for p in scenario.terrain.above_polygons(level_amsl):
        f = p.buffer(TERRAIN_MARGIN_M, quad_segs=8, join_style="round")
        # (a round buffer's chords lie inside the exact offset: push them out by their sagitta)
        f = f.buffer(TERRAIN_MARGIN_M * (1 - math.cos(math.pi / 32)) + 1e-6, join_style="mitre")
        out.append((f, buffer_footprint(f, ch, offset=offset)))
    return out
