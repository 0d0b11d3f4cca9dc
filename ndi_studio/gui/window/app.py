"""The NDI Studio window: a 3-D view and one panel section per step (Open3D gui).

Layout: the 3-D :class:`~open3d.visualization.gui.SceneWidget` on the left (scan,
part mesh, segments in distinct colours — failed ones grey —, the scan map after
planning: green inspected once, blue several times, red never; passes as lines, dark
where the probe inspects and grey for skip-ahead and moves between passes, pass
points, skip-ahead points orange, picked corners magenta), and on the right a panel
with a collapsible section per step — Calibrate, Scan, Mesh, Segment (with the segment
list and a per-segment plan button), Plan, Refine, Export — then the figures of the
coverage judge, the view switches and the log; a status line runs under the view.

All the work is done by :class:`~ndi_studio.gui.session.Session` (no algorithm here).
Each step runs in a worker thread; its result is posted back with
``gui.Application.instance.post_to_main_thread`` so the window keeps drawing. An
:class:`~ndi_studio.errors.NdiError` goes to the status line, the log and a message box.

Scripted mode (:func:`run_window` with ``script``): the listed steps run one after the
other as if their buttons were pressed; with ``screenshot`` the window is then
captured (on X11: the window's pixels from the X server, panel included; elsewhere
the 3-D view alone) and the application quits. Units: mm, base frame.
"""

from __future__ import annotations

import logging
import textwrap
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Callable

import numpy as np
import open3d as o3d
import open3d.visualization.gui as gui
import open3d.visualization.rendering as rendering

from ...errors import NdiError
from .actions import ACTIONS, OperatorActions
from .frames import STATUS_RGB, FramePump
from .panel import PanelSections
from .screen import check_x11_screen, has_display
from ..session import REFINE_UNAVAILABLE, STEPS, Session
from ..steplog import StepResult
from ..texts import short_message, shown
from ..view import bounds_moved
from .widgets import PanelWidgets

log = logging.getLogger(__name__)

