"""Issue 13: heights and times of the GeoJSON / KML views are right in Google Earth and QGIS.

- one altitude mode for the track and the buildings (relativeToGround), so a scenario whose ground
  elevation differs from the viewer's terrain still shows the track over the roofs;
- GeoJSON states its altitude datum;
- times start at the order's departure, else the report's planning time: exports of one report
  are byte-identical; take-off and landing are timed at the vehicle's vertical speeds.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import replace
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from click.testing import CliRunner

from groundplanner.cli import main
from groundplanner.formats import route_geojson, write_route_kml
from groundplanner.formats._view import mission_path
from groundplanner.formats.kml import GX_NS, KML_NS
from groundplanner.mission import build_mission
from groundplanner.mission import commands as C

from ..mission.scenarios import GROUND_M, outbound_xy, route_from_xy, scenario

NS = {"k": KML_NS, "gx": GX_NS}


@pytest.fixture(scope="module")
def built():
    sc = scenario(action="land")
    r = route_from_xy(outbound_xy())
    return sc, r, build_mission(r, sc)


def test_kml_track_and_buildings_share_one_altitude_mode(built, tmp_path):
    """The landed KML put the track at absolute AMSL and the buildings relativeToGround: with the
    li2022-urban ground of 10 m AMSL at Canberra (terrain 584 m) the track sat underground."""
    sc, r, m = built
    root = ET.parse(write_route_kml(tmp_path / "r.kml", m, route=r, scenario=sc)).getroot()
    modes = {}
    for pm in root.iter(f"{{{KML_NS}}}Placemark"):
        name = pm.findtext("k:name", namespaces=NS)
        if name.startswith("fence"):
            continue  # fences are drawn on the ground
        found = [el.text for el in pm.iter(f"{{{KML_NS}}}altitudeMode")]
        assert found, name
        modes[name] = set(found)
    assert set().union(*modes.values()) == {"relativeToGround"}, modes
    # heights: the track's top is the cruise height above ground, a roof is its height above ground
    pms = {pm.findtext("k:name", namespaces=NS): pm for pm in root.iter(f"{{{KML_NS}}}Placemark")}
    track = pms["planned route"].find("gx:Track", NS)
    z = np.array([float(c.text.split()[2]) for c in track.findall("gx:coord", NS)])
    assert z.max() == pytest.approx(r.points_m[:, 2].max(), abs=1e-3) and z.min() == pytest.approx(0.0, abs=1e-3)
    tall = next(pm for name, pm in pms.items() if name.startswith("tall"))
    roof = {float(p.split(",")[2]) for p in tall.findtext("k:Polygon/k:outerBoundaryIs/k:LinearRing/k:coordinates",
                                                           namespaces=NS).split()}
    assert roof == {50.0}
    assert "above the ground" in root.findtext("k:Document/k:description", namespaces=NS)


def test_geojson_states_its_altitude_datum(built):
    sc, r, m = built
    doc = route_geojson(m, r, sc)
    props = doc["properties"]
    assert "mean sea level" in props["altitude_datum"] and props["ground_elevation_m"] == GROUND_M
    path = next(f for f in doc["features"] if f["properties"]["kind"] == "mission_path")
    z = np.array(path["geometry"]["coordinates"])[:, 2]
    assert np.allclose(z - GROUND_M, path["properties"]["height_m"], atol=1e-3)
    tall = next(f for f in doc["features"] if f["properties"].get("id") == "tall")
    assert tall["properties"]["top_m_amsl"] == pytest.approx(GROUND_M + 50.0)


def test_takeoff_and_landing_timed_at_vertical_speeds(built):
    sc, _, m = built
    v = sc.vehicle
    path = mission_path(m, (v.climb_speed_mps, v.descent_speed_mps))
    takeoff = next(k for k, p in enumerate(path) if p.command in C.TAKEOFF)
    dz = path[takeoff].alt_amsl_m - path[takeoff - 1].alt_amsl_m
    assert dz > 5
    assert path[takeoff].time_s - path[takeoff - 1].time_s == pytest.approx(dz / v.climb_speed_mps, rel=1e-6)
    land = max(k for k, p in enumerate(path) if p.command in C.LANDING)
    dz = path[land - 1].alt_amsl_m - path[land].alt_amsl_m
    assert path[land].time_s - path[land - 1].time_s == pytest.approx(dz / v.descent_speed_mps, rel=1e-6)
    # the views use the scenario's vehicle
    doc = route_geojson(m, None, sc)
    times = next(f for f in doc["features"] if f["properties"]["kind"] == "mission_path")["properties"]["time_s"]
    assert times[-1] == pytest.approx(path[-1].time_s, abs=1e-3)


def test_kml_starts_at_the_orders_departure(built, tmp_path):
    sc, r, m = built
    dep = dt.datetime(2026, 12, 17, 9, 30, tzinfo=dt.timezone.utc)
    sc2 = sc.with_order(departure=dep)
    root = ET.parse(write_route_kml(tmp_path / "r.kml", m, route=r, scenario=sc2)).getroot()
    first = root.find(".//gx:Track/k:when", NS).text
    assert first == "2026-12-17T09:30:00.000000Z"
    assert route_geojson(m, r, sc2)["properties"]["start_time_utc"] == "2026-12-17T09:30:00Z"


DEPARTURE_ORDER = """\
id = "dep"
buildings = "b.geojson"
vehicle = "wu2025-multirotor"
departure = 2026-12-17T10:15:00+01:00

