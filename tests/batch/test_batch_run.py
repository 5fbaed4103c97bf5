"""A batch of 19 orders through the real pipeline: process pool and a Dask LocalCluster on
127.0.0.1 give the same summary rows, bad orders are reported, good ones are GO, resume skips
finished orders, the CLI's exit codes; Ctrl-C and a killed worker leave complete folders or none."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path
from types import SimpleNamespace

import pytest
from click.testing import CliRunner

from groundplanner.batch import BatchOptions, dask_client, read_orders, run_batch
from groundplanner.batch.output import ROW_FILE
from groundplanner.cli import main
from groundplanner.pipeline import OUTPUT_FILES, PICTURE_FILES
from groundplanner.scenario import load_mission

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = ROOT / "missions" / "li2022-urban" / "orders.csv"
# The paper's 0 m clearance puts routes on the circles themselves; 5 m keeps the flown (corner-cut)
# path clear of them, as an operator would.
OPTIONS = BatchOptions(clearance_m=5.0)
N_GOOD = 15
BAD = {
    "bad-payload": "payload_kg: expected a number, got 'heavy'",
    "bad-inside": "is inside building 1",
    "bad-vehicle": "unknown vehicle 'hoverbike'",
}
NOGO = "nogo-battery"  # a 1 Wh battery: planned, checked, NO-GO on energy
GO_FILES = tuple(f for f in OUTPUT_FILES if f not in PICTURE_FILES)  # a GO order's folder (--plots nogo)


def bundled_rows(n: int) -> list[dict]:
    lines = [ln for ln in BUNDLED.read_text().splitlines() if not ln.startswith("#")]
    return list(csv.DictReader(lines))[:n]


def write_rows(path: Path, rows: list[dict]) -> Path:
    """rows as a plain CSV order table (header from the first row)."""
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path


def write_table(path: Path, good: list[dict]) -> Path:
    cols = list(good[0])
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, cols)
        w.writeheader()
        for i, r in enumerate(good):
            w.writerow(r)
            if i == 3:
                w.writerow({**r, "id": "bad-payload", "payload_kg": "heavy"})
            if i == 7:
                w.writerow({**r, "id": "bad-inside", "dropoff_x_m": "286", "dropoff_y_m": "528"})
                w.writerow({**r, "id": NOGO, "battery_wh": "1"})
            if i == 11:
                w.writerow({**r, "id": "bad-vehicle", "vehicle": "hoverbike"})
    return path


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return write_table(tmp_path_factory.mktemp("orders") / "orders.csv", bundled_rows(N_GOOD))


@pytest.fixture(scope="module")
def orders(table):
    return read_orders([table], load_mission("li2022-urban"))


def comparable(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.fixture(scope="module")
def pool_run(orders, tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    PROGRESS.clear()
    return out, run_batch(orders, out, OPTIONS, engine="pool", workers=2, progress=PROGRESS.append)


PROGRESS: list = []  # the progress callbacks of pool_run


def cli(*args):
    return CliRunner().invoke(main, ["batch", *map(str, args)], catch_exceptions=False)


def check_outputs(out: Path, res, orders):
    assert len(res.rows) == len(orders.jobs) == N_GOOD + len(BAD) + 1
    assert [r["id"] for r in res.rows] == [j.id for j in orders.jobs]  # input order
    by = {r["id"]: r for r in res.rows}
    for oid, fragment in BAD.items():
        assert by[oid]["status"] == "bad-input" and fragment in by[oid]["reason"], by[oid]
        assert by[oid]["reason"].startswith("bad input: ") and not (out / oid).exists()
    nogo = by[NOGO]
    assert nogo["status"] == "NO-GO" and nogo["verdict"] == "NO-GO" and nogo["reason"], nogo
    # NO-GO still writes the files, as plan does, and (default --plots nogo) the pictures
    assert sorted(p.name for p in (out / NOGO).iterdir()) == sorted([*OUTPUT_FILES, ROW_FILE])
    good = [r for r in res.rows if r["id"] not in BAD and r["id"] != NOGO]
    assert len(good) == N_GOOD
    for r in good:
        assert r["status"] == "GO" and r["verdict"] == "GO" and r["reason"] == "", r
        assert r["planner"] == "zones" and r["vehicle"] == "li2022-evtol"
        assert r["length_m"] > 400 and r["energy_j"] > 0 and 0 < r["soc_end"] < 1 and r["duration_s"] > 0
        folder = out / r["id"]
        assert sorted(p.name for p in folder.iterdir()) == sorted([*GO_FILES, ROW_FILE])  # no pictures
        rep = json.loads((folder / "report.json").read_text())
        assert rep["verdict"] == "GO" and rep["scenario"]["order"]["id"] == r["id"]
        assert rep["scenario"]["order"]["clearance_h_m"] == 5.0
    assert res.exit_code == 2  # bad input present
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    summary = json.loads((out / "summary.json").read_text())
    assert [r["id"] for r in summary["orders"]] == [r["id"] for r in res.rows]
    assert summary["exit_code"] == 2 and summary["counts"]["GO"] == N_GOOD
    with (out / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == [r["status"] for r in res.rows]


def test_pool_batch(pool_run, orders):
    out, res = pool_run
    check_outputs(out, res, orders)
    # the NO-GO and the pad-inside-a-building orders also run: the scenario check is on the worker
    assert res.info["engine"] == "pool" and res.counts["planned_now"] == N_GOOD + 2
    # one order per task on the local pool: the progress line moves, naming each order, as it ends
    assert res.info["chunks"] == N_GOOD + 2
    first, *per_order = PROGRESS
    unread = [j.id for j in orders.jobs if j.order is None]  # bad rows: done before any order runs
    assert first.done == len(unread) == len(BAD) - 1 and first.last_id == ""
    assert [p.done for p in per_order] == list(range(len(unread) + 1, len(res.rows) + 1))
    by = {r["id"]: r["status"] for r in res.rows}
    assert sorted(p.last_id for p in per_order) == sorted(i for i in by if i not in unread)
    assert all(p.last_status == by[p.last_id] for p in per_order)


def test_dask_cluster_gives_the_same_rows(pool_run, orders, table, tmp_path):
    """A LocalCluster on 127.0.0.1 driven through the CLI's --scheduler: the same rows as the pool."""
    with dask_client(local_workers=2, memory_limit="1GiB") as client:
        workers = client.scheduler_info()["workers"]
        assert len(workers) == 2 and all(addr.startswith("tcp://127.0.0.1:") for addr in workers)
        r = cli(table, "--out", tmp_path, "--clearance", "5", "--scheduler", client.scheduler.address,
                "--no-progress")
    assert r.exit_code == 2, r.output
    assert "on 2 dask workers" in r.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["engine"] == "dask"
    check_outputs(tmp_path, SimpleNamespace(rows=summary["orders"], exit_code=summary["exit_code"]), orders)
    assert comparable(summary["orders"]) == comparable(pool_run[1].rows)
    # same mission files, byte for byte
    for row in summary["orders"]:
        if row["status"] == "GO":
            for name in ("mission.waypoints", "mission.plan"):
                assert (tmp_path / row["id"] / name).read_bytes() == (pool_run[0] / row["id"] / name).read_bytes()


