"""The window's log strip while it scrolls, and the same lines drawn still: pictures for
the ghost test (tests/gui/test_gui_screen.py). Run under an X server:
``python tests/gui/log_frames.py OUT_DIR``.

The real window (:class:`~ndi_studio.gui.window.app.StudioWindow`) on an empty session;
its log gets one more entry before every frame (the log scrolls by a line or two a frame,
the fastest it scrolls in a run) and the window is grabbed from the X server now and
then. Each frame paints the status bar a shade of its own, so a grab tells which frame
reached the screen (Filament presents frames late: up to twelve behind, seen). Then, for
each frame a grab showed, the same log entries are put back and left unchanged for
:data:`STILL_FRAMES` frames before a grab: the lines as a fresh panel draws them (a
translucent strip's ghost fades by 0.18 a frame: after eight it is below a level).
Everything counts frames, never seconds.

Writes ``OUT_DIR/scroll_NN.png`` and ``OUT_DIR/still_NN.png`` (window pixels, RGB) and
``OUT_DIR/frames.json``: the log strip's rectangle (window pixels: x, y, width, height),
and per grab the frame it showed.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import open3d.visualization.gui as gui

from ndi_studio.atomic import write_text
from ndi_studio.gui.session import Session
from ndi_studio.gui.steplog import LogEntry
from ndi_studio.gui.window.app import StudioWindow
from ndi_studio.gui.window.screen import grab_window, write_png
from ndi_studio.job.options import PlanOptions

SIZE = (1000, 700)           # window, pixels (the other window tests' size)
WARM_FRAMES = 10             # frames before the log starts scrolling
SCROLL_FRAMES = 30           # frames of the scrolling log
GRAB_AFTER = (11, 17, 23, 29)  # scroll frames after which the screen is grabbed
STILL_FRAMES = 8             # the lines left unchanged this many frames before the still grab
MAX_FRAMES = 60              # give up waiting for a frame to reach the screen after this many more


def entries(n: int) -> list[LogEntry]:
    """``n`` log entries of different lengths (some wrap to two lines), deterministic."""
    words = "mesh segment plan refine export coverage edge passes points module targets".split()
    return [LogEntry("info", words[k % 5], f"entry {k}: " + " ".join(words[(k + j) % len(words)]
                                                                  for j in range(2 + (7 * k) % 13)))
            for k in range(n)]


def shade(frame: int) -> tuple[int, int, int]:
    """The status bar's shade in scroll frame ``frame`` (8-bit RGB; one per frame: a grab
    can show a frame ten behind the last drawn on a loaded machine)."""
    return (40, 40 + 6 * frame, 200)


def settled(index: int) -> tuple[int, int, int]:
    """The status bar's shade once still picture ``index``'s lines have been drawn
    STILL_FRAMES times (each still its own: a late frame of the last one never matches)."""
    return (200, 40, 40 + 20 * index)


class LogFrames:
    """Draws the window frame by frame and grabs it (see the module docstring)."""

    def __init__(self, out: Path):
        self.out = out
        self.app = gui.Application.instance
        self.win = StudioWindow(Session(options=PlanOptions(picture=False), out_dir=tempfile.mkdtemp()),
                                width=SIZE[0], height=SIZE[1])
        self.log = entries(SCROLL_FRAMES + 8)

    def frame(self, n: int = 1) -> None:
        for _ in range(n):
            self.win.window.post_redraw()
            self.app.run_one_tick()

    def show(self, count: int, rgb: tuple[int, int, int]) -> None:
        """The first ``count`` entries in the log, the status bar in ``rgb``."""
        self.win.session.log = self.log[:count]
        self.win.refresh_text()
        self.win.status_bar.background_color = gui.Color(*(c / 255.0 for c in rgb))

    def status_rgb(self, img: np.ndarray) -> np.ndarray:
        """The status bar's colour in a grab (its bottom-left corner)."""
        f, r = self.win.window.os_frame, self.win.status_bar.frame
        scale = img.shape[1] / max(f.width, 1)
        return img[int((r.get_bottom() - 3) * scale), int((r.x + 3) * scale)].astype(int)

    def shown_frame(self, img: np.ndarray, last: int) -> int | None:
        """The scroll frame (at most ``last``) a grab shows, or None (not a scroll frame)."""
        for k in range(last, -1, -1):
            if np.abs(self.status_rgb(img) - shade(k)).max() <= 1:
                return k
        return None

    def scroll(self) -> list[int | None]:
        """The log scrolls, an entry more every frame; grabs now and then."""
        shown = []
        for k in range(SCROLL_FRAMES):
            self.show(7 + k, shade(k))
            self.frame()
            if k in GRAB_AFTER:
                img, _ = grab_window(self.win)
                shown.append(self.shown_frame(img, k))
                write_png(self.out / f"scroll_{len(shown):02d}.png", img)
        return shown

    def still(self, k: int, index: int) -> bool:
        """Scroll frame ``k``'s lines, unchanged for STILL_FRAMES frames, then grabbed."""
        self.show(7 + k, shade(k))
        self.frame(STILL_FRAMES)
        self.show(7 + k, settled(index))
        for _ in range(MAX_FRAMES):
            self.frame()
            img, _ = grab_window(self.win)
            if np.abs(self.status_rgb(img) - np.asarray(settled(index))).max() <= 1:
                write_png(self.out / f"still_{index:02d}.png", img)
                return True
        return False

    def run(self) -> dict:
        self.frame(WARM_FRAMES)
        shown = self.scroll()
        stills = [k is not None and self.still(k, i + 1) for i, k in enumerate(shown)]
        r = self.win.log_box.frame
        return {"log_box": [r.x, r.y, r.width, r.height], "window": [SIZE[0], SIZE[1]],
                "grabs": [{"after": a, "shown": k, "still": s} for a, k, s in zip(GRAB_AFTER, shown, stills)]}


def main(out: str) -> None:
    """Grab, write the pictures and frames.json, and leave without tearing the window down
    (the software renderer's destructor can hang: see ndi_studio/cli/gui.py)."""
    gui.Application.instance.initialize()
    Path(out).mkdir(parents=True, exist_ok=True)
    doc = LogFrames(Path(out)).run()
    write_text(Path(out) / "frames.json", json.dumps(doc, indent=1) + "\n")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv[1])
