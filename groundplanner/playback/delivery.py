"""Delivery tasks: the payload on board and what the mission's DO_GRIPPER and DO_WINCH do to it.

MAVLink (common.xml): MAV_CMD_DO_GRIPPER param2 = GRIPPER_ACTION (0 release, 1 grab);
MAV_CMD_DO_WINCH param2 = WINCH_ACTIONS (0 relaxed, 1 relative length control, 2 rate control),
param3 = length (m, > 0 unwinds the line, < 0 winds it), param4 = rate (m/s, optional).
Both are DO commands: the autopilot starts them and goes on with the mission at once, so the
winch lowers the line during the hover item that follows.

The playback prices the delivery as flown: a winch lowering L metres at rate r carries the
payload on the line until it is down, L / r seconds after the DO_WINCH (r = param4, or
``WINCH_RATE_DEFAULT_MPS`` when the item gives none), and only then is the payload released
(energy priced with payload 0 from there); a DO_GRIPPER release lets go at once, as the mission
says. A winch the playback cannot time (relax, rate control) keeps the payload on board: the
verdict is never optimistic about a release it cannot see. Raising the line (L < 0) is booked
in ``winch_log`` with the time the line is back up.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

#: ArduPilot's WINCH_RATE_MAX default (m/s): the rate of a DO_WINCH that names none
WINCH_RATE_DEFAULT_MPS = 1.0


@dataclass(frozen=True)
class Event:
    """Something the payload did: kind 'release' or 'unsupported', at t_s, for item seq."""

    t_s: float
    seq: int
    kind: str
    message: str


class Payload:
    """Payload on board (kg), a release pending on a lowering winch, and the winch's log:
    (t_start_s, t_end_s, seq, 'lower' | 'raise', length_m)."""

    def __init__(self, kg: float) -> None:
        self.kg = float(kg)
        self.pending: tuple[float, int, str] | None = None   # (t_release_s, seq, message)
        self.winch_log: list[tuple[float, float, int, str, float]] = []

    def gripper(self, param2: float, t_s: float, seq: int) -> list[Event]:
        if int(param2) != mavlink.GRIPPER_ACTION_RELEASE:
            return []
        out = [Event(t_s, seq, "release", f"gripper release: payload {self.kg:g} kg -> 0")]
        self.kg = 0.0
        self.pending = None
        return out

    def winch(self, action: float, length_m: float, rate_mps: float, t_s: float, seq: int) -> list[Event]:
        action = int(action)
        if action != mavlink.WINCH_RELATIVE_LENGTH_CONTROL:
            what = {mavlink.WINCH_RELAXED: "relax", mavlink.WINCH_RATE_CONTROL: "rate control"}.get(action, f"action {action}")
            msg = f"DO_WINCH {what} is not timed by the playback: the payload stays on board"
            return [Event(t_s, seq, "unsupported", msg)]
        rate = float(rate_mps) if rate_mps > 0 else WINCH_RATE_DEFAULT_MPS
        L = float(length_m)
        if L == 0:
            return []
        t_end = t_s + abs(L) / rate
        self.winch_log.append((t_s, t_end, seq, "lower" if L > 0 else "raise", abs(L)))
        if L > 0 and self.pending is None:
            self.pending = (t_end, seq, f"winch delivery: payload {self.kg:g} kg lowered {L:g} m at "
                                        f"{rate:g} m/s, released {abs(L) / rate:.1f} s after the DO_WINCH")
        return []

    def release_due(self, t0_s: float, dt_s: float) -> float | None:
        """Time into the slice [t0, t0 + dt] at which the pending release falls, or None."""
        if self.pending is None or t0_s + dt_s < self.pending[0] - 1e-12:
            return None
        return max(0.0, self.pending[0] - t0_s)

    def release_now(self, t_s: float) -> Event:
        _, seq, msg = self.pending
        self.pending = None
        self.kg = 0.0
        return Event(t_s, seq, "release", msg)

    @property
    def line_up_s(self) -> float | None:
        """When the last raising of the line ends (s), or None."""
        ups = [t1 for _, t1, _, kind, _ in self.winch_log if kind == "raise"]
        return max(ups) if ups else None