def test_resume_skips_finished_orders_and_replans_changed_ones(pool_run, orders, table, tmp_path):
    src, first = pool_run
    out = tmp_path / "out"
    shutil.copytree(src, out)
    ids = [r["id"] for r in first.rows if r["status"] == "GO"]
    gone, changed = ids[0], ids[1]
    shutil.rmtree(out / gone)                       # as if interrupted before it was written
    (out / f".{ids[2]}.partial-abc").mkdir()        # a leftover of an interrupted run
    (out / f".{ids[2]}.partial-abc" / "mission.plan").write_text("half")
    stamp = (out / ids[3] / "report.json").stat().st_mtime_ns
    lines = table.read_text().splitlines()
    broken = ids[-1]                                # its row turns bad: its old folder must go
    for oid, payload in ((changed, "1.4"), (broken, "lots")):
        k = next(i for i, ln in enumerate(lines) if ln.startswith(f"{oid},"))
        cells = lines[k].split(",")
        cells[lines[0].split(",").index("payload_kg")] = payload
        lines[k] = ",".join(cells)
    t2 = tmp_path / "orders.csv"
    t2.write_text("\n".join(lines) + "\n")
    again = run_batch(read_orders([t2], load_mission("li2022-urban")), out, OPTIONS, engine="pool", workers=2)
    by = {r["id"]: r for r in again.rows}
    assert not by[gone]["resumed"] and not by[changed]["resumed"]
    # re-run: the deleted and the changed order, and the pad-inside-a-building row (checked on a worker)
    assert again.counts["planned_now"] == 3 and again.counts["resumed"] == N_GOOD + 1 - 3
    assert all(by[i]["resumed"] for i in ids[2:-1])
    assert by[broken]["status"] == "bad-input" and "payload_kg" in by[broken]["reason"]
    assert not (out / broken).exists()
    assert by[changed]["status"] == "GO" and by[changed]["energy_j"] > {r["id"]: r for r in first.rows}[changed]["energy_j"]
    assert (out / ids[3] / "report.json").stat().st_mtime_ns == stamp  # untouched
    assert (out / gone / "report.json").is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    keep = {"id", "status", "planner", "vehicle", "flight_height_m", "length_m", "duration_s", "energy_j",
            "soc_end", "verdict", "reason"}
    old = {r["id"]: r for r in first.rows}
    for i in ids[2:-1]:
        assert {k: by[i][k] for k in keep} == {k: old[i][k] for k in keep}


