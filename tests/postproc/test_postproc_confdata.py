"""confdata: each bit against its geometric meaning, computed from Pinocchio's FK."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.robots.analytic import SphericalWristIK, geometry_of
from ndi_studio.robots.confdata import confdata, quadrant
from ndi_studio.robots.robot_model import RobotModel, ToolFrame


@pytest.fixture(scope="module")
def irb():
    return RobotModel.irb120(ToolFrame((0.0, 0.0, 160.0)))


def _samples(robot, n=600, seed=11):
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.lower, robot.upper, size=(n, 6))
    return q


def test_quadrant():
    np.testing.assert_array_equal(quadrant(np.radians([0, 45, 90, 179, -1, -90, -91, 359, -400])),
                                  [0, 0, 1, 1, -1, -1, -2, 3, -5])


def test_bits_match_geometry(irb):
    g = geometry_of(irb)
    q = _samples(irb)
    conf = confdata(q, g)
    for qi, c in zip(q, conf):
        rots, org = irb.joint_origins(qi)
        wc = org[4]  # joint 5 origin = wrist centre
        # cf1: angle of link 1's x axis about the base z
        x1 = rots[0][:, 0]
        assert c[0] == int(np.floor(np.degrees(np.arctan2(x1[1], x1[0])) / 90.0 + 1e-12))
        # cf4: rotation of link 4 relative to link 3 about the forearm axis
        rel = rots[2].T @ rots[3]
        assert c[1] == int(np.floor(np.degrees(np.arctan2(rel[2, 1], rel[1, 1])) / 90.0 + 1e-12))
        # cf6: the geometry fixes axis 6 modulo a turn -> quadrant modulo 4
        rel6 = rots[4].T @ rots[5]
        a6 = np.degrees(np.arctan2(rel6[2, 1], rel6[1, 1]))
        assert c[2] % 4 == int(np.floor(a6 / 90.0 + 1e-12)) % 4
        # cfx bit 2: wrist centre behind axis 1 (against link 1's x axis)
        behind1 = np.dot(wc - org[1], rots[0][:, 0]) < 0
        # cfx bit 1: wrist centre behind the lower arm (line joint 2 - joint 3), forward = link 2 x
        behind_lower = np.dot(wc - org[1], rots[1][:, 0]) < 0
        # cfx bit 0: axis 5 negative <=> flange x tilted towards +z of link 4 (Ry(q5) x = (c, 0, -s))
        negative5 = np.dot(rots[5][:, 0], rots[3][:, 2]) > 0
        assert c[3] == 4 * behind1 + 2 * behind_lower + negative5


def test_closed_form_branch_is_cfx(irb):
    """Branch b of the closed-form IK lands in configuration cfx = b (where it exists)."""
    g = geometry_of(irb)
    q = _samples(irb, n=200, seed=5)
    r, p = irb.fk_batch(q)
    br = SphericalWristIK(irb, g).solve(r, p)
    for b in range(8):
        ok = np.isfinite(br.q[b]).all(axis=1) & (np.abs(np.sin(br.q[b][:, 4])) > 1e-6)
        assert ok.sum() > 150
        assert (confdata(br.q[b][ok], g)[:, 3] == b).all()


def test_calibration_position_is_cfx0(irb):
    g = geometry_of(irb)
    np.testing.assert_array_equal(confdata(np.radians([[0, 0, 0, 0, 30, 0]]), g), [[0, 0, 0, 0]])
    np.testing.assert_array_equal(confdata(np.radians([[100, 0, 0, -10, -30, 200]]), g), [[1, -1, 2, 1]])
