"""Fixtures for the corridor planner tests: the bundled wu2025-corridor mission and its corridor
(built once per session; A* and the blocks take ~2 s)."""

from __future__ import annotations

import pytest

from groundplanner.planners.corridor import build_leg_corridor
from groundplanner.planners.corridor.occupancy import airspace_from_scenario, default_resolution_m
from groundplanner.planners.corridor.planner import pad_point
from groundplanner.scenario import load_mission


@pytest.fixture(scope="session")
def scenario():
    return load_mission("wu2025-corridor")


@pytest.fixture(scope="session")
def corridor(scenario):
    o = scenario.order
    air = airspace_from_scenario(scenario)
    return build_leg_corridor(air, pad_point(o.pickup), pad_point(o.dropoff, o.delivery),
                              default_resolution_m(air))


@pytest.fixture(scope="session")
def route(scenario, corridor):
    from groundplanner.planners import corridor as cor

    return cor.plan(scenario, slots=100, corridor=corridor)
