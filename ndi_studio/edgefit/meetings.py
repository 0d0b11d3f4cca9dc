"""Passes split where they meet (beyond the paper): on converging and diverging edges
no pass crosses another.

Where the part narrows, passes kept parallel to their own edge (spacing mode
"edges") or to the middle curve ("middle") close in on one another and, past the
point where they meet, cross (on a taper at twice the edge angle). An engineer ends
one of the two where they meet: the other runs on, and the strip of the one that ended
is its strip from there. This is done on the sampled pieces of a segment's passes,
in its scan plane (v1 along the passes, v2 across; mm):

1. Every pass's v2 is read as a function of v1 on a 1 mm grid (NaN where it has no
   piece). The sweep starts at the station where the most passes are present and
   in order across the part, and runs from there towards +v1, then towards −v1.
2. At each station, two neighbouring passes present there (in their order across
   the part, pass 1 next to E1) *meet* when the gap between them in v2 falls to
   ``meet_gap_mm`` or below (crossed passes have a negative gap). One of the two then
   ends there, for the rest of that sweep: never an edge pass (the first and the last
   follow the part's edges) while an inner one is there, else the one whose other
   neighbour is nearer, so that the gap it leaves is the smaller (ties: the higher
   index); where the two edge passes meet (a tip), the one with less of the sweep left
   beyond ends (ties: the higher index).
3. Each pass keeps its points between the stations where it ends in either sweep;
   pieces left without an inspecting move are dropped.

On a part whose passes never meet nothing changes.
"""

from __future__ import annotations

import numpy as np

from ..types import Pass

#: neighbouring passes this close across the part (mm) have met: the footprints overlap
#: by w − this, and the outer neighbour of the one that ends covers up to it
MEET_GAP_MM = 1.0
#: the sweep's station step along v1, mm
STEP_MM = 1.0


def _profiles(pieces: list[list[Pass]], origin: np.ndarray, v1: np.ndarray, v2: np.ndarray,
              grid: np.ndarray) -> np.ndarray:
    """(N, G) v2 of each pass at the grid's v1 stations (NaN where it has no piece)."""
    out = np.full((len(pieces), len(grid)), np.nan)
    for i, pcs in enumerate(pieces):
        for p in pcs:
            if len(p) < 2:
                continue
            q = p.points - origin
            x, y = q @ v1, q @ v2
            order = np.argsort(x, kind="stable")
            x, y = x[order], y[order]
            inside = (grid >= x[0]) & (grid <= x[-1])
            out[i, inside] = np.interp(grid[inside], x, y)
    return out


def _sweep(Y: np.ndarray, start: int, stop: int, step: int, meet_gap: float) -> np.ndarray:
    """(N,) the grid index where each pass ends sweeping from ``start`` to ``stop``
    (exclusive) by ``step``; ``stop`` for a pass that never ends."""
    n = Y.shape[0]
    ended = np.full(n, stop, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    for g in range(start, stop, step):
        while True:
            here = np.flatnonzero(alive & np.isfinite(Y[:, g]))
            if len(here) < 2:
                break
            y = Y[here, g]
            gaps = np.diff(y)
            bad = np.flatnonzero(gaps <= meet_gap)
            if not len(bad):
                break
            k = int(bad[0])
            a, b = int(here[k]), int(here[k + 1])
            # the outer gaps: of a to its neighbour below, of b to its neighbour above
            ga = float(y[k] - y[k - 1]) if k > 0 else np.inf
            gb = float(y[k + 2] - y[k + 1]) if k + 2 < len(here) else np.inf
            if a == 0 and b == n - 1:
                # the two edge passes meet (a tip narrower than two passes): the one with
                # less of it left beyond ends, the other follows its edge on
                rest_a, rest_b = (int(np.isfinite(Y[i, g::step]).sum()) for i in (a, b))
                drop = a if rest_a < rest_b else b
            elif a == 0:
                drop = b
            elif b == n - 1:
                drop = a
            else:
                drop = a if ga < gb else b
            alive[drop] = False
            ended[drop] = g
    return ended


def split_where_they_meet(pieces: list[list[Pass]], origin, v1, v2,
                          meet_gap_mm: float = MEET_GAP_MM) -> tuple[list[list[Pass]], int]:
    """The passes' pieces (per pass, pass 1 next to E1, all along +v1) with each pass
    ended where it meets its neighbour (module docstring); and how many pieces were
    shortened or dropped. ``origin``, ``v1``, ``v2``: the segment's scan frame (mm, unit)."""
    origin, v1, v2 = (np.asarray(a, dtype=float) for a in (origin, v1, v2))
    n = len(pieces)
    if n < 2:
        return pieces, 0
    xs = [(p.points - origin) @ v1 for pcs in pieces for p in pcs if len(p)]
    if not xs:
        return pieces, 0
    lo = min(float(x.min()) for x in xs)
    hi = max(float(x.max()) for x in xs)
    grid = np.arange(lo, hi + STEP_MM, STEP_MM)
    Y = _profiles(pieces, origin, v1, v2, grid)
    present = np.isfinite(Y)
    # the start: most passes present, and none of them met there
    count = present.sum(axis=0)
    # at each station, the gap of every present pass to the nearest present one before it
    rows = np.where(present, np.arange(n)[:, None], -1)
    before = np.maximum.accumulate(rows, axis=0)[:-1]            # (N − 1, G): last present row ≤ i − 1
    cols = np.broadcast_to(np.arange(len(grid)), before.shape)
    prev_y = np.where(before >= 0, Y[np.maximum(before, 0), cols], np.nan)
    with np.errstate(invalid="ignore"):
        met = present[1:] & (before >= 0) & ~(Y[1:] - prev_y > meet_gap_mm)
    order_ok = ~met.any(axis=0)
    score = count * 2 + order_ok
    best = np.flatnonzero(score == score.max())
    start = int(best[len(best) // 2])
    end_hi = _sweep(Y, start, len(grid), 1, meet_gap_mm)
    end_lo = _sweep(Y, start, -1, -1, meet_gap_mm)
    out: list[list[Pass]] = []
    changed = 0
    for i, pcs in enumerate(pieces):
        x_lo = grid[end_lo[i]] if end_lo[i] >= 0 else -np.inf
        x_hi = grid[end_hi[i]] if end_hi[i] < len(grid) else np.inf
        kept = []
        for p in pcs:
            x = (p.points - origin) @ v1
            keep = (x >= x_lo) & (x <= x_hi)
            if keep.all():
                kept.append(p)
                continue
            changed += 1
            idx = np.flatnonzero(keep)
            if len(idx) < 2:
                continue
            a, b = int(idx[0]), int(idx[-1]) + 1
            q = p.like(p.points[a:b].copy(), p.quats[a:b].copy(), p.scan[a:b].copy())
            if (q.scan[:-1] & q.scan[1:]).any():
                kept.append(q)
        out.append(kept)
    return out, changed
