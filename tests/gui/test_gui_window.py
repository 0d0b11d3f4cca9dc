"""The window's scripted actions (``--script``), and the whole window under Xvfb.

Malformed actions are refused before any window opens. The whole-window test runs
``ndi-studio gui --script mesh,segment,plan,refine,robot --shots DIR`` on a private
Xvfb screen (Mesa's software Vulkan driver) and checks the picture saved after every
step: geometry in the view, the view changed from one step to the next, the scan-map
colours after Refine with no background-coloured cracks inside the part, and the robot
drawn after *Check on the robot*. It is opt-in (``NDI_GUI_WHOLE_WINDOW=1``): with a
screen grab after every step, Filament on Mesa's llvmpipe stalled in both tries of
the one run made here (7 min), see docs/bench/gui.md. When it stalls in both of two
tries it is skipped, saying so; a wrong picture fails it.
"""

from __future__ import annotations

import json
import os

import cv2
import numpy as np
import pytest

from tests.gui.test_gui import STALLS, _run_gui

BACKGROUND = np.array([0.93, 0.94, 0.95]) * 255      # the view's background (gui/app.py)
STEPS = ("scan", "mesh", "segment", "plan", "refine", "robot")


@pytest.mark.parametrize("bad, why", [("corner:1;2", "takes 3 number"), ("edges:v3", "v1, v2 or auto"),
                                      ("cancel:lunch", "takes a step"), ("frobnicate", "frobnicate")])
def test_gui_script_refuses_bad_actions(bad, why, capsys):
    from ndi_studio.cli import gui as gui_cli

    assert gui_cli.main(["--script", f"scan,{bad}"]) == 2
    assert why in capsys.readouterr().err


def _view(img: np.ndarray) -> np.ndarray:
    """The 3-D view of a 1000x700 window picture: left of the panel, above the log."""
    return img[10:440, 10:560].astype(int)


def _part_mask(view: np.ndarray) -> np.ndarray:
    return np.abs(view - BACKGROUND).max(axis=2) > 12


@pytest.mark.skipif(os.environ.get("NDI_GUI_WHOLE_WINDOW") != "1",
                    reason="opt-in (NDI_GUI_WHOLE_WINDOW=1): on Mesa's llvmpipe the per-step screen grabs "
                           "stall the renderer in most runs (docs/bench/gui.md), up to 7 min per try")
def test_gui_every_step_is_drawn_under_xvfb(xvfb_display, plate, tmp_path):
    shots = tmp_path / "shots"
    args = (plate, "--out", tmp_path / "out", "--script", ",".join(STEPS[1:]), "--shots", shots,
            "--size", "1000x700", "--timeout", "300")
    for _ in range(2):
        r = _run_gui(xvfb_display, tmp_path, *args)
        if r.returncode == 0 or not any(k in r.stdout + r.stderr for k in STALLS):
            break
    else:   # Filament on Mesa's llvmpipe stalled twice (docs/bench/gui.md): not this code's failure
        pytest.skip("the software renderer stalled in both runs: " + (r.stdout + r.stderr).strip()[-300:])
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    notes = json.loads((shots / "shots.json").read_text())
    assert [n["item"] for n in notes] == list(STEPS) and all(n["shown"] for n in notes)
    pics = {n["item"]: cv2.imread(str(shots / n["png"]))[:, :, ::-1] for n in notes}
    assert all(p.shape == (700, 1000, 3) for p in pics.values())
    views = {k: _view(p) for k, p in pics.items()}
    for k, v in views.items():                           # geometry present after every step
        assert _part_mask(v).mean() > 0.05, k
    for a, b in zip(STEPS, STEPS[1:]):                   # and the view changed between steps
        changed = (np.abs(views[a] - views[b]).max(axis=2) > 20).mean()
        assert changed > 0.002, f"{a} -> {b}: {changed:.4f} of the view changed"
    v = views["refine"]
    green = (v[:, :, 1] > v[:, :, 0] + 60) & (v[:, :, 1] > v[:, :, 2] + 60)
    blue = (v[:, :, 2] > v[:, :, 0] + 60) & (v[:, :, 2] > v[:, :, 1] + 30)
    assert green.mean() > 0.03 and blue.mean() > 0.002   # the scan map's classes are drawn
    part = _part_mask(v).astype(np.uint8)
    closed = cv2.morphologyEx(part, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    cracks = (closed > 0) & (part == 0)                  # background showing through the part
    assert cracks.sum() < 0.002 * part.sum(), f"{cracks.sum()} crack pixels in {part.sum()}"
    arm = lambda w: ((w[:, :, 0] > 130) & (w[:, :, 1] > 55) & (w[:, :, 1] < 125) &   # noqa: E731
                     (w[:, :, 2] < 45)).sum()
    assert arm(views["robot"]) > arm(views["refine"]) + 500   # the IRB-120's orange arm is drawn
    assert "robot: ok" in r.stdout
