"""Write a small order and buildings file of your own, load them and plan a delivery.

    python examples/custom_order.py [WORK_DIR]
"""

import json
import sys
import tempfile
from pathlib import Path

from groundplanner.pipeline import plan_scenario, write_outputs
from groundplanner.scenario import load_order

ORDER = """\
id = "custom-1"
vehicle = "wu2025-multirotor"
buildings = "buildings.geojson"
payload_kg = 0.5
return_to_launch = true

[origin]
lat = -35.363261
lon = 149.165230
ground_elevation_m = 584.0

[pickup]
x_m = 0.0
y_m = 0.0

[dropoff]
x_m = 800.0
y_m = 150.0

[clearance]
horizontal_m = 5.0
vertical_m = 5.0

[wind]
speed_mps = 4.0
from_deg = 270.0

[delivery]
action = "winch"
winch_height_m = 10.0
hover_s = 20.0
"""


def box(frame_lon, frame_lat, dx, dy):
    return [[frame_lon, frame_lat], [frame_lon + dx, frame_lat], [frame_lon + dx, frame_lat + dy],
            [frame_lon, frame_lat + dy], [frame_lon, frame_lat]]


def main(work: str | None = None) -> None:
    folder = Path(work or tempfile.mkdtemp(prefix="gp-custom-"))
    folder.mkdir(parents=True, exist_ok=True)
    buildings = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "id": "tower", "properties": {"height": 45},
         "geometry": {"type": "Polygon", "coordinates": [box(149.1695, -35.3630, 0.0015, 0.0012)]}},
        {"type": "Feature", "id": "block", "properties": {"building:levels": 6},
         "geometry": {"type": "Polygon", "coordinates": [box(149.1718, -35.3626, 0.0010, 0.0008)]}},
    ]}
    (folder / "buildings.geojson").write_text(json.dumps(buildings))
    (folder / "order.toml").write_text(ORDER)
    scenario = load_order(folder / "order.toml")
    result = plan_scenario(scenario)
    write_outputs(result, folder / "out")
    print(f"{scenario.name}: {result.route.length_m:.0f} m, {result.route.energy_j / 1000:.1f} kJ, "
          f"verdict {result.verdict}; files in {folder / 'out'}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
