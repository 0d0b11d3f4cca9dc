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
import traceback
from pathlib import Path
from typing import Any, Callable

import numpy as np
import open3d as o3d
import open3d.visualization.gui as gui
import open3d.visualization.rendering as rendering

from ..errors import NdiError
from ..job.planners import METHODS
from ..palette import BLUE, GREEN, ORANGE, RED
from .frames import STATUS_RGB, FramePump
from .screen import has_display
from .session import REFINE_UNAVAILABLE, STEPS, Session, refine_available
from .steplog import StepResult
from .texts import short_message
from .view import bounds_moved, view_ray
from .widgets import PanelWidgets

log = logging.getLogger(__name__)

TITLE = "NDI Studio"
PANEL_EM = 25            # side panel width, in font heights
LOG_LINES = 7
LOG_CHARS = 64
# the default UI font covers Latin-1 only: spell the pipeline's other symbols in ASCII
_ASCII = str.maketrans({"\u2192": "->", "\u2190": "<-", "\u2264": "<=", "\u2265": ">=", "\u2248": "~",
                        "\u2026": "...", "\u2014": "-", "\u2013": "-", "\u2212": "-", "\u03bb": "l",
                        "\u2080": "0", "\u2081": "1", "\u2082": "2", "\u2083": "3"})
VIEW_GROUPS = (("scan", "scan / mesh"), ("segments", "segments"), ("scanmap", "scan map"), ("passes", "passes"),
               ("decisions", "corners + Bézier edges"))


def shown(text: str) -> str:
    """``text`` as the UI font can draw it (Latin-1; other symbols spelled out or '?')."""
    return "".join(c if ord(c) < 256 else "?" for c in str(text).translate(_ASCII))


