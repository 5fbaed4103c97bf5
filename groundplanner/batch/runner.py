"""run_batch: orders -> engine -> DIR/<id>/ folders + DIR/summary.csv / summary.json + exit code."""

from __future__ import annotations

import logging
import time
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError
from . import engines
from .orders import OrderSet
from .output import clean_partials, completed_row, remove_order_folder, write_order_folder, write_summary
from .worker import STATUS_BAD, STATUS_ERROR, STATUS_GO, STATUS_NOTRUN, STATUS_PLANNED, BatchOptions, empty_row, job_fingerprint

log = logging.getLogger(__name__)

#: Statuses that count as success for the exit code ("planned" = built with --no-check).
OK_STATUSES = (STATUS_GO, STATUS_PLANNED)


@dataclass(frozen=True)
class Progress:
    """Counts handed to the progress callback at the start and after every finished order (the
    orders of a chunk arrive together, when the chunk is done)."""

    total: int
    done: int          # finished orders, including bad input and resumed ones
    failed: int        # done and not GO
    planned: int       # orders run by the engine so far (excludes resumed and bad input)
    elapsed_s: float
    last_id: str = ""      # the order that finished last ("" before the first)
    last_status: str = ""  # its status (GO, NO-GO, no-route, ...)

    @property
    def remaining(self) -> int:
        return self.total - self.done

    @property
    def orders_per_s(self) -> float:
        return self.planned / self.elapsed_s if self.elapsed_s > 0 else 0.0


@dataclass
class BatchResult:
    rows: list[dict[str, Any]]
    exit_code: int
    counts: dict[str, int]
    wall_s: float
    info: dict[str, Any] = field(default_factory=dict)
    interrupted: bool = False


def exit_code_of(rows: list[dict[str, Any]]) -> int:
    """0 when every order is GO, 2 when any had bad input, else 1 (NO-GO, no route, error, not run)."""
    if any(r["status"] == STATUS_BAD for r in rows):
        return 2
    return 0 if all(r["status"] in OK_STATUSES for r in rows) else 1


