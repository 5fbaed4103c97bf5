"""What a worker does with a chunk of orders: plan, build the mission, check, render the files.

The worker runs exactly ``plan``'s pipeline (groundplanner.pipeline.plan_scenario and
write_outputs) per order. It writes the output contract into a private temp folder and returns
the files as bytes: the batch's DIR is written only by the coordinating process, so workers on
other machines (a Dask cluster) need no shared filesystem and an interrupted worker cannot leave a
half-written order folder.

Every order is isolated: any exception becomes that order's outcome (bad input, no route, error);
the chunk always returns one outcome per job.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from .. import atomic
from ..errors import GroundPlannerError, InfeasibleError, InputError
from .orders import OrderJob, Scene

log = logging.getLogger(__name__)

#: Order status in the summary. GO is the only success; the exit code is 2 if any is bad-input,
#: else 1 if any is not GO.
STATUS_GO, STATUS_NOGO, STATUS_NOROUTE = "GO", "NO-GO", "no-route"
STATUS_BAD, STATUS_ERROR, STATUS_NOTRUN = "bad-input", "error", "not-run"
STATUS_PLANNED = "planned"  # built with the check switched off: no verdict

#: ``--plots``: which orders get the pictures (plan.png and the map page mission.html). Drawing
#: them is most of an order's cost; a fleet day needs them where an operator looks: NO-GO orders.
PLOTS = ("none", "nogo", "all")
DEFAULT_PLOTS = "nogo"


@dataclass(frozen=True)
class BatchOptions:
    """Planner choice and options applied to every order (the batch command's flags).

    ``planner`` None = each order's own planner; the options of the planner an order uses are
    passed to it (``zones_options`` / ``corridor_options``, the keyword options of plan()).
    ``clearance_m`` overrides every order's horizontal clearance like ``plan --clearance``;
    ``mission_options`` go to groundplanner.mission.build_mission (max_items, speed_tolerance_mps,
    simplify_tolerance_m), as plan's --max-items / --speed-tolerance / --simplify-tolerance.
    ``plots`` (one of PLOTS): the orders whose folder gets plan.png and mission.html — "nogo"
    (default) only orders checked NO-GO, "all" every order, "none" no order.
    ``continue_after_land``: every vehicle has ArduPilot's MIS_OPTIONS bit 2 set, as plan's
    --continue-after-land (playback.verdict.landing_reasons).
    """

    planner: str | None = None
    zones_options: dict[str, Any] = field(default_factory=dict)
    corridor_options: dict[str, Any] = field(default_factory=dict)
    check: bool = True
    clearance_m: float | None = None
    mission_options: dict[str, Any] = field(default_factory=dict)  # build_mission keyword options
    plots: str = DEFAULT_PLOTS
    continue_after_land: bool = False

    def __post_init__(self) -> None:
        if self.plots not in PLOTS:
            raise InputError(f"plots must be one of {', '.join(PLOTS)}, got {self.plots!r}", where="--plots")
        c = self.clearance_m
        if c is not None and not (isinstance(c, (int, float)) and math.isfinite(c) and c >= 0):
            raise InputError(f"clearance must be a number >= 0 m, got {c!r}", where="--clearance")

    def for_planner(self, name: str) -> dict[str, Any]:
        return dict(self.zones_options if name == "zones" else self.corridor_options)

    def key(self) -> str:
        return repr((self.planner, sorted(self.zones_options.items()), sorted(self.corridor_options.items()),
                     self.check, self.clearance_m, sorted(self.mission_options.items()), self.plots)
                    # appended only when set: the folders of earlier batches keep their key
                    + ((self.continue_after_land,) if self.continue_after_land else ()))

    def draws(self, verdict: str | None) -> bool:
        """Whether an order with this verdict (None: not checked) gets the pictures."""
        return self.plots == "all" or (self.plots == "nogo" and verdict is not None and verdict != "GO")


@dataclass(frozen=True)
class Outcome:
    """One order's result: its summary row and, when a mission was built, the output files."""

    id: str
    row: dict[str, Any]
    files: dict[str, bytes] | None = None
    cpu_s: float = 0.0  # CPU time of the worker process on this order (load-independent cost)


def job_fingerprint(job: OrderJob, scene: Scene, options: BatchOptions) -> str:
    """What the outputs of an order depend on: its order, area, scene, options and our version.

    A resumed batch skips an order only when its folder carries this same fingerprint.
    """
    from .. import __version__

    h = hashlib.sha256()
    h.update(repr((__version__, job.order, scene.fingerprint, options.key())).encode())
    if job.flight_area is not None:
        h.update(job.flight_area.wkb)
    return h.hexdigest()[:24]


def empty_row(job: OrderJob, status: str, reason: str = "") -> dict[str, Any]:
    """A summary row of an order that has no plan (bad input, no route, error, not run)."""
    return {
        "id": job.id, "status": status, "planner": None,
        "vehicle": job.order.vehicle.name if job.order is not None else None,
        "flight_height_m": None, "length_m": None, "duration_s": None, "energy_j": None,
        "soc_end": None, "verdict": None, "reason": reason, "wall_s": None, "resumed": False,
        "where": job.where,
    }


def no_route_row(job: OrderJob, err: BaseException) -> dict[str, Any]:
    """The row of an order for which no plan exists (planner or mission builder infeasible): the
    order cannot be flown as asked, so its verdict is NO-GO, never empty (a fleet's table then
    says for every order whether it may fly)."""
    return {**empty_row(job, STATUS_NOROUTE, f"no route: {err}"), "verdict": STATUS_NOGO}


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def result_row(job: OrderJob, res, wall_s: float) -> dict[str, Any]:
    """The summary row of a planned order. Energy, duration and SoC are the playback check's
    (what GO / NO-GO is decided on); without a check, the planner's."""
    route = res.route
    chk = res.report.get("check") or {}
    energy_j = _finite(chk.get("energy_j"))
    duration_s = _finite(chk.get("duration_s"))
    if energy_j is None:
        energy_j = _finite(route.energy_j)
    if duration_s is None:
        duration_s = _finite(route.duration_s)
    soc = _finite(chk.get("soc_end"))
    if soc is None and energy_j is not None:
        soc = float(res.scenario.vehicle.battery.soc(energy_j))
    verdict = res.verdict
    reasons = list(getattr(res.check, "reasons", None) or []) if res.check is not None else []
    if verdict is None:
        status = STATUS_PLANNED  # --no-check: planned is all we know
    else:
        status = STATUS_GO if verdict == "GO" else STATUS_NOGO
    return {
        "id": job.id, "status": status, "planner": res.planner, "vehicle": res.scenario.vehicle.name,
        "flight_height_m": _finite(route.flight_height_m), "length_m": _finite(route.length_m),
        "duration_s": duration_s, "energy_j": energy_j, "soc_end": soc, "verdict": verdict,
        "reason": "" if status != STATUS_NOGO else ("; ".join(str(r) for r in reasons) or "NO-GO"),
        "wall_s": wall_s, "resumed": False, "where": job.where,
    }


_SETUP_DONE = False


def _setup_process() -> None:
    """Once per worker process: a headless matplotlib backend for plan.png (matplotlib reads
    MPLBACKEND when it is first imported; not importing it here spares a batch that draws no
    picture its ~0.07 s)."""
    global _SETUP_DONE
    if _SETUP_DONE:
        return
    os.environ["MPLBACKEND"] = "Agg"
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    _SETUP_DONE = True


def run_order(job: OrderJob, scenes: Sequence[Scene], options: BatchOptions) -> Outcome:
    """Plan, build, check and render one order; never raises (except KeyboardInterrupt)."""
    from ..pipeline import plan_scenario, write_outputs
    from ..scenario.order import validate_scenario

    t0, c0 = time.perf_counter(), time.process_time()
    if job.error is not None or job.order is None:
        return Outcome(job.id, empty_row(job, STATUS_BAD, f"bad input: {job.error}"))
    tmp = None
    try:
        sc = _with_process_vehicle(job).scenario(scenes)
        if options.clearance_m is not None:
            sc = sc.with_order(clearance_h_m=float(options.clearance_m))
        validate_scenario(sc, where=job.where)  # as load_order does for plan; here, in parallel
        name = options.planner or sc.order.planner
        popts = options.for_planner(name)
        if name == "zones":   # the scene's grown footprints and meshes, kept between its orders
            popts["cache"] = scene_cache(scenes[job.scene])
        res = plan_scenario(sc, planner=name, planner_options=popts, check=options.check,
                            continue_after_land=options.continue_after_land,
                            mission_options=dict(options.mission_options) or None)
        tmp = Path(tempfile.mkdtemp(prefix=f"groundplanner-batch-{job.id}-"))
        with atomic.scratch():   # read back and deleted below: the coordinator writes DIR durably
            write_outputs(res, tmp, plots=options.draws(res.verdict))
        files = {p.name: p.read_bytes() for p in sorted(tmp.iterdir()) if p.is_file() and not p.name.startswith(".")}
        row = result_row(job, res, time.perf_counter() - t0)
        return Outcome(job.id, row, files, time.process_time() - c0)
    except InputError as err:
        row = empty_row(job, STATUS_BAD, f"bad input: {err}")
    except InfeasibleError as err:
        row = no_route_row(job, err)
    except GroundPlannerError as err:
        row = empty_row(job, STATUS_ERROR, str(err))
    except Exception as err:  # isolation: a bug on one order must not stop the batch
        log.debug("order %s failed:\n%s", job.id, traceback.format_exc())
        row = empty_row(job, STATUS_ERROR, f"internal error: {type(err).__name__}: {err}")
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    row["wall_s"] = time.perf_counter() - t0
    return Outcome(job.id, row, None, time.process_time() - c0)


#: one object per distinct vehicle this process planned with (at most VEHICLES_MAX): a job sent to
#: a pool or Dask worker is unpickled with a vehicle object of its own, while the per-process
#: caches (the zones planner's bound terms, kept in the scene cache) recognise a vehicle by its
#: identity; without this, every order of a city day recomputed its zones' energy bounds
#: (~0.4 s of CPU an order on the 10,000-building city: docs/bench/batch.md)
VEHICLES_MAX = 16
_VEHICLES: list = []


def _with_process_vehicle(job: OrderJob) -> OrderJob:
    """job with its order's vehicle replaced by the equal vehicle this process saw first."""
    v = job.order.vehicle
    for k in _VEHICLES:
        if k is v:
            return job
        try:
            same = bool(k == v)
        except (TypeError, ValueError):   # a field that does not compare (e.g. an array): not merged
            same = False
        if same:
            return dataclasses.replace(job, order=dataclasses.replace(job.order, vehicle=k))
    if len(_VEHICLES) >= VEHICLES_MAX:
        _VEHICLES.pop(0)
    _VEHICLES.append(v)
    return job


#: the zones planner's caches of the scenes this process planned last (planners/zones/cache.py:
#: its meshes are bounded there), keyed by the scene's fingerprint; at most SCENE_CACHES_MAX scenes
SCENE_CACHES_MAX = 2
_SCENE_CACHES: dict[str, Any] = {}


def scene_cache(scene: Scene):
    """The zones planner's SceneCache of ``scene`` in this process (made on its first order)."""
    from ..planners.zones.cache import SceneCache

    key = scene.fingerprint or str(id(scene.buildings))
    cache = _SCENE_CACHES.pop(key, None)
    if cache is None:
        # whole-area meshes: every later order over the scene searches its zones on them
        cache = SceneCache(whole_area=True)
        while len(_SCENE_CACHES) >= SCENE_CACHES_MAX:
            _SCENE_CACHES.pop(next(iter(_SCENE_CACHES)))
    _SCENE_CACHES[key] = cache   # the most recent last
    return cache


def run_chunk(scenes: Sequence[Scene], jobs: Sequence[OrderJob], options: BatchOptions) -> list[Outcome]:
    """Run a chunk of orders in this process (the unit of work sent to a pool or Dask worker)."""
    _setup_process()
    return [run_order(j, scenes, options) for j in jobs]


def preload_pipeline(planners: Sequence[str] = ("zones", "corridor"), *, pictures: bool = True) -> None:
    """Import what run_order uses (pipeline, planners, mission builder, check, formats and, with
    ``pictures``, matplotlib and the plotting modules).

    Called in the coordinator before it forks the pool: the workers then start with all of it in
    memory instead of each importing it on its first order, and every worker of a batch runs the
    same code even if the sources change while the batch runs. ``pictures=False`` (``--plots``
    nogo or none: most batches draw no picture at all) leaves matplotlib (~0.35 s of the pool's
    start-up) to the first order of a worker that draws one.
    """
    import importlib

    _setup_process()
    from .. import pipeline  # noqa: F401
    from ..planners import get_planner

    mods = ["groundplanner.mission", "groundplanner.playback", "groundplanner.formats"]
    if pictures:
        mods += ["matplotlib.pyplot", "groundplanner.formats.html", "groundplanner.planners.zones.plotting"]
    for mod in mods:
        importlib.import_module(mod)
    for name in planners:
        get_planner(name)


# ---- process-pool side: the scenes arrive once per worker through the initializer ---------------
_SCENES: tuple[Scene, ...] | None = None


def init_pool_worker(scenes: tuple[Scene, ...]) -> None:
    """ProcessPoolExecutor initializer: keep the shared scenes; leave Ctrl-C to the coordinator."""
    global _SCENES
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _SCENES = scenes
    _setup_process()


def pool_chunk(jobs: Sequence[OrderJob], options: BatchOptions) -> list[Outcome]:
    if _SCENES is None:
        raise RuntimeError("pool worker not initialised with the scenes")
    return run_chunk(_SCENES, jobs, options)
