"""Per-scene caches of the zones planner: what every zone of a plan, and every order of a batch
over the same city, would otherwise rebuild (issue 16; profile in docs/benchmarks.md).

A scene is the obstacle set of a city: its buildings, no-fly zones and terrain (the same objects:
``Scenario.buildings`` is one tuple shared by every order of a batch scene, batch.orders.Scene).
A :class:`SceneCache` holds, for the scene it was last used with:

- ``roofs_m``: the local z of every roof (``Scenario.roof_m``; a max over a DEM with terrain);
- ``tree``: an STRtree of the footprints, for the in-area query (``in_area``) and the buildings
  near a route (formats);
- ``grown(i, clearance_m, offset)``: footprint i grown by the planning clearance
  (``geometry.buffer_footprint``), computed once per (building, clearance, offset) instead of
  once per zone;
- ``mesh(key, build)``: the free-space meshes (``navmesh.NavMesh``) keyed by the zone's obstacle
  set (building indices kept, other obstacle ids, obstacle mode, offset, clearance, search area):
  two zones, or two orders, with the same key triangulate the same free space.

Memory is bounded: at most MESH_CACHE_MAX meshes and MESH_CACHE_MB estimated megabytes of them
(least recently used dropped first; a 10,000-building zone's mesh is ~40 MB); the grown
footprints are one polygon per building and clearance (at most GROWN_CLEARANCES_MAX clearances
kept, ~2 KB a building each). Using the cache with another scene clears it first, so a cache
never answers for buildings it was not built from.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import shapely

from .geometry import buffer_footprint

MESH_CACHE_MAX = 32          # meshes kept at most (a city has ~20 zones below the bound)
MESH_CACHE_MB = 400.0        # estimated size of the kept meshes at most (MB)
GROWN_CLEARANCES_MAX = 4     # (clearance, offset) sets of grown footprints kept at most
MEMO_MAX = 128               # zone obstacle sets / safe node sets kept at most (~0.3 MB a zone
#                              of 10,000 buildings: references to the grown footprints)


def mesh_size_mb(mesh) -> float:
    """Estimated resident size (MB) of a NavMesh: its Python lists (about 36 bytes an int or
    float element with its object), numpy arrays and the point-location grid it builds from its
    second search on (``index_nbytes_max``, at most 16 bytes a triangle)."""
    n_list = sum(len(getattr(mesh, k, ())) for k in ("X", "Y", "tv", "nb", "nk"))
    arrays = sum(getattr(mesh, k).nbytes for k in ("V", "tri") if hasattr(getattr(mesh, k, None), "nbytes"))
    arrays += getattr(mesh, "index_nbytes_max", 0)
    return (36.0 * n_list + 8.0 * len(getattr(mesh, "corner", ())) + arrays) / 1e6


class SceneCache:
    """Caches of one scene (module docstring). Not thread-safe; one per planning process."""

    def __init__(self, *, max_meshes: int = MESH_CACHE_MAX, max_mesh_mb: float = MESH_CACHE_MB,
                 whole_area: bool = False):
        self.max_meshes = int(max_meshes)
        self.max_mesh_mb = float(max_mesh_mb)
        #: search every polygon zone on the whole area's mesh (kept here), not on the mesh of an
        #: ellipse round the order's pads: a batch's later orders then find their zones' meshes
        #: built (``plan_zone``); one plan is faster on the smaller ellipse meshes
        self.whole_area = bool(whole_area)
        self._scene: tuple | None = None
        self._refs: tuple = ()
        self.hits = self.misses = 0
        self._clear()

    def _clear(self) -> None:
        self.roofs_m: np.ndarray | None = None
        self.tree = None
        self._in_area: dict = {}
        self._grown: OrderedDict = OrderedDict()
        self._meshes: OrderedDict = OrderedDict()
        self._mesh_mb: dict = {}
        self._memo: dict = {}

    def bind(self, scenario) -> "SceneCache":
        """Use the cache for scenario's scene, clearing it when the scene is another one."""
        key = (id(scenario.buildings), id(scenario.no_fly), id(scenario.terrain),
               scenario.frame.ground_elevation_m)
        if key != self._scene:
            self._clear()
            self._scene = key
            # hold the objects so their ids stay theirs while the cache answers for them
            self._refs = (scenario.buildings, scenario.no_fly, scenario.terrain)
            b = scenario.buildings
            self.roofs_m = np.array([scenario.roof_m(x) for x in b], float) if b else np.zeros(0)
            self.tree = shapely.STRtree(np.array([x.footprint for x in b], dtype=object)) if b else None
        return self

    def in_area(self, scenario, clearance_m: float) -> np.ndarray:
        """Indices (sorted) of the buildings whose footprint comes within clearance_m of the flight area."""
        key = (float(clearance_m), scenario.flight_area.wkb)
        got = self._in_area.get(key)
        if got is None:
            if self.tree is None:
                got = np.zeros(0, int)
            elif clearance_m > 0:
                got = np.sort(self.tree.query(scenario.flight_area, predicate="dwithin", distance=clearance_m))
            else:
                got = np.sort(self.tree.query(scenario.flight_area, predicate="intersects"))
            got = np.asarray(got, int)
            if len(self._in_area) >= 8:
                self._in_area.clear()
            self._in_area[key] = got
        return got

    def grown(self, scenario, i: int, clearance_m: float, offset: str):
        """Footprint of building i grown by clearance_m with ``offset`` joins (buffer_footprint)."""
        key = (float(clearance_m), offset)
        table = self._grown.get(key)
        if table is None:
            while len(self._grown) >= GROWN_CLEARANCES_MAX:
                self._grown.popitem(last=False)
            table = self._grown[key] = {}
        else:
            self._grown.move_to_end(key)
        g = table.get(i)
        if g is None:
            g = table[i] = buffer_footprint(scenario.buildings[i].footprint, clearance_m, offset=offset)
        return g

    def memo(self, kind: str, key, build):
        """What build() makes for key among the small per-zone results of the scene ("zone
        obstacles", "safe_nodes": ``heights.zone_obstacles``, the plot's safe nodes), kept
        (MEMO_MAX per kind, least recently used out first)."""
        table = self._memo.setdefault(kind, OrderedDict())
        got = table.get(key)
        if got is not None:
            table.move_to_end(key)
            return got
        got = table[key] = build()
        while len(table) > MEMO_MAX:
            table.popitem(last=False)
        return got

    def has_room(self, mb: float = 0.0) -> bool:
        """Whether a mesh of about mb megabytes would be kept without dropping another (so that a
        batch's whole-area meshes are not rebuilt order after order when they do not all fit)."""
        return len(self._meshes) < self.max_meshes and self.mesh_mb + mb <= self.max_mesh_mb

    def has_mesh(self, key) -> bool:
        """Whether the mesh of key is kept (a search on it costs no triangulation)."""
        return key is not None and key in self._meshes

    def mesh(self, key, build):
        """The mesh of key, built by build() when it is not kept (then kept, within the bounds)."""
        m = self._meshes.get(key)
        if m is not None:
            self._meshes.move_to_end(key)
            self.hits += 1
            return m
        self.misses += 1
        m = build()
        size = mesh_size_mb(m)
        if size <= self.max_mesh_mb and self.max_meshes > 0:
            self._meshes[key] = m
            self._mesh_mb[key] = size
            while len(self._meshes) > self.max_meshes or sum(self._mesh_mb.values()) > self.max_mesh_mb:
                old, _ = self._meshes.popitem(last=False)
                self._mesh_mb.pop(old, None)
        return m

    @property
    def meshes_kept(self) -> int:
        return len(self._meshes)

    @property
    def mesh_mb(self) -> float:
        return float(sum(self._mesh_mb.values()))
