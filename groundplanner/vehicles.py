"""Vehicle presets (groundplanner/data/vehicles/*.toml) and user vehicle TOML files.

A vehicle file holds the kinematic limits, an [energy] table (model name + parameter overrides of
that model's preset) and a [battery] table; optional [flown] (the flown behaviour a calibration
measured: numbers whose names end in a unit) and [calibration] (provenance and figures) tables;
see docs/inputs.md for every field.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from .energy.battery import Battery
from .errors import InputError
from .scenario.fields import Table, load_toml
from .scenario.model import Vehicle

KINDS = ("multirotor", "vtol")


def preset_names() -> list[str]:
    folder = resources.files("groundplanner") / "data" / "vehicles"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _preset_path(name: str) -> Path:
    return Path(str(resources.files("groundplanner") / "data" / "vehicles" / f"{name}.toml"))


def load_vehicle(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None,
                 *, base_dir: Path | None = None, where: str | None = None) -> Vehicle:
    """A preset by name, or a vehicle TOML by path (relative to base_dir), with optional overrides
    (same keys as the file; [energy] and [battery] sub-tables merge key by key)."""
    s = str(name_or_path)
    if s in preset_names():
        path = _preset_path(s)
    else:
        path = Path(s)
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        if not path.suffix == ".toml" or not path.exists():
            raise InputError(
                f"unknown vehicle {s!r}: not a preset ({', '.join(preset_names())}) nor an existing .toml file",
                where=where,
            )
    data, text = load_toml(path)
    src_text: str | None = text
    if overrides:
        data = _merge(data, dict(overrides))
        src_text = None
    return vehicle_from_table(Table(data, file=path if not overrides else (where or path), text=src_text))


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def vehicle_from_table(t: Table) -> Vehicle:
    name = t.string("name")
    kind = t.string("kind", choices=KINDS)
    energy = t.table("energy", required=True)
    model = energy.string("model")
    params = {k: v for k, v in energy.data.items() if k != "model"}
    for k in params:
        energy.raw(k)
    bt = t.table("battery", required=True)
    battery = Battery(
        capacity_wh=bt.number("capacity_wh", min=0, strict_min=True, unit="Wh"),
        usable_fraction=bt.number("usable_fraction", 0.9, min=0, strict_min=True, max=1),
        reserve_fraction=bt.number("reserve_fraction", 0.2, min=0, max=1),
        source=bt.string("source", ""),
    )
    if battery.reserve_fraction >= battery.usable_fraction:
        raise bt.error("reserve_fraction", "must be below usable_fraction")
    bt.finish()
    flown: dict[str, Any] = {}
    ft = t.table("flown")
    if ft is not None:
        for k in list(ft.data):
            v = ft.raw(k)
            if k.endswith(("_s", "_mps", "_mps2", "_m", "_w")):
                ft.number(k, min=0, unit=k.rsplit("_", 1)[-1])
            flown[k] = v
    ct = t.table("calibration")
    calibration = dict(ct.data) if ct is not None else {}
    v = Vehicle(
        name=name,
        kind=kind,
        mav_type=t.integer("mav_type", 2 if kind == "multirotor" else 20, min=0),
        energy_model=model,
        energy_params=params,
        battery=battery,
        cruise_speed_mps=t.number("cruise_speed_mps", min=0, strict_min=True, max=100, unit="m/s"),
        max_speed_mps=t.number("max_speed_mps", min=0, strict_min=True, max=150, unit="m/s"),
        climb_speed_mps=t.number("climb_speed_mps", min=0, strict_min=True, max=50, unit="m/s"),
        descent_speed_mps=t.number("descent_speed_mps", min=0, strict_min=True, max=50, unit="m/s"),
        max_accel_mps2=t.number("max_accel_mps2", min=0, strict_min=True, max=50, unit="m/s^2"),
        acceptance_radius_m=t.number("acceptance_radius_m", 2.0, min=0, strict_min=True, max=500, unit="m"),
        max_mission_items=t.integer("max_mission_items", 700, min=2),
        transition_speed_mps=t.number("transition_speed_mps", 0.0, min=0, unit="m/s"),
        description=t.string("description", ""),
        flown=flown,
        calibration=calibration,
        min_speed_mps=t.number("min_speed_mps", 1.0, min=0, strict_min=True, max=100, unit="m/s"),
        max_vertical_accel_mps2=t.number("max_vertical_accel_mps2", None, min=0, strict_min=True, max=50,
                                         unit="m/s^2"),
    )
    if v.cruise_speed_mps > v.max_speed_mps:
        raise t.error("cruise_speed_mps", f"cruise speed {v.cruise_speed_mps:g} m/s exceeds max_speed_mps {v.max_speed_mps:g}")
    if v.min_speed_mps > v.cruise_speed_mps:
        raise t.error("min_speed_mps", f"minimum speed {v.min_speed_mps:g} m/s exceeds cruise_speed_mps "
                                       f"{v.cruise_speed_mps:g}")
    t.finish()
    try:
        v.energy(0.0)
    except InputError as err:
        raise InputError(f"energy model: {err}", where=t._where("energy")) from None
    except ImportError:
        pass
    return v
