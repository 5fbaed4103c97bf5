"""plan.png drawn ahead in a forked child (issue 16, groundplanner/drawahead.py): the same
picture as drawn in-process, a failing plot fails `plan` exactly as before and leaves nothing,
and no drawing process outlives the command (errors, Ctrl-C, a killed `plan`)."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundplanner import drawahead
from groundplanner.cli import main
from groundplanner.errors import InputError
from groundplanner.pipeline import OUTPUT_FILES, plan_scenario, write_outputs
from groundplanner.scenario import load_mission

ROOT = Path(__file__).resolve().parents[2]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"IEND\xaeB`\x82"

needs_fork = pytest.mark.skipif(not drawahead.available(), reason="no fork here: plan.png is drawn in-process")
needs_proc = pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc to find the child")


def _children(pid: int) -> list[int]:
    kids: list[int] = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            kids += [int(c) for c in (task / "children").read_text().split()]
    except OSError:
        pass
    return kids


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except OSError:
        return True


def _wait_until(cond, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"waited {timeout_s:g} s for {what}")
        time.sleep(0.005)


_BEFORE: set[int] = set()


@pytest.fixture(autouse=True)
def _children_before():
    """The processes this test process had before the test (in a full run other tests' helpers
    — a browser, a link peer — may live on in the same worker): only new ones count as left."""
    _BEFORE.clear()
    _BEFORE.update(k for k in _children(os.getpid()) if not _gone(k))
    yield


def _no_child_left() -> None:
    assert multiprocessing.active_children() == []
    assert [k for k in _children(os.getpid()) if not _gone(k) and k not in _BEFORE] == []


def _recording_plot(monkeypatch, log: Path, fail_in=None):
    """Wrap the zones planner's plot: it appends the drawing process's pid to ``log`` (the
    forked child inherits the wrapper) and, in the process ``fail_in(parent_pid)`` picks, fails
    the way the value says."""
    import groundplanner.planners.zones as zones

    real, parent = zones.plot, os.getpid()

    def plot(scenario, route, path):
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
        how = fail_in(os.getpid() == parent) if fail_in else None
        if how == "raise":
            Path(path).write_bytes(PNG_SIGNATURE + b"half a picture")    # a half-written file, then the error
            raise InputError("the picture cannot be drawn", where="plan.png")
        if how == "bug":
            raise RuntimeError("a bug in the drawing")
        if how == "crash":
            os._exit(9)
        return real(scenario, route, path)

    monkeypatch.setattr(zones, "plot", plot)


def _pids(log: Path) -> list[int]:
    return [int(x) for x in log.read_text().split()] if log.exists() else []


@needs_fork
def test_plan_png_drawn_ahead_is_the_picture_drawn_in_process_and_complete(tmp_path, private_tmp, monkeypatch):
    log = tmp_path / "pids"
    _recording_plot(monkeypatch, log)
    sc = load_mission("li2022-urban")
    res = plan_scenario(sc, draw_ahead=True)
    assert res.picture is not None
    write_outputs(res, tmp_path / "ahead")
    ahead = _pids(log)
    assert len(ahead) == 1 and ahead[0] != os.getpid(), "plan.png was not drawn by the child"
    write_outputs(plan_scenario(sc), tmp_path / "here")
    assert _pids(log)[1:] == [os.getpid()]
    png = (tmp_path / "ahead" / "plan.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE) and png.endswith(PNG_END)
    assert png == (tmp_path / "here" / "plan.png").read_bytes()
    assert sorted(p.name for p in (tmp_path / "ahead").iterdir()) == sorted(OUTPUT_FILES)
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


@needs_fork
@pytest.mark.parametrize("how, exit_code, message", [
    ("raise", 2, "error: plan.png: the picture cannot be drawn"),
    ("bug", 4, "internal error: RuntimeError: a bug in the drawing."),
])
def test_a_failing_plot_fails_plan_as_drawn_in_process_and_writes_nothing(tmp_path, private_tmp, monkeypatch,
                                                                          how, exit_code, message):
    log = tmp_path / "pids"
    _recording_plot(monkeypatch, log, fail_in=lambda in_parent: how)
    runs = {}
    for mode in ("1", "0"):         # drawn ahead, then in-process as before
        monkeypatch.setenv(drawahead.ENV_SWITCH, mode)
        out = tmp_path / f"out-{mode}"
        r = CliRunner().invoke(main, ["plan", "--out", str(out)])
        runs[mode] = (r.exit_code, [ln for ln in r.output.splitlines() if ln.startswith(("error", "internal"))])
        assert not out.exists() and sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    assert runs["1"] == runs["0"]
    assert runs["1"][0] == exit_code and runs["1"][1][0].startswith(message), runs
    pids = _pids(log)
    assert len(pids) == 3 and pids[0] != os.getpid() and pids[1:] == [os.getpid()] * 2  # child, then parent
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


@needs_fork
@pytest.mark.parametrize("how", ["raise", "crash"])
def test_a_child_that_cannot_draw_leaves_it_to_the_parent(tmp_path, private_tmp, monkeypatch, how):
    log = tmp_path / "pids"
    _recording_plot(monkeypatch, log, fail_in=lambda in_parent: None if in_parent else how)
    sc = load_mission("li2022-urban")
    res = plan_scenario(sc, draw_ahead=True)
    write_outputs(res, tmp_path / "out")
    pids = _pids(log)
    assert len(pids) == 2 and pids[0] != os.getpid() and pids[1] == os.getpid()
    png = (tmp_path / "out" / "plan.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE) and png.endswith(PNG_END)
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


@needs_fork
def test_no_pictures_or_a_failed_plan_ends_the_child(tmp_path, private_tmp, monkeypatch):
    sc = load_mission("li2022-urban")
    res = plan_scenario(sc, draw_ahead=True)
    paths = write_outputs(res, tmp_path / "out", plots=False)
    assert "plan.png" not in [p.name for p in paths] and not (tmp_path / "out" / "plan.png").exists()
    _no_child_left()
    # the mission cannot be built after the route was handed over: the child is ended, no file
    import groundplanner.mission as mission

    def broken(*a, **k):
        raise InputError("no mission today", where="test")

    monkeypatch.setattr(mission, "build_mission", broken)
    with pytest.raises(InputError, match="no mission today"):
        plan_scenario(sc, draw_ahead=True)
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


def _in_daemon(q) -> None:
    q.put(drawahead.available())


@needs_fork
def test_sequential_in_a_pools_worker_and_when_switched_off(monkeypatch):
    ctx = multiprocessing.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_in_daemon, args=(q,), daemon=True)
    p.start()
    try:
        assert q.get(timeout=120) is False        # a batch worker already uses the other core
    finally:
        p.join(30)
    monkeypatch.setenv(drawahead.ENV_SWITCH, "0")
    assert not drawahead.available()
    assert drawahead.PictureAhead.start("zones", None) is None


def _plan_started(tmp_path: Path):
    """`plan` into tmp_path/out in a child process with its own system temp folder, returned
    (process, temp folder, the drawing child's pid) once the drawing child exists."""
    systmp = tmp_path / "systmp"
    systmp.mkdir()
    env = {**os.environ, "TMPDIR": str(systmp),
           "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop(drawahead.ENV_SWITCH, None)
    p = subprocess.Popen([sys.executable, "-m", "groundplanner", "plan", "--out", str(tmp_path / "out")],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True,     # its own process group, as a terminal's job
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_until(lambda: _children(p.pid) or p.poll() is not None, 120, "the drawing child")
        kids = _children(p.pid)
        assert kids, f"plan ended without a drawing child: {p.communicate()}"
    except BaseException:
        p.kill()
        p.wait(30)
        raise
    return p, systmp, kids[0]


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="needs POSIX signal masks")
def test_a_ctrl_c_another_thread_takes_waits_until_the_child_is_registered():
    # while a child is forked SIGINT is held back; the kernel hands a process-wide SIGINT to any
    # thread that does not block it (here a waiting thread, in `plan` a progress timer), and
    # Python then raises KeyboardInterrupt in the main thread at once: inside multiprocessing's
    # start, a child nobody ends (seen in CI under load). Held back, it is raised after the window
    import threading

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    done = threading.Event()
    other = threading.Thread(target=done.wait, args=(10.0,), daemon=True)
    other.start()
    raised_in_window = False
    try:
        state = drawahead._block_sigint()
        try:
            os.kill(os.getpid(), signal.SIGINT)
            end = time.monotonic() + 0.2
            while time.monotonic() < end:
                pass
        except KeyboardInterrupt:
            raised_in_window = True
        with pytest.raises(KeyboardInterrupt):
            drawahead._restore_sigmask(state)
            for _ in range(100_000):
                pass
    finally:
        signal.signal(signal.SIGINT, old)
        done.set()
        other.join(10.0)
    assert not raised_in_window


@needs_fork
@needs_proc
def test_ctrl_c_ends_the_drawing_child_and_writes_nothing(tmp_path):
    p, systmp, child = _plan_started(tmp_path)
    try:
        # stopped, the child cannot finish: the Ctrl-C lands before the output set is swapped in
        os.kill(child, signal.SIGSTOP)
        os.killpg(p.pid, signal.SIGINT)          # Ctrl-C: the whole process group, child too
        stdout, stderr = p.communicate(timeout=60)
        ended_by_plan = _gone(child)             # before it is continued below
    finally:
        try:
            os.kill(child, signal.SIGCONT)
        except OSError:
            pass
        if p.poll() is None:
            p.kill()
            p.wait(30)
    assert p.returncode == 1 and "Aborted!" in stderr and "Traceback" not in stderr, (stdout, stderr)
    assert ended_by_plan, "plan exited and left its drawing child behind"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["systmp"]      # no out, no partial folder
    assert list(systmp.iterdir()) == []


@needs_fork
@needs_proc
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_plan_leaves_no_drawing_child(tmp_path):
    p, systmp, child = _plan_started(tmp_path)
    p.kill()
    p.communicate(timeout=60)
    _wait_until(lambda: _gone(child), 30, "the drawing child to end with its parent")
    _wait_until(lambda: list(systmp.iterdir()) == [], 30, "the drawing child's temp folder to be removed")


@needs_fork
def test_no_temp_folder_or_a_route_that_cannot_be_handed_over_draws_in_process(tmp_path, private_tmp, monkeypatch):
    import groundplanner.planners.zones as zones

    sc = load_mission("li2022-urban")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "no-such-folder"))
    res = plan_scenario(sc, draw_ahead=True)
    assert res.picture is None
    write_outputs(res, tmp_path / "a")
    monkeypatch.setattr(tempfile, "tempdir", str(private_tmp))
    real = zones.plan

    def plan(scenario, **options):
        route = real(scenario, **options)
        route.extras["_callback"] = lambda: None      # a route that does not pickle
        return route

    monkeypatch.setattr(zones, "plan", plan)
    res = plan_scenario(sc, draw_ahead=True)
    write_outputs(res, tmp_path / "b")
    for out in ("a", "b"):
        png = (tmp_path / out / "plan.png").read_bytes()
        assert png.startswith(PNG_SIGNATURE) and png.endswith(PNG_END)
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


