"""click options shared by the upload, download, clear and sitl commands."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from ..errors import InputError
from .signing import load_signing_key

MISSION_TYPE_CHOICES = {"mission": 0, "fence": 1, "rally": 2, "all": 255}


def link_options(f):
    """--connect URL, --baud, --target-system/--target-component, --source-system/--source-component,
    --signing-key,
    --heartbeat-timeout, --home-item/--no-home-item."""
    @click.option("--connect", "connect", required=True, metavar="URL",
                  help="pymavlink connection: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                       "tcpin:HOST:PORT or a serial device (with --baud).")
    @click.option("--baud", type=int, default=57600, show_default=True, help="Serial baud rate.")
    @click.option("--target-system", type=click.IntRange(0, 255), default=1, show_default=True,
                  help="Vehicle MAVLink system id (0 = the first vehicle heard).")
    @click.option("--target-component", type=click.IntRange(0, 255), default=1, show_default=True,
                  help="Vehicle component id (1 = autopilot; 0 = any).")
    @click.option("--source-system", type=click.IntRange(1, 255), default=255, show_default=True,
                  help="Our own MAVLink system id (give each ground station its own).")
    @click.option("--source-component", type=click.IntRange(1, 255), default=190, show_default=True,
                  help="Our own MAVLink component id (190 = MAV_COMP_ID_MISSIONPLANNER).")
    @click.option("--signing-key", type=click.Path(dir_okay=False, path_type=Path), default=None,
                  help="MAVLink 2 signing key file: 64 hex characters, or a passphrase "
                       "(secret = SHA-256 of it, as MAVProxy). See docs/link.md.")
    @click.option("--heartbeat-timeout", type=click.FloatRange(0.1, 600), default=5.0, show_default=True,
                  help="Seconds to wait for the vehicle's HEARTBEAT.")
    @click.option("--home-item/--no-home-item", "home_item", default=None,
                  help="Home travels as mission item 0 (ArduPilot). Default: yes when the "
                       "vehicle's HEARTBEAT says ArduPilot, no otherwise.")
    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        return f(*args, **kwargs)
    return wrapper


def signing_secret(path: Path | None) -> bytes | None:
    return None if path is None else load_signing_key(path)


def mission_type_of(name: str) -> int:
    try:
        return MISSION_TYPE_CHOICES[name]
    except KeyError:
        raise InputError(f"unknown mission type {name!r}; choose {', '.join(MISSION_TYPE_CHOICES)}") from None


class Bars:
    """One click progress bar per mission type, fed by the Progress callback."""

    def __init__(self, enabled: bool = True, label: str = "upload"):
        self.enabled = enabled
        self.label = label
        self._bar = None
        self._type = None
        self._done = 0

    def __call__(self, mission_type: int, done: int, total: int) -> None:
        if not self.enabled or total == 0:
            return
        if mission_type != self._type:
            self.close()
            name = {0: "mission", 1: "fence", 2: "rally"}.get(mission_type, str(mission_type))
            self._bar = click.progressbar(length=total, label=f"{self.label} {name}", file=sys.stderr)
            self._bar.__enter__()
            self._type, self._done = mission_type, 0
        self._bar.update(done - self._done)
        self._done = done

    def close(self) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None
            self._type = None
