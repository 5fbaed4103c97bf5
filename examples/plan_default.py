"""Plan the bundled default delivery (li2022-urban) with the Python API and write the outputs.

    python examples/plan_default.py [OUT_DIR]
"""

import sys

from groundplanner.pipeline import plan_scenario, write_outputs
from groundplanner.scenario import load_mission


def main(out_dir: str = "groundplanner-out") -> None:
    scenario = load_mission("li2022-urban")
    result = plan_scenario(scenario)                 # zones planner, mission items, pre-flight check
    for path in write_outputs(result, out_dir):
        print("wrote", path)
    r = result.route
    print(f"flight height {r.flight_height_m:g} m, {r.length_m:.1f} m, {r.energy_j / 1000:.2f} kJ, "
          f"verdict {result.verdict}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
