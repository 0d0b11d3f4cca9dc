"""The IRB-120 model: calibration position, ABB axis signs, limits, tool frame."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.robots.robot_model import RobotModel, ToolFrame, example_robot_urdf, plan_to_tool_rotation


@pytest.fixture(scope="module")
def bare():
    """IRB-120 with no tool: the TCP is tool0."""
    return RobotModel.irb120(ToolFrame())


def deg(*v):
    return np.radians(np.array(v, dtype=float))


def test_calibration_position_tool0(bare):
    r, p = bare.fk(np.zeros(6))
    np.testing.assert_allclose(p, [374.0, 0.0, 630.0], atol=1e-9)
    # tool0 z out of the flange along +x, x pointing down
    np.testing.assert_allclose(r[:, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r[:, 0], [0, 0, -1], atol=1e-12)


def test_joint_origins_at_zero(bare):
    _, origins = bare.joint_origins(np.zeros(6))
    np.testing.assert_allclose(origins, [[0, 0, 0], [0, 0, 290], [0, 0, 560], [0, 0, 630],
                                         [302, 0, 630], [374, 0, 630]], atol=1e-9)


def test_abb_axis_signs(bare):
    _, o0 = bare.joint_origins(np.zeros(6))
    # j1 positive: counter-clockwise from above -> wrist centre to +y
    _, o = bare.joint_origins(deg(20, 0, 0, 0, 0, 0))
    assert o[4, 1] > 50
    # j2 positive: upper arm tilts forward -> joint 3 moves to +x and down
    _, o = bare.joint_origins(deg(0, 20, 0, 0, 0, 0))
    assert o[2, 0] > 50 and o[2, 2] < 560
    # j3 positive: forearm tilts down -> wrist centre below joint 3
    _, o = bare.joint_origins(deg(0, 0, 20, 0, 0, 0))
    assert o[4, 2] < o0[4, 2] - 50
    # j5 positive: flange tilts down
    r, _ = bare.fk(deg(0, 0, 0, 0, 30, 0))
    assert r[2, 2] < -0.4
    r, p = bare.fk(deg(0, 0, 0, 0, 90, 0))
    np.testing.assert_allclose(r[:, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(p, [302, 0, 630 - 72], atol=1e-9)
    # j6 / j4 right-handed about the flange / forearm axis (+x at zero)
    r, _ = bare.fk(deg(0, 0, 0, 0, 0, 90))
    np.testing.assert_allclose(r[:, 0], [0, 1, 0], atol=1e-12)
    r, _ = bare.fk(deg(0, 0, 0, 90, 0, 0))
    np.testing.assert_allclose(r[:, 0], [0, 1, 0], atol=1e-12)


def test_limits_and_speeds(bare):
    np.testing.assert_allclose(np.degrees(bare.lower), [-165, -110, -110, -160, -120, -400], atol=1e-6)
    np.testing.assert_allclose(np.degrees(bare.upper), [165, 110, 70, 160, 120, 400], atol=1e-6)
    np.testing.assert_allclose(np.degrees(bare.velocity), [250, 250, 250, 320, 320, 420], atol=1e-6)


def test_tool_from_cell():
    cell = load_cell(None)
    robot = RobotModel.irb120(cell.tool)
    r, p = robot.fk(np.zeros(6))
    np.testing.assert_allclose(p, [374 + 160, 0, 630], atol=1e-9)
    np.testing.assert_allclose(r[:, 2], [1, 0, 0], atol=1e-12)
    assert robot.model.inertias[6].mass == pytest.approx(cell.tool.mass_kg)
    # centre of gravity 70 mm out of the flange = 0.070 m along link 6's x
    np.testing.assert_allclose(robot.model.inertias[6].lever, [0.070, 0, 0], atol=1e-12)


def test_tilted_tool_frame():
    a = np.radians(30)
    tool = ToolFrame((10.0, 0.0, 100.0), (np.cos(a / 2), 0.0, np.sin(a / 2), 0.0))  # 30 deg about tool0 y
    robot = RobotModel.irb120(tool)
    bare_r, bare_p = RobotModel.irb120(ToolFrame()).fk(deg(10, 20, 5, 30, 40, 50))
    r, p = robot.fk(deg(10, 20, 5, 30, 40, 50))
    np.testing.assert_allclose(p, bare_p + bare_r @ [10, 0, 100], atol=1e-9)
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    np.testing.assert_allclose(r, bare_r @ ry, atol=1e-12)


def test_plan_to_tool_rotation():
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    t = plan_to_tool_rotation(q)
    np.testing.assert_allclose(t[:, 0], q[:, 0])
    np.testing.assert_allclose(t[:, 2], -q[:, 2])
    assert np.linalg.det(t) == pytest.approx(1.0)


def test_wrap_into_limits(bare):
    q = bare.wrap_into_limits(np.radians([[0, 0, 0, 0, 0, 500], [0, 0, 0, 170, 0, -390]]))
    np.testing.assert_allclose(np.degrees(q[0, 5]), 140)
    np.testing.assert_allclose(np.degrees(q[1, 3]), 170)  # no turn fits: left as it is
    np.testing.assert_allclose(np.degrees(q[1, 5]), -30)


def test_missing_models_raise():
    with pytest.raises(NdiError):
        example_robot_urdf("no_such_robot/urdf/none.urdf")
    with pytest.raises(NdiError):
        RobotModel.from_urdf("/nonexistent/robot.urdf", "tool0")
