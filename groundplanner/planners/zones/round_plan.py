"""The certified round offset (issue 20): the shortest route round the true round offset O_R of
each footprint, within a certified tolerance, and, when only a route short enough to beat the
best zone matters (``zones.LengthBound``), a cheap proof that a zone cannot.

``exact_round`` is the engine (``zones._exact`` calls it for ``offset="round"``): lower scenes
INSIDE O_R (shapely's inscribed round buffers) give lower bounds of the shortest route L* round
O_R, upper scenes CONTAINING it (circumscribed buffers, ``geometry.buffer_footprint``) a route
that keeps the clearance, refined lazily near the routes until upper <= (1 + tol) x lower.

With a length bound B (the longest route with which the zone could still win, or the larger of
it and the next lower zone's: ``LengthBound.search_m``), the first lower scene is searched for a
route of at most B only, inside the ellipse of foci start, goal and string length B (every
shorter route lies there: a mesh of the ellipse instead of the city, and a search pruned at B).
No lower route within B proves L* > B (the lower scene lies inside O_R). A lower route longer
than ``stop_m`` (the zone's own core_max) at any round proves L* above it: the zone cannot win,
and the refinement stops there with that lower bound, a fact a lower zone (a superset of the
buildings, so a route at least as long) can be ruled out by. Only zones whose lower route stays
short enough are certified, the same way as without the bound.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
import shapely

from .geometry import OFFSET_TOLERANCE_PCT, OffsetCache, PlanarPath, _round_scale, buffer_footprint
from .heights import ZoneObstacles
from .navmesh import DistanceLowerBound, MeshTiles, ShrinkingScenes

REFINE_QUAD_SEGS = 12   # segments per quarter circle of a refined obstacle (doubled when that is not enough)
REFINE_MAX_QUAD_SEGS = 96
REFINE_ROUNDS = 6       # global solves of the lower scene at most
COARSE_QUAD_SEGS = 2    # segments per quarter of the obstacles not (yet) refined
REFINE_REACH = 3.0      # obstacles within this many clearances of a route are refined
CORRIDOR_REACH = 6.0    # the upper route is searched (and the obstacles refined) within this many
#                         clearances of the lower one (3: a third round at 10,000 buildings; 6: two)
GUIDES_KEPT = 2         # first-search bounds of the zones searched last kept per scene cache (``Guides``)
GUIDE_MIN_SHARE = 0.8   # a guide avoiding fewer than this share of a zone's buildings is not tried (``Guides.pick``)


#: the offsets of footprints built by ``_exact_round``, kept between zones (and orders) of a process
OFFSETS = OffsetCache()


_TILES: dict = {}   # (the area's WKB, obstacles it was tiled for) -> MeshTiles, the last two areas


def mesh_tiles(area, n_obstacles: int) -> MeshTiles:
    """The ``navmesh.MeshTiles`` of this flight area (one per area and building count in a
    process: the zones of a plan, the orders of a batch worker on one scene)."""
    key = (area.wkb, int(n_obstacles))
    t = _TILES.get(key)
    if t is None:
        while len(_TILES) >= 2:
            _TILES.pop(next(iter(_TILES)))
        t = _TILES[key] = MeshTiles(area, int(n_obstacles))
    return t


def _refined(foot, R: float, q: int, coarse) -> tuple:
    """((upper, lower, q), nested) of a refined obstacle: its circumscribed and inscribed round
    offsets at q segments per quarter, and whether the inscribed one covers the coarse one."""
    lower = foot.buffer(R, quad_segs=q)
    return (buffer_footprint(foot, R, quad_segs=q), lower, q), bool(lower.buffer(1e-9 * max(1.0, R)).covers(coarse))


def _ellipse(s, g, length_m: float, n: int = 64):
    """Polygon CONTAINING the ellipse of foci s, g and string length length_m: every path from s
    to g of at most that length lies inside (a circumscribed n-gon of the circle, mapped)."""
    s, g = np.asarray(s, float), np.asarray(g, float)
    c = 0.5 * (s + g)
    d = float(np.hypot(*(g - s)))
    a = 0.5 * length_m
    b = math.sqrt(max(a * a - 0.25 * d * d, 0.0))
    u = (g - s) / d if d > 0 else np.array([1.0, 0.0])
    v = np.array([-u[1], u[0]])
    t = np.arange(n) * 2.0 * math.pi / n
    k = 1.0 / math.cos(math.pi / n) * (1.0 + 1e-9)
    x, y = k * a * np.cos(t), k * max(b, 1e-6) * np.sin(t)
    return shapely.Polygon(c + np.outer(x, u) + np.outer(y, v))


@dataclass(frozen=True)
class ZoneGuide:
    """The distance bounds of a zone's first lower search (``navmesh.DistanceLowerBound``) and what
    its free space was: the coarse inscribed offsets (COARSE_QUAD_SEGS) of ``raw`` grown by
    ``clearance_m``, the circles ``circles``, in ``region``. A zone whose first lower free space
    lies inside it (a superset of those footprints at the same clearance, the same circles, a
    region it covers) can be searched guided by it (``ShrinkingScenes(guide=...)``)."""

    bounds: DistanceLowerBound
    raw: tuple
    raw_ids: frozenset
    clearance_m: float
    circles: bytes
    region: object

    def holds(self, raw_ids: frozenset, clearance_m: float, circles: bytes, region) -> bool:
        """Whether the free space of those coarse inscribed offsets in region lies inside this one's."""
        return (self.clearance_m == clearance_m and self.circles == circles and self.raw_ids <= raw_ids
                and bool(self.region.covers(region)))


