"""Where chunks of orders run: in this process, a local process pool, or Dask distributed.

Every engine is a generator of ``list[Outcome]`` (one list per finished chunk, in completion
order) that cleans up when closed early: close it (contextlib.closing) on Ctrl-C and the pool's
workers are terminated / the Dask futures cancelled. The shared scenes go to each worker once:
the process pool's initializer (fork: the workers inherit it; spawn: one pickle per worker), or
``Client.scatter(..., broadcast=True)`` on Dask, whose tasks then receive the scattered object from
the worker's memory. A worker that dies (killed, out of memory) costs only the work in flight: Dask
retries the task on another worker, a local pool is restarted for its unfinished chunks (at most
MAX_POOL_RESTARTS times); chunks lost beyond that yield an "error" outcome for each of their
orders, so every order still gets a row.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import threading
import uuid
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Iterator, Sequence

from ..errors import InputError
from .orders import OrderJob, Scene
from .worker import (STATUS_ERROR, BatchOptions, Outcome, empty_row, init_pool_worker, pool_chunk,
                     preload_pipeline, run_chunk)

log = logging.getLogger(__name__)

ENGINES = ("serial", "pool", "dask")


def default_workers() -> int:
    """CPU count available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


#: Default upper bound of orders per chunk (Dask; run_batch sends one order per task to a local
#: pool): at a few tenths of a second per order, a chunk reports back every few seconds.
MAX_CHUNK = 8


