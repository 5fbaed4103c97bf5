"""A log cut at any byte (power lost mid-write) is read to its last complete record: either an
InputError naming what is missing (cut before the battery, the fixes or the arming), or the
flight up to the cut, warned about unless the cut falls between two records."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from test_log_readers import make_bin, make_tlog, make_ulog
from logwriters import RECORD_STARTS

from groundplanner.errors import InputError
from groundplanner.logs import read_log

MAKERS = {"bin": make_bin, "tlog": make_tlog, "ulg": make_ulog}


def _boundaries(ext: str, data: bytes, path) -> set[int]:
    """Offsets between two records (the file's start and end included)."""
    if ext == "ulg":
        out, pos = {0, 16}, 16
        while pos + 3 <= len(data):
            pos += 3 + struct.unpack("<H", data[pos:pos + 2])[0]
            out.add(pos)
        return out
    return set(RECORD_STARTS[str(path)]) | {0, len(data)}


@pytest.fixture(scope="module", params=["bin", "tlog", "ulg"])
def whole(request, tmp_path_factory):
    ext = request.param
    p = MAKERS[ext](tmp_path_factory.mktemp(ext) / f"whole.{ext}")
    data = p.read_bytes()
    return ext, data, read_log(p), _boundaries(ext, data, p), p.parent


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frac=st.floats(0.0, 1.0))
def test_cut_anywhere(whole, frac):
    ext, data, full, boundaries, d = whole
    cut = int(round(frac * len(data)))
    p = d / f"cut.{ext}"
    p.write_bytes(data[:cut])
    try:
        fl = read_log(p)
    except InputError as err:
        assert err.where == str(p)
        return
    warned = any("cut mid-record" in w for w in fl.warnings)
    assert warned == (cut not in boundaries), (cut, fl.warnings)
    if any("does not say when the motors" in w for w in fl.warnings):
        return          # cut before the arming record: the whole (short) log is taken
    n = len(fl)
    np.testing.assert_array_equal(fl.t_s, full.t_s[:n])
    np.testing.assert_array_equal(fl.current_a, full.current_a[:n])
