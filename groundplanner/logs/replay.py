"""Replay: a flight log's measured energy against the energy predicted for it, two ways (issue 15,
item 5).

- measured: the trapezoid integral of V*I over the samples from motors-on to motors-off
  (groundplanner.logs.segments), or over the logged part of that span where the log starts or
  ends inside it; samples without a battery reading are skipped.
- (a) kinematics: the vehicle's energy model on the logged trajectory and air-relative velocity,
  integrated over exactly the same samples (groundplanner.energy.kinematics).
- (b) mission: what ``check`` would have predicted before the flight. The mission is rebuilt from
  the log's geometry (groundplanner.logs.rebuild) or taken from the log when it carries one, the
  wind is the log's mean wind (with the kinematics' 1/7 shear towards the ground), the speed and payload come from the log's metadata; it is flown by
  the check's own playback (groundplanner.playback.fly) with the vehicle's flown behaviour and
  priced with the vehicle's energy model, plus the vehicle's spool-up and spool-down on the ground.
  It covers the same interval by geometry, never by the log's clock: a log that starts (ends) in
  the air is matched where the playback passes the altitude of its first (last) sample on the
  climb (descent); a log that starts (ends) on the ground with the motors already (still) on
  leaves out the spool-up (spool-down).

Neither prediction reads the replayed log's voltage or current; (b) never reads its timestamps,
speeds or durations (the segmentation's sample indices only say where lift-off and touchdown are
in the position series).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from ..energy.wind import Wind
from ..errors import GroundPlannerError, InputError
from ..mission.items import Mission
from ..scenario.model import Vehicle
from .model import FlightLog
from .rebuild import RebuiltMission, rebuild_mission
from .segments import FlightSegments, segment_flight


def trapezoid_energy_j(t_s: np.ndarray, power_w: np.ndarray) -> float:
    """Trapezoid integral of power over time (J), skipping samples whose power is NaN."""
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(power_w, dtype=float)
    ok = np.isfinite(t) & np.isfinite(p)
    if ok.sum() < 2:
        return 0.0
    return float(np.trapezoid(p[ok], t[ok]))


def phase_energies(log: FlightLog, seg: FlightSegments, power_w: np.ndarray) -> dict:
    """Energy (J) of power_w (N,) per phase of the segmentation: "ground" (motors on, on the
    ground), "climb", "cruise" (the legs and the hovers between them), "descent"."""
    out = {"ground": 0.0, "climb": 0.0, "cruise": 0.0, "descent": 0.0}
    for ph in seg.phases:
        kind = "cruise" if ph.kind == "hover" else ph.kind
        sl = slice(ph.i0, ph.i1 + 1)
        out[kind] = out.get(kind, 0.0) + trapezoid_energy_j(log.t_s[sl], power_w[sl])
    return out


def energy_span(seg: FlightSegments, n: int) -> tuple[int, int]:
    """Sample indices (i0, i1), inclusive, of motors-on .. motors-off, clipped to the log."""
    i0 = seg.i_on if seg.i_on is not None else 0
    i1 = seg.i_off if seg.i_off is not None else n - 1
    return int(i0), int(i1)


@dataclass(frozen=True)
class Replay:
    """One log replayed: figures of the JSON output and the series the plot draws.

    t_s / measured_power_w / kinematics_power_w: (M,) over the energy span (the log's clock);
    mission_t_s / mission_power_w: (K,) the playback over the same span of flight (its own clock,
    starting at 0 = motors-on as predicted).
    """

    log: str
    flight_id: str | None
    measured_energy_j: float
    kinematics_energy_j: float | None
    mission_energy_j: float | None
    flight_time_s: float
    airborne_s: float
    mission_error: str | None = None
    kinematics_error: str | None = None
    mission_source: str | None = None
    notes: tuple[str, ...] = ()
    t_s: np.ndarray | None = field(default=None, repr=False, compare=False)
    measured_power_w: np.ndarray | None = field(default=None, repr=False, compare=False)
    kinematics_power_w: np.ndarray | None = field(default=None, repr=False, compare=False)
    mission_t_s: np.ndarray | None = field(default=None, repr=False, compare=False)
    mission_power_w: np.ndarray | None = field(default=None, repr=False, compare=False)
    rebuilt: RebuiltMission | None = field(default=None, repr=False, compare=False)
    #: energy per phase (J): {"measured": {...}, "kinematics": {...}, "mission": {...}}, phases
    #: "ground", "climb", "cruise" (legs and the stops between them), "descent"
    segments_j: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "log": self.log,
            "flight": self.flight_id,
            "measured_energy_j": self.measured_energy_j,
            "predicted_energy_j": {"kinematics": self.kinematics_energy_j, "mission": self.mission_energy_j},
            "flight_time_s": self.flight_time_s,
            "airborne_s": self.airborne_s,
        }
        if self.mission_error is not None:
            out["mission_error"] = self.mission_error
        if self.kinematics_error is not None:
            out["kinematics_error"] = self.kinematics_error
        if self.mission_source is not None:
            out["mission_source"] = self.mission_source
        if self.notes:
            out["notes"] = list(self.notes)
        if self.segments_j:
            out["segments_j"] = {k: dict(v) for k, v in self.segments_j.items()}
        return out


# ----------------------------------------------------------------------------- (b) mission view


def _mission_from_log(log: FlightLog) -> Mission | None:
    """The mission the log carries (MAVLink field dicts, FlightLog.mission), as a Mission whose
    home is the first item when it is at seq 0 as ArduPilot sends it, else the log's origin."""
    if not log.mission:
        return None
    from ..mission.items import MissionItem

    rows = sorted(log.mission, key=lambda d: int(d.get("seq", 0)))
    items = []
    for d in rows:
        x, y = d.get("x", 0), d.get("y", 0)
        # FlightLog missions carry degrees; MissionItem holds degE7
        xi = int(round(float(x) * 1e7)) if abs(float(x)) <= 90 else int(x)
        yi = int(round(float(y) * 1e7)) if abs(float(y)) <= 180 else int(y)
        items.append(MissionItem(command=int(d["command"]), frame=int(d.get("frame", 3)),
                                 param1=float(d.get("param1", 0.0)), param2=float(d.get("param2", 0.0)),
                                 param3=float(d.get("param3", 0.0)), param4=float(d.get("param4", 0.0)),
                                 x=xi, y=yi, z=float(d.get("z", 0.0))))
    lat0, lon0, amsl0 = log.origin
    return Mission(home_lat_deg=float(lat0), home_lon_deg=float(lon0), home_alt_m=float(amsl0),
                   items=tuple(items)).renumbered()


def _replay_scenario(rb: RebuiltMission, vehicle: Vehicle, name: str):
    """The scenario the check would fly the rebuilt mission in: no buildings, the lift-off pad at
    home, the landing pad where the log touched down, the log's mean wind and the payload."""
    from ..scenario.model import Order, Pad, Scenario

    home = rb.points_m[0]
    land = rb.points_m[-1]
    span = float(np.max(np.abs(rb.points_m[:, :2]))) + 1000.0
    area = Polygon([(-span, -span), (span, -span), (span, span), (-span, span)])
    order = Order(id=f"replay-{name}", pickup=Pad(float(home[0]), float(home[1]), 0.0),
                  dropoff=Pad(float(land[0]), float(land[1]), float(rb.landing_height_m)), vehicle=vehicle,
                  payload_kg=rb.payload_kg, wind=rb.wind, ceiling_m=1e4)
    return Scenario(name=f"replay {name}", frame=rb.frame, buildings=(), order=order, flight_area=area,
                    description="mission rebuilt from a flight log")


def _ground_phases(vehicle: Vehicle) -> tuple[float, float, float]:
    """(spool-up s, spool-down s, power on the ground with the motors on W) of the vehicle's
    flown behaviour (0 where the vehicle file gives none)."""
    from ..scenario.flown import flown_behaviour

    fb = flown_behaviour(vehicle)
    if fb is None:
        return 0.0, 0.0, 0.0
    return float(fb.spool_up_s), float(fb.spool_down_s), float(fb.spool_power_w)


def mission_wind(log: FlightLog, seg: FlightSegments, ground_z_m: float) -> tuple[Wind, str | None]:
    """The wind the mission view flies in: the log's mean wind over its cruise legs (the same
    figure the kinematics use, energy/calibrate.py ``log_mean_wind``) at the cruise height,
    weaker towards the ground by the same 1/7 power law (``WIND_SHEAR_EXPONENT``, constant above
    twice the cruise height), as Wind layers every few metres (Wind interpolates between them)."""
    from ..energy.calibrate import WIND_SHEAR_EXPONENT, log_mean_wind

    if log.air_enu_mps is None:
        return Wind.calm(), "the log has no air data: calm air assumed"
    we, wn = log_mean_wind(log, seg)
    speed = math.hypot(we, wn)
    if speed == 0:
        return Wind.calm(), None
    from_deg = math.degrees(math.atan2(-we, -wn)) % 360.0
    cruise = seg.mask(len(log), "cruise")
    z = log.pos_enu_m[:, 2] - ground_z_m
    h_ref = max(float(np.median(z[cruise])), 1.0) if cruise.sum() >= 5 else 1.0
    heights = np.geomspace(1.0, 2.0 * h_ref, 16) if h_ref > 1.0 else np.array([1.0])
    layers = tuple((float(h), speed * (float(h) / h_ref) ** WIND_SHEAR_EXPONENT, from_deg) for h in heights)
    return Wind(((0.0, layers[0][1], from_deg),) + layers), None


def _cut_index(z: np.ndarray, seq: np.ndarray, first_wp_seq: int, last_wp_seq: int, z_cut: float,
               *, at_start: bool) -> int:
    """Playback sample where the vehicle passes height z_cut: on the climb before the first
    horizontal item (at_start), or on the final descent after the last one."""
    if at_start:
        idx = np.flatnonzero((seq <= first_wp_seq) & (z >= z_cut))
        return int(idx[0]) if len(idx) else 0
    idx = np.flatnonzero((seq >= last_wp_seq) & (z <= z_cut))
    return int(idx[0]) if len(idx) else len(z) - 1


@dataclass(frozen=True)
class MissionPrediction:
    """(b) for one log: energy_j over the span; t_s / power_w (K,) the playback on its own clock
    from motors-on (spool-up and spool-down included); phases_j: energy per phase ("ground"
    = spool-up + spool-down, "climb" = the take-off item, "cruise" = the waypoints with their
    stops, "descent" = the landing); the rebuilt mission, where it came from, notes."""

    energy_j: float
    t_s: np.ndarray
    power_w: np.ndarray
    phases_j: dict
    rebuilt: RebuiltMission
    source: str
    notes: tuple[str, ...] = ()


def predict_mission(log: FlightLog, vehicle: Vehicle, seg: FlightSegments | None = None, *,
                    dt_s: float = 0.1) -> MissionPrediction:
    """(b) over the log's energy span as the mission view sees it (module docstring).
    InputError (one sentence) when the mission cannot be rebuilt."""
    from ..playback import fly
    from ..mission.commands import NAV_WAYPOINT

    seg = seg if seg is not None else segment_flight(log)
    name = log.flight_id or log.source
    if seg.i_on is None:
        raise InputError(f"flight {name}: the motors never ran, there is no flight to predict")
    if not any(ph.kind != "ground" for ph in seg.phases):
        raise InputError(f"flight {name}: the vehicle never left the ground (a ground test), no mission to rebuild")
    air_start = seg.i_liftoff is None
    air_end = seg.i_touchdown is None
    if air_start and air_end:
        raise InputError(f"flight {name}: the log starts and ends in the air; the ground the "
                         "altitudes count from is not in it")
    i_lift = seg.i_liftoff if not air_start else seg.i_on
    i_td = seg.i_touchdown if not air_end else seg.i_off
    notes: list[str] = []
    carried = _mission_from_log(log)
    z_ground = float(log.pos_enu_m[seg.i_touchdown if air_start else i_lift, 2])
    if carried is not None:
        from ..frame import LocalFrame

        lat0, lon0, amsl0 = log.origin
        frame = LocalFrame(float(lat0), float(lon0), ground_elevation_m=float(amsl0) + z_ground)
        wind, wnote = mission_wind(log, seg, z_ground)
        carried = Mission(home_lat_deg=carried.home_lat_deg, home_lon_deg=carried.home_lon_deg,
                          home_alt_m=frame.ground_elevation_m, items=carried.items)
        pts = np.array([[0.0, 0.0, 0.0], [*log.pos_enu_m[i_td, :2], 0.0]])
        rb = RebuiltMission(mission=carried, frame=frame, points_m=pts, wind=wind,
                            payload_kg=float(log.payload_kg or 0.0),
                            speed_mps=float(log.commanded_speed_mps or vehicle.cruise_speed_mps),
                            source="log", notes=(wnote,) if wnote else ())
        source = "log"
    else:
        rb = rebuild_mission(log, liftoff=i_lift, touchdown=i_td, ground_z_m=z_ground, mav_type=vehicle.mav_type)
        wind, wnote = mission_wind(log, seg, z_ground)
        rb = replace(rb, wind=wind, notes=tuple(n for n in rb.notes if "air data" not in n) + ((wnote,) if wnote else ()))
        source = "geometry"
    notes.extend(rb.notes)
    scenario = _replay_scenario(rb, vehicle, str(name))
    try:
        pb = fly(rb.mission, scenario, dt_s=dt_s)
    except GroundPlannerError as err:
        raise InputError(f"flight {name}: the rebuilt mission cannot be flown: {err}") from None
    if not pb.completed:
        raise InputError(f"flight {name}: the rebuilt mission does not finish in the playback "
                         f"({pb.stop_reason or 'stopped early'})")
    t, p, z, sq = pb.t_s, pb.power_w, pb.pos_m[:, 2], pb.step_seq
    items = rb.mission.items
    wps = [k for k, it in enumerate(items) if it.command == NAV_WAYPOINT]
    first_wp = wps[0] if wps else len(items) - 1
    last_wp = wps[-1] + 1 if wps else len(items) - 1
    k0, k1 = 0, len(t) - 1
    if air_start:
        k0 = _cut_index(z, sq, first_wp, last_wp, float(log.pos_enu_m[seg.i_on, 2]) - z_ground, at_start=True)
        notes.append("the log starts in the air: the prediction starts where the climb passes its first altitude")
    if air_end:
        k1 = _cut_index(z, sq, first_wp, last_wp, float(log.pos_enu_m[seg.i_off, 2]) - z_ground, at_start=False)
        notes.append("the log ends in the air: the prediction ends where the descent passes its last altitude")
    k1 = max(k1, k0)
    # playback power is the step mean ending at each sample: energy over (k0, k1] is the difference
    e_flight = float(pb.energy_j[k1] - pb.energy_j[k0])
    up_s, down_s, ground_w = _ground_phases(vehicle)
    if seg.starts_inside or air_start:
        up_s = 0.0
        if not air_start:
            notes.append("the log starts with the motors on: the spool-up is left out of the prediction")
    if seg.ends_inside or air_end:
        down_s = 0.0
        if not air_end:
            notes.append("the log ends with the motors on: the spool-down is left out of the prediction")
    energy = e_flight + ground_w * (up_s + down_s)
    from ..mission.commands import NAV_LAND, NAV_TAKEOFF

    phases = {"ground": ground_w * (up_s + down_s), "climb": 0.0, "cruise": 0.0, "descent": 0.0}
    de = np.diff(pb.energy_j[k0:k1 + 1])
    for seq_k, e_k in zip(sq[k0 + 1:k1 + 1], de):
        cmd = items[int(seq_k)].command if int(seq_k) < len(items) else NAV_LAND
        kind = "climb" if cmd == NAV_TAKEOFF else ("descent" if cmd == NAV_LAND else "cruise")
        phases[kind] += float(e_k)
    tt = np.concatenate([[0.0], up_s + t[k0 + 1:k1 + 1] - t[k0]])
    pp = np.concatenate([[p[k0 + 1] if k1 > k0 else 0.0], p[k0 + 1:k1 + 1]])
    if up_s > 0:
        tt = np.concatenate([[0.0, up_s], tt[1:]])
        pp = np.concatenate([[ground_w, ground_w], pp[1:]])
    if down_s > 0:
        tt = np.concatenate([tt, [tt[-1], tt[-1] + down_s]])
        pp = np.concatenate([pp, [ground_w, ground_w]])
    return MissionPrediction(energy_j=energy, t_s=tt, power_w=pp, phases_j=phases, rebuilt=rb, source=source,
                             notes=tuple(dict.fromkeys(notes)))


# ----------------------------------------------------------------------------- (a) kinematics


def predict_kinematics(log: FlightLog, vehicle: Vehicle, i0: int, i1: int) -> tuple[float, np.ndarray]:
    """(a): (energy J, power_w (i1 - i0 + 1,)) of the vehicle's energy model on the logged
    trajectory and air-relative velocity over samples i0..i1, the motors-on span
    (groundplanner.energy.calibrate: ``prepare`` and ``kinematics_power``)."""
    from ..energy.calibrate import kinematics_power, prepare

    fs = prepare(log)
    p = np.asarray(kinematics_power(fs, vehicle), dtype=float)
    if len(p) != i1 - i0 + 1:   # pragma: no cover - both take the span from segment_flight
        raise InputError(f"flight {log.flight_id or log.source}: the kinematics span differs from the energy span")
    return trapezoid_energy_j(log.t_s[i0:i1 + 1], p), p


# ----------------------------------------------------------------------------- one log


def replay_log(log: FlightLog, vehicle: Vehicle, *, dt_s: float = 0.1) -> Replay:
    """Replay one log (module docstring): measured energy and both predictions over the same
    interval. A failure of one prediction is reported in its *_error field, not raised."""
    seg = segment_flight(log)
    n = len(log)
    name = log.flight_id or log.source
    if seg.i_on is None:
        # the motors never ran: the span is empty (what the avionics drew is not flight energy)
        why = f"flight {name}: the motors never ran, there is no flight to predict"
        return Replay(log=str(log.source), flight_id=name, measured_energy_j=0.0, kinematics_energy_j=None,
                      mission_energy_j=None, flight_time_s=0.0, airborne_s=0.0, mission_error=why,
                      kinematics_error=why, t_s=np.zeros(0), measured_power_w=np.zeros(0))
    i0, i1 = energy_span(seg, n)
    t = log.t_s[i0:i1 + 1]
    pw = log.power_w[i0:i1 + 1]
    measured = trapezoid_energy_j(t, pw)
    flew = any(ph.kind != "ground" for ph in seg.phases)
    airborne = 0.0
    if flew:
        # a log that starts (ends) in the air counts from (to) its edge
        lift_t = log.t_s[seg.i_liftoff] if seg.i_liftoff is not None else log.t_s[i0]
        td_t = log.t_s[seg.i_touchdown] if seg.i_touchdown is not None else log.t_s[i1]
        airborne = float(td_t - lift_t)
    kin_e = kin_err = None
    kin_p = None
    try:
        kin_e, kin_p = predict_kinematics(log, vehicle, i0, i1)
    except InputError as err:
        kin_err = str(err)
    mis_e = mis_err = None
    mt = mp = None
    rb = None
    source = None
    notes: tuple[str, ...] = ()
    mis_phases = None
    try:
        mp_ = predict_mission(log, vehicle, seg, dt_s=dt_s)
        mis_e, mt, mp, rb, source, notes, mis_phases = (mp_.energy_j, mp_.t_s, mp_.power_w, mp_.rebuilt,
                                                        mp_.source, mp_.notes, mp_.phases_j)
    except InputError as err:
        mis_err = str(err)
    seg_j = {"measured": phase_energies(log, seg, log.power_w)}
    if kin_p is not None:
        full = np.full(n, np.nan)
        full[i0:i1 + 1] = kin_p
        seg_j["kinematics"] = phase_energies(log, seg, full)
    if mis_phases is not None:
        seg_j["mission"] = mis_phases
    return Replay(log=str(log.source), flight_id=name, measured_energy_j=measured, kinematics_energy_j=kin_e,
                  mission_energy_j=mis_e, flight_time_s=float(t[-1] - t[0]) if len(t) else 0.0,
                  airborne_s=airborne, mission_error=mis_err, kinematics_error=kin_err, mission_source=source,
                  notes=notes, t_s=t - t[0] if len(t) else t, measured_power_w=pw, kinematics_power_w=kin_p,
                  mission_t_s=mt, mission_power_w=mp, rebuilt=rb, segments_j=seg_j)


def relative_error(measured_j: float, predicted_j: float | None) -> float | None:
    """(measured - predicted) / predicted: the factor by which a prediction must grow to reach
    what was measured (the form the check's margin applies to a prediction)."""
    if predicted_j is None or not predicted_j > 0 or not math.isfinite(measured_j):
        return None
    return (measured_j - predicted_j) / predicted_j
