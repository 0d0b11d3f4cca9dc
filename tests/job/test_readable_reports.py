"""Reports, logs and messages a person reads in one screen, and the hostile inputs
that used to be blamed on another cause or recorded as internal errors."""

from __future__ import annotations

import errno
import json
import logging
import math
import numpy as np
import pytest

from ndi_studio.cli import main
from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.job.chain import chain_params
from ndi_studio.logfmt import MAX_LINE, ShortFormatter
from ndi_studio.planio import plan_to_dict, read_plan
from ndi_studio.postproc.post import post_process
from ndi_studio.postproc.sample_plans import line_pass
from ndi_studio.samples.parts import make_part
from ndi_studio.samples.scanner import ScanParams, simulate_scan
from ndi_studio.scan.clean import clean_scan
from ndi_studio.scan.importer import scan_from_arrays
from ndi_studio.transaction import failed_folder, output_folder
from ndi_studio.types import Plan, ProbeSpec, SegmentPlan

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow


def test_many_small_gaps_make_one_note_and_the_pinholes_none(tmp_path):
    """A plate scan (1 mm) with 40 unmeasured patches 6 mm across and 40 holes of the
    meshing's size between them: one warning line for the data gaps, none for the
    pinholes, every gap listed in filled_gaps, and no line over the limit."""
    part = make_part("plate")
    pts = simulate_scan(part, ScanParams(spacing=1.0, seed=2)).points
    gx, gy = np.meshgrid(np.linspace(250, 450, 8), np.linspace(-60, 60, 5))
    gaps = np.column_stack([gx.ravel(), gy.ravel()])
    keep = np.ones(len(pts), bool)
    for c in gaps:
        keep &= np.hypot(*(pts[:, :2] - c).T) > 3.0
    for c in gaps + [12.5, 15.0]:
        keep &= np.hypot(*(pts[:, :2] - c).T) > 1.2
    scan = tmp_path / "holes.ply"
    import open3d as o3d

    o3d.io.write_point_cloud(str(scan), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[keep])))
    out = tmp_path / "out"
    assert main(["plan", str(scan), "--out", str(out), "--no-picture", "--no-rapid", "--mesh-spacing", "1",
                 "--units", "mm"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["warnings"]) <= 20, rep["warnings"]
    gap_lines = [w for w in rep["warnings"] if "data gap" in w]
    assert len(gap_lines) == 1 and "listed in filled_gaps" in gap_lines[0]
    assert len(rep["filled_gaps"]) == len(gaps)
    assert all(len(w) <= MAX_LINE for w in rep["warnings"])


def test_no_log_line_is_longer_than_the_limit():
    rec = logging.LogRecord("ndi_studio", logging.INFO, __file__, 1, "x" * 60_000 + "\nshort", None, None)
    text = ShortFormatter().format(rec)
    assert max(len(line) for line in text.splitlines()) <= MAX_LINE + 40
    assert "more characters" in text and text.endswith("short")


def test_an_unsafe_plan_is_refused_in_one_screen(tmp_path):
    """30 segments, every target out of reach: the message counts per segment and kind
    and leaves the targets to post_report.json."""
    segs = [SegmentPlan(i, [line_pass((700.0 + 5 * i, -50.0, 50.0), (700.0 + 5 * i, 50.0, 50.0), 40)])
            for i in range(30)]
    with pytest.raises(NdiError) as e:
        post_process(Plan(ProbeSpec(), segs), load_cell(None), tmp_path, name="far")
    msg = str(e.value)
    assert len(msg.splitlines()) <= 25 and len(msg) < 6000, msg
    assert "segment 0: 42 targets: unreachable 42 (pass 0)" in msg
    assert "and 20 more segment(s) (840 more)" in msg
    assert len(json.loads((tmp_path / "post_report.json").read_text())["offences"]) >= 30 * 42


def test_quaternions_rounded_to_the_printed_digits_are_read(tmp_path):
    pts = np.column_stack([np.linspace(300, 400, 6), np.zeros(6), np.full(6, 40.0)])
    a = np.radians(33.0)
    q = np.tile([math.cos(a / 2), 0.0, math.sin(a / 2) * 0.6, math.sin(a / 2) * 0.8], (6, 1))
    doc = plan_to_dict(Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((300, 0, 40), (400, 0, 40), 6)])]))
    doc["segments"][0]["passes"][0] = {"points": pts.tolist(), "quats": np.round(q, 4).tolist(), "scan": [True] * 6}
    (tmp_path / "p.json").write_text(json.dumps(doc))
    back = read_plan(tmp_path / "p.json").segments[0].passes[0].quats
    assert np.allclose(np.linalg.norm(back, axis=1), 1.0, atol=1e-12) and np.allclose(back, q, atol=1e-4)
    doc["segments"][0]["passes"][0]["quats"][2] = [0.9, 0.0, 0.0, 0.0]        # really not a rotation
    (tmp_path / "p.json").write_text(json.dumps(doc))
    with pytest.raises(NdiError, match="point 2.*not a rotation"):
        read_plan(tmp_path / "p.json")


def test_a_dense_noisy_scan_is_a_sheet_at_the_chain_spacing():
    """0.068 mm spacing with 0.05 mm noise (a high-density scanner): a surface once
    thinned to the mesh spacing; a cloud of noise is still refused."""
    rng = np.random.default_rng(0)
    x, y = np.meshgrid(np.arange(300, 330, 0.068), np.arange(-15, 15, 0.068))
    plate = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 40.0)])
    clean, _, _ = chain_params()
    clean_scan(scan_from_arrays(plate + rng.normal(0, 0.05, plate.shape), source="dense"), clean)
    cloud = rng.uniform([300, -15, 20], [330, 15, 50], (60_000, 3))
    with pytest.raises(NdiError, match="do not lie on a surface"):
        clean_scan(scan_from_arrays(cloud, source="noise"), clean)


def test_an_os_error_is_a_user_error_in_failed_run_json(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(PermissionError):
        with output_folder(out, "plan"):
            raise PermissionError(errno.EACCES, "Permission denied", str(tmp_path / "scan.ply"))
    doc = json.loads((failed_folder(out) / "failed_run.json").read_text())
    assert doc["kind"] == "user error" and "traceback" not in doc
    assert "scan.ply" in doc["error"] and "Permission denied" in doc["error"]


def test_a_full_disk_names_the_output_folder(tmp_path, monkeypatch, capsys):
    """An OS error without a file name (a write() on a full disk) names --out."""
    from ndi_studio.cli import plan as plan_cli

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(plan_cli, "run", full)         # the parser takes each command's run when it is built
    assert main(["plan", "x.ply", "--out", str(tmp_path / "night")]) == 2
    err = capsys.readouterr().err
    assert f"under {tmp_path / 'night'} (--out)" in err and "No space left" in err
