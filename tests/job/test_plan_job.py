"""`ndi-studio plan` end to end: a simulated scan in, plan.json + verified RAPID out,
byte-identical on a second run, judged on the part's true surface; bad flags exit 2
and write nothing."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ndi_studio.cli.plan import parse_mesh_spacing
from ndi_studio.errors import NdiError
from ndi_studio.planio import read_plan
from tests.helpers.built import PLATE_SCAN

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "ndi_studio", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def plate_scan(built):
    """plate.ply and plate_truth.ply (read only: the tests write under tmp_path)."""
    return built(*PLATE_SCAN)


def test_plan_command_writes_a_deterministic_verified_program(plate_scan, tmp_path):
    d = plate_scan
    runs = []
    for name in ("a", "b"):
        r = _cli("plan", d / "plate.ply", "--out", tmp_path / name, "--no-picture", "--mesh-spacing", "1")
        assert r.returncode == 0, r.stderr
        runs.append(tmp_path / name)
    a, b = runs
    for f in ("plan.json", "rapid/plate.mod", "trajectory.csv", "mesh.ply"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f"{f} differs between two identical runs"
    plan = read_plan(a / "plan.json")
    assert plan.segments and all(s.passes for s in plan.segments)
    prov = json.loads((a / "plan.json").read_text())["provenance"]
    assert prov["options"]["mesh_spacing"] == 1.0
    mod = (a / "rapid" / "plate.mod").read_text()
    assert "MODULE" in mod and "TriggL" in mod and "ENDMODULE" in mod
    assert not list(a.rglob("*.tmp*")), "a temporary file was left behind"
    # judged on the true surface with the project's coverage model
    r = _cli("evaluate", d / "plate_truth.ply", a / "plan.json")
    assert r.returncode == 0, r.stderr
    fig = json.loads(r.stdout.strip().splitlines()[-1])
    assert fig["coverage"] >= 0.99 and fig["edge_coverage"] >= 0.95


@pytest.mark.parametrize("value", ["-1", "25", "nan"])
def test_bad_mesh_spacing_is_a_user_error_and_writes_nothing(plate_scan, tmp_path, value):
    out = tmp_path / f"bad{value}"
    r = _cli("plan", plate_scan / "plate.ply", "--out", out, "--mesh-spacing", value)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "--mesh-spacing" in r.stderr
    assert not out.exists()


def test_mesh_spacing_zero_keeps_every_point():
    assert parse_mesh_spacing(0) is None
    assert parse_mesh_spacing(0.5) == 0.5
    with pytest.raises(NdiError):
        parse_mesh_spacing(-0.5)


def test_no_headlands_reaches_the_planner_and_is_refused_for_other_methods(plate_scan, tmp_path):
    out = tmp_path / "nohead"
    r = _cli("plan", plate_scan / "plate.ply", "--out", out, "--no-headlands", "--no-rapid", "--no-picture",
             "--mesh-spacing", "1")
    assert r.returncode == 0, r.stderr
    d = json.loads((out / "plan.json").read_text())
    assert d["provenance"]["options"]["headlands"] is False
    assert d["planner"]["params"]["headlands"] is False
    bad = tmp_path / "nohead_raster"
    r = _cli("plan", plate_scan / "plate.ply", "--out", bad, "--no-headlands", "--method", "raster")
    assert r.returncode == 2 and "--no-headlands" in r.stderr and not bad.exists()
