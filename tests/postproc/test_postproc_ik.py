"""Inverse kinematics: closed form vs Pinocchio FK, DLS round trips on two robots,
whole passes in one configuration."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.config import load_cell
from ndi_studio.robots.analytic import SphericalWristIK, geometry_of
from ndi_studio.robots.checks import JUMP, SPEED, WRIST, CheckLimits
from ndi_studio.robots.ik import PassSolver, dls, pose_errors, solve_ik
from ndi_studio.robots.robot_model import RobotModel, example_robot_urdf, plan_to_tool_rotation
from ndi_studio.postproc.sample_plans import line_pass

TOL_MM, TOL_DEG = 0.01, 0.01


@pytest.fixture(scope="module")
def irb():
    return RobotModel.irb120(load_cell(None).tool)


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), "tool0", name="ur5",
                                wrist_joint=4)


def random_q(robot, n, seed, shrink=0.95):
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.lower, -np.pi) * shrink
    hi = np.minimum(robot.upper, np.pi) * shrink
    return rng.uniform(lo, hi, size=(n, robot.nq))


def test_structure_detection(irb, ur5):
    g = geometry_of(irb)
    assert (g.d1, g.a2, g.c4, g.a4, g.d6) == (290.0, 270.0, 70.0, 302.0, 72.0)
    assert g.reach_max == pytest.approx(270 + np.hypot(302, 70))
    assert geometry_of(ur5) is None


def test_closed_form_all_branches_reproduce_pose(irb):
    q = random_q(irb, 400, seed=1)
    r, p = irb.fk_batch(q)
    br = SphericalWristIK(irb, geometry_of(irb)).solve(r, p)
    found = np.zeros(len(q), dtype=bool)
    for b in range(8):
        ok = np.isfinite(br.q[b]).all(axis=1)
        assert ok.all()  # every random posture is reachable in all eight configurations
        pos, rot = pose_errors(irb, br.q[b], r, p)
        assert pos.max() < 1e-6 and rot.max() < 1e-6
        d = np.angle(np.exp(1j * (br.q[b] - q)))
        found |= np.abs(d).max(axis=1) < 1e-9
    assert found.all()  # the original posture is one of the eight


def test_dls_round_trip_ur5(ur5):
    """FK -> IK on random reachable poses of a second robot (example-robot-data UR5)."""
    q = random_q(ur5, 25, seed=7)
    for qi in q:
        r, p = ur5.fk(qi)
        sol = solve_ik(ur5, r, p)
        assert sol is not None
        pos, rot = pose_errors(ur5, sol, r, p)
        assert pos[0] < TOL_MM and rot[0] < TOL_DEG
        assert ur5.within_limits(sol)


def test_dls_round_trip_irb120(irb):
    rng = np.random.default_rng(3)
    for qi in random_q(irb, 20, seed=4):
        r, p = irb.fk(qi)
        sol, ok = dls(irb, r, p, qi + rng.normal(scale=0.2, size=6))
        assert ok
        pos, rot = pose_errors(irb, sol, r, p)
        assert pos[0] < 1e-6 and rot[0] < 1e-6


def _pass_poses(p):
    from ndi_studio.geometry import quat_to_matrix
    return plan_to_tool_rotation(quat_to_matrix(p.quats)), p.points


def test_pass_one_configuration_both_paths(irb, ur5):
    r, p = _pass_poses(line_pass((350.0, -100.0, 50.0), (350.0, 100.0, 50.0), 101))
    dt = np.full(100, 2.0 / 50.0)
    for robot in (irb, ur5):
        sol = PassSolver(robot).solve(r, p, dt=dt)
        assert sol.ok, np.bincount(sol.flags)
        assert np.nanmax(sol.fk_pos_mm) < TOL_MM and np.nanmax(sol.fk_rot_deg) < TOL_DEG
        assert np.degrees(np.abs(np.diff(sol.q, axis=0))).max() < 5.0  # continuous, no flips
    # IRB-120: the branch is ABB's cfx and stays the same along the pass
    from ndi_studio.robots.confdata import confdata
    sol = PassSolver(irb).solve(r, p, dt=dt)
    cfx = confdata(sol.q, geometry_of(irb))[:, 3]
    assert (cfx == sol.branch).all()


def test_axis6_turns_kept_continuous(irb):
    """A pass that spins 300 deg about the normal: axis 6 runs past 180 deg without a jump."""
    r, p = _pass_poses(line_pass((350.0, -30.0, 50.0), (350.0, 30.0, 50.0), 121, spin_deg=300.0))
    sol = PassSolver(irb, CheckLimits(speed_factor=10.0)).solve(r, p, dt=np.full(120, 1.0))
    assert sol.ok
    j6 = np.degrees(sol.q[:, 5])
    assert j6.max() - j6.min() > 290
    assert np.abs(np.diff(j6)).max() < 5


def test_wrist_singularity_flagged(irb):
    """Tool horizontal along the forearm at the calibration height: |j5| ~ 0 everywhere
    that the limits allow."""
    n = (-1.0, 0.0, 0.0)  # plan normal towards the robot -> tool z along +x
    r, p = _pass_poses(line_pass((534.0, -8.0, 630.0), (534.0, 8.0, 630.0), 5, normal=n))
    sol = PassSolver(irb).solve(r, p)
    assert (sol.flags & WRIST).any()
    assert not sol.ok


def test_speed_and_jump_flagged(irb):
    r, p = _pass_poses(line_pass((350.0, 0.0, 50.0), (350.0, 1.0, 50.0), 2, spin_deg=90.0))
    # 90 deg of axis 6 in 0.02 s
    sol = PassSolver(irb).solve(r, p, dt=np.array([0.02]))
    assert sol.flags[1] & SPEED
    assert sol.flags[1] & JUMP
    assert sol.checks.speed_joint[1] == 5
    # slow enough: fine
    sol = PassSolver(irb, CheckLimits(max_step_deg=120.0)).solve(r, p, dt=np.array([1.0]))
    assert sol.ok
