"""The greedy collinear merge of ``simplify._reduce`` without its quadratic Python loop (issue 16 item 1).

``simplify._reduce`` grows each merged leg a -> b one vertex at a time and, for every candidate b,
measures every dropped vertex a < q < b against the segment a-b with a scalar Python call: on a
corridor route of 7,000 samples that is millions of calls (110 s of the 136 s `plan` at N = 1000).
``reduce_fast`` takes the same decisions in the same order - frozen vertex, distance > tol_m,
speed span > speed_tol, then the clearance test of the piece (``Obstacles.piece_ok``, the only
geometric predicate) - but evaluates them for a block of candidates b at once: the first three
with numpy (skipping the distances where a bound certifies the pass: the largest distance to the
last measured candidate plus the chain length since it - near-linear on dense routes), the
clearance with one batched shapely query (``pieces_ok``), so it returns the same chain (same points, spans, leg
speeds) and keeps the same "never closer to a building" guarantee, which rests on piece_ok and on
simplify_chain's fix passes, both unchanged. tests/mission/test_reduce_fast.py compares the two on
the bundled missions' chains and on random routes.

simplify_chain calls it (``simplify._reduce_blocks``); ``_reduce`` stays as the reference.
"""

from __future__ import annotations

import numpy as np

from .simplify import ChainPoint, SimplifiedChain, _arc_points, _leg_stats, find_arcs

_BLOCK = 256   # candidates b evaluated per numpy step (bounds memory at block x run length)
_CERT_MARGIN_M = 1e-9   # a certified pass keeps this much below tol_m (round-off of the bound)
_EXACT_GROUP = 32       # most candidates measured exactly per numpy step (where no certificate reaches)