[origin]
lat = -35.363261
lon = 149.165230
ground_elevation_m = 10.0

[pickup]
x_m = 0.0
y_m = 0.0

[dropoff]
x_m = 400.0
y_m = 0.0
"""


def _b():
    d = 0.0005
    ring = [[149.1672, -35.3636], [149.1672 + d, -35.3636], [149.1672 + d, -35.3636 + d],
            [149.1672, -35.3636 + d], [149.1672, -35.3636]]
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "id": "b1", "properties": {"height": 20},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]}


def test_departure_alone_is_accepted_and_sets_the_clock(tmp_path):
    """The landed loader refused a departure without a deadline."""
    from groundplanner.scenario import load_order

    (tmp_path / "order.toml").write_text(DEPARTURE_ORDER)
    (tmp_path / "b.geojson").write_text(json.dumps(_b()))
    sc = load_order(tmp_path / "order.toml")
    assert sc.order.departure == dt.datetime(2026, 12, 17, 9, 15, tzinfo=dt.timezone.utc)
    assert sc.order.mission_time_s is None
    # the report records it, and the views of that report start there (not at the planning time)
    from groundplanner.formats._view import report_start_time
    from groundplanner.pipeline import scenario_summary

    summary = scenario_summary(sc)
    assert summary["departure_utc"] == "2026-12-17T09:15:00Z"
    assert report_start_time({"scenario": summary, "planned_utc": "2027-01-01T00:00:00Z"}) == sc.order.departure


def test_deadline_still_needs_a_departure(tmp_path):
    from groundplanner.errors import InputError
    from groundplanner.scenario import load_order

    (tmp_path / "b.geojson").write_text(json.dumps(_b()))
    (tmp_path / "order.toml").write_text(DEPARTURE_ORDER.replace(
        "departure = 2026-12-17T10:15:00+01:00", "departure = 2026-12-17T10:15:00+01:00\ndeadline = 2026-12-17T10:25:00+01:00"))
    assert load_order(tmp_path / "order.toml").order.mission_time_s == 600.0
    (tmp_path / "order.toml").write_text(DEPARTURE_ORDER.replace(
        "departure = 2026-12-17T10:15:00+01:00", "deadline = 2026-12-17T10:25:00+01:00"))
    with pytest.raises(InputError, match="deadline needs a departure"):
        load_order(tmp_path / "order.toml")


@pytest.mark.parametrize("deadline,seconds", [
    ("2026-12-17T04:25:00-05:00", 600.0),     # another time zone, the same instant as 10:25+01:00
    ("2026-12-17T09:25:00", 600.0),           # no offset: UTC (as docs/inputs.md says)
    ("2026-12-17T09:25:00Z", 600.0),
])
def test_deadline_and_departure_in_different_time_zones(tmp_path, deadline, seconds):
    """A deadline and a departure in different time zones (or one without an offset) crashed the
    loader with a traceback."""
    from groundplanner.scenario import load_order

    (tmp_path / "b.geojson").write_text(json.dumps(_b()))
    (tmp_path / "order.toml").write_text(DEPARTURE_ORDER.replace(
        "departure = 2026-12-17T10:15:00+01:00", f"departure = 2026-12-17T10:15:00+01:00\ndeadline = {deadline}"))
    assert load_order(tmp_path / "order.toml").order.mission_time_s == seconds


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    d = tmp_path_factory.mktemp("planned")
    (d / "order.toml").write_text(DEPARTURE_ORDER.replace("departure = 2026-12-17T10:15:00+01:00\n", ""))
    (d / "b.geojson").write_text(json.dumps(_b()))
    r = CliRunner().invoke(main, ["plan", "--order", str(d / "order.toml"), "--out", str(d / "out")])
    assert r.exit_code == 0, r.output
    return d


@pytest.mark.parametrize("suffix", [".kml", ".geojson"])
def test_exports_of_one_report_are_byte_identical(planned, suffix):
    rep = planned / "out" / "report.json"
    outs = []
    for k in range(2):
        out = planned / f"export{k}{suffix}"
        r = CliRunner().invoke(main, ["export", str(rep), "-o", str(out)])
        assert r.exit_code == 0, r.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    # with the scenario's buildings it is the file `plan` wrote, byte for byte
    out = planned / f"export-buildings{suffix}"
    r = CliRunner().invoke(main, ["export", str(rep), "--order", str(planned / "order.toml"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes() == (planned / "out" / f"route{suffix}").read_bytes()
    planned_utc = json.loads(rep.read_text())["planned_utc"]
    if suffix == ".kml":
        root = ET.fromstring(outs[0])
        first = root.find(".//gx:Track/k:when", NS).text
        assert first == planned_utc.replace("Z", ".000000Z")
        # the plan's own route.kml runs on the same clock
        own = ET.parse(planned / "out" / "route.kml").getroot()
        assert own.find(".//gx:Track/k:when", NS).text == first
    else:
        assert json.loads(outs[0])["properties"]["start_time_utc"] == planned_utc