@needs_fork
def test_terrain_png_is_drawn_by_the_same_child_and_is_the_in_process_picture(tmp_path, private_tmp, monkeypatch):
    import groundplanner.formats.terrain_png as terrain_png

    log = tmp_path / "pids"
    _recording_plot(monkeypatch, log)
    real = terrain_png.write_terrain_png

    def write_terrain_png(path, *a, **k):
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
        return real(path, *a, **k)

    monkeypatch.setattr(terrain_png, "write_terrain_png", write_terrain_png)
    sc = load_mission("terrain-sloped-city")
    write_outputs(plan_scenario(sc, draw_ahead=True), tmp_path / "ahead")
    ahead = _pids(log)
    assert len(ahead) == 2 and len(set(ahead)) == 1 and ahead[0] != os.getpid()   # plan.png, terrain.png
    write_outputs(plan_scenario(sc), tmp_path / "here")
    assert _pids(log)[2:] == [os.getpid()] * 2
    for name in ("plan.png", "terrain.png"):
        png = (tmp_path / "ahead" / name).read_bytes()
        assert png.startswith(PNG_SIGNATURE) and png.endswith(PNG_END)
        assert png == (tmp_path / "here" / name).read_bytes(), name
    assert list(private_tmp.iterdir()) == []
    _no_child_left()


