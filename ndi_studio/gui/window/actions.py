"""What the technician decides in the window, as handlers (a mixin of the window):
corner edits with the mouse, the primary edges of the selected segment, undo, the
segment selection, the robot slider, the cell file, session save / open, cancel — and
the scripted actions that press them (``--script``).

Every handler calls the session (:class:`~ndi_studio.gui.session.Session`) or
:mod:`~ndi_studio.gui.session_store`; nothing here computes. Mouse picks use the
click's own pixel (the camera at the moment of the click), so a click made while the
window lags lands where it was made.
"""

from __future__ import annotations

import open3d.visualization.gui as gui

from ...errors import NdiError
from .panel import EDGE_ITEMS
from ..texts import shown
from ..view import view_ray

#: a Ctrl + click this close (mm) to a picked corner selects it for moving
CORNER_GRAB_MM = 8.0
#: scripted actions (``--script``) besides the steps: name → what its argument is
ACTIONS = {"select": "segment id", "edges": "v1 | v2 | auto (the selected segment)",
           "corner": "x;y;z mm (a corner for the selected segment)", "move": "k;x;y;z (corner k of the selected)",
           "delete": "k (corner k of the selected segment)", "undo": "-", "robot_at": "target index",
           "save": "session folder", "open": "session folder", "cancel": "step to start and cancel",
           "cell": "cell file", "plan_one": "- (the selected segment)",
           "edge": "x;y;z mm (an outline edge of the selected segment; two opposite ones set its primary edges)"}


class OperatorActions:
    """Handlers of the operator's decisions (a mixin of the window)."""

    # ------------------------------------------------------------------ decisions
    def _decide(self, action: str, *args) -> bool:
        try:
            self.session.decide(action, *args)
        except NdiError as e:
            self._error("plan", str(e))
            return False
        self._redraw_view()
        self.refresh_text()
        return True

    def _selected_id(self) -> int | None:
        """The selected segment's id (the session keeps it: refreshing the list clears
        the list's own selection)."""
        sid = self.session.selected_segment
        return sid if sid is not None and sid in {int(s.id) for s in self.session.segments} else None

    def _select_segment(self, index: int) -> None:
        segs = self.session.segments
        if not (segs and 0 <= index < len(segs)):
            return
        sid = int(segs[index].id)
        self.session.selected_segment = sid
        self.session.view_version += 1
        choice = self.session.decisions.directions.get(sid)
        self.edges.selected_index = [v for _, v in EDGE_ITEMS].index(choice)
        self._redraw_view()

    def _set_edges(self, choice: str | None) -> None:
        sid = self._selected_id()
        if sid is None:
            self._error("plan", "select a segment in the list first")
            return
        self._decide("set_direction", sid, choice)

    def _undo(self) -> None:
        self._decide("undo")

    def _clear_corners(self) -> None:
        self._decide("clear", None)

    def _on_mouse(self, ev) -> int:
        """Ctrl + click: add a corner, or grab the corner under the cursor and move it
        with the next Ctrl + click; Ctrl + Shift + click: delete the nearest corner.
        With *pick primary edges* on, Ctrl + click picks an outline edge instead."""
        if not (ev.type == gui.MouseEvent.Type.BUTTON_DOWN and (self.pick.checked or self.pick_edges.checked)
                and ev.is_modifier_down(gui.KeyModifier.CTRL)):
            return gui.Widget.EventCallbackResult.IGNORED
        if self._running is not None:
            self._status("busy: wait for the step to finish before editing corners")
            return gui.Widget.EventCallbackResult.CONSUMED
        f = self.scene.frame
        hit = self.session.pick(*view_ray(self.scene.scene.camera, ev.x - f.x, ev.y - f.y, f.width, f.height))
        if hit is None:
            self._status("no segment under the cursor")
            return gui.Widget.EventCallbackResult.CONSUMED
        if self.pick_edges.checked:
            self._edge_click(hit[0], hit[1])
        else:
            self._corner_click(hit[0], hit[1], ev.is_modifier_down(gui.KeyModifier.SHIFT))
        return gui.Widget.EventCallbackResult.CONSUMED

    def _edge_click(self, segment_id: int, point) -> None:
        """One primary-edge pick at ``point`` (mm) on segment ``segment_id``; the
        second of a segment's picks sets its primary edges (shown in the list)."""
        if segment_id is None:
            self._error("plan", "select a segment in the list first")
            return
        if self._decide("pick_edge", segment_id, point):
            choice = self.session.decisions.directions.get(int(segment_id))
            if int(segment_id) == self._selected_id():
                self.edges.selected_index = [v for _, v in EDGE_ITEMS].index(choice)

    def _corner_click(self, segment_id: int, point, delete: bool = False) -> None:
        """One corner edit at ``point`` (mm, base frame) on segment ``segment_id``."""
        near = self.session.decisions.nearest_corner(point, CORNER_GRAB_MM)
        if delete:
            if near is None:
                self._status(f"no picked corner within {CORNER_GRAB_MM:g} mm to delete")
            else:
                self._decide("delete_corner", *near)
            return
        if self._moving is not None:
            moving, self._moving = self._moving, None
            self._decide("move_corner", moving[0], moving[1], point)
        elif near is not None:
            self._moving = near
            self._status(f"corner {near[1] + 1} of segment {near[0]} selected: Ctrl + click where it goes")
        else:
            self._decide("add_corner", segment_id, point)

    # ------------------------------------------------------------------ robot
    def _do_robot(self) -> None:
        self._start("robot")

    def _robot_at(self, index: int) -> None:
        if self.session.preview is None:
            self._status("check the plan on the robot first (Robot: Check on the robot)")
            return
        self.session.robot_at(index)
        self._show_robot_text()
        self._redraw_view()

    def _show_robot_text(self) -> None:
        from ..robot_view import robot_text

        pv = self.session.preview
        if pv is None or not len(pv):
            self.robot_info.text = "check the plan to draw the robot"
            return
        self.robot_slider.set_limits(0, max(1, len(pv) - 1))
        self.robot_slider.int_value = self.session.robot_index
        head = f"{pv.n_failed} of {len(pv)} targets fail" if pv.n_failed else f"all {len(pv)} targets pass"
        self.robot_info.text = shown(head + "\n" + robot_text(pv, self.session.robot_index))

    # ------------------------------------------------------------------ cell, session, cancel
    def _do_cell(self) -> None:
        path = self.cell_file.text_value.strip() or None
        try:
            self.session.set_cell(path)
        except NdiError as e:
            self._error("cell", str(e))
            return
        self.session.note("cell", "info", f"cell {path or '(built-in)'} loaded; mesh the scan again")
        self._redraw_view()
        self.refresh_text()

    def _do_save(self) -> None:
        from ..session_store import save_session

        folder = self.store_dir.text_value.strip()
        try:
            if not folder:
                raise NdiError("no session folder given", "type or choose a folder to save the session in")
            path = save_session(self.session, folder)
        except NdiError as e:
            self._error("save", str(e))
            return
        self.session.note("save", "info", f"session saved to {path}")
        self.refresh_text()

    def _do_open(self) -> None:
        self._start("open", folder=self.store_dir.text_value.strip())

    def _cancel(self) -> None:
        if self.session.cancel():
            self._status(f"{self._running}: cancelling ...")
        else:
            self._status(f"{self._running or 'nothing'} cannot be cancelled now")

    # ------------------------------------------------------------------ scripted actions
    def _script_action(self, name: str, arg: str) -> None:
        """Press what a scripted action names (:data:`ACTIONS`); the next script item
        follows when it is done."""
        sid = self._selected_id()
        vals = [float(v) for v in arg.split(";")] if name in ("corner", "move", "delete", "robot_at", "select",
                                                              "edge") \
            and arg else []
        if name == "select":
            ids = [int(s.id) for s in self.session.segments]
            self.seg_list.selected_index = ids.index(int(vals[0])) if int(vals[0]) in ids else -1
            self._select_segment(self.seg_list.selected_index)
        elif name == "edges":
            self._set_edges(None if arg in ("", "auto") else arg)
        elif name == "corner":
            self._decide("add_corner", sid, vals[:3])
        elif name == "edge":
            self._edge_click(sid, vals[:3])
        elif name == "move":
            self._decide("move_corner", sid, int(vals[0]), vals[1:4])
        elif name == "delete":
            self._decide("delete_corner", sid, int(vals[0]))
        elif name == "undo":
            self._undo()
        elif name == "robot_at":
            self._robot_at(int(vals[0]))
        elif name == "cell":
            self.cell_file.text_value = arg
            self._do_cell()
        elif name == "save":
            self.store_dir.text_value = arg
            self._do_save()
        elif name == "open":
            self.store_dir.text_value = arg
            self._do_open()
            return
        elif name == "plan_one":
            self._do_plan_one()
            return
        elif name == "cancel":
            self._cancel_next = True
            self._script_step(arg, {})
            return
        self._step_done()


