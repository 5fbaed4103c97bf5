"""Synthetic cities for tests and benchmarks: jittered grids of rotated rectangular footprints.

Reproducible from the seed. Spacing ~ 50 m between building centres, footprints 12-36 m per side,
heights log-normal around 18 m rounded to whole metres (5-90 m), like a mid-rise city district.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import box


def synthetic_city(n_buildings: int, *, seed: int = 0, spacing_m: float = 50.0, keep_free=()):
    """(footprints (n,) shapely Polygons, heights_m (n,), area Polygon) of a square district.

    ``keep_free``: points (x, y) around which no building is placed within 30 m.
    """
    rng = np.random.default_rng(seed)
    side = int(math.ceil(math.sqrt(n_buildings)))
    ij = np.array([(i, j) for i in range(side) for j in range(side)])[:n_buildings]
    centres = (ij + 0.5) * spacing_m + rng.uniform(-6, 6, size=(n_buildings, 2))
    w = rng.uniform(12, 36, size=n_buildings)
    d = rng.uniform(12, 36, size=n_buildings)
    rot = rng.uniform(-0.35, 0.35, size=n_buildings)
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    local = corners[None, :, :] * np.stack([w, d], axis=1)[:, None, :]
    c, s = np.cos(rot)[:, None], np.sin(rot)[:, None]
    xs = local[..., 0] * c - local[..., 1] * s + centres[:, 0:1]
    ys = local[..., 0] * s + local[..., 1] * c + centres[:, 1:2]
    polys = shapely.polygons(np.stack([xs, ys], axis=-1))
    heights = np.clip(np.round(rng.lognormal(math.log(18.0), 0.5, size=n_buildings)), 5, 90)
    area = box(0.0, 0.0, side * spacing_m, side * spacing_m)
    if keep_free:
        pts = shapely.points(np.asarray(keep_free, float))
        bad = np.zeros(n_buildings, bool)
        for p in pts:
            bad |= shapely.dwithin(polys, p, 30.0)
        polys, heights = polys[~bad], heights[~bad]
    return polys, heights, area
