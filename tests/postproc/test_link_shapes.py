"""The IRB-120's link and tool shapes: where they sit, how they move, what they enclose."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from ndi_studio.config import load_cell
from ndi_studio.robots.link_shapes import (DEFAULT_TOOL_RADIUS_MM, Capsule, Cylinder, geometry_model,
                                             robot_shapes, shapes_for_cell, world_capsules)
from ndi_studio.robots.robot_model import robot_for_cell

CHAIN = ["base", "upper_arm", "elbow", "forearm", "wrist", "probe", "water"]


@pytest.fixture(scope="module")
def cell():
    return load_cell(None)


@pytest.fixture(scope="module")
def robot(cell):
    return robot_for_cell(cell)


@pytest.fixture(scope="module")
def shapes(cell, robot):
    return shapes_for_cell(cell, robot)


def _placed(robot, shapes, q):
    names, A, B, radii = world_capsules(robot, shapes, q)
    return {n: (a, b, r) for n, a, b, r in zip(names, A, B, radii)}


def test_the_tool_ends_at_the_tcp_at_home(cell, robot, shapes):
    q = np.radians(cell.motion.home_deg)
    w = _placed(robot, shapes, q)
    assert list(w) == CHAIN
    r_tcp, p_tcp = robot.fk(q)
    face, tip, _ = w["water"]
    np.testing.assert_allclose(tip, p_tcp, atol=1e-9)
    # the probe face is the standoff back from the TCP, along the tool's z (into the part)
    np.testing.assert_allclose(tip - face, cell.probe.standoff * r_tcp[:, 2], atol=1e-9)
    tool_ends = np.vstack([w["probe"][0], w["probe"][1], face, tip])
    assert tool_ends[:, 2].min() == pytest.approx(p_tcp[2], abs=1e-9)   # the TCP is the tool's lowest end
    flange = robot.fk(q, frame=robot.model.getFrameId("tool0"))[1]
    np.testing.assert_allclose(w["probe"][0], flange, atol=1e-9)
    # the probe body reaches the face: flange → TCP distance minus the standoff
    assert np.linalg.norm(face - flange) == pytest.approx(np.linalg.norm(cell.tool.tcp_xyz) - cell.probe.standoff)
    assert w["probe"][2] == DEFAULT_TOOL_RADIUS_MM
    assert w["water"][2] == pytest.approx(0.5 * np.hypot(cell.probe.scan_width, cell.probe.breadth))
    assert all(isinstance(s, Cylinder) for s in shapes if s.name in ("base", "probe", "water"))


@pytest.mark.parametrize("q_deg", [(0, 0, 0, 0, 30, 0), (25, -30, 40, 70, -50, 120), (-140, 60, -80, -150, 100, -300)])
def test_consecutive_shapes_meet_at_the_joint_origins(robot, shapes, q_deg):
    q = np.radians(q_deg)
    _, A, B, _ = world_capsules(robot, shapes, q)
    np.testing.assert_allclose(B[:-1], A[1:], atol=1e-9)
    _, origins = robot.joint_origins(q)                       # axes 1..6, mm
    np.testing.assert_allclose(A[0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(B[0], origins[1], atol=1e-9)   # base → axis 2
    np.testing.assert_allclose(A[1:5], origins[1:5], atol=1e-9)
    np.testing.assert_allclose(B[4], origins[5], atol=1e-9)   # wrist → flange (axis 6's origin)
    lengths = np.linalg.norm(B - A, axis=1)
    np.testing.assert_allclose(lengths[:5], [290.0, 270.0, 70.0, 302.0, 72.0], atol=1e-9)
    np.testing.assert_allclose(B[-1], robot.fk(q)[1], atol=1e-9)


def test_moving_an_axis_moves_what_it_carries(cell, robot, shapes):
    home = np.radians(cell.motion.home_deg)
    _, A0, B0, R0 = world_capsules(robot, shapes, home)
    q = home.copy()
    q[0] += np.radians(20.0)
    _, A1, B1, R1 = world_capsules(robot, shapes, q)
    c, s = np.cos(np.radians(20.0)), np.sin(np.radians(20.0))
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(A1, A0 @ rz.T, atol=1e-9)      # everything turns about axis 1
    np.testing.assert_allclose(B1, B0 @ rz.T, atol=1e-9)
    np.testing.assert_array_equal(R0, R1)
    q = home.copy()
    q[2] += np.radians(15.0)                                  # axis 3: base and upper arm stay
    _, A2, B2, _ = world_capsules(robot, shapes, q)
    np.testing.assert_allclose(A2[:3], A0[:3], atol=1e-9)
    np.testing.assert_allclose(B2[:2], B0[:2], atol=1e-9)
    moved = np.linalg.norm(B2[2:] - B0[2:], axis=1)
    assert (moved > 1.0).all()
    with pytest.raises(ValueError, match="finite"):
        world_capsules(robot, shapes, np.full(6, np.nan))


def test_margin_grows_the_radii_only(cell, robot, shapes):
    q = np.radians(cell.motion.home_deg)
    grown = robot_shapes(robot, margin_mm=7.5, probe=cell.probe)
    n0, A0, B0, R0 = world_capsules(robot, shapes, q)
    n1, A1, B1, R1 = world_capsules(robot, grown, q)
    assert n0 == n1
    np.testing.assert_allclose(R1, R0 + 7.5)
    np.testing.assert_array_equal(A0, A1)
    np.testing.assert_array_equal(B0, B1)
    assert [type(s) for s in grown] == [type(s) for s in shapes]
    thin = robot_shapes(robot, tool_radius_mm=15.0, probe=cell.probe)
    assert next(s for s in thin if s.name == "probe").radius == 15.0
    with pytest.raises(ValueError, match="margin"):
        robot_shapes(robot, margin_mm=-1.0)


def test_bad_shapes_and_tools_are_refused(robot):
    with pytest.raises(ValueError, match="radius"):
        Capsule("x", 1, (0, 0, 0), (1, 0, 0), 0.0)
    with pytest.raises(ValueError, match="3 finite numbers"):
        Capsule("x", 1, (0, 0), (1, 0, 0), 1.0)
    c = Capsule("x", 1, (0, 0, 0), (3, 4, 0), 2.0)
    assert c.length == 5.0 and not c.a.flags.writeable
    with pytest.raises(ValueError, match="standoff"):
        robot_shapes(robot, probe=SimpleNamespace(standoff=170.0, scan_width=32.0, breadth=10.0))


def test_the_collision_model_matches_the_capsules(cell, robot, shapes):
    """The coal shapes of geometry_model sit where world_capsules puts the segments."""
    q = np.radians([10.0, 20.0, -10.0, 30.0, 40.0, 50.0])
    gm = geometry_model(robot, shapes)
    gd = gm.createData()
    pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, q)
    _, A, B, R = world_capsules(robot, shapes, q)
    for k, s in enumerate(shapes):
        m = gd.oMg[gm.getGeometryId(s.name)]
        np.testing.assert_allclose(np.array(m.translation) * 1000.0, (A[k] + B[k]) / 2.0, atol=1e-9)
        axis = (B[k] - A[k]) / np.linalg.norm(B[k] - A[k])
        np.testing.assert_allclose(np.array(m.rotation)[:, 2], axis, atol=1e-9)
        geom = gm.geometryObjects[gm.getGeometryId(s.name)].geometry
        assert geom.radius * 1000.0 == pytest.approx(R[k])
        assert geom.halfLength * 2000.0 == pytest.approx(np.linalg.norm(B[k] - A[k]))
        assert type(geom).__name__ == ("Cylinder" if s.flat_ends else "Capsule")
