"""Fleet batch: plan, build and check many delivery orders in parallel (docs/batch.md).

    from groundplanner.scenario import load_mission
    from groundplanner.batch import read_orders, run_batch
    orders = read_orders(["missions/li2022-urban/orders.csv"], load_mission("li2022-urban"))
    result = run_batch(orders, "fleet", workers=2)        # local process pool
    result.exit_code, result.rows[0]["status"]

Engines: "pool" (local processes), "serial" (this process) and "dask" (a distributed.Client, e.g.
``with dask_client(scheduler="tcp://host:8786") as c: run_batch(orders, "fleet", engine="dask", client=c)``).
"""

from .engines import ENGINES, chunk_jobs, dask_client, default_workers
from .orders import COLUMNS, OrderJob, OrderSet, Scene, expand_order_paths, read_orders
from .output import ROW_FILE, SUMMARY_COLUMNS
from .runner import BatchInterrupted, BatchResult, Progress, exit_code_of, run_batch
from .worker import BatchOptions, Outcome, run_order

__all__ = [
    "COLUMNS", "ENGINES", "ROW_FILE", "SUMMARY_COLUMNS", "BatchInterrupted", "BatchOptions", "BatchResult",
    "OrderJob", "OrderSet", "Outcome", "Progress", "Scene", "chunk_jobs", "dask_client", "default_workers",
    "exit_code_of", "expand_order_paths", "read_orders", "run_batch", "run_order",
]
