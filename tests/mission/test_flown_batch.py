"""The batched clearance tests of flown.Obstacles (pieces_ok, path_distances, path_enters; issue
16: one STRtree query per path instead of one per piece) answer exactly what the per-piece tests
answer, piece by piece: the builder's "never closer to a building" rests on them."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from groundplanner.mission.flown import Obstacles

from .test_reduce_fast import _city   # the same random city of boxes
from groundplanner.scenario.model import Building


def _path(rng, n):
    """A random walk through the city with repeated points (a point in plan) and height steps."""
    steps = np.column_stack([rng.normal(0, 6, (n, 2)), rng.normal(0, 2, n)])
    steps[rng.random(n) < 0.1, :2] = 0.0
    return np.array([200.0, 200.0, 35.0]) + np.cumsum(steps, axis=0)


def _ref_path_distances(ob, path, within):
    """The per-piece loop the builder used before (Obstacles.piece_distances piece by piece)."""
    out: dict[int, float] = {}
    for p0, p1 in zip(path[:-1], path[1:]):
        for i, d in ob.piece_distances(p0, p1, within).items():
            if d < out.get(i, math.inf):
                out[i] = d
    return out


def _ref_path_enters(ob, path, within):
    out = set()
    for p0, p1 in zip(path[:-1], path[1:]):
        g = ob.piece_geom(p0, p1)
        for i in ob.relevant(ob.near(g, within), min(float(p0[2]), float(p1[2]))):
            if shapely.intersects(ob.shrunk[i], g):
                out.add(int(i))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_batched_path_tests_equal_the_per_piece_tests(seed):
    rng = np.random.default_rng(500 + seed)
    area = box(20, 20, 380, 380).difference(box(150, 150, 170, 420))
    ob = Obstacles.of(_city(rng, 40), clearance_h_m=float(rng.choice([0.0, 3.0, 6.0])), clearance_v_m=2.0,
                      allowed=area if seed % 2 else None)
    path = _path(rng, 400)
    within = 9.0
    want = _ref_path_distances(ob, path, within)
    got = ob.path_distances(path, within)
    assert want and got == want and list(got) == list(want)     # same values, same key order
    assert ob.path_enters(path, within) == _ref_path_enters(ob, path, within)
    ids = rng.choice(40, size=10, replace=False)
    required = {int(i): (None if k % 3 == 0 else float(rng.uniform(-1, 8))) for k, i in enumerate(ids)}
    ok = np.array([ob.piece_ok(p0, p1, required, within) for p0, p1 in zip(path[:-1], path[1:])])
    assert 0 < ok.sum() < len(ok)                                # both outcomes occur
    assert np.array_equal(ob.pieces_ok(path[:-1], path[1:], required, within), ok)
    # a default requirement for the buildings the map does not list (turns' strict test)
    strict = np.array([ob.piece_ok(p0, p1, {int(i): required.get(int(i), 7.5) for i in range(40)}, within)
                       for p0, p1 in zip(path[:-1], path[1:])])
    assert np.array_equal(ob.pieces_ok(path[:-1], path[1:], required, within, default_m=7.5), strict)


def test_single_point_and_empty_paths():
    ob = Obstacles.of([Building(id="b", footprint=box(0, 0, 10, 10), height_m=30.0)], 5.0, 2.0)
    p = np.array([[12.0, 5.0, 10.0]])
    assert ob.path_distances(p, 9.0) == {0: pytest.approx(2.0)}
    assert ob.path_enters(p, 9.0) == set()
    assert ob.pieces_ok(np.zeros((0, 3)), np.zeros((0, 3)), {}, 9.0).shape == (0,)
    # a vertical piece over the roof's edge: a point in plan, 2 m from the footprint
    assert not ob.pieces_ok(np.array([12.0, 5.0, 10.0]), np.array([[12.0, 5.0, 20.0]]), {}, 9.0)[0]
    assert ob.pieces_ok(np.array([12.0, 5.0, 40.0]), np.array([[12.0, 5.0, 45.0]]), {}, 9.0)[0]   # above it


def test_planned_track_distance_is_the_line_strings():
    """turns._Planned (an STRtree of the track's pieces) gives exactly LineString.distance, the
    figure the fillet's deviation bound is compared with (repeated vertices included)."""
    from shapely.geometry import LineString, Point

    from groundplanner.mission.turns import _Planned

    rng = np.random.default_rng(11)
    P = np.column_stack([np.cumsum(rng.normal(0, 1, (3000, 2)), axis=0), np.zeros(3000)])
    P[100] = P[99]
    Q = P[rng.integers(0, 3000, 500), :2] + rng.normal(0, 3, (500, 2))
    want = np.array([LineString(P[:, :2]).distance(Point(*q)) for q in Q])
    assert np.array_equal(_Planned(P).distance(Q), want)


def test_circumcircles_are_the_scalar_ones():
    """simplify._circumcircles (every vertex at once) gives _circumcircle's floats exactly, so
    find_arcs finds the same arcs (collinear runs and true arcs both present)."""
    from groundplanner.mission.simplify import _circumcircle, _circumcircles

    rng = np.random.default_rng(3)
    t = np.linspace(0, 3, 200)
    P = np.column_stack([40 * np.cos(t), 40 * np.sin(t), np.full(200, 30.0)])
    P[50:80] = np.column_stack([np.linspace(0, 30, 30), np.zeros(30), np.full(30, 30.0)])   # straight
    P[120:] += rng.normal(0, 0.5, (80, 3))
    got = _circumcircles(P)
    want = [None] + [_circumcircle(P[k - 1, :2], P[k, :2], P[k + 1, :2]) for k in range(1, 199)] + [None]
    assert got == want
    assert any(w is None for w in want[1:-1]) and any(w is not None for w in want)


def test_distinct_equals_the_point_by_point_filter():
    """build._distinct (runs of distinct points taken whole) keeps the points and departure
    sources the point-by-point filter kept, with repeats, near-repeats and None sources."""
    from groundplanner.mission.build import _distinct

    rng = np.random.default_rng(5)
    C = np.cumsum(rng.normal(0, 1, (500, 3)), axis=0)
    rep = rng.random(500) < 0.15
    for k in np.flatnonzero(rep)[1:]:
        C[k] = C[k - 1] + rng.normal(0, 3e-7, 3)          # within 1e-6 of the previous (mostly)
    src = [None if rng.random() < 0.1 else k for k in range(500)]
    kc, ks, dep = [C[0]], [src[0]], [src[0]]
    for k in range(1, len(C)):
        if np.linalg.norm(C[k] - kc[-1]) > 1e-6:
            kc.append(C[k])
            ks.append(src[k])
            dep.append(src[k])
        elif src[k] is not None:
            dep[-1] = src[k]
    kept, dep2 = _distinct(C, src)
    assert [src[k] for k in kept] == ks and dep2 == dep
    assert np.array_equal(C[kept], np.array(kc)) and len(kept) < 480


def _find_arcs_one_by_one(P, frozen):
    """find_arcs as it was before arc_starts: every vertex tried in turn."""
    import math

    from groundplanner.mission.simplify import ARC_MIN_POINTS, _circumcircles

    n, arcs, circles, k = len(P), [], _circumcircles(P), 1
    while k < n - 1:
        cc = circles[k]
        if cc is None or cc[2] > 1e5:
            k += 1
            continue
        i, j = k - 1, k + 1
        cx, cy, r, turn = cc
        while j + 1 < n:
            nxt = circles[j]
            if nxt is None or nxt[3] != turn:
                break
            tol = 1e-3 * max(1.0, r)
            if math.hypot(nxt[0] - cx, nxt[1] - cy) > tol or abs(nxt[2] - r) > tol:
                break
            j += 1
        flat = np.ptp(P[i:j + 1, 2]) <= 1e-3
        if j - i + 1 >= ARC_MIN_POINTS and flat and not any(q in frozen for q in range(i, j + 1)):
            arcs.append((i, j, cx, cy, r, turn))
            k = j + 1
        else:
            k += 1
    return arcs


@pytest.mark.parametrize("seed", range(6))
def test_find_arcs_from_its_start_vertices_equals_every_vertex_tried(seed):
    """find_arcs only tries the vertices arc_starts (vectorised, relaxed tolerance) names: the
    same arcs as trying every vertex, on routes with arcs (adjacent, climbing, with frozen
    vertices inside), circles within and just beyond the tolerance, and straight runs."""
    from groundplanner.mission.simplify import find_arcs

    from .test_reduce_fast import _route

    rng = np.random.default_rng(600 + seed)
    P, _ = _route(rng, 500)
    t = np.linspace(0, 2.5, 60)
    r = 30.0 * (1 + rng.choice([0.0, 0.9e-3, 1.1e-3], 60) * rng.choice([-1, 1], 60))   # at the tolerance
    ring = np.column_stack([500 + r * np.cos(t), r * np.sin(t), np.full(60, 40.0)])
    # a spiral whose consecutive circles differ by 0.93 - 1.0 (and a bit over) of the tolerance
    k = np.arange(80)
    spirals = [np.column_stack([(30 + e * k) * np.cos(0.05 * k), (30 + e * k) * np.sin(0.05 * k) - 300,
                                np.full(80, 40.0)]) for e in (0.03, 0.0303)]
    # a curve climbing slowly: level over 4 points, not over the whole curve; one climbing fast
    climbs = [ring + np.column_stack([np.zeros((60, 2)), dz * np.arange(60)]) + [0, 200, 0] for dz in (2e-4, 0.05)]
    P = np.vstack([P, ring, ring[::-1] + [0, 0, rng.choice([0.0, 5e-4, 0.01])], *spirals, *climbs])
    frozen = {int(i) for i in rng.choice(len(P), size=int(rng.integers(0, 8)), replace=False)}
    want = _find_arcs_one_by_one(P, frozen)
    assert len(want) >= 2
    assert find_arcs(P, frozen) == want
