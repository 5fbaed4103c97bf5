"""The mission's and route's files written ahead in a forked child while `plan` checks the mission
(issue 16, drawahead.FilesAhead): the same bytes as written in-process, a writer failing in the
child is redone by the parent, a writer that fails fails `plan` exactly as before and leaves
nothing, and no writing process outlives the command. Also `plan`'s garbage-collector policy
(commands/plan.py) is undone for an in-process caller."""

from __future__ import annotations

import dataclasses
import gc
import multiprocessing
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundplanner import drawahead
from groundplanner.cli import main
from groundplanner.errors import InputError
from groundplanner.pipeline import OUTPUT_FILES, plan_scenario, report_json, write_outputs
from groundplanner.scenario import load_mission

from .test_draw_ahead import _children, _gone, _wait_until

ROOT = Path(__file__).resolve().parents[2]
needs_fork = pytest.mark.skipif(not drawahead.available(), reason="no fork here: the files are written in-process")


def _recording_writers(monkeypatch, log: Path, fail_in=None):
    """Wrap route.kml's writer (formats.write_route_kml): it appends the writing process's pid to
    ``log`` (the forked child inherits the wrapper) and, in the process ``fail_in(in_parent)``
    picks, fails the way the value says: "raise" (a half-written file, then an InputError), "bug"
    (a RuntimeError), "crash" (the process exits)."""
    import groundplanner.formats as formats

    real, parent = formats.write_route_kml, os.getpid()

    def write_route_kml(path, *a, **k):
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
        how = fail_in(os.getpid() == parent) if fail_in else None
        if how == "raise":
            Path(path).write_text("<kml>half a file")
            raise InputError("the track cannot be written", where="route.kml")
        if how == "bug":
            raise RuntimeError("a bug in the kml writer")
        if how == "crash":
            os._exit(9)
        return real(path, *a, **k)

    monkeypatch.setattr(formats, "write_route_kml", write_route_kml)


def _pids(log: Path) -> list[int]:
    return [int(x) for x in log.read_text().split()] if log.exists() else []


def _no_child_left() -> None:
    assert multiprocessing.active_children() == []


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@needs_fork
def test_files_written_ahead_are_the_files_written_in_process(tmp_path, private_tmp, monkeypatch):
    log = tmp_path / "pids"
    _recording_writers(monkeypatch, log)
    res = plan_scenario(load_mission("li2022-urban"), draw_ahead=True)
    assert res.files is not None
    write_outputs(res, tmp_path / "ahead")
    assert _pids(log) and _pids(log)[0] != os.getpid(), "route.kml was not written by the child"
    text_ahead = res.report_text
    # the same plan written again in this process, the sequential way (no child any more)
    assert res.files is None and res.picture is None
    write_outputs(res, tmp_path / "here")
    assert _pids(log)[1:] == [os.getpid()]
    ahead, here = _files(tmp_path / "ahead"), _files(tmp_path / "here")
    assert sorted(ahead) == sorted(OUTPUT_FILES)
    for name in OUTPUT_FILES:
        assert ahead[name] == here[name], f"{name} differs from the one written in-process"
    assert text_ahead == res.report_text == report_json(res.report)
    assert ahead["report.json"] == (text_ahead + "\n").encode()
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


@needs_fork
@pytest.mark.parametrize("how", ["raise", "crash"])
def test_a_child_that_cannot_write_a_file_leaves_it_to_the_parent(tmp_path, private_tmp, monkeypatch, how):
    log = tmp_path / "pids"
    _recording_writers(monkeypatch, log, fail_in=lambda in_parent: None if in_parent else how)
    res = plan_scenario(load_mission("li2022-urban"), draw_ahead=True)
    write_outputs(res, tmp_path / "out")
    pids = _pids(log)
    assert len(pids) == 2 and pids[0] != os.getpid() and pids[1] == os.getpid()
    kml = (tmp_path / "out" / "route.kml").read_text()
    assert kml.startswith("<?xml") and kml.rstrip().endswith("</kml>")
    assert sorted(_files(tmp_path / "out")) == sorted(OUTPUT_FILES)
    # the child's other files are the ones this process writes of the same plan
    from groundplanner.formats import write_mission

    for name in ("mission.waypoints", "mission.plan"):
        write_mission(res.mission, tmp_path / name)
        assert (tmp_path / "out" / name).read_bytes() == (tmp_path / name).read_bytes()
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


@needs_fork
@pytest.mark.parametrize("how, exit_code, message", [
    ("raise", 2, "error: route.kml: the track cannot be written"),
    ("bug", 4, "internal error: RuntimeError: a bug in the kml writer."),
])
def test_a_failing_writer_fails_plan_as_written_in_process_and_writes_nothing(tmp_path, private_tmp, monkeypatch,
                                                                              how, exit_code, message):
    log = tmp_path / "pids"
    _recording_writers(monkeypatch, log, fail_in=lambda in_parent: how)
    runs = {}
    for mode in ("1", "0"):         # written ahead, then in-process as before
        monkeypatch.setenv(drawahead.ENV_SWITCH, mode)
        out = tmp_path / f"out-{mode}"
        out.mkdir()
        (out / "route.kml").write_text("the plan before")    # an earlier plan's file stays as it was
        r = CliRunner().invoke(main, ["plan", "--out", str(out)])
        runs[mode] = (r.exit_code, [ln for ln in r.output.splitlines() if ln.startswith(("error", "internal"))])
        assert [p.name for p in out.iterdir()] == ["route.kml"] and (out / "route.kml").read_text() == "the plan before"
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    assert runs["1"] == runs["0"]
    assert runs["1"][0] == exit_code and runs["1"][1][0].startswith(message), runs
    pids = _pids(log)
    assert len(pids) == 3 and pids[0] != os.getpid() and pids[1:] == [os.getpid()] * 2  # child, then parent
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


