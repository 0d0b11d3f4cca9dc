"""Acceptance of the edge-fit planner on the sample parts' truth meshes, judged by the
project's coverage model (before any refinement)."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from ndi_studio.coverage import judge
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segment, plan_segments
from ndi_studio.geometry import quat_to_matrix
from ndi_studio.planio import dumps_plan, plan_from_dict, plan_to_dict
from ndi_studio.types import Plan
from tests.helpers.acceptance import PROBE, planned


@pytest.mark.parametrize("name", ["plate", "airfoil", "stiffener", "taper"])
def test_coverage_on_the_truth_meshes_before_refinement(name):
    part, seg, res = planned(name)
    assert res.coverage >= 0.97, (name, res.coverage)
    assert res.edge_coverage >= 0.95, (name, res.edge_coverage)
    d = seg.diagnostics
    assert d["n_passes"] + len(d["headlands"]) == len(seg.passes) or d["split_passes"] or d["met_pieces"]
    assert d["edges"]["E1"]["max_mm"] < 1.0 and d["edges"]["E2"]["max_mm"] < 1.0


def _true_normals(part, points: np.ndarray) -> np.ndarray:
    """Analytic normals at on-surface points: barycentric uv in the closest triangle."""
    scene = o3d.t.geometry.RaycastingScene()
    v, t = part.vertices, part.triangles
    scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32)))
    prim = scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))["primitive_ids"].numpy()
    a, b, c = (v[t[prim, k]] for k in range(3))
    v0, v1, v2 = b - a, c - a, points - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = d00 * d11 - d01 * d01
    wb, wc = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
    uv = part.uv[t[prim]]
    uvp = (1 - wb - wc)[:, None] * uv[:, 0] + wb[:, None] * uv[:, 1] + wc[:, None] * uv[:, 2]
    return part.normal_at(uvp)


@pytest.mark.parametrize("name", ["airfoil", "stiffener", "nosecone"])
def test_pose_z_is_the_true_normal_within_1_degree_on_smooth_parts(name):
    part, seg, _ = planned(name)
    pts = np.vstack([p.points for p in seg.passes])
    F = np.concatenate([quat_to_matrix(p.quats) for p in seg.passes])
    q = np.vstack([p.quats for p in seg.passes])
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert np.allclose(np.einsum("pji,pjk->pik", F, F), np.eye(3), atol=1e-9)
    n = _true_normals(part, pts)
    ang = np.degrees(np.arccos(np.clip(np.sum(F[:, :, 2] * n, axis=1), -1, 1)))
    assert ang.max() < 1.0, (name, ang.max())


def test_the_other_parts_are_planned_and_their_limits_reported():
    part, seg, res = planned("plate_hole")
    d = seg.diagnostics
    assert d["boundary"]["n_loops"] == 2 and any("hole" in w for w in d["warnings"])
    assert d["split_passes"]                   # passes break around the hole
    assert res.coverage > 0.9                  # the hole rim is not followed (needs segmentation)


@pytest.mark.parametrize("name", ["taper", "plate"])
def test_plan_json_round_trip_with_diagnostics_is_deterministic(name):
    # the plate takes every branch: fallback split, forward-constrained fits, bent ends
    part, seg, _ = planned(name)
    again = plan_segment(part.mesh, PROBE, EdgeFitParams())
    a = dumps_plan(Plan(PROBE, [seg]))
    assert a == dumps_plan(Plan(PROBE, [again]))
    doc = plan_to_dict(Plan(PROBE, [seg]))
    back = plan_from_dict(doc)
    assert len(back.segments[0].passes) == len(seg.passes)
    s0 = doc["segments"][0]
    for key in ("axes", "corners", "edges", "n_passes", "curvilinear_width_mm", "spacing_mm", "fallback", "warnings",
                "edge_guide_mm", "end_turns"):
        assert key in s0
    assert len(s0["edges"]["E1"]["control_points"]) == s0["edges"]["E1"]["order"] + 1


def test_two_sample_segments_are_ordered_and_judged_together():
    a, _, ra = planned("stiffener")
    b, _, rb = planned("taper")
    moved = o3d.geometry.TriangleMesh(b.mesh).translate((0.0, 300.0, 0.0))   # side by side, apart
    plan = plan_segments([a.mesh, moved], PROBE)
    assert sorted(s.id for s in plan.segments) == [0, 1]
    res = judge(a.mesh + moved, plan)
    assert res.coverage >= 0.97 and res.edge_coverage >= 0.95
