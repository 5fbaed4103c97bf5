"""Quadratic power fits of Wu et al. 2025 (000), section 3.1 and Table 2, and the fitting routine.

    p = P_h(|v_xy|) + P_v(v_z)                                      (eq. 33)
    P_h(v) = c0,h + c1,h v + c2,h v^2,   P_v(v) = c0,v + c1,v v + c2,v v^2   (Table 2)

Table 2 (W = 20 N): c0,h = 116.25, c1,h = 0, c2,h = 0.22, c0,v = 123.20, c1,v = 12.45, c2,v = 0.28.
The paper calls the fits "symmetric quadratic curves", but c1,v = 12.45 makes the vertical one
asymmetric (its minimum is at v_z = -22.2 m/s); it is used as printed, in signed v_z.

``fit_quadratic`` is the least-squares routine: it samples a model's horizontal curve on
[-v_h_max, v_h_max] (fitted with c1 = 0, symmetric, as the paper does) and its vertical curve on
[-v_z_max, v_z_max] (full quadratic), n points each, and reports R^2. On wu2025-multirotor with
v_max = 30 m/s (Table 2) and n = 61 (integer speeds) it gives c0,h 117.47, c2,h 0.215, R^2 0.8415
and c0,v 123.24, c1,v 12.448, c2,v 0.275, R^2 0.9748: the paper's 0.8414 and 0.9748 are the
horizontal and vertical R^2 in that order.

The fitted model is valid at the fit's density (sea level for Table 2): ``power_w`` ignores the
altitude argument. ``with_payload(kg)`` refits from the physical source model at the loaded weight
(payload 0 gives back the base coefficients, Table 2 for the preset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import InputError
from ._common import check_payload, flight_inputs, out

TABLE2_HORIZONTAL = (116.25, 0.0, 0.22)
TABLE2_VERTICAL = (123.20, 12.45, 0.28)
TABLE2_R2 = (0.8414, 0.9748)       # as reported in 000 section 3.1 (horizontal, vertical by our fit)
DEFAULT_FIT_SAMPLES = 61           # integer speeds on [-30, 30] m/s


@dataclass(frozen=True)
class QuadraticFit:
    """p(v) = c0 + c1 v + c2 v^2 in W, v in m/s (c0 W, c1 W/(m/s), c2 W/(m/s)^2)."""

    c0: float
    c1: float
    c2: float

    def __post_init__(self) -> None:
        for k in ("c0", "c1", "c2"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(float(v)):
                raise InputError(f"quadratic fit coefficient {k} must be a finite number, got {v!r}")
            object.__setattr__(self, k, float(v))
        if self.c2 < 0:
            raise InputError(f"quadratic fit coefficient c2 must be >= 0 (convex power curve), got {self.c2!r}")

    def __call__(self, v):
        v = np.asarray(v, dtype=float)
        return self.c0 + self.c1 * v + self.c2 * v**2

    def to_dict(self) -> dict:
        return {"c0": self.c0, "c1": self.c1, "c2": self.c2}


@dataclass(frozen=True)
class FittedModel:
    """eq. (33) with quadratic P_h and P_v. ``horizontal`` is in |v_xy|, ``vertical`` in signed v_z."""

    horizontal: QuadraticFit
    vertical: QuadraticFit
    name: str = "wu2025-fitted"
    payload_kg: float = 0.0
    mass_kg: float = 20.0 / 9.8
    r2_h: float | None = None
    r2_v: float | None = None
    source_model: Any = None           # physical model refitted on with_payload (None: fixed)
    base_horizontal: QuadraticFit | None = None   # coefficients at payload 0
    base_vertical: QuadraticFit | None = None
    fit_settings: dict = field(default_factory=dict)
    max_speed_mps: float = 30.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "payload_kg", check_payload(self.name, self.payload_kg))
        if self.base_horizontal is None and self.payload_kg == 0:
            object.__setattr__(self, "base_horizontal", self.horizontal)
            object.__setattr__(self, "base_vertical", self.vertical)

    def components_w(self, v_h_mps, v_z_mps, altitude_amsl_m=0.0) -> dict[str, np.ndarray]:
        vh, vz, _, _ = flight_inputs(v_h_mps, v_z_mps, altitude_amsl_m)
        return {"horizontal": self.horizontal(vh), "vertical": self.vertical(vz)}

    def horizontal_power_w(self, v_mps, altitude_amsl_m=0.0):
        return out(self.horizontal(np.abs(np.asarray(v_mps, float))), np.ndim(v_mps) == 0)

    def vertical_power_w(self, v_z_mps, altitude_amsl_m=0.0):
        return out(self.vertical(v_z_mps), np.ndim(v_z_mps) == 0)

    def power_w(self, v_h_mps, v_z_mps, altitude_amsl_m=0.0):
        """eq. (33): P_h(|v_xy|) + P_v(v_z); altitude is ignored (fit at one density)."""
        scalar = all(np.ndim(x) == 0 for x in (v_h_mps, v_z_mps, altitude_amsl_m))
        c = self.components_w(v_h_mps, v_z_mps, altitude_amsl_m)
        return out(c["horizontal"] + c["vertical"], scalar)

    def with_payload(self, payload_kg: float) -> "FittedModel":
        """The fit at the loaded weight: refit from the physical source model (docs/energy.md)."""
        kg = check_payload(self.name, payload_kg)
        if kg == self.payload_kg:
            return self
        if kg == 0 and self.base_horizontal is not None:
            mass = self.source_model.with_payload(0.0).mass_kg if self.source_model is not None else self.mass_kg
            return replace(self, horizontal=self.base_horizontal, vertical=self.base_vertical, payload_kg=0.0,
                           mass_kg=mass, r2_h=self.fit_settings.get("base_r2_h", self.r2_h),
                           r2_v=self.fit_settings.get("base_r2_v", self.r2_v))
        if self.source_model is None:
            raise InputError(f"energy model {self.name!r}: no physical source model to refit for a payload")
        s = self.fit_settings
        fm, _, _ = fit_quadratic(self.source_model.with_payload(kg), s["v_h_max_mps"], s["v_z_max_mps"],
                                 s["altitude_amsl_m"], n=s["n"], split=s["split"], name=self.name)
        return replace(fm, base_horizontal=self.base_horizontal, base_vertical=self.base_vertical,
                       fit_settings=self.fit_settings, max_speed_mps=self.max_speed_mps)

    def to_dict(self) -> dict:
        return {
            "name": self.name, "mass_kg": self.mass_kg, "payload_kg": self.payload_kg,
            "horizontal": self.horizontal.to_dict(), "vertical": self.vertical.to_dict(),
            "r2_h": self.r2_h, "r2_v": self.r2_v,
            "fit": {k: v for k, v in self.fit_settings.items()},
            "source_model": self.source_model.to_dict() if self.source_model is not None else None,
        }


def _r2(y: np.ndarray, yhat: np.ndarray) -> float:
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    ss_res = float(np.sum((y - yhat) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0


def sample_curves(model, v_h_max_mps: float, v_z_max_mps: float, altitude_amsl_m: float, n: int,
                  split: str = "auto") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]:
    """The data a fit is made from: (v_h, P_h(|v_h|), v_z, P_v(v_z), split used).

    split "components": the model's own horizontal_power_w / vertical_power_w (the eq. 33 parts of
    wu2025-multirotor, each with its own hover power — the paper's way); "increment": P_h(v) =
    power_w(v, 0) and P_v(v_z) = power_w(0, v_z) - power_w(0, 0), so the sum does not count the
    hover power twice. "auto" picks "components" when the model has them.
    """
    if split == "auto":
        split = "components" if hasattr(model, "horizontal_power_w") and hasattr(model, "vertical_power_w") \
            else "increment"
    if split not in ("components", "increment"):
        raise InputError(f"fit split must be 'auto', 'components' or 'increment', got {split!r}")
    vh = np.linspace(-v_h_max_mps, v_h_max_mps, n)
    vz = np.linspace(-v_z_max_mps, v_z_max_mps, n)
    h = float(altitude_amsl_m)
    if split == "components":
        ph = np.asarray(model.horizontal_power_w(np.abs(vh), h), float)
        pv = np.asarray(model.vertical_power_w(vz, h), float)
    else:
        ph = np.asarray(model.power_w(np.abs(vh), 0.0, h), float)
        pv = np.asarray(model.power_w(0.0, vz, h), float) - float(model.power_w(0.0, 0.0, h))
    return vh, ph, vz, pv, split


def fit_quadratic(model, v_h_max_mps: float, v_z_max_mps: float, altitude_amsl_m: float,
                  n: int = DEFAULT_FIT_SAMPLES, *, split: str = "auto",
                  name: str | None = None) -> tuple[FittedModel, float, float]:
    """Least-squares quadratic fits of a model's power curves (000 section 3.1): (model, R^2_h, R^2_v).

    Horizontal: p = c0 + c2 v^2 on n speeds in [-v_h_max, v_h_max] (symmetric, c1 = 0);
    vertical: p = c0 + c1 v + c2 v^2 on n speeds in [-v_z_max, v_z_max]. The returned model
    refits itself from ``model`` on ``with_payload``.
    """
    for label, v in (("v_h_max_mps", v_h_max_mps), ("v_z_max_mps", v_z_max_mps)):
        if not (isinstance(v, (int, float, np.integer, np.floating)) and math.isfinite(v) and v > 0):
            raise InputError(f"fit_quadratic: {label} must be a finite number > 0, got {v!r}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 3:
        raise InputError(f"fit_quadratic: n must be an integer >= 3, got {n!r}")
    vh, ph, vz, pv, used = sample_curves(model, float(v_h_max_mps), float(v_z_max_mps), altitude_amsl_m, int(n),
                                         split)
    if not (np.all(np.isfinite(ph)) and np.all(np.isfinite(pv))):
        raise InputError(f"fit_quadratic: model {model.name!r} is undefined somewhere on the speed range")
    xh = np.stack([np.ones_like(vh), vh**2], axis=1)
    ch, *_ = np.linalg.lstsq(xh, ph, rcond=None)
    xv = np.stack([np.ones_like(vz), vz, vz**2], axis=1)
    cv, *_ = np.linalg.lstsq(xv, pv, rcond=None)
    r2_h, r2_v = _r2(ph, xh @ ch), _r2(pv, xv @ cv)
    c2h, c2v = max(float(ch[1]), 0.0), max(float(cv[2]), 0.0)   # a concave fit is clipped to linear
    settings = {"v_h_max_mps": float(v_h_max_mps), "v_z_max_mps": float(v_z_max_mps),
                "altitude_amsl_m": float(altitude_amsl_m), "n": int(n), "split": used}
    fm = FittedModel(
        horizontal=QuadraticFit(float(ch[0]), 0.0, c2h),
        vertical=QuadraticFit(float(cv[0]), float(cv[1]), c2v),
        name=name or f"{model.name}-fitted", payload_kg=model.payload_kg, mass_kg=model.mass_kg,
        r2_h=r2_h, r2_v=r2_v, source_model=model, base_horizontal=None, base_vertical=None,
        fit_settings=settings, max_speed_mps=float(getattr(model, "max_speed_mps", v_h_max_mps)),
    )
    if model.payload_kg == 0:
        fm = replace(fm, base_horizontal=fm.horizontal, base_vertical=fm.vertical)
    return fm, r2_h, r2_v
