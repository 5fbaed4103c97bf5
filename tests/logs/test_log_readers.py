"""Each reader gets the known flight of flight.py back from a file written in its format:
positions from the first fix, ground and air-relative velocity, battery energy, the motors-on
span, the mission; a file cut mid-record reads to its last complete record with a warning;
a log without battery, position or motors-on interval is an InputError naming file and field."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid

import known_flight as F
from logwriters import DataFlashWriter, TlogFile, write_ulog

from groundplanner.errors import InputError
from groundplanner.logs import read_log


# -- writers of the known flight -------------------------------------------------------------
def make_bin(path, *, cut_at=None, battery=True, position=True, armed=True, arm_msgs="ARM", ekf="XKF",
             no_fix=((0.0, 1.0),)):
    """arm_msgs: "ARM" records, "EV" events, or None (the log does not say); armed=False: an
    ARM record says disarmed at the start and the vehicle never arms. ekf: "XKF" (EKF3), "NKF"
    (EKF2) or None (no EKF: position and velocity from the GPS records); no_fix: [a, b) spans
    where the GPS has no 3D fix."""
    t, lat, lon, amsl, _pos = F.truth()
    w = DataFlashWriter()
    w.fmt("MSG", "QZ", "TimeUS,Message")
    w.fmt("BAT", "QBfffffcf", "TimeUS,Inst,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res")
    w.fmt("POS", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt")
    w.fmt("XKF1", "QBffffffff", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN")
    w.fmt("XKF2", "QBfffff", "TimeUS,C,AX,AY,AZ,VWN,VWE")
    w.fmt("NKF1", "QBffffffff", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN")
    w.fmt("NKF2", "QBfffff", "TimeUS,C,AX,AY,AZ,VWN,VWE")
    w.fmt("GPS", "QBBIHBcLLeffffB", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U")
    w.fmt("ARSP", "QBff", "TimeUS,I,Airspeed,DiffPress")
    w.fmt("CMD", "QHHHffffLLfB", "TimeUS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt,Frame")
    w.fmt("ARM", "QBIBH", "TimeUS,ArmState,ArmChecks,Forced,Method")
    w.fmt("EV", "QB", "TimeUS,Id")
    us = lambda tk: F.BOOT_US + int(round(tk * 1e6))   # noqa: E731
    if not armed:
        w.rec("ARM", TimeUS=us(0), ArmState=0)
    w.rec("MSG", TimeUS=us(0), Message="ArduCopter V4.5.7 (2a3dc4b7)")
    for k, (cmd, la, lo, alt) in enumerate(F.MISSION):
        w.rec("CMD", TimeUS=us(0), CTot=len(F.MISSION), CNum=k, CId=cmd, Lat=la, Lng=lo, Alt=alt, Frame=3)
    air = F.VEL - F.WIND
    for k, tk in enumerate(t):
        if armed and abs(tk - F.T_ON) < 1e-9 and arm_msgs:
            if arm_msgs == "ARM":
                w.rec("ARM", TimeUS=us(tk), ArmState=1)
            else:
                w.rec("EV", TimeUS=us(tk), Id=10)
        if position and ekf:
            w.rec("POS", TimeUS=us(tk), Lat=lat[k], Lng=lon[k], Alt=amsl[k])
        if position and ekf is None:
            crs = np.degrees(np.arctan2(F.VEL[0], F.VEL[1])) % 360
            fix = not any(a - 1e-9 <= tk < b - 1e-9 for a, b in no_fix)
            w.rec("GPS", TimeUS=us(tk), I=0, Status=3 if fix else 1, Lat=lat[k], Lng=lon[k],
                  Alt=amsl[k], Spd=float(np.hypot(F.VEL[0], F.VEL[1])), GCrs=float(crs), VZ=-F.VEL[2])
            w.rec("GPS", TimeUS=us(tk), I=1, Status=3, Lat=0.0, Lng=0.0, Alt=0.0)   # a second GPS, ignored
        if ekf:
            w.rec(f"{ekf}1", TimeUS=us(tk), C=0, VN=F.VEL[1], VE=F.VEL[0], VD=-F.VEL[2])
            w.rec(f"{ekf}1", TimeUS=us(tk), C=1, VN=99.0, VE=99.0, VD=99.0)   # a second core, ignored
            w.rec(f"{ekf}2", TimeUS=us(tk), C=0, VWN=F.WIND[1], VWE=F.WIND[0])
        w.rec("ARSP", TimeUS=us(tk), I=0, Airspeed=float(np.hypot(air[0], air[1])))
        if battery:
            w.rec("BAT", TimeUS=us(tk), Inst=0, Volt=F.volts(tk), Curr=F.amps(tk))
            w.rec("BAT", TimeUS=us(tk), Inst=1, Volt=1.0, Curr=500.0)  # a second battery, ignored
        if armed and abs(tk - F.T_OFF) < 1e-9 and arm_msgs:
            if arm_msgs == "ARM":
                w.rec("ARM", TimeUS=us(tk), ArmState=0)
            else:
                w.rec("EV", TimeUS=us(tk), Id=11)
    w.save(path, cut_at=cut_at)
    return path


def make_tlog(path, *, cut_at=None, battery=True, position=True, armed=True, sys_status_only=False,
              items_sent=None, gps_raw=False, wind_cov=False):
    """items_sent: how many mission items the GCS got through before giving up (all by default);
    gps_raw: positions as GPS_RAW_INT only; wind_cov: wind as WIND_COV (PX4) instead of WIND."""
    t, lat, lon, amsl, _pos = F.truth()
    f = TlogFile(system_id=1, component_id=1)
    gcs = f.mod.MAVLink(None, srcSystem=255, srcComponent=190)
    mav = f.mav
    t0 = F.UNIX0
    # a mission upload: the GCS sends the count and the items (the vehicle's requests omitted)
    f.add(t0, mav.heartbeat_encode(2, 3, 0, 0, 3))
    f.add(t0, gcs.mission_count_encode(1, 1, len(F.MISSION), 0), mav=gcs)
    for k, (cmd, la, lo, alt) in enumerate(F.MISSION[:items_sent]):
        f.add(t0, gcs.mission_item_int_encode(1, 1, k, 3, cmd, 0, 1, 0, 0, 0, 0,
                                              int(round(la * 1e7)), int(round(lo * 1e7)), alt, 0), mav=gcs)
    f.add(t0, mav.mission_ack_encode(255, 190, 0 if items_sent is None else 5, 0))   # ACCEPTED / CANCELLED
    f.add(t0, mav.statustext_encode(6, b"ArduCopter V4.5.7 (2a3dc4b7)"))
    d = np.degrees(np.arctan2(-F.WIND[0], -F.WIND[1])) % 360    # where the wind comes from
    for k, tk in enumerate(t):
        ts = t0 + tk
        on = armed and F.T_ON <= tk + 1e-9 and tk < F.T_OFF - 1e-9
        if abs(tk - round(tk)) < 1e-9:      # 1 Hz; T_ON and T_OFF fall on these
            f.add(ts, mav.heartbeat_encode(2, 3, 128 if on else 0, 3, 4))
        if position and gps_raw:
            f.add(ts, mav.gps_raw_int_encode(int(tk * 1e6), 3 if tk >= 1.0 else 1, int(round(lat[k] * 1e7)),
                                             int(round(lon[k] * 1e7)), int(round(amsl[k] * 1000)),
                                             100, 100, 500, 0, 10))
        elif position:
            f.add(ts, mav.global_position_int_encode(
                int(tk * 1000), int(round(lat[k] * 1e7)), int(round(lon[k] * 1e7)),
                int(round(amsl[k] * 1000)), 0, int(round(F.VEL[1] * 100)),
                int(round(F.VEL[0] * 100)), int(round(-F.VEL[2] * 100)), 0))
        if wind_cov:
            f.add(ts, mav.wind_cov_encode(int(tk * 1e6), F.WIND[1], F.WIND[0], -F.WIND[2],
                                          0.1, 0.1, 50.0, 1.0, 1.0))
        else:
            f.add(ts, mav.wind_encode(float(d), float(np.hypot(F.WIND[0], F.WIND[1])), 0.0))
        if abs(tk - 20.0) < 1e-9:   # ArduPilot tells its guided target as a lone MISSION_ITEM: not a mission
            f.add(ts, mav.mission_item_encode(255, 190, 1, 3, 17, 2, 1, 0, 0, 0, 0, 1.0, 2.0, 3.0, 0))
        if battery:
            mv, ca = int(round(F.volts(tk) * 1000)), int(round(F.amps(tk) * 100))
            if not sys_status_only:
                f.add(ts, mav.battery_status_encode(0, 1, 3, 32767, [mv] + [65535] * 9, ca, -1, -1, 50))
                # a second battery (e.g. the payload's), reported but not read
                f.add(ts, mav.battery_status_encode(1, 1, 3, 32767, [1000] + [65535] * 9, 5000, -1, -1, 50))
            f.add(ts, mav.sys_status_encode(0, 0, 0, 0, mv, ca, 50, 0, 0, 0, 0, 0, 0))
    f.save(path, cut_at=cut_at)
    return path


ULOG_TOPICS = {
    "battery_status": "uint64_t timestamp;float voltage_v;float current_a;uint8_t id;",
    "vehicle_global_position": "uint64_t timestamp;double lat;double lon;float alt;",
    "vehicle_local_position": ("uint64_t timestamp;float x;float y;float z;float vx;float vy;float vz;"
                               "double ref_lat;double ref_lon;float ref_alt;bool xy_global;bool z_global;"),
    "wind": "uint64_t timestamp;float windspeed_north;float windspeed_east;",
    "airspeed_validated": "uint64_t timestamp;float true_airspeed_m_s;",
    "vehicle_status": "uint64_t timestamp;uint8_t arming_state;",
}


def make_ulog(path, *, cut_at=None, battery=True, position=True, armed=True, global_position=True,
              gps_only=False, wind_topic="wind", arming_topic="vehicle_status"):
    """gps_only: older PX4 without a global position estimate: vehicle_gps_position (degE7, mm)
    and a local position with no global reference."""
    t, lat, lon, amsl, pos = F.truth()
    ts = (F.BOOT_US + np.round(t * 1e6)).astype(np.uint64)
    n = t.size
    air = F.VEL - F.WIND
    topics = {}
    if battery:
        topics["battery_status"] = (ULOG_TOPICS["battery_status"],
                                    {"timestamp": ts, "voltage_v": F.volts(t), "current_a": F.amps(t)})
    if position and global_position:
        topics["vehicle_global_position"] = (ULOG_TOPICS["vehicle_global_position"],
                                             {"timestamp": ts, "lat": lat, "lon": lon, "alt": amsl})
    local = {"timestamp": ts, "vx": np.full(n, F.VEL[1]), "vy": np.full(n, F.VEL[0]),
             "vz": np.full(n, -F.VEL[2])}
    if position:
        # PX4's local frame: NED around a reference 50 m south-west of the first fix
        local.update({"x": pos[:, 1] + 50.0, "y": pos[:, 0] + 50.0, "z": -(pos[:, 2] - 3.0),
                      "ref_lat": np.full(n, F.LAT0), "ref_lon": np.full(n, F.LON0),
                      "ref_alt": np.full(n, F.AMSL0 + 3.0), "xy_global": np.ones(n, bool),
                      "z_global": np.ones(n, bool)})
        if not global_position:
            from groundplanner.frame import LocalFrame
            # put the reference where 50 m south-west of the first fix lies
            rlat, rlon = LocalFrame(F.LAT0, F.LON0).to_wgs84(-50.0, -50.0)
            local["ref_lat"][:] = rlat
            local["ref_lon"][:] = rlon
    if gps_only:
        local["xy_global"][:] = False
        local["z_global"][:] = False
        del topics["vehicle_global_position"]
        topics["vehicle_gps_position"] = (
            "uint64_t timestamp;int32_t lat;int32_t lon;int32_t alt;uint8_t fix_type;",
            {"timestamp": ts, "lat": np.round(lat * 1e7).astype(np.int32),
             "lon": np.round(lon * 1e7).astype(np.int32),
             "alt": np.round(amsl * 1e3).astype(np.int32),
             "fix_type": np.where(t < 1.0, 2, 3).astype(np.uint8)})   # a 2D fix first: not used
    topics["vehicle_local_position"] = (ULOG_TOPICS["vehicle_local_position"], local)
    topics[wind_topic] = (ULOG_TOPICS["wind"], {"timestamp": ts[::5], "windspeed_north": np.full(ts[::5].size, F.WIND[1]),
                                            "windspeed_east": np.full(ts[::5].size, F.WIND[0])})
    topics["airspeed_validated"] = (ULOG_TOPICS["airspeed_validated"],
                                    {"timestamp": ts, "true_airspeed_m_s": np.full(n, np.hypot(air[0], air[1]))})
    if armed:
        st_t = np.array([0.0, F.T_ON, 20.0, F.T_OFF])
        st = np.array([1, 2, 2, 1], np.uint8)
    else:
        st_t, st = np.array([0.0, 20.0]), np.array([1, 1], np.uint8)
    st_ts = (F.BOOT_US + np.round(st_t * 1e6)).astype(np.uint64)
    if arming_topic == "vehicle_status":
        topics["vehicle_status"] = (ULOG_TOPICS["vehicle_status"], {"timestamp": st_ts, "arming_state": st})
    else:
        topics["actuator_armed"] = ("uint64_t timestamp;bool armed;", {"timestamp": st_ts, "armed": st == 2})
    # the writer needs the topics' samples in time order: vehicle_status last is fine
    write_ulog(path, topics, info={"sys_name": "PX4", "ver_hw": "PX4_SITL"}, cut_at=cut_at)
    return path


MAKERS = {"bin": make_bin, "tlog": make_tlog, "ulg": make_ulog}


def _path(tmp_path, ext):
    return tmp_path / f"flight.{ext}"


# -- the known flight comes back ------------------------------------------------------------
@pytest.mark.parametrize("ext", ["bin", "tlog", "ulg"])
def test_reader_returns_the_flown_flight(tmp_path, ext):
    p = MAKERS[ext](_path(tmp_path, ext))
    fl = read_log(p)
    assert fl.source == str(p)
    # motors-on span only, time from its first sample
    assert fl.t_s[0] == 0.0 and np.all(np.diff(fl.t_s) > 0)
    assert fl.t_s[-1] == pytest.approx(F.T_OFF - F.T_ON, abs=1e-6)
    # frame at the first fix: the vehicle is at VEL * t_log there
    assert fl.origin == pytest.approx((F.LAT0, F.LON0, F.AMSL0), abs=1e-6)
    t_log = fl.t_s + F.T_ON
    np.testing.assert_allclose(fl.pos_enu_m, t_log[:, None] * F.VEL[None, :], atol=0.05)
    np.testing.assert_allclose(fl.amsl_m, F.AMSL0 + F.VEL[2] * t_log, atol=0.01)
    assert fl.vel_source == "log"
    np.testing.assert_allclose(fl.vel_enu_mps, np.broadcast_to(F.VEL, fl.vel_enu_mps.shape), atol=1e-4)
    assert fl.air_enu_mps is not None
    np.testing.assert_allclose(fl.air_enu_mps, np.broadcast_to(F.VEL - F.WIND, fl.air_enu_mps.shape), atol=1e-3)
    # battery: the series as logged, the second battery / instance ignored
    np.testing.assert_allclose(fl.voltage_v, F.volts(t_log), atol=1e-3)
    np.testing.assert_allclose(fl.current_a, F.amps(t_log), atol=1e-2)
    assert trapezoid(fl.power_w, fl.t_s) == pytest.approx(F.energy_j(), rel=1e-4)
    assert not any("cut" in w for w in fl.warnings)


@pytest.mark.parametrize("ext", ["bin", "tlog"])
def test_mission_and_vehicle_from_ardupilot_logs(tmp_path, ext):
    fl = read_log(MAKERS[ext](_path(tmp_path, ext)))
    assert any("2 batteries; only the first" in w for w in fl.warnings), fl.warnings
    assert fl.vehicle.startswith("ArduCopter V4.5.7")
    assert [m["command"] for m in fl.mission] == [c for c, *_ in F.MISSION]
    assert [m["seq"] for m in fl.mission] == [0, 1, 2, 3]
    for m, (_c, la, lo, alt) in zip(fl.mission, F.MISSION):
        assert (m["x"], m["y"], m["z"]) == pytest.approx((la, lo, alt), abs=1e-6)


def test_tlog_incomplete_mission_transfer_is_returned_with_a_warning(tmp_path):
    fl = read_log(make_tlog(_path(tmp_path, "tlog"), items_sent=2))
    assert [m["command"] for m in fl.mission] == [22, 16]
    assert any("2 mission items of an incomplete transfer" in w for w in fl.warnings), fl.warnings


def test_ulog_vehicle_and_airspeed(tmp_path):
    fl = read_log(make_ulog(_path(tmp_path, "ulg")))
    assert fl.vehicle == "PX4 PX4_SITL"
    assert fl.mission is None and fl.payload_kg is None
    air = F.VEL - F.WIND
    np.testing.assert_allclose(fl.extra["airspeed_mps"], np.hypot(air[0], air[1]), atol=1e-4)


def test_ulog_local_position_placed_on_the_globe_through_its_reference(tmp_path):
    fl = read_log(make_ulog(_path(tmp_path, "ulg"), global_position=False))
    assert fl.origin[:2] == pytest.approx((F.LAT0, F.LON0), abs=2e-7)
    assert fl.origin[2] == pytest.approx(F.AMSL0, abs=1e-3)
    t_log = fl.t_s + F.T_ON
    np.testing.assert_allclose(fl.pos_enu_m, t_log[:, None] * F.VEL[None, :], atol=0.05)


def test_ulog_gps_fixes_when_no_global_position_estimate(tmp_path):
    fl = read_log(make_ulog(_path(tmp_path, "ulg"), gps_only=True))
    # the frame is at the first 3D fix (t = 1 s), so the vehicle is at VEL * (t_log - 1) there
    k1 = int(np.argmin(np.abs(F.times() - 1.0)))
    lat1, lon1, amsl1 = F.truth()[1][k1], F.truth()[2][k1], F.truth()[3][k1]
    assert fl.origin == pytest.approx((lat1, lon1, amsl1), abs=1e-6)
    t_log = fl.t_s + F.T_ON
    np.testing.assert_allclose(fl.pos_enu_m, (t_log - 1.0)[:, None] * F.VEL[None, :], atol=0.05)
    assert fl.vel_source == "log"


@pytest.mark.parametrize("ext,kw", [
    ("bin", {"ekf": "NKF"}), ("bin", {"ekf": None}), ("tlog", {"gps_raw": True}),
    ("tlog", {"wind_cov": True}), ("ulg", {"wind_topic": "wind_estimate"}),
    ("ulg", {"arming_topic": "actuator_armed"}),
])
def test_other_message_sets_give_the_same_flight(tmp_path, ext, kw):
    """EKF2 names, GPS-only position and velocity, GPS_RAW_INT, WIND_COV, older PX4 topics."""
    fl = read_log(MAKERS[ext](_path(tmp_path, ext), **kw))
    assert fl.t_s[-1] == pytest.approx(F.T_OFF - F.T_ON, abs=1e-6)
    t_log = fl.t_s + F.T_ON
    gps_first = kw.get("ekf", "X") is None or kw.get("gps_raw")
    t_fix0 = 1.0 if gps_first else 0.0            # the first 3D fix is the frame origin
    np.testing.assert_allclose(fl.pos_enu_m, (t_log - t_fix0)[:, None] * F.VEL[None, :], atol=0.05)
    if kw.get("gps_raw"):
        assert fl.vel_source == "differentiated"   # GPS_RAW_INT positions only
        np.testing.assert_allclose(fl.vel_enu_mps, np.broadcast_to(F.VEL, fl.vel_enu_mps.shape), atol=0.15)
    else:
        assert fl.vel_source == "log"
        np.testing.assert_allclose(fl.vel_enu_mps, np.broadcast_to(F.VEL, fl.vel_enu_mps.shape), atol=2e-3)
    if kw.get("ekf", "X") is None:
        assert fl.air_enu_mps is None                # no wind estimate without an EKF
    else:
        np.testing.assert_allclose(fl.air_enu_mps, fl.vel_enu_mps - F.WIND[None, :], atol=1e-3)
    assert trapezoid(fl.power_w, fl.t_s) == pytest.approx(F.energy_j(), rel=1e-4)


def test_motors_on_without_fix_and_gaps_in_fixes_are_reported(tmp_path):
    """The seconds of flight the FlightLog leaves out, or bridges, are said."""
    fl = read_log(make_bin(_path(tmp_path, "bin"), ekf=None, no_fix=[(0.0, 5.0), (20.0, 26.0)]))
    assert fl.t_s[0] == 0.0 and fl.t_s[-1] == pytest.approx(F.T_OFF - 5.0, abs=1e-6)
    assert any("3.0 s before the first position fix; they are left out" in w for w in fl.warnings), fl.warnings
    assert any("stop for up to 6.2 s in flight" in w for w in fl.warnings), fl.warnings
    # a straight line across the gap: right here, the vehicle flies one
    np.testing.assert_allclose(fl.pos_enu_m, fl.t_s[:, None] * F.VEL[None, :], atol=0.05)   # origin: the 5 s fix
    whole = read_log(make_bin(tmp_path / "whole.bin", ekf=None))
    assert not any("position fix" in w for w in whole.warnings)


def test_dataflash_arming_events_when_no_arm_message(tmp_path):
    fl = read_log(make_bin(_path(tmp_path, "bin"), arm_msgs="EV"))
    assert fl.t_s[-1] == pytest.approx(F.T_OFF - F.T_ON, abs=1e-6)
    assert fl.extra["airspeed_mps"] == pytest.approx(np.hypot(*(F.VEL - F.WIND)[:2]), abs=1e-4)


def test_tlog_falls_back_to_sys_status_battery(tmp_path):
    fl = read_log(make_tlog(_path(tmp_path, "tlog"), sys_status_only=True))
    assert trapezoid(fl.power_w, fl.t_s) == pytest.approx(F.energy_j(), rel=1e-4)


# -- cut files -------------------------------------------------------------------------------
@pytest.mark.parametrize("ext", ["bin", "tlog", "ulg"])
def test_file_cut_mid_record_reads_to_the_last_complete_record(tmp_path, ext):
    whole = read_log(MAKERS[ext](tmp_path / f"whole.{ext}"))
    # the log stops in flight, 5 bytes into a record: the motors were on to the end
    cut = read_log(MAKERS[ext](tmp_path / f"cut.{ext}", cut_at=0.7))
    assert any("cut mid-record" in w for w in cut.warnings), cut.warnings
    assert not any("cut mid-record" in w for w in whole.warnings)
    n = len(cut)
    assert 0.4 * len(whole) < n < 0.9 * len(whole)
    # everything before the cut is there, as in the whole file
    np.testing.assert_array_equal(cut.t_s, whole.t_s[:n])
    np.testing.assert_array_equal(cut.current_a, whole.current_a[:n])
    np.testing.assert_allclose(cut.pos_enu_m, whole.pos_enu_m[:n], atol=1e-9)
    # and the last complete record of the cut log is near 70 % of the flight
    assert abs(cut.t_s[-1] + F.T_ON - 0.7 * F.T_END) < 2.0


# -- what is needed is missing -------------------------------------------------------------
@pytest.mark.parametrize("ext,missing,field", [
    ("bin", "battery", "BAT.Volt"), ("bin", "position", "POS or GPS"), ("bin", "armed", "ARM.ArmState"),
    ("tlog", "battery", "BATTERY_STATUS"), ("tlog", "position", "GLOBAL_POSITION_INT"),
    ("tlog", "armed", "HEARTBEAT.base_mode"),
    ("ulg", "battery", "battery_status.voltage_v"), ("ulg", "position", "vehicle_global_position"),
    ("ulg", "armed", "vehicle_status.arming_state"),
])
def test_missing_battery_position_or_arming_is_an_input_error(tmp_path, ext, missing, field):
    p = MAKERS[ext](_path(tmp_path, ext), **{missing: False})
    with pytest.raises(InputError) as err:
        read_log(p)
    assert err.value.where == str(p)
    assert field in err.value.message
    assert err.value.exit_code == 2
    assert "{" not in str(err.value) and "[" not in str(err.value)


def test_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="unknown flight-log format"):
        read_log(tmp_path / "flight.txt")
    with pytest.raises(InputError, match="no such log file"):
        read_log(tmp_path / "absent.tlog")
    with pytest.raises(InputError, match="CSV logs only"):
        read_log(make_tlog(_path(tmp_path, "tlog")), parameters={})


def test_log_without_arming_state_is_taken_whole_with_a_warning(tmp_path):
    fl = read_log(make_bin(_path(tmp_path, "bin"), arm_msgs=None))
    assert fl.t_s[-1] == pytest.approx(F.T_END, abs=1e-6)
    assert any("does not say when the motors were on" in w for w in fl.warnings)
    assert "armed" not in fl.extra


@pytest.mark.parametrize("tail", [b"\xa3\x95", b"\xa3\x95\x81\x00"])
def test_dataflash_ending_inside_a_record_header_warns(tmp_path, tail):
    """As a real ArduCopter log cut at 80 KiB ends: the first bytes of a record's header."""
    p = make_bin(_path(tmp_path, "bin"))
    whole = read_log(p)
    p.write_bytes(p.read_bytes() + tail)
    fl = read_log(p)
    assert any(f"cut mid-record: the {len(tail)} bytes" in w for w in fl.warnings), fl.warnings
    np.testing.assert_array_equal(fl.current_a, whole.current_a)


@pytest.mark.parametrize("name", ["flight.csv", "flight.csv.gz", "FLIGHT.CSV.GZ"])
def test_csv_logs_go_to_the_dataset_reader_with_its_options(tmp_path, monkeypatch, name):
    """The dispatch only (the CMU reader has its own tests): the path and keywords reach it."""
    import sys
    import types

    calls = []
    mod = types.ModuleType("groundplanner.logs.cmu_csv")
    mod.read_cmu_csv = lambda path, **kw: calls.append((path, kw)) or "read"
    monkeypatch.setitem(sys.modules, "groundplanner.logs.cmu_csv", mod)
    p = tmp_path / name
    assert read_log(p, parameters={"payload": 0.5}) == "read"
    assert calls == [(p, {"parameters": {"payload": 0.5}})]
