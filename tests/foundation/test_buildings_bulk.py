"""Footprints read together (scenario/buildings.py, _PlainPolygons) are the footprints read one by
one, and a bad file gives the error of its first bad feature, whichever way that feature is read."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundplanner.errors import InputError
from groundplanner.frame import LocalFrame
from groundplanner.scenario.buildings import _polygon, load_buildings

FRAME = LocalFrame(-35.363261, 149.165230, 10.0)


def square(x, y, d=10.0, z=None):
    pts = [[x, y], [x + d, y], [x + d, y + d], [x, y + d], [x, y]]
    return [p + [z] for p in pts] if z is not None else pts


def feat(coords, fid, kind="Polygon", **props):
    c = [coords] if kind == "Polygon" else coords
    return {"type": "Feature", "id": fid, "geometry": {"type": kind, "coordinates": c},
            "properties": {"height": 12.5, **props}}


def write(tmp_path, feats):
    p = tmp_path / "b.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return p


def one_by_one(path, crs):
    """The footprints read feature by feature (the reader's own per-feature path)."""
    data = json.loads(path.read_text())
    return [_polygon(f["geometry"], FRAME, crs, f"feature {i}", False) for i, f in enumerate(data["features"])]


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(1, 50),
                          st.integers(3, 12), st.booleans()), min_size=1, max_size=30),
       st.sampled_from(["local", "wgs84"]))
def test_footprints_read_together_equal_one_by_one(tmp_path_factory, polys, crs):
    tmp_path = tmp_path_factory.mktemp("b")
    feats = []
    for k, (x, y, r, n, z) in enumerate(polys):
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])
        if crs == "wgs84":
            lat, lon = FRAME.to_wgs84(ring[:, 0], ring[:, 1])
            ring = np.column_stack([lon, lat])
        pts = [list(map(float, p)) + ([3.0] if z else []) for p in ring]
        pts.append(pts[0])
        feats.append(feat(pts, f"b{k}"))
    # and the geometries read one by one in any file: a holed polygon and a multipolygon
    feats.append(feat(square(5000, 5000, 40), "holed"))
    feats[-1]["geometry"]["coordinates"].append(square(5010, 5010, 5))
    feats.append(feat([[square(6000, 6000)], [square(6100, 6000)]], "multi", kind="MultiPolygon"))
    if crs == "wgs84":
        for f in feats[-2:]:
            c = json.dumps(f["geometry"]["coordinates"])
            f["geometry"]["coordinates"] = _to_lonlat(json.loads(c))
    path = write(tmp_path, feats)
    got = load_buildings(path, FRAME, crs=crs)
    ref = one_by_one(path, crs)
    assert [b.id for b in got] == [f["id"] for f in feats]
    assert [b.index for b in got] == list(range(len(feats)))
    assert all(b.height_m == 12.5 for b in got)
    for b, fp in zip(got, ref):
        assert b.footprint.wkb == fp.wkb, b.id


def _to_lonlat(c):
    if isinstance(c[0], (int, float)):
        lat, lon = FRAME.to_wgs84(c[0], c[1])
        return [float(lon), float(lat)]
    return [_to_lonlat(x) for x in c]


BOWTIE = [[0, 0], [10, 10], [10, 0], [0, 10], [0, 0]]


@pytest.mark.parametrize("bad,fragment", [
    (lambda: feat([[0, 0], [10, 0], [10, float("nan")], [0, 10], [0, 0]], "x"), "bad position"),
    (lambda: feat([[0, 0], [10, 0], [10, True], [0, 10], [0, 0]], "x"), "bad position"),
    (lambda: feat([[0, 0], [10, 0], [10, "10"], [0, 10], [0, 0]], "x"), "bad position"),
    (lambda: feat([[0, 0], [10, 0], [10, 10], [0, 10]], "x"), "not closed"),
    (lambda: feat([[0, 0], [10, 0], [0, 0]], "x"), "closed ring needs at least 4"),
    (lambda: feat(BOWTIE, "x"), "invalid polygon"),
    (lambda: feat([[0, 0], [10, 0], [20, 0], [0, 0]], "x"), "invalid polygon"),
])
def test_first_bad_feature_is_named(tmp_path, bad, fragment):
    # a good one, the bad one (feature 1), then a feature with its own error (feature 2): the
    # error of feature 1 is raised, as when every feature was read in turn
    feats = [feat(square(100, 100), "ok"), bad(), feat(square(200, 200), "later", height=-3)]
    path = tmp_path / "b.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))   # (NaN: a JSON extension json reads)
    with pytest.raises(InputError) as err:
        load_buildings(path, FRAME, crs="local")
    assert "feature 1 (id x)" in str(err.value) and fragment in str(err.value), str(err.value)


def test_later_error_waits_for_an_earlier_bad_footprint(tmp_path):
    # feature 1's polygon is invalid (read together, at the end) and feature 2 has a bad height
    # (found while reading): feature 1's error comes first
    feats = [feat(square(0, 0), "a"), feat(BOWTIE, "bow"), feat(square(50, 50), "c", height="tall")]
    with pytest.raises(InputError, match=r"feature 1 \(id bow\).*invalid polygon"):
        load_buildings(write(tmp_path, feats), FRAME, crs="local")
    feats[1] = feat(square(20, 20), "fine")
    with pytest.raises(InputError, match=r"feature 2 \(id c\).*not a number of metres"):
        load_buildings(write(tmp_path, feats), FRAME, crs="local")


def test_out_of_range_lonlat_is_named(tmp_path):
    feats = [feat(square(149.1672, -35.3636, 0.0005), "ok"), feat(square(190.0, -35.3636, 0.0005), "far")]
    with pytest.raises(InputError, match=r"feature 1 \(id far\).*out of range"):
        load_buildings(write(tmp_path, feats), FRAME, crs="wgs84")


def test_repair_of_a_footprint_read_together(tmp_path):
    got = load_buildings(write(tmp_path, [feat(BOWTIE, "bow")]), FRAME, crs="local", repair=True)
    assert got[0].footprint.is_valid and got[0].footprint.area > 0
