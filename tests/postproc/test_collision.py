"""Collision-free programs (issue 17): the IRB-120's links, the probe and its water
column against the part, the table and the fixtures, over every motion."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.postproc.collision import JointFrames, densify
from ndi_studio.robots.link_shapes import joint_placements
from ndi_studio.postproc.obstacles import (Obstacle, columns, part_obstacle, read_environment, scan_obstacles,
                                           table_obstacle, write_environment)
from ndi_studio.postproc.post import post_process
from ndi_studio.robots.robot_model import robot_for_cell
from ndi_studio.postproc.sample_plans import line_pass
from ndi_studio.postproc.trajectory import read_trajectory
from ndi_studio.types import Plan, ProbeSpec, SegmentPlan

TABLE_Z = 20.0   # the plates below lie 30 mm above it


def plate(x0, x1, y0, y1, z, step=5.0):
    """A flat rectangle of triangles at height z (mm)."""
    xs, ys = np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
    nx, ny = len(xs), len(ys)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    t = np.vstack([np.column_stack([a, a + ny, a + ny + 1]), np.column_stack([a, a + ny + 1, a + 1])])
    return v, t


def box_points(lo, hi, step=4.0):
    """The top of a box as a scanner sees it (points, mm)."""
    xs, ys = np.arange(lo[0], hi[0] + 1e-9, step), np.arange(lo[1], hi[1] + 1e-9, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, hi[2])])


def two_segment_plan():
    """Segment 0 over a plate at x 290..320, segment 1 over one at x 420..450 (z 50)."""
    return Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((305.0, -40.0, 50.0), (305.0, 40.0, 50.0), 5)]),
                              SegmentPlan(1, [line_pass((435.0, 40.0, 50.0), (435.0, -40.0, 50.0), 5)])],
                extras={"name": "two plates"})


def cell_obstacles(fixture_top):
    va, ta = plate(280.0, 330.0, -60.0, 60.0, 50.0)
    vb, tb = plate(410.0, 460.0, -60.0, 60.0, 50.0)
    part = part_obstacle(np.vstack([va, vb]), np.vstack([ta, tb + len(va)]))
    fixture = box_points((360.0, -80.0), (380.0, 80.0, fixture_top)) if fixture_top else None
    obs = [part, table_obstacle([0.0, 0.0, 1.0, -TABLE_Z])]
    if fixture is not None:
        v, t = columns(fixture, 4.0, TABLE_Z)
        obs.append(Obstacle("fixture_1", "mesh", v, t))
    return obs


def test_joint_frames_are_pinocchios():
    robot = robot_for_cell(load_cell(None))
    qs = np.random.default_rng(3).uniform(-1.5, 1.5, (20, 6))
    rs, ps = JointFrames(robot)(qs)
    for k, q in enumerate(qs):
        r, p = joint_placements(robot, q)
        assert np.abs(p - ps[k]).max() < 1e-9 and np.abs(r - rs[k]).max() < 1e-12


def test_densify_bounds_the_travel_of_every_shape():
    from ndi_studio.postproc.cell_check import collision_model

    cell = load_cell(None)
    robot = robot_for_cell(cell)
    model = collision_model(cell, robot, [])
    q = densify(model.frames, model.shapes, np.array([[0.0, 0.0, 0.0, 0.0, 0.5, 0.0], [1.0, 0.6, -0.4, 1.0, 1.2, 2.0]]),
                5.0)
    assert len(q) > 50
    from ndi_studio.postproc.collision import _segment_points

    a, b = _segment_points(model.frames(q), model.shapes)
    assert np.linalg.norm(np.diff(a, axis=0), axis=2).max() <= 5.0 + 1e-9
    assert np.linalg.norm(np.diff(b, axis=0), axis=2).max() <= 5.0 + 1e-9


def test_tall_fixture_between_segments_is_flown_over(tmp_path, snapshot):
    cell = load_cell(None)
    plan = two_segment_plan()
    # without the fixture the direct transit is used
    free = post_process(plan, cell, tmp_path / "free", "free", obstacles=cell_obstacles(None))
    assert free.summary["collision"]["lifted_transits"] == []
    # a 150 mm fixture stands in the way: the transit goes over it
    res = post_process(plan, cell, tmp_path / "out", "over", obstacles=cell_obstacles(200.0))
    col = json.loads(res.report.read_text())["collision"]
    assert col["checked"] and col["collisions"] == []
    assert "transit segment 0 pass 0 retract → segment 1 pass 0 approach" in col["lifted_transits"]
    assert col["n_vias"] == 2 * len(col["lifted_transits"]) - ("transit home → segment 0 pass 0 approach"
                                                             in col["lifted_transits"])
    assert min(v for d in col["min_clearance_mm"].values() for v in d.values()) >= 0.0
    assert 0.0 <= col["min_clearance_mm"]["probe"]["fixture_1"] < 200.0
    rounded = {k: {o: round(d, 1) for o, d in v.items()} for k, v in col["min_clearance_mm"].items()}
    assert {"lifted": col["lifted_transits"], "clearance": rounded, "n_vias": col["n_vias"]} == snapshot
    text = res.modules[0].read_text()
    assert "MoveJ T_S1_P0_V1" in text and "MoveJ T_S1_P0_V2" in text
    assert text.index("MoveJ T_S1_P0_V2") < text.index("MoveJ T_S1_P0_A")
    tr = read_trajectory(res.trajectory)
    rows = np.flatnonzero(tr["segment"] == 1)
    assert list(tr["index"][rows[:3]]) == [-3, -2, -1]
    assert tr["z"][rows[0]] >= 200.0 and tr["scan"][rows[:2]].sum() == 0


def test_fixture_too_tall_to_pass_is_refused_with_the_links(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(NdiError) as e:
        post_process(two_segment_plan(), load_cell(None), out, "wall", obstacles=cell_obstacles(900.0))
    assert "collid" in str(e.value) and "fixture_1" in str(e.value)
    doc = json.loads((out / "post_report.json").read_text())
    assert doc["ok"] is False and doc["collision"]["collisions"]
    hit = doc["collision"]["collisions"][0]
    assert hit["obstacle"] == "fixture_1" and hit["link"] in ("probe", "water", "wrist", "forearm")
    assert hit["distance_mm"] < 0 and len(hit["closest_point"]) == 3
    assert not list((out / "rapid").glob("*.mod")) if (out / "rapid").exists() else True


def test_forearm_on_the_table_is_refused(tmp_path):
    # a face at 80° to the table, facing the robot, 5 mm above the table: the wrist
    # centre is 40 mm above the TCP and the forearm and the wrist lie on the table
    t = np.radians(80.0)
    normal = (-np.sin(t), 0.0, np.cos(t))
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((420.0, -30.0, 60.0), (420.0, 30.0, 60.0), 4, normal)])])
    obstacles = [table_obstacle([0.0, 0.0, 1.0, -55.0])]
    with pytest.raises(NdiError):
        post_process(plan, load_cell(None), tmp_path, "low", obstacles=obstacles)
    doc = json.loads((tmp_path / "post_report.json").read_text())
    links = {c["link"] for c in doc["collision"]["collisions"]}
    assert "forearm" in {k for k, v in doc["collision"]["min_clearance_mm"].items() if v["table"] < 0}
    assert links and links <= {"forearm", "wrist", "probe", "water"}


def test_environment_round_trip_and_scan_pieces(tmp_path):
    v, t = plate(0.0, 50.0, 0.0, 50.0, 10.0)
    pieces = [box_points((100.0, 0.0), (120.0, 20.0, 80.0)), np.zeros((3, 3))]
    obs = scan_obstacles(v, t, [0.0, 0.0, 1.0, 0.0], pieces, 1.0)
    assert [o.name for o in obs] == ["part", "table", "fixture_1"]       # the 3-point speck is dropped
    assert obs[2].top() == pytest.approx(81.0) and obs[2].bounds[0][2] == pytest.approx(0.0)
    from ndi_studio.meshio import write_triangle_mesh
    import open3d as o3d

    write_triangle_mesh(o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(t)),
                        tmp_path / "mesh.ply")
    back = read_environment(write_environment(tmp_path, obs))
    assert [(o.name, o.kind, o.exempt) for o in back] == [(o.name, o.kind, o.exempt) for o in obs]
    assert np.allclose(back[2].vertices, obs[2].vertices, atol=1e-4)
    (tmp_path / "environment.json").write_text("{}")
    with pytest.raises(NdiError):
        read_environment(tmp_path / "environment.json")


def test_a_scanned_wall_is_not_grown_to_the_far_side_of_its_cells():
    # a 20 mm square post whose sides do not fall on the 4 mm grid: each column spans its
    # points ± the pad, within its cell, so the obstacle is the post plus the pad
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(330.3, 350.3, 4000), rng.uniform(-33.7, -13.7, 4000),
                           rng.uniform(30.0, 130.0, 4000)])
    v, _ = columns(pts, 4.0, 20.0, pad_mm=1.0)
    lo, hi = v.min(axis=0), v.max(axis=0)
    assert np.allclose(lo[:2], pts.min(axis=0)[:2] - 1.0, atol=1e-9)
    assert np.allclose(hi[:2], pts.max(axis=0)[:2] + 1.0, atol=1e-9)
    assert lo[2] == 20.0 and abs(hi[2] - (pts[:, 2].max() + 1.0)) < 1e-9


def test_surface_samples_of_a_dense_mesh_are_about_the_spacing_apart():
    """A 0.5 mm mesh sampled for 3 mm: about as many samples as its area needs (not one
    per vertex), every vertex within the spacing of one, deterministic."""
    from scipy.spatial import cKDTree

    from ndi_studio.postproc.collision import surface_samples

    x, y = np.meshgrid(np.arange(0.0, 100.01, 0.5), np.arange(0.0, 60.01, 0.5), indexing="ij")
    z = 5.0 * np.sin(x / 20.0)
    V = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    nx, ny = x.shape
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    k = (i * ny + j).ravel()
    T = np.concatenate([np.stack([k, k + ny, k + ny + 1], 1), np.stack([k, k + ny + 1, k + 1], 1)])
    s = surface_samples(V, T, 3.0)
    assert len(s) < 0.2 * len(V)                       # 24,000+ vertices
    d, _ = cKDTree(s).query(V)
    assert d.max() <= 3.0
    np.testing.assert_array_equal(s, surface_samples(V, T, 3.0))
