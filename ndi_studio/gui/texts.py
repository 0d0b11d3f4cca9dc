"""The session's results as text for the window's panels: one row per segment, the
figures, the status line (a mixin of the session)."""

from __future__ import annotations

FIGURE_ROWS = (("coverage", "coverage", "pct"), ("edge_coverage", "edge coverage", "pct"),
               ("redundant", "redundant", "pct"), ("efficiency", "efficiency", "pct"),
               ("inspection_time_s", "inspection time", "s"), ("passes", "passes", "int"),
               ("scan_length_mm", "scan length", "mm"))


class PanelText:
    """Panel text of the session (a mixin: reads ``figures``, ``segments``, ``plan``,
    ``corners`` and ``results``)."""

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
