"""Frame pumping (Filament presents a frame only as later frames are drawn), and the scripted end's wait for the final frame
(the status bar's marker shade seen in a screen grab) before the screenshot."""

from __future__ import annotations

import json
import logging
import time
import traceback

from pathlib import Path

import numpy as np
import open3d.visualization.gui as gui

from ...atomic import write_text
from .screen import grab_window, write_png

log = logging.getLogger(__name__)


REDRAW_PERIOD_S = 0.15    # while pumping frames, redraw at most this often
BUSY_REDRAW_S = 1.0       # ... and while a step runs, at most this often: on a software
                          # renderer each frame takes both cores from the step (0.5 mm
                          # plate, 2 cores: the steps ran 25 % slower at 0.15 s)
PUMP_S = 2.0              # keep pumping this long after a change
SETTLE_STEP_S = 0.2       # seconds between screen grabs while waiting for the final frame
SETTLE_MAX_S = 120.0      # scripted end: give up waiting for the final frame to reach the
                          # screen after this
STATUS_RGB = (41, 43, 48)   # status bar, 8-bit
MARKERS_RGB = ((41, 43, 51), (41, 43, 54))   # the status bar's shade once a scripted step is drawn


class FramePump:
    """Redraws while something changes and, in a scripted run, waits for the final frame before the screenshot (a mixin of the window)."""

    # ------------------------------------------------------------------ scripted end
    def _begin_settle(self, path=None, final: bool = True) -> None:
        """Wait for the final frame to reach the screen before the screenshot: the status
        bar turns a marker shade (invisible to the eye), drawn in the same frame as
        everything else; once a screen grab shows it, that frame is the final state.
        (A software renderer presents frames late when the CPU is busy.)"""
        self._settle = {"t0": time.monotonic(), "t_grab": time.monotonic(), "marked": False,
                        "path": path if path is not None else self.screenshot, "final": final}
        self._kick()

    def _marker_shown(self, img: np.ndarray) -> bool:
        f, r = self.window.os_frame, self.status_bar.frame
        scale = img.shape[1] / max(f.width, 1)
        x = int((r.get_right() - 3) * scale)
        y = int((r.get_bottom() - 3) * scale)
        if not (0 <= y < img.shape[0] and 0 <= x < img.shape[1]):
            return True
        return bool(np.all(np.abs(img[y, x].astype(int) - np.asarray(self._settle["shade"])) <= 1))

    def _kick(self, seconds: float = PUMP_S) -> None:
        """Keep redrawing for a while: Filament presents a frame only as later frames are
        drawn, so one redraw would leave the last change off the screen."""
        self._pump_until = max(self._pump_until, time.monotonic() + seconds)
        self.window.post_redraw()

    def _on_tick(self) -> bool:
        now = time.monotonic()
        redraw = False
        period = REDRAW_PERIOD_S if self._running is None else BUSY_REDRAW_S
        if now < self._pump_until and now - self._last_redraw >= period:
            self._last_redraw = now
            redraw = True
        if self._settle is None:
            return redraw
        try:
            return self._settle_tick() or redraw
        except Exception as e:  # noqa: BLE001 - never hang a scripted run on a bug here
            log.error("%s", traceback.format_exc())
            self._settle = None
            self._shot_note = f"screenshot failed: {type(e).__name__}: {e}"
            self._quit()
            return False

    def _settle_tick(self) -> bool:
        st = self._settle
        now = time.monotonic()
        if not st["marked"]:
            # everything is uploaded: the next frames show the final state
            st["marked"] = True
            st["t_mark"] = now
            st["shade"] = MARKERS_RGB[len(self.shot_notes) % 2]   # alternate: a stale grab never matches
            self.status_bar.background_color = gui.Color(*(c / 255.0 for c in st["shade"]))
            self._kick()
            return True
        timed_out = now - st["t_mark"] > SETTLE_MAX_S
        if now - st["t_grab"] < SETTLE_STEP_S and not timed_out:
            return False
        st["t_grab"] = now
        st["grabs"] = st.get("grabs", 0) + 1
        self._kick()
        img, what = grab_window(self)
        x11 = not what.startswith("3-D view")
        shown = not x11 or self._marker_shown(img)
        if not shown and not timed_out:
            return True
        self._settle = None
        log.info("screenshot after %.1f s of uploads and %.1f s (%d grabs) waiting for the final frame%s",
                 st["t_mark"] - st["t0"], now - st["t_mark"], st["grabs"], "" if shown else ": not shown")
        self.status_bar.background_color = gui.Color(*(c / 255.0 for c in STATUS_RGB))
        try:
            write_png(st["path"], img)
            waited = now - st["t0"]
            note = what + (f", after {waited:.1f} s" if shown else
                           f" (the final frame did not reach the screen within {SETTLE_MAX_S:g} s)")
        except Exception as e:  # noqa: BLE001 - reported by the caller, then quit
            note = f"screenshot failed: {e}"
        res = self.session.results[-1] if self.session.results else None
        self.shot_notes.append({"item": getattr(self, "_item", "") or "final", "png": Path(st["path"]).name,
                                "shown": bool(shown), "seconds_to_shown": round(now - st["t0"], 2),
                                "uploads_s": round(st["t_mark"] - st["t0"], 2),
                                "step": res.step if res is not None else None,
                                "step_seconds": round(res.seconds, 2) if res is not None else None, "note": note})
        self._write_shots()
        if st["final"] or not shown:
            self._shot_note = note
            self._quit()
        else:   # the next item starts outside the tick handler, as after a step
            self.app.post_to_main_thread(self.window, self._after_shot)
        return False

    def _write_shots(self) -> None:
        """``shots/shots.json``: what each picture so far waited for (bench/bench_gui.py;
        rewritten after every picture, so a run that stalls later still tells)."""
        if getattr(self, "shots", None) is not None:
            write_text(self.shots / "shots.json", json.dumps(self.shot_notes, indent=1) + "\n")

    def _quit(self) -> None:
        self._write_shots()
        if self.on_finish is not None:
            self.on_finish(self.session.results, self._shot_note)
        self.app.post_to_main_thread(self.window, self.app.quit)
