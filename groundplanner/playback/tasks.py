"""Items -> tasks: the phases (paths and holds) the simulator flies for each navigation item.

``TaskBuilder`` is the part of ``Simulator`` that turns ``mission.items[seq]`` into a ``path.Task``
from where the vehicle is: straight legs with cut corners (fillets), take-off, landing, return to
launch, delays, loiter circles and helices, ArduPilot's spline, and the speed limits ahead of a
path phase (the lookahead that brakes in time). It reads the simulator's state (targets, speeds,
surface, home) and never advances time. Conventions: see ``sim`` and ``path``.
"""

from __future__ import annotations

import math

import numpy as np

from ..mission.items import MissionItem
from .commands import (
    CMD_DELAY, CMD_JUMP, CMD_LAND, CMD_LOITER_TIME, CMD_LOITER_TO_ALT, CMD_LOITER_TURNS, CMD_LOITER_UNLIM,
    CMD_RTL, CMD_SPLINE, CMD_TAKEOFF, CMD_VTOL_LAND, CMD_VTOL_TAKEOFF, CMD_WAYPOINT, NAV_COMMANDS,
    _CUTTABLE_NEXT,
)
from .path import Arc as _Arc
from .path import CurveLine as _CurveLine
from .path import Line as _Line
from .path import Phase as _Phase
from .path import Task as _Task
from .path import fillet as _fillet
from .path import hermite_pieces, loiter_circle
from .path import phase_end as _phase_end

_CIRCLE_RATE_DEG_S = 20.0   # ArduCopter CIRCLE_RATE default: a radius-0 circle turns on the spot


