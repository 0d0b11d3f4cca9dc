"""Redundant point elimination (paper Sec. IV): the binary-decomposition order, skip
points on converging passes, and the judge's guarantee that nothing is lost."""

from __future__ import annotations

import numpy as np

from ndi_studio.coverage import SurfaceModel, judge
from ndi_studio.surface.poses import SurfaceQuery
from ndi_studio.refine.chain import RefineParams, refine_plan
from ndi_studio.refine.pass_atlas import PassAtlas
from ndi_studio.refine.redundancy import binary_order, decomposition_order, drop_isolated, mark_redundant, restore_lost
from ndi_studio.refine.scan_map import ScanMap
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan
from tests.helpers.refine_kit import line_pass, polyline_pass, trapezoid

PROBE = ProbeSpec()


def test_binary_decomposition_order_is_exact():
    assert binary_order(1) == [0]
    assert binary_order(2) == [0, 1]
    assert binary_order(3) == [0, 2, 1]
    assert binary_order(5) == [0, 4, 2, 1, 3]
    assert binary_order(9) == [0, 8, 4, 2, 6, 1, 3, 5, 7]           # 0, 1, 1/2, 1/4, 3/4, 1/8, …
    assert binary_order(17) == [0, 16, 8, 4, 12, 2, 6, 10, 14, 1, 3, 5, 7, 9, 11, 13, 15]
    assert binary_order(7) == [0, 6, 3, 2, 5, 1, 4]                 # round(f · 6), first occurrence
    for n in range(1, 41):
        assert sorted(binary_order(n)) == list(range(n))


def test_order_follows_the_position_across_the_part():
    ys = [30.0, -40.0, 5.0, -10.0, 60.0]          # run order is not the order across
    passes = [line_pass(0.0, 100.0, y) for y in ys]
    order = decomposition_order(passes, np.array([0.0, 1.0, 0.0]))
    across = list(np.argsort(ys))                 # ranks: -40, -10, 5, 30, 60
    assert order == [across[i] for i in binary_order(5)]


def converging(length=160.0, wide=120.0, narrow=50.0, n=4, d=10.0):
    """Passes interpolated between the two edges shifted w/2, as the edge-fit planner
    makes them: they converge towards the narrow end."""
    x = np.append(np.arange(6.0, length - 6.0, d), length - 6.0)
    half = 0.5 * (wide + (narrow - wide) * x / length)
    edge = half - 0.5 * PROBE.scan_width
    out = []
    for i in range(n):
        lam = i / (n - 1)
        y = -edge + 2 * lam * edge
        out.append(polyline_pass(np.column_stack([x, y, np.zeros_like(x)])))
    return out


def test_duplicate_pass_becomes_skip_ahead_and_nothing_is_lost():
    mesh = trapezoid()
    model = SurfaceModel.from_mesh(mesh)
    query = SurfaceQuery(model.vertices, model.triangles, np.array([0.0, 0.0, 1.0]))
    a = line_pass(20.0, 120.0, 0.0)
    smap = ScanMap(query, PROBE, model)
    smap.set_passes([a, a.copy()])
    marked = mark_redundant(smap, [0, 1])
    assert marked[0].all() and not marked[1].any()       # every point of the copy is covered
    atl = [PassAtlas(model, p, PROBE) for p in (a, a)]
    restored, n, lost = restore_lost(atl, [a.scan, a.scan], marked, model.areas, [0, 1])
    assert n == 0 and lost == 0.0 and not restored[1].any()
    assert np.array_equal(drop_isolated(np.array([1, 0, 1, 1, 0, 1], bool)), np.array([0, 0, 1, 1, 0, 0], bool))


