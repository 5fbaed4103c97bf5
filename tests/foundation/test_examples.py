"""Every script in examples/ runs with the installed API (they are the API's documentation)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, tmp_path):
    args = [sys.executable, str(script)]
    if script.name in ("plan_default.py", "custom_order.py"):
        args.append(str(tmp_path / "work"))
    elif script.name == "make_terrain_sloped_city.py":
        args.append(str(tmp_path / "dem.tif"))
    elif script.name == "make_orders.py":
        args += ["--out", str(tmp_path / "orders.csv"), "--count", "20"]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip()
