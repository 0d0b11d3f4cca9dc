"""The session's results as text for the window's panels: one row per segment, the
figures, the status line (a mixin of the session)."""

from __future__ import annotations

FIGURE_ROWS = (("coverage", "coverage", "pct"), ("edge_coverage", "edge coverage", "pct"),
               ("redundant", "redundant", "pct"), ("efficiency", "efficiency", "pct"),
               ("inspection_time_s", "inspection time", "s"), ("passes", "passes", "int"),
               ("scan_length_mm", "scan length", "mm"))


class PanelText:
    """Panel text of the session (a mixin: reads ``figures``, ``segments``, ``plan``,
    ``corners``, ``job`` and ``results``)."""

    def _figure_line(self) -> str:
        f = self.figures or {}
        if not f:
            return "not judged"
        edge = "n/a" if f.get("edge_coverage") is None else f"{100 * f['edge_coverage']:.1f} %"
        return f"coverage {100 * f['coverage']:.1f} %, edge {edge}, {f['inspection_time_s']:.0f} s"

    # ------------------------------------------------------------------ text for the panels
    def segment_rows(self) -> list[str]:
        """One line per segment: id, ok / FAILED with the reason, area, extent."""
        rows = []
        for s in self.segments:
            planned = self.plan is not None and any(p.id == s.id for p in self.plan.segments)
            state = ("planned" if planned else "ok") if s.ok else f"FAILED: {s.reason}"
            c = len(self.corners.get(int(s.id), []))
            rows.append(f"#{s.id}  {s.area:.0f} mm²  {s.extent[0]:.0f}×{s.extent[1]:.0f} mm  {state}"
                        + (f"  ({c} corners)" if c else ""))
        return rows

    def review_items(self) -> list[tuple[str, list[list[float]]]]:
        """(line, bounds [[xmin, ymin, zmin], [xmax, ymax, zmax]] mm) of every uncovered
        patch (area, reason, segment) and every filled data gap (not measured), largest
        first within each kind: what the technician reviews before export."""
        items = []
        plan = self.plan
        unc = [(int(seg.id), u) for seg in (plan.segments if plan is not None else [])
               for u in seg.diagnostics.get("uncovered", [])]
        for sid, u in sorted(unc, key=lambda x: -x[1]["area_mm2"]):
            items.append((f"uncovered {u['area_mm2']:.0f} mm², segment {sid}: {u['reason']}", u["bbox"]))
        part = getattr(self.job, "part", None) if getattr(self, "job", None) is not None else None
        gaps = part.mesh_report.filled_gaps if part is not None else []
        for g in sorted(gaps, key=lambda g: -g["area"]):
            c, r = [float(x) for x in g["centre"]], 0.5 * float(g["diameter_mm"])
            items.append((f"data gap {g['area']:.0f} mm², {g['diameter_mm']:.0f} mm across: filled, not measured",
                          [[x - r for x in c], [x + r for x in c]]))
        return items

    def figure_rows(self) -> list[tuple[str, str]]:
        """(label, value) for the figures panel; '-' before judging."""
        f = self.figures or {}
        rows = []
        for key, label, unit in FIGURE_ROWS:
            v = f.get(key)
            if v is None:
                text = "-" if not f else "n/a"
            elif unit == "pct":
                text = f"{100 * v:.1f} %"
            elif unit == "int":
                text = f"{int(v)}"
            elif unit == "s":
                text = f"{v:.1f} s"
            else:
                text = f"{v:.0f} mm"
            rows.append((label, text))
        return rows

    def status(self) -> str:
        """The last step's outcome, for the status line."""
        if not self.results:
            return "ready"
        r = self.results[-1]
        if r.ok:
            return f"{r.step}: {r.summary}"
        return f"{r.step} failed: {(r.error or '').splitlines()[0]}"


# distinct segment colours (RGB 0..1), cycled by segment id; failed segments are grey


def short_message(message: str, max_lines: int = 14) -> str:
    """A long message (a list of unsafe targets) cut for a dialog; the hint is kept."""
    lines = message.splitlines()
    if len(lines) <= max_lines:
        return message
    hint = [ln for ln in lines if ln.strip().startswith("hint:")]
    body = [ln for ln in lines if ln not in hint]
    keep = body[: max_lines - 1 - len(hint)]
    return "\n".join(keep + [f"  ... {len(body) - len(keep)} more line(s): see the log and the report files"] + hint)


# the default UI font covers Latin-1 only: spell the pipeline's other symbols in ASCII
_ASCII = str.maketrans({"\u2192": "->", "\u2190": "<-", "\u2264": "<=", "\u2265": ">=", "\u2248": "~",
                        "\u2026": "...", "\u2014": "-", "\u2013": "-", "\u2212": "-", "\u03bb": "l",
                        "\u2080": "0", "\u2081": "1", "\u2082": "2", "\u2083": "3"})


def shown(text: str) -> str:
    """``text`` as the UI font can draw it (Latin-1; other symbols spelled out or '?')."""
    return "".join(c if ord(c) < 256 else "?" for c in str(text).translate(_ASCII))
