"""The CMU M100 CSV reader and the segmentation, on real logs shipped in tests/data/cmu-m100."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from groundplanner.logs.cmu_csv import differentiated_velocity, read_cmu_csv, read_cmu_parameters
from groundplanner.logs.segments import segment_flight

DATA = Path(__file__).resolve().parents[1] / "data" / "cmu-m100"
PARAMS = read_cmu_parameters(DATA / "parameters.csv")


def _log(fid: str):
    return read_cmu_csv(DATA / f"{fid}.csv.gz", PARAMS[fid])


def test_parameters_row_sets_payload_speed_altitude():
    log = _log("276")
    assert log.payload_kg == pytest.approx(0.5) and log.commanded_speed_mps == 10.0
    assert log.extra["altitude_m"] == 25.0 and log.extra["route"] == "R1"
    assert log.flight_id == "276" and log.vehicle == "dji-m100" and log.warnings == ()


def test_multi_altitude_route_value_is_read_not_a_crash(tmp_path):
    p = tmp_path / "parameters.csv"
    p.write_text("flight,speed,payload,altitude,date,local_time,route\n300,8.0,250.0,25-50-100-25,2019-10-01,9:00,R7\n")
    rows = read_cmu_parameters(p)
    assert rows["300"]["altitude_m"] == (25.0, 50.0, 100.0, 25.0)
    log = read_cmu_csv(DATA / "8.csv.gz", rows["300"])
    assert log.extra["altitude_m"] == (25.0, 50.0, 100.0, 25.0) and log.payload_kg == pytest.approx(0.25)


def test_body_velocity_rotated_to_enu_matches_differentiated_positions():
    log = _log("86")
    d = differentiated_velocity(log.t_s, log.pos_enu_m)
    fast = np.hypot(d[:, 0], d[:, 1]) > 3
    err = np.linalg.norm(log.vel_enu_mps[fast, :2] - d[fast, :2], axis=1)
    assert log.vel_source == "log" and fast.sum() > 100
    assert np.mean(err) < 0.6          # taken as ENU without the rotation it is ~10 m/s


def test_current_positive_when_discharging_and_power_is_v_times_i():
    log = _log("276")
    airborne = log.pos_enu_m[:, 2] > 10
    assert np.median(log.current_a[airborne]) > 10
    assert np.allclose(log.power_w, log.voltage_v * log.current_a)


@pytest.mark.parametrize("gz", [True, False])
def test_file_cut_mid_record_reads_to_last_complete_record(tmp_path, gz):
    text = gzip.decompress((DATA / "276.csv.gz").read_bytes()).decode()
    n_records = text.count("\n") - 1
    cut = text[: text.index("\n", len(text) // 2) + 25]      # 25 characters into a record
    p = tmp_path / ("cut.csv.gz" if gz else "cut.csv")
    data = cut.encode()
    if gz:
        data = gzip.compress(data)[:-8]   # and the gzip trailer missing too
    p.write_bytes(data)
    log = read_cmu_csv(p)
    assert len(log) == cut.count("\n") - 1 < n_records
    assert any("ends" in w for w in log.warnings)
    whole = read_cmu_csv(DATA / "276.csv.gz")
    assert np.array_equal(log.current_a, whole.current_a[: len(log)])


def test_not_a_cmu_csv_is_an_input_error(tmp_path):
    from groundplanner.errors import InputError

    p = tmp_path / "x.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="missing column"):
        read_cmu_csv(p)


def test_delivery_phases_in_order():
    s = segment_flight(_log("276"))
    assert s.flew and s.motors_on_s < s.liftoff_s < s.touchdown_s < s.motors_off_s
    kinds = [p.kind for p in s.phases]
    assert kinds[0] == "ground" and kinds[1] == "climb" and kinds[-2] == "descent" and kinds[-1] == "ground"
    assert kinds.count("cruise") >= 3            # R1 has three legs with stops between them
    assert all(a.t1_s == b.t0_s for a, b in zip(s.phases, s.phases[1:]))
    assert 1.0 < s.spool_up_s < 10.0


def test_hover_test_starts_in_air_and_ground_tests_never_lift_off():
    h = segment_flight(_log("221"))
    assert h.starts_inside and h.liftoff_s is None and h.of_kind("hover")
    off = segment_flight(_log("211"))
    assert off.motors_on_s is None
    idle = segment_flight(_log("217"))
    assert idle.motors_on_s is not None and not idle.flew and [p.kind for p in idle.phases] == ["ground"]


def test_anemometer_is_north_referenced_not_airframe_relative():
    """Ground minus air velocity (the wind) stays steadier over the legs with the documented reading."""
    from scipy.spatial.transform import Rotation

    from groundplanner.logs.cmu_csv import ANEMOMETER_OFFSET_DEG, ANEMOMETER_SCALE

    for fid in ("8", "276"):
        log = _log(fid)
        m = segment_flight(log).mask(len(log), "cruise")
        wind_doc = log.vel_enu_mps[m, :2] - log.air_enu_mps[m, :2]
        bx = Rotation.from_quat(log.extra["quaternion_xyzw"][m]).apply([1.0, 0.0, 0.0])
        heading = np.degrees(np.arctan2(bx[:, 0], bx[:, 1]))
        best_body = np.inf
        for off in range(0, 360, 10):       # the airframe-relative reading at its best offset
            a = np.radians(log.extra["wind_angle"][m] + heading + off)
            air = ANEMOMETER_SCALE * log.extra["wind_speed"][m, None] * np.stack([np.sin(a), np.cos(a)], axis=1)
            best_body = min(best_body, float(np.sum(np.var(log.vel_enu_mps[m, :2] - air, axis=0))))
        assert float(np.sum(np.var(wind_doc, axis=0))) < 0.5 * best_body
        assert ANEMOMETER_OFFSET_DEG == -18.0
