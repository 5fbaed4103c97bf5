"""Inputs that cannot mislead: files valid on their own but wrong together are refused before
anything is written (scenario.geography), and RFC 7946's rules are kept (closed rings, no crs)."""

from __future__ import annotations

import json
import logging

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from groundplanner.cli import main
from groundplanner.errors import InputError
from groundplanner.frame import LocalFrame
from groundplanner.scenario import load_buildings, load_order

from .test_bad_input import GOOD_B, GOOD_ORDER, assert_bad, building, collection, run, square

# Zurich: longitude 8.5, latitude 47.4, both valid either way round, so a swapped file parses
ZURICH_ORDER = """\
id = "z"
buildings = "b.geojson"
vehicle = "wu2025-multirotor"

[origin]
lat = 47.3769
lon = 8.5417
ground_elevation_m = 408

[pickup]
x_m = 0.0
y_m = 0.0

[dropoff]
x_m = 900.0
y_m = 200.0
"""


def zurich_city(swap: bool = False) -> dict:
    feats = []
    for i in range(12):
        ring = square(8.5435 + 0.0008 * (i % 4), 47.3775 + 0.0007 * (i // 4), d=0.0003)
        if swap:
            ring = [[lat, lon] for lon, lat in ring]
        feats.append(building(ring, id=f"way/{i}"))
    return collection(*feats)


def test_zurich_city_loads(tmp_path):
    (tmp_path / "order.toml").write_text(ZURICH_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(zurich_city()))
    r = CliRunner().invoke(main, ["validate", "--order", str(tmp_path / "order.toml")])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("command", ["plan", "validate"])
def test_swapped_lon_lat_is_refused_naming_the_swap(tmp_path, command):
    """Issue 13: a [lat, lon] buildings file was accepted (nearest building at 5285 km) and a
    straight line through the city came out GO."""
    (tmp_path / "order.toml").write_text(ZURICH_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(zurich_city(swap=True)))
    out = tmp_path / "out"
    args = [command, "--order", str(tmp_path / "order.toml")] + (["--out", str(out)] if command == "plan" else [])
    r = CliRunner().invoke(main, args)
    assert_bad(r, out, "b.geojson", "no building lies within 1 km of the flight area",
               "longitude and latitude swapped, 12 of 12 buildings lie inside it", "[latitude, longitude]")


def test_far_buildings_without_a_swap_give_the_offset(tmp_path):
    far = collection(building(square(149.2672, -35.3636)))  # ~9 km east of the pads
    r, out = run(tmp_path, buildings=far)
    assert_bad(r, out, "no building lies within 1 km", "b1 (feature 0)", "km east")
    assert "swapped" not in r.output


def test_latitude_beyond_90_suggests_the_swap(tmp_path):
    ring = [[lat, lon] for lon, lat in square(149.1672, -35.3636)]  # Canberra: lat 149 is impossible
    r, out = run(tmp_path, buildings=collection(building(ring)))
    assert_bad(r, out, "feature 0 (id b1)", "out of range", "looks like latitude, longitude")


def test_majority_outside_the_area_warns_with_the_count(tmp_path, caplog):
    inside = [building(square(149.1672, -35.3636), id="in")]
    outside = [building(square(149.1672 + 0.001 * i, -35.3560), id=f"out{i}") for i in range(3)]  # ~850 m north
    (tmp_path / "order.toml").write_text(GOOD_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(collection(*inside, *outside)))
    with caplog.at_level(logging.WARNING):
        load_order(tmp_path / "order.toml")
    msgs = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("3 of 4 buildings lie entirely outside the flight area" in m for m in msgs), msgs
    caplog.clear()
    (tmp_path / "b.geojson").write_text(json.dumps(collection(*inside, *outside[:1])))
    with caplog.at_level(logging.WARNING):
        load_order(tmp_path / "order.toml")
    assert not [r for r in caplog.records if "outside the flight area" in r.getMessage()]


FAR_DROPOFF = GOOD_ORDER.replace("x_m = 500.0", "x_m = 6500.0")


def test_pad_far_from_every_building_is_refused(tmp_path):
    r, out = run(tmp_path, FAR_DROPOFF)
    assert_bad(r, out, "order.toml", "dropoff (6500.0, 0.0) m is 6.3 km from the nearest building (b1",
               "[flight_area]")


def test_far_pad_inside_a_stated_flight_area_is_accepted(tmp_path):
    order = FAR_DROPOFF + "\n[flight_area]\nrectangle = [[-300.0, -300.0], [6800.0, 300.0]]\n"
    (tmp_path / "order.toml").write_text(order)
    (tmp_path / "b.geojson").write_text(json.dumps(GOOD_B))
    r = CliRunner().invoke(main, ["validate", "--order", str(tmp_path / "order.toml")])
    assert r.exit_code == 0, r.output


def test_point_buildings_count_for_the_pad_rule(tmp_path):
    circle = {"type": "Feature", "id": "c1", "properties": {"radius_m": 40, "height": 30},
              "geometry": {"type": "Point", "coordinates": [149.17955, -35.3632]}}  # ~1.3 km east
    r, out = run(tmp_path, GOOD_ORDER.replace("x_m = 500.0", "x_m = 1500.0"), collection(circle))
    assert_bad(r, out, "pickup (0.0, 0.0) m is 1.3 km from the nearest building (c1")


def test_far_inline_no_fly_zone_is_refused(tmp_path):
    order = GOOD_ORDER + '\n[[no_fly]]\nid = "stadium"\npolygon = [[5000, 5000], [5100, 5000], [5100, 5100]]\n'
    r, out = run(tmp_path, order)
    assert_bad(r, out, "order.toml", "no-fly zone stadium is 6.3 km from the flight area")


def _nfz_file(tmp_path, ring):
    order = GOOD_ORDER.replace('vehicle = "li2022-evtol"', 'vehicle = "li2022-evtol"\nno_fly_file = "nfz.geojson"')
    feat = {"type": "Feature", "id": "tower", "properties": {"ceiling_m": 200},
            "geometry": {"type": "Polygon", "coordinates": [ring]}}
    (tmp_path / "nfz.geojson").write_text(json.dumps(collection(feat)))
    return order


def test_no_fly_file_with_unclosed_ring_is_refused(tmp_path):
    order = _nfz_file(tmp_path, square(149.1660, -35.3640)[:-1])
    r, out = run(tmp_path, order)
    assert_bad(r, out, "nfz.geojson: feature 0 (id tower)", "exterior ring is not closed")


def test_no_fly_file_far_away_warns(tmp_path, caplog):
    order = _nfz_file(tmp_path, square(150.1660, -35.3640))
    (tmp_path / "order.toml").write_text(order)
    (tmp_path / "b.geojson").write_text(json.dumps(GOOD_B))
    with caplog.at_level(logging.WARNING):
        sc = load_order(tmp_path / "order.toml")
    assert len(sc.no_fly) == 1
    assert any("none of the 1 no-fly zones lies within 1 km" in r.getMessage() for r in caplog.records)


# RFC 7946 -------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["EPSG:2056", "urn:ogc:def:crs:EPSG::3857"])
def test_projected_crs_member_is_refused(tmp_path, name):
    b = dict(GOOD_B, crs={"type": "name", "properties": {"name": name}})
    r, out = run(tmp_path, buildings=b)
    assert_bad(r, out, "b.geojson: crs", f"coordinate reference system {name} is not WGS84", "RFC 7946")


def test_wgs84_crs_member_is_accepted(tmp_path):
    b = dict(GOOD_B, crs={"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}})
    (tmp_path / "order.toml").write_text(GOOD_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(b))
    assert len(load_order(tmp_path / "order.toml").buildings) == 1


def test_crs_member_in_a_local_file_is_refused(tmp_path):
    b = dict(GOOD_B, crs={"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}})
    order = GOOD_ORDER.replace('vehicle = "li2022-evtol"', 'vehicle = "li2022-evtol"\nbuildings_crs = "local"')
    r, out = run(tmp_path, order, b)
    assert_bad(r, out, "b.geojson: crs", 'buildings_crs = "local"')


def test_unclosed_ring_is_refused_not_fixed(tmp_path):
    r, out = run(tmp_path, buildings=collection(building(square(149.1672, -35.3636)[:-1] + [[149.1672, -35.3630]])))
    assert_bad(r, out, "feature 0 (id b1)", "exterior ring is not closed", "RFC 7946")


FRAME = LocalFrame(-35.363261, 149.165230, 10.0)


def _lonlat_ring(draw_pts):
    return [[149.1672 + dx * 1e-5, -35.3636 + dy * 1e-5] for dx, dy in draw_pts]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pts=st.lists(st.tuples(st.integers(-50, 50), st.integers(-50, 50)), min_size=3, max_size=8),
       close=st.booleans())
def test_reader_accepts_exactly_closed_valid_rings(tmp_path, pts, close):
    """Random rings: the reader returns a building with the ring's area exactly when the ring is
    closed, has >= 4 positions and is a valid polygon; otherwise a one-line InputError naming the
    feature (never a Python exception of another kind, never a silently closed ring)."""
    from shapely.geometry import Polygon

    ring = _lonlat_ring(pts)
    if close:
        ring = ring + [ring[0]]
    path = tmp_path / "b.geojson"
    path.write_text(json.dumps(collection(building(ring))))
    closed = len(ring) >= 4 and ring[0] == ring[-1]
    xy = [FRAME.to_local(lat, lon) for lon, lat in ring]
    ok = closed and Polygon(xy).is_valid and Polygon(xy).area > 0
    try:
        (b,) = load_buildings(path, FRAME)
    except InputError as err:
        assert not ok, str(err)
        assert "feature 0 (id b1)" in str(err) and "\n" not in str(err)
        if not closed and len(ring) >= 4:
            assert "not closed" in str(err)
    else:
        assert ok
        assert b.footprint.area == pytest.approx(Polygon(xy).area, rel=1e-9)


def _swapped_site(tmp_path):
    (tmp_path / "order.toml").write_text(ZURICH_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(zurich_city(swap=True)))
    return tmp_path / "order.toml"


def test_check_and_simulate_refuse_the_swapped_scenario_before_writing(tmp_path):
    from groundplanner.formats import write_mission
    from groundplanner.mission import build_mission

    from ..mission.scenarios import outbound_xy, route_from_xy, scenario

    sc = scenario()
    plan = write_mission(build_mission(route_from_xy(outbound_xy()), sc), tmp_path / "m.plan")
    order = _swapped_site(tmp_path)
    r = CliRunner().invoke(main, ["check", str(plan), "--order", str(order)])
    assert r.exit_code == 2 and "[latitude, longitude]" in r.output, r.output
    csv = tmp_path / "p.csv"
    r = CliRunner().invoke(main, ["simulate", str(plan), "--order", str(order), "-o", str(csv), "--plot",
                                  str(tmp_path / "p.png")])
    assert r.exit_code == 2 and "[latitude, longitude]" in r.output, r.output
    assert not csv.exists() and not (tmp_path / "p.png").exists()


def test_batch_with_a_swapped_base_order_writes_nothing(tmp_path):
    order = _swapped_site(tmp_path)
    (tmp_path / "orders.csv").write_text("id,pickup_x_m,pickup_y_m,dropoff_x_m,dropoff_y_m\no1,0,0,900,200\n")
    out = tmp_path / "fleet"
    r = CliRunner().invoke(main, ["batch", str(tmp_path / "orders.csv"), "--base-order", str(order),
                                  "--out", str(out), "--workers", "1", "--no-progress"])
    assert_bad(r, out, "b.geojson", "[latitude, longitude]")