@needs_fork
def test_a_plan_changed_after_planning_is_written_from_what_it_holds(tmp_path, private_tmp):
    sc = load_mission("li2022-urban")
    res = plan_scenario(sc, draw_ahead=True)
    # a caller who edits the result before writing it: nothing of the child's is used
    res.report = dict(res.report, route=[dict(r, role="edited") for r in res.report["route"]])
    res.mission = dataclasses.replace(res.mission)      # an equal mission, another object
    write_outputs(res, tmp_path / "out")
    assert res.report_text == report_json(res.report) and '"role": "edited"' in res.report_text
    # the route rows of the report the child encoded them for, when only the mission changed
    res2 = plan_scenario(sc, draw_ahead=True)
    rows_before = res2.report["route"]
    write_outputs(res2, tmp_path / "out2")
    assert res2.report["route"] is rows_before and res2.report_text == report_json(res2.report)
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


def test_no_files_child_without_draw_ahead_or_in_a_failed_plan(tmp_path, private_tmp, monkeypatch):
    sc = load_mission("li2022-urban")
    res = plan_scenario(sc)                       # a batch worker plans so: never a child
    assert res.files is None and res.picture is None
    import groundplanner.playback as playback

    def broken(*a, **k):
        raise InputError("no check today", where="test")

    monkeypatch.setattr(playback, "check", broken)
    with pytest.raises(InputError, match="no check today"):
        plan_scenario(sc, draw_ahead=True)        # the files child was started: it is ended
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


def test_plan_leaves_the_garbage_collector_as_it_found_it(tmp_path):
    before = (gc.isenabled(), gc.get_threshold(), gc.get_freeze_count())
    r = CliRunner().invoke(main, ["plan", "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    assert (gc.isenabled(), gc.get_threshold(), gc.get_freeze_count()) == before
    r = CliRunner().invoke(main, ["plan", "--mission", "no-such-mission", "--out", str(tmp_path / "bad")])
    assert r.exit_code == 2
    assert (gc.isenabled(), gc.get_threshold(), gc.get_freeze_count()) == before


# `plan` whose files child is held in route.kml's writer (a sleep, in the child only), so the
# parent waits for it at the end: where a Ctrl-C or a kill finds it
_HELD_PLAN = """
import os, sys, time
import groundplanner.formats as formats
real, parent = formats.write_route_kml, os.getpid()
def held(*a, **k):
    if os.getpid() != parent:
        time.sleep(60)
    return real(*a, **k)
formats.write_route_kml = held
from groundplanner.cli import main
main(["plan", "--out", sys.argv[1]])
"""


# `plan` held in its check (a sleep, in the parent only): the files child has written every file
# and waits for the parent to be done
_HELD_CHECK = """
import os, sys, time
import groundplanner.playback as playback
real = playback.check
def held(*a, **k):
    time.sleep(60)
    return real(*a, **k)
playback.check = held
from groundplanner.cli import main
main(["plan", "--out", sys.argv[1]])
"""


@needs_fork
@pytest.mark.skipif(not Path("/proc/self/task").exists() or not sys.platform.startswith("linux"),
                    reason="needs /proc to find the children and PR_SET_PDEATHSIG")
@pytest.mark.parametrize("how", ["ctrl-c", "kill", "kill after the files"])
def test_ctrl_c_or_a_kill_while_plan_waits_for_the_files_child_leaves_no_child(tmp_path, how):
    systmp = tmp_path / "systmp"
    systmp.mkdir()
    env = {**os.environ, "TMPDIR": str(systmp),
           "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop(drawahead.ENV_SWITCH, None)
    script = _HELD_CHECK if how == "kill after the files" else _HELD_PLAN
    p = subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "out")], cwd=tmp_path, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # held at route.kml: route.geojson (the file before it) is in the child's temp folder; held
    # in the check: route.kml too (the child is done writing)
    last = "route.kml" if how == "kill after the files" else "route.geojson"
    try:
        _wait_until(lambda: any(systmp.glob(f"groundplanner-plan-files-*/{last}")) or p.poll() is not None,
                    180, f"the files child's {last}")
        assert p.poll() is None, p.communicate()
        kids = _children(p.pid)
        assert kids
        if how == "ctrl-c":
            os.killpg(p.pid, signal.SIGINT)          # the whole process group, children too
            stdout, stderr = p.communicate(timeout=60)
            assert p.returncode == 1 and "Aborted!" in stderr and "Traceback" not in stderr, (stdout, stderr)
            # nothing written: no output folder, no partial set beside it
            assert sorted(x.name for x in tmp_path.iterdir()) == ["systmp"]
        else:
            p.kill()
            p.communicate(timeout=60)
        _wait_until(lambda: all(_gone(k) for k in kids), 30, "the children to end with plan")
        _wait_until(lambda: list(systmp.iterdir()) == [], 30, "the children's temp folders to be removed")
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(30)