class Guides:
    """The ``ZoneGuide`` of the last GUIDES_KEPT round zones a process searched over one scene
    (``guides_for``): a lower zone of a scene without no-fly zones avoids every building a higher
    one does, so its first lower free space lies inside the higher zone's, and the higher zone's
    distance bounds guide its first search (docs/zones.md section 4, "Guided first searches")."""

    def __init__(self):
        self.kept: list[ZoneGuide] = []

    def pick(self, start, goal, raw_ids, clearance_m, circles, region) -> ZoneGuide | None:
        """The guide holding this free space with the longest route (the closest zone above), anchored at start or goal.

        Not one that avoids fewer than GUIDE_MIN_SHARE of this zone's buildings: its distances
        are too far below this zone's to guide a search (the 22 m probe of the 10,000-building
        city, 3,250 buildings, for the 6 m and 8 m zones, 9,800 and 9,400: it gave up either way,
        after 0.2-0.3 s; the guides that served avoided 89-99 % of their zone's buildings). Which
        guide, or none, changes the work, not the routes."""
        best = None
        for gd in self.kept:
            b = gd.bounds
            if not any(np.allclose(b.s, p, rtol=0.0, atol=b.tol) for p in (start, goal)):
                continue
            if len(gd.raw_ids) < GUIDE_MIN_SHARE * len(raw_ids):
                continue
            if (best is None or b.length_m > best.bounds.length_m) and gd.holds(raw_ids, clearance_m, circles, region):
                best = gd
        return best

    def add(self, guide: ZoneGuide) -> None:
        self.kept.append(guide)
        del self.kept[:-GUIDES_KEPT]


_GUIDES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def guides_for(cache) -> Guides | None:
    """The ``Guides`` of a scene cache (``cache.SceneCache``: one per plan, or per batch worker and
    scene), None without one. Process-local: a forked second process starts with its own."""
    if cache is None:
        return None
    got = _GUIDES.get(cache)
    if got is None:
        got = _GUIDES[cache] = Guides()
    return got


@dataclass(frozen=True)
class RoundResult:
    """What ``exact_round`` proved. ``path``: the certified route (None when there is none or the
    zone was proved out). ``lower_m``: with no path, a lower bound of L* the search reached above
    ``stop_m`` (the zone cannot win), or None: no route at all, or none of at most the bound."""

    path: PlanarPath | None
    lower_m: float | None = None


