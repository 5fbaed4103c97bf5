"""Planners: each is a module with ``plan(scenario, **options) -> Route`` and
``plot(scenario, route, path)``. ``get_planner(name)`` imports one by name."""

from __future__ import annotations

import importlib

from ..errors import InputError

PLANNER_NAMES = ("zones", "corridor")


def get_planner(name: str):
    if name not in PLANNER_NAMES:
        raise InputError(f"unknown planner {name!r}; choose one of {', '.join(PLANNER_NAMES)}", where="--planner")
    return importlib.import_module(f"{__name__}.{name}")
