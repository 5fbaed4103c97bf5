"""Shared helpers of the energy models: parameter declaration/validation and input arrays.

Every model is a frozen dataclass whose tunable fields are declared with :func:`param`, carrying
the check to apply, the unit and the source. ``build`` turns a preset plus a user mapping into a
model, and every bad value raises InputError naming the model and the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np

from ..errors import InputError

_CHECK_TEXT = {
    "pos": "a finite number > 0",
    "nonneg": "a finite number >= 0",
    "eff": "an efficiency in (0, 1]",
    "frac": "a fraction in [0, 1]",
    "bool": "true or false",
    "opt_pos": "a finite number > 0 or null",
}


def param(default: Any, *, check: str, unit: str = "", source: str = "",
          choices: tuple[str, ...] | None = None, doc: str = "") -> Any:
    """A model parameter: dataclass field with validation metadata."""
    return dataclasses.field(default=default, metadata={
        "check": check, "unit": unit, "source": source, "choices": choices, "doc": doc})


def _bad(model: str, name: str, what: str, value: Any) -> InputError:
    return InputError(f"energy model {model!r}: parameter {name!r} must be {what}, got {value!r}")


def validate_params(obj: Any) -> None:
    """Coerce numbers to float and check every :func:`param` field of a frozen dataclass."""
    model = getattr(obj, "name", type(obj).__name__)
    for f in dataclasses.fields(obj):
        check = f.metadata.get("check")
        if check is None:
            continue
        v = getattr(obj, f.name)
        if check == "bool":
            if not isinstance(v, (bool, np.bool_)):
                raise _bad(model, f.name, _CHECK_TEXT[check], v)
            object.__setattr__(obj, f.name, bool(v))
            continue
        if check == "choice":
            choices = f.metadata["choices"]
            if v not in choices:
                raise _bad(model, f.name, "one of " + ", ".join(repr(c) for c in choices), v)
            continue
        if check == "opt_pos" and v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise _bad(model, f.name, _CHECK_TEXT[check], v)
        x = float(v)
        ok = math.isfinite(x) and {
            "pos": x > 0, "opt_pos": x > 0, "nonneg": x >= 0, "eff": 0 < x <= 1, "frac": 0 <= x <= 1,
        }[check]
        if not ok:
            raise _bad(model, f.name, _CHECK_TEXT[check], v)
        object.__setattr__(obj, f.name, x)


def param_fields(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if "check" in f.metadata]


def build(cls: type, params: Mapping[str, Any] | None, **preset: Any):
    """``cls(**preset)`` with ``params`` overriding; unknown parameter names raise InputError."""
    params = dict(params or {})
    allowed = {f.name for f in param_fields(cls)} | {"payload_kg"}
    for k in params:
        if k not in allowed:
            raise InputError(
                f"energy model {preset.get('name', cls.__name__)!r}: unknown parameter {k!r} "
                f"(known: {', '.join(sorted(allowed))})"
            )
    return cls(**{**preset, **params})


def params_dict(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in param_fields(type(obj))}


def check_payload(model: str, payload_kg: Any) -> float:
    if isinstance(payload_kg, bool) or not isinstance(payload_kg, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(payload_kg)) or float(payload_kg) < 0:
        raise InputError(f"energy model {model!r}: payload_kg must be a finite number >= 0, got {payload_kg!r}")
    return float(payload_kg)


def flight_inputs(v_h_mps, v_z_mps, altitude_amsl_m) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Broadcast and check (v_h >= 0, all finite); returns arrays and whether all were scalars."""
    scalar = all(np.ndim(x) == 0 for x in (v_h_mps, v_z_mps, altitude_amsl_m))
    vh, vz, h = np.broadcast_arrays(np.asarray(v_h_mps, dtype=float), np.asarray(v_z_mps, dtype=float),
                                    np.asarray(altitude_amsl_m, dtype=float))
    if not (np.all(np.isfinite(vh)) and np.all(np.isfinite(vz))):
        raise InputError("energy model: speeds must be finite")
    if np.any(vh < 0):
        raise InputError(f"energy model: horizontal airspeed v_h_mps must be >= 0, got {vh[vh < 0].ravel()[0]:g}")
    return vh, vz, h, scalar


def out(x, scalar: bool):
    return float(x) if scalar else np.asarray(x, dtype=float)
