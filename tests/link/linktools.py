"""Shared helpers for the link tests (missions of N items, a tight transfer policy)."""

from __future__ import annotations

from groundplanner.link import TransferPolicy
from groundplanner.mission.items import Mission, MissionItem

MAVSDK_TIMEOUT_S = 0.1
# abandon/ack waits > 2 vehicle retry periods; download re-requests well under MAVSDK's 0.1 s
FAST = TransferPolicy(count_timeout_s=0.3, abandon_s=0.25, ack_timeout_s=0.25,
                      item_timeout_s=0.04, item_retries=8, max_restarts=30)


def make_mission(n: int, *, fence: int = 0, rally: int = 0) -> Mission:
    """N waypoints with distinct positions/params (so a swapped or duplicated item shows)."""
    items = []
    for i in range(n):
        cmd = 16 if i % 7 else 178   # a DO_CHANGE_SPEED every 7th item: no position
        if cmd == 16:
            items.append(MissionItem(command=16, param1=float(i % 3), x=473977000 + 37 * i,
                                     y=85455000 + 53 * i, z=30.0 + 0.25 * i, seq=i))
        else:
            items.append(MissionItem(command=178, frame=2, param1=1.0, param2=5.0 + i % 11,
                                     param3=-1.0, x=0, y=0, z=0.0, seq=i))
    f = tuple(MissionItem(command=5001, frame=0, param1=float(fence), x=473970000 + 1000 * (k % 2),
                          y=85450000 + 1000 * (k // 2), mission_type=1) for k in range(fence))
    r = tuple(MissionItem(command=5100, frame=3, x=473975000 + 500 * k, y=85452000, z=40.0,
                          mission_type=2) for k in range(rally))
    return Mission(home_lat_deg=47.3977, home_lon_deg=8.5455, home_alt_m=488.0,
                   items=tuple(items), fence=f, rally=r).renumbered()




def flight_mission(scenario, n_waypoints: int = 3, spacing_m: float = 40.0, height_m: float = 30.0) -> Mission:
    """Takeoff at the pickup pad, a line of waypoints north-east, land at the last one."""
    from groundplanner.link.sitl import default_home
    lat, lon, alt = default_home(scenario)
    pad = scenario.order.pickup
    items = [MissionItem(command=22, z=height_m)]
    for k in range(1, n_waypoints + 1):
        la, lo = scenario.frame.to_wgs84(pad.x_m + spacing_m * k, pad.y_m + 0.5 * spacing_m * k)
        items.append(MissionItem(command=16, x=int(round(la * 1e7)), y=int(round(lo * 1e7)), z=height_m))
    last = items[-1]
    items.append(MissionItem(command=21, x=last.x, y=last.y, z=0.0))
    return Mission(lat, lon, alt, items=tuple(items)).renumbered()
