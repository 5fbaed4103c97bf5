"""Scenario input: buildings GeoJSON, order TOML, bundled missions -> a validated Scenario."""

from .buildings import load_buildings
from .missions import DEFAULT_MISSION, load_mission, mission_description, mission_names, mission_order_path
from .model import Building, Delivery, NoFlyZone, Order, Pad, Scenario, Vehicle
from .order import load_order, validate_scenario

__all__ = [
    "Building", "Delivery", "NoFlyZone", "Order", "Pad", "Scenario", "Vehicle", "DEFAULT_MISSION",
    "load_buildings", "load_mission", "load_order", "mission_description", "mission_names",
    "mission_order_path", "validate_scenario",
]