def _cut(area, start, goal, length_m: float):
    """area cut to the ellipse holding every route of at most length_m, or area when that
    leaves no single polygon holding the start (then nothing is cut)."""
    cut = shapely.intersection(area, _ellipse(start, goal, length_m))
    if cut.geom_type == "MultiPolygon":   # (a holed or non-convex area: the piece with the start)
        cut = next((q for q in cut.geoms if q.covers(shapely.Point(start))), cut)
    return cut if cut.geom_type == "Polygon" and not cut.is_empty else area


def exact_round(start, goal, obs: ZoneObstacles, area, circle_polys, *, bound_m: float | None = None,
                stop_m: float | None = None, upper_m: float | None = None,
                guides: Guides | None = None) -> RoundResult:
    """Shortest path round the circumscribed round offset (``geometry.buffer_footprint``), refined
    lazily and certified against the true round offset O_R of radius R = obs.clearance_m.

    Two scenes: a LOWER one whose obstacles lie inside O_R (shapely's inscribed round buffers of
    radius R: REFINE_QUAD_SEGS segments per quarter for the obstacles refined so far,
    COARSE_QUAD_SEGS - few vertices - elsewhere), solved over the whole area, so its route is no
    longer than the shortest route L* round O_R; and an UPPER one whose obstacles contain O_R
    (circumscribed round offsets, as fine), so its route keeps the clearance. The upper route need
    not be the shortest, only feasible and within the tolerance of the lower bound, so it is
    searched in the corridor within CORRIDOR_REACH x R of the lower route, whose obstacles are all
    refined (a small mesh; the whole area only when the corridor has no route). Each round: the
    global lower route, the obstacles within REFINE_REACH x R of it refined, the upper route in
    its corridor; done when upper <= (1 + OFFSET_TOLERANCE_PCT / 100) x lower, which bounds the
    upper route's excess over L*. Else the obstacles near either route are refined (their
    segments doubled when none is new) and the lower scene solved again, inside the ellipse of
    the upper route's length (every route shorter than it lies there). The certified excess (the
    gap) is in the path's stats, ``offset_gap_pct``, with the rounds and the number of obstacles
    refined; after REFINE_ROUNDS the route is returned with the gap reached (reported, whatever
    it is).

    ``bound_m``: only a route of at most that length is wanted. "Whole area" is then the area cut
    to the ellipse of string length bound_m (``_cut``), the lower searches are pruned at it, and
    no lower route within it gives ``RoundResult(None)``: L* > bound_m. ``stop_m`` (<= bound_m):
    a lower route longer than that ends the search with ``RoundResult(None, its length)``, L* at
    least that long. A route found within the bound is the one found without it (the same lower
    routes, exact in a region holding every route that short; the upper corridor cut to it too).

    ``upper_m``: a length L* cannot exceed (a lower zone's certified route between the same
    points: it avoids a superset of the round offsets), so the lower searches are pruned at it
    and "whole area" is the ellipse of (1 + tol) x upper_m (where every route certified within
    the tolerance of one at most upper_m long lies); should that find no lower route (rounding),
    the search runs again without it.

    ``guides`` (``guides_for(cache)``): the first lower search is guided by the bounds of a higher
    zone's first lower search whose free space holds this one's, when one is kept there, and
    this zone's own (its first search's) are kept there for the zones below."""
    if upper_m is not None and math.isfinite(upper_m) and (bound_m is None or upper_m < bound_m):
        tol = OFFSET_TOLERANCE_PCT / 100.0
        res = _exact_round(start, goal, obs, area, circle_polys, stop_m=stop_m, _cap_m=float(upper_m),
                           bound_m=min((1.0 + tol) * float(upper_m) + 1e-6, math.inf if bound_m is None else bound_m),
                           guides=guides)
        # (a lower route above stop_m is a proof wherever it was searched; no route within the
        # smaller region is none)
        if res.path is not None or (res.lower_m is not None and stop_m is not None and res.lower_m > stop_m):
            return res
    return _exact_round(start, goal, obs, area, circle_polys, bound_m=bound_m, stop_m=stop_m, guides=guides)


