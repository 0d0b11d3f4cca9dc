"""``report.html``: the inspection report a quality engineer signs — one self-contained
file beside plan.json.

It holds the pictures (embedded as base64 PNG, when the job drew them: the segments,
the passes in run order, the scan map, and the scan map on the true surface with
``--truth``), the coverage figures against the targets (also on the true surface),
the uncovered patches (area, place, reason), the filled data gaps, the segments, the
robot checks (reach, wrist singularity, axis speeds: post_report.json) or why no
program was written, the options, probe and cell used, the software version, the
scan's sha256 and the date. This module gathers plain data; the page is the jinja2
template ``templates/html/report.html.j2`` rendered with autoescape
(:mod:`ndi_studio.htmlpage`), so every string from a file or a user is escaped.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import json
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import write_text
from ..config import cell_to_dict
from ..htmlpage import render
from ..robots import robot_spec
from .steps import Job, given_up_entries

TARGETS = {"coverage": 0.99, "edge_coverage": 0.98}
STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;margin:6px 0}"
         "td,th{border:1px solid #bbb;padding:3px 7px;text-align:left}.bad{color:#b00}.good{color:#070}"
         "img{max-width:100%;border:1px solid #ccc}pre{background:#f6f6f6;padding:6px;overflow:auto}")


def _digest(path: Path) -> str:
    try:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        return h.hexdigest()
    except OSError:
        return "(not readable)"


def _figures(f: dict[str, Any]) -> list[tuple]:
    """(label, value, verdict, verdict is good) rows of the coverage figures."""
    rows = []
    for key, label in (("coverage", "coverage"), ("edge_coverage", "edge coverage"), ("redundant", "redundant"),
                       ("efficiency", "efficiency")):
        v = f.get(key)
        if v is None:
            rows.append((label, "n/a", "", False))
            continue
        target = TARGETS.get(key)
        verdict = "" if target is None else (f"meets {100 * target:g} %" if v >= target else f"below {100 * target:g} %")
        text = f"{100 * v:.2f} %" if key != "efficiency" else f"{v:.3f}"
        rows.append((label, text, verdict, target is not None and v >= target))
    for key, label, unit in (("inspection_time_s", "inspection time", "s"), ("scan_length_mm", "scan length", "mm"),
                             ("transit_length_mm", "transit length", "mm"), ("passes", "passes", "")):
        if f.get(key) is not None:
            rows.append((label, f"{f[key]:.1f} {unit}".strip() if unit else str(f[key]), "", False))
    return rows


def _robot(out: Path, job: Job) -> dict[str, Any]:
    try:
        doc = json.loads((out / "post_report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = None
    if job.post_error or not doc or not doc.get("ok"):
        return {"refused": job.post_error or "no RAPID requested", "placement": (job.placement or {}).get("instruction")}
    rows = [("program", doc.get("program")), ("robot targets", doc.get("n_targets")),
            ("passes", doc.get("n_passes")), ("unsafe targets", doc.get("n_offences")),
            ("smallest |j5| (wrist singularity)", f"{doc.get('min_abs_j5_deg', 0):.1f} deg"),
            ("peak axis speed", f"{100 * doc.get('max_axis_speed_ratio', 0):.0f} % of the axis limit"),
            ("modules", ", ".join(doc.get("modules", [])))]
    return {"refused": None, "rows": rows, "model": robot_spec(job.cell.robot.model).title,
            "collision": _clearance(doc.get("collision") or {})}


def _clearance(col: dict[str, Any]) -> dict[str, Any]:
    """The collision check: what was checked and each link's smallest clearance."""
    if not col.get("checked"):
        return {"checked": False, "reason": col.get("reason", "no obstacles")}
    names = [o["name"] for o in col.get("obstacles", [])]
    rows = [(link,) + tuple(f"{v[n]:.1f}" if n in v else "exempt" for n in names)
            for link, v in col.get("min_clearance_mm", {}).items()]
    return {"checked": True, "n_motions": col.get("n_motions"), "n_samples": col.get("n_samples"),
            "margin_mm": col.get("margin_mm"), "lifted": len(col.get("lifted_transits", [])),
            "head": ("link",) + tuple(names), "rows": rows}


def _picture(out: Path, name: str) -> str | None:
    """``out/name`` as base64 PNG text, None when not drawn."""
    if not (out / name).is_file():
        return None
    return base64.b64encode((out / name).read_bytes()).decode("ascii")


def _reach(job: Job) -> dict[str, Any] | None:
    """The reachability figure (postproc.reachability), None when not measured."""
    r = job.reachability
    if r is None:
        return None
    why = ", ".join(f"{k} {n}" for k, n in sorted(r.reasons.items(), key=lambda kv: -kv[1]))
    return {"share": r.share, "percent": f"{100 * r.share:.1f}", "area": f"{r.area_mm2:.0f}",
            "unreachable": f"{r.unreachable_mm2:.0f}", "samples": r.samples, "why": why}


def write_report_html(job: Job, out: str | Path) -> Path:
    """Write ``out/report.html`` for the job's plan (see the module)."""
    out = Path(out)
    part = job.part
    name = Path(str(job.source)).name
    truth = job.truth_coverage.to_dict() if job.truth_coverage is not None else None
    unc = [u for s in job.plan.segments for u in s.diagnostics.get("uncovered", [])]
    entries = given_up_entries(job)
    gaps = part.mesh_report.filled_gaps if part is not None else []
    opts = {k: v for k, v in job.options.__dict__.items() if k != "hand_eye"}
    pictures = {k: _picture(out, f"{k}.png") for k in ("segments", "passes", "scanmap", "scanmap_truth",
                                                         "reachability", "given_up")}
    page = render(
        "report.html.j2", style=STYLE, name=name, scan_sha256=_digest(Path(str(job.source))),
        method=job.options.method, tool=f"ndi-studio {__version__}",
        written=_dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        pictures=pictures, figures=_figures(job.figures or {}),
        scan_key=("Green: inspected once; blue: several passes; red: never. Dark lines: scanning moves in pass "
                  "order; grey: transits; orange: skip-ahead points."),
        truth=None if truth is None else {"name": Path(str(job.options.truth)).name,
                                          "sha256": _digest(Path(str(job.options.truth))), "figures": _figures(truth)},
        uncovered=[(f"{u['area_mm2']:.1f}", ", ".join(f"{x:.0f}" for x in u["centroid"]),
                    f"{u.get('distance_to_edge_mm', 0):.1f}", u["reason"], u.get("detail", "")) for u in unc],
        given_up=[(f"{u['area_mm2']:.0f}", u["reason"], u.get("obstacle", ""),
                   "" if u.get("clearance_mm") is None else f"{u['clearance_mm']:.1f}",
                   ", ".join(f"{x:.0f}" for x in u["centroid"])) for u in entries],
        given_up_total=f"{sum(u['area_mm2'] for u in entries):.0f}",
        gaps=[(f"{g['diameter_mm']:.1f}", f"{g['area']:.0f}", g["centre"]) for g in gaps],
        segments=[(s.id, f"{s.area:.0f}", "ok" if s.ok else f"not planned alone: {s.reason}") for s in job.segments],
        reach=_reach(job), robot=_robot(out, job), notes=list(job.warnings),
        parameters=json.dumps({"options": opts, "probe": job.probe.to_dict()}, indent=1, default=str),
        cell=json.dumps(cell_to_dict(job.cell), indent=1, default=str))
    return write_text(out / "report.html", page)