def _seg_dist(X: np.ndarray, a: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Distance of points X (q, 3) to the segments a -> B[i] (b, 3): (b, q). Same formula as
    simplify._point_seg_dist (projection clamped to [0, 1], a degenerate segment is its end)."""
    d = B - a                                   # (b, 3)
    L2 = np.einsum("ij,ij->i", d, d)            # (b,)
    w = X - a                                   # (q, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (d @ w.T) / L2[:, None]             # (b, q)
    t = np.clip(t, 0.0, 1.0)
    t[L2 < 1e-18] = 0.0
    diff = w[None, :, :] - t[:, :, None] * d[:, None, :]
    return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))


def pieces_ok(obstacles, p0: np.ndarray, P1: np.ndarray, required_m: dict, within_m: float) -> np.ndarray:
    """Obstacles.piece_ok(p0, P1[i], required_m, within_m) for every row of P1 (n, 3), as (n,) bool:
    Obstacles.pieces_ok with one start point (one STRtree query and one vectorised shapely
    predicate per kind instead of n of each; same geometry, relevant buildings, required
    distances and allowed-region test; tests/mission/test_reduce_fast.py checks the two agree)."""
    return obstacles.pieces_ok(np.asarray(p0, float), P1, required_m, within_m)


def reduce_fast(P, v, L, frozen, pushed, radius_m, obstacles, required_m, tol_m, speed_tol,
                search, memo: dict | None = None) -> SimplifiedChain:
    """Drop-in replacement of simplify._reduce (same arguments, same result).

    memo: a dict shared by the calls of one simplify_chain (same P, v, L, obstacles and
    tolerances; only ``frozen`` and ``pushed`` change between them). The merge from a vertex a
    depends only on the entries a .. b_stop (the first candidate that failed, or the run's end):
    their positions, sources, spans and frozen flags. Each decision is stored under entry a with
    that window and reused when the window is the same in a later pass, so a fix pass that freezes
    one vertex re-merges only the run around it (the same chain as without memo, tested)."""
    n = len(P)
    Q = {k: pushed.get(k, P[k]) for k in range(n)}
    seq: list[tuple[np.ndarray, int | None, tuple[int, int]]] = []
    arcs = {a[0]: a for a in find_arcs(P, frozen | set(pushed))} if tol_m > 1e-6 else {}
    k = 0
    while k < n:
        a = arcs.get(k)
        if a is not None:
            i, j = a[0], a[1]
            spd, lo_v, hi_v = _leg_stats(v, L, i, j)
            if not (np.isfinite(spd) and hi_v - lo_v > speed_tol):
                seq.append((Q[i], i, (i, i)))
                for pt in _arc_points(P, a, tol_m):
                    seq.append((pt, None, (i, j)))
                k = j
                continue
        seq.append((Q[k], k, (k, k)))
        k += 1

    def in_range(e0, e1):
        lo = e0[1] if e0[1] is not None else e0[2][0]
        hi = e1[1] if e1[1] is not None else e1[2][1]
        return lo, max(hi, lo)

    m = len(seq)
    X = np.array([np.asarray(e[0], float) for e in seq]).reshape(m, 3)
    is_frozen = np.array([e[1] is not None and e[1] in frozen for e in seq], bool)
    lo_of = np.array([e[1] if e[1] is not None else e[2][0] for e in seq], np.int64)
    hi_of = np.array([e[1] if e[1] is not None else e[2][1] for e in seq], np.int64)
    v = np.asarray(v, float)
    L = np.asarray(L, float)
    ok_leg = np.isfinite(v) & (v > 0) & (L > 1e-9)
    v_lo = np.where(ok_leg, v, np.inf)
    v_hi = np.where(ok_leg, v, -np.inf)
    # first frozen seq index strictly after each position (m when none)
    nxt_frozen = np.full(m + 1, m, np.int64)
    for q in range(m - 1, -1, -1):
        nxt_frozen[q] = q if is_frozen[q] else nxt_frozen[q + 1]

    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    if memo is not None:
        # what a decision looked at, entry by entry; a trailing None stands for the chain's end
        cur = [(e[1], e[2], x, y, z, f) for e, (x, y, z), f in zip(seq, X.tolist(), is_frozen.tolist())]
        cur.append(None)
    keep = [0]
    a = 0
    while a < m - 1:
        if memo is not None:
            hit = memo.get(cur[a])
            if hit is not None and cur[a:a + len(hit[0])] == hit[0]:
                a += hit[1]
                keep.append(a)
                continue
        best = a + 1
        b_stop = None
        # candidates b = a+2 .. limit-1; a frozen vertex q stops the run at b = q + 1 (excluded)
        limit = min(m, int(nxt_frozen[a + 1]) + 1) if a + 1 < m else m
        lo = int(lo_of[a])
        rmin = np.minimum.accumulate(v_lo[lo:]) if lo < len(v_lo) else np.zeros(0)
        rmax = np.maximum.accumulate(v_hi[lo:]) if lo < len(v_hi) else np.zeros(0)
        b0 = a + 2
        stop = False
        # certificate: with M = the exact largest distance of the dropped vertices to a -> bp,
        # every a < q < b is within M + S(bp, b) of a -> b (S = length along the chain: moving
        # the end from bp to b moves the segment by |X[b] - X[bp]| <= S, and bp <= q < b lies
        # within S of X[b]); where that is below tol_m (less a round-off margin) no distance is
        # computed, elsewhere the exact distances are, so the decisions are unchanged
        bp, Mp = a + 1, 0.0
        while b0 < limit and not stop:
            # block size shrinks as the run grows: the distance array is block x run x 3
            b1 = min(limit, b0 + max(16, min(_BLOCK, 2_000_000 // (3 * (b0 - a)))))
            bs = np.arange(b0, b1)
            far = np.zeros(len(bs), bool)
            # exact distances only where the certificate of the last measured candidate does
            # not reach, a few candidates at a time, each measurement renewing the certificate
            # (measuring every uncertified candidate of the block at once was quadratic in the
            # run on dense routes: 70,000 samples at N = 10000), up to the first failure: the
            # candidates after it are never used
            j = 0
            group = 1
            while j < len(bs):
                reach = cum[bp] + (tol_m - _CERT_MARGIN_M) - Mp
                jc = max(j, int(np.searchsorted(cum[bs], reach, side="right")))
                # one candidate at a time while each certificate reaches past the next ones;
                # where it does not (tight runs), growing groups keep numpy's per-call cost down
                group = 1 if jc > j else min(2 * group, _EXACT_GROUP)
                j = jc
                if j >= len(bs):
                    break
                bt = bs[j:j + group]
                D = _seg_dist(X[a + 1:bt[-1]], X[a], X[bt])       # (len(bt), bt[-1] - a - 1)
                qidx = np.arange(a + 1, bt[-1])
                D[qidx[None, :] >= bt[:, None]] = 0.0             # only a < q < b counts
                Dmax = D.max(axis=1) if D.shape[1] else np.zeros(len(bt))
                f = Dmax > tol_m
                far[j:j + len(bt)] = f
                if f.any():
                    first_fail = int(np.argmax(f))
                    if first_fail:
                        bp, Mp = int(bt[first_fail - 1]), float(Dmax[first_fail - 1])
                    break
                bp, Mp = int(bt[-1]), float(Dmax[-1])
                j += len(bt)
            hi = np.maximum(hi_of[bs], lo)
            cnt = hi - lo                                         # legs lo .. hi-1
            vmin = np.full(len(bs), np.nan)
            vmax = np.full(len(bs), np.nan)
            has = (cnt > 0) & (len(rmin) > 0)
            if has.any():
                idx = np.minimum(cnt[has] - 1, len(rmin) - 1)
                mn, mx = rmin[idx], rmax[idx]
                fin = np.isfinite(mn)
                vmin[np.flatnonzero(has)[fin]] = mn[fin]
                vmax[np.flatnonzero(has)[fin]] = mx[fin]
            with np.errstate(invalid="ignore"):
                fast_bad = np.isfinite(vmin) & (vmax - vmin > speed_tol)
            bad = far | fast_bad
            first_bad = int(np.argmax(bad)) if bad.any() else len(bs)
            n_ok = first_bad
            if first_bad:
                clear = pieces_ok(obstacles, X[a], X[bs[:first_bad]], required_m, search)
                n_ok = int(np.argmin(clear)) if not clear.all() else first_bad
                if n_ok:
                    best = int(bs[n_ok - 1])
                if n_ok < first_bad:
                    stop = True
            if first_bad < len(bs):
                stop = True
            if stop:
                b_stop = int(bs[min(n_ok, first_bad)])
            b0 = b1
        if memo is not None:
            # no failure: the run ended at the frozen vertex limit - 1 or at the chain's end
            end = b_stop if b_stop is not None else limit - 1
            memo[cur[a]] = (cur[a:end + 1 + (end == m - 1)], best - a)
        keep.append(best)
        a = best
    pts = [ChainPoint(np.asarray(seq[idx][0], float), seq[idx][1], seq[idx][2]) for idx in keep]
    spans = []
    for t, idx in enumerate(keep):
        lo = seq[keep[t - 1]][2][0] if t > 0 else seq[idx][2][0]
        hi = seq[keep[t + 1]][2][1] if t + 1 < len(keep) else seq[idx][2][1]
        spans.append((min(lo, pts[t].span[0]), max(hi, pts[t].span[1])))
    pts = [ChainPoint(p.xyz, p.src, s) for p, s in zip(pts, spans)]
    speeds, ranges = [], []
    for t in range(len(keep) - 1):
        lo, hi = in_range(seq[keep[t]], seq[keep[t + 1]])
        spd, vmin, vmax = _leg_stats(v, L, lo, hi)
        speeds.append(spd)
        ranges.append((vmin, vmax))
    return SimplifiedChain(tuple(pts), np.asarray(speeds, float), tuple(ranges))
