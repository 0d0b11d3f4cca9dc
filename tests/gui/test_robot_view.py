"""The robot in the window's view: the program preview, the robot mesh, the failing
targets and the target text (no window: plain Open3D geometry)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.gui.robot_view import (FAILED_TARGET_COLOR, failed_targets_cloud, preview_program, robot_layers,
                                       robot_mesh, robot_text)
from ndi_studio.robots.link_shapes import shapes_for_cell
from ndi_studio.postproc.post import Verifier
from ndi_studio.postproc.sample_plans import flat_plate_plan
from ndi_studio.types import Plan, ProbeSpec


@pytest.fixture(scope="module")
def cell():
    return load_cell(None)


@pytest.fixture(scope="module")
def verifier(cell):
    return Verifier(cell)


@pytest.fixture(scope="module")
def good(cell, verifier):
    return preview_program(flat_plate_plan(), cell, verifier)


@pytest.fixture(scope="module")
def bad(cell, verifier):
    plan = flat_plate_plan()
    plan.segments[0].passes[1].points[2, 0] = 700.0   # out of the IRB-120's 580 mm reach
    return preview_program(plan, cell, verifier)


def test_gui_preview_of_a_good_plan(good, verifier):
    plan = flat_plate_plan()
    n = sum(len(p) + 2 for p in plan.passes())          # approach + points + retract per pass
    assert len(good) == n and good.n_failed == 0 and good.ok.all()
    assert good.q.shape == (n, 6) and np.isfinite(good.q).all()
    assert good.confdata.shape == (n, 4) and np.issubdtype(good.confdata.dtype, np.integer)
    assert good.reason == [""] * n
    # the joint values put the TCP on the targets (the post-processor's own FK check)
    _, p = verifier.robot.fk_batch(good.q)
    np.testing.assert_allclose(p, good.position, atol=0.01)
    np.testing.assert_allclose(good.position[1:5], np.round(plan.passes()[0].points, 3))
    assert good.label[0] == "seg 0 pass 0 target -1 (approach)"
    assert good.label[1] == "seg 0 pass 0 target 0 (scan)"
    assert good.label[5] == "seg 0 pass 0 target 4 (retract)"
    assert good.label[7] == "seg 0 pass 1 target 0 (scan)"
    assert list(good.index[:6]) == [-1, 0, 1, 2, 3, 4] and set(good.pass_index) == {0, 1}
    assert len(failed_targets_cloud(good).points) == 0


def test_gui_preview_flags_the_target_out_of_reach(bad, verifier):
    row = next(i for i, lab in enumerate(bad.label) if lab == "seg 0 pass 1 target 2 (scan)")
    assert not bad.ok[row] and "reach" in bad.reason[row]
    assert not np.isfinite(bad.q[row]).all()
    assert (bad.confdata[row] == 0).all()
    assert bad.ok[bad.pass_index == 0].all()                 # the other pass is untouched
    assert all(bad.reason[i] for i in bad.failed()) and not any(bad.reason[i] for i in np.nonzero(bad.ok)[0])
    cloud = failed_targets_cloud(bad)
    assert len(cloud.points) == bad.n_failed >= 1
    np.testing.assert_allclose(np.asarray(cloud.points), bad.position[~bad.ok])
    np.testing.assert_allclose(np.asarray(cloud.colors)[0], FAILED_TARGET_COLOR)
    text = robot_text(bad, row)
    assert "seg 0 pass 1 target 2 (scan)" in text and "FAILS" in text and "reach" in text
    assert "no joint solution" in text
    ok_row = int(np.nonzero(bad.ok)[0][0])
    names = [lay.name for lay in robot_layers(bad, verifier.robot, [], ok_row)]
    assert names == ["robot", "robot failed targets"]
    assert [lay.name for lay in robot_layers(bad, verifier.robot, [], row)] == ["robot failed targets"]


def test_gui_robot_mesh_and_text_at_a_target(cell, good, verifier):
    robot = verifier.robot
    shapes = shapes_for_cell(cell, robot)
    i = 3
    q = good.q[i]
    mesh = robot_mesh(robot, q, shapes)
    assert len(mesh.triangles) > 100 * len(shapes) and mesh.has_vertex_colors()
    assert len(mesh.vertex_colors) == len(mesh.vertices)
    box = mesh.get_axis_aligned_bounding_box()
    lo, hi = np.asarray(box.min_bound), np.asarray(box.max_bound)
    flange = robot.fk(q, frame=robot.model.getFrameId("tool0"))[1]
    for p in (flange, robot.fk(q)[1], good.position[i]):
        assert (lo - 1e-6 <= p).all() and (p <= hi + 1e-6).all()
    assert lo[2] == pytest.approx(0.0, abs=1e-6)               # the base stands on the floor
    with pytest.raises(ValueError):
        robot_mesh(robot, np.full(6, np.nan), shapes)
    text = robot_text(good, i)
    assert text.splitlines()[0] == good.label[i] and "ok" in text.splitlines()
    for v in np.degrees(q):
        assert f"{v:.1f}" in text
    assert "confdata [" + ", ".join(str(c) for c in good.confdata[i]) + "]" in text
    assert re.search(r"axes( -?\d+\.\d){6} deg", text)
    layers = robot_layers(good, robot, shapes, i)
    assert [(lay.name, lay.kind) for lay in layers] == [("robot", "mesh")]


def test_gui_preview_refuses_what_post_refuses(cell, verifier):
    other = Plan(ProbeSpec(standoff=15.0), flat_plate_plan().segments)
    with pytest.raises(NdiError, match="standoff"):
        preview_program(other, cell, verifier)
