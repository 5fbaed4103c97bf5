"""Shared fixtures of the zones-planner tests: the Li & Liu 2022 scene built by hand (Table 2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shapely.geometry import Point, box

from groundplanner.energy.battery import Battery
from groundplanner.frame import LocalFrame
from groundplanner.scenario.model import Building, Delivery, Order, Pad, Scenario, Vehicle

# Table 2 of 002: (serial, cx_m, cy_m, DIAMETER_m, height_m)
TABLE2 = [
    (1, 286, 528, 403, 30), (2, 237, 114, 160, 40), (3, 644, 365, 160, 40), (4, 767, 387, 70, 10),
    (5, 899, 376, 160, 50), (6, 1060, 355, 160, 30), (7, 1276, 357, 220, 20), (8, 1108, 151, 250, 50),
    (9, 1360, 109, 30, 10), (10, 1375, 73, 40, 20), (11, 1185, 543, 40, 10), (12, 1245, 541, 60, 20),
    (13, 1335, 531, 110, 30), (14, 1485, 525, 100, 30), (15, 1560, 523, 40, 10), (16, 1747, 666, 110, 10),
    (17, 1726, 414, 350, 50), (18, 1968, 373, 100, 10), (19, 770, 124, 150, 30), (20, 1963, 144, 286, 60),
]
# Table 7 of 002: height -> (the paper's method, PSO)
TABLE7 = {10: (2392.82, 2565.8), 20: (2357.32, 2553.45), 30: (2350.03, 2426.37), 40: (2350.03, 2422.67),
          50: (2331.11, 2396.9)}
# Table 3 of 002: safe nodes at 10 m
TABLE3 = {"a1": (400, 305), "b1": (503, 138), "c1": (776, 281), "d1": (954, 190), "e1": (1011, 589),
          "f1": (1167, 433), "g1": (1169, 282), "h1": (973, 167), "i1": (1405, 410), "j1": (1510, 279),
          "k1": (1318, 212), "l1": (1281, 452), "m1": (1517, 278), "n1": (1667, 123)}

AREA = box(0.0, 0.0, 2200.0, 730.0)
START = (0.0, 730.0)
GOAL = (2200.0, 0.0)


def circles_at(height_m: float) -> np.ndarray:
    return np.array([(x, y, d / 2) for _, x, y, d, h in TABLE2 if h > height_m], float).reshape(-1, 3)


def li2022_vehicle() -> Vehicle:
    return Vehicle(name="li2022-evtol", kind="vtol", mav_type=20, energy_model="li2022-evtol", energy_params={},
                   battery=Battery(capacity_wh=222.0), cruise_speed_mps=15.0, max_speed_mps=20.0,
                   climb_speed_mps=5.0, descent_speed_mps=5.0, max_accel_mps2=2.0)


def li2022_scenario(**order_changes) -> Scenario:
    """The li2022-urban mission built by hand: circles of Table 2, clearances 0."""
    buildings = tuple(
        Building(id=str(s), footprint=Point(x, y).buffer(d / 2, 64), height_m=float(h), index=s - 1,
                 circle=(float(x), float(y), d / 2))
        for s, x, y, d, h in TABLE2
    )
    order = Order(id="li2022-urban", pickup=Pad(*START), dropoff=Pad(*GOAL), vehicle=li2022_vehicle(),
                  clearance_h_m=0.0, clearance_v_m=0.0, delivery=Delivery(action="land", hover_s=0.0))
    order = dataclasses.replace(order, **order_changes)
    return Scenario(name="li2022-urban", frame=LocalFrame(-35.363261, 149.165230, 10.0), buildings=buildings,
                    order=order, flight_area=AREA)


@pytest.fixture(scope="session")
def li2022():
    return li2022_scenario()
