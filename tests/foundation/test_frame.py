import math

from hypothesis import given, settings, strategies as st

from groundplanner.frame import LocalFrame

FRAMES = {}


def frame(lat, lon):
    key = (round(lat, 3), round(lon, 3))
    if key not in FRAMES:
        FRAMES[key] = LocalFrame(key[0], key[1], 0.0)
    return FRAMES[key]


@settings(max_examples=80, deadline=None)
@given(
    lat0=st.floats(-80, 80), lon0=st.floats(-179.5, 179.5),
    r=st.floats(0, 20_000), theta=st.floats(0, 2 * math.pi),
)
def test_round_trip_within_1mm_over_20km(lat0, lon0, r, theta):
    # one frame per example (building its projection is the slow part), a ring of points in it
    import numpy as np

    f = frame(lat0, lon0)
    ang = theta + np.linspace(0, 2 * math.pi, 16, endpoint=False)
    rad = np.r_[r, np.linspace(0, 20_000, 15)]
    x, y = rad * np.cos(ang), rad * np.sin(ang)
    lat, lon = f.to_wgs84(x, y)
    x2, y2 = f.to_local(lat, lon)
    assert np.hypot(np.asarray(x2) - x, np.asarray(y2) - y).max() < 1e-3


def test_axes_are_east_and_north():
    f = LocalFrame(-35.363261, 149.165230, 10.0)
    x, y = f.to_local(-35.363261 + 0.01, 149.165230)
    assert abs(x) < 1e-6 and 1100 < y < 1112          # 0.01 deg of latitude ~ 1109 m north
    x, y = f.to_local(-35.363261, 149.165230 + 0.01)
    assert abs(y) < 1.0 and 900 < x < 910              # cos(35.36 deg) * 1113 m east
    assert f.amsl(5.0) == 15.0


def test_a_numpy_float_origin_makes_the_same_frame():
    import numpy as np

    a = LocalFrame(np.float64(-35.363261), np.float64(149.165230), 10.0)
    b = LocalFrame(-35.363261, 149.165230, 10.0)
    assert a.to_local(-35.36, 149.17) == b.to_local(-35.36, 149.17)
