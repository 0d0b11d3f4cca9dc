"""The route: the run order and direction of every pass, chosen to shorten the
transits (a tool-path modifier after refinement and the fill).

Units and frames: mm, robot base frame. The transit from one pass to the next is the
straight line from its last point to the next one's first, as the coverage model
measures it (shared/coverage-model.md: ``transit_length_mm``). A pass may be run
backwards (:func:`~ndi_studio.surface.ordering.reverse_pass`: points reversed, poses
turned 180° about z, so x stays the direction of travel); its inspected area is the
same. The robot fit that follows checks every pass as the route runs it and turns
back any it cannot run this way.

First every pass loses the moves at its two ends that inspect nothing (a move
inspects only between two scanning points: shared/coverage-model.md), and a pass
with no inspecting move at all is left out: the robot would only travel along them.
No figure but the transit changes.

Within a segment the passes are ordered as an open path: nearest next end from every
start (from the planned first pass only beyond ``MAX_STARTS`` passes, to bound the time), then improved
by reversing stretches of the order (2-opt, each reversed pass run the other way)
while that shortens the path. The segments are then ordered, each run forwards or
backwards, by :func:`~ndi_studio.surface.ordering.order_segments`. A route that is not
shorter than the plan's own order by more than ``MIN_GAIN_MM`` keeps the plan's order,
so a plan that is already good is left as it is. Ties go to the lowest indices: the
result is deterministic.
"""

from __future__ import annotations

import numpy as np

from ..surface.ordering import order_segments, reverse_pass, transit_length
from ..types import Pass, Plan, SegmentPlan

#: beyond this many passes in a segment the greedy path starts from the first pass only
MAX_STARTS = 30
#: a new order must shorten the transits by more than this, mm
MIN_GAIN_MM = 1.0
#: 2-opt sweeps at most
MAX_SWEEPS = 20


def _distances(passes: list[Pass]) -> np.ndarray:
    """Distances between pass ends, mm: node ``2j`` is pass j's first point, ``2j+1``
    its last."""
    ends = np.array([q for p in passes for q in (p.points[0], p.points[-1])], dtype=float)
    return np.linalg.norm(ends[:, None, :] - ends[None, :, :], axis=2)


def _entries_exits(order: np.ndarray, flip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The node each pass of the order is entered at and left from."""
    return 2 * order + flip, 2 * order + 1 - flip


def _path_cost(order: np.ndarray, flip: np.ndarray, d: np.ndarray) -> float:
    ent, ext = _entries_exits(order, flip)
    return float(d[ext[:-1], ent[1:]].sum())


def _greedy(n: int, d: np.ndarray, start: int, start_flip: bool) -> tuple[np.ndarray, np.ndarray]:
    order, flip = [start], [int(start_flip)]
    left = np.ones(n, dtype=bool)
    left[start] = False
    cur = 2 * start + 1 - int(start_flip)
    for _ in range(n - 1):
        idx = np.flatnonzero(left)
        ds, de = d[cur, 2 * idx], d[cur, 2 * idx + 1]   # enter at its start / at its end
        k = int(np.argmin(np.round(np.minimum(ds, de), 9)))
        j, f = int(idx[k]), int(de[k] < ds[k] - 1e-9)
        order.append(j)
        flip.append(f)
        left[j] = False
        cur = 2 * j + 1 - f
    return np.array(order), np.array(flip)


def _two_opt(order: np.ndarray, flip: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reverse stretches order[i..k] (each pass in it run the other way) while the
    open path gets shorter; for each i the k with the largest gain (the lowest on a
    tie)."""
    n = len(order)
    for _ in range(MAX_SWEEPS):
        improved = False
        for i in range(n - 1):
            ent, ext = _entries_exits(order, flip)
            k = np.arange(i + 1, n)
            # edges (i-1 → i) and (k → k+1) become (i-1 → k reversed) and (i reversed → k+1)
            before = np.zeros(len(k))
            after = np.zeros(len(k))
            if i > 0:
                before += d[ext[i - 1], ent[i]]
                after += d[ext[i - 1], ext[k]]
            inner = k < n - 1
            kk = k[inner]
            before[inner] += d[ext[kk], ent[kk + 1]]
            after[inner] += d[ent[i], ent[kk + 1]]
            gain = np.round(before - after, 6)
            best = int(np.argmax(gain))
            if gain[best] > 1e-6:
                j = int(k[best])
                order[i:j + 1] = order[i:j + 1][::-1].copy()
                flip[i:j + 1] = 1 - flip[i:j + 1][::-1]
                improved = True
        if not improved:
            break
    return order, flip


def trim_idle_ends(p: Pass) -> Pass | None:
    """The pass from the start of its first inspecting move to the end of its last
    (None: it has none)."""
    ins = np.flatnonzero(p.scan[:-1] & p.scan[1:]) if len(p) > 1 else np.zeros(0, dtype=int)
    if len(ins) == 0:
        return None
    a, b = int(ins[0]), int(ins[-1]) + 2
    if a == 0 and b == len(p):
        return p
    return p.like(p.points[a:b].copy(), p.quats[a:b].copy(), p.scan[a:b].copy())


def route_passes(passes: list[Pass]) -> list[Pass]:
    """The passes of one segment in the order and directions with the shortest
    transits found (module docstring); the given order when that is not clearly
    longer."""
    n = len(passes)
    if n < 2:
        return [p.copy() for p in passes]
    d = _distances(passes)
    given = transit_length(passes)
    best = None
    for start in range(n if n <= MAX_STARTS else 1):
        for f0 in (False, True):
            order, flip = _two_opt(*_greedy(n, d, start, f0), d)
            key = (round(_path_cost(order, flip, d), 6), order.tolist(), flip.tolist())
            if best is None or key < best:
                best = key
    cost, order, flip = best
    if cost >= given - MIN_GAIN_MM:
        return [p.copy() for p in passes]
    return [reverse_pass(passes[i]) if f else passes[i].copy() for i, f in zip(order, flip)]


def route_plan(plan: Plan) -> Plan:
    """``plan`` with each segment's passes routed (:func:`route_passes`) and the
    segments ordered, each run forwards or backwards, for the shortest transits; the
    plan's own segment order where that is not clearly longer."""
    segs = []
    for g in plan.segments:
        kept = [q for q in (trim_idle_ends(p) for p in g.passes) if q is not None]
        segs.append(SegmentPlan(g.id, route_passes(kept), g.diagnostics))
    if len(segs) > 1:
        runs = [[list(g.passes), [reverse_pass(p) for p in g.passes[::-1]]] for g in segs]
        order, ways, cost = order_segments(runs)
        flat_given = [p for g in segs for p in g.passes]
        if cost < transit_length(flat_given) - MIN_GAIN_MM:
            segs = [SegmentPlan(segs[k].id, runs[k][v], segs[k].diagnostics) for k, v in zip(order, ways)]
    return Plan(plan.probe, segs, plan.extras)
