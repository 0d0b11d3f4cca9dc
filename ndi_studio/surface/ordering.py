"""Run order of passes and segments (paper Sec. IV, last paragraph; Sec. III-E).

Units and frames: mm, robot base frame. A pass is reversed by running its points
backwards and turning every pose 180° about its z axis (x stays the direction of
travel, z the surface normal).

Within a segment the passes alternate direction (boustrophedon). A segment can be
run in four ways (starting from the E1 or the E2 side, first pass along +v1 or −v1);
:func:`order_segments` chooses the segment order and the way each is run so that the
transit (between passes and between segments) is short: greedy nearest-next from
every possible start (from the first segment only beyond 25 segments), keeping the
shortest total; ties go to the lowest indices, so the result is deterministic.
"""

from __future__ import annotations

import time

import numpy as np

from ..geometry import matrix_to_quat, quat_to_matrix
from ..types import Pass, Plan

#: the four ways to run a segment: (start from the E2 side, first pass against +v1)
VARIANTS: tuple[tuple[bool, bool], ...] = ((False, False), (False, True), (True, False), (True, True))


def reverse_pass(p: Pass) -> Pass:
    """The same pass run backwards: points reversed, poses turned 180° about z."""
    r = quat_to_matrix(p.quats[::-1])
    r[:, :, 0] *= -1.0
    r[:, :, 1] *= -1.0
    return p.like(p.points[::-1].copy(), matrix_to_quat(r), p.scan[::-1].copy())


def boustrophedon(passes: list[list[Pass]], from_e2: bool = False, first_reversed: bool = False) -> list[Pass]:
    """Flatten per-pass pieces (all travelling along +v1, pass 1 next to E1) into run
    order, alternating the direction from one pass to the next. Passes without pieces
    are skipped without breaking the alternation of the others."""
    seq = [pc for pc in passes if pc]
    if from_e2:
        seq = seq[::-1]
    out: list[Pass] = []
    for k, pieces in enumerate(seq):
        backwards = (k % 2 == 1) != first_reversed
        if backwards:
            out.extend(reverse_pass(p) for p in pieces[::-1])
        else:
            out.extend(p.copy() for p in pieces)
    return out


def transit_length(passes: list[Pass]) -> float:
    """Straight-line distance from each pass end to the next pass start, mm."""
    return float(sum(np.linalg.norm(b.points[0] - a.points[-1]) for a, b in zip(passes[:-1], passes[1:])))


def order_segments(runs: list[list[list[Pass]]]) -> tuple[list[int], list[int], float]:
    """Order segments and pick how each is run, to shorten the transit.

    ``runs[s][v]`` is segment s run in way v (a list of passes in run order; empty if
    the segment has no pass). Returns (segment order, way per segment in that order,
    total transit length in mm)."""
    S = len(runs)
    if S == 0:
        return [], [], 0.0
    V = len(runs[0])
    inner = np.array([[transit_length(runs[s][v]) for v in range(V)] for s in range(S)])
    empty = np.array([not runs[s][0] for s in range(S)])
    first = np.zeros((S, V, 3))
    last = np.zeros((S, V, 3))
    for s in range(S):
        for v in range(V):
            if runs[s][v]:
                first[s, v] = runs[s][v][0].points[0]
                last[s, v] = runs[s][v][-1].points[-1]
    best = None
    starts = range(S) if S <= 25 else range(1)  # greedy from every start is O(S³): cap it
    for s0 in starts:
        for v0 in range(V):
            order, ways = [s0], [v0]
            cost = inner[s0, v0]
            left = [s for s in range(S) if s != s0]
            cur_s, cur_v = s0, v0
            while left:
                cand = []
                for s in left:
                    for v in range(V):
                        jump = 0.0 if (empty[s] or empty[cur_s]) else float(np.linalg.norm(first[s, v] - last[cur_s, cur_v]))
                        cand.append((jump + inner[s, v], s, v))
                c, s, v = min(cand)
                cost += c
                order.append(s)
                ways.append(v)
                left.remove(s)
                if not empty[s]:
                    cur_s, cur_v = s, v
            key = (round(cost, 6), order, ways)
            if best is None or key < best:
                best = key
    cost, order, ways = best
    return list(order), list(ways), float(cost)


def with_headlands(run: list[Pass], heads: list[Pass]) -> list[Pass]:
    """``run`` with each headland (:mod:`.headlands`) put before its first or after its
    last pass, whichever way round joins with the shorter transit."""
    out = list(run)
    for h in heads:
        if not out:
            out = [h.copy()]
            continue
        a, b = out[0].points[0], out[-1].points[-1]
        opts = [(float(np.linalg.norm(h.points[-1] - a)), 0, False), (float(np.linalg.norm(h.points[0] - a)), 0, True),
                (float(np.linalg.norm(b - h.points[0])), 1, False), (float(np.linalg.norm(b - h.points[-1])), 1, True)]
        _, where, rev = min(opts, key=lambda o: (o[0], o[1], o[2]))
        hp = reverse_pass(h) if rev else h.copy()
        out = [hp] + out if where == 0 else out + [hp]
    return out


def ordered_plan(segs: list, pieces: list[list[list[Pass]]], probe, method: str, params: dict,
                 heads: list[list[Pass]] | None = None) -> Plan:
    """Run every segment boustrophedon, choose each segment's way and the segment order
    that shorten transit (:func:`order_segments`), and assemble the Plan.

    segs: the planners' SegmentPlans (ids = positions); pieces: per segment, the pass
    pieces in order across the part (pass 1 next to E1); params: the method's
    parameters as a dict, recorded in ``extras["planner"]``.
    """
    heads = heads or [[] for _ in pieces]
    runs = [[with_headlands(boustrophedon(pc, *v), hd) for v in VARIANTS] for pc, hd in zip(pieces, heads)]
    order, ways, transit = order_segments(runs)
    out = []
    for s, v in zip(order, ways):
        seg = segs[s]
        seg.passes = runs[s][v]
        seg.diagnostics["run_way"] = {"from_e2": VARIANTS[v][0], "first_reversed": VARIANTS[v][1]}
        out.append(seg)
    extras = {"planner": {"method": method, "params": params, "segment_order": order,
                          "transit_estimate_mm": transit}}
    return Plan(probe, out, extras)


def plan_each(meshes, plan_one, probe, params, method: str, timings: dict[str, float] | None = None) -> Plan:
    """Plan every segment with ``plan_one(mesh, probe, params, segment_id) -> (SegmentPlan,
    pieces)`` (ids = positions in ``meshes``) and order them (:func:`ordered_plan`);
    seconds under ``timings[method]``. The baselines' common frame."""
    from ..errors import NdiError

    if not len(meshes):
        raise NdiError("there are no segments to plan", "check the segmentation step")
    t = time.perf_counter()
    segs, pieces = [], []
    for i, m in enumerate(meshes):
        s, pc = plan_one(m, probe, params, i)
        segs.append(s)
        pieces.append(pc)
    plan = ordered_plan(segs, pieces, probe, method, params.to_dict())
    if timings is not None:
        timings[method] = timings.get(method, 0.0) + time.perf_counter() - t
    return plan