class TaskBuilder:
    """Mixin of ``Simulator``: item -> task (see the module docstring)."""

    def _radius(self, item: MissionItem) -> float:
        if item.command in (CMD_WAYPOINT, CMD_SPLINE) and item.param2 > 0:
            return float(item.param2)
        return float(self.vehicle.acceptance_radius_m)

    def _next_nav(self, seq: int) -> int | None:
        """Index of the next navigation item after seq, skipping instantaneous items; None when
        the mission ends or a DO_JUMP comes first (the corner is then not cut)."""
        items = self.mission.items
        for j in range(seq + 1, len(items)):
            cmd = items[j].command
            if cmd in NAV_COMMANDS:
                return j
            if cmd == CMD_JUMP:
                return None
        return None

    def _target_point(self, seq: int, here: np.ndarray) -> np.ndarray:
        xy, z = self._targets[seq]
        x, y = (here[0], here[1]) if xy is None else xy
        return np.array([x, y, here[2] if z is None else z], dtype=float)

    # ---- item -> task ------------------------------------------------------------------------

    def _build_task(self, seq: int, pos: np.ndarray, arc: _Arc | None) -> _Task:
        """Phases of nav item ``seq`` started at ``pos`` (entering by ``arc`` if given: the fillet
        of the previous corner, which the vehicle flies first). The first path of a terrain-frame
        leg follows the ground (``_follow_terrain``); a path that starts off the vehicle's height
        (a terrain lag carried over from the last leg) joins its pieces at the climb / descent
        limits."""
        task = self._build_plain_task(seq, pos, arc)
        cmd = self.mission.items[seq].command
        k = next((i for i, ph in enumerate(task.phases) if ph.kind == "path" and ph.pieces), None)
        if k is None:
            return task
        ph = task.phases[k]
        follow = (seq in self._terrain_seq and cmd not in (CMD_TAKEOFF, CMD_VTOL_TAKEOFF, CMD_LAND,
                                                            CMD_VTOL_LAND, CMD_RTL, CMD_DELAY))
        lag = abs(float(ph.pieces[0].point(0.0)[2]) - float(pos[2])) > 1e-6
        if follow or lag:
            task.phases[k] = self._follow_terrain(ph, pos, terrain=follow)
        return task

    def _follow_terrain(self, ph: _Phase, pos: np.ndarray, *, terrain: bool) -> _Phase:
        """Path phase ph flown with terrain following, as ArduPilot flies a leg to a terrain-frame
        item (AC_WPNav with terrain: the height above the terrain is interpolated along the track
        from the origin's to the destination's; the position controller's vertical offset follows
        the terrain at no more than the climb / descent speed).

        Model: along the phase's horizontal arc length sigma (0..S), the target height is the
        planned piece's height plus g(p(sigma)) - [g(p(0)) + (g(p(S)) - g(p(0))) sigma / S], with
        g the ground terrain following sees (``Scenario.follow_ground_m``): the planned straight
        leg between two terrain-frame items is the chord, and the correction is the ground's
        departure from its own chord (0 at both ends). The ground is sampled every
        ``terrain_step_m`` (half a DEM cell). The flown height starts at the vehicle's own height
        and follows the target with dz/dsigma in [-v_down / v_h, v_up / v_h] (v_h the commanded
        horizontal speed, v_up / v_down the climb / descent speeds): where the ground rises faster
        than the vehicle can climb at the leg's speed it lags below the target (closer to the
        slope, which the check judges) and where it falls faster it stays above. A phase that
        stops at its end climbs or descends there to the item's height; one that passes through
        carries the lag into the next leg. ``terrain=False``: no ground correction, only the join
        from the vehicle's height. Curved pieces become chords carrying their radius (the speed
        limit on them is kept)."""
        pts, radii = [], []
        step = self._terrain_step_m if terrain else math.inf
        for p in ph.pieces:
            L = p.length
            horiz = float(np.hypot(*(p.point(L)[:2] - p.point(0.0)[:2]))) if not isinstance(p, _Arc) else p.r * p.phi
            n = 1 if isinstance(p, _Line) and not terrain else max(1, int(math.ceil(horiz / step)) if terrain else 1)
            if isinstance(p, _Arc):
                n = max(n, 16)
            r = getattr(p, "radius_m", math.inf)
            for j in range(n):
                pts.append(p.point(L * j / n))
                radii.append(r)
        last = ph.pieces[-1]
        pts.append(last.point(last.length))
        P = np.array(pts, dtype=float)
        sig = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(P[:, 0]), np.diff(P[:, 1])))])
        target = P[:, 2].copy()
        if terrain and sig[-1] > 1e-9:
            g = np.asarray(self._ground(P[:, 0], P[:, 1]), dtype=float)
            target = target + g - (g[0] + (g[-1] - g[0]) * sig / sig[-1])
        v_h = max(self._v_h_cmd, 1e-3)
        up, down = self._v_up / v_h, self._v_down / v_h
        z = np.empty_like(target)
        z[0] = float(pos[2])
        for i in range(1, len(z)):
            ds = sig[i] - sig[i - 1]
            if ds <= 1e-9:
                z[i] = target[i]   # a vertical piece: the simulator's own climb limits apply
            else:
                z[i] = min(max(target[i], z[i - 1] - down * ds), z[i - 1] + up * ds)
        P[:, 2] = z
        # collinear runs (level or uniform ground) are one piece
        keep = [0]
        for i in range(1, len(P) - 1):
            a, b, c = P[keep[-1]], P[i], P[i + 1]
            if radii[i] != radii[i - 1] or not math.isinf(radii[i]):
                keep.append(i)
                continue
            ab, ac = b - a, c - a
            lac = float(np.linalg.norm(ac))
            if lac < 1e-9 or float(np.linalg.norm(np.cross(ab, ac))) / lac > 1e-3:
                keep.append(i)
        keep.append(len(P) - 1)
        pieces = []
        for i0, i1 in zip(keep[:-1], keep[1:]):
            r = radii[i0]
            q0, q1 = P[i0].copy(), P[i1].copy()
            pieces.append(_Line(q0, q1) if math.isinf(r) else _CurveLine(q0, q1, radius_m=r))
        end_target = float(target[-1])
        if ph.stop_at_end and abs(z[-1] - end_target) > 1e-6:
            pieces.append(_Line(P[-1].copy(), np.array([P[-1][0], P[-1][1], end_target])))
        out = _Phase("path", pieces=pieces, stop_at_end=ph.stop_at_end, end_arc=ph.end_arc,
                     landing=ph.landing, end_vector=ph.end_vector)
        return out.finalize()

    def _build_plain_task(self, seq: int, pos: np.ndarray, arc: _Arc | None) -> _Task:
        it = self.mission.items[seq]
        cmd = it.command
        lead = [arc] if arc is not None else []
        start = arc.point(arc.length) if arc is not None else pos
        if cmd == CMD_SPLINE:
            return self._spline_task(seq, start, lead)
        if cmd in (CMD_LOITER_TIME, CMD_LOITER_TURNS, CMD_LOITER_UNLIM, CMD_LOITER_TO_ALT):
            circle = self._loiter_task(seq, start, lead)
            if circle is not None:
                return circle
        if cmd in (CMD_WAYPOINT, CMD_LOITER_TIME, CMD_LOITER_TURNS, CMD_LOITER_UNLIM, CMD_LOITER_TO_ALT):
            b = self._target_point(seq, start)
            hold = 0.0
            stops = self._flown is not None and self._flown.stop_at_waypoints
            if cmd == CMD_WAYPOINT:
                hold = max(0.0, float(it.param1))
                if stops:   # the vehicle's flown behaviour (scenario/flown.py): stop and dwell
                    hold += self._flown.waypoint_dwell_s
            elif cmd == CMD_LOITER_TIME:
                hold = max(0.0, float(it.param1))
            elif cmd == CMD_LOITER_TURNS:
                # radius 0: ArduCopter turns on the spot at CIRCLE_RATE (default 20 deg/s)
                hold = abs(float(it.param1)) * 360.0 / _CIRCLE_RATE_DEG_S
            path = _Phase("path", pieces=lead)
            end_arc = None
            nxt = self._next_nav(seq)
            if (cmd == CMD_WAYPOINT and hold == 0.0 and nxt is not None
                    and self.mission.items[nxt].command == CMD_SPLINE):
                # into a spline: straight through the waypoint, the spline leaves along this leg
                # (AC_WPNav: the origin vector of a spline after a straight leg is the leg's direction)
                path.pieces.append(_Line(start, b))
                path.stop_at_end = False
            elif (cmd == CMD_WAYPOINT and hold == 0.0 and nxt is not None and not stops
                    and self.mission.items[nxt].command in _CUTTABLE_NEXT):
                c = self._approach_point(nxt, b)
                # the tangent distance is bounded by half of the whole leg from the previous
                # waypoint (T = min(R, |ab|/2, |bc|/2), docs/playback.md), not by half of what the
                # previous fillet left of it: two fillets may share a short leg, meeting in its middle
                a = start
                if arc is not None:
                    d_in = b - start
                    L_in = float(np.linalg.norm(d_in))
                    if L_in > 1e-9:
                        a = b - d_in / L_in * (L_in + arc.r * math.tan(0.5 * arc.phi))
                T, end_arc = _fillet(a, b, c, self._radius(it))
                if end_arc is not None:
                    d = b - start
                    L = float(np.linalg.norm(d))
                    path.pieces.append(_Line(start, b - d / L * T) if L > 0 else _Line(start, b))
                    path.stop_at_end = False
                    path.end_arc = end_arc
                elif T > 0:
                    # collinear legs: straight on through the waypoint, no stop
                    path.pieces.append(_Line(start, b))
                    path.stop_at_end = False
                else:
                    path.pieces.append(_Line(start, b))
            else:
                path.pieces.append(_Line(start, b))
            phases = [path.finalize()]
            if hold > 0:
                phases.append(_Phase("hold", hold_s=hold))
            on_done = "end" if cmd == CMD_LOITER_UNLIM else ""
            return _Task(seq, phases, on_done)
        if cmd in (CMD_TAKEOFF, CMD_VTOL_TAKEOFF):
            _, z = self._targets[seq]
            z = start[2] if z is None else z
            top = np.array([start[0], start[1], max(z, start[2])])
            phases = [_Phase("path", pieces=lead).finalize()] if lead else []
            return _Task(seq, phases + [_Phase("path", pieces=[_Line(start, top)]).finalize()])
        if cmd in (CMD_LAND, CMD_VTOL_LAND):
            xy, _ = self._targets[seq]
            over = np.array([start[0], start[1], start[2]]) if xy is None else np.array([xy[0], xy[1], start[2]])
            ground = np.array([over[0], over[1], self._surface_at(over[0], over[1])])
            p1 = _Phase("path", pieces=lead + [_Line(start, over)]).finalize()
            p2 = _Phase("path", pieces=[_Line(over, ground)], landing=True).finalize()
            return _Task(seq, [p1, p2], "landed")
        if cmd == CMD_RTL:
            z_ret = start[2] if self.rtl_alt_m is None else max(start[2], self._home_rel_z + self.rtl_alt_m)
            up = np.array([start[0], start[1], z_ret])
            over = np.array([self._home[0], self._home[1], z_ret])
            ground = self._home.copy()
            phases = [_Phase("path", pieces=lead + [_Line(start, up)]).finalize(),
                      _Phase("path", pieces=[_Line(up, over)]).finalize(),
                      _Phase("path", pieces=[_Line(over, ground)], landing=True).finalize()]
            return _Task(seq, phases, "landed")
        if cmd == CMD_DELAY:
            delay = float(it.param1)
            if delay < 0:
                self._note("unsupported", "NAV_DELAY until a time of day is not simulated (0 s)")
                delay = 0.0
            phases = [_Phase("path", pieces=lead).finalize()] if lead else []
            return _Task(seq, phases + [_Phase("hold", hold_s=delay)])
        raise AssertionError(cmd)  # pragma: no cover

    def _approach_point(self, seq: int, prev: np.ndarray) -> np.ndarray:
        """Where the first leg of nav item seq heads when started from prev (a land approaches
        its spot at the current height)."""
        cmd = self.mission.items[seq].command
        if cmd in (CMD_LAND, CMD_VTOL_LAND):
            xy, _ = self._targets[seq]
            return prev.copy() if xy is None else np.array([xy[0], xy[1], prev[2]])
        geo = self._loiter_geometry(seq)
        if geo is not None:
            # the edge of the loiter circle nearest to prev, where the vehicle joins it
            centre = self._target_point(seq, prev)
            z0 = prev[2] if cmd == CMD_LOITER_TO_ALT else centre[2]
            approach, _ = loiter_circle(centre, prev, geo[0], 0.0, geo[1], z0)
            return approach.p1
        return self._target_point(seq, prev)

    def _loiter_geometry(self, seq: int) -> tuple[float, bool] | None:
        """(radius_m, clockwise) of a loiter item flown as a circle, None for a hover: MAVLink's
        radius is NAV_LOITER_TURNS / _TIME / _UNLIM param3 and NAV_LOITER_TO_ALT param2, its sign
        the direction (positive clockwise seen from above)."""
        it = self.mission.items[seq]
        if it.command in (CMD_LOITER_TURNS, CMD_LOITER_TIME, CMD_LOITER_UNLIM):
            r = float(it.param3)
        elif it.command == CMD_LOITER_TO_ALT:
            r = float(it.param2)
        else:
            return None
        if not math.isfinite(r) or abs(r) < 1e-6:
            return None
        return abs(r), r > 0

    def _loiter_task(self, seq: int, start: np.ndarray, lead: list) -> _Task | None:
        """A loiter flown as a circle (see ``path.loiter_circle``): NAV_LOITER_TURNS param1 turns;
        NAV_LOITER_TIME circles for param1 s (at the circling speed sqrt(a_lat r) or the commanded
        speed, whichever is lower); NAV_LOITER_TO_ALT joins the circle at its current height and
        spirals to the item's altitude at the climb / descent speed; NAV_LOITER_UNLIM flies one
        turn and the playback stops there. None when the item has no radius (a hover)."""
        geo = self._loiter_geometry(seq)
        if geo is None:
            return None
        radius, clockwise = geo
        it = self.mission.items[seq]
        centre = self._target_point(seq, start)
        v_circle = max(0.5, min(self._v_h_cmd, self._arc_speed(radius)))
        z_end = None
        z0 = centre[2]
        if it.command == CMD_LOITER_TURNS:
            angle = 2 * math.pi * max(0.0, abs(float(it.param1)))
        elif it.command == CMD_LOITER_TIME:
            angle = max(0.0, float(it.param1)) * v_circle / radius
        elif it.command == CMD_LOITER_UNLIM:
            angle = 2 * math.pi
        else:
            z0, z_end = start[2], centre[2]
            dz = z_end - z0
            v_z = self._v_up if dz > 0 else self._v_down
            angle = abs(dz) / max(v_z, 1e-3) * v_circle / radius
        approach, circle = loiter_circle(centre, start, radius, angle, clockwise, z0, z_end)
        pieces = lead + [approach] + ([circle] if circle is not None else [])
        return _Task(seq, [_Phase("path", pieces=pieces).finalize()],
                     "end" if it.command == CMD_LOITER_UNLIM else "")

    def _spline_vectors(self, seq: int, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """(origin vector, destination vector, stop at the end) of spline item seq from origin, by
        ArduPilot's rules (AC_WPNav::set_spline_destination_NEU_m / _next_NEU_m): the origin vector
        is the previous spline's destination vector, or the direction of the previous straight
        leg, when the vehicle arrives passing through (zero after a stop); the destination vector
        is (next destination - origin) when the next item is a spline too, (next destination -
        destination) when it is another positional item, and zero (a stop) when there is none or
        the spline waypoint holds (param1 > 0)."""
        items = self.mission.items
        dest = self._target_point(seq, origin)
        prev = self._prev_nav(seq)
        m0 = np.zeros(3)
        if prev is not None and self._passes_through(prev):
            p_prev = self._prev_nav(prev)
            o_prev = self._target_point(p_prev, origin) if p_prev is not None else self.home_m
            d_prev = self._target_point(prev, origin)
            if items[prev].command == CMD_SPLINE:
                m0 = self._spline_vectors(prev, o_prev)[1]
            else:
                m0 = d_prev - o_prev
        nxt = self._next_nav(seq)
        stop = (float(items[seq].param1) > 0 or nxt is None
                or items[nxt].command not in (CMD_WAYPOINT, CMD_SPLINE))
        if stop:
            return m0, np.zeros(3), True
        nd = self._target_point(nxt, dest)
        m1 = nd - origin if items[nxt].command == CMD_SPLINE else nd - dest
        return m0, m1, False

    def _prev_nav(self, seq: int) -> int | None:
        for j in range(seq - 1, -1, -1):
            cmd = self.mission.items[j].command
            if cmd in NAV_COMMANDS:
                return j
            if cmd == CMD_JUMP:
                return None
        return None

    def _passes_through(self, seq: int) -> bool:
        """Whether the vehicle leaves positional item seq at speed towards the next (a waypoint
        or spline waypoint without hold time, followed by another one)."""
        it = self.mission.items[seq]
        if it.command not in (CMD_WAYPOINT, CMD_SPLINE) or float(it.param1) > 0:
            return False
        nxt = self._next_nav(seq)
        return nxt is not None and self.mission.items[nxt].command in (CMD_WAYPOINT, CMD_SPLINE)

    def _spline_task(self, seq: int, start: np.ndarray, lead: list) -> _Task:
        """NAV_SPLINE_WAYPOINT: the cubic Hermite segment from where the vehicle is to the item,
        with ArduPilot's end vectors (``_spline_vectors``), flown as short chords at the speed
        the curvature allows (``path.hermite_pieces``); param1 > 0 holds there."""
        it = self.mission.items[seq]
        dest = self._target_point(seq, start)
        m0, m1, stop = self._spline_vectors(seq, start)
        path = _Phase("path", pieces=lead + hermite_pieces(start, dest, m0, m1), stop_at_end=stop)
        phases = [path.finalize()]
        hold = max(0.0, float(it.param1))
        if hold > 0:
            phases.append(_Phase("hold", hold_s=hold))
        return _Task(seq, phases)

    def _lookahead(self, task: _Task, k: int) -> list:
        """Speed constraints (distance from the start of phase k, v_cap) for the path phase k of
        task: the start of every later piece, the stop at its end, or, when it ends at a
        pass-through corner, the pieces of the next items as they are predicted to be flown, up
        to a braking horizon."""
        ph = task.phases[k]
        cons = [(s0, self._piece_cap(p)) for s0, p in zip(ph.starts, ph.pieces)][1:]
        if ph.stop_at_end:
            cons.append((ph.length, 0.0))
            return cons
        horizon = self.vehicle.max_speed_mps ** 2 / (2 * self._accel()) + 1.0
        offset, seq, arc = ph.length, task.seq, ph.end_arc
        pos = _phase_end(ph, self._pos)
        for _ in range(64):
            nxt = self._next_nav(seq)
            if nxt is None:  # pragma: no cover - end_arc implies a next nav item
                cons.append((offset, 0.0))
                break
            caps, length, stop, end_arc, end_pos = self._predicted(nxt, pos, arc)
            for s0, cap in caps:
                cons.append((offset + s0, cap))
            offset += length
            if stop or offset > ph.length + horizon:
                cons.append((offset, 0.0) if stop or not caps else (offset, caps[-1][1]))
                break
            seq, arc = nxt, end_arc
            pos = end_pos
        else:
            cons.append((offset, 0.0))   # beyond what was looked at: assume a stop
        return cons

    def _predicted(self, seq: int, pos: np.ndarray, arc: _Arc | None):
        """The first phase of nav item seq as the lookahead predicts it from pos (entered by arc):
        ([(start of each piece, its speed cap)], length, stops at its end, end_arc, end point).

        Each lookahead predicts the next items again (a corridor mission: every item about 19
        times), so a waypoint's phase is kept (``_look_memo``) under what it is made of: the
        item and the entry arc (or, without one, the start point) bit for bit; its caps besides,
        under the commanded horizontal / climb / descent speeds and the VTOL state, which they
        read. Entered by an arc, a waypoint's phase starts at the arc's end, whatever pos (which
        differs from the predicted one in the last bits where the vehicle reaches the phase's
        end): pos then only decides whether the phase starts off the vehicle's height
        (``_build_task``'s join), checked on every use. Only without a flown profile (its caps
        read the vehicle's position) and off terrain-frame legs (their phase reads the speeds);
        cleared with a new mission. Other items are built afresh."""
        key = None
        if (self._flown is None and self.mission.items[seq].command == CMD_WAYPOINT
                and seq not in self._terrain_seq):
            key = ((seq, pos.tobytes()) if arc is None else
                   (seq, arc.c.tobytes(), arc.n.tobytes(), arc.u1.tobytes(), arc.r, arc.phi, arc.climb_m))
            hit = self._look_memo.get(key)
            if hit is not None and (hit[0] is None or abs(hit[0] - float(pos[2])) <= 1e-6):
                _, p0, caps_by = hit
                speeds = (self._v_h_cmd, self._v_up, self._v_down, self.vtol_state)
                caps = caps_by.get(speeds)
                if caps is None:
                    caps = caps_by[speeds] = [(s0, self._piece_cap(p)) for s0, p in zip(p0.starts, p0.pieces)]
                return caps, p0.length, p0.stop_at_end, p0.end_arc, _phase_end(p0, pos)
            # the plain phase is _build_task's unless it starts off the vehicle's height
            p0 = self._build_plain_task(seq, pos, arc).phases[0]
            z0 = float(p0.pieces[0].point(0.0)[2]) if p0.pieces else None
            if z0 is not None and abs(z0 - float(pos[2])) > 1e-6:
                key = None
                p0 = self._build_task(seq, pos, arc).phases[0]
        else:
            p0 = self._build_task(seq, pos, arc).phases[0]
        caps = [(s0, self._piece_cap(p)) for s0, p in zip(p0.starts, p0.pieces)]
        if key is not None:
            if len(self._look_memo) > 4096:
                self._look_memo.clear()
            self._look_memo[key] = (z0, p0, {(self._v_h_cmd, self._v_up, self._v_down, self.vtol_state): caps})
        return caps, p0.length, p0.stop_at_end, p0.end_arc, _phase_end(p0, pos)