class StudioWindow(FramePump, PanelWidgets):
    """The window around a :class:`Session`. ``script``: (step, kwargs) pairs run in
    order at start; ``screenshot``: PNG path captured after the script, then quit;
    ``on_finish(results, screenshot_note)`` is called before quitting."""

    def __init__(self, session: Session, *, width: int = 1440, height: int = 900,
                 script: list[tuple[str, dict]] | None = None, screenshot: str | Path | None = None,
                 captures: str | None = None, calibration_out: str | None = None,
                 on_finish: Callable[[list[StepResult], str | None], None] | None = None):
        self.session = session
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
        self._pending: list = []
        self._planned_groups: set[str] = set()
        self._last_upload = 0.0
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
        # software renderer (with shadow maps, Mesa's llvmpipe stops presenting new frames)
        self.scene.scene.set_lighting(rendering.Open3DScene.LightingProfile.NO_SHADOWS, (0.3, 0.4, -1.0))
        self.scene.scene.view.set_post_processing(False)
        self.scene.scene.show_axes(False)
        self.scene.set_on_mouse(self._on_mouse)
        self.status = gui.Label("ready")
        self.status_bar = gui.Horiz(0, gui.Margins(int(0.5 * em), int(0.25 * em), int(0.5 * em), int(0.25 * em)))
        self.status_bar.background_color = gui.Color(*(c / 255.0 for c in STATUS_RGB))
        self.status_bar.add_child(self.status)
        self.panel = gui.ScrollableVert(int(0.25 * em), gui.Margins(int(0.5 * em), int(0.5 * em), int(0.5 * em),
                                                                    int(0.5 * em)))
        self._build_panel(captures, calibration_out)
        self._build_overlays()
        w.add_child(self.scene)
        w.add_child(self.status_bar)
        w.add_child(self.panel)
        w.add_child(self.fig_box)
        w.add_child(self.log_box)
        w.set_on_layout(self._on_layout)
        w.set_on_tick_event(self._on_tick)
        self._refresh_text()
        if self.script:
            self._next_script_step()
        elif self.screenshot is not None:
            self._begin_settle()






    def _build_panel(self, captures: str | None, calibration_out: str | None) -> None:
        """One collapsible section per step, then the view switches."""
        self._build_calibrate(captures, calibration_out)
        for build in (self._build_scan, self._build_mesh, self._build_segment, self._build_plan, self._build_refine,
                      self._build_review, self._build_export, self._build_view):
            build()

    def _build_calibrate(self, captures: str | None, calibration_out: str | None) -> None:
        c = self._section("Calibrate (hand-eye, ChArUco)", open_=False)
        self.captures = self._text(captures or "", "capture folder (captures.json + images)",
                                   "folder written by the capture tool: captures.json and the board images")
        c.add_child(self._with_browse(self.captures, gui.FileDialog.OPEN_DIR, "Choose the capture folder"))
        self.calib_method = gui.Combobox()
        for m in ("all five", "park", "tsai", "horaud", "andreff", "daniilidis"):
            self.calib_method.add_item(m)
        c.add_child(self._row("start from", self.calib_method))
        self.calib_out = self._text(calibration_out or "calibration/hand_eye.json", "",
                                    "where the camera -> base transform is written (read by the scan import)")
        c.add_child(self._row("write", self.calib_out))
        self.calib_report = gui.Label("")
        c.add_child(self.calib_report)
        c.add_child(self._button("Calibrate", self._do_calibrate, "detect the board in every view, solve AX = XB, refine on "
                                 "every corner, check each view and give a verdict"))

    def _build_scan(self) -> None:
        s = self.session
        o = self.session.options
        c = self._section("Scan")
        self.scan_path = self._text(str(s.scan_path or ""), "scan file (PLY, PCD, XYZ, PTS, STL, OBJ)")
        c.add_child(self._with_browse(self.scan_path, gui.FileDialog.OPEN, "Choose a scan"))
        self.units = gui.Combobox()
        for u in ("guess", "mm", "m"):
            self.units.add_item(u)
        self.units.selected_index = {None: 0, "mm": 1, "m": 2}.get(o.units, 0)
        c.add_child(self._row("units", self.units))
        self.hand_eye = self._text(str(o.hand_eye or ""), "calibration/hand_eye.json if present",
                                   "camera -> base calibration; empty: calibration/hand_eye.json or identity")
        c.add_child(self._row("hand-eye", self.hand_eye))
        c.add_child(self._button("Load scan", self._do_scan))

    def _build_mesh(self) -> None:
        o = self.session.options
        c = self._section("Mesh")
        self.roi = self._text(",".join(f"{v:g}" for v in o.roi) if o.roi else "",
                              "ROI xmin,ymin,zmin,xmax,ymax,zmax (cell's)", "region of interest, mm, base frame")
        c.add_child(self.roi)
        c.add_child(self._button("Clean and mesh", self._do_mesh, "outliers, table and ROI out; ball pivoting"))

    def _build_segment(self) -> None:
        c = self._section("Segment")
        self.min_area = self._number(0.0, 0.0, 1e7, lambda v: None,
                                     "merge cells smaller than this (mm²); 0: 2 × scan width²")
        c.add_child(self._row("min cell mm²", self.min_area))
        c.add_child(self._button("Segment", self._do_segment, "Morse-style decomposition into planner segments"))
        self.seg_list = gui.ListView()
        self.seg_list.set_max_visible_items(4)
        c.add_child(self.seg_list)
        c.add_child(self._button("Plan selected segment", self._do_plan_one,
                                 "(re-)plan only the selected segment, with its picked corners"))

    def _build_review(self) -> None:
        c = self._section("Review: uncovered and unmeasured", open_=False)
        self.review_list = gui.ListView()
        self.review_list.set_max_visible_items(5)
        self.review_list.set_on_selection_changed(lambda text, dbl: self._frame_review(self.review_list.selected_index))
        c.add_child(self.review_list)
        c.add_child(gui.Label("select a row to frame it in the view"))

    def _frame_review(self, index: int) -> None:
        items = self.session.review_items()
        if 0 <= index < len(items):
            lo, hi = (np.asarray(b, dtype=float) for b in items[index][1])
            pad = max(20.0, 0.5 * float(np.linalg.norm(hi - lo)))     # some of the part around it
            self._look(lo - pad, hi + pad)
            self._kick()

    def _build_plan(self) -> None:
        s = self.session
        o = self.session.options
        em = self.em
        c = self._section("Plan")
        self.method = gui.Combobox()
        for m in METHODS:
            self.method.add_item(m)
        self.method.set_on_selection_changed(lambda text, i: self._set(method=text))
        c.add_child(self._row("method", self.method))
        p = s.probe
        self.w_edit = self._number(p.scan_width, 1, 500, lambda v: self._set(scan_width=v), "probe scan width w, mm")
        self.b_edit = self._number(p.breadth, 0.5, 200, self._set_breadth, "probe footprint breadth b, mm")
        self.d_edit = self._number(o.spacing or p.breadth, 0.1, 200, lambda v: self._set(spacing=v),
                                   "pass point spacing d <= b, mm")
        grid = gui.VGrid(2, int(0.25 * em))
        for lab, wid in (("scan width w", self.w_edit), ("breadth b", self.b_edit), ("spacing d", self.d_edit)):
            grid.add_child(gui.Label(lab))
            grid.add_child(wid)
        grid.add_child(gui.Label("standoff"))
        grid.add_child(gui.Label(f"{p.standoff:g} mm (cell)"))
        c.add_child(grid)
        self.pick = gui.Checkbox("pick corners: Ctrl + click")
        self.pick.tooltip = "Ctrl + left click on a segment's edge adds an operator corner for that segment"
        c.add_child(self.pick)
        h = gui.Horiz(int(0.25 * em))
        h.add_child(self._button("Plan all", self._do_plan_all, "plan every segment that passed"))
        h.add_child(self._button("Clear corners", self._clear_corners))
        c.add_child(h)

    def _build_refine(self) -> None:
        o = self.session.options
        c = self._section("Refine")
        self.sw_refine = self._check("potential-field refinement", o.refine, "refine")
        self.sw_red = self._check("redundant points -> skip-ahead", o.redundancy, "redundancy")
        self.sw_fill = self._check("coverage fill passes", o.fill, "fill")
        for x in (self.sw_refine, self.sw_red, self.sw_fill):
            c.add_child(x)
        c.add_child(self._button("Refine", self._do_refine, "tool-path modifiers on the planned plan"))
        self.refine_note = gui.Label("" if refine_available() else REFINE_UNAVAILABLE)
        c.add_child(self.refine_note)

    def _build_export(self) -> None:
        s = self.session
        o = self.session.options
        c = self._section("Export")
        self.out_dir = self._text(str(s.out_dir), "output folder")
        c.add_child(self._row("folder", self.out_dir))
        self.prog_name = self._text(o.name or "", "program name (scan file name)")
        c.add_child(self._row("program", self.prog_name))
        self.sw_rapid = self._check("verified RAPID + trajectory.csv", o.rapid, "rapid")
        self.sw_picture = self._check("scanmap.png", o.picture, "picture")
        c.add_child(self.sw_rapid)
        c.add_child(self.sw_picture)
        c.add_child(self._button("Export", self._do_export, "plan.json, mesh, segments and RAPID"))

    def _build_view(self) -> None:
        c = self._section("View", open_=False)
        self.view_checks = {}
        for group, label in VIEW_GROUPS:
            cb = gui.Checkbox(label)
            cb.checked = True
            cb.set_on_checked(lambda on, g=group: self._apply_visibility())
            self.view_checks[group] = cb
            c.add_child(cb)

    def _build_overlays(self) -> None:
        """The figures (with the scan-map legend) over the view's top-left corner, the
        log over its bottom."""
        em = self.em
        box_bg = gui.Color(0.12, 0.13, 0.15, 0.82)
        self.fig_box = gui.Vert(int(0.2 * em), gui.Margins(int(0.5 * em), int(0.4 * em), int(0.5 * em), int(0.4 * em)))
        self.fig_box.background_color = box_bg
        self.fig_box.add_child(gui.Label("Figures (judged on the scanned mesh)"))
        grid = gui.VGrid(2, int(0.2 * em))
        self.fig_values = []
        for label, value in self.session.figure_rows():
            grid.add_child(gui.Label(label))
            v = gui.Label(value)
            self.fig_values.append(v)
            grid.add_child(v)
        self.fig_box.add_child(grid)
        legend = gui.VGrid(2, int(0.2 * em))
        for text, color in (("inspected once", GREEN), ("by several passes", BLUE), ("not inspected", RED),
                            ("skip-ahead point", ORANGE)):
            lab = gui.Label(text)
            lab.text_color = gui.Color(*color)
            legend.add_child(lab)
        self.fig_box.add_child(legend)
        self.log_box = gui.Vert(0, gui.Margins(int(0.5 * em), int(0.3 * em), int(0.5 * em), int(0.3 * em)))
        self.log_box.background_color = box_bg
        self.log_label = gui.Label("")
        self.log_box.add_child(self.log_label)



    def _on_layout(self, ctx) -> None:
        r = self.window.content_rect
        pw = min(int(PANEL_EM * self.em), r.width // 2)
        sh = int(1.9 * self.em)
        self.panel.frame = gui.Rect(r.get_right() - pw, r.y, pw, r.height)
        self.scene.frame = gui.Rect(r.x, r.y, r.width - pw, r.height - sh)
        self.status_bar.frame = gui.Rect(r.x, r.get_bottom() - sh, r.width - pw, sh)
        em = int(self.em)
        pref = self.fig_box.calc_preferred_size(ctx, gui.Widget.Constraints())
        self.fig_box.frame = gui.Rect(r.x + em // 2, r.y + em // 2, pref.width, pref.height)
        lw = int(min(r.width - pw - em, LOG_CHARS * 0.62 * em))
        lh = self.log_box.calc_preferred_size(ctx, gui.Widget.Constraints()).height
        self.log_box.frame = gui.Rect(r.x + em // 2, r.get_bottom() - sh - lh - em // 2, lw, lh)
        self.log_box.visible = bool(self.log_label.text)

    # ------------------------------------------------------------------ options
    def _set(self, **changes) -> None:
        try:
            self.session.set_options(**changes)
        except NdiError as e:
            self._error("settings", str(e))
        self._refresh_text()

    def _set_breadth(self, b: float) -> None:
        self._set(breadth=b)
        if self.session.options.spacing is None or self.session.options.spacing > b:
            self._set(spacing=None)
            self.d_edit.set_value(self.session.probe.breadth)

    # ------------------------------------------------------------------ steps
    def _do_calibrate(self):
        self._start("calibrate", captures=self.captures.text_value.strip(), out=self.calib_out.text_value.strip(),
                    method=None if self.calib_method.selected_text == "all five" else self.calib_method.selected_text)

    def _do_scan(self):
        self._start("scan", path=self.scan_path.text_value.strip() or None,
                    units={"guess": ""}.get(self.units.selected_text, self.units.selected_text),
                    hand_eye=self.hand_eye.text_value.strip())

    def _do_mesh(self):
        self._start("mesh", roi=self.roi.text_value.strip())

    def _do_segment(self):
        a = float(self.min_area.double_value)
        self._start("segment", min_cell_area=a if a > 0 else None)

    def _do_plan_all(self):
        self._start("plan")

    def _do_plan_one(self):
        i = self.seg_list.selected_index
        if i is None or i < 0 or i >= len(self.session.segments):
            self._error("plan", "select a segment in the list first")
            return
        self._start("plan", segment_id=int(self.session.segments[i].id))

    def _do_refine(self):
        self._start("refine")

    def _do_export(self):
        self._start("export", out_dir=self.out_dir.text_value.strip() or None,
                    name=self.prog_name.text_value.strip() or None)

    def _clear_corners(self):
        self.session.clear_corners()
        self._redraw_view()
        self._refresh_text()

    def _start(self, step: str, **kwargs) -> bool:
        """Run a step in a worker thread; the result comes back on the main thread."""
        if self._running is not None or self.session.busy:
            self._status(f"busy: {self._running} is still running")
            return False
        self._running = step
        for b in self._buttons:
            b.enabled = False
        self._status(f"{step}: running ...")

        def work():
            try:
                res = self.session.run(step, **kwargs)
            except Exception as e:  # a bug, not a user error: report it, keep the window alive
                log.error("%s", traceback.format_exc())
                res = StepResult(step, False, error=f"internal error in {step}: {type(e).__name__}: {e}")
                self.session.note(step, "error", res.error)
            try:
                version = self.session.view_version
                layers = None if version == self._shown_version else (version, self.session.layers())
            except Exception as e:
                log.error("%s", traceback.format_exc())
                layers = None
                self.session.note(step, "error", f"cannot draw the result: {e}")
            self.app.post_to_main_thread(self.window, lambda: self._finished(res, layers))

        threading.Thread(target=work, name=f"ndi-gui-{step}", daemon=True).start()
        return True

    def _finished(self, res: StepResult, layers) -> None:
        self._running = None
        for b in self._buttons:
            b.enabled = True
        if layers is not None:
            self._shown_version = layers[0]
            self._show_layers(layers[1])
        if res.ok and res.step == "calibrate" and self.session.options.hand_eye:
            self.hand_eye.text_value = str(self.session.options.hand_eye)   # the next scan loads in its frame
        self._refresh_text()
        if not res.ok:
            self._error(res.step, res.error or "failed", logged=True)
            if self.script:
                self._script_failed = True
                self.script = []
        if self.script:
            self._next_script_step()
        elif self.screenshot is not None and self._settle is None:
            self._begin_settle()
        self._kick()

    def _next_script_step(self) -> None:
        step, kwargs = self.script.pop(0)
        handlers = {"calibrate": self._do_calibrate, "scan": self._do_scan, "mesh": self._do_mesh,
                    "segment": self._do_segment, "plan": self._do_plan_all, "refine": self._do_refine,
                    "export": self._do_export}
        if kwargs:
            self._start(step, **kwargs)
        else:
            handlers[step]()

    # ------------------------------------------------------------------ messages
    def _status(self, text: str) -> None:
        line = shown(text.splitlines()[0]) if text else ""
        self.status.text = line
        bad = " failed" in line or line.startswith("busy")
        self.status.text_color = gui.Color(1.0, 0.45, 0.40) if bad else gui.Color(0.9, 0.9, 0.9)
        self._kick()

    def _error(self, step: str, message: str, logged: bool = False) -> None:
        if not logged:
            self.session.note(step, "error", message)
            self._refresh_text()
        self._status(f"{step} failed: {message.splitlines()[0]}")
        self.window.show_message_box(f"{step}: error", shown(short_message(message)))

    def _refresh_text(self) -> None:
        s = self.session
        self.seg_list.set_items([shown(r) for r in s.segment_rows()] or ["(no segments yet)"])
        self.review_list.set_items([shown(t) for t, _ in s.review_items()] or ["(nothing to review)"])
        for lab, (_, value) in zip(self.fig_values, s.figure_rows()):
            lab.text = value
        lines = []
        for e in s.log[-LOG_LINES:]:     # whole lines, wrapped at the panel's width
            lines += textwrap.wrap(shown(e.line().splitlines()[0]), LOG_CHARS, subsequent_indent="  ") or [""]
        self.log_label.text = "\n".join(lines[-2 * LOG_LINES:])
        if self._running is None:
            self._status(s.status())
        cal = getattr(s, "calibration", None)
        if cal is not None and hasattr(cal, "summary"):   # the verdict and the per-view table
            self.calib_report.text = cal.summary(width=12)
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
        """Make the view show ``layers``: drop what changed or went, queue what is new.
        The queue is uploaded one geometry per :data:`UPLOAD_PERIOD_S` from the tick
        handler (Filament on a software renderer stalls for minutes when several large
        buffers are uploaded in one frame)."""
        sc = self.scene.scene
        wanted = {layer.name: layer for layer in layers}
        for name in list(self._layers):
            if name not in wanted or wanted[name].key != self._layers[name].key or not wanted[name].key:
                sc.remove_geometry(name)
                del self._layers[name]
        self._pending = [layer for layer in layers if layer.name not in self._layers]
        self._planned_groups = {layer.group for layer in layers}
        self._apply_visibility()
        b = self.session.bounds()
        if b is not None and (not self._camera_set or bounds_moved(self._framed, b)):
            self._look(*b)                  # a new scan, or the part left after cleaning: frame it
            self._camera_set, self._framed = True, b
        if b is None:
            self._camera_set = False

    def _upload_next(self) -> None:
        layer = self._pending.pop(0)
        self.scene.scene.add_geometry(layer.name, layer.geometry, self._material(layer))
        self._layers[layer.name] = layer
        self.scene.scene.show_geometry(layer.name, self._visible(layer))
        self._kick()

    def _visible(self, layer) -> bool:
        group = "scan" if layer.group in ("scan", "mesh") else layer.group
        has_map = self.view_checks["scanmap"].checked and "scanmap" in self._planned_groups
        return self.view_checks[group].checked and not (group == "segments" and has_map)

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

    def _on_mouse(self, ev) -> int:
        if (ev.type == gui.MouseEvent.Type.BUTTON_DOWN and self.pick.checked
                and ev.is_modifier_down(gui.KeyModifier.CTRL) and self._running is None):
            f = self.scene.frame
            x, y = ev.x - f.x, ev.y - f.y
            hit = self.session.pick(*view_ray(self.scene.scene.camera, x, y, f.width, f.height))
            if hit is None:
                self._status("no segment under the cursor")
            else:
                try:
                    self.session.add_corner(*hit)
                except NdiError as e:
                    self._error("plan", str(e))
                self._redraw_view()
                self._refresh_text()
            return gui.Widget.EventCallbackResult.CONSUMED
        return gui.Widget.EventCallbackResult.IGNORED







# ---------------------------------------------------------------------- screenshots


def run_window(session: Session, *, script: list[tuple[str, dict]] | None = None,
               screenshot: str | Path | None = None, width: int = 1440, height: int = 900,
               captures: str | None = None, calibration_out: str | None = None,
               on_finish: Callable[[list[StepResult], str | None], None] | None = None
               ) -> tuple[list[StepResult], str | None]:
    """Open the window and run the GUI until it is closed (or the script and screenshot
    are done); returns the step results and what the screenshot captured.
    ``on_finish(results, note)`` is called (on the GUI thread) once the screenshot is
    written, before the application is asked to quit."""
    if not has_display():
        raise NdiError("no display: the GUI needs an X11 or Wayland screen",
                       "run it under a virtual screen: xvfb-run -a -s \"-screen 0 1600x1000x24\" ndi-studio gui ...")
    bad = [s for s, _ in (script or []) if s not in STEPS]
    if bad:
        raise NdiError(f"unknown step(s) in the script: {', '.join(bad)}", f"steps: {', '.join(STEPS)}")
    app = gui.Application.instance
    app.initialize()
    out: dict[str, Any] = {"note": None}

    def finish(results, note):
        out["note"] = note
        if on_finish is not None:
            on_finish(results, note)

    StudioWindow(session, width=width, height=height, script=script, screenshot=screenshot,
                 captures=captures, calibration_out=calibration_out, on_finish=finish)
    app.run()
    return list(session.results), out["note"]
