"""report.html: one self-contained file, the scan map embedded, every string escaped."""

from __future__ import annotations

import base64
import re

from ndi_studio.cli import main


def test_report_html_embeds_the_pictures_and_escapes_names(tmp_path):
    scan = tmp_path / "<script>alert(1)<.ply"
    assert main(["sample", "plate", "--out", str(scan), "--spacing", "2.0"]) == 0
    out = tmp_path / "out"
    assert main(["plan", str(scan), "--out", str(out)]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;.ply" in page
    imgs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert imgs and base64.b64decode(imgs[0])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not re.search(r'src="(?!data:)', page)          # nothing fetched from elsewhere
    for words in ("coverage", "Uncovered patches", "Robot program", "Every target is reachable", "scan sha256"):
        assert words in page
