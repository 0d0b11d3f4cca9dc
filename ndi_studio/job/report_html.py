"""``report.html``: the inspection report a quality engineer signs — one self-contained
file beside plan.json.

It holds the pictures (embedded as base64 PNG, when the job drew them: the segments,
the passes in run order, the scan map, and the scan map on the true surface with
``--truth``), the coverage figures against the targets (also on the true surface), the uncovered patches (area, place, reason), the
filled data gaps, the segments, the robot checks (reach, wrist singularity, axis
speeds: post_report.json) or why no program was written, the options, probe and cell
used, the software version, the scan's sha256 and the date. Every string that comes
from a file or a user is escaped.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import html
import json
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import write_text
from ..config import cell_to_dict
from .steps import Job

TARGETS = {"coverage": 0.99, "edge_coverage": 0.98}
STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;margin:6px 0}"
         "td,th{border:1px solid #bbb;padding:3px 7px;text-align:left}.bad{color:#b00}.good{color:#070}"
         "img{max-width:100%;border:1px solid #ccc}pre{background:#f6f6f6;padding:6px;overflow:auto}")


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _table(rows: list[tuple], head: tuple | None = None) -> str:
    out = ["<table>"]
    if head:
        out.append("<tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>")
    return "\n".join(out + ["</table>"])


def _digest(path: Path) -> str:
    try:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        return h.hexdigest()
    except OSError:
        return "(not readable)"


def _figures(f: dict[str, Any]) -> str:
    rows = []
    for key, label in (("coverage", "coverage"), ("edge_coverage", "edge coverage"), ("redundant", "redundant"),
                       ("efficiency", "efficiency")):
        v = f.get(key)
        if v is None:
            rows.append((_e(label), "n/a", ""))
            continue
        target = TARGETS.get(key)
        verdict = "" if target is None else (f'<span class="good">meets {100 * target:g} %</span>' if v >= target
                                             else f'<span class="bad">below {100 * target:g} %</span>')
        text = f"{100 * v:.2f} %" if key != "efficiency" else f"{v:.3f}"
        rows.append((_e(label), text, verdict))
    for key, label, unit in (("inspection_time_s", "inspection time", "s"), ("scan_length_mm", "scan length", "mm"),
                             ("transit_length_mm", "transit length", "mm"), ("passes", "passes", "")):
        if f.get(key) is not None:
            rows.append((_e(label), _e(f"{f[key]:.1f} {unit}".strip() if unit else f[key]), ""))
    return _table(rows, ("figure", "value", "target"))


def _robot(out: Path, job: Job) -> str:
    try:
        doc = json.loads((out / "post_report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = None
    if job.post_error or not doc or not doc.get("ok"):
        why = job.post_error or "no RAPID requested"
        place = (job.placement or {}).get("instruction")
        return (f'<p class="bad">No program written: {_e(why)}</p>'
                + (f"<p>Suggested placement: {_e(place)}</p>" if place else ""))
    rows = [("program", _e(doc.get("program"))), ("robot targets", _e(doc.get("n_targets"))),
            ("passes", _e(doc.get("n_passes"))), ("unsafe targets", _e(doc.get("n_offences"))),
            ("smallest |j5| (wrist singularity)", _e(f"{doc.get('min_abs_j5_deg', 0):.1f} deg")),
            ("peak axis speed", _e(f"{100 * doc.get('max_axis_speed_ratio', 0):.0f} % of the axis limit")),
            ("modules", _e(", ".join(doc.get("modules", []))))]
    return ('<p class="good">Every target is reachable, within the joint limits and verified.</p>' + _table(rows)
            + _clearance(doc.get("collision") or {}))


def _clearance(col: dict[str, Any]) -> str:
    """The collision check: what was checked and each link's smallest clearance."""
    if not col.get("checked"):
        return f'<p class="bad">Motions not checked for collision: {_e(col.get("reason", "no obstacles"))}</p>'
    names = [o["name"] for o in col.get("obstacles", [])]
    head = ("link",) + tuple(names)
    rows = [(_e(link),) + tuple(_e(f"{v[n]:.1f}") if n in v else "exempt" for n in names)
            for link, v in col.get("min_clearance_mm", {}).items()]
    lifted = col.get("lifted_transits", [])
    return (f'<p class="good">Every motion is clear of the part, the table and the fixtures: '
            f'{_e(col.get("n_motions"))} motions, {_e(col.get("n_samples"))} samples, links grown by '
            f'{_e(col.get("margin_mm"))} mm; {len(lifted)} transit(s) lifted over an obstacle.</p>'
            "<p>Smallest clearance over the program, mm:</p>" + _table(rows, head))


def _picture(out: Path, name: str, alt: str, key: str = "") -> str:
    """An embedded PNG (base64) of ``out/name`` with its key; empty when not drawn."""
    if not (out / name).is_file():
        return ""
    b64 = base64.b64encode((out / name).read_bytes()).decode("ascii")
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{b64}">' + key


def _reach(out: Path, job: Job) -> str:
    """The reachability figure (postproc.reachability) and, under 100 %, its picture."""
    r = job.reachability
    if r is None:
        return "<p>Not measured (the cell's robot has no closed-form inverse kinematics).</p>"
    if r.share >= 1.0:
        return (f"<p class=\"good\">Every point of the part ({r.area_mm2:.0f} mm², {r.samples} samples) has an "
                "inspection pose the robot reaches where the part lies.</p>")
    why = ", ".join(f"{_e(k)} {n}" for k, n in sorted(r.reasons.items(), key=lambda kv: -kv[1]))
    return (f"<p class=\"bad\">{100 * r.share:.1f} % reachable: {r.unreachable_mm2:.0f} mm² of "
            f"{r.area_mm2:.0f} mm² has no inspection pose the robot reaches where the part lies "
            f"(closest misses: {why}).</p>" + _picture(out, "reachability.png", "reachability"))