def test_cli_exit_codes(tmp_path):
    good = bundled_rows(2)
    cols = list(good[0])
    t_go = write_rows(tmp_path / "go.csv", good)
    r = cli(t_go, "--out", tmp_path / "go", "--clearance", "5", "--workers", "1", "--no-progress", "--plots", "all")
    assert r.exit_code == 0, r.output
    assert "2 orders: 2 GO" in r.output
    for row in good:  # --plots all: GO orders get the pictures too
        assert sorted(p.name for p in (tmp_path / "go" / row["id"]).iterdir()) == sorted([*OUTPUT_FILES, ROW_FILE])
    t_nogo = tmp_path / "nogo.csv"
    t_nogo.write_text(t_go.read_text() + f"{NOGO},{','.join(good[0][c] for c in cols[1:-1])},1\n")
    r = cli(t_nogo, "--out", tmp_path / "go", "--clearance", "5", "--workers", "2", "--no-progress",
            "--plots", "all")
    assert r.exit_code == 1, r.output
    assert "2 resumed, 1 planned" in r.output and f"{NOGO}: NO-GO" in r.output
    bad = tmp_path / "bad.csv"
    bad.write_text(t_nogo.read_text() + "x y,1,1,1,1,0,0,0,,,\n")
    r = cli(bad, "--out", tmp_path / "go", "--clearance", "5", "--no-progress", "--plots", "all")
    assert r.exit_code == 2, r.output
    assert "row-5: bad-input: bad input:" in r.output
    # a table that cannot be read: one-line error, exit 2, nothing planned
    r = cli(tmp_path / "none.csv", "--out", tmp_path / "x")
    assert r.exit_code == 2 and "no such file" in r.output and not (tmp_path / "x").exists()
    r = cli(t_go, "--out", tmp_path / "x", "--dask", "local", "--scheduler", "tcp://127.0.0.1:1")
    assert r.exit_code == 2 and "not both" in r.output


def _batch_started(tmp_path: Path, rows: list[dict], *extra: str):
    """``groundplanner batch`` on ``rows`` in a child process, returned (process, command, env,
    out dir) once its first order's folder has a row file (or after 120 s)."""
    t = write_rows(tmp_path / "orders.csv", rows)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "groundplanner", "batch", str(t), "--out", str(out), "--clearance", "5",
           "--workers", "2", "--chunk-size", "1", *extra]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    # a shell starts background jobs with SIGINT ignored, and Python then keeps it ignored: the
    # batch must see Ctrl-C however the test run itself was started
    p = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and p.poll() is None:
            # a finished order: its folder renamed into place (not the .<id>.partial-* being written)
            if out.is_dir() and any((d / ROW_FILE).is_file() for d in out.iterdir()
                                    if d.is_dir() and not d.name.startswith(".")):
                break
            time.sleep(0.05)
    except BaseException:
        p.kill()
        p.wait(10)
        raise
    return p, cmd, env, out


def _wait_until(cond, timeout_s: float, what: str) -> None:
    """Poll cond() until true; fail naming what was awaited after timeout_s (never a fixed sleep)."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"waited {timeout_s:g} s for {what}")
        time.sleep(0.02)


def _pending_signals(pid: int) -> int:
    """The process-wide pending signal mask of pid (/proc/<pid>/status ShdPnd), 0 once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("ShdPnd:"):
                return int(line.split()[1], 16)
    except OSError:
        pass
    return 0


