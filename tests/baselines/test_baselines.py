"""The paper's baselines: raster overlay [1] and edge propagation [2]; both write plans
the judge and the refinement take like the edge-fit planner's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.baselines.propagate import PropagateParams, plan_propagate, remove_loops
from ndi_studio.baselines.raster import RasterParams, plan_raster
from ndi_studio.coverage import judge
from ndi_studio.errors import NdiError
from ndi_studio.geometry import quat_to_matrix
from ndi_studio.job.planners import METHODS, PARAMS, plan_with
from ndi_studio.planio import dumps_plan, plan_from_dict, plan_to_dict
from ndi_studio.refine.chain import RefineParams, refine_plan
from ndi_studio.types import ProbeSpec
from tests.helpers.refine_kit import grid_mesh, trapezoid

PROBE = ProbeSpec()
R = 100.0                       # the curved panel: a cylinder about x, arc length s across


def panel(h=1.5):
    def z(x, y):
        return np.sqrt(np.maximum(R * R - y * y, 0.0)) - R
    # a graph z(y) over the projected width R sin(70/R), i.e. ±70 mm of arc
    half = R * math.sin(70.0 / R)
    return grid_mesh(0.0, 200.0, -half, half, h=h, z=z)


def arc_s(points):
    return R * np.arctan2(points[:, 1], points[:, 2] + R)


def test_raster_lines_are_straight_spaced_w_and_clipped_to_the_part():
    mesh = grid_mesh(0.0, 200.0, -48.0, 48.0, h=1.5)             # 96 mm across: exactly 3 × w
    plan = plan_raster([mesh], PROBE)
    passes = plan.passes()
    assert len(passes) == 3 and plan.segments[0].diagnostics["n_passes"] == 3
    ys = sorted(float(np.mean(p.points[:, 1])) for p in passes)
    assert np.allclose(np.diff(ys), PROBE.scan_width, atol=1e-6) and ys[0] == pytest.approx(-32.0, abs=1e-6)
    for k, p in enumerate(passes):
        assert np.ptp(p.points[:, 1]) < 1e-9 and np.allclose(p.points[:, 2], 0.0, atol=1e-6)
        step = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
        assert step.max() <= PROBE.breadth + 1e-9
        assert p.points[:, 0].min() == pytest.approx(0.0, abs=1e-3) and p.points[:, 0].max() == pytest.approx(200.0, abs=1e-3)
        R_ = quat_to_matrix(p.quats)
        travel = np.sign(p.points[-1, 0] - p.points[0, 0])
        assert np.allclose(R_[:, :, 0], [travel, 0, 0], atol=1e-9) and np.allclose(R_[:, :, 2], [0, 0, 1], atol=1e-9)
    assert np.sign(passes[0].points[-1, 0] - passes[0].points[0, 0]) != np.sign(passes[1].points[-1, 0] - passes[1].points[0, 0])
    back = plan_from_dict(plan_to_dict(plan))
    assert dumps_plan(back) == dumps_plan(plan)
    assert judge(mesh, plan).coverage > 0.99              # an aligned rectangle is the raster's best case


def test_propagation_keeps_fixed_curvilinear_intervals_on_a_curved_panel():
    mesh = panel()
    plan = plan_propagate([mesh], PROBE)
    passes = sorted(plan.passes(), key=lambda p: float(np.mean(arc_s(p.points))))
    s = [float(np.median(arc_s(p.points))) for p in passes]
    # from the edge at s = −70: w/2, then w further each time, over the surface
    want = [-70.0 + 16.0 + 32.0 * k for k in range(len(s))]
    assert len(s) == 4
    assert np.allclose(s, want, atol=0.8)
    # the raster spaces its lines w apart in the projection: on the tilted flanks the
    # footprints no longer meet and leave red strips between the passes; the
    # propagated passes abut over the surface
    def red_between(p):
        res = judge(mesh, p)
        s_c = arc_s(res.tri_centroid)
        mid = (np.abs(s_c) < 45) & (res.tri_centroid[:, 0] > 15) & (res.tri_centroid[:, 0] < 185)
        return float(res.tri_area[mid & ~res.tri_inspected].sum())
    assert red_between(plan) < 60.0
    assert red_between(plan_raster([mesh], PROBE)) > 300.0


def test_baselines_lose_edges_on_a_taper_and_the_guarantee_recovers_them():
    mesh = trapezoid(length=140.0, wide=110.0, narrow=45.0, h=1.5)
    for name in ("raster", "propagate"):
        plan = plan_with(name, [mesh], PROBE)
        res = judge(mesh, plan)
        assert res.edge_coverage < 0.9, name            # footprints hang over the slanted edges
        full, _ = refine_plan(plan, [mesh], PROBE, RefineParams())
        assert judge(mesh, full).edge_coverage >= 0.97, name


def test_remove_loops_cuts_a_swallowtail():
    from ndi_studio.baselines.propagate import _first_crossing

    t = np.linspace(0, 1, 41)
    # right to x = 14, back up-left to (6, 3), then down-right across the first stretch at x = 11
    x = np.concatenate([t * 14, 14 - t[1:] * 8, 6 + t[1:] * 10])
    y = np.concatenate([np.zeros_like(t), t[1:] * 3, 3 - t[1:] * 6.3])
    c = np.column_stack([x, y, np.zeros_like(x)])
    assert _first_crossing(c[:, :2]) is not None
    out = remove_loops(c, lambda p: p[:, :2])
    assert _first_crossing(out[:, :2]) is None and len(out) < len(c)
    assert np.max(out[:, 0]) == pytest.approx(16.0) and np.max(out[:, 1]) < 0.2     # the loop is gone


def test_method_table_and_errors():
    assert set(METHODS) == {"edgefit", "raster", "propagate"} and set(PARAMS) == set(METHODS)
    with pytest.raises(NdiError, match="unknown planning method"):
        plan_with("zigzag", [grid_mesh(0, 50, 0, 50, h=2.0)], PROBE)
    with pytest.raises(NdiError, match="spacing"):
        plan_raster([grid_mesh(0, 50, 0, 50, h=2.0)], PROBE, RasterParams(spacing=12.0))
    with pytest.raises(NdiError, match="start_edge"):
        plan_propagate([grid_mesh(0, 50, 0, 50, h=2.0)], PROBE, PropagateParams(start_edge="E3"))
    with pytest.raises(NdiError, match="no segments"):
        plan_raster([], PROBE)
