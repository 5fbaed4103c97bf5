"""Output folders are one set (issue 14): a folder never mixes two plans, a kill leaves at most a
named temp folder that the next run cleans, modes follow the umask, --out is checked first."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from groundplanner import atomic
from groundplanner.cli import main
from groundplanner.formats import read_mission
from groundplanner.pipeline import OUTPUT_FILES


def test_a_file_in_the_way_of_out_is_refused_before_planning(tmp_path):
    (tmp_path / "file").write_text("x")
    res = CliRunner().invoke(main, ["plan", "--out", str(tmp_path / "file" / "sub")])
    assert res.exit_code == 2, res.output
    assert "is a file" in res.output and len(res.output.strip().splitlines()) == 1
    # checked first: with a missing order as well, the error is about --out (nothing was loaded)
    res = CliRunner().invoke(main, ["plan", "--order", str(tmp_path / "none.toml"), "--out", str(tmp_path / "file" / "x")])
    assert res.exit_code == 2 and "--out" in res.output and "none.toml" not in res.output
    res = CliRunner().invoke(main, ["plan", "--out", str(tmp_path / "file")])
    assert res.exit_code == 2 and "is a file" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_folder_swap_keeps_a_users_files_and_drops_the_old_plans(tmp_path):
    out = tmp_path / "out"
    with atomic.folder(out, owned=("a.txt", "b.txt")) as d:
        (d / "a.txt").write_text("plan 1")
        (d / "b.txt").write_text("plan 1")
    (out / "notes.md").write_text("mine")
    with atomic.folder(out, owned=("a.txt", "b.txt")) as d:
        (d / "a.txt").write_text("plan 2")            # plan 2 writes no b.txt
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "notes.md"]
    assert (out / "a.txt").read_text() == "plan 2"
    with pytest.raises(RuntimeError):
        with atomic.folder(out, owned=("a.txt",)) as d:
            (d / "a.txt").write_text("plan 3")
            raise RuntimeError("planning failed half way")
    assert (out / "a.txt").read_text() == "plan 2"   # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_outputs_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic.write_text(tmp_path / "f.txt", "x")
        with atomic.folder(tmp_path / "d") as d:
            atomic.write_text(d / "g.txt", "y")
    finally:
        os.umask(old)
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755
    assert (tmp_path / "d" / "g.txt").stat().st_mode & 0o777 == 0o644


def _consistent(out) -> bool:
    """report.json and the mission files of one folder are of one plan."""
    rep = json.loads((out / "report.json").read_text())
    items = read_mission(out / "report.json").items
    return read_mission(out / "mission.waypoints").items == items == read_mission(out / "mission.plan").items \
        and rep.get("verdict") in ("GO", "NO-GO")


def test_kill_9_during_plan_never_leaves_a_mixed_folder(tmp_path):
    out = tmp_path / "out"
    base = [sys.executable, "-m", "groundplanner", "plan", "--out", str(out)]
    r = subprocess.run(base, capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 1), r.stderr
    first = (out / "report.json").read_bytes()
    # a second plan of another mission into the same folder, killed at several moments
    for delay in (1.0, 2.5):
        p = subprocess.Popen(base[:-2] + ["--mission", "li2022-urban-highland", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        p.wait(30)
        assert _consistent(out)
        assert sorted(x.name for x in out.iterdir()) == sorted(OUTPUT_FILES)
    r = subprocess.run(base, capture_output=True, text=True, timeout=300)    # the next run cleans up
    assert r.returncode in (0, 1)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out"]
    assert _consistent(out) and (out / "report.json").read_bytes() != b"" and first


def test_a_folder_in_the_way_of_one_output_does_not_leave_a_mix(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "groundplanner", "plan", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 1), r.stderr
    (out / "plan.png").unlink()
    (out / "plan.png").mkdir()                 # something in the way of one output
    (out / "plan.png" / "x").write_text("x")
    res = CliRunner().invoke(main, ["plan", "--mission", "li2022-urban-highland", "--out", str(out)])
    assert res.exit_code in (0, 1), res.output
    assert _consistent(out) and (out / "plan.png").is_file()
    assert json.loads((out / "report.json").read_text())["scenario"]["name"] == "li2022-urban-highland"