def _given_up(out: Path, job: Job) -> str:
    """What the program leaves out because a fixture, the table or the part is in the
    way, or the robot cannot reach it where the part lies: each area with its reason,
    the obstacle and the signed distance that stopped it, and the picture."""
    from .steps import given_up_entries

    entries = given_up_entries(job)
    if not entries:
        return "<p class=\"good\">Nothing: every pass runs as planned or another way that keeps its coverage.</p>"
    rows = [(_e(f"{u['area_mm2']:.0f}"), _e(u["reason"]), _e(u.get("obstacle", "")),
             _e("" if u.get("clearance_mm") is None else f"{u['clearance_mm']:.1f}"),
             _e(", ".join(f"{x:.0f}" for x in u["centroid"]))) for u in entries]
    total = sum(u["area_mm2"] for u in entries)
    return (f"<p class=\"bad\">{total:.0f} mm² is not in the program: the robot cannot inspect it safely where the "
            "part lies. The program inspects everything else.</p>"
            + _table(rows, ("area mm²", "reason", "obstacle", "signed distance mm", "centre mm"))
            + _picture(out, "given_up.png", "what the program leaves out"))


def write_report_html(job: Job, out: str | Path) -> Path:
    """Write ``out/report.html`` for the job's plan (see the module)."""
    out = Path(out)
    part = job.part
    f = job.figures or {}
    name = Path(str(job.source)).name
    scan_key = ("<p>Green: inspected once; blue: several passes; red: never. Dark lines: scanning moves in "
                "pass order; grey: transits; orange: skip-ahead points.</p>")
    pic = _picture(out, "scanmap.png", "scan map on the scanned mesh", scan_key)
    truth = job.truth_coverage.to_dict() if job.truth_coverage is not None else None
    unc = [u for s in job.plan.segments for u in s.diagnostics.get("uncovered", [])]
    unc_rows = [(_e(f"{u['area_mm2']:.1f}"), _e(", ".join(f"{x:.0f}" for x in u["centroid"])),
                 _e(f"{u.get('distance_to_edge_mm', 0):.1f}"), _e(u["reason"]), _e(u.get("detail", "")))
                for u in unc]
    gaps = part.mesh_report.filled_gaps if part is not None else []
    gap_rows = [(_e(f"{g['diameter_mm']:.1f}"), _e(f"{g['area']:.0f}"), _e(g["centre"])) for g in gaps]
    seg_rows = [(_e(s.id), _e(f"{s.area:.0f}"), _e("ok" if s.ok else f"not planned alone: {s.reason}"))
                for s in job.segments]
    notes = "".join(f"<li>{_e(n)}</li>" for n in job.warnings)
    opts = {k: v for k, v in job.options.__dict__.items() if k != "hand_eye"}
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
    body = [
        f"<h1>Inspection plan: {_e(name)}</h1>",
        _table([("scan", _e(name)), ("scan sha256", _e(_digest(Path(str(job.source))))),
                ("method", _e(job.options.method)), ("tool", _e(f"ndi-studio {__version__}")),
                ("written", _e(now))]),
        "<h2>The part</h2>",
        _picture(out, "segments.png", "segments", "<p>Each segment in its colour, labelled with its id; grey: a "
                 "segment that fails the planner's preconditions (planned by the raster baseline).</p>"),
        _picture(out, "passes.png", "passes in run order", "<p>The passes from light (first) to dark (last), "
                 "numbered at their starts in the order the robot runs them: the plan's passes in blue, supplementary "
                 "passes (made for an area the plan left uncovered) in orange; grey: transits.</p>"),
        "<h2>Coverage (judged on the measured scan)</h2>", _figures(f), pic,
        *(["<h2>Coverage on the true surface</h2>",
           f"<p>Judged on {_e(Path(str(job.options.truth)).name)} (sha256 {_e(_digest(Path(str(job.options.truth))))})"
           ".</p>", _figures(truth), _picture(out, "scanmap_truth.png", "scan map on the true surface", scan_key)]
          if truth is not None else []),
        "<h2>Uncovered patches</h2>",
        _table(unc_rows, ("area mm²", "centre mm", "to edge mm", "reason", "detail")) if unc_rows
        else "<p>None listed.</p>",
        "<h2>Left out for the robot and the cell</h2>", _given_up(out, job),
        "<h2>Filled data gaps (not measured)</h2>",
        _table(gap_rows, ("diameter mm", "area mm²", "centre mm")) if gap_rows else "<p>None.</p>",
        "<h2>Segments</h2>", _table(seg_rows, ("id", "area mm²", "state")),
        "<h2>Reachability where the part lies</h2>", _reach(out, job),
        "<h2>Robot program</h2>", _robot(out, job),
        "<h2>Notes</h2>", f"<ul>{notes}</ul>" if notes else "<p>None.</p>",
        "<h2>Parameters</h2>",
        f"<pre>{_e(json.dumps({'options': opts, 'probe': job.probe.to_dict()}, indent=1, default=str))}</pre>",
        f"<h3>Cell</h3><pre>{_e(json.dumps(cell_to_dict(job.cell), indent=1, default=str))}</pre>",
    ]
    doc = (f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{_e(name)}: NDI Studio report</title>'
           f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
    return write_text(out / "report.html", doc)
