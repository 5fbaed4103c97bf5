"""Fixtures for the corridor planner tests: the bundled wu2025-corridor mission and its corridor
(built once per session; A* and the blocks take ~2 s)."""

from __future__ import annotations

import pytest

from groundplanner.planners.corridor import build_leg_corridor
from groundplanner.planners.corridor.occupancy import airspace_from_scenario, default_resolution_m
from groundplanner.planners.corridor.planner import leg_endpoints, takeoff_height_m
from groundplanner.scenario import load_mission


@pytest.fixture(scope="session")
def scenario():
    return load_mission("wu2025-corridor")


@pytest.fixture(scope="session")
def corridor(scenario):
    start, end, _, _ = leg_endpoints(scenario)
    air = airspace_from_scenario(scenario, extra_clearance_h_m=scenario.vehicle.acceptance_radius_m,
                                 floor_m=min(takeoff_height_m(scenario.order), start[2], end[2]))
    return build_leg_corridor(air, start, end, default_resolution_m(air))


@pytest.fixture(scope="session")
def route(scenario, corridor):
    from groundplanner.planners import corridor as cor

    return cor.plan(scenario, slots=100, corridor=corridor)