def test_the_childs_warm_up_leaves_the_picture_the_same_bytes(tmp_path):
    # the drawing child renders a throwaway figure while the parent plans (_warm_up_drawing):
    # plan.png drawn after it is the picture a fresh process draws without it, byte for byte
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    code = """
import sys
from pathlib import Path
from groundplanner.scenario import load_mission
from groundplanner.planners import get_planner
import matplotlib
matplotlib.use("Agg")
if sys.argv[1] == "warm":
    from groundplanner.drawahead import _warm_up_drawing
    _warm_up_drawing()
sc = load_mission("li2022-urban")
mod = get_planner("zones")
mod.plot(sc, mod.plan(sc), Path(sys.argv[2]))
"""
    env = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for mode in ("cold", "warm"):
        r = subprocess.run([sys.executable, "-c", code, mode, str(tmp_path / f"{mode}.png")], env=env,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "warm.png").read_bytes() == (tmp_path / "cold.png").read_bytes()


def test_one_draw_per_picture_in_the_child_and_the_same_bytes(tmp_path):
    # the drawing child drops the placeholder layout engine tight_layout leaves
    # (drawahead._without_layout_predraw), so savefig draws the figure once, not twice: the
    # corridor's plan.png and terrain.png of the sloped city are the bytes drawn without it
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    code = """
import sys
from pathlib import Path
import matplotlib
matplotlib.use("Agg")
import matplotlib.figure
from groundplanner.scenario import load_mission
from groundplanner.planners import get_planner
from groundplanner.formats.terrain_png import write_terrain_png
draws = []
real_draw = matplotlib.figure.Figure.draw
def draw(self, renderer):
    draws.append(1)
    return real_draw(self, renderer)
matplotlib.figure.Figure.draw = draw
if sys.argv[1] == "once":
    from groundplanner.drawahead import _without_layout_predraw
    _without_layout_predraw()
    _without_layout_predraw()           # (idempotent)
sc = load_mission("wu2025-corridor")
mod = get_planner("corridor")
mod.plot(sc, mod.plan(sc, slots=20), Path(sys.argv[2]) / "plan.png")
print("DRAWS=%d" % len(draws))
sc = load_mission("terrain-sloped-city")
write_terrain_png(Path(sys.argv[2]) / "terrain.png", sc, route=get_planner("zones").plan(sc))
"""
    env = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    draws = {}
    for mode in ("twice", "once"):
        (tmp_path / mode).mkdir()
        r = subprocess.run([sys.executable, "-c", code, mode, str(tmp_path / mode)], env=env,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        draws[mode] = int(r.stdout.split("DRAWS=")[1].split()[0])
    assert draws == {"twice": 2, "once": 1}
    for name in ("plan.png", "terrain.png"):
        assert (tmp_path / "once" / name).read_bytes() == (tmp_path / "twice" / name).read_bytes(), name
