"""The one job: ``ndi-studio plan`` and the window's session run the same steps, so
the same scan and options give the same bytes from both."""

from __future__ import annotations

from pathlib import Path

from ndi_studio.cli import main
from ndi_studio.gui.session import Session
from ndi_studio.job.options import PlanOptions
import pytest

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

CONTRACT = ("plan.json", "trajectory.csv", "segments/segments.json", "mesh.ply", "post_report.json")


def _files(out: Path) -> dict[str, bytes]:
    names = list(CONTRACT) + [str(p.relative_to(out)) for p in sorted((out / "rapid").glob("*.mod"))]
    return {n: (out / n).read_bytes() for n in names if (out / n).exists()}


def test_the_command_and_the_window_write_the_same_bytes(tmp_path):
    scan = tmp_path / "part.ply"
    assert main(["sample", "airfoil", "--out", str(scan), "--spacing", "2.0"]) == 0
    assert main(["plan", str(scan), "--out", str(tmp_path / "cli"), "--no-picture"]) == 0
    s = Session(options=PlanOptions(picture=False), out_dir=tmp_path / "gui")
    for step in ("scan", "mesh", "segment", "plan", "refine", "export"):
        r = s.run(step, path=scan) if step == "scan" else s.run(step)
        assert r.ok, (step, r.error)
    cli, gui = _files(tmp_path / "cli"), _files(tmp_path / "gui")
    assert "plan.json" in cli and any(k.startswith("rapid/") for k in cli)
    assert cli.keys() == gui.keys()
    different = [k for k in cli if cli[k] != gui[k]]
    assert not different, different
