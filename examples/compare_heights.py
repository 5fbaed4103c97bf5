"""Energy per height zone on li2022-urban at 10 m and 2260 m ground elevation (Tables 8 and 9 of
Li & Liu 2022), in the paper's small area and in the 10x larger area of Table 10.

    python examples/compare_heights.py
"""

from groundplanner.planners import get_planner
from groundplanner.scenario import load_mission


def main() -> None:
    zones = get_planner("zones")
    for name in ("li2022-urban", "li2022-urban-highland"):
        scenario = load_mission(name)
        for scale in (1.0, 10.0):
            route = zones.plan(scenario, length_scale=scale)
            print(f"{name}, path length x{scale:g}: minimum-energy height {route.flight_height_m:g} m")
            for row in route.table:
                if row.get("feasible", True):
                    print(f"  {row['height_m']:6.1f} m  {row['horizontal_length_m']:9.2f} m  "
                          f"{row['total_energy_j']:11.2f} J")


if __name__ == "__main__":
    main()