def chunk_jobs(jobs: Sequence[OrderJob], workers: int, chunk_size: int | None = None) -> list[list[OrderJob]]:
    """Split jobs into chunks: by default ~4 chunks per worker (load balance) and at most
    MAX_CHUNK orders per chunk (a chunk's orders reach the coordinator, its folders and the
    progress line together), yet enough per task to stay well above the engine's per-task cost."""
    if not jobs:
        return []
    if chunk_size is None:
        chunk_size = max(1, min(MAX_CHUNK, -(-len(jobs) // (4 * max(1, workers)))))
    if chunk_size < 1:
        raise InputError(f"chunk size must be >= 1, got {chunk_size}", where="--chunk-size")
    return [list(jobs[i:i + chunk_size]) for i in range(0, len(jobs), chunk_size)]


def _lost(chunk: Sequence[OrderJob], err: BaseException) -> list[Outcome]:
    msg = f"worker lost: {type(err).__name__}: {err}"
    return [Outcome(j.id, empty_row(j, STATUS_ERROR, msg)) for j in chunk]


def run_serial(scenes: Sequence[Scene], chunks: Sequence[Sequence[OrderJob]], options: BatchOptions
               ) -> Iterator[list[Outcome]]:
    """In this process, one chunk after the other (debugging, and the 0-worker baseline)."""
    for c in chunks:
        yield run_chunk(scenes, c, options)


def _mp_context():
    # fork: workers start in milliseconds with the scenes and the pipeline (preload_pipeline)
    # already in memory.
    methods = mp.get_all_start_methods()
    return mp.get_context("fork" if "fork" in methods else "spawn")


#: A worker that dies (killed, out of memory) breaks a local pool; the unfinished chunks then run on
#: a fresh pool, at most this many times per batch, before they are reported as lost.
MAX_POOL_RESTARTS = 2


#: tasks a local pool holds submitted at once, per worker: enough to keep every worker busy, few
#: enough that the coordinator holds only these orders' results (a finished future keeps its
#: result, the order's files, ~1.1 MB on the 10,000-building city, while it is referenced:
#: submitting the whole day at once held every result to the end, 1.2 GB in the coordinator
#: over 1,000 city orders; docs/bench/batch.md)
POOL_TASKS_PER_WORKER = 3


def run_pool(scenes: Sequence[Scene], chunks: Sequence[Sequence[OrderJob]], options: BatchOptions, *,
             workers: int, max_restarts: int = MAX_POOL_RESTARTS) -> Iterator[list[Outcome]]:
    """A local ProcessPoolExecutor of ``workers`` processes (restarted if a worker dies), at most
    POOL_TASKS_PER_WORKER tasks a worker in flight; a result is let go once yielded."""
    if workers < 1:
        raise InputError(f"workers must be >= 1, got {workers}", where="--workers")
    if not chunks:
        return
    if _mp_context().get_start_method() == "fork":
        preload_pipeline(pictures=options.plots == "all")
    pending = [list(c) for c in chunks]
    for attempt in range(max_restarts + 1):
        broken: list[list[OrderJob]] = []
        error: BaseException | None = None
        n = min(workers, len(pending))
        ex = ProcessPoolExecutor(max_workers=n, mp_context=_mp_context(),
                                 initializer=init_pool_worker, initargs=(tuple(scenes),))
        todo = deque(pending)
        inflight: dict = {}
        finished = False
        try:
            while todo or inflight:
                while todo and len(inflight) < POOL_TASKS_PER_WORKER * n and not broken:
                    c = todo.popleft()
                    try:
                        inflight[ex.submit(pool_chunk, c, options)] = c
                    except BrokenProcessPool as err:   # a worker died: submit no more
                        broken.append(c)
                        error = err
                if broken:   # the pool is broken: what was not sent runs on the next pool
                    broken.extend(todo)
                    todo.clear()
                if not inflight:
                    break
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for f in done:
                    c = inflight.pop(f)
                    try:
                        out = f.result()
                    except BrokenProcessPool as err:  # a worker died: this chunk did not finish
                        broken.append(c)
                        error = err
                        continue
                    except Exception as err:  # e.g. an outcome that cannot be pickled back
                        out = _lost(c, err)
                    del f
                    yield out
            finished = True
        finally:
            if not finished:
                # The workers ignore SIGINT; stop them now rather than after their current chunk.
                # The pool then fails the pending futures itself (cancelling them first races
                # with that in CPython 3.11's management thread: InvalidStateError).
                for p in list((getattr(ex, "_processes", None) or {}).values()):
                    p.terminate()
            ex.shutdown(wait=True)
        if not broken:
            return
        pending = broken
        if attempt < max_restarts:
            log.warning("a pool worker died (%s); restarting the pool for %d unfinished orders",
                        error, sum(map(len, pending)))
    for c in pending:
        yield _lost(c, error)


def run_dask(scenes: Sequence[Scene], chunks: Sequence[Sequence[OrderJob]], options: BatchOptions, *,
             client) -> Iterator[list[Outcome]]:
    """On a distributed.Client: scatter the scenes to every worker once, one task per chunk."""
    from distributed import as_completed as dask_as_completed

    if not chunks:
        return
    [scenes_f] = client.scatter([tuple(scenes)], broadcast=True, hash=False)
    token = uuid.uuid4().hex[:8]
    futs = [client.submit(run_chunk, scenes_f, c, options, key=f"groundplanner-batch-{token}-{i}", pure=False)
            for i, c in enumerate(chunks)]
    by_key = {f.key: c for f, c in zip(futs, chunks)}
    # a result stays in the cluster's memory while a future of it is held: each is released once
    # read (the order's files, ~1.1 MB on a 10,000-building city: a day would pile up on the workers)
    open_ = {f.key: f for f in futs}
    del futs
    finished = False
    try:
        for f in dask_as_completed(list(open_.values())):
            try:
                out = f.result()
            except Exception as err:  # KilledWorker, CancelledError, ...
                out = _lost(by_key[f.key], err)
            open_.pop(f.key, None)
            f.release()
            yield out
        finished = True
    finally:
        if not finished:
            client.cancel(list(open_.values()))
        client.cancel([scenes_f])


@contextmanager
def _sigint_ignored():
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextmanager
def dask_client(*, scheduler: str | None = None, local_workers: int | None = None, processes: bool = True,
                memory_limit: str | None = None, worker_timeout_s: float = 60.0):
    """A distributed.Client: to ``scheduler`` (tcp://host:8786), or to a LocalCluster of
    ``local_workers`` single-threaded workers on 127.0.0.1 that is shut down afterwards."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("Dask is not installed: pip install 'groundplanner[dask]'", where="--dask/--scheduler") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as err:
            raise InputError(f"cannot reach the Dask scheduler {scheduler}: {err}", where="--scheduler") from None
        try:
            try:  # tasks would wait forever on a scheduler without workers
                client.wait_for_workers(1, timeout=worker_timeout_s)
            except TimeoutError:
                raise InputError(f"the Dask scheduler {scheduler} has no workers (waited {worker_timeout_s:g} s)",
                                 where="--scheduler") from None
            yield client
        finally:
            client.close()
        return
    n = local_workers or default_workers()
    kw = {} if memory_limit is None else {"memory_limit": memory_limit}
    # Started with SIGINT ignored (inherited through spawn): a terminal's Ctrl-C reaches the whole
    # process group, and the coordinator, not each worker, should handle it and close the cluster.
    with _sigint_ignored():
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR, **kw)
    try:
        client = Client(cluster)
        try:
            client.wait_for_workers(n, timeout=worker_timeout_s)
            yield client
        finally:
            client.close()
    finally:
        cluster.close()
