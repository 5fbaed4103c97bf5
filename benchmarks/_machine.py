"""What every benchmark's JSON records about the machine it ran on (the machine is shared:
the load average says how busy it was)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def machine_info(**versions) -> dict:
    """Python, platform, CPU model and count, load average (1, 5, 15 min) and the given versions."""
    info = {"python": platform.python_version(), "platform": platform.platform(),
            "cpu": cpu_model(), "cores": os.cpu_count(), **versions}
    try:
        info["cores_usable"] = len(os.sched_getaffinity(0))
    except AttributeError:
        pass
    try:
        info["loadavg_1_5_15"] = list(os.getloadavg())
    except OSError:
        pass
    return info
