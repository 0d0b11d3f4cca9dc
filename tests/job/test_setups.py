"""A part no single placement of the robot reaches: its setups are the result (exit 0),
each with its verified, collision-checked program, and every pass in one of them."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d

from ndi_studio.cli import main
from ndi_studio.samples.parts import ParamSurface, build_part, rounded_rectangle
from ndi_studio.samples.scanner import ScanParams, simulate_scan
import pytest

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow


def test_a_part_larger_than_the_reach_is_planned_in_setups(tmp_path):
    surf = ParamSurface(lambda uv: np.column_stack([450.0 + uv[:, 0], uv[:, 1], np.full(len(uv), 20.0)]))
    part = build_part("big plate", "", [rounded_rectangle(500.0, 500.0, 10.0)], surf, 500.0 * 500.0)
    pts = simulate_scan(part, ScanParams(spacing=2.5, seed=3)).points
    scan = tmp_path / "big.ply"
    o3d.io.write_point_cloud(str(scan), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    out = tmp_path / "out"
    assert main(["plan", str(scan), "--out", str(out), "--no-picture", "--mesh-spacing", "2.5"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["setups"]) >= 2 and rep["unplaced_passes"] == []
    whole = rep["setups_plan"]["passes_per_segment"]         # the plan before the fit cut what is out of reach
    every = {(int(sid), i) for sid, n in whole.items() for i in range(n)}
    assert {tuple(p) for s in rep["setups"] for p in s["passes"]} == every          # every pass in a setup
    for k, s in enumerate(rep["setups"], start=1):
        folder = out / "setups" / f"{k:02d}"
        assert s["rapid"] and all((out / m).is_file() for m in s["rapid"])
        post = json.loads((folder / "post_report.json").read_text())
        assert post["ok"] and post["collision"]["checked"] and not post["collision"]["collisions"]
    u = rep["setups_union"]
    assert u["coverage"] >= 0.99 and u["edge_coverage"] >= 0.98 and u["setups"] == len(rep["setups"])
    assert any("setups" in w and "collision-checked" in w for w in rep["warnings"])
    # where it lies, the program inspects what the robot reaches, and says what it leaves out
    assert rep["rapid"] and (out / "rapid").is_dir()
    left = [u for u in rep["uncovered"] if u["reason"] == "unreachable where the part lies"]
    assert left and sum(u["area_mm2"] for u in left) > 0.2 * 500 * 500
    assert 0.2 < rep["figures_on_scanned_mesh"]["coverage"] < 0.95
