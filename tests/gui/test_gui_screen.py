"""The window's pixels on the X screen: the log strip draws its text once while it
scrolls (issue 38: the lines it scrolled past stayed behind, faint), and an 8-bit X
screen is refused with a user error before any window opens.

The log test runs tests/gui/log_frames.py on a private Xvfb (the real window, an empty
session, a log that gains an entry every frame; no plan) and compares the log strip of
each grab taken while it scrolls with the same lines left unchanged for eight frames.
Figures (1000x700 window, Open3D 0.19, llvmpipe, 2 cores, 4 grabs a run, 2 runs each):
with the strip's old translucent background 2.8 % to 15 % of the strip's pixels differed
by more than 3 levels (ghosts of the previous frame's lines: up to 34 levels, 0.18 of the
text's contrast); with the opaque one none, in every grab (the largest difference 0).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

HARNESS = Path(__file__).with_name("log_frames.py")
ROOT = Path(__file__).resolve().parents[2]
GHOST_LEVELS = 3          # a pixel of the strip differing by more than this is not the lines drawn once
GHOST_SHARE = 0.002       # ... and at most this share of the strip may (measured: 0 fixed, >= 0.027 ghosted)


def _env(display: str) -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return dict(os.environ, DISPLAY=display, PYTHONPATH=path)


def _strip(png: Path, box: list[int]) -> np.ndarray:
    """The log strip of a window picture (2 pixels in from its edges), RGB as int."""
    x, y, w, h = box
    return cv2.imread(str(png))[y + 2:y + h - 2, x + 2:x + w - 2, ::-1].astype(int)


@pytest.mark.slow
def test_gui_log_is_drawn_once_while_it_scrolls(xvfb_display, tmp_path):
    out = tmp_path / "frames"
    r = subprocess.run([sys.executable, str(HARNESS), str(out)], env=_env(xvfb_display), cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    doc = json.loads((out / "frames.json").read_text())
    pairs = [i for i, g in enumerate(doc["grabs"], 1) if g["shown"] is not None and g["still"]]
    assert len(pairs) >= 2, doc["grabs"]          # the grabs showed scrolling frames, each redrawn still
    shares = []
    for i in pairs:
        scrolled, still = _strip(out / f"scroll_{i:02d}.png", doc["log_box"]), \
            _strip(out / f"still_{i:02d}.png", doc["log_box"])
        assert (still.max(axis=2) > 150).mean() > 0.02    # the lines are there (bright text on the dark strip)
        diff = np.abs(scrolled - still).max(axis=2)
        shares.append(round(float((diff > GHOST_LEVELS).mean()), 4))
    assert max(shares) <= GHOST_SHARE, f"share of the log strip off the lines drawn once, per grab: {shares}"


def test_gui_refuses_an_8_bit_screen(xvfb_8bit_display, tmp_path):
    png = tmp_path / "shot.png"
    r = subprocess.run([sys.executable, "-m", "ndi_studio", "gui", "--screenshot", str(png), "--size", "640x480",
                        "--timeout", "60"], env=_env(xvfb_8bit_display), cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stdout[-2000:] + r.stderr[-2000:]
    assert f"the X screen {xvfb_8bit_display} is 8-bit" in r.stderr
    assert "-screen 0 WIDTHxHEIGHTx24" in r.stderr           # what to do
    assert "Traceback" not in r.stderr and not png.exists() and not list(tmp_path.glob("*.tmp*"))
