"""Potential field refinement (paper eq. 6): points slide towards a known red strip,
never more than 3 mm, edge passes stay where they are."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.coverage import SurfaceModel, judge
from ndi_studio.surface.poses import SurfaceQuery
from ndi_studio.refine.chain import RefineParams, refine_plan
from ndi_studio.refine.potential_field import FieldParams, apply_potential_field, correction_vectors
from ndi_studio.refine.scan_map import ScanMap
from ndi_studio.types import Plan, ProbeSpec, SegmentPlan
from tests.helpers.refine_kit import grid_mesh, line_pass

PROBE = ProbeSpec()
Z = np.array([0.0, 0.0, 1.0])


def test_eq6_correction_vector():
    p = np.zeros((1, 3))
    red = np.array([[10.0, 0.0, 0.0], [0.0, -20.0, 0.0], [90.0, 0.0, 0.0]])
    d = correction_vectors(p, red, sigma=20.0, radius=50.0)
    want = math.exp(-0.5) * np.array([10.0, 0.0, 0.0]) + math.exp(-1.0) * np.array([0.0, -20.0, 0.0])
    assert np.allclose(d[0], want)            # the vertex 90 mm away is outside the neighbourhood


@pytest.fixture(scope="module")
def gap_case():
    """A 160 × 120 plate; edge passes at y = ±44, interior ones at −14 and +30: a 12 mm
    red strip between y = 2 and y = 14. The pass at −14 overlaps its edge neighbour by
    2 mm (it can slide 2 mm for free), the one at +30 by 14 mm."""
    mesh = grid_mesh(0.0, 160.0, -60.0, 60.0, h=1.0)
    passes = [line_pass(6.0, 154.0, y) for y in (-44.0, -14.0, 30.0, 44.0)]
    return mesh, passes


def test_points_move_towards_the_red_strip_and_at_most_3_mm(gap_case):
    mesh, passes = gap_case
    model = SurfaceModel.from_mesh(mesh)
    query = SurfaceQuery(model.vertices, model.triangles, Z)
    smap = ScanMap(query, PROBE, model)
    smap.set_passes(passes)
    strip = (smap.vertices[:, 1] > 2.5) & (smap.vertices[:, 1] < 13.5) & \
        (smap.vertices[:, 0] > 20) & (smap.vertices[:, 0] < 140)
    red_strip_before = float(smap.areas[strip & smap.red].sum())
    assert red_strip_before > 0.9 * 11 * 120
    held = [True, False, False, True]
    out, rep = apply_potential_field(smap, query, held, FieldParams())
    disp = [np.linalg.norm(o.points - p.points, axis=1) for o, p in zip(out, passes)]
    assert max(float(d.max()) for d in disp) <= 3.0 + 1e-9
    assert rep.max_displacement_mm == pytest.approx(3.0, abs=1e-6)       # the strip asks for more
    assert np.array_equal(out[0].points, passes[0].points) and np.array_equal(out[3].points, passes[3].points)
    inner = slice(2, -2)
    dy1 = out[1].points[inner, 1] - passes[1].points[inner, 1]
    dy2 = out[2].points[inner, 1] - passes[2].points[inner, 1]
    assert np.all(dy1 > 1.5)                            # towards +y (its 2 mm overlap, ± a vertex row)
    assert np.all(dy2 < -2.9)                           # towards −y, the full 3 mm
    assert np.allclose(out[1].points[:, 2], 0.0, atol=1e-9)                    # still on the plate
    red_strip_after = float(smap.areas[strip & smap.red].sum())
    assert red_strip_after < 0.7 * red_strip_before           # 12 mm → 7 mm of strip left
    assert rep.red_area_mm2[-1] < rep.red_area_mm2[0]
    q = np.concatenate([o.quats for o in out])
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_refine_step_alone_raises_the_judged_coverage(gap_case):
    mesh, passes = gap_case
    plan = Plan(PROBE, [SegmentPlan(0, [p.copy() for p in passes])])
    new, rep = refine_plan(plan, [mesh], PROBE, RefineParams(refine=True, redundancy=False, fill=False))
    before, after = judge(mesh, plan), judge(mesh, new)
    assert after.coverage > before.coverage + 0.025          # ~5 mm × 148 mm of 160 × 120
    assert after.passes == before.passes and [len(p) for p in new.passes()] == [len(p) for p in plan.passes()]
    seg = rep.segments[0]
    assert seg["field"]["held_passes"] == [0, 3] and seg["field"]["moved_points"] > 0
    assert all(u["reason"] == "not_filled" for u in seg["uncovered"])
    assert any(u["area_mm2"] > 500 for u in seg["uncovered"])     # the 7 mm strip is still listed


def test_a_turned_plan_holds_the_passes_at_its_own_edges():
    """A 110 × 160 plate planned across its PCA v1 (the planner turned the direction):
    passes along x, stacked along y. The refinement works in the plan's scan frame
    (diagnostics.axes), so the held edge passes are the outermost in y — not every pass
    (in the plate's PCA frame all four sit at the same place across the passes)."""
    mesh = grid_mesh(0.0, 110.0, -80.0, 80.0, h=1.0)
    passes = [line_pass(6.0, 104.0, y) for y in (-64.0, -22.0, 22.0, 64.0)]
    frame = {"origin": [55.0, 0.0, 0.0], "v1": [1.0, 0.0, 0.0], "v2": [0.0, 1.0, 0.0], "v3": [0.0, 0.0, 1.0],
             "eigenvalues": [1.0, 1.0, 0.0], "in_plane_ambiguous": False}
    plan = Plan(PROBE, [SegmentPlan(0, [p.copy() for p in passes], {"axes": frame})])
    _, rep = refine_plan(plan, [mesh], PROBE, RefineParams(refine=True, redundancy=False, fill=False))
    assert rep.segments[0]["field"]["held_passes"] == [0, 3]
    assert [k for k in rep.segments[0]] == ["id", "steps", "scan_map_input", "field", "scan_map_refined",
                                            "coverage_before_fill", "coverage", "uncovered_area_mm2", "uncovered"]
    # a plan from another tool (no frame): the frame its passes run in, not the plate's
    # PCA axes (in which all four passes sit at one place across)
    plan = Plan(PROBE, [SegmentPlan(0, [p.copy() for p in passes])])
    _, rep = refine_plan(plan, [mesh], PROBE, RefineParams(refine=True, redundancy=False, fill=False))
    assert rep.segments[0]["field"]["held_passes"] == [0, 3]
