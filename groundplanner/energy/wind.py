"""Steady wind, optionally varying with height.

Convention: ``from_deg`` is meteorological (direction the wind blows FROM, degrees clockwise from
true north), as in METAR and in the order file. ``vector_mps(z)`` returns the velocity of the air
mass in the local frame, (east, north) m/s, i.e. the direction it blows TO. Airspeed vector =
ground velocity - wind vector.

Between profile heights the east/north components are interpolated linearly; outside the profile
the nearest layer holds. Layers may come in any order (they are sorted by height); two layers at
the same height are refused (InputError): the profile there would depend on their order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Wind:
    """Wind layers: tuples (height_m above ground, speed_mps, from_deg), sorted by height."""

    layers: tuple[tuple[float, float, float], ...] = ()

    @classmethod
    def calm(cls) -> "Wind":
        return cls(())

    @classmethod
    def steady(cls, speed_mps: float, from_deg: float) -> "Wind":
        return cls(((0.0, float(speed_mps), float(from_deg)),))

    def __post_init__(self) -> None:
        for h, s, d in self.layers:
            if not (math.isfinite(h) and math.isfinite(s) and math.isfinite(d)):
                raise InputError("wind layer values must be finite")
            if s < 0:
                raise InputError(f"wind speed {s} m/s must be >= 0")
        hs = [layer[0] for layer in self.layers]
        if hs != sorted(hs):
            # layers may be given in any order; the profile is by height (stable: a tie is an error)
            object.__setattr__(self, "layers", tuple(sorted(self.layers, key=lambda layer: layer[0])))
        seen: dict[float, int] = {}
        for i, (h, _, _) in enumerate(self.layers):
            if h in seen:
                # np.interp would pick one of them silently, and which one by the order given
                raise InputError(f"two wind layers are at the same height {h:g} m; give each height once "
                                 "(a change of wind across a height: two layers a little apart)")
            seen[h] = i

    @property
    def is_calm(self) -> bool:
        return all(s == 0 for _, s, _ in self.layers)

    def _components(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = np.array([layer[0] for layer in self.layers], dtype=float)
        s = np.array([layer[1] for layer in self.layers], dtype=float)
        d = np.radians([layer[2] for layer in self.layers])
        # blowing FROM d means moving TOWARDS d + 180 deg
        return h, -s * np.sin(d), -s * np.cos(d)

    def vector_mps(self, z_m=0.0) -> np.ndarray:
        """Air velocity (east, north) in m/s at height z_m; shape (2,) or (..., 2) for array z."""
        z = np.asarray(z_m, dtype=float)
        if not self.layers:
            return np.zeros(z.shape + (2,))
        h, e, n = self._components()
        we = np.interp(z, h, e)
        wn = np.interp(z, h, n)
        return np.stack([we, wn], axis=-1)

    def to_dict(self) -> dict:
        return {"layers": [list(layer) for layer in self.layers]}
