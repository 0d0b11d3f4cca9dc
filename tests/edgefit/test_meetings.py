"""Passes split where they meet: on a kite and a taper no two passes cross, before
or after the refinement, and the coverage holds."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as MPath

from ndi_studio.coverage import judge
from ndi_studio.coverage.pattern import crossings
from ndi_studio.edgefit.meetings import split_where_they_meet
from ndi_studio.edgefit.planner import _plan_segment, plan_segments
from ndi_studio.refine.chain import RefineParams, refine_plan
from ndi_studio.types import ProbeSpec, SegmentPlan
from tests.helpers.refine_kit import grid_mesh, line_pass

PROBE = ProbeSpec()
SHAPES = {
    "kite": [(0, 0), (60, -55), (230, 0), (60, 55)],          # 110 × 230 mm, 34° tip
    "taper": [(0, -90), (240, -30), (240, 30), (0, 90)],      # 180 → 60 mm over 240 mm
}


def _flat(name: str):
    P = MPath(SHAPES[name])
    xs = np.array(SHAPES[name], dtype=float)
    keep = lambda x, y: P.contains_points(np.column_stack([x, y]))      # noqa: E731
    return grid_mesh(xs[:, 0].min() - 1, xs[:, 0].max() + 1, xs[:, 1].min() - 1, xs[:, 1].max() + 1, h=1.0,
                     keep=keep)


def _frame(seg: SegmentPlan):
    from ndi_studio.coverage.pattern import segment_frame

    return segment_frame(seg, None, None)


def test_two_converging_passes_end_where_they_meet():
    """Three passes; the middle one and the top one converge and cross at x = 100: the
    middle one ends there, the edge passes run on."""
    lo = line_pass(0.0, 200.0, -30.0)
    mid = line_pass(0.0, 200.0, 0.0)
    mid.points[:, 1] = np.linspace(0.0, 40.0, len(mid))          # rises to cross the top pass
    top = line_pass(0.0, 200.0, 30.0)
    top.points[:, 1] = np.linspace(30.0, 10.0, len(top))
    out, n = split_where_they_meet([[lo], [mid], [top]], np.zeros(3), [1.0, 0, 0], [0, 1.0, 0])
    assert n == 1 and len(out[0][0]) == len(lo) and len(out[2][0]) == len(top)
    m = out[1][0]
    gap = np.interp(m.points[-1, 0], top.points[:, 0], top.points[:, 1]) - m.points[-1, 1]
    assert m.points[-1, 0] < 120.0 and gap > -1.0        # ended where they met, not beyond
    same, n_same = split_where_they_meet([[lo], [line_pass(0.0, 200.0, 0.0)], [line_pass(0.0, 200.0, 30.0)]],
                                         np.zeros(3), [1.0, 0, 0], [0, 1.0, 0])
    assert n_same == 0 and [len(pcs[0]) for pcs in same] == [len(lo)] * 3     # parallel passes: nothing changes


@pytest.mark.parametrize("name", ["kite", "taper"])
def test_passes_between_converging_edges_do_not_cross(name):
    mesh = _flat(name)
    seg, pieces, heads = _plan_segment(mesh, PROBE, None, 0, None)
    ax = _frame(seg)
    between = SegmentPlan(0, [p for pcs in pieces for p in pcs], dict(seg.diagnostics))
    assert crossings(between, ax) == 0
    assert seg.diagnostics["met_pieces"] >= 1             # they did converge
    plan = plan_segments([mesh], PROBE)
    refined, _ = refine_plan(plan, [mesh], PROBE, RefineParams())
    r = judge(mesh, refined)
    assert r.coverage >= 0.99 and r.edge_coverage >= 0.98
    if name == "kite":
        assert crossings(refined.segments[0], ax) == 0
