"""The route (refine/route.py): run order and directions for short transits."""

import numpy as np

from ndi_studio.surface.ordering import transit_length
from ndi_studio.refine.route import route_passes, route_plan
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan


def _line(y, x0=0.0, x1=100.0, n=11):
    pts = np.column_stack([np.linspace(x0, x1, n), np.full(n, y), np.zeros(n)])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return Pass(pts, q, np.ones(n, dtype=bool))


def test_a_shuffled_raster_is_run_as_a_boustrophedon():
    ys = [0.0, 90.0, 30.0, 60.0, 120.0]
    passes = [_line(y) for y in ys]                      # all along +x, out of order
    routed = route_passes(passes)
    assert transit_length(routed) < transit_length(passes)
    order = [float(p.points[0, 1]) for p in routed]
    assert order in ([0.0, 30.0, 60.0, 90.0, 120.0], [120.0, 90.0, 60.0, 30.0, 0.0])
    # alternate directions: every transit is the 30 mm step across
    assert abs(transit_length(routed) - 4 * 30.0) < 1e-6
    # the same passes, each run one way or the other
    assert sorted(round(float(p.points[:, 0].sum()), 6) for p in routed) == \
        sorted(round(float(p.points[:, 0].sum()), 6) for p in passes)


def test_a_good_order_is_kept_and_the_result_is_deterministic():
    passes = [_line(0.0), _line(30.0, 100.0, 0.0), _line(60.0)]
    routed = route_passes(passes)
    assert all(np.array_equal(a.points, b.points) for a, b in zip(routed, passes))
    shuffled = [_line(y) for y in (50.0, 0.0, 100.0, 25.0, 75.0)]
    a, b = route_passes(shuffled), route_passes(shuffled)
    assert all(np.array_equal(x.points, y.points) and np.array_equal(x.quats, y.quats) for x, y in zip(a, b))


def test_segments_are_ordered_between_them():
    far = SegmentPlan(1, [_line(500.0), _line(530.0, 100.0, 0.0)], {})
    near_a = SegmentPlan(0, [_line(0.0), _line(30.0, 100.0, 0.0)], {})
    near_b = SegmentPlan(2, [_line(60.0), _line(90.0, 100.0, 0.0)], {})
    plan = Plan(ProbeSpec(), [near_a, far, near_b], {})
    routed = route_plan(plan)
    assert transit_length(routed.passes()) < transit_length(plan.passes())
    assert [int(g.id) for g in routed.segments].index(1) in (0, 2)      # the far one first or last


def test_idle_pass_ends_are_trimmed_and_idle_passes_left_out():
    from ndi_studio.coverage import SurfaceModel, judge
    from ndi_studio.refine.route import trim_idle_ends

    p = _line(10.0, n=11)
    p.scan[:3] = False          # moves 0-1, 1-2, 2-3 idle
    p.scan[9] = False           # moves 8-9, 9-10 idle
    t = trim_idle_ends(p)
    assert len(t) == 6 and np.array_equal(t.points, p.points[3:9]) and t.scan.all()
    idle = _line(40.0, n=5)
    idle.scan[1::2] = False     # 1 0 1 0 1: no move inspects
    assert trim_idle_ends(idle) is None
    # the figures but the transit stay: a flat plate under the passes
    xs, ys = np.arange(-20.0, 121.0, 2.0), np.arange(-20.0, 61.0, 2.0)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    nx, ny = len(xs), len(ys)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    tri = np.vstack([np.column_stack([a, a + ny, a + ny + 1]), np.column_stack([a, a + ny + 1, a + 1])])
    surf = SurfaceModel(v, tri)
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [p, idle], {})], {})
    before = judge(surf, plan).to_dict()
    after = judge(surf, route_plan(plan)).to_dict()
    for k in ("coverage", "edge_coverage", "redundant", "scan_length_mm"):
        assert after[k] == before[k], k
    assert after["transit_length_mm"] < before["transit_length_mm"] and after["passes"] == 1
