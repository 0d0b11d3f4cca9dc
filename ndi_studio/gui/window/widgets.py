"""Small builders of the side panel's widgets (a mixin of the window): sections, buttons,
labelled rows, number fields, check boxes, file browsing. Sizes in font heights (em)."""

from __future__ import annotations

from typing import Callable

import open3d.visualization.gui as gui


class PanelWidgets:
    """Small builders of the side panel's widgets (a mixin of the window): sections, buttons, labelled rows, number fields, check boxes, file browsing. Sizes in font heights (em)."""

    # ------------------------------------------------------------------ layout
    def _section(self, title: str, open_: bool = True) -> gui.CollapsableVert:
        c = gui.CollapsableVert(title, int(0.25 * self.em), gui.Margins(int(0.5 * self.em), 0, 0, 0))
        c.set_is_open(open_)
        self.panel.add_child(c)
        return c

    def _button(self, text: str, fn: Callable[[], None], tooltip: str = "") -> gui.Button:
        b = gui.Button(text)
        b.set_on_clicked(fn)
        b.tooltip = tooltip
        self._buttons.append(b)
        return b

    @staticmethod
    def _text(value: str = "", placeholder: str = "", tooltip: str = "") -> gui.TextEdit:
        t = gui.TextEdit()
        t.text_value = value
        t.placeholder_text = placeholder
        t.tooltip = tooltip
        return t

    def _row(self, label: str, widget) -> gui.Horiz:
        h = gui.Horiz(int(0.25 * self.em))
        lab = gui.Label(label)
        h.add_child(lab)
        h.add_child(widget)
        return h

    def _number(self, value: float, lo: float, hi: float, fn: Callable[[float], None], tooltip: str) -> gui.NumberEdit:
        n = gui.NumberEdit(gui.NumberEdit.DOUBLE)
        n.set_limits(lo, hi)
        n.decimal_precision = 1
        n.set_value(value)
        n.set_on_value_changed(fn)
        n.tooltip = tooltip
        return n

    def _check(self, text: str, value: bool, option: str) -> gui.Checkbox:
        cb = gui.Checkbox(text)
        cb.checked = bool(value)
        cb.set_on_checked(lambda on: self._set(**{option: bool(on)}))
        return cb

    def _with_browse(self, edit: gui.TextEdit, mode, title: str) -> gui.Horiz:
        h = gui.Horiz(int(0.25 * self.em))
        h.add_child(edit)

        def browse():
            dlg = gui.FileDialog(mode, title, self.window.theme)
            if mode == gui.FileDialog.OPEN:
                dlg.add_filter(".ply .pcd .xyz .pts .stl .obj", "scans and meshes")
                dlg.add_filter("", "all files")
            dlg.set_on_cancel(self.window.close_dialog)

            def done(path):
                edit.text_value = path
                self.window.close_dialog()
            dlg.set_on_done(done)
            self.window.show_dialog(dlg)
        b = gui.Button("...")
        b.set_on_clicked(browse)
        h.add_child(b)
        return h
