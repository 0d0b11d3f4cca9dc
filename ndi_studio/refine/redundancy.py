"""Redundant pass point elimination (paper Sec. IV), checked by the coverage judge.

Units and frames: mm, robot base frame.

1. **Order** — the passes of a segment are ranked across the part (by the mean of
   their points along the segment's secondary axis v2, the index direction) and
   evaluated in binary-decomposition order of that rank: 0, 1, 1/2, 1/4, 3/4, 1/8,
   3/8, 5/8, 7/8, … of the way across (index round(f·(N − 1)), first occurrence
   kept), so the edge passes come first, then the middle one, and so on.
2. **Marking** (:func:`mark_redundant`) — on the :class:`~.scan_map.ScanMap`, a pass
   point whose footprint stays covered by the passes evaluated before it (uncovered
   vertex area ≤ ``tolerance_mm2``) is redundant: it keeps its place in the pass with
   ``scan`` false, so the robot skips ahead over it at transit speed. No pass and no
   point is removed. A kept point whose neighbours are both redundant would inspect
   nothing (a move inspects only between two scanning points), so one neighbour is
   kept with it.
3. **Verification** (:func:`restore_lost`) — a skipped point kills the two moves that
   touch it, which the per-point scan map only approximates, so the result is checked
   with the judge (:class:`~.pass_atlas.PassAtlas`, exact): every triangle the judge
   saw inspected before the marking and no longer does is lost; the move that brings
   back the most lost area is made to scan again (ties: earlier in the decomposition
   order), until nothing is lost. Coverage and edge coverage never drop.
4. **Prune** (:func:`prune_overlap`, after the coverage fill) — with the supplementary
   passes in, every scanning point whose moves inspect nothing that no other pass
   inspects becomes skip-ahead (exact, on the atlases), from the pass ends inwards.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..coverage import slerp_pairs
from ..geometry import true_runs
from ..types import Pass
from .pass_atlas import PassAtlas
from .scan_map import ScanMap


@dataclass(frozen=True)
class RedundancyParams:
    """tolerance_mm2: uncovered footprint area (mm², vertex-weighted) up to which a
    point still counts as covered (0: completely covered, as in the paper).
    prune_parts: before the prune after a fill, the moves within w + b of a scanning
    run's ends are split into this many (so a pass end can give way to a
    supplementary pass by d/prune_parts, not a whole move; 1: no split)."""

    tolerance_mm2: float = 0.0
    prune_parts: int = 1

    def to_dict(self) -> dict:
        return asdict(self)

    def check(self) -> None:
        if not (self.tolerance_mm2 >= 0 and math.isfinite(self.tolerance_mm2)):
            from ..errors import NdiError

            raise NdiError(f"redundancy tolerance must be zero or positive, got {self.tolerance_mm2}",
                           "use 0 (a point is redundant only if completely covered)")
        if not (isinstance(self.prune_parts, int) and 1 <= self.prune_parts <= 20):
            from ..errors import NdiError

            raise NdiError(f"redundancy prune_parts must be an integer from 1 to 20, got {self.prune_parts!r}",
                           "use the default (4)")


def binary_order(n: int) -> list[int]:
    """Binary-decomposition order of n items: 0, n−1, then the fractions 1/2, 1/4, 3/4,
    1/8, 3/8, … of the way across (index floor(f·(n−1) + 1/2)), each index once."""
    if n <= 0:
        return []
    if n == 1:
        return [0]
    out, seen = [0, n - 1], {0, n - 1}
    den = 2
    while len(out) < n:
        for num in range(1, den, 2):
            i = int(math.floor(num * (n - 1) / den + 0.5))
            if i not in seen:
                seen.add(i)
                out.append(i)
        if den > 4 * n:          # every index is hit once den ≥ n − 1; guard only
            out.extend(i for i in range(n) if i not in seen)
            break
        den *= 2
    return out


def across_ranks(passes: list[Pass], v2: np.ndarray, origin: np.ndarray | None = None) -> np.ndarray:
    """Pass indices sorted across the part: by the mean of their points along v2
    (stable, so ties keep run order)."""
    o = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    key = np.array([float(np.mean((p.points - o) @ v2)) if len(p) else 0.0 for p in passes])
    return np.argsort(key, kind="stable")


def decomposition_order(passes: list[Pass], v2: np.ndarray, origin: np.ndarray | None = None) -> list[int]:
    """Pass indices in the order redundancy evaluates them (module docstring, step 1)."""
    ranks = across_ranks(passes, v2, origin)
    return [int(ranks[i]) for i in binary_order(len(passes))]


@dataclass
class RedundancyReport:
    order: list[int]
    marked_points: int = 0
    restored_moves: int = 0
    skip_points: int = 0
    lost_area_before_restore_mm2: float = 0.0

    def to_dict(self) -> dict:
        return {"order": list(self.order), "marked_points": self.marked_points,
                "restored_moves": self.restored_moves, "skip_points": self.skip_points,
                "lost_area_before_restore_mm2": round(self.lost_area_before_restore_mm2, 3)}


def mark_redundant(scan_map: ScanMap, order: list[int], params: RedundancyParams | None = None) -> list[np.ndarray]:
    """Step 2: new scan flags per pass (index as in ``scan_map.passes``); the map's
    flags are updated as it goes."""
    prm = params or RedundancyParams()
    prm.check()
    V = len(scan_map.vertices)
    covered = np.zeros(V, dtype=bool)
    areas = scan_map.areas
    for k in order:
        p = scan_map.passes[k]
        n = len(p)
        s = p.scan.copy()
        fps = scan_map.marks[k]           # the vertices each point inspects
        lens = np.array([len(f) for f in fps], dtype=np.int64)
        if n and lens.sum():
            owner = np.repeat(np.arange(n), lens)
            ids = np.concatenate(fps)
            unc = np.bincount(owner, weights=np.where(covered[ids], 0.0, areas[ids]), minlength=n)
        else:
            unc = np.zeros(n)
        redundant = s & (unc <= prm.tolerance_mm2)
        new = s & ~redundant
        # a kept point needs a scanning neighbour, or it inspects nothing
        for i in np.flatnonzero(new):
            left = i > 0 and new[i - 1]
            right = i + 1 < n and new[i + 1]
            if not (left or right):
                if i + 1 < n and s[i + 1]:
                    new[i + 1] = True
                elif i > 0 and s[i - 1]:
                    new[i - 1] = True
        scan_map.set_scan(k, new)
        covered[scan_map.pass_union(k)] = True
    return [p.scan.copy() for p in scan_map.passes]


def restore_lost(atlases: list[PassAtlas], before: list[np.ndarray], after: list[np.ndarray],
                 areas: np.ndarray, order: list[int]) -> tuple[list[np.ndarray], int, float]:
    """Step 3: scan flags with every judge-inspected triangle of ``before`` inspected
    again; returns (flags, moves restored, area that had been lost, mm²)."""
    T = len(areas)
    cur = [np.asarray(s, dtype=bool).copy() for s in after]
    ids = [a.inspected_ids(s) for a, s in zip(atlases, cur)]
    count = np.zeros(T, dtype=np.int32)
    for i in ids:
        count[i] += 1
    was = np.zeros(T, dtype=bool)
    for a, s in zip(atlases, before):
        was[a.inspected_ids(s)] = True
    lost = was & (count == 0)
    lost_area = float(areas[lost].sum())
    rank = {k: r for r, k in enumerate(order)}
    restored = 0
    while lost.any():
        # gains of every killed move; then, best first (ties: earlier in the order),
        # restore each move whose lost triangles no move restored in this round claims
        cand = []
        for k, a in enumerate(atlases):
            killed = np.flatnonzero(PassAtlas.inspecting(before[k]) & ~PassAtlas.inspecting(cur[k]))
            for unit in a.units(killed):
                tri = a.unit_tris(unit)
                hit = tri[lost[tri]]
                if len(hit):
                    cand.append((-float(areas[hit].sum()), rank.get(k, len(order) + k), int(unit[0]), k, unit, hit))
        if not cand:            # cannot happen: every lost triangle had an inspecting move before
            break
        cand.sort(key=lambda c: c[:3])
        claimed = np.zeros(T, dtype=bool)
        touched = set()
        for _, _, _, k, unit, hit in cand:
            if claimed[hit].any():
                continue
            claimed[hit] = True
            cur[k][unit] = True
            cur[k][unit + 1] = True
            touched.add(k)
            restored += len(unit)
        for k in sorted(touched):
            new_ids = atlases[k].inspected_ids(cur[k])
            count[ids[k]] -= 1
            count[new_ids] += 1
            ids[k] = new_ids
        lost = was & (count == 0)
    return cur, restored, lost_area


def drop_isolated(scan: np.ndarray) -> np.ndarray:
    """Scan flags with scanning points that lie on no inspecting move set to false
    (they inspect nothing; the judge's figures do not change)."""
    s = np.asarray(scan, dtype=bool).copy()
    return s & ScanMap.active_points(s)


def prune_overlap(atlases: list[PassAtlas], scans: list[np.ndarray], order: list[int],
                  max_rounds: int = 3, ends_only: list[np.ndarray] | None = None) -> tuple[list[np.ndarray], int]:
    """Step 4, after the coverage fill: skip every scanning point whose moves inspect
    nothing that no other pass inspects (exact, on the judge's atlases), so the
    supplementary passes and the planned ones do not both scan the same strip.

    ``atlases``/``scans``: every pass of the segment(s), planned and supplementary;
    ``order``: the pass indices in the order their points are tried (the last pass of
    the redundancy order first, the supplementary passes last). Within a pass the points
    are tried from both ends of each scanning run inwards (a run shrinks before it is
    split). A point is skipped when every triangle its pass stops inspecting is still
    inspected by another pass, so coverage and edge coverage never change and the area
    inspected by two or more passes only shrinks. ``ends_only`` (per pass, a mask): those
    points are only skipped at the end of a scanning run, never to split one (the
    points :func:`densify_ends` put in: splitting runs between them would leave a row
    of short runs whose footprints just touch — the probe toggling every few mm).
    Returns (flags, points skipped)."""
    cur = [np.asarray(s, dtype=bool).copy() for s in scans]
    T = atlases[0].n_triangles if atlases else 0
    # per pass: how many of its inspecting moves inspect each triangle (the per-move
    # sets are computed once and cached by the atlas); across passes: how many passes
    mult: list[np.ndarray] = []
    count = np.zeros(T, dtype=np.int32)
    for a, s in zip(atlases, cur):
        m = np.zeros(T, dtype=np.int32)
        for j in np.flatnonzero(PassAtlas.inspecting(s)):
            m[a.move_tris[int(j)]] += 1
        mult.append(m)
        count += m > 0
    skipped = 0
    for _ in range(max_rounds):
        changed = False
        for k in order:
            a = atlases[k]
            n = len(cur[k])
            if n < 2:
                continue
            idx = np.arange(n)
            seq = np.argsort(np.minimum(idx, n - 1 - idx), kind="stable")
            for i in seq:
                if not cur[k][i]:
                    continue
                s = cur[k]
                if ends_only is not None and ends_only[k][i] and 0 < i < n - 1 and s[i - 1] and s[i + 1]:
                    continue
                killed = [j for j in (i - 1, i) if 0 <= j < n - 1 and s[j] and s[j + 1]]
                if killed:
                    tris = np.concatenate([a.move_tris[j] for j in killed])
                    u, c = np.unique(tris, return_counts=True)
                    lost = u[mult[k][u] == c]
                    if len(lost) and np.any(count[lost] < 2):
                        continue
                    np.subtract.at(mult[k], tris, 1)
                    count[lost] -= 1
                trial = s.copy()
                trial[i] = False
                trial = drop_isolated(trial)
                skipped += int(s.sum() - trial.sum())
                cur[k] = trial
                changed = True
        if not changed:
            break
    return cur, skipped


def densify_ends(p: Pass, reach_mm: float, parts: int) -> tuple[Pass, np.ndarray]:
    """Split every inspecting move that starts within ``reach_mm`` of either end of its
    scanning run into ``parts`` equal moves — points placed on the move as the judge
    sweeps it (positions linear, orientations slerped) — and the prune can then
    shorten a pass end by a fraction of the spacing d instead of a whole move. The
    pass inspects almost the same: the judge samples every 1 mm from each point, so
    the split moves are sampled at other positions (a few triangles at the footprint's
    edges may change; the prune is exact on the split pass). Returns the new pass and
    a mask of the inserted points. mm."""
    n = len(p)
    if n < 2 or parts < 2:
        return p.copy(), np.zeros(n, dtype=bool)
    insp = PassAtlas.inspecting(p.scan)
    L = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
    split = np.zeros(n - 1, dtype=bool)
    for a, b in true_runs(insp):
        c = np.cumsum(L[a:b])
        from_start = c - L[a:b]              # arc length before the move starts
        to_end = c[-1] - c                   # arc length after the move ends
        split[a:b] = (from_start < reach_mm) | (to_end < reach_mm)
    if not split.any():
        return p.copy(), np.zeros(n, dtype=bool)
    j = np.flatnonzero(split)
    t = np.tile(np.arange(1, parts) / parts, len(j))
    jj = np.repeat(j, parts - 1)
    pts = p.points[jj] + t[:, None] * (p.points[jj + 1] - p.points[jj])
    qs = slerp_pairs(p.quats[jj], p.quats[jj + 1], t)
    # merged in order: original point k, then the points inserted on move k
    key = np.concatenate([np.arange(n, dtype=float), jj + t])
    order = np.argsort(key, kind="stable")
    points = np.concatenate([p.points, pts])[order]
    quats = np.concatenate([p.quats, qs])[order]
    scan = np.concatenate([p.scan, np.ones(len(jj), dtype=bool)])[order]
    inserted = np.concatenate([np.zeros(n, dtype=bool), np.ones(len(jj), dtype=bool)])[order]
    return p.like(points, quats, scan), inserted


def drop_inserted_skips(p: Pass, inserted: np.ndarray) -> Pass:
    """Remove the inserted points (:func:`densify_ends`) that ended up skip-ahead,
    where that changes no inspecting move (a point is kept if its two neighbours both
    scan: removing it would join them into a move that inspects). No inspecting move
    changes; its original points all stay."""
    keep = np.ones(len(p), dtype=bool)
    prev = -1  # index of the last kept point
    for i in range(len(p)):
        if inserted[i] and not p.scan[i] and 0 <= prev and i + 1 < len(p) \
                and not (p.scan[prev] and p.scan[i + 1]):
            keep[i] = False
            continue
        prev = i
    return p.like(p.points[keep], p.quats[keep], p.scan[keep])