def run_batch(orders: OrderSet, out_dir: str | Path, options: BatchOptions | None = None, *,
              engine: str = "pool", workers: int | None = None, client=None, chunk_size: int | None = None,
              resume: bool = True, progress: Callable[[Progress], None] | None = None) -> BatchResult:
    """Plan, build and check every order; write DIR/<id>/ per planned order and the summary.

    engine: "pool" (local processes, ``workers`` = CPU count by default), "serial" (this process),
    or "dask" (``client`` = a distributed.Client; see engines.dask_client). chunk_size: orders
    per task; default 1 on the pool and in this process, engines.chunk_jobs's on Dask. resume: skip orders
    whose DIR/<id>/ is complete and was made from the same inputs. On KeyboardInterrupt the
    finished orders stay written, the rest are "not-run" in the summary, and the interrupt is
    re-raised after the summary is written.
    """
    options = options or BatchOptions()
    if engine not in engines.ENGINES:
        raise InputError(f"unknown engine {engine!r}; choose one of {', '.join(engines.ENGINES)}", where="engine")
    if engine == "dask" and client is None:
        raise InputError("the dask engine needs a distributed.Client", where="engine")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", where=str(out))
    out.mkdir(parents=True, exist_ok=True)
    clean_partials(out)
    n_workers = workers or engines.default_workers()
    if engine == "dask":
        n_workers = workers or max(1, len(client.scheduler_info().get("workers", {})))
    t0 = time.perf_counter()

    rows: dict[int, dict[str, Any]] = {}   # by position in orders.jobs (ids of bad rows may repeat)
    index_of: dict[str, int] = {}
    fingerprints: dict[str, str] = {}
    todo = []
    for i, job in enumerate(orders.jobs):
        if job.order is None:
            rows[i] = empty_row(job, STATUS_BAD, f"bad input: {job.error}")
            continue
        index_of[job.id] = i  # unique: read_orders makes later duplicates bad input
        fp = job_fingerprint(job, orders.scenes[job.scene], options)
        fingerprints[job.id] = fp
        stored = completed_row(out, job.id, fp) if resume else None
        if stored is not None:
            rows[i] = {**stored, "resumed": True, "where": job.where}
        else:
            todo.append(job)
    for i, row in list(rows.items()):
        if row["status"] == STATUS_BAD and orders.jobs[i].id not in index_of:
            remove_order_folder(out, orders.jobs[i].id)  # an earlier run's outputs of a now-bad row
    skipped = len(rows)
    n_resumed = sum(bool(r.get("resumed")) for r in rows.values())
    total = len(orders.jobs)
    planned = 0
    worker_cpu_s = 0.0

    failed = sum(r["status"] not in OK_STATUSES for r in rows.values())

    def report(row: dict[str, Any] | None = None) -> None:
        if progress is not None:
            progress(Progress(total, len(rows), failed, planned, time.perf_counter() - t0,
                              "" if row is None else row["id"], "" if row is None else row["status"]))

    report()
    if chunk_size is None and engine != "dask":
        # a local pool's task costs ~1 ms, next to ~0.2 s and more per order: one order per task
        # puts each order on the progress line and into DIR as it finishes, balances the load
        # best, and a worker that dies loses only its order in flight
        chunk_size = 1
    chunks = engines.chunk_jobs(todo, n_workers, chunk_size)
    if engine == "serial":
        gen = engines.run_serial(orders.scenes, chunks, options)
    elif engine == "pool":
        gen = engines.run_pool(orders.scenes, chunks, options, workers=n_workers)
    else:
        gen = engines.run_dask(orders.scenes, chunks, options, client=client)
    interrupted = False
    try:
        with closing(gen):
            for outcomes in gen:
                for oc in outcomes:
                    row = oc.row
                    try:
                        if oc.files is not None:
                            write_order_folder(out, oc.id, oc.files, row, fingerprints[oc.id])
                        else:
                            remove_order_folder(out, oc.id)  # stale outputs of an earlier run
                    except OSError as err:  # disk full, permissions: this order fails, not the batch
                        row = {**row, "status": STATUS_ERROR, "reason": f"cannot write {out / oc.id}: {err}"}
                    rows[index_of[oc.id]] = row
                    planned += 1
                    failed += row["status"] not in OK_STATUSES
                    worker_cpu_s += oc.cpu_s
                    report(row)
    except KeyboardInterrupt:
        interrupted = True
        # a Ctrl-C that lands after an order's folder was renamed into place but before its row
        # was kept here: the folder is complete and made from these inputs, so the order is done
        # (what a rerun would resume), not "not-run" beside a finished folder
        for job in todo:
            i = index_of[job.id]
            if i not in rows:
                stored = completed_row(out, job.id, fingerprints[job.id])
                if stored is not None:
                    rows[i] = stored
                    planned += 1
                    failed += stored["status"] not in OK_STATUSES
    wall = time.perf_counter() - t0

    ordered = [rows.get(i) or empty_row(job, STATUS_NOTRUN, "interrupted before it ran")
               for i, job in enumerate(orders.jobs)]
    by_status: dict[str, int] = {}
    for r in ordered:
        by_status[r["status"]] = by_status.get(r["status"], 0) + 1
    counts = {"orders": total, **by_status, "resumed": n_resumed, "planned_now": planned}
    info = {
        "engine": engine, "workers": n_workers, "chunks": len(chunks),
        "wall_s": wall, "orders_per_s": planned / wall if wall > 0 and planned else 0.0,
        "worker_cpu_s": worker_cpu_s,
        "counts": counts, "interrupted": interrupted,
        "exit_code": 130 if interrupted else exit_code_of(ordered),
    }
    write_summary(out, ordered, info)
    log.info("batch: %d orders, %d skipped, %d planned in %.1f s", total, skipped, planned, wall)
    result = BatchResult(ordered, info["exit_code"], counts, wall, info, interrupted)
    if interrupted:
        raise BatchInterrupted(result)
    return result


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a batch, after the finished orders and the summary were written."""

    def __init__(self, result: BatchResult):
        super().__init__("batch interrupted")
        self.result = result
