"""The batch's summary: ``summary.json``, a self-contained ``summary.html`` and the table
in the terminal. One row per part: status, reason, coverage, edge coverage, redundant,
inspection time, whether the targets are met, warnings, suggested placement, link."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import write_text
from ..htmlpage import render

SCHEMA = "ndi-studio/batch-summary@1"
#: the coverage targets a part is held to (shared/coverage-model.md)
TARGETS = {"coverage": 0.99, "edge_coverage": 0.98}


def summary_row(row: dict[str, Any]) -> dict[str, Any]:
    """One part's line of the summary (figures as ratios, time in s)."""
    f = row.get("figures") or {}
    met = None
    if f:
        met = all(f.get(k) is not None and f[k] >= v for k, v in TARGETS.items())
    placement = row.get("placement") or {}
    return {
        "name": row["name"], "status": row["status"], "reason": row.get("reason"),
        "coverage": f.get("coverage"), "edge_coverage": f.get("edge_coverage"), "redundant": f.get("redundant"),
        "inspection_time_s": f.get("inspection_time_s"), "targets_met": met, "rapid": row.get("rapid"),
        "warnings": len(row.get("warnings") or []), "suggested_placement": placement.get("instruction"),
        "setups": list(row.get("setups") or []),
        "report": f"{row['name']}/report.html" if row["status"] in ("ok", "skipped") else
        f"{row['name']}.failed/failed_run.json", "seconds": row.get("seconds"),
    }


def write_summary(out_root: Path, rows: list[dict[str, Any]], seconds: float,
                  ignored: list[dict[str, str]] | None = None) -> dict[str, Any]:
    """summary.json and summary.html in ``out_root``; returns the summary document.
    ``ignored``: the inbox's entries that are no part ({entry, reason})."""
    lines = [summary_row(r) for r in rows]
    doc = {"schema": SCHEMA, "tool": f"ndi-studio {__version__}", "parts": lines,
           "ok": sum(r["status"] == "ok" for r in lines), "skipped": sum(r["status"] == "skipped" for r in lines),
           "failed": sum(r["status"] == "failed" for r in lines), "ignored": list(ignored or []),
           "seconds": round(seconds, 1)}
    write_text(out_root / "summary.json", json.dumps(doc, indent=1, default=str) + "\n")
    write_text(out_root / "summary.html", _html(doc))
    return doc


def _pct(v) -> str:
    return "" if v is None else f"{100 * v:.2f} %"


#: summary.html's style sheet
STYLE = ("body{font-family:sans-serif}table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 6px}"
         "tr.bad{background:#fde2e2}tr.ok{background:#e7f6e7}")


def _html(doc: dict[str, Any]) -> str:
    """summary.html from ``templates/html/summary.html.j2`` (autoescape)."""
    head = ("part", "status", "reason", "coverage", "edge", "redundant", "time", "targets", "warnings", "placement",
            "report")
    rows = []
    for r in doc["parts"]:
        cells = [r["name"], r["status"], r["reason"] or "", _pct(r["coverage"]), _pct(r["edge_coverage"]),
                 _pct(r["redundant"]), "" if r["inspection_time_s"] is None else f"{r['inspection_time_s']:.0f} s",
                 {True: "met", False: "missed", None: ""}[r["targets_met"]], str(r["warnings"]),
                 r["suggested_placement"] or ""]
        rows.append({"cls": {"ok": "ok", "skipped": "ok", "failed": "bad"}[r["status"]], "cells": cells,
                     "report": r["report"]})
    return render("summary.html.j2", style=STYLE, tool=doc["tool"], ok=doc["ok"], skipped=doc["skipped"],
                  failed=doc["failed"], seconds=f"{doc['seconds']:.0f}", head=head, rows=rows,
                  ignored=doc.get("ignored") or [])


def print_table(doc: dict[str, Any]) -> None:
    """The summary as a table in the terminal (plain text when not a terminal)."""
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text     # cells as plain text: a reason's "[robot]" is not markup

    t = Table(title=Text(f"batch: {doc['ok']} planned, {doc['skipped']} unchanged, {doc['failed']} failed"))
    for h in ("part", "status", "coverage", "edge", "redundant", "time", "targets", "reason"):
        t.add_column(h)
    for r in doc["parts"]:
        cells = (r["name"], r["status"], _pct(r["coverage"]), _pct(r["edge_coverage"]), _pct(r["redundant"]),
                 "" if r["inspection_time_s"] is None else f"{r['inspection_time_s']:.0f} s",
                 {True: "met", False: "missed", None: ""}[r["targets_met"]], r["reason"] or "")
        t.add_row(*(Text(c) for c in cells))
    Console(width=160).print(t)
    for i in doc.get("ignored", []):
        print(f"{i['entry']}: {i['reason']}")
