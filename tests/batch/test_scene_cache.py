"""Batch workers keep the zones planner's caches of a scene between its orders
(batch.worker.scene_cache): the second order over a city takes the first's meshes, and its row
is the row planned without a kept cache."""

from __future__ import annotations

from groundplanner.batch import BatchOptions, read_orders
from groundplanner.batch import worker
from groundplanner.scenario import load_mission

from .test_batch_run import bundled_rows, write_rows


def test_orders_over_one_scene_share_its_cache(tmp_path, monkeypatch):
    rows = bundled_rows(2)
    orders = read_orders([write_rows(tmp_path / "o.csv", rows)], load_mission("li2022-urban"))
    opts = BatchOptions(check=False, plots="none", zones_options={"offset": "mitre", "obstacles": "footprints"})
    monkeypatch.setattr(worker, "_SCENE_CACHES", {})
    first = worker.run_order(orders.jobs[0], orders.scenes, opts)
    cache = worker.scene_cache(orders.scenes[0])
    misses = cache.misses
    second = worker.run_order(orders.jobs[1], orders.scenes, opts)
    assert worker.scene_cache(orders.scenes[0]) is cache and len(worker._SCENE_CACHES) == 1
    assert cache.hits > 0 and cache.misses >= misses
    # the same rows as planned with a fresh cache per order
    monkeypatch.setattr(worker, "_SCENE_CACHES", {})
    alone = worker.run_order(orders.jobs[1], orders.scenes, opts)
    keys = ("status", "flight_height_m", "energy_j", "route_length_m")
    assert {k: second.row.get(k) for k in keys} == {k: alone.row.get(k) for k in keys}
    assert first.row["status"] == second.row["status"] == "planned"


def test_the_scene_caches_are_bounded(monkeypatch):
    monkeypatch.setattr(worker, "_SCENE_CACHES", {})
    from groundplanner.batch.orders import Scene

    sc = load_mission("li2022-urban")
    scenes = [Scene(sc.frame, sc.buildings, (), f"fp{k}") for k in range(5)]
    caches = [worker.scene_cache(s) for s in scenes]
    assert len(worker._SCENE_CACHES) == worker.SCENE_CACHES_MAX
    assert worker.scene_cache(scenes[-1]) is caches[-1]


def test_pickled_jobs_share_the_zone_bound_terms(tmp_path, monkeypatch):
    """A pool or Dask task arrives pickled: every order brings a vehicle object of its own. The
    worker plans them with one vehicle object per distinct vehicle, so the zones' energy bounds
    (kept in the scene cache, keyed by the vehicle's identity) are computed once per payload, not
    once per order (they were ~0.4 s of CPU an order on the 10,000-building city)."""
    import pickle

    rows = bundled_rows(2)
    rows[1]["payload_kg"] = rows[0]["payload_kg"]
    orders = read_orders([write_rows(tmp_path / "o.csv", rows)], load_mission("li2022-urban"))
    opts = BatchOptions(check=False, plots="none")
    monkeypatch.setattr(worker, "_SCENE_CACHES", {})
    monkeypatch.setattr(worker, "_VEHICLES", [])
    jobs = [pickle.loads(pickle.dumps(j)) for j in orders.jobs]
    assert jobs[0].order.vehicle is not jobs[1].order.vehicle
    outs = [worker.run_order(j, orders.scenes, opts) for j in jobs]
    assert [o.row["status"] for o in outs] == ["planned", "planned"]
    terms = worker.scene_cache(orders.scenes[0])._memo["bound terms"]
    assert len(terms) == 1
    # and the row is the one planned from the job's own vehicle object, with a fresh cache
    monkeypatch.setattr(worker, "_SCENE_CACHES", {})
    monkeypatch.setattr(worker, "_VEHICLES", [])
    alone = worker.run_order(pickle.loads(pickle.dumps(orders.jobs[1])), orders.scenes, opts)
    keys = ("status", "flight_height_m", "energy_j", "length_m", "vehicle")
    assert {k: outs[1].row[k] for k in keys} == {k: alone.row[k] for k in keys}


def test_a_vehicle_of_another_value_is_not_replaced(monkeypatch):
    import dataclasses

    monkeypatch.setattr(worker, "_VEHICLES", [])
    sc = load_mission("li2022-urban")
    from groundplanner.batch.orders import OrderJob

    a = OrderJob("a", "t", order=sc.order)
    other = dataclasses.replace(sc.order.vehicle, battery=sc.order.vehicle.battery.replace(capacity_wh=123.0))
    b = OrderJob("b", "t", order=dataclasses.replace(sc.order, vehicle=other))
    assert worker._with_process_vehicle(a) is a
    assert worker._with_process_vehicle(b).order.vehicle is other
    same = OrderJob("c", "t", order=dataclasses.replace(sc.order, vehicle=dataclasses.replace(sc.order.vehicle)))
    assert worker._with_process_vehicle(same).order.vehicle is sc.order.vehicle


def test_the_mesh_cache_counts_at_least_what_a_mesh_keeps():
    """The scene cache's bound (cache.MESH_CACHE_MB) is on estimated sizes: the estimate of a
    mesh must not fall below the memory the mesh keeps (Python objects and numpy arrays, as
    tracemalloc counts them after the build), nor be far above it (the cache would keep too few).
    A change of the mesh's layout that the estimate does not count fails here."""
    import gc
    import tracemalloc

    from groundplanner.planners.zones.cache import mesh_size_mb
    from groundplanner.planners.zones.geometry import buffer_footprint
    from groundplanner.planners.zones.navmesh import NavMesh
    from groundplanner.planners.zones.synthetic import synthetic_city

    polys, _, area = synthetic_city(400, seed=0)
    grown = [buffer_footprint(p, 5.62, offset="mitre") for p in polys]
    gc.collect()
    tracemalloc.start()
    try:
        mesh = NavMesh(grown, area)
        gc.collect()
        kept_mb = tracemalloc.get_traced_memory()[0] / 1e6
    finally:
        tracemalloc.stop()
    assert mesh.nt > 1000
    assert kept_mb <= mesh_size_mb(mesh) <= 2.0 * kept_mb


def test_a_vehicle_that_does_not_compare_is_planned_as_it_came(monkeypatch):
    import dataclasses

    import numpy as np

    from groundplanner.batch.orders import OrderJob

    monkeypatch.setattr(worker, "_VEHICLES", [])
    sc = load_mission("li2022-urban")
    odd = [dataclasses.replace(sc.order.vehicle, calibration={"fit": np.array([1.0, float(k)])}) for k in range(2)]
    jobs = [OrderJob(f"o{k}", "t", order=dataclasses.replace(sc.order, vehicle=v)) for k, v in enumerate(odd)]
    assert [worker._with_process_vehicle(j).order.vehicle is v for j, v in zip(jobs, odd)] == [True, True]