TITLE = "NDI Studio"
INPUT_WIDGETS = (gui.Button, gui.TextEdit, gui.NumberEdit, gui.Checkbox, gui.Combobox, gui.Slider)
PROGRESS_PERIOD_S = 1.0  # the progress bar and elapsed time are updated this often (frames.BUSY_REDRAW_S)
PANEL_EM = 25            # side panel width, in font heights
LOG_LINES = 7
LOG_CHARS = 64
class StudioWindow(FramePump, OperatorActions, PanelSections, PanelWidgets):
    """The window around a :class:`Session`. ``script``: (step or action, kwargs) pairs
    run in order at start (actions: :data:`~.actions.ACTIONS`, their argument in
    ``kwargs["_arg"]``); ``screenshot``: PNG path captured after the script, then quit;
    ``shots``: a folder where a PNG is captured after every script item as well;
    ``on_finish(results, screenshot_note)`` is called before quitting."""

    def __init__(self, session: Session, *, width: int = 1440, height: int = 900,
                 script: list[tuple[str, dict]] | None = None, screenshot: str | Path | None = None,
                 captures: str | None = None, calibration_out: str | None = None,
                 on_finish: Callable[[list[StepResult], str | None], None] | None = None,
                 shots: str | Path | None = None):
        self.session = session
        self.shots = Path(shots) if shots else None
        self.shot_notes: list[dict] = []
        self._moving = None                 # (segment id, corner index) grabbed for a move
        self._cancel_next = False           # scripted: cancel the step just started
        self._last_progress = 0.0
        self._disabled: list = []
        self._item = ""
        self._log_chars = LOG_CHARS
        self.app = gui.Application.instance
        self.window = self.app.create_window(TITLE, width, height, 0, 0)
        self.script = list(script or [])
        self.screenshot = Path(screenshot) if screenshot else None
        self.on_finish = on_finish
        self._running: str | None = None
        self._script_failed = False
        self._settle: tuple[int, float] | None = None
        self._shot_note: str | None = None
        self._layers: dict[str, Any] = {}
        self._shown_version = -1
        self._pump_until = 0.0
        self._last_redraw = 0.0
        self._planned_groups: set[str] = set()
        self._camera_set = False
        self._framed = None
        self._buttons: list[gui.Button] = []
        w = self.window
        em = w.theme.font_size
        self.em = em

        self.scene = gui.SceneWidget()
        self.scene.scene = rendering.Open3DScene(w.renderer)
        self.scene.scene.set_background([0.93, 0.94, 0.95, 1.0])
        # no shadows and no post-processing: exact scan-map colours, and cheap frames on a
        # software renderer
        self.scene.scene.set_lighting(rendering.Open3DScene.LightingProfile.NO_SHADOWS, (0.3, 0.4, -1.0))
        self.scene.scene.view.set_post_processing(False)
        self.scene.scene.show_axes(False)
        self.scene.set_on_mouse(self._on_mouse)
        self.status = gui.Label("ready")
        self.status_bar = gui.Horiz(0, gui.Margins(int(0.5 * em), int(0.25 * em), int(0.5 * em), int(0.25 * em)))
        self.status_bar.background_color = gui.Color(*(c / 255.0 for c in STATUS_RGB))
        self.status_bar.add_child(self.status)
        self._build_progress()
        self.panel = gui.ScrollableVert(int(0.25 * em), gui.Margins(int(0.5 * em), int(0.5 * em), int(0.5 * em),
                                                                    int(0.5 * em)))
        self._build_panel(captures, calibration_out)
        self._build_overlays()
        w.add_child(self.scene)
        w.add_child(self.status_bar)
        w.add_child(self.panel)
        w.add_child(self.fig_box)
        w.add_child(self.log_box)
        w.add_child(self.progress)
        w.add_child(self.cancel_button)
        w.set_on_layout(self._on_layout)
        w.set_on_tick_event(self._on_tick)
        self.refresh_text()
        if self.script:
            self._next_script_step()
        elif self.screenshot is not None:
            self._begin_settle()


    def _on_layout(self, ctx) -> None:
        """The panel on the right; on the left the view, the log strip under it (never
        over the part) and the status bar; the figures over the view's top-left."""
        r = self.window.content_rect
        pw = min(int(PANEL_EM * self.em), r.width // 2)
        sh = int(1.9 * self.em)
        em = int(self.em)
        lw = r.width - pw
        chars = max(20, int(lw / (0.55 * em)))
        if chars != self._log_chars:           # the text is set here only when the width changed
            self._log_chars = chars
            self.log_label.text = self._log_text(chars)
        lh = int((LOG_LINES * 1.25 + 0.8) * em)       # fixed: the view's size never follows the log
        self.panel.frame = gui.Rect(r.get_right() - pw, r.y, pw, r.height)
        self.scene.frame = gui.Rect(r.x, r.y, lw, r.height - sh - lh)
        self.log_box.frame = gui.Rect(r.x, r.get_bottom() - sh - lh, lw, lh)

        self.status_bar.frame = gui.Rect(r.x, r.get_bottom() - sh, lw, sh)
        bw, pw_bar = 6 * em, min(16 * em, lw // 3)        # Cancel, and the bar left of it
        y = r.get_bottom() - sh + sh // 6
        self.cancel_button.frame = gui.Rect(r.x + lw - bw - em // 2, y, bw, sh - sh // 3)
        self.progress.frame = gui.Rect(r.x + lw - bw - pw_bar - em, y + sh // 6, pw_bar, sh // 3)
        pref = self.fig_box.calc_preferred_size(ctx, gui.Widget.Constraints())
        self.fig_box.frame = gui.Rect(r.x + em // 2, r.y + em // 2, pref.width, pref.height)

    def _on_tick(self) -> bool:
        """Frame pumping and uploads (:class:`FramePump`), and while a step runs its
        progress bar and elapsed time."""
        now = time.monotonic()
        if self._running is not None and now - self._last_progress >= PROGRESS_PERIOD_S:
            self._last_progress = now
            p = self.session.progress()
            if p is not None:
                self.progress.value = p.fraction
                self.status.text = shown(p.line())
                self.window.set_needs_layout()     # the label grows with its text
                self._kick(0.3)
        return FramePump._on_tick(self)

    def _log_text(self, chars: int) -> str:
        """The log's last entries, whole lines wrapped at ``chars``."""
        lines = []
        for e in self.session.log[-LOG_LINES:]:
            lines += textwrap.wrap(shown(e.line().splitlines()[0]), chars, subsequent_indent="  ") or [""]
        return shown("\n".join(lines[-LOG_LINES:]))

    # ------------------------------------------------------------------ options
    def _set(self, **changes) -> None:
        try:
            self.session.set_options(**changes)
        except NdiError as e:
            self._error("settings", str(e))
        if self.session.view_version != self._shown_version:
            self._redraw_view()                # a dropped plan leaves the view
        self.refresh_text()

    def _set_breadth(self, b: float) -> None:
        self._set(breadth=b)
        if self.session.options.spacing is None or self.session.options.spacing > b:
            self._set(spacing=None)
            self.d_edit.set_value(self.session.probe.breadth)

    # ------------------------------------------------------------------ steps
    def _do_calibrate(self):
        return self._start("calibrate", captures=self.captures.text_value.strip(), out=self.calib_out.text_value.strip(),
                    method=None if self.calib_method.selected_text == "all five" else self.calib_method.selected_text)

    def _do_scan(self):
        return self._start("scan", path=self.scan_path.text_value.strip() or None,
                    units={"guess": ""}.get(self.units.selected_text, self.units.selected_text),
                    hand_eye=self.hand_eye.text_value.strip())

    def _do_mesh(self):
        return self._start("mesh", roi=self.roi.text_value.strip())

    def _do_segment(self):
        a = float(self.min_area.double_value)
        return self._start("segment", min_cell_area=a if a > 0 else None)

    def _do_plan_all(self):
        return self._start("plan")

    def _do_plan_one(self):
        sid = self._selected_id()
        if sid is None:
            self._error("plan", "select a segment in the list first")
            return False
        return self._start("plan", segment_id=sid)

    def _do_refine(self):
        return self._start("refine")

    def _do_export(self):
        return self._start("export", out_dir=self.out_dir.text_value.strip() or None,
                    name=self.prog_name.text_value.strip() or None)

    def _start(self, step: str, **kwargs) -> bool:
        """Run a step in a worker thread (inputs disabled, progress and Cancel shown);
        the result comes back on the main thread."""
        if self._running is not None or self.session.busy:
            self._status(f"busy: {self._running} is still running")
            return False
        self._running, self._moving = step, None
        self._set_inputs(False)
        self.progress.value = 0.0
        self.cancel_button.enabled = True
        self.cancel_button.enabled = step != "export"
        self._status(f"{step}: running ...")
        self.window.set_needs_layout()

        def work():
            session = self.session
            try:
                if step == "open":
                    from ..session_store import open_session
                    session = open_session(kwargs["folder"], out_dir=self.session.out_dir)
                    res = StepResult("open", True, f"session {kwargs['folder']} opened")
                else:
                    res = session.run(step, **kwargs)
            except NdiError as e:
                res = StepResult(step, False, error=str(e))
            except BaseException as e:  # a bug, not a user error: report it, keep the window alive
                log.error("%s", traceback.format_exc())
                res = StepResult(step, False, error=f"internal error in {step}: {type(e).__name__}: {e}")
                session.note(step, "error", res.error)
            try:
                version = session.view_version
                layers = None if (version == self._shown_version and session is self.session) \
                    else (version, session.layers())
            except Exception as e:
                log.error("%s", traceback.format_exc())
                layers = None
                session.note(step, "error", f"cannot draw the result: {e}")
            self.app.post_to_main_thread(self.window, lambda: self._finished(res, layers, session))

        threading.Thread(target=work, name=f"ndi-gui-{step}", daemon=True).start()
        if self._cancel_next:                     # scripted cancel: once the step is under way
            self._cancel_next = False
            threading.Timer(0.5, lambda: self.app.post_to_main_thread(self.window, self._cancel)).start()
        return True

    def _set_inputs(self, on: bool) -> None:
        """Enable or disable the side panel's input widgets (the Cancel button stays).
        Only the inputs themselves: the containers (the scrolling panel, a list) stay
        enabled, so the panel still scrolls while a step runs."""
        if not on:
            todo, self._disabled = list(self.panel.get_children()), []
            while todo:
                w = todo.pop()
                todo.extend(w.get_children())
                if isinstance(w, INPUT_WIDGETS) and w.enabled:
                    w.enabled = False
                    self._disabled.append(w)
        else:
            for w in self._disabled:
                w.enabled = True
            self._disabled = []

    def _finished(self, res: StepResult, layers, session: Session) -> None:
        self._running = None
        self._set_inputs(True)
        self.cancel_button.enabled = False
        self.progress.value = 0.0
        if session is not self.session:           # a session was opened: show it
            self.session, self._shown_version, self._camera_set = session, -1, False
            self._after_open()
            layers = (session.view_version, session.layers())
        if layers is not None:
            self._shown_version = layers[0]
            self._show_layers(layers[1])
        if res.ok and res.step == "calibrate" and self.session.options.hand_eye:
            self.hand_eye.text_value = str(self.session.options.hand_eye)   # the next scan loads in its frame
        if res.step == "robot" or self.session.preview is None:
            self._show_robot_text()
        self._segment_key()
        self.refresh_text()
        if not res.ok and not (res.cancelled and self._item == "cancel"):
            if res.cancelled:
                self._status(res.error or "cancelled")
            else:
                self._error(res.step, res.error or "failed", logged=res.step != "open")
            if self.script or self._item:
                self._script_failed = True
                self.script = []
        self._step_done()
        self._kick()

    def _after_open(self) -> None:
        """Put the opened session's inputs and options into the panel's fields."""
        s, o = self.session, self.session.options
        self.scan_path.text_value = str(s.scan_path or "")
        self.hand_eye.text_value = str(o.hand_eye) if isinstance(o.hand_eye, (str, Path)) else ""
        self.cell_file.text_value = str(s.cell_path or "")
        self.roi.text_value = ",".join(f"{v:g}" for v in o.roi) if o.roi else ""
        self.out_dir.text_value = str(s.out_dir)

    def _step_done(self) -> None:
        """A script item is done: screenshot it (with ``shots``), then the next item."""
        if self.shots is not None and self._item and self._settle is None:
            n = len(self.shot_notes) + 1
            self._begin_settle(self.shots / f"{n:02d}_{self._item}.png", final=False)
            return
        self._after_shot()

    def _after_shot(self) -> None:
        self._item = ""
        if self.script:
            self._next_script_step()
        elif self.screenshot is not None and self._settle is None:
            self._begin_settle()
        elif self.shots is not None and self.on_finish is not None and not self.screenshot:
            self._quit()

    def _next_script_step(self) -> None:
        name, kwargs = self.script.pop(0)
        self._item = name
        if name in ACTIONS:
            self._script_action(name, kwargs.get("_arg", ""))
        else:
            self._script_step(name, kwargs)

    def _script_step(self, step: str, kwargs: dict) -> None:
        handlers = {"calibrate": self._do_calibrate, "scan": self._do_scan, "mesh": self._do_mesh,
                    "segment": self._do_segment, "plan": self._do_plan_all, "refine": self._do_refine,
                    "robot": self._do_robot, "export": self._do_export}
        started = self._start(step, **kwargs) if kwargs else handlers[step]()
        if started is False:
            self._script_failed = True

    # ------------------------------------------------------------------ messages
    def _status(self, text: str) -> None:
        line = shown(text.splitlines()[0] if text else "")
        self.status.text = line
        bad = " failed" in line or line.startswith("busy")
        self.status.text_color = gui.Color(1.0, 0.45, 0.40) if bad else gui.Color(0.9, 0.9, 0.9)
        self._kick()

    def _error(self, step: str, message: str, logged: bool = False) -> None:
        if not logged:
            self.session.note(step, "error", message)
            if self._item:                     # a scripted action failed: the run fails
                self.session.results.append(StepResult(self._item, False, error=message))
                self._script_failed, self.script = True, []
            self.refresh_text()
        self._status(f"{step} failed: {message.splitlines()[0]}")
        self.window.show_message_box(f"{step}: error", shown(short_message(message)))

    def refresh_text(self) -> None:
        """Put the session's state into the panel's texts: the segment and review lists,
        the figures, the log strip, the status line, the calibration verdict."""
        s = self.session
        self.seg_list.set_items([shown(r) for r in s.segment_rows()] or ["(no segments yet)"])
        ids = [int(g.id) for g in s.segments]
        if s.selected_segment in ids:                      # keep the selection through the refresh
            self.seg_list.selected_index = ids.index(s.selected_segment)
        self.review_list.set_items([shown(t) for t, _ in s.review_items()] or ["(nothing to review)"])
        for lab, (_, value) in zip(self.fig_values, s.figure_rows()):
            lab.text = shown(value)
        self.log_label.text = self._log_text(self._log_chars)
        if self._running is None:
            self._status(s.status())
        cal = getattr(s, "calibration", None)
        if cal is not None and hasattr(cal, "summary"):   # the verdict and the per-view table
            self.calib_report.text = shown(cal.summary(width=12))
        if s.results and s.results[-1].step == "refine" and not s.results[-1].ok and \
                REFINE_UNAVAILABLE in (s.results[-1].error or ""):
            self.refine_note.text = REFINE_UNAVAILABLE
        self.window.set_needs_layout()

    # ------------------------------------------------------------------ 3-D view
    def _material(self, layer) -> rendering.MaterialRecord:
        m = rendering.MaterialRecord()
        scale = self.window.scaling
        if layer.kind == "mesh":   # lighting is baked into the vertex colours (session.shade):
            m.shader = "defaultUnlit"  # Filament's lit shader is far too slow on llvmpipe
        elif layer.kind == "lines":
            m.shader = "unlitLine"
            m.line_width = layer.size * scale
        else:
            m.shader = "defaultUnlit"
            m.point_size = layer.size * scale
        return m

    def _redraw_view(self) -> None:
        self._shown_version = self.session.view_version
        self._show_layers(self.session.layers())

    def _show_layers(self, layers) -> None:
        """Make the view show ``layers``: drop what changed or went, add what is new."""
        wanted = {layer.name: layer for layer in layers}
        stale = [name for name in self._layers
                 if name not in wanted or wanted[name].key != self._layers[name].key or not wanted[name].key]
        sc = self.scene.scene
        for name in stale:
            if sc.has_geometry(name):
                sc.remove_geometry(name)
            self._layers.pop(name, None)
        self._planned_groups = {layer.group for layer in layers}
        for layer in layers:
            if layer.name not in self._layers:
                sc.add_geometry(layer.name, layer.geometry, self._material(layer))
                self._layers[layer.name] = layer
        self._apply_visibility()
        b = self.session.bounds()
        if b is not None and (not self._camera_set or bounds_moved(self._framed, b)):
            self._look(*b)                  # a new scan, or the part left after cleaning: frame it
            self._camera_set, self._framed = True, b
        if b is None:
            self._camera_set = False

    def _visible(self, layer) -> bool:
        group = {"mesh": "scan", "selection": "segments"}.get(layer.group, layer.group)
        has_map = self.view_checks["scanmap"].checked and "scanmap" in self._planned_groups
        return self.view_checks[group].checked and not (layer.group == "segments" and has_map)

    def _apply_visibility(self) -> None:
        """Groups per the view switches; the scan map hides the segment colours under it."""
        for name, layer in self._layers.items():
            self.scene.scene.show_geometry(name, self._visible(layer))
        self._kick()

    def _look(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Look at the part from above and in front (base frame z up), far enough back
        that its bounding sphere fits the narrower of the two view angles."""
        fov_v = 40.0
        bbox = o3d.geometry.AxisAlignedBoundingBox(lo, hi)
        center = 0.5 * (lo + hi)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1.0)
        f = self.scene.frame
        aspect = f.width / max(f.height, 1)
        half = 0.5 * min(np.radians(fov_v), 2 * np.arctan(np.tan(np.radians(fov_v) / 2) * aspect))
        self.scene.setup_camera(fov_v, bbox, center)
        view = np.array([-0.45, -0.75, 1.0])
        eye = center + 1.08 * radius / np.sin(half) * view / np.linalg.norm(view)
        self.scene.look_at(center, eye, [0.0, 0.0, 1.0])


# ---------------------------------------------------------------------- screenshots


def run_window(session: Session, *, script: list[tuple[str, dict]] | None = None,
               screenshot: str | Path | None = None, width: int = 1440, height: int = 900,
               captures: str | None = None, calibration_out: str | None = None,
               on_finish: Callable[[list[StepResult], str | None], None] | None = None,
               shots: str | Path | None = None) -> tuple[list[StepResult], str | None]:
    """Open the window and run the GUI until it is closed (or the script and screenshot
    are done); returns the step results and what the screenshot captured.
    ``on_finish(results, note)`` is called (on the GUI thread) once the screenshot is
    written, before the application is asked to quit. ``shots``: a folder for one PNG
    after every script item (NN_item.png)."""
    if not has_display():
        raise NdiError("no display: the GUI needs an X11 or Wayland screen",
                       "run it under a virtual screen: xvfb-run -a -s \"-screen 0 1600x1000x24\" ndi-studio gui ...")
    bad = [s for s, _ in (script or []) if s not in STEPS and s not in ACTIONS]
    if bad:
        raise NdiError(f"unknown step(s) in the script: {', '.join(bad)}", f"steps: {', '.join(STEPS)}")
    check_x11_screen()              # an unreachable or 8-bit X screen: a user error, not a raw X one
    app = gui.Application.instance
    app.initialize()
    out: dict[str, Any] = {"note": None}

    def finish(results, note):
        out["note"] = note
        if on_finish is not None:
            on_finish(results, note)

    if shots is not None:
        Path(shots).mkdir(parents=True, exist_ok=True)
    win = StudioWindow(session, width=width, height=height, script=script, screenshot=screenshot,
                       captures=captures, calibration_out=calibration_out, on_finish=finish, shots=shots)
    app.run()
    return list(win.session.results), out["note"]
