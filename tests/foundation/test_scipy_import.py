"""scipy's numpy namespace imported without numpy's f2py, testing, ma ... (_lazy.import_scipy_array_api):
the same namespace, the tool submodules handed out when asked for, numpy left as it was."""

from __future__ import annotations

import subprocess
import sys

_CODE = """
import sys
import numpy
all_before, dir_before = list(numpy.__all__), dir(numpy)
from groundplanner._lazy import import_scipy_array_api
import_scipy_array_api()
import scipy.sparse
loaded = [m for m in ("numpy.f2py", "numpy.testing", "charset_normalizer", "numpy.ma", "numpy.polynomial")
          if m in sys.modules]
assert numpy.__all__ == all_before and dir(numpy) == dir_before, "numpy not restored"
import scipy._lib.array_api_compat.numpy as xp
assert "testing" in dir(xp) and "f2py" in xp.__all__
assert xp.testing is numpy.testing and xp.f2py is numpy.f2py      # imported now, on first access
assert xp.ma is numpy.ma and xp.polynomial is numpy.polynomial and xp.random is numpy.random
assert xp.linalg is not None and xp.asarray is not None and xp.float64 is numpy.float64
try:
    xp.no_such_name
except AttributeError:
    pass
else:
    raise AssertionError("a missing name must raise AttributeError")
m = scipy.sparse.csc_matrix(numpy.eye(3))
assert m.nnz == 3
print("LOADED=" + ",".join(loaded))
"""


def test_scipy_sparse_without_numpys_tool_submodules_and_the_same_namespace():
    r = subprocess.run([sys.executable, "-c", _CODE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "LOADED=", r.stdout


_PLAN = """
import sys
from groundplanner.cli import main
try:
    main(["-q", "plan", "--mission", "wu2025-corridor", "--slots", "20", "--out", sys.argv[1]])
except SystemExit as e:
    code = e.code
print("LOADED=" + ",".join(m for m in ("numpy.f2py", "charset_normalizer") if m in sys.modules))
print("CODE=%s" % code)
"""


def test_plan_does_not_load_numpy_f2py(tmp_path):
    r = subprocess.run([sys.executable, "-c", _PLAN, str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=300)
    lines = r.stdout.strip().splitlines()
    assert lines[-1] == "CODE=0", r.stdout + r.stderr
    assert lines[-2] == "LOADED=", r.stdout
