"""The window's side panel: one collapsible section per step (a mixin of the window).

Calibrate, Scan (with the cell file), Mesh, Segment (the list with its colour key,
the primary-edge choice), Plan (corner editing, undo), Refine, Review, Robot (check,
slider through the program), Export, Session (save / open), View. Every button calls
a handler of the window, which runs the session's step or decision; nothing here
computes. Sizes in font heights (em).
"""

from __future__ import annotations

import numpy as np
import open3d.visualization.gui as gui

from ...job.planners import METHODS
from ...palette import BLUE, FAILED_COLOR, GREEN, ORANGE, RED, SEGMENT_COLORS
from ..session import REFINE_UNAVAILABLE, refine_available

VIEW_GROUPS = (("scan", "scan / mesh"), ("segments", "segments"), ("scanmap", "scan map"), ("passes", "passes"),
               ("decisions", "corners + Bézier edges"), ("robot", "robot"))
KEY_SEGMENTS = 10
EDGE_ITEMS = (("planner's choice", None), ("along PCA v1", "v1"), ("along PCA v2", "v2"))


class PanelSections:
    """The side panel's sections (a mixin of :class:`~ndi_studio.gui.window.app.StudioWindow`)."""

    def _build_panel(self, captures: str | None, calibration_out: str | None) -> None:
        """One collapsible section per step, then the view switches."""
        self._build_calibrate(captures, calibration_out)
        for build in (self._build_scan, self._build_mesh, self._build_segment, self._build_plan, self._build_refine,
                      self._build_review, self._build_robot, self._build_export, self._build_store, self._build_view):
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
        self.cell_file = self._text(str(s.cell_path or ""), "cell file (TOML); empty: the built-in cell",
                                    "robot, tool, probe, table and ROI of the cell")
        c.add_child(self._with_browse(self.cell_file, gui.FileDialog.OPEN, "Choose a cell file"))
        h = gui.Horiz(int(0.25 * self.em))
        h.add_child(self._button("Open cell", self._do_cell, "load the cell file (drops the mesh and later results)"))
        h.add_child(self._button("Load scan", self._do_scan))
        c.add_child(h)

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
        self.seg_list.set_on_selection_changed(lambda text, dbl: self._select_segment(self.seg_list.selected_index))
        c.add_child(self.seg_list)
        self.seg_key = gui.Horiz(int(0.3 * self.em))        # the colour key of the list's first rows
        self.seg_key_labels = [gui.Label("") for _ in range(KEY_SEGMENTS)]
        for lab in self.seg_key_labels:
            self.seg_key.add_child(lab)
        c.add_child(self.seg_key)
        self.edges = gui.Combobox()
        for text, _ in EDGE_ITEMS:
            self.edges.add_item(text)
        self.edges.set_on_selection_changed(lambda text, i: self._set_edges(EDGE_ITEMS[i][1]))
        self.edges.tooltip = "the pair of outline edges the selected segment's passes run between"
        c.add_child(self._row("primary edges", self.edges))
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
        self.pick = gui.Checkbox("edit corners (Ctrl + click)")
        self.pick.tooltip = ("Ctrl + click near a segment's edge adds a corner; Ctrl + click on a corner selects it "
                             "and the next Ctrl + click moves it there; Ctrl + Shift + click deletes the nearest")
        c.add_child(self.pick)
        self.pick_edges = gui.Checkbox("pick primary edges (Ctrl + click two opposite edges)")
        self.pick_edges.tooltip = ("Ctrl + click near one outline edge of a segment, then near the opposite one: the "
                                   "passes run between them when the segment is planned again")
        self.pick_edges.set_on_checked(lambda on: setattr(self.pick, "checked", False) if on else None)
        self.pick.set_on_checked(lambda on: setattr(self.pick_edges, "checked", False) if on else None)
        c.add_child(self.pick_edges)
        h = gui.Horiz(int(0.25 * em))
        h.add_child(self._button("Plan all", self._do_plan_all, "plan every segment that passed"))
        h.add_child(self._button("Clear corners", self._clear_corners))
        h.add_child(self._button("Undo", self._undo, "undo the last corner or primary-edge decision"))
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

    def _build_robot(self) -> None:
        c = self._section("Robot", open_=False)
        c.add_child(self._button("Check on the robot", self._do_robot, "inverse kinematics and the post-processor's "
                                 "checks for every target, before export; failing targets are drawn in red"))
        self.robot_slider = gui.Slider(gui.Slider.INT)
        self.robot_slider.set_limits(0, 1)
        self.robot_slider.set_on_value_changed(lambda v: self._robot_at(int(v)))
        c.add_child(self._row("target", self.robot_slider))
        self.robot_info = gui.Label("check the plan to draw the robot")
        c.add_child(self.robot_info)

    def _build_store(self) -> None:
        c = self._section("Session", open_=False)
        self.store_dir = self._text("", "session folder", "inputs, parameters, decisions and results")
        c.add_child(self._with_browse(self.store_dir, gui.FileDialog.OPEN_DIR, "Choose a session folder"))
        h = gui.Horiz(int(0.25 * self.em))
        h.add_child(self._button("Save session", self._do_save))
        h.add_child(self._button("Open session", self._do_open))
        c.add_child(h)

    def _build_progress(self) -> None:
        """The progress bar and Cancel button at the status bar's right end (shown while a
        step runs; placed by the window's layout, not by the bar's own)."""
        self.progress = gui.ProgressBar()
        self.progress.value = 0.0
        self.cancel_button = gui.Button("Cancel")
        self.cancel_button.set_on_clicked(self._cancel)
        self.cancel_button.enabled = False      # the widgets stay: only their state changes

    def _segment_key(self) -> None:
        """Colour swatches for the first segments (the list's rows, in order)."""
        segs = self.session.segments
        for k, lab in enumerate(self.seg_key_labels):
            if k < len(segs):
                seg = segs[k]
                color = SEGMENT_COLORS[int(seg.id) % len(SEGMENT_COLORS)] if seg.ok else FAILED_COLOR
                lab.text = f"#{seg.id}"
                lab.text_color = gui.Color(*(float(x) for x in np.clip(color, 0, 1)))
            else:
                lab.text = ""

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
        """The figures (with the scan-map legend) over the view's top-left corner, and
        the log strip (under the view: placed by the window's layout)."""
        em = self.em
        box_bg_rgb = (0.12, 0.13, 0.15)
        box_bg = gui.Color(*box_bg_rgb, 0.82)       # the figures: over the view, which is drawn every frame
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
        # opaque: the strip lies under the view, where nothing else is drawn, and the
        # window's frame is not cleared between frames; a translucent background blended
        # each frame over the last one, so the lines it scrolled past stayed behind, faint
        self.log_box.background_color = gui.Color(*box_bg_rgb, 1.0)
        self.log_label = gui.Label("")
        self.log_box.add_child(self.log_label)
