"""One exception family for the whole package; the CLI maps each class to an exit code.

exit 1: InfeasibleError (no route, mission time too short, NO-GO verdict)
exit 2: InputError (bad file, field, geometry, parameter, usage)
exit 3: LinkError (MAVLink connection, timeout, rejected transfer)
exit 4: anything else reaching the CLI: a bug (cli.py prints one line asking for a report)
"""

from __future__ import annotations


class GroundPlannerError(Exception):
    """Base class. ``str(err)`` is the one-line message shown to the user."""

    exit_code = 1

    def __init__(self, message: str, *, where: str | None = None):
        self.message = message
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)


class InputError(GroundPlannerError, ValueError):
    """Bad input: malformed file, unknown or missing field, invalid geometry or parameter."""

    exit_code = 2


class InfeasibleError(GroundPlannerError):
    """The request is well formed but cannot be met (no route, time below minimum, NO-GO)."""

    exit_code = 1


class LinkError(GroundPlannerError):
    """MAVLink link failure: no heartbeat, timeout, transfer refused (carries the result code)."""

    exit_code = 3

    def __init__(self, message: str, *, where: str | None = None, result: int | None = None):
        self.result = result
        super().__init__(message, where=where)
