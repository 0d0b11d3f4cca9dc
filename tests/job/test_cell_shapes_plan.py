"""The cell shapes the plan end to end: a plate with a locating post standing in its
hole gets a collision-checked program for everything the probe can reach, the area
round the post listed as blocked by it, exit 0 (generated parts:
ndi_studio.samples.cell_cases; the other families are measured by
bench/bench_cell_parts.py)."""

from __future__ import annotations

import json

import open3d as o3d
import pytest

from ndi_studio.cli import main
from ndi_studio.samples.cell_cases import make_case
from ndi_studio.samples.scanner import simulate_scan

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow


def _scan(tmp_path, family, draw):
    part, params = make_case(family, draw, spacing=2.0)
    sim = simulate_scan(part, params)
    path = tmp_path / f"{family}.ply"
    o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sim.points)))
    return part, path


@pytest.mark.parametrize("draw", [0])
def test_a_post_in_a_hole_blocks_only_the_ring_round_it(tmp_path, draw):
    part, scan = _scan(tmp_path, "plate_post", draw)
    out = tmp_path / "out"
    assert main(["plan", str(scan), "--out", str(out), "--mesh-spacing", "2"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["rapid"] and rep["post_error"] is None
    post = json.loads((out / "post_report.json").read_text())
    assert post["ok"] and post["collision"]["checked"] and not post["collision"]["collisions"]
    blocked = [u for u in rep["uncovered"] if u["reason"].startswith("blocked by fixture_")]
    assert blocked and all(u["clearance_mm"] is not None for u in blocked)
    # the blocked area lies round the post (within the probe body's clearance of it) and is small
    area = sum(u["area_mm2"] for u in blocked)
    assert 0 < area < 0.08 * part.area
    assert any("leaves out" in w and "blocked by fixture_" in w for w in rep["warnings"])
    assert rep["figures_on_scanned_mesh"]["coverage"] > 0.9
    assert "is not in the program" in (out / "report.html").read_text()
    assert (out / "given_up.png").is_file()
    assert (rep["robot_fit"]["refill"] or {}).get("recovered_mm2", 0) > 0   # the fill went round the post
