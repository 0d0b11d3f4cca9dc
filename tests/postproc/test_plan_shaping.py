"""The robot and the cell shape the plan: what no variant saves is cut, with its reason,
and the rest is a verified, collision-checked program (robot_fit with a PassCollider)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ndi_studio.config import load_cell
from ndi_studio.postproc.cell_check import PassCollider
from ndi_studio.postproc.obstacles import Obstacle
from ndi_studio.postproc.post import Verifier, post_process
from ndi_studio.postproc.robot_fit import fit_plan
from ndi_studio.postproc.sample_plans import line_pass
from ndi_studio.types import Plan, ProbeSpec, SegmentPlan


@pytest.fixture(scope="module")
def verifier():
    return Verifier(load_cell(None))


def _box(x0, y0, z0, x1, y1, z1):
    import open3d as o3d

    box = o3d.geometry.TriangleMesh.create_box(x1 - x0, y1 - y0, z1 - z0)
    box.translate((x0, y0, z0))
    return np.asarray(box.vertices).copy(), np.asarray(box.triangles).copy()


def test_a_pass_half_out_of_reach_keeps_its_reachable_half(verifier, tmp_path):
    # one pass from 420 to 700 mm out along x: the far end is beyond the arm's reach
    p = line_pass((420.0, 0.0, 30.0), (700.0, 0.0, 30.0), 29)
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [p])])
    assert not verifier.verify(plan).ok
    new, rep = fit_plan(plan, verifier)
    assert verifier.verify(new).ok
    kept = new.passes()
    assert kept and max(q.points[:, 0].max() for q in kept) < 700.0
    assert min(q.points[:, 0].min() for q in kept) == pytest.approx(420.0)
    assert rep.trimmed and all(e["reason"] == "unreachable where the part lies" for e in rep.trimmed)
    assert rep.whole is not None and len(rep.whole.passes()[0]) == 29       # the placement search's plan
    # what is kept plus what is cut is the whole pass (10 mm points)
    n_kept = sum(len(q) for q in kept)
    assert n_kept + sum(e["points"] for e in rep.trimmed) == 29
    assert post_process(new, verifier.cell, tmp_path).modules


def test_a_fixture_across_a_pass_shortens_it_and_names_itself(verifier, tmp_path):
    # a flat strip at z = 40 mm, a clamp standing over it at y = -8..8 mm: the probe
    # would run into the clamp; the pass is cut there, both sides kept
    cell = verifier.cell
    clamp_v, clamp_t = _box(330.0, -8.0, 0.0, 370.0, 8.0, 90.0)
    part_v = np.array([[300.0, -80.0, 40.0], [400.0, -80.0, 40.0], [400.0, 80.0, 40.0], [300.0, 80.0, 40.0]])
    obstacles = [Obstacle("part", "mesh", part_v, np.array([[0, 1, 2], [0, 2, 3]]), exempt=("water",)),
                 Obstacle("fixture_1", "mesh", clamp_v, clamp_t)]
    collider = PassCollider(cell, verifier.robot, obstacles)
    p = line_pass((350.0, -70.0, 40.0), (350.0, 70.0, 40.0), 29)
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [p])])
    assert verifier.verify(plan).ok                       # the robot reaches it: only the clamp is in the way
    new, rep = fit_plan(plan, verifier, collider=collider)
    assert len(new.passes()) == 2
    ys = [q.points[:, 1] for q in new.passes()]
    assert max(y.max() for y in ys if y.mean() < 0) < -8.0 and min(y.min() for y in ys if y.mean() > 0) > 8.0
    (cut,) = rep.trimmed
    assert cut["reason"] == "blocked by fixture_1" and cut["obstacle"] == "fixture_1"
    assert cut["clearance_mm"] is not None and cut["clearance_mm"] < 0.0
    res = post_process(new, cell, tmp_path, obstacles=obstacles)   # the program check confirms
    assert res.modules and res.summary["collision"]["checked"] and not res.summary["collision"]["collisions"]


class _DirectionVerifier:
    """An arm that runs a pass only towards -y (a stand-in for axis 6 running out on one
    side): the reversed pass is the fix. Checks the variant order on its own."""

    def __init__(self):
        self.q_home = np.zeros(6)

    def check_pass(self, sid, pi, p, q_ref):
        bad = [] if p.points[-1, 1] < p.points[0, 1] else \
            [SimpleNamespace(problems=("joint limit",), index=len(p) - 1)]
        return SimpleNamespace(q=np.zeros((len(p) + 2, 6))), bad, []


def test_a_pass_is_rescued_by_running_it_the_other_way():
    p = line_pass((350.0, -50.0, 40.0), (350.0, 50.0, 40.0), 11)
    new, rep = fit_plan(Plan(ProbeSpec(), [SegmentPlan(0, [p])]), _DirectionVerifier())
    (q,) = new.passes()
    assert rep.changes[0]["fix"] == "reversed" and not rep.trimmed
    assert np.allclose(q.points, p.points[::-1])


def test_a_safe_plan_with_obstacles_comes_back_unchanged(verifier):
    cell = verifier.cell
    part_v = np.array([[300.0, -80.0, 40.0], [400.0, -80.0, 40.0], [400.0, 80.0, 40.0], [300.0, 80.0, 40.0]])
    obstacles = [Obstacle("part", "mesh", part_v, np.array([[0, 1, 2], [0, 2, 3]]), exempt=("water",)),
                 Obstacle("table", "halfspace", plane=(0.0, 0.0, 1.0, 0.0))]
    p = line_pass((350.0, -70.0, 40.0), (350.0, 70.0, 40.0), 15)
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [p])])
    new, rep = fit_plan(plan, verifier, collider=PassCollider(cell, verifier.robot, obstacles))
    assert not rep.trimmed and not rep.changes and rep.whole is None
    assert np.array_equal(new.passes()[0].points, p.points)
