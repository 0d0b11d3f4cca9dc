"""The window's scripted actions (``--script``), and the whole window under Xvfb.

Malformed actions are refused before any window opens. The whole-window test runs
``ndi-studio gui --script mesh,segment,plan,refine,robot,export --shots DIR`` on a
private Xvfb screen (Filament's OpenGL backend on Mesa's llvmpipe) and checks the
picture saved after every step: geometry in the view, the view changed from one step
to the next, the scan-map colours after Refine with no background-coloured cracks
inside the part, and the robot drawn after *Check on the robot*.

Its thresholds are set against the figures of passing runs (2 mm plate, 1000x700
window, Open3D 0.19, 2 cores; the same in 3 of 3 runs, the suite running beside two
of them): part pixels in the view 0.45-0.55 (threshold 0.2); the view changed between
steps by 0.032 (plan -> refine) to 0.27 (threshold 0.01); after Refine green 0.18 and
blue 0.036 of the view (0.05, 0.01); 31 crack pixels in 134,937 part pixels (0.2 %);
the robot's pixels 0.054 of the view (0.02).
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.gui.test_gui import _run_gui

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

STEPS = ("scan", "mesh", "segment", "plan", "refine", "robot", "export")
DRAWN = STEPS[:-1]        # export changes no geometry


@pytest.mark.parametrize("bad, why", [("corner:1;2", "takes 3 number"), ("edges:v3", "v1, v2 or auto"),
                                      ("edge:1;2", "takes 3 number"),
                                      ("cancel:lunch", "takes a step"), ("frobnicate", "frobnicate")])
def test_gui_script_refuses_bad_actions(bad, why, capsys):
    from ndi_studio.cli import gui as gui_cli

    assert gui_cli.main(["--script", f"scan,{bad}"]) == 2
    assert why in capsys.readouterr().err


def _view(img: np.ndarray) -> np.ndarray:
    """The 3-D view of a 1000x700 window picture: left of the panel, above the log."""
    return img[10:440, 10:560].astype(int)


def _background(view: np.ndarray) -> np.ndarray:
    """The view's background colour: the commonest colour of its right and bottom border
    (the figures overlay sits top left; the part is framed in the middle)."""
    border = np.concatenate([view[:, -3:].reshape(-1, 3), view[-3:].reshape(-1, 3)])
    colours, counts = np.unique(border, axis=0, return_counts=True)
    return colours[np.argmax(counts)]


def _part_mask(view: np.ndarray, background: np.ndarray) -> np.ndarray:
    return np.abs(view - background).max(axis=2) > 12


def test_gui_every_step_is_drawn_under_xvfb(xvfb_display, plate, tmp_path):
    shots = tmp_path / "shots"
    args = (plate, "--out", tmp_path / "out", "--script", ",".join(STEPS[1:]), "--shots", shots,
            "--size", "1000x700", "--timeout", "300")
    r = _run_gui(xvfb_display, tmp_path, *args)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "FEngine resolved backend: OpenGL" in r.stdout
    notes = json.loads((shots / "shots.json").read_text())
    assert [n["item"] for n in notes] == list(STEPS) and all(n["shown"] for n in notes)
    pics = {n["item"]: cv2.imread(str(shots / n["png"]))[:, :, ::-1] for n in notes}
    assert all(p.shape == (700, 1000, 3) for p in pics.values())
    views = {k: _view(p) for k, p in pics.items()}
    bg = _background(views["scan"])
    for k, v in views.items():                           # geometry present after every step
        assert _part_mask(v, bg).mean() > 0.2, k
    for a, b in zip(DRAWN, DRAWN[1:]):                   # and the view changed between steps
        changed = (np.abs(views[a] - views[b]).max(axis=2) > 20).mean()
        assert changed > 0.01, f"{a} -> {b}: {changed:.4f} of the view changed"
    v = views["refine"]
    green = (v[:, :, 1] > v[:, :, 0] + 60) & (v[:, :, 1] > v[:, :, 2] + 60)
    blue = (v[:, :, 2] > v[:, :, 0] + 60) & (v[:, :, 2] > v[:, :, 1] + 30)
    assert green.mean() > 0.05 and blue.mean() > 0.01   # the scan map's classes are drawn
    part = _part_mask(v, bg).astype(np.uint8)
    part[:290, :270] = 1                                 # under the figures overlay: not the view's
    closed = cv2.morphologyEx(part, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    inside = cv2.erode(closed, np.ones((7, 7), np.uint8)) > 0   # not the outline, where thin lines cross it
    cracks = inside & (part == 0)                        # background showing through the part
    assert cracks.sum() < 0.002 * part.sum(), f"{cracks.sum()} crack pixels in {part.sum()}"
    robot = (np.abs(views["robot"] - views["refine"]).max(axis=2) > 20) & ~green & ~blue
    assert robot.mean() > 0.02                           # the IRB-120 and its probe are drawn
    assert "robot: ok" in r.stdout and "export: ok" in r.stdout
    assert list((tmp_path / "out" / "rapid").glob("*.mod"))
