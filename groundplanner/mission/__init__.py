"""Mission generation: Route -> MAVLink mission items, speed commands, geofence and rally points."""

from .build import build_mission
from .items import Mission, MissionItem, deg_to_e7

__all__ = ["build_mission", "Mission", "MissionItem", "deg_to_e7"]