def _exact_round(start, goal, obs: ZoneObstacles, area, circle_polys, *, bound_m: float | None = None,
                 stop_m: float | None = None, _cap_m: float | None = None,
                 guides: Guides | None = None) -> RoundResult:
    """``exact_round``'s rounds; ``_cap_m`` (<= bound_m): the lower searches pruned at it."""
    R = float(obs.clearance_m)
    raw = list(obs.footprints)
    n = len(raw)
    q = REFINE_QUAD_SEGS
    whole = area if bound_m is None or not math.isfinite(bound_m) else _cut(area, start, goal, bound_m)
    lower_coarse = OFFSETS.many(raw, ("lower", R, COARSE_QUAD_SEGS), lambda fs: list(
        shapely.buffer(np.array(fs, dtype=object), R, quad_segs=COARSE_QUAD_SEGS)))
    lower_circles = [shapely.Point(cx, cy).buffer(r, quad_segs=16) for cx, cy, r in obs.circles]
    tree = shapely.STRtree(np.array(raw, dtype=object))
    # every upper polygon lies within R x reach_scale of its footprint (circumscribed, q >= 2)
    reach_scale = 1.01 * _round_scale(COARSE_QUAD_SEGS)
    circ_tree = shapely.STRtree(np.array(circle_polys, dtype=object)) if circle_polys else None
    tol = OFFSET_TOLERANCE_PCT / 100.0
    refined: dict[int, tuple] = {}   # obstacle -> (upper, lower) polygons at q segments per quarter, q
    # the lower scenes after the first lie inside it while every refined lower polygon covers its
    # coarse one (navmesh.ShrinkingScenes then guides their searches by the first's distances)
    nested: dict[int, bool] = {}
    guide = None
    if guides is not None:
        raw_ids = frozenset(map(id, raw))
        circles_key = np.asarray(obs.circles, float).tobytes()
        guide = guides.pick(start, goal, raw_ids, R, circles_key, whole)
    lower_scenes = ShrinkingScenes(start, goal, reach_m=1.5 * R, guide=None if guide is None else guide.bounds)
    # the lower scenes' meshes by fixed tiles of the area, kept between rounds and zones
    tiles = mesh_tiles(area, len(obs.kept) + len(obs.ignored) or n)

    def near(path, reach_m) -> set:
        """Obstacles whose upper polygon may come within reach_m of the path."""
        if path is None:
            return set()
        # segment by segment: the tree tests what each segment's box meets (the line's box, the
        # whole city for a diagonal route, sent every footprint to GEOS's distance test); the
        # union over the segments is the same set
        v = np.asarray(path.vertices, float)
        segs = shapely.linestrings(np.stack([v[:-1], v[1:]], axis=1)) if len(v) > 1 else [shapely.Point(v[0])]
        return {int(k) for k in np.unique(tree.query(segs, predicate="dwithin",
                                                     distance=reach_m + reach_scale * R)[1])}

    def refine(idx) -> None:
        for i in idx:
            if i not in refined or refined[i][2] != q:
                refined[i], nested[i] = OFFSETS.get(raw[i], ("refined", R, q),
                                                    lambda: _refined(raw[i], R, q, lower_coarse[i]))

    def within(polys, region):
        if region is area:
            return polys
        keep = shapely.intersects(np.array(polys, dtype=object), region)
        return [p for p, k in zip(polys, keep) if k]

    def upper_in_corridor(pl):
        corridor = shapely.intersection(whole, shapely.LineString(pl.vertices).buffer(CORRIDOR_REACH * R, 8))
        idx = near(pl, CORRIDOR_REACH * R)
        refine(idx)
        up = [refined[i][0] for i in sorted(idx)]
        if circ_tree is not None:
            up += [circle_polys[int(k)] for k in circ_tree.query(corridor, predicate="intersects")]
        if corridor.geom_type == "MultiPolygon":   # (a holed area can cut off pieces away from the route)
            corridor = next((q for q in corridor.geoms if q.covers(shapely.Point(start))), corridor)
        # (the upper scenes lie inside the first lower one too: circumscribed offsets contain O_R)
        if corridor.geom_type == "Polygon":
            pu = lower_scenes.solve(up, corridor, inside_first=True)
            if pu is not None:
                return pu
        # the corridor has no route (an upper offset closes a gap the lower one leaves): everywhere
        up = [refined[i][0] if i in refined else OFFSETS.get(
            raw[i], ("upper", R, COARSE_QUAD_SEGS), lambda: buffer_footprint(raw[i], R, quad_segs=COARSE_QUAD_SEGS))
              for i in range(n)] + circle_polys
        return lower_scenes.solve(within(up, whole), whole, inside_first=True)

    pu = pl = None
    rounds = 0
    region = whole
    for rounds in range(1, REFINE_ROUNDS + 1):
        lo_all = [refined[i][1] if i in refined else lower_coarse[i] for i in range(n)] + lower_circles
        inside = all(nested.values())
        cap = min((c for c in (bound_m, _cap_m, None if pu is None else pu.length_m) if c is not None),
                  default=None)
        # (every lower route of at most cap lies in region: the tiles meeting it serve)
        pl = lower_scenes.solve(lo_all, region, bound_m=cap, inside_first=inside, tiles=tiles)
        if rounds == 1 and guides is not None and lower_scenes.first is not None and not lower_scenes.first.guided:
            # (the coarse inscribed offsets of raw in whole: what a lower zone's first scene lies inside)
            guides.add(ZoneGuide(lower_scenes.first, tuple(raw), raw_ids, R, circles_key, whole))
        if pl is None and pu is not None and (bound_m is None or pu.length_m <= bound_m):
            # (cannot be: the upper route avoids the lower scene)
            pl = lower_scenes.solve(lo_all, whole, bound_m=bound_m, inside_first=inside, tiles=tiles)
        if pl is None:      # walled in even inside the round offset, or no route within the bound
            return RoundResult(None)
        if stop_m is not None and pl.length_m > stop_m:
            return RoundResult(None, float(pl.length_m))
        if pu is not None and pu.length_m <= (1.0 + tol) * pl.length_m:
            break
        new = near(pl, REFINE_REACH * R) - set(refined)
        cand = upper_in_corridor(pl)
        if cand is not None and (pu is None or cand.length_m < pu.length_m):
            pu = cand
        if pu is not None and pu.length_m <= (1.0 + tol) * pl.length_m:
            break
        if not new:   # the lower route passed refined obstacles only, and still the gap: finer arcs
            new = near(pu, REFINE_REACH * R) - set(refined)
            if not new:
                if q >= REFINE_MAX_QUAD_SEGS:
                    break
                q = min(2 * q, REFINE_MAX_QUAD_SEGS)
                new = set(refined)
            refine(new)
        if pu is not None and region is whole:
            region = shapely.intersection(whole, _ellipse(start, goal, pu.length_m))
            if region.geom_type != "Polygon":
                region = whole
    if pu is None:
        # no upper route in the region: none of at most bound_m either (every such route lies
        # there), so the zone cannot win; the lower route still bounds L*
        return RoundResult(None, None if bound_m is None or pl is None else float(pl.length_m))
    gap = max(0.0, pu.length_m / pl.length_m - 1.0) * 100.0 if pl is not None and pl.length_m > 0 else 0.0
    stats = dict(pu.stats, offset_rounds=rounds, offset_refined=len(refined), offset_quad_segs=q,
                 offset_guided_searches=lower_scenes.guided, offset_guide=lower_scenes.guide_use,
                 offset_gap_pct=gap, offset_lower_length_m=None if pl is None else pl.length_m)
    return RoundResult(PlanarPath(pu.vertices, pu.arcs, pu.engine, stats), None)
