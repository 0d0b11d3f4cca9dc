"""Headland passes along the end edges, and the passes that give way to them."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.coverage import judge
from ndi_studio.edgefit.headlands import StripCover, end_edges
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segment, plan_segments
from ndi_studio.errors import NdiError
from ndi_studio.types import Plan, ProbeSpec
from tests.helpers.planner_meshes import panel, rectangle
from tests.helpers.refine_kit import line_pass

PROBE = ProbeSpec()


def _along_v2(p) -> bool:
    d = p.points[-1] - p.points[0]
    return abs(d[1]) > abs(d[0])


def test_end_edges_are_the_loop_between_the_primary_edges_with_their_corners():
    loop = np.array([[x, 0, 0] for x in range(5)] + [[4, 1, 0], [4, 2, 0]] + [[x, 2, 0] for x in range(3, -1, -1)]
                    + [[0, 1, 0]], dtype=float)
    e1, e2 = np.arange(0, 5), np.arange(7, 11)          # bottom 0..4, top 7..10 (reversed along the loop)
    ends = end_edges(loop, e1, e2)
    assert [len(e) for e in ends] == [4, 3]             # 4, 5, 6, 7 and 10, 11, 0: corners included
    assert np.array_equal(ends[0][[0, -1]], loop[[4, 7]]) and np.array_equal(ends[1][[0, -1]], loop[[10, 0]])


def test_headlands_run_along_both_end_edges_and_the_passes_between_give_way():
    m = panel(rectangle(240, 200, cx=350), h=2.0)            # x 230 … 470, y −100 … 100
    seg = plan_segment(m, PROBE)
    off = plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False)))
    heads = [p for p in seg.passes if _along_v2(p)]
    assert len(heads) == 2 and len(seg.diagnostics["headlands"]) == 2 and off.diagnostics["headlands"] == []
    # w/2 − 0.5 mm (the overhang) inside each end edge, in the run before and after the passes
    assert sorted(round(float(np.mean(h.points[:, 0])), 1) for h in heads) == [245.5, 454.5]
    assert _along_v2(seg.passes[0]) and _along_v2(seg.passes[-1])
    body = [p for p in seg.passes if not _along_v2(p)]
    assert len(body) == len(off.passes) == 7
    xs = [np.sort(p.points[[0, -1], 0]) for p in body]
    # the edge passes run on to the end edges; the others stop where their footprint's
    # back edge overlaps the headland's by 1 mm: 245.5 + 16 − 1 + b/2 = 265.5
    assert np.allclose(xs[0], [235.2, 464.8], atol=0.3) and np.allclose(xs[-1], [235.2, 464.8], atol=0.3)
    for x in xs[1:-1]:
        assert np.allclose(x, [265.5, 434.5], atol=0.3)
    r, r_off = judge(m, Plan(PROBE, [seg])), judge(m, Plan(PROBE, [off]))
    assert r.coverage == pytest.approx(1.0) and r.edge_coverage == pytest.approx(1.0)
    assert r.scan_length_mm < r_off.scan_length_mm + 2 * 180.0      # the headlands replace the pass ends


def test_short_end_edges_and_seams_get_no_headland():
    narrow = plan_segment(panel(rectangle(240, 80, cx=350), h=2.0), PROBE)   # end edges 80 mm < 3 w
    assert narrow.diagnostics["headlands"] == []
    # two panels side by side: the shared end edge is a seam, the outer ones get headlands
    left, right = panel(rectangle(240, 200, cx=350), h=2.0), panel(rectangle(240, 200, cx=590), h=2.0)
    plan = plan_segments([left, right], PROBE)
    for seg in plan.segments:
        heads = [p for p in seg.passes if _along_v2(p)]
        assert len(heads) == 1
        x = float(np.mean(heads[0].points[:, 0]))
        assert x == pytest.approx(245.5, abs=0.2) or x == pytest.approx(710 - 15.5, abs=0.2)


def test_strip_cover_is_the_footprint_strip_less_its_margin():
    cover = StripCover([line_pass(0.0, 100.0, 0.0)], PROBE, 1.0)
    q = np.array([[50, 0, 0], [50, 14.9, 0], [50, 15.1, 0], [103.9, 0, 0], [104.1, 0, 0], [-3, 5, 0],
                  [50, 0, 4.5]], dtype=float)
    assert cover.covered(q).tolist() == [True, True, False, True, False, True, False]


def test_bad_headland_parameters_are_user_errors():
    m = panel(rectangle(240, 200, cx=350), h=2.0)
    with pytest.raises(NdiError, match="headland"):
        plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headland_overhang_mm=20.0)))
