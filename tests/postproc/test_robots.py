"""The robot registry: every entry's URDF agrees with its kinematics, its IK and
confdata, its link shapes; a second ABB robot (IRB 1200-5/0.9) plans a sample end to
end; an unknown model or an over-heavy tool is a user error."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import open3d as o3d
import pinocchio as pin
import pytest

from ndi_studio.config import default_cell, merge_cell
from ndi_studio.errors import NdiError
from ndi_studio.gui.robot_view import preview_program, robot_mesh
from ndi_studio.robots.analytic import SphericalWristIK, geometry_of
from ndi_studio.postproc.collision import JointFrames
from ndi_studio.robots.confdata import confdata
from ndi_studio.robots.link_shapes import shapes_for_cell, world_capsules
from ndi_studio.postproc.post import Verifier
from ndi_studio.robots.robot_model import RobotModel, ToolFrame, data_path, robot_for_cell
from ndi_studio.postproc.sample_plans import flat_plate_plan
from ndi_studio.robots import model_names, robot_spec

MODELS = model_names()
#: tool0 at zero angles (calibration position), mm: published lengths
TOOL0_AT_ZERO = {"irb120": (374.0, 0.0, 630.0), "irb1200_5_90": (533.0, 0.0, 889.1)}
_AXES = ("z", "y", "y", "x", "y", "x")


def _cell(model):
    return merge_cell(default_cell(), {"robot": {"model": model}}, "test cell")


def _rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _chain_tool0(spec, q):
    """tool0 from the registry's own numbers (offsets, axes z y y x y x, tool0 = link 6
    turned 90° about y), independent of any URDF: (R, p mm)."""
    r, p = np.eye(3), np.zeros(3)
    for off, axis, a in zip(spec.joint_offsets_mm, _AXES, q):
        p = p + r @ np.asarray(off, dtype=float)
        r = r @ _rot(axis, a)
    return r @ _rot("y", np.pi / 2), p


def test_registry_knows_the_models_and_refuses_others():
    assert MODELS == ("irb120", "irb1200_5_90")
    with pytest.raises(NdiError) as e:
        robot_spec("kr6_r900")
    assert "irb1200_5_90" in str(e.value) and "[robot]" in str(e.value)
    with pytest.raises(NdiError, match="payload"):
        merge_cell(default_cell(), {"tool": {"mass_kg": 4.0}}, "cell.toml")      # IRB 120: 3 kg
    heavy = merge_cell(default_cell(), {"robot": {"model": "IRB1200_5_90"}, "tool": {"mass_kg": 4.0}}, "cell.toml")
    assert heavy.robot.model == "irb1200_5_90" and robot_for_cell(heavy).spec.payload_kg == 5.0


@pytest.mark.parametrize("model", MODELS)
def test_fk_agrees_with_pinocchio_on_the_urdf(model):
    spec = robot_spec(model)
    raw = pin.buildModelFromUrdf(str(data_path(spec.urdf)))
    data = raw.createData()
    fid = raw.getFrameId(spec.tip_frame)
    robot = RobotModel.from_spec(spec)
    frames = JointFrames(robot)
    rng = np.random.default_rng(7)
    qs = rng.uniform(raw.lowerPositionLimit, raw.upperPositionLimit, size=(40, 6))
    qs[0] = 0.0
    rs, ps = frames(qs)
    for q, r_j, p_j in zip(qs, rs, ps):
        pin.forwardKinematics(raw, data, q)
        pin.updateFramePlacements(raw, data)
        m = data.oMf[fid]
        r_chain, p_chain = _chain_tool0(spec, q)
        np.testing.assert_allclose(m.translation * 1000.0, p_chain, atol=1e-6)
        np.testing.assert_allclose(m.rotation, r_chain, atol=1e-9)
        r_model, p_model = robot.fk(q)                    # no tool: the TCP is tool0
        np.testing.assert_allclose(p_model, p_chain, atol=1e-6)
        np.testing.assert_allclose(p_j, np.array([np.array(data.oMi[j].translation) for j in range(7)]) * 1000.0,
                                   atol=1e-6)
    np.testing.assert_allclose(robot.fk(np.zeros(6))[1], TOOL0_AT_ZERO[model], atol=1e-6)
    g = geometry_of(robot)
    assert g is not None and abs(g.reach_max - spec.reach_mm) < 1.0
    lo, hi = np.degrees(robot.lower), np.degrees(robot.upper)
    assert np.all(lo < 0) and np.all(hi > 0) and np.all(robot.velocity > 0)


@pytest.mark.parametrize("model", MODELS)
def test_closed_form_ik_and_confdata_on_every_branch(model):
    robot = RobotModel.from_spec(model, ToolFrame((0.0, 0.0, 160.0)))
    g = geometry_of(robot)
    ik = SphericalWristIK(robot, g)
    rng = np.random.default_rng(3)
    q = rng.uniform(robot.lower * 0.9, robot.upper * 0.9, size=(300, 6))
    q[:, 4] = np.where(np.abs(q[:, 4]) < 0.1, 0.3, q[:, 4])          # away from the wrist singularity
    r, p = robot.fk_batch(q)
    branches = ik.solve(r, p)
    found = np.zeros(len(q), dtype=bool)
    for b in range(8):
        qb = branches.q[b]
        ok = np.isfinite(qb).all(axis=1)
        assert ok.mean() > 0.5
        r2, p2 = robot.fk_batch(qb[ok])
        np.testing.assert_allclose(p2, p[ok], atol=1e-6)
        np.testing.assert_allclose(r2, r[ok], atol=1e-9)
        assert np.all(confdata(qb[ok], g)[:, 3] == b)               # the branch is ABB's cfx
        d = np.abs((qb[ok] - q[ok] + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        found[ok] |= d < 1e-6
    assert found.all()                                              # the drawn q is one of the eight


@pytest.mark.parametrize("model", MODELS)
def test_link_shapes_follow_the_arm(model):
    cell = _cell(model)
    robot = robot_for_cell(cell)
    shapes = shapes_for_cell(cell, robot)
    assert [s.name for s in shapes] == ["base", "upper_arm", "elbow", "forearm", "wrist", "probe", "water"]
    q = np.radians([20.0, 30.0, -20.0, 40.0, 50.0, 60.0])
    names, a, b, _ = world_capsules(robot, shapes, q)
    _, p_joints = robot.joint_origins(q)
    assert np.allclose(a[0], 0.0) and np.isclose(b[0][2], p_joints[1][2])   # floor → axis 2
    for k, name in enumerate(names[1:5], start=1):                           # joint k+1 → k+2
        np.testing.assert_allclose(a[k], p_joints[k], atol=1e-6)
        np.testing.assert_allclose(b[k], p_joints[k + 1], atol=1e-6)
    np.testing.assert_allclose(b[-1], robot.fk(q)[1], atol=1e-6)             # the water column ends at the TCP
    mesh = robot_mesh(robot, q, shapes)
    assert len(mesh.triangles) > 100


def test_the_window_previews_a_plan_on_the_irb1200():
    cell = _cell("irb1200_5_90")
    verifier = Verifier(cell)
    plan = flat_plate_plan()
    for p in plan.passes():
        p.points[:, 0] += 150.0                       # into the larger arm's comfortable range
    preview = preview_program(plan, cell, verifier)
    assert preview.n_failed == 0 and np.isfinite(preview.q).all()
    _, p = verifier.robot.fk_batch(preview.q)
    np.testing.assert_allclose(p, preview.position, atol=0.01)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "ndi_studio", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def test_a_sample_planned_for_the_irb1200_end_to_end(tmp_path):
    """The plate sample, moved 180 mm out (beyond the IRB-120's reach, well inside the
    IRB 1200's), planned with ``[robot] model = "irb1200_5_90"``: RAPID written for
    that robot, every target's joints put its TCP on the target, coverage on the truth."""
    r = _cli("sample", "plate", "--out", tmp_path / "scan.ply", "--truth", tmp_path / "truth.ply",
             "--spacing", "1.0", "--seed", "0")
    assert r.returncode == 0, r.stderr
    for name, read, write in (("scan.ply", o3d.io.read_point_cloud, o3d.io.write_point_cloud),
                              ("truth.ply", o3d.io.read_triangle_mesh, o3d.io.write_triangle_mesh)):
        g = read(str(tmp_path / name))
        g.translate((180.0, 0.0, 0.0))
        assert write(str(tmp_path / f"moved_{name}"), g)
    (tmp_path / "cell.toml").write_text('[robot]\nmodel = "irb1200_5_90"\n')
    out = tmp_path / "out"
    r = _cli("plan", tmp_path / "moved_scan.ply", "--cell", tmp_path / "cell.toml", "--out", out, "--no-picture")
    assert r.returncode == 0, r.stderr
    mod = (out / "rapid" / "moved_scan.mod").read_text()
    assert "! Robot: ABB IRB 1200-5/0.9" in mod and "TriggL" in mod
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    q = np.radians([[float(row[f"j{k}"]) for k in range(1, 7)] for row in rows])
    xyz = np.array([[float(row[k]) for k in "xyz"] for row in rows])
    cell = merge_cell(default_cell(), {"robot": {"model": "irb1200_5_90"}}, "cell.toml")
    irb1200 = robot_for_cell(cell)
    assert irb1200.within_limits(q).all()
    np.testing.assert_allclose(irb1200.fk_batch(q)[1], xyz, atol=0.05)
    irb120 = robot_for_cell(default_cell())
    far = np.hypot(xyz[:, 0], xyz[:, 1]) > 600.0
    assert far.mean() > 0.3                              # much of the part is beyond the IRB-120's reach
    post = json.loads((out / "post_report.json").read_text())
    assert post["collision"]["checked"] and not post["collision"]["collisions"]
    r = _cli("evaluate", tmp_path / "moved_truth.ply", out / "plan.json")
    assert r.returncode == 0, r.stderr
    fig = json.loads(r.stdout.strip().splitlines()[-1])
    assert fig["coverage"] >= 0.98 and fig["edge_coverage"] >= 0.97
    g120 = geometry_of(irb120)
    wc = xyz[far] + np.array([0.0, 0.0, 160.0 + g120.d6])         # tool pointing down, roughly
    assert (np.hypot(np.hypot(wc[:, 0], wc[:, 1]), wc[:, 2] - g120.d1) > g120.reach_max).any()
