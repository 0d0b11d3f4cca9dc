"""report.html: one self-contained file, the scan map embedded, every string escaped."""

from __future__ import annotations

import base64
import json
import re

from ndi_studio.cli import main
import pytest

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow


def test_report_html_embeds_the_pictures_and_escapes_names(tmp_path):
    scan = tmp_path / "<script>alert(1)<.ply"
    truth = tmp_path / "true <b>surface</b>.ply"
    assert main(["sample", "plate", "--out", str(scan), "--truth", str(truth), "--spacing", "2.0"]) == 0
    out = tmp_path / "out"
    assert main(["plan", str(scan), "--out", str(out), "--truth", str(truth)]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;.ply" in page
    assert "<b>surface" not in page and "true &lt;b&gt;surface&lt;/b&gt;.ply" in page
    imgs = re.findall(r'<img alt="([^"]+)" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    # the segments, the passes in run order, the scan map, the scan map on the true surface
    assert [a for a, _ in imgs] == ["segments", "passes in run order", "scan map on the scanned mesh",
                                    "scan map on the true surface"]
    assert all(base64.b64decode(b)[:8] == b"\x89PNG\r\n\x1a\n" for _, b in imgs)
    assert "Coverage on the true surface" in page
    rep = json.loads((out / "report.json").read_text())
    on_truth, on_scan = rep["figures_on_true_surface"], rep["figures_on_scanned_mesh"]
    # the same plan on the true plate (its edges a fraction of a point spacing outside the scanned ones)
    assert on_truth["passes"] == on_scan["passes"] and 0.9 < on_truth["coverage"] <= 1.0
    assert on_truth["area_mm2"] > on_scan["area_mm2"]
    assert not re.search(r'src="(?!data:)', page)          # nothing fetched from elsewhere
    for words in ("coverage", "Uncovered patches", "Robot program", "Every target is reachable", "scan sha256"):
        assert words in page
