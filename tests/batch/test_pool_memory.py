"""The coordinator lets an order's result go once it is written (issue 16): a finished future
keeps its result (the order's files, ~1.1 MB on a 10,000-building city) while it is referenced,
and a pool that held every future of the day to the end held every order's files, 1.2 GB over
1,000 city orders. The local pool keeps a few tasks per worker in flight; Dask releases each
result once read."""

from __future__ import annotations

import gc
import weakref
from contextlib import closing

import pytest

from groundplanner.batch import BatchOptions, chunk_jobs, read_orders
from groundplanner.batch import engines
from groundplanner.scenario import load_mission

from .test_batch_run import bundled_rows, write_rows

OPTS = BatchOptions(check=False, plots="none")


def _orders(tmp_path, n):
    return read_orders([write_rows(tmp_path / "o.csv", bundled_rows(n))], load_mission("li2022-urban"))


def _consume_keeping_weakrefs(gen):
    refs, ids = [], []
    with closing(gen):
        for outs in gen:
            for oc in outs:
                refs.append(weakref.ref(oc))
                ids.append(oc.id)
                assert oc.files          # the files came back, as the coordinator writes them
            del outs, oc
            gc.collect()
            # every result but the latest few is garbage once handed on
            alive = sum(r() is not None for r in refs[:-1])
            assert alive <= 1, f"{alive} earlier results still held by the engine"
    return ids


def test_the_pool_lets_each_result_go_once_yielded(tmp_path, monkeypatch):
    monkeypatch.setattr(engines, "POOL_TASKS_PER_WORKER", 2)
    orders = _orders(tmp_path, 7)
    gen = engines.run_pool(orders.scenes, chunk_jobs(list(orders.jobs), 1, 1), OPTS, workers=1)
    ids = _consume_keeping_weakrefs(gen)
    assert sorted(ids) == sorted(j.id for j in orders.jobs)   # every order once, none lost


def test_dask_releases_each_result_once_read(tmp_path):
    pytest.importorskip("distributed")
    orders = _orders(tmp_path, 4)
    with engines.dask_client(local_workers=1, memory_limit="1GiB") as client:

        def held() -> int:   # the batch's results in the cluster's memory
            return sum(str(k).startswith("groundplanner-batch-") for k, ws in client.who_has().items() if ws)

        gen = engines.run_dask(orders.scenes, chunk_jobs(list(orders.jobs), 1, 1), OPTS, client=client)
        seen, most = [], 0
        with closing(gen):
            for outs in gen:
                seen += [oc.id for oc in outs]
                most = max(most, held())
        assert sorted(seen) == sorted(j.id for j in orders.jobs)
        # one worker runs one task at a time: at most the result being read and the next one
        assert most <= 2
        assert held() == 0