def test_converging_passes_skip_where_they_overlap_and_coverage_stays():
    mesh = trapezoid()
    passes = converging()
    plan = Plan(PROBE, [SegmentPlan(0, passes)])
    new, rep = refine_plan(plan, [mesh], PROBE, RefineParams(refine=False, redundancy=True, fill=False))
    before, after = judge(mesh, plan), judge(mesh, new)
    # nothing the judge saw inspected is lost, triangle by triangle
    assert not np.any(before.tri_inspected & ~after.tri_inspected)
    assert after.edge_coverage >= before.edge_coverage
    # one interior pass is redundant beyond x ≈ 91 mm, both beyond x ≈ 128 mm: ~90 mm of
    # the 600 mm, less a point's worth where each skip begins and ends
    assert before.scan_length_mm - after.scan_length_mm > 50.0
    assert after.redundant < before.redundant and after.efficiency > before.efficiency
    # no pass and no point removed; the skipped points are on the interior passes, narrow end
    assert [len(p) for p in new.passes()] == [len(p) for p in passes]
    assert new.passes()[0].scan.all() and new.passes()[-1].scan.all()
    skipped = np.concatenate([p.points[~p.scan] for p in new.passes()])
    assert len(skipped) > 0 and np.median(skipped[:, 0]) > 80.0
    seg = rep.segments[0]
    assert seg["redundancy"]["order"] == [0, 3, 2, 1] or seg["redundancy"]["order"] == [0, 3, 1, 2]
    assert seg["redundancy"]["skip_points"] == sum(int((~p.scan).sum()) for p in new.passes())


def test_prune_after_fill_skips_only_what_another_pass_inspects():
    from ndi_studio.refine.redundancy import prune_overlap

    mesh = trapezoid()
    model = SurfaceModel.from_mesh(mesh)
    # a long pass, a short one lying on top of its middle (all of it inspected twice)
    # and one that half overlaps the long pass (it inspects a strip of its own)
    passes = [line_pass(20.0, 120.0, 0.0), line_pass(50.0, 90.0, 0.0), line_pass(30.0, 110.0, 20.0)]
    atl = [PassAtlas(model, p, PROBE) for p in passes]
    before = [p.scan.copy() for p in passes]
    after, n = prune_overlap(atl, before, order=[1, 2, 0])
    assert n > 0 and not after[1].any()                    # the duplicate scans nothing
    assert after[0].all() and after[2].sum() >= 2          # the others keep what is theirs

    def figures(scans):
        r = judge(model, Plan(PROBE, [SegmentPlan(0, [type(p)(p.points, p.quats, s) for p, s in zip(passes, scans)])]))
        return r.coverage, r.redundant, r.scan_length_mm

    c0, r0, l0 = figures(before)
    c1, r1, l1 = figures(after)
    assert c1 == c0                                         # nothing is lost, exactly
    assert r1 < r0 and l1 < l0


def test_split_pass_ends_give_way_by_part_of_a_move_and_never_toggle():
    from ndi_studio.refine.redundancy import densify_ends, drop_inserted_skips, prune_overlap

    model = SurfaceModel.from_mesh(trapezoid())
    long_, cross = line_pass(20.0, 120.0, 0.0), line_pass(15.0, 21.0, 0.0)
    # on this pass (10 mm moves split at 2.5 mm) the split inspects exactly the same
    dense, ins = densify_ends(long_, 25.0, 4)
    assert ins.sum() == 3 * 6 and len(dense) == len(long_) + ins.sum()     # 3 moves each end, 3 points each
    assert np.array_equal(PassAtlas(model, dense, PROBE).inspected(dense.scan),
                          PassAtlas(model, long_, PROBE).inspected(long_.scan))
    # a second pass over the start: with split moves the start gives way by a fraction of d
    passes = [dense, cross]
    atl = [PassAtlas(model, p, PROBE) for p in passes]
    ends_only = [ins | np.r_[False, ins[:-1]] | np.r_[ins[1:], False], np.zeros(len(cross), bool)]
    after, n = prune_overlap(atl, [p.scan for p in passes], order=[0, 1], ends_only=ends_only)
    runs = np.flatnonzero(np.diff(np.r_[0, after[0].astype(int), 0]) == 1)
    assert n > 0 and len(runs) == 1                       # shortened at its start, not split
    covered = lambda ps: judge(model, Plan(PROBE, [SegmentPlan(0, ps)])).coverage  # noqa: E731
    pruned = Pass(dense.points, dense.quats, after[0])
    assert covered([pruned, cross]) == covered([long_, cross])
    # the inserted points that only skip are dropped again; the originals all stay
    out = drop_inserted_skips(pruned, ins)
    assert len(out) < len(pruned) and covered([out, cross]) == covered([long_, cross])
    assert all((np.linalg.norm(out.points - q, axis=1) < 1e-9).any() for q in long_.points)
