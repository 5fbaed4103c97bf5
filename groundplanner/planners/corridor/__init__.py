"""Corridor planner (Wu et al. 2025, sections 2.2-3): 3D A* on a voxel grid, safe flight
blocks, the time-discretised energy QCP (eqs. 25-35), Algorithm 1 (time reallocation),
Algorithm 2 (minimum mission time) and the energy-optimal mission time in a window.

    from groundplanner.planners import corridor
    route = corridor.plan(scenario, slots=100)          # -> groundplanner.planners.route.Route
    corridor.plot(scenario, route, "plan.png")

See docs/corridor.md.
"""

from __future__ import annotations

from .planner import SOLVERS, Corridor, build_leg_corridor, plan
from .plot import plot
from .qcp import CorridorQCP, PowerFit, Trajectory, assemble, energy_j, solve_cvxpy, solve_direct

__all__ = ["plan", "plot", "SOLVERS", "Corridor", "build_leg_corridor", "CorridorQCP", "PowerFit",
           "Trajectory", "assemble", "energy_j", "solve_cvxpy", "solve_direct"]