def _gone(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) in ("Z", "X")
    except OSError:
        return True


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc to hold the pool's workers")
def test_ctrl_c_stops_cleanly_and_the_rerun_resumes(tmp_path):
    # Deterministic under any load: once the first order is written, the pool's workers are
    # stopped (SIGSTOP), so the orders left cannot finish whatever the scheduler does; Ctrl-C goes
    # to the coordinator, which terminates its workers; they are continued only once that SIGTERM
    # is pending on each, so they die without running another order.
    n = 10
    p, cmd, env, out = _batch_started(tmp_path, bundled_rows(n))
    workers: list[int] = []
    try:
        workers = _children(p.pid)
        assert p.poll() is None and workers, "batch finished before it could be interrupted"
        for w in workers:
            os.kill(w, signal.SIGSTOP)
        written = [d for d in out.iterdir() if d.is_dir() and not d.name.startswith(".")]
        assert len(written) < n, "every order was written before the workers were stopped"
        p.send_signal(signal.SIGINT)
        term = 1 << (signal.SIGTERM - 1)
        _wait_until(lambda: all(_gone(w) or _pending_signals(w) & term for w in workers), 60,
                    "the coordinator to terminate its stopped workers")
        for w in workers:
            if not _gone(w):
                os.kill(w, signal.SIGCONT)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        for w in workers:  # never leave a stopped process behind a failed assertion
            try:
                os.kill(w, signal.SIGCONT)
            except OSError:
                pass
        if p.poll() is None:
            p.kill()
            p.wait(10)
    assert p.returncode == 130, (stdout, stderr)
    assert "interrupted" in stderr and "Traceback" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["exit_code"] == 130
    statuses = [r["status"] for r in summary["orders"]]
    assert "not-run" in statuses and "GO" in statuses
    folders = [d for d in out.iterdir() if d.is_dir()]
    assert folders and not [d for d in folders if d.name.startswith(".")]
    for d in folders:  # complete or absent, never half-written
        assert sorted(x.name for x in d.iterdir()) == sorted([*GO_FILES, ROW_FILE])
    done = len(folders)
    assert done == statuses.count("GO") < n
    r = subprocess.run(cmd + ["--no-progress"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{done} resumed, {n - done} planned" in r.stdout


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the pool's workers")
def test_a_killed_pool_worker_costs_only_its_order_the_pool_restarts(tmp_path):
    rows = bundled_rows(8)
    p, _, _, out = _batch_started(tmp_path, rows, "--no-progress")
    workers: list[int] = []
    try:
        workers = _children(p.pid)
        assert p.poll() is None and workers, "batch finished before a worker could be killed"
        for w in workers:  # hold the pool still (whatever the load) while we look and kill
            os.kill(w, signal.SIGSTOP)
        written = [d for d in out.iterdir() if d.is_dir() and not d.name.startswith(".")]
        assert len(written) < len(rows), "every order was written before a worker could be killed"
        os.kill(workers[0], signal.SIGKILL)  # as the kernel's OOM killer would
        for w in workers[1:]:
            os.kill(w, signal.SIGCONT)
        stdout, stderr = p.communicate(timeout=120)
    finally:
        for w in workers:
            try:
                os.kill(w, signal.SIGCONT)
            except OSError:
                pass
        if p.poll() is None:
            p.kill()
            p.wait(10)
    assert p.returncode == 0, (stdout, stderr)
    assert "restarting the pool" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert [r["status"] for r in summary["orders"]] == ["GO"] * 8
    assert sorted(d.name for d in out.iterdir() if d.is_dir()) == sorted(r["id"] for r in rows)


def test_orders_still_unfinished_after_the_last_restart_are_reported_lost(orders):
    from groundplanner.batch import chunk_jobs
    from groundplanner.batch.engines import run_pool

    good = [j for j in orders.jobs if j.order is not None][:4]
    before = set(_children(os.getpid()))
    gen = run_pool(orders.scenes, chunk_jobs(good, 1, 1), OPTIONS, workers=1, max_restarts=0)
    with closing(gen):
        first = next(gen)
        assert [oc.row["status"] for oc in first] == ["GO"]
        (worker,) = set(_children(os.getpid())) - before
        os.kill(worker, signal.SIGKILL)
        rest = [oc for outs in gen for oc in outs]
    assert len(rest) == 3
    # the order in flight (if any) and the rest: lost, with the reason; never silently dropped
    lost = [oc for oc in rest if oc.row["status"] == "error"]
    assert lost and all("worker lost: BrokenProcessPool" in oc.row["reason"] and oc.files is None for oc in lost)
    assert {oc.id for oc in rest} == {j.id for j in good[1:]}


def test_a_ctrl_c_right_after_an_order_folder_lands_keeps_that_order_done(tmp_path, monkeypatch):
    # the interrupt can land between the folder's rename into place and the coordinator keeping
    # its row (seen under load): the summary must then count the order as done, as its complete
    # folder says, not "not-run" beside it
    import groundplanner.batch.runner as runner

    real = runner.write_order_folder
    landed = []

    def write_then_ctrl_c(out_dir, oid, files, row, fingerprint):
        real(out_dir, oid, files, row, fingerprint)
        landed.append(oid)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "write_order_folder", write_then_ctrl_c)
    rows = bundled_rows(3)
    orders = read_orders([write_rows(tmp_path / "orders.csv", rows)], load_mission("li2022-urban"))
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_batch(orders, out, OPTIONS, engine="serial")
    assert len(landed) == 1
    summary = json.loads((out / "summary.json").read_text())
    by_id = {r["id"]: r["status"] for r in summary["orders"]}
    assert by_id[landed[0]] == "GO"
    assert sorted(s for s in by_id.values()) == ["GO", "not-run", "not-run"]
    assert summary["interrupted"] is True and summary["counts"]["planned_now"] == 1
    assert sorted(d.name for d in out.iterdir() if d.is_dir()) == [landed[0]]
