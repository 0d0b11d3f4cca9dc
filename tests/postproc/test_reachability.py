"""Reachability at the scanned placement (:mod:`ndi_studio.postproc.reachability`):
the share of a part's area the robot can inspect where it lies, with the reasons."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ndi_studio.cli import main
from ndi_studio.config import load_cell
from ndi_studio.postproc.post import Verifier
from ndi_studio.postproc.reachability import reachability
from ndi_studio.surface.topology import mesh_arrays
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan
from tests.helpers.built import PLATE_PLAN
from tests.helpers.planner_meshes import panel, rectangle

CELL = load_cell(None)


def _plate(cx: float):
    return mesh_arrays(panel(rectangle(200, 150, cx, 0), lambda x, y: 40.0 + 0.0 * x, h=4.0))


def test_a_plate_in_front_of_the_robot_is_reachable_everywhere():
    r = reachability(*_plate(350.0), CELL)
    assert r.share == 1.0 and r.unreachable_mm2 == 0.0 and not r.reasons
    assert r.area_mm2 == pytest.approx(200 * 150, rel=1e-6) and r.samples > 1000


def test_a_plate_half_out_of_reach_says_how_much_and_why():
    shares = [reachability(*_plate(cx), CELL).share for cx in (500.0, 560.0, 620.0, 800.0)]
    assert shares == sorted(shares, reverse=True) and shares[-1] == 0.0
    r = reachability(*_plate(560.0), CELL)
    assert 0.2 < r.share < 0.8 and r.reasons.get("unreachable", 0) > 0
    assert r.unreachable_mm2 == pytest.approx((1 - r.share) * r.area_mm2)
    assert reachability(*_plate(560.0), CELL).to_dict() == r.to_dict()          # deterministic
    # the post-processor agrees: a pass over the unreachable points fails, one over the reachable ones passes
    def offences(points):
        pts = np.column_stack([np.full(5, points[0]), np.linspace(-20.0, 20.0, 5), np.full(5, 40.0)])
        q = np.tile([np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], (5, 1))            # x along +y (travel), z up
        plan = Plan(ProbeSpec(), [SegmentPlan(0, [Pass(pts, q, np.ones(5, bool))])])
        return Verifier(CELL).verify(plan).offences

    far_x = float(r.unreachable_points[:, 0].max())
    assert offences([far_x]) and not offences([470.0])      # the plate's far rim fails, its near side passes


def test_report_json_says_the_reachability(built, tmp_path):
    planned = built(*PLATE_PLAN)          # the 2 mm plate planned (read only)
    scan = planned / "plate.ply"
    rep = json.loads((planned / "plan" / "report.json").read_text())
    assert rep["reachability"]["share"] == 1.0 and rep["reachability"]["samples"] > 500
    assert "Every point of the part" in (planned / "plan" / "report.html").read_text()
    # the same plate 250 mm further out: a program for the part the robot reaches; the report says how much
    # that is, with a picture, what the program leaves out, and where to put the part for all of it
    import open3d as o3d

    pc = o3d.io.read_point_cloud(str(scan))
    pc.points = o3d.utility.Vector3dVector(np.asarray(pc.points) + [250.0, 0.0, 0.0])
    o3d.io.write_point_cloud(str(tmp_path / "far.ply"), pc)
    assert main(["plan", str(tmp_path / "far.ply"), "--out", str(tmp_path / "far"), "--mesh-spacing", "2"]) == 0
    far = tmp_path / "far"
    rep = json.loads((far / "report.json").read_text())
    r = rep["reachability"]
    assert 0.2 < r["share"] < 0.7 and r["reasons"]["unreachable"] > 0
    assert any(w.startswith("reachability ") for w in rep["warnings"])
    assert (far / "reachability.png").is_file() and "% reachable" in (far / "report.html").read_text()
    left = sum(u["area_mm2"] for u in rep["uncovered"] if u["reason"] == "unreachable where the part lies")
    # what the program leaves out is what the reachability figure says the robot cannot reach (within
    # a footprint's width along the boundary between the two)
    assert abs(left - r["unreachable_mm2"]) < 0.1 * r["area_mm2"]
    assert rep["rapid"] and rep["suggested_placement"]["instruction"].startswith("move the part")
    assert (far / "given_up.png").is_file() and "is not in the program" in (far / "report.html").read_text()
    post = json.loads((far / "post_report.json").read_text())
    assert post["ok"] and post["collision"]["checked"] and not post["collision"]["collisions"]


def test_the_tilts_the_robot_fit_uses_count():
    """The sample taper, which gets RAPID where it lies, is reachable everywhere only
    with the robot fit's probe tilts (its wrist-singular poses untilted)."""
    from ndi_studio.samples.parts import make_part

    V, T = mesh_arrays(make_part("taper").mesh)
    flat = reachability(V, T, CELL, tilts_deg=())
    full = reachability(V, T, CELL)
    assert flat.share < 1.0 and "wrist singularity" in flat.reasons
    assert full.share == 1.0
