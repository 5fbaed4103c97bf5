"""groundplanner: energy-aware MAVLink mission generator for delivery drones.

The pipeline runs one way (see docs/api.md):
scenario -> planner -> mission items -> files | link; playback/check read only mission items.
"""

__version__ = "0.1.0"