#: how many numbers an action's argument holds
_NUMBERS = {"select": 1, "corner": 3, "move": 4, "delete": 1, "robot_at": 1, "edge": 3}


def _arg_problem(name: str, arg: str, steps) -> str | None:
    """What is wrong with a scripted action's argument, or None."""
    if name in _NUMBERS:
        try:
            vals = [float(v) for v in arg.split(";")]
        except ValueError:
            return f"{name} takes numbers, got {arg!r}"
        if len(vals) != _NUMBERS[name]:
            return f"{name} takes {_NUMBERS[name]} number(s) separated by ';', got {arg!r}"
    elif name == "edges" and arg not in ("v1", "v2", "auto"):
        return f"edges takes v1, v2 or auto, got {arg!r}"
    elif name == "cancel" and arg not in steps:
        return f"cancel takes a step, got {arg!r}"
    elif name in ("save", "open", "cell") and not arg:
        return f"{name} needs a path"
    elif name in ("undo", "plan_one") and arg:
        return f"{name} takes no argument"
    return None


def parse_script(text: str, steps) -> list[tuple[str, dict]]:
    """``--script`` items: step names, or ``action:argument`` (:data:`ACTIONS`);
    NdiError naming the unknown or malformed ones."""
    out, bad = [], []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        name, _, arg = item.partition(":")
        if name in steps and not arg:
            out.append((name, {}))
        elif name in ACTIONS and _arg_problem(name, arg, steps) is None:
            out.append((name, {"_arg": arg}))
        elif name in ACTIONS:
            bad.append(f"{item} ({_arg_problem(name, arg, steps)})")
        else:
            bad.append(item)
    if bad:
        raise NdiError(f"--script: unknown step(s) {', '.join(bad)}",
                       f"steps: {', '.join(steps)}; actions: {', '.join(f'{k}:ARG' for k in ACTIONS)}")
    return out
